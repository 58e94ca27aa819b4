"""C identifiers for Python names: keywords and names of the included headers are never reused."""

from __future__ import annotations

import re
from collections.abc import Container

__all__ = ["RESERVED", "c_identifier"]

_KEYWORDS = """auto break case char const continue default do double else enum extern float for goto if inline int
long register restrict return short signed sizeof static struct switch typedef union unsigned void volatile while
_Bool _Complex _Imaginary""".split()
# <math.h> (C99, with the f and l variants), <stdint.h> and <stddef.h> names a local must not shadow.
_MATH = """acos asin atan atan2 cos sin tan acosh asinh atanh cosh sinh tanh exp exp2 expm1 frexp ilogb ldexp log
log10 log1p log2 logb modf scalbn scalbln cbrt fabs hypot pow sqrt erf erfc lgamma tgamma ceil floor nearbyint rint
lrint llrint round lround llround trunc fmod remainder remquo copysign nan nextafter nexttoward fdim fmax fmin
fma""".split()
_MACROS = """isfinite isnan isinf isnormal signbit fpclassify isgreater isgreaterequal isless islessequal
islessgreater isunordered NAN INFINITY HUGE_VAL HUGE_VALF HUGE_VALL FP_NAN FP_INFINITE FP_ZERO FP_SUBNORMAL
FP_NORMAL FP_FAST_FMA MATH_ERRNO MATH_ERREXCEPT math_errhandling float_t double_t NULL offsetof size_t ptrdiff_t
wchar_t int8_t int16_t int32_t int64_t uint8_t uint16_t uint32_t uint64_t intptr_t uintptr_t intmax_t uintmax_t
INT64_C UINT64_C INT64_MIN INT64_MAX UINT64_MAX INTMAX_C UINTMAX_C errno assert main""".split()
RESERVED = frozenset(_KEYWORDS + _MATH + [m + "f" for m in _MATH] + [m + "l" for m in _MATH] + _MACROS)
_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def c_identifier(name: str, taken: Container[str]) -> str | None:
    """A C identifier for the Python ``name`` that is not reserved and not in ``taken``; None if not ASCII.

    Names C reserves (keywords, header names, a leading underscore before a capital or a second
    underscore) get a trailing underscore until they are free.
    """
    if not _IDENT.match(name):
        return None
    out = name
    if out.startswith("__") or re.match(r"^_[A-Z]", out):
        out = "v" + out
    while out in RESERVED or out in taken:
        out += "_"
    return out
