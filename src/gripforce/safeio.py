"""Files in and out without surprises: bounded reads of regular files, output paths checked before a run, and
writes that leave either the complete file or nothing.

Every failure is a :class:`~gripforce.errors.ConfigError` whose one-line message names the input (``--config``,
``--plot``, ...), the path (cut to 80 characters) and what was expected.
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
from collections.abc import Iterator
from pathlib import Path

from gripforce.errors import ConfigError, short_repr
from gripforce.limits import MAX_INPUT_FILE_BYTES

__all__ = ["atomic_path", "check_output_dir", "check_output_file", "check_path_text", "oserror_text",
           "read_input_file"]


def oserror_text(exc: OSError) -> str:
    """``strerror`` of an OSError, with a hint for a full disk."""
    if exc.errno == errno.ENOSPC:
        return "no space left on device"
    return exc.strerror or str(exc)


def check_path_text(path: object, what: str) -> str:
    """``path`` as text if it is a non-empty path that is valid UTF-8 (it is written into JSON and TOML files)."""
    if isinstance(path, Path):
        path = str(path)
    if not isinstance(path, str):
        raise ConfigError(f"{what}: expected a path, got {short_repr(path)}")
    if path == "":
        raise ConfigError(f"{what}: the path is empty")
    if "\0" in path:
        raise ConfigError(f"{what} {short_repr(path)}: a path cannot contain a NUL character")
    try:
        path.encode("utf-8")
    except UnicodeEncodeError:  # undecodable bytes from argv arrive as lone surrogates
        raise ConfigError(f"{what} {short_repr(path)}: the path is not valid UTF-8") from None
    return path


def read_input_file(path: object, what: str, max_bytes: int = MAX_INPUT_FILE_BYTES) -> bytes:
    """The bytes of a regular file of at most ``max_bytes``.

    Devices (``/dev/zero``), FIFOs and directories are refused before anything is read: the file is opened
    without blocking (a FIFO without a writer would block for ever) and checked with ``fstat``, then read with a
    bound, so a file that grows while it is read cannot exhaust memory either.
    """
    text = check_path_text(path, what)
    try:
        fd = os.open(text, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise ConfigError(f"cannot read {what} {short_repr(text)}: {oserror_text(exc)}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = "a directory" if stat.S_ISDIR(st.st_mode) else "not a regular file"
            raise ConfigError(f"{what} {short_repr(text)}: {kind}; expected a regular file")
        if st.st_size > max_bytes:
            raise ConfigError(f"{what} {short_repr(text)}: {st.st_size:,} bytes; at most {max_bytes:,} accepted")
        chunks = []
        total = 0
        while True:
            block = os.read(fd, 1 << 20)
            if not block:
                break
            total += len(block)
            if total > max_bytes:
                raise ConfigError(f"{what} {short_repr(text)}: more than {max_bytes:,} bytes")
            chunks.append(block)
        return b"".join(chunks)
    except OSError as exc:
        raise ConfigError(f"cannot read {what} {short_repr(text)}: {oserror_text(exc)}") from None
    finally:
        os.close(fd)


def _probe_dir(d: Path, what: str, shown: str) -> None:
    """Create and remove a file in ``d``: the only test that also holds for root and read-only mounts."""
    probe = d / f".gripforce-write-test-{os.getpid()}"
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ConfigError(f"{what} {shown} is not writable: cannot create a file in {short_repr(str(d))}: "
                          f"{oserror_text(exc)}") from None


def check_output_dir(path: object, what: str = "--out") -> Path:
    """Create the directory ``path`` if needed and check that a file can be written into it."""
    text = check_path_text(path, what)
    shown = short_repr(text)
    d = Path(text)
    if d.is_symlink() and not d.exists():
        raise ConfigError(f"{what} {shown}: a dangling symbolic link")
    if d.exists() and not d.is_dir():
        raise ConfigError(f"{what} {shown}: exists and is not a directory")
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{what} {shown} is not writable: cannot create the directory: {oserror_text(exc)}"
                          ) from None
    _probe_dir(d, what, shown)
    return d


def check_output_file(path: object, what: str, suffixes: tuple[str, ...] | None = None) -> Path:
    """Check, before a run, that the file ``path`` can be written: its directory exists and is writable, the
    path is not a directory nor a dangling symbolic link, and (if ``suffixes`` is given) its suffix is one of
    them."""
    text = check_path_text(path, what)
    shown = short_repr(text)
    p = Path(text)
    if suffixes is not None and p.suffix.lower() not in suffixes:
        raise ConfigError(f"{what} {shown}: unknown file format {p.suffix or '(no suffix)'!r}; "
                          f"use one of {', '.join(suffixes)}")
    if p.is_symlink() and not p.exists():
        raise ConfigError(f"{what} {shown}: a dangling symbolic link")
    if p.is_dir():
        raise ConfigError(f"{what} {shown}: is a directory; expected a file name")
    if p.exists() and not p.is_file():
        raise ConfigError(f"{what} {shown}: exists and is not a regular file")
    parent = p.parent
    if not parent.is_dir():
        raise ConfigError(f"{what} {shown}: directory {short_repr(str(parent))} does not exist")
    _probe_dir(parent, what, shown)
    if p.exists():
        try:  # an existing read-only file (root may still replace it: rename needs the directory only)
            with open(p, "ab"):
                pass
        except OSError as exc:
            raise ConfigError(f"{what} {shown}: cannot be overwritten: {oserror_text(exc)}") from None
    return p


@contextlib.contextmanager
def atomic_path(path: str | Path, what: str) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` (same suffix, so writers infer the format); on success it is
    renamed onto ``path``, on any failure removed, so a full disk never leaves a truncated or 0-byte file.

    An OSError while writing becomes a :class:`ConfigError` naming ``what`` and the path.
    """
    p = Path(path)
    tmp = p.with_name(f".{p.stem}.tmp-{os.getpid()}{p.suffix}")
    try:
        yield tmp
        os.replace(tmp, p)
    except OSError as exc:
        raise ConfigError(f"cannot write {what} {short_repr(str(p))}: {oserror_text(exc)}") from None
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink()
