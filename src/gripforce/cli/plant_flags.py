"""``--plant exact|mujoco`` and the MuJoCo options, shared by ``simulate``, ``identify`` and ``sweep``.

Every value is checked where the rest of gripforce checks it (:class:`~gripforce.cosim.mjcf.MujocoOptions`,
:class:`~gripforce.cosim.plantspec.PlantSpec`), so a bad one exits with status 2 and a message naming the
field (``mujoco.substep_s = ...``). A flag that does not apply (a MuJoCo option without ``--plant mujoco``, a
pad mass with a user's MJCF) is a usage error too, never silently ignored.
"""

from __future__ import annotations

import argparse
from typing import Any

from gripforce.cli.common import float_arg
from gripforce.cosim.plantspec import PLANTS, ROLES, PlantSpec, parse_names
from gripforce.errors import UsageError

__all__ = ["add_plant_flags", "plant_from_args"]

_BUILT_ONLY = (("mujoco_integrator", "--mujoco-integrator", "integrator"), ("pad_mass", "--pad-mass", "pad_mass_kg"))


def add_plant_flags(p: argparse.ArgumentParser) -> None:
    """The plant flags, in their own group of ``p``'s help."""
    g = p.add_argument_group("plant")
    g.add_argument("--plant", choices=PLANTS, default="exact",
                   help="the plant that closes the loop: gripforce's exact sampled plant (default) or MuJoCo "
                        "(pip install 'gripforce[mujoco]'; docs/mujoco.md)")
    g.add_argument("--mujoco-substep", type=float_arg, metavar="S",
                   help="MuJoCo time step [s]; it must divide Ts (default 1e-5; with --mjcf: the file's)")
    g.add_argument("--mujoco-integrator", metavar="NAME", help="RK4 (default), Euler or implicitfast")
    g.add_argument("--pad-mass", type=float_arg, metavar="KG",
                   help="mass of the pad between the sensor element and the workpiece [kg] (default 1e-3)")
    g.add_argument("--mjcf", metavar="FILE",
                   help="your own MJCF model instead of the built one: it must name a rack slide joint, an "
                        "actuator, a force sensor and a workpiece slide joint (docs/mujoco.md)")
    g.add_argument("--mjcf-names", metavar="ROLE=NAME,...",
                   help=f"element names of --mjcf by role ({', '.join(ROLES)}), when they are not "
                        "rack, motor, force and workpiece")


def plant_from_args(args: argparse.Namespace) -> PlantSpec:
    """The :class:`PlantSpec` of the flags (usage and parameter errors raised, for exit status 2)."""
    kind = getattr(args, "plant", "exact") or "exact"
    given = {flag: getattr(args, dest, None) for dest, flag in (
        ("mujoco_substep", "--mujoco-substep"), ("mujoco_integrator", "--mujoco-integrator"),
        ("pad_mass", "--pad-mass"), ("mjcf", "--mjcf"), ("mjcf_names", "--mjcf-names"))}
    if kind == "exact":
        used = [f for f, v in given.items() if v is not None]
        if used:
            raise UsageError(f"{used[0]} needs --plant mujoco (the exact plant has no MuJoCo options)")
        return PlantSpec()
    try:
        import mujoco  # noqa: F401 - only to say clearly what is missing
    except ModuleNotFoundError:
        raise UsageError("--plant mujoco needs the optional package 'mujoco'; install it with: "
                         "pip install 'gripforce[mujoco]'") from None
    if args.mjcf is not None:
        for dest, flag, _ in _BUILT_ONLY:
            if getattr(args, dest, None) is not None:
                raise UsageError(f"{flag} applies to the built model; with --mjcf the file sets it")
        names: Any = parse_names(args.mjcf_names) if args.mjcf_names is not None else ()
        return PlantSpec.from_file(args.mjcf, names=names, substep_s=args.mujoco_substep)
    if args.mjcf_names is not None:
        raise UsageError("--mjcf-names names the elements of --mjcf; give --mjcf FILE too")
    from gripforce.cosim.mjcf import MujocoOptions

    opts: dict[str, Any] = {}
    if args.mujoco_substep is not None:
        opts["substep_s"] = args.mujoco_substep
    for dest, _, field in _BUILT_ONLY:
        if getattr(args, dest, None) is not None:
            opts[field] = getattr(args, dest)
    return PlantSpec(kind="mujoco", options=MujocoOptions(**opts))
