"""The user's functions as one compiled system function ``sysfn`` of the fixed signature :data:`.primitives.SYSFN_SIG`.

The user's functions are compiled one by one; the source of a small dispatcher is generated per
shape of system (which modes, controls, output and disturbance it has, and the types their
functions take and return) and calls them through the system's table of addresses
(:func:`.primitives.slot_call`).  So ``sysfn`` holds no user code: one compiled ``sysfn`` serves
every system of its shape, cached on disk, and a new system compiles only its own functions
(docs/engines.md, "Compile time").
"""

from __future__ import annotations

import linecache
import math
import os
import re
import sys
import threading
import time
import types as pytypes
from typing import Any

import numba as nb
import numpy as np
from numba import types

from ..._paths import generated_dir
from ...core.system import CALLS_USER
from ...errors import ConfigError
from .. import frozen
from ..notice import compiling
from ..problem import Problem
from .rewrite import allocation_notice, tuple_returns
from .primitives import (
    ENGINE_STAMP, KIND_DWELL, SYSFN_SIG, at_addr, function_copy, slot_call, stamped, to_int, view,
)
from .sysfn_source import _gen_source

COMPILE_STATS: dict[str, float] = {}
"""Wall-clock seconds spent compiling (``"kernel"``: loading/compiling the cached kernel; ``"system"``: user functions)."""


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
    defaults = (fn.__defaults__ or (), tuple(sorted((fn.__kwdefaults__ or {}).items())))
    if not all(_plain_value(v) for v in defaults[0]) or not all(_plain_value(v) for _k, v in defaults[1]):
        return None
    h.update(repr((path, fn.__qualname__, code.co_firstlineno, code.co_code, code.co_consts, code.co_names,
                   code.co_varnames)).encode())
    h.update(pickle.dumps((cells, defaults), protocol=4))
    return h.hexdigest()


def _jitted(fn, py=None):
    """A fresh numba dispatcher of ``fn`` (of its ``py_func`` for a dispatcher the user compiled).

    Fresh, so that it freezes the current values of the globals and closure cells (a user's own
    dispatcher may hold a copy compiled with older ones); cached on disk only when that is safe
    (numba's index key covers the code and closure values, the source file stamp the rest, see
    :func:`_cache_identity`).  ``py``: compile this Python function instead, with ``fn``'s options
    (the tuple-returning rewrite of :mod:`.rewrite`).
    """
    from numba.core.registry import CPUDispatcher

    opts = {}
    if isinstance(fn, CPUDispatcher):
        py = fn.py_func if py is None else py
        opts = {k: v for k, v in fn.targetoptions.items() if k in ("fastmath", "error_model", "boundscheck", "nogil")}
    else:
        py = fn if py is None else py
    ident = _cache_identity(py)
    if ident is not None:
        py = _uniquely_named(py, ident)
    # called only from the compiled sysfn (Python probes the user's own function): no CPython or cfunc
    # wrapper, whose boxing of the result tuple was about half of a small function's compile time
    return nb.njit(cache=ident is not None, no_cpython_wrapper=True, no_cfunc_wrapper=True, **opts)(py)


def _uniquely_named(fn, ident: str):
    """A copy of ``fn`` whose qualified name carries its cache identity.

    numba names a disk-cache entry after the function's module, qualified name and line, and
    keys it by the bytecode and the closure values only -- not by the constants or the default
    arguments.  Two functions on one line that differ only there (``lambda t, x, d: (1.0,)`` and
    ``lambda t, x, d: (-1.0,)``, or ``lambda ..., a=a: ...`` made in a loop) would share one entry
    and the second would load the first's machine code.  With the identity in the name (which
    hashes constants, defaults and closure values, :func:`_cache_identity`) each has its own.
    """
    return function_copy(fn, fn.__globals__, f".id{ident[:20]}")


def _python_function(fn):
    from numba.core.registry import CPUDispatcher

    return fn.py_func if isinstance(fn, CPUDispatcher) else fn


def _with_defaults(fn, argtypes, field):
    """``argtypes`` completed with numba's ``Omitted`` type for each further parameter that has a default.

    The engine calls a right-hand side as ``rhs(t, x, d)``; one written ``rhs(t, x, d, k=2.0)`` then runs
    with its default, as in Python (the call in ``sysfn`` resolves to this very compiled version).
    Keyword-only parameters numba cannot compile: a ``ConfigError`` naming ``field`` says so.
    """
    import inspect

    try:
        params = list(inspect.signature(_python_function(fn)).parameters.values())
    except (TypeError, ValueError):
        return tuple(argtypes)
    if any(p.kind is p.KEYWORD_ONLY for p in params):
        raise ConfigError(field, "has keyword-only parameters, which the numba engine cannot compile; make them "
                                 "ordinary parameters with defaults (`def f(t, x, d, k=2.0)`), bind them in a "
                                 "closure, or use engine='scipy'")
    extra = []
    for p in params[len(argtypes):]:
        if p.kind is not p.POSITIONAL_OR_KEYWORD or p.default is p.empty:
            break
        extra.append(types.Omitted(p.default))
    return tuple(argtypes) + tuple(extra)


def _as_tuples(fn, argtypes):
    """The dispatcher and return type of ``fn`` rewritten to return tuples (:mod:`.rewrite`), or ``None``."""
    alt = tuple_returns(_python_function(fn))
    if alt is None:
        return None
    try:
        disp = _jitted(fn, alt)
        disp.compile(argtypes)
        rt = disp.overloads[tuple(argtypes)].signature.return_type
    except Exception:  # not compilable as a tuple (e.g. an entry is an array): the function as written
        return None
    vk = _vector_kind(rt)
    return (disp, rt) if vk is not None and vk[0] == "tuple" else None


def _brief(exc) -> str:
    """The informative first line of a numba error (not its "Failed in nopython mode pipeline" heading)."""
    lines = [ln.strip() for ln in str(exc).strip().splitlines() if ln.strip()]
    lines = [ln for ln in lines if not ln.startswith("Failed in ")] or lines
    return (lines[0] if lines else type(exc).__name__)[:200]


def _blame_user_callee(fn, exc):
    """A ``ConfigError`` naming the user's function (or value) a generated function calls that numba cannot
    compile (or type), or ``None``.

    A linear family on a ``control.NonlinearIOSystem`` generates its modes around the plant's
    ``updfcn``/``outfcn`` and ``params`` (:data:`supervisory.core.system.CALLS_USER`): an error in them
    is theirs, not the generated ``rhs``'s that the user never wrote.
    """
    calls = getattr(_python_function(fn), CALLS_USER, None)
    if not calls:
        return None
    text = str(exc)
    hint = "- use engine='scipy', which calls it as Python"
    for glob, (field, value) in calls.items():
        if f"global name '{glob}'" in text:
            return ConfigError(field, f"numba cannot type this value ({type(value).__name__}: {_brief(exc)}); the "
                                      f"numba engine passes only numbers and arrays to the plant's functions "
                                      f"(write the parameters into updfcn, e.g. as a closure) {hint}")
    par = next((v for f, v in calls.values() if f.endswith(".params")), None)
    for glob, (field, value) in calls.items():
        if not callable(value):
            continue
        try:  # the user's function alone, for the arguments the generated code passes it
            nb.njit(value).compile((_F8, _A1C, _A1C, nb.typeof(par)))
        except Exception as own:
            return ConfigError(field, f"numba cannot compile this function ({type(own).__name__}: {_brief(own)}) "
                                      f"{hint}")
    return None


def _vector_kind(rt):
    """``("array", None)``, ``("tuple", count)`` or ``None`` for a numba return type."""
    if isinstance(rt, types.Array) and rt.ndim == 1 and isinstance(rt.dtype, (types.Float, types.Integer)):
        return ("array", None)
    if isinstance(rt, types.BaseTuple) and all(isinstance(e, (types.Float, types.Integer)) for e in rt.types):
        return ("tuple", len(rt.types))
    return None


def _compile_user(fn, argtypes, field, want_array=True, rewrite=True):
    """Compile one user function for ``argtypes``; ``ConfigError`` naming ``field`` if numba cannot.

    Returns ``(dispatcher, return_type)``.  Vector results may be 1-D arrays or
    tuples of numbers; tuples need no heap allocation, so they are the fast choice: a function
    whose every ``return`` is one ``np.array([...])`` literal is compiled as returning a tuple
    (:func:`.rewrite.tuple_returns`, the same numbers), and one that still returns an array gets an
    :class:`.rewrite.AllocationWarning` (once).  ``rewrite=False``: the function as written, no
    notice (the disturbance when a right-hand side needs its result as an array, :func:`_build`).
    """
    argtypes = _with_defaults(fn, argtypes, field)
    if want_array and rewrite:
        fast = _as_tuples(fn, argtypes)
        if fast is not None:
            return fast
    try:
        disp = _jitted(fn)
        disp.compile(argtypes)
        cres = disp.overloads[tuple(argtypes)]
        rt = cres.signature.return_type
    except ConfigError:
        raise
    except Exception as exc:  # numba's typing/lowering errors
        brief = _brief(exc)
        blamed = _blame_user_callee(fn, exc)
        if blamed is not None:
            raise blamed from None
        raise ConfigError(
            field,
            f"numba cannot compile this function ({type(exc).__name__}: {brief}); the numba engine "
            f"needs numba-compilable functions (numpy code, no Python objects) - use engine='scipy' for arbitrary "
            f"Python callables",
        ) from None
    if want_array:
        vk = _vector_kind(rt)
        if vk is None:
            raise ConfigError(field, f"must return a 1-D float array or a tuple of numbers for the numba engine, "
                                     f"returns {rt}; use engine='scipy' otherwise")
        if vk[0] == "array" and rewrite:
            allocation_notice(field, _python_function(fn))
    elif not isinstance(rt, (types.Float, types.Integer)):
        raise ConfigError(field, f"must return a number for the numba engine, returns {rt}")
    return disp, rt


def _norm_call():
    """``logic.norm2`` as a function of its own that ``sysfn`` calls (compiled per argument type, cached on disk).

    With numba's default flags, as ``sysfn``'s own code (no fast-math: no contraction into FMAs), so
    that ``|y|`` has the bits it had when ``norm2`` was IR-inlined into every ``sysfn`` (before this change);
    a call instead of an inlined copy per call site spares each new system ~0.4 s of numba's inlining.
    """
    from .. import logic

    return stamped(nb.njit(cache=True, nogil=True)(function_copy(logic.norm2, vars(logic), "__sysfn")))


NORM_CALL = _norm_call()


_NO_DISTURBANCE = np.zeros(0)


@nb.njit(cache=True)
def _no_disturbance(t):
    # a constant (read-only) empty array: no allocation per evaluation
    return _NO_DISTURBANCE


def _direct_file(src, fns, kinds, stamp):
    """A real source file for the direct ``sysfn`` (the user's functions linked in), or ``None``.

    Named by a hash of the generated source, the engine and the complete identity of every user
    function (:func:`_cache_identity`): different user functions can never share a cached direct
    ``sysfn``.  ``None`` if a user function cannot be cached safely (then compiled in memory).
    """
    import hashlib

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
    return _written(src, f"sysfn_{h.hexdigest()[:32]}.py")


def _written(src, name):
    """The path of the file ``name`` holding ``src`` in the generated-code directory (written if absent), or ``None``."""
    folder = generated_dir("supervisory_sysfn")
    if folder is None:  # no directory of this user's: compiled in memory (supervisory._paths)
        return None
    path = os.path.join(folder, name)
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


def _sysfn_file(src, slots, stamp):
    """A real source file for the ``sysfn`` of a shape so that numba can cache it, or ``None``.

    Named by a hash of the generated source, the engine and the signature of every function it calls
    through the table (``slots``: what its machine code depends on besides its source; it holds no
    user code).  ``None`` when there is no directory of this user's (:mod:`supervisory._paths`).
    """
    return _written(src, f"shape_{_shape_key(src, slots, stamp)}.py")


def _shape_key(src, slots, stamp) -> str:
    """The hash of what a compiled ``sysfn`` is: its source, the engine, the signatures it calls."""
    import hashlib

    h = hashlib.sha256(src.encode())
    h.update(stamp)
    h.update(repr([(name, str(sig)) for name, sig in slots]).encode())
    return h.hexdigest()[:32]


class CompiledSystem:
    """A system's compiled functions: its ``sysfn``, the user's dispatchers and the table of their addresses.

    ``table``: the ``int64`` addresses ``[sysfn, slot 1, slot 2, ...]`` (:func:`.primitives.sys_call`);
    the kernels get its address (:func:`_table_address`).  ``table[0]`` is first the ``sysfn`` of the
    system's shape (calls through the table, from the disk cache: a new system's first result comes
    without compiling it), and, once the system runs again (:func:`compile_system`), its ``direct``
    ``sysfn`` (the user's functions linked in and inlined: faster runs, compiled once per system and
    cached on disk).  Both give the same results to the last bit (tests/test_sysfn_table.py).
    The object keeps everything the table points to alive.
    """

    __slots__ = ("sysfn", "direct", "callees", "table", "addr", "requests", "_uncompiled")

    def __init__(self, callees, n_slots: int, direct=None):
        self.sysfn, self.direct, self.callees = None, None, callees
        self.table = np.zeros(1 + n_slots, dtype=np.int64)
        self.addr = int(self.table.ctypes.data)
        self.requests = 0
        self._uncompiled = direct  # the direct sysfn's dispatcher, not compiled yet (None: no direct variant)

    def use(self, sysfn) -> None:
        """Run the compiled ``sysfn`` from now on (``table[0]``, in place: a run in flight reads either)."""
        self.sysfn = sysfn
        self.table[0] = _jit_entry(sysfn)

    def use_direct(self) -> None:
        """Compile the direct ``sysfn`` (or load it from the disk cache) and run it from now on.

        Only an optimisation: if numba cannot compile it (where the shape's ``sysfn`` compiled), the
        system goes on with the shape's, which gives the same numbers."""
        if self.direct is not None or self._uncompiled is None:
            return
        t0 = time.perf_counter()
        try:
            with compiling("the system's functions for numba (linked)", "once per system"):
                direct = _compiled(self._uncompiled)
        except ConfigError:
            self._uncompiled = None
            return
        COMPILE_STATS["system_direct"] = time.perf_counter() - t0
        self.direct = direct
        self.use(direct)


_KIND_FIELDS = {"OUT": "system.output", "DIST": "system.disturbance", "RHS_": "system.modes[..].rhs",
                "CTRL": "system.modes[..].control", "PLAN": "system.modes[..].plant"}


def compile_system(P: Problem, guarded: bool = False, hot: bool = False) -> CompiledSystem:
    """The compiled functions of ``P``'s system (cached per set of user functions).

    The first request of a system uses the ``sysfn`` of its shape (:class:`CompiledSystem`: only the
    user's own functions compile); a second request, a ``hot`` one (a batch), or a system whose direct
    ``sysfn`` is in the disk cache already runs the direct ``sysfn``.  ``guarded``: the variant that
    catches exceptions of the user's functions (:func:`_gen_source`; always through the table); a run
    whose user function raised is run again with it (:func:`run`, ``simulate_batch``), so that it ends
    with the status ``user_error`` and its partial result.
    """
    obj = _system_of(P, guarded)
    obj.requests += 1
    if not guarded and (hot or obj.requests >= 2):
        with _SYS_LOCK:
            obj.use_direct()
    return obj


def _system_of(P: Problem, guarded: bool) -> CompiledSystem:
    """The :class:`CompiledSystem` of ``P``'s system: from ``P``'s memo, this process's cache, or built."""
    # (a request made from a validated template has its functions: its memo holds what was compiled for them)
    memo = P.memo.get(("system", guarded))
    if memo is not None and memo[1].unchanged():
        return memo[0]
    system = P.system
    spec = P.spec
    names = spec.mode_names
    used = sorted(set(int(i) for i in spec.mode_index))
    dist = system.disturbance if system.disturbance is not None else _no_disturbance
    dwell_fn = spec.dwell_fn if spec.kind == KIND_DWELL else None
    # a held control (docs/sampled.md) drives the plant of each mode with a control, whose rhs is then not
    # compiled at all (closed_loop's rhs calls two Python functions); the plants are compiled only then
    hold = P.sampling is not None and P.sampling.hold_control
    fns = [system.output, dist, dwell_fn]
    for i in used:
        md = system.modes[names[i]]
        fns += [None if (hold and md.control is not None) else md.rhs, md.control]
    if hold:
        fns += [system.modes[names[i]].plant for i in used if system.modes[names[i]].control is not None]
    key = (P.system.n_state, tuple(used), tuple(id(f) for f in fns), P.n_output, P.n_disturbance,
           tuple(P.control_lengths), bool(guarded), hold)
    with _SYS_LOCK:
        hit = _SYS_CACHE.get(key)
        # reused only while the values numba froze into it (globals, closure cells, defaults) are unchanged
        if hit is not None and all(a is b for a, b in zip(hit[1], fns)) and hit[2].unchanged():
            P.memo[("system", guarded)] = (hit[0], hit[2])
            return hit[0]
        frozen_now = frozen.snapshot(fns)
        t_start = time.perf_counter()
        with compiling("the system's functions for numba", "once per system"):
            obj = _build(P, system, names, used, dist, dwell_fn, fns, guarded, hold)
        COMPILE_STATS["system"] = time.perf_counter() - t_start
        _SYS_CACHE[key] = (obj, fns, frozen_now)
        P.memo[("system", guarded)] = (obj, frozen_now)
        return obj


def _compile_modes(g, system, names, used, dist, n, fast_dist, hold=False):
    """Every used mode's right-hand side and control (and, ``hold``, its plant), for the disturbance's result type.

    ``fast_dist``: the disturbance already compiled as returning a tuple (:func:`_as_tuples`), or
    ``None``: the disturbance as written.  ``hold``: a sampled supervisor holds the control; the plant
    ``plant(t, x, u, d)`` of each mode with a control is compiled too, ``u`` a float array.
    """
    g["DIST"], d_type = fast_dist or _compile_user(dist, (_F8,), "system.disturbance", rewrite=False)
    ctrl_of, rhs_kinds, ctrl_kinds = {}, {}, {}
    for i in used:
        md = system.modes[names[i]]
        ctrl_of[i] = md.control is not None
        if not (hold and ctrl_of[i]):  # (a held control drives the plant instead)
            g[f"RHS_{i}"], rt = _compile_user(md.rhs, (_F8, _A1C, d_type), f"system.modes[{names[i]!r}].rhs")
            vk = _vector_kind(rt)
            rhs_kinds[i] = vk
            if vk[0] == "tuple" and vk[1] != n:
                raise ConfigError(f"system.modes[{names[i]!r}].rhs", f"returns {vk[1]} values, the state has {n}")
        if md.control is not None:
            g[f"CTRL_{i}"], rt = _compile_user(md.control, (_F8, _A1C), f"system.modes[{names[i]!r}].control")
            ctrl_kinds[f"CTRL_{i}"] = _vector_kind(rt)
            if hold:
                field = f"system.modes[{names[i]!r}].plant"
                g[f"PLANT_{i}"], rt = _compile_user(md.plant, (_F8, _A1C, _A1C, d_type), field)
                vk = _vector_kind(rt)
                if vk[0] == "tuple" and vk[1] != n:
                    raise ConfigError(field, f"returns {vk[1]} values, the state has {n}")
                ctrl_kinds[f"PLANT_{i}"] = vk
    return d_type, (ctrl_of, rhs_kinds, ctrl_kinds)


def _build(P, system, names, used, dist, dwell_fn, fns, guarded, hold=False):
    """Compile the user's functions and the generated ``sysfn`` of ``P``'s system (:func:`compile_system`)."""
    n = system.n_state
    g: dict[str, Any] = {"math": math, "np": np, "VIEW": view, "TO_INT": to_int}
    if hold:
        g["AT_ADDR"] = at_addr
    kinds: dict[str, Any] = {}
    g["OUT"], rt = _compile_user(system.output, (_A1C,), "system.output")
    kinds["OUT"] = _vector_kind(rt)
    g["NORM"] = NORM_CALL
    # the disturbance as a tuple when it is one np.array literal, unless a right-hand side then fails to
    # compile (it may compute with d as an array, e.g. ``-x + d``): then the disturbance as written
    fast_dist = None if dist is _no_disturbance else _as_tuples(dist, (_F8,))
    try:
        d_type, rhs = _compile_modes(g, system, names, used, dist, n, fast_dist, hold)
    except ConfigError:
        if fast_dist is None:
            raise
        d_type, rhs = _compile_modes(g, system, names, used, dist, n, None, hold)
    kinds["DIST"] = _vector_kind(d_type) or ("array", None)
    ctrl_of, rhs_kinds, ctrl_kinds = rhs
    kinds.update(ctrl_kinds)
    if dwell_fn is not None:
        g["DWELL"], _ = _compile_user(dwell_fn, (types.int64, _F8), "supervisor.dwell", want_array=False)
    for i in rhs_kinds:
        kinds[f"RHS_{i}"] = rhs_kinds[i]
    lengths = {"OUT": P.n_output, "DIST": P.n_disturbance, **{f"RHS_{i}": n for i in used},
               **{f"CTRL_{i}": int(P.control_lengths[i]) for i in used if ctrl_of[i]},
               **({f"PLANT_{i}": n for i in used if ctrl_of[i]} if hold else {})}
    for fname_, vk in kinds.items():
        if vk[0] == "tuple" and fname_ in lengths and vk[1] != lengths[fname_]:
            raise ConfigError(_KIND_FIELDS.get(fname_[:4], "system"), f"returns {vk[1]} values in numba, "
                              f"{lengths[fname_]} in Python at (t0, x0)")
    src = _gen_source(n, used, ctrl_of, dwell_fn is not None, kinds, lengths, guarded, hold)
    slots = [name for name in _slot_names(g) if re.search(rf"\b{name}\(", src)]
    callees = [g[name] for name in slots]
    entries = [_entry(disp) for disp in callees]
    direct = None
    if not guarded:
        src_direct = _gen_source(n, used, ctrl_of, dwell_fn is not None, kinds, lengths, guarded, hold, direct=True)
        fname = _direct_file(src_direct, fns, kinds, ENGINE_STAMP)
        direct = _sysfn_dispatcher(src_direct, g, fname, f"supervisory_sysfn_direct_{len(_SYS_CACHE)}"
                                   if fname is None else "supervisory_sysfn_" + os.path.basename(fname)[6:-3])
    obj = CompiledSystem(callees, len(slots), direct)
    obj.table[1:] = [a for _c, a in entries]
    if direct is not None and _in_disk_cache(direct):
        obj.use_direct()  # (compiled before: loaded)
    if obj.sysfn is None:
        g_table = dict(g)
        for k, (name, (cres, _addr)) in enumerate(zip(slots, entries), start=1):
            g_table[name] = slot_call(k, cres.signature.return_type, cres.signature.args)
        obj.use(_shape_sysfn(src, [(name, cres.signature) for name, (cres, _a) in zip(slots, entries)], g_table))
    return obj


def _slot_names(g):
    """The names of the user functions in ``g`` (the generated module's globals), in a fixed order."""
    return sorted(k for k in g if k in ("OUT", "DIST", "DWELL") or k.startswith(("RHS_", "CTRL_", "PLANT_")))


def _entry(disp):
    """``(compile result, jit entry address)`` of a dispatcher compiled for one signature (a user function, a ``sysfn``)."""
    if len(disp.overloads) != 1:  # pragma: no cover - each is compiled for the one signature sysfn calls
        raise RuntimeError(f"{disp} has {len(disp.overloads)} compiled signatures, expected one")
    cres = next(iter(disp.overloads.values()))
    addr = cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name)
    if not addr:  # pragma: no cover - numba always provides it
        raise RuntimeError(f"no address for the compiled {disp}")
    return cres, int(addr)


_SHAPES: dict = {}
"""The ``sysfn`` compiled in this process for each shape of system (:func:`_shape_key`)."""


def _shape_sysfn(src, slots, g):
    """The compiled ``sysfn`` of the generated source ``src`` (one per shape, from the disk cache if there)."""
    key = _shape_key(src, slots, ENGINE_STAMP)
    hit = _SHAPES.get(key)
    if hit is None:
        hit = _SHAPES[key] = _compiled(_sysfn_dispatcher(src, g, _sysfn_file(src, slots, ENGINE_STAMP),
                                                         "supervisory_sysfn_" + key))
    return hit


def _sysfn_dispatcher(src, g, fname, modname):
    """The numba dispatcher (not compiled yet) of the generated ``sysfn`` of ``src``, in a module
    ``modname`` of the globals ``g``; cached on disk when ``fname`` is a real file, else in memory."""
    cache = fname is not None
    if fname is None:
        fname = f"<{modname}>"
        linecache.cache[fname] = (len(src), None, src.splitlines(True), fname)
    mod = pytypes.ModuleType(modname)
    mod.__dict__.update(g)
    mod.__file__ = fname
    sys.modules[modname] = mod  # a cached sysfn finds its module (and globals) by name
    exec(compile(src, fname, "exec"), mod.__dict__)
    # (the kernels call its jit entry at its address, never from Python or C: no CPython or cfunc wrapper)
    return nb.njit(cache=cache, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)(mod.__dict__["sysfn"])


def _compiled(disp):
    """``disp`` compiled for :data:`.primitives.SYSFN_SIG` (loaded from the disk cache if there)."""
    try:
        disp.compile(SYSFN_SIG)
    except Exception as exc:
        raise ConfigError("system", f"numba cannot combine the system's functions ({type(exc).__name__}: "
                                    f"{(str(exc).strip().splitlines() or ['no message'])[0][:200]}); use engine='scipy'") from None
    return disp


def _in_disk_cache(disp) -> bool:
    """Whether numba's disk cache has an index for the dispatcher ``disp`` (it compiled before).

    Reads numba's cache object (not public API): anything unexpected reads as ``False``, which only
    means a new system's first run takes the shape's ``sysfn``."""
    path = getattr(getattr(getattr(disp, "_cache", None), "_cache_file", None), "_index_path", None)
    return isinstance(path, str) and os.path.isfile(path)


def _jit_entry(sysfn) -> int:
    """The jit entry address of a ``sysfn`` compiled for :data:`.primitives.SYSFN_SIG` (its one signature)."""
    return _entry(sysfn)[1]


def _table_address(system) -> int:
    """The address of a compiled system's table: what the kernels take as ``sysj``.

    ``system``: a :class:`CompiledSystem`, or a ``sysfn`` dispatcher compiled for
    :data:`.primitives.SYSFN_SIG` by hand (a test's), which gets a table of its own (kept on it).
    """
    if isinstance(system, CompiledSystem):
        return system.addr
    own = getattr(system, "_supervisory_system", None)
    if own is None:
        own = CompiledSystem([], 0)
        own.use(system)
        system._supervisory_system = own
    return own.addr
