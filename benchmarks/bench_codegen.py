"""Generated C against the compiled Python kernel: ns per closed-loop sample, in one run.

Both sides run the same loop: the reference protocol (1 s multisine identification, then a 1 s, 10 N step;
20 000 samples at Ts = 1e-4 s) on the baked exact ZOH plant, noise-free. Per sample: estimator update,
controller (or open-loop input), saturation, plant propagation.

* C: ``gripforce_ctrl.c`` from ``gripforce codegen`` and a benchmark-local timing main, compiled with
  ``gcc -O2 -ffp-contract=off`` (the documented flags); ``gf_observe``/``gf_step`` per sample. It also
  reports the force phase alone (``gf_step`` + plant) and the single-precision build.
* Python: ``gripforce.sim.engine.run_case`` called directly (no trace, no metrics window), i.e. the numba loop
  the simulator runs, after a warm-up call.

Usage: ``python benchmarks/bench_codegen.py [--controller vss-ao] [--estimator physical] [--reps 30]``.
Prints the figures and the ratio Python/C (target: at most 1.5).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from gripforce import codegen
from gripforce.metrics import N_METRICS
from gripforce.plant.sampled import pack_linear
from gripforce.sim import engine
from gripforce.simulate import Scenario, pack_batch, protocol_arrays

MAIN = r"""#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <time.h>

#include "gripforce_ctrl.h"

#define N_ID %(n_id)d
#define N_ALL %(n)d
static const double AD[4][4] = {%(ad)s};
static const double BD[4] = {%(bd)s};
static const double CY[4] = {%(cy)s};
static const double FREQS[6] = {0.7, 2.3, 6.1, 15.7, 41.0, 107.0};
static double u_open[N_ID];

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int main(void)
{
    int k, i, rep;
    double best_all = 1e30, best_force = 1e30, check = 0.0;
    for (k = 0; k < N_ID; k++) {
        double t = (double)k * %(ts)r, u = 0.5;
        for (i = 0; i < 6; i++) {
            u += 0.12 * sin(2.0 * 3.141592653589793 * FREQS[i] * t + 0.9 * (double)(i * i));
        }
        u_open[k] = u;
    }
    for (rep = 0; rep < %(reps)d; rep++) {
        gf_state st;
        double x[4] = {0.0, 0.0, 0.0, 0.0}, xn[4], y, u = 0.0, y0 = 0.0, t0, t1, t2;
        gf_init(&st);
        t0 = now();
        t1 = t0;
        for (k = 0; k < N_ALL; k++) {
            if (k == N_ID) {
                t1 = now();
                gf_freeze(&st, 1);
                y0 = CY[0] * x[0] + CY[1] * x[1] + CY[2] * x[2] + CY[3] * x[3];
            }
            y = CY[0] * x[0] + CY[1] * x[1] + CY[2] * x[2] + CY[3] * x[3];
            if (k < N_ID) {
                u = u_open[k];
                gf_observe(&st, y, u);
            } else {
                u = gf_step(&st, y, y0 + (10.0 - y0) * 1.0, 0.0);
            }
            for (i = 0; i < 4; i++) {
                xn[i] = BD[i] * u + AD[i][0] * x[0] + AD[i][1] * x[1] + AD[i][2] * x[2] + AD[i][3] * x[3];
            }
            for (i = 0; i < 4; i++) {
                x[i] = xn[i];
            }
        }
        t2 = now();
        check += y + (double)gf_status(&st);
        if (t2 - t0 < best_all) best_all = t2 - t0;
        if (t2 - t1 < best_force) best_force = t2 - t1;
    }
    printf("%%.6g %%.6g %%.17g\n", 1e9 * best_all / N_ALL, 1e9 * best_force / (N_ALL - N_ID), check);
    return 0;
}
"""


def bench_c(sc: Scenario, precision: str, reps: int, work: Path) -> tuple[float, float]:
    d = work / precision
    codegen.write(sc, d, precision=precision)
    pl = pack_linear(sc.gripper, sc.workpiece, sc.sample_period_s)
    pa = protocol_arrays(sc.protocol, sc.sample_period_s)
    src = MAIN % {
        "n_id": pa.k_force, "n": pa.n, "ts": float(sc.sample_period_s), "reps": reps,
        "ad": ", ".join("{" + ", ".join(repr(float(v)) for v in row) + "}" for row in pl["Ad"][0]),
        "bd": ", ".join(repr(float(v)) for v in pl["Bd"][0]),
        "cy": ", ".join(repr(float(v)) for v in pl["C"][0]),
    }
    (d / "bench_main.c").write_text(src)
    subprocess.run(["gcc", "-std=c99", "-O2", "-ffp-contract=off", "bench_main.c", "gripforce_ctrl.c", "-o",
                    "bench", "-lm"], cwd=d, check=True)
    out = subprocess.run([str(d / "bench")], capture_output=True, text=True, check=True).stdout.split()
    return float(out[0]), float(out[1])


def bench_python(sc: Scenario, reps: int) -> float:
    """ns per sample of the batch kernel's numba loop (``engine.run_case``) on one case."""
    pa = protocol_arrays(sc.protocol, sc.sample_period_s)
    # No metrics window (it starts after the last sample) and no saturation stop: the loop alone.
    b0 = pack_batch([sc], pa)._replace(k_force=pa.n, sat_steps=10**9)
    trace = np.empty((1, engine.N_SIG))
    metrics = np.empty(N_METRICS)

    def once() -> float:
        b = b0._replace(es=b0.es.copy(), eo=b0.eo.copy(), cs=b0.cs.copy(), co=b0.co.copy())
        t0 = time.perf_counter()
        term, steps = engine.run_case(b, 0, False, trace, metrics)
        dt = time.perf_counter() - t0
        assert steps == pa.n, (term, steps)
        return dt

    once()  # compile / load the cache
    return 1e9 * min(once() for _ in range(reps)) / pa.n


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="vss-ao")
    ap.add_argument("--estimator", default=None)
    ap.add_argument("--reps", type=int, default=30)
    args = ap.parse_args(argv)
    sc = Scenario(controller=args.controller, estimator=args.estimator)
    with tempfile.TemporaryDirectory() as tmp:
        c_all, c_force = bench_c(sc, "double", args.reps, Path(tmp))
        f_all, f_force = (bench_c(sc, "float", args.reps, Path(tmp)) if sc.estimator != "rls"
                          else (float("nan"), float("nan")))
    py_all = bench_python(sc, args.reps)
    print(f"gripforce codegen benchmark: {sc.controller} with estimator {sc.estimator}, Ts = {sc.sample_period_s:g} s,"
          f" {int(round((sc.protocol.identification_s + sc.protocol.force_phase_s) / sc.sample_period_s))} samples,"
          f" best of {args.reps}")
    print(f"  C double  (gcc -O2)   {c_all:8.1f} ns/sample (whole protocol)   {c_force:8.1f} ns/sample "
          "(force phase: gf_step + plant)")
    print(f"  C float   (gcc -O2)   {f_all:8.1f} ns/sample (whole protocol)   {f_force:8.1f} ns/sample")
    print(f"  Python (numba loop)   {py_all:8.1f} ns/sample (sim.engine.run_case, whole protocol)")
    ratio = py_all / c_all
    print(f"  ratio Python / C      {ratio:8.2f}   (target <= 1.5: {'met' if ratio <= 1.5 else 'NOT met'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
