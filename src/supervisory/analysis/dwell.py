"""Output-dependent dwell-time functions ``T_q(s)`` of Remark 1 and Corollary 1 (eqs. (23), (24)).

:class:`DwellTimeFunction` computes them from the modes' KL estimates, in closed form for
exponential estimates and by root finding otherwise, with their disturbance-robust variant.
It is callable as ``T(q, s)``, so it is a valid ``dwell`` of
:class:`~supervisory.DwellTimeSupervisor`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

from ..core.partition import Partition
from ..errors import ConfigError
from ._common import _pos_float
from .estimates import KLBound, _check_bounds_for
from .gains import Gain

__all__ = [
    "DwellTimeFunction",
]


_RULES = ("corollary1", "remark1", "residence")


@dataclass(frozen=True, init=False)
class DwellTimeFunction:
    """Output-dependent dwell times ``T_q(s)`` of Remark 1 / Corollary 1, callable as ``T(q, s)``.

    Rules (``q = 0`` first, then ``0 < q <= M``):

    * ``"corollary1"`` (eqs. (23), (24)): ``β_{θ_0}(Δ_1, T_0) = 0.5 Δ_1 - γ(D_0)``;
      ``β_{θ_q}(s, T_q(s)) = χ_{q-1} - γ(D_q)``.
    * ``"remark1"``: as above but ``β_{θ_0}(Δ_1, T_0) = 0.5 β_{θ_0}(Δ_1, 0)``.
    * ``"residence"`` (Remark 1, second form): ``β_{θ_q}(s, T_q(s)) + γ(D_q) = Δ_{q+1}``
      for ``0 < q < M`` with ``max{0, Δ_{q+1} - β_{θ_q}(Δ_q, 0)} < γ(D_q) < Δ_{q+1}``;
      ``T_0`` and ``T_M`` as in ``"corollary1"``.

    ``χ_{q-1}`` is the partition's entry level (``χ_{θ_{q-1}}(Δ_q)`` exactly when the
    partition comes from :func:`~supervisory.analysis.levels.partition_from_bounds`).  Without ``D`` the
    disturbance terms are zero (the undisturbed rules); with ``D = [D_0..D_M]`` and a
    gain ``gamma`` they give the disturbance-robust variant of Corollary 1.

    Assumption 2 needs every ``T_q`` bounded and separated from zero:

    * ``T_q`` increases with ``s``, so on ``[Δ_q, Δ_{q+1})`` its infimum is
      ``T_q(Δ_q)`` and its supremum ``T_q(Δ_{q+1})`` (finite for ``q < M``).  If
      ``T_q(Δ_q) <= 0`` (for ``q > 0``) a :class:`ConfigError` is raised unless
      ``t_min`` is given, in which case values are clipped up to ``t_min``.
    * On the last interval ``[Δ_M, ∞)`` the rule grows like ``ln s`` without bound;
      values are clipped down to ``t_max`` (default ``T_M(10 Δ_M)``).  Clipping
      shortens the dwell only: the supervisor then switches at the first time after
      the dwell that ``s`` is in a band, which the convergence estimates account for
      (they use the unclipped value for the first interval, see
      :func:`~supervisory.analysis.theorems.corollary1_time`).

    Parameters
    ----------
    partition
        Levels, modes and entry levels.
    bounds
        Mode name → :class:`KLBound`.
    rule
        ``"corollary1"`` (default), ``"remark1"`` or ``"residence"``.
    D, gamma
        Disturbance levels ``D_0..D_M`` (in the norm ``S``) and the gain ``γ``.
    t_min, t_max
        Clipping, see above.
    method
        ``"auto"`` (closed form when every bound is an :class:`ExponentialKL`,
        root finding otherwise), ``"closed"`` or ``"numeric"``.
    """

    partition: Partition
    bounds: Mapping[str, KLBound] = field(repr=False)
    rule: str
    D: tuple[float, ...] | None
    gamma: Gain | None = field(repr=False)
    t_min: float | None
    t_max: float
    method: str
    targets: tuple[float, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]

    def __init__(self, partition: Partition, bounds: Mapping[str, KLBound], *, rule: str = "corollary1",
                 D: Sequence[float] | None = None, gamma: Gain | None = None, t_min: float | None = None,
                 t_max: float | None = None, method: str = "auto"):
        if not isinstance(partition, Partition):
            raise ConfigError("partition", f"must be a Partition, got {type(partition).__name__}")
        _check_bounds_for(partition.modes, bounds)
        if rule not in _RULES:
            raise ConfigError("rule", f"must be one of {list(_RULES)}, got {rule!r}")
        if method not in ("auto", "closed", "numeric"):
            raise ConfigError("method", f"must be 'auto', 'closed' or 'numeric', got {method!r}")
        M = partition.M
        lv = partition.levels
        if method == "closed" and not all(bounds[m].is_exponential for m in partition.modes):
            raise ConfigError("method", "the closed form needs exponential bounds (ExponentialKL) for every mode")
        if D is not None:
            if gamma is None or not isinstance(gamma, Gain):
                raise ConfigError("gamma", "the disturbance-robust rule needs a Gain gamma")
            if len(D) != M + 1:
                raise ConfigError("D", f"needs {M + 1} levels D_0..D_{M}, got {len(D)}")
            Dt = tuple(_pos_float(v, f"D[{q}]", allow_zero=True) for q, v in enumerate(D))
            gD = [float(gamma(v)) for v in Dt]
        else:
            Dt = None
            gD = [0.0] * (M + 1)
        b0 = bounds[partition.modes[0]]
        targets = []
        # q = 0
        if rule == "remark1":
            tg0 = 0.5 * b0.at0(lv[1]) - gD[0]
        else:
            tg0 = 0.5 * lv[1] - gD[0]
        if not tg0 > 0.0:
            raise ConfigError("D[0]", f"γ(D_0) = {gD[0]:.6g} must be < {0.5 * lv[1]:.6g} (0.5 Δ_1)")
        targets.append(tg0)
        for q in range(1, M + 1):
            if rule == "residence" and q < M:
                tg = lv[q + 1] - gD[q]
                lo_req = max(0.0, lv[q + 1] - bounds[partition.modes[q]].at0(lv[q]))
                if not (lo_req < gD[q] < lv[q + 1]):
                    raise ConfigError(
                        f"D[{q}]",
                        f"Remark 1 needs max(0, Δ_{q + 1} - β(Δ_{q}, 0)) = {lo_req:.6g} < γ(D_{q}) = {gD[q]:.6g} "
                        f"< Δ_{q + 1} = {lv[q + 1]:g}",
                    )
            else:
                tg = partition.entry[q - 1] - gD[q]
                if not tg > 0.0:
                    raise ConfigError(
                        f"D[{q}]", f"γ(D_{q}) = {gD[q]:.6g} must be < χ_{q - 1} = {partition.entry[q - 1]:.6g}"
                    )
            targets.append(tg)
        object.__setattr__(self, "partition", partition)
        object.__setattr__(self, "bounds", dict(bounds))
        object.__setattr__(self, "rule", rule)
        object.__setattr__(self, "D", Dt)
        object.__setattr__(self, "gamma", gamma)
        object.__setattr__(self, "method", method)
        object.__setattr__(self, "targets", tuple(targets))
        if t_min is not None:
            t_min = _pos_float(t_min, "t_min")
        object.__setattr__(self, "t_min", t_min)
        # T_M is unbounded on [Δ_M, ∞): cap it
        if t_max is None:
            t_max = self.raw(M, 10.0 * lv[M])
            if t_min is not None:
                t_max = max(t_max, t_min)
        t_max = _pos_float(t_max, "t_max")
        object.__setattr__(self, "t_max", t_max)
        lower, upper = [], []
        for q in range(M + 1):
            lo = self.raw(q, lv[q]) if q > 0 else self.raw(0, 0.0)
            hi = self.raw(q, lv[q + 1]) if q < M else math.inf
            if t_min is not None:
                lo, hi = max(lo, t_min), max(hi, t_min)
            if q == M:
                lo, hi = min(lo, t_max), min(hi, t_max)
            if q > 0 and not lo > 0.0:
                raise ConfigError(
                    f"dwell.T_{q}",
                    f"inf T_{q}(s) = T_{q}(Δ_{q} = {lv[q]:g}) = {lo:.6g}: the rule gives no positive dwell "
                    f"(β_{{{partition.modes[q]}}}(Δ_{q}, 0) = {bounds[partition.modes[q]].at0(lv[q]):.6g} <= "
                    f"target {targets[q]:.6g}); Assumption 2 needs T_q separated from zero: pass t_min to clip",
                )
            lower.append(float(lo))
            upper.append(float(hi))
        object.__setattr__(self, "lower", tuple(lower))
        object.__setattr__(self, "upper", tuple(upper))

    # -- the rule, unclipped ------------------------------------------------------------------
    def _use_closed(self, q: int) -> bool:
        b = self.bounds[self.partition.modes[q]]
        return self.method == "closed" or (self.method == "auto" and b.is_exponential)

    def raw(self, q: int, s: float, *, method: str | None = None) -> float:
        """The unclipped ``T_q(s)`` of the rule (``s`` is clamped into ``[Δ_q, Δ_{q+1}]``)."""
        lv = self.partition.levels
        M = self.partition.M
        b = self.bounds[self.partition.modes[q]]
        if q == 0:
            s_eff = lv[1]
        else:
            s_eff = max(float(s), lv[q])
            if q < M:
                s_eff = min(s_eff, lv[q + 1])
        m = method or ("closed" if self._use_closed(q) else "numeric")
        if m == "closed":
            if not b.is_exponential:
                raise ConfigError("method", f"mode {self.partition.modes[q]!r} has no closed form")
            return b.time_to(s_eff, self.targets[q])
        return KLBound.time_to(b, s_eff, self.targets[q])

    def closed_form(self, q: int, s: float) -> float:
        """Unclipped closed form ``T_q(s) = ln(k s / target)/r`` (exponential bounds)."""
        return self.raw(q, s, method="closed")

    def numeric(self, q: int, s: float) -> float:
        """Unclipped ``T_q(s)`` by root finding."""
        return self.raw(q, s, method="numeric")

    def __call__(self, q: int, s: float) -> float:
        """The dwell after a switch into interval ``q`` at output norm ``s`` (clipped, see class notes)."""
        q = int(q)
        if not 0 <= q <= self.partition.M:
            raise ConfigError("q", f"interval index must lie in 0..{self.partition.M}, got {q}")
        v = self.raw(q, s)
        if self.t_min is not None:
            v = max(v, self.t_min)
        if q == self.partition.M:
            v = min(v, self.t_max)
        return float(v)

    def sup(self, q: int) -> float:
        """``sup_s T_q(s)`` on interval ``q`` (clipped value; ``T_q(Δ_{q+1})`` for ``q < M``)."""
        return self.upper[q]

    def table(self) -> list[dict[str, float]]:
        """Per interval: mode, target level, ``T_q(Δ_q)``, ``T_q(χ_q)``, ``T_q(Δ_{q+1})`` (clipped)."""
        lv = self.partition.levels
        M = self.partition.M
        rows = []
        for q in range(M + 1):
            rows.append(dict(
                q=q, mode=self.partition.modes[q], target=self.targets[q],
                T_at_lower=self.lower[q],
                T_at_entry=self(q, self.partition.entry[q]) if q < M else self(q, lv[q]),
                T_at_upper=self.upper[q] if q < M else math.inf,
                T_cap=self.t_max if q == M else None,
            ))
        return rows
