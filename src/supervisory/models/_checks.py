"""Validation of matrices and python-control systems for the declarative modes (ConfigError naming the field)."""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError


def _refuse_complex(value, field: str) -> None:
    """A complex array or number is an error (numpy would drop its imaginary part with only a warning)."""
    if isinstance(value, complex) or (isinstance(value, np.ndarray) and np.iscomplexobj(value)):
        raise ConfigError(field, "must be real: a complex matrix has no meaning here (its imaginary part would be "
                                 "dropped)")


def matrix(value, field: str, shape: tuple[int | None, int | None] | None = None, *,
           what: str = "") -> np.ndarray:
    """``value`` as a finite 2-D float array (a 1-D one is a row when ``shape[0] == 1``... see below).

    ``shape``: the expected ``(rows, cols)`` (``None`` = any).  A scalar is a 1×1 matrix; a 1-D sequence
    is a single row if the expected row count is 1, else a single column if the expected column count is 1.
    """
    if isinstance(value, (str, bytes, bool)) or value is None:
        raise ConfigError(field, f"must be a matrix of numbers, got {value!r}")
    _refuse_complex(value, field)
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError):  # (an int beyond a double: OverflowError)
        raise ConfigError(field, "must be a matrix of numbers (nested lists of equal length)") from None
    if a.ndim == 0:
        a = a.reshape(1, 1)
    elif a.ndim == 1:
        if shape is not None and shape[0] == 1:
            a = a.reshape(1, -1)
        elif shape is not None and shape[1] == 1:
            a = a.reshape(-1, 1)
        else:
            a = a.reshape(1, -1) if a.size else a.reshape(0, 0)
    if a.ndim != 2:
        raise ConfigError(field, f"must be a 2-D matrix, got an array of {a.ndim} dimensions")
    if shape is not None:
        exp = tuple("any" if s is None else s for s in shape)
        if any(s is not None and s != g for s, g in zip(shape, a.shape)):
            raise ConfigError(field, f"must have shape ({exp[0]}, {exp[1]}){' ' + what if what else ''}, "
                                     f"got {a.shape}")
    bad = np.argwhere(~np.isfinite(a))
    if bad.size:
        i, j = bad[0]
        raise ConfigError(f"{field}[{i}, {j}]", f"must be finite, got {a[i, j]}")
    a.setflags(write=False)
    return a


def vector(value, field: str, n: int) -> np.ndarray:
    """``value`` as a finite float vector of length ``n`` (a number is broadcast)."""
    if isinstance(value, (str, bytes, bool)) or value is None:
        raise ConfigError(field, f"must be a vector of {n} numbers, got {value!r}")
    _refuse_complex(value, field)
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError):  # (an int beyond a double: OverflowError)
        raise ConfigError(field, f"must be a vector of {n} numbers") from None
    if a.ndim == 0:
        a = np.full(n, float(a))
    a = a.reshape(-1) if a.ndim == 2 and 1 in a.shape else a
    if a.ndim != 1 or a.shape[0] != n:
        raise ConfigError(field, f"must have shape ({n},), got {a.shape}")
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise ConfigError(f"{field}[{bad[0]}]", f"must be finite, got {a[bad[0]]}")
    a.setflags(write=False)
    return a


def control_module():
    """python-control, imported on first use."""
    import control

    return control


def is_control_system(obj) -> bool:
    """Whether ``obj`` is a python-control system (without importing python-control if it was never imported)."""
    import sys

    ct = sys.modules.get("control")
    return ct is not None and isinstance(obj, ct.InputOutputSystem)


def continuous(sys_, field: str) -> None:
    """Refuse a discrete-time python-control system."""
    dt = getattr(sys_, "dt", 0)
    if dt is not None and dt is not False and not (isinstance(dt, (int, float)) and dt == 0):
        raise ConfigError(field, f"is a discrete-time system (dt = {dt!r}); only continuous-time systems "
                                 f"(dt = 0) are supported: convert it (e.g. control.d2c) or model it continuous")


def state_space(sys_, field: str):
    """``(A, B, C, D)`` of a continuous python-control ``StateSpace`` or ``TransferFunction``."""
    ct = control_module()
    continuous(sys_, field)
    if isinstance(sys_, ct.TransferFunction):
        try:
            sys_ = ct.ss(sys_)
        except Exception as exc:  # improper transfer functions and the like
            hint = ""
            if type(exc).__name__ == "ControlMIMONotImplemented":  # python-control realises MIMO ones with slycot
                hint = "; a MIMO transfer function needs slycot: pip install 'supervisory[mimo]' (or slycot)"
            raise ConfigError(field, f"cannot be converted to state space ({type(exc).__name__}: {exc}){hint}") from None
    if not isinstance(sys_, ct.StateSpace):
        raise ConfigError(field, f"must be a control.StateSpace or control.TransferFunction, got "
                                 f"{type(sys_).__name__}")
    A = matrix(sys_.A, f"{field}.A") if sys_.nstates else np.zeros((0, 0))
    B = np.asarray(sys_.B, dtype=float).reshape(sys_.nstates, sys_.ninputs)
    C = np.asarray(sys_.C, dtype=float).reshape(sys_.noutputs, sys_.nstates)
    D = np.asarray(sys_.D, dtype=float).reshape(sys_.noutputs, sys_.ninputs)
    for nm, M in (("B", B), ("C", C), ("D", D)):
        if M.size and not np.all(np.isfinite(M)):
            i, j = np.argwhere(~np.isfinite(M))[0]
            raise ConfigError(f"{field}.{nm}[{i}, {j}]", f"must be finite, got {M[i, j]}")
    return A, B, C, D
