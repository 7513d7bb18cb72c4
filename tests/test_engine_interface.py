"""The one engine interface: run / run_batch / check, options checked first, one status table.

Every engine module (``engine.engine_module(name)``) has ``run(problem)``, ``run_batch(problem,
x0s, workers)`` and ``check(problem)``; ``scale.batch`` uses only those.  The method and the
engine are checked in ``prepare`` before any user function is called.  References: runs one by
one through the public ``simulate`` (a batch must give their numbers to the last bit) and the
package's own source tree read as text (no module outside ``engine/numba/`` imports its insides).
"""

from __future__ import annotations

import ast
import hashlib
import math
from pathlib import Path

import numpy as np
import pytest

import supervisory as sv
from supervisory.cases import lorenz as L
from supervisory.core.result import STATUS_NAMES, Status
from supervisory.engine import engine_module
from supervisory.engine.options import ENGINES
from supervisory.engine.problem import prepare

SRC = Path(sv.__file__).resolve().parent


def _scalar_system(calls):
    """x' = -x with an output that counts its calls (the probe would call it)."""

    def output(x):
        calls.append("output")
        return x

    return sv.SwitchedSystem({"decay": sv.Mode(lambda t, x, d: -x)}, output=output, n_state=1)


@pytest.mark.parametrize("engine", ENGINES)
def test_method_is_checked_before_any_user_function(engine):
    calls = []
    with pytest.raises(sv.ConfigError) as exc:
        sv.simulate(_scalar_system(calls), sv.FixedMode("decay"), [1.0], (0.0, 1.0), engine=engine, method="nope")
    assert exc.value.field == "method"
    assert calls == []  # the output was never probed


@pytest.mark.parametrize("entry", [sv.simulate, sv.simulate_batch])
def test_unknown_engine_is_one_check(entry):
    calls = []
    x0 = [1.0] if entry is sv.simulate else [[1.0]]
    with pytest.raises(sv.ConfigError) as exc:
        entry(_scalar_system(calls), sv.FixedMode("decay"), x0, (0.0, 1.0), engine="fortran")
    assert exc.value.field == "engine"
    assert "fortran" in str(exc.value) and all(e in str(exc.value) for e in ENGINES)
    assert calls == []


@pytest.mark.parametrize("engine", ENGINES)
def test_run_batch_is_the_runs_one_by_one(engine):
    """Each engine's run_batch gives, run for run, the metrics, counters and statuses of run()."""
    system = L.lorenz_system(True)
    sup = L.lorenz_supervisors(0.99)["supervisory"]
    rng = np.random.default_rng(7)
    X = L.initial_state("ic7") + rng.uniform(-1, 1, size=(3, 6))
    opts = dict(rtol=1e-8, atol=1e-10, settle_level=1.0, keep_log=False, n_samples=0)
    P = prepare(system, sup, X[0], (0.0, 3.0), opts, engine=engine)
    mod = engine_module(engine)
    cols = mod.run_batch(P, X, 2)
    for r in range(X.shape[0]):
        res = sv.simulate(system, sup, X[r], (0.0, 3.0), engine=engine, **opts)
        for k, v in cols.metrics.items():
            assert np.float64(v[r]).tobytes() == np.float64(res.metrics[k]).tobytes(), k
        assert cols.n_switches[r] == res.metrics["n_switches"]
        assert STATUS_NAMES[cols.status_code[r]] == res.status.value
        assert (cols.n_steps[r], cols.n_rhs[r]) == (res.n_steps, res.n_rhs)
        assert (cols.initial_interval[r], cols.final_interval[r]) == (res.initial_interval, res.final_interval)
    assert set(cols.metrics) == {"J_e", "J_a", "J_u", "peak_y", "peak_u", "min_gap", "t_final", "settle_time"}
    assert all(math.isfinite(v) for v in cols.metrics["J_e"])


def test_status_codes_are_the_status_order():
    """The compiled loop's ST_* codes index core.result.Status (the batch's status_code convention)."""
    from supervisory.engine.numba import layout

    for name in ("COMPLETED", "MAX_SWITCHES", "NON_FINITE", "STEP_SIZE", "BLOW_UP", "USER_ERROR"):
        assert STATUS_NAMES[getattr(layout, f"ST_{name}")] == Status[name].value
    assert layout.ST_LOG_FULL >= len(STATUS_NAMES)  # internal, never reported


def test_engine_stamp_covers_every_compiled_source():
    """An edit of any module of engine/numba (or of the rules it compiles) invalidates the kernel cache."""
    from supervisory.engine.numba import primitives

    numba_dir = SRC / "engine" / "numba"
    want = {str(p) for p in numba_dir.glob("*.py")} | {str(SRC / "engine" / f)
                                                       for f in ("logic.py", "tableaux.py", "dense_check.py")}
    want.add(str(SRC / "core" / "supervisors.py"))  # the supervisor kinds the rules compile in
    assert {str(Path(p).resolve()) for p in primitives.STAMP_SOURCES} == {str(Path(p).resolve()) for p in want}
    h = hashlib.sha256()
    for p in primitives.STAMP_SOURCES:
        h.update(Path(p).read_bytes())
    assert primitives.ENGINE_STAMP == h.digest()


def _imports(path: Path) -> list[str]:
    """The absolute module names ``path`` imports (relative imports resolved), anywhere in the file."""
    rel = path.relative_to(SRC.parent).with_suffix("")
    pkg = list(rel.parts[:-1]) if rel.name != "__init__" else list(rel.parts[:-1])
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = pkg[: len(pkg) - node.level + 1] if node.level else []
            mod = ".".join(base + ([node.module] if node.module else []))
            out.append(mod)
            out += [f"{mod}.{a.name}" for a in node.names]
    return out


def test_no_module_outside_engine_numba_reaches_inside_it():
    """Outside engine/numba/, the compiled engine is reached only as the package (run, run_batch, check)."""
    inside = SRC / "engine" / "numba"
    offenders = []
    for path in SRC.rglob("*.py"):
        if inside in path.parents:
            continue
        for name in _imports(path):
            if name.startswith("supervisory.engine.numba.") and name.split(".")[3] not in (
                    "run", "run_batch", "check", "COMPILE_STATS"):
                offenders.append(f"{path.relative_to(SRC)}: {name}")
    assert offenders == []


def test_a_slow_first_compile_says_so(caplog):
    """The notice: one line when the work takes longer than its threshold, one with the time; none when quick."""
    import logging
    import time as _time

    from supervisory.engine.notice import compiling

    with caplog.at_level(logging.WARNING, logger="supervisory"):
        with compiling("a thing", "slow the first time", after=0.05):
            _time.sleep(0.3)
        with compiling("a quick thing", "fast", after=5.0):
            pass
    msgs = [r.getMessage() for r in caplog.records]
    assert msgs[0].startswith("supervisory: compiling a thing (slow the first time")
    assert msgs[1].startswith("supervisory: compiled a thing in ")
    assert len(msgs) == 2
