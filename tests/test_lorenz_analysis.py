"""The Lorenz analysis of Section 5.2 (issue 14, items 1-4), each estimate against an independent computation.

Independent means: a closed form derived here, a numpy eigen/SVD computation, a Lyapunov-equation
residual, or a scipy integration of the case's own right-hand side (not the library's engine).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from supervisory.analysis.absorbing import ComparisonBound, bounding_sphere
from supervisory.analysis.assumption2 import active_outputs, check_assumption2_local
from supervisory.analysis.estimates import ExponentialKL
from supervisory.cases import lorenz as lc
from supervisory.core.supervisors import HysteresisSupervisor
from supervisory.errors import ConfigError
from supervisory.analysis import lorenz_estimates as le
from supervisory.analysis import lorenz_study as la

S, R_, B = 10.0, 28.0, 8.0 / 3.0
C = S + R_


def _lorenz(t, u, d=None):
    x, y, z = u
    dd = (0.0, 0.0, 0.0) if d is None else d(t)
    return [S * (y - x) + dd[0], x * (R_ - z) - y + dd[1], x * y - B * z + dd[2]]


def _d41(t):
    return (5.0 * math.sin(0.5 * t), -5.0 * math.cos(0.1 * t), 2.5 * math.sin(t))


@pytest.fixture(scope="module")
def ball():
    return le.absorbing_ball()


@pytest.fixture(scope="module")
def attractor_points():
    sol = solve_ivp(_lorenz, (0.0, 150.0), [1.0, 1.0, 1.0], method="LSODA", t_eval=np.linspace(50, 150, 20001),
                    rtol=1e-10, atol=1e-12)
    return sol.y.T


@pytest.fixture(scope="module")
def est(ball):
    return le.mode_estimates(ball=ball, eps=1.0)


# ----------------------------------------------------------------------------------------------
# 1. absorbing ball and attractor
# ----------------------------------------------------------------------------------------------


def test_comparison_bound_matches_exact_solution():
    cb = ComparisonBound(2.0, 3.0)
    t = np.linspace(0, 4, 9)
    # V' = -aV + b exactly: V = b/a + (V0 - b/a) e^{-at}
    sol = solve_ivp(lambda t, v: [-2.0 * v[0] + 3.0], (0, 4), [10.0], t_eval=t, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(cb.level(10.0, t), sol.y[0], rtol=1e-9)
    te = cb.entry_time(10.0, 2.0)
    assert abs(cb.level(10.0, te) - 2.0) < 1e-12
    assert cb.entry_time(1.0, 2.0) == 0.0
    with pytest.raises(ConfigError):
        cb.entry_time(10.0, 1.0)  # below b/a = 1.5: never guaranteed


def test_lyapunov_derivative_identity_on_case_rhs():
    rhs = lc.lorenz_system(False).modes["no_control"].rhs
    rng = np.random.default_rng(3)
    for _ in range(50):
        m = rng.normal(scale=30.0, size=3)
        f = np.asarray(rhs(0.0, np.concatenate([m, m]), np.zeros(3)))[:3]
        x, y, z = m
        Vdot = 2 * x * f[0] + 2 * y * f[1] + 2 * (z - C) * f[2]
        assert Vdot == pytest.approx(-2.0 * (S * x * x + y * y + B * z * z - B * C * z), rel=1e-10, abs=1e-8)


def test_ball_radius_is_the_max_of_V_on_the_ellipsoid(ball):
    # V' = 0 on the ellipsoid S x² + y² + B (z - C/2)² = B C²/4; maximise V there on a dense grid
    th, ph = np.meshgrid(np.linspace(0, np.pi, 1201), np.linspace(0, 2 * np.pi, 1201))
    r = math.sqrt(B) * C / 2
    x = r / math.sqrt(S) * np.sin(th) * np.cos(ph)
    y = r * np.sin(th) * np.sin(ph)
    z = C / 2 + r / math.sqrt(B) * np.cos(th)
    vmax = float(np.max(x * x + y * y + (z - C) ** 2))
    assert vmax <= ball.radius ** 2 * (1 + 1e-9)
    assert vmax == pytest.approx(ball.radius ** 2, rel=1e-4)
    assert ball.center == (0.0, 0.0, C)


def test_disturbed_comparison_inequality_holds_pointwise():
    bd = le.absorbing_ball(disturbance_sup=le.DISTURBANCE_SUP)
    a, b = bd.comparison.a, bd.comparison.b
    rhs = lc.lorenz_system(True).modes["no_control"].rhs
    rng = np.random.default_rng(5)
    for _ in range(200):
        m = np.array([0, 0, C]) + rng.normal(scale=40.0, size=3)
        d = rng.normal(size=3)
        d *= le.DISTURBANCE_SUP * rng.random() / np.linalg.norm(d)
        f = np.asarray(rhs(0.0, np.concatenate([m, m]), d))[:3]
        V = float(np.sum((m - [0, 0, C]) ** 2))
        Vdot = 2 * float(np.dot(m - [0, 0, C], f))
        assert Vdot <= -a * V + b + 1e-8
    # the bound on |d(t)| of (41)
    t = np.linspace(0, 200, 200001)
    assert max(np.linalg.norm(_d41(tt)) for tt in t[::50]) <= le.DISTURBANCE_SUP


def test_ball_invariant_and_absorbing_along_long_simulations(ball):
    rng = np.random.default_rng(11)
    R2 = ball.radius ** 2
    cb = ball.comparison
    lvl = 1.05 * cb.limit
    for _ in range(6):
        v = rng.normal(size=3)
        x0 = np.array([0, 0, C]) + v / np.linalg.norm(v) * ball.radius * rng.uniform(0.2, 3.0)
        t = np.linspace(0, 25, 5001)
        sol = solve_ivp(_lorenz, (0, 25), x0, method="RK45", t_eval=t, rtol=1e-10, atol=1e-10)
        V = ball.V(sol.y.T)
        inside = np.nonzero(V <= R2)[0]
        assert inside.size, "never entered the absorbing ball"
        assert np.max(V[inside[0]:]) <= R2 * (1 + 1e-7)
        assert np.all(V <= cb.level(V[0], t) * (1 + 1e-9) + 1e-9)
        first = np.nonzero(V <= lvl)[0][0]
        assert t[first] <= cb.entry_time(V[0], lvl) + (t[1] - t[0])
    # the disturbed master from (39) never leaves its ball
    bd = le.absorbing_ball(disturbance_sup=le.DISTURBANCE_SUP)
    sol = solve_ivp(lambda t, u: _lorenz(t, u, _d41), (0, 60), list(lc.MASTER0), method="DOP853",
                    t_eval=np.linspace(0, 60, 6001), rtol=1e-9, atol=1e-10)
    assert np.max(bd.V(sol.y.T)) <= bd.radius ** 2


def test_attractor_sphere_contains_an_independent_trajectory(ball, attractor_points):
    a = le.attractor_sphere(t_long=300.0, ball=ball)
    c = np.asarray(a.sphere.center)
    dist = np.linalg.norm(attractor_points - c, axis=1)
    # another trajectory (LSODA, another start) on the same attractor: within a few per cent of the estimate
    assert np.max(dist) <= a.sphere.radius * 1.05
    assert a.max_ball_ratio < 1.0
    assert a.max_norm == pytest.approx(np.max(np.linalg.norm(attractor_points, axis=1)), rel=0.02)
    assert a.sphere.radius < ball.radius  # the numerical sphere is inside the analytic bound's size


def test_bounding_sphere_contains_points_and_is_near_minimal():
    rng = np.random.default_rng(0)
    v = rng.normal(size=(5000, 3))
    P = 2.0 + 3.0 * v / np.linalg.norm(v, axis=1)[:, None]  # on the sphere of radius 3 about (2, 2, 2)
    bs = bounding_sphere(P)
    assert np.max(np.linalg.norm(P - np.asarray(bs.center), axis=1)) <= bs.radius + 1e-12
    assert 3.0 <= bs.radius <= 3.0 * 1.03


# ----------------------------------------------------------------------------------------------
# 2. estimates of the three modes
# ----------------------------------------------------------------------------------------------


def test_cancellation_rate_closed_form(est):
    # W = [[σ, -3, 0], [-3, 1, 0], [0, 0, β]] for λ = 0.1: eigenvalues (11 ± √117)/2 and β
    assert est["cancellation"].rate == pytest.approx(min((11 - math.sqrt(117)) / 2, B), rel=1e-12)
    assert est["cancellation"].gamma == pytest.approx(1 / est["cancellation"].rate)


@pytest.mark.parametrize("disturbed", [False, True])
def test_cancellation_estimate_along_simulation(est, disturbed):
    sy = lc.lorenz_system(disturbed)
    rhs = sy.modes["cancellation"].rhs
    dist = sy.disturbance_fn()
    x0 = lc.initial_state("ic8")
    t = np.linspace(0, 30, 3001)
    sol = solve_ivp(lambda t, x: rhs(t, x, dist(t)), (0, 30), x0, method="DOP853", t_eval=t, rtol=1e-11, atol=1e-12)
    e = np.linalg.norm(sol.y[:3] - sol.y[3:], axis=0)
    c = est["cancellation"].rate
    dsup = np.maximum.accumulate([np.linalg.norm(dist(tt)) for tt in t]) if disturbed else np.zeros_like(t)
    bound = e[0] * np.exp(-c * t) + dsup / c
    assert np.all(e <= bound * (1 + 1e-7) + 1e-9)
    if not disturbed:  # the rate is not loose by much: the error really decays at ~c at some times
        assert np.max(e / bound) > 0.3


def test_printed_matrices_and_hurwitz_threshold():
    mats = le.lorenz_matrices()
    A = mats["linear"]
    assert A[1, 0] == pytest.approx(lc.PARAMS["rho"] - lc.PARAMS["alpha"])
    # "A is Hurwitz for α > 27": the 2x2 block has trace -11 and determinant 10 - 10(ρ - α)
    for al, hurwitz in ((27.5, True), (26.5, False)):
        Aa = le.lorenz_matrices(dict(alpha=al))["linear"]
        assert (np.max(np.linalg.eigvals(Aa).real) < 0) == hurwitz


@pytest.mark.parametrize("mode", ["linear", "no_control"])
def test_lmi_estimates_have_valid_lyapunov_residual(est, mode):
    e = est[mode]
    A, P, a = np.array(e.matrix), np.array(e.P), e.decay
    w = np.linalg.eigvalsh(P)
    assert w[0] > 0
    L = A.T @ P + P @ A + a * P
    assert np.max(np.linalg.eigvalsh(0.5 * (L + L.T))) <= 1e-6 * np.max(w)
    assert e.gain == pytest.approx(math.sqrt(w[-1] / w[0]), rel=1e-9)
    assert e.rate == pytest.approx(a / 2)
    assert e.gamma == pytest.approx(2 * e.gain / a)
    # the gain is not below the true overshoot of e' = A e (matrix exponential)
    from scipy.linalg import expm

    over = max(np.linalg.norm(expm(A * t), 2) for t in np.linspace(0, 5, 201))
    assert e.gain >= over


def test_D_identity_norm_identity_and_bounds(ball):
    rhs = lc.lorenz_system(False).modes["linear"].rhs
    A = le.lorenz_matrices()["linear"]
    rng = np.random.default_rng(7)
    for _ in range(300):
        v = rng.normal(size=3)
        m = np.array([0, 0, C]) + v / np.linalg.norm(v) * ball.radius * rng.random() ** (1 / 3)
        e = rng.normal(size=3)
        e *= rng.random() / np.linalg.norm(e)  # |e| <= ε = 1
        f = np.asarray(rhs(0.0, np.concatenate([m, m - e]), np.zeros(3)))
        D = (f[:3] - f[3:]) - A @ e
        x, y, z = m
        N = np.array([[0, 0, 0], [-z, 0, -x], [y, x, 0]])
        q = np.array([0, e[0] * e[2], -e[0] * e[1]])
        np.testing.assert_allclose(D, N @ e + q, atol=1e-9)
        assert np.linalg.norm(N, 2) == pytest.approx(np.linalg.norm(m), rel=1e-12)
        ne = np.linalg.norm(e)
        assert np.linalg.norm(D) <= np.linalg.norm(m) * ne + 0.5 * ne ** 2 + 1e-9
        assert np.linalg.norm(m) <= ball.max_norm


def test_printed_D_bound_fails_on_the_attractor(ball, attractor_points):
    # independent counterexample: a master state with large |m| and e along N(m)'s top direction
    rhs = lc.lorenz_system(False).modes["linear"].rhs
    A = le.lorenz_matrices()["linear"]
    m = attractor_points[int(np.argmax(np.linalg.norm(attractor_points, axis=1)))]
    x, y, z = m
    N = np.array([[0, 0, 0], [-z, 0, -x], [y, x, 0]])
    eps = 1.0
    e = eps * np.linalg.svd(N)[2][0]
    f = np.asarray(rhs(0.0, np.concatenate([m, m - e]), np.zeros(3)))
    D = (f[:3] - f[3:]) - A @ e
    assert np.linalg.norm(D) > 4 * eps ** 2 * 5  # more than five times the printed bound
    chk = le.check_paper_D_bound(attractor_points[::50], eps, ball=ball,
                                 attractor_max_norm=float(np.max(np.linalg.norm(attractor_points, axis=1))))
    assert not chk.paper_holds
    assert chk.max_D <= chk.sharp_bound + 1e-9 <= chk.ball_bound + 1e-9


@pytest.mark.parametrize("mode,disturbed", [("linear", False), ("linear", True), ("no_control", False)])
def test_iss_estimates_along_simulation(est, mode, disturbed):
    """|e(t)| <= k|e0|e^{-rt} + g sup|D| with D = e' - M e computed from the simulated states."""
    sy = lc.lorenz_system(disturbed)
    rhs = sy.modes[mode].rhs
    dist = sy.disturbance_fn()
    M = np.array(est[mode].matrix)
    sol0 = solve_ivp(_lorenz, (0, 20), [0.1, 0, 0], rtol=1e-10, atol=1e-12)  # master on the attractor
    m0 = sol0.y[:, -1]
    x0 = np.concatenate([m0, m0 - np.array([0.3, -0.2, 0.1])])
    t = np.linspace(0, 10, 4001)
    sol = solve_ivp(lambda t, x: rhs(t, x, dist(t)), (0, 10), x0, method="DOP853", t_eval=t, rtol=1e-11,
                    atol=1e-12)
    X = sol.y.T
    E = X[:, :3] - X[:, 3:]
    F = np.array([rhs(tt, xx, dist(tt)) for tt, xx in zip(t, X)])
    D = (F[:, :3] - F[:, 3:]) - E @ M.T
    supD = np.maximum.accumulate(np.linalg.norm(D, axis=1))
    e = np.linalg.norm(E, axis=1)
    k, r, g = est[mode].gain, est[mode].rate, est[mode].gamma
    bound = k * e[0] * np.exp(-r * t) + g * supD
    assert np.all(e <= bound + 1e-8)


# ----------------------------------------------------------------------------------------------
# 3. Assumption 2 under the remark after Theorem 2
# ----------------------------------------------------------------------------------------------


def test_active_outputs_of_the_hysteresis_supervisor():
    part = lc.lorenz_partition(0.99)
    assert active_outputs(part, 0) == (0.0, 0.1)
    assert active_outputs(part, 1) == (pytest.approx(0.099), 1.0)
    assert active_outputs(part, 3)[1] == math.inf


def test_assumption2_paper_partition_verdicts(est):
    part = lc.lorenz_partition(0.99)
    rep = la.lorenz_assumption2(part, est)
    # independent: k of the printed A' and A from the Lyapunov matrix, the conditions by hand
    k = {m: math.sqrt(np.linalg.cond(np.array(est[m].P))) for m in est}
    lv = part.levels
    expect_fail = {}
    for q in range(part.M):
        mode = part.modes[q]
        expect_fail[q] = part.entry[q] > lv[q + 1] / k[mode] * (1 + 1e-12)
    assert expect_fail == {0: True, 1: True, 2: False}
    for v in rep.verdicts:
        if v.q < part.M:
            assert (not v.ok) == expect_fail[v.q]
    assert not rep.holds
    fails = {f["q"]: f for f in la._failures(rep)}
    assert fails[1]["excess"] == pytest.approx(0.99 - 1.0 / k["linear"], rel=1e-6)
    # overshoot conditions hold: β_lin(Δ_2, 0) = k ≤ Δ_3, β_nc(Δ_1, 0) ≤ Δ_2
    assert k["linear"] * 1.0 <= 5.0 and k["no_control"] * 0.1 <= 1.0
    near = la.nearest_partition(part, est)
    assert near.levels == part.levels
    np.testing.assert_allclose(near.entry[:2], [0.1 / k["no_control"], 1.0 / k["linear"]], rtol=1e-6)
    assert la.lorenz_assumption2(near, est).holds


def test_local_domain_condition_can_fail(est):
    part = la.nearest_partition(lc.lorenz_partition(0.99), est)
    b = {m: e.kl for m, e in est.items()}
    ok = check_assumption2_local(part, b, {"cancellation": math.inf, "linear": 1.0, "no_control": math.inf})
    assert ok.holds
    bad = check_assumption2_local(part, b, {"cancellation": math.inf, "linear": 0.5, "no_control": math.inf})
    assert not bad.holds and any("holds only for |y| <= 0.5" in r for r in bad.reasons)
    bad2 = check_assumption2_local(part, b, {"cancellation": 100.0, "linear": 1.0, "no_control": math.inf})
    assert bad2.holds  # cancellation (θ_2) is active only up to Δ_3 = 5
    bad3 = check_assumption2_local(part, b, {"cancellation": math.inf, "linear": 1.0, "no_control": 50.0})
    assert not bad3.holds  # no control is θ_3: the top interval is unbounded


# ----------------------------------------------------------------------------------------------
# 4. Theorem 2 along 1,000 runs
# ----------------------------------------------------------------------------------------------


def test_theorem2_certificate_1000_runs(est):
    part = la.nearest_partition(lc.lorenz_partition(0.99), est)
    res = la.theorem2_certificates(part, est, n_runs=1000, t_final=20.0, seed=0)
    R = math.sqrt(B * B * C * C / (4 * (B - 1)))
    for label in ("none", "eq41"):
        r = res[label]
        assert r["statuses"] == {"completed": 1000}
        assert r["eq29"]["n_runs"] == 1000
        assert r["eq29"]["n_violations"] == 0 and r["eq29"]["guaranteed"]
        assert r["a_priori"]["n_violations"] == 0
        assert r["peak_max"] <= 2 * R + 5.0 + (2 * (r["ball_radius"] - R) if label == "eq41" else 0.0)
    # the check can fail: (29) with only d as input is violated without disturbance (chaotic no-control error)
    assert res["none"]["eq29_d_only"]["n_violations"] > 0


def test_lorenz_analysis_is_json_friendly():
    a = la.lorenz_analysis(n_runs=40, t_final=10.0, attractor_time=40.0, ball_runs=3)
    d = json.loads(json.dumps(a.to_dict()))
    assert set(d["estimates"]) == {"cancellation", "linear", "no_control"}
    assert d["assumption2_paper"]["holds"] is False and d["assumption2_nearest"]["holds"] is True
    assert d["certificates"]["nearest"]["none"]["eq29"]["n_violations"] == 0
    assert d["ball_check"]["max_V_over_R2_after_entry"] <= 1 + 1e-7
    with pytest.raises(Exception):
        a.eps = 2.0  # frozen
    assert isinstance(a.estimates["linear"].kl, ExponentialKL)


def test_no_common_quadratic_lyapunov_function_over_the_attractor_box():
    """Why (37) needs D: LMI (31) for the frozen Jacobians A + N(m) at the attractor box's vertices is infeasible."""
    import itertools

    from supervisory.analysis.observers import solve_lmi9

    A = le.lorenz_matrices()["linear"]

    def J(m):
        x, y, z = m
        return A + np.array([[0, 0, 0], [-z, 0, -x], [y, x, 0]])

    box = ((-20.0, 20.0), (-27.0, 27.0), (0.0, 48.0))
    assert not solve_lmi9([J(m) for m in itertools.product(*box)], 1e-3).feasible
    small = ((-5.0, 5.0), (-5.0, 5.0), (20.0, 30.0))  # the same LMI is feasible near the fixed points' height
    assert solve_lmi9([J(m) for m in itertools.product(*small)], 1e-3).feasible


def test_d_only_violation_is_real_on_the_scipy_engine(est):
    """The worst violation of (29)-on-d found by the batch (numba) is reproduced pointwise by the scipy engine."""
    from supervisory.analysis.certificates import certify
    from supervisory.simulation import simulate

    part = la.nearest_partition(lc.lorenz_partition(0.99), est)
    res = la.theorem2_certificates(part, est, n_runs=1000, t_final=20.0, seed=0)
    worst = res["none"]["eq29_d_only"]["worst_run"]
    x0 = le.sample_initial_states(1000, le.absorbing_ball(), seed=0)[worst]
    sup = HysteresisSupervisor(part)
    r = simulate(lc.lorenz_system(False), sup, x0, (0.0, 20.0), engine="scipy", rtol=1e-10, atol=1e-12,
                 n_samples=8001)
    c = certify(r, {m: e.kl for m, e in est.items()}, sup, disturbance=None)
    assert not c.ok and c.min_margin < -10.0  # the chaotic no-control error really exceeds β̄(|e0|, 0)
    assert float(np.max(r.s)) <= res["none"]["a_priori"]["bound"]


def test_lyapunov_variant_of_the_iss_estimate():
    from supervisory.analysis.lti import lti_iss_estimate

    A = le.lorenz_matrices()["no_control"]
    ly = lti_iss_estimate(A, method="lyapunov")
    lmi = lti_iss_estimate(A, method="lmi")
    # shifted Lyapunov equation: AᵀP + PA + aP = -I exactly
    L = A.T @ ly.P + ly.P @ A + ly.decay * ly.P
    np.testing.assert_allclose(L, -np.eye(3), atol=1e-9)
    assert ly.residual == pytest.approx(-1.0, abs=1e-9)
    assert lmi.condition <= ly.condition * (1 + 1e-6)  # the LMI minimises κ(P) at the same decay
    with pytest.raises(ConfigError):
        lti_iss_estimate(A, decay=2.5)  # beyond 2σ_min = 2
