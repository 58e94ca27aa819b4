"""Progress of a sweep: through ``tqdm.auto`` when tqdm is installed (a widget in Jupyter, a bar on a terminal),
else a one-line bar of its own on stderr. Either is silent unless asked for: by default only on a terminal or in
a notebook, so a piped or logged stderr gets no carriage returns.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any

__all__ = ["Progress", "default_enabled", "progress_bar"]


def _in_notebook() -> bool:
    """True inside a Jupyter kernel (where stderr is not a terminal, yet a widget shows)."""
    ipy = sys.modules.get("IPython")
    if ipy is None:
        return False
    try:
        shell = ipy.get_ipython()
    except Exception:  # an IPython too old or half-imported: no notebook we can draw in
        return False
    return shell is not None and "IPKernelApp" in getattr(shell, "config", {})


def default_enabled() -> bool:
    """Whether a bar is shown when the caller does not say: on a terminal or in a notebook."""
    try:
        tty = sys.stderr.isatty()
    except (AttributeError, ValueError):  # a replaced or closed stderr
        tty = False
    return tty or _in_notebook()


class Progress:
    """A one-line progress bar on stderr: cases done, cases per second, ETA."""

    def __init__(self, total: int, done: int = 0, enabled: bool = True, stream: Any = None) -> None:
        self.stream = stream or sys.stderr
        self.total = total
        self.done = done
        self.start_done = done
        self.t0 = time.perf_counter()
        self.enabled = enabled
        self._last = 0.0
        self._draw(force=True)

    def update(self, n: int) -> None:
        self.done += n
        self._draw()

    def _draw(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self._last < 0.2 and self.done < self.total:
            return
        self._last = now
        dt = now - self.t0
        rate = (self.done - self.start_done) / dt if dt > 0 else 0.0
        left = self.total - self.done
        eta = left / rate if rate > 0 else math.nan
        frac = self.done / self.total if self.total else 1.0
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        eta_s = "--:--" if not math.isfinite(eta) else time.strftime("%H:%M:%S", time.gmtime(eta))
        self.stream.write(f"\r[{bar}] {self.done}/{self.total} cases  {rate:7.1f} cases/s  ETA {eta_s} ")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self._draw(force=True)
            self.stream.write("\n")
            self.stream.flush()


class _Tqdm:
    """:class:`Progress`'s interface over a ``tqdm.auto`` bar."""

    def __init__(self, bar: Any) -> None:
        self.bar = bar

    def update(self, n: int) -> None:
        self.bar.update(n)

    def close(self) -> None:
        self.bar.close()


def progress_bar(total: int, done: int = 0, enabled: bool = True, stream: Any = None) -> Progress | _Tqdm:
    """A bar for ``total`` cases of which ``done`` are already on disk: tqdm's if installed, else :class:`Progress`.

    ``stream`` forces the built-in bar onto that stream (tests and callers that capture the output).
    """
    if enabled and stream is None:
        try:
            from tqdm.auto import tqdm
        except ImportError:
            pass
        else:
            return _Tqdm(tqdm(total=total, initial=done, unit="case", desc="sweep", file=sys.stderr,
                              dynamic_ncols=True, smoothing=0.1))
    return Progress(total, done, enabled=enabled, stream=stream)
