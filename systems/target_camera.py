"""`TargetCamera`: the fixed camera's image of the target points on the platform (models/target.py).

Noise on each point's bearing with the Section VI-A model; sample k draws from Generator([seed, k]),
k held in the context.
"""
from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from legvision.models.camera import CameraModel
from legvision.models.errors import ConfigError
from legvision.models.pose import Pose
from legvision.models.target import observe_target


class TargetCamera(LeafSystem):
    """Samples the pixels of the n target points p_ET at `rate_hz`.

    Input `body_poses`. Outputs (held): `target_pixels` (2n: col, row of each point; zeros where not
    visible) and `target_visibility` (n: 1.0 visible).
    """

    def __init__(self, camera: CameraModel, p_ET: np.ndarray, noise_deg: float, rate_hz: float, seed: int,
                 platform_body_index, phase_s: float = 1e-5):
        super().__init__()
        if not (np.isfinite(noise_deg) and noise_deg >= 0):
            raise ConfigError(f"camera noise must be a non-negative angle in degrees, got {noise_deg}")
        self._camera = camera
        self._p_ET = np.asarray(p_ET, dtype=float).reshape(-1, 3)
        n = len(self._p_ET)
        self._amplitude = float(np.deg2rad(noise_deg))
        self._seed = int(seed)
        self._body = int(platform_body_index)
        self.period = 1.0 / float(rate_hz)
        self._poses_port = self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        self._pixels_index = self.DeclareDiscreteState(2 * n)
        self._visibility_index = self.DeclareDiscreteState(n)
        self._count_index = self.DeclareDiscreteState(1)
        self.DeclareStateOutputPort("target_pixels", self._pixels_index)
        self.DeclareStateOutputPort("target_visibility", self._visibility_index)
        self.DeclareInitializationDiscreteUpdateEvent(self._sample)
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, self.period + phase_s, self._sample)

    def _sample(self, context, discrete_state):
        k = int(context.get_discrete_state(self._count_index).get_value()[0])
        X = Pose.from_drake(self._poses_port.Eval(context)[self._body])
        pixels, visible = observe_target(self._camera, X, self._p_ET, self._amplitude, np.random.default_rng([self._seed, k]))
        discrete_state.set_value(self._pixels_index, np.where(visible[:, None], pixels, 0.0).reshape(-1))
        discrete_state.set_value(self._visibility_index, visible.astype(float))
        discrete_state.set_value(self._count_index, [k + 1.0])
