"""The result assembly (``engine.assemble``): types, shapes and the metric formulas, on both engines.

Kills the assembly survivors of ``make mutation`` (docs/testing.md): dtypes of the log and the
samples when they are empty, the mode names, ``T = t1 - t0`` with ``t0 != 0``, the shortest gap of
exactly two switches, the NaN rows of an output that fails at a sample.  References: closed forms
(``x' = -k x``), and the documented result layout (``supervisory.core.result``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import supervisory as sv


def _decay(t, x, d):
    return -1.0 * x


def _grow(t, x, d):
    return 1.0 * x


def _ident(x):
    return x.copy()


SYS = sv.SwitchedSystem({"decay": sv.Mode(_decay), "grow": sv.Mode(_grow)}, output=_ident, n_state=1)


def test_empty_log_and_samples_have_their_documented_types(engine):
    """No switch, no sample: the arrays are still int64 intervals and float times/levels, shaped (0,)."""
    res = sv.simulate(SYS, sv.FixedMode("decay"), [1.0], (0.0, 1.0), engine=engine, n_samples=0)
    log = res.switches
    assert log.t.dtype == np.float64 and log.s.dtype == np.float64 and log.t.shape == (0,)
    assert log.from_interval.dtype == np.int64 and log.to_interval.dtype == np.int64
    assert res.t.shape == (0,) and res.x.shape == (0, 1) and res.y.shape == (0, 1) and res.s.shape == (0,)
    assert res.interval.dtype == np.int64 and res.interval.shape == (0,) and res.mode == ()


def test_log_names_the_modes_and_types(engine):
    """Every switch carries the names of the modes it leaves and enters (θ of each interval)."""
    part = sv.Partition([1.0], ["grow", "decay"], entry=[0.5])
    res = sv.simulate(SYS, sv.HysteresisSupervisor(part), [0.9], (0.0, 3.0), engine=engine, rtol=1e-11, atol=1e-13)
    log = res.switches
    assert len(log) >= 3
    names = ("grow", "decay")
    assert log.from_mode == tuple(names[q] for q in log.from_interval)
    assert log.to_mode == tuple(names[q] for q in log.to_interval)
    assert log.from_interval.dtype == np.int64 and res.interval.dtype == np.int64
    assert res.mode == tuple(names[q] for q in res.interval)


def test_functionals_with_a_shifted_span(engine):
    """``J_e = ∫|y|² / T`` and ``J_a`` with ``T = t1 - t0`` (here ``t0 = 2``, ``T = 3``), against the closed form."""
    res = sv.simulate(SYS, sv.FixedMode("decay"), [1.0], (2.0, 5.0), engine=engine, rtol=1e-11, atol=1e-13)
    T = 3.0
    integral = (1.0 - math.exp(-2 * T)) / 2  # ∫_0^3 e^{-2τ} dτ
    assert res.metrics["J_e"] == pytest.approx(integral / T, rel=1e-9)
    tail = (math.exp(-2 * 0.9 * T) - math.exp(-2 * T)) / 2
    assert res.metrics["J_a"] == pytest.approx(tail / (0.1 * T), rel=1e-8)


def test_min_gap_of_exactly_two_switches(engine):
    """Two switches: ``min_gap`` is their distance (``inf`` needs fewer than two)."""
    # up from 0.5 at Δ_1 = 1 (t = ln 2) into the decaying mode, down at χ_0 = 0.75 (t = ln 2 + ln(4/3))
    part = sv.Partition([1.0], ["grow", "decay"], entry=[0.75])
    sysm = sv.SwitchedSystem({"grow": sv.Mode(_grow), "decay": sv.Mode(_decay)}, output=_ident, n_state=1)
    res = sv.simulate(sysm, sv.HysteresisSupervisor(part), [0.5], (0.0, math.log(2) + math.log(4 / 3) + 0.2),
                      engine=engine, rtol=1e-12, atol=1e-14)
    assert len(res.switches) == 2
    assert res.metrics["min_gap"] == pytest.approx(math.log(4 / 3), abs=1e-9)
    one = sv.simulate(sysm, sv.HysteresisSupervisor(part), [0.5], (0.0, 0.9), engine=engine)
    assert len(one.switches) == 1 and one.metrics["min_gap"] == math.inf


def _out_fails_low(x):
    if x[0] < 0.3:
        raise ValueError("below 0.3")
    return x.copy()


def test_output_failing_at_a_sample_is_a_nan_row():
    """A sampled state where the output raises gives a NaN row of ``y`` (and ``s``), not an exception."""
    from supervisory.engine.assemble import _output_row
    from supervisory.engine.problem import prepare

    sysm = sv.SwitchedSystem({"decay": sv.Mode(_decay)}, output=_out_fails_low, n_state=1)
    P = prepare(sysm, sv.FixedMode("decay"), [1.0], (0.0, 1.0), {})
    np.testing.assert_array_equal(_output_row(P, np.array([0.5])), [0.5])
    row = _output_row(P, np.array([0.1]))
    assert row.shape == (1,) and np.isnan(row).all()


def _out_changes_length(x):
    return x.copy() if x[0] >= 0.3 else np.array([x[0], 0.0])


def test_output_changing_length_at_a_sample_is_a_nan_row():
    from supervisory.engine.assemble import _output_row
    from supervisory.engine.problem import prepare

    sysm = sv.SwitchedSystem({"decay": sv.Mode(_decay)}, output=_out_changes_length, n_state=1)
    P = prepare(sysm, sv.FixedMode("decay"), [1.0], (0.0, 1.0), {})
    row = _output_row(P, np.array([0.1]))
    assert row.shape == (1,) and np.isnan(row).all()
