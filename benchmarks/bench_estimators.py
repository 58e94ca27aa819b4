"""Cost of one estimator ``update`` (paper, rls, physical) inside a compiled loop, against one plant ZOH step.

Each estimator runs ``est_update`` + ``est_set_input`` (the code the simulator, the real-time runner and the
C generator share) over a recorded identification experiment (spec §6 multisine, soft workpiece, exact ZOH
samples). The reference is one plant step ``x <- Ad x + Bd u`` (4x4 matvec plus the input), timed in the same
run and in the same way. Figures are the best of several repetitions, in ns per sample.

Run: ``.venv/bin/python benchmarks/bench_estimators.py [--samples N] [--repeat R]``
"""

from __future__ import annotations

import argparse
import platform
import time

import numba
import numpy as np

from gripforce.engine import _borrow
from gripforce.estimators import ESTIMATORS, build_estimator
from gripforce.estimators._kernel import est_set_input, est_update
from gripforce.params import SOFT
from gripforce.plant import Plant
from gripforce.simulate import multisine


@numba.njit(cache=False)  # a cache would not notice edits to the estimator kernel
def estimator_loop(kind: int, ep: np.ndarray, es: np.ndarray, y: np.ndarray, u: np.ndarray) -> float:
    # As in the simulator's loop: views without reference counting (two atomic operations per call otherwise)
    ep = _borrow(ep)
    es = _borrow(es)
    acc = 0.0
    for k in range(y.shape[0]):
        est_update(kind, ep, es, y[k], True)
        est_set_input(es, u[k])
        acc += es[0]
    return acc


@numba.njit(cache=False)  # a cache would not notice edits to the estimator kernel
def plant_loop(Ad: np.ndarray, Bd: np.ndarray, u: np.ndarray) -> float:
    x = np.zeros(4)
    xn = np.zeros(4)
    acc = 0.0
    for k in range(u.shape[0]):
        for i in range(4):
            s = Bd[i] * u[k]
            for j in range(4):
                s += Ad[i, j] * x[j]
            xn[i] = s
        for i in range(4):
            x[i] = xn[i]
        acc += x[0]
    return acc


def best_ns(fn, n: int, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best / n * 1e9


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=200_000)
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    Ts = 1e-4
    n = args.samples
    plant = Plant(workpiece=SOFT)
    Ad, Bd = plant.discretize(Ts)
    C = plant.C
    t = np.arange(n) * Ts
    u = multisine(t % 1.0)  # the 1 s reference excitation, repeated
    x = np.zeros(4)
    y = np.empty(n)
    for k in range(n):
        y[k] = C @ x
        x = Ad @ x + Bd * u[k]
    plant_loop(Ad, Bd, u[:10])  # compile
    specs = {name: build_estimator(name, sample_period_s=Ts) for name in ESTIMATORS}
    for spec in specs.values():
        estimator_loop(spec.kind, spec.params, spec.state0.copy(), y[:10], u[:10])  # compile
    ns_plant = best_ns(lambda: plant_loop(Ad, Bd, u), n, args.repeat)
    print(f"gripforce estimator benchmark: {n} samples, best of {args.repeat}, numba {numba.__version__}, "
          f"{platform.processor() or platform.machine()}")
    print(f"  plant ZOH step (4x4 matvec + input)   {ns_plant:8.1f} ns/sample   ratio 1.00")
    for name, spec in specs.items():
        ns = best_ns(lambda spec=spec: estimator_loop(spec.kind, spec.params, spec.state0.copy(), y, u), n,
                     args.repeat)
        print(f"  estimator {name:9s} update            {ns:8.1f} ns/sample   ratio {ns / ns_plant:5.1f}")


if __name__ == "__main__":
    main()
