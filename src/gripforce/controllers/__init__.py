"""Force controllers: ``vss``, ``vss-ao``, ``vss-bl``, ``sta``, ``pi`` and ``admittance`` (spec §5).

Each controller is a discrete-time algorithm with frozen configuration (a dataclass below, gains in SI units)
and explicit state; one step maps the measured force, the reference and the estimator output to a voltage.
The sliding surface of the VSS family is ``s = c * integral(e0) + e0`` with ``e0 = y_d - y`` [N], started on
the surface (``s = 0`` at the first closed-loop sample).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from gripforce.canonical import DEFAULT_LAMBDAS
from gripforce.controllers import _kernel as K
from gripforce.errors import ConfigError
from gripforce.params import Gripper, Params, flag, param
from gripforce.plant import hold_weights, zoh

__all__ = [
    "CONTROLLERS",
    "AdmittanceConfig",
    "ControllerConfig",
    "PIConfig",
    "STAConfig",
    "VSSAOConfig",
    "VSSBLConfig",
    "VSSConfig",
    "build_controller",
    "config_for",
]


@dataclass(frozen=True, kw_only=True)
class ControllerConfig(Params):
    """Base of the controller configurations."""

    section: ClassVar[str] = "controller"
    uses_estimator: ClassVar[bool] = False


@dataclass(frozen=True, kw_only=True)
class VSSConfig(ControllerConfig):
    """Switching VSS without observer (paper Fig. 3): ``u = (psi1 |y| + psi5 |e0| + k_f) sgn(s)``.

    Sliding needs ``psi1 > 1/K_u`` and ``psi5 > c/b1`` (spec §5).
    """

    section: ClassVar[str] = "controller.vss"

    c: float = param(20.0, "1/s", doc="sliding-surface gain")
    psi1: float = param(0.15, "V/N", lo_open=False, doc="switching gain on |y|")
    psi5: float = param(0.2, "V/N", lo_open=False, doc="switching gain on |e0|")
    k_f: float = param(1.0, "V", lo_open=False, doc="constant switching gain")


@dataclass(frozen=True, kw_only=True)
class VSSBLConfig(VSSConfig):
    """:class:`VSSConfig` with the sign replaced by the boundary layer ``sat(s/phi)`` (smooth, no chattering)."""

    section: ClassVar[str] = "controller.vss-bl"

    phi: float = param(0.5, "N", doc="boundary-layer width")


@dataclass(frozen=True, kw_only=True)
class VSSAOConfig(ControllerConfig):
    """VSS with the observer (paper Fig. 4): ``u = u_eq + Delta u`` (eqs 28–32, spec §5).

    ``u_eq = (c e0 + dy_d/dt - ahat1 y - xhat2 - xhat3 - xhat4) / bhat1`` and
    ``Delta u = (psi1 |y| + psi2 |xhat2| + psi3 |xhat3| + psi4 |xhat4| + psi5 |e0| + k_f) sgn(s)``, which is
    the paper's ``psi_j = +-psi_bar_j`` switching written out.
    """

    section: ClassVar[str] = "controller.vss-ao"
    uses_estimator: ClassVar[bool] = True

    c: float = param(20.0, "1/s", doc="sliding-surface gain")
    psi1: float = param(0.002, "V/N", lo_open=False, doc="switching gain on |y|")
    psi2: float = param(0.0, "V/N", lo_open=False, doc="switching gain on |xhat2|")
    psi3: float = param(0.0, "V/N", lo_open=False, doc="switching gain on |xhat3|")
    psi4: float = param(0.0, "V/N", lo_open=False, doc="switching gain on |xhat4|")
    psi5: float = param(0.005, "V/N", lo_open=False, doc="switching gain on |e0|")
    k_f: float = param(0.02, "V", lo_open=False, doc="constant switching gain")
    fix_b1: bool = flag(True, "use the known bhat1 = C_p B_p = K_u b_s / M instead of the estimate")
    b1_floor: float = param(10.0, "N/(V*s)", doc="projection floor on the estimated bhat1")


@dataclass(frozen=True, kw_only=True)
class STAConfig(ControllerConfig):
    """Super-twisting: ``u = k1 |s|^(1/2) sgn(s) + v``, ``dv/dt = k2 sgn(s)``, ``v(0) = y_d/K_u``."""

    section: ClassVar[str] = "controller.sta"

    c: float = param(20.0, "1/s", doc="sliding-surface gain")
    k1: float = param(0.6, "V/N^0.5", doc="proportional-root gain")
    k2: float = param(30.0, "V/s", doc="integral switching gain")


@dataclass(frozen=True, kw_only=True)
class PIConfig(ControllerConfig):
    """Explicit PI force control: ``u = k_p e0 + k_i integral(e0)``, started bumpless.

    The integral starts at the static input of the force measured at the first closed-loop sample
    (``y/K_u``, since ``G(0) = K_u``), so the command does not jump. Tuning rule: ``k_p = 2/K_u`` and
    ``k_i = omega_i/K_u`` with ``omega_i = 80 rad/s``, the best pair of a grid search over the known box's
    corners (worst overshoot 5.7 %, worst 2 % settling 0.61 s on the reference gripper). No fixed PI is both
    fast on the softest and well damped on the hardest workpiece: the soft workpiece's slow pole-zero pair
    (-1.5 and -5 rad/s at k_w = 500) leaves a slow tail.
    """

    section: ClassVar[str] = "controller.pi"

    k_p: float = param(0.2, "V/N", lo_open=False, doc="proportional gain")
    k_i: float = param(8.0, "V/(N*s)", lo_open=False, doc="integral gain")


@dataclass(frozen=True, kw_only=True)
class AdmittanceConfig(ControllerConfig):
    """Damping (admittance) control: the force error commands a finger velocity ``v = (y_d - y)/b_d``.

    The finger obeys ``M dv/dt + B v = K_u u - F``, so the voltage that holds velocity ``v`` against the
    measured force is ``u = y/K_u + (B/(K_u b_d)) e0``. The force then approaches ``y_d`` with a time
    constant of about ``b_d/k_w``: fast on hard, slow on soft workpieces, which is why damping control needs
    its gain tuned to the workpiece.
    """

    section: ClassVar[str] = "controller.admittance"

    b_d: float = param(250.0, "N*s/m", doc="desired damping")


@dataclass(frozen=True, kw_only=True)
class OnlineConfig(ControllerConfig):
    """Online VSS with the observer: super-twisting sliding mode plus a reference-model equivalent control.

    ``u = u_ff + k1 |s|^(1/2) sgn(s) + v``, ``dv/dt = k2 sgn(s)``, on the surface ``s = c integral(e0) + e0``.
    ``u_ff`` is the paper's equivalent control (29) evaluated on the estimated model driven along the sliding
    dynamics ``dy_r/dt = c (y_d - y_r)``, not on the measured force: it carries the nominal input without
    amplifying sensor noise and without closing a plant inversion inside the loop. Meant to run with the
    estimator adapting from t = 0 (``protocol.adapt_during_force``). See docs/beyond-the-paper.md.
    """

    section: ClassVar[str] = "controller.vss-ao-online"
    uses_estimator: ClassVar[bool] = True

    c: float = param(20.0, "1/s", doc="sliding-surface gain")
    k1: float = param(0.6, "V/N^0.5", lo_open=False, doc="super-twisting proportional-root gain")
    k2: float = param(30.0, "V/s", lo_open=False, doc="super-twisting integral gain")
    k1_trusted: float = param(0.05, "V/N^0.5", lo_open=False, doc="k1 once the estimate is trusted")
    k2_trusted: float = param(1.0, "V/s", lo_open=False, doc="k2 once the estimate is trusted")
    beta: float = param(1.0, "1", lo_open=False, hi=1.0, hi_open=False,
                        doc="weight of the reference-model equivalent control (0: plain super-twisting)")
    fix_b1: bool = flag(True, "use the known bhat1 = C_p B_p")
    b1_floor: float = param(10.0, "N/(V*s)", doc="projection floor on the estimated bhat1")


_CONFIGS: dict[str, type[ControllerConfig]] = {
    "vss": VSSConfig,
    "vss-ao": VSSAOConfig,
    "vss-bl": VSSBLConfig,
    "sta": STAConfig,
    "pi": PIConfig,
    "admittance": AdmittanceConfig,
    "vss-ao-online": OnlineConfig,
}
CONTROLLERS: tuple[str, ...] = tuple(_CONFIGS)
"""Valid controller names."""

_KINDS = {"vss": K.VSS, "vss-ao": K.VSS_AO, "vss-bl": K.VSS_BL, "sta": K.STA, "pi": K.PI,
          "admittance": K.ADMITTANCE, "vss-ao-online": K.ONLINE}


def check_name(name: str) -> str:
    if name not in _CONFIGS:
        raise ConfigError(f"unknown controller {name!r}; valid controllers: {', '.join(CONTROLLERS)}")
    return name


def config_for(name: str, **overrides: object) -> ControllerConfig:
    """Default configuration of controller ``name`` with keyword overrides."""
    return dataclasses.replace(_CONFIGS[check_name(name)](), **overrides)


def config_type(name: str) -> type[ControllerConfig]:
    return _CONFIGS[check_name(name)]


def build_controller(name: str, config: ControllerConfig | None, gripper: Gripper, sample_period_s: float,
                     lambdas: tuple[float, float, float] = DEFAULT_LAMBDAS) -> tuple[int, np.ndarray, np.ndarray]:
    """``(kind, cp, cs0)`` for the kernels; ``lambdas`` are the estimator's canonical-form poles [1/s]."""
    cls = config_type(name)
    cfg = config if config is not None else cls()
    if type(cfg) is not cls:
        raise ConfigError(f"controller {name!r} needs a {cls.__name__}, got {type(cfg).__name__}")
    cp = np.zeros(K.C_N)
    cp[K.C_TS] = sample_period_s
    cp[K.C_KU] = gripper.K_u
    for fname, off in (("c", K.C_C), ("psi1", K.C_PSI1), ("psi2", K.C_PSI2), ("psi3", K.C_PSI3),
                       ("psi4", K.C_PSI4), ("psi5", K.C_PSI5), ("k_f", K.C_KF), ("phi", K.C_PHI),
                       ("k1", K.C_K1), ("k2", K.C_K2), ("k_p", K.C_KP), ("k_i", K.C_KI), ("b1_floor", K.C_B1FLOOR)):
        if hasattr(cfg, fname):
            cp[off] = getattr(cfg, fname)
    if isinstance(cfg, (VSSAOConfig, OnlineConfig)) and cfg.fix_b1:
        cp[K.C_B1] = gripper.hf_gain
    if isinstance(cfg, OnlineConfig):
        cp[K.C_BETA] = cfg.beta
        cp[K.C_ECT] = math.exp(-cfg.c * sample_period_s)
        for i, lam in enumerate(lambdas):
            phi, g0, g1, _ = hold_weights(np.array([[-lam]]), np.array([1.0]), sample_period_s)
            cp[K.C_RPHI + i] = phi[0, 0]
            cp[K.C_RG0 + i] = g0[0]
            cp[K.C_RG1 + i] = g1[0]
            cp[K.C_RH + i] = zoh(np.array([[-lam]]), np.array([1.0]), sample_period_s)[1][0]
        cp[K.C_K1C] = cfg.k1_trusted
        cp[K.C_K2C] = cfg.k2_trusted
    if isinstance(cfg, AdmittanceConfig):
        cp[K.C_KA] = gripper.B / (gripper.K_u * cfg.b_d)
    cs0 = np.zeros(K.CS_N)
    cs0[K.CS_UEQ] = np.nan
    return _KINDS[name], cp, cs0
