"""Certificates: the applicable bound evaluated along simulated runs.

:func:`certify` evaluates the bound of Theorem 1, of Theorem 2 or a fixed mode's own estimate
along a :class:`~supervisory.SimulationResult`, with the margin over time, the smallest margin
and the violations; :func:`certify_sampled` does so for many initial states; :func:`certify_batch` checks the
peak of every run of a :func:`~supervisory.scale.batch.simulate_batch` against the bound.  The bound is
evaluated whether or not Assumption 2 holds, and the certificate says whether the theorem
actually guarantees it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ..errors import ConfigError
from .assumption2 import Assumption2Report, check_assumption2
from .estimates import KLBound
from .gains import Gain, SNorm
from .theorems import _gamma_of, theorem1_bound, theorem2_bound

__all__ = [
    "Certificate",
    "certify",
    "SampledCertificate",
    "certify_sampled",
    "first_time_below",
    "certify_batch",
]


@dataclass(frozen=True)
class Certificate:
    """The applicable bound evaluated along one simulated run (:func:`certify`).

    Attributes
    ----------
    kind
        ``"theorem1"`` (dwell-time supervisor), ``"theorem2"`` (hysteresis) or
        ``"mode"`` (a fixed mode: its own SIIOS estimate ``β_i(s0, t) + γ(S[d, 0, t])``).
    t, s, S, bound, margin
        Sample times, ``|y(t)|``, ``S[d, 0, t]``, the bound and ``bound - s``.
    min_margin, t_min_margin
        The smallest margin and where it occurs.
    min_relative_margin
        ``min (bound - s)/bound``.
    violations
        Sample indices where ``margin < -tol``.
    ok
        No violation.
    guaranteed
        Whether the theorem's hypotheses hold (Assumption 2 for the theorems),
        i.e. whether the bound is a proven guarantee or only evaluated.
    assumption2
        The Assumption 2 report (``None`` for ``"mode"``).
    s0
        ``|h(x0)|``.
    notes
        What was evaluated and how.
    """

    kind: str
    t: np.ndarray = field(repr=False)
    s: np.ndarray = field(repr=False)
    S: np.ndarray = field(repr=False)
    bound: np.ndarray = field(repr=False)
    margin: np.ndarray = field(repr=False)
    min_margin: float
    t_min_margin: float
    min_relative_margin: float
    violations: tuple[int, ...]
    ok: bool
    guaranteed: bool
    assumption2: Assumption2Report | None = field(repr=False)
    s0: float
    notes: tuple[str, ...] = ()

    def summary(self) -> dict[str, Any]:
        """JSON-friendly summary."""
        return dict(kind=self.kind, s0=self.s0, min_margin=self.min_margin, t_min_margin=self.t_min_margin,
                    min_relative_margin=self.min_relative_margin, n_violations=len(self.violations),
                    ok=self.ok, guaranteed=self.guaranteed, notes=list(self.notes))


def _disturbance_fn(disturbance):
    if disturbance is None:
        return None
    if hasattr(disturbance, "disturbance_fn"):  # a SwitchedSystem
        if disturbance.disturbance is None:
            return None
        return disturbance.disturbance_fn()
    if callable(disturbance):
        return disturbance
    raise ConfigError("disturbance", "must be None (d ≡ 0), a callable d(t) or a SwitchedSystem")


def certify(result, bounds: Mapping[str, KLBound], supervisor, *, disturbance,
            gamma: Gain | None = None, norm: SNorm | None = None, tol: float = 1e-9,
            sup_points: int = 9, S=None) -> Certificate:
    """Evaluate the applicable bound along a simulated result.

    * :class:`~supervisory.DwellTimeSupervisor` → Theorem 1, eq. (6a),
      ``|y(t)| <= β̄(max{2Δ_M, |h(x0)|}, 0) + γ̄(S[d, 0, t])``;
    * :class:`~supervisory.HysteresisSupervisor` → Theorem 2, eq. (29),
      ``|y(t)| <= β̄(max{Δ_M, |h(x0)|}, 0) + γ(S[d, 0, t])``;
    * :class:`~supervisory.FixedMode` → the mode's own estimate ``β_i(|h(x0)|, t) + γ(S[d, 0, t])``.

    The bound is evaluated whether or not Assumption 2 holds; ``guaranteed`` says
    whether it is a theorem for this partition.  It is checked at the result's
    samples only (use ``t_eval``/``n_samples`` for resolution); ``S[d, 0, t]`` is
    computed on the same times by :meth:`SNorm.cumulative`.

    Parameters
    ----------
    result
        A :class:`~supervisory.SimulationResult`.
    bounds
        Mode name → :class:`KLBound` (all modes of the family: ``β̄`` is the sup over them).
    supervisor
        The supervisor used for the run.
    disturbance
        Required keyword: ``None`` for ``d ≡ 0``, a callable ``d(t)``, or the
        :class:`~supervisory.SwitchedSystem` of the run (its disturbance is used).
    gamma, norm
        The common gain and the norm ``S`` it acts on (needed when ``d ≠ 0``).
    tol
        Absolute tolerance for a violation (integration error).
    sup_points
        See :meth:`SNorm.cumulative`.
    S
        Precomputed ``S[d, 0, t]`` at the result's sample times (optional; many runs
        on the same time grid share it).

    Returns
    -------
    Certificate
    """
    from ..core.supervisors import DwellTimeSupervisor, FixedMode, HysteresisSupervisor

    d = _disturbance_fn(disturbance)
    if d is not None and (gamma is None or norm is None):
        raise ConfigError("gamma", "a disturbed run needs gamma and norm (the gain and the S it acts on)")
    if norm is not None and not isinstance(norm, SNorm):
        raise ConfigError("norm", f"must be an SNorm, got {type(norm).__name__}")
    t = np.asarray(result.t, dtype=float)
    s = np.asarray(result.s, dtype=float)
    if t.size == 0:
        raise ConfigError("result", "has no samples")
    s0 = float(s[0])
    if S is not None:
        S = np.asarray(S, dtype=float)
        if S.shape != t.shape:
            raise ConfigError("S", f"must have the shape of result.t {t.shape}, got {S.shape}")
    elif d is not None:
        S = norm.cumulative(d, t, sup_points=sup_points)
    else:
        S = np.zeros_like(t)
    notes = []
    rep = None
    if isinstance(supervisor, DwellTimeSupervisor):
        kind = "theorem1"
        bound = theorem1_bound(s0, S, supervisor.partition, bounds, gamma if d is not None else None)
        rep = check_assumption2(supervisor.partition, bounds, supervisor.dwell)
        guaranteed = rep.holds
    elif isinstance(supervisor, HysteresisSupervisor):
        kind = "theorem2"
        bound = theorem2_bound(s0, S, supervisor.partition, bounds, gamma if d is not None else None)
        rep = check_assumption2(supervisor.partition, bounds, None)
        guaranteed = rep.holds
    elif isinstance(supervisor, FixedMode):
        kind = "mode"
        if supervisor.mode not in bounds:
            raise ConfigError(f"bounds[{supervisor.mode!r}]", "no KL estimate for the fixed mode")
        b = bounds[supervisor.mode]
        g = _gamma_of(gamma if d is not None else None, S)
        bound = np.array([b(s0, tk - t[0]) for tk in t]) + g
        guaranteed = True
        notes.append("fixed mode: Assumption 1 estimate of the mode itself")
    else:
        raise ConfigError("supervisor", f"unsupported supervisor {type(supervisor).__name__}")
    bound = np.broadcast_to(np.asarray(bound, dtype=float), t.shape).copy()
    margin = bound - s
    j = int(np.argmin(margin))
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(bound > 0, margin / bound, np.inf)
    viol = tuple(int(i) for i in np.nonzero(margin < -tol)[0])
    if rep is not None and not rep.holds:
        notes.append("Assumption 2 fails for this partition: the bound is evaluated, not guaranteed")
    if d is not None:
        notes.append(f"S[d, 0, t] with norm {norm.name} (a={norm.a:g}, b={norm.b:g})")
    return Certificate(kind, t, s, S, bound, margin, float(margin[j]), float(t[j]), float(np.min(rel)), viol,
                       not viol, guaranteed, rep, s0, tuple(notes))


@dataclass(frozen=True)
class SampledCertificate:
    """:func:`certify` over many initial states.

    Attributes
    ----------
    n_runs, n_violations
        Runs certified and runs with at least one violation.
    min_margin, min_relative_margin
        Smallest margins over all runs and samples.
    worst_run
        Index of the run with the smallest margin.
    s0_range
        Smallest and largest ``|h(x0)|``.
    guaranteed
        Whether the theorem's hypotheses hold.
    statuses
        Run statuses that were not ``completed`` (run index, status).
    reach_times
        First times ``|y| <= reach_level`` per run (when ``reach_level`` was given; ``inf`` if never).
    """

    kind: str
    n_runs: int
    n_violations: int
    min_margin: float
    min_relative_margin: float
    worst_run: int
    s0_range: tuple[float, float]
    guaranteed: bool
    statuses: tuple[tuple[int, str], ...]
    reach_times: tuple[float, ...] = ()

    def summary(self) -> dict[str, Any]:
        return dict(kind=self.kind, n_runs=self.n_runs, n_violations=self.n_violations,
                    min_margin=self.min_margin, min_relative_margin=self.min_relative_margin,
                    worst_run=self.worst_run, s0_range=list(self.s0_range), guaranteed=self.guaranteed,
                    not_completed=[list(x) for x in self.statuses])


def first_time_below(result, level: float) -> float:
    """First sample time (linearly interpolated) at which ``|y| <= level``; ``inf`` if never."""
    s = np.asarray(result.s)
    t = np.asarray(result.t)
    idx = np.nonzero(s <= level)[0]
    if idx.size == 0:
        return math.inf
    i = int(idx[0])
    if i == 0:
        return float(t[0])
    # linear interpolation between the last sample above and the first below
    s1, s2 = s[i - 1], s[i]
    return float(t[i - 1] + (t[i] - t[i - 1]) * (s1 - level) / (s1 - s2))


def certify_sampled(system, supervisor, bounds: Mapping[str, KLBound], x0s, t_span, *,
                    gamma: Gain | None = None, norm: SNorm | None = None, reach_level: float | None = None,
                    tol: float = 1e-9, **sim_options) -> SampledCertificate:
    """Simulate from each initial state in ``x0s`` and :func:`certify` every run.

    The system's own disturbance is used.  ``sim_options`` go to
    :func:`~supervisory.simulate` (e.g. ``rtol``, ``n_samples``, ``t_eval``).
    """
    from ..simulation import simulate

    n_viol = 0
    min_m, min_rel, worst = math.inf, math.inf, -1
    s0s, bad, reach = [], [], []
    kind, guaranteed = "", True
    d = _disturbance_fn(system)
    cache: dict[bytes, np.ndarray] = {}
    for i, x0 in enumerate(x0s):
        res = simulate(system, supervisor, x0, t_span, **sim_options)
        if res.status.value != "completed":
            bad.append((i, res.status.value))
        S = None
        if d is not None and norm is not None:
            key = np.asarray(res.t, dtype=float).tobytes()
            if key not in cache:
                cache[key] = norm.cumulative(d, res.t)
            S = cache[key]
        c = certify(res, bounds, supervisor, disturbance=system, gamma=gamma, norm=norm, tol=tol, S=S)
        kind, guaranteed = c.kind, c.guaranteed
        n_viol += 0 if c.ok else 1
        if c.min_margin < min_m:
            min_m, worst = c.min_margin, i
        min_rel = min(min_rel, c.min_relative_margin)
        s0s.append(c.s0)
        if reach_level is not None:
            reach.append(first_time_below(res, reach_level))
    if not s0s:
        raise ConfigError("x0s", "is empty")
    return SampledCertificate(kind, len(s0s), n_viol, float(min_m), float(min_rel), worst,
                              (float(min(s0s)), float(max(s0s))), guaranteed, tuple(bad), tuple(reach))


def certify_batch(batch, system, supervisor, bounds: Mapping[str, KLBound], *, gamma: Gain | None = None,
                  S=0.0, offset=0.0, assumption2: Assumption2Report | None = None,
                  tol: float = 1e-9) -> SampledCertificate:
    """Check every run of a batch against the bound of Theorem 1 or 2 at its peak.

    A :class:`~supervisory.scale.batch.BatchResult` keeps no trajectory, only the peak
    ``max_t |y(t)|`` (maximised on the integrator's dense output).  The bounds of Theorems 1
    and 2 are ``c(s0) + g(S[d, 0, t])`` with ``g`` non-decreasing and ``S[d, 0, t]``
    non-decreasing in ``t``, so ``sup_t |y(t)| <= c(s0) + g(S[d, 0, T])`` is what the theorem
    implies for the peak: for ``d ≡ 0`` this is exactly the pointwise bound; for ``d ≠ 0`` it
    is weaker than the pointwise check of :func:`certify` (use that one on a few runs).

    Parameters
    ----------
    batch
        The :class:`~supervisory.scale.batch.BatchResult`.
    system
        The :class:`~supervisory.SwitchedSystem` (its output gives ``s0 = |h(x0)|``).
    supervisor
        :class:`~supervisory.HysteresisSupervisor` (Theorem 2, eq. (29)) or
        :class:`~supervisory.DwellTimeSupervisor` (Theorem 1, eq. (6a)).
    bounds
        Mode name → :class:`KLBound` (all the family's modes).
    gamma, S
        The gain and ``S[d, 0, T]`` (a scalar, or one value per run); ``S = 0`` needs no gain.
    offset
        A constant (or one per run) added to the bound: the contribution ``max_i γ_i(B_i)`` of
        modes whose estimates act on a "new disturbance" ``D_i`` bounded by ``B_i`` instead of
        on ``d`` (Section 5.2 of the paper; zero when every estimate acts on ``d``).
    assumption2
        The Assumption 2 report that makes the bound a theorem (``guaranteed``); by default
        :func:`~supervisory.analysis.assumption2.check_assumption2` on the partition (with the
        dwell time for Theorem 1).
    tol
        Absolute tolerance for a violation.

    Returns
    -------
    SampledCertificate
        ``kind`` is ``"theorem1"`` or ``"theorem2"``; margins are ``bound - peak``.
    """
    from ..core.supervisors import DwellTimeSupervisor, HysteresisSupervisor

    x0 = np.asarray(batch.x0, dtype=float)
    peaks = np.asarray(batch.metrics["peak_y"], dtype=float)
    n = x0.shape[0]
    if n == 0:
        raise ConfigError("batch", "has no runs")
    s0 = np.array([float(np.linalg.norm(np.asarray(system.output(x), dtype=float))) for x in x0])
    Sa = np.broadcast_to(np.asarray(S, dtype=float), (n,))
    off = np.broadcast_to(np.asarray(offset, dtype=float), (n,))
    if np.any(Sa > 0) and gamma is None:
        raise ConfigError("gamma", "a disturbed batch (S > 0) needs the gain gamma")
    g = gamma if np.any(Sa > 0) else None
    if isinstance(supervisor, HysteresisSupervisor):
        kind = "theorem2"
        bound = np.array([theorem2_bound(a, b, supervisor.partition, bounds, g) for a, b in zip(s0, Sa)])
        rep = assumption2 if assumption2 is not None else check_assumption2(supervisor.partition, bounds, None)
    elif isinstance(supervisor, DwellTimeSupervisor):
        kind = "theorem1"
        bound = np.array([theorem1_bound(a, b, supervisor.partition, bounds, g) for a, b in zip(s0, Sa)])
        rep = assumption2 if assumption2 is not None else check_assumption2(supervisor.partition, bounds,
                                                                           supervisor.dwell)
    else:
        raise ConfigError("supervisor", f"certify_batch needs a supervisor with a theorem, got {type(supervisor).__name__}")
    bound = bound + off
    margin = bound - peaks
    j = int(np.argmin(margin))
    rel = np.where(bound > 0, margin / np.where(bound > 0, bound, 1.0), np.inf)
    status = np.asarray(batch.status).astype(str)
    bad = tuple((int(i), str(status[i])) for i in np.nonzero(status != "completed")[0])
    return SampledCertificate(kind, int(n), int(np.count_nonzero(margin < -tol)), float(margin[j]),
                              float(np.min(rel)), j, (float(s0.min()), float(s0.max())), bool(rep.holds), bad)
