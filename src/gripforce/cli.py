"""The ``gripforce`` command line.

Usage errors (bad flags, bad values, bad scenario files) print one clear line on stderr and exit with
status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
import math
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from gripforce import __version__
from gripforce.errors import ConfigError, ParameterError, UsageError
from gripforce.scenario import json_safe

__all__ = ["main"]

EXIT_USAGE = 2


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


def print_json(obj: Any) -> None:
    print(json.dumps(json_safe(obj), allow_nan=False))


# --------------------------------------------------------------------------------------------- plant
def _cmd_plant(args: argparse.Namespace) -> int:
    from gripforce.canonical import DEFAULT_LAMBDAS, canonical_from_tf, check_lambdas
    from gripforce.plant import Plant

    # The same scenario files as every other command (a simulate --out scenario.toml works here too).
    sc = scenario_from_args(args)
    lam = check_lambdas(args.lambdas if args.lambdas is not None else DEFAULT_LAMBDAS)
    plant = Plant(gripper=sc.gripper, workpiece=sc.workpiece)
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


def check_plot_path(path: str | None) -> None:
    """Fail before a long run if ``--plot`` cannot be written: missing directory or unknown image format."""
    if path is None:
        return
    from pathlib import Path

    p = Path(path)
    if not p.parent.is_dir():
        raise UsageError(f"--plot {path!r}: directory {str(p.parent)!r} does not exist")
    formats = {".png", ".pdf", ".svg", ".jpg", ".jpeg", ".eps", ".ps", ".tif", ".tiff", ".webp"}
    if p.suffix.lower() not in formats:
        raise UsageError(f"--plot {path!r}: unknown image format; use one of {', '.join(sorted(formats))}")


# ------------------------------------------------------------------------------------------ scenario
def positive_float(text: str) -> float:
    v = _float(text)
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text!r}")
    return v


def add_scenario_flags(p: argparse.ArgumentParser, *, controller: bool = True) -> None:
    """The flags shared by every command that runs a scenario (``--config`` and flags override it)."""
    _add_workpiece_flags(p)
    if controller:
        p.add_argument("--controller", metavar="NAME", help="controller: vss, vss-ao, vss-bl, sta, pi, admittance")
    p.add_argument("--estimator", metavar="NAME", help="estimator: none, paper, rls, physical")
    p.add_argument("--ts", type=_float, metavar="TS", help="sample period Ts [s]")
    p.add_argument("--noise-std", type=_float, metavar="N", help="sensor noise standard deviation [N]")
    p.add_argument("--seed", type=int, metavar="SEED", help="noise seed")


def scenario_from_args(args: argparse.Namespace, **protocol_changes: Any) -> Any:
    """Build a :class:`gripforce.simulate.Scenario` from ``--config`` and the flags of :func:`add_scenario_flags`."""
    from gripforce.simulate import Scenario, load_scenario

    base = Scenario()
    if getattr(args, "config", None):
        base = load_scenario(args.config)
    ch: dict[str, Any] = {}
    wp = _workpiece_overrides(args)
    if wp:
        ch["workpiece"] = dataclasses.replace(base.workpiece, **wp)
    name = getattr(args, "controller", None)
    if name is not None:
        from gripforce.controllers import check_name

        check_name(name)
        if name != base.controller:
            ch["controller"] = name
            ch["controller_config"] = None
            if getattr(args, "estimator", None) is None:
                ch["estimator"] = None
    est = getattr(args, "estimator", None)
    if est is not None and est != base.estimator:
        ch["estimator"] = est
        ch["estimator_config"] = None
    if getattr(args, "ts", None) is not None:
        ch["simulation"] = dataclasses.replace(base.simulation, sample_period_s=args.ts)
    sensor = {}
    if getattr(args, "noise_std", None) is not None:
        sensor["noise_std_N"] = args.noise_std
    if getattr(args, "seed", None) is not None:
        sensor["seed"] = args.seed
    if sensor:
        ch["sensor"] = dataclasses.replace(base.sensor, **sensor)
    if protocol_changes:
        ch["protocol"] = dataclasses.replace(base.protocol, **protocol_changes)
    return dataclasses.replace(base, **ch) if ch else base


# ------------------------------------------------------------------------------------------- parser
# Each further command lives in its own module with a ``register(subparsers)`` function.
_COMMAND_MODULES: tuple[str, ...] = ("gripforce.cli_simulate", "gripforce.cli_sweep", "gripforce.cli_identify", "gripforce.cli_codegen", "gripforce.cli_calibrate")  # noqa: E501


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

    for mod in _COMMAND_MODULES:
        importlib.import_module(mod).register(sub)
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
    except ModuleNotFoundError as exc:
        # The core needs numpy, scipy and numba; plotting, Parquet, Dask and python-control are extras.
        print(f"gripforce {args.command}: error: this needs the optional package {exc.name!r}; "
              "install it with: pip install 'gripforce[all]'", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"gripforce {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

