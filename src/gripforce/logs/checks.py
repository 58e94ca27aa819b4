"""The checks behind :mod:`gripforce.logs`: column names, cell values, sampling and saturation.

Each failure is a :class:`~gripforce.errors.ConfigError` whose message names the source, the row (0-based
data row; ``header`` for the column names) and the column.
"""

from __future__ import annotations

import difflib
from collections.abc import Sequence
from typing import Any

import numpy as np

from gripforce.errors import ConfigError

MIN_SAMPLES = 10
"""Fewer samples than this are not a log (no sample period to speak of)."""
TIME_TOLERANCE = 1e-3
"""Default allowed relative deviation of each sampling interval from Ts (0.1 %)."""
SATURATION_SAMPLES = 10
"""Default length of a rejected saturated stretch [samples]."""
U_MAX_DEFAULT_V = 24.0
"""Amplifier limit assumed when neither the caller nor the log gives one (spec §3)."""

# Unit of each numeric column, and names people use for the same quantity (to say what is wrong).
UNITS = {"time_s": "s", "u_V": "V", "force_N": "N", "position_m": "m", "current_A": "A"}
_ALIASES = {"time": "time_s", "t": "time_s", "timestamp": "time_s", "u": "u_V", "voltage": "u_V", "volt": "u_V",
            "command": "u_V", "force": "force_N", "f": "force_N", "y": "force_N", "position": "position_m",
            "pos": "position_m", "x": "position_m", "current": "current_A", "i": "current_A", "phase": "phase"}


def _diagnose(name: str, valid: Sequence[str]) -> str:
    """Why ``name`` is not a valid column name."""
    stripped = name.strip()
    base = ""
    for ch in stripped:
        if not ch.isalpha():
            break
        base += ch
    unit = stripped[len(base):].strip(" _[]()")
    target = _ALIASES.get(base.lower())
    if target in valid and target in UNITS:
        want = UNITS[target]
        if not unit:
            return f"no unit in its name; gripforce calls it {target!r} (unit {want})"
        if unit.lower() != want.lower():
            return f"wrong unit {unit!r}; gripforce logs are SI with the unit in the name: {target!r} ({want})"
        return f"misnamed (names are case-sensitive and unit-suffixed): did you mean {target!r}?"
    if target in valid:
        return f"misnamed: did you mean {target!r}?"
    close = difflib.get_close_matches(stripped, valid, n=1, cutoff=0.6)
    hint = f"did you mean {close[0]!r}? " if close else ""
    return f"unknown column; {hint}valid columns: {', '.join(valid)}"


def check_columns(header: Sequence[str], src: str, required: Sequence[str], optional: Sequence[str]) -> None:
    """The header names exactly known columns, each once, and every required one."""
    valid = (*required, *optional)
    seen: dict[str, int] = {}
    for j, name in enumerate(header):
        if name in seen:
            raise ConfigError(f"{src}: header, column {j + 1} ({name!r}): duplicate of column {seen[name] + 1}")
        seen[name] = j
        if name not in valid:
            raise ConfigError(f"{src}: header, column {j + 1} ({name!r}): {_diagnose(name, valid)}")
    missing = [c for c in required if c not in seen]
    if missing:
        raise ConfigError(f"{src}: header: column {missing[0]} is missing (required: {', '.join(required)}; "
                          f"present: {', '.join(header) or 'none'})")


def _bad_cell(values: Sequence[Any], name: str, src: str) -> ConfigError:
    """The error for the first cell of ``values`` that is not a finite number."""
    for k, v in enumerate(values):
        if v is None or (isinstance(v, str) and not v.strip()):
            return ConfigError(f"{src}: row {k}, column {name}: empty cell")
        if isinstance(v, bool):
            return ConfigError(f"{src}: row {k}, column {name}: {v!r} is not a number")
        try:
            x = float(v)
        except (TypeError, ValueError):
            return ConfigError(f"{src}: row {k}, column {name}: {v!r} is not a number")
        if not np.isfinite(x):
            return ConfigError(f"{src}: row {k}, column {name}: {x!r} (NaN or inf)")
    return ConfigError(f"{src}: column {name}: not a column of finite numbers")


def numeric_column(values: Any, name: str, src: str) -> np.ndarray:
    """``values`` as a fresh 1-D float64 array of finite numbers."""
    if isinstance(values, np.ndarray) and values.dtype.kind in "fiu":
        arr = np.array(values, dtype=np.float64)
    else:
        seq = list(values) if not isinstance(values, np.ndarray) else values.tolist()
        if any(isinstance(v, bool) for v in seq):
            raise _bad_cell(seq, name, src)
        try:
            arr = np.array(seq, dtype=np.float64)
        except (TypeError, ValueError):
            raise _bad_cell(seq, name, src) from None
    if arr.ndim != 1:
        raise ConfigError(f"{src}: column {name} must be one-dimensional, got shape {arr.shape}")
    bad = ~np.isfinite(arr)
    if np.any(bad):
        k = int(np.argmax(bad))
        raise ConfigError(f"{src}: row {k}, column {name}: {float(arr[k])!r} (NaN or inf)")
    return arr


def text_column(values: Any, name: str, src: str) -> np.ndarray:
    """``values`` as a 1-D array of non-empty strings."""
    seq = list(values) if not isinstance(values, np.ndarray) else values.tolist()
    for k, v in enumerate(seq):
        if v is None or (isinstance(v, float) and not np.isfinite(v)) or not str(v).strip():
            raise ConfigError(f"{src}: row {k}, column {name}: empty cell")
    arr = np.array([str(v) for v in seq], dtype=str)
    if arr.ndim != 1:
        raise ConfigError(f"{src}: column {name} must be one-dimensional")
    return arr


def check_samples(t: np.ndarray, Ts: float | None, tol: float, src: str) -> float:
    """Enough samples, strictly increasing and uniform times; returns Ts (given, or the mean interval)."""
    n = t.shape[0]
    if n < MIN_SAMPLES:
        raise ConfigError(f"{src}: row {n}, column time_s: the log ends after {n} sample(s); at least "
                          f"{MIN_SAMPLES} are needed")
    dt = np.diff(t)
    not_after = dt <= 0
    if np.any(not_after):
        k = int(np.argmax(not_after)) + 1
        what = "duplicate time" if t[k] == t[k - 1] else "unsorted: earlier than"
        raise ConfigError(f"{src}: row {k}, column time_s: t = {float(t[k])!r} s, {what} the previous row's "
                          f"{float(t[k - 1])!r} s")
    mean = float((t[-1] - t[0]) / (n - 1))
    if Ts is None:
        Ts_used, whence = mean, "the mean interval"
    else:
        if isinstance(Ts, bool) or not isinstance(Ts, (int, float)) or not (np.isfinite(Ts) and Ts > 0):
            raise ConfigError(f"{src}: sample_period_s = {Ts!r} must be a positive number")
        Ts_used, whence = float(Ts), "the metadata"
    off = np.abs(dt - Ts_used) > tol * Ts_used
    if np.any(off):
        k = int(np.argmax(off)) + 1
        raise ConfigError(f"{src}: row {k}, column time_s: sampling interval {float(dt[k - 1])!r} s differs from "
                          f"Ts = {Ts_used!r} s ({whence}) by {100 * abs(dt[k - 1] / Ts_used - 1):.3g} %, more "
                          f"than the tolerance of {100 * tol:g} %: the sampling is not uniform")
    # Small interval errors that always lean one way still add up to a wrong clock: check the mean too.
    if abs(mean - Ts_used) > tol * Ts_used:
        raise ConfigError(f"{src}: row {n - 1}, column time_s: the mean sampling interval {mean!r} s differs "
                          f"from Ts = {Ts_used!r} s ({whence}) by more than {100 * tol:g} %")
    return Ts_used


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``(start, length)`` of each run of True in ``mask``."""
    if not np.any(mask):
        return []
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1)
    return [(int(s), int(e - s)) for s, e in zip(starts, ends, strict=True)]


def _clipped_top(force: np.ndarray, samples: int) -> list[tuple[str, int, int, str]]:
    """Runs of identical values at the largest force that look like a clipped sensor (no full scale declared).

    A clipped sensor jumps onto its flat top; a noise-free simulation that settles at its largest value creeps
    onto it by rounding-sized steps, and a quantised sensor repeats values everywhere. Only the first counts.
    """
    top = float(np.max(force))
    at_top = force == top
    d = np.abs(np.diff(force))
    repeats = (d == 0.0) & ~at_top[1:]
    if np.mean(repeats) > 0.01:  # a quantised force: repeated values are normal, the heuristic cannot tell
        return []
    typical = float(np.median(d[d > 0])) if np.any(d > 0) else 0.0
    return [("force_N", s, n, f"force_N stuck at its largest value {top:g} N (a clipped sensor)")
            for s, n in _runs(at_top) if n >= samples and s > 0 and top - float(force[s - 1]) > 1e-3 * typical]


def saturated_stretches(u: np.ndarray, force: np.ndarray, u_max: float, force_max: float | None,
                        samples: int) -> list[tuple[str, int, int, str]]:
    """``(column, first_row, length, reason)`` for each saturated stretch, in row order."""
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 0:
        raise ConfigError(f"saturation_samples must be a non-negative integer, got {samples!r}")
    if samples == 0:
        return []
    if not (isinstance(u_max, (int, float)) and np.isfinite(u_max) and u_max > 0):
        raise ConfigError(f"u_max_V must be a positive number [V], got {u_max!r}")
    out: list[tuple[str, int, int, str]] = []
    au = np.abs(u)
    # A hair of slack: a logger that saturates to exactly u_max writes u_max, perhaps through a float32.
    beyond = au > u_max * (1 + 1e-6)
    out += [("u_V", s, n, f"|u_V| beyond the amplifier limit {u_max:g} V") for s, n in _runs(beyond)]
    at = au >= u_max * (1 - 1e-6)
    out += [("u_V", s, n, f"|u_V| at the amplifier limit {u_max:g} V") for s, n in _runs(at & ~beyond)
            if n >= samples]
    if force_max is not None:
        out += [("force_N", s, n, f"|force_N| at or beyond the sensor's full scale {force_max:g} N")
                for s, n in _runs(np.abs(force) >= force_max) if n >= samples]
    elif float(np.max(force)) > 0.0:  # a force that never rises above 0 (free space) is not clipped
        out += _clipped_top(force, samples)
    out.sort(key=lambda r: r[1])
    return out
