"""``simulate_batch(..., params=...)``: per-run parameters through a system factory.

Every run must give exactly the numbers of ``simulate`` on ``factory(**params_of_that_run)``
(the reference is the single-run path, on both engines), runs with equal parameters share one
system, and every bad input is a ``ConfigError`` naming the field before any run starts.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import supervisory as sv
from supervisory.cases import lorenz as L
from supervisory.errors import ConfigError

SUP = L.lorenz_supervisors(0.99)["supervisory"]
KW = dict(rtol=1e-9, atol=1e-12)
ALPHA = [20.0, 28.0, 28.0, 40.0, 20.0, 28.0]
DIST = [False, True, False, True, False, False]


def _single(engine, r, x0, T=8.0):
    system = L.lorenz_system(alpha=ALPHA[r], disturbed=DIST[r])
    return sv.simulate(system, SUP, x0, (0.0, T), engine=engine, keep_log=False, **KW)


@pytest.mark.parametrize("engine", ["numba", "scipy"])
def test_every_run_is_the_single_run_of_its_parameters(engine):
    rng = np.random.default_rng(3)
    X = np.tile(L.initial_state("ic7"), (len(ALPHA), 1))
    X[:, 3:] = rng.uniform(-5.0, 5.0, (len(ALPHA), 3))
    b = sv.simulate_batch(L.lorenz_system, SUP, X, (0.0, 8.0), params=dict(alpha=ALPHA, disturbed=DIST),
                          engine=engine, workers=2, **KW)
    assert b.info["systems"] == 4  # (20, F), (28, T), (28, F), (40, T)
    assert len(b) == len(ALPHA)
    for r in range(len(ALPHA)):
        s = _single(engine, r, X[r])
        for k in b.metrics:
            assert b.metrics[k][r] == s.metrics[k] or (math.isnan(s.metrics[k]) and math.isnan(b.metrics[k][r])), k
        assert b.n_switches[r] == s.n_switches
        assert b.n_steps[r] == s.n_steps
        assert b.status[r] == s.status.value
    # the parameters change the runs (alpha is the linear controller's gain)
    assert len(set(np.round(b.metrics["J_u"], 6))) >= 4


def test_one_state_for_every_run_and_xarray_labels():
    b = sv.simulate_batch(L.lorenz_system, SUP, L.initial_state("ic8"), (0.0, 5.0),
                          params={"alpha": np.array(ALPHA), "disturbed": DIST}, **KW)
    np.testing.assert_array_equal(b.x0, np.tile(L.initial_state("ic8"), (len(ALPHA), 1)))
    np.testing.assert_array_equal(b.params["alpha"], ALPHA)
    ds = b.to_xarray()
    np.testing.assert_array_equal(ds["alpha"].values, ALPHA)
    np.testing.assert_array_equal(ds["disturbed"].values, DIST)
    # equal parameters, equal initial state: equal runs
    assert b.metrics["J_e"][0] == b.metrics["J_e"][4]
    assert b.metrics["J_e"][2] == b.metrics["J_e"][5]


def _bad(**kw):
    args = dict(system=L.lorenz_system, supervisor=SUP, x0s=L.initial_state("ic7"), t_span=(0.0, 1.0),
                params=dict(alpha=[20.0, 30.0]))
    args.update(kw)
    with pytest.raises(ConfigError) as ei:
        sv.simulate_batch(args.pop("system"), args.pop("supervisor"), args.pop("x0s"), args.pop("t_span"), **args)
    return ei.value.field


def test_bad_params_are_config_errors():
    assert _bad(system=L.lorenz_system(False)) == "system"  # a system, not a factory
    assert _bad(params=[1.0, 2.0]) == "params"
    assert _bad(params={}) == "params"
    assert _bad(params=dict(alpha=[20.0], beta=[1.0, 2.0])) == "params"
    assert _bad(params=dict(alpha=20.0)) == "params['alpha']"
    assert _bad(params=dict(alpha=[[1.0], [2.0]])) == "params['alpha']"
    assert _bad(params=dict(gain=[1.0, 2.0])) == "gain"  # lorenz_system has no such parameter
    assert _bad(system=lambda alpha: L.lorenz_system(alpha=alpha), params=dict(beta=[1.0, 2.0])) == "params"
    assert _bad(x0s=np.zeros((3, 6))) == "x0s"
    assert _bad(system=lambda alpha: "not a system") == "system"
    assert _bad(rtol=-1.0) == "rtol"
    assert _bad(engine="fortran") == "engine"
    assert _bad(workers=0) == "workers"


def test_a_bad_later_system_stops_before_any_run(monkeypatch):
    # the second parameter set makes the output non-finite at x0: nothing may run before the error
    calls = []
    from supervisory.scale import batch as B

    real = B._batch
    monkeypatch.setattr(B, "_batch", lambda *a, **k: calls.append(1) or real(*a, **k))

    def factory(scale):
        base = L.lorenz_system(False)
        out = base.output

        def output(x):
            y = out(x)
            return (y[0] * scale, y[1], y[2])

        return sv.SwitchedSystem(dict(base.modes), output, 6, base.disturbance)

    with pytest.raises(ConfigError) as ei:
        sv.simulate_batch(factory, SUP, L.initial_state("ic7"), (0.0, 1.0), params=dict(scale=[1.0, math.inf]),
                          engine="scipy", **KW)
    assert ei.value.field == "system.output(x0)"
    assert calls == []


# ------------------------------------------------------------------------------------- sweep with params


def test_sweep_with_params_equals_the_batches_and_resumes(tmp_path):
    from supervisory.scale.sweeps import sweep

    sups = {"r=0.95": L.lorenz_supervisors(0.95)["supervisory"], "linear": L.lorenz_supervisors(0.99)["linear"]}
    params = dict(alpha=ALPHA, disturbed=DIST)
    store = str(tmp_path / "p.zarr")
    res = sweep(L.lorenz_system, sups, L.initial_state("ic7"), (0.0, 3.0), params=params, chunk=4, store=store,
                **KW)
    assert res.chunks_run == 2 * 2
    np.testing.assert_array_equal(res.dataset["alpha"].values, ALPHA)
    np.testing.assert_array_equal(res.dataset["disturbed"].values, DIST)
    for name, sup in sups.items():
        b = sv.simulate_batch(L.lorenz_system, sup, L.initial_state("ic7"), (0.0, 3.0), params=params, **KW)
        for k in ("J_e", "J_a", "J_u", "peak_u"):
            np.testing.assert_array_equal(res.dataset[k].sel(supervisor=name).values, b.metrics[k], err_msg=k)
        np.testing.assert_array_equal(res.dataset["n_switches"].sel(supervisor=name).values, b.n_switches)
    again = sweep(L.lorenz_system, sups, L.initial_state("ic7"), (0.0, 3.0), params=params, chunk=4, store=store,
                  **KW)
    assert again.chunks_run == 0 and again.chunks_skipped == 4
    np.testing.assert_array_equal(again.dataset["J_e"].values, res.dataset["J_e"].values)
    # other parameters: another sweep, refused by the store
    with pytest.raises(ConfigError) as ei:
        sweep(L.lorenz_system, sups, L.initial_state("ic7"), (0.0, 3.0), params=dict(alpha=ALPHA[::-1], disturbed=DIST),
              chunk=4, store=store, **KW)
    assert ei.value.field == "store"
    with pytest.raises(ConfigError) as ei:
        sweep(L.lorenz_system(False), sups, L.initial_state("ic7"), (0.0, 3.0), params=params, **KW)
    assert ei.value.field == "system"
