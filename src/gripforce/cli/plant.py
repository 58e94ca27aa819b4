"""``gripforce plant``: the plant model, its transfer function and canonical form."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from gripforce import __version__
from gripforce.cli.common import _add_workpiece_flags, add_log_flags, numeric_guard, print_json, scenario_from_args
from gripforce.errors import short_repr

__all__ = ["register"]


def _lambdas(text: str) -> tuple[float, float, float]:
    from gripforce.cli.common import float_arg

    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected three comma-separated values L2,L3,L4, got {short_repr(text)}")
    return tuple(float_arg(p) for p in parts)  # type: ignore[return-value]


def _fmt_complex(z: complex) -> str:
    if abs(z.imag) < 1e-12 * max(1.0, abs(z.real)):
        return f"{z.real:.6g}"
    return f"{z.real:.6g} {'+' if z.imag >= 0 else '-'} {abs(z.imag):.6g}j"


def _cmd_plant(args: argparse.Namespace) -> int:
    from gripforce.canonical import DEFAULT_LAMBDAS, canonical_from_tf, check_lambdas
    from gripforce.plant import Plant

    # The same scenario files as every other command (a simulate --out scenario.toml works here too).
    sc = scenario_from_args(args)
    lam = check_lambdas(args.lambdas if args.lambdas is not None else DEFAULT_LAMBDAS)
    plant = Plant(gripper=sc.gripper, workpiece=sc.workpiece)
    with numeric_guard(sc):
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


def register(sub: Any) -> None:
    p = sub.add_parser("plant", help="print the plant model, transfer function and canonical form")
    _add_workpiece_flags(p)
    p.add_argument("--lambdas", type=_lambdas, metavar="L2,L3,L4", help="canonical-form poles [1/s]")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    add_log_flags(p)
    p.set_defaults(func=_cmd_plant)
