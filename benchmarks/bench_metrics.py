"""Cost of the high-frequency RMS metric against the force-phase length (issue #11). A benchmark, not a test.

    python benchmarks/bench_metrics.py                 # hf_rms at 1, 10, 100, 300 s; simulate --force-phase-s 100, 300
    python benchmarks/bench_metrics.py --no-exact      # skip the exact path above its threshold (300 s: ~10-60 s)
    python benchmarks/bench_metrics.py --huge 1e8      # also time and measure the memory of one n = 1e8 window
    python benchmarks/bench_metrics.py --compare-src /work/main/src   # the CLI rows again with another tree

1. ``hf_rms`` on the steady window (last 30 %) of force phases of 1, 10, 100 and 300 s at Ts = 1e-4, 50 Hz
   cutoff: the path :func:`gripforce.spectral.hf_uses_fft` picks, and for comparison the exact
   ``O(n * n_low)`` path forced. Best of a few repeats, after a warm-up; ratios to the 100 s row from the same run.
2. The crossover the threshold is set from: exact against chirp-z time at ``n_low`` around ``3 log2(n)``.
3. Peak memory of the chirp-z path, in doubles per sample (a subprocess each, VmHWM before and after).
4. End to end: ``gripforce simulate --force-phase-s T --json`` (vss-ao, physical, the reference
   identification phase), wall time and peak RSS of a subprocess per run, after a warm-up run that fills the
   numba cache.

The machine may be shared: read the ratios, which come from one run, rather than the absolute times. Delete
stale numba caches first if anything under src/ changed: ``find src -name '*.nb[ic]' -delete``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time

import numpy as np

TS = 1e-4
CUTOFF_HZ = 50.0
STEADY = 0.3


def _best(f, *args, repeat: int) -> tuple[float, float]:
    """(best wall time of ``repeat`` calls, the value returned)."""
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        v = f(*args)
        best = min(best, time.perf_counter() - t0)
    return best, v


def _window(force_phase_s: float, rng: np.random.Generator) -> np.ndarray:
    # A chattering control voltage: 5 V offset, a slow 7 Hz component and broadband switching noise.
    n_force = int(round(force_phase_s / TS))
    n = int(STEADY * n_force + 0.5)  # the steady window's length (metrics.steady_window_start)
    t = np.arange(n) * TS
    return 5.0 + 0.3 * np.sin(2.0 * np.pi * 7.0 * t) + 0.05 * np.sign(rng.standard_normal(n))


def _bins(n: int) -> tuple[int, int]:
    f = np.fft.rfftfreq(n, TS)[1:]
    n_low = int(np.count_nonzero(f <= CUTOFF_HZ))
    return n_low, f.size - n_low


def bench_windows(exact: bool) -> None:
    from gripforce.metrics import HF_CZT, HF_EXACT, _hf_rms, hf_rms
    from gripforce.spectral import hf_uses_fft

    rng = np.random.default_rng(1)
    warm = _window(1.0, rng)
    hf_rms(warm, TS, CUTOFF_HZ)
    _hf_rms(warm, TS, CUTOFF_HZ, HF_EXACT)
    _hf_rms(warm, TS, CUTOFF_HZ, HF_CZT)
    rows = []
    for T in (1.0, 10.0, 100.0, 300.0):
        x = _window(T, rng)
        n = x.size
        n_low, n_high = _bins(n)
        fft = hf_uses_fft(n, n_low, n_high)
        rep = 5 if n <= 300_000 else 3
        t_auto, v_auto = _best(hf_rms, x, TS, CUTOFF_HZ, repeat=rep)
        t_exact = v_exact = math.nan
        if exact or not fft:
            t_exact, v_exact = _best(_hf_rms, x, TS, CUTOFF_HZ, HF_EXACT, repeat=1 if n * n_low > 1e8 else rep)
        v_czt = _hf_rms(x, TS, CUTOFF_HZ, HF_CZT)
        rows.append((T, n, n_low, fft, t_auto, t_exact, abs(v_czt - v_exact) / v_auto))
    t100 = next(r[4] for r in rows if r[0] == 100.0)
    print("1. hf_rms on the steady window (Ts = 1e-4 s, 50 Hz), best of repeats")
    print(f"  {'force phase':>11s} {'n':>8s} {'n_low':>6s} {'path':>7s} {'hf_rms':>10s} {'/ 100 s':>8s} "
          f"{'ns/(n log2 n)':>13s} {'exact path':>11s} {'exact/hf_rms':>12s} {'|czt-exact|/hf':>14s}")
    for T, n, n_low, fft, ta, te, rel in rows:
        print(f"  {T:9.0f} s {n:8d} {n_low:6d} {'chirp-z' if fft else 'exact':>7s} {ta * 1e3:8.2f} ms "
              f"{ta / t100:8.3f} {ta * 1e9 / (n * math.log2(n)):13.2f} {te * 1e3:9.1f} ms {te / ta:12.1f} "
              f"{rel:14.1e}")
    r = next(r[4] for r in rows if r[0] == 300.0) / t100
    print(f"  300 s / 100 s: {r:.2f} (n ratio 3, n log2 n ratio {3 * math.log2(9e5) / math.log2(3e5):.2f})")


def bench_crossover() -> None:
    from gripforce.metrics import HF_CZT, HF_EXACT, _hf_rms
    from gripforce.spectral import HF_FFT_BINS_PER_LOG2, HF_FFT_MIN_BINS

    print("2. crossover: exact / chirp-z time against n_low (the threshold is n_low > "
          f"max({HF_FFT_MIN_BINS}, {HF_FFT_BINS_PER_LOG2:g} log2 n))")
    rng = np.random.default_rng(2)
    for n in (1024, 8192, 65536, 300_000):
        x = rng.standard_normal(n)
        thr = max(HF_FFT_MIN_BINS, HF_FFT_BINS_PER_LOG2 * math.log2(n))
        cells = []
        for n_low in (16, 32, 64, 128):
            fc = (n_low + 0.5) / (n * TS)
            rep = 3 if n * n_low < 5e7 else 1
            te = _best(_hf_rms, x, TS, fc, HF_EXACT, repeat=rep)[0]
            tc = _best(_hf_rms, x, TS, fc, HF_CZT, repeat=rep)[0]
            cells.append(f"{n_low:4d}: {te / tc:5.2f}")
        print(f"  n = {n:7d} (threshold {thr:5.1f} bins)   " + "   ".join(cells))


_MEM_CHILD = r"""
import sys, numpy as np
from gripforce.metrics import hf_rms
def hwm():
    for line in open('/proc/self/status'):
        if line.startswith('VmHWM:'):
            return int(line.split()[1]) * 1024.0
n = int(float(sys.argv[1]))
hf_rms(np.random.default_rng(0).standard_normal(5000), 1e-4, 50.0)  # compile / load the cache
x = 5.0 + np.random.default_rng(1).standard_normal(n)
before = hwm()
import time
t0 = time.perf_counter()
v = hf_rms(x, 1e-4, 50.0)
dt = time.perf_counter() - t0
print(n, (hwm() - before) / (8.0 * n), dt, v)
"""


def bench_memory(sizes: list[int]) -> None:
    print("3. peak memory of hf_rms beyond the input (chirp-z path, 50 Hz at 10 kHz), one subprocess each")
    for n in sizes:
        out = subprocess.run([sys.executable, "-c", _MEM_CHILD, str(n)], capture_output=True, text=True, check=True)
        n_, per, dt, _ = out.stdout.split()
        print(f"  n = {int(n_):11d}: {float(per):5.2f} doubles per sample, {float(dt):7.2f} s "
              f"({float(dt) * 1e9 / (n * math.log2(n)):.2f} ns per n log2 n)")


_CLI_CHILD = r"""
import sys, time
from gripforce.cli import main
t0 = time.perf_counter()
rc = main(sys.argv[1:])
dt = time.perf_counter() - t0
hwm = next(int(l.split()[1]) for l in open('/proc/self/status') if l.startswith('VmHWM:'))
print(f"@@ {rc} {dt} {hwm / 1024.0}", file=sys.stderr)
"""


def _cli(T: float, src: str | None) -> tuple[float, float, float, dict]:
    env = dict(os.environ)
    if src:
        env["PYTHONPATH"] = src
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", _CLI_CHILD, "simulate", "--force-phase-s", f"{T:g}", "--json"],
                         capture_output=True, text=True, env=env, check=True)
    wall = time.perf_counter() - t0
    tail = next(line for line in out.stderr.splitlines() if line.startswith("@@ ")).split()
    return wall, float(tail[2]), float(tail[3]), json.loads(out.stdout)


def bench_cli(src: str | None, label: str) -> None:
    print(f"4. gripforce simulate --force-phase-s T --json ({label}), one subprocess each after a warm-up")
    _cli(1.0, src)
    rows = {T: _cli(T, src) for T in (1.0, 10.0, 100.0, 300.0)}
    for T, (wall, inner, rss, res) in rows.items():
        print(f"  T = {T:5.0f} s: {wall:7.2f} s wall ({inner:7.2f} s in main), peak RSS {rss:7.0f} MiB, "
              f"u_hf_rms_V = {res['u_hf_rms_V']!r}")
    print(f"  300 s / 100 s wall: {rows[300.0][0] / rows[100.0][0]:.2f}, in main: "
          f"{rows[300.0][1] / rows[100.0][1]:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-exact", action="store_true", help="skip the forced exact path above the threshold")
    ap.add_argument("--huge", type=float, default=0.0, help="also measure one window of this many samples")
    ap.add_argument("--compare-src", default=None, help="repeat the CLI rows with this src/ on PYTHONPATH")
    args = ap.parse_args()
    import gripforce

    print(f"gripforce from {gripforce.__file__}; load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    bench_windows(not args.no_exact)
    bench_crossover()
    bench_memory([1_000_000, 10_000_000] + ([int(args.huge)] if args.huge else []))
    bench_cli(None, "this tree")
    if args.compare_src:
        bench_cli(args.compare_src, args.compare_src)
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
