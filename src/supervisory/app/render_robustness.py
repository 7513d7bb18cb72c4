"""What ``supervisory robustness`` prints: the robustness study as rich text, Markdown, CSV or JSON.

The same rows feed every text format (:func:`lorenz_sections`, :func:`pendulum_sections`): per
table of the paper the settings' median ratios to the continuous supervisor, the largest period
within the tolerance per setting, the hysteresis-margin (chatter) table; for the pendulum the
observers' peak ``|e|`` and settling time.  CSV is the long form, one row per cell.
"""

from __future__ import annotations

import math
import sys
from typing import Any, Sequence

from ..io.formats import csv_text, markdown_table, num

__all__ = ["lorenz_sections", "pendulum_sections", "robustness_csv", "print_robustness"]

_TABLE = {"table1_no_disturbance": "Table 1 — no disturbance", "table2_disturbance_eq9": "Table 2 — disturbance (9)"}
_FN = ("J_e", "J_a", "J_u")


def _r(v: float) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "—"
    if math.isinf(v):
        return "inf"
    return f"{v:.3f}"


def _count(v: float) -> str:
    """A median count: an integer as one, a half (even ensembles) as ``12.5``."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return num(v)
    return f"{int(v)}" if float(v).is_integer() else f"{v:g}"


def _period(p: float | None) -> str:
    return "none in the grid" if p is None else f"{p:g} s"


def lorenz_sections(rep) -> list[tuple[str, list[str], list[list[str]], list[list[bool]]]]:
    """``(title, header, rows, flags)`` per section; ``flags[i][j]``: cell ``j`` of row ``i`` is outside the tolerance."""
    sections = []
    tol = rep.tolerance
    for table in dict.fromkeys(c.table for c in rep.cells):
        ics = list(dict.fromkeys(c.ic for c in rep.cells if c.table == table))
        head = ["h [s]", "setting"] + [f"{fn} {ic}" for fn in _FN for ic in ics] + \
               [f"switches {ic}" for ic in ics] + [f"noise flips {ic}" for ic in ics]
        rows = [["continuous", "medians (not ratios)"] + [num(rep.continuous[(table, ic)][fn]) for fn in _FN
                                                          for ic in ics]
                + [_count(rep.continuous[(table, ic)]["n_switches"]) for ic in ics] + ["0" for _ in ics]]
        flags = [[False] * len(head)]
        for s in rep.settings:
            cells = {c.ic: c for c in rep.cells if c.table == table and c.setting == s}
            row = [f"{s.period:g}", s.factor_label()] + [_r(cells[ic].ratio[fn]) for fn in _FN for ic in ics] + \
                  [f"{_count(cells[ic].median['n_switches'])} (×{_r(cells[ic].ratio['n_switches'])})" for ic in ics] + \
                  [_count(cells[ic].median["noise_flips"]) for ic in ics]
            fl = [False, False] + [abs(cells[ic].ratio[fn] - 1.0) > tol or cells[ic].incomplete > 0
                                   for fn in _FN for ic in ics] + [False] * (2 * len(ics))
            rows.append(row)
            flags.append(fl)
        sections.append((f"{_TABLE.get(table, table)}: supervisory row, sampled median / continuous median "
                         f"(ensembles of {rep.n})", head, rows, flags))
    head = ["setting", f"largest period with every cell within {100 * tol:g} %"]
    labels = {c.setting.factors(): c.setting.factor_label() for c in rep.cells}
    rows = [[labels[k], _period(v)] for k, v in rep.largest.items()]
    sections.append(("Largest sample period within the tolerance (this and every smaller period of the grid)",
                     head, rows, [[False, v is None] for v in rep.largest.values()]))
    if rep.chatter is not None:
        sections.append(_chatter_section(rep.chatter))
    return sections


def _chatter_section(ch):
    head = ["table", "r", "band"] + [f"σ={s:g}" for s in ch.noise] + ["σ* (data)", "band/σ*",
                                                                       "σ (rule)"]
    rows, flags = [], []
    for (t, r), rate in ch.rate.items():
        ex = ch.excess[(t, r)]
        rows.append([t.split("_")[0], f"{r:g}", f"{ch.band[r]:.3g}"]
                    + [f"{v:.3g} ({e:+.2g})" if not math.isnan(e) else f"{v:.3g}" for v, e in zip(rate, ex)]
                    + [_sig(ch.sigma_star[(t, r)]),
                       "—" if not ch.sigma_star[(t, r)] else f"{ch.band[r] / ch.sigma_star[(t, r)]:.3g}",
                       f"{ch.predicted[r]:.3g}"])
        flags.append([False] * 3 + [(not math.isnan(e)) and e > ch.max_rate for e in ex] + [False] * 3)
    return (f"Hysteresis margin: switches per second (noise-driven excess) at h = {ch.period:g} s, {ch.ic}, "
            f"ensembles of {ch.n}; σ*: where the excess reaches {ch.max_rate:g} switch/s; "
            f"rule: band >= 2 Φ⁻¹(1 − N·h) σ", head, rows, flags)


def _sig(v) -> str:
    return "beyond the grid" if v is None else ("< first σ" if v == 0.0 else f"{v:.3g}")


def pendulum_sections(rep):
    head = ["observer", "h [s]", "noise σ", "held", "peak |e|", "settle [s]", "switches", "noise flips",
            "peak ratio", "settle ratio", "runs"]
    rows = [[o, "continuous", "—", "—", num(m["peak_e"]), num(m["settle_time"]), _count(m["n_switches"]), "0", "1",
             "1", "1"] for o, m in rep.continuous.items()]
    flags = [[False] * len(head) for _ in rows]
    for c in rep.cells:
        s = c.setting
        rows.append([c.observer, f"{s.period:g}", f"{s.noise:g}", "yes" if s.hold else "no", num(c.median["peak_e"]),
                     num(c.median["settle_time"]), _count(c.median["n_switches"]), _count(c.median["noise_flips"]),
                     _r(c.ratio["peak_e"]), _r(c.ratio["settle_time"]), str(c.n)])
        flags.append([False] * 8 + [abs(c.ratio[f] - 1.0) > rep.tolerance for f in ("peak_e", "settle_time")]
                     + [False])
    sec = [(f"Pendulum observers under sampling (median of up to {rep.n} noise seeds; ratios to the continuous "
            "observer)", head, rows, flags)]
    h2 = ["observer", "setting", f"largest period within {100 * rep.tolerance:g} % (peak |e|, settling)"]
    rows2 = [[o, _label(k), _period(v)] for (o, k), v in rep.largest.items()]
    sec.append(("Largest sample period within the tolerance", h2, rows2,
                [[False, False, v is None] for v in rep.largest.values()]))
    return sec


def _label(factors) -> str:
    from ..paper.robustness import Setting

    return Setting(1.0, *factors).factor_label()


def robustness_csv(rep) -> str:
    """The long form: one CSV row per cell (the continuous references with ``period`` empty)."""
    from ..paper.robustness import LorenzRobustness

    if isinstance(rep, LorenzRobustness):
        keys = ("J_e", "J_a", "J_u", "n_switches", "noise_flips", "n_samples")
        head = ["table", "ic", "period", "noise", "quantization", "delay", "hold_control", "n", "incomplete",
                *keys, *(f"ratio_{k}" for k in (*_FN, "n_switches")), "within"]
        rows: list[Sequence[Any]] = []
        for (t, ic), m in rep.continuous.items():
            rows.append([t, ic, None, None, None, None, None, rep.n, 0, *(m[k] for k in keys), 1.0, 1.0, 1.0, 1.0,
                         True])
        for c in rep.cells:
            s = c.setting
            rows.append([c.table, c.ic, s.period, s.noise, s.quantization, s.delay, s.hold, c.n, c.incomplete,
                         *(c.median[k] for k in keys), *(c.ratio[k] for k in (*_FN, "n_switches")),
                         c.within(rep.tolerance)])
        return csv_text(head, rows)
    keys = ("peak_e", "settle_time", "n_switches", "noise_flips", "J_u", "peak_u")
    head = ["observer", "period", "noise", "hold_control", "n", "incomplete", *keys, "ratio_peak_e",
            "ratio_settle_time", "within"]
    rows = [[o, None, None, None, 1, 0, *(m[k] for k in keys), 1.0, 1.0, True] for o, m in rep.continuous.items()]
    rows += [[c.observer, c.setting.period, c.setting.noise, c.setting.hold, c.n, c.incomplete,
              *(c.median[k] for k in keys), c.ratio["peak_e"], c.ratio["settle_time"], c.within(rep.tolerance)]
             for c in rep.cells]
    return csv_text(head, rows)


def print_robustness(rep, fmt: str, console, figures: Sequence = ()) -> None:
    """Print the study as ``table`` (rich), ``markdown``, ``csv`` or ``json`` (``figures``: the PNGs written)."""
    from ..paper.robustness import LorenzRobustness
    from .render import write_json

    if fmt == "json":
        write_json({**rep.to_json(), "figures": [str(p) for p in figures]})
        return
    if fmt == "csv":
        sys.stdout.write(robustness_csv(rep))
        return
    sections = lorenz_sections(rep) if isinstance(rep, LorenzRobustness) else pendulum_sections(rep)
    if fmt == "markdown":
        lines: list[str] = []
        for title, head, rows, flags in sections:
            lines += [f"**{title}**", ""]
            lines += markdown_table(head, [[f"**{v}**" if f else v for v, f in zip(r, fl)]
                                           for r, fl in zip(rows, flags)], escape=True)
            lines.append("")
        sys.stdout.write("\n".join(lines))
        return
    from rich.markup import escape
    from rich.table import Table

    for title, head, rows, flags in sections:
        t = Table(title=title, title_justify="left")
        for k, col in enumerate(head):
            t.add_column(col, justify="left" if k < 2 else "right")
        for r, fl in zip(rows, flags):
            t.add_row(*[f"[red]{escape(v)}[/red]" if f else escape(v) for v, f in zip(r, fl)])
        console.print(t)
    console.print(f"Cells outside ±{100 * rep.tolerance:g} % of the continuous supervisor are shown in red; "
                  "docs/robustness.md explains the study.", markup=False)
