"""The output directory's lock (issue #11 item 1): one run at a time, the holder named, no stale lock.

Reference values: a sweep's results are compared, bit for bit, with the same sweep run alone from scratch in
this process; the holder's pid is the pid of the process this test started.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from gripforce import cli
from gripforce.errors import ConfigError
from gripforce.sweep import DirectoryLocked, OutputLock, sweep
from gripforce.sweep.lock import LOCK_FILE

SMALL = ["--controller", "vss-ao", "--k-w", "100:10000:6", "--b-w", "100:1000:2", "--noise-std", "0.01",
         "--seed", "3", "--chunk-size", "4", "--quiet", "--no-plots"]


def _frame(out: Path) -> pd.DataFrame:
    return pd.read_parquet(out / "results.parquet")


def _assert_same(a: pd.DataFrame, b: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(a.reset_index(drop=True), b.reset_index(drop=True), check_exact=True)


# ------------------------------------------------------------------------------------------------- lock
_HOLD = ("import sys, time\nfrom gripforce.sweep import OutputLock\n"
         "with OutputLock(sys.argv[1], command='holder-cmd'):\n    print('locked', flush=True)\n    time.sleep(600)\n")


def test_lock_names_the_holder_and_dies_with_it(tmp_path):
    d = tmp_path / "o"
    d.mkdir()
    proc = subprocess.Popen([sys.executable, "-c", _HOLD, str(d)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "locked"
        with pytest.raises(DirectoryLocked) as exc:
            with OutputLock(d):
                pass
        msg = str(exc.value)
        assert f"pid {proc.pid}" in msg and "holder-cmd" in msg and "started 20" in msg
        assert os.uname().nodename in msg
        proc.send_signal(signal.SIGKILL)  # no clean-up of any kind
        proc.wait(timeout=30)
        with OutputLock(d):  # no stale lock
            holder = json.loads((d / LOCK_FILE).read_text())
            assert holder["pid"] == os.getpid()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_lock_is_reentrant_in_one_thread_only(tmp_path):
    import threading

    d = tmp_path / "o"
    d.mkdir()
    errors = []
    with OutputLock(d):
        with OutputLock(d):  # the CLI holds the directory and calls sweep() into it
            pass

        def other():
            try:
                with OutputLock(d):
                    pass
            except DirectoryLocked as exc:
                errors.append(str(exc))

        t = threading.Thread(target=other)
        t.start()
        t.join()
    assert len(errors) == 1 and "this process" in errors[0]
    with OutputLock(d):  # released after the outer exit
        pass


# A process that imports everything, says it is ready, waits for the start signal, then runs the CLI: so that
# two runs reach the lock within milliseconds of each other, not a process start-up apart.
_AT_SIGNAL = ("import os, sys, time\nfrom gripforce import cli\nimport gripforce.sweep, pyarrow.parquet\n"
              "open(sys.argv[1] + '.' + str(os.getpid()), 'w').close()\n"
              "while not os.path.exists(sys.argv[1]):\n    time.sleep(0.0005)\n"
              "sys.exit(cli.main(sys.argv[2:]))\n")


def _start_together(argvs, go: Path) -> list[subprocess.Popen]:
    procs = [subprocess.Popen([sys.executable, "-c", _AT_SIGNAL, str(go), "sweep", *a], stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True) for a in argvs]
    t0 = time.monotonic()
    while len(list(go.parent.glob(go.name + ".*"))) < len(procs):
        assert time.monotonic() - t0 < 120, "the runs did not start"
        time.sleep(0.01)
    go.touch()
    for p in procs:
        p.wait(timeout=300)
    return procs


A_ARGV = ["--controller", "vss-ao", "--monte-carlo", "300", "--seed", "1", "--quiet", "--no-plots"]
B_ARGV = ["--controller", "pi", "--monte-carlo", "200", "--seed", "2", "--noise-std", "0.01", "--quiet",
          "--no-plots"]


@pytest.mark.slow
def test_two_sweeps_into_one_out(tmp_path):
    """20 times, two different sweeps start together into one --out: one is refused (exit 2, the holder named),
    the other's results are exact and its manifest alone is on disk."""
    want = {}
    for name, argv in (("A", A_ARGV), ("B", B_ARGV)):
        assert cli.main(["sweep", *argv, "--out", str(tmp_path / f"ref{name}")]) == 0
        want[name] = (_frame(tmp_path / f"ref{name}"),
                      json.loads((tmp_path / f"ref{name}" / "manifest.json").read_text())["sweep"])
    winners = []
    for rep in range(20):
        out = tmp_path / f"o{rep}"
        pa_, pb = _start_together([[*A_ARGV, "--out", str(out)], [*B_ARGV, "--out", str(out)]],
                                  tmp_path / f"go{rep}")
        errs = [pa_.stderr.read(), pb.stderr.read()]
        codes = [pa_.returncode, pb.returncode]
        assert sorted(codes) == [0, 2], (codes, errs)
        win = codes.index(0)
        lose, winner = 1 - win, (pa_, pb)[win]
        assert "in use by another sweep" in errs[lose] and f"pid {winner.pid}" in errs[lose], errs[lose]
        assert "Traceback" not in errs[0] + errs[1]
        name = "AB"[win]
        winners.append(name)
        _assert_same(_frame(out), want[name][0])
        m = json.loads((out / "manifest.json").read_text())
        assert m["sweep"] == want[name][1] and len(m["runs"]) == 1 and m["status"] == "complete"
        assert not list(out.rglob(".*tmp*"))
    print("winners:", "".join(winners))


def test_concurrent_resumes_lose_no_history(tmp_path):
    out = tmp_path / "o"
    assert cli.main(["sweep", *SMALL, "--out", str(out)]) == 0
    want = _frame(out)
    procs = _start_together([[*SMALL, "--out", str(out), "--resume"]] * 3, tmp_path / "go")
    ok = sum(p.returncode == 0 for p in procs)
    for p in procs:
        err = p.stderr.read()
        assert p.returncode in (0, 2) and "Traceback" not in err
        if p.returncode == 2:
            assert "in use by another sweep: pid" in err
    m = json.loads((out / "manifest.json").read_text())
    assert len(m["runs"]) == 1 + ok >= 2  # every run that ran is in the history
    _assert_same(_frame(out), want)


def test_python_api_refuses_a_locked_directory(tmp_path):
    d = tmp_path / "o"
    d.mkdir()
    proc = subprocess.Popen([sys.executable, "-c", _HOLD, str(d)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "locked"
        with pytest.raises(ConfigError, match=f"pid {proc.pid}"):
            sweep(k_w=[100.0], b_w=[100.0], out=d)
        assert sorted(p.name for p in d.iterdir()) == [LOCK_FILE]  # nothing written
    finally:
        proc.kill()
        proc.wait()
