"""Forged logs for every rule of ``check_switch_log`` (the solution-domain checker, ``supervisory.core.check``).

The checker is the invariant of many engine tests, so each of its rules must be able to fail.  The
results here are written by hand, without any engine: a valid run of each supervisor built from a
piecewise-linear ``s(t)`` whose switches follow eq. (7) (hysteresis) and eq. (3) (dwell time) by
construction, then one forgery per rule, each breaking exactly what that rule forbids.  A test
asserts the valid run passes and the forgery is flagged with that rule's message.

Partition of every case: ``Δ = (0, 1, 2)``, ``χ = (0.5, 1.5)``: bands ``[0, 0.5)``, ``[1, 1.5)``,
``[2, ∞)``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import supervisory as sv
from supervisory.core.result import SimulationResult, Status, SwitchLog

LEVELS = [1.0, 2.0]
ENTRY = [0.5, 1.5]
PART = sv.Partition(LEVELS, ["a", "b", "c"], entry=ENTRY)
HYST = sv.HysteresisSupervisor(PART)
DWELL_T = 0.5
DWELL = sv.DwellTimeSupervisor(PART, dwell=DWELL_T)
T_END = 4.0
T = np.linspace(0.0, T_END, 33)  # samples every 0.125


def result(t, s, log_rows, q0, *, interval=None, t_span=(0.0, T_END)):
    """A :class:`SimulationResult` from samples of ``s`` and log rows ``(t, from, to, s)``."""
    t = np.asarray(t, float)
    s = np.asarray(s, float)
    rows = list(log_rows)
    ts = np.array([r[0] for r in rows], float)
    frm = np.array([r[1] for r in rows], np.int64)
    to = np.array([r[2] for r in rows], np.int64)
    ss = np.array([r[3] for r in rows], float)
    if interval is None:  # the right-continuous interval signal of the log
        idx = np.searchsorted(ts, t, side="right")
        interval = np.where(idx == 0, q0, to[np.maximum(idx - 1, 0)] if rows else q0)
    names = ("a", "b", "c")
    log = SwitchLog(ts, frm, to, ss, tuple(names[k] if 0 <= k < 3 else "?" for k in frm),
                    tuple(names[k] if 0 <= k < 3 else "?" for k in to))
    interval = np.asarray(interval, np.int64)
    return SimulationResult(
        t=t, x=s[:, None], y=s[:, None], s=s, interval=interval,
        mode=tuple(names[k] if 0 <= k < 3 else "?" for k in interval), switches=log,
        metrics={"t_final": t_span[1], "n_switches": float(len(rows))}, status=Status.COMPLETED,
        message="forged", t_span=t_span, n_steps=0, n_rhs=0, initial_interval=q0,
        final_interval=int(interval[-1]) if interval.size else q0)


# --- a valid hysteresis run (eq. 7): up at Δ_1, up at Δ_2, down at χ_1 -------------------------------


def s_hyst(t):
    """0.8 → 1 at t=1 (up to 1), → 2 at t=2 (up to 2), → 1.5 at t=3 (down to 1), then slowly down."""
    return np.piecewise(
        t, [t < 1, (t >= 1) & (t < 2), (t >= 2) & (t < 3), t >= 3],
        [lambda u: 0.8 + 0.2 * u, lambda u: 1.0 + (u - 1.0), lambda u: 2.0 - 0.5 * (u - 2.0),
         lambda u: 1.5 - 0.2 * (u - 3.0)])


HYST_LOG = [(1.0, 0, 1, 1.0), (2.0, 1, 2, 2.0), (3.0, 2, 1, 1.5)]


def hyst_result(**kw):
    rows = kw.pop("rows", HYST_LOG)
    s = kw.pop("s", s_hyst(T))
    return result(T, s, rows, kw.pop("q0", 0), **kw)


def flagged(res, sup, needle):
    chk = sv.check_switch_log(res, sup)
    assert not chk.ok, "the forgery passed the checker"
    assert any(needle in v for v in chk.violations), chk.violations
    return chk


def test_the_hand_made_runs_are_valid():
    """The two base runs obey their supervisors (else every forgery below proves nothing)."""
    assert sv.check_switch_log(hyst_result(), HYST).ok, sv.check_switch_log(hyst_result(), HYST).violations
    chk = sv.check_switch_log(dwell_result(), DWELL)
    assert chk.ok, chk.violations


# --- rules common to every supervisor ------------------------------------------------------------


def test_switch_times_not_strictly_increasing():
    """Rule: switch times strictly increasing.

    Kills: ``check_switch_log`` with this rule disabled.
    """
    rows = [(1.0, 0, 1, 1.0), (1.0, 1, 2, 2.0), (3.0, 2, 1, 1.5)]
    flagged(hyst_result(rows=rows), HYST, "not strictly increasing")


def test_switch_time_outside_the_run():
    """Rule: every switch inside ``[t0, t_final]``.

    Kills: ``check_switch_log`` with this rule disabled.
    """
    rows = HYST_LOG + [(T_END + 0.5, 1, 0, 0.5)]
    flagged(hyst_result(rows=rows), HYST, "switch time outside the run")
    rows = [(-0.5, 0, 1, 1.0)] + HYST_LOG[1:]
    flagged(hyst_result(rows=rows), HYST, "switch time outside the run")


def test_fixed_mode_with_a_switch():
    """Rule: a ``FixedMode`` run has no switch.

    Kills: ``check_switch_log`` with this rule disabled.
    """
    res = hyst_result()
    flagged(res, sv.FixedMode("a"), "FixedMode run has 3 switches")
    assert sv.check_switch_log(hyst_result(rows=[], s=np.full(T.size, 0.8)), sv.FixedMode("a")).ok


def test_initial_interval_not_that_of_s0():
    """Rule: the first interval is the one containing ``s(t0)``.

    Kills: ``check_switch_log`` with this rule disabled.
    """
    rows = [(1.0, 1, 1, 1.0)][:0]
    res = hyst_result(rows=rows, s=np.full(T.size, 0.8), q0=1)
    flagged(res, HYST, "initial interval 1 but s(t0)=0.8 lies in interval 0")


def test_switch_into_an_empty_band():
    """Rule: no switch into an interval whose entry band ``[Δ_k, χ_k)`` is empty.

    Kills: ``check_switch_log`` with this rule disabled.
    """
    part = sv.Partition(LEVELS, ["a", "b", "c"], entry=[0.5, 1.0])  # band 1 = [1, 1): empty
    flagged(hyst_result(), sv.HysteresisSupervisor(part), "into interval 1, whose entry band [Δ, χ) is empty")


def test_log_does_not_chain():
    """Rule: each ``from`` is the interval the previous switch went to.

    Kills: ``check_switch_log`` with this rule disabled.
    """
    rows = [(1.0, 0, 1, 1.0), (2.0, 2, 1, 2.0), (3.0, 2, 1, 1.5)]
    flagged(hyst_result(rows=rows), HYST, "switch 1: from=2 but the active interval was 1")


def test_self_switch():
    """Rule: ``to != from``.

    Kills: ``check_switch_log`` with this rule disabled.
    """
    rows = [(1.0, 0, 1, 1.0), (1.5, 1, 1, 1.5), (2.0, 1, 2, 2.0), (3.0, 2, 1, 1.5)]
    flagged(hyst_result(rows=rows), HYST, "switch 1: to == from == 1")


def test_switch_to_an_interval_that_does_not_exist():
    """Rule: ``0 <= to <= M``.

    Kills: ``check_switch_log`` with this rule disabled.
    """
    rows = HYST_LOG[:2] + [(3.0, 2, 3, 1.5)]
    flagged(hyst_result(rows=rows), HYST, "to=3 outside 0..2")


def test_sample_labelled_with_the_wrong_interval():
    """Rule: each sample carries the interval active at its time (right-continuous).

    Kills: ``check_switch_log`` with this rule disabled.
    """
    res = hyst_result()
    bad = res.interval.copy()
    k = int(np.flatnonzero(T == 1.5)[0])
    bad[k] = 0
    flagged(replace(res, interval=bad), HYST, "sample at t=1.5 labelled interval 0, active was 1")
    # right-continuity: the sample at a switch time carries the new interval
    bad = res.interval.copy()
    k = int(np.flatnonzero(T == 2.0)[0])
    bad[k] = 1
    flagged(replace(res, interval=bad), HYST, "sample at t=2.0 labelled interval 1, active was 2")


# --- hysteresis rules (eq. 7) ----------------------------------------------------------------------


def test_hysteresis_non_adjacent_switch():
    """Rule: hysteresis switches go to an adjacent interval only.

    Kills: ``check_switch_log`` with this rule disabled.
    """
    rows = [(1.0, 0, 2, 1.0), (3.0, 2, 1, 1.5)]
    flagged(hyst_result(rows=rows), HYST, "non-adjacent 0 -> 2")


def test_hysteresis_switch_not_at_its_guard_level():
    """Rule: up-switches at ``s = Δ_to``, down-switches at ``s = χ_to`` (within ``tol``).

    Kills: ``check_switch_log`` with this rule disabled.
    """
    rows = [(1.0, 0, 1, 1.2)] + HYST_LOG[1:]
    flagged(hyst_result(rows=rows), HYST, "s=1.2 is not at the guard level 1.0")
    rows = HYST_LOG[:2] + [(3.0, 2, 1, 1.0)]  # a down-switch at Δ_1 instead of χ_1
    flagged(hyst_result(rows=rows), HYST, "s=1.0 is not at the guard level 1.5")
    # within the tolerance (relative 1e-7 of max(1, level)) it is at the level
    rows = [(1.0, 0, 1, 1.0 + 1e-9)] + HYST_LOG[1:]
    assert sv.check_switch_log(hyst_result(rows=rows), HYST).ok


def test_hysteresis_sample_above_the_up_guard():
    """Rule: no sample above ``Δ_{q+1}`` while in interval ``q`` (the up-switch was missed).

    Kills: ``check_switch_log`` with this rule disabled.
    """
    s = s_hyst(T)
    k = int(np.flatnonzero(T == 0.5)[0])
    s[k] = 1.3  # in interval 0, above Δ_1 = 1, no switch
    flagged(hyst_result(s=s), HYST, "above Δ_1 while in interval 0")


def test_hysteresis_sample_below_the_down_guard():
    """Rule: no sample below ``χ_{q-1}`` while in interval ``q`` (the down-switch was missed).

    Kills: ``check_switch_log`` with this rule disabled.
    """
    s = s_hyst(T)
    k = int(np.flatnonzero(T == 3.5)[0])
    s[k] = 0.3  # in interval 1, below χ_0 = 0.5, no switch
    flagged(hyst_result(s=s), HYST, "below χ_0 while in interval 1")


def test_hysteresis_sample_in_the_hysteresis_set_is_fine():
    """The guards are not the interval's bounds: a sample in ``[χ_{q-1}, Δ_q)`` of interval ``q`` is legal."""
    s = s_hyst(T)
    k = int(np.flatnonzero(T == 3.5)[0])
    s[k] = 0.7  # in interval 1 although below Δ_1: above χ_0 = 0.5, so no down-switch is due
    assert sv.check_switch_log(hyst_result(s=s), HYST).ok


# --- a valid dwell-time run (eq. 3): into band 1 on its edge, into band 2 at a dwell end, back on χ_1 --

T_SW3 = 1.5 + 0.7 / 1.2  # s falls from 2.2 at t = 1.5 with slope -1.2 to χ_1 = 1.5


def s_dwell(t):
    return np.piecewise(
        t, [t < 1, (t >= 1) & (t < 1.5), (t >= 1.5) & (t < T_SW3), t >= T_SW3],
        [lambda u: 0.8 + 0.2 * u, lambda u: 1.0 + 2.4 * (u - 1.0), lambda u: 2.2 - 1.2 * (u - 1.5),
         lambda u: 1.5 - 0.2 * (u - T_SW3)])


# dwell of 0 ends at 0.5 (s = 0.9, no band); band 1 entered at Δ_1 = 1 (t = 1); the dwell of 1 ends at
# 1.5 with s = 2.2 in band 2: switch there; the dwell of 2 ends at 2.0 with s = 1.6 (no band); band 1
# entered at χ_1 = 1.5 (t = T_SW3); s then stays in band 1, the active interval's own band
DWELL_LOG = [(1.0, 0, 1, 1.0), (1.5, 1, 2, 2.2), (T_SW3, 2, 1, 1.5)]


def dwell_result(**kw):
    rows = kw.pop("rows", DWELL_LOG)
    s = kw.pop("s", s_dwell(T))
    return result(T, s, rows, kw.pop("q0", 0), **kw)


def test_dwell_switch_before_the_dwell_ended():
    """Rule: every switch at least ``T_q(s(t_j))`` after the previous one.

    Kills: ``check_switch_log`` with this rule disabled.
    """
    rows = [DWELL_LOG[0], (1.3, 1, 2, 2.2), DWELL_LOG[2]]
    flagged(dwell_result(rows=rows), DWELL, "switch 1 at t=1.3 before the dwell ended at 1.5")


def test_dwell_switch_not_into_the_new_band():
    """Rule: a switch lands in the entry band ``[Δ_k, χ_k)`` of the interval it enters.

    Kills: ``check_switch_log`` with this rule disabled.
    """
    rows = [(1.0, 0, 1, 1.7)] + DWELL_LOG[1:]
    flagged(dwell_result(rows=rows), DWELL, "s=1.7 not in the band [1.0, 1.5) of interval 1")


def test_dwell_switch_neither_at_the_dwell_end_nor_on_a_band_edge():
    """Rule: a switch happens at the end of a dwell or when ``s`` reaches a band's boundary.

    Kills: ``check_switch_log`` with this rule disabled.
    """
    rows = [(1.2, 0, 1, 1.2)] + DWELL_LOG[1:]  # inside band 1, 0.7 after the dwell of 0 ended
    flagged(dwell_result(rows=rows), DWELL, "switch 0 at t=1.2: neither at the end of the dwell nor on a band boundary")
    # exactly at the end of a dwell, inside the band: legal (s is not on an edge at 0.5 and 1.0)
    rows = [(0.5, 0, 1, 1.2), (1.0, 1, 2, 2.5)]
    s = np.piecewise(T, [T < 0.5, (T >= 0.5) & (T < 1.0), T >= 1.0],
                     [lambda u: 0.9 + 0.6 * u, lambda u: 1.2 + 2.6 * (u - 0.5), 2.5])
    chk = sv.check_switch_log(dwell_result(rows=rows, s=s), DWELL)
    assert chk.ok, chk.violations


def test_dwell_sample_inside_another_band_after_the_dwell():
    """Rule: after a dwell has ended, no sample lies inside another interval's band without a switch.

    Kills: ``check_switch_log`` with this rule disabled.
    """
    s = s_dwell(T)
    k = int(np.flatnonzero(T == 3.0)[0])
    s[k] = 2.5  # in band 2 while in interval 1, the dwell (from T_SW3 ≈ 2.083) ended at ≈ 2.583
    flagged(dwell_result(s=s), DWELL, "inside the band of interval 2 after the dwell, no switch")
    # the same value during the dwell is legal (the supervisor is blind while it dwells)
    s = s_dwell(T)
    k = int(np.flatnonzero(T == 2.25)[0])
    s[k] = 2.5
    assert sv.check_switch_log(dwell_result(s=s), DWELL).ok


def test_dwell_rules_use_the_dwell_function_at_the_switch():
    """The dwell checked is ``T_q(s(t_j))`` of the callable, evaluated at each switch's ``s``."""
    def dwell(q, s):
        return 0.8 if q == 1 else 0.5

    sup = sv.DwellTimeSupervisor(PART, dwell=dwell)
    flagged(dwell_result(), sup, "switch 1 at t=1.5 before the dwell ended at 1.8")


@pytest.mark.parametrize("sup", [HYST, DWELL], ids=["hysteresis", "dwell"])
def test_checker_does_not_raise_on_an_empty_result(sup):
    """No samples, no switches: nothing to violate."""
    res = result(np.zeros(0), np.zeros(0), [], 0, interval=np.zeros(0, np.int64))
    res = replace(res, final_interval=0)
    assert sv.check_switch_log(res, sup).ok


# --- hostile results: the checker reports, it never raises ----------------------------------------------


def test_arrays_of_different_lengths():
    """Rule: the log's arrays (and the samples') have one length; a result that breaks it is not read further.

    Kills: ``check_switch_log`` with this rule disabled.
    """
    res = hyst_result()
    log = replace(res.switches, s=res.switches.s[:2])
    flagged(replace(res, switches=log), HYST, "arrays differ in length")
    flagged(replace(res, interval=res.interval[:-1]), HYST, "arrays differ in length")


@pytest.mark.parametrize("sup", [HYST, DWELL], ids=["hysteresis", "dwell"])
def test_intervals_that_do_not_exist(sup):
    """Rule: interval labels, the initial interval and the switch targets lie in ``0..M``.

    Kills: ``check_switch_log`` with this rule disabled.
    """
    res = hyst_result() if sup is HYST else dwell_result()
    bad = res.interval.copy()
    bad[5] = 7
    flagged(replace(res, interval=bad), sup, "labelled interval 7, outside 0..2")
    flagged(replace(res, initial_interval=-1), sup, "initial interval -1 outside 0..2")
    rows = (HYST_LOG if sup is HYST else DWELL_LOG)[:2] + [(3.0, 2, 9, 1.5)]
    flagged(hyst_result(rows=rows) if sup is HYST else dwell_result(rows=rows), sup, "to=9 outside 0..2")


# --- the tolerances: relative ``tol·max(1, |v|)`` on times and levels ---------------------------------


TOL = 1e-7


@pytest.mark.parametrize("factor, ok", [(0.8, True), (1.2, False)])
def test_level_tolerance_is_relative_to_max_1_level(factor, ok):
    """A down-switch at ``χ_1 = 1.5`` may miss the level by ``tol·1.5`` and no more (not ``tol·2``, not ``tol``)."""
    rows = HYST_LOG[:2] + [(3.0, 2, 1, 1.5 + factor * TOL * 1.5)]
    assert sv.check_switch_log(hyst_result(rows=rows), HYST, tol=TOL).ok is ok


@pytest.mark.parametrize("factor, ok", [(0.8, True), (1.2, False)])
def test_time_tolerance_is_relative_to_max_1_t(factor, ok):
    """A switch may come ``tol·max(1, t)`` before the dwell ends (``t = 1.5``) and no earlier."""
    t_sw = 1.5 - factor * TOL * 1.5
    rows = [DWELL_LOG[0], (t_sw, 1, 2, 2.2), DWELL_LOG[2]]
    assert sv.check_switch_log(dwell_result(rows=rows), DWELL, tol=TOL).ok is ok


@pytest.mark.parametrize("factor, ok", [(0.8, True), (1.2, False)])
def test_time_tolerance_at_a_large_time(factor, ok):
    """At ``t ≈ 12`` the time tolerance is ``12 tol`` (relative, not ``tol / t``)."""
    t = np.linspace(10.0, 14.0, 33)
    s = 0.8 + 0.2 * (t - 10.0)  # s reaches Δ_1 = 1 at t = 11: switch 0 -> 1 there (on the band's edge)
    s = np.where(t >= 11.0, 1.0 + 0.1 * (t - 11.0), s)  # then stays in band 1 (own band)
    dwell_end = 10.0 + DWELL_T
    rows = [(11.0, 0, 1, 1.0)]
    res = result(t, s, rows, 0, t_span=(10.0, 14.0))
    assert sv.check_switch_log(res, DWELL, tol=TOL).ok
    # a second switch back to 0 just before the dwell of 1 ends at 11.5: legal within 11.5 tol only
    t_sw = 11.0 + DWELL_T - factor * TOL * 11.5
    s2 = np.where(t >= t_sw, 0.3, s)
    res = result(t, s2, rows + [(t_sw, 1, 0, 0.3)], 0, t_span=(10.0, 14.0))
    flagged_now = any("before the dwell ended" in v for v in sv.check_switch_log(res, DWELL, tol=TOL).violations)
    assert flagged_now is (not ok)
    assert dwell_end < 11.0
