"""The edge tracker's robust line fit on images with outliers and noise of known size, against the exact edges
(eq. 15-16): dark dots a few pixels beside an edge, and Gaussian pixel noise. A plain least-squares fit (no
Tukey weights, or an unweighted centroid) is pulled off the edge by them."""
import numpy as np
import pytest

from legvision.models.camera import observe_legs

pytest.importorskip("pydrake")

from legvision.diagrams.posed_legs_scene import PosedLegsScene  # noqa: E402
from legvision.models.leg_edge_tracking import LegEdgeTracking, TrackerSettings  # noqa: E402


def angle_deg(a, b):
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)))


@pytest.fixture(scope="module")
def frame(cfg):
    scene = PosedLegsScene(cfg)
    X = cfg.goal_pose()
    rgba = scene.render(X)
    return scene, X, np.array(rgba, copy=True)


def track(cfg, scene, X, image):
    tracking = LegEdgeTracking(cfg.geometry, cfg.camera, TrackerSettings(observed_length=scene.observed_length))
    return tracking.track(tracking.start(X), image)[1]


def dots_beside_edge(cfg, X, leg: int, side: int, offset_px: float, n: int = 12) -> np.ndarray:
    """n pixel positions offset_px beside edge `side` of `leg` (outside the tube), spread along its middle."""
    obs = observe_legs(cfg.geometry, cfg.camera, X)
    l = cfg.camera.line_to_pixels(obs.edges[leg, side])
    a = cfg.camera.project(obs.p_CA[leg] + 0.25 * obs.u_C[leg] * 0.4)
    b = cfg.camera.project(obs.p_CA[leg] + 0.75 * obs.u_C[leg] * 0.4)
    axis_side = np.sign(l[:2] @ a + l[2])  # the tube lies on this side of its edge line
    points = []
    for t in np.linspace(0.0, 1.0, n):
        p = a + t * (b - a)
        foot = p - (l[:2] @ p + l[2]) * l[:2]
        points.append(foot - axis_side * offset_px * l[:2])
    return np.array(points)


@pytest.mark.parametrize("leg, side", [(2, 0), (0, 1)])
def test_dark_dots_beside_an_edge_do_not_move_it(cfg, frame, leg, side):
    scene, X, image = frame
    exact = observe_legs(cfg.geometry, cfg.camera, X).edges
    dotted = image.copy()
    for c, r in np.round(dots_beside_edge(cfg, X, leg, side, offset_px=6.0)).astype(int):
        dotted[r - 1:r + 2, c - 1:c + 2, :3] = 0  # 3x3 black dots, 6 px outside the edge, inside the search band
    res = track(cfg, scene, X, dotted)
    assert res.valid[leg]
    # Measured 0.006 deg with the dots (as without them); a plain least-squares fit: 0.17-0.25 deg. 3x margin.
    assert angle_deg(res.edges[leg, side], exact[leg, side]) < 0.02


def test_pixel_noise_keeps_the_edges_within_a_twentieth_of_a_degree(cfg, frame):
    scene, X, image = frame
    exact = observe_legs(cfg.geometry, cfg.camera, X).edges
    noisy = image.astype(float)
    noisy[..., :3] += np.random.default_rng(0).normal(scale=25.0, size=noisy[..., :3].shape)
    res = track(cfg, scene, X, np.clip(noisy, 0, 255).astype(np.uint8))
    errors = np.concatenate([angle_deg(res.edges[i], exact[i]) for i in range(6) if res.valid[i]])
    assert len(errors) >= 8
    # Measured mean 0.023 deg (max 0.047) at sigma = 25 grey levels with the robust fit; 2x margin.
    assert errors.mean() < 0.045


def test_an_image_of_the_wrong_size_is_refused_by_name(cfg, frame):
    """The tracker accepts the full image or its requested region of interest, nothing else."""
    from pydrake.common.value import Value
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantValueSource
    from pydrake.systems.sensors import ImageRgba8U

    from legvision.systems.leg_edge_tracker import LegEdgeTracker

    scene, X, _ = frame
    builder = DiagramBuilder()
    tracker = builder.AddSystem(LegEdgeTracker(cfg.geometry, cfg.camera, TrackerSettings(observed_length=scene.observed_length),
                                               15.0, X))
    source = builder.AddSystem(ConstantValueSource(Value(ImageRgba8U(cfg.camera.width // 2, 7))))
    builder.Connect(source.get_output_port(), tracker.get_input_port(0))
    simulator = Simulator(builder.Build())
    with pytest.raises(Exception, match=r"512x7 image is neither the full image nor the requested region"):
        simulator.AdvanceTo(0.1)
