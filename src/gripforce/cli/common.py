"""Flags and helpers shared by the ``gripforce`` commands."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from typing import Any

from gripforce import registry
from gripforce.errors import UsageError
from gripforce.scenario import json_safe

__all__ = ["EXIT_USAGE", "add_scenario_flags", "check_plot_path", "float_arg", "positive_float", "print_json",
           "scenario_from_args"]

EXIT_USAGE = 2


def float_arg(text: str) -> float:
    """An argparse type: a float, or a usage error naming the text."""
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None


def _add_workpiece_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="FILE", help="TOML scenario file; flags override it")
    p.add_argument("--k-w", type=float_arg, metavar="K", help="workpiece stiffness k_w [N/m]")
    p.add_argument("--b-w", type=float_arg, metavar="B", help="workpiece damping b_w [N*s/m]")
    p.add_argument("--m-w", type=float_arg, metavar="M", help="workpiece mass m_w [kg]")


def _workpiece_overrides(args: argparse.Namespace) -> dict[str, float]:
    return {
        name: getattr(args, name)
        for name in ("k_w", "b_w", "m_w")
        if getattr(args, name, None) is not None
    }


def print_json(obj: Any) -> None:
    print(json.dumps(json_safe(obj), allow_nan=False))


def controller_help() -> str:
    """The --controller help: every registered controller and what it is for, from the registry."""
    from gripforce.controllers import RECOMMENDED

    lines = [f"{n}: {registry.get('controller', n).summary}" for n in registry.names("controller")]
    return f"controller (recommended when the workpiece is unknown: {RECOMMENDED}). " + "; ".join(lines)


def estimator_help() -> str:
    return "estimator: " + "; ".join(f"{n}: {registry.get('estimator', n).summary}"
                                     for n in registry.names("estimator"))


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


def positive_float(text: str) -> float:
    v = float_arg(text)
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text!r}")
    return v


def add_scenario_flags(p: argparse.ArgumentParser, *, controller: bool = True) -> None:
    """The flags shared by every command that runs a scenario (``--config`` and flags override it)."""
    _add_workpiece_flags(p)
    if controller:
        p.add_argument("--controller", metavar="NAME", help=controller_help())
    p.add_argument("--estimator", metavar="NAME", help=estimator_help())
    p.add_argument("--ts", type=float_arg, metavar="TS", help="sample period Ts [s]")
    p.add_argument("--noise-std", type=float_arg, metavar="N", help="sensor noise standard deviation [N]")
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
        registry.get("controller", name)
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
