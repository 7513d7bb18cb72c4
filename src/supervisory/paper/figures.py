"""The paper's figures recomputed: Fig. 2 (the pendulum observers), Figs. 3–4 (Lorenz), and more.

Built with :func:`supervisory.io.plotting.new_figure` (matplotlib's Agg canvas, no pyplot)
from the frozen results of :mod:`supervisory.paper.reproduce`; the ``*_figure`` functions
return a figure, the ``write_*`` functions save them as PNG (``supervisory reproduce``).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..cases.lorenz import CONTROLLER_LABELS as _LABELS
from ..io.plotting import new_figure, plot_result, save_png

if TYPE_CHECKING:  # pragma: no cover
    from .reproduce import EntrySweep, LorenzReproduction, PendulumReproduction

__all__ = [
    "lorenz_controller_figure",
    "lorenz_error_figure",
    "lorenz_effort_figure",
    "entry_sweep_figure",
    "pendulum_figure",
    "write_lorenz_figures",
    "write_sweep_figure",
    "write_pendulum_figures",
]

_COLORS = {"cancellation": "tab:red", "linear": "tab:blue", "no_control": "tab:gray", "supervisory": "tab:green",
           "slow": "tab:blue", "median": "tab:orange", "fast": "tab:red", "hybrid": "tab:green"}
_TABLE_TITLES = {"table1_no_disturbance": "Table 1 (no disturbance)",
                 "table2_disturbance_eq9": "Table 2 (disturbance (9))"}


# ----------------------------------------------------------------------------- Lorenz


def _phase_portrait(ax, result, title):
    x = np.asarray(result.x)
    ax.plot(x[:, 0], x[:, 1], x[:, 2], lw=0.6, color="tab:blue", label="master")
    ax.plot(x[:, 3], x[:, 4], x[:, 5], lw=0.6, color="tab:orange", ls="--", label="slave")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)


def lorenz_controller_figure(rep: "LorenzReproduction", controller: str,
                             table: str = "table2_disturbance_eq9", ic: str = "ic8"):
    """The paper's Fig. 3 (``controller="cancellation"``) or Fig. 4 (``"supervisory"``).

    (a) phase portraits of master and slave; (b) ``|u(t)|`` over the first second;
    (c) ``|u(t)|`` over the whole run on a zoomed scale (and, for the supervisor,
    the active mode).
    """
    run = rep.runs[(table, controller, ic)]
    res, u = run.result, run.u_norm
    fig = new_figure((13.0, 4.0))
    ax = fig.add_subplot(1, 3, 1, projection="3d")
    _phase_portrait(ax, res, f"(a) phase portraits — {_LABELS.get(controller, controller)}")
    ax = fig.add_subplot(1, 3, 2)
    first = res.t <= res.t[0] + 1.0
    ax.plot(res.t[first], u[first], color=_COLORS.get(controller, "k"), lw=1.0)
    ax.set_title("(b) |u(t)|, first second", fontsize=9)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|u(t)|")
    ax = fig.add_subplot(1, 3, 3)
    ax.plot(res.t, u, color=_COLORS.get(controller, "k"), lw=0.8)
    later = res.t > res.t[0] + 1.0
    if later.any() and np.max(u[later]) > 0:
        ax.set_ylim(0, 1.1 * float(np.max(u[later])))
    ax.set_title("(c) |u(t)|, zoom (scale of t > 1 s)", fontsize=9)
    ax.set_xlabel("t [s]")
    if res.n_switches:
        ax.text(0.02, 0.95, f"{res.n_switches} switches", transform=ax.transAxes, va="top", fontsize=8)
    fig.subplots_adjust(wspace=0.35)
    fig.suptitle(f"Lorenz synchronization, {_TABLE_TITLES.get(table, table)}, i.c. ({ic[2:]}), "
                 f"entry ratio {rep.entry_ratio:g}", fontsize=10)
    return fig


def lorenz_error_figure(rep: "LorenzReproduction", table: str):
    """Synchronization error norm ``|e(t)|`` per controller, with the levels Δ, for both initial conditions."""
    from ..cases.lorenz import LEVELS

    fig = new_figure((12.0, 4.2))
    for k, ic in enumerate(("ic7", "ic8")):
        ax = fig.add_subplot(1, 2, k + 1)
        for (tb, ctrl, i), run in rep.runs.items():
            if tb != table or i != ic:
                continue
            s = np.maximum(run.result.s, 1e-12)
            ax.semilogy(run.result.t, s, lw=0.8, color=_COLORS.get(ctrl), label=_LABELS.get(ctrl, ctrl))
        for lv in LEVELS:
            ax.axhline(lv, ls="--", lw=0.7, color="k", alpha=0.6)
        ax.set_ylim(1e-8, None)
        ax.set_title(f"|e(t)|, i.c. ({ic[2:]}); dashed: Δ = {', '.join(f'{v:g}' for v in LEVELS)}", fontsize=9)
        ax.set_xlabel("t [s]")
        ax.legend(fontsize=7, loc="lower left")
    fig.suptitle(f"Synchronization error — {_TABLE_TITLES.get(table, table)}", fontsize=10)
    return fig


def lorenz_effort_figure(rep: "LorenzReproduction", table: str):
    """Control effort ``|u(t)|`` per controller for both initial conditions."""
    fig = new_figure((12.0, 4.2))
    for k, ic in enumerate(("ic7", "ic8")):
        ax = fig.add_subplot(1, 2, k + 1)
        for (tb, ctrl, i), run in rep.runs.items():
            if tb != table or i != ic or ctrl == "no_control":
                continue
            ax.semilogy(run.result.t, np.maximum(run.u_norm, 1e-6), lw=0.8, color=_COLORS.get(ctrl),
                        label=f"{_LABELS.get(ctrl, ctrl)}: J_u = {run.result.metrics['J_u']:.3g}")
        ax.set_ylim(1e-3, None)
        ax.set_title(f"|u(t)|, i.c. ({ic[2:]})", fontsize=9)
        ax.set_xlabel("t [s]")
        ax.legend(fontsize=7, loc="lower left")
    fig.suptitle(f"Control effort — {_TABLE_TITLES.get(table, table)}", fontsize=10)
    return fig


def entry_sweep_figure(sweep: "EntrySweep"):
    """Supervisory-row values against the entry ratio, with the paper's values as dashed lines."""
    fig = new_figure((12.0, 6.5))
    tables = list(sweep.paper)
    ratios = np.array(sweep.ratios)
    for a, table in enumerate(tables):
        for b, fn in enumerate(("J_e", "J_a", "J_u")):
            ax = fig.add_subplot(len(tables), 3, a * 3 + b + 1)
            for c, ic in enumerate(("ic7", "ic8")):
                vals = [row.values[table][fn][c] for row in sweep.rows]
                line, = ax.plot(ratios, vals, "o-", ms=3, label=f"ours, i.c. ({ic[2:]})")
                ax.axhline(sweep.paper[table][fn][c], ls="--", color=line.get_color(), lw=0.8)
            ax.set_title(f"{fn} — {_TABLE_TITLES.get(table, table)}", fontsize=8)
            ax.set_xlabel("entry ratio r")
            if a == 0 and b == 0:
                ax.legend(fontsize=7)
    fig.suptitle("Supervisory rows vs entry ratio χ_q = r·Δ_{q+1} (dashed: the paper)", fontsize=10)
    fig.tight_layout()
    return fig


def write_lorenz_figures(rep: "LorenzReproduction", out: str | Path) -> list[Path]:
    """Write the Lorenz figures as PNG under ``out``; returns the paths.

    ``fig3_cancellation.png`` and ``fig4_supervisory.png`` (Table 2, i.c. (8), as
    in the paper), and per table ``error_norm_<table>.png`` and
    ``control_effort_<table>.png``.  Figures whose runs are missing are skipped.
    """
    out = Path(out)
    paths = []
    for ctrl, name in (("cancellation", "fig3_cancellation.png"), ("supervisory", "fig4_supervisory.png")):
        if ("table2_disturbance_eq9", ctrl, "ic8") in rep.runs:
            paths.append(save_png(lorenz_controller_figure(rep, ctrl), out / name))
    tables = sorted({k[0] for k in rep.runs})
    for table in tables:
        paths.append(save_png(lorenz_error_figure(rep, table), out / f"error_norm_{table}.png"))
        paths.append(save_png(lorenz_effort_figure(rep, table), out / f"control_effort_{table}.png"))
    return paths


def write_sweep_figure(sweep: "EntrySweep", out: str | Path) -> Path:
    """Write ``entry_sweep.png`` under ``out``."""
    return save_png(entry_sweep_figure(sweep), Path(out) / "entry_sweep.png")


# ----------------------------------------------------------------------------- pendulum


def pendulum_figure(rep: "PendulumReproduction"):
    """The paper's Fig. 2: (a) phase curves of the pendulum and the observers, (b) e1(t), (c) e2(t)."""
    fig = new_figure((14.0, 4.2))
    ax_a, ax_b, ax_c = (fig.add_subplot(1, 3, k) for k in (1, 2, 3))
    any_run = next(iter(rep.runs.values()))
    ax_a.plot(any_run.x[:, 0], any_run.x[:, 1], color="k", lw=1.2, label="pendulum (x1, x2)")
    for name, res in rep.runs.items():
        col = _COLORS.get(name)
        lw = 1.6 if name == "hybrid" else 0.9
        ax_a.plot(res.x[:, 2], res.x[:, 3], color=col, lw=lw, label=f"{name} (z1, z2)")
        ax_b.plot(res.t, res.y[:, 0], color=col, lw=lw, label=name)
        ax_c.plot(res.t, res.y[:, 1], color=col, lw=lw, label=name)
    ax_a.set_xlabel("x1, z1")
    ax_a.set_ylabel("x2, z2")
    ax_a.set_title("(a) pendulum and observer trajectories", fontsize=9)
    for ax, lab, title in ((ax_b, "e1", "(b) position estimation error"),
                           (ax_c, "e2", "(c) velocity estimation error")):
        ax.set_xlabel("t [s]")
        ax.set_ylabel(lab)
        ax.set_title(title, fontsize=9)
        ax.set_xlim(0, min(rep.t_final, 8.0))
        ax.axhline(0, color="k", lw=0.5)
    for ax in (ax_a, ax_b, ax_c):
        ax.legend(fontsize=7)
    fig.suptitle(f"Pendulum hybrid observer: x(0) = ({rep.x0[0]:g}, {rep.x0[1]:g}), "
                 f"z(0) = ({rep.x0[2]:g}, {rep.x0[3]:g}), |e(0)| = {rep.e0_norm:.2f}, "
                 f"entry ratio {rep.entry_ratio:g}, dwell {rep.dwell:g} s", fontsize=10)
    return fig


def write_pendulum_figures(rep: "PendulumReproduction", out: str | Path) -> list[Path]:
    """Write ``fig2_pendulum.png`` and ``hybrid_switching.png`` (|e(t)| with levels and switches)."""
    from ..cases.pendulum import LEVELS

    out = Path(out)
    paths = [save_png(pendulum_figure(rep), out / "fig2_pendulum.png")]
    fig = new_figure((8.0, 4.0))
    ax = fig.add_subplot(1, 1, 1)
    plot_result(rep.runs["hybrid"], ax=ax, what="s", levels=LEVELS, logy=True, label="hybrid |e(t)|")
    ax.axhline(rep.settle_level, ls=":", color="tab:purple", lw=0.8)
    ax.set_title(f"Hybrid observer: |e(t)|, levels Δ (dashed), settle level {rep.settle_level:g} (dotted)",
                 fontsize=9)
    paths.append(save_png(fig, out / "hybrid_switching.png"))
    return paths
