r"""Reduced Gradient (De Luca-Oriolo) for one equality level ``J qdot = v`` with J (m, n), m < n.

The joints split into ``m`` basic joints ``a`` (a nonsingular m x m minor ``J_a``) and ``n - m``
free joints ``b``; with the permutation T, ``J T = (J_a  J_b)``:

    grad_b H' = [-(J_a^-1 J_b)^T  I] T grad H,    qdot_b = step grad_b H',
    qdot_a    = J_a^-1 (v - J_b qdot_b).

The task is met exactly and H increases along the reduced gradient (no projection matrix, no
pseudoinverse). The minor is the nonsingular one with the largest |det| over all column
subsets (seed Ex. 4: det J_{-1} = -0.866, det J_{-2} = -1.732, det J_{-3} = 0 -> a = (q1, q3)).
A minor is singular when ``|det| <= rcond * sigma_max(J)^m`` (or sigma_max <= atol).

Hysteresis: with ``previous_minor`` and ``hysteresis=h`` the previous minor is kept unless it
became singular or another minor's |det| exceeds its |det| by more than ``100 h`` percent.
:class:`ReducedGradient` (the method object, default hysteresis 0.2) remembers the previous
minor across cycles and counts switches.

Without a nonsingular minor (rank J < m, or a fixed ``minor`` that is singular) the
least-squares pseudoinverse solution ``J^# v`` is returned with status ``singular`` and
``info["fallback"] = "pinv"``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from itertools import combinations
from math import comb
from typing import Any, ClassVar

import numpy as np

from controller.errors import InputError, MethodError
from controller.linalg import _decompose, _svd
from controller.methods._common import done, equality_rows
from controller.methods.base import (
    LevelsTaken,
    Method,
    MethodOptions,
    OptionError,
    finite,
    integer,
    nonneg,
    option,
    register,
    unit_interval,
)
from controller.problem import SINGULAR, Box, Level, Solution, check_stack


def _column_set(method: str, name: str, value: Any) -> tuple[int, ...]:
    """Distinct column indices >= 0, as a sorted tuple.

    Their count and range are checked against the level when solving.
    """
    try:
        cols = tuple(sorted(int(c) for c in value))
    except (TypeError, ValueError):
        raise OptionError(method, name, "distinct column indices >= 0", repr(value)) from None
    if len(set(cols)) != len(cols) or (cols and cols[0] < 0):
        raise OptionError(method, name, "distinct column indices >= 0", repr(value))
    return cols


def _optional_columns(method: str, name: str, value: Any) -> tuple[int, ...] | None:
    return None if value is None else _column_set(method, name, value)


@dataclass(frozen=True)
class ReducedGradientOptions(MethodOptions):
    """Options of :class:`ReducedGradient` (and of :func:`reduced_gradient`).

    Attributes:
        minor: fix the basic columns ``a`` (m distinct 0-based indices), or None.
        hysteresis: keep the previous minor unless another |det| is larger by more than this
            fraction (0.2 = 20 %) or it became singular. The method object's default is 0.2;
            :func:`reduced_gradient` (stateless, ``previous_minor`` given) defaults to 0.0.
        step: gain on the reduced gradient.
        rcond, atol: a minor is singular when ``|det| <= rcond * sigma_max(J)^m``; every minor
            is when ``sigma_max <= atol``.
        max_minors: refuse (MethodError) stacks with more m x m minors.
    """

    method: ClassVar[str] = "reduced_gradient"
    minor: tuple[int, ...] | None = option(None, _optional_columns)
    hysteresis: float = option(0.2, nonneg)
    step: float = option(1.0, finite)
    rcond: float = option(1e-10, unit_interval)
    atol: float = option(1e-12, nonneg)
    max_minors: int = option(10000, integer(1))


#: the stateless function's defaults (no hysteresis unless asked)
_FUNCTION_DEFAULTS = ReducedGradientOptions(hysteresis=0.0)


@lru_cache(maxsize=64)
def _subsets(n: int, m: int) -> tuple[np.ndarray, tuple[tuple[int, ...], ...], dict[tuple[int, ...], int]]:
    """All m-column subsets of range(n), lexicographic: (C(n, m), m) array, tuples, tuple -> row."""
    keys = tuple(combinations(range(n), m))
    return np.array(keys, dtype=np.intp).reshape(-1, m), keys, {k: i for i, k in enumerate(keys)}


def _columns(value: Any, name: str, n: int, m: int) -> tuple[int, ...] | None:
    if value is None:
        return None
    try:
        cols = tuple(sorted(int(c) for c in value))
    except (TypeError, ValueError):
        raise InputError(f"reduced_gradient option {name!r}", f"{m} distinct column indices in [0, {n})",
                         repr(value)) from None
    if len(cols) != m or len(set(cols)) != m or (cols and (cols[0] < 0 or cols[-1] >= n)):
        raise InputError(f"reduced_gradient option {name!r}", f"{m} distinct column indices in [0, {n})",
                         repr(value))
    return cols


def _choose(mag: np.ndarray, index: dict[tuple[int, ...], int], tol: float,
            fixed: tuple[int, ...] | None, previous: tuple[int, ...] | None,
            hysteresis: float) -> int | None:
    """Row of the chosen minor (``mag`` = |det| per subset), or None when it is singular / none is."""
    if fixed is not None:
        i = index[fixed]
        return i if mag[i] > tol else None
    best = int(np.argmax(mag))
    if mag[best] <= tol:
        return None
    if previous is not None:
        p = index[previous]
        if mag[p] > tol and mag[best] <= (1.0 + hysteresis) * mag[p]:
            return p
    return best


def reduced_gradient(levels: Sequence[Level], box: Box, *, gradient: Any = None,
                     previous_minor: Any = None, **options: Any) -> Solution:
    """Reduced Gradient solution of one equality level, maximising H along the free joints.

    Args:
        levels: exactly one equality level of m < n rows.
        box: joint-velocity bounds [rad/s]; only checked, never enforced.
        gradient: (n,) gradient of H(q) to maximise; None gives qdot_b = 0.
        previous_minor: (sequence of m ints | None): the minor used in the last cycle.
        **options: the fields of :class:`ReducedGradientOptions` (``minor``, ``hysteresis``
            (here default 0.0), ``step``, ``rcond``, ``atol``, ``max_minors``).

    Returns:
        Solution (status ``ok``, ``box_violated`` or ``singular``); info: ``determinants``
        {selected columns (sorted 0-based tuple): det}, ``minor`` (selected columns or None),
        ``free`` (columns b), ``switched`` (minor differs from ``previous_minor``),
        ``reduced_gradient`` (grad_b H'), ``fallback`` (None or "pinv"), ``box_violation``.

    Raises:
        MethodError: not exactly one level, an inequality level, m >= n, too many minors.
        InputError: bad shapes or option.
    """
    t0 = time.perf_counter()
    opts = (_FUNCTION_DEFAULTS if not options
            else ReducedGradientOptions.of({"hysteresis": 0.0, **options}))
    return _reduced_gradient(levels, box, gradient, opts, previous_minor, t0)


def _shape(levels: Sequence[Level], opts: ReducedGradientOptions
           ) -> tuple[np.ndarray, np.ndarray, int, int]:
    """(J, v, m, n) of the one equality level; MethodError when the method cannot take it."""
    if len(levels) != 1:
        raise MethodError("reduced_gradient", f"needs exactly one equality level, got {len(levels)} "
                          f"({[lev.name for lev in levels]})")
    ((J, v),) = equality_rows(levels, "reduced_gradient")
    m, n = J.shape
    if not 1 <= m < n:
        raise MethodError("reduced_gradient", f"level {levels[0].name!r} has {m} rows for {n} joints; "
                          "needs 1 <= m < n", level=levels[0].name)
    if comb(n, m) > opts.max_minors:
        raise MethodError("reduced_gradient", f"{comb(n, m)} minors of size {m} in {n} columns exceed "
                          f"max_minors={opts.max_minors}", level=levels[0].name)
    return J, v, m, n


def _reduced_gradient(levels: Sequence[Level], box: Box, gradient: Any,
                      opts: ReducedGradientOptions, previous_minor: Any, t0: float) -> Solution:
    """The reduced-gradient solution with validated options."""
    g = check_stack(levels, box, gradient, method="reduced_gradient")
    J, v, m, n = _shape(levels, opts)
    fixed = _columns(opts.minor, "minor", n, m)
    previous = _columns(previous_minor, "previous_minor", n, m)

    subsets, keys, index = _subsets(n, m)
    dets = np.linalg.det(np.moveaxis(J[:, subsets], 1, 0))
    sigma_max = float(_svd(J, False)[1][0])
    tol = opts.rcond * sigma_max**m
    chosen = None
    if sigma_max > opts.atol:
        chosen = _choose(np.abs(dets), index, tol, fixed, previous, opts.hysteresis)
    info: dict[str, Any] = {"determinants": dict(zip(keys, dets.tolist()))}
    if chosen is None:
        qdot = _decompose(J, opts.rcond, opts.atol, 0.0, None, False).pinv @ v
        info.update(minor=fixed, free=None, switched=False, reduced_gradient=None, fallback="pinv")
        return done(qdot, levels, box, method="reduced_gradient", t0=t0, status=SINGULAR, info=info)

    minor = keys[chosen]
    a = subsets[chosen]
    free = tuple(c for c in range(n) if c not in minor)
    b = np.array(free, dtype=np.intp)
    Ja, Jb = J[:, a], J[:, b]
    X = np.linalg.solve(Ja, np.column_stack((v, Jb)))  # [J_a^-1 v, J_a^-1 J_b]
    if g is None or opts.step == 0.0:
        red = np.zeros(n - m)
    else:
        red = g[b] - X[:, 1:].T @ g[a]
    qdot = np.empty(n)
    qdot[b] = opts.step * red
    qdot[a] = X[:, 0] - X[:, 1:] @ qdot[b]
    info.update(minor=minor, free=free,
                switched=previous is not None and minor != previous, reduced_gradient=red,
                fallback=None)
    return done(qdot, levels, box, method="reduced_gradient", t0=t0, info=info)


@register
class ReducedGradient(Method):
    """Stateful Reduced Gradient: remembers the last minor, applies hysteresis, counts switches.

    Takes the primary level only (plus the objective gradient). Options: the fields of
    :class:`ReducedGradientOptions` (``hysteresis`` default 0.2 = 20 %); the previous minor
    is managed here (``previous_minor`` is not an option).

    Attributes:
        minor: the minor used in the last call (None before the first, or after a fallback).
        switches: number of calls whose minor differed from the previous one.
    """

    name = "reduced_gradient"
    levels = LevelsTaken.PRIMARY
    stateful = True
    Options = ReducedGradientOptions

    def __init__(self, options: ReducedGradientOptions | None = None, **kwargs: Any) -> None:
        super().__init__(options, **kwargs)
        self.hysteresis = self.options.hysteresis
        self.minor: tuple[int, ...] | None = None
        self.switches = 0

    def solve(self, levels: Sequence[Level], box: Box, gradient: Any = None) -> Solution:
        """One cycle: :func:`reduced_gradient` with the remembered minor as ``previous_minor``."""
        t0 = time.perf_counter()
        previous = self.minor
        if previous is not None and levels and (len(previous) != levels[0].m
                                                or previous[-1] >= levels[0].n):
            previous = None  # the task or the robot changed size: start afresh
        sol = _reduced_gradient(levels, box, gradient, self.options, previous, t0)
        if sol.info["switched"]:
            self.switches += 1
        self.minor = sol.info["minor"] if sol.info["fallback"] is None else None
        return sol

    def check(self, levels: Sequence[Level], box: Box) -> None:
        """Raise MethodError unless ``levels`` is one equality level this method can take.

        The level needs 1 <= m < n rows and at most ``max_minors`` m x m minors; a fixed
        ``minor`` option must hold m column indices in [0, n) (else InputError).
        """
        _, _, m, n = _shape(levels, self.options)
        _columns(self.options.minor, "minor", n, m)

    def reset(self) -> None:
        """Forget the previous minor and the switch count."""
        self.minor = None
        self.switches = 0
