"""The study behind docs/beyond-the-paper.md (issue #7): targets, ablations and baselines, measured by sweeps.

Every condition is run on a 6 x 6 log grid of the known box plus 200 Monte Carlo workpieces (log-uniform in the
box), with 0.01 N RMS of sensor noise, through :func:`gripforce.sweep.sweep` (the engine of ``gripforce
sweep``). Prints Markdown tables and writes the figures into ``docs/img/``.

Usage: ``python examples/beyond_study.py [--quick]``
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
from pathlib import Path

import numpy as np

from gripforce.controllers import OnlineConfig
from gripforce.estimators import PhysicalConfig
from gripforce.simulate import Protocol, Scenario, Sensor, SimulationConfig
from gripforce.sweep import sweep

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


def run(condition: str, variant: str, quick: bool, workdir: Path) -> tuple[np.ndarray, int, int]:
    protocol, ts, unc = CONDITIONS[condition]
    ctrl, ccfg, ecfg = VARIANTS[variant]
    base = Scenario(controller=ctrl, controller_config=ccfg,
                    estimator="physical" if ecfg is not None or ctrl.startswith("vss-ao") else None,
                    estimator_config=ecfg, protocol=protocol, sensor=NOISE,
                    simulation=SimulationConfig(sample_period_s=ts))
    n = 3 if quick else 6
    frames = []
    grid = sweep(base, k_w=f"100:10000:{n}", b_w=f"100:1000:{n}", seed=7, gripper_uncertainty=unc,
                 out=workdir / f"{abs(hash((condition, variant)))}-grid", progress=False)
    frames.append(grid.to_dataframe())
    mc = sweep(base, monte_carlo=20 if quick else 200, seed=8, gripper_uncertainty=unc,
               out=workdir / f"{abs(hash((condition, variant)))}-mc", progress=False)
    frames.append(mc.to_dataframe())
    import pandas as pd

    df = pd.concat(frames, ignore_index=True)
    done = df["termination"] == "completed"
    worst = np.array([df.loc[done, c].max() for c in COLS])
    return worst, int((~done).sum()), len(df)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="3 x 3 grid and 20 Monte Carlo cases")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for cond in CONDITIONS:
            tgt = TARGETS[cond]
            print(f"\n### {cond}\n")
            print("| controller | overshoot % | 2 % settling s | ripple N | u_hf RMS V | not completed |")
            print("|---|---|---|---|---|---|")
            tline = " | ".join("—" if t is None else f"≤ {t:g}" for t in tgt)
            print(f"| *target* | {tline} | 0 |")
            for var in VARIANTS:
                worst, failed, n = run(cond, var, args.quick, work)
                cells = []
                for v, t in zip(worst, tgt, strict=True):
                    mark = "" if t is None or (np.isfinite(v) and v <= t) else " ✗"
                    cells.append(f"{v:.3g}{mark}")
                print(f"| {var} | {' | '.join(cells)} | {failed}/{n} |")
        # Figure: online from t = 0 with noise, the new controller against the paper's and super-twisting.
        base = Scenario(controller="vss-ao-online", protocol=ONLINE, sensor=NOISE)
        res = sweep(base, controllers="vss-ao-online,vss-ao,sta", k_w="100:10000:12", b_w="100:1000:8", seed=7,
                    out=work / "figure", progress=False)
        for metric in ("overshoot", "ripple"):
            path = Path(f"docs/img/beyond_{metric}.png")
            res.heatmap(metric, path)
            print(f"\nwrote {path}")


if __name__ == "__main__":
    main()
