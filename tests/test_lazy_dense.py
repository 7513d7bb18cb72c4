"""The lazy dense output of the numba engine (``lazy_dense=True``, the default) changes no result.

With DOP853 the numba engine evaluates the three extra dense-output stages only on
steps where an interpolated value can matter, judged on the interior points of the
dense output's cubic Hermite part with a calibrated margin.  The claim is that this
is invisible: every run below is compared, to the last bit, with the same run that
evaluates the full dense output on every step (``lazy_dense=False``).  The reference
is therefore the engine's own eager path, which the engine-agreement, closed-form and
trap tests check against scipy and closed forms.  ``n_rhs`` shows that the lazy path
was taken (it counts the extra stages only when they are evaluated).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import supervisory as sv
from supervisory.cases import lorenz as L
from supervisory.cases import pendulum as P
from supervisory.errors import ConfigError

FAST = dict(rtol=1e-9, atol=1e-12)


def _same_run(a, b):
    """Bitwise equality of two results: metrics, switch log, samples, counters and status."""
    assert a.status == b.status
    assert set(a.metrics) == set(b.metrics)
    for k in a.metrics:
        va, vb = a.metrics[k], b.metrics[k]
        assert va == vb or (math.isnan(va) and math.isnan(vb)), (k, va, vb)
    for f in ("t", "from_interval", "to_interval", "s"):
        np.testing.assert_array_equal(getattr(a.switches, f), getattr(b.switches, f))
    for f in ("t", "x", "y", "s", "interval"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert a.n_steps == b.n_steps


def _pair(system, sup, x0, t_span, **kw):
    eager = sv.simulate(system, sup, x0, t_span, engine="numba", lazy_dense=False, **kw)
    lazy = sv.simulate(system, sup, x0, t_span, engine="numba", lazy_dense=True, **kw)
    _same_run(eager, lazy)
    return eager, lazy


@pytest.mark.parametrize("disturbed", [False, True])
@pytest.mark.parametrize("ic", ["ic7", "ic8"])
@pytest.mark.parametrize("keep_log", [True, False])
def test_lorenz_supervisory_identical(ic, disturbed, keep_log):
    sup = L.lorenz_supervisors(0.99)["supervisory"]
    eager, lazy = _pair(L.lorenz_system(disturbed), sup, L.initial_state(ic), (0.0, 30.0), keep_log=keep_log, **FAST)
    assert eager.n_switches > 50
    if not keep_log:
        # the metrics-only runs skip the extra stages on most steps of the disturbed case
        assert lazy.n_rhs < eager.n_rhs - (3 * eager.n_steps // 3 if disturbed else 300)


@pytest.mark.parametrize("controller", ["cancellation", "linear", "no_control"])
def test_lorenz_fixed_modes_identical_and_lazy(controller):
    # no guard at all: every calibrated step away from a new peak is screened
    sup = L.lorenz_supervisors(0.99)[controller]
    eager, lazy = _pair(L.lorenz_system(True), sup, L.initial_state("ic7"), (0.0, 30.0), keep_log=False, **FAST)
    assert lazy.n_rhs < eager.n_rhs - 2 * eager.n_steps


def test_lorenz_batch_identical():
    sup = L.lorenz_supervisors(0.99)["supervisory"]
    rng = np.random.default_rng(7)
    X = np.tile(L.initial_state("ic7"), (200, 1))
    X[:, 3:] = rng.uniform(-15.0, 15.0, (200, 3))
    for disturbed in (False, True):
        system = L.lorenz_system(disturbed)
        a = sv.simulate_batch(system, sup, X, (0.0, 20.0), engine="numba", workers=1, lazy_dense=False, **FAST)
        b = sv.simulate_batch(system, sup, X, (0.0, 20.0), engine="numba", workers=1, lazy_dense=True, **FAST)
        for k in a.metrics:
            np.testing.assert_array_equal(a.metrics[k], b.metrics[k], err_msg=k)
        np.testing.assert_array_equal(a.n_switches, b.n_switches)
        np.testing.assert_array_equal(a.n_steps, b.n_steps)
        np.testing.assert_array_equal(a.final_interval, b.final_interval)
        assert np.sum(b.n_rhs) < np.sum(a.n_rhs)


@pytest.mark.parametrize("disturbed", [False, True])
def test_pendulum_dwell_time_identical(disturbed):
    sup = P.pendulum_supervisors()["hybrid"]
    x0 = [1.0, 0.0, -2.0, 3.0]
    _pair(P.pendulum_system(disturbed), sup, x0, (0.0, 20.0), keep_log=False, rtol=1e-10, atol=1e-12)
    _pair(P.pendulum_system(disturbed), sup, x0, (0.0, 20.0), settle_level=P.SETTLE_LEVEL, rtol=1e-10, atol=1e-12)


def _oscillation(t, x, d):
    return np.array([25.0 * math.cos(50.0 * t)])


def test_fast_oscillation_long_steps_identical():
    # x = 0.6 + 0.5 sin(50 t) crossing Δ1 = 1 and χ0 = 0.9 every period: the Hermite part of a long
    # step is far off here, so the screen must hand these steps to the full dense output
    system = sv.SwitchedSystem({k: sv.Mode(_oscillation) for k in ("a", "b")}, output=lambda x: x.copy(), n_state=1)
    sup = sv.HysteresisSupervisor(sv.Partition([1.0], ["a", "b"], entry=[0.9]))
    eager, _ = _pair(system, sup, [0.6], (0.0, 3.0), max_step=None, keep_log=False, rtol=1e-6, atol=1e-9)
    assert eager.n_switches == 2 * 24  # up and down in each of the 23.9 periods


def _touch(eps):
    # with x(t) = t: y = 1 + eps - (t - 2)^2 peaks at 1 + eps, above Δ1 = 1 only for |t - 2| < sqrt(eps)
    def out(x):
        return np.array([1.0 + eps - (x[0] - 2.0) ** 2])

    return out


@pytest.mark.parametrize("eps", [0.0, 1e-12, 1e-6])
def test_tangential_touch_identical(eps):
    system = sv.SwitchedSystem({k: sv.Mode(lambda t, x, d: np.array([1.0])) for k in ("a", "b")}, output=_touch(eps),
                               n_state=1)
    sup = sv.HysteresisSupervisor(sv.Partition([1.0], ["a", "b"], entry=[0.5]))
    eager, _ = _pair(system, sup, [1.0], (1.0, 2.5), keep_log=False, max_step=0.01, rtol=1e-10, atol=1e-12)
    assert eager.n_switches == (0 if eps == 0.0 else 1)


def test_dopri5_unaffected():
    # DOPRI5's dense output needs no extra stage: the option changes nothing, not even n_rhs
    sup = L.lorenz_supervisors(0.99)["supervisory"]
    eager, lazy = _pair(L.lorenz_system(True), sup, L.initial_state("ic7"), (0.0, 10.0), method="DOPRI5", **FAST)
    assert lazy.n_rhs == eager.n_rhs


def test_scipy_engine_accepts_and_ignores():
    sup = L.lorenz_supervisors(0.99)["linear"]
    a = sv.simulate(L.lorenz_system(True), sup, L.initial_state("ic7"), (0.0, 2.0), lazy_dense=False, **FAST)
    b = sv.simulate(L.lorenz_system(True), sup, L.initial_state("ic7"), (0.0, 2.0), lazy_dense=True, **FAST)
    _same_run(a, b)
    assert a.n_rhs == b.n_rhs


@pytest.mark.parametrize("bad", ["yes", 2, None])
def test_bad_flag_is_config_error(bad):
    sup = L.lorenz_supervisors(0.99)["linear"]
    with pytest.raises(ConfigError) as ei:
        sv.simulate(L.lorenz_system(False), sup, L.initial_state("ic7"), (0.0, 1.0), engine="numba", lazy_dense=bad)
    assert ei.value.field == "lazy_dense"


# ------------------------------------------------------------------ random partitions and supervisors

from hypothesis import given, settings  # noqa: E402

from test_properties import MAX_SW, T_END, build, scenarios  # noqa: E402


@settings(max_examples=300)
@given(sc=scenarios())
def test_random_partitions_identical(sc):
    # property-test scenarios (tests/test_properties.py): 1-3 levels, random entry levels, hysteresis
    # or dwell-time supervisors, scalar or rotating planar linear modes; long steps (loose tolerances)
    system, sup, x0 = build(sc)
    for kw in (dict(rtol=1e-10, atol=1e-13), dict(rtol=1e-5, atol=1e-8, max_step=None)):
        _pair(system, sup, x0, (0.0, T_END), max_switches=MAX_SW, keep_log=True, n_samples=0, **kw)
        _pair(system, sup, x0, (0.0, 4 * T_END), max_switches=MAX_SW, keep_log=False, **kw)
