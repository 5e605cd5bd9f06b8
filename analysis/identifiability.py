"""Necessary identifiability conditions of the 2005 paper for an observation plan (eq. 9-11, 15, 17-19, 21).

A plan says which legs each camera location alpha sees (N_alpha, with R_alpha the revolute
ones), how many orientations each locked actuator is imaged in (N_I of step 1) and at how many
actuator positions (eq. 6 needs two, unless the design gives the actuator axis as for the I4),
and how many images the pose set of steps 2-4 has. `check_plan` returns the counts and raises
CalibrationError naming the first condition that fails.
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
) -> PlanCounts:
    """Check the necessary conditions of Section IV for a plan; raise CalibrationError on the first failure.

    observed[alpha] = N_alpha, the legs (0-based; messages number them from 1 as the paper does)
    camera location alpha sees in every image.
    `reduced` replaces the general counts by a mechanism's own (the I4, Section V-C), and
    needs_transforms=False skips condition (21) when eq. (20) is not used.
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
    if counts.step2_equations < counts.n_b:
        raise CalibrationError(f"identifiability condition (11) fails: {counts.step2_equations} independent scalar products < n_b = {counts.n_b} base parameters (eq. 9)")
    if counts.step3_equations < counts.n_lengths:
        raise CalibrationError(f"identifiability condition (15) fails: {counts.step3_equations} distance pairs < {counts.n_lengths} leg lengths")
    if counts.step4_equations < counts.n_e:
        raise CalibrationError(f"identifiability condition (19) fails: {counts.step4_equations} distance pairs < n_e = {counts.n_e} end-effector parameters (eq. 17)")
    if needs_transforms:
        few = [alpha + 1 for alpha, legs in enumerate(observed) if len(legs) < 3]
        if few:
            raise CalibrationError(f"identifiability condition (21) fails: camera location(s) {few} see fewer than three legs (n_alpha >= 3 for eq. 20)")
    names = ["each leg observed", "N_I >= 2", "(11)", "(15)", "(19)"] + (["(21)"] if needs_transforms else [])
    return PlanCounts(counts.n_b, counts.step2_equations, counts.n_lengths, counts.step3_equations, counts.n_e, counts.step4_equations, {c: True for c in names})


# Section V-C: the I4 with its design assumptions. Step 2: V = (A1A2, A1A3, A1A4) gives six
# products for (H, q02, q03, q04); step 3: ||B1B2||, ||B3B4|| give two for L; step 4: those two
# distances and eq. (25) give S and S'.
I4_COUNTS = PlanCounts(n_b=4, step2_equations=6, n_lengths=1, step3_equations=2, n_e=2, step4_equations=3)
