"""TOML scenarios: a system, a supervisor and a run (or a sweep), validated before any work.

A scenario file names what to simulate without writing Python::

    [system]
    case = "lorenz"              # or "pendulum"; or factory = "mypkg.models:make_system"
    disturbed = false            # the case's disturbance (9) / d = 0.05 sin(0.3 t)
    # [system.params]            # keyword arguments of the case function or the factory

    [supervisor]
    kind = "hysteresis"          # "hysteresis" (eq. 7), "dwell" (eq. 3) or "fixed"
    entry_ratio = 0.99           # χ_q = r Δ_{q+1}; or entry = [χ_0, ...]
    # levels = [0.1, 1.0, 5.0]   # default: the case's partition
    # modes = ["no_control", "linear", "cancellation", "no_control"]
    # dwell = 0.01               # kind = "dwell": a constant or [T_0, ..., T_M]
    # mode = "linear"            # kind = "fixed"

    [run]
    x0 = [0.1, 0.0, 0.0, -1.0, 1.0, -1.0]   # default: the case's (Lorenz: eq. 7)
    t_span = [0.0, 30.0]
    engine = "numba"
    [run.options]                # any option of simulate(): rtol, atol, max_step, ...
    rtol = 1e-9
    atol = 1e-12

    # [sweep]                    # optional: many initial states instead of one run
    # runs = 1000
    # low = [0.1, 0.0, 0.0, -15.0, -15.0, -15.0]   # x0 uniform in the box [low, high]
    # high = [0.1, 0.0, 0.0, 15.0, 15.0, 15.0]
    # seed = 0
    # entry_ratios = [0.95, 0.99]  # one supervisor per ratio (kind hysteresis / dwell)
    # chunk = 256
    # store = "out.zarr"         # resumable Zarr store

:func:`load_scenario` reads and validates a file (pydantic models; unknown keys are
errors), :func:`build_scenario` turns it into the library's objects and
:func:`run_scenario` runs it.  Every mistake is a :class:`~supervisory.ConfigError`
naming the key, e.g. ``scenario.supervisor.levels[1]``.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Optional, Union

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from .errors import ConfigError

__all__ = ["Scenario", "BuiltScenario", "load_scenario", "build_scenario", "run_scenario"]

Scalar = Union[bool, int, float, str]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class SystemSection(_Model):
    case: Optional[Literal["lorenz", "pendulum"]] = None
    factory: Optional[str] = Field(None, description="'module:function' returning a SwitchedSystem")
    disturbed: Optional[bool] = None
    params: dict[str, Scalar] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _one_source(self):
        if (self.case is None) == (self.factory is None):
            raise ValueError("give exactly one of 'case' and 'factory'")
        if self.factory is not None and ":" not in self.factory:
            raise ValueError("'factory' must read 'module:function'")
        return self


class SupervisorSection(_Model):
    kind: Literal["hysteresis", "dwell", "fixed"]
    levels: Optional[list[float]] = None
    modes: Optional[list[str]] = None
    entry_ratio: Optional[float] = None
    entry: Optional[list[float]] = None
    dwell: Optional[Union[float, list[float]]] = None
    mode: Optional[str] = None

    @model_validator(mode="after")
    def _consistent(self):
        if self.entry_ratio is not None and self.entry is not None:
            raise ValueError("give 'entry_ratio' or 'entry', not both")
        if self.kind == "fixed":
            if self.mode is None:
                raise ValueError("kind 'fixed' needs 'mode'")
            extra = [k for k in ("levels", "modes", "entry_ratio", "entry", "dwell") if getattr(self, k) is not None]
            if extra:
                raise ValueError(f"kind 'fixed' takes only 'mode', not {extra}")
        else:
            if self.mode is not None:
                raise ValueError(f"'mode' is for kind 'fixed', not {self.kind!r}")
            if (self.levels is None) != (self.modes is None):
                raise ValueError("give 'levels' and 'modes' together (or neither: the case's partition)")
            if self.kind == "hysteresis" and self.dwell is not None:
                raise ValueError("'dwell' is for kind 'dwell'")
        return self


class RunSection(_Model):
    x0: Optional[list[float]] = None
    t_span: tuple[float, float] = (0.0, 30.0)
    engine: Literal["scipy", "numba"] = "scipy"
    method: str = "DOP853"
    options: dict[str, Optional[Union[Scalar, list[float]]]] = Field(default_factory=dict)


class SweepSection(_Model):
    runs: int = Field(..., ge=1)
    low: list[float]
    high: list[float]
    seed: int = 0
    entry_ratios: Optional[list[float]] = None
    chunk: int = Field(256, ge=1)
    store: Optional[str] = None

    @model_validator(mode="after")
    def _box(self):
        if len(self.low) != len(self.high):
            raise ValueError("'low' and 'high' must have the same length")
        for i, (a, b) in enumerate(zip(self.low, self.high)):
            if not a <= b:
                raise ValueError(f"low[{i}] = {a} must not exceed high[{i}] = {b}")
        return self


class Scenario(_Model):
    """A validated scenario (the parsed TOML file)."""

    name: Optional[str] = None
    system: SystemSection
    supervisor: SupervisorSection
    run: RunSection = Field(default_factory=RunSection)
    sweep: Optional[SweepSection] = None


def _field(loc) -> str:
    out = "scenario"
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else f".{part}"
    return out


def load_scenario(source: Union[str, Path, dict]) -> Scenario:
    """Read and validate a scenario: a path to a TOML file, TOML text, or an already parsed dict.

    Raises
    ------
    ConfigError
        Unreadable file, invalid TOML, unknown key or invalid value (the field names the key).
    """
    import tomllib

    if isinstance(source, dict):
        data = source
    else:
        text = None
        if isinstance(source, Path) or (isinstance(source, str) and "\n" not in source and "=" not in source):
            p = Path(source)
            try:
                text = p.read_text(encoding="utf-8")
            except OSError as exc:
                raise ConfigError("scenario", f"cannot read {str(p)!r}: {exc.strerror or exc}") from None
        elif isinstance(source, str):
            text = source
        else:
            raise ConfigError("scenario", f"must be a path, TOML text or a dict, got {type(source).__name__}")
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError("scenario", f"invalid TOML: {exc}") from None
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        msg = err["msg"].removeprefix("Value error, ")
        raise ConfigError(_field(err["loc"]), msg) from None


@dataclass(frozen=True)
class BuiltScenario:
    """The library objects of a scenario.

    ``supervisors`` maps a name to a supervisor (one entry for a single run; one per
    ``sweep.entry_ratios`` entry for a sweep); ``x0s`` is ``None`` for a single run.
    """

    scenario: Scenario
    system: Any
    supervisors: dict
    x0: Any
    x0s: Any
    t_span: tuple[float, float]
    options: dict


def _case_defaults(case: str):
    if case == "lorenz":
        from .cases import lorenz as C

        return C, C.initial_state("ic7"), C.DEFAULT_ENTRY_RATIO
    from .cases import pendulum as C

    return C, C.X0, C.DEFAULT_ENTRY_RATIO


def _system(sec: SystemSection):
    from .system import SwitchedSystem

    params = dict(sec.params)
    if sec.disturbed is not None:
        params["disturbed"] = sec.disturbed
    if sec.case is not None:
        C, _, _ = _case_defaults(sec.case)
        make = C.lorenz_system if sec.case == "lorenz" else C.pendulum_system
        known = set(C.PARAMS) if sec.case == "lorenz" else {"omega", "amplitude", "frequency"}
        unknown = sorted(set(sec.params) - known)
        if unknown:
            raise ConfigError(f"scenario.system.params.{unknown[0]}",
                              f"not a parameter of the {sec.case} case; known: {sorted(known)}")
        label = f"scenario.system (case {sec.case!r})"
    else:
        mod_name, _, fn_name = sec.factory.partition(":")
        try:
            make = getattr(importlib.import_module(mod_name), fn_name)
        except (ImportError, AttributeError) as exc:
            raise ConfigError("scenario.system.factory", f"cannot import {sec.factory!r}: {exc}") from None
        label = f"scenario.system.factory {sec.factory!r}"
    try:
        system = make(**params)
    except TypeError as exc:
        raise ConfigError("scenario.system.params", f"{label} does not take these parameters: {exc}") from None
    if not isinstance(system, SwitchedSystem):
        raise ConfigError("scenario.system.factory", f"must return a SwitchedSystem, got {type(system).__name__}")
    return system


def _supervisor(sec: SupervisorSection, case: str | None, entry_ratio=None):
    from .partition import Partition
    from .supervisors import DwellTimeSupervisor, FixedMode, HysteresisSupervisor

    if sec.kind == "fixed":
        return FixedMode(sec.mode)
    if sec.levels is not None:
        levels, modes = sec.levels, sec.modes
    elif case is not None:
        C, _, _ = _case_defaults(case)
        levels, modes = C.LEVELS, C.INTERVAL_MODES
    else:
        raise ConfigError("scenario.supervisor.levels", "a system from a factory needs 'levels' and 'modes'")
    if entry_ratio is not None:
        entry = entry_ratio
    elif sec.entry is not None:
        entry = sec.entry
    elif sec.entry_ratio is not None:
        entry = sec.entry_ratio
    else:
        entry = _case_defaults(case)[2] if case is not None else 0.99
    try:
        part = Partition(levels, modes, entry=entry)
    except ConfigError as exc:
        raise ConfigError(_scenario_key(exc.field, {}), exc.reason) from None
    if sec.kind == "hysteresis":
        return HysteresisSupervisor(part)
    if sec.dwell is None:
        if case == "pendulum":
            from .cases import pendulum as P

            return DwellTimeSupervisor(part, P.T_MIN)
        raise ConfigError("scenario.supervisor.dwell", "kind 'dwell' needs 'dwell' (a constant or a list)")
    return DwellTimeSupervisor(part, sec.dwell)


def _scenario_key(field: str, options: dict) -> str:
    """The scenario key behind a field named by :func:`simulate`'s checks (``rtol`` → ``scenario.run.options.rtol``)."""
    top = field.split("[")[0].split(".")[0]
    if top in options:
        return f"scenario.run.options.{field}"
    if top in ("x0", "t_span"):
        return f"scenario.run.{field}"
    if top == "partition":
        return f"scenario.supervisor.{field.split('.', 1)[1]}" if "." in field else "scenario.supervisor"
    return field


def build_scenario(scn: Scenario) -> BuiltScenario:
    """The system, supervisor(s), initial state(s), horizon and options of ``scn`` (all validated).

    Raises
    ------
    ConfigError
        Anything the library's constructors or :func:`supervisory.simulate`'s checks
        reject, named by the scenario key where it comes from.
    """
    import numpy as np

    from .engine.problem import prepare

    system = _system(scn.system)
    case = scn.system.case
    if scn.run.x0 is not None:
        x0 = np.asarray(scn.run.x0, dtype=float)
    elif case is not None:
        x0 = np.asarray(_case_defaults(case)[1], dtype=float)
    else:
        raise ConfigError("scenario.run.x0", "a system from a factory needs 'x0'")
    if x0.shape != (system.n_state,):
        raise ConfigError("scenario.run.x0", f"must have {system.n_state} entries, got {x0.shape[0]}")
    sw = scn.sweep
    if sw is not None and sw.entry_ratios is not None:
        if scn.supervisor.kind == "fixed":
            raise ConfigError("scenario.sweep.entry_ratios", "a fixed mode has no entry levels")
        sups = {f"r={r:g}": _supervisor(scn.supervisor, case, r) for r in sw.entry_ratios}
    else:
        sups = {scn.supervisor.kind: _supervisor(scn.supervisor, case)}
    options = dict(scn.run.options)
    x0s = None
    if sw is not None:
        if len(sw.low) != system.n_state:
            raise ConfigError("scenario.sweep.low", f"must have {system.n_state} entries, got {len(sw.low)}")
        rng = np.random.default_rng(sw.seed)
        x0s = rng.uniform(np.asarray(sw.low), np.asarray(sw.high), (sw.runs, system.n_state))
    for name, sup in sups.items():
        try:
            prepare(system, sup, x0, scn.run.t_span, {**options, **({"keep_log": False, "n_samples": 0}
                                                                      if sw is not None else {})})
        except ConfigError as exc:
            raise ConfigError(_scenario_key(exc.field, options), exc.reason) from None
    return BuiltScenario(scenario=scn, system=system, supervisors=sups, x0=x0, x0s=x0s,
                         t_span=tuple(float(v) for v in scn.run.t_span), options=options)


def run_scenario(scn: Union[Scenario, BuiltScenario, str, Path], client=None, progress=None):
    """Run a scenario: one :func:`supervisory.simulate` run, or a :func:`supervisory.sweep`.

    Returns a :class:`~supervisory.SimulationResult` (no ``[sweep]`` section) or a
    :class:`~supervisory.sweep.SweepResult`.
    """
    if isinstance(scn, (str, Path)):
        scn = load_scenario(scn)
    b = scn if isinstance(scn, BuiltScenario) else build_scenario(scn)
    s = b.scenario
    if s.sweep is None:
        from .simulate import simulate

        (sup,) = b.supervisors.values()
        return simulate(b.system, sup, b.x0, b.t_span, engine=s.run.engine, method=s.run.method, **b.options)
    from .sweep import sweep

    return sweep(b.system, b.supervisors, b.x0s, b.t_span, chunk=s.sweep.chunk, store=s.sweep.store,
                 client=client, engine=s.run.engine, method=s.run.method, progress=progress, **b.options)
