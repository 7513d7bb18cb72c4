"""The bounds of Theorems 1 and 2 and the convergence-time estimates of Corollaries 1 and 3.

* :func:`theorem1_bound`, eq. (6) (dwell-time supervisor (5)), and :func:`theorem2_bound`,
  eq. (29) (hysteresis supervisor (28)), with ``β̄`` of eq. (6b) (:func:`sup_gain_at_zero`);
* :func:`corollary1_time` (eq. (25)) and :func:`corollary3_time`: the time for ``|y|`` to reach
  ``0.5 Δ_1`` when ``d ≡ 0``, for dwell times by eqs. (23), (24);
* :func:`corollary2_check`: the hypothesis of Corollary 2 per interval (closed form for
  exponential bounds, a grid otherwise) and the convergence-time estimates it compares.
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
    "Corollary2Interval",
    "Corollary2Report",
    "corollary2_check",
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


# ---------------------------------------------------------------------------------------------
# Corollary 2
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Corollary2Interval:
    """The hypothesis of Corollary 2 on one interval ``q`` (``0 < q <= M``).

    With ``T_q`` by eq. (24), ``χ = χ_{q-1}`` (the partition's entry level of ``q-1``) and the
    window length ``L = T_{q-1}(χ)``, the corollary asks, for every ``s ∈ [Δ_q, Δ_{q+1})``, for
    a ``t' ∈ [T_q(s), T_q(s) + L)`` with ``β_{θ_q}(s, t) >= β_{θ_{q-1}}(χ, t - T_q(s))`` on
    ``[t', T_q(s) + L)``.  Writing ``τ = t - T_q(s)``, ``f_s(τ) = β_{θ_q}(s, T_q(s) + τ) -
    β_{θ_{q-1}}(χ, τ)`` must be ``>= 0`` on ``[τ', L)`` for some ``τ' < L``.

    Attributes
    ----------
    q, mode, lower_mode
        The interval, ``θ_q`` and ``θ_{q-1}``.
    window
        ``L = T_{q-1}(χ_{q-1})`` (``T_0`` for ``q = 1``).
    tau_star
        The worst (largest over the sampled ``s``) ``τ'``: the supremum of the ``τ ∈ [0, L)``
        with ``f_s(τ) < 0`` (``0`` when there is none; ``L`` when ``f_s < 0`` up to ``L``).
    holds
        ``tau_star < L`` for every sampled ``s`` (for exponential bounds ``f_s`` does not
        depend on ``s`` beyond a factor, so the verdict is exact).
    level
        ``β_{θ_{q-1}}(χ, L)``: where the switched estimate is at ``T_q(s) + L``.
    switched_time
        ``max_s T_q(s) + L``: the switched system's estimate of the time to reach ``level``
        from ``[Δ_q, Δ_{q+1})`` (``T_M`` at ``10 Δ_M`` for the top interval).
    alone_time
        ``min_s`` of the time ``𝒯_{θ_q}(s, level)`` the estimate of ``θ_q`` alone needs to
        reach ``level``; when the hypothesis holds, ``alone_time(s) >= switched_time(s)`` for
        every ``s`` (the corollary's "shortest time of convergence").
    gain
        ``min_s (𝒯_{θ_q}(s, level) - T_q(s) - L)``: how much faster the switched estimate is
        (``>= 0`` when ``holds``).
    s_checked
        The starts checked.
    method
        ``"closed"`` or ``"numeric"``.
    reason
        Why it fails (empty when it holds).
    """

    q: int
    mode: str
    lower_mode: str
    window: float
    tau_star: float
    holds: bool
    level: float
    switched_time: float
    alone_time: float
    gain: float
    s_checked: tuple[float, ...]
    method: str
    reason: str

    def as_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class Corollary2Report:
    """Result of :func:`corollary2_check`: one :class:`Corollary2Interval` per ``q = 1..M``."""

    holds: bool
    intervals: tuple[Corollary2Interval, ...]

    def as_dict(self) -> dict:
        return dict(holds=self.holds, intervals=[v.as_dict() for v in self.intervals])


def _tau_star_numeric(fs, L: float, n_tau: int) -> float:
    # sup{τ in [0, L): f(τ) < 0} on a grid refined by bisection at the last sign change
    if L <= 0.0:
        return 0.0
    grid = np.linspace(0.0, L, n_tau)
    vals = np.array([fs(float(x)) for x in grid[:-1]] + [fs(float(L) * (1.0 - 1e-12))])
    neg = np.nonzero(vals < 0.0)[0]
    if neg.size == 0:
        return 0.0
    j = int(neg[-1])
    if j == grid.size - 1:
        return float(L)
    lo, hi = float(grid[j]), float(grid[j + 1])
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if fs(mid) < 0.0:
            lo = mid
        else:
            hi = mid
    return hi


def corollary2_check(dwell: DwellTimeFunction, *, method: str = "auto", n_s: int = 33,
                     n_tau: int = 4001) -> Corollary2Report:
    """Check the hypothesis of Corollary 2 for a dwell-time function of eqs. (23), (24).

    Parameters
    ----------
    dwell
        The :class:`DwellTimeFunction` (its partition, bounds and targets; the unclipped
        ``T_q`` of the rule are used, as the corollary is stated for eqs. (23), (24)).
    method
        ``"auto"`` (closed form when ``θ_q`` and ``θ_{q-1}`` have exponential bounds),
        ``"closed"`` or ``"numeric"`` (``f_s`` on ``n_tau`` points of ``[0, L]``, the last sign
        change refined by bisection; ``n_s`` starts per interval, the top one up to ``10 Δ_M``).

    Notes
    -----
    Closed form for ``β_i(s, t) = k_i s e^{-r_i t}``: ``β_{θ_q}(s, T_q(s) + τ) =
    c_q e^{-r_q τ}`` with ``c_q`` the rule's target (``χ_{q-1}`` for ``d ≡ 0``), so ``f_s >= 0``
    iff ``e^{(r_{q-1} - r_q) τ} >= k_{q-1} χ / c_q``: ``τ' = ln(k_{q-1} χ/c_q)/(r_{q-1} - r_q)``
    (clipped at 0) when ``r_{q-1} > r_q``; for ``r_{q-1} = r_q`` iff ``k_{q-1} χ <= c_q``; for
    ``r_{q-1} < r_q`` ``f_s`` changes sign once, from ``>= 0`` to ``< 0``, so it holds only if
    ``f_s >= 0`` on the whole window.  For ``d ≡ 0`` (``c_q = χ``) the verdict does not depend
    on ``s``.
    """
    if not isinstance(dwell, DwellTimeFunction):
        raise ConfigError("dwell", "Corollary 2 needs a DwellTimeFunction (the dwell times of eqs. (23), (24))")
    if method not in ("auto", "closed", "numeric"):
        raise ConfigError("method", f"must be 'auto', 'closed' or 'numeric', got {method!r}")
    P = dwell.partition
    M = P.M
    lv = P.levels
    out = []
    for q in range(1, M + 1):
        bq = dwell.bounds[P.modes[q]]
        bl = dwell.bounds[P.modes[q - 1]]
        chi = float(P.entry[q - 1])
        L = float(dwell.raw(q - 1, chi))
        level = float(bl(chi, L))
        closed = bq.is_exponential and bl.is_exponential
        if method == "closed" and not closed:
            raise ConfigError("method", f"the closed form needs exponential bounds for {P.modes[q]!r}, {P.modes[q - 1]!r}")
        use_closed = method == "closed" or (method == "auto" and closed)
        top = lv[q + 1] if q < M else 10.0 * lv[M]
        ss = np.linspace(lv[q], top, n_s)
        if q < M:
            ss = ss[:-1]
        taus, sw, alone, gains = [], [], [], []
        for s in ss:
            Tq = float(dwell.raw(q, float(s)))
            cq = float(bq(float(s), Tq))
            if use_closed:
                ratio = bl.gain * chi / cq if cq > 0 else math.inf
                dr = bl.rate - bq.rate
                if ratio <= 1.0 and dr >= 0.0:
                    ts = 0.0
                elif dr > 0.0:
                    ts = max(0.0, math.log(ratio) / dr)
                elif ratio <= 1.0:  # dr < 0: f >= 0 on [0, ln(1/ratio)/(r_q - r_{q-1})] only
                    ts = 0.0 if math.log(1.0 / ratio) / (-dr) >= L else L
                else:
                    ts = L
                ts = min(ts, L)
            else:
                ts = _tau_star_numeric(lambda tau, s=float(s), Tq=Tq: bq(s, Tq + tau) - bl(chi, tau), L, n_tau)
            taus.append(ts)
            sw.append(Tq + L)
            a = float(bq.time_to(float(s), level))
            alone.append(a)
            gains.append(a - (Tq + L))
        ts_max = float(max(taus))
        holds = ts_max < L
        reason = "" if holds else (
            f"β_{{{P.modes[q]}}}(s, T_{q}(s) + τ) < β_{{{P.modes[q - 1]}}}(χ_{q - 1}, τ) for τ up to "
            f"the end of the window L = T_{q - 1}(χ_{q - 1}) = {L:.6g} (τ' = {ts_max:.6g}): "
            f"the mode below is not faster there"
        )
        out.append(Corollary2Interval(q, P.modes[q], P.modes[q - 1], L, ts_max, bool(holds), level,
                                      float(max(sw)), float(min(alone)), float(min(gains)),
                                      tuple(float(v) for v in ss), "closed" if use_closed else "numeric", reason))
    return Corollary2Report(all(v.holds for v in out), tuple(out))
