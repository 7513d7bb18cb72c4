"""Class-KL estimates ``β_i`` of the modes (Definition 2, Assumption 1), with their inverses.

Each mode of the family is state-independent input-to-output stable (SIIOS):

.. math:: |y(t)| \\le \\beta_i(|h(x_0)|, t) + \\gamma(S[d, 0, t])

This module holds the ``β_i``: :class:`KLBound` (any callable, numeric inverses) and
:class:`ExponentialKL` (``β(s, t) = k s e^{-r t}``, closed forms), with
``chi(s) = β^{-1}(s, 0)``; :meth:`KLBound.from_lyapunov` gives the form of Section 5.1,
``β(s, t) = sqrt(2 λmax(P)/λmin(P)) s e^{-α t/4}``.  The gain ``γ`` and the norm ``S`` are in
:mod:`supervisory.analysis.gains`; the design data and guarantees computed from the ``β_i`` are
in :mod:`~supervisory.analysis.levels`, :mod:`~supervisory.analysis.dwell`,
:mod:`~supervisory.analysis.assumption2`, :mod:`~supervisory.analysis.theorems` and
:mod:`~supervisory.analysis.certificates` (docs/analysis.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

from ..errors import ConfigError
from ._common import _brentq, _pos_float, _spd_eigs

__all__ = [
    "KLBound",
    "ExponentialKL",
]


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

        If ``Gᵀ P + P G ≤ -α P`` (LMI (31) of the paper), the error of ``e' = G e + B d`` obeys
        ``|e(t)| ≤ sqrt(2 λmax(P)/λmin(P)) |e(0)| e^{-α t/4} + γ(S[d])`` with the
        gain of :func:`~supervisory.analysis.gains.lure_gain`.

        Parameters
        ----------
        P
            Symmetric positive definite matrix.
        alpha
            The decay rate of LMI (31), ``> 0``.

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


@dataclass(frozen=True, init=False)
class ExponentialKL(KLBound):
    """Exponential estimate ``β(s, t) = gain · s · e^{-rate · t}`` (exponential SIIOS).

    Parameters
    ----------
    gain
        ``>= 1`` (Definition 2 needs ``β(s, 0) >= s``).  The paper assumes
        ``β(s, 0) > s`` (``gain > 1``) so that the entry band ``[Δ_q, χ_q)`` can be
        non-empty; ``gain = 1`` is accepted and reported by
        :func:`~supervisory.analysis.assumption2.check_assumption2`.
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


def _check_bounds_for(modes: Sequence[str], bounds: Mapping[str, KLBound]) -> None:
    if not isinstance(bounds, Mapping):
        raise ConfigError("bounds", "must be a mapping mode name -> KLBound")
    for i, m in enumerate(modes):
        if m not in bounds:
            raise ConfigError(f"bounds[{m!r}]", f"no KL estimate for mode θ_{i} = {m!r}")
        if not isinstance(bounds[m], KLBound):
            raise ConfigError(f"bounds[{m!r}]", f"must be a KLBound, got {type(bounds[m]).__name__}")
