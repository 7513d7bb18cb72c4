"""The supervisors of the paper: hysteresis (eq. 7), dwell time (eq. 3), and a fixed-mode baseline.

Exact semantics (docs/numerics.md):

* Both start at ``t_0`` in the interval ``r`` that contains ``s(t_0)``; a start
  exactly on a level belongs to the interval above.
* **Hysteresis** (eq. 7): in interval ``q`` switch to ``q + 1`` the first time
  ``s`` rises above ``Δ_{q+1}``, to ``q - 1`` the first time ``s`` falls below
  ``χ_{q-1}``.  Only adjacent intervals are reached.
* **Dwell time** (eq. 3): after the switch at ``t_j`` into ``q`` nothing happens
  before ``t_j + T_q(s(t_j))`` (``t_0`` counts as a switch time).  From then on
  the next switch is the first time ``s`` lies in the band ``[Δ_k, χ_k)`` of
  some ``k ≠ q``; if it already does at the end of the dwell, the switch
  happens then.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence, Union

import numpy as np

from ..errors import ConfigError
from .partition import Partition

__all__ = ["HysteresisSupervisor", "DwellTimeSupervisor", "FixedMode", "Supervisor", "SupervisorSpec"]

KIND_FIXED, KIND_HYSTERESIS, KIND_DWELL = 0, 1, 2
"""``SupervisorSpec.kind``: the one definition, read by the engines' rules (``engine/logic.py``)."""

Dwell = Union[float, Sequence[float], Callable[[int, float], float]]


@dataclass(frozen=True)
class SupervisorSpec:
    """Numeric form of a supervisor, shared by every engine.

    ``levels`` holds ``Δ_0..Δ_M``, ``entry`` ``χ_0..χ_{M-1}``, ``mode_index[q]``
    the index (in the system's mode order) of ``θ_q``.  ``dwell`` holds the
    per-interval constant dwell times, ``nan`` where ``dwell_fn`` is used.
    """

    kind: int
    levels: np.ndarray
    entry: np.ndarray
    mode_index: np.ndarray
    dwell: np.ndarray
    dwell_fn: Callable[[int, float], float] | None
    mode_names: tuple[str, ...]


def _check_dwell_value(v, field: str, allow_zero: bool) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise ConfigError(field, f"dwell time must be a number, got {v!r}") from None
    if math.isnan(f):
        raise ConfigError(field, "dwell time is NaN")
    if not math.isfinite(f):
        raise ConfigError(field, f"dwell time must be finite (bounded, Assumption 2), got {f}")
    if f < 0.0:
        raise ConfigError(field, f"dwell time must be >= 0, got {f}")
    if f == 0.0 and not allow_zero:
        raise ConfigError(field, "dwell time must be > 0 (only T_0 may be zero, Remark 3)")
    return f


class Supervisor:
    """Base class: a rule producing the switching signal from ``s = |h(x)|``."""

    partition: Partition | None

    def spec(self, mode_names: Sequence[str]) -> SupervisorSpec:  # pragma: no cover - abstract
        raise NotImplementedError

    def dwell_time(self, q: int, s: float) -> float:
        """Dwell time after a switch into interval ``q`` at output norm ``s`` (0 if none)."""
        return 0.0


def _partition_spec(partition: Partition, mode_names: Sequence[str], kind: int, dwell, dwell_fn) -> SupervisorSpec:
    partition.check_modes(mode_names)
    idx = {m: i for i, m in enumerate(mode_names)}
    levels, entry = partition.as_arrays()
    return SupervisorSpec(
        kind=kind,
        levels=levels,
        entry=entry,
        mode_index=np.array([idx[m] for m in partition.modes], dtype=np.int64),
        dwell=np.asarray(dwell, dtype=float),
        dwell_fn=dwell_fn,
        mode_names=tuple(mode_names),
    )


@dataclass(frozen=True)
class HysteresisSupervisor(Supervisor):
    """The hysteresis supervisor of eq. (7).

    Parameters
    ----------
    partition
        Levels, modes and entry levels.
    """

    partition: Partition

    def __post_init__(self):
        if not isinstance(self.partition, Partition):
            raise ConfigError("supervisor.partition", f"must be a Partition, got {type(self.partition).__name__}")

    def spec(self, mode_names):
        return _partition_spec(self.partition, mode_names, KIND_HYSTERESIS, np.zeros(self.partition.M + 1), None)


@dataclass(frozen=True)
class DwellTimeSupervisor(Supervisor):
    """The dwell-time supervisor of eq. (3) with output-dependent dwell times.

    Parameters
    ----------
    partition
        Levels, modes and entry levels.
    dwell
        A constant ``T > 0``; a list ``[T_0, …, T_M]`` (``T_0 = 0`` allowed,
        Remark 3); or a callable ``T(q, s)`` (the dwell after a switch into
        interval ``q`` at output norm ``s``), e.g. a
        :class:`supervisory.analysis.dwell.DwellTimeFunction`.
    """

    partition: Partition
    dwell: Dwell

    def __post_init__(self):
        if not isinstance(self.partition, Partition):
            raise ConfigError("supervisor.partition", f"must be a Partition, got {type(self.partition).__name__}")
        M = self.partition.M
        d = self.dwell
        if callable(d):
            # Probe the function on each interval (left end and a point inside) so that
            # an obviously bad T_q is reported before any integration.
            lv = self.partition.levels
            for q in range(M + 1):
                hi = lv[q + 1] if q < M else 2.0 * lv[q]
                for s in (lv[q], 0.5 * (lv[q] + hi)):
                    try:
                        v = d(q, s)
                    except Exception as exc:  # user code
                        raise ConfigError(f"dwell({q}, {s:g})", f"raised {type(exc).__name__}: {exc}") from exc
                    _check_dwell_value(v, f"dwell({q}, {s:g})", allow_zero=(q == 0))
            values = np.full(M + 1, np.nan)
        elif np.ndim(d) == 0:
            values = np.full(M + 1, _check_dwell_value(d, "dwell", allow_zero=False))
        else:
            if isinstance(d, (str, bytes)):
                raise ConfigError("dwell", "must be a number, a list or a callable T(q, s)")
            seq = list(d)
            if len(seq) != M + 1:
                raise ConfigError("dwell", f"needs {M + 1} dwell times T_0..T_{M}, got {len(seq)}")
            values = np.array([_check_dwell_value(v, f"dwell[{q}]", allow_zero=(q == 0)) for q, v in enumerate(seq)])
        object.__setattr__(self, "_values", values)

    def spec(self, mode_names):
        fn = self.dwell if callable(self.dwell) else None
        return _partition_spec(self.partition, mode_names, KIND_DWELL, self._values, fn)

    def dwell_time(self, q: int, s: float) -> float:
        if callable(self.dwell):
            return _check_dwell_value(self.dwell(q, s), f"dwell({q}, {s:g})", allow_zero=(q == 0))
        return float(self._values[q])


@dataclass(frozen=True)
class FixedMode(Supervisor):
    """No switching: one mode all the time (the baseline of the comparisons).

    Parameters
    ----------
    mode
        Name of the mode to use.
    """

    mode: str
    partition: None = None

    def __post_init__(self):
        if not isinstance(self.mode, str) or not self.mode:
            raise ConfigError("supervisor.mode", f"must be a mode name, got {self.mode!r}")

    def spec(self, mode_names):
        if self.mode not in mode_names:
            raise ConfigError("supervisor.mode", f"unknown mode {self.mode!r}; the system has {sorted(mode_names)}")
        return SupervisorSpec(
            kind=KIND_FIXED,
            levels=np.zeros(1),
            entry=np.zeros(0),
            mode_index=np.array([list(mode_names).index(self.mode)], dtype=np.int64),
            dwell=np.zeros(1),
            dwell_fn=None,
            mode_names=tuple(mode_names),
        )
