"""Generic plots (matplotlib, imported lazily inside the functions).

Figures are built on ``matplotlib.figure.Figure`` with the Agg canvas, without
pyplot: nothing here touches the user's backend or pyplot's global state.
:func:`plot_result` draws one run, :func:`plot_switching` its output norm over the shaded bands
of the partition above its switching signal (the HTML report), :func:`plot_sweep` the
histograms of a sweep;
:func:`new_figure` and :func:`save_png` are what other figures are built with (the
paper's Figures 2–4 are in :mod:`supervisory.paper.figures`).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from ..core.result import SimulationResult

__all__ = ["new_figure", "save_png", "plot_result", "plot_sweep", "plot_switching"]


def new_figure(figsize: tuple[float, float] = (8.0, 4.5), **kwargs: Any):
    """A ``matplotlib.figure.Figure`` with an Agg canvas (no pyplot)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, **kwargs)
    FigureCanvasAgg(fig)
    return fig


def save_png(fig, path: Path, dpi: int = 120) -> Path:
    """Save ``fig`` as PNG at ``path`` (its directory created), tightly cropped; returns ``path``."""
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


def plot_switching(result: "SimulationResult", partition=None, fig=None, *, title: str | None = None):
    """``|y(t)|`` over the shaded bands of the partition, and the active interval and mode against time.

    The entry bands ``[Δ_q, χ_q)`` (the last one ``[Δ_M, ∞)``) are shaded in colour and the
    hysteresis set ``[χ_q, Δ_{q+1})`` in grey (core/partition.py; eq. 7); the lower panel is the
    switching signal ``q(t)`` labelled ``q: θ_q``.  Without a partition only the curves are drawn.
    Returns the figure.
    """
    if fig is None:
        fig = new_figure((9.0, 5.2))
    ax, axq = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": (3, 2)})
    t = np.asarray(result.t)
    s = np.asarray(result.s)
    pos = s[s > 0]
    logy = pos.size > 0 and pos.max() / max(pos.min(), 1e-300) > 100
    # levels a decade or more apart (the case studies: 0.1 ... 5) are only all visible on a log axis
    logy = logy or (partition is not None and partition.levels[-1] >= 10 * partition.levels[1])
    top = float(np.max(s)) * 1.5 if s.size else 1.0
    modes = None
    bottom = None
    if partition is not None:
        lv = list(partition.levels)
        modes = list(partition.modes)
        M = len(lv) - 1
        top = max(top, lv[-1] * 1.5)
        colours = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:olive")
        bottom = max(min(pos.min() / 2, lv[1] / 3) if pos.size else lv[1] / 3, 1e-12) if logy else 0.0
        for q in range(M + 1):
            lo = max(lv[q], bottom) if logy else lv[q]
            chi = partition.entry[q] if q < M else top
            hi = lv[q + 1] if q < M else top
            ax.axhspan(lo, max(chi, lo), color=colours[q % len(colours)], alpha=0.15, lw=0,
                       label=f"band {q}: {modes[q]}")
            if q < M and hi > chi:
                ax.axhspan(chi, hi, color="0.5", alpha=0.18, lw=0, hatch="//", label="hysteresis" if q == 0 else None)
            if q:
                ax.axhline(lv[q], ls="--", lw=0.7, color="k", alpha=0.6)
    ax.plot(t, s, lw=1.0, color="k", label="|y(t)|")
    sw = result.switches
    if len(sw):
        ax.plot(sw.t, sw.s, "o", ms=3, mfc="none", color="tab:red", label=f"switches ({len(sw)})")
    if logy:
        ax.set_yscale("log")
    ax.set_ylim(bottom=bottom if logy else None, top=top)
    ax.set_ylabel("|y(t)|")
    ax.legend(loc="upper right", fontsize=7, ncol=2)
    if title:
        ax.set_title(title, fontsize=10)
    q = np.asarray(result.interval)
    axq.plot(t, q, drawstyle="steps-post", lw=1.2, color="tab:red")
    ticks = range(int(q.min()), int(q.max()) + 1) if modes is None and q.size else range(len(modes or ()))
    axq.set_yticks(list(ticks))
    if modes is not None:
        axq.set_yticklabels([f"{k}: {modes[k]}" for k in ticks], fontsize=8)
    axq.set_ylabel("interval q, mode")
    axq.set_xlabel("t")
    axq.grid(alpha=0.3)
    fig.subplots_adjust(hspace=0.08)
    return fig
