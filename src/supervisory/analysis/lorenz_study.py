"""The Lorenz case (Section 5.2), part 2: Assumption 2, the nearest partition, Theorem 2 along runs, the report.

The estimates come from :mod:`supervisory.analysis.lorenz_estimates` (its docstring explains
each piece); :func:`lorenz_analysis` runs everything and returns a frozen :class:`LorenzAnalysis`.
"""


from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from .assumption2 import Assumption2Report, check_assumption2_local
from .certificates import certify_batch
from .design import certified_levels
from .estimates import ExponentialKL
from ..cases import lorenz as lc
from ..core.partition import Partition
from ..core.supervisors import HysteresisSupervisor
from .lorenz_estimates import (
    DISTURBANCE_SUP, AbsorbingBall, AttractorEstimate, DBoundCheck, ModeEstimate, _lorenz_rhs, absorbing_ball,
    attractor_sphere, check_paper_D_bound, mode_estimates, sample_initial_states,
)

__all__ = [
    "lorenz_assumption2",
    "nearest_partition",
    "theorem2_offsets",
    "theorem2_certificates",
    "LorenzAnalysis",
    "ball_check",
    "lorenz_analysis",
]

# ---------------------------------------------------------------------------------------------
# 3. Assumption 2
# ---------------------------------------------------------------------------------------------


def _kl_bounds(est: Mapping[str, ModeEstimate]) -> dict[str, ExponentialKL]:
    return {k: v.kl for k, v in est.items()}


def lorenz_assumption2(partition: Partition, est: Mapping[str, ModeEstimate]) -> Assumption2Report:
    """Assumption 2 for the hysteresis supervisor with each mode checked where it is active.

    :func:`~supervisory.analysis.assumption2.check_assumption2_local` with the modes' KL
    estimates and domains (``linear``: ``|e| <= ε``; the others global).
    """
    return check_assumption2_local(partition, _kl_bounds(est), {k: v.domain for k, v in est.items()})


def nearest_partition(partition: Partition, est: Mapping[str, ModeEstimate]) -> Partition:
    """The paper's levels with every entry level lowered to ``χ_{θ_q}(Δ_{q+1})`` where it exceeds it.

    Keeps ``Δ`` (and so ``Δ_2 = ε``) and the modes; the entry levels are the largest that
    pass condition (3), so the hysteresis bands change as little as possible.
    """
    b = _kl_bounds(est)
    chi = []
    for q in range(partition.M):
        cb = b[partition.modes[q]].chi(partition.levels[q + 1])
        chi.append(min(partition.entry[q], cb))
    return Partition(partition.levels[1:], partition.modes, entry=chi)


def _failures(rep: Assumption2Report) -> list[dict[str, Any]]:
    out = []
    for v in rep.verdicts:
        if v.ok:
            continue
        row = dict(q=v.q, mode=v.mode, reasons=list(v.reasons))
        if math.isfinite(v.entry) and v.entry > v.entry_bound:
            row.update(condition="entry level χ_q <= χ_θq(Δ_q+1)", value=v.entry, limit=v.entry_bound,
                       excess=v.entry - v.entry_bound, ratio=v.entry / v.entry_bound)
        if math.isfinite(v.next_level) and v.overshoot > v.next_level:
            row.update(overshoot=v.overshoot, next_level=v.next_level)
        out.append(row)
    return out


# ---------------------------------------------------------------------------------------------
# 4. Theorem 2 along simulations
# ---------------------------------------------------------------------------------------------




def theorem2_offsets(partition: Partition, est: Mapping[str, ModeEstimate], *, d_sup: float,
                     ball: AbsorbingBall) -> dict[str, Any]:
    """The constant ``Γ = max_q γ_{θ_q}(B_q)`` that replaces ``γ(S[d])`` in (29).

    ``B_q`` bounds the input of ``θ_q`` while it is active: ``|e| <= Δ_{q+1}`` for ``q < M``;
    for the top interval ``|e| <= E_top = 2R + Δ_M`` (master in its ball of radius ``R``; the
    slave, free under (38), never leaves ``{V <= max(R², (R + Δ_M)²)}`` once there, and it enters
    the top interval at ``|e| = Δ_M`` or starts in the ball).  ``E_top`` is itself an a-priori
    bound on ``|e|`` for every run of :func:`sample_initial_states`.
    """
    M = partition.M
    e_top = 2.0 * ball.radius + partition.levels[M]
    terms = []
    for q in range(M + 1):
        m = partition.modes[q]
        E = partition.levels[q + 1] if q < M else e_top
        terms.append(dict(q=q, mode=m, e_max=E, input_bound=est[m].input_bound(d_sup, E),
                          offset=est[m].offset(d_sup, E)))
    return dict(gamma_offset=max(t["offset"] for t in terms), e_top=e_top, terms=terms)


def theorem2_certificates(partition: Partition, est: Mapping[str, ModeEstimate],
                          est_disturbed: Mapping[str, ModeEstimate] | None = None, *, n_runs: int = 1000,
                          t_final: float = 20.0, seed: int = 0, rtol: float = 1e-9, atol: float = 1e-11,
                          workers: int | None = 2, assumption2: Assumption2Report | None = None) -> dict[str, Any]:
    """Theorem 2 (29) along ``n_runs`` simulations, undisturbed and with (41).

    ``est`` bounds the inputs through the undisturbed ball, ``est_disturbed`` (default: rebuilt
    from the disturbed ball) through the ball for ``|d| <= 7.5``.  For each disturbance setting: the runs (numba engine, :func:`~supervisory.scale.batch.simulate_batch`),
    and three checks of every run's peak ``max_t |e(t)|``:

    * ``"eq29"``: ``β̄(max{Δ_M, |e0|}, 0) + Γ`` with ``Γ`` of :func:`theorem2_offsets` — the
      bound Theorem 2 gives with the modes' estimates on their own inputs ``d, D, D'``
      (guaranteed when :func:`lorenz_assumption2` holds);
    * ``"a_priori"``: ``E_top = 2R + Δ_M`` (no estimate used: the balls alone);
    * ``"eq29_d_only"``: ``β̄(max{Δ_M, |e0|}, 0) + ess sup|d|/c`` — (29) as if every mode were
      SIIOS on ``d`` with the cancellation mode's gain.  Not a theorem here (no control is not
      SIIOS on ``d``: the uncontrolled error is chaotic); reported to show what fails.
    """
    from ..scale.batch import simulate_batch

    sup = HysteresisSupervisor(partition)
    rep = assumption2 if assumption2 is not None else lorenz_assumption2(partition, est)
    b = _kl_bounds(est)
    out: dict[str, Any] = {}
    c = est["cancellation"].rate
    if est_disturbed is None:
        est_disturbed = mode_estimates(ball=absorbing_ball(disturbance_sup=DISTURBANCE_SUP),
                                       eps=est["linear"].domain)
    for label, disturbed in (("none", False), ("eq41", True)):
        d_sup = DISTURBANCE_SUP if disturbed else 0.0
        ball = absorbing_ball(disturbance_sup=d_sup)
        e_use = est_disturbed if disturbed else est
        X = sample_initial_states(n_runs, absorbing_ball(), seed=seed)  # the slave's ball: undisturbed
        sy = lc.lorenz_system(disturbed)
        res = simulate_batch(sy, sup, X, (0.0, float(t_final)), engine="numba", rtol=rtol, atol=atol,
                             workers=workers)
        offs = theorem2_offsets(partition, e_use, d_sup=d_sup, ball=ball)
        eq29 = certify_batch(res, sy, sup, b, offset=offs["gamma_offset"], assumption2=rep)
        dummy = Assumption2Report(False, rep.verdicts, rep.t_min, ("not a theorem: no control is not SIIOS on d",))
        d_only = certify_batch(res, sy, sup, b, offset=d_sup / c, assumption2=dummy)
        peaks = np.asarray(res.metrics["peak_y"], dtype=float)
        a_margin = offs["e_top"] - peaks
        out[label] = dict(
            disturbance=label, d_sup=d_sup, ball_radius=ball.radius, n_runs=int(n_runs), t_final=float(t_final),
            statuses=dict(zip(*[list(map(str, a)) if i == 0 else list(map(int, a))
                                for i, a in enumerate(np.unique(res.status.astype(str), return_counts=True))])),
            max_switches=int(np.max(res.n_switches)), peak_max=float(peaks.max()),
            offsets=offs, eq29=eq29.summary(),
            a_priori=dict(bound=offs["e_top"], n_violations=int(np.count_nonzero(a_margin < -1e-9)),
                          min_margin=float(a_margin.min())),
            eq29_d_only=d_only.summary(),
        )
    return out


# ---------------------------------------------------------------------------------------------
# the whole analysis
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LorenzAnalysis:
    """Everything :func:`lorenz_analysis` computed (JSON-friendly via :meth:`to_dict`).

    Attributes
    ----------
    params, eps, entry_ratio
        The case's parameters, ``ε = Δ_2`` and the paper-partition entry ratio used.
    ball, ball_disturbed
        :class:`AbsorbingBall` without disturbance and with ``|d| <= 7.5`` (41).
    attractor
        :class:`AttractorEstimate`.
    ball_check
        Long simulations of free Lorenz systems from states around the ball (library engine):
        the largest ``V/R²`` after a trajectory first entered the ball (``<= 1``: never left) and
        the largest excess of ``V(t)`` over the comparison bound (``<= 0``).
    estimates, estimates_disturbed
        :class:`ModeEstimate` per mode (``D`` bounds through the undisturbed / disturbed ball).
    D_check
        :class:`DBoundCheck` of the printed ``‖D‖ <= ‖d‖ + 4ε²``.
    assumption2_paper, assumption2_nearest
        Local Assumption 2 reports for the paper's partition and :func:`nearest_partition`.
    failures
        What fails for the paper's partition and by how much.
    nearest_entry, certified_levels
        The nearest partition's entry levels; the design toolkit's smallest certified levels
        (``certified_levels(Δ_1, θ, bounds)``) for comparison.
    certificates
        :func:`theorem2_certificates` for the paper's and the nearest partition.
    notes
        Decisions where the paper is silent.
    """

    params: Mapping[str, float]
    eps: float
    entry_ratio: float
    ball: AbsorbingBall
    ball_disturbed: AbsorbingBall
    attractor: AttractorEstimate
    ball_check: Mapping[str, Any]
    estimates: Mapping[str, ModeEstimate]
    estimates_disturbed: Mapping[str, ModeEstimate]
    D_check: DBoundCheck
    assumption2_paper: Assumption2Report
    assumption2_nearest: Assumption2Report
    failures: tuple[Mapping[str, Any], ...]
    nearest_entry: tuple[float, ...]
    certified_levels: tuple[float, ...]
    certificates: Mapping[str, Any] = field(repr=False)
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return _jsonable(dict(
            params=dict(self.params), eps=self.eps, entry_ratio=self.entry_ratio,
            ball=self.ball.as_dict(), ball_disturbed=self.ball_disturbed.as_dict(),
            attractor=self.attractor.as_dict(), ball_check=dict(self.ball_check),
            estimates={k: v.as_dict() for k, v in self.estimates.items()},
            estimates_disturbed={k: v.as_dict() for k, v in self.estimates_disturbed.items()},
            D_check=self.D_check.as_dict(),
            assumption2_paper=self.assumption2_paper.as_dict(),
            assumption2_nearest=self.assumption2_nearest.as_dict(),
            failures=[dict(f) for f in self.failures], nearest_entry=list(self.nearest_entry),
            certified_levels=list(self.certified_levels), certificates=dict(self.certificates),
            notes=list(self.notes)))


def _jsonable(o):
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, np.ndarray):
        return _jsonable(o.tolist())
    return o


def ball_check(ball: AbsorbingBall, *, n_runs: int = 24, t_final: float = 30.0, seed: int = 1,
               spread: float = 3.0) -> dict[str, Any]:
    """Free Lorenz trajectories (the case's ``no_control`` mode, numba engine) against the ball.

    Initial states: master and slave uniform in the ball of radius ``spread·R`` about the
    centre (most start outside).  Per run: ``V`` of both halves at 2001 samples; after the first
    sample with ``V <= R²`` the largest ``V/R²`` (forward invariance: ``<= 1``), and at all
    samples ``V(t) − (b/a + (V0 − b/a)e^{−at})`` (the comparison bound: ``<= 0``), plus the
    largest delay of the first sample in ``{V <= 1.05 b/a}`` after the comparison's predicted
    entry time (``<= 0`` up to the sample spacing).
    """
    from ..core.supervisors import FixedMode
    from ..simulation import simulate

    big = AbsorbingBall(ball.center, spread * ball.radius, 0.0, ball.comparison, "", "", "")
    X = np.hstack([sample_initial_states(n_runs, big, seed=seed)[:, 3:],
                   sample_initial_states(n_runs, big, seed=seed + 1)[:, 3:]])
    sy = lc.lorenz_system(False)
    R2 = ball.radius ** 2
    worst_after, worst_cmp, late = 0.0, -math.inf, -math.inf
    lvl = 1.05 * ball.comparison.limit
    for x0 in X:
        res = simulate(sy, FixedMode("no_control"), x0, (0.0, t_final), engine="numba", rtol=1e-10, atol=1e-10,
                       n_samples=2001)
        t = np.asarray(res.t)
        for half in (slice(0, 3), slice(3, 6)):
            V = ball.V(np.asarray(res.x)[:, half])
            inside = np.nonzero(V <= R2)[0]
            if inside.size:
                worst_after = max(worst_after, float(np.max(V[inside[0]:])) / R2)
            worst_cmp = max(worst_cmp, float(np.max(V - ball.comparison.level(V[0], t - t[0]))))
            below = np.nonzero(V <= lvl)[0]
            measured = float(t[below[0]]) if below.size else math.inf
            late = max(late, measured - ball.comparison.entry_time(float(V[0]), lvl))
    return dict(n_runs=int(n_runs), t_final=float(t_final), spread=float(spread),
                max_V_over_R2_after_entry=worst_after, max_excess_over_comparison=worst_cmp,
                max_entry_delay=late, entry_level=lvl, sample_spacing=float(t_final) / 2000.0)


def lorenz_analysis(*, entry_ratio: float = lc.DEFAULT_ENTRY_RATIO, n_runs: int = 1000, t_final: float = 20.0,
                    seed: int = 0, attractor_time: float = 500.0, ball_runs: int = 24,
                    workers: int | None = 2) -> LorenzAnalysis:
    """The Lorenz analysis of issue 14, items 1–4, for the paper's parameters.

    Parameters
    ----------
    entry_ratio
        The paper partition's ``χ_q = r Δ_{q+1}`` (the case's default 0.99).
    n_runs, t_final, seed
        The Theorem 2 certificate's runs (per disturbance setting and partition).
    attractor_time
        Length of the trajectory sampled for the attractor's sphere.
    ball_runs
        Trajectories of the ball check.
    workers
        Threads of the batches.
    """
    p = dict(lc.PARAMS)
    eps = lc.LEVELS[1]
    ball = absorbing_ball(p)
    ball_d = absorbing_ball(p, disturbance_sup=DISTURBANCE_SUP)
    attr = attractor_sphere(p, t_long=attractor_time, ball=ball)
    chk = ball_check(ball, n_runs=ball_runs)
    est = mode_estimates(p, ball=ball, eps=eps)
    est_d = mode_estimates(p, ball=ball_d, eps=eps)
    from scipy.integrate import solve_ivp

    s, r, b = p["sigma"], p["rho"], p["beta"]
    tt = np.linspace(50.0, 100.0, 2001)
    pts = solve_ivp(_lorenz_rhs(s, r, b), (0.0, 100.0), [0.1, 0.0, 0.0], method="DOP853", t_eval=tt,
                    rtol=1e-10, atol=1e-12).y.T
    dchk = check_paper_D_bound(pts, eps, ball=ball, attractor_max_norm=attr.max_norm, params=p)
    part = lc.lorenz_partition(entry_ratio)
    rep = lorenz_assumption2(part, est)
    near = nearest_partition(part, est)
    rep_n = lorenz_assumption2(near, est)
    cl = certified_levels(part.levels[1], part.modes, _kl_bounds(est))
    certs = dict(
        paper=theorem2_certificates(part, est, est_d, n_runs=n_runs, t_final=t_final, seed=seed, workers=workers,
                                    assumption2=rep),
        nearest=theorem2_certificates(near, est, est_d, n_runs=n_runs, t_final=t_final, seed=seed,
                                      workers=workers, assumption2=rep_n),
    )
    notes = (
        "Estimates act on each mode's own input (d, D, D') with the sup norm; the paper's common γ on d "
        "does not exist for (37), (38): their inputs contain terms linear in e with the master's state as "
        "coefficient (‖N(m)‖ = |m|).",
        "Decay a = σ_min of A, A' (= 1; the library's 'fraction 1/2' convention), P minimising κ(P) by LMI (31).",
        "With α = ρ = 28 the printed A equals A': the linear and uncontrolled modes have the same KL estimate; "
        "they differ in their inputs (D' carries ρ e1).",
        "The remark after Theorem 2: θ_q is checked on the outputs where (28) can have it active, [χ_{q-1}, Δ_{q+1}]; the "
        "remark's printed set for θ_1 ([Δ_0, Δ_1] ∪ [Δ_2, Δ_3]) reads as the figure's example, not as this case.",
        "Initial errors: master at (39)'s (0.1, 0, 0) (inside the ball), slave uniform in the absorbing ball.",
        "Batch certificates check each run's peak against the bound at t = T (the bound is non-decreasing in t); "
        "for d ≡ 0 that is the pointwise bound.",
    )
    return LorenzAnalysis(p, float(eps), float(entry_ratio), ball, ball_d, attr, chk, est, est_d, dchk, rep, rep_n,
                          tuple(_failures(rep)), tuple(near.entry), tuple(cl), certs, notes)
