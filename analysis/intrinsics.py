"""The camera's own intrinsic calibration from checkerboard photographs (OpenCV), and rendered checkerboards to test it.

`calibrate_intrinsics` detects the inner corners of a COLS x ROWS checkerboard (cv2.findChessboardCorners,
refined by cv2.cornerSubPix) in every image and solves cv2.calibrateCamera for K and the plumb-bob
coefficients (k1, k2, p1, p2, k3): the intrinsics file the recording readers use (models.recording).
`render_checkerboard_views` draws a board seen through a known lens (ray traced per sub-pixel, 4x4
supersampled: no resampling of a pinhole image), so the calibration can be scored against the truth.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from legvision.models.errors import RecordingError
from legvision.models.lens import Lens
from legvision.models.recording import Intrinsics
from legvision.models.so3 import rotation_from_rotvec

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


@dataclass
class IntrinsicsResult:
    intrinsics: Intrinsics
    rms_reprojection_px: float
    used: list[str]          # images where the board was found
    rejected: list[str]      # images where it was not (or unreadable), with the reason

    def as_dict(self) -> dict:
        return {**self.intrinsics.as_dict(), "rms_reprojection_px": self.rms_reprojection_px,
                "views_used": self.used, "views_rejected": self.rejected}


def board_points(cols: int, rows: int, square: float) -> np.ndarray:
    """The inner corners (cols * rows, 3) on the board plane z = 0, m, in OpenCV's detection order (row by row)."""
    grid = np.stack(np.meshgrid(np.arange(cols), np.arange(rows)), axis=-1).reshape(-1, 2)
    return np.hstack([grid * square, np.zeros((len(grid), 1))]).astype(np.float32)


def image_files(folder: str | Path) -> list[Path]:
    folder = Path(folder)
    if not folder.is_dir():
        raise RecordingError(f"--images {folder}: no such folder")
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise RecordingError(f"--images {folder}: no image files ({', '.join(IMAGE_SUFFIXES)})")
    return files


def calibrate_intrinsics(files, cols: int, rows: int, square: float, fix_k3: bool = False) -> IntrinsicsResult:
    """K and plumb-bob distortion from checkerboard images (at least three views with the board found)."""
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)
    obj, img, used, rejected, size = [], [], [], [], None
    for f in files:
        gray = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
        if gray is None:
            rejected.append(f"{f.name}: unreadable")
            continue
        if size is None:
            size = gray.shape[::-1]
        elif gray.shape[::-1] != size:
            raise RecordingError(f"{f}: {gray.shape[1]}x{gray.shape[0]}, the first image is {size[0]}x{size[1]}; "
                                 "all views must come from the same camera mode")
        found, corners = cv2.findChessboardCorners(gray, (cols, rows), flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
        if not found:
            rejected.append(f"{f.name}: no {cols}x{rows} board found")
            continue
        spacing = np.min(np.linalg.norm(np.diff(corners.reshape(rows, cols, 2), axis=1), axis=-1))
        half = int(np.clip(spacing / 2 - 1, 2, 11))  # the refinement window stays inside the corner's own squares
        corners = cv2.cornerSubPix(gray, corners, (half, half), (-1, -1), criteria)
        obj.append(board_points(cols, rows, square))
        img.append(corners)
        used.append(f.name)
    if len(used) < 3:
        raise RecordingError(f"the {cols}x{rows} checkerboard was found in {len(used)} image(s); calibrateCamera needs "
                             f"at least 3 (rejected: {'; '.join(rejected) or 'none'})")
    flags = cv2.CALIB_FIX_K3 if fix_k3 else 0
    rms, K, D, _, _ = cv2.calibrateCamera(obj, img, size, None, None, flags=flags,
                                          criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_MAX_ITER, 200, 1e-12))
    D = tuple(float(d) for d in np.ravel(D)[:5])
    return IntrinsicsResult(Intrinsics(size[0], size[1], K, D), float(rms), used, rejected)


def _board_pose(rng, K: np.ndarray, size, centre_board: np.ndarray, distance: float, aim_px: np.ndarray, tilt_deg: float):
    """R_CB, p_CB of a board whose point `centre_board` is seen at pixel aim_px, `distance` ahead, tilted by
    tilt_deg about a random in-plane axis (and turned a little about its normal)."""
    phi = rng.uniform(0, 2 * np.pi)
    axis = np.array([np.cos(phi), np.sin(phi), 0.0])
    R = rotation_from_rotvec(np.deg2rad(tilt_deg) * axis) @ rotation_from_rotvec([0.0, 0.0, rng.uniform(-0.4, 0.4)])
    ray = np.linalg.solve(K, [aim_px[0], aim_px[1], 1.0])
    return R, distance * ray - R @ centre_board


def render_checkerboard(lens: Lens, size: tuple[int, int], cols: int, rows: int, square: float,
                        R_CB: np.ndarray, p_CB: np.ndarray, supersample: int = 4) -> np.ndarray:
    """Gray image (uint8) of a board of (cols + 1) x (rows + 1) squares on a white margin, posed at (R_CB, p_CB),
    seen through the lens: each sub-pixel is undistorted, its ray met with the board plane."""
    w, h = size
    s, K = supersample, lens.K
    ideal = lens.ideal_grid(h, w, s).astype(float)  # computed once per lens and size
    rays = np.stack([(ideal[..., 0] - K[0, 2]) / K[0, 0], (ideal[..., 1] - K[1, 2]) / K[1, 1],
                     np.ones(ideal.shape[:2])], axis=-1)
    n = R_CB[:, 2]  # board normal in C; plane n . (x - p) = 0
    t = (n @ p_CB) / (rays @ n)
    pts_B = (rays * t[..., None] - p_CB) @ R_CB  # (R^T (x - p)) row-wise
    u, v = pts_B[..., 0] / square + 1.0, pts_B[..., 1] / square + 1.0  # square indices, corner (0, 0) at (1, 1)
    on_board = (u >= 0) & (u < cols + 1) & (v >= 0) & (v < rows + 1) & (t > 0)
    black = ((np.floor(u) + np.floor(v)) % 2 == 0) & on_board
    value = np.where(black, 30.0, 225.0)
    return np.clip(value.reshape(h, s, w, s).mean(axis=(1, 3)), 0, 255).round().astype(np.uint8)


def render_checkerboard_views(K: np.ndarray, D, size: tuple[int, int], cols: int, rows: int, square: float,
                              n_views: int, seed: int = 0, supersample: int = 3) -> list[np.ndarray]:
    """n_views rendered views of the board: aimed in turn at the image centre and at points towards its corners
    and edges (where the distortion shows), tilted 15-45 deg, the board 70 % of the image wide at the centre, 45 % towards the corners."""
    rng = np.random.default_rng(seed)
    w, h = size
    lens = Lens(np.asarray(K, float), tuple(float(d) for d in D))
    board_distance = K[0, 0] * (cols + 1) * square / w  # the board as wide as the image
    centre = np.array([(cols - 1) * square / 2, (rows - 1) * square / 2, 0.0])
    aims = [(0.5, 0.5), (0.3, 0.3), (0.7, 0.3), (0.3, 0.7), (0.7, 0.7), (0.5, 0.3), (0.5, 0.7), (0.3, 0.5), (0.7, 0.5)]
    views = []
    for k in range(n_views):
        aim = np.array(aims[k % len(aims)])
        off_centre = np.abs(aim - 0.5).sum() / 0.4  # 0 centre, 0.5 edges, 1 corners
        distance = board_distance * (1.4 + 0.8 * off_centre) * rng.uniform(0.9, 1.1)  # smaller towards the corners
        R, p = _board_pose(rng, lens.K, size, centre, distance, aim * [w, h], rng.uniform(15.0, 45.0))
        views.append(render_checkerboard(lens, size, cols, rows, square, R, p, supersample))
    return views


def parse_checkerboard(text: str) -> tuple[int, int]:
    """'9x6' -> (9, 6) inner corners."""
    try:
        cols, rows = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise RecordingError(f"--checkerboard: expected COLSxROWS inner corners such as 9x6, got {text!r}") from None
    if cols < 2 or rows < 2:
        raise RecordingError(f"--checkerboard: at least 2x2 inner corners, got {text!r}")
    return cols, rows
