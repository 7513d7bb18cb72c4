"""supervisory: design, simulate and certify supervisory switching control.

Implements the dwell-time (eq. 3) and hysteresis (eq. 7) supervisors of Efimov,
Panteley & Loría, "Robust output stabilization: improving performance via
supervisory control", with exact event-driven simulation.
"""

from __future__ import annotations

from .core.check import LogCheck, check_switch_log
from .errors import ConfigError, Interrupted, SimulationError, SupervisoryError
from .core.partition import Partition
from .core.result import SimulationResult, Status, SwitchLog
from .core.sampled import SampledSupervisor
from .simulation import simulate
from .core.supervisors import DwellTimeSupervisor, FixedMode, HysteresisSupervisor, Supervisor
from .core.system import Mode, SwitchedSystem, closed_loop

__version__ = "0.1.0"

__all__ = [
    "ConfigError",
    "DwellTimeSupervisor",
    "FixedMode",
    "HysteresisSupervisor",
    "Interrupted",
    "LogCheck",
    "Mode",
    "Partition",
    "SampledSupervisor",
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


_LAZY = {
    "simulate_batch": "scale.batch",
    "BatchResult": "scale.batch",
    "sweep": "scale.sweeps",
    "SweepResult": "scale.sweeps",
    **{n: "io.scenario_schema" for n in ("Scenario", "load_scenario")},
    **{n: "io.scenario" for n in ("build_scenario", "run_scenario")},
    **{n: "analysis.estimates" for n in ("KLBound", "ExponentialKL")},
    **{n: "analysis.gains" for n in ("Gain", "LinearGain", "PowerGain", "SNorm", "lure_gain")},
    "partition_from_bounds": "analysis.levels",
    "DwellTimeFunction": "analysis.dwell",
    "check_assumption2": "analysis.assumption2",
    **{n: "analysis.theorems" for n in ("theorem1_bound", "theorem2_bound", "corollary1_time", "corollary3_time")},
    **{n: "analysis.certificates" for n in ("certify", "certify_sampled")},
    **{n: "analysis.observers" for n in ("lyapunov_certificate", "solve_lmi9", "lure_family", "pendulum_family")},
    "fit_exponential_envelope": "analysis.empirical",
    **{n: "scale.sensitivity" for n in ("perturbation_ensemble", "perturbed_states", "Ensemble", "MetricSpread")},
    **{n: "analysis.design" for n in ("optimal_switching_level", "certified_levels", "design_partition")},
    **{n: "paper.report" for n in ("analyze_case", "render")},
    **{n: "models" for n in ("linear_family", "symbolic_family", "LinearPlant", "StateFeedback", "OutputFeedback",
                             "DynamicController", "ObserverGain", "system_from_table")},
}

__all__ += sorted(n for n in _LAZY if n not in __all__)


def __getattr__(name):
    # heavier parts (numba batches, the analysis toolkit) are imported on first use
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'supervisory' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(f".{mod}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
