"""The ``robot:`` section: a DH table, a URDF file or an example-robot-data model.

:func:`build_robot` checks the section and builds the :class:`~controller.robot.Robot`; the
joint limits of the model stay as they are here (the ``limits:`` section overrides them,
:mod:`controller.config.limits`).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from controller.config.schema import (
    Problems,
    check_list,
    check_mapping,
    check_number,
    check_str,
    check_vector,
    join_path,
    numbers_in,
)
from controller.errors import ModelError, UnknownNameError
from controller.robot import Robot

ROBOT_KEYS = ("dh", "urdf", "model", "locked_joints", "ee_frame", "name")
DH_KEYS = ("alpha", "a", "d", "theta", "type", "mass", "com", "inertia")
#: the robot sources, exactly one of which the section names
SOURCES = ("dh", "urdf", "model")


def build_robot(value: Any, base: Path, problems: Problems) -> Robot | None:
    """The robot the ``robot:`` section describes, or None after recording its problems.

    Args:
        value: the raw section.
        base: directory a relative ``urdf`` path is taken from.
        problems: collects every problem, at its YAML path (``robot.dh[1].a``).
    """
    p = problems
    sec = check_mapping(value, "robot", p, allowed=ROBOT_KEYS)
    sources = [k for k in SOURCES if k in sec]
    if len(sources) != 1:
        p.add("robot", "exactly one of dh, urdf, model is required",
              value=sources or None, expected="one robot source")
        return None
    source = sources[0]
    name = check_str(sec.get("name"), "robot.name", p)
    ee = check_str(sec.get("ee_frame"), "robot.ee_frame", p)
    locked = _locked_joints(sec.get("locked_joints"), source, p)
    before = len(p)
    rows = dh_rows(sec["dh"], p) if source == "dh" else None
    if source in ("urdf", "model"):
        check_str(sec[source], f"robot.{source}", p)
    if len(p) != before:
        return None
    kwargs: dict[str, Any] = {}
    if ee is not None:
        kwargs["ee_frame"] = ee
    try:
        if source == "dh":
            return Robot.from_dh(rows, name=name or "dh", **kwargs)
        if locked is not None:
            kwargs["locked_joints"] = locked
        if source == "urdf":
            path = Path(sec["urdf"])
            path = path if path.is_absolute() else base / path
            return Robot.from_urdf(path, name=name, **kwargs)
        robot = Robot.from_example_robot_data(sec["model"], **kwargs)
        if name:
            robot.name = name
        return robot
    except UnknownNameError as exc:
        where = {"frame": "robot.ee_frame", "joint": "robot.locked_joints"}.get(
            exc.kind, f"robot.{source}")
        p.error(where, exc)
    except (ModelError, ValueError) as exc:
        fld = str(getattr(exc, "field", "") or "")
        path = f"robot.{source}"
        if fld.startswith("joints"):
            path = "robot.dh" + fld[len("joints"):]
        p.add(path, str(exc))
    return None


def _locked_joints(locked: Any, source: str, p: Problems) -> Any:
    """``robot.locked_joints``: joint names, or ``{joint: position [rad or m]}``."""
    if locked is None:
        return None
    if source == "dh":
        p.add("robot.locked_joints", "only with urdf or model", value=locked)
    elif isinstance(locked, Mapping):
        for k, v in locked.items():
            check_number(v, join_path("robot.locked_joints", k), p)
        locked = {k: float(numbers_in(v)) if not isinstance(v, bool) else v
                  for k, v in locked.items()}
    else:
        for i, j in enumerate(check_list(locked, "robot.locked_joints", p,
                                         what="a list of joint names")):
            check_str(j, f"robot.locked_joints[{i}]", p)
    return locked


def dh_rows(value: Any, problems: Problems) -> list[dict[str, Any]]:
    """The rows of ``robot.dh`` (lengths [m], angles [rad], mass [kg]), numbers parsed.

    Every row is checked (``alpha``, ``a``, ``d`` required; ``com`` 3 numbers; ``inertia`` 3
    diagonal values or a 3x3 matrix); a bad row is still returned, its problems recorded.
    """
    p = problems
    rows = check_list(value, "robot.dh", p, what="a list of DH rows")
    if isinstance(value, list) and not rows:
        p.add("robot.dh", "empty DH table", expected="at least one row")
    out = []
    for i, row in enumerate(rows):
        path = f"robot.dh[{i}]"
        row = check_mapping(row, path, p, allowed=DH_KEYS, required=("alpha", "a", "d"))
        for key in ("alpha", "a", "d", "theta", "mass"):
            check_number(row.get(key), join_path(path, key), p,
                         minimum=0.0 if key == "mass" else None)
        check_str(row.get("type"), join_path(path, "type"), p,
                  choices=("revolute", "prismatic"), kind="joint type")
        check_vector(row.get("com"), join_path(path, "com"), p, n=3, what="numbers")
        inertia = row.get("inertia")
        if isinstance(inertia, list) and inertia and isinstance(inertia[0], list):
            for r, line in enumerate(inertia):
                check_vector(line, f"{path}.inertia[{r}]", p, n=3, what="numbers")
            if len(inertia) != 3:
                p.add(f"{path}.inertia", "wrong shape", value=len(inertia),
                      expected="3 diagonal values or a 3x3 matrix")
        else:
            check_vector(inertia, f"{path}.inertia", p, n=3,
                         what="diagonal values (or a 3x3 matrix)")
        out.append(numbers_in(row))
    return out
