"""``physical``: the 3-parameter physical regression in ``(m_w, b_w, k_w)`` (spec §4.3), the default estimator.

The gripper and sensor are known, so the robot side is eliminated: ``Z_w q = -(M s^2 + B s) Z_s F`` with
``q = (M s^2 + (B + b_s) s + k_s) F - K_u (b_s s + k_s) u``, every term filtered by ``1/(s + lambda_f)^5``
realised as a chain of first-order sections (a Jordan block), discretised exactly. Least squares with projection
onto the known box (the value used is clipped, never the RLS state); the canonical theta follows from §4.1.

With an armature inductance in the model gripper (issue #13) the voltage reaches the force through the armature's
lag ``tau_e = L_a / R_a``: ``M s^2 x + B_mech s x + B_e s x / (tau_e s + 1) = K_u u / (tau_e s + 1) - F``, with
``B_e = (n/r)^2 k_t k_e / R_a`` (``Gripper.B_e``) the back-EMF part of ``B`` and ``B_mech = B - B_e`` the rest. The
regression then takes the lagged input ``u / (tau_e s + 1)`` (an extra first-order section in front of the input
chain, discretised exactly with it) and the mass ``M - tau_e B_e``, from ``B_e s / (tau_e s + 1) = B_e s - tau_e
B_e s^2 + O(tau_e^2 s^3)``. The neglected term changes the workpiece impedance the regression sees by 2e-5 at 6 Hz,
0.2 % at 41 Hz and 1.6 % at 107 Hz (the multisine's top line) on ``b_w = 1000 N*s/m``; the 5th-order filter weights
the low lines (docs/estimators.md). Without it the regression reads the lag as a light workpiece: ``m_w`` falls to
its lower bound on viscous workpieces, and the identified model gets a zero at ``-b_w / m_w = -1e5`` rad/s that
the paper's equivalent control cannot run on (docs/grasp.md). With ``L_a = 0`` nothing changes, bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numba
import numpy as np

from gripforce.canonical import canonical_closed_form_at
from gripforce.errors import ParameterError
from gripforce.estimators import bank
from gripforce.estimators.base import NOMINAL_WORKPIECE, EstimatorConfig, register
from gripforce.estimators.lsq import rls_update
from gripforce.layout import record
from gripforce.params import KNOWN_BOX, Gripper, Workpiece, flag, param
from gripforce.plant import hold_weights, zoh
from gripforce.registry import PackContext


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
    armature_lag: bool = flag(True, "with L_a > 0 in the model gripper: regress on the input through the armature "
                              "lag L_a / R_a (off: the paper's model, which reads the lag as a light workpiece)")

    def __post_init__(self) -> None:
        super().__post_init__()
        for lo, hi, unit in (("m_w_min", "m_w_max", "kg"), ("k_w_min", "k_w_max", "N/m"),
                             ("b_w_min", "b_w_max", "N*s/m")):
            if getattr(self, lo) > getattr(self, hi):
                raise ParameterError(f"{self.section}.{hi}", getattr(self, hi),
                                     f">= {lo} = {getattr(self, lo):g} {unit}")


PARAMS = record("estimator:physical", *bank.PARAM_FIELDS,
                ("lam_c", 3),  # lambda_2..4 [1/s], for the canonical map
                ("grip", 5),  # M [kg], B [N*s/m], K_u [N/V], k_s [N/m], b_s [N*s/m]
                ("lo", 3), ("hi", 3),  # projection box for m_w, b_w, k_w
                ("nom", 3),  # nominal workpiece (initial estimate and scaling)
                ("forget", 1), ("p0", 1),
                ("invz", 1),  # 1 / signal scale of the regression (makes P0 dimensionless)
                ("af", (5, 5)), ("g0f", 5), ("g1f", 5), ("gcf", 5),  # force chain: transition, hold weights
                ("au", (5, 5)), ("hu", 5),  # input chain: transition, ZOH weights
                ("lagon", 1),  # 1: the input chain is fed through the armature lag 1/(tau_e s + 1)
                ("lphi", 1), ("lh", 1),  # the lag's transition and ZOH weight
                ("hul", 5), ("gl", 5),  # with the lag: input chain's ZOH weights and coupling from the lag state
                ("r", (4, 10)),  # map from the chain states to (z, phi_m, phi_b, phi_k)
                ("refresh", 1))  # samples between refreshes of the canonical theta while adapting
STATE = record("estimator:physical/state", *bank.STATE_FIELDS,
               ("chain", 10),  # force chain (5) then input chain (5)
               ("ulag", 1),  # lagged input u / (tau_e s + 1) [V] (with the armature lag)
               ("vartheta", 3),  # scaled estimate (m_w, b_w, k_w) / nominal
               ("P", 9),  # covariance (scaled coordinates), 3 x 3 row-major
               ("reg", 4),  # (z, phi_m, phi_b, phi_k)
               ("stale", 1),  # samples since the canonical theta was refreshed
               ("phi", 3), ("pphi", 3),  # scaled regressor, P phi (scratch)
               ("poly", 9))  # numerator (4) and monic denominator (5) of the canonical map (scratch)


@numba.njit(cache=True, inline="always")
def canonical_from_physical(grip, lam_c, m_w: float, b_w: float, k_w: float, poly, theta) -> None:
    """Canonical ``theta = (a, b)`` (8) of the plant with gripper ``grip = (M, B, K_u, k_s, b_s)`` (spec §2, §4.1).

    ``lam_c`` holds ``(lambda_2, lambda_3, lambda_4)``; ``poly`` (9) is scratch for the numerator and denominator.
    """
    M = grip[0]
    B = grip[1]
    K_u = grip[2]
    k_s = grip[3]
    b_s = grip[4]
    # Z_w Z_s, degree 3
    zz3 = m_w * b_s
    zz2 = m_w * k_s + b_w * b_s
    zz1 = b_w * k_s + k_w * b_s
    zz0 = k_w * k_s
    # Z_w + Z_s = s2 s^2 + s1 s + s0
    s2 = m_w
    s1 = b_w + b_s
    s0 = k_w + k_s
    # (M s^2 + B s)(Z_w + Z_s) + Z_w Z_s, then divided by its leading coefficient M m_w
    inv = 1.0 / (M * s2)
    ku = K_u * inv
    poly[4] = 1.0
    poly[5] = (M * s1 + B * s2 + zz3) * inv
    poly[6] = (M * s0 + B * s1 + zz2) * inv
    poly[7] = (B * s0 + zz1) * inv
    poly[8] = zz0 * inv
    poly[0] = ku * zz3
    poly[1] = ku * zz2
    poly[2] = ku * zz1
    poly[3] = ku * zz0
    canonical_closed_form_at(poly, 0, poly, 4, lam_c, 0, theta, 0, 4)


@numba.njit(cache=True, inline="always")
def _regression(p, s, y: float, curv: float, adapt: bool) -> None:
    """Advance the 5th-order chains and, when adapting, form ``(z, phi_m, phi_b, phi_k)``.

    The chains always run, so that adaptation can resume at any sample; the regression is only formed when
    it is used.
    """
    if s.nsamp > 0.0:
        yp = s.yprev
        up = s.uprev
        # The transitions are lower-triangular (Jordan chains): updating from the last state down reads
        # only states not yet overwritten, so no copy is needed.
        lag = p.lagon != 0.0
        for i in range(4, -1, -1):
            accf = p.g0f[i] * yp + p.g1f[i] * y + p.gcf[i] * curv
            if lag:
                accu = p.hul[i] * up + p.gl[i] * s.ulag
            else:
                accu = p.hu[i] * up
            for j in range(i + 1):
                accf += p.af[i, j] * s.chain[j]
                accu += p.au[i, j] * s.chain[5 + j]
            s.chain[i] = accf
            s.chain[5 + i] = accu
        if lag:
            s.ulag = p.lphi * s.ulag + p.lh * up
    if not adapt:
        return
    for r in range(4):
        acc = 0.0
        for j in range(10):
            acc += p.r[r, j] * s.chain[j]
        s.reg[r] = acc


@numba.njit(cache=True)
def update(p, s, out, y: float, adapt: bool) -> None:
    """Take the force sample ``y`` [N]; one least-squares step on ``(m_w, b_w, k_w)`` if ``adapt``."""
    curv = bank.bank_advance(p, s, out, y)
    _regression(p, s, y, curv, adapt)
    q_new = bank.bank_observe(p, s, out, y)
    if adapt and out.status == 0.0:
        invz = p.invz
        for i in range(3):
            s.phi[i] = s.reg[1 + i] * p.nom[i] * invz
        rls_update(s.vartheta, s.P, s.phi, s.pphi, 3, s.reg[0] * invz, p.forget, 1e300, 0.0)
        for i in range(3):
            v = s.vartheta[i] * p.nom[i]
            # Projection onto the known box: clip the value used, never the RLS state.
            v = min(max(v, p.lo[i]), p.hi[i])
            out.workpiece[i] = v
        # The canonical theta is refreshed every `refresh` samples (1 ms) rather than every sample: it moves
        # slowly, and the map costs as much as the regression. It is refreshed again as soon as adaptation stops
        # (below), so a frozen estimate is always exact.
        s.stale += 1.0
        if s.stale >= p.refresh:
            canonical_from_physical(p.grip, p.lam_c, out.workpiece[0], out.workpiece[1], out.workpiece[2], s.poly,
                                    out.theta)
            s.stale = 0.0
        # m_w is only weakly identifiable (spec §4.3): the confidence follows b_w and k_w.
        s.confp = bank.confidence(p, max(s.P[4], s.P[8]))
        if not bank.finite8(out.theta):
            out.status = 1.0
    elif s.stale > 0.0:
        # theta jumps: xhat_1 is continuous, so the observer's deviation from the new prediction jumps.
        canonical_from_physical(p.grip, p.lam_c, out.workpiece[0], out.workpiece[1], out.workpiece[2], s.poly,
                                out.theta)
        s.stale = 0.0
    bank.consistency(p, s, out)
    bank.bank_finish(p, s, out, y, q_new)


def _chain_regression_map(g: Gripper, lam_f: float, M: float) -> np.ndarray:
    """4x10 map from the DC-normalised chain states to ``(z, phi_m, phi_b, phi_k)`` (spec §4.3), with the lumped
    mass ``M`` [kg]: ``g.M``, or ``M - tau_e B_e`` behind the armature lag (module docstring).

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

    q_f = np.array([M, g.B + g.b_s, g.k_s])
    q_u = -g.K_u * np.array([g.b_s, g.k_s])
    z_f = -np.polymul([M, g.B, 0.0], [g.b_s, g.k_s])
    rmap = np.zeros((4, 10))
    rmap[0, :5] = row(z_f)
    for r, shift in ((1, 2), (2, 1), (3, 0)):
        rmap[r, :5] = row(np.concatenate([q_f, np.zeros(shift)]))
        rmap[r, 5:] = row(np.concatenate([q_u, np.zeros(shift)]))
    return rmap


def box_centre(cfg: PhysicalConfig) -> Workpiece:
    """The initial estimate and scaling point: the centre (geometric where it can be) of the configured box."""

    def centre(lo: float, hi: float) -> float:
        return math.sqrt(lo * hi) if lo > 0 else 0.5 * (lo + hi)

    return Workpiece(m_w=min(max(NOMINAL_WORKPIECE.m_w, cfg.m_w_min), cfg.m_w_max),
                     k_w=centre(cfg.k_w_min, cfg.k_w_max), b_w=centre(cfg.b_w_min, cfg.b_w_max))


def pack(cfg: PhysicalConfig, ctx: PackContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    g = ctx.gripper
    Ts = ctx.sample_period_s
    nominal = box_centre(cfg)
    p, s, out, vals = bank.pack_bank(cfg, g, Ts, nominal, PARAMS, STATE)
    lf = cfg.lambda_f
    wp_nom = np.array([nominal.m_w, nominal.b_w, nominal.k_w])
    # Jordan chain d c_j/dt = -lf c_j + lf c_{j-1}, c_0 = input: DC gain 1 per section.
    A = -lf * np.eye(5) + lf * np.eye(5, k=-1)
    Bv = np.zeros(5)
    Bv[0] = lf
    af, g0, g1, gc = hold_weights(A, Bv, Ts)
    au, hu = zoh(A, Bv, Ts)
    # The input chain behind the armature lag: one 6-state system (lag, then the chain), exact for the held u.
    lag = {"lagon": 0.0, "lphi": 0.0, "lh": 0.0, "hul": np.zeros(5), "gl": np.zeros(5)}
    mass = g.M
    if cfg.armature_lag and g.L_a > 0.0:
        tau = g.L_a / g.R_a
        mass = g.M - tau * g.B_e  # the lumped mass seen through the lag (module docstring)
        A6 = np.zeros((6, 6))
        A6[0, 0] = -1.0 / tau
        A6[1, 0] = lf
        A6[1:, 1:] = A
        B6 = np.zeros(6)
        B6[0] = 1.0 / tau
        a6, h6 = zoh(A6, B6, Ts)
        lag = {"lagon": 1.0, "lphi": a6[0, 0], "lh": h6[0], "hul": h6[1:], "gl": a6[1:, 0]}
    G = bank.nominal_transfer(g, nominal)
    zf = -np.polymul([g.M, g.B, 0.0], [g.b_s, g.k_s])
    own = {
        "lam_c": vals["lam"][1:], "grip": [g.M, g.B, g.K_u, g.k_s, g.b_s],
        "lo": [cfg.m_w_min, cfg.b_w_min, cfg.k_w_min], "hi": [cfg.m_w_max, cfg.b_w_max, cfg.k_w_max],
        "nom": wp_nom, "forget": cfg.forgetting, "p0": cfg.p0,
        "invz": 1.0 / bank.reference_scale(lambda sv: np.polyval(zf, sv) / (sv + lf) ** 5 * G(sv)),
        "af": np.tril(af), "g0f": g0, "g1f": g1, "gcf": gc, "au": np.tril(au), "hu": hu,
        "r": _chain_regression_map(g, lf, mass),
        "refresh": max(1, round(cfg.canonical_refresh_s / Ts)), **lag,
    }
    for name, value in own.items():
        p[name][0] = value
    s["vartheta"] = 1.0
    s["P"][0] = (cfg.p0 * np.eye(3)).ravel()
    out["workpiece"][0] = wp_nom
    return p, s, out


SPEC = register("physical", config=PhysicalConfig, params=PARAMS, state=STATE, pack=pack, update=update,
                set_input=bank.set_input,
                summary="3-parameter regression in (m_w, b_w, k_w) with the known gripper; the default")
