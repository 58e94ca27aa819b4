"""Closed-loop engine benchmark (issue #4): the reference protocol loop, vss-ao with the physical estimator.

Prints, from one run on this machine:
- ns per step of the compiled single case;
- the same loop run as plain NumPy/Python (the same source with numba's JIT disabled, in a subprocess);
- python-control's discrete-time ``input_output_response`` on the same loop, the plant sampled at Ts;
- the batch throughput in case-steps/s at 1, 100 and 10,000 cases;
- the per-step cost of vss-ao-online against vss-ao (issue #7: at most 2x);
and the ratios. Target: >= 300x faster than python-control per simulation.

Usage: ``python benchmarks/bench_closed_loop.py [--quick] [--controller NAME]``
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numba
import numpy as np

from gripforce.params import KNOWN_BOX, Workpiece
from gripforce.plant.sampled import pack_linear
from gripforce.sim.sample import controller_sample
from gripforce.simulate import Scenario, pack_algorithms, protocol_arrays, simulate_batch


@numba.njit(cache=True)
def _sample(ep, es, eo, cp, cs, co, y, closed, u_open, yd, yd_dot, adapt, u_max):
    return controller_sample(ep[0], es[0], eo[0], cp[0], cs[0], co[0], y, closed, u_open, yd, yd_dot, adapt, u_max)


def _best(fn, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def compiled_single(sc: Scenario, repeat: int = 5) -> float:
    """ns per step of one case through the compiled batch kernel (a batch of one)."""
    simulate_batch([sc])  # compile / load cache
    n = protocol_arrays(sc.protocol, sc.sample_period_s).n
    return _best(lambda: simulate_batch([sc]), repeat) / n * 1e9


def python_loop(controller: str, n_steps: int) -> float:
    """ns per step of the same loop with numba disabled (pure Python + NumPy), in a subprocess."""
    code = (
        "import time, json\n"
        "from gripforce.simulate import Scenario, Protocol, simulate_batch\n"
        f"sc = Scenario(controller={controller!r}, protocol=Protocol(identification_s={n_steps // 2 * 1e-4!r}, "
        f"force_phase_s={n_steps // 2 * 1e-4!r}))\n"
        "t0 = time.perf_counter(); simulate_batch([sc]); dt = time.perf_counter() - t0\n"
        f"print(json.dumps(dt / {n_steps} * 1e9))\n"
    )
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def python_control_loop(sc: Scenario, n_steps: int) -> float:
    """ns per step of python-control's discrete ``input_output_response`` on the same loop.

    The plant is ``control.ss(Ad, Bd, C, 0, dt=Ts)``; the controller side (estimator + controller, the
    compiled step code) is a discrete ``NonlinearIOSystem``; the two are interconnected in feedback.
    """
    import control

    pk = pack_algorithms(sc)
    pl = pack_linear(sc.gripper, sc.workpiece, sc.sample_period_s)
    pa = protocol_arrays(sc.protocol, sc.sample_period_s)
    Ts = sc.sample_period_s
    plant = control.ss(pl["Ad"][0], pl["Bd"][0].reshape(4, 1), pl["C"][0].reshape(1, 4), np.zeros((1, 1)),
                       dt=Ts, inputs="u", outputs="y", name="plant")
    # The controller side's state is its records (all float64 fields) laid end to end.
    parts = [pk.es, pk.eo, pk.cs, pk.co]
    sizes = [r.dtype.itemsize // 8 for r in parts]
    bounds = np.cumsum([0, *sizes])
    u_max = sc.simulation.u_max_V

    def step(t: float, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, float]:
        recs = [np.ascontiguousarray(x[bounds[i]:bounds[i + 1]]).view(r.dtype) for i, r in enumerate(parts)]
        k = min(int(round(t / Ts)), pa.n - 1)
        closed = pa.mode[k] != 0
        _, u = _sample(pk.ep, recs[0], recs[1], pk.cp, recs[2], recs[3], float(y[0]), closed, pa.u_open[k], 10.0,
                       0.0, pa.adapt[k] != 0, u_max)
        return np.concatenate([r.view(np.float64) for r in recs]), u

    ctrl = control.NonlinearIOSystem(lambda t, x, y, p: step(t, x, y)[0],
                                     lambda t, x, y, p: np.array([step(t, x, y)[1]]),
                                     states=int(bounds[-1]), inputs="y", outputs="u", dt=Ts, name="ctrl")
    loop = control.interconnect([plant, ctrl], inputs=[], outputs=["y"], connections=[["plant.u", "ctrl.u"],
                                                                                     ["ctrl.y", "plant.y"]])
    T = np.arange(n_steps) * Ts
    x0 = np.concatenate([np.zeros(4), *(r.view(np.float64) for r in parts)])
    t0 = time.perf_counter()
    control.input_output_response(loop, T, 0.0, X0=x0)
    return (time.perf_counter() - t0) / n_steps * 1e9


def batch_throughput(controller: str, n_cases: int, repeat: int = 2) -> float:
    """case-steps/s of one batch call over workpieces spread over the known box."""
    rng = np.random.default_rng(0)
    kw = np.exp(rng.uniform(np.log(KNOWN_BOX.k_w_min), np.log(KNOWN_BOX.k_w_max), n_cases))
    bw = np.exp(rng.uniform(np.log(KNOWN_BOX.b_w_min), np.log(KNOWN_BOX.b_w_max), n_cases))
    scs = [Scenario(controller=controller, workpiece=Workpiece(k_w=float(k), b_w=float(b))) for k, b in
           zip(kw, bw, strict=True)]
    n = protocol_arrays(scs[0].protocol, scs[0].sample_period_s).n
    simulate_batch(scs[:1])
    t = _best(lambda: simulate_batch(scs), repeat)
    return n_cases * n / t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer steps for the slow baselines, no 10k batch")
    ap.add_argument("--controller", default="vss-ao")
    args = ap.parse_args()
    sc = Scenario(controller=args.controller)
    ns_c = compiled_single(sc)
    n_py = 2_000 if args.quick else 10_000
    ns_py = python_loop(args.controller, n_py)
    ns_pc = python_control_loop(sc, n_py // 2)
    print(f"reference protocol, {args.controller} + {sc.estimator}, Ts = {sc.sample_period_s:g} s")
    print(f"  compiled single case          {ns_c:12.1f} ns/step")
    print(f"  plain NumPy/Python loop       {ns_py:12.1f} ns/step   ({ns_py / ns_c:8.0f}x slower)")
    print(f"  python-control discrete loop  {ns_pc:12.1f} ns/step   ({ns_pc / ns_c:8.0f}x slower; target >= 300x)")
    sizes = (1, 100) if args.quick else (1, 100, 10_000)
    base = None
    for n in sizes:
        thr = batch_throughput(args.controller, n)
        base = base or thr
        print(f"  batch {n:6d} cases            {thr:12.3e} case-steps/s ({thr / base:5.2f}x the 1-case rate)")
    # Issue #7: the online controller (estimator adapting throughout) must stay within 2x of vss-ao per step.
    ns_ao = compiled_single(Scenario(controller="vss-ao"))
    ns_on = compiled_single(Scenario(controller="vss-ao-online"))
    print(f"  vss-ao-online vs vss-ao       {ns_on:8.1f} vs {ns_ao:8.1f} ns/step ({ns_on / ns_ao:4.2f}x; target <= 2x)")
    print(json.dumps({"compiled_ns_per_step": ns_c, "python_ns_per_step": ns_py,
                      "python_control_ns_per_step": ns_pc, "ratio_vs_python_control": ns_pc / ns_c}))


if __name__ == "__main__":
    main()
