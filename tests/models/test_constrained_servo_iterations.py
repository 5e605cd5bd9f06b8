"""Both QP solvers report how many iterations they took (docs/constrained_servo.md compares them)."""
import numpy as np
import pytest

from legvision.models.constrained_servo import ConstrainedServoLaw
from tests.models.helpers import random_reachable_poses
from tests.models.test_constrained_servo import problem, wide_limits


@pytest.mark.parametrize("solver", ["osqp", "clarabel"])
def test_each_solver_reports_its_iterations(cfg, solver):
    X, goal = random_reachable_poses(cfg.geometry, np.random.default_rng(3), 2)
    (N_T, r, D), q = problem(cfg, X, goal)
    sol = ConstrainedServoLaw(solver, warm_start=False).solve(N_T, r, D, q, wide_limits(cfg))
    assert isinstance(sol.iterations, int) and 0 < sol.iterations < 1000
