"""Runtime failures end with a documented status (docs/numerics.md, "Run statuses"), on every engine."""

from __future__ import annotations

import math

import numpy as np
import pytest

import supervisory as sv
from reliability_helpers import identity, linear

T_NAN = 1.3


def _nan_after(t, x, d):
    # x' = -x (x = e^{-t}) until T_NAN, then NaN
    if t < T_NAN:
        return -x
    return np.full(1, np.nan)


def _check_non_finite(res, mode):
    assert res.status is sv.Status.NON_FINITE
    assert res.info["mode"] == mode
    t_last, t_fail = res.info["t_last"], res.info["t_fail"]
    x_last = np.asarray(res.info["x_last"])
    # the failure is located: the last finite state is just before the first NaN
    assert t_last <= T_NAN <= t_fail
    assert t_fail - t_last <= 1e-6
    assert np.all(np.isfinite(x_last))
    np.testing.assert_allclose(x_last, [math.exp(-t_last)], rtol=1e-7)
    assert res.metrics["t_final"] == pytest.approx(t_last, abs=1e-12)
    assert str(round(t_fail, 3))[:3] in res.message or "non-finite" in res.message
    # the partial result is kept and finite
    assert res.t.size > 0 and np.all(np.isfinite(res.x)) and res.t[-1] <= res.metrics["t_final"]


def test_nan_from_a_fixed_mode(engine):
    sysm = sv.SwitchedSystem({"bad": sv.Mode(_nan_after)}, output=identity, n_state=1)
    res = sv.simulate(sysm, sv.FixedMode("bad"), [1.0], (0.0, 2.0), engine=engine)
    _check_non_finite(res, "bad")


def test_nan_from_the_active_mode_under_a_supervisor(engine):
    # interval 0 (s < 0.1) is never reached before T_NAN: the failing mode is the active one
    sysm = sv.SwitchedSystem({"ok": sv.Mode(linear(-1.0)), "bad": sv.Mode(_nan_after)}, output=identity, n_state=1)
    sup = sv.HysteresisSupervisor(sv.Partition([0.1], ["ok", "bad"], entry=[0.05]))
    res = sv.simulate(sysm, sup, [1.0], (0.0, 2.0), engine=engine)
    _check_non_finite(res, "bad")
    assert len(res.switches) == 0


def _nan_disturbance(t):
    return np.array([0.0 if t < T_NAN else np.nan])


def _with_d(t, x, d):
    return -x + d


def test_nan_from_the_disturbance(engine):
    sysm = sv.SwitchedSystem({"a": sv.Mode(_with_d)}, output=identity, n_state=1, disturbance=_nan_disturbance)
    res = sv.simulate(sysm, sv.FixedMode("a"), [1.0], (0.0, 2.0), engine=engine)
    _check_non_finite(res, "a")


def _nan_output(x):
    return np.array([x[0] if x[0] > 0.5 else np.nan])


def test_nan_from_the_output(engine):
    # x = e^{-t}: the output is NaN once x <= 0.5, i.e. from t = ln 2
    sysm = sv.SwitchedSystem({"a": sv.Mode(linear(-1.0))}, output=_nan_output, n_state=1)
    res = sv.simulate(sysm, sv.FixedMode("a"), [1.0], (0.0, 2.0), engine=engine)
    assert res.status is sv.Status.NON_FINITE
    assert res.metrics["t_final"] <= math.log(2.0) + 1e-6  # x = e^{-t} to the tolerances
    assert np.all(np.isfinite(res.s))


def _valid_below_1_5(t, x, d):
    # x' = 5x, defined only for x < 1.5 (NaN beyond): the supervisor leaves this mode at x = 1
    if x[0] < 1.5:
        return 5.0 * x
    return np.full(1, np.nan)


def test_nan_beyond_the_switching_level_is_never_reached(engine):
    # A large first step probes the mode beyond x = 1.5; the engine must shrink the step, find the
    # switch at Δ1 = 1 (t = ln(5)/5) and complete.  Afterwards x' = -x.
    sysm = sv.SwitchedSystem({"up": sv.Mode(_valid_below_1_5), "down": sv.Mode(linear(-1.0))}, output=identity,
                             n_state=1)
    sup = sv.HysteresisSupervisor(sv.Partition([1.0], ["up", "down"], entry=[0.01]))
    res = sv.simulate(sysm, sup, [0.2], (0.0, 2.0), engine=engine, first_step=1.0, rtol=1e-10, atol=1e-12)
    assert res.status is sv.Status.COMPLETED, res.message
    assert len(res.switches) == 1
    assert res.switches.t[0] == pytest.approx(math.log(5.0) / 5.0, abs=1e-9)


# --- 11. finite escape time --------------------------------------------------------------------


def _square(t, x, d):
    return x * x


@pytest.mark.parametrize("bound", [1e12, 1e6])
def test_finite_escape_time_is_blow_up(engine, bound):
    # x' = x², x(0) = 1: x = 1/(1 - t) exceeds `bound` at t = 1 - 1/bound, escapes at t = 1
    sysm = sv.SwitchedSystem({"a": sv.Mode(_square)}, output=identity, n_state=1)
    res = sv.simulate(sysm, sv.FixedMode("a"), [1.0], (0.0, 2.0), engine=engine, blow_up=bound,
                      rtol=1e-10, atol=1e-12)
    assert res.status is sv.Status.BLOW_UP
    assert res.info["mode"] == "a"
    assert res.info["t_fail"] == pytest.approx(1.0 - 1.0 / bound, abs=1e-6)
    assert res.metrics["t_final"] < 1.0 + 1e-6
    assert np.all(np.isfinite(res.x))
    assert res.n_steps < 100_000  # bounded work


# --- 12. step-size collapse on a stiff mode with an explicit method ------------------------------


def _very_stiff(t, x, d):
    return -1e13 * (x - 1.0)


def _stiff(t, x, d):
    return -1e6 * (x - math.cos(t))


def test_step_collapse_suggests_an_implicit_method(engine):
    # at t ~ 1000 the stability limit of an explicit method (~3e-13) is below the smallest step
    # the time axis can resolve (~1e-12): the step size collapses
    sysm = sv.SwitchedSystem({"stiff": sv.Mode(_very_stiff)}, output=identity, n_state=1)
    res = sv.simulate(sysm, sv.FixedMode("stiff"), [0.0], (1000.0, 1001.0), engine=engine, method="DOP853")
    assert res.status is sv.Status.STEP_SIZE
    assert "implicit" in res.message
    assert res.metrics["t_final"] < 1001.0


def test_stiff_mode_hitting_the_step_limit_suggests_an_implicit_method(engine):
    sysm = sv.SwitchedSystem({"stiff": sv.Mode(_stiff)}, output=identity, n_state=1)
    res = sv.simulate(sysm, sv.FixedMode("stiff"), [0.0], (0.0, 10.0), engine=engine, method="DOP853",
                      max_steps=2000)
    assert res.status is sv.Status.STEP_SIZE
    assert "implicit" in res.message
    assert res.n_steps <= 2001


def test_stiff_mode_with_an_implicit_method_completes():
    # scipy only (the compiled engine has explicit methods): closed form of x' = -λ(x - cos t), x(0) = 0:
    # x = (λ² cos t + λ sin t)/(λ² + 1) - λ²/(λ² + 1) e^{-λ t}
    lam = 1e6
    sysm = sv.SwitchedSystem({"stiff": sv.Mode(_stiff)}, output=identity, n_state=1)
    res = sv.simulate(sysm, sv.FixedMode("stiff"), [0.0], (0.0, 10.0), method="BDF", rtol=1e-8, atol=1e-10,
                      t_eval=[5.0, 10.0])
    assert res.status is sv.Status.COMPLETED
    ref = (lam**2 * np.cos(res.t) + lam * np.sin(res.t)) / (lam**2 + 1)
    np.testing.assert_allclose(res.x[:, 0], ref, atol=1e-6)
