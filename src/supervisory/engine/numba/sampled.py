"""A sampled supervisor in the compiled loop (docs/sampled.md): the steps of ``engine/sampling.py``'s ``SampledRun``.

:func:`smp_instant` runs at every instant the loop stops at for the supervisor (a sample or the
effect of a delayed decision): first the pending effect, then the sample (measure ``ŝ_k``, decide
with the rules of ``engine/logic.py``, record).  Its state lives in ``fo`` / ``io``
(``FS_SMP_*``, ``IS_SMP_*``), so a run stopped by a full log resumes with it.
"""

from __future__ import annotations

import math

import numpy as np

from .layout import (
    FS_SMP_PEND_T, FS_SMP_UNTIL, IS_SMP_FLIPS, IS_SMP_K, IS_SMP_PEND, IS_SMP_PEND_Q, IS_SMP_QDEC, ST_COMPLETED,
)
from .events import _supervise, dwell_error, dwell_time
from .primitives import (
    KIND_DWELL, KIND_FIXED, _jit, interval_of, ptr, rt_int, sampled_dwell, sampled_hysteresis, sys_call,
)


@_jit
def smp_next(t, smp_t, fo, io):
    """The next instant after ``t`` at which the loop must stop for the supervisor (``inf``: none)."""
    nxt = math.inf
    if io[IS_SMP_PEND] != 0 and fo[FS_SMP_PEND_T] > t:
        nxt = fo[FS_SMP_PEND_T]
    k = io[IS_SMP_K]
    if k < smp_t.shape[0] and smp_t[k] > t:
        nxt = min(nxt, smp_t[k])
    return nxt


@_jit
def smp_instant(sysfn, t, z, ybuf, buf, smp_t, smp_noise, smp_quant, period, delay, sup_kind, levels, entry,
                dwell, fo, io, rec_sm, rec_st, rec_q):
    """The supervisor at instant ``t`` (state ``z``); returns ``(interval to apply or -1, status)``.

    At most one effect per instant: with ``delay = 0`` a decision acts at once (and nothing is ever
    pending), with ``delay > 0`` it is queued and the effect at ``t`` is the one queued earlier.
    """
    eff = -1
    if io[IS_SMP_PEND] != 0 and fo[FS_SMP_PEND_T] <= t:
        eff = io[IS_SMP_PEND_Q]
        io[IS_SMP_PEND] = 0
    k = io[IS_SMP_K]
    n_s = smp_t.shape[0]
    if k < n_s and smp_t[k] <= t:
        p = ybuf.shape[0]
        st = sys_call(sysfn, 4, 0, 0.0, ptr(z), ptr(ybuf))  # y into ybuf, s(t_k) = |y|
        if smp_noise.shape[0] > 0:
            for i in range(p):
                ybuf[i] = ybuf[i] + smp_noise[k * p + i]
        if smp_quant.shape[0] > 0:
            for i in range(p):
                ybuf[i] = smp_quant[i] * np.rint(ybuf[i] / smp_quant[i])
        sm = sys_call(sysfn, 8, 0, 0.0, ptr(ybuf), ptr(ybuf))  # the system's norm of the measured vector
        qd = io[IS_SMP_QDEC]
        if k == 0:
            ref = 0 if sup_kind == KIND_FIXED else interval_of(levels, st)
            qn = 0 if sup_kind == KIND_FIXED else interval_of(levels, sm)
            if sup_kind == KIND_DWELL:
                T, bad = dwell_time(sysfn, dwell, qn, sm, buf)
                if math.isnan(T):
                    return -1, dwell_error(qn, t, bad, sm, fo, io)
                fo[FS_SMP_UNTIL] = t + T
        elif sup_kind == KIND_FIXED:
            ref = qd
            qn = qd
        elif sup_kind == KIND_DWELL:
            over = t >= fo[FS_SMP_UNTIL]
            ref = sampled_dwell(levels, entry, qd, st, over)
            qn = sampled_dwell(levels, entry, qd, sm, over)
            if qn != qd:
                T, bad = dwell_time(sysfn, dwell, qn, sm, buf)
                if math.isnan(T):
                    return -1, dwell_error(qn, t, bad, sm, fo, io)
                fo[FS_SMP_UNTIL] = t + T
        else:
            ref = sampled_hysteresis(levels, entry, qd, st)
            qn = sampled_hysteresis(levels, entry, qd, sm)
        if ref != qn:
            io[IS_SMP_FLIPS] += 1
        io[IS_SMP_QDEC] = qn
        if k < rec_sm.shape[0]:
            rec_sm[k] = sm
            rec_st[k] = st
            rec_q[k] = qn
        io[IS_SMP_K] = k + 1
        if delay == 0.0:
            eff = qn
        else:
            io[IS_SMP_PEND] = 1
            io[IS_SMP_PEND_Q] = qn
            if delay < period:
                fo[FS_SMP_PEND_T] = smp_t[k] + delay
            elif k + 1 < n_s:
                fo[FS_SMP_PEND_T] = smp_t[k + 1]  # delay == period: on the next sample's double
            else:
                fo[FS_SMP_PEND_T] = smp_t[k] + period
    return eff, ST_COMPLETED


@_jit
def _smp_at(sysfn, t, z, s, q, ybuf, buf, smp_t, smp_noise, smp_quant, period, delay, sup_kind, levels, entry, dwell,
            max_switches, nsw, last_sw, min_gap, keep_log, log_t, log_f, log_to, log_s, fo, io, rec_sm, rec_st, rec_q):
    """:func:`smp_instant` at ``t`` and, when its effect changes the interval, the switch (logged, no guards)."""
    eff, status = smp_instant(sysfn, t, z, ybuf, buf, smp_t, smp_noise, smp_quant, period, delay, sup_kind, levels,
                              entry, dwell, fo, io, rec_sm, rec_st, rec_q)
    lo = -math.inf
    hi = math.inf
    if status == ST_COMPLETED and eff >= 0 and eff != q:
        s = sys_call(sysfn, 1, 0, t, ptr(z), ptr(buf))  # s at the switch instant, from the state there (as scipy)
        return _supervise(rt_int(3), rt_int(eff), t, s, q, sup_kind, levels, entry, dwell, sysfn, max_switches,
                          rt_int(nsw), last_sw, min_gap, keep_log, log_t, log_f, log_to, log_s, fo, io, buf)
    return (q, lo, rt_int(-1), hi, rt_int(-1), math.inf, nsw, last_sw, min_gap, status)
