"""controller.methods.base: the Method objects, their frozen Options and the registry."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from controller.config import load_config
from controller.errors import InputError, UnknownNameError
from controller.methods import (
    REGISTRY,
    LevelsTaken,
    Method,
    MethodOptions,
    OptionError,
    UnknownOptionError,
    get_method,
    method_class,
    method_names,
    option,
    register,
)
from controller.problem import Box, Level
from controller.qp import installed_backends, reset_backends
from controller.runtime import Controller
from controller.stack import Stack
from tasks import FrameTask, MidRangeObjective, PointTask, PostureTask

ROOT = Path(__file__).resolve().parents[1]
Q0 = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
ALL = [*method_names(), "zero"]


def test_every_registered_method_has_a_frozen_typed_options_dataclass():
    assert method_names() == ["pinv", "task_priority", "augmented", "reduced_gradient", "sns",
                              "hqp"]
    for name in ALL:
        cls = method_class(name)
        assert issubclass(cls, Method) and cls.name == name and REGISTRY[name] is cls
        opts = cls.Options
        assert issubclass(opts, MethodOptions) and dataclasses.is_dataclass(opts)
        assert opts.__dataclass_params__.frozen
        built = cls()
        assert type(built.options) is opts and built.options == opts()
        for f in dataclasses.fields(opts):
            assert f.type, f"{name}.{f.name} has no type"
            with pytest.raises(dataclasses.FrozenInstanceError):
                setattr(built.options, f.name, f.default)


def test_levels_taken_and_stateful_flags():
    flags = {name: (method_class(name).levels, method_class(name).stateful) for name in ALL}
    assert flags == {
        "pinv": (LevelsTaken.ALL, False),
        "task_priority": (LevelsTaken.ALL, False),
        "augmented": (LevelsTaken.ALL, False),
        "reduced_gradient": (LevelsTaken.PRIMARY, True),
        "sns": (LevelsTaken.ALL, False),
        "hqp": (LevelsTaken.ALL, False),
        "zero": (LevelsTaken.ALL, False),
    }
    assert [n for n in ALL if method_class(n).weighted] == ["pinv"]


@pytest.mark.parametrize("name, options, expected", [
    ("pinv", {"damping": -1.0}, "a finite number >= 0"),
    ("pinv", {"eps": 0.0}, "a finite number > 0"),
    ("pinv", {"weights": [[1.0, 2.0], [2.0, 1.0]]}, "positive definite"),
    ("task_priority", {"variant": "greville"}, "one of ['siciliano', 'chiaverini']"),
    ("task_priority", {"rcond": 1.5}, "a number in [0, 1)"),
    ("augmented", {"step": math.inf}, "a finite number"),
    ("reduced_gradient", {"hysteresis": -0.1}, "a finite number >= 0"),
    ("reduced_gradient", {"max_minors": 0}, "an int >= 1"),
    ("reduced_gradient", {"minor": [1, 1]}, "distinct column indices"),
    ("sns", {"rcond": 2.0}, "a number in (0, 1)"),
    ("sns", {"max_iter": True}, "an integer >= 1 or None"),
    ("sns", {"optimal": "yes"}, "true or false"),
    ("hqp", {"tol": math.nan}, "a finite number"),
    ("hqp", {"scaling": ["yes"]}, "a bool or one bool per level"),
    ("hqp", {"fast": 1}, "true or false"),
])
def test_construction_refuses_a_bad_value_naming_the_option(name, options, expected):
    (key,) = options
    with pytest.raises(OptionError) as err:
        method_class(name)(**options)
    assert err.value.method == name and err.value.option == key
    assert str(err.value).startswith(f"{name} option {key!r}: expected ")
    assert expected in str(err.value)
    assert isinstance(err.value, InputError)  # what the free functions raised before


@pytest.mark.parametrize("name", method_names())
def test_construction_refuses_an_unknown_option_listing_the_known_ones(name):
    cls = method_class(name)
    with pytest.raises(UnknownOptionError) as err:
        cls(gain=2.0)
    assert err.value.option == "gain" and err.value.known == sorted(cls.Options.names())
    assert "unknown option" in str(err.value) and "'gain'" in str(err.value)
    assert isinstance(err.value, InputError) and isinstance(err.value, UnknownNameError)


def test_an_unknown_backend_lists_the_installed_ones():
    with pytest.raises(UnknownNameError) as err:
        method_class("hqp")(backend="cplex")
    assert err.value.known == sorted(installed_backends())


def test_options_problems_reports_every_bad_key_at_once():
    probs = method_class("pinv").Options.problems({"damping": -1, "dampnig": 0.1, "step": "x",
                                                   "rcond": 1e-8})
    assert [k for k, _ in probs] == ["damping", "dampnig", "step"]
    assert isinstance(probs[1][1], UnknownOptionError)
    assert method_class("pinv").Options.problems({"rcond": 1e-8, "weights": [1, 2]}) == []


def test_values_are_normalised_once_at_construction():
    rg = method_class("reduced_gradient")(minor=[2, 0], max_minors=np.int64(50))
    assert rg.options.minor == (0, 2) and type(rg.options.max_minors) is int
    hqp = method_class("hqp")(scaling=[True, np.True_], step=1)
    assert hqp.options.scaling == (True, True) and type(hqp.options.step) is float
    w = method_class("pinv")(weights=[1, 2, 3]).options.weights
    assert w.dtype == float and not w.flags.writeable


def test_solve_does_not_parse_the_options_again(monkeypatch):
    levels = [Level([[1.0, 0.0, 1.0]], [0.5], name="t")]
    box = Box.symmetric([1.0, 1.0, 1.0])
    built = {name: method_class(name)(**({"step": 0.5} if name != "zero" else {}))
             for name in ALL}

    def refuse(self):
        raise AssertionError("options parsed again")

    monkeypatch.setattr(MethodOptions, "__post_init__", refuse)
    for name, method in built.items():
        assert method.solve(levels, box, np.ones(3)).qdot.shape == (3,), name


def _panda_stack(panda, limit=0.4):
    panda.velocity_limits = np.full(7, limit)  # 0.4: the box is active for the fast hand twist
    panda.update(Q0)
    _, p_hand = panda.frame_placement(panda.default_frame)
    hand = FrameTask("hand", panda, gain=5.0, target_position=p_hand,
                     target_orientation=[0.0, 1.0, 0.0, 0.0])
    hand.set_target(twist=[0.3, 0.0, 0.2, 0.0, 0.0, 0.6])
    elbow = PointTask("elbow", panda, frame="panda_link4", gain=2.0,
                      target_position=panda.point_position("panda_link4") + [0.0, 0.05, 0.0])
    posture = PostureTask("posture", panda, target=Q0, gain=1.0)
    mid = MidRangeObjective("mid", panda)
    return Stack(panda, [("hand", [hand]), ("elbow", [elbow]), ("posture", [posture])],
                 [mid], dt=0.01)


OPTIONS = {"pinv": [{}, {"damping": 0.05}, {"weights": [1, 2, 3, 4, 5, 6, 7]}],
           "task_priority": [{}, {"variant": "chiaverini", "damping": 0.01}],
           "augmented": [{}, {"damping": 0.02}],
           "reduced_gradient": [{"hysteresis": 0.0}, {"step": 0.5, "hysteresis": 0.0}],
           "sns": [{}, {"optimal": True}, {"step": 0.3}],
           "hqp": [{}, {"scaling": True}, {"fast": False, "step": 0.5}]}


@pytest.mark.parametrize("name", method_names())
def test_the_free_function_and_the_object_give_the_same_solution(panda, name):
    ev = _panda_stack(panda).evaluate(Q0 + 0.1)
    func, cls = get_method(name), method_class(name)
    levels = ev.levels[:1] if cls.levels is LevelsTaken.PRIMARY else ev.levels
    assert len(levels) == (1 if name == "reduced_gradient" else 3)
    for options in OPTIONS[name]:
        reset_backends()  # hqp: the same cold start for both (warm starts move the answer)
        a = func(levels, ev.box, gradient=ev.gradient, **options)
        method = cls(**options)
        reset_backends()
        b = method.solve(levels, ev.box, ev.gradient)
        assert a.qdot.tobytes() == b.qdot.tobytes(), options
        assert (a.status, a.scales, a.residuals, a.saturated, a.method) == \
            (b.status, b.scales, b.residuals, b.saturated, b.method)
        assert a.info.keys() == b.info.keys()


def test_reset_forgets_the_reduced_gradient_minor(panda):
    stack = _panda_stack(panda)
    rg = method_class("reduced_gradient")()
    fresh = method_class("reduced_gradient")()
    q = Q0.copy()
    for _ in range(20):
        ev = stack.evaluate(q)
        sol = rg.solve(ev.levels[:1], ev.box, ev.gradient)
        q = q + 0.01 * sol.qdot
    assert rg.minor is not None
    ev = stack.evaluate(q + 0.3)
    rg.reset()
    assert rg.minor is None and rg.switches == 0
    a = rg.solve(ev.levels[:1], ev.box, ev.gradient)
    b = fresh.solve(ev.levels[:1], ev.box, ev.gradient)
    assert a.qdot.tobytes() == b.qdot.tobytes() and a.info["minor"] == b.info["minor"]
    assert a.info["switched"] is False


def test_the_controller_builds_each_method_once_and_resets_the_stateful_ones(panda):
    cfg = load_config(ROOT / "config" / "seed" / "ex4_3r.yaml")  # reduced_gradient, seed Ex. 4
    ctrl = Controller(cfg.stack, "reduced_gradient", fallback=["sns", "zero"])
    assert [m.name for m in ctrl.methods] == ["reduced_gradient", "sns", "zero"]
    assert ctrl.primary is ctrl.methods[0] and ctrl.primary.options.hysteresis == 0.2
    sol = ctrl.step(cfg.q0)
    assert sol.method == "reduced_gradient" and len(sol.scales) == 1  # the primary level only
    assert ctrl.primary.minor == (0, 2)
    ctrl.reset()
    assert ctrl.primary.minor is None
    with pytest.raises(OptionError, match="sns option 'tol'"):
        Controller(_panda_stack(panda), "hqp", fallback=["sns"],
                   fallback_options={"sns": {"tol": -1.0}})
    with pytest.raises(InputError, match="takes no weights"):
        Controller(_panda_stack(panda), "sns", options={"weights": "inertia"})


def test_zero_ends_the_chain_and_is_not_listed():
    assert "zero" not in method_names()
    box = Box([0.1, -1.0], [1.0, -0.5])
    sol = method_class("zero")().solve([Level(np.eye(2), [0.0, 0.0])], box)
    np.testing.assert_array_equal(sol.qdot, [0.1, -0.5])
    assert sol.method == "zero" and sol.scales == [0.0]
    with pytest.raises(UnknownNameError, match="pinv"):
        method_class("pinvv")


def test_register_refuses_a_class_without_frozen_options(monkeypatch):
    @dataclasses.dataclass
    class Loose:
        gain: float = 1.0

    class Bad(Method):
        name = "bad"
        Options = Loose

    with pytest.raises(TypeError, match="frozen"):
        register(Bad)

    @dataclasses.dataclass(frozen=True)
    class Tight(MethodOptions):
        method = "good"
        gain: float = option(1.0)

    class Good(Method):
        name = "good"
        Options = Tight

        def solve(self, levels, box, gradient=None):
            return method_class("zero")().solve(levels, box)

    monkeypatch.setitem(REGISTRY, "good", Good)
    assert register(Good) is Good and method_class("good") is Good
    assert "good" in method_names() and method_class("good")(gain=2).options.gain == 2
