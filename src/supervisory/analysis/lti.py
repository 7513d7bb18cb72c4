"""Input-to-state estimates of a linear system ``e' = A e + D(t)`` from a quadratic Lyapunov function.

If ``Aᵀ P + P A <= -a P`` with ``P`` symmetric positive definite, then ``W = sqrt(eᵀ P e)``
obeys ``W' <= -(a/2) W + |P^{1/2} D| <= -(a/2) W + sqrt(λmax(P)) |D|``, hence

.. math:: |e(t)| \\le \\sqrt{\\kappa(P)}\\, |e(0)|\\, e^{-a t/2} + \\frac{2\\sqrt{\\kappa(P)}}{a}\\,
          \\operatorname{ess\\,sup}_{[0,t)} |D|,

``κ(P) = λmax(P)/λmin(P)``: an exponential SIIOS estimate (Definition 2) with output ``y = e``,
``β(s, t) = sqrt(κ) s e^{-a t/2}`` and the linear gain ``γ(S) = 2 sqrt(κ)/a · S`` on the sup norm
``S = ess sup |D|``.  This is sharper than the Section 5.1 form ``sqrt(2κ) s e^{-a t/4}`` (which
splits the decay between the initial condition and the L2 disturbance term) and is what the
Lorenz study (Section 5.2) needs: its "new disturbances" ``D, D'`` are bounded signals.

:func:`lti_iss_estimate` computes ``P`` by LMI (31) with cvxpy (minimal ``κ(P)`` at the given
``a``, :func:`~supervisory.analysis.observers.solve_lmi9`) or by the shifted Lyapunov equation
``(A + a/2 I)ᵀ P + P (A + a/2 I) = -I``, and stores the residual ``λmax(AᵀP + PA + aP)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ConfigError
from ._common import _spd_eigs
from .estimates import ExponentialKL
from .gains import LinearGain

__all__ = [
    "ISSEstimate",
    "lti_iss_estimate",
]


@dataclass(frozen=True)
class ISSEstimate:
    """The estimate of ``e' = A e + D`` from ``(P, a)`` (module notes).

    Attributes
    ----------
    A, P
        The matrix and the Lyapunov matrix.
    decay
        ``a`` in ``AᵀP + PA <= -aP``.
    condition
        ``κ(P)``.
    residual
        ``λmax(AᵀP + PA + aP)`` (``<= 0`` verifies the inequality).
    method
        ``"lmi"`` or ``"lyapunov"``.
    kl, gamma
        ``β(s, t) = sqrt(κ) s e^{-a t/2}`` and ``γ(S) = (2 sqrt(κ)/a) S`` on ``S = ess sup|D|``.
    """

    A: np.ndarray = field(repr=False)
    P: np.ndarray = field(repr=False)
    decay: float
    condition: float
    residual: float
    method: str
    kl: ExponentialKL
    gamma: LinearGain

    @property
    def verified(self) -> bool:
        return self.residual <= 1e-9 * max(1.0, float(np.max(np.abs(self.P))))

    def as_dict(self) -> dict[str, Any]:
        return dict(A=np.asarray(self.A).tolist(), P=np.asarray(self.P).tolist(), decay=self.decay,
                    condition=self.condition, residual=self.residual, verified=bool(self.verified),
                    method=self.method, gain=self.kl.gain, rate=self.kl.rate, gamma=self.gamma.coefficient)


def lti_iss_estimate(A, *, decay: float | None = None, fraction: float = 0.5, method: str = "lmi",
                     name: str = "") -> ISSEstimate:
    """The ISS estimate of ``e' = A e + D`` (module notes).

    Parameters
    ----------
    A
        Hurwitz matrix.
    decay
        ``a``; by default ``2·fraction·σ`` with ``σ = min_j(-Re λ_j(A))`` (the convention of
        :func:`~supervisory.analysis.observers.lyapunov_certificate`: ``a = σ`` for 1/2).
        Must be ``< 2σ``.
    method
        ``"lmi"`` (minimal ``κ(P)``, cvxpy) or ``"lyapunov"`` (shifted Lyapunov equation).
    name
        Label of the KL estimate.
    """
    from scipy.linalg import solve_continuous_lyapunov

    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or not np.all(np.isfinite(A)):
        raise ConfigError("A", f"must be a finite square matrix, got shape {A.shape}")
    n = A.shape[0]
    sigma = float(np.min(-np.real(np.linalg.eigvals(A))))
    if not sigma > 0:
        raise ConfigError("A", f"must be Hurwitz; its spectral abscissa is {-sigma:.6g}")
    if decay is None:
        c = float(fraction)
        if not 0.0 < c < 1.0:
            raise ConfigError("fraction", f"must lie in (0, 1), got {fraction!r}")
        a = 2.0 * c * sigma
    else:
        a = float(decay)
        if not (math.isfinite(a) and 0.0 < a < 2.0 * sigma):
            raise ConfigError("decay", f"must lie in (0, 2σ) = (0, {2 * sigma:.6g}), got {decay!r}")
    if method == "lmi":
        from .observers import solve_lmi9

        res = solve_lmi9(A, a)
        if not res.feasible:
            raise ConfigError("A", f"LMI (31) infeasible at decay {a:g}: {res.status}")
        P = res.P
    elif method == "lyapunov":
        As = A + 0.5 * a * np.eye(n)
        P = solve_continuous_lyapunov(As.T, -np.eye(n))
    else:
        raise ConfigError("method", f"must be 'lmi' or 'lyapunov', got {method!r}")
    P = 0.5 * (P + P.T)
    lo, hi = _spd_eigs(P, "P")
    L = A.T @ P + P @ A + a * P
    residual = float(np.max(np.linalg.eigvalsh(0.5 * (L + L.T))))
    kappa = hi / lo
    k = math.sqrt(kappa)
    kl = ExponentialKL(k, 0.5 * a, name=name or f"{k:.4g} s e^(-{0.5 * a:.4g} t)")
    gamma = LinearGain(2.0 * k / a, name=f"{2.0 * k / a:.4g}·ess sup|D|")
    return ISSEstimate(A, P, a, kappa, residual, method, kl, gamma)
