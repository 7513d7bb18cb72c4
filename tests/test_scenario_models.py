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


# -- user mistakes in a declared system: one line naming the key, exit code 2 (found by an adversarial run) -----

def _linear_with(mode_block: str, extra_system: str = "") -> str:
    head, rest = LINEAR.split("[system.modes.fast]", 1)
    tail = rest.split("[supervisor]", 1)[1]
    return head.replace("[system]\n", "[system]\n" + extra_system) + mode_block + "[supervisor]" + tail


BIG = "1" + "0" * 400  # a TOML integer no double holds


def _refused(text, key, tmp_path, capsys) -> list[str]:
    """``text`` is a ConfigError on ``key`` in Python, and ``supervisory run`` of it exits with 2; its stderr lines."""
    with pytest.raises(sv.ConfigError) as exc:
        sv.run_scenario(text)
    assert exc.value.field == key
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert cli_main(["run", str(path)]) == 2
    return capsys.readouterr().err.strip().splitlines()


@pytest.mark.parametrize("text, key", [
    # a mode name with a quote or brackets (the key is the scenario's, however the name prints in Python)
    (_linear_with('[system.modes."it\'s"]\nK = [[6.0]]\n[system.modes.slow]\nK = [[0.0, 0.5]]\n')
     .replace('modes = ["fast", "slow"]', 'modes = ["it\'s", "slow"]'), "scenario.system.modes.it's.K"),
    (_linear_with('[system.modes."a\']b"]\nK = [[6.0]]\n[system.modes.slow]\nK = [[0.0, 0.5]]\n')
     .replace('modes = ["fast", "slow"]', 'modes = ["a\']b", "slow"]'), "scenario.system.modes.a']b.K"),
    # a ragged controller matrix, and a controller without states that still gives B and C
    (_linear_with('[system.modes.fast]\ncontroller = {A = [[1.0, 2.0], [3.0]], B = [[1.0], [1.0]], '
                  'C = [[1.0, 1.0]], D = [[0.0]]}\n[system.modes.slow]\nK = [[0.0, 0.5]]\n'),
     "scenario.system.modes.fast.controller.A"),
    (_linear_with('[system.modes.fast]\ncontroller = {B = [[1.0]], C = [[1.0]], D = [[0.0]]}\n'
                  '[system.modes.slow]\nK = [[0.0, 0.5]]\n'), "scenario.system.modes.fast.controller.B"),
    # integers beyond a double
    (LINEAR.replace("A = [[0.0, 1.0]", f"A = [[0.0, {BIG}]"), "scenario.system.A[0][1]"),
    (LINEAR.replace("C = [[1.0, 0.0]]", f"C = [[1.0, 0.0]]\noutput_offset = [{BIG}]"),
     "scenario.system.output_offset[0]"),
    # the key as written: K_y, controller.reference[0], params.a
    (_linear_with('[system.modes.fast]\nK_y = [[6.0, 4.0]]\n[system.modes.slow]\nK = [[0.0, 0.5]]\n'),
     "scenario.system.modes.fast.K_y"),
    (_linear_with('[system.modes.fast]\ncontroller = {A = [[0.0]], B = [[1.0]], C = [[1.0]], D = [[0.0]], '
                  'reference = [nan]}\n[system.modes.slow]\nK = [[0.0, 0.5]]\n'),
     "scenario.system.modes.fast.controller.reference[0]"),
    (LINEAR.replace("C = [[1.0, 0.0]]", 'C = [[1.0, 0.0]]\nE = [[0.0], [1.0]]\nparams = {a = nan}\n'
                    'disturbance = ["a*sin(t)"]'), "scenario.system.params.a"),
    # SymPy's exact arithmetic past a double, a power tower, a division by zero, an empty min, log base 0
    (SYMBOLIC.replace('control = ["3*x2"]', 'control = ["1e308*10*x2"]'), "scenario.system.modes.strong.control[0]"),
    (SYMBOLIC.replace('control = ["3*x2"]', f'control = ["{"x2**" * 200}x2"]'),
     "scenario.system.modes.strong.control[0]"),
    (SYMBOLIC.replace('control = ["3*x2"]', 'control = ["x2/(x1 - x1)"]'), "scenario.system.modes.strong.control[0]"),
    (SYMBOLIC.replace('control = ["3*x2"]', 'control = ["x2 + min()"]'), "scenario.system.modes.strong.control[0]"),
    (SYMBOLIC.replace('control = ["3*x2"]', 'control = ["log(x2, 0)"]'), "scenario.system.modes.strong.control[0]"),
    (SYMBOLIC.replace("params = {omega = 1.0}", f"params = {{omega = {BIG}}}"), "scenario.system.params.omega"),
])
def test_a_mistake_in_a_declared_system_is_one_line_naming_its_key(text, key, tmp_path, capsys):
    err = _refused(text.replace("ENGINE", "scipy"), key, tmp_path, capsys)
    assert len(err) == 1 and err[0].startswith(f"error: {key}:") and "Traceback" not in err[0]


def test_integer_constants_beyond_int64_run_on_both_engines():
    """4294967296**3 * x2 folds to an integer no int64 holds: it becomes the double literal, so numba compiles
    it (it refused the integer) and both engines run the same function to the same end (here the cubic
    term blows the run up: status non_finite on both, at the same time)."""
    text = SYMBOLIC.replace('control = ["3*x2"]', 'control = ["3*x2 + 4294967296*4294967296*4294967296*x2**3"]')
    table = tomllib.loads(text.replace("ENGINE", "numba"))
    system = system_from_table(table["system"], "scenario.system")
    src = open(system.params["model"]["source"]).read()
    assert "79228162514264337593543950336" not in src and "7.922816251426434e+28" in src
    a, b = (sv.run_scenario(text.replace("ENGINE", e)) for e in ("scipy", "numba"))
    assert a.status == b.status
    assert b.metrics["t_final"] == pytest.approx(a.metrics["t_final"], rel=1e-6)


@pytest.mark.parametrize("edit, key", [
    (lambda t: t.replace("t_span = [0.0, 6.0]", "t_span = [1e16, 1.0000000000000002e16]"), "scenario.run.t_span"),
    (lambda t: t.replace("[run.options]", "[run.options]\nn_samples = 9223372036854775807"),
     "scenario.run.options.n_samples"),
    (lambda t: t.replace("[system]\n", '[system]\ndeclared = {A = [[-1.0]]}\n'), "scenario.system.declared"),
    (lambda t: t.replace("[run.options]", "[run.options]\nevent_points = 1000000000"),
     "scenario.run.options.event_points"),
    (lambda t: t.replace("rtol = 1e-10", "rtol = true"), "scenario.run.options.rtol"),  # (float(True) is 1.0)
    (lambda t: t.replace("[run.options]", "[run.options]\nmax_step = true"), "scenario.run.options.max_step"),
])
def test_run_settings_a_run_cannot_meet_are_one_line(edit, key, tmp_path, capsys):
    err = _refused(edit(LINEAR.replace("ENGINE", "scipy")), key, tmp_path, capsys)
    assert "Traceback" not in "\n".join(err)


@pytest.mark.parametrize("case, params, key", [
    ("lorenz", "sigma = -10.0", "scenario.system.params.sigma"),   # sqrt((1 - lam) sigma) of (4)
    ("lorenz", "lam = 2.0", "scenario.system.params.lam"),
    ("lorenz", f"rho = {BIG}", "scenario.system.params.rho"),
    ("pendulum", "omega = 1e308", "scenario.system.params.omega"),
    ("pendulum", "omega = 1e200", "scenario.system.params"),       # omega**2 overflows in the case's formulas
])
def test_case_parameters_its_formulas_cannot_take_are_one_line(case, params, key, tmp_path, capsys):
    text = f'[system]\ncase = "{case}"\n[system.params]\n{params}\n[supervisor]\nkind = "hysteresis"\n' \
           f'[run]\nt_span = [0.0, 0.5]\n'
    err = _refused(text, key, tmp_path, capsys)
    assert "Traceback" not in "\n".join(err)


@pytest.mark.parametrize("system_lines, key, words", [
    ('disturbed = 1', "scenario.system.disturbed", "boolean"),          # (not read as true)
    ('disturbed = "off"', "scenario.system.disturbed", "boolean"),      # (was read as false)
    ('[system.params]\nrho = [1.0, 2.0]', "scenario.system.params.rho", "got a list"),  # (no ".bool" sub-key)
])
def test_types_in_a_case_system_are_strict_and_named(system_lines, key, words):
    text = f'[system]\ncase = "lorenz"\n{system_lines}\n[supervisor]\nkind = "hysteresis"\n[run]\nt_span = [0.0, 0.5]\n'
    with pytest.raises(sv.ConfigError, match=words) as exc:
        sv.run_scenario(text)
    assert exc.value.field == key


_SWEEP = '''[system]
case = "lorenz"
[supervisor]
kind = "hysteresis"
[run]
t_span = [0.0, 0.2]
engine = "scipy"
[run.options]
OPTIONS
[sweep]
runs = 2
low = [0.1, 0.0, 0.0, -15.0, -15.0, -15.0]
high = [0.1, 0.0, 0.0, 15.0, 15.0, 15.0]
chunk = 2
SWEEP
'''


@pytest.mark.parametrize("options, sweep_lines, key", [
    ("n_samples = 10", "", "scenario.run.options.n_samples"),   # (named "n_samples" by the sweep's own check)
    ("", "entry_ratios = []", "scenario.sweep.entry_ratios"),    # (was "supervisor: the mapping ... is empty")
])
def test_a_sweep_scenarios_mistakes_name_the_files_keys(options, sweep_lines, key):
    with pytest.raises(sv.ConfigError) as exc:
        sv.run_scenario(_SWEEP.replace("OPTIONS", options).replace("SWEEP", sweep_lines))
    assert exc.value.field == key

