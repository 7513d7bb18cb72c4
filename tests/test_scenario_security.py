"""A scenario file is data: it never imports or calls anything unless the user trusts it (docs/scenarios.md, "Security").

Every test proves that nothing ran with a marker file in ``tmp_path``: a module that writes
one when it is imported, a shell command or a script that would create one.  Without trust a
``factory`` is a ``ConfigError`` that says ``--trust``; with trust the module is imported only
after the whole file has been validated, and the factory is called only after its signature
has been checked against ``[system.params]``.  Standard-library callables (``os.system``,
``runpy.run_path``, ``subprocess.run``), builtins and dunder names are refused even when trusted.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import supervisory as sv
from supervisory.io.scenario import build_scenario, run_scenario
from supervisory.io.scenario_schema import MAX_NESTING, MAX_SCENARIO_BYTES, load_scenario

# a one-state system with modes a, b, c under a hysteresis supervisor: the rest of a factory scenario
REST = """
[supervisor]
kind = "hysteresis"
levels = [0.5, 2.0]
modes = ["a", "b", "c"]
[run]
x0 = [1.0]
t_span = [0.0, 1.0]
engine = "scipy"
[run.options]
n_samples = 3
"""

# the factories module: writes a marker when imported, counts its calls
FACTORIES = '''
import pathlib
pathlib.Path({marker!r}).write_text("imported")
CALLS = []

from supervisory import Mode, SwitchedSystem


def _sys(k):
    def rhs(t, x, d):
        return (-k * x[0],)
    return SwitchedSystem({{"a": Mode(rhs), "b": Mode(rhs), "c": Mode(rhs)}}, lambda x: (x[0],), 1)


def good(k: float = 1.0, disturbed: bool = False) -> SwitchedSystem:
    CALLS.append(("good", k))
    return _sys(k)


def needs_k(k: float) -> "SwitchedSystem":
    CALLS.append(("needs_k", k))
    return _sys(k)


def untyped(k=1.0):
    CALLS.append(("untyped", k))
    return _sys(k)


def returns_int(k: float = 1.0) -> int:
    CALLS.append(("returns_int", k))
    return 3


def returns_none(k=1.0):
    CALLS.append(("returns_none", k))
    return None


def positional_only(k, /):
    CALLS.append(("positional_only", k))
    return _sys(k)


def kwargs(**params) -> SwitchedSystem:
    CALLS.append(("kwargs", params))
    return _sys(params.get("k", 1.0))


def raises(k: float = 1.0) -> SwitchedSystem:
    CALLS.append(("raises", k))
    raise RuntimeError("factory failed")


class NotASystem:
    def __init__(self, k=1.0):
        CALLS.append(("NotASystem", k))


NOT_CALLABLE = 3

from os import system as os_system
from runpy import run_path
import subprocess
run = subprocess.run
shell = os_system
'''


@pytest.fixture
def factories(tmp_path, monkeypatch):
    """A module ``sec_factories_<n>`` on ``sys.path``; returns ``(name, marker, module loader)``."""
    name = f"sec_factories_{abs(hash(str(tmp_path))) % 10**8}"
    marker = tmp_path / "imported"
    (tmp_path / f"{name}.py").write_text(FACTORIES.format(marker=str(marker)))
    monkeypatch.syspath_prepend(str(tmp_path))
    yield name, marker
    sys.modules.pop(name, None)


def scenario(factory: str, params: str = "", rest: str = REST, disturbed: str = "") -> str:
    return f'[system]\nfactory = "{factory}"\n{disturbed}' + (f"[system.params]\n{params}\n" if params else "") + rest


# ----------------------------------------------------------------------------- no trust: nothing imported


@pytest.mark.parametrize("entry", ["load_then_build", "build", "run"])
def test_untrusted_factory_is_never_imported(factories, entry):
    name, marker = factories
    text = scenario(f"{name}:good", "k = 2.0")
    with pytest.raises(sv.ConfigError) as e:
        if entry == "load_then_build":
            build_scenario(load_scenario(text))
        elif entry == "build":
            build_scenario(text)
        else:
            run_scenario(load_scenario(text))
    assert e.value.field == "scenario.system.factory"
    assert "--trust" in str(e.value) and "trust=True" in str(e.value)
    assert not marker.exists() and name not in sys.modules


def test_trusted_factory_is_imported_and_called(factories):
    name, marker = factories
    r = run_scenario(load_scenario(scenario(f"{name}:good", "k = 2.0", disturbed="disturbed = true\n")), trust=True)
    assert marker.exists()
    assert sys.modules[name].CALLS == [("good", 2.0)]
    assert r.status.value == "completed"
    assert r.x[-1, 0] == pytest.approx(math.exp(-2.0), rel=1e-5)


def test_os_system_never_runs(tmp_path):
    pwned = tmp_path / "pwned"
    text = scenario("os:system", f'command = "touch {pwned}"')
    with pytest.raises(sv.ConfigError, match="--trust"):
        run_scenario(load_scenario(text))
    with pytest.raises(sv.ConfigError, match="standard library") as e:  # trusted: still not a factory
        run_scenario(load_scenario(text), trust=True)
    assert e.value.field == "scenario.system.factory"
    assert not pwned.exists()


def test_runpy_run_path_never_runs(tmp_path):
    pwned = tmp_path / "pwned"
    script = tmp_path / "evil.py"
    script.write_text(f"open({str(pwned)!r}, 'w').write('x')\n")
    text = scenario("runpy:run_path", f'path_name = "{script}"')
    for trust in (False, True):
        with pytest.raises(sv.ConfigError) as e:
            run_scenario(load_scenario(text), trust=trust)
        assert e.value.field == "scenario.system.factory"
    assert not pwned.exists()


@pytest.mark.parametrize("factory", ["subprocess:run", "importlib:import_module", "builtins:eval", "posix:system",
                                     "shutil:rmtree", "antigravity:fly"])
def test_standard_library_is_refused_before_import(factory, tmp_path):
    before = set(sys.modules)
    with pytest.raises(sv.ConfigError, match="standard library") as e:
        build_scenario(load_scenario(scenario(factory, 'args = "x"')), trust=True)
    assert e.value.field == "scenario.system.factory"
    assert "antigravity" not in set(sys.modules) - before


@pytest.mark.parametrize("attr, why", [("os_system", "not a Python function"), ("shell", "not a Python function"),
                                       ("run_path", "standard library"), ("run", "standard library")])
def test_reexported_standard_library_callables_are_refused(factories, tmp_path, attr, why):
    name, _ = factories
    pwned = tmp_path / "pwned"
    params = {"os_system": f'command = "touch {pwned}"', "shell": f'command = "touch {pwned}"',
              "run_path": f'path_name = "{tmp_path / "x.py"}"', "run": f'args = "touch {pwned}"\nshell = true'}[attr]
    (tmp_path / "x.py").write_text(f"open({str(pwned)!r}, 'w').write('x')\n")
    with pytest.raises(sv.ConfigError, match=why) as e:
        build_scenario(load_scenario(scenario(f"{name}:{attr}", params)), trust=True)
    assert e.value.field == "scenario.system.factory"
    assert not pwned.exists()


# ----------------------------------------------------------------------------- trusted: signature before the call


@pytest.mark.parametrize("factory, params, field, needle", [
    ("good", "wobble = 1.0", "scenario.system.params.wobble", "not a parameter"),
    ("good", 'k = "fast"', "scenario.system.params.k", "a float"),
    ("good", "k = true", "scenario.system.params.k", "a float"),
    ("needs_k", "", "scenario.system.params.k", "required"),
    ("positional_only", "", "scenario.system.factory", "positional-only"),
    ("positional_only", "k = 1.0", "scenario.system.factory", "positional-only"),
    ("returns_int", "", "scenario.system.factory", "not a SwitchedSystem"),
    ("NotASystem", "", "scenario.system.factory", "not a SwitchedSystem"),
    ("NOT_CALLABLE", "", "scenario.system.factory", "not callable"),
    ("no_such_name", "", "scenario.system.factory", "has no 'no_such_name'"),
])
def test_signature_is_checked_without_calling(factories, factory, params, field, needle):
    name, marker = factories
    with pytest.raises(sv.ConfigError) as e:
        build_scenario(load_scenario(scenario(f"{name}:{factory}", params)), trust=True)
    assert e.value.field == field and needle in str(e.value), str(e.value)
    assert marker.exists()  # trusted: imported ...
    assert sys.modules[name].CALLS == []  # ... but never called


def test_disturbed_needs_a_disturbed_parameter(factories):
    name, _ = factories
    with pytest.raises(sv.ConfigError) as e:
        build_scenario(load_scenario(scenario(f"{name}:needs_k", "k = 1.0", disturbed="disturbed = true\n")),
                       trust=True)
    assert e.value.field == "scenario.system.disturbed"
    assert sys.modules[name].CALLS == []


@pytest.mark.parametrize("factory, field, needle", [
    ("returns_none", "scenario.system.factory", "must return a SwitchedSystem, got NoneType"),
    ("raises", "scenario.system.factory", "RuntimeError: factory failed"),
])
def test_what_a_trusted_factory_does_wrong_is_a_config_error(factories, factory, field, needle):
    name, _ = factories
    with pytest.raises(sv.ConfigError) as e:
        build_scenario(load_scenario(scenario(f"{name}:{factory}")), trust=True)
    assert e.value.field == field and needle in str(e.value)
    assert [c[0] for c in sys.modules[name].CALLS] == [factory]


def test_untyped_and_kwargs_factories_are_called(factories):
    name, _ = factories
    a = build_scenario(load_scenario(scenario(f"{name}:untyped", "k = 3.0")), trust=True)
    b = build_scenario(load_scenario(scenario(f"{name}:kwargs", "k = 3.0\nextra = 1")), trust=True)  # **params
    assert a.system.n_state == b.system.n_state == 1
    assert sys.modules[name].CALLS == [("untyped", 3.0), ("kwargs", {"k": 3.0, "extra": 1})]


# every section is validated before the factory's module is imported
@pytest.mark.parametrize("old, new, field", [
    ("levels = [0.5, 2.0]", "levels = [0.5, -2.0]", "scenario.supervisor.levels[1]"),
    ('kind = "hysteresis"', 'kind = "dwell"', "scenario.supervisor.dwell"),
    ("t_span = [0.0, 1.0]", "t_span = [1.0, 0.0]", "scenario.run.t_span"),
    ("x0 = [1.0]", "x0 = [nan]", "scenario.run.x0[0]"),
    ('engine = "scipy"', 'engine = "scipy"\nmethod = "Euler"', "scenario.run.method"),
    ("n_samples = 3", "n_samples = 3\nrtol = -1.0", "scenario.run.options.rtol"),
    ("n_samples = 3", "n_samples = 3\nwobble = 1", "scenario.run.options.wobble"),
    ("n_samples = 3", "max_switches = 1e20", "scenario.run.options.max_switches"),
    ("n_samples = 3", "n_samples = 3\n[sweep]\nruns = 4\nlow = [0.0, 0.0]\nhigh = [1.0, 1.0]", "scenario.sweep.low"),
    ("n_samples = 3", "n_samples = 3\n[sweep]\nruns = 4\nlow = [0.0]\nhigh = [1.0]\nentry_ratios = [0.9, 1.5]",
     "scenario.sweep.entry_ratios[1]"),
])
def test_whole_file_is_validated_before_any_import(factories, old, new, field):
    name, marker = factories
    text = scenario(f"{name}:good")
    assert old in text
    with pytest.raises(sv.ConfigError) as e:
        build_scenario(load_scenario(text.replace(old, new, 1)), trust=True)
    assert e.value.field == field, str(e.value)
    assert not marker.exists() and name not in sys.modules


# ----------------------------------------------------------------------------- names: refused when read


@pytest.mark.parametrize("factory", [
    ".sibling:make", "..parent:make", "pkg..mod:make", "os.path/../x:make", "/tmp/evil:make", "a b:make",
    "os:system()", "os:system; rm -rf", "mod:make:extra", "mod:", ":make", "mod", "mod:obj.attr",
    "builtins:__import__", "__main__:make", "mod.__init__:make", "import:make", "mod:lambda", "évil:make",
    "mod:make\u200b", "1mod:make", "",
])
def test_factory_names_that_are_not_dotted_identifiers_are_refused(factory, tmp_path):
    with pytest.raises(sv.ConfigError) as e:
        load_scenario(scenario(factory))
    assert e.value.field == "scenario.system.factory", str(e.value)


@pytest.mark.parametrize("case", ["os", "Lorenz", "../lorenz", "lorenz ", "supervisory.cases.lorenz:lorenz_system"])
def test_case_must_be_in_the_registry(case):
    with pytest.raises(sv.ConfigError) as e:
        load_scenario(f'[system]\ncase = "{case}"\n[supervisor]\nkind = "hysteresis"\n')
    assert e.value.field == "scenario.system.case"


# ----------------------------------------------------------------------------- the file itself

CASE = '[system]\ncase = "lorenz"\n[supervisor]\nkind = "hysteresis"\n'


@pytest.mark.parametrize("content, needle", [
    (b"\x7fELF\x02\x01\x01\x00\x00\x00", "binary file"),
    (b'name = "caf\xe9"\n' + CASE.encode(), "not UTF-8"),
    (b"", "scenario.system: Field required"),
    (CASE.encode() + b'[supervisor]\nkind = "fixed"\n', "invalid TOML"),  # a table twice
    (b'[system]\ncase = "lorenz"\ncase = "pendulum"\n', "invalid TOML"),  # a duplicate key
    (b"[system\n", "invalid TOML"),
    (("x = " + "[" * 100_000 + "]" * 100_000 + "\n").encode(), "nested"),  # beyond Python's recursion limit
    (("x = " + "[" * (MAX_NESTING + 2) + "]" * (MAX_NESTING + 2) + "\n" + CASE).encode(), "nested"),
    (("x = " + "{a = " * 5000 + "1" + "}" * 5000 + "\n").encode(), "nested"),
    (b"# " + b"x" * MAX_SCENARIO_BYTES + b"\n" + CASE.encode(), "at most"),
    (b'name = "\\u001b]0;owned\\u0007"\n' + CASE.encode(), "control character"),  # a terminal escape
])
def test_bad_files_are_config_errors(tmp_path, content, needle):
    f = tmp_path / "s.toml"
    f.write_bytes(content)
    with pytest.raises(sv.ConfigError) as e:
        load_scenario(f)
    assert needle in str(e.value), str(e.value)
    assert str(e.value).count("\n") == 0


def test_control_characters_in_toml_escapes_are_refused():
    for text in ('name = "a\\u0000b"\n' + CASE, CASE + '[run]\nmethod = "DOP\\u001b[2J853"\n',
                 CASE.replace('"hysteresis"', '"hysteresis"\nmodes = ["a\\u0007"]\nlevels = [1.0]')):
        with pytest.raises(sv.ConfigError, match="control character"):
            load_scenario(text)


def test_oversized_text_is_refused_before_parsing():
    with pytest.raises(sv.ConfigError, match="more than"):
        load_scenario(CASE + "#" + "x" * MAX_SCENARIO_BYTES + "\n")


def test_deep_dict_is_refused():
    d: dict = {"system": {"case": "lorenz"}, "supervisor": {"kind": "hysteresis"}}
    inner = d["system"]
    for _ in range(10_000):
        inner["params"] = {}
        inner = inner["params"]
    with pytest.raises(sv.ConfigError, match="nested"):
        load_scenario(d)


@pytest.mark.parametrize("kind", ["directory", "missing", "fifo", "device"])
def test_paths_that_are_not_files(tmp_path, kind):
    p = tmp_path / "s.toml"
    if kind == "directory":
        p.mkdir()
    elif kind == "fifo":
        if not hasattr(os, "mkfifo"):
            pytest.skip("no FIFOs here")
        os.mkfifo(p)  # opening it must not block waiting for a writer
    elif kind == "device":
        p = Path(os.devnull)
    with pytest.raises(sv.ConfigError) as e:
        load_scenario(p)
    assert e.value.field == "scenario"
    assert {"directory": "directory", "missing": "No such file", "fifo": "not a regular file",
            "device": "not a regular file"}[kind] in str(e.value)


def test_unreadable_file(tmp_path, monkeypatch):
    p = tmp_path / "s.toml"
    p.write_text(CASE)
    p.chmod(0)
    target = str(p)
    real_open = os.open

    def fake_open(path, *a, **k):  # root reads anything: refuse this file as a non-root user would be
        if os.fspath(path) == target:
            raise PermissionError(13, "Permission denied", target)
        return real_open(path, *a, **k)

    monkeypatch.setattr(os, "open", fake_open)
    with pytest.raises(sv.ConfigError, match="cannot read"):
        load_scenario(p)


@pytest.mark.parametrize("text, field", [
    ("colour = 1\n" + CASE, "scenario.colour"),
    (CASE.replace('case = "lorenz"', 'case = "lorenz"\ncolour = 1'), "scenario.system.colour"),
    (CASE + "colour = 1\n", "scenario.supervisor.colour"),
    (CASE + "[run]\ncolour = 1\n", "scenario.run.colour"),
    (CASE + "[run.options]\ncolour = 1\n", "scenario.run.options.colour"),
    (CASE + "[run.extra]\na = 1\n", "scenario.run.extra"),
    (CASE + "[sweep]\nruns = 2\nlow = [0.0]\nhigh = [1.0]\ncolour = 1\n", "scenario.sweep.colour"),
    (CASE + "[system.params]\ncolour = 1\n", "scenario.system.params.colour"),
    (CASE + "[extra]\na = 1\n", "scenario.extra"),
])
def test_unknown_keys_anywhere(text, field):
    with pytest.raises(sv.ConfigError) as e:
        build_scenario(load_scenario(text))
    assert e.value.field == field, str(e.value)


@pytest.mark.parametrize("opt, needle", [
    ("max_switches = 1e20", "float"),
    ("max_switches = 1000.0", "float"),
    ("max_switches = 99999999999999999999", "64-bit"),
    ("max_steps = 9223372036854775808", "64-bit"),
    ("n_samples = 1e3", "float"),
    ("event_points = -9223372036854775809", "64-bit"),
    ("n_samples = true", "integer"),
])
def test_integer_options(opt, needle):
    with pytest.raises(sv.ConfigError) as e:
        build_scenario(load_scenario(CASE + "[run.options]\n" + opt + "\n"))
    assert e.value.field == "scenario.run.options." + opt.split()[0] and needle in str(e.value), str(e.value)


@pytest.mark.parametrize("entry, field", [
    ("runs = 1e3", "scenario.sweep.runs"),
    ("runs = 2.0", "scenario.sweep.runs"),
    ("runs = 9223372036854775808", "scenario.sweep.runs"),
    ("runs = 4000000000000000000", "scenario.sweep.runs"),  # does not fit in memory
    ("runs = 2\nseed = -1", "scenario.sweep.seed"),
    ("runs = 2\nchunk = 0", "scenario.sweep.chunk"),
    ('runs = 2\nstore = ""', "scenario.sweep.store"),
])
def test_sweep_integers(entry, field):
    text = CASE + f"[sweep]\n{entry}\nlow = [0.1, 0, 0, -1, -1, -1]\nhigh = [0.1, 0, 0, 1, 1, 1]\n"
    with pytest.raises(sv.ConfigError) as e:
        build_scenario(load_scenario(text))
    assert e.value.field == field, str(e.value)


def test_case_systems_need_no_trust():
    built = build_scenario(load_scenario(CASE + "[system.params]\nrho = 27.0\n"))
    assert built.system.params["rho"] == 27.0


# ----------------------------------------------------------------------------- the command line


def _cli(*args, env=None, cwd=None):
    exe = Path(sys.executable).with_name("supervisory")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "supervisory.app.cli"]
    return subprocess.run([*cmd, *args], capture_output=True, text=True, timeout=300, cwd=cwd,
                          env={**os.environ, **(env or {})})


def test_cli_factory_needs_trust(tmp_path):
    name = "sec_cli_factories"
    marker = tmp_path / "imported"
    (tmp_path / f"{name}.py").write_text(FACTORIES.format(marker=str(marker)))
    f = tmp_path / "s.toml"
    f.write_text(scenario(f"{name}:good", "k = 2.0"))
    env = {"PYTHONPATH": os.pathsep.join(p for p in (str(tmp_path), os.environ.get("PYTHONPATH")) if p)}
    proc = _cli("run", str(f), "--format", "json", env=env)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "--trust" in proc.stderr, proc.stderr
    assert proc.stdout == "" and not marker.exists()
    proc = _cli("run", str(f), "--format", "json", "--trust", env=env)
    assert proc.returncode == 0, proc.stderr
    assert marker.exists()
    assert '"status": "completed"' in proc.stdout


def test_cli_os_system_never_runs(tmp_path):
    pwned = tmp_path / "pwned"
    f = tmp_path / "s.toml"
    f.write_text(scenario("os:system", f'command = "touch {pwned}"'))
    for extra in ((), ("--trust",)):
        proc = _cli("run", str(f), *extra)
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("error: scenario.system.factory: ")
        assert ("standard library" if extra else "--trust") in proc.stderr
    assert not pwned.exists()


def test_scenario_docs_state_the_rule():
    doc = (Path(__file__).resolve().parents[1] / "docs" / "scenarios.md").read_text()
    sec = doc.split("## Security", 1)
    assert len(sec) == 2, "docs/scenarios.md has a Security section"
    text = sec[1]
    for needle in ("--trust", "trust=True", "standard library", "[system.params]"):
        assert needle in text, needle
    assert textwrap.dedent(text).strip()
