"""The pendulum hybrid observer (Section 5.1, Fig. 2) through :func:`supervisory.paper.reproduce.reproduce_pendulum`.

Requirements: the hybrid observer's peak ``|e|`` is no larger than 1.1× the slow
observer's, it settles below 0.05 no later than 1.3× the fast observer, and its
switch log obeys the dwell-time supervisor's rules.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from supervisory import ConfigError, check_switch_log
from supervisory.cases import pendulum as Pd
from supervisory.paper.reproduce import reproduce_pendulum


@pytest.fixture(scope="module")
def paper():
    """The paper's scenario: with the disturbance d = 0.05 sin(0.3 t)."""
    return reproduce_pendulum(n_samples=8001)


@pytest.fixture(scope="module")
def undisturbed():
    return reproduce_pendulum(disturbed=False, n_samples=8001)


@pytest.fixture(params=["paper", "undisturbed"])
def rep(request, paper, undisturbed):
    return {"paper": paper, "undisturbed": undisturbed}[request.param]


def test_initial_error_is_large(paper):
    assert paper.x0 == tuple(Pd.X0)
    assert paper.e0_norm > 5.0
    assert paper.e0_norm == pytest.approx(math.hypot(Pd.X0[0] - Pd.X0[2], Pd.X0[1] - Pd.X0[3]))


def test_all_runs_completed(rep):
    assert set(rep.runs) == {"slow", "median", "fast", "hybrid"}
    for name, res in rep.runs.items():
        assert res.ok, (name, res.status)


def test_hybrid_peak_no_larger_than_slow(rep):
    hyb, slow = rep.row("hybrid"), rep.row("slow")
    assert hyb.peak_e <= 1.1 * slow.peak_e
    assert rep.criteria["peak_ok"]
    assert rep.criteria["peak_ratio"] == pytest.approx(hyb.peak_e / slow.peak_e)


def test_hybrid_settles_nearly_as_fast_as_fast(rep):
    hyb, fast = rep.row("hybrid"), rep.row("fast")
    assert math.isfinite(fast.settle_time) and math.isfinite(hyb.settle_time)
    assert hyb.settle_time <= 1.3 * fast.settle_time
    assert rep.criteria["settle_ok"]


def test_settle_time_is_when_error_stays_below_level(rep):
    for name, res in rep.runs.items():
        st = rep.row(name).settle_time
        if not math.isfinite(st):
            assert res.s[-1] >= Pd.SETTLE_LEVEL * 0.5 or np.any(res.s[res.t > 0.5 * rep.t_final] >= Pd.SETTLE_LEVEL)
            continue
        after = res.t > st + 1e-9
        assert np.all(res.s[after] < Pd.SETTLE_LEVEL), name
        before = (res.t < st - 1e-3) & (res.t > st - 0.1)
        assert np.any(res.s[before] >= Pd.SETTLE_LEVEL * 0.9) or st < 0.1, name


def test_peaks_match_samples(rep):
    for name, res in rep.runs.items():
        row = rep.row(name)
        assert row.peak_e >= np.max(res.s) - 1e-12
        assert row.peak_e2 == pytest.approx(np.max(np.abs(res.y[:, 1])))


def test_fast_observer_peaks_in_velocity_error(paper):
    # the peaking phenomenon the hybrid observer is designed to avoid
    assert paper.row("fast").peak_e2 > 1.1 * paper.row("hybrid").peak_e2


def test_hybrid_switch_log_obeys_dwell_time_rules(rep):
    sup = Pd.pendulum_supervisors(rep.entry_ratio, rep.dwell)
    res = rep.runs["hybrid"]
    assert res.n_switches >= 2
    check = check_switch_log(res, sup["hybrid"])
    assert check.ok, check.violations
    assert res.metrics["min_gap"] >= rep.dwell - 1e-12
    for name in ("slow", "median", "fast"):
        assert check_switch_log(rep.runs[name], sup[name]).ok


def test_hybrid_uses_the_papers_modes(paper):
    res = paper.runs["hybrid"]
    for q, mode in zip(res.interval, res.mode):
        assert mode == Pd.INTERVAL_MODES[q]


def test_disturbance_leaves_slow_observer_above_settle_level(paper, undisturbed):
    # with d = 0.05 sin(0.3 t) the slow observer's steady error exceeds 0.05; without it, it settles
    assert not math.isfinite(paper.row("slow").settle_time)
    assert math.isfinite(undisturbed.row("slow").settle_time)


def test_json_form(paper):
    js = paper.to_json()
    assert set(js["observers"]) == {"slow", "median", "fast", "hybrid"}
    assert js["observers"]["slow"]["settle_time"] is None  # never: inf is not JSON
    assert js["entry_ratio"] == Pd.DEFAULT_ENTRY_RATIO and js["dwell"] == Pd.T_MIN


def test_figures_written(paper, tmp_path):
    from supervisory.paper.figures import write_pendulum_figures

    paths = write_pendulum_figures(paper, tmp_path)
    assert {p.name for p in paths} == {"fig2_pendulum.png", "hybrid_switching.png"}
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000


@pytest.mark.parametrize("kwargs, field", [
    (dict(entry_ratio=1.5), "partition.entry"),
    (dict(dwell=-1.0), "dwell"),
    (dict(rtol=0.0), "rtol"),
    (dict(engine="gpu"), "engine"),
    (dict(x0=(0.0, 0.0, float("nan"), 0.0)), "x0"),
])
def test_bad_input_raises_config_error(kwargs, field):
    with pytest.raises(ConfigError) as err:
        reproduce_pendulum(**kwargs)
    assert field in str(err.value)


def test_result_plot(paper, tmp_path):
    res = paper.runs["hybrid"]
    ax = res.plot(levels=Pd.LEVELS)
    assert ax.get_yscale() == "log"
    assert len(ax.lines) >= 1 + len(Pd.LEVELS) + 1  # |y|, the levels, the switch marks
    marks = [ln for ln in ax.lines if ln.get_label().startswith("switches")]
    assert len(marks) == 1 and len(marks[0].get_xdata()) == res.n_switches
    ax.figure.savefig(tmp_path / "s.png")
    ax = res.plot(what="x")
    assert len([ln for ln in ax.lines if ln.get_label().startswith("x")]) == res.x.shape[1]
    with pytest.raises(ConfigError):
        res.plot(what="u")
