"""Mechanism calibration recordings (analysis/mechanism_recording.py): the recorded edge points give back the
bar axes they were made from, and a recorded simulation calibrates as the in-memory one did."""
import numpy as np
import pytest

from legvision.analysis.mechanism_experiment import run
from legvision.analysis.mechanism_recording import (
    MechanismRecorder,
    bar_axis,
    calibrate_mechanism_recording,
    edge_points,
)
from legvision.models.camera import CameraModel, look_at
from legvision.models.config import load_config
from legvision.models.lens import Lens
from legvision.models.so3 import unit

CAMERA = CameraModel(1024, 768, 780.0, 775.0, 511.5, 383.5, look_at([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], up_W=(0.0, 1.0, 0.0)))
K = CAMERA.K
LENS = Lens(K, (-0.12, 0.03, 0.0005, -0.0005, 0.0))


def _random_bar(rng):
    u = unit(rng.normal(size=3) * [1.0, 1.0, 0.3])
    M = rng.normal(size=3) * [0.2, 0.2, 0.0] + [0.0, 0.0, 1.5]
    return u, M - (M @ u) * u  # M: the axis point nearest C (u . M = 0), as eq. (2)-(3) return it


@pytest.mark.parametrize("lens", [Lens(K, (0.0,) * 5), LENS])
def test_edge_points_lie_on_the_cylinder_edges_and_give_back_the_axis(lens):
    rng = np.random.default_rng(4)
    radius = 0.012
    for _ in range(20):
        u, M = _random_bar(rng)
        edges = edge_points(CAMERA, lens, u, M, radius)
        # independent check: each ideal point's ray is tangent to the cylinder (distance from the axis = radius
        # at the ray's closest approach), i.e. the point is on an edge of eq. (15)-(16)
        for pts in edges:
            rays = np.c_[lens.undistort(pts), np.ones(len(pts))] @ np.linalg.inv(K).T
            for r in rays:
                n = np.cross(r, u)
                assert abs(abs(M @ n) / np.linalg.norm(n) - radius) < 1e-9
        u2, M2 = bar_axis(K, lens, edges, radius)
        assert np.allclose(u2, u, atol=1e-9) and np.allclose(M2, M, atol=1e-9)
        u3, _ = bar_axis(K, lens, [p[::-1] for p in edges], radius)  # the points' order orients the axis
        assert np.allclose(u3, -u, atol=1e-9)


@pytest.mark.parametrize("mechanism, locations, carrier, weighted", [
    ("i4", 1, "rec.mcap", False), ("i4", 2, "dir", False), ("hexaglide", 2, "rec.db3", False), ("planar", 1, "dir", False),
    ("delta", 1, "rec.mcap", False), ("i4", 1, "dir", True),
])
def test_a_recorded_simulation_calibrates_as_the_in_memory_one(tmp_path, mechanism, locations, carrier, weighted):
    """Round trip: the in-memory calibration, recorded (through a lens), then read back: the same parameters, to the
    least-squares solver's convergence (the recorded bar axes agree to ~1e-13; steps 2-4 then move by ~1e-9); with
    the weighted eq. (4) on both sides too."""
    cfg = load_config(overrides=["recording.distortion=[-0.12,0.03,0.0005,-0.0005,0.0]"])
    path = tmp_path / carrier
    recorder = MechanismRecorder(cfg, path, mechanism)
    in_memory = run(mechanism, np.deg2rad(0.0007), 0, locations, record=recorder, weighted_centres=weighted)
    recorder.finish(in_memory)
    replay = calibrate_mechanism_recording(cfg, mechanism, path, weighted_centres=weighted)
    assert replay["views"] == recorder.count
    assert replay["camera_locations"] == locations
    for name, p in in_memory["parameters"].items():
        assert abs(replay["parameters"][name]["identified"] - p["identified"]) < 1e-7, name
        assert replay["parameters"][name]["a_priori"] == pytest.approx(p["a_priori"], abs=1e-12)
    assert replay["max_difference_from_in_memory"] < 1e-7
    assert replay["max_parameter_error_mm"] == pytest.approx(in_memory["max_parameter_error_mm"], abs=1e-4)
    assert replay["joint_centre_rms_mm"] == pytest.approx(in_memory["joint_centre_rms_mm"], rel=1e-6)
