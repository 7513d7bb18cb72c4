"""The compiled engine's building blocks: the system-function signature, intrinsics, jit decorators, the supervisor rules.

* :data:`SYSFN_SIG`: the user side is one compiled function of a fixed signature, which the kernels call
  at an address (:func:`sys_call`)::

      sysfn(op, m, t, z, out, tab) -> float

  ``op = 0`` writes ``dx`` of mode ``m`` into ``out[:n]`` and ``|y|²``, ``|u|²`` into
  ``out[n]``, ``out[n + 1]``; ``op = 1`` returns ``|y(z[:n])|``; ``op = 2`` returns ``|u|`` of
  mode ``m``; ``op = 3`` returns the dwell time ``T_m(t)`` (``t`` carries ``s``); ``op = 4``
  writes the output into ``out`` and returns its norm; ``op = 5`` / ``6``: ``|y|`` / the largest ``|u|`` at
  several states; ``op = 8``: the norm of the output-sized vector at ``z``.  Only in the ``sysfn`` of a run
  that holds the control (docs/sampled.md): op 0 with ``m < 0`` drives the plant with a held control,
  ``-m`` the address (:func:`addr_of`) of ``[mode, u...]`` (a negative ``m`` is no mode index, so the
  evaluators pass it through unchanged), and ``op = 9`` writes the control of mode ``m`` at
  ``(t, z[:n])`` into ``out`` and returns its norm (a negative length code when its length changed).
  Because the kernels only see this
  signature they compile once and are cached on disk (``cache=True``); for a new system only the
  user's own functions compile (:mod:`.sysfn`: the ``sysfn`` of its shape comes from the disk cache).
* :func:`cached_jit` and :data:`ENGINE_STAMP`: every cached engine function is stamped with a
  hash of all the engine's compiled sources.
* the intrinsics :func:`sys_call`, :func:`atomic_next`, :func:`ptr`, :func:`ptr_at`;
  :func:`eval_aug` (the augmented right-hand side) and :func:`hermite_rows`;
* the supervisor rules of :mod:`supervisory.engine.logic`, compiled (one rule set, written once,
  run by both engines) and the dense-output consistency check of
  :mod:`supervisory.engine.dense_check`.

Importing this module imports numba.
"""

from __future__ import annotations

import math
import types as pytypes

import numba as nb
import numpy as np
from numba import types
from llvmlite import ir as llvm_ir
from numba.core import cgutils
from numba.extending import intrinsic

from .. import dense_check, logic
from .blas_probe import import_numba_arrays
from .cache_guard import install as _guard_numba_cache

_guard_numba_cache()  # (a damaged disk-cache entry reads as a miss: engine/numba/cache_guard.py)
BLAS_SHORTCUT = import_numba_arrays()
"""Whether numba's BLAS probe was answered without importing scipy.linalg (engine/numba/blas_probe.py)."""

SYSFN_SIG = types.float64(types.int64, types.int64, types.float64, types.CPointer(types.float64),
                          types.CPointer(types.float64), types.CPointer(types.int64))
"""Signature of the user-side system function ``sysfn(op, m, t, z, out, tab) -> float``.

``tab``: the system's table of addresses (:func:`sys_call`): ``tab[0]`` is ``sysfn``'s own jit entry,
``tab[1:]`` the jit entries of the user's compiled functions that it calls (:func:`slot_call`)."""
KIND_DOP853 = 1  # == tableaux.DENSE_DOP853: two-part error estimate, Hairer's dense output
KIND_POLY = 0  # == tableaux.DENSE_POLY: one error estimate, polynomial dense output (DOPRI5)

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


DWELL_RAISED = -(1.0 + 4.0 * RAISED)
"""The guarded system function's dwell time (op 3) when ``supervisor.dwell`` raised: out of range (< 0), so the
loop ends the run as for a bad dwell time, and the driver reports the exception."""


def decode_length_code(code: float) -> tuple[int, int]:
    """``(fn, got)`` of a :func:`length_code`."""
    v = int(round(-code)) - 1
    return v % 4, v // 4

def _stamp_sources() -> tuple[str, ...]:
    """The files whose code the cached kernels contain: every module of this package, and the engine's shared rules."""
    import os

    here = os.path.dirname(os.path.abspath(__file__))
    engine = os.path.dirname(here)
    own = sorted(os.path.join(here, f) for f in os.listdir(here) if f.endswith(".py"))
    shared = [os.path.join(engine, f) for f in ("tableaux.py", "logic.py", "dense_check.py")]
    return tuple(own) + tuple(shared) + (os.path.join(os.path.dirname(engine), "core", "supervisors.py"),)


STAMP_SOURCES = _stamp_sources()


def _engine_stamp(paths=STAMP_SOURCES) -> bytes:
    import hashlib

    h = hashlib.sha256()
    for path in paths:
        with open(path, "rb") as fh:
            h.update(fh.read())
    return h.digest()


ENGINE_STAMP = _engine_stamp()
"""Hash of all the engine's compiled sources.

numba's disk cache checks only the source file of the cached function itself, so
an edit of ``kernel.py`` would leave the cached ``simulate_core`` of ``loop.py``
(with the old step kernel inlined) in use.  Every cached engine function is
therefore stamped with this hash of every module of this package and of
``tableaux.py``, ``logic.py``, ``dense_check.py`` and ``core/supervisors.py`` (:func:`stamped`)."""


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
        disp = stamped(nb.njit(**kw)(fn))
        disp._supervisory_jit_options = kw
        return disp
    return deco


def function_copy(fn, globals_: dict, suffix: str = ""):
    """A copy of the Python function ``fn`` that reads its globals from ``globals_`` (qualified name + ``suffix``)."""
    copy = pytypes.FunctionType(fn.__code__, globals_, fn.__name__, fn.__defaults__, fn.__closure__)
    copy.__qualname__ = fn.__qualname__ + suffix
    copy.__module__ = fn.__module__
    copy.__doc__ = fn.__doc__
    copy.__kwdefaults__ = fn.__kwdefaults__
    return copy


def specialised(disp, suffix: str, **globals_):
    """A copy of the engine function ``disp`` (of :func:`cached_jit`) that sees other values of some globals.

    The copy is compiled on its own, with the same options, under the qualified name of the original
    plus ``suffix`` (so that numba's disk cache keeps it apart from other copies).  A global the copy
    reads as a constant (``GEN``) prunes the branches it decides before typing: only the code of
    the copy's own path is compiled (docs/engines.md, "Compile time").
    """
    fn = disp.py_func
    copy = function_copy(fn, {**fn.__globals__, **globals_}, suffix)
    kw = disp._supervisory_jit_options
    out = stamped(nb.njit(**kw)(copy))
    out._supervisory_jit_options = kw
    return out


_jit = cached_jit()
_jit_inline = cached_jit(forceinline=True)
"""The per-step helpers: compiled once each, then inlined by LLVM (``alwaysinline``) into their callers
(the four largest, ``_track``, ``_lazy_calibrate``, ``_supervise`` and ``dense_prepare``, are plain
calls instead: docs/engines.md, "Compile time").

Not numba's ``inline="always"``, which copies the callee's IR into every call site before
typing: the kernel's IR then grew so large that numba's own passes (SSA reconstruction,
inlining, rewrites) took ~100 s of a ~120 s cold compile; inlined by LLVM the cold compile
is ~40 s and the results are the same to the last bit (tools/digests.py, docs/engines.md,
"Compile time")."""


_SYS_ARGS = SYSFN_SIG.args[:5]  # what a kernel passes: op, m, t, z, out (sys_call adds the table)


@intrinsic
def sys_call(typingctx, sys_addr, op, m, t, z, out):
    """``sysfn(op, m, t, z, out, tab)`` for the system whose table of addresses is at ``sys_addr``.

    The kernels receive the user side as an integer: the address of the system's table ``tab``
    (:mod:`.sysfn`), whose first entry is the jit entry of its compiled ``sysfn``.  No per-call
    unboxing of a first-class function (~20 µs each), and the kernels' signatures hold only plain
    types, so they compile once and are cached.  A call is one load and one call through numba's
    calling convention, as for a dispatcher (an error status of ``sysfn`` propagates to the
    caller); ``sysfn`` gets the table, to call the user's functions at their addresses
    (:func:`slot_call`).  Unlike a call of a first-class function value there is no fallback path
    that looks the address up through the interpreter; that path, emitted at every call site, was
    most of the kernel's machine code.  The caller keeps the table and what it points to alive.
    """
    if not isinstance(sys_addr, types.Integer):
        return None
    sig = types.float64(sys_addr, *_SYS_ARGS)

    def codegen(context, builder, sig, args):
        i64 = context.get_value_type(types.int64)
        tab = builder.inttoptr(args[0], i64.as_pointer())
        fnty = context.call_conv.get_function_type(types.float64, SYSFN_SIG.args).as_pointer()
        fptr = builder.inttoptr(builder.load(tab), fnty)
        vals = [context.cast(builder, v, fr, to) for v, fr, to in zip(args[1:], sig.args[1:], _SYS_ARGS)]
        status, res = context.call_conv.call_function(builder, fptr, types.float64, SYSFN_SIG.args, vals + [tab])
        with cgutils.if_unlikely(builder, status.is_error):
            context.call_conv.return_status_propagate(builder, status)
        return res

    return sig, codegen


def slot_call(slot: int, restype, formal: tuple):
    """An intrinsic ``CALL(tab, *args)``: the compiled function at the address ``tab[slot]``, of the
    signature ``restype(*formal)``, called with ``args`` (each converted to its formal type).

    How the generated ``sysfn`` (:mod:`.sysfn`) calls the user's functions: through the system's
    table, so that its machine code holds no user function and one ``sysfn`` compiled for a shape of
    system (its modes, the types its functions take and return) serves every system of that shape,
    from the disk cache.  The call is numba's calling convention, as a direct call of the function's
    dispatcher: the same arguments and result (a new reference for an array), and an exception of
    the function propagates as from a direct call (into a ``try`` of the guarded ``sysfn``).
    Trailing ``Omitted`` formals (parameters left at their defaults) take no argument.  ``tab`` is an
    ``int64`` pointer or the integer address of the table (the kernels' callees, :mod:`.outline`).
    """
    given = tuple(f for f in formal if not isinstance(f, types.Omitted))

    @intrinsic
    def call(typingctx, tab, *args):
        is_ptr = isinstance(tab, types.CPointer) and tab.dtype == types.int64
        if not (is_ptr or isinstance(tab, types.Integer)) or len(args) != len(given):
            return None
        if any(typingctx.can_convert(a, f) is None for a, f in zip(args, given)):
            return None
        sig = restype(tab, types.StarArgTuple.from_types(tuple(args)))

        def codegen(context, builder, sig, llargs):
            actual = sig.args[1].types
            vals = [context.cast(builder, builder.extract_value(llargs[1], i), a, f)
                    for i, (a, f) in enumerate(zip(actual, given))]
            vals += [context.get_dummy_value() for f in formal[len(given):]]
            i64 = context.get_value_type(types.int64)
            base = llargs[0] if is_ptr else builder.inttoptr(llargs[0], i64.as_pointer())
            addr = builder.load(builder.gep(base, [llvm_ir.Constant(i64, slot)]))
            fptr = builder.inttoptr(addr, context.call_conv.get_function_type(restype, formal).as_pointer())
            status, res = context.call_conv.call_function(builder, fptr, restype, formal, vals)
            with cgutils.if_unlikely(builder, status.is_error):
                context.call_conv.return_status_propagate(builder, status)
            return context.get_dummy_value() if restype == types.none else res

        return sig, codegen

    return call


@intrinsic
def call_at(typingctx, addr, *args):
    """``f(*args)`` for the compiled engine function ``f`` (returning nothing) at the jit entry address ``addr``.

    The batch kernel calls ``simulate_core`` so (:func:`.loop.batch_core`): a call through numba's
    calling convention, as a direct call, but ``simulate_core``'s code is not linked into the batch
    kernel and optimised by LLVM a second time there (~5 s of the batch kernel's first compile).  The
    caller passes the address of the overload compiled for exactly these argument types and keeps it alive.
    """
    if not isinstance(addr, types.Integer):
        return None
    argtys = tuple(args)
    sig = types.none(addr, types.StarArgTuple.from_types(argtys))

    def codegen(context, builder, sig, llargs):
        vals = [builder.extract_value(llargs[1], i) for i in range(len(argtys))]
        fnty = context.call_conv.get_function_type(types.none, argtys).as_pointer()
        fptr = builder.inttoptr(llargs[0], fnty)
        status, _ = context.call_conv.call_function(builder, fptr, types.none, argtys, vals)
        with cgutils.if_unlikely(builder, status.is_error):
            context.call_conv.return_status_propagate(builder, status)
        return context.get_dummy_value()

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


POLL_RHS = 2048
"""Right-hand-side evaluations between two looks for pending signals (:func:`signal_raised`): about 30 µs of a
small system, a few seconds of one whose evaluation takes a millisecond (docs/engines.md, "Interrupting a run")."""


@intrinsic
def signal_raised(typingctx):
    """Run the interpreter's pending signal handlers (``PyErr_CheckSignals``, the GIL taken for the call); 1 if one raised.

    A compiled run holds no Python frame, so Ctrl-C waited for its end.  The handlers run only in the
    main thread (in any other thread the call returns 0 at once).  A handler's exception (``KeyboardInterrupt``
    for Ctrl-C) stays set: the kernel ends the run, writes its outputs and returns with it
    (:func:`raise_pending`), so that numba's wrapper raises it in the caller.
    """
    sig = types.int64()

    def codegen(context, builder, sig, args):
        pyapi = context.get_python_api(builder)
        gil = pyapi.gil_ensure()
        fn = cgutils.get_or_insert_function(builder.module, llvm_ir.FunctionType(llvm_ir.IntType(32), []),
                                            "PyErr_CheckSignals")
        r = builder.call(fn, [])
        pyapi.gil_release(gil)
        return builder.zext(builder.icmp_signed("!=", r, llvm_ir.Constant(r.type, 0)), llvm_ir.IntType(64))

    return sig, codegen


@intrinsic
def raise_pending(typingctx, flag):
    """Return from the calling engine function with the Python exception set by :func:`signal_raised` if ``flag``.

    numba's status "a Python exception is set" (its ``RETCODE_EXC``): every engine function calling this one
    passes it on (:func:`sys_call`, :func:`call_at`), and numba's wrapper raises the exception.
    """
    if not isinstance(flag, (types.Integer, types.Boolean)):
        return None
    sig = types.none(flag)

    def codegen(context, builder, sig, args):
        with cgutils.if_unlikely(builder, builder.icmp_signed("!=", args[0], llvm_ir.Constant(args[0].type, 0))):
            context.call_conv.return_exc(builder)
        return context.get_dummy_value()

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


@intrinsic
def addr_of(typingctx, arr):
    """The data address of ``arr`` as an ``int64`` (a held control's ``[mode, u...]`` passed as ``sysfn``'s ``m``)."""
    if not isinstance(arr, types.Array):
        return None
    sig = types.int64(arr)

    def codegen(context, builder, sig, args):
        data = context.make_array(sig.args[0])(context, builder, args[0]).data
        return builder.ptrtoint(data, context.get_value_type(types.int64))

    return sig, codegen


@intrinsic
def at_addr(typingctx, addr):
    """The ``float64`` pointer at the address ``addr`` (:func:`addr_of`; used by the generated ``sysfn``)."""
    if not isinstance(addr, types.Integer):
        return None
    sig = types.CPointer(types.float64)(addr)

    def codegen(context, builder, sig, args):
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))

    return sig, codegen


@intrinsic
def view(typingctx, p, n):
    """The 1-D C array of the ``n`` floats at the pointer ``p`` (no owner: as numba's ``carray``).

    An intrinsic is lowered in place, whereas ``carray``'s implementation is compiled anew in every
    process that compiles a ``sysfn`` (~0.02 s of a new system's first run).
    """
    if not (isinstance(p, types.CPointer) and p.dtype == types.float64 and isinstance(n, types.Integer)):
        return None
    arrty = types.Array(types.float64, 1, "C")
    sig = arrty(p, n)

    def codegen(context, builder, sig, args):
        from numba.np.arrayobj import populate_array

        ary = context.make_array(arrty)(context, builder)
        intp = context.get_value_type(types.intp)
        count = builder.sext(args[1], intp) if args[1].type.width < intp.width else args[1]
        itemsize = context.get_constant(types.intp, 8)
        populate_array(ary, data=args[0], shape=[count], strides=[itemsize], itemsize=itemsize, meminfo=None)
        return ary._getvalue()

    return sig, codegen


@intrinsic
def to_int(typingctx, v):
    """``int(v)`` of a float as an ``int64`` (truncation, as ``int``; lowered in place, see :func:`view`)."""
    if not isinstance(v, types.Float):
        return None
    sig = types.int64(v)

    def codegen(context, builder, sig, args):
        return builder.fptosi(args[0], context.get_value_type(types.int64))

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
    ``seg[SEG_CODE]`` and the evaluation fails.  ``m < 0``: a held control (docs/sampled.md, the
    ``sysfn`` op 0 of a run that holds it).
    """
    n = z.shape[0] - 3
    tt = t
    if tail & FLAG_CLAMP:  # only on a segment bounded by a declared breakpoint
        if tt < seg[SEG_TLO]:
            tt = seg[SEG_TLO]
        if tt > seg[SEG_THI]:
            tt = seg[SEG_THI]
    r = sys_call(sysfn, 0, m, tt, ptr(z), ptr(out))
    out[n + 2] = out[n] if tail & FLAG_TAIL else 0.0
    for i in range(z.shape[0]):
        if not math.isfinite(out[i]):
            seg[SEG_CODE] = r  # a result of the wrong length (the system function wrote NaN) or 0
            return False
    return True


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

rt_int = np.int64
"""``rt_int(200)`` in compiled code: the constant as a run-time ``int64``, not a literal type.

numba compiles a separate overload of a called function for every literal value of an argument
(``_brent(..., 100)`` and ``_brent(..., 200)`` were two compiles); passed through ``rt_int``
the callee compiles once (docs/engines.md, "Compile time")."""
rt_bool = np.bool_
"""The same for a ``True`` / ``False`` argument."""


# The supervisor rules: the very functions of logic.py, compiled.  They call each other by
# global name, so each is compiled as a copy whose globals see the compiled versions.
_LOGIC_GLOBALS = dict(vars(logic))


def _logic_jit(name, inline=False):
    """The compiled copy of ``logic.<name>``; ``inline``: inlined into its callers (the small per-step rules).

    (``norm2``, the user system's ``|y|``, is compiled apart with the system's floating-point flags,
    not the engine's ``contract``: an FMA there would move ``s`` by an ulp; ``sysfn.NORM_CALL``.)
    """
    copy = function_copy(getattr(logic, name), _LOGIC_GLOBALS)
    disp = (_jit_inline if inline else _jit)(copy)
    _LOGIC_GLOBALS[name] = disp
    return disp


interval_of = _logic_jit("interval_of")
band_of = _logic_jit("band_of")
hysteresis_guards = _logic_jit("hysteresis_guards")
dwell_guards = _logic_jit("dwell_guards")
first_crossing = _logic_jit("first_crossing", inline=True)
next_sample_level = _logic_jit("next_sample_level")
peak_candidate = _logic_jit("peak_candidate")
peak_candidates = _logic_jit("peak_candidates", inline=True)
peak_window = _logic_jit("peak_window", inline=True)
sampled_hysteresis = _logic_jit("sampled_hysteresis")
sampled_dwell = _logic_jit("sampled_dwell")
dense_consistent = _jit(dense_check.dense_consistent)  # a call, not inlined: the kernel stays smaller

KIND_FIXED = logic.KIND_FIXED
KIND_HYSTERESIS = logic.KIND_HYSTERESIS
KIND_DWELL = logic.KIND_DWELL

EPS = float(np.finfo(float).eps)
