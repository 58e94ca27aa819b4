"""``gripforce calibrate``: fit the gripper to recorded logs, or write the recommended excitation (issue #15)."""

from __future__ import annotations

import argparse
import math
from typing import Any

from gripforce.cli.common import add_log_flags, log, print_json
from gripforce.cli.common import float_arg as _float
from gripforce.errors import UsageError

__all__ = ["register"]


def _reference(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected K_W,B_W,M_W (three comma-separated numbers), got {text!r}")
    return tuple(_float(p) for p in parts)  # type: ignore[return-value]


def _names(text: str) -> tuple[str, ...]:
    return tuple(p.strip() for p in text.split(",") if p.strip())


def _given_gripper(args: argparse.Namespace) -> Any:
    if not args.config:
        return None
    from gripforce.simulate import load_scenario

    return load_scenario(args.config).gripper


def _cmd_excitation(args: argparse.Namespace) -> int:
    from gripforce.calibration.excitation import calibration_excitation, write_excitation

    Ts = args.ts if args.ts is not None else 1e-4
    g = _given_gripper(args)
    kw: dict[str, Any] = {"experiment": args.experiment, "gripper": g, "bit_s": args.bit}
    if args.force is not None:
        kw["force_N"] = args.force
    if args.u_max is not None:
        kw["u_max_V"] = args.u_max
    u, info = calibration_excitation(Ts, args.duration, **kw)
    path = write_excitation(args.write_excitation, u, info)
    if args.json:
        print_json({**info, "path": str(path)})
    else:
        lo, hi = info["levels_V"]
        print(f"gripforce calibrate: wrote {path}: {info['experiment']} excitation, {info['samples']} samples at "
              f"Ts = {info['sample_period_s']:g} s, levels {lo:.4g} V / {hi:.4g} V, bit {info['bit_s']:g} s")
    return 0


def _cmd_calibrate(args: argparse.Namespace) -> int:
    if args.write_excitation:
        if args.log or args.encoder_log:
            raise UsageError("--write-excitation writes an input file; it does not take --log or --encoder-log")
        return _cmd_excitation(args)
    if not args.log and not args.encoder_log:
        raise UsageError("give --log FILE (force logs) and/or --encoder-log FILE, or --write-excitation FILE")
    if args.time_tolerance is not None and not (math.isfinite(args.time_tolerance) and 0 < args.time_tolerance < 0.5):
        raise UsageError(f"--time-tolerance must be in (0, 0.5), got {args.time_tolerance!r}")
    from gripforce.calibration import calibrate, write_gripper_toml
    from gripforce.logs import TIME_TOLERANCE, read_log
    from gripforce.params import Workpiece

    tol = args.time_tolerance if args.time_tolerance is not None else TIME_TOLERANCE
    read = {"time_tolerance": tol, "u_max_V": args.u_max}
    contact = [read_log(p, **read) for p in args.log]
    free = [read_log(p, **read) for p in args.encoder_log]
    ref = None
    if args.reference_workpiece is not None:
        k_w, b_w, m_w = args.reference_workpiece
        ref = Workpiece(k_w=k_w, b_w=b_w, m_w=m_w)
    res = calibrate(contact, free_logs=free, reference=ref, gripper=_given_gripper(args), hold=args.hold,
                    inductance_H=args.inductance, u_max_V=args.u_max)
    if args.out:
        write_gripper_toml(res, args.out)
    if not res.converged:
        log.warning("not converged: %s", res.converged_reason)
    summary = res.summary()
    if args.out:
        summary["out"] = args.out
    if args.json:
        print_json(summary)
        return 0
    from gripforce.calibration.result import UNITS

    print(f"gripforce calibrate: {len(contact)} force log(s), {len(free)} encoder log(s); converged: "
          f"{res.converged} ({res.converged_reason})")
    for n, v in res.values.items():
        s = res.stderr[n]
        err = f"+- {s:.3g}  ({100 * s / v:.3g} %)" if s is not None else "(held)"
        print(f"  {n:4s} = {v:<14.8g} {UNITS[n]:6s} {err}")
    for entry in res.logs:
        w = entry["whiteness"]
        print(f"  {entry['log']}: residual RMS {entry['residual_rms']:.3g} {entry['residual_unit']}, Ljung-Box "
              f"({w['lags']} lags) p = {w['p_value']:.3g}{'' if w['white'] else '  (residuals correlated)'}")
    for a, b, rho in res.strong_correlations():
        print(f"  warning: {a} and {b} correlate at {rho:+.4f}: these logs barely separate them (docs/calibration.md)")
    if args.out:
        print(f"  wrote {args.out}")
    return 0


def register(sub: Any) -> None:
    p = sub.add_parser("calibrate", help="fit the gripper's lumped parameters to recorded logs",
                       description="Fit M, B, K_u, k_s, b_s (and L_a) to force logs on a reference workpiece and/or "
                                   "encoder logs of free-space motion (docs/calibration.md, docs/logs.md).")
    p.add_argument("--log", action="append", default=[], metavar="FILE",
                   help="force log (.csv or .parquet) of the finger squeezing a workpiece; repeatable")
    p.add_argument("--encoder-log", action="append", default=[], metavar="FILE",
                   help="encoder log (position_m) of the finger moving in free space; repeatable")
    p.add_argument("--reference-workpiece", type=_reference, metavar="K_W,B_W,M_W",
                   help="the known workpiece of the force logs [N/m, N*s/m, kg] (default: each log's metadata)")
    p.add_argument("--config", metavar="FILE", help="scenario TOML whose [gripper] is the given (nominal) gripper")
    p.add_argument("--hold", type=_names, default=(), metavar="NAMES",
                   help="lumped parameters kept at their given values, e.g. k_s,b_s")
    p.add_argument("--inductance", type=_float, metavar="L_A",
                   help="the plant has armature inductance: fit L_a starting from L_A [H]")
    p.add_argument("--u-max", type=_float, metavar="V", help="amplifier limit [V] (default: the log's, else 24)")
    p.add_argument("--time-tolerance", type=_float, metavar="REL",
                   help="allowed relative deviation of a sampling interval from Ts (default 1e-3)")
    p.add_argument("--out", metavar="FILE.toml", help="write the calibrated gripper as a scenario TOML")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    add_log_flags(p)
    g = p.add_argument_group("excitation (instead of fitting)")
    g.add_argument("--write-excitation", metavar="FILE", help="write the recommended input, one value per line")
    g.add_argument("--experiment", choices=("contact", "free"), default="contact",
                   help="contact: on the reference workpiece (default); free: in free space with the encoder")
    g.add_argument("--ts", type=_float, metavar="TS", help="your loop's sample period [s] (default 1e-4)")
    g.add_argument("--duration", type=_float, default=2.0, metavar="S", help="experiment length [s] (default 2)")
    g.add_argument("--force", type=_float, metavar="N", help="contact: the mean force [N] (default 10)")
    g.add_argument("--bit", type=_float, default=1e-3, metavar="S", help="PRBS bit length [s] (default 1e-3)")
    p.set_defaults(func=_cmd_calibrate)
