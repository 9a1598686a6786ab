"""User objective: a Python function named by an import path ``"package.module:function"``.

The function is called as ``function(robot, q, **params)`` and returns ``(value, gradient)``:
a float H(q) and an (n,) sequence dH/dq, at the configuration ``q`` the robot was updated to
(the robot's cached kinematics are valid). It is called once per configuration (value and
gradient share the call) and once at construction, to check what it returns.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from controller.errors import InputError
from tasks import _common as c
from tasks.base import CachedObjective


def load_function(path: Any, what: str = "function") -> Callable[..., Any]:
    """Import ``"module:function"`` (dots allowed on both sides); InputError names the path."""
    expected = "an import path 'package.module:function'"
    if not isinstance(path, str) or path.count(":") != 1:
        raise InputError(what, expected, repr(path))
    mod_name, attr = path.split(":")
    if not mod_name or not attr:
        raise InputError(what, expected, repr(path))
    try:
        obj: Any = importlib.import_module(mod_name)
    except ImportError as exc:
        raise InputError(what, expected, repr(path), detail=f"cannot import {mod_name!r}: {exc}") \
            from None
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise InputError(what, expected, repr(path),
                             detail=f"{mod_name!r} has no attribute {attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise InputError(what, "a callable", repr(path), detail=f"{attr!r} is {type(obj).__name__}")
    return obj


class PythonObjective(CachedObjective):
    """``H = weight * value`` from a user function ``function(robot, q, **params)``.

    Args:
        name: label.
        robot: the robot (the function is called once at construction at ``robot.q``).
        function: import path ``"package.module:function"``.
        params: keyword arguments passed to the function (plain YAML values), default none.
        weight: scale of value and gradient, > 0.

    Raises:
        InputError: the path does not import, or the function returns something other than
            ``(finite float, n finite floats)``.
    """

    def __init__(self, name: str, robot: Any, *, function: str,
                 params: Mapping[str, Any] | None = None, weight: float = 1.0) -> None:
        super().__init__(name, robot, weight=c.check_weight(weight))
        if params is not None and not isinstance(params, Mapping):
            raise InputError("params", "a mapping of keyword arguments", repr(params))
        self.path = function
        self._fn = load_function(function)
        self._params = dict(params or {})
        self._n = robot.n
        self._what = "function"  # what a bad return names: the parameter, at construction
        self._evaluate(robot)
        self._what = f"objective {name!r}"

    def _compute(self, robot: Any) -> tuple[float, np.ndarray]:
        """The function's ``(value, gradient)`` at the robot's ``q``, checked (one call)."""
        out = self._fn(robot, robot.q.copy(), **self._params)
        what = self._what
        where = f"{self.path} returned"
        if not isinstance(out, (tuple, list)) or len(out) != 2:
            raise InputError(what, "a function returning a pair (value, gradient)",
                             f"{where} {type(out).__name__}")
        try:
            value = float(out[0])
            grad = np.array(out[1], dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise InputError(what, "a function returning (float, n floats)",
                             f"{where} {out!r:.80}", detail=str(exc)) from None
        if grad.shape != (self._n,):
            raise InputError(what, f"a gradient of {self._n} floats",
                             f"{where} {grad.size} values")
        if not (np.isfinite(value) and np.all(np.isfinite(grad))):
            raise InputError(what, "finite value and gradient", f"{where} NaN or inf")
        return value, grad
