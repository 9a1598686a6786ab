"""Scenario YAML loading and validation: every problem reported with the file and its key."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from controller.compare import scenario as scn
from controller.errors import ConfigError, UnknownNameError

SCENARIOS = Path(__file__).resolve().parent.parent / "config" / "scenarios"
SHIPPED = sorted(SCENARIOS.glob("*.yaml"))

INLINE_4R = {
    "robot": {"dh": [{"alpha": 0, "a": 0.5, "d": 0}] * 4},
    "control": {"dt": 0.01},
    "limits": {"velocity": [4, 2, 1, 1]},
    "stack": [{"name": "ee", "tasks": [{"type": "point", "name": "ee", "axes": ["x", "y"], "gain": 5.0}]}],
    "q0": [0.1, 0.2, 0.3, 0.4],
}


def _write(tmp_path, data, name="s.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return path


def _problems(path):
    with pytest.raises(ConfigError) as info:
        sc = scn.load_scenario(path)
        scn.check_config(sc)
    assert info.value.file == str(path)
    assert str(path) in str(info.value)
    return {p.path: p for p in info.value.problems}


def test_shipped_scenarios_load_and_match_their_configs():
    names = {p.stem for p in SHIPPED}
    assert {"seed_ex3_4r", "seed_ex4_3r", "line_4r_saturation", "circle_3r_algorithmic_singularity",
            "panda_circle_limits", "random_1000"} <= names
    for path in SHIPPED:
        sc = scn.load_scenario(path)
        scn.check_config(sc)
        assert sc.name == path.stem and sc.methods
    rnd = scn.load_scenario(SCENARIOS / "random_1000.yaml")
    assert rnd.spec.count == 1000 and rnd.spec.m_values == (2, 3, 6) and rnd.spec.n_range == (3, 10)
    ex3 = scn.load_scenario(SCENARIOS / "seed_ex3_4r.yaml")
    assert [m.label for m in ex3.methods] == ["pinv", "sns", "sns_optimal", "hqp"]
    assert ex3.methods[2].options == {"optimal": True}
    assert ex3.methods[1].expected["qdot"] == [2.8235, 2.0, 1.0, 0.7059]


def test_every_problem_is_reported_with_its_key(tmp_path):
    path = _write(tmp_path, {
        "kind": "trajectory", "config": {"robot": {}},
        "methods": ["pinv", {"name": "nope"}, {"name": "sns", "label": "pinv"},
                    {"name": "hqp", "options": 3, "expected": {"qdot": "x", "bogus": 1}}],
        "path": {"task": "ee", "type": "spiral"}, "dt": -1, "extra": 1,
    })
    probs = _problems(path)
    for key in ("methods[1].name", "methods[2].label", "methods[3].options", "methods[3].expected.qdot",
                "methods[3].expected.bogus", "path.type", "duration", "dt", "extra"):
        assert key in probs, (key, sorted(probs))
    assert "nope" in str(probs["methods[1].name"].value)


def test_yaml_syntax_error_and_missing_file(tmp_path):
    bad = _write(tmp_path, "kind: oneshot\nmethods: [pinv\n")
    probs = _problems(bad)
    assert any(k.startswith("<yaml") for k in probs)
    assert "<file>" in _problems(tmp_path / "absent.yaml")


def test_config_problems_are_prefixed_with_the_config(tmp_path):
    path = _write(tmp_path, {"kind": "oneshot", "methods": ["pinv"],
                             "config": {**INLINE_4R, "stack": [{"name": "ee", "tasks": [{"type": "pointy", "name": "x"}]}]}})
    probs = _problems(path)
    assert any(k.startswith("config -> <mapping>: stack[0].tasks[0].type") for k in probs), sorted(probs)
    missing = _write(tmp_path, {"kind": "oneshot", "methods": ["pinv"], "config": "nowhere.yaml"}, "m.yaml")
    assert "config" in _problems(missing)


def test_checks_against_the_config(tmp_path):
    path = _write(tmp_path, {
        "kind": "trajectory", "duration": 0.1, "config": INLINE_4R, "methods": ["pinv"],
        "q0": [0.0, 0.0], "targets": {"ghost": {"velocity": [0, 0]}, "ee": {"spin": [1]}},
        "path": {"task": "ee", "type": "line", "start": [0, 0, 0, 0], "end": [1, 1, 1, 1],
                 "fields": {"position": "place"}},
    })
    probs = _problems(path)
    assert {"q0", "targets.ghost", "targets.ee.spin", "path.fields.position", "path.fields.velocity"} <= set(probs)


def test_number_expressions_and_defaults(tmp_path):
    path = _write(tmp_path, {
        "kind": "trajectory", "duration": "1/2", "config": INLINE_4R,
        "methods": [{"name": "hqp", "options": {"step": "1/4"}}],
        "path": {"task": "ee", "type": "circle", "center": [1, "sqrt(4)", 0], "radius": "0.1",
                 "period": 2, "phase": "pi/2"},
    })
    sc = scn.load_scenario(path)
    scn.check_config(sc)
    assert sc.duration == 0.5 and sc.dt is None and sc.methods[0].options == {"step": 0.25}
    p, v = sc.path.at(0.0, duration=sc.duration)
    np.testing.assert_allclose(p, [1.0, 2.1, 0.0], atol=1e-12)  # centre + r * w at phase pi/2
    np.testing.assert_allclose(v, [-0.1 * np.pi, 0.0, 0.0], atol=1e-12)


def test_line_path_holds_at_the_end():
    path = scn.PathSpec(task="ee", type="line", start=(0.0, 0.0, 0.0), end=(1.0, 2.0, 0.0), travel_time=0.5)
    p, v = path.at(0.25, duration=1.0)
    np.testing.assert_allclose(p, [0.5, 1.0, 0.0])
    np.testing.assert_allclose(v, [2.0, 4.0, 0.0])
    p, v = path.at(0.75, duration=1.0)
    np.testing.assert_allclose(p, [1.0, 2.0, 0.0])
    np.testing.assert_allclose(v, 0.0)


def test_select_methods_and_overrides():
    ex3 = scn.load_scenario(SCENARIOS / "seed_ex3_4r.yaml")
    sel = scn.select_methods(ex3, ["sns_optimal", "pinv", "augmented"])
    assert [m.label for m in sel.methods] == ["sns_optimal", "pinv", "augmented"]
    assert [m.label for m in scn.select_methods(ex3, ["sns"]).methods] == ["sns"]  # label first
    line = scn.load_scenario(SCENARIOS / "line_4r_saturation.yaml")
    by_name = scn.select_methods(line, ["hqp"])  # no label "hqp": every entry of that method
    assert [(m.label, m.name) for m in by_name.methods] == [("hqp_scaling", "hqp")]
    with pytest.raises(UnknownNameError) as info:
        scn.select_methods(ex3, ["magic"])
    assert "hqp" in info.value.known
    rnd = scn.load_scenario(SCENARIOS / "random_1000.yaml")
    small = scn.with_overrides(rnd, seed=5, count=20)
    assert (small.spec.seed, small.spec.count) == (5, 20) and rnd.spec.count == 1000
    assert scn.with_overrides(ex3, seed=5) is ex3


def test_random_scenario_problems(tmp_path):
    path = _write(tmp_path, {"kind": "random", "count": 0, "m": [2, "x"], "n": [5, 3],
                             "infeasible": 2.0, "load": [3, 1], "methods": ["pinv"]})
    probs = _problems(path)
    assert {"count", "m", "n", "infeasible", "load"} <= set(probs)
