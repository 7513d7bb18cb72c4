"""The Lorenz supervisory run against an independent oracle: a hand-written ``solve_ivp`` loop.

The oracle is written the way a user would write it (terminal events, restart at
each switch), with its own right-hand sides straight from the paper's equations
(4)–(6) and its own quadrature of |e|² and |u|²: nothing from the engine is reused.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import supervisory as sv
from supervisory.cases import lorenz as L

SIG, BET, RHO, LAM, ALP = 10.0, 8.0 / 3.0, 28.0, 0.1, 28.0


def oracle(x0, t_end, ratio, disturbed, rtol=1e-12, atol=1e-14, max_step=np.inf):
    levels = [0.0, 0.1, 1.0, 5.0]
    chi = [ratio * 0.1, ratio * 1.0, ratio * 5.0]
    ctrl_of_interval = ["none", "linear", "cancel", "none"]

    def control(kind, z):
        x1, y1, z1, x2, y2, z2 = z[:6]
        e1 = x1 - x2
        if kind == "cancel":
            return (RHO + SIG - 2 * math.sqrt((1 - LAM) * SIG) - z2) * e1, y2 * e1
        if kind == "linear":
            return ALP * e1, 0.0
        return 0.0, 0.0

    def f(t, z, kind):
        x1, y1, z1, x2, y2, z2 = z[:6]
        d = (5 * math.sin(0.5 * t), -5 * math.cos(0.1 * t), 2.5 * math.sin(t)) if disturbed else (0, 0, 0)
        u1, u2 = control(kind, z)
        e2 = (x1 - x2) ** 2 + (y1 - y2) ** 2 + (z1 - z2) ** 2
        return [SIG * (y1 - x1) + d[0], x1 * (RHO - z1) - y1 + d[1], x1 * y1 - BET * z1 + d[2],
                SIG * (y2 - x2), x2 * (RHO - z2) - y2 + u1, x2 * y2 - BET * z2 + u2, e2, u1 * u1 + u2 * u2]

    def enorm(z):
        return math.sqrt((z[0] - z[3]) ** 2 + (z[1] - z[4]) ** 2 + (z[2] - z[5]) ** 2)

    z = np.concatenate([x0, [0.0, 0.0]])
    s = enorm(z)
    q = max(k for k in range(4) if s >= levels[k])
    t = 0.0
    switches = []
    while t < t_end:
        evs = []
        if q < 3:
            up = lambda tt, zz, lv=levels[q + 1]: enorm(zz) - lv  # noqa: E731
            up.terminal, up.direction = True, 1
            evs.append((up, q + 1))
        if q > 0:
            dn = lambda tt, zz, lv=chi[q - 1]: enorm(zz) - lv  # noqa: E731
            dn.terminal, dn.direction = True, -1
            evs.append((dn, q - 1))
        kind = ctrl_of_interval[q]
        sol = solve_ivp(lambda tt, zz, kind=kind: f(tt, zz, kind), (t, t_end), z, method="DOP853",
                        rtol=rtol, atol=atol, max_step=max_step, events=[e for e, _ in evs])
        fired = [i for i, te in enumerate(sol.t_events) if len(te)]
        if not fired:
            z = sol.y[:, -1]
            break
        i = min(fired, key=lambda i: sol.t_events[i][0])
        t = float(sol.t_events[i][0])
        z = sol.y_events[i][0]
        switches.append((t, q, evs[i][1]))
        q = evs[i][1]
    return switches, z[6] / t_end, z[7] / t_end


@pytest.mark.parametrize("ic,disturbed", [("ic7", False), ("ic8", True)])
def test_switch_times_and_functionals_match_oracle(ic, disturbed):
    T = 6.0
    x0 = L.initial_state(ic)
    # solve_ivp only compares the event sign at step ends, so with its own step sizes it misses
    # some up-and-back crossings of Δ_2 = 1 during the chattering (150 instead of 168 switches on
    # ic7); a small max_step makes the oracle a reliable reference
    ref_sw, ref_je, ref_ju = oracle(x0, T, 0.99, disturbed, max_step=1e-3)
    sysm = L.lorenz_system(disturbed)
    sup = L.lorenz_supervisors(0.99)["supervisory"]
    res = sv.simulate(sysm, sup, x0, (0.0, T), rtol=1e-12, atol=1e-14)
    assert res.status is sv.Status.COMPLETED
    assert len(ref_sw) >= 3
    assert len(res.switches) == len(ref_sw)
    np.testing.assert_allclose(res.switches.t, [s[0] for s in ref_sw], rtol=0, atol=1e-7)
    assert list(res.switches.to_interval) == [s[2] for s in ref_sw]
    assert res.metrics["J_e"] == pytest.approx(ref_je, rel=1e-7)
    assert res.metrics["J_u"] == pytest.approx(ref_ju, rel=1e-7)
    assert sv.check_switch_log(res, sup).ok


def test_fixed_cancellation_matches_oracle_functionals():
    T = 10.0
    x0 = L.initial_state("ic8")
    sysm = L.lorenz_system(True)
    res = sv.simulate(sysm, sv.FixedMode("cancellation"), x0, (0.0, T), rtol=1e-12, atol=1e-14)

    # oracle: the same fixed controller, no events
    def f(t, z):
        x1, y1, z1, x2, y2, z2 = z[:6]
        e1 = x1 - x2
        u1 = (RHO + SIG - 2 * math.sqrt((1 - LAM) * SIG) - z2) * e1
        u2 = y2 * e1
        d = (5 * math.sin(0.5 * t), -5 * math.cos(0.1 * t), 2.5 * math.sin(t))
        e2 = (x1 - x2) ** 2 + (y1 - y2) ** 2 + (z1 - z2) ** 2
        return [SIG * (y1 - x1) + d[0], x1 * (RHO - z1) - y1 + d[1], x1 * y1 - BET * z1 + d[2],
                SIG * (y2 - x2), x2 * (RHO - z2) - y2 + u1, x2 * y2 - BET * z2 + u2, e2, u1 * u1 + u2 * u2]

    sol = solve_ivp(f, (0, T), np.concatenate([x0, [0, 0]]), method="DOP853", rtol=1e-12, atol=1e-14)
    assert res.metrics["J_e"] == pytest.approx(sol.y[6, -1] / T, rel=1e-7)
    assert res.metrics["J_u"] == pytest.approx(sol.y[7, -1] / T, rel=1e-7)
    np.testing.assert_allclose(res.x[-1], sol.y[:6, -1], rtol=1e-6, atol=1e-8)
