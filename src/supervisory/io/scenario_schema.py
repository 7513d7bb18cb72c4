"""The TOML scenario format: its schema, and reading a file into a validated :class:`Scenario`.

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
errors); :mod:`supervisory.io.scenario` builds the library's objects from it and runs it.
Every mistake is a :class:`~supervisory.ConfigError` naming the key, e.g.
``scenario.supervisor.levels[1]``.  Reading a file imports and calls nothing it names
(docs/scenarios.md, "Security"); a file is refused before it is parsed when it is not a
regular UTF-8 text file of at most :data:`MAX_SCENARIO_BYTES` bytes.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Annotated, Literal, Optional, Union

from pydantic import BaseModel, ConfigDict, Field, StrictBool, StrictFloat, StrictInt, ValidationError, field_validator, \
    model_validator

from ..cases import CASES
from ..errors import ConfigError

__all__ = ["Scenario", "SystemSection", "SupervisorSection", "RunSection", "SweepSection", "load_scenario",
           "MAX_SCENARIO_BYTES", "MAX_NESTING", "INT64_RANGE"]

MAX_SCENARIO_BYTES = 1_000_000
"""The largest scenario (file or text) read, in bytes: a scenario is a few hundred bytes."""

MAX_NESTING = 16
"""The deepest nesting of tables and arrays accepted (the schema needs 3)."""

INT64_RANGE = (-(2 ** 63), 2 ** 63 - 1)
"""The integers a scenario accepts (TOML integers are 64-bit)."""

Scalar = Union[bool, int, float, str]
CaseName = Literal[tuple(CASES)]  # a case of the registry (supervisory.cases)
Float = StrictFloat  # a TOML float or integer; never a bool or a string
Int64 = Annotated[StrictInt, Field(ge=INT64_RANGE[0], le=INT64_RANGE[1])]  # a TOML integer (not 1e3, not 1.0)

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
    case: Optional[CaseName] = None
    factory: Optional[str] = Field(None, description="'module:function' returning a SwitchedSystem (needs trust)")
    disturbed: Optional[StrictBool] = None  # (true/false only: not 1, "yes" or "off")
    params: dict[str, Scalar] = Field(default_factory=dict)
    declared: Optional[dict[str, Any]] = Field(
        None, description="a symbolic or linear system declared in the file (docs/models.md): data, never code")

    @field_validator("factory")
    @classmethod
    def _factory_name(cls, v):
        return None if v is None else _factory_syntax(v)

    @model_validator(mode="after")
    def _one_source(self):
        if self.declared is not None:
            return self  # load_scenario moved the whole declarative table here
        if (self.case is None) == (self.factory is None):
            raise ValueError("give exactly one of 'case', 'factory', or a declared system ('states' or 'A')")
        return self


SAMPLED_KEYS = ("offset", "delay", "noise", "quantization", "seed", "hold_control")


class SupervisorSection(_Model):
    kind: Literal["hysteresis", "dwell", "fixed"]
    levels: Optional[list[Float]] = None
    modes: Optional[list[str]] = None
    entry_ratio: Optional[Float] = None
    entry: Optional[list[Float]] = None
    dwell: Optional[Union[Float, list[Float]]] = None
    mode: Optional[str] = None
    # a sampled supervisor (docs/sampled.md): given `period`, the rule above runs on a computer
    period: Optional[Float] = None
    offset: Optional[Float] = None
    delay: Optional[Float] = None
    noise: Optional[Union[Float, list[Float]]] = None
    quantization: Optional[Union[Float, list[Float]]] = None
    seed: Optional[Annotated[StrictInt, Field(ge=0, le=INT64_RANGE[1])]] = None
    hold_control: Optional[StrictBool] = None

    @model_validator(mode="after")
    def _consistent(self):
        if self.period is None:
            given = [k for k in SAMPLED_KEYS if getattr(self, k) is not None]
            if given:
                raise ValueError(f"{given} need 'period' (a sampled supervisor, docs/sampled.md)")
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
    runs: Annotated[StrictInt, Field(ge=1, le=INT64_RANGE[1])]
    low: list[Float]
    high: list[Float]
    seed: Annotated[StrictInt, Field(ge=0, le=INT64_RANGE[1])] = 0
    entry_ratios: Optional[list[Float]] = None
    chunk: Annotated[StrictInt, Field(ge=1, le=INT64_RANGE[1])] = 256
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
    if isinstance(data, dict) and isinstance(data.get("system"), dict):
        from ..models.tables import is_declarative

        if "declared" in data["system"]:  # (the name this loader gives a declared table: not a key of a file)
            raise ConfigError("scenario.system.declared", "unknown key; a system is a case, a factory, or declared "
                                                          "in [system] itself (states or A: docs/models.md)")

        if is_declarative(data["system"]):  # checked key by key when the system is built (models.tables)
            data = {**data, "system": {"declared": data["system"]}}
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        errs = exc.errors()
        err = errs[0]
        msg = err["msg"].removeprefix("Value error, ")
        loc = tuple(err["loc"])
        if loc and _is_type_tag(loc[-1]):
            # a value of the wrong type for a union (a number, a string or true/false): pydantic reports it
            # once per member under a tag of its own (".bool", ".float"); name the key and every member tried
            key = loc[:-1]
            tags = [e["loc"][-1] for e in errs if tuple(e["loc"][:-1]) == key and e["loc"] and _is_type_tag(e["loc"][-1])]
            names = {"bool": "true/false", "int": "an integer", "float": "a number", "str": "a string"}
            kinds = [names.get(str(t).split("[")[0], str(t)) for t in dict.fromkeys(tags)]
            raise ConfigError(_field(key), f"must be {' or '.join(kinds)}, got {_kind_of(err.get('input'))}") from None
        raise ConfigError(_field(loc), msg) from None


_TYPE_TAGS = {"bool", "int", "float", "str"}


def _is_type_tag(part) -> bool:
    """Whether a part of a pydantic error location is a union member's tag (not a key of the file)."""
    return isinstance(part, str) and (part in _TYPE_TAGS or ("[" in part and part.endswith("]")))


def _kind_of(v) -> str:
    return {list: "a list", dict: "a table", bool: "true/false", str: "a string"}.get(type(v), type(v).__name__)
