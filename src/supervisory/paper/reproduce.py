"""Reproduce the paper's case studies: the computation behind ``supervisory reproduce``.

This module computes; it never prints or plots.  :func:`reproduce_lorenz` runs
the sixteen simulations of Tables 1–2 (Section 5.2) and compares every cell
with the paper; :func:`lorenz_entry_sweep` shows how the supervisory rows
depend on the entry ratio (the paper does not give the entry levels χ);
:func:`reproduce_pendulum` runs the fixed and hybrid observers of Section 5.1.
Results are frozen dataclasses holding the numbers *and* the simulation
results needed for the figures (:mod:`supervisory.paper.figures`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from .._validate import int_at_least
from ..engine.options import check_engine
from ..errors import ConfigError
from ..core.reprs import Summarized
from ..core.result import SimulationResult
from ..core.system import SwitchedSystem
from ..io.formats import json_safe
from .reference import CHAOTIC, CONTROLLERS, FUNCTIONALS, ICS, SWITCHING, TABLES, Cell, check_names, \
    load_paper_tables, \
    relative_deviation

__all__ = [
    "DEFAULT_ENGINE",
    "DEFAULT_SWEEP_RATIOS",
    "ENSEMBLE_SIZE",
    "ENSEMBLE_ENGINE",
    "LorenzRun",
    "LorenzReproduction",
    "SweepRow",
    "EntrySweep",
    "ObserverRow",
    "PendulumReproduction",
    "control_norm",
    "reproduce_lorenz",
    "lorenz_entry_sweep",
    "reproduce_pendulum",
]

#: Engine used by the reproductions and the CLI unless told otherwise (one place to switch it).
DEFAULT_ENGINE = "scipy"

DEFAULT_SWEEP_RATIOS = (0.5, 0.8, 0.9, 0.95, 0.98, 0.99, 0.995, 0.999)
#: The switching rows are ill-conditioned: moving x0 by a few ulps moves Table 1's supervisory J_a
#: by several per cent (the supervisor chatters on Δ_1).  Their cells report the median over an
#: ensemble of this many runs from x0 and ulp-level perturbations of it (:mod:`supervisory.scale.sensitivity`),
#: which is well defined and converges with the tolerance; the nominal run's value is kept as well.
ENSEMBLE_SIZE = 64
#: The ensembles run on the compiled batch engine (64 runs cost about as much as one scipy run).
ENSEMBLE_ENGINE = "numba"
_EPS = float(np.finfo(float).eps)

# ----------------------------------------------------------------------------- helpers


def control_norm(system: SwitchedSystem, result: SimulationResult) -> np.ndarray:
    """``|u(t_k)|`` at the samples of ``result``, from the control of the active mode.

    Modes without a control contribute 0.
    """
    u = np.zeros(result.t.shape[0])
    for k, (t, x, name) in enumerate(zip(result.t, result.x, result.mode)):
        ctrl = system.modes[name].control
        if ctrl is not None:
            u[k] = float(np.linalg.norm(np.asarray(ctrl(float(t), x), dtype=float)))
    return u


def _tighter(rtol: float, atol: float, factor: float, engine: str = "scipy") -> tuple[float, float]:
    # scipy clamps rtol below 100 eps (with a warning): clamp it here and report what is really used
    rt = rtol / factor
    if engine == "scipy":
        rt = max(rt, 100 * _EPS)
    return rt, atol / factor


def _check_tol(value: float, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(name, f"must be a positive number, got {value!r}") from None
    if not (math.isfinite(v) and v > 0.0):
        raise ConfigError(name, f"must be a positive finite number, got {value!r}")
    return v


def _check_samples(n: int) -> int:
    return int_at_least(n, "n_samples", 2)


# ----------------------------------------------------------------------------- Lorenz


@dataclass(frozen=True)
class LorenzRun:
    """One Lorenz simulation: which table/controller/initial condition, its result and ``|u(t)|``."""

    table: str
    controller: str
    ic: str
    result: SimulationResult
    u_norm: np.ndarray


@dataclass(frozen=True, repr=False)
class LorenzReproduction(Summarized):  # repr / _repr_html_: paper/summaries.py
    """Tables 1–2 recomputed, compared cell by cell with the paper.

    Attributes
    ----------
    entry_ratio
        ``r`` with ``χ_q = r Δ_{q+1}`` (the paper does not give χ).
    engine, method, rtol, atol
        How the runs were integrated.
    cells
        All 48 cells (2 tables × 4 controllers × 3 functionals × 2 initial conditions).
    runs
        The 16 simulations, keyed ``(table, controller, ic)``.
    convergence
        When measured: the tolerances of the rerun and, per cell, the relative change.
    ensembles
        ``(table, controller, ic)`` → :class:`supervisory.scale.sensitivity.Ensemble` for
        the cells reported as ensemble medians (the switching rows).
    """

    entry_ratio: float
    engine: str
    method: str
    rtol: float
    atol: float
    t_final: float
    cells: tuple[Cell, ...]
    runs: Mapping[tuple[str, str, str], LorenzRun]
    convergence: Mapping[str, Any] | None = None
    ensembles: Mapping[tuple[str, str, str], Any] = field(default_factory=dict)

    def _summary(self):
        from .summaries import lorenz_summary
        return lorenz_summary(self)

    def cell(self, table: str, controller: str, functional: str, ic: str) -> Cell:
        """The cell at that position."""
        for c in self.cells:
            if (c.table, c.controller, c.functional, c.ic) == (table, controller, functional, ic):
                return c
        raise KeyError((table, controller, functional, ic))

    def _nested(self, attr: str) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for c in self.cells:
            row = out.setdefault(c.table, {}).setdefault(c.controller, {})
            row.setdefault(c.functional, [None] * len(ICS))[ICS.index(c.ic)] = getattr(c, attr)
        return out

    def values(self) -> dict[str, Any]:
        """Our values: table → controller → functional → ``[ic7, ic8]`` (the shape of ``paper_tables.json``)."""
        return self._nested("ours")

    def paper(self) -> dict[str, Any]:
        """The paper's values, same shape."""
        return self._nested("paper")

    def deviations(self) -> dict[str, Any]:
        """Relative deviations, same shape (``None`` where the paper prints 0)."""
        return self._nested("deviation")

    def sensitive(self) -> dict[str, Any]:
        """Sensitivity flags, same shape."""
        return self._nested("sensitive")

    def n_switches(self) -> dict[str, Any]:
        """Number of switches: table → controller → ``[ic7, ic8]``."""
        out: dict[str, Any] = {}
        for (table, ctrl, ic), run in self.runs.items():
            out.setdefault(table, {}).setdefault(ctrl, [0] * len(ICS))[ICS.index(ic)] = run.result.n_switches
        return out

    def worst(self, n: int = 3) -> list[Cell]:
        """The ``n`` non-chaotic cells with the largest ``|deviation|`` (paper ≠ 0)."""
        cand = [c for c in self.cells if not c.chaotic and c.deviation is not None]
        return sorted(cand, key=lambda c: -abs(c.deviation))[:n]

    def to_json(self) -> dict[str, Any]:
        """One JSON-friendly object shaped like ``paper_tables.json`` plus comparison keys."""
        vals = self.values()
        out: dict[str, Any] = {key: vals[key] for key in TABLES}
        out["column_order"] = list(ICS)
        out["paper"] = self.paper()
        out["deviation"] = self.deviations()
        out["sensitive"] = self.sensitive()
        out["chaotic"] = sorted(CHAOTIC)
        out["n_switches"] = self.n_switches()
        out["entry_ratio"] = self.entry_ratio
        out["entry_ratio_note"] = (
            "The paper does not give the entry levels chi; chi_q = entry_ratio * Delta_{q+1} (see docs/lorenz.md)."
        )
        out["within_10pct"] = all(c.ok for c in self.cells if not c.chaotic)
        out["settings"] = {"engine": self.engine, "method": self.method, "rtol": self.rtol,
                           "atol": self.atol, "T": self.t_final}
        if self.convergence is not None:
            out["convergence"] = dict(self.convergence)
        if self.ensembles:
            any_ens = next(iter(self.ensembles.values()))
            ens: dict[str, Any] = {"n": any_ens.n, "eps": any_ens.eps, "seed": any_ens.seed,
                                   "engine": any_ens.engine,
                                   "note": "sensitive cells report the median over runs from x0 and "
                                           "x0 + eps*max|x0|*N(0,1); nominal = the run from x0 itself"}
            for c in self.cells:
                if c.nominal is None:
                    continue
                row = ens.setdefault(c.table, {}).setdefault(c.controller, {})
                row.setdefault(c.functional, [None] * len(ICS))[ICS.index(c.ic)] = {
                    "median": c.ours, "nominal": c.nominal, "q10": c.band[0], "q90": c.band[1],
                    "relative_spread": c.spread}
            out["ensemble"] = ens
        return out


def _lorenz_cases(entry_ratio, tables, controllers):
    """``(table, controller, ic, system, supervisor, x0)`` for every requested run."""
    from ..cases import lorenz as L

    sups = L.lorenz_supervisors(entry_ratio)
    for table in tables:
        system = L.lorenz_system(TABLES[table])
        for ctrl in controllers:
            for ic in ICS:
                yield table, ctrl, ic, system, sups[ctrl], L.initial_state(ic)


def _lorenz_runs(entry_ratio, engine, method, rtol, atol, n_samples, tables, controllers, max_switches,
                 progress=None):
    from ..cases import lorenz as L
    from ..simulation import simulate

    runs: dict[tuple[str, str, str], LorenzRun] = {}
    for table, ctrl, ic, system, sup, x0 in _lorenz_cases(entry_ratio, tables, controllers):
        if progress is not None:
            progress(f"{table} / {ctrl} / {ic} (rtol={rtol:g})")
        res = simulate(system, sup, x0, (0.0, L.T_FINAL), engine=engine, method=method, rtol=rtol, atol=atol,
                       n_samples=n_samples, max_switches=max_switches)
        runs[(table, ctrl, ic)] = LorenzRun(table, ctrl, ic, res, control_norm(system, res))
    return runs


def _lorenz_ensembles(entry_ratio, engine, method, rtol, atol, n, tables, controllers, max_switches,
                      progress=None):
    from ..cases import lorenz as L
    from ..scale.sensitivity import perturbation_ensemble

    out = {}
    for table, ctrl, ic, system, sup, x0 in _lorenz_cases(entry_ratio, tables, controllers):
        if progress is not None:
            progress(f"{table} / {ctrl} / {ic}: ensemble of {n} (rtol={rtol:g})")
        out[(table, ctrl, ic)] = perturbation_ensemble(system, sup, x0, (0.0, L.T_FINAL), n=n, engine=engine,
                                                       method=method, rtol=rtol, atol=atol,
                                                       max_switches=max_switches)
    return out


def _relative_change(a: float, b: float) -> float:
    return abs(a - b) / abs(b) if b != 0.0 else abs(a - b)


def reproduce_lorenz(
    entry_ratio: float | None = None,
    *,
    engine: str = DEFAULT_ENGINE,
    method: str = "DOP853",
    rtol: float | None = None,
    atol: float | None = None,
    n_samples: int = 6001,
    controllers: Sequence[str] = CONTROLLERS,
    tables: Sequence[str] = tuple(TABLES),
    convergence: bool = False,
    convergence_factor: float = 100.0,
    max_switches: int = 10**6,
    ensemble: int = ENSEMBLE_SIZE,
    ensemble_engine: str = ENSEMBLE_ENGINE,
    progress: Callable[[str], None] | None = None,
) -> LorenzReproduction:
    """Recompute Tables 1–2 of the paper (Lorenz master–slave synchronization, Section 5.2).

    Parameters
    ----------
    entry_ratio
        Entry ratio ``r`` of the hysteresis supervisor (``χ_q = r Δ_{q+1}``);
        default :data:`supervisory.cases.lorenz.DEFAULT_ENTRY_RATIO`.
    engine, method
        Passed to :func:`supervisory.simulate`.
    rtol, atol
        Tolerances; default the case study's (``lorenz.RTOL``, ``lorenz.ATOL``).
    n_samples
        Samples per run (enough for the figures).
    controllers, tables
        Subsets to run (default all: 16 runs).
    convergence
        Also rerun the non-chaotic cells at tolerances ``convergence_factor``
        times tighter (on the scipy engine ``rtol`` is clamped at ``100 eps``, as
        scipy does) and record
        each cell's relative change; a switching cell changing by more than
        1e-2, or a fixed-controller cell by more than 1e-3, is marked sensitive.
        Ensemble cells compare their medians.
    max_switches
        Switch limit of each run.
    ensemble
        Size of the perturbation ensemble behind each cell of the switching
        (supervisory) rows; those cells report its median (``0`` or ``1``: report
        the nominal run instead).  See :mod:`supervisory.scale.sensitivity`.
    ensemble_engine
        Engine of the ensembles (default the compiled batch engine, whatever
        ``engine`` is).
    progress
        Called with a short description before each run (for progress displays).

    Returns
    -------
    LorenzReproduction

    Raises
    ------
    ConfigError
        Invalid entry ratio, engine, tolerances or subsets (before any run).
    """
    from ..cases import get_case, lorenz as L

    case = get_case("lorenz")
    r = case.entry_ratio if entry_ratio is None else entry_ratio
    L.lorenz_partition(r)  # validates the ratio before anything runs
    r = float(r)
    engine = check_engine(engine)
    rtol = _check_tol(case.rtol if rtol is None else rtol, "rtol")
    atol = _check_tol(case.atol if atol is None else atol, "atol")
    n_samples = _check_samples(n_samples)
    ensemble = int_at_least(ensemble, "ensemble", 0)
    ensemble_engine = check_engine(ensemble_engine)
    check_names(controllers, CONTROLLERS, "controllers", "controller")
    check_names(tables, TABLES, "tables", "table")
    paper = load_paper_tables()
    runs = _lorenz_runs(r, engine, method, rtol, atol, n_samples, tables, controllers, max_switches, progress)
    switching = [c for c in controllers if c in SWITCHING] if ensemble >= 2 else []
    ens = _lorenz_ensembles(r, ensemble_engine, method, rtol, atol, ensemble, tables, switching, max_switches,
                            progress)

    def value(runs_, ens_, table, ctrl, fn, ic):
        e = ens_.get((table, ctrl, ic))
        return e.spread[fn].median if e is not None else runs_[(table, ctrl, ic)].result.metrics[fn]

    changes: dict[tuple[str, str, str, str], float] = {}
    conv: dict[str, Any] | None = None
    if convergence:
        rt, at = _tighter(rtol, atol, convergence_factor, engine)
        # single runs only where the cell is not an ensemble median
        fixed = [c for c in controllers if c not in CHAOTIC and c not in switching]
        tight = _lorenz_runs(r, engine, method, rt, at, 2, tables, fixed, max_switches, progress)
        ert, eat = _tighter(rtol, atol, convergence_factor, ensemble_engine)
        tight_ens = _lorenz_ensembles(r, ensemble_engine, method, ert, eat, ensemble, tables, switching,
                                      max_switches, progress)
        conv = {"rtol": rt, "atol": at, "factor": convergence_factor, "change": {}}
        if switching:
            conv["ensemble_rtol"], conv["ensemble_atol"] = ert, eat
        for (table, ctrl, ic) in [*tight, *tight_ens]:
            for fn in FUNCTIONALS:
                a = value(runs, ens, table, ctrl, fn, ic)
                b = value(tight, tight_ens, table, ctrl, fn, ic)
                ch = _relative_change(a, b)
                changes[(table, ctrl, fn, ic)] = ch
                conv["change"].setdefault(table, {}).setdefault(ctrl, {}).setdefault(fn, [None] * 2)[
                    ICS.index(ic)] = ch
        conv["max_change"] = {
            "fixed": max((v for k, v in changes.items() if k[1] not in SWITCHING), default=0.0),
            "switching": max((v for k, v in changes.items() if k[1] in SWITCHING), default=0.0),
        }

    cells = []
    for table in tables:
        for ctrl in controllers:
            for fn in FUNCTIONALS:
                for ic in ICS:
                    ours = float(value(runs, ens, table, ctrl, fn, ic))
                    p = float(paper[table][ctrl][fn][ICS.index(ic)])
                    ch = changes.get((table, ctrl, fn, ic))
                    sens = ctrl in SWITCHING
                    if ch is not None:
                        sens = sens or ch > (1e-2 if ctrl in SWITCHING else 1e-3)
                    extra: dict[str, Any] = {}
                    e = ens.get((table, ctrl, ic))
                    if e is not None:
                        sp = e.spread[fn]
                        extra = {"nominal": float(runs[(table, ctrl, ic)].result.metrics[fn]),
                                 "band": (sp.q10, sp.q90), "spread": sp.relative_spread}
                    cells.append(Cell(table, ctrl, fn, ic, ours, p, relative_deviation(ours, p),
                                      ctrl in CHAOTIC, bool(sens), ch, **extra))
    return LorenzReproduction(r, engine, method, rtol, atol, float(case.t_final), tuple(cells), runs, conv, ens)


@dataclass(frozen=True)
class SweepRow:
    """The supervisory rows of Tables 1–2 at one entry ratio.

    Attributes
    ----------
    entry_ratio
    values, deviation
        table → functional → ``[ic7, ic8]`` (deviation ``None`` where the paper has 0).
    n_switches
        table → ``[ic7, ic8]``.
    max_deviation, mean_deviation
        Largest and mean ``|deviation|`` over the row's cells (paper ≠ 0).
    """

    entry_ratio: float
    values: Mapping[str, Mapping[str, list]]
    deviation: Mapping[str, Mapping[str, list]]
    n_switches: Mapping[str, list]
    max_deviation: float
    mean_deviation: float


@dataclass(frozen=True, repr=False)
class EntrySweep(Summarized):  # repr / _repr_html_: paper/summaries.py
    """How the supervisory rows change with the entry ratio (:func:`lorenz_entry_sweep`)."""

    rows: tuple[SweepRow, ...]
    paper: Mapping[str, Mapping[str, list]]
    engine: str
    rtol: float
    atol: float
    results: Mapping[tuple[float, str, str], SimulationResult] = field(default_factory=dict)

    def _summary(self):
        from .summaries import entry_sweep_summary
        return entry_sweep_summary(self)

    @property
    def ratios(self) -> tuple[float, ...]:
        return tuple(r.entry_ratio for r in self.rows)

    @property
    def best(self) -> SweepRow:
        """The row with the smallest mean ``|deviation|`` from the paper.

        (The maximal deviation is dominated by Table 2's ``J_a``, which the
        supervisor inherits from the linear mode whatever the ratio.)
        """
        return min(self.rows, key=lambda r: r.mean_deviation)

    def to_json(self) -> dict[str, Any]:
        """JSON-friendly form."""
        return {
            "entry_sweep": [
                {"entry_ratio": r.entry_ratio, **{t: r.values[t] for t in r.values},
                 "deviation": r.deviation, "n_switches": r.n_switches, "max_deviation": r.max_deviation,
                 "mean_deviation": r.mean_deviation}
                for r in self.rows
            ],
            "paper": {t: {"supervisory": v} for t, v in self.paper.items()},
            "best_entry_ratio": self.best.entry_ratio,
            "settings": {"engine": self.engine, "rtol": self.rtol, "atol": self.atol},
        }


def lorenz_entry_sweep(
    ratios: Iterable[float] = DEFAULT_SWEEP_RATIOS,
    *,
    engine: str = DEFAULT_ENGINE,
    method: str = "DOP853",
    rtol: float | None = None,
    atol: float | None = None,
    n_samples: int = 2001,
    ensemble: int = ENSEMBLE_SIZE,
    progress: Callable[[str], None] | None = None,
) -> EntrySweep:
    """Run the supervisory rows of Tables 1–2 for several entry ratios.

    Parameters
    ----------
    ratios
        Entry ratios ``r`` in ``(0, 1)``.
    engine, method, rtol, atol, n_samples, ensemble, progress
        As in :func:`reproduce_lorenz` (the values are ensemble medians unless ``ensemble < 2``).

    Returns
    -------
    EntrySweep
    """
    from ..cases import lorenz as L

    ratios = [float(r) for r in ratios]
    if not ratios:
        raise ConfigError("ratios", "needs at least one entry ratio")
    for i, r in enumerate(ratios):
        try:
            L.lorenz_partition(r)
        except ConfigError as exc:
            raise ConfigError(f"ratios[{i}]", exc.reason) from None
    paper_all = load_paper_tables()
    paper = {t: paper_all[t]["supervisory"] for t in TABLES}
    rows, results = [], {}
    for r in ratios:
        rep = reproduce_lorenz(r, engine=engine, method=method, rtol=rtol, atol=atol, n_samples=n_samples,
                               controllers=("supervisory",), ensemble=ensemble,
                               progress=None if progress is None else (lambda m, r=r: progress(f"r={r:g}: {m}")))
        values: dict[str, dict[str, list]] = {}
        dev: dict[str, dict[str, list]] = {}
        for c in rep.cells:
            values.setdefault(c.table, {}).setdefault(c.functional, [None, None])[ICS.index(c.ic)] = c.ours
            dev.setdefault(c.table, {}).setdefault(c.functional, [None, None])[ICS.index(c.ic)] = c.deviation
        nsw = {t: [rep.runs[(t, "supervisory", ic)].result.n_switches for ic in ICS] for t in TABLES}
        devs = [abs(c.deviation) for c in rep.cells if c.deviation is not None]
        rows.append(SweepRow(r, values, dev, nsw, float(max(devs)), float(np.mean(devs))))
        for (t, _, ic), run in rep.runs.items():
            results[(r, t, ic)] = run.result
        rtol_used, atol_used = rep.rtol, rep.atol
    return EntrySweep(tuple(rows), paper, engine, rtol_used, atol_used, results)


# ----------------------------------------------------------------------------- pendulum


@dataclass(frozen=True)
class ObserverRow:
    """Performance of one observer on the pendulum.

    Attributes
    ----------
    observer
        ``slow``, ``median``, ``fast`` or ``hybrid``.
    peak_e, peak_e2
        ``max |e(t)|`` and ``max |e_2(t)|`` (velocity error) over the run.
    settle_time
        Time after which ``|e|`` stays below the settle level (``inf`` if never).
    n_switches
    J_u, peak_u
        Output-injection effort ``(1/T)∫|K(y - C z)|²dt`` and its peak.
    """

    observer: str
    peak_e: float
    peak_e2: float
    settle_time: float
    n_switches: int
    J_u: float
    peak_u: float


@dataclass(frozen=True, repr=False)
class PendulumReproduction(Summarized):  # repr / _repr_html_: paper/summaries.py
    """The pendulum hybrid-observer example (Section 5.1, Fig. 2) recomputed.

    Attributes
    ----------
    rows
        One :class:`ObserverRow` per observer (slow, median, fast, hybrid).
    runs
        Observer name → :class:`SimulationResult`.
    criteria
        ``peak_ratio`` (hybrid peak |e| / slow's, required ≤ 1.1) and
        ``settle_ratio`` (hybrid settle time / fast's, required ≤ 1.3) with
        their pass flags.
    """

    entry_ratio: float
    dwell: float
    disturbed: bool
    x0: tuple[float, ...]
    e0_norm: float
    settle_level: float
    t_final: float
    engine: str
    rtol: float
    atol: float
    rows: tuple[ObserverRow, ...]
    runs: Mapping[str, SimulationResult]
    criteria: Mapping[str, Any]

    def _summary(self):
        from .summaries import pendulum_summary
        return pendulum_summary(self)

    def row(self, observer: str) -> ObserverRow:
        """The row of ``observer``."""
        for r in self.rows:
            if r.observer == observer:
                return r
        raise KeyError(observer)

    def to_json(self) -> dict[str, Any]:
        """JSON-friendly form (a never reached settle time as ``None``)."""
        return {
            "observers": {r.observer: {"peak_e": r.peak_e, "peak_e2": r.peak_e2,
                                       "settle_time": json_safe(r.settle_time), "n_switches": r.n_switches,
                                       "J_u": r.J_u, "peak_u": r.peak_u} for r in self.rows},
            "criteria": json_safe(dict(self.criteria)),
            "x0": list(self.x0),
            "e0_norm": self.e0_norm,
            "entry_ratio": self.entry_ratio,
            "dwell": self.dwell,
            "disturbed": self.disturbed,
            "settle_level": self.settle_level,
            "T": self.t_final,
            "notes": "The paper gives neither the initial condition nor the entry levels chi; "
                     "x0 and entry_ratio are our choices (see docs/pendulum.md).",
            "settings": {"engine": self.engine, "rtol": self.rtol, "atol": self.atol},
        }


def reproduce_pendulum(
    entry_ratio: float | None = None,
    *,
    dwell: float | None = None,
    disturbed: bool = True,
    x0: Sequence[float] | None = None,
    engine: str = DEFAULT_ENGINE,
    method: str = "DOP853",
    rtol: float | None = None,
    atol: float | None = None,
    n_samples: int = 20001,
    t_final: float | None = None,
    progress: Callable[[str], None] | None = None,
) -> PendulumReproduction:
    """Run the slow, median and fast observers and the hybrid (dwell-time) observer on the pendulum.

    Parameters
    ----------
    entry_ratio
        Default :data:`supervisory.cases.pendulum.DEFAULT_ENTRY_RATIO` (0.9).
    dwell
        Constant dwell time (default ``T_min = 0.01``, the paper's).
    disturbed
        Apply ``d = 0.05 sin(0.3 t)`` as in the paper (default).
    x0
        Initial ``(x1, x2, z1, z2)`` (default :data:`supervisory.cases.pendulum.X0`).
    engine, method, rtol, atol, n_samples
        Passed to :func:`supervisory.simulate` (``rtol``/``atol`` default 1e-10/1e-12).
    t_final
        Horizon (default 20 s).
    progress
        Called with the observer's name before each run.

    Returns
    -------
    PendulumReproduction
    """
    from ..cases import get_case, pendulum as Pd
    from ..simulation import simulate

    case = get_case("pendulum")
    r = float(case.entry_ratio if entry_ratio is None else entry_ratio)
    dw = case.dwell if dwell is None else dwell
    sups = Pd.pendulum_supervisors(r, dw)  # validates ratio and dwell
    engine = check_engine(engine)
    rtol = _check_tol(case.rtol if rtol is None else rtol, "rtol")
    atol = _check_tol(case.atol if atol is None else atol, "atol")
    n_samples = _check_samples(n_samples)
    T = _check_tol(case.t_final if t_final is None else t_final, "t_final")
    x0 = tuple(float(v) for v in (case.x0 if x0 is None else x0))
    system = Pd.pendulum_system(disturbed)
    rows, runs = [], {}
    for name in ("slow", "median", "fast", "hybrid"):
        if progress is not None:
            progress(name)
        res = simulate(system, sups[name], x0, (0.0, T), engine=engine, method=method, rtol=rtol, atol=atol,
                       n_samples=n_samples, settle_level=Pd.SETTLE_LEVEL)
        m = res.metrics
        peak_e = max(float(m["peak_y"]), float(np.max(res.s)))
        peak_e2 = float(np.max(np.abs(res.y[:, 1])))
        rows.append(ObserverRow(name, peak_e, peak_e2, float(m["settle_time"]), res.n_switches,
                                float(m["J_u"]), float(m["peak_u"])))
        runs[name] = res
    by = {r_.observer: r_ for r_ in rows}
    peak_ratio = by["hybrid"].peak_e / by["slow"].peak_e
    st_h, st_f = by["hybrid"].settle_time, by["fast"].settle_time
    settle_ratio = st_h / st_f if math.isfinite(st_h) and math.isfinite(st_f) and st_f > 0 else math.inf
    criteria = {"peak_ratio": peak_ratio, "peak_ok": bool(peak_ratio <= 1.1),
                "settle_ratio": settle_ratio, "settle_ok": bool(settle_ratio <= 1.3)}
    e0 = float(np.hypot(x0[0] - x0[2], x0[1] - x0[3]))
    return PendulumReproduction(r, float(dw), bool(disturbed), x0, e0, float(Pd.SETTLE_LEVEL), float(T), engine,
                                rtol, atol, tuple(rows), runs, criteria)
