"""Expressions: Python AST to C text with numba's types and Python's evaluation order.

Every node becomes one C operation on operands in the same order (left to right, the parenthesisation of the
AST kept through C precedence), so that a C compiler without FMA contraction and without fast-math performs the
same IEEE operations as numba. Operand conversions are written out where numba converts.
"""

from __future__ import annotations

import ast
import operator
import types as pytypes
from collections.abc import Callable
from typing import Any

import numpy as np
from numba.core import types as nt
from numba.core.dispatcher import Dispatcher

from gripforce.codegen.translate import calls
from gripforce.codegen.translate.cexpr import (
    ADD,
    ATOM,
    BAND,
    BOR,
    BXOR,
    COND,
    EQ,
    LAND,
    LOR,
    MUL,
    POSTFIX,
    REL,
    SHIFT,
    UNARY,
    CExpr,
    merge,
    paren,
)
from gripforce.codegen.translate.frontend import MISSING
from gripforce.codegen.translate.types import (
    BINOPS,
    BOOL,
    CMPOPS,
    INT,
    INT64_MAX,
    INT64_MIN,
    NONE,
    REAL,
    SCALARS,
    UINT,
    UINT64_MAX,
    is_array,
    resolve,
    unify,
    unlit,
    wrap_int64,
)
from gripforce.layout import SINGLE_PRECISION

__all__ = ["Expressions"]

_C_BINOP_PREC = {"+": ADD, "-": ADD, "*": MUL, "/": MUL, "%": MUL, "<<": SHIFT, ">>": SHIFT, "&": BAND, "^": BXOR,
                 "|": BOR}
_FOLD = {"Add": operator.add, "Sub": operator.sub, "Mult": operator.mul, "FloorDiv": operator.floordiv,
         "Mod": operator.mod, "LShift": operator.lshift, "RShift": operator.rshift, "BitAnd": operator.and_,
         "BitOr": operator.or_, "BitXor": operator.xor}


class Pending(Exception):
    """A local variable is read before the type inference has seen its assignment (retried later)."""


class Expressions:
    """Translates the expressions of one function; ``fn`` is its :class:`FunctionTranslator`."""

    def __init__(self, fn: Any) -> None:
        self.fn = fn
        self.ct = fn.ct

    # ------------------------------------------------------------------------------------------ helpers
    def err(self, node: ast.AST, reason: str, construct: str | None = None) -> Exception:
        return self.fn.src.error(node, reason, construct)

    def expr(self, node: ast.AST, test: bool = False) -> CExpr:
        """Translate ``node``; ``test`` is true where only its truth value is used."""
        method = getattr(self, "_" + type(node).__name__, None)
        if method is None:
            raise self.err(node, f"{_describe(node)} is not in the subset")
        return method(node, test)

    def scalar(self, e: CExpr, node: ast.AST) -> CExpr:
        """``e``, which must be a number or a bool."""
        if e.kind == "value" and unlit(e.ty) in SCALARS:
            return e
        what = {"tuple": "a tuple", "void": "None (the call returns nothing)", "const_array": "a tuple or array",
                "callable": "a function", "module": "a module", "shape": "a shape"}.get(e.kind, str(e.ty))
        raise self.err(node, f"is {what} where a number is needed")

    def pure(self, node: ast.AST, *es: CExpr) -> None:
        """C leaves the order of evaluation of operands open, Python does not.

        A call that writes memory may therefore be an operand only if no other operand of the same operation
        reads memory or calls a function (the callee cannot change local variables).
        """
        if any(e.impure for e in es) and sum(e.mem for e in es) > 1:
            raise self.err(node, "calls a function that writes to its array or record arguments next to other "
                           "memory reads or calls, and C does not fix their order of evaluation; assign the "
                           "call's result to a variable first")

    def cast(self, e: CExpr, to: Any) -> CExpr:
        """``e`` converted to the scalar type ``to`` (a literal is rewritten, anything else gets a C cast)."""
        to, fr = unlit(to), unlit(e.ty)
        if to == fr:
            return e
        if e.const is not MISSING and isinstance(e.const, (bool, int, float)):
            return self.constant(e.const, to)
        return e.with_(text=f"({self.ct.scalar(to)}){paren(e, UNARY)}", ty=to, prec=UNARY, const=MISSING,
                       infix=None)

    def constant(self, v: Any, to: Any = None) -> CExpr:
        """A literal for the Python value ``v`` (converted to type ``to`` if given)."""
        to = unlit(to) if to is not None else None
        if isinstance(v, (bool, np.bool_)) and to in (None, BOOL):
            return CExpr("1" if v else "0", nt.literal(bool(v)), const=bool(v))
        if to == REAL or (to is None and isinstance(v, float)):
            return CExpr(self.ct.real_lit(float(v)), REAL, prec=ATOM if float(v) >= 0 else UNARY, const=float(v))
        v = int(v)
        if to == UINT:
            return CExpr(self.ct.uint_lit(v & UINT64_MAX), UINT, const=v & UINT64_MAX)
        if to == BOOL:
            return CExpr("1" if v else "0", BOOL, const=bool(v))
        if not INT64_MIN <= v <= INT64_MAX:
            raise OverflowError(v)
        return CExpr(self.ct.int_lit(v), nt.literal(v), prec=ATOM if v >= 0 else UNARY, const=v)

    # ------------------------------------------------------------------------------------- leaves
    def _Constant(self, node: ast.Constant, test: bool) -> CExpr:
        v = node.value
        if v is None:
            return CExpr("", NONE, kind="void")
        if isinstance(v, (bool, int, float)):
            try:
                return self.constant(v)
            except OverflowError:
                raise self.err(node, "is outside the int64 range") from None
        raise self.err(node, f"{type(v).__name__} constants are not in the subset")

    def _Name(self, node: ast.Name, test: bool) -> CExpr:
        e = self.fn.var(node.id, node)
        if e is not None:
            return e
        value = self.fn.src.lookup(node.id)
        if value is MISSING:
            raise self.err(node, f"name {node.id!r} is not defined")
        return self.value_of(value, node, node.id)

    def value_of(self, value: Any, node: ast.AST, hint: str) -> CExpr:
        """A module-level value: a constant, a constant tuple or array, a function or a module."""
        if value is SINGLE_PRECISION:  # false for numba, true in C generated in single precision
            return self.constant(bool(self.fn.program.ct.single))
        if isinstance(value, (bool, np.bool_)):
            return self.constant(bool(value))
        if isinstance(value, np.uint64):
            return self.constant(int(value), UINT)
        if isinstance(value, (int, np.int64)):
            try:
                return self.constant(int(value))
            except OverflowError:
                raise self.err(node, f"{hint} = {value} is outside the int64 range") from None
        if isinstance(value, (float, np.float64)):
            return self.constant(float(value))
        if isinstance(value, (tuple, np.ndarray)):
            return self.fn.program.const_array(value, hint, node, self.fn.src)
        if isinstance(value, pytypes.ModuleType):
            return CExpr("", None, kind="module", const=value)
        if callable(value) or isinstance(value, Dispatcher):
            return CExpr(hint, None, kind="callable", const=value)
        raise self.err(node, f"{hint} is a {type(value).__name__}, not a number, a tuple of numbers, a function "
                       "or a module")

    def _Attribute(self, node: ast.Attribute, test: bool) -> CExpr:
        base = self.expr(node.value)
        if base.kind == "module":
            value = getattr(base.const, node.attr, MISSING)
            if value is MISSING:
                raise self.err(node, f"module {base.const.__name__} has no attribute {node.attr!r}")
            return self.value_of(value, node, node.attr)
        if base.kind == "value" and isinstance(base.ty, nt.Record):
            return self.field(base, node.attr, node)
        if base.kind in ("value", "row") and is_array(base.ty) and node.attr == "shape":
            if isinstance(base.ty, nt.NestedArray):
                return CExpr("", None, kind="shape", const=tuple(int(d) for d in base.ty.shape))
            raise self.err(node, "the length of an array parameter is not known in C; pass it as an argument or "
                           "use a record's fixed-shape sub-array")
        raise self.err(node, f"attribute {node.attr!r} of {base.ty or base.kind} is not in the subset")

    def field(self, base: CExpr, attr: str, node: ast.AST) -> CExpr:
        st = self.fn.program.structs.struct(base.ty, "")
        f = st.fields.get(attr)
        if f is None:
            raise self.err(node, f"the record has no field {attr!r} (fields: {', '.join(st.fields)})")
        text = f"{paren(base, POSTFIX)}{'->' if base.ptr else '.'}{f.c}"
        ty = f.ntype if f.dims or f.record else unlit(f.ntype)
        return base.with_(text=text, ty=ty, prec=POSTFIX, mem=True, ptr=False, infix=None, const=MISSING)

    def _Subscript(self, node: ast.Subscript, test: bool) -> CExpr:
        base = self.expr(node.value)
        idx_nodes = node.slice.elts if isinstance(node.slice, ast.Tuple) else [node.slice]
        if any(isinstance(i, ast.Slice) for i in idx_nodes):
            raise self.err(node, "slices are not in the subset (they create arrays); index element by element")
        idx = [self.scalar(self.expr(i), i) for i in idx_nodes]
        self.pure(node, *idx)
        for i, n in zip(idx, idx_nodes, strict=True):
            if unlit(i.ty) not in (INT, UINT):
                raise self.err(n, f"an index must be an integer, not {unlit(i.ty)}")
        if base.kind == "shape":
            if len(idx) != 1 or idx[0].const is MISSING or not -len(base.const) <= idx[0].const < len(base.const):
                raise self.err(node, "a shape is indexed by a constant within its length")
            return self.constant(base.const[idx[0].const])
        if base.kind == "const_array":
            shape = (len(base.const),)
        elif base.kind in ("value", "row") and is_array(base.ty):
            shape = tuple(base.ty.shape) if isinstance(base.ty, nt.NestedArray) else (None,) * base.ty.ndim
        else:
            raise self.err(node, f"{base.ty or base.kind} cannot be indexed")
        if len(idx) > len(shape):
            raise self.err(node, f"has {len(idx)} indices for {len(shape)} dimension(s)")
        text = paren(base, POSTFIX)
        for i, n, dim in zip(idx, idx_nodes, shape, strict=False):
            if i.const is not MISSING:
                k = int(i.const)
                if dim is None and k < 0:
                    raise self.err(n, "a negative index counts from the end of the array, whose length C does not "
                                   "know")
                if dim is not None:
                    if not -dim <= k < dim:
                        raise self.err(n, f"index {k} is out of range for length {dim}")
                    k = k + dim if k < 0 else k
                text += f"[{self.ct.int_lit(k)}]"
            else:
                text += f"[{i.text}]"
        flags = merge(base, *idx)
        flags["mem"] = True
        if len(idx) < len(shape):
            rest = shape[len(idx):]
            if base.kind not in ("value", "row") or not isinstance(base.ty, nt.NestedArray):
                raise self.err(node, "indexes fewer dimensions than the array has")
            return CExpr(text, nt.NestedArray(base.ty.dtype, rest), POSTFIX, kind="row", **flags)
        if base.kind == "const_array":
            return CExpr(text, base.ty, POSTFIX, **flags)
        return CExpr(text, unlit(base.ty.dtype), POSTFIX, **flags)

    # --------------------------------------------------------------------------------- operators
    def _BinOp(self, node: ast.BinOp, test: bool) -> CExpr:
        left = self.scalar(self.expr(node.left), node.left)
        right = self.scalar(self.expr(node.right), node.right)
        self.pure(node, left, right)
        return self.binop(left, type(node.op).__name__, right, node)

    def binop(self, left: CExpr, opname: str, right: CExpr, node: ast.AST) -> CExpr:
        """``left op right`` in numba's result type, written as C on the same operands."""
        pyop, sym = BINOPS[opname]
        sig = resolve(pyop, (left.ty, right.ty))
        if sig is None:
            raise self.err(node, f"numba has no `{sym}` for {unlit(left.ty)} and {unlit(right.ty)}")
        res = unlit(sig.return_type)
        if res not in SCALARS:
            raise self.err(node, f"`{sym}` gives {res} here, which is not in the subset")
        flags = merge(left, right)
        if opname in ("Div", "FloorDiv", "Mod") and right.const is not MISSING and right.const == 0:
            raise self.err(node, "divides by the constant zero (numba raises ZeroDivisionError)")
        if opname == "Pow":
            return calls.power(self, left, right, sig, node)
        if (res in (INT, UINT, BOOL) and isinstance(left.const, int) and isinstance(right.const, int)
                and opname in _FOLD):
            return self._fold(left.const, opname, right.const, res, node)
        if opname in ("FloorDiv", "Mod"):
            name = ("floordiv_" if opname == "FloorDiv" else "mod_") + {REAL: "r", INT: "i", UINT: "u"}[res]
            a, b = self.cast(left, res), self.cast(right, res)
            return CExpr(f"{self.fn.program.helper(name)}({a.text}, {b.text})", res, POSTFIX, **flags)
        cop = "/" if opname == "Div" else sym
        if res == INT and (opname == "LShift" or (UINT in (unlit(left.ty), unlit(right.ty))
                                                   and opname in ("Add", "Sub", "Mult", "BitAnd", "BitOr", "BitXor"))):
            # numba wraps around; C's signed overflow (and left shift of a negative) is undefined, its unsigned
            # arithmetic wraps: compute in uint64, convert back (gcc converts modulo 2^64).
            a = self.cast(left, UINT)
            b = right if opname == "LShift" else self.cast(right, UINT)
            inner = self.binop(a.with_(ty=UINT), opname, b.with_(ty=UINT) if opname != "LShift" else b, node)
            return CExpr(f"(int64_t)({inner.text})", INT, UNARY, **flags)
        if opname in ("LShift", "RShift"):
            a, b = self.cast(left, res), right  # C's shift has the (promoted) type of its left operand
            if a.const is not MISSING:  # a literal on the left would shift as a 32-bit int
                a = a.with_(text=f"({self.ct.scalar(res)}){a.text}", prec=UNARY, const=MISSING)
            if isinstance(b.const, int) and not 0 <= b.const < 64:
                raise self.err(node, f"shift count {b.const} is outside 0..63")
        else:
            a, b = self.cast(left, res), self.cast(right, res)
        prec = _C_BINOP_PREC[cop]
        if cop in ("<<", ">>", "&", "|", "^"):  # gcc -Wparentheses wants any compound operand parenthesised
            lt, rt = paren(a, UNARY), paren(b, UNARY)
        else:
            lt, rt = paren(a, prec), paren(b, prec + 1)
        return CExpr(f"{lt} {cop} {rt}", res, prec, infix=(cop, a, b), **flags)

    def _fold(self, x: int, opname: str, y: int, res: Any, node: ast.AST) -> CExpr:
        """Integer arithmetic on constants, wrapped as numba's int64/uint64 arithmetic wraps."""
        if opname in ("LShift", "RShift") and not 0 <= y < 64:
            raise self.err(node, f"shift count {y} is outside 0..63")
        if res == UINT:
            return self.constant(_FOLD[opname](x & UINT64_MAX, y & UINT64_MAX), UINT)
        v = _FOLD[opname](x, y)
        return self.constant(bool(v)) if res == BOOL else self.constant(wrap_int64(v))

    def _UnaryOp(self, node: ast.UnaryOp, test: bool) -> CExpr:
        e = self.scalar(self.expr(node.operand, test=isinstance(node.op, ast.Not)), node.operand)
        if isinstance(node.op, ast.Not):  # one operand: a writing call may stand here
            return e.with_(text=f"!{paren(e, UNARY)}", ty=BOOL, prec=UNARY, const=MISSING, infix=None)
        ops: dict[type[ast.unaryop], Callable[[Any], Any]] = {ast.USub: operator.neg, ast.UAdd: operator.pos,
                                                             ast.Invert: operator.invert}
        pyop = ops[type(node.op)]
        sig = resolve(pyop, (e.ty,))
        if sig is None or unlit(sig.return_type) not in SCALARS:
            raise self.err(node, f"numba has no such unary operator for {unlit(e.ty)}")
        self.pure(node, e)
        res = unlit(sig.return_type)
        if isinstance(node.op, ast.Invert) and res == BOOL:  # numba (numpy semantics): ~True is False
            return e.with_(text=f"!{paren(e, UNARY)}", ty=BOOL, prec=UNARY, const=MISSING, infix=None)
        c = e.const
        if c is not MISSING and isinstance(c, (bool, int, float)):
            if res == REAL:
                return self.constant(pyop(float(c)))  # negation is exact
            v = pyop(int(c))
            return self.constant(v & UINT64_MAX, UINT) if res == UINT else self.constant(wrap_int64(v))
        a = self.cast(e, res)
        sym = {ast.USub: "-", ast.UAdd: "", ast.Invert: "~"}[type(node.op)]
        if not sym:
            return a
        inner = paren(a, UNARY)
        if inner.startswith("-"):  # never write "--x"
            inner = f"({inner})"
        return a.with_(text=f"{sym}{inner}", prec=UNARY, const=MISSING, infix=None)

    def _BoolOp(self, node: ast.BoolOp, test: bool) -> CExpr:
        vals = [self.scalar(self.expr(v, test=test), v) for v in node.values]
        if not test and any(unlit(v.ty) != BOOL for v in vals):
            raise self.err(node, "`and`/`or` of non-bool values used as a value: Python returns one of the "
                           "operands, C a truth value; compare explicitly (x != 0) or use a conditional expression")
        land = isinstance(node.op, ast.And)
        # && and || are sequence points: each operand may hold a call that writes memory.
        text = (" && " if land else " || ").join(paren(v, LAND if land else LAND + 1) for v in vals)
        return CExpr(text, BOOL, LAND if land else LOR, **merge(*vals))

    def _Compare(self, node: ast.Compare, test: bool) -> CExpr:
        for op in node.ops:
            name = type(op).__name__
            if name not in CMPOPS:
                raise self.err(node, f"comparison `{_OPNAMES.get(name, name)}` is not in the subset")
        operands = [self.scalar(self.expr(n), n) for n in [node.left, *node.comparators]]
        parts = []
        for i, op in enumerate(node.ops):
            pyop, sym = CMPOPS[type(op).__name__]
            a, b = operands[i], operands[i + 1]
            sig = resolve(pyop, (a.ty, b.ty))
            if sig is None:
                raise self.err(node, f"numba cannot compare {unlit(a.ty)} and {unlit(b.ty)}")
            ca, cb = self.cast(a, sig.args[0]), self.cast(b, sig.args[1])
            prec = REL if sym in ("<", "<=", ">", ">=") else EQ
            parts.append(CExpr(f"{paren(ca, SHIFT)} {sym} {paren(cb, SHIFT)}", BOOL, prec, **merge(ca, cb)))
        self.pure(node, *operands)
        if len(parts) == 1:
            return parts[0]
        # a < b < c: b is evaluated twice in C, which is the same value (it is pure).
        return CExpr(" && ".join(paren(p, EQ) for p in parts), BOOL, LAND, **merge(*parts))

    def _IfExp(self, node: ast.IfExp, test: bool) -> CExpr:
        t = self.scalar(self.expr(node.test, test=True), node.test)
        a = self.scalar(self.expr(node.body, test=test), node.body)
        b = self.scalar(self.expr(node.orelse, test=test), node.orelse)
        ty = unify(a.ty, b.ty)
        if ty is None or ty not in SCALARS:
            raise self.err(node, f"numba cannot unify {unlit(a.ty)} and {unlit(b.ty)}")
        a, b = self.cast(a, ty), self.cast(b, ty)
        # ?: is a sequence point after the test, and evaluates one branch only.
        return CExpr(f"{paren(t, LOR)} ? {paren(a, LOR)} : {paren(b, COND)}", ty, COND, **merge(t, a, b))

    def _Call(self, node: ast.Call, test: bool) -> CExpr:
        return calls.call(self, node)


_OPNAMES = {"Is": "is", "IsNot": "is not", "In": "in", "NotIn": "not in"}
_NODE_NAMES = {
    "List": "a list", "Dict": "a dict", "Set": "a set", "Tuple": "a tuple value", "ListComp": "a list comprehension",
    "SetComp": "a set comprehension", "DictComp": "a dict comprehension", "GeneratorExp": "a generator expression",
    "Lambda": "a lambda", "NamedExpr": "an assignment expression (:=)", "JoinedStr": "an f-string",
    "Starred": "a starred expression", "Await": "await", "Yield": "yield", "YieldFrom": "yield from",
    "Slice": "a slice", "FormattedValue": "an f-string",
}


def _describe(node: ast.AST) -> str:
    name = type(node).__name__
    return _NODE_NAMES.get(name, f"a {name} expression")

