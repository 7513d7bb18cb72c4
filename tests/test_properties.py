"""Property tests (issue 5, item 14): random partitions, entry levels, dwell times, linear modes.

Modes are scalar ``x' = a x`` or planar ``x' = (a I + w J) x`` with the output ``y = x``: in both
cases ``s(t) = s_j e^{a (t - t_j)}`` is monotone in each mode, so the whole switching signal has a
closed form, computed here by :func:`reference` straight from the rules of DESIGN §3 (independent
of ``supervisory.engine.logic``).  Properties, on every engine:

* ``check_switch_log`` never fails;
* only adjacent switches under the hysteresis supervisor;
* every dwell time is respected;
* the switch count equals the closed form's and the times agree to 1e-6, so the engines agree
  with each other; a direct scipy-vs-numba comparison runs on top.

The deterministic profile ``ci`` (tests/conftest.py, ``derandomize=True``) runs 2,000 examples of
the main property per engine.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import supervisory as sv

# a small pool: the compiled engine compiles once per set of modes a partition uses (15 sets here)
RATES = (-2.0, -1.0, 1.0, 3.0)
OMEGA = 2.0
T_END = 2.0
MAX_SW = 60
TOL = dict(rtol=1e-10, atol=1e-13)


def _scalar(a):
    def rhs(t, x, d):
        return a * x

    return rhs


def _planar(a):
    def rhs(t, x, d):
        return np.array([a * x[0] - OMEGA * x[1], OMEGA * x[0] + a * x[1]])

    return rhs


def _out(x):
    return x.copy()


# Module-level pools: the same function objects in every example (the compiled engine caches them).
SCALAR = sv.SwitchedSystem({f"r{i}": sv.Mode(_scalar(a)) for i, a in enumerate(RATES)}, output=_out, n_state=1)
PLANAR = sv.SwitchedSystem({f"r{i}": sv.Mode(_planar(a)) for i, a in enumerate(RATES)}, output=_out, n_state=2)


@st.composite
def scenarios(draw):
    M = draw(st.integers(1, 3))
    inc = draw(st.lists(st.floats(0.2, 2.0), min_size=M, max_size=M))
    levels = list(np.cumsum(inc))
    full = [0.0, *levels]
    frac = draw(st.lists(st.floats(0.05, 0.95), min_size=M, max_size=M))
    entry = [full[q] + f * (full[q + 1] - full[q]) for q, f in enumerate(frac)]
    rate_idx = draw(st.lists(st.integers(0, len(RATES) - 1), min_size=M + 1, max_size=M + 1))
    dwell_kind = draw(st.sampled_from(["hysteresis", "dwell", "dwell-T0=0"]))
    dwell = draw(st.lists(st.floats(0.05, 0.5), min_size=M + 1, max_size=M + 1))
    if dwell_kind == "dwell-T0=0":
        dwell[0] = 0.0
    s0 = draw(st.floats(0.05, 1.3 * levels[-1]))
    planar = draw(st.booleans())
    angle = draw(st.floats(0.0, 2 * math.pi))
    return dict(levels=levels, entry=entry, rate_idx=rate_idx, kind=dwell_kind, dwell=dwell, s0=s0,
                planar=planar, angle=angle)


def build(sc):
    part = sv.Partition(sc["levels"], [f"r{i}" for i in sc["rate_idx"]], entry=sc["entry"])
    if sc["kind"] == "hysteresis":
        sup = sv.HysteresisSupervisor(part)
    else:
        sup = sv.DwellTimeSupervisor(part, dwell=sc["dwell"])
    if sc["planar"]:
        x0 = [sc["s0"] * math.cos(sc["angle"]), sc["s0"] * math.sin(sc["angle"])]
        return PLANAR, sup, x0
    return SCALAR, sup, [sc["s0"]]


# --- the closed-form reference (DESIGN §3, written out for s = s_j e^{a (t - t_j)}) ----------------


def _interval(full, s):
    return max(k for k in range(len(full)) if s >= full[k])


def _band(full, entry, s):
    q = _interval(full, s)
    M = len(full) - 1
    return q if (q == M or s < entry[q]) else -1


def reference(sc, t_end=T_END, max_sw=MAX_SW):
    """Switch times ``(t, from, to)``, the times of all events, and the dwell ends that fall on a band edge."""
    full = [0.0, *sc["levels"]]
    entry = sc["entry"]
    M = len(full) - 1
    rates = [RATES[i] for i in sc["rate_idx"]]
    dwell = sc["dwell"] if sc["kind"] != "hysteresis" else None
    t, s = 0.0, sc["s0"]
    q = _interval(full, s)
    out, critical, edge = [], [], []
    while len(out) < max_sw:
        a = rates[q]
        if dwell is not None:
            td = t + dwell[q]
            if td >= t_end:
                critical.append(td)
                return out, critical, edge
            sd = s * math.exp(a * (td - t))
            critical.append(td)
            if any(abs(sd - v) <= 1e-8 * v for v in full[1:] + list(entry)):
                edge.append(td)  # the dwell ends with s on a band edge: either side is correct
            k = _band(full, entry, sd)
            if k != -1 and k != q:
                t, s = td, sd
                out.append((t, q, k))
                q = k
                continue
            # first band k != q reached by the monotone s from sd
            if a > 0:
                cands = [(full[k], k) for k in range(1, M + 1) if full[k] > sd and k != q]
                c = min(cands) if cands else None
            else:
                cands = [(entry[k], k) for k in range(M) if entry[k] < sd and k != q]
                c = max(cands) if cands else None
            if c is None:
                return out, critical, edge
            tn = td + math.log(c[0] / sd) / a
            if tn >= t_end:
                critical.append(tn)
                return out, critical, edge
            t, s = tn, c[0]
            out.append((t, q, c[1]))
            q = c[1]
        else:
            if a > 0 and q < M:
                level, nq = full[q + 1], q + 1
            elif a < 0 and q > 0:
                level, nq = entry[q - 1], q - 1
            else:
                return out, critical, edge
            tn = t + math.log(level / s) / a
            critical.append(tn)
            if tn >= t_end:
                return out, critical, edge
            t, s = tn, level
            out.append((t, q, nq))
            q = nq
    return out, critical, edge


def well_posed(sc):
    """Reject the measure-zero cases where a tolerance-sized error may change the discrete outcome."""
    full = [0.0, *sc["levels"]]
    ref, critical, edge = reference(sc)
    if len(ref) >= MAX_SW or edge:
        return None
    if any(abs(c - T_END) < 1e-6 for c in critical):
        return None
    # start within 1e-9 of a level or an entry level
    for v in full[1:] + list(sc["entry"]):
        if abs(sc["s0"] - v) <= 1e-9 * max(1.0, v):
            return None
    return ref


def check_invariants(res, sup, sc):
    chk = sv.check_switch_log(res, sup)
    assert chk.ok, chk.violations
    frm, to, ts = res.switches.from_interval, res.switches.to_interval, res.switches.t
    if isinstance(sup, sv.HysteresisSupervisor):
        assert np.all(np.abs(to - frm) == 1), list(zip(frm, to))
    else:
        starts = np.concatenate([[0.0], ts])
        into = np.concatenate([[res.initial_interval], to])
        need = np.array([sc["dwell"][k] for k in into[:-1]])
        gaps = np.diff(starts)
        assert np.all(gaps >= need - 1e-9 * (1 + starts[1:])), (gaps, need)


def compare_reference(res, ref):
    assert res.status is sv.Status.COMPLETED, res.message
    assert len(res.switches) == len(ref), (res.switches.records(), ref)
    if ref:
        np.testing.assert_allclose(res.switches.t, [r[0] for r in ref], rtol=0, atol=1e-6)
        assert list(res.switches.from_interval) == [r[1] for r in ref]
        assert list(res.switches.to_interval) == [r[2] for r in ref]


@settings(max_examples=2000)
@given(sc=scenarios())
def _property(engine, sc):
    ref = well_posed(sc)
    assume(ref is not None)
    sysm, sup, x0 = build(sc)
    res = sv.simulate(sysm, sup, x0, (0.0, T_END), engine=engine, n_samples=21, max_switches=MAX_SW + 5, **TOL)
    check_invariants(res, sup, sc)
    compare_reference(res, ref)


def test_supervisor_properties_against_the_closed_form(engine):
    _property(engine)


@settings(max_examples=300)
@given(sc=scenarios())
def test_engines_agree(sc):
    assume(well_posed(sc) is not None)
    sysm, sup, x0 = build(sc)
    kw = dict(n_samples=21, max_switches=MAX_SW + 5, **TOL)
    a = sv.simulate(sysm, sup, x0, (0.0, T_END), engine="scipy", **kw)
    b = sv.simulate(sysm, sup, x0, (0.0, T_END), engine="numba", **kw)
    assert a.status is b.status
    assert len(a.switches) == len(b.switches)
    np.testing.assert_allclose(a.switches.t, b.switches.t, rtol=0, atol=1e-7)
    np.testing.assert_array_equal(a.switches.to_interval, b.switches.to_interval)
    np.testing.assert_allclose(a.s, b.s, rtol=1e-6, atol=1e-9)
    for key in ("J_e", "J_a", "peak_y"):
        assert math.isclose(a.metrics[key], b.metrics[key], rel_tol=1e-6, abs_tol=1e-9), key


def test_reference_itself_on_a_hand_case():
    # the reference must match a hand computation: relay x' = ±x between χ0 = 0.5 and Δ1 = 1 from 0.25
    sc = dict(levels=[1.0], entry=[0.5], rate_idx=[RATES.index(1.0), RATES.index(-1.0)], kind="hysteresis",
              dwell=[0.1, 0.1], s0=0.25, planar=False, angle=0.0)
    ref, _, _ = reference(sc, t_end=3.0)
    ln2 = math.log(2.0)
    np.testing.assert_allclose([r[0] for r in ref], [2 * ln2, 3 * ln2, 4 * ln2])
    sc["kind"] = "dwell"
    sc["dwell"] = [1.0, 1.0]  # first dwell ends at 1 (s = 0.25e < 1): up at 2 ln 2, into the band [1, ∞)
    ref, _, _ = reference(sc, t_end=5.0)
    # then the dwell in 1 ends at 2 ln 2 + 1 with s = 1/e in the band [0, 0.5): down at the end of the dwell
    np.testing.assert_allclose([r[0] for r in ref[:2]], [2 * ln2, 2 * ln2 + 1.0])
