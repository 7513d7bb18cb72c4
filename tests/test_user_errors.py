"""User functions that go wrong after the start (docs/numerics.md, "Run statuses"; docs/engines.md), on every engine.

* D4: a result whose length differs from the probe at ``(t0, x0)`` ends the run with status
  ``user_error`` naming the function, the mode, the time and both lengths: never a crash, a
  silent broadcast or an out-of-bounds read (the numba engine used to abort with ``free():
  invalid size`` or overwrite the heap).  Each case runs in a child process first, so that a
  crash would fail the test instead of killing the test run.
* D11: a user function raising after ``t0`` and a dwell function returning an invalid value at
  run time end with ``user_error`` and the partial result; the exception is chained in ``info``.
* D7: a changed global or closure value read by a user function is seen by the numba engine
  (it used to keep the value of its first compile).
* D8: batches report the final interval also without log and samples.
* D9: a scalar output, a complex right-hand side, ``max_switches = 2**63``.
"""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import supervisory as sv
from supervisory.errors import ConfigError

SUP = sv.HysteresisSupervisor(sv.Partition([0.5], ["a", "b"], entry=0.9))


def _system(rhs, output=lambda x: x.copy(), n=2, control=None, disturbance=None):
    return sv.SwitchedSystem({"a": sv.Mode(rhs, control), "b": sv.Mode(rhs, control)}, output, n,
                             disturbance=disturbance)


def _decay(t, x, d):
    return -x


def _run_child(body: str) -> subprocess.CompletedProcess:
    src = "import numpy as np, math, supervisory as sv\n" + textwrap.dedent(body)
    return subprocess.run([sys.executable, "-c", src], capture_output=True, text=True, timeout=600)


# --- D4: lengths ----------------------------------------------------------------------------------------------

LENGTH_CASES = {
    # output shrinks from 2 to 1 values once x[0] < 0.5 (the repro, inverted: longer at the start)
    "output": ("lambda x: x[:2] if x[0] > 0.5 else x[:1]", "_decay", "system.output", 1, 2),
    "output_grows": ("lambda x: x[:1] if x[0] > 0.5 else x[:2]", "_decay", "system.output", 2, 1),
    "rhs": ("lambda x: x.copy()", "lambda t, x, d: -x if x[0] > 0.5 else -x[:1]", "system.modes['b'].rhs", 1, 2),  # s(0) > 0.5: mode b
}


@pytest.mark.parametrize("case", sorted(LENGTH_CASES))
def test_length_change_is_a_user_error(engine, case):
    out_src, rhs_src, field, got, want = LENGTH_CASES[case]
    body = f"""
    def _decay(t, x, d):
        return -x
    S = sv.SwitchedSystem({{"a": sv.Mode({rhs_src}), "b": sv.Mode({rhs_src})}}, {out_src}, 2)
    sup = sv.HysteresisSupervisor(sv.Partition([0.5], ["a", "b"], entry=0.9))
    r = sv.simulate(S, sup, [1.0, 0.3], (0.0, 3.0), engine={engine!r}, n_samples=100001)
    print(r.status.value, r.info.get("function"), r.info.get("length"), r.info.get("expected_length"),
          r.metrics["t_final"] < math.log(2.0) + 0.2, r.t.shape[0] > 0)
    """
    p = _run_child(body)
    assert p.returncode == 0, p.stderr[-2000:]
    status, fn, length, expected, early, has_samples = p.stdout.split()
    assert (status, fn) == ("user_error", field)
    assert (int(length), int(expected)) == (got, want)
    assert early == "True" and has_samples == "True"  # stopped near x[0] = 0.5 (t = ln 2), samples before kept


def test_numba_array_rhs_reading_beyond_the_state_is_refused():
    import numba as nb

    @nb.njit
    def rhs(t, x, d):  # reads x[2] of a 2-state system: compiled code would read past the array
        return np.array([-x[0], -x[1] + 0.0 * x[2]])

    with pytest.raises(ConfigError, match="rhs"):
        sv.simulate(_system(rhs), SUP, [1.0, 0.3], (0.0, 1.0), engine="numba")


def test_disturbance_length_change(engine):
    def dist(t):
        return np.zeros(2) if t < 0.5 else np.zeros(1)

    def rhs(t, x, d):
        return -x + d[0]

    r = sv.simulate(_system(rhs, disturbance=dist), SUP, [1.0, 0.3], (0.0, 2.0), engine=engine)
    assert r.status == sv.Status.USER_ERROR
    assert r.info["function"] == "system.disturbance"
    assert r.info["t_fail"] >= 0.5 and r.metrics["t_final"] <= 0.5  # the first evaluation at t >= 0.5


# --- D11: exceptions and dwell values at run time ---------------------------------------------------------


class Boom(RuntimeError):
    pass


def test_raising_rhs_keeps_partial_result_scipy():
    def rhs(t, x, d):
        if t > 1.0:
            raise Boom("late failure")
        return -x

    r = sv.simulate(_system(rhs), SUP, [1.0, 0.3], (0.0, 3.0), engine="scipy")
    assert r.status == sv.Status.USER_ERROR
    assert r.info["function"] == "system.modes['a'].rhs" or r.info["function"] == "system.modes['b'].rhs"
    assert isinstance(r.info["exception"], Boom)
    assert r.info["t_fail"] > 1.0 and r.metrics["t_final"] <= 1.0 + 1e-12
    assert r.t.shape[0] > 0 and r.t[-1] <= 1.0 + 1e-12 and "late failure" in r.message


def test_raising_output_scipy():
    def out(x):
        if x[0] < 0.2:
            raise ValueError("too small")
        return x.copy()

    r = sv.simulate(_system(_decay, output=out), SUP, [1.0, 0.3], (0.0, 3.0), engine="scipy")
    assert r.status == sv.Status.USER_ERROR and r.info["function"] == "system.output"
    assert isinstance(r.info["exception"], ValueError)


def _grow(t, x, d):
    return x.copy()


def _bad_dwell(bad):
    # fine where the supervisor probes it (the levels and the intervals' midpoints), invalid just above
    # Δ_1 = 0.5 in interval 1: where the run switches into it, at s = 0.5 (+ ulps), t = ln(5/3)
    def dwell(q, s):
        return bad if (q == 1 and 0.5 < s < 0.51) else 0.2

    return dwell


@pytest.mark.parametrize("bad", [0.0, math.nan, -1.0, math.inf])
def test_dwell_invalid_at_run_time_is_a_status(engine, bad):
    sup = sv.DwellTimeSupervisor(sv.Partition([0.5], ["a", "b"], entry=0.9), dwell=_bad_dwell(bad))
    r = sv.simulate(_system(_grow), sup, [0.3, 0.0], (0.0, 3.0), engine=engine)
    assert r.status == sv.Status.USER_ERROR, r.message
    assert r.info["function"] == "supervisor.dwell" and "dwell(1, " in r.message
    assert r.metrics["n_switches"] == 1 and r.t.shape[0] > 0
    assert abs(r.info["t_fail"] - math.log(5.0 / 3.0)) < 1e-6  # at the switch into interval 1


def _raising_dwell(at_start):
    # raises at the first dwell time (t0: s = 0.3 in interval 0) or where the run switches into interval 1
    def dwell(q, s):
        if (at_start and q == 0 and 0.29 < s < 0.31) or (not at_start and q == 1 and 0.5 < s < 0.51):
            raise Boom("no dwell here")
        return 0.2

    return dwell


@pytest.mark.parametrize("at_start", [True, False])
def test_a_raising_dwell_function_is_a_status_that_says_it_raised(engine, at_start):
    sup = sv.DwellTimeSupervisor(sv.Partition([0.5], ["a", "b"], entry=0.9), dwell=_raising_dwell(at_start))
    r = sv.simulate(_system(_grow), sup, [0.3, 0.0], (0.0, 3.0), engine=engine)
    assert r.status == sv.Status.USER_ERROR, r.message
    assert r.info["function"] == "supervisor.dwell" and "supervisor.dwell raised" in r.message
    assert "returned" not in r.message
    if engine == "scipy":
        assert isinstance(r.info["exception"], Boom)
    want = 0.0 if at_start else math.log(5.0 / 3.0)  # t0, or the switch into interval 1
    assert abs(r.info["t_fail"] - want) < 1e-6
    assert r.metrics["n_switches"] == (0 if at_start else 1) and r.t.shape[0] > 0


def test_dwell_invalid_in_batch_is_a_status(engine):
    sup = sv.DwellTimeSupervisor(sv.Partition([0.5], ["a", "b"], entry=0.9), dwell=_bad_dwell(0.0))
    b = sv.simulate_batch(_system(_grow), sup, [[0.3, 0.0], [0.1, 0.0]], (0.0, 1.0), engine=engine)
    assert list(b.status) == ["user_error", "completed"]


# --- D7: values numba froze --------------------------------------------------------------------------------

GAIN = 1.0


def _rhs_global(t, x, d):
    return (-GAIN * x[0], -GAIN * x[1])


def test_changed_global_recompiles():
    global GAIN
    x0, span = [1.0, 1.0], (0.0, 2.0)
    try:
        GAIN = 1.0
        a = sv.simulate(_system(_rhs_global), SUP, x0, span, engine="numba", n_samples=2)
        GAIN = 5.0
        b = sv.simulate(_system(_rhs_global), SUP, x0, span, engine="numba", n_samples=2)
        c = sv.simulate(_system(_rhs_global), SUP, x0, span, engine="scipy", n_samples=2)
    finally:
        GAIN = 1.0
    assert abs(a.x[-1, 0] - math.exp(-2.0)) < 1e-7
    assert abs(b.x[-1, 0] - math.exp(-10.0)) < 1e-7 and abs(c.x[-1, 0] - math.exp(-10.0)) < 1e-7


def test_changed_closure_array_recompiles():
    k = np.array([1.0])

    def rhs(t, x, d):
        return (-k[0] * x[0], -k[0] * x[1])

    S = _system(rhs)
    a = sv.simulate(S, SUP, [1.0, 1.0], (0.0, 2.0), engine="numba", n_samples=2)
    k[0] = 3.0  # the same function object, the same system: only the array's content changed
    b = sv.simulate(S, SUP, [1.0, 1.0], (0.0, 2.0), engine="numba", n_samples=2)
    assert abs(a.x[-1, 0] - math.exp(-2.0)) < 1e-7 and abs(b.x[-1, 0] - math.exp(-6.0)) < 1e-7


def test_user_dispatcher_compiled_earlier_with_old_value():
    import numba as nb

    global GAIN

    @nb.njit
    def rhs(t, x, d):
        return (-GAIN * x[0], -GAIN * x[1])

    try:
        GAIN = 1.0
        rhs(0.0, np.ones(2), np.zeros(0))  # the user's own dispatcher now holds GAIN = 1
        GAIN = 4.0
        r = sv.simulate(_system(rhs), SUP, [1.0, 1.0], (0.0, 1.0), engine="numba", n_samples=2)
    finally:
        GAIN = 1.0
    assert abs(r.x[-1, 0] - math.exp(-4.0)) < 1e-7


# --- D8 and D9 ---------------------------------------------------------------------------------------------


def test_batch_final_interval_without_log(engine):
    b = sv.simulate_batch(_system(_decay), SUP, [[5.0, 0.0], [0.3, 0.0]], (0.0, 5.0), engine=engine)
    np.testing.assert_array_equal(b.initial_interval, [1, 0])
    np.testing.assert_array_equal(b.final_interval, [0, 0])  # 5 e^{-t} falls below χ_0 = 0.45 before t = 5


def test_single_run_final_interval(engine):
    r = sv.simulate(_system(_decay), SUP, [5.0, 0.0], (0.0, 5.0), engine=engine, keep_log=False)
    assert r.initial_interval == 1 and r.final_interval == 0


def test_scalar_output_scipy():
    r = sv.simulate(_system(_decay, output=lambda x: x[0]), SUP, [1.0, 0.0], (0.0, 2.0), engine="scipy")
    assert r.ok and r.n_switches == 1 and r.y.shape == (r.t.shape[0], 1)


def test_complex_rhs_is_refused(engine):
    with pytest.raises(ConfigError, match="complex"):
        sv.simulate(_system(lambda t, x, d: -x * (1 + 0j)), SUP, [1.0, 0.0], (0.0, 1.0), engine=engine)


def test_complex_rhs_later_is_a_user_error_scipy():
    r = sv.simulate(_system(lambda t, x, d: -x if t < 0.5 else -x * (1 + 1j)), SUP, [1.0, 0.0], (0.0, 1.0),
                    engine="scipy")
    assert r.status == sv.Status.USER_ERROR and "complex" in r.message


@pytest.mark.parametrize("limit", [2 ** 63, 10 ** 30])
def test_huge_limits(engine, limit):
    r = sv.simulate(_system(_decay), SUP, [1.0, 0.0], (0.0, 2.0), engine=engine, max_switches=limit,
                    max_steps=limit)
    assert r.ok and r.n_switches == 1


def test_raising_numba_function_keeps_partial_result():
    import numba as nb

    @nb.njit
    def rhs(t, x, d):
        if t > 1.0:
            raise ValueError("late failure")
        return (-x[0], -x[1])

    r = sv.simulate(_system(rhs, output=lambda x: (x[0], x[1])), SUP, [1.0, 0.3], (0.0, 3.0), engine="numba")
    assert r.status == sv.Status.USER_ERROR, r.message
    assert r.info["function"].endswith(".rhs") and r.info["t_fail"] > 1.0
    assert 0.0 < r.metrics["t_final"] <= 1.0 + 1e-12 and r.t.shape[0] > 0


def test_raising_numba_function_in_batch():
    def rhs(t, x, d):
        if x[1] > 0.5 and t > 1.0:
            raise ValueError("late failure")
        return (-x[0], 0.0)

    b = sv.simulate_batch(_system(rhs, output=lambda x: (x[0],)), SUP, [[1.0, 1.0], [1.0, 0.0]], (0.0, 3.0),
                          engine="numba", workers=2)
    assert list(b.status) == ["user_error", "completed"]
    assert 0.0 < b.metrics["t_final"][0] <= 1.0 + 1e-12 and b.metrics["t_final"][1] == 3.0


# -- parameters with defaults: the engine calls rhs(t, x, d), control(t, x), output(x) ---------------------------

def _decay_k(t, x, d, k=2.0):
    return np.array([-k * x[0]])  # (numpy style: compiled as a tuple)


def _decay_tuple(t, x, d, k=0.5, c=0.0):
    return (-k * x[0] + c,)


def _first_scaled(x, scale=1.0):
    return (scale * x[0],)


@pytest.mark.parametrize("engine", ["scipy", "numba"])
def test_parameters_with_defaults_run_with_their_defaults(engine):
    import numba

    modes = {"fast": sv.Mode(_decay_k), "slow": sv.Mode(numba.njit(_decay_tuple))}
    system = sv.SwitchedSystem(modes, output=_first_scaled, n_state=1)
    for name, k in (("fast", 2.0), ("slow", 0.5)):
        r = sv.simulate(system, sv.FixedMode(name), [1.0], (0.0, 1.0), engine=engine, rtol=1e-11, atol=1e-13)
        assert r.ok
        assert r.x[-1, 0] == pytest.approx(math.exp(-k), rel=1e-9)  # closed form x(1) = e^{-k}


def test_keyword_only_parameters_are_a_config_error_on_numba():
    def rhs(t, x, d, *, k=2.0):
        return (-k * x[0],)

    system = sv.SwitchedSystem({"a": sv.Mode(rhs)}, output=_first_scaled, n_state=1)
    with pytest.raises(ConfigError, match="keyword-only") as ei:
        sv.simulate(system, sv.FixedMode("a"), [1.0], (0.0, 1.0), engine="numba")
    assert ei.value.field == "system.modes['a'].rhs"
    assert sv.simulate(system, sv.FixedMode("a"), [1.0], (0.0, 1.0)).ok  # Python calls it as written
