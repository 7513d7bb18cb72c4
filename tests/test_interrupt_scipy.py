"""Ctrl-C during a run of the scipy engine: the run ends after its current step, with its partial result.

Each case runs in a child process (a stray KeyboardInterrupt must not reach this test session): the child
prints ``ready`` and starts a run that would take hours; the parent sends SIGINT a moment later and reads
what the child saw.  Reference: wall-clock bounds far below the length of the interrupted run, and the
independent switch-log checker on the partial result.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest
from interrupt_helpers import child_env, signal_child

PRELUDE = textwrap.dedent("""
    import json, math, sys, time
    import numpy as np
    import supervisory as sv
    from supervisory.cases import lorenz as L
    system = L.lorenz_system(False)
    sup = L.lorenz_supervisors(0.99)["supervisory"]
    x0 = L.initial_state("ic7")
    long = dict(engine="scipy", rtol=1e-9, atol=1e-12, max_steps=10**12, max_switches=10**12)
    sv.simulate(system, sup, x0, (0.0, 0.5), engine="scipy", rtol=1e-9, atol=1e-12)
""")


def _run_child(body: str, signals: int = 1, delay: float = 1.5, timeout: float = 240.0):
    """``PRELUDE + body`` in a child (:func:`interrupt_helpers.signal_child`): its last JSON line or ``None``, the
    seconds from the first signal to its exit, its return code and its stderr."""
    return signal_child(PRELUDE, body, delay, signals=signals, timeout=timeout)


def test_single_run_interrupted_keeps_a_consistent_partial_result():
    rep, took, rc, err = _run_child("""
        try:
            sv.simulate(system, sup, x0, (0.0, 1e7), **long)
            print(json.dumps({"raised": None}))
        except sv.Interrupted as exc:
            p = exc.partial
            chk = sv.check_switch_log(p, sup)
            print(json.dumps({"raised": type(exc).__name__, "keyboard": isinstance(exc, KeyboardInterrupt),
                              "status": p.status.value, "t_final": p.metrics["t_final"], "n_steps": p.n_steps,
                              "n_switches": p.n_switches, "J_e": p.metrics["J_e"], "message": p.message,
                              "log_ok": bool(chk.ok), "last_switch": float(p.switches.t[-1]),
                              "t_last_sample": float(p.t[-1]), "x_finite": bool(np.isfinite(p.x).all()),
                              "handler_back": __import__("signal").getsignal(2) is __import__("signal").default_int_handler}))
    """)
    assert rep is not None, err
    assert rep["raised"] == "Interrupted" and rep["keyboard"] is True
    assert rep["status"] == "interrupted" and "interrupted (Ctrl-C) at t=" in rep["message"]
    assert 0.5 < rep["t_final"] < 1e7 and rep["n_steps"] > 0 and rep["n_switches"] > 0
    assert rep["log_ok"] is True and rep["last_switch"] <= rep["t_final"]
    assert rep["t_last_sample"] <= rep["t_final"] and rep["x_finite"] is True
    assert rep["J_e"] > 0.0
    assert rep["handler_back"] is True
    assert took < 30.0


def test_a_long_segment_without_switches_stops_too():
    rep, took, rc, err = _run_child("""
        name = next(iter(system.modes))
        try:
            sv.simulate(system, sv.FixedMode(name), x0, (0.0, 1e7), **long)
            print(json.dumps({"raised": None}))
        except sv.Interrupted as exc:
            p = exc.partial
            print(json.dumps({"raised": "Interrupted", "status": p.status.value, "n_switches": p.n_switches,
                              "t_final": p.metrics["t_final"], "n_steps": p.n_steps}))
    """)
    assert rep is not None, err
    assert rep["raised"] == "Interrupted" and rep["status"] == "interrupted" and rep["n_switches"] == 0
    assert 0.0 < rep["t_final"] < 1e7 and rep["n_steps"] > 0
    assert took < 30.0


_TRIPS = textwrap.dedent("""
    import dataclasses, json, signal
    import numpy as np
    import supervisory as sv
    from supervisory.cases import lorenz as L

    def tripping(system, T, box):  # the first rhs call at t >= T raises SIGINT in this process (a Ctrl-C then)
        def wrap(rhs):
            def f(t, x, d):
                if not box and t >= T:
                    box.append(t)
                    signal.raise_signal(signal.SIGINT)
                return rhs(t, x, d)
            return f
        return dataclasses.replace(system, modes={nm: dataclasses.replace(m, rhs=wrap(m.rhs))
                                                  for nm, m in system.modes.items()})

    sup = sv.SampledSupervisor(L.lorenz_supervisors(0.99)["supervisory"], period=0.01, delay=0.005,
                               quantization=1e-4, noise=1e-3, seed=1)
    out = []
    for T in [0.5346, *np.linspace(0.05, 2.0, 40)]:
        box = []
        try:
            r = sv.simulate(tripping(L.lorenz_system(False), float(T), box), sup, L.initial_state("ic7"), (0.0, 2.5),
                            engine="scipy", rtol=1e-9, atol=1e-12)
            out.append([float(T), "completed", True])
        except sv.Interrupted as exc:
            p = exc.partial
            out.append([float(T), p.status.value, bool(sv.check_switch_log(p, sup).ok)])
    print(json.dumps(out))
""")


def test_a_sampled_run_with_a_delay_stops_only_where_its_log_is_complete():
    """A stop at a delayed decision's effect instant applies that decision first (else the checker counts a
    switch missing): Ctrl-C raised from the right-hand side at many times, each partial checked."""
    env = child_env()
    done = subprocess.run([sys.executable, "-c", _TRIPS], capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert len(out) == 41 and all(status == "interrupted" for _, status, _ in out), out
    bad = [T for T, _, ok in out if not ok]
    assert bad == [], bad


def test_batch_interrupted_without_partial_columns():
    rep, took, rc, err = _run_child("""
        try:
            sv.simulate_batch(system, sup, np.tile(x0, (3, 1)), (0.0, 1e7), **long)
            print(json.dumps({"raised": None}))
        except sv.Interrupted as exc:
            print(json.dumps({"raised": type(exc).__name__, "partial": exc.partial is None, "message": str(exc)}))
    """)
    assert rep is not None, err
    assert rep == {"raised": "Interrupted", "partial": True, "message": "interrupted: the batch of 3 runs stopped"}
    assert took < 30.0


@pytest.mark.parametrize("engine", ["scipy", "numba"])
def test_a_batch_with_progress_stopped_between_pieces_is_interrupted(engine):
    """Ctrl-C between two pieces of a batch with a progress callback (no run going on) stops the batch as
    Ctrl-C inside a piece does: Interrupted, the whole batch named, no partial columns."""
    code = PRELUDE + textwrap.dedent(f"""
        import signal
        hit = []
        def prog(done, total):
            if 0 < done < total and not hit:
                hit.append(done)
                signal.raise_signal(signal.SIGINT)  # a Ctrl-C between two pieces
        try:
            sv.simulate_batch(system, sup, np.tile(x0, (24, 1)), (0.0, 0.05), engine="{engine}", workers=1,
                              progress=prog, rtol=1e-9, atol=1e-12)
            print(json.dumps({{"raised": None}}))
        except sv.Interrupted as exc:
            print(json.dumps({{"raised": "Interrupted", "message": str(exc), "partial": exc.partial is None}}))
        except KeyboardInterrupt:
            print(json.dumps({{"raised": "KeyboardInterrupt"}}))
    """)
    env = child_env()
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    rep = json.loads(done.stdout.strip().splitlines()[-1])
    assert rep == {"raised": "Interrupted", "message": "interrupted: the batch of 24 runs stopped", "partial": True}


def test_a_second_ctrl_c_stops_a_user_function_that_never_returns():
    rep, took, rc, err = _run_child("""
        def hanging(rhs):
            def hang(t, x, d):
                if t > 0.1:
                    while True:
                        time.sleep(0.01)
                return rhs(t, x, d)
            return hang
        modes = {nm: sv.Mode(hanging(md.rhs), md.control) for nm, md in system.modes.items()}
        import dataclasses
        stuck = dataclasses.replace(system, modes=modes)
        try:
            sv.simulate(stuck, sup, x0, (0.0, 10.0), engine="scipy")
            print(json.dumps({"raised": None}))
        except sv.Interrupted:
            print(json.dumps({"raised": "Interrupted"}))
        except KeyboardInterrupt:
            print(json.dumps({"raised": "KeyboardInterrupt"}))
    """, signals=2)
    assert rep == {"raised": "KeyboardInterrupt"}, err
    assert took < 30.0


def test_a_user_handler_is_left_alone():
    rep, took, rc, err = _run_child("""
        import signal
        class Mine(BaseException):  # (an Exception raised while a user function runs is that function's failure)
            pass
        def mine(signum, frame):
            raise Mine()
        signal.signal(signal.SIGINT, mine)
        try:
            sv.simulate(system, sup, x0, (0.0, 1e7), **long)
            print(json.dumps({"raised": None}))
        except Mine:
            print(json.dumps({"raised": "Mine", "handler_kept": signal.getsignal(signal.SIGINT) is mine}))
    """)
    assert rep == {"raised": "Mine", "handler_kept": True}, err


def test_a_run_on_another_thread_is_not_deferred():
    code = textwrap.dedent("""
        import threading, signal
        from supervisory.engine import sigint
        seen = {}
        def work():
            with sigint.deferred() as pending:
                seen["handler"] = signal.getsignal(signal.SIGINT) is signal.default_int_handler
                seen["pending"] = pending
        th = threading.Thread(target=work); th.start(); th.join()
        with sigint.deferred() as pending:
            seen["main_replaced"] = signal.getsignal(signal.SIGINT) is not signal.default_int_handler
            signal.raise_signal(signal.SIGINT)
            seen["noted"] = list(pending)
        seen["restored"] = signal.getsignal(signal.SIGINT) is signal.default_int_handler
        def own(signum, frame):
            pass
        with sigint.deferred():
            signal.signal(signal.SIGINT, own)
        seen["own_kept"] = signal.getsignal(signal.SIGINT) is own
        print(seen)
    """)
    env = child_env()
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == str({"handler": True, "pending": [], "main_replaced": True, "noted": [True],
                                       "restored": True, "own_kept": True})


@pytest.mark.parametrize("where", ["scipy"])
def test_without_a_signal_the_result_is_unchanged(where):
    import numpy as np

    import supervisory as sv
    from supervisory.cases import lorenz as L

    system = L.lorenz_system(False)
    sup = L.lorenz_supervisors(0.99)["supervisory"]
    a = sv.simulate(system, sup, L.initial_state("ic7"), (0.0, 2.0), engine=where, rtol=1e-8, atol=1e-10)
    assert a.status.value == "completed"
    b = sv.simulate(system, sup, L.initial_state("ic7"), (0.0, 2.0), engine=where, rtol=1e-8, atol=1e-10)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.switches.t, b.switches.t)
