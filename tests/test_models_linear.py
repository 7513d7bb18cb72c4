"""Linear families from matrices and python-control (supervisory.models.linear).

References are independent of the code under test: closed-form trajectories ``x(t) = e^{A t} x0``
(scipy.linalg.expm, closed loops ``A - B K`` formed here) with a bracketing root find for the switch
times, and hand-written numpy callable families run through the same engine.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import brentq

import supervisory as sv
from supervisory.models import (DynamicController, LinearPlant, ObserverGain, OutputFeedback, StateFeedback,
                                linear_family)

A = np.array([[0.0, 1.0], [-1.0, -0.2]])
B = np.array([[0.0], [1.0]])
C = np.array([[1.0, 0.0]])
GAINS = {"fast": np.array([[4.0, 3.0]]), "medium": np.array([[1.5, 1.2]]), "slow": np.array([[0.3, 0.4]])}
LEVELS = (0.5, 2.0)
THETA = ("fast", "medium", "slow")
RATIO = 0.8
X0 = np.array([4.0, 0.0])


def _hysteresis_oracle(mats, levels, theta, ratio, x0, T):
    """Switch times of the hysteresis supervisor (eq. 7) on s = |x| from e^{A_i t} and brentq."""
    D = (0.0, *levels, math.inf)
    chi = [ratio * D[q + 1] for q in range(len(levels))]
    s0 = np.linalg.norm(x0)
    q = int(np.searchsorted(levels, s0, side="right"))
    t0, x, out = 0.0, np.array(x0, float), []
    while True:
        Acl = mats[theta[q]]
        up = D[q + 1]
        down = chi[q - 1] if q > 0 else -1.0

        def g_up(t):
            return np.linalg.norm(expm(Acl * (t - t0)) @ x) - up

        def g_down(t):
            return np.linalg.norm(expm(Acl * (t - t0)) @ x) - down

        # bracket on a grid (x_{k+1} = e^{A h} x_k, the closed form stepped exactly), then brentq on e^{A t} x
        h = 2e-3
        Phi = expm(Acl * h)
        xk, prev, hit = x.copy(), t0, None
        while prev + h < T:
            xk = Phi @ xk
            tt = prev + h
            sk = np.linalg.norm(xk)
            if math.isfinite(up) and sk >= up:
                hit = (brentq(g_up, prev, tt, xtol=1e-15, rtol=1e-15), q + 1)
                break
            if down > 0 and sk < down:
                hit = (brentq(g_down, prev, tt, xtol=1e-15, rtol=1e-15), q - 1)
                break
            prev = tt
        if hit is None:
            return np.array(out)
        t1, q1 = hit
        x = expm(Acl * (t1 - t0)) @ x
        t0, q = t1, q1
        out.append(t1)


@pytest.fixture(scope="module")
def family():
    return linear_family((A, B, C), {k: StateFeedback(K) for k, K in GAINS.items()}, output=np.eye(2))


@pytest.fixture(scope="module")
def oracle():
    mats = {k: A - B @ K for k, K in GAINS.items()}
    return _hysteresis_oracle(mats, LEVELS, THETA, RATIO, X0, 12.0)


def _sup():
    return sv.HysteresisSupervisor(sv.Partition(LEVELS, THETA, entry=RATIO))


def test_closed_form_switch_times_scipy(family, oracle):
    assert len(oracle) >= 2
    r = sv.simulate(family, _sup(), X0, (0.0, 12.0), rtol=1e-12, atol=1e-14)
    assert r.ok
    np.testing.assert_allclose(r.switches.t, oracle, rtol=0, atol=1e-9)
    # and the state itself is the closed form on the first interval
    i = np.flatnonzero(r.t < oracle[0])[-1]
    np.testing.assert_allclose(r.x[i], expm((A - B @ GAINS["slow"]) * r.t[i]) @ X0, atol=1e-10)


def test_closed_form_switch_times_numba_and_engines_agree(family, oracle):
    rs = sv.simulate(family, _sup(), X0, (0.0, 12.0), rtol=1e-12, atol=1e-14)
    rn = sv.simulate(family, _sup(), X0, (0.0, 12.0), engine="numba", rtol=1e-12, atol=1e-14)
    assert rn.ok
    np.testing.assert_allclose(rn.switches.t, oracle, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rn.switches.t, rs.switches.t, rtol=0, atol=1e-9)
    for k in ("J_e", "J_u", "J_a"):
        assert rn.metrics[k] == pytest.approx(rs.metrics[k], rel=1e-9, abs=1e-12)


def test_generated_functions_are_tuples_with_literal_coefficients(family):
    m = family.modes["fast"]
    dx = m.rhs(0.0, np.array([1.0, 2.0]), np.zeros(0))
    assert isinstance(dx, tuple) and len(dx) == 2
    np.testing.assert_allclose(dx, (A - B @ GAINS["fast"]) @ [1.0, 2.0], rtol=1e-15)
    np.testing.assert_allclose(m.control(0.0, np.array([1.0, 2.0])), -GAINS["fast"] @ [1.0, 2.0])
    src = open(m.rhs.__code__.co_filename).read()
    assert "np." not in src and "-4.0" in src  # closed loop -1 - 4 x1 ... written out
    assert set(m.rhs.__code__.co_names) <= {"math"}  # reads no global but math: numba can cache it


def test_declared_lengths_are_the_lengths_and_prepare_trusts_only_generated_functions(family, monkeypatch):
    """A linear family's affine functions declare their result lengths, which prepare() uses instead of
    calling them; the declaration must be what the function returns, and is ignored on a user's function."""
    from supervisory.core.system import STATIC_LENGTH, static_length
    from supervisory.engine.problem import prepare

    x = np.array([0.3, -0.7])
    for name, m in family.modes.items():
        assert static_length(m.rhs) == len(m.rhs(0.0, x, np.zeros(0))) == 2
        assert static_length(m.control) == len(m.control(0.0, x)) == 1
    from supervisory.engine import problem

    called = []
    real = problem._python_version
    monkeypatch.setattr(problem, "_python_version", lambda fn: called.append(fn) or real(fn))
    P = prepare(family, _sup(), X0, (0.0, 1.0), {})
    assert P.control_lengths == (1, 1, 1) and P.n_output == len(family.output(x))
    # the generated right-hand sides and controls are not called by prepare (the output still is)
    generated = {f for m in family.modes.values() for f in (m.rhs, m.control)}
    assert family.output in called and not generated & set(called)
    calls = []
    fam2 = sv.SwitchedSystem({k: sv.Mode(_counting(m.rhs, calls), _counting(m.control, calls))
                              for k, m in family.modes.items()}, family.output, 2)
    prepare(fam2, _sup(), X0, (0.0, 1.0), {})
    assert len(calls) == 6  # a user's wrapper is probed: 3 right-hand sides and 3 controls
    # a user's function carrying the attribute is still probed (and its wrong length still caught)
    def bad_rhs(t, x, d):
        return (1.0, 2.0, 3.0)
    setattr(bad_rhs, STATIC_LENGTH, 2)
    assert static_length(bad_rhs) is None
    fam3 = sv.SwitchedSystem({"fast": sv.Mode(bad_rhs)}, family.output, 2)
    with pytest.raises(sv.ConfigError, match=r"shape \(2,\)"):
        prepare(fam3, sv.FixedMode("fast"), X0, (0.0, 1.0), {})


def _counting(fn, calls):
    def wrapped(*args):
        calls.append(fn)
        return fn(*args)
    return wrapped


# -- dynamic controllers, both conventions, against a hand-written family -------------------------------------

PI = ct.tf([2.0, 1.0], [1.0, 0.0])  # u = (2 + 1/s) e
LEAD = ct.tf([3.0, 3.0], [1.0, 5.0])


def _hand_family(convention, r=0.0):
    """The same loops written by hand: state (x1, x2, c_pi, c_lead)."""
    pa, pb, pc, pd = [np.atleast_2d(np.asarray(M, float)) for M in ct.ssdata(ct.ss(PI))]
    la, lb, lc, ld = [np.atleast_2d(np.asarray(M, float)) for M in ct.ssdata(ct.ss(LEAD))]

    def make(active):
        def rhs(t, x, d):
            y = x[0]
            e = r - y
            u = {"pi": (pc @ x[2:3] + pd[:, 0] * e)[0], "lead": (lc @ x[3:4] + ld[:, 0] * e)[0],
                 "sf": -(1.0 * x[0] + 1.0 * x[1]), "off": 0.0}[active]
            run_pi = convention == "parallel" or active == "pi"
            run_lead = convention == "parallel" or active == "lead"
            return np.array([x[1], -x[0] - 0.2 * x[1] + u,
                             (pa @ x[2:3] + pb[:, 0] * e)[0] if run_pi else 0.0,
                             (la @ x[3:4] + lb[:, 0] * e)[0] if run_lead else 0.0])
        return rhs

    return sv.SwitchedSystem({k: sv.Mode(make(k)) for k in ("pi", "lead", "sf", "off")},
                             lambda x: np.array([x[0]]), 4)


@pytest.mark.parametrize("convention", ["parallel", "active"])
def test_dynamic_controllers_match_hand_written(convention):
    fam = linear_family(ct.ss(A, B, C, 0), {"pi": PI, "lead": DynamicController(LEAD), "sf": [[1.0, 1.0]],
                                            "off": None}, convention=convention)
    assert fam.n_state == 4 and fam.params["model"]["blocks"]["controller:lead"] == (3, 4)
    hand = _hand_family(convention)
    sup = sv.HysteresisSupervisor(sv.Partition((0.3, 1.5, 3.0), ("pi", "lead", "sf", "off"), entry=0.7))
    x0 = [3.5, -1.0, 0.2, -0.3]
    a = sv.simulate(fam, sup, x0, (0.0, 15.0), rtol=1e-11, atol=1e-13)
    b = sv.simulate(hand, sup, x0, (0.0, 15.0), rtol=1e-11, atol=1e-13)
    assert a.ok and b.ok and len(a.switches) >= 2
    np.testing.assert_allclose(a.switches.t, b.switches.t, atol=1e-8)
    np.testing.assert_allclose(a.x, b.x, atol=1e-8)
    modes = np.array(a.mode)
    first_lead = int(np.argmax(modes == "lead")) if "lead" in a.mode else len(modes)
    assert 1 < first_lead < len(modes)
    held = a.x[:first_lead, 3] == x0[3]
    # active: the lead controller holds its state until it is first active; parallel: it runs from the start
    assert held.all() if convention == "active" else not held[1:].any()


def test_reference_tracking_error_drives_controller():
    Ad = np.array([[0.0, 1.0], [-1.0, -1.0]])  # s^3 + s^2 + 3 s + 1 under PI: stable
    fam = linear_family((Ad, B, C), {"pi": DynamicController(PI, reference=[1.0])}, output_offset=[1.0])
    r = sv.simulate(fam, sv.FixedMode("pi"), [0.0, 0.0, 0.0], (0.0, 60.0), rtol=1e-10, atol=1e-12)
    assert r.ok and abs(r.x[-1, 0] - 1.0) < 1e-4 and r.s[-1] < 1e-4  # integral action: y -> r


def test_output_feedback_and_given_output_matrix():
    fam = linear_family((A, B, C), {"of": OutputFeedback([[2.0]])}, output=[[0.0, 1.0]])
    x = np.array([0.3, -0.7])
    np.testing.assert_allclose(fam.modes["of"].rhs(0.0, x, np.zeros(0)), (A - B @ [[2.0]] @ C) @ x)
    assert fam.output(x) == (-0.7,)


def test_observer_family_matches_hand_written_and_reports_injection():
    L = {"slow": [[2.0], [1.0]], "fast": [[10.0], [25.0]]}
    Ao = np.array([[0.0, 1.0], [-1.0, 0.0]])
    fam = linear_family((Ao, np.zeros((2, 0)), C, [[0.0], [1.0]]),
                        {k: ObserverGain(v) for k, v in L.items()}, disturbance=["0.05*sin(0.3*t)"])

    def make(k1, k2):
        def rhs(t, x, d):
            e1 = x[0] - x[2]
            return np.array([x[1], -x[0] + d[0], x[3] + k1 * e1, -x[2] + k2 * e1])
        return rhs

    hand = sv.SwitchedSystem({k: sv.Mode(make(v[0][0], v[1][0])) for k, v in L.items()},
                             lambda x: np.array([x[0] - x[2], x[1] - x[3]]), 4,
                             lambda t: np.array([0.05 * math.sin(0.3 * t)]))
    sup = sv.DwellTimeSupervisor(sv.Partition((0.5, 2.0), ("slow", "fast", "slow"), entry=0.9), 0.05)
    x0 = [0.5, 0.0, -3.0, 1.0]
    a = sv.simulate(fam, sup, x0, (0.0, 10.0), rtol=1e-11, atol=1e-13)
    b = sv.simulate(hand, sup, x0, (0.0, 10.0), rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(a.switches.t, b.switches.t, atol=1e-8)
    np.testing.assert_allclose(a.x, b.x, atol=1e-8)
    u = fam.modes["fast"].control(0.0, np.array(x0))
    np.testing.assert_allclose(u, np.array([10.0, 25.0]) * (x0[0] - x0[2]))


# -- python-control interop --------------------------------------------------------------------------------------

def test_transfer_function_plant_and_lqr_gains():
    G = ct.tf([1.0], [1.0, 0.2, 1.0])
    Pss = ct.ss(G)
    K, _, _ = ct.lqr(Pss, np.eye(2), 1.0)
    fam = linear_family(G, {"lqr": K})
    r = sv.simulate(fam, sv.FixedMode("lqr"), [1.0, 0.0], (0.0, 5.0), n_samples=51)
    Acl = np.asarray(Pss.A) - np.asarray(Pss.B) @ K
    np.testing.assert_allclose(r.x[-1], expm(Acl * 5.0) @ [1.0, 0.0], atol=1e-7)
    resp = r.to_control()
    assert isinstance(resp, ct.TimeResponseData)
    assert resp.outputs.shape == (1, 51) and resp.states.shape == (2, 51)
    np.testing.assert_allclose(resp.outputs[0], r.y[:, 0])
    assert resp.params["status"] == "completed"


def test_disturbance_inputs_split_from_statespace():
    sys_ = ct.ss(A, np.hstack([B, [[0.0], [2.0]]]), C, 0)
    p = LinearPlant.from_control(sys_, disturbance_inputs=[1])
    assert p.B.shape == (2, 1) and p.E.tolist() == [[0.0], [2.0]]


def _nl_plant(params=None):
    def upd(t, x, u, params):
        return np.array([x[1], -math.sin(x[0]) - 0.1 * x[1] + u[0]])

    def out(t, x, u, params):
        return np.array([x[0]])

    return ct.nlsys(upd, out, states=2, inputs=1, outputs=1, params=params or {})


def test_nonlinear_plant_matches_hand_written():
    fam = linear_family(_nl_plant(), {"a": [[2.0, 1.0]], "b": OutputFeedback([[0.5]])}, output=np.eye(2))
    hand = sv.SwitchedSystem(
        {"a": sv.Mode(lambda t, x, d: np.array([x[1], -math.sin(x[0]) - 0.1 * x[1] - 2.0 * x[0] - x[1]])),
         "b": sv.Mode(lambda t, x, d: np.array([x[1], -math.sin(x[0]) - 0.1 * x[1] - 0.5 * x[0]]))},
        lambda x: x.copy(), 2)
    sup = sv.HysteresisSupervisor(sv.Partition((0.5,), ("a", "b"), entry=0.6))
    a = sv.simulate(fam, sup, [2.0, 0.0], (0.0, 10.0), rtol=1e-11, atol=1e-13)
    b = sv.simulate(hand, sup, [2.0, 0.0], (0.0, 10.0), rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(a.x, b.x, atol=1e-8)
    np.testing.assert_allclose(a.switches.t, b.switches.t, atol=1e-8)


def test_nonlinear_plant_compiles_on_numba_when_it_can():
    fam = linear_family(_nl_plant(), {"a": [[2.0, 1.0]], "b": OutputFeedback([[0.5]])}, output=np.eye(2))
    sup = sv.HysteresisSupervisor(sv.Partition((0.5,), ("a", "b"), entry=0.6))
    a = sv.simulate(fam, sup, [2.0, 0.0], (0.0, 10.0), rtol=1e-11, atol=1e-13)
    b = sv.simulate(fam, sup, [2.0, 0.0], (0.0, 10.0), engine="numba", rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(b.switches.t, a.switches.t, atol=1e-9)
    assert b.metrics["J_u"] == pytest.approx(a.metrics["J_u"], rel=1e-9)


def test_nonlinear_plant_not_compilable_points_to_scipy():
    def upd(t, x, u, params):
        return np.array([x[1], -params["k"] * x[0] + u[0]])  # a dict: numba cannot type it

    plant = ct.nlsys(upd, None, states=2, inputs=1, outputs=2, params={"k": 1.0})
    fam = linear_family(plant, {"a": [[1.0, 1.0]]})
    with pytest.raises(sv.ConfigError, match="engine='scipy'"):
        sv.simulate(fam, sv.FixedMode("a"), [1.0, 0.0], (0.0, 1.0), engine="numba")
    assert sv.simulate(fam, sv.FixedMode("a"), [1.0, 0.0], (0.0, 1.0)).ok


# -- bad input: a ConfigError naming the field, before any work --------------------------------------------------

@pytest.mark.parametrize("plant, modes, kw, field, text", [
    ((A, B, [[1.0, 0.0, 0.0]]), {"a": [[1.0, 1.0]]}, {}, "plant.C", r"shape \(any, 2\)"),
    ((A, [[0.0], [1.0], [2.0]], C), {"a": [[1.0, 1.0]]}, {}, "plant.B", r"shape \(2, any\)"),
    (([[0.0, 1.0]], B, C), {"a": [[1.0, 1.0]]}, {}, "plant.A", "square"),
    ((A, B, C), {"a": [[1.0, 1.0, 1.0]]}, {}, "modes['a'].K", r"shape \(1, 2\)"),
    ((A, B, C), {"a": OutputFeedback([[1.0, 2.0]])}, {}, "modes['a'].K", r"shape \(1, 1\)"),
    ((A, B, C), {"a": [[1.0, np.nan]]}, {}, "modes['a'].K[0, 1]", "finite"),
    (([[0.0, np.inf], [0.0, 0.0]], B, C), {"a": None}, {}, "plant.A[0, 1]", "finite"),
    ((A, B, C), {"a": DynamicController(ct.ss([[-1.0]], [[1.0]], [[1.0], [2.0]], [[0.0], [0.0]]))}, {},
     "modes['a'].system", "outputs, the plant has 1 inputs"),
    ((A, B, C), {"a": DynamicController(ct.tf([1.0], [1.0, 1.0], 0.1))}, {}, "modes['a'].system", "discrete-time"),
    (ct.ss(A, B, C, 0, 0.05), {"a": None}, {}, "plant", "discrete-time"),
    (ct.ss(A, B, C, 1.0), {"a": None}, {}, "plant.D", "must be zero"),
    ((A, B, C), {"a": "fast"}, {}, "modes['a']", "must be a StateFeedback"),
    ((A, B, C), {"a": None}, {"convention": "all"}, "convention", "parallel"),
    ((A, B, C), {"a": None}, {"output": [[1.0, 0.0, 0.0]]}, "output", r"\(outputs, 2\)"),
    ((A, B, C), {"a": None}, {"disturbance": ["sin(t)"]}, "disturbance", "no disturbance input"),
    ((A, B, C, [[0.0], [1.0]]), {"a": None}, {"disturbance": ["sin(t)", "t"]}, "disturbance", "1 expressions"),
    ((A, B, C, [[0.0], [1.0]]), {"a": None}, {"disturbance": ["t.real"]}, "disturbance[0]", "attribute"),
    ((A, B, C), {"a": ObserverGain([[1.0]])}, {}, "modes['a'].L", r"shape \(2, 1\)"),
    ((A, B, C), {"a": ObserverGain([[1.0], [1.0]]), "b": [[1.0, 1.0]]}, {}, "modes['b']", "cannot mix"),
])
def test_bad_input(plant, modes, kw, field, text):
    with pytest.raises(sv.ConfigError, match=text) as ei:
        linear_family(plant, modes, **kw)
    assert ei.value.field == field


# -- property: the generated functions are the matrices' affine maps ------------------------------------------

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_f = st.floats(-5.0, 5.0, allow_nan=False).map(lambda v: round(v, 3))


@settings(max_examples=25, deadline=None)
@given(n=st.integers(1, 4), m=st.integers(1, 2), k=st.integers(0, 2), data=st.data())
def test_generated_rhs_is_the_closed_loop(n, m, k, data):
    def mat(r, c):
        return np.array(data.draw(st.lists(st.lists(_f, min_size=c, max_size=c), min_size=r, max_size=r)),
                        dtype=float).reshape(r, c)

    Ap, Bp, Cp = mat(n, n), mat(n, m), mat(1, n)
    Ep = mat(n, k) if k else None
    K = mat(m, n)
    fam = linear_family((Ap, Bp, Cp, Ep), {"k": StateFeedback(K), "off": None})
    x, d = mat(1, n)[0], (mat(1, k)[0] if k else np.zeros(0))
    Ed = (Ep @ d) if k else 0.0
    np.testing.assert_allclose(fam.modes["k"].rhs(0.0, x, d), (Ap - Bp @ K) @ x + Ed, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(fam.modes["off"].rhs(0.0, x, d), Ap @ x + Ed, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(fam.modes["k"].control(0.0, x), -K @ x, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(fam.output(x), Cp @ x, rtol=1e-12, atol=1e-12)


def _upd_plain(t, x, u, params):
    return np.array([x[1], -x[0] + u[0]])


def _upd_python_only(t, x, u, params):
    return np.array([x[1], -float(str(x[0])) + u[0]])  # a str round trip: numba cannot compile it


def _outf_python_only(t, x, u, params):
    return np.array([float(str(x[0])), x[1]])  # a str round trip: numba cannot compile it


@pytest.mark.parametrize("upd, outf, params, field", [
    (_upd_plain, None, {"k": 1.0}, "plant.params"),          # a dict numba cannot pass
    (_upd_python_only, None, None, "plant.updfcn"),
    (_upd_plain, _outf_python_only, None, "plant.outfcn"),
])
def test_nonlinear_plant_not_compilable_names_the_users_function(upd, outf, params, field):
    plant = ct.nlsys(upd, outf, states=2, inputs=1, outputs=2, params=params)
    fam = linear_family(plant, {"a": [[1.0, 1.0]]})
    with pytest.raises(sv.ConfigError, match="engine='scipy'") as ei:
        sv.simulate(fam, sv.FixedMode("a"), [1.0, 0.0], (0.0, 1.0), engine="numba")
    assert ei.value.field == field
    assert sv.simulate(fam, sv.FixedMode("a"), [1.0, 0.0], (0.0, 1.0)).ok


def test_mimo_transfer_function_plant_is_its_state_space_realisation():
    """A 2x2 transfer-function plant (realised by python-control with slycot) under static output feedback:
    the switched run is the closed loop x' = (A - B K C) x of that realisation, e^{(A - B K C) t} x0."""
    G = ct.tf([[[1.0], [1.0]], [[2.0], [1.0, 1.0]]], [[[1.0, 1.0], [1.0, 2.0]], [[1.0, 3.0], [1.0, 1.0, 1.0]]])
    S = ct.ss(G)
    K = np.array([[0.5, 0.1], [0.2, 0.4]])
    fam = linear_family(G, {"of": OutputFeedback(K)})
    x0 = np.linspace(1.0, -1.0, S.nstates)
    M = S.A - S.B @ K @ S.C
    for engine in ("scipy", "numba"):
        r = sv.simulate(fam, sv.FixedMode("of"), x0, (0.0, 3.0), engine=engine, rtol=1e-11, atol=1e-13,
                        t_eval=[0.0, 1.5, 3.0])
        assert r.ok
        for t, x in zip(r.t, r.x):
            np.testing.assert_allclose(x, expm(M * t) @ x0, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(r.y[-1], S.C @ r.x[-1], rtol=1e-12, atol=1e-14)


def test_to_control_with_the_system_has_the_active_modes_control_as_inputs(family, oracle):
    r = sv.simulate(family, _sup(), X0, (0.0, 12.0), rtol=1e-10, atol=1e-12, n_samples=121)
    assert r.n_switches >= 1
    resp = r.to_control(family)
    assert resp.inputs.shape == (1, 121)
    for k in (0, 60, 120):  # u = -K_q x with the gain of the mode active at that sample
        np.testing.assert_allclose(resp.inputs[0, k], -GAINS[r.mode[k]] @ r.x[k], rtol=1e-13, atol=1e-15)
    assert len(set(r.mode)) >= 2
    assert r.to_control().inputs is None or r.to_control().ninputs == 0
    with pytest.raises(sv.ConfigError) as ei:
        r.to_control("not a system")
    assert ei.value.field == "system"
    other = linear_family((A, B, C), {"x": GAINS["fast"]})
    with pytest.raises(sv.ConfigError, match="no mode"):
        r.to_control(other)


def test_wrong_types_in_the_python_api_are_config_errors_naming_the_argument(family):
    from supervisory.models import symbolic_family

    cases = [
        (lambda: linear_family((A, B, C), {"a": None}, params=[1, 2]), "params"),
        (lambda: linear_family((A, B, C, [[0.0], [1.0]]), {"a": None}, disturbance=["a*t"],
                               disturbance_params=[("a", 1.0)]), "disturbance_params"),
        (lambda: LinearPlant.from_control(ct.ss(A, B, C, 0), disturbance_inputs=0), "disturbance_inputs"),
        (lambda: linear_family((A.astype(complex) + 1j, B, C), {"a": None}), "plant.A"),
        (lambda: linear_family((A, B, C), {"a": DynamicController(([[1.0, 2.0], [3.0]], [[1.0], [1.0]],
                                                                  [[1.0, 1.0]], [[0.0]]))}), "modes['a'].system.A"),
        (lambda: symbolic_family(["x1"], {"a": {}}, rhs=["-x1"], output=["x1"], params=[1, 2]), "params"),
        (lambda: symbolic_family(["x1"], {"a": {}}, rhs=["-k*x1"], output=["x1"], params={"k": 10 ** 400}),
         "params.k"),
        (lambda: symbolic_family(["x1"], {"a": {"control": ["-x1"]}}, rhs=["u + v"], output=["x1"], inputs="uv"),
         "inputs"),
    ]
    for build, field in cases:
        with pytest.raises(sv.ConfigError) as ei:
            build()
        assert ei.value.field == field
    r = sv.simulate(family, _sup(), X0, (0.0, 1.0), n_samples=3)
    for kw, field in (({"state_labels": ["a"]}, "state_labels"), ({"output_labels": [1]}, "output_labels"),
                      ({"input_labels": ["u"]}, "input_labels")):
        with pytest.raises(sv.ConfigError) as ei:
            r.to_control(**kw)
        assert ei.value.field == field
    assert r.to_control(state_labels=["p", "v"]).state_labels == ["p", "v"]


@pytest.mark.parametrize("engine", ["scipy", "numba"])
def test_vectors_of_the_wrong_length_from_the_users_functions_are_config_errors(engine):
    """A callable disturbance of another length than E's columns, an updfcn of another length than the
    state: refused before the run (they used to be cut or padded silently)."""
    fam = linear_family((A, B, C, [[0.0], [1.0]]), {"a": [[1.0, 1.0]]}, disturbance=lambda t: (0.1, 0.2))
    with pytest.raises(sv.ConfigError, match="read 1") as ei:
        sv.simulate(fam, sv.FixedMode("a"), [1.0, 0.0], (0.0, 1.0), engine=engine)
    assert ei.value.field == "system.disturbance"
    for upd in (lambda t, x, u, p: np.array([x[1], x[0], 1.0]), lambda t, x, u, p: np.array([x[1]])):
        fam = linear_family(ct.nlsys(upd, None, states=2, inputs=1, outputs=2), {"a": [[1.0, 1.0]]})
        with pytest.raises(sv.ConfigError, match="plant.updfcn returned a vector whose length"):
            sv.simulate(fam, sv.FixedMode("a"), [1.0, 0.0], (0.0, 1.0), engine=engine)
