"""TOML scenarios: the same runs as the Python API, every mistake a ConfigError naming the key.

References: direct ``simulate`` / ``sweep`` calls with the objects the scenario describes.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import supervisory as sv
from supervisory.cases import lorenz as L
from supervisory.cases import pendulum as P
from supervisory.io.scenario import build_scenario, run_scenario
from supervisory.io.scenario_schema import load_scenario
from supervisory.scale.sweeps import sweep

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"

LORENZ = """
[system]
case = "lorenz"
disturbed = false
[supervisor]
kind = "hysteresis"
entry_ratio = 0.95
[run]
t_span = [0.0, 4.0]
engine = "numba"
[run.options]
rtol = 1e-9
atol = 1e-12
"""


def test_lorenz_scenario_is_the_python_run():
    r = run_scenario(load_scenario(LORENZ))
    ref = sv.simulate(L.lorenz_system(False), L.lorenz_supervisors(0.95)["supervisory"], L.initial_state("ic7"),
                      (0.0, 4.0), engine="numba", rtol=1e-9, atol=1e-12)
    assert r.metrics["n_switches"] == ref.metrics["n_switches"] > 0
    for k in ("J_e", "J_a", "J_u", "peak_y", "peak_u"):
        assert r.metrics[k] == ref.metrics[k], k
    np.testing.assert_array_equal(r.switches.t, ref.switches.t)


def _factory_lorenz(factory="supervisory.cases.lorenz:lorenz_system", params="rho = 28.0"):
    """LORENZ with the case replaced by a factory, and the partition and x0 a factory needs."""
    text = LORENZ.replace('case = "lorenz"\ndisturbed = false',
                          f'factory = "{factory}"\ndisturbed = false\n' + (f"[system.params]\n{params}" if params else ""))
    text = text.replace('entry_ratio = 0.95', 'levels = [0.1, 1.0, 5.0]\n'
                        'modes = ["no_control", "linear", "cancellation", "no_control"]\nentry_ratio = 0.95')
    return text.replace("[run]\n", "[run]\nx0 = [0.1, 0.0, 0.0, -1.0, 1.0, -1.0]\n")


def test_factory_with_explicit_partition_is_the_case_run():
    text = _factory_lorenz()
    a = run_scenario(load_scenario(text), trust=True)  # a factory: imported and called only when trusted
    b = run_scenario(load_scenario(LORENZ))
    assert a.metrics["J_e"] == b.metrics["J_e"] and a.metrics["n_switches"] == b.metrics["n_switches"]


def test_pendulum_dwell_defaults_are_the_case_supervisor():
    text = """
[system]
case = "pendulum"
[supervisor]
kind = "dwell"
[run]
t_span = [0.0, 6.0]
[run.options]
rtol = 1e-10
atol = 1e-12
"""
    built = build_scenario(load_scenario(text))
    (sup,) = built.supervisors.values()
    assert sup == P.pendulum_supervisors()["hybrid"]  # the case's partition, entry ratio and T_min
    r = run_scenario(built)
    ref = sv.simulate(P.pendulum_system(), P.pendulum_supervisors()["hybrid"], P.X0, (0.0, 6.0), rtol=1e-10,
                      atol=1e-12)
    assert r.metrics["J_e"] == ref.metrics["J_e"] and r.metrics["n_switches"] == ref.metrics["n_switches"] > 0


def test_sweep_scenario_is_the_python_sweep(tmp_path):
    text = LORENZ + f"""
[sweep]
runs = 12
low = [0.1, 0.0, 0.0, -3.0, -3.0, -3.0]
high = [0.1, 0.0, 0.0, 3.0, 3.0, 3.0]
seed = 5
entry_ratios = [0.9, 0.99]
chunk = 5
store = "{tmp_path / 's.zarr'}"
"""
    res = run_scenario(load_scenario(text))
    X = np.random.default_rng(5).uniform([0.1, 0, 0, -3, -3, -3], [0.1, 0, 0, 3, 3, 3], (12, 6))
    sups = {f"r={r:g}": L.lorenz_supervisors(r)["supervisory"] for r in (0.9, 0.99)}
    ref = sweep(L.lorenz_system(False), sups, X, (0.0, 4.0), chunk=5, rtol=1e-9, atol=1e-12)
    assert res.supervisors == ("r=0.9", "r=0.99")
    for f in ("J_e", "J_u", "n_switches", "status_code"):
        np.testing.assert_array_equal(res.dataset[f].values, ref.dataset[f].values, err_msg=f)
    assert run_scenario(load_scenario(text)).chunks_run == 0  # resumed from the store: nothing left


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.name)
def test_examples_build(path):
    built = build_scenario(load_scenario(path))
    assert built.supervisors and built.system.n_state == built.x0.shape[0]


def _bad(text_or_edit):
    return load_scenario(text_or_edit) if isinstance(text_or_edit, str) else text_or_edit


@pytest.mark.parametrize("text, field", [
    ("[system]\ncase = 'lorenz'\n", "scenario.supervisor"),
    ("[system]\ncase = 'mars'\n[supervisor]\nkind = 'fixed'\nmode = 'linear'", "scenario.system.case"),
    ("[system]\n[supervisor]\nkind = 'fixed'\nmode = 'linear'", "scenario.system"),
    ("[system]\ncase = 'lorenz'\nfactory = 'a:b'\n[supervisor]\nkind = 'fixed'\nmode = 'linear'", "scenario.system"),
    ("[system]\ncase = 'lorenz'\ncolour = 1\n[supervisor]\nkind = 'fixed'\nmode = 'linear'",
     "scenario.system.colour"),
    ("[system]\ncase = 'lorenz'\n[supervisor]\nkind = 'sliding'", "scenario.supervisor.kind"),
    ("[system]\ncase = 'lorenz'\n[supervisor]\nkind = 'fixed'", "scenario.supervisor"),
    ("[system]\ncase = 'lorenz'\n[supervisor]\nkind = 'hysteresis'\nlevels = [0.1, 1.0]", "scenario.supervisor"),
    ("[system]\ncase = 'lorenz'\n[supervisor]\nkind = 'hysteresis'\nlevels = ['a']\nmodes = ['x', 'y']",
     "scenario.supervisor.levels[0]"),
    ("[system]\ncase = 'lorenz'\n[supervisor]\nkind = 'hysteresis'\n[run]\nengine = 'gpu'", "scenario.run.engine"),
    ("[system]\ncase = 'lorenz'\n[supervisor]\nkind = 'hysteresis'\n[sweep]\nruns = 0\nlow = [0]\nhigh = [1]",
     "scenario.sweep.runs"),
    ("[system]\ncase = 'lorenz'\n[supervisor]\nkind = 'hysteresis'\n[sweep]\nruns = 2\nlow = [1]\nhigh = [0]",
     "scenario.sweep"),
    ("not toml = = 1", "scenario"),
])
def test_schema_errors_name_the_key(text, field):
    with pytest.raises(sv.ConfigError) as e:
        load_scenario(text)
    assert e.value.field == field


@pytest.mark.parametrize("edit, field", [
    (("entry_ratio = 0.95", "entry_ratio = 1.5"), "scenario.supervisor.entry"),
    (("entry_ratio = 0.95", "levels = [0.1, -1.0, 5.0]\nmodes = ['a', 'b', 'c', 'd']"),
     "scenario.supervisor.levels[1]"),
    (("rtol = 1e-9", "rtol = -1.0"), "scenario.run.options.rtol"),
    (("rtol = 1e-9", "rtol = 1e-9\nwobble = 3"), "scenario.run.options.wobble"),
    (("t_span = [0.0, 4.0]", "t_span = [4.0, 0.0]"), "scenario.run.t_span"),
    (("t_span = [0.0, 4.0]", "t_span = [0.0, 4.0]\nx0 = [1.0, 2.0]"), "scenario.run.x0"),
    (('case = "lorenz"\ndisturbed = false', 'case = "lorenz"\n[system.params]\nwarp = 9'),
     "scenario.system.params.warp"),
])
def test_build_errors_name_the_key(edit, field):
    old, new = edit
    assert old in LORENZ
    with pytest.raises(sv.ConfigError) as e:
        build_scenario(load_scenario(LORENZ.replace(old, new, 1)), trust=True)
    assert e.value.field == field


@pytest.mark.parametrize("factory, params, field", [
    ("supervisory.cases.lorenz:no_such_function", "", "scenario.system.factory"),
    ("supervisory.cases.lorenz:initial_state", "", "scenario.system.disturbed"),  # its signature: no 'disturbed'
    ("supervisory.cases.lorenz:lorenz_system", "warp = 9.0", "scenario.system.params.warp"),  # its own check
    ("supervisory.cases.lorenz:lorenz_system", "", None),
])
def test_factory_errors_name_the_key(factory, params, field):
    text = _factory_lorenz(factory, params)
    with pytest.raises(sv.ConfigError) as e:
        build_scenario(load_scenario(text))  # untrusted: refused whatever the factory
    assert e.value.field == "scenario.system.factory" and "--trust" in str(e.value)
    if field is None:
        assert build_scenario(load_scenario(text), trust=True).system.n_state == 6
        return
    with pytest.raises(sv.ConfigError) as e:
        build_scenario(load_scenario(text), trust=True)
    assert e.value.field == field, str(e.value)


def test_cli_run_json_and_errors(tmp_path, capsys):
    from supervisory.app import cli

    f = tmp_path / "s.toml"
    f.write_text(LORENZ)
    assert cli.main(["run", str(f), "--format", "json"]) == 0
    out = json.loads(capsys.readouterr().out)
    ref = run_scenario(load_scenario(LORENZ))
    assert out["metrics"]["J_e"] == ref.metrics["J_e"] and out["n_switches"] == ref.metrics["n_switches"]
    assert out["status"] == "completed"
    bad = tmp_path / "b.toml"
    bad.write_text(LORENZ.replace("rtol = 1e-9", "rtol = -1.0"))
    for argv in (["run", str(bad)], ["run", str(tmp_path / "missing.toml")], ["run", str(f), "--scheduler", "local:1"]):
        assert cli.main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: ") and err.count("\n") == 1, err
