"""Image lines of a mechanism's bars from rendered images (2005 paper, Section V-D), instead of perturbed exact lines.

Each camera location has a `BarScene` (diagrams/mechanism_scene.py: the hexapod's VTK engine, the true camera
and the true lens) and a `BarEdgeTracking` (models/mechanism_bar_tracking.py: the leg-edge tracker's fit) with
the *calibrated* camera: the intrinsics recovered by `legvision intrinsics`'s code (analysis/intrinsics.py) from
checkerboards rendered through the true lens, or given. So the lines the calibration sees carry the errors of
the pixels (rendering, edge extraction) and of the intrinsic calibration (K and distortion), and nothing else.
"""
from __future__ import annotations

import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np

from legvision.analysis.intrinsics import calibrate_intrinsics, render_checkerboard_views
from legvision.diagrams.mechanism_scene import SUPERSAMPLE, BarScene  # noqa: F401 (SUPERSAMPLE re-exported)
from legvision.models.camera import CameraModel
from legvision.models.errors import VisibilityError
from legvision.models.lens import Lens
from legvision.models.mechanism_bar_tracking import BarEdgeTracking
from legvision.models.mechanism_measurement import bar_axis_from_edges, measure_bar_edges, orient_edges
from legvision.models.recording import Intrinsics

DEFAULT_DISTORTION = (-0.12, 0.03, 0.0005, -0.0005, 0.0)  # the recordings' example lens (docs/recordings.md)
CHECKERBOARD = (9, 6)
CHECKERBOARD_SQUARE = 0.03  # m


def checkerboard_intrinsics(camera: CameraModel, distortion, views: int = 12, seed: int = 0) -> tuple[Intrinsics, float]:
    """K and plumb-bob D recovered by cv2.calibrateCamera from `views` checkerboards rendered through the true lens
    (analysis/intrinsics.py, as `legvision intrinsics --render`); returns (intrinsics, RMS reprojection px)."""
    cols, rows = CHECKERBOARD
    images = render_checkerboard_views(camera.K, distortion, (camera.width, camera.height), cols, rows, CHECKERBOARD_SQUARE, views, seed)
    with tempfile.TemporaryDirectory(prefix="legvision_i4_board_") as folder:
        files = []
        for k, image in enumerate(images):
            files.append(Path(folder) / f"view_{k:02d}.png")
            cv2.imwrite(str(files[-1]), image)
        result = calibrate_intrinsics(files, cols, rows, CHECKERBOARD_SQUARE, fix_k3=not distortion[4])
    return result.intrinsics, result.rms_reprojection_px


def calibrated_camera(camera: CameraModel, intrinsics: Intrinsics) -> CameraModel:
    """`camera` (its pose kept) with the calibrated pinhole part of `intrinsics`."""
    K = np.asarray(intrinsics.K, float)
    return replace(camera, fx=float(K[0, 0]), fy=float(K[1, 1]), cx=float(K[0, 2]), cy=float(K[1, 2]))


@dataclass
class RenderedBars:
    """Rendered images of the bars at each camera location, tracked with the calibrated camera and lens.

    edge_errors_deg collects, for the report, the angle between every tracked line and the exact one in the
    true camera (eq. 15-16 of the 2006 paper; the calibration never sees them); axis_distance_ratios the
    distance from C of each bar axis from the tracked lines (eq. 2-3) over the true one, minus 1.
    """

    cameras: tuple[CameraModel, ...]
    distortion: tuple[float, float, float, float, float]
    intrinsics: Intrinsics
    radius: float
    supersample: int = SUPERSAMPLE
    edge_errors_deg: list = field(default_factory=list)
    axis_distance_ratios: list = field(default_factory=list)

    def __post_init__(self):
        self._scenes = [BarScene(cam, Lens(cam.K, tuple(self.distortion)), self.radius, self.supersample) for cam in self.cameras]
        lens = None if not any(self.intrinsics.D) else self.intrinsics.lens
        self._trackers = [BarEdgeTracking(calibrated_camera(cam, self.intrinsics), self.radius, lens=lens) for cam in self.cameras]

    def image(self, alpha: int, start_W: np.ndarray, end_W: np.ndarray) -> np.ndarray:
        """The image (H, W, 4) the camera at location alpha takes of the bars start_W -> end_W (m, 3)."""
        return self._scenes[alpha].render(start_W, end_W)

    def edges(self, alpha: int, start_W: np.ndarray, end_W: np.ndarray, seen: np.ndarray) -> np.ndarray:
        """Tracked lines (m_seen, 2, 3) of the bars `seen` (indices into start_W) in the calibrated camera frame.

        All bars are rendered and tracked (the unobserved legs still occlude); the tracker starts from the bars' exact
        positions (as the hexapod's tracker starts from a known pose). Raises VisibilityError if a bar is lost.
        """
        cam = self.cameras[alpha]
        rgba = self.image(alpha, start_W, end_W)
        edges, valid = self._trackers[alpha].measure(rgba, cam.X_CW.apply(start_W), cam.X_CW.apply(end_W))
        edges, valid = edges[seen], valid[seen]
        if not np.all(valid):
            raise VisibilityError(f"the tracker lost {int(np.sum(~valid))} of {len(valid)} bars in a rendered image")
        s_C, e_C = cam.X_CW.apply(start_W[seen]), cam.X_CW.apply(end_W[seen])
        exact = measure_bar_edges(cam, s_C, e_C, self.radius, 0.0, None)
        self.edge_errors_deg.extend(np.degrees(np.arccos(np.clip(np.sum(edges * exact, axis=-1), -1.0, 1.0))).ravel().tolist())
        _, M = bar_axis_from_edges(orient_edges(edges, 0.5 * (s_C + e_C)), self.radius, e_C - s_C)
        _, M_true = bar_axis_from_edges(exact, self.radius, e_C - s_C)
        self.axis_distance_ratios.extend((np.linalg.norm(M, axis=1) / np.linalg.norm(M_true, axis=1) - 1.0).tolist())
        return edges
