"""Seed Ex. 1: inertia matrix B(q) of the elbow 3R robot, closed form and minimal form (10).

Link 1 com: the seed's eq. (1) gives 1r_{1,c1} = (A, -F, 0). Its moving-frames step writes
(0, A, -F) but reports 1v_c1 = (0, 0, -A qd1) and T1 = (Iyy1 + m1 A^2) qd1^2 / 2, which only
(A, -F, 0) produces (joint axis 1 is y_1, at distance A from that com). We use (A, -F, 0).
"""

import dataclasses
import math

import numpy as np
import pytest

from controller.robot import Robot


def elbow_params(rng: np.random.Generator) -> dict:
    p = {k: rng.uniform(0.05, 0.5) for k in ("A", "C", "D", "E", "F")}
    p.update({k: rng.uniform(0.5, 1.5) for k in ("L1", "L2", "L3")})
    for i in (1, 2, 3):
        p[f"m{i}"] = rng.uniform(1.0, 10.0)
        for ax in ("xx", "yy", "zz"):
            p[f"I{ax}{i}"] = rng.uniform(0.01, 0.5)
    return p


def elbow_robot(p: dict) -> Robot:
    def inertia(i):
        return [p[f"Ixx{i}"], p[f"Iyy{i}"], p[f"Izz{i}"]]

    table = [
        {"alpha": math.pi / 2, "a": 0.0, "d": p["L1"], "mass": p["m1"],
         "com": [p["A"], -p["F"], 0.0],
         "inertia": inertia(1)},
        {"alpha": 0.0, "a": p["L2"], "d": 0.0, "mass": p["m2"], "com": [-p["C"], 0.0, 0.0],
         "inertia": inertia(2)},
        {"alpha": 0.0, "a": p["L3"], "d": 0.0, "mass": p["m3"], "com": [-p["D"], 0.0, p["E"]],
         "inertia": inertia(3)},
    ]
    return Robot.from_dh(table, name="elbow3r")


def closed_form_b(p: dict, q: np.ndarray) -> np.ndarray:
    """The seed's b11..b33."""
    s2, c2, c3 = math.sin(q[1]), math.cos(q[1]), math.cos(q[2])
    s23, c23 = math.sin(q[1] + q[2]), math.cos(q[1] + q[2])
    m1, m2, m3 = p["m1"], p["m2"], p["m3"]
    l2, l3d, l2c = p["L2"], p["L3"] - p["D"], p["L2"] - p["C"]
    e = p["E"]
    b11 = (p["Iyy1"] + m1 * p["A"] ** 2 + p["Ixx2"] * s2 ** 2
           + (p["Iyy2"] + m2 * l2c ** 2) * c2 ** 2
           + m3 * e ** 2 + p["Ixx3"] * s23 ** 2 + p["Iyy3"] * c23 ** 2
           + m3 * (l2 * c2 + l3d * c23) ** 2)
    b12 = -m3 * e * (l2 * s2 + l3d * s23)
    b13 = -m3 * e * l3d * s23
    b22 = (p["Izz2"] + m2 * l2c ** 2 + p["Izz3"] + m3 * l3d ** 2 + m3 * l2 ** 2
           + 2 * m3 * l2 * l3d * c3)
    b23 = p["Izz3"] + m3 * l3d ** 2 + m3 * l2 * l3d * c3
    b33 = p["Izz3"] + m3 * l3d ** 2
    return np.array([[b11, b12, b13], [b12, b22, b23], [b13, b23, b33]])


def coefficients(p: dict) -> np.ndarray:
    """a1..a8 of the seed's minimal parametrisation."""
    m1, m2, m3 = p["m1"], p["m2"], p["m3"]
    l2, l3d, l2c, e = p["L2"], p["L3"] - p["D"], p["L2"] - p["C"], p["E"]
    return np.array([
        p["Iyy1"] + m1 * p["A"] ** 2 + p["Iyy2"] + m2 * l2c ** 2 + p["Iyy3"] + m3 * l3d ** 2
        + m3 * (l2 ** 2 + e ** 2),
        p["Ixx2"] - p["Iyy2"] - m2 * l2c ** 2 - m3 * l2 ** 2,
        p["Ixx3"] - p["Iyy3"] - m3 * l3d ** 2,
        m3 * l2 * l3d,
        p["Izz2"] + m2 * l2c ** 2 + p["Izz3"] + m3 * l3d ** 2 + m3 * l2 ** 2,
        p["Izz3"] + m3 * l3d ** 2,
        m3 * e * l2,
        m3 * e * l3d,
    ])


def minimal_form_b(a: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The seed's (10)."""
    s2, c2, c3 = math.sin(q[1]), math.cos(q[1]), math.cos(q[2])
    s23, c23 = math.sin(q[1] + q[2]), math.cos(q[1] + q[2])
    a1, a2, a3, a4, a5, a6, a7, a8 = a
    b11 = a1 + a2 * s2 ** 2 + a3 * s23 ** 2 + 2 * a4 * c2 * c23
    b12 = -a7 * s2 - a8 * s23
    return np.array([[b11, b12, -a8 * s23],
                     [b12, a5 + 2 * a4 * c3, a6 + a4 * c3],
                     [-a8 * s23, a6 + a4 * c3, a6]])


@pytest.mark.parametrize("seed", range(5))
def test_crba_equals_seed_closed_form(seed):
    rng = np.random.default_rng(seed)
    p = elbow_params(rng)
    robot = elbow_robot(p)
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, 3)
        b = robot.inertia(q)
        np.testing.assert_allclose(b, closed_form_b(p, q), rtol=0, atol=1e-9)
        np.testing.assert_allclose(b, minimal_form_b(coefficients(p), q), rtol=0, atol=1e-9)


def test_inertia_defaults_to_last_update():
    rng = np.random.default_rng(10)
    p = elbow_params(rng)
    robot = elbow_robot(p)
    q = rng.uniform(-np.pi, np.pi, 3)
    robot.update(q)
    np.testing.assert_allclose(robot.inertia(), closed_form_b(p, q), atol=1e-9)


def test_e_zero_makes_b_block_diagonal():
    rng = np.random.default_rng(20)
    p = elbow_params(rng)
    p["E"] = 0.0
    robot = elbow_robot(p)
    a = coefficients(p)
    assert a[6] == 0.0 and a[7] == 0.0
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, 3)
        b = robot.inertia(q)
        np.testing.assert_allclose(b[0, 1:], 0.0, atol=1e-12)
        np.testing.assert_allclose(b[1:, 0], 0.0, atol=1e-12)
        assert b[0, 0] > 0 and np.linalg.eigvalsh(b[1:, 1:]).min() > 0


def test_the_other_reading_of_com1_gives_a_different_b():
    """(0, A, -F) for link 1 would put m1 F^2 in b11, not m1 A^2: the data choice matters."""
    rng = np.random.default_rng(30)
    p = elbow_params(rng)
    p["A"], p["F"] = 0.1, 0.4
    q = rng.uniform(-np.pi, np.pi, 3)
    table = elbow_robot(p).dh
    wrong = (dataclasses.replace(table[0], com=(0.0, p["A"], -p["F"])), *table[1:])
    b_wrong = Robot.from_dh(wrong).inertia(q)
    assert b_wrong[0, 0] - closed_form_b(p, q)[0, 0] == pytest.approx(
        p["m1"] * (p["F"] ** 2 - p["A"] ** 2), abs=1e-9)
