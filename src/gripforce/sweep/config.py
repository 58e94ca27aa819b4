"""Sweep files: the ``[sweep]`` and ``[sweep.grid]`` tables of a TOML file, read into :class:`SweepSpec` arguments."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from gripforce.errors import ConfigError
from gripforce.params import KNOWN_BOX, Box
from gripforce.scenario import read_toml
from gripforce.sweep.axes import Axis, make_range

__all__ = ["load_sweep_config"]


def load_sweep_config(path: str | Path) -> dict[str, Any]:
    """Read a sweep TOML file (``[sweep]`` and ``[sweep.grid]``); returns keyword arguments of :class:`SweepSpec`.

    ::

        [sweep]
        controllers = ["vss", "vss-ao"]     # optional
        estimator = "physical"              # optional
        monte_carlo = 0                     # optional: samples per grid point, (k_w, b_w) log-uniform on the box
        seed = 0                            # optional
        gripper_uncertainty = 0.2           # optional: +-20 %
        box = {k_w = [100, 1e4], b_w = [100, 1000]}   # optional: the Monte Carlo box

        [sweep.grid]
        "workpiece.k_w" = {start = 100, stop = 1e4, count = 5, log = true}   # log defaults to true
        "controller.vss-ao.c" = [10, 20, 40]                                 # or an explicit list
    """
    p = Path(path)
    raw = read_toml(p, "sweep file")
    extra = sorted(set(raw) - {"sweep"})
    if extra or "sweep" not in raw or not isinstance(raw["sweep"], Mapping):
        raise ConfigError(f"{p}: a sweep file holds one [sweep] table (and [sweep.grid]); "
                          f"got {', '.join(extra) or 'no [sweep] table'}")
    sw = dict(raw["sweep"])
    allowed = {"controllers", "estimator", "monte_carlo", "seed", "gripper_uncertainty", "box", "grid"}
    bad = sorted(set(sw) - allowed)
    if bad:
        raise ConfigError(f"{p}: unknown key(s) in [sweep]: {', '.join(bad)}; valid: {', '.join(sorted(allowed))}")
    out: dict[str, Any] = {}
    if "controllers" in sw:
        c = sw["controllers"]
        if isinstance(c, str):
            c = [c]
        if not isinstance(c, list) or not c or not all(isinstance(x, str) for x in c):
            raise ConfigError(f"{p}: [sweep] controllers must be a non-empty list of names")
        out["controllers"] = tuple(c)
    if "estimator" in sw:
        if not isinstance(sw["estimator"], str):
            raise ConfigError(f"{p}: [sweep] estimator must be a name")
        out["estimator"] = sw["estimator"]
    for key in ("monte_carlo", "seed"):
        if key in sw:
            if isinstance(sw[key], bool) or not isinstance(sw[key], int):
                raise ConfigError(f"{p}: [sweep] {key} must be an integer, got {sw[key]!r}")
            out[key] = sw[key]
    if "gripper_uncertainty" in sw:
        out["gripper_uncertainty"] = sw["gripper_uncertainty"]
    if "box" in sw:
        bx = sw["box"]
        if not isinstance(bx, Mapping) or set(bx) - {"k_w", "b_w"}:
            raise ConfigError(f"{p}: [sweep] box must be {{k_w = [lo, hi], b_w = [lo, hi]}}")
        kw: dict[str, Any] = {}
        for name in ("k_w", "b_w"):
            if name in bx:
                v = bx[name]
                if not isinstance(v, list) or len(v) != 2:
                    raise ConfigError(f"{p}: [sweep] box.{name} must be [lo, hi]")
                kw[f"{name}_min"], kw[f"{name}_max"] = v
        out["box"] = Box(**{**dataclasses.asdict(KNOWN_BOX), **kw})
    axes = []
    grid = sw.get("grid", {})
    if not isinstance(grid, Mapping):
        raise ConfigError(f"{p}: [sweep.grid] must be a table")
    for path, spec in grid.items():
        name = f"{p}: [sweep.grid] {path!r}"
        if isinstance(spec, list):
            if not spec:
                raise ConfigError(f"{name}: empty list of values")
            if not all(isinstance(v, (int, float, str, bool)) for v in spec):
                raise ConfigError(f"{name}: values must be numbers, strings or booleans")
            vals = tuple(spec)  # typed by the field in SweepSpec
        elif isinstance(spec, Mapping):
            bad = sorted(set(spec) - {"start", "stop", "count", "log"})
            missing = sorted({"start", "stop", "count"} - set(spec))
            if bad or missing:
                raise ConfigError(f"{name}: a range is {{start, stop, count, log}}; "
                                  + (f"unknown {', '.join(bad)}" if bad else f"missing {', '.join(missing)}"))
            log = spec.get("log", True)
            if not isinstance(log, bool):
                raise ConfigError(f"{name}: log must be true or false")
            vals = make_range(spec["start"], spec["stop"], spec["count"], log=log, name=name)
        else:
            raise ConfigError(f"{name}: expected a list of values or {{start, stop, count, log}}")
        axes.append(Axis(path, vals))
    out["axes"] = tuple(axes)
    return out
