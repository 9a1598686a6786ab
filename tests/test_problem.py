"""The shared data types: Level, Box, Solution and stack validation."""

import numpy as np
import pytest

from controller import Box, InputError, Level, RedctlError
from controller.problem import check_stack


def test_equality_level_has_b_on_both_sides():
    lev = Level([[1.0, 0.0]], [2.0], name="t")
    assert lev.is_equality
    np.testing.assert_array_equal(lev.lower, lev.upper)
    assert lev.violation(np.array([2.0, 5.0])) == 0.0
    assert lev.violation(np.array([1.0, 5.0])) == pytest.approx(1.0)


def test_inequality_level_defaults_to_infinite_sides():
    lev = Level(np.eye(2), upper=[1.0, 1.0])
    assert not lev.is_equality
    assert np.all(np.isneginf(lev.lower))
    assert lev.violation(np.array([0.0, 3.0])) == pytest.approx(2.0)


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        ({"A": np.eye(2), "b": [1.0, 2.0, 3.0]}, "shape (2,)"),
        ({"A": [[np.nan, 0.0]], "b": [0.0]}, "finite"),
        ({"A": np.eye(2), "lower": [1.0, 0.0], "upper": [0.0, 0.0]}, "lower <= upper"),
    ],
)
def test_bad_level_names_level_and_shapes(kwargs, needle):
    with pytest.raises(InputError) as err:
        Level(name="ee", **kwargs)
    assert "ee" in str(err.value) and needle in str(err.value)
    assert isinstance(err.value, RedctlError)


def test_box_rejects_lower_above_upper_and_reports_saturation():
    with pytest.raises(InputError, match="joint 1"):
        Box([0.0, 2.0], [1.0, 1.0])
    box = Box.symmetric([1.0, 2.0])
    assert box.saturated(np.array([1.0, 0.0])) == (0,)
    assert box.violation(np.array([0.0, 2.5])) == pytest.approx(0.5)


def test_check_stack_names_the_mismatching_level():
    box = Box.symmetric([1.0, 1.0, 1.0])
    with pytest.raises(InputError, match=r"level 1 'b'.*3 columns.*\(2, 2\)"):
        check_stack([Level(np.ones((1, 3)), [0.0], name="a"), Level(np.eye(2), [0, 0], name="b")], box)


@pytest.mark.parametrize(
    "unmet, scales, expected",
    [
        ([], [1.0, 1.0], "ok"),
        ([1], [1.0, 1.0], "partial"),
        ([], [1.0, 0.5], "partial"),
        ([], [0.5, 1.0], "scaled"),
        ([0], [1.0, 1.0], "infeasible"),
        ([], [0.0, 1.0], "infeasible"),
        ([], [], "ok"),
    ],
)
def test_priority_status_describes_the_first_level_then_the_rest(unmet, scales, expected):
    from controller.problem import priority_status

    assert priority_status(unmet, scales) == expected


def test_box_with_nan_is_refused():
    with pytest.raises(InputError, match="NaN"):
        Box([0.0, np.nan], [1.0, 1.0])


# ---------------------------------------------------------------- SolutionStatus
def test_statuses_are_enum_members_equal_to_their_strings():
    from controller.problem import OK, SOLVER_FAILED, SolutionStatus

    assert OK is SolutionStatus.OK and SOLVER_FAILED is SolutionStatus.SOLVER_FAILED
    values = ["ok", "scaled", "partial", "box_violated", "algorithmic_singularity", "singular",
              "infeasible", "solver_failed"]
    assert [m.value for m in SolutionStatus] == values
    for member, text in zip(SolutionStatus, values):
        assert member == text and text == member and hash(member) == hash(text)
        assert isinstance(member, str) and SolutionStatus(text) is member
        assert {text: 1}[member] == 1 and member in {text}


def test_statuses_print_and_serialise_as_the_plain_strings():
    import csv
    import io
    import json

    from controller.problem import BOX_VIOLATED, SolutionStatus

    s = BOX_VIOLATED
    assert str(s) == "box_violated" and type(str(s)) is str
    assert f"{s}|{s:>14}|{s!r}" == "box_violated|  box_violated|'box_violated'"
    assert repr([s]) == "['box_violated']" and format(s) == "box_violated"
    assert json.dumps({s: [s]}) == '{"box_violated": ["box_violated"]}'
    out = io.StringIO()
    csv.writer(out).writerow([s, SolutionStatus.OK])
    assert out.getvalue() == "box_violated,ok\r\n"
    assert s.encode() == b"box_violated"


def test_solution_status_is_a_member_and_as_dict_writes_the_string():
    import json

    from controller.problem import OK, SolutionStatus, finish

    box = Box.symmetric([1.0, 1.0])
    lev = Level(np.eye(2), [0.5, 0.0])
    for sol in (finish(np.array([0.5, 0.0]), [lev], box, method="m", t0=0.0),
                finish(np.array([0.5, 0.0]), [lev], box, method="m", t0=0.0, status="ok")):
        assert sol.status is OK
        d = sol.as_dict()
        assert type(d["status"]) is str and json.dumps(d["status"]) == '"ok"'
    custom = finish(np.zeros(2), [lev], box, method="m", t0=0.0, status="my_own")
    assert custom.status == "my_own" and not isinstance(custom.status, SolutionStatus)
