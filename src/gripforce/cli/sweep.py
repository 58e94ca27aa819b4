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

from gripforce.cli.common import add_log_flags, log, print_json, save_figure, scenario_from_args
from gripforce.cli.common import float_arg as _float
from gripforce.errors import ConfigError, UsageError, short_repr
from gripforce.limits import (
    MAX_CASES,
    MAX_CHUNK_SIZE,
    MAX_SCHEDULER_TIMEOUT_S,
    MAX_TRACE_SAMPLES,
    MAX_WORKERS,
    check_count,
)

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
        raise argparse.ArgumentTypeError(f"not an integer: {short_repr(text)}") from None


def _check_range_text(text: str, flag: str) -> None:
    """A START:STOP:COUNT whose COUNT is not an integer in [1, MAX_CASES] is refused before any allocation."""
    parts = str(text).split(":")
    if len(parts) != 3:
        return  # a single value or START:STOP: parse_range reports the format
    try:
        count = float(parts[2])
    except ValueError:
        return
    if not (math.isfinite(count) and count == int(count) and 1 <= count <= MAX_CASES):
        raise UsageError(f"{flag} {short_repr(text)}: COUNT = {short_repr(parts[2].strip())} is invalid: valid "
                         f"range is an integer in [1, {MAX_CASES:,}]")


def check_sweep_file(path: str) -> None:
    """Bounds that the sweep file reader does not check yet: grid counts and Monte Carlo size (before any
    allocation; the reader itself validates the rest)."""
    from collections.abc import Mapping

    from gripforce.scenario import read_toml

    raw = read_toml(path, "sweep file")
    sw = raw.get("sweep")
    if not isinstance(sw, Mapping):
        return
    where = f"{short_repr(path)}: [sweep]"
    for key, lo in (("monte_carlo", 0), ("seed", 0)):
        v = sw.get(key)
        if isinstance(v, int) and not isinstance(v, bool):
            check_count(f"{where} {key}", v, lo, MAX_CASES if key == "monte_carlo" else 2**63 - 1)
    grid = sw.get("grid")
    if not isinstance(grid, Mapping):
        return
    for axis, spec in grid.items():
        name = f"{where} grid {short_repr(axis)}"
        if isinstance(spec, Mapping):
            c = spec.get("count")
            if isinstance(c, int) and not isinstance(c, bool):
                check_count(f"{name} count", c, 1, MAX_CASES)
            values = [spec.get("start"), spec.get("stop")]
        elif isinstance(spec, list):
            if len(spec) > MAX_CASES:
                raise ConfigError(f"{name}: {len(spec):,} values; at most {MAX_CASES:,}")
            values = spec
        else:
            continue
        for v in values:  # an integer beyond double range (a 400-digit TOML integer) cannot become a float
            if isinstance(v, int) and not isinstance(v, bool) and abs(v) > 2**1023:
                raise ConfigError(f"{name}: {short_repr(v)} is beyond double precision")


def _check_scheduler(address: str) -> None:
    """``tcp://HOST:PORT`` (or tls://, ucx://) with a port in [1, 65535]: checked before Dask parses it."""
    import re

    m = re.fullmatch(r"(tcp|tls|ucx)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})", address)
    if not m or not 1 <= int(m.group(3)) <= 65535:
        raise UsageError(f"--scheduler {short_repr(address)} is invalid: expected tcp://HOST:PORT (or tls://, "
                         "ucx://) with a port in [1, 65535]")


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
    """The :class:`~gripforce.sweep.SweepSpec` of the command line (``--sweep-config``, then the flags).

    Every size is checked against :mod:`gripforce.limits` before anything is allocated.
    """
    from gripforce.params import KNOWN_BOX
    from gripforce.safeio import check_path_text
    from gripforce.sweep import Axis, SweepSpec, load_sweep_config, make_range, parse_range

    kw: dict[str, Any] = {}
    if args.sweep_config is not None:
        path = check_path_text(args.sweep_config, "--sweep-config")
        check_sweep_file(path)
        kw = load_sweep_config(path)
    ns = argparse.Namespace(config=args.config, m_w=args.m_w, k_w=None, b_w=None, controller=None,
                            estimator=None, ts=args.ts, noise_std=args.noise_std, seed=None, set=args.set)
    base = scenario_from_args(ns)
    axes = list(kw.get("axes", ()))
    mc = args.monte_carlo if args.monte_carlo is not None else kw.get("monte_carlo", 0)
    mc = check_count("--monte-carlo", mc, 0, MAX_CASES)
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
            _check_range_text(text, flag)
            axes.append(Axis(path, parse_range(text, log=not args.linear, name=flag)))
    if not mc and not axes:
        axes = [Axis("workpiece.k_w", make_range(KNOWN_BOX.k_w_min, KNOWN_BOX.k_w_max, 20, log=not args.linear)),
                Axis("workpiece.b_w", make_range(KNOWN_BOX.b_w_min, KNOWN_BOX.b_w_max, 10, log=not args.linear))]
    # k_w, b_w first: the heatmap axes, in a stable order
    axes.sort(key=lambda a: {"workpiece.k_w": 0, "workpiece.b_w": 1}.get(a.path, 2))
    controllers = kw.get("controllers", ())
    if args.controller is not None:
        controllers = tuple(c.strip() for c in args.controller.split(",") if c.strip())
        if not controllers:
            raise UsageError("--controller: empty list")
    n_upper = max(1, mc) * max(1, len(controllers)) * math.prod(len(a.values) for a in axes)
    if n_upper > MAX_CASES:  # an upper bound (controller-specific axes apply to one controller only)
        spec_text = " x ".join([*(f"{len(a.values)} {a.path}" for a in axes), f"{max(1, mc)} Monte Carlo",
                                f"{max(1, len(controllers))} controller(s)"])
        raise UsageError(f"the sweep has up to {n_upper:,} cases ({spec_text}); at most {MAX_CASES:,} are accepted")
    estimator = args.estimator if args.estimator is not None else kw.get("estimator")
    seed = args.seed if args.seed is not None else kw.get("seed", 0)
    unc = args.gripper_uncertainty if args.gripper_uncertainty is not None else kw.get("gripper_uncertainty", 0.0)
    spec = SweepSpec(base=base, controllers=tuple(controllers), estimator=estimator, axes=tuple(axes),
                     monte_carlo=mc, box=box if mc else KNOWN_BOX, seed=check_count("--seed", seed, 0, 2**63 - 1),
                     gripper_uncertainty=unc)
    _check_perturbed_gripper(spec)
    _warn_outside_box(spec, box if mc else KNOWN_BOX)
    return spec


def _check_perturbed_gripper(spec: Any) -> None:
    """Every gripper the uncertainty can draw lies in the gripper's domains (else a case would fail mid-sweep)."""
    u = spec.gripper_uncertainty
    if not u:
        return
    from gripforce.params import Gripper, check_value

    meta = {f.name: f.metadata for f in dataclasses.fields(Gripper)}
    for name in ("k_s", "b_s", "m_r", "b_r", "J_m", "R_a", "k_t"):  # the fields the sweep perturbs
        v = getattr(spec.base.gripper, name)
        for factor in (1.0 - u, 1.0 + u):
            check_value(f"gripper.{name} x (1 +- --gripper-uncertainty {u:g})", v * factor, meta[name])


def _warn_outside_box(spec: Any, box: Any) -> None:
    from gripforce.params import KNOWN_BOX

    for a in spec.axes:
        if a.path in ("workpiece.k_w", "workpiece.b_w"):
            lo, hi = (KNOWN_BOX.k_w_min, KNOWN_BOX.k_w_max) if a.path.endswith("k_w") else (
                KNOWN_BOX.b_w_min, KNOWN_BOX.b_w_max)
            out = [v for v in a.values if not lo <= v <= hi]
            if out:
                log.warning("%d value(s) of %s lie outside the known box [%g, %g] (simulated anyway)",
                            len(out), a.path, lo, hi)
    if spec.monte_carlo and (box.k_w_min < KNOWN_BOX.k_w_min or box.k_w_max > KNOWN_BOX.k_w_max
                             or box.b_w_min < KNOWN_BOX.b_w_min or box.b_w_max > KNOWN_BOX.b_w_max):
        log.warning("the Monte Carlo box extends beyond the known box")


def _check_execution(args: argparse.Namespace) -> None:
    if args.workers is not None and args.scheduler is not None:
        raise UsageError("--workers and --scheduler are exclusive")
    if args.workers is not None:
        check_count("--workers", args.workers, 1, MAX_WORKERS)
    if args.chunk_size is not None:
        check_count("--chunk-size", args.chunk_size, 1, MAX_CHUNK_SIZE)
    if args.save_traces is not None:
        check_count("--save-traces", args.save_traces, 0, MAX_CASES)
    if args.scheduler is not None:
        _check_scheduler(args.scheduler)
    t = args.scheduler_timeout
    if not (math.isfinite(t) and 0 < t <= MAX_SCHEDULER_TIMEOUT_S):
        raise UsageError(f"--scheduler-timeout {t!r} is invalid: valid range is (0, {MAX_SCHEDULER_TIMEOUT_S:g}] s")


def _save_traces(args: argparse.Namespace, spec: Any, out: Path) -> int:
    """``--save-traces K``, checked against the memory bound and, on ``--resume``, against the sweep on disk."""
    import json

    from gripforce.limits import protocol_samples

    k = args.save_traces
    old = None
    manifest = out / "manifest.json"
    if args.resume and manifest.is_file():
        try:
            old = json.loads(manifest.read_text(encoding="utf-8")).get("save_traces")
        except (OSError, ValueError, AttributeError):
            old = None  # the sweep reports an unreadable manifest itself
    if isinstance(old, int) and not isinstance(old, bool):
        if k is not None and k != old:
            # The chunks already done kept (or not) their traces: another K cannot be honoured for them.
            raise UsageError(f"--save-traces {k} with --resume: the sweep in --out was started with --save-traces "
                             f"{old}; give --save-traces {old} or leave it out")
        k = old
    k = 0 if k is None else k
    p = spec.base.protocol
    n = protocol_samples(p.identification_s + p.force_phase_s, spec.base.sample_period_s)
    per_chunk = min(k, args.chunk_size or 256)
    if per_chunk * n > MAX_TRACE_SAMPLES:
        raise UsageError(f"--save-traces {k} is invalid: a chunk would hold {per_chunk} traces of {n:,.0f} samples; "
                         f"at most {MAX_TRACE_SAMPLES:,} samples of traces per chunk (lower --save-traces or "
                         "--chunk-size)")
    return k


def _cmd_sweep(args: argparse.Namespace) -> int:
    from gripforce.safeio import check_output_dir, check_path_text
    from gripforce.sweep import OutputLock, format_summary, sweep

    check_path_text(args.out, "--out")
    _check_execution(args)
    thresholds = {metric: getattr(args, dest) for dest, metric, _, _ in _THRESHOLDS
                  if getattr(args, dest) is not None}
    for metric, v in thresholds.items():
        if not (math.isfinite(v) and v >= 0):
            raise UsageError(f"threshold for {metric} must be a finite number >= 0, got {v!r}")
    spec = build_spec(args)
    out = check_output_dir(args.out, "--out")
    if args.workers is not None or args.scheduler is not None:
        _no_library_tracebacks()
    progress = (not args.quiet) and sys.stderr.isatty()
    log.info("%d cases (%s) -> %s", spec.n_cases, ", ".join(f"{c} {n}" for c, n in spec.block_sizes().items()), out)
    with OutputLock(out):  # held through the heatmaps too: they are files of --out
        save_traces = _save_traces(args, spec, out)
        res = sweep(spec=spec, out=out, chunk_size=args.chunk_size, resume=args.resume, workers=args.workers,
                    scheduler=args.scheduler, scheduler_timeout_s=args.scheduler_timeout, save_traces=save_traces,
                    progress=progress, log=log.info)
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
        log.warning("no heatmaps (%s)", exc)
        return []
    df = res.to_dataframe()
    if df["workpiece.k_w"].nunique() < 2 or df["workpiece.b_w"].nunique() < 2:
        return []
    paths = []
    for metric in HEATMAP_METRICS:
        p = out / f"heatmap_{metric}.{fmt}"
        try:
            save_figure(lambda tmp, metric=metric: res.heatmap(metric, tmp, threshold=thresholds.get(metric),
                                                               format=fmt), str(p), "heatmap")
        except ConfigError as exc:  # a full disk after the results: they are complete, only the figure is missing
            raise UsageError(f"{exc}; results.parquet is complete (--no-plots skips the heatmaps)") from None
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
    g.add_argument("--set", dest="set", action="append", metavar="PATH=VALUE",
                   help="override one field of the base scenario, validated like the TOML file (repeatable), "
                        "e.g. --set sensor.noise_std_N=0.01")
    g.add_argument("--sweep-config", metavar="FILE", help="TOML sweep file: [sweep] and [sweep.grid] tables")
    g.add_argument("--k-w", metavar="START:STOP:COUNT", help="k_w grid [N/m] (log-spaced; with --monte-carlo: "
                   "the sampling bounds START:STOP)")
    g.add_argument("--b-w", metavar="START:STOP:COUNT", help="b_w grid [N*s/m] (as --k-w)")
    g.add_argument("--m-w", type=_float, metavar="M", help="workpiece mass m_w [kg]")
    g.add_argument("--linear", action="store_true", help="linear instead of log spacing for --k-w/--b-w")
    g.add_argument("--monte-carlo", type=_int, metavar="N",
                   help=f"N workpieces, log-uniform over the box (at most {MAX_CASES:,} cases in all)")
    g.add_argument("--seed", type=_int, metavar="S", help="sweep seed (noise, Monte Carlo, uncertainty)")
    g.add_argument("--gripper-uncertainty", type=_float, metavar="U",
                   help="perturb k_s, b_s, m_r, b_r, J_m, R_a, k_t of the plant by up to +-U (0.2 = 20 %%)")
    g.add_argument("--controller", metavar="LIST", help="controller(s), comma-separated: vss,vss-ao,sta,pi ...")
    g.add_argument("--estimator", metavar="NAME", help="estimator for every controller: none, paper, rls, physical")
    g.add_argument("--ts", type=_float, metavar="TS", help="sample period Ts [s]")
    g.add_argument("--noise-std", type=_float, metavar="N", help="sensor noise standard deviation [N]")
    g = p.add_argument_group("execution")
    g.add_argument("--out", required=True, metavar="DIR", help="output directory")
    g.add_argument("--resume", action="store_true",
                   help="keep the chunks already in --out that verify against the manifest, recompute the others "
                        "(same sweep and same gripforce code only)")
    g.add_argument("--chunk-size", type=_int, metavar="N",
                   help=f"cases per kernel call and Parquet part (256; at most {MAX_CHUNK_SIZE:,})")
    g.add_argument("--workers", type=_int, metavar="N",
                   help=f"run on a Dask LocalCluster of N processes (at most {MAX_WORKERS})")
    g.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on an existing Dask cluster")
    g.add_argument("--scheduler-timeout", type=_float, default=10.0, metavar="S",
                   help=f"seconds to reach the scheduler, and to wait for a worker when none is left (10; at most "
                        f"{MAX_SCHEDULER_TIMEOUT_S:g})")
    g.add_argument("--save-traces", type=_int, metavar="K",
                   help="keep the traces of the first K cases of each controller (default 0; with --resume, the "
                        "value the sweep was started with)")
    g.add_argument("--no-plots", action="store_true", help="no heatmaps")
    g.add_argument("--format", choices=("png", "svg", "pdf"), default="png",
                   help="heatmap file format (png: 300 dpi)")
    g.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    g = p.add_argument_group("thresholds (a case that did not complete fails every threshold)")
    for dest, _, mv, what in _THRESHOLDS:
        g.add_argument("--" + dest.replace("_", "-"), dest=dest, type=_float, metavar=mv, help=f"maximum {what}")
    g.add_argument("--strict", action="store_true", help="exit status 1 when a threshold fails")
    add_log_flags(p)
    p.set_defaults(func=_cmd_sweep)
