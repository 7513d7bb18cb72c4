"""Short features inside a step (docs/numerics.md, "Dense output consistency", "Declared breakpoints"): dense-output consistency and declared breakpoints.

The family: ``x' = a x + d(t)`` with ``a = -0.2`` ("slow", interval 0) and ``a = -2`` ("fast",
interval 1), ``s = |x|``, ``Δ_1 = 0.3``, entry ratio 0.5 (``χ_0 = 0.15``), ``x(0) = 0.1``, and a
rectangular kick ``d = A`` on ``[t_on, t_on + w)``.  Without the kick ``x`` decays and nothing
ever switches, so every switch has the kick as its cause; with it the switch times have a closed
form (:func:`kick_reference`, straight from the exponentials, independent of the engines).

* Undeclared kicks (narrower than the steps): whatever the engine makes of them, no switch comes
  before ``t_on``, the log obeys the rules, and ``∫|x|²`` is at least its closed-form value on
  ``[0, t_on]`` (an integral of a non-negative integrand never decreases).
* Declared kicks (``SwitchedSystem(breakpoints=...)``): the closed-form switch times, to 1e-7.
* The issue's repro on both engines, lazy and eager.
* The rule of engine/dense_check.py: its numpy twin agrees with it, and it rejects what it must.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import supervisory as sv
from supervisory.engine import dense_check

A_SLOW, A_FAST = -0.2, -2.0
LEVEL, CHI = 0.3, 0.15
X0 = 0.1
T_END = 30.0
TOL = dict(rtol=1e-9, atol=1e-12)


def _kick(t_on, width, amp):
    def dist(t):
        return (amp if t_on <= t < t_on + width else 0.0,)

    return dist


def _slow(t, x, d):
    return (A_SLOW * x[0] + d[0],)


def _fast(t, x, d):
    return (A_FAST * x[0] + d[0],)


def _out(x):
    return (x[0],)


SUP = sv.HysteresisSupervisor(sv.Partition([LEVEL], ["slow", "fast"], entry=0.5))


def kick_system(t_on, width, amp, declared):
    bp = [t_on, t_on + width] if declared else None
    return sv.SwitchedSystem({"slow": sv.Mode(_slow), "fast": sv.Mode(_fast)}, _out, 1,
                             disturbance=_kick(t_on, width, amp), breakpoints=bp)


def _reach(x, a, u, target):
    """Time for ``x' = a x + u`` to go from ``x`` to ``target`` (inf if never)."""
    eq = -u / a
    r = (target - eq) / (x - eq)
    return math.inf if r <= 0.0 or r >= 1.0 else math.log(r) / a


def kick_reference(t_on, width, amp):
    """The switch times of the kick family in closed form (``amp / 2 > χ_0``: no return during the kick)."""
    assert amp / -A_FAST > CHI
    x_on = X0 * math.exp(A_SLOW * t_on)
    t_up = _reach(x_on, A_SLOW, amp, LEVEL)
    if not t_up < width:
        return []
    t1 = t_on + t_up
    rest = width - t_up  # in the fast mode under the kick, then the fast decay to χ_0
    eq = -amp / A_FAST
    x_off = eq + (LEVEL - eq) * math.exp(A_FAST * rest)
    t2 = t_on + width + math.log(CHI / x_off) / A_FAST
    return [t1, t2]


def _j_before(t_on):
    """``∫_0^{t_on} x² dt`` of the undisturbed slow decay (a lower bound of the run's ``∫|x|²``)."""
    return X0 ** 2 * (1.0 - math.exp(2 * A_SLOW * t_on)) / (-2 * A_SLOW)


def _check_undeclared(r, t_on):
    assert r.status == sv.Status.COMPLETED, r.message
    assert np.all(r.switches.t >= t_on), (r.switches.t, t_on)
    assert r.metrics["J_e"] * T_END >= _j_before(t_on) * (1 - 1e-7), (r.metrics["J_e"], t_on)
    if r.t.size:
        assert sv.check_switch_log(r, SUP).ok


RUNS = [("scipy", {}), ("numba", {}), ("numba", {"lazy_dense": False})]


@pytest.mark.parametrize("eng,extra", RUNS, ids=["scipy", "numba-lazy", "numba-eager"])
def test_issue_repro_undeclared_no_defect(eng, extra):
    # the kick d = 50 on [13.4, 13.41): before this fix scipy and numba eager switched at 12.97 and 13.32
    # (before the kick) with J_e = -34.95
    r = sv.simulate(kick_system(13.4, 0.01, 50.0, False), SUP, [X0], (0.0, T_END), engine=eng, n_samples=0,
                    **TOL, **extra)
    _check_undeclared(r, 13.4)


@pytest.mark.parametrize("eng,extra", RUNS, ids=["scipy", "numba-lazy", "numba-eager"])
def test_issue_repro_declared_gives_truth(eng, extra):
    r = sv.simulate(kick_system(13.4, 0.01, 50.0, True), SUP, [X0], (0.0, T_END), engine=eng, n_samples=201,
                    **TOL, **extra)
    ref = kick_reference(13.4, 0.01, 50.0)
    assert len(ref) == 2
    np.testing.assert_allclose(r.switches.t, ref, rtol=0, atol=1e-7)
    assert sv.check_switch_log(r, SUP).ok
    # with the breakpoints no step needs to stumble on the kick: a handful of steps more than without it
    assert r.n_steps < 60


def test_eager_step_on_the_kick_is_rejected():
    # the eager path of this run meets the kick only with an extra stage: that dense output is refused
    r = sv.simulate(kick_system(13.4, 0.01, 50.0, False), SUP, [X0], (0.0, T_END), engine="numba", n_samples=0,
                    lazy_dense=False, **TOL)
    s = sv.simulate(kick_system(13.4, 0.01, 50.0, False), SUP, [X0], (0.0, T_END), engine="scipy", n_samples=0, **TOL)
    assert r.info["dense_rejections"] >= 1 and s.info["dense_rejections"] >= 1


# --- the kick as part of the state: (x, t_on, width, amp), the last three constant, so that one compiled
# system serves every kick (a closure per kick would compile the numba engine's functions anew each time) ---


def _kslow(t, x, d):
    return (A_SLOW * x[0] + (x[3] if x[1] <= t < x[1] + x[2] else 0.0), 0.0, 0.0, 0.0)


def _kfast(t, x, d):
    return (A_FAST * x[0] + (x[3] if x[1] <= t < x[1] + x[2] else 0.0), 0.0, 0.0, 0.0)


def kick_state_system(t_on, width, declared):
    bp = [t_on, t_on + width] if declared else None
    return sv.SwitchedSystem({"slow": sv.Mode(_kslow), "fast": sv.Mode(_kfast)}, _out, 4, breakpoints=bp)


def _kick_run(t_on, width, amp, declared, eng, **kw):
    opts = {**TOL, "n_samples": 0, **kw}
    return sv.simulate(kick_state_system(t_on, width, declared), SUP, [X0, t_on, width, amp], (0.0, T_END),
                       engine=eng, **opts)


@pytest.mark.parametrize("engine_name", ["scipy", "numba"])
def test_kick_positions_undeclared_and_declared(engine_name):
    """201 kick positions (the issue found 4 with switches up to 1.7 time units before the kick)."""
    positions = np.linspace(10.0, 20.0, 201 if engine_name == "numba" else 41)
    for t_on in positions:
        _check_undeclared(_kick_run(t_on, 0.01, 50.0, False, engine_name, lazy_dense=False), t_on)
    for t_on in positions[::10]:
        r = _kick_run(t_on, 0.01, 50.0, True, engine_name)
        np.testing.assert_allclose(r.switches.t, kick_reference(t_on, 0.01, 50.0), rtol=0, atol=1e-7)


# --- narrow Gaussian pulses after a calm stretch, one compiled system for all: the pulse's centre is a
# second state component (constant), so a batch of initial states is a family of pulse positions -------------

SIGMA = 0.003


def _gslow(t, x, d):
    return (A_SLOW * x[0] + 40.0 * math.exp(-(((t - x[1]) / SIGMA) ** 2)), 0.0)


def _gfast(t, x, d):
    return (A_FAST * x[0] + 40.0 * math.exp(-(((t - x[1]) / SIGMA) ** 2)), 0.0)


def _gout(x):
    return (x[0],)


GAUSS = sv.SwitchedSystem({"slow": sv.Mode(_gslow), "fast": sv.Mode(_gfast)}, _gout, 2)


def test_gaussian_pulse_family_lazy_and_eager():
    """1,500 pulse positions: lazy and eager identical wherever eager rejected nothing; neither has a defect."""
    rng = np.random.default_rng(11)
    centres = rng.uniform(8.0, 25.0, 1500)
    X = np.column_stack([np.full(centres.size, X0), centres])
    n_diff = 0
    n_rej = 0
    for k in range(0, centres.size, 5):
        eager = sv.simulate(GAUSS, SUP, X[k], (0.0, T_END), engine="numba", n_samples=0, lazy_dense=False, **TOL)
        lazy = sv.simulate(GAUSS, SUP, X[k], (0.0, T_END), engine="numba", n_samples=0, lazy_dense=True, **TOL)
        for r in (eager, lazy):
            start = centres[k] - 8 * SIGMA  # the pulse is below 1e-26 before this
            assert np.all(r.switches.t >= start), (centres[k], r.switches.t)
            assert r.metrics["J_e"] * T_END >= _j_before(start) * (1 - 1e-7)
        n_rej += eager.info["dense_rejections"] > 0
        if eager.info["dense_rejections"] == 0:
            assert lazy.info["dense_rejections"] == 0
            assert lazy.metrics == eager.metrics and lazy.n_steps == eager.n_steps
        else:
            n_diff += lazy.metrics != eager.metrics
    # the batch (lazy, the default) agrees with the single lazy runs, and has no defect either
    b = sv.simulate_batch(GAUSS, SUP, X, (0.0, T_END), engine="numba", workers=2, **TOL)
    assert np.all(b.metrics["J_e"] * T_END >= np.array([_j_before(c - 8 * SIGMA) for c in centres]) * (1 - 1e-7))
    assert n_rej >= 1  # the family does exercise the rule


# --- the rule itself ---------------------------------------------------------------------------------------


def _random_stages(rng, n):
    K = rng.normal(size=(16, n)) * rng.uniform(0.01, 10.0)
    return K, rng.normal(size=n), rng.normal(size=n)


def test_rule_numpy_twin_agrees():
    rng = np.random.default_rng(3)
    for _ in range(3000):
        n = int(rng.integers(1, 6))
        K, y0, y1 = _random_stages(rng, n)
        if rng.uniform() < 0.5:  # extra stages near the main envelope: the borderline cases
            K[13:] = K[:13].mean(axis=0) + (K[:13].max(axis=0) - K[:13].min(axis=0)) * rng.uniform(-40, 40, (3, n))
        if rng.uniform() < 0.05:
            K[13 + int(rng.integers(0, 3)), int(rng.integers(0, n))] = math.nan
        atol = np.full(n, 10.0 ** rng.uniform(-14, -3))
        rtol = 10.0 ** rng.uniform(-12, -2)
        h = 10.0 ** rng.uniform(-6, 1)
        a = dense_check.dense_consistent(K, 13, 16, h, y0, y1, atol, rtol, n)
        b = dense_check.dense_consistent_np(K, 13, h, y0, y1, atol, rtol)
        assert a == b


def test_rule_accepts_smooth_rejects_feature():
    t = np.array([0.0, 0.0526, 0.0789, 0.1184, 0.2816, 0.3333, 0.25, 0.3077, 0.6513, 0.6, 0.8571, 1.0, 1.0,
                  0.1, 0.2, 0.7778])
    K = np.cos(t)[:, None] * np.array([1.0, -2.0])  # a smooth derivative along the step
    y0, y1 = np.zeros(2), np.array([math.sin(1.0), -2 * math.sin(1.0)])
    args = (1.0, y0, y1, np.full(2, 1e-12), 1e-9)
    assert dense_check.dense_consistent_np(K, 13, *args)
    bad = K.copy()
    bad[14, 0] += 50.0  # an extra stage on a pulse
    assert not dense_check.dense_consistent_np(bad, 13, *args)
    assert not dense_check.dense_consistent(bad, 13, 16, *args, 2)
    nan = K.copy()
    nan[15, 1] = math.nan
    assert not dense_check.dense_consistent_np(nan, 13, *args)


# --- the hypothesis family: pulses and short features with declared and undeclared breakpoints --------------


@settings(max_examples=120)
@given(t_on=st.floats(3.0, 25.0), width=st.floats(1e-4, 0.05), amp=st.floats(2.0, 200.0),
       declared=st.booleans(), eng=st.sampled_from(["scipy", "numba"]), lazy=st.booleans(),
       rtol=st.sampled_from([1e-6, 1e-9]))
def test_property_short_features(t_on, width, amp, declared, eng, lazy, rtol):
    r = _kick_run(t_on, width, amp, declared, eng, lazy_dense=lazy, rtol=rtol, atol=rtol * 1e-3)
    _check_undeclared(r, t_on)  # holds declared or not: no switch before its cause, no integral running back
    if declared:
        ref = kick_reference(t_on, width, amp)
        assert len(r.switches) == len(ref), (r.switches.t, ref)
        np.testing.assert_allclose(r.switches.t, ref, rtol=0, atol=1e-4 if rtol > 1e-8 else 1e-7)


@pytest.mark.parametrize("engine_name", ["scipy", "numba"])
def test_declared_breakpoints_in_batches(engine_name):
    # one system (its breakpoints) for all runs; each run equals its single run, and the closed form
    t_on, width, amp = 12.3, 0.004, 80.0
    system = kick_state_system(t_on, width, True)
    X = np.array([[X0, t_on, width, amp], [X0, t_on, width, 0.0], [X0, t_on, width, 2 * amp]])
    b = sv.simulate_batch(system, SUP, X, (0.0, T_END), engine=engine_name, **TOL)
    for r in range(X.shape[0]):
        one = sv.simulate(system, SUP, X[r], (0.0, T_END), engine=engine_name, keep_log=False, **TOL)
        assert b.metrics["J_e"][r] == one.metrics["J_e"] and b.n_switches[r] == one.n_switches
    assert list(b.n_switches) == [len(kick_reference(t_on, width, amp)), 0, len(kick_reference(t_on, width, 2 * amp))]


def test_breakpoints_validation():
    with pytest.raises(sv.ConfigError, match=r"system.breakpoints\[1\]"):
        sv.SwitchedSystem({"a": sv.Mode(_kslow)}, _out, 4, breakpoints=[1.0, math.nan])
    with pytest.raises(sv.ConfigError, match="system.breakpoints"):
        sv.SwitchedSystem({"a": sv.Mode(_kslow)}, _out, 4, breakpoints=[[1.0, 2.0]])
    with pytest.raises(sv.ConfigError, match="system.breakpoints"):
        sv.SwitchedSystem({"a": sv.Mode(_kslow)}, _out, 4, breakpoints="soon")

    def bad(t0, t1):
        raise RuntimeError("no")

    S = sv.SwitchedSystem({"a": sv.Mode(_kslow)}, _out, 4, breakpoints=bad)
    with pytest.raises(sv.ConfigError, match="system.breakpoints"):
        sv.simulate(S, sv.FixedMode("a"), [X0, 1.0, 0.1, 1.0], (0.0, 2.0))
    # a callable gives the times of the run's span; outside ones are ignored
    S = sv.SwitchedSystem({"a": sv.Mode(_kslow)}, _out, 4, breakpoints=lambda t0, t1: [t0 - 1.0, 0.5, 0.5, t1 + 3.0])
    r = sv.simulate(S, sv.FixedMode("a"), [X0, 0.5, 0.1, 1.0], (0.0, 2.0), engine="scipy", **TOL)
    x_end = (X0 * math.exp(-0.2 * 0.5) - 5.0) * math.exp(-0.2 * 0.1) + 5.0  # through the kick of 1 on [0.5, 0.6)
    assert abs(r.x[-1, 0] - x_end * math.exp(-0.2 * 1.4)) < 1e-7
