"""servo_twist (eq. 31) refuses N^T whose sigma_min / sigma_max is *below* rcond: at exactly rcond it is accepted and
gives -lambda N^-1 E; fewer than six rows are refused (diagonal matrices: their singular values are exact)."""
import numpy as np
import pytest

from legvision.models.errors import KinematicsError
from legvision.models.vision_kinematics import servo_twist


def test_the_rank_test_is_strict_at_rcond():
    rcond = 2.0 ** -10
    N_T = np.diag([1.0, 1.0, 0.5, 1.0, 1.0, rcond])  # sigma_min / sigma_max = rcond exactly
    E = np.arange(1.0, 7.0)
    np.testing.assert_allclose(servo_twist(N_T, E, 2.0, rcond), -2.0 * np.linalg.solve(N_T, E), rtol=1e-12)
    with pytest.raises(KinematicsError, match="rank < 6"):
        servo_twist(N_T, E, 2.0, 2.0 * rcond)
    with pytest.raises(KinematicsError, match="rank < 6"):
        servo_twist(np.eye(6)[:5], E[:5], 2.0)
