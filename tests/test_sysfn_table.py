"""The two compiled system functions of the numba engine give the same numbers to the last bit.

A new system's first run takes the ``sysfn`` of its shape, which calls the user's functions through
the system's table of addresses (engine/numba/sysfn.py, ``CompiledSystem``; docs/engines.md,
"Compile time"); later runs and batches take the direct ``sysfn``, the user's functions linked in.
Here every kind of user function (tuples, rewritten ``np.array`` literals, arrays that allocate,
fast-math, a default argument, a callable dwell time, a held control, a disturbance) runs both ways
on one problem: outputs, switch logs and samples must be identical bit for bit.  The reference for
what a run computes is not these tests' business: the oracle and closed-form tests hold it.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time

import numba as nb
import numpy as np
import pytest

import supervisory as sv
from supervisory.cases import lorenz as L
from supervisory.cases import pendulum as PD
from supervisory.engine.numba import driver
from supervisory.engine.numba import sysfn as S
from supervisory.engine.problem import prepare
from supervisory.engine.sampling import SampledSupervisor

from numpy_style_lorenz import lorenz_numpy

TOL = {"rtol": 1e-9, "atol": 1e-12}


@pytest.fixture(autouse=True)
def _first_requests_take_the_shape_sysfn(monkeypatch):
    """A direct sysfn an earlier session left in the disk cache would be taken at a first request: not here."""
    monkeypatch.setattr(S, "_in_disk_cache", lambda disp: False)


def _bits(r) -> list:
    """Everything a run returns, as bytes (samples, switch log, metrics, status, counters)."""
    out = [np.ascontiguousarray(a).tobytes() for a in (r.t, r.x, r.y, r.s, r.interval)]
    log = r.switches
    out += [np.ascontiguousarray(a).tobytes() for a in (log.t, log.from_interval, log.to_interval, log.s)]
    out += [repr((k, np.float64(r.metrics[k]).tobytes())) for k in sorted(r.metrics)]
    out += [r.mode, r.status, r.message, r.n_steps, r.n_rhs, r.final_interval]
    return out


def _both(system, sup, x0, T, n_samples=11, method="DOP853"):
    """The run of one fresh problem with the shape's sysfn and with the direct one (``_bits`` of each)."""
    P = prepare(system, sup, x0, (0.0, T), {**TOL, "n_samples": n_samples}, engine="numba", method=method)
    a = driver.prepare_arrays(P)
    obj = S.compile_system(P)
    assert obj.direct is None and obj.sysfn is not None  # a new system's first request: the shape's sysfn
    table = driver._run_with(P, a, obj)
    obj.use_direct()
    assert obj.sysfn is obj.direct is not None
    direct = driver._run_with(P, a, obj)
    assert table.n_switches >= 1  # (the log is compared on something)
    return _bits(table), _bits(direct)


def _fastmath_system():
    @nb.njit(fastmath=True, cache=True)
    def rhs(t, x, d):
        return (x[1], -2.0 * x[0] - 0.3 * x[1] * x[1] * x[1] + d[0])

    @nb.njit(fastmath=True, cache=True)
    def rhs_hi(t, x, d):
        return (x[1], -9.0 * x[0] - 3.0 * x[1] + d[0])

    modes = {"lo": sv.Mode(rhs, control=lambda t, x: (-0.3 * x[1] ** 3,)),
             "hi": sv.Mode(rhs_hi, control=lambda t, x: (-7.0 * x[0] - 2.7 * x[1],))}
    return sv.SwitchedSystem(modes=modes, output=lambda x: (x[0], 0.5 * x[1]), n_state=2,
                             disturbance=lambda t: (0.2 * math.sin(3.0 * t),))


def _defaults_and_arrays_system():
    def rhs(t, x, d, k=2.0):  # a default: numba's Omitted argument, passed as nothing through the table
        out = np.empty(2)
        out[0] = x[1]
        out[1] = -k * x[0] - x[1]
        return out  # allocates (not one literal): an array through the table

    def out_fn(x):
        y = np.empty(1)
        y[0] = x[0] + 0.1 * x[1]
        return y

    modes = {"a": sv.Mode(rhs), "b": sv.Mode(lambda t, x, d: (x[1], -8.0 * x[0] - 4.0 * x[1]))}
    return sv.SwitchedSystem(modes=modes, output=out_fn, n_state=2)


def _two_mode_partition():
    return sv.Partition(levels=[0.0, 0.3], modes=["b", "a"], entry=[0.2])


CASES = {
    "lorenz tuples": lambda: (L.lorenz_system(False), L.lorenz_supervisors(0.99)["supervisory"],
                              L.initial_state("ic7"), 10.0),
    "lorenz disturbed": lambda: (L.lorenz_system(True), L.lorenz_supervisors(0.99)["supervisory"],
                                 L.initial_state("ic8"), 10.0),
    "numpy literals": lambda: (lorenz_numpy("literal", True), L.lorenz_supervisors(0.99)["supervisory"],
                               L.initial_state("ic7"), 10.0),
    "numpy buffers": lambda: (lorenz_numpy("buffer", False), L.lorenz_supervisors(0.99)["supervisory"],
                              L.initial_state("ic7"), 10.0),
    "fast-math": lambda: (_fastmath_system(),
                          sv.HysteresisSupervisor(sv.Partition(levels=[0.0, 0.4], modes=["hi", "lo"],
                                                               entry=[0.3])), [1.5, 0.0], 15.0),
    "default argument, arrays": lambda: (_defaults_and_arrays_system(),
                                         sv.HysteresisSupervisor(_two_mode_partition()), [1.0, 0.0], 8.0),
    "pendulum observers, hybrid": lambda: (PD.pendulum_system(True), PD.pendulum_supervisors()["hybrid"], PD.X0,
                                           10.0),
    "callable dwell": lambda: (_defaults_and_arrays_system(),
                               sv.DwellTimeSupervisor(_two_mode_partition(), dwell=lambda q, s: 0.2 + 0.1 * q),
                               [1.0, 0.0], 8.0),
}


@pytest.mark.filterwarnings("ignore::supervisory.engine.numba.rewrite.AllocationWarning")
@pytest.mark.parametrize("case", sorted(CASES))
def test_the_shape_sysfn_and_the_direct_sysfn_agree_to_the_last_bit(case):
    system, sup, x0, T = CASES[case]()
    table, direct = _both(system, sup, x0, T)
    assert table == direct


def test_a_held_control_runs_the_same_both_ways():
    def plant(t, x, u, d):
        return (x[1], -math.sin(x[0]) - 0.4 * x[1] + u[0] + d[0])

    modes = {"gentle": sv.closed_loop(plant, lambda t, x: (-(1.0 * x[0] + 0.8 * x[1]),)),
             "firm": sv.closed_loop(plant, lambda t, x: (-(6.0 * x[0] + 2.5 * x[1]),))}
    system = sv.SwitchedSystem(modes=modes, output=lambda x: (x[0], x[1]), n_state=2,
                               disturbance=lambda t: (2.0 * math.sin(1.3 * t),))
    part = sv.Partition(levels=[0.0, 0.35, 0.8], modes=["firm", "gentle", "firm"], entry=[0.25, 0.6])
    sup = SampledSupervisor(sv.DwellTimeSupervisor(part, dwell=0.3), 0.02, delay=0.01, noise=0.01, seed=3,
                            hold_control=True)
    table, direct = _both(system, sup, [1.2, 0.0], 10.0)
    assert table == direct


def test_systems_of_one_shape_share_one_sysfn_and_keep_their_own_functions():
    # Lorenz at two values of rho: new closures, the same shape -> one compiled sysfn, two tables
    sup = L.lorenz_supervisors(0.99)["supervisory"]
    x0 = L.initial_state("ic7")
    Ps = [prepare(L.lorenz_system(False, rho=rho), sup, x0, (0.0, 5.0), dict(TOL), engine="numba", method="DOP853")
          for rho in (28.0, 21.0)]
    objs = [S._system_of(P, False) for P in Ps]
    assert objs[0] is not objs[1]
    assert objs[0].sysfn is objs[1].sysfn  # the shape's sysfn, compiled (or loaded) once
    assert objs[0].table[0] == objs[1].table[0] and not np.array_equal(objs[0].table[1:], objs[1].table[1:])

    def run(i):
        return driver._run_with(Ps[i], driver.prepare_arrays(Ps[i]), objs[i])

    first = [run(0), run(1)]
    assert _bits(run(0)) == _bits(first[0])  # (interleaved: each system's table reaches its own functions)
    assert first[0].x.tobytes() != first[1].x.tobytes()
    # and each is its own system: the scipy engine on the same rho, at the same sample times
    for rho, r in zip((28.0, 21.0), first):
        ref = sv.simulate(L.lorenz_system(False, rho=rho), sup, x0, (0.0, 5.0), engine="scipy", t_eval=r.t, **TOL)
        np.testing.assert_allclose(r.x, ref.x, rtol=1e-5, atol=1e-6)


def test_a_system_runs_its_direct_sysfn_from_its_second_request_and_in_a_batch():
    sup = L.lorenz_supervisors(0.99)["supervisory"]
    x0 = L.initial_state("ic7")
    system = L.lorenz_system(False, rho=27.0)
    r1 = sv.simulate(system, sup, x0, (0.0, 3.0), engine="numba", **TOL)
    P = prepare(system, sup, x0, (0.0, 3.0), dict(TOL), engine="numba", method="DOP853")
    obj = S._system_of(P, False)
    assert obj.requests == 1 and obj.direct is None
    shape = obj.sysfn
    r2 = sv.simulate(system, sup, x0, (0.0, 3.0), engine="numba", **TOL)
    assert obj.requests == 2 and obj.direct is not None and obj.sysfn is obj.direct
    assert obj.table[0] == S._jit_entry(obj.direct)
    # the direct one calls the compiled functions themselves (linked in), the shape's through the table
    import inspect

    assert "RHS_0(t, x, d)" in inspect.getsource(obj.direct.py_func)
    assert "RHS_0(tab, t, x, d)" in inspect.getsource(shape.py_func)
    np.testing.assert_array_equal(r1.x, r2.x)
    np.testing.assert_array_equal(r1.switches.t, r2.switches.t)
    assert r1.metrics == r2.metrics
    # a batch takes the direct sysfn at once
    other = L.lorenz_system(False, rho=26.0)
    sv.simulate_batch(other, sup, np.array([x0, x0]), (0.0, 1.0), engine="numba", **TOL)
    Po = prepare(other, sup, x0, (0.0, 1.0), dict(TOL), engine="numba", method="DOP853")
    assert S._system_of(Po, False).direct is not None


_NEW_PROCESS = r"""
import sys
from supervisory.cases import lorenz as L
from supervisory.engine.numba import sysfn as S
from supervisory.engine.problem import prepare
P = prepare(L.lorenz_system(False, rho=float(sys.argv[1])), L.lorenz_supervisors(0.99)["supervisory"],
            L.initial_state("ic7"), (0.0, 1.0), {"rtol": 1e-9, "atol": 1e-12}, engine="numba", method="DOP853")
obj = S.compile_system(P)
if sys.argv[2] == "twice":
    obj = S.compile_system(P)
print(obj.direct is not None)
"""


def test_a_new_process_takes_a_direct_sysfn_from_the_disk_cache():
    # (the disk cache of this test session: the kernel is cached; rho unique to this run of the test)
    rho = 20.0 + (time.time_ns() % 10 ** 9) * 1e-9 + (os.getpid() % 1000) * 1e-12

    def proc(mode):
        p = subprocess.run([sys.executable, "-W", "ignore", "-c", _NEW_PROCESS, repr(rho), mode],
                           capture_output=True, text=True, check=True)
        return p.stdout.split()[-1]

    assert proc("once") == "False"  # never run: the shape's sysfn
    assert proc("twice") == "True"  # run again: the direct one, compiled and cached
    assert proc("once") == "True"  # and a new process finds it




def test_a_direct_sysfn_numba_cannot_compile_leaves_the_shape_sysfn_running(monkeypatch):
    sup = L.lorenz_supervisors(0.99)["supervisory"]
    x0 = L.initial_state("ic7")
    system = L.lorenz_system(False, rho=25.5)
    r1 = sv.simulate(system, sup, x0, (0.0, 2.0), engine="numba", **TOL)
    real = S._compiled
    P = prepare(system, sup, x0, (0.0, 2.0), dict(TOL), engine="numba", method="DOP853")
    obj = S._system_of(P, False)
    shape = obj.sysfn
    monkeypatch.setattr(S, "_compiled", lambda disp: (_ for _ in ()).throw(
        sv.ConfigError("system", "numba cannot combine the system's functions (test)")))
    r2 = sv.simulate(system, sup, x0, (0.0, 2.0), engine="numba", **TOL)  # the second request: no direct sysfn
    assert obj.direct is None and obj.sysfn is shape
    assert _bits(r1) == _bits(r2)
    monkeypatch.setattr(S, "_compiled", real)
    sv.simulate(system, sup, x0, (0.0, 2.0), engine="numba", **TOL)
    assert obj.direct is None  # (not tried again)
