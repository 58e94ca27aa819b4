"""The study scripts in ``examples/`` run on the current package: each ``--quick`` mode in a subprocess.

They write their figures into a temporary directory (``--img-dir``), never into docs/img. A study's numbers are
checked by rerunning it at full size, not here; this test proves that each script runs to the end with exit
status 0, prints its table header and writes its figures, and that a bad ``--seeds`` is a usage error (exit 2).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"

# script: (a line its table header starts with, the figures it writes)
STUDIES = {
    "robustness_study.py": ("| controller | completed | overshoot p50 / p95 / max [%]",
                            [f"robustness_{c}_{m}.png" for c in ("nominal", "noise", "uncert", "uncert_noise")
                             for m in ("overshoot", "settling", "u_hf", "ident")]),
    "beyond_study.py": ("| controller | overshoot % | 2 % settling s | ripple N | u_hf RMS V | not completed |",
                        ["beyond_overshoot.png", "beyond_ripple.png"]),
    "estimators_figure.py": ("| estimator | noise [N] | median k_w err | max k_w err", ["estimators.png"]),
    "sampling_study.py": ("largest stable Ts [ms]", ["sampling.png"]),
}


def _run(args: list[str], timeout: float) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(SRC), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return subprocess.run([sys.executable, *args], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=timeout)


@pytest.mark.parametrize("script", sorted(STUDIES))
def test_quick_mode_runs(script: str, tmp_path: Path) -> None:
    header, figures = STUDIES[script]
    res = _run([str(ROOT / "examples" / script), "--quick", "--img-dir", str(tmp_path)], timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    assert any(line.startswith(header) for line in res.stdout.splitlines()), res.stdout[-2000:]
    for name in figures:
        assert (tmp_path / name).stat().st_size > 0, name


@pytest.mark.parametrize("script", ["robustness_study.py", "beyond_study.py", "estimators_figure.py"])
def test_seeds_below_one_is_a_usage_error(script: str, tmp_path: Path) -> None:
    res = _run([str(ROOT / "examples" / script), "--seeds", "0", "--img-dir", str(tmp_path)], timeout=120)
    assert res.returncode == 2
    assert "--seeds must be at least 1" in res.stderr
    assert "Traceback" not in res.stderr


def test_derived_absolute_overshoot_matches_the_trace() -> None:
    """The studies derive the absolute-level overshoot of a sweep row from step_info's increment overshoot and a
    separate noise-free run's y0; the reference is SimulationResult.overshoot_abs_pct, computed from the trace's
    maximum (another path), for vss (a visible overshoot) on the soft and hard workpieces."""
    import pandas as pd

    sys.path.insert(0, str(ROOT / "examples"))
    try:
        from _studies import add_abs_overshoot
    finally:
        sys.path.remove(str(ROOT / "examples"))
    from gripforce import HARD, SOFT
    from gripforce.simulate import Scenario, simulate

    for wp in (SOFT, HARD):
        res = simulate(controller="vss", workpiece=wp)
        row = pd.DataFrame({"workpiece.k_w": [wp.k_w], "workpiece.b_w": [wp.b_w], "workpiece.m_w": [wp.m_w],
                            "overshoot_pct": [res.metrics["overshoot_pct"]]})
        derived = float(add_abs_overshoot(row, Scenario())["overshoot_abs_pct"].iloc[0])
        assert res.overshoot_abs_pct > 0.3  # the spec's ≈ 0.4 %: a case where the two conventions differ
        assert derived == pytest.approx(res.overshoot_abs_pct, rel=1e-9)
        assert derived < 0.7 * res.metrics["overshoot_pct"]  # y0 ≈ 4 N: the absolute level is clearly smaller
