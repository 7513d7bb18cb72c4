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
    "dense_rows", "dense_eval",
]

SYSFN_SIG = types.float64(types.int64, types.int64, types.float64, types.CPointer(types.float64),
                          types.CPointer(types.float64))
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

# the segment descriptor ``seg`` of :func:`eval_aug` (a float array of SEG_SIZE entries)
SEG_TLO, SEG_THI, SEG_CODE = range(3)
SEG_SIZE = 3
# the segment's flags (the ``tail`` argument of eval_aug and the functions that pass it on)
FLAG_TAIL = 1
FLAG_CLAMP = 2
# the user function a length code names (:func:`length_code`)
FN_RHS, FN_CONTROL, FN_OUTPUT, FN_DISTURBANCE = range(4)


def length_code(fn: int, got: int) -> float:
    """The system function's return for a result of the wrong length: ``-(1 + fn + 4 got)`` (never 0)."""
    return -(1.0 + fn + 4.0 * got)


RAISED = 2 ** 40
"""The "length" of a :func:`length_code` that means: the function raised an exception."""


def raised_code(fn: int) -> float:
    """The system function's return when the user function ``fn`` raised (a :func:`length_code`)."""
    return length_code(fn, RAISED)


def decode_length_code(code: float) -> tuple[int, int]:
    """``(fn, got)`` of a :func:`length_code`."""
    v = int(round(-code)) - 1
    return v % 4, v // 4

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


FASTMATH = {"contract"}
"""LLVM fast-math flags of the engine's kernels: only ``contract`` (``a * b + c`` may become one
fused multiply-add, as C compilers do by default), never reassociation or finite-math assumptions.
(``arcp`` -- divisions by one divisor as one reciprocal -- was measured ~3 % faster but breaks
tolerances of order 1e-315: the reciprocal of a subnormal scale overflows, see tests/test_traps.py.)"""


def cached_jit(**opts):
    """``numba.njit(cache=True, nogil=True, error_model="numpy", _nrt=False, **opts)`` stamped with :data:`ENGINE_STAMP`.

    The engine's compiled code never allocates (every array comes from the caller), so
    it is compiled without numba's runtime (``_nrt=False``): no reference counting of
    arrays and views at all.  Profiling showed ``NRT_incref`` / ``NRT_decref`` calls at
    first above half, later still ~10 % of a run, even on reference-count-free views.
    """
    def deco(fn):
        kw = dict(cache=True, nogil=True, error_model="numpy", _nrt=False, fastmath=FASTMATH)
        kw.update(opts)
        return stamped(nb.njit(**kw)(fn))
    return deco


_jit = cached_jit()
_jit_inline = cached_jit(inline="always")


@intrinsic
def fnval(typingctx, c_addr, jit_addr):
    """The function value of :data:`SYSFN_TYPE` at the compiled addresses ``c_addr``, ``jit_addr``.

    The kernels receive the user-side ``sysfn`` as two integers (its cfunc-wrapper
    and its jit entry address, looked up once per compiled system) instead of a
    function object: no per-call unboxing of a first-class function (which asks
    numba and LLVM for the addresses on every call, ~20 µs), and the kernels'
    signatures hold only plain types.  Calls go through ``jit_addr`` (numba's own
    calling convention), exactly as for an unboxed dispatcher.  The caller keeps
    the compiled ``sysfn`` alive.
    """
    if not (isinstance(c_addr, types.Integer) and isinstance(jit_addr, types.Integer)):
        return None
    sig = SYSFN_TYPE(c_addr, jit_addr)

    def codegen(context, builder, sig, args):
        sfunc = cgutils.create_struct_proxy(SYSFN_TYPE)(context, builder)
        vp = context.get_value_type(types.voidptr)
        sfunc.c_addr = builder.inttoptr(args[0], vp)
        sfunc.py_addr = cgutils.get_null_value(vp)
        sfunc.jit_addr = builder.inttoptr(args[1], vp)
        return sfunc._getvalue()

    return sig, codegen


@intrinsic
def atomic_next(typingctx, counter):
    """Atomically ``counter[0] += 1``; returns the old value (the batch's shared run counter)."""
    if not (isinstance(counter, types.Array) and counter.dtype == types.int64):
        return None
    sig = types.int64(counter)

    def codegen(context, builder, sig, args):
        arr = context.make_array(sig.args[0])(context, builder, args[0])
        one = context.get_constant(types.int64, 1)
        return builder.atomic_rmw("add", arr.data, one, "seq_cst")

    return sig, codegen


@intrinsic
def ptr(typingctx, arr):
    """The data pointer of ``arr`` (what :data:`SYSFN_SIG` takes: no array struct, no reference count)."""
    if not isinstance(arr, types.Array):
        return None
    sig = types.CPointer(arr.dtype)(arr)

    def codegen(context, builder, sig, args):
        return context.make_array(sig.args[0])(context, builder, args[0]).data

    return sig, codegen


@intrinsic
def ptr_at(typingctx, arr, k):
    """The address of ``arr[k]`` of a 1-D array (a row of a flat block, for :data:`SYSFN_SIG`)."""
    if not (isinstance(arr, types.Array) and arr.ndim == 1 and isinstance(k, types.Integer)):
        return None
    sig = types.CPointer(arr.dtype)(arr, k)

    def codegen(context, builder, sig, args):
        data = context.make_array(sig.args[0])(context, builder, args[0]).data
        return builder.gep(data, [args[1]])

    return sig, codegen


@_jit
def rms_norm(v):
    """RMS norm ``|v|_2 / sqrt(len(v))``."""
    acc = 0.0
    for i in range(v.shape[0]):
        acc += v[i] * v[i]
    return math.sqrt(acc) / math.sqrt(v.shape[0])


@_jit_inline
def eval_aug(sysfn, m, tail, seg, t, z, out):
    """Augmented right-hand side ``(dx, |y|², |u|², tail·|y|²)``; ``False`` if anything is non-finite.

    ``tail``: the segment's flags, ``FLAG_TAIL`` (the ``J_a`` window is open) and ``FLAG_CLAMP``: the
    user's functions are then evaluated at ``t`` clamped to ``[seg[SEG_TLO], seg[SEG_THI]]`` (one
    ulp inside a declared breakpoint that bounds the segment, ``∓inf`` on an open side).  ``seg``
    holds those bounds (see :data:`SEG_SIZE`); a non-zero return of
    the system function (a result of the wrong length, :func:`length_code`) is kept in
    ``seg[SEG_CODE]`` and the evaluation fails.
    """
    n = z.shape[0] - 3
    tt = t
    if tail & FLAG_CLAMP:  # only on a segment bounded by a declared breakpoint
        if tt < seg[SEG_TLO]:
            tt = seg[SEG_TLO]
        if tt > seg[SEG_THI]:
            tt = seg[SEG_THI]
    r = sysfn(0, m, tt, ptr(z), ptr(out))
    out[n + 2] = out[n] if tail & FLAG_TAIL else 0.0
    for i in range(z.shape[0]):
        if not math.isfinite(out[i]):
            seg[SEG_CODE] = r  # a result of the wrong length (the system function wrote NaN) or 0
            return False
    return True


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
              A, C, B, E0, E1, ns, K, y_new, work, gen=False):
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
        if gen:
            ok, t_bad = dop853_step(sysfn, m, tail, seg, t, y, f, h, K, y_new, work)
        else:
            ok, t_bad = rk_step(sysfn, m, tail, seg, t, y, f, h, A, C, B, ns, K, y_new, work)
        nev += ns
        if not ok:
            return STEP_NON_FINITE, t_bad, h_abs, h, nev
        if gen:
            en = dop853_error(K, h, y, y_new, rtol, atol)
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


@_jit_inline
def dense_prepare(sysfn, m, tail, seg, kind, t_old, h, y_old, y_new, K, A, C, Dn, ns, F, work, gen=False):
    """Coefficients ``F`` of the step's dense output for the state (DOP853: 3 extra stages are evaluated).

    Only the rows of the state components ``0..N-4`` are written (the interior sign
    checks and the root location read no more); the rows of the three quadrature
    states follow with :func:`dense_rows` where a full state is interpolated (at a
    switch).  Returns ``(finite, t_stage)``.  ``gen``: the arrays are DOP853's
    (:func:`dop853_matches`), use the generated code with literal coefficients.
    """
    if gen:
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
    dense_rows(kind, h, y_old, y_new, K, Dn, ns, F, 0, nx, False)
    return True, t_old


@_jit_inline
def dense_rows(kind, h, y_old, y_new, K, Dn, ns, F, i0, i1, gen=False):
    """Rows ``F[:, i0:i1]`` of the dense output, once the stages (DOP853: all 16) are in ``K``."""
    if gen:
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
def hermite_rows(h, y_old, y_new, K, ns, F, i0, i1):
    """Rows 0-2 of DOP853's dense output for the components ``i0..i1-1``: its cubic Hermite part.

    They need no extra stage (``K[0]`` and ``K[ns]`` are the derivatives at both ends of the
    step); :func:`dense_rows` and :func:`dop853_rows` form the same rows with this function.
    """
    for i in range(i0, i1):
        dy = y_new[i] - y_old[i]
        F[0, i] = dy
        F[1, i] = h * K[0, i] - dy
        F[2, i] = 2.0 * dy - h * (K[ns, i] + K[0, i])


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


# ---- generated by tools/gen_dop853.py from tableaux.get_tableau('DOP853') (do not edit by hand: run
# `python tools/gen_dop853.py --write`): the step, error norm and dense output with the tableau as
# literals (zero coefficients dropped, the operations in the order of the generic kernels; the same
# values up to where the compiler fuses a multiply-add, see FASTMATH).  simulate_core uses them only
# when dop853_matches() confirms that the kernel arrays are exactly this tableau (checked once per
# run); any other tableau takes the generic kernels. ----


@_jit_inline
def dop853_step(sysfn, m, tail, seg, t, y, f, h, K, y_new, work):
    """:func:`rk_step` for DOP853 with the tableau as literals (zero coefficients dropped, same operation order)."""
    N = y.shape[0]
    nx = N - 3  # the stage inputs: the state only (the quadrature states are no input of the right-hand side)
    for i in range(N):
        K[0, i] = f[i]
    a0 = 0.05260015195876773 * h
    for i in range(nx):
        work[i] = y[i] + K[0, i] * a0
    ts = t + 0.05260015195876773 * h
    if not eval_aug(sysfn, m, tail, seg, ts, work, K[1]):
        return False, ts
    a0 = 0.0197250569845379 * h
    a1 = 0.0591751709536137 * h
    for i in range(nx):
        work[i] = y[i] + K[0, i] * a0 + K[1, i] * a1
    ts = t + 0.0789002279381516 * h
    if not eval_aug(sysfn, m, tail, seg, ts, work, K[2]):
        return False, ts
    a0 = 0.02958758547680685 * h
    a2 = 0.08876275643042054 * h
    for i in range(nx):
        work[i] = y[i] + K[0, i] * a0 + K[2, i] * a2
    ts = t + 0.1183503419072274 * h
    if not eval_aug(sysfn, m, tail, seg, ts, work, K[3]):
        return False, ts
    a0 = 0.2413651341592667 * h
    a2 = -0.8845494793282861 * h
    a3 = 0.924834003261792 * h
    for i in range(nx):
        work[i] = y[i] + K[0, i] * a0 + K[2, i] * a2 + K[3, i] * a3
    ts = t + 0.2816496580927726 * h
    if not eval_aug(sysfn, m, tail, seg, ts, work, K[4]):
        return False, ts
    a0 = 0.037037037037037035 * h
    a3 = 0.17082860872947386 * h
    a4 = 0.12546768756682242 * h
    for i in range(nx):
        work[i] = y[i] + K[0, i] * a0 + K[3, i] * a3 + K[4, i] * a4
    ts = t + 0.3333333333333333 * h
    if not eval_aug(sysfn, m, tail, seg, ts, work, K[5]):
        return False, ts
    a0 = 0.037109375 * h
    a3 = 0.17025221101954405 * h
    a4 = 0.06021653898045596 * h
    a5 = -0.017578125 * h
    for i in range(nx):
        work[i] = y[i] + K[0, i] * a0 + K[3, i] * a3 + K[4, i] * a4 + K[5, i] * a5
    ts = t + 0.25 * h
    if not eval_aug(sysfn, m, tail, seg, ts, work, K[6]):
        return False, ts
    a0 = 0.03709200011850479 * h
    a3 = 0.17038392571223998 * h
    a4 = 0.10726203044637328 * h
    a5 = -0.015319437748624402 * h
    a6 = 0.008273789163814023 * h
    for i in range(nx):
        work[i] = y[i] + K[0, i] * a0 + K[3, i] * a3 + K[4, i] * a4 + K[5, i] * a5 + K[6, i] * a6
    ts = t + 0.3076923076923077 * h
    if not eval_aug(sysfn, m, tail, seg, ts, work, K[7]):
        return False, ts
    a0 = 0.6241109587160757 * h
    a3 = -3.3608926294469414 * h
    a4 = -0.868219346841726 * h
    a5 = 27.59209969944671 * h
    a6 = 20.154067550477894 * h
    a7 = -43.48988418106996 * h
    for i in range(nx):
        work[i] = y[i] + K[0, i] * a0 + K[3, i] * a3 + K[4, i] * a4 + K[5, i] * a5 + K[6, i] * a6 + K[7, i] * a7
    ts = t + 0.6512820512820513 * h
    if not eval_aug(sysfn, m, tail, seg, ts, work, K[8]):
        return False, ts
    a0 = 0.47766253643826434 * h
    a3 = -2.4881146199716677 * h
    a4 = -0.590290826836843 * h
    a5 = 21.230051448181193 * h
    a6 = 15.279233632882423 * h
    a7 = -33.28821096898486 * h
    a8 = -0.020331201708508627 * h
    for i in range(nx):
        work[i] = y[i] + K[0, i] * a0 + K[3, i] * a3 + K[4, i] * a4 + K[5, i] * a5 + K[6, i] * a6 + K[7, i] * a7 + K[8, i] * a8
    ts = t + 0.6 * h
    if not eval_aug(sysfn, m, tail, seg, ts, work, K[9]):
        return False, ts
    a0 = -0.9371424300859873 * h
    a3 = 5.186372428844064 * h
    a4 = 1.0914373489967295 * h
    a5 = -8.149787010746927 * h
    a6 = -18.52006565999696 * h
    a7 = 22.739487099350505 * h
    a8 = 2.4936055526796523 * h
    a9 = -3.0467644718982196 * h
    for i in range(nx):
        work[i] = y[i] + K[0, i] * a0 + K[3, i] * a3 + K[4, i] * a4 + K[5, i] * a5 + K[6, i] * a6 + K[7, i] * a7 + K[8, i] * a8 + K[9, i] * a9
    ts = t + 0.8571428571428571 * h
    if not eval_aug(sysfn, m, tail, seg, ts, work, K[10]):
        return False, ts
    a0 = 2.273310147516538 * h
    a3 = -10.53449546673725 * h
    a4 = -2.0008720582248625 * h
    a5 = -17.9589318631188 * h
    a6 = 27.94888452941996 * h
    a7 = -2.8589982771350235 * h
    a8 = -8.87285693353063 * h
    a9 = 12.360567175794303 * h
    a10 = 0.6433927460157636 * h
    for i in range(nx):
        work[i] = y[i] + K[0, i] * a0 + K[3, i] * a3 + K[4, i] * a4 + K[5, i] * a5 + K[6, i] * a6 + K[7, i] * a7 + K[8, i] * a8 + K[9, i] * a9 + K[10, i] * a10
    ts = t + 1.0 * h
    if not eval_aug(sysfn, m, tail, seg, ts, work, K[11]):
        return False, ts
    for i in range(N):
        y_new[i] = y[i] + h * (K[0, i] * 0.054293734116568765 + K[5, i] * 4.450312892752409 + K[6, i] * 1.8915178993145003 + K[7, i] * -5.801203960010585 + K[8, i] * 0.3111643669578199 + K[9, i] * -0.1521609496625161 + K[10, i] * 0.20136540080403034 + K[11, i] * 0.04471061572777259)
    return eval_aug(sysfn, m, tail, seg, t + h, y_new, K[12]), t + h


@_jit_inline
def dop853_error(K, h, y, y_new, rtol, atol):
    """:func:`error_norm` for DOP853 with literal error coefficients.

    The scaled estimates of all components first (independent: the compiler vectorises the
    divisions), into the rows 13 and 14 of ``K`` (DOP853's extra dense-output stages, free
    until the step is accepted), then the sums in component order (the same values).
    """
    N = y.shape[0]
    for i in range(N):
        sc = atol[i] + max(abs(y[i]), abs(y_new[i])) * rtol
        K[13, i] = (K[0, i] * 0.01312004499419488 + K[5, i] * -1.2251564463762044 + K[6, i] * -0.4957589496572502 + K[7, i] * 1.6643771824549864 + K[8, i] * -0.35032884874997366 + K[9, i] * 0.3341791187130175 + K[10, i] * 0.08192320648511571 + K[11, i] * -0.022355307863886294) / sc
        K[14, i] = (K[0, i] * -0.18980075407240762 + K[5, i] * 4.450312892752409 + K[6, i] * 1.8915178993145003 + K[7, i] * -5.801203960010585 + K[8, i] * -0.4226823213237919 + K[9, i] * -0.1521609496625161 + K[10, i] * 0.20136540080403034 + K[11, i] * 0.02265179219836082) / sc
    e5 = 0.0
    e3 = 0.0
    for i in range(N):
        a5 = K[13, i]
        a3 = K[14, i]
        e5 += a5 * a5
        e3 += a3 * a3
    if e5 == 0.0 and e3 == 0.0:
        return 0.0
    denom = e5 + 0.01 * e3
    return abs(h) * e5 / math.sqrt(denom * N)


@_jit_inline
def dop853_dense(sysfn, m, tail, seg, t_old, h, y_old, y_new, K, F, work):
    """:func:`dense_prepare` for DOP853 with literal coefficients: the 3 extra stages, then the rows of the state."""
    N = y_old.shape[0]
    nx = N - 3
    for i in range(nx):
        work[i] = y_old[i] + (K[0, i] * 0.056167502283047954 + K[6, i] * 0.25350021021662483 + K[7, i] * -0.2462390374708025 + K[8, i] * -0.12419142326381637 + K[9, i] * 0.15329179827876568 + K[10, i] * 0.00820105229563469 + K[11, i] * 0.007567897660545699 + K[12, i] * -0.008298) * h
    ts = t_old + 0.1 * h
    if not eval_aug(sysfn, m, tail, seg, ts, work, K[13]):
        return False, ts
    for i in range(nx):
        work[i] = y_old[i] + (K[0, i] * 0.03183464816350214 + K[5, i] * 0.028300909672366776 + K[6, i] * 0.053541988307438566 + K[7, i] * -0.05492374857139099 + K[10, i] * -0.00010834732869724932 + K[11, i] * 0.0003825710908356584 + K[12, i] * -0.00034046500868740456 + K[13, i] * 0.1413124436746325) * h
    ts = t_old + 0.2 * h
    if not eval_aug(sysfn, m, tail, seg, ts, work, K[14]):
        return False, ts
    for i in range(nx):
        work[i] = y_old[i] + (K[0, i] * -0.42889630158379194 + K[5, i] * -4.697621415361164 + K[6, i] * 7.683421196062599 + K[7, i] * 4.06898981839711 + K[8, i] * 0.3567271874552811 + K[12, i] * -0.0013990241651590145 + K[13, i] * 2.9475147891527724 + K[14, i] * -9.15095847217987) * h
    ts = t_old + 0.7777777777777778 * h
    if not eval_aug(sysfn, m, tail, seg, ts, work, K[15]):
        return False, ts
    dop853_rows(h, y_old, y_new, K, F, 0, nx)
    return True, t_old


@_jit_inline
def dop853_rows(h, y_old, y_new, K, F, i0, i1):
    """Rows ``F[:, i0:i1]`` of DOP853's dense output (literal coefficients), once its 16 stages are in ``K``."""
    hermite_rows(h, y_old, y_new, K, 12, F, i0, i1)
    for i in range(i0, i1):
        F[3, i] = h * (-8.428938276109013 * K[0, i] + 0.5667149535193777 * K[5, i] + -3.0689499459498917 * K[6, i] + 2.38466765651207 * K[7, i] + 2.117034582445028 * K[8, i] + -0.871391583777973 * K[9, i] + 2.2404374302607883 * K[10, i] + 0.6315787787694688 * K[11, i] + -0.08899033645133331 * K[12, i] + 18.148505520854727 * K[13, i] + -9.194632392478356 * K[14, i] + -4.436036387594894 * K[15, i])
        F[4, i] = h * (10.427508642579134 * K[0, i] + 242.28349177525817 * K[5, i] + 165.20045171727028 * K[6, i] + -374.5467547226902 * K[7, i] + -22.113666853125306 * K[8, i] + 7.733432668472264 * K[9, i] + -30.674084731089398 * K[10, i] + -9.332130526430229 * K[11, i] + 15.697238121770845 * K[12, i] + -31.139403219565178 * K[13, i] + -9.35292435884448 * K[14, i] + 35.81684148639408 * K[15, i])
        F[5, i] = h * (19.985053242002433 * K[0, i] + -387.0373087493518 * K[5, i] + -189.17813819516758 * K[6, i] + 527.8081592054236 * K[7, i] + -11.57390253995963 * K[8, i] + 6.8812326946963 * K[9, i] + -1.0006050966910838 * K[10, i] + 0.7777137798053443 * K[11, i] + -2.778205752353508 * K[12, i] + -60.19669523126412 * K[13, i] + 84.32040550667716 * K[14, i] + 11.99229113618279 * K[15, i])
        F[6, i] = h * (-25.69393346270375 * K[0, i] + -154.18974869023643 * K[5, i] + -231.5293791760455 * K[6, i] + 357.6391179106141 * K[7, i] + 93.40532418362432 * K[8, i] + -37.45832313645163 * K[9, i] + 104.0996495089623 * K[10, i] + 29.8402934266605 * K[11, i] + -43.53345659001114 * K[12, i] + 96.32455395918828 * K[13, i] + -39.17726167561544 * K[14, i] + -149.72683625798564 * K[15, i])


@_jit_inline
def dop853_matches(A, C, B, E0, E1, Dn, ns):
    """Whether the kernel arrays are exactly the DOP853 tableau of the generated code (checked once per run)."""
    if ns != 12 or A.shape != (16, 16) or C.shape[0] != 16 or B.shape[0] != 12:
        return False
    if E0.shape[0] != 13 or E1.shape[0] != 13 or Dn.shape != (4, 16):
        return False
    ref_A = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.05260015195876773, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0197250569845379, 0.0591751709536137, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.02958758547680685, 0.0, 0.08876275643042054, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.2413651341592667, 0.0, -0.8845494793282861, 0.924834003261792, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.037037037037037035, 0.0, 0.0, 0.17082860872947386, 0.12546768756682242, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.037109375, 0.0, 0.0, 0.17025221101954405, 0.06021653898045596, -0.017578125, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.03709200011850479, 0.0, 0.0, 0.17038392571223998, 0.10726203044637328, -0.015319437748624402, 0.008273789163814023, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.6241109587160757, 0.0, 0.0, -3.3608926294469414, -0.868219346841726, 27.59209969944671, 20.154067550477894, -43.48988418106996, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.47766253643826434, 0.0, 0.0, -2.4881146199716677, -0.590290826836843, 21.230051448181193, 15.279233632882423, -33.28821096898486, -0.020331201708508627, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -0.9371424300859873, 0.0, 0.0, 5.186372428844064, 1.0914373489967295, -8.149787010746927, -18.52006565999696, 22.739487099350505, 2.4936055526796523, -3.0467644718982196, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.273310147516538, 0.0, 0.0, -10.53449546673725, -2.0008720582248625, -17.9589318631188, 27.94888452941996, -2.8589982771350235, -8.87285693353063, 12.360567175794303, 0.6433927460157636, 0.0, 0.0, 0.0, 0.0, 0.0, 0.054293734116568765, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003, -5.801203960010585, 0.3111643669578199, -0.1521609496625161, 0.20136540080403034, 0.04471061572777259, 0.0, 0.0, 0.0, 0.0, 0.056167502283047954, 0.0, 0.0, 0.0, 0.0, 0.0, 0.25350021021662483, -0.2462390374708025, -0.12419142326381637, 0.15329179827876568, 0.00820105229563469, 0.007567897660545699, -0.008298, 0.0, 0.0, 0.0, 0.03183464816350214, 0.0, 0.0, 0.0, 0.0, 0.028300909672366776, 0.053541988307438566, -0.05492374857139099, 0.0, 0.0, -0.00010834732869724932, 0.0003825710908356584, -0.00034046500868740456, 0.1413124436746325, 0.0, 0.0, -0.42889630158379194, 0.0, 0.0, 0.0, 0.0, -4.697621415361164, 7.683421196062599, 4.06898981839711, 0.3567271874552811, 0.0, 0.0, 0.0, -0.0013990241651590145, 2.9475147891527724, -9.15095847217987, 0.0)
    for k, v in enumerate(ref_A):
        if A[k // 16, k % 16] != v:
            return False
    ref_C = (0.0, 0.05260015195876773, 0.0789002279381516, 0.1183503419072274, 0.2816496580927726, 0.3333333333333333, 0.25, 0.3076923076923077, 0.6512820512820513, 0.6, 0.8571428571428571, 1.0, 1.0, 0.1, 0.2, 0.7777777777777778)
    for k, v in enumerate(ref_C):
        if C[k] != v:
            return False
    ref_B = (0.054293734116568765, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003, -5.801203960010585, 0.3111643669578199, -0.1521609496625161, 0.20136540080403034, 0.04471061572777259)
    for k, v in enumerate(ref_B):
        if B[k] != v:
            return False
    ref_E0 = (0.01312004499419488, 0.0, 0.0, 0.0, 0.0, -1.2251564463762044, -0.4957589496572502, 1.6643771824549864, -0.35032884874997366, 0.3341791187130175, 0.08192320648511571, -0.022355307863886294, 0.0)
    for k, v in enumerate(ref_E0):
        if E0[k] != v:
            return False
    ref_E1 = (-0.18980075407240762, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003, -5.801203960010585, -0.4226823213237919, -0.1521609496625161, 0.20136540080403034, 0.02265179219836082, 0.0)
    for k, v in enumerate(ref_E1):
        if E1[k] != v:
            return False
    ref_Dn = (-8.428938276109013, 0.0, 0.0, 0.0, 0.0, 0.5667149535193777, -3.0689499459498917, 2.38466765651207, 2.117034582445028, -0.871391583777973, 2.2404374302607883, 0.6315787787694688, -0.08899033645133331, 18.148505520854727, -9.194632392478356, -4.436036387594894, 10.427508642579134, 0.0, 0.0, 0.0, 0.0, 242.28349177525817, 165.20045171727028, -374.5467547226902, -22.113666853125306, 7.733432668472264, -30.674084731089398, -9.332130526430229, 15.697238121770845, -31.139403219565178, -9.35292435884448, 35.81684148639408, 19.985053242002433, 0.0, 0.0, 0.0, 0.0, -387.0373087493518, -189.17813819516758, 527.8081592054236, -11.57390253995963, 6.8812326946963, -1.0006050966910838, 0.7777137798053443, -2.778205752353508, -60.19669523126412, 84.32040550667716, 11.99229113618279, -25.69393346270375, 0.0, 0.0, 0.0, 0.0, -154.18974869023643, -231.5293791760455, 357.6391179106141, 93.40532418362432, -37.45832313645163, 104.0996495089623, 29.8402934266605, -43.53345659001114, 96.32455395918828, -39.17726167561544, -149.72683625798564)
    for k, v in enumerate(ref_Dn):
        if Dn[k // 16, k % 16] != v:
            return False
    return True
# ---- end of generated code ----
