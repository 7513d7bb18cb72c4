"""The compiled embedded Runge–Kutta step kernel (numba), shared by DOP853 and DOPRI5.

One step kernel :func:`rk_step` integrates any explicit tableau from
:mod:`supervisory.engine.tableaux`; the error norm, the step-size control and
the initial step follow scipy's ``RungeKutta`` solvers exactly (RMS norm of
``err / (atol + max(|y|, |y_new|) rtol)``, ``SAFETY = 0.9``,
``MIN_FACTOR = 0.2``, ``MAX_FACTOR = 10``, scipy's ``select_initial_step``,
DOP853's two-part error estimate), so that the numba and scipy engines take the
same steps up to rounding.

The right-hand side is a first-class function value ``sysfn`` of the fixed
signature :data:`SYSFN_SIG`::

    sysfn(op, m, t, z, out) -> float

``op = 0`` writes ``dx`` of mode ``m`` into ``out[:n]`` and ``|y|²``, ``|u|²`` into
``out[n]``, ``out[n + 1]``; ``op = 1`` returns ``|y(z[:n])|``; ``op = 2`` returns
``|u|`` of mode ``m``; ``op = 3`` returns the dwell time ``T_m(t)`` (``t`` carries
``s``).  Because the kernels only see this signature they compile once and are
cached on disk (``cache=True``); only the small user-side ``sysfn`` compiles in
a new process.

Importing this module imports numba.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = [
    "SYSFN_SIG", "SYSFN_TYPE", "KIND_DOP853", "KIND_POLY", "SAFETY", "MIN_FACTOR", "MAX_FACTOR",
    "rms_norm", "eval_aug", "select_initial_step", "rk_step", "error_norm", "step_impl", "dense_prepare",
    "dense_eval",
]

SYSFN_SIG = types.float64(types.int64, types.int64, types.float64, types.float64[::1], types.float64[::1])
"""Signature of the user-side system function ``sysfn(op, m, t, z, out) -> float``."""
SYSFN_TYPE = types.FunctionType(SYSFN_SIG)
"""Its numba first-class function type (what the cached kernels are compiled for)."""

KIND_DOP853 = 1  # == tableaux.DENSE_DOP853: two-part error estimate, Hairer's dense output
KIND_POLY = 0  # == tableaux.DENSE_POLY: one error estimate, polynomial dense output (DOPRI5)

SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0

STEP_OK = 0
STEP_TOO_SMALL = 1
STEP_NON_FINITE = 2

def _engine_stamp():
    import hashlib
    import os

    here = os.path.dirname(os.path.abspath(__file__))
    h = hashlib.sha256()
    for name in ("rk.py", "tableaux.py", "logic.py", "numba_engine.py"):
        with open(os.path.join(here, name), "rb") as fh:
            h.update(fh.read())
    return h.digest()


ENGINE_STAMP = _engine_stamp()
"""Hash of all the engine's compiled sources.

numba's disk cache checks only the source file of the cached function itself, so
an edit of ``rk.py`` would leave the cached ``simulate_core`` of
``numba_engine.py`` (with the old step kernel inlined) in use.  Every cached
engine function is therefore stamped with this hash of all engine files
(:func:`stamped`)."""


def stamped(disp):
    """Make ``disp``'s disk cache valid only for the current :data:`ENGINE_STAMP`."""
    cache_file = getattr(getattr(disp, "_cache", None), "_cache_file", None)
    if cache_file is not None and hasattr(cache_file, "_source_stamp"):
        cache_file._source_stamp = ENGINE_STAMP
    return disp


def cached_jit(**opts):
    """``numba.njit(cache=True, nogil=True, error_model="numpy", **opts)`` stamped with :data:`ENGINE_STAMP`."""
    def deco(fn):
        return stamped(nb.njit(cache=True, nogil=True, error_model="numpy", **opts)(fn))
    return deco


_jit = cached_jit()
_jit_inline = cached_jit(inline="always")


@intrinsic
def borrow(typingctx, arr):
    """A view of ``arr`` without a reference count (its ``meminfo`` is NULL).

    Profiling showed that more than half of a run's time went into ``NRT_incref`` /
    ``NRT_decref`` (atomic ``lock inc/dec``) on the work arrays, their row views and
    the arrays passed to the non-inlined kernels; on two threads sharing the
    tableau arrays these atomics also bounce cache lines between the cores.  A
    view with a NULL meminfo makes every incref/decref a no-op, as do all views
    taken from it.  The caller must keep ``arr`` itself alive (see :func:`keep`)
    for as long as the view is used.
    """
    if not isinstance(arr, types.Array):
        return None
    sig = arr(arr)

    def codegen(context, builder, sig, args):
        aty = sig.args[0]
        src = context.make_array(aty)(context, builder, args[0])
        dst = context.make_array(aty)(context, builder)
        for name in ("nitems", "itemsize", "data", "shape", "strides"):
            setattr(dst, name, getattr(src, name))
        dst.meminfo = cgutils.get_null_value(dst.meminfo.type)
        dst.parent = cgutils.get_null_value(dst.parent.type)
        return dst._getvalue()

    return sig, codegen


@intrinsic
def keep(typingctx, arr):
    """No-op use of its argument: keeps the owner of :func:`borrow` views alive up to this point."""
    sig = types.none(arr)

    def codegen(context, builder, sig, args):
        return context.get_dummy_value()

    return sig, codegen


@_jit
def rms_norm(v):
    """RMS norm ``|v|_2 / sqrt(len(v))``."""
    acc = 0.0
    for i in range(v.shape[0]):
        acc += v[i] * v[i]
    return math.sqrt(acc) / math.sqrt(v.shape[0])


@_jit_inline
def eval_aug(sysfn, m, tail, t, z, out):
    """Augmented right-hand side ``(dx, |y|², |u|², tail·|y|²)``; ``False`` if anything is non-finite."""
    n = z.shape[0] - 3
    sysfn(0, m, t, z, out)
    out[n + 2] = out[n] if tail else 0.0
    for i in range(z.shape[0]):
        if not math.isfinite(out[i]):
            return False
    return True


@_jit
def select_initial_step(sysfn, m, tail, t0, y0, t_bound, max_step, f0, order, rtol, atol, work, f1):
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
    if not eval_aug(sysfn, m, tail, t0 + h0, work, f1):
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
def rk_step(sysfn, m, tail, t, y, f, h, A, C, B, ns, K, y_new, work):
    """One explicit RK step of size ``h`` (stages ``0..ns-1``, then the FSAL stage ``ns``).

    Fills ``K[0..ns]`` and ``y_new``; returns ``(finite, t_last_stage)``.  The
    stage sums run over the state index innermost (independent, vectorisable
    updates rather than one long dependent chain per component).
    """
    N = y.shape[0]
    for i in range(N):
        K[0, i] = f[i]
    for s in range(1, ns):
        for i in range(N):
            work[i] = y[i]
        for j in range(s):
            a = A[s, j] * h
            if a != 0.0:
                for i in range(N):
                    work[i] += K[j, i] * a
        if not eval_aug(sysfn, m, tail, t + C[s] * h, work, K[s]):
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
    return eval_aug(sysfn, m, tail, t + h, y_new, K[ns]), t + h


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


@_jit
def step_impl(sysfn, m, tail, kind, t, y, f, h_abs, t_bound, max_step, rtol, atol, error_exponent,
              A, C, B, E0, E1, ns, K, y_new, work):
    """scipy's ``RungeKutta._step_impl``: retry until the error norm is below one.

    Returns ``(code, t_new, h_abs_next, h, n_eval)`` with ``code`` one of
    ``STEP_OK``, ``STEP_TOO_SMALL`` (step collapse) or ``STEP_NON_FINITE`` (then
    ``t_new`` is the time of the failing stage).  On success ``y_new`` holds the
    new state and ``K[ns]`` its derivative.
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
        ok, t_bad = rk_step(sysfn, m, tail, t, y, f, h, A, C, B, ns, K, y_new, work)
        nev += ns
        if not ok:
            return STEP_NON_FINITE, t_bad, h_abs, h, nev
        en = error_norm(kind, K, h, y, y_new, rtol, atol, E0, E1, ns)
        if en < 1.0:
            if en == 0.0:
                factor = MAX_FACTOR
            else:
                factor = min(MAX_FACTOR, SAFETY * en ** error_exponent)
            if step_rejected:
                factor = min(1.0, factor)
            h_abs *= factor
            return STEP_OK, t_new, h_abs, h, nev
        # like Python's max(MIN_FACTOR, x): a NaN norm shrinks the step until it collapses
        fac = SAFETY * en ** error_exponent
        if not fac > MIN_FACTOR:
            fac = MIN_FACTOR
        h_abs *= fac
        step_rejected = True


@_jit
def dense_prepare(sysfn, m, tail, kind, t_old, h, y_old, y_new, K, A, C, Dn, ns, F, work):
    """Coefficients ``F`` of the step's dense output (DOP853: 3 extra stages are evaluated).

    Returns ``(finite, t_stage)``.
    """
    N = y_old.shape[0]
    if kind == KIND_DOP853:
        S = A.shape[0]
        for s in range(ns + 1, S):
            for i in range(N):
                acc = 0.0
                for j in range(s):
                    acc += K[j, i] * A[s, j]
                work[i] = y_old[i] + acc * h
            if not eval_aug(sysfn, m, tail, t_old + C[s] * h, work, K[s]):
                return False, t_old + C[s] * h
        for i in range(N):
            dy = y_new[i] - y_old[i]
            F[0, i] = dy
            F[1, i] = h * K[0, i] - dy
            F[2, i] = 2.0 * dy - h * (K[ns, i] + K[0, i])
            for r in range(4):
                acc = 0.0
                for j in range(S):
                    acc += Dn[r, j] * K[j, i]
                F[3 + r, i] = h * acc
        return True, t_old
    nq = Dn.shape[1]
    for i in range(N):
        for k in range(nq):
            acc = 0.0
            for j in range(ns + 1):
                acc += K[j, i] * Dn[j, k]
            F[k, i] = acc
    return True, t_old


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
