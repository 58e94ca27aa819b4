"""The study behind docs/beyond-the-paper.md (issue #7): targets, ablations and baselines, measured by sweeps.

Every condition is run on a 6 x 6 log grid of the known box plus 200 Monte Carlo workpieces (log-uniform in the
box), with 0.01 N RMS of sensor noise, through :func:`gripforce.sweep.sweep` (the engine of ``gripforce
sweep``), once per seed (``--seeds``, default 20): seed i runs the grid with sweep seed 7 + i (new noise) and
the Monte Carlo part with sweep seed 1008 + i (new noise, new workpieces and gripper samples). Each table cell is
the worst case over all seeds and workpieces. Prints Markdown tables and writes the figures into ``--img-dir``.

Usage: ``python examples/beyond_study.py [--seeds 20] [--quick] [--img-dir DIR] [--work DIR]``
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
from _studies import CONVENTION, check_args, parser, sweep_seeds, workdir

from gripforce.controllers import OnlineConfig
from gripforce.estimators import PhysicalConfig
from gripforce.simulate import Protocol, Scenario, Sensor, SimulationConfig

NOISE = Sensor(noise_std_N=0.01, seed=7)
ONLINE = Protocol(identification_s=0.0, force_phase_s=1.0, adapt_during_force=True)
IDENT_FIRST = Protocol()

CONDITIONS = {
    "online, Ts = 1e-4": (ONLINE, 1e-4, 0.0),
    "identification first, Ts = 1e-4": (IDENT_FIRST, 1e-4, 0.0),
    "online, Ts = 1e-3": (ONLINE, 1e-3, 0.0),
    "online, gripper +-20 %": (ONLINE, 1e-4, 0.2),
}
TARGETS = {  # issue #7: overshoot %, settling s, ripple N, u_hf V (None: no target)
    "online, Ts = 1e-4": (1.0, 0.25, 0.05, 0.2),
    "identification first, Ts = 1e-4": (0.5, 0.2, 0.03, 0.1),
    "online, Ts = 1e-3": (2.0, 0.3, 0.1, None),
    "online, gripper +-20 %": (2.0, None, None, None),
}
FULL = OnlineConfig()
NO_GATE = PhysicalConfig(confidence_from=1e12, confidence_full=1e11, consistency_ok_N=1e6, consistency_bad_N=1e7)
NO_CONSISTENCY = PhysicalConfig(consistency_ok_N=1e6, consistency_bad_N=1e7)
VARIANTS = {
    "vss-ao-online (full design)": ("vss-ao-online", FULL, None),
    "- feedforward (plain super-twisting)": ("vss-ao-online", dataclasses.replace(
        FULL, beta=0.0, k1_trusted=FULL.k1, k2_trusted=FULL.k2), None),
    "- gain hand-over (feedforward + fixed STA gains)": ("vss-ao-online", dataclasses.replace(
        FULL, k1_trusted=FULL.k1, k2_trusted=FULL.k2), None),
    "- confidence gate (estimate trusted from t = 0)": ("vss-ao-online", FULL, NO_GATE),
    "- consistency check (covariance only)": ("vss-ao-online", FULL, NO_CONSISTENCY),
    "vss-ao (paper: u_eq on the measured force)": ("vss-ao", None, None),
    "vss (no observer)": ("vss", None, None),
    "sta": ("sta", None, None),
    "pi": ("pi", None, None),
}
COLS = ("overshoot_pct", "settling_time_s", "ripple_N", "u_hf_rms_V")


def run(condition: str, variant: str, quick: bool, seeds: int, workdir: Path) -> tuple[np.ndarray, int, int]:
    """Worst value of each of ``COLS`` over the completed cases of all seeds, the count not completed, and the
    count of cases."""
    import pandas as pd

    protocol, ts, unc = CONDITIONS[condition]
    ctrl, ccfg, ecfg = VARIANTS[variant]
    base = Scenario(controller=ctrl, controller_config=ccfg,
                    estimator="physical" if ecfg is not None or ctrl.startswith("vss-ao") else None,
                    estimator_config=ecfg, protocol=protocol, sensor=NOISE,
                    simulation=SimulationConfig(sample_period_s=ts))
    n = 3 if quick else 6
    tag = f"{list(CONDITIONS).index(condition)}-{list(VARIANTS).index(variant)}"
    grid = sweep_seeds([7 + i for i in range(seeds)], workdir / f"{tag}-grid", base=base, k_w=f"100:10000:{n}",
                       b_w=f"100:1000:{n}", gripper_uncertainty=unc)
    mc = sweep_seeds([1008 + i for i in range(seeds)], workdir / f"{tag}-mc", base=base,
                     monte_carlo=20 if quick else 200, gripper_uncertainty=unc)
    df = pd.concat([grid, mc], ignore_index=True)
    done = df["termination"] == "completed"
    worst = np.array([df.loc[done, c].max() for c in COLS])
    return worst, int((~done).sum()), len(df)


def main() -> None:
    ap = parser(__doc__, "3 x 3 grid, 20 Monte Carlo cases, 1 seed, 2 conditions (a smoke test)")
    args = ap.parse_args()
    check_args(ap, args)
    seeds = 1 if args.quick else args.seeds
    n_wp = (9 + 20) if args.quick else (36 + 200)
    conditions = list(CONDITIONS)[:2] if args.quick else list(CONDITIONS)
    variants = [v for v in VARIANTS if not args.quick or v in ("vss-ao-online (full design)", "vss-ao (paper: u_eq "
                                                                "on the measured force)")]
    print(f"Convention: {CONVENTION}; the online conditions start from rest (y0 = 0), where both coincide.")
    with workdir(args.work) as work:
        for cond in conditions:
            t0 = time.perf_counter()
            tgt = TARGETS[cond]
            print(f"\n### {cond} (worst over {seeds} seeds × {n_wp} workpieces)\n")
            print("| controller | overshoot % | 2 % settling s | ripple N | u_hf RMS V | not completed |")
            print("|---|---|---|---|---|---|")
            tline = " | ".join("—" if t is None else f"≤ {t:g}" for t in tgt)
            print(f"| *target* | {tline} | 0 |")
            for var in variants:
                worst, failed, n = run(cond, var, args.quick, seeds, work)
                cells = []
                for v, t in zip(worst, tgt, strict=True):
                    mark = "" if t is None or (np.isfinite(v) and v <= t) else " ✗"
                    cells.append(f"{v:.3g}{mark}")
                print(f"| {var} | {' | '.join(cells)} | {failed}/{n} |", flush=True)
            print(f"\n({time.perf_counter() - t0:.0f} s)")
        # Figure: online from t = 0 with noise, the new controller against the paper's and super-twisting; each
        # cell is the worst of its seeds.
        import matplotlib.pyplot as plt

        from gripforce.plotting.sweep import plot_heatmap

        base = Scenario(controller="vss-ao-online", protocol=ONLINE, sensor=NOISE)
        kw, bw = ("100:10000:4", "100:1000:3") if args.quick else ("100:10000:12", "100:1000:8")
        df = sweep_seeds([7 + i for i in range(seeds)], work / "figure", base=base,
                         controllers="vss-ao-online,vss-ao,sta", k_w=kw, b_w=bw)
        shape = "4 x 3" if args.quick else "12 x 8"
        what = (f"online from t = 0 (no identification phase), sensor noise σ = 0.01 N, Ts = 0.1 ms; {shape} grid, "
                f"each cell the worst of {seeds} seeds")
        for metric, col, head, thr in (("overshoot", "overshoot_pct", "overshoot (step_info) [%]", 1.0),
                                       ("ripple", "ripple_N", "steady-state ripple [N]", 0.05)):
            path = args.img_dir / f"beyond_{metric}.png"
            plt.close(plot_heatmap(df, col, path, title=head, condition=what, threshold=thr))
            print(f"wrote {path}")


if __name__ == "__main__":
    main()
