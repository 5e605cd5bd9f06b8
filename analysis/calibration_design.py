"""Designed calibration experiments: which configurations to image, chosen by the Cramér–Rao bound.

Both papers leave the choice open (2006, Section V: "configurations with the largest angles";
2005, Section VI: "optimal choice of poses"). The linear calibration (eq. 39) estimates each ^cA_i
from its leg's edges with the leg direction free in every configuration, so the Fisher information
of ^cA_i is a sum over configurations: I_i(S) = sum_{k in S} I_ik. Its inverse is the CRLB of
analysis/calibration/crlb.py (`crlb_linear`), from which the per-configuration terms are read:
I_ik = inv(crlb(B + {k})) - inv(crlb(B)) for a fixed well-posed base set B.

Criteria over a set S of N configurations (optimal design of experiments):
- a-optimal: minimize sum_i trace(inv(I_i(S))), the mean squared point error the CRLB predicts;
- d-optimal: minimize -sum_i log det(I_i(S)), the volume of the joint confidence ellipsoid;
each chosen greedily (one configuration at a time) and then improved by exchange (swap a chosen
configuration for another while the criterion decreases, Fedorov's exchange).
- heuristic: the 2006 paper's rule, configurations with the largest angles between leg directions
  (greedy farthest point: the next configuration maximizes sum_i min_k angle(u_i, u_ik) over the chosen k);
- random: N distinct configurations drawn uniformly.

Candidates: the 64 extremal configurations (Section VI-C), or the 3^6 = 729 leg-length vectors with
each leg at its minimum, middle or maximum length ("grid"), kept where assembled and seen.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from legvision.analysis.calibration import crlb_linear, estimate_linear_batch, rms_point_error_bound
from legvision.analysis.campaign import repetition_rng
from legvision.models.calibration_problem import (
    CalibrationProblem,
    check_leg_observability,
    configurations_from_leg_lengths,
    extremal_leg_lengths,
    kinematic_edges,
)
from legvision.models.errors import CalibrationError, ConfigError
from legvision.models.hexapod import inverse_kinematics
from legvision.models.io import new_figure, save_figure_atomic

CRITERIA = ("a-optimal", "d-optimal", "heuristic", "random")
CANDIDATE_SETS = ("extremal", "grid")
MIN_CONFIGURATIONS = 2  # eq. (39): each leg in two configurations with distinct directions
_DESIGN_AMPLITUDE = 1e-3  # rad; the criteria rank designs the same at any noise amplitude


@dataclass(frozen=True)
class Design:
    """Chosen configurations (indices into the candidate problem, in the order chosen) and their criterion."""

    criterion: str
    indices: tuple
    labels: tuple
    candidates: str
    n_candidates: int


def candidate_problem(geometry, camera, candidates: str = "extremal") -> CalibrationProblem:
    """The candidate configurations as one CalibrationProblem (the extremal ones first, in Gray order)."""
    if candidates == "extremal":
        return configurations_from_leg_lengths(geometry, camera, extremal_leg_lengths(geometry))
    if candidates != "grid":
        raise ConfigError(f"unknown candidate set '{candidates}' (choose from {', '.join(CANDIDATE_SETS)})")
    levels = {"0": geometry.stroke_min, "m": geometry.q_median, "1": geometry.stroke_max}
    extremal = extremal_leg_lengths(geometry)
    seen = {label for label, _ in extremal}
    rest = ["".join(c) for c in itertools.product("0m1", repeat=6)]
    rest = [(lab, np.array([levels[ch] for ch in lab])) for lab in rest if lab not in seen]
    return configurations_from_leg_lengths(geometry, camera, extremal + rest)


def configuration_information(problem: CalibrationProblem) -> np.ndarray:
    """Fisher information (n, 6, 3, 3) of each ^cA_i carried by each configuration (linear model, unit noise amplitude 1 mrad).

    I_ik = inv(crlb_linear(B + [k])) - inv(crlb_linear(B)), B a dozen configurations spread over the
    candidates (all of them if those leave a leg unobservable); additivity holds because the linear
    model's nuisance parameters (the leg directions) belong to one configuration each.
    """
    base = np.unique(np.linspace(0, problem.n - 1, min(problem.n, 12)).round().astype(int))
    try:
        check_leg_observability(problem.exact_edges[base], problem.seen[base])
    except CalibrationError:
        base = np.arange(problem.n)
    info_base = np.linalg.inv(crlb_linear(problem.subset(base), _DESIGN_AMPLITUDE))
    info = np.array([np.linalg.inv(crlb_linear(problem.subset(np.append(base, k)), _DESIGN_AMPLITUDE)) - info_base
                     for k in range(problem.n)])
    return 0.5 * (info + np.swapaxes(info, -1, -2))


def criterion_value(info_sum: np.ndarray, criterion: str) -> np.ndarray:
    """a-optimal: sum_i trace(inv(I_i)); d-optimal: -sum_i log det(I_i); for info_sum (..., 6, 3, 3)."""
    if criterion == "a-optimal":
        return np.trace(np.linalg.inv(info_sum), axis1=-2, axis2=-1).sum(axis=-1)
    if criterion == "d-optimal":
        sign, logdet = np.linalg.slogdet(info_sum)
        return np.where(np.all(sign > 0, axis=-1), -logdet.sum(axis=-1), np.inf)
    raise ConfigError(f"unknown design criterion '{criterion}' (choose from {', '.join(CRITERIA)})")


def optimal_design(info: np.ndarray, count: int, criterion: str, max_passes: int = 20) -> list[int]:
    """Greedy then exchange minimization of criterion_value over sets of `count` distinct configurations.

    The greedy phase adds a small ridge (1e-9 of the mean information) so that the first picks, which
    leave ^cA_i unobservable, are still ranked; the exchange phase uses the plain criterion.
    """
    n = len(info)
    ridge = 1e-9 * np.mean(np.trace(info, axis1=-2, axis2=-1)) * np.eye(3)
    chosen: list[int] = []
    total = np.zeros(info.shape[1:])
    for _ in range(count):
        rest = np.array([k for k in range(n) if k not in chosen])
        values = criterion_value(total + info[rest] + ridge, criterion)
        k = int(rest[np.argmin(values)])
        chosen.append(k)
        total = total + info[k]
    best = float(criterion_value(total, criterion))
    for _ in range(max_passes):
        improved = False
        for slot in range(count):
            rest = np.array([k for k in range(n) if k not in chosen])
            if len(rest) == 0:
                break
            values = criterion_value(total - info[chosen[slot]] + info[rest], criterion)
            j = int(np.argmin(values))
            if values[j] < best - 1e-12 * max(abs(best), 1.0):
                total = total - info[chosen[slot]] + info[rest[j]]
                chosen[slot] = int(rest[j])
                best = float(values[j])
                improved = True
        if not improved:
            break
    return chosen


def leg_directions(problem: CalibrationProblem) -> np.ndarray:
    """Unit leg directions (n, 6, 3) of every configuration (world frame; angles do not depend on it)."""
    return np.stack([inverse_kinematics(problem.geometry, X)[1] for X in problem.X_WE])


def largest_angle_design(problem: CalibrationProblem, count: int) -> list[int]:
    """The 2006 heuristic: greedily the configuration whose leg directions are farthest (in angle) from
    those already chosen, summed over the legs; starts from the pair with the largest summed angle."""
    u = leg_directions(problem)
    seen = problem.seen
    cos = np.clip(np.einsum("kid,lid->kli", u, u), -1.0, 1.0)
    ang = np.where(seen[:, None, :] & seen[None, :, :], np.arccos(cos), 0.0)  # (n, n, 6)
    pair = ang.sum(axis=-1)
    k, l = np.unravel_index(np.argmax(pair), pair.shape)
    chosen = [int(k), int(l)][:count]
    while len(chosen) < count:
        nearest = ang[:, chosen].min(axis=1).sum(axis=-1)
        nearest[chosen] = -np.inf
        chosen.append(int(np.argmax(nearest)))
    return chosen


def check_design_request(criterion: str, count: int, n_candidates: int, criteria, minimum: int, option: str, minimum_rule: str,
                         candidates: str) -> None:
    """One-line errors for a design: an unknown criterion (ConfigError), `count` below `minimum` (the identifiability
    rule `minimum_rule`) or above the number of candidates (CalibrationError). `option` names the count's option."""
    if criterion not in criteria:
        raise ConfigError(f"unknown design criterion '{criterion}' (choose from {', '.join(criteria)})")
    if count < minimum:
        raise CalibrationError(f"{option} {count} is below the identifiability minimum of {minimum_rule}")
    if count > n_candidates:
        raise CalibrationError(f"{option} {count} is more than the {n_candidates} {candidates}")


def check_design_inputs(criterion: str, count: int, n_candidates: int) -> None:
    """One-line errors for an unknown criterion, too many or too few configurations."""
    check_design_request(criterion, count, n_candidates, CRITERIA, MIN_CONFIGURATIONS, "--configurations",
                         f"eq. (39): each leg needs {MIN_CONFIGURATIONS} configurations with distinct directions", "candidate configurations")


def choose_configurations(problem: CalibrationProblem, criterion: str, count: int, seed: int = 0,
                          info: np.ndarray | None = None, candidates: str = "extremal") -> Design:
    """The design of `count` configurations of `problem` by `criterion`; raises CalibrationError when
    the chosen set leaves a leg unobservable (eq. 39)."""
    check_design_inputs(criterion, count, problem.n)
    if criterion == "random":
        rng = np.random.default_rng(np.random.SeedSequence([seed, 0x5E1EC7]))
        chosen = [int(k) for k in rng.choice(problem.n, count, replace=False)]
    elif criterion == "heuristic":
        chosen = largest_angle_design(problem, count)
    else:
        chosen = optimal_design(configuration_information(problem) if info is None else info, count, criterion)
    check_leg_observability(problem.exact_edges[chosen], problem.seen[chosen])
    return Design(criterion, tuple(chosen), tuple(problem.labels[k] for k in chosen), candidates, problem.n)


def design_subset(problem: CalibrationProblem, design: Design) -> CalibrationProblem:
    """The problem restricted to the chosen configurations, in candidate order (the Gray order for extremal ones)."""
    return problem.subset(np.sort(np.array(design.indices)))


def predicted_rms_mm(problem: CalibrationProblem, noise_deg: float) -> float:
    """The CRLB's RMS point error (mm) of the linear calibration on `problem` at `noise_deg`."""
    return 1e3 * rms_point_error_bound(crlb_linear(problem, float(np.deg2rad(noise_deg))))


def simulate_linear(problem: CalibrationProblem, noise_deg: float, reps: int, seed: int) -> dict:
    """Median and RMS point error (mm) of eq. (39) over `reps` noisy repetitions (the campaign's generators)."""
    amplitude = float(np.deg2rad(noise_deg))
    errors = []
    for rep in range(reps):
        edges = kinematic_edges(problem, amplitude, repetition_rng(seed, rep))
        A, _ = estimate_linear_batch(edges, problem.geometry.leg_radius, problem.visible)
        errors.append(np.linalg.norm(A - problem.p_CA_true, axis=1))
    errors = np.array(errors)
    return {"median_point_error_mm": 1e3 * float(np.median(errors)), "rms_point_error_mm": 1e3 * float(np.sqrt(np.mean(errors**2)))}


def design_curve(problem: CalibrationProblem, counts, noise_deg: float, reps: int, seed: int, random_draws: int = 5,
                 criteria=CRITERIA, progress=None) -> dict:
    """Accuracy against the number of configurations for each criterion (random: median over `random_draws` draws)."""
    info = configuration_information(problem)
    rows = []
    for criterion in criteria:
        for count in counts:
            if progress:
                progress(f"{criterion}, {count} configurations")
            draws = range(random_draws) if criterion == "random" else [0]
            sims, preds = [], []
            for d in draws:
                design = choose_configurations(problem, criterion, count, seed=seed + d, info=info)
                sub = design_subset(problem, design)
                sims.append(simulate_linear(sub, noise_deg, reps, seed))
                preds.append(predicted_rms_mm(sub, noise_deg))
            rows.append({
                "criterion": criterion, "configurations": int(count),
                "median_point_error_mm": float(np.median([s["median_point_error_mm"] for s in sims])),
                "rms_point_error_mm": float(np.median([s["rms_point_error_mm"] for s in sims])),
                "crlb_rms_point_error_mm": float(np.median(preds)),
                "draws": len(draws),
            })
    return {"noise_deg": noise_deg, "reps": reps, "seed": seed, "n_candidates": problem.n, "rows": rows}


def plot_design_curve(curve: dict, path) -> None:
    """Median point error against the number of configurations, one line per criterion (+ CRLB RMS dashed)."""
    fig = new_figure(figsize=(6.4, 4.2))
    ax = fig.subplots()
    for criterion in dict.fromkeys(r["criterion"] for r in curve["rows"]):
        rows = [r for r in curve["rows"] if r["criterion"] == criterion]
        line, = ax.plot([r["configurations"] for r in rows], [r["median_point_error_mm"] for r in rows], "o-", label=f"{criterion} (median)")
        ax.plot([r["configurations"] for r in rows], [r["crlb_rms_point_error_mm"] for r in rows], "--", color=line.get_color(), alpha=0.6,
                label=f"{criterion} (CRLB RMS)")
    ax.set_xlabel("configurations imaged")
    ax.set_ylabel("point error of $^cA_i$ (mm)")
    ax.set_title(f"linear calibration (eq. 39), {curve['noise_deg']:g} deg, {curve['reps']} reps, {curve['n_candidates']} candidates")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    save_figure_atomic(fig, path)


def designed_problem(geometry, camera, criterion: str | None, count: int | None, candidates: str, seed: int,
                     noise_deg: float) -> tuple[CalibrationProblem, dict]:
    """`legvision calibrate --design`: the candidate problem restricted to the design, and a summary dict of the design."""
    if criterion is None or count is None:
        raise ConfigError("--design and --configurations go together (e.g. --design a-optimal --configurations 16)")
    if criterion not in CRITERIA:
        raise ConfigError(f"unknown design criterion '{criterion}' (choose from {', '.join(CRITERIA)})")
    problem = candidate_problem(geometry, camera, candidates)
    design = choose_configurations(problem, criterion, count, seed=seed, candidates=candidates)
    sub = design_subset(problem, design)
    return sub, {
        "criterion": criterion, "configurations": count, "candidates": candidates, "n_candidates": problem.n,
        "chosen_in_order": list(design.labels),
        "crlb_rms_point_error_mm": predicted_rms_mm(sub, noise_deg),
        "all_candidates_crlb_rms_point_error_mm": predicted_rms_mm(problem, noise_deg),
    }
