"""The scene model: what the page shows, as plain data, built from the feed (no browser).

:class:`SceneModel` keeps the latest state, command, status and targets heard from the node
and turns them into a :class:`Scene`: the world pose of every visual part at the newest
joint state (pinocchio forward kinematics on the view's own copy of the robot), the actual
and target poses of the task frames, one velocity bar per joint against the cycle's box, the
task scales, the status and the rates. The renderer draws a Scene; the tests read it.

The cycle's box: the node does not publish it, so the model recomputes it with the node's
own rule (:class:`controller.bounds.CycleBounds` of the configuration at the node's rate) from
the joint state the command answers (``state_stamp_ns``) and the previous command
(acceleration bounds, at a whole period). When either is missing (a lost sample, the stop
ramp), the bar is drawn against the velocity limits and ``box_exact`` is False; so it is when
the two commands' stamps are less than a period apart: the node then built the box at a
shorter acceleration step, which it does not publish (docs/node.md,
"Acceleration-continuous commands"); the box drawn is the period's, wider. A joint is saturated when the command
is at a bound of that box (the node's rule for its status ``saturated``; the node's status
is often sent every N cycles only, so it may not be about the command shown).
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict, deque
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from controller.errors import RedctlError
from controller.node.cli_common import load_node_config
from controller.node.sim import initial_configuration
from controller.view.elements import FramePose, JointBar, Scene, obstacles_from_config
from controller.view.feed import FeedUpdate
from controller.view.geometry import VisualPart, part_placements, robot_parts

#: states remembered by stamp, to find the one a command answers
STATE_HISTORY = 512
#: window of the command rate [s] (node clock stamps)
RATE_WINDOW_S = 1.0


@dataclass
class _Heard:
    """What the model has heard so far (mutable, private)."""

    states: OrderedDict = field(default_factory=OrderedDict)  # stamp -> position
    last_state: Any = None
    state_arrival: float = -math.inf
    command: Any = None
    previous: Any = None
    command_stamps: deque = field(default_factory=lambda: deque(maxlen=4096))
    command_arrival: float = -math.inf
    status: Any = None
    alive: bool = False
    starts: int = 0
    dropped: dict = field(default_factory=dict)


class SceneModel:
    """Turns feed updates into scenes for one configuration.

    Args:
        cfg: the node's configuration (:class:`~controller.config.RedctlConfig`) at the node's
            rate; the view keeps its own robot and task objects, the node's are never touched.
        state_timeout: the node's state timeout [s] (default: the YAML's ``node.state_timeout``).
        clock: the view clock [s] (arrival times, ages).
    """

    def __init__(self, cfg: Any, *, state_timeout: float | None = None,
                 clock: Any = time.monotonic) -> None:
        self.cfg, self.robot, self.stack = cfg, cfg.robot, cfg.stack
        self.parts: tuple[VisualPart, ...]
        self.parts, self.geometry_note = robot_parts(cfg)
        self.state_timeout = float(state_timeout if state_timeout is not None
                                   else cfg.node.state_timeout)
        self.clock = clock
        self.bounds = cfg.stack.bounds
        self.units = ["rad/s" if t == "revolute" else "m/s" for t in self.robot.joint_types]
        self.obstacles, self._notes = obstacles_from_config(cfg.raw)
        #: frame name -> the pose tasks on it (the default end-effector frame always listed)
        self.task_frames = self._task_frames()
        model = self.robot.model
        #: chain length from the world origin [m] (the page's scale: grid, camera)
        self.reach = max(0.3, sum(float(np.linalg.norm(model.jointPlacements[j].translation))
                                  for j in range(1, model.njoints)))
        self.view_center, self.view_size = self._extent()
        self._heard = _Heard()

    def _extent(self) -> tuple[np.ndarray, float]:
        """(centre [m], size [m]) of the robot's joint origins at ``q0`` (else mid-range).

        Where the page's camera looks first; the robot's own copy is updated, nothing else.
        """
        self.robot.update(initial_configuration(self.cfg))
        data = self.robot.data
        points = np.array([data.oMi[j].translation for j in range(self.robot.model.njoints)]
                          + [self.robot.point_position(self.robot.default_frame)])
        lo, hi = points.min(axis=0), points.max(axis=0)
        return 0.5 * (lo + hi), max(0.4, float(np.max(hi - lo)))

    def _task_frames(self) -> dict[str, list[Any]]:
        """Frame name -> the pose tasks on it (the default ee frame always shown)."""
        frames: dict[str, list[Any]] = {self.robot.default_frame: []}
        for task in self.stack.tasks.values():
            frame = getattr(task, "frame", None)
            if isinstance(frame, str) and hasattr(task, "target_position"):
                frames.setdefault(frame, []).append(task)
        return frames

    def use_node_config(self, doc: dict[str, Any]) -> None:
        """Adopt the node's ``<ns>/config`` answer: its state timeout, and check joint names.

        A node running at another rate than the configuration's has other per-cycle bounds: the
        box is then rebuilt at the node's rate (:func:`~controller.node.cli_common.load_node_config`).
        """
        self.state_timeout = float(doc.get("state_timeout", self.state_timeout))
        names = doc.get("joint_names")
        if names is not None and list(names) != list(self.robot.joint_names):
            note = f"the node's joints {names} differ from the YAML's {self.robot.joint_names}"
            if note not in self._notes:
                self._notes.append(note)
        rate = doc.get("rate_hz")
        if not rate or abs(float(rate) * self.cfg.dt - 1.0) < 1e-9:
            self.bounds = self.cfg.stack.bounds
        elif self.cfg.file != "<mapping>":
            self.bounds = load_node_config(self.cfg.file, rate_hz=float(rate)).stack.bounds

    # ------------------------------------------------------------------ ingest
    def ingest(self, update: FeedUpdate) -> None:
        """Take one feed update (the newest of each kind wins)."""
        h, now = self._heard, self.clock()
        for state in update.states:
            h.states[state.stamp_ns] = state.position
            if len(h.states) > STATE_HISTORY:
                h.states.popitem(last=False)
            if h.last_state is None or state.stamp_ns >= h.last_state.stamp_ns or \
                    now - h.state_arrival > self.state_timeout:  # a restarted sender
                h.last_state = state
            h.state_arrival = now
        for cmd in update.commands:
            if h.command is not None and cmd.seq < h.command.seq:  # the node restarted
                h.command_stamps.clear()
            h.previous, h.command = h.command, cmd
            h.command_stamps.append(cmd.stamp_ns)
            h.command_arrival = now
        if update.statuses:
            h.status = update.statuses[-1]
        for task_name, fields in update.targets:
            task = self.stack.tasks.get(task_name)
            if task is None:
                continue
            try:
                task.set_target(**fields)
            except RedctlError:
                h.dropped["target"] = h.dropped.get("target", 0) + 1
        if update.obstacles:
            self._move_obstacles(update.obstacles, h)
        for alive in update.alive:
            h.starts += int(alive and not h.alive)
            h.alive = alive
        for kind, count in update.dropped.items():
            h.dropped[kind] = h.dropped.get(kind, 0) + count

    def _move_obstacles(self, poses: list[tuple[str, Any]], h: _Heard) -> None:
        """Streamed poses move the drawn obstacles; the last pose stays (as in the node).

        A name the configuration does not draw is counted (``obstacle`` in the page's notes).
        """
        by_name = {ob.name: i for i, ob in enumerate(self.obstacles)}
        obstacles = list(self.obstacles)
        for name, pose in poses:
            i = by_name.get(name)
            if i is None:
                h.dropped["obstacle"] = h.dropped.get("obstacle", 0) + 1
                continue
            quat = obstacles[i].quaternion
            if pose.quaternion.size:
                unit = pose.quaternion / float(np.linalg.norm(pose.quaternion))
                quat = tuple(float(v) for v in unit)
            obstacles[i] = replace(obstacles[i], center=tuple(float(v) for v in pose.position),
                                   quaternion=quat, streamed=True)
        self.obstacles = tuple(obstacles)

    # ------------------------------------------------------------------ scene
    def scene(self) -> Scene:
        """The scene of everything ingested so far, at the view clock's now."""
        h, now = self._heard, self.clock()
        parts: dict[str, np.ndarray] = {}
        frames: tuple[FramePose, ...] = ()
        q = None
        if h.last_state is not None:
            self.robot.update(h.last_state.position)
            parts = part_placements(self.robot.data, self.parts)
            frames = self._frame_poses()
            q = tuple(h.last_state.position.tolist())
        age = now - h.state_arrival if h.last_state is not None else -1.0
        bars, exact = self._bars()
        st = h.status
        levels = tuple(zip(self.stack.level_names,
                           (st.scales.tolist() if st is not None else []), strict=False))
        notes = list(self._notes)
        if h.dropped:
            notes.append("undecodable or refused samples: "
                         + ", ".join(f"{k} {v}" for k, v in sorted(h.dropped.items())))
        return Scene(
            parts=parts, q=q, state_stamp_ns=h.last_state.stamp_ns if q is not None else 0,
            state_age_s=age, frozen=q is None or age > self.state_timeout,
            state_timeout_s=self.state_timeout, frames=frames, bars=bars, box_exact=exact,
            command_seq=h.command.seq if h.command is not None else -1,
            command_stamp_ns=h.command.stamp_ns if h.command is not None else 0, levels=levels,
            status=st.status if st else "", method=st.method if st else "",
            fallback=st.fallback if st else "", detail=st.detail if st else "",
            node_rate_hz=st.rate_hz if st else 0.0, command_rate_hz=self._command_rate(),
            node_alive=h.alive, node_starts=h.starts, obstacles=self.obstacles,
            notes=tuple(notes))

    def update(self, update: FeedUpdate) -> Scene:
        """:meth:`ingest` then :meth:`scene`."""
        self.ingest(update)
        return self.scene()

    def _frame_poses(self) -> tuple[FramePose, ...]:
        out = []
        for frame, tasks in self.task_frames.items():
            rot, pos = self.robot.frame_placement(frame)
            names = tuple(t.name for t in tasks)
            out.append(FramePose(frame, "actual", rot, pos, names))
            p_t = next((t.target_position for t in tasks if t.target_position is not None), None)
            r_t = next((t.target_rotation for t in tasks
                        if getattr(t, "target_rotation", None) is not None), None)
            if p_t is not None or r_t is not None:
                out.append(FramePose(frame, "target", rot if r_t is None else r_t,
                                     pos if p_t is None else p_t, names))
        return tuple(out)

    def _bars(self) -> tuple[tuple[JointBar, ...], bool]:
        h = self._heard
        cmd = h.command
        if cmd is None:
            return (), False
        v_max = np.asarray(self.stack.velocity_limits, dtype=float)
        q = h.states.get(cmd.state_stamp_ns) if cmd.state_stamp_ns else None
        prev = h.previous if h.previous is not None and h.previous.seq == cmd.seq - 1 else None
        saturated: set[int] = set()
        if h.status is not None and h.status.seq == cmd.seq:  # the node's word on this cycle
            saturated = set(h.status.saturated)
        if q is not None:
            box = self.bounds.box(q, None if prev is None else prev.qdot)
            lower, upper = box.lower.copy(), box.upper.copy()
            accelerated = np.isfinite(self.stack.acceleration_limits).any()
            exact = not accelerated or (prev is not None and (
                cmd.stamp_ns - prev.stamp_ns >= self.bounds.dt * 1e9))
            if exact:  # the node's rule (Box.saturated) on the recomputed box
                saturated = set(box.saturated(cmd.qdot))
        else:
            lower, upper, exact = -v_max, v_max.copy(), False
        bars = tuple(JointBar(name, self.units[i], float(cmd.qdot[i]), float(lower[i]),
                              float(upper[i]), float(v_max[i]), i in saturated)
                     for i, name in enumerate(self.robot.joint_names))
        return bars, exact

    def _command_rate(self) -> float:
        stamps = self._heard.command_stamps
        if len(stamps) < 2 or self.clock() - self._heard.command_arrival > RATE_WINDOW_S:
            return 0.0
        newest = stamps[-1]
        first, count = newest, 0
        for s in reversed(stamps):
            if newest - s > RATE_WINDOW_S * 1e9:
                break
            first, count = s, count + 1
        span = (newest - first) * 1e-9
        return (count - 1) / span if span > 0 else 0.0
