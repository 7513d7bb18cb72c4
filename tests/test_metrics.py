"""Metrics against closed forms: J_e, J_a, J_u (Section 5.2), peaks, settling time, switch statistics."""

from __future__ import annotations

import math

import numpy as np
import pytest

import supervisory as sv


def decay_system(k=2.0):
    mode = sv.closed_loop(lambda t, x, u, d: u, lambda t, x: -k * x)
    return sv.SwitchedSystem({"p": mode}, output=lambda x: x, n_state=1)


@pytest.mark.parametrize("T", [1.0, 5.0])
def test_functionals_closed_form(T):
    k = 2.0
    res = sv.simulate(decay_system(k), sv.FixedMode("p"), [1.5], (0.0, T), rtol=1e-11, atol=1e-13, settle_level=0.1)
    x0 = 1.5
    I = lambda a, b: x0**2 * (math.exp(-2 * k * a) - math.exp(-2 * k * b)) / (2 * k)  # noqa: E731
    m = res.metrics
    assert m["J_e"] == pytest.approx(I(0, T) / T, rel=1e-9)
    assert m["J_a"] == pytest.approx(I(0.9 * T, T) / (0.1 * T), rel=1e-8)
    assert m["J_u"] == pytest.approx(k**2 * I(0, T) / T, rel=1e-9)
    assert m["peak_y"] == pytest.approx(x0, rel=1e-12)
    assert m["peak_u"] == pytest.approx(k * x0, rel=1e-12)
    t_settle = math.log(x0 / 0.1) / k
    if t_settle < T:
        assert m["settle_time"] == pytest.approx(t_settle, abs=1e-9)
    else:
        assert m["settle_time"] == math.inf
    assert m["n_switches"] == 0 and m["min_gap"] == math.inf


def test_time_shifted_span_and_tail_fraction():
    k = 1.0
    res = sv.simulate(decay_system(k), sv.FixedMode("p"), [1.0], (2.0, 6.0), rtol=1e-11, atol=1e-13,
                      tail_fraction=0.25)
    T = 4.0
    tail = (math.exp(-2 * 3.0) - math.exp(-2 * 4.0)) / 2
    assert res.metrics["J_a"] == pytest.approx(tail / (0.25 * T), rel=1e-8)
    assert res.t[0] == 2.0 and res.t[-1] == 6.0
    np.testing.assert_allclose(res.x[:, 0], np.exp(-(res.t - 2.0)), rtol=1e-8)


def test_peak_found_between_samples_and_settle_after_overshoot():
    # planar oscillator with damping: |y| = |x1| peaks between output samples
    w, z = 3.0, 0.1

    def rhs(t, x, d):
        return np.array([x[1], -w * w * x[0] - 2 * z * w * x[1]])

    sysm = sv.SwitchedSystem({"o": sv.Mode(rhs)}, output=lambda x: x[:1], n_state=2)
    res = sv.simulate(sysm, sv.FixedMode("o"), [0.0, 1.0], (0.0, 10.0), rtol=1e-11, atol=1e-13, n_samples=3,
                      settle_level=0.05)
    wd = w * math.sqrt(1 - z * z)
    # x1(t) = e^{-z w t} sin(wd t)/wd; first maximum at tan(wd t) = wd / (z w)
    tp = math.atan2(wd, z * w) / wd
    peak = math.exp(-z * w * tp) * math.sin(wd * tp) / wd
    assert res.metrics["peak_y"] == pytest.approx(peak, rel=1e-6)
    # settle: last time |x1| = 0.05, found by brute force on a fine grid of the closed form
    tt = np.linspace(0, 10, 2_000_001)
    x1 = np.exp(-z * w * tt) * np.sin(wd * tt) / wd
    last = tt[np.flatnonzero(np.abs(x1) >= 0.05)[-1]]
    assert res.metrics["settle_time"] == pytest.approx(last, abs=1e-5)


def test_min_gap_and_switch_count():
    modes = {"up": sv.Mode(lambda t, x, d: 1.0 * x), "down": sv.Mode(lambda t, x, d: -1.0 * x)}
    sysm = sv.SwitchedSystem(modes, output=lambda x: x, n_state=1)
    sup = sv.HysteresisSupervisor(sv.Partition([1.0], ["up", "down"], entry=[0.5]))
    res = sv.simulate(sysm, sup, [0.9], (0.0, 5.0), rtol=1e-11, atol=1e-13)
    # relay between 0.5 and 1: each half-period lasts ln 2
    assert res.metrics["min_gap"] == pytest.approx(math.log(2.0), abs=1e-9)
    assert res.metrics["n_switches"] == len(res.switches)
    # J_u of a mode without control is zero
    assert res.metrics["J_u"] == 0.0 and res.metrics["peak_u"] == 0.0
