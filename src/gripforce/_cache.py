"""Compiled code that is never stale: gripforce's numba cache is keyed to the package's source.

numba checks only the timestamp of the file that defines a cached function, not of the modules it calls, so an
edit of a controller's law would leave the engine's cached compilation in use. gripforce therefore keeps its
compiled code in a directory named by a hash of every source file of the package (and of the numba, NumPy and
Python versions): any edit makes a new directory, and everything that depends on it is compiled afresh. The
directory lives under ``NUMBA_CACHE_DIR`` when that is set, else under the user's cache directory
(``$XDG_CACHE_HOME/gripforce``, by default ``~/.cache/gripforce``). Older directories are pruned.

Functions outside the package (a user's plug-in algorithm) keep numba's own cache locations; the numba type of
their records carries a hash of their module (:mod:`gripforce.layout`), so they are recompiled on edit too.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import sys
import threading
import time
from pathlib import Path

__all__ = ["cache_dir", "check_vector_math", "compiled", "compiling_notice", "configure", "source_hash"]

_PACKAGE_DIR = Path(__file__).resolve().parent
_KEEP = 4  # cache directories kept besides the current one
_state: dict[str, object] = {}
_lock = threading.Lock()
_log = logging.getLogger("gripforce")


def source_hash() -> str:
    """SHA-256 over the package's Python sources (paths and contents) and the compiler's versions."""
    import numba
    import numpy

    h = hashlib.sha256()
    h.update(f"{sys.version_info[:3]} numba {numba.__version__} numpy {numpy.__version__}\n".encode())
    for path in sorted(_PACKAGE_DIR.rglob("*.py")):
        h.update(str(path.relative_to(_PACKAGE_DIR)).encode() + b"\0")
        h.update(path.read_bytes() + b"\0")
    return h.hexdigest()


def _root() -> Path:
    env = os.environ.get("NUMBA_CACHE_DIR")
    if env:
        return Path(env) / "gripforce"
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "gripforce"


def cache_dir() -> Path:
    """The directory of this source's compiled code (after :func:`configure`)."""
    return Path(str(_state["dir"]))


def _prune(root: Path, current: Path) -> None:
    try:
        others = sorted((p for p in root.glob("numba-*") if p.is_dir() and p != current),
                        key=lambda p: p.stat().st_mtime, reverse=True)
    except OSError:
        return
    for old in others[_KEEP:]:
        shutil.rmtree(old, ignore_errors=True)


def configure() -> None:
    """Point numba's cache for gripforce's functions at the source-keyed directory (once, before any njit)."""
    if "dir" in _state:
        return
    check_vector_math()  # first: it holds whether or not the cache directory is writable
    from numba.core import caching

    d = _root() / f"numba-{source_hash()[:20]}"
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError:  # no writable cache: numba compiles in memory every time
        _state["dir"] = str(d)
        return
    _state["dir"] = str(d)
    _prune(d.parent, d)

    base = caching.UserProvidedCacheLocator  # public since numba 0.60 (the pinned numba is 0.68)
    impl = caching.CacheImpl

    class _SourceKeyedLocator(base):  # type: ignore[valid-type, misc]
        """numba's user-provided locator, rooted at the source-keyed directory, for gripforce's files only."""

        def __init__(self, py_func: object, py_file: str) -> None:
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno  # type: ignore[attr-defined]
            self._cache_path = str(d / self.get_suitable_cache_subpath(py_file))

        @classmethod
        def from_function(cls, py_func: object, py_file: str) -> object:
            try:
                inside = Path(py_file).resolve().is_relative_to(_PACKAGE_DIR)
            except (OSError, ValueError):
                inside = False
            if not inside:
                return None
            self = cls(py_func, py_file)
            try:
                self.ensure_cache_path()
            except OSError:
                return None
            return self

        def ensure_cache_path(self) -> None:
            # numba creates a temporary file per function to test the directory; once per directory is enough
            # (about 0.5 ms for each of the ~80 cached functions on every start).
            path = self.get_cache_path()
            if path not in _writable:
                super().ensure_cache_path()
                _writable.add(path)

    _writable: set[str] = set()
    impl._locator_classes.insert(0, _SourceKeyedLocator)


def check_vector_math() -> bool:
    """Warn (logger ``gripforce``) if numba uses Intel's SVML; return whether it does.

    With SVML (installed through ``icc_rt``), numba vectorises loops that call ``log``, ``sin`` or ``cos`` (the
    noise's block draws, the multisine) with SVML's functions, whose last bits differ from the C library's:
    results would no longer equal the generated C, nor another machine's, bit for bit.
    """
    import numba

    if not getattr(numba.config, "USING_SVML", False):
        return False
    _log.warning("numba uses Intel SVML: vectorised log/sin/cos differ from the C library's in the last bits, so "
                 "results will not equal the generated C bit for bit; set NUMBA_DISABLE_INTEL_SVML=1 before "
                 "importing numba to keep them equal")
    return True


def compiling_notice(key: str, what: str, estimate_s: float = 10.0) -> None:
    """Log (INFO, logger ``gripforce``), once, that ``what`` is being compiled if this source never compiled ``key``.

    ``key`` names a compiled specialisation (for example the plant, estimator and controller of a batch). A marker
    file in the cache directory records that it was compiled; without it the first call compiles, which takes
    seconds, and the user should know why the command is silent. ``estimate_s`` [s] is the caller's estimate
    of the compile time (measured on a 2-core machine; benchmarks/bench_coldstart.py).
    """
    with _lock:
        done = _state.setdefault("announced", set())
        assert isinstance(done, set)
        if key in done:
            return
        done.add(key)
    marker = cache_dir() / f"compiled-{hashlib.sha1(key.encode()).hexdigest()[:16]}"
    if marker.exists():
        return
    _log.info("compiling %s (first use after an install or an edit; about %s s, cached afterwards)", what,
              f"{estimate_s:.0f}")
    _state.setdefault("pending", {})[key] = (marker, time.perf_counter())  # type: ignore[index]


def compiled(key: str) -> None:
    """Record that ``key`` compiled (after its first call returned)."""
    pending = _state.get("pending", {})
    assert isinstance(pending, dict)
    item = pending.pop(key, None)
    if item is None:
        return
    marker, _t0 = item
    try:
        marker.write_text(f"{key}\n")
    except OSError:
        pass
