"""Tests that kill the mutants `make mutation` left alive in system.py, partition.py, supervisors.py, result.py.

Each test's docstring names the mutants it kills ("kills: <module> L<line> #<mutmut number> <change>", the
line numbers of commit 9ddeb43, the same at 7fcbe33; mutmut's names and the verdict table are in
docs/testing.md).  The expected values are hand computations and the documented semantics, never
values read back from the code under test:

* every input error is a ``ConfigError`` naming the offending field (and index) and saying what is
  wrong (errors.py; docs/cli.md shows ``partition.entry: entry ratio must lie in (0, 1), got 1.5``):
  the table below spells out, by hand, the field and the reason of each validation rule;
* ``SupervisorSpec`` is the documented numeric form: ``levels`` ``Δ_0..Δ_M``, ``entry`` ``χ_0..χ_{M-1}``,
  ``dwell`` the ``M + 1`` constant dwell times (``nan`` where ``dwell_fn`` is used, zero for the
  supervisors without a dwell), ``dwell_fn`` the callable or ``None``;
* ``SwitchLog.records()`` / ``SimulationResult.summary()`` / ``plot()`` as their docstrings say.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import supervisory as sv
from supervisory.errors import ConfigError
from supervisory.core.result import SimulationResult, Status, SwitchLog
from supervisory.core.supervisors import KIND_DWELL, KIND_FIXED, KIND_HYSTERESIS


def _rhs(t, x, d):
    return -x


def _out(x):
    return x


MODE = sv.Mode(_rhs)
PART = sv.Partition([1.0, 3.0], ["a", "b", "c"], entry=0.5)  # Δ = (0, 1, 3), χ = (0.5, 1.5)


def _system(**kw):
    args = dict(modes={"a": MODE}, output=_out, n_state=1)
    args.update(kw)
    return sv.SwitchedSystem(**args)


class _StrWithNdim(str):
    """A str that numpy's ``np.ndim`` takes for an array (the one way a str reaches the sequence branch)."""

    ndim = 1


def _dwell_valid_only_below_10(q, s):
    return 1.0 if s < 10.0 else -1.0


def _raise(q, s):
    return 1.0 / 0.0


# (id, build, field, reason, the mutants this case kills)
CONFIG_ERRORS = [
    # --- system.py ---
    ("plant", lambda: sv.closed_loop(5, lambda t, x: x), "plant", "must be callable plant(t, x, u, d)",
     "system.py L48 #4-#11 (field/reason None, removed, XX-wrapped, upper-cased)"),
    ("controller", lambda: sv.closed_loop(lambda t, x, u, d: x, 5), "controller", "must be callable controller(t, x)",
     "system.py L50 #14-#21"),
    ("modes-empty", lambda: _system(modes={}), "system.modes", "must be a non-empty mapping name -> Mode",
     "system.py L95 #1 `or` → `and`, L96 #4-#12"),
    ("modes-list", lambda: _system(modes=[MODE]), "system.modes", "must be a non-empty mapping name -> Mode",
     "system.py L95 #1 `or` → `and`"),
    ("mode-name-empty", lambda: _system(modes={"": MODE}), "system.modes",
     "mode names must be non-empty strings, got ''", "system.py L98 #13 `or` → `and`, L99 #16-#21"),
    ("mode-name-int", lambda: _system(modes={1: MODE}), "system.modes",
     "mode names must be non-empty strings, got 1", "system.py L98 #13 `or` → `and`"),
    ("mode-not-a-mode", lambda: _system(modes={"a": 5}), "system.modes['a']", "must be a Mode, got int",
     "system.py L101 #23-#27"),
    ("rhs", lambda: _system(modes={"a": sv.Mode(5)}), "system.modes['a'].rhs", "must be callable rhs(t, x, d)",
     "system.py L103 #31, #34, #35"),
    ("control", lambda: _system(modes={"a": sv.Mode(_rhs, control=5)}), "system.modes['a'].control",
     "must be callable control(t, x) or None", "system.py L105 #40-#46"),
    ("output", lambda: _system(output=5), "system.output", "must be callable output(x)",
     "system.py L107 #50, #55, #56"),
    ("n_state-bool", lambda: _system(n_state=True), "system.n_state", "must be a positive integer, got True",
     "system.py L108 #58 `or` → `and`, L109 #63"),
    ("n_state-float", lambda: _system(n_state=2.5), "system.n_state", "must be a positive integer, got 2.5",
     "system.py L108 #58 `or` → `and`"),
    ("disturbance", lambda: _system(disturbance=5), "system.disturbance", "must be callable disturbance(t) or None",
     "system.py L111 #73, #78-#80"),
    # --- partition.py ---
    ("levels-str", lambda: sv.Partition("12", ["a", "b"]), "partition.levels", "must be a sequence of numbers",
     "partition.py L53 #11, #16, #17"),
    ("levels-empty", lambda: sv.Partition([], ["a"]), "partition.levels", "needs at least one positive level Δ_1",
     "partition.py L60 #36, #41-#43"),
    ("levels-only-zero", lambda: sv.Partition([0.0], ["a"]), "partition.levels",
     "needs at least one positive level Δ_1", "partition.py L60 #36, #41-#43"),
    ("level-zero-after-leading-zero", lambda: sv.Partition([0.0, 0.0], ["a", "b"]), "partition.levels[1]",
     "must be > 0, got 0.0", "partition.py L62 #45 `<=` → `<`, L63 #48"),
    ("level-negative-after-leading-zero", lambda: sv.Partition([0.0, -1.0], ["a", "b"]), "partition.levels[1]",
     "must be > 0, got -1.0", "partition.py L58 #32 offset None, #33 offset 2, L63 #51 `i + offset` → `i - offset`"),
    ("levels-decreasing", lambda: sv.Partition([1.0, 0.5], ["a", "b", "c"]), "partition.levels[1]",
     "levels must be strictly increasing, got 1.0 then 0.5", "partition.py L64 #54 `i > 0` → `i > 1`, L65 #59"),
    ("levels-decreasing-after-leading-zero", lambda: sv.Partition([0.0, 2.0, 1.0], ["a", "b", "c"]),
     "partition.levels[2]", "levels must be strictly increasing, got 2.0 then 1.0",
     "partition.py L66 #62 `i + offset` → `i - offset`, L67 #64 `lv[i - 1]` → `lv[i - 2]`"),
    ("modes-str", lambda: sv.Partition([1.0], "ab"), "partition.modes", "must be a sequence of mode names",
     "partition.py L71 #68 `or` → `and`, L72 #76-#83"),
    ("modes-count", lambda: sv.Partition([1.0, 2.0], ["a", "b"]), "partition.modes",
     "needs 3 mode names (one per interval) for 2 levels, got 2", "partition.py L75 #90, L77 #95, #96"),
    ("mode-empty-name", lambda: sv.Partition([1.0], ["a", ""]), "partition.modes[1]",
     "must be a non-empty string, got ''", "partition.py L81 #102"),
    ("entry-ratio", lambda: sv.Partition([1.0], ["a", "b"], entry=1.5), "partition.entry",
     "entry ratio must lie in (0, 1), got 1.5", "partition.py L86 #123 (the message of docs/cli.md)"),
    ("entry-str", lambda: sv.Partition([1.0], ["a", "b"], entry="0.5"), "partition.entry",
     "must be a ratio or a sequence of entry levels", "partition.py L90 #139 `or` → `and`, L91 #148, #153, #154"),
    ("entry-count", lambda: sv.Partition([1.0, 2.0], ["a", "b", "c"], entry=[0.5]), "partition.entry",
     "needs 2 entry levels χ_0..χ_1, got 1", "partition.py L93 #157, L94 #162, #163"),
    ("entry-out-of-interval", lambda: sv.Partition([1.0, 2.0], ["a", "b", "c"], entry=[0.5, 2.5]),
     "partition.entry[1]", "χ_1 = 2.5 must lie in [Δ_1, Δ_2) = [1.0, 2.0)",
     "partition.py L99 #178, L101 #181-#183"),
    ("check-modes", lambda: sv.Partition([1.0], ["a", "z"]).check_modes(["a", "b"]), "partition.modes[1]",
     "unknown mode 'z'; the system has ['a', 'b']", "partition.py L129 #6"),
    # --- supervisors.py ---
    ("dwell-not-a-number", lambda: sv.DwellTimeSupervisor(PART, "abc"), "dwell",
     "dwell time must be a number, got 'abc'", "supervisors.py L57 #3, #4"),
    ("dwell-nan", lambda: sv.DwellTimeSupervisor(PART, math.nan), "dwell", "dwell time is NaN",
     "supervisors.py L59 #9, #12-#14"),
    ("dwell-inf", lambda: sv.DwellTimeSupervisor(PART, math.inf), "dwell",
     "dwell time must be finite (bounded, Assumption 2), got inf", "supervisors.py L61 #17, #18"),
    ("dwell-negative", lambda: sv.DwellTimeSupervisor(PART, -1.0), "dwell", "dwell time must be >= 0, got -1.0",
     "supervisors.py L63 #24"),
    ("dwell-zero", lambda: sv.DwellTimeSupervisor(PART, 0.0), "dwell",
     "dwell time must be > 0 (only T_0 may be zero, Remark 3)",
     "supervisors.py L65 #32, #35-#37; L154 #63, #68, #69 (the field \"dwell\")"),
    ("dwell-list-zero-T1", lambda: sv.DwellTimeSupervisor(PART, [0.0, 0.0, 1.0]), "dwell[1]",
     "dwell time must be > 0 (only T_0 may be zero, Remark 3)", "supervisors.py L65 #32, #35-#37"),
    ("hysteresis-partition", lambda: sv.HysteresisSupervisor("p"), "supervisor.partition",
     "must be a Partition, got str", "supervisors.py L111 #2-#8"),
    ("dwell-partition", lambda: sv.DwellTimeSupervisor("p", 1.0), "supervisor.partition",
     "must be a Partition, got str", "supervisors.py L137 #2-#8"),
    ("dwell-callable-raises", lambda: sv.DwellTimeSupervisor(PART, _raise), "dwell(0, 0)",
     "raised ZeroDivisionError: float division by zero", "supervisors.py L150 #32-#36"),
    ("dwell-str-array-like", lambda: sv.DwellTimeSupervisor(PART, _StrWithNdim("ab")), "dwell",
     "must be a number, a list or a callable T(q, s)", "supervisors.py L157 #71-#79"),
    ("dwell-list-length", lambda: sv.DwellTimeSupervisor(PART, [1.0, 1.0]), "dwell",
     "needs 3 dwell times T_0..T_2, got 2", "supervisors.py L160 #85, #86, #89-#92"),
    ("dwell-run-time", lambda: sv.DwellTimeSupervisor(PART, _dwell_valid_only_below_10).dwell_time(1, 20.0),
     "dwell(1, 20)", "dwell time must be >= 0, got -1.0", "supervisors.py L170 #3"),
    ("fixed-mode-int", lambda: sv.FixedMode(5), "supervisor.mode", "must be a mode name, got 5",
     "supervisors.py L188 #1 `or` → `and`, L189 #4-#9"),
    ("fixed-mode-empty", lambda: sv.FixedMode(""), "supervisor.mode", "must be a mode name, got ''",
     "supervisors.py L188 #1 `or` → `and`"),
    ("fixed-mode-unknown", lambda: sv.FixedMode("z").spec(["a", "b"]), "supervisor.mode",
     "unknown mode 'z'; the system has ['a', 'b']", "supervisors.py L193 #3"),
]


@pytest.mark.parametrize("build,field,reason,kills", [c[1:] for c in CONFIG_ERRORS], ids=[c[0] for c in CONFIG_ERRORS])
def test_config_errors_name_the_field_and_say_why(build, field, reason, kills):
    """kills: the message mutants of every validation rule (each case's `kills` column), e.g.
    system.py L48 `ConfigError("plant", …)` → `ConfigError(None, …)`, partition.py L64 `i > 0` → `i > 1`,
    supervisors.py L188 `or` → `and`.

    The documented contract (errors.py): a ConfigError, raised before any integration, naming the
    offending field and index, with the reason; ``str(err)`` is ``"<field>: <reason>"``.
    """
    with pytest.raises(ConfigError) as info:
        build()
    err = info.value
    assert (err.field, err.reason) == (field, reason), kills
    assert str(err) == f"{field}: {reason}"


# --------------------------------------------------------------------------------------- system.py


def test_closed_loop_passes_time_state_disturbance_and_name():
    """kills: system.py L42 #1 default name "" → "XXXX"; L53 #22 `plant(None, …)`, #25 `plant(…, None)`,
    #30 `controller(None, x)`; L55 #36 `name=None`, #39 name dropped.

    ``rhs(t, x, d) = plant(t, x, controller(t, x), d)``: with ``plant = t + x + u + d`` and
    ``controller = t·x`` at ``t = 2, x = 3, d = 5`` that is ``2 + 3 + 6 + 5 = 16`` (by hand).
    """
    m = sv.closed_loop(lambda t, x, u, d: t + x + u + d, lambda t, x: t * x, name="fast")
    assert m.name == "fast"
    np.testing.assert_array_equal(m.rhs(2.0, np.array([3.0]), np.array([5.0])), [16.0])
    np.testing.assert_array_equal(m.control(2.0, np.array([3.0])), [6.0])
    assert sv.closed_loop(lambda t, x, u, d: u, lambda t, x: x).name == ""


def test_no_disturbance_is_an_empty_array():
    """kills: system.py L59 #2 `np.zeros(0)` → `np.zeros(1)`.

    Documented: ``d`` has shape ``(m,)``, empty when the system has no disturbance.
    """
    d = _system().disturbance_fn()(0.7)
    assert isinstance(d, np.ndarray) and d.shape == (0,)


def test_declared_breakpoints_become_a_sorted_read_only_array():
    """kills: system.py L115 #94 `setflags(write=None)`, #95 `setflags(write=True)`;
    L116 #102/#103 the attribute name "breakpoints" XX-wrapped / upper-cased.

    A frozen system keeps its breakpoint times as a sorted array without repeats that cannot be
    written: ``[2, 1, 2]`` is ``[1, 2]``.
    """
    s = _system(breakpoints=[2.0, 1.0, 2.0])
    assert isinstance(s.breakpoints, np.ndarray)
    np.testing.assert_array_equal(s.breakpoints, [1.0, 2.0])
    assert not s.breakpoints.flags.writeable
    with pytest.raises(ValueError):
        s.breakpoints[0] = 5.0


def test_with_disturbance_is_a_copy_with_only_the_disturbance_changed():
    """kills: system.py L128 #1-#14 (every argument of the copy replaced by None, dropped or
    `dict(None)`; these had no test at all).
    """
    def bp(t0, t1):
        return [0.5]

    def dist(t):
        return np.array([1.0])

    base = _system(modes={"a": MODE, "b": sv.Mode(_rhs, name="B")}, n_state=1, params={"k": 2}, breakpoints=bp)
    new = base.with_disturbance(dist)
    assert new is not base
    assert new.disturbance is dist and base.disturbance is None
    assert dict(new.modes) == {"a": MODE, "b": base.modes["b"]}
    assert new.output is _out and new.n_state == 1
    assert dict(new.params) == {"k": 2} and new.params is not base.params
    assert new.breakpoints is bp
    fixed = _system(breakpoints=[3.0, 1.0]).with_disturbance(None)
    np.testing.assert_array_equal(fixed.breakpoints, [1.0, 3.0])


# ------------------------------------------------------------------------------------ partition.py


def test_partition_default_entry_ratio_is_0_99():
    """kills: partition.py L51 #1 default `entry=0.99` → `entry=1.99`.

    The signature's default ratio 0.99: ``χ_0 = 0.99·Δ_1``.
    """
    p = sv.Partition([2.0], ["a", "b"])
    assert p.entry_ratio == 0.99
    assert p.entry == (0.99 * 2.0,)


def test_partition_entry_ratio_attribute():
    """kills: partition.py L89 #138 `ratio = None` → `ratio = ""`; L106 #211 `entry_ratio` set to None,
    #215/#216 the attribute name XX-wrapped / upper-cased.

    Documented: ``entry_ratio`` is the ratio ``r`` when one was given, ``None`` for absolute levels.
    """
    assert sv.Partition([1.0], ["a", "b"], entry=0.5).entry_ratio == 0.5
    assert sv.Partition([1.0], ["a", "b"], entry=[0.25]).entry_ratio is None


# ---------------------------------------------------------------------------------- supervisors.py


def test_supervisors_without_a_dwell_have_dwell_time_zero():
    """kills: supervisors.py L79 #1 `return 0.0` → `return 1.0` (no test reached it).

    Documented (``Supervisor.dwell_time``): 0 if the supervisor has no dwell.
    """
    assert sv.HysteresisSupervisor(PART).dwell_time(1, 2.0) == 0.0
    assert sv.FixedMode("a").dwell_time(0, 0.5) == 0.0


def test_hysteresis_spec():
    """kills: supervisors.py L114 #4 dwell `None`, #11 `np.zeros(M - 1)`, #12 `np.zeros(M + 2)`.

    The hysteresis supervisor has no dwell: ``dwell`` is ``M + 1 = 3`` zeros; ``levels``, ``entry``
    are ``(0, 1, 3)`` and ``(0.5, 1.5)`` (``χ_q = 0.5·Δ_{q+1}``), ``mode_index`` the positions of
    ``a, b, c`` in the system's order ``c, b, a``.
    """
    spec = sv.HysteresisSupervisor(PART).spec(["c", "b", "a"])
    assert spec.kind == KIND_HYSTERESIS and spec.dwell_fn is None
    np.testing.assert_array_equal(spec.dwell, [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(spec.levels, [0.0, 1.0, 3.0])
    np.testing.assert_array_equal(spec.entry, [0.5, 1.5])
    np.testing.assert_array_equal(spec.mode_index, [2, 1, 0])
    assert spec.mode_names == ("c", "b", "a")


def test_callable_dwell_is_probed_at_the_left_end_and_the_middle_of_each_interval():
    """kills: supervisors.py L145 #17 `(q < M) and False`, #19 `lv[q - 1]`, #22 `2.0 / lv[q]`,
    #23 `3.0 * lv[q]`; L146 #24 `0.5 / (…)`, #25 `1.5 * (…)`.

    Before any integration the dwell function is probed on each interval at its left end and at its
    middle; the unbounded last interval ``[Δ_M, ∞)`` is probed at the middle of ``[Δ_M, 2Δ_M]``.
    With ``Δ = (0, 1, 3)``: ``(0, 0), (0, 0.5), (1, 1), (1, 2), (2, 3), (2, 4.5)`` (by hand).
    """
    calls = []

    def T(q, s):
        calls.append((q, s))
        return 1.0

    sv.DwellTimeSupervisor(PART, T)
    assert calls == [(0, 0.0), (0, 0.5), (1, 1.0), (1, 2.0), (2, 3.0), (2, 4.5)]


def test_callable_dwell_spec_holds_nan_and_the_function():
    """kills: supervisors.py L152 #45 `values = None`, #50 `np.full(M - 1, …)`, #51 `np.full(M + 2, …)`.

    Documented (``SupervisorSpec``): ``dwell`` holds ``nan`` where ``dwell_fn`` is used, one per
    interval (3 here), and ``dwell_fn`` is the callable.
    """
    spec = sv.DwellTimeSupervisor(PART, _dwell_valid_only_below_10).spec(["a", "b", "c"])
    assert spec.kind == KIND_DWELL and spec.dwell_fn is _dwell_valid_only_below_10
    assert spec.dwell.shape == (3,) and np.isnan(spec.dwell).all()


def test_constant_dwell_spec_holds_the_constant_and_no_function():
    """kills: supervisors.py L154 #61 `np.full(M + 2, …)`; L165 #3 `callable(self.dwell) or True`
    (a constant dwell handed on as ``dwell_fn``).
    """
    spec = sv.DwellTimeSupervisor(PART, 0.25).spec(["a", "b", "c"])
    assert spec.dwell_fn is None
    np.testing.assert_array_equal(spec.dwell, [0.25, 0.25, 0.25])
    spec = sv.DwellTimeSupervisor(PART, [0.0, 0.5, 2.0]).spec(["a", "b", "c"])
    assert spec.dwell_fn is None
    np.testing.assert_array_equal(spec.dwell, [0.0, 0.5, 2.0])


def test_callable_dwell_may_be_zero_only_in_interval_0():
    """kills: supervisors.py L170 #4 `allow_zero=(q == 0)` → `allow_zero=None`.

    Remark 3: ``T_0 = 0`` is allowed, ``T_q = 0`` for ``q > 0`` is not.
    """
    sup = sv.DwellTimeSupervisor(PART, lambda q, s: 0.0 if q == 0 else 1.0)
    assert sup.dwell_time(0, 0.5) == 0.0
    assert sup.dwell_time(2, 7.0) == 1.0
    with pytest.raises(ConfigError):
        sv.DwellTimeSupervisor(PART, lambda q, s: 0.0 if q == 0 or s > 5.0 else 1.0).dwell_time(2, 7.0)


def test_fixed_mode_spec():
    """kills: supervisors.py L194 #9 `kind=None`, #10 `levels=None`, #11 `entry=None`, #13 `dwell=None`;
    L196 #23 `np.zeros(2)`; L197 #25 `np.zeros(1)`; L199 #34 `np.zeros(2)`.

    A fixed mode is the partition with no level (``M = 0``): ``levels = (Δ_0) = (0)``, no entry level,
    one dwell of zero, and ``mode_index`` the position of the mode in the system's order.
    """
    spec = sv.FixedMode("b").spec(["a", "b"])
    assert spec.kind == KIND_FIXED and spec.dwell_fn is None
    assert isinstance(spec.levels, np.ndarray) and spec.levels.shape == (1,) and spec.levels[0] == 0.0
    assert isinstance(spec.entry, np.ndarray) and spec.entry.shape == (0,)
    assert isinstance(spec.dwell, np.ndarray) and spec.dwell.shape == (1,) and spec.dwell[0] == 0.0
    np.testing.assert_array_equal(spec.mode_index, [1])
    assert spec.mode_names == ("a", "b")


# --------------------------------------------------------------------------------------- result.py


def test_empty_switch_log():
    """kills: result.py L66 #1-#3, L67 #4-#9, L68 #10-#17 (``SwitchLog.empty``; no test reached it).

    No switch: every array has length 0; the interval arrays are integers.
    """
    log = SwitchLog.empty()
    assert len(log) == 0 and log.records() == []
    for a in (log.t, log.from_interval, log.to_interval, log.s):
        assert isinstance(a, np.ndarray) and a.shape == (0,)
    assert log.from_interval.dtype == np.int64 and log.to_interval.dtype == np.int64
    assert log.t.dtype == np.float64 and log.s.dtype == np.float64


def test_switch_log_records():
    """kills: result.py L72 #1, L73 #2, L74 #3, L75 #4-#6, L76 #7-#9, L77 #10-#12, L78 #13-#15,
    L81 #16-#18, L82 #19-#21, L83 #22 (``SwitchLog.records``; no test reached it).

    Documented: a list of dicts with ``t``, ``from``, ``to``, ``s`` and, when kept, the mode names.
    """
    log = SwitchLog(np.array([0.5, 1.25]), np.array([0, 1]), np.array([1, 0]), np.array([1.0, 0.5]),
                    ("a", "b"), ("b", "a"))
    assert log.records() == [
        {"t": 0.5, "from": 0, "to": 1, "s": 1.0, "from_mode": "a", "to_mode": "b"},
        {"t": 1.25, "from": 1, "to": 0, "s": 0.5, "from_mode": "b", "to_mode": "a"},
    ]
    bare = SwitchLog(np.array([2.0]), np.array([1]), np.array([2]), np.array([3.0]))
    assert bare.records() == [{"t": 2.0, "from": 1, "to": 2, "s": 3.0}]


def _result(**kw):
    args = dict(t=np.array([0.0, 1.0]), x=np.array([[1.0], [0.5]]), y=np.array([[1.0], [0.5]]),
                s=np.array([1.0, 0.5]), interval=np.array([1, 0]), mode=("b", "a"),
                switches=SwitchLog(np.array([0.5]), np.array([1]), np.array([0]), np.array([0.7]), ("b",), ("a",)),
                metrics={"J_e": 0.25, "n_switches": 1.0}, status=Status.COMPLETED, message="done",
                t_span=(0.0, 1.0), n_steps=7, n_rhs=43, initial_interval=1)
    args.update(kw)
    return SimulationResult(**args)


def test_summary_keys_and_values():
    """kills: result.py L159 #3/#4 "message", L160 #5/#6 "metrics", L162 #10/#11 "n_steps",
    L163 #12/#13 "n_rhs" (each key XX-wrapped / upper-cased).

    Documented: status, message, metrics and the counters, JSON-friendly.
    """
    assert _result().summary() == {
        "status": "completed", "message": "done", "metrics": {"J_e": 0.25, "n_switches": 1.0},
        "n_switches": 1, "n_steps": 7, "n_rhs": 43,
    }


def test_plot_draws_on_the_axes_given():
    """kills: result.py L153 #4 `ax=None`, #8 `ax` dropped.

    Documented: draws on ``ax`` when given, and returns the axes.
    """
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    try:
        assert _result().plot(ax=ax) is ax
        assert _result().plot(ax=ax, what="x") is ax
    finally:
        plt.close(fig)
