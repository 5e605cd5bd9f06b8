"""The LegEdgeTracker system: its memory lives in the context, so contexts of one system are independent runs."""
import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.sensors import ImageRgba8U

from legvision.models.leg_edge_tracking import LegEdgeTracking, TrackerSettings
from legvision.systems.leg_edge_tracker import LegEdgeTracker
from tests.models.test_leg_edge_tracking import LENGTH, draw_legs, moved


def rgba_image(rgb):
    image = ImageRgba8U(rgb.shape[1], rgb.shape[0])
    image.mutable_data[:, :, :3] = rgb
    image.mutable_data[:, :, 3] = 255
    return image


def test_two_contexts_track_independently_like_the_algorithm_alone(cfg):
    g, cam = cfg.geometry, cfg.camera
    settings = TrackerSettings(observed_length=LENGTH)
    tracker = LegEdgeTracker(g, cam, settings, rate_hz=10.0, start_pose=g.home_pose())
    starts = [g.home_pose(), moved(g.home_pose(), dz=0.01, angle_deg_=1.0)]
    frames = [[moved(X, dz=0.003 * k, angle_deg_=0.3 * k) for k in range(1, 4)] for X in starts]
    simulators, contexts = [], []
    for X in starts:
        context = tracker.CreateDefaultContext()
        tracker.initialize(context, X)
        tracker.get_input_port(0).FixValue(context, rgba_image(draw_legs(cfg, X)[0]))
        simulators.append(Simulator(tracker, context))
        contexts.append(context)
    np.testing.assert_array_equal(tracker.memory(contexts[0]).last, LegEdgeTracking(g, cam, settings).start(starts[0]).last)
    held = [[], []]
    for k in range(3):  # frames at 0, 0.1, 0.2 s, the two contexts in turn
        for r in range(2):
            tracker.get_input_port(0).FixValue(contexts[r], rgba_image(draw_legs(cfg, frames[r][k])[0]))
            simulators[r].AdvanceTo(0.1 * k + 0.05)
            held[r].append(tracker.GetOutputPort("leg_edges").Eval(contexts[r]).copy())
    tracking = LegEdgeTracking(g, cam, settings)
    for r in range(2):
        memory = tracking.start(starts[r])
        for k in range(3):
            memory, result = tracking.track(memory, draw_legs(cfg, frames[r][k])[0])
            np.testing.assert_array_equal(held[r][k], result.edges.reshape(36))
        assert tracker.memory(contexts[r]).frames == 3
        np.testing.assert_array_equal(tracker.memory(contexts[r]).last, memory.last)
    assert not np.allclose(held[0][-1], held[1][-1])
