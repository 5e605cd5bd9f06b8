"""The tracker's distorted-image path (models.leg_edge_tracking with a Lens) in the limit of no distortion: a lens
with a negligible k1 (not the identity, so every lens branch runs) measures the pinhole image's edges as the tracker
without a lens does."""
import numpy as np

from legvision.models.leg_edge_tracking import LegEdgeTracking, TrackerSettings
from legvision.models.lens import Lens
from tests.models.test_leg_edge_tracking import LENGTH, angle_deg, draw_legs, moved


def test_a_lens_of_negligible_distortion_measures_as_the_pinhole(cfg):
    settings = TrackerSettings(observed_length=LENGTH)
    lens = Lens(cfg.camera.K, (1e-12, 0.0, 0.0, 0.0, 0.0))
    assert not lens.is_identity
    img, obs = draw_legs(cfg, moved(cfg.geometry.home_pose()))
    results = []
    for tracker in (LegEdgeTracking(cfg.geometry, cfg.camera, settings),
                    LegEdgeTracking(cfg.geometry, cfg.camera, settings, lens=lens)):
        results.append(tracker.track(tracker.start(cfg.geometry.home_pose()), img)[1])
    pinhole, through_lens = results
    assert pinhole.valid.all() and through_lens.valid.all()
    assert np.max(angle_deg(through_lens.edges, obs.edges)) < 0.05
    assert np.max(angle_deg(through_lens.edges, pinhole.edges)) < 0.01
