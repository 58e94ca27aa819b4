"""Sweeps on Dask that lose their workers or their scheduler (issue #11 item 8), on real clusters.

Reference values: a run of the same sweep in this process, in-process backend, from scratch (the issue asks for
the same bits whatever the backend and whatever was lost). The kills are SIGKILLs of processes this test
started, by pid.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

from gripforce import cli
from gripforce.simulate import Scenario, Sensor
from gripforce.sweep import sweep

distributed = pytest.importorskip("distributed")

NOISY = Scenario(sensor=Sensor(noise_std_N=0.01))
ARGV = ["--controller", "vss-ao", "--monte-carlo", "60", "--seed", "8", "--noise-std", "0.01",
        "--gripper-uncertainty", "0.1", "--chunk-size", "1", "--quiet", "--no-plots"]


def _serial(tmp_path: Path) -> pd.DataFrame:
    out = tmp_path / "serial"
    assert cli.main(["sweep", *[a for a in ARGV if a != "--quiet"], "--quiet", "--out", str(out)]) == 0
    return pd.read_parquet(out / "results.parquet")


def _assert_same(a: pd.DataFrame, b: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(a.reset_index(drop=True), b.reset_index(drop=True), check_exact=True)


def _wait_parts(out: Path, n: int, proc: subprocess.Popen | None = None, timeout: float = 300) -> int:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        k = len(list((out / "parts").glob("part-*.parquet"))) if (out / "parts").is_dir() else 0
        if k >= n or (proc is not None and proc.poll() is not None):
            return k
        time.sleep(0.005)
    raise AssertionError(f"fewer than {n} parts after {timeout} s")


def _kill(pid: int) -> None:
    try:
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def test_every_worker_killed_replacements_finish(tmp_path):
    """A LocalCluster's nannies start replacement workers; the sweep, which sends its spec with every task,
    carries on on them and ends with the same bits as the in-process run."""
    want = _serial(tmp_path)
    kw = dict(controllers="vss-ao", monte_carlo=60, seed=8, gripper_uncertainty=0.1)
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       dashboard_address=None, silence_logs=50)
    try:
        with distributed.Client(cluster) as client:
            pids = sorted(client.run(os.getpid).values())
            out = tmp_path / "o"
            seen: list[int] = []

            def killer() -> None:
                seen.append(_wait_parts(out, 3))
                for pid in pids:
                    _kill(pid)

            t = threading.Thread(target=killer)
            t.start()
            r = sweep(NOISY, chunk_size=1, client=client, out=out, **kw)
            t.join()
            assert seen and seen[0] < 60  # the workers died mid-sweep
            new = sorted(client.run(os.getpid).values())
            assert set(new).isdisjoint(pids)  # the cluster finished on replacement workers
            _assert_same(r.to_dataframe(), want)
            assert r.manifest["timing"]["chunks_run"] == 60
    finally:
        cluster.close()


def _free_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _start_cluster(port: int) -> tuple[subprocess.Popen, subprocess.Popen]:
    """A scheduler and one worker without a nanny (so nothing replaces it), as separate processes."""
    addr = f"tcp://127.0.0.1:{port}"
    sched = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                              "--port", str(port), "--no-dashboard"], stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
    worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", addr, "--nthreads", "1",
                               "--no-nanny", "--no-dashboard"], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    t0 = time.monotonic()
    while True:
        try:
            with distributed.Client(addr, timeout=5) as c:
                if c.scheduler_info()["workers"]:
                    return sched, worker
        except (OSError, TimeoutError):
            pass
        assert time.monotonic() - t0 < 120, "the Dask cluster did not start"
        time.sleep(0.2)


@pytest.mark.parametrize("lost", ["workers", "scheduler"])
def test_lost_cluster_ends_with_exit_2_and_resume_finishes(tmp_path, capsys, lost):
    want = _serial(tmp_path)
    port = _free_port()
    sched, worker = _start_cluster(port)
    out = tmp_path / "o"
    try:
        proc = subprocess.Popen([sys.executable, "-m", "gripforce.cli", "sweep", *ARGV, "--out", str(out),
                                 "--scheduler", f"tcp://127.0.0.1:{port}", "--scheduler-timeout", "3"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        n = _wait_parts(out, 3, proc)
        assert proc.poll() is None and n < 60, "the sweep ended before the loss"
        _kill(worker.pid if lost == "workers" else sched.pid)
        err = proc.communicate(timeout=120)[1]
    finally:
        for p in (worker, sched):
            _kill(p.pid)
            p.wait()
    assert proc.returncode == 2, err
    assert "Traceback" not in err
    want_msg = "no Dask worker left for 3 s" if lost == "workers" else "lost the connection to the Dask scheduler"
    mine = [ln for ln in err.splitlines() if ln.startswith("gripforce sweep: error: ")]
    assert len(mine) == 1 and want_msg in mine[0] and "--resume" in mine[0], err
    m = json.loads((out / "manifest.json").read_text())
    assert m["status"] == "running" and not (out / "results.parquet").exists()
    # --resume, here in-process: the parts written before the loss verify, the rest is computed
    try:
        rc = cli.main(["sweep", *ARGV, "--out", str(out), "--resume"])
    except SystemExit as exc:
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == 0, err
    t = json.loads((out / "manifest.json").read_text())["timing"]
    assert t["chunks_resumed"] >= 3 and t["chunks_resumed"] + t["chunks_run"] == 60
    _assert_same(pd.read_parquet(out / "results.parquet"), want)
