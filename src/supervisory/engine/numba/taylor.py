"""The Taylor dense output of a linear mode's step and its quadratures' rows (method ``"expm"``).

``x̃(ta + θ h) = e^{M̃ θ h} x̃`` as the polynomial of :func:`.kernel.dense_eval` (:func:`_taylor`), and the rows of
``∫|y|²``, ``∫|u|²`` from the output's and the control's coefficients (:func:`_taylor_quad`), for
:mod:`.expm_loop` (docs/engines.md, "Linear modes, exactly").
"""

from __future__ import annotations

from .primitives import _jit, _jit_inline

NT = 30
"""The most terms of the Taylor dense output (``θ^1 .. θ^NT``; :func:`_taylor` stops where the remainder is
negligible: with ``h ||M̃||_1 ≤ 2`` by 26 terms at the latest, fewer where the state is slow)."""

TAIL_TOL = 2.0 ** -55
"""The Taylor dense output's truncation: remainder ≤ ``TAIL_TOL`` times its largest term (an eighth of an ulp)."""


@_jit_inline
def _matvec_t(AT, r0, n1, cols, v, out):
    """``out[:cols] = AT[r0:r0 + n1, :cols]ᵀ @ v`` (a transposed block: the updates run over ``out``'s index
    innermost, independent and vectorisable, not as one dependent sum per row)."""
    for i in range(cols):
        out[i] = 0.0
    for j in range(n1):
        vj = v[j]
        for i in range(cols):
            out[i] += AT[r0 + j, i] * vj


@_jit
def _taylor(A, rM, n1, n, h, r, xa, F, ak, an, wt, w0, th):
    """The Taylor dense output of the state, ``x̃(ta + θ h) = e^{M̃ θ h} x̃`` for ``0 ≤ θ ≤ th`` (``th ≤ 1``), into ``F``
    (the form of :func:`.kernel.dense_eval`); returns its number of terms ``K``.

    ``F[k, i] = a_{k+1}[i] / h = (M̃ a_k)[i] / (k + 1)`` with ``a_0 = x̃``, ``a_{k+1} = h M̃ a_k / (k + 1)`` (rows
    ``0..n-1``), up to the first ``K ≥ 2`` whose remainder is below :data:`TAIL_TOL` of the largest term, in
    the norm ``|v| = Σ_i wt[w0 + i] |v_i|`` (``wt = 1/S``, ``S`` balancing ``M̃``): with ``r = h ||S^-1 M̃ S||_1``,
    ``|Σ_{k>K} a_k| ≤ |a_K| r / (K + 1 - r)`` (at most ``F``'s rows), the terms and ``r`` taken at ``θ = th``
    (``a_k th^k``, ``r th``: a switch in the step's first points needs fewer terms).  ``A``'s block at ``rM`` holds
    ``M̃ᵀ``.
    """
    nT = F.shape[0]
    rt = r * th
    thk = 1.0
    big = 0.0
    for i in range(n1):
        ak[i] = xa[i]
    for i in range(n):
        big += abs(xa[i]) * wt[w0 + i]
    K = nT
    for k in range(nT):
        _matvec_t(A, rM, n1, n1, ak, an)
        c = 1.0 / (k + 1)
        e = 0.0
        for i in range(n):
            F[k, i] = an[i] * c  # a_{k+1} / h
        for i in range(n1):
            ak[i] = an[i] * c * h
            e += abs(ak[i]) * wt[w0 + i]
        thk *= th
        e *= thk
        if e > big:
            big = e
        if k >= 1 and k + 2 > rt and e * rt <= TAIL_TOL * big * (k + 2 - rt):
            K = k + 1
            break
    return K


@_jit_inline
def _coefficients(AT, r0, p, n1, K, aT, W):
    """``W[q NT + k] = (Cᵀ[r0:r0 + n1, :p]ᵀ a_k)[q]`` for ``k < K`` (``aT[j NT + k] = a_k[j]``): the output's Taylor
    coefficients, each summed over ``j`` in increasing order as by :func:`_matvec_t` (the same bits), the updates
    running over ``k`` innermost (contiguous, vectorisable)."""
    for q in range(p):
        for k in range(K):
            W[q * NT + k] = 0.0
    for j in range(n1):
        for q in range(p):
            c = AT[r0 + j, q]
            for k in range(K):
                W[q * NT + k] += c * aT[j * NT + k]


@_jit_inline
def _square_series(W, p, K, F, col, acc):
    """``F[k, col] = Σ_{i+j=k} W_i·W_j`` (``k < K``, ``W_i`` the coefficients of :func:`_coefficients`): the pairs
    ``i <= j`` in increasing ``i``, each product summed over the outputs in increasing order, a pair ``i < j``
    counted twice (the order of the sums of the plain double loop: the same bits)."""
    for k in range(K):
        F[k, col] = 0.0
    for i in range(K):
        for j in range(i, K - i):
            acc[j] = 0.0
        for q in range(p):
            wi = W[q * NT + i]
            for j in range(i, K - i):
                acc[j] += wi * W[q * NT + j]
        for j in range(i, K - i):
            F[i + j, col] += (1.0 if j == i else 2.0) * acc[j]


@_jit
def _taylor_quad(A, rC, rU, p, mu, n1, n, h, xa, F, K, tail_on, aT, wy, wu, acc):
    """The quadratures' rows of the Taylor dense output (``F[:K, n:n+3]``) from its state rows.

    ``|y|² = |Σ_k θ^k C̃ a_k|²`` integrated term by term: ``F[k, n] = Σ_{i+j=k} (C̃ a_i)·(C̃ a_j) / (k + 1)``
    (``a_0 = x̃``, ``a_k = h F[k-1]``, by component in ``aT``), the same with ``Ũ`` for ``|u|²``, and the tail
    row (``J_a``) when its window is open.  ``A``'s blocks at ``rC``, ``rU`` hold ``C̃ᵀ``, ``Ũᵀ``.
    """
    for k in range(K):
        for j in range(n):
            aT[j * NT + k] = xa[j] if k == 0 else h * F[k - 1, j]
        aT[n * NT + k] = xa[n] if k == 0 else 0.0
    _coefficients(A, rC, p, n1, K, aT, wy)
    _coefficients(A, rU, mu, n1, K, aT, wu)
    _square_series(wy, p, K, F, n, acc)
    _square_series(wu, mu, K, F, n + 1, acc)
    for k in range(K):
        F[k, n] /= k + 1
        F[k, n + 1] /= k + 1
        F[k, n + 2] = F[k, n] if tail_on else 0.0
