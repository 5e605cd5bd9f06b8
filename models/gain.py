"""The servo gain: constant lambda of eq. (28), or ViSP's adaptive lambda(||E||_inf)."""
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
