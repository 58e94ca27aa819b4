"""Scenarios: everything that defines one simulated experiment, and the TOML files that hold them.

A scenario file has one table per section (``[gripper]``, ``[workpiece]``, ``[controller]`` with
``[controller."<name>"]``, ``[estimator]``, ``[protocol]``, ``[sensor]``, ``[simulation]``, and ``[grasp]`` for
the grasp protocol), each with exactly
the field names of its dataclass. Unknown tables or keys, wrong types and values outside their domains are
errors that name the field, its value and the valid range.
"""

from gripforce.scenario.grasp import Grasp
from gripforce.scenario.load import load_scenario, scenario_from_dict
from gripforce.scenario.toml import (
    BASE_TABLES,
    check_writable_dir,
    dump_toml,
    from_table,
    json_safe,
    load_tables,
    read_toml,
    replace_checked,
)
from gripforce.scenario.types import PLANTS, Protocol, Scenario, Sensor, SimulationConfig, check_phases

__all__ = [
    "BASE_TABLES",
    "PLANTS",
    "Grasp",
    "Protocol",
    "Scenario",
    "Sensor",
    "SimulationConfig",
    "check_phases",
    "check_writable_dir",
    "dump_toml",
    "from_table",
    "json_safe",
    "load_scenario",
    "load_tables",
    "read_toml",
    "replace_checked",
    "scenario_from_dict",
]
