"""Ctrl-C (SIGINT) inside a compiled run: the run stops within moments, with its partial result.

Each case runs in a child process (a stray KeyboardInterrupt must not reach this test session): the child
warms the kernel on a short run, prints ``ready``, then starts a run that would take hours; the parent sends
SIGINT a moment later and reads what the child saw.  Reference: wall-clock bounds far below the length of the
interrupted run (minutes to hours), not timings of the code under test.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest
from interrupt_helpers import child_env, signal_child

PRELUDE = textwrap.dedent("""
    import json, sys, time
    import numpy as np
    import supervisory as sv
    from supervisory.cases import lorenz as L
    system = L.lorenz_system(False)
    sup = L.lorenz_supervisors(0.99)["supervisory"]
    x0 = L.initial_state("ic7")
    long = dict(engine="numba", rtol=1e-9, atol=1e-12, max_steps=10**12, max_switches=10**12)
    sv.simulate(system, sup, x0, (0.0, 1.0), engine="numba", rtol=1e-9, atol=1e-12)
    sv.simulate_batch(system, sup, np.tile(x0, (2, 1)), (0.0, 1.0), engine="numba", rtol=1e-9, atol=1e-12, workers=1)
""")


def _run_child(body: str, delay: float = 1.0, timeout: float = 240.0) -> tuple[dict, float, str]:
    """Run ``PRELUDE + body`` in a child; SIGINT ``delay`` s after it prints ``ready``.

    Returns the child's last JSON line, the seconds from the signal to the child's exit, and its stderr.
    """
    rep, took, _rc, err = signal_child(PRELUDE, body, delay, timeout=timeout)
    assert rep is not None, f"no report from the child; stderr:\n{err}"
    return rep, took, err


def test_single_run_interrupted_keeps_partial_result():
    rep, took, err = _run_child("""
        t0 = time.monotonic()
        try:
            sv.simulate(system, sup, x0, (0.0, 1e7), n_samples=3, **long)
            print(json.dumps({"raised": None}))
        except sv.Interrupted as exc:
            p = exc.partial
            chk = sv.check_switch_log(p, sup)
            print(json.dumps({"raised": type(exc).__name__, "keyboard": isinstance(exc, KeyboardInterrupt),
                              "status": p.status.value, "t_final": p.metrics["t_final"], "n_steps": p.n_steps,
                              "n_switches": p.n_switches, "J_e": p.metrics["J_e"], "message": p.message,
                              "log_ok": bool(chk.ok), "last_switch": float(p.switches.t[-1])}))
        except KeyboardInterrupt as exc:  # (reported for the assertion below: not inside the compiled run)
            import traceback
            print(json.dumps({"raised": "KeyboardInterrupt", "where": traceback.format_exc()[-800:]}))
    """, delay=2.0)
    assert rep["raised"] == "Interrupted" and rep["keyboard"], (rep, err)
    assert took < 10.0, f"the run went on {took:.1f} s after Ctrl-C"
    assert rep["status"] == "interrupted"
    # the run had advanced (about 4000 time units a second) and stopped far before its horizon
    assert 1.0 < rep["t_final"] < 1e7
    assert rep["n_steps"] > 1000 and rep["n_switches"] > 100
    assert rep["last_switch"] <= rep["t_final"]
    assert rep["log_ok"], "the partial switch log breaks the supervisor's rules"
    assert 0.0 < rep["J_e"] < 1e6
    assert f"t={rep['t_final']:.17g}" in rep["message"]


@pytest.mark.parametrize("workers", [1, 2])
def test_batch_interrupted(workers):
    rep, took, err = _run_child(f"""
        X = np.tile(x0, (4, 1))
        try:
            sv.simulate_batch(system, sup, X, (0.0, 1e6), workers={workers}, **long)
            print(json.dumps({{"raised": None}}))
        except sv.Interrupted as exc:
            print(json.dumps({{"raised": type(exc).__name__, "partial": exc.partial is None}}))
    """)
    assert rep == {"raised": "Interrupted", "partial": True}, err
    # a run of the batch takes minutes: the worker threads (which see no signal) were stopped too
    assert took < 10.0, f"the batch went on {took:.1f} s after Ctrl-C"


def test_other_signal_handler_exception_passes_through_unchanged():
    # an alarm whose handler raises TimeoutError inside the compiled run: that exception, as it is, and the run
    # is not started again (the rerun for a user function's exception would run to the horizon)
    rep, took, err = _run_child("""
        import signal
        def on_alarm(signum, frame):
            raise TimeoutError("too slow")
        signal.signal(signal.SIGALRM, on_alarm)
        signal.setitimer(signal.ITIMER_REAL, 0.5)
        t0 = time.monotonic()
        try:
            sv.simulate(system, sup, x0, (0.0, 1e7), **long)
            print(json.dumps({"raised": None}))
        except TimeoutError as exc:
            print(json.dumps({"raised": type(exc).__name__, "text": str(exc), "after": time.monotonic() - t0}))
        except BaseException as exc:
            print(json.dumps({"raised": type(exc).__name__, "text": str(exc)}))
    """, delay=3.0)
    assert rep["raised"] == "TimeoutError" and rep["text"] == "too slow", err
    assert rep["after"] < 3.0


def test_cli_run_interrupted_one_line_exit_130(tmp_path):
    scen = tmp_path / "long.toml"
    scen.write_text(textwrap.dedent("""
        [system]
        case = "lorenz"
        [supervisor]
        kind = "hysteresis"
        entry_ratio = 0.99
        [run]
        x0 = [0.1, 0.0, 0.0, -1.0, 1.0, -1.0]
        t_span = [0.0, 1e7]
        engine = "numba"
        [run.options]
        rtol = 1e-9
        atol = 1e-12
        max_steps = 1000000000000
        max_switches = 1000000000000
    """))
    rep, took, err = _run_child(f"""
        from supervisory.app.cli import main
        rc = main(["run", {str(scen)!r}])
        print(json.dumps({{"rc": rc}}))
    """, delay=2.0)
    assert rep["rc"] == 130, err
    assert took < 10.0
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1] == "error: interrupted"


def test_batch_on_threads_stops_when_another_handler_raises():
    # an alarm's TimeoutError in the main thread while it waits for the worker threads: raised as it is, and
    # the workers stop too (they see no signal; the batch's stop flag), no thread left running
    # (the alarm at several moments: while the batch is set up, while its threads start, while they run)
    rep, took, err = _run_child("""
        import signal, threading
        def on_alarm(signum, frame):
            raise TimeoutError("too slow")
        signal.signal(signal.SIGALRM, on_alarm)
        out = {}
        for delay in (0.0005, 0.002, 0.01, 0.05, 0.5):
            signal.setitimer(signal.ITIMER_REAL, delay)
            try:
                sv.simulate_batch(system, sup, np.tile(x0, (4, 1)), (0.0, 1e6), workers=2, **long)
                raised = None
            except TimeoutError as exc:
                raised = type(exc).__name__
            # (the workers have ended their runs when the batch raises; their threads' own teardown may take a
            # moment more: a bound far below a run of the batch, which takes minutes)
            give_up = time.monotonic() + 2.0
            while threading.active_count() > 1 and time.monotonic() < give_up:
                time.sleep(0.01)
            left = [t.name for t in threading.enumerate() if t is not threading.main_thread()]
            out[str(delay)] = [raised, left]
        print(json.dumps(out))
    """, delay=20.0)
    assert rep and all(v == ["TimeoutError", []] for v in rep.values()), (rep, err)


def test_only_a_run_on_the_main_thread_looks_for_signals(monkeypatch):
    # elsewhere the look would take the GIL for nothing, and wait for it behind a busy thread: the run on
    # another thread gets the options with OI_POLL = 0 (what the kernel reads, events._interrupted)
    import threading

    import numpy as np

    import supervisory as sv
    from supervisory.cases import lorenz as L
    from supervisory.engine.numba import driver
    from supervisory.engine.numba.layout import OI_POLL
    from supervisory.engine.problem import prepare

    P = prepare(L.lorenz_system(False), L.lorenz_supervisors(0.99)["supervisory"], L.initial_state("ic7"),
                (0.0, 1.0), dict(rtol=1e-6, atol=1e-9), engine="numba")
    a = driver.prepare_arrays(P)
    seen = []

    class Stop(Exception):
        pass

    def fake_core(*args):
        seen.append(int(args[2 + len(a["args_tab"]) - 1][OI_POLL]))  # (fns, sysj, *head: opt_i last)
        raise Stop

    monkeypatch.setattr(driver, "_entry", lambda *k: fake_core)
    monkeypatch.setattr(driver, "_table_address", lambda s: 0)
    te = np.zeros(1)

    def call():
        try:
            driver.run_core(P, a, None, np.array(P.x0), te, np.empty((1, 3)), np.empty(1))
        except Exception as exc:  # (the kernel's exception, marked as one from inside the kernel)
            assert isinstance(exc.__cause__, Stop)

    call()
    th = threading.Thread(target=call)
    th.start()
    th.join()
    assert seen == [1, 0]
    assert int(a["opt_i"][OI_POLL]) == 1  # the cached options themselves are unchanged
    del sv


def test_ctrl_c_dropped_by_a_ctypes_callback_during_a_compile_still_stops_it():
    # numba runs Python code in ctypes callbacks while it compiles; a KeyboardInterrupt raised there is printed
    # and dropped ("Exception ignored on calling ctypes callback function") and the compile went on
    env = child_env()
    code = textwrap.dedent("""
        import ctypes, json, os, signal, time
        from supervisory.engine.notice import compiling
        @ctypes.CFUNCTYPE(None)
        def callback():
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(10**6):  # the handler runs here, inside the callback
                pass
        out = {}
        try:
            with compiling("a test", "never", after=100.0):
                callback()
                out["after_callback"] = True
            out["raised"] = None
        except KeyboardInterrupt:
            out["raised"] = "KeyboardInterrupt"
        out["handler_back"] = signal.getsignal(signal.SIGINT) is signal.default_int_handler
        print(json.dumps(out))
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    rep = json.loads(out.stdout.strip().splitlines()[-1])
    assert "Exception ignored" in out.stderr  # (the drop this guards against did happen)
    assert rep == {"after_callback": True, "raised": "KeyboardInterrupt", "handler_back": True}, out.stderr


def test_interrupted_pickles_with_its_partial_result():
    import pickle

    import supervisory as sv

    e = sv.Interrupted("interrupted (Ctrl-C) at t=1", partial={"t_final": 1.0})
    back = pickle.loads(pickle.dumps(e))
    assert isinstance(back, KeyboardInterrupt) and str(back) == str(e) and back.partial == {"t_final": 1.0}


def test_python_dash_m_runs_the_cli():
    env = child_env()
    out = subprocess.run([sys.executable, "-m", "supervisory", "--help"], capture_output=True, text=True, env=env,
                         timeout=120)
    assert out.returncode == 0 and "run" in out.stdout, out.stderr


def test_an_exception_of_the_python_code_around_the_kernel_is_not_taken_for_a_user_functions(monkeypatch):
    # an alarm's handler can raise in the Python code of run() around the kernel: that exception as it is, and
    # no rerun with the guarded system function (which is for a user function's exception inside the kernel)
    import supervisory as sv
    from supervisory.cases import lorenz as L
    from supervisory.engine.numba import driver

    guarded = []
    real = driver.compile_system
    monkeypatch.setattr(driver, "compile_system", lambda P, guarded_=False, **kw: (
        guarded.append(kw.get("guarded", guarded_)), real(P, **kw))[1])

    def alarm_in_python(*args, **kw):
        raise TimeoutError("an alarm in Python code")

    monkeypatch.setattr(driver, "run_core", alarm_in_python)
    with pytest.raises(TimeoutError, match="an alarm in Python code"):
        sv.simulate(L.lorenz_system(False), L.lorenz_supervisors(0.99)["supervisory"], L.initial_state("ic7"),
                    (0.0, 1.0), engine="numba", rtol=1e-6, atol=1e-9)
    assert True not in guarded


def test_ctrl_c_while_the_log_grows_ends_the_run_with_its_partial_result(monkeypatch):
    # Ctrl-C can arrive in the Python code between two kernel calls (the log full, grown, the run resumed):
    # there too it ends the run with its outputs, never as a bare KeyboardInterrupt out of run_core
    import numpy as np

    from supervisory.cases import lorenz as L
    from supervisory.engine.numba import driver
    from supervisory.engine.numba.layout import I_NSW, I_STATUS, ST_COMPLETED, ST_INTERRUPTED
    from supervisory.engine.problem import prepare

    system, sup = L.lorenz_system(False), L.lorenz_supervisors(0.99)["supervisory"]
    P = prepare(system, sup, L.initial_state("ic7"), (0.0, 30.0), {}, engine="numba")
    a, sysfn = driver.prepare_arrays(P), driver.compile_system(P)
    te = np.zeros(0)
    real, calls = driver._grown, []

    def grown_then_ctrl_c(log, cap, nl):
        calls.append(nl)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(log, cap, nl)

    monkeypatch.setattr(driver, "_grown", grown_then_ctrl_c)
    with pytest.raises(driver._SignalRaised) as ei:
        driver.run_core(P, a, sysfn, np.array(P.x0), te, np.empty((0, 3)), np.empty(0), log_cap=8)
    assert isinstance(ei.value.exc, KeyboardInterrupt) and calls[2] == calls[1]  # (the growth itself retried)
    fo, io, log = ei.value.outputs[:3]
    assert int(io[I_STATUS]) in (ST_INTERRUPTED, ST_COMPLETED)
    nsw = int(io[I_NSW])
    assert nsw >= calls[1] and np.all(np.diff(log[0][:nsw]) > 0)
    assert int(a["opt_i"][driver.OI_ABORT]) == 0  # (the request's own options untouched)
