"""``--set PATH=VALUE``: override any field of a scenario from the command line, validated like the TOML file.

``PATH`` is ``SECTION.FIELD`` with the sections of a scenario file (``gripper``, ``model_gripper``, ``workpiece``,
``protocol``, ``sensor``, ``simulation``, ``grasp``: a grasp field selects the grasp protocol, as a ``[grasp]``
table does), ``controller.FIELD`` / ``estimator.FIELD`` for the selected controller
or estimator (``controller.c=25``), ``controller.NAME.FIELD`` for a named one, and ``controller.name`` /
``estimator.name`` to select one. ``VALUE`` is a TOML value (``25``, ``1e-3``, ``true``, ``"ramp"``); a bare word
that is not TOML (``ramp``) is taken as a string. The overrides become one more TOML document merged over the
scenario, so a bad path or value gives the same error as the same key in a file, naming the field.
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Sequence
from typing import Any

from gripforce import registry
from gripforce.errors import ConfigError, short_repr

__all__ = ["apply_sets", "parse_set"]

_PLAIN = ("gripper", "model_gripper", "workpiece", "protocol", "sensor", "simulation", "grasp")


def _value(path: str, text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError, ValueError):
        if text.strip() == "" or any(c in text for c in "\"'[]{}\n="):
            raise ConfigError(f"--set {path}={short_repr(text)}: not a TOML value") from None
        return text.strip()  # a bare word: a name or a choice (protocol.reference=ramp)


def parse_set(item: str) -> tuple[str, Any]:
    """Split ``PATH=VALUE`` into the dotted path and the parsed value."""
    if "=" not in item:
        raise ConfigError(f"--set {short_repr(item)}: expected PATH=VALUE, e.g. controller.c=25")
    path, text = item.split("=", 1)
    path = path.strip()
    if not path or any(p == "" for p in path.split(".")):
        raise ConfigError(f"--set {short_repr(item)}: expected PATH=VALUE with a dotted PATH such as workpiece.k_w")
    return path, _value(path, text)


def _fields(obj: Any) -> list[str]:
    return [f.name for f in dataclasses.fields(obj) if f.init]


def _named(kind: str, parts: list[str], value: Any, item: str, raw: dict[str, Any], current: str | None) -> None:
    names = registry.names(kind)
    table = raw.setdefault(kind, {})
    if parts == ["name"]:
        if not isinstance(value, str) or value not in names:
            raise ConfigError(f"--set {item}: unknown {kind} {short_repr(value)}; valid: {', '.join(names)}")
        table["name"] = value
        return
    if len(parts) == 2 and parts[0] in names:
        name, field = parts
    elif len(parts) == 1:
        name, field = table.get("name", current), parts[0]
        if name is None or name == "none":
            raise ConfigError(f"--set {item}: the scenario has no {kind} with fields; select one with "
                              f"--set {kind}.name=NAME")
    else:
        raise ConfigError(f"--set {item}: expected {kind}.FIELD, {kind}.NAME.FIELD or {kind}.name; "
                          f"valid names: {', '.join(names)}")
    valid = _fields(registry.get(kind, name).config())
    if field not in valid:
        raise ConfigError(f"--set {item}: unknown field {field!r} of {kind} {name!r}; valid: {', '.join(valid)}")
    table["name"] = name  # explicit: setting a field of another controller or estimator selects it
    table.setdefault(name, {})[field] = value


def apply_sets(sc: Any, items: Sequence[str] | None) -> Any:
    """The scenario ``sc`` with the ``--set`` overrides applied (in order; a later one wins)."""
    if not items:
        return sc
    from gripforce.params import Gripper
    from gripforce.scenario import Grasp, scenario_from_dict

    raw: dict[str, Any] = {}
    for item in items:
        path, value = parse_set(item)
        shown = short_repr(item)
        parts = path.split(".")
        section = parts[0]
        if section in _PLAIN:
            # model_gripper and grasp may be absent from the scenario: their fields are those of the defaults (a
            # grasp field, like a [grasp] table in a scenario file, selects the grasp protocol)
            obj = {"model_gripper": sc.model_gripper or Gripper(), "grasp": sc.grasp or Grasp()}.get(section) \
                or getattr(sc, section)
            valid = _fields(obj)
            if len(parts) != 2 or parts[1] not in valid:
                field = ".".join(parts[1:])
                raise ConfigError(f"--set {shown}: unknown field {field!r} of [{section}]; valid: {', '.join(valid)}")
            raw.setdefault(section, {})[parts[1]] = value
        elif section == "controller":
            _named("controller", parts[1:], value, shown, raw, sc.controller)
        elif section == "estimator":
            ctrl = raw.get("controller", {}).get("name", sc.controller)
            current = sc.estimator if ctrl == sc.controller else None
            if current is None:  # the new controller's default estimator
                current = "physical" if registry.get("controller", ctrl).uses_estimator else "none"
            _named("estimator", parts[1:], value, shown, raw, current)
        else:
            sections = (*_PLAIN, "controller", "estimator")
            raise ConfigError(f"--set {shown}: unknown section {section!r}; valid: {', '.join(sections)}")
    return scenario_from_dict(raw, base=sc, source="--set")
