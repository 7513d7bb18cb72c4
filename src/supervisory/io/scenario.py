"""TOML scenarios: build the system, supervisor(s) and initial state(s) of a scenario, and run it.

The file format and its validation are in :mod:`supervisory.io.scenario_schema`
(:func:`load_scenario`); here :func:`build_scenario` turns a validated scenario into the
library's objects and :func:`run_scenario` runs it (one :func:`supervisory.simulate` run, or
a :func:`supervisory.sweep`).  Every mistake is a :class:`~supervisory.ConfigError` naming
the key, e.g. ``scenario.supervisor.levels[1]``.

Security (docs/scenarios.md, "Security"): a scenario is data.  Reading, validating and
building one never imports or calls anything the file names, except the package's own
case studies.  A ``factory`` system is imported and called only with ``trust=True``
(``supervisory run --trust``), and only after the whole file has been validated and the
factory's signature checked against ``[system.params]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Union

from ..errors import ConfigError
from .scenario_schema import INT64_RANGE, Scenario, SupervisorSection, SystemSection, load_scenario

__all__ = ["BuiltScenario", "build_scenario", "run_scenario"]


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


# ----------------------------------------------------------------------------- the system


_UNTRUSTED = (
    "{factory!r} would import a Python module and call a function named by the scenario file, which runs "
    "arbitrary code; a scenario runs code only when you say you trust it. Read the file and the module it names, "
    "then rerun with --trust (supervisory run --trust FILE; in Python run_scenario(path, trust=True) or "
    "build_scenario(scenario, trust=True))"
)


def _is_stdlib(module: str) -> bool:
    import sys

    top = module.split(".")[0]
    return top in sys.stdlib_module_names or top in sys.builtin_module_names or top == "builtins"


_SIMPLE_TYPES = {"float": float, "int": int, "bool": bool, "str": str}


def _annotation_mismatch(ann, value) -> str | None:
    """Why ``value`` cannot be a parameter annotated ``ann`` (only ``float``, ``int``, ``bool``, ``str``)."""
    t = _SIMPLE_TYPES.get(ann) if isinstance(ann, str) else ann
    if t is float and (isinstance(value, bool) or not isinstance(value, (int, float))):
        return "a float"
    if t is int and (isinstance(value, bool) or not isinstance(value, int)):
        return "an int"
    if t is bool and not isinstance(value, bool):
        return "a bool"
    if t is str and not isinstance(value, str):
        return "a str"
    return None


def _check_factory_signature(sig, params: dict, keys: dict, label: str) -> None:
    """``params`` bind to ``sig`` by name, without calling anything (``ConfigError`` naming the key)."""
    import inspect

    from ..core.system import SwitchedSystem

    P = inspect.Parameter
    ret = sig.return_annotation
    if ret is not P.empty and (ret is None or ret is type(None) or ret in ("None", *_SIMPLE_TYPES, "dict", "list",
                                                                         "tuple", "bytes")
                               or (isinstance(ret, type) and not issubclass(ret, SwitchedSystem))):
        raise ConfigError("scenario.system.factory",
                          f"{label} is declared to return {getattr(ret, '__name__', ret)!s}, not a SwitchedSystem")
    named = {p.name: p for p in sig.parameters.values() if p.kind in (P.POSITIONAL_OR_KEYWORD, P.KEYWORD_ONLY)}
    var_kw = any(p.kind is P.VAR_KEYWORD for p in sig.parameters.values())
    for p in sig.parameters.values():
        if p.kind is P.POSITIONAL_ONLY and p.default is P.empty:
            raise ConfigError("scenario.system.factory", f"{label} has a required positional-only parameter "
                                                         f"{p.name!r}, which [system.params] cannot give")
    for k, v in params.items():
        p = named.get(k)
        if p is None:
            if var_kw:
                continue  # **kwargs: the factory checks these names itself
            raise ConfigError(keys[k], f"not a parameter of {label}; its parameters are {sorted(named)}")
        bad = _annotation_mismatch(p.annotation, v)
        if bad:
            raise ConfigError(keys[k], f"{label} takes {bad}, got {v!r}")
    missing = [n for n, p in named.items() if p.default is P.empty and n not in params]
    if missing:
        raise ConfigError(f"scenario.system.params.{missing[0]}", f"required by {label}; give it in [system.params]")


def _factory_system(sec: SystemSection):
    """Import, check (signature, no call) and only then call a trusted factory."""
    import importlib
    import inspect

    from ..core.system import SwitchedSystem

    mod_name, fn_name = sec.factory.split(":")
    label = f"factory {sec.factory!r}"
    if _is_stdlib(mod_name):
        raise ConfigError("scenario.system.factory",
                          f"{sec.factory!r} is in Python's standard library, which has no SwitchedSystem factories; "
                          "a factory is a function of your own module that returns a SwitchedSystem")
    try:
        module = importlib.import_module(mod_name)
    except ImportError as exc:
        raise ConfigError("scenario.system.factory", f"cannot import {mod_name!r}: {exc}") from None
    except (Exception, SystemExit) as exc:
        raise ConfigError("scenario.system.factory",
                          f"importing {mod_name!r} raised {type(exc).__name__}: {exc}") from exc
    try:
        obj = getattr(module, fn_name)
    except AttributeError:
        raise ConfigError("scenario.system.factory", f"module {mod_name!r} has no {fn_name!r}") from None
    if not callable(obj):
        raise ConfigError("scenario.system.factory", f"{label} is not callable (a {type(obj).__name__})")
    if inspect.isclass(obj):
        if not issubclass(obj, SwitchedSystem):
            raise ConfigError("scenario.system.factory", f"{label} is the class {obj.__name__}, not a SwitchedSystem")
    elif not inspect.isfunction(inspect.unwrap(obj)):
        raise ConfigError("scenario.system.factory",
                          f"{label} is a {type(obj).__name__}, not a Python function: a factory is a Python function "
                          "(or a SwitchedSystem subclass) whose parameters can be checked")
    owner = getattr(obj, "__module__", None) or ""
    if _is_stdlib(owner):
        raise ConfigError("scenario.system.factory",
                          f"{label} is {owner}.{getattr(obj, '__qualname__', fn_name)} from Python's standard "
                          "library, not a SwitchedSystem factory")
    try:
        sig = inspect.signature(obj)  # annotations are not evaluated
    except (TypeError, ValueError) as exc:
        raise ConfigError("scenario.system.factory", f"{label}: cannot read its signature ({exc})") from None
    params = dict(sec.params)
    keys = {k: f"scenario.system.params.{k}" for k in params}
    if sec.disturbed is not None:
        params["disturbed"] = sec.disturbed
        keys["disturbed"] = "scenario.system.disturbed"
    _check_factory_signature(sig, params, keys, label)
    try:
        system = obj(**params)
    except ConfigError as exc:
        if exc.field in keys:
            raise ConfigError(keys[exc.field], exc.reason) from exc
        raise ConfigError("scenario.system.factory", f"{label} raised: {exc}") from exc
    except Exception as exc:
        raise ConfigError("scenario.system.factory", f"{label} raised {type(exc).__name__}: {exc}") from exc
    if not isinstance(system, SwitchedSystem):
        raise ConfigError("scenario.system.factory", f"must return a SwitchedSystem, got {type(system).__name__}")
    return system


def _case_system(sec: SystemSection):
    from ..cases import get_case

    case = get_case(sec.case)
    known = set(case.params)
    for k, v in sec.params.items():
        if k not in known:
            raise ConfigError(f"scenario.system.params.{k}",
                              f"not a parameter of the {sec.case} case; known: {sorted(known)}")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not -1e308 < v < 1e308 or v != v:
            raise ConfigError(f"scenario.system.params.{k}", f"must be a finite number below 1e308 in magnitude, "
                                                             f"got {repr(v)[:40]}")
    params = dict(sec.params)
    if sec.disturbed is not None:
        params["disturbed"] = sec.disturbed
    try:
        return case.system(**params)
    except ConfigError as exc:
        raise ConfigError(f"scenario.system.params.{exc.field}" if exc.field in params else "scenario.system",
                          exc.reason) from None
    except ArithmeticError as exc:  # (a parameter beyond what the case's formulas take: omega**2 overflows...)
        raise ConfigError("scenario.system.params", f"the {sec.case} case cannot be built with these parameters "
                                                    f"({type(exc).__name__}: {exc})") from None
    except ValueError as exc:  # (math domain errors)
        raise ConfigError("scenario.system.params", f"the {sec.case} case cannot be built with these parameters "
                                                    f"({type(exc).__name__}: {exc})") from None


def _system(sec: SystemSection, trust: bool):
    if sec.declared is not None:  # data only: parsed with a whitelist, nothing imported or run
        from ..models.tables import system_from_table

        return system_from_table(sec.declared, field="scenario.system")
    if sec.case is not None:
        return _case_system(sec)
    if not trust:
        raise ConfigError("scenario.system.factory", _UNTRUSTED.format(factory=sec.factory))
    return _factory_system(sec)


# ----------------------------------------------------------------------------- the rest (no system needed)


def _supervisor(sec: SupervisorSection, case: str | None, entry_ratio=None):
    """The section's supervisor, sampled when the section gives ``period`` (docs/sampled.md)."""
    inner = _rule(sec, case, entry_ratio)
    if sec.period is None:
        return inner
    from ..core.sampled import SampledSupervisor

    kw = {k: getattr(sec, k) for k in ("offset", "delay", "noise", "quantization", "seed", "hold_control")
          if getattr(sec, k) is not None}
    try:
        return SampledSupervisor(inner, sec.period, **kw)
    except ConfigError as exc:
        raise ConfigError(_scenario_key(exc.field, {}), exc.reason) from None


def _rule(sec: SupervisorSection, case: str | None, entry_ratio=None):
    from ..cases import get_case
    from ..core.partition import Partition
    from ..core.supervisors import DwellTimeSupervisor, FixedMode, HysteresisSupervisor

    try:
        if sec.kind == "fixed":
            return FixedMode(sec.mode)
        if sec.levels is not None:
            levels, modes = sec.levels, sec.modes
        elif case is not None:
            levels, modes = get_case(case).levels, get_case(case).interval_modes
        else:
            raise ConfigError("scenario.supervisor.levels", "a system from a factory needs 'levels' and 'modes'")
        if entry_ratio is not None:
            entry = entry_ratio
        elif sec.entry is not None:
            entry = sec.entry
        elif sec.entry_ratio is not None:
            entry = sec.entry_ratio
        else:
            entry = get_case(case).entry_ratio if case is not None else 0.99
        part = Partition(levels, modes, entry=entry)
        if sec.kind == "hysteresis":
            return HysteresisSupervisor(part)
        if sec.dwell is None:
            if case is not None and get_case(case).dwell is not None:
                return DwellTimeSupervisor(part, get_case(case).dwell)
            raise ConfigError("scenario.supervisor.dwell", "kind 'dwell' needs 'dwell' (a constant or a list)")
        return DwellTimeSupervisor(part, sec.dwell)
    except ConfigError as exc:
        if exc.field.startswith("scenario"):
            raise
        raise ConfigError(_scenario_key(exc.field, {}), exc.reason) from None


def _scenario_key(field: str, options: dict) -> str:
    """The scenario key behind a field named by the library's checks (``rtol`` → ``scenario.run.options.rtol``)."""
    if field.startswith("scenario"):
        return field
    top = field.split("[")[0].split(".")[0]
    if top in options:
        return f"scenario.run.options.{field}"
    if top in ("x0", "t_span", "method", "engine"):
        return f"scenario.run.{field}"
    if top == "partition":
        return f"scenario.supervisor.{field.split('.', 1)[1]}" if "." in field else "scenario.supervisor"
    if top == "supervisor":
        rest = field.split(".", 1)[1] if "." in field else ""
        return "scenario.supervisor" + ("" if rest in ("", "partition") else f".{rest}")
    if top == "dwell":
        return f"scenario.supervisor.{field}"
    if top == "system":
        return f"scenario.{field}"
    return field


def _check_method(engine: str, method: str) -> None:
    """The run's method for its engine (engine.options.check_method), as a field of the scenario."""
    from ..engine.options import check_method

    try:
        check_method(engine, method)
    except ConfigError as exc:
        raise ConfigError("scenario.run.method", exc.reason) from None


def _check_finite(values, field: str) -> None:
    for i, v in enumerate(values):
        if not math.isfinite(v):
            raise ConfigError(f"{field}[{i}]", f"must be finite, got {v}")


def _static(scn: Scenario):
    """Validate everything that does not need the system: ``(supervisors, x0, x0s, options)``."""
    import numpy as np

    from ..engine.options import DEFAULTS
    from ..engine.options import options as validated_options

    case = scn.system.case
    sw = scn.sweep
    if sw is not None and sw.entry_ratios is not None:
        if scn.supervisor.kind == "fixed":
            raise ConfigError("scenario.sweep.entry_ratios", "a fixed mode has no entry levels")
        if not sw.entry_ratios:
            raise ConfigError("scenario.sweep.entry_ratios", "is empty: give one entry ratio or more (each is a "
                                                             "supervisor of the sweep), or leave the key out")
        sups = {}
        for i, r in enumerate(sw.entry_ratios):
            name = f"r={r:g}"
            if name in sups:
                raise ConfigError(f"scenario.sweep.entry_ratios[{i}]",
                                  f"{r!r} repeats an entry ratio (same label {name!r})")
            try:
                sups[name] = _supervisor(scn.supervisor, case, r)
            except ConfigError as exc:
                raise ConfigError(f"scenario.sweep.entry_ratios[{i}]" if exc.field == "scenario.supervisor.entry"
                                  else exc.field, exc.reason) from None
    else:
        sups = {scn.supervisor.kind: _supervisor(scn.supervisor, case)}

    if scn.run.x0 is not None:
        x0 = np.asarray(scn.run.x0, dtype=float)
    elif case is not None:
        from ..cases import get_case

        x0 = np.asarray(get_case(case).x0, dtype=float)
    else:
        raise ConfigError("scenario.run.x0", "a declared system or a system from a factory needs 'x0'")
    if x0.size == 0:
        raise ConfigError("scenario.run.x0", "must not be empty")
    _check_finite(x0.tolist(), "scenario.run.x0")
    t0, t1 = (float(v) for v in scn.run.t_span)
    if not (math.isfinite(t0) and math.isfinite(t1)):
        raise ConfigError("scenario.run.t_span", f"must be finite, got {[t0, t1]}")
    if not t1 > t0:
        raise ConfigError("scenario.run.t_span", f"must satisfy t1 > t0 (empty or reversed span), got {[t0, t1]}")
    _check_method(scn.run.engine, scn.run.method)

    options = dict(scn.run.options)
    unknown = sorted(set(options) - set(DEFAULTS))
    if unknown:
        raise ConfigError(f"scenario.run.options.{unknown[0]}", f"unknown option; known options are {sorted(DEFAULTS)}")
    for k, v in options.items():
        if type(DEFAULTS[k]) is not int:
            continue
        if isinstance(v, float):
            raise ConfigError(f"scenario.run.options.{k}", f"must be an integer, got the float {v!r} (a TOML integer "
                                                           "has no decimal point or exponent)")
        if isinstance(v, int) and not isinstance(v, bool) and not INT64_RANGE[0] <= v <= INT64_RANGE[1]:
            raise ConfigError(f"scenario.run.options.{k}", f"must fit in a 64-bit integer, got {v}")
    checked = {**options, **({"keep_log": False, "n_samples": 0} if sw is not None else {})}
    try:
        validated_options(checked, x0.shape[0], t0, t1)
    except ConfigError as exc:
        raise ConfigError(_scenario_key(exc.field, options), exc.reason) from None

    x0s = None
    if sw is not None:
        n = x0.shape[0]
        if len(sw.low) != n:
            raise ConfigError("scenario.sweep.low", f"must have {n} entries (as x0), got {len(sw.low)}")
        _check_finite(sw.low, "scenario.sweep.low")
        _check_finite(sw.high, "scenario.sweep.high")
        low, high = np.asarray(sw.low), np.asarray(sw.high)
        with np.errstate(over="ignore", invalid="ignore"):
            wide = np.flatnonzero(~np.isfinite(high - low))
        if wide.size:
            raise ConfigError(f"scenario.sweep.high[{wide[0]}]",
                              f"the box [low, high] is too wide: high - low overflows ({sw.low[wide[0]]} to "
                              f"{sw.high[wide[0]]})")
        try:
            x0s = np.random.default_rng(sw.seed).uniform(low, high, (sw.runs, n))
        except (MemoryError, ValueError, OverflowError) as exc:
            raise ConfigError("scenario.sweep.runs", f"cannot draw {sw.runs} initial states of {n} entries "
                                                     f"({type(exc).__name__}: {exc})") from None
    return sups, x0, x0s, options


def build_scenario(scn: Union[Scenario, str, Path, dict], *, trust: bool = False) -> BuiltScenario:
    """The system, supervisor(s), initial state(s), horizon and options of ``scn`` (all validated).

    Everything that does not need the system (supervisors, initial state, horizon, method,
    options, sweep) is checked first.  A ``case`` system is then built; a ``factory`` system
    only with ``trust=True``: its module is imported, the object checked (a Python function
    or a ``SwitchedSystem`` subclass, not from the standard library, its signature bound to
    ``[system.params]`` by name) and only then called.

    Parameters
    ----------
    scn
        A :class:`Scenario`, or what :func:`load_scenario` reads.
    trust
        Allow a ``factory`` system: import its module and call it.  Without it a factory
        scenario is a :class:`~supervisory.ConfigError` (``scenario.system.factory``).

    Raises
    ------
    ConfigError
        Anything the library's constructors or :func:`supervisory.simulate`'s checks
        reject, named by the scenario key where it comes from.
    """
    scn = load_scenario(scn)
    sups, x0, x0s, options = _static(scn)
    system = _system(scn.system, trust)
    n = system.n_state
    if x0.shape != (n,):
        raise ConfigError("scenario.run.x0", f"must have {n} entries, got {x0.shape[0]}")
    if x0s is not None and x0s.shape[1] != n:
        raise ConfigError("scenario.sweep.low", f"must have {n} entries, got {x0s.shape[1]}")
    from ..engine.problem import prepare

    sw = scn.sweep
    for sup in sups.values():
        try:
            prepare(system, sup, x0, scn.run.t_span, {**options, **({"keep_log": False, "n_samples": 0}
                                                                      if sw is not None else {})},
                    engine=scn.run.engine, method=scn.run.method)
        except ConfigError as exc:
            raise ConfigError(_scenario_key(exc.field, options), exc.reason) from None
    return BuiltScenario(scenario=scn, system=system, supervisors=sups, x0=x0, x0s=x0s,
                         t_span=tuple(float(v) for v in scn.run.t_span), options=options)


def run_scenario(scn: Union[Scenario, BuiltScenario, str, Path, dict], client=None, progress=None, *,
                 trust: bool = False):
    """Run a scenario: one :func:`supervisory.simulate` run, or a :func:`supervisory.sweep`.

    ``trust`` is passed to :func:`build_scenario` (needed for a ``factory`` system; an
    already built scenario was trusted, or not, when it was built).

    Returns a :class:`~supervisory.SimulationResult` (no ``[sweep]`` section) or a
    :class:`~supervisory.scale.sweeps.SweepResult`.
    """
    b = scn if isinstance(scn, BuiltScenario) else build_scenario(scn, trust=trust)
    s = b.scenario
    if s.sweep is None:
        from ..simulation import simulate

        (sup,) = b.supervisors.values()
        return simulate(b.system, sup, b.x0, b.t_span, engine=s.run.engine, method=s.run.method, **b.options)
    from ..scale.sweeps import sweep

    try:
        return sweep(b.system, b.supervisors, b.x0s, b.t_span, chunk=s.sweep.chunk, store=s.sweep.store,
                     client=client, engine=s.run.engine, method=s.run.method, progress=progress, **b.options)
    except ConfigError as exc:  # (the sweep's own checks name its arguments: the file's keys instead)
        if type(exc) is not ConfigError or exc.field.startswith("scenario"):
            raise
        field = exc.field
        if field in ("store", "chunk"):
            field = f"scenario.sweep.{field}"
        else:
            field = _scenario_key(field, b.options)
        raise ConfigError(field, exc.reason) from None
