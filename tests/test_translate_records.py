"""Record-style algorithms (parameters and state as numpy record dtypes) translated to C, against numba.

The functions below are written the way the per-algorithm modules of issue #12 write their steps: plain njit
functions on structured scalars (``p.kp``, ``s.integral``, sub-arrays ``s.x[i]``, ``p.Ad[i, j]``, a nested
record ``p.gains.k1``). numba runs them on ``rec[0]`` of a one-element structured array; the C gets the same
array's bytes by pointer. After every step the outputs and the *whole record bytes* (every field, padding
included) must be identical, which also proves that the C structs have numpy's layout. The layout is checked a
second, independent way by a separate C program that prints ``sizeof``/``offsetof`` of the generated structs.
"""

from __future__ import annotations

import math
import subprocess

import numba
import numpy as np
import pytest

from gripforce.codegen.translate import translate
from gripforce.codegen.translate.build import STRICT_FLAGS, build

F = numba.float64

PI_P = np.dtype([("kp", "f8"), ("ki", "f8"), ("ts", "f8"), ("ku", "f8"), ("u_max", "f8")], align=True)
PI_S = np.dtype([("active", "?"), ("n", "i8"), ("integral", "f8"), ("u", "f8"), ("hist", "f8", (3,))], align=True)
SS_P = np.dtype([("Ad", "f8", (4, 4)), ("Bd", "f8", (4,)), ("C", "f8", (4,))], align=True)
SS_S = np.dtype([("x", "f8", (4,)), ("tmp", "f8", (4,))], align=True)
GAINS = np.dtype([("k1", "f8"), ("k2", "f8"), ("sign", "i8")], align=True)
STA_P = np.dtype([("g", GAINS), ("ts", "f8"), ("lam", "f8", (3,)), ("mode", "u8")], align=True)
STA_S = np.dtype([("v", "f8"), ("s", "f8"), ("pos", "?"), ("neg", "?"), ("count", "u8")], align=True)
REF_P = np.dtype([("amp", "f8"), ("freq", "f8"), ("offset", "f8"), ("period", "f8")])  # packed, all 8-byte


@numba.njit
def _clip(x, lo, hi):
    return min(max(x, lo), hi)


@numba.njit
def pi_step(p, s, y, yd):
    """A PI law with bumpless start and conditional integration (anti-windup)."""
    e = yd - y
    if not s.active:
        s.active = True
        s.integral = y / (p.ku * p.ki) if p.ki > 0.0 else 0.0
    u = p.kp * e + p.ki * s.integral
    s.u = _clip(u, -p.u_max, p.u_max)
    if s.u == u:
        s.integral += p.ts * e
    s.hist[s.n % 3] = e
    s.n += 1
    return s.u


@numba.njit
def _dot_row(p, i, x):
    acc = 0.0
    for j in range(len(x)):
        acc += p.Ad[i, j] * x[j]
    return acc


@numba.njit
def _advance(p, s, u):
    for i in range(4):
        s.tmp[i] = _dot_row(p, i, s.x) + p.Bd[i] * u
    for i in range(s.x.shape[0]):
        s.x[i] = s.tmp[i]


@numba.njit
def plant_step(p, s, u):
    """A ZOH state-space plant: y = C x, then x <- Ad x + Bd u (2-D sub-array, nested helper calls)."""
    y = 0.0
    for i in range(4):
        y += p.C[i] * s.x[i]
    _advance(p, s, u)
    return y


@numba.njit
def _sgn(x):
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@numba.njit
def _sta_law(g, s, ts):
    """The super-twisting law on a nested record of gains."""
    u = g.sign * g.k1 * math.sqrt(abs(s.s)) * _sgn(s.s) + s.v
    s.v += ts * g.k2 * _sgn(s.s)
    return u


@numba.njit
def sta_step(p, s, e, e_dot):
    s.s = e_dot + p.lam[0] * e + p.lam[1] * e * abs(e) + p.lam[-1] * e ** 3
    s.pos = s.s > 0.0
    s.neg = not s.pos and s.s != 0.0
    s.count += p.mode
    return _sta_law(p.g, s, p.ts)


@numba.njit
def _wave(p, t):
    w = 2.0 * math.pi * p.freq
    return p.amp * math.sin(w * t), p.amp * w * math.cos(w * t)


@numba.njit
def reference(p, t):
    """A tuple result: the reference, its slope and the index of its period."""
    y, dy = _wave(p, t)
    k = int(t // p.period)
    return y + p.offset, dy, k


def _bits(a: np.ndarray) -> bytes:
    return a.tobytes()


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    ty = {name: numba.typeof(np.zeros(1, dt)[0]) for name, dt in
          (("pi_p", PI_P), ("pi_s", PI_S), ("ss_p", SS_P), ("ss_s", SS_S), ("sta_p", STA_P), ("sta_s", STA_S),
           ("ref_p", REF_P))}
    sigs = {pi_step: (ty["pi_p"], ty["pi_s"], F, F), plant_step: (ty["ss_p"], ty["ss_s"], F),
            sta_step: (ty["sta_p"], ty["sta_s"], F, F), reference: (ty["ref_p"], F)}
    names = {PI_P: "gf_pi_params", PI_S: "gf_pi_state"}
    return build(translate(list(sigs), sigs, struct_names=names), tmp_path_factory.mktemp("rec"), "rec")


def test_pi_controller(lib):
    rng = np.random.default_rng(1)
    p = np.zeros(1, PI_P)
    p[0] = (0.4, 25.0, 1e-4, 0.8, 5.0)
    s_py, s_c = np.zeros(1, PI_S), np.zeros(1, PI_S)
    saturated = 0
    for k in range(5000):
        y, yd = rng.uniform(0, 12), 10.0 if k > 100 else rng.uniform(0, 2)
        u_py, u_c = pi_step(p[0], s_py[0], y, yd), lib.pi_step(p, s_c, y, yd)
        assert np.float64(u_py).tobytes() == np.float64(u_c).tobytes(), k
        assert _bits(s_py) == _bits(s_c), k
        saturated += abs(u_py) == 5.0
    assert s_py["n"][0] == 5000 and s_py["active"][0]
    assert 0 < saturated < 5000  # both branches of the anti-windup were taken


def test_state_space_plant_matrix_vector(lib):
    rng = np.random.default_rng(2)
    p = np.zeros(1, SS_P)
    a = rng.normal(size=(4, 4)) * 0.3
    p["Ad"][0] = a / max(1.0, np.max(np.abs(np.linalg.eigvals(a))) * 1.05)  # stable
    p["Bd"][0], p["C"][0] = rng.normal(size=4), rng.normal(size=4)
    s_py, s_c = np.zeros(1, SS_S), np.zeros(1, SS_S)
    us = np.sin(0.01 * np.arange(5000)) + rng.normal(size=5000) * 0.1
    ys = []
    for k, u in enumerate(us):
        y_py, y_c = plant_step(p[0], s_py[0], float(u)), lib.plant_step(p, s_c, float(u))
        assert np.float64(y_py).tobytes() == np.float64(y_c).tobytes(), k
        assert _bits(s_py) == _bits(s_c), k
        ys.append(y_py)
    # What the compared code computes is the plant: the same recursion in numpy (other summation order).
    x, ref = np.zeros(4), []
    for u in us:
        ref.append(p["C"][0] @ x)
        x = p["Ad"][0] @ x + p["Bd"][0] * u
    np.testing.assert_allclose(ys, ref, rtol=1e-10, atol=1e-12)
    assert np.std(ys) > 0.01


def test_super_twisting_nested_record(lib):
    rng = np.random.default_rng(3)
    p = np.zeros(1, STA_P)
    p["g"][0] = (0.7, 12.0, -1)
    p["ts"], p["lam"][0], p["mode"] = 1e-3, (3.0, 0.5, 0.01), np.uint64(2**63 + 5)
    s_py, s_c = np.zeros(1, STA_S), np.zeros(1, STA_S)
    for k in range(4000):
        e, e_dot = rng.normal() * 2.0, rng.normal() * 10.0
        if k % 50 == 0:
            e, e_dot = 0.0, 0.0  # s == 0: the sgn(0) branch, pos and neg both False
        u_py, u_c = sta_step(p[0], s_py[0], e, e_dot), lib.sta_step(p, s_c, e, e_dot)
        assert np.float64(u_py).tobytes() == np.float64(u_c).tobytes(), k
        assert _bits(s_py) == _bits(s_c), k
    assert s_py["count"][0] == np.uint64((4000 * (2**63 + 5)) % 2**64)  # uint64 wraps around in both


def test_tuple_result(lib):
    p = np.zeros(1, REF_P)
    p[0] = (2.0, 3.5, 10.0, 0.25)
    for t in np.linspace(-1.0, 3.0, 2001):
        want, got = reference(p[0], float(t)), lib.reference(p, float(t))
        assert [np.float64(v).tobytes() for v in want[:2]] == [np.float64(v).tobytes() for v in got[:2]]
        assert want[2] == got[2] and isinstance(got[2], int)


def test_struct_layout_independently(lib, tmp_path):
    """A separate C program prints sizeof and offsetof of every generated struct member."""
    tr = lib.translation
    (tmp_path / "rec.h").write_text(tr.header())
    checks = []
    for name, dt in tr.structs.items():
        checks.append(f'    printf("{name} size %zu\\n", sizeof({name}));')
        for field in dt.names:
            checks.append(f'    printf("{name} {field} %zu\\n", offsetof({name}, {field}));')
    (tmp_path / "lay.c").write_text('#include <stdio.h>\n#include "rec.h"\nint main(void)\n{\n'
                                    + "\n".join(checks) + "\n    return 0;\n}\n")
    subprocess.run(["gcc", *STRICT_FLAGS, "lay.c", "-o", "lay"], cwd=tmp_path, check=True)
    out = subprocess.run([str(tmp_path / "lay")], capture_output=True, text=True, check=True).stdout.split("\n")
    got = {tuple(line.split()[:-1]): int(line.split()[-1]) for line in out if line}
    for name, dt in tr.structs.items():
        assert got[(name, "size")] == dt.itemsize
        for field in dt.names:
            assert got[(name, field)] == dt.fields[field][1], (name, field)
    assert tr.structs["gf_pi_params"] == PI_P and tr.structs["gf_pi_state"] == PI_S  # the struct_names given
    assert "gf_sta_step_p_g" in tr.structs  # the nested record got its own struct
    assert PI_S.fields["n"][1] == 8  # the bool is padded as C pads it (align=True)


def test_packed_dtype_that_c_cannot_lay_out_is_refused():
    from gripforce.codegen.translate import TranslateError

    packed = np.dtype([("flag", "?"), ("x", "f8")])  # x at byte 1: no C struct has that
    rec = numba.typeof(np.zeros(1, packed)[0])

    @numba.njit
    def f(r):
        return r.x

    with pytest.raises(TranslateError, match=r"record field 'x' sits at byte 1.*align=True"):
        translate(f, [(rec,)])


def test_dtype_with_gaps_gets_padding(tmp_path):
    gappy = np.dtype({"names": ["a", "b"], "formats": ["f8", "i8"], "offsets": [0, 16], "itemsize": 32})
    rec = numba.typeof(np.zeros(1, gappy)[0])

    @numba.njit
    def bump(r, x):
        r.b += 1
        r.a = r.a * x + r.b
        return r.a

    tr = translate(bump, [(rec, F)])
    lib = build(tr, tmp_path, "gap")
    r_py, r_c = np.zeros(1, gappy), np.zeros(1, gappy)
    for x in np.linspace(-2, 2, 50):
        assert bump(r_py[0], x) == lib.bump(r_c, x)
        assert r_py.tobytes() == r_c.tobytes()
    assert "unsigned char pad0_[8];" in tr.types and "unsigned char pad_end_[8];" in tr.types


def test_row_then_element_indexing(tmp_path):
    """p.Ad[i][j] (a row of a 2-D sub-array, then its element) is p.Ad[i, j]."""

    @numba.njit
    def trace_minus_corner(p):
        acc = 0.0
        for i in range(4):
            acc += p.Ad[i][i]
        return acc - p.Ad[0][-1] + len(p.Ad[1]) + p.Ad.shape[1]

    rec = numba.typeof(np.zeros(1, SS_P)[0])
    lib = build(translate(trace_minus_corner, [(rec,)]), tmp_path, "row")
    p = np.zeros(1, SS_P)
    p["Ad"][0] = np.arange(16.0).reshape(4, 4) * 0.37
    assert trace_minus_corner(p[0]) == lib.trace_minus_corner(p)


def test_field_named_as_a_c_keyword(tmp_path):
    dt = np.dtype([("double", "f8"), ("int", "i8")])

    @numba.njit
    def step(r, x):
        r.int += 1
        r.double = r.double * x + r.int
        return r.double

    tr = translate(step, [(numba.typeof(np.zeros(1, dt)[0]), F)])
    lib = build(tr, tmp_path, "kw")
    r_py, r_c = np.zeros(1, dt), np.zeros(1, dt)
    for x in (0.5, 2.0, -1.0):
        assert step(r_py[0], x) == lib.step(r_c, x) and r_py.tobytes() == r_c.tobytes()
    assert "gf_real double_;" in tr.types and "int64_t int_;" in tr.types


def test_static_entry_points_for_an_including_unit(tmp_path):
    """export=False: everything is static (no prototypes); a unit that includes the source calls the entries."""
    ty = numba.typeof(np.zeros(1, PI_P)[0]), numba.typeof(np.zeros(1, PI_S)[0])
    tr = translate(pi_step, [(*ty, F, F)], export=False)
    assert tr.prototypes == "" and "static gf_real gf_pi_step(" in tr.body
    (tmp_path / "wrap.c").write_text(tr.source() + "\ndouble api_step(void *p, void *s, double y, double yd);\n"
                                     "double api_step(void *p, void *s, double y, double yd)\n{\n"
                                     "    return gf_pi_step(p, s, y, yd);\n}\n")
    res = subprocess.run(["gcc", *STRICT_FLAGS, "-c", "wrap.c"], cwd=tmp_path, capture_output=True, text=True)
    assert res.returncode == 0 and not res.stderr, res.stderr


def test_two_prefixes_link_into_one_library(tmp_path):
    ty = numba.typeof(np.zeros(1, PI_P)[0]), numba.typeof(np.zeros(1, PI_S)[0])
    a = translate(pi_step, [(*ty, F, F)], prefix="left_")
    b = translate(pi_step, [(*ty, F, F)], prefix="right_", precision="float")
    # One C file: the first translation whole, the second's types, prototypes and functions after it.
    (tmp_path / "both.c").write_text(a.source() + "\n" + b.types + "\n" + b.prototypes + "\n" + b.body)
    res = subprocess.run(["gcc", *STRICT_FLAGS, "-c", "both.c", "-o", "both.o"], cwd=tmp_path,
                         capture_output=True, text=True)
    assert res.returncode == 0 and not res.stderr, res.stderr
