"""Small validators shared by the modules that check user input (each raises ConfigError naming the field)."""

from __future__ import annotations

import math

from .errors import ConfigError


def finite_float(value, field: str) -> float:
    """``value`` as a finite float, or :class:`ConfigError` naming ``field``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(field, f"must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ConfigError(field, f"must be finite, got {v!r}")
    return v
