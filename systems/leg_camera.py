"""`LegCamera`: the camera's line measurement of the six legs, sampled at the camera rate.

A thin Drake shell over `models.measurement.measure_leg_edges` (eq. 15-16 of the 2006 paper plus
the noise model of Section VI-A), so the Drake path and the kinematic path of the calibration use
the same function and the same random stream. The noise amplitude and the seed are parameters of
the context, the index of the next sample is part of its state and the seed's stream of draws
(models.noise.NoiseStream) a cache entry of it: one built camera serves many runs.
"""
from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, LeafSystem, NumericParameterIndex, ValueProducer

from legvision.models.camera import CameraModel
from legvision.models.errors import ConfigError
from legvision.models.hexapod import HexapodGeometry
from legvision.models.measurement import LegEdgeMeasurement
from legvision.models.noise import NoiseStream


def check_noise(noise_deg: float, seed: int) -> None:
    if not (np.isfinite(noise_deg) and noise_deg >= 0):
        raise ConfigError(f"camera noise must be a non-negative angle in degrees, got {noise_deg}")
    if seed != int(seed) or not 0 <= seed < 2**53:
        raise ConfigError(f"camera seed must be an integer in [0, 2^53), got {seed}")


def pixel_lines(camera: CameraModel, edges: np.ndarray, visibility: np.ndarray) -> np.ndarray:
    """`leg_edges_pixels` (36): the held edges (36) of the visible legs (visibility 6) as pixel lines
    (models.camera.CameraModel.line_to_pixels), zeros elsewhere."""
    edges = np.asarray(edges).reshape(6, 2, 3)
    seen = np.asarray(visibility) > 0.5
    pixels = np.zeros((6, 2, 3))
    if seen.any():
        pixels[seen] = camera.line_to_pixels(edges[seen].reshape(-1, 3)).reshape(-1, 2, 3)
    return pixels.reshape(36)


class LegCamera(LeafSystem):
    """Samples the two edge lines of each leg cylinder (eq. 15-16) at `rate_hz`, with noise.

    Args:
        geometry: the hexapod (attachment points, leg radius).
        camera: intrinsics and pose X_WC (W = base = Drake world).
        noise_deg: default of the `noise` parameter: maximal rotation angle of each edge's unit
            vector (Section VI-A), degrees.
        rate_hz: sampling rate; the measurement is held between samples.
        seed: default of the `noise` parameter's seed of the noise Generator, which is re-seeded at
            each simulator initialization.
        platform_body_index: index of the platform body E in the `body_poses` input.
        phase_s: delay of each periodic sample after k / rate_hz (smaller than a plant step).

    Input `body_poses` (the plant's list of X_WB). Outputs, held between samples: `leg_edges`
    (36: leg i, edge j, 3 components of the normalized h^e in C; zeros where not visible),
    `leg_visibility` (6: 1.0 visible, 0.0 not) and `leg_edges_pixels` (36: the same lines l in
    pixels, (l0, l1) unit, zeros where not visible; computed from the held edges when asked for).
    The first sample is taken at initialization. Context: numeric parameter (noise_deg, seed)
    (`set_noise`); discrete state: the held sample and the index k of the next one; cache: the
    seed's NoiseStream, sample k drawing its k-th block (what the k-th measure_leg_edges call on one
    np.random.default_rng(seed) draws). The samples are discrete updates (a Generator in the
    state would be deep-copied at every sample), the first one (k = 0) at initialization an
    unrestricted update; `CalcForcedDiscreteVariableUpdate` takes one sample now.
    """

    def __init__(self, geometry: HexapodGeometry, camera: CameraModel, noise_deg: float,
                 rate_hz: float, seed: int, platform_body_index, phase_s: float = 1e-5):
        super().__init__()
        check_noise(noise_deg, seed)
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise ConfigError(f"camera rate must be positive, got {rate_hz} Hz")
        self._camera = camera
        self._measurement = LegEdgeMeasurement(geometry, camera)
        self._body = int(platform_body_index)
        self.period = 1.0 / float(rate_hz)
        self._noise_index = self.DeclareNumericParameter(BasicVector([float(noise_deg), float(seed)]))
        self._stream = self.DeclareCacheEntry(
            "noise_stream", ValueProducer(allocate=lambda: AbstractValue.Make(object()), calc=self._calc_stream),
            prerequisites_of_calc={self.numeric_parameter_ticket(NumericParameterIndex(self._noise_index))})
        self._poses_port = self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        self._edges_index = self.DeclareDiscreteState(36)
        self._visibility_index = self.DeclareDiscreteState(6)
        self._next_index = self.DeclareDiscreteState(1)  # k of the next sample (its draws in the stream)
        self.DeclareStateOutputPort("leg_edges", self._edges_index)
        self.DeclareVectorOutputPort("leg_edges_pixels", 36, self._calc_pixels,
                                     prerequisites_of_calc={self.discrete_state_ticket(self._edges_index),
                                                            self.discrete_state_ticket(self._visibility_index)})
        self.DeclareStateOutputPort("leg_visibility", self._visibility_index)
        # The first sample is an unrestricted update: Drake runs those before the discrete initialization updates, so
        # a system latching this camera at initialization (FrameGrabber) sees it.
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)
        self.DeclareForcedDiscreteUpdateEvent(self._sample)
        # Samples at 0 (initialization), then period + phase, 2 period + phase, ... (offset 0 would
        # sample t = 0 twice). The small phase keeps each sample strictly after the plant step of the
        # same tick: k * period and the plant's m * time_step differ by rounding at some ticks (0.14,
        # 0.20 s for 50 Hz and 5 ms), which otherwise made the sample see the state before or after
        # that step depending on the tick.
        if not 0.0 <= phase_s < self.period:
            raise ConfigError(f"camera phase must lie in [0, {self.period}) s, got {phase_s}")
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, self.period + phase_s, self._sample)

    def set_noise(self, context, noise_deg: float, seed: int) -> None:
        """Set this run's noise amplitude (deg) and seed in `context` (this system's own context)."""
        check_noise(noise_deg, seed)
        context.get_mutable_numeric_parameter(self._noise_index).SetFromVector([float(noise_deg), float(seed)])

    def noise(self, context) -> tuple[float, int]:
        """(noise_deg, seed) of `context`."""
        noise_deg, seed = context.get_numeric_parameter(self._noise_index).get_value()
        return float(noise_deg), int(seed)

    def edges_to_pixels(self, edges: np.ndarray, visibility: np.ndarray) -> np.ndarray:
        """`leg_edges_pixels` (36) of held `leg_edges` (36) and `leg_visibility` (6) (`pixel_lines`)."""
        return pixel_lines(self._camera, edges, visibility)

    def _calc_pixels(self, context, output):
        """The held edges as pixel lines, on demand."""
        output.SetFromVector(self.edges_to_pixels(context.get_discrete_state(self._edges_index).get_value(),
                                                  context.get_discrete_state(self._visibility_index).get_value()))

    def _calc_stream(self, context, value):
        value.set_value(NoiseStream(self.noise(context)[1]))

    def _initialize(self, context, state):
        self._measure(context, state.get_mutable_discrete_state(), 0)

    def _sample(self, context, discrete):
        """One measurement at the current platform pose, with the next draws of the stream."""
        self._measure(context, discrete, int(context.get_discrete_state(self._next_index).GetAtIndex(0)))

    def _measure(self, context, discrete, k: int):
        X = self._poses_port.Eval(context)[self._body]
        noise_deg = context.get_numeric_parameter(self._noise_index).GetAtIndex(0)
        amplitude = float(np.deg2rad(noise_deg))
        draws = self._stream.Eval(context).draws(k) if amplitude != 0.0 else None
        edges, visible = self._measurement.measure(X.rotation().matrix(), X.translation(), amplitude, draws)
        discrete.set_value(self._edges_index, edges.reshape(36))
        discrete.set_value(self._visibility_index, visible.astype(float))
        discrete.set_value(self._next_index, [k + 1.0])
