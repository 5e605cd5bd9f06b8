"""Helpers shared by the commands: workspace-box flags, seeds, output folders, lists on the command line, emitting results."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from legvision.models.errors import ConfigError
from legvision.models.io import to_json_text, write_json_atomic


def add_box_arguments(p):
    """Workspace-box flags shared with `legvision stability`."""
    p.add_argument("--x", nargs=2, type=float, metavar=("MIN", "MAX"), help="platform x range, m (default -0.1 0.1)")
    p.add_argument("--y", nargs=2, type=float, metavar=("MIN", "MAX"), help="platform y range, m (default -0.1 0.1)")
    p.add_argument("--z", nargs=2, type=float, metavar=("MIN", "MAX"),
                   help="platform height range, m (default: home height to 0.17 m above it)")
    for name in ("roll", "pitch", "yaw"):
        p.add_argument(f"--{name}-deg", nargs=2, type=float, metavar=("MIN", "MAX"), help=f"{name} range, deg (default -20 20)")


def box_from_args(args, geometry):
    """WorkspaceBox from the flags over analysis.stability.default_box."""
    from legvision.analysis.stability import WorkspaceBox, default_box


    box = default_box(geometry)
    low, high = box.low.copy(), box.high.copy()
    for k, name in enumerate(("x", "y", "z", "roll_deg", "pitch_deg", "yaw_deg")):
        value = getattr(args, name, None)
        if value is not None:
            flag = "--" + name.replace("_", "-")
            if not np.all(np.isfinite(value)):
                raise ConfigError(f"{flag}: bounds must be finite numbers, got {value[0]} {value[1]}")
            if value[0] > value[1]:
                raise ConfigError(f"{flag}: the lower bound exceeds its upper bound ({value[0]} > {value[1]})")
            lo, hi = (np.deg2rad(value) if name.endswith("deg") else np.asarray(value, dtype=float))
            low[k], high[k] = lo, hi
    return WorkspaceBox(low, high)


def checked_seed(cfg, seed: int | None) -> int:
    """The --seed flag, or the configuration's noise.seed; ConfigError if negative (numpy refuses it)."""
    seed = cfg.seed if seed is None else seed
    if seed < 0:
        raise ConfigError(f"seed must be a non-negative integer, got {seed} (--seed or noise.seed)")
    return seed


def setup(args, check):
    """Common start of the analysis commands: validate flags and --out, load the configuration, box and seed."""
    from legvision.models.config import load_config

    check(args)
    cfg = load_config(args.config, args.set)
    box = box_from_args(args, cfg.geometry)
    seed = checked_seed(cfg, args.seed)
    claim_output_folder(args.out, args)
    return cfg, box, seed


def emit(args, name: str, result: dict, text) -> int:
    """Write {args.out}/{name}.json atomically; print it (--json) or the text summary `text(result)`."""
    write_json_atomic(f"{args.out}/{name}.json", result)
    print(to_json_text(result), end="") if args.json else print(text(result))
    return 0


def floats(text: str, n: int, name: str) -> list[float]:
    """'1,2,3' -> [1.0, 2.0, 3.0]; ConfigError naming the flag unless exactly n numbers."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise ConfigError(f"{name}: expected {n} comma-separated numbers, got {text!r}") from None
    if len(values) != n:
        raise ConfigError(f"{name}: expected {n} comma-separated numbers, got {text!r}")
    return values


def parse_legs(text: str) -> list[int]:
    """'0,1,2' -> [0, 1, 2] (checked by the controller: distinct, in 0..5, at least three)."""
    from legvision.systems.leg_servo_controller import check_leg_selection
    try:
        legs = [int(v) for v in text.split(",") if v.strip() != ""]
    except ValueError:
        raise ConfigError(f"--legs: expected comma-separated leg indices such as 0,2,4, got {text!r}") from None
    return list(check_leg_selection(legs))


def check_output_folder(out: str | Path, flag: str = "--out") -> None:
    """ConfigError unless `out` is, or can be created as, a writable folder. Creates nothing that stays.

    Writability is tried (a temporary folder made and removed in the nearest existing ancestor), not
    read from permission bits, so it also holds for root, read-only mounts and /proc.
    """

    out = Path(out)
    if out.is_symlink() and not out.exists():
        raise ConfigError(f"{flag} {out} is a symbolic link to {os.readlink(out)}, which does not exist")
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{flag} {out} exists and is not a folder")
    parent = out
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise ConfigError(f"{flag} {out}: {parent} is not a folder")
    try:
        os.rmdir(tempfile.mkdtemp(dir=parent, prefix=".legvision-write-test-"))
    except OSError as exc:
        raise ConfigError(f"{flag} {out}: cannot write into {parent} ({exc.strerror})") from None


def check_output_file(path: str | Path, flag: str = "--out") -> None:
    """ConfigError unless `path` can be written as a file (not a folder; its folder writable)."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{flag} {path} is a folder; give a file name")
    check_output_folder(path.parent, flag)


# --- one consistent set of results per output folder ---------------------------------------------------------

RUN_MARKER = ".legvision-run.json"  # which command wrote the folder's results
LOCK_NAME = ".legvision.lock"  # flock'ed while a run uses the folder (released by the kernel, even on SIGKILL)
RESUMABLE = ("calibrate", "reproduce")  # their own manifests decide whether a rerun resumes
_claimed: list[dict] = []


def _results(out: Path) -> list[str]:
    return sorted(p.name for p in out.iterdir() if not p.name.startswith("."))


def remove_stale_temp_files(out: Path) -> None:
    """Temporary files of models.io's atomic writes left by a killed run (only called under the lock)."""
    for tmp in [*out.glob(".*.tmp"), *out.glob("*/.*.tmp")]:
        try:
            tmp.unlink()
        except OSError:
            pass


def claim_output_folder(out: str | Path, args, flag: str = "--out", command: str | None = None,
                        resumable: bool | None = None) -> Path:
    """Make `out` this run's folder: checked writable, locked, stale temp files removed, and refused when it
    holds another run's results unless args.replace (then those results are removed first). The same
    resumable command (calibrate, reproduce, or `resumable`) may reuse its folder: its own saved settings
    decide. `command` names the run in the folder's marker (default: args.command)."""
    import fcntl
    import json
    import shutil

    check_output_folder(out, flag)
    out = Path(out)
    command = command or args.command
    resumable = command in RESUMABLE if resumable is None else resumable
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    made = [name for name in (LOCK_NAME, RUN_MARKER) if not (out / name).exists()]
    claim = {"out": out, "created": created, "made": made, "results": None, "fd": None}
    _claimed.append(claim)
    fd = os.open(out / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o666)
    claim["fd"] = fd
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        claim["busy"] = True
        raise ConfigError(f"{flag} {out} is in use by another legvision run (it holds {out / LOCK_NAME})") from None
    remove_stale_temp_files(out)
    results = _results(out)
    previous = None
    if (out / RUN_MARKER).exists():
        try:
            previous = json.loads((out / RUN_MARKER).read_text()).get("command")
        except (OSError, ValueError, AttributeError):
            previous = None
    elif (out / "campaign.json").exists():
        previous = "calibrate"
    elif "summary.json" in results:
        previous = "an earlier legvision version"
    if results and not (resumable and previous == command):
        what = (f"legvision {previous}" if previous and previous != "an earlier legvision version"
                else (previous or "files not written by legvision"))
        listed = ", ".join(results[:4]) + (", ..." if len(results) > 4 else "")
        if not getattr(args, "replace", False):
            raise ConfigError(f"{flag} {out} holds the results of another run ({what}: {listed}); "
                              "add --replace to replace them, or choose another folder")
        if previous is None:
            raise ConfigError(f"{flag} {out} holds files not written by legvision ({listed}); --replace only replaces "
                              "a legvision run's results: choose another folder")
        for name in results:
            path = out / name
            shutil.rmtree(path) if path.is_dir() and not path.is_symlink() else path.unlink()
        results = []
    write_json_atomic(out / RUN_MARKER, {"command": command, "pid": os.getpid()})
    claim["results"] = results
    return out


def release_output_folders(succeeded: bool) -> None:
    """Unlock the claimed folders; after a failure that wrote nothing, leave them as they were found."""
    while _claimed:
        claim = _claimed.pop()
        out = claim["out"]
        try:
            if not succeeded and not claim.get("busy") and (claim["results"] is None or _results(out) == claim["results"]):
                for name in claim["made"]:
                    (out / name).unlink(missing_ok=True)
                if claim["created"] and not any(out.iterdir()):
                    out.rmdir()
        except OSError:
            pass
        finally:
            if claim["fd"] is not None:
                os.close(claim["fd"])


def preset_config(path, overrides, scenario: str | None):
    """The configuration of --config, then the scenario preset `scenario` (models/config.scenario_overrides; None:
    none), then the --set overrides."""
    from legvision.models.config import load_config, scenario_overrides

    if scenario is None:
        return load_config(path, overrides)
    cfg = load_config(path)
    return cfg.with_overrides([*scenario_overrides(cfg, scenario), *(overrides or [])])
