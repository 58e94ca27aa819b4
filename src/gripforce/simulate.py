"""The simulation API in one place: scenarios, ``simulate``, batch simulation, results and the real-time runner.

The default scenario is the spec's protocol (§6): a 1 s identification multisine in open loop with the
estimator adapting, then a 1 s, 10 N force step with the estimates frozen. The pieces live in
:mod:`gripforce.scenario` (scenario types and files) and :mod:`gripforce.sim` (engine, packing, protocols,
results, runner); this module gathers them for users.
"""

from gripforce.scenario import Grasp, Protocol, Scenario, Sensor, SimulationConfig, load_scenario, scenario_from_dict
from gripforce.sim.batch import simulate, simulate_batch
from gripforce.sim.case import pack_algorithms, pack_batch
from gripforce.sim.protocol import MULTISINE_FREQS_HZ, ProtocolArrays, multisine, prbs, protocol_arrays
from gripforce.sim.results import BatchResult, SimulationResult
from gripforce.sim.runner import Runner

__all__ = [
    "MULTISINE_FREQS_HZ",
    "BatchResult",
    "Grasp",
    "Protocol",
    "ProtocolArrays",
    "Runner",
    "Scenario",
    "Sensor",
    "SimulationConfig",
    "SimulationResult",
    "load_scenario",
    "multisine",
    "pack_algorithms",
    "pack_batch",
    "prbs",
    "protocol_arrays",
    "scenario_from_dict",
    "simulate",
    "simulate_batch",
]
