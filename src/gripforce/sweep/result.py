"""A finished sweep: its table of cases, worst cases, summary and heatmaps."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from gripforce.sweep.summary import metric_name, summarize, worst_cases

__all__ = ["SweepResult"]


class SweepResult:
    """A finished sweep on disk: ``results.parquet``, ``manifest.json``, optional ``traces/``."""

    metric_name = staticmethod(metric_name)

    def __init__(self, out_dir: str | Path | None, spec: Any = None, manifest: Mapping[str, Any] | None = None,
                 frame: Any = None) -> None:
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.spec = spec
        if manifest is None and self.out_dir is not None:
            manifest = json.loads((self.out_dir / "manifest.json").read_text())
        self.manifest = dict(manifest or {})
        self._df = frame

    def to_dataframe(self) -> Any:
        """One row per case (pandas): inputs, seeds, metrics, identified parameters, termination."""
        if self._df is None:
            import pandas as pd

            self._df = pd.read_parquet(self.out_dir / "results.parquet")
        return self._df

    def worst(self, metric: str, n: int = 1) -> Any:
        """The ``n`` worst cases of each controller for ``metric`` (largest |value|; a case that did not
        complete, hence has no metric, is worse than any that did)."""
        return worst_cases(self.to_dataframe(), metric, n)

    def heatmap(self, metric: str, path: str | Path | None = None, **options: Any) -> Any:
        """A figure with one (k_w, b_w) panel per controller; saved to ``path`` if given (needs matplotlib).

        ``options`` (``threshold``, ``format``, ``dpi``, ``title``, ``show``) are those of
        :func:`gripforce.plotting.sweep.plot_heatmap`; the condition line comes from the manifest.
        """
        from gripforce.plotting.sweep import plot_sweep_heatmap

        return plot_sweep_heatmap(self, metric_name(metric), path, **options)

    def summary(self, thresholds: Mapping[str, float] | None = None) -> dict[str, Any]:
        """Per controller: completed count, percentiles and worst case of the key metrics, and threshold checks."""
        return summarize(self.to_dataframe(), thresholds or {})
