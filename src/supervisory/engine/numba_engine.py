"""The numba engine: the scipy engine's hybrid loop, compiled.

The algorithm and its semantics are those of :mod:`supervisory.engine.scipy_engine`
(augmented state with the quadrature states inside the error control,
breakpoints at ``t1``, the start of the ``J_a`` window and dwell ends, interior
sign checks of every step's dense output, Brent root location to ~4 eps on the
interpolant followed by an ulp nudge until the guard has fired, a solver restart
after each switch, the same statuses), with the supervisor rules taken from
:mod:`supervisory.engine.logic` compiled by ``numba.njit``.

Speed and start-up
------------------
The hybrid loop :func:`simulate_core` and the step kernel
(:mod:`supervisory.engine.rk`) are compiled once and cached on disk
(``cache=True``).  They receive the user's functions through one first-class
function value ``sysfn(op, m, t, z, out) -> float`` of a fixed signature
(:data:`supervisory.engine.rk.SYSFN_SIG`), generated per system, so a new
process only compiles the user's small functions and this dispatcher.
"""

from __future__ import annotations

import linecache
import math
import os
import sys
import threading
import time
import types as pytypes
from typing import Any

import numba as nb
import numpy as np
from numba import types

from ..errors import ConfigError
from ..core.result import Status
from . import dense_check, frozen, logic
from . import rk
from ..core.result import SimulationResult, SwitchLog
from .assemble import metrics_from
from .problem import Problem
from .tableaux import get_tableau

__all__ = ["run", "compile_system", "prepare_arrays", "simulate_core", "COMPILE_STATS"]

_jit = rk.cached_jit()

# The supervisor rules: the very functions of logic.py, compiled.  They call each other by
# global name, so each is compiled as a copy whose globals see the compiled versions.
_LOGIC_GLOBALS = dict(vars(logic))


def _logic_jit(name, inline=False):
    """The compiled copy of ``logic.<name>``; ``inline``: inlined into its callers (the small per-step rules)."""
    fn = getattr(logic, name)
    copy = pytypes.FunctionType(fn.__code__, _LOGIC_GLOBALS, fn.__name__, fn.__defaults__, fn.__closure__)
    copy.__qualname__ = fn.__qualname__
    copy.__module__ = fn.__module__
    copy.__doc__ = fn.__doc__
    disp = (rk.cached_jit(inline="always") if inline else _jit)(copy)
    _LOGIC_GLOBALS[name] = disp
    return disp


interval_of = _logic_jit("interval_of")
band_of = _logic_jit("band_of")
hysteresis_guards = _logic_jit("hysteresis_guards")
dwell_guards = _logic_jit("dwell_guards")
first_crossing = _logic_jit("first_crossing", inline=True)
next_sample_level = _logic_jit("next_sample_level")
norm2 = _logic_jit("norm2", inline=True)
peak_candidate = _logic_jit("peak_candidate")
peak_candidates = _logic_jit("peak_candidates", inline=True)
peak_window = _logic_jit("peak_window", inline=True)
dense_consistent = _jit(dense_check.dense_consistent)  # a call, not inlined: the kernel stays smaller

KIND_FIXED = logic.KIND_FIXED
KIND_HYSTERESIS = logic.KIND_HYSTERESIS
KIND_DWELL = logic.KIND_DWELL

# statuses (indices into _STATUS); ST_LOG_FULL is internal (the log is grown and the run resumed)
ST_COMPLETED, ST_MAX_SWITCHES, ST_NON_FINITE, ST_STEP_SIZE, ST_BLOW_UP, ST_USER_ERROR, ST_LOG_FULL = range(7)
_STATUS = (Status.COMPLETED, Status.MAX_SWITCHES, Status.NON_FINITE, Status.STEP_SIZE, Status.BLOW_UP,
           Status.USER_ERROR)
STATUS_NAMES = tuple(s.value for s in _STATUS)
# what a user_error status is about (io[I_MSG]): a dwell time out of range, a result of the wrong length
UE_DWELL, UE_LENGTH = 0, 1

# float outputs
F_J0, F_J1, F_J2, F_PEAK_Y, F_PEAK_U, F_SETTLE, F_TFINAL, F_TFAIL, F_TLAST, F_MINGAP, F_BADVAL, F_BADS = range(12)
NFO = 12
# int outputs (I_DENSE_REJECT: steps rejected because their dense output was inconsistent, engine/dense_check.py)
(I_STATUS, I_STEPS, I_RHS, I_Q0, I_NSW, I_NSAMP, I_FAILMODE, I_MSG, I_QFINAL, I_BADQ, I_NLOG,
 I_DENSE_REJECT) = range(12)
NIO = 12
# the saved state of a run stopped by a full log (after the outputs in ``fo`` / ``io``)
(FS_T, FS_S, FS_LO, FS_HI, FS_DWELL_END, FS_LAST_SW, FS_MIN_GAP, FS_PEAK_Y, FS_PEAK_U, FS_SETTLE_T, FS_T_RUN,
 FS_H_PREV) = range(NFO, NFO + 12)
NFO_ALL = NFO + 12
# (IS_DIR0: the direction of s after the last switch while its first sub-interval is unchecked)
I_RESUME, IS_Q, IS_TAIL, IS_LO_T, IS_HI_T, IS_NSW, IS_STEPS, IS_RHS, IS_IE, IS_IB, IS_DIR0 = range(NIO, NIO + 11)
NIO_ALL = NIO + 11
# scalar options (``opt_f`` / ``opt_i`` of simulate_core)
OF_T0, OF_T1, OF_RTOL, OF_MAX_STEP, OF_FIRST_STEP, OF_SETTLE, OF_TAIL, OF_BLOW, OF_ERR_EXP = range(9)
NOF = 9
(OI_KIND, OI_NS, OI_ORDER_E, OI_MAX_SWITCHES, OI_MAX_STEPS, OI_NEV, OI_SUP_KIND, OI_KEEP_LOG,
 OI_RESTART, OI_LAZY) = range(10)
NOI = 10
#: lazy dense output (DOP853): a step is screened on the Hermite part only within ``LZ_AGE`` steps of
#: the last calibration, with the calibrated gap to the full dense output times ``LZ_SF``
LZ_AGE = 16
LZ_SF = 16.0
RESTART_SELECT = 0  # restart_step="select": scipy's select_initial_step after each switch
RESTART_PREVIOUS = 1  # restart_step="previous": the last accepted step's step-size proposal
RESTART_CODES = {"select": RESTART_SELECT, "previous": RESTART_PREVIOUS}

EPS = float(np.finfo(float).eps)

COMPILE_STATS: dict[str, float] = {}
"""Wall-clock seconds spent compiling (``"kernel"``: loading/compiling the cached kernel; ``"system"``: user functions)."""


# ---------------------------------------------------------------------------------------------
# compiled helpers
# ---------------------------------------------------------------------------------------------


_jit_inline = rk.cached_jit(inline="always")


@_jit_inline
def _s_at(sysfn, m, kind, ta, h, y_old, F, nF, tt, buf, n):
    rk.dense_eval(kind, ta, h, y_old, F, nF, tt, buf, n)
    return sysfn(1, m, tt, rk.ptr(buf), rk.ptr(buf))


@_jit_inline
def _f_at(sysfn, op, m, kind, ta, h, y_old, F, nF, tt, buf, n):
    """``s`` (``op = 1``) or ``|u|`` (``op = 2``) of mode ``m`` at ``tt`` on the dense output."""
    rk.dense_eval(kind, ta, h, y_old, F, nF, tt, buf, n)
    return sysfn(op, m, tt, rk.ptr(buf), rk.ptr(buf))


@_jit
def _brent(sysfn, m, kind, ta, h, y_old, F, nF, buf, n, level, xa, xb, fa, fb, xtol, rtol, maxiter):
    """scipy's ``brentq`` (same iteration) on ``s(dense(t)) - level``; returns ``(root, f(root), finite)``."""
    xpre = xa
    xcur = xb
    xblk = 0.0
    fblk = 0.0
    spre = 0.0
    scur = 0.0
    fpre = fa
    fcur = fb
    if fpre == 0.0:
        return xpre, fpre, True
    if fcur == 0.0:
        return xcur, fcur, True
    for _ in range(maxiter):
        if fpre != 0.0 and fcur != 0.0 and ((fpre < 0.0) != (fcur < 0.0)):
            xblk = xpre
            fblk = fpre
            spre = xcur - xpre
            scur = spre
        if abs(fblk) < abs(fcur):
            xpre = xcur
            xcur = xblk
            xblk = xpre
            fpre = fcur
            fcur = fblk
            fblk = fpre
        delta = (xtol + rtol * abs(xcur)) / 2.0
        sbis = (xblk - xcur) / 2.0
        if fcur == 0.0 or abs(sbis) < delta:
            return xcur, fcur, True
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2.0 * abs(stry) < min(abs(spre), 3.0 * abs(sbis) - delta):
                spre = scur
                scur = stry
            else:
                spre = sbis
                scur = sbis
        else:
            spre = sbis
            scur = sbis
        xpre = xcur
        fpre = fcur
        if abs(scur) > delta:
            xcur += scur
        else:
            xcur += delta if sbis > 0 else -delta
        if not (xcur >= min(xa, xb) and xcur <= max(xa, xb)):
            # a non-finite interpolant may throw the iterate out of the bracket
            return xcur, fcur, False
        fcur = _s_at(sysfn, m, kind, ta, h, y_old, F, nF, xcur, buf, n) - level
        if not math.isfinite(fcur):
            return xcur, fcur, False
    return xcur, fcur, True


@_jit
def _extremum(sysfn, m, kind, ta, h, y_old, F, nF, buf, n, x1, x2, sign, xatol, maxfun, op=1):
    """Max (``sign > 0``) or min on ``[x1, x2]`` of ``s`` (``op = 1``) or ``|u|`` (``op = 2``) on the dense output.

    scipy's bounded Brent (``minimize_scalar(bounded)``), the same iteration.
    """
    sqrt_eps = math.sqrt(2.2e-16)
    golden_mean = 0.5 * (3.0 - math.sqrt(5.0))
    a = x1
    b = x2
    fulc = a + golden_mean * (b - a)
    nfc = fulc
    xf = fulc
    rat = 0.0
    e = 0.0
    x = xf
    fx = -sign * _f_at(sysfn, op, m, kind, ta, h, y_old, F, nF, x, buf, n)
    num = 1
    ffulc = fx
    fnfc = fx
    xm = 0.5 * (a + b)
    tol1 = sqrt_eps * abs(xf) + xatol / 3.0
    tol2 = 2.0 * tol1
    while abs(xf - xm) > (tol2 - 0.5 * (b - a)):
        golden = True
        if abs(e) > tol1:
            golden = False
            r = (xf - nfc) * (fx - ffulc)
            q = (xf - fulc) * (fx - fnfc)
            p = (xf - fulc) * q - (xf - nfc) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            r = e
            e = rat
            if (abs(p) < abs(0.5 * q * r)) and (p > q * (a - xf)) and (p < q * (b - xf)):
                rat = (p + 0.0) / q
                x = xf + rat
                if ((x - a) < tol2) or ((b - x) < tol2):
                    si = np.sign(xm - xf) + (1.0 if (xm - xf) == 0 else 0.0)
                    rat = tol1 * si
            else:
                golden = True
        if golden:
            if xf >= xm:
                e = a - xf
            else:
                e = b - xf
            rat = golden_mean * e
        si = np.sign(rat) + (1.0 if rat == 0 else 0.0)
        x = xf + si * max(abs(rat), tol1)
        fu = -sign * _f_at(sysfn, op, m, kind, ta, h, y_old, F, nF, x, buf, n)
        num += 1
        if fu <= fx:
            if x >= xf:
                a = xf
            else:
                b = xf
            fulc = nfc
            ffulc = fnfc
            nfc = xf
            fnfc = fx
            xf = x
            fx = fu
        else:
            if x < xf:
                a = x
            else:
                b = x
            if (fu <= fnfc) or (nfc == xf):
                fulc = nfc
                ffulc = fnfc
                nfc = x
                fnfc = fu
            elif (fu <= ffulc) or (fulc == xf) or (fulc == nfc):
                fulc = x
                ffulc = fu
        xm = 0.5 * (a + b)
        tol1 = sqrt_eps * abs(xf) + xatol / 3.0
        tol2 = 2.0 * tol1
        if num >= maxfun:
            break
    return xf, _f_at(sysfn, op, m, kind, ta, h, y_old, F, nF, xf, buf, n)


@_jit_inline
def _supervise(ev, k, tnow, s, q, sup_kind, levels, entry, dwell, sysfn, max_switches, nsw, last_sw, min_gap,
               keep_log, log_t, log_f, log_to, log_s, fo, io, buf):
    """Process a supervisor event at ``(tnow, s)``: ``ev = 0`` arm in ``q``, ``1`` switch to ``k``, ``2`` end of dwell.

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
        if ev == 1:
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
        # arm in q
        if sup_kind == KIND_HYSTERESIS:
            lo, lo_t, hi, hi_t = hysteresis_guards(levels, entry, q)
        elif sup_kind == KIND_DWELL:
            lo = -math.inf
            lo_t = -1
            hi = math.inf
            hi_t = -1
            T = dwell[q]
            if math.isnan(T):
                T = sysfn(3, q, s, rk.ptr(buf), rk.ptr(buf))
                if not (math.isfinite(T) and T >= 0.0 and (T > 0.0 or q == 0)):
                    status = ST_USER_ERROR
                    io[I_MSG] = UE_DWELL
                    io[I_BADQ] = q
                    fo[F_TFAIL] = tnow
                    fo[F_BADVAL] = T
                    fo[F_BADS] = s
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
                            4.0 * EPS * max(1.0, abs(wb)), 200, op)
        if vm > level:
            return vm
    return level


@_jit_inline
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
    peak_y = _window_max(sysfn, 1, m, kind, ta, h, y_old, F, nF, buf, n, tl, sv, cnt, peak_y)
    if has_ctrl and cnt > 1:
        # the max over the samples in one sysfn call (op 6): the same peak as one op-2 call per sample
        v = sysfn(6, m, float(cnt), rk.ptr(Xbf), rk.ptr(tl))
        N = Xbf.shape[0] // tl.shape[0]
        u0 = sysfn(2, m, tl[0], rk.ptr(y_old), rk.ptr(buf))
        if v >= peak_u or u0 >= peak_u:
            # a new peak of |u| in this step or at its start: the values at its points, and the window
            uv[0] = u0
            for j in range(1, cnt):
                uv[j] = sysfn(2, m, tl[j], rk.ptr_at(Xbf, j * N), rk.ptr(buf))
            v = _window_max(sysfn, 2, m, kind, ta, h, y_old, F, nF, buf, n, tl, uv, cnt, max(v, peak_u))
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
                                4.0 * 2.220446049250313e-16 * max(1.0, abs(b)), 4.0 * 2.220446049250313e-16, 100)
                settle_t = r
    return peak_y, peak_u, settle_t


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
    fo[F_BADVAL] = seg[rk.SEG_CODE]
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


@_jit_inline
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
        rk.hermite_eval(ta, h, y_old, F, tl[j], buf, n)
        g = abs(sv[j] - sysfn(1, m, tl[j], rk.ptr(buf), rk.ptr(buf)))
        if not g <= ds:
            ds = g
        if hc:
            g = abs(sysfn(2, m, tl[j], rk.ptr_at(Xbf, j * N), rk.ptr(buf)) - sysfn(2, m, tl[j], rk.ptr(buf), rk.ptr(buf)))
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


@_jit
def simulate_core(sysc, sysj, A, C, B, E0, E1, Dn, opt_f, opt_i, x0, atol, levels, entry, mode_index, has_ctrl,
                  dwell, bps, te, work, fo, io, log_t, log_f, log_to, log_s, samp_t, samp_x, samp_q, x_last, ys, ss):
    """One run of the hybrid loop, written into the caller's arrays (nothing is allocated here).

    ``sysc``, ``sysj``: the addresses of the compiled ``sysfn`` (:func:`supervisory.engine.rk.fnval`).
    ``opt_f``, ``opt_i``: the scalar options (``OF_*``, ``OI_*``); ``first_step`` and
    ``settle`` are NaN when not given; ``dwell[q]`` is NaN where the dwell time comes
    from ``sysfn(3, q, s)``.  ``bps``: the declared breakpoints inside ``(t0, t1)``, increasing
    (every segment ends at the next one).  ``work`` holds :func:`work_size` floats.  Results go to
    ``fo`` / ``io`` (``F_*``, ``I_*``), the log (room for ``log_t.shape[0]`` switches),
    the samples at ``te`` and their outputs ``ys`` / norms ``ss`` (``ys`` may have
    fewer rows than ``te``: then only those).

    When the log is full the run stops between two segments with ``io[I_STATUS] =
    ST_LOG_FULL`` and its state saved in ``fo`` / ``io``; the caller passes larger log
    arrays (holding the entries so far) with ``io[I_RESUME] = 1`` and the run continues
    exactly where it stopped (the same numbers as with a large enough log at once).
    """
    sysfn = rk.fnval(sysc, sysj)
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
    lazy = opt_i[OI_LAZY] != 0 and kind == rk.KIND_DOP853
    n = x0.shape[0]
    N = n + 3
    S = A.shape[0]
    nF = 7 if kind == rk.KIND_DOP853 else Dn.shape[1]
    # DOP853's tableau: the generated kernels with literal coefficients
    gen = kind == rk.KIND_DOP853 and rk.dop853_matches(A, C, B, E0, E1, Dn, ns)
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
    seg = work[o:o + rk.SEG_SIZE]  # the segment descriptor of rk.eval_aug
    o += rk.SEG_SIZE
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
        t = fo[FS_T]
        s_cur = fo[FS_S]
        lo = fo[FS_LO]
        hi = fo[FS_HI]
        dwell_end = fo[FS_DWELL_END]
        last_sw = fo[FS_LAST_SW]
        min_gap = fo[FS_MIN_GAP]
        peak_y = fo[FS_PEAK_Y]
        peak_u = fo[FS_PEAK_U]
        settle_t = fo[FS_SETTLE_T]
        t_run = fo[FS_T_RUN]
        h_prev = fo[FS_H_PREV]
        q = io[IS_Q]
        tail_on = io[IS_TAIL] != 0
        lo_t = io[IS_LO_T]
        hi_t = io[IS_HI_T]
        nsw = io[IS_NSW]
        n_steps = io[IS_STEPS]
        n_rhs = io[IS_RHS]
        ie = io[IS_IE]
        ib = io[IS_IB]
        dir0 = io[IS_DIR0]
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
        s_cur = sysfn(1, 0, t0, rk.ptr(z), rk.ptr(buf))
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
        peak_u = sysfn(2, mode_index[q], t0, rk.ptr(z), rk.ptr(buf)) if has_ctrl[mode_index[q]] else 0.0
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
                0, -1, t0, s_cur, q, sup_kind, levels, entry, dwell, sysfn, max_switches, nsw, last_sw, min_gap,
                keep_log, log_t, log_f, log_to, log_s, fo, io, buf)

    while t < t1 and status == ST_COMPLETED:
        if keep_log and nsw + 4 > cap:
            # the log is full: save the state between two segments, the caller grows the log and resumes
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
            return
        # a switch exactly at the start of the J_a window opens the window too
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
        # declared breakpoints: the segment ends at the next one; the user's functions are evaluated
        # one ulp inside a breakpoint that bounds the segment (their one-sided values there)
        while ib < nbp and bps[ib] <= t:
            ib += 1
        seg[rk.SEG_TLO] = np.nextafter(t, math.inf) if (ib > 0 and bps[ib - 1] == t) else -math.inf
        seg[rk.SEG_THI] = math.inf
        seg[rk.SEG_CODE] = 0.0
        if ib < nbp and bps[ib] <= nb_:
            nb_ = bps[ib]
            seg[rk.SEG_THI] = np.nextafter(nb_, -math.inf)
        flags = (rk.FLAG_TAIL if tail_on else 0) | (
            rk.FLAG_CLAMP if (seg[rk.SEG_TLO] > -math.inf or seg[rk.SEG_THI] < math.inf) else 0)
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
                ok = rk.eval_aug(sysfn, m, flags, seg, ts, y, f)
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
                        h_abs, ok = rk.select_initial_step(sysfn, m, flags, seg, ts, y, nb_, ms, f, order_e, rtol,
                                                           atol, wrk, work2)
                        n_rhs += 1
                        if not ok:
                            t_bad = min(t_bad, ts + h_abs)
                else:
                    t_bad = min(t_bad, ts)
                if not ok and seg[rk.SEG_CODE] != 0.0:
                    status = _length_error(seg, ts if math.isinf(t_bad) else t_bad, m, fo, io)
                    break
                if not ok:
                    t_bad, n_retry, nf_stop, ms = _retry(t_bad, t_bad, ts, n_retry, max_step)
                    if nf_stop:
                        break
                    need = True
                    continue
            code, t_new, h_abs, h, nev = rk.step_impl(sysfn, m, flags, seg, kind, ts, y, f, h_abs, nb_, ms, rtol,
                                                     atol, error_exponent, A, C, B, E0, E1, ns, K, y_new, wrk, gen)
            n_rhs += nev
            if code == rk.STEP_NON_FINITE and seg[rk.SEG_CODE] != 0.0:
                status = _length_error(seg, t_new, m, fo, io)
                break
            if code == rk.STEP_NON_FINITE:
                t_bad, n_retry, nf_stop, ms = _retry(t_bad, t_new, ts, n_retry, max_step)
                if nf_stop:
                    break
                need = True
                continue
            if code == rk.STEP_TOO_SMALL:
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
                rk.hermite_rows(h, y, y_new, K, ns, Fd, 0, n)
                svH[0] = s_prev
                for j in range(n_ev):
                    rk.hermite_eval(ta, h, y, Fd, tl[j + 1], Xb[j + 1], n)
                sysfn(5, m, float(n_ev), rk.ptr(Xbf1), rk.ptr(svH1))
                h4 = h * h * h * h
                quiet = _lazy_quiet(svH, Xb, n_ev, n, lo, hi, peak_y, blow, LZ_SF * lz_rs * h4)
                if quiet and hc:
                    vu = sysfn(6, m, float(n_ev + 1), rk.ptr(Xbf), rk.ptr(tl))
                    quiet = vu + LZ_SF * lz_ru * h4 + 64.0 * EPS * abs(vu) < peak_u
                    if quiet:  # (and |u| at the start below its peak: _track searches after a record there)
                        quiet = sysfn(2, m, ta, rk.ptr(y), rk.ptr(buf)) < peak_u
            finished = t_new - nb_ >= 0
            if quiet:
                lz_age += 1
                h_prev = h_abs
                sv[n_ev] = svH[n_ev]  # (the full dense output's value too: both are y_old + (y_new - y_old))
            else:
                ok, t_stage = rk.dense_prepare(sysfn, m, flags, seg, kind, ta, h, y, y_new, K, A, C, Dn, ns, Fd, wrk, gen)
                if kind == rk.KIND_DOP853:
                    n_rhs += S - ns - 1
                if not ok and seg[rk.SEG_CODE] != 0.0:
                    status = _length_error(seg, t_stage, m, fo, io)
                    break
                if not ok:  # DOP853's extra dense-output stages
                    t_bad, n_retry, nf_stop, ms = _retry(t_bad, t_stage, ts, n_retry, max_step)
                    if nf_stop:
                        break
                    need = True
                    continue
                if kind == rk.KIND_DOP853 and not dense_consistent(K, dense_check.N_MAIN_DOP853, S, h, y, y_new,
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
                    rk.dense_eval(kind, ta, h, y, Fd, nF, tl[j + 1], Xb[j + 1], n)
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
                sysfn(5, m, float(n_ev), rk.ptr(Xbf1), rk.ptr(sv1))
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
                i, which = first_crossing(sv, lo, hi)
                a = tl[i - 1] if i > 0 else ta
                b = tl[i] if i > 0 else tb
                # excursions beyond a level that start and end between two samples (a touch with a tiny
                # overshoot): parabolic detector on each triple of samples before the first sign change,
                # then the extremum of s on the interpolant decides (as the scipy engine)
                if dir0 != 0:
                    # the first step after a switch: s left the switch falling (a lo guard fired) or rising
                    # (hi); ending the first sub-interval on the other side, it turned inside it, where a
                    # V-shaped dip of |y| (y through 0) or a sharp peak shows at no point: searched there
                    sg = dir0
                    if ((sv[1] > sv[0]) if sg < 0 else (sv[1] < sv[0])) and math.isfinite(lo if sg < 0 else hi):
                        tm, sm = _extremum(sysfn, m, kind, ta, h, y, Fd, nF, buf, n, tl[0], tl[1], sg,
                                           4.0 * EPS * max(1.0, abs(tl[1])), 200)
                        if (sm < lo) if sg < 0 else (sm > hi):
                            i = 1
                            which = sg
                            a = tl[0]
                            b = tm
                    dir0 = 0
                cmax = i if i > 0 else n_ev
                for c in range(1, cmax):
                    hit = 0
                    cand_hi, cand_lo = peak_candidates(tl[c - 1], tl[c], tl[c + 1], sv[c - 1], sv[c], sv[c + 1], lo, hi)
                    for sg in (1, -1):
                        if cand_hi if sg > 0 else cand_lo:
                            tm, sm = _extremum(sysfn, m, kind, ta, h, y, Fd, nF, buf, n, tl[c - 1], tl[c + 1], sg,
                                               4.0 * EPS * max(1.0, abs(tl[c + 1])), 200)
                            if (sm > hi) if sg > 0 else (sm < lo):
                                if hit == 0 or tm < b:
                                    hit = sg
                                    a = tl[c - 1]
                                    b = tm
                    if hit != 0:
                        i = c + 1
                        which = hit
                        break
                if i > 0:
                    level = lo if which < 0 else hi
                    target = lo_t if which < 0 else hi_t
                    # s at the bracket: an interior sample already holds it (the same dense output, the same
                    # output function: the same value), only the step start and an extremum are evaluated
                    fa = (sv[i - 1] if (i >= 2 and a == tl[i - 1]) else _s_at(sysfn, m, kind, ta, h, y, Fd, nF, a, buf, n)) - level
                    fb = (sv[i] if b == tl[i] else _s_at(sysfn, m, kind, ta, h, y, Fd, nF, b, buf, n)) - level
                    if fa == 0.0:
                        r = a
                        fr = fa
                    elif not (math.isfinite(fa) and math.isfinite(fb)):
                        status = ST_NON_FINITE
                        fo[F_TFAIL] = b
                        io[I_FAILMODE] = m
                        io[I_MSG] = 3
                        break
                    elif (fa < 0.0) == (fb < 0.0):
                        r = a  # the guard had already fired at a (1-ulp disagreement of two interpolants)
                        fr = fa
                    else:
                        r, fr, ok = _brent(sysfn, m, kind, ta, h, y, Fd, nF, buf, n, level, a, b, fa, fb,
                                           4.0 * EPS * max(1.0, abs(b)), 4.0 * EPS, 200)
                        if not ok:
                            status = ST_NON_FINITE
                            fo[F_TFAIL] = b
                            io[I_FAILMODE] = m
                            io[I_MSG] = 3
                            break
                    # the ulp nudge (at most 64 evaluations) until the guard has fired: at r itself the value
                    # f(r) = s(r) - level is known (s - level < 0 exactly when s < level)
                    fired = (fr < 0.0) if which < 0 else (fr > 0.0)
                    sr = math.nan
                    t_sr = math.nan
                    k_n = 0
                    while not (fired or r >= b):
                        r = min(np.nextafter(r, math.inf), b)
                        k_n += 1
                        if k_n == 64:
                            break
                        sr = _s_at(sysfn, m, kind, ta, h, y, Fd, nF, r, buf, n)
                        t_sr = r
                        fired = (sr < lo) if which < 0 else (sr > hi)
                    # the full state at the switch: the dense rows of the quadrature states first
                    rk.dense_rows(kind, h, y, y_new, K, Dn, ns, Fd, n, N, gen)
                    rk.dense_eval(kind, ta, h, y, Fd, nF, r, work2, N)
                    if t_sr != r:
                        sr = sysfn(1, m, r, rk.ptr(work2), rk.ptr(buf))
                    while ie < nte and te[ie] < r:
                        samp_t[ie] = te[ie]
                        rk.dense_eval(kind, ta, h, y, Fd, nF, te[ie], buf, n)
                        _copy(samp_x[ie], buf, n)
                        samp_q[ie] = q
                        ie += 1
                    pk = 0
                    while pk < i and tl[pk] < r:
                        pk += 1
                    tl[pk] = r
                    sv[pk] = sr
                    _copy(Xb[pk], work2, N)
                    peak_y, peak_u, settle_t = _track(sysfn, m, hc, kind, ta, h, y, Fd, nF, buf, n, tl, sv, Xbf, pk + 1,
                                                      peak_y, peak_u, settle_on, settle, settle_t, svH)
                    t = r
                    _copy(z, work2, N)
                    s_cur = sr
                    t_run = r
                    _copy(z_run, work2, N)
                    (q, lo, lo_t, hi, hi_t, dwell_end, nsw, last_sw, min_gap, status) = _supervise(
                        1, target, r, sr, q, sup_kind, levels, entry, dwell, sysfn, max_switches, nsw, last_sw, min_gap,
                        keep_log, log_t, log_f, log_to, log_s, fo, io, buf)
                    dir0 = which
                    switched = True
                    break
                while ie < nte and (te[ie] < tb or ((not finished) and te[ie] == tb)):
                    samp_t[ie] = te[ie]
                    rk.dense_eval(kind, ta, h, y, Fd, nF, te[ie], buf, n)
                    _copy(samp_x[ie], buf, n)
                    samp_q[ie] = q
                    ie += 1
                peak_y, peak_u, settle_t = _track(sysfn, m, hc, kind, ta, h, y, Fd, nF, buf, n, tl, sv, Xbf, n_ev + 1,
                                                  peak_y, peak_u, settle_on, settle, settle_t, svH)
                if lazy and not settle_on and not (ie < nte and te[ie] <= tb + (tb - ta)):
                    # calibrate on this full step (unless a sample lies within the next step's likely
                    # span): the largest gap between the Hermite part and the full dense output at the
                    # interior points, per h^4
                    lz_rs, lz_ru = _lazy_calibrate(sysfn, m, hc, ta, h, y, Fd, sv, tl, Xbf, buf, n_ev, n, N, lz_ncal,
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
                2, -1, t, s_cur, q, sup_kind, levels, entry, dwell, sysfn, max_switches, nsw, last_sw, min_gap,
                keep_log, log_t, log_f, log_to, log_s, fo, io, buf)
    if status != ST_COMPLETED:
        t = t_run
        _copy(z, z_run, N)
    while ie < nte and te[ie] <= t:
        samp_t[ie] = te[ie]
        _copy(samp_x[ie], z, n)
        samp_q[ie] = q
        ie += 1
    fo[F_J0] = z[n]
    fo[F_J1] = z[n + 1]
    fo[F_J2] = z[n + 2]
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
    # the sampled outputs and their norms (sysfn op 4), in the same call
    for j in range(min(ie, ys.shape[0])):
        ss[j] = sysfn(4, 0, 0.0, rk.ptr(samp_x[j]), rk.ptr(ys[j]))


@_jit
def batch_core(sysc, sysj, A, C, B, E0, E1, Dn, opt_f, opt_i, X0, atol, levels, entry, mode_index, has_ctrl,
               dwell, bps, counter, out_f, out_i, work, fo, io, x_last):
    """Runs of a batch (rows of ``X0``) without logs or samples, on one thread; fills rows of ``out_f`` / ``out_i``.

    Each thread takes the next run from the shared ``counter`` (an atomic increment), so
    the threads stay busy until the last run (no static chunks, no return to Python).
    Every run is the very :func:`simulate_core` call of a single run (``keep_log=False``).
    """
    R = X0.shape[0]
    n = X0.shape[1]
    te = fo[:0]
    logf = fo[:0]
    logi = io[:0]
    sx = work[:0].reshape((0, n))
    sq = io[:0]
    while True:
        r = rk.atomic_next(counter)
        if r >= R:
            break
        io[I_RESUME] = 0
        simulate_core(sysc, sysj, A, C, B, E0, E1, Dn, opt_f, opt_i, X0[r], atol, levels, entry, mode_index,
                      has_ctrl, dwell, bps, te, work, fo, io, logf, logi, logi, logf, te, sx, sq, x_last, sx, te)
        for k in range(NFO):
            out_f[r, k] = fo[k]
        for k in range(NIO):
            out_i[r, k] = io[k]


# ---------------------------------------------------------------------------------------------
# user functions → one first-class function value of a fixed signature
# ---------------------------------------------------------------------------------------------

_F8 = types.float64
_A1 = types.float64[::1]
_A1C = types.Array(types.float64, 1, "C")

_SYS_CACHE: dict = {}
_SYS_LOCK = threading.Lock()


_PLAIN = (int, float, complex, bool, str, bytes, type(None))


def _plain_value(v):
    if isinstance(v, _PLAIN):
        return True
    if isinstance(v, tuple):
        return all(_plain_value(e) for e in v)
    return isinstance(v, np.ndarray) and v.dtype.kind in "biufc"


def _cache_identity(fn):
    """A string that identifies ``fn``'s compiled code completely, or ``None`` if it cannot be cached safely.

    Only plain Python functions from a real source file qualify, whose closure
    cells hold plain values (numbers, strings, tuples of them, numeric arrays)
    and whose global names refer only to modules (``math``, ``np``): numba freezes
    globals and closure values into the compiled code, so anything else could make
    a cached copy stale.  The identity covers the file's contents, the code object
    and the closure values.
    """
    import hashlib
    import inspect
    import os
    import pickle

    if not isinstance(fn, pytypes.FunctionType):
        return None
    code = fn.__code__
    try:
        path = inspect.getfile(fn)
    except TypeError:
        return None
    if not os.path.isfile(path):
        return None
    if any(isinstance(c, pytypes.CodeType) for c in code.co_consts):
        return None
    for name in code.co_names:
        if name in fn.__globals__ and not isinstance(fn.__globals__[name], pytypes.ModuleType):
            return None
    cells = tuple(c.cell_contents for c in fn.__closure__ or ())
    if not all(_plain_value(v) for v in cells):
        return None
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        h.update(fh.read())
    h.update(repr((path, fn.__qualname__, code.co_firstlineno, code.co_code, code.co_consts, code.co_names,
                   code.co_varnames)).encode())
    h.update(pickle.dumps(cells, protocol=4))
    return h.hexdigest()


def _jitted(fn):
    """A fresh numba dispatcher of ``fn`` (of its ``py_func`` for a dispatcher the user compiled).

    Fresh, so that it freezes the current values of the globals and closure cells (a user's own
    dispatcher may hold a copy compiled with older ones); cached on disk only when that is safe
    (numba's index key covers the code and closure values, the source file stamp the rest, see
    :func:`_cache_identity`).
    """
    from numba.core.registry import CPUDispatcher

    if isinstance(fn, CPUDispatcher):
        py = fn.py_func
        opts = {k: v for k, v in fn.targetoptions.items() if k in ("fastmath", "error_model", "boundscheck", "nogil")}
        return nb.njit(cache=_cache_identity(py) is not None, **opts)(py)
    return nb.njit(cache=_cache_identity(fn) is not None)(fn)


def _vector_kind(rt):
    """``("array", None)``, ``("tuple", count)`` or ``None`` for a numba return type."""
    if isinstance(rt, types.Array) and rt.ndim == 1 and isinstance(rt.dtype, (types.Float, types.Integer)):
        return ("array", None)
    if isinstance(rt, types.BaseTuple) and all(isinstance(e, (types.Float, types.Integer)) for e in rt.types):
        return ("tuple", len(rt.types))
    return None


def _compile_user(fn, argtypes, field, want_array=True):
    """Compile one user function for ``argtypes``; ``ConfigError`` naming ``field`` if numba cannot.

    Returns ``(dispatcher, return_type)``.  Vector results may be 1-D arrays or
    tuples of numbers; tuples need no heap allocation, so they are the fast choice.
    """
    try:
        disp = _jitted(fn)
        disp.compile(argtypes)
        cres = disp.overloads[tuple(argtypes)]
        rt = cres.signature.return_type
    except ConfigError:
        raise
    except Exception as exc:  # numba's typing/lowering errors
        first = str(exc).strip().splitlines()
        brief = next((ln for ln in first if ln.strip()), type(exc).__name__)
        raise ConfigError(
            field,
            f"numba cannot compile this function ({type(exc).__name__}: {brief.strip()[:200]}); the numba engine "
            f"needs numba-compilable functions (numpy code, no Python objects) - use engine='scipy' for arbitrary "
            f"Python callables",
        ) from None
    if want_array:
        if _vector_kind(rt) is None:
            raise ConfigError(field, f"must return a 1-D float array or a tuple of numbers for the numba engine, "
                                     f"returns {rt}; use engine='scipy' otherwise")
    elif not isinstance(rt, (types.Float, types.Integer)):
        raise ConfigError(field, f"must return a number for the numba engine, returns {rt}")
    return disp, rt


def _sumsq(var, vk, acc, w, indent):
    """Generated lines adding ``|var|²`` to ``acc`` (unrolled for tuples)."""
    if vk[0] == "tuple":
        terms = " + ".join(f"{var}[{k}] * {var}[{k}]" for k in range(vk[1])) or "0.0"
        w(f"{indent}{acc} += {terms}")
    else:
        w(f"{indent}for k in range({var}.shape[0]):")
        w(f"{indent}    {acc} += {var}[k] * {var}[k]")


def _as_floats(var, vk, w, indent):
    """Generated line turning a tuple result into a homogeneous float tuple (so ``norm2`` can index it)."""
    if vk[0] == "tuple":
        items = ", ".join(f"float({var}[{k}])" for k in range(vk[1]))
        w(f"{indent}{var} = ({items}{',' if vk[1] == 1 else ''})")


def _gen_source(n, used, ctrl_of, has_dwell, kinds, lengths, guarded=False):
    """The source of the system function ``sysfn(op, m, t, zp, outp)`` (ops in the comments below).

    ``lengths``: what the probe at ``(t0, x0)`` found (``"OUT"``, ``"DIST"``, ``"CTRL_<i>"``).  A result
    returned as an array has its length checked on every evaluation (a tuple's is fixed by its type):
    op 0 then fills its output with NaN and returns :func:`supervisory.engine.rk.length_code`, the
    other ops return NaN, so that a result of another length can never be read or written out of bounds.
    ``guarded``: every user call is wrapped in ``try/except`` (the variant a run falls back to when a user
    function raised: ~3 % slower, so not the default).
    """
    L = []
    w = L.append

    def call(var, expr, fn, indent, op0):
        # generated call of a user function; guarded: an exception it raises ends the evaluation (op 0: NaN
        # and the code of rk.raised_code; other ops: NaN), it never unwinds the compiled loop
        if not guarded:
            w(f"{indent}{var} = {expr}")
            return
        w(f"{indent}try:")
        w(f"{indent}    {var} = {expr}")
        w(f"{indent}except Exception:")
        if op0:
            w(f"{indent}    for k in range({n + 3}):")
            w(f"{indent}        out[k] = math.nan")
            w(f"{indent}    return {rk.raised_code(fn)!r}")
        else:
            w(f"{indent}    return math.nan")

    def check(var, key, fn, indent, op0):
        # generated length check of an array result (nothing for a tuple: its length is its type)
        if kinds[key][0] != "array":
            return
        w(f"{indent}if {var}.shape[0] != {lengths[key]}:")
        if op0:
            w(f"{indent}    for k in range({n + 3}):")
            w(f"{indent}        out[k] = math.nan")
            w(f"{indent}    return -(1.0 + {fn} + 4.0 * {var}.shape[0])")
        else:
            w(f"{indent}    return math.nan")

    # z and out are raw data pointers (no array structs, so no reference counting on the hot path)
    w("def sysfn(op, m, t, zp, outp):")
    w("    if op == 0:  # the right-hand side first: the hot path")
    w(f"        x = carray(zp, ({n},))")
    w(f"        out = carray(outp, ({n + 3},))")
    call("d", "DIST(t)", rk.FN_DISTURBANCE, "        ", True)
    check("d", "DIST", rk.FN_DISTURBANCE, "        ", True)
    w("        uu = 0.0")
    for j, i in enumerate(used):
        w(f"        {'if' if j == 0 else 'elif'} m == {i}:")
        call("dx", f"RHS_{i}(t, x, d)", rk.FN_RHS, "            ", True)
        check("dx", f"RHS_{i}", rk.FN_RHS, "            ", True)
        for k in range(n):
            w(f"            out[{k}] = dx[{k}]")
        if ctrl_of[i]:
            call("u", f"CTRL_{i}(t, x)", rk.FN_CONTROL, "            ", True)
            check("u", f"CTRL_{i}", rk.FN_CONTROL, "            ", True)
            _sumsq("u", kinds[f"CTRL_{i}"], "uu", w, "            ")
    w("        else:")
    w("            for k in range(%d):" % n)
    w("                out[k] = math.nan")
    call("y", "OUT(x)", rk.FN_OUTPUT, "        ", True)
    check("y", "OUT", rk.FN_OUTPUT, "        ", True)
    w("        yy = 0.0")
    _sumsq("y", kinds["OUT"], "yy", w, "        ")
    w(f"        out[{n}] = yy")
    w(f"        out[{n + 1}] = uu")
    w("        return 0.0")
    w("    if op == 5 or op == 6:")
    w(f"        z = carray(zp, (int(t) * {n + 3},))")
    w("        out = carray(outp, (int(t),))")
    w("        x = z  # unused: ops 5 and 6 slice the rows of z themselves")
    w("    else:")
    w(f"        x = carray(zp, ({n},))")
    w(f"        out = carray(outp, ({n + 3},))")
    w("    if op == 1:")
    call("y", "OUT(x)", rk.FN_OUTPUT, "        ", False)
    check("y", "OUT", rk.FN_OUTPUT, "        ", False)
    _as_floats("y", kinds["OUT"], w, "        ")
    w("        return NORM(y)")
    w("    elif op == 2:")
    for j, i in enumerate([i for i in used if ctrl_of[i]]):
        w(f"        {'if' if j == 0 else 'elif'} m == {i}:")
        call("u", f"CTRL_{i}(t, x)", rk.FN_CONTROL, "            ", False)
        check("u", f"CTRL_{i}", rk.FN_CONTROL, "            ", False)
        _as_floats("u", kinds[f"CTRL_{i}"], w, "            ")
        w("            return NORM(u)")
    w("        return 0.0")
    # op 5: |y| of ``int(t)`` states, the rows of z (row length n + 3), into out[:int(t)]
    w("    elif op == 5:")
    w("        for j in range(int(t)):")
    if guarded:
        w("            try:")
        w(f"                y = OUT(z[j * {n + 3}:j * {n + 3} + {n}])")
        w("            except Exception:")
        w("                out[j] = math.nan")
        w("                continue")
    else:
        w(f"            y = OUT(z[j * {n + 3}:j * {n + 3} + {n}])")
    if kinds["OUT"][0] == "array":
        w(f"            if y.shape[0] != {lengths['OUT']}:")
        w("                out[j] = math.nan")
        w("                continue")
    _as_floats("y", kinds["OUT"], w, "            ")
    w("            out[j] = NORM(y)")
    w("        return 0.0")
    # op 6: max of |u| of mode m over the rows 1..int(t)-1 of z at the times out[j] (-inf if none)
    w("    elif op == 6:")
    w("        mx = -math.inf")
    for j, i in enumerate([i for i in used if ctrl_of[i]]):
        w(f"        {'if' if j == 0 else 'elif'} m == {i}:")
        w("            for j in range(1, int(t)):")
        call("u", f"CTRL_{i}(out[j], z[j * {n + 3}:j * {n + 3} + {n}])", rk.FN_CONTROL, "                ", False)
        check("u", f"CTRL_{i}", rk.FN_CONTROL, "                ", False)
        _as_floats("u", kinds[f"CTRL_{i}"], w, "                ")
        w("                v = NORM(u)")
        w("                if v > mx:")
        w("                    mx = v")
    w("        return mx")
    # op 4: the output at a sample into outp[:n_output], returns |y|
    w("    elif op == 4:")
    call("y", "OUT(x)", rk.FN_OUTPUT, "        ", False)
    w(f"        o4 = carray(outp, ({lengths['OUT']},))")
    if kinds["OUT"][0] == "array":
        w(f"        if y.shape[0] != {lengths['OUT']}:")
        w(f"            for k in range({lengths['OUT']}):")
        w("                o4[k] = math.nan")
        w("            return math.nan")
    _as_floats("y", kinds["OUT"], w, "        ")
    w("        for k in range(len(y)):")
    w("            o4[k] = y[k]")
    w("        return NORM(y)")
    w("    else:")
    if has_dwell:
        call("T", "float(DWELL(m, t))", 0, "        ", False)
        w("        return T")
    else:
        w("        return 0.0")
    return "\n".join(L) + "\n"


@nb.njit(cache=True)
def _norm_sqrt(y):
    acc = 0.0
    for i in range(y.shape[0]):
        acc += y[i] * y[i]
    return math.sqrt(acc)


_NO_DISTURBANCE = np.zeros(0)


@nb.njit(cache=True)
def _no_disturbance(t):
    # a constant (read-only) empty array: no allocation per evaluation
    return _NO_DISTURBANCE


def _sysfn_file(src, fns, kinds, stamp):
    """A real source file for the generated ``sysfn`` so that numba can cache it, or ``None``.

    The file lives in the numba cache directory under a name that hashes the
    generated source, the engine and the complete identity of every user function
    (:func:`_cache_identity`): different user functions can never share a cached
    ``sysfn``.  ``None`` if a user function cannot be cached safely.
    """
    import hashlib
    import os
    import tempfile

    from numba.core.registry import CPUDispatcher

    h = hashlib.sha256(src.encode())
    h.update(stamp)
    h.update(repr(sorted((k, str(v)) for k, v in kinds.items())).encode())
    for fn in fns:
        if fn is None or fn is _no_disturbance:
            h.update(repr(fn is None).encode())
            continue
        py = fn.py_func if isinstance(fn, CPUDispatcher) else fn
        ident = _cache_identity(py)
        if ident is None or (isinstance(fn, CPUDispatcher) and fn.targetoptions.get("cache") is not True):
            return None
        h.update(ident.encode())
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(tempfile.gettempdir(), "supervisory-numba")
    folder = os.path.join(base, "supervisory_sysfn")
    path = os.path.join(folder, f"sysfn_{h.hexdigest()[:32]}.py")
    try:
        os.makedirs(folder, exist_ok=True)
        if not os.path.isfile(path):
            tmp = f"{path}.{os.getpid()}.{threading.get_ident()}.tmp"
            with open(tmp, "w") as fh:
                fh.write(src)
            os.replace(tmp, path)
    except OSError:
        return None
    return path


_KIND_FIELDS = {"OUT": "system.output", "DIST": "system.disturbance", "RHS_": "system.modes[..].rhs",
                "CTRL": "system.modes[..].control"}


def compile_system(P: Problem, guarded: bool = False):
    """The compiled ``sysfn`` of ``P``'s system (cached per set of user functions).

    ``guarded``: the variant that catches exceptions of the user's functions (:func:`_gen_source`); a run
    whose user function raised is run again with it (:func:`run`, ``simulate_batch``), so that it ends with
    the status ``user_error`` and its partial result.
    """
    system = P.system
    spec = P.spec
    names = spec.mode_names
    used = sorted(set(int(i) for i in spec.mode_index))
    dist = system.disturbance if system.disturbance is not None else _no_disturbance
    dwell_fn = spec.dwell_fn if spec.kind == KIND_DWELL else None
    fns = [system.output, dist, dwell_fn]
    for i in used:
        md = system.modes[names[i]]
        fns += [md.rhs, md.control]
    key = (P.system.n_state, tuple(used), tuple(id(f) for f in fns), P.n_output, P.n_disturbance,
           tuple(P.control_lengths), bool(guarded))
    with _SYS_LOCK:
        hit = _SYS_CACHE.get(key)
        # reused only while the values numba froze into it (globals, closure cells, defaults) are unchanged
        if hit is not None and all(a is b for a, b in zip(hit[1], fns)) and hit[2].unchanged():
            return hit[0]
        frozen_now = frozen.snapshot(fns)
        t_start = time.perf_counter()
        n = system.n_state
        g: dict[str, Any] = {"math": math, "np": np, "carray": nb.carray}
        kinds: dict[str, Any] = {}
        g["OUT"], rt = _compile_user(system.output, (_A1C,), "system.output")
        kinds["OUT"] = _vector_kind(rt)
        g["DIST"], d_type = _compile_user(dist, (_F8,), "system.disturbance")
        kinds["DIST"] = _vector_kind(d_type) or ("array", None)
        g["NORM"] = norm2 if norm2 is not None else _norm_sqrt
        ctrl_of = {}
        rhs_kinds = {}
        for i in used:
            md = system.modes[names[i]]
            g[f"RHS_{i}"], rt = _compile_user(md.rhs, (_F8, _A1C, d_type), f"system.modes[{names[i]!r}].rhs")
            vk = _vector_kind(rt)
            rhs_kinds[i] = vk
            if vk[0] == "tuple" and vk[1] != n:
                raise ConfigError(f"system.modes[{names[i]!r}].rhs", f"returns {vk[1]} values, the state has {n}")
            ctrl_of[i] = md.control is not None
            if md.control is not None:
                g[f"CTRL_{i}"], rt = _compile_user(md.control, (_F8, _A1C), f"system.modes[{names[i]!r}].control")
                kinds[f"CTRL_{i}"] = _vector_kind(rt)
        if dwell_fn is not None:
            g["DWELL"], _ = _compile_user(dwell_fn, (types.int64, _F8), "supervisor.dwell", want_array=False)
        for i in used:
            kinds[f"RHS_{i}"] = rhs_kinds[i]
        lengths = {"OUT": P.n_output, "DIST": P.n_disturbance, **{f"RHS_{i}": n for i in used},
                   **{f"CTRL_{i}": int(P.control_lengths[i]) for i in used if ctrl_of[i]}}
        for fname_, vk in kinds.items():
            if vk[0] == "tuple" and fname_ in lengths and vk[1] != lengths[fname_]:
                raise ConfigError(_KIND_FIELDS.get(fname_[:4], "system"), f"returns {vk[1]} values in numba, "
                                  f"{lengths[fname_]} in Python at (t0, x0)")
        src = _gen_source(n, used, ctrl_of, dwell_fn is not None, kinds, lengths, guarded)
        fname = _sysfn_file(src, fns, kinds, rk.ENGINE_STAMP)
        cache = fname is not None
        if fname is None:
            fname = f"<supervisory-sysfn-{len(_SYS_CACHE)}>"
            linecache.cache[fname] = (len(src), None, src.splitlines(True), fname)
        modname = "supervisory_sysfn_" + (os.path.basename(fname)[6:-3] if cache else str(len(_SYS_CACHE)))
        mod = pytypes.ModuleType(modname)
        mod.__dict__.update(g)
        mod.__file__ = fname
        sys.modules[modname] = mod  # a cached sysfn finds its module (and globals) by name
        g = mod.__dict__
        exec(compile(src, fname, "exec"), g)
        try:
            sysfn = nb.njit(cache=cache, nogil=True)(g["sysfn"])
            sysfn.compile(rk.SYSFN_SIG)
        except Exception as exc:
            raise ConfigError("system", f"numba cannot combine the system's functions ({type(exc).__name__}: "
                                        f"{str(exc).strip().splitlines()[0][:200]}); use engine='scipy'") from None
        _addresses(sysfn)
        COMPILE_STATS["system"] = time.perf_counter() - t_start
        _SYS_CACHE[key] = (sysfn, fns, frozen_now)
        return sysfn


def _tableau(method):
    if not isinstance(method, str):
        raise ConfigError("method", f"the numba engine takes a method name ('DOP853' or 'DOPRI5'), got {method!r}")
    try:
        return get_tableau(method)
    except KeyError:
        raise ConfigError("method", f"unknown numba method {method!r}; choose 'DOP853' or 'DOPRI5' "
                                    f"(alias 'RK45'), or engine='scipy' for implicit methods") from None


_TAB_CACHE: dict = {}
_SPEC_CACHE: dict = {}


def _tableau_arrays(method):
    """``(name, kind, ns, error_order, (A, C, B, E0, E1, Dn))`` of a method (built once per method)."""
    hit = _TAB_CACHE.get(method) if isinstance(method, str) else None
    if hit is None:
        tb = _tableau(method)
        arrs = tuple(np.ascontiguousarray(a, dtype=float) for a in tb.kernel_arrays())
        hit = (tb.name, int(tb.dense_kind), int(tb.n_stages), int(tb.error_order), arrs)
        _TAB_CACHE[method] = hit
    return hit


def _spec_arrays(P: Problem):
    """``(levels, entry, mode_index, has_ctrl, dwell)`` of ``P``'s supervisor and system (cached per spec)."""
    spec = P.spec
    hit = _SPEC_CACHE.get(id(spec))
    if hit is not None and hit[0] is spec and hit[1] is P.system:
        return hit[2]
    names = spec.mode_names
    arrs = (np.array(spec.levels, float), np.array(spec.entry, float), np.array(spec.mode_index, np.int64),
            np.array([P.system.modes[nm].control is not None for nm in names], dtype=np.bool_),
            np.array(spec.dwell, float))
    if len(_SPEC_CACHE) > 256:
        _SPEC_CACHE.clear()
    _SPEC_CACHE[id(spec)] = (spec, P.system, arrs)
    return arrs


def prepare_arrays(P: Problem, method: str) -> dict:
    """The numeric arguments of :func:`simulate_core` for ``P`` (everything but ``sysfn``, ``x0``, the outputs)."""
    name, kind, ns, order_e, tab = _tableau_arrays(method)
    n = P.system.n_state
    at = P.atol
    if isinstance(at, float):
        atol = np.full(n + 3, at)
    else:
        atol = np.concatenate([np.asarray(at, float), np.full(3, np.min(at))])
    rt = P.rtol if isinstance(P.rtol, float) else float(np.min(P.rtol))
    opt_f = np.empty(NOF)
    opt_f[OF_T0] = P.t0
    opt_f[OF_T1] = P.t1
    opt_f[OF_RTOL] = rt
    opt_f[OF_MAX_STEP] = P.max_step
    opt_f[OF_FIRST_STEP] = math.nan if P.first_step is None else P.first_step
    opt_f[OF_SETTLE] = math.nan if P.settle_level is None else P.settle_level
    opt_f[OF_TAIL] = P.tail_start
    opt_f[OF_BLOW] = P.blow_up
    opt_f[OF_ERR_EXP] = -1.0 / (order_e + 1)
    opt_i = np.empty(NOI, np.int64)
    opt_i[OI_KIND] = kind
    opt_i[OI_NS] = ns
    opt_i[OI_ORDER_E] = order_e
    opt_i[OI_MAX_SWITCHES] = P.max_switches
    opt_i[OI_MAX_STEPS] = P.max_steps
    opt_i[OI_NEV] = P.event_points
    opt_i[OI_SUP_KIND] = P.spec.kind
    opt_i[OI_KEEP_LOG] = 1 if P.keep_log else 0
    opt_i[OI_RESTART] = RESTART_CODES[P.restart_step]
    opt_i[OI_LAZY] = 1 if P.lazy_dense else 0
    levels, entry, mode_index, has_ctrl, dwell = _spec_arrays(P)
    return dict(tab=tab, opt_f=opt_f, opt_i=opt_i, atol=atol, levels=levels, entry=entry, mode_index=mode_index,
                has_ctrl=has_ctrl, dwell=dwell, bps=np.array(P.breakpoints, float), method_name=name, kind=kind, ns=ns,
                n_ev=int(P.event_points))


def work_size(a: dict, n: int) -> int:
    """Length of the ``work`` array of :func:`simulate_core` (its layout is in simulate_core)."""
    N = n + 3
    A = a["tab"][0]
    S = A.shape[0]
    nF = 7 if a["kind"] == rk.KIND_DOP853 else a["tab"][5].shape[1]
    n_ev = a["n_ev"]
    return S * N + nF * N + 8 * N + 2 * (n_ev + 1) + (n_ev + 1) * N + n_ev + (n_ev + 1) + rk.SEG_SIZE


_I8 = types.int64
_A2 = types.float64[:, ::1]
_AI = types.int64[::1]
_TAB = (_A2, _A1, _A1, _A1, _A1, _A2)
_PROB = (_A1, _AI, _A1, _A1, _A1, _A1, _AI, types.boolean[::1], _A1, _A1)  # opt_f, opt_i, x0, atol, ..., dwell, bps
CORE_SIG = (_I8, _I8) + _TAB + _PROB + (_A1, _A1, _A1, _AI, _A1, _AI, _AI, _A1, _A1, _A2, _AI, _A1, _A2, _A1)
BATCH_SIG = ((_I8, _I8) + _TAB + (_A1, _AI, _A2) + _PROB[3:] + (_AI, _A2, types.int64[:, ::1], _A1, _A1, _AI, _A1))

_entry_lock = threading.Lock()
_entries: dict[str, Any] = {}


def _entry(name):
    """The cached, explicitly typed entry points (``"core"``: :func:`simulate_core`, ``"batch"``: :func:`batch_core`)."""
    e = _entries.get(name)
    if e is None:
        if name == "batch":
            _entry("core")  # batch_core calls the very overload of simulate_core compiled for single runs
        with _entry_lock:
            e = _entries.get(name)
            if e is None:
                t_start = time.perf_counter()
                fn, sig = {"core": (simulate_core, CORE_SIG), "batch": (batch_core, BATCH_SIG)}[name]
                fn.compile(sig)
                fn.disable_compile()
                e = fn
                COMPILE_STATS[f"kernel_{name}"] = time.perf_counter() - t_start
                _entries[name] = e
    return e


def _addresses(sysfn):
    """``(c_addr, jit_addr)`` of the compiled ``sysfn`` (looked up once; see :func:`supervisory.engine.rk.fnval`)."""
    addrs = getattr(sysfn, "_supervisory_addrs", None)
    if addrs is None:
        cres = sysfn.get_compile_result(rk.SYSFN_SIG)
        c_addr = cres.library.get_pointer_to_function(cres.fndesc.llvm_cfunc_wrapper_name)
        jit_addr = cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name)
        if not (c_addr and jit_addr):  # pragma: no cover - numba always provides both
            raise RuntimeError("no address for the compiled system function")
        addrs = (int(c_addr), int(jit_addr))
        sysfn._supervisory_addrs = addrs
    return addrs


def new_outputs(n: int):
    """Fresh ``fo``, ``io`` and ``x_last`` arrays for :func:`simulate_core`."""
    return np.zeros(NFO_ALL), np.zeros(NIO_ALL, np.int64), np.zeros(n)


# ---------------------------------------------------------------------------------------------
# results
# ---------------------------------------------------------------------------------------------


def status_message(P: Problem, fo, io, method_name: str) -> tuple[Status, str, dict]:
    """Status, message and failure info of one run from the kernel's outputs (the scipy engine's wording)."""
    st = int(io[I_STATUS])
    names = P.spec.mode_names
    mname = names[int(io[I_FAILMODE])] if 0 <= int(io[I_FAILMODE]) < len(names) else "?"
    msg = int(io[I_MSG])
    tf = float(fo[F_TFAIL])
    if st == ST_USER_ERROR:
        if msg == UE_DWELL:
            q = int(io[I_BADQ])
            sb = float(fo[F_BADS])
            v = float(fo[F_BADVAL])
            return (Status.USER_ERROR,
                    f"supervisor.dwell({q}, {sb:.17g}) returned {v!r} at t={tf:.17g}: a dwell time must be finite "
                    f"and > 0 (only T_0 may be 0, Remark 3)",
                    {"t_fail": tf, "function": "supervisor.dwell", "interval": q, "s": sb, "value": v})
        fn, got = rk.decode_length_code(float(fo[F_BADVAL]))
        field = _length_field(P, fn, mname)
        if got == rk.RAISED:
            return (Status.USER_ERROR,
                    f"{field} raised an exception at t={tf:.17g} (mode {mname!r}); numba does not keep the "
                    f"exception: run engine='scipy' (or the function itself at that time) to see it",
                    {"t_fail": tf, "mode": mname, "function": field})
        want = _expected_length(P, fn, int(io[I_FAILMODE]))
        return (Status.USER_ERROR,
                f"{field} returned {got} values at t={tf:.17g} (mode {mname!r}), {want} at (t0, x0): a user "
                f"function must keep the length of its result", {"t_fail": tf, "mode": mname, "function": field,
                                                                 "length": got, "expected_length": want})
    if st == ST_COMPLETED:
        return Status.COMPLETED, "reached the horizon", {}
    if st == ST_MAX_SWITCHES:
        return (Status.MAX_SWITCHES,
                f"switch limit max_switches={P.max_switches} reached at t={float(fo[F_TFINAL]):.17g}", {})
    if st == ST_NON_FINITE:
        if msg == 0:
            return (Status.NON_FINITE, f"mode {mname!r} returned a non-finite value at t={tf:.17g}",
                    {"t_fail": tf, "mode": mname})
        if msg == 1:
            return (Status.NON_FINITE,
                    f"mode {mname!r} returned a non-finite value at t={tf:.17g}; last finite state at "
                    f"t={float(fo[F_TLAST]):.17g}",
                    {"t_fail": tf, "mode": mname, "t_last": float(fo[F_TLAST])})
        return (Status.NON_FINITE, f"the output is non-finite near t={tf:.17g}", {"t_fail": tf, "mode": mname})
    if st == ST_STEP_SIZE:
        if msg == 1:
            return (Status.STEP_SIZE, f"step limit max_steps={P.max_steps} reached at t={tf:.17g} in mode "
                    f"{mname!r} ({method_name}); the mode may be stiff: try an implicit method such as "
                    f"method='BDF' or 'Radau' (engine='scipy')", {"t_fail": tf, "mode": mname})
        if msg == 2:
            return (Status.STEP_SIZE,
                    f"step size collapsed at t={tf:.17g} in mode {mname!r} ({method_name}): the dense output stayed "
                    f"inconsistent with its step (a feature of the right-hand side narrower than the step?); declare "
                    f"the times of jumps and pulses as SwitchedSystem(breakpoints=...)",
                    {"t_fail": tf, "mode": mname})
        return (Status.STEP_SIZE,
                f"step size collapsed at t={tf:.17g} in mode {mname!r} ({method_name}); the mode may be stiff: try "
                f"an implicit method such as method='BDF' or 'Radau' (engine='scipy')",
                {"t_fail": tf, "mode": mname})
    return (Status.BLOW_UP, f"|x| exceeded blow_up={P.blow_up:g} near t={tf:.17g} in mode {mname!r}",
            {"t_fail": tf, "mode": mname})


def _length_field(P: Problem, fn: int, mname: str) -> str:
    """The user function a length code names, as the field of the system."""
    if fn == rk.FN_RHS:
        return f"system.modes[{mname!r}].rhs"
    if fn == rk.FN_CONTROL:
        return f"system.modes[{mname!r}].control"
    if fn == rk.FN_OUTPUT:
        return "system.output"
    return "system.disturbance"


def _expected_length(P: Problem, fn: int, m: int) -> int:
    """The length the probe at ``(t0, x0)`` found for the function a length code names."""
    if fn == rk.FN_RHS:
        return P.system.n_state
    if fn == rk.FN_CONTROL:
        return int(P.control_lengths[m]) if m < len(P.control_lengths) else -1
    if fn == rk.FN_OUTPUT:
        return P.n_output
    return P.n_disturbance


def run_core(P: Problem, a: dict, sysfn, x0, te, ys, ss, log_cap: int = 4096):
    """Call :func:`simulate_core` once for ``P`` (growing the log and resuming when it fills up).

    ``a`` from :func:`prepare_arrays` (whether the log is kept is one of its options).
    Returns ``(fo, io, log, samp_t, samp_x, samp_q, x_last)`` with ``log = (t, from, to, s)``.
    """
    keep_log = bool(a["opt_i"][OI_KEEP_LOG])
    n = x0.shape[0]
    core = _entry("core")
    c_addr, jit_addr = _addresses(sysfn)
    A, C, B, E0, E1, Dn = a["tab"]
    fo, io, x_last = new_outputs(n)
    work = np.empty(work_size(a, n))
    nte = te.shape[0]
    samp_t = np.empty(nte)
    samp_x = np.empty((nte, n))
    samp_q = np.empty(nte, np.int64)
    cap = max(4, min(int(P.max_switches) + 4, log_cap)) if keep_log else 0
    log = (np.empty(cap), np.empty(cap, np.int64), np.empty(cap, np.int64), np.empty(cap))
    while True:
        core(c_addr, jit_addr, A, C, B, E0, E1, Dn, a["opt_f"], a["opt_i"], x0, a["atol"], a["levels"], a["entry"],
             a["mode_index"], a["has_ctrl"], a["dwell"], a["bps"], te, work, fo, io, log[0], log[1], log[2], log[3], samp_t,
             samp_x, samp_q, x_last, ys, ss)
        if io[I_STATUS] != ST_LOG_FULL:
            return fo, io, log, samp_t, samp_x, samp_q, x_last
        # the log is full: twice the room, the entries so far copied, and the run resumes where it stopped
        nl = int(io[I_NSW])
        cap = max(64, 2 * cap)
        grown = tuple(np.empty(cap, arr.dtype) for arr in log)
        for g, old in zip(grown, log):
            g[:nl] = old[:nl]
        log = grown
        io[I_RESUME] = 1


def run(P: Problem, method: str = "DOP853"):
    """Simulate the validated problem ``P`` with the compiled engine; returns a :class:`SimulationResult`.

    Parameters
    ----------
    P : Problem
        From :func:`supervisory.engine.problem.prepare`.
    method : {"DOP853", "DOPRI5"}
        ``"RK45"`` is accepted as an alias of ``"DOPRI5"`` (the same tableau as scipy's ``RK45``).

    Raises
    ------
    ConfigError
        Unknown method, or a user function numba cannot compile (the message
        names the function, e.g. ``system.modes['fast'].rhs``, and suggests
        ``engine="scipy"``).
    """
    a = prepare_arrays(P, method)
    sysfn = compile_system(P)
    keep_log = bool(P.keep_log)
    try:
        return _run_with(P, a, sysfn)
    except (ConfigError, KeyboardInterrupt, MemoryError):
        raise
    except Exception:
        # a user function raised inside the compiled loop (numba unwinds it): the same run again with the
        # guarded system function, which turns the exception into the status user_error at the same point
        return _run_with(P, a, compile_system(P, guarded=True))


def _run_with(P: Problem, a: dict, sysfn) -> SimulationResult:
    """:func:`run` with a given compiled system function."""
    keep_log = bool(P.keep_log)
    te = np.array(P.t_eval, float) if keep_log else _EMPTY
    nte = te.shape[0]
    ys_all = np.empty((nte, P.n_output))
    ss_all = np.empty(nte)
    x0 = np.array(P.x0, float)
    fo, io, (log_t, log_f, log_to, log_s), samp_t, samp_x, samp_q, x_last = run_core(
        P, a, sysfn, x0, te, ys_all, ss_all)
    status, message, info = status_message(P, fo, io, a["method_name"])
    if status == Status.NON_FINITE and int(io[I_MSG]) == 1:
        info["x_last"] = np.array(x_last)
    info["dense_rejections"] = int(io[I_DENSE_REJECT])
    nl = int(io[I_NLOG])
    spec = P.spec
    by_q = _mode_names_by_interval(spec)
    frm, to = log_f[:nl].copy(), log_to[:nl].copy()
    # switch_log's own name lookup costs ~0.1 µs a switch (0.6 ms for the 2,500 switches of case (7))
    log = SwitchLog(t=log_t[:nl].copy(), from_interval=frm, to_interval=to, s=log_s[:nl].copy(),
                    from_mode=tuple(by_q[frm].tolist()), to_mode=tuple(by_q[to].tolist()))
    ns_ = int(io[I_NSAMP])
    info = {"engine": "numba", "method": a["method_name"], "rtol": P.rtol, "atol": P.atol, **info}
    settle = float(fo[F_SETTLE])
    # the sampled outputs and their norms come from the compiled output function (sysfn op 4)
    if ns_ == nte:
        ts, xs, qs, ys, ss = samp_t, samp_x, samp_q, ys_all, ss_all
    else:
        ts, xs, qs = samp_t[:ns_].copy(), samp_x[:ns_].copy(), samp_q[:ns_].copy()
        ys, ss = ys_all[:ns_].copy(), ss_all[:ns_].copy()
    metrics = metrics_from(P, fo[F_J0:F_J2 + 1], float(fo[F_PEAK_Y]), float(fo[F_PEAK_U]), log.t,
                           None if math.isnan(settle) else settle, float(fo[F_TFINAL]), int(io[I_NSW]))
    if not keep_log:
        metrics["min_gap"] = float(fo[F_MINGAP])
    return SimulationResult(
        t=ts, x=xs, y=ys, s=ss, interval=qs, mode=tuple(by_q[qs].tolist()), switches=log,
        metrics=metrics, status=status, message=message, t_span=(P.t0, P.t1), n_steps=int(io[I_STEPS]),
        n_rhs=int(io[I_RHS]), initial_interval=int(io[I_Q0]), info=info, final_interval=int(io[I_QFINAL]),
    )


_EMPTY = np.zeros(0)  # (never written: no samples)


_NAMES_CACHE: dict = {}


def _mode_names_by_interval(spec):
    """The mode name of each interval as an object array (``by_q[q]``; cached per spec)."""
    hit = _NAMES_CACHE.get(id(spec))
    if hit is not None and hit[0] is spec:
        return hit[1]
    names = spec.mode_names
    by_q = np.array([names[k] for k in spec.mode_index] + [None], dtype=object)[:-1]  # (never a 2-D str array)
    if len(_NAMES_CACHE) > 256:
        _NAMES_CACHE.clear()
    _NAMES_CACHE[id(spec)] = (spec, by_q)
    return by_q
