"""Long runs (docs/numerics.md, "Long runs"): a relay oscillator with many switches, on every engine.

Two scalar linear modes, ``x' = 10 x`` below ``Δ1 = 1`` and ``x' = -10 x`` above, with
``χ0 = 1/2`` and ``x0 = 1/2``: every half period lasts ``h = ln 2 / 10`` and the j-th switch
is at ``t_j = j h`` exactly (closed form).  The horizon ``(N + 1/2) h`` holds exactly N switches.

Sizes: the compiled engine runs the issue's 10^5 switches.  The scipy engine costs about 1 ms
per switch at these tolerances, so its variant uses 4,000 switches for the count and times and
600 vs 6,000 for the memory check (about 10 s together); the run-time-is-linear check is a
benchmark (benchmarks/relay.py), not a test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import supervisory as sv
from reliability_helpers import scalar_linear_system

H = math.log(2.0) / 10.0
SYS = scalar_linear_system({"up": 10.0, "down": -10.0})
SUP = sv.HysteresisSupervisor(sv.Partition([1.0], ["up", "down"], entry=[0.5]))
TOL = dict(rtol=1e-11, atol=1e-13)

N_TIMES = {"scipy": 4_000, "numba": 100_000}
N_MEMORY = {"scipy": (600, 6_000), "numba": (10_000, 100_000)}


def relay(n, engine, tol=TOL, **kw):
    return sv.simulate(SYS, SUP, [0.5], (0.0, (n + 0.5) * H), engine=engine, max_switches=n + 10, **tol, **kw)


def test_relay_exact_switch_count_and_closed_form_times(engine):
    n = N_TIMES[engine]
    res = relay(n, engine, n_samples=101)
    assert res.status is sv.Status.COMPLETED
    assert len(res.switches) == n
    assert res.metrics["n_switches"] == n
    ref = H * np.arange(1, n + 1)
    err = np.abs(res.switches.t - ref)
    assert err[-100:].max() <= 1e-6, err[-100:].max()  # at the end of the run
    assert err.max() <= 1e-6
    assert list(res.switches.to_interval[:4]) == [1, 0, 1, 0]
    assert np.all(res.switches.to_interval[1::2] == 0) and np.all(res.switches.to_interval[0::2] == 1)
    assert res.metrics["min_gap"] == pytest.approx(H, abs=1e-6)
    assert sv.check_switch_log(res, SUP).ok


def _status_kb(key):
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(key + ":"):
                return int(line.split()[1])
    raise RuntimeError(key)


def _peak_rss_growth_kb(fn):
    """Peak resident memory above the current one while ``fn`` runs (VmHWM reset via clear_refs)."""
    with open("/proc/self/clear_refs", "w") as fh:
        fh.write("5")  # reset the peak RSS (Linux >= 4.0)
    base = _status_kb("VmRSS")
    out = fn()
    return _status_kb("VmHWM") - base, out


def test_relay_memory_flat_when_only_metrics_are_kept(engine):
    n1, n2 = N_MEMORY[engine]
    tol = dict(rtol=1e-9, atol=1e-11)
    relay(10, engine, tol, keep_log=False)  # warm-up (compilation, imports, caches)
    g1, r1 = _peak_rss_growth_kb(lambda: relay(n1, engine, tol, keep_log=False))
    g2, r2 = _peak_rss_growth_kb(lambda: relay(n2, engine, tol, keep_log=False))
    assert r1.metrics["n_switches"] == n1 and r2.metrics["n_switches"] == n2
    assert len(r2.switches) == 0 and r2.t.size == 0  # nothing but metrics kept
    assert r2.metrics["min_gap"] == pytest.approx(H, abs=1e-6)
    # a log of n2 - n1 switches would take >= 1 MB (Python lists: ~190 bytes a switch, measured
    # with keep_log=True; arrays: >= 32 bytes a switch, i.e. 2.9 MB for the compiled engine)
    assert g2 - g1 < 512, (g1, g2)
