"""Switch times against closed forms for scalar linear modes x' = a_q x (both supervisors).

With ``x(t) = x_j exp(a (t - t_j))`` the time to go from ``|x_j|`` to a level ``L``
is ``ln(L / |x_j|) / a``: every switch time of a run is known in closed form, so
the reference is computed here, independently of the engine.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import supervisory as sv

TOL = dict(rtol=1e-11, atol=1e-13)


def scalar_system(rates: dict[str, float]) -> sv.SwitchedSystem:
    modes = {name: sv.Mode(lambda t, x, d, a=a: a * x) for name, a in rates.items()}
    return sv.SwitchedSystem(modes, output=lambda x: x, n_state=1)


def hysteresis_reference(x0, rates_by_interval, levels, entry, t_end):
    """Closed-form switch times of the hysteresis supervisor for x' = a_q x (scalar, x0 > 0)."""
    lv = [0.0, *levels]
    M = len(levels)
    s = x0
    q = max(k for k in range(M + 1) if s >= lv[k])
    t = 0.0
    out = []
    while True:
        a = rates_by_interval[q]
        if a > 0 and q < M:
            target, nq = lv[q + 1], q + 1
        elif a < 0 and q > 0:
            target, nq = entry[q - 1], q - 1
        else:
            return out
        dt = math.log(target / s) / a
        if t + dt > t_end:
            return out
        t += dt
        s = target
        out.append((t, q, nq))
        q = nq


def test_hysteresis_relay_times_match_closed_form():
    # grow in interval 0, decay in interval 1: a relay between χ_0 = 0.5 and Δ_1 = 1
    sysm = scalar_system({"up": 1.0, "down": -2.0})
    part = sv.Partition([1.0, 3.0], ["up", "down", "down"], entry=[0.5, 2.0])
    sup = sv.HysteresisSupervisor(part)
    res = sv.simulate(sysm, sup, [0.2], (0.0, 10.0), **TOL)
    ref = hysteresis_reference(0.2, [1.0, -2.0, -2.0], [1.0, 3.0], [0.5, 2.0], 10.0)
    assert res.status is sv.Status.COMPLETED
    assert len(res.switches) == len(ref) > 10
    np.testing.assert_allclose(res.switches.t, [r[0] for r in ref], rtol=0, atol=1e-9)
    assert list(res.switches.from_interval) == [r[1] for r in ref]
    assert list(res.switches.to_interval) == [r[2] for r in ref]
    assert sv.check_switch_log(res, sup).ok


def test_hysteresis_climbs_through_intervals():
    # always growing: crosses Δ_1, Δ_2, Δ_3 at ln(Δ_k / x0)
    sysm = scalar_system({"g": 0.7})
    part = sv.Partition([1.0, 2.0, 4.0], ["g", "g", "g", "g"], entry=0.9)
    sup = sv.HysteresisSupervisor(part)
    res = sv.simulate(sysm, sup, [0.5], (0.0, 5.0), **TOL)
    expect = [math.log(L / 0.5) / 0.7 for L in (1.0, 2.0, 4.0)]
    np.testing.assert_allclose(res.switches.t, expect, rtol=0, atol=1e-9)
    assert list(res.switches.to_interval) == [1, 2, 3]
    assert sv.check_switch_log(res, sup).ok


def test_hysteresis_descends_at_entry_levels():
    sysm = scalar_system({"d": -1.3})
    part = sv.Partition([1.0, 2.0], ["d", "d", "d"], entry=[0.6, 1.5])
    sup = sv.HysteresisSupervisor(part)
    res = sv.simulate(sysm, sup, [3.0], (0.0, 4.0), **TOL)
    # starts in interval 2 (s = 3 >= Δ_2); falls below χ_1 = 1.5, then below χ_0 = 0.6
    expect = [math.log(1.5 / 3.0) / -1.3, math.log(0.6 / 3.0) / -1.3]
    assert res.initial_interval == 2
    np.testing.assert_allclose(res.switches.t, expect, rtol=0, atol=1e-9)
    assert list(res.switches.to_interval) == [1, 0]
    assert sv.check_switch_log(res, sup).ok


def test_dwell_switch_on_band_entry_after_dwell():
    # short dwell: the switch happens when s enters the band of interval 0, i.e. falls below χ_0
    sysm = scalar_system({"slow": -0.5, "fast": -3.0})
    part = sv.Partition([1.0], ["slow", "fast"], entry=[0.4])
    sup = sv.DwellTimeSupervisor(part, dwell=0.05)
    res = sv.simulate(sysm, sup, [2.0], (0.0, 3.0), **TOL)
    expect = math.log(0.4 / 2.0) / -3.0
    assert len(res.switches) == 1
    assert res.switches.t[0] == pytest.approx(expect, abs=1e-9)
    assert res.switches.to_interval[0] == 0
    assert sv.check_switch_log(res, sup).ok


def test_dwell_long_enough_that_switch_happens_at_end_of_dwell():
    # the dwell (1.2) ends after s has already entered the band [0, χ_0): switch exactly at t0 + T
    sysm = scalar_system({"slow": -0.5, "fast": -3.0})
    part = sv.Partition([1.0], ["slow", "fast"], entry=[0.4])
    sup = sv.DwellTimeSupervisor(part, dwell=1.2)
    res = sv.simulate(sysm, sup, [2.0], (0.0, 3.0), **TOL)
    assert math.log(0.4 / 2.0) / -3.0 < 1.2  # the band was entered during the dwell
    assert len(res.switches) == 1
    assert res.switches.t[0] == pytest.approx(1.2, abs=1e-9)
    assert res.switches.s[0] == pytest.approx(2.0 * math.exp(-3.0 * 1.2), rel=1e-8)
    assert sv.check_switch_log(res, sup).ok


def test_dwell_chain_with_per_interval_dwell_times():
    # interval 1 grows for its dwell, then must leave it upwards; each dwell ends before the band is reached
    sysm = scalar_system({"grow": 1.0, "shrink": -1.0})
    part = sv.Partition([1.0, 2.0], ["grow", "grow", "shrink"], entry=[0.5, 1.5])
    dwell = [0.0, 0.1, 0.2]
    sup = sv.DwellTimeSupervisor(part, dwell=dwell)
    res = sv.simulate(sysm, sup, [0.25], (0.0, 3.0), **TOL)
    # x = 0.25 e^t: reaches Δ_1 = 1 at ln 4 (band of interval 1 is [1, 1.5): entered from below);
    # then dwell 0.1 in interval 1 (s still in band 1); rises to Δ_2 = 2 at ln 8 -> interval 2;
    # dwell 0.2, then shrink: leaves into band 1 when s < χ_1 = 1.5 at ln8 + ln(2/1.5)
    t1 = math.log(4.0)
    t2 = math.log(8.0)
    t3 = t2 + math.log(2.0 / 1.5)
    assert list(res.switches.to_interval[:3]) == [1, 2, 1]
    np.testing.assert_allclose(res.switches.t[:3], [t1, t2, t3], rtol=0, atol=1e-9)
    assert sv.check_switch_log(res, sup).ok


def test_dwell_callable_is_used_per_switch():
    sysm = scalar_system({"slow": -0.5, "fast": -3.0})
    part = sv.Partition([1.0], ["slow", "fast"], entry=[0.4])
    calls = []

    def T(q, s):
        calls.append((q, s))
        return 0.3 * s  # output-dependent dwell: T_1(2.0) = 0.6

    sup = sv.DwellTimeSupervisor(part, dwell=T)
    res = sv.simulate(sysm, sup, [2.0], (0.0, 3.0), **TOL)
    # band [0, 0.4) entered at ln(5)/3 = 0.536 < T_1(2) = 0.6: switch at the end of the dwell
    assert res.switches.t[0] == pytest.approx(0.6, abs=1e-9)
    assert sv.check_switch_log(res, sup).ok
    assert (1, 2.0) in calls


def test_fixed_mode_never_switches():
    sysm = scalar_system({"a": -1.0, "b": 2.0})
    res = sv.simulate(sysm, sv.FixedMode("b"), [1.0], (0.0, 1.0), **TOL)
    assert len(res.switches) == 0
    assert res.x[-1, 0] == pytest.approx(math.exp(2.0), rel=1e-9)
    assert sv.check_switch_log(res, sv.FixedMode("b")).ok


# --- empty entry bands (χ_q = Δ_q): such an interval can never be entered -----------------------

def _grow_decay():
    def grow(t, x, d):
        return (1.0 * x[0],)

    def decay(t, x, d):
        return (-1.0 * x[0],)

    def out(x):
        return (x[0],)

    return sv.SwitchedSystem({"g": sv.Mode(grow), "d": sv.Mode(decay)}, output=out, n_state=1)


def test_empty_band_is_never_entered_by_the_dwell_supervisor(engine):
    sysm = _grow_decay()
    # band of interval 1 is empty: χ_1 = Δ_1 = 1
    part = sv.Partition([1.0, 2.0, 4.0], ["g", "g", "g", "g"], entry=[0.5, 1.0, 3.0])
    sup = sv.DwellTimeSupervisor(part, dwell=0.01)
    res = sv.simulate(sysm, sup, [0.5], (0.0, 2.5), engine=engine, **TOL)
    # rising from 0.5: passes Δ_1 = 1 (empty band 1), switches on entering band 2 at Δ_2 = 2, then band 3
    np.testing.assert_allclose(res.switches.t, [math.log(4.0), math.log(8.0)], rtol=0, atol=1e-9)
    assert list(res.switches.to_interval) == [2, 3]
    assert sv.check_switch_log(res, sup).ok
    part_d = sv.Partition([1.0, 2.0, 4.0], ["d", "d", "d", "d"], entry=[0.5, 1.0, 3.0])
    sup_d = sv.DwellTimeSupervisor(part_d, dwell=0.01)
    res = sv.simulate(sysm, sup_d, [5.0], (0.0, 3.0), engine=engine, **TOL)
    # falling from 5: below χ_2 = 3 into band 2, then past the empty band 1 down to χ_0 = 0.5
    np.testing.assert_allclose(res.switches.t, [math.log(5.0 / 3.0), math.log(10.0)], rtol=0, atol=1e-9)
    assert list(res.switches.to_interval) == [2, 0]
    assert sv.check_switch_log(res, sup_d).ok


def test_empty_band_switches_off_the_hysteresis_guard(engine):
    sysm = _grow_decay()
    part = sv.Partition([1.0, 2.0], ["g", "g", "g"], entry=[0.5, 1.0])  # band 1 empty
    sup = sv.HysteresisSupervisor(part)
    res = sv.simulate(sysm, sup, [0.5], (0.0, 2.0), engine=engine, **TOL)
    # eq. (7) only looks at the adjacent bands; band 1 can never hold s: no switch at all
    assert len(res.switches) == 0
    assert res.x[-1, 0] == pytest.approx(0.5 * math.exp(2.0), rel=1e-9)
    assert sv.check_switch_log(res, sup).ok
