"""The page's controls as data: one :class:`Field` per configuration field, grouped in :class:`Section` s.

Sections come from the scenario itself: every attribute of :class:`~gripforce.scenario.Scenario` that holds a
:class:`~gripforce.params.Params` dataclass (gripper, workpiece, protocol, sensor, simulation, and any section
added later), plus the configuration of the chosen controller and estimator from the registry. Fields carry the
metadata of :func:`gripforce.params.param` and friends (unit, domain, doc), and a value is applied with
:func:`gripforce.scenario.replace_checked`, as a scenario file's table is: a bad value raises the same
:class:`~gripforce.errors.ParameterError` with the same message as the TOML and the CLI.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from gripforce.errors import ConfigError
from gripforce.params import MAX_MAGNITUDE, MIN_MAGNITUDE, Params, _domain_text
from gripforce.scenario import Scenario, replace_checked

__all__ = ["R20", "Field", "Section", "SliderScale", "apply_value", "format_value", "parse_text", "sections",
           "slider_scale"]

# Sections first in this order (what one tunes most); any other section of the scenario follows in its own order.
_ORDER = ("workpiece", "controller", "estimator", "sensor", "simulation", "protocol", "gripper")

R20 = ("1", "1.12", "1.25", "1.4", "1.6", "1.8", "2", "2.24", "2.5", "2.8", "3.15", "3.55", "4", "4.5", "5", "5.6",
       "6.3", "7.1", "8", "9")
"""The R20 preferred numbers (ISO 3): a logarithmic slider's values, 20 per decade (steps of about 12 %), written
as decimals so that the value the page shows is the value it runs."""


@dataclass(frozen=True)
class Field:
    """One configuration field as the page shows it.

    Attributes
    ----------
    path : str
        Dotted path, as the sweep axes write it: ``workpiece.k_w``, ``controller.vss-ao.c``,
        ``estimator.physical.lambda1``.
    section : str
        The scenario attribute it lives in (``workpiece``, ``controller``, ``estimator`` ...).
    name : str
        The dataclass field name.
    kind : {"float", "int", "bool", "choice"}
    unit, doc : str
    domain : str
        The valid domain as error messages write it (empty for bool and choice fields).
    meta : mapping
        The field's metadata (``lo``, ``hi``, ``lo_open``, ``hi_open`` for floats).
    choices : tuple of str
        The allowed values of a choice field.
    """

    path: str
    section: str
    name: str
    kind: str
    unit: str
    doc: str
    domain: str
    meta: Mapping[str, Any]
    choices: tuple[str, ...] = ()

    @property
    def label(self) -> str:
        """``name [unit]`` (no unit for dimensionless, bool and choice fields)."""
        return f"{self.name} [{self.unit}]" if self.unit and self.unit != "1" else self.name


@dataclass(frozen=True)
class Section:
    """The fields of one scenario section: ``key`` is the scenario attribute, ``title`` the dataclass's summary."""

    key: str
    title: str
    fields: tuple[Field, ...]
    algorithm: str | None = None  # controller or estimator sections: the registered name


def _kind(meta: Mapping[str, Any]) -> str:
    kind = meta.get("kind")
    if kind is None:
        return "float" if "lo" in meta else "other"
    return str(kind)


def _fields_of(obj: Any, section: str, prefix: str) -> tuple[Field, ...]:
    out = []
    for f in dataclasses.fields(obj):
        if not f.init:
            continue
        meta = f.metadata
        kind = _kind(meta)
        if kind == "other":  # a field without gripforce metadata: nothing to build a control from
            continue
        if kind == "float":
            domain = _domain_text(meta)
        elif kind == "int":
            domain = f"an integer in [{meta['lo']}, {meta['hi']}]"
        else:
            domain = ""
        out.append(Field(path=f"{prefix}.{f.name}", section=section, name=f.name, kind=kind,
                         unit=str(meta.get("unit", "")), doc=str(meta.get("doc", "")), domain=domain, meta=meta,
                         choices=tuple(meta.get("choices", ()))))
    return tuple(out)


def _title(obj: Any) -> str:
    doc = (type(obj).__doc__ or "").strip()
    return doc.split("\n\n", 1)[0].replace("\n", " ") if doc else type(obj).__name__


def sections(sc: Scenario) -> tuple[Section, ...]:
    """The page's sections for scenario ``sc``, generated from its dataclasses and the registry."""
    found: dict[str, Section] = {}
    for f in dataclasses.fields(sc):
        value = getattr(sc, f.name)
        if f.name == "controller_config":
            found["controller"] = Section("controller", _title(value),
                                          _fields_of(value, "controller", f"controller.{sc.controller}"),
                                          algorithm=sc.controller)
        elif f.name == "estimator_config":
            title = _title(value) if value is not None else "No estimator."
            fields = _fields_of(value, "estimator", f"estimator.{sc.estimator}") if value is not None else ()
            found["estimator"] = Section("estimator", title, fields, algorithm=sc.estimator)
        elif isinstance(value, Params):
            found[f.name] = Section(f.name, _title(value), _fields_of(value, f.name, f.name))
    ordered = [found.pop(k) for k in _ORDER if k in found]
    return (*ordered, *found.values())


def field_of(sc: Scenario, path: str) -> Field:
    """The :class:`Field` at ``path`` in ``sc`` (:class:`ConfigError` if there is none)."""
    for sec in sections(sc):
        for fld in sec.fields:
            if fld.path == path:
                return fld
    raise ConfigError(f"no field {path!r} in this scenario")


def current_value(sc: Scenario, fld: Field) -> Any:
    """The value of ``fld`` in ``sc``."""
    if fld.section == "controller":
        return getattr(sc.controller_config, fld.name)
    if fld.section == "estimator":
        return getattr(sc.estimator_config, fld.name)
    return getattr(getattr(sc, fld.section), fld.name)


def parse_text(fld: Field, text: str) -> Any:
    """The value a typed text stands for; text that is no number is passed on as text, so that the dataclass
    rejects it with the scenario file's message (``expected a real number``)."""
    t = text.strip()
    if fld.kind == "float":
        try:
            return float(t)
        except ValueError:
            return text
    if fld.kind == "int":
        for conv in (int, float):  # "1e3" is a float: the integer check then names the valid range
            try:
                return conv(t)
            except ValueError:
                continue
        return text
    if fld.kind == "bool":
        return {"true": True, "false": False}.get(t.lower(), text)
    return t


def format_value(v: Any) -> str:
    """The shortest text that reads back to ``v`` exactly (``500`` for 500.0, ``0.0001``, ``1e-06``)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        s = repr(v)
        return s[:-2] if s.endswith(".0") else s
    return str(v)


def apply_value(sc: Scenario, path: str, value: Any) -> Scenario:
    """``sc`` with the field at ``path`` set to ``value``, checked as a scenario file's value is.

    Raises
    ------
    ParameterError
        The value is outside the field's domain (or makes the scenario inconsistent, such as a sample period
        that does not divide the protocol's phases): the message is the CLI's.
    ConfigError
        No such field for this scenario's controller or estimator.
    """
    section, rest = path.split(".", 1)
    if section in ("controller", "estimator"):
        name, fname = rest.rsplit(".", 1)
        current = sc.controller if section == "controller" else sc.estimator
        if name != current:
            raise ConfigError(f"{path}: the {section} is {current!r}, not {name!r}")
        attr = f"{section}_config"
        return dataclasses.replace(sc, **{attr: replace_checked(getattr(sc, attr), f"{section}.{name}",
                                                                  {fname: value})})
    obj = getattr(sc, section, None)
    if not isinstance(obj, Params):
        raise ConfigError(f"{path}: no section {section!r} in this scenario")
    return dataclasses.replace(sc, **{section: replace_checked(obj, section, {rest: value})})


@dataclass(frozen=True)
class SliderScale:
    """Integer slider positions ``start .. end`` and the value each one stands for.

    ``log``: position ``p`` is the R20 number ``R20[p % 20] * 10^(exp0 + p // 20)``. ``linear``: ``lo + (hi - lo)
    p / steps``. Positions whose value lies outside the field's domain are cut off by ``start`` and ``end``.
    """

    kind: str
    start: int
    end: int
    exp0: int = 0
    lo: float = 0.0
    hi: float = 1.0
    steps: int = 100

    def value(self, p: int) -> float:
        """The value at position ``p``."""
        if self.kind == "log":
            e, j = divmod(int(p), 20)
            return float(f"{R20[j]}e{self.exp0 + e}")
        return float(f"{self.lo + (self.hi - self.lo) * int(p) / self.steps:.12g}")

    def position(self, v: float) -> int | None:
        """The position nearest to ``v``, or None if ``v`` lies outside the slider's span."""
        if not math.isfinite(v):
            return None
        if self.kind == "log":
            if v <= 0:
                return None
            p = round(20.0 * (math.log10(v) - self.exp0))
        else:
            p = round((v - self.lo) / (self.hi - self.lo) * self.steps)
        return int(p) if self.start <= p <= self.end else None


def _inside(meta: Mapping[str, Any], v: float) -> bool:
    lo, hi = meta["lo"], meta["hi"]
    above_lo = v > lo if meta["lo_open"] else v >= lo
    below_hi = v < hi if meta["hi_open"] else v <= hi
    return above_lo and below_hi and (v == 0.0 or MIN_MAGNITUDE <= abs(v) <= MAX_MAGNITUDE)


def slider_scale(fld: Field, value: Any, decades: int = 2) -> SliderScale | None:
    """The slider for ``fld`` around ``value``, or None where no scale follows from the field.

    A positive field whose domain spans more than two decades (every gain and physical quantity: their domains
    reach the magnitude band's 1e12) gets a logarithmic slider over ``decades`` decades either side of
    ``value``; a field bounded on both sides within two decades (a forgetting factor in (0, 1]) a linear one
    over its domain. Other fields (zero or signed values of wide domains, integers, flags, choices) are typed.
    """
    if fld.kind != "float" or not isinstance(value, float) or not math.isfinite(value):
        return None
    meta = fld.meta
    lo, hi = float(meta["lo"]), min(float(meta["hi"]), MAX_MAGNITUDE)
    wide = hi / max(abs(lo), MIN_MAGNITUDE) > 100.0
    if lo >= 0.0 and value > 0.0 and wide:
        exp0 = round(math.log10(value)) - decades
        probe = SliderScale("log", 0, 40 * decades, exp0=exp0)
        ps = [p for p in range(probe.end + 1) if _inside(meta, probe.value(p))]
        return SliderScale("log", ps[0], ps[-1], exp0=exp0) if ps else None
    if not wide and math.isfinite(lo) and hi > lo:
        steps = 100
        ps = [p for p in range(steps + 1) if _inside(meta, lo + (hi - lo) * p / steps)]
        return SliderScale("linear", ps[0], ps[-1], lo=lo, hi=hi, steps=steps) if ps else None
    return None
