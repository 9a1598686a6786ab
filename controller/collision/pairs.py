"""The results of the distance queries.

One pair (:class:`PairDistance`), a cycle's nearest pairs as arrays (:class:`NearPairs`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class PairDistance(NamedTuple):
    """One pair's distance at the robot's last update.

    Attributes:
        pair: index of the pair in :attr:`CollisionScene.pairs`.
        distance: signed distance [m], paddings taken off (< 0: overlapping).
        point_a, point_b: witness points [m, world] on body a and body b.
        normal: (3,) unit vector from body a towards body b [world].
    """

    pair: int
    distance: float
    point_a: np.ndarray
    point_b: np.ndarray
    normal: np.ndarray


class NearPairs(NamedTuple):
    """The pairs closer than a threshold at the robot's last update, nearest first (arrays).

    Attributes:
        pair: (k,) indices in :attr:`CollisionScene.pairs`.
        distance: (k,) signed distances [m], paddings taken off (< 0: overlapping).
        points: (k, 2, 3) witness points [m, world]: ``points[:, 0]`` on body a,
            ``points[:, 1]`` on body b.
        normal: (k, 3) unit vectors from body a towards body b [world].
    """

    pair: np.ndarray
    distance: np.ndarray
    points: np.ndarray
    normal: np.ndarray

    @property
    def point_a(self) -> np.ndarray:
        """(k, 3) witness points on body a [m, world]."""
        return self.points[:, 0]

    @property
    def point_b(self) -> np.ndarray:
        """(k, 3) witness points on body b [m, world]."""
        return self.points[:, 1]

    @classmethod
    def from_list(cls, found: list[PairDistance]) -> NearPairs:
        """The arrays of a list of :class:`PairDistance`."""
        if not found:
            return NO_PAIRS
        return cls(np.array([f.pair for f in found]), np.array([f.distance for f in found]),
                   np.array([(f.point_a, f.point_b) for f in found]),
                   np.array([f.normal for f in found]))

    def as_list(self) -> list[PairDistance]:
        """One :class:`PairDistance` per pair (copies of the rows)."""
        return [PairDistance(k, d, pa.copy(), pb.copy(), n.copy())
                for k, d, pa, pb, n in zip(self.pair.tolist(), self.distance.tolist(),
                                           self.point_a, self.point_b, self.normal)]


def _frozen(shape: tuple, dtype: type = float) -> np.ndarray:
    out = np.zeros(shape, dtype=dtype)
    out.flags.writeable = False
    return out


#: no pair (read-only arrays)
NO_PAIRS = NearPairs(_frozen((0,), int), _frozen((0,)), _frozen((0, 2, 3)), _frozen((0, 3)))
