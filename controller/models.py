"""Offline lookup of the URDFs shipped by the ``example-robot-data`` package (no network).

The package installs its files under ``<site-packages>/cmeel.prefix/share/example-robot-data``.
Only the names in :data:`KNOWN_MODELS` are offered: each one was checked to load with pinocchio
into a chain of revolute/prismatic joints (``nq == nv``) once its locked joints are removed.
"""

from __future__ import annotations

import importlib.metadata
import os
import site
import sys
import sysconfig
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from controller.errors import ModelError, UnknownNameError

_SHARE = Path("cmeel.prefix") / "share" / "example-robot-data"


@dataclass(frozen=True)
class ModelSpec:
    """How to load one example-robot-data robot.

    Attributes:
        urdf: URDF path relative to ``.../example-robot-data/robots``.
        locked_joints: joints fixed at their neutral value by default (grippers).
        ee_frame: default end-effector frame.
    """

    urdf: str
    locked_joints: tuple[str, ...]
    ee_frame: str


KNOWN_MODELS: dict[str, ModelSpec] = {
    "panda": ModelSpec("panda_description/urdf/panda.urdf",
                       ("panda_finger_joint1", "panda_finger_joint2"), "panda_hand_tcp"),
    "ur3": ModelSpec("ur_description/urdf/ur3_robot.urdf", (), "tool0"),
    "ur5": ModelSpec("ur_description/urdf/ur5_robot.urdf", (), "tool0"),
    "ur10": ModelSpec("ur_description/urdf/ur10_robot.urdf", (), "tool0"),
    "xarm7": ModelSpec("xarm_description/urdf/xarm7.urdf", (), "link_eef"),
    "so101": ModelSpec("so_arm_description/urdf/so101.urdf", ("gripper",), "gripper_frame_link"),
    "z1": ModelSpec("z1_description/urdf/z1.urdf", ("jointGripper",), "gripperStator"),
}
"""Robots verified to load offline. Left out: kinova (continuous joints, nq != nv) and so100
(a frame name used twice makes pinocchio.buildReducedModel refuse to lock its gripper)."""


def _candidate_roots() -> list[Path]:
    roots: list[Path] = []
    try:
        dist = importlib.metadata.distribution("example-robot-data")
        roots.append(Path(str(dist.locate_file(_SHARE))))
    except importlib.metadata.PackageNotFoundError:
        pass
    dirs = [sysconfig.get_paths().get(k) for k in ("purelib", "platlib")]
    if hasattr(site, "getsitepackages"):  # missing in some old virtualenvs
        dirs += site.getsitepackages()
    dirs += [p for p in sys.path if p]
    roots += [Path(d) / _SHARE for d in dirs if d]
    return roots


@lru_cache(maxsize=1)
def data_root() -> Path:
    """The installed ``example-robot-data`` share directory.

    Raises:
        ModelError: the package is not installed in this environment.
    """
    tried = []
    for root in _candidate_roots():
        if (root / "robots").is_dir():
            return root
        tried.append(str(root))
    raise ModelError(
        "example-robot-data is not installed (pip install example-robot-data); looked in: "
        + os.pathsep.join(dict.fromkeys(tried)), source="example-robot-data")


def model_spec(name: str) -> ModelSpec:
    """The :class:`ModelSpec` of a known robot; UnknownNameError lists the known names."""
    try:
        return KNOWN_MODELS[name]
    except KeyError:
        raise UnknownNameError("example-robot-data model", name, KNOWN_MODELS) from None


def urdf_path(name: str) -> Path:
    """Absolute URDF path of a known robot."""
    return data_root() / "robots" / model_spec(name).urdf
