"""The ``method:`` section: the method, its options, its weights, the fallback chain.

:func:`build_method_choice` checks the names and every option against the method's
``Options`` dataclass (:mod:`controller.methods.base`), each bad one at its YAML path;
:func:`check_chain` then asks every method of the chain, built once from its options, whether
it can take the configured stack (nothing is solved).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from controller.config.schema import (
    Problems,
    check_list,
    check_mapping,
    check_str,
    check_vector,
    join_path,
    numbers_in,
)
from controller.errors import InputError, MethodError, RedctlError
from controller.methods import (
    ZERO,
    OptionError,
    UnknownOptionError,
    method_class,
    method_names,
    split_weights,
)
from controller.qp import installed_backends as _installed_backends
from controller.robot import Robot
from controller.stack import Stack

METHOD_KEYS = ("name", "options", "fallback")
DEFAULT_METHOD = "hqp"


@dataclass(frozen=True)
class MethodChoice:
    """The validated ``method:`` section.

    Attributes:
        name: the method's name.
        options: its options (numbers parsed), without ``weights``.
        weights: the weights source: None, ``"inertia"``, or a constant (n,) diagonal / (n, n)
            matrix given as lists (the stack holds it).
        fallback: the fallback chain, always ending with ``"zero"``.
        fallback_options: options of each fallback, by name (``weights`` included).
    """

    name: str
    options: dict[str, Any] = field(default_factory=dict)
    weights: Any = None
    fallback: list[str] = field(default_factory=lambda: [ZERO])
    fallback_options: dict[str, dict[str, Any]] = field(default_factory=lambda: {ZERO: {}})


def installed_backends() -> list[str]:
    """Names of the installed QP backends (``controller.qp.installed_backends()``)."""
    return list(_installed_backends())


def build_method_choice(value: Any, n: int | None, problems: Problems) -> MethodChoice:
    """The ``method:`` section checked: a method name, or ``{name, options, fallback}``.

    Args:
        value: the raw section (None: hqp without options).
        n: the robot's joint count (the size of constant weights), None when unknown.
        problems: collects every problem, at its YAML path (``method.fallback[1].options.tol``).
    """
    p = problems
    if isinstance(value, str):
        value = {"name": value}
    sec = check_mapping(value, "method", p, allowed=METHOD_KEYS)
    known = method_names()
    name = check_str(sec.get("name"), "method.name", p, default=DEFAULT_METHOD,
                     choices=known, kind="method")
    options = numbers_in(check_mapping(sec.get("options"), "method.options", p, allowed=None))
    weights = options.pop("weights", None)
    check_weights(weights, "method.options.weights", n, p)
    check_options(name, options, "method.options", "method.name", n, p, weights=weights)
    fallback, fb_options = [], {}
    entries = check_list(sec.get("fallback"), "method.fallback", p,
                         what="a list of method names")
    for i, entry in enumerate(entries):
        path = f"method.fallback[{i}]"
        opts: dict[str, Any] = {}
        if isinstance(entry, Mapping):
            entry = check_mapping(entry, path, p, allowed=("name", "options"), required=("name",))
            opts = numbers_in(check_mapping(entry.get("options"), f"{path}.options", p,
                                            allowed=None))
            entry = entry.get("name")
            path = f"{path}.name"
        fb = check_str(entry, path, p, choices=[*known, ZERO], kind="fallback method")
        if fb is None:
            continue
        if fb != ZERO:
            check_options(fb, opts, f"method.fallback[{i}].options", path, n, p, weights=None)
        fallback.append(fb)
        fb_options[fb] = opts
    if ZERO not in fallback:
        fallback.append(ZERO)
        fb_options[ZERO] = {}
    return MethodChoice(name=name or DEFAULT_METHOD, options=options, weights=weights,
                        fallback=fallback, fallback_options=fb_options)


def check_weights(weights: Any, path: str, n: int | None, problems: Problems) -> None:
    """A weights source: ``"inertia"``, n positive numbers (a diagonal) or an n x n matrix."""
    p = problems
    if weights is None or weights == "inertia":
        return
    if isinstance(weights, list) and weights and isinstance(weights[0], list):
        if n is not None and len(weights) != n:
            p.add(path, "wrong matrix size", value=len(weights), expected=f"{n} rows of {n}")
        for r, row in enumerate(weights):
            check_vector(row, f"{path}[{r}]", p, n=n)
        return
    if isinstance(weights, list):
        check_vector(weights, path, p, n=n, positive=True)
        return
    p.add(path, "wrong type", value=weights,
          expected="'inertia', a list of n positive numbers or an n x n matrix")


def check_options(name: str | None, options: Mapping[str, Any], path: str, name_path: str,
                  n: int | None, problems: Problems, *, weights: Any) -> None:
    """Report every bad option of the method ``name`` at ``<path>.<key>``.

    The options are checked by the method's ``Options`` dataclass (the key it names); a
    ``backend`` against the installed QP backends; ``weights`` (the method's, or a
    fallback's own in ``options``) against whether the method takes weights. A method whose
    module cannot be imported is reported at ``name_path``.
    """
    p = problems
    if name is None:
        return
    opts = dict(options)
    if "backend" in opts:
        before = len(p)
        check_str(opts["backend"], f"{path}.backend", p, choices=installed_backends(),
                  kind="QP backend (installed)")
        if len(p) != before:
            del opts["backend"]  # reported: the other options may hold more errors
    try:
        cls = method_class(name)
    except ImportError as exc:  # the method's module is missing from this installation
        p.add(name_path, f"method not available: {exc}", value=name)
        return
    allowed = ", ".join(cls.Options.names())
    if weights is None and "weights" in opts and cls.weighted:  # a fallback's own weights
        weights = opts.pop("weights")
        check_weights(weights, join_path(path, "weights"), n, p)
    for key, exc in cls.Options.problems(opts):
        where = path if key is None else join_path(path, key)
        if isinstance(exc, UnknownOptionError):
            p.add(where, "unknown option", value=key,
                  expected=f"one of {allowed} for method {name}")
        else:
            p.error(where, exc)
    if weights is not None and not cls.weighted:
        p.add(join_path(path, "weights"), f"method {name} takes no weights", value=weights,
              expected=f"one of {allowed}")


def check_chain(choice: MethodChoice, stack: Stack, robot: Robot, q0: np.ndarray | None,
                problems: Problems) -> None:
    """Ask every method of the chain whether it can take a stack of this shape.

    The stack is evaluated once (at ``q0``, else the robot's neutral q); each method is
    built from its validated options and its :meth:`~controller.methods.base.Method.check`
    called on the levels it takes (nothing is solved).
    """
    p = problems
    q = q0 if q0 is not None else robot.q.copy()
    try:
        ev = stack.evaluate(q)
    except RedctlError as exc:
        p.add("q0" if q0 is not None else "stack", f"the stack does not evaluate: {exc}")
        return
    chain = [(choice.name, "method", choice.options)]
    chain += [(fb, f"method.fallback[{i}]", choice.fallback_options.get(fb, {}))
              for i, fb in enumerate(choice.fallback) if fb != ZERO]
    for name, path, options in chain:
        try:
            cls = method_class(name)
            opts, _ = split_weights(cls, options)
            obj = cls(cls.Options.of(opts))
            obj.check(obj.taken(ev.levels), ev.box)
        except OptionError as exc:
            p.add(f"{path}.options.{exc.option}", str(exc))
        except (MethodError, InputError) as exc:
            unequal = [lev.name for lev in ev.levels if not lev.is_equality]
            hint = f" (inequality levels {unequal}, e.g. collision, need method hqp)" \
                if unequal and "use hqp" not in str(exc) else ""
            p.add(f"{path}.name" if path == "method" else path,
                  f"method {name} cannot solve this stack: {exc}{hint}")
