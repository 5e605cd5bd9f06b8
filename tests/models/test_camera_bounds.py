"""Image bounds: pixel centres run from 0 to width - 1 (resp. height - 1); a margin moves both ends inward."""
import numpy as np
import pytest


@pytest.mark.parametrize("margin", [0.0, 3.0])
def test_in_image_includes_its_edges_and_nothing_beyond(cfg, margin):
    cam = cfg.camera
    w, h, eps = cam.width - 1.0, cam.height - 1.0, 1e-6
    inside = np.array([[margin, margin], [w - margin, h - margin], [margin, h - margin], [w - margin, margin],
                       [w / 2, h / 2]])
    assert cam.in_image(inside, margin).all()
    outside = np.array([[margin - eps, h / 2], [w - margin + eps, h / 2], [w / 2, margin - eps],
                        [w / 2, h - margin + eps], [np.nan, h / 2], [w / 2, np.nan]])
    assert not cam.in_image(outside, margin).any()
