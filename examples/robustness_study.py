"""The sweeps behind docs/robustness.md: every controller over the workpiece box, four conditions, worst over seeds.

The conditions are those of the page: the nominal gripper noise-free on a 12 x 8 log grid (deterministic: one
run), the same grid with 0.01 N RMS sensor noise, 200 Monte Carlo cases with ±20 % gripper uncertainty, and the
same with 0.01 N noise. Each noisy or random condition is repeated with ``--seeds`` sweep seeds (1..N); a seed
gives every case its own noise stream and, for the Monte Carlo conditions, new workpieces and gripper samples.
Prints the page's tables (p50 / p95 / max over all cases of all seeds) and writes the overshoot heatmaps, each
cell the worst over the seeds, into ``--img-dir``.

Usage: ``python examples/robustness_study.py [--seeds 20] [--quick] [--img-dir DIR] [--work DIR]``
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
from _studies import CONVENTION, add_abs_overshoot, check_args, fmt, parser, sweep_seeds, workdir

from gripforce.simulate import Scenario, Sensor

CONTROLLERS = "vss,vss-ao,vss-bl,sta,pi,admittance,vss-ao-online"
THRESHOLDS = {"overshoot_pct": 1.0, "settling_time_s": 0.5, "ripple_N": 0.05, "u_hf_rms_V": 0.5}
NOISE = Sensor(noise_std_N=0.01)
# name: (sensor, grid (True) or Monte Carlo (False), gripper uncertainty, noisy or random: needs seeds)
CONDITIONS = {
    "nominal": (Sensor(), True, 0.0, False),
    "noise": (NOISE, True, 0.0, True),
    "uncert": (Sensor(), False, 0.2, True),
    "uncert_noise": (NOISE, False, 0.2, True),
}
TITLES = {
    "nominal": "nominal gripper, noise-free",
    "noise": "nominal gripper, 0.01 N RMS sensor noise",
    "uncert": "±20 % gripper uncertainty, noise-free",
    "uncert_noise": "±20 % gripper uncertainty, 0.01 N RMS sensor noise",
}
HEADER = ("| controller | completed | overshoot p50 / p95 / max [%] | settling max [s] | ripple p50 / max [N] "
          "| u_hf p50 / max [V] | max abs(sse) [N] | ident err max [%] |")


def run(name: str, quick: bool, seeds: int, work: Path) -> tuple[Any, str, Scenario]:
    sensor, grid, unc, seeded = CONDITIONS[name]
    base = Scenario(sensor=sensor)
    n_seeds = seeds if seeded else 1
    kw: dict[str, Any] = {"controllers": CONTROLLERS, "gripper_uncertainty": unc}
    if grid:
        kw.update(k_w="100:10000:3" if quick else "100:10000:12", b_w="100:1000:2" if quick else "100:1000:8")
        size = "3 x 2 grid" if quick else "12 x 8 grid"
        n_wp = 6 if quick else 96
    else:
        n_wp = 10 if quick else 200
        kw.update(monte_carlo=n_wp)
        size = f"{n_wp} Monte Carlo cases"
    df = sweep_seeds(range(1, n_seeds + 1), work / name, base=base, **kw)
    what = (f"{size}, noise-free, deterministic: one run" if not seeded else
            f"worst over {n_seeds} seeds × {n_wp} workpieces" + (" (redrawn per seed)" if not grid else ""))
    return df, what, base


def _pair(done: Any, col: str) -> str:
    """``p50 / max`` of a column over the completed cases."""
    if len(done) == 0:
        return "nan / nan"
    v = done[col].to_numpy(float)
    return f"{fmt(np.nanpercentile(v, 50))} / {fmt(np.nanmax(v))}"


def table(df: Any, with_abs: bool) -> list[str]:
    lines = [HEADER + (" OS abs p50 / max [%] |" if with_abs else "")]
    lines.append("|---" * (9 if with_abs else 8) + "|")
    for c in CONTROLLERS.split(","):
        d = df[df["controller"] == c]
        done = d[d["termination"] == "completed"]
        n, nd = len(d), len(done)
        stops = d.loc[d["termination"] != "completed", "termination"].value_counts()
        comp = f"{nd}/{n}" + (" (" + ", ".join(f"{k} {v}" for k, v in stops.items()) + ")" if len(stops) else "")
        os_ = done["overshoot_pct"].to_numpy(float)
        st = done["settling_time_s"].to_numpy(float)
        never = int(np.isnan(st).sum())
        st_max = "nan" if nd == 0 else (fmt(np.nanmax(st)) if never < nd else "never")
        st_cell = st_max + (f" ({never} never)" if never else "")
        est = str(d["estimator"].iloc[0])
        ident = done["ident_err_pct"].to_numpy(float)
        ident_cell = "n/a" if est == "none" or nd == 0 else fmt(np.nanmax(ident))

        cells = [f"{c} ({est})", comp,
                 " / ".join("nan" if nd == 0 else fmt(np.percentile(os_, p)) for p in (50, 95, 100)),
                 st_cell, _pair(done, "ripple_N"), _pair(done, "u_hf_rms_V"),
                 "nan" if nd == 0 else fmt(np.nanmax(np.abs(done["steady_state_error_N"].to_numpy(float)))), ident_cell]
        if with_abs:
            cells.append(_pair(done, "overshoot_abs_pct"))
        lines.append("| " + " | ".join(cells) + " |")
    return lines


FIGURES = {  # file suffix: (column, first title line)
    "overshoot": ("overshoot_pct", "overshoot (step_info, on the step increment) [%]"),
    "settling": ("settling_time_s", "2 % settling time [s]"),
    "u_hf": ("u_hf_rms_V", "RMS of u above 50 Hz [V]"),
    "ident": ("ident_err_pct", "identification error max(|k̂_w/k_w - 1|, |b̂_w/b_w - 1|) [%]"),
}


def figures(df: Any, name: str, what: str, img_dir: Path, dpi: float) -> list[Path]:
    """The four heatmaps of a condition; a grid cell shows the worst of its cases over the seeds."""
    import matplotlib.pyplot as plt

    from gripforce.plotting.sweep import plot_heatmap

    paths = []
    for suffix, (col, head) in FIGURES.items():
        path = img_dir / f"robustness_{name}_{suffix}.png"
        fig = plot_heatmap(df, col, path, threshold=THRESHOLDS.get(col), title=f"{head}, {TITLES[name]}",
                           condition=what, dpi=dpi)
        plt.close(fig)
        paths.append(path)
    return paths


def main() -> None:
    ap = parser(__doc__, "a 3 x 2 grid, 10 Monte Carlo cases and 2 seeds (a smoke test, < 60 s warm)")
    ap.add_argument("--only", default=",".join(CONDITIONS), help=f"conditions to run (default all: "
                    f"{','.join(CONDITIONS)})")
    args = ap.parse_args()
    check_args(ap, args)
    only = args.only.split(",")
    if any(c not in CONDITIONS for c in only):
        ap.error(f"--only takes conditions among {', '.join(CONDITIONS)}, got {args.only!r}")
    seeds = 2 if args.quick else args.seeds
    print(f"Convention: {CONVENTION}.")
    with workdir(args.work) as work:
        for name in only:
            t0 = time.perf_counter()
            df, what, base = run(name, args.quick, seeds, work)
            with_abs = not CONDITIONS[name][2]  # the spec compares the nominal gripper, with and without noise
            if with_abs:
                df = add_abs_overshoot(df, base)
            print(f"\n### {TITLES[name]} ({what}; {len(df)} cases, {time.perf_counter() - t0:.0f} s)\n")
            print("\n".join(table(df, with_abs)))
            # The smoke test draws at low resolution: the figures' content is the same, rendering is most of its time.
            for path in figures(df, name, what, args.img_dir, 60.0 if args.quick else 300.0):
                print(f"wrote {path}")


if __name__ == "__main__":
    main()
