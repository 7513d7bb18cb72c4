"""Natural numpy code on the numba engine: ``return np.array([...])`` runs as a tuple, other arrays get a notice.

The reference is the case study's own tuple-returning Lorenz functions (cases/lorenz.py): the
same modes written with ``np.array`` literals (tests/numpy_style_lorenz.py) must give the very
same run, to the last bit, and must not be reported as allocating; the same modes filling a new
array entry by entry still give the same run but are reported once per function.
"""

from __future__ import annotations

import math
import warnings

import numba as nb
import numpy as np
import pytest

import supervisory as sv
from numpy_style_lorenz import lorenz_numpy
from supervisory.cases import lorenz as L
from supervisory.engine.numba.rewrite import AllocationWarning, allocates, tuple_returns


def _run(system, T=4.0):
    sup = L.lorenz_supervisors(0.99)["supervisory"]
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        r = sv.simulate(system, sup, L.initial_state("ic7"), (0.0, T), engine="numba", rtol=1e-9, atol=1e-12)
    return r, [x for x in w if issubclass(x.category, AllocationWarning)]


def _same(a, b):
    for k in ("t", "x", "y", "s"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    assert np.array_equal(a.switches.t, b.switches.t)
    assert {k: np.float64(v).tobytes() for k, v in a.metrics.items()} == \
           {k: np.float64(v).tobytes() for k, v in b.metrics.items()}
    assert (a.n_steps, a.n_rhs, a.status) == (b.n_steps, b.n_rhs, b.status)


@pytest.mark.parametrize("disturbed", [False, True])
def test_array_literals_give_the_tuple_run_without_notice(disturbed):
    ref, _ = _run(L.lorenz_system(disturbed))
    got, notices = _run(lorenz_numpy("literal", disturbed))
    _same(ref, got)
    assert ref.metrics["n_switches"] > 5
    assert notices == []


def test_filled_arrays_give_the_same_run_and_one_notice_per_function():
    ref, _ = _run(L.lorenz_system(True))
    system = lorenz_numpy("buffer", True)
    got, notices = _run(system)
    _same(ref, got)
    fields = sorted(str(n.message).split(" returns ")[0] for n in notices)
    # (not the disturbance: its result is an argument of the right-hand sides, kept as the user wrote it)
    assert fields == sorted(["system.output", "system.modes['cancellation'].rhs",
                             "system.modes['cancellation'].control", "system.modes['linear'].rhs",
                             "system.modes['linear'].control", "system.modes['no_control'].rhs"])
    _, again = _run(system)
    assert again == []  # once per function


def test_rewrite_keeps_closures_globals_and_defaults():
    scale = 3.0

    def f(t, x, d, k=2.0):
        if t > 1.0:
            return np.array([scale * x[0], k * math.cos(t)])
        return np.array((x[0] + scale, k), dtype=float)

    g = tuple_returns(f)
    x = np.array([0.5])
    for t in (0.0, 2.0):
        assert g(t, x, None) == tuple(f(t, x, None))
    assert tuple_returns(nb.njit(f).py_func) is not None


@pytest.mark.parametrize("src", [
    "def f(x):\n    return np.array([x[0], x[1]]) if x[0] > 0 else np.array([x[0]])\n",  # not a literal return
    "def f(x):\n    if x[0] > 0:\n        return np.array([x[0], x[1]])\n    return np.array([x[0]])\n",  # lengths
    "def f(x):\n    return np.array([*x])\n",  # starred
    "def f(x):\n    return np.array([x[0], x[1]], dtype=np.int64)\n",  # not a float dtype
    "def f(x):\n    y = np.empty(2)\n    return y\n",
    "def f(x):\n    def g():\n        return 1.0\n    return np.array([g(), x[0]])\n",  # nested function
])
def test_rewrite_refuses_other_shapes(src, tmp_path):
    path = tmp_path / "mod.py"
    path.write_text("import numpy as np\n" + src)
    ns = {}
    exec(compile(path.read_text(), str(path), "exec"), ns)
    import linecache

    linecache.checkcache(str(path))
    assert tuple_returns(ns["f"]) is None


def test_a_constant_array_is_not_an_allocation():
    const = np.zeros(3)

    def d(t):
        return const

    def y(x):
        return x * 2.0

    assert not allocates(d)
    assert allocates(y)


def test_an_array_disturbance_stays_an_array_for_the_modes():
    """A right-hand side computing with ``d`` as an array (``-x + d``) compiles: the disturbance is not rewritten."""

    @nb.njit
    def dist(t):
        return np.array([0.5 * math.sin(t)])

    @nb.njit
    def rhs(t, x, d):
        return -x + d

    sysm = sv.SwitchedSystem({"a": sv.Mode(rhs)}, output=lambda x: x, n_state=1, disturbance=dist)
    res = sv.simulate(sysm, sv.FixedMode("a"), [1.0], (0.0, 2.0), engine="numba", rtol=1e-10, atol=1e-12)
    # x' = -x + 0.5 sin t: x(t) = (1 + 0.25) e^{-t} + 0.25 (sin t - cos t)
    t = 2.0
    assert abs(res.x[-1, 0] - (1.25 * math.exp(-t) + 0.25 * (math.sin(t) - math.cos(t)))) < 1e-8


# --- lambdas: the body's source span from the positions of the lambda's own instructions -------------

_K = 3.0
_ONE_LINE = (lambda t, x: np.array([-1.5 * x[0]]), lambda t, x: np.array([-2.5 * x[0], _K * x[0]]))


def _make_lambda(a):
    return lambda t, x, d, b=2.0: np.array([a * x[0] + d[0],
                                            b * math.sin(x[0])])


def test_lambdas_are_rewritten_each_for_itself():
    x, d = np.array([0.7]), np.array([0.25])
    first, second = (tuple_returns(f) for f in _ONE_LINE)  # two lambdas on one line
    assert first(0.0, x) == tuple(_ONE_LINE[0](0.0, x)) and len(first(0.0, x)) == 1
    assert second(0.0, x) == tuple(_ONE_LINE[1](0.0, x)) and len(second(0.0, x)) == 2
    f = _make_lambda(7.0)  # a closure, a default, a body over two lines
    g = tuple_returns(f)
    assert g is not None and g(1.0, x, d) == tuple(f(1.0, x, d)) and g.__defaults__ == (2.0,)
    assert g.__name__ == "<lambda>" and g.__qualname__.endswith("<lambda>.as_tuple")


@pytest.mark.parametrize("fn", [
    lambda t, x: x * 2.0,  # not a literal
    lambda t, x: np.array([x[0]]) if t > 0 else np.array([2.0 * x[0]]),  # not one literal
    lambda t, x: np.array([*x]),  # starred
    lambda *a: np.array([a[0]]),  # not plain positional arguments
    lambda t, x: np.array([x[0]], dtype=np.int64),  # not a float dtype
])
def test_lambdas_of_other_shapes_are_left_as_written(fn):
    assert tuple_returns(fn) is None


def test_a_lambda_family_runs_as_its_tuple_twin_without_notice():
    def family(as_tuples):
        if as_tuples:
            gentle = sv.Mode(lambda t, x, d: (-0.5 * x[0] + d[0],), control=lambda t, x: (-1.5 * x[0],))
            fast = sv.Mode(lambda t, x, d: (-5.0 * x[0] + d[0],), control=lambda t, x: (-6.0 * x[0],))
            return sv.SwitchedSystem({"gentle": gentle, "fast": fast}, output=lambda x: (x[0],), n_state=1,
                                     disturbance=lambda t: (0.01 * math.sin(t),))
        gentle = sv.Mode(lambda t, x, d: np.array([-0.5 * x[0] + d[0]]), control=lambda t, x: np.array([-1.5 * x[0]]))
        fast = sv.Mode(lambda t, x, d: np.array([-5.0 * x[0] + d[0]]), control=lambda t, x: np.array([-6.0 * x[0]]))
        return sv.SwitchedSystem({"gentle": gentle, "fast": fast}, output=lambda x: np.array([x[0]]), n_state=1,
                                 disturbance=lambda t: np.array([0.01 * math.sin(t)]))

    sup = sv.HysteresisSupervisor(sv.Partition(levels=[0.1, 2.0], modes=["gentle", "fast", "gentle"], entry=0.9))
    runs = []
    for as_tuples in (True, False):
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            r = sv.simulate(family(as_tuples), sup, [5.0], (0.0, 10.0), engine="numba", rtol=1e-10, atol=1e-12)
        runs.append((r, [x for x in w if issubclass(x.category, AllocationWarning)]))
    (ref, _), (got, notices) = runs
    assert notices == []
    _same(ref, got)
    assert ref.n_switches == 2


@pytest.mark.parametrize("kind", ["def", "lambda"])
def test_a_source_file_edited_since_is_not_rewritten(kind, tmp_path):
    """The rewrite reads the function's source file: if it no longer holds the running function (edited
    since), the function is compiled as it runs, never from the edited text."""
    import linecache

    path = tmp_path / f"edited_{kind}.py"
    if kind == "def":
        src = "import numpy as np\ndef f(t, x):\n    return np.array([x[0] + 2.0 * x[1]])\n"
    else:
        src = "import numpy as np\nf = lambda t, x: np.array([x[0] + 2.0 * x[1]])\n"
    path.write_text(src)
    ns = {}
    exec(compile(src, str(path), "exec"), ns)
    linecache.checkcache(str(path))
    assert tuple_returns(ns["f"]) is not None  # as written: rewritten
    path.write_text(src.replace("x[0] + 2.0", "x[0] - 2.0"))  # the same constants and names, another operation
    linecache.checkcache(str(path))
    assert tuple_returns(ns["f"]) is None
