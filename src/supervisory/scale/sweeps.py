"""``sweep``: many runs in chunks, locally or on a Dask cluster, into a resumable Zarr store.

A sweep runs one system from many initial states under one or several supervisors
(for example the same partition with different entry ratios).  The runs are cut into
chunks; each chunk is one :func:`supervisory.simulate_batch` call, so every run gives
exactly the numbers of :func:`supervisory.simulate` from that initial state.

* ``client=None``: the chunks run one after the other in this process, each on all
  cores (``workers``).
* ``client=`` a ``dask.distributed.Client``: the chunks are submitted to the cluster
  (an existing scheduler, a ``LocalCluster``, or many machines) and the results are
  written as they arrive.  The system and supervisor travel to the workers by
  pickling (cloudpickle); each worker compiles (or loads from its disk cache) the
  numba kernels once.
* ``store=`` a path: the results go to a Zarr store, chunk by chunk, with a
  ``done`` flag and a SHA-256 checksum per chunk.  A sweep that is interrupted and
  called again with the same store runs only the chunks not yet done, and those whose
  values no longer match their checksum.  A store written by a different sweep (other
  initial states, supervisors, horizon, options, or functions: their fingerprints,
  :mod:`supervisory.core.fingerprint`) is refused.  The store is created atomically (in a
  temporary sibling directory, then renamed) and has one writer at a time (the lock
  file ``<store>.lock``); all of this is :mod:`supervisory.scale.store`.

The result is a :class:`SweepResult` holding an ``xarray.Dataset`` with dimensions
``supervisor`` and ``run``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from .._validate import initial_states, int_at_least
from .batch import METRIC_NAMES, _workers, check_engine, parameter_groups
from .store import DTYPES, INT_FIELDS, RESULT_FIELDS, data_key, open_store
from ..errors import ConfigError
from ..core.reprs import Summarized, Summary, value
from ..core.result import STATUS_NAMES
from ..core.supervisors import Supervisor
from ..core.system import SwitchedSystem

__all__ = ["SweepResult", "sweep"]


@dataclass(frozen=True, repr=False)
class SweepResult(Summarized):
    """The results of :func:`sweep`.

    Attributes
    ----------
    dataset : xarray.Dataset
        Dimensions ``supervisor`` and ``run`` (``state`` for ``x0``): the metrics
        (``J_e``, ``J_a``, ``J_u``, ``peak_y``, ``peak_u``, ``min_gap``,
        ``t_final``), ``n_switches``, ``status`` (str), ``status_code``,
        ``n_steps``, ``n_rhs``, ``initial_interval``, ``final_interval``, ``x0``.
    chunks_run, chunks_skipped : int
        Chunks computed by this call (``recomputed`` among them), and chunks found done (and
        intact) in the store.
    store : str or None
        The Zarr store, if any.
    info : dict
        Engine, chunk size, scheduler, wall time; with a store also ``identity`` (how the
        store knows its functions: ``"fingerprint"``, ``"key"`` or ``"none"``) and ``resume``.
    recomputed : tuple of (str, int)
        ``(supervisor, chunk)`` pairs the store flagged done whose values were missing,
        unreadable or did not match their checksum: computed again by this call.
    """

    dataset: Any
    chunks_run: int
    chunks_skipped: int
    store: str | None = None
    info: Mapping[str, Any] = field(default_factory=dict)
    recomputed: tuple[tuple[str, int], ...] = ()

    @property
    def n_recomputed(self) -> int:
        """Number of damaged chunks computed again (``len(recomputed)``)."""
        return len(self.recomputed)

    def _summary(self) -> Summary:
        # repr / _repr_html_ (core/reprs.py): the per-supervisor summary (median and 10-90 % of the metrics)
        ds = self.dataset
        rows, short = [], []
        mets = ("J_e", "J_a", "J_u", "n_switches")
        for name, row in self.summary().items():
            done = str(row["status"].get("completed", 0))
            rows.append([name, str(row["runs"]), done,
                         *(f"{value(row[m][0.5])} [{value(row[m][0.1])}, {value(row[m][0.9])}]" for m in mets)])
            short.append([name, done, *(value(row[m][0.5]) for m in mets)])
        info = self.info or {}
        fields = [("runs", f"{ds.sizes['run']} per supervisor, {len(self.supervisors)} supervisors"),
                  ("horizon", f"[{value(ds.attrs.get('t0'))}, {value(ds.attrs.get('t1'))}]"),
                  ("chunks", f"{self.chunks_run} run, {self.chunks_skipped} resumed, {self.n_recomputed} recomputed"),
                  ("engine", ", ".join(f"{k}={value(info[k])}" for k in ("engine", "method", "scheduler", "wall_s")
                                       if k in info))]
        if self.store:
            fields.append(("store", self.store))
        return Summary(f"SweepResult: {ds.sizes['run']} runs x {len(self.supervisors)} supervisors", fields,
                       ("supervisor", "runs", "completed", "J_e median [q10, q90]", "J_a", "J_u", "switches"), rows,
                       ["medians over the completed runs (the 10-90 % band: summary(), or the HTML repr)"],
                       ("supervisor", "completed", "J_e", "J_a", "J_u", "switches"), short)

    @property
    def supervisors(self) -> tuple[str, ...]:
        """The supervisor names (the ``supervisor`` coordinate)."""
        return tuple(str(v) for v in self.dataset["supervisor"].values)

    def plot(self, metric: str = "J_e", ax=None, *, bins: int = 40, log: bool = True):
        """Histograms of ``metric`` over the completed runs, one per supervisor (matplotlib imported here only).

        Returns the axes.
        """
        from ..io.plotting import plot_sweep

        return plot_sweep(self, metric, ax=ax, bins=bins, log=log)

    def summary(self, metrics=("J_e", "J_a", "J_u", "n_switches"), quantiles=(0.1, 0.5, 0.9)) -> dict:
        """Per supervisor: quantiles of the given metrics over the completed runs, and the status counts.

        Returns ``{supervisor: {"runs": R, "status": {name: count}, metric: {q: value}}}``.
        """
        ds = self.dataset
        out: dict[str, Any] = {}
        for k, name in enumerate(self.supervisors):
            code = np.asarray(ds["status_code"].values[k])
            ok = code == 0
            row: dict[str, Any] = {"runs": int(code.shape[0]),
                                   "status": {STATUS_NAMES[c]: int(np.sum(code == c)) for c in np.unique(code)}}
            for m in metrics:
                v = np.asarray(ds[m].values[k], dtype=float)[ok]
                row[m] = {float(q): (float(np.quantile(v, q)) if v.size else math.nan) for q in quantiles}
            out[name] = row
        return out


def _supervisor_map(supervisor) -> dict[str, Supervisor]:
    if isinstance(supervisor, Supervisor):
        return {"supervisor": supervisor}
    if isinstance(supervisor, Mapping):
        if not supervisor:
            raise ConfigError("supervisor", "the mapping of supervisors is empty")
        out = {}
        for k, v in supervisor.items():
            if not isinstance(k, str) or not k:
                raise ConfigError("supervisor", f"keys must be non-empty strings, got {k!r}")
            if not isinstance(v, Supervisor):
                raise ConfigError(f"supervisor[{k!r}]", f"must be a supervisor, got {type(v).__name__}")
            out[k] = v
        return out
    raise ConfigError("supervisor", f"must be a supervisor or a mapping name -> supervisor, got "
                                    f"{type(supervisor).__name__}")


# ----------------------------------------------------------------------------- the chunks


def _run_chunk(system, supervisor, X, t_span, engine, method, workers, options, params=None) -> dict:
    """One chunk: a :func:`simulate_batch` call, returned as plain arrays (what travels back from a worker)."""
    from .batch import simulate_batch

    b = simulate_batch(system, supervisor, X, t_span, params=params, engine=engine, method=method, workers=workers,
                       **options)
    out = {k: np.asarray(b.metrics[k], dtype=float) for k in METRIC_NAMES}
    out.update(n_switches=b.n_switches, status_code=b.status_code, n_steps=b.n_steps, n_rhs=b.n_rhs,
               initial_interval=b.initial_interval, final_interval=b.final_interval)
    return {k: np.asarray(v) for k, v in out.items()}


def _empty_dataset(names, X, t_span, key, chunk, n_chunks, params=None):
    import xarray as xr

    S, R = len(names), X.shape[0]
    data = {k: (("supervisor", "run"), np.full((S, R), np.nan)) for k in METRIC_NAMES}
    data.update({k: (("supervisor", "run"), np.full((S, R), -1, np.int64)) for k in INT_FIELDS})
    data["x0"] = (("run", "state"), X)
    data["done"] = (("supervisor", "chunk"), np.zeros((S, n_chunks), bool))
    attrs = dict(sweep_key=key, t0=float(t_span[0]), t1=float(t_span[1]), chunk=int(chunk))
    coords = {"supervisor": np.array(list(names), dtype=object), "run": np.arange(R)}
    for k, v in (params or {}).items():  # the per-run parameters label the runs
        coords[k if k not in data and k not in coords else f"param_{k}"] = ("run", np.asarray(v))
    return xr.Dataset(data, coords=coords, attrs=attrs)


def sweep(
    system,
    supervisor,
    x0s,
    t_span,
    *,
    params=None,
    chunk: int = 256,
    store: str | None = None,
    resume: bool | str = True,
    key: str | None = None,
    client=None,
    engine: str = "numba",
    method: str = "DOP853",
    workers: int | None = None,
    progress=None,
    **options: Any,
) -> SweepResult:
    """Run ``system`` from every row of ``x0s`` under each supervisor, in chunks, optionally on Dask.

    Parameters
    ----------
    system : SwitchedSystem, or a factory ``system(**p) -> SwitchedSystem`` with ``params``
    supervisor : Supervisor or mapping of str to Supervisor
        One supervisor, or several by name (a partition design compared across entry
        ratios, a fixed mode against the supervisor, ...): the dimension ``supervisor``.
    x0s : array_like, shape (R, n), or shape (n,) with ``params``
        Initial states (one for every run when 1-D).
    t_span : (float, float)
    params : mapping of str to sequence of length R, optional
        Per-run parameters, as for :func:`supervisory.simulate_batch`: run ``r`` simulates
        ``system(**{k: v[r]})``.  They become coordinates of the dimension ``run``.
    chunk : int
        Runs per chunk (default 256): the unit of work sent to a worker and of the store.
    store : str, optional
        Path of a Zarr store (a directory).  Results are written chunk by chunk; a call
        with an existing store of the same sweep runs only the chunks not yet done (and the
        chunks whose values no longer match their checksum).  While a sweep writes it, the
        store is locked (``<store>.lock``): a second sweep on it is refused
        (:class:`~supervisory.scale.store.StoreLocked`).
    resume : True, False or "force"
        What to do with an existing ``store``.  ``True`` (default): resume it if it holds this
        sweep, i.e. the same initial states, options, supervisors and the same fingerprints of
        the functions (:mod:`supervisory.core.fingerprint`), or the same ``key``; refuse it otherwise.
        ``False``: refuse an existing store.  ``"force"``: resume it even when the functions
        differ or have no fingerprint; the initial states, horizon, options, names and chunk
        size are still checked.  Whether the stored numbers are still right is then the
        caller's responsibility.
    key : str, optional
        Your own identity of the functions of the sweep (for example a version string of
        your model), recorded in a new store and required to resume it, instead of the
        fingerprints of the system and supervisors.  Use it when they have no stable
        fingerprint; changing the model without changing the key is your responsibility.
    client : dask.distributed.Client, optional
        Run the chunks on this cluster.  Default: in this process, one chunk at a time.
    engine, method, workers, **options
        As for :func:`supervisory.simulate_batch` (``workers``: threads per chunk;
        default all cores locally, 1 on a Dask worker).
    progress : callable, optional
        Called as ``progress(done, total)`` (chunks, over all supervisors) once before the first
        chunk, with the chunks resumed from ``store`` counted as done, and after every chunk
        (locally and on Dask, as the chunks arrive).

    Returns
    -------
    SweepResult

    Raises
    ------
    ConfigError
        For any invalid input (named field), before any run starts; when ``store`` holds a
        different sweep, is damaged beyond its chunks, or cannot be compared (functions
        without a fingerprint: pass ``key`` or ``resume="force"``).
    supervisory.scale.store.StoreLocked
        (a ``ConfigError``) another process is writing ``store``.
    """
    from ..engine.problem import prepare

    sups = _supervisor_map(supervisor)
    if params is None:
        if not isinstance(system, SwitchedSystem):
            raise ConfigError("system", f"must be a SwitchedSystem, got {type(system).__name__}")
        X = initial_states(x0s, system.n_state)
        systems = [system]
    else:
        cols, X, groups = parameter_groups(system, params, x0s)
        systems = [g[0] for g in groups]
        params = {k: np.asarray(v) for k, v in cols.items()}
    chunk = int_at_least(chunk, "chunk", 1)
    if store is not None and not isinstance(store, str):
        raise ConfigError("store", f"must be a path (str) or None, got {type(store).__name__}")
    if store == "":
        raise ConfigError("store", "must be a path, got an empty string")
    if not (resume is True or resume is False or resume == "force"):
        raise ConfigError("resume", f"must be True, False or 'force', got {resume!r}")
    if key is not None and (not isinstance(key, str) or not key):
        raise ConfigError("key", f"must be a non-empty string or None, got {key!r}")
    if client is not None and not (hasattr(client, "submit") and hasattr(client, "gather")):
        raise ConfigError("client", f"must be a dask.distributed.Client (or None), got {type(client).__name__}")
    if progress is not None and not callable(progress):
        raise ConfigError("progress", "must be callable or None")
    check_engine(engine)
    for k in ("keep_log", "n_samples", "t_eval"):
        if k in options:
            raise ConfigError(k, "a sweep keeps per-run metrics only (no samples, no switch log)")
    # validate everything once, per supervisor, before any work (the same checks as a run)
    for sysg in systems:
        for name, sup in sups.items():
            prepare(sysg, sup, X[0], t_span, {**options, "keep_log": False, "n_samples": 0}, engine=engine,
                    method=method)
    if workers is not None:
        _workers(workers)
    t_span = (float(t_span[0]), float(t_span[1]))
    names = list(sups)
    R = X.shape[0]
    n_chunks = -(-R // chunk)
    sweep_key = data_key(system if params is not None else systems[0], sups, X, t_span, engine, method, options,
                         params)
    ds = _empty_dataset(names, X, t_span, sweep_key, chunk, n_chunks, params)
    if store is None:
        return _execute(system, sups, X, t_span, engine, method, workers, options, params, chunk, client, progress,
                        ds, None, [], {})
    with open_store(store, ds, sweep_key, system, sups, params, key, chunk, resume) as (writer, bad, extra):
        return _execute(system, sups, X, t_span, engine, method, workers, options, params, chunk, client, progress,
                        ds, writer, bad, extra)


def _execute(system, sups, X, t_span, engine, method, workers, options, params, chunk, client, progress, ds, writer,
             bad, extra) -> SweepResult:
    """Run the chunks not done in ``ds`` (here or on ``client``), writing each to ``writer`` as it arrives."""
    names = list(sups)
    R = X.shape[0]
    n_chunks = ds["done"].shape[1]

    def psl(sl):
        return None if params is None else {k: v[sl] for k, v in params.items()}

    def span(c):
        return slice(c * chunk, min(R, (c + 1) * chunk))

    def put(k, c, sl, res):
        res = {name: np.asarray(res[name], dtype=DTYPES[name]) for name in RESULT_FIELDS}
        for name, v in res.items():
            ds[name].values[k, sl] = v
        if writer is not None:
            writer.write(k, c, sl, res)
        ds["done"].values[k, c] = True

    done = np.asarray(ds["done"].values)
    todo = [(k, c) for k in range(len(names)) for c in range(n_chunks) if not done[k, c]]
    skipped = len(names) * n_chunks - len(todo)
    total = len(names) * n_chunks
    finished = skipped
    t_start = time.perf_counter()
    if progress is not None:  # the chunks resumed from the store count as done from the start
        progress(finished, total)
    if client is None:
        for k, c in todo:
            sl = span(c)
            put(k, c, sl, _run_chunk(system, sups[names[k]], X[sl], t_span, engine, method, workers, options, psl(sl)))
            finished += 1
            if progress is not None:
                progress(finished, total)
        scheduler = "local"
    else:
        from dask.distributed import as_completed

        w = 1 if workers is None else workers
        sys_f = client.scatter(system, broadcast=True)
        futs = {}
        for k, c in todo:
            sl = span(c)
            f = client.submit(_run_chunk, sys_f, sups[names[k]], X[sl], t_span, engine, method, w, options, psl(sl),
                              pure=False)
            futs[f] = (k, c, sl)
        for f in as_completed(list(futs)):
            k, c, sl = futs[f]
            put(k, c, sl, f.result())
            finished += 1
            if progress is not None:
                progress(finished, total)
        scheduler = str(getattr(client, "scheduler_info", lambda: {})().get("address", "dask"))
    ds = ds.assign(status=(("supervisor", "run"),
                           np.array(STATUS_NAMES + ("?",), dtype=object)[np.asarray(ds["status_code"].values)]
                           .astype(str)))
    ds.attrs.update(engine=engine, method=str(method))
    return SweepResult(dataset=ds, chunks_run=len(todo), chunks_skipped=skipped,
                       store=None if writer is None else writer.store,
                       info=dict(engine=engine, method=str(method), chunk=chunk, chunks=total, scheduler=scheduler,
                                 wall_s=time.perf_counter() - t_start, runs=R, supervisors=len(names), **extra),
                       recomputed=tuple((names[k], int(c)) for k, c in bad))
