"""The DC-motor case study (examples/dcmotor.toml, docs/dcmotor.md), built only from public tools.

References are computed here from the matrices (scipy.linalg.expm of each closed loop, brentq), never
from the library's output.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.optimize import brentq

import supervisory as sv

SCENARIO = Path(__file__).resolve().parents[1] / "examples" / "dcmotor.toml"
U_MAX = 12.0
A = np.array([[0.0, 1.0], [0.0, -2.0]])  # tau = 0.5 s
B = np.array([[0.0], [4.0]])             # Km / tau, Km = 2
# LQR gains in closed form (Q = diag(q, 0), R = 1): K = [sqrt(q), (-2 + sqrt(4 + 8 sqrt(q))) / 4]
K_G = np.array([[2.0, (-2.0 + np.sqrt(4.0 + 16.0)) / 4.0]])
K_A = np.array([[20.0, (-2.0 + np.sqrt(4.0 + 160.0)) / 4.0]])
X0 = np.array([5.0, 0.0])
CHI0 = 1.0


def _text(engine: str) -> str:
    text = SCENARIO.read_text()
    assert 'engine = "scipy"' in text
    return text.replace('engine = "scipy"', f'engine = "{engine}"')


def _switch_time() -> float:
    f = lambda t: (sla.expm((A - B @ K_G) * t) @ X0)[0] - CHI0  # noqa: E731
    grid = np.linspace(0.0, 5.0, 501)
    k = int(np.argmax([f(t) < 0.0 for t in grid]))
    return brentq(f, grid[k - 1], grid[k], xtol=1e-15)


def test_file_gains_are_lqr():
    ct = pytest.importorskip("control")
    import tomllib

    modes = tomllib.loads(SCENARIO.read_text())["system"]["modes"]
    assert np.allclose(modes["gentle"]["K"], ct.lqr(A, B, np.diag([4.0, 0.0]), 1.0)[0], atol=1e-9)
    assert np.allclose(modes["aggressive"]["K"], ct.lqr(A, B, np.diag([400.0, 0.0]), 1.0)[0], atol=1e-9)
    assert np.allclose(modes["gentle"]["K"], K_G, atol=1e-12)
    assert np.allclose(modes["aggressive"]["K"], K_A, atol=1e-12)


@pytest.mark.parametrize("engine", ["scipy", "numba"])
def test_scenario_switches_at_the_closed_form_time(engine):
    res = sv.run_scenario(_text(engine))
    assert res.status == sv.Status.COMPLETED
    assert res.n_switches == 1
    assert res.switches.from_mode == ("gentle",) and res.switches.to_mode == ("aggressive",)
    assert abs(res.switches.t[0] - _switch_time()) < 1e-8


def _runs():
    built = sv.build_scenario(SCENARIO)
    (sup,) = built.supervisors.values()
    return {name: sv.simulate(built.system, s, built.x0, built.t_span, **built.options)
            for name, s in [("sup", sup), ("gentle", sv.FixedMode("gentle")),
                            ("aggressive", sv.FixedMode("aggressive"))]}


def test_supervisor_keeps_the_input_limit_and_settles_faster_than_gentle():
    r = _runs()
    # the aggressive controller alone violates the limit: u(0) = -K_A x0 = -100 V
    assert abs((K_A @ X0)[0]) > U_MAX and r["aggressive"].metrics["peak_u"] > U_MAX
    # the supervisor's input, from the closed form: gentle on [0, t_s), aggressive after
    ts = _switch_time()
    xs = sla.expm((A - B @ K_G) * ts) @ X0
    u_g = [abs((K_G @ sla.expm((A - B @ K_G) * t) @ X0)[0]) for t in np.linspace(0.0, ts, 400)]
    u_a = [abs((K_A @ sla.expm((A - B @ K_A) * t) @ xs)[0]) for t in np.linspace(0.0, 5.0 - ts, 2000)]
    assert max(max(u_g), max(u_a)) <= U_MAX
    assert r["sup"].metrics["peak_u"] <= U_MAX
    # settling (|theta| < 0.1 rad for good): faster than the gentle loop alone, slower than the aggressive
    s = {k: v.metrics["settle_time"] for k, v in r.items()}
    assert s["aggressive"] < s["sup"] < s["gentle"]
    assert s["sup"] < 0.9 * s["gentle"]


def _true_peak_u() -> float:
    """sup |u| of the supervised loop from the closed form: the gentle law on [0, t_s), the aggressive after."""
    from scipy.optimize import minimize_scalar

    ts = _switch_time()
    xs = sla.expm((A - B @ K_G) * ts) @ X0
    ug = lambda t: abs((K_G @ sla.expm((A - B @ K_G) * t) @ X0)[0])  # noqa: E731
    ua = lambda t: abs((K_A @ sla.expm((A - B @ K_A) * t) @ xs)[0])  # noqa: E731
    best = max(ug(0.0), ua(0.0))  # at t = 0 and the right limit at the switch instant
    for f, span in ((ug, ts), (ua, 5.0 - ts)):
        grid = np.linspace(0.0, span, 2001)
        vals = [f(t) for t in grid]
        k = int(np.argmax(vals))
        lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
        r = minimize_scalar(lambda t: -f(t), bounds=(lo, hi), method="bounded", options={"xatol": 1e-12})
        best = max(best, vals[k], -r.fun)
    return best


@pytest.mark.parametrize("engine", ["scipy", "numba"])
def test_peak_u_counts_the_new_mode_at_the_switch_instant(engine):
    """peak |u| is attained at the switch (|K_A x(t_s)| = 10.909 V > |K_G x0| = 10 V): the metric must see it."""
    res = sv.run_scenario(_text(engine))
    ts = _switch_time()
    at_switch = abs((K_A @ sla.expm((A - B @ K_G) * ts) @ X0)[0])
    assert at_switch > abs((K_G @ X0)[0]) + 0.5  # the case really has its peak at the switch
    true = _true_peak_u()
    assert true == pytest.approx(at_switch, rel=1e-9)
    assert res.metrics["peak_u"] == pytest.approx(true, rel=1e-7)
