"""The short reprs of the reproductions (:mod:`supervisory.paper.reproduce`; core/reprs.py, docs/notebook.md).

``repr(rep)`` fits one screen and ``rep._repr_html_()`` is a compact table: per controller of
Tables 1–2 the largest deviation from the paper and the switches, per observer of the pendulum
its row, per entry ratio of the sweep its mean and largest deviation.
"""

from __future__ import annotations

from ..core.reprs import Summary, value

# (the reproduction types are not imported: reproduce.py imports this module when a repr is asked for)

__all__ = ["lorenz_summary", "entry_sweep_summary", "pendulum_summary"]

_SHORT = {"table1_no_disturbance": "Table 1", "table2_disturbance_eq9": "Table 2"}


def _pct(d) -> str:
    return "—" if d is None else f"{100 * d:+.1f}%"


def lorenz_summary(rep) -> Summary:
    """Per (table, controller): J_e, J_a, J_u ours (i.c. 7), the largest |deviation|, the switches."""
    nsw = rep.n_switches()
    rows = []
    for table in sorted({c.table for c in rep.cells}):
        for ctrl in dict.fromkeys(c.controller for c in rep.cells if c.table == table):
            cells = [c for c in rep.cells if c.table == table and c.controller == ctrl]
            devs = [c.deviation for c in cells if c.deviation is not None]
            worst = max(devs, key=abs) if devs else None
            ours = {c.functional: c.ours for c in cells if c.ic == "ic7"}
            rows.append([_SHORT.get(table, table), ctrl, *(value(ours.get(f)) for f in ("J_e", "J_a", "J_u")),
                         "chaotic" if cells[0].chaotic else _pct(worst),
                         ", ".join(str(n) for n in nsw.get(table, {}).get(ctrl, []))])
    ok = all(c.ok for c in rep.cells if not c.chaotic)
    fields = [("within 10% of the paper", "yes" if ok else "NO"),
              ("entry ratio", value(rep.entry_ratio)),
              ("settings", f"engine={rep.engine}, {rep.method}, rtol={value(rep.rtol)}, atol={value(rep.atol)}, "
                           f"T={value(rep.t_final)}"),
              ("ensembles", f"{len(rep.ensembles)} cells as medians of "
                            f"{next(iter(rep.ensembles.values())).n} runs" if rep.ensembles else "none")]
    if rep.convergence is not None:
        mc = rep.convergence["max_change"]
        fields.append(("convergence", f"max change {value(mc['fixed'])} (fixed), {value(mc['switching'])} "
                                      "(switching)"))
    return Summary(f"LorenzReproduction: Tables 1–2, {len(rep.runs)} runs, {len(rep.cells)} cells", fields,
                   ("table", "controller", "J_e (7)", "J_a (7)", "J_u (7)", "max |dev|", "switches (7, 8)"), rows)


def entry_sweep_summary(sw) -> Summary:
    """Per entry ratio: mean and largest |deviation| of the supervisory rows, the switches."""
    rows = [[value(r.entry_ratio), f"{100 * r.mean_deviation:.1f}%", f"{100 * r.max_deviation:.1f}%",
             "; ".join(f"{_SHORT.get(t, t)}: {', '.join(map(str, n))}" for t, n in r.n_switches.items())]
            for r in sw.rows]
    fields = [("closest to the paper", f"r = {value(sw.best.entry_ratio)}"),
              ("settings", f"engine={sw.engine}, rtol={value(sw.rtol)}, atol={value(sw.atol)}")]
    return Summary(f"EntrySweep: {len(sw.rows)} entry ratios", fields,
                   ("r", "mean |dev|", "max |dev|", "switches (7, 8)"), rows)


def pendulum_summary(rep) -> Summary:
    """Per observer: peak |e|, settle time, switches, J_u; the two criteria."""
    c = rep.criteria
    rows = [[r.observer, value(r.peak_e), value(r.settle_time), str(r.n_switches), value(r.J_u), value(r.peak_u)]
            for r in rep.rows]
    fields = [("peak ratio (≤ 1.1)", f"{value(c['peak_ratio'])} {'ok' if c['peak_ok'] else 'FAIL'}"),
              ("settle ratio (≤ 1.3)", f"{value(c['settle_ratio'])} {'ok' if c['settle_ok'] else 'FAIL'}"),
              ("settings", f"entry ratio {value(rep.entry_ratio)}, dwell {value(rep.dwell)}, "
                           f"disturbance {'on' if rep.disturbed else 'off'}, T={value(rep.t_final)}, "
                           f"engine={rep.engine}, rtol={value(rep.rtol)}")]
    return Summary(f"PendulumReproduction: {len(rep.rows)} observers (Section 5.1)", fields,
                   ("observer", "peak |e|", "settle [s]", "switches", "J_u", "peak |u|"), rows)
