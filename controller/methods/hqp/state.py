"""The values the HQP cascade hands around: a snapshot of its state, a pending closed-form
level and the hand-over from the compiled closed form to the cascade.

This module imports nothing of the package, so that the compiled kernel (``_kernel.pyx``)
can import :class:`Resume` while the package is being imported.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np


class Snapshot(NamedTuple):
    """The cascade's point and freedom at one moment (to go back to).

    Attributes:
        x: (n,) the current point [rad/s].
        Z: (n, r) orthonormal basis of the freedom left (None: every joint).
        at_origin: True when ``x`` is exactly 0.
    """

    x: np.ndarray
    Z: np.ndarray | None
    at_origin: bool


class Pending(NamedTuple):
    """A level the optimistic run solved in closed form, not yet checked against the box.

    Attributes:
        level: the level's index, or ``"final"`` for the final (min-norm) level.
        before: the cascade's :class:`Snapshot` before the level.
        rs: the level's :class:`~controller.methods.hqp.rowspace.RowSpace` (None: final).
        rhs: its right-hand side in the freedom (None: final).
        after: (n,) the point the level's closed form gives [rad/s].
    """

    level: int | str
    before: Snapshot
    rs: Any
    rhs: np.ndarray | None
    after: np.ndarray


class Resume(NamedTuple):
    """Where the general cascade takes over when the closed form leaves the box.

    Attributes:
        level: index of the first level whose closed-form point leaves the box (that level
            is solved by its QP), or ``len(levels)`` when only the final point does.
        x: (n,) the point before that level [rad/s]; Z: its freedom (None: every joint).
        at_origin: True when ``x`` is exactly 0.
    """

    level: int
    x: np.ndarray
    Z: np.ndarray | None
    at_origin: bool
