"""Method ``"expm"``: what a run with the exact propagators of linear modes needs (docs/engines.md, "Linear modes, exactly").

:func:`check` decides, before any work, whether a request can run with it (a linear family of
:func:`supervisory.models.linear_family` with ``d = 0``, a continuous supervisor, the numba engine) and
verifies that the family's functions are the closed loops its metadata states; :func:`matrices` builds
each mode's arrays (the propagators of the interior points, the quadratures' Van Loan forms) once per
system and step, for :mod:`supervisory.engine.numba.expm_loop`.
"""

from __future__ import annotations

import math
import operator

import numpy as np

from ..core.system import ZERO_DISTURBANCE
from ..core.system import _generated as generated_function
from ..errors import ConfigError

METHOD = "expm"

H_NORM = 2.0
"""A mode's step ``h_m = min(max_step, H_NORM / ||S^-1 M̃ S||_1)`` (``S`` balances ``M̃``) (the Taylor dense output's range: the kernel's
:data:`~supervisory.engine.numba.expm_loop.NT` terms are exact to rounding for ``h ||M̃||_1 ≤ 2``)."""

LEVELS = 4
"""Step levels per mode: ``h_m 2^k``, ``k = 0..3``; a mode climbs one level per quiet step up to the largest
whose interior points are at most ``1 / ρ(M̃)`` and ``1 / (2 max |Im λ|)`` apart (every oscillation of ``|y|``
sampled at least 2π times a period)."""

COAST = 6
"""Coast levels above a mode's highest: ``h_top 2^k``, ``k = 1..COAST`` (at most the span), taken only from a state
where a Lyapunov bound shows that nothing a step records can happen in the mode from there on
(:func:`lyapunov_bounds`; docs/engines.md, "Linear modes, exactly")."""

INFO = 8
"""Entries per mode in the ``B`` array of :func:`matrices`: ``||M̃||_1``, top level, ``||Ũ||_2``, ``σ``, top coast
level, and the bounds ``γ_y``, ``γ_u``, ``γ_x`` of :func:`lyapunov_bounds` (``-1``: none)."""

BOUND_MARGIN = 1e-6
"""The relative margin of the Lyapunov bounds (and of ``√V`` in the kernel): far above their rounding."""

_CHECKED: dict = {}


def check(system, spec, sampled: bool, python_version) -> None:
    """``ConfigError("method")`` unless ``system`` / ``spec`` can run with the exact propagators.

    The family's right-hand sides, controls and output are evaluated at two fixed pseudo-random states and
    compared with ``M X + c``, ``U X + u0``, ``C_s X - r_s`` of its metadata (through ``python_version``: a
    numba dispatcher's Python function, so that nothing compiles here) (a system whose metadata does not
    describe its functions is refused, never simulated with the wrong matrices).  Cached per system.
    """
    if sampled:
        raise ConfigError("method", "'expm' runs a continuous supervisor; a sampled one steps with 'DOP853'")
    fns = fingerprint(system)
    hit = _CHECKED.get(id(system))
    if hit is not None and hit[0] is system and hit[1] is spec and same(hit[2], fns):
        return
    model = system.params.get("model") if isinstance(system.params, dict) else None
    if not (isinstance(model, dict) and model.get("kind") == "linear" and model.get("output") is not None):
        raise ConfigError("method", "'expm' needs a linear family (supervisory.linear_family of a linear plant: "
                                    "matrices or a control.StateSpace); use 'DOP853' for other systems")
    closed = model["closed_loop"]
    n = system.n_state
    if generated_function(system.output) is None:
        raise ConfigError("method", "'expm': system.output is not the function linear_family generated; use 'DOP853'")
    zero_d = getattr(system.disturbance, ZERO_DISTURBANCE, False) or system.disturbance is None
    rng = np.random.default_rng(12345)
    for name in spec.mode_names:
        cl = closed.get(name)
        if cl is None:
            raise ConfigError("method", f"'expm': mode {name!r} is not one of the linear family's modes")
        if cl["E"].size and np.any(cl["E"] != 0.0) and not zero_d:
            raise ConfigError("method", "'expm' integrates d = 0 only (the family has a disturbance); "
                                        "use 'DOP853' with a disturbance")
        mode = system.modes[name]
        # only the functions linear_family generated are known to be the closed loops everywhere (a probe at a
        # few states cannot see a forcing in t or a saturation of a user's own function)
        for fn, what in ((mode.rhs, "rhs"), (mode.control, "control")):
            if fn is not None and generated_function(fn) is None:
                raise ConfigError("method", f"'expm': system.modes[{name!r}].{what} is not a function linear_family "
                                            f"generated (its closed loop is not known exactly); use 'DOP853'")
        rhs, ctl = python_version(mode.rhs), python_version(mode.control)
        for _ in range(2):
            x = rng.standard_normal(n)
            d = np.zeros(cl["E"].shape[1])
            _agree(rhs(0.0, x.copy(), d), cl["A"] @ x + cl["c"], np.abs(cl["A"]) @ np.abs(x) + np.abs(cl["c"]),
                   f"system.modes[{name!r}].rhs")
            if mode.control is not None and cl["U"] is not None:
                _agree(ctl(0.0, x.copy()), cl["U"] @ x + cl["u0"],
                       np.abs(cl["U"]) @ np.abs(x) + np.abs(cl["u0"]), f"system.modes[{name!r}].control")
            Cs, off = model["output"], model["output_offset"]
            _agree(python_version(system.output)(x.copy()), Cs @ x - off, np.abs(Cs) @ np.abs(x) + np.abs(off), "system.output")
    if len(_CHECKED) > 256:
        _CHECKED.clear()
    _CHECKED[id(system)] = (system, spec, fns)


def fingerprint(system) -> tuple:
    """What the exact method reads of ``system``: its functions and its closed loops' metadata, as objects.

    A check or a cache of this module (and the numba driver's arrays) holds while these are the very same
    objects (:func:`same`): a mode replaced, or an entry of ``params["model"]`` swapped, is seen; the
    metadata's arrays are read-only (:func:`~supervisory.models.linear_family`), so that they cannot change
    in place.
    """
    out = [system.output, system.disturbance]
    for nm, md in system.modes.items():
        out += (nm, md.rhs, md.control)
    model = system.params.get("model") if isinstance(system.params, dict) else None
    out.append(model)
    if isinstance(model, dict):
        closed = model.get("closed_loop")
        out += (closed, model.get("output"), model.get("output_offset"))
        if isinstance(closed, dict):
            for nm, cl in closed.items():
                out += (nm, cl)
                if isinstance(cl, dict):
                    try:
                        out += _CLOSED_LOOP_ENTRIES(cl)
                    except KeyError:  # (an entry missing: check() refuses such a family)
                        out += tuple(cl.get(k) for k in _CLOSED_LOOP_KEYS)
    return tuple(out)


_CLOSED_LOOP_KEYS = ("A", "c", "E", "U", "u0")
_CLOSED_LOOP_ENTRIES = operator.itemgetter(*_CLOSED_LOOP_KEYS)


def same(a: tuple, b: tuple) -> bool:
    """Whether two :func:`fingerprint` tuples hold the very same objects (names: equal strings)."""
    if len(a) != len(b):
        return False
    if all(map(operator.is_, a, b)):  # (the usual case, the names the same strings too: one pass in C)
        return True
    return all(x is y or (type(x) is str and x == y) for x, y in zip(a, b))


def _agree(got, want, scale, field):
    g = np.asarray(got, dtype=float).reshape(-1)
    if g.shape != want.shape or not np.all(np.abs(g - want) <= 1e-12 * scale + 1e-300):
        raise ConfigError("method", f"'expm': {field} is not the linear closed loop the family's metadata "
                                    f"(params['model']) describes; use 'DOP853'")


def _van_loan(Mt: np.ndarray, Q: np.ndarray, h: float) -> np.ndarray:
    """``∫_0^h e^{M̃ᵀ τ} Q e^{M̃ τ} dτ`` (Van Loan, 1978: one exponential of a block matrix)."""
    from scipy.linalg import expm

    k = Mt.shape[0]
    Z = np.zeros((2 * k, 2 * k))
    Z[:k, :k] = -Mt.T
    Z[:k, k:] = Q
    Z[k:, k:] = Mt
    E = expm(Z * h)
    W = E[k:, k:].T @ E[:k, k:]
    return 0.5 * (W + W.T)


def lyapunov_bounds(M: np.ndarray, Cs: np.ndarray, U) -> tuple:
    """``(P, γ_y, γ_u, γ_x)``: for ``X' = M X`` and every ``t ≥ 0``, ``|C_s X(t)| ≤ γ_y √V``, ``|U X(t)| ≤ γ_u √V`` and
    ``max_i |X_i(t)| ≤ γ_x √V`` with ``V = X(0)ᵀ P X(0)``; ``None`` when ``M`` is not certified stable.

    ``P`` solves ``Mᵀ P + P M = -I``; it is accepted only when ``P`` is positive definite and the residual
    ``Mᵀ P + P M``, computed, is negative definite with room for its rounding (``V`` then decreases along every
    solution: the bounds hold for all later times, ``|C X|² ≤ λ_max(CᵀC, P) V``).  The ``γ`` carry
    :data:`BOUND_MARGIN`.
    """
    from scipy.linalg import eigh, solve_continuous_lyapunov

    n = M.shape[0]
    if not np.max(np.linalg.eigvals(M).real) < 0.0:  # (not asymptotically stable: no such P)
        return None
    try:
        P = solve_continuous_lyapunov(M.T, -np.eye(n))
    except (ValueError, np.linalg.LinAlgError):  # pragma: no cover - a singular Sylvester operator
        return None
    P = 0.5 * (P + P.T)
    if not np.all(np.isfinite(P)):
        return None
    S = M.T @ P + P @ M
    S = 0.5 * (S + S.T)
    lp = np.linalg.eigvalsh(P)
    room = 64.0 * n * np.finfo(float).eps * float(np.linalg.norm(M, 2)) * float(lp[-1])
    if not (lp[0] > 1e-12 * lp[-1] and np.linalg.eigvalsh(S)[-1] < -max(0.5, 2.0 * room)):
        return None

    def gamma(K):
        if K is None or K.size == 0:
            return 0.0
        return math.sqrt(max(float(eigh(K.T @ K, P, eigvals_only=True)[-1]), 0.0)) * (1.0 + BOUND_MARGIN)

    gx = math.sqrt(float(np.max(np.diag(np.linalg.inv(P))))) * (1.0 + BOUND_MARGIN)  # |X_i|² ≤ (P^-1)_ii V
    return P, gamma(Cs), gamma(U), gx


def _doubled(W: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """``∫_0^{2h} Φᵀ Q Φ`` from ``W = ∫_0^h Φᵀ Q Φ`` and ``phi = Φ(h)``."""
    W2 = W + phi.T @ W @ phi
    return 0.5 * (W2 + W2.T)


_MATS: dict = {}


def matrices(system, spec, n_ev: int, max_step: float, span: float):
    """``(A, C, B, G)``: the arrays of :mod:`supervisory.engine.numba.expm_loop` for every mode of ``spec``.

    Per mode ``m`` (the index in ``spec.mode_names``), with ``n1 = n + 1`` and ``x̃ = [X, σ_m]``:
    ``A[4 m n1:4 (m+1) n1]`` holds ``M̃ᵀ``, ``C̃ᵀ``, ``Ũᵀ`` (``M̃ = [[M, c/σ], [0, 0]]``, ``C̃ = [C_s, -r_s/σ]``,
    ``Ũ = [U, u0/σ]``, zero columns padded) and the Lyapunov matrix ``P`` of :func:`lyapunov_bounds` (a mode
    without affine terms; zeros otherwise); ``G[(m L + k) n1:(m L + k + 1) n1]``
    is ``[Φ(h_m/n_ev)[:n]; Φ(2 h_m/n_ev)[:n]; ...; Φ(h_m)[:n]; W_y; W_u; C̃; C̃ Φ(h_m/n_ev); ...; C̃ Φ(h_m)]ᵀ``
    with ``W`` the quadratic forms of ``∫|y|²`` and ``∫|u|²`` over a step (:func:`_van_loan`) and the outputs at
    the points last (the V-dip screen's); ``C[m L + k]`` the step of level ``k`` (``L = LEVELS + COAST``: the coast levels follow the mode's highest);
    ``B = [rows of C̃, rows of Ũ, L, then per mode the INFO entries ||M̃||_1, its highest level, ||Ũ||_2, σ, its top
    coast level, γ_y, γ_u, γ_x; then per mode the weights 1/S of the norm |S^-1 v|_1]``.
    Cached per system, spec, event points, step limit and span.
    """
    key = (id(system), id(spec), n_ev, max_step, span)
    fp = fingerprint(system)
    hit = _MATS.get(key)
    if hit is not None and hit[0] is system and hit[1] is spec and same(hit[3], fp):
        return hit[2]
    from scipy.linalg import expm, matrix_balance

    model = system.params["model"]
    closed = model["closed_loop"]
    n = system.n_state
    n1 = n + 1
    Cs, off = model["output"], model["output_offset"]
    p = Cs.shape[0]
    mu = max([closed[nm]["U"].shape[0] for nm in spec.mode_names if closed[nm]["U"] is not None], default=0)
    if p > n1 or mu > n1:  # (the blocks of n + 1 columns hold C̃ᵀ and Ũᵀ)
        raise ConfigError("method", f"'expm' needs at most {n1} outputs and controls, got {max(p, mu)}")
    modes = spec.mode_names
    nY = n_ev * n + 2 * n1
    nG = nY + (n_ev + 1) * p
    L = LEVELS + COAST
    A = np.zeros((4 * len(modes) * n1, n1))
    G = np.zeros((len(modes) * L * n1, nG))
    h = np.zeros(len(modes) * L)
    info = np.zeros(INFO * len(modes))
    weights = np.zeros(len(modes) * n1)
    for m, name in enumerate(modes):
        cl = closed[name]
        # the constant component of x̃ = [X, σ]: σ balances the affine column c / σ against M (a set-point of
        # 1e6 would otherwise make ||M̃||_1, and so the steps, a million times what the dynamics need)
        nM, nc = float(np.linalg.norm(cl["A"], 1)), float(np.abs(cl["c"]).sum())
        sig = 1.0 if nc == 0.0 else max(1.0, nc / nM if nM > 0.0 else nc)
        Ct = np.hstack([Cs, -np.asarray(off, float).reshape(-1, 1) / sig])
        Mt = np.zeros((n1, n1))
        Mt[:n, :n] = cl["A"]
        Mt[:n, n] = cl["c"] / sig
        # the norm of the balanced matrix S^-1 M̃ S (S a diagonal of powers of 2, LAPACK's gebal): the Taylor
        # dense output's bound in the norm |S^-1 v|_1 (a non-normal coupling far above the eigenvalues no
        # longer shrinks the steps by as much)
        Mb, (scale, _perm) = matrix_balance(Mt, permute=False, separate=True)
        norm = float(np.linalg.norm(Mb, 1))
        weights[m * n1:(m + 1) * n1] = 1.0 / scale
        # the points at most 1 / ρ(M̃) apart, and 1 / (2 ω) for the fastest oscillation ω = max |Im λ|: s = |C x|
        # oscillates up to twice as fast as the state (|y|² holds the frequencies 2 ω), and each of its periods
        # is sampled 2π times; the levels h0 2^k up to the largest that keeps this (and max_step, span); the
        # base step too, with few event points
        lam = np.linalg.eigvals(Mt) if norm > 0.0 else np.zeros(1)
        rate = max(float(np.max(np.abs(lam))), 2.0 * float(np.max(np.abs(lam.imag))))
        hmax = min(max_step, span, n_ev / rate if rate > 0.0 else math.inf)
        h0 = min(max_step, H_NORM / norm) if norm > 0.0 else max_step
        h0 = min(h0, span, hmax)
        top = 0
        while top + 1 < LEVELS and h0 * 2.0 ** (top + 1) <= hmax:
            top += 1
        Ut = np.zeros((max(mu, 1), n1))
        if cl["U"] is not None:
            Ut[:cl["U"].shape[0], :n] = cl["U"]
            Ut[:cl["U"].shape[0], n] = cl["u0"] / sig
        # the coast levels: a mode without affine terms (its equilibrium 0) certified stable
        homogeneous = nc == 0.0 and not np.any(np.asarray(off) != 0.0) and (
            cl["U"] is None or not np.any(np.asarray(cl["u0"]) != 0.0))
        bounds = lyapunov_bounds(cl["A"], Cs, cl["U"]) if homogeneous else None
        top_c = top
        while bounds is not None and top_c - top < COAST and h0 * 2.0 ** (top_c + 1) <= min(span, max_step):
            top_c += 1
        gam = bounds[1:] if bounds is not None else (-1.0, -1.0, -1.0)
        info[INFO * m:INFO * (m + 1)] = (norm, top, float(np.linalg.norm(Ut, 2)), sig, top_c, *gam)
        r0 = 4 * m * n1
        A[r0:r0 + n1] = Mt.T
        A[r0 + n1:r0 + 2 * n1, :p] = Ct.T
        A[r0 + 2 * n1:r0 + 3 * n1, :Ut.shape[0]] = Ut.T
        if bounds is not None:
            A[r0 + 3 * n1:r0 + 3 * n1 + n, :n] = bounds[0]
        Wy = Wu = phi_prev = None
        for lv in range(top_c + 1):
            hl = h0 * 2.0 ** lv
            h[m * L + lv] = hl
            g = G[(m * L + lv) * n1:(m * L + lv + 1) * n1]
            g[:, nY:nY + p] = Ct.T
            for j in range(1, n_ev + 1):
                phi = expm(Mt * (hl * (j / n_ev))) if j < n_ev else expm(Mt * hl)
                g[:, (j - 1) * n:j * n] = phi[:n].T
                g[:, nY + j * p:nY + (j + 1) * p] = (Ct @ phi).T
            # the quadratic forms: Van Loan's block exponential at the base step, then doubled level by level,
            # W(2h) = W(h) + Φ(h)ᵀ W(h) Φ(h) (Van Loan's own at a long step cancels e^{-M̃ᵀ h} against e^{M̃ h}: a
            # stable mode's loses every digit)
            if phi_prev is None:
                Wy, Wu = _van_loan(Mt, Ct.T @ Ct, hl), _van_loan(Mt, Ut.T @ Ut, hl)
            else:
                Wy, Wu = _doubled(Wy, phi_prev), _doubled(Wu, phi_prev)
            phi_prev = phi
            g[:, n_ev * n:n_ev * n + n1] = Wy
            g[:, n_ev * n + n1:nY] = Wu
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(G))):
        raise ConfigError("method", "'expm': a mode's propagator is not finite (its matrix overflows)")
    out = (np.ascontiguousarray(A), h, np.concatenate([[float(p), float(mu), float(L)], info, weights]),
           np.ascontiguousarray(G))
    if len(_MATS) > 64:
        _MATS.clear()
    _MATS[key] = (system, spec, out, fp)
    return out
