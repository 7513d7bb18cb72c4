"""Validation of a simulation request and its normalised form, shared by the engines.

Everything the user gave is checked here, before any integration: the initial
state, the horizon, the tolerances, the supervisor against the system, and the
shapes of what the user's functions return at ``(t_0, x_0)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from .._validate import int_at_least as _int_at_least
from .._validate import times as _validate_times
from ..errors import ConfigError
from ..core.supervisors import Supervisor, SupervisorSpec
from ..core.system import SwitchedSystem

DEFAULTS = dict(
    rtol=1e-8,
    atol=1e-10,
    max_step=None,
    first_step=None,
    n_samples=1001,
    t_eval=None,
    max_switches=1_000_000,
    max_steps=50_000_000,
    settle_level=None,
    tail_fraction=0.1,
    event_points=4,
    blow_up=1e12,
    keep_log=True,
    restart_step="previous",
    lazy_dense=True,
)

INT_LIMIT = 2 ** 62
"""The largest ``max_switches`` / ``max_steps`` kept as given (larger ones are capped to it: no limit in practice)."""

RESTART_STEPS = ("select", "previous")
"""Values of the ``restart_step`` option: the first step size after a switch (see :class:`Problem`)."""


@dataclass(frozen=True)
class Problem:
    """A validated simulation request (engine independent)."""

    system: SwitchedSystem
    supervisor: Supervisor
    spec: SupervisorSpec
    x0: np.ndarray
    t0: float
    t1: float
    t_eval: np.ndarray
    rtol: float
    atol: float
    max_step: float
    first_step: float | None
    max_switches: int
    max_steps: int
    settle_level: float | None
    tail_start: float
    event_points: int
    blow_up: float
    n_output: int
    n_control: int
    n_disturbance: int
    keep_log: bool = True
    restart_step: str = "previous"
    """First step size of the solver restarted after a switch (or a breakpoint): ``"previous"``
    (the default) takes the step-size proposal of the last accepted step (capped by the
    segment and ``max_step``); ``"select"`` runs scipy's ``select_initial_step`` afresh (one
    extra right-hand-side evaluation, and often a smaller first step).  Both engines implement
    both; a user's ``first_step`` overrides either.  The very first segment always selects."""
    lazy_dense: bool = True
    """Numba engine, DOP853: evaluate the three extra dense-output stages only on steps where an
    interpolated value can matter (a guard, a peak, the blow-up level or a sample within reach of
    the interior points on the dense output's cubic Hermite part); ``False`` evaluates them on
    every step.  The results are the same either way wherever both paths see the same stages
    (docs/engines.md); the scipy engine ignores the option (scipy forms its dense output itself)."""
    breakpoints: np.ndarray = field(default_factory=lambda: _NO_BREAKPOINTS)
    """The system's declared breakpoints inside ``(t0, t1)``, increasing and distinct (read-only):
    every integration segment ends at the next one (docs/numerics.md)."""
    control_lengths: tuple = ()
    """The length of each mode's control at ``(t0, x0)`` (by mode index; 0 without control)."""


def _as_float(v, field):
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise ConfigError(field, f"must be a number, got {v!r}") from None
    if math.isnan(f):
        raise ConfigError(field, "is NaN")
    return f


def _positive(v, field, allow_inf=False):
    f = _as_float(v, field)
    if f <= 0.0 or (not allow_inf and not math.isfinite(f)):
        raise ConfigError(field, f"must be {'> 0' if allow_inf else 'finite and > 0'}, got {v!r}")
    return f


def _flag(v, field):
    if not isinstance(v, (bool, np.bool_)):
        raise ConfigError(field, f"must be True or False, got {v!r}")
    return bool(v)


def _vector(value, field, n=None):
    if np.iscomplexobj(value):
        raise ConfigError(field, "returned complex values; the state, output and control are real")
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(field, f"must be an array of numbers, got {type(value).__name__}") from None
    if a.ndim == 0:
        a = a.reshape(1)
    if a.ndim != 1:
        raise ConfigError(field, f"must be 1-D, got shape {a.shape}")
    if n is not None and a.shape[0] != n:
        raise ConfigError(field, f"must have shape ({n},), got {a.shape}")
    return a


def check_vector_result(value, field, n=None, allow_empty=False) -> np.ndarray:
    """Validate what a user function returned: a 1-D float array (of length ``n``)."""
    a = _vector(value, field, n)
    if a.shape[0] == 0 and not allow_empty:
        raise ConfigError(field, "returned an empty array")
    return a


_FLOAT_TYPES = frozenset((float, np.float64))


def _probe(value, field, n=None, allow_empty=False, finite=False) -> int:
    """Validate a user function's result (:func:`check_vector_result`, and finiteness); returns its length.

    A tuple of Python floats (what fast user functions return) is checked without numpy.
    """
    if type(value) is tuple and set(map(type, value)) <= _FLOAT_TYPES:  # (complex is no float type)
        k = len(value)
        if n is not None and k != n:
            raise ConfigError(field, f"must have shape ({n},), got ({k},)")
        if k == 0 and not allow_empty:
            raise ConfigError(field, "returned an empty array")
        if finite and not all(map(math.isfinite, value)):
            raise ConfigError(field, "returned a non-finite value")
        return k
    a = check_vector_result(value, field, n, allow_empty)
    if finite and not np.all(np.isfinite(a)):
        raise ConfigError(field, "returned a non-finite value")
    return int(a.shape[0])


_SPEC_CACHE: dict = {}
_TEVAL_CACHE: dict = {}


def _spec(supervisor: Supervisor, mode_names) -> SupervisorSpec:
    """``supervisor.spec(mode_names)``, built once per supervisor object (supervisors are frozen)."""
    key = (id(supervisor), tuple(mode_names))
    hit = _SPEC_CACHE.get(key)
    if hit is not None and hit[0] is supervisor:
        return hit[1]
    spec = supervisor.spec(mode_names)
    if len(_SPEC_CACHE) > 256:
        _SPEC_CACHE.clear()
    _SPEC_CACHE[key] = (supervisor, spec)
    return spec


def _linspace(t0: float, t1: float, ns: int) -> np.ndarray:
    """``np.linspace(t0, t1, ns)`` (read-only, cached: every call of a study asks for the same grid)."""
    key = (t0, t1, ns)
    te = _TEVAL_CACHE.get(key)
    if te is None:
        te = np.linspace(t0, t1, ns)
        te.setflags(write=False)
        if len(_TEVAL_CACHE) > 64:
            _TEVAL_CACHE.clear()
        _TEVAL_CACHE[key] = te
    return te


def validate_tolerance(value, field, n):
    """A scalar or length-``n`` array of positive finite tolerances."""
    if type(value) is float:
        if not (math.isfinite(value) and value > 0.0):
            raise ConfigError(field, f"must be finite and > 0, got {value!r}")
        return value
    a = np.asarray(value, dtype=float) if not isinstance(value, str) else None
    if a is None or a.ndim > 1 or (a.ndim == 1 and a.shape[0] != n):
        raise ConfigError(field, f"must be a positive number (or {n} of them), got {value!r}")
    if np.any(np.isnan(a)) or np.any(a <= 0) or not np.all(np.isfinite(a)):
        raise ConfigError(field, f"must be finite and > 0, got {value!r}")
    return float(a) if a.ndim == 0 else a


def _options(o: dict[str, Any], n: int, t0: float, t1: float) -> tuple:
    """The validated numeric options of a request (raises :class:`ConfigError`)."""
    rtol = validate_tolerance(o["rtol"], "rtol", n)
    atol = validate_tolerance(o["atol"], "atol", n)
    max_step = math.inf if o["max_step"] is None else _positive(o["max_step"], "max_step", allow_inf=True)
    first_step = None if o["first_step"] is None else _positive(o["first_step"], "first_step")
    # limits beyond 2**62 are no limit in practice; capped so that they fit the engines' int64 counters
    max_switches = min(_int_at_least(o["max_switches"], "max_switches", 0), INT_LIMIT)
    max_steps = min(_int_at_least(o["max_steps"], "max_steps", 1), INT_LIMIT)
    event_points = _int_at_least(o["event_points"], "event_points", 1)
    blow_up = _positive(o["blow_up"], "blow_up", allow_inf=True)
    settle = None if o["settle_level"] is None else _positive(o["settle_level"], "settle_level")
    tail = _as_float(o["tail_fraction"], "tail_fraction")
    if not 0.0 < tail <= 1.0:
        raise ConfigError("tail_fraction", f"must lie in (0, 1], got {tail}")
    tail_start = t1 - tail * (t1 - t0)

    if o["t_eval"] is not None:
        te = _vector(o["t_eval"], "t_eval")
        if np.any(~np.isfinite(te)):
            raise ConfigError("t_eval", "must be finite")
        if np.any(np.diff(te) <= 0):
            raise ConfigError("t_eval", "must be strictly increasing")
        if te.size and (te[0] < t0 or te[-1] > t1):
            raise ConfigError("t_eval", f"must lie within t_span = ({t0}, {t1})")
    else:
        ns = _int_at_least(o["n_samples"], "n_samples", 0)
        te = _linspace(t0, t1, ns) if ns >= 2 else (np.array([t1]) if ns == 1 else np.zeros(0))

    return (rtol, atol, max_step, first_step, max_switches, max_steps, event_points, blow_up, settle, tail_start, te,
            _flag(o["keep_log"], "keep_log"), _restart_step(o["restart_step"]), _flag(o["lazy_dense"], "lazy_dense"))


_OPT_CACHE: dict = {}


def _cached_options(opts: dict[str, Any], n: int, t0: float, t1: float) -> tuple:
    """:func:`_options`, once per distinct request (options typed and hashable; a study repeats them)."""
    try:
        key = (n, t0, t1, tuple((k, type(v), v) for k, v in opts.items()))
        hit = _OPT_CACHE.get(key)
    except TypeError:  # an array among the options: validate afresh
        return _options({**DEFAULTS, **opts}, n, t0, t1)
    if hit is None:
        hit = _options({**DEFAULTS, **opts}, n, t0, t1)
        if hit[10].flags.writeable:
            hit[10].setflags(write=False)
        if len(_OPT_CACHE) > 256:
            _OPT_CACHE.clear()
        _OPT_CACHE[key] = hit
    return hit


def prepare(system: SwitchedSystem, supervisor: Supervisor, x0, t_span, opts: dict[str, Any]) -> Problem:
    """Validate a request and return its :class:`Problem` (raises :class:`ConfigError`)."""
    unknown = set(opts) - set(DEFAULTS)
    if unknown:
        raise ConfigError(sorted(unknown)[0], f"unknown option; known options are {sorted(DEFAULTS)}")
    if not isinstance(system, SwitchedSystem):
        raise ConfigError("system", f"must be a SwitchedSystem, got {type(system).__name__}")
    if not isinstance(supervisor, Supervisor):
        raise ConfigError("supervisor", f"must be a supervisor, got {type(supervisor).__name__}")
    spec = _spec(supervisor, system.mode_names)

    # horizon
    if isinstance(t_span, (str, bytes)) or not hasattr(t_span, "__len__") or len(t_span) != 2:
        raise ConfigError("t_span", f"must be a pair (t0, t1), got {t_span!r}")
    t0 = _as_float(t_span[0], "t_span[0]")
    t1 = _as_float(t_span[1], "t_span[1]")
    if not (math.isfinite(t0) and math.isfinite(t1)):
        raise ConfigError("t_span", f"must be finite, got {t_span!r}")
    if not t1 > t0:
        raise ConfigError("t_span", f"must satisfy t1 > t0 (empty or reversed span), got {t_span!r}")

    # initial state
    n = system.n_state
    try:
        x0a = np.asarray(x0, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError("x0", f"must be an array of {n} numbers") from None
    if x0a.shape != (n,):
        raise ConfigError("x0", f"must have shape ({n},), got {x0a.shape}")
    if not all(map(math.isfinite, x0a.tolist())):
        bad = np.flatnonzero(~np.isfinite(x0a))
        raise ConfigError(f"x0[{bad[0]}]", f"must be finite, got {x0a[bad[0]]}")
    x0a = x0a.copy()

    (rtol, atol, max_step, first_step, max_switches, max_steps, event_points, blow_up, settle, tail_start, te,
     keep_log, restart_step, lazy_dense) = _cached_options(opts, n, t0, t1)

    breakpoints = _breakpoints(system, t0, t1)

    # probe the user's functions once at (t0, x0); a numba-compiled function is probed through its Python
    # version (Python checks its indices: an rhs reading x[n] fails here, not silently in compiled code)
    dist = _python_version(system.disturbance_fn())
    try:
        d0 = dist(t0)
    except Exception as exc:
        raise ConfigError("system.disturbance", f"raised {type(exc).__name__} at t0: {exc}") from exc
    _probe(d0, "system.disturbance(t0)", allow_empty=system.disturbance is None, finite=True)
    d0 = np.asarray(d0, dtype=float).reshape(-1)
    try:
        y0 = _python_version(system.output)(x0a)
    except Exception as exc:
        raise ConfigError("system.output", f"raised {type(exc).__name__} at x0: {exc}") from exc
    n_output = _probe(y0, "system.output(x0)", finite=True)
    n_control = 0
    control_lengths = [0] * len(spec.mode_names)
    used = sorted(set(int(i) for i in spec.mode_index))
    for i in used:
        name = spec.mode_names[i]
        mode = system.modes[name]
        try:
            dx = _python_version(mode.rhs)(t0, x0a.copy(), d0)
        except Exception as exc:
            raise ConfigError(f"system.modes[{name!r}].rhs", f"raised {type(exc).__name__} at (t0, x0): {exc}") from exc
        _probe(dx, f"system.modes[{name!r}].rhs(t0, x0, d)", n)
        if mode.control is not None:
            try:
                u = _python_version(mode.control)(t0, x0a.copy())
            except Exception as exc:
                raise ConfigError(f"system.modes[{name!r}].control", f"raised {type(exc).__name__}: {exc}") from exc
            control_lengths[i] = _probe(u, f"system.modes[{name!r}].control(t0, x0)")
            n_control = max(n_control, control_lengths[i])
    if spec.kind != 0 and spec.dwell_fn is not None:
        pass  # probed when the supervisor was built

    return Problem(
        system=system,
        supervisor=supervisor,
        spec=spec,
        x0=x0a,
        t0=t0,
        t1=t1,
        t_eval=te,
        rtol=rtol,
        atol=atol,
        max_step=max_step,
        first_step=first_step,
        max_switches=max_switches,
        max_steps=max_steps,
        settle_level=settle,
        tail_start=tail_start,
        event_points=event_points,
        blow_up=blow_up,
        n_output=n_output,
        n_control=n_control,
        n_disturbance=d0.shape[0],
        keep_log=keep_log,
        restart_step=restart_step,
        lazy_dense=lazy_dense,
        breakpoints=breakpoints,
        control_lengths=tuple(control_lengths),
    )


def _python_version(fn):
    """The Python function behind a numba dispatcher (``fn`` itself otherwise)."""
    py = getattr(fn, "py_func", None)
    return py if callable(py) and type(fn).__module__.startswith("numba") else fn


_NO_BREAKPOINTS = np.zeros(0)
_NO_BREAKPOINTS.setflags(write=False)


def _breakpoints(system: SwitchedSystem, t0: float, t1: float) -> np.ndarray:
    """The system's declared breakpoints strictly inside ``(t0, t1)``, increasing, distinct, read-only."""
    bp = system.breakpoints
    if bp is None:
        return _NO_BREAKPOINTS
    if callable(bp):
        try:
            bp = bp(t0, t1)
        except Exception as exc:
            raise ConfigError("system.breakpoints", f"raised {type(exc).__name__} for the span ({t0}, {t1}): "
                                                    f"{exc}") from exc
    a = _validate_times(bp, "system.breakpoints")
    a = np.unique(a[(a > t0) & (a < t1)])
    a = np.ascontiguousarray(a, dtype=float)
    a.setflags(write=False)
    return a


def _restart_step(v):
    if not isinstance(v, str) or v not in RESTART_STEPS:
        raise ConfigError("restart_step", f"must be one of {list(RESTART_STEPS)}, got {v!r}")
    return v
