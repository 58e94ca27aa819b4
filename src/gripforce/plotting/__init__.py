"""Figures (requires matplotlib). The core library never imports this package.

Nothing here selects or switches matplotlib's backend: figures are :class:`matplotlib.figure.Figure` objects
made without pyplot (pyplot only for ``show=True``), saved with :meth:`~matplotlib.figure.Figure.savefig`. Every
entry point takes ``format`` (``"png"``, ``"svg"``, ``"pdf"``; default from the path's suffix) and ``dpi``
(default 300).
"""

from __future__ import annotations

from gripforce.plotting._common import DEFAULT_DPI, FORMATS
from gripforce.plotting.traces import plot_paper_figure, plot_result

__all__ = ["DEFAULT_DPI", "FORMATS", "plot_paper_figure", "plot_result"]
