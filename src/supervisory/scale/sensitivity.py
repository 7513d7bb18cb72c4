"""Is a metric well defined?  Its spread under perturbations of the initial state at the ulp level.

A switched run that chatters on a threshold (the Lorenz supervisor near
``Δ_1``) can be *ill-conditioned*: moving the initial state by a few units in
the last place moves the switching pattern, and a functional averaged over it
(``J_a`` over the last tenth) by a few per cent.  No tolerance cures that: a
double-precision integration commits errors of that size in its very first
step.  What *is* well defined, and converges with the tolerance, is the
distribution of the metric over such perturbations.  This module computes it:
:func:`perturbation_ensemble` runs ``n`` simulations from ``x0`` and from
``x0 + eps·max|x0|·ξ_k`` (``ξ_k`` standard normal, fixed seed) on the batch
engine and returns, per metric, the median, the 10–90 % band and the range.

The reproduction of the paper's Tables 1–2 reports the median of such an
ensemble for its sensitive (supervisory) cells (docs/lorenz.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from .._validate import int_at_least
from ..errors import ConfigError
from ..core.system import SwitchedSystem

__all__ = ["DEFAULT_EPS", "DEFAULT_SEED", "perturbed_states", "MetricSpread", "Ensemble",
           "perturbation_ensemble"]

#: Relative size of the perturbations (a few units in the last place of ``max|x0|``).
DEFAULT_EPS = 1e-15
DEFAULT_SEED = 20261213


def perturbed_states(x0, n: int, eps: float = DEFAULT_EPS, seed: int = DEFAULT_SEED) -> np.ndarray:
    """``n`` initial states: ``x0`` itself (row 0), then ``x0 + eps·max|x0|·ξ_k``.

    Parameters
    ----------
    x0 : array_like, shape (d,)
    n : int
        Number of states (``>= 1``).
    eps : float
        Relative size of the perturbation (``>= 0``); the scale is ``max|x0|``
        (or 1 when ``x0 = 0``), so zero components are perturbed as well.
    seed : int
        Seed of ``numpy.random.default_rng`` (the ensemble is reproducible).

    Returns
    -------
    ndarray, shape (n, d)
    """
    x = np.asarray(x0, dtype=float)
    if x.ndim != 1 or x.size == 0 or not np.all(np.isfinite(x)):
        raise ConfigError("x0", f"must be a finite 1-D array, got {x0!r}")
    n = int_at_least(n, "n", 1)
    if not (isinstance(eps, (int, float)) and math.isfinite(eps) and eps >= 0.0):
        raise ConfigError("eps", f"must be a finite number >= 0, got {eps!r}")
    scale = float(np.max(np.abs(x))) or 1.0
    xi = np.random.default_rng(seed).standard_normal((n, x.size))
    xi[0] = 0.0
    return x + (eps * scale) * xi


@dataclass(frozen=True)
class MetricSpread:
    """How one metric is distributed over the ensemble.

    Attributes
    ----------
    nominal
        The value from ``x0`` itself.
    median, q10, q90, min, max
        Statistics over all members (``x0`` included).
    """

    nominal: float
    median: float
    q10: float
    q90: float
    min: float
    max: float

    @property
    def relative_spread(self) -> float:
        """``(max - min) / |median|`` (0 when all members agree; ``inf`` for a zero median with spread)."""
        width = self.max - self.min
        if width == 0.0:
            return 0.0
        return width / abs(self.median) if self.median != 0.0 else math.inf

    def to_json(self) -> dict[str, float]:
        return {"nominal": self.nominal, "median": self.median, "q10": self.q10, "q90": self.q90,
                "min": self.min, "max": self.max, "relative_spread": self.relative_spread}


@dataclass(frozen=True)
class Ensemble:
    """Result of :func:`perturbation_ensemble`.

    Attributes
    ----------
    x0s
        The initial states (row 0 is ``x0``).
    eps, seed, engine
        How the ensemble was made.
    metrics
        Metric name → per-member values, shape ``(n,)``.
    n_switches, status
        Per member.
    spread
        Metric name → :class:`MetricSpread`.
    """

    x0s: np.ndarray
    eps: float
    seed: int
    engine: str
    metrics: Mapping[str, np.ndarray]
    n_switches: np.ndarray
    status: tuple[str, ...]
    spread: Mapping[str, MetricSpread]

    @property
    def n(self) -> int:
        return int(self.x0s.shape[0])

    @property
    def all_completed(self) -> bool:
        return all(s == "completed" for s in self.status)

    def to_json(self) -> dict[str, Any]:
        return {"n": self.n, "eps": self.eps, "seed": self.seed, "engine": self.engine,
                "all_completed": self.all_completed,
                "spread": {k: v.to_json() for k, v in self.spread.items()}}


def _spread(values: np.ndarray) -> MetricSpread:
    v = np.asarray(values, dtype=float)
    with np.errstate(invalid="ignore"):  # metrics may be inf (min_gap without switches)
        q10, med, q90 = np.quantile(v, [0.1, 0.5, 0.9])
    return MetricSpread(float(v[0]), float(med), float(q10), float(q90), float(v.min()), float(v.max()))


def perturbation_ensemble(
    system: SwitchedSystem,
    supervisor,
    x0,
    t_span,
    *,
    n: int = 64,
    eps: float = DEFAULT_EPS,
    seed: int = DEFAULT_SEED,
    engine: str = "numba",
    workers: int | None = None,
    **options: Any,
) -> Ensemble:
    """Run ``n`` simulations from ``x0`` and ulp-level perturbations of it.

    Parameters
    ----------
    system, supervisor, x0, t_span
        As for :func:`supervisory.simulate`.
    n, eps, seed
        Ensemble size, relative perturbation and seed (:func:`perturbed_states`).
    engine, workers
        Passed to :func:`supervisory.simulate_batch` (default the compiled engine
        on all cores).
    **options
        Integration options (``method``, ``rtol``, ``atol``, ...).

    Returns
    -------
    Ensemble
        Per-member metrics and their :class:`MetricSpread`.
    """
    from .batch import simulate_batch

    X = perturbed_states(x0, n, eps, seed)
    batch = simulate_batch(system, supervisor, X, t_span, engine=engine, workers=workers, **options)
    mets = {k: np.asarray(v, dtype=float) for k, v in batch.metrics.items()}
    spread = {k: _spread(v) for k, v in mets.items()}
    return Ensemble(X, float(eps), int(seed), engine, mets, np.asarray(batch.n_switches),
                    tuple(str(s) for s in batch.status), spread)
