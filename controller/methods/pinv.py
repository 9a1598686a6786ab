r"""Pseudoinverse family: plain, damped and weighted pseudoinverse of the stacked equality levels.

``qdot = J^# b + step (I - J^# J) grad H`` with ``J``, ``b`` all equality levels stacked.
Priorities are flattened: every level counts the same (least squares over all rows).
The box is *not* enforced: the raw output is returned and flagged ``box_violated`` when it
leaves the box (seed Ex. 3: 4R at q = 0 gives qdot_3 = 1.3333 > V_3 = 1).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from controller.linalg import _decompose, weight_inverse_root
from controller.methods._common import LeastSquaresOptions, done, equality_rows, stack
from controller.methods.base import Method, option, optional, read_only_weights, register
from controller.problem import Box, Level, Solution, check_stack


@dataclass(frozen=True)
class PinvOptions(LeastSquaresOptions):
    """Options of :func:`pinv`: those of the pseudoinverse methods, and the weights.

    See :class:`~controller.methods._common.LeastSquaresOptions` (``damping``, ``eps``,
    ``step``, ``rcond``, ``atol``).

    Attributes:
        weights: SPD (n, n) matrix (e.g. the inertia matrix) or (n,) positive diagonal W:
            minimises ``qdot^T W qdot``; the gradient then goes through the W-weighted
            projector ``I - J_W^# J``. None: unweighted.
    """

    method: ClassVar[str] = "pinv"
    weights: np.ndarray | None = option(None, optional(read_only_weights))


_DEFAULTS = PinvOptions()


def _pinv(levels: Sequence[Level], box: Box, gradient: Any, opts: PinvOptions, weights: Any,
          t0: float, S: np.ndarray | None = None) -> Solution:
    """The pinv solution with validated options.

    ``S`` is the inverse root of ``weights`` when the caller has it (else it is computed here).
    """
    g = check_stack(levels, box, gradient, method="pinv")
    n = box.n
    J, b = stack(equality_rows(levels, "pinv"), n)
    if weights is not None:
        if S is None:
            S = weight_inverse_root(weights, n, what="pinv option 'weights'")
        dec = _decompose(J @ S, opts.rcond, opts.atol, opts.damping, opts.eps, False)
        Jp = S @ dec.pinv
    else:
        dec = _decompose(J, opts.rcond, opts.atol, opts.damping, opts.eps, False)
        Jp = dec.pinv
    qdot = Jp @ b
    if g is not None and opts.step != 0.0:
        qdot += opts.step * (g - Jp @ (J @ g))
    info = {"rank": dec.rank, "damping_sq": dec.damping_sq,
            "weighted": weights is not None}
    return done(qdot, levels, box, method="pinv", t0=t0, info=info)


def pinv(levels: Sequence[Level], box: Box, *, gradient: Any = None, **options: Any) -> Solution:
    """Pseudoinverse solution of all equality levels stacked, plus the projected gradient.

    Args:
        levels: equality levels, priority order (flattened: all rows are weighted alike).
        box: joint-velocity bounds [rad/s]; only checked, never enforced.
        gradient: (n,) gradient of H(q) to maximise; projected in the null space of J.
        **options: the fields of :class:`PinvOptions` (``damping``, ``eps``, ``weights``,
            ``step``, ``rcond``, ``atol``).

    Returns:
        Solution with status ``box_violated`` or ``ok``; info: ``rank`` of J (of ``J W^{-1/2}``
        when weighted), ``damping_sq`` (applied lambda^2), ``box_violation`` [rad/s].

    Raises:
        MethodError: an inequality level. InputError: bad shapes, option or weights.
    """
    t0 = time.perf_counter()
    opts = PinvOptions.of(options) if options else _DEFAULTS
    return _pinv(levels, box, gradient, opts, opts.weights, t0)


@register
class Pinv(Method):
    """:func:`pinv` as a method object.

    ``solve`` also takes per-cycle ``weights``; they replace ``options.weights`` for that call.
    """

    name = "pinv"
    weighted = True
    Options = PinvOptions

    def __init__(self, options: PinvOptions | None = None, **kwargs: Any) -> None:
        super().__init__(options, **kwargs)
        self._roots: dict[int, np.ndarray] = {}  # n -> inverse root of options.weights

    def solve(self, levels: Sequence[Level], box: Box, gradient: Any = None, *,
              weights: Any = None) -> Solution:
        """The :func:`pinv` solution (``weights``: this cycle's W, or None for the options')."""
        t0 = time.perf_counter()
        opts = self.options
        if weights is not None or opts.weights is None:
            return _pinv(levels, box, gradient, opts, weights, t0)
        n = box.n
        S = self._roots.get(n)
        if S is None:
            S = self._roots[n] = weight_inverse_root(opts.weights, n, what="pinv option 'weights'")
        return _pinv(levels, box, gradient, opts, opts.weights, t0, S)

    def check(self, levels: Sequence[Level], box: Box) -> None:
        """Equality levels only; constant weights of the box's size."""
        equality_rows(levels, "pinv")
        if self.options.weights is not None:
            weight_inverse_root(self.options.weights, box.n, what="pinv option 'weights'")
