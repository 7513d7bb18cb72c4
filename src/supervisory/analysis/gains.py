"""Class-K gains ``γ`` and the generalised norm ``S`` of eq. (2) of the paper.

* :class:`Gain` (any callable, numeric inverse), :class:`PowerGain` and :class:`LinearGain`;
* :class:`SNorm`, ``S[d, t0, t] = a ∫ ω(|d(τ)|) dτ + b ess sup |d|`` with ``a, b >= 0``,
  ``a + b > 0`` (eqs. (2), (3));
* :func:`lure_gain`: the common gain of Section 5.1 for a family of Lur'e observer modes and
  the norm it acts on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from ..errors import ConfigError
from ._common import _brentq, _pos_float, _spd_eigs

__all__ = [
    "Gain",
    "LinearGain",
    "PowerGain",
    "SNorm",
    "lure_gain",
]


@dataclass(frozen=True, init=False)
class Gain:
    """A class-K gain ``γ(s)`` (any callable, increasing, ``γ(0) = 0``).

    Parameters
    ----------
    func
        ``func(s) -> float``.
    name
        Label used in reports.
    """

    func: Callable[[float], float] | None = field(repr=False, compare=False)
    name: str

    def __init__(self, func: Callable[[float], float], name: str = "γ"):
        if not callable(func):
            raise ConfigError("gain.func", f"must be a callable gamma(s), got {type(func).__name__}")
        object.__setattr__(self, "func", func)
        object.__setattr__(self, "name", str(name))

    def __call__(self, s):
        if np.ndim(s):
            return np.array([self(v) for v in np.ravel(s)]).reshape(np.shape(s))
        return float(self.func(float(s)))

    def inverse(self, value: float) -> float:
        """``γ^{-1}(value)`` by root finding."""
        value = float(value)
        if value <= 0.0:
            return 0.0
        hi = 1.0
        while self(hi) < value:
            hi *= 2.0
            if hi > 1e300:
                raise ConfigError("gain", f"gamma never reaches {value}")
        return float(_brentq(lambda u: self(u) - value, 0.0, hi))


@dataclass(frozen=True, init=False)
class PowerGain(Gain):
    """``γ(s) = coefficient · s^power`` (``coefficient >= 0``, ``power > 0``)."""

    coefficient: float
    power: float

    def __init__(self, coefficient: float, power: float = 1.0, name: str = ""):
        c = _pos_float(coefficient, "gain.coefficient", allow_zero=True)
        p = _pos_float(power, "gain.power")
        object.__setattr__(self, "coefficient", c)
        object.__setattr__(self, "power", p)
        object.__setattr__(self, "func", None)
        object.__setattr__(self, "name", str(name) or (f"{c:.4g} s" if p == 1.0 else f"{c:.4g} s^{p:g}"))

    def __call__(self, s):
        return self.coefficient * np.power(np.maximum(s, 0.0), self.power) if np.ndim(s) else (
            self.coefficient * max(float(s), 0.0) ** self.power
        )

    def inverse(self, value: float) -> float:
        if value <= 0.0:
            return 0.0
        if self.coefficient == 0.0:
            return math.inf
        return (float(value) / self.coefficient) ** (1.0 / self.power)


@dataclass(frozen=True, init=False)
class LinearGain(PowerGain):
    """``γ(s) = coefficient · s``."""

    def __init__(self, coefficient: float, name: str = ""):
        super().__init__(coefficient, 1.0, name)


def _identity(r: float) -> float:
    return r


def _square(r: float) -> float:
    return r * r


@dataclass(frozen=True)
class SNorm:
    """The generalised norm of eq. (2), with ``a, b`` and ``ω`` as in eq. (3).

    ``S[d, t0, t] = a ∫_{t0}^{t} ω(|d(τ)|) dτ + b ess sup_{[t0, t)} |d|``,
    ``a, b >= 0``, ``a + b > 0``, ``ω`` of class K; ``|·|`` is the Euclidean norm.

    Parameters
    ----------
    a, b
        Weights of the integral and of the sup part.
    omega
        ``ω``; the identity by default.  :meth:`l2` uses ``ω(r) = r²``.
    name
        Label used in reports.

    Notes
    -----
    *Integral*: for one interval, ``scipy.integrate.quad`` (adaptive
    Gauss–Kronrod, ``epsrel = 1e-10``); for cumulative values at many times, the
    quadrature ODE ``I' = ω(|d(τ)|)`` integrated by DOP853 (``rtol = 1e-10``,
    ``atol = 1e-13``) and read at the requested times — exact to that tolerance
    for piecewise smooth ``d`` (give the discontinuity times as evaluation times).

    *Ess sup*: sampled.  ``|d|`` is evaluated at ``sup_points`` equally spaced
    points of each interval and, when the function is continuous, the largest
    sample is refined by bounded scalar maximisation on its neighbourhood.  For a
    continuous ``d`` this is the sup (= ess sup) to about 1e-10; for a
    discontinuous ``d`` it is a sampled value that can miss short spikes (it is
    then a lower estimate of the sup, and the ess sup ignores null sets which
    sampling cannot see).  Pass more ``sup_points`` for rough signals.
    """

    a: float = 0.0
    b: float = 1.0
    omega: Callable[[float], float] = field(default=_identity, repr=False, compare=False)
    name: str = "sup"

    def __post_init__(self):
        a = _pos_float(self.a, "norm.a", allow_zero=True)
        b = _pos_float(self.b, "norm.b", allow_zero=True)
        if a + b <= 0.0:
            raise ConfigError("norm", "needs a + b > 0 (eq. (3) of the paper)")
        if not callable(self.omega):
            raise ConfigError("norm.omega", "must be a callable class-K function")
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)

    @staticmethod
    def sup() -> "SNorm":
        """``S = ess sup |d|`` (``a = 0``, ``b = 1``)."""
        return SNorm(0.0, 1.0, _identity, "sup")

    @staticmethod
    def l2() -> "SNorm":
        """``S = ∫ |d|² dτ`` (``a = 1``, ``b = 0``, ``ω(r) = r²``): the square of the L2 norm."""
        return SNorm(1.0, 0.0, _square, "l2sq")

    def evaluate(self, d: Callable[[float], Any] | None, t0: float, t: float, *,
                 sup_points: int = 2001) -> float:
        """``S[d, t0, t]`` for a disturbance function ``d(τ)`` (``None`` = zero)."""
        vals = self.cumulative(d, np.array([float(t0), float(t)]), sup_points=sup_points)
        return float(vals[-1])

    def cumulative(self, d: Callable[[float], Any] | None, times, *, sup_points: int = 9) -> np.ndarray:
        """``S[d, times[0], times[k]]`` for every ``k`` (``times`` increasing).

        Parameters
        ----------
        d
            Disturbance ``d(τ) -> array`` (or scalar); ``None`` means ``d ≡ 0``.
        times
            Increasing evaluation times.
        sup_points
            Samples of ``|d|`` per interval for the ess sup (refined, see the class notes).
        """
        from scipy.integrate import quad
        from scipy.optimize import minimize_scalar

        ts = np.asarray(times, dtype=float)
        if ts.ndim != 1 or ts.size == 0 or np.any(np.diff(ts) < 0) or not np.all(np.isfinite(ts)):
            raise ConfigError("times", "must be a non-empty increasing array of finite times")
        out = np.zeros(ts.size)
        if d is None:
            return out

        def nd(tau: float) -> float:
            return float(np.linalg.norm(np.atleast_1d(np.asarray(d(tau), dtype=float))))

        n = max(int(sup_points), 2)
        if self.a > 0.0:
            span = ts[-1] - ts[0]
            if span > 0.0:
                if ts.size == 2:
                    val, _ = quad(lambda tau: self.omega(nd(tau)), ts[0], ts[1], epsabs=1e-12, epsrel=1e-10,
                                  limit=500)
                    integ = np.array([0.0, val])
                else:
                    # cumulative quadrature of ω(|d|) as the ODE I' = ω(|d(τ)|) (adaptive DOP853,
                    # dense in time): far fewer evaluations of d than one quad per interval
                    from scipy.integrate import solve_ivp

                    sol = solve_ivp(lambda tau, y: [self.omega(nd(tau))], (ts[0], ts[-1]), [0.0],
                                    method="DOP853", t_eval=ts, rtol=1e-10, atol=1e-13)
                    if not sol.success:
                        raise ConfigError("disturbance", f"quadrature of ω(|d|) failed: {sol.message}")
                    integ = sol.y[0]
                out += self.a * integ
        if self.b > 0.0:
            sup = 0.0
            sups = np.zeros(ts.size)
            for k in range(1, ts.size):
                lo, hi = ts[k - 1], ts[k]
                if hi > lo:
                    grid = np.linspace(lo, hi, n)
                    # for a continuous d the sup over [lo, hi) is the max over [lo, hi]
                    v = np.array([nd(g) for g in grid])
                    j = int(np.argmax(v))
                    best = float(v[j])
                    if best >= sup:  # only a new maximum needs refining
                        a_, b_ = grid[max(j - 1, 0)], grid[min(j + 1, n - 1)]
                        res = minimize_scalar(lambda tau: -nd(tau), bounds=(a_, b_), method="bounded",
                                              options=dict(xatol=1e-12 * max(1.0, abs(hi))))
                        if res.success and -res.fun > best:
                            best = float(-res.fun)
                    sup = max(sup, best)
                sups[k] = sup
            out += self.b * sups
        return out


def lure_gain(Ps: Sequence, alphas: Sequence[float], B, *, norm: str = "l2") -> tuple[Gain, SNorm]:
    """The common gain ``γ`` of Section 5.1 for the family ``(P_i, α_i)`` and the norm it acts on.

    With ``V = eᵀ P e`` and ``Gᵀ P + P G ≤ -α P``, Young's inequality gives
    ``V' ≤ -(α/2) V + (2 ϑ(P)² ϑ(B)² / (α λmin(P))) |d|²`` and hence
    ``|e(t)| ≤ sqrt(2κ) |e0| e^{-α t/4} + 2 ρ ϑ(B) (∫_0^t |d|²)^{1/2}`` with
    ``ρ = max_i ϑ(P_i)/(sqrt(α_i) λmin(P_i))``: the paper's
    ``γ(s) = 2 ρ ϑmax(B) s`` acting on the L2 norm of ``d``.

    Parameters
    ----------
    Ps, alphas
        The Lyapunov matrices and rates of the modes.
    B
        Disturbance input matrix.
    norm
        ``"l2"`` (the paper's): returns ``γ(S) = 2 ρ ϑ(B) S^{1/2}`` with
        ``S = ∫|d|²`` (eq. (2) with ``a = 1, b = 0, ω(r) = r²``).
        ``"sup"``: returns ``γ(S) = 2 max_i ϑ(P_i)/(α_i λmin(P_i)) ϑ(B) S`` with
        ``S = ess sup |d|`` (from ``W = sqrt(V)``, ``W' ≤ -(α/2) W + ϑ(P) ϑ(B) |d| /
        sqrt(λmin)``); the Section 5.1 ``β`` is valid with it too since
        ``sqrt(2κ) e^{-α t/4} ≥ sqrt(κ) e^{-α t/2}``.

    Returns
    -------
    (Gain, SNorm)
    """
    Ps = list(Ps)
    alphas = list(alphas)
    if not Ps or len(Ps) != len(alphas):
        raise ConfigError("lure_gain", "needs one alpha per P (and at least one)")
    Bm = np.atleast_2d(np.asarray(B, dtype=float))
    if Bm.shape[0] == 1 and Bm.shape[1] > 1:
        Bm = Bm.T
    theta_B = float(np.linalg.svd(Bm, compute_uv=False)[0])
    rho = 0.0
    rho_sup = 0.0
    for i, (P, a) in enumerate(zip(Ps, alphas)):
        lo, _ = _spd_eigs(P, f"Ps[{i}]")
        a = _pos_float(a, f"alphas[{i}]")
        theta = float(np.linalg.svd(np.asarray(P, dtype=float), compute_uv=False)[0])
        rho = max(rho, theta / (math.sqrt(a) * lo))
        rho_sup = max(rho_sup, theta / (a * lo))
    if norm == "l2":
        c = 2.0 * rho * theta_B
        return PowerGain(c, 0.5, name=f"2ρϑ(B)·S^1/2 = {c:.4g}·S^1/2"), SNorm.l2()
    if norm == "sup":
        c = 2.0 * rho_sup * theta_B
        return LinearGain(c, name=f"{c:.4g}·S"), SNorm.sup()
    raise ConfigError("norm", f"must be 'l2' or 'sup', got {norm!r}")
