"""YAML configuration: schema, number expressions, and every kind of error with its path."""

from __future__ import annotations

import copy
import math
import os
from pathlib import Path

import numpy as np
import pytest
import yaml

from controller.config import ZERO, load_config
from controller.config_schema import ExpressionError, eval_number, is_number_expression, numbers_in
from controller.errors import ConfigError
from controller.models import urdf_path
from controller.qp import installed_backends

ROOT = Path(__file__).resolve().parents[1]
SEED = ROOT / "config" / "seed"


def planar(n: int = 4) -> dict:
    """A minimal valid configuration: nR planar arm, ee velocity task, sns."""
    return {
        "robot": {"dh": [{"alpha": 0, "a": 0.5, "d": 0} for _ in range(n)]},
        "control": {"rate_hz": 100},
        "limits": {"velocity": [4, 2, 1, 1][:n] + [1] * max(0, n - 4)},
        "stack": [{"name": "primary", "tasks": [
            {"type": "frame", "name": "ee", "axes": ["x", "y"], "gain": 0, "twist": [0, 10]}]}],
        "method": {"name": "sns"},
        "q0": [0.0] * n,
    }


def problems_of(source) -> dict[str, str]:
    with pytest.raises(ConfigError) as info:
        load_config(source)
    return {p.path: str(p) for p in info.value.problems}


# ---------------------------------------------------------------------- numbers
@pytest.mark.parametrize("text, value", [
    ("pi/2", math.pi / 2), ("-2*pi/3", -2 * math.pi / 3), ("-sqrt(3)", -math.sqrt(3)),
    ("1e-3", 1e-3), ("deg(30)", math.pi / 6), ("2**-1", 0.5), ("atan2(1, 1)", math.pi / 4),
])
def test_number_expressions(text, value):
    assert eval_number(text) == pytest.approx(value, rel=1e-15)
    assert is_number_expression(text)


@pytest.mark.parametrize("text", ["x", "e", "panda_hand", "q[1]", "__import__('os')", "1/0",
                                  "sqrt(-1)", "pi pi", "lambda: 1", "a.b"])
def test_non_numbers_are_refused(text):
    assert not is_number_expression(text)
    if text != "e":
        with pytest.raises(ExpressionError):
            eval_number(text)


def test_numbers_in_converts_nested_strings_only():
    out = numbers_in({"a": ["pi", "x", 1], "b": {"c": "-sqrt(3)"}, "d": "ee"})
    assert out == {"a": [math.pi, "x", 1], "b": {"c": -math.sqrt(3)}, "d": "ee"}


# ---------------------------------------------------------------------- valid files
def test_seed_ex4_loads_with_expressions():
    cfg = load_config(SEED / "ex4_3r.yaml")
    assert cfg.q0 == pytest.approx([math.pi / 2, math.pi / 3, -2 * math.pi / 3])
    assert cfg.method == "reduced_gradient"
    assert cfg.fallback[-1] == ZERO and "hqp" in cfg.fallback
    assert cfg.dt == pytest.approx(0.01) and cfg.rate_hz == pytest.approx(100.0)
    assert cfg.stack.level_names == ["primary", "auxiliary"]
    assert cfg.stack.tasks["ee"].feedforward() == pytest.approx([1.0, -math.sqrt(3)])
    assert [o.name for o in cfg.stack.objectives] == ["H"]
    assert cfg.node["namespace"] == "redctl/planar_3r" and cfg.node["wire"] == "zenoh-ext"
    assert cfg.node["mode"] == "peer"
    assert cfg.raw["robot"]["dh"][0]["a"] == 1


def test_mapping_source_and_defaults():
    cfg = load_config(planar())
    assert cfg.file == "<mapping>"
    assert cfg.robot.n == 4
    assert cfg.robot.velocity_limits == pytest.approx([4, 2, 1, 1])
    assert cfg.stack.velocity_limits == pytest.approx([4, 2, 1, 1])
    assert cfg.fallback == [ZERO]
    assert cfg.targets == {}
    assert cfg.guard_tolerance == 1e-9
    assert cfg.node["state_timeout"] == 0.1 and cfg.node["target_timeout"] == 0.5


def test_method_string_shorthand_and_dt():
    raw = planar()
    raw["method"] = "pinv"
    raw["control"] = {"dt": 0.002}
    cfg = load_config(raw)
    assert cfg.method == "pinv" and cfg.dt == 0.002 and cfg.rate_hz == pytest.approx(500.0)


def test_limits_scalar_list_and_position():
    raw = planar()
    raw["limits"] = {"velocity": 2.0, "acceleration": [10, 10, "inf", 10],
                     "position": {"lower": "-pi", "upper": [1, 2, 3, 4]}}
    cfg = load_config(raw)
    assert cfg.robot.velocity_limits == pytest.approx([2, 2, 2, 2])
    assert cfg.stack.acceleration_limits[2] == math.inf
    assert cfg.stack.lower_position_limits == pytest.approx([-math.pi] * 4)
    assert cfg.stack.upper_position_limits == pytest.approx([1, 2, 3, 4])


def test_targets_are_applied_once():
    raw = planar()
    raw["targets"] = {"ee": {"twist": [1, "-sqrt(3)"]}}
    cfg = load_config(raw)
    assert cfg.targets == {"ee": {"twist": [1.0, -math.sqrt(3)]}}
    assert cfg.stack.tasks["ee"].feedforward() == pytest.approx([1.0, -math.sqrt(3)])


def test_urdf_path_relative_to_the_yaml_file(tmp_path):
    rel = os.path.relpath(urdf_path("ur5"), tmp_path)
    text = yaml.safe_dump({
        "robot": {"urdf": rel, "ee_frame": "tool0", "name": "my_ur5"},
        "stack": [{"name": "tool", "tasks": [{"type": "frame", "name": "tool",
                                              "axes": ["x", "y", "z"]}]}],
        "method": {"name": "hqp", "options": {"backend": installed_backends()[0]}},
    })
    (tmp_path / "ur5.yaml").write_text(text)
    cfg = load_config(tmp_path / "ur5.yaml")
    assert cfg.robot.n == 6 and cfg.robot.name == "my_ur5"
    assert cfg.method_options == {"backend": installed_backends()[0]}


def test_example_robot_data_model_with_locked_joints():
    raw = {"robot": {"model": "panda"},
           "stack": [{"name": "hand", "tasks": [{"type": "frame", "name": "hand"}]}]}
    assert load_config(raw).robot.n == 7
    raw["robot"]["locked_joints"] = ["panda_finger_joint1", "panda_finger_joint2", "panda_joint7"]
    assert load_config(raw).robot.n == 6


def test_weights_inertia_list_and_matrix():
    raw = planar(3)
    raw["method"] = {"name": "pinv", "options": {"weights": "inertia"}}
    raw["robot"]["dh"] = [dict(r, mass=1.0, inertia=[0.01, 0.01, 0.01]) for r in raw["robot"]["dh"]]
    assert load_config(raw).stack.weights_spec == "inertia"
    raw["method"]["options"]["weights"] = [1, 2, 3]
    assert np.allclose(load_config(raw).stack.weights_spec, np.diag([1, 2, 3]))
    raw["method"]["options"]["weights"] = [[2, 0, 0], [0, 2, 0], [0, 0, 2]]
    assert np.allclose(load_config(raw).stack.weights_spec, 2 * np.eye(3))


def test_fallback_entries_with_options():
    raw = planar()
    raw["method"] = {"name": "pinv", "fallback": [{"name": "hqp", "options": {
        "backend": installed_backends()[-1]}}, "sns"]}
    cfg = load_config(raw)
    assert cfg.fallback == ["hqp", "sns", ZERO]
    assert cfg.fallback_options["hqp"] == {"backend": installed_backends()[-1]}


# ---------------------------------------------------------------------- errors
def test_unknown_key_lists_the_allowed_ones():
    raw = planar()
    raw["stack"][0]["tasks"][0]["speed"] = 1
    raw["colour"] = "red"
    probs = problems_of(raw)
    assert "stack[0].tasks[0].speed" in probs and "twist" in probs["stack[0].tasks[0].speed"]
    assert "colour" in probs and "robot" in probs["colour"]


def test_wrong_type():
    raw = planar()
    raw["control"]["rate_hz"] = "fast"
    raw["stack"][0]["tasks"] = {"type": "frame"}
    probs = problems_of(raw)
    assert "control.rate_hz" in probs and "'fast'" in probs["control.rate_hz"]
    assert "stack[0].tasks" in probs and "list" in probs["stack[0].tasks"]


def test_wrong_vector_length_per_joint():
    raw = planar()
    raw["limits"]["velocity"] = [1, 2]
    raw["q0"] = [0, 0, 0]
    probs = problems_of(raw)
    assert "4 entries" in probs["limits.velocity"] and "got 2" in probs["limits.velocity"]
    assert "4 entries" in probs["q0"]


def test_unknown_frame_lists_the_known_ones():
    raw = planar()
    raw["stack"][0]["tasks"][0]["frame"] = "hand"
    probs = problems_of(raw)
    msg = probs["stack[0].tasks[0].frame"]
    assert "unknown frame" in msg and "'hand'" in msg and "link2" in msg and "ee" in msg


def test_unknown_method_lists_the_methods():
    raw = planar()
    raw["method"]["name"] = "hqpp"
    msg = problems_of(raw)["method.name"]
    assert "hqpp" in msg and "sns" in msg and "reduced_gradient" in msg


def test_unknown_backend_lists_the_installed():
    raw = planar()
    raw["method"] = {"name": "hqp", "options": {"backend": "cplex"}}
    msg = problems_of(raw)["method.options.backend"]
    assert "cplex" in msg and all(b in msg for b in installed_backends())


def test_a_qpsolvers_backend_is_accepted_and_an_uninstalled_one_lists_the_installed():
    raw = planar()
    raw["method"] = {"name": "hqp", "options": {"backend": "qpsolvers:daqp"}}
    assert load_config(raw).method_options == {"backend": "qpsolvers:daqp"}
    raw["method"] = {"name": "hqp", "options": {"backend": "qpsolvers:mosek"}}
    msg = problems_of(raw)["method.options.backend"]
    assert "qpsolvers:mosek" in msg and all(b in msg for b in installed_backends())
    assert "qpsolvers:daqp" in msg


def test_unknown_task_type_lists_the_types():
    raw = planar()
    raw["stack"][0]["tasks"][0]["type"] = "framez"
    msg = problems_of(raw)["stack[0].tasks[0].type"]
    assert "framez" in msg and "implicit" in msg and "posture" in msg


def test_unknown_method_option_and_stack_a_method_cannot_take():
    raw = planar()
    raw["method"] = {"name": "pinv", "options": {"dampnig": 0.1}}
    assert "method.options.dampnig" in problems_of(raw)
    raw["method"] = {"name": "hqp", "options": {"stpe": 1.0}}
    assert "method.options.stpe" in problems_of(raw)
    raw["method"] = {"name": "pinv"}
    raw["stack"].append({"name": "range", "tasks": [
        {"type": "joint_range", "name": "range", "lower": -1, "upper": 1}]})
    msg = problems_of(raw)["method.name"]
    assert "inequality" in msg


def test_every_bad_method_option_is_reported_at_its_yaml_path():
    raw = planar()
    raw["method"] = {"name": "sns", "options": {"rcond": 2, "tol": -1, "stpe": 1,
                                                "weights": "inertia"},
                     "fallback": ["pinv", {"name": "hqp", "options": {
                         "tol": "x", "scaling": ["yes"], "backend": "cplex", "fast": True}}]}
    probs = problems_of(raw)
    assert "a number in (0, 1)" in probs["method.options.rcond"]
    assert "a number >= 0" in probs["method.options.tol"]
    assert "unknown option" in probs["method.options.stpe"] and "res_tol" in probs[
        "method.options.stpe"]
    assert "takes no weights" in probs["method.options.weights"]
    assert "hqp option 'tol'" in probs["method.fallback[1].options.tol"]
    assert "bool" in probs["method.fallback[1].options.scaling"]
    assert "cplex" in probs["method.fallback[1].options.backend"]
    assert "method.fallback[1].options.fast" not in probs


def test_missing_required_keys():
    raw = planar()
    raw["stack"].append({"name": "aux", "tasks": [{"type": "implicit", "frame": "link2"}]})
    del raw["stack"][0]["name"]
    probs = problems_of(raw)
    assert "stack[0].name" in probs
    assert "stack[1].tasks[0].name" in probs and "stack[1].tasks[0].shape" in probs


def test_constructor_errors_carry_the_parameter_path():
    raw = planar()
    raw["objectives"] = [{"type": "trig_sum", "name": "H",
                          "terms": [{"joint": 2, "fn": "sin2"}, {"joint": 3, "fn": "tan"}]}]
    raw["stack"][0]["tasks"][0]["axes"] = ["x", "w"]
    probs = problems_of(raw)
    assert "objectives[0].terms[1].fn" in probs
    assert "stack[0].tasks[0].axes[1]" in probs


def test_robot_problems():
    assert "robot" in problems_of({"robot": {"dh": [], "model": "panda"}, "stack": []})
    raw = planar()
    raw["robot"]["dh"][1] = {"alpha": 0, "a": "half", "colour": 1}
    probs = problems_of(raw)
    assert {"robot.dh[1].a", "robot.dh[1].d", "robot.dh[1].colour"} <= set(probs)
    raw = {"robot": {"model": "pandaa"}, "stack": [{"name": "a", "tasks": []}]}
    assert "panda" in problems_of(raw)["robot.model"]


def test_targets_problems():
    raw = planar()
    raw["targets"] = {"nope": {"twist": [1, 2]}, "ee": {"twist": [1, 2, 3]}}
    probs = problems_of(raw)
    assert "targets.nope" in probs and "ee" in probs["targets.nope"]
    assert "targets.ee.twist" in probs


def test_node_problems():
    raw = planar()
    raw["node"] = {"state_timeout": -1, "listen": "localhost", "wire": "xml", "lisen": 1,
                   "zenoh_config": "missing.json5", "mode": "server", "namespace": "a/*/b"}
    probs = problems_of(raw)
    assert {"node.state_timeout", "node.listen[0]", "node.wire", "node.lisen",
            "node.zenoh_config", "node.mode", "node.namespace"} <= set(probs)


def test_node_settings():
    raw = planar()
    raw["robot"]["name"] = "my arm"
    cfg = load_config(raw)
    assert cfg.node["namespace"] == "redctl/my_arm"
    raw["node"] = {"namespace": "lab/arm1", "mode": "client", "connect": "tcp/127.0.0.1:7447",
                   "zenoh_config": {"transport/auth/usrpwd/user": "u"}, "wire": "json"}
    node = load_config(raw).node
    assert node["namespace"] == "lab/arm1" and node["mode"] == "client"
    assert node["connect"] == ["tcp/127.0.0.1:7447"] and node["listen"] == []
    assert node["zenoh_config"] == {"transport/auth/usrpwd/user": "u"} and node["wire"] == "json"


def test_several_errors_are_all_reported_with_lines(tmp_path):
    raw = planar()
    raw["limits"]["velocity"] = [1, 2]
    raw["method"]["name"] = "nope"
    raw["stack"][0]["tasks"][0]["frame"] = "hand"
    raw["control"]["rate_hz"] = -5
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    with pytest.raises(ConfigError) as info:
        load_config(path)
    err = info.value
    assert err.file == str(path)
    paths = {p.path for p in err.problems}
    assert {"limits.velocity", "method.name", "stack[0].tasks[0].frame", "control.rate_hz"} <= paths
    assert all("[line " in p.message for p in err.problems)
    assert f"{len(err.problems)} error(s)" in str(err)


def test_malformed_yaml_reports_line_and_column(tmp_path):
    path = tmp_path / "mal.yaml"
    path.write_text("robot:\n  dh: [\n  - {a: 1\nstack: x\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    (problem,) = info.value.problems
    assert problem.path == "<yaml>" and "line 3, column 3" in problem.message
    assert str(path) in str(info.value)


def test_duplicate_keys_and_missing_file(tmp_path):
    path = tmp_path / "dup.yaml"
    text = yaml.safe_dump(planar(), sort_keys=False) + "q0: [1, 1, 1, 1]\n"
    path.write_text(text)
    assert "q0" in problems_of(path)
    assert "<file>" in problems_of(tmp_path / "absent.yaml")


def test_input_mapping_is_not_modified():
    raw = planar()
    before = copy.deepcopy(raw)
    load_config(raw)
    assert raw == before


def test_the_annotated_example_of_the_docs_loads():
    text = (ROOT / "docs" / "yaml.md").read_text()
    block = text.split("```yaml\n", 1)[1].split("```", 1)[0]
    cfg = load_config(yaml.safe_load(block))
    assert cfg.method == "reduced_gradient" and cfg.stack.level_names == ["primary", "auxiliary"]
    assert cfg.node["listen"] == ["tcp/127.0.0.1:7447"] and cfg.node["wire"] == "zenoh-ext"


def test_every_bad_parameter_of_one_task_is_reported():
    cfg = planar(3)
    cfg["stack"].append({"name": "aux", "tasks": [{
        "type": "implicit", "name": "circle", "shape": "circle", "planar": True,
        "frame": "link9", "center": [0, 1.5], "radius_squared": "abc", "gain": -1}]})
    found = problems_of(cfg)
    base = "stack[1].tasks[0]"
    assert {f"{base}.frame", f"{base}.center", f"{base}.radius_squared", f"{base}.gain"} \
        <= set(found), found
    assert "link9" in found[f"{base}.frame"] and "'abc'" in found[f"{base}.radius_squared"]
    assert f"{base}.radius" not in found  # no follow-on error from the dropped keys
