"""supervisory: design, simulate and certify supervisory switching control.

Implements the dwell-time (eq. 3) and hysteresis (eq. 7) supervisors of Efimov,
Panteley & Loría, "Robust output stabilization: improving performance via
supervisory control", with exact event-driven simulation.
"""

from __future__ import annotations

from .check import LogCheck, check_switch_log
from .errors import ConfigError, SimulationError, SupervisoryError
from .partition import Partition
from .result import SimulationResult, Status, SwitchLog
from .simulate import simulate
from .supervisors import DwellTimeSupervisor, FixedMode, HysteresisSupervisor, Supervisor
from .system import Mode, SwitchedSystem, closed_loop

__version__ = "0.1.0"

__all__ = [
    "ConfigError",
    "DwellTimeSupervisor",
    "FixedMode",
    "HysteresisSupervisor",
    "LogCheck",
    "Mode",
    "Partition",
    "SimulationError",
    "SimulationResult",
    "Status",
    "Supervisor",
    "SupervisoryError",
    "SwitchLog",
    "SwitchedSystem",
    "check_switch_log",
    "closed_loop",
    "simulate",
    "simulate_batch",
    "__version__",
]


def __getattr__(name):
    # heavy or optional parts are imported on first use
    if name == "simulate_batch":
        from .batch import simulate_batch

        return simulate_batch
    raise AttributeError(f"module 'supervisory' has no attribute {name!r}")
