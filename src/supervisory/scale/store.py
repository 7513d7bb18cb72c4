"""The resumable Zarr store of a sweep: its identity, the writer's lock, creating, checking and writing it.

A store (a directory) holds every per-run field of a sweep (:data:`RESULT_FIELDS`), a
``done`` flag and a SHA-256 checksum per ``(supervisor, chunk)``, and two identities:

* ``sweep_key`` (:func:`data_key`): the initial states, horizon, engine, method, options,
  supervisor names and, for a factory, every run's parameters (by content);
* ``code_key`` (:func:`code_identity`): the fingerprints of the system (or factory) and the
  supervisors (:mod:`supervisory.core.fingerprint`), or the user's ``key``.

:func:`open_store` is what :func:`supervisory.sweep` calls: it takes the single-writer lock
(``<store>.lock``, :class:`StoreLocked` when another process holds it), creates a new store
atomically (in a temporary sibling directory, then renamed) or checks an existing one
against this sweep (refusing another sweep's store, :func:`check_identity`), reads back the
chunks whose values still match their checksums (:func:`read_verified`) and yields a
:class:`StoreWriter` that writes each chunk's values, then its checksum, then its flag.
"""

from __future__ import annotations

import hashlib
import json
import re
from contextlib import contextmanager
from typing import Any, Iterator, Mapping

import numpy as np

from .batch import METRIC_NAMES
from ..errors import ConfigError
from ..core.fingerprint import Unfingerprintable, fingerprint, function_fingerprint, supervisor_fingerprint, system_fingerprint

__all__ = ["StoreLocked", "StoreWriter", "open_store", "data_key", "code_identity", "checksum", "check_identity",
           "read_verified", "STORE_FORMAT", "INT_FIELDS", "RESULT_FIELDS", "DTYPES"]

INT_FIELDS = ("n_switches", "status_code", "n_steps", "n_rhs", "initial_interval", "final_interval")
"""Integer per-run fields kept by a sweep (besides the float metrics of :data:`supervisory.scale.batch.METRIC_NAMES`)."""

STORE_FORMAT = 3
"""Layout version of a sweep store (2: creation by rename, a lock, a checksum per chunk; 3: each checksum bound
to its sweep and its place, so values copied from another store or chunk do not pass)."""

RESULT_FIELDS = METRIC_NAMES + INT_FIELDS
"""Every per-run field a store holds, in the order of the checksums."""
DTYPES = {**{k: np.dtype("<f8") for k in METRIC_NAMES}, **{k: np.dtype("<i8") for k in INT_FIELDS}}
"""The stored dtype of each field of :data:`RESULT_FIELDS`."""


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


def data_key(system, sups, X, t_span, engine, method, options, params=None) -> str:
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


def code_identity(system, sups, params, key) -> tuple[str, dict, str]:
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


def checksum(values: Mapping[str, np.ndarray], sweep_key: str = "", k: int = 0, c: int = 0) -> np.ndarray:
    """SHA-256 of one chunk's values (every result field, as stored), as 4 little-endian uint64 words.

    The hash covers the sweep's key and the chunk's place ``(supervisor k, chunk c)`` before the values:
    the values of another sweep's store, or of another chunk, copied in with their checksums, do not
    match (they are recomputed)."""
    h = hashlib.sha256()
    h.update(f"supervisory sweep chunk\0{sweep_key}\0{int(k)},{int(c)}\0".encode())
    for name in RESULT_FIELDS:
        h.update(name.encode() + b"\0")
        h.update(np.ascontiguousarray(values[name], dtype=DTYPES[name]).tobytes())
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


class StoreWriter:
    """A sweep store opened for writing (the lock held): its zarr arrays, written chunk by chunk."""

    def __init__(self, store: str, path: str, group, sweep_key: str = ""):
        self.store, self.path, self.group, self.sweep_key = store, path, group, sweep_key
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
        self.array("checksum")[k, c] = checksum(values, self.sweep_key, k, c)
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


def check_identity(store, attrs, data_key, code_key, parts, missing, chunk, resume, stacklevel: int = 3) -> None:
    """Refuse (``ConfigError``) a store of another sweep, or one whose functions cannot be compared."""
    import warnings

    if attrs.get("sweep_key") != data_key:
        raise ConfigError("store", f"{store!r} holds the results of a different sweep (other initial states, "
                                   f"supervisors, horizon, options or parameters); use a new store")
    try:
        stored_chunk = int(attrs.get("chunk", -1))
    except (TypeError, ValueError):
        raise _damaged(store, f"its chunk size (attribute chunk) is {attrs.get('chunk')!r}") from None
    if stored_chunk != chunk:
        raise ConfigError("chunk", f"the store {store!r} was written with chunk={attrs.get('chunk')}; pass "
                                   f"that chunk size to resume it")
    old = attrs.get("code_key")
    if not isinstance(old, str):
        raise _damaged(store, "its fingerprint (attribute code_key) is missing")
    if resume == "force":
        if code_key and old and old != code_key:
            warnings.warn(f"resume='force': {store!r} was written by other functions or another key; its chunks "
                          f"are used as they are", RuntimeWarning, stacklevel=stacklevel)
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


_LAYOUT_DTYPES = {"done": np.dtype(bool), "checksum": np.dtype("<u8"), **DTYPES}


def read_verified(store, g, ds, names, R, chunk, n_chunks, sweep_key: str = "") -> list[tuple[int, int]]:
    """Fill ``ds`` with the store's done chunks whose values match their checksums; return the others flagged done.

    The flags and checksums are read first, then the values: a chunk counts as done only if
    the values read now are the ones its checksum (bound to ``sweep_key`` and the chunk's place) was
    computed from.  The arrays' shapes, dtypes and chunking, and the stored initial states and
    coordinates, must be the ones of this sweep: otherwise the store is damaged (``ConfigError``).
    """
    S = len(names)
    shapes = {"done": (S, n_chunks), "checksum": (S, n_chunks, 4), **{k: (S, R) for k in RESULT_FIELDS}}
    arrays = {}
    for name, shape in shapes.items():
        try:
            a = g[name]
        except Exception:
            raise _damaged(store, f"the array {name!r} is missing") from None
        try:
            got_shape, got_dtype, got_chunks = tuple(a.shape), np.dtype(a.dtype), tuple(a.chunks)
        except Exception as exc:
            raise _damaged(store, f"the metadata of the array {name!r} cannot be read ({type(exc).__name__})") \
                from None
        if got_shape != shape:
            raise _damaged(store, f"the array {name!r} has shape {got_shape}, not {shape}")
        if got_dtype != _LAYOUT_DTYPES[name]:
            raise _damaged(store, f"the array {name!r} has the dtype {got_dtype}, not {_LAYOUT_DTYPES[name]}")
        want_chunks = shape if name in ("done", "checksum") else (1, chunk)
        if got_chunks != tuple(min(w, s) if s else w for w, s in zip(want_chunks, shape)) and got_chunks != want_chunks:
            raise _damaged(store, f"the array {name!r} is chunked {got_chunks}, not {want_chunks}")
        arrays[name] = a
    _check_inputs(store, g, ds)
    try:
        done = np.asarray(arrays["done"][...], dtype=bool)
        sums = np.asarray(arrays["checksum"][...], dtype="<u8")
    except Exception as exc:
        raise _damaged(store, f"its done flags or checksums cannot be read ({type(exc).__name__}: {exc})") from None
    values, unreadable = {}, set()
    for name in RESULT_FIELDS:
        try:
            values[name] = np.asarray(arrays[name][...], dtype=DTYPES[name])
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
            values[name] = v.astype(DTYPES[name])
    bad = set(unreadable)
    for k in range(S):
        for c in range(n_chunks):
            if not done[k, c] or (k, c) in bad:
                continue
            sl = slice(c * chunk, min(R, (c + 1) * chunk))
            chunk_values = {name: values[name][k, sl] for name in RESULT_FIELDS}
            if not np.array_equal(checksum(chunk_values, sweep_key, k, c), sums[k, c]):
                bad.add((k, c))  # missing, truncated or altered values: recomputed
                continue
            for name in RESULT_FIELDS:
                ds[name].values[k, sl] = chunk_values[name]
            ds["done"].values[k, c] = True
    return sorted(bad)


def _check_inputs(store, g, ds) -> None:
    """The stored initial states and coordinates are this sweep's (its key covers them: a difference is damage)."""
    for name in ("x0", "run", "supervisor"):
        want = np.asarray(ds[name].values)
        try:
            got = np.asarray(g[name][...])
        except Exception as exc:
            raise _damaged(store, f"the array {name!r} is missing or cannot be read ({type(exc).__name__})") from None
        if want.dtype.kind in "OUST":  # (names: zarr gives them back in a string dtype of its own)
            same = got.shape == want.shape and [str(v) for v in got.tolist()] == [str(v) for v in want.tolist()]
        else:
            same = got.shape == want.shape and got.dtype.kind == want.dtype.kind and np.array_equal(got, want)
        if not same:
            raise _damaged(store, f"the array {name!r} is not the one of this sweep")


# ----------------------------------------------------------------------------- opening a store for a sweep


def _store_path(store: str) -> str:
    """The absolute path of ``store``, its parent directory created (``ConfigError`` if it cannot be)."""
    import os

    path = os.path.abspath(store)
    parent = os.path.dirname(path)
    if os.path.exists(parent) and not os.path.isdir(parent):
        raise ConfigError("store", f"cannot create the directory of {store!r}: Not a directory: {parent!r}")
    try:
        os.makedirs(parent, exist_ok=True)
    except OSError as exc:
        raise ConfigError("store", f"cannot create the directory of {store!r} ({exc.strerror or exc})") from None
    return path


@contextmanager
def open_store(store: str, ds, sweep_key: str, system, sups, params, key: str | None, chunk: int,
               resume) -> Iterator[tuple[StoreWriter, list[tuple[int, int]], dict]]:
    """Lock ``store`` for this sweep and yield ``(writer, bad, info)``; the lock is released on exit.

    A new store is created from the empty dataset ``ds`` (with a warning when the functions have
    no fingerprint and no ``key`` is given: it can then be resumed only with ``resume="force"``).
    An existing one is checked against ``sweep_key`` and the functions' identity, and its intact
    done chunks are read into ``ds``; ``bad`` lists the ``(supervisor, chunk)`` indices flagged
    done whose values were missing or altered.  ``info``: ``identity`` and ``resume``.
    """
    import os

    path = _store_path(store)
    code_key, parts, missing = code_identity(system, sups, params, key)
    names = list(sups)
    R, n_chunks = ds.sizes["run"], ds["done"].shape[1]
    lock = _Lock(store, path)
    lock.acquire()
    try:
        _remove_abandoned(path)
        if os.path.lexists(path):
            if resume is False:
                raise ConfigError("resume", f"the store {store!r} exists and resume=False; use a new store")
            g, attrs = _open_group(store, path)
            check_identity(store, attrs, sweep_key, code_key, parts, missing, chunk, resume, stacklevel=5)
            bad = read_verified(store, g, ds, names, R, chunk, n_chunks, sweep_key)
        else:
            if not code_key:
                import warnings

                warnings.warn(f"the new store {store!r} can be resumed only with resume='force': {missing}; pass "
                              f"key='...' to make it resumable", RuntimeWarning, stacklevel=4)
            _create(store, path, ds, chunk, dict(store_format=STORE_FORMAT, code_key=code_key,
                                                 code_parts=json.dumps(parts, sort_keys=True), code_missing=missing))
            import zarr

            g = zarr.open_group(path, mode="r+")
            bad = []
        identity = "key" if key is not None else ("fingerprint" if code_key else "none")
        yield StoreWriter(store, path, g, sweep_key), bad, dict(identity=identity, resume=resume)
    finally:
        lock.release()
