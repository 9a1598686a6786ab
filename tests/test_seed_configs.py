"""The YAML configs reproduce the seed's numbers through ``redctl solve --json``; the Panda and
UR5 configs solve with every method and every installed QP backend."""

from __future__ import annotations

import io
import json
import math
import subprocess
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np
import pytest

from controller.cli import main
from controller.config import load_config
from controller.methods import method_names
from controller.qp import verified_backends

ROOT = Path(__file__).resolve().parents[1]
SEED = ROOT / "config" / "seed"
REDCTL = ROOT / ".venv" / "bin" / "redctl"


def solve_json(file: Path, *args: str) -> dict:
    buf = io.StringIO()
    with redirect_stdout(buf):
        code = main(["solve", str(file), "--json", *args])
    assert code == 0
    return json.loads(buf.getvalue())


# ---------------------------------------------------------------------- Exercise 3
def test_ex3_pinv_violates_the_box():
    data = solve_json(SEED / "ex3_4r.yaml", "--method", "pinv")
    assert data["qdot"] == pytest.approx([2.6667, 2.0, 1.3333, 0.6667], abs=5e-5)
    assert data["status"] == "box_violated"


def test_ex3_sns_is_the_seed_solution():
    data = solve_json(SEED / "ex3_4r.yaml")
    assert data["method"] == "sns"
    assert data["qdot"] == pytest.approx([2.8235, 2.0, 1.0, 0.7059], abs=5e-5)
    assert data["scales"] == pytest.approx([1.0])  # not scaled
    assert np.linalg.norm(data["qdot"]) == pytest.approx(3.6702, abs=5e-5)
    assert data["status"] == "ok" and set(data["saturated"]) == {1, 2}


@pytest.mark.parametrize("backend", verified_backends())
def test_ex3_hqp_matches_sns(backend):
    data = solve_json(SEED / "ex3_4r.yaml", "--method", "hqp", "--solver", backend)
    assert data["qdot"] == pytest.approx([2.8235, 2.0, 1.0, 0.7059], abs=1e-4)
    assert data["scales"] == pytest.approx([1.0])


def test_ex3_through_the_installed_console_script():
    res = subprocess.run([str(REDCTL), "solve", str(SEED / "ex3_4r.yaml"), "--json"],
                         check=False, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["qdot"] == pytest.approx([2.8235, 2.0, 1.0, 0.7059], abs=5e-5)


# ---------------------------------------------------------------------- Exercise 4
def test_ex4_reduced_gradient():
    data = solve_json(SEED / "ex4_3r.yaml")
    assert data["method"] == "reduced_gradient"
    assert data["qdot"] == pytest.approx([-0.4330, 0.8660, -2.0000], abs=5e-5)
    assert data["levels"] == ["primary", "auxiliary"]
    assert len(data["scales"]) == 1  # RG sees the primary level (and H) only
    assert data["info"]["minor"] == [0, 2]


def test_ex4_augmented_has_no_algorithmic_singularity():
    data = solve_json(SEED / "ex4_3r.yaml", "--method", "augmented")
    assert data["qdot"] == pytest.approx([0.0, 0.0, -2.0], abs=1e-9)
    assert data["ranks"] == [2, 1, 3] and data["singular"] is False


@pytest.mark.parametrize("backend", verified_backends())
def test_ex4_hqp_with_the_circle_as_level_2(backend):
    data = solve_json(SEED / "ex4_3r.yaml", "--method", "hqp", "--solver", backend)
    assert data["qdot"] == pytest.approx([0.0, 0.0, -2.0], abs=1e-6)
    assert data["residuals"] == pytest.approx([0.0, 0.0], abs=1e-6)


# ---------------------------------------------------------------------- Exercise 1 / 2
def test_ex1_inertia_weighted_pseudoinverse():
    data = solve_json(SEED / "ex1_elbow_3r.yaml")
    cfg = load_config(SEED / "ex1_elbow_3r.yaml")
    robot, q0 = cfg.robot, cfg.q0
    robot.update(q0)
    B = robot.inertia(q0)
    J = robot.frame_jacobian("ee")[[0, 2]]  # axes [x, z]
    v = np.array([0.2, -0.1])
    Wi = np.linalg.inv(B)
    expected = Wi @ J.T @ np.linalg.solve(J @ Wi @ J.T, v)
    assert data["method"] == "pinv" and data["info"]["weighted"] is True
    assert data["qdot"] == pytest.approx(expected, rel=1e-9, abs=1e-12)
    plain = np.linalg.pinv(J) @ v
    assert not np.allclose(plain, expected, atol=1e-3)  # the weighting matters here
    assert J @ np.array(data["qdot"]) == pytest.approx(v, abs=1e-12)


# ---------------------------------------------------------------------- real robots
CASES = [(m, b) for m in method_names() for b in (verified_backends() if m == "hqp" else [None])]
GUARDLESS = {"pinv", "task_priority", "augmented", "reduced_gradient"}


@pytest.mark.parametrize("robot_file", ["panda.yaml", "ur5.yaml"])
@pytest.mark.parametrize("method, backend", CASES)
def test_real_robot_configs_solve_with_every_method(robot_file, method, backend):
    args = ["--method", method] + (["--solver", backend] if backend else [])
    data = solve_json(ROOT / "config" / robot_file, *args)
    qdot = np.array(data["qdot"])
    lower = np.array([-math.inf if x is None else x for x in data["box"]["lower"]])
    upper = np.array([math.inf if x is None else x for x in data["box"]["upper"]])
    assert np.isfinite(qdot).all()
    inside = bool(np.all(qdot >= lower - 1e-9) and np.all(qdot <= upper + 1e-9))
    if method in GUARDLESS:
        assert inside or data["status"] == "box_violated"
    else:
        assert inside
    # the primary task is met, or its scale says how much of it: the unscaled residual of a
    # direction-keeping scaled solution is exactly (1 - s) |b|
    s = data["scales"][0]
    if s >= 1.0:
        assert data["residuals"][0] < 1e-6, data
    else:
        cfg = load_config(ROOT / "config" / robot_file)
        b = cfg.stack.evaluate(cfg.q0).levels[0].b
        assert data["residuals"][0] == pytest.approx((1.0 - s) * np.linalg.norm(b), abs=1e-6)
    guarded = solve_json(ROOT / "config" / robot_file, *args, "--guarded")
    g = np.array(guarded["qdot"])
    assert np.all(g >= lower - 1e-12) and np.all(g <= upper + 1e-12)


def test_real_robot_configs_are_redundant():
    panda = load_config(ROOT / "config" / "panda.yaml")
    ur5 = load_config(ROOT / "config" / "ur5.yaml")
    assert panda.robot.n == 7 and ur5.robot.n == 6
    pl = panda.stack.evaluate(panda.q0).levels
    ul = ur5.stack.evaluate(ur5.q0).levels
    assert pl[0].m == 6 and ul[0].m == 3  # m < n: redundant primaries
    assert np.isfinite(panda.stack.velocity_limits).all()  # from the URDF
