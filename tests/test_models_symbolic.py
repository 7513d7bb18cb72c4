"""Symbolic modes (supervisory.models.symbolic): safe parsing, and the case studies rebuilt from expressions.

The references are the case studies' hand-written functions (supervisory.cases), run through the same
engine: the symbolic family must give the same switches and metrics.
"""

from __future__ import annotations

import builtins
import math
import os
import time

import numpy as np
import pytest

import supervisory as sv
from supervisory.cases import lorenz as L
from supervisory.cases import pendulum as Pd
from supervisory.models import parse_expressions, symbolic_family

STATES = ["x1", "x2", "z1", "z2"]


@pytest.fixture
def sentinel(tmp_path, monkeypatch):
    """A side effect any executed expression would leave: a builtin that records its call, and a file."""
    calls = []
    monkeypatch.setattr(builtins, "sentinel", lambda *a: calls.append(a) or 0.0, raising=False)
    path = tmp_path / "ran"
    return calls, path


@pytest.mark.parametrize("text, why", [
    ("__import__('os').system('touch {path}')", "dunder"),
    ("sentinel()", "unknown symbol 'sentinel'"),
    ("x1.__class__", "attribute"),
    ("x1.real", "attribute"),
    ("(lambda: sentinel())()", "lambda"),
    ("__builtins__", "dunder"),
    ("_x", "'_'"),
    ("open('{path}', 'w')", "unknown symbol 'open'"),
    ("x1 if sentinel() else x2", "keyword 'if'"),
    ("[sentinel() for q in x1]", "operator '\\['"),
    ("x1; sentinel()", "operator ';'"),
    ("x1 == x2", "operator '=='"),
    ("'abc'", "strings"),
    ("x1^2", "write \\*\\*"),
    ("0x1F * x1", "decimal"),
    ("1j * x1", "decimal"),
    ("gamma(x1)", "unknown symbol 'gamma'"),
    ("x1(2)", "not a function"),
    ("sin", "must be called"),
    ("9**9**9**9", "constant part"),
    ("exp(1000)", "constant part"),
    ("log(0)", "constant part"),
    ("1/0", "constant part"),
    ("1e400*x1", "not finite"),
    ("x1 x2", "not a valid expression"),
    ("sin(x1, x2)", "not a valid expression"),
    ("(" * 70 + "x1" + ")" * 70, "nested"),
    ("x1\nimport os", "line break"),
])
def test_unsafe_or_invalid_expression_is_a_config_error_and_nothing_runs(text, why, sentinel):
    calls, path = sentinel
    text = text.replace("{path}", str(path))
    t0 = time.perf_counter()
    with pytest.raises(sv.ConfigError, match=why) as ei:
        symbolic_family(STATES, {"fast": {"rhs": ["x2", text, "z2", "-z1"]}}, output=["x1 - z1"],
                        params={"omega": 1.0})
    assert ei.value.field == "modes.fast.rhs[1]"
    assert calls == [] and not path.exists() and not os.path.exists("ran")
    assert time.perf_counter() - t0 < 5.0  # no hang (e.g. 9**9**9**9 is folded in floats)


def test_parse_expressions_names_the_key():
    out = parse_expressions({"a": "x1 + omega*t", "b": ["sin(x1)", "u1**2"]}, states=["x1"], inputs=["u1"],
                            params={"omega": 2.0}, field="scenario.system")
    assert len(out["a"]) == 1 and len(out["b"]) == 2
    assert {s.name for s in out["a"][0].free_symbols} == {"x1", "omega", "t"}
    with pytest.raises(sv.ConfigError) as ei:
        parse_expressions({"b": ["sin(x1)", "__import__('os')"]}, states=["x1"], field="scenario.system")
    assert ei.value.field == "scenario.system.b[1]"
    with pytest.raises(sv.ConfigError, match="unknown symbol 't'"):
        parse_expressions({"out": "t*x1"}, states=["x1"], time=False)


@pytest.mark.parametrize("kw, field, text", [
    (dict(params={"x1": 1.0}), "params.x1", "declared twice: as one of the states and one of the params"),
    (dict(params={"omega": float("nan")}), "params.omega", "finite"),
    (dict(params={"omega": "1"}), "params.omega", "number"),
    (dict(params={"sin": 1.0}), "params.sin", "reserved"),
    (dict(params={"t": 1.0}), "params.t", "reserved"),
    (dict(inputs=["x2"]), "inputs[0]", "declared twice"),
    (dict(disturbances=["lambda"]), "disturbances[0]", "must be a name"),
])
def test_bad_declarations(kw, field, text):
    with pytest.raises(sv.ConfigError, match=text) as ei:
        symbolic_family(STATES, {"m": {"rhs": ["x2", "-x1", "z2", "-z1"]}}, output=["x1"], **kw)
    assert ei.value.field == field


def test_bad_shapes_and_scopes():
    ok = ["x2", "-x1", "z2", "-z1"]
    with pytest.raises(sv.ConfigError, match="must have 4 expressions") as ei:
        symbolic_family(STATES, {"m": {"rhs": ok[:3]}}, output=["x1"])
    assert ei.value.field == "modes.m.rhs"
    with pytest.raises(sv.ConfigError, match="unknown symbol 't'") as ei:
        symbolic_family(STATES, {"m": {"rhs": ok}}, output=["x1*t"])
    assert ei.value.field == "output[0]"
    with pytest.raises(sv.ConfigError, match="unknown symbol 'd1'") as ei:
        symbolic_family(STATES, {"m": {"rhs": ok, "control": ["d1"]}}, output=["x1"], disturbance=["sin(t)"])
    assert ei.value.field == "modes.m.control[0]"
    with pytest.raises(sv.ConfigError, match="other modes have 1") as ei:
        symbolic_family(STATES, {"a": {"rhs": ok, "control": ["x1"]}, "b": {"rhs": ok, "control": ["x1", "x2"]}},
                        output=["x1"])
    assert ei.value.field == "modes.b.control"
    with pytest.raises(sv.ConfigError, match="unknown key") as ei:
        symbolic_family(STATES, {"a": {"rhs": ok, "ctrl": ["x1"]}}, output=["x1"])
    assert ei.value.field == "modes.a.ctrl"


def pendulum_symbolic():
    modes = {name: {"control": [f"{k1!r}*(x1 - z1)", f"{k2!r}*(x1 - z1)"]} for name, (k1, k2) in Pd.GAINS.items()}
    return symbolic_family(STATES, modes, rhs=["x2", "-omega**2*sin(x1) + d1", "z2 + u1",
                                               "-omega**2*sin(x1) + u2"],
                           output=["x1 - z1", "x2 - z2"], disturbance=["a*sin(w*t)"],
                           params={"omega": 1.0, "a": 0.05, "w": 0.3})


def test_pendulum_from_expressions_matches_case_study():
    sup = Pd.pendulum_supervisors()["hybrid"]
    a = sv.simulate(pendulum_symbolic(), sup, Pd.X0, (0.0, 20.0), rtol=1e-10, atol=1e-12)
    b = sv.simulate(Pd.pendulum_system(), sup, Pd.X0, (0.0, 20.0), rtol=1e-10, atol=1e-12)
    assert a.ok and len(a.switches) >= 2
    np.testing.assert_allclose(a.switches.t, b.switches.t, atol=1e-9)
    assert a.switches.to_mode == b.switches.to_mode
    for k in ("J_e", "J_u", "J_a", "peak_u"):
        assert a.metrics[k] == pytest.approx(b.metrics[k], rel=1e-8)


def lorenz_symbolic(disturbed=True):
    p = dict(L.PARAMS)
    p["k"] = p["rho"] + p["sigma"] - 2.0 * math.sqrt((1.0 - p["lam"]) * p["sigma"])
    del p["lam"]
    modes = {"cancellation": {"control": ["(k - z2)*(x1 - x2)", "y2*(x1 - x2)"]},
             "linear": {"control": ["alpha*(x1 - x2)", "0"]},
             "no_control": {}}
    return symbolic_family(
        ["x1", "y1", "z1", "x2", "y2", "z2"], modes,
        rhs=["sigma*(y1 - x1) + d1", "x1*(rho - z1) - y1 + d2", "x1*y1 - beta*z1 + d3",
             "sigma*(y2 - x2)", "x2*(rho - z2) - y2 + u1", "x2*y2 - beta*z2 + u2"],
        output=["x1 - x2", "y1 - y2", "z1 - z2"],
        disturbance=["5*sin(0.5*t)", "-5*cos(0.1*t)", "2.5*sin(t)"] if disturbed else None,
        disturbances=["d1", "d2", "d3"], params=p)


@pytest.mark.parametrize("engine", ["scipy", "numba"])
def test_lorenz_from_expressions_matches_case_study(engine):
    sup = L.lorenz_supervisors(0.99)["supervisory"]
    x0 = L.initial_state("ic7")
    opts = dict(rtol=1e-10, atol=1e-12, engine=engine)
    a = sv.simulate(lorenz_symbolic(), sup, x0, (0.0, 5.0), **opts)
    b = sv.simulate(L.lorenz_system(disturbed=True), sup, x0, (0.0, 5.0), **opts)
    assert a.ok and len(a.switches) >= 2
    np.testing.assert_allclose(a.switches.t[:5], b.switches.t[:5], atol=1e-7)
    assert a.metrics["J_e"] == pytest.approx(b.metrics["J_e"], rel=1e-6)


def test_generated_source_is_tuple_form_reading_only_math():
    sys_ = lorenz_symbolic()
    fn = sys_.modes["cancellation"].rhs
    src = open(fn.__code__.co_filename).read()
    assert "np." not in src and "return (" in src
    assert set(fn.__code__.co_names) <= {"math"}
    assert isinstance(fn(0.0, np.ones(6), np.zeros(3)), tuple)
