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

Security (docs/scenarios.md, "Security"): a scenario is data.  Reading, validating and
building one never imports or calls anything the file names, except the package's own
case studies.  A ``factory`` system is imported and called only with ``trust=True``
(``supervisory run --trust``), and only after the whole file has been validated and the
factory's signature checked against ``[system.params]``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, Optional, Union

from pydantic import BaseModel, ConfigDict, Field, StrictFloat, StrictInt, ValidationError, field_validator, \
    model_validator

from ..errors import ConfigError

__all__ = ["Scenario", "BuiltScenario", "load_scenario", "build_scenario", "run_scenario", "MAX_SCENARIO_BYTES",
           "MAX_NESTING"]

MAX_SCENARIO_BYTES = 1_000_000
"""The largest scenario (file or text) read, in bytes: a scenario is a few hundred bytes."""

MAX_NESTING = 16
"""The deepest nesting of tables and arrays accepted (the schema needs 3)."""

_INT64 = (-(2 ** 63), 2 ** 63 - 1)

Scalar = Union[bool, int, float, str]
Float = StrictFloat  # a TOML float or integer; never a bool or a string
Int64 = Annotated[StrictInt, Field(ge=_INT64[0], le=_INT64[1])]  # a TOML integer (not 1e3, not 1.0)

_IDENT = r"[A-Za-z_][A-Za-z0-9_]*"
_FACTORY = re.compile(rf"(?P<module>{_IDENT}(?:\.{_IDENT})*):(?P<function>{_IDENT})")


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _factory_syntax(text: str) -> str:
    """``text`` if it reads ``package.module:function`` in plain dotted identifiers, else ``ValueError``."""
    import keyword

    m = _FACTORY.fullmatch(text)
    if m is None:
        raise ValueError(f"must read 'package.module:function' (dotted Python identifiers: no relative import, "
                         f"path, space or other character), got {text!r}")
    for part in m["module"].split(".") + [m["function"]]:
        if keyword.iskeyword(part):
            raise ValueError(f"{part!r} is a Python keyword, not a module or function name (in {text!r})")
        if part.startswith("__"):
            raise ValueError(f"{part!r}: names beginning with '__' (dunder names, __import__...) are refused "
                             f"(in {text!r})")
    return text


class SystemSection(_Model):
    case: Optional[Literal["lorenz", "pendulum"]] = None
    factory: Optional[str] = Field(None, description="'module:function' returning a SwitchedSystem (needs trust)")
    disturbed: Optional[bool] = None
    params: dict[str, Scalar] = Field(default_factory=dict)

    @field_validator("factory")
    @classmethod
    def _factory_name(cls, v):
        return None if v is None else _factory_syntax(v)

    @model_validator(mode="after")
    def _one_source(self):
        if (self.case is None) == (self.factory is None):
            raise ValueError("give exactly one of 'case' and 'factory'")
        return self


class SupervisorSection(_Model):
    kind: Literal["hysteresis", "dwell", "fixed"]
    levels: Optional[list[Float]] = None
    modes: Optional[list[str]] = None
    entry_ratio: Optional[Float] = None
    entry: Optional[list[Float]] = None
    dwell: Optional[Union[Float, list[Float]]] = None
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
    x0: Optional[list[Float]] = None
    t_span: tuple[Float, Float] = (0.0, 30.0)
    engine: Literal["scipy", "numba"] = "scipy"
    method: str = "DOP853"
    options: dict[str, Optional[Union[Scalar, list[Float]]]] = Field(default_factory=dict)


class SweepSection(_Model):
    runs: Annotated[StrictInt, Field(ge=1, le=_INT64[1])]
    low: list[Float]
    high: list[Float]
    seed: Annotated[StrictInt, Field(ge=0, le=_INT64[1])] = 0
    entry_ratios: Optional[list[Float]] = None
    chunk: Annotated[StrictInt, Field(ge=1, le=_INT64[1])] = 256
    store: Optional[Annotated[str, Field(min_length=1)]] = None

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


_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f]")


def _check_data(obj, loc: tuple = (), depth: int = 0) -> None:
    """Refuse nesting deeper than :data:`MAX_NESTING`, non-string keys and control characters in strings."""
    if depth > MAX_NESTING:
        raise ConfigError(_field(loc), f"nested more than {MAX_NESTING} levels deep")
    if isinstance(obj, dict):
        for k, v in obj.items():
            if not isinstance(k, str):
                raise ConfigError(_field(loc), f"keys must be strings, got {k!r}")
            if _CONTROL.search(k):
                raise ConfigError(_field(loc), f"key {k!r} contains a control character")
            _check_data(v, loc + (k,), depth + 1)
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            _check_data(v, loc + (i,), depth + 1)
    elif isinstance(obj, str) and _CONTROL.search(obj):
        raise ConfigError(_field(loc), f"contains a control character: {obj!r}")


def _read(path: Path) -> str:
    """The text of a scenario file: a regular UTF-8 file of at most :data:`MAX_SCENARIO_BYTES` bytes."""
    import os
    import stat

    label = str(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))  # a FIFO must not block the open
    except OSError as exc:
        raise ConfigError("scenario", f"cannot read {label!r}: {exc.strerror or exc}") from None
    except ValueError as exc:  # an embedded NUL
        raise ConfigError("scenario", f"cannot read {label!r}: {exc}") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise ConfigError("scenario", f"{label!r} is a directory, not a TOML file")
        if not stat.S_ISREG(st.st_mode):
            raise ConfigError("scenario", f"{label!r} is not a regular file (a device, pipe or socket); "
                                          "a scenario is a TOML text file")
        if st.st_size > MAX_SCENARIO_BYTES:
            raise ConfigError("scenario", f"{label!r} has {st.st_size} bytes; a scenario has at most "
                                          f"{MAX_SCENARIO_BYTES} (a TOML text file of a few lines)")
        parts, size = [], 0
        while size <= MAX_SCENARIO_BYTES:
            b = os.read(fd, 1 << 16)
            if not b:
                break
            parts.append(b)
            size += len(b)
    except OSError as exc:
        raise ConfigError("scenario", f"cannot read {label!r}: {exc.strerror or exc}") from None
    finally:
        os.close(fd)
    raw = b"".join(parts)
    if len(raw) > MAX_SCENARIO_BYTES:
        raise ConfigError("scenario", f"{label!r} has more than {MAX_SCENARIO_BYTES} bytes")
    if b"\x00" in raw:
        raise ConfigError("scenario", f"{label!r} is a binary file (it contains NUL bytes); a scenario is a TOML "
                                      "text file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError("scenario", f"{label!r} is not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset "
                                      f"{exc.start}); a scenario is a TOML text file") from None
    return text.removeprefix("\ufeff")


def load_scenario(source: Union[str, Path, dict]) -> Scenario:
    """Read and validate a scenario: a path to a TOML file, TOML text, or an already parsed dict.

    Nothing the file names is imported or called here (a ``factory`` is only checked to read
    ``package.module:function``).

    Raises
    ------
    ConfigError
        Unreadable, non-regular, binary, non-UTF-8 or oversized file (more than
        :data:`MAX_SCENARIO_BYTES`), invalid TOML (duplicate keys included), nesting deeper
        than :data:`MAX_NESTING`, a control character in a string, an unknown key or an
        invalid value (the field names the key).
    """
    import tomllib

    if isinstance(source, Scenario):
        return source
    if isinstance(source, dict):
        data = source
    else:
        if isinstance(source, Path) or (isinstance(source, str) and "\n" not in source and "=" not in source):
            text = _read(Path(source))
        elif isinstance(source, str):
            if len(source.encode("utf-8", "surrogatepass")) > MAX_SCENARIO_BYTES:
                raise ConfigError("scenario", f"the TOML text has more than {MAX_SCENARIO_BYTES} bytes")
            text = source
        else:
            raise ConfigError("scenario", f"must be a path, TOML text or a dict, got {type(source).__name__}")
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError("scenario", f"invalid TOML: {exc}") from None
        except RecursionError:
            raise ConfigError("scenario", f"invalid TOML: nested more than {MAX_NESTING} levels deep") from None
    _check_data(data)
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
        from ..cases import lorenz as C

        return C, C.initial_state("ic7"), C.DEFAULT_ENTRY_RATIO
    from ..cases import pendulum as C

    return C, C.X0, C.DEFAULT_ENTRY_RATIO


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


_CASE_PARAMS = {"pendulum": ("omega", "amplitude", "frequency")}


def _case_system(sec: SystemSection):
    C, _, _ = _case_defaults(sec.case)
    make = C.lorenz_system if sec.case == "lorenz" else C.pendulum_system
    known = set(C.PARAMS) if sec.case == "lorenz" else set(_CASE_PARAMS["pendulum"])
    for k, v in sec.params.items():
        if k not in known:
            raise ConfigError(f"scenario.system.params.{k}",
                              f"not a parameter of the {sec.case} case; known: {sorted(known)}")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConfigError(f"scenario.system.params.{k}", f"must be a finite number, got {v!r}")
    params = dict(sec.params)
    if sec.disturbed is not None:
        params["disturbed"] = sec.disturbed
    try:
        return make(**params)
    except ConfigError as exc:
        raise ConfigError(f"scenario.system.params.{exc.field}" if exc.field in params else "scenario.system",
                          exc.reason) from None


def _system(sec: SystemSection, trust: bool):
    if sec.case is not None:
        return _case_system(sec)
    if not trust:
        raise ConfigError("scenario.system.factory", _UNTRUSTED.format(factory=sec.factory))
    return _factory_system(sec)


# ----------------------------------------------------------------------------- the rest (no system needed)


def _supervisor(sec: SupervisorSection, case: str | None, entry_ratio=None):
    from ..core.partition import Partition
    from ..core.supervisors import DwellTimeSupervisor, FixedMode, HysteresisSupervisor

    try:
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
        part = Partition(levels, modes, entry=entry)
        if sec.kind == "hysteresis":
            return HysteresisSupervisor(part)
        if sec.dwell is None:
            if case == "pendulum":
                from ..cases import pendulum as P

                return DwellTimeSupervisor(part, P.T_MIN)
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
    if engine == "numba":
        from ..engine.tableaux import get_tableau

        try:
            get_tableau(method)
        except KeyError:
            raise ConfigError("scenario.run.method", f"unknown numba method {method!r}; choose 'DOP853' or 'DOPRI5' "
                                                     "(alias 'RK45'), or engine = 'scipy'") from None
    else:
        from ..engine.scipy_engine import METHODS

        if method not in METHODS:
            raise ConfigError("scenario.run.method", f"unknown scipy method {method!r}; choose one of "
                                                     f"{sorted(METHODS)}")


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
        x0 = np.asarray(_case_defaults(case)[1], dtype=float)
    else:
        raise ConfigError("scenario.run.x0", "a system from a factory needs 'x0'")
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
        if isinstance(v, int) and not isinstance(v, bool) and not _INT64[0] <= v <= _INT64[1]:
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

    return sweep(b.system, b.supervisors, b.x0s, b.t_span, chunk=s.sweep.chunk, store=s.sweep.store,
                 client=client, engine=s.run.engine, method=s.run.method, progress=progress, **b.options)
