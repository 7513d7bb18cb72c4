"""Held control (``SampledSupervisor(..., hold_control=True)``, docs/sampled.md) on both engines.

References come from outside the code under test: exact piecewise solutions of scalar closed loops
(a zero-order hold on ``x' = a x + u`` is ``x_{k+1} = e^{a h} x_k + (e^{a h} - 1)/a u_k``), the
engines against each other on a non-chaotic closed loop, and the numba engine against itself
(batch against single runs, a resumed log against one large enough at once) bit for bit.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import supervisory as sv
from supervisory import ConfigError, SampledSupervisor

TOL = dict(rtol=1e-11, atol=1e-13)


@pytest.fixture(params=["scipy", "numba"])
def engine(request):
    return request.param


def _sample_times(offset, h, T):
    """``t_k = offset + k h`` while ``<= T`` (each by that formula: the engines' doubles)."""
    out, k = [], 0
    while offset + k * h <= T:
        out.append(offset + k * h)
        k += 1
    return out


def _zoh_oracle(x0, a, c, h, delay, T, offset=0.0):
    """The exact run of ``x' = a x + u`` under ``u = -c x(t_k)`` held on ``[t_k + delay, t_{k+1} + delay)``.

    Before the first effect the power-up output ``-c x0`` is held.  Returns the states at the samples, the
    held values in the order they take effect within ``[0, T]``, and ``J_u = (1/T) ∫ u² dt``.
    """
    def flow(x, u, tau):  # x' = a x + u with u constant, exactly
        return math.exp(a * tau) * x + math.expm1(a * tau) / a * u

    times = _sample_times(offset, h, T)
    u_held = -c * x0
    applied = [u_held]
    x, t, pend, ju, xs = x0, 0.0, None, 0.0, []

    def advance(t_to):
        nonlocal x, t, ju
        x = flow(x, u_held, t_to - t)
        ju += u_held ** 2 * (t_to - t)
        t = t_to

    for j, tj in enumerate(times):
        if pend is not None and pend[0] <= tj:  # the pending effect first, then the sample
            advance(pend[0])
            u_held = pend[1]
            applied.append(u_held)
            pend = None
        advance(tj)
        xs.append(x)
        u = -c * x
        if delay == 0.0:
            u_held = u
            applied.append(u)
        else:  # (delay == period: on the next sample's double)
            pend = (times[j + 1] if delay == h and j + 1 < len(times) else tj + delay, u)
    if pend is not None and pend[0] <= T:
        advance(pend[0])
        u_held = pend[1]
        applied.append(u_held)
    advance(T)
    return np.array(xs), np.array(applied), ju / T


@pytest.mark.parametrize("delay_ratio,offset", [(0.0, 0.0), (0.5, 0.0), (1.0, 0.0), (0.0, 0.03), (0.5, 0.03)])
def test_held_control_with_a_delay_is_the_exact_piecewise_solution(delay_ratio, offset, engine):
    # x' = a x + u on an unstable plant (a = 1) under u = -c x, too weak to stabilise it: |u| grows, so its peak
    # is the last held value that takes effect within the run (closed form: the maximum over the held values);
    # with an offset or a delay the power-up output -c x0 is held before the first effect
    a, c, h, T = 1.0, 0.5, 0.1, 1.0
    delay = delay_ratio * h
    mode = sv.closed_loop(lambda t, x, u, d: (a * x[0] + u[0],), lambda t, x: (-c * x[0],))
    system = sv.SwitchedSystem(modes={"only": mode}, output=lambda x: (x[0],), n_state=1)
    sup = SampledSupervisor(sv.FixedMode("only"), h, offset=offset, delay=delay, hold_control=True)
    r = sv.simulate(system, sup, [1.0], (0.0, T), engine=engine, **TOL)
    assert r.status == sv.Status.COMPLETED
    xs, applied, ju = _zoh_oracle(1.0, a, c, h, delay, T, offset)
    np.testing.assert_allclose(r.sampled.s_true, xs, rtol=1e-11)  # s = x > 0 at every sample
    assert r.metrics["J_u"] == pytest.approx(ju, rel=1e-10)
    peak = float(np.max(np.abs(applied)))
    assert peak > c * 1.5  # (not the power-up value: the test sees which held values count)
    assert r.metrics["peak_u"] == pytest.approx(peak, rel=1e-12)


def _free_and_held(a_free=2.0, k=2.0):
    """x' = a x without a control in interval 0 (s < 0.5), x' = u with u = -k x held in interval 1."""
    modes = {"free": sv.Mode(lambda t, x, d: (a_free * x[0],)),
             "ctl": sv.closed_loop(lambda t, x, u, d: (u[0],), lambda t, x: (-k * x[0],))}
    return sv.SwitchedSystem(modes=modes, output=lambda x: (x[0],), n_state=1)


def _free_and_held_oracle(x0, h, delay, T, d1=0.5, chi0=0.1, a_free=2.0, k=2.0):
    """The exact run of :func:`_free_and_held` (x > 0): the states at the samples, the switches, J_u, peak |u|."""
    times = _sample_times(0.0, h, T)
    q_eff = 1 if x0 >= d1 else 0  # the power-up interval
    u_eff = -k * x0 if q_eff == 1 else None  # nothing held in the mode without a control
    x, t, pend, q_dec = x0, 0.0, None, None
    xs, sw = [], []
    ju = 0.0
    peak = abs(u_eff) if u_eff is not None else 0.0

    def advance(t_to):
        nonlocal x, t, ju
        tau = t_to - t
        if u_eff is None:
            x = x * math.exp(a_free * tau)
        else:
            ju += u_eff ** 2 * tau
            x = x + tau * u_eff
        t = t_to

    def effect(tt, q, u, first=False):
        nonlocal q_eff, u_eff, peak
        if q != q_eff and not first:
            sw.append(tt)
        q_eff, u_eff = q, u
        peak = max(peak, abs(u) if u is not None else 0.0)

    for j, tj in enumerate(times):
        if pend is not None and pend[0] <= tj:
            advance(pend[0])
            effect(*pend)
            pend = None
        advance(tj)
        xs.append(x)
        assert min(abs(x - d1), abs(x - chi0)) > 1e-6  # no sample on a level (no rounding doubt)
        if q_dec is None:
            q_dec = 1 if x >= d1 else 0
        elif q_dec == 1 and x < chi0:
            q_dec = 0
        elif q_dec == 0 and x >= d1:
            q_dec = 1
        u_new = -k * x if q_dec == 1 else None
        if delay == 0.0:
            effect(tj, q_dec, u_new, first=(j == 0))
        else:
            pend = (times[j + 1] if delay == h and j + 1 < len(times) else tj + delay, q_dec, u_new)
    if pend is not None and pend[0] <= T:
        advance(pend[0])
        effect(*pend)
    advance(T)
    return np.array(xs), sw, ju / T, peak


@pytest.mark.parametrize("x0,delay", [(0.3, 0.0), (0.3, 0.05), (0.7, 0.0), (0.7, 0.1)])
def test_a_mode_without_a_control_holds_nothing(x0, delay, engine):
    # the mode "free" has no controller: under hold_control it runs its own rhs and adds nothing to J_u; the
    # mode "ctl" drives x' = u with u = -2 x(t_k) held.  x0 = 0.3 powers up in "free" (nothing held before the
    # first effect), x0 = 0.7 in "ctl"
    h, T = 0.1, 4.0
    part = sv.Partition(levels=[0.0, 0.5], modes=["free", "ctl"], entry=[0.1])
    sup = SampledSupervisor(sv.HysteresisSupervisor(part), h, delay=delay, hold_control=True)
    r = sv.simulate(_free_and_held(), sup, [x0], (0.0, T), engine=engine, **TOL)
    xs, sw, ju, peak = _free_and_held_oracle(x0, h, delay, T)
    assert r.status == sv.Status.COMPLETED
    assert len(sw) >= 3
    np.testing.assert_allclose(r.switches.t, sw, atol=1e-15)
    np.testing.assert_allclose(r.sampled.s_true, xs, rtol=1e-10)  # s = x > 0 at every sample
    assert r.metrics["J_u"] == pytest.approx(ju, rel=1e-10)
    assert r.metrics["peak_u"] == pytest.approx(peak, rel=1e-12)
    assert sv.check_switch_log(r, sup).ok


def _pendulum_closed_loop():
    """A damped, forced pendulum under two static state feedbacks (numba-compilable, not chaotic)."""
    def plant(t, x, u, d):
        return (x[1], -math.sin(x[0]) - 0.4 * x[1] + u[0] + d[0])

    modes = {"gentle": sv.closed_loop(plant, lambda t, x: (-(1.0 * x[0] + 0.8 * x[1]),)),
             "firm": sv.closed_loop(plant, lambda t, x: (-(6.0 * x[0] + 2.5 * x[1]),))}
    return sv.SwitchedSystem(modes=modes, output=lambda x: (x[0], x[1]), n_state=2,
                             disturbance=lambda t: (2.0 * math.sin(1.3 * t),))


def _pendulum_supervisors():
    part = sv.Partition(levels=[0.0, 0.35, 0.8], modes=["firm", "gentle", "firm"], entry=[0.25, 0.6])
    return {"hysteresis": sv.HysteresisSupervisor(part), "dwell": sv.DwellTimeSupervisor(part, dwell=0.3)}


@pytest.mark.parametrize("kind", ["hysteresis", "dwell"])
@pytest.mark.parametrize("delay_ratio", [0.0, 1.0])
def test_engines_agree_on_a_held_closed_loop(kind, delay_ratio):
    h = 0.02
    sup = SampledSupervisor(_pendulum_supervisors()[kind], h, delay=delay_ratio * h, hold_control=True)
    kw = dict(rtol=1e-11, atol=1e-13, t_eval=np.linspace(0.0, 20.0, 41))
    rs = {e: sv.simulate(_pendulum_closed_loop(), sup, [1.2, 0.0], (0.0, 20.0), engine=e, **kw)
          for e in ("scipy", "numba")}
    a, b = rs["scipy"], rs["numba"]
    assert a.status == b.status == sv.Status.COMPLETED
    assert b.n_switches == a.n_switches >= 6
    np.testing.assert_array_equal(b.switches.t, a.switches.t)  # sample-grid instants
    np.testing.assert_array_equal(b.switches.to_interval, a.switches.to_interval)
    np.testing.assert_allclose(b.x, a.x, rtol=1e-9, atol=1e-11)
    for k in ("J_e", "J_a", "J_u", "peak_y", "peak_u", "n_samples", "noise_flips"):
        assert b.metrics[k] == pytest.approx(a.metrics[k], rel=1e-9, abs=1e-12), k
    assert sv.check_switch_log(b, sup).ok
    # holding the control changes the run (the continuous control gives other numbers; on the scipy engine:
    # closed_loop's rhs calls two Python functions, which numba compiles only one by one, for a held control)
    cont = sv.simulate(_pendulum_closed_loop(), SampledSupervisor(sup.inner, h, delay=sup.delay), [1.2, 0.0],
                       (0.0, 20.0), engine="scipy", **kw)
    assert abs(cont.metrics["J_u"] - b.metrics["J_u"]) > 1e-6 * b.metrics["J_u"]


def test_a_numba_batch_equals_its_single_runs_bit_for_bit():
    h = 0.02
    sup = SampledSupervisor(_pendulum_supervisors()["dwell"], h, delay=0.5 * h, noise=0.01, seed=5, hold_control=True)
    X = np.array([[1.2, 0.0], [0.3, -0.5], [-2.0, 1.0], [0.05, 0.0]])
    kw = dict(rtol=1e-10, atol=1e-12)
    b = sv.simulate_batch(_pendulum_closed_loop(), sup, X, (0.0, 10.0), engine="numba", workers=2, **kw)
    for i in range(X.shape[0]):
        r = sv.simulate(_pendulum_closed_loop(), sup, X[i], (0.0, 10.0), engine="numba", **kw)
        for k in ("J_e", "J_a", "J_u", "peak_y", "peak_u", "n_samples", "noise_flips"):
            assert b.metrics[k][i] == r.metrics[k], (i, k)
        assert b.n_switches[i] == r.n_switches
        assert b.n_steps[i] == r.n_steps
    assert np.all(b.n_switches >= 1)


def _noisy_relay_with_held_control():
    """x near 0.475 between two held controls pushing it up and down; the noise makes it switch at ~every sample."""
    modes = {"lo": sv.closed_loop(lambda t, x, u, d: (u[0],), lambda t, x: (0.2 * (0.475 - x[0]) + 0.05,)),
             "hi": sv.closed_loop(lambda t, x, u, d: (u[0],), lambda t, x: (0.4 * (0.475 - x[0]) - 0.05,))}
    return sv.SwitchedSystem(modes=modes, output=lambda x: (x[0],), n_state=1)


def test_a_full_log_resumes_with_the_held_control():
    # more switches than the numba driver's first log (4096): the run stops, grows its log and resumes with the
    # held (and the pending) control; the same numbers as a run with a log large enough at once and as a run
    # without a log, bit for bit, and the same switch sequence as the scipy engine
    from supervisory.engine import problem as problem_mod
    from supervisory.engine.numba import driver, layout

    system = _noisy_relay_with_held_control()
    part = sv.Partition(levels=[0.0, 0.5], modes=["lo", "hi"], entry=[0.45])
    sup = SampledSupervisor(sv.HysteresisSupervisor(part), 0.001, noise=0.2, seed=11, delay=0.0005, hold_control=True)
    kw = dict(max_switches=10 ** 6, **TOL)
    r = sv.simulate(system, sup, [0.475], (0.0, 12.0), engine="numba", **kw)
    assert r.n_switches > 4096
    nolog = sv.simulate(system, sup, [0.475], (0.0, 12.0), engine="numba", keep_log=False, **kw)
    for k in ("J_e", "J_a", "J_u", "peak_y", "peak_u", "n_samples", "noise_flips"):
        assert nolog.metrics[k] == r.metrics[k], k
    P = problem_mod.prepare(system, sup, [0.475], (0.0, 12.0), dict(kw), engine="numba", method="DOP853")
    a = driver.prepare_arrays(P)
    sysfn = driver.compile_system(P)
    te = np.zeros(0)
    outs = [driver.run_core(P, a, sysfn, np.array(P.x0), te, np.empty((0, 1)), np.empty(0), log_cap=cap)
            for cap in (64, 10 ** 5)]
    (fo1, io1, log1, *_), (fo2, io2, log2, *_) = outs
    assert io1[layout.I_NSW] > 64 * 32  # the small log was grown (and the run resumed) several times
    np.testing.assert_array_equal(fo1[:layout.NFO], fo2[:layout.NFO])  # (the outputs; after them the saved state)
    np.testing.assert_array_equal(io1[:layout.NIO], io2[:layout.NIO])
    nl = int(io1[layout.I_NSW])
    for v1, v2 in zip(log1, log2):
        np.testing.assert_array_equal(v1[:nl], v2[:nl])
    ref = sv.simulate(system, sup, [0.475], (0.0, 12.0), engine="scipy", **kw)
    np.testing.assert_array_equal(ref.switches.t, r.switches.t)
    np.testing.assert_array_equal(ref.switches.to_interval, r.switches.to_interval)
    assert r.metrics["J_u"] == pytest.approx(ref.metrics["J_u"], rel=1e-9)
    assert sv.check_switch_log(r, sup).ok


def test_bad_plants_name_the_plant(engine):
    def system(plant):
        mode = sv.Mode(lambda t, x, d: (-x[0],), lambda t, x: (-x[0],), plant=plant)
        return sv.SwitchedSystem(modes={"only": mode}, output=lambda x: (x[0],), n_state=1)

    sup = SampledSupervisor(sv.FixedMode("only"), 0.1, hold_control=True)
    assert sv.simulate(system(lambda t, x, u, d: (u[0],)), sup, [1.0], (0.0, 1.0), engine=engine).ok
    with pytest.raises(ConfigError) as e:  # the wrong length, found when the run is prepared
        sv.simulate(system(lambda t, x, u, d: (u[0], 0.0)), sup, [1.0], (0.0, 1.0), engine=engine)
    assert e.value.field == "system.modes['only'].plant(t0, x0, u, d)"
    with pytest.raises(ConfigError) as e:
        sv.simulate(system(lambda t, x, u, d: (1 / 0,)), sup, [1.0], (0.0, 1.0), engine=engine)
    assert e.value.field == "system.modes['only'].plant"


def test_a_plant_numba_cannot_compile_is_named():
    class Box:
        k = 1.0

    box = Box()
    mode = sv.closed_loop(lambda t, x, u, d: (box.k * u[0],), lambda t, x: (-x[0],))
    system = sv.SwitchedSystem(modes={"only": mode}, output=lambda x: (x[0],), n_state=1)
    sup = SampledSupervisor(sv.FixedMode("only"), 0.1, hold_control=True)
    assert sv.simulate(system, sup, [1.0], (0.0, 1.0), engine="scipy").status == sv.Status.COMPLETED
    with pytest.raises(ConfigError) as e:
        sv.simulate(system, sup, [1.0], (0.0, 1.0), engine="numba")
    assert e.value.field == "system.modes['only'].plant"


@pytest.mark.parametrize("how", ["length", "raises"])
@pytest.mark.parametrize("which", ["control", "plant"])
def test_a_function_that_fails_ends_the_run_on_both_engines(which, how, engine):
    # the control (computed at the samples) or the plant (driven by the held control) returns one value at
    # (t0, x0) and, after t = 0.25, two or an exception: the run ends with the status user_error naming that
    # function (numba: the exception unwinds the compiled loop, which runs again with the guarded sysfn)
    def ctrl(t, x):
        if which == "control" and t > 0.25:
            if how == "raises":
                raise ValueError("boom")
            return np.array([-x[0], 0.0])
        return np.array([-x[0]])

    def plant(t, x, u, d):
        if which == "plant" and t > 0.25:
            if how == "raises":
                raise ValueError("boom")
            return np.array([u[0], 0.0])
        return np.array([u[0]])

    system = sv.SwitchedSystem(modes={"only": sv.closed_loop(plant, ctrl)}, output=lambda x: (x[0],), n_state=1)
    sup = SampledSupervisor(sv.FixedMode("only"), 0.1, hold_control=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # (numba: these functions allocate an array per call)
        r = sv.simulate(system, sup, [1.0], (0.0, 1.0), engine=engine)
    assert r.status == sv.Status.USER_ERROR
    assert f"system.modes['only'].{which}" in r.message
    assert ("raised" in r.message) == (how == "raises")
    if which == "control":  # (at the sample t_3)
        assert r.info["t_fail"] == pytest.approx(0.3, abs=1e-15)
    else:  # (at the first evaluation past t = 0.25: a stage of the step there)
        assert 0.25 < r.info["t_fail"] <= 0.3
