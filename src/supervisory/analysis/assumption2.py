"""The Assumption 2 check, with a verdict per interval.

Nothing here hides a failed hypothesis: :func:`check_assumption2` reports every failed condition
with its reason (:class:`IntervalVerdict` per interval, :class:`Assumption2Report` overall)
instead of raising.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ..core.partition import Partition
from ..errors import ConfigError
from .dwell import DwellTimeFunction
from .estimates import KLBound, _check_bounds_for

__all__ = [
    "IntervalVerdict",
    "Assumption2Report",
    "check_assumption2",
    "active_outputs",
    "check_assumption2_local",
]


@dataclass(frozen=True)
class IntervalVerdict:
    """The Assumption 2 verdict of one interval ``q``.

    Attributes
    ----------
    q, mode
        Interval index and mode ``θ_q``.
    active, domain
        Only from :func:`check_assumption2_local`: the output norms ``[lo, hi]`` at which the
        hysteresis supervisor (28) can have ``θ_q`` active, and the largest output norm up to
        which the mode's estimate is valid (``inf``: global); ``nan`` otherwise.
    lower, upper
        ``Δ_q`` and ``Δ_{q+1}`` (``inf`` for ``q = M``).
    overshoot
        ``β_{θ_q}(Δ_{q+1}, 0)`` (``inf`` for ``q = M``).
    next_level
        ``Δ_{q+2}`` (``inf`` for ``q >= M - 1``).
    entry
        The partition's ``χ_q`` (``nan`` for ``q = M``).
    entry_bound
        ``χ_{θ_q}(Δ_{q+1})`` from the bound (``nan`` for ``q = M``).
    dwell_inf, dwell_sup
        Infimum and supremum of ``T_q`` on the interval (``nan`` when no dwell was given).
    ok
        All conditions hold.
    reasons
        One sentence per failed condition (empty when ``ok``).
    """

    q: int
    mode: str
    lower: float
    upper: float
    overshoot: float
    next_level: float
    entry: float
    entry_bound: float
    dwell_inf: float
    dwell_sup: float
    ok: bool
    reasons: tuple[str, ...]
    active: tuple[float, float] = (math.nan, math.nan)
    domain: float = math.nan

    def as_dict(self) -> dict[str, Any]:
        d = {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}
        if math.isnan(self.domain):  # only check_assumption2_local fills them: keep other reports unchanged
            d.pop("active")
            d.pop("domain")
        return d


@dataclass(frozen=True)
class Assumption2Report:
    """Result of :func:`check_assumption2`.

    Attributes
    ----------
    holds
        Every interval's verdict is ``ok`` and ``T_min > 0``.
    verdicts
        One :class:`IntervalVerdict` per interval ``q = 0..M``.
    t_min
        ``T_min = min_q inf_s T_q(s)`` over ``0 < q <= M`` (``T_0 = 0`` is allowed,
        Remark 3); ``nan`` without dwell times.
    reasons
        All failure reasons, prefixed with the interval.
    """

    holds: bool
    verdicts: tuple[IntervalVerdict, ...]
    t_min: float
    reasons: tuple[str, ...]

    def as_dict(self) -> dict[str, Any]:
        return dict(holds=self.holds, t_min=self.t_min, reasons=list(self.reasons),
                    verdicts=[v.as_dict() for v in self.verdicts])


def _dwell_range(dwell, q: int, lo: float, hi: float, M: int) -> tuple[float, float]:
    """(inf, sup) of the dwell on ``[lo, hi)``, exact for the library's dwell types, sampled otherwise."""
    if dwell is None:
        return math.nan, math.nan
    if isinstance(dwell, DwellTimeFunction):
        return dwell.lower[q], dwell.upper[q]
    if callable(dwell):
        top = hi if math.isfinite(hi) else 100.0 * max(lo, 1.0)
        tail = np.geomspace(max(top, 1e-300), 1e12 * max(top, 1.0), 25) if not math.isfinite(hi) else np.zeros(0)
        grid = np.concatenate([np.linspace(lo, top, 65)[:-1], tail])
        vals = np.array([float(dwell(q, float(s))) for s in grid])
        d_inf, d_sup = float(np.min(vals)), float(np.max(vals))
        if tail.size and vals[-1] > vals[-2] * (1.0 + 1e-9) and vals[-1] >= d_sup:
            # on [Δ_M, ∞) a sampled callable still growing at s = 1e12 Δ_M is taken as unbounded
            # (conservative: a bounded dwell that saturates beyond the grid fails too; docs/analysis.md)
            d_sup = math.inf
        return d_inf, d_sup
    if np.ndim(dwell) == 0:
        v = float(dwell)
        return v, v
    v = float(list(dwell)[q])
    return v, v


def check_assumption2(partition: Partition, bounds: Mapping[str, KLBound], dwell=None, *,
                      rtol: float = 1e-12) -> Assumption2Report:
    """Check Assumption 2 (and what the proof of Theorem 1 uses of the entry levels).

    Per interval ``q`` the conditions are

    1. ``β_{θ_q}(Δ_{q+1}, 0) <= Δ_{q+2}`` (Assumption 2; trivially true for ``q >= M - 1``);
    2. for ``0 < q < M``: a non-empty entry band, ``χ_{θ_q}(Δ_{q+1}) > Δ_q`` (else
       ``β_{θ_q}(Δ_q, 0) >= Δ_{q+1}``: no start in the interval is guaranteed to stay in it);
    3. for ``q < M``: the partition's entry level ``χ_q <= χ_{θ_q}(Δ_{q+1})`` (the
       proof's eq. (10) needs a switch into ``q`` to happen below ``χ_{θ_q}(Δ_{q+1})``);
    4. with ``dwell``: ``T_q`` bounded, and separated from zero for ``q > 0``
       (``T_0 ≡ 0`` is allowed, Remark 3); ``T_min > 0``.

    Parameters
    ----------
    partition
    bounds
        Mode name → :class:`KLBound`.
    dwell
        ``None`` (skip condition 4), a constant, a list ``[T_0..T_M]``, a
        :class:`DwellTimeFunction` (exact inf/sup) or a callable ``T(q, s)``
        (sampled on each interval).
    rtol
        Relative tolerance of the comparisons (round-off only).

    Returns
    -------
    Assumption2Report
        A failed condition never raises: it gives ``ok = False`` with its reason.
    """
    if not isinstance(partition, Partition):
        raise ConfigError("partition", f"must be a Partition, got {type(partition).__name__}")
    _check_bounds_for(partition.modes, bounds)
    M = partition.M
    lv = list(partition.levels) + [math.inf, math.inf]
    verdicts = []
    all_reasons = []
    dwell_infs = []
    for q in range(M + 1):
        mode = partition.modes[q]
        b = bounds[mode]
        reasons = []
        up, nxt = lv[q + 1], lv[q + 2]
        over = b.at0(up) if math.isfinite(up) else math.inf
        if math.isfinite(nxt) and over > nxt * (1 + rtol):
            reasons.append(
                f"β_{{{mode}}}(Δ_{q + 1} = {up:g}, 0) = {over:.6g} > Δ_{q + 2} = {nxt:g}: the overshoot bound from "
                f"the top of interval {q} exceeds the next level"
            )
        if q < M:
            chi_b = b.chi(up)
            chi_p = partition.entry[q]
            if q > 0 and not chi_b > lv[q] * (1 + rtol):
                reasons.append(
                    f"χ_{{{mode}}}(Δ_{q + 1}) = {chi_b:.6g} <= Δ_{q} = {lv[q]:g}: empty entry band "
                    f"(β_{{{mode}}}(Δ_{q}, 0) = {b.at0(lv[q]):.6g} >= Δ_{q + 1} = {up:g})"
                )
            if chi_p > chi_b * (1 + rtol):
                reasons.append(
                    f"entry level χ_{q} = {chi_p:.6g} > χ_{{{mode}}}(Δ_{q + 1}) = {chi_b:.6g}: a switch into "
                    f"interval {q} may happen where the estimate can exceed Δ_{q + 1}"
                )
        else:
            chi_b = chi_p = math.nan
        d_inf, d_sup = _dwell_range(dwell, q, lv[q], up, M)
        if dwell is not None:
            if not math.isfinite(d_sup):
                reasons.append(f"T_{q} is unbounded (sup = {d_sup})")
            if q > 0 and not d_inf > 0.0:
                reasons.append(f"T_{q} is not separated from zero (inf = {d_inf:.6g})")
            if q > 0 or d_inf > 0.0:
                dwell_infs.append(d_inf)
        ok = not reasons
        verdicts.append(IntervalVerdict(q, mode, lv[q], up, over, nxt, chi_p, chi_b, d_inf, d_sup, ok, tuple(reasons)))
        all_reasons += [f"interval {q} ({mode}): {r}" for r in reasons]
    t_min = float(min(dwell_infs)) if dwell_infs else math.nan
    if dwell is not None and not t_min > 0.0:
        all_reasons.append(f"T_min = {t_min} is not > 0")
    holds = not all_reasons
    return Assumption2Report(holds, tuple(verdicts), t_min, tuple(all_reasons))


def active_outputs(partition: Partition, q: int) -> tuple[float, float]:
    """The output norms at which the hysteresis supervisor (28) can have interval ``q`` active.

    Interval ``q`` is entered in its band ``[Δ_q, χ_q)`` (or at the start, anywhere in
    ``[Δ_q, Δ_{q+1})``) and left when ``s`` rises to ``Δ_{q+1}`` or falls below ``χ_{q-1}``, so
    ``θ_q`` runs while ``s ∈ [χ_{q-1}, Δ_{q+1}]`` (``[0, Δ_1]`` for ``q = 0``,
    ``[χ_{M-1}, ∞)`` for ``q = M``).  This is the set of the paper's Remark after Theorem 2
    (the remark after Theorem 2): the mode's estimate is needed only there.
    """
    M = partition.M
    lo = 0.0 if q == 0 else float(partition.entry[q - 1])
    hi = math.inf if q == M else float(partition.levels[q + 1])
    return lo, hi


def check_assumption2_local(partition: Partition, bounds: Mapping[str, KLBound],
                            domains: Mapping[str, float], *, rtol: float = 1e-12) -> Assumption2Report:
    """Assumption 2 for the hysteresis supervisor (28) with *local* estimates (the remark after Theorem 2).

    The conditions of :func:`check_assumption2` (without dwell times: the hysteresis supervisor
    has none), plus, per interval ``q``:

    5. the estimate of ``θ_q`` is valid wherever ``θ_q`` can be active: ``domains[θ_q] >= Δ_{q+1}``
       for ``q < M`` (the mode runs while ``s <= Δ_{q+1}``, see :func:`active_outputs`) and
       ``domains[θ_M] = inf`` (the top interval is unbounded).

    Parameters
    ----------
    partition, bounds
        As for :func:`check_assumption2`.
    domains
        Mode name → the largest output norm ``ε`` such that the mode's estimate holds for
        trajectories staying in ``{|y| <= ε}`` (``math.inf`` for a global estimate).  A domain
        given as a set of outputs is the local property the remark after Theorem 2 allows; it is the
        caller's claim (checked here only against where the mode is active).
    """
    if not isinstance(domains, Mapping):
        raise ConfigError("domains", "must be a mapping mode name -> largest valid output norm")
    base = check_assumption2(partition, bounds, None, rtol=rtol)
    verdicts = []
    all_reasons = list(base.reasons)
    for v in base.verdicts:
        if v.mode not in domains:
            raise ConfigError(f"domains[{v.mode!r}]", "no domain of validity for this mode")
        dom = float(domains[v.mode])
        if not dom > 0.0:
            raise ConfigError(f"domains[{v.mode!r}]", f"must be > 0, got {dom}")
        act = active_outputs(partition, v.q)
        extra = []
        if dom < act[1] * (1.0 - rtol):
            extra.append(
                f"the estimate of {v.mode} holds only for |y| <= {dom:g} but θ_{v.q} is active up to "
                f"{'∞' if not math.isfinite(act[1]) else f'{act[1]:g}'}"
            )
        reasons = tuple(v.reasons) + tuple(extra)
        all_reasons += [f"interval {v.q} ({v.mode}): {r}" for r in extra]
        verdicts.append(IntervalVerdict(v.q, v.mode, v.lower, v.upper, v.overshoot, v.next_level, v.entry,
                                        v.entry_bound, v.dwell_inf, v.dwell_sup, not reasons, reasons,
                                        act, dom))
    return Assumption2Report(not all_reasons, tuple(verdicts), base.t_min, tuple(all_reasons))
