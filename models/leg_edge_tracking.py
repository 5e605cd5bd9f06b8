"""Leg-edge tracking: a colour image in, the two image edges of each leg out (2006 paper, Sections III-B, VI-A).

The 2006 paper simulates the camera by perturbing ideal edges and names real edge detection as the
delicate part; this module measures the edges in rendered pixels instead. For each leg and side:

1. predict the edge's pixel line from the two previous estimates (constant velocity in h^e),
   initialised from the exact projection (eq. 15-16) at the known starting pose;
2. keep the Canny pixels of a band around that line, along the observed cylinder only (from A_i
   along the predicted direction, ends trimmed), whose gradient points outwards (dark leg, light
   scene) and that lie outside every other leg's predicted silhouette (occlusion);
3. refine each pixel to sub-pixel along the line normal (parabola through the gradient peak);
4. fit the line robustly (Tukey-weighted total least squares), orient it outwards as
   models.lines.cylinder_edges (h^e . P = -R on the axis) and convert it to h^e in C.

A leg is valid only when both edges have enough support, the fitted lines stay close to the
prediction and enclose the predicted axis; otherwise it is reported invalid (zeros), never guessed,
and its last good estimate is kept to re-acquire it. The label image is never used here (tests use
it to score the tracker).

`LegEdgeTracking` holds what is fixed (robot, camera, settings); what changes from frame to frame is
a `TrackerMemory` value: `memory = tracking.start(X_WE)`, then `memory, result = tracking.track(memory, rgb)`.
systems.leg_edge_tracker.LegEdgeTracker keeps the memory in its Drake context.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import cv2
import numpy as np

from legvision.models.camera import CameraModel, observe_legs
from legvision.models.hexapod import HexapodGeometry
from legvision.models.image_line_fit import (
    bilinear,
    cone_grid,
    inside_convex,
    line_from_two_points,
    robust_line_fit,
    segment_on_line,
    subpixel_along_normal,
)
from legvision.models.lens import Lens
from legvision.models.lines import axis_from_edges, cylinder_edges, plucker_from_point_direction
from legvision.models.pose import Pose


@dataclass(frozen=True)
class TrackerSettings:
    """Tuning of the tracker (pixels unless stated).

    observed_length: length (m) of the observed leg cylinder from A_i (the part of radius R).
    """

    observed_length: float
    band_half_width: float = 10.0
    end_trim: float = 0.12          # fraction of the segment dropped at each end (joints, platform)
    occlusion_margin: float = 4.0   # dilation of other legs' silhouettes
    canny_low: int = 40
    canny_high: int = 120
    gradient_cos_min: float = 0.8   # gradient direction vs the predicted outward normal
    min_support: int = 40           # inliers per edge
    min_support_fraction: float = 0.25  # inliers / predicted segment length
    inlier_px: float = 1.5
    max_jump_px: float = 6.0        # fitted line vs prediction, at the segment ends
    roi_margin_px: float = 8.0      # region of interest: beyond band, jump and tube radius
    acquire_cone_deg: float = 25.0  # a leg never seen is searched within this cone about its start direction
    acquire_step_deg: float = 1.5   # coarse grid of that search (then refined 5x finer)
    acquire_max_legs: int = 2       # legs searched per frame (in turn): ~5 ms each
    acquire_min_contrast: float = 40.0  # gray levels, just outside minus just inside, on both edges


@dataclass(frozen=True)
class TrackerMemory:
    """What the tracker remembers between frames (never changed in place: `track` returns a new one).

    last, before: (6, 2, 3) the last two good estimates h^e per leg (zeros where `known` is False);
    known: (6,) a good estimate exists; fresh: (6,) the last frame was good (velocity usable);
    frames: frames tracked (turns of the acquisition search); start_u_C: (6, 3) the leg directions
    at the starting pose (centres of the acquisition cones of the legs never seen).
    """

    last: np.ndarray
    before: np.ndarray
    known: np.ndarray
    fresh: np.ndarray
    frames: int
    start_u_C: np.ndarray


def memory_from_edges(edges: np.ndarray, known: np.ndarray, start_u_C: np.ndarray, frames: int = 0) -> TrackerMemory:
    """Memory whose last good estimates are `edges` (6, 2, 3) on the `known` legs (zeros elsewhere), no velocity."""
    known = np.array(known, bool)
    last = np.where(known[:, None, None], edges, 0.0)
    return TrackerMemory(last, last.copy(), known, known.copy(), int(frames), np.array(start_u_C, dtype=float))


@dataclass
class TrackResult:
    """One frame: edges (6, 2, 3) h^e in C (zeros where invalid), valid (6,), uncertainty (6, 2) rad, support (6, 2)."""

    edges: np.ndarray
    valid: np.ndarray
    uncertainty: np.ndarray
    support: np.ndarray


class LegEdgeTracking:
    """The tracking algorithm on numpy images (no Drake): `start(X_WE)`, then `track(memory, rgb)` per frame."""

    def __init__(self, geometry: HexapodGeometry, camera: CameraModel, settings: TrackerSettings, lens: Lens | None = None):
        """lens: the distortion of a real camera (models.lens): images are then distorted, the edge points are
        undistorted one by one (never the whole image) and every line stays in ideal (pinhole) pixels of camera."""
        self.lens = lens
        self.geometry = geometry
        self.camera = camera
        self.settings = settings
        self.p_CA = camera.X_CW.apply(geometry.p_WA)
        self.pix_A = camera.project(self.p_CA)
        self._up_C = camera.X_CW.rotate(np.array([0.0, 0.0, 1.0]))  # legs rise from the base

    def start(self, X_WE: Pose) -> TrackerMemory:
        """The memory at a known pose: the exact projection of the visible legs (eq. 15-16)."""
        obs = observe_legs(self.geometry, self.camera, X_WE)
        return memory_from_edges(obs.edges, obs.visible, obs.u_C)

    def predicted_edges(self, memory: TrackerMemory) -> np.ndarray:
        """Constant-velocity prediction of h^e (renormalized); the last estimate when a frame was missed; zeros if unknown."""
        pred = np.where(memory.fresh[:, None, None], 2 * memory.last - memory.before, memory.last)
        norm = np.linalg.norm(pred, axis=-1, keepdims=True)
        return np.where(memory.known[:, None, None], pred / np.where(norm > 0, norm, 1.0), 0.0)

    def region_of_interest(self, memory: TrackerMemory) -> tuple[int, int, int, int]:
        """(col, row, width, height) of the full image that the next `track` reads: the predicted observed
        tubes widened by their image radius, the search band, the jump limit and roi_margin_px; the
        whole image when no leg is predicted inside it."""
        s, cam = self.settings, self.camera
        pred = self.predicted_edges(memory)
        ends, _ = self._leg_segments(pred, memory.known, s.observed_length)
        ok = memory.known & np.all(np.isfinite(ends), axis=(1, 2))
        if not ok.any():
            return 0, 0, cam.width, cam.height
        radius = max(abs(cam.line_to_pixels(pred[i, k]) @ [*p, 1.0]) for i in np.flatnonzero(ok) for k in range(2) for p in ends[i])
        widen = radius + s.band_half_width + s.max_jump_px + s.roi_margin_px
        pts = [ends[ok].reshape(-1, 2)]
        for i, centre in self._search_centres(memory, memory.known).items():
            cone = cone_grid(centre, np.deg2rad(s.acquire_cone_deg), np.deg2rad(s.acquire_cone_deg) / 2)
            pts.append(cam.project(np.vstack([self.p_CA[i], self.p_CA[i] + s.observed_length * cone])))
        pts = np.concatenate(pts)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if self.lens is not None:
            pts = self.lens.distort(pts)
        lo = np.maximum(np.floor(pts.min(0) - widen), 0).astype(int)
        hi = np.minimum(np.ceil(pts.max(0) + widen), [cam.width - 1, cam.height - 1]).astype(int)
        if np.any(hi - lo < 8):
            return 0, 0, cam.width, cam.height
        return int(lo[0]), int(lo[1]), int(hi[0] - lo[0] + 1), int(hi[1] - lo[1] + 1)

    def _leg_segments(self, pred: np.ndarray, known: np.ndarray, length: float, poly_length: float | None = None):
        """Pixel end points (A_i, A_i + length u_i) and the silhouette quadrilateral (up to poly_length,
        default length) of each known predicted leg (NaN ends and None elsewhere)."""
        ends = np.full((6, 2, 2), np.nan)
        polys = [None] * 6
        for i in range(6):
            if not known[i]:
                continue
            u, _, _ = axis_from_edges(pred[i, 0], pred[i, 1], self.geometry.leg_radius, sign_reference=self._up_C)
            far = self.camera.project(self.p_CA[i] + np.outer([length, poly_length or length], u))
            ends[i] = [self.pix_A[i], far[0]]
            if not np.all(np.isfinite(ends[i])) or not np.all(np.isfinite(far[1])):
                continue
            corners = []
            for k, l in enumerate(self.camera.line_to_pixels(pred[i])):
                f0, _, _ = segment_on_line(l, ends[i, 0], far[1])
                f1, _, _ = segment_on_line(l, far[1], ends[i, 0])
                corners += [f0, f1] if k == 0 else [f1, f0]
            polys[i] = np.array(corners)
        return ends, polys

    def track(self, memory: TrackerMemory, rgb: np.ndarray, origin=(0, 0)) -> tuple[TrackerMemory, TrackResult]:
        """Measure the edges in one RGB(A) frame: (the memory after it, the frame's result).

        origin: (col, row) of the image's first pixel in the full camera image, when the frame is a
        region of interest (diagrams.rendered_camera renders only the legs' region); lines stay in
        full-image pixels of self.camera.
        """
        s = self.settings
        origin = np.asarray(origin, int)
        rgb = np.asarray(rgb)
        code = cv2.COLOR_RGBA2GRAY if rgb.shape[-1] == 4 else cv2.COLOR_RGB2GRAY
        gray_u8 = cv2.cvtColor(rgb, code)
        gray = gray_u8.astype(np.float32)
        canny = cv2.Canny(gray_u8, s.canny_low, s.canny_high, L2gradient=True)
        pred = self.predicted_edges(memory)
        known = memory.known.copy()
        ends, polys = self._leg_segments(pred, known, s.observed_length, self.geometry.stroke_max)  # occluders: the whole leg
        edges = np.zeros((6, 2, 3))
        valid = np.zeros(6, bool)
        unc = np.zeros((6, 2))
        support = np.zeros((6, 2), int)
        acquiring = []
        centres = self._search_centres(memory, known)
        turn = sorted(centres, key=lambda i: (i - memory.frames * s.acquire_max_legs) % 6)[: s.acquire_max_legs]
        for i, centre in ((i, centres[i]) for i in turn):
            found = self._acquire(i, centre, gray, origin)
            if found is not None:
                pred[i] = found
                known[i] = True
                acquiring.append(i)
        if acquiring:
            ends, polys = self._leg_segments(pred, known, s.observed_length, self.geometry.stroke_max)
        for i in range(6):
            if not known[i] or not np.all(np.isfinite(ends[i])):
                continue
            occluders = [polys[j] for j in range(6) if j != i and polys[j] is not None]
            ok = True
            fitted = []
            for side in range(2):
                l_pred = self.camera.line_to_pixels(pred[i, side])
                res = self._fit_edge(gray, canny, occluders, l_pred, ends[i], origin)
                if res is None:
                    ok = False
                    break
                l_fit, n_in, sigma = res
                fitted.append(l_fit)
                support[i, side] = n_in
                unc[i, side] = sigma
            # A consistent pair: the predicted axis (mid-segment) lies inside both fitted edges.
            centre = [*(0.5 * (ends[i, 0] + ends[i, 1])), 1.0]
            if not ok or fitted[0] @ centre >= 0 or fitted[1] @ centre >= 0:
                continue
            edges[i] = [self.camera.line_from_pixels(fitted[0]), self.camera.line_from_pixels(fitted[1])]
            valid[i] = True
        for i in acquiring:
            known[i] = memory.known[i] or bool(valid[i])  # acquired only when the regular fit confirms it
        return self._remember(memory, known, edges, valid), TrackResult(edges, valid, np.where(valid[:, None], unc, 0.0), support)

    @staticmethod
    def _remember(memory: TrackerMemory, known, edges, valid) -> TrackerMemory:
        """The memory after a frame: valid legs become the last estimate (the one before: the previous
        estimate if it was fresh, else this one: no velocity after a gap)."""
        v = valid[:, None, None]
        before = np.where(v, np.where(memory.fresh[:, None, None], memory.last, edges), memory.before)
        last = np.where(v, edges, memory.last)
        return dataclasses.replace(memory, last=last, before=before, known=known, fresh=valid & known,
                                   frames=memory.frames + 1)

    def _search_centres(self, memory: TrackerMemory, known) -> dict[int, np.ndarray]:
        """Legs to search in a cone (acquisition), with the cone's centre direction in C: the legs never
        seen since the start (their direction at the start pose) and the legs already lost at the
        previous frame (their last estimated direction, eq. 17)."""
        centres = {}
        for i in range(6):
            if not known[i]:
                centres[i] = memory.start_u_C[i]
            elif not memory.fresh[i]:
                centres[i] = axis_from_edges(memory.last[i, 0], memory.last[i, 1], self.geometry.leg_radius,
                                             sign_reference=self._up_C)[0]
        return centres

    def _edge_contrast(self, gray, origin, i: int, u_C: np.ndarray) -> np.ndarray:
        """Per candidate direction (n, 3) of leg i: the smaller over its two edges (eq. 15-16) of the mean gray
        level 2 px outside minus 2 px inside, along the trimmed tube; -inf with too few samples in the image."""
        s, cam = self.settings, self.camera
        u, h_dir, h = plucker_from_point_direction(np.broadcast_to(self.p_CA[i], u_C.shape), u_C)
        a = self.pix_A[i]
        b = cam.project(self.p_CA[i] + s.observed_length * u)
        axis = a + np.linspace(s.end_trim, 1 - s.end_trim, 16)[:, None, None] * (b - a)  # (16, n, 2)
        height, width = gray.shape
        score = np.full(len(u), np.inf)
        for e in cylinder_edges(u, h_dir, h, self.geometry.leg_radius):
            l = cam.line_to_pixels(e)  # (n, 3), interior on the negative side
            foot = axis - (np.sum(axis * l[:, :2], -1) + l[:, 2])[..., None] * l[:, :2]
            values = []
            for offset in (2.0, -2.0):
                q = foot + offset * l[:, :2]
                q = (q if self.lens is None else self.lens.distort(q)) - origin
                inside = (q[..., 0] >= 0) & (q[..., 0] <= width - 1) & (q[..., 1] >= 0) & (q[..., 1] <= height - 1)
                values.append(np.where(inside, bilinear(gray, q[..., 0], q[..., 1]), np.nan))
            diff = values[0] - values[1]
            enough = np.mean(np.isfinite(diff), axis=0) >= 0.75
            with np.errstate(invalid="ignore"):
                contrast = np.where(enough, np.nanmean(np.where(np.isfinite(diff), diff, np.nan), axis=0), -np.inf)
            score = np.minimum(score, contrast)
        return score

    def _acquire(self, i: int, centre: np.ndarray, gray, origin):
        """Edges (2, 3) predicted for leg i at the best-contrast direction of the cone about `centre` (coarse
        grid, then a 5x finer one around the best), or None when no direction shows a dark tube on a light scene."""
        s = self.settings
        best = centre
        for cone, step in ((s.acquire_cone_deg, s.acquire_step_deg), (s.acquire_step_deg, s.acquire_step_deg / 5)):
            u = cone_grid(best, np.deg2rad(cone), np.deg2rad(step))
            with np.errstate(invalid="ignore", divide="ignore"):
                score = self._edge_contrast(gray, origin, i, u)
            k = int(np.argmax(score))
            if not score[k] >= s.acquire_min_contrast:
                return None
            best = u[k]
        uu, h_dir, h = plucker_from_point_direction(self.p_CA[i], best)
        return np.stack(cylinder_edges(uu, h_dir, h, self.geometry.leg_radius))

    def _image_normals(self, pts: np.ndarray, n: np.ndarray) -> np.ndarray:
        """Unit normals (m, 2) in the distorted image of the ideal line of normal n through the ideal points pts."""
        t = 0.5 * np.array([-n[1], n[0]])
        d = self.lens.distort(pts + t) - self.lens.distort(pts - t)
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return np.stack([d[:, 1], -d[:, 0]], axis=1)

    def _fit_edge(self, gray, canny, occluders, l_pred, ends, origin):
        """Fit one edge line near l_pred; None when the support is too weak or the fit jumped.

        gray, canny: the (region of interest) image whose pixel (0, 0) is full-image pixel `origin`.
        """
        s = self.settings
        f0, t, length = segment_on_line(l_pred, ends[0], ends[1])
        if length < 10:
            return None
        n = l_pred[:2]
        a = f0 + s.end_trim * length * t
        b = f0 + (1 - s.end_trim) * length * t
        w = s.band_half_width
        corners = np.array([a + w * n, a - w * n, b - w * n, b + w * n])
        height, width = gray.shape
        oc, orow = int(origin[0]), int(origin[1])
        if self.lens is not None:  # the band's outline in the distorted image
            k = np.linspace(0.0, 1.0, 9)[:, None]
            outline = np.concatenate([corners[0] + k * (corners[3] - corners[0]), corners[1] + k * (corners[2] - corners[1])])
            distorted = self.lens.distort(outline)
            c0, r0 = np.floor(distorted.min(0) - 1).astype(int)
            c1, r1 = np.ceil(distorted.max(0) + 1).astype(int)
        else:
            c0, r0 = np.floor(corners.min(0)).astype(int)
            c1, r1 = np.ceil(corners.max(0)).astype(int)
        c0, r0 = max(c0, oc), max(r0, orow)
        c1, r1 = min(c1, oc + width - 1), min(r1, orow + height - 1)
        if c1 <= c0 or r1 <= r0:
            return None
        rows, cols = np.nonzero(canny[r0 - orow : r1 - orow + 1, c0 - oc : c1 - oc + 1])
        rows += r0 - orow  # indices in the region of interest; pts below in full-image pixels
        cols += c0 - oc
        pts = np.stack([cols + oc, rows + orow], axis=1).astype(float)
        if self.lens is not None:
            pts = self.lens.undistort(pts)  # ideal pixels; rows, cols stay the image's (gradient below)
        dist = pts @ n + l_pred[2]
        along = (pts - a) @ t
        seg = (1 - 2 * s.end_trim) * length
        keep = (np.abs(dist) <= w) & (along >= 0) & (along <= seg)
        rows, cols, pts = rows[keep], cols[keep], pts[keep]
        # Central-difference gradient at each pixel: dark inside, bright outside.
        rc, cc = np.clip(rows, 1, height - 2), np.clip(cols, 1, width - 2)
        gxy = np.stack([gray[rc, cc + 1] - gray[rc, cc - 1], gray[rc + 1, cc] - gray[rc - 1, cc]], axis=1)
        normals = n if self.lens is None else self._image_normals(pts, n)  # of the (curved) edge in the image
        keep = np.sum(gxy * normals, axis=-1) > s.gradient_cos_min * np.hypot(gxy[:, 0], gxy[:, 1])
        lo, hi = pts.min(0, initial=np.inf) - s.occlusion_margin, pts.max(0, initial=-np.inf) + s.occlusion_margin
        for poly in occluders:
            if np.any(poly.max(0) < lo) or np.any(poly.min(0) > hi):
                continue  # bounding boxes apart: no overlap possible
            keep &= ~inside_convex(poly, pts, s.occlusion_margin)
        pts = pts[keep]
        if len(pts) < s.min_support:
            return None
        if self.lens is None:
            pts = subpixel_along_normal(gray, pts - origin, n) + origin
        else:  # refined in the image, across its edge through the Canny pixel, then undistorted
            pixels = np.stack([cols, rows], axis=1)[keep].astype(float)
            pts = self.lens.undistort(subpixel_along_normal(gray, pixels, normals[keep]) + origin)
        l_fit, inl = robust_line_fit(pts, l_pred, s.inlier_px)
        n_in = int(inl.sum())
        if n_in < max(s.min_support, s.min_support_fraction * seg):
            return None
        # Jump test: the fitted line must stay near the prediction at both trimmed ends.
        if max(abs(l_fit @ [*a, 1.0]), abs(l_fit @ [*b, 1.0])) > s.max_jump_px + w:
            return None
        q = pts[inl]
        r = q @ l_fit[:2] + l_fit[2]
        tq = (q - q.mean(0)) @ np.array([-l_fit[1], l_fit[0]])
        sigma_r = np.sqrt(np.sum(r**2) / max(n_in - 2, 1))
        sigma_end = sigma_r * np.sqrt(1.0 / n_in + np.max(tq**2) / max(np.sum(tq**2), 1e-9))
        # Uncertainty of h^e: rotation angle when one support end moves by sigma_end across the line.
        e0 = q[np.argmin(tq)]
        e1 = q[np.argmax(tq)]
        f_a = e0 - (l_fit[:2] @ e0 + l_fit[2]) * l_fit[:2]
        f_b = e1 - (l_fit[:2] @ e1 + l_fit[2]) * l_fit[:2]
        moved = line_from_two_points(f_a, f_b + sigma_end * l_fit[:2], l_fit)
        h0 = self.camera.line_from_pixels(l_fit)
        h1 = self.camera.line_from_pixels(moved)
        angle = float(np.arccos(np.clip(h0 @ h1, -1.0, 1.0)))
        return l_fit, n_in, angle
