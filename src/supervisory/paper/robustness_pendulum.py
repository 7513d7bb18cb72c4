"""The pendulum hybrid observer on a computer: peak ``|e|`` and settling time against period and noise.

Part of the robustness study (docs/robustness.md, :mod:`supervisory.paper.robustness`): the
hybrid (dwell-time) observer of Section 5.1 and the fixed slow and fast observers under the same
sampling.  Without held control sampling only changes *when the hybrid observer switches*: a fixed
observer never switches, so its rows equal the continuous ones (they are computed all the same).
With held control the output injection ``K (y − C z)`` is sampled and held too, as a digital
observer applies its correction, and the fixed observers change as well.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from ..core.reprs import Summarized
from ..errors import ConfigError
from ..io.formats import json_safe
from .reference import check_names
from .robustness import SEED, Setting, TOLERANCE, _Judged, _check_common, _grid, _median, _ratio, \
    largest_periods, positive_number, precheck, run_members

__all__ = ["PENDULUM_PERIODS", "PENDULUM_NOISE", "PENDULUM_OBSERVERS", "PendulumCell", "PendulumRobustness",
           "pendulum_robustness"]

PENDULUM_PERIODS = (1e-3, 1e-2, 5e-2, 1e-1, 1.5e-1)  # the fast observer's held injection is stable iff h < 2/k1 = 0.2 s
PENDULUM_NOISE = (0.0, 1e-3, 1e-2, 1e-1)
PENDULUM_OBSERVERS = ("slow", "fast", "hybrid")
ENSEMBLE = 16
#: The observer's functionals of the study.
PENDULUM_FUNCTIONALS = ("peak_e", "settle_time")


@dataclass(frozen=True)
class PendulumCell(_Judged):
    """One (observer, setting): medians of ``peak_e`` (peak ``|e|``), ``settle_time``, ``n_switches``,
    ``noise_flips``, ``J_u``; ``ratio`` of ``peak_e`` and ``settle_time`` to the continuous observer's."""

    observer: str
    setting: Setting
    median: Mapping[str, float]
    ratio: Mapping[str, float]
    n: int
    incomplete: int

    JUDGED = PENDULUM_FUNCTIONALS


@dataclass(frozen=True, repr=False)
class PendulumRobustness(Summarized):
    """The pendulum observers under sampling (:func:`pendulum_robustness`).

    ``continuous``: observer → medians of the continuous run; ``cells``: one :class:`PendulumCell`
    per (observer, setting); ``largest``: ``(observer, factors)`` → the largest period whose cells
    (and every smaller period's) keep peak ``|e|`` and the settling time within :attr:`tolerance`.
    """

    entry_ratio: float
    engine: str
    rtol: float
    atol: float
    t_final: float
    n: int
    seed: int
    tolerance: float
    x0: tuple[float, ...]
    settle_level: float
    continuous: Mapping[str, Mapping[str, float]]
    cells: tuple[PendulumCell, ...]
    largest: Mapping[tuple, float | None]

    def _summary(self):
        from ..core.reprs import Summary, value

        rows = [[obs, Setting(1.0, *k).factor_label(), value(v)] for (obs, k), v in self.largest.items()]
        return Summary(f"PendulumRobustness: {len(self.cells)} cells, up to {self.n} runs each",
                       [("tolerance", f"{100 * self.tolerance:g} %"), ("engine", self.engine)],
                       ("observer", "setting", "largest period within tolerance"), rows)

    def to_json(self) -> dict[str, Any]:
        return json_safe({
            "study": "pendulum",
            "settings": {"entry_ratio": self.entry_ratio, "engine": self.engine, "rtol": self.rtol,
                         "atol": self.atol, "T": self.t_final, "ensemble": self.n, "seed": self.seed,
                         "tolerance": self.tolerance, "x0": list(self.x0), "settle_level": self.settle_level},
            "continuous": [{"observer": o, **dict(m)} for o, m in self.continuous.items()],
            "cells": [{"observer": c.observer, **c.setting.to_json(), "median": dict(c.median),
                       "ratio": dict(c.ratio), "n": c.n, "incomplete": c.incomplete,
                       "within": c.within(self.tolerance)} for c in self.cells],
            "largest_period": [{"observer": o, "noise": k[0], "quantization": k[1], "delay_periods": k[2],
                                "hold_control": k[3], "label": Setting(1.0, *k).factor_label(),
                                "largest_period": v} for (o, k), v in self.largest.items()],
        }, nonfinite="string")


def _medians(m: Mapping[str, np.ndarray]) -> dict[str, float]:
    out = {"peak_e": _median(m["peak_y"]), "settle_time": _median(m["settle_time"]),
           "n_switches": _median(m["n_switches"]), "noise_flips": _median(m["noise_flips"]),
           "J_u": _median(m["J_u"]), "peak_u": _median(m["peak_u"])}
    return out


def pendulum_robustness(
    *,
    periods: Sequence[float] = PENDULUM_PERIODS,
    noise: Sequence[float] = PENDULUM_NOISE,
    holds: Sequence[bool] = (False, True),
    observers: Sequence[str] = PENDULUM_OBSERVERS,
    ensemble: int = ENSEMBLE,
    seed: int = SEED,
    engine: str = "numba",
    rtol: float | None = None,
    atol: float | None = None,
    t_final: float | None = None,
    tolerance: float = TOLERANCE,
    progress: Callable[[str], None] | None = None,
    runs_done: Callable[[int, int], None] | None = None,
) -> PendulumRobustness:
    """The pendulum observers (Section 5.1) under every (period, noise, held control) of the grids.

    A cell whose runs cannot differ (no noise, or a fixed observer, whose decisions never depend
    on the measurement) is one run; the others are the median of ``ensemble`` runs with noise seeds
    ``seed + k`` from the case's initial state (the pendulum is not chaotic).
    """
    from ..cases import get_case, pendulum as Pd

    case = get_case("pendulum")
    engine, rtol, atol, n, seed, T = _check_common(engine, case.rtol if rtol is None else rtol,
                                                   case.atol if atol is None else atol, ensemble, seed,
                                                   case.t_final if t_final is None else t_final)
    periods = _grid(periods, "periods", positive=True)
    noise = _grid(noise, "noise")
    holds = tuple(dict.fromkeys(bool(h) for h in holds))
    if not holds:
        raise ConfigError("holds", "needs at least one value")
    observers = tuple(observers)
    check_names(observers, ("slow", "median", "fast", "hybrid"), "observers", "observer")
    if not observers:
        raise ConfigError("observers", "needs at least one observer")
    tolerance = positive_number(tolerance, "tolerance")
    sups = Pd.pendulum_supervisors(case.entry_ratio, case.dwell)
    system = Pd.pendulum_system(True)
    x0 = np.asarray(case.x0, dtype=float)
    settings = [Setting(h, nz, 0.0, 0.0, hd) for h in periods for nz in noise for hd in holds]

    def members(obs, s):
        return 1 if (s is None or s.noise == 0.0 or obs != "hybrid") else n

    total = sum(members(o, None) for o in observers) + sum(members(o, s) for o in observers for s in settings)
    done = [0]

    def tick():
        done[0] += 1
        if runs_done is not None:
            runs_done(done[0], total)

    for o in observers:
        precheck(system, sups[o], settings, x0, T, engine=engine, rtol=rtol, atol=atol)
    opts = dict(seed=seed, engine=engine, rtol=rtol, atol=atol, settle_level=Pd.SETTLE_LEVEL, tick=tick)
    continuous = {}
    for o in observers:
        if progress is not None:
            progress(f"{o}: continuous")
        continuous[o] = _medians(run_members(system, sups[o], None, x0[None, :], T, **opts))
    cells = []
    for o in observers:
        for s in settings:
            if progress is not None:
                progress(f"{o}: {s.label()}")
            k = members(o, s)
            m = run_members(system, sups[o], s, np.repeat(x0[None, :], k, axis=0), T, **opts)
            med = _medians(m)
            ref = continuous[o]
            ratio = {f: _ratio(med[f], ref[f]) for f in PENDULUM_FUNCTIONALS}
            cells.append(PendulumCell(o, s, med, ratio, k, int(np.sum(m["completed"] == 0.0))))
    largest = {}
    for o in observers:
        for key, v in largest_periods([c for c in cells if c.observer == o], tolerance).items():
            largest[(o, key)] = v
    return PendulumRobustness(float(case.entry_ratio), engine, rtol, atol, T, n, seed, float(tolerance),
                              tuple(float(v) for v in x0), float(Pd.SETTLE_LEVEL), continuous, tuple(cells), largest)
