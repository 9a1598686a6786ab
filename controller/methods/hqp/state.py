"""The values the HQP cascade hands around.

The label of a QP, a snapshot of the cascade's state, a pending closed-form level and the
hand-over from the compiled closed form to the cascade.

This module imports nothing of the package, so that the compiled kernel (``_kernel.pyx``)
can import :class:`Resume` while the package is being imported.
"""

from __future__ import annotations

from typing import Any, NamedTuple, Union

import numpy as np

#: a label as ``Solution.info["qp_levels"]``, ``info["failed_level"]`` and
#: ``SolverError.level`` report it: a level's index, ``"final"``, or ``(step, inner label)``
PublicLabel = Union[int, str, tuple[str, Any]]  # noqa: UP007 (a runtime alias, Python 3.10)


class LevelLabel:
    """Which QP of the cascade a QP is: a level's, the final level's, or a step of one.

    An immutable value, compared by ``(kind, index)``; :meth:`level` and :meth:`step` hand out
    one shared object per label (the cascade labels every QP it makes: no allocation per
    cycle), and :attr:`public` is computed once.

    Attributes:
        kind: ``"level"`` (``index``: the level's index in the stack), ``"final"`` (the last,
            min-norm or closest-to-target level; ``index`` None), or a step of another QP
            (``index``: that QP's label): ``"exact"`` (the refinement of an equality level on
            its least-squares set), ``"slack"`` (the slack phase of an inequality level),
            ``"scale"`` (the scale of a scaled level), ``"retry"`` (a QP given once more with
            a wider margin), ``"highs"`` (a scale step solved as an LP by HiGHS).
        index: see ``kind``.
        public: the label as the Solution and the errors report it: ``k``, ``"final"``, or
            ``(step, inner)`` (e.g. ``("exact", 2)``, ``("highs", ("scale", 0))``).
    """

    __slots__ = ("_steps", "index", "kind", "public")

    kind: str
    index: int | LevelLabel | None
    public: PublicLabel

    def __init__(self, kind: str, index: int | LevelLabel | None = None) -> None:
        if kind == "level":
            public: PublicLabel = index
        elif kind == "final":
            public = "final"
        else:
            public = (kind, index.public)
        set_ = object.__setattr__
        set_(self, "kind", kind)
        set_(self, "index", index)
        set_(self, "public", public)
        set_(self, "_steps", {})

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"LevelLabel is immutable (cannot set {name!r})")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, LevelLabel):
            return NotImplemented
        return self.kind == other.kind and self.index == other.index

    def __hash__(self) -> int:
        return hash((self.kind, self.index))

    def __repr__(self) -> str:
        return f"LevelLabel({self.kind!r}, {self.index!r})"

    @staticmethod
    def level(k: int) -> LevelLabel:
        """The label of level ``k``'s own QP."""
        label = _LEVELS.get(k)
        if label is None:
            label = _LEVELS[k] = LevelLabel("level", k)
        return label

    def step(self, kind: str) -> LevelLabel:
        """The label of the step ``kind`` (``"exact"``, ``"slack"``, ...) of this QP."""
        label = self._steps.get(kind)
        if label is None:
            label = self._steps[kind] = LevelLabel(kind, self)
        return label


#: the shared labels of the levels' own QPs, by index
_LEVELS: dict[int, LevelLabel] = {}

#: the label of the final level's QP
FINAL = LevelLabel("final")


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
        level: the level's label (:data:`FINAL` for the final, min-norm level).
        before: the cascade's :class:`Snapshot` before the level.
        rs: the level's :class:`~controller.methods.hqp.rowspace.RowSpace` (None: final).
        rhs: its right-hand side in the freedom (None: final).
        after: (n,) the point the level's closed form gives [rad/s].
    """

    level: LevelLabel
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
