"""The numba engine against closed-form answers and against the scipy engine."""

from __future__ import annotations

import math

import numpy as np
import pytest

import supervisory as sv
from supervisory.cases import lorenz as L

METHODS = [("DOP853", "DOP853"), ("DOPRI5", "RK45")]
TIGHT = dict(rtol=1e-12, atol=1e-14)


def _scalar_system(a_lo, a_hi):
    def rhs_lo(t, x, d):
        return np.array([a_lo * x[0]])

    def rhs_hi(t, x, d):
        return np.array([a_hi * x[0]])

    def output(x):
        return np.array([x[0]])

    return sv.SwitchedSystem({"grow": sv.Mode(rhs_lo), "decay": sv.Mode(rhs_hi)}, output, 1)


@pytest.mark.parametrize("method,smethod", METHODS)
def test_closed_form_hysteresis(method, smethod):
    # interval 1 (s >= 1): x' = -x, interval 0: x' = 0.5 x; chi_0 = 0.5
    system = _scalar_system(0.5, -1.0)
    sup = sv.HysteresisSupervisor(sv.Partition([1.0], ["grow", "decay"], entry=0.5))
    res = sv.simulate(system, sup, [2.0], (0.0, 8.0), engine="numba", method=method, **TIGHT)
    # 2 e^{-t} = 0.5 at ln 4; then up (0.5 e^{0.5 t} = 1) after 2 ln 2, down (1 e^{-t} = 0.5) after ln 2
    ln2 = math.log(2.0)
    expect = [2 * ln2 + 3 * ln2 * (k // 2) + (2 * ln2 if k % 2 else 0.0) for k in range(7)]
    assert expect[-1] < 8.0 < expect[-1] + ln2
    np.testing.assert_allclose(res.switches.t, expect, atol=1e-9, rtol=0)
    assert list(res.switches.to_interval) == [0, 1, 0, 1, 0, 1, 0]
    assert sv.check_switch_log(res, sup).ok
    ref = sv.simulate(system, sup, [2.0], (0.0, 8.0), engine="scipy", method=smethod, **TIGHT)
    np.testing.assert_allclose(res.switches.t, ref.switches.t, atol=1e-9, rtol=0)


@pytest.mark.parametrize("method,smethod", METHODS)
def test_closed_form_dwell_end(method, smethod):
    # dwell T_1 = 2 > ln 4: s enters band 0 at ln 4 during the dwell -> the switch happens at t = 2
    system = _scalar_system(0.5, -1.0)
    sup = sv.DwellTimeSupervisor(sv.Partition([1.0], ["grow", "decay"], entry=0.5), dwell=[0.3, 2.0])
    res = sv.simulate(system, sup, [2.0], (0.0, 6.0), engine="numba", method=method, **TIGHT)
    s2 = 2.0 * math.exp(-2.0)
    t2 = 2.0 + 2.0 * math.log(1.0 / s2)  # then s grows from s2 to Delta_1 = 1 (dwell 0.3 long over)
    assert res.switches.t[0] == 2.0
    np.testing.assert_allclose(res.switches.t[:2], [2.0, t2], atol=1e-9, rtol=0)
    assert list(res.switches.to_interval[:2]) == [0, 1]
    assert sv.check_switch_log(res, sup).ok
    ref = sv.simulate(system, sup, [2.0], (0.0, 6.0), engine="scipy", method=smethod, **TIGHT)
    np.testing.assert_allclose(res.switches.t, ref.switches.t, atol=1e-9, rtol=0)


def test_callable_dwell_compiled():
    system = _scalar_system(0.5, -1.0)
    sup = sv.DwellTimeSupervisor(sv.Partition([1.0], ["grow", "decay"], entry=0.5), dwell=lambda q, s: 2.0 if q else 0.3)
    res = sv.simulate(system, sup, [2.0], (0.0, 6.0), engine="numba", **TIGHT)
    assert res.switches.t[0] == 2.0


@pytest.mark.parametrize("method,smethod", METHODS)
@pytest.mark.parametrize("controller", ["cancellation", "linear"])
def test_lorenz_fixed_rows_agree(method, smethod, controller):
    system = L.lorenz_system(False)
    sup = L.lorenz_supervisors()[controller]
    kw = dict(TIGHT, n_samples=0)
    a = sv.simulate(system, sup, L.initial_state("ic7"), (0.0, 30.0), engine="numba", method=method, **kw)
    b = sv.simulate(system, sup, L.initial_state("ic7"), (0.0, 30.0), engine="scipy", method=smethod, **kw)
    for k in ("J_e", "J_a", "J_u", "peak_y", "peak_u"):
        assert a.metrics[k] == pytest.approx(b.metrics[k], rel=1e-6, abs=1e-300), k


@pytest.mark.parametrize("method,smethod", METHODS[:1])
def test_lorenz_supervisory_agrees(method, smethod):
    # The supervisory row chatters near Delta_1 and is sensitive beyond t ~ 12 (the engines, like two
    # tolerances of one engine, then differ by ~1e-3 at T = 30); on [0, 10] it is non-chaotic.
    system = L.lorenz_system(False)
    sup = L.lorenz_supervisors(0.99)["supervisory"]
    kw = dict(TIGHT, n_samples=0)
    a = sv.simulate(system, sup, L.initial_state("ic7"), (0.0, 10.0), engine="numba", method=method, **kw)
    b = sv.simulate(system, sup, L.initial_state("ic7"), (0.0, 10.0), engine="scipy", method=smethod, **kw)
    assert a.metrics["n_switches"] == b.metrics["n_switches"] > 100
    for k in ("J_e", "J_a", "J_u", "peak_y", "peak_u", "min_gap"):
        assert a.metrics[k] == pytest.approx(b.metrics[k], rel=1e-6), k
    np.testing.assert_allclose(a.switches.t, b.switches.t, atol=1e-8, rtol=0)


def test_keep_log_false_same_metrics():
    system = L.lorenz_system(False)
    sup = L.lorenz_supervisors(0.99)["supervisory"]
    a = sv.simulate(system, sup, L.initial_state("ic7"), (0.0, 5.0), engine="numba")
    b = sv.simulate(system, sup, L.initial_state("ic7"), (0.0, 5.0), engine="numba", keep_log=False)
    assert len(b.switches) == 0 and b.t.shape[0] == 0
    assert a.metrics == b.metrics
    assert a.metrics["n_switches"] == len(a.switches) > 10
    assert b.n_switches == a.n_switches  # counted even without the log


class _Opaque:
    def __init__(self, k):
        self.k = k


def test_non_compilable_mode_named():
    obj = _Opaque(-1.0)

    def rhs_bad(t, x, d):
        return np.array([obj.k * x[0]])  # a Python object: numba cannot compile this

    def rhs_ok(t, x, d):
        return np.array([-x[0]])

    def output(x):
        return np.array([x[0]])

    system = sv.SwitchedSystem({"fast": sv.Mode(rhs_bad), "slow": sv.Mode(rhs_ok)}, output, 1)
    sup = sv.HysteresisSupervisor(sv.Partition([1.0], ["slow", "fast"], entry=0.5))
    with pytest.raises(sv.ConfigError) as ei:
        sv.simulate(system, sup, [2.0], (0.0, 1.0), engine="numba")
    assert ei.value.field == "system.modes['fast'].rhs"
    assert "engine='scipy'" in str(ei.value)
    # the scipy engine runs it
    assert sv.simulate(system, sup, [2.0], (0.0, 1.0), engine="scipy").status == sv.Status.COMPLETED


def test_unknown_method():
    system = _scalar_system(0.5, -1.0)
    with pytest.raises(sv.ConfigError, match="method"):
        sv.simulate(system, sv.FixedMode("grow"), [1.0], (0.0, 1.0), engine="numba", method="BDF")
