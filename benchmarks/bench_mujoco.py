"""Cost of the MuJoCo co-simulation (issue #14), all figures from one run.

For each integrator, at Ts = 1e-4 s with 10 substeps (substep 1e-5 s), on the soft workpiece:
- a co-simulated second: ``simulate_mujoco`` on a 0.5 s identification and a 0.5 s force phase;
- MuJoCo's own stepping: ten ``mj_step`` per sample in a compiled loop, nothing else;
- the sampling: ``MujocoPlant.run_open_loop``, which adds the forward pass at each sample instant and the
  acceleration stage redone with the new command (the force is read at the sample instant);
- the controller step's overhead per sample beyond MuJoCo: the same compiled closed loop with MuJoCo's functions
  replaced by empty C functions (estimator, controller, sensor model, traces, the indirect calls), and, as a
  cross-check, the difference between the co-simulation and the sampled open loop;
- the exact engine on the same scenario, and the ratio.
Each time is the calling thread's CPU time (every measured loop runs on it; CPU time, not wall time, so that
other processes on a shared machine do not count), the best of ``--repeat`` interleaved rounds. Target: overhead
at most 2 us per sample.

Usage: ``python benchmarks/bench_mujoco.py [--repeat N] [--controller NAME]``
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np
from numba import types

from gripforce.cosim import _mjkernel as MK
from gripforce.cosim.mjcf import MujocoOptions
from gripforce.cosim.mujoco import MujocoPlant, _functions, simulate_mujoco
from gripforce.layout import new_record
from gripforce.metrics import N_METRICS
from gripforce.params import SOFT
from gripforce.sim import engine
from gripforce.simulate import Protocol, Scenario, SimulationConfig, pack_algorithms, protocol_arrays, simulate

TS = 1e-4
SUBSTEP = 1e-5


@numba.njit(cache=True, nogil=True)
def bare_steps(fns: tuple, lay: np.ndarray, n_samples: int) -> None:
    """Only MuJoCo: ``n_samples`` times ``lay[L_NSUB]`` calls of mj_step."""
    step = fns[2]
    for _ in range(n_samples):
        for _ in range(lay[MK.L_NSUB]):
            step(lay[MK.L_MODEL], lay[MK.L_DATA])


@numba.cfunc(types.void(types.voidptr, types.voidptr))
def _nop2(m, d):  # type: ignore[no-untyped-def]
    pass


@numba.cfunc(types.void(types.voidptr, types.voidptr, types.intc))
def _nop3(m, d, n):  # type: ignore[no-untyped-def]
    pass


@numba.cfunc(types.void(types.voidptr, types.voidptr, types.intc, types.intc))
def _nop4(m, d, a, b):  # type: ignore[no-untyped-def]
    pass


NULL_FNS = (_nop2.ctypes, _nop4.ctypes, _nop2.ctypes, _nop2.ctypes, _nop2.ctypes, _nop2.ctypes, _nop3.ctypes)


def null_mujoco_loop(sc: Scenario, plant: MujocoPlant) -> float:
    """The co-simulation's closed loop with empty MuJoCo functions; returns its time [s]."""
    Ts = sc.sample_period_s
    pa = protocol_arrays(sc.protocol, Ts)
    pk = pack_algorithms(sc)
    es, eo, cs, co = pk.es.copy(), pk.eo.copy(), pk.cs.copy(), pk.co.copy()
    lay, contact = plant._prepare(Ts)
    ctrl, sdata, qpos, qvel, warn = plant._views()
    sdata[:] = sc.protocol.force_N  # a force the loop can hold without saturating (nothing moves it)
    n = pa.n
    trace, extra = np.empty((n, engine.N_SIG)), np.empty((n, 3))
    metrics = np.empty(N_METRICS)
    window = new_record(engine.WINDOW_EXACT)
    t0 = time.thread_time()
    term, steps = MK.closed_loop(NULL_FNS, lay, plant.substep_s, plant.gap_m, ctrl, sdata, qpos, qvel, warn,
                                 pk.ep, es, eo, pk.cp, cs, co, pa.mode, pa.u_open, pa.shape, pa.shape_dot,
                                 pa.adapt, sc.protocol.force_N, 0.0, 0.0, 0, np.uint64(1), sc.simulation.u_max_V, Ts,
                                 1e3, 10**9, pa.k_force, window, trace, extra, metrics, contact)
    dt = time.thread_time() - t0
    assert steps == n, (term, steps)
    return dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="rounds; each figure is the best round")
    ap.add_argument("--controller", default="vss-ao", help="controller in the loop (default vss-ao)")
    args = ap.parse_args()
    sc = Scenario(controller=args.controller, workpiece=SOFT,
                  protocol=Protocol(identification_s=0.5, force_phase_s=0.5),
                  simulation=SimulationConfig(sample_period_s=TS, saturation_limit_s=10.0))
    n = protocol_arrays(sc.protocol, TS).n
    u = np.full(n, 1.0)
    plants = {i: MujocoPlant.from_params(sc.gripper, sc.workpiece, options=MujocoOptions(substep_s=SUBSTEP,
                                                                                         integrator=i))
              for i in ("RK4", "Euler")}
    null_plant = MujocoPlant.from_params(sc.gripper, sc.workpiece)
    best: dict[str, float] = {}

    def timed(key: str, fn) -> None:  # type: ignore[no-untyped-def]
        t0 = time.thread_time()
        fn()
        best[key] = min(best.get(key, np.inf), time.thread_time() - t0)

    # Warm-up (compile or load the caches), then interleaved rounds.
    simulate(scenario=sc)
    for p in plants.values():
        p.run_open_loop(u[:10], TS)
        simulate_mujoco(scenario=sc.replace(protocol=Protocol(identification_s=0.01, force_phase_s=0.01)), plant=p)
        bare_steps(_functions(), p._prepare(TS)[0], 1)
    null_mujoco_loop(sc, null_plant)
    for _ in range(args.repeat):
        timed("exact", lambda: simulate(scenario=sc))
        best["null"] = min(best.get("null", np.inf), null_mujoco_loop(sc, null_plant))
        for name, p in plants.items():
            def bare(p: MujocoPlant = p) -> None:
                lay = p._prepare(TS)[0]
                p.data.ctrl[0] = 1.0
                bare_steps(_functions(), lay, n)
            timed(f"bare {name}", bare)
            timed(f"open {name}", lambda p=p: p.run_open_loop(u, TS))
            timed(f"cosim {name}", lambda p=p: simulate_mujoco(scenario=sc, plant=p))

    us = 1e6 / n
    print(f"MuJoCo co-simulation, {args.controller}, Ts = {TS:g} s, {round(TS / SUBSTEP)} substeps of {SUBSTEP:g} s, "
          f"{n} samples (1 s); thread CPU time, best of {args.repeat} rounds\n")
    print("| integrator | co-simulated second [s] | MuJoCo stepping [us/sample] | sampling at the instants "
          "[us/sample] | controller overhead, null MuJoCo [us/sample] | cosim - open loop [us/sample] | "
          "cosim / exact engine |")
    print("|---|---|---|---|---|---|---|")
    for name in plants:
        cos, bare_t, open_t = best[f"cosim {name}"], best[f"bare {name}"], best[f"open {name}"]
        print(f"| {name} | {cos:.3f} | {bare_t * us:.1f} | {(open_t - bare_t) * us:.2f} | {best['null'] * us:.3f} | "
              f"{(cos - open_t) * us:.2f} | {cos / best['exact']:.0f} |")
    print(f"\nexact engine: {best['exact'] * 1e3:.2f} ms per simulated second ({best['exact'] * us * 1e3:.0f} ns "
          f"per sample)")


if __name__ == "__main__":
    main()
