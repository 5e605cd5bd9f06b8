"""The camera's line measurement: exact leg edges plus the noise model, one function for every path.

The Drake `LegCamera` system and the fast kinematic path of the calibration campaigns both call
`measure_leg_edges`, so the same pose, amplitude and random stream give the same edges.
"""
from __future__ import annotations

import numpy as np

from legvision.models.camera import CameraModel, LegObservation, observe_legs
from legvision.models.hexapod import HexapodGeometry
from legvision.models.noise import perturb_unit_vectors
from legvision.models.pose import Pose


def measure_leg_edges(
    geometry: HexapodGeometry,
    camera: CameraModel,
    X_WE: Pose,
    amplitude_rad: float,
    rng: np.random.Generator | None,
    model_occlusions: bool | None = None,
    min_visible_fraction: float | None = None,
) -> LegObservation:
    """Edges of the six legs at X_WE as measured: eq. (15)-(16) then the noise of Section VI-A.

    Noise is drawn for all 12 edges in leg order (edge 1 then edge 2) whether a leg is visible or
    not, so the random stream does not depend on visibility; the edges of the legs not visible are
    zeros (obs.visible is the mask). rng may be None when amplitude is 0.
    Self-occlusion (models/occlusion.py) as in observe_legs: None takes the camera's setting.
    """
    obs = observe_legs(geometry, camera, X_WE, model_occlusions=model_occlusions,
                       min_visible_fraction=min_visible_fraction)
    if amplitude_rad == 0.0:
        return obs
    noisy = perturb_unit_vectors(obs.edges, amplitude_rad, rng)
    noisy[~obs.visible] = 0.0
    return LegObservation(noisy, obs.visible, obs.u_C, obs.p_CA, obs.visible_fraction)
