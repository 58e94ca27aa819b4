"""The canonical filter bank and observer that the canonical-form estimators share (spec §4.1–4.2).

The bank ``v_j = y/(s + lambda_j)``, ``w_j = u/(s + lambda_j)`` (j = 1..4) is discretised exactly: a first-order
hold on the sampled force, corrected by its curvature, and a zero-order hold on the held input. The observer
(13) runs with the current estimate: ``xhat_i = ahat_i v_i + bhat_i w_i + eps_i`` (``eps_i`` decays as
``exp(-lambda_i t)``, the observer identity) and ``xhat_1`` is integrated exactly for piecewise-constant
``thetahat``.

An estimator built on the bank puts :data:`PARAM_FIELDS` in its parameter layout and :data:`STATE_FIELDS` in
its state layout; the functions below read them by name, whatever else the records hold.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numba
import numpy as np

from gripforce.canonical import canonical_from_workpiece
from gripforce.estimators.base import REF_AMP_V, REF_FREQS_HZ, EstimatorConfig, excitation_scale, new_output
from gripforce.layout import SINGLE_PRECISION, new_record
from gripforce.params import Gripper, Workpiece
from gripforce.plant import Plant, hold_weights, zoh

PARAM_FIELDS = (
    ("lam", 4),  # lambda_1..4 [1/s]
    ("phi", 4),  # exp(-lambda_j Ts)
    ("phi_m1", 4),  # exp(-lambda_j Ts) - 1, computed in double (the single-precision C updates by increments)
    ("g0", 4), ("g1", 4),  # first-order-hold weights of y[k-1] and y[k]
    ("gc", 4),  # weight of the curvature estimate (second-order correction of the hold)
    ("h", 4),  # zero-order-hold weight of u[k-1]
    ("thnom", 8),  # nominal canonical theta (initial estimate and scaling)
    ("b1floor", 1),  # projection floor on bhat_1 [N/(V*s)]
    ("hfgain", 1),  # known first Markov parameter C_p B_p [N/(V*s)]: the slope jump per volt of input step
    ("ts", 1),  # sample period [s]
    ("invd", 3),  # 1/(lambda_1 - lambda_i), i = 2..4
    ("conf0", 1), ("conf1", 1),  # log10 of the covariance at which the confidence leaves 0 and reaches 1
    ("confl0", 1), ("confl1", 1),  # the same two thresholds, linear
    ("e1a", 1),  # 1 - exp(-Ts/tau): low-pass of e1 for the consistency check
    ("e1ok", 1), ("e1bad", 1),  # observer-error bias [N] below which the model is consistent, above which not
)
STATE_FIELDS = (
    ("nsamp", 1),  # samples seen so far (capped at 3)
    ("dprev", 1),  # curvature estimate (corrected second difference) centred on the previous-but-one sample
    ("yprev", 1), ("yprev2", 1),  # y[k-1], y[k-2] [N]
    ("uprev", 1), ("uprev2", 1),  # input held on [k-1, k) and on [k-2, k-1) [V]
    ("eps", 3),  # eps_2..4, the decaying observer-identity residual
    ("qprev", 1),  # static prediction thetahat' zeta + lambda_1 v_1 after the previous sample
    ("e1lp", 1),  # low-passed observer error e1 [N]: its bias, which sensor noise averages out of
    ("confp", 1),  # the covariance part of the confidence
    ("zeta", 8),  # filtered regressor omega/(s + lambda_1)
)


@numba.njit(cache=True, inline="always")
def bank_advance(p, s, out, y: float) -> float:
    """Advance the filter bank to the sample ``y`` [N]; returns the curvature estimate used by the hold.

    The curvature of y on the last interval [k-1, k]: the second difference centred on k-1, less the known slope
    jump C_p B_p (u[k-1] - u[k-2]) at that kink, estimates it there; extrapolating the last two such estimates to
    the middle of the interval makes the corrected hold exact to fourth order in Ts (the kinks of the second
    derivative then cancel to a second difference of u).
    """
    nsamp = s.nsamp
    curv = 0.0
    if nsamp >= 2.0:
        Ts = p.ts
        d_now = (y - 2.0 * s.yprev + s.yprev2 - p.hfgain * (s.uprev - s.uprev2) * Ts) / (Ts * Ts)
        curv = 1.5 * d_now - 0.5 * s.dprev if nsamp >= 3.0 else d_now
        s.dprev = d_now
    if nsamp != 0.0:
        # Filters start at rest at the first sample (the plant is at rest in contact at F = 0).
        yp = s.yprev
        up = s.uprev
        for j in range(4):
            if SINGLE_PRECISION:
                # Increment form with phi - 1 computed in double: rounding phi = exp(-lambda Ts) itself to float would
                # move the slow poles (phi = 0.9995 at lambda = 5/s, Ts = 1e-4 s) by ~6e-5 relative and bias the
                # canonical states xhat_i = ahat_i v_i + bhat_i w_i, which are O(1e4) and cancel in u_eq.
                out.v[j] = out.v[j] + (p.phi_m1[j] * out.v[j] + p.g0[j] * yp + p.g1[j] * y + p.gc[j] * curv)
                out.w[j] = out.w[j] + (p.phi_m1[j] * out.w[j] + p.h[j] * up)
            else:
                out.v[j] = p.phi[j] * out.v[j] + p.g0[j] * yp + p.g1[j] * y + p.gc[j] * curv
                out.w[j] = p.phi[j] * out.w[j] + p.h[j] * up
        for i in range(3):
            s.eps[i] *= p.phi[1 + i]
    return curv


@numba.njit(cache=True, inline="always")
def _zeta(p, s, out) -> None:
    """Filtered regressor ``omega/(s + lambda_1)`` from the filter bank (partial fractions, exact)."""
    s.zeta[0] = out.v[0]
    s.zeta[4] = out.w[0]
    for i in range(1, 4):
        inv_d = p.invd[i - 1]
        s.zeta[i] = (out.v[i] - out.v[0]) * inv_d
        s.zeta[4 + i] = (out.w[i] - out.w[0]) * inv_d


@numba.njit(cache=True, inline="always")
def prediction(p, s, out) -> float:
    """Static observer output ``thetahat' zeta + lambda_1 v_1`` (what xhat_1 tends to for frozen thetahat)."""
    acc = p.lam[0] * out.v[0]
    for i in range(8):
        acc += out.theta[i] * s.zeta[i]
    return acc


@numba.njit(cache=True, inline="always")
def bank_observe(p, s, out, y: float) -> float:
    """The observer (13) at the new sample: ``xhat_1`` and ``e1``; returns the new static prediction."""
    _zeta(p, s, out)
    # xhat_1 integrated exactly while thetahat is held between samples.
    q_new = prediction(p, s, out)
    if s.nsamp == 0.0:
        out.xhat[0] = q_new + out.xhat[0] - s.qprev
    else:
        out.xhat[0] = q_new + p.phi[0] * (out.xhat[0] - s.qprev)
    e1 = out.xhat[0] - y
    out.e1 = e1
    s.e1lp += p.e1a * (e1 - s.e1lp)
    return q_new


@numba.njit(cache=True, inline="always")
def consistency(p, s, out) -> None:
    """Confidence = covariance part times consistency: a model that cannot predict the force (an estimate
    pinned at the box, a wrong gripper model) is not trusted however small its covariance."""
    bias = abs(s.e1lp)
    cons = min(1.0, max(0.0, (p.e1bad - bias) / (p.e1bad - p.e1ok)))
    out.confidence = s.confp * cons


@numba.njit(cache=True, inline="always")
def bank_finish(p, s, out, y: float, q_new: float) -> None:
    """After adaptation: the observer's prediction and ``xhat_2..4`` for the new estimate; shift the samples."""
    out_ok = out.status == 0.0
    s.qprev = prediction(p, s, out) if out_ok else q_new
    for i in range(3):
        out.xhat[1 + i] = out.theta[1 + i] * out.v[1 + i] + out.theta[5 + i] * out.w[1 + i] + s.eps[i]
    s.yprev2 = s.yprev
    s.yprev = y
    s.nsamp = min(s.nsamp + 1.0, 3.0)


@numba.njit(cache=True, inline="always")
def set_input(p, s, out, u: float) -> None:
    """Record the input ``u`` [V] applied (held) from this sample to the next."""
    s.uprev2 = s.uprev
    s.uprev = u


@numba.njit(cache=True, inline="always")
def confidence(p, p_worst: float) -> float:
    """0 while the worst scaled variance is above 10^conf0, 1 below 10^conf1, log-linear between."""
    if not p_worst > p.confl1:
        return 1.0
    if p_worst >= p.confl0:
        return 0.0
    c = (p.conf0 - math.log10(p_worst)) / (p.conf0 - p.conf1)
    return min(1.0, max(0.0, c))


@numba.njit(cache=True, inline="always")
def finite8(x) -> bool:
    """Whether the 8 entries of ``x`` are finite."""
    for i in range(8):
        if not math.isfinite(x[i]):
            return False
    return True


# ------------------------------------------------------------------------------------------------ packing
def bank_values(cfg: EstimatorConfig, gripper: Gripper, Ts: float, nominal: Workpiece) -> dict[str, Any]:
    """The :data:`PARAM_FIELDS` values for a configuration, a gripper model, a period and a nominal workpiece."""
    lam = np.array([cfg.lambda1, *cfg.lambdas])
    vals: dict[str, Any] = {"lam": lam}
    phi = np.empty(4)
    g0 = np.empty(4)
    g1 = np.empty(4)
    gc = np.empty(4)
    h = np.empty(4)
    for j, lj in enumerate(lam):
        ad, a0, a1, ac = hold_weights(np.array([[-lj]]), np.array([1.0]), Ts)
        phi[j], g0[j], g1[j], gc[j] = ad[0, 0], a0[0], a1[0], ac[0]
        h[j] = zoh(np.array([[-lj]]), np.array([1.0]), Ts)[1][0]
    a_nom, b_nom = canonical_from_workpiece(gripper, nominal, cfg.lambdas)
    conf0 = math.log10(cfg.confidence_from * Ts / 1e-4)
    conf1 = math.log10(cfg.confidence_full * Ts / 1e-4)
    vals.update(phi=phi, phi_m1=phi - 1.0, g0=g0, g1=g1, gc=gc, h=h, thnom=np.concatenate([a_nom, b_nom]),
                b1floor=cfg.b1_floor, hfgain=gripper.hf_gain, ts=Ts, invd=1.0 / (lam[0] - lam[1:]),
                conf0=conf0, conf1=conf1, confl0=10.0**conf0, confl1=10.0**conf1,
                e1a=-math.expm1(-Ts / cfg.consistency_tau_s), e1ok=cfg.consistency_ok_N * Ts / 1e-4,
                e1bad=cfg.consistency_bad_N * Ts / 1e-4)
    return vals


def nominal_transfer(gripper: Gripper, nominal: Workpiece) -> Callable[[np.ndarray], np.ndarray]:
    """``G(s)`` of the nominal plant, for the signal scales of the regressions."""
    num, den = Plant(gripper=gripper, workpiece=nominal).tf

    def G(s: np.ndarray) -> np.ndarray:
        return np.polyval(num, s) / np.polyval(den, s)

    return G


def reference_scale(transfer: Callable[[np.ndarray], np.ndarray]) -> float:
    """RMS of ``transfer(s) u`` under the reference multisine (spec §6)."""
    return excitation_scale(transfer, REF_FREQS_HZ, REF_AMP_V)


def pack_bank(cfg: EstimatorConfig, gripper: Gripper, Ts: float, nominal: Workpiece, params: np.dtype,
              state: np.dtype) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
    """Records of an estimator built on the bank, with the bank's fields filled and the nominal estimate.

    Returns ``(p, s, out, bank)``; the estimator fills its own fields. ``out.theta`` starts at the nominal
    canonical theta, ``out.workpiece`` at NaN (no workpiece estimate).
    """
    bank = bank_values(cfg, gripper, Ts, nominal)
    p = new_record(params, bank)
    s = new_record(state)
    out = new_output({"theta": bank["thnom"]})
    return p, s, out, bank
