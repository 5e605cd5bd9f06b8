"""Campaigns on a real local Dask cluster that loses a worker or its scheduler.

The scheduler and two single-thread workers run as separate processes on 127.0.0.1, started and
stopped here by PID; `legvision calibrate` is the subject, in a subprocess. A lost worker's tasks are
recomputed by the other one and the results equal a local run's; a lost scheduler ends the run with
one line and exit 4, and a rerun resumes to the same results. The campaign starts on one worker and a
second joins later (data scattered at the start lived on the first only, and was lost with it). LEGVISION_DASK_REPS (default 200) sets the
repetitions (docs/cli_robustness.md reports a run with 40 of the former 0.5 s refined repetitions; since issue 16 a refined
repetition takes ~25 ms, so the campaign needs ~10x more of them to outlast a worker's start).
"""
from __future__ import annotations

import asyncio
import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from legvision.analysis.dask_cluster import scheduler_identity as _scheduler_identity

PY = sys.executable
REPS = int(os.environ.get("LEGVISION_DASK_REPS", "200"))
NOISE = "0.1"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _workers(address: str) -> int:
    try:
        return len(asyncio.run(asyncio.wait_for(_scheduler_identity(address, 1.0), 2.0)).get("workers", {}))
    except (OSError, TimeoutError, asyncio.TimeoutError):
        return -1


class LocalCluster:
    """A dask scheduler and `n` workers (no nanny: a killed worker stays dead), each its own process."""

    def __init__(self, tmp: Path, n: int = 2):
        port = _free_port()
        self.address, self.log_path = f"tcp://127.0.0.1:{port}", tmp / "cluster.log"
        self.log = open(self.log_path, "w")
        self.scheduler = subprocess.Popen([PY, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                                           "--port", str(port), "--no-dashboard"], stdout=self.log, stderr=self.log)
        self.workers = []
        for _ in range(n):
            self.add_worker()

    def add_worker(self):
        self.workers.append(subprocess.Popen([PY, "-m", "distributed.cli.dask_worker", self.address, "--nthreads", "1",
                                              "--no-nanny", "--no-dashboard", "--host", "127.0.0.1"],
                                             stdout=self.log, stderr=self.log))
        deadline = time.monotonic() + 60
        while _workers(self.address) < sum(w.poll() is None for w in self.workers):
            assert time.monotonic() < deadline, self.log_path.read_text()
            time.sleep(0.2)

    def stop(self):
        for p in [*self.workers, self.scheduler]:
            if p.poll() is None:
                p.kill()
            p.wait()


@pytest.fixture
def cluster(tmp_path):
    c = LocalCluster(tmp_path, n=1)
    yield c
    c.stop()


def _calibrate(out: Path, *extra) -> subprocess.Popen:
    return subprocess.Popen([PY, "-m", "legvision.cli.main", "calibrate", "--method", "refined", "--reps", str(REPS),
                             "--noise-deg", NOISE, "--out", str(out), "--quiet", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_reps(out: Path, k: int, proc: subprocess.Popen):
    while len(list((out / "reps").glob("rep_*.json"))) < k:
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)


def _reps(out: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted((out / "reps").glob("rep_*.json"))]


@pytest.fixture(scope="module")
def local_run(tmp_path_factory) -> list[dict]:
    out = tmp_path_factory.mktemp("local") / "o"
    proc = _calibrate(out, "--workers", "1")
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    return _reps(out)


def test_losing_a_worker_midway_gives_the_local_results(cluster, tmp_path, local_run):
    """The first worker is the only one when the campaign starts; a second joins; the first is killed."""
    out = tmp_path / "dask"
    proc = _calibrate(out, "--dask-scheduler", cluster.address)
    _wait_for_reps(out, 1, proc)
    cluster.add_worker()
    assert proc.poll() is None and len(_reps(out)) < REPS, "the campaign ended before the worker was killed"
    cluster.workers[0].kill()  # SIGKILL: its tasks in flight and the data it holds are lost with it
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    assert cluster.workers[0].wait() != 0 and cluster.workers[1].poll() is None
    assert _reps(out) == local_run and len(local_run) == REPS


def test_losing_the_scheduler_stops_in_one_line_and_the_rerun_resumes(cluster, tmp_path, local_run):
    out = tmp_path / "dask"
    proc = _calibrate(out, "--dask-scheduler", cluster.address, "--dask-timeout", "2")
    _wait_for_reps(out, 2, proc)
    cluster.scheduler.kill()
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 4, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "lost the Dask scheduler" in lines[0] and "resume" in lines[0], err
    kept = len(_reps(out))
    assert 2 <= kept < REPS
    rerun = _calibrate(out, "--workers", "1")
    _, err = rerun.communicate(timeout=600)
    assert rerun.returncode == 0, err
    assert json.loads((out / "summary.json").read_text())["repetitions_resumed"] == kept
    assert _reps(out) == local_run


def test_an_address_that_is_not_a_dask_scheduler_fails_within_the_timeout(tmp_path):
    port = _free_port()
    http = subprocess.Popen([PY, "-m", "http.server", str(port), "--bind", "127.0.0.1"], cwd=tmp_path,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 30
        while True:  # wait for the HTTP server to listen
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                assert time.monotonic() < deadline
                time.sleep(0.1)
        proc = subprocess.run([PY, "-m", "legvision.cli.main", "calibrate", "--dask-scheduler", f"tcp://127.0.0.1:{port}",
                               "--dask-timeout", "1", "--out", str(tmp_path / "o"), "--quiet"],
                              capture_output=True, text=True, timeout=120)
    finally:
        http.kill()
        http.wait()
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert "no Dask scheduler answered" in lines[0] and "1 s" in lines[0]
    assert not (tmp_path / "o").exists()


def test_a_failure_with_no_scheduler_answering_is_a_lost_scheduler_even_before_the_client_notices():
    """The connection can close before the Client's status leaves "running" (CI saw a CommClosedError
    reported as a failed cluster): with nothing answering at the address the message says the scheduler
    is lost; with a scheduler answering it says the cluster failed and names the exception."""
    from distributed.comm import CommClosedError

    from legvision.analysis.dask_cluster import failure_message

    class RunningClient:
        status = "running"

    exc = CommClosedError("in <TCP (closed) ConnectionPool.gather>: ConnectionResetError")
    nobody = f"tcp://127.0.0.1:{_free_port()}"
    message = failure_message(RunningClient(), nobody, exc, kept="cells")
    assert message.startswith("lost the Dask scheduler at " + nobody) and "cells written so far" in message


def test_a_failure_with_the_scheduler_still_answering_names_the_exception(cluster):
    from distributed.comm import CommClosedError

    from legvision.analysis.dask_cluster import failure_message

    class RunningClient:
        status = "running"

    exc = CommClosedError("a worker's connection closed\nsecond line")
    message = failure_message(RunningClient(), cluster.address, exc, kept="repetitions")
    assert message.startswith(f"the Dask cluster at {cluster.address} failed (CommClosedError: a worker's connection "
                              "closed)"), message
