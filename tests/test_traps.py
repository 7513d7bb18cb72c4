"""Event-detection traps (docs/numerics.md, "The cases, one by one"), on every engine.

Every reference time below comes from a closed form: scalar linear modes
(``x(t) = x_j e^{a (t - t_j)}``), or modes that all share one flow that is an
explicit function of ``t`` (so the trajectory does not depend on the switches and
``s(t)`` is a known expression), with the output chosen to put a level exactly
where the trap needs it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import supervisory as sv
from reliability_helpers import constant, identity, same_flow_system, scalar_linear_system, strictly_increasing

TIGHT = dict(rtol=1e-10, atol=1e-12)


def assert_log_ok(res, sup):
    chk = sv.check_switch_log(res, sup)
    assert chk.ok, chk.violations
    assert strictly_increasing(res.switches.t)
    assert strictly_increasing(res.t)


# --------------------------------------------------------------------------------------------
# 1. up and back down inside what would be one step
# --------------------------------------------------------------------------------------------

OMEGA = 50.0


def _oscillation(t, x, d):
    # x(t) = 0.6 + 0.5 sin(ω t) from x(0) = 0.6
    return np.array([0.5 * OMEGA * math.cos(OMEGA * t)])


def test_fast_oscillation_every_up_and_down_crossing_found(engine):
    # Δ1 = 1 is reached when sin(ωt) = 0.8 (rising), χ0 = 0.9 when sin(ωt) = 0.6 (falling):
    # the excursion above Δ1 lasts 19 % of a period; max_step is unlimited.
    sysm = same_flow_system(_oscillation, identity, names=("a", "b"))
    sup = sv.HysteresisSupervisor(sv.Partition([1.0], ["a", "b"], entry=[0.9]))
    T = 1.0
    res = sv.simulate(sysm, sup, [0.6], (0.0, T), engine=engine, max_step=None, **TIGHT)
    ref = []
    for k in range(20):
        up = (math.asin(0.8) + 2 * math.pi * k) / OMEGA
        down = (math.pi - math.asin(0.6) + 2 * math.pi * k) / OMEGA
        ref += [t for t in (up, down) if t < T]
    assert res.status is sv.Status.COMPLETED
    assert len(res.switches) == len(ref) == 16
    np.testing.assert_allclose(res.switches.t, ref, rtol=0, atol=1e-8)
    assert list(res.switches.to_interval) == [1, 0] * 8
    assert_log_ok(res, sup)


def _bump(t, x, d):
    # x(t) = 1.2 - 0.04 (t - 5)^2 from x(0) = 0.2: a quadratic, integrated exactly in one step
    return np.array([-0.08 * (t - 5.0)])


def test_bump_inside_a_single_step_both_crossings(engine):
    # Precondition checked with plain scipy: without switching, this is ONE step over [0, 10].
    pre = solve_ivp(lambda t, x: _bump(t, x, None), (0.0, 10.0), [0.2], method="DOP853", first_step=10.0, **TIGHT)
    assert pre.t.size == 2
    sysm = same_flow_system(_bump, identity, names=("a", "b"))
    sup = sv.HysteresisSupervisor(sv.Partition([1.0], ["a", "b"], entry=[0.99]))
    res = sv.simulate(sysm, sup, [0.2], (0.0, 10.0), engine=engine, first_step=10.0, **TIGHT)
    ref = [5.0 - math.sqrt(5.0), 5.0 + math.sqrt(0.21 / 0.04)]
    assert res.status is sv.Status.COMPLETED
    assert len(res.switches) == 2
    np.testing.assert_allclose(res.switches.t, ref, rtol=0, atol=1e-9)
    assert_log_ok(res, sup)


# --------------------------------------------------------------------------------------------
# 2. a crossing exactly on a step boundary / on the metric-window boundary
# --------------------------------------------------------------------------------------------


def test_crossing_on_a_step_boundary_one_switch_no_duplicates(engine):
    # x = t/8, steps of exactly 1 (first_step = max_step = 1, the flow is linear in t), Δ1 = 3/8:
    # the crossing is at t = 3, a step boundary and a sample time.
    sysm = same_flow_system(constant(0.125), identity, names=("a", "b"))
    sup = sv.HysteresisSupervisor(sv.Partition([0.375], ["a", "b"], entry=0.5))
    res = sv.simulate(sysm, sup, [0.0], (0.0, 10.0), engine=engine, first_step=1.0, max_step=1.0,
                      t_eval=np.arange(11.0), **TIGHT)
    assert res.status is sv.Status.COMPLETED
    assert len(res.switches) == 1
    t_sw = float(res.switches.t[0])
    assert abs(t_sw - 3.0) <= 1e-12
    np.testing.assert_array_equal(res.t, np.arange(11.0))
    # (the computed switch lies within an ulp or two of 3, on either side: rounding, which differs between
    # machines, decides; so the interval at t = 3 is the one on its side of the switch)
    assert list(res.interval) == [0 if t < t_sw else 1 for t in range(11)]
    assert_log_ok(res, sup)
    # right-continuous: a sample exactly at the switch time carries the new interval (the samples do not move
    # the steps, so the same run switches at the same time)
    te = np.sort(np.append(np.arange(11.0), t_sw))
    res2 = sv.simulate(sysm, sup, [0.0], (0.0, 10.0), engine=engine, first_step=1.0, max_step=1.0, t_eval=te,
                       **TIGHT)
    assert res2.switches.t[0] == t_sw
    k = int(np.flatnonzero(res2.t == t_sw)[0])
    assert res2.interval[k] == 1 and res2.interval[k - 1] == 0


@pytest.mark.parametrize("steps", [dict(), dict(first_step=1.0, max_step=1.0)], ids=["adaptive", "unit-steps"])
def test_crossing_on_the_metric_window_boundary(engine, steps):
    # x = t/8 on (0, 10): the J_a window is [9, 10] and Δ1 = 9/8 is crossed at t = 9.
    # J_e = (1/10) ∫_0^10 t²/64 dt, J_a = ∫_9^10 t²/64 dt (the window has length 1).
    sysm = same_flow_system(constant(0.125), identity, names=("a", "b"))
    sup = sv.HysteresisSupervisor(sv.Partition([1.125], ["a", "b"], entry=0.5))
    res = sv.simulate(sysm, sup, [0.0], (0.0, 10.0), engine=engine, t_eval=[0.0, 4.5, 9.0, 10.0], **steps, **TIGHT)
    assert res.status is sv.Status.COMPLETED
    assert len(res.switches) == 1
    assert abs(res.switches.t[0] - 9.0) <= 1e-12
    # (the sample at t = 9 on the side of the computed switch: within an ulp or two of 9, rounding decides)
    assert list(res.interval) == [0, 0, 0 if 9.0 < res.switches.t[0] else 1, 1]
    assert res.metrics["J_e"] == pytest.approx(1000.0 / (3 * 64 * 10), rel=1e-10)
    assert res.metrics["J_a"] == pytest.approx((1000.0 - 729.0) / (3 * 64), rel=1e-10)
    assert_log_ok(res, sup)


# --------------------------------------------------------------------------------------------
# 3. a start exactly on a level belongs to the interval above
# --------------------------------------------------------------------------------------------

PART3 = sv.Partition([1.0, 2.0], ["m0", "m1", "m2"], entry=[0.5, 1.5])


@pytest.mark.parametrize("rate", [1.0, -1.0], ids=["moving-up", "moving-down"])
def test_start_on_a_level_hysteresis(engine, rate):
    sysm = scalar_linear_system({"m0": rate, "m1": rate, "m2": rate})
    sup = sv.HysteresisSupervisor(PART3)
    res = sv.simulate(sysm, sup, [1.0], (0.0, 1.0), engine=engine, **TIGHT)
    assert res.initial_interval == 1
    assert res.interval[0] == 1
    # up: the next event is Δ2 = 2 (t = ln 2); down: χ0 = 0.5 (t = ln 2) -- no switch at t0
    assert len(res.switches) == 1
    assert res.switches.t[0] == pytest.approx(math.log(2.0), abs=1e-9)
    assert (res.switches.from_interval[0], res.switches.to_interval[0]) == ((1, 2) if rate > 0 else (1, 0))
    assert_log_ok(res, sup)


@pytest.mark.parametrize("rate", [1.0, -1.0], ids=["moving-up", "moving-down"])
def test_start_on_a_level_dwell_time(engine, rate):
    sysm = scalar_linear_system({"m0": rate, "m1": rate, "m2": rate})
    sup = sv.DwellTimeSupervisor(PART3, dwell=0.1)
    res = sv.simulate(sysm, sup, [1.0], (0.0, 1.0), engine=engine, **TIGHT)
    assert res.initial_interval == 1
    # after the dwell s = e^{±0.1} is in interval 1's own band / the hysteresis set of 0: no switch
    # then; the next band reached is [2, ∞) (up) or [0, 0.5) (down), both at t = ln 2
    assert len(res.switches) == 1
    assert res.switches.t[0] == pytest.approx(math.log(2.0), abs=1e-9)
    assert res.switches.to_interval[0] == (2 if rate > 0 else 0)
    assert_log_ok(res, sup)


def test_start_at_zero_and_on_the_top_level(engine):
    sysm = scalar_linear_system({"m0": -1.0, "m1": -1.0, "m2": -1.0})
    sup = sv.HysteresisSupervisor(PART3)
    res = sv.simulate(sysm, sup, [0.0], (0.0, 1.0), engine=engine, **TIGHT)
    assert res.initial_interval == 0 and len(res.switches) == 0
    res = sv.simulate(sysm, sup, [-2.0], (0.0, 1.0), engine=engine, **TIGHT)  # s = |x| = Δ2
    assert res.initial_interval == 2
    assert res.switches.t[0] == pytest.approx(math.log(2.0 / 1.5), abs=1e-9)  # falls below χ1 = 1.5
    assert_log_ok(res, sup)


# --------------------------------------------------------------------------------------------
# 4. tangential touch: no switch; a tiny overshoot: exactly one
# --------------------------------------------------------------------------------------------


def _touch_output(eps):
    # with x(t) = t: y = 1 + eps - (t - 2)^2.  For eps = 0, y <= 1 holds exactly in floating point.
    def out(x):
        return np.array([1.0 + eps - (x[0] - 2.0) ** 2])

    return out


def _dip_output(eps):
    # with x(t) = t: y = 0.5 - eps + (t - 2)^2 >= 0.5 - eps
    def out(x):
        return np.array([0.5 - eps + (x[0] - 2.0) ** 2])

    return out


PART4 = sv.Partition([1.0], ["a", "b"], entry=[0.5])


def test_tangential_touch_from_below_is_no_switch(engine):
    sysm = same_flow_system(constant(1.0), _touch_output(0.0), names=("a", "b"))
    sup = sv.HysteresisSupervisor(PART4)
    for kw in (dict(), dict(max_step=1e-3)):
        res = sv.simulate(sysm, sup, [1.0], (1.0, 2.5), engine=engine, **kw, **TIGHT)
        assert res.status is sv.Status.COMPLETED
        assert len(res.switches) == 0
        assert res.metrics["peak_y"] <= 1.0


def test_tangential_touch_from_above_is_no_switch(engine):
    sysm = same_flow_system(constant(1.0), _dip_output(0.0), names=("a", "b"))
    sup = sv.HysteresisSupervisor(PART4)
    res = sv.simulate(sysm, sup, [1.0], (1.0, 2.5), engine=engine, **TIGHT)
    assert res.initial_interval == 1
    assert res.status is sv.Status.COMPLETED
    assert len(res.switches) == 0


@pytest.mark.parametrize("eps", [1e-12, 1e-9, 1e-6, 1e-3])
def test_tiny_overshoot_is_exactly_one_switch(engine, eps):
    # y = 1 + eps - (t - 2)^2 exceeds Δ1 = 1 on (2 - √eps, 2 + √eps) only: narrower than the
    # spacing of the interior sample points of the (long) steps of the flow x' = 1.
    sysm = same_flow_system(constant(1.0), _touch_output(eps), names=("a", "b"))
    sup = sv.HysteresisSupervisor(PART4)
    res = sv.simulate(sysm, sup, [1.0], (1.0, 2.5), engine=engine, **TIGHT)
    assert res.status is sv.Status.COMPLETED
    assert len(res.switches) == 1
    assert res.switches.t[0] == pytest.approx(2.0 - math.sqrt(eps), abs=1e-8)
    assert (res.switches.from_interval[0], res.switches.to_interval[0]) == (0, 1)
    assert_log_ok(res, sup)


@pytest.mark.parametrize("eps", [1e-12, 1e-6])
def test_tiny_undershoot_of_an_entry_level_is_exactly_one_switch(engine, eps):
    sysm = same_flow_system(constant(1.0), _dip_output(eps), names=("a", "b"))
    sup = sv.HysteresisSupervisor(PART4)
    res = sv.simulate(sysm, sup, [1.0], (1.0, 2.5), engine=engine, **TIGHT)
    assert res.initial_interval == 1
    assert len(res.switches) == 1
    assert res.switches.t[0] == pytest.approx(2.0 - math.sqrt(eps), abs=1e-8)
    assert res.switches.to_interval[0] == 0
    assert_log_ok(res, sup)


# --------------------------------------------------------------------------------------------
# 5. a flat odd root: s - level ∝ (t - t*)^3
# --------------------------------------------------------------------------------------------

K5, TSTAR = 4.0, 0.5


def _cubic_up(x):
    return np.array([1.0 + K5 * (x[0] - TSTAR) ** 3])  # 0.5 at t = 0, crosses Δ1 = 1 at t* = 0.5


def _cubic_down(x):
    return np.array([0.5 - K5 * (x[0] - TSTAR) ** 3])  # 1 (= Δ1) at t = 0, crosses χ0 = 0.5 at t*


def test_flat_odd_root(engine):
    # In floating point, s == level on |t - t*| < (ulp(level)/k)^(1/3): that is the best any
    # root finder can do, and it is the tolerance here.
    tol = 2.0 * (4 * np.finfo(float).eps / K5) ** (1.0 / 3.0)
    for out, q0, q1 in ((_cubic_up, 0, 1), (_cubic_down, 1, 0)):
        sysm = same_flow_system(constant(1.0), out, names=("a", "b"))
        sup = sv.HysteresisSupervisor(PART4)
        res = sv.simulate(sysm, sup, [0.0], (0.0, 1.0), engine=engine, **TIGHT)
        assert res.initial_interval == q0
        assert len(res.switches) == 1
        assert abs(res.switches.t[0] - TSTAR) <= tol
        assert res.switches.to_interval[0] == q1
        assert_log_ok(res, sup)


# --------------------------------------------------------------------------------------------
# 6. events at the same instant: each handled once, in the documented order
# --------------------------------------------------------------------------------------------


def test_dwell_end_at_the_instant_of_a_crossing(engine):
    # x = t/8 reaches Δ1 = 1/4 at t = 2, exactly when the first dwell (T = 2 from t0) ends.
    # Order: the dwell ends, s is in the band [Δ1, χ1) -> one switch at t = 2, no second one.
    sysm = same_flow_system(constant(0.125), identity, names=("a", "b", "c"))
    sup = sv.DwellTimeSupervisor(sv.Partition([0.25, 4.0], ["a", "b", "c"], entry=[0.125, 2.0]), dwell=2.0)
    runs = [sv.simulate(sysm, sup, [0.0], (0.0, 6.0), engine=engine, **TIGHT) for _ in range(2)]
    res = runs[0]
    assert len(res.switches) == 1
    assert abs(res.switches.t[0] - 2.0) <= 1e-12
    assert (res.switches.from_interval[0], res.switches.to_interval[0]) == (0, 1)
    assert_log_ok(res, sup)
    # deterministic: the same run twice gives bit-identical logs
    np.testing.assert_array_equal(runs[0].switches.t, runs[1].switches.t)
    np.testing.assert_array_equal(runs[0].s, runs[1].s)


def test_dwell_end_crossing_and_metric_window_at_one_instant(engine):
    # the dwell T = 9, the crossing of Δ1 = 9/8 by x = t/8 and the start of the J_a window all at t = 9
    sysm = same_flow_system(constant(0.125), identity, names=("a", "b"))
    sup = sv.DwellTimeSupervisor(sv.Partition([1.125], ["a", "b"], entry=[0.5]), dwell=9.0)
    res = sv.simulate(sysm, sup, [0.0], (0.0, 10.0), engine=engine, t_eval=[0.0, 9.0, 10.0], **TIGHT)
    assert len(res.switches) == 1
    assert abs(res.switches.t[0] - 9.0) <= 1e-12
    assert list(res.interval) == [0, 1, 1]
    assert res.metrics["J_a"] == pytest.approx(271.0 / 192.0, rel=1e-10)
    assert_log_ok(res, sup)


def test_crossing_at_the_end_of_the_horizon(engine):
    # x = t/8 reaches Δ1 = 10/8 exactly at t1 = 10: at most one switch, at t1, and no sample twice
    sysm = same_flow_system(constant(0.125), identity, names=("a", "b"))
    sup = sv.HysteresisSupervisor(sv.Partition([1.25], ["a", "b"], entry=0.5))
    res = sv.simulate(sysm, sup, [0.0], (0.0, 10.0), engine=engine, n_samples=11, **TIGHT)
    assert res.status is sv.Status.COMPLETED
    assert len(res.switches) <= 1
    if len(res.switches):
        assert abs(res.switches.t[0] - 10.0) <= 1e-12
    np.testing.assert_array_equal(res.t, np.linspace(0.0, 10.0, 11))
    assert_log_ok(res, sup)


# --------------------------------------------------------------------------------------------
# 7. no immediate re-trigger right after a switch
# --------------------------------------------------------------------------------------------


def test_new_mode_holds_s_on_the_level(engine):
    # x' = 1 until Δ1 = 1 (t = 0.5), then x' = 0: s stays on the level; χ0 is the double just below 1
    sysm = sv.SwitchedSystem({"a": sv.Mode(constant(1.0)), "b": sv.Mode(constant(0.0))}, output=identity,
                             n_state=1)
    sup = sv.HysteresisSupervisor(sv.Partition([1.0], ["a", "b"], entry=[float(np.nextafter(1.0, 0.0))]))
    res = sv.simulate(sysm, sup, [0.5], (0.0, 2.0), engine=engine, **TIGHT)
    assert res.status is sv.Status.COMPLETED
    assert len(res.switches) == 1
    assert res.switches.t[0] == pytest.approx(0.5, abs=1e-12)
    assert np.all(res.interval[res.t > 0.5] == 1)
    assert_log_ok(res, sup)


def test_zero_dwell_interval_entered_on_its_band_edge(engine):
    # dwell [T0 = 0, T1 = 0.5]: x' = -x in interval 1 from 1.2; below χ0 = 0.6 at t = ln 2 -> interval 0,
    # whose dwell is zero and whose mode holds s (x' = 0) just below χ0: exactly one switch.
    sysm = sv.SwitchedSystem({"a": sv.Mode(constant(0.0)), "b": sv.Mode(lambda t, x, d: -x)}, output=identity,
                             n_state=1)
    sup = sv.DwellTimeSupervisor(sv.Partition([1.0], ["a", "b"], entry=[0.6]), dwell=[0.0, 0.5])
    res = sv.simulate(sysm, sup, [1.2], (0.0, 3.0), engine=engine, **TIGHT)
    assert len(res.switches) == 1
    assert res.switches.t[0] == pytest.approx(math.log(2.0), abs=1e-9)
    assert_log_ok(res, sup)


def test_guard_at_zero_that_s_touches_and_stays_on(engine):
    # χ0 = Δ0 = 0: the guard "s < 0" of interval 1 can never fire, even when s reaches 0 and stays
    sysm = sv.SwitchedSystem({"a": sv.Mode(constant(0.0)), "b": sv.Mode(lambda t, x, d: -x)}, output=identity,
                             n_state=1)
    sup = sv.HysteresisSupervisor(sv.Partition([1.0], ["a", "b"], entry=[0.0]))
    res = sv.simulate(sysm, sup, [1.0], (0.0, 50.0), engine=engine, **TIGHT)
    assert res.status is sv.Status.COMPLETED and len(res.switches) == 0
    res = sv.simulate(sysm, sup, [0.0], (0.0, 1.0), engine=engine, **TIGHT)  # starts in interval 0, s ≡ 0
    assert res.status is sv.Status.COMPLETED and len(res.switches) == 0


def test_one_ulp_hysteresis_never_fires_twice_at_one_instant(engine):
    # χ0 one ulp below Δ1 and modes pushing s across it: a Zeno relay.  Every switch is a real
    # crossing: times strictly increasing, alternating targets, the limit ends the run.
    sysm = sv.SwitchedSystem({"up": sv.Mode(constant(1.0)), "down": sv.Mode(constant(-1.0))}, output=identity,
                             n_state=1)
    sup = sv.HysteresisSupervisor(sv.Partition([1.0], ["up", "down"], entry=[float(np.nextafter(1.0, 0.0))]))
    res = sv.simulate(sysm, sup, [0.5], (0.0, 1.0), engine=engine, max_switches=50, **TIGHT)
    assert res.status is sv.Status.MAX_SWITCHES
    assert len(res.switches) == 50
    assert res.switches.t[0] == pytest.approx(0.5, abs=1e-12)
    assert list(res.switches.to_interval) == [1, 0] * 25
    assert_log_ok(res, sup)


# --------------------------------------------------------------------------------------------
# 8. guard values of order 1e-300
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("planar", [False, True], ids=["scalar", "planar"])
def test_levels_of_order_1e_300(engine, planar):
    # x' = ±x, Δ1 = 1e-300, χ0 = 0.5e-300, |x0| = 2e-301: up at ln 5, then every ln 2.
    n = 2 if planar else 1
    sysm = sv.SwitchedSystem({"up": sv.Mode(lambda t, x, d: x), "down": sv.Mode(lambda t, x, d: -x)},
                             output=identity, n_state=n)
    sup = sv.HysteresisSupervisor(sv.Partition([1e-300], ["up", "down"], entry=[0.5e-300]))
    x0 = [0.6 * 2e-301, 0.8 * 2e-301] if planar else [2e-301]
    res = sv.simulate(sysm, sup, x0, (0.0, 3.0), engine=engine, rtol=1e-10, atol=1e-315, n_samples=31)
    ref = [math.log(5.0), math.log(5.0) + math.log(2.0), math.log(5.0) + 2 * math.log(2.0)]
    assert res.status is sv.Status.COMPLETED
    assert len(res.switches) == 3
    np.testing.assert_allclose(res.switches.t, ref, rtol=0, atol=1e-8)
    np.testing.assert_allclose(res.switches.s, [1e-300, 0.5e-300, 1e-300], rtol=1e-9)
    # the sampled output norm is |x| too (no underflow in the samples either)
    np.testing.assert_allclose(res.s, np.sqrt(np.sum((res.x * 1e300) ** 2, axis=1)) * 1e-300, rtol=1e-12)
    assert_log_ok(res, sup)


# --------------------------------------------------------------------------------------------
# 9. chattering: entry levels 1 - 1e-12 of the levels, a noisy disturbance
# --------------------------------------------------------------------------------------------


def _noise(t):
    return np.array([0.3 * math.sin(37.0 * t) + 0.2 * math.sin(91.0 * t + 1.0) + 0.1 * math.sin(253.0 * t + 2.0)])


def _up(t, x, d):
    return x + d


def _down(t, x, d):
    return -x + d


def _chatter_system():
    return sv.SwitchedSystem({"up": sv.Mode(_up), "down": sv.Mode(_down)}, output=identity, n_state=1,
                             disturbance=_noise)


CHATTER_PART = sv.Partition([1.0, 2.0], ["up", "down", "down"], entry=[1.0 - 1e-12, 2.0 * (1.0 - 1e-12)])


def test_chattering_without_dwell_ends_with_max_switches_and_keeps_the_partial_result(engine):
    sup = sv.HysteresisSupervisor(CHATTER_PART)
    res = sv.simulate(_chatter_system(), sup, [0.5], (0.0, 3.0), engine=engine, max_switches=200, **TIGHT)
    assert res.status is sv.Status.MAX_SWITCHES
    assert len(res.switches) == 200
    assert res.metrics["n_switches"] == 200
    t_final = res.metrics["t_final"]
    assert 0.0 < t_final < 3.0
    assert res.switches.t[-1] <= t_final
    # the partial result is kept: samples up to the end of the run, all finite
    assert res.t.size >= 2 and res.t[-1] <= t_final and np.all(np.isfinite(res.x))
    # the chattering is at Δ1 = 1: the first switch is where x(t) first reaches 1 (s rises from 0.5)
    assert np.all(np.abs(res.switches.s - 1.0) <= 1e-9)
    assert_log_ok(res, sup)


def test_chattering_with_dwell_every_gap_at_least_the_dwell(engine):
    tau = 0.05
    sup = sv.DwellTimeSupervisor(CHATTER_PART, dwell=tau)
    res = sv.simulate(_chatter_system(), sup, [0.5], (0.0, 3.0), engine=engine, max_switches=200, **TIGHT)
    assert res.status is sv.Status.COMPLETED
    assert len(res.switches) > 10
    gaps = np.diff(np.concatenate([[0.0], res.switches.t]))
    assert gaps.min() >= tau * (1 - 1e-9)
    assert res.metrics["min_gap"] >= tau * (1 - 1e-9)
    assert_log_ok(res, sup)
