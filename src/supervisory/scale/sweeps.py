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
  file ``<store>.lock``).

The result is a :class:`SweepResult` holding an ``xarray.Dataset`` with dimensions
``supervisor`` and ``run``.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import time
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from .._validate import initial_states, int_at_least
from .batch import METRIC_NAMES, _workers, check_engine, parameter_groups
from ..errors import ConfigError
from ..core.fingerprint import Unfingerprintable, fingerprint, function_fingerprint, supervisor_fingerprint, system_fingerprint
from ..core.result import STATUS_NAMES
from ..core.supervisors import Supervisor
from ..core.system import SwitchedSystem

__all__ = ["SweepResult", "StoreLocked", "sweep", "INT_FIELDS"]

INT_FIELDS = ("n_switches", "status_code", "n_steps", "n_rhs", "initial_interval", "final_interval")
"""Integer per-run fields kept by a sweep (besides the float metrics of :data:`supervisory.scale.batch.METRIC_NAMES`)."""

@dataclass(frozen=True)
class SweepResult:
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


_ADDR = re.compile(r" at 0x[0-9a-fA-F]+")


def _stable_repr(v) -> str:
    """``repr`` without object addresses (a function's repr names it, its address changes per process)."""
    return _ADDR.sub("", repr(v))


def _value_id(v, name: str) -> str:
    """The content fingerprint of an option or parameter value (its address-free repr if it has none)."""
    try:
        return fingerprint(v, name)
    except Unfingerprintable:
        return "repr:" + _stable_repr(v)


# ----------------------------------------------------------------------------- the store's identity

STORE_FORMAT = 2
"""Layout version of a sweep store (2: creation by rename, a lock, a checksum per chunk)."""

RESULT_FIELDS = METRIC_NAMES + INT_FIELDS
_DTYPES = {**{k: np.dtype("<f8") for k in METRIC_NAMES}, **{k: np.dtype("<i8") for k in INT_FIELDS}}


def _data_key(system, sups, X, t_span, engine, method, options, params=None) -> str:
    """A digest of what the sweep computes besides the functions: initial states, horizon, options, names."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(X, dtype="<f8").tobytes())
    h.update(repr(X.shape).encode())
    desc = dict(t_span=[float(t_span[0]).hex(), float(t_span[1]).hex()], engine=engine, method=str(method),
                options={k: _value_id(v, k) for k, v in sorted(options.items())}, supervisors=list(sups))
    if params is not None:  # a factory: its name and every run's parameters (by content)
        desc.update(factory=[getattr(system, "__module__", ""), getattr(system, "__qualname__", "")],
                    params={k: _value_id(np.asarray(v), f"params[{k!r}]") for k, v in params.items()})
    else:
        desc.update(modes=list(system.modes), n_state=int(system.n_state),
                    params=_stable_repr(sorted((system.params or {}).items())))
    h.update(json.dumps(desc, sort_keys=True).encode())
    return h.hexdigest()


def _code_parts(system, sups, params) -> dict[str, str]:
    """The fingerprints of the system (or factory) and of every supervisor; raises :class:`Unfingerprintable`."""
    if params is not None:
        parts = {"system": function_fingerprint(system, "system")}
    else:
        parts = {"system": system_fingerprint(system)}
    for name, sup in sups.items():
        parts[f"supervisor[{name!r}]"] = supervisor_fingerprint(sup, f"supervisor[{name!r}]")
    return parts


def _code_identity(system, sups, params, key) -> tuple[str, dict, str]:
    """``(code_key, parts, missing)``: the identity of the functions, or why there is none.

    With a user ``key`` the identity is that key; otherwise the fingerprints of the system and
    the supervisors (``code_key == ""`` and ``missing`` says what has no fingerprint).
    """
    if key is not None:
        return "key:" + key, {}, ""
    try:
        parts = _code_parts(system, sups, params)
    except Unfingerprintable as exc:
        return "", {}, f"{exc.field}: {exc.reason}"
    h = hashlib.sha256(json.dumps(parts, sort_keys=True).encode())
    return "fp:" + h.hexdigest(), parts, ""


def _checksum(values: Mapping[str, np.ndarray]) -> np.ndarray:
    """SHA-256 of one chunk's values (every result field, as stored), as 4 little-endian uint64 words."""
    h = hashlib.sha256()
    for name in RESULT_FIELDS:
        h.update(name.encode() + b"\0")
        h.update(np.ascontiguousarray(values[name], dtype=_DTYPES[name]).tobytes())
    return np.frombuffer(h.digest(), dtype="<u8").copy()


# ----------------------------------------------------------------------------- the writer's lock


class StoreLocked(ConfigError):
    """The store is being written by another sweep (its lock file names the process)."""


def _lock_path(path: str) -> str:
    return path + ".lock"


def _boot_id() -> str:
    try:
        with open("/proc/sys/kernel/random/boot_id") as f:
            return f.read().strip()
    except OSError:
        return ""


def _proc_start(pid: int) -> str:
    """The start time of process ``pid`` (clock ticks since boot, from /proc), '' if unknown."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            stat = f.read()
        return stat[stat.rindex(")") + 2:].split()[19]
    except (OSError, ValueError, IndexError):
        return ""


def _holder_alive(info: dict) -> bool | None:
    """Is the process of a lock alive?  ``None``: cannot tell (another host, or no way to check here)."""
    import os
    import socket

    if info.get("host") != socket.gethostname():
        return None
    if info.get("boot_id") and _boot_id() and info["boot_id"] != _boot_id():
        return False  # the machine was restarted since
    if os.name != "posix":
        return None
    pid = info.get("pid")
    if isinstance(pid, bool) or not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # a process of another user has that pid
        pass
    except OSError:
        return None
    start = info.get("proc_start")
    now = _proc_start(pid)
    if start and now and start != now:
        return False  # the pid was reused by another process
    return True


def _read_lock(path: str) -> dict | None:
    try:
        with open(path, "rb") as f:
            raw = f.read(4096)
        info = json.loads(raw.decode())
        return info if isinstance(info, dict) else None
    except (OSError, ValueError):
        return None


class _Lock:
    """The single-writer lock of a store: a file ``<store>.lock`` created with ``O_CREAT | O_EXCL``.

    It holds the writer's pid, host name, boot id, process start time and a start date.  A lock
    left by a process that no longer runs on this host (killed, machine restarted, pid reused) is
    stale and taken over.  A lock held by another host is never broken automatically.
    """

    GRACE_S = 10.0  # an unreadable lock file younger than this may be being written

    def __init__(self, store: str, path: str):
        self.store, self.path, self.token = store, _lock_path(path), None

    def acquire(self) -> None:
        import datetime
        import os
        import socket
        import uuid

        token = uuid.uuid4().hex
        info = dict(pid=os.getpid(), host=socket.gethostname(), boot_id=_boot_id(), proc_start=_proc_start(os.getpid()),
                    started=datetime.datetime.now().astimezone().isoformat(timespec="seconds"), token=token)
        data = json.dumps(info).encode()
        for _ in range(5):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                self._break_if_stale()
                continue
            except OSError as exc:
                raise ConfigError("store", f"cannot create the lock file {self.path!r} ({exc})") from None
            try:
                os.write(fd, data)
                os.fsync(fd)
            finally:
                os.close(fd)
            self.token = token
            return
        self._refuse(_read_lock(self.path))

    def _refuse(self, info):
        import os

        if info is None:
            raise StoreLocked("store", f"{self.store!r} is locked by {self.path!r}, which cannot be read; if no "
                                       f"sweep is writing the store, delete that file")
        who = "this process" if info.get("pid") == os.getpid() and _holder_alive(info) else \
            f"process {info.get('pid')} on host {info.get('host')!r}"
        raise StoreLocked("store", f"{self.store!r} is being written by {who} (since {info.get('started')}); a "
                                   f"store has one writer: wait for that sweep to finish, or use another store. If "
                                   f"that process no longer runs (e.g. its machine was switched off), delete "
                                   f"{self.path!r}")

    def _break_if_stale(self) -> None:
        """Remove the lock file if its writer is gone; else :class:`StoreLocked`."""
        import os
        import time

        try:
            fd = os.open(self.path, os.O_RDWR)
        except FileNotFoundError:
            return  # released meanwhile: try again
        try:
            st = os.fstat(fd)
            info = _read_lock(self.path)
            if info is None:
                if time.time() - st.st_mtime < self.GRACE_S:
                    self._refuse(None)
            elif _holder_alive(info) is not False:
                self._refuse(info)
            try:  # another process breaking the same stale lock holds this; the loop tries again
                import fcntl

                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except ImportError:
                pass
            except OSError:
                return
            try:
                now = os.stat(self.path)
            except FileNotFoundError:
                return
            if (now.st_ino, now.st_dev) == (st.st_ino, st.st_dev):  # still the stale file (not a new lock)
                os.unlink(self.path)
        finally:
            os.close(fd)

    def release(self) -> None:
        import os

        if self.token is None:
            return
        info = _read_lock(self.path)
        if info is not None and info.get("token") == self.token:
            try:
                os.unlink(self.path)
            except FileNotFoundError:
                pass
        self.token = None


# ----------------------------------------------------------------------------- the store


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


class _Store:
    """A sweep store opened for writing (the lock held): its zarr arrays, written chunk by chunk."""

    def __init__(self, store: str, path: str, group):
        self.store, self.path, self.group = store, path, group
        self.arrays = {}

    def array(self, name):
        a = self.arrays.get(name)
        if a is None:
            a = self.arrays[name] = self.group[name]
        return a

    def write(self, k: int, c: int, sl: slice, values: Mapping[str, np.ndarray]) -> None:
        """The chunk's values, then its checksum, then its done flag (each array write is a file rename)."""
        for name in RESULT_FIELDS:
            self.array(name)[k, sl] = values[name]
        self.array("checksum")[k, c] = _checksum(values)
        self.array("done")[k, c] = True


def _damaged(store, what) -> ConfigError:
    return ConfigError("store", f"{store!r} is damaged: {what}; delete it (or move it away) and run the sweep again")


def _create(store: str, path: str, ds, chunk: int, attrs: Mapping[str, Any]) -> None:
    """Write the empty store into a temporary sibling directory, then rename it into place (atomic)."""
    import os
    import shutil
    import uuid

    parent, base = os.path.split(path)
    tmp = os.path.join(parent, f".{base}.creating-{os.getpid()}-{uuid.uuid4().hex[:8]}")
    S, C = ds["done"].shape
    full = ds.assign(checksum=(("supervisor", "chunk", "word"), np.zeros((S, C, 4), np.uint64)))
    full.attrs.update(attrs)
    enc = {v: {"chunks": full[v].shape if v in ("x0", "done", "checksum") else (1, chunk)} for v in full.data_vars}
    try:
        full.to_zarr(tmp, mode="w-", consolidated=False, encoding=enc)
        os.rename(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _remove_abandoned(path: str) -> None:
    """Remove the temporary directories of store creations that were killed (the lock is held)."""
    import glob
    import os
    import shutil

    parent, base = os.path.split(path)
    for d in glob.glob(os.path.join(glob.escape(parent), f".{glob.escape(base)}.creating-*")):
        shutil.rmtree(d, ignore_errors=True)


def _open_group(store: str, path: str):
    import os

    import zarr

    if not os.path.isdir(path):
        raise ConfigError("store", f"{store!r} exists but is not a sweep store (not a directory)")
    try:
        g = zarr.open_group(path, mode="r+")
        attrs = dict(g.attrs)
    except Exception as exc:  # anything zarr raises on a directory that is not a store
        raise ConfigError("store", f"{store!r} exists but is not a sweep store ({type(exc).__name__}: {exc})") \
            from None
    fmt = attrs.get("store_format")
    if fmt is None:
        if "sweep_key" in attrs:
            raise ConfigError("store", f"{store!r} was written by an older version of supervisory (no checksums, no "
                                       f"lock); run the sweep into a new store")
        raise ConfigError("store", f"{store!r} exists but is not a sweep store (no store_format / sweep_key "
                                   f"attribute)")
    if fmt != STORE_FORMAT:
        raise ConfigError("store", f"{store!r} has the store format {fmt!r}; this version reads {STORE_FORMAT}")
    return g, attrs


def _check_identity(store, attrs, data_key, code_key, parts, missing, chunk, resume) -> None:
    """Refuse (``ConfigError``) a store of another sweep, or one whose functions cannot be compared."""
    import warnings

    if attrs.get("sweep_key") != data_key:
        raise ConfigError("store", f"{store!r} holds the results of a different sweep (other initial states, "
                                   f"supervisors, horizon, options or parameters); use a new store")
    if int(attrs.get("chunk", -1)) != chunk:
        raise ConfigError("chunk", f"the store {store!r} was written with chunk={attrs.get('chunk')}; pass "
                                   f"that chunk size to resume it")
    old = attrs.get("code_key")
    if not isinstance(old, str):
        raise _damaged(store, "its fingerprint (attribute code_key) is missing")
    if resume == "force":
        if code_key and old and old != code_key:
            warnings.warn(f"resume='force': {store!r} was written by other functions or another key; its chunks "
                          f"are used as they are", RuntimeWarning, stacklevel=3)
        return
    if old == code_key and code_key:
        return
    if old.startswith("key:"):
        if code_key.startswith("key:"):
            raise ConfigError("key", f"{store!r} was written with key={old[4:]!r}, not {code_key[4:]!r}; pass that "
                                     f"key to resume it, or use a new store")
        raise ConfigError("key", f"{store!r} was written with key={old[4:]!r}; pass key={old[4:]!r} to resume it")
    if code_key.startswith("key:"):
        raise ConfigError("key", f"{store!r} was written without key= (its identity is the fingerprint of the "
                                 f"functions); resume it without key=, or resume='force' on your responsibility")
    if not old:
        raise ConfigError("store", f"{store!r} was written by functions without a stable fingerprint "
                                   f"({attrs.get('code_missing', '?')}), so whether they are the same now cannot be "
                                   f"checked: resume with resume='force' if they are (your responsibility), or use a "
                                   f"new store; pass key='...' to make a new store resumable")
    if not code_key:
        raise ConfigError("store", f"cannot check that {store!r} was written by the same functions: {missing}. "
                                   f"Pass resume='force' to resume anyway (your responsibility), or use a new store "
                                   f"with key='...' (your own identity of the sweep)")
    try:
        stored = json.loads(attrs.get("code_parts", "{}"))
    except (TypeError, ValueError):
        stored = {}
    changed = [k for k in parts if stored.get(k) != parts[k]] or ["system or supervisors"]
    raise ConfigError("store", f"{store!r} holds the results of a different sweep: {', '.join(changed)} changed "
                               f"(their code, defaults, closures or the globals they read); use a new store, or "
                               f"resume='force' if the change cannot alter the numbers (your responsibility)")


def _read_verified(store, g, ds, names, R, chunk, n_chunks) -> list[tuple[int, int]]:
    """Fill ``ds`` with the store's done chunks whose values match their checksums; return the others flagged done.

    The flags and checksums are read first, then the values: a chunk counts as done only if
    the values read now are the ones its checksum was computed from.
    """
    S = len(names)
    shapes = {"done": (S, n_chunks), "checksum": (S, n_chunks, 4), **{k: (S, R) for k in RESULT_FIELDS}}
    arrays = {}
    for name, shape in shapes.items():
        try:
            a = g[name]
        except Exception:
            raise _damaged(store, f"the array {name!r} is missing") from None
        if tuple(a.shape) != shape:
            raise _damaged(store, f"the array {name!r} has shape {tuple(a.shape)}, not {shape}")
        arrays[name] = a
    try:
        done = np.asarray(arrays["done"][...], dtype=bool)
        sums = np.asarray(arrays["checksum"][...], dtype="<u8")
    except Exception as exc:
        raise _damaged(store, f"its done flags or checksums cannot be read ({type(exc).__name__}: {exc})") from None
    values, unreadable = {}, set()
    for name in RESULT_FIELDS:
        try:
            values[name] = np.asarray(arrays[name][...], dtype=_DTYPES[name])
        except Exception:  # a damaged chunk file: read chunk by chunk, the unreadable ones stay unset
            v = np.full((S, R), np.nan) if name in METRIC_NAMES else np.full((S, R), -1, np.int64)
            for k in range(S):
                for c in range(n_chunks):
                    if done[k, c]:
                        sl = slice(c * chunk, min(R, (c + 1) * chunk))
                        try:
                            v[k, sl] = arrays[name][k, sl]
                        except Exception:
                            unreadable.add((k, c))  # flagged done but unreadable: recomputed
            values[name] = v.astype(_DTYPES[name])
    bad = set(unreadable)
    for k in range(S):
        for c in range(n_chunks):
            if not done[k, c] or (k, c) in bad:
                continue
            sl = slice(c * chunk, min(R, (c + 1) * chunk))
            chunk_values = {name: values[name][k, sl] for name in RESULT_FIELDS}
            if not np.array_equal(_checksum(chunk_values), sums[k, c]):
                bad.add((k, c))  # missing, truncated or altered values: recomputed
                continue
            for name in RESULT_FIELDS:
                ds[name].values[k, sl] = chunk_values[name]
            ds["done"].values[k, c] = True
    return sorted(bad)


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
        store is locked (``<store>.lock``): a second sweep on it is refused (:class:`StoreLocked`).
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
        Called as ``progress(done, total)`` after every chunk.

    Returns
    -------
    SweepResult

    Raises
    ------
    ConfigError
        For any invalid input (named field), before any run starts; when ``store`` holds a
        different sweep, is damaged beyond its chunks, or cannot be compared (functions
        without a fingerprint: pass ``key`` or ``resume="force"``).
    StoreLocked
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
    data_key = _data_key(system if params is not None else systems[0], sups, X, t_span, engine, method, options,
                         params)
    ds = _empty_dataset(names, X, t_span, data_key, chunk, n_chunks, params)
    if store is None:
        return _execute(system, sups, X, t_span, engine, method, workers, options, params, chunk, client, progress,
                        ds, None, [], {})
    import os

    path = os.path.abspath(store)
    parent = os.path.dirname(path)
    if os.path.exists(parent) and not os.path.isdir(parent):
        raise ConfigError("store", f"cannot create the directory of {store!r}: Not a directory: {parent!r}")
    try:
        os.makedirs(parent, exist_ok=True)
    except OSError as exc:
        raise ConfigError("store", f"cannot create the directory of {store!r} ({exc.strerror or exc})") from None
    code_key, parts, missing = _code_identity(system, sups, params, key)
    lock = _Lock(store, path)
    lock.acquire()
    try:
        _remove_abandoned(path)
        if os.path.lexists(path):
            if resume is False:
                raise ConfigError("resume", f"the store {store!r} exists and resume=False; use a new store")
            g, attrs = _open_group(store, path)
            _check_identity(store, attrs, data_key, code_key, parts, missing, chunk, resume)
            bad = _read_verified(store, g, ds, names, R, chunk, n_chunks)
        else:
            if not code_key:
                import warnings

                warnings.warn(f"the new store {store!r} can be resumed only with resume='force': {missing}; pass "
                              f"key='...' to make it resumable", RuntimeWarning, stacklevel=2)
            _create(store, path, ds, chunk, dict(store_format=STORE_FORMAT, code_key=code_key,
                                                 code_parts=json.dumps(parts, sort_keys=True), code_missing=missing))
            import zarr

            g = zarr.open_group(path, mode="r+")
            bad = []
        identity = "key" if key is not None else ("fingerprint" if code_key else "none")
        return _execute(system, sups, X, t_span, engine, method, workers, options, params, chunk, client, progress,
                        ds, _Store(store, path, g), bad, dict(identity=identity, resume=resume))
    finally:
        lock.release()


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
        res = {name: np.asarray(res[name], dtype=_DTYPES[name]) for name in RESULT_FIELDS}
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
