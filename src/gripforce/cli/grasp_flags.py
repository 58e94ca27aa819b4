"""The grasp and plant flags of ``simulate``, ``sweep`` and ``codegen`` (issue #13): SI units throughout."""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

from gripforce.cli.common import float_arg
from gripforce.errors import UsageError

__all__ = ["add_grasp_flags", "apply_grasp_flags"]

_GRASP_VALUES = (("gap", "gap_m"), ("approach_speed", "approach_speed_m_per_s"))


def add_grasp_flags(p: argparse.ArgumentParser, *, ranges: bool = False) -> None:
    """``--protocol``, ``--gap``, ``--approach-speed``, ``--inductance``, ``--current-limit``, ``--encoder``,
    ``--plant-model``; with ``ranges`` the gap and the approach speed may also be sweep axes ``START:STOP:COUNT``."""
    g = p.add_argument_group("grasp and plant (issue #13; SI units)")
    g.add_argument("--protocol", choices=("reference", "grasp"),
                   help="reference: identification then a force step (spec §6); grasp: approach from a gap, "
                        "contact, hold, release (the [grasp] section)")
    kind = "M or START:STOP:COUNT (a linear sweep axis)" if ranges else "M"
    g.add_argument("--gap", metavar=kind, help="grasp: gap between the sensor face and the workpiece at t = 0 [m]")
    g.add_argument("--approach-speed", metavar=kind.replace("M ", "M_PER_S ", 1) if ranges else "M_PER_S",
                   help="grasp: speed of the guarded approach [m/s]")
    g.add_argument("--inductance", type=float_arg, metavar="H", help="armature inductance L_a [H] (0: neglected)")
    g.add_argument("--current-limit", type=float_arg, metavar="A", help="amplifier current limit i_max [A] (0: none)")
    g.add_argument("--encoder", type=int, metavar="COUNTS", help="encoder counts per motor revolution (0: none)")
    # Not --plant: that one picks the simulator (exact or MuJoCo, issue #14); this is the exact engine's model.
    g.add_argument("--plant-model", dest="plant_model", choices=("hybrid", "linear"),
                   help="the exact engine's plant model (simulation.plant): hybrid (spec §8, default) or linear "
                        "(spec §2, always in contact)")


def _value(text: str, flag: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise UsageError(f"{flag} {text!r}: not a number") from None


def apply_grasp_flags(args: argparse.Namespace, sc: Any, *, ranges: bool = False) -> tuple[Any, list[Any]]:
    """The scenario with the flags applied, and (with ``ranges``) the sweep axes the gap and speed flags make."""
    from gripforce.scenario import Grasp

    proto = getattr(args, "protocol", None)
    ch: dict[str, Any] = {}
    grasp = sc.grasp
    if proto == "grasp" and grasp is None:
        grasp = Grasp()
    elif proto == "reference":
        grasp = None
    axes: list[Any] = []
    given = {dest: getattr(args, dest, None) for dest, _ in _GRASP_VALUES}
    for dest, field in _GRASP_VALUES:
        text = given[dest]
        if text is None:
            continue
        flag = "--" + dest.replace("_", "-")
        if grasp is None:
            raise UsageError(f"{flag} applies to the grasp protocol: add --protocol grasp")
        if ranges and ":" in text:
            from gripforce.sweep import Axis, parse_range

            axes.append(Axis(f"grasp.{field}", parse_range(text, log=False, name=flag)))
        else:
            grasp = dataclasses.replace(grasp, **{field: _value(text, flag)})
    if grasp is not sc.grasp:
        ch["grasp"] = grasp
    gripper = {k: v for k, v in (("L_a", getattr(args, "inductance", None)), ("i_max", getattr(args, "current_limit",
               None)), ("counts_per_rev", getattr(args, "encoder", None))) if v is not None}
    if gripper:
        ch["gripper"] = dataclasses.replace(sc.gripper, **gripper)
        if sc.model_gripper is not None:
            ch["model_gripper"] = dataclasses.replace(sc.model_gripper, **gripper)
    if getattr(args, "plant_model", None) is not None:
        ch["simulation"] = dataclasses.replace(sc.simulation, plant=args.plant_model)
    return (dataclasses.replace(sc, **ch) if ch else sc), axes
