"""What a computer does to the paper's results: the robustness study of sampled supervisors.

The paper's supervisors watch ``s(t) = |h(x(t))|`` continuously.  A supervisor on a computer
reads a noisy, quantized output at sample instants, its decision takes effect after a delay, and
often the control is held as well (:class:`~supervisory.SampledSupervisor`, docs/sampled.md).
This module measures how much of the paper's results survives that (docs/robustness.md):

* :func:`lorenz_robustness`: the supervisory rows of Tables 1–2 (``J_e, J_a, J_u``, switches,
  noise flips) under each sampling :class:`Setting`, as ensemble medians like the continuous
  cells, their ratio to the continuous supervisor, and per setting the largest period that
  keeps every cell within 10 %;
* :func:`chatter_study`: the hysteresis margin, switches per second against the noise and the
  entry ratio, and the rule of thumb for the band width (:func:`band_rule`);
* :func:`pendulum_robustness` (:mod:`supervisory.paper.robustness_pendulum`): the hybrid
  observer's peak ``|e|`` and settling time against the period and the noise.

Each ensemble member ``k`` starts from ``perturbed_states(x0, n)[k]`` (the continuous cells'
initial states, :mod:`supervisory.scale.sensitivity`) and draws its noise with seed ``seed + k``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .._validate import int_at_least
from ..core.reprs import Summarized
from ..engine.options import check_engine
from ..errors import ConfigError
from ..io.formats import json_safe
from .reference import FUNCTIONALS, ICS, TABLES, check_names

__all__ = [
    "Setting",
    "lorenz_settings",
    "RobustCell",
    "LorenzRobustness",
    "ChatterStudy",
    "band_rule",
    "lorenz_robustness",
    "chatter_study",
    "largest_periods",
    "crossing",
    "run_members",
    "precheck",
    "positive_number",
    "LORENZ_PERIODS",
    "LORENZ_NOISE",
    "LORENZ_QUANTIZATION",
    "CHATTER_NOISE",
    "CHATTER_RATIOS",
    "ENSEMBLE",
    "TOLERANCE",
]

#: The grids of issue 16 (docs/robustness.md).
LORENZ_PERIODS = (1e-4, 1e-3, 1e-2)
LORENZ_NOISE = (0.0, 1e-4, 1e-3, 1e-2)
LORENZ_QUANTIZATION = (0.0, 1e-3)
DELAY_PERIODS = (0, 1)  # the delay in sample periods: none, or one period
HOLDS = (False, True)
CHATTER_NOISE = (0.0, 1e-5, 3e-5, 1e-4, 3e-4, 1e-3, 3e-3, 1e-2)
CHATTER_RATIOS = (0.9, 0.95, 0.99)
CHATTER_PERIOD = 1e-3
#: Runs per cell (each its own initial-state perturbation and noise seed).
ENSEMBLE = 16
#: A cell is "within" when every functional's median is within this relative distance of the continuous one.
TOLERANCE = 0.10
SEED = 1
#: The metrics kept per run (medians per cell).
KEYS = ("J_e", "J_a", "J_u", "n_switches", "noise_flips", "n_samples", "peak_y", "peak_u", "settle_time")


@dataclass(frozen=True)
class Setting:
    """One sampled supervisor: period, noise standard deviation (per output component), quantization
    step (0: none), delay in sample periods (0 or 1 here; any ``0 <= d <= 1``) and held control."""

    period: float
    noise: float = 0.0
    quantization: float = 0.0
    delay_periods: float = 0.0
    hold: bool = False

    def __post_init__(self):
        for name in ("period", "noise", "quantization", "delay_periods"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ConfigError(f"setting.{name}", f"must be a finite number >= 0, got {v!r}")
            object.__setattr__(self, name, float(v))
        if self.period <= 0.0:
            raise ConfigError("setting.period", f"must be > 0, got {self.period:g}")
        if self.delay_periods > 1.0:
            raise ConfigError("setting.delay_periods", f"must lie in [0, 1], got {self.delay_periods:g}")
        object.__setattr__(self, "hold", bool(self.hold))

    @property
    def delay(self) -> float:
        return self.period if self.delay_periods == 1.0 else self.delay_periods * self.period

    def factors(self) -> tuple:
        """Everything but the period: the key under which :func:`largest_periods` groups settings."""
        return (self.noise, self.quantization, self.delay_periods, self.hold)

    def factor_label(self) -> str:
        parts = []
        if self.noise:
            parts.append(f"noise {self.noise:g}")
        if self.quantization:
            parts.append(f"quant {self.quantization:g}")
        if self.delay_periods:
            parts.append("delay = period" if self.delay_periods == 1.0 else f"delay {self.delay_periods:g}·period")
        if self.hold:
            parts.append("held u")
        return ", ".join(parts) or "sampled only"

    def label(self) -> str:
        return f"h={self.period:g}: {self.factor_label()}"

    def supervisor(self, inner, seed: int):
        """The :class:`~supervisory.SampledSupervisor` of this setting around ``inner``."""
        from ..core.sampled import SampledSupervisor

        return SampledSupervisor(inner, self.period, delay=self.delay, noise=self.noise or None,
                                 quantization=self.quantization or None, seed=int(seed), hold_control=self.hold)

    def to_json(self) -> dict[str, Any]:
        return {"period": self.period, "noise": self.noise, "quantization": self.quantization,
                "delay": self.delay, "delay_periods": self.delay_periods, "hold_control": self.hold}


def _grid(values, field: str, *, positive: bool = False) -> tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ConfigError(field, f"must be a list of numbers, got {values!r}") from None
    if not vals:
        raise ConfigError(field, "needs at least one value")
    for v in vals:
        if not math.isfinite(v) or v < 0.0 or (positive and v == 0.0):
            raise ConfigError(field, f"values must be finite and {'> 0' if positive else '>= 0'}, got {v:g}")
    return tuple(sorted(set(vals)))


def lorenz_settings(design: str = "oat", *, periods: Sequence[float] = LORENZ_PERIODS,
                    noise: Sequence[float] = LORENZ_NOISE, quantization: Sequence[float] = LORENZ_QUANTIZATION,
                    delays: Sequence[float] = DELAY_PERIODS, holds: Sequence[bool] = HOLDS) -> tuple[Setting, ...]:
    """The settings of the study.

    ``design="oat"`` (one factor at a time, the default): per period the sampled supervisor alone
    (the first value of every other grid) and each other value of each factor on its own.
    ``design="full"``: every combination.  Ordered by period, then as listed.
    """
    if design not in ("oat", "full"):
        raise ConfigError("design", f"must be 'oat' or 'full', got {design!r}")
    periods = _grid(periods, "periods", positive=True)
    noise = _grid(noise, "noise")
    quantization = _grid(quantization, "quantization")
    delays = _grid(delays, "delays")
    if any(d > 1.0 for d in delays):
        raise ConfigError("delays", "are in sample periods and must lie in [0, 1]")
    holds = tuple(dict.fromkeys(bool(h) for h in holds))
    if not holds:
        raise ConfigError("holds", "needs at least one value")
    out = []
    for h in periods:
        if design == "full":
            for nz, qz, dl, hd in itertools.product(noise, quantization, delays, holds):
                out.append(Setting(h, nz, qz, dl, hd))
            continue
        base = Setting(h, noise[0], quantization[0], delays[0], holds[0])
        out.append(base)
        out += [Setting(h, v, base.quantization, base.delay_periods, base.hold) for v in noise[1:]]
        out += [Setting(h, base.noise, v, base.delay_periods, base.hold) for v in quantization[1:]]
        out += [Setting(h, base.noise, base.quantization, v, base.hold) for v in delays[1:]]
        out += [Setting(h, base.noise, base.quantization, base.delay_periods, v) for v in holds[1:]]
    return tuple(out)


# ----------------------------------------------------------------------------- running


def run_members(system, inner, setting: Setting | None, x0s: np.ndarray, t_final: float, *, seed: int = SEED,
                engine: str = "numba", rtol: float, atol: float, settle_level: float | None = None,
                tick: Callable[[], None] | None = None) -> dict[str, np.ndarray]:
    """Per-member metrics of ``inner`` (``setting=None``: the continuous supervisor) from each row of ``x0s``.

    The members run on every core with the numba engine (threads), one after another with scipy's.
    Member ``k`` starts from ``x0s[k]`` and, when sampled, draws its noise with seed ``seed + k``.
    Returns metric name → values (``KEYS`` and ``status``: ``1.0`` where the run completed).
    """
    from ..core.result import Status
    from ..simulation import simulate

    def member(k):
        sup = inner if setting is None else setting.supervisor(inner, seed + k)
        return simulate(system, sup, x0s[k], (0.0, float(t_final)), engine=engine, rtol=rtol, atol=atol, n_samples=2,
                        keep_log=False, settle_level=settle_level)

    vals: dict[str, list[float]] = {k: [] for k in (*KEYS, "completed")}
    for res in _in_order(member, len(x0s), threads=engine == "numba"):
        m = res.metrics
        for key in KEYS:
            vals[key].append(float(m.get(key, 0.0 if key in ("noise_flips", "n_samples") else math.nan)))
        vals["completed"].append(1.0 if res.status == Status.COMPLETED else 0.0)
        if tick is not None:
            tick()
    return {k: np.asarray(v, dtype=float) for k, v in vals.items()}


def _in_order(fn, count: int, threads: bool):
    """``fn(0), fn(1), ...`` in this order; on every core when ``threads`` (the compiled engine releases the GIL).

    The members are independent runs (each its own supervisor and noise seed), so the numbers are those of
    the runs one by one; their results are taken in order, in this thread (the progress ticks too).
    """
    import os

    workers = min(os.cpu_count() or 1, count) if threads else 1
    if workers <= 1:
        yield from (fn(k) for k in range(count))
        return
    from concurrent.futures import ThreadPoolExecutor

    yield fn(0)  # (the first on its own: whatever compiles or loads for this system does so once, here)
    ex = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="supervisory-member")
    try:
        yield from ex.map(fn, range(1, count))
    finally:  # (Ctrl-C or an error: the members not started are dropped, those under way end first)
        ex.shutdown(wait=True, cancel_futures=True)


def precheck(system, inner, settings: Sequence[Setting], x0, t_final: float, *, engine: str, rtol: float,
             atol: float) -> None:
    """Prepare one run of every setting (no integration), so that a setting the system cannot run
    (e.g. held control on modes without a plant) is a ``ConfigError`` before any work."""
    from ..engine.problem import prepare

    for s in settings:
        prepare(system, s.supervisor(inner, SEED), x0, (0.0, float(t_final)),
                dict(rtol=rtol, atol=atol, n_samples=2, keep_log=False), engine=engine, method="DOP853")


def _median(v: np.ndarray) -> float:
    return float(np.median(v)) if v.size else math.nan


def _ratio(a: float, b: float) -> float:
    if math.isinf(a) and math.isinf(b) and (a > 0) == (b > 0):
        return 1.0  # e.g. both never settle
    if b == 0.0:
        return 1.0 if a == 0.0 else math.inf
    return a / b


class _Judged:
    """A cell judged on the functionals named by ``JUDGED``: its median ratios to the continuous run."""

    JUDGED: tuple[str, ...] = ()
    ratio: Mapping[str, float]
    incomplete: int

    def within(self, tolerance: float = TOLERANCE) -> bool:
        """Every judged functional within ``tolerance`` of the continuous run (and every run completed)."""
        return self.incomplete == 0 and all(abs(self.ratio[f] - 1.0) <= tolerance for f in self.JUDGED)


@dataclass(frozen=True)
class RobustCell(_Judged):
    """One (setting, table, initial condition) of the Lorenz study.

    ``median``: metric → ensemble median; ``ratio``: ``J_e, J_a, J_u, n_switches`` → median / the
    continuous supervisor's median; ``n``: members; ``incomplete``: members that did not complete.
    """

    setting: Setting
    table: str
    ic: str
    median: Mapping[str, float]
    ratio: Mapping[str, float]
    n: int
    incomplete: int

    JUDGED = FUNCTIONALS


def largest_periods(cells: Sequence[RobustCell], tolerance: float = TOLERANCE) -> dict[tuple, float | None]:
    """Per setting without its period (:meth:`Setting.factors`): the largest period ``p`` of the grid
    such that every cell at every period ``<= p`` is within ``tolerance`` (``None``: not even the smallest)."""
    by: dict[tuple, dict[float, bool]] = {}
    for c in cells:
        d = by.setdefault(c.setting.factors(), {})
        d[c.setting.period] = d.get(c.setting.period, True) and c.within(tolerance)
    out: dict[tuple, float | None] = {}
    for key, per in by.items():
        best = None
        for p in sorted(per):
            if not per[p]:
                break
            best = p
        out[key] = best
    return out


@dataclass(frozen=True, repr=False)
class LorenzRobustness(Summarized):
    """The supervisory rows of Tables 1–2 under sampling (:func:`lorenz_robustness`).

    Attributes
    ----------
    continuous
        ``(table, ic)`` → metric → the continuous supervisor's ensemble median.
    cells
        One :class:`RobustCell` per (setting, table, ic).
    largest
        :meth:`Setting.factors` → the largest period within :attr:`tolerance` (:func:`largest_periods`).
    chatter
        The :class:`ChatterStudy`, or ``None``.
    """

    entry_ratio: float
    engine: str
    rtol: float
    atol: float
    t_final: float
    n: int
    seed: int
    design: str
    tolerance: float
    settings: tuple[Setting, ...]
    continuous: Mapping[tuple[str, str], Mapping[str, float]]
    cells: tuple[RobustCell, ...]
    largest: Mapping[tuple, float | None]
    chatter: "ChatterStudy | None" = None

    def _summary(self):
        from ..core.reprs import Summary, value

        rows = []
        for s in dict.fromkeys(c.setting.factors() for c in self.cells):
            lab = next(c.setting.factor_label() for c in self.cells if c.setting.factors() == s)
            rows.append([lab, value(self.largest.get(s))])
        return Summary(f"LorenzRobustness: {len(self.settings)} settings × {len(self.continuous)} cells, "
                       f"{self.n} runs each", [("tolerance", f"{100 * self.tolerance:g} %"),
                                              ("engine", self.engine)],
                       ("setting", "largest period within tolerance"), rows)

    def cell(self, setting: Setting, table: str, ic: str) -> RobustCell:
        for c in self.cells:
            if c.setting == setting and c.table == table and c.ic == ic:
                return c
        raise KeyError((setting, table, ic))

    def to_json(self) -> dict[str, Any]:
        return json_safe({
            "study": "lorenz",
            "settings": {"entry_ratio": self.entry_ratio, "engine": self.engine, "rtol": self.rtol,
                         "atol": self.atol, "T": self.t_final, "ensemble": self.n, "seed": self.seed,
                         "design": self.design, "tolerance": self.tolerance},
            "continuous": [{"table": t, "ic": ic, **dict(m)} for (t, ic), m in self.continuous.items()],
            "cells": [{**c.setting.to_json(), "table": c.table, "ic": c.ic, "median": dict(c.median),
                       "ratio": dict(c.ratio), "n": c.n, "incomplete": c.incomplete,
                       "within": c.within(self.tolerance)} for c in self.cells],
            "largest_period": [{"noise": k[0], "quantization": k[1], "delay_periods": k[2], "hold_control": k[3],
                                "label": Setting(1.0, *k).factor_label(), "largest_period": v}
                               for k, v in self.largest.items()],
            "chatter": None if self.chatter is None else self.chatter.to_json(),
        }, nonfinite="string")


def positive_number(v, field: str) -> float:
    """``v`` as a float if it is a finite number ``> 0``, else a ``ConfigError`` naming ``field``."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
        raise ConfigError(field, f"must be a finite number > 0, got {v!r}")
    return float(v)


def _check_common(engine, rtol, atol, n, seed, t_final):
    """The options every study shares, checked: ``(engine, rtol, atol, ensemble, seed, t_final)``."""
    return (check_engine(engine), positive_number(rtol, "rtol"), positive_number(atol, "atol"),
            int_at_least(n, "ensemble", 1), int_at_least(seed, "seed", 0), positive_number(t_final, "t_final"))


def lorenz_robustness(
    settings: Sequence[Setting] | None = None,
    *,
    design: str | None = None,
    entry_ratio: float | None = None,
    tables: Sequence[str] = tuple(TABLES),
    ics: Sequence[str] = ICS,
    ensemble: int = ENSEMBLE,
    seed: int = SEED,
    engine: str = "numba",
    rtol: float | None = None,
    atol: float | None = None,
    t_final: float | None = None,
    tolerance: float = TOLERANCE,
    chatter: bool = False,
    chatter_options: Mapping[str, Any] | None = None,
    progress: Callable[[str], None] | None = None,
    runs_done: Callable[[int, int], None] | None = None,
) -> LorenzRobustness:
    """The supervisory rows of Tables 1–2 under each sampling setting (docs/robustness.md).

    Parameters
    ----------
    settings, design
        The settings (default :func:`lorenz_settings` of ``design``, ``"oat"`` or ``"full"``); with
        ``settings`` given, ``design`` is only the label recorded (default ``"custom"``).
    entry_ratio
        Of the hysteresis supervisor (default the case's, 0.99).
    tables, ics
        The cells (default both tables and both initial conditions).
    ensemble, seed
        Runs per cell; member ``k`` starts from the ``k``-th ulp-perturbed initial state and
        draws its noise with seed ``seed + k``.
    engine, rtol, atol, t_final
        Default the compiled engine and the case's tolerances (1e-12, 1e-14) and horizon (30).
    tolerance
        Relative distance to the continuous median that counts as "within" (default 10 %).
    chatter, chatter_options
        Also run :func:`chatter_study` (with these keyword arguments).
    progress, runs_done
        ``progress(stage)`` and ``runs_done(done, total)`` callbacks.
    """
    from ..cases import lorenz as L
    from ..scale.sensitivity import perturbed_states

    r = L.DEFAULT_ENTRY_RATIO if entry_ratio is None else entry_ratio
    inner = L.lorenz_supervisors(r)["supervisory"]  # validates the ratio
    engine, rtol, atol, n, seed, T = _check_common(engine, L.RTOL if rtol is None else rtol,
                                                   L.ATOL if atol is None else atol, ensemble, seed,
                                                   L.T_FINAL if t_final is None else t_final)
    label = design or ("oat" if settings is None else "custom")
    settings = lorenz_settings(design or "oat") if settings is None else tuple(settings)
    if not settings or not all(isinstance(s, Setting) for s in settings):
        raise ConfigError("settings", "must be a non-empty sequence of Setting")
    check_names(tables, TABLES, "tables", "table")
    check_names(ics, ICS, "ics", "initial condition")
    tolerance = positive_number(tolerance, "tolerance")
    chatter_kw = dict(chatter_options or {})
    ch_total = _chatter_runs(**chatter_kw) if chatter else 0
    systems = {t: L.lorenz_system(TABLES[t]) for t in tables}
    x0s = {ic: perturbed_states(L.initial_state(ic), n) for ic in ics}
    total = len(tables) * len(ics) * n * (1 + len(settings)) + ch_total
    done = [0]

    def tick():
        done[0] += 1
        if runs_done is not None:
            runs_done(done[0], total)

    for t in tables:
        precheck(systems[t], inner, settings, x0s[ics[0]][0], T, engine=engine, rtol=rtol, atol=atol)
    opts = dict(seed=seed, engine=engine, rtol=rtol, atol=atol, tick=tick)
    continuous: dict[tuple[str, str], dict[str, float]] = {}
    cells = []
    for t in tables:
        for ic in ics:
            if progress is not None:
                progress(f"{t} / {ic}: the continuous supervisor ({n} runs)")
            m = run_members(systems[t], inner, None, x0s[ic], T, **opts)
            continuous[(t, ic)] = {k: _median(v) for k, v in m.items() if k in KEYS}
    for s in settings:
        if progress is not None:
            progress(f"{s.label()} ({len(tables) * len(ics) * n} runs)")
        for t in tables:
            for ic in ics:
                m = run_members(systems[t], inner, s, x0s[ic], T, **opts)
                med = {k: _median(v) for k, v in m.items() if k in KEYS}
                ref = continuous[(t, ic)]
                ratio = {f: _ratio(med[f], ref[f]) for f in (*FUNCTIONALS, "n_switches")}
                cells.append(RobustCell(s, t, ic, med, ratio, n, int(np.sum(m["completed"] == 0.0))))
    study = None
    if chatter:
        study = chatter_study(**{"engine": engine, "ensemble": n, "seed": seed, "rtol": rtol, "atol": atol,
                                 "t_final": T, **chatter_kw, "progress": progress, "_tick": tick})
    return LorenzRobustness(float(r), engine, rtol, atol, T, n, seed,
                            label, float(tolerance), settings,
                            continuous, tuple(cells), largest_periods(cells, tolerance), study)


# ----------------------------------------------------------------------------- the hysteresis margin


def band_rule(sigma: float, period: float, max_rate: float = 1.0) -> float:
    """The band width ``w = 2 z σ``, ``z = Φ⁻¹(1 − N h)``, that keeps noise-driven switches at most ``N`` per second.

    While ``s`` lies inside the band ``[χ, Δ)`` a sample flips the decision when the noise on
    ``ŝ`` (about ``σ`` per sample near the threshold, the radial part of per-component noise)
    reaches the far edge: at the band's middle a probability ``Φ(−w / 2σ)`` per sample, so at
    most ``Φ(−w/2σ)/h`` switches per second.  Requiring that to be ``<= N`` gives ``w``
    (docs/robustness.md checks it against the measured rates).
    """
    from scipy.stats import norm

    p = max_rate * period
    if not 0.0 < p < 1.0:
        raise ConfigError("max_rate", f"needs 0 < max_rate·period < 1, got {p:g}")
    return 2.0 * float(norm.isf(p)) * float(sigma)


@dataclass(frozen=True)
class ChatterStudy:
    """Switches per second against the noise and the entry ratio (:func:`chatter_study`).

    ``rate[(table, ratio)]``: per noise level the median switches per second; ``flips``: the
    median noise flips (decisions the noise changed) per second; ``excess``: ``rate`` minus the
    noise-free rate (the noise-driven switches).  ``sigma_max[(table, ratio)]``: the largest
    noise level of the grid whose excess (and every smaller level's) is ``<= max_rate``;
    ``sigma_star``: where the excess crosses ``max_rate``, interpolated linearly in ``log σ``
    between that level and the next (``None`` if it never does in the grid, ``0`` if the first σ > 0
    already exceeds it); ``predicted[ratio]``: the σ at which :func:`band_rule` gives the band width.
    """

    period: float
    ic: str
    tables: tuple[str, ...]
    ratios: tuple[float, ...]
    noise: tuple[float, ...]
    n: int
    max_rate: float
    rate: Mapping[tuple[str, float], tuple[float, ...]]
    flips: Mapping[tuple[str, float], tuple[float, ...]]
    excess: Mapping[tuple[str, float], tuple[float, ...]]
    sigma_max: Mapping[tuple[str, float], float | None]
    sigma_star: Mapping[tuple[str, float], float | None]
    band: Mapping[float, float]
    predicted: Mapping[float, float]

    def to_json(self) -> dict[str, Any]:
        rows = []
        for (t, r), rate in self.rate.items():
            rows.append({"table": t, "entry_ratio": r, "band_width": self.band[r], "noise": list(self.noise),
                         "switches_per_s": list(rate), "noise_flips_per_s": list(self.flips[(t, r)]),
                         "excess_per_s": list(self.excess[(t, r)]), "sigma_max": self.sigma_max[(t, r)],
                         "sigma_star": self.sigma_star[(t, r)],
                         "sigma_predicted": self.predicted[r],
                         "band_over_sigma_star": (None if not self.sigma_star[(t, r)] else
                                                  self.band[r] / self.sigma_star[(t, r)])})
        return json_safe({"period": self.period, "ic": self.ic, "ensemble": self.n, "max_rate": self.max_rate,
                          "rule": "band width >= 2 z sigma, z = Phi^-1(1 - N h)", "rows": rows},
                         nonfinite="string")


def _chatter_runs(tables=("table1_no_disturbance", "table2_disturbance_eq9"), ratios=CHATTER_RATIOS,
                  noise=CHATTER_NOISE, ensemble=ENSEMBLE, **_ignored) -> int:
    return len(tuple(tables)) * len(tuple(ratios)) * len(tuple(noise)) * int(ensemble)


def chatter_study(
    *,
    tables: Sequence[str] = ("table1_no_disturbance", "table2_disturbance_eq9"),
    ic: str = "ic7",
    ratios: Sequence[float] = CHATTER_RATIOS,
    noise: Sequence[float] = CHATTER_NOISE,
    period: float = CHATTER_PERIOD,
    max_rate: float = 1.0,
    ensemble: int = ENSEMBLE,
    seed: int = SEED,
    engine: str = "numba",
    rtol: float | None = None,
    atol: float | None = None,
    t_final: float | None = None,
    progress: Callable[[str], None] | None = None,
    runs_done: Callable[[int, int], None] | None = None,
    _tick: Callable[[], None] | None = None,
) -> ChatterStudy:
    """Switches per second of the sampled Lorenz supervisor against the noise and the entry ratio.

    With the paper's ``χ = 0.99 Δ`` the band at ``Δ_1 = 0.1`` is 0.001 wide: noise of that size
    makes the supervisor chatter.  Per table, entry ratio and noise standard deviation (on each
    component of ``e``) the ensemble median of switches per second, of noise flips per second and
    of the noise-driven excess over the noise-free rate, with the rule of thumb (:func:`band_rule`).
    """
    from ..cases import lorenz as L
    from ..scale.sensitivity import perturbed_states

    engine, rtol, atol, n, seed, T = _check_common(engine, L.RTOL if rtol is None else rtol,
                                                   L.ATOL if atol is None else atol, ensemble, seed,
                                                   L.T_FINAL if t_final is None else t_final)
    if ic not in ICS:
        raise ConfigError("ic", f"unknown initial condition {ic!r}; choose from {list(ICS)}")
    tables = tuple(tables)
    check_names(tables, TABLES, "tables", "table")
    ratios = _grid(ratios, "ratios", positive=True)
    noise = _grid(noise, "noise")
    period = positive_number(period, "period")
    max_rate = positive_number(max_rate, "max_rate")
    delta1 = L.LEVELS[0]
    band = {r: (1.0 - r) * delta1 for r in ratios}
    predicted = {r: band[r] / band_rule(1.0, period, max_rate) for r in ratios}
    x0s = perturbed_states(L.initial_state(ic), n)
    total = _chatter_runs(tables, ratios, noise, n)
    done = [0]

    def tick():
        done[0] += 1
        if _tick is not None:
            _tick()
        if runs_done is not None:
            runs_done(done[0], total)

    rate, flips, excess, smax, sstar = {}, {}, {}, {}, {}
    for t in tables:
        system = L.lorenz_system(TABLES[t])
        for r in ratios:
            inner = L.lorenz_supervisors(r)["supervisory"]
            if progress is not None:
                progress(f"chatter: {t}, entry ratio {r:g} ({len(noise) * n} runs)")
            rs, fs, per_member = [], [], []
            for sg in noise:
                m = run_members(system, inner, Setting(period, sg), x0s, T, seed=seed, engine=engine, rtol=rtol,
                                atol=atol, tick=tick)
                per_member.append(m["n_switches"] / T)
                rs.append(_median(m["n_switches"]) / T)
                fs.append(_median(m["noise_flips"]) / T)
            base = per_member[0] if noise[0] == 0.0 else None
            ex = [(_median(pm - base) if base is not None else math.nan) for pm in per_member]
            rate[(t, r)], flips[(t, r)], excess[(t, r)] = tuple(rs), tuple(fs), tuple(ex)
            smax[(t, r)], sstar[(t, r)] = crossing(noise, ex, max_rate)
    return ChatterStudy(float(period), ic, tables, ratios, noise, n, float(max_rate), rate, flips, excess, smax,
                        sstar, band, predicted)


def crossing(noise: Sequence[float], excess: Sequence[float], limit: float) -> tuple[float | None, float | None]:
    """``(σ_max, σ*)`` of a row: the largest grid σ with every excess up to it ``<= limit``, and the
    crossing of ``limit`` interpolated linearly in ``log σ`` to the next level (``None``: never crossed;
    ``0.0``: crossed at the first σ > 0 after σ = 0)."""
    best, k = None, -1
    for i, e in enumerate(excess):
        if not (e <= limit):
            break
        best, k = noise[i], i
    if best is None or k == len(noise) - 1:
        return best, None
    lo, hi = noise[k], noise[k + 1]
    e_lo, e_hi = excess[k], excess[k + 1]
    if lo <= 0.0:
        return best, 0.0
    f = (limit - e_lo) / (e_hi - e_lo)
    return best, float(math.exp(math.log(lo) + f * (math.log(hi) - math.log(lo))))
