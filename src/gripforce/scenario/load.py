"""Reading scenario files: TOML with a schema that rejects unknown tables and keys, wrong types and bad values."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from gripforce import registry
from gripforce.errors import ConfigError
from gripforce.params import Gripper
from gripforce.scenario.grasp import Grasp
from gripforce.scenario.toml import read_toml, replace_checked
from gripforce.scenario.types import Scenario

__all__ = ["load_scenario", "scenario_from_dict"]


def load_scenario(path: str | Path, base: Scenario | None = None) -> Scenario:
    """Read a scenario TOML file; unknown tables or keys, wrong types and bad values are errors."""
    return scenario_from_dict(read_toml(path), base=base, source=str(path))


def _named_section(raw: Mapping[str, Any], key: str, default: str | None, valid: Sequence[str],
                   source: str) -> tuple[str | None, Mapping[str, Any] | None]:
    table = raw.get(key)
    if table is None:
        return default, None
    if not isinstance(table, Mapping):
        raise ConfigError(f"{source}: [{key}] must be a table")
    name = table.get("name", default)
    extra = sorted(set(table) - {"name", *valid})
    if extra:
        raise ConfigError(f"{source}: unknown key(s) in [{key}]: {', '.join(extra)}; valid: name, "
                          + ", ".join(f"[{key}.<name>] for <name> in {', '.join(valid)}"))
    if name is not None and name not in valid:
        raise ConfigError(f"{source}: unknown {key} {name!r}; valid: {', '.join(valid)}")
    sub = {k: v for k, v in table.items() if k != "name"}
    others = sorted(set(sub) - {name})
    if others:
        raise ConfigError(f"{source}: [{key}.{others[0]}] given but the {key} is {name!r}")
    return name, sub.get(name) if name else None


def scenario_from_dict(raw: Mapping[str, Any], *, base: Scenario | None = None, source: str = "scenario") -> Scenario:
    """Build a scenario from parsed TOML (see :func:`load_scenario`)."""
    sc = base if base is not None else Scenario()
    allowed = {"gripper", "model_gripper", "workpiece", "controller", "estimator", "protocol", "sensor", "simulation",
               "grasp"}
    unknown = sorted(set(raw) - allowed)
    if unknown:
        raise ConfigError(f"{source}: unknown table(s) {', '.join(unknown)}; "
                          f"valid tables: {', '.join(sorted(allowed))}")
    ch: dict[str, Any] = {}
    for key in ("gripper", "workpiece", "protocol", "sensor", "simulation"):
        if key in raw:
            ch[key] = replace_checked(getattr(sc, key), key, raw[key])
    if "grasp" in raw:
        ch["grasp"] = replace_checked(sc.grasp or Grasp(), "grasp", raw["grasp"])
    if "model_gripper" in raw:
        ch["model_gripper"] = replace_checked(sc.model_gripper or Gripper(), "model_gripper", raw["model_gripper"])
    cname, ctable = _named_section(raw, "controller", sc.controller, registry.names("controller"), source)
    assert cname is not None
    ccfg = sc.controller_config if cname == sc.controller else registry.get("controller", cname).config()
    if ctable is not None:
        ccfg = replace_checked(ccfg, f"controller.{cname}", ctable)
    ename, etable = _named_section(raw, "estimator", None, registry.names("estimator"), source)
    if ename is None:
        ename = sc.estimator if cname == sc.controller else None
    ecfg = None
    if ename not in (None, "none"):
        keep = ename == sc.estimator and sc.estimator_config
        ecfg = sc.estimator_config if keep else registry.get("estimator", ename).config()
        if etable is not None:
            ecfg = replace_checked(ecfg, f"estimator.{ename}", etable)
    return dataclasses.replace(sc, controller=cname, controller_config=ccfg, estimator=ename,
                               estimator_config=ecfg, **ch)
