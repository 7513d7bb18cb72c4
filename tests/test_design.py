"""Design: eq. (27), certified levels, the numerical partition design, the analysis report."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from supervisory import ConfigError
from supervisory.analysis.assumption2 import check_assumption2
from supervisory.analysis.dwell import DwellTimeFunction
from supervisory.analysis.estimates import ExponentialKL, KLBound
from supervisory.analysis.levels import partition_from_bounds
from supervisory.paper.report import analyze_case, render
from supervisory.cases import pendulum as pc
from supervisory.analysis.design import certified_levels, design_partition, evaluate_cost, optimal_switching_level
from supervisory.analysis.empirical import envelope_from_samples, fit_exponential_envelope
from supervisory.analysis.observers import pendulum_family

# ---------------------------------------------------------------------------------------------
# eq. (27)
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("k1, r1, k0, r0", [(3.0, 2.0, 1.5, 0.5), (3.0, 0.4, 1.2, 1.0), (1.0, 1.0, 1.0, 1.0)])
def test_deltaep_exponential_closed_vs_numeric(k1, r1, k0, r0):
    up, lo = ExponentialKL(k1, r1), ExponentialKL(k0, r0)
    for s in (0.5, 2.0, 10.0):
        c = optimal_switching_level(up, lo, s, 0.01)
        n = optimal_switching_level(up, lo, s, 0.01, method="numeric")
        assert c.method == "closed" and n.method == "numeric"
        assert n.time == pytest.approx(c.time, abs=1e-9)
        # brute force over a fine grid of Δ ≤ s
        grid = np.geomspace(1e-6, s, 4000)
        brute = min(up.time_to(s, D) + lo.time_to(D, 0.01) for D in grid)
        assert c.time <= brute + 1e-9
        # eq. (27) charges 𝒯_1(s, Δ) even at Δ = s (β_1(s, 0) = k_1 s > s): the optimum is an endpoint
        assert c.level == pytest.approx(min(s, 0.01 / k0)) or c.level == pytest.approx(s)


def test_deltaep_faster_upper_switches_at_kink():
    up, lo = ExponentialKL(2.0, 3.0), ExponentialKL(1.5, 0.5)
    c = optimal_switching_level(up, lo, 5.0, 0.01)
    assert c.level == pytest.approx(0.01 / 1.5)  # χ_0(ε): mode 1 all the way to where mode 0 needs no time


def test_deltaep_general_bounds_interior_optimum():
    # β_1 fast far from zero, slow near it; β_0 the reverse: an interior level exists
    up = KLBound(lambda s, t: 1.2 * s / (1.0 + 5.0 * t))
    lo = ExponentialKL(1.2, 1.0)
    s, eps = 10.0, 0.01
    c = optimal_switching_level(up, lo, s, eps)
    grid = np.geomspace(1e-5, s, 20000)
    vals = [up.time_to(s, D) + lo.time_to(D, eps) for D in grid]
    assert c.time <= min(vals) + 1e-6
    assert 1e-3 < c.level < s
    with pytest.raises(ConfigError):
        optimal_switching_level(up, lo, s, -1.0)
    with pytest.raises(ConfigError):
        optimal_switching_level(up, lo, s, eps, method="closed")


def test_certified_levels_satisfy_assumption2():
    fam = pendulum_family()
    lv = certified_levels(0.1, pc.INTERVAL_MODES, fam.bounds)
    part = partition_from_bounds(lv, pc.INTERVAL_MODES, fam.bounds)
    rep = check_assumption2(part, fam.bounds, DwellTimeFunction(part, fam.bounds))
    assert rep.holds, rep.reasons
    # tight: without the slack Assumption 2 or an entry band fails
    with pytest.raises(ConfigError):
        certified_levels(0.1, pc.INTERVAL_MODES, fam.bounds, slack=1.0)
    lv_tight = [lv[0], lv[1] / 1.05 * 0.999, lv[2]]
    with pytest.raises(ConfigError):
        partition_from_bounds(lv_tight, pc.INTERVAL_MODES, fam.bounds)


# ---------------------------------------------------------------------------------------------
# empirical envelope
# ---------------------------------------------------------------------------------------------


def test_envelope_exact_on_synthetic_exponentials():
    t = np.linspace(0.0, 5.0, 501)
    runs = [s0 * 2.0 * np.exp(-1.5 * t) for s0 in (0.5, 1.0, 3.0)]
    runs = [np.concatenate([[r[0] / 2.0], r[1:]]) for r in runs]  # |y(0)| = s0, then 2 s0 e^{-1.5 t}
    f = envelope_from_samples([t] * 3, runs, criterion="rate", rate=1.5)
    assert f.gain == pytest.approx(2.0, rel=1e-12)
    g = envelope_from_samples([t] * 3, runs, criterion="gain", gain=2.0)
    assert g.rate == pytest.approx(1.5, rel=1e-8)
    a = envelope_from_samples([t] * 3, runs)
    for tt, r in zip([t] * 3, runs):
        assert np.all(r <= a.gain * r[0] * np.exp(-a.rate * tt) * (1 + 1e-12))
    with pytest.raises(ConfigError):
        envelope_from_samples([t], runs[:1], criterion="gain", gain=1.5)  # below the observed overshoot


def test_envelope_pendulum_consistent_with_lyapunov():
    fam = pendulum_family()
    sys0 = pc.pendulum_system(False)
    ang = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    x0s = [np.array([0.0, 0.0, -math.cos(a), -math.sin(a)]) for a in ang]
    for m in pc.GAINS:
        f = fit_exponential_envelope(sys0, m, x0s, (0.0, 10.0), rtol=1e-10, atol=1e-13, n_samples=1001)
        # the Lyapunov estimate is valid, so it dominates what is observed
        assert f.peak_ratio <= fam.bounds[m].gain
        assert 0 < f.rate < 2 * pc.POLES[m][0]
        assert f.bound().gain >= 1.0


# ---------------------------------------------------------------------------------------------
# numerical design
# ---------------------------------------------------------------------------------------------


def _design_x0s(n):
    ang = np.linspace(0.3, 0.3 + 2 * np.pi, n, endpoint=False)
    rad = np.linspace(5.5, 8.0, n)
    return [np.asarray(pc.X0)] + [np.array([0.5, 0.0, 0.5 - r * math.cos(a), -r * math.sin(a)])
                                  for r, a in zip(rad[1:], ang[1:])]


def test_design_beats_paper_partition():
    sys0 = pc.pendulum_system(False)
    x0s = _design_x0s(3)
    d = design_partition(sys0, pc.INTERVAL_MODES, x0s, (0.0, pc.T_FINAL), initial_levels=pc.LEVELS,
                         entry_ratio=pc.DEFAULT_ENTRY_RATIO, dwell=pc.T_MIN, cost="settle+wJ_u", eps=0.05,
                         weight=0.05, max_evaluations=40, sim_options=dict(n_samples=201))
    print(f"\npaper: levels {pc.LEVELS} ratio {pc.DEFAULT_ENTRY_RATIO} cost {d.initial_cost:.4f} | "
          f"designed: levels {tuple(round(v, 4) for v in d.levels)} ratio {d.entry_ratio:.4f} cost {d.cost:.4f}")
    assert d.cost < d.initial_cost
    assert d.improvement > 0.05
    # the reported cost is reproduced by an independent evaluation
    from supervisory import simulate

    again = np.mean([evaluate_cost(simulate(sys0, d.supervisor(), x, (0.0, pc.T_FINAL), rtol=1e-8, atol=1e-10,
                                            n_samples=201, settle_level=0.05), "settle+wJ_u") for x in x0s])
    assert again == pytest.approx(d.cost, rel=1e-9)
    paper = np.mean([evaluate_cost(simulate(sys0, pc.pendulum_supervisors()["hybrid"], x, (0.0, pc.T_FINAL),
                                            rtol=1e-8, atol=1e-10, n_samples=201, settle_level=0.05),
                                   "settle+wJ_u") for x in x0s])
    assert paper == pytest.approx(d.initial_cost, rel=1e-9)


def test_design_bad_input():
    sys0 = pc.pendulum_system(False)
    with pytest.raises(ConfigError):
        design_partition(sys0, pc.INTERVAL_MODES, [pc.X0], (0, 1), initial_levels=(0.1, 2.0))
    with pytest.raises(ConfigError):
        design_partition(sys0, pc.INTERVAL_MODES, [pc.X0], (0, 1), initial_levels=pc.LEVELS, cost="fastest")
    with pytest.raises(ConfigError):
        design_partition(sys0, pc.INTERVAL_MODES, [], (0, 1), initial_levels=pc.LEVELS)


# ---------------------------------------------------------------------------------------------
# the report
# ---------------------------------------------------------------------------------------------


def test_analyze_pendulum_report_renders():
    rep = analyze_case("pendulum", n_runs=8, design=False, envelope=False, lmi=False)
    assert rep["case"] == "pendulum"
    assert rep["paper_partition"]["assumption2"]["holds"] is False
    assert rep["certified_partition"]["assumption2"]["holds"] is True
    for key, v in rep["certificate"]["sampled"].items():
        if "corollary1" not in key:
            assert v["n_violations"] == 0
    js = json.loads(render(rep, "json"))
    assert js["theorem"]["theorem1"] == pytest.approx(rep["theorem"]["theorem1"])
    md = render(rep, "markdown")
    assert "Assumption 2" in md and "| q |" in md
    tb = render(rep, "table")
    assert "KL estimates per mode" in tb
    with pytest.raises(ConfigError):
        render(rep, "html")
    with pytest.raises(ConfigError):
        analyze_case("pendulum", bogus=1)
    with pytest.raises(ConfigError):
        analyze_case("vanderpol")


def test_analyze_lorenz_report():
    """analyze lorenz: estimates for all three modes, an Assumption 2 verdict, Theorem 2 along runs (quick)."""
    rep = analyze_case("lorenz", quick=True, n_runs=60)
    c = rep["modes"]["cancellation"]["rate"]
    # λmin([[σ, -√((1-λ)σ)], [.., 1]]) with σ = 10, λ = 0.1: (11 - √117)/2
    assert c == pytest.approx((11.0 - math.sqrt(117.0)) / 2.0)
    assert set(rep["modes"]) == {"cancellation", "linear", "no_control"}
    assert all(math.isfinite(m["gain"]) and m["rate"] > 0 for m in rep["modes"].values())
    assert rep["assumption2"]["checkable"] is True
    assert rep["assumption2"]["paper"] is False and rep["assumption2"]["nearest"] is True
    assert all(v["violations"] == 0 for v in rep["certificate"].values())
    assert rep["analysis"]["certificates"]["paper"]["none"]["n_runs"] == 60
    text = render(rep, "json")
    assert "Infinity" not in text and "NaN" not in text  # strict JSON
    json.loads(text)
    md = render(rep, "markdown")
    assert "Assumption 2" in md and "Theorem 2" in md
