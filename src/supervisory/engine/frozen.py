"""What numba freezes into compiled code, and whether it has changed since.

numba compiles the *values* of the globals a function reads and of its closure cells
into the machine code (docs/engines.md, "Globals and closures").  A compiled system is
therefore reused only while those values are what they were at its compile:
:func:`snapshot` records them (recursively into the Python and numba functions they
hold), :meth:`Snapshot.unchanged` compares them with the current ones, cheaply enough
to run on every call (numbers and tuples by value, arrays by content, anything else by
identity).  Module attributes (``np.pi``, ``mymodule.K``) are resolved by numba at
compile time too but are not followed: a module counts as itself.
"""

from __future__ import annotations

import math
import types as pytypes
from dataclasses import dataclass

import numpy as np

from ..core.fingerprint import global_names

_MISSING = object()


def _copy(v):
    """A frozen copy of a value (arrays copied; tuples element by element)."""
    if isinstance(v, np.ndarray):
        return v.copy()
    if type(v) is tuple:
        return tuple(_copy(e) for e in v)
    return v


def _same(a, b) -> bool:
    """Whether ``b`` (current) is the value ``a`` (recorded) that numba froze."""
    if isinstance(a, np.ndarray):
        if not (isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape):
            return False
        if a.dtype.kind in "biuf" and a.tobytes() == b.tobytes():  # the same bits: equal (the cheap check first)
            return True
        return bool(np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"))
    if type(a) is tuple:
        return type(b) is tuple and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, (bool, int, float, complex, np.number, np.bool_)):
        if type(a) is not type(b):
            return False
        if a == b:
            return True
        return isinstance(a, (float, np.floating)) and math.isnan(a) and math.isnan(b)
    if isinstance(a, (str, bytes)) or a is None:
        return type(a) is type(b) and a == b
    return a is b


@dataclass(frozen=True)
class Snapshot:
    """The values numba froze for a set of functions: ``(where, holder, key, value)`` entries."""

    entries: tuple

    def unchanged(self) -> bool:
        """``True`` while every recorded global, closure cell and default still holds its recorded value."""
        for kind, holder, key, value in self.entries:
            if kind == "global":
                cur = holder.get(key, _MISSING)
            elif kind == "cell":
                try:
                    cur = holder.cell_contents
                except ValueError:
                    cur = _MISSING
            else:  # "defaults"
                cur = getattr(holder, key)
            if cur is value:  # the very object recorded (arrays are recorded as copies, so never here)
                continue
            if cur is _MISSING or not _same(value, cur):
                return False
        return True


def _python_function(fn):
    py = getattr(fn, "py_func", None)
    if isinstance(py, pytypes.FunctionType):
        return py
    return fn if isinstance(fn, pytypes.FunctionType) else None


def snapshot(fns) -> Snapshot:
    """The values numba freezes when it compiles the functions ``fns`` (``None`` entries skipped)."""
    entries = []
    seen = set()
    stack = [f for f in fns if f is not None]
    while stack:
        py = _python_function(stack.pop())
        if py is None or id(py) in seen:
            continue
        seen.add(id(py))
        entries.append(("defaults", py, "__defaults__", _copy(py.__defaults__)))
        for cell in py.__closure__ or ():
            try:
                v = cell.cell_contents
            except ValueError:
                continue
            entries.append(("cell", cell, None, _copy(v)))
            if _python_function(v) is not None:
                stack.append(v)
        g = py.__globals__
        for name in sorted(global_names(py.__code__)):
            v = g.get(name, _MISSING)
            if v is _MISSING or isinstance(v, pytypes.ModuleType):
                continue
            entries.append(("global", g, name, _copy(v)))
            if _python_function(v) is not None:
                stack.append(v)
    return Snapshot(tuple(entries))
