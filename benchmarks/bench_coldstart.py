"""Cold start: how long the first ``gripforce simulate`` takes on a fresh install, and a warm one (issue #12).

The first run compiles the simulation kernel for its estimator and controller (and the metrics, the noise and the
plant set-up) and caches it under a directory keyed by the package's source; later runs load it. Each run is a
fresh process with its own empty ``NUMBA_CACHE_DIR``, so "cold" is what a user sees after ``pip install`` or after
editing any module.

    python benchmarks/bench_coldstart.py                         # this source: cold, then warm
    python benchmarks/bench_coldstart.py --baseline-src DIR      # also another checkout's src/, in the same run

Target: a cold ``gripforce simulate`` in at most 10 s on this 2-core machine.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

ARGS = ["simulate", "--json"]


def _run(src: str | None, cache: str) -> tuple[float, str]:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    if src:
        env["PYTHONPATH"] = src
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "gripforce.cli", *ARGS], env=env, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if out.returncode != 0:
        raise SystemExit(f"gripforce {' '.join(ARGS)} failed:\n{out.stderr}")
    return dt, out.stderr.strip()


def measure(src: str | None) -> tuple[float, float, str]:
    with tempfile.TemporaryDirectory(prefix="gf-cold-") as cache:
        cold, notice = _run(src, cache)
        warm, _ = _run(src, cache)
    return cold, warm, notice


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline-src", help="another checkout's src/ directory to measure in the same run")
    args = ap.parse_args()
    rows = [("this source", None)] + ([("baseline", args.baseline_src)] if args.baseline_src else [])
    results = {}
    for label, src in rows:
        cold, warm, notice = measure(src)
        results[label] = (cold, warm)
        print(f"{label:12s} cold {cold:6.1f} s   warm {warm:5.2f} s   (gripforce {' '.join(ARGS)})")
        if notice:
            print(f"             stderr on the cold run: {notice}")
    cold = results["this source"][0]
    print(f"target: cold <= 10 s: {'met' if cold <= 10.0 else 'NOT met'} ({cold:.1f} s)")
    if "baseline" in results:
        print(f"cold start, this source / baseline: {cold / results['baseline'][0]:.2f}")
    print(f"load average after: {os.getloadavg()[0]:.2f} (2 cores; the figures are wall time)")


if __name__ == "__main__":
    main()
