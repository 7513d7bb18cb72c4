"""Tableau self-checks, rejection of a broken tableau, and the order of convergence of the compiled kernel."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from supervisory.engine import tableaux as T


def test_tree_counts():
    assert [len(T.rooted_trees(p)) for p in range(1, 9)] == [1, 1, 2, 4, 9, 20, 48, 115]


@pytest.mark.parametrize("tab", [T.DOP853, T.DOPRI5], ids=lambda t: t.name)
def test_self_checks(tab):
    s = tab.n_stages
    assert np.allclose(tab.A.sum(axis=1), tab.C, atol=1e-14, rtol=0)
    assert all(d < 1e-11 for _, d in T.order_defects(tab.A[:s, :s], tab.B, tab.order))
    # not of higher order than claimed (the checks can fail)
    assert T.order_defects(tab.A[:s, :s], tab.B, tab.order + 1)[-1][1] > 1e-6
    for e, p in zip(tab.E, tab.error_orders):
        bh = np.concatenate([tab.B, [0.0]]) - e
        assert all(d < 1e-11 for _, d in T.order_defects(tab.A[:s + 1, :s + 1], bh, p))
    np.testing.assert_allclose(tab.dense_weights(1.0)[:s], tab.B, atol=1e-13)
    assert not tab.A.flags.writeable


def test_matches_scipy_coefficients():
    from scipy.integrate import DOP853, RK45

    assert np.array_equal(T.DOP853.B, DOP853.B)
    assert np.array_equal(T.DOP853.E[0], DOP853.E5) and np.array_equal(T.DOP853.E[1], DOP853.E3)
    assert np.array_equal(T.DOP853.dense, DOP853.D)
    assert np.allclose(T.DOPRI5.B, RK45.B, rtol=0, atol=1e-17)
    assert np.allclose(T.DOPRI5.dense, RK45.P, rtol=0, atol=1e-15)


@pytest.mark.parametrize("field,change", [
    ("B", lambda t: t.B + np.r_[1e-6, np.zeros(t.B.shape[0] - 1)]),
    ("C", lambda t: t.C + np.r_[0.0, 1e-6, np.zeros(t.C.shape[0] - 2)]),
    ("A", lambda t: t.A + np.diag(np.full(t.A.shape[0], 1e-3))),
])
@pytest.mark.parametrize("tab", [T.DOP853, T.DOPRI5], ids=lambda t: t.name)
def test_broken_tableau_rejected(tab, field, change):
    with pytest.raises(T.TableauError):
        dataclasses.replace(tab, **{field: change(tab)})


def test_broken_dense_output_rejected():
    P = np.array(T.DOPRI5.dense)
    P[2, 3] += 1e-5
    with pytest.raises(T.TableauError, match="dense output"):
        dataclasses.replace(T.DOPRI5, dense=P)
    D = np.array(T.DOP853.dense)
    D[1, 5] += 1e-6
    with pytest.raises(T.TableauError):
        dataclasses.replace(T.DOP853, dense=D)


def _fixed_step_error(tab, nsteps):
    """Global error of fixed steps of the compiled kernel on x' = -x + sin t (exact solution known)."""
    import numba as nb

    from supervisory.engine.numba import kernel, primitives

    @nb.njit(primitives.SYSFN_SIG)
    def sysfn(op, m, t, z, out, tab):
        out[0] = -z[0] + math.sin(t)
        out[1] = 0.0
        out[2] = 0.0
        return 0.0

    from supervisory.engine.numba.sysfn import _table_address

    sysfn_py = sysfn
    sysfn = _table_address(sysfn_py)  # the kernels call sysfn through its table (primitives.sys_call)
    A, C, B, E0, E1, Dn = tab.kernel_arrays()
    N = 4
    K = np.zeros((A.shape[0], N))
    y = np.zeros(N)
    y[0] = 1.0
    f = np.zeros(N)
    seg = np.array([-math.inf, math.inf, 0.0])  # no breakpoints (primitives.SEG_*)
    primitives.eval_aug(sysfn, 0, 0, seg, 0.0, y, f)
    yn, work = np.zeros(N), np.zeros(N)
    F = np.zeros((7 if tab.dense_kind == T.DENSE_DOP853 else Dn.shape[1], N))
    T1 = 2.0
    h = T1 / nsteps
    t = 0.0
    mid_err = 0.0
    exact = lambda t: 1.5 * math.exp(-t) + 0.5 * (math.sin(t) - math.cos(t))  # noqa: E731
    out = np.zeros(N)
    for _ in range(nsteps):
        kernel.rk_step(sysfn, 0, 0, seg, t, y, f, h, A, C, B, tab.n_stages, K, yn, work)
        kernel.dense_prepare(sysfn, 0, 0, seg, tab.dense_kind, t, h, y, yn, K, A, C, Dn, tab.n_stages, F, work)
        kernel.dense_eval(tab.dense_kind, t, h, y, F, F.shape[0], t + 0.37 * h, out, 1)
        mid_err = max(mid_err, abs(out[0] - exact(t + 0.37 * h)))
        y[:] = yn
        f[:] = K[tab.n_stages]
        t += h
    return abs(y[0] - exact(T1)), mid_err


@pytest.mark.parametrize("tab", [T.DOP853, T.DOPRI5], ids=lambda t: t.name)
def test_order_of_convergence(tab):
    n1, n2 = (8, 16) if tab.order == 8 else (16, 32)
    e1, d1 = _fixed_step_error(tab, n1)
    e2, d2 = _fixed_step_error(tab, n2)
    p = math.log2(e1 / e2)
    assert tab.order - 0.6 < p < tab.order + 1.0, p
    # the dense output converges with (at least) its own order + 1 locally
    pd = math.log2(d1 / d2)
    assert pd > tab.dense_order - 0.5, pd
