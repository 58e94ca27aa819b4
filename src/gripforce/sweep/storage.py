"""A sweep on disk: atomic writes, the manifest, per-part checksums, verification and assembly.

Layout of an output directory::

    sweep.lock                  the run's OS lock and its holder (gripforce.sweep.lock)
    manifest.json               the sweep's identity, its chunks, each part's record, runs, status
    parts/part-NNNNNN.parquet   one chunk each, written through a temporary file and an atomic rename
    parts/checksums.jsonl       records of the parts written since the manifest was last written (a journal)
    results.parquet             every case once, in case order, assembled from verified parts
    traces/trace-NNNNNNN.parquet

A part's record is its file name, row count, case-id range and the SHA-256 of its bytes, taken from the bytes
before they are written. Parquet pages carry no checksum, so a part is used only if its bytes hash to its
record: a part that fails, or has no record (a journal line cut by a full disk), is recomputed.
The journal exists so that a record is durable as soon as its part is, without rewriting the manifest per
part (which would cost time quadratic in the number of parts); the manifest absorbs it at the start and the
end of each run.

Every write failure (a full disk above all) becomes an :class:`OutputError` that says the verified parts are
kept and ``--resume`` continues.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gripforce.errors import ConfigError
from gripforce.safeio import oserror_text
from gripforce.sweep.spec import Chunk

__all__ = ["IntegrityError", "OutputError", "Store", "part_record", "sha256_bytes", "table_bytes"]

_SHA = re.compile(r"[0-9a-f]{64}\Z")
_RESUME_HINT = "every verified part is kept; run the same command with --resume to finish the sweep"


class OutputError(ConfigError):
    """The sweep could not write its output (disk full, permissions); what is on disk is consistent."""


class IntegrityError(ConfigError):
    """A file on disk does not match its record."""


def _write_failed(path: Path, exc: OSError) -> OutputError:
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return OutputError(f"cannot write {str(path)!r}: the disk is full; {_RESUME_HINT} after freeing space")
    return OutputError(f"cannot write {str(path)!r}: {oserror_text(exc)}; {_RESUME_HINT}")


def sha256_bytes(data: bytes | memoryview) -> str:
    return hashlib.sha256(data).hexdigest()


def table_bytes(table: Any) -> bytes:
    """The Parquet file of ``table``, in memory (the same bytes ``pyarrow.parquet.write_table`` writes)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    buf = pa.BufferOutputStream()
    pq.write_table(table, buf)
    return buf.getvalue().to_pybytes()


def part_record(ch: Chunk, sha256: str | None) -> dict[str, Any]:
    """The manifest's entry for chunk ``ch`` (``sha256`` None: its part is not on disk yet)."""
    return {"id": ch.id, "controller": ch.controller, "start": ch.start, "stop": ch.stop, "case0": ch.case0,
            "file": f"parts/{ch.file}", "rows": ch.n, "case_first": ch.case0, "case_last": ch.case0 + ch.n - 1,
            "sha256": sha256}


def _record_fits(ch: Chunk, rec: Any) -> bool:
    """Whether ``rec`` is a complete record of chunk ``ch`` (a damaged manifest or journal line is not)."""
    if not isinstance(rec, Mapping):
        return False
    want = part_record(ch, rec.get("sha256"))
    return all(rec.get(k) == v for k, v in want.items()) and isinstance(want["sha256"], str) and bool(
        _SHA.match(want["sha256"]))


def _read(path: Path) -> bytes:
    """The bytes of ``path``, or empty if it cannot be read (which no record matches)."""
    try:
        return path.read_bytes()
    except OSError:
        return b""


class _HashingSink:
    """A file object that hashes what it writes (so the result's checksum costs no second read)."""

    def __init__(self, fh: Any) -> None:
        self.fh = fh
        self.h = hashlib.sha256()
        self.n = 0

    def write(self, data: Any) -> int:
        b = bytes(data)
        self.fh.write(b)
        self.h.update(b)
        self.n += len(b)
        return len(b)

    def flush(self) -> None:
        self.fh.flush()

    def tell(self) -> int:
        return self.n

    def close(self) -> None:  # the owner closes the file
        pass

    @property
    def closed(self) -> bool:
        return self.fh.closed


class Store:
    """The files of one output directory (the caller holds its :class:`~gripforce.sweep.lock.OutputLock`)."""

    def __init__(self, d: Path) -> None:
        self.d = d
        self.parts = d / "parts"
        self.traces = d / "traces"
        self.manifest_path = d / "manifest.json"
        self.journal_path = self.parts / "checksums.jsonl"
        self.results_path = d / "results.parquet"
        self._journal: Any = None

    # ------------------------------------------------------------------------------------- plain writes
    def write_atomic(self, path: Path, data: bytes) -> None:
        """Write ``data`` to ``path`` through a temporary file, fsync and rename: ``path`` is old or new, never
        partial. The temporary is removed if the write fails; one left by a SIGKILL is removed on resume."""
        tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
        try:
            with open(tmp, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        except OSError as exc:
            raise _write_failed(path, exc) from None
        finally:
            tmp.unlink(missing_ok=True)

    def clean_temporaries(self) -> None:
        """Remove temporaries of killed runs (safe: this run holds the directory's lock)."""
        for sub in (self.d, self.parts, self.traces):
            if sub.is_dir():
                for p in sub.glob(".*.tmp-*"):
                    p.unlink(missing_ok=True)

    def make_dirs(self, traces: bool) -> None:
        try:
            self.parts.mkdir(exist_ok=True)
            if traces:
                self.traces.mkdir(exist_ok=True)
        except OSError as exc:
            raise _write_failed(self.parts, exc) from None

    # ------------------------------------------------------------------------------------------ manifest
    def read_manifest(self) -> dict[str, Any] | None:
        if not self.manifest_path.exists():
            return None
        try:
            m = json.loads(self.manifest_path.read_text())
        except (OSError, ValueError) as exc:
            raise ConfigError(f"{self.manifest_path} is unreadable ({exc}); cannot resume") from None
        if not isinstance(m, dict) or not isinstance(m.get("sweep"), dict):
            raise ConfigError(f"{self.manifest_path} is not a sweep manifest; cannot resume")
        return m

    def write_manifest(self, manifest: Mapping[str, Any]) -> None:
        """Write the manifest; the records it now holds make the journal redundant, so the journal is emptied."""
        self.write_atomic(self.manifest_path, (json.dumps(manifest, indent=1) + "\n").encode())
        if self.journal_path.exists():
            self.write_atomic(self.journal_path, b"")

    def recorded(self, manifest: Mapping[str, Any] | None) -> dict[int, Any]:
        """Each chunk's last record: the manifest's, overridden by the journal's lines (a damaged line counts
        as no line; a damaged record is caught by :meth:`verify_part`)."""
        recs: dict[int, Any] = {}
        for c in (manifest or {}).get("chunks", []) if isinstance(manifest, Mapping) else []:
            if isinstance(c, Mapping) and isinstance(c.get("id"), int) and c.get("sha256") is not None:
                recs[c["id"]] = dict(c)
        try:
            lines = self.journal_path.read_bytes().splitlines()
        except OSError:
            lines = []
        for line in lines:
            try:
                rec = json.loads(line)
            except ValueError:  # a line cut by a kill or a full disk
                continue
            if isinstance(rec, dict) and isinstance(rec.get("id"), int):
                recs[rec["id"]] = rec
        return recs

    def drop_journal(self) -> None:
        self.journal_path.unlink(missing_ok=True)

    # --------------------------------------------------------------------------------------------- parts
    def verify_part(self, ch: Chunk, rec: Any) -> str | None:
        """Why the part of ``ch`` cannot be used (None: it can). Only its bytes are read, never parsed."""
        p = self.parts / ch.file
        if not p.exists():
            return "missing"
        if rec is None:
            return "no checksum recorded"
        if not _record_fits(ch, rec):
            return "its record in the manifest is damaged"
        try:
            data = p.read_bytes()
        except OSError as exc:
            return f"unreadable ({oserror_text(exc)})"
        if len(data) == 0 or sha256_bytes(data) != rec["sha256"]:
            return "its SHA-256 differs from the manifest's"
        return None

    def write_part(self, ch: Chunk, table: Any) -> dict[str, Any]:
        """Write the part of ``ch`` and record it in the journal; returns the record."""
        cases = np.asarray(table.column("case").to_numpy())
        if table.num_rows != ch.n or not np.array_equal(cases, np.arange(ch.case0, ch.case0 + ch.n)):
            # run_chunk numbers its rows from the plan: this is a bug, or a worker running other code
            raise IntegrityError(f"chunk {ch.id} came back with cases {cases[:3].tolist()}... ({table.num_rows} "
                                 f"rows), not {ch.case0}..{ch.case0 + ch.n - 1}")
        data = table_bytes(table)
        rec = part_record(ch, sha256_bytes(data))
        # The record first, then the part: a part that is visible always has its record (a kill in between
        # leaves a record of a missing part, which costs nothing).
        line = (json.dumps(rec) + "\n").encode()
        try:
            if self._journal is None:
                self._journal = open(self.journal_path, "ab")  # kept open for the run
            self._journal.write(line)
            self._journal.flush()
            os.fsync(self._journal.fileno())
        except OSError as exc:
            raise _write_failed(self.journal_path, exc) from None
        self.write_atomic(self.parts / ch.file, data)
        return rec

    def close(self) -> None:
        if self._journal is not None:
            try:
                self._journal.close()
            except OSError:  # a full disk at the last flush: the line is cut, the part is recomputed on resume
                pass
            self._journal = None

    def write_trace(self, case: int, table: Any) -> None:
        self.write_atomic(self.traces / f"trace-{case:07d}.parquet", table_bytes(table))

    # ---------------------------------------------------------------------------------------------- results
    def results_ok(self, rec: Any, n_cases: int) -> bool:
        """Whether ``results.parquet`` is the one the manifest recorded (bytes hashed, not parsed)."""
        if not isinstance(rec, Mapping) or rec.get("rows") != n_cases or not isinstance(rec.get("sha256"), str):
            return False
        try:
            return sha256_bytes(self.results_path.read_bytes()) == rec["sha256"]
        except OSError:
            return False

    def assemble(self, plan: Sequence[Chunk], records: Mapping[int, Any], schema: Any, n_cases: int
                 ) -> dict[str, Any]:
        """Stream ``results.parquet`` from the parts (memory: one part), each verified against its record and
        checked to hold exactly its cases; the whole holds each of the sweep's ``n_cases`` ids once."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        covered = 0
        for ch in sorted(plan, key=lambda c: c.case0):
            if ch.case0 != covered:
                raise IntegrityError(f"the chunk plan does not cover case {covered} exactly once")
            covered += ch.n
        if covered != n_cases:
            raise IntegrityError(f"the chunk plan covers {covered} cases, not the sweep's {n_cases}")
        final = self.results_path
        tmp = final.with_name(f".{final.name}.tmp-{os.getpid()}")
        rows = 0
        try:
            with open(tmp, "wb") as fh:
                sink = _HashingSink(fh)
                with pq.ParquetWriter(sink, schema) as w:
                    for ch in plan:
                        rec = records.get(ch.id)
                        data = _read(self.parts / ch.file) if _record_fits(ch, rec) else b""
                        if not data or sha256_bytes(data) != rec["sha256"]:
                            raise IntegrityError(f"{self.parts / ch.file} changed on disk during this run (it no "
                                                 f"longer matches its record); run again with --resume to "
                                                 f"recompute it")
                        t = pq.read_table(pa.BufferReader(data), schema=schema)
                        cases = t.column("case").to_numpy()
                        if t.num_rows != ch.n or not np.array_equal(cases, np.arange(ch.case0, ch.case0 + ch.n)):
                            raise IntegrityError(f"{self.parts / ch.file} does not hold cases {ch.case0}.."
                                                 f"{ch.case0 + ch.n - 1}; run again with --resume")
                        w.write_table(t)
                        rows += t.num_rows
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, final)
        except OSError as exc:
            raise _write_failed(final, exc) from None
        finally:
            tmp.unlink(missing_ok=True)
        return {"file": final.name, "rows": rows, "sha256": sink.h.hexdigest()}
