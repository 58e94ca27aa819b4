"""C copies of numba's implementations of the operations C does not have with Python's meaning.

Each helper mirrors the numba source it names (numba/cpython/numbers.py, builtins.py) operation by operation.
Where numba raises (division by zero with ``error_model='python'``), C cannot; the helpers then return what
numba returns with ``error_model='numpy'``.
"""

from __future__ import annotations

import string
from typing import Any

__all__ = ["DEPENDS", "HELPERS", "render"]

_MINMAX = """/* Python's $what(a, b) on $kind: b only if strictly $rel (ties and NaN keep a), as numba's do_minmax */
static $ctype ${p}$name($ctype a, $ctype b)
{
    return b $op a ? b : a;
}"""

HELPERS: dict[str, str] = {
    "divmod_r": """/* Python's float divmod, as numba's real_divmod_func_body (from CPython's float_divmod) */
static $real ${p}divmod_r($real vx, $real wx, $real *pmod)
{
    $real mod = $fmod(vx, wx);
    $real div = (vx - mod) / wx;
    $real floordiv;
    if (mod != $zero) { /* unordered: NaN counts as non-zero */
        if ((wx < $zero) != (mod < $zero)) {
            div = div - $one;
            mod = mod + wx;
        }
    } else {
        mod = wx < $zero ? -$zero : $zero;
    }
    if (div < $zero || div > $zero) { /* ordered: NaN counts as zero */
        floordiv = $floor(div);
        if (div - floordiv > $half) {
            floordiv = floordiv + $one;
        }
    } else {
        div = div * div;
        floordiv = div * vx / wx;
    }
    *pmod = mod;
    return floordiv;
}""",
    "floordiv_r": """/* x // y on floats (numba: real_floordiv_impl; y == 0 gives x / y) */
static $real ${p}floordiv_r($real x, $real y)
{
    $real mod;
    if (y == $zero) {
        return x / y;
    }
    return ${p}divmod_r(x, y, &mod);
}""",
    "mod_r": """/* x % y on floats (numba: real_mod_impl; y == 0 gives fmod(x, y)) */
static $real ${p}mod_r($real x, $real y)
{
    $real mod;
    if (y == $zero) {
        return $fmod(x, y);
    }
    (void)${p}divmod_r(x, y, &mod);
    return mod;
}""",
    "floordiv_i": """/* x // y on int64 (numba: int_divmod_signed; y == 0 and INT64_MIN // -1 give 0) */
static int64_t ${p}floordiv_i(int64_t x, int64_t y)
{
    int64_t q, r;
    if (y == 0 || (x == INT64_MIN && y == -1)) {
        return 0;
    }
    q = x / y;
    r = x % y;
    if (r != 0 && (y ^ r) < 0) {
        q = q - 1;
    }
    return q;
}""",
    "mod_i": """/* x % y on int64, the sign of y (numba: int_divmod_signed; y == 0 and INT64_MIN % -1 give 0) */
static int64_t ${p}mod_i(int64_t x, int64_t y)
{
    int64_t r;
    if (y == 0 || (x == INT64_MIN && y == -1)) {
        return 0;
    }
    r = x % y;
    if (r != 0 && (y ^ r) < 0) {
        r = r + y;
    }
    return r;
}""",
    "floordiv_u": """/* x // y on uint64 (y == 0 gives 0) */
static uint64_t ${p}floordiv_u(uint64_t x, uint64_t y)
{
    return y == 0 ? 0 : x / y;
}""",
    "mod_u": """/* x % y on uint64 (y == 0 gives 0) */
static uint64_t ${p}mod_u(uint64_t x, uint64_t y)
{
    return y == 0 ? 0 : x % y;
}""",
    "powi_r": """/* a ** b, float a, int64 b: numba's int_power (square and multiply; pow beyond |b| = 0x10000) */
static $real ${p}powi_r($real a, int64_t b)
{
    $real r = $one;
    int64_t e;
    if (b > 0x10000 || b < -0x10000) {
        return $pow(a, ($real)b);
    }
    e = b < 0 ? -b : b;
    while (e != 0) {
        if (e & 1) {
            r *= a;
        }
        e >>= 1;
        a *= a;
    }
    return b < 0 ? $one / r : r;
}""",
    "powi_i": """/* a ** b on int64: numba's int_power (negative b: 1 and -1 keep their power, 0 and the rest
 * give 0; beyond b = 0x10000 the power in double), multiplied in uint64 so that it wraps around as numba's
 * integers do */
static int64_t ${p}powi_i(int64_t a, int64_t b)
{
    uint64_t r = 1, x = (uint64_t)a;
    if (b < 0) {
        return a == 1 ? 1 : (a == -1 ? ((b & 1) ? -1 : 1) : 0);
    }
    if (b > 0x10000) {
        return (int64_t)pow((double)a, (double)b);
    }
    while (b != 0) {
        if (b & 1) {
            r *= x;
        }
        b >>= 1;
        x *= x;
    }
    return (int64_t)r;
}""",
    "square_r": """/* x ** 2.0: LLVM (numba) rewrites pow(x, 2.0) as x * x */
static $real ${p}square_r($real x)
{
    return x * x;
}""",
    "sqrtpow_r": """/* x ** 0.5: LLVM (numba) rewrites pow(x, 0.5) as x == -inf ? inf : fabs(sqrt(x))
 * (SimplifyLibCalls, replacePowWithSqrt) */
static $real ${p}sqrtpow_r($real x)
{
    return x == -INFINITY ? INFINITY : $fabs($sqrt(x));
}""",
    "abs_i": """/* abs() on int64 (numba: int_abs_impl; abs(INT64_MIN) wraps to INT64_MIN) */
static int64_t ${p}abs_i(int64_t a)
{
    return a < 0 ? (int64_t)(0 - (uint64_t)a) : a;
}""",
}
for _which, _op, _rel in (("max", ">", "greater"), ("min", "<", "smaller")):
    for _suffix, _ctype, _kind in (("r", "$real", "floats"), ("i", "int64_t", "int64"), ("u", "uint64_t", "uint64"),
                                   ("b", "int", "bools")):
        HELPERS[f"{_which}_{_suffix}"] = string.Template(_MINMAX).safe_substitute(
            what=_which, kind=_kind, rel=_rel, ctype=_ctype, name=f"{_which}_{_suffix}", op=_op)

DEPENDS = {"floordiv_r": ("divmod_r",), "mod_r": ("divmod_r",)}


def render(name: str, prefix: str, ct: Any) -> str:
    """The C text of helper ``name`` for the prefix and precision of ``ct`` (a :class:`CTypes`)."""
    return string.Template(HELPERS[name]).substitute(
        p=prefix, real=ct.real, fmod=ct.math("fmod"), floor=ct.math("floor"), pow=ct.math("pow"),
        sqrt=ct.math("sqrt"), fabs=ct.math("fabs"),
        zero=ct.real_lit(0.0), one=ct.real_lit(1.0), half=ct.real_lit(0.5))
