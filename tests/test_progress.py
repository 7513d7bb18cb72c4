"""Progress (issue 18): batches in pieces give the same numbers, the live line on a terminal stderr only.

* ``simulate_batch(..., progress=)`` runs the batch in pieces and reports ``(done, total)``: the
  results are bit-identical to the batch in one piece (and with per-run parameters);
* :class:`supervisory.app.progress.Progress` draws on a terminal console only, and is off when
  disabled;
* the CLI in a pseudo-terminal: its stages appear on stderr while stdout gets the table; nothing
  on stderr with ``--quiet`` or ``--format json``.
"""

from __future__ import annotations

import io
import os
import subprocess
import sys

import numpy as np
import pytest

import supervisory as sv
from supervisory.cases import lorenz as L
from supervisory.scale.batch import progress_pieces

T_SPAN = (0.0, 2.0)
KW = dict(rtol=1e-9, atol=1e-12)


def _states(n, seed=3):
    rng = np.random.default_rng(seed)
    return np.column_stack([np.tile(L.MASTER0, (n, 1)), rng.uniform(-5.0, 5.0, (n, 3))])


def _same_batch(a, b):
    assert set(a.metrics) == set(b.metrics)
    for k in a.metrics:
        np.testing.assert_array_equal(a.metrics[k], b.metrics[k], err_msg=k)
    for f in ("n_switches", "status_code", "n_steps", "n_rhs", "initial_interval", "final_interval", "x0"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    assert list(a.status) == list(b.status)


@pytest.mark.parametrize("engine", ["numba", "scipy"])
def test_batch_in_pieces_is_bit_identical(engine):
    n = 37 if engine == "numba" else 9
    X = _states(n)
    sup = L.lorenz_supervisors(0.99)["supervisory"]
    system = L.lorenz_system(True)
    seen = []
    whole = sv.simulate_batch(system, sup, X, T_SPAN, engine=engine, workers=2, **KW)
    parts = sv.simulate_batch(system, sup, X, T_SPAN, engine=engine, workers=1 if engine == "scipy" else 2,
                              progress=lambda d, t: seen.append((d, t)), **KW)
    _same_batch(whole, parts)
    pieces = progress_pieces(n, 1 if engine == "scipy" else 2)
    assert len(pieces) > 1  # really in pieces
    assert seen[0] == (0, n) and seen[-1] == (n, n)
    assert [d for d, _ in seen] == sorted(d for d, _ in seen) and {t for _, t in seen} == {n}
    assert len(seen) == len(pieces) + 1


def test_batch_with_params_in_pieces_is_bit_identical():
    n = 20
    X = _states(n, seed=5)
    sup = L.lorenz_supervisors(0.99)["supervisory"]
    params = {"disturbed": [bool(k % 3 == 0) for k in range(n)]}
    seen = []
    whole = sv.simulate_batch(L.lorenz_system, sup, X, T_SPAN, params=params, workers=2, **KW)
    parts = sv.simulate_batch(L.lorenz_system, sup, X, T_SPAN, params=params, workers=2,
                              progress=lambda d, t: seen.append((d, t)), **KW)
    _same_batch(whole, parts)
    assert seen[-1] == (n, n) and all(t == n for _, t in seen)
    assert [d for d, _ in seen] == sorted(d for d, _ in seen)


@pytest.mark.parametrize("runs,workers", [(1, 1), (7, 2), (1000, 2), (1001, 8), (50_000, 2)])
def test_progress_pieces_cover_every_run_once(runs, workers):
    pieces = progress_pieces(runs, workers)
    covered = np.concatenate([np.arange(runs)[p] for p in pieces])
    np.testing.assert_array_equal(covered, np.arange(runs))
    assert len(pieces) <= 101
    assert all(p.stop - p.start >= min(runs, 4 * workers) for p in pieces[:-1])


def test_batch_progress_must_be_callable():
    with pytest.raises(sv.ConfigError, match="progress"):
        sv.simulate_batch(L.lorenz_system(False), L.lorenz_supervisors(0.99)["supervisory"], _states(2), T_SPAN,
                          progress=3, **KW)


def _console(terminal: bool):
    from rich.console import Console

    buf = io.StringIO()
    return Console(file=buf, force_terminal=terminal, width=120), buf


def test_progress_draws_on_a_terminal_only():
    from supervisory.app.progress import Progress

    con, buf = _console(True)
    with Progress("job", console=con, unit="chunks") as pr:
        assert pr.stages() is not None and pr.chunks() is not None
        pr.stage("first stage")
        pr.chunks(runs_per_step=10)(3, 8)
        pr.log("a notice")
    out = buf.getvalue()
    assert "job [1] first stage" in out and "3/8 chunks" in out and "runs/s" in out and "a notice" in out


def test_compile_notices_show_while_they_last_then_the_stage_again():
    import logging

    from supervisory.app.progress import Progress

    con, buf = _console(True)
    log = logging.getLogger("supervisory")
    with Progress("job", console=con) as pr:
        pr.stage("ensemble")
        log.warning("supervisory: compiling the kernel (first run; cached) ...")
        assert pr._live.tasks[0].description == "job: compiling the kernel ..."
        log.warning("supervisory: compiled the kernel in 1.0 s")
        assert pr._live.tasks[0].description == "job [1] ensemble"
        assert pr.n_stages == 1
    assert "compiled the kernel in 1.0 s" in buf.getvalue()
    assert pr._handler is None and all(type(h).__name__ != "_ToDisplay" for h in log.handlers)  # removed
    for terminal, enabled in ((False, True), (True, False)):
        con, buf = _console(terminal)
        with Progress("job", console=con, enabled=enabled) as pr:
            assert pr.stages() is None and pr.chunks() is None
            pr.stage("x")
            pr.update(1, 2)
        assert buf.getvalue() == ""


def test_rate_and_time_left_count_from_the_first_report():
    from supervisory.app.progress import _counts

    c = _counts(6, 10, 4, 2.0, "chunks", None)  # 2 chunks in 2 s after 4 resumed ones
    assert c["count"].startswith("6/10 chunks, 1 chunks/s") and c["eta"] == "~4 s left"
    assert _counts(10, 10, 0, 5.0, "runs", None)["eta"] == ""
    assert "50 runs/s" in _counts(5, 10, 0, 1.0, "chunks", 10)["count"]


def _cli_on_a_terminal(args, timeout=300):
    """Run the CLI with stderr on a pseudo-terminal; returns (stdout, what the terminal got)."""
    master, slave = os.openpty()
    env = {**os.environ, "COLUMNS": "160", "TERM": "xterm"}
    p = subprocess.Popen([sys.executable, "-m", "supervisory.app.cli", *args], stdout=subprocess.PIPE,
                         stderr=slave, env=env)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 65536)
        except OSError:  # the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    out = p.stdout.read().decode()
    p.wait(timeout)
    os.close(master)
    return out, b"".join(chunks).decode(errors="replace")


def test_cli_shows_its_stages_on_a_terminal_stderr():
    out, term = _cli_on_a_terminal(["reproduce", "pendulum", "--no-figures"])
    assert "hybrid" in out  # the table went to stdout
    for k, name in enumerate(("slow", "median", "fast", "hybrid"), start=1):
        assert f"reproduce pendulum [{k}] {name}" in term, term[-2000:]
    out_q, term_q = _cli_on_a_terminal(["reproduce", "pendulum", "--no-figures", "--quiet"])
    assert term_q.strip() == "" and "hybrid" in out_q
    out_j, term_j = _cli_on_a_terminal(["reproduce", "pendulum", "--no-figures", "--format", "json"])
    assert term_j.strip() == "" and '"observers"' in out_j


def test_cli_sweep_shows_chunks_and_rate_on_a_terminal():
    out, term = _cli_on_a_terminal(["sweep", "lorenz", "--runs", "40", "--chunk", "10", "--horizon", "2"])
    assert "r=0.99" in out
    assert "sweep lorenz: 40 runs x 1 supervisors" in term
    assert "/4 chunks" in term and "runs/s" in term, term[-2000:]
