"""The simulator's own kernels, translated to C, equal numba bit for bit in double precision.

The translation of the registry-dispatched ``sim.sample.controller_sample`` (estimator update, controller step,
saturation: the code of every closed-loop sample), of the plant, the noise stream, the multisine and the
canonical closed form is built with gcc and driven from Python with the same inputs as the numba originals.
Outputs and whole records are compared as bit patterns after every step.
"""

from __future__ import annotations

import numba
import numpy as np
import pytest

from gripforce import canonical
from gripforce.codegen.generate import _install_dispatch
from gripforce.codegen.translate import translate
from gripforce.codegen.translate.build import build
from gripforce.plant import sampled
from gripforce.sim import noise, protocol
from gripforce.sim.sample import controller_sample
from gripforce.simulate import Scenario, pack_algorithms

A = numba.types.Array(numba.float64, 1, "C")
AU = numba.types.Array(numba.uint64, 1, "C")
F, I, B = numba.float64, numba.int64, numba.boolean
LIN = numba.from_dtype(sampled.LINEAR)
SIGNATURES = {
    noise.next_normal: (AU,),
    noise.case_seed: (I, I),
    canonical.canonical_closed_form_at: (A, I, A, I, A, I, A, I, I),
    protocol.multisine_at: (F, F, F),
    sampled.force: (LIN, F, F, F, F),
    sampled.zoh_step: (LIN, F, F, F, F, F),
}
# Every controller with every estimator it can use (the estimator-free ones with none and with physical).
CONFIGS = ([(c, "none") for c in ("vss", "vss-bl", "sta", "pi", "admittance")] + [("pi", "physical")]
           + [(c, e) for c in ("vss-ao", "vss-ao-online") for e in ("paper", "rls", "physical")])


def bits(x: float | np.ndarray) -> np.ndarray:
    return np.asarray(x, dtype=np.float64).view(np.uint64)


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    tr = translate(list(SIGNATURES), SIGNATURES)
    return build(tr, tmp_path_factory.mktemp("kernels"), "kernels")


def test_translation_is_generated_not_hand_written(lib):
    src = lib.translation.source()
    # One C function per numba function reached from the entry points, named after it.
    for name in ("next_normal", "mix", "case_seed", "canonical_closed_form_at", "polyval_at", "multisine_at",
                 "force", "zoh_step"):
        assert f" gf_{name}(" in src, name


@pytest.mark.parametrize(("controller", "estimator"), CONFIGS)
def test_controller_sample_closed_loop(lib, controller, estimator, tmp_path):
    """Open loop with random inputs, then a ramp to 10 N and a hold, adapting and then frozen, with noise."""
    _install_dispatch()
    sc = Scenario(controller=controller, estimator=estimator)
    pk = pack_algorithms(sc)
    recs = (pk.ep, pk.es, pk.eo, pk.cp, pk.cs, pk.co)
    sig = (*(numba.from_dtype(r.dtype) for r in recs), F, B, F, F, F, B, F)
    cs_lib = build(translate([controller_sample], {controller_sample: sig}), tmp_path, "cs")
    plant = sampled.pack_linear(sc.gripper, sc.workpiece, sc.sample_period_s)
    Ts = sc.sample_period_s
    u_max = sc.simulation.u_max_V
    rng = np.random.default_rng(CONFIGS.index((controller, estimator)))
    n_id, n_cl = 1500, 2500
    u_open = rng.uniform(-3.0, 6.0, n_id)
    target = 10.0

    @numba.njit
    def py_call(ep, es, eo, cp, cs, co, y, closed, u_o, yd, yd_dot, adapt, u_max):
        return controller_sample(ep[0], es[0], eo[0], cp[0], cs[0], co[0], y, closed, u_o, yd, yd_dot, adapt, u_max)

    sides = []
    for call, sample in ((py_call, noise.next_normal), (cs_lib.controller_sample, lib.next_normal)):
        state = [r.copy() for r in recs]
        sides.append([call, sample, state, np.array([noise.case_seed(3, 1)], dtype=np.uint64), [0.0] * 4])
    forces = []
    for k in range(n_id + n_cl):
        closed = k >= n_id
        t = (k - n_id) * Ts
        rate = 50.0  # [N/s]: a ramp to the target, then hold (a trapezoid's rising edge and plateau)
        yd, yd_dot = (min(rate * t, target), rate if rate * t < target else 0.0) if closed else (0.0, 0.0)
        adapt = k < n_id + 1500  # adapting in closed loop too, then frozen
        outs = []
        for side in sides:
            call, sample, state, rng_state, x = side
            y = sampled.force(plant[0], *x) + 0.01 * sample(rng_state)
            u_raw, u = call(*state, y, closed, u_open[k] if not closed else 0.0, yd, yd_dot, adapt, u_max)
            side[4] = list(sampled.zoh_step(plant[0], *x, u))
            outs.append((u_raw, u, state, rng_state.copy()))
        forces.append(y)
        (r1, u1, st1, n1), (r2, u2, st2, n2) = outs
        assert bits(r1) == bits(r2) and bits(u1) == bits(u2), f"step {k}: u_raw {r1!r} vs {r2!r}"
        for a, b in zip(st1, st2, strict=True):
            assert a.tobytes() == b.tobytes(), f"step {k}: a record differs"
        assert np.array_equal(n1, n2)
    # A meaningful comparison: the loop pushed the force up to the reference region without blowing up.
    assert np.all(np.isfinite(forces)) and max(forces[n_id:]) > 0.5 * target


def test_plant_and_multisine(lib):
    sc = Scenario()
    plant = sampled.pack_linear(sc.gripper, sc.workpiece, 1e-4)
    rng = np.random.default_rng(4)
    for _ in range(2000):
        x = [float(v) for v in rng.normal(size=4) * 1e-3]
        u = float(rng.uniform(-24, 24))
        assert bits(sampled.force(plant[0], *x)) == bits(lib.force(plant, *x))
        assert np.array_equal(bits(sampled.zoh_step(plant[0], *x, u)), bits(lib.zoh_step(plant, *x, u)))
        t = float(rng.uniform(0, 10))
        assert bits(protocol.multisine_at(t, 0.5, 0.12)) == bits(lib.multisine_at(t, 0.5, 0.12))


def test_noise(lib):
    rng = np.random.default_rng(5)
    for seed, case in rng.integers(-(2**62), 2**62, size=(500, 2)):
        assert noise.case_seed(int(seed), int(case)) == lib.case_seed(int(seed), int(case))
    st_py = np.array([noise.case_seed(7, 2)], dtype=np.uint64)
    st_c = st_py.copy()
    z_py = np.array([noise.next_normal(st_py) for _ in range(5000)])
    z_c = np.array([lib.next_normal(st_c) for _ in range(5000)])
    assert np.array_equal(bits(z_py), bits(z_c)) and np.array_equal(st_py, st_c)
    assert abs(z_py.mean()) < 0.05 and abs(z_py.std() - 1.0) < 0.05  # a normal stream, not a constant


def test_canonical_closed_form(lib):
    rng = np.random.default_rng(9)
    for _ in range(2000):
        buf = rng.normal(size=30) * 10.0 ** rng.uniform(-3, 4, size=30)
        o_num, o_den, o_lam, o_a, o_b = (int(v) for v in rng.integers(0, 20, size=5))
        out_py, out_c = np.zeros(30), np.zeros(30)
        canonical.canonical_closed_form_at(buf, o_num, buf, o_den, buf, o_lam, out_py, o_a, o_b)
        lib.canonical_closed_form_at(buf, o_num, buf, o_den, buf, o_lam, out_c, o_a, o_b)
        assert np.array_equal(bits(out_py), bits(out_c))
