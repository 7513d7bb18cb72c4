"""Empirical exponential envelopes of a mode from simulations.

The paper identifies its slow / median / fast observers "in view of the
responses".  :func:`fit_exponential_envelope` makes that quantitative: it runs
one mode (no switching) from many initial states and fits the smallest
exponential envelope ``|y(t)| <= gain · |y(0)| · e^{-rate · t}`` of all sampled
responses.

For a fixed rate ``r`` the smallest gain is
``g(r) = max_k |y_k(t)| e^{r t} / |y_k(0)|`` over all runs ``k`` and samples;
``log g(r)`` is convex (a max of affine functions of ``r``).  One criterion then
picks the pair:

* ``"area"`` (default): minimise the envelope's area ``∫_0^∞ g e^{-r t} dt = g/r``
  (``log g(r) - log r`` is convex: a bounded scalar search is exact);
* ``"rate"``: the rate is given, the gain is ``g(rate)``;
* ``"gain"``: the gain is given, the rate is the largest with ``g(r) <= gain``.

The fit is *not* a certificate: it holds at the sampled times of the sampled
runs only (``safety`` inflates the gain), and samples with ``|y| < floor·|y(0)|``
are ignored (integration noise would otherwise dictate the rate).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from .estimates import ExponentialKL
from ..errors import ConfigError

__all__ = ["EnvelopeFit", "fit_exponential_envelope", "envelope_from_samples"]


@dataclass(frozen=True)
class EnvelopeFit:
    """Result of an envelope fit.

    Attributes
    ----------
    mode
        The mode's name.
    gain, rate
        The envelope ``gain · s · e^{-rate t}`` (``gain`` includes ``safety``).
    criterion, safety, floor
        How it was chosen.
    n_runs, n_points
        Runs and (run, sample) pairs used.
    s0
        ``|y(0)|`` of each run.
    active_run, active_time
        The sample that sets the gain at the chosen rate.
    peak_ratio
        ``max_k sup_t |y_k(t)|/|y_k(0)|``: the observed overshoot (the gain at rate 0).
    area
        ``gain / rate``.
    curve
        ``(rates, gains)`` of ``g(r)`` on a grid, for plotting the trade-off.
    """

    mode: str
    gain: float
    rate: float
    criterion: str
    safety: float
    floor: float
    n_runs: int
    n_points: int
    s0: np.ndarray = field(repr=False)
    active_run: int
    active_time: float
    peak_ratio: float
    area: float
    curve: tuple[np.ndarray, np.ndarray] = field(repr=False)

    def bound(self) -> ExponentialKL:
        """The envelope as an :class:`~supervisory.analysis.estimates.ExponentialKL`."""
        return ExponentialKL(max(self.gain, 1.0), self.rate, name=f"{self.mode} (fit)")

    def summary(self) -> dict[str, Any]:
        return dict(mode=self.mode, gain=self.gain, rate=self.rate, criterion=self.criterion,
                    safety=self.safety, n_runs=self.n_runs, n_points=self.n_points,
                    peak_ratio=self.peak_ratio, area=self.area, active_run=self.active_run,
                    active_time=self.active_time)


def envelope_from_samples(times: Sequence[np.ndarray], norms: Sequence[np.ndarray], *, mode: str = "",
                          criterion: str = "area", rate: float | None = None, gain: float | None = None,
                          safety: float = 1.0, floor: float = 1e-6) -> EnvelopeFit:
    """Fit the envelope to given responses (``times[k]``, ``norms[k] = |y_k(t)|``), see the module notes."""
    from scipy.optimize import brentq, minimize_scalar

    if len(times) != len(norms) or not len(times):
        raise ConfigError("samples", "need as many time arrays as norm arrays, and at least one run")
    if criterion not in ("area", "rate", "gain"):
        raise ConfigError("criterion", f"must be 'area', 'rate' or 'gain', got {criterion!r}")
    safety = float(safety)
    if not safety >= 1.0:
        raise ConfigError("safety", f"must be >= 1, got {safety}")
    T, L, RUN = [], [], []
    s0s = []
    for k, (t, s) in enumerate(zip(times, norms)):
        t = np.asarray(t, float)
        s = np.asarray(s, float)
        if s.size == 0 or not s[0] > 0:
            raise ConfigError(f"norms[{k}]", "needs |y(0)| > 0")
        s0s.append(s[0])
        keep = s >= floor * s[0]
        T.append(t[keep] - t[0])
        L.append(np.log(s[keep] / s[0]))
        RUN.append(np.full(int(keep.sum()), k))
    T = np.concatenate(T)
    L = np.concatenate(L)
    RUN = np.concatenate(RUN)

    def log_g(r):
        return float(np.max(L + r * T))

    peak = math.exp(log_g(0.0))
    tmax = float(np.max(T))
    if tmax <= 0:
        raise ConfigError("samples", "need samples at positive times")
    # above r_hi the envelope is set by the last samples: g grows like e^{r tmax}
    r_hi = max(50.0 / tmax, 1e-6)
    if criterion == "area":
        res = minimize_scalar(lambda lr: log_g(math.exp(lr)) - lr, bounds=(math.log(1e-8), math.log(r_hi)),
                              method="bounded", options=dict(xatol=1e-10))
        r = math.exp(res.x)
    elif criterion == "rate":
        if rate is None or not rate > 0:
            raise ConfigError("rate", "criterion 'rate' needs rate > 0")
        r = float(rate)
    else:
        if gain is None or not gain >= peak:
            raise ConfigError("gain", f"criterion 'gain' needs gain >= the observed overshoot {peak:.6g}")
        lgt = math.log(float(gain))
        if log_g(r_hi) <= lgt:
            r = r_hi
        else:
            r = brentq(lambda x: log_g(x) - lgt, 0.0, r_hi, xtol=1e-12)
    vals = L + r * T
    j = int(np.argmax(vals))
    g = math.exp(float(vals[j])) * safety
    rates = np.linspace(0.0, min(r_hi, 3 * r + 1e-9), 61)
    gains = np.array([math.exp(log_g(x)) for x in rates])
    return EnvelopeFit(mode, g, r, criterion, safety, floor, len(s0s), int(T.size), np.array(s0s), int(RUN[j]),
                       float(T[j]), peak, g / r, (rates, gains))


def fit_exponential_envelope(system, mode: str, x0s, t_span, *, criterion: str = "area",
                             rate: float | None = None, gain: float | None = None, safety: float = 1.0,
                             floor: float = 1e-6, **sim_options) -> EnvelopeFit:
    """Simulate ``mode`` alone from each ``x0`` in ``x0s`` and fit its envelope.

    Parameters
    ----------
    system
        A :class:`~supervisory.SwitchedSystem` (its disturbance is used: pass an
        undisturbed system for the ``β`` part of the estimate).
    mode
        The mode's name.
    x0s
        Initial states (many directions and sizes of ``h(x0)``).
    t_span
        Horizon of each run.
    criterion, rate, gain, safety, floor
        See the module notes.
    **sim_options
        Passed to :func:`~supervisory.simulate` (``rtol``, ``atol``, ``n_samples``, ``t_eval``).
    """
    from ..simulation import simulate
    from ..core.supervisors import FixedMode

    sim_options.setdefault("n_samples", 401)
    times, norms = [], []
    for x0 in x0s:
        r = simulate(system, FixedMode(mode), x0, t_span, **sim_options)
        if r.status.value != "completed":
            raise ConfigError("x0s", f"run from {np.asarray(x0).tolist()} ended with status {r.status.value}")
        times.append(r.t)
        norms.append(r.s)
    return envelope_from_samples(times, norms, mode=mode, criterion=criterion, rate=rate, gain=gain,
                                 safety=safety, floor=floor)
