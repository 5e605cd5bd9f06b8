"""Bounds of the workspace tools (analysis.stability, analysis.singularity): a flat box and one sample or one grid
value per axis are accepted, less refused; the robustness radius is where the worst margin stops being positive
(P > 0 needs a margin > 0: a margin of exactly 0 fails), its edge cases r = 0 and radius_max, on known margin curves."""
import numpy as np
import pytest

from legvision.analysis import singularity as sg
from legvision.analysis import stability as st
from legvision.models.errors import ConfigError


def test_a_box_may_be_flat_but_not_inverted():
    flat = st.WorkspaceBox([0, 0, 0.35, 0, 0, 0], [0, 0, 0.35, 0, 0, 0])
    assert np.array_equal(flat.low, flat.high)
    with pytest.raises(ConfigError, match="a lower bound exceeds its upper bound"):
        st.WorkspaceBox([0, 0, 0.35, 0, 0, 0], [0, 0, 0.35, 0, 0, -2.0 ** -30])


def test_one_grid_value_per_axis_is_the_box_corner_and_zero_is_refused():
    box = st.WorkspaceBox([-0.1, -0.1, 0.3, -0.2, -0.2, -0.2], [0.1, 0.1, 0.4, 0.2, 0.2, 0.2])
    R, p, axes = sg.pose_grid(box, 1)
    assert R.shape == (1, 3, 3) and p.shape == (1, 3) and [len(a) for a in axes] == [1] * 6
    np.testing.assert_array_equal(np.concatenate(axes), box.low)
    R, p, axes = sg.pose_grid(box, 2)  # two values: both ends of every axis, 2^6 poses
    assert len(p) == 64 and all(a[0] == lo and a[-1] == hi for a, lo, hi in zip(axes, box.low, box.high))
    for resolution in (0, -1):
        with pytest.raises(ConfigError, match="resolution must be a positive integer"):
            sg.pose_grid(box, resolution)


def test_one_workspace_sample_is_accepted_and_zero_refused(cfg):
    g = cfg.geometry
    R, p = st.sample_reachable_poses(g, st.default_box(g), 1, np.random.default_rng(0))
    assert R.shape == (1, 3, 3) and p.shape == (1, 3)
    with pytest.raises(ConfigError, match="must be at least 1, got 0"):
        st.sample_reachable_poses(g, st.default_box(g), 0, np.random.default_rng(0))


def _radius_for(monkeypatch, margin, **kwargs):
    """robustness_radius on a made-up worst margin m(r) (the same for both conditions)."""
    monkeypatch.setattr(st, "worst_margin_for_error", lambda *args: {"35": margin(args[5]), "36": margin(args[5])})
    return st.robustness_radius(None, None, None, None, None, **kwargs)


def test_the_radius_is_where_the_margin_stops_being_positive(monkeypatch):
    radii = np.linspace(0.0, 0.2, 21)
    root = radii[5]  # the margin is exactly 0 on a grid point: that radius already fails
    r, grid, curve = _radius_for(monkeypatch, lambda x: root - x, tolerance=1e-6)
    np.testing.assert_array_equal(grid, radii)
    assert root - 1e-6 <= r < root and root - r > 0
    # A root inside a cell: bisected to the tolerance, from below.
    r, _, _ = _radius_for(monkeypatch, lambda x: 0.0731 - x, tolerance=1e-6)
    assert 0.0731 - 1e-6 <= r < 0.0731


def test_the_radius_is_zero_when_the_conditions_fail_without_error_and_the_maximum_when_never(monkeypatch):
    assert _radius_for(monkeypatch, lambda x: -1.0)[0] == 0.0
    assert _radius_for(monkeypatch, lambda x: 0.0)[0] == 0.0  # a margin of 0: x^T P x > 0 fails
    assert _radius_for(monkeypatch, lambda x: 1.0 + x, radius_max=0.15)[0] == 0.15
