"""controller.methods.task_priority: Siciliano-Slotine recursion and Chiaverini's variant."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller import Box, InputError, Level, MethodError
from controller.methods.augmented import augmented
from controller.methods.task_priority import task_priority

SETTINGS = settings(derandomize=True, deadline=None, max_examples=50)


def random_levels(seed, *, rank_deficient=True):
    """2-4 random equality levels on 3-8 joints; some rank-deficient, rows may exceed n."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 9))
    levels = []
    for k in range(int(rng.integers(2, 5))):
        m = int(rng.integers(1, 4))
        r = int(rng.integers(1, m + 1)) if (rank_deficient and k > 0) else m
        A = rng.standard_normal((m, r)) @ rng.standard_normal((r, n))
        levels.append(Level(A, rng.standard_normal(m), name=f"t{k}"))
    return levels, n, rng


def textbook_siciliano(levels, n):
    """The recursion exactly as printed, with full n x n projectors (reference implementation)."""
    qdot, P = np.zeros(n), np.eye(n)
    for lev in levels:
        JP = lev.A @ P
        U, sv, Vt = np.linalg.svd(JP, full_matrices=False)
        r = int(np.sum(sv > max(1e-10 * sv.max(initial=0.0), 1e-9)))  # O(1) data: cut the noise
        JPp = (Vt[:r].T / sv[:r]) @ U[:, :r].T
        qdot = qdot + JPp @ (lev.b - lev.A @ qdot)
        P = P - JPp @ JP
    return qdot, P


@SETTINGS
@given(st.integers(0, 2**31 - 1))
def test_equals_the_textbook_recursion_with_projectors(seed):
    levels, n, rng = random_levels(seed)
    g = rng.standard_normal(n)
    ref, P = textbook_siciliano(levels, n)
    sol = task_priority(levels, Box.unbounded(n), gradient=g, step=0.3)
    np.testing.assert_allclose(sol.qdot, ref + 0.3 * P @ g, atol=1e-7 * (1 + np.abs(ref).max()))


@SETTINGS
@given(st.integers(0, 2**31 - 1), st.sampled_from(["siciliano", "chiaverini"]),
       st.sampled_from([0.0, 0.1]))
def test_primary_met_exactly_and_lower_levels_never_disturb_higher_ones(seed, variant, damping):
    levels, n, rng = random_levels(seed)
    box = Box.unbounded(n)
    g = rng.standard_normal(n)
    full = task_priority(levels, box, gradient=g, variant=variant, damping=damping)
    if damping == 0.0:  # J_1 has full row rank by construction
        np.testing.assert_allclose(levels[0].A @ full.qdot, levels[0].b, atol=1e-8)
        assert full.residuals[0] < 1e-8
    for k in range(1, len(levels)):
        head = task_priority(levels[:k], box, variant=variant, damping=damping)
        for lev in levels[:k]:  # adding levels k.. and the gradient changes nothing above
            np.testing.assert_allclose(lev.A @ full.qdot, lev.A @ head.qdot, atol=1e-8)


@SETTINGS
@given(st.integers(0, 2**31 - 1))
def test_equals_augmented_when_the_extended_jacobian_is_square_and_nonsingular(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 8))
    m1 = int(rng.integers(1, n))
    J = rng.standard_normal((n, n))
    levels = [Level(J[:m1], rng.standard_normal(m1)), Level(J[m1:], rng.standard_normal(n - m1))]
    aug = augmented(levels, Box.unbounded(n))
    assert aug.info["exact_inverse"]
    tp = task_priority(levels, Box.unbounded(n))
    np.testing.assert_allclose(tp.qdot, aug.qdot, atol=1e-7 * (1 + np.abs(aug.qdot).max()))
    assert tp.info["null_dim"] == 0


def test_chiaverini_variant_is_the_printed_formula():
    levels, n, _ = random_levels(3, rank_deficient=False)
    J = [lev.A for lev in levels]
    pinv = np.linalg.pinv
    qdot = pinv(J[0]) @ levels[0].b
    for k in range(1, len(levels)):
        Ja = np.vstack(J[:k])
        P = np.eye(n) - pinv(Ja) @ Ja  # projector on the null space of levels 1..k
        qdot = qdot + P @ pinv(J[k]) @ levels[k].b
    sol = task_priority(levels, Box.unbounded(n), variant="chiaverini")
    np.testing.assert_allclose(sol.qdot, qdot, atol=1e-9)
    assert sol.info["variant"] == "chiaverini"


def test_chiaverini_stays_bounded_where_siciliano_blows_up():
    """Near an algorithmic singularity (J_2 almost in the row space of J_1) only the robust variant is bounded."""
    J1 = np.array([[1.0, 0.0, 0.0]])
    J2 = np.array([[1.0, 1e-6, 0.0]])
    levels = [Level(J1, [0.0]), Level(J2, [1.0])]
    box = Box.unbounded(3)
    sic = task_priority(levels, box)
    rob = task_priority(levels, box, variant="chiaverini")
    assert np.abs(sic.qdot).max() > 1e5
    assert np.abs(rob.qdot).max() < 1.0
    assert sic.residuals[1] < 1e-9 and rob.residuals[1] > 0.5  # the price: level 2 not met


def test_damping_leaves_higher_levels_undisturbed_and_bounds_the_lower_term():
    J1 = np.array([[1.0, 0.0, 0.0]])
    J2 = np.array([[1.0, 1e-6, 0.0]])
    first = Level(J1, [0.5])
    sol = task_priority([first, Level(J2, [1.0])], Box.unbounded(3), damping=0.1)
    alone = task_priority([first], Box.unbounded(3), damping=0.1)
    assert sol.residuals[0] == pytest.approx(alone.residuals[0], abs=1e-12)  # damped, undisturbed
    assert np.abs(sol.qdot).max() < 10.0


def test_null_space_exhausted_and_ranks_reported():
    rng = np.random.default_rng(1)
    levels = [Level(rng.standard_normal((3, 3)), rng.standard_normal(3), name="all"),
              Level(rng.standard_normal((2, 3)), rng.standard_normal(2), name="starved")]
    sol = task_priority(levels, Box.unbounded(3), gradient=np.ones(3))
    assert sol.info["projected_ranks"] == (3, 0)
    assert sol.info["null_dim"] == 0
    np.testing.assert_allclose(levels[0].A @ sol.qdot, levels[0].b, atol=1e-10)
    assert sol.scales == [1.0, 1.0] and sol.residuals[1] > 0.0


def test_status_reports_the_box_violation():
    sol = task_priority([Level(np.array([[1.0, 1.0]]), [4.0])], Box.symmetric([1.0, 1.0]))
    assert sol.status == "box_violated" and sol.info["box_violation"] == pytest.approx(1.0)
    assert task_priority([], Box.symmetric([1.0, 1.0])).status == "ok"


def test_bad_input_and_options():
    box = Box.unbounded(2)
    eq = Level(np.eye(2), [0.0, 0.0], name="ee")
    with pytest.raises(MethodError, match="level 1 'lim'"):
        task_priority([eq, Level(np.eye(2), upper=[1.0, 1.0], name="lim")], box)
    with pytest.raises(InputError, match="'variant'"):
        task_priority([eq], box, variant="nakamura")
    with pytest.raises(InputError, match="'gain'"):
        task_priority([eq], box, gain=1.0)
    with pytest.raises(InputError, match=r"level 1 'x'.*\(1, 3\)"):
        task_priority([eq, Level(np.ones((1, 3)), [0.0], name="x")], box)
    with pytest.raises(InputError, match="gradient"):
        task_priority([eq], box, gradient=np.ones(3))
