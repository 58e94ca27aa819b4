"""The hybrid plant against closed forms: free motion of the finger under a constant voltage (L_a = 0 and
L_a > 0), the sensor's and the workpiece's free relaxation, the touch time, the touch force jump
b_s (v_r - v_w), the encoder, and a graze that touches and leaves between two samples.

Every expected value is computed here from the formulas of spec §2/§8 (lumped M, B, K_u), typed in again.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from gripforce.params import SOFT, Gripper, Workpiece
from gripforce.plant import hybrid

TS = 1e-4


def _lumped(g: Gripper) -> dict[str, float]:
    ratio2 = (g.n / g.r) ** 2
    return {"M": g.m_r + ratio2 * g.J_m, "B": g.b_r + ratio2 * (g.B_m + g.k_t * g.k_e / g.R_a),
            "B_mech": g.b_r + ratio2 * g.B_m, "K_u": g.A_m * g.n * g.k_t / (g.r * g.R_a),
            "kf": g.n * g.k_t / g.r, "kv": g.k_e * g.n / g.r}


def _free_motion(g: Gripper, u: float, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """x_r(t), v_r(t) from rest under a constant u, L_a = 0: M dv/dt = K_u u - B v."""
    c = _lumped(g)
    tau = c["M"] / c["B"]
    v_inf = c["K_u"] * u / c["B"]
    t = np.asarray(t, dtype=float)
    v = -v_inf * np.expm1(-t / tau)
    x = v_inf * (t + tau * np.expm1(-t / tau))
    return x, v


def _record(p: np.void) -> np.void:
    return hybrid.initial_state(p)


def _nonneg(out: dict) -> None:
    assert np.all(out["force_N"] >= 0.0)


@pytest.mark.parametrize("u", [3.0, -2.0, 24.0])
def test_free_motion_without_inductance(u):
    g = Gripper()
    gap = 0.5  # never reached (the finger travels 0.3 m at most)
    p = hybrid.build(g, SOFT, gap, TS)
    out = hybrid.simulate(p, np.full(3000, u))
    _nonneg(out)
    x_ref, v_ref = _free_motion(g, u, out["t_s"])
    x_r = out["x"][:, 0] + gap
    # the state holds X_r = x_r - g, so rounding is relative to the gap: 3000 steps of a few ulp of 0.1 m
    assert np.abs(x_r - x_ref).max() <= 1e-12 * gap
    assert np.abs(out["x"][:, 2] - v_ref).max() <= 1e-12 * np.abs(v_ref).max()
    c = _lumped(g)
    i_ref = (g.A_m * u - c["kv"] * v_ref) / g.R_a  # algebraic current, eq. (4) with L_a = 0
    assert np.abs(out["current_A"][1:] - i_ref[1:]).max() <= 1e-12 * abs(g.A_m * u / g.R_a)
    assert len(out["event_t_s"]) == 0


def test_free_motion_with_inductance():
    # M dv/dt = kf i - B_mech v, L_a di/dt = A_m u - R_a i - kv v, from rest: v = v_inf + c1 e^{s1 t} + c2 e^{s2 t}
    # with v(0) = 0 and dv/dt(0) = kf i(0)/M = 0.
    g = Gripper(L_a=0.24e-3)
    u = 5.0
    c = _lumped(g)
    roots = np.roots([c["M"] * g.L_a, c["M"] * g.R_a + g.L_a * c["B_mech"], g.R_a * c["B_mech"] + c["kf"] * c["kv"]])
    s1, s2 = complex(roots[0]), complex(roots[1])
    v_inf = c["kf"] * g.A_m * u / (g.R_a * c["B_mech"] + c["kf"] * c["kv"])
    c1 = -v_inf * s2 / (s2 - s1)
    c2 = v_inf * s1 / (s2 - s1)
    p = hybrid.build(g, SOFT, 0.1, TS)
    out = hybrid.simulate(p, np.full(3000, u))
    t = out["t_s"]
    v_ref = (v_inf + c1 * np.exp(s1 * t) + c2 * np.exp(s2 * t)).real
    x_ref = (v_inf * t + c1 * np.expm1(s1 * t) / s1 + c2 * np.expm1(s2 * t) / s2).real
    dv_ref = (c1 * s1 * np.exp(s1 * t) + c2 * s2 * np.exp(s2 * t)).real
    i_ref = (c["M"] * dv_ref + c["B_mech"] * v_ref) / c["kf"]
    assert np.abs(out["x"][:, 0] + 0.1 - x_ref).max() <= 1e-12 * 0.1
    assert np.abs(out["x"][:, 2] - v_ref).max() <= 1e-11 * np.abs(v_ref).max()
    assert np.abs(out["current_A"] - i_ref).max() <= 1e-10 * np.abs(i_ref).max()


def test_sensor_free_relaxation():
    # In free mode the massless sensor obeys b_s dq/dt + k_s q = 0: q = q0 exp(-k_s t / b_s).
    g = Gripper()
    p = hybrid.build(g, SOFT, 0.01, TS)
    s = _record(p)
    s["x"][4] = 2e-4
    out = hybrid.simulate(p, np.zeros(100), s)
    q_ref = 2e-4 * np.exp(-g.k_s / g.b_s * out["t_s"])
    assert np.abs(out["x"][:, 4] - q_ref).max() <= 1e-13 * 2e-4
    _nonneg(out)
    assert np.all(out["force_N"] == 0.0)


@pytest.mark.parametrize(("k_w", "b_w", "m_w"), [(100.0, 1000.0, 0.1), (1e4, 100.0, 1.0), (5e3, 300.0, 0.01)])
def test_workpiece_free_relaxation(k_w, b_w, m_w):
    # m_w x'' + b_w x' + k_w x = 0 from x0, v0: x = Re(c1 e^{r1 t} + c2 e^{r2 t}), c1 + c2 = x0, r1 c1 + r2 c2 = v0.
    w = Workpiece(k_w=k_w, b_w=b_w, m_w=m_w)
    p = hybrid.build(Gripper(), w, 0.01, TS)
    s = _record(p)
    x0, v0 = 1e-3, 0.05
    s["x"][1], s["x"][3] = x0, v0
    out = hybrid.simulate(p, np.zeros(2000), s)
    disc = complex(b_w**2 - 4.0 * m_w * k_w) ** 0.5
    r1, r2 = (-b_w + disc) / (2 * m_w), (-b_w - disc) / (2 * m_w)
    c1 = (v0 - r2 * x0) / (r1 - r2)
    c2 = x0 - c1
    t = out["t_s"]
    x_ref = (c1 * np.exp(r1 * t) + c2 * np.exp(r2 * t)).real
    assert np.abs(out["x"][:, 1] - x_ref).max() <= 1e-12 * x0
    assert len(out["event_t_s"]) == 0


def test_touch_time_and_force_jump():
    # The gap is the closed-form position at t* = 0.02 s - 1 ps: the touch falls 1 ps before sample 200,
    # where the force is then the damper's share b_s (v_r - v_w) = b_s v_r(t*) (the workpiece at rest, q = 0)
    # plus 1 ps of its rate dF/dt = k_s v + b_s (a_r - a_w).
    g = Gripper()
    u = 3.0
    c = _lumped(g)
    t_star = 200 * TS - 1e-12
    gap = float(_free_motion(g, u, t_star)[0])
    p = hybrid.build(g, SOFT, gap, TS)
    out = hybrid.simulate(p, np.full(201, u))
    _nonneg(out)
    t_touch = brentq(lambda t: float(_free_motion(g, u, t)[0]) - gap, 0.019, 0.0201, xtol=1e-18, rtol=1e-15)
    assert out["event_kind"].tolist() == [hybrid.EV_TOUCH]
    assert abs(out["event_t_s"][0] - t_touch) <= 2e-13  # the touch fires 1e-14 m (TOL_GAP_M) past the surface
    v = float(_free_motion(g, u, t_touch)[1])
    F0 = g.b_s * v
    a_r = (c["K_u"] * u - c["B"] * v - F0) / c["M"]
    a_w = F0 / SOFT.m_w
    F_expected = F0 + (200 * TS - t_touch) * (g.k_s * v + g.b_s * (a_r - a_w))
    assert F0 > 2.0  # about 2 N at the 0.1 m/s of the spec's example
    assert abs(out["force_N"][200] - F_expected) <= 2e-9
    assert out["force_N"][199] == 0.0


def test_graze_between_two_samples():
    # Push at 3 V for 15 ms, then -24 V: the free finger peaks at a closed-form x_max and comes back. With the
    # gap 1 nm short of x_max it touches and leaves inside one period: both sample ends are in free mode.
    g = Gripper()
    c = _lumped(g)
    tau = c["M"] / c["B"]
    t1 = 150 * TS
    x1, v1 = (float(a) for a in _free_motion(g, 3.0, t1))
    v_inf2 = c["K_u"] * -24.0 / c["B"]
    dt_max = tau * math.log((v1 - v_inf2) / -v_inf2)  # v = 0
    x_max = x1 + v_inf2 * dt_max + (v1 - v_inf2) * tau * -math.expm1(-dt_max / tau)
    u = np.r_[np.full(150, 3.0), np.full(60, -24.0)]
    k_peak = int((t1 + dt_max) // TS)
    frac = (t1 + dt_max) / TS - k_peak
    assert 0.05 < frac < 0.95  # the peak is well inside a period, so a graze is invisible at the samples

    p = hybrid.build(g, SOFT, x_max - 1e-9, TS)
    out = hybrid.simulate(p, u)
    _nonneg(out)
    assert out["event_kind"].tolist() == [hybrid.EV_TOUCH, hybrid.EV_RELEASE]
    t_touch, t_release = out["event_t_s"]
    assert int(t_touch // TS) == int(t_release // TS) == k_peak
    assert out["mode"][k_peak] == hybrid.FREE and out["mode"][k_peak + 1] == hybrid.FREE

    def x_after(dt: float) -> float:
        return x1 + v_inf2 * dt + (v1 - v_inf2) * tau * -math.expm1(-dt / tau)

    t_ref = t1 + brentq(lambda dt: x_after(dt) - (x_max - 1e-9), 0.0, dt_max, xtol=1e-18, rtol=1e-15)
    assert abs(t_touch - t_ref) <= 1e-9
    assert t_release - t_touch < 2 * (dt_max + t1 - t_touch)

    # 1 nm beyond the peak: no event at all
    miss = hybrid.simulate(hybrid.build(g, SOFT, x_max + 1e-9, TS), u)
    assert len(miss["event_t_s"]) == 0
    assert np.all(miss["mode"] == hybrid.FREE)


def test_encoder_quantises_the_closed_form_position():
    g = Gripper(counts_per_rev=4096)
    p = hybrid.build(g, SOFT, 1.0, TS)
    out = hybrid.simulate(p, np.full(2000, 3.0))
    x_ref, _ = _free_motion(g, 3.0, out["t_s"])
    counts_per_m = 4096 * g.n / (2 * math.pi * g.r)  # theta_m = (n/r) x_r; 4096 counts per 2 pi
    count_ref = np.floor(counts_per_m * x_ref + 0.5).astype(np.int64)
    assert np.array_equal(out["encoder_count"], count_ref)
    assert out["encoder_count"][-1] > 10_000
    s = out["state"]
    pos = hybrid.encoder_position(p, s)
    assert pos == pytest.approx(count_ref[-1] / counts_per_m, rel=1e-15)
    assert abs(pos - x_ref[-1]) <= 0.5 / counts_per_m * (1 + 1e-12)


def test_no_encoder():
    p = hybrid.build(Gripper(), SOFT, 1.0, TS)
    out = hybrid.simulate(p, np.full(100, 3.0))
    assert np.all(out["encoder_count"] == 0)
    assert math.isnan(hybrid.encoder_position(p, out["state"]))
    assert hybrid.finger_position(p, out["state"]) == pytest.approx(float(_free_motion(Gripper(), 3.0, 0.01)[0]),
                                                                    rel=1e-12)
