"""`PlatformLegCamera`: the legs seen by a camera welded to the platform (2006 paper, eq. 6-9).

The same measurement as `LegCamera` (models.measurement.measure_leg_edges: eq. 15-16 and the noise
of Section VI-A), from the camera pose X_WC' = X_WE X_EC' of each sample. The noise of sample k is
drawn from Generator([seed, k]) with k held in the context, so runs repeat and contexts are independent.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from legvision.models.camera import CameraModel
from legvision.models.errors import ConfigError
from legvision.models.hexapod import HexapodGeometry
from legvision.models.measurement import measure_leg_edges
from legvision.models.pose import Pose


class PlatformLegCamera(LeafSystem):
    """Samples the leg edges (in the platform camera's frame C') at `rate_hz`.

    Args:
        geometry: the hexapod; camera: intrinsics of the platform camera (its X_WC is replaced each sample);
        X_EC: the camera's pose on the platform; noise_deg, rate_hz, seed: as `LegCamera`;
        platform_body_index: index of the platform in `body_poses`; phase_s: sample delay after k / rate_hz.

    Input `body_poses`. Outputs (held): `leg_edges` (36, zeros where not visible), `leg_visibility` (6).
    """

    def __init__(self, geometry: HexapodGeometry, camera: CameraModel, X_EC: Pose, noise_deg: float, rate_hz: float,
                 seed: int, platform_body_index, phase_s: float = 1e-5):
        super().__init__()
        if not (np.isfinite(noise_deg) and noise_deg >= 0):
            raise ConfigError(f"camera noise must be a non-negative angle in degrees, got {noise_deg}")
        self._geometry, self._camera, self._X_EC = geometry, camera, X_EC
        self._amplitude = float(np.deg2rad(noise_deg))
        self._seed = int(seed)
        self._body = int(platform_body_index)
        self.period = 1.0 / float(rate_hz)
        self._poses_port = self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        self._edges_index = self.DeclareDiscreteState(36)
        self._visibility_index = self.DeclareDiscreteState(6)
        self._count_index = self.DeclareDiscreteState(1)
        self.DeclareStateOutputPort("leg_edges", self._edges_index)
        self.DeclareStateOutputPort("leg_visibility", self._visibility_index)
        self.DeclareInitializationDiscreteUpdateEvent(self._sample)
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, self.period + phase_s, self._sample)

    def camera_at(self, X_WE: Pose) -> CameraModel:
        """The platform camera posed for the platform pose X_WE."""
        return dataclasses.replace(self._camera, X_WC=X_WE @ self._X_EC)

    def _sample(self, context, discrete_state):
        k = int(context.get_discrete_state(self._count_index).get_value()[0])
        X = Pose.from_drake(self._poses_port.Eval(context)[self._body])
        rng = np.random.default_rng([self._seed, k])
        obs = measure_leg_edges(self._geometry, self.camera_at(X), X, self._amplitude, rng, model_occlusions=False)
        edges = np.where(obs.visible[:, None, None], obs.edges, 0.0)
        discrete_state.set_value(self._edges_index, edges.reshape(36))
        discrete_state.set_value(self._visibility_index, obs.visible.astype(float))
        discrete_state.set_value(self._count_index, [k + 1.0])
