"""Force controllers (spec §5 and beyond), one module each, listed by the registry.

Each controller is a discrete-time algorithm with a frozen configuration (gains in SI units) and explicit state;
one step maps the measured force, the reference and the estimator's output to a voltage. The sliding surface of
the VSS family is ``s = c * integral(e0) + e0`` with ``e0 = y_d - y`` [N], started on the surface (``s = 0`` at the
first closed-loop sample). :func:`names` lists them; :func:`summary` says which to use when.

A new controller is one module that declares its configuration, layouts, ``pack`` and compiled ``step`` and calls
:func:`register`; nothing else changes.
"""

from __future__ import annotations

import dataclasses
import importlib
from typing import Any

from gripforce import registry
from gripforce.controllers.base import OUTPUT, ControllerConfig, register, sgn

# The built-ins register on import, in this (display) order.
_BUILTINS = tuple(importlib.import_module(f"gripforce.controllers.{m}")
                  for m in ("vss", "vss_ao", "vss_bl", "sta", "pi", "admittance", "online"))
vss, vss_ao, vss_bl, sta, pi, admittance, online = _BUILTINS

VSSConfig = vss.VSSConfig
VSSAOConfig = vss_ao.VSSAOConfig
VSSBLConfig = vss_bl.VSSBLConfig
STAConfig = sta.STAConfig
PIConfig = pi.PIConfig
AdmittanceConfig = admittance.AdmittanceConfig
OnlineConfig = online.OnlineConfig

RECOMMENDED = "vss-ao-online"
"""The controller the docs recommend for a user who does not know their workpiece."""

__all__ = [
    "OUTPUT",
    "RECOMMENDED",
    "ControllerConfig",
    "config_type",
    "make",
    "names",
    "register",
    "sgn",
    "summary",
    *(m.SPEC.config.__name__ for m in _BUILTINS),
]


def names() -> tuple[str, ...]:
    """The registered controller names."""
    return registry.names("controller")


def config_type(name: str) -> type:
    """The configuration class of controller ``name`` (:class:`ConfigError` naming the valid ones if unknown)."""
    return registry.get("controller", name).config


def check_name(name: str) -> str:
    """``name`` if it is a registered controller, else :class:`ConfigError`."""
    registry.get("controller", name)
    return name


def make(name: str, **overrides: Any) -> Any:
    """The default configuration of controller ``name`` with keyword overrides (validated)."""
    return dataclasses.replace(config_type(name)(), **overrides)


def summary(name: str) -> str:
    """One line on what controller ``name`` is and when to use it."""
    return registry.get("controller", name).summary


def __getattr__(attr: str) -> Any:
    # CONTROLLERS stays in step with the registry (plug-ins included).
    if attr == "CONTROLLERS":
        return names()
    raise AttributeError(f"module 'gripforce.controllers' has no attribute {attr!r}")
