"""Bad input (issues 2 and 5): a ConfigError naming the field (and index), raised before integration."""

from __future__ import annotations

import math

import numpy as np
import pytest

import supervisory as sv
from supervisory import ConfigError


class Counting:
    """A mode right-hand side that counts its calls (x' = -x, or a bad shape when asked)."""

    def __init__(self, shape=None):
        self.calls = 0
        self.shape = shape

    def __call__(self, t, x, d):
        self.calls += 1
        if self.shape is not None:
            return np.zeros(self.shape)
        return -x


def system(n=1, rhs=None, output=None, disturbance=None):
    rhs = rhs or Counting()
    modes = {"a": sv.Mode(rhs), "b": sv.Mode(Counting())}
    return sv.SwitchedSystem(modes, output=output or (lambda x: x[:1]), n_state=n, disturbance=disturbance)


PART = sv.Partition([1.0, 2.0], ["a", "b", "b"], entry=[0.5, 1.5])
SUP = sv.HysteresisSupervisor(PART)


def raises(field):
    return pytest.raises(ConfigError, match=r"(^|\W)" + __import__("re").escape(field) + r"(\W|$)")


# --- partition ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "levels, field",
    [
        ([1.0, 2.0, 2.0], "partition.levels[2]"),  # not strictly increasing
        ([1.0, 3.0, 2.0], "partition.levels[2]"),  # decreasing
        ([1.0, math.nan, 3.0], "partition.levels[1]"),
        ([1.0, 2.0, math.inf], "partition.levels[2]"),
        ([-1.0, 2.0, 3.0], "partition.levels[0]"),
        (["x", 2.0, 3.0], "partition.levels[0]"),
        ([], "partition.levels"),
        (1.0, "partition.levels"),
    ],
)
def test_bad_levels(levels, field):
    n = len(levels) + 1 if isinstance(levels, list) else 2
    with raises(field):
        sv.Partition(levels, ["a"] * n, entry=0.5)


@pytest.mark.parametrize(
    "entry, field",
    [
        ([0.5, 0.9], "partition.entry[1]"),  # χ1 below Δ1 = 1
        ([0.5, 2.0], "partition.entry[1]"),  # χ1 = Δ2 (must be < Δ2)
        ([1.0, 1.5], "partition.entry[0]"),  # χ0 = Δ1
        ([-0.1, 1.5], "partition.entry[0]"),
        ([math.nan, 1.5], "partition.entry[0]"),
        ([0.5, math.inf], "partition.entry[1]"),
        ([0.5], "partition.entry"),  # wrong number
        (0.0, "partition.entry"),  # ratio <= 0
        (-0.5, "partition.entry"),
        (1.0, "partition.entry"),  # ratio >= 1
        (1.5, "partition.entry"),
        (math.nan, "partition.entry"),
        ("half", "partition.entry"),
    ],
)
def test_bad_entry_levels(entry, field):
    with raises(field):
        sv.Partition([1.0, 2.0], ["a", "b", "b"], entry=entry)


def test_wrong_length_mode_lists():
    with raises("partition.modes"):
        sv.Partition([1.0, 2.0], ["a", "b"], entry=0.5)
    with raises("partition.modes"):
        sv.Partition([1.0, 2.0], ["a", "b", "b", "b"], entry=0.5)
    with raises("partition.modes[1]"):
        sv.Partition([1.0, 2.0], ["a", "", "b"], entry=0.5)


def test_unknown_mode_names_before_integration(engine):
    rhs = Counting()
    sysm = system(rhs=rhs)
    part = sv.Partition([1.0, 2.0], ["a", "nope", "b"], entry=0.5)
    with raises("partition.modes[1]"):
        sv.simulate(sysm, sv.HysteresisSupervisor(part), [0.2], (0.0, 1.0), engine=engine)
    with raises("supervisor.mode"):
        sv.simulate(sysm, sv.FixedMode("nope"), [0.2], (0.0, 1.0), engine=engine)
    assert rhs.calls == 0


# --- dwell times --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "dwell, field",
    [
        (-0.1, "dwell"),
        (math.nan, "dwell"),
        (0.0, "dwell"),  # a constant zero dwell: only T_0 may be zero
        (math.inf, "dwell"),
        ([0.1, -0.2, 0.1], "dwell[1]"),
        ([math.nan, 0.2, 0.1], "dwell[0]"),
        ([-1.0, 0.2, 0.1], "dwell[0]"),
        ([0.1, 0.2, 0.0], "dwell[2]"),  # zero where not allowed
        ([0.1, 0.2], "dwell"),  # wrong number
        ("long", "dwell"),
        (lambda q, s: -1.0, "dwell(0, 0)"),
        (lambda q, s: math.nan if q == 2 else 0.1, "dwell(2, 2)"),
    ],
)
def test_bad_dwell(dwell, field):
    with raises(field):
        sv.DwellTimeSupervisor(PART, dwell)


def test_zero_dwell_allowed_only_for_interval_0():
    sv.DwellTimeSupervisor(PART, [0.0, 0.1, 0.1])  # Remark 3


# --- x0, t_span, tolerances, options --------------------------------------------------------------


@pytest.mark.parametrize(
    "x0, field",
    [
        ([0.1, math.nan], "x0[1]"),
        ([math.inf, 0.1], "x0[0]"),
        ([0.1], "x0"),
        ([0.1, 0.2, 0.3], "x0"),
        ([[0.1, 0.2]], "x0"),
        ("ab", "x0"),
    ],
)
def test_bad_x0(engine, x0, field):
    rhs = Counting()
    with raises(field):
        sv.simulate(system(n=2, rhs=rhs), SUP, x0, (0.0, 1.0), engine=engine)
    assert rhs.calls == 0


@pytest.mark.parametrize(
    "t_span, field",
    [
        ((1.0, 1.0), "t_span"),
        ((1.0, 0.0), "t_span"),
        ((0.0, math.inf), "t_span"),
        ((math.nan, 1.0), "t_span[0]"),
        ((0.0,), "t_span"),
        (5.0, "t_span"),
    ],
)
def test_bad_t_span(engine, t_span, field):
    rhs = Counting()
    with raises(field):
        sv.simulate(system(rhs=rhs), SUP, [0.2], t_span, engine=engine)
    assert rhs.calls == 0


@pytest.mark.parametrize(
    "opts, field",
    [
        (dict(rtol=0.0), "rtol"),
        (dict(rtol=-1e-6), "rtol"),
        (dict(rtol=math.nan), "rtol"),
        (dict(atol=0.0), "atol"),
        (dict(atol=-1.0), "atol"),
        (dict(atol=[1e-9, 1e-9]), "atol"),  # wrong length for n = 1
        (dict(max_step=0.0), "max_step"),
        (dict(max_step=-1.0), "max_step"),
        (dict(first_step=0.0), "first_step"),
        (dict(max_switches=-1), "max_switches"),
        (dict(max_switches=1.5), "max_switches"),
        (dict(event_points=0), "event_points"),
        (dict(blow_up=0.0), "blow_up"),
        (dict(settle_level=-1.0), "settle_level"),
        (dict(tail_fraction=0.0), "tail_fraction"),
        (dict(t_eval=[0.5, 0.2]), "t_eval"),
        (dict(t_eval=[0.0, 2.0]), "t_eval"),
        (dict(n_samples=-3), "n_samples"),
        (dict(no_such_option=1), "no_such_option"),
        (dict(engine="fortran"), "engine"),
        (dict(method="Euler"), "method"),
    ],
)
def test_bad_options(engine, opts, field):
    rhs = Counting()
    kw = dict(engine=engine)
    kw.update(opts)
    with raises(field):
        sv.simulate(system(rhs=rhs), SUP, [0.2], (0.0, 1.0), **kw)
    assert rhs.calls <= 1  # at most the shape probe at (t0, x0)


# --- user functions: not callable, wrong shapes ----------------------------------------------------


def test_not_callable():
    with raises("system.disturbance"):
        sv.SwitchedSystem({"a": sv.Mode(Counting())}, output=lambda x: x, n_state=1, disturbance=3.0)
    with raises("system.output"):
        sv.SwitchedSystem({"a": sv.Mode(Counting())}, output=None, n_state=1)
    with raises("system.modes['a'].rhs"):
        sv.SwitchedSystem({"a": sv.Mode(42)}, output=lambda x: x, n_state=1)
    with raises("system.n_state"):
        sv.SwitchedSystem({"a": sv.Mode(Counting())}, output=lambda x: x, n_state=0)


@pytest.mark.parametrize("shape", [(2,), (1, 1), (0,)])
def test_rhs_wrong_shape(engine, shape):
    rhs = Counting(shape)
    with raises("system.modes['a'].rhs(t0, x0, d)"):
        sv.simulate(system(rhs=rhs), SUP, [0.2], (0.0, 1.0), engine=engine)
    assert rhs.calls == 1


def test_output_wrong_shape(engine):
    with raises("system.output(x0)"):
        sv.simulate(system(output=lambda x: np.zeros((1, 1))), SUP, [0.2], (0.0, 1.0), engine=engine)
    with raises("system.output(x0)"):
        sv.simulate(system(output=lambda x: np.zeros(0)), SUP, [0.2], (0.0, 1.0), engine=engine)
    with raises("system.output(x0)"):
        sv.simulate(system(output=lambda x: np.array([np.nan])), SUP, [0.2], (0.0, 1.0), engine=engine)


def test_control_wrong_shape(engine):
    modes = {"a": sv.Mode(Counting(), control=lambda t, x: np.zeros((2, 2))), "b": sv.Mode(Counting())}
    sysm = sv.SwitchedSystem(modes, output=lambda x: x, n_state=1)
    with raises("system.modes['a'].control(t0, x0)"):
        sv.simulate(sysm, SUP, [0.2], (0.0, 1.0), engine=engine)


@pytest.mark.parametrize(
    "dist",
    [lambda t: np.zeros((2, 2)), lambda t: np.array([np.nan]), lambda t: "noise"],
    ids=["2-D", "NaN", "not-numbers"],
)
def test_disturbance_wrong_shape(engine, dist):
    rhs = Counting()
    with raises("system.disturbance(t0)"):
        sv.simulate(system(rhs=rhs, disturbance=dist), SUP, [0.2], (0.0, 1.0), engine=engine)
    assert rhs.calls == 0


def test_user_function_raising_is_a_config_error(engine):
    def boom(x):
        raise RuntimeError("no")

    with raises("system.output"):
        sv.simulate(system(output=boom), SUP, [0.2], (0.0, 1.0), engine=engine)


def test_config_error_is_a_value_error():
    assert issubclass(ConfigError, ValueError)
    assert issubclass(ConfigError, sv.SupervisoryError)
