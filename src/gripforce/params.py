"""Physical parameters of the gripper and the workpiece (spec §2–§3).

All values are SI. Every field carries its unit and valid domain in its metadata, and every instance is
validated at construction, so an invalid parameter set cannot exist. Variants come from
:func:`dataclasses.replace`, which re-validates.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

from gripforce.errors import ParameterError

__all__ = [
    "HARD",
    "KNOWN_BOX",
    "MAX_MAGNITUDE",
    "MIN_MAGNITUDE",
    "SOFT",
    "Box",
    "Gripper",
    "Params",
    "Workpiece",
    "choice",
    "flag",
    "integer",
    "param",
]

_INF = math.inf

# Every float parameter is 0 or of magnitude in [MIN_MAGNITUDE, MAX_MAGNITUDE] (on top of its own domain). The
# quantities of this toolkit in SI units lie many decades inside (J_m ~ 1e-6 kg*m^2 to k_s ~ 1e5 N/m), while
# products of four of them (the transfer function, the observer matrices) stay far from double-precision overflow
# and underflow, and an expm of their matrices times Ts stays computable: the failures seen beyond (expm overflow
# from about 1e36, ZeroDivisionError, math domain errors on subnormals) are then out of reach.
MIN_MAGNITUDE = 1e-12
MAX_MAGNITUDE = 1e12


def param(
    default: float,
    unit: str,
    *,
    lo: float = 0.0,
    hi: float = MAX_MAGNITUDE,
    lo_open: bool = True,
    hi_open: bool = False,
    doc: str = "",
    why_lo: str = "",
) -> Any:
    """A float dataclass field with a unit and a valid domain ``(lo, hi)``.

    ``lo_open``/``hi_open`` say whether the bound itself is excluded. ``why_lo`` explains, in error
    messages, why the lower bound matters. Non-zero values must also have a magnitude in
    ``[MIN_MAGNITUDE, MAX_MAGNITUDE]`` (see the module constants), whatever ``lo`` and ``hi`` say.
    """
    return field(
        default=default,
        metadata={
            "unit": unit,
            "lo": lo,
            "hi": hi,
            "lo_open": lo_open,
            "hi_open": hi_open,
            "doc": doc,
            "why_lo": why_lo,
        },
    )


def flag(default: bool, doc: str = "") -> Any:
    """A boolean dataclass field."""
    return field(default=default, metadata={"kind": "bool", "unit": "", "doc": doc})


def integer(default: int, unit: str = "1", *, lo: int = 0, hi: int = 2**62, doc: str = "") -> Any:
    """An integer dataclass field in ``[lo, hi]``."""
    return field(default=default, metadata={"kind": "int", "unit": unit, "lo": lo, "hi": hi, "doc": doc})


def choice(default: str, choices: tuple[str, ...], doc: str = "") -> Any:
    """A string dataclass field restricted to ``choices``."""
    return field(default=default, metadata={"kind": "choice", "choices": choices, "unit": "", "doc": doc})


def _domain_text(meta: Mapping[str, Any]) -> str:
    """The effective domain, declared bounds and magnitude band together, e.g. ``[1e-12, 1e+12] N/m``."""
    lo, hi = meta["lo"], min(meta["hi"], MAX_MAGNITUDE)
    hi_open = meta["hi_open"] and hi == meta["hi"]
    right = ")" if hi_open else "]"
    unit = meta["unit"]
    if lo < 0:
        low = max(lo, -MAX_MAGNITUDE)
        left = "(" if meta["lo_open"] and low == lo else "["
        return f"{left}{low:g}, {hi:g}{right} {unit}, 0 or of magnitude >= {MIN_MAGNITUDE:g}"
    if lo < MIN_MAGNITUDE:
        band = f"[{MIN_MAGNITUDE:g}, {hi:g}{right}"
        return f"{band} {unit}" if meta["lo_open"] else f"0 or {band} {unit}"
    left = "(" if meta["lo_open"] else "["
    return f"{left}{lo:g}, {hi:g}{right} {unit}"


def check_value(name: str, value: object, meta: Mapping[str, Any]) -> float:
    """Return ``value`` as a float if it lies in the domain described by ``meta``, else raise."""
    domain = _domain_text(meta)
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(name, value, domain, "expected a real number")
    try:
        v = float(value)
    except OverflowError:  # an integer beyond double range (a 400-digit TOML integer)
        raise ParameterError(name, value, domain, "beyond double precision") from None
    if not math.isfinite(v):
        raise ParameterError(name, value, domain, "must be finite")
    lo, hi = meta["lo"], min(meta["hi"], MAX_MAGNITUDE)
    below = v <= lo if meta["lo_open"] else v < lo
    above = v >= hi if (meta["hi_open"] and hi == meta["hi"]) else v > hi
    if below or above:
        raise ParameterError(name, value, domain, meta.get("why_lo", "") if below else "")
    if v != 0.0 and abs(v) < MIN_MAGNITUDE:
        raise ParameterError(name, value, domain, f"0 or a magnitude of at least {MIN_MAGNITUDE:g}")
    if v < -MAX_MAGNITUDE:
        raise ParameterError(name, value, domain)
    return v


@dataclass(frozen=True, kw_only=True)
class Params:
    """Base for frozen, validated parameter sets whose fields are all floats made by :func:`param`."""

    section: ClassVar[str] = "params"

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            name = f"{self.section}.{f.name}"
            value = getattr(self, f.name)
            kind = f.metadata.get("kind")
            if kind == "bool":
                if not isinstance(value, bool):
                    raise ParameterError(name, value, "true or false")
            elif kind == "int":
                lo, hi = f.metadata["lo"], f.metadata["hi"]
                if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not lo <= value <= hi:
                    raise ParameterError(name, value, f"an integer in [{lo}, {hi}]")
                object.__setattr__(self, f.name, int(value))
            elif kind == "choice":
                if value not in f.metadata["choices"]:
                    raise ParameterError(name, value, "one of " + ", ".join(map(repr, f.metadata["choices"])))
            elif "lo" in f.metadata:
                object.__setattr__(self, f.name, check_value(name, value, f.metadata))

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    def to_dict(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


@dataclass(frozen=True, kw_only=True)
class Gripper(Params):
    """The reference gripper: DC motor, rack and pinion, force sensor (spec §3).

    Defaults are the spec's reference gripper (a 24 V, 20 W graphite-brush motor class).
    """

    section: ClassVar[str] = "gripper"

    A_m: float = param(1.0, "V/V", doc="amplifier gain")
    R_a: float = param(2.32, "ohm", doc="armature resistance")
    k_t: float = param(0.0234, "N*m/A", doc="torque constant")
    k_e: float = param(0.0234, "V*s/rad", doc="back-EMF constant")
    J_m: float = param(1.13e-6, "kg*m^2", doc="motor and gearhead inertia")
    B_m: float = param(0.0, "N*m*s/rad", lo_open=False, doc="motor viscous friction")
    n: float = param(10.0, "1", doc="gear reduction ratio")
    r: float = param(0.01, "m", doc="pinion radius")
    m_r: float = param(0.3, "kg", doc="effective moving mass of the finger")
    b_r: float = param(5.0, "N*s/m", lo_open=False, doc="finger viscous damping")
    k_s: float = param(5e4, "N/m", hi=1e9, doc="force-sensor stiffness (up to a stiff piezo sensor)")
    b_s: float = param(
        20.0,
        "N*s/m",
        doc="force-sensor damping",
        why_lo="b_s = 0 gives the plant relative degree 2, so the equivalent control (29) is undefined",
    )
    # Issue #13: used by the hybrid contact plant (gripforce.plant.hybrid); the linear plant of spec §2 neglects them.
    L_a: float = param(0.0, "H", lo_open=False, doc="armature inductance; 0 = neglected (spec §3)")
    i_max: float = param(0.0, "A", lo_open=False, doc="amplifier current limit |i_a| <= i_max; 0 = no limit")
    counts_per_rev: int = integer(0, "1/rev", lo=0, hi=2**31 - 1,
                                  doc="encoder counts per motor revolution; 0 = no encoder")

    # Lumped quantities at the finger (spec §2).
    @property
    def M(self) -> float:
        """Lumped mass at the finger, ``m_r + (n/r)^2 J_m`` [kg]."""
        return self.m_r + (self.n / self.r) ** 2 * self.J_m

    @property
    def B(self) -> float:
        """Lumped damping at the finger, ``b_r + (n/r)^2 (B_m + k_t k_e / R_a)`` [N*s/m]."""
        return self.b_r + (self.n / self.r) ** 2 * (self.B_m + self.k_t * self.k_e / self.R_a)

    @property
    def B_e(self) -> float:
        """Back-EMF part of ``B``, ``(n/r)^2 k_t k_e / R_a`` [N*s/m] (the part the armature inductance lags)."""
        return (self.n / self.r) ** 2 * self.k_t * self.k_e / self.R_a

    @property
    def K_u(self) -> float:
        """Stall force per volt, ``A_m n k_t / (r R_a)`` [N/V]; also the plant's DC gain."""
        return self.A_m * self.n * self.k_t / (self.r * self.R_a)

    @property
    def hf_gain(self) -> float:
        """Markov parameter ``C_p B_p = K_u b_s / M`` [N/(V*s)]; workpiece-independent."""
        return self.K_u * self.b_s / self.M


@dataclass(frozen=True, kw_only=True)
class Workpiece(Params):
    """The grasped workpiece: mass, spring and damper (spec §2). Defaults are the soft workpiece."""

    section: ClassVar[str] = "workpiece"

    # Physical ranges: from a milligram to a tonne, from a foam far softer than any sensor to a steel block in a
    # stiff fixture. The floor on k_w also keeps k_s + k_w distinct from k_s in double precision for every
    # sensor stiffness in its domain (at k_w = 1e-12 N/m the plant matrix is singular with the reference sensor).
    m_w: float = param(0.1, "kg", lo=1e-6, lo_open=False, hi=1e3, doc="effective moving mass")
    k_w: float = param(500.0, "N/m", lo=1e-3, lo_open=False, hi=1e9, doc="stiffness")
    b_w: float = param(100.0, "N*s/m", lo_open=False, hi=1e6, doc="damping")

    @classmethod
    def soft(cls) -> Workpiece:
        """The paper's soft workpiece: k_w = 500 N/m, b_w = 100 N*s/m, m_w = 0.1 kg."""
        return SOFT

    @classmethod
    def hard(cls) -> Workpiece:
        """The paper's hard workpiece: k_w = 5000 N/m, b_w = 100 N*s/m, m_w = 0.1 kg."""
        return HARD


@dataclass(frozen=True, kw_only=True)
class Box:
    """The known range of the unknown workpiece parameters [N/m] and [N*s/m] (paper §2, §5)."""

    k_w_min: float = 100.0
    k_w_max: float = 1e4
    b_w_min: float = 100.0
    b_w_max: float = 1000.0

    def __post_init__(self) -> None:
        # The box holds workpieces: its bounds lie in the workpiece's domains (so every Monte Carlo sample does).
        meta = {f.name: f.metadata for f in dataclasses.fields(Workpiece)}
        for name in ("k_w_min", "k_w_max", "b_w_min", "b_w_max"):
            object.__setattr__(self, name, check_value(f"box.{name}", getattr(self, name), meta[name[:3]]))
        if not self.k_w_min <= self.k_w_max:
            raise ParameterError("box.k_w_max", self.k_w_max, f">= k_w_min = {self.k_w_min:g} N/m")
        if not self.b_w_min <= self.b_w_max:
            raise ParameterError("box.b_w_max", self.b_w_max, f">= b_w_min = {self.b_w_min:g} N*s/m")

    def corners(self) -> list[Workpiece]:
        """The four corners of the box, with the default mass."""
        return [
            Workpiece(k_w=k, b_w=b)
            for k in (self.k_w_min, self.k_w_max)
            for b in (self.b_w_min, self.b_w_max)
        ]

    def contains(self, wp: Workpiece) -> bool:
        return self.k_w_min <= wp.k_w <= self.k_w_max and self.b_w_min <= wp.b_w <= self.b_w_max


SOFT = Workpiece(m_w=0.1, k_w=500.0, b_w=100.0)
HARD = Workpiece(m_w=0.1, k_w=5000.0, b_w=100.0)
KNOWN_BOX = Box()
