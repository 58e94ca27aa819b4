"""Fixed cost of the command line, end to end as a user runs it, warm caches (issue #16 item 7).

Each figure is a fresh ``python -m gripforce ...`` process, timed from outside (wall clock, and the CPU time of
the child from ``os.wait4``), after warm-up runs that fill the compiled-code cache. Measured:

- ``gripforce simulate --json``: the reference protocol, one case (target: at most 0.5 s wall);
- ``gripforce sweep --monte-carlo 1000 --seed 1 --out DIR --json``: 1,000 cases, with the heatmaps written
  (the default; target: at most 1.5 s wall on 2 cores);
- ``python -c "import gripforce"`` and ``python -c pass``: the floor under both;
- the numba floor: one trivial cached ``numba.njit`` function loaded from the cache in a fresh process, with
  scipy importable and hidden; and ``simulate --json`` with scipy hidden (as on an install without extras).

The machine may be shared, so each command runs ``--repeat`` times and the minimum and the median are printed,
with the CPU time (less sensitive to other load than wall time) and the load average. With ``--baseline-src
DIR`` the same commands also run on another checkout's ``src/`` in the same session, interleaved, and the ratios
new / baseline are printed.

    python benchmarks/bench_fixed_cost.py
    python benchmarks/bench_fixed_cost.py --baseline-src /path/to/old/src --repeat 7
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

SIMULATE = ["-m", "gripforce", "simulate", "--json"]
SWEEP = ["-m", "gripforce", "sweep", "--monte-carlo", "1000", "--seed", "1", "--json", "--out"]
IMPORT = ["-c", "import gripforce"]
# The floor under any numba-compiled command: one trivial cached function, loaded from numba's cache in a fresh
# process (numba's import, its target registries on first use, and its BLAS check, which imports scipy.linalg
# when scipy is installed). "no scipy" hides scipy from the process, as on an install without the extras.
FLOOR = """import numba


@numba.njit(cache=True)
def f(x):
    return x + 1.0


f(1.0)
"""
NO_SCIPY = "import sys; sys.modules['scipy'] = None"
PYTHON = ["-c", "pass"]


def _env(src: str | None, cache: str) -> dict[str, str]:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    env.pop("PYTHONDONTWRITEBYTECODE", None)  # users have byte-code caches
    if src:
        env["PYTHONPATH"] = src
    return env


def _time(argv: list[str], env: dict[str, str]) -> tuple[float, float]:
    """Wall and CPU seconds of one child process (its output discarded, its failure raised)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, *argv], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode() if proc.stderr else ""
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed ({proc.returncode}): {err[-2000:]}")
    return wall, usage.ru_utime + usage.ru_stime


def _measure(label: str, argv_for: object, env: dict[str, str], repeat: int, tmp: str) -> dict[str, float]:
    walls, cpus = [], []
    for i in range(repeat):
        argv = argv_for(os.path.join(tmp, f"{label}-{i}")) if callable(argv_for) else argv_for
        w, c = _time(argv, env)
        walls.append(w)
        cpus.append(c)
    return {"wall_min": min(walls), "wall_med": statistics.median(walls), "cpu_min": min(cpus),
            "cpu_med": statistics.median(cpus)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--baseline-src", metavar="DIR", help="another checkout's src/ to compare with, same run")
    args = ap.parse_args()
    sources = {"this": None}
    if args.baseline_src:
        sources["baseline"] = args.baseline_src
    print(f"{os.cpu_count()} cores; load average {os.getloadavg()[0]:.2f} at start; best and median of "
          f"{args.repeat} fresh processes each, warm caches")
    results: dict[tuple[str, str], dict[str, float]] = {}
    with tempfile.TemporaryDirectory(prefix="gf-fixed-cost-") as tmp:
        floor = os.path.join(tmp, "floor.py")
        with open(floor, "w") as f:
            f.write(FLOOR)
        commands = {
            "python -c pass": PYTHON,
            "numba floor": [floor],
            "numba floor, no scipy": ["-c", f"{NO_SCIPY}; exec(compile(open({floor!r}).read(), {floor!r}, 'exec'))"],
            "import gripforce": IMPORT,
            "simulate --json": SIMULATE,
            "simulate --json, no scipy": ["-c", f"{NO_SCIPY}; from gripforce.cli import main; sys.argv = "
                                                f"['gripforce', *{SIMULATE[2:]!r}]; raise SystemExit(main())"],
            "sweep 1000 MC + heatmaps": lambda out: [*SWEEP, out],
        }
        envs = {name: _env(src, os.path.join(tmp, f"cache-{name}")) for name, src in sources.items()}
        for name, env in envs.items():  # warm-up: compile into each source's own cache, write byte code
            for label, argv in commands.items():
                for i in range(2):
                    _time(argv(os.path.join(tmp, f"warm-{name}-{label}-{i}")) if callable(argv) else argv, env)
        for label, argv in commands.items():
            for name, env in envs.items():  # interleaved, so both see the same load
                results[(name, label)] = _measure(f"{name}-{label}", argv, env, args.repeat, tmp)
    print(f"{'command':28s} {'source':9s} {'wall min':>9s} {'wall med':>9s} {'CPU min':>8s} {'CPU med':>8s}")
    for label in commands:
        for name in sources:
            r = results[(name, label)]
            print(f"{label:28s} {name:9s} {r['wall_min']:8.3f}s {r['wall_med']:8.3f}s {r['cpu_min']:7.3f}s "
                  f"{r['cpu_med']:7.3f}s")
        if "baseline" in sources:
            a, b = results[("this", label)], results[("baseline", label)]
            print(f"{'':28s} {'ratio':9s} {a['wall_min'] / b['wall_min']:8.2f}x {a['wall_med'] / b['wall_med']:8.2f}x "
                  f"{a['cpu_min'] / b['cpu_min']:7.2f}x {a['cpu_med'] / b['cpu_med']:7.2f}x   (this / baseline)")
    sim, swp = results[("this", "simulate --json")], results[("this", "sweep 1000 MC + heatmaps")]
    print(f"targets: simulate --json <= 0.5 s wall: {sim['wall_min']:.3f} s best "
          f"({'met' if sim['wall_min'] <= 0.5 else 'not met'}); sweep <= 1.5 s wall: {swp['wall_min']:.3f} s best "
          f"({'met' if swp['wall_min'] <= 1.5 else 'not met'}); load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
