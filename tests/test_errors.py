"""controller.errors: every error raised through the public API carries the data of its failure.

Each case provokes the error from the public API (a real model, a real YAML text, a real
solve), then reads the attributes a caller would use to react, not only the message.
"""

from __future__ import annotations

import numpy as np
import pytest

from controller import Box, Controller, Level, load_config, pinv
from controller.errors import (
    ConfigError,
    ConfigProblem,
    InputError,
    MethodError,
    RedctlError,
    UnknownNameError,
)

PANDA = "config/panda.yaml"


def test_an_unknown_method_names_itself_and_the_known_ones():
    cfg = load_config(PANDA)
    with pytest.raises(UnknownNameError) as err:
        Controller.from_config(cfg, method="no_such_method")
    e = err.value
    assert (e.kind, e.name) == ("method", "no_such_method")
    assert {"hqp", "sns", "pinv"} <= set(e.known)
    assert isinstance(e, KeyError) and isinstance(e, RedctlError)
    assert str(e).startswith("unknown method 'no_such_method'")  # not KeyError's repr


def test_a_config_error_lists_every_problem_with_its_yaml_path():
    text = {"robot": {"model": "panda"}, "method": {"name": "hqp", "gain": "fast"},
            "control": {"rate_hz": -5}}
    with pytest.raises(ConfigError) as err:
        load_config(text)
    problems = err.value.problems
    assert len(problems) >= 2
    assert all(isinstance(p, ConfigProblem) and p.path for p in problems)
    paths = {p.path.split(".")[0].split("[")[0] for p in problems}
    assert {"method", "control"} <= paths
    assert all(str(p) in str(err.value) for p in problems)  # all reported at once


def test_a_wrong_configuration_vector_is_an_input_error_with_what_was_expected():
    cfg = load_config(PANDA)
    ctrl = Controller.from_config(cfg)
    with pytest.raises(InputError) as err:
        ctrl.step(np.zeros(3))
    assert isinstance(err.value, ValueError)
    assert err.value.what and "3" in str(err.value.got)


def test_an_inequality_level_for_pinv_is_a_method_error_naming_the_method():
    levels = [Level(np.eye(2), [0.0, 0.0], name="ee"),
              Level(np.eye(2), lower=[-1.0, -1.0], name="wall")]
    with pytest.raises(MethodError) as err:
        pinv(levels, Box.symmetric([1.0, 1.0]))
    assert err.value.method == "pinv"
    assert str(err.value).startswith("pinv: ")


def test_config_problem_text_shows_value_and_expectation():
    p = ConfigProblem("stack[0].tasks[1].gain", "must be positive", value=-1.0,
                      expected="a number > 0")
    assert str(p) == "stack[0].tasks[1].gain: must be positive (expected a number > 0, got -1.0)"
    assert str(ConfigProblem("robot", "missing")) == "robot: missing"
