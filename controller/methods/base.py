"""The method base: a redundancy-resolution method as an object built once with its options.

A method is a :class:`Method` subclass with

* ``name``: its registry name (YAML ``method.name``, ``redctl solve --method``);
* ``levels``: which levels it takes, :attr:`LevelsTaken.ALL` or :attr:`LevelsTaken.PRIMARY`
  (the primary level only, plus the objective gradient; the caller passes ``levels[:1]``);
* ``stateful``: whether it keeps state across cycles (:meth:`Method.reset` forgets it);
* ``weighted``: whether :meth:`Method.solve` takes per-cycle ``weights`` (an SPD matrix);
* ``Options``: a frozen :func:`dataclasses.dataclass` subclass of :class:`MethodOptions`
  whose fields are the method's keyword options, each validated when the options are built
  (an :class:`OptionError` names the option and the value expected);
* :meth:`Method.solve` ``(levels, box, gradient) -> Solution``, which reads the options
  validated at construction and parses nothing per call.

Each method module calls :func:`register` on its class when imported; :func:`method_class`
imports a built-in method's module on first use (``controller.methods.METHOD_MODULES``).
"""

from __future__ import annotations

import dataclasses
import enum
import importlib
import math
import time
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar

import numpy as np

from controller.errors import InputError, RedctlError, UnknownNameError
from controller.linalg import weight_inverse_root
from controller.problem import Box, Level, Solution, finish

if TYPE_CHECKING:
    from typing_extensions import Self

#: method name -> module that registers it when imported (the built-in methods, in the order
#: ``method_names()`` lists them; ``zero``, the end of every fallback chain, is registered
#: here and not listed)
METHOD_MODULES: dict[str, str] = {
    "pinv": "controller.methods.pinv",
    "task_priority": "controller.methods.task_priority",
    "augmented": "controller.methods.augmented",
    "reduced_gradient": "controller.methods.reduced_gradient",
    "sns": "controller.methods.sns",
    "hqp": "controller.methods.hqp",
}
#: the last resort of every fallback chain: hold still (the box point closest to 0)
ZERO = "zero"
#: method name -> class, filled by :func:`register`
REGISTRY: dict[str, type[Method]] = {}


class LevelsTaken(enum.Enum):
    """Which levels of the stack a method is handed."""

    ALL = "all"  #: every level, in priority order
    PRIMARY = "primary"  #: the first (primary) level only, plus the objective gradient


# ---------------------------------------------------------------------- errors
class OptionError(InputError):
    """A method option with a bad value.

    Attributes:
        method: the method's name.
        option: the option's name (its YAML key under ``method.options``).
        expected: what the option accepts; ``got``: the value found (repr).
    """

    def __init__(self, method: str, option: str, expected: str, got: Any) -> None:
        super().__init__(f"{method} option {option!r}", expected, got)
        self.method = method
        self.option = option


class UnknownOptionError(OptionError, UnknownNameError):
    """An option name the method does not know (``known``: the ones it does)."""

    def __init__(self, method: str, option: str, known: Sequence[str]) -> None:
        self.method, self.option = method, option
        self.kind, self.name = f"{method} option", option
        self.known = sorted(str(k) for k in known)
        self.what, self.expected, self.got = (f"{method} option {option!r}",
                                              f"one of {self.known}", "unknown option")
        RedctlError.__init__(self, f"{self.what}: expected {self.expected}, got {self.got}")

    def __str__(self) -> str:
        return str(self.args[0])


# ---------------------------------------------------------------------- options
#: validator of one option: (method, option name, value) -> normalised value; raises
#: OptionError (or another RedctlError, e.g. an UnknownNameError for a backend name)
Check = Callable[[str, str, Any], Any]


def option(default: Any, check: Check | None = None) -> Any:
    """A field of a :class:`MethodOptions` dataclass: its default and its validator.

    The validator runs when the options are built, on values other than the default object
    itself (the defaults are valid by construction).
    """
    return dataclasses.field(default=default, metadata={"check": check})


@dataclasses.dataclass(frozen=True)
class MethodOptions:
    """Base of the frozen option dataclasses; ``method`` names the method in errors."""

    method: ClassVar[str] = "method"

    def __post_init__(self) -> None:
        cls = type(self)
        spec = cls.__dict__.get("_spec_") or cls._build_spec()
        method = cls.method
        for name, default, check in spec[1]:
            value = getattr(self, name)
            if value is not default:
                object.__setattr__(self, name, check(method, name, value))
        self._validate()

    @classmethod
    def _build_spec(cls) -> tuple[tuple[str, ...], tuple[tuple[str, Any, Check], ...]]:
        """The option spec of the class, computed once per class (cached as ``_spec_``).

        Returns:
            (option names, (name, default, validator) of each validated option).
        """
        fields = dataclasses.fields(cls)
        spec = (tuple(f.name for f in fields),
                tuple((f.name, f.default, f.metadata["check"]) for f in fields
                      if f.metadata.get("check")))
        cls._spec_ = spec  # type: ignore[attr-defined]
        return spec

    def _validate(self) -> None:
        """Checks that involve several options (none by default); raise OptionError."""

    @classmethod
    def names(cls) -> list[str]:
        """The option names, in declaration order."""
        return list((cls.__dict__.get("_spec_") or cls._build_spec())[0])

    @classmethod
    def of(cls, options: Mapping[str, Any]) -> Self:
        """The options built from a mapping; an unknown name is an UnknownOptionError."""
        if options:
            known = (cls.__dict__.get("_spec_") or cls._build_spec())[0]
            for key in options:
                if key not in known:
                    raise UnknownOptionError(cls.method, str(key), known)
        return cls(**options)

    @classmethod
    def problems(cls, options: Mapping[str, Any]) -> list[tuple[str | None, RedctlError]]:
        """Every problem of ``options``, each found independently.

        Returns:
            (option name, error) pairs; the name is None for a problem of several options
            together. Empty when ``options`` are valid.
        """
        known = cls.names()
        out: list[tuple[str | None, RedctlError]] = []
        for key, value in options.items():
            if key not in known:
                out.append((str(key), UnknownOptionError(cls.method, str(key), known)))
                continue
            try:
                cls(**{key: value})
            except RedctlError as exc:
                out.append((str(key), exc))
        if not out:
            try:
                cls(**options)
            except RedctlError as exc:
                out.append((getattr(exc, "option", None), exc))
        return out


@dataclasses.dataclass(frozen=True)
class NoOptions(MethodOptions):
    """Options of a method that takes none."""


# ---------------------------------------------------------------------- the method
class Method:
    """A redundancy-resolution method, built once with validated options.

    Args:
        options: an instance of the method's ``Options`` (then no keywords).
        **kwargs: the options as keywords, validated into ``Options`` (unknown names and bad
            values raise :class:`OptionError`, naming the option).

    Attributes:
        options: the frozen, validated options.
    """

    name: ClassVar[str] = ""
    levels: ClassVar[LevelsTaken] = LevelsTaken.ALL
    stateful: ClassVar[bool] = False
    weighted: ClassVar[bool] = False
    Options: ClassVar[type[MethodOptions]] = NoOptions

    def __init__(self, options: MethodOptions | None = None, **kwargs: Any) -> None:
        if options is None:
            options = self.Options.of(kwargs)
        elif kwargs:
            raise TypeError(f"{type(self).__name__}: give options or keywords, not both")
        elif not isinstance(options, self.Options):
            raise InputError(f"{self.name} options", f"a {self.Options.__name__}",
                             type(options).__name__)
        self.options = options

    def solve(self, levels: Sequence[Level], box: Box, gradient: Any = None) -> Solution:
        """One cycle's joint velocity [rad/s] for ``levels`` under ``box``.

        The method ascends the objective ``gradient`` ((n,) or None) where it uses it.
        """
        raise NotImplementedError

    def __call__(self, levels: Sequence[Level], box: Box, *, gradient: Any = None) -> Solution:
        """:meth:`solve` with the free functions' call signature."""
        return self.solve(levels, box, gradient)

    def check(self, levels: Sequence[Level], box: Box) -> None:
        """Raise MethodError (or OptionError) if this method cannot take a stack like ``levels``.

        Only the shape of the stack is checked (equality / inequality rows, sizes); nothing is
        solved. The levels are the ones the method is handed (``levels[:1]`` for a primary-only
        one).
        """

    def reset(self) -> None:
        """Forget what the method remembers across cycles (nothing unless ``stateful``)."""

    def taken(self, levels: Sequence[Level]) -> Sequence[Level]:
        """The levels of the stack this method is handed."""
        return levels[:1] if self.levels is LevelsTaken.PRIMARY else levels

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.options!r})"


# ---------------------------------------------------------------------- registry
_M = TypeVar("_M", bound=type[Method])


def register(cls: _M) -> _M:
    """Add a method class to the registry (used as a decorator by each method module).

    Raises:
        TypeError: no name, or ``Options`` is not a frozen MethodOptions dataclass.
    """
    opts = getattr(cls, "Options", None)
    if not cls.name or not isinstance(cls.name, str):
        raise TypeError(f"{cls.__name__}: a method needs a name")
    if not (isinstance(opts, type) and issubclass(opts, MethodOptions)
            and dataclasses.is_dataclass(opts) and opts.__dataclass_params__.frozen):
        raise TypeError(f"{cls.__name__}.Options must be a frozen MethodOptions dataclass")
    REGISTRY[cls.name] = cls
    return cls


def method_class(name: str) -> type[Method]:
    """The method class called ``name`` (``"zero"`` included).

    Imports a built-in method's module on first use.

    Raises:
        UnknownNameError: an unknown ``name`` (the error lists the known ones).
        ImportError: a built-in method's module does not register ``name``.
    """
    cls = REGISTRY.get(name)
    if cls is not None:
        return cls
    module = METHOD_MODULES.get(name)
    if module is None:
        raise UnknownNameError("method", name, method_names())
    importlib.import_module(module)
    cls = REGISTRY.get(name)
    if cls is None:
        raise ImportError(f"module {module} does not register a method {name!r}")
    return cls


def method_names() -> list[str]:
    """Names of every method, without ``zero``.

    The built-in ones come first, in a fixed order, then any registered since.
    """
    return [*METHOD_MODULES, *(n for n in REGISTRY if n not in METHOD_MODULES and n != ZERO)]


def split_weights(cls: type[Method], options: Mapping[str, Any] | None
                  ) -> tuple[dict[str, Any], Any]:
    """(the keyword options of ``cls.Options``, the weights source left to the caller).

    ``options["weights"]``, when present, is a weights source: ``"inertia"`` (B(q) each
    cycle) or a constant (n,) diagonal / (n, n) matrix. A constant becomes an (n, n) matrix;
    it goes into the options when ``cls.Options`` has a ``weights`` field (validated once,
    there), else it is returned with ``"inertia"`` as the source.
    """
    opts = dict(options or {})
    weights = opts.pop("weights", None)
    if weights is not None and not isinstance(weights, str):
        w = np.array(weights, dtype=float)
        weights = np.diag(w) if w.ndim == 1 else w
        if "weights" in cls.Options.names():
            opts["weights"], weights = weights, None
    return opts, weights


# ---------------------------------------------------------------------- zero and callables
def zero_command(box: Box) -> np.ndarray:
    """The point of ``box`` closest to 0 [rad/s] (0 where the box contains it)."""
    return np.clip(np.zeros(box.n), box.lower, box.upper)


@register
class Zero(Method):
    """Hold still: the point of the box closest to 0 (the end of every fallback chain).

    Each level's scale is 1.0 when that command meets it (to 1e-9), else 0.0.
    """

    name = ZERO

    def solve(self, levels: Sequence[Level], box: Box, gradient: Any = None) -> Solution:
        """The box point closest to 0 [rad/s]; ``gradient`` is not used."""
        t0 = time.perf_counter()
        qdot = zero_command(box)
        return finish(qdot, levels, box, method=ZERO, t0=t0,
                      scales=[0.0 if lev.violation(qdot) > 1e-9 else 1.0 for lev in levels])


@dataclasses.dataclass(frozen=True)
class FunctionOptions(MethodOptions):
    """The keyword options of a :class:`FunctionMethod`, as (name, value) pairs."""

    method: ClassVar[str] = "function method"
    items: tuple[tuple[str, Any], ...] = ()


class FunctionMethod(Method):
    """A callable ``f(levels, box, *, gradient=None, **options) -> Solution`` as a method.

    It wraps a custom method given to the controller directly; it takes every level and any
    per-cycle ``weights`` keyword.

    Args:
        func: the callable; its ``__name__`` becomes the method's name.
        options: keyword options passed on every call (each call gets a fresh dict).
    """

    weighted = True
    Options = FunctionOptions

    def __init__(self, func: Callable[..., Solution], options: Mapping[str, Any] | None = None,
                 ) -> None:
        super().__init__(FunctionOptions(tuple(dict(options or {}).items())))
        self.func = func
        self.name = str(getattr(func, "__name__", "custom"))  # type: ignore[misc]
        self.kwargs = dict(self.options.items)

    def solve(self, levels: Sequence[Level], box: Box, gradient: Any = None, *,
              weights: Any = None) -> Solution:
        """``func(levels, box, gradient=gradient, **options)`` (plus ``weights`` if given)."""
        if weights is not None:
            return self.func(levels, box, gradient=gradient, **self.kwargs, weights=weights)
        if not self.kwargs:
            return self.func(levels, box, gradient=gradient)
        return self.func(levels, box, gradient=gradient, **self.kwargs)


# ---------------------------------------------------------------------- option validators
def _number(method: str, name: str, value: Any, expected: str) -> float:
    if isinstance(value, bool):
        raise OptionError(method, name, expected, repr(value))
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise OptionError(method, name, expected, repr(value)) from None
    if not math.isfinite(x):
        raise OptionError(method, name, expected, repr(value))
    return x


def nonneg(method: str, name: str, value: Any) -> float:
    """A finite float >= 0."""
    x = _number(method, name, value, "a finite number >= 0")
    if x < 0.0:
        raise OptionError(method, name, "a finite number >= 0", repr(value))
    return x


def positive(method: str, name: str, value: Any) -> float:
    """A finite float > 0."""
    x = _number(method, name, value, "a finite number > 0")
    if x <= 0.0:
        raise OptionError(method, name, "a finite number > 0", repr(value))
    return x


def finite(method: str, name: str, value: Any) -> float:
    """Any finite float."""
    return _number(method, name, value, "a finite number")


def unit_interval(method: str, name: str, value: Any) -> float:
    """A float in [0, 1)."""
    x = _number(method, name, value, "a number in [0, 1)")
    if not 0.0 <= x < 1.0:
        raise OptionError(method, name, "a number in [0, 1)", repr(value))
    return x


def boolean(method: str, name: str, value: Any) -> bool:
    """A bool (numpy's included)."""
    if not isinstance(value, (bool, np.bool_)):
        raise OptionError(method, name, "true or false", repr(value))
    return bool(value)


def optional(check: Check) -> Check:
    """None or whatever ``check`` accepts."""
    def _check(method: str, name: str, value: Any) -> Any:
        return None if value is None else check(method, name, value)
    return _check


def choice(*allowed: str) -> Check:
    """One of the given strings."""
    def _check(method: str, name: str, value: Any) -> str:
        if value not in allowed:
            raise OptionError(method, name, f"one of {list(allowed)}", repr(value))
        return str(value)
    return _check


def integer(minimum: int) -> Check:
    """An int >= ``minimum`` (numpy's included, bool refused)."""
    def _check(method: str, name: str, value: Any) -> int:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
            raise OptionError(method, name, f"an int >= {minimum}", repr(value))
        return int(value)
    return _check


def read_only_weights(method: str, name: str, value: Any) -> np.ndarray:
    """An SPD (n, n) matrix or (n,) positive diagonal, as a read-only float array.

    The size is checked against the stack when solving.
    """
    try:
        weight_inverse_root(value, None, what=f"{method} option {name!r}")
    except InputError as exc:
        raise OptionError(method, name, str(exc.expected), exc.got) from None
    arr = np.array(value, dtype=float)
    arr.flags.writeable = False
    return arr


__all__ = [
    "METHOD_MODULES",
    "REGISTRY",
    "ZERO",
    "FunctionMethod",
    "LevelsTaken",
    "Method",
    "MethodOptions",
    "NoOptions",
    "OptionError",
    "UnknownOptionError",
    "Zero",
    "method_class",
    "method_names",
    "option",
    "register",
    "split_weights",
    "zero_command",
]
