"""The run options: defaults, validation and one frozen :class:`Options` (shared by the engines).

``simulate(..., **options)`` → :func:`options` → :class:`Options` (a field of
:class:`supervisory.engine.problem.Problem`); the numba engine packs them into its option
arrays (``engine/numba/layout.py``).  The engines and their methods are checked here too, before
any user function is called.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from .._validate import int_at_least as _int_at_least
from ..errors import ConfigError

ENGINES = ("scipy", "numba")
"""The engines: ``"scipy"`` (scipy's ``OdeSolver`` classes, any Python callables) and ``"numba"`` (compiled)."""

NUMBA_METHODS = ("DOP853", "DOPRI5", "RK45", "expm")
"""The numba engine's methods (``"RK45"`` is an alias of ``"DOPRI5"``, the tableau of scipy's ``RK45``;
``"expm"``: the exact propagators of a linear family's modes, docs/engines.md "Linear modes, exactly")."""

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
class Options:
    """The validated options of one request (see :func:`supervisory.simulate` for their meaning).

    ``tail_start`` is the start of the ``J_a`` window (``t1 - tail_fraction (t1 - t0)``) and
    ``t_eval`` the sample times (from ``n_samples`` or ``t_eval``, read-only); limits beyond
    ``INT_LIMIT`` are capped to it.
    """

    engine: str
    method: Any
    """A method name, or (scipy engine) an ``OdeSolver`` class."""
    rtol: Any
    atol: Any
    max_step: float
    first_step: float | None
    max_switches: int
    max_steps: int
    event_points: int
    blow_up: float
    settle_level: float | None
    tail_start: float
    t_eval: np.ndarray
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


def check_engine(engine) -> str:
    """``engine`` if it is one of :data:`ENGINES`, else ``ConfigError("engine")``."""
    if not isinstance(engine, str) or engine not in ENGINES:
        raise ConfigError("engine", f"unknown engine {engine!r}; choose one of {list(ENGINES)}")
    return engine


def check_method(engine: str, method):
    """The method of ``engine`` (a name, or a scipy ``OdeSolver`` class), else ``ConfigError("method")``."""
    if engine == "numba":
        if not isinstance(method, str):
            raise ConfigError("method", f"the numba engine takes a method name ('DOP853', 'DOPRI5' or 'expm'), "
                                        f"got {method!r}")
        if method not in NUMBA_METHODS:
            raise ConfigError("method", f"unknown numba method {method!r}; choose 'DOP853' or 'DOPRI5' "
                                        f"(alias 'RK45'), 'expm' for a linear family, or engine='scipy' for "
                                        f"implicit methods")
        return method
    solver_class(method)
    return method


SCIPY_METHODS = ("RK23", "RK45", "DOP853", "Radau", "BDF", "LSODA")
"""The scipy engine's method names (scipy's ``OdeSolver`` classes of these names; a class itself is accepted too)."""


def solver_class(method):
    """The ``OdeSolver`` class of a scipy method name (or the class itself), else ``ConfigError("method")``."""
    from scipy import integrate  # (heavy: only for the scipy engine)

    if isinstance(method, str):
        if method == "expm":
            raise ConfigError("method", "'expm' (the exact propagators of linear modes) runs on engine='numba'")
        if method not in SCIPY_METHODS:
            raise ConfigError("method", f"unknown scipy method {method!r}; choose one of {sorted(SCIPY_METHODS)}")
        return getattr(integrate, method)
    if isinstance(method, type) and issubclass(method, integrate.OdeSolver):
        return method
    raise ConfigError("method", f"must be a method name or an OdeSolver class, got {method!r}")


def _as_float(v, field):
    if isinstance(v, (bool, np.bool_, str, bytes)):  # (float(True) is 1.0, float("1e-3") parses: neither is meant)
        raise ConfigError(field, f"must be a number, got {v!r}")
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


def _flag(v, field):
    if not isinstance(v, (bool, np.bool_)):
        raise ConfigError(field, f"must be True or False, got {v!r}")
    return bool(v)


MAX_EVENT_POINTS = 10_000
"""The most ``event_points`` accepted (4 by default; docs/numerics.md)."""

MAX_SAMPLES = 100_000_000
"""The most samples ``n_samples`` may ask for (10^8 samples of a 10-state run are ~11 GB)."""

_TEVAL_CACHE: dict = {}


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
    if isinstance(value, (bool, np.bool_)) or (isinstance(value, (list, tuple))
                                               and any(isinstance(v, (bool, np.bool_)) for v in value)):
        raise ConfigError(field, f"must be a positive number (or {n} of them), got {value!r}")
    try:
        a = np.asarray(value, dtype=float) if not isinstance(value, (str, bytes)) else None
    except (TypeError, ValueError):
        a = None
    if a is not None and a.dtype == bool:
        a = None
    if a is None or a.ndim > 1 or (a.ndim == 1 and a.shape[0] != n):
        raise ConfigError(field, f"must be a positive number (or {n} of them), got {value!r}")
    if np.any(np.isnan(a)) or np.any(a <= 0) or not np.all(np.isfinite(a)):
        raise ConfigError(field, f"must be finite and > 0, got {value!r}")
    return float(a) if a.ndim == 0 else a


def _options(o: dict[str, Any], n: int, t0: float, t1: float, engine: str, method) -> Options:
    """The validated options of a request (raises :class:`ConfigError`)."""
    method = check_method(engine, method)
    rtol = validate_tolerance(o["rtol"], "rtol", n)
    atol = validate_tolerance(o["atol"], "atol", n)
    max_step = math.inf if o["max_step"] is None else _positive(o["max_step"], "max_step", allow_inf=True)
    first_step = None if o["first_step"] is None else _positive(o["first_step"], "first_step")
    # limits beyond 2**62 are no limit in practice; capped so that they fit the engines' int64 counters
    max_switches = min(_int_at_least(o["max_switches"], "max_switches", 0), INT_LIMIT)
    max_steps = min(_int_at_least(o["max_steps"], "max_steps", 1), INT_LIMIT)
    event_points = _int_at_least(o["event_points"], "event_points", 1)
    if event_points > MAX_EVENT_POINTS:  # (the engines keep a work row per point)
        raise ConfigError("event_points", f"must be at most {MAX_EVENT_POINTS} (interior points of every step at "
                                          f"which the guards are checked), got {event_points:,}")
    blow_up = _positive(o["blow_up"], "blow_up", allow_inf=True)
    settle = None if o["settle_level"] is None else _positive(o["settle_level"], "settle_level")
    tail = _as_float(o["tail_fraction"], "tail_fraction")
    if not 0.0 < tail <= 1.0:
        raise ConfigError("tail_fraction", f"must lie in (0, 1], got {tail}")
    tail_start = t1 - tail * (t1 - t0)
    if not tail_start < t1:  # (t1 - t0 below the resolution of time near t1: the J_a window rounds to nothing)
        raise ConfigError("t_span", f"({t0}, {t1}) is too short for its magnitude: the J_a window, its last "
                                    f"tail_fraction = {tail}, is below the spacing of doubles near t1 (J_a would "
                                    f"divide by zero); shift t_span nearer 0 or widen it")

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
        if ns > MAX_SAMPLES:  # (every sample is kept: x, y, s and the mode, ~(n + 4) doubles each)
            raise ConfigError("n_samples", f"must be at most {MAX_SAMPLES:,} (every sample of the state is kept "
                                           f"in memory), got {ns:,}; use fewer, or give t_eval")
        te = _linspace(t0, t1, ns) if ns >= 2 else (np.array([t1]) if ns == 1 else np.zeros(0))

    return Options(
        engine=engine, method=method, rtol=rtol, atol=atol, max_step=max_step, first_step=first_step,
        max_switches=max_switches, max_steps=max_steps, event_points=event_points, blow_up=blow_up,
        settle_level=settle, tail_start=tail_start, t_eval=te, keep_log=_flag(o["keep_log"], "keep_log"),
        restart_step=_restart_step(o["restart_step"]), lazy_dense=_flag(o["lazy_dense"], "lazy_dense"))


_OPT_CACHE: dict = {}


def options(opts: Mapping[str, Any], n: int, t0: float, t1: float, engine: str = "scipy",
            method="DOP853") -> Options:
    """The validated :class:`Options` of a request with ``n`` states over ``(t0, t1)`` (raises :class:`ConfigError`).

    Unknown option names, the engine and the method are checked first.  Validated once per
    distinct request (options typed and hashable; a study repeats them).
    """
    unknown = set(opts) - set(DEFAULTS)
    if unknown:
        raise ConfigError(sorted(unknown)[0], f"unknown option; known options are {sorted(DEFAULTS)}")
    check_engine(engine)
    try:
        key = (n, t0, t1, engine, method, tuple((k, type(v), v) for k, v in opts.items()))
        hit = _OPT_CACHE.get(key)
    except TypeError:  # an array among the options: validate afresh
        return _options({**DEFAULTS, **opts}, n, t0, t1, engine, method)
    if hit is None:
        hit = _options({**DEFAULTS, **opts}, n, t0, t1, engine, method)
        if hit.t_eval.flags.writeable:
            hit.t_eval.setflags(write=False)
        if len(_OPT_CACHE) > 256:
            _OPT_CACHE.clear()
        _OPT_CACHE[key] = hit
    return hit


def _restart_step(v):
    if not isinstance(v, str) or v not in RESTART_STEPS:
        raise ConfigError("restart_step", f"must be one of {list(RESTART_STEPS)}, got {v!r}")
    return v
