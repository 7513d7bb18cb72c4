"""Where a step's guard fires, and the state there: the event search both compiled loops run on a step.

:func:`_first_event` finds the first guard that fires on a step from its points (the sign checks, the
turn after a switch, the excursion detector); :func:`_locate` brackets the crossing, runs Brent's method
and the ulp nudge on the dense output, and forms the full state at the switch.  The Runge–Kutta loop
(:func:`.loop.simulate_core`) and the exact propagators' loop (:func:`.expm_loop.expm_core`) call the
same two functions (the latter a copy with its own extremum tolerance); docs/numerics.md describes the
rules.
"""

from __future__ import annotations

import math

import numpy as np

from .events import _copy
from .kernel import dense_eval
from .layout import F_TFAIL, I_FAILMODE, I_MSG, ST_COMPLETED, ST_NON_FINITE
from .outline import TRACK_AT
from .primitives import EPS, _jit, _jit_inline, first_crossing, peak_candidates, ptr, rt_int, sys_call
from .roots import _brent, _extremum, _s_at


@_jit_inline
def _first_event(sysfn, m, kind, ta, h, y, F, nF, buf, n, tl, sv, lo, hi, dir0, n_ev, dense):
    """The first event of a step from its points ``tl[0..n_ev]``, ``sv`` (``s`` there): ``(i, which, a, b, need)``.

    ``i > 0``: a guard fires between ``tl[i-1]`` and ``tl[i]`` (``which`` -1: ``lo``, +1: ``hi``), its
    bracket ``[a, b]``; ``i <= 0``: none.  ``dir0``: the direction of ``s`` after the last switch while the
    first sub-interval of the step after it is unchecked (the caller clears it).  ``dense``: whether the
    step's dense output ``F`` is formed; when an extremum search needs it and it is not, ``need`` is
    ``True`` and nothing else is meant: the caller forms it and calls again.
    """
    i, which = first_crossing(sv, lo, hi)
    a = tl[i - 1] if i > 0 else ta
    b = tl[i] if i > 0 else tl[n_ev]
    # excursions beyond a level that start and end between two samples (a touch with a tiny
    # overshoot): parabolic detector on each triple of samples before the first sign change,
    # then the extremum of s on the interpolant decides (as the scipy engine)
    if dir0 != 0:
        # the first step after a switch: s left the switch falling (a lo guard fired) or rising
        # (hi); ending the first sub-interval on the other side, it turned inside it, where a
        # V-shaped dip of |y| (y through 0) or a sharp peak shows at no point: searched there
        sg = dir0
        if ((sv[1] > sv[0]) if sg < 0 else (sv[1] < sv[0])) and math.isfinite(lo if sg < 0 else hi):
            if not dense:
                return i, which, a, b, True
            tm, sm = _extremum(sysfn, m, kind, ta, h, y, F, nF, buf, n, tl[0], tl[1], float(sg),
                               4.0 * EPS * max(1.0, abs(tl[1])), rt_int(200), rt_int(1))
            if (sm < lo) if sg < 0 else (sm > hi):
                i = 1
                which = sg
                a = tl[0]
                b = tm
    cmax = i if i > 0 else n_ev
    for c in range(1, cmax):
        hit = 0
        cand_hi, cand_lo = peak_candidates(tl[c - 1], tl[c], tl[c + 1], sv[c - 1], sv[c], sv[c + 1], lo, hi)
        for sg in (1, -1):
            if cand_hi if sg > 0 else cand_lo:
                if not dense:
                    return i, which, a, b, True
                tm, sm = _extremum(sysfn, m, kind, ta, h, y, F, nF, buf, n, tl[c - 1], tl[c + 1], float(sg),
                                   4.0 * EPS * max(1.0, abs(tl[c + 1])), rt_int(200), rt_int(1))
                if (sm > hi) if sg > 0 else (sm < lo):
                    if hit == 0 or tm < b:
                        hit = sg
                        a = tl[c - 1]
                        b = tm
        if hit != 0:
            i = c + 1
            which = hit
            break
    return i, which, a, b, False


@_jit  # a call, not inlined: the kernel's own compile stays small (docs/engines.md, "Compile time")
def _locate(fns, sysfn, m, hc, kind, ta, h, y, F, nF, buf, n, N, i, which, a, b, lo, hi, tl, sv, Xb, Xbf, work2, te,
            ie, samp_t, samp_x, samp_q, q, peak_y, peak_u, settle_on, settle, settle_t, svH, fo, io):
    """The switch of the event ``(i, which, a, b)`` of :func:`_first_event` on the step's dense output ``F``.

    Returns ``(status, r, s(r), ie, peak_y, peak_u, settle_t)``: the crossing ``r`` (Brent's method on
    ``s - level``, then the ulp nudge until the guard has fired), its full state in ``work2`` (``F``'s
    quadrature rows must be formed), the samples before it, and the peaks up to it (the point ``r``
    replaces the later ones in ``tl``, ``sv``, ``Xb``).  A non-finite ``s`` at the bracket: status
    ``non_finite`` (recorded in ``fo`` / ``io``).
    """
    level = lo if which < 0 else hi
    # s at the bracket: an interior sample already holds it (the same dense output, the same
    # output function: the same value), only the step start and an extremum are evaluated
    fa = (sv[i - 1] if (i >= 2 and a == tl[i - 1]) else _s_at(sysfn, m, kind, ta, h, y, F, nF, a, buf, n)) - level
    fb = (sv[i] if b == tl[i] else _s_at(sysfn, m, kind, ta, h, y, F, nF, b, buf, n)) - level
    if fa == 0.0:
        r = a
        fr = fa
    elif not (math.isfinite(fa) and math.isfinite(fb)):
        fo[F_TFAIL] = b
        io[I_FAILMODE] = m
        io[I_MSG] = 3
        return ST_NON_FINITE, a, math.nan, ie, peak_y, peak_u, settle_t
    elif (fa < 0.0) == (fb < 0.0):
        r = a  # the guard had already fired at a (1-ulp disagreement of two interpolants)
        fr = fa
    else:
        r, fr, ok = _brent(sysfn, m, kind, ta, h, y, F, nF, buf, n, level, a, b, fa, fb,
                           4.0 * EPS * max(1.0, abs(b)), 4.0 * EPS, rt_int(200))
        if not ok:
            fo[F_TFAIL] = b
            io[I_FAILMODE] = m
            io[I_MSG] = 3
            return ST_NON_FINITE, a, math.nan, ie, peak_y, peak_u, settle_t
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
        sr = _s_at(sysfn, m, kind, ta, h, y, F, nF, r, buf, n)
        t_sr = r
        fired = (sr < lo) if which < 0 else (sr > hi)
    # the full state at the switch
    dense_eval(kind, ta, h, y, F, nF, r, work2, N)
    if t_sr != r:
        sr = sys_call(sysfn, 1, m, r, ptr(work2), ptr(buf))
    nte = te.shape[0]
    while ie < nte and te[ie] < r:
        samp_t[ie] = te[ie]
        dense_eval(kind, ta, h, y, F, nF, te[ie], buf, n)
        _copy(samp_x[ie], buf, n)
        samp_q[ie] = q
        ie += 1
    pk = 0
    while pk < i and tl[pk] < r:
        pk += 1
    tl[pk] = r
    sv[pk] = sr
    _copy(Xb[pk], work2, N)
    peak_y, peak_u, settle_t = TRACK_AT(fns, sysfn, m, hc, kind, ta, h, y, F, nF, buf, n, tl, sv, Xbf, pk + 1,
                                      peak_y, peak_u, settle_on, settle, settle_t, svH)
    return ST_COMPLETED, r, sr, ie, peak_y, peak_u, settle_t
