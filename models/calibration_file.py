"""A calibration result on disk: the estimated ^cA_i and how they were obtained (JSON).

Format: {"format": "legvision-calibration/1", "method": str, "noise_deg": float, "seed": int,
"configurations_used": int, "p_CA": [[x, y, z] x 6] (m, camera frame),
"p_CA_std": [[...] x 6] or null, "extra": {...}}.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from legvision.models.errors import ConfigError
from legvision.models.io import write_json_atomic

FORMAT = "legvision-calibration/1"


def save_calibration(path, p_CA, method: str, noise_deg: float, seed: int, configurations_used: int,
                     p_CA_std=None, extra: dict[str, Any] | None = None) -> Path:
    data = {
        "format": FORMAT,
        "method": method,
        "noise_deg": float(noise_deg),
        "seed": int(seed),
        "configurations_used": int(configurations_used),
        "p_CA": np.asarray(p_CA, dtype=float).reshape(6, 3),
        "p_CA_std": None if p_CA_std is None else np.asarray(p_CA_std, dtype=float).reshape(6, 3),
        "extra": extra or {},
    }
    return write_json_atomic(path, data)


def load_calibration(path) -> dict[str, Any]:
    """Read and check a calibration file; returns the dict with p_CA as a (6, 3) array."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except OSError as exc:
        raise ConfigError(f"cannot read calibration {path}: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(f"calibration {path} is not valid JSON ({exc.msg}, line {exc.lineno})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ConfigError(f"calibration {path}: not a {FORMAT} file")
    try:
        p = np.asarray(data["p_CA"], dtype=float)
    except (KeyError, TypeError, ValueError):
        raise ConfigError(f"calibration {path}: p_CA must be six [x, y, z] points") from None
    if p.shape != (6, 3) or not np.all(np.isfinite(p)):
        raise ConfigError(f"calibration {path}: p_CA must be six finite [x, y, z] points, got shape {p.shape}")
    data["p_CA"] = p
    return data
