"""Supervisor logic shared by every engine.

Plain functions over float arrays, written in the subset of Python that numba
compiles: the scipy engine calls them as they are, the numba engine compiles the
very same functions with ``numba.njit``.  Nothing here knows how the flow is
integrated.

An *armed* supervisor watches two guards on ``s = |h(x)|``:

* ``lo``: a switch to ``lo_target`` the first time ``s < lo`` (a strict sign
  change of ``s - lo`` from ``>= 0`` to ``< 0``);
* ``hi``: a switch to ``hi_target`` the first time ``s > hi`` (a strict sign
  change of ``s - hi`` from ``<= 0`` to ``> 0``; a tangential touch is no switch).

A target of ``-1`` means the guard is off (its level is ``±inf``).
"""

from __future__ import annotations

import math

from ..core.supervisors import KIND_DWELL, KIND_FIXED, KIND_HYSTERESIS  # noqa: F401 (the spec's kinds; compiled in)

NO_TARGET = -1


def interval_of(levels, s):
    """Index ``q`` with ``Δ_q <= s < Δ_{q+1}`` (``levels`` holds ``Δ_0..Δ_M``)."""
    q = 0
    for k in range(1, levels.shape[0]):
        if s >= levels[k]:
            q = k
        else:
            break
    return q


def band_of(levels, entry, s):
    """Index ``k`` of the entry band ``[Δ_k, χ_k)`` containing ``s``, or -1 in the hysteresis set."""
    q = interval_of(levels, s)
    M = levels.shape[0] - 1
    if q == M or s < entry[q]:
        return q
    return NO_TARGET


def hysteresis_guards(levels, entry, q):
    """Guards of interval ``q``: below ``χ_{q-1}`` → ``q-1``, above ``Δ_{q+1}`` → ``q+1``.

    A guard into an empty band (``χ_k = Δ_k``) is off: eq. (7) can never find
    ``s`` in ``[Δ_k, χ_k)``, so that neighbour is never entered.
    """
    M = levels.shape[0] - 1
    if q > 0 and entry[q - 1] > levels[q - 1]:
        lo = entry[q - 1]
        lo_t = q - 1
    else:
        lo = -math.inf
        lo_t = NO_TARGET
    if q < M and (q + 1 == M or entry[q + 1] > levels[q + 1]):
        hi = levels[q + 1]
        hi_t = q + 1
    else:
        hi = math.inf
        hi_t = NO_TARGET
    return lo, lo_t, hi, hi_t


def dwell_guards(levels, entry, q, s):
    """Guards of the dwell-time supervisor in interval ``q`` after its dwell, at ``s``.

    ``s`` must lie in no band ``k != q``.  The next switch happens when ``s``
    enters the nearest non-empty band of another interval: from above, the first
    band ``b != q`` with ``Δ_b > s`` (it fires when ``s`` rises above ``Δ_b``);
    from below, the last band ``b != q`` with ``χ_b <= s`` (it fires when ``s``
    falls below ``χ_b``).  Inside ``[χ_{q-1}, Δ_{q+1})`` these are the hysteresis
    guards ``χ_{q-1}`` and ``Δ_{q+1}``; in a cell ``[χ_k, Δ_{k+1})`` of the
    hysteresis set with ``k, k+1 != q`` they are ``χ_k`` and ``Δ_{k+1}``.  Empty
    bands (``χ_b = Δ_b``) can never be entered and are passed over.
    """
    M = levels.shape[0] - 1
    hi = math.inf
    hi_t = NO_TARGET
    for b in range(1, M + 1):
        if levels[b] > s and b != q and (b == M or entry[b] > levels[b]):
            hi = levels[b]
            hi_t = b
            break
    lo = -math.inf
    lo_t = NO_TARGET
    for b in range(M - 1, -1, -1):
        if entry[b] <= s and b != q and entry[b] > levels[b]:
            lo = entry[b]
            lo_t = b
            break
    return lo, lo_t, hi, hi_t


def first_crossing(s_values, lo, hi):
    """First index ``i >= 1`` at which a guard fires in a sequence of samples.

    ``s_values[0]`` is the value at the start of the sub-step sequence (no guard
    fired there).  Returns ``(i, which)`` with ``which`` = -1 for ``lo``, +1 for
    ``hi``, or ``(-1, 0)`` when no guard fires.  The sign test compares values
    (never multiplies them), so guard values of order 1e-300 still register.
    """
    for i in range(1, s_values.shape[0]):
        if s_values[i] < lo:
            return i, -1
        if s_values[i] > hi:
            return i, 1
    return -1, 0


def next_sample_level(s_values, level):
    """Index of the last sample ``>= level`` (or -1): used for the settling time."""
    last = -1
    for i in range(s_values.shape[0]):
        if s_values[i] >= level:
            last = i
    return last


def norm2(y):
    """Euclidean norm of ``y`` without underflow or overflow (``|y|`` of order 1e-300 stays exact).

    The plain ``sqrt(sum y_i^2)`` when the sum lies well inside the normal range (then no
    square that matters can underflow and none can overflow); otherwise scaled by ``max|y_i|``.
    """
    acc = 0.0
    for i in range(len(y)):
        acc += y[i] * y[i]
    if acc > 1e-290 and acc < 1e290:
        return math.sqrt(acc)
    scale = 0.0
    for i in range(len(y)):
        a = abs(y[i])
        if a > scale:
            scale = a
    if scale == 0.0 or not math.isfinite(scale):
        return scale if not math.isnan(scale) else math.nan
    acc = 0.0
    for i in range(len(y)):
        r = y[i] / scale
        acc += r * r
    return scale * math.sqrt(acc)


def peak_candidate(t0, t1, t2, s0, s1, s2, level, sign):
    """Whether a guard may fire *between* three samples although none of them fired.

    Interior sign checks miss an excursion beyond a level that starts and ends
    between two samples (a tangential touch with a tiny overshoot).  The parabola
    through ``(t0, s0), (t1, s1), (t2, s2)`` is used as a detector: for
    ``sign = +1`` (the ``hi`` guard) it flags a concave parabola whose vertex lies
    in ``[t0, t2]`` with a vertex value above ``level - margin``; for ``sign = -1``
    (the ``lo`` guard) a convex one whose vertex value is below ``level + margin``.
    ``margin`` is the variation of the three samples, so far-away extrema are not
    refined.  The engine then maximises (minimises) ``s`` on ``[t0, t2]`` on the
    dense output and, if the guard has fired at the extremum, locates the first
    root on ``[t0, t_extremum]``.
    """
    if not math.isfinite(level):
        return False
    h0 = t1 - t0
    h1 = t2 - t1
    if h0 <= 0.0 or h1 <= 0.0:
        return False
    d0 = (s1 - s0) / h0
    d1 = (s2 - s1) / h1
    c = (d1 - d0) / (t2 - t0)  # s ≈ s1 + b (t - t1) + c (t - t1)^2
    if sign > 0:
        if not c < 0.0:
            return False
    else:
        if not c > 0.0:
            return False
    b = d0 + c * h0  # slope at t1
    tv = t1 - b / (2.0 * c)
    if tv < t0 or tv > t2:
        return False
    v = s1 - b * b / (4.0 * c)
    margin = abs(s1 - s0) + abs(s2 - s1)
    if sign > 0:
        return v >= level - margin
    return v <= level + margin


def peak_window(tl, sv, cnt, level):
    """Where the maximum of a step may lie above ``level`` although no evaluated point is: ``(a, b)`` or NaNs.

    ``tl[0..cnt-1]`` are the evaluated times of one step (its start, interior points and end)
    and ``sv`` the values there; ``level`` is the peak so far, this step's points included.
    Around the largest point (kept one point inside the ends), the parabola detector of
    :func:`peak_candidate` decides whether the continuous maximum may exceed ``level``; the engine
    then maximises on the dense output over the window (the metrics ``peak_y``/``peak_u``
    are maxima of the continuous signal, docs/numerics.md).  A step of two points is searched
    whole when its larger end reaches ``level``.
    """
    if cnt < 2:
        return math.nan, math.nan
    c = 0
    for j in range(1, cnt):
        if sv[j] > sv[c]:
            c = j
    if cnt == 2:
        if sv[c] >= level:
            return tl[0], tl[1]
        return math.nan, math.nan
    i = min(max(c, 1), cnt - 2)
    if peak_candidate(tl[i - 1], tl[i], tl[i + 1], sv[i - 1], sv[i], sv[i + 1], level, 1):
        return tl[i - 1], tl[i + 1]
    return math.nan, math.nan


def peak_candidates(t0, t1, t2, s0, s1, s2, lo, hi):
    """``(peak_candidate(..., hi, +1), peak_candidate(..., lo, -1))`` with their shared work done once.

    The very formulas of :func:`peak_candidate`; only one of the two can hold (the
    parabola is either concave or convex), so the vertex is computed at most once.
    """
    hi_on = math.isfinite(hi)
    lo_on = math.isfinite(lo)
    if not (hi_on or lo_on):
        return False, False
    h0 = t1 - t0
    h1 = t2 - t1
    if h0 <= 0.0 or h1 <= 0.0:
        return False, False
    d0 = (s1 - s0) / h0
    d1 = (s2 - s1) / h1
    c = (d1 - d0) / (t2 - t0)
    if c < 0.0:
        if not hi_on:
            return False, False
    elif c > 0.0:
        if not lo_on:
            return False, False
    else:
        return False, False
    b = d0 + c * h0
    tv = t1 - b / (2.0 * c)
    if tv < t0 or tv > t2:
        return False, False
    v = s1 - b * b / (4.0 * c)
    margin = abs(s1 - s0) + abs(s2 - s1)
    if c < 0.0:
        return v >= hi - margin, False
    return False, v <= lo + margin


def sampled_hysteresis(levels, entry, q, s):
    """Eq. (7) read on a sample ``s``: from interval ``q`` up while ``s >= Δ_{q+1}``, else down while ``s < χ_{q-1}``.

    The guards are those of :func:`hysteresis_guards` (a guard into an empty band is off), closed
    on the upper side because a sample has no crossing to locate: ``s`` on ``Δ_{q+1}`` is above it
    (the interval containing ``s`` is closed on the left).  Several intervals may be crossed at
    one sample; the result is where the rule stops (docs/sampled.md).
    """
    while True:
        lo, lo_t, hi, hi_t = hysteresis_guards(levels, entry, q)
        if hi_t != NO_TARGET and s >= hi:
            q = hi_t
        elif lo_t != NO_TARGET and s < lo:
            q = lo_t
        else:
            return q


def sampled_dwell(levels, entry, q, s, dwell_over):
    """Eq. (3) read on a sample ``s``: after the dwell, the interval ``b != q`` whose band ``[Δ_b, χ_b)`` holds ``s``.

    ``q`` while the dwell lasts (``dwell_over`` false) or when ``s`` lies in no other band.
    """
    if not dwell_over:
        return q
    b = band_of(levels, entry, s)
    if b != NO_TARGET and b != q:
        return b
    return q
