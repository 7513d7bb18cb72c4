"""``simulate_batch``: many runs of one system and supervisor from many initial states.

Each run is exactly the run :func:`supervisory.simulate` would do from that initial
state (same compiled kernel, same arithmetic), so a batch gives the same numbers
as the runs one by one.  With ``engine="numba"`` the runs are spread over threads
that call the compiled kernel with the GIL released; ``workers=1`` runs on one core.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from .._validate import initial_states
from ..errors import ConfigError, Interrupted
from ..core.reprs import Summarized, Summary, value
from ..core.result import STATUS_NAMES
from ..core.supervisors import Supervisor
from ..core.system import SwitchedSystem
from ..engine.assemble import METRIC_NAMES
from ..engine.options import check_engine

__all__ = ["BatchResult", "simulate_batch", "METRIC_NAMES", "parameter_groups", "progress_pieces"]



def _quantile_rows(metrics: Mapping[str, np.ndarray], ok: np.ndarray) -> list[list[str]]:
    """``[metric, q10, median, q90]`` over the completed runs (``ok``), for the reprs."""
    rows = []
    for name, v in metrics.items():
        v = np.asarray(v, dtype=float)[ok]
        v = v[np.isfinite(v)]
        q = np.quantile(v, (0.1, 0.5, 0.9)) if v.size else (math.nan,) * 3
        rows.append([name, *(value(x) for x in q)])
    return rows


@dataclass(frozen=True, repr=False)
class BatchResult(Summarized):
    """Per-run results of :func:`simulate_batch` as arrays (run index first).

    Attributes
    ----------
    x0 : ndarray, shape (R, n)
        The initial states.
    metrics : mapping of str to ndarray, shape (R,)
        ``J_e``, ``J_a``, ``J_u``, ``peak_y``, ``peak_u``, ``min_gap``,
        ``t_final`` and (when ``settle_level`` was given) ``settle_time``.
    n_switches : ndarray of int, shape (R,)
    status : ndarray of str, shape (R,)
        ``"completed"``, ``"max_switches"``, ``"non_finite"``, ``"step_size"`` or ``"blow_up"``.
    status_code : ndarray of int, shape (R,)
        Index of the status in :attr:`status_names`.
    n_steps, n_rhs : ndarray of int, shape (R,)
    initial_interval, final_interval : ndarray of int, shape (R,)
    t_span : tuple of float
    info : dict
        Engine, method, tolerances, workers and wall time.
    params : mapping of str to ndarray, shape (R,)
        The per-run parameters (``simulate_batch(..., params=...)``); empty otherwise.
    """

    x0: np.ndarray
    metrics: Mapping[str, np.ndarray]
    n_switches: np.ndarray
    status: np.ndarray
    status_code: np.ndarray
    n_steps: np.ndarray
    n_rhs: np.ndarray
    initial_interval: np.ndarray
    final_interval: np.ndarray
    t_span: tuple[float, float]
    status_names: tuple[str, ...] = STATUS_NAMES
    info: Mapping[str, Any] = field(default_factory=dict)
    params: Mapping[str, np.ndarray] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.x0.shape[0])

    def _summary(self) -> Summary:
        # repr / _repr_html_ (core/reprs.py): the status counts, switches and metric quantiles
        status = np.asarray(self.status).astype(str)
        names, counts = np.unique(status, return_counts=True)
        ok = status == "completed"
        nsw = np.asarray(self.n_switches)
        info = self.info or {}
        fields = [("runs", str(len(self))),
                  ("status", ", ".join(f"{n}: {c}" for n, c in zip(names, counts)) or "none"),
                  ("switches", f"min {nsw.min()}, median {value(np.median(nsw))}, max {nsw.max()}"
                   if nsw.size else "none"),
                  ("horizon", f"[{value(self.t_span[0])}, {value(self.t_span[1])}]")]
        eng = ", ".join(f"{k}={value(info[k])}" for k in ("engine", "method", "rtol", "atol", "workers", "wall_s")
                        if k in info)
        if eng:
            fields.append(("engine", eng))
        if self.params:
            fields.append(("params", ", ".join(self.params)))
        return Summary(f"BatchResult: {len(self)} runs, {int(ok.sum())} completed", fields,
                       ("metric (completed runs)", "q10", "median", "q90"), _quantile_rows(self.metrics, ok))

    def to_xarray(self):
        """The batch as an ``xarray.Dataset`` with dimension ``run`` (and ``state`` for ``x0``)."""
        import xarray as xr

        data = {k: ("run", np.asarray(v)) for k, v in self.metrics.items()}
        data.update(
            n_switches=("run", self.n_switches),
            status=("run", self.status.astype(str)),
            status_code=("run", self.status_code),
            n_steps=("run", self.n_steps),
            n_rhs=("run", self.n_rhs),
            initial_interval=("run", self.initial_interval),
            final_interval=("run", self.final_interval),
            x0=(("run", "state"), self.x0),
        )
        attrs = {k: (v if isinstance(v, (int, float, str)) else str(v)) for k, v in self.info.items()}
        attrs.update(t0=float(self.t_span[0]), t1=float(self.t_span[1]))
        coords = {"run": np.arange(len(self))}
        for k, v in self.params.items():  # the parameters label the runs
            coords[k if k not in data and k != "run" else f"param_{k}"] = ("run", np.asarray(v))
        return xr.Dataset(data, coords=coords, attrs=attrs)


def _workers(workers) -> int:
    n = os.cpu_count() or 1
    if workers is None:
        return n
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ConfigError("workers", f"must be a positive integer or None, got {workers!r}")
    return int(workers)


def simulate_batch(
    system,
    supervisor: Supervisor,
    x0s,
    t_span,
    *,
    params: Mapping[str, Any] | None = None,
    engine: str = "numba",
    method: str = "DOP853",
    workers: int | None = None,
    keep_log: bool = False,
    progress=None,
    **options: Any,
) -> BatchResult:
    """Simulate ``system`` under ``supervisor`` from every row of ``x0s``.

    Parameters
    ----------
    system : SwitchedSystem, or a callable ``system(**p) -> SwitchedSystem`` with ``params``
        With ``params``, a factory such as :func:`supervisory.cases.lorenz.lorenz_system`.
    supervisor : Supervisor
    x0s : array_like, shape (R, n), or shape (n,) with ``params``
        Initial states, one run per row (one state for every run when 1-D).
    t_span : (float, float)
    params : mapping of str to sequence of length R, optional
        Per-run parameters: run ``r`` simulates ``system(**{k: v[r] for k, v in params.items()})``.
        Runs with equal parameters share one system, built once and run as one batch; with the
        numba engine each distinct set compiles its functions once (cached on disk when their
        closures hold plain values).  The values label the runs in :attr:`BatchResult.params`
        and :meth:`BatchResult.to_xarray`.
    engine : {"numba", "scipy"}
        ``"numba"`` runs the compiled kernel on threads with the GIL released;
        ``"scipy"`` runs :func:`supervisory.simulate` one by one (slow, for checks).
    method : str
        ``"DOP853"``, ``"DOPRI5"`` or ``"expm"`` (numba; ``"expm"``: a linear family's exact propagators), any
        scipy method (scipy).
    workers : int, optional
        Number of threads (default: all cores); ``1`` runs on one core.
    keep_log : bool
        Accepted for symmetry with :func:`supervisory.simulate`; a batch keeps
        only per-run metrics, switch counts and statuses (memory flat in the
        number of switches) whatever its value.
    progress : callable, optional
        Called as ``progress(done, total)`` (runs) once before the first run and then as the runs
        finish.  With it the runs are handed to the engine in pieces (:func:`progress_pieces`),
        which changes nothing in the numbers: every run is computed alone, from its own state.
    **options
        Any option of :func:`supervisory.simulate` (``rtol``, ``atol``,
        ``max_switches``, ``settle_level``, …).

    Returns
    -------
    BatchResult

    Raises
    ------
    ConfigError
        Invalid input (checked on the first initial state of every system and the shapes of
        ``x0s`` and ``params``), before any run starts.
    """
    if progress is not None and not callable(progress):
        raise ConfigError("progress", "must be callable or None")
    if params is None:
        return _batch(system, supervisor, x0s, t_span, engine, method, workers, options, progress)
    cols, X, groups = parameter_groups(system, params, x0s)
    for sysg, idx in groups:  # every system is validated (and compiled) before any run starts
        _check(sysg, supervisor, X[idx[0]], t_span, engine, method, workers, options)
    parts, done = [], 0
    for sysg, idx in groups:
        sub = None if progress is None else (lambda d, _t, done=done: progress(done + d, X.shape[0]))
        parts.append((idx, _batch(sysg, supervisor, X[idx], t_span, engine, method, workers, options, sub)))
        done += len(idx)
    return _merge(parts, X, cols)


def progress_pieces(runs: int, workers: int, target: int = 100) -> list[slice]:
    """The pieces a batch with ``progress`` is run in: about ``target`` of them, each of at least ``4·workers`` runs.

    (Pieces of several runs per thread keep the threads busy; a run's numbers do not depend on
    its piece.)
    """
    size = max(4 * int(workers), -(-int(runs) // int(target)), 1)
    return [slice(a, min(runs, a + size)) for a in range(0, runs, size)]


def _concat(parts: list) -> Any:
    """The columns of the pieces of one batch, joined in run order (read-only, like an engine's)."""
    from ..engine.assemble import BatchColumns

    if len(parts) == 1:
        return parts[0]

    def cat(vs):
        v = np.concatenate(vs)
        v.setflags(write=False)
        return v

    return BatchColumns(
        metrics={k: cat([p.metrics[k] for p in parts]) for k in parts[0].metrics},
        **{f: cat([getattr(p, f) for p in parts]) for f in ("n_switches", "status_code", "n_steps", "n_rhs",
                                                            "initial_interval", "final_interval")},
        info=dict(parts[0].info))


def parameter_groups(factory, params, x0s) -> tuple[dict[str, list], np.ndarray, list]:
    """Validate per-run ``params`` for a system ``factory`` and group the runs by their parameters.

    Returns ``(columns, X, groups)``: the parameters as columns of plain values, the initial
    states as an ``(R, n)`` array (a 1-D ``x0s`` repeated), and ``[(system, run_indices), ...]``
    with every distinct parameter set's system built once, in order of first appearance.
    Raises :class:`ConfigError` (``system``, ``params``, ``params[name]``, ``x0s``, or the
    factory's own).
    """
    if isinstance(factory, SwitchedSystem) or not callable(factory):
        raise ConfigError("system", "with params, pass a factory system(**params) -> SwitchedSystem "
                                    "(e.g. supervisory.cases.lorenz.lorenz_system)")
    cols = _param_columns(params)
    R = len(next(iter(cols.values())))
    try:
        X = np.asarray(x0s, dtype=float)
    except (TypeError, ValueError):
        X = x0s  # initial_states names the field
    if isinstance(X, np.ndarray) and X.ndim == 1:
        X = np.tile(X, (R, 1))
    X = initial_states(X, None)
    if X.shape[0] != R:
        raise ConfigError("x0s", f"has {X.shape[0]} rows but params have {R} runs")
    index: dict[tuple, list[int]] = {}
    for r in range(R):
        index.setdefault(tuple(cols[k][r] for k in cols), []).append(r)
    groups = []
    for key, idx in index.items():
        p = dict(zip(cols, key))
        try:
            sysg = factory(**p)
        except ConfigError:
            raise
        except Exception as exc:
            raise ConfigError("params", f"system(**{p}) raised {type(exc).__name__}: {exc}") from exc
        if not isinstance(sysg, SwitchedSystem):
            raise ConfigError("system", f"system(**{p}) must return a SwitchedSystem, got {type(sysg).__name__}")
        if sysg.n_state != X.shape[1]:
            raise ConfigError("x0s", f"must have shape (runs, {sysg.n_state}), got {X.shape}")
        groups.append((sysg, np.array(idx)))
    return cols, X, groups


def _check(system, supervisor, x0, t_span, engine, method, workers, options) -> None:
    """Everything :func:`_batch` validates, and the numba compile, without running (raises :class:`ConfigError`)."""
    from ..engine import engine_module
    from ..engine.problem import prepare

    check_engine(engine)
    _workers(workers)
    P = prepare(system, supervisor, x0, t_span, {**options, "keep_log": False, "n_samples": 0}, engine=engine,
                method=method)
    engine_module(engine).check(P)


def _param_columns(params) -> dict[str, list]:
    """``params`` as equal-length columns of plain hashable values (or :class:`ConfigError`)."""
    if not isinstance(params, Mapping) or not params:
        raise ConfigError("params", "must be a non-empty mapping name -> sequence of values (one per run)")
    cols: dict[str, list] = {}
    for k, v in params.items():
        if not isinstance(k, str) or not k.isidentifier():
            raise ConfigError("params", f"names must be identifiers, got {k!r}")
        if isinstance(v, (str, bytes)) or not hasattr(v, "__len__"):
            raise ConfigError(f"params[{k!r}]", f"must be a sequence of values, one per run, got {v!r}")
        vals = [x.item() if isinstance(x, np.generic) else x for x in (v.tolist() if isinstance(v, np.ndarray) else v)]
        for x in vals:
            try:
                hash(x)
            except TypeError:
                raise ConfigError(f"params[{k!r}]", f"values must be plain numbers, flags or names, got {x!r}") from None
        cols[k] = vals
    lens = {k: len(v) for k, v in cols.items()}
    if len(set(lens.values())) != 1 or 0 in lens.values():
        raise ConfigError("params", f"every parameter needs one value per run (at least one run); lengths {lens}")
    return cols


def _merge(parts, X, cols) -> BatchResult:
    """The batches of the parameter groups, back in run order."""
    R = X.shape[0]
    first = parts[0][1]
    mets = {k: np.empty(R) for k in first.metrics}
    out = {f: np.empty(R, np.int64) for f in ("n_switches", "status_code", "n_steps", "n_rhs", "initial_interval",
                                               "final_interval")}
    status = np.empty(R, dtype=object)
    for idx, b in parts:
        for k in mets:
            mets[k][idx] = b.metrics[k]
        for f in out:
            out[f][idx] = getattr(b, f)
        status[idx] = b.status
    for v in mets.values():
        v.setflags(write=False)
    info = {**first.info, "runs": R, "systems": len(parts), "wall_s": sum(b.info["wall_s"] for _, b in parts)}
    return BatchResult(x0=X.copy(), metrics=mets, status=status, t_span=first.t_span, status_names=first.status_names,
                       info=info, params={k: np.asarray(v) for k, v in cols.items()}, **out)


def _batch(system, supervisor, x0s, t_span, engine, method, workers, options, progress=None) -> BatchResult:
    """One system: every row of ``x0s`` (the body of :func:`simulate_batch`)."""
    import time

    from ..engine import engine_module
    from ..engine.problem import prepare

    X = initial_states(x0s, system.n_state if isinstance(system, SwitchedSystem) else None)
    check_engine(engine)
    nw = _workers(workers)
    P = prepare(system, supervisor, X[0], t_span, {**options, "keep_log": False, "n_samples": 0}, engine=engine,
                method=method)
    t_start = time.perf_counter()
    eng = engine_module(engine)
    if progress is None:
        cols = eng.run_batch(P, X, nw)
    else:
        parts = []
        try:
            progress(0, X.shape[0])
            for sl in progress_pieces(X.shape[0], nw):
                parts.append(eng.run_batch(P, X[sl], nw))
                progress(sl.stop, X.shape[0])
        except KeyboardInterrupt:  # (in a piece, or between two: the whole batch stopped, as without progress)
            raise Interrupted(f"interrupted: the batch of {X.shape[0]} runs stopped") from None
        cols = _concat(parts)
    wall = time.perf_counter() - t_start
    for v in cols.metrics.values():
        v.setflags(write=False)
    status = np.array([STATUS_NAMES[c] for c in cols.status_code], dtype=object)
    R = X.shape[0]
    return BatchResult(
        x0=X.copy(), metrics=dict(cols.metrics), n_switches=cols.n_switches, status=status,
        status_code=cols.status_code, n_steps=cols.n_steps, n_rhs=cols.n_rhs, initial_interval=cols.initial_interval,
        final_interval=cols.final_interval, t_span=(P.t0, P.t1), status_names=STATUS_NAMES,
        info={**cols.info, "rtol": float(np.min(P.options.rtol)), "atol": float(np.min(P.options.atol)),
              "wall_s": wall, "runs": R},
    )
