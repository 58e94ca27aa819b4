"""``gripforce sweep``: robustness sweeps over the workpiece box, chunked, resumable, in-process or on Dask.

Exit status: 0 when the sweep ran, also when a ``--max-*`` threshold fails (the summary then prints FAIL lines
and ``overall: FAIL``); 1 for a failed threshold only with ``--strict``; 2 for a usage error (bad range, bad
file, unwritable ``--out``, a ``--resume`` on a different sweep or other gripforce code, an unreachable
``--scheduler``) and for a run that cannot finish but that ``--resume`` will (``--out`` locked by another run, a
full disk, a lost Dask scheduler or every worker lost).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path
from typing import Any

from gripforce.cli.common import float_arg as _float
from gripforce.cli.common import print_json, scenario_from_args
from gripforce.cli.plant_flags import add_plant_flags, plant_from_args
from gripforce.errors import UsageError

__all__ = ["register"]

_THRESHOLDS = (
    ("max_overshoot", "overshoot_pct", "PCT", "overshoot [%%]"),
    ("max_settling", "settling_time_s", "S", "2 %% settling time [s]"),
    ("max_ripple", "ripple_N", "N", "steady ripple peak-to-peak [N]"),
    ("max_u_hf", "u_hf_rms_V", "V", "RMS of u above 50 Hz [V]"),
    ("max_sse", "steady_state_error_N", "N", "|steady-state error| [N]"),
    ("max_ident_error", "ident_err_pct", "PCT", "identification error [%%]"),
)


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None


def _box_bounds(text: str, name: str) -> tuple[float, float]:
    parts = text.split(":")
    if len(parts) != 2:
        raise UsageError(f"{name} {text!r}: with --monte-carlo give the sampling bounds START:STOP")
    from gripforce.sweep import make_range

    try:
        a, b = float(parts[0]), float(parts[1])
    except ValueError:
        raise UsageError(f"{name} {text!r}: not a number") from None
    make_range(a, b, 2, log=True, name=name)
    return a, b


def build_spec(args: argparse.Namespace) -> Any:
    """The :class:`~gripforce.sweep.SweepSpec` of the command line (``--sweep-config``, then the flags)."""
    from gripforce.params import KNOWN_BOX
    from gripforce.sweep import Axis, SweepSpec, load_sweep_config, make_range, parse_range

    kw: dict[str, Any] = load_sweep_config(args.sweep_config) if args.sweep_config else {}
    ns = argparse.Namespace(config=args.config, m_w=args.m_w, k_w=None, b_w=None, controller=None,
                            estimator=None, ts=args.ts, noise_std=args.noise_std, seed=args.seed)
    base = scenario_from_args(ns)
    plant = plant_from_args(args)
    plant.check(base)
    axes = list(kw.get("axes", ()))
    mc = args.monte_carlo if args.monte_carlo is not None else kw.get("monte_carlo", 0)
    if mc < 0:
        raise UsageError(f"--monte-carlo must be >= 0, got {mc}")
    box = kw.get("box", KNOWN_BOX)
    for flag, path in (("--k-w", "workpiece.k_w"), ("--b-w", "workpiece.b_w")):
        text = getattr(args, path.split(".")[1])
        if text is None:
            continue
        axes = [a for a in axes if a.path != path]
        if mc:
            lo, hi = _box_bounds(text, flag)
            box = dataclasses.replace(box, **{f"{path[-3:]}_min": lo, f"{path[-3:]}_max": hi})
        else:
            axes.append(Axis(path, parse_range(text, log=not args.linear, name=flag)))
    if not mc and not axes and not plant.fixed:  # a user's MJCF is one plant: no default box grid on it
        axes = [Axis("workpiece.k_w", make_range(KNOWN_BOX.k_w_min, KNOWN_BOX.k_w_max, 20, log=not args.linear)),
                Axis("workpiece.b_w", make_range(KNOWN_BOX.b_w_min, KNOWN_BOX.b_w_max, 10, log=not args.linear))]
    # k_w, b_w first: the heatmap axes, in a stable order
    axes.sort(key=lambda a: {"workpiece.k_w": 0, "workpiece.b_w": 1}.get(a.path, 2))
    controllers = kw.get("controllers", ())
    if args.controller is not None:
        controllers = tuple(c.strip() for c in args.controller.split(",") if c.strip())
        if not controllers:
            raise UsageError("--controller: empty list")
    estimator = args.estimator if args.estimator is not None else kw.get("estimator")
    seed = args.seed if args.seed is not None else kw.get("seed", 0)
    unc = args.gripper_uncertainty if args.gripper_uncertainty is not None else kw.get("gripper_uncertainty", 0.0)
    spec = SweepSpec(base=base, controllers=tuple(controllers), estimator=estimator, axes=tuple(axes),
                     monte_carlo=int(mc), box=box if mc else KNOWN_BOX, seed=int(seed),
                     gripper_uncertainty=unc, plant=None if plant.is_exact else plant)
    _warn_outside_box(spec, box if mc else KNOWN_BOX)
    return spec


def _warn_outside_box(spec: Any, box: Any) -> None:
    from gripforce.params import KNOWN_BOX

    for a in spec.axes:
        if a.path in ("workpiece.k_w", "workpiece.b_w"):
            lo, hi = (KNOWN_BOX.k_w_min, KNOWN_BOX.k_w_max) if a.path.endswith("k_w") else (
                KNOWN_BOX.b_w_min, KNOWN_BOX.b_w_max)
            out = [v for v in a.values if not lo <= v <= hi]
            if out:
                print(f"gripforce sweep: warning: {len(out)} value(s) of {a.path} lie outside the known box "
                      f"[{lo:g}, {hi:g}] (simulated anyway)", file=sys.stderr)
    if spec.monte_carlo and (box.k_w_min < KNOWN_BOX.k_w_min or box.k_w_max > KNOWN_BOX.k_w_max
                             or box.b_w_min < KNOWN_BOX.b_w_min or box.b_w_max > KNOWN_BOX.b_w_max):
        print("gripforce sweep: warning: the Monte Carlo box extends beyond the known box", file=sys.stderr)


def _cmd_sweep(args: argparse.Namespace) -> int:
    from gripforce.scenario import check_writable_dir
    from gripforce.sweep import OutputLock, format_summary, sweep

    if args.workers is not None and args.scheduler is not None:
        raise UsageError("--workers and --scheduler are exclusive")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {args.workers}")
    if args.chunk_size is not None and args.chunk_size < 1:
        raise UsageError(f"--chunk-size must be >= 1, got {args.chunk_size}")
    if args.save_traces < 0:
        raise UsageError(f"--save-traces must be >= 0, got {args.save_traces}")
    if not args.scheduler_timeout > 0:
        raise UsageError("--scheduler-timeout must be > 0")
    spec = build_spec(args)
    out = check_writable_dir(args.out)
    thresholds = {metric: getattr(args, dest) for dest, metric, _, _ in _THRESHOLDS
                  if getattr(args, dest) is not None}
    for metric, v in thresholds.items():
        if not (math.isfinite(v) and v >= 0):
            raise UsageError(f"threshold for {metric} must be a finite number >= 0, got {v!r}")
    if args.workers is not None or args.scheduler is not None:
        _no_library_tracebacks()
    progress = (not args.quiet) and sys.stderr.isatty()
    if not args.quiet:
        on = "" if spec.plant is None else f" on {spec.plant.describe()}"
        print(f"gripforce sweep: {spec.n_cases} cases ({', '.join(f'{c} {n}' for c, n in spec.block_sizes().items())})"
              f"{on} -> {out}", file=sys.stderr)
    with OutputLock(out):  # held through the heatmaps too: they are files of --out
        res = sweep(spec=spec, out=out, chunk_size=args.chunk_size, resume=args.resume, workers=args.workers,
                    scheduler=args.scheduler, scheduler_timeout_s=args.scheduler_timeout,
                    save_traces=args.save_traces, progress=progress,
                    log=lambda m: print(f"gripforce sweep: {m}", file=sys.stderr))
        figures: list[str] = []
        if not args.no_plots:
            figures = _plots(res, out, args.format, thresholds)
    summ = res.summary(thresholds)
    timing = res.manifest.get("timing", {})
    if args.json:
        print_json({"out": str(out), "n_cases": spec.n_cases, "figures": figures, "timing": timing, **summ})
    else:
        print(format_summary(summ))
        sim_s = timing.get("simulate_s") or 0.0
        ran = timing.get("cases_run", 0)
        rate = f", {ran / sim_s:.0f} cases/s" if sim_s > 0 and ran else ""
        print(f"results: {out / 'results.parquet'} ({spec.n_cases} cases; ran {ran} in {sim_s:.1f} s{rate})")
        for f in figures:
            print(f"figure: {f}")
    if args.strict and not summ["pass"]:
        return 1
    return 0


def _no_library_tracebacks() -> None:
    """Let Dask (and the libraries it logs for) log one line per record, without tracebacks: when a worker or
    the scheduler is lost, their internal errors are logged with tracebacks, while the sweep reports the loss
    itself, in one line, with exit status 2."""
    import logging

    try:
        import distributed  # noqa: F401 - its import installs the log handler to filter
    except ImportError:  # the sweep reports the missing extra
        return

    class _OneLine(logging.Filter):
        def filter(self, record: logging.LogRecord) -> bool:
            record.exc_info = None
            record.exc_text = None
            record.stack_info = None
            return True

    # asyncio reports, at exit, the gathers that a lost worker left unfinished: noise after the sweep's message
    logging.getLogger("asyncio").setLevel(logging.CRITICAL)
    f = _OneLine()
    for name in ("", "distributed", "tornado", "bokeh", "asyncio"):
        for h in logging.getLogger(name).handlers:
            h.addFilter(f)
    if logging.lastResort is not None:
        logging.lastResort.addFilter(f)


def _plots(res: Any, out: Path, fmt: str, thresholds: dict[str, float]) -> list[str]:
    try:
        from gripforce.plotting.sweep import HEATMAP_METRICS
    except ImportError as exc:
        print(f"gripforce sweep: warning: no heatmaps ({exc})", file=sys.stderr)
        return []
    df = res.to_dataframe()
    if df["workpiece.k_w"].nunique() < 2 or df["workpiece.b_w"].nunique() < 2:
        return []
    paths = []
    for metric in HEATMAP_METRICS:
        p = out / f"heatmap_{metric}.{fmt}"
        try:
            res.heatmap(metric, p, threshold=thresholds.get(metric), format=fmt)
        except OSError as exc:  # a full disk after the results: they are complete, only the figure is missing
            p.unlink(missing_ok=True)  # no truncated image left behind
            raise UsageError(f"cannot write {str(p)!r}: {exc.strerror or exc}; results.parquet is complete "
                             f"(--no-plots skips the heatmaps)") from None
        paths.append(str(p))
    return paths


def register(sub: Any) -> None:
    p = sub.add_parser(
        "sweep", help="robustness sweep over workpieces, grippers, controllers (chunked, resumable, Dask)",
        description="Simulate a grid or Monte Carlo set of scenarios, write results.parquet, manifest.json and "
                    "heatmaps into --out, and print a summary. Exit status 0 also when a --max-* threshold fails "
                    "(the summary says FAIL); use --strict for exit status 1 then. Usage errors exit with 2.",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    g = p.add_argument_group("scenario")
    g.add_argument("--config", metavar="FILE", help="TOML scenario file (the base scenario); flags override it")
    g.add_argument("--sweep-config", metavar="FILE", help="TOML sweep file: [sweep] and [sweep.grid] tables")
    g.add_argument("--k-w", metavar="START:STOP:COUNT", help="k_w grid [N/m] (log-spaced; with --monte-carlo: "
                   "the sampling bounds START:STOP)")
    g.add_argument("--b-w", metavar="START:STOP:COUNT", help="b_w grid [N*s/m] (as --k-w)")
    g.add_argument("--m-w", type=_float, metavar="M", help="workpiece mass m_w [kg]")
    g.add_argument("--linear", action="store_true", help="linear instead of log spacing for --k-w/--b-w")
    g.add_argument("--monte-carlo", type=_int, metavar="N", help="N workpieces, log-uniform over the box")
    g.add_argument("--seed", type=_int, metavar="S", help="sweep seed (noise, Monte Carlo, uncertainty)")
    g.add_argument("--gripper-uncertainty", type=_float, metavar="U",
                   help="perturb k_s, b_s, m_r, b_r, J_m, R_a, k_t of the plant by up to +-U (0.2 = 20 %%)")
    g.add_argument("--controller", metavar="LIST", help="controller(s), comma-separated: vss,vss-ao,sta,pi ...")
    g.add_argument("--estimator", metavar="NAME", help="estimator for every controller: none, paper, rls, physical")
    g.add_argument("--ts", type=_float, metavar="TS", help="sample period Ts [s]")
    g.add_argument("--noise-std", type=_float, metavar="N", help="sensor noise standard deviation [N]")
    add_plant_flags(p)
    g = p.add_argument_group("execution")
    g.add_argument("--out", required=True, metavar="DIR", help="output directory")
    g.add_argument("--resume", action="store_true",
                   help="keep the chunks already in --out that verify against the manifest, recompute the others "
                        "(same sweep and same gripforce code only)")
    g.add_argument("--chunk-size", type=_int, metavar="N", help="cases per kernel call and Parquet part (256)")
    g.add_argument("--workers", type=_int, metavar="N", help="run on a Dask LocalCluster of N processes")
    g.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on an existing Dask cluster")
    g.add_argument("--scheduler-timeout", type=_float, default=10.0, metavar="S",
                   help="seconds to reach the scheduler, and to wait for a worker when none is left (10)")
    g.add_argument("--save-traces", type=_int, default=0, metavar="K",
                   help="keep the traces of the first K cases of each controller")
    g.add_argument("--quiet", action="store_true", help="no progress bar")
    g.add_argument("--no-plots", action="store_true", help="no heatmaps")
    g.add_argument("--format", choices=("png", "svg", "pdf"), default="png",
                   help="heatmap file format (png: 300 dpi)")
    g.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    g = p.add_argument_group("thresholds (a case that did not complete fails every threshold)")
    for dest, _, mv, what in _THRESHOLDS:
        g.add_argument("--" + dest.replace("_", "-"), dest=dest, type=_float, metavar=mv, help=f"maximum {what}")
    g.add_argument("--strict", action="store_true", help="exit status 1 when a threshold fails")
    p.set_defaults(func=_cmd_sweep)
