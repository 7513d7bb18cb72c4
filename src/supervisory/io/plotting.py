"""Figures (matplotlib, imported lazily inside the functions).

Figures are built on ``matplotlib.figure.Figure`` with the Agg canvas, without
pyplot: nothing here touches the user's backend or pyplot's global state.
:func:`plot_result` draws one run; the ``*_figure`` functions build the case-study
figures (the paper's Figs. 2–4); the ``write_*`` functions save them as PNG.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from ..paper.reproduce import EntrySweep, LorenzReproduction, PendulumReproduction
    from ..core.result import SimulationResult

__all__ = [
    "new_figure",
    "plot_result",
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
_LABELS = {"cancellation": "cancellation (4)", "linear": "linear (5)", "no_control": "no control (6)",
           "supervisory": "supervisory"}
_TABLE_TITLES = {"table1_no_disturbance": "Table 1 (no disturbance)",
                 "table2_disturbance_eq9": "Table 2 (disturbance (9))"}


def new_figure(figsize: tuple[float, float] = (8.0, 4.5), **kwargs: Any):
    """A ``matplotlib.figure.Figure`` with an Agg canvas (no pyplot)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, **kwargs)
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path: Path, dpi: int = 120) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    return path


def plot_result(result: "SimulationResult", ax=None, what: str = "s", levels: Sequence[float] | None = None,
                *, logy: bool | None = None, max_marks: int = 5000, label: str | None = None):
    """Plot one run: the output norm with levels and switch marks, or the states.

    Parameters
    ----------
    result
        A :class:`~supervisory.SimulationResult`.
    ax
        Axes to draw on; a new Agg figure is made when ``None``.
    what
        ``"s"``: ``|y(t)|`` with the levels as dashed lines and the switches as
        markers at ``(t_j, s(t_j))``; ``"x"``: the states, with the switch times
        as a rug along the bottom.
    levels
        Levels ``Δ_q`` to draw (e.g. ``partition.levels``; 0 is skipped).
    logy
        Logarithmic ``s`` axis (default: when ``s`` spans more than two decades).
    max_marks
        At most this many switch markers are drawn (evenly thinned beyond).
    label
        Legend label of the curve.

    Returns
    -------
    matplotlib.axes.Axes
    """
    from ..errors import ConfigError

    if what not in ("s", "x"):
        raise ConfigError("what", f"must be 's' or 'x', got {what!r}")
    if ax is None:
        ax = new_figure().add_subplot(1, 1, 1)
    t = np.asarray(result.t)
    sw = result.switches
    idx = np.arange(len(sw))
    if idx.size > max_marks:
        idx = idx[np.linspace(0, idx.size - 1, max_marks).astype(int)]
    if what == "s":
        s = np.asarray(result.s)
        ax.plot(t, s, lw=1.0, label=label or "|y(t)|")
        for lv in levels or ():
            if lv > 0:
                ax.axhline(lv, ls="--", lw=0.8, color="k", alpha=0.6)
        if idx.size:
            ax.plot(sw.t[idx], sw.s[idx], "o", ms=3, mfc="none", color="tab:red",
                    label=f"switches ({len(sw)})")
        pos = s[s > 0]
        if logy is None:
            logy = pos.size > 0 and pos.max() / max(pos.min(), 1e-300) > 100
        if logy:
            ax.set_yscale("log")
        ax.set_ylabel("|y(t)|")
    else:
        x = np.asarray(result.x)
        for i in range(x.shape[1]):
            ax.plot(t, x[:, i], lw=1.0, label=f"x{i + 1}")
        if idx.size:
            lo = np.nanmin(x) if x.size else 0.0
            ax.plot(sw.t[idx], np.full(idx.size, lo), "|", color="tab:red", ms=8,
                    label=f"switches ({len(sw)})")
        ax.set_ylabel("x(t)")
    ax.set_xlabel("t")
    ax.legend(loc="best", fontsize=8)
    return ax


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
            paths.append(_save(lorenz_controller_figure(rep, ctrl), out / name))
    tables = sorted({k[0] for k in rep.runs})
    for table in tables:
        paths.append(_save(lorenz_error_figure(rep, table), out / f"error_norm_{table}.png"))
        paths.append(_save(lorenz_effort_figure(rep, table), out / f"control_effort_{table}.png"))
    return paths


def write_sweep_figure(sweep: "EntrySweep", out: str | Path) -> Path:
    """Write ``entry_sweep.png`` under ``out``."""
    return _save(entry_sweep_figure(sweep), Path(out) / "entry_sweep.png")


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
    paths = [_save(pendulum_figure(rep), out / "fig2_pendulum.png")]
    fig = new_figure((8.0, 4.0))
    ax = fig.add_subplot(1, 1, 1)
    plot_result(rep.runs["hybrid"], ax=ax, what="s", levels=LEVELS, logy=True, label="hybrid |e(t)|")
    ax.axhline(rep.settle_level, ls=":", color="tab:purple", lw=0.8)
    ax.set_title(f"Hybrid observer: |e(t)|, levels Δ (dashed), settle level {rep.settle_level:g} (dotted)",
                 fontsize=9)
    paths.append(_save(fig, out / "hybrid_switching.png"))
    return paths


def plot_sweep(res, metric: str = "J_e", ax=None, bins: int = 40, log: bool = True):
    """Histograms of one per-run metric of a :class:`~supervisory.scale.sweeps.SweepResult`, one per supervisor.

    Completed runs with a finite positive value only (``log=True``: log-spaced bins over
    their range).  Returns the axes.
    """
    import numpy as np

    if ax is None:
        ax = new_figure().add_subplot(1, 1, 1)
    ds = res.dataset
    if metric not in ds:
        from ..errors import ConfigError

        raise ConfigError("metric", f"unknown metric {metric!r}; choose one of "
                                    f"{[v for v in ds.data_vars if ds[v].dims == ('supervisor', 'run')]}")
    vals = {}
    for k, name in enumerate(res.supervisors):
        v = np.asarray(ds[metric].values[k], dtype=float)
        ok = (np.asarray(ds["status_code"].values[k]) == 0) & np.isfinite(v) & ((v > 0) if log else True)
        vals[name] = v[ok]
    allv = np.concatenate([v for v in vals.values() if v.size]) if any(v.size for v in vals.values()) else np.ones(1)
    lo, hi = float(np.min(allv)), float(np.max(allv))
    if hi <= lo:
        hi = lo * 1.01 + 1e-300 if log else lo + 1.0
    edges = np.geomspace(lo, hi, bins + 1) if log else np.linspace(lo, hi, bins + 1)
    for name, v in vals.items():
        ax.hist(v, bins=edges, histtype="step", linewidth=1.4, label=f"{name} ({v.size} runs)")
    if log:
        ax.set_xscale("log")
    ax.set_xlabel(metric)
    ax.set_ylabel("runs")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"{metric} over {ds.sizes['run']} initial states")
    return ax
