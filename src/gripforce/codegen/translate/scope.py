"""A function's names before translation: what is assigned where, and which for loops can be plain C loops."""

from __future__ import annotations

import ast
from dataclasses import dataclass, field

__all__ = ["NEVER", "Scope", "assigned_names", "first_never", "scan"]

# Constructs refused wherever they stand, reported before type inference looks at any name they bind.
NEVER = {
    "With": "a with statement", "AsyncWith": "a with statement", "Try": "try/except (C has no exceptions)",
    "TryStar": "try/except (C has no exceptions)", "Raise": "raise (C has no exceptions)",
    "Assert": "assert (C has no exceptions)", "Delete": "del", "Global": "global", "Nonlocal": "nonlocal",
    "Import": "import", "ImportFrom": "import", "FunctionDef": "a nested function",
    "AsyncFunctionDef": "a nested function", "ClassDef": "a class", "Match": "match", "AsyncFor": "async for",
    "Lambda": "a lambda", "NamedExpr": "an assignment expression (:=)", "ListComp": "a list comprehension",
    "SetComp": "a set comprehension", "DictComp": "a dict comprehension", "GeneratorExp": "a generator expression",
    "JoinedStr": "an f-string", "Await": "await", "Yield": "yield", "YieldFrom": "yield from", "Dict": "a dict",
    "Set": "a set",
}


def first_never(body: list[ast.stmt]) -> ast.AST | None:
    """The first construct (in source order) of ``NEVER`` in ``body``, or None."""
    found = [n for s in body for n in ast.walk(s) if type(n).__name__ in NEVER and hasattr(n, "lineno")]
    return min(found, key=lambda n: (getattr(n, "lineno", 0), getattr(n, "col_offset", 0))) if found else None


@dataclass
class Scope:
    assigned: list[str] = field(default_factory=list)  # local variables in order of first assignment
    for_only: set[str] = field(default_factory=set)  # assigned only as for-loop targets
    read_outside_loop: set[str] = field(default_factory=set)  # loop variables read outside their loops
    nested_reuse: set[str] = field(default_factory=set)  # loop variables reused by an inner loop

    def plain_loop(self, name: str) -> bool:
        """True if ``for name in range(...)`` may be C's ``for (name = ...; ...; ...)``.

        Python leaves the variable at the last value taken (C one step further) and ignores assignments to it
        in the body (C does not); both only matter if the variable is used outside its loops or reassigned.
        """
        return name in self.for_only and name not in self.read_outside_loop and name not in self.nested_reuse


def _targets(node: ast.AST) -> list[ast.Name]:
    if isinstance(node, ast.Name):
        return [node]
    if isinstance(node, (ast.Tuple, ast.List)):
        return [n for e in node.elts for n in _targets(e)]
    return []


def assigned_names(stmts: list[ast.stmt]) -> set[str]:
    """Names bound anywhere in ``stmts`` (assignments and for-loop targets)."""
    out: set[str] = set()
    for s in stmts:
        for node in ast.walk(s):
            if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
                out.add(node.id)
    return out


def scan(body: list[ast.stmt]) -> Scope:
    sc = Scope()
    other: set[str] = set()
    seen: set[str] = set()

    def bind(name: str, loop: bool) -> None:
        if name not in seen:
            seen.add(name)
            sc.assigned.append(name)
        if not loop:
            other.add(name)

    def visit(node: ast.AST, loops: tuple[str, ...]) -> None:
        if isinstance(node, ast.For):
            visit(node.iter, loops)
            inner = loops
            for t in _targets(node.target):
                bind(t.id, True)
                if t.id in loops:
                    sc.nested_reuse.add(t.id)
                inner = (*inner, t.id)
            for s in node.body + node.orelse:
                visit(s, inner)
            return
        if isinstance(node, (ast.Assign, ast.AugAssign, ast.AnnAssign)):
            targets: list[ast.expr] = node.targets if isinstance(node, ast.Assign) else [node.target]
            for tgt in targets:
                for n in _targets(tgt):
                    bind(n.id, False)
        if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Load) and node.id not in loops:
            sc.read_outside_loop.add(node.id)
        for child in ast.iter_child_nodes(node):
            visit(child, loops)

    for s in body:
        visit(s, ())
    sc.for_only = {n for n in seen if n not in other}
    return sc
