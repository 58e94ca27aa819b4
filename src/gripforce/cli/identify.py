"""``gripforce identify``: the open-loop identification experiment (issue #3)."""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from gripforce.cli.common import (
    add_log_flags,
    add_scenario_flags,
    check_plot_path,
    numeric_guard,
    print_json,
    save_figure,
    scenario_from_args,
)
from gripforce.cli.common import float_arg as _float
from gripforce.errors import UsageError, short_repr

__all__ = ["register"]


def _load_excitation(path: str) -> np.ndarray:
    import io

    from gripforce.limits import MAX_EXCITATION_BYTES
    from gripforce.safeio import read_input_file

    shown = short_repr(path)
    raw = read_input_file(path, "--excitation-file", MAX_EXCITATION_BYTES)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise UsageError(f"--excitation-file {shown}: not UTF-8 text") from None
    if not any(line.split("#", 1)[0].strip() for line in text.splitlines()):
        raise UsageError(f"--excitation-file {shown}: no values (expected one value per line)")
    try:
        data = np.loadtxt(io.StringIO(text), dtype=float, comments="#", delimiter=None, ndmin=1)
    except ValueError as exc:
        raise UsageError(f"--excitation-file {shown}: not a column of numbers: {short_repr(str(exc), 120)}") from None
    if data.ndim != 1:
        raise UsageError(f"--excitation-file {shown}: expected one value per line (one column)")
    return data


def _sample_period(args: argparse.Namespace) -> float:
    """The sample period the run will have: --ts, a --set of it, the --config file's, or the default."""
    from gripforce.cli.overrides import parse_set
    from gripforce.scenario import SimulationConfig

    if args.ts is not None:
        return SimulationConfig(sample_period_s=args.ts).sample_period_s
    for item in reversed(args.set or []):
        path, value = parse_set(item)
        if path == "simulation.sample_period_s":
            return SimulationConfig(sample_period_s=value).sample_period_s
    if args.config is not None:
        from gripforce.safeio import check_path_text
        from gripforce.simulate import load_scenario

        return load_scenario(check_path_text(args.config, "--config")).sample_period_s
    return SimulationConfig().sample_period_s


def _fmt(v: float | None, spec: str = ".6g") -> str:
    if v is None or not math.isfinite(v):
        return "n/a"
    return format(v, spec)


def _cmd_identify_log(args: argparse.Namespace, estimators: tuple[str, ...]) -> int:
    from gripforce.identify import from_log
    from gripforce.scenario import load_scenario

    name = args.estimator or "physical"
    if name not in estimators:
        raise UsageError(f"--estimator must be one of {', '.join(estimators)}, got {name!r}")
    gripper = config = None
    if args.config:
        sc = load_scenario(args.config)
        gripper = sc.model_gripper or sc.gripper
        config = sc.estimator_config if sc.estimator == name else None
    res = from_log(args.log, estimator=name, gripper=gripper, config=config, start_s=args.start_s,
                   stop_s=args.stop_s)
    s = res.summary()
    if args.json:
        print_json(s)
        return 0
    print(f"gripforce identify: estimator {name} on the log {res.source} ({s['duration_s']:g} s from "
          f"{s['window_s'][0]:g} s, Ts = {res.sample_period_s:g} s)")
    if res.diverged:
        print("  DIVERGED: the estimate became non-finite; no estimate is reported")
        return 0
    if s["k_w"] is not None:
        print(f"  identified           k_w = {_fmt(s['k_w'])} +- {_fmt(s['k_w_stderr'], '.2g')} N/m, "
              f"b_w = {_fmt(s['b_w'])} +- {_fmt(s['b_w_stderr'], '.2g')} N*s/m, "
              f"m_w = {_fmt(s['m_w'])} +- {_fmt(s['m_w_stderr'], '.2g')} kg (standard errors)")
    else:
        rec = s["recovered_from_theta"]
        print(f"  from theta-hat       k_w = {_fmt(rec['k_w'])} N/m, b_w = {_fmt(rec['b_w'])} N*s/m, "
              f"m_w = {_fmt(rec['m_w'])} kg")
    if s["workpiece_true"] is not None and s["k_w_rel_error"] is not None:
        print(f"  against the log's    k_w error {_fmt(100 * s['k_w_rel_error'], '.3g')} %, "
              f"b_w error {_fmt(100 * s['b_w_rel_error'], '.3g')} %")
    if s["pinned_at_box_edge"]:
        print(f"  warning: {', '.join(s['pinned_at_box_edge'])} pinned at the edge of the estimator's box: the "
              "estimate is not trustworthy there")
    if s["pre_contact_samples"]:
        print(f"  warning: the window starts with {s['pre_contact_samples']} samples before contact (|F| <= 0.1 N):"
              " they carry no information on the workpiece; use --start-s")
    return 0


def _cmd_identify(args: argparse.Namespace) -> int:
    from gripforce.estimators import names
    from gripforce.identify import identify

    ESTIMATORS = tuple(n for n in names() if n != "none")
    if args.log:
        return _cmd_identify_log(args, ESTIMATORS)

    check_plot_path(args.plot)
    for flag, value in (("--duration", args.duration), ("--ts", args.ts), ("--noise-std", args.noise_std)):
        if value is not None and not math.isfinite(value):
            raise UsageError(f"{flag} must be a finite number, got {value!r}")
    if args.duration <= 0:
        raise UsageError(f"--duration must be positive [s], got {args.duration!r}")
    if args.ts is not None:
        if args.ts <= 0:
            raise UsageError(f"--ts must be positive [s], got {args.ts!r}")
        if args.ts > args.duration:
            raise UsageError(f"--ts = {args.ts!r} s is larger than the duration {args.duration!r} s")
    if args.noise_std is not None and args.noise_std < 0:
        raise UsageError(f"--noise-std must be non-negative [N], got {args.noise_std!r}")
    if args.estimator is not None and args.estimator not in ESTIMATORS:
        raise UsageError(f"--estimator must be one of {', '.join(ESTIMATORS)}, got {args.estimator!r}")
    # The sample period decides the number of samples; the scenario is then built with the matching
    # identification protocol in one validated step (a default 1 s + 1 s protocol need not suit any Ts).
    Ts = _sample_period(args)
    if Ts > args.duration:
        raise UsageError(f"the sample period {Ts!r} s is larger than the duration {args.duration!r} s")
    from gripforce.limits import MAX_PROTOCOL_SAMPLES, protocol_samples

    if protocol_samples(args.duration, Ts) > MAX_PROTOCOL_SAMPLES:
        raise UsageError(f"--duration {args.duration!r} is invalid: valid range is "
                         f"(0, {MAX_PROTOCOL_SAMPLES * Ts:g}] s at Ts = {Ts:g} s "
                         f"(at most {MAX_PROTOCOL_SAMPLES:,} samples)")
    n = max(1, round(args.duration / Ts))
    sc = scenario_from_args(args, identification_s=n * Ts, force_phase_s=0.0, adapt_during_force=False)
    if sc.estimator == "none" and args.estimator is None:
        sc = sc.replace(estimator="physical")  # the command's default estimator
    excitation: Any = args.excitation
    if args.excitation_file is not None:
        excitation = _load_excitation(args.excitation_file)
    with numeric_guard(sc):
        res = identify(sc, duration_s=args.duration, excitation=excitation)
    if args.plot is not None:
        save_figure(res.plot, args.plot)
    summary = res.summary()
    if args.json:
        print_json(summary)
        return 0
    wp = sc.workpiece
    print(f"gripforce identify: estimator {res.estimator}, {res.excitation} excitation for {res.duration_s:g} s, "
          f"Ts = {res.sample_period_s:g} s, noise {sc.sensor.noise_std_N:g} N (seed {sc.sensor.seed})")
    print(f"  true workpiece       k_w = {wp.k_w:g} N/m, b_w = {wp.b_w:g} N*s/m, m_w = {wp.m_w:g} kg")
    if res.diverged:
        print("  DIVERGED: the estimate became non-finite; no estimate is reported")
        return 0
    if summary["k_w"] is not None:
        k_pct = _fmt(100 * summary["k_w_rel_error"], ".3g")
        b_pct = _fmt(100 * summary["b_w_rel_error"], ".3g")
        print(f"  identified           k_w = {_fmt(summary['k_w'])} N/m ({k_pct} %),"
              f" b_w = {_fmt(summary['b_w'])} N*s/m ({b_pct} %), m_w = {_fmt(summary['m_w'])} kg")
    else:
        rec = summary["recovered_from_theta"]
        print(f"  from theta-hat       k_w = {_fmt(rec['k_w'])} N/m, b_w = {_fmt(rec['b_w'])} N*s/m, "
              f"m_w = {_fmt(rec['m_w'])} kg")
    print(f"  a-hat                {', '.join(_fmt(v) for v in summary['a'])}")
    print(f"  a true               {', '.join(_fmt(v) for v in summary['a_true'])}")
    print(f"  b-hat                {', '.join(_fmt(v) for v in summary['b'])}")
    print(f"  b true               {', '.join(_fmt(v) for v in summary['b_true'])}")
    print(f"  theta_rel_error      {_fmt(summary['theta_rel_error'], '.3g')}  (max_i |th_i - th_true_i| / |th_true_i|)")
    print(f"  time_to_1pct_s       {_fmt(summary['time_to_1pct_s'])}")
    print(f"  converged            {summary['converged']}  ({summary['converged_criterion']})")
    print(f"  |e1| RMS             {_fmt(summary['e1_rms_first_10pct_N'], '.3g')} N (first 10 %) -> "
          f"{_fmt(summary['e1_rms_last_10pct_N'], '.3g')} N (last 10 %)")
    return 0


def register(sub: Any) -> None:
    p = sub.add_parser("identify", help="run the open-loop identification experiment and report the estimates")
    add_scenario_flags(p, controller=False)
    p.add_argument("--duration", type=_float, default=1.0, metavar="S", help="experiment length [s] (default 1)")
    p.add_argument("--excitation", choices=("multisine", "prbs"), default="multisine",
                   help="identification input: the spec's multisine (default) or a PRBS")
    p.add_argument("--excitation-file", metavar="FILE",
                   help="user-given input [V]: a text file with one value per sample (overrides --excitation)")
    p.add_argument("--log", metavar="FILE", help="identify from a recorded log (CSV with its sidecar, or Parquet; "
                   "docs/logs.md) instead of simulating")
    p.add_argument("--start-s", type=_float, metavar="S", help="with --log: the window's start [s]")
    p.add_argument("--stop-s", type=_float, metavar="S", help="with --log: the window's end [s]")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE.png", help="plot the estimates against the truth to this file")
    add_log_flags(p)
    p.set_defaults(func=_cmd_identify)
