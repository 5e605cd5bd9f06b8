"""Random reachable poses for the model tests."""
import numpy as np

from legvision.models.hexapod import leg_lengths, within_stroke
from legvision.models.pose import Pose
from legvision.models.so3 import rotation_from_rotvec


def random_reachable_poses(geometry, rng, n, max_shift=0.04, max_angle_deg=8.0):
    """n poses around mid-stroke whose six legs lie inside the stroke."""
    mid = geometry.home_pose() @ Pose(np.eye(3), [0, 0, 0.07])
    poses = []
    while len(poses) < n:
        w = rng.normal(size=3)
        w *= np.deg2rad(max_angle_deg) * rng.uniform() / np.linalg.norm(w)
        X = Pose(rotation_from_rotvec(w) @ mid.R, mid.p + rng.uniform(-max_shift, max_shift, 3))
        if within_stroke(geometry, leg_lengths(geometry, X)):
            poses.append(X)
    return poses
