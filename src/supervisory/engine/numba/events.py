"""What the compiled loop does on each accepted step: supervisor events, peaks, retries, lazy dense output.

:func:`_supervise` applies the rules of eq. (3) (dwell time) and eq. (7) (hysteresis) at an
event; :func:`_track` follows the peaks of ``|y|`` and ``|u|`` and the settling time;
:func:`_lazy_quiet` / :func:`_lazy_calibrate` decide when DOP853's extra dense-output stages
can be skipped (docs/engines.md).
"""

from __future__ import annotations

import math

from .kernel import hermite_eval
from .layout import (
    F_BADS, F_BADVAL, F_INT_TAIL_Y2, F_INT_U2, F_INT_Y2, F_MINGAP, F_PEAK_U, F_PEAK_Y, F_SETTLE, F_TFAIL, F_TFINAL,
    FS_DWELL_END, FS_HI, FS_H_PREV, FS_LAST_SW, FS_LO, FS_MIN_GAP, FS_PEAK_U, FS_PEAK_Y, FS_S, FS_SETTLE_T, FS_T,
    FS_T_RUN, I_BADQ, I_FAILMODE, I_MSG, I_NLOG, I_NSAMP, I_NSW, I_QFINAL, I_RHS, I_SMP_FLIPS, I_SMP_N, I_STATUS,
    I_STEPS, IS_DIR0, IS_HI_T, IS_IB, IS_IE, IS_LO_T, IS_NSW, IS_Q, IS_RHS, IS_SMP_FLIPS, IS_SMP_K, IS_STEPS, IS_TAIL,
    OI_ABORT, OI_POLL, ST_COMPLETED, ST_LOG_FULL, ST_MAX_SWITCHES, ST_USER_ERROR, UE_DWELL, UE_LENGTH,
)
from .primitives import (
    EPS, KIND_DWELL, KIND_HYSTERESIS, SEG_CODE, _jit, _jit_inline, band_of, dwell_guards, hysteresis_guards,
    next_sample_level, peak_window, ptr, ptr_at, rt_int, signal_raised, sys_call,
)
from .roots import _brent, _extremum, _s_at


@_jit_inline
def dwell_time(sysfn, dwell, q, s, buf):
    """``(T_q(s), value)``: the constant dwell or ``sysfn`` op 3; ``T`` is NaN when the value is out of range
    (Assumption 2: finite, ``> 0``, ``T_0 = 0`` allowed)."""
    T = dwell[q]
    if math.isnan(T):
        T = sys_call(sysfn, 3, q, s, ptr(buf), ptr(buf))
        if not (math.isfinite(T) and T >= 0.0 and (T > 0.0 or q == 0)):
            return math.nan, T
    return T, T


@_jit_inline
def dwell_error(q, t, value, s, fo, io):
    """Record a dwell time out of range (status user_error, the interval, time, value and ``s``)."""
    io[I_MSG] = UE_DWELL
    io[I_BADQ] = q
    fo[F_TFAIL] = t
    fo[F_BADVAL] = value
    fo[F_BADS] = s
    return ST_USER_ERROR


@_jit  # a call, not inlined: the kernel's own compile stays small (docs/engines.md, "Compile time")
def _supervise(ev, k, tnow, s, q, sup_kind, levels, entry, dwell, sysfn, max_switches, nsw, last_sw, min_gap,
               keep_log, log_t, log_f, log_to, log_s, fo, io, buf):
    """Process a supervisor event at ``(tnow, s)``: ``ev = 0`` arm in ``q``, ``1`` switch to ``k``, ``2`` end of dwell,
    ``3`` a sampled supervisor's switch to ``k`` (logged; no guards, no dwell end: engine/numba/sampled.py).

    Mirrors ``arm_after_switch`` / ``do_switch`` / ``end_of_dwell`` of the scipy
    engine.  Returns the new supervisor state and status.  The log has room for the
    (at most two) switches of one call: :func:`simulate_core` checks before each segment.
    """
    lo = -math.inf
    lo_t = -1
    hi = math.inf
    hi_t = -1
    dwell_end = math.inf
    status = ST_COMPLETED
    while True:
        if ev == 2:
            dwell_end = math.inf
            kk = band_of(levels, entry, s)
            if kk != -1 and kk != q:
                ev = 1
                k = kk
                continue
            lo, lo_t, hi, hi_t = dwell_guards(levels, entry, q, s)
            break
        if ev == 1 or ev == 3:
            if nsw >= max_switches:
                status = ST_MAX_SWITCHES
                break
            if keep_log:
                log_t[nsw] = tnow
                log_f[nsw] = q
                log_to[nsw] = k
                log_s[nsw] = s
            if nsw >= 1:
                g = tnow - last_sw
                if g < min_gap:
                    min_gap = g
            last_sw = tnow
            nsw += 1
            q = k
            if ev == 3:
                break
        # arm in q
        if sup_kind == KIND_HYSTERESIS:
            lo, lo_t, hi, hi_t = hysteresis_guards(levels, entry, q)
        elif sup_kind == KIND_DWELL:
            lo = -math.inf
            lo_t = -1
            hi = math.inf
            hi_t = -1
            T, raw = dwell_time(sysfn, dwell, q, s, buf)
            if math.isnan(T):
                status = dwell_error(q, tnow, raw, s, fo, io)
                break
            dwell_end = tnow + T
            if dwell_end <= tnow:
                ev = 2
                continue
        break
    return (q, lo, lo_t, hi, hi_t, dwell_end, nsw, last_sw, min_gap, status)


@_jit_inline
def _window_max(sysfn, op, m, kind, ta, h, y_old, F, nF, buf, n, tl, vals, cnt, level):
    """``level`` or, where ``logic.peak_window`` says the signal (``op`` 1: ``s``, 2: ``|u|``) may exceed it
    between the points ``vals``, the larger of ``level`` and its maximum there on the dense output."""
    wa, wb = peak_window(tl, vals, cnt, level)
    if wa < wb:
        _tm, vm = _extremum(sysfn, m, kind, ta, h, y_old, F, nF, buf, n, wa, wb, 1.0,
                            4.0 * EPS * max(1.0, abs(wb)), rt_int(200), op)
        if vm > level:
            return vm
    return level


@_jit  # a call, not inlined: the kernel's own compile stays small (docs/engines.md, "Compile time")
def _track(sysfn, m, has_ctrl, kind, ta, h, y_old, F, nF, buf, n, tl, sv, Xbf, cnt, peak_y, peak_u,
           settle_on, L, settle_t, uv):
    """Peaks and settling time over the evaluated points ``tl[0..cnt-1]`` (``track`` of the scipy engine).

    The peaks are maxima of the continuous signals: where one may lie between the points
    (``logic.peak_window``), it is searched on the dense output (docs/numerics.md, "Peaks").
    ``uv`` (``cnt`` entries) is scratch space for the values of ``|u|``.
    """
    for j in range(cnt):
        if sv[j] > peak_y:
            peak_y = sv[j]
    peak_y = _window_max(sysfn, rt_int(1), m, kind, ta, h, y_old, F, nF, buf, n, tl, sv, cnt, peak_y)
    if has_ctrl and cnt > 1:
        # the max over the samples in one sysfn call (op 6): the same peak as one op-2 call per sample
        v = sys_call(sysfn, 6, m, float(cnt), ptr(Xbf), ptr(tl))
        N = Xbf.shape[0] // tl.shape[0]
        u0 = sys_call(sysfn, 2, m, tl[0], ptr(y_old), ptr(buf))
        if u0 > v:  # after a switch: the new mode's |u| at the switch instant (scipy engine's track)
            v = u0
        if v >= peak_u:
            # a new peak of |u| in this step or at its start: the values at its points, and the window
            uv[0] = u0
            for j in range(1, cnt):
                uv[j] = sys_call(sysfn, 2, m, tl[j], ptr_at(Xbf, j * N), ptr(buf))
            v = _window_max(sysfn, rt_int(2), m, kind, ta, h, y_old, F, nF, buf, n, tl, uv, cnt, max(v, peak_u))
        if v > peak_u:
            peak_u = v
    if settle_on:
        jl = next_sample_level(sv[:cnt], L)
        if jl == cnt - 1:
            settle_t = math.nan
        elif jl >= 0:
            a = tl[jl]
            b = tl[jl + 1]
            fa = _s_at(sysfn, m, kind, ta, h, y_old, F, nF, a, buf, n) - L
            fb = _s_at(sysfn, m, kind, ta, h, y_old, F, nF, b, buf, n) - L
            if fa == 0.0 and fb == 0.0:
                settle_t = b
            elif fa < 0.0:
                settle_t = a
            else:
                r, _f, _ok = _brent(sysfn, m, kind, ta, h, y_old, F, nF, buf, n, L, a, b, fa, fb,
                                4.0 * 2.220446049250313e-16 * max(1.0, abs(b)), 4.0 * 2.220446049250313e-16, rt_int(100))
                settle_t = r
    return peak_y, peak_u, settle_t


@_jit_inline
def _interrupted(opt_i):
    """Whether to stop the run: 0 no, 1 the caller asked (``opt_i[OI_ABORT]``, a batch's worker thread), 2 a
    signal handler raised (Ctrl-C; only a run on the main thread looks, ``opt_i[OI_POLL]``: its exception is
    set, :func:`~.primitives.raise_pending`)."""
    if opt_i[OI_ABORT] != 0:
        return 1
    return 2 if opt_i[OI_POLL] != 0 and signal_raised() else 0


@_jit_inline
def _outputs(fo, io, z, n, t, peak_y, peak_u, settle_t, min_gap, status, n_steps, n_rhs, nsw, ie, q, keep_log):
    """The run's results into ``fo`` / ``io`` (``F_*``, ``I_*``) at its end, ``z`` its final augmented state."""
    fo[F_INT_Y2] = z[n]
    fo[F_INT_U2] = z[n + 1]
    fo[F_INT_TAIL_Y2] = z[n + 2]
    fo[F_PEAK_Y] = peak_y
    fo[F_PEAK_U] = peak_u
    fo[F_SETTLE] = settle_t
    fo[F_TFINAL] = t
    fo[F_MINGAP] = min_gap
    io[I_STATUS] = status
    io[I_STEPS] = n_steps
    io[I_RHS] = n_rhs
    io[I_NSW] = nsw
    io[I_NSAMP] = ie
    io[I_QFINAL] = q
    io[I_NLOG] = nsw if keep_log else 0
    io[I_SMP_N] = io[IS_SMP_K]
    io[I_SMP_FLIPS] = io[IS_SMP_FLIPS]


@_jit_inline
def _retry(t_bad, t_fail, ts, n_retry, max_step):
    """A non-finite value at ``t_fail`` in a segment's solver that started at ``ts``.

    Returns ``(t_bad, n_retry, give_up, max_step)``: the earliest failure so far, the retry
    count, whether to give up (more than 100 restarts, or the failure closer than 1e-12
    relative), and the step limit of the restart (half the distance to the failure).
    """
    t_bad = min(t_bad, t_fail)
    gap = t_bad - ts
    n_retry += 1
    give_up = n_retry > 100 or not gap > 1e-12 * max(1.0, abs(ts))
    return t_bad, n_retry, give_up, min(max_step, 0.5 * gap)


@_jit_inline
def _length_error(seg, t_fail, m, fo, io):
    """Record a user function's result of the wrong length (its code in ``seg``); returns ``ST_USER_ERROR``."""
    fo[F_TFAIL] = t_fail
    fo[F_BADVAL] = seg[SEG_CODE]
    io[I_FAILMODE] = m
    io[I_MSG] = UE_LENGTH
    return ST_USER_ERROR


@_jit_inline
def _lazy_quiet(svH, Xb, n_ev, n, lo, hi, peak_y, blow, M):
    """Whether the full dense output can change nothing the step records, judged on its Hermite part.

    ``svH[0..n_ev]``: ``|y|`` at the step's start (exact) and at the interior points on the
    Hermite part; ``M``: the bound on their gap to the full dense output (plus 64 ulp here).
    Quiet when, with every value moved by up to ``M``:

    * no guard fires at a point (``lo < s < hi``);
    * the excursion detector flags no triple: its parabola through ``s0, s1, s2`` rises at
      most ``w / 2`` above ``s1`` (``w = |s1 - s0| + |s2 - s1|``, vertex within the triple)
      and flags only a vertex within ``w`` of a level; so ``max + 1.5 w + 7 M < hi`` (and
      the mirror image for ``lo``) rules it out;
    * ``|y|`` stays below its peak so far, also between the points (the peak search of
      ``logic.peak_window`` uses the same detector), and ``|x|`` below half the blow-up level.
    """
    if not math.isfinite(M):
        return False
    smax = svH[0]
    for j in range(1, n_ev + 1):
        v = svH[j]
        if not math.isfinite(v):
            return False
        if v > smax:
            smax = v
    M = M + 64.0 * EPS * max(1.0, smax)
    if not smax + M < peak_y:
        return False
    for j in range(1, n_ev + 1):
        if not (svH[j] + M < hi and svH[j] - M > lo):
            return False
    for c in range(1, n_ev):
        s0 = svH[c - 1]
        s1 = svH[c]
        s2 = svH[c + 1]
        w = 1.5 * (abs(s1 - s0) + abs(s2 - s1)) + 8.0 * M
        if not (max(s0, s1, s2) + w < min(hi, peak_y) and min(s0, s1, s2) - w > lo):
            return False
    half = 0.5 * blow
    for j in range(1, n_ev + 1):
        for i in range(n):
            if not abs(Xb[j, i]) < half:
                return False
    return True


@_jit  # a call, not inlined: the kernel's own compile stays small (docs/engines.md, "Compile time")
def _lazy_calibrate(sysfn, m, hc, ta, h, y_old, F, sv, tl, Xbf, buf, n_ev, n, N, ncal, rs, ru):
    """The largest gap of ``|y|`` (and ``|u|``) between the Hermite part and the full dense output, per h^4.

    At the interior points of a full step (``sv``, the states in the rows of ``Xbf``: the
    full dense output; the rows 0-2 of ``F`` are its Hermite part; the end point is the
    same in both); the maximum with the segment's earlier calibrations (``ncal`` of them).
    """
    h4 = h * h * h * h
    ds = 0.0
    du = 0.0
    for j in range(1, n_ev):
        hermite_eval(ta, h, y_old, F, tl[j], buf, n)
        g = abs(sv[j] - sys_call(sysfn, 1, m, tl[j], ptr(buf), ptr(buf)))
        if not g <= ds:
            ds = g
        if hc:
            g = abs(sys_call(sysfn, 2, m, tl[j], ptr_at(Xbf, j * N), ptr(buf)) - sys_call(sysfn, 2, m, tl[j], ptr(buf), ptr(buf)))
            if not g <= du:
                du = g
    r = ds / h4 if h4 > 0.0 else math.inf
    if ncal == 0 or not r <= rs:
        rs = r
    r = du / h4 if h4 > 0.0 else math.inf
    if ncal == 0 or not r <= ru:
        ru = r
    return rs, ru


@_jit_inline
def _copy(dst, src, cnt):
    """``dst[:cnt] = src[:cnt]`` as a plain loop (a slice assignment would need numba's runtime)."""
    for i in range(cnt):
        dst[i] = src[i]


@_jit_inline
def _save_run(fo, io, t, s_cur, lo, hi, dwell_end, last_sw, min_gap, peak_y, peak_u, settle_t, t_run, h_prev, q,
              tail_on, lo_t, hi_t, nsw, n_steps, n_rhs, ie, ib, dir0):
    """Save a run's state between two segments when its log is full (``FS_*``, ``IS_*``; status ``ST_LOG_FULL``):
    the caller grows the log and the run resumes from it (:func:`_saved_run`)."""
    fo[FS_T] = t
    fo[FS_S] = s_cur
    fo[FS_LO] = lo
    fo[FS_HI] = hi
    fo[FS_DWELL_END] = dwell_end
    fo[FS_LAST_SW] = last_sw
    fo[FS_MIN_GAP] = min_gap
    fo[FS_PEAK_Y] = peak_y
    fo[FS_PEAK_U] = peak_u
    fo[FS_SETTLE_T] = settle_t
    fo[FS_T_RUN] = t_run
    fo[FS_H_PREV] = h_prev
    io[IS_Q] = q
    io[IS_TAIL] = 1 if tail_on else 0
    io[IS_LO_T] = lo_t
    io[IS_HI_T] = hi_t
    io[IS_NSW] = nsw
    io[IS_STEPS] = n_steps
    io[IS_RHS] = n_rhs
    io[IS_IE] = ie
    io[IS_IB] = ib
    io[IS_DIR0] = dir0
    io[I_NSW] = nsw
    io[I_STATUS] = ST_LOG_FULL


@_jit_inline
def _saved_run(fo, io):
    """The state :func:`_save_run` saved, in its order (``t`` ... ``dir0``)."""
    return (fo[FS_T], fo[FS_S], fo[FS_LO], fo[FS_HI], fo[FS_DWELL_END], fo[FS_LAST_SW], fo[FS_MIN_GAP], fo[FS_PEAK_Y],
            fo[FS_PEAK_U], fo[FS_SETTLE_T], fo[FS_T_RUN], fo[FS_H_PREV], io[IS_Q], io[IS_TAIL] != 0, io[IS_LO_T],
            io[IS_HI_T], io[IS_NSW], io[IS_STEPS], io[IS_RHS], io[IS_IE], io[IS_IB], io[IS_DIR0])
