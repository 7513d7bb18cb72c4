"""Scenario files that declare their system (symbolic or linear form): data only, never code.

The reference is the same system built in Python (``models.tables.system_from_table`` on the same
table, and the closed form ``x(t) = e^{At} x0`` of a linear family): a scenario must run it without
``--trust``, and a hostile expression must be a ``ConfigError`` naming its key with nothing run.
"""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pytest
import scipy.linalg as sla

import supervisory as sv
from supervisory.app.cli import main as cli_main
from supervisory.models.tables import system_from_table

LINEAR = """
name = "a linear family from matrices"
[system]
A = [[0.0, 1.0], [-2.0, -0.5]]
B = [[0.0], [1.0]]
C = [[1.0, 0.0]]
[system.modes.fast]
K = [[6.0, 4.0]]
[system.modes.slow]
K = [[0.0, 0.5]]
[supervisor]
kind = "hysteresis"
levels = [0.0, 0.2]
modes = ["fast", "slow"]
entry = [0.18]
[run]
x0 = [1.0, 0.0]
t_span = [0.0, 6.0]
engine = "ENGINE"
[run.options]
rtol = 1e-10
atol = 1e-12
"""

SYMBOLIC = """
[system]
output = ["x1"]
params = {omega = 1.0}
rhs = ["x2", "-omega**2*sin(x1) - u1"]
[system.states]
names = ["x1", "x2"]
[system.modes.strong]
control = ["3*x2"]
[system.modes.weak]
control = ["0.2*x2"]
[supervisor]
kind = "hysteresis"
levels = [0.0, 0.3]
modes = ["strong", "weak"]
entry = [0.27]
[run]
x0 = [1.0, 0.0]
t_span = [0.0, 8.0]
engine = "ENGINE"
"""


@pytest.mark.parametrize("engine", ["scipy", "numba"])
def test_linear_scenario_switches_at_the_closed_form_time(engine):
    """In the slow mode from (1, 0), |x1| first falls below the entry level 0.18 at a time from expm."""
    text = LINEAR.replace("ENGINE", engine)
    res = sv.run_scenario(text)
    assert res.status == sv.Status.COMPLETED
    A_slow = np.array([[0.0, 1.0], [-2.0, -1.0]])  # A - B K_slow
    x0 = np.array([1.0, 0.0])
    f = lambda t: abs((sla.expm(A_slow * t) @ x0)[0]) - 0.18  # noqa: E731
    grid = np.linspace(0.0, 6.0, 60001)
    k = int(np.argmax([f(t) < 0 for t in grid]))
    from scipy.optimize import brentq

    t_switch = brentq(f, grid[k - 1], grid[k], xtol=1e-14)
    assert res.switches.t.size >= 1 and res.switches.from_mode[0] == "slow" and res.switches.to_mode[0] == "fast"
    assert abs(res.switches.t[0] - t_switch) < 1e-8


@pytest.mark.parametrize("engine", ["scipy", "numba"])
def test_symbolic_scenario_is_the_python_built_system(engine):
    text = SYMBOLIC.replace("ENGINE", engine)
    res = sv.run_scenario(text)
    table = tomllib.loads(text)
    system = system_from_table(table["system"])
    part = sv.Partition(levels=(0.0, 0.3), modes=("strong", "weak"), entry=(0.27,))
    ref = sv.simulate(system, sv.HysteresisSupervisor(part), [1.0, 0.0], (0.0, 8.0), engine=engine)
    assert res.metrics == ref.metrics
    assert np.array_equal(res.switches.t, ref.switches.t)
    assert res.metrics["n_switches"] >= 1


@pytest.mark.parametrize("expr", [
    "__import__('os').system('touch SENTINEL')",
    "x1.__class__",
    "(lambda: 1)()",
    "open('SENTINEL', 'w')",
    "x1 if x2 else x2",
])
def test_hostile_expression_runs_nothing(expr, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    sentinel = tmp_path / "SENTINEL"
    text = SYMBOLIC.replace("ENGINE", "scipy").replace('control = ["3*x2"]', f"control = [{json.dumps(expr)}]")
    with pytest.raises(sv.ConfigError) as exc:
        sv.run_scenario(text)
    assert exc.value.field.startswith("scenario.system.modes.strong.control")
    assert not sentinel.exists()


def test_declared_system_with_a_factory_key_is_refused():
    text = SYMBOLIC.replace("ENGINE", "scipy").replace('output = ["x1"]', 'output = ["x1"]\nfactory = "os:system"')
    with pytest.raises(sv.ConfigError) as exc:
        sv.run_scenario(text)
    assert exc.value.field == "scenario.system.factory"


def test_declared_system_needs_x0():
    text = SYMBOLIC.replace("ENGINE", "scipy").replace("x0 = [1.0, 0.0]\n", "")
    with pytest.raises(sv.ConfigError) as exc:
        sv.run_scenario(text)
    assert exc.value.field == "scenario.run.x0"


def test_cli_runs_a_declared_system_without_trust(tmp_path, capsys):
    path = tmp_path / "linear.toml"
    path.write_text(LINEAR.replace("ENGINE", "scipy"))
    assert cli_main(["run", str(path), "--format", "json"]) == 0
    out = capsys.readouterr().out
    assert '"n_switches"' in out and math.isfinite(float(out.split('"J_e":')[1].split(",")[0]))
