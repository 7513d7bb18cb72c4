"""A cold kernel compile on two cores: a helper process compiles the kernel's callees while this one compiles the kernel.

numba compiles in one thread (one global compiler lock), caches each function on disk on its own, and a
compile that meets a callee already in the disk cache loads it.  A kernel copy (:data:`.loop.KERNELS`)
calls most of its large callees at their addresses (:mod:`.outline`: ``dense_prepare``, ``_locate``,
``_track``, ...), so nothing of the kernel's own compile waits for them.  So when a copy is not cached
yet, :func:`prestart` (as a run begins) starts one helper process (``python -m
supervisory.engine.numba.precompile COPY``) that compiles the copy's largest *linked* callees
(``step_impl``, ``_first_event``, ``dense_rows``: the kernel's typing then loads them), then its table of callees from
the *last*, while this process compiles the system's functions, then ``simulate_core``, then the table
from the *first*: each loads what the other has saved, and they meet in the middle.

The helper changes no result: a callee is the same code whichever process compiles it (both compile it
for the same signature at the kernels' level, :func:`kernel_opt_level`), and this process compiles
everything the helper has not finished.  The helper only adds speed; any failure of it (no second
core, no disk cache, ``SUPERVISORY_COMPILE_HELPER=0``, a process that cannot start) leaves the
compile as it was without it (docs/engines.md, "Compile time").
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import subprocess
import sys
import tempfile
import threading
import time

from numba import types

# the explicit signatures of the kernels: simulate_core (every copy of loop.KERNELS) and batch_core
_I8 = types.int64
_A1 = types.float64[::1]
_A2 = types.float64[:, ::1]
_AI = types.int64[::1]
_TAB = (_A2, _A1, _A1, _A1, _A1, _A2)
_PROB = (_A1, _AI, _A1, _A1, _A1, _A1, _AI, types.boolean[::1], _A1, _A1)  # opt_f, opt_i, x0, atol, ..., dwell, bps
_SMP = (_A1, _A1, _A1)  # a sampled supervisor's instants, noise (flat) and quantization steps
CORE_SIG = (_I8, _I8) + _TAB + _PROB + (_A1, _A1, _A1, _AI, _A1, _AI, _AI, _A1, _A1, _A2, _AI, _A1, _A2, _A1) + _SMP + (
    _A1, _A1, _AI)
BATCH_SIG = ((_I8, _I8, _I8) + _TAB + (_A1, _AI, _A2) + _PROB[3:] + (_AI, _A2, types.int64[:, ::1], _A1, _A1, _AI, _A1)
             + _SMP)


#: LLVM's optimisation level for the kernels' module passes (numba's default is 3).  Level 2 compiled the
#: kernel ~2 s faster on the 2-core machine, level 1 ~1 s faster again; the warm run time and the results
#: (to the last bit, tools/digests.py) are the same (BENCHMARKS.md, docs/engines.md "Compile time").
KERNEL_OPT = 1


@contextlib.contextmanager
def kernel_opt_level():
    """numba's ``config.OPT`` at :data:`KERNEL_OPT` while the engine's kernels compile (restored after).

    numba reads the level each time it optimises a finished module, under its compiler lock, so only
    the modules finished here (the kernel and its helpers) get it; a level the user chose with
    ``NUMBA_OPT`` is kept.
    """
    from numba.core import config

    if "NUMBA_OPT" in os.environ:
        yield
        return
    old = config.OPT
    config.OPT = type(old)(KERNEL_OPT)
    try:
        yield
    finally:
        config.OPT = old


HELPER_ENV = "SUPERVISORY_COMPILE_HELPER"
"""Set to ``0`` to compile without the helper process (the helper itself runs with it set to ``0``)."""


def copy_name(gen: bool, sampled: bool) -> str:
    """The name of a kernel copy (``"dop853"``, ``"generic_sampled"``, ..., ``"expm"``)."""
    if gen == "expm":
        return "expm"
    return ("dop853" if gen else "generic") + ("_sampled" if sampled else "")


def _copy_gen(name: str):
    """Whether the copy ``name`` has DOP853's generated code (``None``: the expm loop or no such copy)."""
    return {copy_name(g, smp): g for g in (True, False) for smp in (False, True)}.get(name)


def _callees(name: str):
    """The ``(function, argument types)`` of copy ``name``'s table of callees (:mod:`.outline`), in slot order
    (``None`` for the expm loop, which has none, or an unknown name)."""
    from .loop import OUTLINED
    from .outline import SIGNATURES

    gen = _copy_gen(name)
    return None if gen is None else [(disp, sig.args) for disp, sig in zip(OUTLINED[gen], SIGNATURES)]


def _linked(name: str):
    """The ``(function, argument types)`` of copy ``name``'s largest linked callees (:data:`.loop.LINKED`)."""
    from .loop import LINKED
    from .outline import LINKED_SIGNATURES

    gen = _copy_gen(name)
    return None if gen is None else [(disp, sig.args) for disp, sig in zip(LINKED[gen], LINKED_SIGNATURES)]


def is_cached(disp, sig) -> bool | None:
    """Whether numba's disk cache holds ``disp`` for ``sig`` (``None``: cannot tell, e.g. no disk cache)."""
    try:
        cache = disp._cache
        cache_file = getattr(cache, "_cache_file", None)
        if cache_file is None:
            return None
        key = cache._index_key(sig, disp.targetctx.codegen())
        return key in cache_file._load_index()
    except Exception:  # numba's internals changed: no helper
        return None


# -- one compile per copy on a machine: several processes starting cold at once (the workers of a Dask
# sweep, parallel CI jobs) would otherwise each compile the kernel and each start a helper -----------------

LOCK_WAIT_S = 600.0
"""How long a process waits for another one's compile of the same copy before it compiles on its own."""


def lock_path(name: str, role: str) -> str:
    """The lock file of copy ``name`` for ``role`` (``"kernel"``: a process compiling the copy; ``"helper"``:
    its helper), one per engine stamp, package and numba cache directory: processes that share a disk
    cache share the lock, any other ones do not."""
    from numba.core import config

    from .primitives import ENGINE_STAMP

    key = f"{ENGINE_STAMP}|{_package_root()}|{os.path.abspath(config.CACHE_DIR or '')}|{name}|{role}"
    digest = hashlib.sha256(key.encode()).hexdigest()[:20]
    return os.path.join(tempfile.gettempdir(), f"supervisory-compile-{digest}.lock")


def try_lock(path: str):
    """``(file, busy)``: an open file holding an exclusive ``flock`` on ``path``, or ``None`` with ``busy``
    telling whether another process holds it (``False``: no locks here, e.g. Windows or a read-only
    temporary directory). The lock ends when the file is closed or the process ends, however it ends."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return None, False
    try:
        fh = open(path, "a+b")
    except OSError:
        return None, False
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        fh.close()
        return None, True
    except OSError:  # a file system without locks
        fh.close()
        return None, False
    return fh, False


def lock_busy(path: str) -> bool:
    """Whether another process holds the lock at ``path`` now."""
    fh, busy = try_lock(path)
    if fh is not None:
        fh.close()
    return busy


@contextlib.contextmanager
def machine_lock(name: str, wait_s: float = LOCK_WAIT_S):
    """Hold copy ``name``'s kernel lock: wait while another process compiles that copy (it then lands in
    the disk cache, and the compile here loads it), at most ``wait_s`` seconds; without locks, or after
    the wait, go on unlocked (the compile is then the same, only not shared).  Yields whether it waited."""
    path = lock_path(name, "kernel")
    fh, busy = try_lock(path)
    waited = busy
    t_end = time.monotonic() + wait_s
    while fh is None and busy and time.monotonic() < t_end:
        time.sleep(0.05)
        fh, busy = try_lock(path)
    try:
        yield waited
    finally:
        if fh is not None:
            fh.close()


def _package_root() -> str:
    return os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))


def start_helper(name: str):
    """Start the helper process for the copy ``name`` (a :class:`subprocess.Popen`), or ``None``."""
    if os.environ.get(HELPER_ENV, "1") == "0" or (os.cpu_count() or 1) < 2:
        return None
    exe = sys.executable or ""
    if getattr(sys, "frozen", False) or "python" not in os.path.basename(exe).lower():
        return None  # an embedding or frozen application: its executable is no Python to run a module with
    env = dict(os.environ)
    env[HELPER_ENV] = "0"
    # the very package this process runs (not another copy on the helper's path: its engine stamp, and
    # so its cache entries, would differ)
    root = _package_root()
    env["PYTHONPATH"] = os.pathsep.join([root] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    try:
        return subprocess.Popen([sys.executable, "-m", __name__, name], env=env, stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except (OSError, ValueError, subprocess.SubprocessError):
        return None


def stop_helper(proc) -> None:
    """End the helper process if it still runs (its saved cache entries stay valid)."""
    if proc is None:
        return
    try:
        if proc.poll() is None:
            proc.kill()
        proc.wait(timeout=10)
    except Exception:  # pragma: no cover - the helper has ended on its own
        pass


STATS: dict = {}
"""The last :func:`compile_kernel` with a helper: ``copy``, ``done`` (callees this process compiled or
loaded), ``loaded`` (of them, loaded from the disk cache: mostly the helper's work) and the helper's
``returncode`` (after it was stopped)."""


def compile_callees(callees, reverse: bool = False) -> tuple[int, int]:
    """Compile (or load from the disk cache) each ``(dispatcher, signature)``; stops at the first failure.

    Returns ``(done, loaded)``: how many were done, and how many of them came from the disk cache.  A
    failure is no error here: the table of callees (:func:`.outline.table`) compiles what is missing
    and reports it.
    """
    done = loaded = 0
    for disp, sig in (reversed(callees) if reverse else callees):
        if sig in disp.overloads:
            done += 1
            continue
        hits = disp.stats.cache_hits.total()
        try:
            disp.compile(sig)
        except Exception:
            break
        done += 1
        loaded += disp.stats.cache_hits.total() > hits
    return done, loaded


_STARTED: dict = {}  # copy name -> (helper process, its callees), from prestart() until compile_kernel()
_STARTED_LOCK = threading.Lock()  # (runs on several threads start one helper per copy)


def prestart(fn, sig, name: str) -> None:
    """Start the helper for the copy ``name`` now if it is not cached yet (before the system's functions
    compile, so that the helper has a head start); :func:`compile_kernel` then uses it."""
    with _STARTED_LOCK:
        if name in _STARTED:
            return
        try:
            callees = _callees(name) if is_cached(fn, sig) is False else None
            # (one helper per copy on the machine: another process's is already on it)
            proc = start_helper(name) if callees and not lock_busy(lock_path(name, "helper")) else None
        except Exception:  # the helper is an optimisation only: without it the compile is the same
            proc = None
        if proc is not None:
            _STARTED[name] = (proc, callees)


def compile_kernel(fn, sig, name: str) -> None:
    """``fn.compile(sig)`` of a kernel copy, with the helper process when the copy is not cached yet.

    Under the copy's machine-wide lock (:func:`machine_lock`): a process that finds another one compiling
    the same copy waits for it and then loads the copy from the disk cache.
    """
    with machine_lock(name):
        prestart(fn, sig, name)
        with _STARTED_LOCK:
            proc, callees = _STARTED.pop(name, (None, None))
        try:
            fn.compile(sig)
            if proc is not None:
                done, loaded = compile_callees(callees)
                STATS.clear()
                STATS.update(copy=name, done=done, loaded=loaded)
        finally:
            stop_helper(proc)
            if proc is not None:
                STATS["returncode"] = proc.returncode


def main(argv=None) -> int:
    """The helper process: compile the table of callees of one copy from the last, then the batch kernel."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        return 2
    from .loop import batch_core

    callees = _callees(args[0])
    if not callees:
        return 1
    _held, busy = try_lock(lock_path(args[0], "helper"))  # (held until this process ends)
    if busy:
        return 3  # another process's helper compiles this copy already
    with kernel_opt_level():
        # first what the kernel's typing in the other process meets later (its largest linked callees), then
        # the table from its end
        compile_callees(_linked(args[0]))
        if compile_callees(callees, reverse=True)[0] == len(callees):
            try:  # the first batch's kernel too, while this process is here (~1 s)
                batch_core.compile(BATCH_SIG)
            except Exception:
                pass
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
