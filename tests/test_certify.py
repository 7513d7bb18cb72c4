"""Certificates along simulated pendulum-observer runs (docs/pendulum.md).

P_i from the Lyapunov equation of each gain, α_i from the closed-loop eigenvalues
(``supervisory.analysis.observers``, method "shifted"); the Theorem 1 bound is evaluated
along runs from 200 sampled initial errors, without and with the disturbance.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from supervisory import ConfigError, DwellTimeSupervisor, FixedMode, Partition, simulate
from supervisory.analysis.certificates import certify, certify_sampled
from supervisory.analysis.dwell import DwellTimeFunction
from supervisory.analysis.estimates import ExponentialKL
from supervisory.analysis.levels import partition_from_bounds
from supervisory.analysis.theorems import corollary1_time
from supervisory.paper.report import pendulum_initial_states
from supervisory.cases import pendulum as pc
from supervisory.analysis.design import certified_levels
from supervisory.analysis.observers import pendulum_family

N_RUNS = 200
SIM = dict(rtol=1e-8, atol=1e-10, n_samples=201)
T = pc.T_FINAL


@pytest.fixture(scope="module")
def family():
    return pendulum_family()


@pytest.fixture(scope="module")
def x0s():
    return pendulum_initial_states(N_RUNS, seed=0)


@pytest.fixture(scope="module")
def certified(family):
    lv = certified_levels(pc.LEVELS[0], pc.INTERVAL_MODES, family.bounds)
    part = partition_from_bounds(lv, pc.INTERVAL_MODES, family.bounds)
    dwell = DwellTimeFunction(part, family.bounds)
    return DwellTimeSupervisor(part, dwell)


def _e0(x0s):
    return np.hypot(x0s[:, 0] - x0s[:, 2], x0s[:, 1] - x0s[:, 3])


@pytest.mark.parametrize("disturbed", [False, True])
def test_theorem1_holds_paper_supervisor(family, x0s, disturbed):
    """The case study's supervisor (paper partition, χ = 0.9Δ, T = 0.01): bound evaluated, not guaranteed."""
    sys_ = pc.pendulum_system(disturbed)
    sup = pc.pendulum_supervisors()["hybrid"]
    sc = certify_sampled(sys_, sup, family.bounds, x0s, (0.0, T), gamma=family.gamma, norm=family.norm, **SIM)
    print(f"\npaper supervisor, disturbed={disturbed}: runs={sc.n_runs} violations={sc.n_violations} "
          f"min margin={sc.min_margin:.4g} min relative margin={sc.min_relative_margin:.4g}")
    assert sc.n_runs == N_RUNS >= 200
    assert not sc.statuses
    assert sc.n_violations == 0
    assert sc.min_margin > 0
    assert sc.kind == "theorem1"
    assert not sc.guaranteed  # Assumption 2 fails for the paper's partition with these bounds
    assert _e0(x0s).max() > 2 * pc.LEVELS[-1] and _e0(x0s).min() < pc.LEVELS[0]


@pytest.mark.parametrize("disturbed", [False, True])
def test_theorem1_holds_certified_supervisor(family, x0s, certified, disturbed):
    sys_ = pc.pendulum_system(disturbed)
    sc = certify_sampled(sys_, certified, family.bounds, x0s, (0.0, T), gamma=family.gamma, norm=family.norm,
                           **SIM)
    print(f"\ncertified supervisor, disturbed={disturbed}: violations={sc.n_violations} "
          f"min margin={sc.min_margin:.4g}")
    assert sc.guaranteed
    assert sc.n_violations == 0 and sc.min_margin > 0


def test_corollary1_estimate_bounds_measured_time(family, x0s, certified):
    """d ≡ 0: the time to reach |e| <= 0.5 Δ_1 never exceeds the Corollary 1 estimate."""
    dwell = certified.dwell
    est = [corollary1_time(dwell, s0) for s0 in _e0(x0s)]
    horizon = max(e.total for e in est) + 1.0
    level = 0.5 * certified.partition.levels[1]
    sc = certify_sampled(pc.pendulum_system(False), certified, family.bounds, x0s, (0.0, horizon),
                           gamma=family.gamma, norm=family.norm, reach_level=level, rtol=1e-8, atol=1e-10, n_samples=int(horizon * 20) + 1)
    reach = np.array(sc.reach_times)
    totals = np.array([e.total for e in est])
    print(f"\nCorollary 1: max measured/estimate = {np.max(reach / totals):.4g}, "
          f"measured max {reach.max():.4g}, estimates in [{totals.min():.4g}, {totals.max():.4g}]")
    assert np.all(np.isfinite(reach))
    assert np.all(reach <= totals)
    assert sc.n_violations == 0
    # the printed form of eq. (6) is never smaller than the estimate used
    assert all(e.total <= e.paper_total for e in est)


def test_fixed_mode_certificate_and_exact_envelope(family):
    """A fixed mode is certified with its own estimate; the Lyapunov gain dominates the true overshoot."""
    sys_ = pc.pendulum_system(True)
    for m in pc.GAINS:
        res = simulate(sys_, FixedMode(m), pc.X0, (0.0, T), **SIM)
        c = certify(res, family.bounds, FixedMode(m), disturbance=sys_, gamma=family.gamma, norm=family.norm)
        assert c.kind == "mode" and c.ok and c.guaranteed
        # at t = 0, S = 0 and the bound is sqrt(2κ) |e0|
        assert c.bound[0] == pytest.approx(family.bounds[m].gain * c.s0)


def test_certificate_can_fail(family):
    """A bound that is too optimistic is caught: violations, ok = False, negative margin."""
    wrong = {m: ExponentialKL(1.0, 10.0) for m in pc.GAINS}
    sys_ = pc.pendulum_system(False)
    res = simulate(sys_, FixedMode("slow"), pc.X0, (0.0, 5.0), **SIM)
    c = certify(res, wrong, FixedMode("slow"), disturbance=None)
    assert not c.ok and c.violations and c.min_margin < 0


def test_theorem1_certificate_fails_on_an_overshoot(family):
    """An overshoot gain that is too small (1) is caught by the Theorem 1 certificate along a run.

    The run starts at ``|e0| = 30`` in the top interval, whose mode ``fast`` (double pole at -5)
    overshoots from ``e0 = (30, 0)``: ``e(t) = expm(G t) e0`` peaks near 55 (computed here with
    scipy's ``expm``, independently of the engines).  With gain 1 the Theorem 1 bound is
    ``max(2 Δ_M, |e0|) = 30``, so the certificate must fail, with the margin ``30 - max |e|``; the
    family's true bounds certify the same run.
    """
    from scipy.linalg import expm
    from scipy.optimize import minimize_scalar

    sys_ = pc.pendulum_system(False)
    part = Partition((0.01,), ("slow", "fast"), entry=0.5)
    sup = DwellTimeSupervisor(part, 0.01)
    x0 = np.array([0.0, 0.0, -30.0, 0.0])  # e = x - x̂ = (30, 0)
    res = simulate(sys_, sup, x0, (0.0, 5.0), **SIM)
    assert len(res.switches) == 0 or res.switches.t[0] > 0.5  # the peak happens in the mode `fast`
    G = pc.error_matrix(*pc.GAINS["fast"])
    norm_at = lambda t: float(np.linalg.norm(expm(G * t) @ [30.0, 0.0]))  # noqa: E731
    grid = np.linspace(0.0, 0.5, 501)
    k = int(np.argmax([norm_at(t) for t in grid]))
    peak = -minimize_scalar(lambda t: -norm_at(t), bounds=(grid[k - 1], grid[k + 1]), method="bounded",
                            options=dict(xatol=1e-12)).fun
    assert peak > 50.0
    assert res.metrics["peak_y"] == pytest.approx(peak, rel=1e-6)
    tiny = {m: ExponentialKL(1.0, 1.0) for m in pc.GAINS}
    c = certify(res, tiny, sup, disturbance=None)
    assert c.kind == "theorem1"
    assert c.bound[0] == pytest.approx(30.0)
    assert not c.ok and c.violations
    assert c.min_margin == pytest.approx(30.0 - res.s.max(), rel=1e-12)
    assert c.min_margin < -20.0
    good = certify(res, family.bounds, sup, disturbance=None)
    assert good.ok and good.min_margin > 0


def test_certify_bad_input(family):
    sys_ = pc.pendulum_system(True)
    res = simulate(sys_, FixedMode("slow"), pc.X0, (0.0, 1.0), **SIM)
    with pytest.raises(TypeError):
        certify(res, family.bounds, FixedMode("slow"))  # disturbance is a required keyword
    with pytest.raises(ConfigError):
        certify(res, family.bounds, FixedMode("slow"), disturbance=sys_)  # disturbed, no gamma
    with pytest.raises(ConfigError):
        certify(res, {"fast": family.bounds["fast"]}, FixedMode("slow"), disturbance=None)


def test_disturbance_norm_in_certificate(family):
    sys_ = pc.pendulum_system(True)
    res = simulate(sys_, FixedMode("median"), pc.X0, (0.0, T), **SIM)
    c = certify(res, family.bounds, FixedMode("median"), disturbance=sys_, gamma=family.gamma, norm=family.norm)
    exact = 0.0025 * (res.t / 2.0 - np.sin(0.6 * res.t) / 1.2)
    np.testing.assert_allclose(c.S, exact, rtol=1e-7, atol=1e-12)
    gam = family.gamma.coefficient * np.sqrt(exact)
    np.testing.assert_allclose(c.bound, [family.bounds["median"](c.s0, t) for t in res.t] + gam, rtol=1e-7)
    assert math.isfinite(c.min_margin)
