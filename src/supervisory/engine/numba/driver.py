"""The compiled engine's driver: validated problem → kernel arrays → :func:`run` / :func:`run_batch` → results."""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import numpy as np

from ...core.result import SimulationResult, Status, SwitchLog, assembled
from ...errors import ConfigError, Interrupted
from .. import status as messages
from ..assemble import BatchColumns, batch_metrics, metrics_from
from ..notice import compiling
from .. import expm
from ..problem import Problem
from ..tableaux import get_tableau
from .dop853 import dop853_matches
from .layout import (
    F_BADS, F_BADVAL, F_INT_TAIL_Y2, F_INT_U2, F_INT_Y2, F_MINGAP, F_PEAK_U, F_PEAK_Y, F_SETTLE, F_TFAIL, F_TFINAL,
    F_TLAST, I_BADQ, I_DENSE_REJECT, I_FAILMODE, I_MSG, I_NLOG, I_NSAMP, I_NSW, I_Q0, I_QFINAL, I_RESUME, I_RHS, I_SMP_FLIPS, I_SMP_N,
    I_STATUS, I_STEPS, NFO, NIO, NOF, NOI, OF_BLOW, OF_ERR_EXP, OF_FIRST_STEP, OF_MAX_STEP, OF_RTOL, OF_SETTLE,
    OF_DELAY, OF_PERIOD, OF_T0, OF_T1, OF_TAIL, OI_ABORT, OI_GEN, OI_HOLD, OI_KEEP_LOG, OI_POLL, OI_KIND, OI_LAZY, OI_MAX_STEPS, OI_MAX_SWITCHES,
    OI_NEV, OI_NS, OI_NU, OI_ORDER_E, OI_RESTART, OI_SAMPLED, OI_SUP_KIND, RESTART_CODES, ST_COMPLETED, ST_INTERRUPTED, ST_LOG_FULL, ST_MAX_SWITCHES, ST_NON_FINITE, ST_STEP_SIZE,
    ST_USER_ERROR, UE_DWELL, new_outputs, work_size,
)
from .precompile import BATCH_SIG, CORE_SIG, compile_kernel, copy_name, kernel_opt_level, prestart
from .expm_loop import expm_core, work_size as expm_work_size
from .loop import KERNELS, OUTLINED, batch_core
from .outline import table as outline_table
from .primitives import (
    DWELL_RAISED, FN_CONTROL, FN_OUTPUT, FN_RHS, KIND_DOP853, KIND_POLY, RAISED, decode_length_code,
)
from .sysfn import COMPILE_STATS, _table_address, compile_system

_TAB_CACHE: dict = {}
_SPEC_CACHE: dict = {}


def _tableau_arrays(method):
    """``(name, kind, ns, error_order, (A, C, B, E0, E1, Dn), gen)`` of a method (built once per method).

    ``gen``: the arrays are exactly DOP853's (:func:`.dop853.dop853_matches`: the generated kernels apply).
    """
    hit = _TAB_CACHE.get(method) if isinstance(method, str) else None
    if hit is None:
        tb = get_tableau(method)  # a name of options.NUMBA_METHODS (checked in prepare)
        arrs = tuple(np.ascontiguousarray(a, dtype=float) for a in tb.kernel_arrays())
        kind, ns = int(tb.dense_kind), int(tb.n_stages)
        gen = kind == KIND_DOP853 and dop853_matches(*arrs, ns)
        hit = (tb.name, kind, ns, int(tb.error_order), arrs, gen)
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


_ARR_CACHE: dict = {}


def prepare_arrays(P: Problem) -> dict:
    """The numeric arguments of :func:`simulate_core` for ``P`` (everything but ``sysfn``, ``x0``, the outputs).

    Built once per ``(options, spec, system, t0, t1, breakpoints)`` (the very objects: ``Options`` and
    the spec are frozen and cached upstream, so a study repeats them); the kernel only reads these arrays.
    """
    if P.sampling is not None:  # a sampling plan is made afresh for each run: never reused
        return _prepare_arrays(P)
    key = (id(P.options), id(P.spec), id(P.system), P.t0, P.t1, id(P.breakpoints))
    # (method "expm" reads the system's closed-loop metadata too: its arrays hold while that is the same)
    # (P.fingerprint, taken when P was validated: the very tuple of the arrays' on a repeated request)
    fp = P.fingerprint
    hit = _ARR_CACHE.get(key)
    if (hit is not None and hit[0] is P.options and hit[1] is P.spec and hit[2] is P.system
            and hit[3] is P.breakpoints and (hit[5] is fp or expm.same(hit[5], fp))):
        return hit[4]
    a = _prepare_arrays(P)
    if len(_ARR_CACHE) > 256:
        _ARR_CACHE.clear()
    _ARR_CACHE[key] = (P.options, P.spec, P.system, P.breakpoints, a, fp)
    return a


def _prepare_arrays(P: Problem) -> dict:
    """:func:`prepare_arrays`, built afresh."""
    n = P.system.n_state
    exact = P.options.method == expm.METHOD
    if exact:  # the tableau's slots carry the propagators (engine/numba/expm_loop.py)
        A, h, B, G = expm.matrices(P.system, P.spec, int(P.options.event_points), float(P.options.max_step),
                                   float(P.t1 - P.t0))
        name, kind, ns, order_e, gen = expm.METHOD, KIND_POLY, 0, 0, False
        tab = (A, h, B, _EMPTY1, _EMPTY1, G)
    else:
        name, kind, ns, order_e, tab, gen = _tableau_arrays(P.options.method)
    at = P.options.atol
    if isinstance(at, float):
        atol = np.full(n + 3, at)
    else:
        atol = np.concatenate([np.asarray(at, float), np.full(3, np.min(at))])
    rt = P.options.rtol if isinstance(P.options.rtol, float) else float(np.min(P.options.rtol))
    opt_f = np.empty(NOF)
    opt_f[OF_T0] = P.t0
    opt_f[OF_T1] = P.t1
    opt_f[OF_RTOL] = rt
    opt_f[OF_MAX_STEP] = P.options.max_step
    opt_f[OF_FIRST_STEP] = math.nan if P.options.first_step is None else P.options.first_step
    opt_f[OF_SETTLE] = math.nan if P.options.settle_level is None else P.options.settle_level
    opt_f[OF_TAIL] = P.options.tail_start
    opt_f[OF_BLOW] = P.options.blow_up
    opt_f[OF_ERR_EXP] = -1.0 / (order_e + 1)
    opt_i = np.empty(NOI, np.int64)
    opt_i[OI_KIND] = kind
    opt_i[OI_NS] = ns
    opt_i[OI_ORDER_E] = order_e
    opt_i[OI_MAX_SWITCHES] = P.options.max_switches
    opt_i[OI_MAX_STEPS] = P.options.max_steps
    opt_i[OI_NEV] = P.options.event_points
    opt_i[OI_SUP_KIND] = P.spec.kind
    opt_i[OI_KEEP_LOG] = 1 if P.options.keep_log else 0
    opt_i[OI_RESTART] = RESTART_CODES[P.options.restart_step]
    opt_i[OI_LAZY] = 1 if P.options.lazy_dense else 0
    opt_i[OI_GEN] = 1 if gen else 0
    SP = P.sampling  # a sampled supervisor (docs/sampled.md)
    opt_i[OI_SAMPLED] = 0 if SP is None else 1
    opt_f[OF_PERIOD] = math.nan if SP is None else SP.period
    opt_f[OF_DELAY] = math.nan if SP is None else SP.delay
    hold = SP is not None and SP.hold_control  # (the held control lives in work: layout.hold_size)
    opt_i[OI_HOLD] = 1 if hold else 0
    opt_i[OI_NU] = int(P.n_control) if hold else 0
    opt_i[OI_ABORT] = 0
    opt_i[OI_POLL] = 1  # (a run on another thread gets the copy with 0: args_tab_off_main)
    smp = _NO_SAMPLING if SP is None else (
        np.array(SP.times, float),
        np.zeros(0) if SP.noise is None else np.array(SP.noise, float).reshape(-1),
        np.zeros(0) if SP.quantization is None else np.array(SP.quantization, float))
    levels, entry, mode_index, has_ctrl, dwell = _spec_arrays(P)
    a = dict(tab=tab, opt_f=opt_f, opt_i=opt_i, atol=atol, levels=levels, entry=entry, mode_index=mode_index,
             has_ctrl=has_ctrl, dwell=dwell, bps=np.array(P.breakpoints, float), method_name=name, kind=kind, ns=ns,
             n_ev=int(P.options.event_points), smp=smp, n_out=int(P.n_output), hold=hold, nu=int(opt_i[OI_NU]))
    # simulate_core's arguments before and after x0, in its order (run_core passes them on as they are)
    a["args_tab"] = tab + (opt_f, opt_i)
    opt_i_off = opt_i.copy()
    opt_i_off[OI_POLL] = 0
    a["args_tab_off_main"] = tab + (opt_f, opt_i_off)
    a["args_prob"] = (atol, levels, entry, mode_index, has_ctrl, dwell, a["bps"])
    a["work_size"] = expm_work_size(n, a["n_ev"], a["n_out"]) if exact else work_size(a, n)
    a["core_key"] = (expm.METHOD, False) if exact else (bool(gen), SP is not None)
    return a


_EMPTY1 = np.zeros(0)


_NO_SAMPLING = (np.zeros(0), np.zeros(0), np.zeros(0))
_entry_lock = threading.Lock()
_entries: dict[str, Any] = {}
_tables: dict = {}  # (the callee table, its address) of each method family (by gen), alive while the process runs


def _entry(name, gen=True, sampled=False):
    """The cached, explicitly typed entry points (``"core"``: ``simulate_core``, ``"batch"``: ``batch_core``).

    ``gen``, ``sampled`` (``"core"``): the copy with DOP853's generated code (the tableau is exactly
    DOP853's) or the one of the generic tableau, for a sampled or a continuous supervisor
    (:data:`.loop.KERNELS`); each compiles on first use only.  The one ``batch_core`` calls any of them
    at its address (:func:`_core_address`).
    """
    key = _entry_key(name, gen, sampled)
    e = _entries.get(key)
    if e is None:
        with _entry_lock:
            e = _entries.get(key)
            if e is None:
                t_start = time.perf_counter()
                fn, sig = (_kernel(gen, sampled), CORE_SIG) if name == "core" else (batch_core, BATCH_SIG)
                with compiling(f"the numba engine's {'batch ' if name == 'batch' else ''}kernel",
                               "first run on this machine: ~1 s on 2 cores" if name == "batch" else
                               "first run on this machine: ~15 s on 2 cores"), kernel_opt_level():
                    if name == "core":  # (with a helper process on the other core when not cached yet)
                        compile_kernel(fn, sig, copy_name(gen, sampled))
                    else:
                        fn.compile(sig)
                fn.disable_compile()
                e = fn
                COMPILE_STATS[f"kernel_{name}"] = time.perf_counter() - t_start
                _entries[key] = e
    return e


def _callee_table(gen) -> np.ndarray:
    """The table of the kernel's callees at their addresses (:mod:`.outline`) for the copies ``gen`` (its
    functions compiled or loaded now where :func:`.precompile.compile_kernel` has not; the expm loop has none)."""
    if gen == expm.METHOD:
        return np.zeros(1, np.int64)
    return outline_table(OUTLINED[bool(gen)])


def _fns(gen) -> int:
    """The address of the callee table the kernel copies of the family ``gen`` take as their first argument
    (built on first use: its functions compiled at the kernels' level, or loaded from the disk cache)."""
    entry = _tables.get(gen)
    if entry is None:
        with _entry_lock:
            entry = _tables.get(gen)
            if entry is None:
                with kernel_opt_level():
                    tab = _callee_table(gen)
                entry = _tables[gen] = (tab, int(tab.ctypes.data))
    return entry[1]


def _kernel(gen, sampled):
    """The kernel copy ``(gen, sampled)``: :data:`.loop.KERNELS`, or ``gen = "expm"``: :func:`.expm_loop.expm_core`."""
    return expm_core if gen == expm.METHOD else KERNELS[bool(gen), bool(sampled)]


def _entry_key(name, gen=True, sampled=False) -> tuple:
    """The key of an entry point in ``_entries`` (a ``"core"`` per copy, one ``"batch"``)."""
    if name != "core":
        return (name,)
    return (name, gen, False) if gen == expm.METHOD else (name, bool(gen), bool(sampled))


def _core_of(a: dict):
    """``(gen, sampled)`` of the kernel copy the arrays ``a`` of :func:`prepare_arrays` run on (``gen = "expm"``:
    the exact propagators' loop)."""
    return a["core_key"]


def _prestart(a: dict) -> None:
    """The compile helper of :mod:`.precompile` for the kernel copy of ``a``, started before the system's
    functions compile when that copy is not compiled yet (nothing when it is)."""
    gen, sampled = _core_of(a)
    if _entry_key("core", gen, sampled) not in _entries:
        prestart(_kernel(gen, sampled), CORE_SIG, copy_name(gen, sampled))


def _core_address(gen, sampled=False) -> int:
    """The jit entry address of the compiled ``simulate_core`` of a copy (what ``batch_core`` calls)."""
    core = _entry("core", gen, sampled)
    cres = core.overloads[core.signatures[0]]
    addr = cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name)
    if not addr:  # pragma: no cover - numba always provides it
        raise RuntimeError("no address for the compiled simulate_core")
    return int(addr)


def status_message(P: Problem, fo, io, method_name: str) -> tuple[Status, str, dict]:
    """Status, message and failure info of one run from the kernel's outputs (messages: engine/status.py)."""
    st = int(io[I_STATUS])
    names = P.spec.mode_names
    mname = names[int(io[I_FAILMODE])] if 0 <= int(io[I_FAILMODE]) < len(names) else "?"
    msg = int(io[I_MSG])
    tf = float(fo[F_TFAIL])
    hint = messages.STIFF_HINT + " (engine='scipy')"
    if st == ST_USER_ERROR:
        if msg == UE_DWELL:
            q = int(io[I_BADQ])
            sb = float(fo[F_BADS])
            v = float(fo[F_BADVAL])
            if v == DWELL_RAISED:  # (the guarded system function: the dwell function raised)
                return (Status.USER_ERROR, messages.user_function_raised("supervisor.dwell", tf, mname),
                        {"t_fail": tf, "mode": mname, "function": "supervisor.dwell", "interval": q, "s": sb})
            return (Status.USER_ERROR, messages.dwell_out_of_range(q, sb, v, tf),
                    {"t_fail": tf, "function": "supervisor.dwell", "interval": q, "s": sb, "value": v})
        fn, got = decode_length_code(float(fo[F_BADVAL]))
        field = _length_field(P, fn, mname)
        if got == RAISED:
            return (Status.USER_ERROR, messages.user_function_raised(field, tf, mname),
                    {"t_fail": tf, "mode": mname, "function": field})
        want = _expected_length(P, fn, int(io[I_FAILMODE]))
        return (Status.USER_ERROR, messages.length_changed(field, got, want, tf, mname),
                {"t_fail": tf, "mode": mname, "function": field, "length": got, "expected_length": want})
    if st == ST_COMPLETED:
        return Status.COMPLETED, messages.COMPLETED, {}
    if st == ST_INTERRUPTED:
        return Status.INTERRUPTED, messages.interrupted(float(fo[F_TFINAL])), {}
    if st == ST_MAX_SWITCHES:
        return Status.MAX_SWITCHES, messages.max_switches(P.options.max_switches, float(fo[F_TFINAL])), {}
    if st == ST_NON_FINITE:
        if msg == 0:
            return Status.NON_FINITE, messages.non_finite_mode(mname, tf), {"t_fail": tf, "mode": mname}
        if msg == 1:
            return (Status.NON_FINITE, messages.non_finite_mode(mname, tf, float(fo[F_TLAST])),
                    {"t_fail": tf, "mode": mname, "t_last": float(fo[F_TLAST])})
        if msg == 4:  # (method "expm": the quadratic forms of the integrals overflow)
            return Status.NON_FINITE, messages.non_finite_integrals(tf, mname), {"t_fail": tf, "mode": mname}
        return Status.NON_FINITE, messages.non_finite_output(tf), {"t_fail": tf, "mode": mname}
    if st == ST_STEP_SIZE:
        if msg == 1:
            return (Status.STEP_SIZE, messages.step_limit(P.options.max_steps, tf, mname, method_name, hint),
                    {"t_fail": tf, "mode": mname})
        if msg == 2:
            return Status.STEP_SIZE, messages.dense_inconsistent(tf, mname, method_name), {"t_fail": tf, "mode": mname}
        return Status.STEP_SIZE, messages.step_collapse(tf, mname, method_name, hint), {"t_fail": tf, "mode": mname}
    return Status.BLOW_UP, messages.blow_up(P.options.blow_up, tf, mname), {"t_fail": tf, "mode": mname}


def _length_field(P: Problem, fn: int, mname: str) -> str:
    """The user function a length code names, as the field of the system."""
    if fn == FN_RHS:
        held = (P.sampling is not None and P.sampling.hold_control and mname in P.system.modes
                and P.system.modes[mname].control is not None)  # a held control drives the plant (sysfn op 0, m < 0)
        return f"system.modes[{mname!r}].{'plant' if held else 'rhs'}"
    if fn == FN_CONTROL:
        return f"system.modes[{mname!r}].control"
    if fn == FN_OUTPUT:
        return "system.output"
    return "system.disturbance"


def _expected_length(P: Problem, fn: int, m: int) -> int:
    """The length the probe at ``(t0, x0)`` found for the function a length code names."""
    if fn == FN_RHS:
        return P.system.n_state
    if fn == FN_CONTROL:
        return int(P.control_lengths[m]) if m < len(P.control_lengths) else -1
    if fn == FN_OUTPUT:
        return P.n_output
    return P.n_disturbance


def run_core(P: Problem, a: dict, sysfn, x0, te, ys, ss, log_cap: int = 4096):
    """Call :func:`simulate_core` once for ``P`` (growing the log and resuming when it fills up).

    ``a`` from :func:`prepare_arrays` (whether the log is kept is one of its options).
    Returns ``(fo, io, log, samp_t, samp_x, samp_q, x_last, rec)`` with ``log = (t, from, to, s)`` and
    ``rec = (ŝ_k, s(t_k), decided)`` of every sample of a sampled supervisor (empty otherwise).
    """
    keep_log = bool(a["opt_i"][OI_KEEP_LOG])
    n = x0.shape[0]
    core = _entry("core", *_core_of(a))
    fns = _fns(_core_of(a)[0])
    sys_addr = _table_address(sysfn)
    # (only the main thread's signal handlers run: a run elsewhere does not look for them, OI_POLL)
    head = a["args_tab"] if threading.current_thread() is threading.main_thread() else a["args_tab_off_main"]
    prob = a["args_prob"]
    fo, io, x_last = new_outputs(n)
    work = np.empty(a["work_size"])
    nte = te.shape[0]
    samp_t = np.empty(nte)
    samp_x = np.empty((nte, n))
    samp_q = np.empty(nte, np.int64)
    cap = max(4, min(int(P.options.max_switches) + 4, log_cap)) if keep_log else 0
    log = (np.empty(cap), np.empty(cap, np.int64), np.empty(cap, np.int64), np.empty(cap))
    n_rec = a["smp"][0].shape[0] if keep_log else 0  # a sampled supervisor's record of every sample
    rec = (np.empty(n_rec), np.empty(n_rec), np.empty(n_rec, np.int64)) if n_rec else _NO_RECORD
    pending = None
    while True:
        try:
            core(fns, sys_addr, *head, x0, *prob, te, work, fo, io, log[0], log[1], log[2], log[3], samp_t, samp_x,
                 samp_q, x_last, ys, ss, *a["smp"], *rec)
        except BaseException as exc:
            if io[I_STATUS] == ST_INTERRUPTED:  # a signal handler raised: the outputs of the run so far are written
                raise _SignalRaised(exc, (fo, io, log, samp_t, samp_x, samp_q, x_last, rec)) from exc
            if isinstance(exc, Exception):  # a user function raised inside the compiled loop (numba unwound it)
                raise _UserRaised(exc) from exc
            raise
        if io[I_STATUS] != ST_LOG_FULL:
            if pending is not None:  # (Ctrl-C while the log grew: the run has ended, interrupted, with its outputs)
                raise _SignalRaised(pending, (fo, io, log, samp_t, samp_x, samp_q, x_last, rec))
            return fo, io, log, samp_t, samp_x, samp_q, x_last, rec
        # the log is full: twice the room, the entries so far copied, and the run resumes where it stopped
        nl = int(io[I_NSW])
        cap = max(64, 2 * cap)
        while True:
            try:
                grown = _grown(log, cap, nl)
                break
            except KeyboardInterrupt as exc:  # Ctrl-C here, between two kernel calls: the run resumes only to
                pending = exc                 # stop at once and write its outputs (OI_ABORT), then it is raised
                head = head[:-1] + (_aborting(head[-1]),)
        log = grown
        io[I_RESUME] = 1


def _grown(log: tuple, cap: int, nl: int) -> tuple:
    """The switch log's arrays with room for ``cap`` entries, its first ``nl`` copied."""
    grown = tuple(np.empty(cap, arr.dtype) for arr in log)
    for g, old in zip(grown, log):
        g[:nl] = old[:nl]
    return grown


def _aborting(opt_i: np.ndarray) -> np.ndarray:
    """A copy of the kernel's integer options that asks the run to stop at its next look (``OI_ABORT``)."""
    o = opt_i.copy()
    o[OI_ABORT] = 1
    return o


class _UserRaised(Exception):
    """An exception that came out of the compiled kernel without a signal: a user function's (:func:`run` reruns
    with the guarded system function).  An exception of the Python code around the kernel (an alarm's handler
    that raised there, a bug) is never taken for one."""


class _SignalRaised(BaseException):
    """A signal handler's exception ``exc`` raised inside the kernel (Ctrl-C), with the run's outputs so far.

    A ``BaseException``: never taken for a user function's exception (which reruns with the guarded system
    function).  :func:`_run_with` turns a ``KeyboardInterrupt`` into :class:`~supervisory.errors.Interrupted` with
    the partial result; :func:`run` re-raises any other exception as it is.
    """

    def __init__(self, exc: BaseException, outputs: tuple):
        super().__init__(exc)
        self.exc = exc
        self.outputs = outputs

    def reraise(self, interrupted: str):
        """Raise what the handler raised: Ctrl-C as :class:`Interrupted` (with the message ``interrupted``),
        anything else as it is."""
        if isinstance(self.exc, KeyboardInterrupt):
            raise Interrupted(interrupted) from self.exc
        raise self.exc.with_traceback(self.exc.__traceback__) from None


def _batch_stopped(R: int) -> str:
    return f"interrupted: the batch of {R} runs stopped"


def check(P: Problem) -> None:
    """Everything :func:`run` validates, and the compile of the user's functions, without running.

    Raises
    ------
    ConfigError
        A user function numba cannot compile (the message names the function, e.g.
        ``system.modes['fast'].rhs``, and suggests ``engine="scipy"``).
    """
    _prestart(prepare_arrays(P))
    compile_system(P, hot=True)  # (a batch's check: its runs take the direct sysfn)


def run(P: Problem) -> SimulationResult:
    """Simulate the validated problem ``P`` with the compiled engine; returns a :class:`SimulationResult`.

    Parameters
    ----------
    P : Problem
        From :func:`supervisory.engine.problem.prepare` with ``engine="numba"`` (its method
        ``"DOP853"`` or ``"DOPRI5"``; ``"RK45"`` is an alias of ``"DOPRI5"``).

    Raises
    ------
    ConfigError
        A user function numba cannot compile (see :func:`check`).
    """
    a = prepare_arrays(P)
    _prestart(a)
    sysfn = compile_system(P)
    try:
        return _run_with(P, a, sysfn)
    except _SignalRaised as sig:  # another signal handler's exception (an alarm's timeout): as it is
        sig.reraise("interrupted")  # (Ctrl-C itself is Interrupted already, with its partial result: _run_with)
    except _UserRaised as ue:
        if isinstance(ue.__cause__, (ConfigError, MemoryError)):
            raise ue.__cause__ from None
        # a user function raised inside the compiled loop (numba unwinds it): the same run again with the
        # guarded system function, which turns the exception into the status user_error at the same point
        return _run_with(P, a, compile_system(P, guarded=True))


def run_batch(P: Problem, x0s: np.ndarray, workers: int) -> BatchColumns:
    """The runs of ``P`` from every row of ``x0s`` (metrics only), on ``workers`` threads.

    One compiled call per thread: :func:`batch_core` takes the next run from a shared atomic
    counter until none is left (dynamic balance, no Python between runs); every run is the very
    :func:`simulate_core` call of a single run, so a batch gives bit for bit the numbers of the
    runs one by one.  The kernel releases the GIL.  ``P``'s own ``x0`` is not run.
    """
    a = prepare_arrays(P)
    _prestart(a)
    sysfn = compile_system(P, hot=True)
    sys_addr = _table_address(sysfn)
    core_addr = _core_address(*_core_of(a))
    fns = _fns(_core_of(a)[0])
    kern = _entry("batch")
    A, C, B, E0, E1, Dn = a["tab"]
    X = np.ascontiguousarray(x0s, dtype=float)
    R, n = X.shape
    out_f = np.zeros((R, NFO))
    out_i = np.zeros((R, NIO), np.int64)
    counter = np.zeros(1, np.int64)
    opt_i = a["opt_i"].copy()  # this batch's own: Ctrl-C sets its OI_ABORT for the worker threads
    on_main = threading.current_thread() is threading.main_thread()
    nwork = a["work_size"]
    nthreads = max(1, min(workers, R))
    opt_i[OI_POLL] = 1 if (nthreads == 1 and on_main) else 0  # (with several threads, the main one only waits)
    errors: list[BaseException] = []

    def worker(done=None):
        fo, io, x_last = new_outputs(n)
        try:
            kern(core_addr, fns, sys_addr, A, C, B, E0, E1, Dn, a["opt_f"], opt_i, X, a["atol"], a["levels"],
                 a["entry"], a["mode_index"], a["has_ctrl"], a["dwell"], a["bps"], counter, out_f, out_i,
                 np.empty(nwork), fo, io, x_last, *a["smp"])
        except BaseException as exc:  # pragma: no cover - re-raised below
            # (a signal handler's exception, raised in the kernel: Ctrl-C when the batch runs on this thread)
            errors.append(_SignalRaised(exc, ()) if io[I_STATUS] == ST_INTERRUPTED else exc)
        finally:
            if done is not None:
                done.set()

    def launch():
        if nthreads == 1:
            worker()
            return
        done = [threading.Event() for _ in range(nthreads)]
        threads = [threading.Thread(target=worker, args=(ev,), daemon=True) for ev in done]
        launched = []
        try:
            for th, ev in zip(threads, done):
                launched.append(ev)
                th.start()
            for th in threads:
                th.join()
        except BaseException as exc:  # Ctrl-C (or another handler's exception) while starting or waiting: the
            opt_i[OI_ABORT] = 1       # runs under way stop (OI_ABORT), no further one starts
            counter[0] = R
            _wait_all(launched)
            if isinstance(exc, KeyboardInterrupt):
                raise Interrupted(_batch_stopped(R)) from None
            raise

    launch()
    if errors and not isinstance(errors[0], (KeyboardInterrupt, MemoryError, _SignalRaised)):
        # a user function raised inside the compiled loop: the batch again with the guarded system
        # function, which ends such runs with the status user_error (sysfn.compile_system)
        sys_addr = _table_address(compile_system(P, guarded=True))
        counter[0] = 0
        errors.clear()
        launch()
    if errors:
        if isinstance(errors[0], _SignalRaised):
            errors[0].reraise(_batch_stopped(R))
        raise errors[0]
    mets = batch_metrics(P, out_f[:, F_INT_Y2], out_f[:, F_INT_U2], out_f[:, F_INT_TAIL_Y2], out_f[:, F_PEAK_Y],
                         out_f[:, F_PEAK_U], out_f[:, F_MINGAP], out_f[:, F_TFINAL], out_f[:, F_SETTLE])
    if P.sampling is not None:  # (assemble.SAMPLED_METRIC_NAMES)
        mets["n_samples"] = out_i[:, I_SMP_N].astype(float)
        mets["noise_flips"] = out_i[:, I_SMP_FLIPS].astype(float)
    return BatchColumns(
        metrics=mets, n_switches=out_i[:, I_NSW].copy(), status_code=out_i[:, I_STATUS].copy(),
        n_steps=out_i[:, I_STEPS].copy(), n_rhs=out_i[:, I_RHS].copy(), initial_interval=out_i[:, I_Q0].copy(),
        final_interval=out_i[:, I_QFINAL].copy(),
        info={"engine": "numba", "method": a["method_name"], "workers": int(workers)},
    )


def _wait_all(done) -> None:
    """Wait until every started worker has ended (its event ``done`` set), whatever arrives meanwhile.

    Not ``Thread.join()``: an exception raised inside ``join()`` (Ctrl-C, an alarm) can leave Python 3.11
    believing a running thread stopped (``_wait_for_tstate_lock`` releases the lock it did not get), and
    a thread whose ``start()`` was interrupted is running but refused by ``join()``.  A worker that never
    started sets no event: waited for at most 5 s.
    """
    for ev in done:
        give_up = time.monotonic() + 5.0
        while not ev.is_set() and time.monotonic() < give_up:
            try:
                ev.wait(0.05)
            except KeyboardInterrupt:  # a second Ctrl-C: they are stopping already
                continue


def _run_with(P: Problem, a: dict, sysfn) -> SimulationResult:
    """:func:`run` with a given compiled system function."""
    keep_log = bool(P.options.keep_log)
    te = np.array(P.options.t_eval, float) if keep_log else _EMPTY
    nte = te.shape[0]
    ys_all = np.empty((nte, P.n_output))
    ss_all = np.empty(nte)
    x0 = np.array(P.x0, float)
    interrupt = None
    try:
        outputs = run_core(P, a, sysfn, x0, te, ys_all, ss_all)
    except _SignalRaised as sig:
        if not isinstance(sig.exc, KeyboardInterrupt):
            raise
        interrupt, outputs = sig.exc, sig.outputs
    fo, io, (log_t, log_f, log_to, log_s), samp_t, samp_x, samp_q, x_last, rec = outputs
    status, message, info = status_message(P, fo, io, a["method_name"])
    if status == Status.NON_FINITE and int(io[I_MSG]) == 1:
        info["x_last"] = np.array(x_last)
    info["dense_rejections"] = int(io[I_DENSE_REJECT])
    nl = int(io[I_NLOG])
    spec = P.spec
    by_q = _mode_names_by_interval(spec)
    frm, to = log_f[:nl].copy(), log_to[:nl].copy()
    # switch_log's own name lookup costs ~0.1 µs a switch (0.6 ms for the 2,500 switches of case (7))
    log = assembled(SwitchLog, t=log_t[:nl].copy(), from_interval=frm, to_interval=to, s=log_s[:nl].copy(),
                    from_mode=tuple(by_q[frm].tolist()), to_mode=tuple(by_q[to].tolist()), t_sample=None,
                    s_measured=None, s_true=None)
    record = None
    if P.sampling is not None:
        log, record = _sampled_log(P, log, rec, int(io[I_SMP_N]), keep_log)
    ns_ = int(io[I_NSAMP])
    info = {"engine": "numba", "method": a["method_name"], "rtol": P.options.rtol, "atol": P.options.atol, **info}
    settle = float(fo[F_SETTLE])
    # the sampled outputs and their norms come from the compiled output function (sysfn op 4)
    if ns_ == nte:
        ts, xs, qs, ys, ss = samp_t, samp_x, samp_q, ys_all, ss_all
    else:
        ts, xs, qs = samp_t[:ns_].copy(), samp_x[:ns_].copy(), samp_q[:ns_].copy()
        ys, ss = ys_all[:ns_].copy(), ss_all[:ns_].copy()
    # (min_gap: the kernel's, tracked with or without the log, the same differences of the same switch times)
    metrics = metrics_from(P, fo[F_INT_Y2:F_INT_TAIL_Y2 + 1], float(fo[F_PEAK_Y]), float(fo[F_PEAK_U]), log.t,
                           None if math.isnan(settle) else settle, float(fo[F_TFINAL]), int(io[I_NSW]),
                           min_gap=float(fo[F_MINGAP]))
    if P.sampling is not None:
        metrics["n_samples"] = float(io[I_SMP_N])
        metrics["noise_flips"] = float(io[I_SMP_FLIPS])
    result = assembled(
        SimulationResult, t=ts, x=xs, y=ys, s=ss, interval=qs, mode=tuple(by_q[qs].tolist()), switches=log,
        metrics=metrics, status=status, message=message, t_span=(P.t0, P.t1), n_steps=int(io[I_STEPS]),
        n_rhs=int(io[I_RHS]), initial_interval=int(io[I_Q0]), info=info, final_interval=int(io[I_QFINAL]),
        sampled=record,
    )
    if interrupt is not None:
        raise Interrupted(f"{message} (the partial result: .partial)", result) from interrupt
    return result


def _sampled_log(P: Problem, log: SwitchLog, rec, n_taken: int, keep_log: bool):
    """The switch log with its sample fields, and the sample record, of a sampled run (docs/sampled.md)."""
    import dataclasses

    from ..sampling import SampleRecord

    SP = P.sampling
    t = SP.times
    if SP.delay < SP.period:
        eff = t + SP.delay
    else:  # the effect of a decision at t_k lies on t_{k+1} (the kernel's rule, engine/numba/sampled.py)
        eff = np.concatenate([t[1:], t[-1:] + SP.period])
    if not keep_log:
        return log, None
    sm, st, dec = (r[:n_taken].copy() for r in rec)
    k = np.minimum(np.searchsorted(eff, log.t), max(t.shape[0] - 1, 0)) if t.shape[0] else np.zeros(0, np.int64)
    log = dataclasses.replace(log, t_sample=t[k].copy(), s_measured=sm[k] if sm.size else np.zeros(0),
                              s_true=st[k] if st.size else np.zeros(0))
    return log, SampleRecord(t[:n_taken].copy(), sm, st, dec)


_EMPTY = np.zeros(0)  # (never written: no samples)
_NO_RECORD = (np.zeros(0), np.zeros(0), np.zeros(0, np.int64))  # (never written: no sampled supervisor)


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
