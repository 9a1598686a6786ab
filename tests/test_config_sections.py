"""controller.config by section: each section module alone, the node defaults in one table,
the namespace rule, and the package's imports (no runtime, no function-local import)."""

from __future__ import annotations

import argparse
import ast
import dataclasses
import subprocess
import sys
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pytest

from controller.config import NODE_RANGE_KEYS, NodeSettings, Problems, load_config
from controller.config.control import Control, build_control
from controller.config.limits import Limits, build_limits
from controller.config.method import MethodChoice, build_method_choice
from controller.config.node import NODE_KEYS, build_node
from controller.config.robot import build_robot
from controller.config.stack import build_levels
from controller.config.targets import build_targets
from controller.methods import ZERO, method_class, split_weights
from controller.node.keys import default_namespace, is_namespace
from controller.node.plausibility import Ranges

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "controller" / "config"
DH3 = {"dh": [{"alpha": 0, "a": 0.5, "d": 0} for _ in range(3)], "name": "three"}


def paths(problems: Problems) -> set[str]:
    return {p.path for p in problems.items}


def test_control_section_alone():
    p = Problems()
    assert build_control(None, p) == Control(dt=0.01, guard_tolerance=1e-9, position_margin=0.0)
    assert build_control({"dt": 0.002, "position_margin": 0.1}, p).dt == 0.002
    assert not p
    bad = build_control({"dt": 0.1, "rate_hz": 10, "guard_tolerance": -1}, p)
    assert bad.dt is None and bad.guard_tolerance == 1e-9
    assert paths(p) == {"control", "control.guard_tolerance"}


def test_robot_and_limits_sections_alone(tmp_path):
    p = Problems()
    robot = build_robot(DH3, tmp_path, p)
    assert not p and robot.n == 3 and robot.name == "three"
    limits = build_limits({"velocity": 2, "position": {"upper": [1, 2, 3]}}, robot, p)
    assert isinstance(limits, Limits) and not p
    assert limits.velocity == pytest.approx([2, 2, 2]) and limits.acceleration is None
    assert limits.upper == pytest.approx([1, 2, 3])
    assert limits.lower is robot.lower_position_limits  # not given: the robot's
    limits.apply(robot)
    assert robot.velocity_limits == pytest.approx([2, 2, 2])
    assert not robot.velocity_limits.flags.writeable
    assert build_limits({"velocity": [1, 2]}, robot, p) is None
    assert paths(p) == {"limits.velocity"}
    # without a robot the lengths are not known, the values are still checked
    p = Problems()
    assert build_limits({"velocity": [1, -2]}, None, p) is None and paths(p) == {
        "limits.velocity[1]"}


def test_method_section_alone():
    p = Problems()
    choice = build_method_choice({"name": "pinv", "options": {"damping": "1e-3",
                                                              "weights": [1, 2, 3]},
                                  "fallback": ["sns"]}, 3, p)
    assert not p
    assert choice == MethodChoice(name="pinv", options={"damping": 1e-3}, weights=[1, 2, 3],
                                  fallback=["sns", ZERO], fallback_options={"sns": {}, ZERO: {}})
    assert build_method_choice(None, None, p).name == "hqp"
    build_method_choice({"name": "pinv", "options": {"weights": [1, 2]}}, 3, p)
    assert paths(p) == {"method.options.weights"}


def test_split_weights_is_the_weights_part_of_building_a_method():
    pinv, sns = method_class("pinv"), method_class("sns")
    opts, source = split_weights(pinv, {"weights": [1, 2], "damping": 0.1})
    assert source is None and opts["damping"] == 0.1
    assert np.array_equal(opts["weights"], np.diag([1.0, 2.0]))  # pinv takes it as an option
    assert split_weights(sns, {"weights": "inertia"}) == ({}, "inertia")
    assert split_weights(pinv, None) == ({}, None)


def test_stack_and_targets_sections_alone(tmp_path):
    p = Problems()
    robot = build_robot(DH3, tmp_path, p)
    levels = build_levels([{"name": "a", "tasks": [{"type": "frame", "name": "ee",
                                                    "axes": ["x", "y"]}]},
                           {"name": "b", "tasks": [{"type": "frame", "name": "bad",
                                                    "frame": "hand"}]}], robot, p)
    assert levels.levels is None and levels.names == {"ee", "bad"} and set(levels.tasks) == {"ee"}
    assert paths(p) == {"stack[1].tasks[0].frame"}
    out = build_targets({"ee": {"twist": [1, 2]}, "bad": {"twist": 3}}, levels.names,
                        levels.tasks, p)
    assert out == {"ee": {"twist": [1.0, 2.0]}, "bad": {"twist": [3.0]}} and len(p) == 1
    assert levels.tasks["ee"].feedforward() == pytest.approx([1.0, 2.0])


def test_node_defaults_are_one_table_the_cli_reads():
    """NodeSettings' defaults are the node's (NodeOptions, Ranges), and node_options reads the
    YAML's values, defaults included, from it."""
    from controller.node.cli_common import node_options
    from controller.node.node import NodeOptions

    d, o = NodeSettings(), NodeOptions(namespace="x")
    assert (d.wire, d.state_timeout, d.target_timeout) == (o.wire, o.state_timeout,
                                                           o.target_timeout)
    assert d.ranges == Ranges() == o.ranges
    assert {k: v[0] for k, v in NODE_RANGE_KEYS.items()} == dataclasses.asdict(Ranges())
    cfg = load_config(ROOT / "config" / "seed" / "ex4_3r.yaml")
    opts = node_options(cfg, argparse.Namespace(target_timeout=0.25))
    assert (opts.namespace, opts.wire, opts.state_timeout, opts.target_timeout) == (
        cfg.node.namespace, d.wire, d.state_timeout, 0.25)
    assert opts.ranges is cfg.node.ranges


def test_node_settings_are_a_mapping_of_the_yaml_keys(tmp_path):
    p = Problems()
    node = build_node({"state_tolerance": 0.2, "listen": "tcp/127.0.0.1:1"}, "my arm", tmp_path, p)
    assert not p and isinstance(node, Mapping)
    assert list(node) == list(NODE_KEYS) and len(dict(node)) == len(NODE_KEYS)
    assert node["namespace"] == node.namespace == "redctl/my_arm" == default_namespace("my arm")
    assert node["state_tolerance"] == node.ranges.state_tolerance == 0.2
    assert node.get("listen") == ["tcp/127.0.0.1:1"] and "ranges" not in node
    with pytest.raises(KeyError):
        node["colour"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        node.wire = "json"  # type: ignore[misc]


@pytest.mark.parametrize("ns, ok", [("redctl/arm", True), ("a", True), ("a-b_c.d/e", True),
                                    ("", False), ("/a", False), ("a/", False), ("a//b", False),
                                    ("a/*/b", False), ("a b", False), ("a$", False),
                                    ("a?", False), ("a#b", False)])
def test_the_namespace_rule(ns, ok, tmp_path):
    assert is_namespace(ns) is ok
    p = Problems()
    build_node({"namespace": ns}, "r", tmp_path, p)
    assert bool(p) is not ok


def test_the_package_imports_no_runtime_and_nothing_lazily():
    """``import controller.config`` does not import the runtime, and no module of the package
    imports inside a function (each imports what it needs at its top)."""
    code = "import sys, controller.config; print('controller.runtime' in sys.modules)"
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                         check=True)
    assert run.stdout.strip() == "False"
    for f in sorted(CONFIG.glob("*.py")):
        tree = ast.parse(f.read_text(), str(f))
        for fn in ast.walk(tree):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                local = [n.lineno for n in ast.walk(fn) if isinstance(n, (ast.Import,
                                                                          ast.ImportFrom))]
                assert not local, f"{f.name}:{local[0]}: a function-local import"


def test_the_old_schema_module_is_an_alias():
    import controller.config_schema as old
    from controller.config import schema

    for name in old.__all__:
        assert getattr(old, name) is getattr(schema, name)
