"""The I4 mechanism of Section V (2005 paper): seven parameters, two-part travelling plate, parallelogram legs.

Interpretation of the geometry the paper leaves implicit (kept consistent with eq. 23-25):
- Base frame {B}: origin A_1^0, x_B along the four parallel actuators, A_1, A_2 on the line
  y = 0 and A_3, A_4 on the line y = 2H of the plane z = 0 (eq. 23 and Section V-C 2):
  A_j = (q_j + q0_j, 0 | 2H, 0) with q0_1 = 0. z_B = x_B x y_B points towards the plate.
- Travelling plate: part I carries B_1, B_2, part II carries B_3, B_4; both only translate
  (identical parallelograms) and slide relative to each other along x_B by delta. With E the
  plate centre (X, Y, Z): B_1,2 = E + (-+S - delta/2, -S', 0), B_3,4 = E + (-+S + delta/2, +S', 0).
  So ||B_1B_2|| = ||B_3B_4|| = 2S (Section V-C 4) and B_1B_3 . y_B = 2S' for every pose; with
  B_j = A_j + L u_j (eq. 12) this is eq. (25) read as the residual
  -L u_1.y_B + 2(H - S') + L u_3.y_B = 0 (the printed left-hand side is an OCR slip).
- End-effector: a pinion meshing with racks on both parts, so its revolute axis stays midway:
  the end-effector origin is E and its rotation is Theta = delta / (2 rho), rho the pinion radius.
- Legs: parallelograms whose small sides (length 2b) stay along x_B; the equivalent link joins
  their centres A_j and B_j (Section III-B), the camera sees the two bars A_j +- b x_B -> B_j +- b x_B.
- Branches: A_1, A_3 lie behind their B along x_B, A_2, A_4 ahead (the legs of each actuator
  line lean outwards, which makes X and delta stiff).
"""
from __future__ import annotations

from dataclasses import astuple, dataclass

import numpy as np

from legvision.models.errors import KinematicsError
from legvision.models.mechanism import Mechanism

PARAMETER_NAMES = ("H", "q02", "q03", "q04", "S", "S_prime", "L")


@dataclass(frozen=True)
class I4Parameters:
    """The seven kinematic parameters of Section V-B 3 (metres)."""

    H: float
    q02: float
    q03: float
    q04: float
    S: float
    S_prime: float
    L: float

    def as_array(self) -> np.ndarray:
        return np.array(astuple(self), dtype=float)


# Table II of the 2005 paper (the first, unlabelled column is L).
TABLE_II_A_PRIORI = I4Parameters(H=0.5000, q02=1.5705, q03=1.2190, q04=2.8700, S=0.1536, S_prime=0.1536, L=1.0010)
TABLE_II_IDENTIFIED = I4Parameters(H=0.4985, q02=1.5675, q03=1.2190, q04=2.7867, S=0.1598, S_prime=0.1602, L=1.0213)

BAR_HALF_SPACING = 0.05   # b: half the small side of a parallelogram (m), not a calibrated parameter
BAR_RADIUS = 0.010        # radius of a parallelogram bar (m)
BRANCH = np.array([-1.0, 1.0, -1.0, 1.0])


def i4_mechanism(p: I4Parameters) -> Mechanism:
    """The four legs of the I4 as a general Mechanism (eq. 23): parallel actuators along x_B."""
    p_BA0 = np.array([[0.0, 0.0, 0.0], [p.q02, 0.0, 0.0], [p.q03, 2 * p.H, 0.0], [p.q04, 2 * p.H, 0.0]])
    offsets = np.array([[BAR_HALF_SPACING, 0.0, 0.0], [-BAR_HALF_SPACING, 0.0, 0.0]])
    return Mechanism(
        name="i4",
        p_BA0=p_BA0,
        w_B=np.tile([1.0, 0.0, 0.0], (4, 1)),
        lengths=np.full(4, p.L),
        branch=BRANCH,
        bar_offsets_B=np.broadcast_to(offsets, (4, 2, 3)),
        bar_radius=BAR_RADIUS,
    )


def i4_plate_points(p: I4Parameters, x: np.ndarray) -> np.ndarray:
    """B_j (4, 3) in {B} for the plate configuration x = (X, Y, Z, delta) (module docstring)."""
    X, Y, Z, delta = np.asarray(x, dtype=float)
    return np.array([
        [X - p.S - delta / 2, Y - p.S_prime, Z],
        [X + p.S - delta / 2, Y - p.S_prime, Z],
        [X - p.S + delta / 2, Y + p.S_prime, Z],
        [X + p.S + delta / 2, Y + p.S_prime, Z],
    ])


def i4_inverse_kinematics(p: I4Parameters, x: np.ndarray) -> np.ndarray:
    """Encoders q (4,) for the plate configuration x = (X, Y, Z, delta)."""
    return i4_mechanism(p).actuator_positions(i4_plate_points(p, x))


def i4_forward_kinematics(p: I4Parameters, q: np.ndarray, x0: np.ndarray, tol: float = 1e-12, max_iter: int = 50) -> np.ndarray:
    """Direct kinematic model: the configuration x with i4_inverse_kinematics(p, x) = q, by Newton from x0.

    Raises KinematicsError when Newton does not converge (singular or unreachable).
    """
    q = np.asarray(q, dtype=float)
    x = np.array(x0, dtype=float)
    for _ in range(max_iter):
        r = i4_inverse_kinematics(p, x) - q
        if np.max(np.abs(r)) < tol:
            return x
        J = np.empty((4, 4))
        for i in range(4):
            dx = np.zeros(4)
            dx[i] = 1e-7
            J[:, i] = (i4_inverse_kinematics(p, x + dx) - i4_inverse_kinematics(p, x - dx)) / 2e-7
        x = x - np.linalg.solve(J, r)
    raise KinematicsError(f"I4 direct kinematics did not converge (residual {np.max(np.abs(r)):.2e} m)")
