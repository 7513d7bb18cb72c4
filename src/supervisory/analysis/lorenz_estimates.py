"""The Lorenz case (Section 5.2), part 1: the absorbing ball, the attractor sphere, the three modes' estimates.

The analysis of Section 5.2 (Lorenz synchronisation) as the paper argues it, checked.

Everything the analysis of the Lorenz supervisor needs; the entry point
is :func:`lorenz_analysis` (in :mod:`supervisory.analysis.lorenz_study`), which returns a frozen, JSON-friendly :class:`LorenzAnalysis`
(:meth:`LorenzAnalysis.to_dict`).  docs/analysis.md ("The Lorenz analysis") explains each
piece with the paper's equation numbers: controllers (36)–(38), initial states (39), (40),
disturbance (41), the hysteresis supervisor (28) and Theorem 2's bound (29).

1. **Absorbing ball** (:func:`absorbing_ball`).  For ``σ, ρ, β > 0`` the function
   ``V = x² + y² + (z − σ − ρ)²`` obeys ``V' = −2(σx² + y² + βz² − β(σ+ρ)z)`` along the
   undisturbed Lorenz system, negative outside the ellipsoid
   ``σx² + y² + β(z − c/2)² <= βc²/4`` (``c = σ + ρ``).  With ``σ >= 1`` the largest ``V`` on
   that ellipsoid is ``R² = β²c²/(4(β−1))`` for ``β >= 2`` and ``c²`` for ``β < 2`` (Lorenz
   1963; Sparrow 1982, Appendix C): the ball ``{V <= R²}`` is forward invariant and absorbs.
   Entry times come from the comparison ``V' <= −2mV + βc²``, ``m = min(σ, 1, β/2)``.  With a
   disturbance ``|d| <= δ`` on the master, ``V' <= −mV + βc² + δ²/m``: the ball
   ``{V <= (βc² + δ²/m)/m}``.  :func:`attractor_sphere` estimates the attractor's bounding
   sphere numerically (the paper's footnote).
2. **Mode estimates** (:func:`mode_estimates`): cancellation (36) globally on ``d``;
   linear (37) and no control (38) from LMI (31) on ``A`` and ``A'`` with the ISS estimate of
   :mod:`supervisory.analysis.lti`, acting on the "new disturbances" ``D`` and ``D'``, which are
   bounded through the master's ball: ``D − d = N(m) e + q(e)``, ``‖N(m)‖₂ = |m|`` exactly and
   ``|q(e)| <= |e|²/2``, so ``|D| <= |d| + ν ε + ε²/2`` on ``|e| <= ε`` with ``ν = max |m|`` over
   the ball (the paper's ``‖d‖ + 4ε²`` does not hold: :func:`check_paper_D_bound`); likewise
   ``|D' − d| <= ν'|e| + |e|²/2`` with ``ν' = max |(x, y, z − ρ)|``.
3. **Assumption 2 under the remark after Theorem 2** (:func:`lorenz_assumption2`), with the nearest partition
   that passes (:func:`nearest_partition`: the paper's levels, entry levels lowered to
   ``χ_{θ_q}(Δ_{q+1})`` where they exceed it).
4. **Theorem 2 certificate** (:func:`theorem2_certificates`): 1,000 initial errors, master at
   (39)'s ``(0.1, 0, 0)``, slave uniform in the absorbing ball, with and without (41).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from .absorbing import BoundingSphere, ComparisonBound, bounding_sphere
from .estimates import ExponentialKL
from .lti import ISSEstimate, lti_iss_estimate
from ..cases import lorenz as lc
from ..errors import ConfigError

__all__ = [
    "DISTURBANCE_SUP",
    "AbsorbingBall",
    "absorbing_ball",
    "AttractorEstimate",
    "attractor_sphere",
    "ModeEstimate",
    "mode_estimates",
    "DBoundCheck",
    "check_paper_D_bound",
    "cancellation_rate",
    "lorenz_matrices",
    "sample_initial_states",
]

#: ``sup_t |d(t)|`` of the disturbance (41) is at most ``sqrt(5² + 5² + 2.5²) = 7.5``.
DISTURBANCE_SUP = math.sqrt(5.0 ** 2 + 5.0 ** 2 + 2.5 ** 2)

_CITATION = ("E. N. Lorenz, Deterministic nonperiodic flow, J. Atmos. Sci. 20 (1963) 130-141; "
             "C. Sparrow, The Lorenz Equations: Bifurcations, Chaos, and Strange Attractors, "
             "Springer 1982, Appendix C")


def _params(params: Mapping[str, float] | None) -> dict:
    p = {**lc.PARAMS, **(params or {})}
    for k in ("sigma", "rho", "beta"):
        if not (math.isfinite(float(p[k])) and float(p[k]) > 0):
            raise ConfigError(k, f"must be > 0, got {p[k]!r}")
    return p


# ---------------------------------------------------------------------------------------------
# 1. absorbing set and attractor
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class AbsorbingBall:
    """A forward-invariant absorbing ball ``{x² + y² + (z − σ − ρ)² <= R²}`` of the master.

    Attributes
    ----------
    center, radius
        ``(0, 0, σ + ρ)`` and ``R``.
    disturbance_sup
        The ``δ`` with ``|d| <= δ`` it allows (0: the undisturbed system).
    comparison
        ``V' <= −a V + b``: entry times into balls of radius² above ``b/a``.
    formula, conditions, source
        What was used (docs/analysis.md).
    """

    center: tuple[float, float, float]
    radius: float
    disturbance_sup: float
    comparison: ComparisonBound
    formula: str
    conditions: str
    source: str

    def V(self, points) -> np.ndarray:
        """``x² + y² + (z − σ − ρ)²`` of points ``(..., 3)``."""
        P = np.asarray(points, dtype=float)
        return np.sum((P - np.asarray(self.center)) ** 2, axis=-1)

    @property
    def max_norm(self) -> float:
        """``max |m|`` over the ball (``σ + ρ + R``)."""
        return float(np.linalg.norm(self.center)) + self.radius

    def as_dict(self) -> dict[str, Any]:
        return dict(center=list(self.center), radius=self.radius, disturbance_sup=self.disturbance_sup,
                    comparison=self.comparison.as_dict(), formula=self.formula, conditions=self.conditions,
                    source=self.source, max_norm=self.max_norm)


def absorbing_ball(params: Mapping[str, float] | None = None, *, disturbance_sup: float = 0.0) -> AbsorbingBall:
    """The absorbing ball of the master (module notes, item 1).

    Parameters
    ----------
    params
        ``sigma, rho, beta`` (default: the paper's 10, 28, 8/3).
    disturbance_sup
        ``δ >= 0`` with ``|d(t)| <= δ`` on the master (:data:`DISTURBANCE_SUP` for (41)).
    """
    p = _params(params)
    s, r, b = float(p["sigma"]), float(p["rho"]), float(p["beta"])
    c = s + r
    m = min(s, 1.0, 0.5 * b)
    delta = float(disturbance_sup)
    if not (math.isfinite(delta) and delta >= 0):
        raise ConfigError("disturbance_sup", f"must be >= 0, got {disturbance_sup!r}")
    if delta == 0.0:
        comp = ComparisonBound(2.0 * m, b * c * c)
        if s >= 1.0:
            R2 = b * b * c * c / (4.0 * (b - 1.0)) if b >= 2.0 else c * c
            formula = ("R² = β²(σ+ρ)²/(4(β−1)) (max of V on the ellipsoid σx²+y²+β(z−(σ+ρ)/2)² = β(σ+ρ)²/4 where V' = 0)"
                       if b >= 2.0 else "R² = (σ+ρ)² (max of V on the ellipsoid where V' = 0, β < 2)")
            cond = "σ >= 1 (so the max over the ellipsoid has x = 0); d ≡ 0"
        else:
            R2 = comp.limit
            formula = "R² = β(σ+ρ)²/(2m), m = min(σ, 1, β/2) (comparison V' <= −2mV + β(σ+ρ)²)"
            cond = "σ < 1: the comparison bound; d ≡ 0"
    else:
        comp = ComparisonBound(m, b * c * c + delta * delta / m)
        R2 = comp.limit
        formula = "R² = (β(σ+ρ)² + δ²/m)/m, m = min(σ, 1, β/2) (comparison V' <= −mV + β(σ+ρ)² + δ²/m)"
        cond = "|d(t)| <= δ on the master (2δ√V <= mV + δ²/m)"
    return AbsorbingBall((0.0, 0.0, c), math.sqrt(R2), delta, comp, formula, cond, _CITATION)


def _lorenz_rhs(s, r, b, d=None):
    def f(t, u):
        x, y, z = u
        dd = (0.0, 0.0, 0.0) if d is None else d(t)
        return [s * (y - x) + dd[0], x * (r - z) - y + dd[1], x * y - b * z + dd[2]]

    return f


@dataclass(frozen=True)
class AttractorEstimate:
    """The numerical size of the attractor (the paper's footnote).

    Attributes
    ----------
    sphere
        :class:`~supervisory.analysis.absorbing.BoundingSphere` of a long trajectory after its
        transient: a sphere containing the sampled attractor.
    max_ball_ratio
        ``max sqrt(V)/R`` over the samples (``< 1``: inside the analytic ball).
    max_norm
        ``max |m|`` on the attractor (the ``ν`` of the linear mode's ``D`` bound, numerically).
    max_norm_shifted
        ``max |(x, y, z − ρ)|`` (``ν'`` of ``D'``, numerically).
    t_transient, t_long, n_samples
        The run: discarded transient, sampled window, samples.
    """

    sphere: BoundingSphere
    max_ball_ratio: float
    max_norm: float
    max_norm_shifted: float
    t_transient: float
    t_long: float
    n_samples: int

    @property
    def diameter_bound(self) -> float:
        """``2 ×`` the sphere's radius: no two attractor points are farther apart."""
        return 2.0 * self.sphere.radius

    def as_dict(self) -> dict[str, Any]:
        return dict(sphere=self.sphere.as_dict(), max_ball_ratio=self.max_ball_ratio, max_norm=self.max_norm,
                    max_norm_shifted=self.max_norm_shifted, diameter_bound=self.diameter_bound,
                    t_transient=self.t_transient, t_long=self.t_long, n_samples=self.n_samples)


def attractor_sphere(params: Mapping[str, float] | None = None, *, x0=(0.1, 0.0, 0.0), n_starts: int = 6,
                     t_transient: float = 50.0, t_long: float = 500.0, dt: float = 0.005, seed: int = 0,
                     ball: AbsorbingBall | None = None) -> AttractorEstimate:
    """Bounding sphere of the attractor from long trajectories (scipy DOP853, rtol 1e-10).

    ``n_starts`` trajectories (``x0`` and further starts uniform in the absorbing ball), each
    sampled every ``dt`` on ``[t_transient, t_transient + t_long/n_starts]``, approximate the
    attractor; the sphere contains all samples.  It is an *estimate* of the attractor's size,
    not a bound: rare excursions of other trajectories reach a few per cent beyond a sphere
    fitted to a finite sample (tests/test_lorenz_analysis.py measures this).
    """
    from scipy.integrate import solve_ivp

    p = _params(params)
    s, r, b = float(p["sigma"]), float(p["rho"]), float(p["beta"])
    ball = ball or absorbing_ball(p)
    n_starts = max(1, int(n_starts))
    seg = float(t_long) / n_starts
    tt = np.arange(t_transient, t_transient + seg + 0.5 * dt, dt)
    starts = [np.asarray(x0, dtype=float)]
    if n_starts > 1:
        starts += list(sample_initial_states(n_starts - 1, ball, seed=seed)[:, 3:])
    parts = []
    for u0 in starts:
        sol = solve_ivp(_lorenz_rhs(s, r, b), (0.0, tt[-1]), list(map(float, u0)), method="DOP853", t_eval=tt,
                        rtol=1e-10, atol=1e-12)
        if not sol.success:
            raise ConfigError("attractor", f"integration failed: {sol.message}")
        parts.append(sol.y.T)
    X = np.vstack(parts)
    sph = bounding_sphere(X)
    ratio = float(np.sqrt(np.max(ball.V(X)))) / ball.radius
    shifted = X - np.array([0.0, 0.0, r])
    return AttractorEstimate(sph, ratio, float(np.max(np.linalg.norm(X, axis=1))),
                             float(np.max(np.linalg.norm(shifted, axis=1))), float(t_transient), float(t_long),
                             int(X.shape[0]))


# ---------------------------------------------------------------------------------------------
# 2. the modes' estimates
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ModeEstimate:
    """The SIIOS estimate of one Lorenz mode in the paper's form.

    ``|e(t)| <= gain·|e(t0)|·e^{-rate (t − t0)} + gamma·ess sup_{[t0, t)} |input|`` while the
    mode is active and ``|e| <= domain``, with ``|input| <= |d| + nu·|e| + quad·|e|²``.

    Attributes
    ----------
    mode, equation
        The case's mode name and the paper's equation of its control.
    input
        ``"d"`` (cancellation), ``"D"`` (linear) or ``"D'"`` (no control).
    domain
        Largest ``|e|`` for which the estimate is claimed (``inf``: global); the linear control
        is declared for ``|e| <= ε`` only.
    gain, rate, gamma
        ``β(s, t) = gain·s·e^{-rate t}``, ``γ(S) = gamma·S`` on ``S = ess sup|input|``.
    nu, quad
        The input's bound through the master's absorbing ball (0 for ``d`` itself).
    matrix, P, decay, residual, condition
        The LTI part, the Lyapunov matrix, ``a`` with ``MᵀP + PM <= −aP`` and
        ``λmax(MᵀP + PM + aP)``; for cancellation ``P = I/2`` (``V = |e|²/2``).
    source
        How it was obtained.
    """

    mode: str
    equation: str
    input: str
    domain: float
    gain: float
    rate: float
    gamma: float
    nu: float
    quad: float
    matrix: tuple[tuple[float, ...], ...]
    P: tuple[tuple[float, ...], ...]
    decay: float
    residual: float
    condition: float
    source: str

    @property
    def kl(self) -> ExponentialKL:
        return ExponentialKL(self.gain, self.rate, name=self.mode)

    def input_bound(self, d_sup: float, e_max: float) -> float:
        """``|d| + nu·E + quad·E²``: bound of the input while ``|e| <= E``."""
        return float(d_sup) + self.nu * float(e_max) + self.quad * float(e_max) ** 2

    def offset(self, d_sup: float, e_max: float) -> float:
        """``γ(input bound)``: the constant the estimate adds while ``|e| <= E``."""
        return self.gamma * self.input_bound(d_sup, e_max)

    def as_dict(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        d["matrix"] = [list(r) for r in self.matrix]
        d["P"] = [list(r) for r in self.P]
        return d


def _tuple2(M) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(float(v) for v in row) for row in np.asarray(M, dtype=float))


def cancellation_rate(params: Mapping[str, float] | None = None) -> tuple[float, np.ndarray]:
    """``c = λmin(W)`` with ``V' <= −eᵀ W e + eᵀ d`` for the cancellation control (36)."""
    p = _params(params)
    s, b, lam = float(p["sigma"]), float(p["beta"]), float(p["lam"])
    k = math.sqrt((1.0 - lam) * s)
    W = np.array([[s, -k, 0.0], [-k, 1.0, 0.0], [0.0, 0.0, b]])
    return float(np.min(np.linalg.eigvalsh(W))), W


def lorenz_matrices(params: Mapping[str, float] | None = None) -> dict[str, np.ndarray]:
    """``A`` of the linear control (37) and ``A'`` of no control (38) as printed in Section 5.2."""
    p = _params(params)
    s, r, b, al = float(p["sigma"]), float(p["rho"]), float(p["beta"]), float(p["alpha"])
    return dict(linear=np.array([[-s, s, 0.0], [r - al, -1.0, 0.0], [0.0, 0.0, -b]]),
                no_control=np.array([[-s, s, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -b]]))


def mode_estimates(params: Mapping[str, float] | None = None, *, ball: AbsorbingBall, eps: float = 1.0,
                   method: str = "lmi", fraction: float = 0.5) -> dict[str, ModeEstimate]:
    """The three modes' estimates (module notes, item 2).

    Parameters
    ----------
    ball
        The master's absorbing ball (undisturbed or disturbed) that bounds ``D`` and ``D'``.
    eps
        ``ε`` of the linear control's domain (``Δ_2 = ε = 1`` in the paper).
    method, fraction
        For :func:`~supervisory.analysis.lti.lti_iss_estimate` (decay ``a = 2·fraction·σ_min``).
    """
    p = _params(params)
    c, W = cancellation_rate(p)
    # V = |e|²/2: V' <= -c|e|² + |e||d| -> |e|' <= -c|e| + |d|
    Lc = -W + c * np.eye(3)
    out = {
        "cancellation": ModeEstimate(
            "cancellation", "(36)", "d", math.inf, 1.0, c, 1.0 / c, 0.0, 0.0, _tuple2(-W), _tuple2(0.5 * np.eye(3)),
            2.0 * c, float(np.max(np.linalg.eigvalsh(Lc))), 1.0,
            "V = |e|²/2, V' = −eᵀWe + eᵀd exactly (the controls cancel x1, y2, z2), c = λmin(W): "
            "|e(t)| <= |e0| e^{−ct} + ess sup|d|/c"),
    }
    mats = lorenz_matrices(p)
    nu = ball.max_norm  # ‖N(m)‖₂ = |m|
    nu_p = ball.radius + abs(ball.center[2] - float(p["rho"]))  # max |(x, y, z − ρ)| over the ball
    for name, eq, inp, dom, nn in (("linear", "(37)", "D", float(eps), nu), ("no_control", "(38)", "D'", math.inf, nu_p)):
        est: ISSEstimate = lti_iss_estimate(mats[name], fraction=fraction, method=method, name=name)
        out[name] = ModeEstimate(
            name, eq, inp, dom, est.kl.gain, est.kl.rate, est.gamma.coefficient, nn, 0.5, _tuple2(mats[name]),
            _tuple2(est.P), est.decay, est.residual, est.condition,
            f"LMI (31) on {'A' if name == 'linear' else 'A′'} (min κ(P) at a = {est.decay:.4g}, cvxpy) and "
            f"|e(t)| <= √κ|e0|e^(−at/2) + (2√κ/a) ess sup|{inp}|; |{inp} − d| <= {nn:.4g}|e| + |e|²/2 "
            f"through the master's ball" if method == "lmi" else f"shifted Lyapunov equation on {name}")
    return out


@dataclass(frozen=True)
class DBoundCheck:
    """The printed bound ``‖D‖ <= ‖d‖ + 4ε²`` against the linear mode's actual ``D`` (d ≡ 0).

    ``D = e' − A e`` is evaluated with the case's own right-hand side
    (:func:`supervisory.cases.lorenz.lorenz_system`, mode ``linear``) at master states on the
    attractor and errors ``|e| = ε`` along the top singular direction of ``N(m)``.

    Attributes
    ----------
    eps
    max_D
        The largest ``|D|`` found.
    paper_bound
        ``4 ε²``.
    sharp_bound
        ``ν_attr ε + ε²/2`` with ``ν_attr`` the attractor's ``max |m|`` (what holds on it).
    ball_bound
        ``ν ε + ε²/2`` with ``ν`` from the absorbing ball (used by the estimates).
    paper_holds
        ``max_D <= paper_bound``.
    worst_master, worst_error
        Where ``max_D`` was found.
    """

    eps: float
    max_D: float
    paper_bound: float
    sharp_bound: float
    ball_bound: float
    paper_holds: bool
    worst_master: tuple[float, float, float]
    worst_error: tuple[float, float, float]

    def as_dict(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


def check_paper_D_bound(attractor_points, eps: float, *, ball: AbsorbingBall, attractor_max_norm: float,
                        params: Mapping[str, float] | None = None) -> DBoundCheck:
    """Evaluate ``D`` of the linear mode (37) on attractor points (see :class:`DBoundCheck`)."""
    p = _params(params)
    sy = lc.lorenz_system(False, **{k: p[k] for k in lc.PARAMS})
    rhs = sy.modes["linear"].rhs
    A = lorenz_matrices(p)["linear"]
    zero = np.zeros(3)
    best, wm, we = -1.0, None, None
    for m in np.asarray(attractor_points, dtype=float):
        x, y, z = m
        N = np.array([[0.0, 0.0, 0.0], [-z, 0.0, -x], [y, x, 0.0]])
        _, _, Vt = np.linalg.svd(N)
        for sign in (1.0, -1.0):
            e = sign * eps * Vt[0]
            state = np.concatenate([m, m - e])
            f = np.asarray(rhs(0.0, state, zero), dtype=float)
            D = (f[:3] - f[3:]) - A @ e
            v = float(np.linalg.norm(D))
            if v > best:
                best, wm, we = v, m, e
    return DBoundCheck(float(eps), best, 4.0 * eps ** 2, attractor_max_norm * eps + 0.5 * eps ** 2,
                       ball.max_norm * eps + 0.5 * eps ** 2, bool(best <= 4.0 * eps ** 2),
                       tuple(float(v) for v in wm), tuple(float(v) for v in we))


def sample_initial_states(n: int, ball: AbsorbingBall, *, seed: int = 0) -> np.ndarray:
    """``n`` states: master at (39)'s ``(0.1, 0, 0)``, slave uniform in ``ball`` (shape ``(n, 6)``)."""
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(int(n), 3))
    v /= np.linalg.norm(v, axis=1)[:, None]
    r = ball.radius * rng.random(int(n)) ** (1.0 / 3.0)
    slave = np.asarray(ball.center) + v * r[:, None]
    return np.hstack([np.tile(np.asarray(lc.MASTER0, dtype=float), (int(n), 1)), slave])
