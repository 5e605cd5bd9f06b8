"""A mechanism calibration recording (2005 paper, Table I): what `calibrate-mechanism --input` reads.

Per photograph ("view"): the camera location it was taken from, what it is for, and the image edges of the
bars it shows, as edge points in pixels (the raw, distorted image); beside them the camera's intrinsics and
the encoders' actuated joint values. legvision has no detector for a mechanism's bars, so the edge points
are the recording's own (any line or edge detector: two or more points along each edge):

- intrinsics: image size, K, plumb-bob distortion (CameraInfo / intrinsics.json, models.recording);
- joint states: the n actuated joint values (m), named by the first n of recording.joint_names;
- views: time, location (1-based), kind "locked" (step 1: actuator `leg` locked at position `group`, the leg's
  orientations changed by moving the others) or "pose" (steps 2-4: pose `group` of the pose set, the same
  poses from every location), then the edge points: leg, bar, edge (1 or 2), x, y (pixels), ordered along
  the bar from its actuator end A_j to its end-effector end B_j.

Carriers (models.recording_bag, models.recording_folder): a ROS 2 bag with the topic recording.mechanism_views_topic
of type legvision_msgs/msg/MechanismView (its definition, VIEW_MSG, is stored in the bag), or a folder with
views.csv (time_ns,location,kind,leg,group) and bar_edges.csv (time_ns,leg,bar,edge,x,y) beside intrinsics.json
and joint_states.csv. Images may be in the recording too; they are not read. Legs, bars and groups are 1-based in
the files and 0-based here.
"""
from __future__ import annotations

import csv
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from legvision.models.errors import RecordingError
from legvision.models.recording import Carrier, seconds

KINDS = ("locked", "pose")
VIEWS, EDGES = "views.csv", "bar_edges.csv"
VIEW_TYPE = "legvision_msgs/msg/MechanismView"
VIEW_MSG = """std_msgs/Header header
uint32 location
string kind
uint32 leg
uint32 group
uint32[] point_leg
uint32[] point_bar
uint32[] point_edge
float64[] x
float64[] y
"""


@dataclass(frozen=True)
class MechanismView:
    """One photograph: location, kind, locked leg (-1 for a pose), group; edge points {(leg, bar): [(k, 2), (k, 2)]}."""

    index: int
    time_ns: int
    location: int
    kind: str
    leg: int
    group: int
    edges: dict
    where: str

    def name(self) -> str:
        return f"{self.where}: view {self.index} at {seconds(self.time_ns)}"


def make_view(index: int, time_ns: int, location: int, kind: str, leg: int, group: int, points, where: str) -> MechanismView:
    """A MechanismView from 1-based labels and rows (leg, bar, edge, x, y) of edge points; RecordingError naming
    the view when a label is out of range or an edge has fewer than two points."""
    label = f"{where}: view {index} at {seconds(time_ns)}"
    if kind not in KINDS:
        raise RecordingError(f"{label}: kind {kind!r} is neither 'locked' (step 1) nor 'pose' (steps 2-4)")
    if location < 1 or group < 1 or (kind == "locked" and leg < 1):
        raise RecordingError(f"{label}: location, group and the locked leg are numbered from 1")
    edges = defaultdict(lambda: ([], []))
    for leg_j, bar, edge, x, y in points:
        if leg_j < 1 or bar < 1 or edge not in (1, 2) or not (np.isfinite(x) and np.isfinite(y)):
            raise RecordingError(f"{label}: edge point (leg {leg_j}, bar {bar}, edge {edge}, {x}, {y}) is out of range "
                                 "(legs and bars from 1, edge 1 or 2, finite pixels)")
        edges[(int(leg_j) - 1, int(bar) - 1)][int(edge) - 1].append((float(x), float(y)))
    out = {}
    for key, sides in sorted(edges.items()):
        if min(len(s) for s in sides) < 2:
            raise RecordingError(f"{label}: leg {key[0] + 1} bar {key[1] + 1} needs two edges of at least two points each")
        out[key] = [np.array(s) for s in sides]
    if kind == "locked" and not any(j == leg - 1 for j, _ in out):
        raise RecordingError(f"{label}: the locked leg {leg} has no edge points")
    return MechanismView(index, int(time_ns), location - 1, kind, leg - 1, group - 1, out, where)


def edge_rows(view_edges: dict) -> list[tuple[int, int, int, float, float]]:
    """Rows (leg, bar, edge, x, y), 1-based, of {(leg, bar): [points of edge 1, points of edge 2]} (0-based)."""
    return [(j + 1, b + 1, e + 1, float(x), float(y)) for (j, b), sides in sorted(view_edges.items())
            for e, pts in enumerate(sides) for x, y in pts]


# ---------------------------------------------------------------- folder carrier

class FolderViewsWriter(Carrier):
    """views.csv and bar_edges.csv of a recording folder (beside models.recording_folder's files), row by row."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._views, self._edges = open(self.path / VIEWS, "w", newline=""), open(self.path / EDGES, "w", newline="")
        self._view_rows, self._edge_rows = csv.writer(self._views), csv.writer(self._edges)
        self._view_rows.writerow(["time_ns", "location", "kind", "leg", "group"])
        self._edge_rows.writerow(["time_ns", "leg", "bar", "edge", "x", "y"])

    def write_view(self, time_ns: int, location: int, kind: str, leg: int, group: int, view_edges: dict) -> None:
        """Labels 0-based (leg -1 for a pose), written 1-based."""
        self._view_rows.writerow([int(time_ns), location + 1, kind, leg + 1, group + 1])
        self._edge_rows.writerows([int(time_ns), *r[:3], repr(r[3]), repr(r[4])] for r in edge_rows(view_edges))
        self._views.flush()
        self._edges.flush()

    def close(self) -> None:
        self._views.close()
        self._edges.close()


def _csv(path: Path, header: list[str]):
    """(line, row) after checking the header; RecordingError if the file is missing or its header differs."""
    try:
        f = open(path, newline="")
    except OSError as exc:
        raise RecordingError(f"cannot read {path}: {exc.strerror} (a mechanism recording needs {VIEWS} and {EDGES})") from None
    with f:
        rows = enumerate(csv.reader(f), start=1)
        got = next(rows, (1, []))[1]
        if got[:len(header)] != header:
            raise RecordingError(f"{path}: expected the header {','.join(header)}, got {','.join(got)!r}")
        yield from rows


def read_folder_views(path: str | Path):
    """The views of a recording folder in views.csv order; bar_edges.csv is read alongside (both sorted by time)."""
    path = Path(path)
    where = str(path / VIEWS)
    edges = _csv(path / EDGES, ["time_ns", "leg", "bar", "edge", "x", "y"])
    pending = next(edges, None)
    for k, (line, row) in enumerate(_csv(path / VIEWS, ["time_ns", "location", "kind", "leg", "group"])):
        try:
            t, location, kind, leg, group = int(row[0]), int(row[1]), row[2], int(row[3]), int(row[4])
        except (ValueError, IndexError):
            raise RecordingError(f"{where} line {line}: expected time_ns,location,kind,leg,group (integers but kind)") from None
        points = []
        while pending is not None and _edge_time(pending, path) <= t:
            e_line, e = pending
            if _edge_time(pending, path) == t:
                try:
                    points.append((int(e[1]), int(e[2]), int(e[3]), float(e[4]), float(e[5])))
                except (ValueError, IndexError):
                    raise RecordingError(f"{path / EDGES} line {e_line}: expected time_ns,leg,bar,edge,x,y") from None
            pending = next(edges, None)
        yield make_view(k, t, location, kind, leg, group, points, where)


def _edge_time(pending, path: Path) -> int:
    line, row = pending
    try:
        return int(row[0])
    except (ValueError, IndexError):
        raise RecordingError(f"{path / EDGES} line {line}: time_ns {row[:1]} is not an integer") from None
