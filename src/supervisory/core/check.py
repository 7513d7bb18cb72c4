"""``check_switch_log``: verify that a run obeys its supervisor's rules (the solution-domain checker).

A plain function over the switch log and the sampled signal, independent of the
engines (it does not call the supervisor logic they use), so the tests can use it
as an invariant on every supervisor run.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .result import SimulationResult
from .sampled import SampledSupervisor
from .sampled_rules import guard_down_open, guard_up_open, sampled_violations
from .supervisors import DwellTimeSupervisor, FixedMode, HysteresisSupervisor, Supervisor

__all__ = ["LogCheck", "check_switch_log"]


@dataclass(frozen=True)
class LogCheck:
    """Outcome of :func:`check_switch_log`: ``ok`` and the list of violations (human-readable)."""

    ok: bool
    violations: tuple[str, ...] = field(default_factory=tuple)

    def __bool__(self) -> bool:
        return self.ok


def _num(v) -> str:
    """A number as a message shows it: ``1.5``, not ``np.float64(1.5)``."""
    return repr(float(v))


def _interval(levels, s):
    return int(np.searchsorted(levels, s, side="right") - 1)


def check_switch_log(result: SimulationResult, supervisor: Supervisor, *, tol: float = 1e-7) -> LogCheck:
    """Check a result against the rules of ``supervisor``.

    Parameters
    ----------
    result
        A :class:`SimulationResult` (its switch log and samples are used).
    supervisor
        The supervisor it was run with.
    tol
        Relative tolerance on levels (``tol·max(1, level)``) and times.

    Returns
    -------
    LogCheck

    Notes
    -----
    Checks: switch times strictly increasing inside the run; the log chains
    (``from_j = to_{j-1}``, first ``from`` = the interval of ``s(t_0)``); samples
    carry the interval active at their time.  Hysteresis: only adjacent switches,
    up-switches at ``s = Δ_{to}``, down-switches at ``s = χ_{to}``, and no sample
    beyond the active interval's guards.  Dwell time: every gap at least the dwell
    of the interval left (``T_q(s(t_j))``), the switch lands in the entry band of
    the new interval either at the end of the dwell or on the band's boundary, and
    no sample lies inside another interval's band after the dwell has ended
    (without a sample at ``t_0`` the first dwell's end is unknown and not checked).
    A :class:`SampledSupervisor`: the generic checks, then the sampled rules of docs/sampled.md
    (``core/sampled_rules.py``: the decisions re-derived from the measured samples, the switches
    at their effect instants, the log's sample fields).
    """
    sampled = supervisor if isinstance(supervisor, SampledSupervisor) else None
    if sampled is not None:
        supervisor = sampled.inner
    v: list[str] = []
    log = result.switches
    ts = np.asarray(log.t, float)
    t0, t1 = result.t_span
    t_final = result.metrics.get("t_final", t1)

    def tt(t):
        return tol * max(1.0, abs(t))

    if ts.size:
        if np.any(np.diff(ts) <= 0):
            j = int(np.flatnonzero(np.diff(ts) <= 0)[0])
            v.append(f"switch times not strictly increasing at j={j + 1}: {_num(ts[j])} then {_num(ts[j + 1])}")
        if ts[0] < t0 - tt(t0) or ts[-1] > t_final + tt(t_final):
            v.append("switch time outside the run")
    if isinstance(supervisor, FixedMode):
        if ts.size:
            v.append(f"FixedMode run has {ts.size} switches")
        if sampled is not None:
            v.extend(sampled_violations(result, sampled, tol))
        return LogCheck(not v, tuple(v))

    part = supervisor.partition
    levels = np.asarray(part.levels, float)
    entry = np.asarray(part.entry, float)
    M = part.M

    def st(level):
        return tol * max(1.0, abs(level))

    frm = np.asarray(log.from_interval, int)
    to = np.asarray(log.to_interval, int)
    q0 = result.initial_interval
    if not (frm.shape == to.shape == ts.shape == np.shape(log.s)) or not (
            np.shape(result.s) == np.shape(result.interval) == result.t.shape):
        v.append("the log's (or the samples') arrays differ in length")
        return LogCheck(False, tuple(v))
    labels = np.asarray(result.interval, int)
    if labels.size and (labels.min() < 0 or labels.max() > M):
        k = int(np.flatnonzero((labels < 0) | (labels > M))[0])
        v.append(f"sample at t={_num(result.t[k])} labelled interval {labels[k]}, outside 0..{M}")
    if not 0 <= q0 <= M:
        v.append(f"initial interval {q0} outside 0..{M}")
    if result.t.size and result.t[0] == t0 and (sampled is None or sampled.offset + sampled.delay > 0):
        expect = _interval(levels, result.s[0])
        if expect != q0:
            v.append(f"initial interval {q0} but s(t0)={_num(result.s[0])} lies in interval {expect}")
    for j in range(ts.size):
        # (a sampled run's first decision may land in such an interval: the rules of sampled_rules apply)
        if sampled is None and 0 <= to[j] < M and entry[to[j]] <= levels[to[j]]:
            v.append(f"switch {j}: into interval {to[j]}, whose entry band [Δ, χ) is empty")
        prev = q0 if j == 0 else to[j - 1]
        if frm[j] != prev:
            v.append(f"switch {j}: from={frm[j]} but the active interval was {prev}")
        if to[j] == frm[j]:
            v.append(f"switch {j}: to == from == {to[j]}")
        if not 0 <= to[j] <= M:
            v.append(f"switch {j}: to={to[j]} outside 0..{M}")

    # samples carry the interval active at their time (right-continuous signal)
    if result.t.size:
        idx = np.searchsorted(ts, result.t, side="right")
        active = np.where(idx == 0, q0, to[np.maximum(idx - 1, 0)] if ts.size else q0)
        bad = np.flatnonzero(active != result.interval)
        if bad.size:
            k = int(bad[0])
            v.append(f"sample at t={_num(result.t[k])} labelled interval {result.interval[k]}, active was {active[k]}")

    if v and (np.any((to < 0) | (to > M)) or not 0 <= q0 <= M or (labels.size and (labels.min() < 0 or labels.max() > M))):
        return LogCheck(False, tuple(v))  # intervals that do not exist: the rules below cannot be read
    if sampled is not None:
        v.extend(sampled_violations(result, sampled, tol))
        return LogCheck(not v, tuple(v))
    s_sw = np.asarray(log.s, float)
    if isinstance(supervisor, HysteresisSupervisor):
        for j in range(ts.size):
            if abs(to[j] - frm[j]) != 1:
                v.append(f"switch {j} at t={_num(ts[j])}: non-adjacent {frm[j]} -> {to[j]}")
                continue
            level = levels[to[j]] if to[j] > frm[j] else entry[to[j]]
            if abs(s_sw[j] - level) > st(level):
                v.append(f"switch {j} at t={_num(ts[j])}: s={_num(s_sw[j])} is not at the guard level {_num(level)}")
        for k in range(result.t.size):
            q = int(result.interval[k])
            s = result.s[k]
            # a neighbour whose band is empty (χ = Δ) can never be entered, so its guard is off
            up_open = guard_up_open(levels, entry, q, M)
            down_open = guard_down_open(levels, entry, q)
            if up_open and s > levels[q + 1] + st(levels[q + 1]):
                v.append(f"sample t={_num(result.t[k])}: s={_num(s)} above Δ_{q + 1} while in interval {q}")
                break
            if down_open and s < entry[q - 1] - st(entry[q - 1]):
                v.append(f"sample t={_num(result.t[k])}: s={_num(s)} below χ_{q - 1} while in interval {q}")
                break
    elif isinstance(supervisor, DwellTimeSupervisor):
        starts = np.concatenate([[t0], ts])
        s_start = np.concatenate([[result.s[0] if result.t.size and result.t[0] == t0 else np.nan], s_sw])
        q_start = np.concatenate([[q0], to]).astype(int)
        dwell_end = np.empty(starts.size)
        for j in range(starts.size):
            sj = s_start[j]
            if np.isnan(sj):  # no sample at t0: the first dwell's end is unknown, its rules are not checked
                dwell_end[j] = np.nan
                continue
            dwell_end[j] = starts[j] + supervisor.dwell_time(int(q_start[j]), float(sj))
        for j in range(ts.size):
            if ts[j] < dwell_end[j] - tt(dwell_end[j]):
                v.append(f"switch {j} at t={_num(ts[j])} before the dwell ended at {_num(dwell_end[j])}")
            k = to[j]
            lo = levels[k]
            hi = entry[k] if k < M else np.inf
            s = s_sw[j]
            if s < lo - st(lo) or s > hi + st(hi if np.isfinite(hi) else 1.0):
                v.append(f"switch {j} at t={_num(ts[j])}: s={_num(s)} not in the band [{_num(lo)}, {_num(hi)}) of interval {k}")
            at_end = np.isnan(dwell_end[j]) or abs(ts[j] - dwell_end[j]) <= tt(dwell_end[j])
            on_edge = abs(s - lo) <= st(lo) or (np.isfinite(hi) and abs(s - hi) <= st(hi))
            if not (at_end or on_edge):
                v.append(f"switch {j} at t={_num(ts[j])}: neither at the end of the dwell nor on a band boundary")
        # after each dwell, no sample strictly inside the band of another interval
        ends = np.concatenate([ts, [np.inf]])
        for k in range(result.t.size):
            t = result.t[k]
            j = int(np.searchsorted(ts, t, side="right"))  # segment index
            if np.isnan(dwell_end[j]) or t <= dwell_end[j] + tt(dwell_end[j]) or t >= ends[j]:
                continue
            q = int(result.interval[k])
            s = result.s[k]
            for b in range(M + 1):
                if b == q:
                    continue
                lo = levels[b]
                hi = entry[b] if b < M else np.inf
                if lo + st(lo) < s < (hi - st(hi) if np.isfinite(hi) else np.inf):
                    v.append(f"sample t={_num(t)}: s={_num(s)} inside the band of interval {b} after the dwell, no switch")
                    break
    return LogCheck(not v, tuple(v))
