"""Property tests of sampled supervisors: random partitions, periods, offsets, delays, noise, quantization.

Scalar modes ``x' = a_q x`` (``y = x``) have the closed-form flow ``x(t) = x(τ) e^{a (t - τ)}``, so the
whole sampled run has a closed form: :func:`reference` steps from instant to instant (samples and
effects, docs/sampled.md) with the rules of eq. (7) / eq. (3) read on samples, written here again
(independent of ``supervisory.engine``).  Switch times are sample-grid doubles, so they must be equal
to the last bit; draws where a measured value lies within 1e-7 of a level are discarded (the engine's
``x(t_k)`` differs from the closed form by ~1e-12, which could legitimately tip such a decision).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import supervisory as sv

RATES = (-2.0, -1.0, 1.0, 3.0)
T_END = 2.0
TOL = dict(rtol=1e-12, atol=1e-14)


@st.composite
def scenarios(draw):
    M = draw(st.integers(1, 3))
    gaps = draw(st.lists(st.floats(0.3, 1.5), min_size=M, max_size=M))
    levels = [0.0] + list(np.cumsum(gaps) * 0.5)
    ratios = [draw(st.sampled_from([1.0, 0.9, 0.97, 0.99])) for _ in range(M)]
    entry = [max(levels[q], r * levels[q + 1]) if r < 1.0 else levels[q] for q, r in enumerate(ratios)]
    # a band [Δ_q, χ_q) must be non-empty for q = 0 (the target of the last down-switch); others may be empty
    entry[0] = max(entry[0], 0.9 * levels[1])
    rates = [draw(st.sampled_from(RATES)) for _ in range(M + 1)]
    kind = draw(st.sampled_from(["hysteresis", "dwell"]))
    dwell = draw(st.floats(0.05, 0.4))
    period = draw(st.sampled_from([0.1, 0.05, 0.03, 0.013]))
    offset = draw(st.floats(0.0, 0.99)) * period
    delay = draw(st.sampled_from([0.0, 0.5, 1.0])) * period
    noise = draw(st.sampled_from([None, 0.0, 0.01, 0.05]))
    quant = draw(st.sampled_from([None, 0.01, 0.05]))
    seed = draw(st.integers(0, 50))
    x0 = draw(st.floats(0.05, 1.2 * levels[-1] + 0.2))
    return dict(levels=levels, entry=entry, rates=rates, kind=kind, dwell=dwell, period=period, offset=offset,
                delay=delay, noise=noise, quant=quant, seed=seed, x0=x0)


def _linear(a):
    return lambda t, x, d: (a * x[0],)


def build(sc):
    names = [f"m{q}" for q in range(len(sc["rates"]))]
    modes = {nm: sv.Mode(_linear(a)) for nm, a in zip(names, sc["rates"])}
    system = sv.SwitchedSystem(modes=modes, output=lambda x: (x[0],), n_state=1)
    part = sv.Partition(levels=sc["levels"], modes=names, entry=sc["entry"])
    inner = sv.HysteresisSupervisor(part) if sc["kind"] == "hysteresis" else sv.DwellTimeSupervisor(part, sc["dwell"])
    sup = sv.SampledSupervisor(inner, sc["period"], offset=sc["offset"], delay=sc["delay"], noise=sc["noise"],
                               quantization=sc["quant"], seed=sc["seed"])
    return system, sup


def _interval(levels, s):
    return max(int(np.searchsorted(levels, s, side="right")) - 1, 0)


def reference(sc):
    """The closed-form sampled run: switch times, from/to intervals; ``None`` for a borderline draw."""
    lv, en, rates = np.array(sc["levels"]), np.array(sc["entry"]), sc["rates"]
    M = len(lv) - 1
    per, off, dl = sc["period"], sc["offset"], sc["delay"]
    n = int(math.floor((T_END - off) / per)) + 2
    times = [off + k * per for k in range(n)]
    times = [t for t in times if t <= T_END]
    n = len(times)
    p_noise = np.zeros((n, 1))
    if sc["noise"]:
        p_noise = np.random.default_rng(sc["seed"]).standard_normal((n, 1)) * sc["noise"]
    q_eff = _interval(lv, abs(sc["x0"]))
    x, t = sc["x0"], 0.0
    q_dec, until = None, -math.inf
    events = []  # (t, kind, payload)
    out = []
    pending = None
    tight = False
    for k in range(n):
        tk = times[k]
        if pending is not None and pending[0] <= tk:
            te, qn = pending
            x *= math.exp(rates[q_eff] * (te - t))
            t = te
            if qn != q_eff:
                out.append((te, q_eff, qn))
            q_eff = qn
            pending = None
        x *= math.exp(rates[q_eff] * (tk - t))
        t = tk
        v = x + p_noise[k, 0]
        if sc["quant"]:
            v = sc["quant"] * np.rint(v / sc["quant"])
        s = abs(v)
        crit = list(lv[1:]) + list(en)
        if min(abs(s - c) for c in crit) < 1e-7:
            tight = True
        if q_dec is None:
            q_dec = _interval(lv, s)
            until = tk + sc["dwell"]
        elif sc["kind"] == "hysteresis":
            while True:
                up = q_dec < M and (q_dec + 1 == M or en[q_dec + 1] > lv[q_dec + 1])
                down = q_dec > 0 and en[q_dec - 1] > lv[q_dec - 1]
                if up and s >= lv[q_dec + 1]:
                    q_dec += 1
                elif down and s < en[q_dec - 1]:
                    q_dec -= 1
                else:
                    break
        elif tk >= until:
            b = _interval(lv, s)
            b = b if (b == M or s < en[b]) else -1
            if b >= 0 and b != q_dec:
                q_dec = b
                until = tk + sc["dwell"]
        first_now = k == 0 and off + dl == 0
        if dl == 0:
            if q_dec != q_eff and not first_now:
                out.append((tk, q_eff, q_dec))
            q_eff = q_dec
        else:
            te = tk + dl if dl < per else (times[k + 1] if k + 1 < n else tk + per)
            pending = (te, q_dec)
    if pending is not None and pending[0] <= T_END and pending[1] != q_eff:
        out.append(pending + ())
        out[-1] = (pending[0], q_eff, pending[1])
    del events
    return None if tight else out


@pytest.mark.parametrize("engine", ["scipy", "numba"])
def test_sampled_runs_equal_the_closed_form_and_pass_the_checker(engine):
    @settings(max_examples=150, deadline=None)
    @given(sc=scenarios())
    def prop(sc):
        _one(sc, engine)

    prop()


def _one(sc, engine):
    ref = reference(sc)
    assume(ref is not None)
    system, sup = build(sc)
    r = sv.simulate(system, sup, [sc["x0"]], (0.0, T_END), max_switches=10_000, engine=engine, **TOL)
    assert r.status == sv.Status.COMPLETED
    c = sv.check_switch_log(r, sup)
    assert c.ok, c.violations
    got = [(float(a), int(b), int(c_)) for a, b, c_ in zip(r.switches.t, r.switches.from_interval,
                                                           r.switches.to_interval)]
    assert got == [(float(a), int(b), int(c_)) for a, b, c_ in ref]
