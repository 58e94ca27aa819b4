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
