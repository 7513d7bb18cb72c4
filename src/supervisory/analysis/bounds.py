"""Stability estimates of the paper and a certificate check along simulated runs.

This module turns the modes' state-independent input-to-output stability (SIIOS)
estimates (Definition 2, Assumption 1)

.. math:: |y(t)| \\le \\beta_i(|h(x_0)|, t) + \\gamma(S[d, 0, t])

into the supervisor's design data and its guarantees:

* KL estimates :class:`KLBound` (any callable, numeric inverses) and
  :class:`ExponentialKL` (``β(s, t) = k s e^{-r t}``, closed forms), with
  ``chi(s) = β^{-1}(s, 0)``; :meth:`KLBound.from_lyapunov` gives the form of
  Section 5.1, ``β(s, t) = sqrt(2 λmax(P)/λmin(P)) s e^{-α t/4}``;
* gains :class:`Gain`, :class:`LinearGain`, :class:`PowerGain` and the Section
  5.1 gain :func:`lure_gain`;
* the generalised norm :class:`SNorm` of eq. (2000);
* entry levels from the bounds (:func:`entry_levels`, :func:`partition_from_bounds`);
* dwell-time functions of Remark 1 / Corollary 1, eqs. (5) and (seis), and their
  disturbance-robust variant (:class:`DwellTimeFunction`, callable as ``T(q, s)``,
  so it is a valid ``dwell`` of :class:`~supervisory.DwellTimeSupervisor`);
* the Assumption 2 check with per-interval verdicts (:func:`check_assumption2`);
* the bounds of Theorem 1 (UGSbound) and Theorem 2 (thm2:UGSbound:a)
  (:func:`theorem1_bound`, :func:`theorem2_bound`) and the convergence-time
  estimates of Corollary 1 (eq. 6) and Corollary 3
  (:func:`corollary1_time`, :func:`corollary3_time`);
* :func:`certify`: the applicable bound evaluated along a
  :class:`~supervisory.SimulationResult`, with the margin over time, the
  smallest margin and the violations; :func:`certify_sampled` for many initial
  states.

Nothing here hides a failed hypothesis: :func:`check_assumption2` reports every
failed condition with its reason, and :func:`certify` evaluates the theorem's
bound whether or not Assumption 2 holds, saying in the report whether the
theorem actually guarantees it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .._validate import finite_float
from ..errors import ConfigError
from ..core.partition import Partition

__all__ = [
    "KLBound",
    "ExponentialKL",
    "Gain",
    "LinearGain",
    "PowerGain",
    "lure_gain",
    "SNorm",
    "entry_levels",
    "partition_from_bounds",
    "DwellTimeFunction",
    "IntervalVerdict",
    "Assumption2Report",
    "check_assumption2",
    "sup_gain_at_zero",
    "theorem1_bound",
    "theorem2_bound",
    "ConvergenceEstimate",
    "corollary1_time",
    "corollary3_time",
    "Certificate",
    "certify",
    "SampledCertificate",
    "certify_sampled",
    "first_time_below",
]

_XTOL = 1e-15


def _pos_float(value, field_name: str, *, allow_zero: bool = False) -> float:
    v = finite_float(value, field_name)
    if v < 0.0 or (v == 0.0 and not allow_zero):
        raise ConfigError(field_name, f"must be {'>= 0' if allow_zero else '> 0'}, got {v}")
    return v


def _brentq(f, lo, hi):
    from scipy.optimize import brentq

    return brentq(f, lo, hi, xtol=_XTOL, rtol=4 * np.finfo(float).eps, maxiter=500)


# ---------------------------------------------------------------------------------------------
# KL estimates
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, init=False)
class KLBound:
    """A class-KL estimate ``β(s, t)`` of a mode (Definition 2), with numeric inverses.

    Parameters
    ----------
    func
        ``func(s, t) -> float``: increasing in ``s`` with ``func(0, t) = 0``,
        decreasing to zero in ``t``, and ``func(s, 0) >= s`` (Definition 2).
        It is called with scalars.
    name
        Label used in reports.

    Notes
    -----
    The inverses are computed by bracketing root finding (``scipy.optimize.brentq``,
    ``xtol = 1e-15``), with the bracket grown geometrically until it contains
    the root: :meth:`chi` inverts ``s ↦ β(s, 0)`` on ``[0, s]`` (``β(s, 0) ≥ s``),
    :meth:`time_to` inverts ``t ↦ β(s, t)``.  The function's class-KL properties
    are probed (``func(s, 0) >= s`` at a few points) but cannot be proven here.
    """

    func: Callable[[float, float], float] = field(repr=False, compare=False)
    name: str

    def __init__(self, func: Callable[[float, float], float], name: str = "β"):
        if not callable(func):
            raise ConfigError("bound.func", f"must be a callable beta(s, t), got {type(func).__name__}")
        object.__setattr__(self, "func", func)
        object.__setattr__(self, "name", str(name))
        for s in (1e-3, 1.0, 1e3):
            try:
                v = float(func(s, 0.0))
            except Exception as exc:  # user code
                raise ConfigError("bound.func", f"beta({s:g}, 0) raised {type(exc).__name__}: {exc}") from exc
            if not math.isfinite(v) or v < s * (1.0 - 1e-12):
                raise ConfigError(
                    "bound.func", f"beta(s, 0) must be >= s (Definition 2); beta({s:g}, 0) = {v!r}"
                )

    # -- evaluation -----------------------------------------------------------------------
    def __call__(self, s: float, t: float) -> float:
        """``β(s, t)``."""
        return float(self.func(float(s), float(t)))

    def at0(self, s: float) -> float:
        """``β(s, 0)``: the overshoot bound."""
        return self(s, 0.0)

    @property
    def is_exponential(self) -> bool:
        return False

    # -- inverses -------------------------------------------------------------------------
    def chi(self, s: float) -> float:
        """``χ(s) = β^{-1}(s, 0)``: the largest start whose estimate stays within ``s``."""
        s = float(s)
        if s <= 0.0:
            return 0.0
        if not math.isfinite(s):
            return math.inf
        f = lambda u: self(u, 0.0) - s  # noqa: E731
        if f(s) <= 0.0:  # β(s, 0) = s
            return s
        return float(_brentq(f, 0.0, s))

    def inverse_s(self, value: float, t: float) -> float:
        """The ``s`` with ``β(s, t) = value`` (root finding in ``s``)."""
        value = float(value)
        if value <= 0.0:
            return 0.0
        hi = max(value, 1.0)
        while self(hi, t) < value:
            hi *= 2.0
            if hi > 1e300:
                raise ConfigError("bound", f"beta(., {t}) never reaches {value}")
        return float(_brentq(lambda u: self(u, t) - value, 0.0, hi))

    def time_to(self, s: float, level: float) -> float:
        """The time ``𝒯(s, level)`` for the estimate ``β(s, ·)`` to fall to ``level``.

        ``0`` when ``β(s, 0) <= level``; ``inf`` for ``level <= 0`` (``s > 0``).
        """
        s, level = float(s), float(level)
        if self(s, 0.0) <= level:
            return 0.0
        if level <= 0.0:
            return math.inf
        hi = 1.0
        while self(s, hi) > level:
            hi *= 2.0
            if hi > 1e12:
                raise ConfigError("bound", f"beta({s:g}, t) does not fall to {level:g} (is it class KL?)")
        return float(_brentq(lambda t: self(s, t) - level, 0.0, hi))

    @classmethod
    def from_lyapunov(cls, P, alpha: float, name: str = "") -> "ExponentialKL":
        """The Section 5.1 estimate from a quadratic Lyapunov function ``V = eᵀ P e``.

        If ``Gᵀ P + P G ≤ -α P`` (LMI 9), the error of ``e' = G e + B d`` obeys
        ``|e(t)| ≤ sqrt(2 λmax(P)/λmin(P)) |e(0)| e^{-α t/4} + γ(S[d])`` with the
        gain of :func:`lure_gain`.

        Parameters
        ----------
        P
            Symmetric positive definite matrix.
        alpha
            The decay rate of LMI (9), ``> 0``.

        Returns
        -------
        ExponentialKL
            ``gain = sqrt(2 λmax/λmin)``, ``rate = alpha/4``.

        Raises
        ------
        ConfigError
            If ``P`` is not symmetric positive definite or ``alpha <= 0``.
        """
        lo, hi = _spd_eigs(P, "P")
        a = _pos_float(alpha, "alpha")
        return ExponentialKL(math.sqrt(2.0 * hi / lo), 0.25 * a, name=name)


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


@dataclass(frozen=True, init=False)
class ExponentialKL(KLBound):
    """Exponential estimate ``β(s, t) = gain · s · e^{-rate · t}`` (exponential SIIOS).

    Parameters
    ----------
    gain
        ``>= 1`` (Definition 2 needs ``β(s, 0) >= s``).  The paper assumes
        ``β(s, 0) > s`` (``gain > 1``) so that the entry band ``[Δ_q, χ_q)`` can be
        non-empty; ``gain = 1`` is accepted and reported by
        :func:`check_assumption2`.
    rate
        ``> 0``.

    Raises
    ------
    ConfigError
        For ``gain < 1`` or ``rate <= 0`` (or non-finite values).
    """

    gain: float
    rate: float

    def __init__(self, gain: float, rate: float, name: str = ""):
        try:
            g = float(gain)
        except (TypeError, ValueError):
            raise ConfigError("bound.gain", f"must be a real number, got {gain!r}") from None
        if not math.isfinite(g) or g < 1.0:
            raise ConfigError("bound.gain", f"must be finite and >= 1 (beta(s, 0) >= s), got {g!r}")
        try:
            r = float(rate)
        except (TypeError, ValueError):
            raise ConfigError("bound.rate", f"must be a real number, got {rate!r}") from None
        if not math.isfinite(r) or r <= 0.0:
            raise ConfigError("bound.rate", f"must be finite and > 0, got {r!r}")
        object.__setattr__(self, "gain", g)
        object.__setattr__(self, "rate", r)
        object.__setattr__(self, "func", None)
        object.__setattr__(self, "name", str(name) or f"{g:.4g} s e^(-{r:.4g} t)")

    def __call__(self, s: float, t: float) -> float:
        return self.gain * float(s) * math.exp(-self.rate * float(t))

    @property
    def is_exponential(self) -> bool:
        return True

    def chi(self, s: float) -> float:
        return float(s) / self.gain

    def inverse_s(self, value: float, t: float) -> float:
        return float(value) * math.exp(self.rate * float(t)) / self.gain

    def time_to(self, s: float, level: float) -> float:
        s, level = float(s), float(level)
        if self.gain * s <= level:
            return 0.0
        if level <= 0.0:
            return math.inf
        return math.log(self.gain * s / level) / self.rate

    def time_to_numeric(self, s: float, level: float) -> float:
        """:meth:`KLBound.time_to` by root finding (a cross-check of the closed form)."""
        return KLBound.time_to(self, s, level)


# ---------------------------------------------------------------------------------------------
# gains and the norm S
# ---------------------------------------------------------------------------------------------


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
    """The generalised norm of eq. (2000).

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
            raise ConfigError("norm", "needs a + b > 0 (eq. 2000)")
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
        ``S = ∫|d|²`` (eq. 2000 with ``a = 1, b = 0, ω(r) = r²``).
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


# ---------------------------------------------------------------------------------------------
# entry levels and partitions
# ---------------------------------------------------------------------------------------------


def _check_bounds_for(modes: Sequence[str], bounds: Mapping[str, KLBound]) -> None:
    if not isinstance(bounds, Mapping):
        raise ConfigError("bounds", "must be a mapping mode name -> KLBound")
    for i, m in enumerate(modes):
        if m not in bounds:
            raise ConfigError(f"bounds[{m!r}]", f"no KL estimate for mode θ_{i} = {m!r}")
        if not isinstance(bounds[m], KLBound):
            raise ConfigError(f"bounds[{m!r}]", f"must be a KLBound, got {type(bounds[m]).__name__}")


def entry_levels(levels: Sequence[float], modes: Sequence[str], bounds: Mapping[str, KLBound]) -> tuple[float, ...]:
    """Entry levels ``χ_q = χ_{θ_q}(Δ_{q+1})``, ``q = 0..M-1``, from the modes' bounds.

    ``levels`` is ``[Δ_1..Δ_M]`` (a leading 0 is dropped), ``modes`` is ``[θ_0..θ_M]``.
    No validity check: see :func:`partition_from_bounds`.
    """
    lv = [float(v) for v in levels]
    if lv and lv[0] == 0.0:
        lv = lv[1:]
    _check_bounds_for(modes, bounds)
    if len(modes) != len(lv) + 1:
        raise ConfigError("modes", f"needs {len(lv) + 1} modes for {len(lv)} levels, got {len(modes)}")
    return tuple(bounds[modes[q]].chi(lv[q]) for q in range(len(lv)))


def partition_from_bounds(levels: Sequence[float], modes: Sequence[str],
                          bounds: Mapping[str, KLBound]) -> Partition:
    """A :class:`~supervisory.Partition` whose entry levels are ``χ_{θ_q}(Δ_{q+1})``.

    Raises
    ------
    ConfigError
        When an entry band would be empty, ``χ_{θ_q}(Δ_{q+1}) <= Δ_q``, i.e. the
        mode's overshoot bound ``β_{θ_q}(Δ_q, 0)`` reaches ``Δ_{q+1}``: no start
        in interval ``q`` is then guaranteed to stay below ``Δ_{q+1}``.
    """
    chi = entry_levels(levels, modes, bounds)
    lv = [float(v) for v in levels]
    if lv and lv[0] == 0.0:
        lv = lv[1:]
    full = [0.0, *lv]
    for q, c in enumerate(chi):
        if q > 0 and c <= full[q]:
            b = bounds[modes[q]]
            raise ConfigError(
                f"partition.entry[{q}]",
                f"χ_{{{modes[q]}}}(Δ_{q + 1} = {full[q + 1]:g}) = {c:.6g} <= Δ_{q} = {full[q]:g}: "
                f"the entry band of interval {q} is empty (β_{{{modes[q]}}}(Δ_{q}, 0) = "
                f"{b.at0(full[q]):.6g} >= Δ_{q + 1}); widen the interval (Δ_{q + 1}/Δ_{q} must exceed "
                f"the overshoot factor) or use a mode with a smaller overshoot",
            )
    return Partition(lv, modes, entry=list(chi))


# ---------------------------------------------------------------------------------------------
# dwell-time functions (Remark 1, Corollary 1)
# ---------------------------------------------------------------------------------------------

_RULES = ("corollary1", "remark1", "residence")


@dataclass(frozen=True, init=False)
class DwellTimeFunction:
    """Output-dependent dwell times ``T_q(s)`` of Remark 1 / Corollary 1, callable as ``T(q, s)``.

    Rules (``q = 0`` first, then ``0 < q <= M``):

    * ``"corollary1"`` (eqs. 5 and seis): ``β_{θ_0}(Δ_1, T_0) = 0.5 Δ_1 - γ(D_0)``;
      ``β_{θ_q}(s, T_q(s)) = χ_{q-1} - γ(D_q)``.
    * ``"remark1"``: as above but ``β_{θ_0}(Δ_1, T_0) = 0.5 β_{θ_0}(Δ_1, 0)``.
    * ``"residence"`` (Remark 1, second form): ``β_{θ_q}(s, T_q(s)) + γ(D_q) = Δ_{q+1}``
      for ``0 < q < M`` with ``max{0, Δ_{q+1} - β_{θ_q}(Δ_q, 0)} < γ(D_q) < Δ_{q+1}``;
      ``T_0`` and ``T_M`` as in ``"corollary1"``.

    ``χ_{q-1}`` is the partition's entry level (``χ_{θ_{q-1}}(Δ_q)`` exactly when the
    partition comes from :func:`partition_from_bounds`).  Without ``D`` the
    disturbance terms are zero (the undisturbed rules); with ``D = [D_0..D_M]`` and a
    gain ``gamma`` they give the disturbance-robust variant of Corollary 1.

    Assumption 2 needs every ``T_q`` bounded and separated from zero:

    * ``T_q`` increases with ``s``, so on ``[Δ_q, Δ_{q+1})`` its infimum is
      ``T_q(Δ_q)`` and its supremum ``T_q(Δ_{q+1})`` (finite for ``q < M``).  If
      ``T_q(Δ_q) <= 0`` (for ``q > 0``) a :class:`ConfigError` is raised unless
      ``t_min`` is given, in which case values are clipped up to ``t_min``.
    * On the last interval ``[Δ_M, ∞)`` the rule grows like ``ln s`` without bound;
      values are clipped down to ``t_max`` (default ``T_M(10 Δ_M)``).  Clipping
      shortens the dwell only: the supervisor then switches at the first time after
      the dwell that ``s`` is in a band, which the convergence estimates account for
      (they use the unclipped value for the first interval, see
      :func:`corollary1_time`).

    Parameters
    ----------
    partition
        Levels, modes and entry levels.
    bounds
        Mode name → :class:`KLBound`.
    rule
        ``"corollary1"`` (default), ``"remark1"`` or ``"residence"``.
    D, gamma
        Disturbance levels ``D_0..D_M`` (in the norm ``S``) and the gain ``γ``.
    t_min, t_max
        Clipping, see above.
    method
        ``"auto"`` (closed form when every bound is an :class:`ExponentialKL`,
        root finding otherwise), ``"closed"`` or ``"numeric"``.
    """

    partition: Partition
    bounds: Mapping[str, KLBound] = field(repr=False)
    rule: str
    D: tuple[float, ...] | None
    gamma: Gain | None = field(repr=False)
    t_min: float | None
    t_max: float
    method: str
    targets: tuple[float, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]

    def __init__(self, partition: Partition, bounds: Mapping[str, KLBound], *, rule: str = "corollary1",
                 D: Sequence[float] | None = None, gamma: Gain | None = None, t_min: float | None = None,
                 t_max: float | None = None, method: str = "auto"):
        if not isinstance(partition, Partition):
            raise ConfigError("partition", f"must be a Partition, got {type(partition).__name__}")
        _check_bounds_for(partition.modes, bounds)
        if rule not in _RULES:
            raise ConfigError("rule", f"must be one of {list(_RULES)}, got {rule!r}")
        if method not in ("auto", "closed", "numeric"):
            raise ConfigError("method", f"must be 'auto', 'closed' or 'numeric', got {method!r}")
        M = partition.M
        lv = partition.levels
        if method == "closed" and not all(bounds[m].is_exponential for m in partition.modes):
            raise ConfigError("method", "the closed form needs exponential bounds (ExponentialKL) for every mode")
        if D is not None:
            if gamma is None or not isinstance(gamma, Gain):
                raise ConfigError("gamma", "the disturbance-robust rule needs a Gain gamma")
            if len(D) != M + 1:
                raise ConfigError("D", f"needs {M + 1} levels D_0..D_{M}, got {len(D)}")
            Dt = tuple(_pos_float(v, f"D[{q}]", allow_zero=True) for q, v in enumerate(D))
            gD = [float(gamma(v)) for v in Dt]
        else:
            Dt = None
            gD = [0.0] * (M + 1)
        b0 = bounds[partition.modes[0]]
        targets = []
        # q = 0
        if rule == "remark1":
            tg0 = 0.5 * b0.at0(lv[1]) - gD[0]
        else:
            tg0 = 0.5 * lv[1] - gD[0]
        if not tg0 > 0.0:
            raise ConfigError("D[0]", f"γ(D_0) = {gD[0]:.6g} must be < {0.5 * lv[1]:.6g} (0.5 Δ_1)")
        targets.append(tg0)
        for q in range(1, M + 1):
            if rule == "residence" and q < M:
                tg = lv[q + 1] - gD[q]
                lo_req = max(0.0, lv[q + 1] - bounds[partition.modes[q]].at0(lv[q]))
                if not (lo_req < gD[q] < lv[q + 1]):
                    raise ConfigError(
                        f"D[{q}]",
                        f"Remark 1 needs max(0, Δ_{q + 1} - β(Δ_{q}, 0)) = {lo_req:.6g} < γ(D_{q}) = {gD[q]:.6g} "
                        f"< Δ_{q + 1} = {lv[q + 1]:g}",
                    )
            else:
                tg = partition.entry[q - 1] - gD[q]
                if not tg > 0.0:
                    raise ConfigError(
                        f"D[{q}]", f"γ(D_{q}) = {gD[q]:.6g} must be < χ_{q - 1} = {partition.entry[q - 1]:.6g}"
                    )
            targets.append(tg)
        object.__setattr__(self, "partition", partition)
        object.__setattr__(self, "bounds", dict(bounds))
        object.__setattr__(self, "rule", rule)
        object.__setattr__(self, "D", Dt)
        object.__setattr__(self, "gamma", gamma)
        object.__setattr__(self, "method", method)
        object.__setattr__(self, "targets", tuple(targets))
        if t_min is not None:
            t_min = _pos_float(t_min, "t_min")
        object.__setattr__(self, "t_min", t_min)
        # T_M is unbounded on [Δ_M, ∞): cap it
        if t_max is None:
            t_max = self.raw(M, 10.0 * lv[M])
            if t_min is not None:
                t_max = max(t_max, t_min)
        t_max = _pos_float(t_max, "t_max")
        object.__setattr__(self, "t_max", t_max)
        lower, upper = [], []
        for q in range(M + 1):
            lo = self.raw(q, lv[q]) if q > 0 else self.raw(0, 0.0)
            hi = self.raw(q, lv[q + 1]) if q < M else math.inf
            if t_min is not None:
                lo, hi = max(lo, t_min), max(hi, t_min)
            if q == M:
                lo, hi = min(lo, t_max), min(hi, t_max)
            if q > 0 and not lo > 0.0:
                raise ConfigError(
                    f"dwell.T_{q}",
                    f"inf T_{q}(s) = T_{q}(Δ_{q} = {lv[q]:g}) = {lo:.6g}: the rule gives no positive dwell "
                    f"(β_{{{partition.modes[q]}}}(Δ_{q}, 0) = {bounds[partition.modes[q]].at0(lv[q]):.6g} <= "
                    f"target {targets[q]:.6g}); Assumption 2 needs T_q separated from zero: pass t_min to clip",
                )
            lower.append(float(lo))
            upper.append(float(hi))
        object.__setattr__(self, "lower", tuple(lower))
        object.__setattr__(self, "upper", tuple(upper))

    # -- the rule, unclipped ------------------------------------------------------------------
    def _use_closed(self, q: int) -> bool:
        b = self.bounds[self.partition.modes[q]]
        return self.method == "closed" or (self.method == "auto" and b.is_exponential)

    def raw(self, q: int, s: float, *, method: str | None = None) -> float:
        """The unclipped ``T_q(s)`` of the rule (``s`` is clamped into ``[Δ_q, Δ_{q+1}]``)."""
        lv = self.partition.levels
        M = self.partition.M
        b = self.bounds[self.partition.modes[q]]
        if q == 0:
            s_eff = lv[1]
        else:
            s_eff = max(float(s), lv[q])
            if q < M:
                s_eff = min(s_eff, lv[q + 1])
        m = method or ("closed" if self._use_closed(q) else "numeric")
        if m == "closed":
            if not b.is_exponential:
                raise ConfigError("method", f"mode {self.partition.modes[q]!r} has no closed form")
            return b.time_to(s_eff, self.targets[q])
        return KLBound.time_to(b, s_eff, self.targets[q])

    def closed_form(self, q: int, s: float) -> float:
        """Unclipped closed form ``T_q(s) = ln(k s / target)/r`` (exponential bounds)."""
        return self.raw(q, s, method="closed")

    def numeric(self, q: int, s: float) -> float:
        """Unclipped ``T_q(s)`` by root finding."""
        return self.raw(q, s, method="numeric")

    def __call__(self, q: int, s: float) -> float:
        """The dwell after a switch into interval ``q`` at output norm ``s`` (clipped, see class notes)."""
        q = int(q)
        if not 0 <= q <= self.partition.M:
            raise ConfigError("q", f"interval index must lie in 0..{self.partition.M}, got {q}")
        v = self.raw(q, s)
        if self.t_min is not None:
            v = max(v, self.t_min)
        if q == self.partition.M:
            v = min(v, self.t_max)
        return float(v)

    def sup(self, q: int) -> float:
        """``sup_s T_q(s)`` on interval ``q`` (clipped value; ``T_q(Δ_{q+1})`` for ``q < M``)."""
        return self.upper[q]

    def table(self) -> list[dict[str, float]]:
        """Per interval: mode, target level, ``T_q(Δ_q)``, ``T_q(χ_q)``, ``T_q(Δ_{q+1})`` (clipped)."""
        lv = self.partition.levels
        M = self.partition.M
        rows = []
        for q in range(M + 1):
            rows.append(dict(
                q=q, mode=self.partition.modes[q], target=self.targets[q],
                T_at_lower=self.lower[q],
                T_at_entry=self(q, self.partition.entry[q]) if q < M else self(q, lv[q]),
                T_at_upper=self.upper[q] if q < M else math.inf,
                T_cap=self.t_max if q == M else None,
            ))
        return rows


# ---------------------------------------------------------------------------------------------
# Assumption 2
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class IntervalVerdict:
    """The Assumption 2 verdict of one interval ``q``.

    Attributes
    ----------
    q, mode
        Interval index and mode ``θ_q``.
    lower, upper
        ``Δ_q`` and ``Δ_{q+1}`` (``inf`` for ``q = M``).
    overshoot
        ``β_{θ_q}(Δ_{q+1}, 0)`` (``inf`` for ``q = M``).
    next_level
        ``Δ_{q+2}`` (``inf`` for ``q >= M - 1``).
    entry
        The partition's ``χ_q`` (``nan`` for ``q = M``).
    entry_bound
        ``χ_{θ_q}(Δ_{q+1})`` from the bound (``nan`` for ``q = M``).
    dwell_inf, dwell_sup
        Infimum and supremum of ``T_q`` on the interval (``nan`` when no dwell was given).
    ok
        All conditions hold.
    reasons
        One sentence per failed condition (empty when ``ok``).
    """

    q: int
    mode: str
    lower: float
    upper: float
    overshoot: float
    next_level: float
    entry: float
    entry_bound: float
    dwell_inf: float
    dwell_sup: float
    ok: bool
    reasons: tuple[str, ...]

    def as_dict(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class Assumption2Report:
    """Result of :func:`check_assumption2`.

    Attributes
    ----------
    holds
        Every interval's verdict is ``ok`` and ``T_min > 0``.
    verdicts
        One :class:`IntervalVerdict` per interval ``q = 0..M``.
    t_min
        ``T_min = min_q inf_s T_q(s)`` over ``0 < q <= M`` (``T_0 = 0`` is allowed,
        Remark 3); ``nan`` without dwell times.
    reasons
        All failure reasons, prefixed with the interval.
    """

    holds: bool
    verdicts: tuple[IntervalVerdict, ...]
    t_min: float
    reasons: tuple[str, ...]

    def as_dict(self) -> dict[str, Any]:
        return dict(holds=self.holds, t_min=self.t_min, reasons=list(self.reasons),
                    verdicts=[v.as_dict() for v in self.verdicts])


def _dwell_range(dwell, q: int, lo: float, hi: float, M: int) -> tuple[float, float]:
    """(inf, sup) of the dwell on ``[lo, hi)``, exact for the library's dwell types, sampled otherwise."""
    if dwell is None:
        return math.nan, math.nan
    if isinstance(dwell, DwellTimeFunction):
        return dwell.lower[q], dwell.upper[q]
    if callable(dwell):
        top = hi if math.isfinite(hi) else 100.0 * max(lo, 1.0)
        tail = np.geomspace(max(top, 1e-300), 1e12 * max(top, 1.0), 25) if not math.isfinite(hi) else np.zeros(0)
        grid = np.concatenate([np.linspace(lo, top, 65)[:-1], tail])
        vals = np.array([float(dwell(q, float(s))) for s in grid])
        d_inf, d_sup = float(np.min(vals)), float(np.max(vals))
        if tail.size and vals[-1] > vals[-2] * (1.0 + 1e-9) and vals[-1] >= d_sup:
            # on [Δ_M, ∞) a sampled callable still growing at s = 1e12 Δ_M is taken as unbounded
            # (conservative: a bounded dwell that saturates beyond the grid fails too; docs/analysis.md)
            d_sup = math.inf
        return d_inf, d_sup
    if np.ndim(dwell) == 0:
        v = float(dwell)
        return v, v
    v = float(list(dwell)[q])
    return v, v


def check_assumption2(partition: Partition, bounds: Mapping[str, KLBound], dwell=None, *,
                      rtol: float = 1e-12) -> Assumption2Report:
    """Check Assumption 2 (and what the proof of Theorem 1 uses of the entry levels).

    Per interval ``q`` the conditions are

    1. ``β_{θ_q}(Δ_{q+1}, 0) <= Δ_{q+2}`` (Assumption 2; trivially true for ``q >= M - 1``);
    2. for ``0 < q < M``: a non-empty entry band, ``χ_{θ_q}(Δ_{q+1}) > Δ_q`` (else
       ``β_{θ_q}(Δ_q, 0) >= Δ_{q+1}``: no start in the interval is guaranteed to stay in it);
    3. for ``q < M``: the partition's entry level ``χ_q <= χ_{θ_q}(Δ_{q+1})`` (the
       proof's eq. (kleenex) needs a switch into ``q`` to happen below ``χ_{θ_q}(Δ_{q+1})``);
    4. with ``dwell``: ``T_q`` bounded, and separated from zero for ``q > 0``
       (``T_0 ≡ 0`` is allowed, Remark 3); ``T_min > 0``.

    Parameters
    ----------
    partition
    bounds
        Mode name → :class:`KLBound`.
    dwell
        ``None`` (skip condition 4), a constant, a list ``[T_0..T_M]``, a
        :class:`DwellTimeFunction` (exact inf/sup) or a callable ``T(q, s)``
        (sampled on each interval).
    rtol
        Relative tolerance of the comparisons (round-off only).

    Returns
    -------
    Assumption2Report
        A failed condition never raises: it gives ``ok = False`` with its reason.
    """
    if not isinstance(partition, Partition):
        raise ConfigError("partition", f"must be a Partition, got {type(partition).__name__}")
    _check_bounds_for(partition.modes, bounds)
    M = partition.M
    lv = list(partition.levels) + [math.inf, math.inf]
    verdicts = []
    all_reasons = []
    dwell_infs = []
    for q in range(M + 1):
        mode = partition.modes[q]
        b = bounds[mode]
        reasons = []
        up, nxt = lv[q + 1], lv[q + 2]
        over = b.at0(up) if math.isfinite(up) else math.inf
        if math.isfinite(nxt) and over > nxt * (1 + rtol):
            reasons.append(
                f"β_{{{mode}}}(Δ_{q + 1} = {up:g}, 0) = {over:.6g} > Δ_{q + 2} = {nxt:g}: the overshoot bound from "
                f"the top of interval {q} exceeds the next level"
            )
        if q < M:
            chi_b = b.chi(up)
            chi_p = partition.entry[q]
            if q > 0 and not chi_b > lv[q] * (1 + rtol):
                reasons.append(
                    f"χ_{{{mode}}}(Δ_{q + 1}) = {chi_b:.6g} <= Δ_{q} = {lv[q]:g}: empty entry band "
                    f"(β_{{{mode}}}(Δ_{q}, 0) = {b.at0(lv[q]):.6g} >= Δ_{q + 1} = {up:g})"
                )
            if chi_p > chi_b * (1 + rtol):
                reasons.append(
                    f"entry level χ_{q} = {chi_p:.6g} > χ_{{{mode}}}(Δ_{q + 1}) = {chi_b:.6g}: a switch into "
                    f"interval {q} may happen where the estimate can exceed Δ_{q + 1}"
                )
        else:
            chi_b = chi_p = math.nan
        d_inf, d_sup = _dwell_range(dwell, q, lv[q], up, M)
        if dwell is not None:
            if not math.isfinite(d_sup):
                reasons.append(f"T_{q} is unbounded (sup = {d_sup})")
            if q > 0 and not d_inf > 0.0:
                reasons.append(f"T_{q} is not separated from zero (inf = {d_inf:.6g})")
            if q > 0 or d_inf > 0.0:
                dwell_infs.append(d_inf)
        ok = not reasons
        verdicts.append(IntervalVerdict(q, mode, lv[q], up, over, nxt, chi_p, chi_b, d_inf, d_sup, ok, tuple(reasons)))
        all_reasons += [f"interval {q} ({mode}): {r}" for r in reasons]
    t_min = float(min(dwell_infs)) if dwell_infs else math.nan
    if dwell is not None and not t_min > 0.0:
        all_reasons.append(f"T_min = {t_min} is not > 0")
    holds = not all_reasons
    return Assumption2Report(holds, tuple(verdicts), t_min, tuple(all_reasons))


# ---------------------------------------------------------------------------------------------
# Theorem 1 and 2 bounds, Corollary 1 and 3 estimates
# ---------------------------------------------------------------------------------------------


def sup_gain_at_zero(bounds: Mapping[str, KLBound], s: float) -> float:
    """``β̄(s, 0) = sup_i β_i(s, 0)`` over all the family's modes (eq. UGSbound:b)."""
    if not bounds:
        raise ConfigError("bounds", "is empty")
    return max(b.at0(s) for b in bounds.values())


def _gamma_of(gamma: Gain | None, S):
    S = np.asarray(S, dtype=float)
    if gamma is None:
        if np.any(S > 0.0):
            raise ConfigError("gamma", "a disturbance gain is needed when S[d] > 0")
        return np.zeros_like(S)
    return np.asarray(gamma(S), dtype=float)


def theorem1_bound(s0: float, S, partition: Partition, bounds: Mapping[str, KLBound],
                   gamma: Gain | None = None):
    """Theorem 1, eq. (UGSbound): ``β̄(max{2Δ_M, s0}, 0) + γ̄(S)``, ``γ̄(s) = γ(s) + β_{θ_M}(2γ(s), 0)``.

    Parameters
    ----------
    s0
        ``|h(x0)|``.
    S
        ``S[d, 0, t]`` (scalar or array).
    partition, bounds, gamma
        The family's data (``gamma`` may be ``None`` when ``S = 0``).

    Returns
    -------
    float or ndarray, like ``S``.
    """
    _check_bounds_for(partition.modes, bounds)
    base = sup_gain_at_zero(bounds, max(2.0 * partition.levels[-1], float(s0)))
    g = _gamma_of(gamma, S)
    bM = bounds[partition.modes[-1]]
    gbar = g + np.array([bM.at0(2.0 * v) for v in np.ravel(g)]).reshape(g.shape)
    out = base + gbar
    return float(out) if out.ndim == 0 else out


def theorem2_bound(s0: float, S, partition: Partition, bounds: Mapping[str, KLBound],
                   gamma: Gain | None = None):
    """Theorem 2, eq. (thm2:UGSbound:a): ``β̄(max{Δ_M, s0}, 0) + γ(S)`` (hysteresis supervisor)."""
    _check_bounds_for(partition.modes, bounds)
    base = sup_gain_at_zero(bounds, max(partition.levels[-1], float(s0)))
    out = base + _gamma_of(gamma, S)
    return float(out) if np.ndim(out) == 0 else out


@dataclass(frozen=True)
class ConvergenceEstimate:
    """A convergence-time estimate to ``{|y| <= 0.5 Δ_1}`` (``d ≡ 0``).

    Attributes
    ----------
    corollary
        ``"1"`` (dwell-time supervisor, eq. 6) or ``"3"`` (hysteresis supervisor).
    s0, r
        Initial output norm and its interval.
    terms
        The dwell times summed (labelled).
    total
        The estimate (with the first dwell at ``s0``).
    paper_total
        The right-hand side exactly as printed (with ``T_r(Δ_{r+1})``; ``inf`` for ``r = M``).
    """

    corollary: str
    s0: float
    r: int
    terms: tuple[tuple[str, float], ...]
    total: float
    paper_total: float


def _first_dwell(dwell: DwellTimeFunction, r: int, s0: float) -> float:
    # the supervisor dwells dwell(r, s0); the bound reaches the lower band by raw(r, s0)
    return max(dwell(r, s0), dwell.raw(r, s0))


def corollary1_time(dwell: DwellTimeFunction, s0: float) -> ConvergenceEstimate:
    """Corollary 1, eq. (6): ``T_{0.5Δ_1} <= T_r(s0) + Σ_{k<r} T_k(Δ_{k+1})``.

    The dwell after the start is ``T_r(s0) <= T_r(Δ_{r+1})``, so this is at most the
    printed ``Σ_{k=0}^{r} T_k(Δ_{k+1})`` (``paper_total``), and it is finite for
    ``r = M``.  When ``T_M`` is clipped (``t_max``) the unclipped value is used for the
    first term (the switch then happens when ``s`` enters a band, by that time).

    Parameters
    ----------
    dwell
        The supervisor's :class:`DwellTimeFunction` (rule ``"corollary1"`` for the
        corollary's hypotheses).
    s0
        ``|h(x0)|``.
    """
    if not isinstance(dwell, DwellTimeFunction):
        raise ConfigError("dwell", "Corollary 1 needs a DwellTimeFunction (eqs. 5, seis)")
    P = dwell.partition
    s0 = float(s0)
    r = P.interval_of(s0)
    lv = P.levels
    terms = [(f"T_{r}(s0={s0:.4g})", _first_dwell(dwell, r, s0))]
    for k in range(r - 1, -1, -1):
        terms.append((f"T_{k}(Δ_{k + 1})", dwell.sup(k) if k > 0 else dwell(0, 0.0)))
    total = float(sum(v for _, v in terms))
    paper = (dwell.sup(r) if r < P.M else math.inf) + sum(v for _, v in terms[1:])
    return ConvergenceEstimate("1", s0, r, tuple(terms), total, float(paper))


def corollary3_time(dwell: DwellTimeFunction, s0: float) -> ConvergenceEstimate:
    """Corollary 3 (hysteresis supervisor): ``T_r(Δ_{r+1}) + T_{r+1}(Δ_{r+1}) + Σ_{k<=r} T_k(Δ_{k+1})``.

    For ``r = M`` (no interval above) the terms ``T_M(Δ_{M+1})`` and
    ``T_{M+1}`` do not exist; the start's ``T_M(s0)`` (unclipped) is used instead, once.
    """
    if not isinstance(dwell, DwellTimeFunction):
        raise ConfigError("dwell", "Corollary 3 needs a DwellTimeFunction (eqs. 5, seis)")
    P = dwell.partition
    s0 = float(s0)
    r = P.interval_of(s0)
    M = P.M

    def Tk(k):
        return dwell.sup(k) if k > 0 else dwell(0, 0.0)

    if r < M:
        terms = [(f"T_{r}(Δ_{r + 1})", Tk(r)), (f"T_{r + 1}(Δ_{r + 1})", _first_dwell(dwell, r + 1, P.levels[r + 1]))]
        terms += [(f"T_{k}(Δ_{k + 1})", Tk(k)) for k in range(r, -1, -1)]
        paper = float(sum(v for _, v in terms))
    else:
        terms = [(f"T_{M}(s0={s0:.4g})", _first_dwell(dwell, M, s0))]
        terms += [(f"T_{k}(Δ_{k + 1})", Tk(k)) for k in range(M - 1, -1, -1)]
        paper = math.inf
    total = float(sum(v for _, v in terms))
    return ConvergenceEstimate("3", s0, r, tuple(terms), total, paper)


# ---------------------------------------------------------------------------------------------
# certificate along a simulated result
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Certificate:
    """The applicable bound evaluated along one simulated run (:func:`certify`).

    Attributes
    ----------
    kind
        ``"theorem1"`` (dwell-time supervisor), ``"theorem2"`` (hysteresis) or
        ``"mode"`` (a fixed mode: its own SIIOS estimate ``β_i(s0, t) + γ(S[d, 0, t])``).
    t, s, S, bound, margin
        Sample times, ``|y(t)|``, ``S[d, 0, t]``, the bound and ``bound - s``.
    min_margin, t_min_margin
        The smallest margin and where it occurs.
    min_relative_margin
        ``min (bound - s)/bound``.
    violations
        Sample indices where ``margin < -tol``.
    ok
        No violation.
    guaranteed
        Whether the theorem's hypotheses hold (Assumption 2 for the theorems),
        i.e. whether the bound is a proven guarantee or only evaluated.
    assumption2
        The Assumption 2 report (``None`` for ``"mode"``).
    s0
        ``|h(x0)|``.
    notes
        What was evaluated and how.
    """

    kind: str
    t: np.ndarray = field(repr=False)
    s: np.ndarray = field(repr=False)
    S: np.ndarray = field(repr=False)
    bound: np.ndarray = field(repr=False)
    margin: np.ndarray = field(repr=False)
    min_margin: float
    t_min_margin: float
    min_relative_margin: float
    violations: tuple[int, ...]
    ok: bool
    guaranteed: bool
    assumption2: Assumption2Report | None = field(repr=False)
    s0: float
    notes: tuple[str, ...] = ()

    def summary(self) -> dict[str, Any]:
        """JSON-friendly summary."""
        return dict(kind=self.kind, s0=self.s0, min_margin=self.min_margin, t_min_margin=self.t_min_margin,
                    min_relative_margin=self.min_relative_margin, n_violations=len(self.violations),
                    ok=self.ok, guaranteed=self.guaranteed, notes=list(self.notes))


def _disturbance_fn(disturbance):
    if disturbance is None:
        return None
    if hasattr(disturbance, "disturbance_fn"):  # a SwitchedSystem
        if disturbance.disturbance is None:
            return None
        return disturbance.disturbance_fn()
    if callable(disturbance):
        return disturbance
    raise ConfigError("disturbance", "must be None (d ≡ 0), a callable d(t) or a SwitchedSystem")


def certify(result, bounds: Mapping[str, KLBound], supervisor, *, disturbance,
            gamma: Gain | None = None, norm: SNorm | None = None, tol: float = 1e-9,
            sup_points: int = 9, S=None) -> Certificate:
    """Evaluate the applicable bound along a simulated result.

    * :class:`~supervisory.DwellTimeSupervisor` → Theorem 1 (UGSbound)
      ``|y(t)| <= β̄(max{2Δ_M, |h(x0)|}, 0) + γ̄(S[d, 0, t])``;
    * :class:`~supervisory.HysteresisSupervisor` → Theorem 2 (thm2:UGSbound:a);
    * :class:`~supervisory.FixedMode` → the mode's own estimate ``β_i(|h(x0)|, t) + γ(S[d, 0, t])``.

    The bound is evaluated whether or not Assumption 2 holds; ``guaranteed`` says
    whether it is a theorem for this partition.  It is checked at the result's
    samples only (use ``t_eval``/``n_samples`` for resolution); ``S[d, 0, t]`` is
    computed on the same times by :meth:`SNorm.cumulative`.

    Parameters
    ----------
    result
        A :class:`~supervisory.SimulationResult`.
    bounds
        Mode name → :class:`KLBound` (all modes of the family: ``β̄`` is the sup over them).
    supervisor
        The supervisor used for the run.
    disturbance
        Required keyword: ``None`` for ``d ≡ 0``, a callable ``d(t)``, or the
        :class:`~supervisory.SwitchedSystem` of the run (its disturbance is used).
    gamma, norm
        The common gain and the norm ``S`` it acts on (needed when ``d ≠ 0``).
    tol
        Absolute tolerance for a violation (integration error).
    sup_points
        See :meth:`SNorm.cumulative`.
    S
        Precomputed ``S[d, 0, t]`` at the result's sample times (optional; many runs
        on the same time grid share it).

    Returns
    -------
    Certificate
    """
    from ..core.supervisors import DwellTimeSupervisor, FixedMode, HysteresisSupervisor

    d = _disturbance_fn(disturbance)
    if d is not None and (gamma is None or norm is None):
        raise ConfigError("gamma", "a disturbed run needs gamma and norm (the gain and the S it acts on)")
    if norm is not None and not isinstance(norm, SNorm):
        raise ConfigError("norm", f"must be an SNorm, got {type(norm).__name__}")
    t = np.asarray(result.t, dtype=float)
    s = np.asarray(result.s, dtype=float)
    if t.size == 0:
        raise ConfigError("result", "has no samples")
    s0 = float(s[0])
    if S is not None:
        S = np.asarray(S, dtype=float)
        if S.shape != t.shape:
            raise ConfigError("S", f"must have the shape of result.t {t.shape}, got {S.shape}")
    elif d is not None:
        S = norm.cumulative(d, t, sup_points=sup_points)
    else:
        S = np.zeros_like(t)
    notes = []
    rep = None
    if isinstance(supervisor, DwellTimeSupervisor):
        kind = "theorem1"
        bound = theorem1_bound(s0, S, supervisor.partition, bounds, gamma if d is not None else None)
        rep = check_assumption2(supervisor.partition, bounds, supervisor.dwell)
        guaranteed = rep.holds
    elif isinstance(supervisor, HysteresisSupervisor):
        kind = "theorem2"
        bound = theorem2_bound(s0, S, supervisor.partition, bounds, gamma if d is not None else None)
        rep = check_assumption2(supervisor.partition, bounds, None)
        guaranteed = rep.holds
    elif isinstance(supervisor, FixedMode):
        kind = "mode"
        if supervisor.mode not in bounds:
            raise ConfigError(f"bounds[{supervisor.mode!r}]", "no KL estimate for the fixed mode")
        b = bounds[supervisor.mode]
        g = _gamma_of(gamma if d is not None else None, S)
        bound = np.array([b(s0, tk - t[0]) for tk in t]) + g
        guaranteed = True
        notes.append("fixed mode: Assumption 1 estimate of the mode itself")
    else:
        raise ConfigError("supervisor", f"unsupported supervisor {type(supervisor).__name__}")
    bound = np.broadcast_to(np.asarray(bound, dtype=float), t.shape).copy()
    margin = bound - s
    j = int(np.argmin(margin))
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(bound > 0, margin / bound, np.inf)
    viol = tuple(int(i) for i in np.nonzero(margin < -tol)[0])
    if rep is not None and not rep.holds:
        notes.append("Assumption 2 fails for this partition: the bound is evaluated, not guaranteed")
    if d is not None:
        notes.append(f"S[d, 0, t] with norm {norm.name} (a={norm.a:g}, b={norm.b:g})")
    return Certificate(kind, t, s, S, bound, margin, float(margin[j]), float(t[j]), float(np.min(rel)), viol,
                       not viol, guaranteed, rep, s0, tuple(notes))


@dataclass(frozen=True)
class SampledCertificate:
    """:func:`certify` over many initial states.

    Attributes
    ----------
    n_runs, n_violations
        Runs certified and runs with at least one violation.
    min_margin, min_relative_margin
        Smallest margins over all runs and samples.
    worst_run
        Index of the run with the smallest margin.
    s0_range
        Smallest and largest ``|h(x0)|``.
    guaranteed
        Whether the theorem's hypotheses hold.
    statuses
        Run statuses that were not ``completed`` (run index, status).
    reach_times
        First times ``|y| <= reach_level`` per run (when ``reach_level`` was given; ``inf`` if never).
    """

    kind: str
    n_runs: int
    n_violations: int
    min_margin: float
    min_relative_margin: float
    worst_run: int
    s0_range: tuple[float, float]
    guaranteed: bool
    statuses: tuple[tuple[int, str], ...]
    reach_times: tuple[float, ...] = ()

    def summary(self) -> dict[str, Any]:
        return dict(kind=self.kind, n_runs=self.n_runs, n_violations=self.n_violations,
                    min_margin=self.min_margin, min_relative_margin=self.min_relative_margin,
                    worst_run=self.worst_run, s0_range=list(self.s0_range), guaranteed=self.guaranteed,
                    not_completed=[list(x) for x in self.statuses])


def first_time_below(result, level: float) -> float:
    """First sample time (linearly interpolated) at which ``|y| <= level``; ``inf`` if never."""
    s = np.asarray(result.s)
    t = np.asarray(result.t)
    idx = np.nonzero(s <= level)[0]
    if idx.size == 0:
        return math.inf
    i = int(idx[0])
    if i == 0:
        return float(t[0])
    # linear interpolation between the last sample above and the first below
    s1, s2 = s[i - 1], s[i]
    return float(t[i - 1] + (t[i] - t[i - 1]) * (s1 - level) / (s1 - s2))


def certify_sampled(system, supervisor, bounds: Mapping[str, KLBound], x0s, t_span, *,
                    gamma: Gain | None = None, norm: SNorm | None = None, reach_level: float | None = None,
                    tol: float = 1e-9, **sim_options) -> SampledCertificate:
    """Simulate from each initial state in ``x0s`` and :func:`certify` every run.

    The system's own disturbance is used.  ``sim_options`` go to
    :func:`~supervisory.simulate` (e.g. ``rtol``, ``n_samples``, ``t_eval``).
    """
    from ..simulation import simulate

    n_viol = 0
    min_m, min_rel, worst = math.inf, math.inf, -1
    s0s, bad, reach = [], [], []
    kind, guaranteed = "", True
    d = _disturbance_fn(system)
    cache: dict[bytes, np.ndarray] = {}
    for i, x0 in enumerate(x0s):
        res = simulate(system, supervisor, x0, t_span, **sim_options)
        if res.status.value != "completed":
            bad.append((i, res.status.value))
        S = None
        if d is not None and norm is not None:
            key = np.asarray(res.t, dtype=float).tobytes()
            if key not in cache:
                cache[key] = norm.cumulative(d, res.t)
            S = cache[key]
        c = certify(res, bounds, supervisor, disturbance=system, gamma=gamma, norm=norm, tol=tol, S=S)
        kind, guaranteed = c.kind, c.guaranteed
        n_viol += 0 if c.ok else 1
        if c.min_margin < min_m:
            min_m, worst = c.min_margin, i
        min_rel = min(min_rel, c.min_relative_margin)
        s0s.append(c.s0)
        if reach_level is not None:
            reach.append(first_time_below(res, reach_level))
    if not s0s:
        raise ConfigError("x0s", "is empty")
    return SampledCertificate(kind, len(s0s), n_viol, float(min_m), float(min_rel), worst,
                              (float(min(s0s)), float(max(s0s))), guaranteed, tuple(bad), tuple(reach))
