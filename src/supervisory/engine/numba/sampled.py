"""A sampled supervisor in the compiled loop (docs/sampled.md): the steps of ``engine/sampling.py``'s ``SampledRun``.

:func:`smp_instant` runs at every instant the loop stops at for the supervisor (a sample or the
effect of a delayed decision): first the pending effect, then the sample (measure ``ŝ_k``, decide
with the rules of ``engine/logic.py``, record).  Its state lives in ``fo`` / ``io``
(``FS_SMP_*``, ``IS_SMP_*``), so a run stopped by a full log resumes with it.  A held control
(``hold_control``) lives in ``work``, which the caller passes again on a resume: ``hb = [mode, u...]``
after the segment descriptor (the held ``u`` is ``uh = hb[1:]``; the loop passes the address of ``hb``
to the right-hand side, where ``sysfn`` op 0 drives the mode's plant with it) and the pending ``u`` of a
delayed decision with both norms (``hp``, ``HP_*``).
"""

from __future__ import annotations

import math

import numpy as np

from .layout import (
    F_BADVAL, F_TFAIL, FS_SMP_PEND_T, FS_SMP_UNTIL, HP_NORM, HP_PEND, HP_PEND_NORM, I_FAILMODE, I_MSG, IS_SMP_FLIPS,
    IS_SMP_K, IS_SMP_PEND, IS_SMP_PEND_Q, IS_SMP_QDEC, ST_COMPLETED, ST_USER_ERROR, UE_LENGTH,
)
from .events import _supervise, dwell_error, dwell_time
from .primitives import (
    KIND_DWELL, KIND_FIXED, _jit, interval_of, ptr, ptr_at, rt_int, sampled_dwell, sampled_hysteresis, sys_call,
)


@_jit
def hold_u(sysfn, m, hc, t, z, dst, k0, norm_at, hp, fo, io):
    """The control of mode ``m`` at ``(t, z)`` into ``dst[k0:]`` and its norm into ``hp[norm_at]`` (sysfn op 9).

    A mode without a control holds nothing (norm 0; the mode runs its own right-hand side).  Returns the
    status: a control whose result has another length than at ``(t0, x0)`` (or that raised, in the guarded
    ``sysfn``) ends the run with ``user_error``, as in the integration.
    """
    if not hc:
        hp[norm_at] = 0.0
        return ST_COMPLETED
    r = sys_call(sysfn, 9, m, t, ptr(z), ptr_at(dst, k0))
    if r < 0.0:  # a length code (primitives.length_code)
        fo[F_TFAIL] = t
        fo[F_BADVAL] = r
        io[I_FAILMODE] = m
        io[I_MSG] = UE_LENGTH
        return ST_USER_ERROR
    hp[norm_at] = r
    return ST_COMPLETED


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
                dwell, fo, io, rec_sm, rec_st, rec_q, hold, mode_index, has_ctrl, uh, hp):
    """The supervisor at instant ``t`` (state ``z``); returns ``(interval to apply or -1, status)``.

    At most one effect per instant: with ``delay = 0`` a decision acts at once (and nothing is ever
    pending), with ``delay > 0`` it is queued and the effect at ``t`` is the one queued earlier.
    ``hold``: the decided mode's control at the sample is held from the effect on (``uh``, its norm in
    ``hp[HP_NORM]``), even when the interval stays the same.
    """
    eff = -1
    if io[IS_SMP_PEND] != 0 and fo[FS_SMP_PEND_T] <= t:
        eff = io[IS_SMP_PEND_Q]
        io[IS_SMP_PEND] = 0
        if hold:  # the pending control takes effect with its decision
            for i in range(uh.shape[0]):
                uh[i] = hp[HP_PEND + i]
            hp[HP_NORM] = hp[HP_PEND_NORM]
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
        if hold:  # u_k = controller_q(t_k, x(t_k)) of the decided mode: held at once, or pending with it
            mq = mode_index[qn]
            if delay == 0.0:
                st_u = hold_u(sysfn, mq, has_ctrl[mq], t, z, uh, rt_int(0), rt_int(HP_NORM), hp, fo, io)
            else:
                st_u = hold_u(sysfn, mq, has_ctrl[mq], t, z, hp, rt_int(HP_PEND), rt_int(HP_PEND_NORM), hp, fo, io)
            if st_u != ST_COMPLETED:
                return -1, st_u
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
            max_switches, nsw, last_sw, min_gap, keep_log, log_t, log_f, log_to, log_s, fo, io, rec_sm, rec_st, rec_q,
            hold, mode_index, has_ctrl, uh, hp):
    """:func:`smp_instant` at ``t`` and, when its effect changes the interval, the switch (logged, no guards)."""
    eff, status = smp_instant(sysfn, t, z, ybuf, buf, smp_t, smp_noise, smp_quant, period, delay, sup_kind, levels,
                              entry, dwell, fo, io, rec_sm, rec_st, rec_q, hold, mode_index, has_ctrl, uh, hp)
    lo = -math.inf
    hi = math.inf
    if status == ST_COMPLETED and eff >= 0 and eff != q:
        s = sys_call(sysfn, 1, 0, t, ptr(z), ptr(buf))  # s at the switch instant, from the state there (as scipy)
        return _supervise(rt_int(3), rt_int(eff), t, s, q, sup_kind, levels, entry, dwell, sysfn, max_switches,
                          rt_int(nsw), last_sw, min_gap, keep_log, log_t, log_f, log_to, log_s, fo, io, buf)
    return (q, lo, rt_int(-1), hi, rt_int(-1), math.inf, nsw, last_sw, min_gap, status)
