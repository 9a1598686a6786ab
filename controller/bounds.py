"""The per-cycle joint-velocity box: velocity, position and acceleration limits as one box.

For joint i at position ``q`` [rad or m], with control period ``dt`` [s], velocity limit ``V``,
acceleration limit ``A`` and position limits shrunk by ``margin`` (``q_lo = q_min + margin``,
``q_hi = q_max - margin``), four rules bound ``qdot`` this cycle:

1. velocity:      ``-V <= qdot <= V``
2. position:      ``(q_lo - q)/dt <= qdot <= (q_hi - q)/dt``  (the next position stays in range)
3. braking:       ``-b(q - q_lo) <= qdot <= b(q_hi - q)``: ``b(d)`` is the largest speed from
                  which braking at ``A`` in whole periods (speeds ``v, v - A dt, ...``, each
                  held for ``dt``) stops within the distance ``d``:
                  ``b(d) = A dt (K/2 + x/(K+1))`` with ``x = d / (A dt^2)`` and
                  ``K = floor((sqrt(1 + 8x) - 1) / 2)`` (0 for ``d <= 0``). It is the exact
                  discrete form of ``sqrt(2 A d)`` (smaller by about ``A dt / 2``); it implies
                  rule 2, and it is consistent with rule 4: a command inside this box,
                  integrated over one period, leaves the next cycle's braking bound reachable
                  at acceleration ``A``. So on an arm that follows its commands the rules never
                  conflict.
4. acceleration:  ``qdot_prev - A h <= qdot <= qdot_prev + A h``, ``h`` the real time
                  since the previous command (``0 < h <= dt``; default ``dt``): a command
                  sent less than a period after the previous one may change by ``A h`` only.
                  Rules 2 and 3 keep ``dt`` (they look one period ahead; a next command
                  sooner than that only makes them safer). Rule 3 stays consistent with rule
                  4 at any ``h <= dt``: ``b`` is concave (piecewise linear, slopes
                  ``1/((K+1) dt)`` decreasing), so from ``v <= b(d)``, ``b(d - v h) >= v - A h``
                  holds at ``h = 0`` and ``h = dt``, hence in between.

Rules 3 and 4 need ``a_max``; rule 4 also ``qdot_prev``. The box is never empty: the rules are
applied in the priority order velocity, acceleration, position, braking (1, 4, 2, 3), each one
clipped into the box left by the ones before it (``lower = clip(l_k, lower, upper)``,
``upper = clip(u_k, lower, upper)``). Where a rule does not fit, the box shrinks to the point of
the higher-priority box nearest to it, so:

* velocity limits always hold;
* acceleration limits always hold (for a ``qdot_prev`` inside the velocity limits): a real arm
  faults on a velocity jump, so two consecutive commands never differ by more than ``A h``;
* a joint beyond ``q_hi`` gets ``upper < 0`` (it may only move back; it is sent back at
  ``(q - q_hi)/dt``, capped at V and at the acceleration bound), mirrored below ``q_lo``;
* where the position or braking rule does not fit in the acceleration box (a joint too fast
  near a limit, a measured position past a limit), the acceleration rule wins: the joint brakes
  at ``A``. Such joints are listed in :attr:`CycleBounds.conflicts` for the cycle, so the node
  can report it.

Infinite limits are allowed (no constraint). All operations are vectorised;
:class:`CycleBounds` is built once and fills preallocated arrays every cycle.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from controller.cycle_kernel import KERNEL
from controller.errors import InputError
from controller.guard import fast_clip as _clip
from controller.problem import Box

#: the compiled box of rules 1 and 2, and of rules 1 and 4 (None: not compiled, the ufuncs
#: below run)
_position_box = None if KERNEL is None else KERNEL.position_box
_acceleration_box = None if KERNEL is None else KERNEL.acceleration_box

#: a rule that misses the acceleration box by less than this is not a conflict: rounding
#: [rad/s or m/s]
CONFLICT_TOLERANCE = 1e-9


def _vector(value: Any, n: int | None, what: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(what, "numbers", repr(value)) from None
    if arr.ndim == 0 and n is not None:
        arr = np.full(n, float(arr))
    arr = arr.reshape(-1) if arr.ndim <= 1 else arr
    if arr.ndim != 1 or (n is not None and arr.shape != (n,)):
        raise InputError(what, f"a number or shape ({n},)" if n else "a 1-D vector",
                         f"shape {arr.shape}")
    if np.isnan(arr).any():
        raise InputError(what, "no NaN", arr.tolist())
    return arr


class CycleBounds:
    """The box rules of this module, built once from the limits; :meth:`box` every cycle.

    Args:
        q_min: (n,) lower position limits [rad or m]; ``-inf`` when unlimited.
        q_max: (n,) upper position limits [rad or m]; ``inf`` when unlimited.
        v_max: velocity limits [rad/s or m/s], a number or (n,), > 0 (inf allowed).
        dt: control period [s], > 0.
        a_max: acceleration limits [rad/s^2 or m/s^2], a number or (n,), > 0 (inf allowed),
            or None (no braking or acceleration rule).
        margin: distance kept from the position limits [rad or m], >= 0.

    Raises:
        InputError: a limit has the wrong shape, NaN, a non-positive velocity / acceleration,
            ``q_min > q_max`` once the margin is applied, or a bad ``dt`` / ``margin``.
    """

    def __init__(self, q_min: Any, q_max: Any, v_max: Any, *, dt: float, a_max: Any = None,
                 margin: float = 0.0) -> None:
        lo = _vector(q_min, None, "q_min")
        n = lo.size
        hi = _vector(q_max, n, "q_max")
        dt = float(dt)
        if not np.isfinite(dt) or dt <= 0.0:
            raise InputError("dt", "a finite period > 0 [s]", dt)
        margin = float(margin)
        if not np.isfinite(margin) or margin < 0.0:
            raise InputError("margin", "a finite number >= 0", margin)
        if np.isposinf(lo).any() or np.isneginf(hi).any():
            raise InputError("position limits", "q_min < inf and q_max > -inf",
                             f"q_min {lo.tolist()}, q_max {hi.tolist()}")
        lo, hi = lo + margin, hi - margin
        if (lo > hi).any():
            i = int(np.argmax(lo > hi))
            raise InputError("position limits", "q_min + margin <= q_max - margin",
                             f"joint {i}: [{lo[i]}, {hi[i]}] (margin {margin})")
        v = _vector(v_max, n, "v_max")
        if (v <= 0.0).any():
            raise InputError("v_max", "values > 0 (inf allowed)", v.tolist())
        self.n, self.dt, self.margin = n, dt, margin
        self.q_lo, self.q_hi, self.v_max = lo, hi, v
        # every rule is a (2, n) array: row 0 its lower bounds, row 1 its upper bounds
        self._limits = np.vstack((lo, hi))
        self._inv_dt = 1.0 / dt
        self._inv_dt_array = np.array(self._inv_dt)  # 0-d: no scalar conversion per call
        self._velocity_box = np.vstack((-v, v))  # rule 1 as a (2, n) rule
        # rule 1 as the (2, n) limits of a clip of a (2, n) rule: no broadcast (~0.4 us each)
        self._velocity_box_lower, self._velocity_box_upper = np.vstack((-v, -v)), np.vstack((v, v))
        # rules whose limits are all infinite change nothing: skipped (same numbers)
        self._use_position = bool(np.isfinite(self._limits).any())
        self._use_velocity = bool(np.isfinite(v).any())
        self.a_max: np.ndarray | None = None
        self._use_braking = False
        if a_max is not None:
            a = _vector(a_max, n, "a_max")
            if (a <= 0.0).any():
                raise InputError("a_max", "values > 0 (inf allowed)", a.tolist())
            self.a_max = a
            # braking rule only where A and that limit are finite (never inf * 0)
            free = ~(np.isfinite(a) & np.isfinite(self._limits))
            self._brake_free = free
            self._brake_ref = np.where(free, 0.0, self._limits)
            a_dt = np.where(np.isfinite(a), a, 0.0) * dt
            # y = 2x = 2 d / (A dt^2) from (q - ref): row 0 d = q - q_lo, row 1 d = q_hi - q
            inv = np.where(free, 0.0, 2.0 / np.where(free, 1.0, a_dt * dt))
            self._brake_x = inv * np.array([[1.0], [-1.0]])
            self._brake_step = np.where(free, 0.0, 0.5 * a_dt) * np.array([[-1.0], [1.0]])
            self._brake_k = np.empty((2, n))
            self._brake_k1 = np.empty((2, n))
            self._brake_fill = np.where(free, np.array([[-np.inf], [np.inf]]), 0.0)
            self._use_braking = not bool(free.all())
            self._any_free = bool(free.any())
            self._a_dt = np.vstack((-a * dt, a * dt))
            self._a_unit = np.vstack((-a, a))
            self._a_h = np.empty((2, n))  # rule 4's offsets at a step h < dt
        self._zero = np.array(0.0)
        self._bounds = np.vstack((-v, v))
        self._box = Box(-v, v)
        self._box.lower, self._box.upper = self._bounds[0], self._bounds[1]  # views, filled in place
        self._rule = np.empty((2, n))
        self._rule_lower, self._rule_upper = self._rule[0], self._rule[1]
        #: (2, n) work array, both rows one (n,) vector (q or qdot_prev): the (2, n) rules
        #: are then computed without broadcasting, ~0.3 us less per ufunc (same numbers)
        self._pair = np.empty((2, n))
        self._shape = (n,)
        self._conflict = np.zeros(n, dtype=bool)
        self._far_work = np.zeros((2, n), dtype=bool)
        # rules 2 and 3 cannot bind farther than m = V dt + V^2 / 2A + A dt^2 from a limit
        # (the stop from V in whole periods is shorter); inf V: rule 2 always may
        with np.errstate(divide="ignore", invalid="ignore"):
            m = v * dt
            if self.a_max is not None:
                a_fin = np.isfinite(self.a_max)
                m = m + np.where(a_fin, v * v / (2.0 * np.where(a_fin, self.a_max, 1.0))
                                 + np.where(a_fin, self.a_max, 0.0) * dt * dt, 0.0)
            m = np.where(np.isfinite(v), m * (1.0 + 1e-9) + 1e-12, np.inf)
            self._far_lo = np.where(np.isfinite(lo), lo + m, -np.inf)
            self._far_hi = np.where(np.isfinite(hi), hi - m, np.inf)
        # the braking rule of a finite limit and acceleration contains rule 2 (b(d) <= d / dt,
        # and past the limit, d < 0, it is d / dt itself): rule 2 is computed on its own only
        # when some finite limit has no braking rule
        self._position_alone = self._use_position and not (
            self._use_braking and not bool((self._brake_free & np.isfinite(self._limits)).any()))
        #: joints whose position or braking rule did not fit in the acceleration box in the
        #: last :meth:`box` call (the acceleration rule won there); empty on most cycles
        self.conflicts: tuple[int, ...] = ()

    @classmethod
    def from_robot(cls, robot: Any, *, dt: float, margin: float = 0.0,
                   use_acceleration: bool = True) -> CycleBounds:
        """From a Robot's limits (its acceleration limits unless ``use_acceleration`` is False)."""
        acc = robot.acceleration_limits if use_acceleration else None
        if acc is not None and not np.isfinite(acc).any():
            acc = None
        return cls(robot.lower_position_limits, robot.upper_position_limits,
                   robot.velocity_limits, dt=dt, a_max=acc, margin=margin)

    def _check(self, value: Any, what: str) -> np.ndarray:
        arr = np.asarray(value, dtype=float)
        if arr.shape != self._shape:
            raise InputError(what, f"shape ({self.n},)", f"shape {arr.shape}")
        # NaN / inf make the (Python float) sum non-finite (so does overflow): only then the
        # exact check
        values = arr.tolist()
        if not math.isfinite(sum(values)) and not np.isfinite(arr).all():
            raise InputError(what, "finite values", values)
        return arr

    def _apply(self) -> None:
        """Clip the rule in ``self._rule`` into the current box and make it the box.

        The rule has the lower priority: ``upper = min(max(rule_upper, lower), upper)``, then
        ``lower = min(max(rule_lower, lower), upper)`` in place. For ``rule_lower <= rule_upper``
        (every rule here) this is the row-wise clip of both rows into the old box, to the bit
        (the new upper is never below ``max(rule_lower, lower)``).
        """
        lower, upper = self._box.lower, self._box.upper
        rule_lower, rule_upper = self._rule_lower, self._rule_upper
        np.maximum(rule_upper, lower, out=rule_upper)
        np.minimum(rule_upper, upper, out=upper)
        np.maximum(rule_lower, lower, out=lower)
        np.minimum(lower, upper, out=lower)

    def box(self, q: Any, qdot_prev: Any = None, *, h: float | None = None) -> Box:
        """The box of this cycle at position ``q`` after command ``qdot_prev``.

        Args:
            q: (n,) joint positions [rad or m].
            qdot_prev: (n,) previous joint-velocity command [rad/s or m/s], or None (no
                acceleration rule this cycle).
            h: the time since ``qdot_prev`` was sent [s], ``0 < h <= dt``, for rule 4
                (None: ``dt``).

        Returns:
            The same :class:`Box` object every call, overwritten in place (copy it to keep it).

        Raises:
            InputError: wrong shape or non-finite ``q`` / ``qdot_prev``, or ``h`` not in
                ``(0, dt]``.
        """
        return self._box_at(self._check(q, "q"), qdot_prev, h)

    def _offsets(self, h: float | None) -> np.ndarray:
        """Rule 4's (2, n) offsets ``(-A h, A h)`` (the precomputed ``A dt`` for ``h = dt``)."""
        if h is None or h == self.dt:
            return self._a_dt
        if not (isinstance(h, (int, float)) and 0.0 < h <= self.dt):
            raise InputError("h", f"a step in (0, dt = {self.dt}] [s]", h)
        return np.multiply(self._a_unit, h, out=self._a_h)

    def _box_at(self, q: np.ndarray, qdot_prev: Any = None, h: float | None = None) -> Box:
        """Compute :meth:`box` for a ``q`` the caller has checked: (n,) float, finite.

        The Stack passes ``robot.q``, checked by ``Robot.update``.
        """
        bounds, rule, pair = self._bounds, self._rule, self._pair
        accelerated = qdot_prev is not None and self.a_max is not None
        if self.conflicts:
            self.conflicts = ()
        if accelerated:  # 4. acceleration, clipped into 1. velocity
            a_dt = self._offsets(h)
            # compiled: rules 4 and 1, and whether every joint is far from its limits, in one
            # call, the same numbers (1: far, the box is done; 0: written; -1: declined, e.g.
            # a qdot_prev to refuse: the ufuncs below run)
            compiled = -1 if _acceleration_box is None or not self._use_velocity else \
                _acceleration_box(qdot_prev, q, a_dt, self._velocity_box_lower,
                                  self._velocity_box_upper, self._far_lo, self._far_hi,
                                  self._use_braking, bounds)
            if compiled == 1:  # rules 2-3 cannot bind
                return self._box
            if compiled < 0:
                pair[...] = self._check(qdot_prev, "qdot_prev")
                np.add(pair, a_dt, out=rule)
                if self._use_velocity:
                    _clip(rule, self._velocity_box_lower, self._velocity_box_upper, out=bounds)
                else:
                    bounds[...] = rule
        elif not self._use_braking:  # 2. position clipped into 1. velocity: the whole box
            if not self._use_position:
                bounds[...] = self._velocity_box
                return self._box
            if self._use_velocity and _position_box is not None and _position_box(
                    self._limits, q, self._inv_dt, self._velocity_box_lower,
                    self._velocity_box_upper, bounds):  # the same numbers, in one call
                return self._box
            pair[...] = q
            self._position_rule()
            if self._use_velocity:  # min(max(rule, -V), V)
                _clip(rule, self._velocity_box_lower, self._velocity_box_upper, out=bounds)
            else:
                bounds[...] = rule
            return self._box
        else:
            bounds[...] = self._velocity_box
        if self._use_braking and self._far_from_limits(q):  # rules 2-3 cannot bind
            return self._box
        pair[...] = q  # q in both rows (a copy costs less than a broadcasting ufunc)
        if self._position_alone:  # 2. position, one period ahead
            self._position_rule()
            self._apply()
        if self._use_braking:  # 3. braking distance in whole periods (and 2. where it binds)
            self._braking_rule()
            self._apply()
        # a rule that did not fit the acceleration box collapsed it to a point: only then look
        if accelerated and _any_equal(bounds[0], bounds[1], self._conflict):
            self.conflicts = self._conflicts_at(qdot_prev, a_dt[1])
        return self._box

    def _far_from_limits(self, q: np.ndarray) -> bool:
        """Whether every joint is so far from its limits that rules 2 and 3 cannot bind.

        Far enough means they allow at least the velocity limit (distance >= V dt + V^2 / 2A +
        A dt^2 > the stop from V in whole periods), so they leave the box unchanged, bit for
        bit.
        """
        far = self._far_work
        np.greater(q, self._far_lo, out=far[0])
        np.less(q, self._far_hi, out=far[1])
        return bool(far.all())

    def _position_rule(self) -> None:
        """Rule 2 into ``self._rule`` from ``q`` in ``self._pair``."""
        np.subtract(self._limits, self._pair, out=self._rule)
        np.multiply(self._rule, self._inv_dt_array, out=self._rule)

    def _braking_rule(self) -> None:
        """Rule 3 into ``self._rule`` from ``q`` in ``self._pair``.

        The rows are ``-b(q - q_lo)`` and ``b(q_hi - q)``, ``b(d) = A dt (K + y/(K+1)) / 2``
        with ``y = 2d / (A dt^2)`` and ``K = floor(sqrt(max(y, 0) + 1/4) - 1/2)`` (the module
        doc's form). Past a limit (``y < 0``) ``K = 0`` and ``b = d / dt``: rule 2, sending the
        joint back; that row then wins over the other one where they cross (as rule 2 wins over
        rule 3).
        """
        rule, k, k1 = self._rule, self._brake_k, self._brake_k1
        np.subtract(self._pair, self._brake_ref, out=rule)
        rule *= self._brake_x  # y
        past = None
        if float(rule.min()) < 0.0:  # some joint past a limit (rare): which side, per joint
            past = rule < 0.0
        np.maximum(rule, self._zero, out=k)
        k += 0.25
        np.sqrt(k, out=k)
        k -= 0.5
        np.floor(k, out=k)  # K
        np.add(k, 1.0, out=k1)
        rule /= k1  # y / (K + 1)
        rule += k
        rule *= self._brake_step  # A dt / 2, signed
        if self._any_free:
            np.copyto(rule, self._brake_fill, where=self._brake_free)
        if past is not None:  # past q_hi: lower <= the send-back upper; mirrored below q_lo
            rule[0] = np.where(past[1], np.minimum(rule[0], rule[1]), rule[0])
            rule[1] = np.where(past[0], np.maximum(rule[1], rule[0]), rule[1])

    def _conflicts_at(self, qdot_prev: Any, a_h: np.ndarray) -> tuple[int, ...]:
        """The joints whose rule 2 or 3 misses the acceleration box by more than the tolerance.

        The tolerance is CONFLICT_TOLERANCE; ``q`` is in ``self._pair`` (plain arrays: a rare
        cycle).
        """
        qd = np.asarray(qdot_prev, dtype=float)
        v = self.v_max
        lower = np.clip(qd - a_h, -v, v)
        upper = np.clip(qd + a_h, -v, v)
        conflict = np.zeros(self.n, dtype=bool)
        rules = ([self._position_rule] if self._position_alone else []) + \
            ([self._braking_rule] if self._use_braking else [])
        for make in rules:
            make()
            rule_lower, rule_upper = self._rule[0].copy(), self._rule[1].copy()
            conflict |= (rule_lower - upper > CONFLICT_TOLERANCE) | \
                (lower - rule_upper > CONFLICT_TOLERANCE)
            lower, upper = np.clip(rule_lower, lower, upper), np.clip(rule_upper, lower, upper)
        return tuple(np.flatnonzero(conflict).tolist())


def _any_equal(a: np.ndarray, b: np.ndarray, work: np.ndarray) -> bool:
    """Some ``a[i] == b[i]`` (into the bool ``work``)."""
    np.equal(a, b, out=work)
    return bool(work.any())


def cycle_box(q: Any, *, dt: float, q_min: Any, q_max: Any, v_max: Any, a_max: Any = None,
              qdot_prev: Any = None, margin: float = 0.0, h: float | None = None) -> Box:
    """The joint-velocity box of one cycle (see the module doc for the rules and priorities).

    Args:
        q: (n,) joint positions [rad or m].
        dt: control period [s].
        q_min: (n,) lower position limits [rad or m] (-inf allowed).
        q_max: (n,) upper position limits [rad or m] (inf allowed).
        v_max: velocity limits [rad/s or m/s], number or (n,).
        a_max: acceleration limits [rad/s^2 or m/s^2], number or (n,), or None.
        qdot_prev: (n,) previous command [rad/s or m/s], or None.
        margin: distance kept from the position limits [rad or m].
        h: the time since ``qdot_prev`` was sent [s], in ``(0, dt]`` (None: ``dt``).

    Returns:
        A new :class:`Box` (``lower <= upper`` always). For the hot path build a
        :class:`CycleBounds` once instead.
    """
    box = CycleBounds(q_min, q_max, v_max, dt=dt, a_max=a_max, margin=margin).box(q, qdot_prev, h=h)
    return Box(box.lower, box.upper)
