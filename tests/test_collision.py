"""Collision avoidance: geometry, distance gradients, closed loops, config errors.

Oracles: finite differences of the distance (the rows' n^T J); an independent distance from
coal on the URDF's own collision meshes (the STL files loaded by coal's MeshLoader, the
boxes built from the URDF's <box> tags, placed from the URDF <origin>s on pinocchio's link
frames; the SRDF parsed here), never the scene the task uses.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest

from controller import models
from controller.collision import CollisionScene, ObstacleSpec, robot_bodies
from controller.config import load_config
from controller.errors import ConfigError, InputError
from controller.robot import Robot
from controller.runtime import Controller
from tasks.collision import CollisionTask

Q0 = [0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4]
HAND = "panda_hand_tcp"


class MeshOracle:
    """Distances of the Panda's URDF collision geometry, built apart from controller.collision."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        share = models.data_root().parent
        root = ET.parse(models.urdf_path("panda")).getroot()
        self.parts: list[tuple[str, pin.SE3, object]] = []
        loader = coal.MeshLoader()
        for link in root.iter("link"):
            for col in link.iter("collision"):
                org = col.find("origin")
                xyz = [float(v) for v in (org.get("xyz", "0 0 0") if org is not None
                                          else "0 0 0").split()]
                rpy = [float(v) for v in (org.get("rpy", "0 0 0") if org is not None
                                          else "0 0 0").split()]
                place = pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array(xyz))
                geo = col.find("geometry")
                mesh, box = geo.find("mesh"), geo.find("box")
                if mesh is not None:
                    path = share / mesh.get("filename").removeprefix("package://")
                    shape = loader.load(str(path), np.ones(3))
                else:
                    shape = coal.Box(*[float(v) for v in box.get("size").split()])
                self.parts.append((link.get("name"), place, shape))
        srdf = Path(models.urdf_path("panda")).parent.parent / "srdf" / "panda.srdf"
        disabled = {frozenset((e.get("link1"), e.get("link2")))
                    for e in ET.parse(srdf).getroot().iter("disable_collisions")}
        self.self_pairs = [(i, j) for i in range(len(self.parts))
                           for j in range(i + 1, len(self.parts))
                           if self.parts[i][0] != self.parts[j][0]
                           and frozenset((self.parts[i][0], self.parts[j][0])) not in disabled]

    def _placements(self) -> list[coal.Transform3s]:
        out = []
        for link, place, _shape in self.parts:
            R, p = self.robot.frame_placement(link)
            m = pin.SE3(R, p) * place
            out.append(coal.Transform3s(m.rotation, m.translation))
        return out

    def to_sphere(self, q: np.ndarray, centre: np.ndarray, radius: float) -> float:
        """Smallest distance [m] of any collision part to the sphere, at q."""
        self.robot.update(q)
        ball, at = coal.Sphere(radius), coal.Transform3s(np.eye(3), centre)
        best = np.inf
        for (_link, _place, shape), tf in zip(self.parts, self._placements()):
            res = coal.DistanceResult()
            best = min(best, coal.distance(shape, tf, ball, at, coal.DistanceRequest(), res))
        return best

    def self_distance(self, q: np.ndarray) -> float:
        """Smallest distance [m] over the SRDF's enabled self pairs, at q."""
        self.robot.update(q)
        tfs = self._placements()
        best = np.inf
        for i, j in self.self_pairs:
            res = coal.DistanceResult()
            best = min(best, coal.distance(self.parts[i][2], tfs[i], self.parts[j][2], tfs[j],
                                           coal.DistanceRequest(), res))
        return best


# ---------------------------------------------------------------------- gradient
def test_rows_match_finite_differences_of_the_distance(planar_arm, panda):
    """n^T (J_b - J_a) equals the central difference of the distance (smooth pairs)."""
    rng = np.random.default_rng(7)
    arm = Robot.from_dh([{"alpha": np.pi / 2, "a": 0.0, "d": 0.3},
                         {"alpha": 0.0, "a": 0.4, "d": 0.0},
                         {"alpha": 0.0, "a": 0.35, "d": 0.0},
                         {"alpha": np.pi / 2, "a": 0.0, "d": 0.0},
                         {"alpha": 0.0, "a": 0.0, "d": 0.25}])
    cases = [
        (arm, [ObstacleSpec(name="ball", shape="sphere", radius=0.1, position=[0.3, 0.2, 0.4]),
               ObstacleSpec(name="floor", shape="halfspace", normal=[0.2, 0.1, 1.0],
                            offset=-0.6)],
         robot_bodies(arm, radius=0.04)),
        (panda, [ObstacleSpec(name="ball", shape="sphere", radius=0.08,
                              position=[0.45, 0.1, 0.4])], None),
    ]
    checked = 0
    for robot, obstacles, bodies in cases:
        scene = CollisionScene(robot, obstacles, bodies=bodies)
        robot.collision = scene
        task = CollisionTask("avoid", robot, influence_distance=5.0, max_rows=40)
        A, lo, up = np.zeros((40, robot.n)), np.zeros(40), np.zeros(40)
        for _ in range(6):
            q = robot.random_configuration(rng)
            robot.update(q)
            task.fill(robot, A, lo, up)
            for row, res in enumerate(task.active):
                if not 0.01 < res.distance:  # smooth away from contact
                    continue
                a, b = scene.pairs[res.pair]
                if not isinstance(scene.geometry_model.geometryObjects[b].geometry,
                                  (coal.Sphere, coal.Capsule, coal.Halfspace)) \
                        and b >= scene.n_bodies:
                    continue
                if b < scene.n_bodies and not isinstance(
                        scene.geometry_model.geometryObjects[a].geometry,
                        (coal.Sphere, coal.Capsule)):
                    continue  # robot-robot pairs: only capsule pairs are smooth
                pair = np.array([res.pair])

                def dist(x, pair=pair, robot=robot, scene=scene):
                    robot.update(x)
                    return scene.distances(pair, np.inf)[0].distance

                h = 1e-6
                fd = np.array([(dist(q + h * e) - dist(q - h * e)) / (2 * h)
                               for e in np.eye(robot.n)])
                np.testing.assert_allclose(A[row], fd, atol=2e-5)
                checked += 1
            robot.update(q)
    assert checked >= 20


def test_witness_points_and_normal_conventions(panda):
    """Distance = n . (p_b - p_a) for separated pairs; a moved obstacle moves the distance."""
    ball = ObstacleSpec(name="ball", shape="sphere", radius=0.05, position=[0.6, 0.0, 0.4])
    scene = CollisionScene(panda, [ball])
    panda.update(np.array(Q0))
    pairs = scene.select_pairs(self_collision=False)
    res = scene.distances(pairs, np.inf)[0]
    assert res.distance == pytest.approx(res.normal @ (res.point_b - res.point_a), abs=1e-9)
    assert np.linalg.norm(res.point_b - [0.6, 0.0, 0.4]) == pytest.approx(0.05, abs=1e-9)
    scene.set_pose("ball", [0.6, 0.0, 0.5])
    moved = scene.distances(pairs, np.inf)[0]
    assert np.linalg.norm(moved.point_b - [0.6, 0.0, 0.5]) == pytest.approx(0.05, abs=1e-9)
    assert moved.distance != pytest.approx(res.distance)
    with pytest.raises(InputError, match="quaternion"):
        scene.set_pose("ball", [0, 0, 0], [0, 0, 0, 0])


def test_compiled_rows_equal_the_per_pair_reference(panda, monkeypatch):
    """fill (culling by spheres and boxes, rows in one compiled call) = the per-pair
    reference (no culling), to 1e-12.

    Panda (URDF hulls, self pairs, spheres, a box, a floor, a moving sphere; 12 rows, often
    more pairs in range, so the truncation to the nearest is exercised) and a DH arm
    (capsules). coal warm-starts each pair from its last query, so both start cold
    (``reset_queries``): then the same pairs give the same numbers.
    """
    from controller.collision.reference import reference_rows
    arm = Robot.from_dh([{"alpha": np.pi / 2, "a": 0.0, "d": 0.3},
                         {"alpha": 0.0, "a": 0.4, "d": 0.0},
                         {"alpha": 0.0, "a": 0.35, "d": 0.0}])
    ball = {"shape": "sphere", "radius": 0.06}
    cases = [
        (panda, [ObstacleSpec(name="b1", position=[0.45, 0.1, 0.4], **ball),
                 ObstacleSpec(name="b2", position=[0.2, -0.3, 0.6], **ball),
                 ObstacleSpec(name="crate", shape="box", size=[0.2, 0.3, 0.1],
                              position=[0.5, 0.0, 0.15]),
                 ObstacleSpec(name="floor", shape="halfspace", normal=[0.0, 0.0, 1.0],
                              offset=-0.05)], None),
        (arm, [ObstacleSpec(name="b1", position=[0.3, 0.2, 0.4], **ball)],
         robot_bodies(arm, radius=0.04)),
    ]
    rng = np.random.default_rng(16)
    filled = truncated = 0
    for robot, obstacles, bodies in cases:
        scene = CollisionScene(robot, obstacles, bodies=bodies)
        scene.set_velocity("b1", [0.1, -0.2, 0.3])
        robot.collision = scene
        task = CollisionTask("avoid", robot, influence_distance=0.3, max_rows=12)
        A, lo, up = np.full((12, robot.n), 7.0), np.full(12, 7.0), np.full(12, 7.0)
        for _ in range(40):
            robot.update(robot.random_configuration(rng))
            scene.reset_queries()
            task.fill(robot, A, lo, up)
            scene.reset_queries()
            A_ref, lo_ref, up_ref = reference_rows(task, robot)
            k = task.nearest.pair.size
            assert np.all(np.diff(task.nearest.distance) >= 0.0)  # nearest first
            np.testing.assert_allclose(A, A_ref, rtol=0.0, atol=1e-12)
            np.testing.assert_allclose(lo, lo_ref, rtol=0.0, atol=1e-12)
            assert (up == np.inf).all() and (up_ref == np.inf).all()
            assert (lo[k:] == -np.inf).all() and (A[k:] == 0.0).all()
            filled += k
            truncated += len(scene.distances(task.pairs, 0.3)) > 12
        assert filled > 12 * 40 // 3
    assert truncated >= 5
    # without the compiled kernel, fill runs the reference itself (the same rows)
    import controller.collision.scene as scene_module
    import tasks.collision as task_module
    monkeypatch.setattr(scene_module, "COMPILED_KERNEL", False)
    monkeypatch.setattr(task_module, "COMPILED_KERNEL", False)
    scene.reset_queries()
    task.fill(robot, A, lo, up)
    np.testing.assert_allclose(A, A_ref, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(lo, lo_ref, rtol=0.0, atol=1e-12)
    assert [p.pair for p in task.active] == task.nearest.pair.tolist()


def _segment_point_distance(p0: np.ndarray, p1: np.ndarray, c: np.ndarray) -> float:
    t = np.clip((c - p0) @ (p1 - p0) / max((p1 - p0) @ (p1 - p0), 1e-18), 0.0, 1.0)
    return float(np.linalg.norm(p0 + t * (p1 - p0) - c))


def test_a_planar_dh_arm_with_capsules_keeps_clear_of_a_sphere():
    """Seed-style planar 3R (DH, links 0.5 m, capsules of radius 3 cm from ``collision:``).

    Its tip is driven through a sphere on the plane; the distance of each link segment to the
    centre (computed here from the link frames, minus the radii) stays >= d_s - 2 mm, and
    without the level the same run goes through.
    """
    ball, radius, d_s = np.array([0.62, 1.12, 0.0]), 0.06, 0.02

    def raw(collision: bool) -> dict:
        stack = [{"name": "tip", "tasks": [{"type": "point", "name": "tip", "frame": "ee",
                                            "axes": ["x", "y"], "gain": 2.0,
                                            "target_position": [0.3, 1.2, 0.0]}]}]
        if collision:
            stack.insert(0, {"name": "safety", "tasks": [{
                "type": "collision", "name": "avoid", "safety_distance": d_s,
                "influence_distance": 0.1, "damping_speed": 0.3}]})
        return {"robot": {"dh": [{"alpha": 0, "a": 0.5, "d": 0}] * 3},
                "control": {"rate_hz": 500}, "limits": {"velocity": 2.0},
                "collision": {"radius": 0.03},
                "obstacles": [{"name": "ball", "shape": "sphere", "radius": radius,
                               "position": ball.tolist()}],
                "stack": stack, "method": {"name": "hqp", "fallback": ["zero"]},
                "q0": [0.2, 0.6, 0.6]}

    mins = {}
    for collision in (True, False):
        cfg = load_config(raw(collision))
        robot = cfg.robot

        def probe(q, robot=robot):
            robot.update(q)
            ends = [robot.point_position(f) for f in ("base", "link1", "link2", "link3")]
            return min(_segment_point_distance(ends[i], ends[i + 1], ball)
                       for i in range(3)) - radius - 0.03

        _q, seen = _run(cfg, 800, probe, every=10, stop_below=-0.01)
        mins[collision] = min(seen)
    assert mins[False] < 0.0
    assert mins[True] >= d_s - 0.002


# ---------------------------------------------------------------------- closed loops
def _hand_config(collision: bool, *, ball: list[float], radius: float) -> dict:
    stack = [{"name": "hand", "tasks": [{"type": "point", "name": "hand", "frame": HAND,
                                         "axes": ["x", "y", "z"], "gain": 2.0,
                                         "target_position": [0.6, 0.0, 0.25]}]}]
    if collision:
        stack.insert(0, {"name": "safety", "tasks": [{
            "type": "collision", "name": "avoid", "obstacles": ["ball"], "self": False,
            "safety_distance": 0.03, "influence_distance": 0.15, "damping_speed": 0.5}]})
    return {"robot": {"model": "panda"}, "control": {"rate_hz": 1000},
            "limits": {"acceleration": 10.0},
            "obstacles": [{"name": "ball", "shape": "sphere", "radius": radius,
                           "position": ball}],
            "stack": stack, "method": {"name": "hqp", "fallback": ["zero"]}, "q0": Q0}


def _run(cfg, cycles: int, probe, *, every: int = 25, stop_below: float = -np.inf
         ) -> tuple[np.ndarray, list[float]]:
    """Closed loop at cfg's rate; ``probe(q)`` every ``every`` cycles (stop once below)."""
    ctrl = Controller.from_config(cfg)
    q, qd, seen = cfg.q0.copy(), np.zeros(cfg.robot.n), []
    for k in range(cycles):
        sol = ctrl.step(q, qdot_prev=qd)
        assert sol.info["fallback"] is None
        qd = sol.qdot
        q = q + cfg.dt * qd
        if k % every == 0 or k == cycles - 1:
            seen.append(probe(q))
            if seen[-1] < stop_below:
                break
    return q, seen


def test_hand_through_a_sphere_stops_at_the_safety_distance_and_goes_around():
    """1 kHz, 2.5 s: the hand task's straight line runs through the sphere.

    With the collision level the meshes keep >= d_s - 2 mm from the sphere (the oracle's
    distance) and the hand still gets to its target, around the sphere (the motion that
    does not approach is kept: the error ends below a tenth of the initial 0.38 m); without
    it the same run penetrates the sphere.
    """
    ball, radius, d_s = np.array([0.45, 0.0, 0.35]), 0.06, 0.03
    results = {}
    for collision in (True, False):
        cfg = load_config(_hand_config(collision, ball=ball.tolist(), radius=radius))
        oracle = MeshOracle(cfg.robot)
        q, seen = _run(cfg, 2500, lambda x, o=oracle: o.to_sphere(x, ball, radius),
                       stop_below=-0.01)
        cfg.robot.update(q)
        results[collision] = (min(seen), cfg.robot.point_position(HAND))
    (d_avoid, hand_avoid), (d_free, _hand_free) = results[True], results[False]
    assert d_free < 0.0  # the test is real: without the level the hand goes through
    assert d_avoid >= d_s - 0.002
    start = np.array([0.3069, 0.0, 0.4869])  # the hand at Q0
    target = np.array([0.6, 0.0, 0.25])
    assert np.linalg.norm(hand_avoid - target) < 0.1 * np.linalg.norm(start - target)


def test_folding_the_panda_onto_itself_stops_before_contact():
    """A posture target that folds the forearm onto the upper arm: every enabled pair clears.

    500 Hz, 2 s; the oracle checks every SRDF-enabled pair of the URDF's meshes.
    """
    folded = [0.0, 0.3, 0.0, -3.0, 0.0, 0.5, 0.8]
    d_s = 0.02

    def raw(collision: bool) -> dict:
        stack = [{"name": "posture", "tasks": [{"type": "posture", "name": "posture",
                                                "target": folded, "gain": 2.0}]}]
        if collision:
            stack.insert(0, {"name": "safety", "tasks": [{
                "type": "collision", "name": "self", "obstacles": [], "self": True,
                "safety_distance": d_s, "influence_distance": 0.1}]})
        return {"robot": {"model": "panda"}, "control": {"rate_hz": 500},
                "collision": {"padding": 0.0}, "stack": stack,
                "method": {"name": "hqp", "fallback": ["zero"]}, "q0": Q0}

    mins = {}
    for collision in (True, False):
        cfg = load_config(raw(collision))
        oracle = MeshOracle(cfg.robot)
        _q, seen = _run(cfg, 1000, oracle.self_distance, every=20, stop_below=-0.005)
        mins[collision] = min(seen)
    assert mins[False] < 0.0
    assert mins[True] >= d_s - 0.002


# ---------------------------------------------------------------------- config errors
def _panda(**extra) -> dict:
    raw = {"robot": {"model": "panda"},
           "stack": [{"name": "safety", "tasks": [{"type": "collision", "name": "avoid"}]},
                     {"name": "hand", "tasks": [{"type": "frame", "name": "hand"}]}],
           "method": {"name": "hqp", "fallback": ["zero"]},
           "obstacles": [{"name": "ball", "shape": "sphere", "radius": 0.1,
                          "position": [0.5, 0, 0.3]}]}
    raw.update(extra)
    return raw


def _problems(raw: dict) -> dict[str, str]:
    with pytest.raises(ConfigError) as info:
        load_config(raw)
    return {p.path: str(p) for p in info.value.problems}


def test_bad_obstacles_are_config_errors_with_their_yaml_paths():
    """Unknown shape, negative radius, a name used twice, a missing size, a bad quaternion."""
    found = _problems(_panda(obstacles=[
        {"name": "a", "shape": "cone", "radius": 0.1},
        {"name": "b", "shape": "sphere", "radius": -0.1},
        {"name": "b", "shape": "sphere", "radius": 0.1},
        {"name": "c", "shape": "box"},
        {"name": "d", "shape": "sphere", "radius": 0.1, "quaternion": [0, 0, 0, 0]},
        {"name": "e", "shape": "sphere", "radius": 0.1, "colour": "red"},
    ]))
    assert "cone" in found["obstacles[0].shape"]
    assert "-0.1" in found["obstacles[1].radius"]
    assert "twice" in found["obstacles[2].name"]
    assert "size" in found["obstacles[3].size"]
    assert "quaternion" in found["obstacles[4].quaternion"]
    assert "unknown key" in found["obstacles[5].colour"]


def test_bad_collision_task_parameters_are_config_errors():
    """d_infl <= d_safe, an unknown obstacle, an unknown link, a DH robot without radii."""
    raw = _panda()
    raw["stack"][0]["tasks"][0].update(safety_distance=0.1, influence_distance=0.05)
    assert "safety_distance" in _problems(raw)["stack[0].tasks[0].influence_distance"]
    raw = _panda()
    raw["stack"][0]["tasks"][0].update(obstacles=["nope"])
    assert "ball" in _problems(raw)["stack[0].tasks[0].obstacles[0]"]
    raw = _panda()
    raw["stack"][0]["tasks"][0].update(links=["panda_link9"])
    assert "panda_link4" in _problems(raw)["stack[0].tasks[0].links[0]"]
    dh = {"robot": {"dh": [{"alpha": 0, "a": 0.5, "d": 0}] * 3},
          "collision": {"radius": [0.05, -1, 0.05]},
          "stack": [{"name": "s", "tasks": [{"type": "collision", "name": "avoid"}]}]}
    assert "radius" in _problems(dh)["collision.radius"]


@pytest.mark.parametrize("method", ["sns", "pinv", "task_priority", "augmented",
                                    "reduced_gradient"])
def test_methods_without_inequality_levels_reject_a_collision_level(method):
    """At load time, naming the method and saying to use hqp."""
    found = _problems(_panda(method={"name": method, "fallback": ["zero"]}))
    assert "hqp" in found["method.name"] and method in found["method.name"]


def test_hqp_with_a_fallback_that_cannot_take_it_is_refused():
    """The fallback chain is checked too (panda.yaml's [sns, zero] with a collision level)."""
    found = _problems(_panda(method={"name": "hqp", "fallback": ["sns", "zero"]}))
    assert "hqp" in found["method.fallback[0]"]


def test_the_obstacle_table_scenario_keeps_clear_and_crosses_the_table():
    """config/scenarios/panda_obstacle_table.yaml, hqp: d >= d_s - 2 mm on the meshes of the
    URDF (the oracle, against the sphere), the TCP reaches the end's x, y above the table."""
    from controller.compare import runner
    from controller.compare.scenario import load_scenario, select_methods

    root = Path(__file__).resolve().parents[1]
    sc = select_methods(load_scenario(root / "config" / "scenarios" / "panda_obstacle_table.yaml"),
                        ["hqp"])
    out = runner.run_all([sc], jobs=1, progress=False)
    assert not out.failures
    (res,) = out.results
    cfg = load_config(sc.config)
    oracle = MeshOracle(cfg.robot)
    ball = cfg.raw["obstacles"][0]
    d = [oracle.to_sphere(q, np.array(ball["position"]), ball["radius"])
         for q in res.series["q"][::2]]
    assert min(d) >= 0.02 - 0.002
    cfg.robot.update(res.series["q"][-1])
    tcp = cfg.robot.point_position(HAND)
    assert np.linalg.norm(tcp[:2] - [0.55, 0.25]) < 0.02 and tcp[2] > 0.2 + 0.02
