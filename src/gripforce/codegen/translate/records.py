"""numpy record dtypes as C structs, laid out byte for byte as numpy lays them out.

A record's fields become struct members in dtype order: scalars, fixed-shape sub-arrays (``real f[R][C]``)
and nested records. In double precision the struct must have the dtype's exact offsets and size, so that a
numpy record can be handed to C as bytes; the C compiler checks this at build time (a typedef of negative
size if ``sizeof``/``offsetof`` disagree). A gap in the dtype becomes explicit padding; a field that C cannot
place at its numpy offset (a packed dtype with misaligned fields) is an error. In single precision the
``float64`` fields become ``float`` and the struct has C's natural layout, given by :meth:`StructRegistry.dtypes`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba.core import types as nt

from gripforce.codegen.translate.names import c_identifier
from gripforce.codegen.translate.types import BOOL, INT, REAL, UINT, CTypes, unlit

__all__ = ["Field", "Struct", "StructRegistry"]

_SCALAR_FMT = {INT: "i8", UINT: "u8", BOOL: "?"}


@dataclass
class Field:
    py: str  # the dtype's field name
    c: str  # the struct member's name
    ntype: Any  # numba type of the field (scalar, NestedArray or Record)
    ctype: str  # C type of the member (its element type for a sub-array)
    dims: tuple[int, ...] = ()  # sub-array shape
    record: Struct | None = None  # nested record


@dataclass
class Struct:
    c_name: str
    record: Any  # numba Record
    fields: dict[str, Field] = field(default_factory=dict)
    size: int = 0
    align: int = 1
    members: list[str] = field(default_factory=list)  # C member declarations, padding included
    offsets: list[tuple[str, int]] = field(default_factory=list)  # (C member, offset) for the build-time check
    dtype: np.dtype | None = None  # numpy dtype with the C layout


class StructRegistry:
    """The structs of one translation, created on first use and emitted in dependency order."""

    def __init__(self, ct: CTypes, names: Mapping[Any, str] | None, fail: Callable[[str], Exception]) -> None:
        self._ct = ct
        self._names = dict(names or {})
        self._fail = fail
        self._by_type: dict[Any, Struct] = {}
        self._order: list[Struct] = []
        self.taken: set[str] = set()

    def struct(self, rec: Any, hint: str) -> Struct:
        """The struct of numba Record ``rec``; ``hint`` names it unless ``struct_names`` does."""
        if rec in self._by_type:
            return self._by_type[rec]
        name = next((v for k, v in self._names.items() if np.dtype(k) == rec.dtype), hint)
        if c_identifier(name, ()) != name or name in self.taken:
            raise self._fail(f"struct name {name!r} is not a free C identifier")
        self.taken.add(name)
        st = Struct(name, rec)
        self._layout(st)
        self._by_type[rec] = st
        self._order.append(st)
        return st

    def _member(self, f: Any, hint: str) -> tuple[Field, int, int, np.dtype]:
        """A field's description, C size, C alignment and numpy format (for the single-precision dtype)."""
        py, t = f
        t = unlit(t)
        if isinstance(t, nt.Record):
            sub = self.struct(t, f"{hint}_{py}")
            assert sub.dtype is not None  # struct() lays a struct out before it returns it
            return Field(py, "", t, sub.c_name, record=sub), sub.size, sub.align, sub.dtype
        dims: tuple[int, ...] = ()
        base = t
        if isinstance(t, nt.NestedArray):
            if isinstance(t.dtype, nt.Record) or unlit(t.dtype) not in (REAL, INT, UINT, BOOL):
                raise self._fail(f"record field {py!r} is an array of {t.dtype}: sub-arrays hold float64, int64, "
                                 "uint64 or bool")
            dims, base = tuple(int(d) for d in t.shape), unlit(t.dtype)
        elif base not in (REAL, INT, UINT, BOOL):
            raise self._fail(f"record field {py!r} has type {t}: fields are float64, int64, uint64, bool, "
                             "fixed-shape arrays of them, or records")
        size = 1 if base == BOOL else 4 if (base == REAL and self._ct.single) else 8
        fmt = ("f4" if self._ct.single else "f8") if base == REAL else _SCALAR_FMT[base]
        n = int(np.prod(dims)) if dims else 1
        return (Field(py, "", t, self._ct.element(base), dims), size * n, size,
                np.dtype((fmt, dims)) if dims else np.dtype(fmt))

    def _layout(self, st: Struct) -> None:
        rec = st.record
        names, formats, offsets = [], [], []
        cur = 0
        taken: set[str] = set()
        npad = 0
        real_fields = set(rec.dtype.names or ())  # a field's title is an alias at the same offset: not a member
        for f in rec.members:
            if f[0] not in real_fields:
                continue
            fd, size, align, fmt = self._member(f, st.c_name)
            fd.c = c_identifier(fd.py, taken) or ""
            if not fd.c:
                raise self._fail(f"record field {fd.py!r} is not an ASCII identifier")
            taken.add(fd.c)
            natural = -(-cur // align) * align
            off = natural
            if not self._ct.single:
                off = rec.offset(fd.py)
                if off < natural or off % align:
                    raise self._fail(f"record field {fd.py!r} sits at byte {off} of the dtype, where C cannot put "
                                     "it (a packed dtype); build the dtype with align=True")
                if off > cur:
                    pad = c_identifier(f"pad{npad}_", taken) or ""
                    taken.add(pad)
                    npad += 1
                    st.members.append(f"unsigned char {pad}[{off - cur}];")
            dims = "".join(f"[{d}]" for d in fd.dims)
            st.members.append(f"{fd.ctype} {fd.c}{dims};")
            st.offsets.append((fd.c, off))
            st.fields[fd.py] = fd
            st.align = max(st.align, align)
            names.append(fd.py)
            formats.append(fmt)
            offsets.append(off)
            cur = off + size
        size = -(-cur // st.align) * st.align
        if not self._ct.single:
            if rec.size < size or rec.size % st.align:
                raise self._fail(f"record dtype of {rec.size} bytes cannot be a C struct ({size} bytes with C's "
                                 "alignment); build the dtype with align=True")
            if rec.size > cur and rec.size > size:
                st.members.append(f"unsigned char {c_identifier('pad_end_', taken)}[{rec.size - cur}];")
            size = rec.size
        st.size = size
        st.dtype = (rec.dtype if not self._ct.single else
                    np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": size}))

    def definitions(self) -> str:
        """C text: each struct typedef, then a build-time check of its size and member offsets."""
        out = []
        for st in self._order:
            body = "\n".join(f"    {m}" for m in st.members)
            checks = " && ".join([f"sizeof({st.c_name}) == {st.size}"]
                                 + [f"offsetof({st.c_name}, {m}) == {off}" for m, off in st.offsets])
            out.append(f"typedef struct {st.c_name} {{\n{body}\n}} {st.c_name};\n"
                       f"/* the layout of the numpy dtype, checked when compiling */\n"
                       f"typedef char {st.c_name}_layout_ok[({checks}) ? 1 : -1];")
        return "\n\n".join(out)

    def dtypes(self) -> dict[str, np.dtype]:
        """The numpy dtype of each struct's C layout (the given dtype in double precision)."""
        return {st.c_name: st.dtype for st in self._order if st.dtype is not None}  # every one, once laid out
