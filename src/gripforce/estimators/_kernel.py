"""Compiled estimator step code, shared by the batch simulator, the real-time runner and the C generator.

Every estimator is a discrete-time algorithm on the samples ``y[k]`` (force [N]) and the held input ``u[k]``
[V]. Its configuration is a flat float64 vector ``ep`` and its state a flat float64 vector ``es``; the
offsets below name their fields, exactly as the generated C struct does.

All three estimators share the canonical filter bank ``v_j = y/(s + lambda_j)``, ``w_j = u/(s + lambda_j)``
(j = 1..4), discretised exactly with a first-order hold on the sampled force and a zero-order hold on the
held input, and the canonical observer (13) run with the current estimate:
``xhat_i = ahat_i v_i + bhat_i w_i + eps_i`` (``eps_i`` decays as ``exp(-lambda_i t)``, the observer
identity), and ``xhat_1`` integrated exactly for piecewise-constant ``thetahat``.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from gripforce.canonical import canonical_closed_form_at

# --- estimator kinds -------------------------------------------------------------------------------------
NONE = -1  # no estimator: the state keeps its initial values
PAPER = 0
RLS = 1
PHYSICAL = 2

def _offsets(*fields: tuple[str, int], start: int = 0) -> tuple[int, ...]:
    """Consecutive offsets for named fields of the given sizes, plus the total size last."""
    out = []
    pos = start
    for _, size in fields:
        out.append(pos)
        pos += size
    return (*out, pos)


# --- state layout (es) -----------------------------------------------------------------------------------
(S_THETA,  # 8: ahat1..4, bhat1..4 (canonical)
 S_XHAT,  # 4: xhat1..4
 S_WP,  # 3: mhat_w, bhat_w, khat_w, box-projected (NaN where the estimator has none)
 S_NSAMP,  # samples seen so far (capped at 3)
 S_DPREV,  # curvature estimate (corrected second difference) centred on the previous-but-one sample
 S_YPREV, S_YPREV2,  # y[k-1], y[k-2]
 S_UPREV, S_UPREV2,  # input held on [k-1, k) and on [k-2, k-1)
 S_STATUS,  # 0 ok, 1 diverged (non-finite estimate)
 S_V,  # 4: v1..v4 = y/(s + lambda_j)
 S_W,  # 4: w1..w4 = u/(s + lambda_j)
 S_EPS,  # 3: eps2..4, the decaying observer-identity residual
 S_QPREV,  # static prediction thetahat' zeta + lambda1 v1 after the previous sample
 S_E1,  # observer output error xhat1 - y
 S_CONF,  # confidence in the estimate, 0..1 (1 for the gradient law): covariance times consistency
 S_CONFP,  # the covariance part of it
 S_E1LP,  # low-passed observer error e1 [N]: its bias, which sensor noise averages out of
 S_SCR,  # 24: scratch (regressors, RLS gain, polynomials); keeps the step free of heap allocation
 S_NCOMMON) = _offsets(("theta", 8), ("xhat", 4), ("wp", 3), ("nsamp", 1), ("dprev", 1), ("yprev", 1), ("yprev2", 1),
                       ("uprev", 1), ("uprev2", 1), ("status", 1), ("v", 4), ("w", 4), ("eps", 3),
                       ("qprev", 1), ("e1", 1), ("conf", 1), ("confp", 1), ("e1lp", 1), ("scr", 24))
SCR_ZETA = S_SCR  # 8: filtered regressor
SCR_PHI = S_SCR + 8  # 8: scaled regressor
SCR_PPHI = S_SCR + 16  # 8: P phi in RLS
SCR_POLY = S_SCR + 8  # 9: num (4) and den (5) of the canonical map (not live together with SCR_PHI)
S_RLS_VARTHETA, S_RLS_P, S_RLS_N = _offsets(("vartheta", 8), ("P", 64), start=S_NCOMMON)
S_PHY_CHAIN, S_PHY_VARTHETA, S_PHY_P, S_PHY_REG, S_PHY_STALE, S_PHY_N = _offsets(
    ("chain", 10), ("vartheta", 3), ("P", 9), ("reg", 4), ("stale", 1), start=S_NCOMMON)

# --- configuration layout (ep) ---------------------------------------------------------------------------
(P_LAM,  # 4: lambda1..4 [1/s]
 P_PHI,  # 4: exp(-lambda_j Ts)
 P_G0, P_G1,  # 4 + 4: first-order-hold weights of y[k-1] and y[k]
 P_GC,  # 4: weight of the curvature estimate (second-order correction of the hold)
 P_H,  # 4: zero-order-hold weight of u[k-1]
 P_THNOM,  # 8: nominal canonical theta (initial estimate and scaling)
 P_B1FLOOR,  # projection floor on bhat1
 P_HFGAIN,  # known first Markov parameter C_p B_p [N/(V*s)]: the slope jump per volt of input step
 P_TS,
 P_INVD,  # 3: 1/(lambda1 - lambda_i), i = 2..4
 P_CONF0,  # log10 of the covariance entry at which the confidence starts to rise from 0
 P_CONF1,  # log10 of the covariance entry at which the confidence reaches 1
 P_CONFL0, P_CONFL1,  # the same two thresholds, linear
 P_E1A,  # 1 - exp(-Ts/tau): low-pass of e1 for the consistency check
 P_E1OK, P_E1BAD,  # observer-error bias [N] below which the model is consistent, above which it is not
 P_NCOMMON) = _offsets(("lam", 4), ("phi", 4), ("g0", 4), ("g1", 4), ("gc", 4), ("h", 4), ("thnom", 8),
                       ("b1floor", 1), ("hfgain", 1), ("ts", 1), ("invd", 3), ("conf0", 1), ("conf1", 1), ("confl0", 1),
                       ("confl1", 1), ("e1a", 1),
                       ("e1ok", 1), ("e1bad", 1))
P_GAMMA, P_DEADZONE, P_SIGMA, P_PAPER_N = _offsets(("gamma", 8), ("deadzone", 1), ("sigma", 1), start=P_NCOMMON)
P_RLS_FORGET, P_RLS_PMAX, P_RLS_PMIN, P_RLS_P0, P_RLS_INVZ, P_RLS_N = _offsets(
    ("forget", 1), ("pmax", 1), ("pmin", 1), ("p0", 1), ("invz", 1), start=P_NCOMMON)
(P_PHY_GRIP,  # 5: M, B, K_u, k_s, b_s
 P_PHY_LO, P_PHY_HI,  # 3 + 3: projection box for m_w, b_w, k_w
 P_PHY_NOM,  # 3: nominal workpiece (initial estimate and scaling)
 P_PHY_FORGET, P_PHY_P0,
 P_PHY_INVZ,  # 1 / signal scale of the regression (makes P0 dimensionless)
 P_PHY_AF, P_PHY_G0, P_PHY_G1, P_PHY_GC,  # force chain: 5x5 transition, hold weights (5 each)
 P_PHY_AU, P_PHY_HU,  # input chain: 5x5 transition, ZOH weights
 P_PHY_R,  # 40: 4x10 map from chain states to (z, phi_m, phi_b, phi_k)
 P_PHY_REFRESH,  # samples between refreshes of the canonical theta from (m_w, b_w, k_w) while adapting
 P_PHY_N) = _offsets(("grip", 5), ("lo", 3), ("hi", 3), ("nom", 3), ("forget", 1), ("p0", 1), ("invz", 1),
                     ("af", 25), ("g0", 5), ("g1", 5), ("gc", 5), ("au", 25), ("hu", 5), ("r", 40),
                     ("refresh", 1), start=P_NCOMMON)


@numba.njit(cache=True, inline="always")
def canonical_from_physical(ep: np.ndarray, o_grip: int, o_lam: int, m_w: float, b_w: float, k_w: float,
                            es: np.ndarray, o_theta: int, o_poly: int) -> None:
    """Canonical ``theta = (a, b)`` of the plant with gripper ``ep[o_grip:] = (M, B, K_u, k_s, b_s)``.

    Spec §2, §4.1. ``ep[o_lam:]`` holds ``(lambda_2, lambda_3, lambda_4)``; ``theta`` (8) is written into
    ``es[o_theta:]``; ``es[o_poly:]`` (9) is scratch for the monic numerator and denominator.
    """
    M, B, K_u, k_s, b_s = ep[o_grip], ep[o_grip + 1], ep[o_grip + 2], ep[o_grip + 3], ep[o_grip + 4]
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
    o_num = o_poly
    o_den = o_poly + 4
    es[o_den] = 1.0
    es[o_den + 1] = (M * s1 + B * s2 + zz3) * inv
    es[o_den + 2] = (M * s0 + B * s1 + zz2) * inv
    es[o_den + 3] = (B * s0 + zz1) * inv
    es[o_den + 4] = zz0 * inv
    es[o_num] = ku * zz3
    es[o_num + 1] = ku * zz2
    es[o_num + 2] = ku * zz1
    es[o_num + 3] = ku * zz0
    canonical_closed_form_at(es, o_num, es, o_den, ep, o_lam, es, o_theta, o_theta + 4)


@numba.njit(cache=True, inline="always")
def rls_update(es: np.ndarray, o_theta: int, o_P: int, o_phi: int, o_pphi: int, n: int, z: float, forget: float,
               p_max: float, p_min: float) -> float:
    """One recursive-least-squares step on ``z = theta' phi`` in ``es``; returns the a-priori error.

    ``theta`` (n), ``P`` (n x n, row-major) and ``phi`` (n) live at their offsets in ``es``; ``es[o_pphi:]``
    (n) is scratch. Forgetting factor ``forget`` in (0, 1]; ``trace(P)`` is bounded by ``p_max`` and
    ``diag(P)`` floored at ``p_min`` (covariance bounds keep forgetting from blowing up).
    """
    denom = forget
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += es[o_P + i * n + j] * es[o_phi + j]
        es[o_pphi + i] = acc
        denom += es[o_phi + i] * acc
    err = z
    for i in range(n):
        err -= es[o_theta + i] * es[o_phi + i]
    inv_d = 1.0 / denom
    for i in range(n):
        es[o_theta + i] += es[o_pphi + i] * (err * inv_d)
    tr = 0.0
    for i in range(n):
        gi = es[o_pphi + i] * inv_d
        for j in range(n):
            es[o_P + i * n + j] -= gi * es[o_pphi + j]
        tr += es[o_P + i * n + i]
    if forget != 1.0:
        inv_f = 1.0 / forget
        for i in range(n * n):
            es[o_P + i] *= inv_f
        tr *= inv_f
    if tr > p_max:
        scale = p_max / tr
        for i in range(n * n):
            es[o_P + i] *= scale
    if p_min > 0.0:
        for i in range(n):
            if es[o_P + i * n + i] < p_min:
                es[o_P + i * n + i] = p_min
    return err


@numba.njit(cache=True, inline="always")
def _zeta(ep: np.ndarray, es: np.ndarray) -> None:
    """Filtered regressor ``omega/(s + lambda1)`` from the filter bank (partial fractions, exact)."""
    es[SCR_ZETA] = es[S_V]
    es[SCR_ZETA + 4] = es[S_W]
    for i in range(1, 4):
        inv_d = ep[P_INVD + i - 1]
        es[SCR_ZETA + i] = (es[S_V + i] - es[S_V]) * inv_d
        es[SCR_ZETA + 4 + i] = (es[S_W + i] - es[S_W]) * inv_d


@numba.njit(cache=True, inline="always")
def _prediction(ep: np.ndarray, es: np.ndarray) -> float:
    """Static observer output ``thetahat' zeta + lambda1 v1`` (what xhat1 tends to for frozen thetahat)."""
    acc = ep[P_LAM] * es[S_V]
    for i in range(8):
        acc += es[S_THETA + i] * es[SCR_ZETA + i]
    return acc


@numba.njit(cache=True, inline="always")
def _physical_regression(ep: np.ndarray, es: np.ndarray, y: float, curv: float, adapt: bool) -> None:
    """Advance the 5th-order chains and, when adapting, form ``(z, phi_m, phi_b, phi_k)`` (spec §4.3).

    The chains always run, so that adaptation can resume at any sample; the regression is only formed when
    it is used.
    """
    c = S_PHY_CHAIN
    if es[S_NSAMP] > 0.0:
        yp = es[S_YPREV]
        up = es[S_UPREV]
        # The transitions are lower-triangular (Jordan chains): updating from the last state down reads
        # only states not yet overwritten, so no copy is needed.
        for i in range(4, -1, -1):
            accf = ep[P_PHY_G0 + i] * yp + ep[P_PHY_G1 + i] * y + ep[P_PHY_GC + i] * curv
            accu = ep[P_PHY_HU + i] * up
            for j in range(i + 1):
                accf += ep[P_PHY_AF + 5 * i + j] * es[c + j]
                accu += ep[P_PHY_AU + 5 * i + j] * es[c + 5 + j]
            es[c + i] = accf
            es[c + 5 + i] = accu
    if not adapt:
        return
    for r in range(4):
        acc = 0.0
        for j in range(10):
            acc += ep[P_PHY_R + 10 * r + j] * es[c + j]
        es[S_PHY_REG + r] = acc


@numba.njit(cache=True, inline="always")
def _confidence(ep: np.ndarray, p_worst: float) -> float:
    """0 while the worst scaled variance is above 10^conf0, 1 below 10^conf1, log-linear between."""
    if not p_worst > ep[P_CONFL1]:
        return 1.0
    if p_worst >= ep[P_CONFL0]:
        return 0.0
    c = (ep[P_CONF0] - math.log10(p_worst)) / (ep[P_CONF0] - ep[P_CONF1])
    return min(1.0, max(0.0, c))


@numba.njit(cache=True, inline="always")
def _finite8(x: np.ndarray, off: int) -> bool:
    for i in range(8):
        if not np.isfinite(x[off + i]):
            return False
    return True


@numba.njit(cache=True, inline="always")
def est_update(kind: int, ep: np.ndarray, es: np.ndarray, y: float, adapt: bool) -> None:
    """Take the force sample ``y`` [N] at this instant; the input held since the last sample is ``es[S_UPREV]``.

    Advances the filters and the observer, then (if ``adapt``) the parameter estimate.
    """
    if kind == NONE:
        return
    nsamp = es[S_NSAMP]
    first = nsamp == 0.0
    # Curvature of y on the last interval [k-1, k]. The second difference centred on k-1, less the known slope
    # jump C_p B_p (u[k-1] - u[k-2]) at that kink, estimates it there; extrapolating the last two such
    # estimates to the middle of the interval makes the corrected hold exact to fourth order in Ts (the
    # kinks of the second derivative then cancel to a second difference of u).
    curv = 0.0
    if nsamp >= 2.0:
        Ts = ep[P_TS]
        d_now = (y - 2.0 * es[S_YPREV] + es[S_YPREV2]
                 - ep[P_HFGAIN] * (es[S_UPREV] - es[S_UPREV2]) * Ts) / (Ts * Ts)
        curv = 1.5 * d_now - 0.5 * es[S_DPREV] if nsamp >= 3.0 else d_now
        es[S_DPREV] = d_now
    if not first:
        # Filters start at rest at the first sample (the plant is at rest in contact at F = 0).
        yp = es[S_YPREV]
        up = es[S_UPREV]
        for j in range(4):
            es[S_V + j] = (ep[P_PHI + j] * es[S_V + j] + ep[P_G0 + j] * yp + ep[P_G1 + j] * y
                           + ep[P_GC + j] * curv)
            es[S_W + j] = ep[P_PHI + j] * es[S_W + j] + ep[P_H + j] * up
        for i in range(3):
            es[S_EPS + i] *= ep[P_PHI + 1 + i]
    if kind == PHYSICAL:
        _physical_regression(ep, es, y, curv, adapt)
    _zeta(ep, es)
    # Observer (13): xhat1 integrated exactly while thetahat is held between samples.
    q_new = _prediction(ep, es)
    if first:
        es[S_XHAT] = q_new + es[S_XHAT] - es[S_QPREV]
    else:
        es[S_XHAT] = q_new + ep[P_PHI] * (es[S_XHAT] - es[S_QPREV])
    e1 = es[S_XHAT] - y
    es[S_E1] = e1
    es[S_E1LP] += ep[P_E1A] * (e1 - es[S_E1LP])
    if adapt and es[S_STATUS] == 0.0:
        if kind == PAPER:
            if abs(e1) > ep[P_DEADZONE]:
                u_prev = es[S_UPREV]
                for i in range(8):
                    if i == 0:
                        om = y
                    elif i < 4:
                        om = es[S_V + i]
                    elif i == 4:
                        om = u_prev
                    else:
                        om = es[S_W + i - 4]
                    th = es[S_THETA + i]
                    es[S_THETA + i] = th - ep[P_TS] * (ep[P_GAMMA + i] * e1 * om
                                                       + ep[P_SIGMA] * (th - ep[P_THNOM + i]))
            if es[S_THETA + 4] < ep[P_B1FLOOR]:
                es[S_THETA + 4] = ep[P_B1FLOOR]
        elif kind == RLS:
            invz = ep[P_RLS_INVZ]
            for i in range(8):
                es[SCR_PHI + i] = es[SCR_ZETA + i] * ep[P_THNOM + i] * invz
            z = (y - ep[P_LAM] * es[S_V]) * invz
            rls_update(es, S_RLS_VARTHETA, S_RLS_P, SCR_PHI, SCR_PPHI, 8, z, ep[P_RLS_FORGET], ep[P_RLS_PMAX],
                       ep[P_RLS_PMIN])
            for i in range(8):
                es[S_THETA + i] = es[S_RLS_VARTHETA + i] * ep[P_THNOM + i]
            p_worst = 0.0
            for i in range(8):
                p_worst = max(p_worst, es[S_RLS_P + 9 * i])
            es[S_CONFP] = _confidence(ep, p_worst)
            if es[S_THETA + 4] < ep[P_B1FLOOR]:
                es[S_THETA + 4] = ep[P_B1FLOOR]
        else:
            invz = ep[P_PHY_INVZ]
            for i in range(3):
                es[SCR_PHI + i] = es[S_PHY_REG + 1 + i] * ep[P_PHY_NOM + i] * invz
            rls_update(es, S_PHY_VARTHETA, S_PHY_P, SCR_PHI, SCR_PPHI, 3, es[S_PHY_REG] * invz, ep[P_PHY_FORGET],
                       1e300, 0.0)
            for i in range(3):
                v = es[S_PHY_VARTHETA + i] * ep[P_PHY_NOM + i]
                # Projection onto the known box: clip the value used, never the RLS state.
                v = min(max(v, ep[P_PHY_LO + i]), ep[P_PHY_HI + i])
                es[S_WP + i] = v
            # The canonical theta is refreshed every P_PHY_REFRESH samples (1 ms) rather than every sample:
            # it moves slowly, and the map costs as much as the regression. It is refreshed again as soon
            # as adaptation stops (below), so a frozen estimate is always exact.
            es[S_PHY_STALE] += 1.0
            if es[S_PHY_STALE] >= ep[P_PHY_REFRESH]:
                canonical_from_physical(ep, P_PHY_GRIP, P_LAM + 1, es[S_WP], es[S_WP + 1], es[S_WP + 2], es,
                                        S_THETA, SCR_POLY)
                es[S_PHY_STALE] = 0.0
            # m_w is only weakly identifiable (spec §4.3): the confidence follows b_w and k_w.
            es[S_CONFP] = _confidence(ep, max(es[S_PHY_P + 4], es[S_PHY_P + 8]))
        if not _finite8(es, S_THETA):
            es[S_STATUS] = 1.0
    elif kind == PHYSICAL and es[S_PHY_STALE] > 0.0:
        canonical_from_physical(ep, P_PHY_GRIP, P_LAM + 1, es[S_WP], es[S_WP + 1], es[S_WP + 2], es, S_THETA,
                                SCR_POLY)
        es[S_PHY_STALE] = 0.0
        # thetahat jumps: xhat1 is continuous, so the observer's deviation from the new prediction jumps.
    if kind != PAPER:
        # A model that cannot predict the force (an estimate pinned at the box, a wrong gripper model) is not
        # trusted however small its covariance: the confidence falls as the observer error grows.
        bias = abs(es[S_E1LP])
        cons = min(1.0, max(0.0, (ep[P_E1BAD] - bias) / (ep[P_E1BAD] - ep[P_E1OK])))
        es[S_CONF] = es[S_CONFP] * cons
    es[S_QPREV] = _prediction(ep, es) if es[S_STATUS] == 0.0 else q_new
    for i in range(3):
        es[S_XHAT + 1 + i] = (es[S_THETA + 1 + i] * es[S_V + 1 + i] + es[S_THETA + 5 + i] * es[S_W + 1 + i]
                              + es[S_EPS + i])
    es[S_YPREV2] = es[S_YPREV]
    es[S_YPREV] = y
    es[S_NSAMP] = min(nsamp + 1.0, 3.0)


@numba.njit(cache=True, inline="always")
def est_set_input(es: np.ndarray, u: float) -> None:
    """Record the input ``u`` [V] applied (held) from this sample to the next."""
    es[S_UPREV2] = es[S_UPREV]
    es[S_UPREV] = u
