"""Compiled code is never stale: the numba cache is keyed to the package's source (issue #12, item 8).

A copy of the package is edited (the PI law's proportional term doubled) and ``gripforce simulate`` is rerun with
the same NUMBA_CACHE_DIR and nothing deleted: the result changes, and the second run says it is compiling.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import gripforce

ARGS = ["simulate", "--controller", "pi", "--identification-s", "0.05", "--force-phase-s", "0.2", "--json"]


def _simulate(src: Path, cache: Path) -> tuple[dict, str]:
    env = dict(os.environ, PYTHONPATH=str(src), NUMBA_CACHE_DIR=str(cache))
    out = subprocess.run([sys.executable, "-m", "gripforce.cli", *ARGS], env=env, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout), out.stderr


def test_an_edited_law_is_recompiled(tmp_path):
    src = tmp_path / "src"
    shutil.copytree(Path(gripforce.__file__).parent, src / "gripforce",
                    ignore=shutil.ignore_patterns("__pycache__"))
    cache = tmp_path / "cache"
    first, err1 = _simulate(src, cache)
    again, err2 = _simulate(src, cache)
    assert again == first and "compiling" in err1 and "compiling" not in err2  # cached, and said so the first time
    law = src / "gripforce" / "controllers" / "pi.py"
    text = law.read_text()
    assert "u = p.kp * e0 + p.ki * s.integral" in text
    law.write_text(text.replace("u = p.kp * e0 + p.ki * s.integral", "u = 2.0 * p.kp * e0 + p.ki * s.integral"))
    edited, err3 = _simulate(src, cache)
    assert "compiling" in err3  # a new source: compiled afresh, nothing deleted
    assert edited["overshoot_pct"] != first["overshoot_pct"]
    assert len([p for p in (cache / "gripforce").iterdir() if p.name.startswith("numba-")]) == 2


def test_the_notice_names_each_plant_kernel(monkeypatch):
    """The linear and the hybrid plant compile different kernels: each has its own marker and its own estimate,
    so a first hybrid run after a linear one still says it is compiling (it used to share the linear marker)."""
    from gripforce import _cache
    from gripforce.simulate import Protocol, Scenario, SimulationConfig, simulate

    seen: list[tuple[str, str, float]] = []
    monkeypatch.setattr(_cache, "compiling_notice", lambda key, what, estimate_s=10.0: seen.append(
        (key, what, estimate_s)))
    for plant in ("linear", "hybrid"):
        simulate(scenario=Scenario(controller="pi", simulation=SimulationConfig(plant=plant),
                                   protocol=Protocol(identification_s=0.05, force_phase_s=0.05)))
    (k_lin, w_lin, e_lin), (k_hyb, w_hyb, e_hyb) = seen
    assert k_lin != k_hyb and "linear plant" in w_lin and "hybrid plant" in w_hyb
    assert e_hyb > e_lin  # bench_coldstart: about 20 s against 11 s of CPU on the 2-core machine


def test_svml_is_reported(monkeypatch, caplog):
    """With Intel's SVML numba would vectorise the noise's log and cos with other bits than the C library's: the
    package says so at import (this machine's numba has no SVML: the flag is forced both ways)."""
    import logging

    import numba

    from gripforce import _cache

    monkeypatch.setattr(numba.config, "USING_SVML", False, raising=False)
    with caplog.at_level(logging.WARNING, logger="gripforce"):
        assert _cache.check_vector_math() is False
    assert not caplog.records
    monkeypatch.setattr(numba.config, "USING_SVML", True, raising=False)
    with caplog.at_level(logging.WARNING, logger="gripforce"):
        assert _cache.check_vector_math() is True
    assert "NUMBA_DISABLE_INTEL_SVML=1" in caplog.text
    # configure() runs the check first, even where no cache directory can be made
    caplog.clear()
    monkeypatch.setattr(_cache, "_state", {})
    monkeypatch.setenv("NUMBA_CACHE_DIR", "/proc/gripforce-not-writable")
    with caplog.at_level(logging.WARNING, logger="gripforce"):
        _cache.configure()
    assert "NUMBA_DISABLE_INTEL_SVML=1" in caplog.text
