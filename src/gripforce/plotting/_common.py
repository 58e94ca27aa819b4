"""What every gripforce figure shares: the print style, figure creation, saving, and the held-input drawing.

Figures are :class:`matplotlib.figure.Figure` objects made without pyplot, so that drawing and saving them never
selects, switches or even resolves matplotlib's backend: a Jupyter inline backend keeps working, and a headless
machine writes files with whatever backend is configured. Only ``show=True`` goes through pyplot.
"""

from __future__ import annotations

import base64
import contextlib
import io
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import rc_context
from matplotlib.backend_bases import FigureCanvasBase
from matplotlib.figure import Figure

from gripforce.errors import ConfigError, ParameterError

__all__ = ["DEFAULT_DPI", "FORMATS", "draw_held", "figure_data_uri", "finish", "new_figure", "resolve_format",
           "style"]

FORMATS = ("png", "svg", "pdf")
"""The output formats every plotting entry point offers (others matplotlib writes follow from a path suffix)."""
DEFAULT_DPI = 300.0
"""Resolution of raster output [dots per inch]: print quality at the figure's size."""

# Sized for a printed page: a two-column figure is about 7 in wide, so 8 pt text stays readable at 1:1.
_STYLE: dict[Any, Any] = {  # keys: rcParams names (matplotlib types them as a Literal)
    "font.size": 8.0,
    "axes.titlesize": 8.0,
    "axes.labelsize": 8.0,
    "xtick.labelsize": 7.0,
    "ytick.labelsize": 7.0,
    "legend.fontsize": 7.0,
    "figure.titlesize": 9.0,
    "axes.linewidth": 0.6,
    "lines.linewidth": 0.9,
    "grid.linewidth": 0.4,
    "grid.alpha": 0.35,
    "legend.framealpha": 0.85,
    "svg.fonttype": "none",  # text stays text in SVG (searchable, editable)
    "svg.hashsalt": "gripforce",  # fixed clip-path ids: the same figure gives the same SVG bytes
    "pdf.fonttype": 42,  # TrueType in PDF: what journals ask for instead of Type 3
}
# Without these keys SVG and PDF embed the time of writing: the same run would give different bytes.
_METADATA = {"svg": {"Date": None}, "pdf": {"CreationDate": None}}


@contextlib.contextmanager
def style() -> Iterator[None]:
    """The figures' print style, for the duration of the block only (the user's rcParams are left alone)."""
    with rc_context(_STYLE):
        yield


def new_figure(figsize: tuple[float, float], show: bool = False) -> Figure:
    """A constrained-layout figure: a plain :class:`~matplotlib.figure.Figure`, or a pyplot one if ``show``."""
    if show:
        import matplotlib.pyplot as plt

        return plt.figure(figsize=figsize, layout="constrained")
    return Figure(figsize=figsize, layout="constrained")


def resolve_format(path: str | Path | None, format: str | None) -> str:
    """The output format: ``format`` if given, else the path's suffix, else ``"png"``.

    Raises
    ------
    ConfigError
        If ``format`` is not one of :data:`FORMATS`, if the suffix names a format matplotlib cannot write, or if
        both are given and disagree.
    """
    suffix = Path(path).suffix.lower().lstrip(".") if path is not None else ""
    writable = FigureCanvasBase.get_supported_filetypes()
    if format is not None:
        fmt = str(format).lower()
        if fmt not in FORMATS:
            raise ConfigError(f"figure format {format!r} is not supported; valid: {', '.join(FORMATS)}")
        if suffix in writable and suffix != fmt:
            raise ConfigError(f"figure path {str(path)!r} has suffix .{suffix} but the format is {fmt!r}")
        return fmt
    if not suffix:
        return "png"
    if suffix not in writable:
        raise ConfigError(f"figure path {str(path)!r}: unknown image format .{suffix}; "
                          f"use one of {', '.join(sorted(writable))}")
    return suffix


def _check_dpi(dpi: float) -> float:
    if isinstance(dpi, bool) or not isinstance(dpi, (int, float)) or not (math.isfinite(dpi) and dpi > 0):
        raise ParameterError("dpi", dpi, "(0, inf) dots per inch")
    return float(dpi)


def finish(fig: Figure, path: str | Path | None, format: str | None, dpi: float, show: bool) -> Figure:
    """Save ``fig`` to ``path`` (if given) in the resolved format, show it through pyplot if ``show``."""
    fmt = resolve_format(path, format)
    d = _check_dpi(dpi)
    if path is not None:
        with style():
            fig.savefig(path, format=fmt, dpi=d, metadata=_METADATA.get(fmt))
    if show:
        import matplotlib.pyplot as plt

        plt.show()
    return fig


def figure_data_uri(fig: Figure, format: str = "png", dpi: float = 96.0) -> str:
    """``fig`` rendered into a ``data:`` URI (PNG or SVG), for inline HTML."""
    if format not in ("png", "svg"):
        raise ConfigError(f"inline figure format must be 'png' or 'svg', got {format!r}")
    buf = io.BytesIO()
    with style():
        fig.savefig(buf, format=format, dpi=_check_dpi(dpi), metadata=_METADATA.get(format))
    mime = "image/png" if format == "png" else "image/svg+xml"
    return f"data:{mime};base64,{base64.b64encode(buf.getvalue()).decode('ascii')}"


def draw_held(ax: Any, t: np.ndarray, u: np.ndarray, Ts: float, *, color: str = "C3", label: str = "u",
              max_bins: int = 400) -> str:
    """Draw a zero-order-held signal: steps if few samples, else its range and mean per time bin.

    ``u[k]`` is held over ``[t[k], t[k] + Ts)``. With at most ``2 * max_bins`` samples the steps themselves
    are drawn (``drawstyle="steps-post"``, the last one held to ``t[-1] + Ts``). With more, a line per sample
    would print as a solid band; instead each bin of ``m = ceil(n / max_bins)`` samples shows the range
    ``[min, max]`` of ``u`` (shaded) and its mean (a line through the bin centres), and the legend names the bin
    length. NaN samples
    (after a run stopped) are left out.
    """
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    ok = np.isfinite(u)
    t, u = t[ok], u[ok]
    if u.size == 0:
        return "no samples"
    if u.size <= 2 * max_bins:
        ax.plot(np.append(t, t[-1] + Ts), np.append(u, u[-1]), drawstyle="steps-post", color=color, lw=0.7,
                label=label)
        return f"{label} held over each sample period"
    m = math.ceil(u.size / max_bins)
    starts = np.arange(0, u.size, m)
    edges = np.append(t[starts], t[-1] + Ts)
    lo = np.minimum.reduceat(u, starts)
    hi = np.maximum.reduceat(u, starts)
    mean = np.add.reduceat(u, starts) / np.diff(np.append(starts, u.size))
    bin_ms = m * Ts * 1e3
    ax.stairs(hi, edges, baseline=lo, fill=True, color=color, alpha=0.25, lw=0, label=f"{label}: range per bin")
    # The means as a line through the bin centres: as stairs, the bin-to-bin jitter of a chattering input's
    # mean prints as a comb of ticks.
    ax.plot(0.5 * (edges[:-1] + edges[1:]), mean, color=color, lw=0.8, label=f"{label}: mean per bin")
    return f"shaded: range of {label} in each {bin_ms:.3g} ms; line: its mean"
