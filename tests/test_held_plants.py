"""Held control for every mode kind: each mode's plant (docs/sampled.md, "Held control").

A sampled supervisor with ``hold_control=True`` drives ``plant(t, x, u_k, d)`` with the mode's
control sampled at ``t_k`` and held.  References are independent of the code under test:

* ``rhs(t, x, d) == plant(t, x, control(t, x), d)`` on random inputs (bit for bit for the case
  studies, whose rhs is written term for term as the plant; to rounding for generated modes,
  whose rhs has the closed loop's coefficients merged);
* the input matrix of each plant (which states the held input drives) against the one written here;
* zero-order-hold discretisations by ``scipy.linalg.expm`` of augmented matrices formed here;
* the same systems written by hand with :func:`supervisory.closed_loop`.

The runs use the scipy engine (the numba engine does not hold the control yet); one test compiles
the plants with numba.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
from scipy.linalg import expm

import supervisory as sv
from supervisory import SampledSupervisor, check_switch_log
from supervisory.cases import lorenz as Lz
from supervisory.cases import pendulum as Pd
from supervisory.io.scenario import build_scenario
from supervisory.models import (DynamicController, ObserverGain, OutputFeedback, StateFeedback, linear_family,
                                symbolic_family)

TOL = dict(rtol=1e-11, atol=1e-13)


def _a(v):
    return np.asarray(v, dtype=float)


def _held(inner, period, **kw):
    return SampledSupervisor(inner, period, hold_control=True, **kw)


# -- the Lorenz case -------------------------------------------------------------------------------

def _lorenz_plant_here(p, x, u, d):
    """The free master–slave Lorenz dynamics with u on the slave's 2nd and 3rd equations (the paper's (4)–(6))."""
    s, b, r = p["sigma"], p["beta"], p["rho"]
    return np.array([s * (x[1] - x[0]) + d[0], r * x[0] - x[0] * x[2] - x[1] + d[1], x[0] * x[1] - b * x[2] + d[2],
                     s * (x[4] - x[3]), r * x[3] - x[3] * x[5] - x[4] + u[0], x[3] * x[4] - b * x[5] + u[1]])


@pytest.mark.parametrize("disturbed", [False, True])
def test_lorenz_rhs_is_the_plant_under_its_control_bit_for_bit(disturbed):
    sys_ = Lz.lorenz_system(disturbed=disturbed)
    rng = np.random.default_rng(7)
    for name in ("cancellation", "linear"):
        m = sys_.modes[name]
        assert m.plant is not None
        for _ in range(200):
            t = float(rng.uniform(0, 30))
            x = rng.normal(scale=10.0, size=6)
            d = rng.normal(scale=5.0, size=3)
            assert tuple(m.rhs(t, x, d)) == tuple(m.plant(t, x, m.control(t, x), d))
            u = rng.normal(scale=10.0, size=2)
            np.testing.assert_allclose(_a(m.plant(t, x, u, d)), _lorenz_plant_here(sys_.params, x, u, d),
                                       rtol=1e-13, atol=1e-11)
    assert sys_.modes["no_control"].plant is None  # nothing to hold


def test_lorenz_held_run_completes_and_converges_to_the_continuous_run():
    sys_ = Lz.lorenz_system(disturbed=True)
    x0 = Lz.initial_state("ic7")
    tol = dict(rtol=1e-10, atol=1e-12)
    cont = sv.simulate(sys_, sv.FixedMode("cancellation"), x0, (0.0, 1.0), **tol)
    errs = []
    for h in (1e-2, 1e-3):
        r = sv.simulate(sys_, _held(sv.FixedMode("cancellation"), h), x0, (0.0, 1.0), **tol)
        assert r.ok, r.message
        assert r.metrics["n_samples"] == round(1.0 / h) + 1
        errs.append(float(np.max(np.abs(r.x[-1] - cont.x[-1]))))
        assert r.metrics["J_e"] == pytest.approx(cont.metrics["J_e"], rel=50 * h)
        if h == 1e-2:  # the same held run of the plant written here
            p = sys_.params
            here = sv.SwitchedSystem({"c": sv.closed_loop(lambda t, x, u, d: _lorenz_plant_here(p, x, u, d),
                                                          sys_.modes["cancellation"].control)},
                                     sys_.output, 6, sys_.disturbance)
            ref = sv.simulate(here, _held(sv.FixedMode("c"), h), x0, (0.0, 1.0), t_eval=r.t, **tol)
            np.testing.assert_allclose(r.x, ref.x, rtol=1e-7, atol=1e-8)
    assert 0.0 < errs[1] < errs[0] / 5  # a zero-order hold: the error shrinks at rate one in the period
    assert errs[1] < 1e-2
    # switching between the two controlled modes, held: the rules hold on the sampled log
    part = sv.Partition(levels=(5.0,), modes=("linear", "cancellation"), entry=0.9)
    sup = _held(sv.HysteresisSupervisor(part), 1e-2)
    r = sv.simulate(sys_, sup, Lz.initial_state("ic8"), (0.0, 1.0), **tol)
    assert r.ok and r.switches.t.size >= 1
    assert check_switch_log(r, sup).ok


# -- the pendulum hybrid observer ------------------------------------------------------------------

def test_pendulum_observer_rhs_is_the_plant_under_its_injection_bit_for_bit():
    sys_ = Pd.pendulum_system(omega=1.3)
    rng = np.random.default_rng(3)
    for name, (k1, k2) in Pd.GAINS.items():
        m = sys_.modes[name]
        for _ in range(200):
            t = float(rng.uniform(0, 20))
            x = rng.normal(scale=3.0, size=4)
            d = rng.normal(size=1)
            assert tuple(m.rhs(t, x, d)) == tuple(m.plant(t, x, m.control(t, x), d))
            u = rng.normal(size=2)
            want = [x[1], -1.69 * math.sin(x[0]) + d[0], x[3] + u[0], -1.69 * math.sin(x[0]) + u[1]]
            np.testing.assert_allclose(_a(m.plant(t, x, u, d)), want, rtol=1e-14, atol=1e-14)


def test_pendulum_held_injection_is_the_zoh_error_dynamics():
    # e = x - z: e' = A0 e - w with w = K C e(t_k) held (the nonlinearity cancels): exact ZOH by expm
    h, T = 0.02, 3.0
    sys_ = Pd.pendulum_system(disturbed=False)
    A0 = np.array([[0.0, 1.0], [0.0, 0.0]])
    Md = expm(np.block([[A0, -np.eye(2)], [np.zeros((2, 4))]]) * h)
    Phi, Gam = Md[:2, :2], Md[:2, 2:]
    n = int(round(T / h))
    for name in ("slow", "fast"):
        k1, k2 = Pd.GAINS[name]
        r = sv.simulate(sys_, _held(sv.FixedMode(name), h), Pd.X0, (0.0, T), t_eval=np.arange(n + 1) * h, **TOL)
        e, es = np.array([Pd.X0[0] - Pd.X0[2], Pd.X0[1] - Pd.X0[3]]), []
        for _ in range(n + 1):
            es.append(e)
            e = Phi @ e + Gam @ (np.array([k1, k2]) * e[0])
        np.testing.assert_allclose(r.y, np.array(es), atol=1e-8)
        cont = sv.simulate(sys_, sv.FixedMode(name), Pd.X0, (0.0, T), t_eval=np.arange(n + 1) * h, **TOL)
        assert np.max(np.abs(cont.y - r.y)) > 1e-3  # the hold changes the run
        # J_u measures the held injection: sum |K C e_k|^2 h / T
        ek = np.array(es)[:n, 0]
        assert r.metrics["J_u"] == pytest.approx(float(np.sum((k1 ** 2 + k2 ** 2) * ek ** 2) * h / T), rel=1e-8)


def test_pendulum_held_injection_is_stable_iff_the_period_is_below_2_over_k1():
    # F = Φ - Γ K C = [[1 - h k1 - h² k2/2, h], [-h k2, 1]]: Jury's 1 + tr F + det F = 4 - 2 h k1 > 0
    # (and det F < 1: h < 2 k1 / k2, weaker for these gains): fast (k1 = 10) is stable iff h < 0.2
    sys_ = Pd.pendulum_system(disturbed=False)
    for h, stable in ((0.18, True), (0.22, False)):
        r = sv.simulate(sys_, _held(sv.FixedMode("fast"), h), Pd.X0, (0.0, 12.0), rtol=1e-10, atol=1e-12)
        assert (float(r.s[-1]) < 1e-6) if stable else (float(r.s[-1]) > 1e3), (h, r.s[-1])


def test_pendulum_hybrid_observer_held_runs_by_the_rules():
    sys_ = Pd.pendulum_system()
    sup = _held(Pd.pendulum_supervisors()["hybrid"], 1e-2, delay=5e-3)
    r = sv.simulate(sys_, sup, Pd.X0, (0.0, 8.0), **TOL)
    assert r.ok and r.switches.t.size >= 2
    assert check_switch_log(r, sup).ok
    assert float(r.s[-1]) < 0.1


# -- linear families: static gains, dynamic controllers (both conventions), observers -------------

A2 = np.array([[0.0, 1.0], [-2.0, -0.3]])
B2 = np.array([[0.0], [1.5]])
C2 = np.array([[1.0, 0.0]])
E2 = np.array([[0.0], [0.7]])
# two dynamic controllers: an error-driven PI with a reference, an output-driven lead (both written here)
PI = (np.array([[0.0]]), np.array([[1.0]]), np.array([[0.8]]), np.array([[2.0]]))   # xc' = e, u = 0.8 xc + 2 e
REF = 0.4
LEAD = (np.array([[-5.0]]), np.array([[1.0]]), np.array([[-4.0]]), np.array([[1.5]]))  # u = -(-4 xc + 1.5 y)


def _controller_rows(conv, active):
    """``(F, c)`` with ``[xc_pi, xc_lead]' = F X + c`` (X = (x1, x2, xc_pi, xc_lead)) for the active mode."""
    F, c = np.zeros((2, 4)), np.zeros(2)
    if conv == "parallel" or active == "pi":
        F[0] = [-1.0, 0.0, 0.0, 0.0]          # e = REF - x1
        c[0] = REF
    if conv == "parallel" or active == "lead":
        F[1] = [1.0, 0.0, 0.0, -5.0]          # xc' = -5 xc + y
    return F, c


def _control_here(name, X):
    if name == "pi":
        return np.array([0.8 * X[2] + 2.0 * (REF - X[0])])
    if name == "lead":
        return np.array([-(-4.0 * X[3] + 1.5 * X[0])])
    if name == "sf":
        return np.array([-(1.0 * X[0] + 0.5 * X[1])])
    return np.array([-(0.7 * X[0])])  # of


def _family(conv):
    return linear_family((A2, B2, C2, E2), {"pi": DynamicController(PI, reference=[REF]),
                                            "lead": DynamicController(LEAD, input="output"),
                                            "sf": StateFeedback([[1.0, 0.5]]), "of": OutputFeedback([[0.7]]),
                                            "off": None}, convention=conv)


@pytest.mark.parametrize("conv", ["parallel", "active"])
def test_linear_controllers_plants_are_the_rhs_and_drive_only_the_plant(conv):
    fam = _family(conv)
    assert fam.params["model"]["blocks"] == {"plant": (0, 2), "controller:pi": (2, 3), "controller:lead": (3, 4)}
    rng = np.random.default_rng(11)
    for name in ("pi", "lead", "sf", "of"):
        m = fam.modes[name]
        F, c = _controller_rows(conv, name)
        Bw = np.vstack([B2, np.zeros((2, 1))])  # the held u drives the plant only
        for _ in range(50):
            t, X, d, u = float(rng.uniform(0, 5)), rng.normal(size=4), rng.normal(size=1), rng.normal(size=1)
            np.testing.assert_allclose(_a(m.control(t, X)), _control_here(name, X), rtol=1e-14, atol=1e-14)
            np.testing.assert_allclose(_a(m.rhs(t, X, d)), _a(m.plant(t, X, m.control(t, X), d)),
                                       rtol=1e-13, atol=1e-13)
            free = np.concatenate([A2 @ X[:2] + E2 @ d, F @ X + c])  # the controllers run on the measurement
            np.testing.assert_allclose(_a(m.plant(t, X, u, d)), free + Bw @ u, rtol=1e-13, atol=1e-13)
        held = fam.params["model"]["closed_loop"][name]["held"]
        np.testing.assert_array_equal(held["B"], Bw)
    assert fam.modes["off"].plant is None  # no control: nothing to hold
    if conv == "parallel":  # one plant for all (the controllers' dynamics do not depend on the mode)
        assert len({id(fam.modes[k].plant) for k in ("pi", "lead", "sf", "of")}) == 1


@pytest.mark.parametrize("conv", ["parallel", "active"])
def test_held_dynamic_controllers_are_the_exact_zoh_discretization(conv):
    # x' = a x + b u_k, y = x; two PI controllers xc_i' = -x (e = -y), u = ki xc_i - kp x, sampled and held
    a, b, h, T = 0.5, 1.0, 0.05, 6.0
    gains = {"pi_fast": (4.0, 3.0), "pi_gentle": (1.5, 0.5)}
    fam = linear_family(([[a]], [[b]], [[1.0]]),
                        {nm: DynamicController(ct.ss(0.0, 1.0, ki, kp)) for nm, (kp, ki) in gains.items()},
                        convention=conv)
    Ad = {}
    for q, j in (("pi_fast", 1), ("pi_gentle", 2)):
        M = np.zeros((4, 4))  # (x, xc_fast, xc_gentle, u)
        M[0, 0], M[0, 3] = a, b
        for i in (1, 2):
            if conv == "parallel" or i == j:
                M[i, 0] = -1.0
        Ad[q] = expm(M * h)
    part = sv.Partition(levels=[0.0, 1.0], modes=["pi_fast", "pi_gentle"], entry=[0.6])
    sup = _held(sv.HysteresisSupervisor(part), h)
    n = int(round(T / h))
    X0 = [3.0, 0.0, 0.0]
    r = sv.simulate(fam, sup, X0, (0.0, T), t_eval=np.arange(n + 1) * h, **TOL)
    X, q, xs, sw = np.array(X0), "pi_gentle", [], []
    for k in range(n + 1):
        xs.append(X)
        s = abs(X[0])
        if q == "pi_gentle" and s < 0.6:
            q = "pi_fast"
            sw.append(k * h)
        elif q == "pi_fast" and s >= 1.0:
            q = "pi_gentle"
            sw.append(k * h)
        kp, ki = gains[q]
        u = ki * X[1 if q == "pi_fast" else 2] - kp * X[0]
        X = (Ad[q] @ np.concatenate([X, [u]]))[:3]
    assert len(sw) >= (2 if conv == "parallel" else 1)
    np.testing.assert_allclose(r.switches.t, sw, atol=1e-12)
    np.testing.assert_allclose(r.x, np.array(xs), atol=1e-10)


@pytest.mark.parametrize("with_K", [False, True])
def test_held_observer_gains_are_the_exact_zoh_discretization(with_K):
    # x' = A x + B u, z' = A z + B u + L C (x - z); without K the injection L C (x_k - z_k) is held,
    # with K u_k = -K z_k is held and the observer runs continuously on the measured output
    Ao = np.array([[0.0, 1.0], [-1.0, 0.0]])
    Bo = np.array([[0.0], [1.0]])
    L = {"slow": np.array([[2.0], [1.0]]), "fast": np.array([[10.0], [25.0]])}
    K = np.array([[1.0, 1.2]])
    fam = linear_family((Ao, Bo, C2), {nm: ObserverGain(v, K if with_K else None) for nm, v in L.items()})
    h, T = 0.02, 3.0
    X0 = np.array([0.5, 0.0, -3.0, 1.0])
    n = int(round(T / h))
    rng = np.random.default_rng(5)
    for nm, Lg in L.items():
        m = fam.modes[nm]
        Bw = np.vstack([Bo, Bo]) if with_K else np.vstack([np.zeros((2, 2)), np.eye(2)])
        for _ in range(50):
            t, X = float(rng.uniform(0, 5)), rng.normal(size=4)
            w = rng.normal(size=Bw.shape[1])
            np.testing.assert_allclose(_a(m.rhs(t, X, np.zeros(0))), _a(m.plant(t, X, m.control(t, X), np.zeros(0))),
                                       rtol=1e-13, atol=1e-13)
            inj = Lg @ C2 @ (X[:2] - X[2:]) if with_K else np.zeros(2)
            free = np.concatenate([Ao @ X[:2], Ao @ X[2:] + inj])
            np.testing.assert_allclose(_a(m.plant(t, X, w, np.zeros(0))), free + Bw @ w, rtol=1e-13, atol=1e-13)
        M = np.zeros((4 + Bw.shape[1],) * 2)
        M[:2, :2] = Ao
        M[2:4, 2:4] = Ao
        M[:4, 4:] = Bw
        if with_K:
            M[2:4, :2] = Lg @ C2
            M[2:4, 2:4] -= Lg @ C2
        Md = expm(M * h)
        r = sv.simulate(fam, _held(sv.FixedMode(nm), h), X0, (0.0, T), t_eval=np.arange(n + 1) * h, **TOL)
        X, xs = X0.copy(), []
        for _ in range(n + 1):
            xs.append(X)
            w = -K @ X[2:] if with_K else Lg @ C2 @ (X[:2] - X[2:])
            X = (Md @ np.concatenate([X, w]))[:4]
        np.testing.assert_allclose(r.x, np.array(xs), atol=1e-10)


def _nl_plant():
    def upd(t, x, u, params):
        return np.array([x[1], -math.sin(x[0]) - 0.1 * x[1] + u[0]])

    def out(t, x, u, params):
        return np.array([x[0]])

    return ct.nlsys(upd, out, states=2, inputs=1, outputs=1, params={})


@pytest.mark.parametrize("conv", ["parallel", "active"])
def test_nonlinear_plant_modes_hold_their_control(conv):
    fam = linear_family(_nl_plant(), {"sf": [[2.0, 1.0]], "pi": DynamicController(PI, reference=[REF]), "off": None},
                        E=[[0.0], [1.0]], output=np.eye(3)[:2], convention=conv)
    assert fam.modes["off"].plant is None
    rng = np.random.default_rng(2)
    for name in ("sf", "pi"):
        m = fam.modes[name]
        run_pi = conv == "parallel" or name == "pi"
        for _ in range(50):
            t, X, d, u = float(rng.uniform(0, 5)), rng.normal(size=3), rng.normal(size=1), rng.normal(size=1)
            assert tuple(m.rhs(t, X, d)) == tuple(m.plant(t, X, m.control(t, X), d))  # the same lines
            want = [X[1], -math.sin(X[0]) - 0.1 * X[1] + u[0] + d[0], (REF - X[0]) if run_pi else 0.0]
            np.testing.assert_allclose(_a(m.plant(t, X, u, d)), want, rtol=1e-14, atol=1e-14)
    # a held run against the same system written with closed_loop
    here = sv.SwitchedSystem(
        {"pi": sv.closed_loop(lambda t, x, u, d: np.array([x[1], -math.sin(x[0]) - 0.1 * x[1] + u[0], REF - x[0]]),
                              lambda t, x: np.array([0.8 * x[2] + 2.0 * (REF - x[0])]))},
        lambda x: np.array([x[0], x[1]]), 3)
    h = 0.05
    a = sv.simulate(fam, _held(sv.FixedMode("pi"), h), [1.0, 0.0, 0.0], (0.0, 5.0), **TOL)
    b = sv.simulate(here, _held(sv.FixedMode("pi"), h), [1.0, 0.0, 0.0], (0.0, 5.0), t_eval=a.t, **TOL)
    np.testing.assert_allclose(a.x, b.x, atol=1e-10)
    assert a.metrics["J_u"] == pytest.approx(b.metrics["J_u"], rel=1e-10)


# -- symbolic modes and scenario files -------------------------------------------------------------

OBS = dict(rhs=["x2", "-omega**2*sin(x1) + d1", "z2 + u1", "-omega**2*sin(x1) + u2"],
           output=["x1 - z1", "x2 - z2"], disturbance=["a*sin(w*t)"], params={"omega": 1.2, "a": 0.05, "w": 0.3})
OBS_GAINS = {"slow": (2.0, 1.0), "fast": (10.0, 25.0)}


def _obs_family(extra=None):
    modes = {nm: {"control": [f"{k1}*(x1 - z1)", f"{k2}*(x1 - z1)"]} for nm, (k1, k2) in OBS_GAINS.items()}
    return symbolic_family(["x1", "x2", "z1", "z2"], {**modes, **(extra or {})}, **OBS)


def _obs_here(p=OBS["params"]):
    """The same observer family written by hand with closed_loop."""
    w2 = p["omega"] ** 2

    def plant(t, x, u, d):
        return np.array([x[1], -w2 * math.sin(x[0]) + d[0], x[3] + u[0], -w2 * math.sin(x[0]) + u[1]])

    def ctrl(k1, k2):
        return lambda t, x: np.array([k1 * (x[0] - x[2]), k2 * (x[0] - x[2])])

    return sv.SwitchedSystem({nm: sv.closed_loop(plant, ctrl(*k)) for nm, k in OBS_GAINS.items()},
                             lambda x: np.array([x[0] - x[2], x[1] - x[3]]), 4,
                             lambda t: np.array([p["a"] * math.sin(p["w"] * t)]))


def test_symbolic_plants_are_the_rhs_with_the_inputs_left_free():
    # "own": a mode with its own rhs (the injection scaled); "off": no control, so no plant
    fam = _obs_family({"own": {"rhs": ["x2", "-omega**2*sin(x1) + d1", "z2 + 2*u1", "-omega**2*sin(x1) + u2*x2"],
                               "control": ["x1 - z1", "3*(x1 - z1)"]},
                       "off": {}})
    assert fam.modes["off"].plant is None and fam.modes["off"].control is None
    assert fam.modes["slow"].plant is fam.modes["fast"].plant  # the shared rhs: one plant
    rng = np.random.default_rng(9)
    w2 = 1.44
    for name in ("slow", "fast", "own"):
        m = fam.modes[name]
        for _ in range(100):
            t, x, d, u = float(rng.uniform(0, 9)), rng.normal(scale=2.0, size=4), rng.normal(size=1), rng.normal(size=2)
            np.testing.assert_allclose(_a(m.rhs(t, x, d)), _a(m.plant(t, x, m.control(t, x), d)), rtol=1e-13,
                                       atol=1e-13)
            s = -w2 * math.sin(x[0])
            want = ([x[1], s + d[0], x[3] + 2 * u[0], s + u[1] * x[1]] if name == "own" else
                    [x[1], s + d[0], x[3] + u[0], s + u[1]])
            np.testing.assert_allclose(_a(m.plant(t, x, u, d)), want, rtol=1e-14, atol=1e-14)


def test_symbolic_held_run_equals_the_closed_loop_system():
    fam, here = _obs_family(), _obs_here()
    sup = _held(sv.DwellTimeSupervisor(sv.Partition((0.1, 2.0, 5.0), ("slow", "fast", "slow", "slow"), entry=0.9),
                                       0.01), 1e-2, delay=4e-3)
    x0 = [0.5, 0.0, -5.0, -1.5]
    a = sv.simulate(fam, sup, x0, (0.0, 6.0), **TOL)
    b = sv.simulate(here, sup, x0, (0.0, 6.0), t_eval=a.t, **TOL)
    assert a.ok and len(a.switches) >= 2
    np.testing.assert_array_equal(a.switches.t, b.switches.t)  # the same sample-grid doubles
    np.testing.assert_allclose(a.x, b.x, atol=1e-9)
    assert a.metrics["J_u"] == pytest.approx(b.metrics["J_u"], rel=1e-9)
    cont = sv.simulate(here, sup.inner, x0, (0.0, 6.0), t_eval=a.t, **TOL)
    assert np.max(np.abs(cont.x - a.x)) > 1e-3  # (the hold changes the run)


SCENARIO = """
[system]
output = ["x1 - z1", "x2 - z2"]
disturbance = ["a*sin(w*t)"]
params = {omega = 1.2, a = 0.05, w = 0.3}
rhs = ["x2", "-omega**2*sin(x1) + d1", "z2 + u1", "-omega**2*sin(x1) + u2"]
[system.states]
names = ["x1", "x2", "z1", "z2"]
[system.modes.fast]
control = ["10*(x1 - z1)", "25*(x1 - z1)"]
[system.modes.slow]
control = ["2*(x1 - z1)", "1*(x1 - z1)"]
[supervisor]
kind = "dwell"
levels = [0.1, 2.0, 5.0]
modes = ["slow", "fast", "slow", "slow"]
entry_ratio = 0.9
dwell = 0.01
period = 0.01
delay = 0.004
hold_control = true
[run]
x0 = [0.5, 0.0, -5.0, -1.5]
t_span = [0.0, 6.0]
engine = "scipy"
[run.options]
rtol = 1e-11
atol = 1e-13
"""


def test_a_scenario_file_builds_the_same_held_plants_and_run():
    b = build_scenario(SCENARIO)
    fam = _obs_family()
    rng = np.random.default_rng(4)
    for name in ("slow", "fast"):
        m, ref = b.system.modes[name], fam.modes[name]
        assert m.plant is not None
        for _ in range(20):
            t, x, d, u = float(rng.uniform(0, 9)), rng.normal(size=4), rng.normal(size=1), rng.normal(size=2)
            assert tuple(m.plant(t, x, u, d)) == tuple(ref.plant(t, x, u, d))
    (sup,) = b.supervisors.values()
    assert sup.hold_control
    r = sv.run_scenario(b)
    ref = sv.simulate(_obs_here(), sup, b.x0, b.t_span, t_eval=r.t, **TOL)
    assert r.ok and len(r.switches) >= 2
    np.testing.assert_array_equal(r.switches.t, ref.switches.t)
    np.testing.assert_allclose(r.x, ref.x, atol=1e-9)


# -- every plant compiles with numba (the fast form: the numba engine can hold them too) -----------

def test_plants_compile_with_numba_and_agree():
    numba = pytest.importorskip("numba")
    fams = {"lorenz": (Lz.lorenz_system(disturbed=True), "cancellation", 6, 2, 3),
            "pendulum": (Pd.pendulum_system(), "fast", 4, 2, 1),
            "linear": (_family("active"), "pi", 4, 1, 1),
            "observer": (linear_family((A2, B2, C2), {"o": ObserverGain([[2.0], [1.0]])}), "o", 4, 2, 0),
            "symbolic": (_obs_family(), "fast", 4, 2, 1),
            "nonlinear": (linear_family(_nl_plant(), {"pi": DynamicController(PI, reference=[REF])},
                                        E=[[0.0], [1.0]]), "pi", 3, 1, 1)}
    rng = np.random.default_rng(1)
    for what, (fam, mode, n, m, k) in fams.items():
        py = fam.modes[mode].plant
        jit = numba.njit(py)
        for _ in range(5):
            t, x, u, d = float(rng.uniform(0, 5)), rng.normal(size=n), rng.normal(size=m), rng.normal(size=k)
            assert tuple(_a(jit(t, x, u, d))) == pytest.approx(tuple(_a(py(t, x, u, d))), rel=1e-14, abs=1e-14), what
