"""Statements and functions: one Python function (for one set of argument types) as one C function.

Local variables get one type each, inferred from their assignments (all of which must agree), and are
declared at the top of the C function, initialised to zero so that no compiler sees an uninitialised read.
"""

from __future__ import annotations

import ast
import inspect
from dataclasses import dataclass, field
from typing import Any

from numba.core import types as nt

from gripforce.codegen.translate.cexpr import CExpr
from gripforce.codegen.translate.expressions import Expressions, Pending
from gripforce.codegen.translate.names import c_identifier
from gripforce.codegen.translate.scope import NEVER, first_never, scan
from gripforce.codegen.translate.stmt_emit import StatementEmitter
from gripforce.codegen.translate.types import ARRAY_DTYPES, BOOL, INT, NONE, SCALARS, is_array, unify, unlit

__all__ = ["FunctionTranslator", "TranslatedFunction"]


@dataclass
class TranslatedFunction:
    """One C function; ``ret`` is ``none``, a scalar numba type or a tuple of them (out-pointer results)."""

    name: str  # module.qualname
    c_name: str
    argtypes: tuple[Any, ...]
    ret: Any
    pure: bool  # writes no memory (not counting its own out-pointer results)
    params: list[str] = field(default_factory=list)  # C parameter declarations
    lines: list[str] = field(default_factory=list)  # body, declarations included
    doc: str = ""
    origin: str = ""
    export: bool = False

    def prototype(self, ct: Any) -> str:
        ret = "void" if self.ret == NONE or isinstance(self.ret, tuple) else ct.scalar(self.ret)
        return f"{'' if self.export else 'static '}{ret} {self.c_name}({', '.join(self.params) or 'void'})"

    def definition(self, ct: Any) -> str:
        head = "".join(f"/* {line} */\n" for line in (self.doc, self.origin) if line)
        return head + self.prototype(ct) + "\n{\n" + "\n".join(self.lines) + "\n}"


class FunctionTranslator(StatementEmitter):
    """Translates ``src`` for ``argtypes`` (see :meth:`run`)."""

    def __init__(self, program: Any, src: Any, argtypes: tuple[Any, ...], c_name: str) -> None:
        self.program = program
        self.src = src
        self.ct = program.ct
        self.argtypes = argtypes
        self.c_name = c_name
        self.params: dict[str, Any] = {}
        self.types: dict[str, Any] = {}
        self.cnames: dict[str, str] = {}
        self.reads: set[str] = set()
        self.temps: list[tuple[str, str]] = []
        self.callees: list[Any] = []
        self.writes = False
        self.inferring = False
        self.changed = False
        self.ret: Any = NONE
        self.outs: list[str] = []
        self.literals: dict[str, set[Any]] = {}
        self.ex = Expressions(self)

    # -------------------------------------------------------------------------------- names
    def err(self, node: ast.AST | None, reason: str, construct: str | None = None) -> Exception:
        return self.src.error(node, reason, construct)

    def var(self, name: str, node: ast.AST) -> CExpr | None:
        """A parameter or local variable as an expression; None if ``name`` is not local."""
        if name in self.params:
            t = self.params[name]
        elif name in self.scope_names:
            t = self.types.get(name)
            if t is None:
                if self.inferring:
                    raise Pending(name)
                raise self.err(node, f"variable {name!r} is read before it is assigned")
        else:
            return None
        self.reads.add(name)
        c = self.cnames[name]
        if t in SCALARS:
            return CExpr(c, t, names=frozenset((name,)))
        return CExpr(c, t)

    def temp(self, ctype: str, base: str) -> str:
        """A new local of C type ``ctype`` for the translation's own use (declared at the top)."""
        taken = set(self.cnames.values()) | {n for n, _ in self.temps} | set(self.outs)
        name = c_identifier(base, taken) or base
        while name.startswith(self.ct.prefix) or name in taken:
            name += "_"
        self.temps.append((name, ctype))
        return name

    def _cname(self, name: str, node: ast.AST, taken: set[str]) -> str:
        c = c_identifier(name, taken)
        if c is None:
            raise self.err(node, f"name {name!r} is not an ASCII identifier")
        while c.startswith(self.ct.prefix):  # the prefix is for the translation's global names
            c = "v_" + c
            c = c_identifier(c, taken) or c
        taken.add(c)
        return c

    # ------------------------------------------------------------------------------ parameters
    def _bind_params(self) -> None:
        node = self.src.node
        if len(self.argtypes) != len(self.src.params):
            raise self.err(node, f"has {len(self.src.params)} parameters, the signature {len(self.argtypes)}",
                           f"def {node.name}(...)")
        taken: set[str] = set()
        for name, t in zip(self.src.params, self.argtypes, strict=True):
            t = unlit(t) if unlit(t) in SCALARS else t
            c = self._cname(name, node, taken)
            self.cnames[name] = c
            if t in SCALARS:
                self.param_decls.append(f"{self.ct.scalar(t)} {c}")
            elif isinstance(t, nt.Record):
                st = self.program.structs.struct(t, f"{self.c_name}_{name}")
                self.param_decls.append(f"{st.c_name} *{c}")
            elif is_array(t) and t.ndim == 1 and t.layout == "C" and unlit(t.dtype) in (*ARRAY_DTYPES, BOOL):
                self.param_decls.append(f"{self.ct.element(t.dtype)} *{c}")
            else:
                raise self.err(node, f"parameter {name!r} has type {t}; parameters are float64, int64, uint64, "
                               "bool, 1-D C-contiguous arrays of them, 1-D record sub-arrays, or records",
                               f"def {node.name}(...)")
            self.params[name] = t
        for name in self.scope_names:
            if name in self.params and self.params[name] not in SCALARS:
                raise self.err(node, f"rebinds the array or record parameter {name!r}", f"def {node.name}(...)")
        for name in self.scope_names:
            if name not in self.params:
                self.cnames[name] = self._cname(name, node, taken)

    # ------------------------------------------------------------------------------- inference
    def bind(self, name: str, t: Any, node: ast.AST, const: Any = None) -> None:
        """Record that ``name`` is assigned a value of type ``t`` (the constant ``const``, if it is one)."""
        # numba types a variable assigned nothing but one integer or bool literal as that literal: it has that
        # value even where it was never assigned (elsewhere an unassigned variable reads as zero).
        lit = const if isinstance(const, (bool, int)) else None
        self.literals.setdefault(name, set()).add(lit)
        t = unlit(t)
        if t not in SCALARS:
            raise self.err(node, f"assigns {t} to the variable {name!r}; arrays and records are only parameters")
        old = self.params.get(name, self.types.get(name))
        if old is None:
            self.types[name] = t
            self.changed = True
        elif old != t:
            raise self.err(node, f"assigns {t} to {name!r}, which holds {old} elsewhere: C gives each variable one "
                           "type (numba may keep both), so use another name or make the types agree (0.0, not 0)")

    def _infer(self, stmts: list[ast.stmt]) -> None:
        for s in stmts:
            try:
                if isinstance(s, (ast.Assign, ast.AnnAssign)) and s.value is not None:
                    for tgt in (s.targets if isinstance(s, ast.Assign) else [s.target]):
                        if isinstance(tgt, (ast.Tuple, ast.List)):
                            consts = [self.ex.expr(e).const for e in s.value.elts] if isinstance(
                                s.value, (ast.Tuple, ast.List)) else [None] * len(tgt.elts)
                            for t, ty, c in zip(tgt.elts, self.tuple_types(tgt, s.value), consts, strict=True):
                                if isinstance(t, ast.Name):
                                    self.bind(t.id, ty, s, c)
                        elif isinstance(tgt, ast.Name):
                            v = self.single_value(s.value)
                            self.bind(tgt.id, v.ty, s, v.const)
                elif isinstance(s, ast.AugAssign) and isinstance(s.target, ast.Name):
                    self.literals.setdefault(s.target.id, set()).add(None)
                    cur = self.var(s.target.id, s.target)
                    v = self.ex.scalar(self.ex.expr(s.value), s.value)
                    self.bind(s.target.id, self.ex.binop(cur, type(s.op).__name__, v, s).ty, s)
            except Pending:
                continue
            if isinstance(s, ast.For):
                if isinstance(s.target, ast.Name):
                    self.bind(s.target.id, INT, s, None)
                self._infer(s.body)
            elif isinstance(s, (ast.If, ast.While)):
                self._infer(s.body)
                self._infer(s.orelse)

    def tuple_types(self, tgt: ast.Tuple | ast.List, value: ast.AST) -> list[Any]:
        """Element types of the value of a tuple assignment (a tuple display or a tuple-returning call)."""
        if any(isinstance(t, (ast.Starred, ast.Tuple, ast.List)) for t in tgt.elts):
            raise self.err(tgt, "starred and nested tuple targets are not in the subset")
        if isinstance(value, (ast.Tuple, ast.List)):
            if len(value.elts) != len(tgt.elts):
                raise self.err(value, f"assigns {len(value.elts)} values to {len(tgt.elts)} targets")
            return [self.ex.scalar(self.ex.expr(e), e).ty for e in value.elts]
        v = self.ex.expr(value)
        if v.kind != "tuple":
            raise self.err(value, "a tuple assignment takes a tuple display or a call of a function returning a "
                           "tuple")
        if len(v.elems) != len(tgt.elts):
            raise self.err(value, f"assigns {len(v.elems)} values to {len(tgt.elts)} targets")
        return list(v.elems)

    def single_value(self, value: ast.AST) -> CExpr:
        v = self.ex.expr(value)
        if v.kind == "tuple":
            raise self.err(value, "assigns a tuple to one name; unpack it (a, b = ...)")
        if v.kind in ("value", "row", "const_array") and unlit(v.ty) not in SCALARS:
            raise self.err(value, "assigns an array or record to a variable; arrays and records are only parameters")
        return self.ex.scalar(v, value)

    def _returns(self) -> None:
        """The return type: numba's unification over all ``return`` statements."""
        rets = [n for s in self.src.node.body for n in ast.walk(s) if isinstance(n, ast.Return)]
        shapes: list[Any] = []  # per return: None, a scalar type, or a tuple of them
        for r in rets:
            if r.value is None or (isinstance(r.value, ast.Constant) and r.value.value is None):
                shapes.append(None)
            elif isinstance(r.value, (ast.Tuple, ast.List)):
                shapes.append(tuple(self.ex.scalar(self.ex.expr(e), e).ty for e in r.value.elts))
            else:
                v = self.ex.expr(r.value)
                shapes.append(None if v.kind == "void" else v.elems if v.kind == "tuple" else
                              self.ex.scalar(v, r.value).ty)
        values = [s for s in shapes if s is not None]
        if not values:
            return
        if len(values) != len(shapes) or not _always_returns(self.src.node.body):
            raise self.err(self.src.node, "returns a value on some paths and None on others (or may end without "
                           "a return)", f"def {self.src.node.name}(...)")
        tuples = {isinstance(v, tuple) and len(v) for v in values}
        if len(tuples) != 1:
            raise self.err(self.src.node, "returns tuples of different lengths, or tuples and numbers",
                           f"def {self.src.node.name}(...)")
        if isinstance(values[0], tuple):
            self.ret = tuple(self._unify_all([v[i] for v in values]) for i in range(len(values[0])))
        else:
            self.ret = self._unify_all(values)

    def _unify_all(self, ts: list[Any]) -> Any:
        acc = unlit(ts[0])
        for t in ts[1:]:
            acc = unify(acc, t)
            if acc is None or acc not in SCALARS:
                raise self.err(self.src.node, f"numba cannot unify the returned types {ts}",
                               f"def {self.src.node.name}(...)")
        return acc

    # ------------------------------------------------------------------------------------ run
    def run(self) -> TranslatedFunction:
        body = self.src.node.body
        bad = first_never(body)
        if bad is not None:
            text = self.src.excerpt(bad)
            raise self.err(bad, f"{NEVER[type(bad).__name__]} is not in the subset",
                           text.split(":")[0] if isinstance(bad, ast.stmt) else text)
        self.scope = scan(body)
        self.scope_names = set(self.scope.assigned)
        self.param_decls: list[str] = []
        self._bind_params()
        self.inferring = True
        for _ in range(100):
            self.changed = False
            self._infer(body)
            if not self.changed:
                break
        self.inferring = False
        self._returns()
        if isinstance(self.ret, tuple):
            for k, t in enumerate(self.ret):
                out = self.temp("", f"out{k}")
                self.temps.pop()  # a parameter, not a local
                self.outs.append(out)
                self.param_decls.append(f"{self.ct.scalar(t)} *{out}")
        self.reads = set()
        self.callees = []
        self.writes = False
        stmts = self.block(body, 1)
        decls = []
        for name in self.scope.assigned:
            if name not in self.params:
                if name not in self.types:
                    raise self.err(self.src.node, f"the type of {name!r} cannot be inferred (it is only assigned "
                                   "from itself or never read)", f"def {self.src.node.name}(...)")
                t = self.types[name]
                lits = self.literals.get(name, {None})
                init = self.ex.constant(next(iter(lits)), t).text if len(lits) == 1 and None not in lits else \
                    self.ct.zero(t)
                decls.append(f"    {self.ct.scalar(t)} {self.cnames[name]} = {init};")
        decls += [f"    {ctype} {name};" for name, ctype in self.temps]
        unused = [self.cnames[n] for n in [*self.src.params, *self.scope.assigned]
                  if n not in self.reads and (n in self.params or n in self.types)]
        decls += [f"    (void){c};" for c in dict.fromkeys(unused)]
        doc = inspect.cleandoc(ast.get_docstring(self.src.node) or "").split("\n\n")[0].replace("\n", " ")
        return TranslatedFunction(
            name=self.src.name, c_name=self.c_name, argtypes=self.argtypes, ret=self.ret,
            pure=not self.writes and all(c.pure for c in self.callees), params=self.param_decls,
            lines=decls + stmts, doc=doc.replace("*/", "* /"),
            origin=f"translated from {self.src.name} ({self.src.func.__code__.co_filename.rsplit('/', 1)[-1]}:"
                   f"{self.src.line(self.src.node)})")


def _always_returns(stmts: list[ast.stmt]) -> bool:
    """True if every path through ``stmts`` ends in a ``return``."""
    if not stmts:
        return False
    last = stmts[-1]
    if isinstance(last, ast.Return):
        return True
    if isinstance(last, ast.If):
        return _always_returns(last.body) and _always_returns(last.orelse)
    if isinstance(last, ast.While) and isinstance(last.test, ast.Constant) and last.test.value is True:
        return not any(isinstance(n, ast.Break) for s in last.body for n in ast.walk(s))
    return False

