"""``gripforce app``: an interactive tuning page served by a local Bokeh server (issue #17).

The page is generated, not written by hand: its controls come from the scenario's sections (every
:class:`gripforce.params.Params` dataclass the :class:`~gripforce.scenario.Scenario` holds) and from the registry's
controllers and estimators with their configuration dataclasses, so a new section, field or algorithm appears
without editing the page. Every typed value goes through the same checks as a scenario file.

Modules: :mod:`~gripforce.app.fields` (the controls as data, with the checks and slider scales),
:mod:`~gripforce.app.setting` (one setting: scenario and noise stream, its TOML and its ``gripforce simulate``
command line), :mod:`~gripforce.app.run` (one compiled run, timed, and the plotted estimates' truth),
:mod:`~gripforce.app.decimate` (traces reduced to what a plot's pixels show), :mod:`~gripforce.app.sweepview`
(a sweep's results as heatmap cells, and the scenario of any case). These need no Bokeh; the page
(:mod:`~gripforce.app.page`, :mod:`~gripforce.app.widgets`, :mod:`~gripforce.app.plots`,
:mod:`~gripforce.app.robust`) and the server (:mod:`~gripforce.app.server`) need the ``app`` extra.
"""

__all__: list[str] = []
