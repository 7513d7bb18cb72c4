"""The kernel's large callees, called at their addresses instead of linked into ``simulate_core``.

numba links the LLVM module of every function a kernel calls into the kernel's own module and has LLVM
optimise and compile the whole again when the kernel is finished: each large callee was compiled twice,
once on its own (cached, used by nobody) and once more inside ``simulate_core``, whose own compile was
the serial ~10 s of a cold start (docs/engines.md, "Compile time").  The callees named here are called
through a table of addresses instead (:func:`.primitives.slot_call`: numba's calling convention, the
same arguments, results and error propagation as a direct call), so ``simulate_core``'s module holds
its own code only, each callee is compiled once, and the compile helper process (:mod:`.precompile`)
compiles them while this process compiles the kernel.

Each entry is a slot of the table, with the exact signature its function is compiled for; the table
of a kernel copy (:data:`.loop.OUTLINED`) holds the jit entry addresses of those compiled overloads
(:func:`table`), and the kernels take its address as their first argument.  The same arithmetic runs
as when they were linked (no fast-math flag reaches across a call; tools/digests.py identical).
"""

from __future__ import annotations

import numpy as np
from numba import types

from .primitives import slot_call

F8, I8, B1 = types.float64, types.int64, types.boolean
C1 = types.Array(F8, 1, "C")
C2 = types.Array(F8, 2, "C")
N1 = types.Array(I8, 1, "C")

#: ``dense_prepare`` (kernel.DENSE_PREPARE[gen]): ``(ok, t_stage)``
DENSE_PREPARE_SIG = types.Tuple((B1, F8))(I8, I8, I8, C1, I8, F8, F8, C1, C1, C2, C2, C1, C2, I8, C2, C1)
#: ``crossing._locate`` (its first argument the table, for its call of ``_track``)
LOCATE_SIG = types.Tuple((I8, F8, F8, I8, F8, F8, F8))(
    I8, I8, I8, B1, I8, F8, F8, C1, C2, I8, C1, I8, I8, I8, I8, F8, F8, F8, F8, C1, C1, C2, C1, C1, C1, I8, C1, C2,
    N1, I8, F8, F8, B1, F8, F8, C1, C1, N1)
#: ``events._track``: ``(peak_y, peak_u, settle_t)``
TRACK_SIG = types.UniTuple(F8, 3)(I8, I8, B1, I8, F8, F8, C1, C2, I8, C1, I8, C1, C1, C1, I8, F8, F8, B1, F8, F8, C1)
#: ``kernel.select_initial_step``: ``(h_abs, ok)``
INITIAL_STEP_SIG = types.Tuple((F8, B1))(I8, I8, I8, C1, F8, C1, F8, F8, C1, I8, F8, C1, C1, C1)
#: ``events._lazy_calibrate``: ``(rs, ru)``
LAZY_CALIBRATE_SIG = types.UniTuple(F8, 2)(I8, I8, B1, F8, F8, C1, C2, C1, C1, C1, C1, I8, I8, I8, I8, F8, F8)

#: ``step_impl`` (kernel.STEP_IMPL[gen]), linked into the kernel: ``(code, t_new, h_abs, h, n_eval)``
STEP_SIG = types.Tuple((I8, F8, F8, F8, I8))(I8, I8, I8, C1, I8, F8, C1, C1, F8, F8, F8, F8, C1, F8, C2, C1, C1, C1,
                                              C1, I8, C2, C1, C1)
#: ``crossing._first_event`` as the kernel calls it (linked; ``dense`` the literal ``True``)
FIRST_EVENT_SIG = types.Tuple((I8, I8, F8, F8, B1))(I8, I8, I8, F8, F8, C1, C2, I8, C1, I8, C1, C1, F8, F8, I8, I8,
                                                    types.BooleanLiteral(True))
#: ``dense_rows`` (kernel.DENSE_ROWS[gen]), linked: the quadrature states' rows of the dense output at a switch
DENSE_ROWS_SIG = types.none(I8, F8, C1, C1, C2, C2, I8, C2, I8, I8)
LINKED_SIGNATURES = (STEP_SIG, FIRST_EVENT_SIG, DENSE_ROWS_SIG)
"""The signatures at which ``simulate_core`` calls its largest *linked* callees (inlined by LLVM; as calls at
an address the step and the event search cost a Lorenz run ~8 %: docs/engines.md, "Compile time").  Not in
the table; the compile helper compiles them first (:data:`.loop.LINKED`), so that the kernel's compile finds
them in the disk cache when its typing reaches them."""

SIGNATURES = (DENSE_PREPARE_SIG, LOCATE_SIG, TRACK_SIG, INITIAL_STEP_SIG, LAZY_CALIBRATE_SIG)
"""The table's slots in order: the signature each slot's function is compiled for."""

DENSE_PREPARE_AT, LOCATE_AT, TRACK_AT, INITIAL_STEP_AT, LAZY_CALIBRATE_AT = (
    slot_call(k, sig.return_type, sig.args) for k, sig in enumerate(SIGNATURES))
"""The calls ``CALL(table_address, *args)`` of the slots (what the kernels write instead of the functions)."""


def entry_address(disp, sig) -> int:
    """The jit entry address of ``disp`` compiled for ``sig`` (compiled, or loaded from the disk cache, now).

    The caller keeps ``disp`` alive (the engine's functions live as long as their modules)."""
    disp.compile(sig.args)
    cres = disp.overloads[sig.args]
    if cres.signature.return_type != sig.return_type:  # (a callee changed without its slot: never call it)
        raise TypeError(f"{disp.__name__} returns {cres.signature.return_type}, its slot says {sig.return_type}")
    addr = cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name)
    if not addr:  # pragma: no cover - numba always provides it
        raise RuntimeError(f"no address for the compiled {disp.__name__}")
    return int(addr)


def table(dispatchers) -> np.ndarray:
    """The table of a kernel copy: the addresses of ``dispatchers`` (one per slot, in slot order) compiled
    for their slots' signatures.  The caller keeps the array alive while a kernel may use it."""
    if len(dispatchers) != len(SIGNATURES):
        raise ValueError("one function per slot")
    return np.array([entry_address(d, s) for d, s in zip(dispatchers, SIGNATURES)], dtype=np.int64)
