"""The translator's semantic choices, each compared bit for bit with numba on edge and random inputs.

Every function below is compiled by numba and translated to C; both are called with the same arguments and
every result must be identical (floats as bit patterns, so NaN signs and -0.0 count). The inputs are chosen to
hit each rule's edge: negative operands of ``//`` and ``%``, signed zeros, NaN and ties in ``min``/``max``,
integer powers, integer wrap-around, uint64/int64 mixing (numba 0.68 computes uint64 + int64 in int64 and
compares them as float64), truncating ``int()``, Python's loop-variable and tuple-assignment rules.
"""

from __future__ import annotations

import itertools
import math

import numba
import numpy as np
import pytest

from gripforce.codegen.translate import translate
from gripforce.codegen.translate.build import build

F, I, U, B = numba.float64, numba.int64, numba.uint64, numba.boolean
AF = numba.types.Array(numba.float64, 1, "C")
AI = numba.types.Array(numba.int64, 1, "C")
_FREQS = (0.5, 1.5, 4.0, 9.5)
_TWO40 = 1 << 40
_MASK = np.uint64(0xFFFF0000FFFF0000)


@numba.njit
def real_ops(a, b):
    return (a // b, a % b, a ** 2, a ** 3, a ** 5, a ** 8, a ** 9, a ** 0, a ** 0.5, a ** 2.0, a ** -1.0,
            a ** 1.0, a ** 0.0, a ** 1.5, a ** -0.5, a ** 3.0, a ** b, -a, abs(a), a / b, +a, a - b - a, a - (b - a),
            (a + b) * (a - b))


@numba.njit
def real_inverse_powers(a):
    return a ** -1, a ** -2, a ** -5


@numba.njit
def int_ops(i, j):
    return (i // j, i % j, i * j + 7, i ** 3, i ** 0, abs(i), -i, i / j, i << 3, i >> 2, i & j, i | j, i ^ j, ~i,
            _TWO40 * 3 + i, (1 << 40) + i, 3000000 * 3000000 - i, i // 3, i % -3)


@numba.njit
def mixed_ops(i, x, n):
    return (i * x, x + i, i / n, x ** n, i ** n if 0 <= n < 100 else 0, float(i), int(x), math.floor(x),
            math.ceil(x), math.trunc(x), x > i, i == x, min(i, x), max(x, i, 0.5), math.sqrt(i * i), abs(i) + abs(x),
            x // i if i != 0 else 0.0)


@numba.njit
def minmax(a, b, c):
    return max(a, b), min(a, b), max(a, b, c), min(c, b, a), max(0.0, a), min(a, 0.0)


@numba.njit
def uint_ops(u, v, i):
    w = v | np.uint64(1)
    return (u + v, u * v, u ^ (v >> np.uint64(7)), u - v, u // w, u % w, float(u), u + i, u < i, u == v,
            np.uint64(i), u >> np.uint64(63), u << np.uint64(3), u & _MASK, u >> 5, u * 3, ~u, -u, u > 2.5)


@numba.njit
def logic(a, b, i):
    c = a < b < 2.0
    d = a if i > 0 else b
    e = i if a > 0.0 else 0.5
    f = (a > 0.0 and b > 0.0) or not i > 2
    g = 0
    if a and i:
        g = 1
    elif not b:
        g = 2
    h = 10 if a == b else (20 if a != a else 30)
    return c, d, e, f, g, ~(a > b), -(a > b), (a > b) + (b > a), h, bool(a), a >= b or b >= a


@numba.njit
def mathfns(x, y):
    return (math.sqrt(x), math.exp(y), math.log(x), math.log10(x), math.sin(y), math.cos(y), math.tan(y),
            math.atan(y), math.tanh(y), math.fabs(y), math.expm1(y), math.log1p(x), math.atan2(y, x),
            math.copysign(x, y), math.pow(x, y), math.pow(y, 3),
            math.isfinite(y), math.isnan(y), math.isinf(y), math.pi * y, math.inf > y, math.sqrt(-x))


@numba.njit
def npfns(x, y):
    return (np.sqrt(x), np.exp(y), np.log(x), np.log10(x), np.sin(y), np.cos(y), np.fabs(y), np.floor(y),
            np.isfinite(y), np.isnan(y), np.isinf(y), np.float64(x), np.int64(y) if abs(y) < 1e18 else 0)


@numba.njit
def loops(n, x):
    acc = 0.0
    i = -1
    for i in range(n):
        acc = acc * x + i
        i = i * 2  # Python ignores this for the iteration and keeps it after the loop's last pass
    k = -1
    for k in range(10, n, -3):
        acc += k
    m = n
    for j in range(m):
        m = m + 1  # the stop was evaluated once
        acc -= j
    cnt = 0
    while True:
        cnt += 1
        if cnt % 3 == 0:
            continue
        if cnt > 10:
            break
    a, b = x, acc
    a, b = b, a
    p = q = 2.5
    odd = 0
    for r in range(1, 2 * n + 1, 2):
        odd += r
    return acc, i, k, m, cnt, a, b, p + q, odd


@numba.njit
def undefined_on_a_path(x):
    if x > 0.0:
        y = 2.0 * x
        n = 3
    # Python raises UnboundLocalError for x <= 0. numba returns 0.0 for y, and 3 for n, which it types as the
    # literal 3; the C does the same.
    return y, n


@numba.njit
def c_names(x, unused_param, unused_array):
    """Locals named as C keywords, libm functions and macros, and the translation's own prefix."""
    double = x * 2.0
    exp = math.exp(x)  # a local called exp next to a call of exp
    y1 = double + exp
    NAN = 1.5
    gf_real = 2
    int64_t = gf_real + 1
    unused_local = x + 1.0  # noqa: F841 (an unused local must not make the C warn)
    return y1 + NAN + int64_t


@numba.njit
def _scaled(x, scale=3.0, shift=1):
    return x * scale + shift


@numba.njit
def _two(x):
    return x + 1.0, int(x) * 2


@numba.njit
def arrays(v, w, n):
    v[0], v[1] = v[1], v[0]
    w[0] += 3
    w[1] //= 2
    v[2] **= 2
    v[3] %= 1.5
    w[2] = v[4] // 1.0
    v[5] = w[3]
    s = 0
    for i in range(n):
        s += w[i]
    t = _FREQS[2] + _FREQS[-1] + len(_FREQS)
    v[6], w[4] = _two(v[7])
    c, d = _two(t)
    return s, t, _scaled(v[4], scale=2.0), _scaled(v[5]), _scaled(shift=2, x=1.5), c, d


@numba.njit
def only_lengths(x):
    return x * len(_FREQS)


def test_unused_constants_are_not_emitted(tmp_path):
    tr = translate(only_lengths, [(F,)])
    assert "gf_FREQS" not in tr.source() and "x * 4" in tr.source()
    assert build(tr, tmp_path, "len").only_lengths(1.5) == only_lengths(1.5)


def _same(a: object, b: object, nan_in: bool) -> bool:
    """Equal values of the same kind; floats as bit patterns.

    With a NaN among the inputs (``nan_in``), a NaN result only has to be a NaN: IEEE 754 leaves the sign and
    payload of a NaN propagated from NaN operands open, and it depends on the operand order of the SSE
    instruction each compiler picks. A NaN that an operation creates from numbers is compared bit for bit.
    """
    if isinstance(a, float) or isinstance(b, float):
        if not (isinstance(a, float) and isinstance(b, float)):
            return False
        if nan_in and math.isnan(a) and math.isnan(b):
            return True
        return np.float64(a).view(np.uint64) == np.float64(b).view(np.uint64)
    return a == b and isinstance(a, bool) == isinstance(b, bool)


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    sigs = {real_ops: (F, F), real_inverse_powers: (F,), int_ops: (I, I), mixed_ops: (I, F, I), minmax: (F, F, F),
            uint_ops: (U, U, I), logic: (F, F, I), mathfns: (F, F), npfns: (F, F), loops: (I, F),
            arrays: (AF, AI, I), undefined_on_a_path: (F,), c_names: (F, I, AF)}
    return build(translate(list(sigs), sigs), tmp_path_factory.mktemp("sem"), "sem")


def _check(py, c, args):
    want, got = py(*args), c(*args)
    nan_in = any(isinstance(a, float) and math.isnan(a) for a in args)
    assert len(want) == len(got)
    for k, (w, g) in enumerate(zip(want, got, strict=True)):
        assert _same(w, g, nan_in), f"{py.__name__}{args} result {k}: numba {w!r}, C {g!r}"


REALS = [0.0, -0.0, 1.0, -1.0, 2.5, -2.5, 7.0, -7.0, 0.1, 3.0, 1e-300, -1e300, 1e300, 5e-324, math.inf, -math.inf,
         math.nan, -math.nan, 1.0 + 2**-52, 123456.789]


def test_real_operators(lib):
    rng = np.random.default_rng(1)
    pairs = list(itertools.product(REALS, [b for b in REALS if b != 0.0]))
    pairs += [tuple(v) for v in rng.normal(size=(500, 2)) * 10.0 ** rng.uniform(-5, 5, size=(500, 2))]
    for a, b in pairs:
        _check(real_ops, lib.real_ops, (float(a), float(b)))
    # Not 0 or tiny: a ** -n divides by a ** n, and numba raises ZeroDivisionError where that is 0.
    for a in [r for r in REALS if not abs(r) < 1e-100] + list(rng.normal(size=200)):
        _check(real_inverse_powers, lib.real_inverse_powers, (float(a),))


def test_int_operators(lib):
    vals = [0, 1, -1, 2, -2, 3, -3, 7, -7, 100, -100, 2**20 + 3, -(2**20) - 5, 2**31 - 1, -(2**31)]
    for i, j in itertools.product(vals, [v for v in vals if v != 0]):
        _check(int_ops, lib.int_ops, (i, j))


def test_mixed_operators(lib):
    rng = np.random.default_rng(2)
    # No zero divisors and no 0.0 ** negative: numba raises ZeroDivisionError there, C cannot.
    for i, x, n in itertools.product([0, 1, -1, 3, -4, 2**30], [0.5, -0.0 + 1.0, 1.5, -2.5, 1e10, -7.0, 3.0],
                                     [1, -1, 2, 3, -3, 7, 17, 70000]):
        _check(mixed_ops, lib.mixed_ops, (i, x, n))
    for x in rng.normal(size=100) * 100:
        _check(mixed_ops, lib.mixed_ops, (int(x), float(x), 5))


def test_min_max_ties_and_nan(lib):
    vals = [0.0, -0.0, 1.0, -1.0, math.nan, 2.0]
    for a, b, c in itertools.product(vals, repeat=3):
        _check(minmax, lib.minmax, (a, b, c))


def test_uint64_arithmetic(lib):
    vals = [0, 1, 2, 3, 2**63, 2**64 - 1, 2**63 - 1, 0x9E3779B97F4A7C15, 12345]
    for u, v, i in itertools.product(vals, vals, [0, 1, -1, 5, -(2**40), 2**62]):
        _check(uint_ops, lib.uint_ops, (np.uint64(u), np.uint64(v), i))


def test_logic_and_conditionals(lib):
    vals = [0.0, -0.0, 1.0, -1.0, 2.0, 3.0, math.nan]
    for a, b, i in itertools.product(vals, vals, [0, 1, 3, -2]):
        _check(logic, lib.logic, (a, b, i))


def test_math_functions(lib):
    rng = np.random.default_rng(3)
    xs = [*np.abs(rng.normal(size=400)) * 10.0 ** rng.uniform(-3, 3, size=400), 0.0, 1.0, math.inf, 1e-310]
    # (math.floor and co. return int64: not called on NaN or inf, whose conversion numba and C leave undefined)
    ys = [*rng.normal(size=400) * 10.0 ** rng.uniform(-3, 3, size=400), 0.0, -0.0, math.nan, -math.inf]
    for x, y in zip(xs, ys, strict=True):
        _check(mathfns, lib.mathfns, (float(x), float(y)))
        _check(npfns, lib.npfns, (float(x), float(y)))


def test_loop_and_assignment_rules(lib):
    for n in range(-2, 9):
        for x in (0.5, -1.25, 3.0):
            _check(loops, lib.loops, (n, x))


def test_c_reserved_names_and_unused_variables(lib):
    """The build is -Werror (-Wall -Wextra): unused parameters and locals must not warn, reserved names not clash."""
    for x in (0.5, -2.0):
        assert c_names(x, 1, np.zeros(1)) == lib.c_names(x, 1, np.zeros(1))
    src = lib.translation.source()
    assert "gf_real double_ = 0.0;" in src and "gf_real exp_ = 0.0;" in src and "int64_t v_gf_real = 2;" in src
    assert "(void)unused_param;" in src and "(void)unused_local;" in src


def test_variable_read_where_it_was_never_assigned(lib):
    for x in (1.5, -1.5, 0.0):
        _check(undefined_on_a_path, lib.undefined_on_a_path, (x,))
    assert lib.undefined_on_a_path(-1.0) == (0.0, 3)


def test_arrays_keywords_constants_and_tuple_calls(lib):
    rng = np.random.default_rng(4)
    for _ in range(200):
        v0 = rng.normal(size=8) * 5.0
        w0 = rng.integers(-50, 50, size=5)
        v_py, v_c, w_py, w_c = v0.copy(), v0.copy(), w0.copy(), w0.copy()
        want, got = arrays(v_py, w_py, 5), lib.arrays(v_c, w_c, 5)
        assert all(_same(a, b, False) for a, b in zip(want, got, strict=True)), (want, got)
        assert np.array_equal(v_py.view(np.uint64), v_c.view(np.uint64)) and np.array_equal(w_py, w_c)


def test_translated_rules_are_visible_in_the_c(lib):
    """The C spells out the rules: numba's products for x ** n, Python's floor division, min/max helpers."""
    src = lib.translation.source()
    assert "a * (a * a)" in src  # a ** 3, as numba's square-and-multiply computes it
    assert "gf_powi_r(a, 9)" in src  # beyond 8: the C copy of numba's loop
    assert "pow(a, b)" in src  # a float exponent
    assert "gf_floordiv_r(a, b)" in src and "gf_mod_i(i, j)" in src
    assert "(int64_t)((uint64_t)i << 3)" in src  # int64 shifts wrap as in numba, without C's undefined behaviour
