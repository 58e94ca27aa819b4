"""Cost of the grasp (issue #13, item 5), measured in one run, printed as ratios and rates with the machine's load.

1. The contact check when no event occurs: the reference protocol (g = 0, L_a = 0, no limit, no release) on the
   hybrid plant record, which checks its guards every period, against the linear plant record, which has none,
   on the same batch through the same compiled engine (serial kernel, thread CPU time, best of ``--repeat``,
   interleaved). Target: at most 1.10.
2. The grasp protocol's throughput: a batch of grasp cases (every case a different gap, approach speed and seed,
   the realistic gripper with L_a, a current limit and an encoder, 0.01 N noise) through the parallel kernel
   in-process, in case-steps per second of wall time, best of ``--repeat``. Target: >= 2.5e7 on 2 cores.
3. The sensor noise's cost (issue #18, item 3): the grasp batch of 2 without noise and with 0.01 N, through the
   serial kernel alone (packed once; thread CPU time, best of ``--repeat``, interleaved), in ns per case-step.

The load average is printed before and after: on a shared machine the throughput scales with the cores we get.

Usage: ``python benchmarks/bench_grasp.py [--cases N] [--repeat N]``
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from gripforce.metrics import N_METRICS
from gripforce.params import HARD, SOFT, Gripper
from gripforce.sim import engine, grasp_engine
from gripforce.sim.grasp_case import pack_grasp_batch
from gripforce.simulate import Grasp, Protocol, Scenario, Sensor, SimulationConfig, simulate_batch


def _best(fn, repeat: int, clock) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = clock()
        fn()
        best = min(best, clock() - t0)
    return best


def contact_check_ratio(cases: int, repeat: int) -> tuple[float, int]:
    """Per-step time of the hybrid record over the linear record on the reference protocol (no event)."""
    scs = [Scenario(controller="sta", workpiece=SOFT if i % 2 else HARD, protocol=Protocol(),
                    sensor=Sensor(noise_std_N=0.01, seed=i)) for i in range(cases)]
    lin = [sc.replace(simulation=SimulationConfig(plant="linear")) for sc in scs]
    hyb = [sc.replace(simulation=SimulationConfig(plant="hybrid")) for sc in scs]
    for batch in (lin, hyb):  # compile and warm up
        simulate_batch(batch, parallel=False)
    r_l = simulate_batch(lin, parallel=False)
    r_h = simulate_batch(hyb, parallel=False)
    assert np.array_equal(r_l.metrics, r_h.metrics, equal_nan=True), "g = 0: the two plants must agree bit for bit"
    t_l = t_h = np.inf
    for _ in range(repeat):  # interleaved, so that a change of load hits both
        t_l = min(t_l, _best(lambda: simulate_batch(lin, parallel=False), 1, time.thread_time))
        t_h = min(t_h, _best(lambda: simulate_batch(hyb, parallel=False), 1, time.thread_time))
    return t_h / t_l, int(r_l.steps.sum())


def _grasp_batch(cases: int, noise_N: float = 0.01) -> list[Scenario]:
    rng = np.random.default_rng(1)
    g = Gripper(L_a=0.24e-3, i_max=5.0, counts_per_rev=2048)
    return [Scenario(controller="sta", workpiece=SOFT if i % 2 else HARD, gripper=g,
                     sensor=Sensor(noise_std_N=noise_N, seed=i),
                     grasp=Grasp(gap_m=float(rng.uniform(0.0, 0.01)),
                                 approach_speed_m_per_s=float(rng.uniform(0.02, 0.2)), duration_s=1.0))
            for i in range(cases)]


def grasp_rate(cases: int, repeat: int) -> tuple[float, int, float, float, float]:
    """Case-steps per second of wall time of a grasp batch on the parallel kernel, the steps per case, the wall
    time, case-steps per CPU-second, and the packing time (Python, included in the wall time)."""
    scs = _grasp_batch(cases)
    r = simulate_batch(scs)  # compile and warm up
    done = int(r.steps.sum())
    t = _best(lambda: simulate_batch(scs), repeat, time.perf_counter)
    # CPU time of the whole process (all threads): on a loaded machine, case-steps per CPU-second times the
    # cores is what the same batch would reach with the cores to itself (assuming the prange scales)
    cpu = _best(lambda: simulate_batch(scs), repeat, time.process_time)
    t_pack = _best(lambda: pack_grasp_batch(scs), repeat, time.perf_counter)
    return done / t, done // cases, t, done / cpu, t_pack


def noise_cost(cases: int, repeat: int) -> tuple[float, float]:
    """Thread CPU ns per case-step of the serial grasp kernel alone: ``(noise-free, 0.01 N noise)``."""
    kernels = {}
    for noise in (0.0, 0.01):
        b = pack_grasp_batch(_grasp_batch(cases, noise))

        def run(b=b) -> float:
            # the state records are in/out: every run starts from copies of the packed ones
            bb = b._replace(**{f: getattr(b, f).copy() for f in ("plant_state", "es", "eo", "cs", "co", "gs")})
            out = grasp_engine.GraspOutputs(trace=np.empty((0, b.n, engine.N_SIG)),
                                            metrics=np.empty((cases, N_METRICS)),
                                            grasp=np.empty((cases, grasp_engine.N_GRASP)),
                                            termination=np.empty(cases, dtype=np.int8),
                                            steps=np.empty(cases, dtype=np.int64))
            t0 = time.thread_time()
            grasp_engine.run_grasp_batch_serial(bb, out)
            dt = time.thread_time() - t0
            assert (out.termination == 0).all() and int(out.steps.sum()) == cases * b.n
            return dt

        run()  # compile and warm up
        kernels[noise] = (run, cases * b.n)
    best = {noise: np.inf for noise in kernels}
    for _ in range(repeat):  # interleaved
        for noise, (run, _steps) in kernels.items():
            best[noise] = min(best[noise], run())
    return 1e9 * best[0.0] / kernels[0.0][1], 1e9 * best[0.01] / kernels[0.01][1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=256, help="cases per batch (default 256)")
    ap.add_argument("--repeat", type=int, default=5, help="timed repetitions, best kept (default 5)")
    a = ap.parse_args()
    load0 = os.getloadavg()
    ratio, steps = contact_check_ratio(max(2, a.cases // 8), a.repeat)
    rate, per_case, t, per_cpu, t_pack = grasp_rate(a.cases, a.repeat)
    ns_free, ns_noisy = noise_cost(max(2, a.cases // 8), a.repeat)
    load1 = os.getloadavg()
    print(f"cores: {os.cpu_count()}, load average (1, 5, 15 min) before {load0[0]:.2f} {load0[1]:.2f} "
          f"{load0[2]:.2f}, after {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    print(f"1. contact check, no event: hybrid / linear plant record per step = {ratio:.3f} "
          f"(target <= 1.10; {steps} case-steps a batch, thread CPU time)")
    print(f"2. grasp batch: {a.cases} cases x {per_case} steps in {t:.3f} s wall: {rate:.3g} case-steps/s "
          f"(target >= 2.5e7 on 2 cores); {per_cpu:.3g} case-steps per CPU-second, so "
          f"{per_cpu * (os.cpu_count() or 1):.3g} case-steps/s with all {os.cpu_count()} cores to itself; "
          f"packing {t_pack:.3f} s of the wall time")
    print(f"3. noise cost, serial grasp kernel: {ns_free:.1f} ns per case-step noise-free, {ns_noisy:.1f} with 0.01 N "
          f"(ratio {ns_noisy / ns_free:.3f}; thread CPU time)")


if __name__ == "__main__":
    main()
