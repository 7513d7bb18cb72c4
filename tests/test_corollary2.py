"""Corollary 2 (closed form vs its definition), and Theorems 1, 2 / Corollary 2 along pendulum simulations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from supervisory.analysis.certificates import certify, certify_batch
from supervisory.analysis.dwell import DwellTimeFunction
from supervisory.analysis.estimates import ExponentialKL, KLBound
from supervisory.analysis.theorems import corollary2_check
from supervisory.cases import pendulum as pc
from supervisory.core.partition import Partition
from supervisory.core.supervisors import HysteresisSupervisor
from supervisory.analysis import pendulum_study as pcert


def _two_mode(k_up, r_up, k_lo, r_lo, d1=1.0):
    bounds = {"lo": ExponentialKL(k_lo, r_lo), "up": ExponentialKL(k_up, r_up)}
    part = Partition([d1], ["lo", "up"], entry=[d1 / k_lo])
    return DwellTimeFunction(part, bounds), bounds, part


def _brute_tau_star(b_up, b_lo, s, Tq, chi, L, n=200001):
    tau = np.linspace(0.0, L, n, endpoint=False)
    f = np.array([b_up(s, Tq + x) - b_lo(chi, x) for x in tau])
    neg = np.nonzero(f < 0)[0]
    return 0.0 if neg.size == 0 else float(tau[neg[-1]] + (tau[1] - tau[0]))


@pytest.mark.parametrize("k_up,r_up,k_lo,r_lo", [(2.0, 1.0, 1.5, 3.0), (3.0, 1.0, 4.0, 1.5), (2.0, 2.0, 1.2, 1.0),
                                                 (2.0, 1.0, 1.3, 1.0)])
def test_closed_form_against_definition(k_up, r_up, k_lo, r_lo):
    T, b, part = _two_mode(k_up, r_up, k_lo, r_lo)
    rep_c = corollary2_check(T, method="closed")
    rep_n = corollary2_check(T, method="numeric")
    iv_c, iv_n = rep_c.intervals[0], rep_n.intervals[0]
    chi = part.entry[0]
    L = math.log(k_lo * 1.0 / 0.5) / r_lo  # T_0 by eq. (23): β_lo(Δ_1, T_0) = 0.5 Δ_1
    assert iv_c.window == pytest.approx(L, rel=1e-12)
    # hand formula: f >= 0 iff e^{(r_lo - r_up) τ} >= k_lo (target of (24) = χ)
    if r_lo > r_up:
        ts = max(0.0, math.log(k_lo) / (r_lo - r_up))
        expect = ts < L
    elif r_lo == r_up:
        expect = k_lo <= 1.0
    else:
        expect = False
    assert iv_c.holds == expect == iv_n.holds
    s = 3.0
    Tq = T.raw(1, s)
    brute = _brute_tau_star(b["up"], b["lo"], s, Tq, chi, L)
    assert iv_c.tau_star == pytest.approx(min(brute, L), abs=2e-4 * max(L, 1.0))
    assert iv_n.tau_star == pytest.approx(iv_c.tau_star, abs=1e-6 * max(L, 1.0))
    if expect:  # the switched estimate reaches the level no later than the upper mode alone
        assert iv_c.gain >= -1e-9
        for s in iv_c.s_checked:
            alone = b["up"].time_to(s, iv_c.level)
            assert alone >= T.raw(1, s) + L - 1e-9


def test_numeric_on_a_non_exponential_bound():
    up = KLBound(lambda s, t: 2.0 * s / (1.0 + t) ** 2, "up")
    lo = ExponentialKL(1.5, 2.0)
    part = Partition([1.0], ["lo", "up"], entry=[1.0 / 1.5])
    T = DwellTimeFunction(part, {"lo": lo, "up": up})
    iv = corollary2_check(T, method="numeric").intervals[0]
    s = 2.0
    brute = _brute_tau_star(up, lo, s, T.raw(1, s), part.entry[0], iv.window)
    assert iv.tau_star >= min(brute, iv.window) - 1e-3
    # a power-law bound decays slower than any exponential eventually: the mode below is faster late
    assert iv.holds == (iv.tau_star < iv.window)


def test_pendulum_certified_partition_verdicts_match_hand_formula():
    part, T, fam = pcert.certified_pendulum()
    rep = corollary2_check(T)
    for iv in rep.intervals:
        bq, bl = fam.bounds[iv.mode], fam.bounds[iv.lower_mode]
        L = T.raw(iv.q - 1, part.entry[iv.q - 1])
        if bl.rate > bq.rate:
            expect = math.log(bl.gain) / (bl.rate - bq.rate) < L
        else:
            expect = bl.gain <= 1.0
        assert iv.holds == expect
    assert [iv.holds for iv in rep.intervals] == [iv.holds for iv in corollary2_check(T, method="numeric").intervals]


def test_compiled_dwell_equals_the_dwell_function():
    part, T, _ = pcert.certified_pendulum()
    f = pcert.compiled_dwell(T)
    for q in range(part.M + 1):
        hi = part.levels[q + 1] if q < part.M else 50 * part.levels[part.M]
        for s in np.linspace(part.levels[q], hi, 41):
            assert f(q, float(s)) == pytest.approx(T(q, float(s)), rel=1e-12, abs=1e-12)


def test_corollary2_along_pendulum_simulations():
    c = pcert.corollary2_certificate(n_runs=60)
    held = [iv for iv in c["intervals"] if iv["holds"]]
    assert held, "the certified pendulum partition has an interval where Corollary 2 applies"
    for iv in held:
        assert iv["n_runs"] == 60
        assert iv["n_exceeding_estimate"] == 0
        assert iv["max_measured_over_estimate"] <= 1.0


def test_pendulum_theorem_certificates_1000_runs():
    c = pcert.pendulum_theorem_certificates(n_runs=1000, t_final=20.0)
    for pname in ("paper", "certified"):
        for kind, thm in (("dwell", "theorem1"), ("hysteresis", "theorem2")):
            for d in ("none", "sin"):
                r = c[pname][kind][d]
                assert r["kind"] == thm and r["n_runs"] == 1000
                assert r["n_violations"] == 0 and not r["not_completed"]
                assert r["guaranteed"] == (pname == "certified")


def test_batch_certificate_detects_violations_and_agrees_with_pointwise():
    from supervisory.scale.batch import simulate_batch
    from supervisory.simulation import simulate

    part, T, fam = pcert.certified_pendulum()
    sup = HysteresisSupervisor(part)
    sy = pc.pendulum_system(False)
    X = pcert.pendulum_initial_states(30, seed=4)
    res = simulate_batch(sy, sup, X, (0.0, 10.0), engine="numba", rtol=1e-9, atol=1e-11, workers=2)
    ok = certify_batch(res, sy, sup, fam.bounds)
    assert ok.n_violations == 0
    # a bound that is too small (overshoot factor 1: max{Δ_M, s0}) must be violated when the top mode
    # overshoots (the fast observer peaks near 2 |e0| from some directions)
    tight = {m: ExponentialKL(1.0, 1.0) for m in fam.bounds}
    sup_p = HysteresisSupervisor(Partition([0.1, 0.5], ["median", "fast", "fast"], entry=0.9))
    res_p = simulate_batch(sy, sup_p, X, (0.0, 10.0), engine="numba", rtol=1e-9, atol=1e-11, workers=2)
    bad = certify_batch(res_p, sy, sup_p, tight)
    assert bad.n_violations > 0
    # for d ≡ 0 the batch margin of a run equals the pointwise margin's minimum (the bound is constant)
    j = ok.worst_run
    r1 = simulate(sy, sup, X[j], (0.0, 10.0), engine="numba", rtol=1e-9, atol=1e-11, n_samples=20001)
    pc1 = certify(r1, fam.bounds, sup, disturbance=None)
    assert pc1.ok
    assert pc1.min_margin == pytest.approx(ok.min_margin, abs=1e-3 * max(1.0, abs(ok.min_margin)))
