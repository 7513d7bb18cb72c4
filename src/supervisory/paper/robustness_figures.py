"""Figures of the robustness study (docs/robustness.md): PNGs drawn from its frozen results.

* :func:`lorenz_ratio_figure`: per functional, the ratio to the continuous supervisor against the
  period, one line per setting (the cell of Tables 1–2 farthest from 1), the tolerance band shaded;
* :func:`chatter_figure`: switches per second against the noise, one line per entry ratio, with
  the σ at which the rule of thumb's band width equals the band (:func:`~supervisory.paper.robustness.band_rule`);
* :func:`pendulum_robustness_figure`: peak ``|e|`` and settling time against the period and the noise.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..io.plotting import new_figure, save_png
from .reference import FUNCTIONALS

if TYPE_CHECKING:  # pragma: no cover
    from .robustness import ChatterStudy, LorenzRobustness
    from .robustness_pendulum import PendulumRobustness

__all__ = ["lorenz_ratio_figure", "chatter_figure", "pendulum_robustness_figure", "write_robustness_figures"]

_TABLE = {"table1_no_disturbance": "Table 1 (no disturbance)", "table2_disturbance_eq9": "Table 2 (disturbance (9))"}
_OBS_COLOR = {"slow": "tab:blue", "median": "tab:orange", "fast": "tab:red", "hybrid": "tab:green"}


def _worst(ratios):
    """The ratio farthest from 1 (NaN-free), or NaN."""
    vals = [r for r in ratios if not math.isnan(r)]
    return max(vals, key=lambda r: abs(r - 1.0)) if vals else math.nan


def lorenz_ratio_figure(rep: "LorenzRobustness"):
    """Ratio of each functional's median to the continuous supervisor's, against the period."""
    fig = new_figure((11.0, 3.8))
    axes = fig.subplots(1, len(FUNCTIONALS), sharex=True)
    groups = list(dict.fromkeys(c.setting.factors() for c in rep.cells))
    labels = {c.setting.factors(): c.setting.factor_label() for c in rep.cells}
    cmap = [f"C{i % 10}" for i in range(len(groups))]
    for ax, fn in zip(axes, FUNCTIONALS):
        ax.axhspan(1 - rep.tolerance, 1 + rep.tolerance, color="0.9", zorder=0)
        ax.axhline(1.0, color="0.5", lw=0.8)
        for g, col in zip(groups, cmap):
            per = sorted({c.setting.period for c in rep.cells if c.setting.factors() == g})
            ys = [_worst([c.ratio[fn] for c in rep.cells if c.setting.factors() == g and c.setting.period == p])
                  for p in per]
            ax.plot(per, ys, "o-", color=col, lw=1.2, ms=4, label=labels[g])
        ax.set_xscale("log")
        ax.set_xlabel("sample period h [s]")
        ax.set_title(f"{fn}: sampled / continuous", fontsize=9)
    axes[0].set_ylabel(f"median ratio (worst of {len(rep.continuous)} cells)")
    axes[-1].legend(fontsize=7, loc="best")
    fig.suptitle(f"Lorenz supervisory rows under sampling (ensembles of {rep.n}); shaded: ±{100 * rep.tolerance:g} %",
                 fontsize=10)
    return fig


def _noise_axis(noise):
    """x positions for the noise levels on a log axis: σ = 0 drawn one decade below the smallest σ > 0."""
    pos = [s for s in noise if s > 0]
    zero = (min(pos) / 10.0) if pos else 1e-6
    return np.array([s if s > 0 else zero for s in noise]), zero


def chatter_figure(study: "ChatterStudy"):
    """Switches per second against the noise σ, per entry ratio and table; dotted: the rule's σ."""
    fig = new_figure((5.2 * len(study.tables), 4.0))
    axes = np.atleast_1d(fig.subplots(1, len(study.tables), sharey=True))
    xs, zero = _noise_axis(study.noise)
    for ax, t in zip(axes, study.tables):
        for i, r in enumerate(study.ratios):
            col = f"C{i}"
            rate = np.array(study.rate[(t, r)], dtype=float)
            ax.plot(xs, np.maximum(rate, 1e-2), "o-", color=col, lw=1.2, ms=4,
                    label=f"r = {r:g} (band {study.band[r]:.3g})")
            ax.axvline(study.predicted[r], color=col, ls=":", lw=1.0)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(f"noise σ per component of e (σ = 0 at {zero:g})")
        ax.set_title(_TABLE.get(t, t), fontsize=9)
        ax.grid(True, which="both", lw=0.3)
    axes[0].set_ylabel("switches per second (median)")
    axes[0].legend(fontsize=7, loc="upper left")
    fig.suptitle(f"Hysteresis margin: sampled at h = {study.period:g} s; dotted: σ where the band = "
                 f"2 Φ⁻¹(1 − {study.max_rate:g}·h) σ", fontsize=10)
    return fig


def pendulum_robustness_figure(rep: "PendulumRobustness"):
    """Peak ``|e|`` and settling time against the period (no noise) and against the noise (middle period)."""
    fig = new_figure((11.0, 7.0))
    axes = fig.subplots(2, 2)
    periods = sorted({c.setting.period for c in rep.cells})
    noise = sorted({c.setting.noise for c in rep.cells})
    holds = sorted({c.setting.hold for c in rep.cells})
    mid = periods[len(periods) // 2]
    xs_n, zero = _noise_axis(noise)
    for j, (key, name) in enumerate((("peak_e", "peak |e|"), ("settle_time", "settling time [s]"))):
        for obs in dict.fromkeys(c.observer for c in rep.cells):
            for hold in holds:
                ls = "--" if hold else "-"
                lab = f"{obs}{' (held injection)' if hold else ''}"
                col = _OBS_COLOR.get(obs, "k")
                ys = [next((c.median[key] for c in rep.cells if c.observer == obs and c.setting.period == p
                            and c.setting.noise == noise[0] and c.setting.hold == hold), math.nan) for p in periods]
                axes[0, j].plot(periods, ys, "o" + ls, color=col, ms=4, lw=1.2, label=lab)
                ys = [next((c.median[key] for c in rep.cells if c.observer == obs and c.setting.period == mid
                            and c.setting.noise == s and c.setting.hold == hold), math.nan) for s in noise]
                axes[1, j].plot(xs_n, ys, "o" + ls, color=col, ms=4, lw=1.2, label=lab)
            ref = rep.continuous[obs][key]
            if math.isfinite(ref):
                axes[0, j].axhline(ref, color=_OBS_COLOR.get(obs, "k"), lw=0.6, ls=":")
        axes[0, j].set_xscale("log")
        axes[0, j].set_xlabel(f"sample period h [s] (noise σ = {noise[0]:g}); dotted: continuous")
        axes[1, j].set_xscale("log")
        axes[1, j].set_xlabel(f"noise σ (h = {mid:g} s; σ = 0 at {zero:g})")
        for ax in axes[:, j]:
            ax.set_ylabel(name)
            ax.grid(True, which="both", lw=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Pendulum observers under sampling (a never settling run is not drawn)", fontsize=10)
    return fig


def write_robustness_figures(rep, out_dir: Path) -> list[Path]:
    """Write the study's figures as PNG under ``out_dir``; returns the paths."""
    from .robustness import LorenzRobustness

    out_dir = Path(out_dir)
    written = []
    if isinstance(rep, LorenzRobustness):
        written.append(save_png(lorenz_ratio_figure(rep), out_dir / "robustness_lorenz.png"))
        if rep.chatter is not None:
            written.append(save_png(chatter_figure(rep.chatter), out_dir / "robustness_chatter.png"))
    else:
        written.append(save_png(pendulum_robustness_figure(rep), out_dir / "robustness_pendulum.png"))
    return written
