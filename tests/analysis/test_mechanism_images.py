"""The I4 from rendered images (2005 paper, Section V-D): VTK bars through a lens, tracked, calibrated.

The exact lines (eq. 15-16 of the 2006 paper) score the tracker; the calibration itself never sees them.
"""
import numpy as np
import pytest

pytest.importorskip("pydrake")

from legvision.analysis.mechanism_experiment import I4Plate, i4_cameras, run_i4  # noqa: E402
from legvision.diagrams.mechanism_scene import BarScene  # noqa: E402
from legvision.models.lens import Lens  # noqa: E402
from legvision.models.mechanism_bar_tracking import BarEdgeTracking  # noqa: E402
from legvision.models.mechanism_i4 import TABLE_II_IDENTIFIED, i4_mechanism  # noqa: E402
from legvision.models.mechanism_measurement import measure_bar_edges  # noqa: E402
from legvision.models.recording import Intrinsics  # noqa: E402

LENS = (-0.12, 0.03, 0.0005, -0.0005, 0.0)


def angle_deg(a, b):
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)))


def nominal_bars_C(cam):
    mech, plate = i4_mechanism(TABLE_II_IDENTIFIED), I4Plate(TABLE_II_IDENTIFIED)
    p_BB = plate.points(plate.nominal + [0.05, -0.03, 0.02, 0.01])
    start, end = mech.bars(mech.actuator_positions(p_BB), p_BB)
    return start.reshape(-1, 3), end.reshape(-1, 3), mech.bar_radius


def test_bars_tracked_through_a_distorted_lens_match_the_exact_lines():
    cam = i4_cameras(1, TABLE_II_IDENTIFIED.H)[0]
    start, end, radius = nominal_bars_C(cam)
    lens = Lens(cam.K, LENS)
    rgba = BarScene(cam, lens, radius).render(start, end)
    s_C, e_C = cam.X_CW.apply(start), cam.X_CW.apply(end)
    exact = measure_bar_edges(cam, s_C, e_C, radius, 0.0, None)
    edges, valid = BarEdgeTracking(cam, radius, lens=lens).measure(rgba, s_C, e_C)
    assert valid.all()
    err = angle_deg(edges, exact)
    assert np.median(err) < 0.01
    # The same image read as a pinhole one: the edges are bent by the lens (planted bug: lens ignored).
    pinhole, ok = BarEdgeTracking(cam, radius).measure(rgba, s_C, e_C)
    assert np.median(angle_deg(pinhole[ok], exact[ok])) > 5 * np.median(err)


def test_rendered_i4_calibrates_from_its_images_on_a_reduced_pose_set():
    cam = i4_cameras(1, TABLE_II_IDENTIFIED.H)[0]
    # A calibrated K off by the checkerboard calibration's error (0.2 px, docs/calibrate_mechanism.md); a pinhole lens
    # keeps the test to 12 renders (N_I = 2, four poses).
    K = cam.K + np.array([[0.2, 0.0, -0.1], [0.0, 0.2, 0.1], [0.0, 0.0, 0.0]])
    res = run_i4(0.0, 2, images_per_locked_actuator=2, pose_set_size=4, camera="rendered", distortion=(0.0,) * 5,
                 intrinsics=Intrinsics(cam.width, cam.height, K))
    assert res["camera"] == "rendered"
    assert res["intrinsics_error_px"]["fx"] == pytest.approx(0.2)
    assert 0.0 < res["bar_edge_error_deg_mean"] < 0.02
    # The joint centres carry the image errors (not zero; millimetres), and the identified model predicts the
    # displacements far better than the a-priori one (Section V-E).
    assert 0.05 < res["joint_centre_rms_mm"] < 20.0
    assert res["displacement_gap_std_mm_after"] < 0.25 * res["displacement_gap_std_mm_before"]
    assert res["displacement_gap_std_mm_after"] < res["displacement_gap_std_mm_before"]
