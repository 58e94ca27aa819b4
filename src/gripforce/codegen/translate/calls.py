"""Calls: njit functions (translated recursively), math and numpy scalar functions, builtins and casts."""

from __future__ import annotations

import ast
import builtins
import inspect
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numba.core import types as nt
from numba.core.dispatcher import Dispatcher

from gripforce.codegen.translate.cexpr import ATOM, EQ, MUL, POSTFIX, SHIFT, UNARY, CExpr, merge, paren
from gripforce.codegen.translate.frontend import load, py_function
from gripforce.codegen.translate.types import (
    BOOL,
    INT,
    NONE,
    REAL,
    SCALARS,
    UINT,
    UINT64_MAX,
    is_array,
    resolve,
    unify,
    unlit,
)

__all__ = ["GENERIC", "call", "power"]

GENERIC: dict[Any, Callable[[tuple[Any, ...]], Any]] = {}
"""Plain functions that numba resolves by ``@overload`` (dispatch by type): function -> resolver. The resolver
maps the numba argument types of a call to the njit function numba compiles for them, which is translated."""

# Scalar math: the libm function numba calls (its LLVM intrinsic or extern lowers to it) and the result kind:
# "real" (float64), "int" (math.floor & co. return int64 in numba), "test" (bool, C99 classification macros).
_MATH: dict[Any, tuple[str, str]] = {}
for _name in ("sqrt", "exp", "log", "log10", "sin", "cos", "tan", "atan", "tanh", "fabs", "expm1", "log1p"):
    _MATH[getattr(math, _name)] = (_name, "real")
for _name in ("floor", "ceil", "trunc"):
    _MATH[getattr(math, _name)] = (_name, "int")
for _name in ("isfinite", "isnan", "isinf"):
    _MATH[getattr(math, _name)] = (_name, "test")
    _MATH[getattr(np, _name)] = (_name, "test")
for _name in ("sqrt", "exp", "log", "log10", "sin", "cos", "fabs", "floor"):
    _MATH[getattr(np, _name)] = (_name, "real")
_MATH[math.atan2] = ("atan2", "real2")
_MATH[math.copysign] = ("copysign", "real2")
_INLINE_POW = 8  # largest |exponent| of x ** n written out as products (numba's unrolled squaring)
_CASTS = {float: REAL, np.float64: REAL, int: INT, np.int64: INT, np.uint64: UINT, bool: BOOL}


def call(ex: Any, node: ast.Call) -> CExpr:
    """Translate the call ``node`` in the function of the :class:`Expressions` ``ex``."""
    f = ex.expr(node.func)
    if f.kind != "callable":
        raise ex.err(node, f"calls {f.ty or f.kind}, which is not a function")
    obj = f.const
    if inspect.isfunction(obj) and obj in GENERIC:
        if node.keywords:
            raise ex.err(node, "keyword arguments to a function dispatched by type are not in the subset")
        obj = GENERIC[obj](tuple(unlit(ex.expr(a).ty) for a in node.args))
    if isinstance(obj, Dispatcher) or inspect.isfunction(obj):
        return _user(ex, node, obj)
    if node.keywords:
        raise ex.err(node, "keyword arguments are only accepted by njit functions")
    if any(isinstance(a, ast.Starred) for a in node.args):
        raise ex.err(node, "*args in a call is not in the subset")
    if obj is builtins.len:
        return _len(ex, node)
    if obj is builtins.range:
        raise ex.err(node, "range() is only accepted as the iterable of a for loop")
    args = [ex.scalar(ex.expr(a), a) for a in node.args]
    ex.pure(node, *args)
    flags = merge(*args)
    name = getattr(obj, "__name__", repr(obj))
    if obj is math.pow:
        if len(args) != 2:
            raise ex.err(node, "math.pow takes two arguments")
        return power(ex, args[0], args[1], resolve(math.pow, (args[0].ty, args[1].ty)), node)
    try:
        spec = _MATH.get(obj)
        cast_to = _CASTS.get(obj)
    except TypeError:  # unhashable
        spec = cast_to = None
    if spec is None and cast_to is None and obj not in (builtins.abs, builtins.min, builtins.max):
        raise ex.err(node, f"calls {name}, which is not in the subset (njit functions, math and numpy scalar "
                     "functions, abs, min, max, float, int, bool, len, np.uint64)")
    if obj in (builtins.min, builtins.max):
        return _minmax(ex, node, obj is builtins.max, args)
    if len(args) != (2 if spec and spec[1] == "real2" else 1):
        raise ex.err(node, f"{name} takes {2 if spec and spec[1] == 'real2' else 1} argument(s) here")
    sig = resolve(obj, tuple(a.ty for a in args))
    if sig is None or unlit(sig.return_type) not in SCALARS:
        raise ex.err(node, f"numba has no {name} for {', '.join(str(unlit(a.ty)) for a in args)}")
    res = unlit(sig.return_type)
    ct = ex.ct
    if obj is builtins.abs:
        a = ex.cast(args[0], res)
        if res == REAL:
            return CExpr(f"{ct.math('fabs')}({a.text})", REAL, POSTFIX, **flags)
        if res == UINT:
            return a
        return CExpr(f"{ex.fn.program.helper('abs_i')}({a.text})", res, POSTFIX, **flags)
    if cast_to is not None:
        return _cast(ex, node, args[0], cast_to, res)
    assert spec is not None  # abs, min, max and the casts returned above
    cname, kind = spec
    real_args = ", ".join(ex.cast(a, REAL).text for a in args)
    if kind == "test":
        return CExpr(f"{cname}({real_args})", BOOL, POSTFIX, **flags)
    text = f"{ct.math(cname)}({real_args})"
    if kind == "int":
        return CExpr(f"(int64_t){text}", INT, UNARY, **flags)
    return CExpr(text, REAL, POSTFIX, **flags)


def _cast(ex: Any, node: ast.AST, a: CExpr, to: Any, res: Any) -> CExpr:
    """float(), int(), bool(), np.float64(), np.int64(), np.uint64(): numba's conversions."""
    if res != to:
        raise ex.err(node, f"numba's conversion gives {res}, not {to}")
    if isinstance(a.const, (bool, int, float)):
        v = a.const
        if to == REAL:
            return ex.constant(float(v))
        if to == BOOL:
            return ex.constant(bool(v))
        if isinstance(v, float) and not (math.isfinite(v) and (to == INT or v > -1.0)):
            raise ex.err(node, f"converts the constant {v} to {to}, which numba leaves undefined")
        return ex.constant(int(v) & UINT64_MAX, UINT) if to == UINT else ex.constant(int(v))
    if to == BOOL:
        zero = ex.constant(0, a.ty) if unlit(a.ty) != REAL else ex.constant(0.0)
        return CExpr(f"{paren(a, SHIFT)} != {zero.text}", BOOL, EQ, **merge(a))
    return ex.cast(a, to)


def _minmax(ex: Any, node: ast.AST, is_max: bool, args: list[CExpr]) -> CExpr:
    """Python's min/max on numbers: pairwise from the left, the running value kept unless the next one is
    strictly greater (smaller), so ties and NaN comparisons keep the earlier argument (numba does the same)."""
    if len(args) < 2:
        raise ex.err(node, "min/max need at least two numbers (iterables are not in the subset)")
    want = resolve(max if is_max else min, tuple(a.ty for a in args))
    acc = args[0]
    for v in args[1:]:
        ty = unify(acc.ty, v.ty)
        if ty is None or ty not in SCALARS:
            raise ex.err(node, f"numba cannot unify {unlit(acc.ty)} and {unlit(v.ty)}")
        a, b = ex.cast(acc, ty), ex.cast(v, ty)
        name = ex.fn.program.helper(("max_" if is_max else "min_") + {REAL: "r", INT: "i", UINT: "u", BOOL: "b"}[ty])
        acc = CExpr(f"{name}({a.text}, {b.text})", ty, POSTFIX, **merge(a, b))
    if want is None or unlit(want.return_type) != acc.ty:
        raise ex.err(node, f"numba types this call as {want}, the translator as {acc.ty}")
    return acc


def _len(ex: Any, node: ast.Call) -> CExpr:
    if len(node.args) != 1 or node.keywords:
        raise ex.err(node, "len() takes one argument")
    e = ex.expr(node.args[0])
    if e.kind == "const_array":
        return ex.constant(len(e.const))
    if e.kind in ("value", "row") and isinstance(e.ty, nt.NestedArray):
        return ex.constant(int(e.ty.shape[0]))
    raise ex.err(node, "len() is known in C only for record sub-arrays and constant tuples")


def power(ex: Any, left: CExpr, right: CExpr, sig: Any, node: ast.AST) -> CExpr:
    """``left ** right`` as numba computes it.

    A float to an integer power is numba's square-and-multiply (``int_power``): for a constant exponent of
    at most ``_INLINE_POW`` it is written out as the same products, otherwise it calls a C copy of the loop.
    A float exponent calls ``pow``. An integer to an integer power uses the C copy of the integer loop.
    """
    if sig is None or unlit(sig.return_type) not in (REAL, INT):
        raise ex.err(node, f"numba has no ** for {unlit(left.ty)} and {unlit(right.ty)}")
    res = unlit(sig.return_type)
    flags = merge(left, right)
    int_exp = isinstance(unlit(sig.args[1]), nt.Integer)
    if res == REAL and not int_exp:
        a, b = ex.cast(left, REAL), ex.cast(right, REAL)
        if isinstance(b.const, float) and b.const in _POW_REWRITES:
            return _pow_rewrite(ex, a, b.const, flags)
        return CExpr(f"{ex.ct.math('pow')}({a.text}, {b.text})", REAL, POSTFIX, **flags)
    if unlit(right.ty) not in (INT, BOOL) and not isinstance(right.const, int):
        raise ex.err(node, f"the exponent is {unlit(right.ty)}; integer exponents are int64")
    e = right.const
    base = ex.cast(left, res)
    # A name, literal, field or element (no call) may be repeated: it has the same value each time.
    simple = base.prec >= POSTFIX and "(" not in base.text
    if res == REAL and isinstance(e, int) and abs(e) <= _INLINE_POW and simple:
        if e == 0:
            return ex.constant(1.0).with_(**flags)
        # numba's unrolled loop: p squares itself, the result collects p at each set bit of |e|, from bit 0
        # (its initial 1.0 * p is exact, so it starts at the first p).
        prod, p, n = None, base.text, abs(e)
        while n:
            if n & 1:
                prod = p if prod is None else f"{prod} * {_par(p)}"
            n >>= 1
            if n:
                p = f"{_par(p)} * {_par(p)}"
        assert prod is not None  # e != 0: the loop took at least one factor
        text, prec = prod, (ATOM if prod == base.text else MUL)
        if e < 0:
            text, prec = f"{ex.ct.real_lit(1.0)} / {_par(text) if prec < ATOM else text}", MUL
        return CExpr(text, REAL, prec, **flags)
    exp = ex.cast(right, INT)
    helper = ex.fn.program.helper("powi_r" if res == REAL else "powi_i")
    return CExpr(f"{helper}({base.text}, {exp.text})", res, POSTFIX, **flags)


# LLVM (numba's back end) rewrites pow(x, c) for these constant exponents even without fast-math
# (SimplifyLibCalls: optimizePow, replacePowWithSqrt); the rewrites agree with pow except in the last bit or
# a NaN's sign, so the C must make them too.
_POW_REWRITES = (0.0, 1.0, 2.0, -1.0, 0.5)


def _pow_rewrite(ex: Any, a: CExpr, e: float, flags: dict[str, Any]) -> CExpr:
    ct = ex.ct
    if e == 0.0:
        return ex.constant(1.0).with_(**flags)
    if e == 1.0:
        return a
    if e == -1.0:
        return CExpr(f"{ct.real_lit(1.0)} / {paren(a, MUL + 1)}", REAL, MUL, **flags)
    name = ex.fn.program.helper("square_r" if e == 2.0 else "sqrtpow_r")
    return CExpr(f"{name}({a.text})", REAL, POSTFIX, **flags)


def _par(text: str) -> str:
    return f"({text})" if " " in text else text


def _user(ex: Any, node: ast.Call, obj: Any) -> CExpr:
    """A call of an njit function: translated (once per argument types) and called by its C name."""
    py, disp = py_function(obj)
    if disp is None:
        raise ex.err(node, f"calls {py.__name__}, a plain Python function; numba calls only njit functions")
    src = load(py)
    if any(isinstance(a, ast.Starred) for a in node.args):
        raise ex.err(node, "*args in a call is not in the subset")
    if len(node.args) > len(src.params):
        raise ex.err(node, f"passes {len(node.args)} arguments to {py.__name__}, which takes {len(src.params)}")
    given: dict[str, CExpr] = {}
    for p, a in zip(src.params, node.args, strict=False):
        given[p] = ex.expr(a)
    for kw in node.keywords:
        if kw.arg is None or kw.arg not in src.params or kw.arg in given:
            raise ex.err(node, f"keyword argument {kw.arg!r} does not fit {py.__name__}{tuple(src.params)}")
        given[kw.arg] = ex.expr(kw.value)
    args = []
    for p in src.params:
        if p in given:
            args.append(given[p])
        elif p in src.defaults and isinstance(src.defaults[p], (bool, int, float)):
            args.append(ex.constant(src.defaults[p]))
        else:
            raise ex.err(node, f"argument {p!r} of {py.__name__} is missing (defaults must be numbers)")
    for arg in args:
        if arg.kind != "value" or not (unlit(arg.ty) in SCALARS or is_array(arg.ty) or isinstance(arg.ty, nt.Record)):
            raise ex.err(node, f"passes {arg.ty or arg.kind}; arguments are numbers, arrays, sub-arrays or records")
        if isinstance(arg.ty, nt.NestedArray) and arg.ty.ndim != 1:
            raise ex.err(node, "passes a 2-D sub-array; pass the record instead")
    ex.pure(node, *args)
    argtypes = tuple(unlit(a.ty) if unlit(a.ty) in SCALARS else a.ty for a in args)
    tf = ex.fn.program.function(py, disp, argtypes)
    ex.fn.callees.append(tf)
    texts = tuple(("&" + paren(a, UNARY)) if isinstance(a.ty, nt.Record) and not a.ptr else a.text for a in args)
    flags = merge(*args)
    flags.update(mem=True, impure=flags["impure"] or not tf.pure)
    if tf.ret == NONE:
        return CExpr(f"{tf.c_name}({', '.join(texts)})", NONE, POSTFIX, kind="void", **flags)
    if isinstance(tf.ret, tuple):
        return CExpr("", None, kind="tuple", elems=tf.ret, call=(tf.c_name, texts), **flags)
    return CExpr(f"{tf.c_name}({', '.join(texts)})", tf.ret, POSTFIX, **flags)

