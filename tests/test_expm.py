"""Method "expm": a linear family stepped by the exact propagators of its modes (docs/engines.md, "Linear modes, exactly").

The references are outside the code under test: switch times from ``scipy.linalg.expm`` and ``brentq``
(the oracle of tests/test_models_linear.py), the integrals from ``scipy.integrate.quad`` of the closed form,
and DOP853 at tight tolerances.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.linalg import expm
from test_models_linear import GAINS, LEVELS, THETA, X0, A, B, C, _hysteresis_oracle

import supervisory as sv
from supervisory.engine import expm as expm_mod
from supervisory.models import linear_family
from supervisory.models.linear import DynamicController, OutputFeedback, StateFeedback

T = 12.0  # (the family of tests/test_models_linear.py: its A, B, C, gains, levels and x0)
EXPM = dict(engine="numba", method="expm")


@pytest.fixture(scope="module")
def family():
    return linear_family((A, B, C), {k: StateFeedback(K) for k, K in GAINS.items()}, output=np.eye(2))


def _sup(dwell=None):
    part = sv.Partition(LEVELS, THETA, entry=0.8)
    return sv.HysteresisSupervisor(part) if dwell is None else sv.DwellTimeSupervisor(part, dwell)


def _segments(res, mats, x0):
    """``(t_a, t_b, M, x_a)`` of every interval between switches, from the closed form."""
    ts = [res.t[0], *res.switches.t, res.metrics["t_final"]]
    names = [res.switches.from_mode[0] if len(res.switches) else THETA[0], *res.switches.to_mode]
    out, x = [], np.array(x0, float)
    for a, b, nm in zip(ts[:-1], ts[1:], names):
        out.append((a, b, mats[nm], x))
        x = expm(mats[nm] * (b - a)) @ x
    return out


def test_switch_times_state_and_integrals_are_the_closed_form(family):
    mats = {k: A - B @ K for k, K in GAINS.items()}
    oracle = _hysteresis_oracle(mats, LEVELS, THETA, 0.8, X0, T)
    r = sv.simulate(family, _sup(), X0, (0.0, T), n_samples=241, **EXPM)
    assert r.ok and len(oracle) >= 2 and r.info["method"] == "expm"
    np.testing.assert_allclose(r.switches.t, oracle, rtol=0, atol=1e-11)
    assert sv.check_switch_log(r, _sup()).ok
    # the samples and the integrals of |y|^2 and |u|^2 on the closed form, segment by segment
    segs = _segments(r, mats, X0)
    for t, x in zip(r.t, r.x):
        a, b, M, xa = next(sg for sg in segs if sg[0] <= t <= sg[1])
        np.testing.assert_allclose(x, expm(M * (t - a)) @ xa, rtol=1e-11, atol=1e-12)
    J_y = sum(quad(lambda s, M=M, xa=xa, a=a: float(np.sum((expm(M * (s - a)) @ xa) ** 2)), a, b,
                   epsabs=1e-14, epsrel=1e-13)[0] for a, b, M, xa in segs)
    gain = {nm: GAINS[nm] for nm in GAINS}
    inv = {id(mats[k]): k for k in mats}
    J_u = sum(quad(lambda s, M=M, xa=xa, a=a: float(np.sum((gain[inv[id(M)]] @ expm(M * (s - a)) @ xa) ** 2)),
                   a, b, epsabs=1e-14, epsrel=1e-13)[0] for a, b, M, xa in segs)
    t_tail = 0.9 * T  # the J_a window: the last tail_fraction = 0.1 of the horizon
    J_a = sum(quad(lambda s, M=M, xa=xa, a=a: float(np.sum((expm(M * (s - a)) @ xa) ** 2)), max(a, t_tail), b,
                   epsabs=1e-18, epsrel=1e-13)[0] for a, b, M, xa in segs if b > t_tail)
    assert r.metrics["J_e"] == pytest.approx(J_y / T, rel=1e-11)
    assert r.metrics["J_u"] == pytest.approx(J_u / T, rel=1e-11)
    assert r.metrics["J_a"] == pytest.approx(J_a / (T - t_tail), rel=1e-10)


def test_agrees_with_dop853_on_every_output(family):
    for sup in (_sup(), _sup(dwell=0.7)):
        re_ = sv.simulate(family, sup, X0, (0.0, T), n_samples=101, settle_level=0.05, **EXPM)
        rd = sv.simulate(family, sup, X0, (0.0, T), n_samples=101, settle_level=0.05, engine="numba",
                         rtol=1e-12, atol=1e-15)
        assert re_.ok and rd.ok and len(re_.switches) == len(rd.switches) >= 2
        np.testing.assert_allclose(re_.switches.t, rd.switches.t, rtol=0, atol=1e-9)
        assert list(re_.switches.to_mode) == list(rd.switches.to_mode)
        np.testing.assert_allclose(re_.x, rd.x, rtol=0, atol=1e-9)
        for k in ("J_e", "J_u", "J_a", "peak_y", "peak_u", "min_gap", "settle_time"):
            if k in rd.metrics:
                assert re_.metrics[k] == pytest.approx(rd.metrics[k], rel=1e-8, abs=1e-12), k


def test_affine_modes_dynamic_controller_and_reference():
    # a PI controller on the error to a reference (c != 0 in the closed loop) and a static gain
    PI = DynamicController((np.zeros((1, 1)), np.ones((1, 1)), np.array([[0.8]]), np.array([[2.0]])), reference=[1.0])
    fam = linear_family((A, B, C), {"pi": PI, "of": OutputFeedback([[1.5]])}, output_offset=[1.0])
    sup = sv.HysteresisSupervisor(sv.Partition((0.3,), ("pi", "of"), entry=0.8))
    x0 = np.array([-2.0, 0.0, 0.0])
    re_ = sv.simulate(fam, sup, x0, (0.0, 30.0), n_samples=61, **EXPM)
    rd = sv.simulate(fam, sup, x0, (0.0, 30.0), n_samples=61, engine="numba", rtol=1e-12, atol=1e-15)
    assert re_.ok and len(re_.switches) == len(rd.switches) >= 1
    np.testing.assert_allclose(re_.switches.t, rd.switches.t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(re_.x, rd.x, rtol=0, atol=1e-9)
    for k in ("J_e", "J_u", "peak_u"):
        assert re_.metrics[k] == pytest.approx(rd.metrics[k], rel=1e-8), k


def test_batch_is_the_single_runs_bit_for_bit(family):
    rng = np.random.default_rng(3)
    X = rng.uniform(-4.0, 4.0, (12, 2))
    b = sv.simulate_batch(family, _sup(), X, (0.0, T), method="expm", workers=2)
    for i in range(X.shape[0]):
        r = sv.simulate(family, _sup(), X[i], (0.0, T), keep_log=False, **EXPM)
        for k in b.metrics:
            assert b.metrics[k][i] == r.metrics[k], k


def test_a_full_log_resumes_where_it_stopped(family):
    from supervisory.engine.numba import driver
    from supervisory.engine.problem import prepare

    P = prepare(family, _sup(), X0, (0.0, 60.0), {"n_samples": 3}, engine="numba", method="expm")
    a, fn = driver.prepare_arrays(P), driver.compile_system(P)
    te = np.array(P.options.t_eval, float)
    outs = [driver.run_core(P, a, fn, np.array(X0), te, np.empty((3, 2)), np.empty(3), log_cap=cap)
            for cap in (4, 4096)]
    nsw = int(outs[1][1][4])
    assert nsw >= 2 and int(outs[0][1][4]) == nsw
    np.testing.assert_array_equal(outs[0][2][0][:nsw], outs[1][2][0][:nsw])
    np.testing.assert_array_equal(outs[0][0][:12], outs[1][0][:12])


def test_max_step_and_event_points_are_honoured(family):
    r = sv.simulate(family, _sup(), X0, (0.0, T), max_step=0.01, **EXPM)
    assert r.n_steps >= T / 0.01
    for k in (1, 9):
        rk = sv.simulate(family, _sup(), X0, (0.0, T), event_points=k, **EXPM)
        np.testing.assert_allclose(rk.switches.t, r.switches.t, rtol=0, atol=1e-11)


def test_blow_up_is_located():
    fam = linear_family((np.array([[1.0]]), np.zeros((1, 0)), np.eye(1)), {"grow": None})
    sup = sv.HysteresisSupervisor(sv.Partition((1e300,), ("grow", "grow"), entry=0.5))
    r = sv.simulate(fam, sup, [1.0], (0.0, 100.0), blow_up=1e6, **EXPM)
    assert r.status is sv.Status.BLOW_UP
    # the first point of the base step (h ||M||_1 = 2, event_points = 4) beyond the level
    assert math.log(1e6) < r.info["t_fail"] <= math.log(1e6) + 0.5


def test_taylor_dense_output_is_the_exponential():
    from supervisory.engine.numba.taylor import NT, _taylor
    from supervisory.engine.numba.kernel import dense_eval

    rng = np.random.default_rng(0)
    n = 6
    M = rng.standard_normal((n + 1, n + 1))
    M[n] = 0.0
    h = 2.0 / np.linalg.norm(M, 1)
    x = np.append(rng.standard_normal(n), 1.0)
    y0 = np.concatenate([x[:n], np.zeros(3)])
    terms = {}
    for upto in (1.0, 0.5, 0.25):  # (a dense output read up to θ = upto only: fewer terms, as exact there)
        F = np.zeros((NT, n + 3))
        K = _taylor(np.ascontiguousarray(M.T), 0, n + 1, n, h, h * np.linalg.norm(M, 1), x, F, np.zeros(n + 1),
                    np.zeros(n + 1), np.ones(n + 1), 0, upto)
        assert 2 <= K < NT
        terms[upto] = K
        for th in (0.0, 0.3 * upto, 0.77 * upto, upto):
            out = np.zeros(n)
            dense_eval(0, 0.0, h, y0, F, K, th * h, out, n)
            np.testing.assert_allclose(out, (expm(M * th * h) @ x)[:n], rtol=0, atol=1e-14 * np.abs(x).sum())
    assert terms[0.25] < terms[0.5] < terms[1.0]


def test_van_loan_integral_is_the_quadrature():
    rng = np.random.default_rng(1)
    M = rng.standard_normal((4, 4))
    Cm = rng.standard_normal((2, 4))
    W = expm_mod._van_loan(M, Cm.T @ Cm, 0.7)
    x = rng.standard_normal(4)
    ref = quad(lambda s: float(np.sum((Cm @ expm(M * s) @ x) ** 2)), 0.0, 0.7, epsabs=1e-15, epsrel=1e-14)[0]
    assert x @ W @ x == pytest.approx(ref, rel=1e-12)


@pytest.mark.parametrize("case", ["nonlinear", "disturbance", "sampled", "scipy", "forged", "mutated"])
def test_what_expm_cannot_run_is_a_config_error(family, case):
    from supervisory.cases import lorenz as L

    kw = dict(EXPM)
    sysm, sup, x0 = family, _sup(), X0
    if case == "nonlinear":
        sysm, sup, x0 = L.lorenz_system(False), L.lorenz_supervisors(0.99)["supervisory"], L.initial_state("ic7")
    elif case == "disturbance":
        sysm = linear_family((A, B, C, [[0.0], [1.0]]), {k: StateFeedback(K) for k, K in GAINS.items()},
                             output=np.eye(2), disturbance=["0.1*sin(t)"])
    elif case == "sampled":
        sup = sv.SampledSupervisor(_sup(), period=0.1)
    elif case == "scipy":
        kw["engine"] = "scipy"
    elif case == "forged":
        model = dict(family.params["model"])
        model["closed_loop"] = {k: {**v, "A": v["A"] * 1.01} for k, v in model["closed_loop"].items()}
        sysm = sv.SwitchedSystem(dict(family.modes), family.output, 2, params={"model": model})
    elif case == "mutated":  # a mode replaced after a first run: the check and the matrices are not reused
        sysm = linear_family((A, B, C), {k: StateFeedback(K) for k, K in GAINS.items()}, output=np.eye(2))
        sv.simulate(sysm, sup, X0, (0.0, 1.0), **kw)
        other = linear_family((A, B, C), {"fast": StateFeedback([[9.0, 9.0]])}, output=np.eye(2))
        sysm.modes["fast"] = other.modes["fast"]
    with pytest.raises(sv.ConfigError) as ei:
        sv.simulate(sysm, sup, x0, (0.0, 1.0), **kw)
    assert ei.value.field == "method"


def test_a_mode_replaced_with_its_metadata_is_simulated_anew():
    # (found by an adversarial run) the arrays of a first run are not reused for the changed family
    Ap = np.array([[0.0, 1.0], [-2.0, -0.3]])
    sup = sv.HysteresisSupervisor(sv.Partition((0.3,), ("a", "b"), entry=0.8))

    def make(Ka):
        return linear_family((Ap, B, C), {"a": np.array([Ka]), "b": np.array([[4.0, 2.0]])})

    fam, other = make([1.0, 1.0]), make([0.2, 3.0])
    sv.simulate(fam, sup, [1.0, 0.0], (0.0, 5.0), **EXPM)
    fam.modes["a"] = other.modes["a"]
    fam.params["model"]["closed_loop"]["a"] = other.params["model"]["closed_loop"]["a"]
    r = sv.simulate(fam, sup, [1.0, 0.0], (0.0, 5.0), **EXPM)
    fresh = sv.simulate(make([0.2, 3.0]), sup, [1.0, 0.0], (0.0, 5.0), **EXPM)
    np.testing.assert_array_equal(r.x, fresh.x)
    np.testing.assert_array_equal(r.switches.t, fresh.switches.t)
    # the metadata cannot change in place
    with pytest.raises(ValueError):
        fam.params["model"]["closed_loop"]["b"]["A"][0, 0] = 1.0


def test_integrals_that_overflow_end_the_run_non_finite():
    # (found by an adversarial run) |y|^2 beyond the float range: not a completed run with NaN integrals
    fam = linear_family((np.array([[-0.2, 2.0], [-2.0, -0.2]]), np.zeros((2, 0)), np.eye(2)), {"m": None})
    sup = sv.HysteresisSupervisor(sv.Partition((1e300,), ("m", "m"), entry=0.5))
    r = sv.simulate(fam, sup, [1e160, 0.0], (0.0, 30.0), blow_up=1e305, **EXPM)
    assert r.status is sv.Status.NON_FINITE and "overflow" in r.message
    assert all(math.isfinite(r.metrics[k]) for k in ("J_e", "J_u", "J_a"))


@pytest.mark.parametrize("case", ["set-point 1e6", "coupling 1e6"])
def test_large_affine_terms_and_non_normal_couplings_keep_the_steps_of_the_dynamics(case):
    # (found by an adversarial run) ||M||_1 counted the affine column and the coupling: a million times the steps
    if case == "set-point 1e6":
        r_ref = 1e6
        PI = DynamicController((np.zeros((1, 1)), np.ones((1, 1)), np.array([[0.5]]), np.array([[1.0]])),
                               reference=[r_ref])
        fam = linear_family((np.array([[-1.0]]), np.array([[1.0]]), np.array([[1.0]])), {"a": PI, "b": PI},
                            output_offset=[r_ref])
        sup = sv.HysteresisSupervisor(sv.Partition((0.5 * r_ref,), ("a", "b"), entry=0.8))
        x0, T1 = np.zeros(fam.n_state), 50.0
    else:
        M1 = np.array([[-1.0, 1e6], [0.0, -1.0]])
        fam = linear_family((M1, np.zeros((2, 0)), np.eye(2)), {"a": None, "b": None})
        sup = sv.HysteresisSupervisor(sv.Partition((1e12,), ("a", "b"), entry=0.8))
        x0, T1 = np.array([0.0, 1.0]), 10.0
    re_ = sv.simulate(fam, sup, x0, (0.0, T1), n_samples=11, **EXPM)
    rd = sv.simulate(fam, sup, x0, (0.0, T1), n_samples=11, engine="numba", rtol=1e-12, atol=1e-15)
    assert re_.ok and re_.n_steps < 500
    np.testing.assert_allclose(re_.x, rd.x, rtol=1e-9, atol=1e-9 * np.abs(rd.x).max())
    assert re_.metrics["J_e"] == pytest.approx(rd.metrics["J_e"], rel=1e-9)


def _affine_oracle(fam, levels, theta, ratio, x0, T, dt):
    """Hysteresis switch times (eq. 7) of a linear family with an affine closed loop: x̃ = [X, 1] stepped by
    e^{M̃ dt} on a grid, each crossing refined by brentq on e^{M̃ (t - t_j)} x̃ (independent of the engine)."""
    from scipy.optimize import brentq

    model = fam.params["model"]
    cl, Cs, off = model["closed_loop"], model["output"], model["output_offset"]
    n = fam.n_state
    D = (0.0, *levels, math.inf)
    chi = [ratio * v for v in levels]

    def aug(name):
        Mt = np.zeros((n + 1, n + 1))
        Mt[:n, :n], Mt[:n, n] = cl[name]["A"], cl[name]["c"]
        return Mt

    def s_of(xt):
        return float(np.linalg.norm(Cs @ xt[:n] - off))

    xt = np.append(np.asarray(x0, float), 1.0)
    q = int(np.searchsorted(levels, s_of(xt), side="right"))
    t, out = 0.0, []
    while t < T:
        Mt = aug(theta[q])
        Ph = expm(Mt * dt)
        up, down = D[q + 1], (chi[q - 1] if q > 0 else -1.0)
        xk, tk, hit = xt.copy(), t, None
        while tk < T:
            xn, tn = Ph @ xk, tk + dt
            sn = s_of(xn)
            if sn > up or sn < down:
                lev, nq = (up, q + 1) if sn > up else (down, q - 1)
                g = (lambda tt, lev=lev, x_=xt, t_=t, M_=Mt: s_of(expm(M_ * (tt - t_)) @ x_) - lev)
                hit = (brentq(g, tk, tn, xtol=1e-14, rtol=1e-15), nq)
                break
            xk, tk = xn, tn
        if hit is None:
            return np.array(out)
        xt = expm(Mt * (hit[0] - t)) @ xt
        t, q = hit
        out.append(t)
    return np.array(out)


def test_a_dip_of_an_error_through_zero_between_two_points_is_found():
    # (found by an adversarial run) |e| has a V-shaped dip where e passes through 0: a guard crossed and
    # crossed back within a few ms, between two points of a step, which no parabola through them shows
    import control as ct

    Ap = np.array([[0.0, 1.0], [-2.0, -0.3]])
    pi1, pi2 = ct.ss(ct.tf([2.0, 1.0], [1.0, 0.0])), ct.ss(ct.tf([8.0, 6.0], [1.0, 0.0]))
    fam = linear_family((Ap, B, C), {"slow": DynamicController(pi1, reference=[1.0]),
                                     "fast": DynamicController(pi2, reference=[1.0])}, output_offset=[1.0])
    sup = sv.HysteresisSupervisor(sv.Partition((0.2, 0.6), ("slow", "fast", "fast"), entry=0.8))
    x0 = np.zeros(fam.n_state)
    ref = _affine_oracle(fam, (0.2, 0.6), ("slow", "fast", "fast"), 0.8, x0, 40.0, 2.5e-4)
    r = sv.simulate(fam, sup, x0, (0.0, 40.0), **EXPM)
    assert len(ref) > 150 and len(r.switches) == len(ref)
    np.testing.assert_allclose(r.switches.t, ref, rtol=0, atol=1e-9)


def test_a_shallow_minimum_of_an_oscillating_output_between_points_is_found():
    # (found by an adversarial run) s = |diag(1, 0.5) x| oscillates at twice the mode's frequency: its points
    # are at most 1 / (2 max |Im λ|) apart; s dips below the entry level for ~5 ms at t = 1.518
    from scipy.optimize import minimize_scalar

    Cm = np.array([[1.0, 0.0], [0.0, 0.5]])
    Mdec = np.array([[-0.02, 50.0], [-50.0, -0.02]])
    fam = linear_family((np.zeros((2, 2)), np.eye(2), Cm), {"dec": StateFeedback(-Mdec),
                                                            "fast": StateFeedback(5.0 * np.eye(2))})
    chi0 = 0.4851453729735989
    sup = sv.HysteresisSupervisor(sv.Partition((chi0 / 0.8,), ("fast", "dec"), entry=0.8))
    x0 = np.array([0.49816856625092915, -0.867080203671779])
    m = minimize_scalar(lambda t: np.linalg.norm(Cm @ expm(Mdec * t) @ x0), bounds=(1.50, 1.535), method="bounded",
                        options=dict(xatol=1e-12))
    assert m.fun < chi0  # the dip is there
    r = sv.simulate(fam, sup, x0, (0.0, 3.0), max_switches=1, **EXPM)
    assert r.switches.t[0] == pytest.approx(1.51816108, abs=1e-7)


def test_a_hand_made_mode_is_refused_even_with_the_familys_metadata(family):
    # (found by an adversarial run) a forcing t sin t is 0 at the probe's t = 0: only generated modes are taken
    rhs = family.modes["fast"].rhs
    mode = sv.Mode(lambda t, x, d: np.asarray(rhs(t, x, d)) + t * np.sin(t), family.modes["fast"].control)
    sysm = sv.SwitchedSystem({**family.modes, "fast": mode}, family.output, 2, params=dict(family.params))
    with pytest.raises(sv.ConfigError, match="not a function linear_family generated"):
        sv.simulate(sysm, _sup(), X0, (0.0, 1.0), **EXPM)


def _two_state_family(M):
    """A homogeneous linear family of one mode ``x' = M x`` (no input), output ``y = x_1``."""
    Ab = np.asarray(M, float)
    return linear_family((Ab, np.zeros((2, 1)), np.array([[1.0, 0.0]])), {"only": StateFeedback(np.zeros((1, 2)))})


def test_lyapunov_bounds_hold_along_every_solution_and_refuse_unstable_modes():
    rng = np.random.default_rng(3)
    for _ in range(20):
        M = rng.standard_normal((4, 4)) * 2.0
        M -= (np.max(np.linalg.eigvals(M).real) + rng.uniform(0.05, 1.0)) * np.eye(4)  # stable, often non-normal
        C_, U_ = rng.standard_normal((2, 4)), rng.standard_normal((1, 4))
        got = expm_mod.lyapunov_bounds(M, C_, U_)
        assert got is not None
        P, gy, gu, gx = got
        for _ in range(5):
            x0 = rng.standard_normal(4)
            rv = math.sqrt(x0 @ P @ x0)
            xs = np.array([expm(M * t) @ x0 for t in np.linspace(0.0, 20.0, 801)])
            assert np.max(np.linalg.norm(xs @ C_.T, axis=1)) <= gy * rv
            assert np.max(np.abs(xs @ U_.T)) <= gu * rv
            assert np.max(np.abs(xs)) <= gx * rv
    assert expm_mod.lyapunov_bounds(np.array([[0.1, 1.0], [0.0, -1.0]]), np.eye(2), None) is None
    assert expm_mod.lyapunov_bounds(np.array([[0.0, 1.0], [-1.0, 0.0]]), np.eye(2), None) is None  # (not asymptotic)


def _fast_and_slow():
    """A fast (-5 ± 2i) and a slow (-0.05 ± i) oscillation, the output their sum."""
    M = np.zeros((4, 4))
    M[:2, :2] = [[-5.0, 2.0], [-2.0, -5.0]]
    M[2:, 2:] = [[-0.05, 1.0], [-1.0, -0.05]]
    return M


@pytest.mark.parametrize("which", ["slow", "fast and slow"])
def test_a_long_run_of_a_stable_mode_coasts_and_keeps_the_closed_form(which):
    # one stable mode, no guard: after the first steps it coasts (levels far above the detection levels); the
    # integral over a long coast step with a fast component is exact too (Van Loan's own block exponential at
    # such a step loses every digit: the quadratic forms are doubled from the base step's)
    if which == "slow":
        M = np.array([[-0.3, 2.0], [-2.0, -0.3]])
        fam = _two_state_family(M)
        x0 = np.array([1.0, -0.5])
    else:
        M = _fast_and_slow()
        fam = linear_family((M, np.zeros((4, 1)), np.array([[1.0, 0.0, 1.0, 0.0]])),
                            {"only": StateFeedback(np.zeros((1, 4)))})
        x0 = np.array([1.0, -0.5, 0.3, 0.2])
    T_ = 200.0
    r = sv.simulate(fam, sv.FixedMode("only"), x0, (0.0, T_), n_samples=5, **EXPM)
    fine = sv.simulate(fam, sv.FixedMode("only"), x0, (0.0, T_), n_samples=5, max_step=0.5, **EXPM)
    assert r.ok and r.n_steps < fine.n_steps / 4
    for t, x in zip(r.t, r.x):  # (norm-wise: a component can be far below the state's norm)
        ref = expm(M * t) @ x0
        assert np.linalg.norm(x - ref) <= 1e-11 * np.linalg.norm(ref)
    c = fam.params["model"]["output"][0]
    J = sum(quad(lambda s: float((c @ expm(M * s) @ x0) ** 2), a, b, limit=400, epsabs=1e-300, epsrel=1e-13)[0]
            for a, b in ((0.0, 1.0), (1.0, 10.0), (10.0, T_)))
    assert r.metrics["J_e"] == pytest.approx(J / T_, rel=1e-11)
    assert r.metrics["J_e"] == pytest.approx(fine.metrics["J_e"], rel=1e-12)


def test_a_coast_is_allowed_only_where_nothing_can_happen_afterwards():
    # the kernel's predicate (its Python version) against the closed form: wherever it allows a coast, |y| stays
    # below the upper guard and its peak, and |u| below its peak, from there on; and it does allow some
    from supervisory.engine.numba import expm_loop
    from supervisory.engine.numba.expm_loop import INFO, _coasts

    # (the kernel's copies of the layout and of the margin are the module's)
    assert (expm_loop.INFO, expm_loop.BOUND_MARGIN) == (expm_mod.INFO, expm_mod.BOUND_MARGIN)

    rng = np.random.default_rng(11)
    allowed = refused = 0
    for _ in range(30):
        M = rng.standard_normal((3, 3)) * 1.5
        M -= (np.max(np.linalg.eigvals(M).real) + rng.uniform(0.1, 1.0)) * np.eye(3)
        C_, U_ = rng.standard_normal((1, 3)), rng.standard_normal((1, 3))
        P, gy, gu, gx = expm_mod.lyapunov_bounds(M, C_, U_)
        A_ = np.zeros((4, 4))
        A_[:3, :3] = P
        B_ = np.zeros(3 + INFO)
        B_[3 + 5:3 + 8] = gy, gu, gx
        for _ in range(10):
            x = rng.standard_normal(3)
            hi, peak_y, peak_u = (float(v) for v in rng.uniform(0.2, 3.0, 3))
            xs = np.array([expm(M * t) @ x for t in np.linspace(0.0, 15.0, 1501)])
            ok = _coasts.py_func(A_, 0, 3, x, B_, 3, True, -math.inf, hi, peak_y, peak_u, 1e12, 0, False)
            if ok:
                allowed += 1
                ys = np.abs(xs @ C_[0])
                assert ys.max() < min(hi, peak_y) and np.abs(xs @ U_[0]).max() <= peak_u
            else:
                refused += 1
            # never with a lower guard, a turn to check, a settling level or without bounds
            assert not _coasts.py_func(A_, 0, 3, x, B_, 3, True, 0.01, hi, peak_y, peak_u, 1e12, 0, False)
            assert not _coasts.py_func(A_, 0, 3, x, B_, 3, True, -math.inf, hi, peak_y, peak_u, 1e12, 1, False)
            assert not _coasts.py_func(A_, 0, 3, x, B_, 3, True, -math.inf, hi, peak_y, peak_u, 1e12, 0, True)
            B_none = B_.copy()
            B_none[3 + 5] = -1.0
            assert not _coasts.py_func(A_, 0, 3, x, B_none, 3, True, -math.inf, hi, peak_y, peak_u, 1e12, 0, False)
    assert allowed > 10 and refused > 10


def test_a_transient_growth_above_the_upper_guard_is_never_coasted_over():
    # a stable, strongly non-normal mode: y = x_1 starts tiny and grows far above the level before it decays;
    # the interval below the level has no lower guard, so only the Lyapunov bound decides whether to coast
    M = np.array([[-1.0, 30.0], [0.0, -1.0]])
    fam = linear_family((M, np.zeros((2, 1)), np.array([[1.0, 0.0]])),
                        {"in": StateFeedback(np.zeros((1, 2))), "out": StateFeedback(np.zeros((1, 2)))})
    from scipy.optimize import brentq

    for level, x0 in ((0.5, [1e-3, 0.05]), (2.0, [1e-6, 0.2]), (1e-3, [1e-7, 1e-4])):
        x0 = np.array(x0)
        sup = sv.HysteresisSupervisor(sv.Partition((level,), ("in", "out"), entry=0.5))
        r = sv.simulate(fam, sup, x0, (0.0, 30.0), n_samples=3, **EXPM)
        s = lambda t: abs((expm(M * t) @ x0)[0]) - level  # noqa: E731
        t_peak = 1.0 - x0[0] / (30.0 * x0[1])  # x_1 = (x1_0 + 30 x2_0 t) e^{-t}: its maximum
        assert s(t_peak) > 0
        assert r.ok and len(r.switches) >= 1
        assert r.switches.t[0] == pytest.approx(brentq(s, 0.0, t_peak, xtol=1e-15), abs=1e-11)


def test_the_clock_keeps_the_time_of_the_state_over_many_steps():
    # y = e^{a t} cos(w t) reaches the level first just after t = 9000, 225,000 base steps on: the clock is
    # t_0 + k h for a run of steps of one size (a sum of 225,000 rounded steps drifted by 1.2e-8)
    import mpmath as mp

    a, w = 1e-3, 50.0
    M = np.array([[a, w], [-w, a]])
    fam = linear_family((M, np.zeros((2, 1)), np.array([[1.0, 0.0]])),
                        {k: StateFeedback(np.zeros((1, 2))) for k in ("in", "out")})
    level = math.exp(a * 9000.0)
    sup = sv.HysteresisSupervisor(sv.Partition((level,), ("in", "out"), entry=0.5))
    r = sv.simulate(fam, sup, np.array([1.0, 0.0]), (0.0, 9100.0), n_samples=3, **EXPM)
    mp.mp.dps = 40
    f = lambda t: mp.exp(mp.mpf(a) * t) * abs(mp.cos(mp.mpf(w) * t)) - level  # noqa: E731
    k = int(9000 * w / math.pi) - 2
    while f(mp.mpf(k) * mp.pi / w + mp.mpf(a) / w ** 2) <= 0:  # the first peak of |cos| above the level
        k += 1
    lo_, hi_ = mp.mpf(k) * mp.pi / w - mp.pi / (2 * w), mp.mpf(k) * mp.pi / w
    for _ in range(140):
        mid = (lo_ + hi_) / 2
        lo_, hi_ = (lo_, mid) if f(mid) > 0 else (mid, hi_)
    assert r.ok and abs(float(r.switches.t[0] - hi_)) < 1e-10


def test_a_peak_inside_the_first_sub_interval_of_a_step_that_starts_at_the_peak_is_found():
    # y = x_1 = (1 + 10.5 t) e^{-10 t}: it rises from t = 0 to its maximum 1.05 e^{-1/21} at t = 1/210 and falls
    # far below 1 by the step's first point; u = -x_1 (B = 0: the control does not act) has the same peak
    M = np.array([[-10.0, 1.0], [0.0, -10.0]])
    fam = linear_family((M, np.zeros((2, 1)), np.array([[1.0, 0.0]])),
                        {"only": StateFeedback(np.array([[1.0, 0.0]])), "other": StateFeedback(np.array([[1.0, 0.0]]))})
    peak = 1.05 * math.exp(-1.0 / 21.0)
    r = sv.simulate(fam, sv.FixedMode("only"), np.array([1.0, 10.5]), (0.0, 3.0), n_samples=3, **EXPM)
    assert r.metrics["peak_y"] == pytest.approx(peak, rel=1e-13)
    assert r.metrics["peak_u"] == pytest.approx(peak, rel=1e-13)
    # the same right after a switch up onto the level 1: the new mode's overshoot is the run's peak (the state
    # at the switch is (1, 10.5): the same closed form from there)
    Ms = {"slow": np.array([[0.3, 0.0], [0.0, 0.3]]), "fast": M}
    fam2 = linear_family((np.zeros((2, 2)), np.eye(2), np.array([[1.0, 0.0]])),
                         {k: StateFeedback(-Mk) for k, Mk in Ms.items()})
    sup = sv.HysteresisSupervisor(sv.Partition((1.0,), ("slow", "fast"), entry=0.5))
    x0 = np.array([1.0, 10.5]) * math.exp(-0.3 * 0.7)  # (slow: x = e^{0.3 t} x0 reaches |x_1| = 1 at t = 0.7)
    r2 = sv.simulate(fam2, sup, x0, (0.0, 3.0), n_samples=3, **EXPM)
    assert r2.switches.t[0] == pytest.approx(0.7, abs=1e-12)
    assert r2.metrics["peak_y"] == pytest.approx(peak, rel=1e-12)
