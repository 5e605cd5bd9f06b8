"""Identifiability conditions of the 2005 paper: counts of eq. (9)-(11), (15), (17)-(19), (21) and refused plans."""
from math import comb

import pytest

from legvision.analysis.identifiability import I4_COUNTS, check_plan, n_b, n_e, step2_equations
from legvision.models.errors import CalibrationError


def test_parameter_counts_follow_eq_9_10_17_18():
    # eq. (9): 3 + 3(n-3) + 2r + 2n, written out independently
    for n, r in [(3, 0), (6, 0), (4, 2)]:
        assert n_b(n, r) == 3 + 3 * (n - 3) + 2 * r + 2 * n
        assert n_e(n) == 3 + 3 * (n - 3)
    assert n_b(3, 0, planar=True) == 2 + 2 * 1 + 3
    assert n_e(3, planar=True) == 1 + 2 * 1


def test_eq_11_term_by_hand():
    # 2 C(n,2) + C(r,2) + (r + n)(n - 1) + n r, evaluated by hand
    assert step2_equations(3, 0) == 6 + 0 + 6 + 0
    assert step2_equations(4, 2) == 12 + 1 + 18 + 8
    assert step2_equations(1, 0) == 0


def test_a_plan_that_passes_reports_its_counts():
    counts = check_plan(6, [(0, 1, 2, 3, 4), (1, 2, 3, 4, 5)])
    assert counts.n_b == 24 and counts.n_e == 12
    assert counts.step2_equations == 2 * step2_equations(5, 0)
    assert counts.step3_equations == counts.step4_equations == 2 * comb(5, 2)
    assert all(counts.conditions.values()) and "(21)" in counts.conditions


@pytest.mark.parametrize(
    "kwargs, condition",
    [
        (dict(n_legs=6, observed=[(0, 1, 2, 3, 4)]), "condition 1"),
        (dict(n_legs=6, observed=[(0, 1, 2, 3, 4, 5)], images_per_locked_actuator=1), "N_I >= 2"),
        (dict(n_legs=6, observed=[(0, 1, 2, 3, 4, 5)], actuator_positions=1), "eq. \\(6\\)"),
        (dict(n_legs=6, observed=[(0, 1), (2, 3), (4, 5)]), "condition \\(11\\)"),
        (dict(n_legs=3, observed=[(0, 1), (1, 2)], revolute_legs=(0, 1, 2)), "condition \\(15\\)"),
        (dict(n_legs=6, observed=[(0, 1, 2, 3), (3, 4, 5)]), "condition \\(19\\)"),
        (dict(n_legs=4, observed=[(0, 1, 2, 3), (0, 1)]), "condition \\(21\\)"),
        (dict(n_legs=6, observed=[]), "N_C >= 1"),
        (dict(n_legs=6, observed=[(0, 1, 2, 3, 4, 9)]), "legs 1..6"),
    ],
)
def test_plans_that_fail_are_refused_with_the_condition_named(kwargs, condition):
    with pytest.raises(CalibrationError, match=condition):
        check_plan(**kwargs)


def test_the_failing_plans_fail_only_the_named_condition():
    # (15) plan: (11) holds (2 x 11 products >= n_b = 15); (19) plan: (15) holds (9 >= 6); (21) plan: (19) holds.
    assert 2 * step2_equations(2, 2) >= n_b(3, 3)
    assert comb(4, 2) + comb(3, 2) >= 6 and comb(4, 2) + comb(3, 2) < n_e(6)
    check_plan(4, [(0, 1, 2, 3), (0, 1)], needs_transforms=False)


def test_i4_reduced_counts_of_section_v_pass_with_one_location():
    counts = check_plan(4, [(0, 1, 2, 3)], actuator_positions=1, needs_transforms=False, reduced=I4_COUNTS)
    assert (counts.n_b, counts.step2_equations, counts.n_lengths, counts.step3_equations) == (4, 6, 1, 2)


@pytest.mark.parametrize("kwargs, section", [
    (dict(revolute_legs_B=(5,)), "IV-D 2"),
    (dict(universal_legs_B=(5,)), "IV-D 2"),
    (dict(universal_legs=(5,)), "IV-D 3"),
])
def test_joint_axes_at_b_or_universal_at_a_need_a_location_seeing_three_legs(kwargs, section):
    """Leg 6 is seen only with leg 5: ^CT_E (eq. 20) is not available for it, so its axis is not identifiable."""
    plan = [(0, 1, 2, 3, 4), (0, 1, 2, 3, 4), (4, 5)]
    counts = check_plan(6, plan, needs_transforms=False)  # the joint centres alone are identifiable
    assert counts.step4_equations >= counts.n_e
    with pytest.raises(CalibrationError, match=section):
        check_plan(6, plan, needs_transforms=False, **kwargs)
    ok = check_plan(6, [(0, 1, 2, 3, 4), (3, 4, 5)], needs_transforms=False, **kwargs)
    assert ok.conditions[section]
