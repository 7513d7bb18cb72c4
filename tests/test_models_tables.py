"""Declarative [system] tables (supervisory.models.tables): what io/scenario.py will call for scenario files."""

from __future__ import annotations

import builtins
import tomllib

import numpy as np
import pytest

import supervisory as sv
from supervisory.cases import pendulum as Pd
from supervisory.models import system_from_table
from supervisory.models.tables import is_declarative

PENDULUM = """
[system]
output = ["x1 - z1", "x2 - z2"]
disturbance = ["a*sin(w*t)"]
params = {omega = 1.0, a = 0.05, w = 0.3}
rhs = ["x2", "-omega**2*sin(x1) + d1", "z2 + u1", "-omega**2*sin(x1) + u2"]
[system.states]
names = ["x1", "x2", "z1", "z2"]
[system.modes.slow]
control = ["2*(x1 - z1)", "1*(x1 - z1)"]
[system.modes.median]
control = ["6*(x1 - z1)", "9*(x1 - z1)"]
[system.modes.fast]
control = ["10*(x1 - z1)", "25*(x1 - z1)"]
"""

LINEAR = """
[system]
A = [[0.0, 1.0], [-1.0, -1.0]]
B = [[0.0], [1.0]]
C = [[1.0, 0.0]]
E = [[0.0], [1.0]]
disturbance = ["a*sin(t)"]
params = {a = 0.01}
convention = "active"
[system.modes.fast]
K = [[4.0, 3.0]]
[system.modes.out]
K_y = [[0.5]]
[system.modes.pi]
controller = {A = [[0.0]], B = [[1.0]], C = [[1.0]], D = [[2.0]], input = "error", reference = [0.0]}
[system.modes.off]
"""


def test_symbolic_table_is_the_pendulum():
    table = tomllib.loads(PENDULUM)["system"]
    assert is_declarative(table)
    sys_ = system_from_table(table)
    sup = Pd.pendulum_supervisors()["hybrid"]
    a = sv.simulate(sys_, sup, Pd.X0, (0.0, 20.0), rtol=1e-10, atol=1e-12)
    b = sv.simulate(Pd.pendulum_system(), sup, Pd.X0, (0.0, 20.0), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(a.switches.t, b.switches.t, atol=1e-9)
    assert a.metrics["J_u"] == pytest.approx(b.metrics["J_u"], rel=1e-8)


def test_linear_table():
    sys_ = system_from_table(tomllib.loads(LINEAR)["system"])
    assert sys_.n_state == 3 and set(sys_.modes) == {"fast", "out", "pi", "off"}
    x = np.array([0.5, -0.2, 0.1])
    assert sys_.modes["fast"].rhs(0.0, x, (0.3,)) == pytest.approx((-0.2, -0.5 - 4.0 * 0.5 + 0.2 - 3.0 * -0.2 + 0.3,
                                                                    0.0))
    assert sys_.modes["pi"].rhs(0.0, x, (0.0,))[2] == pytest.approx(-0.5)  # e = r - y
    assert sys_.modes["off"].control is None
    assert sys_.disturbance(1.0) == pytest.approx((0.01 * np.sin(1.0),))
    r = sv.simulate(sys_, sv.HysteresisSupervisor(sv.Partition((0.2, 1.0), ("fast", "pi", "off"), entry=0.8)),
                    [2.0, 0.0, 0.0], (0.0, 10.0))
    assert r.ok


def _bad(text_or_table, field, match, monkeypatch=None):
    table = tomllib.loads(text_or_table)["system"] if isinstance(text_or_table, str) else text_or_table
    with pytest.raises(sv.ConfigError, match=match) as ei:
        system_from_table(table)
    assert ei.value.field == field


@pytest.mark.parametrize("edit, field, match", [
    (lambda t: t["modes"]["fast"].__setitem__("control", ["__import__('os').system('x')", "0"]),
     "scenario.system.modes.fast.control[0]", "dunder"),
    (lambda t: t["modes"]["fast"].__setitem__("control", ["x1.__class__", "0"]),
     "scenario.system.modes.fast.control[0]", "attribute"),
    (lambda t: t["modes"]["fast"].__setitem__("control", ["(lambda: 0)()", "0"]),
     "scenario.system.modes.fast.control[0]", "lambda"),
    (lambda t: t["modes"]["fast"].__setitem__("control", ["sentinel()", "0"]),
     "scenario.system.modes.fast.control[0]", "unknown symbol"),
    (lambda t: t.__setitem__("output", ["x1 - q"]), "scenario.system.output[0]", "unknown symbol 'q'"),
    (lambda t: t["params"].__setitem__("x1", 2.0), "scenario.system.params.x1", "declared twice"),
    (lambda t: t["params"].__setitem__("b", True), "scenario.system.params.b", "number"),
    (lambda t: t.__setitem__("factory", "os:system"), "scenario.system.factory", "unknown key"),
    (lambda t: t["modes"]["fast"].__setitem__("K", [[1.0]]), "scenario.system.modes.fast.K", "unknown key"),
    (lambda t: t["states"].__setitem__("names", "x1"), "scenario.system.states", "list of names"),
    (lambda t: t.__setitem__("rhs", ["x2", "erf(x1)", "z2", "0"]), "scenario.system.rhs[1]", "unknown symbol 'erf'"),
    (lambda t: t.__setitem__("A", [[1.0]]), "scenario.system.A", "not both"),
])
def test_symbolic_table_errors_name_the_key_and_nothing_runs(edit, field, match, monkeypatch):
    calls = []
    monkeypatch.setattr(builtins, "sentinel", lambda *a: calls.append(a), raising=False)
    table = tomllib.loads(PENDULUM)["system"]
    edit(table)
    _bad(table, field, match)
    assert calls == []


@pytest.mark.parametrize("edit, field, match", [
    (lambda t: t.__setitem__("B", [[0.0], [1.0], [2.0]]), "scenario.system.B", r"shape \(2, any\)"),
    (lambda t: t["modes"]["fast"].__setitem__("K", [[4.0, 3.0, 1.0]]), "scenario.system.modes.fast.K",
     r"shape \(1, 2\)"),
    (lambda t: t["modes"]["fast"].__setitem__("K", [[4.0, "3"]]), "scenario.system.modes.fast.K[0][1]", "number"),
    (lambda t: t["modes"]["fast"].__setitem__("K", [[4.0, True]]), "scenario.system.modes.fast.K[0][1]", "number"),
    (lambda t: t["modes"]["pi"]["controller"].__setitem__("B", [[1.0, 2.0]]),
     "scenario.system.modes.pi.controller.B", r"shape \(1, 1\)"),
    (lambda t: t["modes"]["pi"]["controller"].__setitem__("input", "y"),
     "scenario.system.modes.pi.controller.input", "'error' or 'output'"),
    (lambda t: t["modes"]["pi"]["controller"].__setitem__("code", "x"),
     "scenario.system.modes.pi.controller.code", "unknown key"),
    (lambda t: t["modes"]["fast"].__setitem__("K_y", [[1.0]]), "scenario.system.modes.fast.K_y", "one controller"),
    (lambda t: t.__setitem__("convention", "both"), "scenario.system.convention", "parallel"),
    (lambda t: t.__setitem__("disturbance", ["a*sin(t)", "t"]), "scenario.system.disturbance", "1 expressions"),
    (lambda t: t.__setitem__("disturbance", ["t.real"]), "scenario.system.disturbance[0]", "attribute"),
    (lambda t: t.__setitem__("A", [[0.0, 1.0], [-1.0, float("inf")]]), "scenario.system.A[1, 1]", "finite"),
    (lambda t: t.__setitem__("kind", "python"), "scenario.system.kind", "symbolic' or 'linear"),
    (lambda t: t.__setitem__("output", [[1.0, 0.0, 0.0, 0.0]]), "scenario.system.output", r"\(outputs, 2\)"),
])
def test_linear_table_errors_name_the_key(edit, field, match):
    table = tomllib.loads(LINEAR)["system"]
    edit(table)
    _bad(table, field, match)
