"""The servo gain: constant lambda of eq. (28), or ViSP's adaptive lambda(||E||_inf).

ViSP's lambda(x) = (l0 - linf) exp(-l0' x / (l0 - linf)) + linf is lambda(0) = gain_zero at the goal and tends to
gain_inf far from it: with gain_zero > gain_inf (build_config refuses the other way) it is the schedule of the 2006
paper's experiment (Section VI-E), "low at init, high near convergence" (docs/experiment.md)."""
from __future__ import annotations

from dataclasses import dataclass

from legvision.models.vision_kinematics import adaptive_gain


@dataclass(frozen=True)
class GainSchedule:
    """Constant lambda of eq. (28), or ViSP's adaptive lambda(||E||_inf) (models.vision_kinematics.adaptive_gain)."""

    gain: float = 1.0
    adaptive: bool = False
    gain_zero: float = 4.0
    gain_inf: float = 1.0
    slope_zero: float = 30.0

    def __call__(self, error_norm: float) -> float:
        if not self.adaptive:
            return self.gain
        return float(adaptive_gain(error_norm, self.gain_zero, self.gain_inf, self.slope_zero))
