"""The compiled hybrid loop: one run (:func:`simulate_core`) and a batch of runs on one thread (:func:`batch_core`).

The algorithm and its semantics are those of :mod:`supervisory.engine.scipy_engine` (augmented
state with the quadrature states inside the error control, breakpoints at ``t1``, the start of
the ``J_a`` window and dwell ends, interior sign checks of every step's dense output, Brent root
location to ~4 eps on the interpolant followed by an ulp nudge until the guard has fired, a
solver restart after each switch, the same statuses); docs/numerics.md describes them.
"""

from __future__ import annotations

import math

import numpy as np

from .. import dense_check
from .crossing import _first_event, _locate
from .events import (
    _copy, _interrupted, _lazy_calibrate, _lazy_quiet, _length_error, _outputs, _retry, _save_run, _saved_run, _supervise,
    _track,
)
from .kernel import (
    DENSE_PREPARE, DENSE_ROWS, STEP_IMPL, STEP_NON_FINITE, STEP_TOO_SMALL, dense_eval, dense_rows,
    hermite_eval, select_initial_step, step_impl,
)
from .layout import (
    F_TFAIL, F_TLAST, HP_NORM, HP_PEND, I_DENSE_REJECT, I_FAILMODE, I_MSG, I_Q0, I_RESUME, I_STATUS, LZ_AGE, LZ_SF, NFO, NIO,
    OF_BLOW, OF_DELAY, OF_ERR_EXP, OF_FIRST_STEP, OF_MAX_STEP, OF_PERIOD, OF_RTOL, OF_SETTLE, OF_T0, OF_T1, OF_TAIL,
    OI_HOLD, OI_KEEP_LOG, OI_KIND, OI_LAZY, OI_MAX_STEPS, OI_MAX_SWITCHES, OI_NEV, OI_NS, OI_NU, OI_ORDER_E,
    OI_RESTART, OI_SUP_KIND, RESTART_PREVIOUS, ST_BLOW_UP, ST_COMPLETED, ST_INTERRUPTED, ST_NON_FINITE,
    ST_STEP_SIZE,
)
from .outline import DENSE_PREPARE_AT, INITIAL_STEP_AT, LAZY_CALIBRATE_AT, LOCATE_AT, TRACK_AT
from .primitives import (
    EPS, FLAG_CLAMP, FLAG_TAIL, KIND_DOP853, KIND_DWELL, KIND_FIXED, KIND_HYSTERESIS, POLL_RHS, SEG_CODE, SEG_SIZE,
    SEG_THI, SEG_TLO, _jit, addr_of, atomic_next, dense_consistent, eval_aug, hermite_rows, hysteresis_guards,
    call_at, interval_of, ptr, raise_pending, rt_int, specialised, sys_call,
)
from .sampled import _smp_at, hold_u, smp_instant, smp_next

SAMPLED = False  # this copy of simulate_core runs a sampled supervisor (a constant of each copy, KERNELS)


@_jit
def simulate_core(fns, sysj, A, C, B, E0, E1, Dn, opt_f, opt_i, x0, atol, levels, entry, mode_index, has_ctrl,
                  dwell, bps, te, work, fo, io, log_t, log_f, log_to, log_s, samp_t, samp_x, samp_q, x_last, ys, ss,
                  smp_t, smp_noise, smp_quant, rec_sm, rec_st, rec_q):
    """One run of the hybrid loop, written into the caller's arrays (nothing is allocated here).

    ``fns``: the address of the copy's table of callees (:mod:`.outline`: the large callees are called
    at their addresses, not linked into this kernel); ``sysj``: the address of the system's table (calls
    of its compiled ``sysfn`` go through it, :func:`~.primitives.sys_call`).
    ``opt_f``, ``opt_i``: the scalar options (``OF_*``, ``OI_*``); ``first_step`` and
    ``settle`` are NaN when not given; ``dwell[q]`` is NaN where the dwell time comes
    from ``sysfn(3, q, s)``.  ``bps``: the declared breakpoints inside ``(t0, t1)``, increasing
    (every segment ends at the next one).  ``work`` holds :func:`work_size` floats.  Results go to
    ``fo`` / ``io`` (``F_*``, ``I_*``), the log (room for ``log_t.shape[0]`` switches),
    the samples at ``te`` and their outputs ``ys`` / norms ``ss`` (``ys`` may have
    fewer rows than ``te``: then only those).

    When the log is full the run stops between two segments with ``io[I_STATUS] =
    ST_LOG_FULL`` and its state saved in ``fo`` / ``io`` (a held control's in ``work``); the caller
    passes larger log arrays (holding the entries so far), the same ``work`` and ``io[I_RESUME] = 1``
    and the run continues exactly where it stopped (the same numbers as with a large enough log at once).
    """
    sysfn = sysj  # the jit entry address of the system function (primitives.sys_call)
    t0 = opt_f[OF_T0]
    t1 = opt_f[OF_T1]
    rtol = opt_f[OF_RTOL]
    max_step = opt_f[OF_MAX_STEP]
    first_step = opt_f[OF_FIRST_STEP]
    settle = opt_f[OF_SETTLE]
    tail_start = opt_f[OF_TAIL]
    blow = opt_f[OF_BLOW]
    error_exponent = opt_f[OF_ERR_EXP]
    kind = opt_i[OI_KIND]
    ns = opt_i[OI_NS]
    order_e = opt_i[OI_ORDER_E]
    max_switches = opt_i[OI_MAX_SWITCHES]
    max_steps = opt_i[OI_MAX_STEPS]
    n_ev = opt_i[OI_NEV]
    sup_kind = opt_i[OI_SUP_KIND]
    keep_log = opt_i[OI_KEEP_LOG] != 0
    restart_prev = opt_i[OI_RESTART] == RESTART_PREVIOUS
    lazy = opt_i[OI_LAZY] != 0 and kind == KIND_DOP853
    # a sampled supervisor (docs/sampled.md): decisions at the instants smp_t, no guards, no event search
    # (the copy's constant SAMPLED: in the other copy these branches are pruned before typing, KERNELS)
    period = opt_f[OF_PERIOD]
    delay = opt_f[OF_DELAY]
    # ... that holds the control: x' = plant(t, x, u_held, d) in the modes with a control (sysfn op 0 with
    # m < 0: the address of hb = [mode, u_held...])
    hold = SAMPLED and opt_i[OI_HOLD] != 0
    nu = opt_i[OI_NU] if hold else 0
    n = x0.shape[0]
    N = n + 3
    S = A.shape[0]
    nF = 7 if kind == KIND_DOP853 else Dn.shape[1]
    # work arrays: views of the caller's block
    o = 0
    K = work[o:o + S * N].reshape((S, N))
    o += S * N
    Fd = work[o:o + nF * N].reshape((nF, N))
    o += nF * N
    f = work[o:o + N]
    o += N
    y = work[o:o + N]
    o += N
    y_new = work[o:o + N]
    o += N
    wrk = work[o:o + N]
    o += N
    work2 = work[o:o + N]
    o += N
    buf = work[o:o + N]
    o += N
    z = work[o:o + N]
    o += N
    z_run = work[o:o + N]
    o += N
    tl = work[o:o + n_ev + 1]
    o += n_ev + 1
    sv = work[o:o + n_ev + 1]
    o += n_ev + 1
    Xbf = work[o:o + (n_ev + 1) * N]  # the rows of Xb, flat (for sysfn's ops 5 and 6)
    Xb = Xbf.reshape((n_ev + 1, N))
    o += (n_ev + 1) * N
    frac = work[o:o + n_ev]  # (j + 1) / n_ev, computed once (the same values as in the loop)
    o += n_ev
    svH = work[o:o + n_ev + 1]  # |y| at the interior points on the Hermite part (lazy dense output)
    o += n_ev + 1
    seg = work[o:o + SEG_SIZE]  # the segment descriptor of eval_aug
    o += SEG_SIZE
    hb = work[o:o + (1 + nu if hold else 0)]  # a held control: the mode in effect, then its held u (uh)
    uh = hb[1:]
    o += hb.shape[0]
    hp = work[o:o + (HP_PEND + nu if hold else 0)]  # the held control's norm, the pending one and its norm (HP_*)
    o += hp.shape[0]
    ybuf = work[o:o + work.shape[0] - o]  # the rest: a sampled supervisor's measured output
    svH1 = svH[1:]
    Xbf1 = Xbf[N:]
    sv1 = sv[1:]
    cap = log_t.shape[0]
    nte = te.shape[0]
    nbp = bps.shape[0]
    settle_on = not math.isnan(settle)

    if io[I_RESUME] != 0:
        io[I_RESUME] = 0
        for j in range(n_ev):
            frac[j] = (j + 1) / n_ev
        (t, s_cur, lo, hi, dwell_end, last_sw, min_gap, peak_y, peak_u, settle_t, t_run, h_prev, q, tail_on, lo_t,
         hi_t, nsw, n_steps, n_rhs, ie, ib, dir0) = _saved_run(fo, io)
        status = ST_COMPLETED
    else:
        for i in range(work.shape[0]):
            work[i] = 0.0
        for i in range(fo.shape[0]):
            fo[i] = 0.0
        for i in range(io.shape[0]):
            io[i] = 0
        for i in range(n):
            x_last[i] = 0.0
        _copy(z, x0, n)
        for j in range(n_ev):
            frac[j] = (j + 1) / n_ev
        t = t0
        s_cur = sys_call(sysfn, 1, 0, t0, ptr(z), ptr(buf))
        q = 0 if sup_kind == KIND_FIXED else interval_of(levels, s_cur)
        io[I_Q0] = q
        tail_on = t >= tail_start
        lo = -math.inf
        lo_t = -1
        hi = math.inf
        hi_t = -1
        dwell_end = math.inf
        nsw = 0
        last_sw = math.nan
        min_gap = math.inf
        n_steps = 0
        n_rhs = 0
        ie = 0
        ib = 0
        h_prev = math.nan
        dir0 = 0
        peak_y = s_cur
        peak_u = sys_call(sysfn, 2, mode_index[q], t0, ptr(z), ptr(buf)) if has_ctrl[mode_index[q]] else 0.0
        settle_t = math.nan
        if settle_on and s_cur < settle:
            settle_t = t0
        status = ST_COMPLETED
        t_run = t
        _copy(z_run, z, N)

        if SAMPLED:
            if hold:  # before the first effect: the power-up mode's output at (t0, x0) is held
                status = hold_u(sysfn, mode_index[q], has_ctrl[mode_index[q]], t0, z, uh, rt_int(0), rt_int(HP_NORM),
                                hp, fo, io)
                peak_u = hp[HP_NORM]
            if status == ST_COMPLETED and smp_t.shape[0] > 0 and smp_t[0] == t0 and delay == 0.0:
                # the first sample at t0 decides the initial interval at once (no switch)
                qn, status = smp_instant(sysfn, t0, z, ybuf, buf, smp_t, smp_noise, smp_quant, period, delay,
                                         sup_kind, levels, entry, dwell, fo, io, rec_sm, rec_st, rec_q, hold,
                                         mode_index, has_ctrl, uh, hp)
                if qn >= 0:
                    q = qn
                io[I_Q0] = q
                if hold:
                    peak_u = hp[HP_NORM]
                else:
                    peak_u = sys_call(sysfn, 2, mode_index[q], t0, ptr(z), ptr(buf)) if has_ctrl[mode_index[q]] else 0.0
        elif sup_kind == KIND_HYSTERESIS:
            lo, lo_t, hi, hi_t = hysteresis_guards(levels, entry, q)
        elif sup_kind == KIND_DWELL:
            (q, lo, lo_t, hi, hi_t, dwell_end, nsw, last_sw, min_gap, status) = _supervise(
                rt_int(0), rt_int(-1), t0, s_cur, q, sup_kind, levels, entry, dwell, sysfn, max_switches, rt_int(nsw), last_sw, min_gap,
                keep_log, log_t, log_f, log_to, log_s, fo, io, buf)

    next_poll = n_rhs + POLL_RHS
    raised = False
    while t < t1 and status == ST_COMPLETED:
        if keep_log and nsw + 4 > cap:
            # the log is full: save the state between two segments, the caller grows the log and resumes
            _save_run(fo, io, t, s_cur, lo, hi, dwell_end, last_sw, min_gap, peak_y, peak_u, settle_t, t_run, h_prev, q,
                      tail_on, lo_t, hi_t, nsw, n_steps, n_rhs, ie, ib, dir0)
            return
        # a switch exactly at the start of the J_a window opens the window too
        if not tail_on and t >= tail_start:
            tail_on = True
        if SAMPLED:
            q, lo, lo_t, hi, hi_t, dwell_end, nsw, last_sw, min_gap, status = _smp_at(
                sysfn, t, z, s_cur, q, ybuf, buf, smp_t, smp_noise, smp_quant, period, delay, sup_kind, levels, entry,
                dwell, max_switches, nsw, last_sw, min_gap, keep_log, log_t, log_f, log_to, log_s, fo, io, rec_sm,
                rec_st, rec_q, hold, mode_index, has_ctrl, uh, hp)
            if hold and hp[HP_NORM] > peak_u:  # the held control's peak: taken when it takes effect
                peak_u = hp[HP_NORM]
            if status != ST_COMPLETED:
                break
        m = mode_index[q]
        # |u| is followed along the steps unless it is held (constant on the segment, its peak taken above)
        hc = has_ctrl[m] and not hold
        while ie < nte and te[ie] <= t:
            samp_t[ie] = te[ie]
            _copy(samp_x[ie], z, n)
            samp_q[ie] = q
            ie += 1
        nb_ = t1
        if not tail_on and tail_start > t:
            nb_ = min(nb_, tail_start)
        if dwell_end > t:
            nb_ = min(nb_, dwell_end)
        if SAMPLED:
            nb_ = min(nb_, smp_next(t, smp_t, fo, io))
        # declared breakpoints: the segment ends at the next one; the user's functions are evaluated
        # one ulp inside a breakpoint that bounds the segment (their one-sided values there)
        while ib < nbp and bps[ib] <= t:
            ib += 1
        seg[SEG_TLO] = np.nextafter(t, math.inf) if (ib > 0 and bps[ib - 1] == t) else -math.inf
        seg[SEG_THI] = math.inf
        seg[SEG_CODE] = 0.0
        if ib < nbp and bps[ib] <= nb_:
            nb_ = bps[ib]
            seg[SEG_THI] = np.nextafter(nb_, -math.inf)
        flags = (FLAG_TAIL if tail_on else 0) | (
            FLAG_CLAMP if (seg[SEG_TLO] > -math.inf or seg[SEG_THI] < math.inf) else 0)
        # the mode the right-hand side is evaluated in: with a held control, minus the address of hb = [m, u]
        # (sysfn op 0 drives m's plant with u there; every other call keeps m)
        me = m
        if hold and has_ctrl[m]:
            hb[0] = m
            me = -addr_of(hb)
        # --- a fresh solver on [t, nb_]; a mode that fails (NaN/Inf) inside a step is restarted from the
        # last finite state with max_step half the distance to the failure (at most 100 restarts per
        # segment), so that the failure time is located, as in the scipy engine
        t_bad = math.inf
        n_retry = 0
        ms = max_step
        need = True
        ts = t
        _copy(y, z, N)
        s_prev = s_cur
        switched = False
        nf_stop = False
        dense_rejected = False  # the last step tried was rejected for an inconsistent dense output
        lz_ncal = 0  # calibrations of the lazy dense output in this segment (none: every step is full)
        lz_age = 0
        lz_rs = 0.0
        lz_ru = 0.0
        while True:
            if need:
                need = False
                lz_ncal = 0  # a fresh solver (a segment's start or a restart after a failure): recalibrate
                ok = eval_aug(sysfn, me, flags, seg, ts, y, f)
                n_rhs += 1
                if ok:
                    if not math.isnan(first_step):
                        h_abs = min(first_step, nb_ - ts, ms)
                    elif ms < max_step:
                        h_abs = min(ms, nb_ - ts)
                    elif restart_prev and h_prev > 0.0:
                        # restart_step="previous": the step-size proposal of the last accepted step
                        h_abs = min(h_prev, nb_ - ts, ms)
                    else:
                        h_abs, ok = INITIAL_STEP_AT(fns, sysfn, me, flags, seg, ts, y, nb_, ms, f, order_e, rtol,
                                                           atol, wrk, work2)
                        n_rhs += 1
                        if not ok:
                            t_bad = min(t_bad, ts + h_abs)
                else:
                    t_bad = min(t_bad, ts)
                if not ok and seg[SEG_CODE] != 0.0:
                    status = _length_error(seg, ts if math.isinf(t_bad) else t_bad, m, fo, io)
                    break
                if not ok:
                    t_bad, n_retry, nf_stop, ms = _retry(t_bad, t_bad, ts, rt_int(n_retry), max_step)
                    if nf_stop:
                        break
                    need = True
                    continue
            code, t_new, h_abs, h, nev = step_impl(sysfn, me, flags, seg, kind, ts, y, f, h_abs, nb_, ms, rtol,
                                                     atol, error_exponent, A, C, B, E0, E1, ns, K, y_new, wrk)
            n_rhs += nev
            if code == STEP_NON_FINITE and seg[SEG_CODE] != 0.0:
                status = _length_error(seg, t_new, m, fo, io)
                break
            if code == STEP_NON_FINITE:
                t_bad, n_retry, nf_stop, ms = _retry(t_bad, t_new, ts, rt_int(n_retry), max_step)
                if nf_stop:
                    break
                need = True
                continue
            if code == STEP_TOO_SMALL:
                if math.isfinite(t_bad):  # the step collapsed while closing in on a failure of the mode
                    nf_stop = True
                    break
                status = ST_STEP_SIZE
                fo[F_TFAIL] = ts
                io[I_FAILMODE] = m
                io[I_MSG] = 2 if dense_rejected else 0
                break
            n_steps += 1
            if n_steps > max_steps:
                status = ST_STEP_SIZE
                fo[F_TFAIL] = t_new
                io[I_FAILMODE] = m
                io[I_MSG] = 1
                break
            if n_rhs >= next_poll:  # Ctrl-C? (events._interrupted) the run ends at its last step, this one unused
                next_poll = n_rhs + POLL_RHS
                stop = _interrupted(opt_i)
                if stop != 0:
                    raised = stop == 2
                    status = ST_INTERRUPTED
                    n_steps -= 1
                    break
            ta = ts
            tb = t_new
            # the interior points of the step (the same for the Hermite screen and the full dense output)
            tl[0] = ta
            for j in range(n_ev - 1):
                tl[j + 1] = ta + (tb - ta) * frac[j]
            tl[n_ev] = tb
            quiet = False
            if lazy and dir0 == 0 and lz_ncal > 0 and lz_age < LZ_AGE and not settle_on and not (ie < nte and te[ie] <= tb):
                # DOP853's 3 extra dense-output stages only where an interpolated value can matter: the
                # interior points on the cubic Hermite part of the dense output first (its first 3 rows),
                # the full dense output only if a guard, a peak, the blow-up level or a sample is within
                # reach of them (_lazy_quiet), with the gap calibrated on a full step of this segment
                hermite_rows(h, y, y_new, K, ns, Fd, rt_int(0), n)
                svH[0] = s_prev
                for j in range(n_ev):
                    hermite_eval(ta, h, y, Fd, tl[j + 1], Xb[j + 1], n)
                sys_call(sysfn, 5, m, float(n_ev), ptr(Xbf1), ptr(svH1))
                h4 = h * h * h * h
                quiet = _lazy_quiet(svH, Xb, n_ev, n, lo, hi, peak_y, blow, LZ_SF * lz_rs * h4)
                if quiet and hc:
                    vu = sys_call(sysfn, 6, m, float(n_ev + 1), ptr(Xbf), ptr(tl))
                    quiet = vu + LZ_SF * lz_ru * h4 + 64.0 * EPS * abs(vu) < peak_u
                    if quiet:  # (and |u| at the start below its peak: _track searches after a record there)
                        quiet = sys_call(sysfn, 2, m, ta, ptr(y), ptr(buf)) < peak_u
            finished = t_new - nb_ >= 0
            if quiet:
                lz_age += 1
                h_prev = h_abs
                sv[n_ev] = svH[n_ev]  # (the full dense output's value too: both are y_old + (y_new - y_old))
            else:
                ok, t_stage = DENSE_PREPARE_AT(fns, sysfn, me, flags, seg, kind, ta, h, y, y_new, K, A, C, Dn, ns, Fd, wrk)
                if kind == KIND_DOP853:
                    n_rhs += S - ns - 1
                if not ok and seg[SEG_CODE] != 0.0:
                    status = _length_error(seg, t_stage, m, fo, io)
                    break
                if not ok:  # DOP853's extra dense-output stages
                    t_bad, n_retry, nf_stop, ms = _retry(t_bad, t_stage, ts, rt_int(n_retry), max_step)
                    if nf_stop:
                        break
                    need = True
                    continue
                if kind == KIND_DOP853 and not dense_consistent(K, dense_check.N_MAIN_DOP853, S, h, y, y_new,
                                                                   atol, rtol, N):
                    # the extra stages saw what the step's main stages did not (a feature narrower than
                    # the step): this interpolant is not used; the step is retried with half its size
                    n_steps -= 1
                    io[I_DENSE_REJECT] += 1
                    dense_rejected = True
                    h_abs = 0.5 * abs(h)
                    continue
                dense_rejected = False
                h_prev = h_abs
                # interior points of the dense output
                sv[0] = s_prev
                jb = -1
                for j in range(n_ev):
                    dense_eval(kind, ta, h, y, Fd, nF, tl[j + 1], Xb[j + 1], n)
                    if jb < 0:
                        for i in range(n):
                            if abs(Xb[j + 1, i]) > blow:
                                jb = j
                                break
                if jb >= 0:
                    status = ST_BLOW_UP
                    fo[F_TFAIL] = tl[jb + 1]
                    io[I_FAILMODE] = m
                    break
                # |y| at the n_ev points in one sysfn call (op 5: the same values as one op-1 call per point)
                sys_call(sysfn, 5, m, float(n_ev), ptr(Xbf1), ptr(sv1))
                fin = True
                for j in range(n_ev):
                    if not math.isfinite(sv[j + 1]):
                        fin = False
                if not (fin and math.isfinite(sv[0])):
                    status = ST_NON_FINITE
                    fo[F_TFAIL] = tb
                    io[I_FAILMODE] = m
                    io[I_MSG] = 2
                    break
                i, which, a, b, _need = _first_event(sysfn, m, kind, ta, h, y, Fd, nF, buf, n, tl, sv, lo, hi, dir0,
                                                     n_ev, True)
                dir0 = 0
                if i > 0:
                    target = lo_t if which < 0 else hi_t
                    # the full state at the switch needs the dense rows of the quadrature states
                    dense_rows(kind, h, y, y_new, K, Dn, ns, Fd, n, N)
                    status, r, sr, ie, peak_y, peak_u, settle_t = LOCATE_AT(
                        fns, fns, sysfn, m, hc, kind, ta, h, y, Fd, nF, buf, n, N, i, which, a, b, lo, hi, tl, sv, Xb, Xbf, work2,
                        te, ie, samp_t, samp_x, samp_q, q, peak_y, peak_u, settle_on, settle, settle_t, svH, fo, io)
                    if status != ST_COMPLETED:
                        break
                    t = r
                    _copy(z, work2, N)
                    s_cur = sr
                    t_run = r
                    _copy(z_run, work2, N)
                    (q, lo, lo_t, hi, hi_t, dwell_end, nsw, last_sw, min_gap, status) = _supervise(
                        rt_int(1), rt_int(target), r, sr, q, sup_kind, levels, entry, dwell, sysfn, max_switches, nsw, last_sw, min_gap,
                        keep_log, log_t, log_f, log_to, log_s, fo, io, buf)
                    dir0 = which
                    switched = True
                    break
                while ie < nte and (te[ie] < tb or ((not finished) and te[ie] == tb)):
                    samp_t[ie] = te[ie]
                    dense_eval(kind, ta, h, y, Fd, nF, te[ie], buf, n)
                    _copy(samp_x[ie], buf, n)
                    samp_q[ie] = q
                    ie += 1
                peak_y, peak_u, settle_t = TRACK_AT(fns, sysfn, m, hc, kind, ta, h, y, Fd, nF, buf, n, tl, sv, Xbf, n_ev + 1,
                                                  peak_y, peak_u, settle_on, settle, settle_t, svH)
                if lazy and not settle_on and not (ie < nte and te[ie] <= tb + (tb - ta)):
                    # calibrate on this full step (unless a sample lies within the next step's likely
                    # span): the largest gap between the Hermite part and the full dense output at the
                    # interior points, per h^4
                    lz_rs, lz_ru = LAZY_CALIBRATE_AT(fns, sysfn, m, hc, ta, h, y, Fd, sv, tl, Xbf, buf, n_ev, n, N, rt_int(lz_ncal),
                                                   lz_rs, lz_ru)
                    lz_ncal += 1
                    lz_age = 0
            t_run = tb
            _copy(z_run, y_new, N)
            s_prev = sv[n_ev]
            _copy(y, y_new, N)
            _copy(f, K[ns], N)
            ts = t_new
            if finished:
                break
            if tb > t_bad:
                # past a transient failure: back to the normal step limit
                t_bad = math.inf
                n_retry = 0
                ms = max_step
                need = True
        if nf_stop:
            status = ST_NON_FINITE
            fo[F_TFAIL] = t_bad
            fo[F_TLAST] = ts
            _copy(x_last, y, n)
            io[I_FAILMODE] = m
            io[I_MSG] = 1
        if status != ST_COMPLETED:
            break
        if switched:
            continue
        t = nb_
        _copy(z, y, N)
        s_cur = s_prev
        if tail_start <= t and not tail_on:
            tail_on = True
        if dwell_end <= t:
            (q, lo, lo_t, hi, hi_t, dwell_end, nsw, last_sw, min_gap, status) = _supervise(
                rt_int(2), rt_int(-1), t, s_cur, q, sup_kind, levels, entry, dwell, sysfn, max_switches, nsw, last_sw, min_gap,
                keep_log, log_t, log_f, log_to, log_s, fo, io, buf)
    if SAMPLED and status == ST_COMPLETED and t >= t1:  # a sample (or an effect) exactly at t1
        q, lo, lo_t, hi, hi_t, dwell_end, nsw, last_sw, min_gap, status = _smp_at(
            sysfn, t, z, s_cur, q, ybuf, buf, smp_t, smp_noise, smp_quant, period, delay, sup_kind, levels, entry,
            dwell, max_switches, nsw, last_sw, min_gap, keep_log, log_t, log_f, log_to, log_s, fo, io, rec_sm,
            rec_st, rec_q, hold, mode_index, has_ctrl, uh, hp)
        if hold and hp[HP_NORM] > peak_u:
            peak_u = hp[HP_NORM]
    if status != ST_COMPLETED:
        t = t_run
        _copy(z, z_run, N)
    while ie < nte and te[ie] <= t:
        samp_t[ie] = te[ie]
        _copy(samp_x[ie], z, n)
        samp_q[ie] = q
        ie += 1
    _outputs(fo, io, z, n, t, peak_y, peak_u, settle_t, min_gap, status, n_steps, n_rhs, nsw, ie, q, keep_log)
    # the sampled outputs and their norms (sysfn op 4), in the same call
    for j in range(min(ie, ys.shape[0])):
        ss[j] = sys_call(sysfn, 4, 0, 0.0, ptr(samp_x[j]), ptr(ys[j]))
    raise_pending(raised)  # the outputs are written: the signal handler's exception, to the caller


@_jit
def batch_core(core, fns, sysj, A, C, B, E0, E1, Dn, opt_f, opt_i, X0, atol, levels, entry, mode_index,
               has_ctrl, dwell, bps, counter, out_f, out_i, work, fo, io, x_last, smp_t, smp_noise, smp_quant):
    """Runs of a batch (rows of ``X0``) without logs or samples, on one thread; fills rows of ``out_f`` / ``out_i``.

    Each thread takes the next run from the shared ``counter`` (an atomic increment), so
    the threads stay busy until the last run (no static chunks, no return to Python).
    Every run is the very compiled :func:`simulate_core` of a single run (``keep_log=False``),
    called at its address ``core`` (:func:`~.primitives.call_at`: one batch kernel for every
    method family, and ``simulate_core`` is not compiled a second time into it).
    """
    R = X0.shape[0]
    n = X0.shape[1]
    te = fo[:0]
    logf = fo[:0]
    logi = io[:0]
    sx = work[:0].reshape((0, n))
    sq = io[:0]
    while True:
        r = atomic_next(counter)
        if r >= R:
            break
        io[I_RESUME] = 0
        call_at(core, fns, sysj, A, C, B, E0, E1, Dn, opt_f, opt_i, X0[r], atol, levels, entry, mode_index,
                has_ctrl, dwell, bps, te, work, fo, io, logf, logi, logi, logf, te, sx, sq, x_last, sx, te,
                smp_t, smp_noise, smp_quant, te, te, logi)
        if io[I_STATUS] == ST_INTERRUPTED:  # stopped by the caller (OI_ABORT): this run is not kept, none follows
            break
        for k in range(NFO):
            out_f[r, k] = fo[k]
        for k in range(NIO):
            out_i[r, k] = io[k]


# The copies of simulate_core, compiled only when a run needs them: KERNELS[gen, sampled] calls DOP853's
# generated step and dense output (gen: opt_i[OI_GEN]) or the generic tableau's (DOPRI5, any other), for
# a sampled supervisor or not (opt_i[OI_SAMPLED]); batch_core calls any of them at its address.
KERNELS = {(g, smp): specialised(simulate_core, ("__dop853" if g else "__generic") + ("_sampled" if smp else ""),
                                 step_impl=STEP_IMPL[g], dense_rows=DENSE_ROWS[g], SAMPLED=smp)
           for g in (True, False) for smp in (False, True)}

# The functions of the copies' tables of callees (engine/numba/outline.py, in its slot order): DOP853's
# generated step and dense output (gen) or the generic tableau's, and the callees the copies share
OUTLINED = {g: (DENSE_PREPARE[g], _locate, _track, select_initial_step, _lazy_calibrate)
            for g in (True, False)}
# The copies' largest linked callees (outline.LINKED_SIGNATURES' order), which the compile helper compiles first
LINKED = {g: (STEP_IMPL[g], _first_event, DENSE_ROWS[g]) for g in (True, False)}
