"""The sample-rate limit (issue #4, spec §5): the largest stable Ts of each controller across b_w.

For each controller and each workpiece damping b_w (k_w = 2000 N/m), the reference protocol is run noise-free
at a ladder of sample periods; a period counts as stable when the run completes (no divergence, force limit
or sustained saturation) and ends settled: steady-state ripple below 0.5 N and |steady-state error| below
0.1 N, and every shorter period was stable too. Writes ``sampling.png`` into ``--img-dir`` (default docs/img)
and prints the table that ``docs/sampling.md`` quotes. The runs are noise-free, hence deterministic: no seeds.

Usage: ``python examples/sampling_study.py [--quick] [--img-dir DIR]``
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from gripforce import Workpiece
from gripforce.metrics import METRIC_NAMES
from gripforce.simulate import Scenario, SimulationConfig, simulate_batch

CONTROLLERS = ("vss", "vss-ao", "vss-bl", "sta", "pi", "admittance", "vss-ao-online")
# Periods that divide the 1 s phases exactly.
PERIODS = (1e-4, 1.25e-4, 1.6e-4, 2e-4, 2.5e-4, 3.125e-4, 4e-4, 5e-4, 6.25e-4, 8e-4, 1e-3, 1.25e-3, 1.6e-3, 2e-3,
           2.5e-3, 4e-3, 5e-3)
B_W = (100.0, 200.0, 400.0, 700.0, 1000.0)
SSE = METRIC_NAMES.index("steady_state_error_N")
RIP = METRIC_NAMES.index("ripple_N")


def largest_stable(controller: str, periods: tuple[float, ...] = PERIODS) -> np.ndarray:
    """Largest stable period of ``periods`` for each b_w in ``B_W`` (NaN if even the first fails)."""
    best = np.full(len(B_W), np.nan)
    for ts in periods:
        scs = [Scenario(controller=controller, workpiece=Workpiece(k_w=2000.0, b_w=b),
                        simulation=SimulationConfig(sample_period_s=ts)) for b in B_W]
        res = simulate_batch(scs)
        m = res.metrics
        ok = (res.termination == 0) & (m[:, RIP] < 0.5) & (np.abs(m[:, SSE]) < 0.1)
        for j in range(len(B_W)):
            # Stable means every shorter period was stable too.
            if ok[j] and ((np.isnan(best[j]) and ts == periods[0]) or best[j] == periods[periods.index(ts) - 1]):
                best[j] = ts
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--img-dir", type=Path, default=Path(__file__).resolve().parents[1] / "docs" / "img",
                    help="where sampling.png goes (default docs/img)")
    ap.add_argument("--quick", action="store_true", help="two controllers, the first four periods (a smoke test)")
    args = ap.parse_args()
    args.img_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    controllers, periods = (("vss", "sta"), PERIODS[:4]) if args.quick else (CONTROLLERS, PERIODS)
    table = {c: largest_stable(c, periods) for c in controllers}
    print(f"largest stable Ts [ms] of {periods[0] * 1e3:g}..{periods[-1] * 1e3:g} ms, k_w = 2000 N/m, noise-free "
          "(deterministic: one run each); columns b_w = " + ", ".join(f"{b:g}" for b in B_W))
    for c, row in table.items():
        print(f"  {c:14s} " + "  ".join("  n/a" if np.isnan(v) else f"{v * 1e3:5.2f}" for v in row))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2), constrained_layout=True)
    for i, (c, row) in enumerate(table.items()):
        ax.plot(B_W, np.asarray(row) * 1e3 * (1 + 0.015 * (i - 3)), marker="o", label=c)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("workpiece damping b_w [N·s/m]")
    ax.set_ylabel("largest stable Ts [ms]")
    ax.set_title(f"Largest stable Ts on the ladder {periods[0] * 1e3:g}–{periods[-1] * 1e3:g} ms "
                 "(k_w = 2000 N/m, noise-free, reference protocol)", fontsize=10)
    ax.axhline(0.1, color="k", ls=":", lw=0.8)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, ncol=2)
    out = args.img_dir / "sampling.png"
    fig.savefig(out, dpi=150)
    print(f"wrote {out} ({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
