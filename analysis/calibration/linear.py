"""The linear calibration of the ^cA_i: eq. (37)-(39) of the 2006 paper, per leg, h^e . A_i = -R stacked over the configurations."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from legvision.models.calibration_problem import check_leg_observability
from legvision.models.errors import CalibrationError


@dataclass
class CalibrationEstimate:
    """^cA_i (6, 3) with covariance (6, 3, 3) and whatever else the method identifies."""

    method: str
    p_CA: np.ndarray
    p_CA_cov: np.ndarray
    extra: dict = field(default_factory=dict)

    @property
    def p_CA_std(self) -> np.ndarray:
        return np.sqrt(np.maximum(np.diagonal(self.p_CA_cov, axis1=-2, axis2=-1), 0.0))


def estimate_linear_batch(edges: np.ndarray, radius: float, visible: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (39) for every leg: least squares of h^e . A_i = -R over the configurations where it is seen.

    edges: (..., n, 6, 2, 3); visible: (..., n, 6) mask of the seen legs (None: all). Returns p_CA
    (..., 6, 3) and covariances (..., 6, 3, 3) from the residual variance (no prior on the noise either).
    """
    if visible is not None:
        edges = np.where(visible[..., None, None], edges, 0.0)  # hidden rows add nothing to eq. (39)
    H = np.moveaxis(edges, -3, -4)  # (..., 6, n, 2, 3)
    H = H.reshape(H.shape[:-3] + (-1, 3))  # (..., 6, 2n, 3)
    HtH = np.einsum("...mk,...ml->...kl", H, H)
    rhs = -radius * H.sum(axis=-2)
    A = np.linalg.solve(HtH, rhs[..., None])[..., 0]
    res = np.einsum("...mk,...k->...m", H, A) + radius
    if visible is None:
        dof = H.shape[-2] - 3
    else:
        rows = np.repeat(np.moveaxis(np.asarray(visible, bool), -2, -1), 2, axis=-1)  # (..., 6, 2n)
        res = np.where(rows, res, 0.0)
        dof = 2 * np.sum(visible, axis=-2) - 3
    s2 = np.sum(res**2, axis=-1) / dof
    cov = s2[..., None, None] * np.linalg.inv(HtH)
    return A, cov


def estimate_linear(edges: np.ndarray, radius: float, visible: np.ndarray | None = None) -> CalibrationEstimate:
    """Eq. (39), one data set: edges (n, 6, 2, 3), seen legs visible (n, 6) (None: all) -> CalibrationEstimate."""
    if visible is None:
        rank = np.linalg.matrix_rank(np.moveaxis(edges, 1, 0).reshape(6, -1, 3))
        if np.any(rank < 3):
            raise CalibrationError("eq. (39) is singular: a leg has the same direction in every configuration")
    else:
        check_leg_observability(edges, visible)
    A, cov = estimate_linear_batch(edges, radius, visible)
    return CalibrationEstimate("linear", A, cov)
