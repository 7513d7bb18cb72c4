"""``analyze_case``: the design-and-certify report of a case study; ``render``: as table, JSON or Markdown.

The report is one JSON-able dict.  Its ``tables`` list holds what a control
engineer reads (bounds per mode, entry levels, dwell times, Assumption 2
verdicts, the theorem bounds, the convergence-time estimate, the certificate
margins, the designed partition against the paper's); the other keys hold the
same data in structured form.  Non-finite numbers are written as the strings
``"inf"``, ``"-inf"``, ``"nan"`` so that the JSON is strict.
"""

from __future__ import annotations

import json
import math
import time
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..io.formats import json_safe, markdown_table, value_text

__all__ = ["analyze_case", "render", "pendulum_initial_states", "CASES", "FORMATS"]

CASES = ("pendulum", "lorenz")
FORMATS = ("table", "json", "markdown")


# ---------------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------------


def _clean(v):
    """JSON-able copy: numpy → Python, non-finite floats → strings."""
    return json_safe(v, nonfinite="string")


def _table(title: str, columns: list[str], rows: list[list], notes: list[str] | None = None) -> dict:
    return dict(title=title, columns=columns, rows=rows, notes=notes or [])


def pendulum_initial_states(n: int, *, seed: int = 0, radius: tuple[float, float] = (0.02, 12.0)) -> np.ndarray:
    """``n`` initial states ``(x1, x2, z1, z2)`` of the pendulum case with sampled errors.

    The error ``e(0) = x(0) - z(0)`` has a uniformly distributed direction and a
    log-uniform norm in ``radius`` (so every interval of the partition is a start);
    the pendulum state ``x(0)`` is uniform in ``[-π, π] × [-1, 1]``.
    """
    rng = np.random.default_rng(seed)
    ang = rng.uniform(0.0, 2 * np.pi, n)
    rad = np.exp(rng.uniform(math.log(radius[0]), math.log(radius[1]), n))
    x1 = rng.uniform(-np.pi, np.pi, n)
    x2 = rng.uniform(-1.0, 1.0, n)
    e1, e2 = rad * np.cos(ang), rad * np.sin(ang)
    return np.column_stack([x1, x2, x1 - e1, x2 - e2])


# ---------------------------------------------------------------------------------------------
# pendulum
# ---------------------------------------------------------------------------------------------


def _pendulum(options: dict, say=None) -> dict:
    from ..analysis.assumption2 import check_assumption2
    from ..analysis.certificates import certify, certify_sampled, first_time_below
    from ..analysis.dwell import DwellTimeFunction
    from ..analysis.levels import entry_levels, partition_from_bounds
    from ..analysis.theorems import corollary1_time, theorem1_bound, theorem2_bound
    from ..cases import pendulum as pc
    from ..analysis.design import certified_levels, design_partition, evaluate_cost
    from ..analysis.observers import pendulum_family, solve_lmi9
    from ..simulation import simulate
    from ..core.supervisors import DwellTimeSupervisor, FixedMode

    known = dict(method="shifted", fraction=0.5, norm="l2", n_runs=200, seed=0, t_final=pc.T_FINAL,
                 rtol=1e-8, atol=1e-10, n_samples=401, design=True, design_evaluations=80, design_runs=6,
                 cost="settle+wJ_u", weight=0.05, eps=pc.SETTLE_LEVEL, lmi=True, envelope=True, quick=False)
    unknown = set(options) - set(known)
    if unknown:
        raise ConfigError("options", f"unknown option(s) {sorted(unknown)}; known: {sorted(known)}")
    o = {**known, **options}
    if o["quick"]:
        o["n_runs"] = min(o["n_runs"], 40)
        o["design_evaluations"] = min(o["design_evaluations"], 30)
        o["design_runs"] = min(o["design_runs"], 3)
    if int(o["n_runs"]) < 1:
        raise ConfigError("n_runs", f"must be >= 1, got {o['n_runs']}")
    t_start = time.perf_counter()
    T = float(o["t_final"])
    sim = dict(rtol=o["rtol"], atol=o["atol"], n_samples=int(o["n_samples"]))
    fam = pendulum_family(method=o["method"], fraction=o["fraction"], norm=o["norm"])
    bnds = fam.bounds
    tables = []
    notes_modes = [
        f"P_i: {'(G+α/2 I)ᵀP+P(G+α/2 I) = -I, α_i = 2·' + str(o['fraction']) + '·min(-Re λ(G_i))' if o['method'] == 'shifted' else 'GᵀP+PG = -I, α_i = λmin(P^-1)'}; "
        "GᵀP+PG+αP ≤ 0 verified (residual = λmax(GᵀP+PG+αP)).",
        f"β_i(s,t) = sqrt(2κ(P_i)) s e^(-α_i t/4); γ = {fam.gamma.name} on S = {fam.norm.name} "
        "(the paper's γ(s) = 2ρϑ(B)s acting on the L2 norm of d).",
    ]
    rows = []
    lmi_rows = {}
    for r in fam.table():
        row = [r["mode"], r["alpha"], r["condition"], r["gain"], r["rate"], r["residual"], r["verified"]]
        if o["lmi"]:
            lr = solve_lmi9(pc.error_matrix(*pc.GAINS[r["mode"]]), r["alpha"])
            lg = math.sqrt(2 * lr.condition) if lr.feasible else math.inf
            lmi_rows[r["mode"]] = dict(condition=lr.condition, gain=lg, status=lr.status, residual=lr.residual)
            row.append(lg)
        rows.append(row)
    cols = ["mode", "α_i", "κ(P_i)", "gain sqrt(2κ)", "rate α/4", "residual", "verified"]
    if o["lmi"]:
        cols.append("LMI(9) min gain")
        notes_modes.append("LMI(9) min gain: sqrt(2κ) of the P minimising κ(P) subject to GᵀP+PG ≤ -αP "
                           "(cvxpy), same α — the best this β form can give.")
    tables.append(_table("KL estimates per mode (Section 5.1)", cols, rows, notes_modes))

    # empirical envelopes
    say("KL estimates done; empirical envelopes")
    env = {}
    if o["envelope"]:
        from ..analysis.empirical import fit_exponential_envelope

        sys0 = pc.pendulum_system(False)
        ang = np.linspace(0, 2 * np.pi, 24, endpoint=False)
        x0e = [np.array([0.0, 0.0, -math.cos(a), -math.sin(a)]) for a in ang]
        erows = []
        for m in pc.GAINS:
            f = fit_exponential_envelope(sys0, m, x0e, (0.0, 12.0), rtol=1e-10, atol=1e-13, n_samples=1201)
            env[m] = f.summary()
            erows.append([m, f.peak_ratio, f.gain, f.rate, bnds[m].gain, bnds[m].rate])
        tables.append(_table("Empirical exponential envelopes (24 unit initial errors, no disturbance)",
                             ["mode", "observed overshoot", "fit gain", "fit rate", "Lyapunov gain", "Lyapunov rate"],
                             erows, ["criterion 'area' (min gain/rate); a fit, not a certificate."]))

    # the paper's partition
    say("Assumption 2 on the paper's partition")
    part = pc.pendulum_partition()
    chi_b = entry_levels(pc.LEVELS, pc.INTERVAL_MODES, bnds)
    a2 = check_assumption2(part, bnds, pc.T_MIN)
    vrows = []
    for v in a2.verdicts:
        vrows.append([v.q, v.mode, v.lower, v.upper, v.entry, v.entry_bound, v.overshoot, v.next_level, v.ok,
                      "; ".join(v.reasons) or "—"])
    vcols = ["q", "θ_q", "Δ_q", "Δ_q+1", "χ_q (case)", "χ_θq(Δ_q+1)", "β_θq(Δ_q+1,0)", "Δ_q+2", "ok", "reason"]
    tables.append(_table(
        f"Assumption 2 — paper's partition Δ={pc.LEVELS}, θ={pc.INTERVAL_MODES}, T_min={pc.T_MIN} "
        f"(entry ratio {pc.DEFAULT_ENTRY_RATIO})", vcols, vrows,
        [f"holds: {a2.holds}", "A failed verdict means Theorem 1 does not guarantee its bound for this partition; "
         "the bound is still evaluated below."]))
    try:
        partition_from_bounds(pc.LEVELS, pc.INTERVAL_MODES, bnds)
        paper_from_bounds = "valid"
    except ConfigError as exc:
        paper_from_bounds = str(exc)
    dwell_paper = DwellTimeFunction(part, bnds)

    # a partition that satisfies Assumption 2 with these bounds
    cl = certified_levels(pc.LEVELS[0], pc.INTERVAL_MODES, bnds)
    cpart = partition_from_bounds(cl, pc.INTERVAL_MODES, bnds)
    cdwell = DwellTimeFunction(cpart, bnds)
    ca2 = check_assumption2(cpart, bnds, cdwell)
    csup = DwellTimeSupervisor(cpart, cdwell)
    vrows = []
    for v in ca2.verdicts:
        vrows.append([v.q, v.mode, v.lower, v.upper, v.entry, v.entry_bound, v.overshoot, v.next_level,
                      v.dwell_inf, v.dwell_sup, v.ok, "; ".join(v.reasons) or "—"])
    tables.append(_table(
        "Assumption 2 — certified partition (smallest levels with Δ_1 = 0.1, entry levels and T_q from the bounds)",
        ["q", "θ_q", "Δ_q", "Δ_q+1", "χ_q", "χ_θq(Δ_q+1)", "β_θq(Δ_q+1,0)", "Δ_q+2", "inf T_q", "sup T_q", "ok",
         "reason"], vrows,
        [f"holds: {ca2.holds}; T_min = {ca2.t_min:.4g}",
         f"T_M is clipped to t_max = T_M(10 Δ_M) = {cdwell.t_max:.4g} (Assumption 2 needs a bounded T_q)."]))
    trows = []
    for lab, dw in (("paper (χ = 0.9 Δ)", dwell_paper), ("certified", cdwell)):
        for r in dw.table():
            trows.append([lab, r["q"], r["mode"], r["target"], r["T_at_lower"], r["T_at_entry"], r["T_at_upper"]])
    tables.append(_table("Dwell-time functions T_q(s) of Corollary 1 (closed form)",
                         ["partition", "q", "θ_q", "target level", "T_q(Δ_q)", "T_q(χ_q)", "T_q(Δ_q+1)"], trows,
                         ["target: 0.5 Δ_1 for q = 0, χ_{q-1} otherwise; the paper's case uses the constant "
                          "T_min = 0.01 instead."]))

    # the case study's run
    say("the case study's run and its certificate")
    x0 = np.asarray(pc.X0, float)
    s0 = float(np.hypot(x0[0] - x0[2], x0[1] - x0[3]))
    sysd = pc.pendulum_system(True)
    sys0 = pc.pendulum_system(False)
    case_sup = pc.pendulum_supervisors()["hybrid"]
    res = simulate(sysd, case_sup, x0, (0.0, T), **sim)
    cert = certify(res, bnds, case_sup, disturbance=sysd, gamma=fam.gamma, norm=fam.norm)
    S_T = float(cert.S[-1])
    th1 = theorem1_bound(s0, S_T, part, bnds, fam.gamma)
    th1_0 = theorem1_bound(s0, 0.0, part, bnds, fam.gamma)
    th2 = theorem2_bound(s0, S_T, part, bnds, fam.gamma)
    est_c = corollary1_time(cdwell, s0)
    res_c = simulate(sys0, csup, x0, (0.0, max(T, est_c.total + 1.0)), **sim)
    reach_c = first_time_below(res_c, 0.5 * cpart.levels[1])
    tables.append(_table(
        f"Theorem bounds and the case run (|e(0)| = {s0:.4g}, T = {T:g})",
        ["quantity", "value"],
        [["S[d,0,T] (" + fam.norm.name + ")", S_T],
         ["Theorem 1 bound, d ≡ 0", th1_0],
         ["Theorem 1 bound (i), d = 0.05 sin(0.3t)", th1],
         ["Theorem 2 bound, same data", th2],
         ["peak |e| of the case run (paper partition, disturbed)", float(np.max(res.s))],
         ["certificate: smallest margin (bound − |e|)", cert.min_margin],
         ["certificate: violations", len(cert.violations)],
         ["guaranteed by Theorem 1 (Assumption 2 holds)", cert.guaranteed],
         ["Corollary 1 estimate of T_0.5Δ1, certified partition", est_c.total],
         ["  as printed (Σ_k≤r T_k(Δ_k+1))", est_c.paper_total],
         ["measured time to |e| ≤ 0.5Δ_1, certified partition, d ≡ 0", reach_c]],
        [f"Corollary 1 terms: {', '.join(f'{k} = {v:.4g}' for k, v in est_c.terms)}"]))

    # sampled certificates
    say(f"sampled certificates ({int(o['n_runs'])} runs x 4)")
    x0s = pendulum_initial_states(int(o["n_runs"]), seed=int(o["seed"]))
    crow = []
    sampled = {}
    e0s = np.hypot(x0s[:, 0] - x0s[:, 2], x0s[:, 1] - x0s[:, 3])
    est_all = [corollary1_time(cdwell, c) for c in e0s]
    for lab, sup in (("paper partition (case)", case_sup), ("certified partition", csup)):
        for dist, sy in (("none", sys0), ("0.05 sin(0.3t)", sysd)):
            cor1 = dist == "none" and isinstance(sup.dwell, DwellTimeFunction)
            horizon = max(T, max(e.total for e in est_all) + 1.0) if cor1 else T
            sim_h = dict(sim, n_samples=max(int(sim["n_samples"]), int(20 * horizon) + 1)) if cor1 else sim
            sc = certify_sampled(sy, sup, bnds, x0s, (0.0, horizon), gamma=fam.gamma, norm=fam.norm,
                                   reach_level=0.5 * sup.partition.levels[1] if cor1 else None, **sim_h)
            extra = ""
            if cor1:
                est = est_all
                ratios = [rt / e.total for rt, e in zip(sc.reach_times, est)]
                exceed = sum(1 for rt, e in zip(sc.reach_times, est) if rt > e.total)
                not_reached = sum(1 for rt in sc.reach_times if not math.isfinite(rt))
                extra = (f"Corollary 1 (d ≡ 0, horizon {horizon:.3g}): measured/estimate max {max(ratios):.3g}, "
                         f"exceeded in {exceed} runs, {not_reached} not reached")
                sampled[f"{lab}|{dist}|corollary1"] = dict(max_ratio=max(ratios), exceeded=exceed,
                                                            not_reached=not_reached)
            sampled[f"{lab}|{dist}"] = sc.summary()
            crow.append([lab, dist, sc.n_runs, sc.n_violations, sc.min_margin, sc.min_relative_margin,
                         sc.guaranteed, extra or "—"])
    tables.append(_table(
        f"Theorem 1 certificate over {int(o['n_runs'])} sampled initial errors (|e0| log-uniform in [0.02, 12])",
        ["supervisor", "disturbance", "runs", "violations", "min margin", "min rel. margin", "guaranteed", "notes"],
        crow, ["The certified partition's runs are longer than T when the Corollary 1 estimate is; margins are "
               "checked at the samples."]))

    # design
    say("partition design" if o["design"] else "no design")
    design_report = None
    if o["design"]:
        n_d = int(o["design_runs"])
        ang = np.linspace(0.3, 0.3 + 2 * np.pi, n_d, endpoint=False)
        rad = np.linspace(5.5, 8.0, n_d)
        dx0 = [x0] + [np.array([0.5, 0.0, 0.5 - r * math.cos(a), -r * math.sin(a)]) for r, a in
                      zip(rad[1:], ang[1:])]
        d = design_partition(sys0, pc.INTERVAL_MODES, dx0, (0.0, T), initial_levels=pc.LEVELS,
                             entry_ratio=pc.DEFAULT_ENTRY_RATIO, dwell=pc.T_MIN, cost=o["cost"], eps=o["eps"],
                             weight=o["weight"], max_evaluations=int(o["design_evaluations"]),
                             sim_options=sim)
        design_report = d.summary()
        opts = dict(sim, settle_level=o["eps"])
        rows = []
        sups = {**{m: FixedMode(m) for m in pc.GAINS}, "hybrid (paper)": case_sup, "hybrid (designed)": d.supervisor()}
        for lab, sup in sups.items():
            r0 = simulate(sys0, sup, x0, (0.0, T), **opts)
            cs = [evaluate_cost(simulate(sys0, sup, xx, (0.0, T), **opts), o["cost"], eps=o["eps"], weight=o["weight"])
                  for xx in dx0]
            rows.append([lab, float(np.mean(cs)), r0.metrics["settle_time"], r0.metrics["J_e"], r0.metrics["J_u"],
                         r0.metrics["peak_u"], int(r0.metrics["n_switches"])])
        tables.append(_table(
            f"Designed partition vs the paper's (cost {o['cost']}, ε = {o['eps']}, w = {o['weight']}, "
            f"mean over {n_d} initial errors, d ≡ 0)",
            ["observer", "mean cost", "settle (case x0)", "J_e", "J_u", "peak |u|", "switches"], rows,
            [f"paper: Δ = {list(pc.LEVELS)}, entry ratio {pc.DEFAULT_ENTRY_RATIO}; designed: Δ = "
             f"{[round(v, 4) for v in d.levels]}, entry ratio {d.entry_ratio:.4g} ({d.n_evaluations} evaluations, "
             f"{d.elapsed:.1f} s, Nelder–Mead); improvement {100 * d.improvement:.1f} %"]))

    report = dict(
        case="pendulum",
        options=o,
        elapsed=time.perf_counter() - t_start,
        modes={r["mode"]: {**{k: v for k, v in r.items() if k != "mode"}, **({"lmi": lmi_rows[r["mode"]]} if lmi_rows else {})}
               for r in fam.table()},
        gamma=dict(name=fam.gamma.name, coefficient=getattr(fam.gamma, "coefficient", None),
                   power=getattr(fam.gamma, "power", None), norm=fam.norm.name, a=fam.norm.a, b=fam.norm.b),
        envelopes=env,
        paper_partition=dict(levels=list(pc.LEVELS), modes=list(pc.INTERVAL_MODES), entry=list(part.entry),
                             entry_from_bounds=list(chi_b), from_bounds=paper_from_bounds,
                             assumption2=a2.as_dict(), dwell=dwell_paper.table()),
        certified_partition=dict(levels=list(cl), modes=list(pc.INTERVAL_MODES), entry=list(cpart.entry),
                                 assumption2=ca2.as_dict(), dwell=cdwell.table(), t_max=cdwell.t_max),
        theorem=dict(s0=s0, S_T=S_T, theorem1=th1, theorem1_undisturbed=th1_0, theorem2=th2),
        corollary1=dict(s0=s0, total=est_c.total, paper_total=est_c.paper_total, terms=[list(t) for t in est_c.terms],
                        measured=reach_c),
        certificate=dict(case_run=cert.summary(), sampled=sampled),
        design=design_report,
        tables=tables,
    )
    return _clean(report)


# ---------------------------------------------------------------------------------------------
# Lorenz
# ---------------------------------------------------------------------------------------------


def _lorenz(options: dict, say=None) -> dict:
    """The Lorenz report: the analysis of Section 5.2 as :func:`supervisory.analysis.lorenz_study.lorenz_analysis` argues it."""
    from ..analysis.lorenz_study import lorenz_analysis
    from ..cases import lorenz as lc

    known = dict(entry_ratio=lc.DEFAULT_ENTRY_RATIO, n_runs=1000, t_final=20.0, seed=0, attractor_time=500.0,
                 ball_runs=24, quick=False)
    unknown = set(options) - set(known)
    if unknown:
        raise ConfigError("options", f"unknown option(s) {sorted(unknown)}; known: {sorted(known)}")
    o = {**known, **options}
    if o["quick"]:  # a short look (the CLI's --quick, tests): fewer and shorter runs
        o.update(n_runs=min(int(o["n_runs"]), 100), t_final=min(float(o["t_final"]), 10.0),
                 attractor_time=min(float(o["attractor_time"]), 100.0), ball_runs=min(int(o["ball_runs"]), 6))
    t_start = time.perf_counter()
    say(f"absorbing ball, mode estimates, Assumption 2, Theorem 2 along {int(o['n_runs'])} runs (one call)")
    a = lorenz_analysis(entry_ratio=float(o["entry_ratio"]), n_runs=int(o["n_runs"]), t_final=float(o["t_final"]),
                        seed=int(o["seed"]), attractor_time=float(o["attractor_time"]), ball_runs=int(o["ball_runs"]))
    d = a.to_dict()
    ball, balld, att, bc = d["ball"], d["ball_disturbed"], d["attractor"], d["ball_check"]
    tables = [_table("Lorenz: absorbing ball and attractor (Section 5.2's footnote)", ["quantity", "value", "note"], [
        ["absorbing ball radius R (d = 0)", ball["radius"], ball["formula"]],
        ["absorbing ball radius, disturbance (41)", balld["radius"], balld["conditions"]],
        ["attractor sphere radius (numerical)", att["sphere"]["radius"], f"{att['n_samples']} samples after "
                                                                         f"t = {att['t_transient']:g}"],
        ["attractor / ball radius", att["max_ball_ratio"], "the attractor inside the ball"],
        ["long runs: max V/R² after entry", bc["max_V_over_R2_after_entry"], f"{bc['n_runs']} runs, "
                                                                             f"T = {bc['t_final']:g}"],
    ], [ball["source"]])]
    rows = []
    for key, est in d["estimates"].items():
        estd = d["estimates_disturbed"][key]
        rows.append([f"{key} {est['equation']}", est["input"], "global" if est["domain"] == math.inf else
                     f"|e| <= {est['domain']:g}", est["gain"], est["rate"], est["gamma"], est["nu"], estd["nu"],
                     est["residual"]])
    tables.append(_table("Lorenz: estimates of the three modes (sup norm)",
                         ["mode", "input", "domain", "β gain", "β rate", "γ", "ν (d = 0)", "ν (41)",
                          "Lyapunov residual"], rows,
                         ["β(s, t) = gain·s·e^(−rate·t), γ(S) = γ·S on each mode's own input; |input| <= |d| + ν|e| "
                          "+ |e|²/2 (ν: the master's largest norm on the ball).",
                          f"The paper's bound ‖D‖ <= ‖d‖ + 4ε² does not hold: max |D − d| = "
                          f"{d['D_check']['max_D']:.4g} on the attractor with ε = {d['D_check']['eps']:g} "
                          f"(the paper's bound: {d['D_check']['paper_bound']:g})."]))
    rows = []
    for name, rep, entry in (("paper", d["assumption2_paper"], None), ("nearest", d["assumption2_nearest"],
                                                                      d["nearest_entry"])):
        for v in rep["verdicts"]:
            rows.append([name, v["q"], v["mode"], v["entry"], v["entry_bound"], "yes" if v["ok"] else "no",
                         "; ".join(v["reasons"]) or "—"])
    tables.append(_table("Lorenz: Assumption 2 for the hysteresis supervisor (28), each mode where it is active",
                         ["partition", "q", "mode", "entry χ_q", "needs <=", "ok", "reason"], rows,
                         [f"paper's partition (entry ratio {o['entry_ratio']:g}): "
                          f"{'holds' if d['assumption2_paper']['holds'] else 'fails'}; nearest partition that "
                          f"passes: the same levels, entry levels {', '.join(f'{x:.4g}' for x in d['nearest_entry'])}"]))
    rows = []
    for part, by_d in d["certificates"].items():
        for dist, c in by_d.items():
            rows.append([part, "(41)" if dist != "none" else "none", c["n_runs"], c["eq29"]["n_violations"],
                         c["eq29"]["min_margin"], c["a_priori"]["n_violations"], c["a_priori"]["min_margin"],
                         c["peak_max"], c["max_switches"]])
    tables.append(_table(f"Lorenz: Theorem 2's bound (29) along {int(o['n_runs'])} runs (T = {float(o['t_final']):g})",
                         ["partition", "disturbance", "runs", "violations (29)", "min margin (29)",
                          "violations (ball)", "min margin (ball)", "max |e|", "max switches"], rows,
                         ["(ball): the a-priori bound 2R + Δ_M of the absorbing ball."] + list(d["notes"])))
    c_paper = d["certificates"]["paper"]
    report = dict(case="lorenz", options=o, elapsed=time.perf_counter() - t_start,
                  modes={k: dict(gain=v["gain"], rate=v["rate"], gamma=v["gamma"], input=v["input"],
                                 validity="global" if v["domain"] == math.inf else f"|e| <= {v['domain']:g}")
                         for k, v in d["estimates"].items()},
                  assumption2=dict(checkable=True, paper=d["assumption2_paper"]["holds"],
                                   nearest=d["assumption2_nearest"]["holds"], failures=d["failures"],
                                   nearest_entry=d["nearest_entry"]),
                  certificate={k: dict(violations=v["eq29"]["n_violations"], min_margin=v["eq29"]["min_margin"])
                               for k, v in c_paper.items()},
                  analysis=d, tables=tables)
    return _clean(report)


# ---------------------------------------------------------------------------------------------
# public API
# ---------------------------------------------------------------------------------------------


def analyze_case(case: str, **options: Any) -> dict:
    """The design-and-certify report of a case study (JSON-able dict).

    Parameters
    ----------
    case
        ``"pendulum"`` or ``"lorenz"``.
    **options
        Pendulum: ``method`` (``"shifted"``/``"plain"``), ``fraction`` (0.5), ``norm``
        (``"l2"``/``"sup"``), ``n_runs`` (200), ``seed``, ``t_final`` (20), ``rtol``,
        ``atol``, ``n_samples``, ``design`` (True), ``design_evaluations`` (80),
        ``design_runs`` (6), ``cost`` (``"settle+wJ_u"``), ``weight`` (0.05), ``eps``
        (0.05), ``lmi`` (True), ``envelope`` (True), ``quick`` (False: fewer runs).
        Lorenz: ``t_final``, ``rtol``, ``atol``, ``n_samples``, ``quick``.
        Both: ``progress``, a callable given a short description at each stage.

    Returns
    -------
    dict
        With ``case``, structured results and ``tables`` (see :func:`render`).

    Raises
    ------
    ConfigError
        Unknown case or option.
    """
    options = dict(options)
    say = options.pop("progress", None) or (lambda _m: None)
    if case == "pendulum":
        return _pendulum(options, say)
    if case == "lorenz":
        return _lorenz(options, say)
    raise ConfigError("case", f"unknown case {case!r}; choose one of {list(CASES)}")


def render(report: dict, fmt: str = "table") -> str:
    """Render a report of :func:`analyze_case` as ``"table"`` (rich text), ``"json"`` or ``"markdown"``."""
    if fmt == "json":
        return json.dumps(_clean(report), indent=2, ensure_ascii=False)
    if fmt not in FORMATS:
        raise ConfigError("format", f"unknown format {fmt!r}; choose one of {list(FORMATS)}")
    tables = report.get("tables", [])
    head = f"supervisory analyze {report.get('case', '?')}"
    if fmt == "markdown":
        out = [f"# {head}", ""]
        for t in tables:
            out += [f"## {t['title']}", ""]
            out += markdown_table(t["columns"], [[value_text(v) for v in r] for r in t["rows"]], escape=True)
            out.append("")
            for n in t.get("notes", []):
                out.append(f"- {n}")
            if t.get("notes"):
                out.append("")
        return "\n".join(out)
    try:
        from rich.console import Console
        from rich.table import Table
    except ImportError:  # pragma: no cover - rich is a dependency
        lines = [head]
        for t in tables:
            lines += ["", t["title"], "  ".join(t["columns"])]
            lines += ["  ".join(value_text(v) for v in r) for r in t["rows"]]
            lines += [f"  * {n}" for n in t.get("notes", [])]
        return "\n".join(lines)
    import io

    buf = io.StringIO()
    con = Console(file=buf, width=160, record=False, force_terminal=False, color_system=None)
    con.print(head)
    for t in tables:
        tb = Table(title=t["title"], title_justify="left")
        for c in t["columns"]:
            tb.add_column(c, overflow="fold")
        for r in t["rows"]:
            tb.add_row(*[value_text(v) for v in r])
        con.print(tb)
        for n in t.get("notes", []):
            con.print(f"  * {n}")
    return buf.getvalue()
