"""Scalar types of the subset: numba's typing rules, their C spellings and exact C literals.

Every operation's result type is asked from numba's own typing context, so the C computes in the types
numba computes in. The subset's scalars are ``float64`` (C ``real``, a typedef for ``double`` or ``float``),
``int64`` (``int64_t``), ``uint64`` (``uint64_t``) and ``bool`` (``int``).
"""

from __future__ import annotations

import functools
import math
import operator
from typing import Any

import numpy as np
from numba.core import types as nt
from numba.core.registry import cpu_target

__all__ = [
    "BOOL",
    "INT",
    "NONE",
    "REAL",
    "SCALARS",
    "UINT",
    "CTypes",
    "is_array",
    "resolve",
    "unify",
    "unlit",
]

REAL = nt.float64
INT = nt.int64
UINT = nt.uint64
BOOL = nt.boolean
NONE = nt.none
SCALARS = (REAL, INT, UINT, BOOL)
ARRAY_DTYPES = (REAL, INT, UINT)

INT64_MIN = -(2**63)
INT64_MAX = 2**63 - 1
UINT64_MAX = 2**64 - 1


def unlit(t: Any) -> Any:
    """The type without its literal value (``Literal[int](3)`` -> ``int64``)."""
    return nt.unliteral(t)


def is_array(t: Any) -> bool:
    """A 1-D C-contiguous array (parameter) or a record's sub-array."""
    return isinstance(t, nt.Array)


@functools.cache
def _ctx() -> Any:
    ctx = cpu_target.typing_context
    ctx.refresh()
    return ctx


@functools.lru_cache(maxsize=4096)
def resolve(fn: Any, argtypes: tuple[Any, ...]) -> Any:
    """numba's signature for ``fn(*argtypes)`` (an operator, builtin, math or numpy function), or None."""
    try:
        return _ctx().resolve_function_type(fn, argtypes, {})
    except Exception:  # numba reports "no implementation" in several ways; all mean "not typable"
        return None


def unify(a: Any, b: Any) -> Any:
    """numba's unification of two types (``int64``, ``float64`` -> ``float64``), or None."""
    return _ctx().unify_types(unlit(a), unlit(b))


class CTypes:
    """C spellings for one precision and identifier prefix."""

    def __init__(self, precision: str, prefix: str) -> None:
        self.single = precision == "float"
        self.real = prefix + "real"
        self.prefix = prefix

    def scalar(self, t: Any) -> str:
        t = unlit(t)
        if t == REAL:
            return self.real
        if t == INT:
            return "int64_t"
        if t == UINT:
            return "uint64_t"
        if t == BOOL:
            return "int"
        raise KeyError(t)

    def element(self, t: Any) -> str:
        """C type of an array element or record field of numba type ``t`` (bool is one byte there)."""
        return "unsigned char" if unlit(t) == BOOL else self.scalar(t)

    def zero(self, t: Any) -> str:
        return self.real_lit(0.0) if unlit(t) == REAL else "0"

    def real_lit(self, x: float) -> str:
        """A literal equal to ``x`` (double) or to ``x`` rounded once to single precision (float)."""
        x = float(x)
        if self.single:
            with np.errstate(over="ignore"):
                x32 = np.float32(x)
            if math.isfinite(x32):
                text = str(x32)  # the shortest text that reads back as x32
                if "." not in text and "e" not in text:
                    text += ".0"
                return text + "f"
            x = float(x32)
        if math.isnan(x):
            return "NAN"
        if math.isinf(x):
            return "INFINITY" if x > 0 else "-INFINITY"
        return repr(x)

    @staticmethod
    def int_lit(v: int) -> str:
        if v == INT64_MIN:
            return "INT64_MIN"
        if -(2**31) <= v < 2**31:
            return str(v)
        return f"INT64_C({v})"

    @staticmethod
    def uint_lit(v: int) -> str:
        return f"UINT64_C({v})" if v < 2**31 else f"UINT64_C({v:#x})"

    def math(self, name: str) -> str:
        """The libm function for the precision (``sqrt`` or ``sqrtf``)."""
        return name + "f" if self.single else name


def wrap_int64(v: int) -> int:
    """``v`` reduced to int64 with two's-complement wrap-around (what numba's integer arithmetic does)."""
    v &= UINT64_MAX
    return v - 2**64 if v > INT64_MAX else v


# Binary operators of the AST and their Python operator functions (for numba's typing).
BINOPS = {
    "Add": (operator.add, "+"), "Sub": (operator.sub, "-"), "Mult": (operator.mul, "*"),
    "Div": (operator.truediv, "/"), "FloorDiv": (operator.floordiv, "//"), "Mod": (operator.mod, "%"),
    "Pow": (operator.pow, "**"), "LShift": (operator.lshift, "<<"), "RShift": (operator.rshift, ">>"),
    "BitAnd": (operator.and_, "&"), "BitOr": (operator.or_, "|"), "BitXor": (operator.xor, "^"),
}
CMPOPS = {
    "Lt": (operator.lt, "<"), "LtE": (operator.le, "<="), "Gt": (operator.gt, ">"), "GtE": (operator.ge, ">="),
    "Eq": (operator.eq, "=="), "NotEq": (operator.ne, "!="),
}
