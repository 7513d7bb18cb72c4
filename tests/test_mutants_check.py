"""Kill the survivors of ``make mutation`` in ``core/check.py`` (``check_switch_log``, docs/testing.md run 5).

Like ``test_forged_logs.py`` the results here are written by hand, without any engine (except the
two runs without a sample at ``t0``, which are engine runs checked against the hand-made rule): a
valid run of each supervisor built from a piecewise-linear ``s(t)``, then one change that a rule of
the checker must (or must not) flag.  References: the rules as the checker's docstring and
docs/numerics.md state them, the guard semantics of ``engine/logic.py`` (a guard fires on a *strict*
crossing, so a tangential touch of a level is no switch), and exact binary arithmetic for the
tolerance boundaries (``tol = 2⁻¹⁰``, every level and time a short binary fraction).

Partition of every forged case: ``Δ = (0, 1, 2)``, ``χ = (0.5, 1.5)``: bands ``[0, 0.5)``,
``[1, 1.5)``, ``[2, ∞)``.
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
NAMES = ("a", "b", "c")


def result(t, s, rows, q0, *, interval=None, t_span=(0.0, T_END), metrics=None):
    """A :class:`SimulationResult` from samples of ``s`` and log rows ``(t, from, to, s)``.

    Without ``interval`` the samples carry the right-continuous interval signal of the log.
    """
    t = np.asarray(t, float)
    s = np.asarray(s, float)
    rows = list(rows)
    ts = np.array([r[0] for r in rows], float)
    frm = np.array([r[1] for r in rows], np.int64)
    to = np.array([r[2] for r in rows], np.int64)
    ss = np.array([r[3] for r in rows], float)
    if interval is None:
        idx = np.searchsorted(ts, t, side="right")
        interval = np.where(idx == 0, q0, to[np.maximum(idx - 1, 0)] if rows else q0)
    interval = np.asarray(interval, np.int64)

    def name(k):
        return NAMES[k] if 0 <= k < 3 else "?"

    log = SwitchLog(ts, frm, to, ss, tuple(name(k) for k in frm), tuple(name(k) for k in to))
    return SimulationResult(
        t=t, x=s[:, None], y=s[:, None], s=s, interval=interval, mode=tuple(name(k) for k in interval),
        switches=log, metrics={"t_final": t_span[1], "n_switches": float(len(rows))} if metrics is None else metrics,
        status=Status.COMPLETED, message="forged", t_span=t_span, n_steps=0, n_rhs=0, initial_interval=q0,
        final_interval=int(interval[-1]) if interval.size else q0)


# --- the valid hysteresis run of test_forged_logs.py: up at Δ_1 (t=1), up at Δ_2 (t=2), down at χ_1 (t=3) --


def s_hyst(t):
    return np.piecewise(
        t, [t < 1, (t >= 1) & (t < 2), (t >= 2) & (t < 3), t >= 3],
        [lambda u: 0.8 + 0.2 * u, lambda u: 1.0 + (u - 1.0), lambda u: 2.0 - 0.5 * (u - 2.0),
         lambda u: 1.5 - 0.2 * (u - 3.0)])


HYST_LOG = [(1.0, 0, 1, 1.0), (2.0, 1, 2, 2.0), (3.0, 2, 1, 1.5)]


def hyst_result(rows=HYST_LOG, s=None, **kw):
    return result(T, s_hyst(T) if s is None else s, rows, kw.pop("q0", 0), **kw)


# --- the valid dwell-time run of test_forged_logs.py: into band 1 on its edge (t=1), into band 2 at the end
# of the dwell of 1 (t=1.5), back into band 1 on χ_1 (t=T_SW3); the dwell of 2 ends at 2.0 ----------------

T_SW3 = 1.5 + 0.7 / 1.2


def s_dwell(t):
    return np.piecewise(
        t, [t < 1, (t >= 1) & (t < 1.5), (t >= 1.5) & (t < T_SW3), t >= T_SW3],
        [lambda u: 0.8 + 0.2 * u, lambda u: 1.0 + 2.4 * (u - 1.0), lambda u: 2.2 - 1.2 * (u - 1.5),
         lambda u: 1.5 - 0.2 * (u - T_SW3)])


DWELL_LOG = [(1.0, 0, 1, 1.0), (1.5, 1, 2, 2.2), (T_SW3, 2, 1, 1.5)]


def dwell_result(rows=DWELL_LOG, s=None, **kw):
    return result(T, s_dwell(T) if s is None else s, rows, kw.pop("q0", 0), **kw)


def violations(res, sup, **kw):
    return sv.check_switch_log(res, sup, **kw).violations


def flagged(res, sup, needle, **kw):
    v = violations(res, sup, **kw)
    assert any(needle in m for m in v), v
    return v


def test_the_base_runs_are_valid():
    """The hand-made runs obey their supervisors (else the cases below prove nothing)."""
    assert violations(hyst_result(), HYST) == ()
    assert violations(dwell_result(), DWELL) == ()


# --- the end of the run is ``metrics["t_final"]`` (``t1`` when the metrics lack it) ----------------------


def test_a_run_ends_at_its_t_final():
    """A run that stopped at ``t_final = 2.5 < t1``: a switch logged at 3.0 lies outside it.

    Kills: ``metrics.get("t_final", t1)`` with the key replaced (``None``, ``"XXt_finalXX"``,
    ``"T_FINAL"``: the end becomes ``t1``).
    """
    keep = T <= 2.5
    res = result(T[keep], s_hyst(T[keep]), HYST_LOG, 0, metrics={"t_final": 2.5, "n_switches": 3.0})
    flagged(res, HYST, "switch time outside the run")
    # the same log in a run that went on to t1 = 4 is fine
    assert violations(hyst_result(), HYST) == ()


def test_without_t_final_the_run_ends_at_t1():
    """Metrics without ``"t_final"``: the run ends at ``t_span[1]``; the checker neither raises nor flags.

    Kills: ``metrics.get("t_final", None)`` and ``metrics.get("t_final", )`` (the end becomes ``None``).
    """
    res = hyst_result(metrics={})
    assert violations(res, HYST) == ()
    flagged(hyst_result(rows=HYST_LOG + [(4.5, 1, 0, 0.5)], metrics={}), HYST, "switch time outside the run")


def test_a_switch_just_after_the_start_is_inside_the_run():
    """A switch at ``t = 5e-8`` (less than ``tol = 1e-7`` after ``t0 = 0``) is inside the run.

    Kills: ``ts[0] < t0 - tt(t0)`` → ``ts[0] < t0 + tt(t0)`` (every switch within ``tol`` after the start
    reported outside the run).
    """
    t_sw = 5e-8
    s = 1.0 + 0.2 * (T - t_sw)  # s(0) just below Δ_1 = 1 (interval 0), reaches Δ_1 at t_sw, stays below Δ_2
    res = result(T, s, [(t_sw, 0, 1, 1.0)], 0)
    assert violations(res, HYST) == ()


# --- the messages name the offending switch or sample ----------------------------------------------------


def test_the_first_non_increasing_pair_is_named():
    """Switches at 1.0, 1.5, 1.5: the message names switch 2 and the pair ``1.5 then 1.5``.

    Kills: ``np.diff(ts) <= 0`` → ``<= 1`` in the index search (it would name the gap 1.0 → 1.5), and the
    index arithmetic of the message (``j - 1``, ``j + 2``, ``ts[j - 1]``, ``ts[j + 2]``).
    """
    rows = [(1.0, 0, 1, 1.0), (1.5, 1, 2, 2.0), (1.5, 2, 1, 1.5)]
    flagged(hyst_result(rows=rows), HYST, "switch times not strictly increasing at j=2: 1.5 then 1.5")


def test_the_first_label_outside_the_intervals_is_named():
    """A label 7 at ``t = 3.5``, after valid labels 2 (``M = 2``): the message names that sample.

    Kills: ``labels > M`` → ``labels >= M`` in the index search (it would name the first sample of
    interval 2, a valid one).
    """
    res = hyst_result()
    bad = res.interval.copy()
    bad[int(np.flatnonzero(T == 3.5)[0])] = 7
    flagged(replace(res, interval=bad), HYST, "sample at t=3.5 labelled interval 7, outside 0..2")


def test_the_initial_interval_message_shows_s_at_t0():
    """``s(t0) = 0.8`` (``s`` rises from there): the message shows ``s(t0)``, not the next sample's value.

    Kills: ``_num(result.s[0])`` → ``_num(result.s[1])`` in the message.
    """
    res = hyst_result(rows=[(1.0, 1, 2, 1.0)][:0], q0=1)
    assert res.s[1] != res.s[0]
    flagged(res, HYST, "initial interval 1 but s(t0)=0.8 lies in interval 0")


# --- a failed check is falsy: ``ok is False`` --------------------------------------------------------------


def test_a_failed_check_is_false_not_none():
    """Arrays of different lengths, and a switch into an interval that does not exist: ``ok is False``.

    Kills: ``return LogCheck(False, …)`` → ``LogCheck(None, …)`` on both early returns (``bool()`` of the
    check would raise, ``ok is False`` would not hold).
    """
    res = hyst_result()
    chk = sv.check_switch_log(replace(res, switches=replace(res.switches, s=res.switches.s[:2])), HYST)
    assert chk.ok is False and bool(chk) is False and chk.violations
    chk = sv.check_switch_log(hyst_result(rows=HYST_LOG[:2] + [(3.0, 2, 9, 1.5)]), HYST)
    assert chk.ok is False and bool(chk) is False and chk.violations


# --- empty bands and intervals that do not exist --------------------------------------------------------


def test_switch_into_an_empty_band_0():
    """``χ_0 = Δ_0 = 0`` (allowed: ``Δ_q ≤ χ_q``): band 0 is empty, a switch into interval 0 is flagged.

    Kills: ``0 <= to[j] < M`` → ``1 <= to[j]`` / ``0 < to[j]`` (interval 0 exempt from the empty-band rule).
    """
    part = sv.Partition(LEVELS, ["a", "b", "c"], entry=[0.0, 1.5])
    rows = HYST_LOG + [(3.5, 1, 0, 0.0)]
    flagged(hyst_result(rows=rows), sv.HysteresisSupervisor(part),
            "switch 3: into interval 0, whose entry band [Δ, χ) is empty")


def test_a_target_that_does_not_exist_ends_the_check_even_with_valid_labels():
    """A switch to interval 9 whose samples are labelled with valid intervals: reported, never raised.

    The rules of the supervisor cannot be read for an interval that does not exist (the dwell rules
    index ``levels[9]``, ``T_9``), so the check stops after the common rules.

    Kills: the early return's condition with ``np.any((to < 0) | (to > M))`` replaced (``np.any(None)``,
    ``&``) or joined to the next term with ``and`` (the dwell rules then raise on interval 9).
    """
    good = dwell_result().interval
    res = dwell_result(rows=DWELL_LOG[:2] + [(T_SW3, 2, 9, 1.5)], interval=good)
    chk = sv.check_switch_log(res, DWELL)
    assert chk.ok is False
    assert any("to=9 outside 0..2" in m for m in chk.violations), chk.violations
    good = hyst_result().interval
    chk = sv.check_switch_log(hyst_result(rows=HYST_LOG[:2] + [(3.0, 2, 9, 1.5)], interval=good), HYST)
    assert chk.ok is False and not any("non-adjacent" in m for m in chk.violations), chk.violations


def _down_to_0(t):
    """``s_hyst`` up to t = 3, then down with slope 1 to χ_0 = 0.5 at t = 4 (a down-switch 1 → 0 there)."""
    return np.where(t < 3, s_hyst(t), 1.5 - (t - 3.0))


def test_supervisor_rules_are_read_when_every_interval_exists():
    """A mislabelled sample in a run with a valid switch to 0, and in a run starting in interval ``M``:
    the common rule reports the label, and the supervisor's rules still run (they report the sample too).

    Kills: the early return taken for valid intervals: ``to < 0`` → ``to <= 0`` / ``to < 1``, and
    ``0 <= q0 <= M`` → ``0 <= q0 < M``.
    """
    rows = HYST_LOG + [(4.0, 1, 0, 0.5)]
    res = hyst_result(rows=rows, s=_down_to_0(T))
    assert violations(res, HYST) == ()
    bad = res.interval.copy()
    bad[int(np.flatnonzero(T == 1.5)[0])] = 0
    v = flagged(replace(res, interval=bad), HYST, "sample at t=1.5 labelled interval 0, active was 1")
    assert any("above Δ_1 while in interval 0" in m for m in v), v
    # a run that starts (and stays) in interval M = 2
    res = result(T, np.full(T.size, 2.5), [], 2)
    assert violations(res, HYST) == ()
    bad = res.interval.copy()
    bad[8] = 1
    v = flagged(replace(res, interval=bad), HYST, "labelled interval 1, active was 2")
    assert any("above Δ_2 while in interval 1" in m for m in v), v


# --- hysteresis rules --------------------------------------------------------------------------------------


def test_a_non_adjacent_switch_does_not_hide_the_next_switch():
    """A non-adjacent switch 0 → 2, then a down-switch 2 → 1 off its guard level: both reported.

    Kills: ``continue`` → ``break`` after the non-adjacent switch (the later switches go unchecked).
    """
    rows = [(1.0, 0, 2, 1.0), (3.0, 2, 1, 1.7)]
    v = flagged(hyst_result(rows=rows), HYST, "non-adjacent 0 -> 2")
    assert any("s=1.7 is not at the guard level 1.5" in m for m in v), v


def test_down_guard_of_the_top_interval():
    """A sample at ``s = 1.2`` in interval 2, below ``χ_1 = 1.5`` without a down-switch: flagged.

    Kills: ``entry[q - 1] > levels[q - 1]`` → ``entry[q - 2] > levels[q - 1]`` (for ``q = 2`` it reads
    ``χ_0 > Δ_1``, false, and turns the down guard of interval 2 off).
    """
    s = s_hyst(T)
    s[int(np.flatnonzero(T == 2.5)[0])] = 1.2
    flagged(hyst_result(s=s), HYST, "below χ_1 while in interval 2")


def test_guard_tolerances_are_relative_to_their_own_level():
    """With ``tol = 1e-3``: the up guard ``Δ_2 = 2`` of interval 1 allows ``2e-3``, the down guard
    ``χ_1 = 1.5`` of interval 2 allows ``1.5e-3``, a dwell switch into band 1 may overshoot
    ``χ_1 = 1.5`` by ``1.5e-3``; each a little less passes, a little more is flagged.

    Kills: ``st(levels[q + 1])`` → ``st(levels[q - 1])``; ``st(entry[q - 1])`` → ``st(entry[q - 2])``;
    ``st(hi if np.isfinite(hi) else 1.0)`` → ``st(1.0)`` always (``… and False``).
    """
    tol = 1e-3
    k_up, k_down = int(np.flatnonzero(T == 1.5)[0]), int(np.flatnonzero(T == 2.5)[0])
    for over, ok in ((1.5e-3, True), (2.5e-3, False)):
        s = s_hyst(T)
        s[k_up] = 2.0 + over  # in interval 1
        assert (violations(hyst_result(s=s), HYST, tol=tol) == ()) is ok
    for under, ok in ((1.2e-3, True), (1.8e-3, False)):
        s = s_hyst(T)
        s[k_down] = 1.5 - under  # in interval 2
        assert (violations(hyst_result(s=s), HYST, tol=tol) == ()) is ok
    for over, ok in ((1.2e-3, True), (1.8e-3, False)):
        rows = DWELL_LOG[:2] + [(T_SW3, 2, 1, 1.5 + over)]
        assert (violations(dwell_result(rows=rows), DWELL, tol=tol) == ()) is ok


# --- every tolerance is a closed band: a deviation of exactly ``tol·max(1, |v|)`` passes -------------------

TOL2 = 2.0 ** -10  # with levels and times that are short binary fractions, every deviation below is exact


def _with_sample(t_new, s_new, q):
    """The dwell run with one more sample at ``t_new`` (value ``s_new``, labelled ``q``)."""
    t = np.sort(np.append(T, t_new))
    s = s_dwell(t)
    k = int(np.flatnonzero(t == t_new)[0])
    s[k] = s_new
    res = result(t, s, DWELL_LOG, 0)
    assert res.interval[k] == q
    return res


def _set_s(s, t, value):
    s = s.copy()
    s[int(np.flatnonzero(T == t)[0])] = value
    return s


# each case: (supervisor, the rule's message, a result whose deviation is ``f`` tolerances); the rule must
# pass at f = 1 (the boundary itself) and flag at f = 2
CLOSED = {
    "switch before t0": (HYST, "switch time outside the run",
                         lambda f: hyst_result(rows=[(-f * TOL2, 0, 1, 1.0)] + HYST_LOG[1:])),
    "switch after t_final": (HYST, "switch time outside the run",
                             lambda f: hyst_result(rows=HYST_LOG + [(4.0 + f * 4 * TOL2, 1, 0, 0.5)])),
    "hysteresis switch off its level": (HYST, "is not at the guard level",
                                        lambda f: hyst_result(rows=[(1.0, 0, 1, 1.0 + f * TOL2)] + HYST_LOG[1:])),
    "sample above the up guard": (HYST, "above Δ_1 while in interval 0",
                                  lambda f: hyst_result(s=_set_s(s_hyst(T), 0.5, 1.0 + f * TOL2))),
    "sample below the down guard": (HYST, "below χ_0 while in interval 1",
                                    lambda f: hyst_result(s=_set_s(s_hyst(T), 3.5, 0.5 - f * TOL2))),
    "switch before the dwell ended": (DWELL, "before the dwell ended",
                                      lambda f: dwell_result(rows=[DWELL_LOG[0], (1.5 - f * 1.5 * TOL2, 1, 2, 2.2),
                                                                   DWELL_LOG[2]])),
    "dwell switch below its band": (DWELL, "not in the band",
                                    lambda f: dwell_result(rows=[(1.0, 0, 1, 1.0 - f * TOL2)] + DWELL_LOG[1:])),
    "dwell switch above its band": (DWELL, "not in the band",
                                    lambda f: dwell_result(rows=DWELL_LOG[:2] + [(T_SW3, 2, 1, 1.5 + f * 1.5 * TOL2)])),
    "dwell switch near the dwell end": (DWELL, "neither at the end of the dwell",
                                        lambda f: dwell_result(rows=[DWELL_LOG[0], (1.5 + f * 1.5 * TOL2, 1, 2, 2.2),
                                                                     DWELL_LOG[2]])),
    "dwell switch near Delta": (DWELL, "neither at the end of the dwell",
                                lambda f: dwell_result(rows=[(1.0, 0, 1, 1.0 + f * TOL2)] + DWELL_LOG[1:])),
    "dwell switch near chi": (DWELL, "neither at the end of the dwell",
                              lambda f: dwell_result(rows=DWELL_LOG[:2] + [(T_SW3, 2, 1, 1.5 - f * 1.5 * TOL2)])),
    "sample just after the dwell": (DWELL, "inside the band of interval 0",
                                    lambda f: _with_sample(2.0 + f * 2 * TOL2, 0.2, 2)),
    "sample near Delta of another band": (DWELL, "inside the band of interval 1",
                                          lambda f: _with_sample(2.05, 1.0 + f * TOL2, 2)),
    "sample near chi of another band": (DWELL, "inside the band of interval 1",
                                        lambda f: _with_sample(2.05, 1.5 - f * 1.5 * TOL2, 2)),
}


@pytest.mark.parametrize("case", list(CLOSED))
def test_every_tolerance_is_a_closed_band(case):
    """A deviation of exactly ``tol·max(1, |v|)`` (times: ``t0 = 0``, ``t_final = 4``, dwell ends 1.5 and
    2.0; levels 0.5, 1, 1.5) passes the rule, twice that is flagged: the checker's tolerance bands are
    closed, the same for every rule (as the ``<= tol`` of "at the end of the dwell"/"on a band boundary").

    Kills: ``<`` ↔ ``<=`` / ``>`` ↔ ``>=`` at the tolerance of each rule: the start and end of the run,
    the hysteresis switch level and sample guards, the dwell end (early switch, ``at_end``), the band of
    a dwell switch and its edges (``on_edge``), the start of the sample rule after a dwell and the open
    interior of another band.
    """
    sup, needle, make = CLOSED[case]
    assert not any(needle in m for m in violations(make(1), sup, tol=TOL2)), violations(make(1), sup, tol=TOL2)
    assert any(needle in m for m in violations(make(2), sup, tol=TOL2)), violations(make(2), sup, tol=TOL2)


def test_a_switch_within_the_time_tolerance_after_the_dwell_end():
    """The dwell of 1 ends at 1.5; the switch comes ``0.6·tt`` later, with a sample in band 2 in between:
    legal (within the time tolerance the dwell may still be running).  ``tol = 1e-3``.

    Kills: ``t <= dwell_end[j] + tt(…)`` → ``t <= dwell_end[j] - tt(…)`` (samples within the tolerance
    after the dwell end would be checked).
    """
    tol = 1e-3
    t_sw = 1.5 + 0.6 * tol * 1.5
    t_mid = 1.5 + 0.3 * tol * 1.5
    t = np.sort(np.append(T, t_mid))
    s = s_dwell(t)
    s[t == t_mid] = 2.2
    res = result(t, s, [DWELL_LOG[0], (t_sw, 1, 2, 2.2), DWELL_LOG[2]], 0)
    assert res.interval[t == t_mid][0] == 1
    assert violations(res, DWELL, tol=tol) == ()
    # the same sample later than the tolerance is flagged
    t_late = 1.5 + 2 * tol * 1.5
    t = np.sort(np.append(T, t_late))
    s = s_dwell(t)
    s[t == t_late] = 2.2
    res = result(t, s, [DWELL_LOG[0], (t_late + 1e-3, 1, 2, 2.2), DWELL_LOG[2]], 0)
    flagged(res, DWELL, "inside the band of interval 2 after the dwell", tol=tol)


def test_touching_a_band_edge_after_the_dwell_is_no_entry():
    """A guard fires on a *strict* crossing (``engine/logic.py``: ``s > Δ_b``, ``s < χ_b``), so ``s``
    touching ``Δ_1`` from below, or ``χ_1`` from above, after the dwell enters no band: no switch is due.
    Going past the edge is flagged.

    Kills: ``lo + st(lo) < s`` → ``lo - st(lo) < s`` and ``s < hi - st(hi)`` → ``s < hi + st(hi)`` (the
    edges counted as inside the band).
    """
    # interval 0 from s(0) = 0.8: up to Δ_1 = 1 at t = 1 (a sample), down again
    res = result(T, 1.0 - 0.2 * np.abs(T - 1.0), [], 0)
    assert violations(res, DWELL) == ()
    flagged(result(T, 1.01 - 0.2 * np.abs(T - 1.0), [], 0), DWELL, "inside the band of interval 1")
    # interval 2 from s(0) = 2.5: down to χ_1 = 1.5 at t = 2 (a sample), up again
    res = result(T, 1.5 + 0.5 * np.abs(T - 2.0), [], 2)
    assert violations(res, DWELL) == ()
    flagged(result(T, 1.49 + 0.5 * np.abs(T - 2.0), [], 2), DWELL, "inside the band of interval 1")


# --- no sample at t0: the first dwell's end is unknown ----------------------------------------------------


def _grow(t, x, d):
    return 1.0 * x


def _decay(t, x, d):
    return -1.0 * x


SYS = sv.SwitchedSystem({"grow": sv.Mode(_grow), "decay": sv.Mode(_decay)}, output=lambda x: x.copy(), n_state=1)
PART1 = sv.Partition([1.0], ["grow", "decay"], entry=[0.5])


@pytest.mark.parametrize("sampling", [{"n_samples": 0}, {"t_eval": [0.25, 0.6, 0.7]}], ids=["no samples", "t_eval"])
def test_dwell_run_without_a_sample_at_t0_passes(engine, sampling):
    """``x' = x`` from ``s(0) = 0.9``, dwell 0.5: ``s(0.5) = 0.9 e^0.5 ≈ 1.48`` lies inside band 1
    (``[1, ∞)``), so the only switch is at the end of the dwell, off the band's edge; with ``t_eval``
    the sample at 0.25 (``s ≈ 1.16``) lies in band 1 during the dwell.  A valid run: with samples at
    ``t0`` the checker passes it, and without them it must pass it too (the first dwell's end is then
    unknown, its rules cannot be checked).

    Found by the survivors ``dwell_end[j] = starts[j]`` → ``None`` / ``continue`` → ``break``: the checker
    took the unknown first dwell as ended at ``t0`` and flagged this valid run twice (a src fix).
    """
    sup = sv.DwellTimeSupervisor(PART1, dwell=0.5)
    full = sv.simulate(SYS, sup, [0.9], (0.0, 0.8), engine=engine)
    assert len(full.switches) == 1 and full.switches.t[0] == pytest.approx(0.5)
    assert full.switches.s[0] == pytest.approx(0.9 * np.exp(0.5))
    assert sv.check_switch_log(full, sup).ok
    res = sv.simulate(SYS, sup, [0.9], (0.0, 0.8), engine=engine, **sampling)
    assert res.t.size == 0 or res.t[0] > 0.0
    np.testing.assert_allclose(res.switches.t, full.switches.t, rtol=1e-9)
    chk = sv.check_switch_log(res, sup)
    assert chk.ok, chk.violations


def test_without_a_sample_at_t0_the_later_dwells_are_still_checked():
    """No samples at all: the second switch's dwell (from the first switch, whose ``s`` is logged) is
    checked: at its end (1.5, inside band 2) it passes, 0.2 earlier it is flagged.

    Kills: ``continue`` → ``break`` after the unknown first dwell (the later dwell ends left unset).
    """
    none = np.zeros(0)
    res = result(none, none, DWELL_LOG, 0, interval=np.zeros(0, np.int64))
    assert violations(res, DWELL) == ()
    rows = [DWELL_LOG[0], (1.3, 1, 2, 2.2), DWELL_LOG[2]]
    res = result(none, none, rows, 0, interval=np.zeros(0, np.int64))
    flagged(res, DWELL, "switch 1 at t=1.3 before the dwell ended at 1.5")
