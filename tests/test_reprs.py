"""The notebook reprs (issue 18; core/reprs.py, docs/notebook.md): one screen of text, a compact escaped HTML table.

Checked against the objects' own fields: the status and the number of switches (and every
metric) appear, the text fits 25 lines of 100 columns, the HTML is balanced and escapes names.
"""

from __future__ import annotations

from html.parser import HTMLParser

import numpy as np
import pytest

import supervisory as sv
from supervisory.cases import lorenz as L
from supervisory.core.reprs import MAX_COLUMNS, MAX_LINES, Summary, value

NASTY = "<b>up&amp;\"x\"</b>"  # a mode name that is HTML


def _grow(t, x, d):
    return 1.0 * x


def _decay(t, x, d):
    return -2.0 * x


def _relay():
    system = sv.SwitchedSystem({NASTY: sv.Mode(_grow), "down": sv.Mode(_decay)}, output=lambda x: x, n_state=1)
    part = sv.Partition([0.0, 1.0, 2.0], [NASTY, "down", "down"], entry=0.9)
    return system, sv.HysteresisSupervisor(part)


class _Balance(HTMLParser):
    VOID = {"br", "img", "meta", "hr", "input", "link"}

    def __init__(self):
        super().__init__()
        self.stack, self.errors, self.text = [], [], []

    def handle_starttag(self, tag, attrs):
        if tag not in self.VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes {self.stack[-1:] or 'nothing'}")
        else:
            self.stack.pop()

    def handle_data(self, data):
        self.text.append(data)


def _parse(html: str) -> _Balance:
    p = _Balance()
    p.feed(html)
    p.close()
    assert p.errors == [] and p.stack == [], (p.errors, p.stack)
    return p


def _fits(text: str):
    lines = text.splitlines()
    assert 1 <= len(lines) <= MAX_LINES, len(lines)
    assert max(len(s) for s in lines) <= MAX_COLUMNS


@pytest.fixture(scope="module")
def relay_run():
    system, sup = _relay()
    return sv.simulate(system, sup, [0.5], (0.0, 3.0), engine="scipy")


def test_simulation_result_repr_shows_status_switches_and_metrics(relay_run):
    r = relay_run
    text = repr(r)
    _fits(text)
    assert r.status.value in text.splitlines()[0] and f"{r.n_switches} switches" in text.splitlines()[0]
    assert r.n_switches >= 1
    for name, v in r.metrics.items():
        if name != "n_switches":
            assert any(line.split()[:2] == [name, value(v)] for line in text.splitlines()), name
    html = r._repr_html_()
    p = _parse(html)
    shown = "".join(p.text)
    assert r.status.value in shown and str(r.n_switches) in shown
    assert NASTY not in html and "&lt;b&gt;up&amp;amp;" in html  # escaped, not markup
    assert NASTY in shown  # ... and shown as the name it is
    assert "<b>" not in html


def test_switch_log_repr(relay_run):
    log = relay_run.switches
    text = repr(log)
    _fits(text)
    assert f"{len(log)} switch" in text.splitlines()[0]
    assert value(log.t[0]) in text
    _parse(log._repr_html_())


def test_a_long_run_still_fits_one_screen():
    system, sup = _relay()
    r = sv.simulate(system, sup, [0.5], (0.0, 3.0), engine="scipy", n_samples=20001)
    _fits(repr(r))
    log = sv.SwitchLog(np.arange(40.0), np.zeros(40, int), np.ones(40, int), np.ones(40))
    _fits(repr(log))
    assert "40 switches" in repr(log) and "30 more switches" in repr(log)


def test_summary_clips_long_lines_and_many_rows():
    s = Summary("t" * 300, [("k", "v" * 500)] * 40, ("a", "b"), [["x" * 200, "y"]] * 50, ["n" * 400])
    _fits(s.text())
    assert s.text().splitlines()[-1].strip().startswith("…")
    assert "<script>" not in Summary("<script>alert(1)</script>").html()


@pytest.fixture(scope="module")
def lorenz_batch():
    X = np.column_stack([np.tile(L.MASTER0, (12, 1)), np.random.default_rng(0).uniform(-5, 5, (12, 3))])
    return sv.simulate_batch(L.lorenz_system(True), L.lorenz_supervisors(0.99)["supervisory"], X, (0.0, 2.0),
                             rtol=1e-9, atol=1e-12, workers=2)


def test_batch_result_repr(lorenz_batch):
    b = lorenz_batch
    text = repr(b)
    _fits(text)
    assert f"{len(b)} runs" in text.splitlines()[0]
    ok = np.asarray(b.status) == "completed"
    assert f"{int(ok.sum())} completed" in text.splitlines()[0]
    assert f"max {int(np.max(b.n_switches))}" in text
    med = value(np.quantile(np.asarray(b.metrics["J_e"])[ok], 0.5))
    assert any(line.split()[:1] == ["J_e"] and med in line.split() for line in text.splitlines())
    p = _parse(b._repr_html_())
    assert "J_a" in "".join(p.text)


def test_sweep_result_repr_has_one_row_per_supervisor():
    X = np.column_stack([np.tile(L.MASTER0, (10, 1)), np.random.default_rng(1).uniform(-5, 5, (10, 3))])
    sups = {"r=0.95": L.lorenz_supervisors(0.95)["supervisory"], "<r=0.99>": L.lorenz_supervisors(0.99)["supervisory"]}
    res = sv.sweep(L.lorenz_system(False), sups, X, (0.0, 2.0), chunk=4, rtol=1e-9, atol=1e-12)
    text = repr(res)
    _fits(text)
    summ = res.summary()
    for name in sups:
        line = next(s for s in text.splitlines() if s.split()[:1] == [name])
        assert value(summ[name]["J_e"][0.5]) in line
    assert not any(line.endswith("…") for line in text.splitlines())  # nothing clipped
    for name in sups:  # the switches' median is the last column of the text
        line = next(s for s in text.splitlines() if s.split()[:1] == [name])
        assert line.split()[-1] == value(summ[name]["n_switches"][0.5])
    html = res._repr_html_()
    _parse(html)
    assert "&lt;r=0.99&gt;" in html and "<r=0.99>" not in html
    assert f"{res.chunks_run} run" in text


def test_pendulum_reproduction_repr():
    from supervisory.paper.reproduce import reproduce_pendulum

    rep = reproduce_pendulum(t_final=3.0, n_samples=301)
    text = repr(rep)
    _fits(text)
    for row in rep.rows:
        line = next(s for s in text.splitlines() if s.split()[:1] == [row.observer])
        assert line.split()[1] == value(row.peak_e) and str(row.n_switches) in line.split()
    assert ("ok" if rep.criteria["peak_ok"] else "FAIL") in text
    _parse(rep._repr_html_())


def test_lorenz_reproduction_repr():
    from supervisory.paper.reproduce import reproduce_lorenz

    rep = reproduce_lorenz(engine="numba", controllers=("linear", "supervisory"), tables=("table1_no_disturbance",),
                           ensemble=0, n_samples=101)
    text = repr(rep)
    _fits(text)
    nsw = rep.n_switches()["table1_no_disturbance"]
    for ctrl in ("linear", "supervisory"):
        line = next(s for s in text.splitlines() if ctrl in s.split())
        assert line.endswith(", ".join(map(str, nsw[ctrl])))
        assert value(rep.cell("table1_no_disturbance", ctrl, "J_e", "ic7").ours) in line
    ok = all(c.ok for c in rep.cells if not c.chaotic)
    assert ("yes" if ok else "NO") in text
    _parse(rep._repr_html_())


def test_entry_sweep_repr_names_the_best_ratio_and_every_row():
    from supervisory.paper.reproduce import EntrySweep, SweepRow

    def row(r, mean, worst, n):
        vals = {"table1_no_disturbance": {"J_e": [1.0, 2.0]}}
        return SweepRow(r, vals, vals, {"table1_no_disturbance": [n, n + 1]}, worst, mean)

    sw = EntrySweep((row(0.9, 0.08, 0.2, 5), row(0.99, 0.03, 0.09, 40), row(0.5, 0.3, 0.6, 2)), {}, "numba",
                    1e-9, 1e-12)
    text = repr(sw)
    _fits(text)
    assert f"r = {value(sw.best.entry_ratio)}" in text and sw.best.entry_ratio == 0.99
    for r in sw.rows:
        line = next(s for s in text.splitlines() if s.split()[:1] == [value(r.entry_ratio)])
        assert f"{100 * r.mean_deviation:.1f}%" in line and f"{r.n_switches['table1_no_disturbance'][0]}" in line
    _parse(sw._repr_html_())


def test_a_result_assembled_without_init_is_the_constructed_one():
    import dataclasses

    from supervisory.core.result import SimulationResult, Status, SwitchLog, assembled

    kw = dict(t=np.array([1.0, 2.0]), from_interval=np.array([0, 1]), to_interval=np.array([1, 0]),
              s=np.array([0.5, 0.2]), from_mode=("a", "b"), to_mode=("b", "a"), t_sample=None, s_measured=None,
              s_true=None)
    a, b = assembled(SwitchLog, **kw), SwitchLog(**kw)
    assert type(a) is SwitchLog and repr(a) == repr(b)
    for f in dataclasses.fields(SwitchLog):
        assert getattr(a, f.name) is getattr(b, f.name)
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.t = None
    assert dataclasses.replace(a, t_sample=np.zeros(2)).t_sample.shape == (2,)
    with pytest.raises(TypeError, match="s_true"):
        assembled(SwitchLog, **{k: v for k, v in kw.items() if k != "s_true"})
    with pytest.raises(TypeError, match="extra"):
        assembled(SwitchLog, extra=1, **kw)
    rk = dict(t=np.zeros(1), x=np.zeros((1, 2)), y=np.zeros((1, 1)), s=np.zeros(1), interval=np.zeros(1, int),
              mode=("a",), switches=b, metrics={"J_e": 1.0}, status=Status.COMPLETED, message="m", t_span=(0.0, 1.0),
              n_steps=3, n_rhs=4, initial_interval=0, info={}, final_interval=0, sampled=None)
    r = assembled(SimulationResult, **rk)
    assert r.ok and r.n_switches == 2 and repr(r) == repr(SimulationResult(**rk))
