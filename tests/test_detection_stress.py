"""Guard detection against a closed form on near-tangential crossings (the default ``event_points``).

Every mode follows the same flow ``x(t) = sum_k a_k sin(w_k t + p_k)`` (three random
sinusoids, ``w_k`` up to 20 rad/s), so ``s(t) = |x(t)|`` is known in closed form whatever the
switches.  The level ``Δ_1 = 1`` sits at the 99.8 % quantile of ``s`` and the entry level 1e-5
below it: most excursions above it are short, near-tangential touches of local maxima, the hard
case for sign checks at finitely many points.  The reference switch count comes from the
hysteresis rule applied to ``s`` sampled at 2,000,001 points (independent of the engine); the
engines run with the default tolerances' looser ``rtol=1e-6`` and unlimited ``max_step``, i.e.
long steps.  The default number of interior points must find exactly what 32 points find, and
the closed-form count on all but the rare run whose excursion is narrower than the reference
grid itself.

The random parameters travel in the state (constant components), so one compiled system serves
every run and the numba engine runs them as one batch.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import supervisory as sv
from supervisory.engine.options import DEFAULTS

T = 20.0
CHI = 1.0 - 1e-5
RUNS = 60


def _rhs(t, x, d):
    # x = (signal, a0, a1, a2, w0, w1, w2, p0, p1, p2): the parameters are constant
    v = x[1] * x[4] * math.cos(x[4] * t + x[7]) + x[2] * x[5] * math.cos(x[5] * t + x[8]) + \
        x[3] * x[6] * math.cos(x[6] * t + x[9])
    return (v, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def _out(x):
    return (x[0],)


def _signal(p, t):
    return sum(p[k] * np.sin(p[3 + k] * t + p[6 + k]) for k in range(3))


def _cases():
    rng = np.random.default_rng(20261213)
    x0s, truth = [], []
    grid = np.linspace(0.0, T, 2_000_001)
    for _ in range(RUNS):
        a = rng.uniform(0.2, 1.0, 3)
        w = rng.uniform(0.5, 20.0, 3)
        p = rng.uniform(0.0, 2.0 * math.pi, 3)
        s = np.abs(_signal(np.concatenate([a, w, p]), grid[::10]))
        a = a / np.quantile(s, 0.998)  # Δ_1 = 1 at the 99.8 % quantile
        par = np.concatenate([a, w, p])
        s = np.abs(_signal(par, grid))
        q = 1 if s[0] >= 1.0 else 0
        n = 0
        for v in s[1:]:
            if q == 0 and v > 1.0:
                q, n = 1, n + 1
            elif q == 1 and v < CHI:
                q, n = 0, n + 1
        x0s.append(np.concatenate([[_signal(par, 0.0)], par]))
        truth.append(n)
    return np.array(x0s), np.array(truth)


@pytest.fixture(scope="module")
def cases():
    x0s, truth = _cases()
    system = sv.SwitchedSystem({"a": sv.Mode(_rhs), "b": sv.Mode(_rhs)}, output=_out, n_state=10)
    sup = sv.HysteresisSupervisor(sv.Partition([1.0], ["a", "b"], entry=[CHI]))
    return system, sup, x0s, truth


def test_the_cases_are_hard(cases):
    _system, _sup, _x0s, truth = cases
    assert truth.sum() > 200  # many short excursions above Δ_1
    assert DEFAULTS["event_points"] == 4


def test_default_points_find_what_32_points_find_and_the_closed_form(cases):
    system, sup, x0s, truth = cases
    kw = dict(engine="numba", rtol=1e-6, atol=1e-9, max_step=None, workers=1)
    default = sv.simulate_batch(system, sup, x0s, (0.0, T), **kw)
    dense = sv.simulate_batch(system, sup, x0s, (0.0, T), event_points=32, **kw)
    assert np.all(default.status == "completed")
    np.testing.assert_array_equal(default.n_switches, dense.n_switches)
    assert np.sum(default.n_switches != truth) <= 1
    assert abs(int(default.n_switches.sum()) - int(truth.sum())) <= 2


def test_scipy_engine_same_counts(cases):
    system, sup, x0s, truth = cases
    for x0, n in zip(x0s[:12], truth[:12]):
        r = sv.simulate(system, sup, x0, (0.0, T), rtol=1e-6, atol=1e-9, max_step=None, keep_log=False)
        r32 = sv.simulate(system, sup, x0, (0.0, T), rtol=1e-6, atol=1e-9, max_step=None, keep_log=False,
                          event_points=32)
        assert r.n_switches == r32.n_switches
        assert abs(r.n_switches - n) <= 1
