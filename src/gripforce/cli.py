"""The ``gripforce`` command line.

Usage errors (bad flags, bad values, bad scenario files) print one clear line on stderr and exit with
status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from gripforce import __version__
from gripforce.errors import ConfigError, ParameterError

__all__ = ["main"]

EXIT_USAGE = 2


class UsageError(Exception):
    """A command-line usage error: reported on stderr, exit status 2."""


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None


def _lambdas(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected three comma-separated values L2,L3,L4, got {text!r}")
    return tuple(_float(p) for p in parts)  # type: ignore[return-value]


def _add_workpiece_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="FILE", help="TOML scenario file; flags override it")
    p.add_argument("--k-w", type=_float, metavar="K", help="workpiece stiffness k_w [N/m]")
    p.add_argument("--b-w", type=_float, metavar="B", help="workpiece damping b_w [N*s/m]")
    p.add_argument("--m-w", type=_float, metavar="M", help="workpiece mass m_w [kg]")


def _workpiece_overrides(args: argparse.Namespace) -> dict[str, float]:
    return {
        name: getattr(args, name)
        for name in ("k_w", "b_w", "m_w")
        if getattr(args, name, None) is not None
    }


def _fmt_complex(z: complex) -> str:
    if abs(z.imag) < 1e-12 * max(1.0, abs(z.real)):
        return f"{z.real:.6g}"
    return f"{z.real:.6g} {'+' if z.imag >= 0 else '-'} {abs(z.imag):.6g}j"


def _finite_json(obj: Any) -> Any:
    """Replace non-finite floats by None so that the output is strict JSON."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite_json(v) for v in obj]
    if isinstance(obj, np.generic):
        return _finite_json(obj.item())
    return obj


def print_json(obj: Any) -> None:
    print(json.dumps(_finite_json(obj), allow_nan=False))


# --------------------------------------------------------------------------------------------- plant
def _cmd_plant(args: argparse.Namespace) -> int:
    from gripforce.canonical import DEFAULT_LAMBDAS, canonical_from_tf, check_lambdas
    from gripforce.plant import Plant
    from gripforce.scenario import BASE_TABLES, load_tables, replace_checked

    tables = load_tables(args.config, BASE_TABLES) if args.config else {k: v() for k, v in BASE_TABLES.items()}
    workpiece = replace_checked(tables["workpiece"], "workpiece", _workpiece_overrides(args))
    lam = check_lambdas(args.lambdas if args.lambdas is not None else DEFAULT_LAMBDAS)
    plant = Plant(gripper=tables["gripper"], workpiece=workpiece)
    a, b = canonical_from_tf(*plant.tf, lam)
    out = plant.summary()
    out["canonical"] = {"lambda": lam.tolist(), "a": a.tolist(), "b": b.tolist()}
    if args.json:
        print_json(out)
        return 0
    g, w = plant.gripper, plant.workpiece
    num, den = plant.tf
    lines = [
        f"gripforce {__version__}: plant model",
        f"  workpiece   m_w = {w.m_w:g} kg, k_w = {w.k_w:g} N/m, b_w = {w.b_w:g} N*s/m",
        f"  gripper     M = {g.M:.6g} kg, B = {g.B:.6g} N*s/m, K_u = {g.K_u:.6g} N/V,"
        f" k_s = {g.k_s:g} N/m, b_s = {g.b_s:g} N*s/m",
        f"  G(s) num    {np.array2string(num, precision=6)}",
        f"       den    {np.array2string(den, precision=6)}",
        f"  poles       {', '.join(_fmt_complex(p) for p in plant.poles)}  [rad/s]",
        f"  zeros       {', '.join(_fmt_complex(z) for z in plant.zeros)}  [rad/s]",
        f"  DC gain     {plant.dc_gain:.6g} N/V (= K_u)",
        f"  HF gain     {plant.hf_gain:.6g} N/(V*s) (= C_p B_p = K_u b_s / M)",
        f"  canonical   lambda = {', '.join(f'{x:g}' for x in lam)} 1/s",
        f"              a = {', '.join(f'{x:.6g}' for x in a)}",
        f"              b = {', '.join(f'{x:.6g}' for x in b)}",
    ]
    print("\n".join(lines))
    return 0


# ------------------------------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gripforce",
        description="Grasp-force control of a robot gripper on unknown workpieces.",
    )
    parser.add_argument("--version", action="version", version=f"gripforce {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser("plant", help="print the plant model, transfer function and canonical form")
    _add_workpiece_flags(p)
    p.add_argument("--lambdas", type=_lambdas, metavar="L2,L3,L4", help="canonical-form poles [1/s]")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_plant)

    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (ParameterError, ConfigError, UsageError) as exc:
        print(f"gripforce {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"gripforce {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

