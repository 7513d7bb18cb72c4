"""The compiled embedded Runge–Kutta step kernel, shared by DOP853 and DOPRI5.

One step kernel :func:`rk_step` integrates any explicit tableau from
:mod:`supervisory.engine.tableaux`; the error norm, the step-size control and the initial step
follow scipy's ``RungeKutta`` solvers exactly (RMS norm of
``err / (atol + max(|y|, |y_new|) rtol)``, ``SAFETY = 0.9``, ``MIN_FACTOR = 0.2``,
``MAX_FACTOR = 10``, scipy's ``select_initial_step``, DOP853's two-part error estimate), so that
the numba and scipy engines take the same steps up to rounding.  DOP853 runs the literal
kernels of :mod:`.dop853` when the arrays are exactly its tableau.
"""

from __future__ import annotations

import math

import numpy as np

from .dop853 import dop853_dense, dop853_error, dop853_rows, dop853_step
from .primitives import KIND_DOP853, _jit, _jit_inline, eval_aug, hermite_rows, rt_int, specialised

GEN = False
"""Whether the step, error norm and dense output are DOP853's generated kernels (:mod:`.dop853`) or the generic
tableau kernels: a constant of each copy (:data:`STEP_IMPL`), so that a kernel compiles only its own path."""

SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0

STEP_OK = 0
STEP_TOO_SMALL = 1
STEP_NON_FINITE = 2


@_jit
def select_initial_step(sysfn, m, tail, seg, t0, y0, t_bound, max_step, f0, order, rtol, atol, work, f1):
    """scipy's ``select_initial_step`` (Hairer's algorithm); returns ``(h, finite)``."""
    N = y0.shape[0]
    interval_length = abs(t_bound - t0)
    if interval_length == 0.0:
        return 0.0, True
    d0 = 0.0
    d1 = 0.0
    for i in range(N):
        sc = atol[i] + abs(y0[i]) * rtol
        d0 += (y0[i] / sc) ** 2
        d1 += (f0[i] / sc) ** 2
    d0 = math.sqrt(d0) / math.sqrt(N)
    d1 = math.sqrt(d1) / math.sqrt(N)
    if d0 < 1e-5 or d1 < 1e-5:
        h0 = 1e-6
    else:
        h0 = 0.01 * d0 / d1
    h0 = min(h0, interval_length)
    for i in range(N):
        work[i] = y0[i] + h0 * f0[i]
    if not eval_aug(sysfn, m, tail, seg, t0 + h0, work, f1):
        return h0, False
    d2 = 0.0
    for i in range(N):
        sc = atol[i] + abs(y0[i]) * rtol
        d2 += ((f1[i] - f0[i]) / sc) ** 2
    d2 = math.sqrt(d2) / math.sqrt(N) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / (order + 1))
    return min(100.0 * h0, h1, interval_length, max_step), True


@_jit
def rk_step(sysfn, m, tail, seg, t, y, f, h, A, C, B, ns, K, y_new, work):
    """One explicit RK step of size ``h`` (stages ``0..ns-1``, then the FSAL stage ``ns``).

    Fills ``K[0..ns]`` and ``y_new``; returns ``(finite, t_last_stage)``.  The
    stage sums run over the state index innermost (independent, vectorisable
    updates rather than one long dependent chain per component).
    """
    N = y.shape[0]
    nx = N - 3  # the stage inputs: the state only (the quadrature states are no input of the right-hand side)
    for i in range(N):
        K[0, i] = f[i]
    for s in range(1, ns):
        for i in range(nx):
            work[i] = y[i]
        for j in range(s):
            a = A[s, j] * h
            if a != 0.0:
                for i in range(nx):
                    work[i] += K[j, i] * a
        if not eval_aug(sysfn, m, tail, seg, t + C[s] * h, work, K[s]):
            return False, t + C[s] * h
    for i in range(N):
        y_new[i] = 0.0
    for j in range(ns):
        b = B[j]
        if b != 0.0:
            for i in range(N):
                y_new[i] += K[j, i] * b
    for i in range(N):
        y_new[i] = y[i] + h * y_new[i]
    return eval_aug(sysfn, m, tail, seg, t + h, y_new, K[ns]), t + h


@_jit
def error_norm(kind, K, h, y, y_new, rtol, atol, E0, E1, ns):
    """scipy's error norm: DOP853's two-part estimate (``kind = 1``) or the RMS norm of ``h K^T E``."""
    N = y.shape[0]
    if kind == KIND_DOP853:
        e5 = 0.0
        e3 = 0.0
        for i in range(N):
            sc = atol[i] + max(abs(y[i]), abs(y_new[i])) * rtol
            a5 = 0.0
            a3 = 0.0
            for j in range(ns + 1):
                a5 += K[j, i] * E0[j]
                a3 += K[j, i] * E1[j]
            a5 /= sc
            a3 /= sc
            e5 += a5 * a5
            e3 += a3 * a3
        if e5 == 0.0 and e3 == 0.0:
            return 0.0
        denom = e5 + 0.01 * e3
        return abs(h) * e5 / math.sqrt(denom * N)
    acc = 0.0
    for i in range(N):
        sc = atol[i] + max(abs(y[i]), abs(y_new[i])) * rtol
        a = 0.0
        for j in range(ns + 1):
            a += K[j, i] * E0[j]
        a = a * h / sc
        acc += a * a
    return math.sqrt(acc) / math.sqrt(N)


@_jit_inline
def _err_pow(en, e):
    """``en ** e`` of the step-size control; DOP853's ``e = -1/8`` as three square roots.

    ``pow`` was ~4 % of a run; the roots agree with it to a few ulps (NaN, 0 and inf
    as ``pow``), which only moves the next step size by as much.
    """
    if e == -0.125:
        return 1.0 / math.sqrt(math.sqrt(math.sqrt(en)))
    return en ** e


@_jit_inline
def step_impl(sysfn, m, tail, seg, kind, t, y, f, h_abs, t_bound, max_step, rtol, atol, error_exponent,
              A, C, B, E0, E1, ns, K, y_new, work):
    """scipy's ``RungeKutta._step_impl``: retry until the error norm is below one.

    Returns ``(code, t_new, h_abs_next, h, n_eval)`` with ``code`` one of
    ``STEP_OK``, ``STEP_TOO_SMALL`` (step collapse) or ``STEP_NON_FINITE`` (then
    ``t_new`` is the time of the failing stage).  On success ``y_new`` holds the
    new state and ``K[ns]`` its derivative.  In the copy with ``GEN = True`` (:data:`STEP_IMPL`) the
    generated DOP853 kernels run, in the other the generic tableau kernels (:func:`rk_step`).
    """
    min_step = 10.0 * abs(np.nextafter(t, math.inf) - t)
    if h_abs > max_step:
        h_abs = max_step
    elif h_abs < min_step:
        h_abs = min_step
    step_rejected = False
    nev = 0
    while True:
        if h_abs < min_step:
            return STEP_TOO_SMALL, t, h_abs, 0.0, nev
        h = h_abs
        t_new = t + h
        if t_new - t_bound > 0:
            t_new = t_bound
        h = t_new - t
        h_abs = abs(h)
        if GEN:
            ok, t_bad = dop853_step(sysfn, m, tail, seg, t, y, f, h, K, y_new, work)
        else:
            ok, t_bad = rk_step(sysfn, m, tail, seg, t, y, f, h, A, C, B, ns, K, y_new, work)
        nev += ns
        if not ok:
            return STEP_NON_FINITE, t_bad, h_abs, h, nev
        if GEN:
            en = dop853_error(K, h, y, y_new, rtol, atol, work)
        else:
            en = error_norm(kind, K, h, y, y_new, rtol, atol, E0, E1, ns)
        if en < 1.0:
            if en == 0.0:
                factor = MAX_FACTOR
            else:
                factor = min(MAX_FACTOR, SAFETY * _err_pow(en, error_exponent))
            if step_rejected:
                factor = min(1.0, factor)
            h_abs *= factor
            return STEP_OK, t_new, h_abs, h, nev
        # like Python's max(MIN_FACTOR, x): a NaN norm shrinks the step until it collapses
        fac = SAFETY * _err_pow(en, error_exponent)
        if not fac > MIN_FACTOR:
            fac = MIN_FACTOR
        h_abs *= fac
        step_rejected = True


@_jit  # a call, not inlined: the kernel's own compile stays small (docs/engines.md, "Compile time")
def dense_prepare(sysfn, m, tail, seg, kind, t_old, h, y_old, y_new, K, A, C, Dn, ns, F, work):
    """Coefficients ``F`` of the step's dense output for the state (DOP853: 3 extra stages are evaluated).

    Only the rows of the state components ``0..N-4`` are written (the interior sign
    checks and the root location read no more); the rows of the three quadrature
    states follow with :func:`dense_rows` where a full state is interpolated (at a
    switch).  Returns ``(finite, t_stage)``.  ``GEN`` (the copy of :data:`DENSE_PREPARE`): the arrays are
    DOP853's (:func:`dop853_matches`), use the generated code with literal coefficients.
    """
    if GEN:
        return dop853_dense(sysfn, m, tail, seg, t_old, h, y_old, y_new, K, F, work)
    N = y_old.shape[0]
    nx = N - 3
    if kind == KIND_DOP853:
        S = A.shape[0]
        for s in range(ns + 1, S):
            for i in range(nx):
                acc = 0.0
                for j in range(s):
                    acc += K[j, i] * A[s, j]
                work[i] = y_old[i] + acc * h
            if not eval_aug(sysfn, m, tail, seg, t_old + C[s] * h, work, K[s]):
                return False, t_old + C[s] * h
    dense_rows(kind, h, y_old, y_new, K, Dn, ns, F, rt_int(0), nx)
    return True, t_old


@_jit_inline
def dense_rows(kind, h, y_old, y_new, K, Dn, ns, F, i0, i1):
    """Rows ``F[:, i0:i1]`` of the dense output, once the stages (DOP853: all 16) are in ``K`` (``GEN``: the generated code)."""
    if GEN:
        dop853_rows(h, y_old, y_new, K, F, i0, i1)
        return
    if kind == KIND_DOP853:
        S = K.shape[0]
        hermite_rows(h, y_old, y_new, K, ns, F, i0, i1)
        for i in range(i0, i1):
            for r in range(4):
                acc = 0.0
                for j in range(S):
                    acc += Dn[r, j] * K[j, i]
                F[3 + r, i] = h * acc
        return
    nq = Dn.shape[1]
    for i in range(i0, i1):
        for k in range(nq):
            acc = 0.0
            for j in range(ns + 1):
                acc += K[j, i] * Dn[j, k]
            F[k, i] = acc


@_jit_inline
def hermite_eval(t_old, h, y_old, F, t, out, nout):
    """The cubic Hermite part of DOP853's dense output (rows 0-2 of ``F``) at ``t``.

    The full dense output is this plus ``x^2 (1-x)^2 P(x)`` (``P`` from rows 3-6); at the
    step's end (``x = 1``) both give ``y_old + F[0]`` to the last bit.
    """
    x = (t - t_old) / h
    x1 = 1.0 - x
    for i in range(nout):
        v = F[2, i] * x
        v = (v + F[1, i]) * x1
        v = (v + F[0, i]) * x
        out[i] = v + y_old[i]


@_jit_inline
def dense_eval(kind, t_old, h, y_old, F, nF, t, out, nout):
    """The dense output at ``t`` for the first ``nout`` components into ``out``."""
    x = (t - t_old) / h
    if kind == KIND_DOP853 and nF == 7:
        # Hairer's nested form unrolled (the same operations, in the same order, as the loop below)
        x1 = 1.0 - x
        for i in range(nout):
            v = F[6, i] * x
            v = (v + F[5, i]) * x1
            v = (v + F[4, i]) * x
            v = (v + F[3, i]) * x1
            v = (v + F[2, i]) * x
            v = (v + F[1, i]) * x1
            v = (v + F[0, i]) * x
            out[i] = v + y_old[i]
        return
    if kind == KIND_DOP853:
        for i in range(nout):
            v = 0.0
            for r in range(nF):
                v += F[nF - 1 - r, i]
                if r % 2 == 0:
                    v *= x
                else:
                    v *= 1.0 - x
            out[i] = v + y_old[i]
        return
    for i in range(nout):
        v = 0.0
        p = 1.0
        for k in range(nF):
            p *= x
            v += F[k, i] * p
        out[i] = h * v + y_old[i]


# the two copies of the step and the dense output: GEN = True (DOP853's generated kernels) and False
# (any tableau); a copy of simulate_core calls one pair (loop.KERNELS)
_DR = {g: specialised(dense_rows, "__dop853" if g else "__generic", GEN=g) for g in (True, False)}
DENSE_ROWS = _DR
DENSE_PREPARE = {g: specialised(dense_prepare, "__dop853" if g else "__generic", GEN=g, dense_rows=_DR[g])
                 for g in (True, False)}
STEP_IMPL = {g: specialised(step_impl, "__dop853" if g else "__generic", GEN=g) for g in (True, False)}
