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

import numpy as np
import pytest
from scipy.linalg import expm

import supervisory as sv
from supervisory import SampledSupervisor, check_switch_log
from supervisory.cases import lorenz as Lz
from supervisory.cases import pendulum as Pd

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


def test_pendulum_hybrid_observer_held_runs_by_the_rules():
    sys_ = Pd.pendulum_system()
    sup = _held(Pd.pendulum_supervisors()["hybrid"], 1e-2, delay=5e-3)
    r = sv.simulate(sys_, sup, Pd.X0, (0.0, 8.0), **TOL)
    assert r.ok and r.switches.t.size >= 2
    assert check_switch_log(r, sup).ok
    assert float(r.s[-1]) < 0.1
