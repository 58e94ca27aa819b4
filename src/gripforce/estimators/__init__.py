"""Online estimators of the unknown workpiece (spec §4): ``paper``, ``rls`` and ``physical`` (the default).

Each estimator is a discrete-time algorithm that sees only the samples ``y[k]`` [N] and the held input
``u[k]`` [V] at period ``Ts`` [s]. It is built from frozen configuration; its state is a flat vector kept
apart from it (so the same step code runs in the batch simulator, the real-time runner and generated C).

>>> from gripforce.estimators import Estimator
>>> est = Estimator.create("physical", sample_period_s=1e-4)
>>> est.update(u=0.5, y=0.0)  # one sample: force now, input held until the next sample
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from gripforce.canonical import DEFAULT_LAMBDAS, canonical_from_workpiece, check_lambdas
from gripforce.errors import ConfigError, ParameterError
from gripforce.estimators import _kernel as K
from gripforce.params import KNOWN_BOX, Gripper, Params, Workpiece, flag, param
from gripforce.plant import hold_weights, zoh

__all__ = [
    "ESTIMATORS",
    "Estimator",
    "EstimatorConfig",
    "EstimatorSpec",
    "PaperConfig",
    "PhysicalConfig",
    "RLSConfig",
    "build_estimator",
    "excitation_scale",
]

ESTIMATORS = ("paper", "rls", "physical")
"""Valid estimator names."""

NOMINAL_WORKPIECE = Workpiece(m_w=0.1, k_w=1000.0, b_w=math.sqrt(100.0 * 1000.0))
"""Log-centre of the known box: the initial estimate and the scaling point."""


@dataclass(frozen=True, kw_only=True)
class EstimatorConfig(Params):
    """Settings shared by every estimator: the canonical filter bank (spec §4.1–4.2)."""

    section: ClassVar[str] = "estimator"

    lambda1: float = param(200.0, "1/s", doc="observer pole lambda_1")
    lambda2: float = param(DEFAULT_LAMBDAS[0], "1/s", doc="canonical-form pole lambda_2")
    lambda3: float = param(DEFAULT_LAMBDAS[1], "1/s", doc="canonical-form pole lambda_3")
    lambda4: float = param(DEFAULT_LAMBDAS[2], "1/s", doc="canonical-form pole lambda_4")
    b1_floor: float = param(10.0, "N/(V*s)", lo_open=False, doc="projection floor on bhat_1")
    confidence_from: float = param(1.0, "1", doc="scaled covariance at which the confidence starts to rise, "
                                   "at Ts = 1e-4 s (the thresholds scale with Ts: fewer samples, less information)")
    confidence_full: float = param(0.03, "1", doc="scaled covariance at which the confidence is 1, at Ts = 1e-4 s")
    consistency_ok_N: float = param(0.1, "N", doc="observer-error bias below which the model is consistent, at "
                                    "Ts = 1e-4 s (scaled with Ts: the observer's own sampling error grows with it)")
    consistency_bad_N: float = param(1.0, "N",
                                     doc="observer-error bias above which the confidence is 0, at Ts = 1e-4 s")
    consistency_tau_s: float = param(0.02, "s", doc="time constant of the low-passed observer error")

    def __post_init__(self) -> None:
        super().__post_init__()
        check_lambdas((self.lambda2, self.lambda3, self.lambda4))
        if not self.consistency_ok_N < self.consistency_bad_N:
            raise ParameterError(f"{self.section}.consistency_bad_N", self.consistency_bad_N,
                                 f"> consistency_ok_N = {self.consistency_ok_N:g} N")
        if not self.confidence_full < self.confidence_from:
            raise ParameterError(f"{self.section}.confidence_full", self.confidence_full,
                                 f"(0, confidence_from = {self.confidence_from:g})")
        if self.lambda1 in (self.lambda2, self.lambda3, self.lambda4):
            raise ParameterError(f"{self.section}.lambda1", self.lambda1, "(0, inf) 1/s, distinct from lambda2..4")

    @property
    def lambdas(self) -> tuple[float, float, float]:
        return (self.lambda2, self.lambda3, self.lambda4)


@dataclass(frozen=True, kw_only=True)
class PaperConfig(EstimatorConfig):
    """The paper's gradient law (20), with the corrections of spec §4.2.

    ``Gamma_j = gamma * |theta_nom_j| / (omega_nom_j * Y_nom)``: the adaptation rate of each parameter,
    relative to its nominal size, is ``gamma`` times the normalised error.
    """

    section: ClassVar[str] = "estimator.paper"

    gamma: float = param(1000.0, "1/s", doc="normalised adaptation gain")
    deadzone_N: float = param(0.0, "N", lo_open=False, doc="no adaptation while |e1| is below this")
    sigma_per_s: float = param(0.0, "1/s", lo_open=False, doc="sigma-modification leakage towards theta_nom")


@dataclass(frozen=True, kw_only=True)
class RLSConfig(EstimatorConfig):
    """Least squares on the paper's 8-parameter regression, in coordinates scaled by a nominal theta."""

    section: ClassVar[str] = "estimator.rls"

    forgetting: float = param(1.0, "1", hi=1.0, hi_open=False, doc="forgetting factor per sample")
    p0: float = param(1e6, "1", doc="initial covariance (scaled coordinates)")
    p_max: float = param(1e9, "1", doc="bound on trace(P)")
    p_min: float = param(0.0, "1", lo_open=False, doc="floor on diag(P)")
    estimate_b1: bool = flag(False, "also estimate bhat_1 (else fixed at its known value C_p B_p)")


@dataclass(frozen=True, kw_only=True)
class PhysicalConfig(EstimatorConfig):
    """The 3-parameter physical regression in ``(m_w, b_w, k_w)`` (spec §4.3), the default estimator."""

    section: ClassVar[str] = "estimator.physical"

    canonical_refresh_s: float = param(1e-3, "s", doc="period of the canonical-theta refresh while adapting "
                                       "(at least every sample)")
    lambda_f: float = param(50.0, "1/s", doc="pole of the 5th-order regression filter 1/(s + lambda_f)^5")
    forgetting: float = param(1.0, "1", hi=1.0, hi_open=False, doc="forgetting factor per sample")
    p0: float = param(1e4, "1", doc="initial covariance (scaled coordinates)")
    m_w_min: float = param(0.01, "kg", doc="projection range of m_w, lower")
    m_w_max: float = param(1.0, "kg", doc="projection range of m_w, upper")
    k_w_min: float = param(KNOWN_BOX.k_w_min, "N/m", doc="known box, k_w lower bound")
    k_w_max: float = param(KNOWN_BOX.k_w_max, "N/m", doc="known box, k_w upper bound")
    b_w_min: float = param(KNOWN_BOX.b_w_min, "N*s/m", doc="known box, b_w lower bound")
    b_w_max: float = param(KNOWN_BOX.b_w_max, "N*s/m", doc="known box, b_w upper bound")

    def __post_init__(self) -> None:
        super().__post_init__()
        for lo, hi, unit in (("m_w_min", "m_w_max", "kg"), ("k_w_min", "k_w_max", "N/m"),
                             ("b_w_min", "b_w_max", "N*s/m")):
            if getattr(self, lo) > getattr(self, hi):
                raise ParameterError(f"{self.section}.{hi}", getattr(self, hi),
                                     f">= {lo} = {getattr(self, lo):g} {unit}")


CONFIG_TYPES: dict[str, type[EstimatorConfig]] = {"paper": PaperConfig, "rls": RLSConfig, "physical": PhysicalConfig}


def excitation_scale(transfer: Any, sample_freqs_Hz: np.ndarray, amplitude_V: float) -> float:
    """RMS of ``transfer(s) u`` for a multisine of the given frequencies and amplitude per sine."""
    s = 2j * np.pi * np.asarray(sample_freqs_Hz)
    return float(np.sqrt(np.sum(np.abs(transfer(s)) ** 2) * amplitude_V**2 / 2.0))


# The reference multisine's frequencies and amplitude (spec §6) set the signal scales of the regressions.
_REF_FREQS_HZ = np.array([0.7, 2.3, 6.1, 15.7, 41.0, 107.0])
_REF_AMP_V = 0.12


@dataclass(frozen=True)
class EstimatorSpec:
    """A built estimator: its kind, configuration vector and initial state, ready for the kernels."""

    name: str
    kind: int
    params: np.ndarray
    state0: np.ndarray
    config: EstimatorConfig
    gripper: Gripper
    sample_period_s: float


def _chain_regression_map(g: Gripper, lam_f: float) -> np.ndarray:
    """4x10 map from the DC-normalised chain states to ``(z, phi_m, phi_b, phi_k)`` (spec §4.3).

    Chain state ``c_j = lam_f^j F/(s + lam_f)^j`` (j = 1..5), likewise for u. ``s^k/(s + lam_f)^5`` is
    ``sum_i C(k, i) (-lam_f)^(k-i) (s + lam_f)^(i-5)``, because ``s = (s + lam_f) - lam_f``.
    """

    def row(poly: np.ndarray) -> np.ndarray:
        out = np.zeros(5)
        deg = len(poly) - 1
        for p_idx, coef in enumerate(poly):
            k = deg - p_idx  # power of s
            for i in range(k + 1):
                j = 5 - i  # chain index of (s + lam_f)^-(5 - i)
                out[j - 1] += coef * math.comb(k, i) * (-lam_f) ** (k - i) / lam_f**j
        return out

    q_f = np.array([g.M, g.B + g.b_s, g.k_s])
    q_u = -g.K_u * np.array([g.b_s, g.k_s])
    z_f = -np.polymul([g.M, g.B, 0.0], [g.b_s, g.k_s])
    rmap = np.zeros((4, 10))
    rmap[0, :5] = row(z_f)
    for r, shift in ((1, 2), (2, 1), (3, 0)):
        rmap[r, :5] = row(np.concatenate([q_f, np.zeros(shift)]))
        rmap[r, 5:] = row(np.concatenate([q_u, np.zeros(shift)]))
    return rmap


def build_estimator(
    name: str,
    *,
    gripper: Gripper | None = None,
    sample_period_s: float = 1e-4,
    config: EstimatorConfig | None = None,
) -> EstimatorSpec:
    """Build the configuration vector and initial state of estimator ``name`` for a gripper and a period."""
    if isinstance(sample_period_s, bool) or not isinstance(sample_period_s, (int, float)):
        raise ParameterError("sample_period_s", sample_period_s, "(0, inf) s")
    if not isinstance(name, str):
        raise ConfigError(f"estimator name must be a str, got {type(name).__name__}")
    if gripper is not None and not isinstance(gripper, Gripper):
        raise ConfigError(f"gripper must be a gripforce.params.Gripper, got {type(gripper).__name__}")
    if config is not None and not isinstance(config, EstimatorConfig):
        raise ConfigError(f"config must be an EstimatorConfig, got {type(config).__name__}")
    spec = _build_cached(name, gripper if gripper is not None else Gripper(), float(sample_period_s), config)
    # The cache shares one spec: hand out copies of its arrays.
    return dataclasses.replace(spec, params=spec.params.copy(), state0=spec.state0.copy())


@functools.lru_cache(maxsize=256)
def _build_cached(name: str, gripper: Gripper, sample_period_s: float, config: EstimatorConfig | None
                  ) -> EstimatorSpec:
    if name not in CONFIG_TYPES:
        raise ConfigError(f"unknown estimator {name!r}; valid estimators: {', '.join(ESTIMATORS)}")
    cfg = config if config is not None else CONFIG_TYPES[name]()
    if not isinstance(cfg, CONFIG_TYPES[name]):
        raise ConfigError(f"estimator {name!r} needs a {CONFIG_TYPES[name].__name__}, got {type(cfg).__name__}")
    g = gripper if gripper is not None else Gripper()
    Ts = float(sample_period_s)
    if not (math.isfinite(Ts) and Ts > 0):
        raise ParameterError("sample_period_s", sample_period_s, "(0, inf) s")
    lam = np.array([cfg.lambda1, *cfg.lambdas])
    kind = {"paper": K.PAPER, "rls": K.RLS, "physical": K.PHYSICAL}[name]
    n_ep = {K.PAPER: K.P_PAPER_N, K.RLS: K.P_RLS_N, K.PHYSICAL: K.P_PHY_N}[kind]
    n_es = {K.PAPER: K.S_NCOMMON, K.RLS: K.S_RLS_N, K.PHYSICAL: K.S_PHY_N}[kind]
    ep = np.zeros(n_ep)
    ep[K.P_LAM:K.P_LAM + 4] = lam
    for j, lj in enumerate(lam):
        phi, g0, g1, gc = hold_weights(np.array([[-lj]]), np.array([1.0]), Ts)
        ep[K.P_PHI + j] = phi[0, 0]
        ep[K.P_G0 + j] = g0[0]
        ep[K.P_G1 + j] = g1[0]
        ep[K.P_GC + j] = gc[0]
        ep[K.P_H + j] = zoh(np.array([[-lj]]), np.array([1.0]), Ts)[1][0]
    nominal = NOMINAL_WORKPIECE
    if isinstance(cfg, PhysicalConfig):
        # The initial estimate and scaling point: the centre (geometric where it can be) of the configured box.
        def centre(lo: float, hi: float) -> float:
            return math.sqrt(lo * hi) if lo > 0 else 0.5 * (lo + hi)

        nominal = Workpiece(m_w=min(max(NOMINAL_WORKPIECE.m_w, cfg.m_w_min), cfg.m_w_max),
                            k_w=centre(cfg.k_w_min, cfg.k_w_max), b_w=centre(cfg.b_w_min, cfg.b_w_max))
    a_nom, b_nom = canonical_from_workpiece(g, nominal, cfg.lambdas)
    th_nom = np.concatenate([a_nom, b_nom])
    ep[K.P_THNOM:K.P_THNOM + 8] = th_nom
    ep[K.P_B1FLOOR] = cfg.b1_floor
    ep[K.P_HFGAIN] = g.hf_gain
    ep[K.P_TS] = Ts
    ep[K.P_INVD:K.P_INVD + 3] = 1.0 / (lam[0] - lam[1:])
    ep[K.P_CONF0] = math.log10(cfg.confidence_from * Ts / 1e-4)
    ep[K.P_CONF1] = math.log10(cfg.confidence_full * Ts / 1e-4)
    ep[K.P_CONFL0] = 10.0 ** ep[K.P_CONF0]
    ep[K.P_CONFL1] = 10.0 ** ep[K.P_CONF1]
    ep[K.P_E1A] = -math.expm1(-Ts / cfg.consistency_tau_s)
    ep[K.P_E1OK] = cfg.consistency_ok_N * Ts / 1e-4
    ep[K.P_E1BAD] = cfg.consistency_bad_N * Ts / 1e-4

    # Signal scales under the reference excitation, from the nominal plant's frequency response.
    from gripforce.plant import Plant

    num, den = Plant(gripper=g, workpiece=nominal).tf

    def G(s: np.ndarray) -> np.ndarray:
        return np.polyval(num, s) / np.polyval(den, s)

    y_scale = excitation_scale(lambda s: s / (s + lam[0]) * G(s), _REF_FREQS_HZ, _REF_AMP_V)

    es = np.zeros(n_es)
    es[K.S_THETA:K.S_THETA + 8] = th_nom
    es[K.S_WP:K.S_WP + 3] = np.nan
    # The gradient law has no covariance: it reports full confidence; least squares starts at none.
    es[K.S_CONF] = 1.0 if kind == K.PAPER else 0.0
    if kind == K.PAPER:
        assert isinstance(cfg, PaperConfig)
        u_nom = 0.5
        y_nom = g.K_u * u_nom
        om_nom = np.array([y_nom, *(y_nom / lam[1:]), u_nom, *(u_nom / lam[1:])])
        ep[K.P_GAMMA:K.P_GAMMA + 8] = cfg.gamma * np.abs(th_nom) / (om_nom * y_nom)
        ep[K.P_DEADZONE] = cfg.deadzone_N
        ep[K.P_SIGMA] = cfg.sigma_per_s
    elif kind == K.RLS:
        assert isinstance(cfg, RLSConfig)
        ep[K.P_RLS_FORGET] = cfg.forgetting
        ep[K.P_RLS_PMAX] = cfg.p_max
        ep[K.P_RLS_PMIN] = cfg.p_min
        ep[K.P_RLS_P0] = cfg.p0
        ep[K.P_RLS_INVZ] = 1.0 / y_scale
        es[K.S_RLS_VARTHETA:K.S_RLS_VARTHETA + 8] = 1.0
        p_init = cfg.p0 * np.eye(8)
        if not cfg.estimate_b1:
            # theta_nom's b1 is the known C_p B_p exactly; a zero row and column keep RLS from moving it.
            p_init[4, 4] = 0.0
        es[K.S_RLS_P:K.S_RLS_P + 64] = p_init.ravel()
    else:
        assert isinstance(cfg, PhysicalConfig)
        lf = cfg.lambda_f
        ep[K.P_PHY_GRIP:K.P_PHY_GRIP + 5] = [g.M, g.B, g.K_u, g.k_s, g.b_s]
        ep[K.P_PHY_LO:K.P_PHY_LO + 3] = [cfg.m_w_min, cfg.b_w_min, cfg.k_w_min]
        ep[K.P_PHY_HI:K.P_PHY_HI + 3] = [cfg.m_w_max, cfg.b_w_max, cfg.k_w_max]
        wp_nom = np.array([nominal.m_w, nominal.b_w, nominal.k_w])
        ep[K.P_PHY_NOM:K.P_PHY_NOM + 3] = wp_nom
        ep[K.P_PHY_FORGET] = cfg.forgetting
        ep[K.P_PHY_P0] = cfg.p0
        # Jordan chain d c_j/dt = -lf c_j + lf c_{j-1}, c_0 = input: DC gain 1 per section.
        A = -lf * np.eye(5) + lf * np.eye(5, k=-1)
        Bv = np.zeros(5)
        Bv[0] = lf
        af, g0, g1, gc = hold_weights(A, Bv, Ts)
        au, hu = zoh(A, Bv, Ts)
        ep[K.P_PHY_AF:K.P_PHY_AF + 25] = np.tril(af).ravel()
        ep[K.P_PHY_G0:K.P_PHY_G0 + 5] = g0
        ep[K.P_PHY_G1:K.P_PHY_G1 + 5] = g1
        ep[K.P_PHY_GC:K.P_PHY_GC + 5] = gc
        ep[K.P_PHY_AU:K.P_PHY_AU + 25] = np.tril(au).ravel()
        ep[K.P_PHY_HU:K.P_PHY_HU + 5] = hu
        rmap = _chain_regression_map(g, lf)
        ep[K.P_PHY_R:K.P_PHY_R + 40] = rmap.ravel()
        ep[K.P_PHY_REFRESH] = max(1, round(cfg.canonical_refresh_s / Ts))
        zf = -np.polymul([g.M, g.B, 0.0], [g.b_s, g.k_s])
        ep[K.P_PHY_INVZ] = 1.0 / excitation_scale(
            lambda s: np.polyval(zf, s) / (s + lf) ** 5 * G(s), _REF_FREQS_HZ, _REF_AMP_V)
        es[K.S_PHY_VARTHETA:K.S_PHY_VARTHETA + 3] = 1.0
        es[K.S_PHY_P:K.S_PHY_P + 9] = (cfg.p0 * np.eye(3)).ravel()
        es[K.S_WP:K.S_WP + 3] = wp_nom
    return EstimatorSpec(name=name, kind=kind, params=ep, state0=es, config=cfg, gripper=g,
                         sample_period_s=Ts)


class Estimator:
    """A running estimator with the ``reset``/``update`` contract (one call per sample).

    Parameters
    ----------
    spec : EstimatorSpec
        From :func:`build_estimator`.
    """

    def __init__(self, spec: EstimatorSpec) -> None:
        self.spec = spec
        self.state = spec.state0.copy()

    @classmethod
    def create(cls, name: str = "physical", *, gripper: Gripper | None = None, sample_period_s: float = 1e-4,
               config: EstimatorConfig | None = None) -> Estimator:
        return cls(build_estimator(name, gripper=gripper, sample_period_s=sample_period_s, config=config))

    def reset(self, x_hat0: np.ndarray | None = None) -> None:
        """Back to the initial state; ``x_hat0`` sets the observer's initial canonical state estimate."""
        self.state = self.spec.state0.copy()
        if x_hat0 is not None:
            x0 = np.asarray(x_hat0, dtype=float)
            self.state[K.S_XHAT] = x0[0]
            self.state[K.S_EPS:K.S_EPS + 3] = x0[1:4]

    def update(self, u: float, y: float, *, adapt: bool = True) -> None:
        """Take the force ``y`` [N] sampled now and the input ``u`` [V] held from now to the next sample."""
        K.est_update(self.spec.kind, self.spec.params, self.state, float(y), adapt)
        K.est_set_input(self.state, float(u))

    @property
    def theta(self) -> np.ndarray:
        """Canonical estimate ``(ahat_1..4, bhat_1..4)``."""
        return self.state[K.S_THETA:K.S_THETA + 8].copy()

    @property
    def a(self) -> np.ndarray:
        return self.state[K.S_THETA:K.S_THETA + 4].copy()

    @property
    def b(self) -> np.ndarray:
        return self.state[K.S_THETA + 4:K.S_THETA + 8].copy()

    @property
    def x_hat(self) -> np.ndarray:
        """Canonical state estimate ``xhat_1..4`` (xhat_1 estimates y)."""
        return self.state[K.S_XHAT:K.S_XHAT + 4].copy()

    @property
    def e1(self) -> float:
        """Observer output error ``xhat_1 - y`` [N] at the last sample."""
        return float(self.state[K.S_E1])

    @property
    def workpiece(self) -> Workpiece | None:
        """Estimated (box-projected) workpiece, or None for the canonical-only estimators."""
        wp = self.state[K.S_WP:K.S_WP + 3]
        if not np.all(np.isfinite(wp)):
            return None
        return Workpiece(m_w=float(wp[0]), b_w=float(wp[1]), k_w=float(wp[2]))

    @property
    def confidence(self) -> float:
        """Confidence in the estimate, 0..1, from the least-squares covariance (1 for the gradient law)."""
        return float(self.state[K.S_CONF])

    @property
    def diverged(self) -> bool:
        return bool(self.state[K.S_STATUS] != 0.0)
