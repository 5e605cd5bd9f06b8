"""The 2005 paper's experiment in simulation: observe the legs, run the four steps, evaluate (Section V-D, V-E).

The simulator knows the true mechanism and the camera poses; the calibration sees only the
image lines, the encoders and the a-priori model. One numpy Generator (from --seed) drives every
random draw: poses, image noise, line orientations, calibration-board noise. Steps 1-4 themselves are
analysis.mechanism_identification's (shared with recordings); `record` (analysis.mechanism_recording)
receives every view as it is made.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from legvision.analysis import leg_calibration as lc
from legvision.analysis.identifiability import I4_COUNTS, check_plan
from legvision.analysis.mechanism_design import PoseDesign, choose_poses
from legvision.analysis.mechanism_location_design import LocationDesign, choose_locations
from legvision.analysis.mechanism_images import DEFAULT_DISTORTION, SUPERSAMPLE, RenderedBars, checkerboard_intrinsics
from legvision.analysis.mechanism_identification import LocationObservations, identify_i4, identify_spatial
from legvision.analysis.mechanism_joint_axes import end_effector_joint_axis, universal_joint_axes
from legvision.models.camera import CameraModel, look_at, segments_visible
from legvision.models.errors import CalibrationError, KinematicsError
from legvision.models.mechanism import Mechanism, hexaglide_like, in_intrinsic_frames, perturbed, rigid_platform_points
from legvision.models.mechanism_i4 import (
    PARAMETER_NAMES,
    TABLE_II_A_PRIORI,
    TABLE_II_IDENTIFIED,
    I4Parameters,
    i4_forward_kinematics,
    i4_mechanism,
    i4_plate_points,
)
from legvision.models.mechanism_joints import HOME, delta_with_universal_joints, hexaglide_with_revolute_joints, joint_residuals, perturbed_axes, project_pose
from legvision.models.mechanism_measurement import bar_axis_from_edges, measure_bar_edges, orient_edges
from legvision.models.mechanism_planar import in_planar_frames, perturbed_planar, planar_4prr, planar_platform_points
from legvision.models.mechanism_translational import linear_delta, orthoglide_like
from legvision.models.noise import perturb_unit_vectors
from legvision.models.recording import Intrinsics
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_angle_between, rotation_from_rotvec, unit

MECHANISMS = ("i4", "hexaglide", "hexaglide-revolute", "planar", "delta", "delta-universal", "orthoglide")
BOARD_NOISE_STD = 0.2e-3  # m, calibration-board displacement noise (Section V-E)
STAGE2_STROKE = 0.3  # m between the two locked actuator positions of step 1 (eq. 6), Hexaglide
PLANAR_STROKE = 0.16  # the same for the planar instance
TRANSLATIONAL_STROKE = 0.12  # the same for the Delta-like and Orthoglide-like instances


# ---------------------------------------------------------------- platforms (how the end-effector moves)

@dataclass(frozen=True)
class RigidPlatform:
    """A rigid end-effector: configurations are poses X_BE sampled around `nominal`."""

    p_EB: np.ndarray
    nominal: Pose
    position_spread: float = 0.10
    angle_spread: float = 0.15

    def points(self, X_BE: Pose) -> np.ndarray:
        return rigid_platform_points(self.p_EB, X_BE)

    def sample(self, rng: np.random.Generator) -> Pose:
        R = rotation_from_rotvec(rng.uniform(-self.angle_spread, self.angle_spread, 3))
        return Pose(R @ self.nominal.R, self.nominal.p + rng.uniform(-self.position_spread, self.position_spread, 3))

    def translated(self, X_BE: Pose, t_B: np.ndarray) -> Pose:
        return Pose(X_BE.R, X_BE.p + t_B)


@dataclass(frozen=True)
class ConstrainedPlatform(RigidPlatform):
    """A rigid end-effector whose legs have revolute joints at A_j or B_j (models/mechanism_joints.py): every pose
    is projected onto the joints' constraints, and a locked pose also onto q_leg = q_lock."""

    mechanism: Mechanism | None = None
    v_EB: np.ndarray | None = None
    universal: tuple | None = None  # (a_B, b_E): outer axes of the universal joints of PUU legs (models/mechanism_joints.py)

    def _residuals(self, extra=None):
        def residuals(X):
            r = joint_residuals(self.mechanism, self.p_EB, self.v_EB, X, self.universal)
            return r if extra is None else np.append(r, extra(X))
        return residuals

    def sample(self, rng: np.random.Generator) -> Pose:
        for _ in range(50):
            try:
                return project_pose(RigidPlatform.sample(self, rng), self._residuals())
            except KinematicsError:
                continue
        raise KinematicsError(f"{self.mechanism.name}: no pose satisfying the joint constraints in 50 draws")

    def lock(self, X_BE: Pose, leg: int, q_lock: float) -> Pose:
        """The pose near X_BE with actuator `leg` at q_lock (and the joint constraints)."""
        return project_pose(X_BE, self._residuals(lambda X: self.mechanism.actuator_positions(self.points(X))[leg] - q_lock))


@dataclass(frozen=True)
class I4Plate:
    """The I4 travelling plate: configurations x = (X, Y, Z, delta) sampled in a box around `nominal`."""

    params: I4Parameters
    nominal: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.5, 0.75, 0.0]))
    spread: np.ndarray = field(default_factory=lambda: np.array([0.25, 0.12, 0.08, 0.06]))

    def points(self, x: np.ndarray) -> np.ndarray:
        return i4_plate_points(self.params, x)

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        return self.nominal + rng.uniform(-1.0, 1.0, 4) * self.spread

    def translated(self, x: np.ndarray, t_B: np.ndarray) -> np.ndarray:
        return np.asarray(x) + np.array([t_B[0], t_B[1], t_B[2], 0.0])


@dataclass(frozen=True)
class PlanarPlatform:
    """A planar end-effector: configurations x = (X, Y, theta) in the mechanism plane, sampled around `nominal`."""

    p_EB: np.ndarray
    nominal: np.ndarray = field(default_factory=lambda: np.zeros(3))
    spread: np.ndarray = field(default_factory=lambda: np.array([0.08, 0.08, 0.25]))

    def points(self, x: np.ndarray) -> np.ndarray:
        return planar_platform_points(self.p_EB, x)

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        return self.nominal + rng.uniform(-1.0, 1.0, 3) * self.spread

    def translated(self, x: np.ndarray, t_B: np.ndarray) -> np.ndarray:
        return np.asarray(x) + np.array([t_B[0], t_B[1], 0.0])


# ---------------------------------------------------------------- observation

@dataclass(frozen=True)
class Simulation:
    """The true mechanism, how it moves, and the camera locations (poses unknown to the method)."""

    mechanism: Mechanism
    platform: RigidPlatform | I4Plate | PlanarPlatform
    cameras: tuple[CameraModel, ...]
    observed: tuple[tuple[int, ...], ...]  # N_alpha
    amplitude_rad: float
    images: RenderedBars | None = None  # rendered, tracked images instead of perturbed exact lines
    pose_design: PoseDesign | None = None  # step 1's poses chosen by the CRLB (analysis/mechanism_design.py)
    centre_errors: list = field(default_factory=list)  # step 1: |A_j^m - truth| per leg and bar (m), for the report
    record: Callable | None = None  # record(sim, alpha, kind, leg, group, q, u, M) of each view (analysis.mechanism_recording)
    weighted_centres: bool = False  # step 1's centres by leg_calibration.weighted_joint_centre instead of eq. (4)


def observe(sim: Simulation, alpha: int, config, rng) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Encoders q (n,) and, for the legs N_alpha, bar axes u_C, M_C (n_alpha, m, 3) from the image lines (eq. 1-3)."""
    mech, cam, legs = sim.mechanism, sim.cameras[alpha], list(sim.observed[alpha])
    p_BB = sim.platform.points(config)
    q = mech.actuator_positions(p_BB)
    start, end = mech.bars(q, p_BB)
    s_C, e_C = cam.X_CW.apply(start[legs]).reshape(-1, 3), cam.X_CW.apply(end[legs]).reshape(-1, 3)
    if sim.images is None:
        edges = measure_bar_edges(cam, s_C, e_C, mech.bar_radius, sim.amplitude_rad, rng)
    else:
        seen = (np.array(legs)[:, None] * start.shape[1] + np.arange(start.shape[1])).ravel()
        edges = sim.images.edges(alpha, start.reshape(-1, 3), end.reshape(-1, 3), seen)
        if sim.amplitude_rad > 0.0:
            edges = perturb_unit_vectors(edges, sim.amplitude_rad, rng)
    edges = orient_edges(edges, 0.5 * (s_C + e_C))
    u, M = bar_axis_from_edges(edges, mech.bar_radius, e_C - s_C)
    shape = (len(legs), start.shape[1], 3)
    return q, u.reshape(shape), M.reshape(shape)


def locked_configurations(sim: Simulation, leg: int, q_lock: float, count: int, rng) -> list:
    """Step 1, stage 1: `count` end-effector configurations with actuator `leg` at q_lock.

    A random configuration is translated along w_leg by q_lock - q_leg, which moves q_leg by exactly that (a
    ConstrainedPlatform then projects it back onto its joint constraints with q_leg = q_lock).
    """
    out = []
    for _ in range(count):
        c = sim.platform.sample(rng)
        q = sim.mechanism.actuator_positions(sim.platform.points(c))
        c = sim.platform.translated(c, (q_lock - q[leg]) * sim.mechanism.w_B[leg])
        out.append(sim.platform.lock(c, leg, q_lock) if isinstance(sim.platform, ConstrainedPlatform) else c)
    return out


def step1_views(sim: Simulation, alpha: int, leg: int, q_positions, images: int, rng) -> list[lc.LockedActuatorViews]:
    """The images of one leg with its actuator locked at each of q_positions, seen from location alpha.

    With sim.pose_design, the `images` poses are chosen among pose_design.candidates locked poses by its criterion.
    Each bar's joint centre by eq. (4) is compared with the truth (sim.centre_errors; the method never sees it)."""
    slot = sim.observed[alpha].index(leg)
    mech, cam = sim.mechanism, sim.cameras[alpha]
    views = []
    for position, q_lock in enumerate(q_positions):
        if sim.pose_design is None:
            configs = locked_configurations(sim, leg, q_lock, images, rng)
        else:
            configs, start_C, end_C = candidate_poses(sim, alpha, leg, q_lock, sim.pose_design.candidates, rng)
            configs = [configs[k] for k in choose_poses(sim.pose_design, images, start_C, end_C, mech.bar_radius, rng)]
        obs = [observe(sim, alpha, c, rng) for c in configs]
        for o in obs if sim.record else ():
            sim.record(sim, alpha, "locked", leg, position, *o)
        view = lc.LockedActuatorViews(q_lock, np.array([o[1][slot] for o in obs]), np.array([o[2][slot] for o in obs]),
                                      mech.bar_radius if sim.weighted_centres else None)
        true_C = cam.X_CW.apply(mech.p_BA0[leg] + q_lock * mech.w_B[leg] + mech.bar_offsets_B[leg])
        sim.centre_errors.extend(np.linalg.norm([c - t for (c, _), t in zip(lc.bar_joint_centres(view), true_C)], axis=1))
        views.append(view)
    return views


def candidate_poses(sim: Simulation, alpha: int, leg: int, q_lock: float, count: int, rng, max_draws: int = 20):
    """`count` locked poses (locked_configurations) that every leg reaches and whose observed bars all lie in the image
    of location alpha, with the bars of `leg` in C (count, m, 3) twice (start, end); CalibrationError if too few are found."""
    mech, cam, legs = sim.mechanism, sim.cameras[alpha], list(sim.observed[alpha])
    configs, starts, ends = [], [], []
    for _ in range(max_draws * count):
        try:
            c = locked_configurations(sim, leg, q_lock, 1, rng)[0]
            p_BB = sim.platform.points(c)
            start, end = mech.bars(mech.actuator_positions(p_BB), p_BB)
        except KinematicsError:
            continue
        s_C, e_C = cam.X_CW.apply(start[legs]).reshape(-1, 3), cam.X_CW.apply(end[legs]).reshape(-1, 3)
        if not np.all(segments_visible(cam, s_C, e_C, mech.bar_radius)):
            continue
        configs.append(c)
        starts.append(cam.X_CW.apply(start[leg]))
        ends.append(cam.X_CW.apply(end[leg]))
        if len(configs) == count:
            return configs, np.array(starts), np.array(ends)
    raise CalibrationError(f"only {len(configs)} of {max_draws * count} locked poses of leg {leg + 1} are reachable and seen "
                           f"from location {alpha + 1}; ask for fewer --candidates than {count}")


def designed_locations(sim: Simulation, design: LocationDesign, q_positions: dict, seed: int) -> tuple[Simulation, dict]:
    """`sim` with its camera locations chosen by `design` (analysis/mechanism_location_design.py) around its first
    one, and the design's report; q_positions[leg]: step 1's lock positions. Its own random stream ([seed, 2005])."""
    if len(set(sim.observed)) != 1:
        raise CalibrationError("designed camera locations need every location to see the same legs (this plan gives "
                               f"them {[[j + 1 for j in legs] for legs in sim.observed]})")

    def draw_locked(leg, q_lock, count, rng):
        out = []
        for _ in range(count):
            try:
                p_BB = sim.platform.points(locked_configurations(sim, leg, q_lock, 1, rng)[0])
                out.append(sim.mechanism.bars(sim.mechanism.actuator_positions(p_BB), p_BB))
            except KinematicsError:
                continue
        return out

    def draw_poses(count, rng):
        out = []
        for _ in range(count):
            p_BB = sim.platform.points(sim.platform.sample(rng))
            try:
                out.append(sim.mechanism.bars(sim.mechanism.actuator_positions(p_BB), p_BB))
            except KinematicsError:
                continue
        return out

    legs = sim.observed[0]
    cameras, report = choose_locations(design, sim.cameras, legs, sim.mechanism.bar_radius, draw_locked, draw_poses,
                                       q_positions, sim.amplitude_rad, np.random.default_rng([seed, 2005]))
    return replace(sim, cameras=cameras), report


def centre_error_rms_mm(sim: Simulation) -> float:
    """RMS distance (mm) of step 1's bar joint centres (eq. 4) from the true ones."""
    return 1e3 * float(np.sqrt(np.mean(np.square(sim.centre_errors))))


def pose_set_views(sim: Simulation, alpha: int, configs: list, rng) -> lc.PoseSetViews:
    """The pose set of steps 2-4 seen from location alpha; a leg's direction is the mean of its bars' (parallel) axes."""
    obs = [observe(sim, alpha, c, rng) for c in configs]
    for k, o in enumerate(obs if sim.record else ()):
        sim.record(sim, alpha, "pose", -1, k, *o)
    return lc.PoseSetViews(sim.observed[alpha], np.array([o[0] for o in obs]), unit(np.array([o[1].mean(axis=1) for o in obs])))


# ---------------------------------------------------------------- cameras

def i4_cameras(count: int, H: float) -> tuple[CameraModel, ...]:
    """1024x768 camera with a 3.6 mm lens (fx ~ 780 px) on the base below the actuators, looking at the plate."""
    cams = []
    for a in range(count):
        pos = np.array([0.25 * (a - (count - 1) / 2), H - 0.1 * a, -1.9])
        cams.append(CameraModel(1024, 768, 780.0, 780.0, 511.5, 383.5, look_at(pos, pos + [0.0, 0.05 * a, 2.0], up_W=(0.0, 1.0, 0.0))))
    return tuple(cams)


def ring_cameras(count: int, radius: float, height: float, target, phase: float = -np.pi / 2, up=(0.0, 1.0, 0.0)) -> tuple[CameraModel, ...]:
    """`count` 1024x768 cameras (f = 480 px) on a circle of `radius` at z = `height`, the first at angle `phase`, all looking at `target`."""
    cams = []
    for a in range(count):
        phi = phase + 2 * np.pi * a / count
        pos = np.array([radius * np.cos(phi), radius * np.sin(phi), height])
        cams.append(CameraModel(1024, 768, 480.0, 480.0, 511.5, 383.5, look_at(pos, target, up_W=up)))
    return tuple(cams)


def hexaglide_cameras(count: int) -> tuple[CameraModel, ...]:
    """Cameras 2.2 m from the rails on the platform side, on a 0.8 m circle starting at -y, each looking at
    the legs (off the x-z plane in which the legs lean, so that no leg points at a camera)."""
    return ring_cameras(count, 0.8, 2.2, [0.0, 0.0, 0.25])


def hexaglide_plan(count: int) -> tuple[tuple[int, ...], ...]:
    """Legs seen from each location: all six for one location, else five consecutive legs per location."""
    if count == 1:
        return ((0, 1, 2, 3, 4, 5),)
    return tuple(tuple(sorted((a + i) % 6 for i in range(5))) for a in range(count))


# ---------------------------------------------------------------- the I4 experiment

def run_i4(noise_rad: float, seed: int, camera_locations: int = 1, images_per_locked_actuator: int = 5, pose_set_size: int = 20,
           truth: I4Parameters = TABLE_II_IDENTIFIED, a_priori: I4Parameters = TABLE_II_A_PRIORI, progress=None,
           camera: str = "geometric", distortion=DEFAULT_DISTORTION, intrinsics: Intrinsics | None = None, checkerboard_views: int = 12,
           render_supersample: int = SUPERSAMPLE, pose_design: PoseDesign | None = None, record=None,
           location_design: LocationDesign | None = None, weighted_centres: bool = False) -> dict:
    """Section V: truth = Table II identified values, model = a-priori values; steps 1-4; displacement evaluation.

    camera="rendered": the lines come from rendered images through a lens of plumb-bob `distortion`, tracked with
    `intrinsics` (default: recovered from `checkerboard_views` rendered checkerboards, analysis/mechanism_images.py);
    noise_rad, if not zero, is added on top; render_supersample: diagrams/mechanism_scene.BarScene's.
    pose_design: step 1's poses chosen by the CRLB (analysis/mechanism_design.py), else drawn at random."""
    observed = tuple((0, 1, 2, 3) for _ in range(camera_locations))
    check_plan(4, list(observed), images_per_locked_actuator=images_per_locked_actuator, actuator_positions=1,
               pose_set_size=pose_set_size, needs_transforms=False, reduced=I4_COUNTS)
    rng = np.random.default_rng(seed)
    platform = I4Plate(truth)
    cameras = i4_cameras(camera_locations, truth.H)
    location_report = {}
    if location_design is not None:
        mech = i4_mechanism(truth)
        q_nominal = mech.actuator_positions(platform.points(platform.nominal))
        plain = Simulation(mech, platform, cameras, observed, noise_rad)
        plain, report = designed_locations(plain, location_design, {j: [q_nominal[j]] for j in range(4)}, seed)
        cameras, location_report = plain.cameras, {"location_design": report}
    images, image_info = rendered_images(camera, cameras, distortion, intrinsics, checkerboard_views, seed, i4_mechanism(truth).bar_radius,
                                         render_supersample, progress)
    sim = Simulation(i4_mechanism(truth), platform, cameras, observed, noise_rad, images, pose_design, record=record,
                     weighted_centres=weighted_centres)
    q_nominal = sim.mechanism.actuator_positions(platform.points(platform.nominal))
    observations = []
    configs = [platform.sample(rng) for _ in range(pose_set_size)]
    for alpha in range(camera_locations):
        if progress:
            progress(f"camera location {alpha + 1}/{camera_locations}: step 1 images")
        locked = tuple(tuple(step1_views(sim, alpha, j, [q_nominal[j]], images_per_locked_actuator, rng)) for j in range(4))
        observations.append(LocationObservations(observed[alpha], locked, pose_set_views(sim, alpha, configs, rng)))
    if progress:
        progress("steps 2-4")
    identified, res = identify_i4(observations, a_priori)
    gaps_before = displacement_gaps(truth, a_priori, configs, rng)
    gaps_after = displacement_gaps(truth, identified, configs, rng)
    errors = np.abs(identified.as_array() - truth.as_array())
    return {
        "mechanism": "i4",
        "parameters": {n: {"a_priori": getattr(a_priori, n), "identified": getattr(identified, n), "truth": getattr(truth, n)} for n in PARAMETER_NAMES},
        "max_parameter_error_mm": 1e3 * float(errors.max()),
        "joint_centre_rms_mm": 1e3 * float(np.sqrt(np.mean(res**2))),
        "joint_centre_error_rms_mm": centre_error_rms_mm(sim),
        "displacement_gap_mean_um_before": 1e6 * float(gaps_before.mean()),
        "displacement_gap_mean_um_after": 1e6 * float(gaps_after.mean()),
        "displacement_gap_std_mm_before": 1e3 * float(gaps_before.std(ddof=1)),
        "displacement_gap_std_mm_after": 1e3 * float(gaps_after.std(ddof=1)),
        "displacement_pairs": int(len(gaps_after)),
        **location_report,
        **image_info,
        **({"bar_edge_error_deg_mean": float(np.mean(images.edge_errors_deg)), "bar_edge_error_deg_p95": float(np.percentile(images.edge_errors_deg, 95)),
            "bar_edge_error_deg_max": float(np.max(images.edge_errors_deg)),
            "bar_axis_distance_error_percent_mean": 100 * float(np.mean(images.axis_distance_ratios)),
            "bar_axis_distance_error_percent_std": 100 * float(np.std(images.axis_distance_ratios))} if images else {}),
    }


def rendered_images(camera: str, cameras, distortion, intrinsics: Intrinsics | None, checkerboard_views: int, seed: int, radius: float,
                    supersample: int = SUPERSAMPLE, progress=None):
    """(RenderedBars or None, report entries) for camera = "geometric" | "rendered" (see run_i4)."""
    if camera == "geometric":
        return None, {"camera": "geometric"}
    if camera != "rendered":
        raise CalibrationError(f"unknown camera '{camera}' (choose geometric or rendered)")
    distortion = tuple(float(d) for d in distortion)
    info = {"camera": "rendered", "distortion": list(distortion)}
    if intrinsics is None:
        if progress:
            progress(f"intrinsics from {checkerboard_views} rendered checkerboards")
        intrinsics, rms = checkerboard_intrinsics(cameras[0], distortion, checkerboard_views, seed)
        info["intrinsics_rms_reprojection_px"] = rms
    K_true, K = cameras[0].K, np.asarray(intrinsics.K, float)
    info["intrinsics"] = {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2], "distortion": [float(d) for d in intrinsics.D]}
    info["intrinsics_error_px"] = {k: float(v) for k, v in zip(("fx", "fy", "cx", "cy"), (K - K_true)[[0, 1, 0, 1], [0, 1, 2, 2]])}
    return RenderedBars(tuple(cameras), distortion, intrinsics, radius, supersample), info


def displacement_gaps(truth: I4Parameters, model: I4Parameters, configs: list, rng) -> np.ndarray:
    """Section V-E: for every pair of poses, board-measured displacement of E (true + N(0, 0.2 mm))
    minus the displacement given by the direct kinematic model with `model` and the recorded encoders."""
    mech = i4_mechanism(truth)
    q = [mech.actuator_positions(i4_plate_points(truth, c)) for c in configs]
    E_true = np.array([c[:3] for c in configs])
    E_model = np.array([i4_forward_kinematics(model, qk, c)[:3] for qk, c in zip(q, configs)])
    i, j = np.triu_indices(len(configs), 1)
    measured = np.linalg.norm(E_true[j] - E_true[i], axis=1) + rng.normal(0.0, BOARD_NOISE_STD, len(i))
    return measured - np.linalg.norm(E_model[j] - E_model[i], axis=1)



# ---------------------------------------------------------------- the Hexaglide-like experiment

def run_hexaglide(noise_rad: float, seed: int, camera_locations: int = 2, images_per_locked_actuator: int = 5, pose_set_size: int = 20,
                  observed: tuple[tuple[int, ...], ...] | None = None, progress=None, pose_design: PoseDesign | None = None, record=None, location_design=None, weighted_centres=False) -> dict:
    """A-priori = nominal design, truth = design perturbed by a few mm and mrad; general steps 1-4, eq. (20), (22).

    `observed` (one leg tuple per camera location) overrides the default plan hexaglide_plan(camera_locations)."""
    observed = hexaglide_plan(camera_locations) if observed is None else observed
    return run_spatial("hexaglide", hexaglide_like(), Pose(np.eye(3), [0.0, 0.0, 0.5]), hexaglide_cameras, observed, STAGE2_STROKE,
                       noise_rad, seed, images_per_locked_actuator, pose_set_size, progress=progress, pose_design=pose_design, record=record, location_design=location_design, weighted_centres=weighted_centres)


def delta_cameras(count: int) -> tuple[CameraModel, ...]:
    """Cameras 1.5 m from the rails' axis, 0.3 m above the platform, on a circle starting between legs 2 and 3."""
    return ring_cameras(count, 1.5, 0.55, [0.0, 0.0, 0.22], phase=-np.pi / 2 + 0.35, up=(0.0, 0.0, 1.0))


def orthoglide_cameras(count: int) -> tuple[CameraModel, ...]:
    """Cameras about 1.6 m away along directions near the (1, 1, 1) diagonal, looking at the legs' middle."""
    cams = []
    for a in range(count):
        d = np.array([1.0, 1.0, 1.0]) + 0.3 * np.array([np.cos(2 * np.pi * a / max(count, 1)), np.sin(2 * np.pi * a / max(count, 1)), 0.0]) * (count > 1)
        pos = 1.6 * d / np.linalg.norm(d) - 0.2
        cams.append(CameraModel(1024, 768, 480.0, 480.0, 511.5, 383.5, look_at(pos, [-0.2, -0.2, -0.2], up_W=(0.0, 0.0, 1.0))))
    return tuple(cams)


def observe_locations(sim, observed, q_nominal, stroke, images_per_locked_actuator, configs, rng, progress=None):
    """Per camera location: step 1's images of each observed leg with its actuator locked at the two ends of
    `stroke` around q_nominal (Section IV-A), and the images of the pose set `configs` (steps 2-4)."""
    observations = []
    for alpha, legs in enumerate(observed):
        if progress:
            progress(f"camera location {alpha + 1}/{len(observed)}: step 1 images of legs {[j + 1 for j in legs]}")
        locked = tuple(tuple(step1_views(sim, alpha, j, [q_nominal[j] - stroke / 2, q_nominal[j] + stroke / 2],
                                         images_per_locked_actuator, rng))
                       for j in legs)
        observations.append(LocationObservations(legs, locked, pose_set_views(sim, alpha, configs, rng)))
    if progress:
        progress("steps 2-4")
    return observations


def run_spatial(name: str, design_and_points, nominal: Pose, cameras, observed, stroke: float, noise_rad: float, seed: int,
                images_per_locked_actuator: int = 5, pose_set_size: int = 20, angle_spread: float = 0.15, position_spread: float = 0.10,
                universal: bool = False, progress=None, pose_design: PoseDesign | None = None, record=None, v_EB_design: np.ndarray | None = None,
                universal_axes_design: tuple | None = None, location_design: LocationDesign | None = None,
                weighted_centres: bool = False) -> dict:
    """The general four steps (Table I) on a spatial mechanism with a rigid end-effector; eq. (20), (22) for the poses.

    design_and_points = (a-priori Mechanism, p_EB); the truth is it perturbed by a few mm and mrad. cameras(count) gives
    the camera locations, `observed` the legs each sees. universal=True: the joints at A_j and B_j are universal (the
    parallelogram legs), whose axes step 4 would identify (IV-D 2-3) if they changed the kinematics; here they do not.
    Revolute joints: at A_j where the design has an axis (eq. 5 in step 1, then F1), at B_j where v_EB_design (n, 3; NaN
    rows for others) has one (IV-D 2: eq. 5 on the leg directions carried into {E} by eq. 20); universal joints at A_j
    and B_j whose axes act on the kinematics where universal_axes_design = (a_B, b_E) has rows (IV-D 3). The poses then
    satisfy their constraints (ConstrainedPlatform).
    """
    design, p_EB_design = design_and_points
    observed = tuple(tuple(sorted(set(l))) for l in observed)
    camera_locations = len(observed)
    legs_all = tuple(range(design.n_legs))
    revolute_A = tuple(int(j) for j in np.flatnonzero(design.revolute))
    revolute_B = () if v_EB_design is None else tuple(int(j) for j in np.flatnonzero(np.all(np.isfinite(v_EB_design), axis=1)))
    universal_AB = () if universal_axes_design is None else tuple(int(j) for j in np.flatnonzero(np.all(np.isfinite(universal_axes_design[0]), axis=1)))
    universal_legs = legs_all if universal else universal_AB
    check_plan(design.n_legs, list(observed), revolute_legs=revolute_A, images_per_locked_actuator=images_per_locked_actuator, actuator_positions=2,
               pose_set_size=pose_set_size, universal_legs=universal_legs, universal_legs_B=universal_legs, revolute_legs_B=revolute_B)
    rng = np.random.default_rng(seed)
    truth, p_EB_truth = perturbed(design, p_EB_design, rng)
    if revolute_A or revolute_B or universal_AB:
        v_EB_truth = perturbed_axes(v_EB_design, rng) if revolute_B else np.full((design.n_legs, 3), np.nan)
        universal_truth = None if not universal_AB else tuple(perturbed_axes(v, rng) for v in universal_axes_design)
        platform = ConstrainedPlatform(p_EB_truth, nominal, position_spread, angle_spread, mechanism=truth, v_EB=v_EB_truth,
                                       universal=universal_truth)
    else:
        platform = RigidPlatform(p_EB_truth, nominal, position_spread=position_spread, angle_spread=angle_spread)
    sim = Simulation(truth, platform, cameras(camera_locations), observed, noise_rad, pose_design=pose_design, record=record,
                     weighted_centres=weighted_centres)
    q_nominal = truth.actuator_positions(platform.points(platform.nominal))
    location_report = {}
    if location_design is not None:
        sim, report = designed_locations(sim, location_design, {j: [q_nominal[j] - stroke / 2, q_nominal[j] + stroke / 2]
                                                                for j in sim.observed[0]}, seed)
        location_report = {"location_design": report}
    prior_B, prior_EB, X_oB_prior, X_oE_prior = in_intrinsic_frames(design, p_EB_design)
    true_B, true_EB, X_oB, X_oE = in_intrinsic_frames(truth, p_EB_truth)
    configs = [platform.sample(rng) for _ in range(pose_set_size)]
    observations = observe_locations(sim, observed, q_nominal, stroke, images_per_locked_actuator, configs, rng, progress)
    ident = identify_spatial(observations, prior_B, prior_EB)
    locations, views, base, lengths, p_EB = ident.locations, [o.pose_set for o in observations], ident.base, ident.lengths, ident.p_EB
    pose_errors = []
    for loc, pv in zip(locations, views):
        X_CB = lc.camera_to_base(loc, pv, base)
        for X_CE, c in zip(lc.camera_to_end_effector(loc, pv, lengths, p_EB), configs):
            X_BE_true = X_oB.inverse() @ c @ X_oE
            X_BE = X_CB.inverse() @ X_CE
            pose_errors.append((np.linalg.norm(X_BE.p - X_BE_true.p), rotation_angle_between(X_BE.R, X_BE_true.R)))
    params = hexaglide_parameters(prior_B, prior_EB, "a_priori")
    for key, val in hexaglide_parameters(replace(base, lengths=lengths), p_EB, "identified").items():
        params[key].update(val)
    for key, val in hexaglide_parameters(true_B, true_EB, "truth").items():
        params[key].update(val)
    pos = [abs(p["identified"] - p["truth"]) for k, p in params.items() if not k.startswith("w")]
    ang = [abs(p["identified"] - p["truth"]) for k, p in params.items() if k.startswith("w")]
    res = ident.residuals
    pe = np.array(pose_errors)
    joint_axes = {}
    if revolute_A or revolute_B:
        A_err = [axis_angle(base.revolute_axis_B[j], true_B.revolute_axis_B[j]) for j in revolute_A]
        B_err = [axis_angle(end_effector_joint_axis(locations, views, lengths, p_EB, j), X_oE.R.T @ platform.v_EB[j]) for j in revolute_B]
        joint_axes = {"revolute_legs_A": [j + 1 for j in revolute_A], "revolute_legs_B": [j + 1 for j in revolute_B],
                      "max_A_axis_error_mrad": 1e3 * max(A_err) if A_err else None, "max_B_axis_error_mrad": 1e3 * max(B_err) if B_err else None}
    if universal_AB:
        U_err = []
        for j in universal_AB:  # a priori and truth in the intrinsic frames {B}, {E}
            a, b = universal_joint_axes(locations, views, replace(base, lengths=lengths), lengths, p_EB, j,
                                        X_oB_prior.R.T @ universal_axes_design[0][j], X_oE_prior.R.T @ universal_axes_design[1][j])
            U_err.append((axis_angle(a, X_oB.R.T @ platform.universal[0][j]), axis_angle(b, X_oE.R.T @ platform.universal[1][j])))
        U_err = np.array(U_err)
        joint_axes.update({"universal_legs": [j + 1 for j in universal_AB], "max_universal_A_axis_error_mrad": 1e3 * float(U_err[:, 0].max()),
                           "max_universal_B_axis_error_mrad": 1e3 * float(U_err[:, 1].max())})
    return {
        "mechanism": name,
        "observed_legs": [[j + 1 for j in l] for l in observed],
        "parameters": params,
        "max_parameter_error_mm": 1e3 * float(max(pos)),
        "max_axis_component_error_mrad": 1e3 * float(max(ang)),
        **joint_axes,
        "joint_centre_rms_mm": 1e3 * float(np.sqrt(np.mean(res**2))),
        "joint_centre_error_rms_mm": centre_error_rms_mm(sim),
        "pose_error_max_mm": 1e3 * float(pe[:, 0].max()),
        "pose_error_max_mrad": 1e3 * float(pe[:, 1].max()),
        **location_report,
    }


def axis_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (rad) between two joint axes, whatever their signs (atan2 of |a x b| and |a . b|: no arccos floor)."""
    a, b = unit(a), unit(b)
    return float(np.arctan2(np.linalg.norm(np.cross(a, b)), abs(float(a @ b))))


def run_revolute_hexaglide(noise_rad: float, seed: int, camera_locations: int = 1, images_per_locked_actuator: int = 5, pose_set_size: int = 20,
                           observed=None, progress=None, pose_design: PoseDesign | None = None, record=None, location_design=None, weighted_centres=False) -> dict:
    """The Hexaglide-like mechanism with a revolute joint at A_1 (eq. 5) and one at B_4 (IV-D 2), models/mechanism_joints.py."""
    mech, p_EB, v_EB = hexaglide_with_revolute_joints()
    observed = hexaglide_plan(camera_locations) if observed is None else observed
    return run_spatial(mech.name, (mech, p_EB), HOME, hexaglide_cameras, observed, STAGE2_STROKE, noise_rad, seed, images_per_locked_actuator,
                       pose_set_size, progress=progress, pose_design=pose_design, record=record, location_design=location_design, weighted_centres=weighted_centres, v_EB_design=v_EB)


def run_universal_delta(noise_rad: float, seed: int, camera_locations: int = 1, images_per_locked_actuator: int = 5, pose_set_size: int = 20,
                        observed=None, progress=None, pose_design: PoseDesign | None = None, record=None, location_design=None, weighted_centres=False) -> dict:
    """The 3-PUU Delta-like mechanism with universal joints at A_j and B_j whose axes act on the kinematics
    (models/mechanism_joints.delta_with_universal_joints); the axes from Section IV-D 3."""
    mech, p_EB, axes = delta_with_universal_joints()
    observed = tuple((0, 1, 2) for _ in range(camera_locations)) if observed is None else observed
    return run_spatial(mech.name, (mech, p_EB), Pose(np.eye(3), np.zeros(3)), delta_cameras, observed, TRANSLATIONAL_STROKE, noise_rad, seed,
                       images_per_locked_actuator, pose_set_size, angle_spread=0.0, position_spread=0.15, progress=progress,
                       pose_design=pose_design, record=record, location_design=location_design, weighted_centres=weighted_centres, universal_axes_design=axes)


def run_translational(name: str, noise_rad: float, seed: int, camera_locations: int = 1, images_per_locked_actuator: int = 5,
                      pose_set_size: int = 20, observed=None, progress=None, pose_design: PoseDesign | None = None, record=None, location_design=None, weighted_centres=False) -> dict:
    """The Delta-like or Orthoglide-like mechanism (models/mechanism_translational.py): the platform only translates
    (+- 0.15 m for the Delta, +- 0.08 m for the Orthoglide), every location sees the three legs unless `observed` says otherwise."""
    design = linear_delta() if name == "delta" else orthoglide_like()
    observed = tuple((0, 1, 2) for _ in range(camera_locations)) if observed is None else observed
    cameras = delta_cameras if name == "delta" else orthoglide_cameras
    return run_spatial(name, design, Pose(np.eye(3), np.zeros(3)), cameras, observed, TRANSLATIONAL_STROKE, noise_rad, seed,
                       images_per_locked_actuator, pose_set_size, angle_spread=0.0, position_spread=0.15 if name == "delta" else 0.08,
                       universal=True, progress=progress, pose_design=pose_design, record=record, location_design=location_design, weighted_centres=weighted_centres)


def hexaglide_parameters(mech: Mechanism, p_EB: np.ndarray, label: str) -> dict:
    """Named parameters in the intrinsic frames (legs numbered from 1 as in the paper); the coordinates
    fixed by the frame definitions (A_1^0 = 0, A_2^0 on x, A_3^0 in (x, y); same for B) are left out."""
    out = {}
    fixed = {(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)}
    for j in range(mech.n_legs):
        for c, axis in enumerate("xyz"):
            if (j, c) not in fixed:
                out[f"A0_{j + 1}.{axis}"] = {label: float(mech.p_BA0[j, c])}
                out[f"B_{j + 1}.{axis}"] = {label: float(p_EB[j, c])}
            out[f"w_{j + 1}.{axis}"] = {label: float(mech.w_B[j, c])}
        out[f"L_{j + 1}"] = {label: float(mech.lengths[j])}
    return out


# ---------------------------------------------------------------- the planar experiment (Section III-D, eq. 10 and 18)

def planar_cameras(count: int) -> tuple[CameraModel, ...]:
    """Cameras 1.6 m above the mechanism plane on a 0.5 m circle, each looking at its centre."""
    return ring_cameras(count, 0.5, 1.6, [0.0, 0.0, 0.0])


def run_planar(noise_rad: float, seed: int, camera_locations: int = 1, images_per_locked_actuator: int = 5, pose_set_size: int = 20,
               observed: tuple[tuple[int, ...], ...] | None = None, progress=None, pose_design: PoseDesign | None = None, record=None,
               weighted_centres: bool = False) -> dict:
    """The four-leg planar instance: revolute joints at A_j (eq. 5) and B_j, planar frames, eq. (10) and (18).

    Default plan: every location sees the four legs."""
    design, p_EB_design = planar_4prr()
    n = design.n_legs
    observed = tuple(tuple(range(n)) for _ in range(camera_locations)) if observed is None else tuple(tuple(sorted(set(l))) for l in observed)
    camera_locations = len(observed)
    check_plan(n, list(observed), revolute_legs=tuple(range(n)), images_per_locked_actuator=images_per_locked_actuator,
               actuator_positions=2, pose_set_size=pose_set_size, planar=True)
    rng = np.random.default_rng(seed)
    truth, p_EB_truth = perturbed_planar(design, p_EB_design, rng)
    platform = PlanarPlatform(p_EB_truth)
    sim = Simulation(truth, platform, planar_cameras(camera_locations), observed, noise_rad, pose_design=pose_design, record=record,
                     weighted_centres=weighted_centres)
    q_nominal = truth.actuator_positions(platform.points(platform.nominal))
    prior_B, prior_EB, _, _ = in_planar_frames(design, p_EB_design)
    true_B, true_EB, X_oB, X_oE = in_planar_frames(truth, p_EB_truth)
    configs = [platform.sample(rng) for _ in range(pose_set_size)]
    observations = observe_locations(sim, observed, q_nominal, PLANAR_STROKE, images_per_locked_actuator, configs, rng,
                                     progress)
    ident = identify_spatial(observations, prior_B, prior_EB, planar=True)
    locations, views, base, lengths, p_EB = ident.locations, [o.pose_set for o in observations], ident.base, ident.lengths, ident.p_EB
    normal_errors = []
    for alpha, loc in enumerate(locations):
        n_C = sim.cameras[alpha].X_CW.rotate(truth.revolute_axis_B[0])
        normal_errors += [float(np.arccos(min(1.0, abs(v @ n_C)))) for v in loc.v_C]
    seen_with_two = sorted(set().union(*(set(l) for l in observed if len(l) >= 3)))
    B_axis_errors = [float(np.arccos(min(1.0, abs(end_effector_joint_axis(locations, views, lengths, p_EB, j)[2])))) for j in seen_with_two]
    pose_errors = []
    for loc, pv in zip(locations, views):
        if len(loc.legs) < 3:
            continue
        X_CB = lc.camera_to_base(loc, pv, base)
        for X_CE, c in zip(lc.camera_to_end_effector(loc, pv, lengths, p_EB), configs):
            X_BE_true = X_oB.inverse() @ planar_pose(c) @ X_oE
            X_BE = X_CB.inverse() @ X_CE
            pose_errors.append((np.linalg.norm(X_BE.p - X_BE_true.p), rotation_angle_between(X_BE.R, X_BE_true.R)))
    params = planar_parameters(prior_B, prior_EB, "a_priori")
    for label, (m, pe) in {"identified": (replace(base, lengths=lengths), p_EB), "truth": (true_B, true_EB)}.items():
        for key, val in planar_parameters(m, pe, label).items():
            params[key].update(val)
    pos = [abs(p["identified"] - p["truth"]) for k, p in params.items() if not k.startswith("phi")]
    ang = [abs(p["identified"] - p["truth"]) for k, p in params.items() if k.startswith("phi")]
    pe = np.array(pose_errors) if pose_errors else np.full((1, 2), np.nan)
    return {
        "mechanism": "planar",
        "observed_legs": [[j + 1 for j in l] for l in observed],
        "parameters": params,
        "max_parameter_error_mm": 1e3 * float(max(pos)),
        "max_axis_angle_error_mrad": 1e3 * float(max(ang)),
        "max_normal_error_mrad": 1e3 * float(max(normal_errors)),
        "max_B_axis_error_mrad": 1e3 * float(max(B_axis_errors)) if B_axis_errors else None,
        "joint_centre_rms_mm": 1e3 * float(np.sqrt(np.mean(ident.residuals ** 2))),
        "joint_centre_error_rms_mm": centre_error_rms_mm(sim),
        "pose_error_max_mm": 1e3 * float(pe[:, 0].max()),
        "pose_error_max_mrad": 1e3 * float(pe[:, 1].max()),
    }


def planar_pose(x: np.ndarray) -> Pose:
    """X_BE of the planar configuration x = (X, Y, theta) (rotation about z_B)."""
    c, s = np.cos(x[2]), np.sin(x[2])
    return Pose(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), [x[0], x[1], 0.0])


def planar_parameters(mech: Mechanism, p_EB: np.ndarray, label: str) -> dict:
    """Named parameters in the planar frames (legs from 1): A0_2.x, A0_j.x/y (j > 2), phi_j (angle of w_j in the
    plane), L_j, B_2.x, B_j.x/y (j > 2); the coordinates fixed by the frames are left out."""
    out = {"A0_2.x": {label: float(mech.p_BA0[1, 0])}, "B_2.x": {label: float(p_EB[1, 0])}}
    for j in range(2, mech.n_legs):
        for c, axis in enumerate("xy"):
            out[f"A0_{j + 1}.{axis}"] = {label: float(mech.p_BA0[j, c])}
            out[f"B_{j + 1}.{axis}"] = {label: float(p_EB[j, c])}
    for j in range(mech.n_legs):
        out[f"phi_{j + 1}"] = {label: float(np.arctan2(mech.w_B[j, 1], mech.w_B[j, 0]))}
        out[f"L_{j + 1}"] = {label: float(mech.lengths[j])}
    return out


def run(mechanism: str, noise_rad: float, seed: int, camera_locations: int, images_per_locked_actuator: int = 5,
        pose_set_size: int = 20, observed=None, progress=None, pose_design: PoseDesign | None = None, record=None,
        location_design: LocationDesign | None = None, weighted_centres: bool = False, **i4_images) -> dict:
    """Dispatch on the mechanism name; raise CalibrationError for an unknown one or a bad plan. record: called with
    each view as it is made (analysis.mechanism_recording.MechanismRecorder).

    i4_images: run_i4's camera, distortion, intrinsics, checkerboard_views (the I4 only). location_design: the camera
    locations chosen by the CRLB (analysis/mechanism_location_design.py) instead of the mechanism's fixed ones.
    weighted_centres: step 1's joint centres by leg_calibration.weighted_joint_centre instead of eq. (4)."""
    if camera_locations < 1:
        raise CalibrationError(f"--camera-locations must be at least 1, got {camera_locations}")
    if mechanism == "i4":
        if observed is not None:
            raise CalibrationError("the I4 plan is fixed: every camera location sees the four legs (Section V-C)")
        return run_i4(noise_rad, seed, camera_locations, images_per_locked_actuator, pose_set_size, progress=progress, pose_design=pose_design, record=record,
                      location_design=location_design, weighted_centres=weighted_centres, **i4_images)
    if mechanism == "hexaglide":
        return run_hexaglide(noise_rad, seed, camera_locations, images_per_locked_actuator, pose_set_size, observed, progress=progress,
                             pose_design=pose_design, record=record, location_design=location_design, weighted_centres=weighted_centres)
    if mechanism == "hexaglide-revolute":
        return run_revolute_hexaglide(noise_rad, seed, camera_locations, images_per_locked_actuator, pose_set_size, observed, progress=progress,
                                      pose_design=pose_design, record=record, location_design=location_design, weighted_centres=weighted_centres)
    if mechanism == "delta-universal":
        return run_universal_delta(noise_rad, seed, camera_locations, images_per_locked_actuator, pose_set_size, observed, progress=progress,
                                   pose_design=pose_design, record=record, location_design=location_design, weighted_centres=weighted_centres)
    if mechanism in ("delta", "orthoglide"):
        return run_translational(mechanism, noise_rad, seed, camera_locations, images_per_locked_actuator, pose_set_size, observed, progress=progress,
                                 pose_design=pose_design, record=record, location_design=location_design, weighted_centres=weighted_centres)
    if mechanism == "planar" and location_design is not None:
        raise CalibrationError("designed camera locations are built for the spatial mechanisms (the planar one's cameras "
                               "look down on its plane)")
    if mechanism == "planar":
        return run_planar(noise_rad, seed, camera_locations, images_per_locked_actuator, pose_set_size, observed, progress=progress,
                          pose_design=pose_design, record=record, weighted_centres=weighted_centres)
    raise CalibrationError(f"unknown mechanism '{mechanism}' (choose from {', '.join(MECHANISMS)})")
