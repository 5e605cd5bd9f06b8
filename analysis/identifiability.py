"""Necessary identifiability conditions of the 2005 paper for an observation plan (eq. 9-11, 15, 17-19, 21).

A plan says which legs each camera location alpha sees (N_alpha, with R_alpha the revolute
ones), how many orientations each locked actuator is imaged in (N_I of step 1) and at how many
actuator positions (eq. 6 needs two, unless the design gives the actuator axis as for the I4),
and how many images the pose set of steps 2-4 has. `check_plan` returns the counts and raises
CalibrationError naming the first condition that fails.

Joint types (Section III-A): at A_j spherical, revolute (axis by eq. 5 in step 1, counted by r in
eq. 9 and 11) or universal (axis deferred to step 4, IV-D 3: ^{Ca}T_B by eq. 22 and ^{Ca}T_E by
eq. 20 from one location seeing three legs); at B_j spherical, revolute or universal (axis in
step 4 from ^{Ca}T_E, IV-D 2: a location with n_alpha >= 3 seeing the leg, two leg orientations).
A planar mechanism (Section III-D) has revolute joints about the plane normal at every A_j and
B_j and is counted by eq. (10) and (18) instead of (9) and (17).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from math import comb

from legvision.models.errors import CalibrationError


@dataclass(frozen=True)
class PlanCounts:
    """Parameters to identify and independent equations available, per step."""

    n_b: int
    step2_equations: int
    n_lengths: int
    step3_equations: int
    n_e: int
    step4_equations: int
    conditions: dict = field(default_factory=dict)  # condition name -> True (all passed)


def n_b(n: int, r: int, planar: bool = False) -> int:
    """Eq. (9) (spatial, 5n + 2r - 6) or eq. (10) (planar, 3n - 2): base-frame parameters."""
    return 3 * n - 2 if planar else 5 * n + 2 * r - 6


def n_e(n: int, planar: bool = False) -> int:
    """Eq. (17) (spatial, 3n - 6) or eq. (18) (planar, 2n - 3): end-effector joint-centre parameters."""
    return 2 * n - 3 if planar else 3 * n - 6


def step2_equations(n_alpha: int, r_alpha: int) -> int:
    """One location's term of eq. (11): 2 C(n_a,2) + C(r_a,2) + (r_a + n_a)(n_a - 1) + n_a r_a."""
    return 2 * comb(n_alpha, 2) + comb(r_alpha, 2) + (r_alpha + n_alpha) * (n_alpha - 1) + n_alpha * r_alpha


def check_plan(
    n_legs: int,
    observed: list[tuple[int, ...]],
    revolute_legs: tuple[int, ...] = (),
    images_per_locked_actuator: int = 5,
    actuator_positions: int = 2,
    pose_set_size: int = 20,
    planar: bool = False,
    needs_transforms: bool = True,
    reduced: PlanCounts | None = None,
    universal_legs: tuple[int, ...] = (),
    revolute_legs_B: tuple[int, ...] = (),
    universal_legs_B: tuple[int, ...] = (),
) -> PlanCounts:
    """Check the necessary conditions of Section IV for a plan; raise CalibrationError on the first failure.

    observed[alpha] = N_alpha, the legs (0-based; messages number them from 1 as the paper does)
    camera location alpha sees in every image.
    `reduced` replaces the general counts by a mechanism's own (the I4, Section V-C), and
    needs_transforms=False skips condition (21) when eq. (20) is not used. universal_legs (at A_j),
    revolute_legs_B and universal_legs_B name the legs whose axes step 4 identifies (IV-D 2-3).
    """
    if not observed:
        raise CalibrationError("the plan has no camera location (N_C >= 1)")
    for alpha, legs in enumerate(observed):
        bad = [j for j in legs if not 0 <= j < n_legs]
        if bad:
            raise CalibrationError(f"camera location {alpha + 1} lists leg(s) {[j + 1 for j in bad]}; the mechanism has legs 1..{n_legs}")
    seen = set().union(*map(set, observed))
    missing = sorted(set(range(n_legs)) - seen)
    if missing:
        raise CalibrationError(f"identifiability condition 1 (Section IV-B 3) fails: leg(s) {[j + 1 for j in missing]} never observed by any camera location")
    if images_per_locked_actuator < 2:
        raise CalibrationError(f"step 1 condition N_I >= 2 (eq. 4-5) fails: {images_per_locked_actuator} orientation(s) per locked actuator")
    if actuator_positions < 2 and reduced is None:
        raise CalibrationError(f"step 1 condition of eq. (6) fails: the actuator axis needs two actuator positions, got {actuator_positions}")
    if planar and (universal_legs or universal_legs_B):
        raise CalibrationError("a planar mechanism (Section III-D) has revolute joints about the plane normal; "
                               "eq. (10) and (18) count no universal joint")
    if planar and sorted(revolute_legs) != list(range(n_legs)):
        raise CalibrationError("a planar mechanism (Section III-D) has a revolute joint at every A_j; eq. (10) assumes it")
    if pose_set_size < 2:
        raise CalibrationError(f"step 3 needs at least two poses in the pose set (eq. 13), got {pose_set_size}")
    r_of = [sum(1 for j in legs if j in revolute_legs) for legs in observed]
    pairs = sum(comb(len(legs), 2) for legs in observed)
    counts = reduced or PlanCounts(
        n_b=n_b(n_legs, len(revolute_legs), planar),
        step2_equations=sum(step2_equations(len(legs), r) for legs, r in zip(observed, r_of)),
        n_lengths=n_legs,
        step3_equations=pairs,
        n_e=n_e(n_legs, planar),
        step4_equations=pairs,
    )
    eq_b, eq_e = ("10, planar", "18, planar") if planar else ("9", "17")
    if counts.step2_equations < counts.n_b:
        raise CalibrationError(f"identifiability condition (11) fails: {counts.step2_equations} independent scalar products < n_b = {counts.n_b} base parameters (eq. {eq_b})")
    if counts.step3_equations < counts.n_lengths:
        raise CalibrationError(f"identifiability condition (15) fails: {counts.step3_equations} distance pairs < {counts.n_lengths} leg lengths")
    if counts.step4_equations < counts.n_e:
        raise CalibrationError(f"identifiability condition (19) fails: {counts.step4_equations} distance pairs < n_e = {counts.n_e} end-effector parameters (eq. {eq_e})")
    if needs_transforms:
        few = [alpha + 1 for alpha, legs in enumerate(observed) if len(legs) < 3]
        if few:
            raise CalibrationError(f"identifiability condition (21) fails: camera location(s) {few} see fewer than three legs (n_alpha >= 3 for eq. 20)")
    names = ["each leg observed", "N_I >= 2", "(11)", "(15)", "(19)"] + (["(21)"] if needs_transforms else [])
    with_three = set().union(*(set(legs) for legs in observed if len(legs) >= 3))
    for legs, section, eqs in ((revolute_legs_B, "IV-D 2", "eq. 20"), (universal_legs_B, "IV-D 2", "eq. 20"),
                               (universal_legs, "IV-D 3", "eq. 20 and 22")):
        alone = sorted(set(legs) - with_three)
        if alone:
            raise CalibrationError(f"identifiability condition of Section {section} fails: the axes of the joints of leg(s) "
                                   f"{[j + 1 for j in alone]} need ^CT_E ({eqs}) from a camera location seeing three legs, "
                                   "one of them that leg (n_alpha >= 3, condition 21)")
        if legs:
            names.append(section)
    return PlanCounts(counts.n_b, counts.step2_equations, counts.n_lengths, counts.step3_equations, counts.n_e, counts.step4_equations, {c: True for c in names})


# Section V-C: the I4 with its design assumptions. Step 2: V = (A1A2, A1A3, A1A4) gives six
# products for (H, q02, q03, q04); step 3: ||B1B2||, ||B3B4|| give two for L; step 4: those two
# distances and eq. (25) give S and S'.
I4_COUNTS = PlanCounts(n_b=4, step2_equations=6, n_lengths=1, step3_equations=2, n_e=2, step4_equations=3)
