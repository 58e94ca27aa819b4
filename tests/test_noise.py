"""The seeded noise stream: its definition against an independent implementation, the block draws of the loops
against it bit for bit, and every simulation loop's measured force against the stream (issue #18, item 3).

The independent stream is splitmix64 and Box-Muller written here in Python integers (mod 2^64) and ``math``, from
the formulas of ``gripforce.sim.noise``'s docstrings, not from its code. The loops draw a block at a time
(``fill_normals``); without quantisation and delay their measured force is ``y_true + sigma z_k`` with ``z`` the
case's stream, so the traces show which draws each loop used, across refills and up to an early termination.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gripforce.params import SOFT, Gripper
from gripforce.sim.noise import NORMAL_BLOCK, NORMAL_ORDER, case_seed, fill_normals, next_normal, normal_sequence
from gripforce.simulate import Grasp, Protocol, Scenario, Sensor, SimulationConfig, simulate, simulate_batch

MASK = (1 << 64) - 1
GOLDEN = 0x9E3779B97F4A7C15


def _mix(z: int) -> int:
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
    return z ^ (z >> 31)


def _seed(seed: int, case: int) -> int:
    return _mix(_mix((seed + GOLDEN) & MASK) ^ ((case * GOLDEN + 0x94D049BB133111EB) & MASK))


def _stream(seed: int, case: int, n: int) -> np.ndarray:
    """The first ``n`` normals of ``(seed, case)``: 53-bit uniforms at cell centres, then Box-Muller's cosine."""
    s = _seed(seed, case)
    out = np.empty(n)
    for k in range(n):
        s = (s + GOLDEN) & MASK
        u1 = ((_mix(s) >> 11) + 0.5) / 2.0**53
        s = (s + GOLDEN) & MASK
        u2 = ((_mix(s) >> 11) + 0.5) / 2.0**53
        out[k] = math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)
    return out


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


@pytest.mark.parametrize(("seed", "case"), [(0, 0), (1, 7), (12345, 2**40 + 3), (2**63 - 1, 99)])
def test_stream_is_splitmix64_box_muller(seed: int, case: int) -> None:
    n = 3 * NORMAL_BLOCK + 5
    assert int(case_seed(seed, case)) == _seed(seed, case)
    assert np.array_equal(_bits(normal_sequence(seed, case, n)), _bits(_stream(seed, case, n)))


@pytest.mark.parametrize(("seed", "case"), [(1, 0), (7, 3), (2**62 + 11, 2**33)])
def test_block_draws_are_next_normal_bit_for_bit(seed: int, case: int) -> None:
    """Twenty blocks of ``fill_normals`` are the stream's first 20 NORMAL_BLOCK draws, and leave the state where
    as many ``next_normal`` calls leave it."""
    blocks = 20
    state = np.array([case_seed(seed, case)], dtype=np.uint64)
    buf, order = np.empty(2 * NORMAL_BLOCK), np.empty(NORMAL_ORDER, dtype=np.int64)
    got = []
    for _ in range(blocks):
        fill_normals(state, buf, order)
        got.append(buf[:NORMAL_BLOCK].copy())
    ref_state = np.array([case_seed(seed, case)], dtype=np.uint64)
    ref = np.array([next_normal(ref_state) for _ in range(blocks * NORMAL_BLOCK)])
    assert np.array_equal(_bits(np.concatenate(got)), _bits(ref))
    assert np.array_equal(_bits(ref[:300]), _bits(_stream(seed, case, 300)))
    assert state[0] == ref_state[0]


def _unmix(y: int) -> int:
    """The inverse of ``_mix`` (each xor-shift and each odd multiplier is invertible mod 2^64)."""
    def unshift(z: int, s: int) -> int:
        x = z
        for _ in range(64 // s):
            x = z ^ (x >> s)
        return x

    z = unshift(y, 31)
    z = unshift((z * pow(0x94D049BB133111EB, -1, 1 << 64)) & MASK, 27)
    return unshift((z * pow(0xBF58476D1CE4E5B9, -1, 1 << 64)) & MASK, 30)


def test_a_cosine_argument_of_exactly_one_turn_stays_in_the_scratch() -> None:
    """u2 = 1.0 exactly when the mix's top 53 bits are all ones ((2^53 - 1) + 0.5 rounds to 2^53): a state made so
    (by inverting the mix) gives it to the first draw, which is still next_normal's, and nothing is written past
    the int64 scratch (a guard element after it keeps its value)."""
    s0 = (_unmix((1 << 64) - 1) - 2 * GOLDEN) & MASK
    assert ((_mix((s0 + 2 * GOLDEN) & MASK) >> 11) + 0.5) / 2.0**53 == 1.0
    state = np.array([s0], dtype=np.uint64)
    buf = np.empty(2 * NORMAL_BLOCK)
    scratch = np.full(NORMAL_ORDER + 1, -7, dtype=np.int64)
    fill_normals(state, buf, scratch[:NORMAL_ORDER])
    assert scratch[NORMAL_ORDER] == -7
    ref_state = np.array([s0], dtype=np.uint64)
    ref = np.array([next_normal(ref_state) for _ in range(NORMAL_BLOCK)])
    assert np.array_equal(_bits(buf[:NORMAL_BLOCK]), _bits(ref))
    assert state[0] == ref_state[0]


def _noise_of(res_y_true: np.ndarray, res_y_meas: np.ndarray, sigma: float, z: np.ndarray, steps: int) -> None:
    """The measured force of the first ``steps`` samples is true + sigma z, bit for bit; NaN after them."""
    want = res_y_true[:steps] + sigma * z[:steps]
    assert np.array_equal(_bits(res_y_meas[:steps]), _bits(want))
    assert np.isnan(res_y_meas[steps:]).all()


def test_reference_loop_draws_the_stream_of_each_case() -> None:
    """The reference loop, a batch of cases of one seed: case i measures with the stream of (seed, case_index[i]),
    across refills (the protocol has 400 samples); a case without noise measures the true force."""
    sig = [0.01, 0.0, 0.03]
    scs = [Scenario(controller="sta", estimator="none", sensor=Sensor(noise_std_N=s, seed=9),
                    protocol=Protocol(identification_s=0.02, force_phase_s=0.02)) for s in sig]
    idx = np.array([5, 6, 2**35], dtype=np.int64)
    r = simulate_batch(scs, case_index=idx, n_traces=3)
    for i, s in enumerate(sig):
        steps = int(r.steps[i])
        assert r.termination[i] == 0 and steps == 400
        _noise_of(r.traces[i, :, 0], r.traces[i, :, 1], s, _stream(9, int(idx[i]), steps), steps)


def test_reference_loop_stops_drawing_where_it_terminates() -> None:
    """A case that ends early (the force limit, mid-block) used exactly the stream's first draws up to there."""
    sc = Scenario(controller="pi", estimator="none", sensor=Sensor(noise_std_N=0.05, seed=4),
                  simulation=SimulationConfig(force_limit_N=3.0))
    res = simulate(scenario=sc)
    assert res.termination == "force_limit" and 0 < res.steps < res.time_s.size
    assert res.steps % NORMAL_BLOCK != 0
    _noise_of(res.signals["y_true_N"], res.signals["y_meas_N"], 0.05, _stream(4, 0, res.steps), res.steps)


def test_grasp_loop_draws_the_stream() -> None:
    g = Gripper(L_a=0.24e-3, i_max=5.0, counts_per_rev=2048)
    sc = Scenario(controller="sta", workpiece=SOFT, gripper=g, sensor=Sensor(noise_std_N=0.01, seed=17),
                  grasp=Grasp(gap_m=0.003, approach_speed_m_per_s=0.1, duration_s=0.1))
    res = simulate(scenario=sc, case_index=3)
    assert res.termination == "completed" and res.steps == 1000
    _noise_of(res.signals["y_true_N"], res.signals["y_meas_N"], 0.01, _stream(17, 3, res.steps), res.steps)


def test_mujoco_loops_draw_the_stream() -> None:
    pytest.importorskip("mujoco")
    from gripforce.cosim.mujoco import simulate_mujoco

    ref = Scenario(controller="pi", sensor=Sensor(noise_std_N=0.02, seed=5),
                   protocol=Protocol(identification_s=0.02, force_phase_s=0.03))
    grasp = Scenario(controller="sta", workpiece=SOFT, gripper=Gripper(counts_per_rev=2048),
                     sensor=Sensor(noise_std_N=0.01, seed=2),
                     grasp=Grasp(gap_m=0.002, approach_speed_m_per_s=0.1, duration_s=0.05))
    for sc in (ref, grasp):
        res = simulate_mujoco(scenario=sc, case_index=1)
        assert res.termination == "completed" and res.steps > 2 * NORMAL_BLOCK
        s = sc.sensor
        _noise_of(res.signals["y_true_N"], res.signals["y_meas_N"], s.noise_std_N, _stream(s.seed, 1, res.steps),
                  res.steps)
