"""Tests that kill the real faults a mutation run of the supervisor logic and the metrics let through.

Each test names in its docstring the mutant it kills (docs/testing.md lists them all).  Every
reference comes from outside the engines: closed forms of the flows, or scipy's ``expm`` and
``minimize_scalar`` on them, and the rules of eq. (3)/(7) as docs/numerics.md states them.  The
tests run on both engines (the ``engine`` fixture); the compiled engine also with the eager dense
output.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import minimize_scalar

import supervisory as sv


def _ident(x):
    return x.copy()


def _decay(t, x, d):
    return -1.0 * x


def _grow(t, x, d):
    return 1.0 * x


def _hold(t, x, d):
    return 0.0 * x


def _fast_down(t, x, d):
    return -2.0 * x


#: the engine configurations the metric tests run on: both engines, the compiled one lazy and eager
CONFIGS = pytest.mark.parametrize("engine, kw", [("scipy", {}), ("numba", {"lazy_dense": True}),
                                                 ("numba", {"lazy_dense": False})],
                                  ids=["scipy", "numba-lazy", "numba-eager"])

DECAY = sv.SwitchedSystem({"decay": sv.Mode(_decay), "grow": sv.Mode(_grow)}, output=_ident, n_state=1)


# --- the empty-band guards of the hysteresis supervisor (engine/logic.py, hysteresis_guards) ------------


def test_hysteresis_never_switches_down_into_an_empty_band(engine):
    """Kills: ``hysteresis_guards`` lo guard ``entry[q-1] > levels[q-1]`` → ``>=`` (an empty band entered).

    Levels ``Δ = (1, 2)``, entry levels ``χ = (0.5, 1)``: the band ``[Δ_1, χ_1) = [1, 1)`` of interval 1
    is empty, so eq. (7) can never put ``s`` in it and interval 2's down guard is off.  From
    ``s0 = 3`` under ``x' = -x`` the run stays in interval 2 all the way down (no switch at all);
    the mutant switches into interval 1 at ``s = 1``, ``t = ln 3``.
    """
    part = sv.Partition([1.0, 2.0], ["decay", "decay", "decay"], entry=[0.5, 1.0])
    sup = sv.HysteresisSupervisor(part)
    res = sv.simulate(DECAY, sup, [3.0], (0.0, 3.0), engine=engine, rtol=1e-10, atol=1e-12)
    assert res.ok, res.message
    assert len(res.switches) == 0 and res.final_interval == 2
    np.testing.assert_allclose(res.s, 3.0 * np.exp(-res.t), rtol=1e-8)
    assert sv.check_switch_log(res, sup).ok


def test_hysteresis_never_switches_up_into_an_empty_band(engine):
    """Kills: ``hysteresis_guards`` hi guard ``entry[q+1] > levels[q+1]`` → ``>=`` (an empty band entered).

    ``Δ = (1, 2, 3)``, ``χ = (0.5, 1, 2.5)``: interval 1's band ``[1, 1)`` is empty, so interval 0's up
    guard is off and ``x' = x`` from ``s0 = 0.2`` stays in interval 0 while ``s`` grows past 1, 2
    and 3 (``s = 0.2 e^t``, ``t`` up to 3).
    """
    part = sv.Partition([1.0, 2.0, 3.0], ["grow"] * 4, entry=[0.5, 1.0, 2.5])
    sup = sv.HysteresisSupervisor(part)
    res = sv.simulate(DECAY, sup, [0.2], (0.0, 3.0), engine=engine, rtol=1e-10, atol=1e-12)
    assert res.ok and len(res.switches) == 0 and res.final_interval == 0
    assert res.s[-1] == pytest.approx(0.2 * math.exp(3.0), rel=1e-8)
    assert sv.check_switch_log(res, sup).ok


def test_hysteresis_switch_times_around_an_empty_band(engine):
    """Kills the same two mutants from the other side: a non-empty neighbour *is* entered at its level.

    ``Δ = (1, 2)``, ``χ = (0.5, 1.5)`` (both bands non-empty), ``x' = -x`` from ``s0 = 3``: down from
    interval 2 at ``χ_1 = 1.5`` (``t = ln 2``), then from interval 1 at ``χ_0 = 0.5`` (``t = ln 6``).
    """
    part = sv.Partition([1.0, 2.0], ["decay", "decay", "decay"], entry=[0.5, 1.5])
    sup = sv.HysteresisSupervisor(part)
    res = sv.simulate(DECAY, sup, [3.0], (0.0, 3.0), engine=engine, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(res.switches.t, [math.log(2.0), math.log(6.0)], rtol=0, atol=1e-9)
    assert list(res.switches.to_interval) == [1, 0]


# --- the dwell-time supervisor's guards exclude the active interval (engine/logic.py, dwell_guards) -----

A_WAVE = 1.8
S_WAVE = 2.2


def _wave(t, x, d):
    # x(t) = S_WAVE - A_WAVE sin t from x(0) = S_WAVE: s = |x| goes down through 2, then through 0.5
    return -A_WAVE * math.cos(t) + 0.0 * x


WAVE = sv.SwitchedSystem({"hold": sv.Mode(_hold), "wave": sv.Mode(_wave)}, output=_ident, n_state=1)


def test_dwell_no_self_switch_when_s_returns_into_its_own_band(engine):
    """Kills: ``dwell_guards`` without ``b != q`` (a self-switch ``1 → 1`` when ``s`` is not monotone).

    ``Δ = (1, 3)``, ``χ = (0.5, 2)``, constant dwell 0.1.  In interval 1 the mode gives
    ``s(t) = 2.2 - 1.8 sin t``: the dwell ends at ``t = 0.1`` with ``s = 2.0203`` in interval 1's
    hysteresis part ``[χ_1, Δ_2) = [2, 3)``; ``s`` then falls back into interval 1's own band
    ``[1, 2)`` at ``t = asin(1/9)`` (no switch: it is the active interval) and enters band 0 when it
    falls below ``χ_0 = 0.5``, at ``t = asin(17/18)``: one switch ``1 → 0`` there.  The mutant
    switches ``1 → 1`` at ``t = asin(1/9) = 0.1113``.
    """
    part = sv.Partition([1.0, 3.0], ["hold", "wave", "hold"], entry=[0.5, 2.0])
    sup = sv.DwellTimeSupervisor(part, dwell=0.1)
    res = sv.simulate(WAVE, sup, [S_WAVE], (0.0, 2.0), engine=engine, rtol=1e-12, atol=1e-14)
    assert res.ok, res.message
    assert res.switches.records()[0]["from"] == 1
    assert list(res.switches.to_interval) == [0], res.switches.records()
    np.testing.assert_allclose(res.switches.t, [math.asin(17.0 / 18.0)], rtol=0, atol=1e-9)
    assert res.switches.s[0] == pytest.approx(0.5, abs=1e-12)
    assert sv.check_switch_log(res, sup).ok


def _wave_low(t, x, d):
    # x(t) = 1.9 - 1.3 sin t from x(0) = 1.9: down to 0.6 at t = π/2, then up through 1 and 3
    return -1.3 * math.cos(t) + 0.0 * x


WAVE_LOW = sv.SwitchedSystem({"hold": sv.Mode(_hold), "wave": sv.Mode(_wave_low)}, output=_ident, n_state=1)


def test_dwell_no_self_switch_when_s_rises_into_its_own_band(engine):
    """Kills: ``dwell_guards`` up guard without ``b != q`` (a self-switch ``1 → 1`` from below).

    ``Δ = (1, 3)``, ``χ = (0.5, 2)``, dwell ``T_1 = 1.4``.  ``s(t) = 1.9 - 1.3 sin t``: the dwell
    ends at ``t = 1.4`` with ``s = 0.619`` below ``Δ_1`` (interval 0's hysteresis part, no band);
    ``s`` rises back into interval 1's own band at ``t = π - asin(9/13)`` (no switch) and into
    band 2 at ``t = π + asin(11/13)``: one switch ``1 → 2`` there.  The mutant switches ``1 → 1``
    at ``t = π - asin(9/13) = 2.3768``.
    """
    part = sv.Partition([1.0, 3.0], ["hold", "wave", "hold"], entry=[0.5, 2.0])
    sup = sv.DwellTimeSupervisor(part, dwell=[0.1, 1.4, 0.1])
    res = sv.simulate(WAVE_LOW, sup, [1.9], (0.0, 5.0), engine=engine, rtol=1e-12, atol=1e-14)
    assert res.ok, res.message
    assert list(res.switches.from_interval) == [1] and list(res.switches.to_interval) == [2], res.switches.records()
    np.testing.assert_allclose(res.switches.t, [math.pi + math.asin(11.0 / 13.0)], rtol=0, atol=1e-9)
    assert sv.check_switch_log(res, sup).ok


# --- a callable dwell out of range at run time ------------------------------------------------------------


def _dwell_zero_late(q, s):
    # valid where the supervisor probes it (Δ_q and the midpoints); 0 for interval 1 near χ_1 = 2.9
    return 0.0 if (q == 1 and s > 2.8) else 0.1


def test_dwell_zero_for_a_positive_interval_at_run_time(engine):
    """Kills: the run-time dwell check accepting ``T_q = 0`` for ``q > 0`` (``T > 0 or q == 0`` dropped).

    Only ``T_0`` may be zero (Remark 3).  From ``s0 = 5`` under ``x' = -x`` the run switches into
    interval 1 at its entry level ``χ_1 = 2.9`` (``t = ln(5/2.9)`` after the dwell 0.1 of interval
    2), where the callable returns 0: the run ends there with ``user_error``, the partial result kept.
    """
    part = sv.Partition([1.0, 3.0], ["decay", "decay", "decay"], entry=[0.5, 2.9])
    sup = sv.DwellTimeSupervisor(part, dwell=_dwell_zero_late)
    res = sv.simulate(DECAY, sup, [5.0], (0.0, 3.0), engine=engine, rtol=1e-11, atol=1e-13)
    assert res.status is sv.Status.USER_ERROR, res.message
    assert res.info["function"] == "supervisor.dwell" and "dwell(1, " in res.message
    assert res.info["t_fail"] == pytest.approx(math.log(5.0 / 2.9), abs=1e-8)
    assert res.n_switches == 1 and res.t.size > 0


# --- settling time and min_gap against closed forms ------------------------------------------------------------


@CONFIGS
def test_settle_time_is_the_crossing_not_the_next_point(engine, kw):
    """Kills: ``settle_time`` taken at the next evaluated point after the crossing instead of the crossing.

    ``x' = -2x`` from 1.5 with coarse steps (``rtol = 1e-6``): ``|x|`` falls below 0.1 for good at
    ``t = ln(15)/2``; the next evaluated point lies a good part of a step (≈ 1 % of ``t``) later.
    """
    sysm = sv.SwitchedSystem({"p": sv.Mode(_fast_down)}, output=_ident, n_state=1)
    res = sv.simulate(sysm, sv.FixedMode("p"), [1.5], (0.0, 4.0), engine=engine, rtol=1e-6, atol=1e-9,
                      settle_level=0.1, n_samples=2, **kw)
    assert res.metrics["settle_time"] == pytest.approx(math.log(15.0) / 2.0, abs=1e-6)


OSC_W, OSC_Z = 3.0, 0.1


def _osc(t, x, d):
    return np.array([x[1], -OSC_W * OSC_W * x[0] - 2.0 * OSC_Z * OSC_W * x[1]])


def _osc_out(x):
    return x[:1].copy()


def _osc_ctrl(t, x):
    return x[1:2].copy()


OSC = sv.SwitchedSystem({"o": sv.Mode(_osc, _osc_ctrl)}, output=_osc_out, n_state=2)


def test_settle_time_of_an_oscillation_on_both_engines(engine):
    """``settle_time`` of a damped oscillation (the last crossing of 0.05) against a fine grid of the closed form."""
    res = sv.simulate(OSC, sv.FixedMode("o"), [0.0, 1.0], (0.0, 10.0), engine=engine, rtol=1e-8, atol=1e-11,
                      n_samples=3, settle_level=0.05)
    wd = OSC_W * math.sqrt(1 - OSC_Z**2)
    tt = np.linspace(0, 10, 2_000_001)
    x1 = np.exp(-OSC_Z * OSC_W * tt) * np.sin(wd * tt) / wd
    last = tt[np.flatnonzero(np.abs(x1) >= 0.05)[-1]]
    assert res.metrics["settle_time"] == pytest.approx(last, abs=1e-5)


def _relay_up(t, x, d):
    return 1.0 * x


def _relay_down(t, x, d):
    return -2.0 * x


RELAY = sv.SwitchedSystem({"up": sv.Mode(_relay_up), "down": sv.Mode(_relay_down)}, output=_ident, n_state=1)


def test_min_gap_of_an_asymmetric_relay(engine):
    """Kills: ``min_gap`` ``min`` → ``max`` (and any gap taken from the wrong pair of switches).

    A relay between ``χ_0 = 0.5`` and ``Δ_1 = 1``: up with ``x' = x`` (``ln 2`` per half period),
    down with ``x' = -2x`` (``ln 2 / 2``).  From 0.9: up at ``ln(10/9)``, then the gaps alternate
    ``ln 2 / 2`` and ``ln 2``; the shortest is ``ln 2 / 2`` (the longest would be ``ln 2``).
    """
    sup = sv.HysteresisSupervisor(sv.Partition([1.0], ["up", "down"], entry=[0.5]))
    res = sv.simulate(RELAY, sup, [0.9], (0.0, 5.0), engine=engine, rtol=1e-12, atol=1e-14)
    ln2 = math.log(2.0)
    t1 = math.log(10.0 / 9.0)
    ref = [t1]
    while True:
        nxt = ref[-1] + (ln2 / 2 if len(ref) % 2 == 1 else ln2)
        if nxt >= 5.0:
            break
        ref.append(nxt)
    np.testing.assert_allclose(res.switches.t, ref, rtol=0, atol=1e-9)
    assert res.metrics["n_switches"] == len(ref)
    assert res.metrics["min_gap"] == pytest.approx(ln2 / 2, abs=1e-9)
    # the metric alone (keep_log=False) computes the same shortest gap
    quiet = sv.simulate(RELAY, sup, [0.9], (0.0, 5.0), engine=engine, rtol=1e-12, atol=1e-14, keep_log=False)
    assert quiet.metrics["min_gap"] == pytest.approx(ln2 / 2, abs=1e-9)
    # and a batch, whose metrics come from the engines' own accumulators
    batch = sv.simulate_batch(RELAY, sup, [[0.9], [0.9]], (0.0, 5.0), engine=engine, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(np.asarray(batch.metrics["min_gap"]), ln2 / 2, rtol=0, atol=1e-9)


# --- peaks of the continuous signals ------------------------------------------------------------------------

G_FAST = np.array([[-10.0, 1.0], [-25.0, 0.0]])  # a double pole at -5: |e| overshoots from e0 = (30, 0)


def _err(t, x, d):
    return np.array([-10.0 * x[0] + x[1], -25.0 * x[0]])


def _err_ctrl(t, x):
    return x[1:2].copy()  # |u| = |e_2|: zero at t = 0, an interior peak


ERR = sv.SwitchedSystem({"fast": sv.Mode(_err, _err_ctrl)}, output=_ident, n_state=2)


def _closed_form_peak(fn):
    # max over t in [0, 0.6] of fn(expm(G t) e0), on a coarse grid then refined by bounded Brent
    e0 = np.array([30.0, 0.0])
    val = lambda t: fn(expm(G_FAST * t) @ e0)  # noqa: E731
    grid = np.linspace(0.0, 0.6, 601)
    k = int(np.argmax([val(t) for t in grid]))
    r = minimize_scalar(lambda t: -val(t), bounds=(grid[max(k - 1, 0)], grid[min(k + 1, 600)]), method="bounded",
                        options=dict(xatol=1e-13))
    return -r.fun


@CONFIGS
def test_peaks_are_maxima_of_the_continuous_signals(engine, kw):
    """``peak_y``/``peak_u`` are the maxima of ``|y(t)|``/``|u(t)|``, not of the points a step evaluated.

    ``e' = G e`` with a double pole at -5 from ``e0 = (30, 0)``: ``|e|`` peaks near 55.18 at
    ``t ≈ 0.2`` and ``|u| = |e_2|`` near 55.18 too, inside steps of a coarse run (``rtol = 1e-7``);
    the references are maximised on ``expm(G t) e0``.  Before the fix both peaks were the largest
    evaluated point, 0.07 % low at ``rtol = 1e-8``.
    """
    res = sv.simulate(ERR, sv.FixedMode("fast"), [30.0, 0.0], (0.0, 3.0), engine=engine, rtol=1e-7, atol=1e-9,
                      n_samples=2, **kw)
    assert res.metrics["peak_y"] == pytest.approx(_closed_form_peak(np.linalg.norm), rel=1e-6)
    assert res.metrics["peak_u"] == pytest.approx(_closed_form_peak(lambda e: abs(e[1])), rel=1e-6)
