"""The compiled hybrid loop of method ``"expm"``: linear modes stepped by their exact propagators.

Every mode of a linear family is ``X' = M X + c`` (``params["model"]["closed_loop"]``, d = 0); on the
augmented state ``x̃ = [X, σ]`` it is ``x̃' = M̃ x̃`` and a step of size ``h`` is ``x̃ ← Φ(h) x̃`` with
``Φ(h) = e^{M̃ h}``, exact up to rounding (docs/engines.md, "Linear modes, exactly").  The supervisor's rules,
the guards' interior sign checks, the excursion detector, the root location, the peaks and the statuses
are those of :func:`.loop.simulate_core`; only the solver differs:

* a mode's base step is ``h_0 = min(max_step, 2 / ||M̃||_1)`` (cut at the segment's end); a quiet step
  (below) lets the next one climb a level, ``h_0 2^k``, up to the mode's highest (points at most
  ``1 / ρ(M̃)`` apart, :mod:`supervisory.engine.expm`); the interior points of a step are
  ``Φ(j h / n_ev) x̃`` and the quadratures ``∫|y|²``, ``∫|u|²`` the quadratic forms ``x̃ᵀ W x̃`` with
  ``W = ∫_0^h Φᵀ Q Φ`` (Van Loan), all computed once per mode and level in Python;
* where a value between the points can matter (a guard, an excursion, a peak, the settling level, a
  sample: :func:`.events._lazy_quiet` on the exact points) the step is the base step (a higher one is
  taken again from its start at the base level) and its dense output is the Taylor polynomial of
  ``e^{M̃ θ h} x̃`` (:func:`_taylor`: ``h ||M̃||_1 ≤ 2``, truncated where its remainder is below an eighth
  of an ulp of its largest term), in the polynomial form of :func:`.kernel.dense_eval`, so that the
  root and extremum searches of :mod:`.roots` run on it unchanged.

The arguments are :func:`.loop.simulate_core`'s (one batch kernel calls either at its address); the
tableau slots carry this method's arrays (:func:`supervisory.engine.expm.matrices`): per mode ``m``,
``A[3 m (n+1):3 (m+1) (n+1)]`` holds ``M̃ᵀ``, ``C̃ᵀ``, ``Ũᵀ`` (the Taylor dense output's), ``Dn`` the step
matrices ``G = [Φ(h/n_ev)[:n]; ...; Φ(h)[:n]; W_y; W_u; C̃; C̃ Φ(h/n_ev); ...; C̃ Φ(h)]ᵀ`` of each level (one
product ``Gᵀ x̃`` gives a step's points, quadratures and outputs), ``C[m L + k]`` the step of level ``k`` (``L`` levels), and
``B = [rows of C̃, rows of Ũ, L, then per mode ||M̃||_1, its highest level, ||Ũ||_2, σ]``; the constant
component of ``x̃`` is ``σ`` (it balances an affine term against the dynamics, engine/expm.py).
"""

from __future__ import annotations

import math


from .crossing import _first_event, _locate
from .events import _copy, _interrupted, _lazy_quiet, _outputs, _save_run, _saved_run, _supervise, _track, _window_max
from .kernel import dense_eval
from .layout import (
    F_TFAIL, I_FAILMODE, I_MSG, I_Q0, I_RESUME, OF_BLOW, OF_SETTLE, OF_T0, OF_T1, OF_TAIL, OI_KEEP_LOG,
    OI_MAX_STEPS, OI_MAX_SWITCHES, OI_NEV, OI_SUP_KIND, ST_BLOW_UP, ST_COMPLETED, ST_INTERRUPTED, ST_NON_FINITE, ST_STEP_SIZE,
)
from .primitives import (
    EPS, KIND_DWELL, KIND_FIXED, KIND_HYSTERESIS, KIND_POLY, _jit, _jit_inline, hysteresis_guards,
    interval_of, peak_window, ptr, raise_pending, rt_int, specialised, sys_call,
)
from .roots import _extremum
from .taylor import NT, _matvec_t, _taylor, _taylor_quad

BOUND_MARGIN = 1e-6
"""The relative margin of ``√V`` in :func:`_coasts` (that of the bounds: :data:`supervisory.engine.expm.BOUND_MARGIN`)."""

INFO = 8
"""Entries per mode in ``B`` (:data:`supervisory.engine.expm.INFO`)."""

KIND_TAYLOR = KIND_POLY
"""The dense output's form: :func:`.kernel.dense_eval`'s polynomial ``y_old + h Σ_k F[k] θ^(k+1)``."""

POLL_STEPS = 256
"""Steps between two looks for Ctrl-C (:func:`.events._interrupted`; a step costs well under a microsecond)."""

def work_size(n: int, n_ev: int, n_out: int) -> int:
    """Length of :func:`expm_core`'s ``work`` array (its layout is in expm_core)."""
    N = n + 3
    n1 = n + 1
    return (NT * N + 6 * N + n1 + 2 * n1 + 2 * (n_ev + 1) + (n_ev + 1) * N + n_ev + (n_ev + 1) + NT * (n_out + n1)
            + NT * (n1 + 1) + n_ev * n + 2 * n1 + (n_ev + 1) * n_out + (n_ev + 1) + (n_ev + 1) * max(n_out, 1))


SEARCH_SPAN_TOL = 1e-9
"""The extremum searches stop at ``1e-9`` of their interval (or at DOP853's ``4 eps |t|``, if larger).

A search interval lies inside a base step (``h ||M̃||_1 ≤ 2``, so ``|s''| / |s|`` is at most about
``(2 / h)^2``): the maximum's value is then missed by at most ``(2e-9)^2 / 2`` of ``|s|``, below rounding,
in about 40 golden-section steps instead of 60 (:func:`.roots._extremum`)."""


@_jit_inline
def _extremum_span(sysfn, m, kind, ta, h, y_old, F, nF, buf, n, a, b, sg, xtol, maxiter, op):
    """:func:`.roots._extremum` with the tolerance :data:`SEARCH_SPAN_TOL` of its interval (if larger)."""
    return _extremum(sysfn, m, kind, ta, h, y_old, F, nF, buf, n, a, b, sg, max(xtol, SEARCH_SPAN_TOL * (b - a)),
                     maxiter, op)


# the copies of events._track and of the event search for this loop: every extremum searched with _extremum_span
_track_span = specialised(_track, "__expm", _window_max=specialised(_window_max, "__expm", _extremum=_extremum_span))
_first_event_span = specialised(_first_event, "__expm", _extremum=_extremum_span)


@_jit_inline
def _track_span_at(fns, sysfn, m, hc, kind, ta, h, y, F, nF, buf, n, tl, sv, Xbf, cnt, peak_y, peak_u, settle_on,
                   settle, settle_t, svH):
    """:func:`_track_span` in the shape of the call ``outline.TRACK_AT(fns, ...)`` (``fns`` unused): linked into
    this loop's copy of ``_locate``, which calls no callee at an address."""
    return _track_span(sysfn, m, hc, kind, ta, h, y, F, nF, buf, n, tl, sv, Xbf, cnt, peak_y, peak_u, settle_on, settle,
                       settle_t, svH)


_locate_span = specialised(_locate, "__expm", TRACK_AT=_track_span_at)


@_jit_inline
def _dips(A, rC, p, n1, n, sig, y, Xb, n_ev, lo, sv, yv, have_y, xt, flags):
    """Flag the sub-intervals where ``|y|`` may dip below ``lo`` and rise again between two points.

    ``|y|`` is smooth except where ``y`` passes through 0: there it has a V-shaped dip, faster than the
    parabola through three points shows (a scalar error through zero).  A sub-interval whose points are
    both above ``lo`` is flagged (``-1``) when the straight segment between the outputs ``y_{j-1}``,
    ``y_j`` (``C̃ x̃`` at the points, in ``yv``: a regular step's come with its points, ``have_y``, else they
    are formed here) passes within ``lo`` of 0; the loop then searches the minimum of ``s`` there on the
    dense output.  (A screen: its outputs need not be the output function's to the last bit.)  Returns how
    many are flagged.
    """
    cnt = 0
    if not lo > 0.0:
        return cnt
    if not have_y:
        for j in range(n_ev + 1):
            for i in range(n):
                xt[i] = y[i] if j == 0 else Xb[j, i]
            xt[n] = sig
            _matvec_t(A, rC, n1, p, xt, yv[j * p:])
    for j in range(1, n_ev + 1):
        flags[j] = 0.0
        if not (sv[j - 1] > lo and sv[j] > lo):
            continue
        dd = 0.0
        pd = 0.0
        for q in range(p):
            d = yv[j * p + q] - yv[(j - 1) * p + q]
            dd += d * d
            pd += yv[(j - 1) * p + q] * d
        t = 0.0 if dd == 0.0 else min(1.0, max(0.0, -pd / dd))
        r2 = 0.0
        for q in range(p):
            v = yv[(j - 1) * p + q] + t * (yv[j * p + q] - yv[(j - 1) * p + q])
            r2 += v * v
        if math.sqrt(r2) < lo * (1.0 + 1e-9):
            flags[j] = -1.0
            cnt += 1
    return cnt


@_jit_inline
def _coasts(A, rP, n, y, B, bi, hc, lo, hi, peak_y, peak_u, blow, dir0, settle_on):
    """Whether a coast step may start at the state ``y``: nothing a step records can happen in the mode from there.

    With ``V = yᵀ P y`` (``A``'s block at ``rP``) and the mode's bounds ``γ`` (``B[bi + 5:bi + 8]``,
    :func:`supervisory.engine.expm.lyapunov_bounds`), every later ``|y|`` is below ``γ_y √V``: below the upper
    guard and the peak of ``|y|`` so far, ``|u|`` below its peak and ``|x|`` below half the blow-up level, in an
    interval without a lower guard, no settling level watched, no turn after a switch to check.
    """
    gy = B[bi + 5]
    if not (gy >= 0.0 and dir0 == 0 and not settle_on and lo == -math.inf):
        return False
    v = 0.0
    for i in range(n):
        r = 0.0
        for j in range(n):
            r += A[rP + i, j] * y[j]
        v += y[i] * r
    rv = math.sqrt(max(v, 0.0)) * (1.0 + BOUND_MARGIN)
    if not (gy * rv < hi and gy * rv < peak_y and B[bi + 7] * rv < 0.5 * blow):
        return False
    return (not hc) or B[bi + 6] * rv <= peak_u  # (a peak moves only where |u| exceeds it; γ_u = 0: u = 0)


@_jit_inline
def _rises(A, rM, rC, rU, p, mu, n1, n_ev, xa, an, yb, ub, sv, peak_y, peak_u, hc, sysfn, m, ta, y, buf):
    """Bits 1 (``|y|``) and 2 (``|u|``): the step starts at the running peak (``|y|``: above every later point) and
    the value rises there (``d|y|²/dt = 2 y·C̃ M̃ x̃ > 0`` at ``x̃ = xa``, the same with ``Ũ``); ``yb``, ``ub``, ``an``:
    scratch."""
    bits = 0
    top = sv[0] >= peak_y
    for j in range(1, n_ev + 1):
        if sv[j] > sv[0]:
            top = False
    top_u = hc and sys_call(sysfn, 2, m, ta, ptr(y), ptr(buf)) >= peak_u
    if not (top or top_u):
        return bits
    _matvec_t(A, rM, n1, n1, xa, an)  # M̃ x̃
    if top and _rising(A, rC, p, n1, xa, an, yb):
        bits |= 1
    if top_u and _rising(A, rU, mu, n1, xa, an, ub):
        bits |= 2
    return bits


@_jit_inline
def _rising(A, r0, k, n1, xa, an, buf):
    """Whether ``|K x̃|²`` rises at ``x̃ = xa`` (``(K x̃)·(K M̃ x̃) > 0``, ``an = M̃ x̃``; ``A``'s block at ``r0`` holds
    ``Kᵀ`` with ``k`` columns); ``buf``: scratch of ``2 k``."""
    _matvec_t(A, r0, n1, k, xa, buf)
    _matvec_t(A, r0, n1, k, an, buf[k:])
    d = 0.0
    for q in range(k):
        d += buf[q] * buf[k + q]
    return d > 0.0


@_jit_inline
def _track_searches(sysfn, m, hc, ta, y, buf, tl, sv, Xbf, cnt, peak_y, peak_u):
    """Whether :func:`.events._track` (no settling level) searches the dense output on this step: a window of
    ``logic.peak_window`` for ``|y|``, or a new peak of ``|u|`` at the points or at the step's start."""
    pk = peak_y
    for j in range(cnt):
        if sv[j] > pk:
            pk = sv[j]
    wa, wb = peak_window(tl, sv, cnt, pk)
    if wa < wb:
        return True
    if hc and cnt > 1:
        v = sys_call(sysfn, 6, m, float(cnt), ptr(Xbf), ptr(tl))
        u0 = sys_call(sysfn, 2, m, tl[0], ptr(y), ptr(buf))
        return max(v, u0) >= peak_u
    return False


@_jit
def expm_core(fns, sysj, A, C, B, E0, E1, Dn, opt_f, opt_i, x0, atol, levels, entry, mode_index, has_ctrl,
              dwell, bps, te, work, fo, io, log_t, log_f, log_to, log_s, samp_t, samp_x, samp_q, x_last, ys, ss,
              smp_t, smp_noise, smp_quant, rec_sm, rec_st, rec_q):
    """One run with the exact propagators, written into the caller's arrays (nothing is allocated here).

    The arguments, outputs, statuses and the resume after a full log are those of
    :func:`.loop.simulate_core` (a continuous supervisor: the sampling arrays are not read); ``A``, ``C``,
    ``B`` are this method's arrays (module docstring), ``E0``, ``E1``, ``Dn`` are not read, nor is ``fns``
    (this loop links its callees).
    """
    sysfn = sysj
    t0 = opt_f[OF_T0]
    t1 = opt_f[OF_T1]
    settle = opt_f[OF_SETTLE]
    tail_start = opt_f[OF_TAIL]
    blow = opt_f[OF_BLOW]
    max_switches = opt_i[OI_MAX_SWITCHES]
    max_steps = opt_i[OI_MAX_STEPS]
    n_ev = opt_i[OI_NEV]
    sup_kind = opt_i[OI_SUP_KIND]
    keep_log = opt_i[OI_KEEP_LOG] != 0
    n = x0.shape[0]
    N = n + 3
    n1 = n + 1
    p = int(B[0])
    mu = int(B[1])
    nP = n_ev * n
    nY = nP + 2 * n1  # (where the outputs at the points begin in a step's product)
    nG = nY + (n_ev + 1) * p
    # work arrays: views of the caller's block
    o = 0
    Fd = work[o:o + NT * N].reshape((NT, N))
    o += NT * N
    y = work[o:o + N]
    o += N
    y_new = work[o:o + N]
    o += N
    work2 = work[o:o + N]
    o += N
    buf = work[o:o + N]
    o += N
    z = work[o:o + N]
    o += N
    z_run = work[o:o + N]
    o += N
    xa = work[o:o + n1]
    o += n1
    ak = work[o:o + n1]
    o += n1
    an = work[o:o + n1]
    o += n1
    tl = work[o:o + n_ev + 1]
    o += n_ev + 1
    sv = work[o:o + n_ev + 1]
    o += n_ev + 1
    Xbf = work[o:o + (n_ev + 1) * N]
    Xb = Xbf.reshape((n_ev + 1, N))
    o += (n_ev + 1) * N
    frac = work[o:o + n_ev]
    o += n_ev
    svH = work[o:o + n_ev + 1]  # scratch of _track (|u| at the points)
    o += n_ev + 1
    wy = work[o:o + NT * max(p, 1)]
    o += NT * max(p, 1)
    wu = work[o:o + NT * max(mu, 1)]
    o += NT * max(mu, 1)
    aT = work[o:o + NT * n1]  # the Taylor coefficients by component (_taylor_quad)
    o += NT * n1
    sq = work[o:o + NT]  # (scratch of _taylor_quad)
    o += NT
    gx = work[o:o + nG]
    o += nG
    lip = work[o:o + n_ev + 1]  # per sub-interval: -1 where |y| may dip below lo between the points (_dips)
    o += n_ev + 1
    yv = work[o:o + (n_ev + 1) * max(p, 1)]  # the outputs at the points of a segment's last step (_dips)
    gy = gx[nY:]  # (those of a regular step)
    sv1 = sv[1:]
    Xbf1 = Xbf[N:]
    cap = log_t.shape[0]
    nte = te.shape[0]
    nbp = bps.shape[0]
    settle_on = not math.isnan(settle)

    if io[I_RESUME] != 0:
        io[I_RESUME] = 0
        for j in range(n_ev):
            frac[j] = (j + 1) / n_ev
        (t, s_cur, lo, hi, dwell_end, last_sw, min_gap, peak_y, peak_u, settle_t, t_run, _h_prev, q, tail_on, lo_t,
         hi_t, nsw, n_steps, _n_rhs, ie, ib, dir0) = _saved_run(fo, io)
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
        ie = 0
        ib = 0
        dir0 = 0
        peak_y = s_cur
        peak_u = sys_call(sysfn, 2, mode_index[q], t0, ptr(z), ptr(buf)) if has_ctrl[mode_index[q]] else 0.0
        settle_t = math.nan
        if settle_on and s_cur < settle:
            settle_t = t0
        status = ST_COMPLETED
        t_run = t
        _copy(z_run, z, N)
        if sup_kind == KIND_HYSTERESIS:
            lo, lo_t, hi, hi_t = hysteresis_guards(levels, entry, q)
        elif sup_kind == KIND_DWELL:
            (q, lo, lo_t, hi, hi_t, dwell_end, nsw, last_sw, min_gap, status) = _supervise(
                rt_int(0), rt_int(-1), t0, s_cur, q, sup_kind, levels, entry, dwell, sysfn, max_switches, rt_int(nsw),
                last_sw, min_gap, keep_log, log_t, log_f, log_to, log_s, fo, io, buf)

    next_poll = n_steps + POLL_STEPS
    raised = False
    while t < t1 and status == ST_COMPLETED:
        if keep_log and nsw + 4 > cap:
            # the log is full: the state between two segments is saved, the caller grows the log and resumes
            _save_run(fo, io, t, s_cur, lo, hi, dwell_end, last_sw, min_gap, peak_y, peak_u, settle_t, t_run, 0.0, q,
                      tail_on, lo_t, hi_t, nsw, n_steps, rt_int(0), ie, ib, dir0)
            return
        if not tail_on and t >= tail_start:
            tail_on = True
        m = mode_index[q]
        hc = has_ctrl[m]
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
        while ib < nbp and bps[ib] <= t:
            ib += 1
        if ib < nbp and bps[ib] <= nb_:
            nb_ = bps[ib]
        # this mode's blocks: M̃ᵀ, C̃ᵀ, Ũᵀ, P in A, its step matrices G in Dn
        rM = m * 4 * n1
        rC = rM + n1
        rU = rC + n1
        rP = rU + n1
        nL = int(B[2])  # step levels stored per mode
        bi = 3 + INFO * m  # the mode's entries in B (engine/expm.py, INFO)
        nrm = B[bi]  # ||S^-1 M̃_m S||_1 (balanced)
        top = int(B[bi + 1])  # the mode's highest level (points at least every 1 / ρ(M̃_m))
        unrm = B[bi + 2]  # ||Ũ_m||_2 (|u| ≤ unrm |x̃|)
        sig = B[bi + 3]  # the constant component of x̃ = [X, σ] (engine/expm.py)
        top_c = int(B[bi + 4])  # its top coast level (above top: only where _coasts)
        nmodes = C.shape[0] // nL
        w0 = 3 + INFO * nmodes + m * n1  # the mode's weights of the balanced norm in B
        lvl = 0  # the level of the next step (a segment starts at the base step)
        # the clock of a run of steps at one level: t_lv + k h (one rounding), not a sum of k rounded steps,
        # which drifts from the exactly propagated state (1.2e-8 after 225,000 steps)
        lv_run = -1
        t_lv = t
        k_lv = 0
        ts = t
        _copy(y, z, N)
        s_prev = s_cur
        switched = False
        while True:
            lv = lvl
            if lv > top and not _coasts(A, rP, n, y, B, bi, hc, lo, hi, peak_y, peak_u, blow, dir0, settle_on):
                lv = top
            while lv > 0 and not ts + C[m * nL + lv] < nb_:
                lv -= 1
            while lv > top and ie < nte and not ts + C[m * nL + lv] < te[ie]:  # (a coast step ends before a sample)
                lv -= 1
            h_l = C[m * nL + lv]
            t_next = t_lv + (k_lv + 1) * h_l if lv == lv_run else ts + h_l
            regular = t_next < nb_
            tb = t_next if regular else nb_
            h = tb - ts
            if not h > 0.0:  # the step is below the resolution of t
                status = ST_STEP_SIZE
                fo[F_TFAIL] = ts
                io[I_FAILMODE] = m
                io[I_MSG] = 0
                break
            n_steps += 1
            if n_steps > max_steps:
                status = ST_STEP_SIZE
                fo[F_TFAIL] = tb
                io[I_FAILMODE] = m
                io[I_MSG] = 1
                break
            if n_steps >= next_poll:  # Ctrl-C? (events._interrupted) the run ends at its last step, this one unused
                next_poll = n_steps + POLL_STEPS
                stop = _interrupted(opt_i)
                if stop != 0:
                    raised = stop == 2
                    status = ST_INTERRUPTED
                    n_steps -= 1
                    break
            ta = ts
            tl[0] = ta
            for j in range(n_ev - 1):
                tl[j + 1] = ta + h * frac[j]
            tl[n_ev] = tb
            for i in range(n):
                xa[i] = y[i]
            xa[n] = sig
            dense = False  # the Taylor rows of the state are in Fd (nK of them)
            nK = 0
            if regular:
                # the exact points Φ(j h / n_ev) x̃ (the last one Φ(h) x̃), W_y x̃, W_u x̃ and the outputs
                # C̃ Φ(j h / n_ev) x̃ (j = 0..n_ev, for _dips): one product
                _matvec_t(Dn, (m * nL + lv) * n1, n1, nG, xa, gx)
                for j in range(n_ev):
                    for i in range(n):
                        Xb[j + 1, i] = gx[j * n + i]
                _copy(y_new, Xb[n_ev], n)
                dq = 0.0
                du = 0.0
                for i in range(n1):
                    dq += xa[i] * gx[nP + i]
                    du += xa[i] * gx[nP + n1 + i]
                y_new[n] = y[n] + dq
                y_new[n + 1] = y[n + 1] + du
                y_new[n + 2] = y[n + 2] + (dq if tail_on else 0.0)
            else:
                # the segment's last, shorter step: its points and its end on the Taylor dense output
                nK = _taylor(A, rM, n1, n, h, h * nrm, xa, Fd, ak, an, B, w0, 1.0)
                _taylor_quad(A, rC, rU, p, mu, n1, n, h, xa, Fd, nK, tail_on, aT, wy, wu, sq)
                dense = True
                for j in range(1, n_ev):
                    dense_eval(KIND_TAYLOR, ta, h, y, Fd, nK, tl[j], Xb[j], n)
                dense_eval(KIND_TAYLOR, ta, h, y, Fd, nK, tb, y_new, N)
                _copy(Xb[n_ev], y_new, n)
            jb = -1
            for j in range(n_ev):
                for i in range(n):
                    if abs(Xb[j + 1, i]) > blow:
                        jb = j
                        break
                if jb >= 0:
                    break
            if jb >= 0 and lv > 0:  # located on the base step's finer points
                lvl = 0
                n_steps -= 1
                continue
            if jb >= 0:
                status = ST_BLOW_UP
                fo[F_TFAIL] = tl[jb + 1]
                io[I_FAILMODE] = m
                break
            # |y| at the n_ev points in one sysfn call (op 5)
            sys_call(sysfn, 5, m, float(n_ev), ptr(Xbf1), ptr(sv1))
            sv[0] = s_prev
            fin = True
            for j in range(n_ev + 1):
                if not math.isfinite(sv[j]):
                    fin = False
            # (and the quadratures: |y|² and |u|² overflow at states beyond ~1e154)
            fin_q = math.isfinite(y_new[n]) and math.isfinite(y_new[n + 1])
            if fin and not fin_q:
                status = ST_NON_FINITE
                fo[F_TFAIL] = tb
                io[I_FAILMODE] = m
                io[I_MSG] = 4
                break
            if not fin and lv > 0:
                lvl = 0
                n_steps -= 1
                continue
            if not fin:
                status = ST_NON_FINITE
                fo[F_TFAIL] = tb
                io[I_FAILMODE] = m
                io[I_MSG] = 2
                break
            finished = not regular
            xm = 0.0
            for j in range(n_ev + 1):
                acc = sig * sig
                for i in range(n):
                    xv = y[i] if j == 0 else Xb[j, i]
                    acc += xv * xv
                if acc > xm:
                    xm = acc
            # a lo guard crossed and crossed back between two points where y passes (near) 0 (_dips)
            nlip = _dips(A, rC, p, n1, n, sig, y, Xb, n_ev, lo, sv, gy if regular else yv, regular, ak, lip)
            # nothing between the points can matter (the values are exact: no margin but rounding's)
            quiet = (nlip == 0 and dir0 == 0 and not settle_on and not (ie < nte and te[ie] <= tb)
                     and _lazy_quiet(sv, Xb, n_ev, n, lo, hi, peak_y, blow, 0.0))
            if quiet and hc:
                # |u| below its peak at the points: by the bound |u| ≤ ||Ũ||_2 |x̃|_2, else evaluated
                if not (unrm == 0.0 or unrm * math.sqrt(xm) * (1.0 + 1e-12) < peak_u):  # (unrm = 0: u = 0)
                    vu = sys_call(sysfn, 6, m, float(n_ev + 1), ptr(Xbf), ptr(tl))
                    quiet = (vu + 64.0 * EPS * abs(vu) < peak_u
                             and sys_call(sysfn, 2, m, ta, ptr(y), ptr(buf)) < peak_u)
            if not quiet and lv > 0:  # a step whose dense output is needed is the base step (h ||M̃||_1 ≤ 2)
                lvl = 0
                n_steps -= 1
                continue
            if quiet and lvl < top_c:
                lvl = lv + 1
            if not quiet:
                # the Taylor dense output is formed where a search or a sample first needs it (dense: formed)
                i, which, a, b, need = _first_event_span(sysfn, m, KIND_TAYLOR, ta, h, y, Fd, nK, buf, n, tl, sv, lo,
                                                         hi, dir0, n_ev, dense)
                if need or (i > 0 and not dense):
                    # (a switch at i, known: the dense output is read up to tl[i] only, its terms as many as there)
                    nK = _taylor(A, rM, n1, n, h, h * nrm, xa, Fd, ak, an, B, w0,
                                 1.0 if need else min(1.0, (tl[i] - ta) / h))
                    dense = True
                if need:
                    i, which, a, b, need = _first_event_span(sysfn, m, KIND_TAYLOR, ta, h, y, Fd, nK, buf, n, tl, sv,
                                                             lo, hi, dir0, n_ev, dense)
                if nlip > 0:
                    # the sub-intervals the bound leaves open: the extremum of s there, on the dense output
                    if not dense:
                        nK = _taylor(A, rM, n1, n, h, h * nrm, xa, Fd, ak, an, B, w0, 1.0)
                        dense = True
                    for j in range(1, n_ev + 1):
                        if lip[j] == 0.0 or not (i <= 0 or tl[j - 1] < a):
                            continue
                        sg = lip[j]
                        tm, sm = _extremum_span(sysfn, m, KIND_TAYLOR, ta, h, y, Fd, nK, buf, n, tl[j - 1], tl[j], sg,
                                                4.0 * EPS * max(1.0, abs(tl[j])), rt_int(200), rt_int(1))
                        if (sm < lo) if sg < 0 else (sm > hi):
                            i = j
                            which = int(sg)
                            a = tl[j - 1]
                            b = tm
                            break
                # a step that starts at the running peak of |y| (or |u|) and rises from there to a maximum inside
                # its first sub-interval, all points after it lower: no window of the points shows it
                rise = _rises(A, rM, rC, rU, p, mu, n1, n_ev, xa, an, wy, wu, sv, peak_y, peak_u, hc, sysfn, m, ta, y,
                              buf)
                ub = tl[1] if i <= 0 else min(tl[1], a)  # (up to the event, if it lies in that sub-interval)
                if rise != 0 and ub > tl[0]:
                    if not dense:
                        nK = _taylor(A, rM, n1, n, h, h * nrm, xa, Fd, ak, an, B, w0, 1.0)
                        dense = True
                    for op in range(1, 3):
                        if rise & op:
                            tm, sm = _extremum_span(sysfn, m, KIND_TAYLOR, ta, h, y, Fd, nK, buf, n, tl[0], ub, 1.0,
                                                    4.0 * EPS * max(1.0, abs(ub)), rt_int(200), rt_int(op))
                            if op == 1 and sm > peak_y:
                                peak_y = sm
                            if op == 2 and sm > peak_u:
                                peak_u = sm
                dir0 = 0
                if i > 0:
                    target = lo_t if which < 0 else hi_t
                    # the full state at the switch needs the quadratures' rows (a segment's last step has them)
                    if regular:
                        _taylor_quad(A, rC, rU, p, mu, n1, n, h, xa, Fd, nK, tail_on, aT, wy, wu, sq)
                    status, r, sr, ie, peak_y, peak_u, settle_t = _locate_span(
                        fns, sysfn, m, hc, KIND_TAYLOR, ta, h, y, Fd, nK, buf, n, N, i, which, a, b, lo, hi, tl, sv, Xb, Xbf,
                        work2, te, ie, samp_t, samp_x, samp_q, q, peak_y, peak_u, settle_on, settle, settle_t, svH, fo,
                        io)
                    if status != ST_COMPLETED:
                        break
                    t = r
                    _copy(z, work2, N)
                    s_cur = sr
                    t_run = r
                    _copy(z_run, work2, N)
                    (q, lo, lo_t, hi, hi_t, dwell_end, nsw, last_sw, min_gap, status) = _supervise(
                        rt_int(1), rt_int(target), r, sr, q, sup_kind, levels, entry, dwell, sysfn, max_switches, nsw,
                        last_sw, min_gap, keep_log, log_t, log_f, log_to, log_s, fo, io, buf)
                    dir0 = which
                    switched = True
                    break
                if not dense and (settle_on or (ie < nte and te[ie] <= tb)
                                  or _track_searches(sysfn, m, hc, ta, y, buf, tl, sv, Xbf, n_ev + 1, peak_y, peak_u)):
                    nK = _taylor(A, rM, n1, n, h, h * nrm, xa, Fd, ak, an, B, w0, 1.0)
                    dense = True
                while ie < nte and (te[ie] < tb or ((not finished) and te[ie] == tb)):
                    samp_t[ie] = te[ie]
                    dense_eval(KIND_TAYLOR, ta, h, y, Fd, nK, te[ie], buf, n)
                    _copy(samp_x[ie], buf, n)
                    samp_q[ie] = q
                    ie += 1
                if dense:
                    peak_y, peak_u, settle_t = _track_span(sysfn, m, hc, KIND_TAYLOR, ta, h, y, Fd, nK, buf, n, tl, sv, Xbf,
                                                      n_ev + 1, peak_y, peak_u, settle_on, settle, settle_t, svH)
                else:  # what _track does where it searches nothing: the peak of |y| at the points
                    for j in range(n_ev + 1):
                        if sv[j] > peak_y:
                            peak_y = sv[j]
            t_run = tb
            _copy(z_run, y_new, N)
            s_prev = sv[n_ev]
            _copy(y, y_new, N)
            if lv == lv_run:
                k_lv += 1
            else:
                lv_run = lv
                t_lv = ts
                k_lv = 1
            ts = tb
            if finished:
                break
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
                rt_int(2), rt_int(-1), t, s_cur, q, sup_kind, levels, entry, dwell, sysfn, max_switches, nsw, last_sw,
                min_gap, keep_log, log_t, log_f, log_to, log_s, fo, io, buf)
    if status != ST_COMPLETED:
        t = t_run
        _copy(z, z_run, N)
    while ie < nte and te[ie] <= t:
        samp_t[ie] = te[ie]
        _copy(samp_x[ie], z, n)
        samp_q[ie] = q
        ie += 1
    _outputs(fo, io, z, n, t, peak_y, peak_u, settle_t, min_gap, status, n_steps, rt_int(0), nsw, ie, q, keep_log)
    for j in range(min(ie, ys.shape[0])):
        ss[j] = sys_call(sysfn, 4, 0, 0.0, ptr(samp_x[j]), ptr(ys[j]))
    raise_pending(raised)
