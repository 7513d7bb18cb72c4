"""Every scipy method drives the hybrid loop, including the implicit ones for stiff modes."""

from __future__ import annotations

import math

import numpy as np
import pytest

import supervisory as sv


@pytest.mark.parametrize("method,tol", [("RK23", 1e-6), ("RK45", 1e-8), ("DOP853", 1e-9), ("Radau", 1e-7),
                                        ("BDF", 1e-5), ("LSODA", 1e-5)])
def test_relay_switch_times_for_each_method(method, tol):
    modes = {"up": sv.Mode(lambda t, x, d: 1.0 * x), "down": sv.Mode(lambda t, x, d: -2.0 * x)}
    sysm = sv.SwitchedSystem(modes, output=lambda x: x, n_state=1)
    sup = sv.HysteresisSupervisor(sv.Partition([1.0], ["up", "down"], entry=[0.5]))
    res = sv.simulate(sysm, sup, [0.2], (0.0, 4.0), method=method, rtol=1e-11, atol=1e-13)
    # closed form: up from 0.2 to 1 (ln 5), then alternately down to 0.5 (ln 2 / 2) and up to 1 (ln 2)
    expect = [math.log(5.0)]
    while True:
        nxt = expect[-1] + (math.log(2.0) / 2 if len(expect) % 2 else math.log(2.0))
        if nxt > 4.0:
            break
        expect.append(nxt)
    assert len(res.switches) == len(expect)
    np.testing.assert_allclose(res.switches.t, expect, rtol=0, atol=tol)
    assert sv.check_switch_log(res, sup).ok


def test_stiff_mode_with_bdf():
    # a stiff fast mode (rate -1e4 towards a moving target) switched by a hysteresis supervisor
    def stiff(t, x, d):
        return np.array([-1e4 * (x[0] - 2.0 * math.cos(t)), -x[1]])

    def grow(t, x, d):
        return np.array([0.0, 1.0 * x[1]])

    sysm = sv.SwitchedSystem({"stiff": sv.Mode(stiff), "grow": sv.Mode(grow)}, output=lambda x: x[1:], n_state=2)
    sup = sv.HysteresisSupervisor(sv.Partition([1.0], ["grow", "stiff"], entry=[0.5]))
    res = sv.simulate(sysm, sup, [2.0, 0.2], (0.0, 3.0), method="BDF", rtol=1e-9, atol=1e-11)
    assert res.status is sv.Status.COMPLETED
    assert res.switches.t[0] == pytest.approx(math.log(5.0), abs=1e-5)
    assert res.switches.t[1] == pytest.approx(math.log(5.0) + math.log(2.0), abs=1e-5)
    assert sv.check_switch_log(res, sup).ok
