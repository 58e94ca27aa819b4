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

import numba
import numpy as np

from gripforce.canonical import canonical_closed_form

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
 S_NCOMMON) = _offsets(("theta", 8), ("xhat", 4), ("wp", 3), ("nsamp", 1), ("dprev", 1), ("yprev", 1), ("yprev2", 1),
                       ("uprev", 1), ("uprev2", 1), ("status", 1), ("v", 4), ("w", 4), ("eps", 3),
                       ("qprev", 1), ("e1", 1))
S_RLS_VARTHETA, S_RLS_P, S_RLS_N = _offsets(("vartheta", 8), ("P", 64), start=S_NCOMMON)
S_PHY_CHAIN, S_PHY_VARTHETA, S_PHY_P, S_PHY_REG, S_PHY_N = _offsets(
    ("chain", 10), ("vartheta", 3), ("P", 9), ("reg", 4), start=S_NCOMMON)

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
 P_NCOMMON) = _offsets(("lam", 4), ("phi", 4), ("g0", 4), ("g1", 4), ("gc", 4), ("h", 4), ("thnom", 8),
                       ("b1floor", 1), ("hfgain", 1), ("ts", 1))
P_GAMMA, P_DEADZONE, P_SIGMA, P_PAPER_N = _offsets(("gamma", 8), ("deadzone", 1), ("sigma", 1), start=P_NCOMMON)
P_RLS_FORGET, P_RLS_PMAX, P_RLS_PMIN, P_RLS_P0, P_RLS_ZSCALE, P_RLS_N = _offsets(
    ("forget", 1), ("pmax", 1), ("pmin", 1), ("p0", 1), ("zscale", 1), start=P_NCOMMON)
(P_PHY_GRIP,  # 5: M, B, K_u, k_s, b_s
 P_PHY_LO, P_PHY_HI,  # 3 + 3: projection box for m_w, b_w, k_w
 P_PHY_NOM,  # 3: nominal workpiece (initial estimate and scaling)
 P_PHY_FORGET, P_PHY_P0, P_PHY_ZSCALE,
 P_PHY_AF, P_PHY_G0, P_PHY_G1, P_PHY_GC,  # force chain: 5x5 transition, hold weights (5 each)
 P_PHY_AU, P_PHY_HU,  # input chain: 5x5 transition, ZOH weights
 P_PHY_R,  # 40: 4x10 map from chain states to (z, phi_m, phi_b, phi_k)
 P_PHY_N) = _offsets(("grip", 5), ("lo", 3), ("hi", 3), ("nom", 3), ("forget", 1), ("p0", 1), ("zscale", 1),
                     ("af", 25), ("g0", 5), ("g1", 5), ("gc", 5), ("au", 25), ("hu", 5), ("r", 40),
                     start=P_NCOMMON)


@numba.njit(cache=True)
def canonical_from_physical(grip: np.ndarray, m_w: float, b_w: float, k_w: float, lam: np.ndarray,
                            theta: np.ndarray) -> None:
    """Canonical ``theta = (a, b)`` of the plant with gripper ``grip = (M, B, K_u, k_s, b_s)`` (spec §2, §4.1).

    ``lam`` holds ``(lambda_2, lambda_3, lambda_4)``; ``theta`` (length 8) receives the result.
    """
    M, B, K_u, k_s, b_s = grip[0], grip[1], grip[2], grip[3], grip[4]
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
    d4 = M * s2
    den = np.empty(5)
    num = np.empty(4)
    den[0] = 1.0
    den[1] = (M * s1 + B * s2 + zz3) / d4
    den[2] = (M * s0 + B * s1 + zz2) / d4
    den[3] = (B * s0 + zz1) / d4
    den[4] = zz0 / d4
    num[0] = K_u * zz3 / d4
    num[1] = K_u * zz2 / d4
    num[2] = K_u * zz1 / d4
    num[3] = K_u * zz0 / d4
    canonical_closed_form(num, den, lam, theta[0:4], theta[4:8])


@numba.njit(cache=True)
def rls_update(theta: np.ndarray, P: np.ndarray, phi: np.ndarray, z: float, forget: float, p_max: float,
               p_min: float) -> float:
    """One recursive-least-squares step on ``z = theta' phi``; returns the a-priori error.

    ``P`` is ``n x n`` (flattened row-major). Forgetting factor ``forget`` in (0, 1]; ``trace(P)`` is bounded
    by ``p_max`` and ``diag(P)`` floored at ``p_min`` (covariance bounds keep forgetting from blowing up).
    """
    n = theta.shape[0]
    Pphi = np.empty(n)
    denom = forget
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += P[i * n + j] * phi[j]
        Pphi[i] = acc
        denom += phi[i] * acc
    err = z
    for i in range(n):
        err -= theta[i] * phi[i]
    for i in range(n):
        theta[i] += Pphi[i] * err / denom
    tr = 0.0
    for i in range(n):
        for j in range(n):
            P[i * n + j] = (P[i * n + j] - Pphi[i] * Pphi[j] / denom) / forget
        tr += P[i * n + i]
    if tr > p_max:
        scale = p_max / tr
        for i in range(n * n):
            P[i] *= scale
    if p_min > 0.0:
        for i in range(n):
            if P[i * n + i] < p_min:
                P[i * n + i] = p_min
    return err


@numba.njit(cache=True)
def _zeta(ep: np.ndarray, es: np.ndarray, zeta: np.ndarray) -> None:
    """Filtered regressor ``omega/(s + lambda1)`` from the filter bank (partial fractions, exact)."""
    l1 = ep[P_LAM]
    zeta[0] = es[S_V]
    zeta[4] = es[S_W]
    for i in range(1, 4):
        d = l1 - ep[P_LAM + i]
        zeta[i] = (es[S_V + i] - es[S_V]) / d
        zeta[4 + i] = (es[S_W + i] - es[S_W]) / d


@numba.njit(cache=True)
def _prediction(ep: np.ndarray, es: np.ndarray, zeta: np.ndarray) -> float:
    """Static observer output ``thetahat' zeta + lambda1 v1`` (what xhat1 tends to for frozen thetahat)."""
    acc = ep[P_LAM] * es[S_V]
    for i in range(8):
        acc += es[S_THETA + i] * zeta[i]
    return acc


@numba.njit(cache=True)
def _physical_regression(ep: np.ndarray, es: np.ndarray, y: float, curv: float) -> None:
    """Advance the 5th-order chains and form ``(z, phi_m, phi_b, phi_k)`` (spec §4.3)."""
    c = es[S_PHY_CHAIN:S_PHY_CHAIN + 10]
    if es[S_NSAMP] > 0.0:
        yp = es[S_YPREV]
        up = es[S_UPREV]
        new = np.empty(10)
        for i in range(5):
            accf = ep[P_PHY_G0 + i] * yp + ep[P_PHY_G1 + i] * y + ep[P_PHY_GC + i] * curv
            accu = ep[P_PHY_HU + i] * up
            for j in range(i + 1):  # lower-triangular (Jordan chain)
                accf += ep[P_PHY_AF + 5 * i + j] * c[j]
                accu += ep[P_PHY_AU + 5 * i + j] * c[5 + j]
            new[i] = accf
            new[5 + i] = accu
        for i in range(10):
            c[i] = new[i]
    for r in range(4):
        acc = 0.0
        for j in range(10):
            acc += ep[P_PHY_R + 10 * r + j] * c[j]
        es[S_PHY_REG + r] = acc


@numba.njit(cache=True)
def _finite8(x: np.ndarray, off: int) -> bool:
    for i in range(8):
        if not np.isfinite(x[off + i]):
            return False
    return True


@numba.njit(cache=True)
def est_update(kind: int, ep: np.ndarray, es: np.ndarray, y: float, adapt: bool) -> None:
    """Take the force sample ``y`` [N] at this instant; the input held since the last sample is ``es[S_UPREV]``.

    Advances the filters and the observer, then (if ``adapt``) the parameter estimate.
    """
    if kind == NONE:
        return
    nsamp = es[S_NSAMP]
    first = nsamp == 0.0
    zeta = np.empty(8)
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
        _physical_regression(ep, es, y, curv)
    _zeta(ep, es, zeta)
    # Observer (13): xhat1 integrated exactly while thetahat is held between samples.
    q_new = _prediction(ep, es, zeta)
    if first:
        es[S_XHAT] = q_new + es[S_XHAT] - es[S_QPREV]
    else:
        es[S_XHAT] = q_new + ep[P_PHI] * (es[S_XHAT] - es[S_QPREV])
    e1 = es[S_XHAT] - y
    es[S_E1] = e1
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
            zscale = ep[P_RLS_ZSCALE]
            phi = np.empty(8)
            for i in range(8):
                phi[i] = zeta[i] * ep[P_THNOM + i] / zscale
            z = (y - ep[P_LAM] * es[S_V]) / zscale
            rls_update(es[S_RLS_VARTHETA:S_RLS_VARTHETA + 8], es[S_RLS_P:S_RLS_P + 64], phi, z,
                       ep[P_RLS_FORGET], ep[P_RLS_PMAX], ep[P_RLS_PMIN])
            for i in range(8):
                es[S_THETA + i] = es[S_RLS_VARTHETA + i] * ep[P_THNOM + i]
            if es[S_THETA + 4] < ep[P_B1FLOOR]:
                es[S_THETA + 4] = ep[P_B1FLOOR]
        else:
            zscale = ep[P_PHY_ZSCALE]
            phi = np.empty(3)
            for i in range(3):
                phi[i] = es[S_PHY_REG + 1 + i] * ep[P_PHY_NOM + i] / zscale
            rls_update(es[S_PHY_VARTHETA:S_PHY_VARTHETA + 3], es[S_PHY_P:S_PHY_P + 9], phi,
                       es[S_PHY_REG] / zscale, ep[P_PHY_FORGET], 1e300, 0.0)
            for i in range(3):
                v = es[S_PHY_VARTHETA + i] * ep[P_PHY_NOM + i]
                # Projection onto the known box: clip the value used, never the RLS state.
                v = min(max(v, ep[P_PHY_LO + i]), ep[P_PHY_HI + i])
                es[S_WP + i] = v
            canonical_from_physical(ep[P_PHY_GRIP:P_PHY_GRIP + 5], es[S_WP], es[S_WP + 1], es[S_WP + 2],
                                    ep[P_LAM + 1:P_LAM + 4], es[S_THETA:S_THETA + 8])
        if not _finite8(es, S_THETA):
            es[S_STATUS] = 1.0
        # thetahat jumps: xhat1 is continuous, so the observer's deviation from the new prediction jumps.
    es[S_QPREV] = _prediction(ep, es, zeta) if es[S_STATUS] == 0.0 else q_new
    for i in range(3):
        es[S_XHAT + 1 + i] = (es[S_THETA + 1 + i] * es[S_V + 1 + i] + es[S_THETA + 5 + i] * es[S_W + 1 + i]
                              + es[S_EPS + i])
    es[S_YPREV2] = es[S_YPREV]
    es[S_YPREV] = y
    es[S_NSAMP] = min(nsamp + 1.0, 3.0)


@numba.njit(cache=True)
def est_set_input(es: np.ndarray, u: float) -> None:
    """Record the input ``u`` [V] applied (held) from this sample to the next."""
    es[S_UPREV2] = es[S_UPREV]
    es[S_UPREV] = u
