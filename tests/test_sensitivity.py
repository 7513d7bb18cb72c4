"""supervisory.scale.sensitivity: perturbation ensembles (ill-conditioning of a metric)."""

from __future__ import annotations

import numpy as np
import pytest

import supervisory as sv
from supervisory.scale.sensitivity import DEFAULT_EPS, perturbation_ensemble, perturbed_states


def test_perturbed_states_row0_is_x0_and_size_is_eps():
    x0 = np.array([0.1, 0.0, 0.0, -10.0, 10.0, -10.0])
    X = perturbed_states(x0, 50, eps=1e-15, seed=3)
    assert X.shape == (50, 6)
    assert np.array_equal(X[0], x0)
    d = np.abs(X[1:] - x0)
    assert d.max() <= 10.0 * 1e-15 * 6 and d.max() > 0.0  # |ξ| < 6 with overwhelming probability
    assert np.all(d[:, 1] > 0.0)  # zero components are perturbed too (scale max|x0|)
    assert np.array_equal(X, perturbed_states(x0, 50, eps=1e-15, seed=3))  # reproducible
    assert not np.array_equal(X, perturbed_states(x0, 50, eps=1e-15, seed=4))


@pytest.mark.parametrize("kw, field", [
    (dict(x0=[np.nan, 1.0]), "x0"), (dict(x0=[[1.0]]), "x0"), (dict(n=0), "n"), (dict(n=2.5), "n"),
    (dict(eps=-1.0), "eps"), (dict(eps=float("inf")), "eps"),
])
def test_perturbed_states_bad_input(kw, field):
    args = dict(x0=[1.0, 2.0], n=4, eps=DEFAULT_EPS)
    args.update(kw)
    with pytest.raises(sv.ConfigError) as ei:
        perturbed_states(args["x0"], args["n"], args["eps"])
    assert ei.value.field == field


def _decay_system():
    def rhs(t, x, d):
        return (-x[0],)

    def out(x):
        return (x[0],)

    return sv.SwitchedSystem({"a": sv.Mode(rhs)}, out, 1)


def test_well_conditioned_metric_has_tiny_spread_and_exact_statistics():
    # x' = -x: J_e = (1/T) ∫ x0² e^{-2t} dt; perturbing x0 by 1e-15 relative moves it by ~2e-15
    ens = perturbation_ensemble(_decay_system(), sv.FixedMode("a"), [1.0], (0.0, 2.0), n=9, eps=1e-15,
                                rtol=1e-12, atol=1e-14)
    je = ens.metrics["J_e"]
    exact = (1 - np.exp(-4.0)) / 4.0
    assert np.allclose(je, exact, rtol=1e-10)
    sp = ens.spread["J_e"]
    assert sp.relative_spread < 1e-13
    assert sp.nominal == je[0] and sp.median == np.median(je)
    assert (sp.min, sp.max) == (je.min(), je.max())
    assert sp.q10 == pytest.approx(np.quantile(je, 0.1), rel=0, abs=0)
    assert ens.all_completed and ens.n == 9


def test_spread_reflects_perturbation_size():
    # a metric linear in x0² spreads by ~ 2·eps·|ξ|max: eps = 1e-6 gives spread ~1e-6, not ulps
    ens = perturbation_ensemble(_decay_system(), sv.FixedMode("a"), [1.0], (0.0, 2.0), n=33, eps=1e-6,
                                rtol=1e-12, atol=1e-14)
    xi = ens.x0s[:, 0] - 1.0
    expected = (np.max((1 + xi) ** 2) - np.min((1 + xi) ** 2))
    assert ens.spread["J_e"].relative_spread == pytest.approx(expected, rel=1e-4)
