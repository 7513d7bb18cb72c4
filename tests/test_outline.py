"""The kernel's callees at their addresses (engine/numba/outline.py): the calls, the table, the guards."""

from __future__ import annotations

import numba as nb
import numpy as np
import pytest
from numba import types

from supervisory.engine.numba import crossing, loop, outline
from supervisory.engine.numba.primitives import slot_call


@nb.njit(cache=False)
def _double(x):
    if x < 0.0:
        raise ValueError("negative")
    return 2.0 * x


@nb.njit(cache=False)
def _fill(a, v):
    a[:] = v


_DOUBLE_AT = slot_call(1, types.float64, (types.float64,))
_FILL_AT = slot_call(0, types.none, (types.Array(types.float64, 1, "C"), types.float64))


@nb.njit(cache=False)
def _caller(fns, x, a):
    _FILL_AT(fns, a, x)  # (an int64 x converted to the formal float64 as in a direct call)
    return _DOUBLE_AT(fns, a[0])


def test_a_call_at_a_table_address_is_a_call():
    tab = outline_table = np.array([outline.entry_address(_fill, types.none(types.Array(types.float64, 1, "C"),
                                                                              types.float64)),
                                    outline.entry_address(_double, types.float64(types.float64))], np.int64)
    a = np.zeros(3)
    assert _caller(int(tab.ctypes.data), 3, a) == 6.0
    assert a.tolist() == [3.0, 3.0, 3.0]
    with pytest.raises(ValueError, match="negative"):  # the callee's exception reaches the caller
        _caller(int(outline_table.ctypes.data), -1.0, a)


def test_a_slot_whose_function_returns_another_type_is_refused():
    with pytest.raises(TypeError, match="its slot says"):
        outline.entry_address(_double, types.int64(types.float64))
    with pytest.raises(ValueError):
        outline.table((_double,))  # one function per slot


def test_the_kernel_calls_its_outlined_callees_only_through_the_table():
    # were simulate_core (or _locate) to call one of them by name again, numba would link its code into the
    # kernel and compile it a second time there (docs/engines.md, "Compile time")
    names = {d.py_func.__name__ for g in (True, False) for d in loop.OUTLINED[g]}
    assert len(names) == len(outline.SIGNATURES)
    for fn in (loop.simulate_core, crossing._locate):
        called = set(fn.py_func.__code__.co_names)
        assert not called & names, called & names


def test_the_tables_are_those_of_each_family():
    from supervisory.engine.numba import kernel

    for g in (True, False):
        fns = loop.OUTLINED[g]
        assert len(fns) == len(outline.SIGNATURES)
        assert fns[0] is kernel.DENSE_PREPARE[g]
        # (linked: as calls at an address they cost a run several per cent)
        assert loop.LINKED[g][0] is kernel.STEP_IMPL[g] and loop.LINKED[g][2] is kernel.DENSE_ROWS[g]


def test_a_family_table_is_built_on_first_use_whatever_compiled_the_kernel(monkeypatch):
    # (a kernel loaded, compiled by another process or stubbed out: the table does not depend on it)
    from supervisory.engine.numba import driver

    monkeypatch.setattr(driver, "_tables", {})
    addr = driver._fns(True)
    tab = driver._tables[True][0]
    assert addr == tab.ctypes.data and len(tab) == len(outline.SIGNATURES) and all(tab != 0)
    assert driver._fns(True) == addr  # built once
    assert driver._fns("expm") != 0  # (the expm loop reads no table; it gets an allocated one all the same)
