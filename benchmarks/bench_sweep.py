"""End-to-end sweep throughput, scaling and peak memory (issue #5). A benchmark, not a test: it prints figures.

The reference protocol (1 s identification + 1 s force step at Ts = 1e-4: 2e4 steps per case), noise-free, Monte
Carlo workpieces over the known box; ``--base default`` is the default scenario (vss-ao-online on the hybrid
plant), ``--base paper`` the paper's (vss-ao with the physical estimator on spec §2's linear plant), which is what
the default was before the hybrid plant: run it against an older checkout's default to compare like with like.

    python benchmarks/bench_sweep.py                      # 1e2, 1e3, 1e4 cases, in-process and Dask LocalCluster
    python benchmarks/bench_sweep.py --rss-cases 1000,100000   # also the peak RSS of sweeps (subprocesses)
    python benchmarks/bench_sweep.py --profile            # where the time of one chunk goes
    python benchmarks/bench_sweep.py --base paper --noise 0.01 --no-dask --repeat 3
                                    # also the same sweeps with 0.01 N sensor noise, interleaved: the noise's cost

End to end means what ``gripforce sweep`` does: build the scenarios, discretise the plants, run the compiled
kernel, write the Parquet parts atomically with their SHA-256 records, and assemble results.parquet from verified
parts. Figures are wall-clock time; the CPU time and the load average are printed too, because the machine (2
cores) may be shared. The compiled code is keyed to the package source, so it is never stale; the first run
after an edit compiles (the warm-up runs absorb it).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from typing import Any

import numpy as np

STEPS_PER_CASE = 20_000  # 2 s at Ts = 1e-4


BASE = "default"


def _base(noise_N: float = 0.0) -> Any:
    """The base scenario of ``--base`` (None: the package's default), with ``noise_N`` of sensor noise."""
    from gripforce.simulate import Scenario, Sensor, SimulationConfig

    if BASE == "default":
        return Scenario(sensor=Sensor(noise_std_N=noise_N)) if noise_N > 0.0 else None
    return Scenario(controller="vss-ao", simulation=SimulationConfig(plant="linear"),
                    sensor=Sensor(noise_std_N=noise_N))


def _run(n: int, out: str, client=None, chunk_size: int | None = None, noise_N: float = 0.0) -> dict:
    from gripforce.sweep import sweep

    t0 = time.perf_counter()
    c0 = os.times()
    r = sweep(_base(noise_N), monte_carlo=n, seed=1, out=out, client=client, chunk_size=chunk_size, progress=False)
    wall = time.perf_counter() - t0
    c1 = os.times()
    cpu = (c1.user - c0.user) + (c1.system - c0.system)
    assert r.manifest["n_cases"] == n
    return {"cases": n, "wall_s": wall, "cpu_s": cpu, "case_steps_per_s": n * STEPS_PER_CASE / wall}


def _fit(rows: list[dict]) -> float:
    n = np.array([r["cases"] for r in rows], dtype=float)
    t = np.array([r["wall_s"] for r in rows])
    return float(np.polyfit(np.log(n), np.log(t), 1)[0])


def _print_rows(name: str, rows: list[dict]) -> None:
    for r in rows:
        print(f"  {name:12s} {r['cases']:>7d} cases  {r['wall_s']:8.2f} s wall  {r['cpu_s']:8.2f} s CPU(client)  "
              f"{r['case_steps_per_s']:10.3e} case-steps/s")
    if len(rows) >= 2:
        print(f"  {name:12s} scaling exponent of wall time vs cases: {_fit(rows):.3f}")


def _peak_rss_MiB() -> float:
    """This process's peak RSS. VmHWM, not ru_maxrss: on Linux a child's ru_maxrss keeps the parent's peak from
    before exec, so it would report the benchmark driver's memory, not the sweep's."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:  # pragma: no cover - not Linux
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _child(n: int, out: str) -> None:
    r = _run(n, out)
    r["peak_rss_MiB"] = _peak_rss_MiB()
    print(json.dumps(r))


def _profile() -> None:
    """Time the stages of one 256-case chunk, and the kernel with and without the estimator or noise."""
    from gripforce.simulate import Scenario, Sensor, pack_batch, protocol_arrays, simulate_batch
    from gripforce.sweep import SweepSpec, run_chunk

    n = 256
    spec = SweepSpec(monte_carlo=n, seed=1)
    chunk = spec.chunk_plan(n)[0]
    run_chunk(spec, chunk)  # warm up (twice: the first call may load or compile code)
    run_chunk(spec, chunk)
    t = time.perf_counter()
    scs = [spec.scenario(0, j) for j in range(n)]
    t_sc = time.perf_counter() - t
    pa = protocol_arrays(scs[0].protocol, scs[0].sample_period_s)
    t = time.perf_counter()
    pack_batch(scs, pa)
    t_pack = time.perf_counter() - t
    t = time.perf_counter()
    simulate_batch(scs, seed=1)
    t_batch = time.perf_counter() - t
    t = time.perf_counter()
    table, _ = run_chunk(spec, chunk)
    t_chunk = time.perf_counter() - t
    import pyarrow.parquet as pq

    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        pq.write_table(table, os.path.join(d, "p.parquet"))
        t_write = time.perf_counter() - t
    print(f"profile of one {n}-case chunk (vss-ao + physical, noise-free):")
    print(f"  build scenarios      {1e3 * t_sc:8.1f} ms")
    print(f"  pack (plant expm, estimator and controller set-up) {1e3 * t_pack:8.1f} ms")
    print(f"  simulate_batch (pack + kernel) {1e3 * t_batch:8.1f} ms")
    print(f"  run_chunk (all of it + table) {1e3 * t_chunk:8.1f} ms")
    print(f"  parquet write        {1e3 * t_write:8.1f} ms")
    print("kernel-only throughput by configuration (simulate_batch, 256 cases):")
    wp = [s.workpiece for s in scs]
    for label, kw in (("vss-ao + physical", dict(controller="vss-ao")),
                      ("vss-ao + physical, 0.01 N noise", dict(controller="vss-ao", sensor=Sensor(noise_std_N=0.01))),
                      ("vss-ao + rls", dict(controller="vss-ao", estimator="rls")),
                      ("pi + physical", dict(controller="pi", estimator="physical")),
                      ("pi, no estimator", dict(controller="pi")),
                      ("vss, no estimator", dict(controller="vss"))):
        batch = [Scenario(workpiece=w, **kw) for w in wp]
        simulate_batch(batch[:2])
        dt = cpu = math.inf
        for _ in range(2):  # the better of two runs: the machine may be shared
            t = time.perf_counter()
            c0 = os.times()
            simulate_batch(batch, seed=1)
            dt = min(dt, time.perf_counter() - t)
            c1 = os.times()
            cpu = min(cpu, c1.user - c0.user + c1.system - c0.system)
        print(f"  {label:34s} {n * STEPS_PER_CASE / dt:10.3e} case-steps/s wall; "
              f"{1e9 * cpu / (n * STEPS_PER_CASE):6.1f} CPU-ns per case-step")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="100,1000,10000")
    ap.add_argument("--base", choices=("default", "paper"), default="default",
                    help="default: vss-ao-online on the hybrid plant; paper: vss-ao on the linear plant")
    ap.add_argument("--rss-cases", default="", help="comma list: peak RSS of sweeps of these sizes (subprocesses)")
    ap.add_argument("--no-dask", action="store_true")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--noise", type=float, default=0.0,
                    help="also run the in-process sweeps with this sensor noise [N], interleaved, and print the ratio")
    ap.add_argument("--repeat", type=int, default=1, help="in-process sweeps: the best of this many runs")
    ap.add_argument("--child", nargs=2, metavar=("N", "OUT"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    global BASE
    BASE = args.base
    if args.child:
        _child(int(args.child[0]), args.child[1])
        return
    import numba

    import gripforce

    print(f"gripforce {gripforce.__version__}, numba {numba.__version__}, {os.cpu_count()} cores, "
          f"numba threads {numba.get_num_threads()}; base {BASE}; load average {os.getloadavg()[0]:.2f} at start")
    if args.profile:
        _profile()
        return
    sizes = [int(s) for s in args.sizes.split(",")]
    with tempfile.TemporaryDirectory() as d:
        _run(4, os.path.join(d, "warm"))  # compile / load the numba cache: the parallel loop (one chunk) ...
        _run(8, os.path.join(d, "warm-chunks"), chunk_size=2)  # ... and the serial kernel (a chunk per thread)
        if args.noise > 0.0:
            _run(4, os.path.join(d, "warm-noise"), noise_N=args.noise)
            _run(8, os.path.join(d, "warm-noise-chunks"), chunk_size=2, noise_N=args.noise)
        rows, nrows = [], []
        for n in sizes:
            best: dict[float, dict] = {}
            least_cpu: dict[float, float] = {}  # the CPU ratio from the least CPU time of each, not the best wall's
            for rep in range(args.repeat):  # interleaved, so that a change of load hits both
                for noise in (0.0, args.noise) if args.noise > 0.0 else (0.0,):
                    r = _run(n, os.path.join(d, f"in-{n}-{noise}-{rep}"), noise_N=noise)
                    if noise not in best or r["wall_s"] < best[noise]["wall_s"]:
                        best[noise] = r
                    least_cpu[noise] = min(least_cpu.get(noise, math.inf), r["cpu_s"])
            rows.append(best[0.0])
            if args.noise > 0.0:
                nrows.append({**best[args.noise], "least_cpu_ratio": least_cpu[args.noise] / least_cpu[0.0]})
        print(f"in-process (a chunk per core, each in a thread on the serial kernel; best of {args.repeat}):")
        _print_rows("in-process", rows)
        if nrows:
            _print_rows(f"{args.noise:g} N noise", nrows)
            for r0, r1 in zip(rows, nrows, strict=True):
                print(f"  noisy / noise-free, {r0['cases']:>7d} cases: wall {r1['wall_s'] / r0['wall_s']:.3f} (best "
                      f"walls), CPU {r1['least_cpu_ratio']:.3f} (least CPU times)")
        if not args.no_dask:
            from distributed import Client, LocalCluster

            t = time.perf_counter()
            cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address=None, silence_logs=40)
            client = Client(cluster)
            t_start = time.perf_counter() - t
            try:
                _run(4, os.path.join(d, "warm-dask"), client=client)
                drows = [_run(n, os.path.join(d, f"dask-{n}"), client=client) for n in sizes]
            finally:
                client.close()
                cluster.close()
            print(f"Dask LocalCluster ({args.workers} worker processes, 1 numba thread each; "
                  f"cluster start {t_start:.1f} s, not included):")
            _print_rows("dask-local", drows)
        for n in [int(s) for s in args.rss_cases.split(",") if s]:
            out = os.path.join(d, f"rss-{n}")
            res = subprocess.run([sys.executable, __file__, "--child", str(n), out],
                                 capture_output=True, text=True, check=True)
            r = json.loads(res.stdout.strip().splitlines()[-1])
            print(f"peak RSS of a {r['cases']}-case in-process sweep (subprocess): {r['peak_rss_MiB']:.0f} MiB; "
                  f"{r['wall_s']:.1f} s wall, {r['case_steps_per_s']:.3e} case-steps/s", flush=True)
    print(f"load average {os.getloadavg()[0]:.2f} at end")


if __name__ == "__main__":
    main()
