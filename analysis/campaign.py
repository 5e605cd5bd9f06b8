"""Monte Carlo calibration campaigns (Section VI-C): N repetitions of noise + estimation, resumable.

Repetition r draws its noise from numpy.random.default_rng([seed, r]), so a repetition's result
does not depend on where or in which order it runs (local process pool, in-process, or a
dask.distributed cluster). Each repetition is written atomically to DIR/reps/rep_NNNNNN.json as it
finishes; DIR/campaign.json records the settings, and a new run with the same settings in the same
DIR resumes from the repetitions already there.
"""
from __future__ import annotations

import json
import multiprocessing as mp
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from legvision.analysis.calibration import (
    METHODS,
    CalibrationProblem,
    crlb,
    estimate_linear,
    estimate_refined,
    kinematic_edges,
    partial_mask,
    rms_point_error_bound,
)
from legvision.analysis.dask_cluster import connect_dask, gather_as_completed
from legvision.diagrams.calibration_procedure import record_extremal_edges
from legvision.models.errors import ConfigError
from legvision.models.io import read_json, write_json_atomic
from legvision.models.progress import progress_bar

MANIFEST_FORMAT = "legvision-calibration-campaign/1"


PATHS = ("kinematic", "diagram")
# Levenberg-Marquardt iterations of the refined estimator; a repetition that used them all is reported
# (summary "repetitions_at_iteration_cap"): it stopped at the cap, not at its convergence test.
REFINED_MAX_ITERATIONS = 50


def repetition_seed(seed: int, rep: int) -> int:
    """The integer seed of repetition `rep` (the camera's Generator is default_rng of it)."""
    return int(np.random.SeedSequence([int(seed), int(rep)]).generate_state(1, dtype=np.uint64)[0])


def repetition_rng(seed: int, rep: int) -> np.random.Generator:
    """The generator of repetition `rep` of a campaign seeded with `seed`."""
    return np.random.default_rng(repetition_seed(seed, rep))


def run_repetition(problem: CalibrationProblem, method: str, amplitude_rad: float, seed: int, rep: int,
                   path: str = "kinematic", cfg=None) -> dict:
    """One repetition: noisy edges of all configurations, one estimate, its errors (SI units).

    path "kinematic": poses from forward kinematics (kinematic_edges); "diagram": the Drake plant driven
    through the configurations, edges from its LegCamera, lengths from its encoders (needs cfg).
    """
    q = problem.q
    if path == "diagram":
        edges, q, _ = record_extremal_edges(cfg, problem, float(np.rad2deg(amplitude_rad)), repetition_seed(seed, rep))
    else:
        edges = kinematic_edges(problem, amplitude_rad, repetition_rng(seed, rep))
    g = problem.geometry
    visible = partial_mask(problem.visible)  # eq. (39) per leg: only the (configuration, leg) pairs seen
    est = estimate_linear(edges, g.leg_radius, visible)
    if method == "refined":
        est = estimate_refined(edges, q, g.leg_radius, amplitude_rad, initial=est, p_WA_design=g.p_WA, visible=visible,
                               max_iterations=REFINED_MAX_ITERATIONS)
    err = est.p_CA - problem.p_CA_true
    result = {"rep": rep, "method": method, "p_CA": est.p_CA, "p_CA_std": est.p_CA_std,
              "point_error_m": np.linalg.norm(err, axis=1), "max_component_error_m": float(np.max(np.abs(err)))}
    if method == "refined":
        result["joint_offsets_m"] = est.extra["joint_offsets"]
        result["iterations"] = est.extra["iterations"]
        result["variance_factor"] = est.extra["variance_factor"]
    return result


def run_chunk(problem: CalibrationProblem, method: str, amplitude_rad: float, seed: int, reps: list[int],
              path: str = "kinematic", cfg=None) -> list[dict]:
    """Several repetitions in one worker (module-level, so process pools and dask can ship it)."""
    return [run_repetition(problem, method, amplitude_rad, seed, r, path, cfg) for r in reps]


# ---------------------------------------------------------------------------------------------
# Files: manifest, per-repetition results, resume
# ---------------------------------------------------------------------------------------------


def campaign_manifest(problem, method, noise_deg, seed, config_raw, path) -> dict:
    return {"format": MANIFEST_FORMAT, "method": method, "noise_deg": float(noise_deg), "seed": int(seed), "path": path,
            "configurations": list(problem.labels), "config": config_raw or {}}


def rep_path(out_dir: Path, rep: int) -> Path:
    return Path(out_dir) / "reps" / f"rep_{rep:06d}.json"


def read_json_file(path: Path, what: str):
    """JSON of `path`; a missing or corrupt file is a ConfigError naming it (`what` says which file)."""
    return read_json(path, what)


def load_repetition(path: Path, rep: int, method: str) -> dict:
    """A repetition file written by a previous run, checked; ConfigError naming the file if corrupt."""
    data = read_json_file(path, "resume file")
    try:
        ok = (data["rep"] == rep and data["method"] == method)
        data["p_CA"] = np.asarray(data["p_CA"], dtype=float).reshape(6, 3)
        data["p_CA_std"] = np.asarray(data["p_CA_std"], dtype=float).reshape(6, 3)
        data["point_error_m"] = np.asarray(data["point_error_m"], dtype=float).reshape(6)
        data["max_component_error_m"] = float(data["max_component_error_m"])
    except (KeyError, TypeError, ValueError):
        ok = False
    if not ok or not np.all(np.isfinite(data["p_CA"])):
        raise ConfigError(f"corrupt resume file {path}: not repetition {rep} of a {method} campaign "
                          "(delete it to recompute that repetition)")
    return data


def prepare_campaign_dir(out_dir: Path, manifest: dict, reps: int) -> dict[int, dict]:
    """Write or check DIR/campaign.json; return the repetitions already done."""
    path = out_dir / "campaign.json"
    if path.exists():
        old = read_json_file(path, "resume file")
        keys = ("format", "method", "noise_deg", "seed", "path", "configurations", "config")
        if not isinstance(old, dict) or any(old.get(k) != json.loads(json.dumps(manifest[k])) for k in keys):
            raise ConfigError(f"{out_dir} holds a campaign with other settings ({path}); use another --out")
    else:
        write_json_atomic(path, manifest)
    done = {}
    for r in sorted(_saved_repetitions(out_dir / "reps")):
        if r < reps:
            done[r] = load_repetition(rep_path(out_dir, r), r, manifest["method"])
    return done


def _saved_repetitions(reps_dir: Path) -> list[int]:
    """The repetition numbers with a file in DIR/reps, from one listing of the folder (a stat per repetition
    took 30 s before a 3-million-repetition campaign could start)."""
    if not reps_dir.is_dir():
        return []
    found = []
    with os.scandir(reps_dir) as entries:
        for entry in entries:
            name = entry.name
            if name.startswith("rep_") and name.endswith(".json") and name[4:-5].isdigit():
                found.append(int(name[4:-5]))
    return found


# ---------------------------------------------------------------------------------------------
# Running: in-process, local process pool, dask.distributed
# ---------------------------------------------------------------------------------------------

# Repetitions per task: bounded whatever the campaign's size, so results are saved as they come and an
# interrupted campaign keeps all but the chunks in flight (linear ~1-10 ms a repetition, refined ~0.5 s).
CHUNK_REPETITIONS = {"linear": 200, "refined": 1}


def _chunks(todo: list[int], size: int) -> list[list[int]]:
    return [todo[i:i + size] for i in range(0, len(todo), size)]


def _chunk_size(method: str, path: str) -> int:
    return 1 if path == "diagram" else CHUNK_REPETITIONS[method]


def _run_on_dask(client, address, problem, method, amplitude_rad, seed, chunks, on_chunk, path, cfg) -> str:
    """Submit every chunk (the problem travels inside each task, not scattered: a task whose worker dies
    is recomputed elsewhere, while scattered data is lost with its holder)."""
    n_workers = max(1, sum(client.nthreads().values()))
    futures = [client.submit(run_chunk, problem, method, amplitude_rad, seed, c, path, cfg, pure=False, retries=2)
               for c in chunks]
    gather_as_completed(client, address, futures, lambda _fut, result: on_chunk(result), kept="repetitions")
    return f"dask ({n_workers} threads)"


def _worker_init(parent_pid: int) -> None:
    """In each pool worker: die with the parent (no orphans after a SIGKILL), leave Ctrl-C to the parent."""
    import signal
    import threading

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG (Linux)
    except (OSError, AttributeError):
        pass

    def watch():
        while os.getppid() == parent_pid:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def _run_chunk_args(args):
    return run_chunk(*args)


def _run_on_pool(workers, problem, method, amplitude_rad, seed, chunks, on_chunk, path, cfg) -> str:
    """A spawn process pool; on any exception (Ctrl-C included) its workers are terminated at once."""
    import signal

    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # inherited through spawn: no worker sees a Ctrl-C
    try:
        pool = mp.get_context("spawn").Pool(workers, initializer=_worker_init, initargs=(os.getpid(),))
    finally:
        signal.signal(signal.SIGINT, previous)
    try:
        tasks = [(problem, method, amplitude_rad, seed, c, path, cfg) for c in chunks]
        for results in pool.imap_unordered(_run_chunk_args, tasks):
            on_chunk(results)
        pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()
    return f"process pool ({workers} workers)"


def _execute(problem, method, amplitude_rad, seed, todo, workers, client, on_done, path, cfg, address=None):
    """Run the repetitions `todo` (on the dask `client` if given), calling on_done(result) as chunks finish."""
    chunks = _chunks(todo, _chunk_size(method, path))

    def on_chunk(results):
        for res in results:
            on_done(res)

    if client is not None:
        return _run_on_dask(client, address, problem, method, amplitude_rad, seed, chunks, on_chunk, path, cfg)
    # Linear repetitions cost ~1 ms: a process pool only pays off for the refined method.
    parallel = workers > 1 and len(todo) > 1 and (method == "refined" or path == "diagram" or len(todo) > 20000)
    if not parallel:
        for r in todo:
            on_done(run_repetition(problem, method, amplitude_rad, seed, r, path, cfg))
        return "in-process"
    return _run_on_pool(workers, problem, method, amplitude_rad, seed, chunks, on_chunk, path, cfg)


@dataclass
class CampaignResult:
    summary: dict
    repetitions: list  # dicts in repetition order


def check_campaign_inputs(method: str, noise_deg: float, reps: int, workers: int | None = None):
    if method not in METHODS:
        raise ConfigError(f"--method must be one of {', '.join(METHODS)}, got {method!r}")
    if not np.isfinite(noise_deg) or noise_deg < 0:
        raise ConfigError(f"--noise-deg must be a non-negative number of degrees, got {noise_deg}")
    if reps < 1:
        raise ConfigError(f"--reps must be at least 1, got {reps}")
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {workers}")


def run_campaign(problem: CalibrationProblem, method: str, noise_deg: float, reps: int, seed: int,
                 out_dir=None, workers: int | None = None, dask_scheduler: str | None = None,
                 progress: bool = True, config_raw: dict | None = None,
                 dask_timeout_s: float = 5.0, path: str = "kinematic", cfg=None) -> CampaignResult:
    """N repetitions of the calibration of Section VI-C and their summary (see module docstring)."""
    check_campaign_inputs(method, noise_deg, reps, workers)
    if path not in PATHS or (path == "diagram" and cfg is None):
        raise ConfigError(f"path must be one of {', '.join(PATHS)} (the diagram path needs the configuration)")
    workers = workers or os.cpu_count() or 1
    amplitude = float(np.deg2rad(noise_deg))
    t0 = time.perf_counter()
    out_dir = Path(out_dir) if out_dir is not None else None
    client = connect_dask(dask_scheduler, dask_timeout_s) if dask_scheduler else None  # before any file
    try:
        return _run(problem, method, noise_deg, reps, seed, out_dir, workers, client, progress, config_raw, amplitude,
                    t0, path, cfg, dask_scheduler)
    finally:
        if client is not None:
            client.close()


def _run(problem, method, noise_deg, reps, seed, out_dir, workers, client, progress, config_raw, amplitude, t0, path, cfg,
         address):
    manifest = campaign_manifest(problem, method, noise_deg, seed, config_raw, path)
    done = {} if out_dir is None else prepare_campaign_dir(out_dir, manifest, reps)
    resumed = len(done)
    todo = [r for r in range(reps) if r not in done]
    bar = progress_bar(reps, f"calibrate {method} {noise_deg:g} deg", progress, initial=resumed, unit="rep")

    def on_done(res):
        done[res["rep"]] = res
        if out_dir is not None:
            write_json_atomic(rep_path(out_dir, res["rep"]), res)
        bar.update()

    t_run = time.perf_counter()
    with bar:
        backend = (_execute(problem, method, amplitude, seed, todo, workers, client, on_done, path, cfg, address)
                   if todo else "resumed")
    run_time = time.perf_counter() - t_run
    results = [done[r] for r in range(reps)]
    summary = summarize(problem, method, noise_deg, seed, results)
    summary.update({"path": path, "repetitions_resumed": resumed, "backend": backend,
                    "seconds_per_repetition": run_time / len(todo) if todo else None,
                    "wall_time_s": time.perf_counter() - t0})
    if out_dir is not None:
        write_json_atomic(out_dir / "summary.json", summary)
    return CampaignResult(summary, results)


def summarize(problem: CalibrationProblem, method: str, noise_deg: float, seed: int, results: list[dict]) -> dict:
    """The campaign's JSON summary (errors in mm)."""
    point = np.array([r["point_error_m"] for r in results])  # (reps, 6)
    maxc = np.array([r["max_component_error_m"] for r in results])
    bound = crlb(method, problem, float(np.deg2rad(noise_deg)))
    rms = float(np.sqrt(np.mean(point**2)))
    bound_rms = rms_point_error_bound(bound)
    return {
        "method": method,
        "noise_deg": float(noise_deg),
        "reps": len(results),
        "seed": int(seed),
        "configurations_used": problem.n,
        "leg_observations_used": problem.leg_observations.tolist(),
        "configurations_skipped": [{"legs_at_max": lab, "reason": why} for lab, why in problem.skipped],
        "median_point_error_mm": 1e3 * float(np.median(point)),
        "median_max_component_error_mm": 1e3 * float(np.median(maxc)),
        "worst_component_error_mm": 1e3 * float(np.max(maxc)),
        "rms_point_error_mm": 1e3 * rms,
        "crlb_rms_point_error_mm": 1e3 * bound_rms,
        "rms_over_crlb": rms / bound_rms if bound_rms > 0 else None,
        "median_reported_std_mm": 1e3 * float(np.median(np.linalg.norm([r["p_CA_std"] for r in results], axis=-1))),
        **({"iteration_cap": REFINED_MAX_ITERATIONS,
            "repetitions_at_iteration_cap": sum(int(r.get("iterations", 0)) >= REFINED_MAX_ITERATIONS for r in results)}
           if method == "refined" else {}),
    }
