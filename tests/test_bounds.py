"""KL estimates, gains, the norm S, entry levels, dwell-time functions, Assumption 2, theorem bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from supervisory import ConfigError, DwellTimeSupervisor, Partition, check_switch_log, simulate
from supervisory.analysis.assumption2 import check_assumption2
from supervisory.analysis.dwell import DwellTimeFunction
from supervisory.analysis.estimates import ExponentialKL, KLBound
from supervisory.analysis.gains import Gain, LinearGain, lure_gain, PowerGain, SNorm
from supervisory.analysis.levels import partition_from_bounds
from supervisory.analysis.theorems import corollary1_time, corollary3_time, theorem1_bound, theorem2_bound
from supervisory.cases import pendulum as pc
from supervisory.analysis.observers import (ackermann_observer, lyapunov_certificate, observer_gains, pendulum_family,
                                   solve_lmi9)

# ---------------------------------------------------------------------------------------------
# KL estimates
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("gain, rate", [(0.5, 1.0), (0.999, 1.0), (2.0, 0.0), (2.0, -1.0), (math.nan, 1.0),
                                        (2.0, math.inf), ("a", 1.0)])
def test_exponential_bad_input(gain, rate):
    with pytest.raises(ConfigError) as ei:
        ExponentialKL(gain, rate)
    assert ei.value.field in ("bound.gain", "bound.rate")


def test_exponential_closed_forms():
    b = ExponentialKL(3.0, 0.5)
    assert b(2.0, 1.0) == pytest.approx(6.0 * math.exp(-0.5))
    assert b.chi(3.0) == pytest.approx(1.0)
    assert b.time_to(2.0, 1.0) == pytest.approx(math.log(6.0) / 0.5, abs=1e-14)
    assert b.time_to(2.0, 7.0) == 0.0
    assert b.inverse_s(1.0, 2.0) == pytest.approx(math.e / 3.0)
    # the generic root finding agrees with the closed forms
    assert KLBound.chi(b, 3.0) == pytest.approx(1.0, abs=1e-12)
    assert b.time_to_numeric(2.0, 1.0) == pytest.approx(math.log(6.0) / 0.5, abs=1e-10)
    assert KLBound.inverse_s(b, 1.0, 2.0) == pytest.approx(math.e / 3.0, abs=1e-12)


def test_general_kl_inverses():
    # β(s, t) = 2 s / (1 + t)²: χ(s) = s/2, 𝒯(s, l) = sqrt(2 s / l) - 1, β^{-1}(v, t) = v (1+t)²/2
    b = KLBound(lambda s, t: 2.0 * s / (1.0 + t) ** 2, name="rational")
    for s in (1e-3, 0.7, 5.0, 1e3):
        assert b.chi(s) == pytest.approx(s / 2.0, rel=1e-12)
        assert b.time_to(s, 0.1 * s) == pytest.approx(math.sqrt(20.0) - 1.0, rel=1e-10)
        assert b.inverse_s(s, 3.0) == pytest.approx(s * 16.0 / 2.0, rel=1e-12)
    assert b.time_to(1.0, 5.0) == 0.0
    assert not b.is_exponential


def test_general_kl_bad_input():
    with pytest.raises(ConfigError):
        KLBound(3.0)
    with pytest.raises(ConfigError, match="beta"):
        KLBound(lambda s, t: 0.5 * s * math.exp(-t))  # β(s, 0) < s violates Definition 2


def test_from_lyapunov():
    b = KLBound.from_lyapunov(np.diag([1.0, 4.0]), 2.0)
    assert isinstance(b, ExponentialKL)
    assert b.gain == pytest.approx(math.sqrt(8.0))
    assert b.rate == pytest.approx(0.5)


@pytest.mark.parametrize("P", [
    np.array([[1.0, 0.5], [0.0, 1.0]]),     # not symmetric
    np.array([[1.0, 0.0], [0.0, -1.0]]),    # indefinite
    np.array([[1.0, 1.0], [1.0, 1.0]]),     # singular
    np.array([[1.0, 2.0, 3.0]]),            # not square
    np.array([[np.nan, 0.0], [0.0, 1.0]]),  # not finite
])
def test_from_lyapunov_rejects_non_spd(P):
    with pytest.raises(ConfigError) as ei:
        KLBound.from_lyapunov(P, 1.0)
    assert ei.value.field == "P"


def test_from_lyapunov_rejects_bad_alpha():
    with pytest.raises(ConfigError):
        KLBound.from_lyapunov(np.eye(2), 0.0)


# ---------------------------------------------------------------------------------------------
# gains and S
# ---------------------------------------------------------------------------------------------


def test_gains():
    g = LinearGain(2.5)
    assert g(2.0) == 5.0 and g.inverse(5.0) == pytest.approx(2.0)
    p = PowerGain(3.0, 0.5)
    assert p(4.0) == pytest.approx(6.0) and p.inverse(6.0) == pytest.approx(4.0)
    c = Gain(lambda s: s + s ** 3)
    assert c.inverse(10.0) == pytest.approx(2.0, abs=1e-12)
    np.testing.assert_allclose(p(np.array([1.0, 9.0])), [3.0, 9.0])
    with pytest.raises(ConfigError):
        PowerGain(-1.0)


def _d(t):
    return np.array([0.05 * math.sin(0.3 * t)])


def test_snorm_closed_forms():
    T = 20.0
    l2 = SNorm.l2()
    exact = 0.0025 * (T / 2.0 - math.sin(0.6 * T) / 1.2)
    assert l2.evaluate(_d, 0.0, T) == pytest.approx(exact, rel=1e-9)
    ts = np.linspace(0.0, T, 41)
    np.testing.assert_allclose(l2.cumulative(_d, ts), 0.0025 * (ts / 2.0 - np.sin(0.6 * ts) / 1.2),
                               rtol=1e-8, atol=1e-13)
    sup = SNorm.sup()
    assert sup.evaluate(_d, 0.0, T) == pytest.approx(0.05, rel=1e-10)
    # before the first peak (t < π/0.6) the sup is the current value
    assert sup.evaluate(_d, 0.0, 3.0) == pytest.approx(0.05 * math.sin(0.9), rel=1e-8)
    cum = sup.cumulative(_d, ts)
    assert np.all(np.diff(cum) >= 0.0)
    # mixed a, b with ω = identity: a ∫|d| + b sup, ∫_0^{π/0.3} 0.05 sin = 0.1/0.3
    mixed = SNorm(2.0, 3.0)
    assert mixed.evaluate(_d, 0.0, math.pi / 0.3) == pytest.approx(2.0 * 0.1 / 0.3 + 3.0 * 0.05, rel=1e-8)
    assert l2.evaluate(None, 0.0, 5.0) == 0.0


def test_snorm_bad_input():
    with pytest.raises(ConfigError):
        SNorm(0.0, 0.0)
    with pytest.raises(ConfigError):
        SNorm(-1.0, 1.0)
    with pytest.raises(ConfigError):
        SNorm.sup().cumulative(_d, [1.0, 0.0])


def test_lure_gain_formula():
    P1, P2 = np.diag([1.0, 2.0]), np.array([[2.0, 0.5], [0.5, 1.0]])
    a1, a2 = 1.0, 4.0
    Bm = np.array([[0.0], [2.0]])
    rho = max(2.0 / (1.0 * 1.0), np.linalg.eigvalsh(P2)[-1] / (2.0 * np.linalg.eigvalsh(P2)[0]))
    g, norm = lure_gain([P1, P2], [a1, a2], Bm)
    assert g.coefficient == pytest.approx(2.0 * rho * 2.0)
    assert g.power == 0.5 and norm.a == 1.0 and norm.b == 0.0
    gs, ns = lure_gain([P1, P2], [a1, a2], Bm, norm="sup")
    rho_s = max(2.0 / 1.0, np.linalg.eigvalsh(P2)[-1] / (4.0 * np.linalg.eigvalsh(P2)[0]))
    assert gs.coefficient == pytest.approx(2.0 * rho_s * 2.0) and ns.b == 1.0


# ---------------------------------------------------------------------------------------------
# observers
# ---------------------------------------------------------------------------------------------


def test_observer_gains_and_ackermann():
    assert observer_gains((1.0, 1.0)) == (2.0, 1.0)
    assert observer_gains((3.0, 3.0)) == (6.0, 9.0)
    assert observer_gains((5.0, 5.0)) == (10.0, 25.0)
    for name, (k1, k2) in pc.GAINS.items():
        lam = pc.POLES[name]
        K = ackermann_observer([[0.0, 1.0], [0.0, 0.0]], [[1.0, 0.0]], [-lam[0], -lam[1]])
        np.testing.assert_allclose(K.ravel(), [k1, k2], atol=1e-12)
    with pytest.raises(ConfigError):
        observer_gains((-1.0, 1.0))


@pytest.mark.parametrize("method", ["shifted", "plain"])
def test_lyapunov_certificate_inequality(method):
    for name, (k1, k2) in pc.GAINS.items():
        G = pc.error_matrix(k1, k2)
        c = lyapunov_certificate(G, method=method)
        L = G.T @ c.P + c.P @ G + c.alpha * c.P
        assert np.max(np.linalg.eigvalsh(L)) <= 1e-9
        assert c.verified
        lam = pc.POLES[name][0]
        assert c.margin == pytest.approx(lam)
        if method == "shifted":
            assert c.alpha == pytest.approx(lam)  # α = 2 · 0.5 · σ
            assert c.residual == pytest.approx(-1.0, abs=1e-9)  # = -λmin(Q), Q = I
        else:
            # the largest α with -I <= -α P
            assert c.alpha == pytest.approx(1.0 / np.linalg.eigvalsh(c.P)[-1], rel=1e-10)
            assert c.residual == pytest.approx(0.0, abs=1e-9)


def test_lyapunov_certificate_bad_input():
    with pytest.raises(ConfigError):
        lyapunov_certificate(np.array([[1.0, 0.0], [0.0, -1.0]]))  # not Hurwitz
    with pytest.raises(ConfigError):
        lyapunov_certificate(pc.error_matrix(2, 1), fraction=1.0)
    with pytest.raises(ConfigError):
        lyapunov_certificate(pc.error_matrix(2, 1), Q=-np.eye(2))


def test_lmi9_minimises_condition():
    fam = pendulum_family()
    for name, (k1, k2) in pc.GAINS.items():
        G = pc.error_matrix(k1, k2)
        cert = fam.certificates[name]
        r = solve_lmi9(G, cert.alpha)
        assert r.feasible
        assert r.residual <= 1e-6
        assert r.condition <= cert.condition * (1 + 1e-6)
    # infeasible: α beyond twice the stability margin
    r = solve_lmi9(pc.error_matrix(2, 1), 2.5)
    assert not r.feasible


# ---------------------------------------------------------------------------------------------
# entry levels, dwell-time functions
# ---------------------------------------------------------------------------------------------

EXP = {"a": ExponentialKL(1.5, 0.7), "b": ExponentialKL(2.0, 2.0), "c": ExponentialKL(1.2, 0.3)}
LV = (0.1, 0.5, 3.0)
MODES = ("a", "b", "a", "c")


def _closed_T(q, s):
    """Reference: eqs. (23), (24) of the paper for exponential bounds with χ from the bounds."""
    g = [EXP[m].gain for m in MODES]
    r = [EXP[m].rate for m in MODES]
    full = (0.0, *LV)
    if q == 0:
        return math.log(2.0 * g[0]) / r[0]
    chi_prev = full[q] / g[q - 1]
    return math.log(g[q] * s / chi_prev) / r[q]


def test_partition_from_bounds_entry_levels():
    part = partition_from_bounds(LV, MODES, EXP)
    assert isinstance(part, Partition)
    np.testing.assert_allclose(part.entry, [0.1 / 1.5, 0.5 / 2.0, 3.0 / 1.5])


def test_partition_from_bounds_rejects_empty_band():
    with pytest.raises(ConfigError) as ei:
        partition_from_bounds((0.1, 0.15, 3.0), MODES, EXP)  # χ_b(0.15) = 0.075 < Δ_1
    assert ei.value.field == "partition.entry[1]"
    with pytest.raises(ConfigError):
        partition_from_bounds(LV, ("a", "b", "a", "zzz"), EXP)


def test_dwell_numeric_equals_closed_form():
    part = partition_from_bounds(LV, MODES, EXP)
    T = DwellTimeFunction(part, EXP)
    full = part.levels
    for q in range(part.M + 1):
        hi = full[q + 1] if q < part.M else 10.0 * full[q]
        for s in np.linspace(full[q], hi, 7)[:-1]:
            c = T.closed_form(q, s)
            n = T.numeric(q, s)
            assert abs(c - n) <= 1e-10
            assert c == pytest.approx(_closed_T(q, s), abs=1e-12)
    # the callable is what a DwellTimeSupervisor gets; clipped on the last interval only
    assert T(3, 1e6) == pytest.approx(T.t_max) and T.t_max == pytest.approx(_closed_T(3, 30.0))
    assert T(1, 0.3) == pytest.approx(_closed_T(1, 0.3))


def test_dwell_robust_variant():
    part = partition_from_bounds(LV, MODES, EXP)
    gam = LinearGain(2.0)
    D = [0.005, 0.01, 0.02, 0.1]
    T = DwellTimeFunction(part, EXP, D=D, gamma=gam)
    for q, s in ((0, 0.05), (1, 0.2), (2, 1.0), (3, 5.0)):
        tgt = (0.05 if q == 0 else part.entry[q - 1]) - 2.0 * D[q]
        b = EXP[MODES[q]]
        s_eff = 0.1 if q == 0 else s
        ref = math.log(b.gain * s_eff / tgt) / b.rate
        assert T(q, s) == pytest.approx(ref, abs=1e-12)
        assert abs(T.numeric(q, s) - ref) <= 1e-10
        assert T(q, s) > DwellTimeFunction(part, EXP)(q, s)  # disturbances lengthen the dwell
    with pytest.raises(ConfigError) as ei:
        DwellTimeFunction(part, EXP, D=[0.0, 0.05, 0.0, 0.0], gamma=gam)  # γ(D_1) = 0.1 >= χ_0
    assert ei.value.field == "D[1]"
    with pytest.raises(ConfigError):
        DwellTimeFunction(part, EXP, D=D)  # no gamma


def test_dwell_numeric_for_general_bounds():
    rat = {m: KLBound(lambda s, t, k=b.gain: k * s / (1.0 + t) ** 2) for m, b in EXP.items()}
    part = partition_from_bounds(LV, MODES, rat)
    T = DwellTimeFunction(part, rat)
    # β(s, T) = target  ⇔  T = sqrt(k s / target) - 1
    for q, s in ((1, 0.3), (2, 2.0), (3, 4.0)):
        k = EXP[MODES[q]].gain
        assert T(q, s) == pytest.approx(math.sqrt(k * s / part.entry[q - 1]) - 1.0, rel=1e-10)
    with pytest.raises(ConfigError):
        DwellTimeFunction(part, rat, method="closed")


def test_dwell_function_drives_supervisor():
    bnds = pendulum_family().bounds
    lv = (0.1, 1.6, 25.0)
    part = partition_from_bounds(lv, pc.INTERVAL_MODES, bnds)
    T = DwellTimeFunction(part, bnds)
    sup = DwellTimeSupervisor(part, T)
    x0 = np.array([0.5, 0.0, 0.5 - 21.0, -21.0])  # |e(0)| = 29.7: starts with slow on [25, ∞)
    res = simulate(pc.pendulum_system(False), sup, x0, (0.0, 40.0), rtol=1e-9, atol=1e-11, n_samples=801)
    assert res.ok
    # the conservative Lyapunov dwell (T_3 ≈ 17 s) lets slow bring |e| straight into interval 0
    assert res.n_switches >= 1
    assert check_switch_log(res, sup).ok
    # every gap at least the dwell of the interval left
    t_prev, q_prev, s_prev = 0.0, res.initial_interval, float(res.s[0])
    for j in range(res.n_switches):
        assert res.switches.t[j] - t_prev >= T(q_prev, s_prev) - 1e-9
        t_prev, q_prev, s_prev = res.switches.t[j], res.switches.to_interval[j], res.switches.s[j]


# ---------------------------------------------------------------------------------------------
# Assumption 2
# ---------------------------------------------------------------------------------------------


def test_assumption2_holds_for_consistent_partition():
    part = partition_from_bounds((0.1, 0.5, 3.0), MODES, EXP)
    rep = check_assumption2(part, EXP, DwellTimeFunction(part, EXP))
    assert rep.holds, rep.reasons
    assert rep.t_min == pytest.approx(min(_closed_T(q, part.levels[q]) for q in (1, 2, 3)))


def test_assumption2_fails_for_paper_partition_with_lyapunov_bounds():
    bnds = pendulum_family().bounds
    rep = check_assumption2(pc.pendulum_partition(), bnds, pc.T_MIN)
    assert not rep.holds
    v = {x.q: x for x in rep.verdicts}
    # fast from Δ_2 = 2: β = 2 sqrt(2κ) > Δ_3 = 5
    assert not v[1].ok and any("> Δ_3 = 5" in r for r in v[1].reasons)
    assert v[1].overshoot == pytest.approx(2.0 * bnds["fast"].gain)
    # median on [2, 5): empty entry band
    assert not v[2].ok and any("empty entry band" in r for r in v[2].reasons)
    # the case's entry ratio 0.9 lies above χ_θ(Δ_{q+1})
    assert any("entry level χ_0" in r for r in v[0].reasons)
    assert v[3].ok
    assert rep.t_min == pytest.approx(pc.T_MIN)


def test_assumption2_dwell_conditions():
    part = partition_from_bounds((0.1, 0.5, 3.0), MODES, EXP)
    rep = check_assumption2(part, EXP, [0.0, 0.1, 0.0, 0.1])  # T_2 = 0 not allowed (only T_0)
    assert not rep.holds
    assert rep.verdicts[0].ok  # T_0 = 0 is fine (Remark 3)
    assert not rep.verdicts[2].ok and "separated from zero" in rep.verdicts[2].reasons[0]
    rep = check_assumption2(part, EXP, lambda q, s: 0.1 + math.log1p(s))  # unbounded on [Δ_M, ∞)
    assert not rep.holds and not rep.verdicts[3].ok
    assert any("T_3 is unbounded" in r for r in rep.verdicts[3].reasons), rep.verdicts[3].reasons
    assert rep.verdicts[3].dwell_sup == math.inf
    assert all(v.ok for v in rep.verdicts[:3])  # bounded on the bounded intervals
    # a dwell that saturates (bounded on [Δ_M, ∞)) is accepted, with its supremum
    rep = check_assumption2(part, EXP, lambda q, s: 0.1 + min(s, 5.0))
    assert rep.verdicts[3].ok and rep.verdicts[3].dwell_sup == pytest.approx(5.1)


def test_assumption2_gain_one():
    # gain 1 (β(s, 0) = s): χ(Δ) = Δ, so entry levels from the bound are not < Δ_{q+1}
    b1 = {"a": ExponentialKL(1.0, 1.0), "b": ExponentialKL(1.0, 2.0)}
    with pytest.raises(ConfigError):
        partition_from_bounds((0.1, 1.0), ("a", "b", "a"), b1)
    part = Partition((0.1, 1.0), ("a", "b", "a"), entry=0.5)
    rep = check_assumption2(part, b1)
    assert rep.holds  # any entry level below Δ_{q+1} is then consistent
    assert rep.verdicts[1].entry_bound == pytest.approx(1.0)
    # an overshooting mode on a narrow partition fails with its reason
    b2 = {"a": ExponentialKL(3.0, 1.0), "b": ExponentialKL(3.0, 2.0)}
    rep = check_assumption2(Partition((0.1, 0.2, 0.4), ("a", "b", "a", "b"), entry=0.6), b2)
    assert not rep.holds
    assert any("β_{a}(Δ_1 = 0.1, 0) = 0.3 > Δ_2 = 0.2" in r for r in rep.reasons)


# ---------------------------------------------------------------------------------------------
# theorem bounds and corollaries
# ---------------------------------------------------------------------------------------------


def test_theorem_bounds_closed_form():
    part = partition_from_bounds(LV, MODES, EXP)
    gam = LinearGain(4.0)
    kmax = 2.0
    gM = EXP["c"].gain
    for s0 in (0.01, 1.0, 10.0):
        for S in (0.0, 0.1, 1.0):
            g = 4.0 * S
            ref1 = kmax * max(2 * 3.0, s0) + g + gM * 2 * g
            ref2 = kmax * max(3.0, s0) + g
            assert theorem1_bound(s0, S, part, EXP, gam) == pytest.approx(ref1)
            assert theorem2_bound(s0, S, part, EXP, gam) == pytest.approx(ref2)
    np.testing.assert_allclose(theorem1_bound(1.0, np.array([0.0, 1.0]), part, EXP, gam),
                               [12.0, 12.0 + 4.0 + 1.2 * 8.0])
    with pytest.raises(ConfigError):
        theorem1_bound(1.0, 0.5, part, EXP, None)  # S > 0 needs a gain


def test_corollary_estimates_closed_form():
    part = partition_from_bounds(LV, MODES, EXP)
    T = DwellTimeFunction(part, EXP)
    s0 = 2.0  # interval 2
    est = corollary1_time(T, s0)
    ref = _closed_T(2, s0) + _closed_T(1, 0.5) + _closed_T(0, 0.0)
    assert est.r == 2 and est.total == pytest.approx(ref)
    assert est.paper_total == pytest.approx(_closed_T(2, 3.0) + _closed_T(1, 0.5) + _closed_T(0, 0.0))
    assert est.total <= est.paper_total
    # last interval: the first (unclipped) dwell
    big = corollary1_time(T, 1e4)
    assert big.total == pytest.approx(_closed_T(3, 1e4) + _closed_T(2, 3.0) + _closed_T(1, 0.5) + _closed_T(0, 0))
    assert math.isinf(big.paper_total)
    c3 = corollary3_time(T, s0)
    ref3 = _closed_T(2, 3.0) + _closed_T(3, 3.0) + _closed_T(2, 3.0) + _closed_T(1, 0.5) + _closed_T(0, 0.0)
    assert c3.total == pytest.approx(ref3)
