"""Trigonometric objective: a weighted sum of ``sin^2 q_j`` / ``cos^2 q_j`` terms.

``H(q) = sum_t weight_t * fn_t(q_{joint_t})`` with ``fn`` ``sin2`` (``sin^2 q``, derivative
``sin 2q``) or ``cos2`` (``cos^2 q``, derivative ``-sin 2q``). The seed's
``H = sin^2 q2 + sin^2 q3`` is ``terms: [{joint: 2, fn: sin2}, {joint: 3, fn: sin2}]``, gradient
``(0, sin 2q2, sin 2q3)``. Joints are 1-based numbers (``2`` is q2) or joint names.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from controller.errors import InputError
from tasks import _common as c
from tasks.base import Objective

FUNCTIONS = ("sin2", "cos2")
_KEYS = ("joint", "fn", "weight")


class TrigSumObjective(Objective):
    """``H = weight * sum_t w_t fn_t(q_j)`` (to maximise), dimensionless.

    Args:
        name: label.
        robot: the robot.
        terms: non-empty list of ``{joint: <1-based number or name>, fn: "sin2" | "cos2",
            weight: <number, default 1>}``.
        weight: overall scale, > 0.
    """

    def __init__(self, name: str, robot: Any, *, terms: Sequence[Mapping[str, Any]],
                 weight: float = 1.0) -> None:
        super().__init__(name, weight=c.check_weight(weight))
        if isinstance(terms, (str, Mapping)) or not isinstance(terms, Sequence) or not terms:
            raise InputError("terms", "a non-empty list of {joint, fn, weight}", repr(terms))
        idx, sign, w = [], [], []
        for k, term in enumerate(terms):
            where = f"terms[{k}]"
            if not isinstance(term, Mapping):
                raise InputError(where, "a mapping {joint, fn, weight}", repr(term))
            unknown = sorted(set(map(str, term)) - set(_KEYS))
            if unknown:
                raise InputError(f"{where}.{unknown[0]}", f"one of the keys {list(_KEYS)}",
                                 repr(unknown[0]))
            for key in ("joint", "fn"):
                if key not in term:
                    raise InputError(f"{where}.{key}", "a value (required)", "missing")
            idx.append(c.joint_index(robot, term["joint"], f"{where}.joint"))
            if term["fn"] not in FUNCTIONS:
                raise InputError(f"{where}.fn", f"one of {list(FUNCTIONS)}", repr(term["fn"]))
            sign.append(1.0 if term["fn"] == "sin2" else -1.0)
            w.append(c.number(term.get("weight", 1.0), f"{where}.weight"))
        self._idx = np.array(idx, dtype=np.intp)
        self._sign = np.array(sign)
        self._w = self.weight * np.array(w)
        self._ws = self._w * self._sign
        self._is_cos = self._sign < 0.0
        self._n = robot.n

    def value(self, robot: Any) -> float:
        """H at the robot's current configuration: the weighted sum of the terms."""
        s2 = np.sin(robot.q[self._idx]) ** 2
        return float(self._w @ np.where(self._is_cos, 1.0 - s2, s2))

    def gradient(self, robot: Any) -> np.ndarray:
        """Return dH/dq [1/rad], a new (n,) array.

        Each term adds ``weight * w_t * sin 2q_j`` (``sin2``) or ``-weight * w_t * sin 2q_j``
        (``cos2``) at its joint; joints without a term are 0.
        """
        g = np.zeros(self._n)
        np.add.at(g, self._idx, self._ws * np.sin(2.0 * robot.q[self._idx]))
        return g
