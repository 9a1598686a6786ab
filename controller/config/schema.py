"""Schema helpers for the YAML configuration: collect problems, check types, parse numbers.

Every checker takes the YAML path of the value (``stack[1].tasks[0].frame``) and a
:class:`Problems` collector; it records what is wrong and returns a usable default, so one
load reports every error of a file at once.

Numbers: wherever a number is expected, a YAML number or a string holding a constant
arithmetic expression is accepted: ``"pi/2"``, ``"-2*pi/3"``, ``"-sqrt(3)"``, ``"1e-3"``,
``"deg(30)"``. Allowed: ``+ - * / ** %``, parentheses, the constants ``pi``, ``tau``, ``e`` and
the functions ``sqrt sin cos tan asin acos atan atan2 exp log abs deg rad``
(``deg(x)`` = x degrees in rad).
"""

from __future__ import annotations

import ast
import math
import operator
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import yaml

from controller.errors import ConfigError, ConfigProblem, UnknownNameError

_CONSTANTS: dict[str, float] = {"pi": math.pi, "tau": math.tau, "e": math.e}
_FUNCTIONS: dict[str, Callable[..., float]] = {
    "sqrt": math.sqrt, "sin": math.sin, "cos": math.cos, "tan": math.tan,
    "asin": math.asin, "acos": math.acos, "atan": math.atan, "atan2": math.atan2,
    "exp": math.exp, "log": math.log, "abs": abs, "deg": math.radians, "rad": float,
}
_BINARY: dict[type, Callable[[float, float], float]] = {
    ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
    ast.Div: operator.truediv, ast.Pow: operator.pow, ast.Mod: operator.mod,
}
_UNARY: dict[type, Callable[[float], float]] = {ast.USub: operator.neg, ast.UAdd: operator.pos}


class ExpressionError(ValueError):
    """A string is not a constant arithmetic expression."""


def _eval_node(node: ast.AST) -> float:
    if isinstance(node, ast.Expression):
        return _eval_node(node.body)
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) \
            and not isinstance(node.value, bool):
        return float(node.value)
    if isinstance(node, ast.Name) and node.id in _CONSTANTS:
        return _CONSTANTS[node.id]
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        return _BINARY[type(node.op)](_eval_node(node.left), _eval_node(node.right))
    if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
        return _UNARY[type(node.op)](_eval_node(node.operand))
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) \
            and node.func.id in _FUNCTIONS and not node.keywords:
        return float(_FUNCTIONS[node.func.id](*(_eval_node(a) for a in node.args)))
    if isinstance(node, ast.Name):
        raise ExpressionError(f"unknown name {node.id!r} (known: {', '.join(_CONSTANTS)})")
    if isinstance(node, ast.Call):
        raise ExpressionError(f"unknown function (known: {', '.join(_FUNCTIONS)})")
    raise ExpressionError(f"unsupported syntax {type(node).__name__}")


def eval_number(text: str) -> float:
    """Evaluate a constant arithmetic expression such as ``"-2*pi/3"`` (see module doc)."""
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"not an expression: {exc.msg}") from None
    try:
        value = _eval_node(tree)
    except (ArithmeticError, TypeError, ValueError) as exc:
        raise ExpressionError(str(exc)) from None
    return float(value)


def is_number_expression(text: str) -> bool:
    """True when ``text`` is a constant expression that names a number (not a bare name).

    ``"pi/2"``, ``"-sqrt(3)"``, ``"pi"`` are; ``"x"``, ``"e"``, ``"panda_hand"`` are not (a
    bare ``e`` is left a string, it is an axis or frame name more often than Euler's number).
    """
    if text.strip() == "e":
        return False
    try:
        eval_number(text)
    except ExpressionError:
        return False
    return True


def numbers_in(value: Any) -> Any:
    """Recursively turn number-expression strings of a YAML value into floats."""
    if isinstance(value, str):
        return eval_number(value) if is_number_expression(value) else value
    if isinstance(value, list):
        return [numbers_in(v) for v in value]
    if isinstance(value, dict):
        return {k: numbers_in(v) for k, v in value.items()}
    return value


def join_path(base: str, key: Any) -> str:
    """``join_path("stack[1]", "tasks")`` -> ``"stack[1].tasks"``; ints give ``[i]``."""
    if isinstance(key, int):
        return f"{base}[{key}]"
    return f"{base}.{key}" if base else str(key)


class Problems:
    """Collects :class:`ConfigProblem` s while a configuration is checked."""

    def __init__(self) -> None:
        self.items: list[ConfigProblem] = []

    def add(self, path: str, message: str, *, value: Any = None, expected: str = "") -> None:
        """Record one problem at YAML ``path``."""
        self.items.append(ConfigProblem(path or "<root>", message, value=value, expected=expected))

    def error(self, path: str, exc: Exception) -> None:
        """Record the error a constructor raised for the value at ``path``.

        An :class:`~controller.errors.UnknownNameError` becomes ``unknown <kind>`` with the
        known names (at most 60) as the expectation; any other error its message.
        """
        if isinstance(exc, UnknownNameError):
            self.add(path, f"unknown {exc.kind}", value=exc.name,
                     expected="one of " + ", ".join(exc.known[:60]))
        else:
            self.add(path, str(exc))

    def __len__(self) -> int:
        return len(self.items)

    def __bool__(self) -> bool:
        return bool(self.items)


def _type_name(value: Any) -> str:
    return {dict: "mapping", list: "list", str: "string", bool: "boolean", type(None): "null"}.get(
        type(value), type(value).__name__)


def check_mapping(value: Any, path: str, problems: Problems, *, allowed: Iterable[str] | None,
                  required: Iterable[str] = ()) -> dict:
    """A mapping with only ``allowed`` keys (None: any key) and every ``required`` one.

    Returns it as a dict (``{}`` after a type problem).
    """
    if value is None:
        value = {}
    if not isinstance(value, Mapping):
        problems.add(path, "wrong type", value=_type_name(value), expected="a mapping")
        return {}
    allowed_l = None if allowed is None else list(allowed)
    for key in value:
        if allowed_l is not None and key not in allowed_l:
            problems.add(join_path(path, key), "unknown key",
                         expected="one of " + ", ".join(allowed_l), value=str(key))
    for key in required:
        if key not in value:
            problems.add(join_path(path, key), "missing required key")
    return dict(value)


def check_list(value: Any, path: str, problems: Problems, *, what: str = "a list") -> list:
    """A YAML list (``None`` -> ``[]``)."""
    if value is None:
        return []
    if not isinstance(value, list):
        problems.add(path, "wrong type", value=_type_name(value), expected=what)
        return []
    return value


def check_str(value: Any, path: str, problems: Problems, *, default: str | None = None,
              choices: Sequence[str] | None = None, kind: str = "value") -> str | None:
    """A non-empty string, optionally one of ``choices``."""
    if value is None:
        return default
    if not isinstance(value, str) or not value:
        problems.add(path, "wrong type", value=value, expected="a non-empty string")
        return default
    if choices is not None and value not in choices:
        problems.add(path, f"unknown {kind}", value=value, expected="one of " + ", ".join(choices))
        return default
    return value


def check_number(value: Any, path: str, problems: Problems, *, default: float | None = None,
                 minimum: float | None = None, positive: bool = False,
                 allow_inf: bool = False) -> float | None:
    """A finite number (or number expression); ``positive`` means > 0, ``minimum`` >= minimum."""
    if value is None:
        return default
    if isinstance(value, bool):
        problems.add(path, "wrong type", value=value, expected="a number")
        return default
    if isinstance(value, str):
        stripped = value.strip().lower()
        if allow_inf and stripped in ("inf", "+inf", "-inf", ".inf", "-.inf"):
            return -math.inf if stripped.startswith("-") else math.inf
        try:
            value = eval_number(value)
        except ExpressionError as exc:
            problems.add(path, f"not a number ({exc})", value=value,
                         expected="a number or an expression like \"pi/2\"")
            return default
    if not isinstance(value, (int, float)):
        problems.add(path, "wrong type", value=_type_name(value), expected="a number")
        return default
    x = float(value)
    if math.isnan(x) or (math.isinf(x) and not allow_inf):
        problems.add(path, "not finite", value=x, expected="a finite number")
        return default
    if positive and not x > 0.0:
        problems.add(path, "out of range", value=x, expected="a number > 0")
        return default
    if minimum is not None and x < minimum:
        problems.add(path, "out of range", value=x, expected=f"a number >= {minimum}")
        return default
    return x


def check_vector(value: Any, path: str, problems: Problems, *, n: int | None,
                 allow_scalar: bool = False, positive: bool = False, minimum: float | None = None,
                 allow_inf: bool = False, what: str = "entries") -> np.ndarray | None:
    """A list of ``n`` numbers (``n=None``: any length); a scalar is broadcast if allowed.

    Returns a float array, or None after recording a problem.
    """
    if value is None:
        return None
    if isinstance(value, (tuple, np.ndarray)):  # programmatic mappings
        value = np.asarray(value).tolist() if isinstance(value, np.ndarray) else list(value)
    scalar = isinstance(value, (int, float, str)) and not isinstance(value, bool)
    if scalar and allow_scalar:
        x = check_number(value, path, problems, positive=positive, minimum=minimum,
                         allow_inf=allow_inf)
        if x is None:
            return None
        return np.full(n if n is not None else 1, x)
    if not isinstance(value, list):
        expected = f"a list of {n} numbers" if n is not None else "a list of numbers"
        if allow_scalar:
            expected = "a number or " + expected
        problems.add(path, "wrong type", value=_type_name(value) if not scalar else value,
                     expected=expected)
        return None
    if n is not None and len(value) != n:
        problems.add(path, "wrong vector length", value=len(value),
                     expected=f"{n} {what} (one per joint)" if what == "entries" else f"{n} {what}")
        return None
    before = len(problems)
    out = [check_number(v, join_path(path, i), problems, positive=positive, minimum=minimum,
                        allow_inf=allow_inf) for i, v in enumerate(value)]
    if len(problems) != before:
        return None
    return np.array(out, dtype=float)


def check_bool(value: Any, path: str, problems: Problems, *, default: bool) -> bool:
    """A YAML boolean."""
    if value is None:
        return default
    if not isinstance(value, bool):
        problems.add(path, "wrong type", value=value, expected="true or false")
        return default
    return value


# ---------------------------------------------------------------------- reading YAML
def _yaml_lines(node: Any, base: str, out: dict[str, int], problems: Problems) -> None:
    """Record the 1-based line of every YAML path under ``node``; flag duplicate keys."""
    if isinstance(node, yaml.MappingNode):
        seen: set[str] = set()
        for key_node, value_node in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else str(key_node)
            path = join_path(base, key)
            if key in seen:
                problems.add(path, f"duplicate key [line {key_node.start_mark.line + 1}]")
            seen.add(key)
            out.setdefault(path, key_node.start_mark.line + 1)
            _yaml_lines(value_node, path, out, problems)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            path = join_path(base, i)
            out.setdefault(path, item.start_mark.line + 1)
            _yaml_lines(item, path, out, problems)


def parse_yaml(text: str, file: str) -> tuple[Any, dict[str, int], list[ConfigProblem]]:
    """Parse YAML text: (data, {yaml path: line}, problems such as duplicate keys).

    Raises:
        ConfigError: malformed YAML, with the file and the line/column of the yaml error.
    """
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else "unknown"
        what = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(file, [ConfigProblem("<yaml>", f"malformed YAML at {where}: {what}",
                                               value=None)]) from None
    lines: dict[str, int] = {}
    problems = Problems()
    if node is not None:
        _yaml_lines(node, "", lines, problems)
    return data, lines, problems.items


def with_lines(problems: Sequence[ConfigProblem], lines: Mapping[str, int]) -> list[ConfigProblem]:
    """Append ``[line N]`` (of the longest known prefix of each path) to the messages."""
    out = []
    for p in problems:
        path = p.path
        while path and path not in lines:
            cut = max(path.rfind("."), path.rfind("["))
            path = path[:cut] if cut > 0 else ""
        if path and "[line " not in p.message:
            p.message = f"{p.message} [line {lines[path]}]"
        out.append(p)
    return out
