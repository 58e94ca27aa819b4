"""Properties of the hybrid plant: today's plant bit for bit in the limit g = 0, L_a = 0, no limit, no
release; the force is never negative; energy bookkeeping over trajectories with events; the two entry
points agree; the compiled step allocates nothing; bad parameters are refused by name.
"""

from __future__ import annotations

import dataclasses
import math
import re

import numba
import numpy as np
import pytest

from gripforce.errors import ParameterError
from gripforce.params import HARD, SOFT, Gripper, Workpiece
from gripforce.plant import hybrid
from gripforce.simulate import Protocol, Scenario, simulate
from hybrid_ref import random_input


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.int64)


# ------------------------------------------------------------------------------------------- bit identity
@pytest.mark.parametrize("workpiece", [SOFT, HARD], ids=["soft", "hard"])
def test_engine_bit_for_bit_over_a_long_random_input(workpiece):
    # The engine (engine.run_case through simulate) in open loop for 10 s on a random telegraph command that
    # keeps the grasp, then 0.1 s of closed-loop vss: the hybrid plant fed the engine's held commands
    # (trace u_V) must give its true force (trace y_true_N) in every bit.
    rng = np.random.default_rng(13)
    n = 100_000
    excitation = np.repeat(rng.uniform(0.3, 4.0, n // 50), 50)
    sc = Scenario(protocol=Protocol(identification_s=10.0, force_phase_s=0.1), controller="vss", estimator="none",
                  workpiece=workpiece)
    res = simulate(scenario=sc, excitation=excitation)
    y, u = res.signals["y_true_N"], res.signals["u_V"]
    assert res.termination == "completed"
    assert y[1:].min() > 0.0  # the precondition: no release, so the hybrid plant stays in contact
    p = hybrid.build(sc.gripper, sc.workpiece, 0.0, sc.sample_period_s)
    out = hybrid.simulate(p, u)
    assert len(out["event_t_s"]) == 0
    assert np.array_equal(_bits(out["force_N"][: len(y)]), _bits(y))


def test_engine_bit_for_bit_reference_protocol():
    # The default scenario (spec §6: identification multisine, then vss-ao with the physical estimator).
    res = simulate(scenario=Scenario())
    y, u = res.signals["y_true_N"], res.signals["u_V"]
    assert y[1:].min() > 0.0
    sc = res.scenario
    out = hybrid.simulate(hybrid.build(sc.gripper, sc.workpiece, 0.0, sc.sample_period_s), u)
    assert np.array_equal(_bits(out["force_N"][: len(y)]), _bits(y))


def test_step_and_step_cached_agree_bit_for_bit():
    @numba.njit
    def run_cached(p, s, u, f):
        x0, x1, x2, x3, x4, x5 = s.x[0], s.x[1], s.x[2], s.x[3], s.x[4], s.x[5]
        for k in range(u.shape[0]):
            x0, x1, x2, x3, x4, x5 = hybrid.step_cached(p, s, x0, x1, x2, x3, x4, x5, u[k])
            f[k] = hybrid.force(p, s)
            if (x0 != s.x[0] or x1 != s.x[1] or x2 != s.x[2] or x3 != s.x[3] or x4 != s.x[4]
                    or x5 != s.x[5]):
                return k  # the returned state must be the record's
        return -1

    rng = np.random.default_rng(7)
    for g in (Gripper(), Gripper(L_a=0.24e-3, i_max=5.0)):
        u = random_input(rng, 3000)
        p = hybrid.build(g, Workpiece(k_w=2e3, b_w=300.0, m_w=0.05), 0.003, 1e-4)
        ref = hybrid.simulate(p, u)
        f = np.empty(len(u))
        assert run_cached(p, hybrid.initial_state(p), u, f) == -1
        assert np.array_equal(_bits(f), _bits(ref["force_N"][1:]))
        assert len(ref["event_t_s"]) >= 2


@pytest.mark.parametrize(
    ("gripper", "workpiece", "Ts"),
    [(Gripper(), Workpiece(k_w=2e3, b_w=300.0, m_w=0.05), 1e-4),
     (Gripper(L_a=0.24e-3), Workpiece(k_w=2e3, b_w=300.0, m_w=0.05), 1e-4),
     (Gripper(L_a=0.24e-3, i_max=5.0), Workpiece(k_w=2e3, b_w=300.0, m_w=0.05), 1e-4),
     (Gripper(i_max=5.0), Workpiece(k_w=2e3, b_w=300.0, m_w=0.05), 1e-4),
     # at 1 ms the force of a heavy soft part stays below the worst-case bound: the tracked regime
     (Gripper(), Workpiece(k_w=100.0, b_w=100.0, m_w=1.0), 1e-3)],
    ids=["plain", "L_a", "L_a,limit", "limit", "tracked"])
def test_fast_path_and_slow_path_agree_bit_for_bit(gripper, workpiece, Ts):
    # With every no-event bound disabled (U = inf), each period takes the slow path: dyadic certification and
    # event location. A period without an event must still end with the very bits of the fast path.
    rng = np.random.default_rng(11)
    u = random_input(rng, 3000 if Ts == 1e-4 else 800)
    p = hybrid.build(gripper, workpiece, 0.003, Ts)
    fast = hybrid.simulate(p, u)
    arr = np.empty(1, dtype=p.dtype)
    arr[0] = p
    slow_p = arr[0]
    slow_p["U"][:] = np.inf
    slow_p["Uv"][:] = np.inf
    slow = hybrid.simulate(slow_p, u)
    assert np.array_equal(_bits(fast["x"]), _bits(slow["x"]))
    assert np.array_equal(_bits(fast["force_N"]), _bits(slow["force_N"]))
    assert np.array_equal(fast["event_kind"], slow["event_kind"])
    assert np.array_equal(_bits(fast["event_t_s"]), _bits(slow["event_t_s"]))
    assert len(fast["event_t_s"]) >= 2


# --------------------------------------------------------------------------------------------- force >= 0
@pytest.mark.parametrize("seed", range(12))
def test_force_never_negative(seed):
    rng = np.random.default_rng(500 + seed)
    w = Workpiece(k_w=float(rng.uniform(100.0, 1e4)), b_w=float(rng.uniform(100.0, 1000.0)),
                  m_w=float(np.exp(rng.uniform(np.log(0.01), np.log(1.0)))))
    g = Gripper(L_a=0.24e-3 if seed % 2 else 0.0, i_max=5.0 if seed % 3 == 0 else 0.0)
    u = random_input(rng, 5000)
    out = hybrid.simulate(hybrid.build(g, w, float(rng.uniform(0.0, 0.01)), 1e-4), u)
    assert np.all(out["force_N"] >= 0.0)
    assert np.all(out["force_N"][(out["mode"] & 1) == 0] == 0.0)  # free: no force
    assert out["event_kind"].tolist().count(hybrid.EV_RELEASE) >= 1  # the pulls do release


# ------------------------------------------------------------------------------------- energy bookkeeping
def _energy_residual(g: Gripper, w: Workpiece, gap: float, u_coarse: np.ndarray, Ts: float, sub: int
                     ) -> tuple[float, float, int]:
    """Work of the motor force against the change of kinetic and potential energy plus the dissipation.

    The plant runs at Ts/sub with each command held for sub steps; the integrals are trapezoidal over those
    samples (the motor force is K_u u - (electrical damping) when L_a = 0, kf i otherwise).
    """
    h = Ts / sub
    p = hybrid.build(g, w, gap, h)
    u = np.repeat(u_coarse, sub)
    out = hybrid.simulate(p, u)
    x, i_a = out["x"], out["current_A"]
    ratio2 = (g.n / g.r) ** 2
    M = g.m_r + ratio2 * g.J_m
    contact = (out["mode"] & 1) == 1
    q = np.where(contact, x[:, 0] - x[:, 1], x[:, 4])
    q_dot = np.where(contact, x[:, 2] - x[:, 3], -g.k_s / g.b_s * x[:, 4])  # free: b_s dq/dt = -k_s q
    E = 0.5 * M * x[:, 2] ** 2 + 0.5 * w.m_w * x[:, 3] ** 2 + 0.5 * g.k_s * q**2 + 0.5 * w.k_w * x[:, 1] ** 2
    v = x[:, 2]
    if g.L_a == 0.0 and g.i_max == 0.0:
        K_u = g.A_m * g.n * g.k_t / (g.r * g.R_a)
        B = g.b_r + ratio2 * (g.B_m + g.k_t * g.k_e / g.R_a)
        work = np.sum(0.5 * K_u * u * (v[:-1] + v[1:])) * h  # u[k] holds over [k h, (k+1) h]
        loss_r = B * v**2
    else:
        kf = g.n * g.k_t / g.r
        p_in = kf * i_a * v
        work = np.sum(0.5 * (p_in[:-1] + p_in[1:])) * h
        loss_r = (g.b_r + ratio2 * g.B_m) * v**2
    loss = loss_r + g.b_s * q_dot**2 + w.b_w * x[:, 3] ** 2
    dissipated = np.sum(0.5 * (loss[:-1] + loss[1:])) * h
    return work - (E[-1] - E[0]) - dissipated, work, len(out["event_t_s"])


@pytest.mark.parametrize(("gripper", "scale"), [(Gripper(), 1.0), (Gripper(L_a=0.24e-3, i_max=5.0), 6.0)],
                         ids=["L_a=0", "L_a,limit"])
def test_energy_bookkeeping_with_events(gripper, scale):
    # Approach, push, pull away: touch and release (and current-limit events with the second gripper). Quadrature
    # on 50 sub-steps per period; the balance closes to a few 1e-6 of the work. A reset that broke the
    # continuity of q, or a separation rule other than F = 0, would leave about 1e-3.
    u = scale * np.r_[np.full(300, 3.0), np.full(300, 1.0), np.full(300, -3.0)]
    w = Workpiece(k_w=1e3, b_w=300.0, m_w=0.05)
    res, work, n_ev = _energy_residual(gripper, w, 0.002, u, 1e-4, 50)
    assert n_ev >= 2
    assert work > 0.1
    assert abs(res) <= 1e-5 * work
    # and the residual is quadrature error: it shrinks as the sub-step does
    res_coarse, _, _ = _energy_residual(gripper, w, 0.002, u, 1e-4, 10)
    assert abs(res) < 0.5 * abs(res_coarse)


# ------------------------------------------------------------------------------------------ allocation
def test_compiled_step_allocates_nothing():
    @numba.njit
    def one(p, s, u):
        hybrid.step(p, s, u)
        x0, _, _, x3, _, _ = hybrid.step_cached(p, s, s.x[0], s.x[1], s.x[2], s.x[3], s.x[4], s.x[5], u)
        return x3 + (hybrid.force(p, s) + hybrid.current(p, s) + hybrid.encoder_count(p, s)
                + hybrid.encoder_position(p, s) + hybrid.finger_position(p, s) + hybrid.compression(p, s) + x0)

    p = hybrid.build(Gripper(L_a=0.24e-3, i_max=5.0, counts_per_rev=512), SOFT, 0.001, 1e-4)
    one(p, hybrid.initial_state(p), 1.0)
    ir = "".join(one.inspect_llvm().values())
    # everything the step calls is linked into this module; NRT_MemInfo_alloc* / NRT_Allocate would be heap
    assert "define" in ir and "fine_interval" in ir
    assert not re.search(r"NRT_(MemInfo_alloc|Allocate|MemInfo_new)", ir)


# ------------------------------------------------------------------------------------------- parameters
@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"gap_m": -1e-3}, "hybrid.gap_m"),
        ({"gap_m": math.nan}, "hybrid.gap_m"),
        ({"gap_m": "1"}, "hybrid.gap_m"),
        ({"sample_period_s": 0.0}, "hybrid.sample_period_s"),
        ({"sample_period_s": math.inf}, "hybrid.sample_period_s"),
        ({"sample_period_s": 10.0}, "hybrid.sample_period_s"),  # too long for 14 halvings
        ({"u_max_V": 0.0}, "hybrid.u_max_V"),
        ({"u_max_V": True}, "hybrid.u_max_V"),
    ],
)
def test_build_rejects_bad_values_by_name(kwargs, field):
    args = {"gap_m": 0.0, "sample_period_s": 1e-4, "u_max_V": 24.0} | kwargs
    with pytest.raises(ParameterError) as info:
        hybrid.build(Gripper(), SOFT, args["gap_m"], args["sample_period_s"], u_max_V=args["u_max_V"])
    assert info.value.field == field
    assert field in str(info.value)


@pytest.mark.parametrize(
    ("name", "value"),
    [("L_a", -1e-4), ("L_a", math.inf), ("i_max", -1.0), ("i_max", math.nan), ("counts_per_rev", -1),
     ("counts_per_rev", 1.5), ("counts_per_rev", True), ("counts_per_rev", "512"), ("counts_per_rev", 2**31)],
)
def test_gripper_rejects_bad_new_fields_by_name(name, value):
    with pytest.raises(ParameterError) as info:
        Gripper(**{name: value})
    assert info.value.field == f"gripper.{name}"
    assert f"gripper.{name}" in str(info.value)


def test_new_fields_defaults_and_domains():
    g = Gripper()
    assert (g.L_a, g.i_max, g.counts_per_rev) == (0.0, 0.0, 0)  # neglected, no limit, no encoder
    g2 = dataclasses.replace(g, L_a=0.24e-3, i_max=5.0, counts_per_rev=4096)
    assert (g2.L_a, g2.i_max, g2.counts_per_rev) == (0.24e-3, 5.0, 4096)
    assert type(g2.counts_per_rev) is int
