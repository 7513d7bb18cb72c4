"""Small validators shared by the modules that check user input (each raises ConfigError naming the field)."""

from __future__ import annotations

import math

import numpy as np

from .errors import ConfigError


def int_at_least(value, field: str, low: int) -> int:
    """``value`` as an ``int >= low`` (bools refused), or :class:`ConfigError` naming ``field``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ConfigError(field, f"must be an integer >= {low}, got {value!r}")
    return int(value)


def finite_float(value, field: str) -> float:
    """``value`` as a finite float, or :class:`ConfigError` naming ``field``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(field, f"must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ConfigError(field, f"must be finite, got {v!r}")
    return v


def times(value, field: str) -> np.ndarray:
    """A 1-D array of finite times (any order; a number is one time), or :class:`ConfigError` naming ``field``."""
    if isinstance(value, (str, bytes)):
        raise ConfigError(field, f"must be times (numbers) or a callable (t0, t1) -> times, got {value!r}")
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(field, "must be times (numbers) or a callable (t0, t1) -> times") from None
    if a.ndim == 0:
        a = a.reshape(1)
    if a.ndim != 1:
        raise ConfigError(field, f"must be a 1-D sequence of times, got shape {a.shape}")
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise ConfigError(f"{field}[{bad[0]}]", f"must be finite, got {a[bad[0]]}")
    return a


def initial_states(x0s, n: int | None, field: str = "x0s") -> np.ndarray:
    """``x0s`` as a finite float array of shape ``(R, n)`` with ``R >= 1``, or :class:`ConfigError` naming the field."""
    try:
        X = np.asarray(x0s, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(field, f"must be an array of numbers of shape (runs, {n})") from None
    if X.ndim != 2 or (n is not None and X.shape[1] != n):
        raise ConfigError(field, f"must have shape (runs, {n}), got {X.shape}")
    if X.shape[0] == 0:
        raise ConfigError(field, "needs at least one initial state")
    bad = np.argwhere(~np.isfinite(X))
    if bad.size:
        i, j = bad[0]
        raise ConfigError(f"{field}[{i}, {j}]", f"must be finite, got {X[i, j]}")
    return X
