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
