"""What the ``supervisory`` command prints: its tables as rich text, Markdown, CSV or JSON.

* the reproductions (:mod:`supervisory.paper.reproduce`): Tables 1–2 of the Lorenz case
  (:func:`lorenz_rich`, :func:`lorenz_markdown`, :func:`lorenz_csv` and their notes), the
  entry-ratio sweep of its supervisory rows, the pendulum observers;
  :func:`reproduction` prints any of them in a chosen format;
* the summary of a Monte-Carlo sweep (:func:`sweep_summary`) and the metrics of one
  scenario run (:func:`run_metrics`).

Numbers, CSV and Markdown follow :mod:`supervisory.io.formats`; rich is imported when a
table is drawn.
"""

from __future__ import annotations

import json
import sys
from typing import Any, Sequence

from ..cases import lorenz as _L
from ..io.formats import csv_text, json_safe, markdown_row, markdown_table, num

__all__ = [
    "console",
    "write_json",
    "reproduction",
    "lorenz_notes",
    "lorenz_rich",
    "lorenz_markdown",
    "lorenz_csv",
    "entry_sweep_rich",
    "entry_sweep_markdown",
    "entry_sweep_csv",
    "pendulum_notes",
    "pendulum_rich",
    "pendulum_markdown",
    "pendulum_csv",
    "sweep_summary",
    "run_metrics",
]

_FUNCTIONALS = ("J_e", "J_a", "J_u")
_ICS = ("ic7", "ic8")
_TABLE_TITLE = {"table1_no_disturbance": "Table 1 — no disturbance",
                "table2_disturbance_eq9": "Table 2 — disturbance (9)"}


def console(stderr: bool = False):
    """A rich console on stdout (or stderr); piped output is not squeezed into 80 columns."""
    from rich.console import Console

    con = Console(stderr=stderr, highlight=False, soft_wrap=False)
    if not con.is_terminal:  # piped output: do not squeeze the tables into 80 columns
        con = Console(stderr=stderr, highlight=False, soft_wrap=False, width=max(con.width, 132))
    return con


def write_json(obj: Any) -> None:
    """``obj`` as strict JSON (non-finite numbers as ``null``) on stdout."""
    sys.stdout.write(json.dumps(json_safe(obj), indent=2, allow_nan=False) + "\n")


def _dev(d: float | None) -> str:
    return "—" if d is None else f"{100 * d:+.1f}%"


def _ratio_text(ours: float, paper: float) -> str:
    if paper == 0.0:
        return "paper 0"
    return f"×{ours / paper:.2f}"


def _style(d: float | None) -> str:
    if d is None:
        return "dim"
    a = abs(d)
    return "green" if a <= 0.03 else "yellow" if a <= 0.10 else "red"


def _short(table: str) -> str:
    return _TABLE_TITLE[table].split(" —")[0]


# ----------------------------------------------------------------------------- Lorenz: Tables 1–2


def lorenz_notes(rep) -> list[str]:
    """The notes under Tables 1–2: entry ratio, chaotic and sensitive cells, convergence, the largest deviations."""
    default = "the default" if rep.entry_ratio == _L.DEFAULT_ENTRY_RATIO else f"default {_L.DEFAULT_ENTRY_RATIO:g}"
    nsw = rep.n_switches()
    most = max((n for tb in nsw.values() for n in tb.get("supervisory", [0])), default=0)
    notes = [
        f"Entry ratio r = {rep.entry_ratio:g} ({default}; χ_q = r·Δ_(q+1)). The paper does not give the entry "
        "levels χ; the default was chosen as consistent with the paper's numbers — "
        "`supervisory reproduce lorenz --entry-sweep` shows how the supervisory rows change with r "
        "(docs/lorenz.md).",
        "No-control rows are chaotic: only their magnitude can be compared (shown as ours/paper).",
    ]
    sens = (f"† sensitive cells: the supervisory rows — its switches sit on thresholds and it chatters near "
            f"Δ_1 = {_L.LEVELS[0]:g} (up to {most} switches per run here). ")
    ens = [c for c in rep.cells if c.nominal is not None]
    if ens:
        e = next(iter(rep.ensembles.values()))
        worst = max(ens, key=lambda c: c.spread)
        notes.append(
            sens + f"They are ill-conditioned: moving the initial state by a few ulps moves them (up to "
            f"{100 * worst.spread:.1f}% for {_short(worst.table)} {worst.functional} "
            f"i.c. ({worst.ic[2:]})), so no tolerance converges a single run. Each shows the median over "
            f"{e.n} runs from x0 and x0 + {e.eps:g}·max|x0|·ξ ({e.engine} batch), which does converge "
            "(--convergence); the nominal run and the 10–90 % band are in --format json/csv (docs/lorenz.md).")
    else:
        notes.append(sens + "They move with the tolerances by more than the fixed-controller cells "
                            "(measure it with --convergence).")
    if rep.convergence is not None:
        c = rep.convergence
        notes.append(
            f"Convergence rerun at rtol={c['rtol']:.3g}, atol={c['atol']:.3g}: largest relative change "
            f"{c['max_change']['fixed']:.2e} (cancellation/linear), {c['max_change']['switching']:.2e} (supervisory"
            + (f", ensemble medians, ensembles at rtol={c['ensemble_rtol']:.3g}" if 'ensemble_rtol' in c else "")
            + ")."
        )
    worst = rep.worst(3)
    notes.append("Largest deviations: " + "; ".join(
        f"{_short(c.table)} {c.controller} {c.functional} i.c. ({c.ic[2:]}) "
        f"{_dev(c.deviation)}" for c in worst))
    ok = all(c.ok for c in rep.cells if not c.chaotic)
    notes.append(f"All cancellation/linear/supervisory cells within 10% of the paper: {'yes' if ok else 'NO'}.")
    notes.append(f"Engine {rep.engine}, {rep.method}, rtol={rep.rtol:g}, atol={rep.atol:g}, T={rep.t_final:g}.")
    return notes


def lorenz_rich(rep, console) -> None:
    """Tables 1–2 as rich tables (each cell: paper / ours / deviation), then the notes."""
    from rich.table import Table
    from rich.text import Text

    tables = sorted({c.table for c in rep.cells})
    ctrls = [c for c in _L.CONTROLLER_LABELS if any(x.controller == c for x in rep.cells)]
    for tb in tables:
        t = Table(title=_TABLE_TITLE.get(tb, tb), caption="each cell: paper / ours / deviation", show_lines=True)
        t.add_column("controller", no_wrap=True)
        for fn in _FUNCTIONALS:
            for ic in _ICS:
                t.add_column(f"{fn} i.c.({ic[2:]})", justify="right", no_wrap=True)
        for ctrl in ctrls:
            label = Text(_L.CONTROLLER_LABELS.get(ctrl, ctrl))
            if ctrl == "no_control":
                label.append("\nchaotic:\nmagnitude only", style="italic dim")
            cells = []
            for fn in _FUNCTIONALS:
                for ic in _ICS:
                    c = rep.cell(tb, ctrl, fn, ic)
                    txt = Text(f"{num(c.paper)}\n")
                    txt.append(num(c.ours) + (" †" if c.sensitive else ""), style="bold")
                    txt.append("\n")
                    if c.chaotic:
                        txt.append(_ratio_text(c.ours, c.paper), style="dim italic")
                    elif c.deviation is None:
                        txt.append("paper 0" + (" ✓" if c.ok else " ✗"), style="dim" if c.ok else "red")
                    else:
                        txt.append(_dev(c.deviation), style=_style(c.deviation))
                    cells.append(txt)
            t.add_row(label, *cells)
        console.print(t)
    for n in lorenz_notes(rep):
        console.print("• " + n, markup=False)


def lorenz_markdown(rep) -> str:
    """Tables 1–2 as Markdown (each cell: paper / ours (deviation)), then the notes."""
    lines = []
    for tb in sorted({c.table for c in rep.cells}):
        lines.append(f"### {_TABLE_TITLE.get(tb, tb)}\n")
        lines.append("Each cell: paper / ours (deviation); † sensitive; no-control rows chaotic (ours/paper).\n")
        rows = []
        for ctrl in _L.CONTROLLER_LABELS:
            if not any(c.controller == ctrl and c.table == tb for c in rep.cells):
                continue
            row = [_L.CONTROLLER_LABELS[ctrl] + (" (chaotic)" if ctrl == "no_control" else "")]
            for fn in _FUNCTIONALS:
                for ic in _ICS:
                    c = rep.cell(tb, ctrl, fn, ic)
                    d = _ratio_text(c.ours, c.paper) if c.chaotic else ("paper 0" if c.deviation is None else _dev(c.deviation))
                    row.append(f"{num(c.paper)} / {num(c.ours)}{' †' if c.sensitive else ''} ({d})")
            rows.append(row)
        lines += markdown_table(["controller"] + [f"{fn} ({ic[2:]})" for fn in _FUNCTIONALS for ic in _ICS], rows)
        lines.append("")
    lines += ["- " + n for n in lorenz_notes(rep)]
    return "\n".join(lines) + "\n"


def lorenz_csv(rep) -> str:
    """One CSV row per cell of Tables 1–2 (paper, ours, deviation, flags, ensemble band)."""
    rows = [[c.table, c.controller, c.functional, c.ic, c.paper, c.ours, c.deviation, c.chaotic, c.sensitive,
             c.change, c.nominal, *(c.band or (None, None)), c.spread] for c in rep.cells]
    return csv_text(["table", "controller", "functional", "ic", "paper", "ours", "deviation", "chaotic",
                     "sensitive", "change", "nominal", "q10", "q90", "spread"], rows)


# ----------------------------------------------------------------------------- Lorenz: the entry-ratio sweep


def entry_sweep_rich(sweep, console) -> None:
    """The supervisory rows against the entry ratio, one rich table per paper table, then the notes."""
    from rich.table import Table

    for tb, paper in sweep.paper.items():
        t = Table(title=f"{_TABLE_TITLE.get(tb, tb)}: supervisory row vs entry ratio")
        t.add_column("entry ratio r", justify="right")
        for fn in _FUNCTIONALS:
            for ic in _ICS:
                t.add_column(f"{fn} ({ic[2:]})", justify="right")
        t.add_column("switches (7, 8)", justify="right")
        t.add_row("paper", *[num(paper[fn][k]) for fn in _FUNCTIONALS for k in (0, 1)], "", style="bold")
        for row in sweep.rows:
            cells = []
            for fn in _FUNCTIONALS:
                for k in (0, 1):
                    d = row.deviation[tb][fn][k]
                    cells.append(f"[{_style(d)}]{num(row.values[tb][fn][k])} ({_dev(d)})[/]")
            t.add_row(f"{row.entry_ratio:g}", *cells, ", ".join(str(n) for n in row.n_switches[tb]))
        console.print(t)
    for row in sweep.rows:
        console.print(f"• r = {row.entry_ratio:g}: mean |deviation| {100 * row.mean_deviation:.1f}%, "
                      f"max {100 * row.max_deviation:.1f}%", markup=False)
    console.print(f"• Closest to the paper (mean |deviation|): r = {sweep.best.entry_ratio:g}. The paper does not "
                  f"give χ; the default is r = {_L.DEFAULT_ENTRY_RATIO:g} (docs/lorenz.md).", markup=False)


def entry_sweep_markdown(sweep) -> str:
    """The supervisory rows against the entry ratio as Markdown tables."""
    lines = []
    for tb, paper in sweep.paper.items():
        lines.append(f"### {_TABLE_TITLE.get(tb, tb)}: supervisory row vs entry ratio\n")
        lines += markdown_table(["r"] + [f"{fn} ({ic[2:]})" for fn in _FUNCTIONALS for ic in _ICS] + ["switches"])
        lines.append("| paper | " + " | ".join(num(paper[fn][k]) for fn in _FUNCTIONALS for k in (0, 1))
                     + " | |")
        for row in sweep.rows:
            vals = [f"{num(row.values[tb][fn][k])} ({_dev(row.deviation[tb][fn][k])})"
                    for fn in _FUNCTIONALS for k in (0, 1)]
            lines.append(markdown_row([f"{row.entry_ratio:g}", *vals,
                                       ", ".join(str(n) for n in row.n_switches[tb])]))
        lines.append("")
    lines.append(f"- Closest to the paper (mean |deviation|): r = {sweep.best.entry_ratio:g}.")
    return "\n".join(lines) + "\n"


def entry_sweep_csv(sweep) -> str:
    """One CSV row per entry ratio, table, functional and initial condition."""
    rows = []
    for row in sweep.rows:
        for tb in row.values:
            for fn in _FUNCTIONALS:
                for k, ic in enumerate(_ICS):
                    rows.append([row.entry_ratio, tb, fn, ic, sweep.paper[tb][fn][k], row.values[tb][fn][k],
                                 row.deviation[tb][fn][k], row.n_switches[tb][k]])
    return csv_text(["entry_ratio", "table", "functional", "ic", "paper", "ours", "deviation", "n_switches"], rows)


# ----------------------------------------------------------------------------- pendulum


def pendulum_notes(rep) -> list[str]:
    """The notes under the pendulum table: the initial state and settings, the two criteria."""
    c = rep.criteria
    return [
        f"x(0) = ({rep.x0[0]:g}, {rep.x0[1]:g}), z(0) = ({rep.x0[2]:g}, {rep.x0[3]:g}), |e(0)| = {rep.e0_norm:.2f}; "
        f"entry ratio {rep.entry_ratio:g}; dwell T_min = {rep.dwell:g} s; "
        f"disturbance {'d = 0.05 sin(0.3 t)' if rep.disturbed else 'none'}; T = {rep.t_final:g} s. "
        "The paper gives neither the initial condition nor χ: these are our choices (docs/pendulum.md).",
        f"Hybrid peak |e| / slow peak |e| = {c['peak_ratio']:.3f} (required ≤ 1.1: {'ok' if c['peak_ok'] else 'FAIL'}).",
        f"Hybrid settle time / fast settle time = {num(c['settle_ratio'])} "
        f"(required ≤ 1.3: {'ok' if c['settle_ok'] else 'FAIL'}).",
    ]


_PEND_COLS = ("observer", "peak |e|", "peak |e2|", "settle (|e|<0.05) [s]", "switches", "J_u", "peak |u|")


def _pendulum_rows(rep) -> list[list[str]]:
    return [[r.observer, num(r.peak_e), num(r.peak_e2), num(r.settle_time), str(r.n_switches), num(r.J_u),
             num(r.peak_u)] for r in rep.rows]


def pendulum_rich(rep, console) -> None:
    """The four observers as a rich table, then the notes."""
    from rich.table import Table

    t = Table(title="Pendulum hybrid observer (Section 5.1)")
    for k, col in enumerate(_PEND_COLS):
        t.add_column(col, justify="left" if k == 0 else "right")
    for row in _pendulum_rows(rep):
        t.add_row(*row)
    console.print(t)
    for n in pendulum_notes(rep):
        console.print("• " + n, markup=False)


def pendulum_markdown(rep) -> str:
    """The four observers as a Markdown table, then the notes."""
    lines = markdown_table(_PEND_COLS, escape=True) + [markdown_row(r) for r in _pendulum_rows(rep)]
    lines += [""] + ["- " + n for n in pendulum_notes(rep)]
    return "\n".join(lines) + "\n"


def pendulum_csv(rep) -> str:
    """One CSV row per observer."""
    rows = [[r.observer, r.peak_e, r.peak_e2, r.settle_time, r.n_switches, r.J_u, r.peak_u] for r in rep.rows]
    return csv_text(["observer", "peak_e", "peak_e2", "settle_time", "n_switches", "J_u", "peak_u"], rows)


# ----------------------------------------------------------------------------- any reproduction


def reproduction(rep, fmt: str, console, figures: Sequence = ()) -> None:
    """Print a reproduction (Tables 1–2, the entry sweep or the pendulum) as ``table``, ``json``, ``csv`` or ``markdown``.

    ``figures``: the paths of the figures written, listed in the JSON.
    """
    from ..paper.reproduce import EntrySweep, LorenzReproduction

    if fmt == "json":
        write_json({**rep.to_json(), "figures": [str(p) for p in figures]})
        return
    if isinstance(rep, EntrySweep):
        to_csv, to_markdown, to_rich = entry_sweep_csv, entry_sweep_markdown, entry_sweep_rich
    elif isinstance(rep, LorenzReproduction):
        to_csv, to_markdown, to_rich = lorenz_csv, lorenz_markdown, lorenz_rich
    else:
        to_csv, to_markdown, to_rich = pendulum_csv, pendulum_markdown, pendulum_rich
    if fmt == "csv":
        sys.stdout.write(to_csv(rep))
    elif fmt == "markdown":
        sys.stdout.write(to_markdown(rep))
    else:
        to_rich(rep, console)


# ----------------------------------------------------------------------------- sweeps and scenario runs


def _mc_rows(summary: dict) -> list[list[Any]]:
    rows = []
    for name, r in summary.items():
        row = [name, r["runs"], r["status"].get("completed", 0)]
        for m in ("J_e", "J_a", "J_u", "n_switches"):
            q = r[m]
            row += [q[0.1], q[0.5], q[0.9]]
        rows.append(row)
    return rows


_MC_HEADER = ["supervisor", "runs", "completed"] + [f"{m} {q}" for m in ("J_e", "J_a", "J_u", "switches")
                                                     for q in ("q10", "median", "q90")]


def sweep_summary(res, fmt: str, title: str, head: dict) -> None:
    """Print a sweep's summary (q10 / median / q90 per supervisor) in the chosen format."""
    summ = res.summary()
    rows = _mc_rows(summ)
    if fmt == "json":
        write_json(dict(head, store=res.store, chunks_run=res.chunks_run, chunks_skipped=res.chunks_skipped,
                        info=dict(res.info), summary=summ))
    elif fmt == "csv":
        sys.stdout.write(csv_text(_MC_HEADER, rows))
    elif fmt == "markdown":
        lines = markdown_table(_MC_HEADER, [[str(v) if isinstance(v, (int, str)) else num(v) for v in r]
                                            for r in rows])
        sys.stdout.write("\n".join(lines) + "\n")
    else:
        from rich.table import Table

        t = Table(title=f"{title} (q10 / median / q90 of completed runs)")
        for c in ("supervisor", "runs", "completed", "J_e", "J_a", "J_u", "switches"):
            t.add_column(c, justify="right")
        for r in rows:
            t.add_row(r[0], str(r[1]), str(r[2]),
                      *[" / ".join(num(v) for v in r[3 + 3 * k:6 + 3 * k]) for k in range(4)])
        con = console()
        con.print(t)
        con.print(f"{res.chunks_run} chunks run, {res.chunks_skipped} found done in the store; "
                  f"{res.info['scheduler']}, {res.info['wall_s']:.2f} s")


_RUN_METRICS = ("J_e", "J_a", "J_u", "peak_y", "peak_u", "n_switches", "min_gap", "settle_time", "t_final")


def run_metrics(result, fmt: str, title: str, head: dict, engine: str) -> None:
    """Print the metrics of one scenario run (``title`` already escaped for rich markup)."""
    from rich.markup import escape

    m = {k: (int(v) if k == "n_switches" else float(v)) for k, v in result.metrics.items()}
    if fmt == "json":
        write_json(dict(head, metrics=m))
        return
    keys = [k for k in _RUN_METRICS if k in m]
    if fmt == "csv":
        sys.stdout.write(csv_text(["metric", "value"], [[k, m[k]] for k in keys]))
    elif fmt == "markdown":
        lines = markdown_table(["metric", "value"], [[k, str(m[k]) if isinstance(m[k], int) else num(m[k])]
                                                     for k in keys])
        sys.stdout.write("\n".join(lines) + "\n")
    else:
        from rich.table import Table

        t = Table(title=f"{title}: {result.status.value} ({escape(str(result.message))}), engine={engine}")
        t.add_column("metric")
        t.add_column("value", justify="right")
        for k in keys:
            t.add_row(k, str(m[k]) if isinstance(m[k], int) else num(m[k]))
        console().print(t)
