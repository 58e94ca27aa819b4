"""Short text and HTML views of results, for terminals and notebooks.

Every result class takes its ``__repr__`` (one or two lines: what ran, how it ended, the key numbers) and its
``_repr_html_`` (a header, a table of metrics and a small inline figure) from here:

- :class:`~gripforce.sim.results.SimulationResult`: :func:`simulation_repr`, :func:`simulation_html`;
- :class:`~gripforce.sim.results.BatchResult`: :func:`batch_repr`, :func:`batch_html`;
- :class:`~gripforce.sweep.SweepResult`: :func:`sweep_repr`, :func:`sweep_html`;
- :class:`~gripforce.identify.IdentificationResult`: :func:`identification_repr`, :func:`identification_html`;
- :class:`~gripforce.identify.LogIdentification`: :func:`log_identification_repr`, :func:`log_identification_html`;
- :class:`~gripforce.calibration.CalibrationResult`: :func:`calibration_repr`, :func:`calibration_html`.

The inline figure is a PNG (or, with ``figure="svg"``, an SVG) ``data:`` URI drawn on a
:class:`matplotlib.figure.Figure` without pyplot; without matplotlib a note replaces it. Importing this package
does not import matplotlib, and nothing here selects or switches matplotlib's backend.
"""

from gripforce.display.logs import (
    calibration_html,
    calibration_repr,
    log_identification_html,
    log_identification_repr,
)
from gripforce.display.results import (
    METRIC_UNITS,
    batch_html,
    batch_repr,
    identification_html,
    identification_repr,
    simulation_condition,
    simulation_html,
    simulation_repr,
    sweep_condition,
    sweep_html,
    sweep_repr,
)

__all__ = [
    "METRIC_UNITS",
    "batch_html",
    "batch_repr",
    "calibration_html",
    "calibration_repr",
    "identification_html",
    "identification_repr",
    "log_identification_html",
    "log_identification_repr",
    "simulation_condition",
    "simulation_html",
    "simulation_repr",
    "sweep_condition",
    "sweep_html",
    "sweep_repr",
]
