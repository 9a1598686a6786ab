"""The guard: the one check a joint-velocity command passes before it is used or published.

A command ``qdot`` [rad/s or m/s] passes :func:`check_command` when

1. it has the shape of the box, ``(n,)``, and every entry is finite;
2. it is inside the box within ``tol``: its *excess*
   ``max_i max(lower_i - qdot_i, qdot_i - upper_i, 0)`` is at most ``tol``;
3. with ``previous`` and ``max_step`` (the node's second guard: ``max_step = a_max * h``,
   ``h`` the time since ``previous`` was sent, at most the period), no joint changed by more
   than ``max_step + tol`` since ``previous``: its step excess
   ``max_i (|qdot_i - previous_i| - max_step_i)`` is at most ``tol``.

The runtime (:class:`controller.runtime.Controller`, every method output and fallback) and the
node (:class:`controller.node.node.ControlNode`, every published command) call this one
function; :meth:`controller.problem.Box.contains` and :meth:`~controller.problem.Box.violation`
are built on it too.

Fast path: a float array exactly inside the box (and exactly within ``max_step``) passes with
one clip ufunc into a caller's work array and a bytes comparison plus a float sum (~0.5 us for
7 joints), no allocation, or, where :mod:`controller._cycle_kernel` is compiled, one call that
tests every entry (finite, ``lower <= qdot <= upper``); everything else takes the general
path, which decides as the definitions above and says why a command fails.

:class:`CycleResult` is what one guarded control cycle hands back
(:meth:`controller.runtime.Controller.cycle`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from controller.cycle_kernel import KERNEL

if TYPE_CHECKING:
    from controller.problem import Box, Level, Solution, SolutionStatus
    from controller.stack import EvaluatedStack

try:  # the clip ufunc itself, min(max(x, lo), hi) in one call (np.clip adds ~1 us of Python)
    from numpy._core.umath import clip as fast_clip
except ImportError:  # pragma: no cover - numpy without numpy._core
    def fast_clip(x: np.ndarray, lo: np.ndarray, hi: np.ndarray, *,
                  out: np.ndarray) -> np.ndarray:
        """``min(max(x, lo), hi)`` into ``out``."""
        np.maximum(x, lo, out=out)
        return np.minimum(out, hi, out=out)

#: the runtime's default box tolerance and the node's tolerance [rad/s or m/s]
DEFAULT_TOLERANCE = 1e-9
#: the compiled fast test "float64, finite, lower <= qdot <= upper" (None: not compiled)
_inside_box = None if KERNEL is None else KERNEL.inside_box

_FLOAT = np.dtype(float)
_TRUE = b"\x01"
_max_reduce = np.maximum.reduce
_min_reduce = np.minimum.reduce
_INF = math.inf


def all_true(b: np.ndarray) -> bool:
    """``b.all()`` for a boolean array, exactly (hot-path helper).

    Numpy stores True as the byte 1, and a bytes comparison costs ~0.1 us where a ufunc
    reduction costs ~0.6 us.
    """
    return b.tobytes() == _TRUE * b.size


def finite(qdot: np.ndarray) -> bool:
    """True when every entry of the float array ``qdot`` is finite.

    NaN / inf make the Python float sum non-finite (~0.2 us, half a ufunc and reduction);
    only then the exact check runs, so a finite ``qdot`` whose sum overflows still passes.
    """
    return math.isfinite(sum(qdot.tolist())) or all_true(np.isfinite(qdot))


def exactly_inside(qdot: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                   work: np.ndarray) -> bool:
    """True when ``lower <= qdot <= upper`` for every joint (the fast test; see below).

    Clipping into the box leaves such a ``qdot`` unchanged, bit for bit: one clip ufunc into
    the (n,) ``work`` array and a bytes comparison (~0.3 us; two comparisons ~0.6 us). A zero
    at a zero bound may come out of the clip with the other sign: False, and the general path
    decides. A NaN passes a clip unchanged: check :func:`finite` too.
    """
    return fast_clip(qdot, lower, upper, out=work).tobytes() == qdot.tobytes()


def box_excess(qdot: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    """Largest amount by which ``qdot`` leaves ``[lower, upper]`` (0.0 inside) [rad/s or m/s].

    Not meaningful with a NaN entry: NaN propagates through the maximum and compares False,
    so the excess reads 0.0 (check :func:`finite` first, as :func:`check_command` does).
    """
    if all_true(qdot >= lower) and all_true(qdot <= upper):
        return 0.0  # inside (NaN compares False and takes the general path)
    over = lower - qdot
    np.maximum(over, qdot - upper, out=over)
    worst = _max_reduce(over)
    return float(worst) if worst > 0.0 else 0.0


def into_box(qdot: np.ndarray, lower: np.ndarray, upper: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, float, float]:
    """A method's own last step: its point moved into the box, with the margins on the way.

    A solver's point may leave ``[lower, upper]`` by its round-off tolerance; it is clipped
    (projected) into the box then. The margins are what the methods report saturation from.

    Args:
        qdot: (n,) the method's point [rad/s or m/s], finite.
        lower: (n,) lower bounds of the box.
        upper: (n,) upper bounds of the box.

    Returns:
        ``(qdot, margin, closest, raw)``: the point (the input itself when it is inside),
        ``margin`` (n,) the distance of each joint to its nearer bound, ``closest`` its
        minimum (inf for n = 0), and ``raw`` how far the input was outside (0.0 inside).
    """
    margin = qdot - lower
    np.minimum(margin, upper - qdot, out=margin)
    closest = float(_min_reduce(margin, initial=_INF))
    if closest < 0.0:  # project
        qdot = np.minimum(np.maximum(qdot, lower), upper)
        margin = np.minimum(qdot - lower, upper - qdot)
        return qdot, margin, float(_min_reduce(margin, initial=_INF)), -closest
    return qdot, margin, closest, 0.0


def step_excess(qdot: np.ndarray, previous: np.ndarray, max_step: np.ndarray) -> float:
    """Largest excess of a joint-velocity change since ``previous`` over ``max_step``.

    0.0 when every change is within [rad/s or m/s].
    """
    over = np.abs(qdot - previous)
    over -= max_step
    worst = _max_reduce(over)
    return float(worst) if worst > 0.0 else 0.0


class Verdict(NamedTuple):
    """The guard's decision on one command.

    Attributes:
        passed: the command may be used (as it is, or clipped into the box when ``excess``
            is > 0 and within the tolerance).
        excess: its box excess [rad/s or m/s] (0.0 inside; ``inf`` when the command has the
            wrong shape or is not finite); with ``previous``, the step excess when larger.
        reason: why it failed (``""`` when it passed).
    """

    passed: bool
    excess: float
    reason: str


#: the verdict on a command exactly inside the box (and within ``max_step``)
PASSED = Verdict(True, 0.0, "")


def check_command(qdot: Any, lower: np.ndarray, upper: np.ndarray, *,
                  tol: float = DEFAULT_TOLERANCE, previous: np.ndarray | None = None,
                  max_step: np.ndarray | None = None,
                  work: np.ndarray | None = None) -> Verdict:
    """The guard: is ``qdot`` finite, inside the box and within the acceleration step?

    Finite, inside ``[lower, upper]`` within ``tol`` and (with ``previous`` and ``max_step``)
    within ``max_step + tol`` of ``previous``, per joint.

    Args:
        qdot: the command (n,) [rad/s or m/s]; anything array-like (a wrong shape fails).
        lower: (n,) lower bounds of the box [rad/s or m/s] (``-inf`` allowed).
        upper: (n,) upper bounds [rad/s or m/s] (``+inf`` allowed).
        tol: box and step tolerance [rad/s or m/s], >= 0.
        previous: (n,) the previous command, or None (no step check).
        max_step: (n,) the largest change per joint since ``previous`` (``a_max * h``; ``inf``
            allowed), or None (no step check).
        work: an (n,) float scratch array for the fast path (None: general path only).

    Returns:
        :data:`PASSED` (the same object) when ``qdot`` is a float array exactly inside and
        within; else a :class:`Verdict` with its excess and, when it fails, the reason.
    """
    if work is not None and type(qdot) is np.ndarray and (
            _inside_box(qdot, lower, upper) if _inside_box is not None
            else (qdot.dtype is _FLOAT and qdot.shape == lower.shape
                  and exactly_inside(qdot, lower, upper, work) and finite(qdot))):
        if previous is None or max_step is None:
            return PASSED
        np.subtract(qdot, previous, out=work)
        if all_true(np.abs(work, out=work) <= max_step):
            return PASSED
    qdot = np.asarray(qdot, dtype=float)
    if qdot.shape != np.shape(lower):
        return Verdict(False, math.inf, f"qdot of shape {qdot.shape}")
    if not finite(qdot):
        return Verdict(False, math.inf, "non-finite qdot")
    excess = box_excess(qdot, lower, upper)
    if excess > tol:
        return Verdict(False, excess, f"outside the box by {excess:.3g}")
    if previous is not None and max_step is not None:
        step = step_excess(qdot, previous, max_step)
        if step > tol:
            return Verdict(False, max(excess, step),
                           f"a joint velocity changed by {step:.3g} more than a_max * h")
    return Verdict(True, excess, "") if excess else PASSED


class CycleResult(NamedTuple):
    """What one guarded control cycle hands back; immutable.

    Returned by :meth:`Controller.cycle <controller.runtime.Controller.cycle>`.

    Attributes:
        solution: the Solution of the method that passed the guard (its ``qdot`` is finite and
            inside ``box``).
        box: this cycle's joint-velocity box.
        fallback: the name of that method when it is not the configured one (a fallback was
            used), else None.
        errors: ``"method: reason"`` of each rejected attempt, in order.
        raw_violation: box excess of the configured method's raw output [rad/s or m/s];
            ``inf`` when it was not finite, had the wrong shape or the method raised.
        evaluated: the EvaluatedStack of this cycle (levels, box, gradient, weights).
        cycle_time: wall-clock time of the cycle, evaluation to guard [s].
    """

    solution: Solution
    box: Box
    fallback: str | None
    errors: tuple[str, ...]
    raw_violation: float
    evaluated: EvaluatedStack
    cycle_time: float

    @property
    def qdot(self) -> np.ndarray:
        """The guarded command (n,) [rad/s or m/s]."""
        return self.solution.qdot

    @property
    def status(self) -> SolutionStatus | str:
        """The solution's status."""
        return self.solution.status

    @property
    def method(self) -> str:
        """The name of the method whose output was used."""
        return self.solution.method

    @property
    def levels(self) -> list[Level]:
        """The priority levels of this cycle."""
        return self.evaluated.levels
