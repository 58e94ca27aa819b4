"""An exclusive lock on a sweep's output directory for the whole run.

The lock is an OS file lock (``fcntl.flock``) on ``sweep.lock`` in the directory, so it dies with the process
that holds it: a killed run leaves no stale lock to clear by hand. The holder writes who it is (pid, host,
command, start time) into the file, and a run that finds the directory locked exits with a message naming it.

The file is never deleted: deleting a locked file would let a third run lock a new file of the same name while
a second one still waits on the old one, and both would write into the directory.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import sys
import threading
import time
from pathlib import Path
from typing import Any

from gripforce.errors import ConfigError
from gripforce.safeio import oserror_text

__all__ = ["LOCK_FILE", "DirectoryLocked", "OutputLock"]

LOCK_FILE = "sweep.lock"
_held: dict[tuple[int, int], tuple[int, int]] = {}  # (st_dev, st_ino) of a locked directory -> (thread, depth)
_held_guard = threading.Lock()


class DirectoryLocked(ConfigError):
    """Another run holds the output directory."""


def _cut(text: str, n: int = 200) -> str:
    return text if len(text) <= n else text[: n - 3] + "..."


def _describe(holder: dict[str, Any] | None) -> str:
    if not holder:
        return "a process that has not yet said who it is"
    return (f"pid {holder.get('pid')} on {holder.get('host')}, started {holder.get('started_utc')}: "
            f"{_cut(str(holder.get('command', '?')))}")


class OutputLock:
    """``with OutputLock(d):`` holds ``d`` exclusively, or raises :class:`DirectoryLocked` naming the holder.

    Re-entrant within one thread (a caller that holds the directory may call :func:`gripforce.sweep.sweep`
    into it); any other thread or process is refused at once, never kept waiting.
    """

    def __init__(self, directory: str | Path, command: str | None = None) -> None:
        self.dir = Path(directory)
        self.path = self.dir / LOCK_FILE
        self.command = command if command is not None else " ".join(sys.argv)
        self._fd: int | None = None
        self._key: tuple[int, int] | None = None

    def __enter__(self) -> OutputLock:
        st = os.stat(self.dir)
        key = (st.st_dev, st.st_ino)
        me = threading.get_ident()
        with _held_guard:
            if key in _held:
                owner, depth = _held[key]
                if owner != me:
                    raise DirectoryLocked(f"output directory {str(self.dir)!r} is in use by another sweep of this "
                                          f"process (pid {os.getpid()})")
                _held[key] = (owner, depth + 1)
                self._key = key
                return self
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            except OSError as exc:
                raise ConfigError(f"cannot create the lock file {str(self.path)!r}: {oserror_text(exc)}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise DirectoryLocked(f"output directory {str(self.dir)!r} is in use by another sweep: "
                                      f"{_describe(self._read_holder())}; wait for it to end or choose another "
                                      f"--out") from None
            except OSError as exc:
                os.close(fd)
                raise ConfigError(f"cannot lock {str(self.path)!r}: {oserror_text(exc)}") from None
            try:
                self._write_holder(fd)
            except OSError as exc:
                os.close(fd)  # closing releases the lock
                raise ConfigError(f"cannot write the lock file {str(self.path)!r}: {oserror_text(exc)}") from None
            self._fd = fd
            self._key = key
            _held[key] = (me, 1)
        return self

    def __exit__(self, *exc: object) -> None:
        with _held_guard:
            assert self._key is not None
            owner, depth = _held[self._key]
            if depth > 1:
                _held[self._key] = (owner, depth - 1)
                return
            del _held[self._key]
            if self._fd is not None:
                os.close(self._fd)  # releases the flock; the file (and the last holder's name) stays
                self._fd = None

    def _write_holder(self, fd: int) -> None:
        info = {"pid": os.getpid(), "host": socket.gethostname(), "command": _cut(self.command, 1000),
                "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
        data = (json.dumps(info) + "\n").encode()
        os.ftruncate(fd, 0)
        os.pwrite(fd, data, 0)

    def _read_holder(self) -> dict[str, Any] | None:
        """The holder's record; it may be a moment from being written, so try for up to 1 s."""
        deadline = time.monotonic() + 1.0
        while True:
            try:
                text = self.path.read_text()
                holder = json.loads(text)
                if isinstance(holder, dict):
                    return holder
            except (OSError, ValueError):
                pass
            if time.monotonic() > deadline:
                return None
            time.sleep(0.01)
