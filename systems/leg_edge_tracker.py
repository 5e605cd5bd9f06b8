"""Leg-edge tracker: a colour image in, the two image edges of each leg out (2006 paper, Sections III-B, VI-A).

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
prediction and enclose the predicted axis; otherwise it is reported invalid (zeros), never guessed, and its last good estimate is
kept to re-acquire it. The label image is never used here (tests use it to score the tracker).
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from legvision.models.camera import CameraModel, observe_legs
from legvision.models.hexapod import HexapodGeometry
from legvision.models.lines import axis_from_edges, cylinder_edges, plucker_from_point_direction
from legvision.models.pose import Pose
from legvision.models.so3 import unit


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


@dataclass
class TrackResult:
    """One frame: edges (6, 2, 3) h^e in C (zeros where invalid), valid (6,), uncertainty (6, 2) rad, support (6, 2)."""

    edges: np.ndarray
    valid: np.ndarray
    uncertainty: np.ndarray
    support: np.ndarray


def _outward_pixel_line(camera: CameraModel, h_e: np.ndarray) -> np.ndarray:
    """Pixel line l (l0 col + l1 row + l2 = 0, unit normal) with the leg's interior on the negative side."""
    return camera.line_to_pixels(h_e)


def _segment_on_line(l: np.ndarray, p0: np.ndarray, p1: np.ndarray):
    """Feet of the pixel points p0, p1 on line l, and the unit tangent from p0 towards p1."""
    n = l[:2]
    f0 = p0 - (n @ p0 + l[2]) * n
    f1 = p1 - (n @ p1 + l[2]) * n
    d = f1 - f0
    length = np.linalg.norm(d)
    return f0, d / max(length, 1e-9), length


def _bilinear(gray: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Gray values at sub-pixel (x=col, y=row), clamped to the image."""
    h, w = gray.shape
    x = np.clip(x, 0, w - 1.001)
    y = np.clip(y, 0, h - 1.001)
    x0 = np.floor(x).astype(int)
    y0 = np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    g00 = gray[y0, x0]
    g01 = gray[y0, x0 + 1]
    g10 = gray[y0 + 1, x0]
    g11 = gray[y0 + 1, x0 + 1]
    return (g00 * (1 - fx) + g01 * fx) * (1 - fy) + (g10 * (1 - fx) + g11 * fx) * fy


def _subpixel_along_normal(gray: np.ndarray, pts: np.ndarray, n: np.ndarray, half: int = 3) -> np.ndarray:
    """Move each point to the gradient peak of the intensity profile along n (parabola fit)."""
    s = np.arange(-half, half + 1, dtype=float)
    xs = pts[:, 0:1] + s[None] * n[0]
    ys = pts[:, 1:2] + s[None] * n[1]
    prof = _bilinear(gray, xs, ys)
    grad = np.abs(np.diff(prof, axis=1))  # between samples k and k+1, at s_k + 0.5
    k = np.argmax(grad, axis=1)
    k = np.clip(k, 1, grad.shape[1] - 2)
    idx = np.arange(len(pts))
    gm, g0, gp = grad[idx, k - 1], grad[idx, k], grad[idx, k + 1]
    den = gm - 2 * g0 + gp
    off = np.where(np.abs(den) > 1e-9, 0.5 * (gm - gp) / np.where(np.abs(den) > 1e-9, den, 1.0), 0.0)
    shift = s[k] + 0.5 + np.clip(off, -0.5, 0.5)
    return pts + shift[:, None] * n[None]


def _robust_line_fit(pts: np.ndarray, l0: np.ndarray, inlier_px: float, iterations: int = 4):
    """Tukey-weighted total least squares line through pts, started from l0; returns (l, inlier mask)."""
    l = l0.copy()
    x, y = pts[:, 0], pts[:, 1]
    for _ in range(iterations):
        r = x * l[0] + y * l[1] + l[2]
        mad = _upper_median(np.abs(r - _upper_median(r)))
        c = max(4.685 * 1.4826 * mad, 2.0 * inlier_px)
        w = np.where(np.abs(r) < c, (1 - (r / c) ** 2) ** 2, 0.0)
        sw = w.sum()
        if sw < 2:
            break
        mx, my = (w * x).sum() / sw, (w * y).sum() / sw
        dx, dy = x - mx, y - my
        sxx, syy, sxy = (w * dx * dx).sum(), (w * dy * dy).sum(), (w * dx * dy).sum()
        # Normal = eigenvector of the smallest eigenvalue of [[sxx, sxy], [sxy, syy]].
        phi = 0.5 * np.arctan2(2 * sxy, sxx - syy)  # direction of the line
        n = np.array([-np.sin(phi), np.cos(phi)])
        if n @ l[:2] < 0:
            n = -n
        l = np.array([n[0], n[1], -(n[0] * mx + n[1] * my)])
    r = x * l[0] + y * l[1] + l[2]
    return l, np.abs(r) < inlier_px


def _upper_median(x: np.ndarray) -> float:
    """The upper median (one partition: ~10x faster than np.median on these small arrays)."""
    k = len(x) // 2
    return float(np.partition(x, k)[k])


def _inside_convex(poly: np.ndarray, pts: np.ndarray, margin: float) -> np.ndarray:
    """True for points within `margin` px of the convex polygon `poly` (vertices in order), or inside it."""
    centre = poly.mean(0)
    inside = np.ones(len(pts), bool)
    for k in range(len(poly)):
        a, b = poly[k], poly[(k + 1) % len(poly)]
        nrm = np.array([b[1] - a[1], a[0] - b[0]])
        nrm /= max(np.linalg.norm(nrm), 1e-12)
        if (centre - a) @ nrm > 0:
            nrm = -nrm  # outward
        inside &= (pts - a) @ nrm <= margin
    return inside


def _line_from_two_points(a: np.ndarray, b: np.ndarray, like: np.ndarray) -> np.ndarray:
    n = np.array([a[1] - b[1], b[0] - a[0]])
    n /= np.linalg.norm(n)
    if n @ like[:2] < 0:
        n = -n
    return np.array([n[0], n[1], -n @ a])


def _cone_grid(centre: np.ndarray, cone: float, step: float) -> np.ndarray:
    """Unit vectors within `cone` rad of `centre` on a gnomonic grid of spacing `step` rad (centre included)."""
    c = unit(centre)
    t1 = unit(np.cross(c, [1.0, 0.0, 0.0] if abs(c[0]) < 0.9 else [0.0, 1.0, 0.0]))
    t2 = np.cross(c, t1)
    k = np.arange(-np.floor(cone / step), np.floor(cone / step) + 1) * step
    a, b = [x.ravel() for x in np.meshgrid(k, k)]
    keep = a**2 + b**2 <= cone**2 + 1e-12
    return unit(c + np.tan(a[keep])[:, None] * t1 + np.tan(b[keep])[:, None] * t2)


class LegEdgeTrackerCore:
    """The tracking algorithm on numpy images (no Drake): `reset(X_WE)` then `track(rgb)` per frame."""

    def __init__(self, geometry: HexapodGeometry, camera: CameraModel, settings: TrackerSettings):
        self.geometry = geometry
        self.camera = camera
        self.settings = settings
        self.p_CA = camera.X_CW.apply(geometry.p_WA)
        self.pix_A = camera.project(self.p_CA)
        self.start_u_C = None
        self.reset_edges(np.full((6, 2, 3), np.nan), np.zeros(6, bool))

    def reset(self, X_WE: Pose) -> None:
        """Initialise from the exact projection of the legs at a known pose (eq. 15-16)."""
        obs = observe_legs(self.geometry, self.camera, X_WE)
        self.reset_edges(obs.edges, obs.visible)
        self.start_u_C = obs.u_C  # centres of the acquisition cones of the legs not visible yet

    def reset_edges(self, edges: np.ndarray, known: np.ndarray) -> None:
        self.last = np.array(edges, dtype=float)        # last good estimate per leg
        self.before = self.last.copy()                   # the one before (for the velocity)
        self.known = np.array(known, bool)               # a good estimate exists
        self.fresh = self.known.copy()                   # last frame was good (velocity usable)
        self.frames = 0                                  # frames tracked (turns of the acquisition search)

    def predicted_edges(self) -> np.ndarray:
        """Constant-velocity prediction of h^e (renormalized); the last estimate when a frame was missed."""
        pred = np.where(self.fresh[:, None, None], 2 * self.last - self.before, self.last)
        return pred / np.linalg.norm(pred, axis=-1, keepdims=True)

    def region_of_interest(self) -> tuple[int, int, int, int]:
        """(col, row, width, height) of the full image that the next `track` reads: the predicted observed
        tubes widened by their image radius, the search band, the jump limit and roi_margin_px; the
        whole image when no leg is predicted inside it."""
        s, cam = self.settings, self.camera
        pred = self.predicted_edges()
        ends, _ = self._leg_segments(pred, s.observed_length)
        ok = self.known & np.all(np.isfinite(ends), axis=(1, 2))
        if not ok.any():
            return 0, 0, cam.width, cam.height
        radius = max(abs(cam.line_to_pixels(pred[i, k]) @ [*p, 1.0]) for i in np.flatnonzero(ok) for k in range(2) for p in ends[i])
        widen = radius + s.band_half_width + s.max_jump_px + s.roi_margin_px
        pts = [ends[ok].reshape(-1, 2)]
        for i, centre in self._search_centres().items():
            cone = _cone_grid(centre, np.deg2rad(s.acquire_cone_deg), np.deg2rad(s.acquire_cone_deg) / 2)
            pts.append(cam.project(np.vstack([self.p_CA[i], self.p_CA[i] + s.observed_length * cone])))
        pts = np.concatenate(pts)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        lo = np.maximum(np.floor(pts.min(0) - widen), 0).astype(int)
        hi = np.minimum(np.ceil(pts.max(0) + widen), [cam.width - 1, cam.height - 1]).astype(int)
        if np.any(hi - lo < 8):
            return 0, 0, cam.width, cam.height
        return int(lo[0]), int(lo[1]), int(hi[0] - lo[0] + 1), int(hi[1] - lo[1] + 1)

    def _leg_segments(self, pred: np.ndarray, length: float, poly_length: float | None = None):
        """Pixel end points (A_i, A_i + length u_i) and the silhouette quadrilateral (up to poly_length,
        default length) of each predicted leg."""
        up_C = self.camera.X_CW.rotate(np.array([0.0, 0.0, 1.0]))  # legs rise from the base
        ends = np.full((6, 2, 2), np.nan)
        polys = [None] * 6
        for i in range(6):
            if not self.known[i]:
                continue
            u, _, _ = axis_from_edges(pred[i, 0], pred[i, 1], self.geometry.leg_radius, sign_reference=up_C)
            far = self.camera.project(self.p_CA[i] + np.outer([length, poly_length or length], u))
            ends[i] = [self.pix_A[i], far[0]]
            if not np.all(np.isfinite(ends[i])) or not np.all(np.isfinite(far[1])):
                continue
            corners = []
            for k, l in enumerate(_outward_pixel_line(self.camera, pred[i])):
                f0, _, _ = _segment_on_line(l, ends[i, 0], far[1])
                f1, _, _ = _segment_on_line(l, far[1], ends[i, 0])
                corners += [f0, f1] if k == 0 else [f1, f0]
            polys[i] = np.array(corners)
        return ends, polys

    def track(self, rgb: np.ndarray, origin=(0, 0)) -> TrackResult:
        """Measure the edges in one RGB(A) frame and update the tracker memory.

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
        pred = self.predicted_edges()
        ends, polys = self._leg_segments(pred, s.observed_length, self.geometry.stroke_max)  # occluders: the whole leg
        edges = np.zeros((6, 2, 3))
        valid = np.zeros(6, bool)
        unc = np.zeros((6, 2))
        support = np.zeros((6, 2), int)
        acquiring, was_known = [], self.known.copy()
        centres = self._search_centres()
        turn = sorted(centres, key=lambda i: (i - self.frames * s.acquire_max_legs) % 6)[: s.acquire_max_legs]
        self.frames += 1
        for i, centre in ((i, centres[i]) for i in turn):
            found = self._acquire(i, centre, gray, origin)
            if found is not None:
                pred[i] = found
                self.known[i] = True
                acquiring.append(i)
        if acquiring:
            ends, polys = self._leg_segments(pred, s.observed_length, self.geometry.stroke_max)
        for i in range(6):
            if not self.known[i] or not np.all(np.isfinite(ends[i])):
                continue
            occluders = [polys[j] for j in range(6) if j != i and polys[j] is not None]
            ok = True
            fitted = []
            for side in range(2):
                l_pred = _outward_pixel_line(self.camera, pred[i, side])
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
            h1 = self.camera.line_from_pixels(fitted[0])
            h2 = self.camera.line_from_pixels(fitted[1])
            edges[i] = [h1, h2]
            valid[i] = True
        for i in acquiring:
            self.known[i] = was_known[i] or bool(valid[i])  # acquired only when the regular fit confirms it
        self._update(edges, valid)
        return TrackResult(edges, valid, np.where(valid[:, None], unc, 0.0), support)

    def _search_centres(self) -> dict[int, np.ndarray]:
        """Legs to search in a cone (acquisition), with the cone's centre direction in C: the legs never
        seen since the reset (their direction at the reset pose) and the legs already lost at the
        previous frame (their last estimated direction, eq. 17)."""
        up_C = self.camera.X_CW.rotate(np.array([0.0, 0.0, 1.0]))
        centres = {}
        for i in range(6):
            if not self.known[i] and self.start_u_C is not None:
                centres[i] = self.start_u_C[i]
            elif self.known[i] and not self.fresh[i]:
                centres[i] = axis_from_edges(self.last[i, 0], self.last[i, 1], self.geometry.leg_radius, sign_reference=up_C)[0]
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
                q = foot + offset * l[:, :2] - origin
                inside = (q[..., 0] >= 0) & (q[..., 0] <= width - 1) & (q[..., 1] >= 0) & (q[..., 1] <= height - 1)
                values.append(np.where(inside, _bilinear(gray, q[..., 0], q[..., 1]), np.nan))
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
            u = _cone_grid(best, np.deg2rad(cone), np.deg2rad(step))
            with np.errstate(invalid="ignore", divide="ignore"):
                score = self._edge_contrast(gray, origin, i, u)
            k = int(np.argmax(score))
            if not score[k] >= s.acquire_min_contrast:
                return None
            best = u[k]
        uu, h_dir, h = plucker_from_point_direction(self.p_CA[i], best)
        return np.stack(cylinder_edges(uu, h_dir, h, self.geometry.leg_radius))

    def _fit_edge(self, gray, canny, occluders, l_pred, ends, origin):
        """Fit one edge line near l_pred; None when the support is too weak or the fit jumped.

        gray, canny: the (region of interest) image whose pixel (0, 0) is full-image pixel `origin`.
        """
        s = self.settings
        f0, t, length = _segment_on_line(l_pred, ends[0], ends[1])
        if length < 10:
            return None
        n = l_pred[:2]
        a = f0 + s.end_trim * length * t
        b = f0 + (1 - s.end_trim) * length * t
        w = s.band_half_width
        corners = np.array([a + w * n, a - w * n, b - w * n, b + w * n])
        height, width = gray.shape
        oc, orow = int(origin[0]), int(origin[1])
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
        dist = pts @ n + l_pred[2]
        along = (pts - a) @ t
        seg = (1 - 2 * s.end_trim) * length
        keep = (np.abs(dist) <= w) & (along >= 0) & (along <= seg)
        rows, cols, pts = rows[keep], cols[keep], pts[keep]
        # Central-difference gradient at each pixel: dark inside, bright outside.
        rc, cc = np.clip(rows, 1, height - 2), np.clip(cols, 1, width - 2)
        gxy = np.stack([gray[rc, cc + 1] - gray[rc, cc - 1], gray[rc + 1, cc] - gray[rc - 1, cc]], axis=1)
        keep = (gxy @ n) > s.gradient_cos_min * np.hypot(gxy[:, 0], gxy[:, 1])
        lo, hi = pts.min(0, initial=np.inf) - s.occlusion_margin, pts.max(0, initial=-np.inf) + s.occlusion_margin
        for poly in occluders:
            if np.any(poly.max(0) < lo) or np.any(poly.min(0) > hi):
                continue  # bounding boxes apart: no overlap possible
            keep &= ~_inside_convex(poly, pts, s.occlusion_margin)
        pts = pts[keep]
        if len(pts) < s.min_support:
            return None
        pts = _subpixel_along_normal(gray, pts - origin, n) + origin
        l_fit, inl = _robust_line_fit(pts, l_pred, s.inlier_px)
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
        moved = _line_from_two_points(f_a, f_b + sigma_end * l_fit[:2], l_fit)
        h0 = self.camera.line_from_pixels(l_fit)
        h1 = self.camera.line_from_pixels(moved)
        angle = float(np.arccos(np.clip(h0 @ h1, -1.0, 1.0)))
        return l_fit, n_in, angle

    def _update(self, edges, valid):
        for i in range(6):
            if valid[i]:
                self.before[i] = self.last[i] if self.fresh[i] else edges[i]
                self.last[i] = edges[i]
        self.fresh = valid.copy() & self.known


# Discrete state layout of LegEdgeTracker: tracker memory, then the held outputs.
_LAST, _BEFORE, _KNOWN, _FRESH, _EDGES, _VALID, _UNC, _FRAMES = (
    slice(0, 36), slice(36, 72), slice(72, 78), slice(78, 84), slice(84, 120), slice(120, 126), slice(126, 138),
    slice(138, 139))


def _tracker_state(core: LegEdgeTrackerCore, result: TrackResult | None) -> np.ndarray:
    x = np.zeros(139)
    x[_LAST] = np.nan_to_num(core.last).ravel()
    x[_BEFORE] = np.nan_to_num(core.before).ravel()
    x[_KNOWN] = core.known
    x[_FRESH] = core.fresh
    x[_FRAMES] = core.frames
    if result is not None:
        x[_EDGES] = result.edges.ravel()
        x[_VALID] = result.valid
        x[_UNC] = result.uncertainty.ravel()
    return x


def _load_tracker_state(core: LegEdgeTrackerCore, x: np.ndarray) -> None:
    core.last = x[_LAST].reshape(6, 2, 3).copy()
    core.before = x[_BEFORE].reshape(6, 2, 3).copy()
    core.known = x[_KNOWN] > 0.5
    core.fresh = x[_FRESH] > 0.5
    core.frames = int(x[_FRAMES][0])


def _make_leaf_system():

    class LegEdgeTracker(LeafSystem):
        """Colour image -> leg_edges (36), leg_visibility (6), leg_edge_uncertainty (12, rad), sampled at rate_hz.

        The image is read (hence rendered) only at the periodic update; outputs hold the last frame's
        result, so the system is a drop-in for LegCamera (docs/interfaces.md). Edges: eq. (15)-(16)
        of the 2006 paper, measured; uncertainty: 1-sigma rotation of each h^e from the fit residuals.

        Args:
            geometry, camera: the robot and camera models (A_i and the intrinsics are known).
            settings: TrackerSettings.
            rate_hz: frame rate of the camera.
            start_pose: X_WE at which tracking starts (exact edges at that pose).

        The `region_of_interest` output (col, row, width, height; from the state only) is the part of the
        image the next frame needs (LegEdgeTrackerCore.region_of_interest): connect it to a
        systems.region_of_interest_camera.RegionOfInterestCamera to render only that. A colour image of
        the full camera size is accepted as well (origin 0, 0).
        """

        def __init__(self, geometry, camera, settings: TrackerSettings, rate_hz: float, start_pose: Pose):
            super().__init__()
            self._core = LegEdgeTrackerCore(geometry, camera, settings)
            self._core.reset(start_pose)
            self._image = self.DeclareAbstractInputPort("color_image", Value(ImageRgba8U(camera.width, camera.height)))
            self._state = self.DeclareDiscreteState(self._initial_state(start_pose))
            self.DeclarePeriodicDiscreteUpdateEvent(1.0 / rate_hz, 0.0, self._on_frame)
            self.DeclareVectorOutputPort("leg_edges", 36, lambda c, o: o.SetFromVector(c.get_discrete_state(self._state).value()[_EDGES]), {self.xd_ticket()})
            self.DeclareVectorOutputPort("leg_visibility", 6, lambda c, o: o.SetFromVector(c.get_discrete_state(self._state).value()[_VALID]), {self.xd_ticket()})
            self.DeclareVectorOutputPort("leg_edge_uncertainty", 12, lambda c, o: o.SetFromVector(c.get_discrete_state(self._state).value()[_UNC]), {self.xd_ticket()})
            self.DeclareVectorOutputPort("region_of_interest", 4, self._calc_region, {self.xd_ticket()})
            self.frames = 0

        def _initial_state(self, X_WE: Pose) -> np.ndarray:
            core = LegEdgeTrackerCore(self._core.geometry, self._core.camera, self._core.settings)
            core.reset(X_WE)
            known = core.known
            start = TrackResult(np.where(known[:, None, None], np.nan_to_num(core.last), 0.0), known, np.zeros((6, 2)), np.zeros((6, 2), int))
            return _tracker_state(core, start)

        def initialize(self, context, X_WE: Pose) -> None:
            """Reset the tracker memory and held outputs to the exact edges at X_WE (and the acquisition
            cones of the legs not visible there: their directions at X_WE, a parameter of the run)."""
            context.get_mutable_discrete_state(self._state).SetFromVector(self._initial_state(X_WE))
            self._core.start_u_C = observe_legs(self._core.geometry, self._core.camera, X_WE).u_C

        def _calc_region(self, context, output):
            _load_tracker_state(self._core, context.get_discrete_state(self._state).value())
            output.SetFromVector(np.array(self._core.region_of_interest(), float))

        def _on_frame(self, context, discrete_state):
            image = self._image.Eval(context)
            _load_tracker_state(self._core, context.get_discrete_state(self._state).value())
            cam = self._core.camera
            if (image.width(), image.height()) == (cam.width, cam.height):
                origin = (0, 0)
            else:
                c0, r0, w, h = np.round(self.GetOutputPort("region_of_interest").Eval(context)).astype(int)  # cached
                if (image.width(), image.height()) != (w, h):
                    raise RuntimeError(f"LegEdgeTracker: a {image.width()}x{image.height()} image is neither the full "
                                       f"image nor the requested region of interest {w}x{h}")
                origin = (c0, r0)
            result = self._core.track(image.data, origin)
            discrete_state.get_mutable_vector(self._state).SetFromVector(_tracker_state(self._core, result))
            self.frames += 1

    return LegEdgeTracker


def __getattr__(name):  # LegEdgeTracker is built on first use so importing this module stays Drake-free
    if name == "LegEdgeTracker":
        cls = _make_leaf_system()
        globals()["LegEdgeTracker"] = cls
        return cls
    raise AttributeError(name)
