"""Switched systems: modes (closed loops), the output and the disturbance."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import numpy as np

from .._validate import times
from ..errors import ConfigError

__all__ = ["Mode", "SwitchedSystem", "closed_loop"]

Rhs = Callable[[float, np.ndarray, np.ndarray], np.ndarray]
Control = Callable[[float, np.ndarray], np.ndarray]

STATIC_LENGTH = "__supervisory_static_length__"
"""Attribute set by :mod:`supervisory.models` on a generated *affine* function (a linear family's
controls, and its right-hand sides when it has no disturbance inputs): the fixed length of the tuple it returns.  Such a
function is sums of products of floats, so it cannot raise, and ``engine.problem.prepare`` need not
call it at ``(t0, x0)`` to learn its length (docs/models.md, "Generated functions")."""

ZERO_DISTURBANCE = "__supervisory_zero_disturbance__"
"""Attribute :func:`supervisory.models.linear_family` sets on the ``d = 0`` it generates (a family with
disturbance inputs and no disturbance given): method ``"expm"`` integrates only such a family exactly."""

CALLS_USER = "__supervisory_calls_user__"
"""Attribute of a generated function that calls the user's own functions (a linear family on a
``control.NonlinearIOSystem``): ``{global name: (field, value)}``, e.g. ``{"UPD": ("plant.updfcn", f)}``, so
that an engine that cannot compile it names the user's function, not the generated one."""

DISTURBANCE_LENGTH = "__supervisory_disturbance_length__"
"""Attribute set by :mod:`supervisory.models` on a generated right-hand side: how many disturbance values it
reads (``d[0..k-1]``, the columns of ``E``); ``engine.problem.prepare`` checks the disturbance against it."""

GENERATED_MODULE_PREFIX = "supervisory_models_gen_"
"""The module name of every function :mod:`supervisory.models` generates (``models/_codegen.py``)."""


def _generated(fn):
    """The Python function of ``fn`` if it comes from a module :mod:`supervisory.models` generated, else ``None``."""
    py = getattr(fn, "py_func", fn)
    return py if (getattr(py, "__module__", None) or "").startswith(GENERATED_MODULE_PREFIX) else None


def _declared(fn, attr: str, low: int) -> int | None:
    """The integer ``>= low`` that ``attr`` declares on a generated function, else ``None`` (on anything else
    the attribute is ignored: a user's own function is always probed)."""
    py = _generated(fn)
    k = getattr(py, attr, None) if py is not None else None
    return k if type(k) is int and k >= low else None


def disturbance_length(fn) -> int | None:
    """How many disturbance values a generated right-hand side reads (:data:`DISTURBANCE_LENGTH`), else ``None``."""
    return _declared(fn, DISTURBANCE_LENGTH, 0)


def static_length(fn) -> int | None:
    """The declared result length of a generated affine function (:data:`STATIC_LENGTH`), else ``None``."""
    return _declared(fn, STATIC_LENGTH, 1)


@dataclass(frozen=True)
class Mode:
    """One closed-loop system ``x' = rhs(t, x, d)`` of the family (1).

    Parameters
    ----------
    rhs
        ``rhs(t, x, d) -> dx`` with ``x`` of shape ``(n,)`` and ``d`` the
        disturbance (shape ``(m,)``, empty when the system has none).
    control
        Optional ``control(t, x) -> u``: the control this mode applies, used by
        the control-effort metrics (``J_u``, peak ``|u|``).  ``None`` means no
        control (``u = 0``).
    name
        Optional display name (the key in :attr:`SwitchedSystem.modes` is used
        when empty).
    plant
        Optional ``plant(t, x, u, d) -> dx`` with ``rhs(t, x, d) = plant(t, x, control(t, x), d)``:
        kept by :func:`closed_loop` and the linear and symbolic models, so that a sampled
        supervisor can hold the control between samples (docs/sampled.md).
    """

    rhs: Rhs
    control: Control | None = None
    name: str = ""
    plant: Callable | None = None


def closed_loop(plant: Callable, controller: Control, name: str = "") -> Mode:
    """Build a :class:`Mode` from ``plant(t, x, u, d) -> dx`` and ``controller(t, x) -> u``.

    The returned mode reports ``controller`` as its control and keeps ``plant`` (for held
    control, docs/sampled.md).
    """
    if not callable(plant):
        raise ConfigError("plant", "must be callable plant(t, x, u, d)")
    if not callable(controller):
        raise ConfigError("controller", "must be callable controller(t, x)")

    def rhs(t, x, d):
        return plant(t, x, controller(t, x), d)

    return Mode(rhs=rhs, control=controller, name=name, plant=plant)


def _zero_disturbance(t):
    return np.zeros(0)


@dataclass(frozen=True)
class SwitchedSystem:
    """A family of modes sharing a state space, an output ``y = h(x)`` and a disturbance.

    Parameters
    ----------
    modes
        Mapping from mode name to :class:`Mode`.
    output
        ``output(x) -> y``; the supervisor watches ``s = |y|`` (Euclidean norm).
    n_state
        Dimension ``n`` of the state.
    disturbance
        Optional ``disturbance(t) -> d`` (a 1-D array); ``None`` for no disturbance.
    params
        Free-form metadata (the case studies store their parameters here).
    breakpoints
        Declared discontinuities (like DifferentialEquations.jl's ``tstops``): a sequence of
        times, or a callable ``breakpoints(t0, t1) -> times`` giving those of a span.  Every
        integration segment ends exactly at the next breakpoint, and on each segment the user's
        functions are evaluated at times one ulp inside a breakpoint that bounds it (their
        one-sided values), so a jump or a pulse of the disturbance narrower than a step is never
        stepped over.  Times outside the run's span are ignored (docs/numerics.md).
    """

    modes: Mapping[str, Mode]
    output: Callable[[np.ndarray], np.ndarray]
    n_state: int
    disturbance: Callable[[float], np.ndarray] | None = None
    params: Mapping[str, object] = field(default_factory=dict)
    breakpoints: Sequence[float] | Callable[[float, float], Sequence[float]] | None = None

    def __post_init__(self):
        if not isinstance(self.modes, Mapping) or not self.modes:
            raise ConfigError("system.modes", "must be a non-empty mapping name -> Mode")
        for name, m in self.modes.items():
            if not isinstance(name, str) or not name:
                raise ConfigError("system.modes", f"mode names must be non-empty strings, got {name!r}")
            if not isinstance(m, Mode):
                raise ConfigError(f"system.modes[{name!r}]", f"must be a Mode, got {type(m).__name__}")
            if not callable(m.rhs):
                raise ConfigError(f"system.modes[{name!r}].rhs", "must be callable rhs(t, x, d)")
            if m.control is not None and not callable(m.control):
                raise ConfigError(f"system.modes[{name!r}].control", "must be callable control(t, x) or None")
        if not callable(self.output):
            raise ConfigError("system.output", "must be callable output(x)")
        if isinstance(self.n_state, bool) or not isinstance(self.n_state, (int, np.integer)) or self.n_state < 1:
            raise ConfigError("system.n_state", f"must be a positive integer, got {self.n_state!r}")
        if self.disturbance is not None and not callable(self.disturbance):
            raise ConfigError("system.disturbance", "must be callable disturbance(t) or None")
        bp = self.breakpoints
        if bp is not None and not callable(bp):
            a = np.unique(times(bp, "system.breakpoints"))
            a.setflags(write=False)
            object.__setattr__(self, "breakpoints", a)

    @property
    def mode_names(self) -> tuple[str, ...]:
        return tuple(self.modes)

    def disturbance_fn(self) -> Callable[[float], np.ndarray]:
        """The disturbance as a callable (a zero-length one when there is none)."""
        return self.disturbance if self.disturbance is not None else _zero_disturbance

    def with_disturbance(self, disturbance) -> "SwitchedSystem":
        """A copy of this system with another disturbance."""
        return SwitchedSystem(dict(self.modes), self.output, self.n_state, disturbance, dict(self.params),
                              breakpoints=self.breakpoints)
