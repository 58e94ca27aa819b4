"""Record layouts: the parameters and the state of every compiled algorithm, declared once by name.

A layout is a NumPy structured dtype of float64 fields, each a scalar or a fixed-shape sub-array. The same
declaration serves three readers:

- numba reads and writes the fields by name (``p.c``, ``s.theta[i]``, ``p.Ad[i, j]``) at the cost of array
  indexing, and keeps no reference count on a record;
- the batch simulator stores one record per case in a record array;
- the C generator turns the dtype into a C struct with the same fields in the same order.

Every layout is its own numba type: the first field carries a title made of the layout's tag and a hash of the
source of the module that declares it. The engine selects an algorithm's step by that type when numba compiles
(see :mod:`gripforce.registry`), and a cached compilation specialised on it is never reused once that module
changes.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import sys
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["SINGLE_PRECISION", "field_names", "new_record", "record", "to_dict"]


class _TargetFlag(int):
    """An int that the C translator recognises by identity (see :data:`SINGLE_PRECISION`)."""


SINGLE_PRECISION = _TargetFlag(0)
"""False wherever numba compiles; true only in C generated in single precision.

An algorithm may branch on it where float arithmetic needs another formula than double (the branch numba sees is
the double one, so simulator results do not change): ``if SINGLE_PRECISION: ... else: ...``.
"""


@functools.cache
def _file_hash(filename: str) -> str:
    with open(filename, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()[:12]


def _module_hash(depth: int) -> str:
    # The defining file's bytes, read once per file: inspect.getmodule scans sys.modules (about 3 ms a call).
    frame = sys._getframe(depth + 1)
    filename = frame.f_globals.get("__file__")
    if filename:
        try:
            return _file_hash(filename)
        except OSError:
            pass
    try:  # interactive definitions: no file to key on
        source = inspect.getsource(frame.f_code)
    except (OSError, TypeError):
        source = frame.f_code.co_filename
    return hashlib.sha256(source.encode()).hexdigest()[:12]


def record(tag: str, *fields: tuple[str, int | tuple[int, ...]]) -> np.dtype:
    """A layout: ``record("controller:sta", ("c", 1), ("v", 3), ("Ad", (4, 4)))``.

    A size of 1 makes a scalar field; an int ``n > 1`` or a tuple makes a sub-array. All fields are float64,
    packed in the order given (so the C struct has the same layout, without padding).
    """
    if not fields:
        raise ValueError(f"layout {tag!r} has no fields")
    names = [name for name, _ in fields]
    if len(set(names)) != len(names):
        raise ValueError(f"layout {tag!r} repeats a field name: {names}")
    formats: list[Any] = []
    for name, shape in fields:
        if shape == 1 or shape == ():
            formats.append("f8")
        elif isinstance(shape, int) and shape > 1:
            formats.append(("f8", (shape,)))
        elif isinstance(shape, tuple) and all(isinstance(d, int) and d > 0 for d in shape):
            formats.append(("f8", shape))
        else:
            raise ValueError(f"layout {tag!r}: field {name!r} has an invalid shape {shape!r}")
    titles = [f"{tag}@{_module_hash(1)}"] + [None] * (len(fields) - 1)
    return np.dtype({"names": names, "formats": formats, "titles": titles}, align=True)


def field_names(dtype: np.dtype) -> tuple[str, ...]:
    """The field names of a layout, in order (without the identifying title)."""
    return tuple(dtype.names or ())


def new_record(dtype: np.dtype, values: Mapping[str, Any] | None = None, *, fill: float = 0.0) -> np.ndarray:
    """A one-element record array of ``dtype``; fields not in ``values`` are ``fill``.

    Unknown names are an error, so a layout change cannot silently drop a value. It is a ``numpy.recarray``, so
    that plain Python (``NUMBA_DISABLE_JIT=1``) reads and writes its fields by attribute like numba does.
    """
    rec = np.zeros(1, dtype=dtype)
    if fill != 0.0:
        for name in field_names(dtype):
            rec[name] = fill
    for name, value in (values or {}).items():
        if name not in dtype.names:
            raise KeyError(f"layout has no field {name!r}; fields: {', '.join(field_names(dtype))}")
        rec[name][0] = value
    return rec.view(np.recarray)  # fields set on the plain array: a recarray's field access makes a view each time


def to_dict(rec: np.ndarray) -> dict[str, float | list[Any]]:
    """The fields of a one-element record array as Python floats and (nested) lists."""
    out: dict[str, float | list[Any]] = {}
    for name in field_names(rec.dtype):
        v = rec[name][0]
        out[name] = v.tolist() if isinstance(v, np.ndarray) else float(v)
    return out

