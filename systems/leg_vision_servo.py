"""`LegVisionServo`: camera, direction estimator, desired directions and classic servo of one geometric camera, fused.

The loop of diagrams/closed_loop.py with the geometric camera, one camera, the classic law and a fixed goal runs
LegCamera -> LegDirectionEstimator -> LegServoController (with DesiredLegDirections) at each camera sample: three
Python systems, each with its ports, events and context access through pybind. This system does the same sample in
ONE periodic discrete update whose arithmetic is compiled (models/leg_vision_kernel.py: LegEdgeMeasurement,
estimate_leg_directions and classic_servo_step written out), and every result is discrete state behind a state
output port, so nothing in Python runs between samples and a sample costs one Python callback.

Timing: the separate systems sample the camera 1e-5 s after each tick and update the controller `latency_s` after
it. Here both happen at the controller's time, tick + latency_s: the plant's state (hence the pose and the leg
lengths) only changes at its steps, so with no plant step between the two instants (a camera period that is a
multiple of the plant step, and latency_s shorter than a step: diagrams/closed_loop.fused_loop_reason checks it)
the camera sees the same state and the command starts at the same time. The camera's outputs change at tick +
latency_s instead of tick + 1e-5 s. The first sample (k = 0) is taken at initialization as LegCamera takes it.

The noise: sample k uses the k-th block of the seed's models.noise.NoiseStream, as LegCamera. Outputs, ports and
context setters are those of the three systems it replaces (same names), so callers use it in their place.
"""
from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RotationMatrix
from pydrake.systems.framework import BasicVector, LeafSystem, NumericParameterIndex, ValueProducer

from legvision.models.camera import MIN_AXIS_DISTANCE_FACTOR, CameraModel
from legvision.models.errors import ConfigError, VisibilityError
from legvision.models.gain import GainSchedule
from legvision.models.hexapod import HexapodGeometry, inverse_kinematics
from legvision.models.leg_vision_kernel import (
    CENTRE_INSIDE_CYLINDER,
    GAIN,
    LINE_THROUGH_CENTRE,
    N_SERVO,
    OK,
    P_CA,
    U_D,
    control_sample,
    estimate_directions,
    measure_edges,
    pack_constants,
)
from legvision.models.noise import NoiseStream
from legvision.models.pose import Pose
from legvision.systems.desired_leg_directions import desired_leg_directions
from legvision.systems.leg_camera import check_noise, pixel_lines
from legvision.systems.leg_servo_controller import check_leg_selection, gain_schedule, gain_vector, p_CA_vector

# The input: the platform's quaternion (w, x, y, z) and position in W, then the six leg lengths (diagrams/closed_loop).
POSE_AND_LEG_LENGTHS = 13
_ERRORS = {LINE_THROUGH_CENTRE: "a line passes through the reference point: its h_dir is undefined",
           CENTRE_INSIDE_CYLINDER: "the optical centre lies inside a leg cylinder"}
_NO_DRAWS = (np.zeros((12, 3)), np.zeros(12))
_NOISE = N_SERVO  # (noise_deg, seed) follow the kernel's servo parameter


class LegVisionServo(LeafSystem):
    """LegCamera + LegDirectionEstimator + DesiredLegDirections + LegServoController (classic law), one update a sample.

    Args:
        geometry, camera: the hexapod and the camera (pinhole visibility, no self-occlusion model).
        goal: the default goal pose X_WE (`set_goal`); p_CA_estimate: default ^cA_i (6, 3) (`set_p_CA_estimate`);
        gain: default gain schedule (`set_gain`); noise_deg, seed: default noise (`set_noise`).
        legs, use_joint_sensors: the servoed legs; eq. (27) with the encoders' q_i or q_med.
        rate_hz: camera = controller rate; latency_s: each update happens latency_s after k / rate_hz.

    Input `pose_and_leg_lengths` (13: quaternion w, x, y, z and position of the platform in W, leg lengths q).
    Outputs (held state, as the three systems name them): `leg_edges` (36), `leg_visibility` (6), `leg_directions`
    (18), `leg_validity` (6), `leg_velocity_command` (6), `servo_error` (18), `camera_twist` (6), `servo_status`
    (3), `qp_status` (3: 0, 0, 1); computed when asked for: `leg_edges_pixels` (36), `desired_leg_directions` (18).
    `CalcForcedDiscreteVariableUpdate` takes one full control step now (camera sample and servo update).
    """

    def __init__(self, geometry: HexapodGeometry, camera: CameraModel, goal: Pose, p_CA_estimate, gain=1.0,
                 noise_deg: float = 0.0, seed: int = 0, legs=range(6), use_joint_sensors: bool = True,
                 rate_hz: float = 50.0, latency_s: float = 1e-3):
        super().__init__()
        check_noise(noise_deg, seed)
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise ConfigError(f"camera rate must be positive, got {rate_hz} Hz")
        self.period = 1.0 / float(rate_hz)
        if not 0.0 < latency_s < self.period:
            raise ConfigError(f"controller latency must lie in (0, {self.period}) s, got {latency_s}")
        if camera.model_occlusions:
            raise ConfigError("LegVisionServo has no self-occlusion model: use LegCamera (camera.model_occlusions)")
        self._geometry, self._camera = geometry, camera
        servoed = np.zeros(6, dtype=bool)
        servoed[list(check_leg_selection(legs))] = True
        self._constants = pack_constants(geometry, camera, servoed, use_joint_sensors, MIN_AXIS_DISTANCE_FACTOR)
        # One parameter (one read a sample): the servo's (^cA_i, gain schedule, u_di; the kernel's layout), then the noise.
        values = np.empty(N_SERVO + 2)
        values[P_CA:P_CA + 18] = p_CA_vector(p_CA_estimate)
        values[GAIN:GAIN + 5] = gain_vector(gain)
        values[U_D:U_D + 18] = self.directions_at(goal).reshape(18)
        values[_NOISE:] = float(noise_deg), float(seed)
        self._servo_index = self.DeclareNumericParameter(BasicVector(values))
        self._stream = self.DeclareCacheEntry(  # the seed's stream; recomputed (the same draws) when a parameter changes
            "noise_stream", ValueProducer(allocate=lambda: AbstractValue.Make(object()), calc=self._calc_stream),
            prerequisites_of_calc={self.numeric_parameter_ticket(NumericParameterIndex(self._servo_index))})
        self._input = self.DeclareVectorInputPort("pose_and_leg_lengths", POSE_AND_LEG_LENGTHS)
        # The state, in control_sample's argument order after `sample`; then the index of the next camera sample.
        sizes = (("leg_edges", 36), ("leg_visibility", 6), ("leg_directions", 18), ("leg_validity", 6),
                 ("last_directions", 18), ("leg_velocity_command", 6), ("servo_error", 18), ("camera_twist", 6),
                 ("servo_status", 3))
        self._groups = [self.DeclareDiscreteState(size) for _, size in sizes]
        self._next_index = self.DeclareDiscreteState(1)
        qp_index = self.DeclareDiscreteState(np.array([0.0, 0.0, 1.0]))  # the qp law's status, constant here
        for (name, _), index in zip(sizes, self._groups):
            if name != "last_directions":
                self.DeclareStateOutputPort(name, index)
        self.DeclareStateOutputPort("qp_status", qp_index)
        self._edges_index, self._visibility_index = self._groups[0], self._groups[1]
        self.DeclareVectorOutputPort("leg_edges_pixels", 36, self._calc_pixels,
                                     prerequisites_of_calc={self.discrete_state_ticket(self._edges_index),
                                                            self.discrete_state_ticket(self._visibility_index)})
        self.DeclareVectorOutputPort(
            "desired_leg_directions", 18,
            lambda context, output: output.SetFromVector(self.u_desired_C(context).reshape(18)),
            prerequisites_of_calc={self.numeric_parameter_ticket(NumericParameterIndex(self._servo_index))})
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, latency_s, self._update)
        self.DeclareForcedDiscreteUpdateEvent(self._step)
        self._sizes = [size for _, size in sizes]
        self._load_kernel(values)

    def _load_kernel(self, servo: np.ndarray) -> None:
        """One sample at the home pose, results dropped: numba compiles the kernel (first call in a fresh tree, a few
        seconds) or loads it from its cache (~0.5 s in a new process) here rather than inside the first simulated step,
        where it would count as simulation time (summary.json's wall_time_s)."""
        X = self._geometry.home_pose()
        q, _ = inverse_kinematics(self._geometry, X)
        w = RotationMatrix(X.R).ToQuaternion()
        pose_q = np.concatenate([[w.w(), w.x(), w.y(), w.z()], X.p, q])
        out = [np.zeros(size) for size in self._sizes]
        measure_edges(pose_q, self._constants, 0.0, *_NO_DRAWS, out[0], out[1])
        estimate_directions(out[0], out[1], self._constants, out[2], out[3])
        control_sample(pose_q, self._constants, 0.0, *_NO_DRAWS, servo, True, *out)

    # --- the context's per-run values (the setters of LegCamera, DesiredLegDirections, LegServoController) ---
    def set_noise(self, context, noise_deg: float, seed: int) -> None:
        """Set this run's noise amplitude (deg) and seed in `context` (this system's own context)."""
        check_noise(noise_deg, seed)
        self._set_servo(context, _NOISE, np.array([float(noise_deg), float(seed)]))

    def noise(self, context) -> tuple[float, int]:
        noise_deg, seed = context.get_numeric_parameter(self._servo_index).get_value()[_NOISE:]
        return float(noise_deg), int(seed)

    def directions_at(self, X_WE_goal: Pose) -> np.ndarray:
        """u_di (6, 3) in C for the goal X_WE_goal (eq. 3, 20)."""
        return desired_leg_directions(self._geometry, self._camera, X_WE_goal)

    def _set_servo(self, context, start: int, values: np.ndarray) -> None:
        p = context.get_mutable_numeric_parameter(self._servo_index)
        v = p.get_value().copy()
        v[start:start + len(values)] = values
        p.SetFromVector(v)

    def set_goal(self, context, X_WE_goal: Pose) -> None:
        self._set_servo(context, U_D, self.directions_at(X_WE_goal).reshape(18))

    def u_desired_C(self, context) -> np.ndarray:
        return context.get_numeric_parameter(self._servo_index).get_value()[U_D:U_D + 18].reshape(6, 3).copy()

    def set_p_CA_estimate(self, context, p_CA_estimate) -> None:
        self._set_servo(context, P_CA, p_CA_vector(p_CA_estimate))

    def p_CA_estimate(self, context) -> np.ndarray:
        return context.get_numeric_parameter(self._servo_index).get_value()[P_CA:P_CA + 18].reshape(6, 3).copy()

    def set_gain(self, context, gain) -> None:
        self._set_servo(context, GAIN, gain_vector(gain))

    def gain(self, context) -> GainSchedule:
        return gain_schedule(context.get_numeric_parameter(self._servo_index).get_value()[GAIN:GAIN + 5])

    # --- the sample ---
    def _calc_stream(self, context, value):
        value.set_value(NoiseStream(self.noise(context)[1]))

    def edges_to_pixels(self, edges: np.ndarray, visibility: np.ndarray) -> np.ndarray:
        """`leg_edges_pixels` (36) of held `leg_edges` (36) and `leg_visibility` (6): LegCamera.edges_to_pixels."""
        return pixel_lines(self._camera, edges, visibility)

    def _calc_pixels(self, context, output):
        output.SetFromVector(self.edges_to_pixels(context.get_discrete_state(self._edges_index).get_value(),
                                                  context.get_discrete_state(self._visibility_index).get_value()))

    def _draws(self, context, k: int, values=None):
        values = context.get_numeric_parameter(self._servo_index).get_value() if values is None else values
        amplitude = math.radians(values[_NOISE])  # np.deg2rad's product
        return amplitude, (self._stream.Eval(context).draws(k) if amplitude != 0.0 else _NO_DRAWS)

    def _initialize(self, context, discrete):
        """Sample k = 0 (camera and eq. 17) at initialization, as LegCamera; the controller's state stays initial."""
        edges, visibility, directions, validity = (discrete.get_mutable_value(i) for i in self._groups[:4])
        amplitude, (axes, uniforms) = self._draws(context, 0)
        code = measure_edges(self._input.Eval(context), self._constants, amplitude, axes, uniforms, edges, visibility)
        if code != OK:
            raise VisibilityError(_ERRORS[code])
        estimate_directions(edges, visibility, self._constants, directions, validity)
        discrete.get_mutable_value(self._next_index)[0] = 1.0

    def _update(self, context, discrete):
        """The periodic update at k / rate + latency: camera sample k (k >= 1; sample 0 is initialization's), then the
        servo update on it."""
        self._sample(context, discrete, context.get_time() > 0.5 * self.period)

    def _step(self, context, discrete):
        self._sample(context, discrete, True)

    def _sample(self, context, discrete, sample: bool):
        next_k = discrete.get_mutable_value(self._next_index)
        k = int(next_k[0])
        values = context.get_numeric_parameter(self._servo_index).get_value()
        amplitude, (axes, uniforms) = self._draws(context, k, values) if sample else (0.0, _NO_DRAWS)
        code = control_sample(self._input.Eval(context), self._constants, amplitude, axes, uniforms, values, sample,
                              *(discrete.get_mutable_value(i) for i in self._groups))
        if code != OK:
            raise VisibilityError(_ERRORS[code])
        if sample:
            next_k[0] = k + 1.0
