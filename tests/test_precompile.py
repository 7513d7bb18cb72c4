"""The compile helper (engine/numba/precompile.py): the same numbers, the kernels' callees, no harm when it fails."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from supervisory.engine.numba import precompile

ROOT = Path(__file__).resolve().parents[1]

def lorenz_digest() -> str:
    """The digest of one disturbed Lorenz run on the numba engine (times, states, switches, metrics)."""
    import hashlib

    import numpy as np

    import supervisory as sv
    from supervisory.cases import lorenz as L

    r = sv.simulate(L.lorenz_system(True), L.lorenz_supervisors(0.99)["supervisory"], L.initial_state("ic8"),
                    (0.0, 10.0), engine="numba", rtol=1e-9, atol=1e-12)
    h = hashlib.sha256()
    for a in (r.t, r.x, r.s, r.switches.t, r.switches.s, np.array([r.metrics[k] for k in sorted(r.metrics)])):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    return h.hexdigest()


_CHILD = textwrap.dedent(rf"""
    import json, sys
    sys.path.insert(0, {str(Path(__file__).resolve().parent)!r})
    from test_precompile import lorenz_digest
    from supervisory.engine.numba import loop, outline, precompile
    digest = lorenz_digest()
    # the signatures at which the kernel's typing called its largest linked callees (what the helper compiles)
    linked = [[str(a) for a in d.signatures] for d in loop.LINKED[True]]
    print(json.dumps({{"digest": digest, "stats": precompile.STATS, "linked": linked,
                       "expected": [[str(s.args)] for s in outline.LINKED_SIGNATURES]}}))
""")


def _child(env_extra, tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), **env_extra)
    out = subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True, env=env, timeout=900)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_cold_compile_with_the_helper_gives_the_numbers_of_one_without(tmp_path):
    # the kernel compiled cold with the helper process (callees loaded from its cache entries) runs the
    # very numbers of the kernel this test session compiled or loaded
    got = _child({precompile.HELPER_ENV: "1"}, tmp_path)
    st = got["stats"]
    if (os.cpu_count() or 1) >= 2:
        # the helper ran, and ended on its own or was stopped on its way to the batch kernel
        assert st["copy"] == "dop853" and st["returncode"] in (0, -9)
        assert st["done"] == len(precompile._callees("dop853")) and st["loaded"] > 0  # some callees were its
    else:  # one core: no helper
        assert st == {}
    assert got["digest"] == lorenz_digest()
    assert got["linked"] == got["expected"]  # (else the helper's first work would be of no use)


def test_every_copy_has_its_table_of_callees():
    # the helper compiles exactly what the kernels call at an address (engine/numba/outline.py), for the
    # slots' signatures: DOP853's generated step in the dop853 copies, the generic tableau's in the others
    from supervisory.engine.numba import crossing, kernel, outline

    for g in (True, False):
        for smp in (False, True):
            callees = precompile._callees(precompile.copy_name(g, smp))
            assert [sig for _d, sig in callees] == [s.args for s in outline.SIGNATURES]
            assert callees[0][0] is kernel.DENSE_PREPARE[g] and callees[1][0] is crossing._locate
            linked = precompile._linked(precompile.copy_name(g, smp))
            assert linked[0] == (kernel.STEP_IMPL[g], outline.STEP_SIG.args)
    for name in ("expm", "no-such-copy"):
        assert precompile._callees(name) is None and precompile._linked(name) is None


def test_no_helper_when_switched_off_or_on_one_core(monkeypatch):
    monkeypatch.setenv(precompile.HELPER_ENV, "0")
    assert precompile.start_helper("dop853") is None
    monkeypatch.delenv(precompile.HELPER_ENV)
    monkeypatch.setattr(os, "cpu_count", lambda: 1)
    assert precompile.start_helper("dop853") is None


def test_no_helper_from_a_frozen_or_embedding_application(monkeypatch):
    # its executable would start the application again, not Python
    monkeypatch.delenv(precompile.HELPER_ENV, raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    monkeypatch.setattr(sys, "executable", "/opt/app/myapp")
    assert precompile.start_helper("dop853") is None
    monkeypatch.setattr(sys, "executable", "/usr/bin/python3")
    monkeypatch.setattr(sys, "frozen", True, raising=False)
    assert precompile.start_helper("dop853") is None


def test_the_helper_runs_this_very_package_and_starts_no_helper_itself(monkeypatch):
    import subprocess

    import supervisory

    seen = {}

    def fake_popen(cmd, env, **kw):
        seen.update(cmd=cmd, env=env)
        return "proc"

    monkeypatch.delenv(precompile.HELPER_ENV, raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    monkeypatch.setenv("PYTHONPATH", "/elsewhere")
    monkeypatch.setattr(subprocess, "Popen", fake_popen)
    assert precompile.start_helper("dop853") == "proc"
    assert seen["cmd"][1:] == ["-m", "supervisory.engine.numba.precompile", "dop853"]
    root = str(Path(supervisory.__file__).resolve().parents[1])
    assert seen["env"]["PYTHONPATH"].split(os.pathsep) == [root, "/elsewhere"]
    assert seen["env"][precompile.HELPER_ENV] == "0"


def test_a_helper_that_cannot_start_is_no_error(monkeypatch):
    monkeypatch.delenv(precompile.HELPER_ENV, raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    monkeypatch.setattr(sys, "executable", "/nonexistent/python")
    assert precompile.start_helper("dop853") is None  # (Popen raises: no such file)


class _FakeDispatcher:
    def __init__(self, fail=False):
        self.overloads, self.fail, self.calls = {}, fail, []

        class _Stats:
            class cache_hits:  # noqa: N801 - numba's attribute name
                @staticmethod
                def total():
                    return 0
        self.stats = _Stats

    def compile(self, sig):
        self.calls.append(sig)
        if self.fail:
            raise TypeError("no such signature")
        self.overloads[sig] = object()


def test_compile_callees_stops_at_the_first_failure_and_skips_what_is_compiled():
    a, b, c = _FakeDispatcher(), _FakeDispatcher(fail=True), _FakeDispatcher()
    assert precompile.compile_callees([(a, (1,)), (b, (2,)), (c, (3,))]) == (1, 0)
    assert c.calls == []
    assert precompile.compile_callees([(a, (1,))]) == (1, 0) and a.calls == [(1,)]  # already in memory


def test_compile_kernel_without_a_helper_is_the_plain_compile(monkeypatch):
    k = _FakeDispatcher()
    monkeypatch.setattr(precompile, "is_cached", lambda fn, sig: None)  # cannot tell: no helper
    precompile.compile_kernel(k, ("sig",), "dop853")
    assert k.calls == [("sig",)]


def test_a_helper_that_fails_changes_nothing(monkeypatch):
    # a helper process that ends at once (here: an unknown copy) and callees that do not compile: the
    # kernel compiles all the same
    k, bad = _FakeDispatcher(), _FakeDispatcher(fail=True)
    monkeypatch.setattr(precompile, "is_cached", lambda fn, sig: False)
    monkeypatch.setattr(precompile, "_callees", lambda name: [(bad, (0,))])
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    monkeypatch.delenv(precompile.HELPER_ENV, raising=False)
    precompile.compile_kernel(k, ("sig",), "no-such-copy")
    assert k.calls == [("sig",)] and precompile.STATS["done"] == 0
    assert precompile.STATS["returncode"] is not None  # the helper process has ended


@pytest.mark.parametrize("argv, code", [([], 2), (["a", "b"], 2), (["no-such-copy"], 1)])
def test_the_helper_refuses_bad_arguments(argv, code):
    assert precompile.main(argv) == code


def test_is_cached_cannot_tell_without_a_disk_cache():
    assert precompile.is_cached(object(), ()) is None


# -- one compile per copy on the machine (several cold processes at once) ----------------------------------------

_HOLDER = textwrap.dedent("""
    import sys, time
    from supervisory.engine.numba import precompile
    fh, busy = precompile.try_lock(precompile.lock_path(sys.argv[1], sys.argv[2]))
    assert fh is not None and not busy
    print("held", flush=True)
    time.sleep(float(sys.argv[3]))
""")


def _hold(name, role, seconds):
    """A process holding copy ``name``'s ``role`` lock for ``seconds`` (returned once it holds it)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    p = subprocess.Popen([sys.executable, "-c", _HOLDER, name, role, str(seconds)], stdout=subprocess.PIPE,
                         text=True, env=env)
    assert p.stdout.readline().strip() == "held"
    return p


def test_a_process_waits_while_another_compiles_the_same_copy_and_not_past_its_limit():
    import time

    name = f"test-copy-{os.getpid()}"
    holder = _hold(name, "kernel", 1.5)
    t = time.monotonic()
    with precompile.machine_lock(name, wait_s=30.0) as waited:
        elapsed = time.monotonic() - t
        assert waited
    assert 1.0 < elapsed < 20.0  # it went on only once the other process (holding it 1.5 s) let go
    holder.wait(timeout=10)
    holder = _hold(name, "kernel", 10.0)
    t = time.monotonic()
    with precompile.machine_lock(name, wait_s=0.3) as waited:
        assert waited and holder.poll() is None  # the limit: on its own, although the other one still holds it
    assert time.monotonic() - t < 5.0
    holder.kill()
    holder.wait()
    with precompile.machine_lock(name) as waited:  # free: no wait
        assert not waited
        assert precompile.lock_busy(precompile.lock_path(name, "kernel")) is True  # (this process holds it)
    assert precompile.lock_busy(precompile.lock_path(name, "kernel")) is False


def test_the_locks_are_per_copy_role_and_cache(monkeypatch):
    from numba.core import config

    a = precompile.lock_path("dop853", "kernel")
    assert len({a, precompile.lock_path("generic", "kernel"), precompile.lock_path("dop853", "helper")}) == 3
    monkeypatch.setattr(config, "CACHE_DIR", "/some/other/cache")
    assert precompile.lock_path("dop853", "kernel") != a  # processes on another disk cache do not wait


def test_no_second_helper_for_a_copy_whose_helper_runs(monkeypatch):
    started = []
    monkeypatch.setattr(precompile, "is_cached", lambda fn, sig: False)
    monkeypatch.setattr(precompile, "_callees", lambda name: [(_FakeDispatcher(), (0,))])
    monkeypatch.setattr(precompile, "start_helper", lambda name: started.append(name))
    name = f"test-helper-{os.getpid()}"
    holder = _hold(name, "helper", 10.0)
    try:
        precompile.prestart(_FakeDispatcher(), ("sig",), name)
        assert started == []  # another process's helper is on it
        assert precompile.main([name]) == 3 or precompile._callees(name) is None
    finally:
        holder.kill()
        holder.wait()
    precompile.prestart(_FakeDispatcher(), ("sig",), name + "-free")
    assert started == [name + "-free"]
    precompile._STARTED.clear()


def test_a_helper_steps_aside_when_another_helper_holds_its_copy():
    holder = _hold("dop853", "helper", 20.0)
    try:
        env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
        r = subprocess.run([sys.executable, "-m", "supervisory.engine.numba.precompile", "dop853"], env=env,
                           timeout=120)
        assert r.returncode == 3
    finally:
        holder.kill()
        holder.wait()
