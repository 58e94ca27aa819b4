"""Simulation: the compiled engine, packing, protocols, results and the real-time runner.

- :mod:`gripforce.sim.engine` — the sampled-data time loop over a batch of cases.
- :mod:`gripforce.sim.case` — scenarios packed into the engine's typed :class:`~gripforce.sim.engine.Batch`.
- :mod:`gripforce.sim.protocol` — the protocol sampled at the controller's period.
- :mod:`gripforce.sim.sample` and :mod:`gripforce.sim.board` — one controller sample, as simulated and as run
  on a board.
- :mod:`gripforce.sim.runner` — :class:`~gripforce.sim.runner.Runner`, the real-time loop.
- :mod:`gripforce.sim.results` — :class:`~gripforce.sim.results.SimulationResult` and batch results.
"""

from gripforce.sim.batch import simulate, simulate_batch
from gripforce.sim.results import BatchResult, SimulationResult
from gripforce.sim.runner import Runner

__all__ = ["BatchResult", "Runner", "SimulationResult", "simulate", "simulate_batch"]
