"""Theorems 1 and 2 and Corollary 2 certified along pendulum simulations (Section 5.1).

* :func:`pendulum_theorem_certificates`: 1,000 sampled initial errors, with and without the
  disturbance ``0.05 sin(0.3 t)``; Theorem 1 (6a) for the dwell-time supervisor (5) and
  Theorem 2 (29) for the hysteresis supervisor (28) on the same partitions — the paper's
  (``Δ = (0.1, 2, 5)``, entry ratio 0.9, ``T_min = 0.01``) and the certified one
  (:func:`~supervisory.analysis.design.certified_levels` with entry levels and dwell times of
  eqs. (23), (24) from the Section 5.1 estimates).
* :func:`corollary2_certificate`: the hypothesis of Corollary 2 per interval
  (:func:`~supervisory.analysis.theorems.corollary2_check`) and, on the intervals where it
  holds, the switched system's measured time to reach the level the corollary compares
  against its estimate ``T_q(s0) + T_{q-1}(χ_{q-1})``, and against the fixed mode ``θ_q``.

Both return JSON-friendly dicts.  The estimates are those of
:func:`~supervisory.analysis.observers.pendulum_family` with ``norm="sup"`` (``γ`` linear in
``ess sup|d|``, so a batch's ``S[d, 0, T] = 0.05`` is exact for ``T >= π/0.6``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .assumption2 import check_assumption2
from .certificates import certify_batch, first_time_below
from .design import certified_levels
from .dwell import DwellTimeFunction
from .levels import partition_from_bounds
from .observers import pendulum_family
from .theorems import corollary2_check
from ..cases import pendulum as pc
from ..core.supervisors import DwellTimeSupervisor, FixedMode, HysteresisSupervisor
from ..errors import ConfigError

__all__ = [
    "pendulum_initial_states",
    "compiled_dwell",
    "certified_pendulum",
    "pendulum_theorem_certificates",
    "corollary2_certificate",
]


def pendulum_initial_states(n: int, *, lo: float = 0.02, hi: float = 12.0, seed: int = 0) -> np.ndarray:
    """``n`` states ``(x1, x2, z1, z2)``: plant at ``(0.5, 0)``, ``|e0|`` log-uniform in ``[lo, hi]``, direction uniform."""
    if not 0 < lo < hi:
        raise ConfigError("lo", f"needs 0 < lo < hi, got {lo}, {hi}")
    rng = np.random.default_rng(seed)
    r = np.exp(rng.uniform(math.log(lo), math.log(hi), int(n)))
    th = rng.uniform(0.0, 2.0 * math.pi, int(n))
    e = np.column_stack([r * np.cos(th), r * np.sin(th)])
    x = np.tile([0.5, 0.0], (int(n), 1))
    return np.hstack([x, x - e])


def compiled_dwell(T: DwellTimeFunction):
    """A plain function ``dwell(q, s)`` equal to ``T(q, s)`` for exponential bounds (numba-compilable).

    The closed form ``max(0, ln(k s_eff/target)/r)`` with ``s_eff`` clamped as in
    :meth:`DwellTimeFunction.raw`, clipped up to ``t_min`` and, on the top interval, down to
    ``t_max``.
    """
    P = T.partition
    if not all(T.bounds[m].is_exponential for m in P.modes):
        raise ConfigError("dwell", "compiled_dwell needs exponential bounds for every mode")
    M = P.M
    ks = tuple(float(T.bounds[m].gain) for m in P.modes)
    rs = tuple(float(T.bounds[m].rate) for m in P.modes)
    tg = tuple(float(v) for v in T.targets)
    lv = tuple(float(v) for v in P.levels) + (math.inf,)
    tmin = float(T.t_min) if T.t_min is not None else 0.0
    tmax = float(T.t_max)

    def dwell(q, s):
        if q == 0:
            se = lv[1]
        else:
            se = s if s > lv[q] else lv[q]
            if q < M and se > lv[q + 1]:
                se = lv[q + 1]
        v = ks[q] * se
        out = 0.0
        if v > tg[q]:
            out = math.log(v / tg[q]) / rs[q]
        if out < tmin:
            out = tmin
        if q == M and out > tmax:
            out = tmax
        return out

    return dwell


def certified_pendulum(fam=None):
    """The certified partition, its :class:`DwellTimeFunction` and the family (Section 5.1 estimates)."""
    fam = fam or pendulum_family(norm="sup")
    modes = pc.INTERVAL_MODES
    lv = certified_levels(pc.LEVELS[0], modes, fam.bounds)
    part = partition_from_bounds(lv, modes, fam.bounds)
    T = DwellTimeFunction(part, fam.bounds)
    return part, T, fam


def pendulum_theorem_certificates(*, n_runs: int = 1000, t_final: float = 20.0, seed: int = 0,
                                  rtol: float = 1e-9, atol: float = 1e-11, workers: int | None = 2) -> dict[str, Any]:
    """Theorems 1 and 2 at the peak of every run (see the module notes).

    Returns ``{partition: {supervisor: {disturbance: SampledCertificate.summary()}}}`` with
    ``partition`` in ``("paper", "certified")``, ``supervisor`` in ``("dwell", "hysteresis")``
    (Theorem 1 and Theorem 2) and ``disturbance`` in ``("none", "sin")``.
    """
    from ..scale.batch import simulate_batch

    part_c, T, fam = certified_pendulum()
    part_p = pc.pendulum_partition()
    X = pendulum_initial_states(n_runs, seed=seed)
    S_sin = 0.05 if t_final >= math.pi / 0.6 else abs(0.05 * math.sin(0.3 * t_final))
    out: dict[str, Any] = {}
    for pname, part, dwell in (("paper", part_p, pc.T_MIN), ("certified", part_c, compiled_dwell(T))):
        row = {}
        for kind in ("dwell", "hysteresis"):
            if kind == "dwell":
                sup = DwellTimeSupervisor(part, dwell)
                rep = check_assumption2(part, fam.bounds, T if pname == "certified" else pc.T_MIN)
            else:
                sup = HysteresisSupervisor(part)
                rep = check_assumption2(part, fam.bounds, None)
            cell = {}
            for dname, disturbed in (("none", False), ("sin", True)):
                sy = pc.pendulum_system(disturbed)
                res = simulate_batch(sy, sup, X, (0.0, float(t_final)), engine="numba", rtol=rtol, atol=atol,
                                     workers=workers)
                c = certify_batch(res, sy, sup, fam.bounds, gamma=fam.gamma, S=S_sin if disturbed else 0.0,
                                  assumption2=rep)
                summ = c.summary()
                summ.update(peak_max=float(np.max(res.metrics["peak_y"])), S=S_sin if disturbed else 0.0,
                            max_switches=int(np.max(res.n_switches)))
                cell[dname] = summ
            row[kind] = cell
        out[pname] = row
    out["gamma"] = dict(name=fam.gamma.name, coefficient=float(fam.gamma.coefficient), norm=fam.norm.name)
    out["n_runs"] = int(n_runs)
    out["t_final"] = float(t_final)
    return out


def corollary2_certificate(*, n_runs: int = 200, seed: int = 0, rtol: float = 1e-9, atol: float = 1e-11,
                           n_samples: int = 8001) -> dict[str, Any]:
    """Corollary 2 on the certified pendulum partition (``d ≡ 0``, dwell-time supervisor (5)).

    For each interval ``q`` where the hypothesis holds: ``n_runs`` starts with ``|e0|`` uniform
    in ``[Δ_q, Δ_{q+1})`` (``[Δ_M, 10 Δ_M)`` on top), direction uniform; per run the first time
    ``|e| <= level_q = β_{θ_{q-1}}(χ_{q-1}, L)`` of the switched system and of the fixed mode
    ``θ_q``, against the switched estimate ``T_q(|e0|) + L``.
    """
    from ..simulation import simulate

    part, T, fam = certified_pendulum()
    rep = corollary2_check(T)
    sy = pc.pendulum_system(False)
    sup = DwellTimeSupervisor(part, compiled_dwell(T))
    rng = np.random.default_rng(seed)
    rows = []
    for iv in rep.intervals:
        row = iv.as_dict()
        row.pop("s_checked", None)
        if iv.holds:
            q = iv.q
            lo = part.levels[q]
            hi = part.levels[q + 1] if q < part.M else 10.0 * part.levels[part.M]
            s0 = rng.uniform(lo, hi, int(n_runs))
            th = rng.uniform(0.0, 2.0 * math.pi, int(n_runs))
            exceed, worst_ratio, faster, worse_alone = 0, 0.0, 0, 0
            for s, a in zip(s0, th):
                e = (s * math.cos(a), s * math.sin(a))
                x0 = np.array([0.5, 0.0, 0.5 - e[0], -e[1]])
                pred = float(T.raw(q, s)) + iv.window
                span = (0.0, 1.5 * pred + 1.0)
                r_sw = simulate(sy, sup, x0, span, engine="numba", rtol=rtol, atol=atol, n_samples=n_samples)
                r_al = simulate(sy, FixedMode(part.modes[q]), x0, span, engine="numba", rtol=rtol, atol=atol,
                                n_samples=n_samples)
                t_sw = first_time_below(r_sw, iv.level)
                t_al = first_time_below(r_al, iv.level)
                exceed += int(not t_sw <= pred)
                worst_ratio = max(worst_ratio, t_sw / pred)
                faster += int(t_sw <= t_al)
                worse_alone += int(t_al > pred)
            row.update(n_runs=int(n_runs), n_exceeding_estimate=exceed, max_measured_over_estimate=worst_ratio,
                       n_switched_faster_than_alone=faster, n_alone_slower_than_switched_estimate=worse_alone)
        rows.append(row)
    return dict(holds=rep.holds, intervals=rows, levels=list(part.levels), entry=list(part.entry))
