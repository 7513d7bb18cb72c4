"""The rules of a sampled supervisor's run (docs/sampled.md), checked by :func:`check_switch_log`.

Written apart from the engines (it does not call ``engine/logic.py``): from the run's sample
record (``result.sampled``) the decisions are derived again from the measured ``ŝ_k``, and the
switch log must be exactly the changes of the decided interval at their effect instants.
"""

from __future__ import annotations

import math

import numpy as np

from .result import SimulationResult
from .sampled import SampledSupervisor
from .supervisors import DwellTimeSupervisor, FixedMode, HysteresisSupervisor


def _num(v) -> str:
    return repr(float(v))


def guard_up_open(levels, entry, q, M):
    """Whether interval ``q``'s up guard is on (a neighbour whose band is empty, ``χ = Δ``, is never entered)."""
    return q < M and (q + 1 == M or entry[q + 1] > levels[q + 1])


def guard_down_open(levels, entry, q):
    """Whether interval ``q``'s down guard is on."""
    return q > 0 and entry[q - 1] > levels[q - 1]


def _hysteresis(levels, entry, M, q, s):
    while True:
        if guard_up_open(levels, entry, q, M) and s >= levels[q + 1]:
            q += 1
        elif guard_down_open(levels, entry, q) and s < entry[q - 1]:
            q -= 1
        else:
            return q


def _band(levels, entry, M, s):
    q = int(np.searchsorted(levels, s, side="right") - 1)
    q = max(q, 0)
    if q == M or s < entry[q]:
        return q
    return -1


def _decisions(sup: SampledSupervisor, t: np.ndarray, s: np.ndarray) -> np.ndarray:
    """The interval decided at each sample, derived from the measured values ``s``."""
    inner = sup.inner
    out = np.zeros(t.shape[0], dtype=np.int64)
    if isinstance(inner, FixedMode) or t.shape[0] == 0:
        return out
    part = inner.partition
    levels = np.asarray(part.levels, float)
    entry = np.asarray(part.entry, float)
    M = part.M
    q = max(int(np.searchsorted(levels, s[0], side="right") - 1), 0)
    out[0] = q
    until = t[0] + inner.dwell_time(q, float(s[0])) if isinstance(inner, DwellTimeSupervisor) else -math.inf
    for k in range(1, t.shape[0]):
        if isinstance(inner, HysteresisSupervisor):
            q = _hysteresis(levels, entry, M, q, s[k])
        elif t[k] >= until:
            b = _band(levels, entry, M, s[k])
            if b >= 0 and b != q:
                q = b
                until = t[k] + inner.dwell_time(q, float(s[k]))
        out[k] = q
    return out


def sampled_violations(result: SimulationResult, sup: SampledSupervisor, tol: float) -> list[str]:
    """The violations of the sampled rules in ``result`` (a run of ``sup``)."""
    rec = result.sampled
    if rec is None:
        return ["a sampled supervisor's run without its sample record (result.sampled): the rules cannot be read"]
    v: list[str] = []
    t0, _t1 = result.t_span
    t = np.asarray(rec.t, float)
    sm = np.asarray(rec.s_measured, float)
    st = np.asarray(rec.s_true, float)
    dec = np.asarray(rec.decided, np.int64)
    if not (t.shape == sm.shape == st.shape == dec.shape):
        return ["the sample record's arrays differ in length"]

    def tt(x):
        return tol * max(1.0, abs(x))

    grid = t0 + sup.offset + np.arange(t.shape[0]) * sup.period
    bad = np.flatnonzero(np.abs(t - grid) > tol * np.maximum(1.0, np.abs(grid)))
    if bad.size:
        v.append(f"sample {bad[0]} at t={_num(t[bad[0]])}, not on the grid t0 + offset + k·period = {_num(grid[bad[0]])}")
    if result.metrics.get("n_samples", t.shape[0]) != t.shape[0]:
        v.append(f"n_samples={result.metrics['n_samples']:g} but the record holds {t.shape[0]} samples")
    if sup._noise is None and sup._quant is None:
        k = np.flatnonzero(np.abs(sm - st) > tol * np.maximum(1.0, np.abs(st)))
        if k.size:
            v.append(f"sample {k[0]}: measured {_num(sm[k[0]])} differs from s={_num(st[k[0]])} without noise or "
                     "quantization")
    want = _decisions(sup, t, sm)
    k = np.flatnonzero(want != dec)
    if k.size:
        v.append(f"sample {k[0]} at t={_num(t[k[0]])}: decided interval {dec[k[0]]}, the rule gives {want[k[0]]} "
                 f"from ŝ={_num(sm[k[0]])}")
        return v
    # the switches: changes of the decided interval at their effect instants
    n = t.shape[0]
    eff = t + sup.delay if sup.delay < sup.period else np.concatenate([t[1:], t[-1:] + sup.period])
    t_final = result.metrics.get("t_final", _t1)
    q = result.initial_interval
    if sup.offset + sup.delay == 0 and n and q != want[0]:
        v.append(f"initial interval {q}, but the first sample (at t0, no delay) decides {want[0]}")
    expected = []  # (t, from, to, k)
    first = 1 if (sup.offset + sup.delay == 0) else 0
    for j in range(first, n):
        if eff[j] > t_final + tt(t_final):
            break
        if want[j] != q:
            expected.append((eff[j], q, int(want[j]), j))
            q = int(want[j])
    log = result.switches
    if len(log) != len(expected):
        v.append(f"{len(log)} switches logged, the decisions give {len(expected)}")
    for j, (te, f, to, ks) in enumerate(expected[:len(log)]):
        if abs(log.t[j] - te) > tt(te) or log.from_interval[j] != f or log.to_interval[j] != to:
            v.append(f"switch {j}: logged ({_num(log.t[j])}, {log.from_interval[j]} -> {log.to_interval[j]}), "
                     f"the decisions give ({_num(te)}, {f} -> {to})")
            break
        if log.t_sample is None or log.s_measured is None or log.s_true is None:
            v.append("a sampled run's switch log without t_sample / s_measured / s_true")
            break
        if abs(log.t_sample[j] - t[ks]) > tt(t[ks]) or log.s_measured[j] != sm[ks] or log.s_true[j] != st[ks]:
            v.append(f"switch {j}: its sample fields differ from sample {ks} of the record")
            break
    return v
