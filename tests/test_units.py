"""Unit tests: Partition, supervisor logic, the switch-log checker (it must catch forged logs)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import supervisory as sv
from supervisory.engine import logic


def test_partition_levels_entry_ratio_and_lookup():
    p = sv.Partition([0.1, 1.0, 5.0], ["a", "b", "c", "a"], entry=0.9)
    assert p.levels == (0.0, 0.1, 1.0, 5.0)
    assert p.entry == pytest.approx((0.09, 0.9, 4.5))
    assert p.M == 3
    # intervals closed on the left
    assert [p.interval_of(s) for s in (0.0, 0.05, 0.1, 0.99, 1.0, 5.0, 1e9)] == [0, 0, 1, 1, 2, 3, 3]
    # bands [Δ_q, χ_q) and the hysteresis set
    assert [p.band_of(s) for s in (0.05, 0.095, 0.1, 0.95, 1.0, 4.6, 5.0)] == [0, -1, 1, -1, 2, -1, 3]


def test_partition_ratio_clipped_to_lower_level():
    # r·Δ_{q+1} below Δ_q is lifted to Δ_q (empty band), keeping Δ_q <= χ_q
    p = sv.Partition([1.0, 1.05], ["a", "b", "c"], entry=0.5)
    assert p.entry == (0.5, 1.0)


def test_partition_leading_zero_accepted():
    assert sv.Partition([0.0, 1.0], ["a", "b"], entry=[0.5]).levels == (0.0, 1.0)


def test_logic_matches_partition():
    p = sv.Partition([0.1, 1.0, 5.0], ["a", "b", "c", "a"], entry=[0.05, 0.5, 4.0])
    lv, en = p.as_arrays()
    for s in np.linspace(0, 7, 141):
        assert logic.interval_of(lv, s) == p.interval_of(s)
        assert logic.band_of(lv, en, s) == p.band_of(s)
    assert logic.hysteresis_guards(lv, en, 0) == (-math.inf, -1, 0.1, 1)
    assert logic.hysteresis_guards(lv, en, 2) == (0.5, 1, 5.0, 3)
    assert logic.hysteresis_guards(lv, en, 3) == (4.0, 2, math.inf, -1)
    # dwell guards: inside [χ_{q-1}, Δ_{q+1}) as hysteresis; elsewhere the neighbouring bands of s's cell
    assert logic.dwell_guards(lv, en, 1, 0.3) == (0.05, 0, 1.0, 2)
    assert logic.dwell_guards(lv, en, 0, 4.5) == (4.0, 2, 5.0, 3)
    assert logic.dwell_guards(lv, en, 3, 0.7) == (0.5, 1, 1.0, 2)


def test_first_crossing_uses_strict_comparisons():
    s = np.array([1.0, 1.0, 1.0 + 1e-300 * 0, 1.0])
    assert logic.first_crossing(s, 0.5, 1.0) == (-1, 0)  # touching hi is no crossing
    assert logic.first_crossing(np.array([0.0, 1e-300, 2e-300]), -1.0, 1e-300) == (2, 1)
    assert logic.first_crossing(np.array([2e-300, 1e-300, 0.0]), 1e-300, 1.0) == (2, -1)


def _relay():
    modes = {"up": sv.Mode(lambda t, x, d: 1.0 * x), "down": sv.Mode(lambda t, x, d: -1.0 * x)}
    sysm = sv.SwitchedSystem(modes, output=lambda x: x, n_state=1)
    part = sv.Partition([1.0], ["up", "down"], entry=[0.5])
    return sysm, part


def _forge(res, **changes):
    log = dataclasses.replace(res.switches, **changes)
    return dataclasses.replace(res, switches=log)


def test_checker_accepts_real_hysteresis_run_and_rejects_forgeries():
    sysm, part = _relay()
    sup = sv.HysteresisSupervisor(part)
    res = sv.simulate(sysm, sup, [0.9], (0.0, 3.0), rtol=1e-10, atol=1e-12)
    assert sv.check_switch_log(res, sup).ok
    # a switch time moved off the guard: the samples then contradict the labels
    t = res.switches.t.copy()
    t[1] += 0.2
    assert not sv.check_switch_log(_forge(res, t=t), sup).ok
    # a switch recorded at the wrong level
    s = res.switches.s.copy()
    s[0] = 0.8
    bad = sv.check_switch_log(_forge(res, s=s), sup)
    assert not bad.ok and any("guard level" in v for v in bad.violations)
    # duplicate timestamps
    t = res.switches.t.copy()
    t[2] = t[1]
    assert not sv.check_switch_log(_forge(res, t=t), sup).ok


def test_checker_rejects_non_adjacent_hysteresis_switch():
    modes = {"g": sv.Mode(lambda t, x, d: 1.0 * x)}
    sysm = sv.SwitchedSystem(modes, output=lambda x: x, n_state=1)
    part = sv.Partition([1.0, 2.0], ["g", "g", "g"], entry=0.9)
    sup = sv.HysteresisSupervisor(part)
    res = sv.simulate(sysm, sup, [0.5], (0.0, 2.0))
    assert sv.check_switch_log(res, sup).ok
    to = res.switches.to_interval.copy()
    to[0] = 2
    bad = sv.check_switch_log(_forge(res, to_interval=to), sup)
    assert not bad.ok and any("non-adjacent" in v for v in bad.violations)


def test_checker_rejects_dwell_violation():
    sysm, part = _relay()
    sup = sv.DwellTimeSupervisor(part, dwell=0.3)
    res = sv.simulate(sysm, sup, [0.9], (0.0, 3.0), rtol=1e-10, atol=1e-12)
    assert sv.check_switch_log(res, sup).ok and len(res.switches) > 3
    # the same log judged against a longer dwell time is wrong
    longer = sv.DwellTimeSupervisor(part, dwell=1.0)
    bad = sv.check_switch_log(res, longer)
    assert not bad.ok and any("before the dwell" in v for v in bad.violations)


def test_checker_rejects_switches_under_fixed_mode():
    sysm, part = _relay()
    res = sv.simulate(sysm, sv.HysteresisSupervisor(part), [0.9], (0.0, 3.0))
    assert not sv.check_switch_log(res, sv.FixedMode("up")).ok


def test_result_is_frozen_and_summarises():
    sysm, part = _relay()
    res = sv.simulate(sysm, sv.HysteresisSupervisor(part), [0.9], (0.0, 1.0), n_samples=11)
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.status = sv.Status.BLOW_UP  # type: ignore[misc]
    summ = res.summary()
    assert summ["status"] == "completed" and summ["n_switches"] == len(res.switches)
    assert res.t.shape == (11,) and res.x.shape == (11, 1) and res.y.shape == (11, 1)
    assert len(res.mode) == 11
    assert res.n_rhs > res.n_steps > 0


def test_closed_loop_builds_a_mode_with_control():
    m = sv.closed_loop(lambda t, x, u, d: -x + u, lambda t, x: np.array([2.0 * x[0]]))
    assert m.control is not None
    np.testing.assert_allclose(m.rhs(0.0, np.array([1.0]), np.zeros(0)), [1.0])


def test_import_is_light():
    import subprocess
    import sys

    code = "import sys, supervisory; print(any(m in sys.modules for m in ('matplotlib', 'numba', 'dask', 'cvxpy')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
