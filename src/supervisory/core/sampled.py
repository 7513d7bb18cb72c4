"""The supervisor on a computer: sampled, noisy, quantized, delayed measurements and held control.

:class:`SampledSupervisor` wraps a hysteresis (eq. 7), dwell-time (eq. 3) or fixed-mode
supervisor.  The exact semantics, and the reasons for each choice, are in docs/sampled.md:

* samples at ``t_k = t0 + offset + k·period`` (``t_k <= t1``);
* measurement ``ŷ_k = Q(h(x(t_k)) + n_k)``, ``ŝ_k = |ŷ_k|``; ``Q`` rounds each component to
  the nearest multiple of its step (ties to even);
* a decision at every sample by the inner supervisor's rule read on samples, taking effect
  at ``t_k + delay``;
* with ``hold_control`` the control is sampled and held as well.

This module only holds and validates the parameters; what depends on the run (the number of
samples, the noise table, the output dimension) is checked when a run is prepared
(``engine/sampling.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..errors import ConfigError
from .supervisors import DwellTimeSupervisor, FixedMode, HysteresisSupervisor, Supervisor

__all__ = ["SampledSupervisor"]


def _positive(v, field: str, *, strict: bool) -> float:
    if isinstance(v, (str, bytes)):  # (float("0.01") would parse it: a number is meant)
        raise ConfigError(field, f"must be a number, got {v!r}")
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise ConfigError(field, f"must be a number, got {v!r}") from None
    if isinstance(v, bool) or not math.isfinite(f):
        raise ConfigError(field, f"must be a finite number, got {v!r}")
    if f < 0.0 or (strict and f == 0.0):
        raise ConfigError(field, f"must be {'>' if strict else '>='} 0, got {f:g}")
    return f


MIN_QUANTIZATION = 1e-200
"""The finest quantization step accepted: ``v / step`` stays finite for ``|v| < 1e108``, far beyond any run
(``blow_up`` ends runs at 1e12 by default)."""


def _per_component(v, field: str, *, strict: bool) -> np.ndarray:
    """A scalar or a sequence of per-output-component values (shape checked when the run is prepared)."""
    if isinstance(v, (str, bytes)) or isinstance(v, bool):
        raise ConfigError(field, f"must be a number or a list of numbers, got {v!r}")
    a = np.asarray(v, dtype=object)
    if a.ndim == 0:
        return np.array([_positive(v, field, strict=strict)])
    if a.ndim != 1 or a.shape[0] == 0:
        raise ConfigError(field, f"must be a number or a list with one value per output component, got shape {a.shape}")
    return np.array([_positive(x, f"{field}[{i}]", strict=strict) for i, x in enumerate(a)])


@dataclass(frozen=True, eq=False)  # eq=False: hashed by identity (the noise may be an array)
class SampledSupervisor(Supervisor):
    """A supervisor that reads the output at sample instants, as a computer does (docs/sampled.md).

    Parameters
    ----------
    inner
        The rule: a :class:`HysteresisSupervisor`, :class:`DwellTimeSupervisor` or :class:`FixedMode`.
    period
        Sample period ``> 0``.
    offset
        First sample at ``t0 + offset``, ``0 <= offset < period``.
    delay
        A decision taken at ``t_k`` takes effect at ``t_k + delay``, ``0 <= delay <= period``.
    noise
        ``None``; a standard deviation ``>= 0`` (scalar, or one per output component) of Gaussian
        noise drawn from ``numpy.random.default_rng(seed)`` for all samples before the run; or an
        array of shape ``(n_samples, p)`` of the noise itself.
    quantization
        ``None`` or a step ``> 0`` (scalar or one per output component): each measured component
        is rounded to the nearest multiple of its step, ties to even.
    seed
        Seed of the noise generator (an integer ``>= 0``).
    hold_control
        Sample and hold the control too: ``u(t) = controller(t_k, x(t_k))`` of the decided mode on
        ``[t_k + delay, t_{k+1} + delay)``, on both engines.  A mode with a controller needs its plant
        kept apart (:func:`~supervisory.closed_loop`, the static gains of the linear models); a mode without
        a controller holds nothing and runs its own right-hand side (docs/sampled.md).
    """

    inner: Supervisor
    period: float
    offset: float = 0.0
    delay: float = 0.0
    noise: Any = None
    quantization: Any = None
    seed: int = 0
    hold_control: bool = False

    def __post_init__(self):
        if isinstance(self.inner, SampledSupervisor):
            raise ConfigError("supervisor.inner", "is already sampled: wrap the hysteresis, dwell-time or fixed "
                                                  "supervisor itself")
        if not isinstance(self.inner, (HysteresisSupervisor, DwellTimeSupervisor, FixedMode)):
            raise ConfigError("supervisor.inner", "must be a HysteresisSupervisor, DwellTimeSupervisor or FixedMode, "
                                                  f"got {type(self.inner).__name__}")
        period = _positive(self.period, "supervisor.period", strict=True)
        offset = _positive(self.offset, "supervisor.offset", strict=False)
        if not offset < period:
            raise ConfigError("supervisor.offset", f"must lie in [0, period) = [0, {period:g}), got {offset:g}")
        delay = _positive(self.delay, "supervisor.delay", strict=False)
        if delay > period:
            raise ConfigError("supervisor.delay", f"must lie in [0, period] = [0, {period:g}], got {delay:g}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ConfigError("supervisor.seed", f"must be an integer >= 0, got {self.seed!r}")
        if not isinstance(self.hold_control, (bool, np.bool_)):
            raise ConfigError("supervisor.hold_control", f"must be true or false, got {self.hold_control!r}")
        noise = self.noise
        if noise is not None:
            a = np.asarray(noise) if not isinstance(noise, (str, bytes)) else None
            if a is not None and a.ndim == 2:
                try:
                    table = np.array(a, dtype=float)
                except (TypeError, ValueError):
                    raise ConfigError("supervisor.noise", "an array of noise must hold numbers") from None
                if not np.all(np.isfinite(table)):
                    raise ConfigError("supervisor.noise", "the noise array holds a NaN or an infinite value")
                noise = ("table", table)
            else:
                noise = ("std", _per_component(noise, "supervisor.noise", strict=False))
        quant = None if self.quantization is None else _per_component(self.quantization, "supervisor.quantization",
                                                                      strict=True)
        if quant is not None and np.any(quant < MIN_QUANTIZATION):
            # (Q(v) = step * rint(v / step): v / step overflows to inf for a subnormal step and any sizeable v)
            raise ConfigError("supervisor.quantization", f"must be at least {MIN_QUANTIZATION:g} (a finer step "
                                                         f"overflows v / step), got {float(np.min(quant)):g}")
        for name, v in (("period", period), ("offset", offset), ("delay", delay)):
            object.__setattr__(self, name, v)
        object.__setattr__(self, "seed", int(self.seed))
        object.__setattr__(self, "hold_control", bool(self.hold_control))
        object.__setattr__(self, "_noise", noise)
        object.__setattr__(self, "_quant", quant)

    @property
    def partition(self):
        return self.inner.partition

    def spec(self, mode_names: Sequence[str]):
        """The inner supervisor's numeric form (the sampling is carried by the prepared run)."""
        return self.inner.spec(mode_names)

    def dwell_time(self, q: int, s: float) -> float:
        return self.inner.dwell_time(q, s)
