"""Property tests: random partitions, entry levels, dwell times and linear modes against closed forms.

Three families of modes, all with closed-form flows, so the whole switching signal has a closed
form, computed here by :func:`reference` straight from the rules of eq. (7) and eq. (3) as
docs/numerics.md states them (independent of ``supervisory.engine.logic``):

* ``scalar``: ``x' = a x``, ``y = x``: ``s = s_j e^{a τ}``, monotone;
* ``planar``: ``x' = (a I + ω J) x``, ``y = x``: ``s = |x_j| e^{a τ}``, monotone;
* ``elliptic`` (non-monotone ``s``): the same planar flow with ``y = (x_1, κ x_2)``, ``κ = 0.35``, so
  ``s = |x_j| e^{a τ} g(ω τ + φ_j)``, ``g(θ) = (cos²θ + κ² sin²θ)^{1/2}``, rises and falls within a
  mode when ``ω (1 - κ²) > 2 |a| κ`` (the rates -2, -1, 1 of the pool; the rate 3 stays monotone).
  Its turning points have closed forms (``a κ² u² + ω (κ² - 1) u + a = 0``, ``u = tan θ``), so the
  crossings are found by ``brentq`` on monotone pieces, without any search that could miss one.
  (``y = x_1`` alone would make ``s = |x_1|`` dip to 0 in a V; such a dip inside the first or last
  sub-interval of a step that is not the first after a switch is the engines' documented blind
  spot, docs/numerics.md, "Limits", so the family keeps ``|y|`` away from 0.)

Partitions have 1 to 3 levels; each entry band may be **empty** (``χ_q = Δ_q``, drawn with
probability 1/5 per band), in which case eq. (7) never enters it and eq. (3) passes over it.
Supervisors: hysteresis, dwell time with ``T_q > 0``, dwell time with ``T_0 = 0``.

**Switching share.**  A drawn example whose closed form has no switch is *repaired* by trying the
other rates for the initial interval's mode, in order, and keeping the first that switches.  On
the 1,000 well-posed draws of ``test_strategy_mix`` (``ci`` profile): 95 % switch (asserted
>= 70 %), 72 % are elliptic (non-monotone ``s``; asserted >= 20 %), 27 % have an empty band
(asserted >= 10 %), and 99.5 % of their 2,645 switches are transversal.

Properties, on every engine:

* ``check_switch_log`` never fails;
* only adjacent switches under the hysteresis supervisor;
* every dwell time is respected;
* the switch count, intervals and times equal the closed form's; the times to **1e-9** where the
  crossing is transversal (``|ds/dt| >= 0.05 max(1, level)``, 99.5 % of the switches)
  and to 1e-7 otherwise; a direct scipy-vs-numba comparison runs on top.

The deterministic profile ``ci`` (tests/conftest.py, ``derandomize=True``) runs 2,000 examples of
the main property per engine.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

import supervisory as sv

# a small pool: the compiled engine compiles once per set of modes a partition uses
RATES = (-2.0, -1.0, 1.0, 3.0)
OMEGA = 2.0
T_END = 2.0
MAX_SW = 60
TOL = dict(rtol=1e-12, atol=1e-14)
FAMILIES = ("scalar", "planar", "elliptic")
KAPPA = 0.35
#: time tolerance of a transversal switch, and of one whose slope is below SLOPE_MIN
T_TOL, T_TOL_SLOW, SLOPE_MIN = 1e-9, 1e-7, 0.05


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


def _out_first(x):
    return x[:1].copy()


def _out_elliptic(x):
    return np.array([x[0], KAPPA * x[1]])


# Module-level pools: the same function objects in every example (the compiled engine caches them).
SCALAR = sv.SwitchedSystem({f"r{i}": sv.Mode(_scalar(a)) for i, a in enumerate(RATES)}, output=_out, n_state=1)
PLANAR = sv.SwitchedSystem({f"r{i}": sv.Mode(_planar(a)) for i, a in enumerate(RATES)}, output=_out, n_state=2)
ELLIPTIC = sv.SwitchedSystem({f"r{i}": sv.Mode(_planar(a)) for i, a in enumerate(RATES)}, output=_out_elliptic,
                             n_state=2)
# y = x_1 alone: s = |x_1| dips to 0 in a V (not drawn: only the regression case below uses it)
PARTIAL = sv.SwitchedSystem({f"r{i}": sv.Mode(_planar(a)) for i, a in enumerate(RATES)}, output=_out_first,
                            n_state=2)
SYSTEMS = {"scalar": SCALAR, "planar": PLANAR, "elliptic": ELLIPTIC, "partial": PARTIAL}


# --- the closed forms ---------------------------------------------------------------------------------------


class Flow:
    """The closed-form flow of one mode from ``(t_j, x_j)``: ``s(t)``, its monotone pieces, the state."""

    def __init__(self, family, a, tj, xj):
        self.family, self.a, self.tj = family, a, tj
        self.xj = np.asarray(xj, float)

    def x(self, t):
        tau = t - self.tj
        if self.family == "scalar":
            return self.xj * math.exp(self.a * tau)
        c, s = math.cos(OMEGA * tau), math.sin(OMEGA * tau)
        x0, x1 = self.xj
        return math.exp(self.a * tau) * np.array([c * x0 - s * x1, s * x0 + c * x1])

    def s(self, t):
        x = self.x(t)
        if self.family == "elliptic":
            return float(np.hypot(x[0], KAPPA * x[1]))
        if self.family == "partial":
            return abs(x[0])
        return float(np.hypot(*x)) if x.size == 2 else abs(x[0])

    def ds(self, t):
        """``ds/dt`` (for ``partial``, one-sided at the kink ``x_1 = 0``)."""
        x = self.x(t)
        if self.family == "partial":
            return math.copysign(1.0, x[0]) * (self.a * x[0] - OMEGA * x[1])
        if self.family != "elliptic":
            return self.a * self.s(t)
        dx = np.array([self.a * x[0] - OMEGA * x[1], OMEGA * x[0] + self.a * x[1]])
        return float((x[0] * dx[0] + KAPPA**2 * x[1] * dx[1]) / self.s(t))

    def turning_points(self, t0, t1):
        """Times in ``(t0, t1)`` where ``s`` may change direction (sorted); ``s`` is monotone between them."""
        if self.family not in ("elliptic", "partial"):
            return []
        phi = math.atan2(self.xj[1], self.xj[0])
        if self.family == "partial":  # zeros of cos θ and the extrema of e^{aτ} cos θ: tan θ = a / ω
            return self._at_angles([math.pi / 2, math.atan(self.a / OMEGA)], phi, t0, t1)
        # d/dτ [e^{aτ} g(θ)] = 0  ⇔  a κ² u² + ω (κ² - 1) u + a = 0 with u = tan θ, θ = ωτ + φ
        A, B, C = self.a * KAPPA**2, OMEGA * (KAPPA**2 - 1.0), self.a
        disc = B * B - 4 * A * C
        if disc < 0:
            return []
        bases = [math.atan((-B + sg * math.sqrt(disc)) / (2 * A)) for sg in (1.0, -1.0)]
        return self._at_angles(bases, phi, t0, t1)

    def _at_angles(self, bases, phi, t0, t1):
        """The times in ``(t0, t1)`` with ``ω τ + φ = base + k π`` for some base and integer ``k``."""
        out = []
        for base in bases:
            # ωτ + φ = base + kπ
            k0 = math.floor((OMEGA * (t0 - self.tj) + phi - base) / math.pi)
            for k in range(k0, k0 + int(OMEGA * (t1 - t0) / math.pi) + 3):
                t = self.tj + (base + k * math.pi - phi) / OMEGA
                if t0 < t < t1:
                    out.append(t)
        return sorted(out)

    def first_crossing(self, t0, t1, level, up):
        """First ``t`` in ``(t0, t1)`` where ``s`` crosses ``level`` upwards (``up``) or downwards, or None."""
        knots = [t0, *self.turning_points(t0, t1), t1]
        for u, v in zip(knots[:-1], knots[1:]):
            fu, fv = self.s(u) - level, self.s(v) - level
            if (up and fu <= 0.0 < fv) or (not up and fu >= 0.0 > fv):
                if fu == 0.0:
                    return u
                return brentq(lambda tt: self.s(tt) - level, u, v, xtol=1e-15, rtol=8.9e-16, maxiter=200)
        return None

    def extrema(self, t0, t1):
        """Values of ``s`` at its interior local extrema in ``(t0, t1)`` (for the well-posedness screen)."""
        return [self.s(t) for t in self.turning_points(t0, t1)]


def _interval(full, s):
    return max(k for k in range(len(full)) if s >= full[k])


def _band(full, entry, s):
    q = _interval(full, s)
    M = len(full) - 1
    return q if (q == M or s < entry[q]) else -1


def _nonempty(full, entry, b):
    return b == len(full) - 1 or entry[b] > full[b]


def x0_of(sc):
    if sc["family"] == "scalar":
        return [sc["s0"]]
    ang = sc["angle"]
    if sc["family"] in ("elliptic", "partial"):
        # s0 = |(x_1, κ x_2)| or |x_1|: the radius follows from the angle
        k = KAPPA if sc["family"] == "elliptic" else 0.0
        r = sc["s0"] / math.hypot(math.cos(ang), k * math.sin(ang))
        return [r * math.cos(ang), r * math.sin(ang)]
    return [sc["s0"] * math.cos(ang), sc["s0"] * math.sin(ang)]


def reference(sc, t_end=T_END, max_sw=MAX_SW):
    """The closed-form run: switches ``(t, from, to, s, slope)``, critical times, near-degenerate events.

    ``critical`` holds every time at which the discrete outcome is decided (crossings, dwell ends);
    ``degenerate`` collects what makes an example ill-posed: a dwell ending with ``s`` on a band
    edge, or a turning point of ``s`` within a tolerance of a level it is watched against.
    """
    full = [0.0, *sc["levels"]]
    entry = sc["entry"]
    M = len(full) - 1
    rates = [RATES[i] for i in sc["rate_idx"]]
    dwell = sc["dwell"] if sc["kind"] != "hysteresis" else None
    fam = sc["family"]
    t = 0.0
    x = np.array(x0_of(sc), float)
    q = _interval(full, Flow(fam, 0.0, 0.0, x).s(0.0))
    out, critical, degenerate = [], [], []

    def watch(flow, ta, levels):
        # turning points of s near a watched level: a tolerance-sized error could change the outcome
        for v in flow.extrema(ta, t_end):
            if any(abs(v - lev) <= 1e-6 * max(1.0, lev) for lev in levels):
                degenerate.append(v)

    while len(out) < max_sw:
        flow = Flow(fam, rates[q], t, x)
        if dwell is None:
            cands = []
            if q < M and _nonempty(full, entry, q + 1):
                cands.append((full[q + 1], True, q + 1))
            if q > 0 and _nonempty(full, entry, q - 1):
                cands.append((entry[q - 1], False, q - 1))
            watch(flow, t, [c[0] for c in cands])
            hits = [(flow.first_crossing(t, t_end, lev, up), lev, k) for lev, up, k in cands]
            hits = [h for h in hits if h[0] is not None]
            if not hits:
                return out, critical, degenerate
            tn, lev, k = min(hits)
            critical.append(tn)
            out.append((tn, q, k, lev, flow.ds(tn)))
            t, x, q = tn, flow.x(tn), k
            continue
        td = t + dwell[q]
        critical.append(td)
        if td >= t_end:
            return out, critical, degenerate
        sd = flow.s(td)
        if any(abs(sd - v) <= 1e-8 * max(1.0, v) for v in full[1:] + list(entry)):
            degenerate.append(sd)  # the dwell ends with s on a band edge: either side is correct
        k = _band(full, entry, sd)
        if k != -1 and k != q:
            out.append((td, q, k, sd, math.inf))
            t, x, q = td, flow.x(td), k
            continue
        # entries into the band of another (non-empty) interval: up through Δ_b, down through χ_b
        cands = [(full[b], True, b) for b in range(1, M + 1) if b != q and _nonempty(full, entry, b)]
        cands += [(entry[b], False, b) for b in range(M) if b != q and _nonempty(full, entry, b)]
        watch(flow, td, [c[0] for c in cands])
        hits = [(flow.first_crossing(td, t_end, lev, up), lev, b) for lev, up, b in cands]
        hits = [h for h in hits if h[0] is not None]
        if not hits:
            return out, critical, degenerate
        tn, lev, b = min(hits)
        critical.append(tn)
        out.append((tn, q, b, lev, flow.ds(tn)))
        t, x, q = tn, flow.x(tn), b
    return out, critical, degenerate


# --- the strategy --------------------------------------------------------------------------------------


@st.composite
def scenarios(draw):
    M = draw(st.integers(1, 3))
    inc = draw(st.lists(st.floats(0.2, 2.0), min_size=M, max_size=M))
    levels = list(np.cumsum(inc))
    full = [0.0, *levels]
    frac = draw(st.lists(st.floats(0.05, 0.95), min_size=M, max_size=M))
    empty = draw(st.lists(st.integers(0, 4), min_size=M, max_size=M))  # 3: an empty band (χ_q = Δ_q)
    entry = [full[q] if e == 3 else full[q] + f * (full[q + 1] - full[q]) for q, (f, e) in enumerate(zip(frac, empty))]
    rate_idx = draw(st.lists(st.integers(0, len(RATES) - 1), min_size=M + 1, max_size=M + 1))
    kind = draw(st.sampled_from(["hysteresis", "dwell", "dwell-T0=0"]))
    dwell = draw(st.lists(st.floats(0.05, 0.5), min_size=M + 1, max_size=M + 1))
    if kind == "dwell-T0=0":
        dwell[0] = 0.0
    s0 = draw(st.floats(0.05, 1.3 * levels[-1]))
    family = draw(st.sampled_from(("elliptic", *FAMILIES)))  # the non-monotone family drawn more often
    angle = draw(st.floats(0.0, 2 * math.pi))
    sc = dict(levels=levels, entry=entry, rate_idx=rate_idx, kind=kind, dwell=dwell, s0=s0, family=family,
              angle=angle)
    return repair(sc)


def repair(sc):
    """Make an example switch if one rate of the pool for the initial interval's mode does."""
    if reference(sc)[0]:
        return sc
    full = [0.0, *sc["levels"]]
    q0 = _interval(full, sc["s0"])
    for i in range(len(RATES)):
        if i == sc["rate_idx"][q0]:
            continue
        trial = dict(sc, rate_idx=[*sc["rate_idx"][:q0], i, *sc["rate_idx"][q0 + 1:]])
        if reference(trial)[0]:
            return trial
    return sc


def build(sc):
    part = sv.Partition(sc["levels"], [f"r{i}" for i in sc["rate_idx"]], entry=sc["entry"])
    if sc["kind"] == "hysteresis":
        sup = sv.HysteresisSupervisor(part)
    else:
        sup = sv.DwellTimeSupervisor(part, dwell=sc["dwell"])
    return SYSTEMS[sc["family"]], sup, x0_of(sc)


def well_posed(sc):
    """Reject the measure-zero cases where a tolerance-sized error may change the discrete outcome."""
    full = [0.0, *sc["levels"]]
    ref, critical, degenerate = reference(sc)
    if len(ref) >= MAX_SW or degenerate:
        return None
    if any(abs(c - T_END) < 1e-6 for c in critical):
        return None
    # two decisions closer than the engines' time resolution
    cs = sorted(critical)
    if any(b - a < 1e-6 for a, b in zip(cs[:-1], cs[1:])):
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
        assert list(res.switches.from_interval) == [r[1] for r in ref]
        assert list(res.switches.to_interval) == [r[2] for r in ref]
        for tj, r in zip(res.switches.t, ref):
            transversal = abs(r[4]) >= SLOPE_MIN * max(1.0, r[3])
            tol = T_TOL if transversal else T_TOL_SLOW
            assert abs(tj - r[0]) <= tol, (tj, r, res.switches.records())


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


def test_strategy_mix():
    """The strategy's share of switching examples and of its new families (reported in the module docstring)."""
    seen = []

    @settings(max_examples=1000)
    @given(sc=scenarios())
    def collect(sc):
        ref = well_posed(sc)
        assume(ref is not None)
        seen.append((len(ref) > 0, sc["family"] == "elliptic",
                     any(e == l for e, l in zip(sc["entry"], [0.0, *sc["levels"]])), sc["kind"]))

    collect()
    n = len(seen)
    switching = sum(s[0] for s in seen) / n
    non_monotone = sum(s[1] for s in seen) / n
    empty = sum(s[2] for s in seen) / n
    assert n >= 800, n
    assert switching >= 0.70, switching
    assert non_monotone >= 0.20, non_monotone
    assert empty >= 0.10, empty
    assert {s[3] for s in seen} == {"hysteresis", "dwell", "dwell-T0=0"}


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
              dwell=[0.1, 0.1], s0=0.25, family="scalar", angle=0.0)
    ref, _, _ = reference(sc, t_end=3.0)
    ln2 = math.log(2.0)
    np.testing.assert_allclose([r[0] for r in ref], [2 * ln2, 3 * ln2, 4 * ln2])
    sc["kind"] = "dwell"
    sc["dwell"] = [1.0, 1.0]  # first dwell ends at 1 (s = 0.25e < 1): up at 2 ln 2, into the band [1, ∞)
    ref, _, _ = reference(sc, t_end=5.0)
    # then the dwell in 1 ends at 2 ln 2 + 1 with s = 1/e in the band [0, 0.5): down at the end of the dwell
    np.testing.assert_allclose([r[0] for r in ref[:2]], [2 * ln2, 2 * ln2 + 1.0])


def test_reference_non_monotone_hand_case():
    # the elliptic family with a = -1 from x = (1, 0): s = e^{-t} (cos² 2t + κ² sin² 2t)^{1/2} falls from 1
    # through χ_0 = 0.5 (hysteresis, Δ_1 = 0.8): the first root, found here on a fine grid of the closed form
    sc = dict(levels=[0.8], entry=[0.5], rate_idx=[RATES.index(-1.0), RATES.index(-1.0)], kind="hysteresis",
              dwell=[0.1, 0.1], s0=1.0, family="elliptic", angle=0.0)
    ref, _, _ = reference(sc, t_end=2.0)
    tt = np.linspace(0.0, 2.0, 2_000_001)
    sg = np.exp(-tt) * np.sqrt(np.cos(2 * tt) ** 2 + KAPPA**2 * np.sin(2 * tt) ** 2)
    k = int(np.flatnonzero(sg < 0.5)[0])
    assert ref[0][1:3] == (1, 0)
    assert abs(ref[0][0] - tt[k]) < 2e-6
    # the turning points are the grid's local extrema of s (here with a = +1: s rises and falls)
    flow = Flow("elliptic", 1.0, 0.0, [1.0, 0.0])
    sp = np.exp(tt) * np.sqrt(np.cos(2 * tt) ** 2 + KAPPA**2 * np.sin(2 * tt) ** 2)
    ext = tt[1:-1][(np.diff(np.sign(np.diff(sp))) != 0)]
    np.testing.assert_allclose(flow.turning_points(0.0, 2.0), ext, atol=2e-6)
    assert len(ext) >= 2
    # the empty band: with χ_0 = Δ_0 = 0 interval 0 is never entered, so no switch at all
    sc["entry"] = [0.0]
    ref, _, _ = reference(sc, t_end=2.0)
    assert ref == []


def test_v_dip_right_after_a_switch(engine):
    """Regression (found by the property run with ``y = x_1``): a V-shaped dip of ``|y|`` to 0 inside the
    first sub-interval after a switch.

    ``x' = -2x`` rotated (interval 1), ``|y| = |x_1|`` leaves the switch ``2 → 1`` at ``χ_1 = 1.5``
    falling at slope -553, dips through ``χ_0 = 0.625`` to 0 and back through ``Δ_1 = 1.25`` and
    ``Δ_2 = 1.75`` within 0.006, all between two evaluated points.  Before the fix the engines
    logged ``2 → 1 → 2`` only; the closed form has the four switches ``2 → 1 → 0 → 1 → 2``.
    """
    sc = {"levels": [1.25, 1.75], "entry": [0.625, 1.5], "rate_idx": [0, 0, 3], "kind": "hysteresis",
          "dwell": [0.5, 0.5, 0.5], "s0": 2.0, "family": "partial", "angle": 2.0}
    ref = well_posed(sc)
    assert ref is not None and [r[2] for r in ref] == [1, 0, 1, 2]
    sysm, sup, x0 = build(sc)
    res = sv.simulate(sysm, sup, x0, (0.0, T_END), engine=engine, n_samples=21, max_switches=MAX_SW + 5, **TOL)
    check_invariants(res, sup, sc)
    compare_reference(res, ref)
