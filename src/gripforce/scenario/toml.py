"""TOML for scenario files: read with a schema that rejects unknown keys, wrong types and bad values.

A scenario file has one table per configuration section, each with exactly the field names of the matching
dataclass::

    [gripper]      # gripforce.params.Gripper
    k_s = 5e4
    [workpiece]    # gripforce.params.Workpiece
    k_w = 5000.0

Missing keys take the defaults. Further sections (estimator, controller, protocol, sensor, simulation) are
registered by the modules that own them.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from gripforce.errors import ConfigError, ParameterError
from gripforce.params import Gripper, Workpiece

__all__ = ["check_writable_dir", "dump_toml", "from_table", "json_safe", "load_tables", "read_toml",
           "replace_checked"]


def replace_checked(obj: Any, section: str, data: Mapping[str, Any]) -> Any:
    """``dataclasses.replace(obj, **data)``, but unknown keys are a :class:`ConfigError` naming them."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"[{section}] must be a table, got {type(data).__name__}")
    known = {f.name for f in dataclasses.fields(obj) if f.init}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ConfigError(
            f"unknown key(s) in [{section}]: {', '.join(unknown)}; valid keys: {', '.join(sorted(known))}"
        )
    try:
        return dataclasses.replace(obj, **dict(data))
    except TypeError as exc:  # a value the dataclass cannot take at all
        raise ConfigError(f"[{section}]: {exc}") from None
    except ParameterError as exc:
        # The same class can fill another table (a [model_gripper] is a Gripper): name the table it came from.
        own = getattr(obj, "section", section)
        if own != section and exc.field.startswith(own + "."):
            raise ParameterError(section + exc.field[len(own):], exc.value, exc.domain, exc.reason) from None
        raise


def from_table(cls: type, section: str, data: Mapping[str, Any] | None) -> Any:
    """Build ``cls`` from a TOML table, defaults for missing keys."""
    return replace_checked(cls(), section, data if data is not None else {})


def read_toml(path: str | Path, what: str = "scenario file") -> dict[str, Any]:
    """Parse a TOML file; an unreadable, oversized or non-regular file or bad TOML is a :class:`ConfigError`.

    The file must be a regular file of at most :data:`gripforce.limits.MAX_INPUT_FILE_BYTES` (a device or a FIFO
    is refused before it is read); nesting too deep for the parser and integers beyond Python's digit limit are
    errors too.
    """
    from gripforce.errors import short_repr
    from gripforce.safeio import read_input_file

    data = read_input_file(path, what)
    shown = short_repr(str(path))
    try:
        return tomllib.loads(data.decode("utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{shown}: invalid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{shown}: not UTF-8 text, so not a TOML file") from None
    except RecursionError:
        raise ConfigError(f"{shown}: invalid TOML: arrays or tables nested too deeply") from None
    except ValueError as exc:  # e.g. an integer of more than 4,300 digits
        raise ConfigError(f"{shown}: invalid TOML: {short_repr(str(exc), 200)}") from None


def json_safe(obj: Any) -> Any:
    """``obj`` with non-finite floats replaced by None (strict JSON) and NumPy scalars made Python ones."""
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Mapping):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj


def check_writable_dir(path: str | Path) -> Path:
    """Create ``path`` if needed and check that it is writable; :class:`ConfigError` if not (or if empty)."""
    from gripforce.safeio import check_output_dir

    return check_output_dir(path, "output directory")


def load_tables(path: str | Path, allowed: Mapping[str, type]) -> dict[str, Any]:
    """Read a TOML scenario file and build one object per table in ``allowed`` (defaults if absent).

    Raises
    ------
    ConfigError
        Unreadable file, bad TOML, an unknown table or key.
    ParameterError
        A value of the wrong type or outside its domain (the error names the key).
    """
    p = Path(path)
    raw = read_toml(p)
    unknown = sorted(set(raw) - set(allowed))
    if unknown:
        raise ConfigError(
            f"{p}: unknown table(s) {', '.join(unknown)}; valid tables: {', '.join(sorted(allowed))}"
        )
    out: dict[str, Any] = {}
    for name, cls in allowed.items():
        out[name] = from_table(cls, name, raw.get(name))
    return out


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dump_toml(tables: Mapping[str, Any], header: str = "") -> str:
    """Write dataclass objects (or mappings) as TOML tables that :func:`load_tables` reads back exactly."""
    lines = [f"# {h}" for h in header.splitlines()] if header else []
    for name, obj in tables.items():
        data = obj if isinstance(obj, Mapping) else {
            f.name: getattr(obj, f.name) for f in dataclasses.fields(obj) if f.init
        }
        lines.append(f"[{name}]")
        lines.extend(f"{k} = {_toml_value(v)}" for k, v in data.items())
        lines.append("")
    return "\n".join(lines)


BASE_TABLES: dict[str, type] = {"gripper": Gripper, "workpiece": Workpiece}
