"""``supervisory.core.fingerprint``: a digest of everything that determines a function's numbers (docs/sweeps.md).

Each test changes one thing a function depends on (code, nested code, a closure value, a
global's value, a default, a called function's global, a numba function's Python code, a
dwell callable's closure) and checks that the fingerprint changes, and that an unchanged
rebuild gives the same fingerprint.  Stability across processes is checked in fresh
interpreters with different hash seeds; the sweep refuses a store written with another
closure value in a second process.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import textwrap
import threading

import numpy as np
import pytest

import supervisory as sv
from supervisory.core.fingerprint import (Unfingerprintable, fingerprint, function_fingerprint, supervisor_fingerprint,
                                     system_fingerprint)


def _build(src: str, name: str = "f", **globs):
    """Compile ``src`` in a fresh module namespace holding ``globs``; return the function ``name``."""
    ns = {"__name__": "fp_test_module", "np": np, **globs}
    exec(textwrap.dedent(src), ns)
    return ns[name]


def fp(fn):
    return function_fingerprint(fn)


# ----------------------------------------------------------------------------- what is covered


def test_the_same_source_gives_the_same_fingerprint_and_the_code_counts():
    a = _build("def f(t, x, d):\n    return (-x[0],)\n")
    b = _build("def f(t, x, d):\n    return (-x[0],)\n")
    assert a is not b and fp(a) == fp(b)
    assert fp(a) != fp(_build("def f(t, x, d):\n    return (-2.0 * x[0],)\n"))
    assert fp(a) != fp(_build("def f(t, x, d):\n    return (-x[1],)\n"))  # a constant index
    assert fp(a) != fp(_build("def f(t, y, d):\n    return (-y[0],)\n"))  # local names (co_varnames)
    assert len(fp(a)) == 64 and int(fp(a), 16) >= 0


def test_nested_code_objects_count():
    src = "def f(t, x, d):\n    g = lambda v: v * {c}\n    return (g(x[0]),)\n"
    assert fp(_build(src.format(c="2.0"))) == fp(_build(src.format(c="2.0")))
    assert fp(_build(src.format(c="2.0"))) != fp(_build(src.format(c="3.0")))


def make(k):
    def rhs(t, x, d):
        return (-k * x[0] - x[1], x[0] - k * x[1])
    return rhs


def test_closure_values_count():
    assert fp(make(0.1)) == fp(make(0.1))
    assert fp(make(0.1)) != fp(make(2.0))
    assert fp(make(np.array([1.0, 2.0]))) != fp(make(np.array([1.0, 2.5])))
    assert fp(make(1)) != fp(make(1.0))  # an int and a float are typed differently by numba


def test_global_values_count_recursively_into_called_functions():
    src = "def f(t, x, d):\n    return (-K * helper(x[0]),)\n"
    helper_src = "def helper(v):\n    return v * SCALE\n"
    h1 = _build(helper_src, "helper", SCALE=1.0)
    h2 = _build(helper_src, "helper", SCALE=1.0)
    h3 = _build(helper_src, "helper", SCALE=5.0)
    assert fp(_build(src, K=1.0, helper=h1)) == fp(_build(src, K=1.0, helper=h2))
    assert fp(_build(src, K=1.0, helper=h1)) != fp(_build(src, K=5.0, helper=h1))
    assert fp(_build(src, K=1.0, helper=h1)) != fp(_build(src, K=1.0, helper=h3))  # the callee's global
    # arrays by content: dtype, shape and bytes
    g = "def f(t, x, d):\n    return (A[0] * x[0],)\n"
    base = fp(_build(g, A=np.array([1.0, 2.0])))
    assert base == fp(_build(g, A=np.array([1.0, 2.0])))
    for other in (np.array([1.0, 2.5]), np.array([1.0, 2.0], np.float32), np.array([[1.0, 2.0]]), [1.0, 2.0]):
        assert fp(_build(g, A=other)) != base


def test_an_attribute_name_that_is_also_a_global_is_not_read_as_the_global():
    # x.shape reads the attribute 'shape', not the (unfingerprintable) global of that name
    f = _build("def f(t, x, d):\n    return (x.shape[0] * 1.0,)\n", shape=threading.Lock())
    fp(f)


def test_defaults_and_kwdefaults_count():
    src = "def f(t, x, d, k={k}, *, m={m}):\n    return (-k * m * x[0],)\n"
    base = fp(_build(src.format(k=1.0, m=2.0)))
    assert base == fp(_build(src.format(k=1.0, m=2.0)))
    assert base != fp(_build(src.format(k=1.5, m=2.0)))
    assert base != fp(_build(src.format(k=1.0, m=3.0)))


def test_recursive_and_mutually_recursive_functions_terminate():
    fact = _build("def f(n):\n    return 1 if n <= 1 else n * f(n - 1)\n")
    assert fp(fact) == fp(_build("def f(n):\n    return 1 if n <= 1 else n * f(n - 1)\n"))
    assert fp(fact) != fp(_build("def f(n):\n    return 1 if n <= 2 else n * f(n - 1)\n"))
    ns = {"__name__": "m"}
    exec("def even(n):\n    return n == 0 or odd(n - 1)\ndef odd(n):\n    return n != 0 and even(n - 1)\n", ns)
    a = fp(ns["even"])
    ns["odd"] = _build("def odd(n):\n    return n != 0 and even(n - 2)\n", "odd", even=ns["even"])
    assert fp(ns["even"]) != a
    # a closure holding itself
    def outer():
        def inner(n):
            return 0 if n == 0 else inner(n - 1)
        return inner
    assert fp(outer()) == fp(outer())


def test_numba_functions_through_their_python_code():
    numba = pytest.importorskip("numba")
    j1 = numba.njit(_build("def g(v):\n    return 2.0 * v\n", "g"))
    j2 = numba.njit(_build("def g(v):\n    return 2.0 * v\n", "g"))
    j3 = numba.njit(_build("def g(v):\n    return 3.0 * v\n", "g"))
    src = "def f(t, x, d):\n    return (g(x[0]),)\n"
    assert fp(_build(src, g=j1)) == fp(_build(src, g=j2))
    assert fp(_build(src, g=j1)) != fp(_build(src, g=j3))
    assert fp(j1) != fp(numba.njit(fastmath=True)(j1.py_func))  # the compile options count


def test_modules_classes_builtins_and_sets_by_name_or_content():
    import math

    src = "def f(t, x, d):\n    return (m.sin(x[0]) + abs(x[0]) + len(S),)\n"
    assert fp(_build(src, m=math, S={"a", "b"})) == fp(_build(src, m=math, S={"b", "a"}))
    assert fp(_build(src, m=math, S={"a", "b"})) != fp(_build(src, m=np, S={"a", "b"}))
    assert fp(_build(src, m=math, S={"a", "b"})) != fp(_build(src, m=math, S={"a", "c"}))
    assert fingerprint(np.sin) != fingerprint(np.cos)
    assert fingerprint(sv.Partition) == fingerprint(sv.Partition)
    assert fingerprint(-0.0) != fingerprint(0.0)
    assert fingerprint((1, 2)) != fingerprint([1, 2])
    assert fingerprint({"a": 1, "b": 2}) != fingerprint({"a": 1, "b": 3})


@dataclasses.dataclass(frozen=True)
class Gains:
    k: float
    table: tuple


@dataclasses.dataclass
class Mutable:
    k: float


def test_frozen_dataclasses_by_their_fields_anything_else_is_refused_naming_it():
    src = "def f(t, x, d):\n    return (-G.k * x[0],)\n"
    assert fp(_build(src, G=Gains(1.0, (1, 2)))) == fp(_build(src, G=Gains(1.0, (1, 2))))
    assert fp(_build(src, G=Gains(1.0, (1, 2)))) != fp(_build(src, G=Gains(1.0, (1, 3))))
    for bad in (Mutable(1.0), threading.Lock(), object(), np.random.default_rng(0).normal):
        with pytest.raises(Unfingerprintable) as e:
            function_fingerprint(_build(src, G=bad), "rhs")
        assert e.value.field.startswith("rhs.__globals__['G']")
        assert isinstance(e.value, sv.ConfigError)
    with pytest.raises(Unfingerprintable) as e:  # deep inside: a closure of a callee
        function_fingerprint(_build("def f(x):\n    return h(x)\n", h=make(threading.Lock())), "out")
    assert e.value.field == "out.__globals__['h'].__closure__['k']"
    with pytest.raises(sv.ConfigError) as e:
        function_fingerprint(3.0, "rhs")
    assert e.value.field == "rhs"


def _system(k, **kw):
    def out(x):
        return (x[0],)
    return sv.SwitchedSystem({"a": sv.Mode(make(k)), "b": sv.Mode(make(k), control=make(k))}, out, 2, **kw)


def test_system_fingerprint_covers_modes_output_disturbance_and_breakpoints():
    base = system_fingerprint(_system(0.1))
    assert base == system_fingerprint(_system(0.1))
    assert base == system_fingerprint(_system(0.1, params={"note": "metadata only"}))
    assert base != system_fingerprint(_system(2.0))
    assert base != system_fingerprint(_system(0.1, disturbance=lambda t: (0.0,)))
    s = _system(0.1)
    swapped = sv.SwitchedSystem({"b": s.modes["b"], "a": s.modes["a"]}, s.output, 2)
    assert base != system_fingerprint(swapped)  # the mode order is the mode index
    for bp in ((1.0, 2.0), (1.0, 2.5)):  # another developer adds SwitchedSystem.breakpoints
        t = _system(0.1)
        object.__setattr__(t, "breakpoints", bp)
        assert system_fingerprint(t) != base
    t1, t2 = _system(0.1), _system(0.1)
    object.__setattr__(t1, "breakpoints", (1.0, 2.0))
    object.__setattr__(t2, "breakpoints", (1.0, 2.5))
    assert system_fingerprint(t1) != system_fingerprint(t2)
    with pytest.raises(sv.ConfigError):
        system_fingerprint("not a system")


def test_supervisor_fingerprint_covers_the_partition_and_the_dwell_callable():
    part = sv.Partition([0.5, 2.0], ["a", "b", "a"], entry=0.9)
    h = supervisor_fingerprint(sv.HysteresisSupervisor(part))
    assert h == supervisor_fingerprint(sv.HysteresisSupervisor(sv.Partition([0.5, 2.0], ["a", "b", "a"], entry=0.9)))
    assert h != supervisor_fingerprint(sv.HysteresisSupervisor(sv.Partition([0.5, 2.0], ["a", "b", "a"], entry=0.8)))
    assert h != supervisor_fingerprint(sv.DwellTimeSupervisor(part, 0.5))
    assert supervisor_fingerprint(sv.DwellTimeSupervisor(part, [0.0, 0.5, 0.5])) != \
        supervisor_fingerprint(sv.DwellTimeSupervisor(part, [0.0, 0.5, 0.6]))

    def dwell(c):
        return lambda q, s: c * (q + 1)
    assert supervisor_fingerprint(sv.DwellTimeSupervisor(part, dwell(0.5))) == \
        supervisor_fingerprint(sv.DwellTimeSupervisor(part, dwell(0.5)))
    assert supervisor_fingerprint(sv.DwellTimeSupervisor(part, dwell(0.5))) != \
        supervisor_fingerprint(sv.DwellTimeSupervisor(part, dwell(0.7)))
    assert supervisor_fingerprint(sv.FixedMode("a")) != supervisor_fingerprint(sv.FixedMode("b"))
    from supervisory.analysis.dwell import DwellTimeFunction
    from supervisory.analysis.estimates import ExponentialKL
    from supervisory.analysis.levels import partition_from_bounds

    exp = {"a": ExponentialKL(1.5, 0.7), "b": ExponentialKL(2.0, 2.0), "c": ExponentialKL(1.2, 0.3)}
    p2 = partition_from_bounds((0.1, 0.5, 3.0), ("a", "b", "a", "c"), exp)
    t1 = supervisor_fingerprint(sv.DwellTimeSupervisor(p2, DwellTimeFunction(p2, exp)))
    t2 = supervisor_fingerprint(sv.DwellTimeSupervisor(p2, DwellTimeFunction(p2, exp, t_min=0.01)))
    assert t1 != t2


def test_fingerprinting_is_pure_and_does_not_call_the_function():
    calls = []

    def rhs(t, x, d):
        calls.append(t)
        raise AssertionError("called")
    g = dict(rhs.__globals__)
    fp(rhs)
    assert calls == [] and set(g) == set(rhs.__globals__)


# ----------------------------------------------------------------------------- across processes

_SCRIPT = '''
import sys, threading
import numpy as np
import supervisory as sv
from supervisory.core.fingerprint import function_fingerprint, system_fingerprint, supervisor_fingerprint
from supervisory.cases import lorenz as L

TABLE = {"b", "a", "c", "d"}
ARR = np.linspace(0.0, 1.0, 7)

def fact(n):
    return 1 if n <= 1 else n * fact(n - 1)

def make(k):
    def rhs(t, x, d):
        if x[0] in ("u", "v", "w"):  # a frozenset constant of strings (hash-randomised order)
            return (0.0, 0.0)
        return (-k * x[0] - x[1] * ARR[2] + len(TABLE) * fact(2), x[0] - k * x[1])
    return rhs

k = float(sys.argv[1])
def out(x): return (x[0],)
S = sv.SwitchedSystem({"a": sv.Mode(make(k)), "b": sv.Mode(make(k))}, out, 2)
part = sv.Partition([0.5], ["a", "b"], entry=0.9)
print(function_fingerprint(make(k)))
print(system_fingerprint(S))
print(supervisor_fingerprint(sv.DwellTimeSupervisor(part, lambda q, s: 0.1 + k * q)))
print(system_fingerprint(L.lorenz_system(True)))
print(function_fingerprint(L.lorenz_system))
'''


def _run(tmp_path, script, *args, seed="0"):
    path = tmp_path / "script.py"
    path.write_text(script)
    env = {**os.environ, "PYTHONHASHSEED": seed}
    p = subprocess.run([sys.executable, str(path), *args], capture_output=True, text=True, env=env, timeout=300,
                       cwd=str(tmp_path))
    assert p.returncode == 0, p.stderr
    return p.stdout


def test_the_fingerprint_is_the_same_in_two_fresh_processes(tmp_path):
    a = _run(tmp_path, _SCRIPT, "0.1", seed="1").split()
    b = _run(tmp_path, _SCRIPT, "0.1", seed="2").split()
    c = _run(tmp_path, _SCRIPT, "2.0", seed="1").split()
    assert len(a) == 5 and a == b
    assert [x != y for x, y in zip(a, c)] == [True, True, True, False, False]


_SWEEP = '''
import sys
import numpy as np
import supervisory as sv

def make(k):
    def rhs(t, x, d): return (-k * x[0] - x[1], x[0] - k * x[1])
    return rhs
def out(x): return (x[0],)
def system(k): return sv.SwitchedSystem({"a": sv.Mode(make(k)), "b": sv.Mode(make(k))}, out, 2)
sup = {"h": sv.HysteresisSupervisor(sv.Partition([0.5], ["a", "b"], entry=0.9))}
X = np.random.default_rng(0).uniform(-2, 2, (20, 2))
try:
    r = sv.sweep(system(float(sys.argv[1])), sup, X, (0.0, 10.0), chunk=10, store="m.zarr", engine="scipy")
except sv.ConfigError as exc:
    print("ConfigError", exc.field, str(exc).replace(chr(10), " "))
else:
    print("ok", r.chunks_run, r.chunks_skipped, float(r.dataset["J_e"].sum()))
'''


def test_a_changed_closure_value_is_refused_on_resume_in_another_process(tmp_path):
    first = _run(tmp_path, _SWEEP, "0.1", seed="1").split()
    assert first[:3] == ["ok", "2", "0"]
    same = _run(tmp_path, _SWEEP, "0.1", seed="2").split()
    assert same[:3] == ["ok", "0", "2"] and same[3] == first[3]  # resumed: nothing rerun, the same numbers
    other = _run(tmp_path, _SWEEP, "2.0", seed="3")
    assert other.startswith("ConfigError store") and "system changed" in other
