"""What a scene is made of: plain, frozen data (frames, bars, obstacles, the scene itself).

:class:`~controller.view.scene.SceneModel` builds a :class:`Scene`; the renderer draws it and
the tests read it. :func:`obstacles_from_config` is the hook of the collision feature: it
reads a YAML ``obstacles:`` list of spheres and boxes when there is one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class FramePose:
    """A task frame's pose in the world.

    Attributes:
        frame: frame name. role: ``"actual"`` or ``"target"``.
        rotation: (3, 3). position: (3,) [m].
        tasks: the tasks on this frame (for the label).
    """

    frame: str
    role: str
    rotation: np.ndarray
    position: np.ndarray
    tasks: tuple[str, ...] = ()


@dataclass(frozen=True)
class JointBar:
    """One joint's last commanded velocity against the cycle's box.

    Attributes:
        joint: joint name. unit: ``rad/s`` or ``m/s``.
        value: commanded velocity. lower, upper: the cycle's box. limit: velocity limit V
            (the bar's full scale is [-V, V]). All in ``unit``.
        saturated: the joint is at a bound of the box (within 1e-9, ``Box.saturated``: the
            node's rule for its status ``saturated``); without the exact box, the status of
            the same cycle says it.
    """

    joint: str
    unit: str
    value: float
    lower: float
    upper: float
    limit: float
    saturated: bool


@dataclass(frozen=True)
class Obstacle:
    """A sphere or box drawn in the scene (the hook of the collision feature).

    Attributes:
        name: obstacle name. shape: ``"sphere"`` or ``"box"``.
        center: (3,) [m, world]. radius: sphere radius [m]. size: box edge lengths (3,) [m].
        quaternion: orientation ``(x, y, z, w)`` in the world.
        streamed: its pose came from ``<ns>/obstacle/<name>`` (else the YAML's).
    """

    name: str
    shape: str
    center: tuple[float, float, float]
    radius: float = 0.0
    size: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quaternion: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    streamed: bool = False


@dataclass(frozen=True)
class Scene:
    """Everything one page update shows.

    Attributes:
        parts: visual part name -> (4, 4) world pose [m] at the newest state (empty before any).
        q: newest joint state's positions [rad or m], or None. state_stamp_ns: its stamp.
        state_age_s: view clock since that state arrived [s] (-1 before any).
        frozen: no state for more than ``state_timeout`` (or none yet): the robot shown is old.
        state_timeout_s: the node's state timeout [s].
        frames: actual and target poses of the task frames.
        bars: one per joint (empty before any command). box_exact: see the module docstring.
        command_seq: ``seq`` of the last command (-1 before any). command_stamp_ns: its stamp.
        levels: ``(level name, scale)`` in priority order (scales of the last status).
        status, method, fallback, detail: of the last status (``""`` before any).
        node_rate_hz: the node's achieved rate (status). command_rate_hz: commands per second
            heard over the last second (node stamps).
        node_alive: the node's liveliness token is present. node_starts: times it appeared.
        obstacles: drawn obstacles. notes: warnings for the page (a mismatch, drops).
    """

    parts: dict[str, np.ndarray]
    q: tuple[float, ...] | None
    state_stamp_ns: int
    state_age_s: float
    frozen: bool
    state_timeout_s: float
    frames: tuple[FramePose, ...]
    bars: tuple[JointBar, ...]
    box_exact: bool
    command_seq: int
    command_stamp_ns: int
    levels: tuple[tuple[str, float], ...]
    status: str
    method: str
    fallback: str
    detail: str
    node_rate_hz: float
    command_rate_hz: float
    node_alive: bool
    node_starts: int
    obstacles: tuple[Obstacle, ...] = ()
    notes: tuple[str, ...] = ()


def obstacles_from_config(raw: dict[str, Any]) -> tuple[tuple[Obstacle, ...], list[str]]:
    """Obstacles of a YAML ``obstacles:`` list, and notes on entries that were not understood.

    Understood entries: ``{name, type: sphere, center: [x, y, z], radius}`` and ``{name, type:
    box, center, size: [sx, sy, sz]}`` (edge lengths; ``half_extents`` also accepted), [m].
    ``position`` may stand for ``center``. Anything else is skipped with a note.
    """
    out, notes = [], []
    entries = raw.get("obstacles") or []
    if not isinstance(entries, list):
        return (), ["obstacles: not a list, not drawn"]
    for i, entry in enumerate(entries):
        try:
            name = str(entry.get("name", f"obstacle{i}"))
            kind = str(entry.get("type", entry.get("shape", "sphere")))
            center = tuple(float(v) for v in entry.get("center", entry.get("position")))
            if len(center) != 3:
                raise ValueError("center")
            quat = tuple(float(v) for v in entry.get("quaternion", (0.0, 0.0, 0.0, 1.0)))
            if len(quat) != 4:
                raise ValueError("quaternion")
            if kind == "sphere":
                out.append(Obstacle(name, "sphere", center, radius=float(entry["radius"]),
                                    quaternion=quat))
            elif kind == "box":
                size = (entry["size"] if "size" in entry
                        else [2.0 * float(h) for h in entry["half_extents"]])
                out.append(Obstacle(name, "box", center, size=tuple(float(s) for s in size),
                                    quaternion=quat))
            else:
                raise ValueError(f"type {kind!r}")
        except (AttributeError, KeyError, TypeError, ValueError) as exc:
            notes.append(f"obstacles[{i}] not drawn ({exc})")
    return tuple(out), notes
