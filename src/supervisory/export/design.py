"""What an exported supervisor is made of: the design as plain numbers, validated (docs/deployment.md).

:func:`exported_design` turns a :class:`~supervisory.SampledSupervisor` into an
:class:`ExportedDesign`: the levels, entry levels, interval modes and dwell data that the C code
holds as ``static const`` data, with every reason the design cannot be exported raised first as
a :class:`~supervisory.ConfigError` naming the argument (before anything is written).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..core.sampled import SampledSupervisor
from ..core.supervisors import KIND_DWELL, KIND_FIXED, KIND_HYSTERESIS, DwellTimeSupervisor, FixedMode
from ..errors import ConfigError

__all__ = ["ExportedDesign", "exported_design", "check_c_name", "KIND_NAMES"]

KIND_NAMES = {KIND_FIXED: "fixed", KIND_HYSTERESIS: "hysteresis", KIND_DWELL: "dwell"}

_C_KEYWORDS = frozenset("""auto break case char const continue default do double else enum extern float for goto if
inline int long register restrict return short signed sizeof static struct switch typedef union unsigned void
volatile while _Bool _Complex _Imaginary""".split())
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


def check_c_name(name, field: str = "name") -> str:
    """``name`` if it is a C identifier usable as a prefix (not a keyword, not reserved, at most 31 chars)."""
    if not isinstance(name, str) or not _IDENT.match(name):
        raise ConfigError(field, f"must be a C identifier ([A-Za-z_][A-Za-z0-9_]*), got {name!r}")
    if name in _C_KEYWORDS:
        raise ConfigError(field, f"{name!r} is a C keyword")
    if name.startswith("_") or name.lower().startswith("fmi"):
        raise ConfigError(field, f"{name!r} is reserved (a leading underscore, or the fmi prefix of the FMI API)")
    if len(name) > 31:
        raise ConfigError(field, f"at most 31 characters (C99's guaranteed external identifier length), got "
                                 f"{len(name)}")
    return name


@dataclass(frozen=True)
class ExportedDesign:
    """The numbers of an exported supervisor.

    ``levels`` ``Δ_0..Δ_M``; ``entry`` ``χ_0..χ_{M-1}``; ``mode_of[q]`` the index in ``mode_names``
    of ``θ_q``; ``dwell_const[q]`` the constant dwell of interval ``q`` (dwell kind) or ``nan`` where
    ``dwell_exp[q] = (gain, rate, target)`` gives the closed form; ``dwell_levels`` the levels of the
    dwell function's partition (its clamp), ``t_min`` / ``t_max`` its clipping (``None`` = none).
    """

    kind: int
    levels: tuple[float, ...]
    entry: tuple[float, ...]
    mode_names: tuple[str, ...]
    mode_of: tuple[int, ...]
    p: int
    quantization: tuple[float, ...] | None
    period: float
    offset: float
    delay: float
    dwell_const: tuple[float, ...]
    dwell_exp: tuple[tuple[float, float, float] | None, ...]
    dwell_levels: tuple[float, ...]
    t_min: float | None
    t_max: float | None
    dwell_source: str
    fingerprint: str
    version: str

    @property
    def M(self) -> int:
        return len(self.levels) - 1

    @property
    def kind_name(self) -> str:
        return KIND_NAMES[self.kind]


def _dwell_data(inner: DwellTimeSupervisor, M: int):
    """``(constants, closed forms, clamp levels, t_min, t_max, description)`` of a dwell-time supervisor."""
    d = inner.dwell
    if not callable(d):
        vals = tuple(float(v) for v in inner._values)
        return vals, (None,) * (M + 1), (0.0,), None, None, "constants " + ", ".join(repr(v) for v in vals)
    from ..analysis.dwell import DwellTimeFunction
    from ..analysis.estimates import ExponentialKL

    label = getattr(d, "__qualname__", None) or type(d).__name__
    if not isinstance(d, DwellTimeFunction):
        raise ConfigError("supervisor.inner.dwell", f"{label!r} is a Python callable: only constant dwell times and a "
                          "DwellTimeFunction with exponential bounds (closed form) can be exported as C")
    if d.partition.M != M:
        raise ConfigError("supervisor.inner.dwell", f"the DwellTimeFunction has {d.partition.M + 1} intervals, the "
                          f"supervisor {M + 1}")
    consts, exps = [], []
    for q in range(M + 1):
        mode = d.partition.modes[q]
        b = d.bounds[mode]
        if q == 0:  # T_0 is evaluated at Δ_1 whatever s is: a constant, computed here by the library itself
            consts.append(float(inner.dwell_time(0, d.partition.levels[1])))
            exps.append(None)
            continue
        closed = d.method == "closed" or (d.method == "auto" and b.is_exponential)
        if not (closed and isinstance(b, ExponentialKL) and type(b).time_to is ExponentialKL.time_to):
            raise ConfigError("supervisor.inner.dwell", f"T_{q} (mode {mode!r}) has no closed form: the bound "
                              f"{type(b).__name__} needs root finding (method {d.method!r}); only exponential bounds "
                              "(ExponentialKL) with method 'auto' or 'closed' can be exported as C")
        consts.append(math.nan)
        exps.append((float(b.gain), float(b.rate), float(d.targets[q])))
    desc = f"DwellTimeFunction(rule={d.rule!r}, t_min={d.t_min!r}, t_max={d.t_max!r})"
    return (tuple(consts), tuple(exps), tuple(float(v) for v in d.partition.levels), d.t_min,
            float(d.t_max), desc)


def exported_design(supervisor, *, outputs: int | None = None,
                    mode_names: Sequence[str] | None = None) -> ExportedDesign:
    """The :class:`ExportedDesign` of ``supervisor`` (a ConfigError naming the argument if it cannot be exported).

    ``outputs``: the output dimension ``p`` (default: the length of a per-component quantization,
    noise or noise table, else 1); ``mode_names``: the system's modes in order, which the
    returned mode indices refer to (default: the supervisor's modes in order of first use).
    """
    from .. import __version__
    from ..core.fingerprint import supervisor_fingerprint

    if not isinstance(supervisor, SampledSupervisor):
        raise ConfigError("supervisor", f"must be a SampledSupervisor (the C code runs at sample instants; wrap it: "
                                        f"SampledSupervisor(inner, period=...)), got {type(supervisor).__name__}")
    inner = supervisor.inner
    quant = None if supervisor._quant is None else tuple(float(v) for v in supervisor._quant)
    lens = {}
    if quant is not None and len(quant) > 1:
        lens["supervisor.quantization"] = len(quant)
    if supervisor._noise is not None:
        what, val = supervisor._noise
        n = val.shape[1] if what == "table" else val.shape[0]
        if what == "table" or n > 1:
            lens["supervisor.noise"] = n
    if outputs is None:
        vals = set(lens.values())
        if len(vals) > 1:
            raise ConfigError("supervisor.quantization", f"its length and the noise's disagree: {lens}")
        p = vals.pop() if vals else 1
    else:
        if isinstance(outputs, bool) or not isinstance(outputs, (int, np.integer)) or outputs < 1:
            raise ConfigError("outputs", f"must be an integer >= 1 (the output dimension p), got {outputs!r}")
        p = int(outputs)
        for field, n in lens.items():
            if n != p:
                raise ConfigError("outputs", f"is {p} but {field} has {n} components (one per output component)")
    if isinstance(inner, FixedMode):
        used = (inner.mode,)
    else:
        used = tuple(inner.partition.modes)
    if mode_names is None:
        names = tuple(dict.fromkeys(used))
    else:
        if isinstance(mode_names, (str, bytes)):
            raise ConfigError("mode_names", "must be a sequence of mode names")
        names = tuple(mode_names)
        if not names or not all(isinstance(m, str) and m for m in names) or len(set(names)) != len(names):
            raise ConfigError("mode_names", f"must be distinct non-empty mode names, got {names!r}")
        missing = [m for m in used if m not in names]
        if missing:
            raise ConfigError("mode_names", f"has no mode {missing[0]!r} used by the supervisor")
    spec = inner.spec(names)
    M = spec.levels.shape[0] - 1
    if spec.kind == KIND_DWELL:
        consts, exps, dlev, t_min, t_max, dsrc = _dwell_data(inner, M)
    else:
        consts, exps, dlev, t_min, t_max, dsrc = (0.0,) * (M + 1), (None,) * (M + 1), (0.0,), None, None, "none"
    return ExportedDesign(
        kind=int(spec.kind), levels=tuple(float(v) for v in spec.levels), entry=tuple(float(v) for v in spec.entry),
        mode_names=names, mode_of=tuple(int(i) for i in spec.mode_index), p=p, quantization=quant,
        period=supervisor.period, offset=supervisor.offset, delay=supervisor.delay, dwell_const=consts,
        dwell_exp=exps, dwell_levels=dlev, t_min=t_min, t_max=t_max, dwell_source=dsrc,
        fingerprint=supervisor_fingerprint(supervisor), version=__version__)
