"""Today's compiled kernels, translated to C by ``gripforce.codegen.translate``, equal numba bit for bit.

The C is generated from the kernels' own Python source (no hand-written C), built with the strict flags
(``-std=c99 -Wall -Wextra -Werror -pedantic -O2 -ffp-contract=off``) and called through ctypes. Both sides get
the same inputs; every output and the whole state vector are compared as bit patterns (uint64 views, so a NaN
must be the same NaN) after every step. The references are numba's compiled functions themselves: the claim
under test is "the C computes what numba computes", not that either is right (the kernels have their own tests).

* ``engine.controller_sample`` (estimator update, controller step, saturation, input record: the code the
  simulator runs each sample) in closed loop on the scenario's own ZOH plant, for every controller and every
  estimator that fits it: identification with a random open-loop input, then a ramp-and-hold (trapezoid)
  reference with adaptation on (closed-loop adaptation) and then frozen, with sensor noise drawn by each side's
  own translated ``noise.next_normal``.
* ``controllers._kernel.ctrl_step`` for every kind on random inputs, with the state reset every 300 steps.
* ``estimators._kernel.est_update``/``est_set_input`` for every kind, ending with a burst of huge samples that
  makes the estimate non-finite (the divergence branch).
* ``noise.case_seed`` on random seeds and ``canonical.canonical_closed_form_at`` on random buffers.
"""

from __future__ import annotations

import numba
import numpy as np
import pytest

from gripforce import canonical, noise
from gripforce.codegen.translate import translate
from gripforce.codegen.translate.build import build
from gripforce.controllers import _kernel as CK
from gripforce.engine import controller_sample
from gripforce.estimators import _kernel as EK
from gripforce.simulate import Scenario, pack_cases

A = numba.types.Array(numba.float64, 1, "C")
AU = numba.types.Array(numba.uint64, 1, "C")
F, I, B = numba.float64, numba.int64, numba.boolean
SIGNATURES = {
    controller_sample: (I, A, A, I, A, A, F, B, F, F, F, B, F),
    CK.ctrl_step: (I, A, A, A, F, F, F),
    EK.est_update: (I, A, A, F, B),
    EK.est_set_input: (A, F),
    noise.next_normal: (AU,),
    noise.case_seed: (I, I),
    canonical.canonical_closed_form_at: (A, I, A, I, A, I, A, I, I),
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
    for name in ("ctrl_step", "online_step", "sgn", "est_update", "rls_update", "physical_regression", "zeta",
                 "prediction", "confidence", "finite8", "canonical_from_physical", "canonical_closed_form_at",
                 "polyval_at", "est_set_input", "next_normal", "mix", "case_seed", "controller_sample"):
        assert f" gf_{name}(" in src, name
    assert "translated from gripforce.controllers._kernel.ctrl_step" in src


@pytest.mark.parametrize(("controller", "estimator"), CONFIGS)
def test_controller_sample_closed_loop(lib, controller, estimator):
    sc = Scenario(controller=controller, estimator=estimator)
    pk = pack_cases([sc])
    Ad, Bd, C = pk.Ad[0], pk.Bd[0], pk.C[0]
    Ts = sc.sample_period_s
    u_max = sc.simulation.u_max_V
    rng = np.random.default_rng(CONFIGS.index((controller, estimator)))
    n_id, n_cl = 1500, 2500
    u_open = rng.uniform(-3.0, 6.0, n_id)
    F = 10.0
    sides = []
    forces = []
    for call, sample in ((controller_sample, noise.next_normal), (lib.controller_sample, lib.next_normal)):
        es, cs = pk.es0[0].copy(), pk.cs0[0].copy()
        state = np.array([noise.case_seed(3, 1)], dtype=np.uint64)
        sides.append([call, sample, es, cs, state, np.zeros(4)])
    for k in range(n_id + n_cl):
        closed = k >= n_id
        t = (k - n_id) * Ts
        rate = 50.0  # [N/s]: a ramp to F, then hold (a trapezoid's rising edge and plateau)
        yd, yd_dot = (min(rate * t, F), rate if rate * t < F else 0.0) if closed else (0.0, 0.0)
        adapt = k < n_id + 1500  # adapting in closed loop too, then frozen
        outs = []
        for side in sides:
            call, sample, es, cs, state, x = side
            y = float(C @ x) + 0.01 * sample(state)
            u_raw, u = call(pk.est_kind, pk.ep[0], es, pk.ctrl_kind, pk.cp[0], cs, y, closed,
                            u_open[k] if not closed else 0.0, yd, yd_dot, adapt, u_max)
            side[5] = Ad @ x + Bd * u
            outs.append((u_raw, u, es, cs, state))
        forces.append(y)
        (r1, u1, es1, cs1, st1), (r2, u2, es2, cs2, st2) = outs
        assert bits(r1) == bits(r2) and bits(u1) == bits(u2), f"step {k}: u_raw {r1!r} vs {r2!r}"
        assert np.array_equal(bits(es1), bits(es2)), f"step {k}: estimator state differs"
        assert np.array_equal(bits(cs1), bits(cs2)), f"step {k}: controller state differs"
        assert np.array_equal(st1, st2)
    # A meaningful comparison: the loop pushed the force up to the reference region without blowing up.
    assert np.all(np.isfinite(forces)) and max(forces[n_id:]) > 0.5 * F


@pytest.mark.parametrize("kind", [CK.VSS, CK.VSS_AO, CK.VSS_BL, CK.STA, CK.PI, CK.ADMITTANCE, CK.ONLINE])
def test_ctrl_step_every_kind(lib, kind):
    name = {CK.VSS: "vss", CK.VSS_AO: "vss-ao", CK.VSS_BL: "vss-bl", CK.STA: "sta", CK.PI: "pi",
            CK.ADMITTANCE: "admittance", CK.ONLINE: "vss-ao-online"}[kind]
    pk = pack_cases([Scenario(controller=name, estimator="rls" if kind in (CK.VSS_AO, CK.ONLINE) else None)])
    assert pk.ctrl_kind == kind
    rng = np.random.default_rng(kind)
    cp, es0 = pk.cp[0], pk.es0[0]
    cs_py, cs_c = pk.cs0[0].copy(), pk.cs0[0].copy()
    for k in range(3000):
        if k % 300 == 0:  # the first-step (activation) branch again
            cs_py[:], cs_c[:] = pk.cs0[0], pk.cs0[0]
        es = es0 + rng.normal(size=es0.shape) * np.where(np.arange(es0.size) < 50, 0.05, 0.0)
        es[EK.S_CONF] = rng.uniform(0.0, 1.0)
        y, yd, yd_dot = rng.uniform(-1.0, 20.0), rng.uniform(0.0, 20.0), rng.normal() * 50.0
        u_py = CK.ctrl_step(kind, cp, cs_py, es, y, yd, yd_dot)
        u_c = lib.ctrl_step(kind, cp, cs_c, es, y, yd, yd_dot)
        assert bits(u_py) == bits(u_c), f"step {k}: {u_py!r} vs {u_c!r}"
        assert np.array_equal(bits(cs_py), bits(cs_c)), f"step {k}"


@pytest.mark.parametrize("estimator", ["none", "paper", "rls", "physical"])
def test_est_update_every_kind(lib, estimator):
    pk = pack_cases([Scenario(controller="vss-ao" if estimator != "none" else "pi", estimator=estimator)])
    assert pk.est_kind == {"none": EK.NONE, "paper": EK.PAPER, "rls": EK.RLS, "physical": EK.PHYSICAL}[estimator]
    ep = pk.ep[0]
    es_py, es_c = pk.es0[0].copy(), pk.es0[0].copy()
    rng = np.random.default_rng(11)
    # A force that responds to the input like a first-order lag (so that the estimator has something to fit),
    # plus noise; adaptation pauses now and then (the physical estimator's refresh on freezing).
    y = 0.0
    for k in range(4000):
        u = 3.0 + 2.0 * np.sin(0.01 * k) + rng.normal() * 0.5
        y += 0.02 * (2.0 * u - y)
        adapt = (k // 700) % 3 != 2
        y_meas = y + 0.01 * rng.normal()
        for es, upd, setin in ((es_py, EK.est_update, EK.est_set_input), (es_c, lib.est_update, lib.est_set_input)):
            upd(pk.est_kind, ep, es, y_meas, adapt)
            setin(es, u)
        assert np.array_equal(bits(es_py), bits(es_c)), f"step {k}"
    # Huge alternating samples drive the estimate to non-finite values: the divergence flag, then frozen output.
    for k in range(30):
        for es, upd in ((es_py, EK.est_update), (es_c, lib.est_update)):
            upd(pk.est_kind, ep, es, 1e300 * (-1.0) ** k, True)
        assert np.array_equal(bits(es_py), bits(es_c)), f"burst step {k}"
    if estimator in ("rls", "physical"):
        assert es_py[EK.S_STATUS] == 1.0  # the branch was reached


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
