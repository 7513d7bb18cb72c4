"""Private helpers of the analysis modules: number checks, the root finder, SPD eigenvalues."""

from __future__ import annotations

import numpy as np

from .._validate import finite_float
from ..errors import ConfigError

_XTOL = 1e-15


def _pos_float(value, field_name: str, *, allow_zero: bool = False) -> float:
    v = finite_float(value, field_name)
    if v < 0.0 or (v == 0.0 and not allow_zero):
        raise ConfigError(field_name, f"must be {'>= 0' if allow_zero else '> 0'}, got {v}")
    return v


def _brentq(f, lo, hi):
    from scipy.optimize import brentq

    return brentq(f, lo, hi, xtol=_XTOL, rtol=4 * np.finfo(float).eps, maxiter=500)


def _spd_eigs(P, field_name: str) -> tuple[float, float]:
    try:
        A = np.asarray(P, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(field_name, "must be a real square matrix") from None
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise ConfigError(field_name, f"must be a square matrix, got shape {A.shape}")
    if not np.all(np.isfinite(A)):
        raise ConfigError(field_name, "has non-finite entries")
    scale = max(1.0, float(np.max(np.abs(A))))
    if np.max(np.abs(A - A.T)) > 1e-10 * scale:
        raise ConfigError(field_name, "must be symmetric")
    w = np.linalg.eigvalsh(0.5 * (A + A.T))
    if w[0] <= 1e-14 * scale:
        raise ConfigError(field_name, f"must be positive definite, smallest eigenvalue {w[0]:.3g}")
    return float(w[0]), float(w[-1])
