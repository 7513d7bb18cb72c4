"""Validation of a simulation request and its normalised form, shared by the engines.

Everything the user gave is checked here, before any integration: the initial
state, the horizon, the tolerances, the supervisor against the system, and the
shapes of what the user's functions return at ``(t_0, x_0)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from .._validate import times as _validate_times
from ..core.sampled import SampledSupervisor
from ..core.supervisors import Supervisor, SupervisorSpec
from ..core.system import SwitchedSystem, disturbance_length, static_length
from ..errors import ConfigError
from . import expm
from .options import DEFAULTS, Options, _as_float, _vector, check_engine, check_method, options
from .sampling import plan as sampling_plan


@dataclass(frozen=True)
class Problem:
    """A validated simulation request: the system, the supervisor, the initial state, the horizon and the options."""

    system: SwitchedSystem
    supervisor: Supervisor
    spec: SupervisorSpec
    x0: np.ndarray
    t0: float
    t1: float
    options: Options
    """The validated run options (engine, method, tolerances, limits, sample times)."""
    n_output: int
    n_control: int
    n_disturbance: int
    breakpoints: np.ndarray = field(default_factory=lambda: _NO_BREAKPOINTS)
    """The system's declared breakpoints inside ``(t0, t1)``, increasing and distinct (read-only):
    every integration segment ends at the next one (docs/numerics.md)."""
    control_lengths: tuple = ()
    """The length of each mode's control at ``(t0, x0)`` (by mode index; 0 without control)."""
    sampling: Any = None
    """The :class:`~supervisory.engine.sampling.SamplingPlan` of a sampled supervisor (else ``None``)."""
    fingerprint: tuple = ()
    """Method ``"expm"``: what it reads of the system (:func:`.expm.fingerprint`), as validated here (the
    numba driver's arrays hold while it is the same, compared by identity first)."""
    memo: dict = field(default_factory=dict, compare=False, repr=False)
    """What an engine derived from this request's functions (the numba engine's compiled system function and
    its snapshot of what numba froze), shared by the requests :func:`prepare` makes from one validated
    template (the same functions: checked by identity on each), and by nothing else."""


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


def prepare(system: SwitchedSystem, supervisor: Supervisor, x0, t_span, opts: Mapping[str, Any], *,
            engine: str = "scipy", method="DOP853") -> Problem:
    """Validate a request and return its :class:`Problem` (raises :class:`ConfigError`).

    The option names, the engine and the method are checked before anything else; the user's
    functions are probed last.
    """
    unknown = set(opts) - set(DEFAULTS)
    if unknown:
        raise ConfigError(sorted(unknown)[0], f"unknown option; known options are {sorted(DEFAULTS)}")
    check_engine(engine)
    check_method(engine, method)
    if not isinstance(system, SwitchedSystem):
        raise ConfigError("system", f"must be a SwitchedSystem, got {type(system).__name__}")
    if not isinstance(supervisor, Supervisor):
        raise ConfigError("supervisor", f"must be a supervisor, got {type(supervisor).__name__}")
    key, fns = _prepared_key(system, supervisor, t_span, opts, engine, method)
    if method == expm.METHOD:  # (what the exact method reads: the closed loops' metadata too)
        fns = fns + (expm.fingerprint(system),)
    hit = _PREPARED.get(key) if key is not None else None
    if hit is not None and hit[0] is system and hit[1] is supervisor and _same(hit[2], fns):
        # the same request but x0, with nothing probed at x0 but the output: only x0 and y(x0) are checked
        P = hit[3]
        x0a = _initial_state(x0, system.n_state)
        _output_at(system, x0a)
        Q = object.__new__(Problem)  # (a copy of the frozen dataclass with its x0: no __init__ run again)
        Q.__dict__.update(P.__dict__)
        object.__setattr__(Q, "x0", x0a)
        return Q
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
    x0a = _initial_state(x0, n)

    opt = options(opts, n, t0, t1, engine, method)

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
    used = sorted(set(int(i) for i in spec.mode_index))
    for i in used:  # a generated rhs reads a known number of disturbance values
        k_d = disturbance_length(system.modes[spec.mode_names[i]].rhs)
        if k_d is not None and d0.shape[0] != k_d:
            raise ConfigError("system.disturbance", f"returns {d0.shape[0]} values at t0, the family's right-hand "
                                                    f"sides read {k_d} (its disturbance inputs: the columns of E)")
    n_output = _output_at(system, x0a)
    at_x0 = False  # whether a function other than the output was probed at x0 (then no template is kept)
    n_control = 0
    control_lengths = [0] * len(spec.mode_names)
    for i in used:
        name = spec.mode_names[i]
        mode = system.modes[name]
        # (a linear family's generated affine functions declare their length and cannot raise: not called)
        if static_length(mode.rhs) != n:
            at_x0 = True
            try:
                dx = _python_version(mode.rhs)(t0, x0a.copy(), d0)
            except Exception as exc:
                raise ConfigError(f"system.modes[{name!r}].rhs",
                                  f"raised {type(exc).__name__} at (t0, x0): {exc}") from exc
            _probe(dx, f"system.modes[{name!r}].rhs(t0, x0, d)", n)
        if mode.control is not None:
            k_u = static_length(mode.control)
            if k_u is None:
                at_x0 = True
                try:
                    u = _python_version(mode.control)(t0, x0a.copy())
                except Exception as exc:
                    raise ConfigError(f"system.modes[{name!r}].control", f"raised {type(exc).__name__}: {exc}") from exc
                k_u = _probe(u, f"system.modes[{name!r}].control(t0, x0)")
            control_lengths[i] = k_u
            n_control = max(n_control, control_lengths[i])
    if method == expm.METHOD:  # the exact propagators of a linear family (docs/engines.md, "Linear modes, exactly")
        expm.check(system, spec, isinstance(supervisor, SampledSupervisor), _python_version)
    sampling = None
    if isinstance(supervisor, SampledSupervisor):
        sampling = sampling_plan(supervisor, spec, t0, t1, n_output, [system.modes[nm] for nm in spec.mode_names])
        if sampling.hold_control:  # the plants a held control drives, probed at (t0, x0, u(t0, x0), d(t0))
            for i in used:
                name = spec.mode_names[i]
                mode = system.modes[name]
                if mode.control is None:
                    continue  # nothing to hold: the mode runs its own rhs (docs/sampled.md)
                u0 = np.asarray(_python_version(mode.control)(t0, x0a.copy()), dtype=float).reshape(-1)
                try:
                    dx = _python_version(mode.plant)(t0, x0a.copy(), u0, d0)
                except Exception as exc:
                    raise ConfigError(f"system.modes[{name!r}].plant",
                                      f"raised {type(exc).__name__} at (t0, x0, u): {exc}") from exc
                _probe(dx, f"system.modes[{name!r}].plant(t0, x0, u, d)", n)

    P = Problem(
        system=system,
        supervisor=supervisor,
        spec=spec,
        x0=x0a,
        t0=t0,
        t1=t1,
        options=opt,
        n_output=n_output,
        n_control=n_control,
        n_disturbance=d0.shape[0],
        breakpoints=breakpoints,
        control_lengths=tuple(control_lengths),
        sampling=sampling,
        fingerprint=fns[4] if len(fns) > 4 else (),
    )
    if key is not None and not at_x0 and sampling is None:
        if len(_PREPARED) > 256:
            _PREPARED.clear()
        _PREPARED[key] = (system, supervisor, fns, P)
    return P


_PREPARED: dict = {}
"""Validated requests that probed nothing at ``x0`` but the output (a linear or symbolic family's generated
affine functions declare their lengths): the next request that differs only in ``x0`` reuses its
:class:`Problem` (a study's runs; ``simulate``'s fixed cost per call, docs/engines.md)."""


def _prepared_key(system, supervisor, t_span, opts, engine, method):
    """``(key, functions)`` of a request for :data:`_PREPARED` (``key = None``: not hashable, never reused);
    the functions are the system's, compared by identity on a hit (a system's ``modes`` is a dict)."""
    fns = (system.output, system.disturbance, system.n_state,
           tuple((nm, md.rhs, md.control, md.plant) for nm, md in system.modes.items()))
    try:
        key = (id(system), id(supervisor), engine, method,
               tuple((type(v), v) for v in t_span) if isinstance(t_span, tuple) else None,
               tuple((k, type(v), v) for k, v in opts.items()))
        if key[4] is None:
            return None, fns
        hash(key)
    except TypeError:  # an array among the options or the span: validated afresh
        return None, fns
    return key, fns


def _same(a, b) -> bool:
    """Whether two function tuples of :func:`_prepared_key` hold the very same objects."""
    if len(a) != len(b) or a[2] != b[2] or a[0] is not b[0] or a[1] is not b[1] or len(a[3]) != len(b[3]):
        return False
    if len(a) > 4 and not expm.same(a[4], b[4]):
        return False
    return all(x[0] == y[0] and x[1] is y[1] and x[2] is y[2] and x[3] is y[3] for x, y in zip(a[3], b[3]))


def _initial_state(x0, n: int) -> np.ndarray:
    """``x0`` as a fresh float array of shape ``(n,)``, finite (else ``ConfigError("x0")``)."""
    try:
        x0a = np.asarray(x0, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError("x0", f"must be an array of {n} numbers") from None
    if x0a.shape != (n,):
        raise ConfigError("x0", f"must have shape ({n},), got {x0a.shape}")
    if not all(map(math.isfinite, x0a.tolist())):
        bad = np.flatnonzero(~np.isfinite(x0a))
        raise ConfigError(f"x0[{bad[0]}]", f"must be finite, got {x0a[bad[0]]}")
    return x0a.copy()


def _output_at(system, x0a) -> int:
    """The length of ``system.output(x0)``, probed (a finite result, else ``ConfigError("system.output")``)."""
    try:
        y0 = _python_version(system.output)(x0a)
    except Exception as exc:
        raise ConfigError("system.output", f"raised {type(exc).__name__} at x0: {exc}") from exc
    return _probe(y0, "system.output(x0)", finite=True)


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
