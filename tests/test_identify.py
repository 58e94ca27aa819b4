"""``gripforce identify`` (issue #3) through the real command line, in subprocesses.

References: the true k_w, b_w are the values passed on the command line; the true canonical parameters come
from the independent implementation in tests/conftest.py (``Ref``); the thresholds are the issue's
acceptance criteria. The workpieces below are deliberately not the spec's soft/hard ones.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gripforce.params import Gripper, Workpiece

LAM = (5.0, 50.0, 500.0)
KEYS = {"estimator", "k_w", "b_w", "m_w", "a", "b", "a_true", "b_true", "theta_rel_error", "converged",
        "time_to_1pct_s"}


def run_cli(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    proc = subprocess.run([sys.executable, "-m", "gripforce.cli", "identify", *args], capture_output=True,
                          text=True, timeout=120)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def run_json(*args: str) -> dict:
    return json.loads(run_cli(*args, "--json").stdout)


@pytest.mark.parametrize("k_w,b_w", [(2345.0, 432.0), (150.0, 870.0), (8100.0, 130.0)])
def test_physical_with_noise_within_1pct_on_unnamed_workpieces(k_w, b_w):
    """The maintainers' check: physical, 0.01 N noise, defaults otherwise (1 s, Ts = 1e-4, seed 0)."""
    out = run_json("--estimator", "physical", "--noise-std", "0.01", "--k-w", str(k_w), "--b-w", str(b_w))
    assert KEYS <= set(out)
    assert out["estimator"] == "physical"
    assert abs(out["k_w"] / k_w - 1) < 0.01, out["k_w"]
    assert abs(out["b_w"] / b_w - 1) < 0.01, out["b_w"]
    assert out["converged"] is True and out["time_to_1pct_s"] is not None


def test_defaults_and_keys(ref):
    out = run_json()
    assert KEYS <= set(out)
    assert out["estimator"] == "physical"  # default estimator
    assert out["duration_s"] == 1.0 and out["sample_period_s"] == 1e-4 and out["noise_std_N"] == 0.0
    a, b = ref.canonical(*ref.tf(Gripper(), Workpiece()), LAM)  # default workpiece: the soft one
    np.testing.assert_allclose(out["a_true"], a, rtol=1e-9)
    np.testing.assert_allclose(out["b_true"], b, rtol=1e-9)
    th = np.array(out["a"] + out["b"])
    want = np.max(np.abs(th - np.concatenate([a, b])) / np.abs(np.concatenate([a, b])))
    assert out["theta_rel_error"] == pytest.approx(want, rel=1e-6)
    assert isinstance(out["converged"], bool)


def test_canonical_only_estimator_reports_null_workpiece(ref):
    out = run_json("--estimator", "rls", "--k-w", "1500", "--b-w", "120")
    assert out["k_w"] is None and out["b_w"] is None and out["m_w"] is None
    a, b = ref.canonical(*ref.tf(Gripper(), Workpiece(k_w=1500.0, b_w=120.0)), LAM)
    th_true = np.concatenate([a, b])
    err = np.max(np.abs(np.array(out["a"] + out["b"]) - th_true) / np.abs(th_true))
    assert err < 1e-3
    assert out["time_to_1pct_s"] is not None and out["time_to_1pct_s"] < 1.0
    assert abs(out["recovered_from_theta"]["k_w"] / 1500.0 - 1) < 0.01


def test_rls_near_pole_zero_cancellation_is_reported_not_converged():
    """k_w = 3000, b_w = 250: the plant pole -2486.9 nearly cancels the zeros -2487.9 and -2500 (poles and
    zeros from spec §2's G(s)), so the 8 canonical parameters are practically unidentifiable: RLS fits e1 to
    ~1e-8 N with a wrong theta. The report must say so (converged false), not hide it."""
    out = run_json("--estimator", "rls", "--k-w", "3000", "--b-w", "250")
    assert out["converged"] is False and out["diverged"] is False
    assert out["theta_rel_error"] > 0.1
    assert out["e1_rms_last_10pct_N"] < 1e-5


def test_paper_law_is_reported_not_converged(tmp_path: Path):
    out = run_json("--estimator", "paper", "--duration", "3")
    assert out["converged"] is False and out["diverged"] is False
    assert out["theta_rel_error"] > 1.0
    # against the same observer that (practically) does not adapt: e1 of the nominal initial model
    cfg = tmp_path / "frozen.toml"
    cfg.write_text('[estimator]\nname = "paper"\n[estimator.paper]\ngamma = 1e-12\n')
    frozen = run_json("--config", str(cfg), "--duration", "3")
    assert out["e1_rms_last_10pct_N"] < frozen["e1_rms_last_10pct_N"] / 100


def test_same_seed_bit_identical_output():
    args = ("--noise-std", "0.02", "--seed", "11", "--k-w", "700", "--duration", "0.3")
    p1, p2 = run_cli(*args, "--json"), run_cli(*args, "--json")
    assert p1.stdout == p2.stdout
    p3 = run_cli("--noise-std", "0.02", "--seed", "12", "--k-w", "700", "--duration", "0.3", "--json")
    assert p3.stdout != p1.stdout


@pytest.mark.parametrize("args,needle", [
    (("--duration", "0"), "--duration"),
    (("--duration", "-1"), "--duration"),
    (("--ts", "0"), "--ts"),
    (("--ts", "-1e-4"), "--ts"),
    (("--ts", "0.5", "--duration", "0.1"), "larger than the duration"),
    (("--noise-std", "-0.01"), "--noise-std"),
    (("--duration", "nan"), "--duration"),
    (("--estimator", "bogus"), "bogus"),
    (("--duration", "abc"), "abc"),
])
def test_bad_input_exit_2_without_traceback(args, needle):
    proc = run_cli(*args, check=False)
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr
    assert needle in proc.stderr
    assert proc.stdout == ""


def test_divergence_reported_as_null(tmp_path: Path):
    cfg = tmp_path / "diverge.toml"
    cfg.write_text('[estimator]\nname = "paper"\n[estimator.paper]\ngamma = 1e9\n')
    out = run_json("--config", str(cfg), "--duration", "0.2")
    assert out["estimator"] == "paper"
    assert out["diverged"] is True and out["converged"] is False
    assert out["a"] == [None] * 4 and out["theta_rel_error"] is None and out["time_to_1pct_s"] is None
    text = run_cli("--config", str(cfg), "--duration", "0.2").stdout
    assert "DIVERGED" in text and "nan" not in text.lower() and "inf" not in text.lower()


def test_excitations_and_plot(tmp_path: Path):
    png = tmp_path / "id.png"
    out = run_json("--excitation", "prbs", "--duration", "0.5", "--plot", str(png))
    assert out["excitation"] == "prbs" and png.stat().st_size > 10_000
    assert abs(out["k_w"] / 500.0 - 1) < 0.01
    # a user-given signal: the spec multisine written to a file reproduces the built-in run exactly
    t = np.arange(5000) * 1e-4
    u = 0.5 + 0.12 * sum(np.sin(2 * np.pi * f * t + 0.9 * k**2)
                         for k, f in enumerate((0.7, 2.3, 6.1, 15.7, 41.0, 107.0)))
    f = tmp_path / "u.txt"
    np.savetxt(f, u, fmt="%.17g")
    user = run_json("--excitation-file", str(f), "--duration", "0.5")
    ref_run = run_json("--duration", "0.5")
    assert user["excitation"] == "user"
    assert user["k_w"] == pytest.approx(ref_run["k_w"], rel=1e-9)
    short = run_cli("--excitation-file", str(f), "--duration", "1", check=False)
    assert short.returncode == 2 and "Traceback" not in short.stderr


def test_human_readable_output():
    text = run_cli("--duration", "0.2").stdout
    assert "identified" in text and "k_w" in text and "time_to_1pct_s" in text


def test_any_sample_period_and_config_without_estimator(tmp_path: Path):
    # Ts = 3e-4 does not divide 1 s: the duration is rounded to 3333 samples (0.9999 s)
    out = run_json("--ts", "3e-4")
    assert out["sample_period_s"] == 3e-4 and out["duration_s"] == pytest.approx(0.9999)
    assert abs(out["k_w"] / 500.0 - 1) < 1e-3
    # a scenario file whose controller needs no estimator: identify still uses its default, physical
    cfg = tmp_path / "vss.toml"
    cfg.write_text('[controller]\nname = "vss"\n[workpiece]\nk_w = 1234.0\n')
    out = run_json("--config", str(cfg))
    assert out["estimator"] == "physical" and abs(out["k_w"] / 1234.0 - 1) < 1e-3
    bad = run_cli("--estimator", "none", check=False)
    assert bad.returncode == 2 and "--estimator" in bad.stderr
