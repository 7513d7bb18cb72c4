"""Lur'e observer families (Section 5.1): gains, Lyapunov certificates, LMI (31).

For ``x' = A(y) x + φ(y) + B d``, ``y = C x`` and the observer
``z' = A(y) z + φ(y) + K(y) (y - C z)``, the error ``e = x - z`` obeys
``e' = G(y) e + B d`` with ``G = A - K C``.  If ``G(y)ᵀ P + P G(y) ≤ -α P``
(LMI (31)) for an SPD ``P``, the error is SIIOS with the Section 5.1 estimates
(:meth:`supervisory.analysis.estimates.KLBound.from_lyapunov`, :func:`supervisory.analysis.gains.lure_gain`).

How ``α`` is chosen (:func:`lyapunov_certificate`)
--------------------------------------------------
``method="shifted"`` (default): ``σ = min_j (-Re λ_j(G))`` is the stability margin
read from the closed-loop eigenvalues, ``α = 2 c σ`` with ``0 < c < 1``
(``fraction``, default 1/2, so ``α = σ``), and ``P`` solves the Lyapunov equation
of the shifted matrix ``G + (α/2) I``:

    ``(G + α/2 I)ᵀ P + P (G + α/2 I) = -Q``  ⇔  ``Gᵀ P + P G = -α P - Q``,

so ``Gᵀ P + P G + α P = -Q ≤ 0`` holds *exactly* (with margin ``λmin(Q)``); the
shifted matrix is Hurwitz because ``α/2 < σ``.  ``c → 1`` is not possible for
a defective (Jordan) ``G`` such as the pendulum's double poles: the condition
number of ``P`` blows up, and with it the overshoot factor ``sqrt(2 κ(P))``.

``method="plain"``: ``P`` solves ``Gᵀ P + P G = -Q`` and ``α`` is the largest value
with ``-Q ≤ -α P``, the smallest generalised eigenvalue of ``(Q, P)``.

Both verify the inequality numerically (:attr:`LyapunovCertificate.residual` =
``λmax(Gᵀ P + P G + α P)``, must be ``<= 0``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from .estimates import ExponentialKL, KLBound
from .gains import Gain, SNorm, lure_gain
from ..errors import ConfigError

__all__ = [
    "observer_gains",
    "ackermann_observer",
    "LyapunovCertificate",
    "lyapunov_certificate",
    "LMIResult",
    "solve_lmi9",
    "LureFamily",
    "lure_family",
]


def observer_gains(poles: Sequence[float]) -> tuple[float, ...]:
    """Pole placement for the two-state chain ``A = [[0, 1], [0, 0]]``, ``C = [1, 0]``.

    ``k1 = λ1 + λ2``, ``k2 = λ1 λ2`` places the error poles at ``-λ1, -λ2`` (the
    paper's slow/median/fast gains for double poles at 1, 3, 5).

    Parameters
    ----------
    poles
        ``(λ1, λ2)`` with positive real parts (the poles are ``-λ``).
    """
    lam = [complex(p) for p in poles]
    if len(lam) != 2:
        raise ConfigError("poles", f"needs two poles, got {len(lam)}")
    for i, p in enumerate(lam):
        if not p.real > 0:
            raise ConfigError(f"poles[{i}]", f"must have a positive real part (pole at -λ), got {p}")
    k1 = lam[0] + lam[1]
    k2 = lam[0] * lam[1]
    if abs(k1.imag) > 1e-12 or abs(k2.imag) > 1e-12:
        raise ConfigError("poles", "complex poles must come in conjugate pairs")
    return float(k1.real), float(k2.real)


def ackermann_observer(A, C, poles: Sequence[complex]) -> np.ndarray:
    """Observer gain ``K`` (``n × 1``) placing ``eig(A - K C)`` at ``poles`` (single output).

    Ackermann's formula on the dual system; repeated poles are allowed (unlike
    ``scipy.signal.place_poles`` for a single output).
    """
    A = np.asarray(A, dtype=float)
    C = np.atleast_2d(np.asarray(C, dtype=float))
    n = A.shape[0]
    if A.shape != (n, n) or C.shape != (1, n):
        raise ConfigError("A, C", f"need A (n×n) and C (1×n), got {A.shape} and {C.shape}")
    if len(poles) != n:
        raise ConfigError("poles", f"needs {n} poles, got {len(poles)}")
    O = np.vstack([C @ np.linalg.matrix_power(A, k) for k in range(n)])
    if np.linalg.matrix_rank(O) < n:
        raise ConfigError("A, C", "the pair (A, C) is not observable")
    coeffs = np.real(np.poly(np.asarray(poles, dtype=complex)))
    pA = sum(c * np.linalg.matrix_power(A, n - i) for i, c in enumerate(coeffs))
    en = np.zeros((n, 1))
    en[-1, 0] = 1.0
    return pA @ np.linalg.solve(O, en)


@dataclass(frozen=True)
class LyapunovCertificate:
    """A pair ``(P, α)`` with ``Gᵀ P + P G ≤ -α P``.

    Attributes
    ----------
    G, P, Q
        The error matrix, the Lyapunov matrix and the right-hand side used.
    alpha
        The rate in LMI (31).
    method
        ``"shifted"``, ``"plain"`` or ``"lmi"``.
    margin
        ``σ = min_j(-Re λ_j(G))``.
    residual
        ``λmax(Gᵀ P + P G + α P)`` (``<= 0`` verifies the inequality).
    condition
        ``κ(P) = λmax(P)/λmin(P)``.
    """

    G: np.ndarray = field(repr=False)
    P: np.ndarray
    Q: np.ndarray = field(repr=False)
    alpha: float
    method: str
    margin: float
    residual: float
    condition: float

    @property
    def verified(self) -> bool:
        """``Gᵀ P + P G + α P`` is negative semidefinite (to round-off)."""
        return self.residual <= 1e-9 * max(1.0, float(np.max(np.abs(self.P))))

    def kl_bound(self, name: str = "") -> ExponentialKL:
        """The Section 5.1 estimate ``sqrt(2κ(P)) s e^{-α t/4}``."""
        return KLBound.from_lyapunov(self.P, self.alpha, name=name)


def _residual(G, P, alpha) -> float:
    L = G.T @ P + P @ G + alpha * P
    return float(np.max(np.linalg.eigvalsh(0.5 * (L + L.T))))


def lyapunov_certificate(G, *, method: str = "shifted", fraction: float = 0.5, Q=None) -> LyapunovCertificate:
    """``P`` from the Lyapunov equation and ``α`` from the eigenvalues of ``G`` (see the module notes).

    Parameters
    ----------
    G
        Hurwitz error matrix ``A - K C``.
    method
        ``"shifted"`` (``α = 2·fraction·σ``, ``P`` from the shifted equation) or ``"plain"``.
    fraction
        ``c`` in ``(0, 1)`` for ``"shifted"``.
    Q
        SPD right-hand side (identity by default).

    Raises
    ------
    ConfigError
        ``G`` not square or not Hurwitz, ``fraction`` outside ``(0, 1)``, ``Q`` not SPD.
    """
    from scipy.linalg import eigh, solve_continuous_lyapunov

    G = np.asarray(G, dtype=float)
    if G.ndim != 2 or G.shape[0] != G.shape[1]:
        raise ConfigError("G", f"must be a square matrix, got shape {G.shape}")
    n = G.shape[0]
    Qm = np.eye(n) if Q is None else np.asarray(Q, dtype=float)
    from ._common import _spd_eigs

    _spd_eigs(Qm, "Q")
    sigma = float(np.min(-np.real(np.linalg.eigvals(G))))
    if not sigma > 0:
        raise ConfigError("G", f"must be Hurwitz; its spectral abscissa is {-sigma:.6g}")
    if method == "shifted":
        c = float(fraction)
        if not 0.0 < c < 1.0:
            raise ConfigError("fraction", f"must lie in (0, 1), got {fraction!r}")
        alpha = 2.0 * c * sigma
        Gs = G + 0.5 * alpha * np.eye(n)
        P = solve_continuous_lyapunov(Gs.T, -Qm)
    elif method == "plain":
        P = solve_continuous_lyapunov(G.T, -Qm)
        P = 0.5 * (P + P.T)
        alpha = float(eigh(Qm, P, eigvals_only=True)[0])
    else:
        raise ConfigError("method", f"must be 'shifted' or 'plain', got {method!r}")
    P = 0.5 * (P + P.T)
    lo, hi = _spd_eigs(P, "P")
    return LyapunovCertificate(G, P, Qm, float(alpha), method, sigma, _residual(G, P, alpha), hi / lo)


@dataclass(frozen=True)
class LMIResult:
    """Solution of LMI (31) ``G_kᵀ P + P G_k ≤ -α P`` for all vertices ``G_k``.

    Attributes
    ----------
    P
        The common Lyapunov matrix (``None`` if infeasible).
    alpha
    status
        cvxpy's status string.
    condition
        ``κ(P)`` (minimised for ``objective="condition"``).
    residual
        ``max_k λmax(G_kᵀ P + P G_k + α P)``.
    solver
    """

    P: np.ndarray | None
    alpha: float
    status: str
    condition: float
    residual: float
    solver: str

    @property
    def feasible(self) -> bool:
        return self.P is not None

    def certificate(self, G) -> LyapunovCertificate:
        """As a :class:`LyapunovCertificate` for one vertex ``G``."""
        if self.P is None:
            raise ConfigError("lmi", f"infeasible ({self.status})")
        G = np.asarray(G, dtype=float)
        sigma = float(np.min(-np.real(np.linalg.eigvals(G))))
        return LyapunovCertificate(G, self.P, np.zeros_like(self.P), self.alpha, "lmi", sigma,
                                   _residual(G, self.P, self.alpha), self.condition)


def solve_lmi9(Gs, alpha: float, *, objective: str = "condition", eps: float = 1e-7,
               solver: str | None = None) -> LMIResult:
    """Solve LMI (31) with cvxpy (imported here only; the name keeps the LaTeX source's label ``eq9``).

    ``G(y) = A(y) - K(y) C`` is given by its vertices ``Gs`` (one matrix for an LTI
    error, several for a polytopic ``A(y)``); one ``P`` must serve all of them.

    Parameters
    ----------
    Gs
        A matrix or a list of matrices.
    alpha
        Required decay rate ``> 0``.
    objective
        ``"condition"``: minimise ``t`` subject to ``I ≤ P ≤ t I`` (the smallest
        overshoot factor ``sqrt(2 t)`` of Section 5.1); ``"feasibility"``: any ``P ≥ I``.
    eps
        Strictness margin: ``G_kᵀ P + P G_k + α P ≤ -eps I``.
    solver
        A cvxpy solver name (default: CLARABEL when installed, else cvxpy's choice).

    Returns
    -------
    LMIResult
        ``P = None`` and the solver's status when infeasible.
    """
    import cvxpy as cp

    if isinstance(Gs, np.ndarray) and Gs.ndim == 2:
        Gs = [Gs]
    Gs = [np.asarray(G, dtype=float) for G in Gs]
    if not Gs:
        raise ConfigError("Gs", "needs at least one matrix")
    n = Gs[0].shape[0]
    for i, G in enumerate(Gs):
        if G.shape != (n, n):
            raise ConfigError(f"Gs[{i}]", f"must be {n}×{n}, got {G.shape}")
    a = float(alpha)
    if not (math.isfinite(a) and a > 0):
        raise ConfigError("alpha", f"must be > 0, got {alpha!r}")
    P = cp.Variable((n, n), symmetric=True)
    t = cp.Variable()
    I = np.eye(n)
    cons = [P >> I]
    for G in Gs:
        L = G.T @ P + P @ G + a * P
        cons.append(0.5 * (L + L.T) << -eps * I)
    if objective == "condition":
        cons.append(P << t * I)
        prob = cp.Problem(cp.Minimize(t), cons)
    elif objective == "feasibility":
        prob = cp.Problem(cp.Minimize(cp.trace(P)), cons)
    else:
        raise ConfigError("objective", f"must be 'condition' or 'feasibility', got {objective!r}")
    if solver is None:
        solver = "CLARABEL" if "CLARABEL" in cp.installed_solvers() else None
    try:
        prob.solve(solver=solver) if solver else prob.solve()
    except cp.error.SolverError as exc:
        return LMIResult(None, a, f"solver error: {exc}", math.inf, math.inf, str(solver))
    used = prob.solver_stats.solver_name if prob.solver_stats is not None else str(solver)
    if prob.status not in ("optimal", "optimal_inaccurate") or P.value is None:
        return LMIResult(None, a, str(prob.status), math.inf, math.inf, used)
    Pv = 0.5 * (P.value + P.value.T)
    w = np.linalg.eigvalsh(Pv)
    if w[0] <= 0:
        return LMIResult(None, a, "not positive definite", math.inf, math.inf, used)
    res = max(_residual(G, Pv, a) for G in Gs)
    return LMIResult(Pv, a, str(prob.status), float(w[-1] / w[0]), res, used)


@dataclass(frozen=True)
class LureFamily:
    """The Section 5.1 data of an observer family.

    Attributes
    ----------
    certificates
        Mode name → :class:`LyapunovCertificate`.
    bounds
        Mode name → :class:`~supervisory.analysis.estimates.ExponentialKL` (``sqrt(2κ(P_i)) s e^{-α_i t/4}``).
    gamma, norm
        The common gain and the norm ``S`` it acts on (:func:`~supervisory.analysis.gains.lure_gain`).
    B
        Disturbance input matrix.
    """

    certificates: Mapping[str, LyapunovCertificate]
    bounds: Mapping[str, KLBound]
    gamma: Gain
    norm: SNorm
    B: np.ndarray = field(repr=False)

    def table(self) -> list[dict]:
        """Per mode: ``α``, ``κ(P)``, gain, rate, residual (JSON-friendly)."""
        rows = []
        for name, c in self.certificates.items():
            b = self.bounds[name]
            rows.append(dict(mode=name, alpha=c.alpha, margin=c.margin, condition=c.condition,
                             gain=b.gain, rate=b.rate, residual=c.residual, verified=bool(c.verified),
                             P=np.asarray(c.P).tolist()))
        return rows


def lure_family(Gs: Mapping[str, np.ndarray], B, *, method: str = "shifted", fraction: float = 0.5,
                Q=None, norm: str = "l2") -> LureFamily:
    """Certificates, KL estimates and the common gain for an observer family.

    Parameters
    ----------
    Gs
        Mode name → error matrix ``G_i = A - K_i C``.
    B
        Disturbance input matrix.
    method, fraction, Q
        See :func:`lyapunov_certificate`.
    norm
        ``"l2"`` (the paper's γ) or ``"sup"``, see :func:`~supervisory.analysis.gains.lure_gain`.
    """
    certs = {name: lyapunov_certificate(G, method=method, fraction=fraction, Q=Q) for name, G in Gs.items()}
    for name, c in certs.items():
        if not c.verified:
            raise ConfigError(f"Gs[{name!r}]", f"Gᵀ P + P G ≤ -α P failed numerically (residual {c.residual:.3g})")
    bounds = {name: c.kl_bound(name) for name, c in certs.items()}
    gamma, sn = lure_gain([c.P for c in certs.values()], [c.alpha for c in certs.values()], B, norm=norm)
    return LureFamily(certs, bounds, gamma, sn, np.atleast_2d(np.asarray(B, dtype=float)))


def pendulum_family(*, method: str = "shifted", fraction: float = 0.5, Q=None, norm: str = "l2") -> LureFamily:
    """:func:`lure_family` for the pendulum observer case (``supervisory.cases.pendulum``)."""
    from ..cases.pendulum import GAINS, error_matrix

    Gs = {name: error_matrix(k1, k2) for name, (k1, k2) in GAINS.items()}
    return lure_family(Gs, np.array([[0.0], [1.0]]), method=method, fraction=fraction, Q=Q, norm=norm)


__all__.append("pendulum_family")
