"""``gripforce simulate`` and ``gripforce reproduce``."""

from __future__ import annotations

import argparse
import math
from typing import Any

from gripforce.cli.common import (
    EXIT_STRICT,
    add_log_flags,
    add_scenario_flags,
    check_plot_path,
    log,
    print_json,
    save_figure,
    scenario_from_args,
)
from gripforce.cli.common import float_arg as _float
from gripforce.cli.grasp_flags import add_grasp_flags, apply_grasp_flags
from gripforce.cli.plant_flags import add_plant_flags
from gripforce.errors import UsageError
from gripforce.safeio import check_output_dir

__all__ = ["register", "scenario_of"]


def _protocol_changes(args: argparse.Namespace) -> dict[str, Any]:
    changes: dict[str, Any] = {}
    if args.force is not None:
        if not (math.isfinite(args.force) and args.force > 0):
            raise UsageError(f"--force must be a positive finite force [N], got {args.force!r}")
        changes["force_N"] = args.force
    for flag, key in (("reference", "reference"), ("ramp_s", "ramp_s"), ("hold_s", "hold_s"),
                      ("identification_s", "identification_s"), ("force_phase_s", "force_phase_s")):
        if getattr(args, flag) is not None:
            changes[key] = getattr(args, flag)
    if args.keep_adapting:
        changes["adapt_during_force"] = True
    return changes


def scenario_of(args: argparse.Namespace) -> Any:
    """The scenario that parsed ``gripforce simulate`` arguments describe (``--config``, then the flags)."""
    return apply_grasp_flags(args, scenario_from_args(args, **_protocol_changes(args)))[0]


def _cmd_simulate(args: argparse.Namespace) -> int:
    from gripforce.cli.plant_flags import plant_from_args
    from gripforce.cosim.batch import simulate_on

    changes = _protocol_changes(args)
    check_plot_path(args.plot)
    sc, _ = apply_grasp_flags(args, scenario_from_args(args, **changes))
    plant = plant_from_args(args)
    plant.check(sc)
    out_dir = check_output_dir(args.out, "--out") if args.out is not None else None
    res = simulate_on(plant, sc)
    if out_dir is not None:
        res.save(out_dir)
    if args.plot is not None:
        save_figure(res.plot, args.plot)
    summary = res.summary()
    summary["plant"] = plant.kind
    status = 0
    if args.strict and res.termination != "completed":
        # --strict: a run that saturated, diverged or hit the force limit is a failure for scripts
        log.warning("--strict: the run ended %r, not 'completed'", res.termination)
        status = EXIT_STRICT
    if args.json:
        print_json(summary)
        return status
    on = "" if plant.is_exact else f" on {plant.describe()}"
    print(f"gripforce simulate: {sc.controller} with estimator {sc.estimator}, k_w = {sc.workpiece.k_w:g} N/m, "
          f"b_w = {sc.workpiece.b_w:g} N*s/m, Ts = {sc.sample_period_s:g} s{on}")
    if sc.grasp is not None:
        print(f"  grasp: gap {sc.grasp.gap_m:g} m, approach at {sc.grasp.approach_speed_m_per_s:g} m/s, "
              f"L_a = {sc.gripper.L_a:g} H, i_max = {sc.gripper.i_max:g} A")
    print(f"  termination            {res.termination}")
    for key, val in {**res.metrics, **(res.grasp or {})}.items():
        print(f"  {key:22s} {val:.6g}")
    print(f"  {'overshoot_abs_pct':22s} {res.overshoot_abs_pct:.6g}   (overshoot_pct is on the step increment, "
          f"overshoot_abs_pct on the {sc.protocol.force_N:g} N level)")
    for key in ("k_w", "b_w", "m_w"):
        if res.identified[key] is not None:
            print(f"  identified {key:11s} {res.identified[key]:.6g}")
    return status


def _number(text: str) -> Any:
    try:
        return float(text)
    except ValueError:
        return text


def _cmd_reproduce(args: argparse.Namespace) -> int:
    import shutil
    import tempfile
    from pathlib import Path

    from gripforce.reproduce import reproduce

    out = check_output_dir(args.out, "--out")
    # Written into a temporary directory beside the outputs, then moved: a full disk leaves no partial file.
    with tempfile.TemporaryDirectory(prefix=".gripforce-reproduce-", dir=out) as tmp:
        paths, table = reproduce(tmp, format=args.format)
        final = []
        for p in paths:
            dest = out / Path(p).name
            shutil.move(str(p), str(dest))
            final.append(dest)
    if args.json:
        import csv

        csv_path = next(p for p in final if p.suffix == ".csv")
        with csv_path.open(newline="", encoding="utf-8") as fh:
            rows = [{k: _number(v) for k, v in row.items()} for row in csv.DictReader(fh)]
        from gripforce.sim.results import OVERSHOOT_CONVENTION

        print_json({"out": str(out), "files": [str(p) for p in final], "results": rows,
                    "overshoot_convention": OVERSHOOT_CONVENTION})
        return 0
    print(table)
    print("OS %: overshoot on the step increment (python-control step_info); OSabs %: on the 10 N level (spec)")
    print()
    for p in final:
        print(f"wrote {p}")
    return 0


def register(sub: Any) -> None:
    p = sub.add_parser("simulate", help="simulate one closed-loop experiment and report its metrics")
    add_scenario_flags(p)
    p.add_argument("--force", type=_float, metavar="N", help="reference force level [N]")
    p.add_argument("--reference", choices=("step", "ramp", "trapezoid"), help="shape of the force reference")
    p.add_argument("--ramp-s", type=_float, metavar="S", help="rise time of the ramp and trapezoid [s]")
    p.add_argument("--hold-s", type=_float, metavar="S", help="plateau of the trapezoid [s]")
    p.add_argument("--identification-s", type=_float, metavar="S",
                   help="open-loop identification phase [s] (0: grasp from t = 0)")
    p.add_argument("--force-phase-s", type=_float, metavar="S", help="closed-loop force phase [s]")
    p.add_argument("--keep-adapting", action="store_true",
                   help="keep the estimator adapting in the force phase (default: estimates frozen)")
    add_grasp_flags(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", metavar="DIR",
                   help="write trace.csv and trace.parquet (columns t_s and the signals of "
                        "gripforce.sim.engine.TRACE_SIGNALS), log.parquet (gripforce.logs), metrics.json and "
                        "scenario.toml")
    p.add_argument("--plot", metavar="FILE", help="plot force and input to this file (.png at 300 dpi, .svg, .pdf)")
    p.add_argument("--strict", action="store_true",
                   help="exit status 1 when the run did not complete (saturated, diverged, force limit)")
    add_plant_flags(p)
    add_log_flags(p)
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("reproduce", help="reproduce the paper's Figs. 3 and 4 and the controller table")
    p.add_argument("--out", metavar="DIR", default="out", help="output directory (default: ./out)")
    p.add_argument("--format", choices=("png", "svg", "pdf"), default="png",
                   help="figure file format (png: 300 dpi)")
    p.add_argument("--json", action="store_true", help="print one JSON object: the files written and the table")
    add_log_flags(p)
    p.set_defaults(func=_cmd_reproduce)
