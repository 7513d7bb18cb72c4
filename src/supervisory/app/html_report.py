"""``supervisory report``: one self-contained HTML file of a case study or a scenario (docs/report.md).

:func:`build_report` runs the target and collects what a reader needs into a JSON-like context:
what was run (system, partition, supervisor, engine, tolerances, version, date, the scenario
text), the metric tables (the paper's side by side for the case studies, from
:mod:`supervisory.paper.reproduce`), the switching of a run (``|y(t)|`` over the shaded bands
above the switching signal, :func:`supervisory.io.plotting.plot_switching`), the analysis
verdicts (:func:`supervisory.paper.report.analyze_case`: Assumption 2 per interval, the
theorem bounds and their margins, the certificates) and, for sweeps, the histograms.
:func:`render_html` fills the Jinja2 template ``templates/report.html.j2`` (package data) with
it; the figures are PNG ``data:`` URIs, so the file needs no network and no other file.
"""

from __future__ import annotations

import base64
import datetime as _dt
import io
from pathlib import Path
from typing import Any, Callable

__all__ = ["build_report", "render_html", "write_report", "TARGETS"]

TARGETS = ("lorenz", "pendulum")
_Say = Callable[[str], None]


# ----------------------------------------------------------------------------- blocks


def _png(fig, dpi: int = 96) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def figure(fig, caption: str, alt: str | None = None) -> dict:
    """A figure block: the matplotlib figure as an embedded PNG."""
    return {"kind": "figure", "src": _png(fig), "caption": caption, "alt": alt or caption}


def table(caption: str, columns, rows, notes=(), css: str = "") -> dict:
    """A table block; cells are shown as text (numbers with 4 significant digits)."""
    from ..io.formats import value_text

    return {"kind": "table", "caption": caption, "columns": [str(c) for c in columns],
            "rows": [[c if isinstance(c, str) else value_text(c) for c in r] for r in rows],
            "notes": [str(n) for n in notes], "css": css}


def fields(rows) -> dict:
    """A definition list of ``(label, value)``."""
    return {"kind": "fields", "rows": [(str(k), str(v)) for k, v in rows]}


def section(sid: str, title: str, blocks: list, intro: str = "") -> dict:
    """A section of the report (its ``id`` is the TOC anchor)."""
    return {"id": sid, "title": title, "intro": intro, "blocks": blocks}


# ----------------------------------------------------------------------------- what was run


def _partition_fields(sup) -> list[tuple[str, str]]:
    from ..core.reprs import value

    part = getattr(sup, "partition", None)
    kind = {"HysteresisSupervisor": "hysteresis (eq. 7)", "DwellTimeSupervisor": "dwell time (eq. 3)",
            "FixedMode": "a fixed mode (no switching)"}.get(type(sup).__name__, type(sup).__name__)
    out = [("supervisor", kind)]
    if part is None:
        return out + [("mode", str(getattr(sup, "mode", "?")))]
    out += [("levels Δ_1…Δ_M", ", ".join(value(v) for v in part.levels[1:])),
            ("entry levels χ_0…χ_(M-1)", ", ".join(value(v) for v in part.entry)
             + (f"  (entry ratio {value(part.entry_ratio)})" if part.entry_ratio is not None else "")),
            ("modes θ_0…θ_M", ", ".join(part.modes))]
    dwell = getattr(sup, "dwell", None)
    if dwell is not None:
        out.append(("dwell", str(dwell) if callable(dwell) else ", ".join(value(v) for v in
                                                                          ([dwell] if isinstance(dwell, (int, float))
                                                                           else dwell))))
    return out


def _run_section(target: str, system_text: str, sup, settings: list, scenario_text: str | None,
                 command: str) -> dict:
    from .. import __version__

    rows = [("target", target), ("system", system_text), *_partition_fields(sup), *settings,
            ("library", f"supervisory {__version__}"),
            ("date", _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")),
            ("command", command)]
    blocks = [fields(rows)]
    if scenario_text is not None:
        blocks.append({"kind": "pre", "caption": "the scenario file", "text": scenario_text})
    return section("run", "What was run", blocks)


def _switching_section(runs: list[tuple[str, Any]], partition, sid="switching") -> dict:
    from ..io.plotting import plot_switching

    blocks = []
    for label, res in runs:
        fig = plot_switching(res, partition, title=label)
        blocks.append(figure(fig, f"{label}: |y(t)| over the bands of the partition (entry bands coloured, "
                                  f"hysteresis set grey) and the switching signal; {res.n_switches} switches, "
                                  f"status {res.status.value}"))
    return section(sid, "Switching: timeline and |y(t)|", blocks)


def _analysis_section(case: str, quick: bool, say: _Say, of_scenario: bool = False) -> dict:
    from ..core.reprs import value
    from ..paper.report import analyze_case

    rep = analyze_case(case, quick=quick, progress=say)
    a2 = rep.get("assumption2", {})
    verdict = []
    if case == "lorenz":
        verdict = [("Assumption 2, the paper's partition", "holds" if a2.get("paper") else "fails"),
                   ("Assumption 2, the nearest partition", "holds" if a2.get("nearest") else "fails")]
        for k, c in rep.get("certificate", {}).items():
            verdict.append((f"Theorem 2 bound (29), disturbance {k}", f"{c['violations']} violations, "
                                                                       f"min margin {value(c['min_margin'])}"))
    if case == "pendulum":
        for key, label in (("paper_partition", "the paper's partition"), ("certified_partition",
                                                                         "the certified partition")):
            a = rep.get(key, {}).get("assumption2", {})
            verdict.append((f"Assumption 2, {label}", ("holds" if a.get("holds") else "fails")
                            + (f" ({'; '.join(a['reasons'][:2])})" if a.get("reasons") else "")))
        run = rep.get("certificate", {}).get("case_run", {})
        if run:
            verdict.append(("certificate of the case run", f"{run.get('n_violations')} violations, min margin "
                                                           f"{value(run.get('min_margin'))}"))
        for k, c in rep.get("certificate", {}).get("sampled", {}).items():
            if "n_violations" in c:
                verdict.append((f"Theorem 1 sampled: {k.replace('|', ', d = ')}",
                                f"{c['n_violations']} violations in {c['n_runs']} runs, "
                                f"min margin {value(c['min_margin'])}"))
    blocks = [fields(verdict)] if verdict else []
    blocks += [table(t["title"], t["columns"], t["rows"], t.get("notes", ())) for t in rep["tables"]]
    return section("analysis", "Analysis: Assumption 2, theorem bounds, certificates", blocks,
                   f"supervisory analyze {case}{' (quick: fewer and shorter runs)' if quick else ''}; "
                   f"{rep.get('elapsed', 0):.1f} s."
                   + (" The analysis of the case study with the paper's partition (docs/analysis.md), whatever "
                      "the scenario's supervisor." if of_scenario else ""))


# ----------------------------------------------------------------------------- the targets


def _lorenz(quick: bool, engine: str | None, analysis: bool, say: _Say) -> dict:
    from ..cases import lorenz as L
    from ..paper import reproduce as R
    from ..paper.figures import lorenz_controller_figure
    from ..paper.reference import ICS
    from .render import lorenz_notes

    rep = R.reproduce_lorenz(engine=engine or R.DEFAULT_ENGINE, ensemble=0 if quick else R.ENSEMBLE_SIZE,
                             n_samples=2001 if quick else 6001, progress=say)
    fn = ("J_e", "J_a", "J_u")
    blocks = []
    for tb in sorted({c.table for c in rep.cells}):
        rows = []
        for ctrl in L.CONTROLLER_LABELS:
            if not any(c.controller == ctrl and c.table == tb for c in rep.cells):
                continue
            row = [L.CONTROLLER_LABELS[ctrl]]
            for f in fn:
                for ic in ICS:
                    c = rep.cell(tb, ctrl, f, ic)
                    dev = (f"×{c.ours / c.paper:.2f}" if c.chaotic and c.paper else
                           "paper 0" if c.deviation is None else f"{100 * c.deviation:+.1f}%")
                    row.append(f"{c.paper:.4g} / {c.ours:.4g}{' †' if c.sensitive else ''} ({dev})")
            rows.append(row)
        title = {"table1_no_disturbance": "Table 1 — no disturbance",
                 "table2_disturbance_eq9": "Table 2 — disturbance (9)"}.get(tb, tb)
        blocks.append(table(title, ["controller"] + [f"{f} i.c. ({ic[2:]})" for f in fn for ic in ICS], rows,
                            css="wide"))
    blocks.append({"kind": "list", "items": lorenz_notes(rep)})
    say("figures")
    part = L.lorenz_partition(rep.entry_ratio)
    runs = [(f"{tb.split('_')[0].replace('table', 'Table ')}, supervisory, i.c. ({ic[2:]})",
             rep.runs[(tb, "supervisory", ic)].result) for tb in sorted({k[0] for k in rep.runs}) for ic in ICS[:1]]
    figs = [figure(lorenz_controller_figure(rep, c), f"Fig. {3 if c == 'cancellation' else 4} of the paper "
                                                     f"recomputed: {L.CONTROLLER_LABELS[c]}")
            for c in ("cancellation", "supervisory")]
    sup = L.lorenz_supervisors(rep.entry_ratio)["supervisory"]
    sections = [
        _run_section("lorenz", "Lorenz master–slave synchronization (Section 5.2), state (x_m, x_s) in R^6, "
                               "y = x_m − x_s; modes: " + ", ".join(L.lorenz_system(False).modes), sup,
                     [("engine, method", f"{rep.engine}, {rep.method}"), ("tolerances", f"rtol={rep.rtol:g}, "
                                                                                       f"atol={rep.atol:g}"),
                      ("horizon", f"T = {rep.t_final:g}"),
                      ("ensembles", "none (quick)" if quick else f"{R.ENSEMBLE_SIZE} runs per supervisory cell")],
                     None, f"supervisory report lorenz{' --quick' if quick else ''}"),
        section("tables", "Tables 1–2: the paper and ours", blocks,
                "Each cell: paper / ours (deviation); † sensitive cells; no-control rows are chaotic "
                "(ours/paper)."),
        _switching_section(runs, part),
        section("figures", "The paper's figures recomputed", figs),
    ]
    if analysis:
        sections.append(_analysis_section("lorenz", quick, say))
    return {"title": "Lorenz synchronization (Section 5.2): Tables 1–2", "sections": sections}


def _pendulum(quick: bool, engine: str | None, analysis: bool, say: _Say, scenario=None) -> dict:
    from ..cases import pendulum as Pd
    from ..paper import reproduce as R
    from ..paper.figures import pendulum_figure
    from .render import _PEND_COLS, _pendulum_rows, pendulum_notes

    rep = R.reproduce_pendulum(engine=engine or R.DEFAULT_ENGINE, n_samples=4001 if quick else 20001, progress=say)
    sup = Pd.pendulum_supervisors(rep.entry_ratio, rep.dwell)["hybrid"]
    sections = [
        _run_section("pendulum", "Pendulum with a hybrid observer (Section 5.1), state (x1, x2, z1, z2), "
                                 "y = e = x − z; modes: " + ", ".join(Pd.pendulum_system(True).modes), sup,
                     [("engine", rep.engine), ("tolerances", f"rtol={rep.rtol:g}, atol={rep.atol:g}"),
                      ("horizon", f"T = {rep.t_final:g} s"), ("initial state", ", ".join(f"{v:g}" for v in rep.x0)),
                      ("disturbance", "d = 0.05 sin(0.3 t)" if rep.disturbed else "none")],
                     None, f"supervisory report pendulum{' --quick' if quick else ''}"),
        section("tables", "The four observers", [table("Pendulum observers (Section 5.1)", _PEND_COLS,
                                                       _pendulum_rows(rep)),
                                                 {"kind": "list", "items": pendulum_notes(rep)}]),
        _switching_section([("hybrid observer", rep.runs["hybrid"])], Pd.pendulum_partition(rep.entry_ratio)),
        section("figures", "The paper's figure recomputed", [figure(pendulum_figure(rep), "Fig. 2 of the paper "
                                                                                      "recomputed")]),
    ]
    if analysis:
        sections.append(_analysis_section("pendulum", quick, say))
    return {"title": "Pendulum hybrid observer (Section 5.1)", "sections": sections}


def _scenario(path: Path, quick: bool, analysis: bool, say: _Say, trust: bool) -> dict:
    from ..core.reprs import value
    from ..io.plotting import new_figure, plot_sweep
    from ..io.scenario import build_scenario, run_scenario
    from ..io.scenario_schema import load_scenario

    text = path.read_text(encoding="utf-8")
    scn = load_scenario(path)
    built = build_scenario(scn, trust=trust)
    sys_ = scn.system
    system_text = (f"case study {sys_.case!r}" if sys_.case else f"factory {sys_.factory}" if sys_.factory
                   else "declared in the file") + (f", disturbed={sys_.disturbed}" if sys_.disturbed is not None
                                                   else "")
    system_text += f"; state in R^{built.system.n_state}" if hasattr(built.system, "n_state") else ""
    first = next(iter(built.supervisors.values()))
    opts = ", ".join(f"{k}={v}" for k, v in built.options.items())
    settings = [("engine, method", f"{scn.run.engine}, {scn.run.method}"), ("options", opts or "defaults"),
                ("horizon", f"[{built.t_span[0]:g}, {built.t_span[1]:g}]")]
    name = scn.name or path.name
    cmd = f"supervisory report {path}{' --quick' if quick else ''}"
    if scn.sweep is not None:
        sw = scn.sweep
        settings += [("sweep", f"{sw.runs} runs, seed {sw.seed}, chunk {sw.chunk}, box low={sw.low}, high={sw.high}"),
                     ("supervisors", ", ".join(built.supervisors))]
        say(f"sweep: {sw.runs} runs x {len(built.supervisors)} supervisors")
        res = run_scenario(built, progress=lambda d, t: say(f"sweep: chunk {d}/{t}"))
        summ = res.summary()
        rows = [[n, r["runs"], ", ".join(f"{k}: {v}" for k, v in r["status"].items()),
                 *(f"{value(r[m][0.5])} [{value(r[m][0.1])}, {value(r[m][0.9])}]"
                   for m in ("J_e", "J_a", "J_u", "n_switches"))] for n, r in summ.items()]
        figs = []
        for metric, log in (("J_e", True), ("J_u", True), ("n_switches", False)):
            ax = new_figure((7.5, 3.6)).add_subplot(1, 1, 1)
            plot_sweep(res, metric, ax=ax, log=log)
            figs.append(figure(ax.figure, f"histogram of {metric} over the completed runs, per supervisor"))
        sections = [_run_section(str(path), system_text, first, settings, text, cmd),
                    section("tables", "Per supervisor: median [10 %, 90 %] over the completed runs",
                            [table("sweep summary", ["supervisor", "runs", "status", "J_e", "J_a", "J_u",
                                                     "switches"], rows)]),
                    section("histograms", "Sweep histograms", figs)]
    else:
        say("simulating")
        r = run_scenario(built)
        (sup_name,) = built.supervisors
        met = [[k, v] for k, v in r.metrics.items()]
        sections = [_run_section(str(path), system_text, first, settings, text, cmd),
                    section("tables", "Status and metrics", [
                        fields([("status", r.status.value), ("message", r.message), ("switches", r.n_switches),
                                ("steps", f"{r.n_steps} accepted, {r.n_rhs} rhs evaluations")]),
                        table("metrics", ["metric", "value"], met)]),
                    _switching_section([(f"{name} ({sup_name})", r)], getattr(first, "partition", None))]
    if analysis and sys_.case in TARGETS:
        sections.append(_analysis_section(sys_.case, quick, say, of_scenario=True))
    return {"title": name, "sections": sections}


# ----------------------------------------------------------------------------- public


def build_report(target: str | Path, *, quick: bool = False, engine: str | None = None, analysis: bool = True,
                 trust: bool = False, progress: _Say | None = None) -> dict:
    """Run ``target`` and collect the report's context (sections of blocks; see :func:`render_html`).

    Parameters
    ----------
    target
        ``"lorenz"``, ``"pendulum"`` or the path of a TOML scenario (docs/scenarios.md).
    quick
        Fewer, shorter runs: no ensembles, fewer samples, the quick analysis.
    engine
        Engine of the case studies (default the reproduction's); a scenario names its own.
    analysis
        Add the analysis section (case studies, and scenarios of a case study).
    trust
        Allow a scenario's factory system (as ``supervisory run --trust``).
    progress
        Called with a short description at each stage.
    """
    say = progress or (lambda _m: None)
    if str(target) in TARGETS:
        ctx = (_lorenz if str(target) == "lorenz" else _pendulum)(quick, engine, analysis, say)
    else:
        ctx = _scenario(Path(target), quick, analysis, say, trust)
    from .. import __version__

    ctx.update(version=__version__, generated=_dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
               quick=quick)
    return ctx


def render_html(context: dict) -> str:
    """The report as one HTML document (the Jinja2 template ``templates/report.html.j2``, autoescaped)."""
    from importlib.resources import files

    import jinja2

    src = files("supervisory.app").joinpath("templates", "report.html.j2").read_text(encoding="utf-8")
    env = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined, trim_blocks=True,
                             lstrip_blocks=True)
    return env.from_string(src).render(**context)


def write_report(target: str | Path, out: str | Path, **kwargs: Any) -> Path:
    """Build the report of ``target`` and write it to ``out`` (an ``.html`` file); returns the path."""
    say = kwargs.get("progress") or (lambda _m: None)
    ctx = build_report(target, **kwargs)
    say("writing the HTML")
    out = Path(out)
    out.write_text(render_html(ctx), encoding="utf-8")
    return out
