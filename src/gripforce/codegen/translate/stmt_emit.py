"""Statement emission: each Python statement as C statements with Python's order of evaluation.

Mixed into :class:`gripforce.codegen.translate.statements.FunctionTranslator`, whose names, types and
expression translator it uses.
"""

from __future__ import annotations

import ast
import builtins
import inspect
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from numba.core.dispatcher import Dispatcher

from gripforce.codegen.translate.cexpr import CExpr
from gripforce.codegen.translate.frontend import MISSING
from gripforce.codegen.translate.scope import NEVER, assigned_names
from gripforce.codegen.translate.types import INT, NONE, SCALARS, unlit

__all__ = ["StatementEmitter"]

_COMPOUND = {"+", "-", "*", "/", "%", "<<", ">>", "&", "|", "^"}
class StatementEmitter:
    """Statement translation (see the module docstring)."""

    # What FunctionTranslator, into which this class is mixed, provides (declared here for the type checker).
    ex: Any
    ct: Any
    src: Any
    scope: Any
    params: dict[str, Any]
    types: dict[str, Any]
    cnames: dict[str, str]
    reads: set[str]
    ret: Any
    outs: list[str]

    if TYPE_CHECKING:
        def err(self, node: ast.AST | None, reason: str, construct: str | None = None) -> Exception: ...
        def var(self, name: str, node: ast.AST) -> CExpr | None: ...
        def temp(self, ctype: str, base: str) -> str: ...
        def tuple_types(self, tgt: ast.Tuple | ast.List, value: ast.AST) -> list[Any]: ...
        def single_value(self, value: ast.AST) -> CExpr: ...

    def block(self, stmts: list[ast.stmt], ind: int) -> list[str]:
        out: list[str] = []
        for s in stmts:
            name = type(s).__name__
            method = getattr(self, "_s_" + name, None)
            if method is None:
                what = NEVER.get(name, f"a {name} statement")
                raise self.err(s, f"{what} is not in the subset", self.src.excerpt(s).split(":")[0])
            out += method(s, ind, "    " * ind)
        return out

    # ------------------------------------------------------------------------------ assignment
    def _s_Assign(self, s: ast.Assign, ind: int, pad: str) -> list[str]:
        if len(s.targets) > 1:  # a = b = v: v once, then the targets from left to right
            v = self.single_value(s.value)
            t = self.temp(self.ct.scalar(v.ty), "tmp")
            lines = [f"{pad}{t} = {v.text};"]
            for tgt in s.targets:
                lines += self._store(tgt, CExpr(t, unlit(v.ty)), s, pad)
            return lines
        tgt = s.targets[0]
        if isinstance(tgt, (ast.Tuple, ast.List)):
            return self._assign_tuple(tgt, s.value, s, pad)
        return self._store(tgt, self.single_value(s.value), s, pad)

    def _s_AnnAssign(self, s: ast.AnnAssign, ind: int, pad: str) -> list[str]:
        if s.value is None:
            raise self.err(s, "an annotation without a value is not in the subset")
        return self._store(s.target, self.single_value(s.value), s, pad)

    def lvalue(self, tgt: ast.AST) -> tuple[CExpr, bool]:
        """An assignable element or field, and whether its index expressions read memory."""
        if isinstance(tgt, ast.Subscript) and self.ex.expr(tgt.value).kind == "const_array":
            raise self.err(tgt, "assigns to a module-level constant")
        e = self.ex.expr(tgt)
        if e.kind != "value" or unlit(e.ty) not in SCALARS:
            raise self.err(tgt, "assigns to a whole sub-array or record; assign element by element")
        self.writes = True
        index_mem = False
        if isinstance(tgt, ast.Subscript):
            idx = tgt.slice.elts if isinstance(tgt.slice, ast.Tuple) else [tgt.slice]
            index_mem = any(self.ex.expr(i).mem for i in idx)
        return e, index_mem

    def _store(self, tgt: ast.AST, v: CExpr, node: ast.AST, pad: str) -> list[str]:
        if isinstance(tgt, ast.Name):
            ty = self.params.get(tgt.id, self.types.get(tgt.id))
            return [f"{pad}{self.cnames[tgt.id]} = {self.ex.cast(v, ty).text};"]
        if isinstance(tgt, (ast.Subscript, ast.Attribute)):
            lv, index_mem = self.lvalue(tgt)
            val = self.ex.cast(v, lv.ty)
            if v.impure and index_mem:  # Python calls first, then evaluates the target's index
                t = self.temp(self.ct.scalar(val.ty), "tmp")
                return [f"{pad}{t} = {val.text};", f"{pad}{lv.text} = {t};"]
            return [f"{pad}{lv.text} = {val.text};"]
        raise self.err(tgt, "this assignment target is not in the subset (names, elements and record fields)")

    def _assign_tuple(self, tgt: ast.Tuple | ast.List, value: ast.AST, node: ast.AST, pad: str) -> list[str]:
        elts = tgt.elts
        self.tuple_types(tgt, value)  # checks the shape
        if isinstance(value, (ast.Tuple, ast.List)):
            vals = [self.ex.scalar(self.ex.expr(e), e) for e in value.elts]
            # Python evaluates every value before it assigns any target; in order is the same unless a later
            # value reads an earlier target (a, b = b, a) or a target is an element.
            names = [t.id for t in elts if isinstance(t, ast.Name)]
            direct = len(names) == len(elts) and not any(
                names[i] in vals[j].names for i in range(len(names)) for j in range(i + 1, len(vals)))
            if direct:
                return [line for t, v in zip(elts, vals, strict=True) for line in self._store(t, v, node, pad)]
            lines, temps = [], []
            for v in vals:
                tmp = self.temp(self.ct.scalar(v.ty), "tmp")
                lines.append(f"{pad}{tmp} = {v.text};")
                temps.append(CExpr(tmp, unlit(v.ty)))
            for t, tv in zip(elts, temps, strict=True):
                lines += self._store(t, tv, node, pad)
            return lines
        return self._call_tuple(self.ex.expr(value), elts, node, pad)[0]

    def _call_tuple(self, v: CExpr, elts: Sequence[ast.AST] | None, node: ast.AST, pad: str
                    ) -> tuple[list[str], list[str]]:
        """``a, b = f(...)``: the results come back through pointers to the targets (or to temporaries).

        Returns the lines and the variables that receive the results.
        """
        outs, after = [], []
        for i, ty in enumerate(v.elems):
            t = elts[i] if elts is not None else None
            if isinstance(t, ast.Name) and self.params.get(t.id, self.types.get(t.id)) == ty:
                outs.append("&" + self.cnames[t.id])
            else:
                tn = self.temp(self.ct.scalar(ty), "tmp")
                outs.append("&" + tn)
                if t is not None:
                    after += self._store(t, CExpr(tn, ty), node, pad)
        assert v.call is not None  # a tuple-valued expression is a call, which records its C name and arguments
        name, args = v.call
        return [f"{pad}{name}({', '.join([*args, *outs])});", *after], [o[1:] for o in outs]

    def _s_AugAssign(self, s: ast.AugAssign, ind: int, pad: str) -> list[str]:
        tgt = s.target
        if isinstance(tgt, ast.Name):
            cur = self.var(tgt.id, tgt)
            assert cur is not None  # an augmented target is assigned in the function, hence local
            ty = self.params.get(tgt.id, self.types.get(tgt.id))
        elif isinstance(tgt, (ast.Subscript, ast.Attribute)):
            cur, _ = self.lvalue(tgt)
            ty = cur.ty
        else:
            raise self.err(tgt, "this assignment target is not in the subset")
        v = self.ex.scalar(self.ex.expr(s.value), s.value)
        self.ex.pure(s, cur, v)  # Python reads the target before it evaluates the value
        r = self.ex.binop(cur, type(s.op).__name__, v, s)
        if isinstance(tgt, ast.Name) and unlit(r.ty) != ty:
            raise self.err(s, f"makes {tgt.id!r} a {unlit(r.ty)}, which holds {ty} elsewhere: C gives each variable "
                           "one type")
        if r.infix and r.infix[1].text == cur.text and r.infix[0] in _COMPOUND and unlit(r.ty) == unlit(ty):
            return [f"{pad}{cur.text} {r.infix[0]}= {r.infix[2].text};"]
        return [f"{pad}{cur.text} = {self.ex.cast(r, ty).text};"]

    # ---------------------------------------------------------------------------- control flow
    def _s_If(self, s: ast.If, ind: int, pad: str) -> list[str]:
        lines = [f"{pad}if ({self._test(s.test)}) {{", *self.block(s.body, ind + 1)]
        orelse = s.orelse
        while len(orelse) == 1 and isinstance(orelse[0], ast.If):
            lines += [f"{pad}}} else if ({self._test(orelse[0].test)}) {{", *self.block(orelse[0].body, ind + 1)]
            orelse = orelse[0].orelse
        if orelse:
            lines += [f"{pad}}} else {{", *self.block(orelse, ind + 1)]
        return [*lines, f"{pad}}}"]

    def _test(self, node: ast.AST) -> str:
        return self.ex.scalar(self.ex.expr(node, test=True), node).text

    def _s_While(self, s: ast.While, ind: int, pad: str) -> list[str]:
        if s.orelse:
            raise self.err(s, "while ... else is not in the subset", "while ... else")
        return [f"{pad}while ({self._test(s.test)}) {{", *self.block(s.body, ind + 1), f"{pad}}}"]

    def _s_For(self, s: ast.For, ind: int, pad: str) -> list[str]:
        if s.orelse:
            raise self.err(s, "for ... else is not in the subset", "for ... else")
        it = s.iter
        is_range = (isinstance(it, ast.Call) and self.ex.expr(it.func).kind == "callable"
                    and self.ex.expr(it.func).const is builtins.range)
        if (not isinstance(it, ast.Call) or not is_range or it.keywords or not 1 <= len(it.args) <= 3
                or not isinstance(s.target, ast.Name)):
            raise self.err(s, "only `for name in range(start, stop[, step])` loops are in the subset",
                           f"for {self.src.excerpt(s.target)} in {self.src.excerpt(it)}")
        args = [self.ex.scalar(self.ex.expr(a), a) for a in it.args]
        for a, n in zip(args, it.args, strict=True):
            if unlit(a.ty) != INT or a.impure:
                raise self.err(n, "range() arguments are int64 expressions without writing calls")
        start, stop = (self.ex.constant(0), args[0]) if len(args) == 1 else (args[0], args[1])
        step = args[2].const if len(args) == 3 else 1
        if not isinstance(step, int) or step == 0:
            raise self.err(it, "the step of range() must be a non-zero integer constant")
        lines = []
        # Python evaluates stop once; C re-evaluates it at every test.
        if stop.const is MISSING and (stop.mem or stop.names & assigned_names(s.body)):
            hoisted = self.temp("int64_t", "stop")
            lines.append(f"{pad}{hoisted} = {stop.text};")
            stop = CExpr(hoisted, INT)
        var = self.cnames[s.target.id]
        if self.scope.plain_loop(s.target.id):
            counter = var
            self.reads.add(s.target.id)  # read by the loop test
        else:
            counter = self.temp("int64_t", s.target.id + "_k")
        incr = (f"{counter}++" if step == 1 else f"{counter}--" if step == -1 else
                f"{counter} += {step}" if step > 0 else f"{counter} -= {-step}")
        lines.append(f"{pad}for ({counter} = {start.text}; {counter} {'<' if step > 0 else '>'} {stop.text}; "
                     f"{incr}) {{")
        if counter != var:  # Python assigns the variable from the range; the body cannot disturb the loop
            lines.append(f"{pad}    {var} = {counter};")
        return [*lines, *self.block(s.body, ind + 1), f"{pad}}}"]

    def _s_Break(self, s: ast.stmt, ind: int, pad: str) -> list[str]:
        return [f"{pad}break;"]

    def _s_Continue(self, s: ast.stmt, ind: int, pad: str) -> list[str]:
        return [f"{pad}continue;"]

    def _s_Pass(self, s: ast.stmt, ind: int, pad: str) -> list[str]:
        return []

    # ------------------------------------------------------------------------------ return, calls
    def _s_Return(self, s: ast.Return, ind: int, pad: str) -> list[str]:
        v = s.value
        if self.ret == NONE:
            if v is None or (isinstance(v, ast.Constant) and v.value is None):
                return [f"{pad}return;"]
            e = self.ex.expr(v)  # return f(...) of a function returning None
            return [f"{pad}{e.text};", f"{pad}return;"]
        if v is None:  # numba would type the function Optional, which C cannot return
            raise self.err(s, "a bare return in a function that returns a value elsewhere", "return")
        if isinstance(self.ret, tuple):
            if isinstance(v, (ast.Tuple, ast.List)):
                # The out pointers point to the caller's locals, which no expression here can read.
                lines = [f"{pad}*{out} = {self.ex.cast(self.ex.scalar(self.ex.expr(e), e), t).text};"
                         for out, e, t in zip(self.outs, v.elts, self.ret, strict=True)]
                return [*lines, f"{pad}return;"]
            e = self.ex.expr(v)
            if tuple(e.elems) == tuple(self.ret):
                assert e.call is not None  # as in _call_tuple
                name, args = e.call
                return [f"{pad}{name}({', '.join([*args, *self.outs])});", f"{pad}return;"]
            lines, temps = self._call_tuple(e, None, s, pad)
            lines += [f"{pad}*{out} = {self.ex.cast(CExpr(t, ty), rt).text};"
                      for out, t, ty, rt in zip(self.outs, temps, e.elems, self.ret, strict=True)]
            return [*lines, f"{pad}return;"]
        return [f"{pad}return {self.ex.cast(self.single_value(v), self.ret).text};"]

    def _s_Expr(self, s: ast.Expr, ind: int, pad: str) -> list[str]:
        v = s.value
        if isinstance(v, ast.Constant) and isinstance(v.value, str):
            return []  # a docstring
        if not isinstance(v, ast.Call):
            raise self.err(s, "an expression statement without effect is not in the subset")
        f = self.ex.expr(v.func)
        if f.kind != "callable" or not (isinstance(f.const, Dispatcher) or inspect.isfunction(f.const)):
            raise self.err(s, "a call of a math or builtin function as a statement has no effect")
        e = self.ex.expr(v)
        if e.kind == "tuple":
            return self._call_tuple(e, None, s, pad)[0]
        return [f"{pad}{e.text};"]
