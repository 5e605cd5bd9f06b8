"""Annotated camera frames and animations: the tracked leg edges drawn over the rendered image.

`annotate_frame` draws each valid leg's two edges (h^e of eq. 15-16 as pixel lines, clipped to the
observed cylinder from A_i) in green and marks lost legs in red; `write_png` and `write_gif` save
atomically (models.io). `write_servo_media` re-renders a closed-loop run from its logged platform
poses and leg edges: a few annotated PNG frames and a GIF of the servo seen by the camera.
"""
from __future__ import annotations

import dataclasses
import io
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

from legvision.diagrams.posed_legs_scene import PosedLegsScene
from legvision.models.io import write_bytes_atomic
from legvision.models.lines import direction_from_edges

GREEN, RED, YELLOW = (40, 200, 40), (230, 40, 40), (240, 200, 0)


def _edge_segment(camera, p_CA, e1, e2, e, length):
    """Pixel end points of edge e between the feet of A_i and A_i + length u (u from eq. 17, rising)."""
    up_C = camera.X_CW.rotate(np.array([0.0, 0.0, 1.0]))
    u = direction_from_edges(e1, e2, up_C)
    ends = camera.project(np.stack([p_CA, p_CA + length * u]))
    l = camera.line_to_pixels(e)
    return [p - (l[:2] @ p + l[2]) * l[:2] for p in ends]


def annotate_frame(rgba: np.ndarray, cfg, edges: np.ndarray, valid: np.ndarray, length: float, text: str = "") -> np.ndarray:
    """RGB image with the tracked edges (6, 2, 3) of the valid legs drawn; invalid legs get a red cross at A_i."""
    cam = cfg.camera
    img = np.ascontiguousarray(np.asarray(rgba)[..., :3]).copy()
    p_CA = cam.X_CW.apply(cfg.geometry.p_WA)
    pix_A = cam.project(p_CA)
    for i in range(6):
        if valid[i] and np.all(np.isfinite(edges[i])) and np.any(edges[i] != 0):
            for k in range(2):
                a, b = _edge_segment(cam, p_CA[i], edges[i, 0], edges[i, 1], edges[i, k], length)
                if np.all(np.isfinite([a, b])):
                    cv2.line(img, tuple(np.round(a * 16).astype(int)), tuple(np.round(b * 16).astype(int)), GREEN, 2, cv2.LINE_AA, shift=4)
            colour, mark = YELLOW, str(i)
        else:
            colour, mark = RED, f"{i} lost"
        if np.all(np.isfinite(pix_A[i])):
            c = tuple(np.round(pix_A[i]).astype(int))
            cv2.putText(img, mark, (c[0] - 10, c[1] + 30), cv2.FONT_HERSHEY_SIMPLEX, 0.7, colour, 2, cv2.LINE_AA)
    if text:
        cv2.putText(img, text, (12, 30), cv2.FONT_HERSHEY_SIMPLEX, 0.8, (20, 20, 20), 2, cv2.LINE_AA)
    return img


def write_png(path: str | Path, rgb: np.ndarray) -> Path:
    ok, buf = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return write_bytes_atomic(path, buf.tobytes())


def write_gif(path: str | Path, frames: list[np.ndarray], fps: float, scale: float = 0.5) -> Path:
    """Animated GIF (Pillow, shipped with matplotlib) of RGB frames, downscaled by `scale`."""
    images = [Image.fromarray(cv2.resize(f, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)) for f in frames]
    images = [im.convert("P", palette=Image.ADAPTIVE, colors=64) for im in images]
    buf = io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return write_bytes_atomic(path, buf.getvalue())


def write_servo_media(cfg, result, out_dir: str | Path, n_frames: int = 4, gif_fps: float = 7.5,
                      max_gif_frames: int = 80, camera_index: int = 0) -> list[Path]:
    """Annotated frames and a GIF of a closed-loop run (result of diagrams.closed_loop.simulate_closed_loop).

    Frames are re-rendered from result.platform_poses; edges and visibility are the logged
    `leg_edges`/`leg_visibility` signals (the tracker's output at the same sample). Several cameras:
    camera k > 0 gets camera_frame_<name>_*.png and camera_servo_<name>.gif from its `leg_edges_k` signals
    (its latest frame at each logged sample of camera 0's rate).
    """

    out_dir = Path(out_dir)
    k_cam = int(camera_index)
    suffix = "" if k_cam == 0 else f"_{k_cam}"
    name = "" if k_cam == 0 else f"_{cfg.camera_names[k_cam]}"
    if k_cam:
        cfg = dataclasses.replace(cfg, camera=cfg.camera_models[k_cam])
    scene = PosedLegsScene(cfg)
    edges = np.asarray(result.signals[f"leg_edges{suffix}"]).reshape(-1, 6, 2, 3)
    valid = np.asarray(result.signals[f"leg_visibility{suffix}"]) > 0.5
    n = len(result.platform_poses)
    written = []
    stills = set(np.unique(np.linspace(0, n - 1, n_frames).round().astype(int)).tolist())
    step = max(1, int(np.ceil(n / max_gif_frames)))
    gif = []
    for k in range(0, n):
        if k not in stills and k % step:
            continue
        rgba = scene.render(result.platform_poses[k])
        img = annotate_frame(rgba, cfg, edges[k], valid[k], scene.observed_length, f"t = {result.times[k]:.2f} s")
        if k in stills:
            written.append(write_png(out_dir / f"camera_frame{name}_{k:04d}.png", img))
        if k % step == 0:
            gif.append(img)
    written.append(write_gif(out_dir / f"camera_servo{name}.gif", gif, gif_fps))
    return written


class TrackedFramesRecorder:
    """on_frame(k, rgba, TrackResult) callback: annotated stills of a few frames (and of the first frame
    with a lost leg) and a GIF of all frames, e.g. of the calibration's extremal configurations.
    Nothing is written before `finish` (a failed run leaves no partial media)."""

    def __init__(self, cfg, out_dir: str | Path, n: int, length: float, labels=None, n_stills: int = 4,
                 gif_scale: float = 0.5, prefix: str = "calibration_frame"):
        self.cfg, self.out_dir, self.length, self.labels = cfg, Path(out_dir), length, labels
        self.stills = set(np.unique(np.linspace(0, n - 1, n_stills).round().astype(int)).tolist())
        self.gif_scale, self.prefix = gif_scale, prefix
        self.gif, self.stills_rgb, self._lost_shown = [], {}, False

    def __call__(self, k, rgba, result) -> None:
        label = "" if self.labels is None else f" legs at max {self.labels[k]}"
        lost = not result.valid.all()
        img = annotate_frame(rgba, self.cfg, result.edges, result.valid, self.length,
                             f"configuration {k}{label}{' (leg lost)' if lost else ''}")
        if k in self.stills or (lost and not self._lost_shown):
            self._lost_shown |= lost
            self.stills_rgb[k] = img
        self.gif.append(cv2.resize(img, None, fx=self.gif_scale, fy=self.gif_scale, interpolation=cv2.INTER_AREA))

    def finish(self, gif_name: str = "calibration_configurations.gif", fps: float = 4.0) -> list[Path]:
        written = [write_png(self.out_dir / f"{self.prefix}_{k:02d}.png", img) for k, img in sorted(self.stills_rgb.items())]
        if self.gif:
            written.append(write_gif(self.out_dir / gif_name, self.gif, fps, scale=1.0))
        return written
