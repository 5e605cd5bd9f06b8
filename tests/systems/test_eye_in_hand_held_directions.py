"""The eye-in-hand controller's held directions: a leg never seen holds the desired direction, a leg seen then lost
holds its last valid measurement (docstring of EyeInHandController)."""
import numpy as np

from legvision.models.so3 import rotation_from_rotvec, unit
from legvision.systems.eye_in_hand_controller import EyeInHandController
from tests.systems.conftest import set_vector_inputs


def test_unseen_legs_hold_the_desired_direction_then_their_last_valid_one(cfg):
    rng = np.random.default_rng(8)
    u_d = unit(rng.normal(size=(6, 3)))
    R_EC = rotation_from_rotvec([0.1, 0.2, -0.3])
    ctrl = EyeInHandController(cfg.geometry.p_EB, R_EC, u_d)
    context = ctrl.CreateDefaultContext()

    def update(u_C, validity):
        set_vector_inputs(ctrl, context, leg_directions=u_C.reshape(-1), leg_validity=validity, leg_lengths=np.full(6, 0.4))
        context.SetDiscreteState(ctrl.EvalUniquePeriodicDiscreteUpdate(context))
        return ctrl.GetOutputPort("held_leg_directions").Eval(context).reshape(6, 3)

    first = unit(rng.normal(size=(6, 3)))
    held = update(first, [0, 1, 1, 1, 1, 1])
    np.testing.assert_allclose(held[0], u_d[0], atol=1e-15)  # never seen: the desired direction
    np.testing.assert_allclose(held[1:], first[1:] @ R_EC.T, atol=1e-15)  # seen: the measurement, in E
    second = unit(rng.normal(size=(6, 3)))
    held = update(second, [1, 0, 1, 1, 1, 1])
    np.testing.assert_allclose(held[0], second[0] @ R_EC.T, atol=1e-15)
    np.testing.assert_allclose(held[1], first[1] @ R_EC.T, atol=1e-15)  # lost: its last valid direction
