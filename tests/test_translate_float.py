"""Single precision: the translation compiles without any double arithmetic and stays within derived bounds.

``precision="float"`` makes ``real`` a ``float``, gives literals an ``f`` suffix and calls the ``f`` variants of
libm. Everything (today's kernels, the record-style algorithms) must build with the strict flags plus
``-Wdouble-promotion``. The values are compared one step at a time from the same state (the double state
rounded to float) with numba in double precision, against a bound derived for each computation from the unit
roundoff ``u = 2**-24`` of float (standard rounding-error analysis, e.g. Higham, *Accuracy and Stability of
Numerical Algorithms*, ch. 3: a sum of n products has a relative error of at most ``gamma_n = n u / (1 - n u)``
of the sum of the absolute terms); the error of the double reference (``2**-53`` relative) is below 1e-8 of
these bounds and is covered by their rounding up.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from gripforce.codegen.translate import translate
from gripforce.codegen.translate.build import STRICT_FLAGS, build
from gripforce.sim import noise
from test_translate_kernels import SIGNATURES
from test_translate_records import PI_P, PI_S, SS_P, SS_S, pi_step, plant_step

U = 2.0**-24  # unit roundoff of IEEE single precision
FLOAT_FLAGS = (*STRICT_FLAGS, "-Wdouble-promotion")
F = numba.float64


def gamma(n: int) -> float:
    return n * U / (1.0 - n * U)


@pytest.fixture(scope="module")
def kernels(tmp_path_factory):
    tr = translate(list(SIGNATURES), SIGNATURES, precision="float")
    return build(tr, tmp_path_factory.mktemp("fk"), "fk", flags=FLOAT_FLAGS)


@pytest.fixture(scope="module")
def records(tmp_path_factory):
    ty = {dt: numba.typeof(np.zeros(1, dt)[0]) for dt in (PI_P, PI_S, SS_P, SS_S)}
    sigs = {pi_step: (ty[PI_P], ty[PI_S], F, F), plant_step: (ty[SS_P], ty[SS_S], F)}
    tr = translate(list(sigs), sigs, precision="float")
    return build(tr, tmp_path_factory.mktemp("fr"), "fr", flags=FLOAT_FLAGS)


def _to_float(rec: np.ndarray, dtype: np.dtype) -> np.ndarray:
    out = np.zeros(1, dtype)
    for name in rec.dtype.names:
        out[name] = rec[name]
    return out


def test_float_source_is_single_precision(kernels):
    src = kernels.translation.source()
    assert "typedef float gf_real;" in src
    assert "sqrtf(" in src and "logf(" in src and "cosf(" in src and "sinf(" in src
    assert " 0.5f" in src and "2.0f * 3.1415927f" in src  # literals rounded once to float, with the suffix


def test_float_structs_have_the_c_layout(records):
    dt = records.translation.structs["gf_plant_step_p"]
    assert dt.fields["Ad"][0] == np.dtype(("f4", (4, 4))) and dt.itemsize == 96  # checked by the C compiler too


def test_plant_step_within_dot_product_bound(records):
    """y = C x (4 products) and x' = Ad x + Bd u (5 products each), inputs rounded to float.

    Rounding C and x (or Ad, Bd, x, u) to float perturbs each product by at most 2u + u^2 relative, and the float
    sum of n products by gamma_n: |y_f - y| <= (2u + u^2 + gamma_4 (1 + u)^2) sum |C_i x_i| <= 7u sum |C_i x_i|;
    each x'_i within (2u + u^2 + gamma_5 (1 + u)^2) (sum_j |A_ij x_j| + |B_i u|) <= 8u of that sum.
    """
    rng = np.random.default_rng(5)
    p = np.zeros(1, SS_P)
    a = rng.normal(size=(4, 4)) * 0.3
    p["Ad"][0] = a / (np.max(np.abs(np.linalg.eigvals(a))) * 1.05)
    p["Bd"][0], p["C"][0] = rng.normal(size=4), rng.normal(size=4)
    pf = _to_float(p, records.translation.structs["gf_plant_step_p"])
    s = np.zeros(1, SS_S)
    worst = 0.0
    for k in range(3000):
        u = float(np.sin(0.01 * k) + rng.normal() * 0.1)
        sf = _to_float(s, records.translation.structs["gf_plant_step_s"])
        x = s["x"][0].copy()
        y_d = plant_step(p[0], s[0], u)
        y_f = records.plant_step(pf, sf, u)
        bound_y = 7.0 * U * np.sum(np.abs(p["C"][0] * x))
        bound_x = 8.0 * U * (np.abs(p["Ad"][0]) @ np.abs(x) + np.abs(p["Bd"][0] * u))
        assert abs(y_f - y_d) <= bound_y, k
        assert np.all(np.abs(sf["x"][0] - s["x"][0]) <= bound_x), k
        worst = max(worst, abs(y_f - y_d) / max(bound_y, 1e-300))
    assert worst > 0.0  # single precision really differs from double: the comparison is not vacuous


def test_pi_step_within_bound(records):
    """u = kp (yd - y) + ki I, clipped (1-Lipschitz): with y, yd, kp, ki, I rounded to float,

    |u_f - u| <= |kp| (|e_f - e| + 2u |e_f|) + ... <= 4u |kp| (|y| + |yd|) + 3u |ki I| + u |u|, bounded by
    6u (|kp| (|y| + |yd|) + |ki I|).
    """
    rng = np.random.default_rng(6)
    p = np.zeros(1, PI_P)
    p[0] = (0.4, 25.0, 1e-4, 0.8, 5.0)
    p_name, s_name = records.translation.entries["pi_step"].structs[:2]
    pf = _to_float(p, records.translation.structs[p_name])
    s = np.zeros(1, PI_S)
    for k in range(3000):
        y, yd = float(rng.uniform(0, 12)), 10.0
        sf = _to_float(s, records.translation.structs[s_name])
        integral = s["integral"][0] if s["active"][0] else y / (0.8 * 25.0)
        u_d = pi_step(p[0], s[0], y, yd)
        u_f = records.pi_step(pf, sf, y, yd)
        bound = 6.0 * U * (0.4 * (abs(y) + abs(yd)) + 25.0 * abs(integral))
        assert abs(u_f - u_d) <= bound, (k, u_f, u_d, bound)


def test_noise_within_bound(kernels):
    """The uint64 stream is exact in both precisions; the Box-Muller transform is bounded per draw.

    u1 = (k + 1/2) 2^-53 carries 2u relative error in float (k rounded, then the sum); with logf within one ulp,
    |dx| <= 2 (2u + u |ln u1|) (1 + u) + u x for x = -2 ln u1, so (sqrt(a) - sqrt(b) = (a - b) / (sqrt(a) +
    sqrt(b))) |d sqrt(x)| <= |dx| / (sqrt(x) + sqrt(max(x - |dx|, 0))) + u sqrt(x); the angle 2 pi u2 carries 4u
    relative error, cosf one ulp, so
    |d cos| <= 4u theta + u, and |dz| <= |d sqrt(x)| + sqrt(x) |d cos| + u |z|.
    """
    st_d = np.array([noise.case_seed(11, 4)], dtype=np.uint64)
    st_f = st_d.copy()
    for _ in range(20000):
        before = st_d.copy()
        z_d = noise.next_normal(st_d)
        z_f = kernels.next_normal(st_f)
        assert np.array_equal(st_d, st_f)
        k1 = (int(before[0]) + 0x9E3779B97F4A7C15) % 2**64
        u1 = ((int(noise._mix(np.uint64(k1))) >> 11) + 0.5) / 2.0**53
        k2 = (k1 + 0x9E3779B97F4A7C15) % 2**64
        theta = 2.0 * math.pi * ((int(noise._mix(np.uint64(k2))) >> 11) + 0.5) / 2.0**53
        x = -2.0 * math.log(u1)
        dx = 2.0 * (2.0 * U + U * abs(math.log(u1))) * (1.0 + U) + U * x
        d_root = dx / (math.sqrt(x) + math.sqrt(max(x - dx, 0.0))) + U * math.sqrt(x)
        bound = d_root + math.sqrt(x) * (4.0 * U * theta + U) + U * abs(z_d)
        assert abs(z_f - z_d) <= 1.01 * bound
        assert abs(math.sqrt(x) * math.cos(theta) - z_d) <= 1e-12 * (1.0 + abs(z_d))  # the bound's own inputs


def test_registered_pi_step_in_float(tmp_path):
    """The registered PI controller's step, translated in single precision, by the same bound as the record PI."""
    from gripforce.controllers import pi
    from gripforce.estimators.base import new_output
    from gripforce.simulate import Scenario, pack_algorithms

    pk = pack_algorithms(Scenario(controller="pi"))
    recs = (pk.cp, pk.cs, pk.co, pk.eo)
    sig = (*(numba.from_dtype(r.dtype) for r in recs), F, F, F)
    tr = translate([pi.step], {pi.step: sig}, precision="float")
    lib = build(tr, tmp_path, "pif", flags=FLOAT_FLAGS)
    names = lib.translation.entries["step"].structs[:4]  # per argument; None for the scalars
    kp, ki = float(pk.cp["kp"][0]), float(pk.cp["ki"][0])
    rng = np.random.default_rng(8)
    for _ in range(2000):
        cs = pk.cs.copy()
        cs["active"] = 1.0
        cs["integral"] = rng.uniform(-1.0, 1.0)
        y, yd = float(rng.uniform(0, 12)), float(rng.uniform(0, 12))
        co = pk.co.copy()
        u_d = pi.step(pk.cp[0], cs.copy()[0], co[0], new_output()[0], y, yd, 0.0)
        args = [_to_float(r, lib.translation.structs[n]) for r, n in zip((pk.cp, cs, co, pk.eo), names, strict=True)]
        u_f = lib.step(*args, y, yd, 0.0)
        bound = 6.0 * U * (abs(kp) * (abs(y) + abs(yd)) + abs(ki * cs["integral"][0]))
        assert abs(u_f - u_d) <= bound
