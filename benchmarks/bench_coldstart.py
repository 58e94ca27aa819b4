"""Cold start: how long the first ``gripforce simulate`` takes on a fresh install, and a warm one (issue #12).

The first run compiles the simulation kernel for its estimator and controller (and the metrics, the noise and the
plant set-up) and caches it under a directory keyed by the package's source; later runs load it. Each run is a
fresh process with its own empty ``NUMBA_CACHE_DIR``, so "cold" is what a user sees after ``pip install`` or after
editing any module.

    python benchmarks/bench_coldstart.py                         # this source: cold, then warm, for the default
                                                                 # and for the paper's path (vss-ao, linear plant)
    python benchmarks/bench_coldstart.py --baseline-src DIR      # also another checkout's src/, in the same run

Target: a cold ``gripforce simulate`` in at most 10 s on this 2-core machine.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time

ARGS = ["simulate", "--json"]
# The paper's path (spec §2's linear plant, the paper's controller): what the default was before the hybrid plant.
PAPER_ARGS = ["simulate", "--json", "--controller", "vss-ao", "--plant-model", "linear"]


def _run(src: str | None, cache: str, args: list[str]) -> tuple[float, float, str]:
    """Wall time [s], CPU time of the child [s] and its stderr."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    env.pop("PYTHONDONTWRITEBYTECODE", None)  # a user's Python writes its bytecode cache
    if src:
        env["PYTHONPATH"] = src
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "gripforce.cli", *args], env=env, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode != 0:
        raise SystemExit(f"gripforce {' '.join(args)} failed:\n{out.stderr}")
    return dt, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime), out.stderr.strip()


def measure(src: str | None, args: list[str]) -> tuple[float, float, float, str]:
    """Cold wall, cold CPU, warm wall [s] and the cold run's stderr."""
    with tempfile.TemporaryDirectory(prefix="gf-cold-") as cache:
        cold, cpu, notice = _run(src, cache, args)
        warm, _, _ = _run(src, cache, args)
    return cold, cpu, warm, notice


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline-src", help="another checkout's src/ directory to measure in the same run")
    args = ap.parse_args()
    rows = [("this source", None)] + ([("baseline", args.baseline_src)] if args.baseline_src else [])
    results = {}
    print(f"load average before: {os.getloadavg()[0]:.2f} (2 cores)")
    for label, src in rows:
        for name, argv in (("default", ARGS), ("paper", PAPER_ARGS)):
            cold, cpu, warm, notice = measure(src, argv)
            results[label, name] = (cold, cpu, warm)
            print(f"{label:12s} {name:8s} cold {cold:6.1f} s wall, {cpu:6.1f} s CPU   warm {warm:5.2f} s   "
                  f"(gripforce {' '.join(argv)})")
            if notice:
                print(f"{'':22s}stderr on the cold run: {notice}")
    cold, cpu, _ = results["this source", "default"]
    print(f"target: cold <= 10 s: {'met' if cold <= 10.0 else 'NOT met'} ({cold:.1f} s wall, {cpu:.1f} s CPU)")
    if args.baseline_src:
        for name in ("default", "paper"):
            a, b = results["this source", name], results["baseline", name]
            print(f"{name}: this source / baseline: wall {a[0] / b[0]:.2f}, CPU {a[1] / b[1]:.2f}")
    print(f"load average after: {os.getloadavg()[0]:.2f} (2 cores; wall time counts the load, CPU time less so)")


if __name__ == "__main__":
    main()
