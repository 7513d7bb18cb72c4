"""The ``restart_step`` option (first step after a switch) on both engines, and the numba engine's log resume."""

from __future__ import annotations

import numpy as np
import pytest

import supervisory as sv
from supervisory.cases import lorenz as L
from reliability_helpers import scalar_linear_system as scalar_system
from test_closed_form import hysteresis_reference

TIGHT = dict(rtol=1e-12, atol=1e-14)
RESTARTS = ("select", "previous")


@pytest.mark.parametrize("restart", RESTARTS)
def test_closed_form_relay_times(engine, restart):
    sysm = scalar_system({"up": 1.0, "down": -2.0})
    part = sv.Partition([1.0, 3.0], ["up", "down", "down"], entry=[0.5, 2.0])
    sup = sv.HysteresisSupervisor(part)
    res = sv.simulate(sysm, sup, [0.2], (0.0, 10.0), engine=engine, restart_step=restart, rtol=1e-11, atol=1e-13)
    ref = hysteresis_reference(0.2, [1.0, -2.0, -2.0], [1.0, 3.0], [0.5, 2.0], 10.0)
    assert res.status is sv.Status.COMPLETED
    assert len(res.switches) == len(ref) > 10
    np.testing.assert_allclose(res.switches.t, [r[0] for r in ref], rtol=0, atol=1e-9)
    assert list(res.switches.to_interval) == [r[2] for r in ref]
    assert sv.check_switch_log(res, sup).ok


def test_previous_proposal_skips_the_initial_step_probe(engine):
    # the same switches with fewer evaluations: no select_initial_step probe after each switch
    sysm = scalar_system({"up": 1.0, "down": -2.0})
    sup = sv.HysteresisSupervisor(sv.Partition([1.0], ["up", "down"], entry=[0.5]))
    # (lazy_dense=False: the count of DOP853's extra dense stages, which the lazy dense output skips
    # on a number of steps that depends on the step sequence, would blur the probe's evaluations)
    kw = dict(engine=engine, rtol=1e-10, atol=1e-12, n_samples=0, lazy_dense=False)
    a = sv.simulate(sysm, sup, [0.2], (0.0, 20.0), restart_step="select", **kw)
    b = sv.simulate(sysm, sup, [0.2], (0.0, 20.0), restart_step="previous", **kw)
    assert len(a.switches) == len(b.switches) > 20
    np.testing.assert_allclose(a.switches.t, b.switches.t, rtol=0, atol=1e-8)  # both to the tolerance
    assert b.n_rhs < a.n_rhs


@pytest.mark.parametrize("restart", RESTARTS)
def test_engines_agree_on_lorenz(restart):
    system = L.lorenz_system(False)
    sup = L.lorenz_supervisors(0.99)["supervisory"]
    kw = dict(TIGHT, n_samples=0, restart_step=restart)
    a = sv.simulate(system, sup, L.initial_state("ic7"), (0.0, 10.0), engine="numba", **kw)
    b = sv.simulate(system, sup, L.initial_state("ic7"), (0.0, 10.0), engine="scipy", **kw)
    assert a.metrics["n_switches"] == b.metrics["n_switches"] > 100
    for k in ("J_e", "J_a", "J_u", "peak_y", "peak_u", "min_gap"):
        assert a.metrics[k] == pytest.approx(b.metrics[k], rel=1e-6), k
    np.testing.assert_allclose(a.switches.t, b.switches.t, atol=1e-8, rtol=0)


def test_bad_restart_step():
    system = L.lorenz_system(False)
    sup = L.lorenz_supervisors(0.99)["supervisory"]
    with pytest.raises(sv.ConfigError, match="restart_step"):
        sv.simulate(system, sup, L.initial_state("ic7"), (0.0, 1.0), restart_step="fast")


def test_log_resume_is_exact():
    # a run whose log fills up stops between two segments and resumes with a larger log: the very
    # numbers of a run with room enough from the start
    from supervisory.engine.numba import driver, layout
    from supervisory.engine.problem import prepare

    system = L.lorenz_system(False)
    sup = L.lorenz_supervisors(0.99)["supervisory"]
    P = prepare(system, sup, L.initial_state("ic7"), (0.0, 5.0), dict(rtol=1e-9, atol=1e-12), engine="numba")
    a = driver.prepare_arrays(P)
    sysfn = driver.compile_system(P)
    te = np.array(P.options.t_eval)
    outs = []
    for cap in (4, 100_000):
        ys, ss = np.empty((te.shape[0], 3)), np.empty(te.shape[0])
        fo, io, log, st, sx, sq, _, _rec = driver.run_core(P, a, sysfn, np.array(P.x0), te, ys, ss, log_cap=cap)
        nl = int(io[layout.I_NLOG])
        outs.append((fo[:layout.NFO], io[:layout.NIO], [v[:nl] for v in log], st, sx, sq, ys, ss))
    (f1, i1, l1, *s1), (f2, i2, l2, *s2) = outs
    assert i1[layout.I_NSW] > 100  # the small log was grown several times
    np.testing.assert_array_equal(f1, f2)
    np.testing.assert_array_equal(i1, i2)
    for u, v in zip(l1 + s1, l2 + s2):
        np.testing.assert_array_equal(u, v)
