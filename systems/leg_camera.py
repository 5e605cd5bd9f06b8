"""`LegCamera`: the camera's line measurement of the six legs, sampled at the camera rate.

A thin Drake shell over `models.measurement.measure_leg_edges` (eq. 15-16 of the 2006 paper plus
the noise model of Section VI-A), so the Drake path and the kinematic path of the calibration use
the same function and the same random stream.
"""
from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from legvision.models.camera import CameraModel
from legvision.models.errors import ConfigError
from legvision.models.hexapod import HexapodGeometry
from legvision.models.measurement import measure_leg_edges
from legvision.models.pose import Pose


class LegCamera(LeafSystem):
    """Samples the two edge lines of each leg cylinder (eq. 15-16) at `rate_hz`, with noise.

    Args:
        geometry: the hexapod (attachment points, leg radius).
        camera: intrinsics and pose X_WC (W = base = Drake world).
        noise_deg: maximal rotation angle of each edge's unit vector (Section VI-A), degrees.
        rate_hz: sampling rate; the measurement is held between samples.
        seed: seed of the noise Generator, reset at each simulator initialization.
        platform_body_index: index of the platform body E in the `body_poses` input.
        phase_s: delay of each periodic sample after k / rate_hz (smaller than a plant step).

    Input `body_poses` (the plant's list of X_WB). Outputs, held between samples: `leg_edges`
    (36: leg i, edge j, 3 components of the normalized h^e in C; zeros where not visible),
    `leg_visibility` (6: 1.0 visible, 0.0 not) and `leg_edges_pixels` (36: the same lines l in
    pixels, (l0, l1) unit; computed from the held edges when asked for). The first sample is
    taken at initialization.
    """

    def __init__(self, geometry: HexapodGeometry, camera: CameraModel, noise_deg: float,
                 rate_hz: float, seed: int, platform_body_index, phase_s: float = 1e-5):
        super().__init__()
        if not (np.isfinite(noise_deg) and noise_deg >= 0):
            raise ConfigError(f"camera noise must be a non-negative angle in degrees, got {noise_deg}")
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise ConfigError(f"camera rate must be positive, got {rate_hz} Hz")
        self._geometry = geometry
        self._camera = camera
        self._amplitude = float(np.deg2rad(noise_deg))
        self._seed = int(seed)
        self._rng = np.random.default_rng(self._seed)
        self._body = int(platform_body_index)
        self.period = 1.0 / float(rate_hz)
        self._poses_port = self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        self._edges_index = self.DeclareDiscreteState(36)
        self._visibility_index = self.DeclareDiscreteState(6)
        self.DeclareStateOutputPort("leg_edges", self._edges_index)
        self.DeclareVectorOutputPort("leg_edges_pixels", 36, self._calc_pixels,
                                     prerequisites_of_calc={self.discrete_state_ticket(self._edges_index)})
        self.DeclareStateOutputPort("leg_visibility", self._visibility_index)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        # Samples at 0 (initialization), then period + phase, 2 period + phase, ... (offset 0 would
        # sample t = 0 twice). The small phase keeps each sample strictly after the plant step of the
        # same tick: k * period and the plant's m * time_step differ by rounding at some ticks (0.14,
        # 0.20 s for 50 Hz and 5 ms), which otherwise made the sample see the state before or after
        # that step depending on the tick.
        if not 0.0 <= phase_s < self.period:
            raise ConfigError(f"camera phase must lie in [0, {self.period}) s, got {phase_s}")
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, self.period + phase_s, self._sample)

    def measure(self, X_WE: Pose) -> tuple[np.ndarray, np.ndarray]:
        """(edges (6,2,3), visible (6,)) at X_WE, one draw of the noise; zeros where not visible."""
        obs = measure_leg_edges(self._geometry, self._camera, X_WE, self._amplitude, self._rng)
        return np.where(obs.visible[:, None, None], obs.edges, 0.0), obs.visible

    def _calc_pixels(self, context, output):
        """The held edges as pixel lines (models.camera.CameraModel.line_to_pixels), on demand."""
        edges = context.get_discrete_state(self._edges_index).get_value().reshape(12, 3)
        seen = np.any(edges != 0.0, axis=1)
        pixels = np.zeros((12, 3))
        if seen.any():
            pixels[seen] = self._camera.line_to_pixels(edges[seen])
        output.SetFromVector(pixels.reshape(36))

    def _initialize(self, context, discrete_state):
        self._rng = np.random.default_rng(self._seed)
        return self._sample(context, discrete_state)

    def _sample(self, context, discrete_state):
        X = self._poses_port.Eval(context)[self._body]
        edges, visible = self.measure(Pose(X.rotation().matrix(), X.translation()))
        discrete_state.set_value(self._edges_index, edges.reshape(36))
        discrete_state.set_value(self._visibility_index, visible.astype(float))
