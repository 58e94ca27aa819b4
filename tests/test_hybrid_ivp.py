"""The hybrid plant against scipy's solve_ivp with event location (tests/hybrid_ref.py, typed in independently).

Targets (issue #13, item 1): force traces within 1e-8 N and event times within 1e-9 s, with the same events
in the same order, over random gaps (0-10 mm), workpieces over the box (k_w 100-1e4 N/m, b_w 100-1000
N*s/m, m_w 0.01-1 kg), piecewise-constant inputs that touch, push and pull away, with and without L_a
(0.24 mH) and the current limit (5 A), at Ts = 1e-4 s and 1e-3 s.
"""

from __future__ import annotations

import numpy as np
import pytest

from gripforce.params import HARD, SOFT, Gripper, Workpiece
from gripforce.plant import hybrid
from hybrid_ref import EVENT_NAMES, random_input, reference

F_TOL = 1e-8  # N
T_TOL = 1e-9  # s
LA = 0.24e-3  # H, the paper's eq. 4
IMAX = 5.0  # A


def _compare(g: Gripper, w: Workpiece, gap: float, Ts: float, u: np.ndarray) -> dict:
    p = hybrid.build(g, w, gap, Ts)
    mine = hybrid.simulate(p, u)
    ref = reference(g, w, gap, Ts, u)
    assert np.all(mine["force_N"] >= 0.0)
    err = np.abs(mine["force_N"] - ref.force)
    assert err.max() <= F_TOL, (err.max(), int(err.argmax()))
    ref_kinds = [EVENT_NAMES[name] for _, name in ref.events]
    assert list(mine["event_kind"]) == ref_kinds
    ref_t = np.array([t for t, _ in ref.events])
    if len(ref_t):
        assert np.abs(mine["event_t_s"] - ref_t).max() <= T_TOL
    assert mine["events_lost"] == 0
    assert mine["state"]["status"] == hybrid.STATUS_OK
    # the same contact mode at every sample
    assert np.array_equal(mine["mode"] & 1, ref.contact.astype(int))
    return {"mine": mine, "ref": ref, "p": p}


@pytest.mark.parametrize("seed", range(16))
def test_random_cases(seed):
    rng = np.random.default_rng(1300 + seed)
    w = Workpiece(k_w=float(np.exp(rng.uniform(np.log(100.0), np.log(1e4)))), b_w=float(rng.uniform(100.0, 1000.0)),
                  m_w=float(np.exp(rng.uniform(np.log(0.01), np.log(1.0)))))
    gap = 0.0 if seed % 4 == 0 else float(rng.uniform(0.0, 0.01))
    g = Gripper(L_a=LA if seed % 2 else 0.0, i_max=IMAX if (seed // 2) % 2 else 0.0)
    Ts = 1e-3 if seed % 8 == 7 else 1e-4
    n = 150 if Ts == 1e-3 else 1000
    out = _compare(g, w, gap, Ts, random_input(rng, n))
    assert len(out["ref"].events) >= 1  # every case does something


def test_touch_push_pull_away_soft():
    # 3 V closes a 2 mm gap in about 22 ms, 1 V holds, -3 V opens the grasp: one touch, one release.
    u = np.r_[np.full(300, 3.0), np.full(300, 1.0), np.full(300, -3.0)]
    out = _compare(Gripper(), SOFT, 0.002, 1e-4, u)
    assert [name for _, name in out["ref"].events] == ["touch", "release"]


def test_bounce_on_a_heavy_lightly_damped_workpiece():
    # 24 V onto 1 kg at 1e3 N/m and 100 N*s/m, then 1 V: the part is knocked off the sensor, flies free
    # and is caught again (touch, release, touch).
    u = np.r_[np.full(429, 24.0), np.full(600, 1.0)]
    out = _compare(Gripper(), Workpiece(k_w=1e3, b_w=100.0, m_w=1.0), 0.004, 1e-4, u)
    names = [name for _, name in out["ref"].events]
    assert names.count("touch") >= 2 and names.count("release") >= 1


def test_current_limit_with_inductance():
    # 24 V demands up to 10.3 A; the 5 A limit engages within the first period, lets go as the back-EMF
    # grows, engages again at the pull (-24 V): limit events in both directions, touch and release.
    u = np.r_[np.full(300, 24.0), np.full(300, 1.0), np.full(200, -24.0), np.full(200, 0.5)]
    out = _compare(Gripper(L_a=LA, i_max=IMAX), HARD, 0.002, 1e-4, u)
    names = {name for _, name in out["ref"].events}
    assert {"limit+", "limit-", "limit off", "touch", "release"} <= names
    assert np.abs(out["mine"]["current_A"]).max() <= IMAX  # never past the limit, not even by its hysteresis
    assert np.abs(out["mine"]["current_A"] - out["ref"].current).max() <= 1e-9


def test_current_limit_without_inductance():
    # With L_a = 0 the current is algebraic, so a 24 V step goes to the limit at the sample instant itself.
    u = np.r_[np.full(300, 24.0), np.full(300, 1.0), np.full(200, -24.0), np.full(200, 0.5)]
    out = _compare(Gripper(i_max=IMAX), HARD, 0.002, 1e-4, u)
    t_on = [t for t, name in out["ref"].events if name == "limit+"]
    assert t_on[0] == 0.0
    assert np.abs(out["mine"]["current_A"]).max() <= IMAX
    assert np.abs(out["mine"]["current_A"] - out["ref"].current).max() <= 1e-9


def test_inductance_ts_1e3():
    u = np.r_[np.full(40, 6.0), np.full(40, 1.0), np.full(40, -6.0)]
    _compare(Gripper(L_a=LA), Workpiece(k_w=1e4, b_w=1000.0, m_w=0.01), 0.001, 1e-3, u)


def test_critically_damped_workpiece_fallback_bounds():
    # b_w^2 = 4 m_w k_w: the free workpiece has a double pole, its eigenvectors are parallel, and free mode runs
    # on the fallback bound (no fast path); the result must not change.
    u = np.r_[np.full(300, 3.0), np.full(300, 1.0), np.full(300, -3.0), np.full(100, 3.0)]
    _compare(Gripper(), Workpiece(k_w=1e3, b_w=20.0, m_w=0.1), 0.002, 1e-4, u)
