"""The robustness study (docs/robustness.md): its grids, its cells against direct runs, the band rule
against its closed form and against the sampled supervisor's measured switch rate, and the CLI.

References come from outside the study's code: direct :func:`supervisory.simulate` calls with the
supervisor written out by hand and medians taken here; the normal quantile from a printed table;
the switch rate of a supervisor parked in its band from the geometric waiting time.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest

import supervisory as sv
from supervisory.app import cli
from supervisory.cases import lorenz as L
from supervisory.cases import pendulum as Pd
from supervisory.errors import ConfigError
from supervisory.paper import robustness as RB
from supervisory.paper.robustness_pendulum import pendulum_robustness
from supervisory.scale.sensitivity import perturbed_states

T2 = "table2_disturbance_eq9"
PNG = b"\x89PNG\r\n\x1a\n"
#: z with Φ(z) = 0.999, from a printed table of the normal distribution.
Z_999 = 3.090232306167813


# ----------------------------------------------------------------------------- the grids


def test_oat_design_varies_one_factor_at_a_time():
    s = RB.lorenz_settings("oat")
    per = 1 + (len(RB.LORENZ_NOISE) - 1) + (len(RB.LORENZ_QUANTIZATION) - 1) + 1 + 1
    assert len(s) == len(RB.LORENZ_PERIODS) * per
    for h in RB.LORENZ_PERIODS:
        row = [x for x in s if x.period == h]
        base = row[0]
        assert (base.noise, base.quantization, base.delay_periods, base.hold) == (0.0, 0.0, 0.0, False)
        for x in row[1:]:
            changed = [a != b for a, b in zip(x.factors(), base.factors())]
            assert sum(changed) == 1, x
    full = RB.lorenz_settings("full")
    assert len(full) == len(RB.LORENZ_PERIODS) * len(RB.LORENZ_NOISE) * len(RB.LORENZ_QUANTIZATION) * 2 * 2
    assert len(set(full)) == len(full)


def test_setting_builds_the_sampled_supervisor():
    inner = L.lorenz_supervisors()["supervisory"]
    s = RB.Setting(1e-3, noise=1e-4, quantization=1e-3, delay_periods=1, hold=True)
    sup = s.supervisor(inner, 7)
    assert (sup.period, sup.delay, sup.seed, sup.hold_control) == (1e-3, 1e-3, 7, True)
    assert sup.noise == 1e-4 and sup.quantization == 1e-3
    bare = RB.Setting(1e-2).supervisor(inner, 0)
    assert bare.noise is None and bare.quantization is None and bare.delay == 0.0


@pytest.mark.parametrize("kw, field", [
    (dict(period=0.0), "setting.period"), (dict(period=-1.0), "setting.period"),
    (dict(period=1e-3, noise=-1.0), "setting.noise"), (dict(period=1e-3, noise=float("nan")), "setting.noise"),
    (dict(period=1e-3, delay_periods=2), "setting.delay_periods"),
    (dict(period=1e-3, quantization="x"), "setting.quantization"),
])
def test_bad_setting_names_the_field(kw, field):
    with pytest.raises(ConfigError) as e:
        RB.Setting(**kw)
    assert e.value.field == field


@pytest.mark.parametrize("kw, field", [
    (dict(design="half"), "design"), (dict(periods=()), "periods"), (dict(periods=(0.0,)), "periods"),
    (dict(noise=(-1.0,)), "noise"), (dict(delays=(2.0,)), "delays"), (dict(holds=()), "holds"),
])
def test_bad_grid_names_the_argument(kw, field):
    design = kw.pop("design", "oat")
    with pytest.raises(ConfigError) as e:
        RB.lorenz_settings(design, **kw)
    assert e.value.field == field


def _cell(period, within, factors=(0.0, 0.0, 0.0, False)):
    s = RB.Setting(period, *factors)
    r = 1.05 if within else 1.2
    return RB.RobustCell(s, T2, "ic7", {}, {"J_e": r, "J_a": 1.0, "J_u": 1.0, "n_switches": 3.0}, 1, 0)


def test_largest_period_is_monotone_in_the_grid():
    got = RB.largest_periods([_cell(1e-4, True), _cell(1e-3, True), _cell(1e-2, False)])
    assert got == {(0.0, 0.0, 0.0, False): 1e-3}
    # a failing middle period stops the search even when a larger one passes
    got = RB.largest_periods([_cell(1e-4, True), _cell(1e-3, False), _cell(1e-2, True)])
    assert got[(0.0, 0.0, 0.0, False)] == 1e-4
    assert RB.largest_periods([_cell(1e-4, False)])[(0.0, 0.0, 0.0, False)] is None
    # one failing cell of a period is enough; an incomplete run fails the cell
    c = _cell(1e-3, True)
    bad = RB.RobustCell(c.setting, "table1_no_disturbance", "ic8", {}, c.ratio, 1, 1)
    assert RB.largest_periods([_cell(1e-4, True), c, bad])[(0.0, 0.0, 0.0, False)] == 1e-4
    noisy = (1e-3, 0.0, 0.0, False)
    got = RB.largest_periods([_cell(1e-4, True), _cell(1e-4, False, noisy)])
    assert got == {(0.0, 0.0, 0.0, False): 1e-4, noisy: None}


def test_crossing_interpolates_in_log_sigma():
    noise = (0.0, 1e-4, 1e-3, 1e-2)
    smax, sstar = RB.crossing(noise, (0.0, 0.5, 2.0, 10.0), 1.0)
    assert smax == 1e-4
    assert sstar == pytest.approx(1e-4 * 10 ** (0.5 / 1.5), rel=1e-12)
    assert RB.crossing(noise, (0.0, 0.1, 0.2, 0.3), 1.0) == (1e-2, None)
    assert RB.crossing(noise, (0.0, 5.0, 6.0, 7.0), 1.0) == (0.0, 0.0)


# ----------------------------------------------------------------------------- the band rule


def test_band_rule_closed_form():
    assert RB.band_rule(1.0, 1e-3, 1.0) == pytest.approx(2 * Z_999, rel=1e-12)
    assert RB.band_rule(2e-4, 1e-3, 1.0) == pytest.approx(4e-4 * Z_999, rel=1e-12)
    with pytest.raises(ConfigError) as e:
        RB.band_rule(1.0, 0.5, 4.0)
    assert e.value.field == "max_rate"


def _parked_system(level):
    def rhs(t, x, d):
        return (0.0,)

    def out(x):
        return (x[0],)

    modes = {"lo": sv.Mode(rhs, None, "lo"), "hi": sv.Mode(rhs, None, "hi")}
    return sv.SwitchedSystem(modes, out, 1)


@pytest.mark.parametrize("engine", ["numba", "scipy"])
def test_band_rule_gives_its_rate_when_s_rests_in_the_band(engine):
    # s ≡ s̄, the middle of the band [χ_0, Δ_1): per sample the decision flips with probability
    # p = Φ(−w / 2σ) in either interval, so the switches per second are p / h; the rule's width
    # gives p = N h, i.e. N switches per second
    h, N = 1e-3, 20.0
    T = 40.0 if engine == "numba" else 4.0
    sigma = 1e-3
    w = RB.band_rule(sigma, h, N)
    delta1 = 1.0
    part = sv.Partition((delta1,), ("lo", "hi"), entry=(delta1 - w,))
    sys_ = _parked_system(delta1)
    x0 = [delta1 - w / 2]
    sup = sv.SampledSupervisor(sv.HysteresisSupervisor(part), h, noise=sigma, seed=3)
    r = sv.simulate(sys_, sup, x0, (0.0, T), engine=engine, n_samples=2, keep_log=False)
    rate = r.metrics["n_switches"] / T
    expected = N
    sd = math.sqrt(expected * T) / T  # about Poisson
    assert abs(rate - expected) < 4.5 * sd, (rate, expected)
    # half the width: p = Φ(−z/2), far more switches (closed form again)
    from scipy.stats import norm

    part2 = sv.Partition((delta1,), ("lo", "hi"), entry=(delta1 - w / 2,))
    sup2 = sv.SampledSupervisor(sv.HysteresisSupervisor(part2), h, noise=sigma, seed=3)
    r2 = sv.simulate(sys_, sup2, [delta1 - w / 4], (0.0, T), engine=engine, n_samples=2, keep_log=False)
    p2 = float(norm.sf(w / (4 * sigma)))
    exp2 = p2 / h
    assert abs(r2.metrics["n_switches"] / T - exp2) < 4.5 * math.sqrt(exp2 * T) / T + 0.02 * exp2
    # no noise: it never leaves the interval it starts in
    quiet = sv.SampledSupervisor(sv.HysteresisSupervisor(part), h)
    assert sv.simulate(sys_, quiet, x0, (0.0, 1.0), engine=engine, n_samples=2).metrics["n_switches"] == 0


# ----------------------------------------------------------------------------- the cells against direct runs


def _direct(system, sup, x0, T):
    return sv.simulate(system, sup, x0, (0.0, T), engine="numba", rtol=L.RTOL, atol=L.ATOL, n_samples=2)


def test_run_members_are_the_direct_runs_with_seed_plus_k():
    system = L.lorenz_system(True)
    inner = L.lorenz_supervisors()["supervisory"]
    X = perturbed_states(L.initial_state("ic7"), 3)
    s = RB.Setting(1e-2, noise=1e-3)
    m = RB.run_members(system, inner, s, X, 3.0, seed=5, engine="numba", rtol=L.RTOL, atol=L.ATOL)
    for k in range(3):
        ref = _direct(system, sv.SampledSupervisor(inner, 1e-2, noise=1e-3, seed=5 + k), X[k], 3.0).metrics
        for key in ("J_e", "J_a", "J_u", "n_switches", "noise_flips", "n_samples"):
            assert m[key][k] == ref[key], key
    assert list(m["completed"]) == [1.0, 1.0, 1.0]


def test_lorenz_cells_are_medians_over_direct_runs_and_their_ratio():
    settings = (RB.Setting(1e-2), RB.Setting(1e-2, noise=1e-2), RB.Setting(1e-3, delay_periods=1),
                RB.Setting(1e-2, hold=True))
    calls = []
    rep = RB.lorenz_robustness(settings, tables=(T2,), ics=("ic7",), ensemble=3, seed=2, t_final=3.0,
                               runs_done=lambda d, t: calls.append((d, t)))
    system = L.lorenz_system(True)
    inner = L.lorenz_supervisors()["supervisory"]
    X = perturbed_states(L.initial_state("ic7"), 3)
    cont = [_direct(system, inner, X[k], 3.0).metrics for k in range(3)]
    for fn in ("J_e", "J_a", "J_u", "n_switches"):
        assert rep.continuous[(T2, "ic7")][fn] == np.median([c[fn] for c in cont])
    for s in settings:
        runs = [_direct(system, sv.SampledSupervisor(inner, s.period, delay=s.delay, noise=s.noise or None,
                                                     seed=2 + k, hold_control=s.hold), X[k], 3.0).metrics
                for k in range(3)]
        c = rep.cell(s, T2, "ic7")
        for fn in ("J_e", "J_a", "J_u"):
            med = float(np.median([r[fn] for r in runs]))
            assert c.median[fn] == med
            assert c.ratio[fn] == med / rep.continuous[(T2, "ic7")][fn]
        assert c.median["noise_flips"] == np.median([r["noise_flips"] for r in runs])
    assert calls[-1] == (3 * 5, 3 * 5) and [d for d, _ in calls] == list(range(1, 16))
    held = rep.cell(settings[3], T2, "ic7")
    assert held.median["J_u"] != rep.cell(settings[0], T2, "ic7").median["J_u"]  # the hold does act
    for key, p in rep.largest.items():
        ok = [c.within(rep.tolerance) for c in rep.cells if c.setting.factors() == key]
        assert (p is None) == (not ok[0])
    data = json.loads(json.dumps(rep.to_json(), allow_nan=False))
    assert len(data["cells"]) == 4 and data["settings"]["design"] == "custom"


def test_chatter_excess_is_the_median_paired_difference():
    ch = RB.chatter_study(tables=(T2,), ratios=(0.9,), noise=(0.0, 1e-2), ensemble=3, t_final=3.0, seed=4)
    system = L.lorenz_system(True)
    inner = L.lorenz_supervisors(0.9)["supervisory"]
    X = perturbed_states(L.initial_state("ic7"), 3)
    r0 = [_direct(system, sv.SampledSupervisor(inner, 1e-3, seed=4 + k), X[k], 3.0).metrics["n_switches"] / 3.0
          for k in range(3)]
    r1 = [_direct(system, sv.SampledSupervisor(inner, 1e-3, noise=1e-2, seed=4 + k), X[k], 3.0)
          .metrics["n_switches"] / 3.0 for k in range(3)]
    assert ch.rate[(T2, 0.9)] == (np.median(r0), np.median(r1))
    assert ch.excess[(T2, 0.9)][1] == pytest.approx(np.median(np.subtract(r1, r0)), abs=1e-12)
    assert ch.band[0.9] == pytest.approx(0.1 * L.LEVELS[0], rel=1e-12)
    assert ch.predicted[0.9] == pytest.approx(ch.band[0.9] / (2 * Z_999), rel=1e-12)


def test_precheck_refuses_held_control_without_a_plant_before_any_run():
    def rhs(t, x, d):
        return (-x[0],)

    def ctrl(t, x):
        return (x[0],)

    system = sv.SwitchedSystem({"a": sv.Mode(rhs, ctrl, "a")}, lambda x: (x[0],), 1)
    with pytest.raises(ConfigError) as e:
        RB.precheck(system, sv.FixedMode("a"), [RB.Setting(1e-2), RB.Setting(1e-2, hold=True)], [1.0], 1.0,
                    engine="scipy", rtol=1e-8, atol=1e-10)
    assert e.value.field == "supervisor.hold_control"


@pytest.mark.parametrize("kw, field", [
    (dict(ensemble=0), "ensemble"), (dict(tables=("table3",)), "tables[0]"), (dict(ics=("ic9",)), "ics[0]"),
    (dict(engine="matlab"), "engine"), (dict(tolerance=0.0), "tolerance"), (dict(rtol=-1.0), "rtol"),
    (dict(settings=()), "settings"),
])
def test_bad_study_arguments_name_the_field(kw, field):
    calls = []
    with pytest.raises(ConfigError) as e:
        RB.lorenz_robustness(**{"settings": (RB.Setting(1e-2),), **kw}, runs_done=lambda d, t: calls.append(d))
    assert field in e.value.field
    assert calls == []


def test_pendulum_cells():
    rep = pendulum_robustness(periods=(1e-2,), noise=(0.0, 1e-1), holds=(False,), observers=("fast", "hybrid"),
                              ensemble=3, t_final=5.0, seed=9)
    system = Pd.pendulum_system(True)
    sups = Pd.pendulum_supervisors()
    x0 = list(Pd.X0)

    def run(sup):
        return sv.simulate(system, sup, x0, (0.0, 5.0), engine="numba", rtol=Pd.RTOL, atol=Pd.ATOL, n_samples=2,
                           settle_level=Pd.SETTLE_LEVEL).metrics

    by = {(c.observer, c.setting.noise): c for c in rep.cells}
    fast = run(sv.SampledSupervisor(sups["fast"], 1e-2, noise=1e-1, seed=9))
    assert by[("fast", 0.1)].n == 1 and by[("fast", 0.1)].median["peak_e"] == fast["peak_y"]
    hyb = [run(sv.SampledSupervisor(sups["hybrid"], 1e-2, noise=1e-1, seed=9 + k)) for k in range(3)]
    c = by[("hybrid", 0.1)]
    assert c.n == 3
    assert c.median["settle_time"] == np.median([m["settle_time"] for m in hyb])
    assert c.median["noise_flips"] == np.median([m["noise_flips"] for m in hyb])
    cont = run(sups["hybrid"])
    assert rep.continuous["hybrid"]["peak_e"] == cont["peak_y"]
    assert c.ratio["settle_time"] == c.median["settle_time"] / cont["settle_time"]
    json.dumps(rep.to_json(), allow_nan=False)


# ----------------------------------------------------------------------------- the command


def test_cli_lorenz_json_csv_markdown_and_figures(tmp_path, capsys):
    args = ["robustness", "lorenz", "--periods", "1e-2", "--noise", "0,1e-3", "--ensemble", "1", "--no-chatter",
            "--no-hold", "--out", str(tmp_path)]
    assert cli.main(args + ["--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert len(data["cells"]) == 4 * 4  # sampled, noise 1e-3, quantization, delay; 2 tables × 2 ics
    assert {Path(p).name for p in data["figures"]} == {"robustness_lorenz.png"}
    assert (tmp_path / "robustness_lorenz.png").read_bytes()[:8] == PNG
    assert cli.main(args + ["--format", "csv", "--no-figures"]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert len(rows) == 4 + 16
    ref = {(c["table"], c["ic"], c["noise"], c["quantization"], c["delay"]): c for c in data["cells"]}
    for r in rows[4:]:
        c = ref[(r["table"], r["ic"], float(r["noise"]), float(r["quantization"]), float(r["delay"]))]
        assert float(r["J_e"]) == c["median"]["J_e"]
    assert cli.main(args + ["--format", "markdown", "--no-figures"]) == 0
    md = capsys.readouterr().out
    assert "Table 1 — no disturbance" in md and "Largest sample period" in md


def test_cli_pendulum_table(tmp_path, capsys):
    code = cli.main(["robustness", "pendulum", "--periods", "1e-1", "--noise", "0", "--ensemble", "1", "--no-hold",
                     "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0
    for name in ("slow", "fast", "hybrid", "continuous"):
        assert name in out
    assert (tmp_path / "robustness_pendulum.png").read_bytes()[:8] == PNG


@pytest.mark.parametrize("args, word", [
    (["lorenz", "--periods", "0"], "--periods"), (["lorenz", "--periods", "a,b"], "--periods"),
    (["lorenz", "--noise", "-1"], "--noise"), (["pendulum", "--design", "full"], "--design"),
    (["lorenz", "--design", "half"], "--design"), (["lorenz", "--engine", "matlab"], "--engine"),
    (["mars"], "CASE"), (["lorenz", "--ensemble", "0"], "ensemble"),
])
def test_cli_bad_arguments_are_one_line(args, word, capsys, tmp_path):
    code = cli.main(["robustness", *args, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and word in err and "Traceback" not in err
