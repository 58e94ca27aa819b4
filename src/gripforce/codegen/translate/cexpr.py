"""C expression values: text, numba type, C precedence, and what the translator must know about them."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from gripforce.codegen.translate.frontend import MISSING

__all__ = ["ADD", "ATOM", "BAND", "BOR", "BXOR", "COND", "EQ", "LAND", "LOR", "MUL", "POSTFIX", "REL", "SHIFT",
           "UNARY", "CExpr", "paren"]

# C precedence levels (higher binds tighter).
ATOM, POSTFIX, UNARY, MUL, ADD, SHIFT, REL, EQ, BAND, BXOR, BOR, LAND, LOR, COND = (
    17, 16, 15, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3)


@dataclass(frozen=True)
class CExpr:
    """A translated expression.

    ``kind`` is ``value`` (a scalar, array or record), ``tuple`` (a call returning a tuple: only valid as
    the right side of a tuple assignment or as a returned value), ``void`` (a call returning None),
    ``const_array`` (a module-level tuple or array, emitted as a static const array), ``shape`` (a
    sub-array's shape), ``callable`` or ``module`` (names that may only be called or looked into).
    """

    text: str
    ty: Any
    prec: int = ATOM
    const: Any = MISSING  # compile-time value of an int, float or bool constant (or the object of a name)
    impure: bool = False  # contains a call of a function that writes memory
    mem: bool = False  # reads memory (arrays, record fields) or calls a function
    names: frozenset[str] = frozenset()  # local variables read
    kind: str = "value"
    ptr: bool = True  # a record: the text is a pointer (else a struct lvalue)
    elems: tuple[Any, ...] = ()  # element types of a tuple-returning call
    call: tuple[str, tuple[str, ...]] | None = None  # (C function, argument texts) of a tuple-returning call
    infix: tuple[str, CExpr, CExpr] | None = None  # (C operator, left, right) of a plain binary operation

    def with_(self, **kw: Any) -> CExpr:
        return replace(self, **kw)


def paren(e: CExpr, prec: int) -> str:
    """The text of ``e`` as an operand that needs precedence ``prec``."""
    return e.text if e.prec >= prec else f"({e.text})"


def merge(*es: CExpr) -> dict[str, Any]:
    """The flags of an expression built from the operands ``es``."""
    return {"impure": any(e.impure for e in es), "mem": any(e.mem for e in es),
            "names": frozenset().union(*(e.names for e in es))}
