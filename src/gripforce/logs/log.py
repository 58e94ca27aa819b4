"""Recorded logs: the ``(time_s, u_V, force_N, ...)`` format of docs/logs.md, read, checked and written.

A log is CSV (metadata in a JSON sidecar ``<file>.json``) or Parquet (metadata in the key-value field
``gripforce``). Row ``k`` means the ``k``-th data row, counted from 0 as pandas numbers them (CSV file line
``k + 2``). Every check that fails raises :class:`~gripforce.errors.ConfigError` naming the file, the row and
the column.

>>> log = Log.from_samples(u_V=u, force_N=y, sample_period_s=1e-4, note="bench 3")   # doctest: +SKIP
>>> write_log(log, "run.csv")                                                          # doctest: +SKIP
>>> read_log("run.csv").force_N                                                        # doctest: +SKIP
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gripforce.errors import ConfigError, ParameterError
from gripforce.logs.checks import (
    MIN_SAMPLES,
    SATURATION_SAMPLES,
    TIME_TOLERANCE,
    U_MAX_DEFAULT_V,
    check_columns,
    check_samples,
    numeric_column,
    saturated_stretches,
    text_column,
)
from gripforce.params import Gripper, Workpiece
from gripforce.scenario import replace_checked

__all__ = [
    "COLUMNS",
    "FORMAT",
    "FORMAT_VERSION",
    "MIN_SAMPLES",
    "OPTIONAL_COLUMNS",
    "REQUIRED_COLUMNS",
    "SATURATION_SAMPLES",
    "TIME_TOLERANCE",
    "Log",
    "check_saturation",
    "read_log",
    "sidecar_path",
    "write_log",
]

FORMAT = "gripforce-log"
FORMAT_VERSION = 1
REQUIRED_COLUMNS = ("time_s", "u_V", "force_N")
OPTIONAL_COLUMNS = ("position_m", "current_A", "phase")
COLUMNS = REQUIRED_COLUMNS + OPTIONAL_COLUMNS
_ARRAYS = ("time_s", "u_V", "force_N", "position_m", "current_A")
_META_KEYS = ("format", "format_version", "sample_period_s", "gripper", "workpiece", "u_max_V", "force_max_N",
              "note", "gripforce_version")
_PARQUET_KEY = b"gripforce"


def _version() -> str:
    from gripforce import __version__

    return __version__


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@dataclass(frozen=True, kw_only=True, eq=False)
class Log:
    """One recorded experiment: per-sample arrays and the metadata (docs/logs.md).

    Parameters
    ----------
    time_s, u_V, force_N : ndarray
        Sample instants [s], uniform and increasing; the command [V] applied from this sample until the
        next; the force [N] measured at this sample, before ``u_V`` was computed.
    position_m, current_A : ndarray, optional
        Finger position from the encoder [m]; armature current [A].
    phase : ndarray of str, optional
        A label per sample (e.g. the grasp supervisor's state).
    sample_period_s : float, optional
        Ts [s]; if omitted, the mean interval of ``time_s``.
    gripper, workpiece : optional
        The gripper used and, if known, the workpiece grasped.
    u_max_V, force_max_N : float, optional
        The amplifier's command limit and the sensor's full scale, when the logger knows them.
    note : str
        Free text.
    gripforce_version : str
        The version that wrote the log (default: this one).
    time_tolerance : float
        Relative tolerance of each sampling interval on Ts (not stored in the file).
    source : str
        Where the log came from, for messages (not stored).

    Raises
    ------
    ConfigError
        A check of docs/logs.md fails (the message names the row and the column).
    """

    time_s: np.ndarray
    u_V: np.ndarray
    force_N: np.ndarray
    position_m: np.ndarray | None = None
    current_A: np.ndarray | None = None
    phase: np.ndarray | None = None
    sample_period_s: float | None = None
    gripper: Gripper | None = None
    workpiece: Workpiece | None = None
    u_max_V: float | None = None
    force_max_N: float | None = None
    note: str = ""
    gripforce_version: str = field(default_factory=_version)
    time_tolerance: float = TIME_TOLERANCE
    source: str = "log"

    def __post_init__(self) -> None:
        src = self.source
        for name in _ARRAYS:
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _readonly(numeric_column(value, name, src)))
        if self.phase is not None:
            object.__setattr__(self, "phase", _readonly(text_column(self.phase, "phase", src)))
        n = self.time_s.shape[0]
        for name in (*_ARRAYS[1:], "phase"):
            value = getattr(self, name)
            if value is not None and value.shape[0] != n:
                raise ConfigError(f"{src}: column {name} has {value.shape[0]} rows, column time_s has {n}")
        for name, cls in (("gripper", Gripper), ("workpiece", Workpiece)):
            value = getattr(self, name)
            if value is not None and not isinstance(value, cls):
                raise ConfigError(f"{src}: Log.{name} must be a {cls.__name__}, got {type(value).__name__}")
        for name in ("u_max_V", "force_max_N"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0
                                  or not math.isfinite(v)):
                raise ParameterError(f"log.{name}", v, "(0, inf) or absent")
        if not isinstance(self.note, str) or not isinstance(self.gripforce_version, str):
            raise ConfigError(f"{src}: note and gripforce_version must be text")
        tol = self.time_tolerance
        if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not 0 < tol < 0.5:
            raise ParameterError("time_tolerance", tol, "(0, 0.5) (relative to Ts)")
        Ts = check_samples(self.time_s, self.sample_period_s, tol, src)
        object.__setattr__(self, "sample_period_s", Ts)

    @classmethod
    def from_samples(cls, *, u_V: Any, force_N: Any, sample_period_s: float, t0_s: float = 0.0,
                     **kwargs: Any) -> Log:
        """A log of samples taken every ``sample_period_s`` from ``t0_s``: ``time_s = t0_s + k Ts``.

        The one call for a simulator, the real-time ``Runner`` or a co-simulation (further keyword
        arguments are :class:`Log` fields).
        """
        n = np.asarray(u_V).shape[0]
        t = t0_s + np.arange(n) * float(sample_period_s)
        return cls(time_s=t, u_V=u_V, force_N=force_N, sample_period_s=sample_period_s, **kwargs)

    @property
    def n_samples(self) -> int:
        return int(self.time_s.shape[0])

    @property
    def duration_s(self) -> float:
        """``n_samples * Ts`` [s]: the last command is held for one period too."""
        return self.n_samples * float(self.sample_period_s)  # type: ignore[arg-type]

    def columns(self) -> dict[str, np.ndarray]:
        """The present columns, in the order of :data:`COLUMNS`."""
        return {c: getattr(self, c) for c in COLUMNS if getattr(self, c) is not None}

    def metadata(self) -> dict[str, Any]:
        """The JSON metadata object (sidecar or Parquet key-value field)."""
        return {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "sample_period_s": self.sample_period_s,
            "gripper": self.gripper.to_dict() if self.gripper is not None else None,
            "workpiece": self.workpiece.to_dict() if self.workpiece is not None else None,
            "u_max_V": self.u_max_V,
            "force_max_N": self.force_max_N,
            "note": self.note,
            "gripforce_version": self.gripforce_version,
        }

    def to_dataframe(self) -> Any:
        """The columns as a ``pandas.DataFrame`` (requires pandas); ``df.attrs["gripforce"]`` holds the metadata."""
        import pandas as pd

        df = pd.DataFrame(self.columns())
        df.attrs["gripforce"] = self.metadata()
        return df

    def write(self, path: str | Path) -> list[Path]:
        """Write to ``path`` (``.csv`` with its sidecar, or ``.parquet``); see :func:`write_log`."""
        return write_log(self, path)

    def saturated_stretches(self, *, u_max_V: float | None = None,
                            samples: int = SATURATION_SAMPLES) -> list[tuple[str, int, int, str]]:
        """``(column, first_row, length, reason)`` of each saturated stretch (see :func:`check_saturation`)."""
        u_lim = u_max_V if u_max_V is not None else (self.u_max_V or U_MAX_DEFAULT_V)
        return saturated_stretches(self.u_V, self.force_N, u_lim, self.force_max_N, samples)


def check_saturation(log: Log, *, u_max_V: float | None = None, samples: int = SATURATION_SAMPLES) -> None:
    """Raise :class:`ConfigError` at the first saturated stretch of ``log``.

    A stretch is ``samples`` or more consecutive rows with ``|u_V|`` at or beyond the amplifier limit
    (``u_max_V``, else the log's, else 24 V), or ``force_N`` at or beyond the sensor's full scale
    (``force_max_N`` in the metadata), or, without a declared full scale, ``force_N`` stuck at exactly its
    largest value (a clipped sensor). Any ``|u_V|`` beyond the limit is an error too. ``samples = 0``
    disables the check.
    """
    if samples == 0:
        return
    found = log.saturated_stretches(u_max_V=u_max_V, samples=samples)
    if found:
        col, row, length, reason = found[0]
        more = f" ({len(found) - 1} more stretch(es) after it)" if len(found) > 1 else ""
        raise ConfigError(f"{log.source}: row {row}, column {col}: {reason} for {length} sample(s){more}; the "
                          "input or the force is not known there: trim the log or lower the excitation")


# ---------------------------------------------------------------------------------------------- reading
def sidecar_path(path: str | Path) -> Path:
    """The JSON metadata sidecar of a CSV log: ``run.csv`` -> ``run.csv.json``."""
    p = Path(path)
    return p.with_name(p.name + ".json")


def _metadata_fields(meta: Mapping[str, Any] | None, src: str) -> dict[str, Any]:
    """Log keyword arguments from a metadata object (``None``: no metadata)."""
    if meta is None:
        return {}
    if not isinstance(meta, Mapping):
        raise ConfigError(f"{src}: the metadata must be a JSON object")
    unknown = sorted(set(meta) - set(_META_KEYS))
    if unknown:
        raise ConfigError(f"{src}: unknown metadata key(s) {', '.join(unknown)}; valid: {', '.join(_META_KEYS)}")
    if meta.get("format", FORMAT) != FORMAT:
        raise ConfigError(f"{src}: metadata format is {meta['format']!r}, not {FORMAT!r}")
    version = meta.get("format_version", FORMAT_VERSION)
    if version != FORMAT_VERSION:
        raise ConfigError(f"{src}: log format version {version!r}; this gripforce reads version {FORMAT_VERSION}")
    out: dict[str, Any] = {}
    for key, cls in (("gripper", Gripper), ("workpiece", Workpiece)):
        table = meta.get(key)
        if table is not None:
            try:
                out[key] = replace_checked(cls(), key, table)
            except ParameterError as exc:
                raise ConfigError(f"{src}: metadata {exc}") from None
            except ConfigError as exc:
                raise ConfigError(f"{src}: metadata {exc}") from None
    for key in ("sample_period_s", "u_max_V", "force_max_N"):
        v = meta.get(key)
        if v is not None:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                raise ConfigError(f"{src}: metadata {key} = {v!r} must be a positive number or null")
            out[key] = float(v)
    for key in ("note", "gripforce_version"):
        if key in meta:
            if not isinstance(meta[key], str):
                raise ConfigError(f"{src}: metadata {key} must be a string, got {meta[key]!r}")
            out[key] = meta[key]
    return out


def _read_csv(p: Path) -> tuple[dict[str, Any], dict[str, Any] | None]:
    try:
        with p.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise ConfigError(f"cannot read log {str(p)!r}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{p}: not UTF-8 text, so not a CSV log") from None
    if not rows:
        raise ConfigError(f"{p}: empty file: no header row")
    header = [h.strip() for h in rows[0]]
    check_columns(header, str(p), REQUIRED_COLUMNS, OPTIONAL_COLUMNS)
    width = len(header)
    for k, row in enumerate(rows[1:]):
        if len(row) != width:
            raise ConfigError(f"{p}: row {k}: {len(row)} field(s), the header has {width}")
    cols = {name: [row[j] for row in rows[1:]] for j, name in enumerate(header)}
    side = sidecar_path(p)
    meta = None
    if side.exists():
        try:
            meta = json.loads(side.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ConfigError(f"{side}: cannot read the metadata sidecar: {exc}") from None
    return cols, meta


def _read_parquet(p: Path) -> tuple[dict[str, Any], dict[str, Any] | None]:
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(p)
    except OSError as exc:
        raise ConfigError(f"cannot read log {str(p)!r}: {exc}") from None
    except Exception as exc:  # pyarrow raises its own ArrowInvalid for a file that is not Parquet
        raise ConfigError(f"{p}: not a Parquet file: {exc}") from None
    check_columns(list(table.column_names), str(p), REQUIRED_COLUMNS, OPTIONAL_COLUMNS)
    cols = {name: table.column(name).to_pylist() for name in table.column_names}
    raw = (table.schema.metadata or {}).get(_PARQUET_KEY)
    meta = None
    if raw is not None:
        try:
            meta = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ConfigError(f"{p}: the gripforce metadata field is not JSON: {exc}") from None
    return cols, meta


def read_log(source: str | Path | Any, *, metadata: Mapping[str, Any] | None = None,
             time_tolerance: float = TIME_TOLERANCE, saturation_samples: int = SATURATION_SAMPLES,
             u_max_V: float | None = None) -> Log:
    """Read and check a log: a ``.csv`` or ``.parquet`` path, or a ``pandas.DataFrame``.

    Parameters
    ----------
    source : path or DataFrame
        The log. A DataFrame's metadata is ``metadata`` or, failing that, ``df.attrs["gripforce"]``.
    metadata : mapping, optional
        Overrides the file's metadata.
    time_tolerance : float
        Allowed relative deviation of each sampling interval from Ts (default 1e-3).
    saturation_samples : int
        Length of a rejected saturated stretch (0: no saturation check); see :func:`check_saturation`.
    u_max_V : float, optional
        The amplifier limit [V] for the saturation check (default: the log's, else 24 V).

    Raises
    ------
    ConfigError
        Unreadable file, bad metadata, or a failed check (row and column named).
    """
    if isinstance(source, (str, Path)):
        p = Path(source)
        suffix = p.suffix.lower()
        if suffix == ".csv":
            cols, meta = _read_csv(p)
        elif suffix in (".parquet", ".pq"):
            cols, meta = _read_parquet(p)
        else:
            raise ConfigError(f"{p}: unknown log type {p.suffix!r}; use .csv or .parquet")
        src = str(p)
    elif hasattr(source, "columns") and hasattr(source, "attrs"):
        names = [str(c) for c in source.columns]
        src = "DataFrame"
        check_columns(names, src, REQUIRED_COLUMNS, OPTIONAL_COLUMNS)
        cols = {name: source[name].to_numpy() for name in names}
        meta = source.attrs.get("gripforce")
    else:
        raise ConfigError(f"read_log takes a path or a pandas.DataFrame, got {type(source).__name__}")
    fields = _metadata_fields(metadata if metadata is not None else meta, src)
    log = Log(**{name: cols.get(name) for name in COLUMNS}, **fields, time_tolerance=time_tolerance, source=src)
    check_saturation(log, u_max_V=u_max_V, samples=saturation_samples)
    return log


# ---------------------------------------------------------------------------------------------- writing
def _cell(v: Any) -> str:
    return repr(float(v)) if not isinstance(v, str) else v


def write_log(log: Log, path: str | Path) -> list[Path]:
    """Write ``log`` to ``path``: ``.csv`` plus ``<path>.json`` sidecar, or ``.parquet``; returns the files.

    Floats are written at full precision (``repr``), so :func:`read_log` gives back the same bits.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    cols = log.columns()
    meta = json.dumps(log.metadata(), indent=2, allow_nan=False)
    from gripforce.safeio import atomic_path

    # Each file is written to a temporary name and renamed: a full disk leaves no truncated log.
    if suffix == ".csv":
        with atomic_path(p, "log") as tmp, tmp.open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh, lineterminator="\n")
            w.writerow(list(cols))
            for row in zip(*cols.values(), strict=True):
                w.writerow([_cell(v) for v in row])
        side = sidecar_path(p)
        with atomic_path(side, "log sidecar") as tmp:
            tmp.write_text(meta + "\n", encoding="utf-8")
        return [p, side]
    if suffix in (".parquet", ".pq"):
        import pyarrow as pa
        import pyarrow.parquet as pq

        arrays = {k: pa.array(v.tolist() if k == "phase" else v) for k, v in cols.items()}
        table = pa.table(arrays).replace_schema_metadata({_PARQUET_KEY: meta.encode("utf-8")})
        with atomic_path(p, "log") as tmp:
            pq.write_table(table, tmp)
        return [p]
    raise ConfigError(f"{p}: unknown log type {p.suffix!r}; use .csv or .parquet")

