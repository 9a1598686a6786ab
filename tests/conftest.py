"""Shared fixtures: robots built offline (DH tables and example-robot-data URDFs).

* ``planar_arm(n, l=1.0, **robot_kwargs)`` -> a planar nR :class:`Robot` from a DH table
  (alpha = 0, d = 0, a = l per link; ``l`` a number or n numbers [m]). Frames ``base``,
  ``link1``..``linkN``, ``ee``; x, y rows of the world-aligned Jacobian are the seed's
  closed forms. ``robot_kwargs`` go to :meth:`Robot.from_dh` (e.g. ``velocity_limits``).
* ``panda`` -> Franka Panda, fingers locked (7 DoF), default frame ``panda_hand_tcp``.
* ``ur5`` -> UR5 (6 DoF), default frame ``tool0``.
* ``fd_frame_jacobian(robot, frame, q)`` -> (6, n) central-difference frame Jacobian
  (position; rotation by ``log3(R(q+h) R(q-h)^T) / 2h``), world-aligned like
  :meth:`Robot.frame_jacobian`; leaves the robot updated at q. Session-scoped (a pure function).

Each fixture returns a fresh Robot (building one takes about 1-4 ms), so tests may change q.

* ``record_steps(node)`` -> ``{seq: h}``, and :class:`NodeRecorder` (every command a node
  publishes, as it left the node): attach before the node's loop starts.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

from controller.robot import Robot


def make_planar_arm(n: int, l: float | Sequence[float] = 1.0, **robot_kwargs: Any) -> Robot:
    """A planar nR arm from a DH table (alpha = 0, d = 0, a = l)."""
    lengths = [float(l)] * n if isinstance(l, (int, float)) else [float(x) for x in l]
    if len(lengths) != n:
        raise ValueError(f"planar_arm: expected {n} link lengths, got {len(lengths)}")
    table = [{"alpha": 0.0, "a": li, "d": 0.0} for li in lengths]
    robot_kwargs.setdefault("name", f"planar{n}r")
    return Robot.from_dh(table, **robot_kwargs)


@pytest.fixture
def planar_arm() -> Callable[..., Robot]:
    """Factory: ``planar_arm(n, l=1.0, **robot_kwargs)`` -> planar nR Robot (see module doc)."""
    return make_planar_arm


@pytest.fixture
def panda() -> Robot:
    """Franka Panda from example-robot-data, fingers locked: 7 DoF."""
    return Robot.from_example_robot_data("panda")


@pytest.fixture
def ur5() -> Robot:
    """UR5 from example-robot-data: 6 DoF."""
    return Robot.from_example_robot_data("ur5")


def central_difference_frame_jacobian(robot: Robot, frame: str, q: np.ndarray, *,
                                      h: float = 1e-6) -> np.ndarray:
    """(6, n) world-aligned frame Jacobian by central differences of forward kinematics."""
    q = np.asarray(q, dtype=float)
    jac = np.zeros((6, robot.n))
    for i in range(robot.n):
        dq = np.zeros(robot.n)
        dq[i] = h
        robot.update(q + dq)
        r_p, p_p = robot.frame_placement(frame)
        robot.update(q - dq)
        r_m, p_m = robot.frame_placement(frame)
        jac[:3, i] = (p_p - p_m) / (2 * h)
        jac[3:, i] = pin.log3(r_p @ r_m.T) / (2 * h)
    robot.update(q)
    return jac


@pytest.fixture(scope="session")
def fd_frame_jacobian() -> Callable[..., np.ndarray]:
    """``fd_frame_jacobian(robot, frame, q, *, h=1e-6)`` -> (6, n) finite-difference Jacobian."""
    return central_difference_frame_jacobian


def record_node_steps(node: Any) -> dict[int, float]:
    """``{seq: h}``: the acceleration step [s] of each command ``node`` publishes from now on.

    ``node.cycle`` is wrapped (the loop calls it by name); a replay of a command on an
    independent controller passes that ``h`` (``Controller.step(q, qdot_prev=..., h=...)``).
    """
    steps: dict[int, float] = {}
    cycle = node.cycle

    def recorded() -> Any:
        cmd, sol = cycle()
        steps[cmd.seq] = node.last_h
        return cmd, sol

    node.cycle = recorded
    return steps


class _RecordingPublisher:
    """Stands in for a zenoh publisher: keeps each payload, then publishes it."""

    def __init__(self, publisher: Any, payloads: list[bytes]) -> None:
        self._publisher, self._payloads = publisher, payloads

    def put(self, payload: Any, **kwargs: Any) -> None:
        self._payloads.append(bytes(payload))
        self._publisher.put(payload, **kwargs)

    def undeclare(self) -> None:
        self._publisher.undeclare()


class NodeRecorder:
    """Every command a :class:`~controller.node.node.ControlNode` publishes, and its step h.

    The node publishes with ``CongestionControl.DROP`` (a control loop never waits for a slow
    subscriber), so a subscriber in a loaded process may miss a few samples: checks that need
    every command (consecutive pairs, one answer per state, replays) read :meth:`commands`,
    the payloads as they left the node, decoded. Attach before the node's loop starts.
    """

    def __init__(self, node: Any) -> None:
        from controller.node.wire import Command

        self._decode, self._wire = Command.decode, node.options.wire
        self._payloads: list[bytes] = []
        self._decoded: list[Any] = []
        self.steps = record_node_steps(node)  # {seq: h}
        node._pub_cmd = _RecordingPublisher(node._pub_cmd, self._payloads)

    def commands(self) -> list[Any]:
        """The node's commands so far, in order."""
        for payload in self._payloads[len(self._decoded):]:
            self._decoded.append(self._decode(payload, self._wire))
        return list(self._decoded)

    def answered(self, stamp: int) -> bool:
        """Whether the node sent a command computed from the state stamped ``stamp``."""
        return any(c.state_stamp_ns == stamp for c in self.commands())


@pytest.fixture
def record_steps() -> Callable[[Any], dict[int, float]]:
    """``record_steps(node)`` -> ``{seq: h}`` of the node's next commands (see above)."""
    return record_node_steps
