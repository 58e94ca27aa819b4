"""Throughput of a MuJoCo sweep (issue #14): the sweep machinery against the co-simulations it runs.

One run measures, on the same Monte Carlo cases (vss-ao, physical estimator, 0.01 N noise, Ts = 1e-4 s, RK4 at
1e-5 s, a short protocol of 0.1 s identification + 0.2 s force step):

- ``direct``: the cases' co-simulations one after the other (``simulate_batch_on(..., threads=1)``), no sweep;
- ``direct, 2 threads``: the same, two cases at a time (the co-simulation releases the GIL);
- ``sweep``: ``gripforce.sweep.sweep`` with ``plant=PlantSpec(kind="mujoco")`` in-process (threads: the cores),
  end to end (scenarios, MuJoCo models, Parquet parts with their SHA-256 records, results from verified parts);
- ``exact sweep``: the same cases on the exact engine.

Figures are process CPU time and wall time, best of ``--rounds``; the ratios are what to read, since the machine
(2 cores) may be shared: the load average is printed. Usage: ``python benchmarks/bench_mujoco_sweep.py``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from collections.abc import Callable

import numpy as np


def _best(fn: Callable[[], object], rounds: int) -> tuple[float, float]:
    """(wall, CPU) seconds, each the minimum over ``rounds`` calls."""
    walls, cpus = [], []
    for _ in range(rounds):
        c0, t0 = os.times(), time.perf_counter()
        fn()
        c1 = os.times()
        walls.append(time.perf_counter() - t0)
        cpus.append((c1.user - c0.user) + (c1.system - c0.system))
    return min(walls), min(cpus)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", type=int, default=8, help="Monte Carlo cases")
    p.add_argument("--rounds", type=int, default=3, help="repetitions; the best is kept")
    args = p.parse_args()

    from gripforce.cosim.batch import simulate_batch_on
    from gripforce.cosim.plantspec import PlantSpec
    from gripforce.simulate import Protocol, Scenario, Sensor
    from gripforce.sweep import SweepSpec, sweep

    base = Scenario(sensor=Sensor(noise_std_N=0.01, seed=1),
                    protocol=Protocol(identification_s=0.1, force_phase_s=0.2))
    plant = PlantSpec(kind="mujoco")
    spec = SweepSpec(base=base, monte_carlo=args.cases, seed=3, plant=plant)
    exact = SweepSpec(base=base, monte_carlo=args.cases, seed=3)
    scs = [spec.scenario(0, j) for j in range(args.cases)]
    idx = np.arange(args.cases, dtype=np.int64)
    steps = args.cases * round(0.3 / base.sample_period_s)

    def run_sweep(s: SweepSpec) -> Callable[[], object]:
        def go() -> object:
            with tempfile.TemporaryDirectory() as d:
                return sweep(spec=s, out=d, progress=False, chunk_size=max(1, args.cases // 2))
        return go

    rows = {
        "direct, 1 thread": lambda: simulate_batch_on(plant, scs, case_index=idx, seed=3, threads=1),
        "direct, 2 threads": lambda: simulate_batch_on(plant, scs, case_index=idx, seed=3, threads=2),
        "sweep (in-process)": run_sweep(spec),
        "exact sweep (in-process)": run_sweep(exact),
    }
    for fn in rows.values():  # warm-up: compilation, MuJoCo's first model
        fn()
    got = {name: _best(fn, args.rounds) for name, fn in rows.items()}
    ref_wall, ref_cpu = got["direct, 1 thread"]
    print(f"{args.cases} cases x 0.3 s ({steps:,} samples), load average {os.getloadavg()[0]:.1f} on "
          f"{os.cpu_count()} cores\n")
    print("| run | wall [s] | CPU [s] | CPU per case [s] | CPU / direct | wall / direct | samples per CPU-s |")
    print("|---|---|---|---|---|---|---|")
    for name, (w, c) in got.items():
        print(f"| {name} | {w:.3f} | {c:.3f} | {c / args.cases:.4f} | {c / ref_cpu:.3f} | {w / ref_wall:.3f} | "
              f"{steps / c:,.0f} |")


if __name__ == "__main__":
    main()
