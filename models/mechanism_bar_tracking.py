"""The two image edges of each bar of a mechanism, measured in a (distorted) image by the leg-edge tracker's fit.

`BarEdgeTracking` is models.leg_edge_tracking.LegEdgeTracking without the hexapod: the same Canny band,
gradient test, occlusion masks of the other bars, sub-pixel refinement across the (distorted) edge,
undistortion of the edge points and Tukey-weighted line fit (`LegEdgeTracking._fit_edge`), started from
the bars' predicted edges (eq. 15-16 of the 2006 paper) as the hexapod's tracker starts from a known pose.
The camera and lens given are the *calibrated* ones: the lines it returns are h^e in that camera's frame,
oriented as models.lines.cylinder_edges (h^e . P = -R on the axis).
"""
from __future__ import annotations

import cv2
import numpy as np

from legvision.models.camera import CameraModel
from legvision.models.leg_edge_tracking import LegEdgeTracking, TrackerSettings
from legvision.models.lens import Lens
from legvision.models.lines import cylinder_edges, plucker_from_point_direction


class BarEdgeTracking(LegEdgeTracking):
    """Edges of m bars (cylinders of one radius) in one image, from their predicted positions in C."""

    def __init__(self, camera: CameraModel, radius: float, settings: TrackerSettings | None = None, lens: Lens | None = None):
        self.camera, self.radius, self.lens = camera, float(radius), lens
        self.settings = settings or TrackerSettings(observed_length=1.0)

    def predicted_pixels(self, start_C: np.ndarray, end_C: np.ndarray):
        """Predicted edges h^e (m, 2, 3), pixel ends (m, 2, 2) and silhouette quadrilaterals (m, 4, 2)."""
        u, h_dir, h = plucker_from_point_direction(start_C, end_C - start_C)
        pred = np.stack(cylinder_edges(u, h_dir, h, self.radius), axis=-2)
        ends = np.stack([self.camera.project(start_C), self.camera.project(end_C)], axis=1)
        polys = []
        for i in range(len(pred)):
            corners = []
            for k, l in enumerate(self.camera.line_to_pixels(pred[i])):
                p0 = ends[i, 0] - (l[:2] @ ends[i, 0] + l[2]) * l[:2]  # foot of each end on the edge
                p1 = ends[i, 1] - (l[:2] @ ends[i, 1] + l[2]) * l[:2]
                corners += [p0, p1] if k == 0 else [p1, p0]
            polys.append(np.array(corners))
        return pred, ends, polys

    def measure(self, rgb: np.ndarray, start_C: np.ndarray, end_C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Edges (m, 2, 3) h^e in C measured in `rgb` for the bars predicted at start_C -> end_C (m, 3), and
        valid (m,): both edges found with enough support and enclosing the predicted axis (zeros where not)."""
        s = self.settings
        rgb = np.asarray(rgb)
        gray_u8 = cv2.cvtColor(rgb, cv2.COLOR_RGBA2GRAY if rgb.shape[-1] == 4 else cv2.COLOR_RGB2GRAY)
        gray = gray_u8.astype(np.float32)
        canny = cv2.Canny(gray_u8, s.canny_low, s.canny_high, L2gradient=True)
        pred, ends, polys = self.predicted_pixels(np.asarray(start_C, float), np.asarray(end_C, float))
        edges = np.zeros_like(pred)
        valid = np.zeros(len(pred), bool)
        for i in range(len(pred)):
            occluders = [p for j, p in enumerate(polys) if j != i]
            fitted = []
            for side in range(2):
                res = self._fit_edge(gray, canny, occluders, self.camera.line_to_pixels(pred[i, side]), ends[i], (0, 0))
                if res is None:
                    break
                fitted.append(res[0])
            centre = [*(0.5 * (ends[i, 0] + ends[i, 1])), 1.0]
            if len(fitted) == 2 and fitted[0] @ centre < 0 and fitted[1] @ centre < 0:
                edges[i] = self.camera.line_from_pixels(np.array(fitted))
                valid[i] = True
        return edges, valid
