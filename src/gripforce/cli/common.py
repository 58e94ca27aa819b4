"""Flags and helpers shared by the ``gripforce`` commands."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import logging
import math
import sys
from collections.abc import Iterator
from typing import Any

from gripforce import registry
from gripforce.errors import UsageError, short_repr
from gripforce.scenario import json_safe

__all__ = ["EXIT_STRICT", "EXIT_USAGE", "IMAGE_FORMATS", "add_log_flags", "add_scenario_flags", "check_plot_path",
           "float_arg", "log", "numeric_guard", "positive_float", "print_json", "scenario_from_args"]

EXIT_USAGE = 2
EXIT_STRICT = 1  # --strict: the run ended saturated, diverged or at the force limit (or a threshold failed)
IMAGE_FORMATS = (".eps", ".jpeg", ".jpg", ".pdf", ".png", ".ps", ".svg", ".tif", ".tiff", ".webp")

log = logging.getLogger("gripforce.cli")


def float_arg(text: str) -> float:
    """An argparse type: a float, or a usage error naming the text."""
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {short_repr(text)}") from None


def add_log_flags(p: argparse.ArgumentParser) -> None:
    """``-v`` / ``-q``: the level of the ``gripforce`` logger (INFO by default; -q WARNING, -qq ERROR; -v DEBUG)."""
    p.add_argument("-v", "--verbose", action="count", default=0, help="more messages on stderr (debug)")
    p.add_argument("-q", "--quiet", action="count", default=0,
                   help="fewer messages on stderr: -q hides notices and progress, -qq warnings too")


def _add_workpiece_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="FILE", help="TOML scenario file; flags override it")
    p.add_argument("--set", dest="set", action="append", metavar="PATH=VALUE",
                   help="override one scenario field, validated like the TOML file (repeatable; applied after "
                        "--config and the other flags), e.g. --set controller.c=25 --set sensor.noise_std_N=0.01")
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
    """One strict JSON object on stdout (non-finite floats as null), flushed so that a closed pipe shows here."""
    print(json.dumps(json_safe(obj), allow_nan=False))
    sys.stdout.flush()


def controller_help() -> str:
    """The --controller help: every registered controller and what it is for, from the registry."""
    from gripforce.controllers import RECOMMENDED

    lines = [f"{n}: {registry.get('controller', n).summary}" for n in registry.names("controller")]
    return f"controller (recommended when the workpiece is unknown: {RECOMMENDED}). " + "; ".join(lines)


def estimator_help() -> str:
    return "estimator: " + "; ".join(f"{n}: {registry.get('estimator', n).summary}"
                                     for n in registry.names("estimator"))


def check_plot_path(path: str | None, what: str = "--plot") -> None:
    """Fail before a long run if ``--plot`` cannot be written: bad format, missing or read-only directory, a
    directory or a dangling symbolic link in its place."""
    if path is None:
        return
    from pathlib import Path

    from gripforce.safeio import check_output_file, check_path_text

    text = check_path_text(path, what)
    if Path(text).suffix.lower() not in IMAGE_FORMATS:
        raise UsageError(f"{what} {short_repr(text)}: unknown image format; use one of {', '.join(IMAGE_FORMATS)}")
    check_output_file(text, what)


def save_figure(draw: Any, path: str, what: str = "--plot") -> None:
    """Call ``draw(tmp_path)`` and move the file onto ``path``: a full disk leaves no partial or 0-byte figure."""
    from gripforce.safeio import atomic_path

    with atomic_path(path, what) as tmp:
        draw(tmp)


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
    p.add_argument("--seed", type=_int_arg, metavar="SEED", help="noise seed")


def _int_arg(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {short_repr(text)}") from None


def scenario_from_args(args: argparse.Namespace, **protocol_changes: Any) -> Any:
    """Build a :class:`gripforce.simulate.Scenario` from ``--config`` and the flags of :func:`add_scenario_flags`."""
    from gripforce.cli.overrides import apply_sets
    from gripforce.safeio import check_path_text
    from gripforce.simulate import Scenario, load_scenario

    base = Scenario()
    if getattr(args, "config", None) is not None:
        base = load_scenario(check_path_text(args.config, "--config"))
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
    sc = dataclasses.replace(base, **ch) if ch else base
    return apply_sets(sc, getattr(args, "set", None))


@contextlib.contextmanager
def numeric_guard(sc: Any) -> Iterator[None]:
    """Turn a numerical failure of the model (a singular or overflowing plant for an extreme combination of
    values, each inside its domain) into a usage error that names the inputs instead of a traceback."""
    import numpy as np

    from gripforce.errors import ConfigError, ParameterError

    try:
        yield
    except ParameterError as exc:
        if exc.field not in ("tf", "tf.den[0]", "Ts"):
            raise
        raise UsageError(f"{_plant_inputs(sc)}: the model is not computable in double precision ({exc.field} "
                         "invalid); bring the values closer to the reference gripper and workpiece") from None
    except ConfigError:
        raise
    except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
        raise UsageError(f"{_plant_inputs(sc)}: the model is not computable in double precision "
                         f"({short_repr(str(exc), 120)}); bring the values closer to the reference gripper and "
                         "workpiece") from None


def _plant_inputs(sc: Any) -> str:
    """The workpiece and the gripper fields that differ from the reference, as ``name = value`` text."""
    from gripforce.params import Gripper

    ref = Gripper()
    g = [f"gripper.{k} = {v:g}" for k, v in sc.gripper.to_dict().items() if v != getattr(ref, k)]
    w = [f"workpiece.{k} = {v:g}" for k, v in sc.workpiece.to_dict().items()]
    return ", ".join([*w, *g, f"simulation.sample_period_s = {sc.sample_period_s:g}"])
