"""Sweep axes: value ranges, the dotted paths of scenario fields, and applying a case's values to a scenario."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from gripforce import registry
from gripforce.errors import ConfigError
from gripforce.params import Gripper, Workpiece
from gripforce.scenario.types import Protocol, Sensor, SimulationConfig

__all__ = ["Axis", "apply_values", "check_axis_path", "make_range", "parse_range", "typed_values"]

SECTIONS = ("gripper", "model_gripper", "workpiece", "sensor", "simulation", "protocol")
GROUP_SECTIONS = ("protocol", "simulation")  # a batch shares these: their axes split chunks


# ----------------------------------------------------------------------------------------------- ranges
def make_range(start: Any, stop: Any, count: Any, log: bool = True, name: str = "range") -> tuple[float, ...]:
    """``count`` values from ``start`` to ``stop`` inclusive, log-spaced (default) or linear.

    Raises :class:`ConfigError` for a non-numeric bound, ``count < 1``, a stop below the start, an empty range
    (``start == stop`` with ``count > 1``) or log spacing with ``start <= 0``.
    """
    for what, v in (("start", start), ("stop", stop)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConfigError(f"{name}: {what} must be a finite number, got {v!r}")
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or isinstance(count, float):
        raise ConfigError(f"{name}: count must be an integer, got {count!r}")
    start, stop, count = float(start), float(stop), int(count)
    if count < 1:
        raise ConfigError(f"{name}: count must be >= 1, got {count}")
    if stop < start:
        raise ConfigError(f"{name}: stop {stop:g} is below start {start:g}")
    if count == 1:
        if stop != start:
            raise ConfigError(f"{name}: count 1 needs start == stop (got {start:g}:{stop:g}); give a count >= 2")
        return (start,)
    if stop == start:
        raise ConfigError(f"{name}: empty range {start:g}:{stop:g} with count {count}; stop must exceed start")
    if log:
        if start <= 0:
            raise ConfigError(f"{name}: log spacing needs start > 0, got {start:g} (use linear spacing)")
        vals = np.geomspace(start, stop, count)
    else:
        vals = np.linspace(start, stop, count)
    vals[0], vals[-1] = start, stop
    return tuple(float(v) for v in vals)


def parse_range(text: str, *, log: bool = True, name: str = "range", need_count: bool = True) -> tuple[float, ...]:
    """Parse ``START:STOP:COUNT`` (or a single value ``V``; or ``START:STOP`` if ``need_count`` is false)."""
    parts = [p.strip() for p in str(text).split(":")]
    if any(p == "" for p in parts):
        raise ConfigError(f"{name}: empty field in range {text!r}; expected START:STOP:COUNT")
    try:
        if len(parts) == 1:
            v = float(parts[0])
            return make_range(v, v, 1, log=log, name=name)
        if len(parts) == 2 and not need_count:
            a, b = float(parts[0]), float(parts[1])
            make_range(a, b, 2, log=log, name=name)  # validate the bounds
            return (a, b)
        if len(parts) != 3:
            raise ConfigError(f"{name}: expected START:STOP:COUNT, got {text!r}")
        a, b = float(parts[0]), float(parts[1])
        c_f = float(parts[2])
    except ValueError:
        raise ConfigError(f"{name}: not a number in range {text!r}; expected START:STOP:COUNT") from None
    if c_f != int(c_f):
        raise ConfigError(f"{name}: count must be an integer, got {parts[2]!r}")
    return make_range(a, b, int(c_f), log=log, name=name)


# ------------------------------------------------------------------------------------------------ axes
@dataclass(frozen=True)
class Axis:
    """One swept scenario field: a dotted path and its values.

    Paths: ``gripper.F``, ``model_gripper.F``, ``workpiece.F``, ``sensor.F``, ``simulation.F``, ``protocol.F``,
    ``controller.NAME.F`` (applies to controller NAME only) and ``estimator.NAME.F`` (to estimator NAME only).
    """

    path: str
    values: tuple[Any, ...]

    @property
    def section(self) -> str:
        return self.path.split(".", 1)[0]

    @property
    def is_group(self) -> bool:
        return self.section in GROUP_SECTIONS

    def applies_to(self, controller: str, estimator: str) -> bool:
        parts = self.path.split(".")
        if parts[0] == "controller":
            return parts[1] == controller
        if parts[0] == "estimator":
            return parts[1] == estimator
        return True

    @property
    def is_text(self) -> bool:
        return any(isinstance(v, str) for v in self.values)

    @property
    def is_int(self) -> bool:
        return all(isinstance(v, int) and not isinstance(v, bool) for v in self.values)


def check_axis_path(path: str) -> dataclasses.Field:
    """The dataclass field an axis path names (ConfigError if none)."""
    parts = path.split(".")
    sec = parts[0]
    if sec in SECTIONS:
        if len(parts) != 2:
            raise ConfigError(f"sweep axis {path!r}: expected {sec}.FIELD")
        cls = {"gripper": Gripper, "model_gripper": Gripper, "workpiece": Workpiece, "sensor": Sensor,
               "simulation": SimulationConfig, "protocol": Protocol}[sec]
        fields = {f.name: f for f in dataclasses.fields(cls)}
        if parts[1] not in fields:
            raise ConfigError(f"sweep axis {path!r}: unknown field {parts[1]!r}; valid: {', '.join(fields)}")
        if path == "sensor.seed":
            raise ConfigError("sweep axis 'sensor.seed': the noise seed derives from the sweep seed and the case; "
                              "use --seed / [sweep] seed")
        return fields[parts[1]]
    elif sec in ("controller", "estimator"):
        if len(parts) != 3:
            raise ConfigError(f"sweep axis {path!r}: expected {sec}.NAME.FIELD")
        if sec == "controller":
            cls = registry.get("controller", parts[1]).config
        else:
            valid = [n for n in registry.names("estimator") if n != "none"]
            if parts[1] not in valid:
                raise ConfigError(f"sweep axis {path!r}: unknown estimator {parts[1]!r}; valid: {', '.join(valid)}")
            cls = registry.get("estimator", parts[1]).config
        fields = {f.name: f for f in dataclasses.fields(cls)}
        if parts[2] not in fields:
            raise ConfigError(f"sweep axis {path!r}: unknown field {parts[2]!r}; valid: {', '.join(fields)}")
        return fields[parts[2]]
    raise ConfigError(f"sweep axis {path!r}: unknown section {sec!r}; valid: "
                      f"{', '.join((*SECTIONS, 'controller', 'estimator'))}")


def typed_values(a: Axis, f: dataclasses.Field) -> Axis:
    """The axis with its values in the field's type: integers for integer fields, floats for real ones."""
    kind = f.metadata.get("kind")
    if kind == "int":
        vals = []
        for v in a.values:
            whole = isinstance(v, (int, np.integer)) or (isinstance(v, (float, np.floating)) and math.isfinite(v)
                                                         and v == int(v))
            if isinstance(v, bool) or not whole:
                raise ConfigError(f"sweep axis {a.path!r}: {v!r} is not an integer ({a.path} is an integer field)")
            vals.append(int(v))
        return Axis(a.path, tuple(vals))
    if kind is None and "lo" in f.metadata:
        return Axis(a.path, tuple(float(v) if isinstance(v, (int, np.integer)) and not isinstance(v, bool) else v
                                  for v in a.values))
    return a


def apply_values(sc: Any, values: Mapping[str, Any]) -> Any:
    """``sc`` with the dotted-path values applied (validated by the dataclasses)."""
    by_sec: dict[str, dict[str, Any]] = {}
    cfg: dict[str, Any] = {}
    ecfg: dict[str, Any] = {}
    for path, v in values.items():
        parts = path.split(".")
        if parts[0] == "controller":
            if parts[1] == sc.controller:
                cfg[parts[2]] = v
        elif parts[0] == "estimator":
            if parts[1] == sc.estimator:
                ecfg[parts[2]] = v
        else:
            by_sec.setdefault(parts[0], {})[parts[1]] = v
    ch: dict[str, Any] = {}
    for sec, kv in by_sec.items():
        obj = getattr(sc, sec)
        if sec == "model_gripper" and obj is None:
            obj = sc.gripper
        ch[sec] = dataclasses.replace(obj, **kv)
    if cfg:
        ch["controller_config"] = dataclasses.replace(sc.controller_config, **cfg)
    if ecfg:
        ch["estimator_config"] = dataclasses.replace(sc.estimator_config, **ecfg)
    return dataclasses.replace(sc, **ch) if ch else sc
