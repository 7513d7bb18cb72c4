"""``sweep``: chunks, several supervisors, a resumable Zarr store, a Dask cluster.

References: :func:`simulate_batch` (itself checked against single runs in test_batch.py)
and the uninterrupted local sweep; quantiles against numpy on the stored arrays.
"""

from __future__ import annotations

import numpy as np
import pytest

import supervisory as sv
from supervisory.cases import lorenz as L
from supervisory.scale.sweeps import sweep

KW = dict(rtol=1e-9, atol=1e-12)
T_SPAN = (0.0, 3.0)
FIELDS = ("J_e", "J_a", "J_u", "peak_y", "peak_u", "min_gap", "t_final", "n_switches", "status_code", "n_steps",
          "n_rhs", "initial_interval", "final_interval")


@pytest.fixture(scope="module")
def setup():
    system = L.lorenz_system(False)
    sups = {"r=0.95": L.lorenz_supervisors(0.95)["supervisory"], "linear": L.lorenz_supervisors(0.99)["linear"]}
    rng = np.random.default_rng(7)
    X = np.column_stack([np.tile(L.MASTER0, (21, 1)), rng.uniform(-3.0, 3.0, (21, 3))])
    return system, sups, X


@pytest.fixture(scope="module")
def local(setup):
    system, sups, X = setup
    return sweep(system, sups, X, T_SPAN, chunk=8, **KW)


def _same(a, b):
    for f in FIELDS:
        np.testing.assert_array_equal(a.dataset[f].values, b.dataset[f].values, err_msg=f)


def test_local_sweep_equals_batches(setup, local):
    system, sups, X = setup
    assert local.supervisors == ("r=0.95", "linear")
    assert local.chunks_run == 2 * 3 and local.chunks_skipped == 0
    for name, sup in sups.items():
        b = sv.simulate_batch(system, sup, X, T_SPAN, **KW)
        row = local.dataset.sel(supervisor=name)
        for k in ("J_e", "J_a", "J_u", "peak_y", "peak_u", "min_gap", "t_final"):
            np.testing.assert_array_equal(row[k].values, b.metrics[k], err_msg=k)
        np.testing.assert_array_equal(row["n_switches"].values, b.n_switches)
        np.testing.assert_array_equal(row["status"].values.astype(str), b.status.astype(str))
    np.testing.assert_array_equal(local.dataset["x0"].values, X)
    # the supervisory runs do switch (the test is not about empty logs)
    assert local.dataset["n_switches"].sel(supervisor="r=0.95").values.max() > 0


def test_chunk_size_does_not_change_the_numbers(setup, local):
    system, sups, X = setup
    _same(sweep(system, sups, X, T_SPAN, chunk=5, workers=1, **KW), local)


def test_summary_quantiles(local):
    s = local.summary(metrics=("J_e", "n_switches"), quantiles=(0.25, 0.5))
    for k, name in enumerate(local.supervisors):
        ok = local.dataset["status_code"].values[k] == 0
        v = local.dataset["J_e"].values[k][ok]
        assert s[name]["J_e"][0.5] == pytest.approx(float(np.median(v)), rel=0, abs=0)
        assert s[name]["J_e"][0.25] == float(np.quantile(v, 0.25))
        assert sum(s[name]["status"].values()) == s[name]["runs"] == 21


def test_plot_histograms_hold_the_completed_runs(local):
    ax = local.plot("J_e", bins=10)
    patches = ax.patches  # one step histogram per supervisor
    assert len(patches) == len(local.supervisors)
    edges = np.geomspace(float(local.dataset["J_e"].min()), float(local.dataset["J_e"].max()), 11)
    for k, name in enumerate(local.supervisors):
        counts, _ = np.histogram(local.dataset["J_e"].values[k], bins=edges)
        verts = patches[k].get_xy()  # the step outline: heights at the bin edges
        assert int(round(max(verts[:, 1]))) == int(counts.max())
        assert ax.get_legend().get_texts()[k].get_text() == f"{name} (21 runs)"
    with pytest.raises(sv.ConfigError, match="metric"):
        local.plot("J_x")


def test_store_roundtrip_and_nothing_rerun(setup, local, tmp_path):
    system, sups, X = setup
    store = str(tmp_path / "s.zarr")
    first = sweep(system, sups, X, T_SPAN, chunk=8, store=store, **KW)
    assert first.chunks_run == 6
    again = sweep(system, sups, X, T_SPAN, chunk=8, store=store, **KW)
    assert again.chunks_run == 0 and again.chunks_skipped == 6
    _same(again, local)


class _Stop(Exception):
    pass


def test_interrupted_sweep_resumes_where_it_stopped(setup, local, tmp_path):
    system, sups, X = setup
    store = str(tmp_path / "r.zarr")
    seen = []

    def stop_after_two(done, total):
        seen.append((done, total))
        if done == 2:
            raise _Stop()

    with pytest.raises(_Stop):
        sweep(system, sups, X, T_SPAN, chunk=8, store=store, progress=stop_after_two, **KW)
    import xarray as xr

    assert int(xr.open_zarr(store, consolidated=False)["done"].values.sum()) == 2
    assert seen[0] == (0, 6)  # reported once before the first chunk
    again = []
    rest = sweep(system, sups, X, T_SPAN, chunk=8, store=store, progress=lambda d, t: again.append((d, t)), **KW)
    assert rest.chunks_skipped == 2 and rest.chunks_run == 4
    # the resumed chunks count as done from the first report on; then one report per chunk computed
    assert again == [(2, 6), (3, 6), (4, 6), (5, 6), (6, 6)]
    _same(rest, local)


def test_a_chunk_not_flagged_done_is_recomputed(setup, local, tmp_path):
    system, sups, X = setup
    store = str(tmp_path / "c.zarr")
    sweep(system, sups, X, T_SPAN, chunk=8, store=store, **KW)
    import xarray as xr

    ds = xr.open_zarr(store, consolidated=False).load()
    ds["J_e"].values[1, 8:16] = np.nan  # a chunk written but not flagged: its numbers are not trusted
    ds["done"].values[1, 1] = False
    ds[["J_e", "done"]].drop_vars(["supervisor", "run"]).to_zarr(store, mode="r+", consolidated=False)
    again = sweep(system, sups, X, T_SPAN, chunk=8, store=store, **KW)
    assert again.chunks_run == 1
    _same(again, local)


def test_a_store_of_another_sweep_is_refused(setup, tmp_path):
    system, sups, X = setup
    store = str(tmp_path / "o.zarr")
    sweep(system, sups, X[:5], T_SPAN, chunk=8, store=store, **KW)
    for kwargs in (dict(x0s=X[:6]), dict(t_span=(0.0, 2.0)), dict(extra=dict(rtol=1e-8))):
        x0s = kwargs.get("x0s", X[:5])
        ts = kwargs.get("t_span", T_SPAN)
        opts = {**KW, **kwargs.get("extra", {})}
        with pytest.raises(sv.ConfigError, match="store"):
            sweep(system, sups, x0s, ts, chunk=8, store=store, **opts)
    other = {"r=0.99": L.lorenz_supervisors(0.99)["supervisory"], "linear": sups["linear"]}
    with pytest.raises(sv.ConfigError, match="store"):
        sweep(system, other, X[:5], T_SPAN, chunk=8, store=store, **KW)
    with pytest.raises(sv.ConfigError) as e:  # the same sweep with another chunk size: the flags would not match
        sweep(system, sups, X[:5], T_SPAN, chunk=3, store=store, **KW)
    assert e.value.field == "chunk"
    (tmp_path / "junk").mkdir()
    with pytest.raises(sv.ConfigError, match="store"):
        sweep(system, sups, X[:5], T_SPAN, store=str(tmp_path / "junk"), **KW)


def test_dask_cluster_gives_the_same_numbers(setup, local, tmp_path):
    distributed = pytest.importorskip("distributed")
    system, sups, X = setup
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=True, dashboard_address=None) as cl, \
            distributed.Client(cl) as client:
        seen = []
        res = sweep(system, sups, X, T_SPAN, chunk=8, client=client, store=str(tmp_path / "d.zarr"),
                    progress=lambda d, t: seen.append((d, t)), **KW)
    assert res.chunks_run == 6
    assert res.info["scheduler"].startswith("tcp://")
    assert seen == [(k, 6) for k in range(7)]  # progress on Dask too: once at the start, then per chunk arrived
    _same(res, local)


@pytest.mark.parametrize("kwargs, field", [
    (dict(chunk=0), "chunk"),
    (dict(chunk=2.5), "chunk"),
    (dict(x0s=np.zeros((3, 5))), "x0s"),
    (dict(x0s=np.zeros((0, 6))), "x0s"),
    (dict(x0s=np.array([[0.1, 0, 0, np.nan, 0, 0]])), "x0s[0, 3]"),
    (dict(supervisor="hysteresis"), "supervisor"),
    (dict(supervisor={}), "supervisor"),
    (dict(supervisor={"a": 3}), "supervisor['a']"),
    (dict(store=3), "store"),
    (dict(client=object()), "client"),
    (dict(progress=5), "progress"),
    (dict(engine="gpu"), "engine"),
    (dict(workers=0), "workers"),
    (dict(keep_log=True), "keep_log"),
    (dict(t_span=(1.0, 0.0)), "t_span"),
    (dict(rtol=-1.0), "rtol"),
    (dict(resume="yes"), "resume"),
    (dict(resume=None), "resume"),
    (dict(key=""), "key"),
    (dict(key=3), "key"),
])
def test_bad_input_is_a_config_error_naming_the_field(setup, kwargs, field):
    system, sups, X = setup
    args = dict(system=system, supervisor=sups, x0s=X, t_span=T_SPAN)
    for k in ("supervisor", "x0s", "t_span"):
        if k in kwargs:
            args[k] = kwargs.pop(k)
    with pytest.raises(sv.ConfigError) as e:
        sweep(args["system"], args["supervisor"], args["x0s"], args["t_span"], **{**KW, **kwargs})
    assert e.value.field == field


# ----------------------------------------------------------------------------- the store's identity

def _make(k):
    def rhs(t, x, d):
        return (-k * x[0] - x[1], x[0] - k * x[1])
    return rhs


def _out(x):
    return (x[0],)


def _small(k=0.1, rhs=None):
    r = rhs if rhs is not None else _make(k)
    return sv.SwitchedSystem({"a": sv.Mode(r), "b": sv.Mode(_make(2.0))}, _out, 2)


SMALL_SUP = {"h": sv.HysteresisSupervisor(sv.Partition([0.5], ["a", "b"], entry=0.9))}
SMALL_X = np.random.default_rng(0).uniform(-2, 2, (12, 2))
SMALL = dict(chunk=6, engine="scipy")


def test_a_changed_closure_dwell_callable_or_factory_global_is_refused(tmp_path):
    store = str(tmp_path / "k.zarr")
    first = sweep(_small(0.1), SMALL_SUP, SMALL_X, (0.0, 10.0), store=store, **SMALL)
    again = sweep(_small(0.1), SMALL_SUP, SMALL_X, (0.0, 10.0), store=store, **SMALL)  # rebuilt, equal
    assert again.chunks_skipped == 2 and again.info["identity"] == "fingerprint"
    _same(again, first)
    with pytest.raises(sv.ConfigError, match="system changed") as e:  # a changed global of the factory
        sweep(_small(2.0), SMALL_SUP, SMALL_X, (0.0, 10.0), store=store, **SMALL)
    assert e.value.field == "store"
    # a dwell callable's closure
    part = sv.Partition([0.5], ["a", "b"], entry=0.9)

    def dwell(c):
        return lambda q, s: c * (q + 1)
    store2 = str(tmp_path / "dw.zarr")
    sweep(_small(), {"d": sv.DwellTimeSupervisor(part, dwell(0.2))}, SMALL_X, (0.0, 5.0), store=store2, **SMALL)
    assert sweep(_small(), {"d": sv.DwellTimeSupervisor(part, dwell(0.2))}, SMALL_X, (0.0, 5.0), store=store2,
                 **SMALL).chunks_skipped == 2
    with pytest.raises(sv.ConfigError, match=r"supervisor\['d'\] changed"):
        sweep(_small(), {"d": sv.DwellTimeSupervisor(part, dwell(0.3))}, SMALL_X, (0.0, 5.0), store=store2, **SMALL)


K_GLOBAL = {"k": 0.1}


def _factory(k=0.1):
    return _small(k * K_GLOBAL["k"] * 10.0)


def test_a_factory_is_fingerprinted_with_the_globals_it_reads(tmp_path):
    store = str(tmp_path / "f.zarr")
    ks = np.repeat([0.1, 0.2], 6)
    sweep(_factory, SMALL_SUP, SMALL_X[0], (0.0, 5.0), params={"k": ks}, store=store, **SMALL)
    assert sweep(_factory, SMALL_SUP, SMALL_X[0], (0.0, 5.0), params={"k": ks}, store=store,
                 **SMALL).chunks_skipped == 2
    K_GLOBAL["k"] = 0.2
    try:
        with pytest.raises(sv.ConfigError, match="system changed"):
            sweep(_factory, SMALL_SUP, SMALL_X[0], (0.0, 5.0), params={"k": ks}, store=store, **SMALL)
    finally:
        K_GLOBAL["k"] = 0.1
    many = np.linspace(0.1, 0.2, 1200)  # a long parameter column: by content, not by its (abridged) repr
    other = many.copy()
    other[600] += 1e-9
    X1 = np.tile(SMALL_X[0], (1200, 1))
    from supervisory.scale.store import data_key

    assert data_key(_factory, SMALL_SUP, X1, (0, 1), "scipy", "DOP853", {}, {"k": many}) != \
        data_key(_factory, SMALL_SUP, X1, (0, 1), "scipy", "DOP853", {}, {"k": other})


class _Counter:  # a mutable object read by the rhs: no stable fingerprint
    def __init__(self):
        self.k = 0.1


COUNTER = _Counter()


def _opaque_rhs(t, x, d):
    return (-COUNTER.k * x[0] - x[1], x[0] - COUNTER.k * x[1])


def test_without_a_fingerprint_a_new_store_works_and_resuming_needs_force(tmp_path):
    store = str(tmp_path / "u.zarr")
    system = _small(rhs=_opaque_rhs)
    with pytest.warns(RuntimeWarning, match="resume='force'"):
        first = sweep(system, SMALL_SUP, SMALL_X, (0.0, 10.0), store=store, **SMALL)
    assert first.chunks_run == 2 and first.info["identity"] == "none"
    with pytest.raises(sv.ConfigError) as e:
        sweep(system, SMALL_SUP, SMALL_X, (0.0, 10.0), store=store, **SMALL)
    msg = str(e.value)
    assert e.value.field == "store" and "resume='force'" in msg and "COUNTER" in msg
    with pytest.raises(sv.ConfigError) as e:  # a key cannot vouch for a store written without one
        sweep(system, SMALL_SUP, SMALL_X, (0.0, 10.0), store=store, key="v1", **SMALL)
    assert e.value.field == "key"
    forced = sweep(system, SMALL_SUP, SMALL_X, (0.0, 10.0), store=store, resume="force", **SMALL)
    assert forced.chunks_skipped == 2 and forced.info["resume"] == "force"
    _same(forced, first)
    assert sweep(system, SMALL_SUP, SMALL_X, (0.0, 10.0), **SMALL).chunks_run == 2  # no store: nothing to check


def test_a_user_key_is_the_identity_of_the_functions(tmp_path):
    store = str(tmp_path / "key.zarr")
    system = _small(rhs=_opaque_rhs)
    first = sweep(system, SMALL_SUP, SMALL_X, (0.0, 10.0), store=store, key="model v1", **SMALL)
    assert first.info["identity"] == "key"
    again = sweep(system, SMALL_SUP, SMALL_X, (0.0, 10.0), store=store, key="model v1", **SMALL)
    assert again.chunks_skipped == 2
    _same(again, first)
    for kw in (dict(key="model v2"), {}):
        with pytest.raises(sv.ConfigError, match="model v1") as e:
            sweep(system, SMALL_SUP, SMALL_X, (0.0, 10.0), store=store, **kw, **SMALL)
        assert e.value.field == "key"
    with pytest.raises(sv.ConfigError, match="different sweep"):  # the key replaces the functions only
        sweep(system, SMALL_SUP, SMALL_X[:6], (0.0, 10.0), store=store, key="model v1", **SMALL)


def test_force_resumes_other_functions_with_a_warning_but_not_other_data(tmp_path):
    store = str(tmp_path / "force.zarr")
    first = sweep(_small(0.1), SMALL_SUP, SMALL_X, (0.0, 10.0), store=store, **SMALL)
    with pytest.warns(RuntimeWarning, match="force"):
        forced = sweep(_small(2.0), SMALL_SUP, SMALL_X, (0.0, 10.0), store=store, resume="force", **SMALL)
    _same(forced, first)  # the stored numbers, as documented: the caller's responsibility
    for kw in (dict(x0s=SMALL_X[:6]), dict(t_span=(0.0, 5.0))):
        with pytest.raises(sv.ConfigError, match="different sweep"):
            sweep(_small(0.1), SMALL_SUP, kw.get("x0s", SMALL_X), kw.get("t_span", (0.0, 10.0)), store=store,
                  resume="force", **SMALL)
    with pytest.raises(sv.ConfigError) as e:
        sweep(_small(0.1), SMALL_SUP, SMALL_X, (0.0, 10.0), store=store, resume=False, **SMALL)
    assert e.value.field == "resume"


# ----------------------------------------------------------------------------- the command


def test_cli_sweep_json_matches_the_library(capsys):
    import json

    from supervisory.app import cli

    code = cli.main(["sweep", "lorenz", "--runs", "6", "--ratios", "0.95,0.99", "--horizon", "2", "--seed", "3",
                     "--chunk", "4", "--format", "json"])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    rng = np.random.default_rng(3)
    X = np.column_stack([np.tile(L.MASTER0, (6, 1)), rng.uniform(-15.0, 15.0, (6, 3))])
    sups = {f"r={r:g}": L.lorenz_supervisors(r)["supervisory"] for r in (0.95, 0.99)}
    ref = sweep(L.lorenz_system(False), sups, X, (0.0, 2.0), chunk=4, **KW).summary()
    assert set(out["summary"]) == {"r=0.95", "r=0.99"}
    for name in ref:
        for m in ("J_e", "J_a", "J_u", "n_switches"):
            for q, v in ref[name][m].items():
                assert out["summary"][name][m][str(q)] == v
    assert out["chunks_run"] == 4


@pytest.mark.parametrize("argv", [
    ["sweep", "lorenz", "--runs", "0"],
    ["sweep", "lorenz", "--ratios", "1.5", "--runs", "2"],
    ["sweep", "lorenz", "--chunk", "0", "--runs", "2"],
    ["sweep", "lorenz", "--scheduler", "local:zero", "--runs", "2"],
    ["sweep", "pendulum"],
    ["sweep", "lorenz", "--format", "yaml"],
])
def test_cli_sweep_bad_input_exit_2_one_line(argv, capsys):
    from supervisory.app import cli

    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and "Traceback" not in err
