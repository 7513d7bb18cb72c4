"""Sweep stores that cannot return stale or damaged numbers (docs/sweeps.md: one writer, damage).

* One writer: a second sweep on a store that a live process (a real second process) is
  writing is refused, naming that process; a lock left by a SIGKILLed writer is taken over.
* Damage: a chunk file deleted, truncated or overwritten with garbage of the same size is
  found by its checksum and recomputed (counted in ``SweepResult.recomputed``); the results
  equal an uninterrupted sweep's to the last bit.
* Creation: a writer SIGKILLed while creating the store (during the write, before the
  rename) leaves nothing that blocks the next sweep.
* Not a store / a damaged store: a ``ConfigError`` naming the damage, never a raw exception.

All on the scipy engine (a 2-state linear system, 20 runs in chunks of 5).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import supervisory as sv
from supervisory.scale.store import StoreLocked
from supervisory.scale.sweeps import sweep

FIELDS = ("J_e", "J_a", "J_u", "peak_y", "peak_u", "min_gap", "t_final", "n_switches", "status_code", "n_steps",
          "n_rhs", "initial_interval", "final_interval")

_SYSTEM = '''
import numpy as np
import supervisory as sv

def make(k):
    def rhs(t, x, d):
        return (-k * x[0] - x[1], x[0] - k * x[1])
    return rhs

def out(x):
    return (x[0],)

SYSTEM = sv.SwitchedSystem({"a": sv.Mode(make(0.1)), "b": sv.Mode(make(2.0))}, out, 2)
SUPS = {"h": sv.HysteresisSupervisor(sv.Partition([0.5], ["a", "b"], entry=0.9)), "fixed": sv.FixedMode("b")}
X = np.random.default_rng(0).uniform(-2, 2, (20, 2))
ARGS = (SYSTEM, SUPS, X, (0.0, 10.0))
KW = dict(chunk=5, engine="scipy", rtol=1e-8, atol=1e-10)
'''
_ns: dict = {}
exec(_SYSTEM, _ns)
ARGS, KW = _ns["ARGS"], _ns["KW"]


@pytest.fixture(scope="module")
def reference():
    return sweep(*ARGS, **KW)


def _same(a, b):
    for f in FIELDS:
        np.testing.assert_array_equal(a.dataset[f].values, b.dataset[f].values, err_msg=f)


def _chunk_file(store, var, k, c):
    return os.path.join(store, var, "c", str(k), str(c))


def _child(tmp_path, body: str, *, wait_for: str | None = None):
    """Start ``python script.py`` (the test system, then ``body``); wait until the file ``wait_for`` exists."""
    script = tmp_path / "child.py"
    script.write_text(_SYSTEM + body)
    p = subprocess.Popen([sys.executable, str(script)], cwd=str(tmp_path), stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    if wait_for is not None:
        deadline = time.monotonic() + 240
        while not os.path.exists(tmp_path / wait_for):
            if p.poll() is not None:
                raise AssertionError(f"the child ended early: {p.communicate()}")
            if time.monotonic() > deadline:
                p.kill()
                raise AssertionError("the child did not get there in time")
            time.sleep(0.05)
    return p


def _kill(p):
    os.kill(p.pid, signal.SIGKILL)
    p.wait(timeout=30)
    p.stdout.close()
    p.stderr.close()


# ----------------------------------------------------------------------------- one writer


_SLOW_WRITER = '''
import pathlib, time
def progress(done, total):
    if done == 1:
        pathlib.Path("started").touch()
        time.sleep(600)  # holds the store (and its lock) until killed
sv.sweep(*ARGS, store="s.zarr", progress=progress, **KW)
'''


def test_a_second_writer_is_refused_and_the_lock_of_a_killed_writer_is_taken_over(tmp_path, reference):
    store = str(tmp_path / "s.zarr")
    p = _child(tmp_path, _SLOW_WRITER, wait_for="started")
    try:
        with pytest.raises(StoreLocked) as e:  # a real second process writes the store
            sweep(*ARGS, store=store, **KW)
        assert isinstance(e.value, sv.ConfigError) and e.value.field == "store"
        assert f"process {p.pid} on host" in str(e.value) and "s.zarr.lock" in str(e.value)
        assert os.path.exists(store + ".lock")
    finally:
        _kill(p)  # SIGKILL: the lock file stays behind, its process is gone
    assert json.loads(open(store + ".lock").read())["pid"] == p.pid
    res = sweep(*ARGS, store=store, **KW)
    assert res.chunks_skipped == 1 and res.chunks_run == 7 and res.recomputed == ()
    _same(res, reference)
    assert not os.path.exists(store + ".lock")  # released


def test_a_lock_of_a_dead_process_is_stale_one_of_a_live_or_remote_one_is_not(tmp_path, reference):
    import socket

    store = str(tmp_path / "l.zarr")
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    info = dict(pid=dead.pid, host=socket.gethostname(), started="2020-01-01T00:00:00", token="x")
    with open(store + ".lock", "w") as f:
        json.dump(info, f)
    _same(sweep(*ARGS, store=store, **KW), reference)
    assert not os.path.exists(store + ".lock")
    for holder in (dict(info, pid=os.getppid()), dict(info, host="elsewhere.example")):  # alive / unknown
        with open(store + ".lock", "w") as f:
            json.dump(holder, f)
        with pytest.raises(StoreLocked) as e:
            sweep(*ARGS, store=store, **KW)
        assert str(holder["pid"]) in str(e.value) and holder["host"] in str(e.value)
        assert os.path.exists(store + ".lock")  # never broken
    os.unlink(store + ".lock")  # the documented way out
    assert sweep(*ARGS, store=store, **KW).chunks_skipped == 8


def test_the_lock_is_released_when_the_sweep_fails(tmp_path):
    store = str(tmp_path / "f.zarr")

    def stop(done, total):
        if done >= 1:  # progress is also reported before the first chunk (0 done, or the resumed ones)
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sweep(*ARGS, store=store, progress=stop, **KW)
    assert not os.path.exists(store + ".lock")
    assert sweep(*ARGS, store=store, **KW).chunks_skipped == 1


def test_a_chunk_whose_flag_came_before_its_values_is_not_read(tmp_path, reference):
    # the reader's view of a writer that set the flag but whose values are not (all) there:
    # the checksum does not match the values, so the chunk is not trusted
    import zarr

    store = str(tmp_path / "r.zarr")
    sweep(*ARGS, store=store, **KW)
    g = zarr.open_group(store, mode="r+")
    g["J_e"][1, 10:15] = np.nan  # values of chunk (fixed, 2) "not yet written"
    g["n_steps"][0, 3] = 0  # one value of chunk (h, 0) "not yet written"
    res = sweep(*ARGS, store=store, **KW)
    assert res.recomputed == (("h", 0), ("fixed", 2)) and res.n_recomputed == 2
    assert res.chunks_run == 2 and res.chunks_skipped == 6
    _same(res, reference)


# ----------------------------------------------------------------------------- damage


@pytest.mark.parametrize("damage", ["delete", "truncate", "garbage"])
def test_a_damaged_chunk_is_recomputed_and_counted(tmp_path, reference, damage):
    store = str(tmp_path / "d.zarr")
    sweep(*ARGS, store=store, **KW)
    targets = [("J_e", 0, 1), ("n_steps", 1, 3)]  # a float and an int field
    for var, k, c in targets:
        f = _chunk_file(store, var, k, c)
        size = os.path.getsize(f)
        if damage == "delete":
            os.unlink(f)
        elif damage == "truncate":
            with open(f, "r+b") as fh:
                fh.truncate(size // 2)
        else:
            with open(f, "wb") as fh:
                fh.write(np.random.default_rng(1).bytes(size))
    res = sweep(*ARGS, store=store, **KW)
    assert res.recomputed == (("h", 1), ("fixed", 3))
    assert res.chunks_run == 2 and res.chunks_skipped == 6
    _same(res, reference)
    again = sweep(*ARGS, store=store, **KW)  # repaired in the store
    assert again.chunks_run == 0 and again.recomputed == ()
    _same(again, reference)


def test_damaged_checksums_mean_every_done_chunk_is_recomputed(tmp_path, reference):
    store = str(tmp_path / "c.zarr")
    sweep(*ARGS, store=store, **KW)
    os.unlink(os.path.join(store, "checksum", "c", "0", "0", "0"))
    res = sweep(*ARGS, store=store, **KW)
    assert res.n_recomputed == 8 and res.chunks_run == 8
    _same(res, reference)


_KILLED_CREATOR = '''
import os, pathlib, time
mode = {mode!r}
if mode == "during":  # stop inside the store's write, after a few of its files
    import zarr.storage._local as L
    put, n = L._put, [0]
    def slow_put(*a, **k):
        n[0] += 1
        if n[0] == 6:
            pathlib.Path("started").touch()
            time.sleep(600)
        return put(*a, **k)
    L._put = slow_put
else:  # stop after the write, before the rename
    rename = os.rename
    def slow_rename(src, dst):
        if ".creating-" in str(src):
            pathlib.Path("started").touch()
            time.sleep(600)
        return rename(src, dst)
    os.rename = slow_rename
sv.sweep(*ARGS, store="k.zarr", **KW)
'''


@pytest.mark.parametrize("mode", ["during", "before_rename"])
def test_a_writer_killed_while_creating_the_store_leaves_nothing_in_the_way(tmp_path, reference, mode):
    store = str(tmp_path / "k.zarr")
    p = _child(tmp_path, _KILLED_CREATOR.format(mode=mode), wait_for="started")
    _kill(p)
    leftovers = [n for n in os.listdir(tmp_path) if n.startswith(".k.zarr.creating-")]
    assert len(leftovers) == 1 and not os.path.exists(store) and os.path.exists(store + ".lock")
    res = sweep(*ARGS, store=store, **KW)  # the same sweep: created afresh, not "a different sweep"
    assert res.chunks_run == 8 and res.recomputed == ()
    _same(res, reference)
    assert sorted(os.listdir(tmp_path)) == ["child.py", "k.zarr", "started"]
    assert sweep(*ARGS, store=store, **KW).chunks_skipped == 8


# ----------------------------------------------------------------------------- not a store


def _store_with(tmp_path, name, edit):
    store = str(tmp_path / name)
    sweep(*ARGS, store=store, **KW)
    edit(store)
    return store


def _set_attrs(store, **changes):
    path = os.path.join(store, "zarr.json")
    meta = json.load(open(path))
    for k, v in changes.items():
        if v is None:
            meta["attributes"].pop(k, None)
        else:
            meta["attributes"][k] = v
    json.dump(meta, open(path, "w"))


@pytest.mark.parametrize("case, words", [
    ("empty directory", "not a sweep store"),
    ("some files", "not a sweep store"),
    ("a file", "not a directory"),
    ("another zarr group", "not a sweep store"),
    ("garbage metadata", "not a sweep store"),
    ("no fingerprint", "code_key"),
    ("an old store", "older version"),
    ("no done flags", "'done' is missing"),
    ("a missing array", "'J_a' is missing"),
    ("unreadable flags", "done flags or checksums cannot be read"),
])
def test_a_store_that_cannot_be_read_is_a_config_error_naming_the_damage(tmp_path, case, words):
    import shutil

    import zarr

    store = str(tmp_path / "x.zarr")
    if case == "empty directory":
        os.mkdir(store)
    elif case == "some files":
        os.mkdir(store)
        (tmp_path / "x.zarr" / "notes.txt").write_text("hello")
    elif case == "a file":
        (tmp_path / "x.zarr").write_bytes(b"\x00" * 100)
    elif case == "another zarr group":
        zarr.open_group(store, mode="w").create_array("a", shape=(3,), dtype="f8")
    elif case == "garbage metadata":
        store = _store_with(tmp_path, "x.zarr",
                            lambda s: open(os.path.join(s, "zarr.json"), "wb").write(b"\xff\xfe garbage {"))
    elif case == "no fingerprint":
        store = _store_with(tmp_path, "x.zarr", lambda s: _set_attrs(s, code_key=None))
    elif case == "an old store":
        store = _store_with(tmp_path, "x.zarr", lambda s: _set_attrs(s, store_format=None))
    elif case == "no done flags":
        store = _store_with(tmp_path, "x.zarr", lambda s: shutil.rmtree(os.path.join(s, "done")))
    elif case == "a missing array":
        store = _store_with(tmp_path, "x.zarr", lambda s: shutil.rmtree(os.path.join(s, "J_a")))
    elif case == "unreadable flags":
        store = _store_with(tmp_path, "x.zarr",
                            lambda s: open(_chunk_file(s, "done", 0, 0), "wb").write(b"garbage!"))
    with pytest.raises(sv.ConfigError) as e:
        sweep(*ARGS, store=store, **KW)
    assert e.value.field == "store" and words in str(e.value), str(e.value)
    assert not os.path.exists(store + ".lock")


def test_a_store_path_in_a_new_directory_is_created(tmp_path, reference):
    store = str(tmp_path / "a" / "b" / "n.zarr")
    _same(sweep(*ARGS, store=store, **KW), reference)
    assert sweep(*ARGS, store=store + "/", **KW).chunks_skipped == 8  # the same store, with a trailing slash


# -- found by an adversarial run: values copied in from another store or chunk, changed metadata ------------------

def test_values_copied_from_another_sweeps_store_are_recomputed_not_returned(tmp_path, reference):
    """Another sweep's arrays (values, checksums and flags together) copied into this store: the checksums are
    bound to the sweep and the chunk, so none passes and every chunk is recomputed to this sweep's numbers."""
    import shutil

    X2 = ARGS[2] * 0.5
    other, mine = str(tmp_path / "other.zarr"), str(tmp_path / "mine.zarr")
    sweep(ARGS[0], ARGS[1], X2, ARGS[3], store=other, **KW)
    sweep(*ARGS, store=mine, **KW)
    for name in (*FIELDS, "checksum", "done"):
        shutil.rmtree(os.path.join(mine, name))
        shutil.copytree(os.path.join(other, name), os.path.join(mine, name))
    res = sweep(*ARGS, store=mine, **KW)
    assert res.n_recomputed == 8 and res.chunks_skipped == 0
    _same(res, reference)


def test_a_chunk_copied_onto_another_place_of_the_same_store_is_recomputed(tmp_path, reference):
    import shutil

    store = str(tmp_path / "p.zarr")
    sweep(*ARGS, store=store, **KW)
    # chunk 0 of supervisor 0 over chunk 1 (values and checksum row: the checksum file holds every row)
    for name in FIELDS:  # (a chunk of fill values has no file: then none at the other place either)
        src, dst = _chunk_file(store, name, 0, 0), _chunk_file(store, name, 0, 1)
        if os.path.exists(src):
            shutil.copyfile(src, dst)
        elif os.path.exists(dst):
            os.unlink(dst)
    import zarr

    sums = zarr.open_array(os.path.join(store, "checksum"), mode="r+")
    sums[0, 1] = sums[0, 0]
    res = sweep(*ARGS, store=store, **KW)
    assert res.recomputed == (("h", 1),)
    _same(res, reference)


@pytest.mark.parametrize("edit, words", [
    (lambda s: _edit_array_meta(s, "J_e", data_type="float32"), "dtype"),
    (lambda s: _edit_array_meta(s, "J_e", chunk_grid={"name": "regular", "configuration": {"chunk_shape": [1, 8]}}),
     "chunked"),
    (lambda s: _set_attrs(s, chunk="x"), "chunk size"),
    (lambda s: _overwrite_x0(s), "'x0' is not the one of this sweep"),
])
def test_changed_metadata_or_inputs_are_named_damage(tmp_path, edit, words):
    store = _store_with(tmp_path, "m.zarr", edit)
    with pytest.raises(sv.ConfigError, match=words) as ei:
        sweep(*ARGS, store=store, **KW)
    assert ei.value.field == "store"


def _edit_array_meta(store, name, **changes):
    path = os.path.join(store, name, "zarr.json")
    meta = json.load(open(path))
    meta.update(changes)
    json.dump(meta, open(path, "w"))


def _overwrite_x0(store):
    import zarr

    a = zarr.open_array(os.path.join(store, "x0"), mode="r+")
    a[0, 0] = a[0, 0] + 1.0
