"""Translated C against today's hand-mirrored C and numba: translation time and ns per sample, in one run.

The loop is the one of ``bench_codegen.py`` (reference protocol: 1 s multisine identification adapting, then a
1 s, 10 N step with frozen estimates; 20 000 samples at Ts = 1e-4 s on the exact ZOH plant, noise-free).

* hand C: ``gripforce codegen`` (``gf_observe``/``gf_step``; gains baked in as constants, one kind compiled).
* translated C: ``engine.controller_sample`` (estimator update, controller step, saturation) translated from
  its Python source by ``gripforce.codegen.translate``; the kinds are run-time integers and the gains are read
  from the packed ``ep``/``cp`` vectors, exactly as numba runs it.
* numba: ``engine.run_case`` (the simulator's loop) after a warm-up call.

Both C programs are built with ``gcc -std=c99 -O2 -ffp-contract=off``; each prints its final force, which
must agree (both compute what numba computes). Usage: ``python benchmarks/bench_translate.py [--controller
vss-ao] [--estimator physical] [--reps 30]``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np
from bench_codegen import bench_c, bench_python

from gripforce import engine
from gripforce.codegen.translate import translate
from gripforce.simulate import Scenario, pack_cases, protocol_arrays

MAIN = r"""#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <time.h>

#include "tr.h"

#define N_ID %(n_id)d
#define N_ALL %(n)d
static const double AD[4][4] = {%(ad)s};
static const double BD[4] = {%(bd)s};
static const double CY[4] = {%(cy)s};
static const double FREQS[6] = {0.7, 2.3, 6.1, 15.7, 41.0, 107.0};
static double EP[%(n_ep)d] = {%(ep)s};
static const double ES0[%(n_es)d] = {%(es0)s};
static double CP[%(n_cp)d] = {%(cp)s};
static const double CS0[%(n_cs)d] = {%(cs0)s};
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
    double best_all = 1e30, y_end = 0.0;
    for (k = 0; k < N_ID; k++) {
        double t = (double)k * %(ts)r, u = 0.5;
        for (i = 0; i < 6; i++) {
            u += 0.12 * sin(2.0 * 3.141592653589793 * FREQS[i] * t + 0.9 * (double)(i * i));
        }
        u_open[k] = u;
    }
    for (rep = 0; rep < %(reps)d; rep++) {
        double es[%(n_es)d], cs[%(n_cs)d];
        double x[4] = {0.0, 0.0, 0.0, 0.0}, xn[4], y = 0.0, u = 0.0, u_raw = 0.0, t0, t2;
        for (i = 0; i < %(n_es)d; i++) es[i] = ES0[i];
        for (i = 0; i < %(n_cs)d; i++) cs[i] = CS0[i];
        t0 = now();
        for (k = 0; k < N_ALL; k++) {
            int closed = k >= N_ID;
            y = CY[0] * x[0] + CY[1] * x[1] + CY[2] * x[2] + CY[3] * x[3];
            gf_controller_sample(%(est_kind)d, EP, es, %(ctrl_kind)d, CP, cs, y, closed, closed ? 0.0 : u_open[k],
                                 10.0, 0.0, !closed, %(u_max)r, &u_raw, &u);
            for (i = 0; i < 4; i++) {
                xn[i] = BD[i] * u + AD[i][0] * x[0] + AD[i][1] * x[1] + AD[i][2] * x[2] + AD[i][3] * x[3];
            }
            for (i = 0; i < 4; i++) {
                x[i] = xn[i];
            }
        }
        t2 = now();
        y_end = y;
        if (t2 - t0 < best_all) best_all = t2 - t0;
    }
    printf("%%.6g %%.17g\n", 1e9 * best_all / N_ALL, y_end);
    return 0;
}
"""


def _vec(v: np.ndarray) -> str:
    return ", ".join("NAN" if np.isnan(x) else repr(float(x)) for x in v) if v.size else "0.0"


def translated_c(sc: Scenario, reps: int, work: Path) -> tuple[float, float, float]:
    """(seconds to translate, ns per sample, final force) of the translated controller_sample."""
    A = numba.types.Array(numba.float64, 1, "C")
    F, I, B = numba.float64, numba.int64, numba.boolean
    t0 = time.perf_counter()
    tr = translate(engine.controller_sample, [(I, A, A, I, A, A, F, B, F, F, F, B, F)])
    t_translate = time.perf_counter() - t0
    d = work / "translated"
    d.mkdir()
    (d / "tr.h").write_text(tr.header())
    (d / "tr.c").write_text(tr.source("tr.h"))
    pk = pack_cases([sc])
    pa = protocol_arrays(sc.protocol, sc.sample_period_s)
    src = MAIN % {
        "n_id": pa.k_force, "n": pa.n, "ts": float(sc.sample_period_s), "reps": reps,
        "ad": ", ".join("{" + _vec(row) + "}" for row in pk.Ad[0]), "bd": _vec(pk.Bd[0]), "cy": _vec(pk.C[0]),
        "n_ep": max(pk.ep[0].size, 1), "ep": _vec(pk.ep[0]), "n_es": pk.es0[0].size, "es0": _vec(pk.es0[0]),
        "n_cp": pk.cp[0].size, "cp": _vec(pk.cp[0]), "n_cs": pk.cs0[0].size, "cs0": _vec(pk.cs0[0]),
        "est_kind": pk.est_kind, "ctrl_kind": pk.ctrl_kind, "u_max": float(sc.simulation.u_max_V),
    }
    (d / "main.c").write_text(src)
    subprocess.run(["gcc", "-std=c99", "-O2", "-ffp-contract=off", "main.c", "tr.c", "-o", "bench", "-lm"], cwd=d,
                   check=True)
    out = subprocess.run([str(d / "bench")], capture_output=True, text=True, check=True).stdout.split()
    return t_translate, float(out[0]), float(out[1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="vss-ao")
    ap.add_argument("--estimator", default=None)
    ap.add_argument("--reps", type=int, default=30)
    args = ap.parse_args(argv)
    sc = Scenario(controller=args.controller, estimator=args.estimator)
    with tempfile.TemporaryDirectory() as tmp:
        hand_all, _ = bench_c(sc, "double", args.reps, Path(tmp))
        t_tr, tr_all, y_tr = translated_c(sc, args.reps, Path(tmp))
        one = Path(tmp) / "one"
        bench_c(sc, "double", 1, one)  # one repetition: its check value is the final force (+ status 0)
        hand = subprocess.run([str(one / "double" / "bench")], capture_output=True, text=True, check=True)
        y_hand = float(hand.stdout.split()[2])
    py_all = bench_python(sc, args.reps)
    print(f"translator benchmark: {sc.controller} with estimator {sc.estimator}, best of {args.reps}")
    print(f"  translation of engine.controller_sample (numba checks included): {t_tr:.2f} s")
    print(f"  hand C        {hand_all:8.1f} ns/sample")
    print(f"  translated C  {tr_all:8.1f} ns/sample   (translated / hand = {tr_all / hand_all:.2f})")
    print(f"  numba loop    {py_all:8.1f} ns/sample   (numba / translated = {py_all / tr_all:.2f})")
    print(f"  final force: hand {y_hand!r}, translated {y_tr!r} ({'equal' if y_hand == y_tr else 'DIFFERENT'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
