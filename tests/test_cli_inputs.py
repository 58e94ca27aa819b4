"""Issue #11 items 6-7: every class of input that used to end in a traceback gives exit 2 and one line that names
the input, its value (at most 80 characters) and the valid range.

The expected domains and bounds are typed in here from the documentation (gripforce.limits, the params domains),
not read from the code.
"""

from __future__ import annotations

import contextlib
import errno
import itertools
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from _cli import TINY, TINY_SET, assert_usage_error, run

CLI = [sys.executable, "-m", "gripforce.cli"]


# ------------------------------------------------------------------------------------------ filesystems
def _mount_tmpfs(path: Path, options: str) -> bool:
    path.mkdir(parents=True, exist_ok=True)
    try:
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)], capture_output=True)
    except OSError:
        return False
    return done.returncode == 0


def _umount(path: Path) -> None:
    subprocess.run(["umount", "-l", str(path)], capture_output=True)


@pytest.fixture
def ro_dir(tmp_path):
    """A read-only directory: a read-only tmpfs (root ignores permission bits), else mode 0555 for non-root."""
    d = tmp_path / "ro"
    if _mount_tmpfs(d, "ro,size=64k"):
        yield d
        _umount(d)
        return
    if os.geteuid() == 0:
        pytest.skip("cannot mount a read-only tmpfs, and root writes into a 0555 directory")
    d.mkdir(exist_ok=True)
    d.chmod(0o555)
    yield d
    d.chmod(0o755)


@pytest.fixture
def full_dir(tmp_path):
    """A directory on a 256 kB tmpfs filled to the last byte: creating a file works, writing data gives ENOSPC."""
    d = tmp_path / "full"
    if not _mount_tmpfs(d, "size=256k"):
        pytest.skip("cannot mount a small tmpfs to fill")
    fd = os.open(d / "filler", os.O_WRONLY | os.O_CREAT, 0o600)
    with contextlib.suppress(OSError):
        while True:
            os.write(fd, b"\0" * 4096)
    os.close(fd)
    yield d
    _umount(d)


# ------------------------------------------------------------------------------ outputs checked up front
def test_plot_into_read_only_dir_fails_before_the_run(ro_dir):
    line = assert_usage_error(run(["simulate", *TINY, "--plot", str(ro_dir / "x.png")]), "--plot")
    assert "not writable" in line


def test_plot_onto_a_directory_named_png(tmp_path):
    (tmp_path / "x.png").mkdir()
    line = assert_usage_error(run(["simulate", *TINY, "--plot", str(tmp_path / "x.png")]), "--plot")
    assert "is a directory" in line


def test_plot_onto_a_dangling_symlink(tmp_path):
    (tmp_path / "x.png").symlink_to(tmp_path / "nowhere" / "y.png")
    line = assert_usage_error(run(["identify", "--duration", "0.001", "--plot", str(tmp_path / "x.png")]), "--plot")
    assert "dangling symbolic link" in line


def test_out_onto_a_dangling_symlink_and_a_file(tmp_path):
    (tmp_path / "link").symlink_to(tmp_path / "nowhere")
    assert "dangling" in assert_usage_error(run(["simulate", *TINY, "--out", str(tmp_path / "link")]), "--out")
    (tmp_path / "f").write_text("x")
    assert "not a directory" in assert_usage_error(run(["codegen", "--out", str(tmp_path / "f")]), "--out")
    assert_usage_error(run(["reproduce", "--out", str(tmp_path / "f")]), "--out")


def test_out_in_read_only_dir(ro_dir):
    for argv in (["simulate", *TINY], ["reproduce"], ["codegen"], ["sweep", "--k-w", "100:200:2", "--b-w", "100"]):
        assert "not writable" in assert_usage_error(run([*argv, "--out", str(ro_dir / "o")]), "--out")


@pytest.mark.parametrize("argv", [["simulate", *TINY, "--out", ""], ["simulate", *TINY, "--plot", ""],
                                  ["simulate", *TINY, "--config", ""], ["plant", "--config", ""],
                                  ["sweep", "--out", ""], ["sweep", "--out", "x", "--sweep-config", ""],
                                  ["reproduce", "--out", ""], ["codegen", "--out", ""],
                                  ["identify", "--excitation-file", ""]])
def test_empty_paths_are_errors(argv):
    flag = next(a for a, b in itertools.pairwise(argv) if b == "")
    assert "empty" in assert_usage_error(run(argv), flag)


def test_out_not_utf8_in_process():
    bad = os.fsdecode(b"/tmp/gripforce-\xff\xfe-out")  # what Python makes of undecodable argv bytes
    line = assert_usage_error(run(["simulate", *TINY, "--out", bad]), "--out")
    assert "not valid UTF-8" in line
    assert not Path(bad).exists()


def test_out_not_utf8_subprocess(tmp_path):
    bad = os.fsencode(str(tmp_path)) + b"/\xff\xfe"
    done = subprocess.run([os.fsencode(sys.executable), b"-m", b"gripforce.cli", b"simulate", *map(os.fsencode, TINY),
                           b"--out", bad], capture_output=True, timeout=600)
    assert done.returncode == 2, done.stderr
    assert b"Traceback" not in done.stderr and b"not valid UTF-8" in done.stderr
    assert not os.path.exists(bad)


# ----------------------------------------------------------------------------------------- full disk
def test_full_disk_simulate_out_and_plot(full_dir):
    r = run(["simulate", *TINY, "--out", str(full_dir / "o"), "--plot", str(full_dir / "f.png")])
    assert "no space left on device" in assert_usage_error(r, "trace", "results", "metrics", "scenario")
    assert not (full_dir / "f.png").exists()  # never a 0-byte plot
    leftovers = [p for p in (full_dir / "o").iterdir()] if (full_dir / "o").exists() else []
    assert all(p.stat().st_size > 0 for p in leftovers)  # no truncated or empty file either
    assert not [p for p in leftovers if ".tmp-" in p.name]


def test_full_disk_plot_leaves_no_empty_file(full_dir):
    r = run(["identify", "--duration", "0.001", "--plot", str(full_dir / "id.png")])
    assert "no space left on device" in assert_usage_error(r, "--plot")
    assert sorted(p.name for p in full_dir.iterdir()) == ["filler"]


def test_full_disk_sweep(full_dir):
    r = run(["sweep", "--k-w", "100:200:2", "--b-w", "100", *TINY_SET, "--out", str(full_dir / "s"), "-q",
             "--no-plots"])
    assert "no space left on device" in assert_usage_error(r, "no space")


def test_full_disk_codegen(full_dir):
    r = run(["codegen", "--out", str(full_dir / "c")])
    assert "no space left on device" in assert_usage_error(r, "no space")


def test_full_disk_reproduce(full_dir, monkeypatch):
    # Two controllers on a tiny protocol stand in for the full comparison (the write path is the same).
    import gripforce.reproduce as rep
    from gripforce.simulate import Protocol, Scenario, simulate

    tiny = Protocol(identification_s=0.001, force_phase_s=0.001)
    monkeypatch.setattr(rep, "run_all", lambda: {(c, k): simulate(scenario=Scenario(controller=c, workpiece=w,
                                                                                      protocol=tiny))
                                                 for c in ("vss", "vss-ao") for k, w in rep.WORKPIECES.items()})
    r = run(["reproduce", "--out", str(full_dir / "r")])
    assert "no space left on device" in assert_usage_error(r, "no space")
    left = list((full_dir / "r").rglob("*")) if (full_dir / "r").exists() else []
    assert not [p for p in left if p.is_file()], left


# -------------------------------------------------------------------------------------- input files
def test_config_dev_zero_and_directory(tmp_path):
    assert "not a regular file" in assert_usage_error(run(["plant", "--config", "/dev/zero"]), "/dev/zero")
    assert "directory" in assert_usage_error(run(["plant", "--config", str(tmp_path)]), str(tmp_path)[:60])
    r = run(["identify", "--duration", "0.001", "--excitation-file", "/dev/zero"])
    assert "not a regular file" in assert_usage_error(r, "--excitation-file")


def test_config_fifo_does_not_block(tmp_path):
    fifo = tmp_path / "cfg.toml"
    os.mkfifo(fifo)
    result = {}
    t = threading.Thread(target=lambda: result.setdefault("r", run(["plant", "--config", str(fifo)])), daemon=True)
    t.start()
    t.join(20)
    if t.is_alive():  # unblock the thread's open() before failing
        with open(fifo, "w"):
            pass
        pytest.fail("--config on a FIFO blocked")
    assert "not a regular file" in assert_usage_error(result["r"], str(fifo)[:60])


def test_config_too_large(tmp_path):
    big = tmp_path / "big.toml"
    big.write_text("# " + "x" * (4 * 2**20) + "\n")  # 4 MiB + 3 bytes: over the documented 4 MiB bound
    assert "at most 4,194,304" in assert_usage_error(run(["plant", "--config", str(big)]), "big.toml")


@pytest.mark.parametrize("depth", [1000, 100_000])
def test_deeply_nested_toml(tmp_path, depth):
    p = tmp_path / "deep.toml"
    p.write_text("[workpiece]\nk_w = " + "[" * depth + "]" * depth + "\n")
    line = assert_usage_error(run(["plant", "--config", str(p)]), "deep.toml", "workpiece.k_w")
    assert len(line) < 400


def test_400_digit_integer_in_toml(tmp_path):
    p = tmp_path / "big.toml"
    p.write_text("[workpiece]\nk_w = " + "9" * 400 + "\n")
    line = assert_usage_error(run(["plant", "--config", str(p)]), "workpiece.k_w")
    assert "[0.001, 1e+09] N/m" in line and len(line) < 300
    p.write_text("[sensor]\nseed = " + "9" * 5000 + "\n")  # beyond Python's 4,300-digit conversion limit
    assert_usage_error(run(["plant", "--config", str(p)]), "big.toml", "sensor.seed")


# ---------------------------------------------------------------------------------------- sizes
@pytest.mark.parametrize("argv,names", [
    (["simulate", "--force-phase-s", "1e6"], ("protocol.force_phase_s", "10,000,000 samples")),
    (["simulate", "--identification-s", "1e9"], ("protocol.identification_s",)),
    (["simulate", "--force-phase-s", "1e300"], ("protocol.force_phase_s",)),
    (["identify", "--duration", "1e9"], ("--duration",)),
    (["identify", "--duration", "1e308", "--ts", "1e-6"], ("--duration",)),
    (["sweep", "--monte-carlo", "1000000000"], ("--monte-carlo",)),
    (["sweep", "--k-w", "100:1000:1e20"], ("--k-w",)),
    (["sweep", "--k-w", "100:1000:nan"], ("--k-w",)),
    (["sweep", "--k-w", "100:1000:inf"], ("--k-w",)),
    (["sweep", "--k-w", "100:1000:1000", "--b-w", "100:1000:1001"], ("1,001,000 cases",)),
    (["sweep", "--chunk-size", "0"], ("--chunk-size",)),
    (["sweep", "--chunk-size", "100001"], ("--chunk-size",)),
    (["sweep", "--workers", "100000"], ("--workers",)),
    (["sweep", "--save-traces", "256", "--set", "protocol.force_phase_s=100"], ("--save-traces",)),
])
def test_unbounded_sizes_are_refused_before_allocation(tmp_path, argv, names):
    if argv[0] == "sweep":
        argv = [*argv, "--out", str(tmp_path / "o"), "-q", "--no-plots"]
    assert_usage_error(run(argv), *names)
    assert not (tmp_path / "o" / "manifest.json").exists()


def test_sweep_file_counts_are_bounded(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('[sweep]\n[sweep.grid]\n"workpiece.k_w" = {start = 100, stop = 1000, count = 100000000000000000000}\n')
    assert_usage_error(run(["sweep", "--sweep-config", str(p), "--out", str(tmp_path / "o")]), "count")
    p.write_text("[sweep]\nmonte_carlo = 1000000000\n")
    assert_usage_error(run(["sweep", "--sweep-config", str(p), "--out", str(tmp_path / "o")]), "monte_carlo")
    p.write_text('[sweep]\n[sweep.grid]\n"workpiece.k_w" = {start = 100, stop = 1000, count = nan}\n')
    assert_usage_error(run(["sweep", "--sweep-config", str(p), "--out", str(tmp_path / "o")]), "count")
    # found by the fuzz suite: a 400-digit integer among an axis' values or as a range bound
    for spec in ("[100, " + "9" * 400 + "]", "{start = 1, stop = " + "9" * 400 + ", count = 2}"):
        p.write_text('[sweep]\n[sweep.grid]\n"workpiece.k_w" = ' + spec + "\n")
        line = assert_usage_error(run(["sweep", "--sweep-config", str(p), "--out", str(tmp_path / "o")]),
                                  "workpiece.k_w")
        assert "beyond double precision" in line and len(line) < 400


# ------------------------------------------------------------------------- extreme numbers in domains
@pytest.mark.parametrize("argv,names", [
    (["plant", "--k-w", "1e-320"], ("workpiece.k_w", "[0.001, 1e+09] N/m")),
    (["simulate", *TINY, "--k-w", "1e50"], ("workpiece.k_w",)),
    (["simulate", *TINY, "--b-w", "1e50"], ("workpiece.b_w", "1e+06")),
    (["simulate", *TINY, "--m-w", "1e-50"], ("workpiece.m_w", "[1e-06, 1000] kg")),
    (["plant", "--k-w", "1e308"], ("workpiece.k_w",)),
    (["plant", "--lambdas", "1e-300,2e-300,3e-300"], ("lambdas",)),
    (["plant", "--lambdas", "1,1.0000000000001,2"], ("lambdas",)),
    (["simulate", *TINY, "--set", "estimator.lambda1=1e50"], ("estimator.physical.lambda1", "1e+12")),
    (["simulate", *TINY, "--set", "gripper.R_a=1e-40"], ("gripper.R_a", "1e-12")),
    (["simulate", *TINY, "--set", "gripper.k_s=1e24"], ("gripper.k_s", "1e+09")),
    (["simulate", *TINY, "--set", "simulation.saturation_limit_s=1e16"], ("simulation.saturation_limit_s",)),
    (["simulate", *TINY, "--set", "sensor.quantization_N=1e-18"], ("sensor.quantization_N",)),
    (["sweep", "--monte-carlo", "3", "--k-w", "1e-320:1e308"], ("box.k_w_min", "box.k_w_max")),
    (["sweep", "--gripper-uncertainty", "0.9", "--set", "gripper.k_s=9e8"], ("gripper.k_s",)),
])
def test_extreme_numbers_name_the_field(tmp_path, argv, names):
    if argv[0] == "sweep":
        argv = [*argv, "--out", str(tmp_path / "o"), "-q", "--no-plots"]
    line = assert_usage_error(run(argv), *names)
    assert "transfer function" not in line and "tf =" not in line


# ---------------------------------------------------------------------------------- dask and argparse
@pytest.mark.parametrize("argv,name", [
    (["--scheduler", "tcp://127.0.0.1"], "--scheduler"),
    (["--scheduler", ":abc"], "--scheduler"),
    (["--scheduler", "tcp://127.0.0.1:99999"], "--scheduler"),
    (["--scheduler", "inproc://x"], "--scheduler"),
    (["--scheduler-timeout", "inf"], "--scheduler-timeout"),
    (["--scheduler-timeout", "nan"], "--scheduler-timeout"),
    (["--scheduler-timeout", "1e9"], "--scheduler-timeout"),
])
def test_malformed_dask_options(tmp_path, argv, name):
    line = assert_usage_error(run(["sweep", *argv, "--out", str(tmp_path / "o"), "-q"]), name)
    assert "[1, 65535]" in line or "(0, 3600] s" in line


@pytest.mark.parametrize("argv,flag", [
    (["plant", "--k-w=--"], "--k-w"), (["simulate", "--out=--"], "--out"), (["simulate", "--plot=--"], "--plot"),
    (["sweep", "--out=--"], "--out"), (["plant", "--set=--"], "--set"), (["identify", "--duration=--"], "--duration"),
    (["codegen", "--prefix=--", "--out", "x"], "--prefix"), (["simulate", "--config=--"], "--config"),
])
def test_flag_equals_double_dash(argv, flag):
    assert "'--'" in assert_usage_error(run(argv), flag)


# ------------------------------------------------------------------------------------- messages
def test_a_20_mb_value_is_not_echoed(tmp_path):
    huge = "7" * (20 * 2**20) + "x"
    for argv in (["plant", "--k-w", huge], ["simulate", "--controller", huge],
                 ["plant", "--set", f"workpiece.k_w={huge}"], ["simulate", "--reference", huge],
                 ["sweep", "--out", str(tmp_path), "--k-w", huge]):
        r = run(argv)
        line = assert_usage_error(r)
        assert len(r.err) < 2000, len(r.err)
        quoted = [q for q in line.split("'")[1::2]]
        assert all(len(q) <= 80 for q in quoted), line


def test_physical_error_names_the_input_not_the_transfer_function():
    line = assert_usage_error(run(["plant", "--k-w", "1e308"]), "workpiece.k_w")
    assert "[0.001, 1e+09] N/m" in line


def test_resume_save_traces_is_honoured_or_refused(tmp_path):
    base = ["sweep", "--k-w", "100:200:2", "--b-w", "100", *TINY_SET, "--out", str(tmp_path / "s"), "-q",
            "--no-plots"]
    r = run([*base, "--save-traces", "1"])
    assert r.rc == 0, r.err
    assert len(list((tmp_path / "s" / "traces").glob("*.parquet"))) == 1
    line = assert_usage_error(run([*base, "--resume", "--save-traces", "2"]), "--save-traces")
    assert "started with --save-traces 1" in line
    r = run([*base, "--resume"])  # K is taken from the sweep on disk
    assert r.rc == 0, r.err


# ------------------------------------------------------------------------------------- broken pipe
def test_broken_pipe_subprocess():
    """Like `gripforce simulate --json | true`: the reader is gone before the output is written (the interpreter
    needs far longer to start than we need to close the pipe)."""
    # -q: no notice (such as the first run's "compiling ...") beside the one error line checked below
    proc = subprocess.Popen([*CLI, "simulate", "-q", "--json", *TINY], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()
    err = proc.stderr.read().decode()
    rc = proc.wait(timeout=600)
    assert "Traceback" not in err and "Exception ignored" not in err, err
    assert rc == 2 and err.strip() == ("gripforce simulate: error: standard output was closed before all output was "
                                       "written (broken pipe)"), (rc, err)


def test_broken_pipe_in_process(monkeypatch):
    class Closed:
        def write(self, s: str) -> int:
            raise BrokenPipeError(errno.EPIPE, "Broken pipe")

        def flush(self) -> None:
            raise BrokenPipeError(errno.EPIPE, "Broken pipe")

    import io

    from gripforce.cli import main

    err = io.StringIO()
    monkeypatch.setattr(sys, "stdout", Closed())
    monkeypatch.setattr(sys, "stderr", err)
    assert main(["plant", "--json"]) == 2
    assert "broken pipe" in err.getvalue() and "Traceback" not in err.getvalue()


def test_excitation_file_empty_or_not_numbers(tmp_path):
    p = tmp_path / "u.txt"
    p.write_text("# only a comment\n\n")
    r = run(["identify", "--duration", "0.001", "--excitation-file", str(p)])
    assert "no values" in assert_usage_error(r, "--excitation-file") and "Warning" not in r.err
    p.write_text("0.1\nabc\n")
    assert "not a column of numbers" in assert_usage_error(
        run(["identify", "--duration", "0.001", "--excitation-file", str(p)]), "--excitation-file")
    p.write_text("0.1\n0.2\n")  # 2 values for a 10-sample experiment (0.001 s at 1e-4 s)
    assert_usage_error(run(["identify", "--duration", "0.001", "--excitation-file", str(p)]), "excitation")
