"""simulate_batch: equal to the runs one by one, xarray conversion, one worker vs all."""

from __future__ import annotations

import numpy as np
import pytest

import supervisory as sv
from supervisory.cases import lorenz as L

KW = dict(rtol=1e-9, atol=1e-12)


@pytest.fixture(scope="module")
def case():
    rng = np.random.default_rng(7)
    X = np.column_stack([np.tile(L.MASTER0, (12, 1)), rng.uniform(-15, 15, (12, 3))])
    return L.lorenz_system(True), L.lorenz_supervisors(0.99)["supervisory"], X


def test_batch_equals_single_runs(case):
    system, sup, X = case
    b = sv.simulate_batch(system, sup, X, (0.0, 6.0), settle_level=0.5, **KW)
    assert len(b) == X.shape[0]
    for r in range(X.shape[0]):
        s = sv.simulate(system, sup, X[r], (0.0, 6.0), engine="numba", settle_level=0.5, **KW)
        for k, v in b.metrics.items():
            assert v[r] == s.metrics[k], (r, k)
        assert b.n_switches[r] == len(s.switches) == s.metrics["n_switches"]
        assert b.status[r] == s.status.value
        assert b.n_steps[r] == s.n_steps


def test_batch_equals_single_runs_dopri5(case):
    # the generic-tableau copy of the kernel (engine/numba/loop.KERNELS[False, False]) through the one batch
    # kernel, which calls it at its address: the numbers of the runs one by one
    system, sup, X = case
    b = sv.simulate_batch(system, sup, X[:4], (0.0, 3.0), method="DOPRI5", workers=2, **KW)
    for r in range(4):
        s = sv.simulate(system, sup, X[r], (0.0, 3.0), engine="numba", method="DOPRI5", **KW)
        for k, v in b.metrics.items():
            assert v[r] == s.metrics[k], (r, k)
        assert b.n_steps[r] == s.n_steps and b.n_rhs[r] == s.n_rhs


def test_workers_one_equals_all(case):
    system, sup, X = case
    b1 = sv.simulate_batch(system, sup, X, (0.0, 6.0), workers=1, **KW)
    b2 = sv.simulate_batch(system, sup, X, (0.0, 6.0), workers=None, **KW)
    assert b1.info["workers"] == 1
    for k in b1.metrics:
        np.testing.assert_array_equal(b1.metrics[k], b2.metrics[k])
    np.testing.assert_array_equal(b1.n_switches, b2.n_switches)


def test_statuses_and_xarray(case):
    system, sup, X = case
    b = sv.simulate_batch(system, sup, X[:4], (0.0, 6.0), max_switches=5, **KW)
    assert set(b.status) <= {"completed", "max_switches"}
    assert "max_switches" in set(b.status)
    assert np.all(b.n_switches <= 5)
    ds = b.to_xarray()
    assert ds.sizes["run"] == 4 and ds.sizes["state"] == 6
    np.testing.assert_array_equal(ds["J_e"].values, b.metrics["J_e"])
    assert list(ds["status"].values) == list(b.status)


def test_batch_bad_input(case):
    system, sup, X = case
    with pytest.raises(sv.ConfigError, match="x0s"):
        sv.simulate_batch(system, sup, X[:, :3], (0.0, 1.0))
    with pytest.raises(sv.ConfigError, match="workers"):
        sv.simulate_batch(system, sup, X, (0.0, 1.0), workers=0)
