"""The bounds of Theorems 1 and 2 and the convergence-time estimates of Corollaries 1 and 3.

* :func:`theorem1_bound`, eq. (6) (dwell-time supervisor (5)), and :func:`theorem2_bound`,
  eq. (29) (hysteresis supervisor (28)), with ``β̄`` of eq. (6b) (:func:`sup_gain_at_zero`);
* :func:`corollary1_time` (eq. (25)) and :func:`corollary3_time`: the time for ``|y|`` to reach
  ``0.5 Δ_1`` when ``d ≡ 0``, for dwell times by eqs. (23), (24).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ..core.partition import Partition
from ..errors import ConfigError
from .dwell import DwellTimeFunction
from .estimates import KLBound, _check_bounds_for
from .gains import Gain

__all__ = [
    "sup_gain_at_zero",
    "theorem1_bound",
    "theorem2_bound",
    "ConvergenceEstimate",
    "corollary1_time",
    "corollary3_time",
]


def sup_gain_at_zero(bounds: Mapping[str, KLBound], s: float) -> float:
    """``β̄(s, 0) = sup_i β_i(s, 0)`` over all the family's modes (eq. (6b))."""
    if not bounds:
        raise ConfigError("bounds", "is empty")
    return max(b.at0(s) for b in bounds.values())


def _gamma_of(gamma: Gain | None, S):
    S = np.asarray(S, dtype=float)
    if gamma is None:
        if np.any(S > 0.0):
            raise ConfigError("gamma", "a disturbance gain is needed when S[d] > 0")
        return np.zeros_like(S)
    return np.asarray(gamma(S), dtype=float)


def theorem1_bound(s0: float, S, partition: Partition, bounds: Mapping[str, KLBound],
                   gamma: Gain | None = None):
    """Theorem 1, eqs. (6a)–(6c): ``β̄(max{2Δ_M, s0}, 0) + γ̄(S)``, ``γ̄(s) = γ(s) + β_{θ_M}(2γ(s), 0)``.

    Parameters
    ----------
    s0
        ``|h(x0)|``.
    S
        ``S[d, 0, t]`` (scalar or array).
    partition, bounds, gamma
        The family's data (``gamma`` may be ``None`` when ``S = 0``).

    Returns
    -------
    float or ndarray, like ``S``.
    """
    _check_bounds_for(partition.modes, bounds)
    base = sup_gain_at_zero(bounds, max(2.0 * partition.levels[-1], float(s0)))
    g = _gamma_of(gamma, S)
    bM = bounds[partition.modes[-1]]
    gbar = g + np.array([bM.at0(2.0 * v) for v in np.ravel(g)]).reshape(g.shape)
    out = base + gbar
    return float(out) if out.ndim == 0 else out


def theorem2_bound(s0: float, S, partition: Partition, bounds: Mapping[str, KLBound],
                   gamma: Gain | None = None):
    """Theorem 2, eq. (29): ``β̄(max{Δ_M, s0}, 0) + γ(S)`` (hysteresis supervisor)."""
    _check_bounds_for(partition.modes, bounds)
    base = sup_gain_at_zero(bounds, max(partition.levels[-1], float(s0)))
    out = base + _gamma_of(gamma, S)
    return float(out) if np.ndim(out) == 0 else out


@dataclass(frozen=True)
class ConvergenceEstimate:
    """A convergence-time estimate to ``{|y| <= 0.5 Δ_1}`` (``d ≡ 0``).

    Attributes
    ----------
    corollary
        ``"1"`` (dwell-time supervisor, eq. (25)) or ``"3"`` (hysteresis supervisor).
    s0, r
        Initial output norm and its interval.
    terms
        The dwell times summed (labelled).
    total
        The estimate (with the first dwell at ``s0``).
    paper_total
        The right-hand side exactly as printed (with ``T_r(Δ_{r+1})``; ``inf`` for ``r = M``).
    """

    corollary: str
    s0: float
    r: int
    terms: tuple[tuple[str, float], ...]
    total: float
    paper_total: float


def _first_dwell(dwell: DwellTimeFunction, r: int, s0: float) -> float:
    # the supervisor dwells dwell(r, s0); the bound reaches the lower band by raw(r, s0)
    return max(dwell(r, s0), dwell.raw(r, s0))


def corollary1_time(dwell: DwellTimeFunction, s0: float) -> ConvergenceEstimate:
    """Corollary 1, eq. (25): ``T_{0.5Δ_1} <= T_r(s0) + Σ_{k<r} T_k(Δ_{k+1})``.

    The dwell after the start is ``T_r(s0) <= T_r(Δ_{r+1})``, so this is at most the
    printed ``Σ_{k=0}^{r} T_k(Δ_{k+1})`` (``paper_total``), and it is finite for
    ``r = M``.  When ``T_M`` is clipped (``t_max``) the unclipped value is used for the
    first term (the switch then happens when ``s`` enters a band, by that time).

    Parameters
    ----------
    dwell
        The supervisor's :class:`DwellTimeFunction` (rule ``"corollary1"`` for the
        corollary's hypotheses).
    s0
        ``|h(x0)|``.
    """
    if not isinstance(dwell, DwellTimeFunction):
        raise ConfigError("dwell", "Corollary 1 needs a DwellTimeFunction (the dwell times of eqs. (23), (24))")
    P = dwell.partition
    s0 = float(s0)
    r = P.interval_of(s0)
    lv = P.levels
    terms = [(f"T_{r}(s0={s0:.4g})", _first_dwell(dwell, r, s0))]
    for k in range(r - 1, -1, -1):
        terms.append((f"T_{k}(Δ_{k + 1})", dwell.sup(k) if k > 0 else dwell(0, 0.0)))
    total = float(sum(v for _, v in terms))
    paper = (dwell.sup(r) if r < P.M else math.inf) + sum(v for _, v in terms[1:])
    return ConvergenceEstimate("1", s0, r, tuple(terms), total, float(paper))


def corollary3_time(dwell: DwellTimeFunction, s0: float) -> ConvergenceEstimate:
    """Corollary 3 (hysteresis supervisor): ``T_r(Δ_{r+1}) + T_{r+1}(Δ_{r+1}) + Σ_{k<=r} T_k(Δ_{k+1})``.

    For ``r = M`` (no interval above) the terms ``T_M(Δ_{M+1})`` and
    ``T_{M+1}`` do not exist; the start's ``T_M(s0)`` (unclipped) is used instead, once.
    """
    if not isinstance(dwell, DwellTimeFunction):
        raise ConfigError("dwell", "Corollary 3 needs a DwellTimeFunction (the dwell times of eqs. (23), (24))")
    P = dwell.partition
    s0 = float(s0)
    r = P.interval_of(s0)
    M = P.M

    def Tk(k):
        return dwell.sup(k) if k > 0 else dwell(0, 0.0)

    if r < M:
        terms = [(f"T_{r}(Δ_{r + 1})", Tk(r)), (f"T_{r + 1}(Δ_{r + 1})", _first_dwell(dwell, r + 1, P.levels[r + 1]))]
        terms += [(f"T_{k}(Δ_{k + 1})", Tk(k)) for k in range(r, -1, -1)]
        paper = float(sum(v for _, v in terms))
    else:
        terms = [(f"T_{M}(s0={s0:.4g})", _first_dwell(dwell, M, s0))]
        terms += [(f"T_{k}(Δ_{k + 1})", Tk(k)) for k in range(M - 1, -1, -1)]
        paper = math.inf
    total = float(sum(v for _, v in terms))
    return ConvergenceEstimate("3", s0, r, tuple(terms), total, paper)
