"""The data every method shares: priority levels, the joint-velocity box and the solution.

Units: ``qdot`` in rad/s (revolute) or m/s (prismatic); rows of a level are whatever the task
is in (m/s, rad/s, ...). A level is a set of linear rows in qdot: ``lower <= A qdot <= upper``;
an equality level has ``lower == upper == b``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np

from controller.errors import InputError
from controller.guard import all_true as _all_true
from controller.guard import box_excess, check_command

_FLOAT = np.dtype(float)


class SolutionStatus(str, Enum):
    """The status of a :class:`Solution`: a ``str`` whose value is the plain status string.

    A member is equal to its string (``SolutionStatus.OK == "ok"``, same hash), and ``str``,
    ``format``, ``repr``, JSON, CSV and the node's wire show the plain string (``ok``,
    ``'ok'``), exactly as before the enum: only ``type(status)`` tells them apart.
    """

    #: every level met, box respected
    OK = "ok"
    #: the first level was met only in a scaled way (scale < 1), box respected
    SCALED = "scaled"
    #: the first level met in full; a lower level unmet or scaled (strict priorities)
    PARTIAL = "partial"
    #: the raw output leaves the box (pinv family, task priority)
    BOX_VIOLATED = "box_violated"
    #: augmented: rank(J_e) < sum of ranks
    ALGORITHMIC_SINGULARITY = "algorithmic_singularity"
    #: a task Jacobian lost rank (reported, solution still returned)
    SINGULAR = "singular"
    #: the first level could not be met, even scaled (residual > 0 or scale 0)
    INFEASIBLE = "infeasible"
    #: a backend failed: qdot is not to be used
    SOLVER_FAILED = "solver_failed"

    __str__ = str.__str__
    __format__ = str.__format__
    __repr__ = str.__repr__


# The statuses by their module-level names (Solution.status), as before the enum.
OK = SolutionStatus.OK
SCALED = SolutionStatus.SCALED
PARTIAL = SolutionStatus.PARTIAL
BOX_VIOLATED = SolutionStatus.BOX_VIOLATED
ALGORITHMIC_SINGULARITY = SolutionStatus.ALGORITHMIC_SINGULARITY
SINGULAR = SolutionStatus.SINGULAR
INFEASIBLE = SolutionStatus.INFEASIBLE
SOLVER_FAILED = SolutionStatus.SOLVER_FAILED
#: value -> member (a plain status string given to Solution becomes its member)
_STATUS_OF: dict[str, SolutionStatus] = {m.value: m for m in SolutionStatus}


def _as_float_array(value: Any, what: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(what, "a numeric array", type(value).__name__, detail=str(exc)) from None
    return arr


class Level:
    """One priority level: rows ``lower <= A qdot <= upper`` (equality when ``b`` is given).

    Args:
        A: (m, n) matrix of the rows.
        b: (m,) right-hand side of an equality level ``A qdot = b``.
        lower: (m,) lower bounds of an inequality level (``-inf`` allowed).
        upper: (m,) upper bounds of an inequality level (``+inf`` allowed).
        name: a label used in errors, status and tables.
    """

    __slots__ = ("A", "is_equality", "lower", "name", "upper")

    def __init__(
        self,
        A: Any,
        b: Any = None,
        *,
        lower: Any = None,
        upper: Any = None,
        name: str = "",
    ) -> None:
        self.name = str(name)
        label = f"level {self.name!r}" if self.name else "level"
        A_arr = _as_float_array(A, f"{label} A")
        if A_arr.ndim == 1:
            A_arr = A_arr.reshape(1, -1)
        if A_arr.ndim != 2:
            raise InputError(f"{label} A", "a 2-D (m, n) matrix", f"shape {A_arr.shape}")
        m = A_arr.shape[0]
        if not np.all(np.isfinite(A_arr)):
            raise InputError(f"{label} A", "finite entries", "NaN or inf")
        if b is not None:
            if lower is not None or upper is not None:
                raise InputError(label, "either b or lower/upper", "both")
            b_arr = _as_float_array(b, f"{label} b").reshape(-1)
            if b_arr.shape != (m,):
                raise InputError(f"{label} b", f"shape ({m},) to match A {A_arr.shape}",
                                 f"shape {b_arr.shape}")
            if not np.all(np.isfinite(b_arr)):
                raise InputError(f"{label} b", "finite entries", "NaN or inf")
            lo, up = b_arr, b_arr.copy()
            self.is_equality = True
        else:
            lo = np.full(m, -np.inf) if lower is None else _as_float_array(lower, f"{label} lower").reshape(-1)
            up = np.full(m, np.inf) if upper is None else _as_float_array(upper, f"{label} upper").reshape(-1)
            for arr, side in ((lo, "lower"), (up, "upper")):
                if arr.shape != (m,):
                    raise InputError(f"{label} {side}", f"shape ({m},) to match A {A_arr.shape}",
                                     f"shape {arr.shape}")
                if np.any(np.isnan(arr)):
                    raise InputError(f"{label} {side}", "no NaN", "NaN")
            if np.any(lo > up):
                i = int(np.argmax(lo > up))
                raise InputError(f"{label} bounds", "lower <= upper",
                                 f"row {i}: lower {lo[i]} > upper {up[i]}")
            self.is_equality = bool(np.all(lo == up))
        self.A = A_arr
        self.lower = lo
        self.upper = up

    @classmethod
    def _trusted(cls, A: np.ndarray, lower: np.ndarray, upper: np.ndarray, name: str,
                 is_equality: bool) -> Level:
        """A level over the given arrays as they are: no copy, no validation.

        For callers that own and check the arrays themselves (the Stack preallocates them at
        build time and checks the rows every cycle): ``A`` (m, n) float, ``lower`` / ``upper``
        (m,) float, ``lower <= upper``, and ``lower == upper`` when ``is_equality``.
        """
        lev = cls.__new__(cls)
        lev.A, lev.lower, lev.upper = A, lower, upper
        lev.name, lev.is_equality = name, is_equality
        return lev

    @property
    def b(self) -> np.ndarray:
        """Right-hand side of an equality level (``lower``); raises for an inequality level."""
        if not self.is_equality:
            raise InputError(f"level {self.name!r}", "an equality level", "an inequality level")
        return self.lower

    @property
    def m(self) -> int:
        """Number of rows."""
        return self.A.shape[0]

    @property
    def n(self) -> int:
        """Number of joints (columns)."""
        return self.A.shape[1]

    def violation(self, qdot: np.ndarray) -> float:
        """Euclidean norm of the violation of the level's rows by ``qdot``."""
        y = self.A.dot(qdot)
        if self.is_equality:
            d = y - self.lower
        else:
            d = np.maximum(self.lower - y, 0.0)
            d += np.maximum(y - self.upper, 0.0)
        return math.sqrt(float(d.dot(d)))

    def __repr__(self) -> str:
        kind = "eq" if self.is_equality else "ineq"
        return f"Level({self.name!r}, {kind}, A{self.A.shape})"


class Box:
    """Per-joint velocity bounds of this cycle, the hard level 0: ``lower <= qdot <= upper``.

    Args:
        lower: (n,) lower bounds [rad/s or m/s], may be ``-inf``.
        upper: (n,) upper bounds [rad/s or m/s], may be ``+inf``.
    """

    __slots__ = ("lower", "upper")

    def __init__(self, lower: Any, upper: Any) -> None:
        lo = _as_float_array(lower, "box lower").reshape(-1)
        up = _as_float_array(upper, "box upper").reshape(-1)
        if lo.shape != up.shape:
            raise InputError("box", "lower and upper of the same length", f"{lo.shape} and {up.shape}")
        if np.any(np.isnan(lo)) or np.any(np.isnan(up)):
            raise InputError("box", "no NaN", "NaN")
        if np.any(lo > up):
            i = int(np.argmax(lo > up))
            raise InputError("box", "lower <= upper", f"joint {i}: lower {lo[i]} > upper {up[i]}")
        self.lower = lo
        self.upper = up

    @classmethod
    def symmetric(cls, limits: Any) -> Box:
        """``-limits <= qdot <= limits``."""
        v = _as_float_array(limits, "box limits").reshape(-1)
        return cls(-np.abs(v), np.abs(v))

    @classmethod
    def unbounded(cls, n: int) -> Box:
        """A box with no bounds on ``n`` joints."""
        return cls(np.full(n, -np.inf), np.full(n, np.inf))

    @property
    def n(self) -> int:
        """The number of joints."""
        return self.lower.shape[0]

    def violation(self, qdot: np.ndarray) -> float:
        """Largest amount by which ``qdot`` leaves the box [rad/s or m/s].

        0.0 when inside; 0.0 too with a NaN entry (:func:`controller.guard.box_excess`).
        """
        return box_excess(qdot, self.lower, self.upper)

    def contains(self, qdot: np.ndarray, tol: float = 1e-9) -> bool:
        """True when ``qdot`` has the box's shape, is finite and inside the box within ``tol``.

        This is the guard, :func:`controller.guard.check_command`.
        """
        return check_command(qdot, self.lower, self.upper, tol=tol).passed

    def saturated(self, qdot: np.ndarray, tol: float = 1e-9) -> tuple[int, ...]:
        """Indices of joints at (or beyond) a finite bound, within ``tol``."""
        at = (qdot <= self.lower + tol) | (qdot >= self.upper - tol)
        return tuple(np.flatnonzero(at).tolist())

    def __repr__(self) -> str:
        return f"Box(n={self.n})"


@dataclass
class Solution:
    """What every method returns.

    Attributes:
        qdot: (n,) joint velocity [rad/s or m/s].
        scales: one task scale factor per level (1.0 when met unscaled).
        residuals: norm of each level's violation by ``qdot``.
        saturated: joint indices at a bound of the box.
        status: a :class:`SolutionStatus` (a plain status string given here becomes its member;
            another string, e.g. of a custom method, is kept as it is).
        solve_time: wall-clock time of the method [s].
        method: name of the method that produced it.
        ranks: (augmented) rank of each level's Jacobian and, last, of the extended one.
        singular: (augmented) True in an algorithmic singularity.
        info: method-specific extras (chosen minor, iterations, backend, ...).
    """

    qdot: np.ndarray
    scales: list[float]
    residuals: list[float]
    saturated: tuple[int, ...]
    status: SolutionStatus | str
    solve_time: float
    method: str
    ranks: tuple[int, ...] | None = None
    singular: bool | None = None
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        status = self.status
        if type(status) is not SolutionStatus:
            self.status = _STATUS_OF.get(status, status)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready view (lists of floats)."""
        out: dict[str, Any] = {
            "method": self.method,
            "qdot": [float(x) for x in self.qdot],
            "scales": [float(s) for s in self.scales],
            "residuals": [float(r) for r in self.residuals],
            "saturated": [int(i) for i in self.saturated],
            "status": str(self.status),
            "solve_time": float(self.solve_time),
        }
        if self.ranks is not None:
            out["ranks"] = [int(r) for r in self.ranks]
        if self.singular is not None:
            out["singular"] = bool(self.singular)
        return out


def check_stack(levels: Sequence[Level], box: Box, gradient: Any = None, *, method: str = "") -> np.ndarray | None:
    """Validate that every level and the box act on the same number of joints.

    Returns the gradient as a float array (or None). Raises :class:`InputError` naming the
    level and the shapes on a mismatch.
    """
    n = box.n
    for k, lev in enumerate(levels):
        if not isinstance(lev, Level):
            raise InputError(f"levels[{k}]", "a Level", type(lev).__name__)
        if lev.n != n:
            raise InputError(f"level {k} {lev.name!r} A", f"{n} columns (box has {n} joints)",
                             f"shape {lev.A.shape}")
    if gradient is None:
        return None
    if type(gradient) is np.ndarray and gradient.dtype == _FLOAT and gradient.ndim == 1:
        g = gradient  # the stack's own (n,) float array: no conversion
    else:
        g = _as_float_array(gradient, "gradient").reshape(-1)
    if g.shape != (n,):
        raise InputError("gradient", f"shape ({n},)", f"shape {g.shape}")
    if not _all_true(np.isfinite(g)):
        raise InputError("gradient", "finite entries", "NaN or inf")
    return g


def priority_status(unmet_levels: Sequence[int], scales: Sequence[float]) -> str:
    """Status of a strict-priority solution that respects the box.

    ``infeasible`` when the first level is unmet (or scaled to 0), ``scaled`` when the first
    level is met only scaled, ``partial`` when the first level is met in full but a lower level is
    unmet or scaled (normal with strict priorities, e.g. a posture level), ``ok`` otherwise.
    """
    first_scale = scales[0] if len(scales) else 1.0
    if (unmet_levels and unmet_levels[0] == 0) or (len(scales) and first_scale <= 0.0):
        return INFEASIBLE
    if first_scale < 1.0 - 1e-9:
        return SCALED
    if unmet_levels or any(s < 1.0 - 1e-9 for s in scales):
        return PARTIAL
    return OK


def finish(
    qdot: np.ndarray,
    levels: Sequence[Level],
    box: Box,
    *,
    method: str,
    t0: float,
    scales: Sequence[float] | None = None,
    status: str | None = None,
    tol: float = 1e-7,
    **extra: Any,
) -> Solution:
    """Build a :class:`Solution` with residuals, saturation and a default status.

    The default status is ``box_violated`` when ``qdot`` leaves the box by more than ``tol``,
    ``scaled`` when a scale is below 1, ``ok`` otherwise.
    """
    scales_l = [1.0] * len(levels) if scales is None else [float(s) for s in scales]
    residuals = [lev.violation(qdot) for lev in levels]
    if status is None:
        if box.violation(qdot) > tol:
            status = BOX_VIOLATED
        elif any(s < 1.0 - 1e-9 for s in scales_l):
            status = SCALED
        else:
            status = OK
    return Solution(
        qdot=qdot,
        scales=scales_l,
        residuals=residuals,
        saturated=box.saturated(qdot),
        status=status,
        solve_time=time.perf_counter() - t0,
        method=method,
        **extra,
    )
