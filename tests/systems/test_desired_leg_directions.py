import numpy as np

from legvision.models.camera import observe_legs
from legvision.models.lines import direction_from_edges
from legvision.systems.desired_leg_directions import DesiredLegDirections


def test_output_is_what_the_camera_sees_at_the_goal(cfg):
    goal = cfg.goal_pose()
    source = DesiredLegDirections(cfg.geometry, cfg.camera, goal)
    assert source.num_input_ports() == 0
    port = source.GetOutputPort("desired_leg_directions")
    assert port.size() == 18
    u_d = port.Eval(source.CreateDefaultContext()).reshape(6, 3)
    obs = observe_legs(cfg.geometry, cfg.camera, goal)
    seen = direction_from_edges(obs.edges[:, 0], obs.edges[:, 1], obs.u_C)  # eq. (17) from the goal image
    np.testing.assert_allclose(u_d, seen, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(u_d, axis=1), 1.0)
    # Legs point upwards in the base frame (from A_i to B_i).
    assert np.all(cfg.camera.X_WC.rotate(u_d)[:, 2] > 0)
