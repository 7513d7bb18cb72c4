"""Sampled supervisors (docs/sampled.md): closed forms and an exact rational oracle, never the engine itself."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

import supervisory as sv
from supervisory import ConfigError, SampledSupervisor

TOL = dict(rtol=1e-11, atol=1e-13)


@pytest.fixture(params=["scipy", "numba"])
def engine(request):
    return request.param


def _decay(a_hi=-1.0, a_lo=-1.0):
    """x' = a x with a = a_hi in interval 1 and a_lo in interval 0; y = x."""
    modes = {"lo": sv.Mode(lambda t, x, d: (a_lo * x[0],)), "hi": sv.Mode(lambda t, x, d: (a_hi * x[0],))}
    return sv.SwitchedSystem(modes=modes, output=lambda x: (x[0],), n_state=1)


def _hyst(delta1=0.5, chi0=0.45):
    return sv.HysteresisSupervisor(sv.Partition(levels=[0.0, delta1], modes=["lo", "hi"], entry=[chi0]))


@pytest.mark.parametrize("period,offset", [(0.1, 0.0), (0.07, 0.0), (0.1, 0.03), (0.013, 0.005)])
def test_switch_at_the_first_sample_below_the_entry_level(period, offset, engine):
    # s(t) = e^{-t}: the switch down happens at the first sample t_k with e^{-t_k} < chi_0
    r = sv.simulate(_decay(), SampledSupervisor(_hyst(), period, offset=offset), [1.0], (0.0, 2.0), engine=engine, **TOL)
    k = 0
    while math.exp(-(offset + k * period)) >= 0.45:
        k += 1
    t_k = offset + k * period
    assert r.status == sv.Status.COMPLETED
    assert r.n_switches == 1
    assert r.switches.t[0] == pytest.approx(t_k, abs=1e-15)
    assert r.switches.t_sample[0] == r.switches.t[0]
    assert r.switches.s_true[0] == pytest.approx(math.exp(-t_k), rel=1e-9)
    assert r.switches.s_measured[0] == r.switches.s_true[0]  # no noise, no quantization
    n_expected = math.floor((2.0 - offset) / period + 1e-12) + 1
    assert r.metrics["n_samples"] == n_expected
    assert r.metrics["noise_flips"] == 0


def test_dynamics_after_the_switch_follow_the_new_mode(engine):
    r = sv.simulate(_decay(a_hi=-1.0, a_lo=-3.0), SampledSupervisor(_hyst(), 0.1), [1.0], (0.0, 2.0),
                    t_eval=[1.5], engine=engine, **TOL)
    ts = 0.8  # first k/10 with e^{-t} < 0.45 (ln(1/0.45) = 0.7985)
    assert r.switches.t[0] == pytest.approx(ts, abs=1e-15)
    assert r.x[0, 0] == pytest.approx(math.exp(-ts) * math.exp(-3.0 * (1.5 - ts)), rel=1e-9)


def _relay():
    # s = |x|, x > 0: interval 1 drives x down at rate 1, interval 0 drives it up at rate 1
    modes = {"lo": sv.Mode(lambda t, x, d: (1.0,)), "hi": sv.Mode(lambda t, x, d: (-1.0,))}
    return sv.SwitchedSystem(modes=modes, output=lambda x: (x[0],), n_state=1)


def _relay_oracle(h: Fraction, T: Fraction, delta1: Fraction, chi0: Fraction, delay: Fraction, x0: Fraction):
    """Exact rational simulation of the sampled relay: the switch times and the number of samples."""
    q_eff = 1 if x0 >= delta1 else 0  # the power-up interval (continuous rule at t0)
    q_dec = None
    x, t = x0, Fraction(0)
    pend = None
    switches = []
    k = 0
    while True:
        tk = k * h
        if tk > T:
            break
        # advance to tk, applying a pending effect on the way
        for te, qn in ([pend] if pend else []):
            if te <= tk:
                x += (te - t) * (1 if q_eff == 0 else -1)
                t = te
                if qn != q_eff:
                    switches.append(te)
                q_eff = qn
                pend = None
        x += (tk - t) * (1 if q_eff == 0 else -1)
        t = tk
        s = abs(x)
        assert min(abs(s - delta1), abs(s - chi0)) > Fraction(1, 1000)  # no sample on a level (no rounding doubt)
        if q_dec is None:
            q_dec = 1 if s >= delta1 else 0
        elif q_dec == 1 and s < chi0:
            q_dec = 0
        elif q_dec == 0 and s >= delta1:
            q_dec = 1
        if delay == 0:
            if q_dec != q_eff and k > 0:
                switches.append(tk)
            q_eff = q_dec
        else:
            pend = (tk + delay, q_dec)
        k += 1
    if pend and pend[0] <= T and pend[1] != q_eff:
        switches.append(pend[0])
    return switches, k


@pytest.mark.parametrize("h,delay", [(Fraction(3, 10), Fraction(0)), (Fraction(1, 8), Fraction(0)),
                                     (Fraction(3, 10), Fraction(3, 10)), (Fraction(1, 8), Fraction(1, 16))])
def test_relay_switch_sequence_is_the_exact_one(h, delay, engine):
    T, d1, c0, x0 = Fraction(6), Fraction(21, 20), Fraction(51, 100), Fraction(1)
    sup = SampledSupervisor(sv.HysteresisSupervisor(sv.Partition(levels=[0.0, float(d1)], modes=["lo", "hi"],
                                                                 entry=[float(c0)])), float(h), delay=float(delay))
    r = sv.simulate(_relay(), sup, [float(x0)], (0.0, float(T)), engine=engine, **TOL)
    expected, n = _relay_oracle(h, T, d1, c0, delay, x0)
    assert r.metrics["n_samples"] == n
    assert r.n_switches == len(expected) > 3
    np.testing.assert_allclose(r.switches.t, [float(v) for v in expected], atol=1e-12)
    if delay:
        np.testing.assert_allclose(r.switches.t - r.switches.t_sample, float(delay), atol=1e-12)


def test_noise_array_forces_the_chosen_flips(engine):
    # no noise: the switch is at 0.8; a noise of -0.2 at sample 3 (s = e^{-0.3} = 0.741) pushes it below 0.45
    period, T = 0.1, 2.0
    n = 21
    noise = np.zeros((n, 1))
    noise[3, 0] = -0.35
    r = sv.simulate(_decay(), SampledSupervisor(_hyst(), period, noise=noise), [1.0], (0.0, T), engine=engine, **TOL)
    assert r.switches.t[0] == pytest.approx(0.3, abs=1e-15)
    assert r.switches.s_measured[0] == pytest.approx(math.exp(-0.3) - 0.35, rel=1e-12)
    assert r.switches.s_true[0] == pytest.approx(math.exp(-0.3), rel=1e-12)
    # that decision, and each later one (from interval 0 the true s would not bring it back up), is one flip:
    # only sample 3 differs from what the exact measurement would have given
    assert r.metrics["noise_flips"] == 1
    assert r.sampled.decided[2] == 1 and r.sampled.decided[3] == 0


def test_gaussian_noise_is_seeded_and_the_same_for_every_run(engine):
    sup = SampledSupervisor(_hyst(), 0.01, noise=0.05, seed=7)
    r1 = sv.simulate(_decay(), sup, [1.0], (0.0, 2.0), engine=engine, **TOL)
    r2 = sv.simulate(_decay(), SampledSupervisor(_hyst(), 0.01, noise=0.05, seed=7), [1.0], (0.0, 2.0), engine=engine, **TOL)
    rng = np.random.default_rng(7)
    n_k = rng.standard_normal((201, 1)) * 0.05
    np.testing.assert_array_equal(r1.sampled.s_measured, r2.sampled.s_measured)
    np.testing.assert_allclose(r1.sampled.s_measured, np.abs(r1.sampled.s_true + n_k[:, 0]), rtol=0, atol=1e-15)


def test_quantization_onto_a_level_counts_as_on_it(engine):
    # from below: s = 0.1 e^{t} reaches 0.5 at t = ln 5 = 1.609; quantized to steps of 0.25, the measured
    # value is 0.5 (on Delta_1: above it, closed on the left) from s >= 0.375, i.e. t >= ln 3.75 = 1.3218
    modes = {"lo": sv.Mode(lambda t, x, d: (x[0],)), "hi": sv.Mode(lambda t, x, d: (x[0],))}
    system = sv.SwitchedSystem(modes=modes, output=lambda x: (x[0],), n_state=1)
    sup = SampledSupervisor(_hyst(0.5, 0.45), 0.01, quantization=0.25)
    r = sv.simulate(system, sup, [0.1], (0.0, 1.5), engine=engine, **TOL)
    k = math.ceil(math.log(3.75) / 0.01)
    assert r.switches.t[0] == pytest.approx(k * 0.01, abs=1e-14)
    assert r.switches.s_measured[0] == 0.5
    assert r.switches.to_interval[0] == 1


def test_delay_equal_to_the_period_acts_at_the_next_sample(engine):
    r = sv.simulate(_decay(), SampledSupervisor(_hyst(), 0.1, delay=0.1), [1.0], (0.0, 2.0), engine=engine, **TOL)
    assert r.switches.t_sample[0] == pytest.approx(0.8, abs=1e-15)
    assert r.switches.t[0] == pytest.approx(0.9, abs=1e-15)
    assert r.switches.t[0] == r.sampled.t[9]  # the same double as the sample instant


def test_dwell_ending_between_samples_is_served_at_the_next_sample(engine):
    # dwell T = 0.25 after t0 = 0; s = e^{-t} is in band [0, 0.45) of interval 0 from t = 0.7985; the first
    # decision after the dwell is at a sample; with s already in the band at the dwell end, the switch is the
    # first sample t_k >= max(0.25, first sample in the band)
    sup = sv.DwellTimeSupervisor(sv.Partition(levels=[0.0, 0.5], modes=["lo", "hi"], entry=[0.45]), dwell=0.25)
    r = sv.simulate(_decay(), SampledSupervisor(sup, 0.1), [1.0], (0.0, 2.0), engine=engine, **TOL)
    assert r.switches.t[0] == pytest.approx(0.8, abs=1e-15)
    # a dwell of 0.85 from a switch... : from t0 with dwell 0.85 the switch waits for the sample at 0.9
    sup2 = sv.DwellTimeSupervisor(sv.Partition(levels=[0.0, 0.5], modes=["lo", "hi"], entry=[0.45]), dwell=0.85)
    r2 = sv.simulate(_decay(), SampledSupervisor(sup2, 0.1), [1.0], (0.0, 2.0), engine=engine, **TOL)
    assert r2.switches.t[0] == pytest.approx(0.9, abs=1e-15)


def test_sample_at_the_horizon_end_and_the_window_start(engine):
    r = sv.simulate(_decay(), SampledSupervisor(_hyst(), 0.25), [1.0], (0.0, 1.0), tail_fraction=0.5, engine=engine, **TOL)
    np.testing.assert_allclose(r.sampled.t, [0.0, 0.25, 0.5, 0.75, 1.0], atol=0)
    assert r.metrics["n_samples"] == 5
    # J_a over the window [0.5, 1]: closed form of s^2 = e^{-2t} regardless of the (identical) modes
    assert r.metrics["J_a"] == pytest.approx((math.exp(-1.0) - math.exp(-2.0)) / 2.0 / 0.5, rel=1e-9)


def test_held_control_is_a_zero_order_hold(engine):
    # x' = u, u = -k x sampled and held: x_{j+1} = (1 - k h) x_j exactly; J_u = sum u_j^2 h / T
    k, h, T = 2.0, 0.1, 1.0
    mode = sv.closed_loop(lambda t, x, u, d: (u[0],), lambda t, x: (-k * x[0],))
    system = sv.SwitchedSystem(modes={"only": mode}, output=lambda x: (x[0],), n_state=1)
    sup = SampledSupervisor(sv.FixedMode("only"), h, hold_control=True)
    r = sv.simulate(system, sup, [1.0], (0.0, T), t_eval=np.arange(11) * h, engine=engine, **TOL)
    xs = (1.0 - k * h) ** np.arange(11)
    np.testing.assert_allclose(r.x[:, 0], xs, rtol=1e-12)
    u = -k * xs[:10]
    assert r.metrics["J_u"] == pytest.approx(float(np.sum(u ** 2) * h / T), rel=1e-10)
    assert r.metrics["peak_u"] == pytest.approx(k, rel=1e-15)


def test_period_to_zero_converges_to_the_continuous_switch_time_at_rate_one(engine):
    t_cont = math.log(1 / 0.45)
    cont = sv.simulate(_decay(), _hyst(), [1.0], (0.0, 2.0), engine=engine, **TOL)
    assert cont.switches.t[0] == pytest.approx(t_cont, abs=1e-10)
    errs = []
    for h in (1e-1, 1e-2, 1e-3, 1e-4):
        r = sv.simulate(_decay(), SampledSupervisor(_hyst(), h, offset=0.37 * h), [1.0], (0.0, 2.0), engine=engine, **TOL)
        e = r.switches.t[0] - t_cont
        assert 0.0 <= e < h
        errs.append(e)
        assert r.metrics["J_e"] == pytest.approx(cont.metrics["J_e"], rel=5 * h)
    assert errs[-1] < 1e-4


@pytest.mark.parametrize("kw,field", [
    (dict(period=0.0), "supervisor.period"), (dict(period=-1.0), "supervisor.period"),
    (dict(period=math.inf), "supervisor.period"), (dict(period="x"), "supervisor.period"),
    (dict(period=0.1, offset=0.1), "supervisor.offset"), (dict(period=0.1, offset=-0.01), "supervisor.offset"),
    (dict(period=0.1, delay=0.11), "supervisor.delay"), (dict(period=0.1, delay=-1e-9), "supervisor.delay"),
    (dict(period=0.1, noise=-0.1), "supervisor.noise"), (dict(period=0.1, noise=[0.1, math.nan]), "supervisor.noise[1]"),
    (dict(period=0.1, noise=np.full((3, 1), math.inf)), "supervisor.noise"),
    (dict(period=0.1, quantization=0.0), "supervisor.quantization"),
    (dict(period=0.1, quantization=-1), "supervisor.quantization"),
    (dict(period=0.1, quantization=5e-324), "supervisor.quantization"),  # (v / step would overflow to inf)
    (dict(period="0.01"), "supervisor.period"),  # (a string is no number, even one float() would parse)
    (dict(period=0.1, seed=-1), "supervisor.seed"), (dict(period=0.1, seed=1.5), "supervisor.seed"),
    (dict(period=0.1, hold_control="yes"), "supervisor.hold_control"),
])
def test_bad_arguments_name_the_argument(kw, field):
    with pytest.raises(ConfigError) as e:
        SampledSupervisor(_hyst(), **kw)
    assert e.value.field == field


def test_bad_inner_and_shapes_known_only_at_the_run():
    with pytest.raises(ConfigError) as e:
        SampledSupervisor(SampledSupervisor(_hyst(), 0.1), 0.1)
    assert e.value.field == "supervisor.inner"
    with pytest.raises(ConfigError) as e:
        sv.simulate(_decay(), SampledSupervisor(_hyst(), 0.1, noise=np.zeros((5, 1))), [1.0], (0.0, 2.0))
    assert e.value.field == "supervisor.noise" and "(21, 1)" in str(e.value)
    with pytest.raises(ConfigError) as e:
        sv.simulate(_decay(), SampledSupervisor(_hyst(), 0.1, noise=[0.1, 0.2]), [1.0], (0.0, 2.0))
    assert e.value.field == "supervisor.noise"
    with pytest.raises(ConfigError) as e:
        sv.simulate(_decay(), SampledSupervisor(_hyst(), 0.1, quantization=[0.1, 0.2]), [1.0], (0.0, 2.0))
    assert e.value.field == "supervisor.quantization"
    # a mode with a control but no plant: its control cannot drive anything (a mode without a control holds
    # nothing and runs its own rhs: tests/test_sampled_hold.py)
    no_plant = sv.SwitchedSystem(modes={"lo": sv.Mode(lambda t, x, d: (-x[0],), lambda t, x: (-x[0],)),
                                        "hi": sv.Mode(lambda t, x, d: (-x[0],))}, output=lambda x: (x[0],), n_state=1)
    for eng in ("scipy", "numba"):
        with pytest.raises(ConfigError) as e:
            sv.simulate(no_plant, SampledSupervisor(_hyst(), 0.1, hold_control=True), [1.0], (0.0, 2.0), engine=eng)
        assert e.value.field == "supervisor.hold_control" and "'lo'" in str(e.value)
    for tiny in (1e-9, 5e-324):  # too many samples; a subnormal period (the count overflows to inf)
        with pytest.raises(ConfigError) as e:
            sv.simulate(_decay(), SampledSupervisor(_hyst(), tiny), [1.0], (0.0, 100.0))
        assert e.value.field == "supervisor.period"


def _runs_for_checking():
    relay = SampledSupervisor(sv.HysteresisSupervisor(sv.Partition(levels=[0.0, 1.05], modes=["lo", "hi"],
                                                                   entry=[0.51])), 0.125, delay=0.0625)
    dw = sv.DwellTimeSupervisor(sv.Partition(levels=[0.0, 1.05], modes=["lo", "hi"], entry=[0.51]), dwell=0.3)
    return [
        (_decay(), SampledSupervisor(_hyst(), 0.1), [1.0]),
        (_relay(), relay, [1.0]),
        (_relay(), SampledSupervisor(dw, 0.1, offset=0.05), [1.0]),
        (_relay(), SampledSupervisor(relay.inner, 0.1, noise=0.05, seed=3, quantization=0.01), [1.0]),
    ]


def test_checker_accepts_the_runs_and_catches_forged_logs(engine):
    import dataclasses

    for system, sup, x0 in _runs_for_checking():
        r = sv.simulate(system, sup, x0, (0.0, 6.0), t_eval=np.linspace(0, 6, 61), engine=engine, **TOL)
        assert r.n_switches >= 1
        c = sv.check_switch_log(r, sup)
        assert c.ok, c.violations
    system, sup, x0 = _runs_for_checking()[1]
    r = sv.simulate(system, sup, x0, (0.0, 6.0), engine=engine, **TOL)
    log = r.switches
    forged = {
        "late switch": dataclasses.replace(log, t=log.t + np.r_[0.01, np.zeros(len(log) - 1)]),
        "dropped switch": dataclasses.replace(log, t=log.t[:-1], from_interval=log.from_interval[:-1],
                                              to_interval=log.to_interval[:-1], s=log.s[:-1], t_sample=log.t_sample[:-1],
                                              s_measured=log.s_measured[:-1], s_true=log.s_true[:-1],
                                              from_mode=log.from_mode[:-1], to_mode=log.to_mode[:-1]),
        "wrong sample field": dataclasses.replace(log, s_measured=log.s_measured + 1e-3),
    }
    for what, bad in forged.items():
        c = sv.check_switch_log(dataclasses.replace(r, switches=bad), sup)
        assert not c.ok, what
    rec = r.sampled
    flipped = dataclasses.replace(rec, decided=np.where(np.arange(len(rec.decided)) == 5, 1 - rec.decided, rec.decided))
    assert not sv.check_switch_log(dataclasses.replace(r, sampled=flipped), sup).ok
    off_grid = dataclasses.replace(rec, t=rec.t + np.where(np.arange(len(rec.t)) == 4, 1e-3, 0.0))
    assert not sv.check_switch_log(dataclasses.replace(r, sampled=off_grid), sup).ok
    assert not sv.check_switch_log(dataclasses.replace(r, sampled=None), sup).ok


def test_delay_of_one_period_lands_on_the_next_sample_double(engine):
    # t_5 + period = 0.5 + 0.1 = 0.6 but t_6 = 6 * 0.1 = 0.6000000000000001: the effect is at the sample t_6
    assert 0.5 + 0.1 != 6 * 0.1
    r = sv.simulate(_decay(), SampledSupervisor(_hyst(0.7, 0.62), 0.1, delay=0.1), [1.0], (0.0, 2.0), engine=engine, **TOL)
    assert r.switches.t_sample[0] == 5 * 0.1
    assert r.switches.t[0] == 6 * 0.1


_SCENARIO = """
[system]
case = "pendulum"
[supervisor]
kind = "hysteresis"
period = 0.01
delay = 0.005
noise = 0.001
seed = 4
quantization = 0.0001
[run]
t_span = [0.0, 3.0]
engine = "scipy"
"""


def test_scenario_file_builds_the_same_sampled_supervisor():
    built = sv.build_scenario(_SCENARIO)
    (sup,) = built.supervisors.values()
    assert isinstance(sup, SampledSupervisor)
    assert (sup.period, sup.delay, sup.seed) == (0.01, 0.005, 4)
    r = sv.run_scenario(_SCENARIO)
    direct = sv.simulate(built.system, SampledSupervisor(sup.inner, 0.01, delay=0.005, noise=0.001, seed=4,
                                                         quantization=0.0001), built.x0, built.t_span, **built.options)
    np.testing.assert_array_equal(r.switches.t, direct.switches.t)
    assert r.metrics == direct.metrics
    assert sv.check_switch_log(r, sup).ok


@pytest.mark.parametrize("edit,key", [
    (("period = 0.01", "period = 0.0"), "scenario.supervisor.period"),
    (("delay = 0.005", "delay = 0.5"), "scenario.supervisor.delay"),
    (("period = 0.01\n", ""), "scenario.supervisor"),
    (("seed = 4", "seed = -4"), "scenario.supervisor.seed"),
    (("noise = 0.001", "noise = \"loud\""), "scenario.supervisor.noise"),
])
def test_scenario_sampled_keys_bad_input(edit, key):
    with pytest.raises(ConfigError) as e:
        sv.run_scenario(_SCENARIO.replace(*edit))
    assert e.value.field == key or e.value.field.startswith(key + ".")  # (a union names its member)


def test_held_control_of_a_linear_family_is_the_exact_zoh_discretization(engine):
    import scipy.linalg as sla

    A = np.array([[0.0, 1.0], [0.0, -2.0]])
    B = np.array([[0.0], [4.0]])
    K = {"gentle": np.array([[2.0, 1.0]]), "aggressive": np.array([[20.0, 3.0]])}
    fam = sv.linear_family(sv.LinearPlant(A, B, np.array([[1.0, 0.0]])),
                           {nm: sv.StateFeedback(k) for nm, k in K.items()})
    h = 0.01
    Md = sla.expm(np.block([[A, B], [np.zeros((1, 3))]]) * h)  # x_{k+1} = Ad x_k + Bd u_k
    Ad, Bd = Md[:2, :2], Md[:2, 2:]
    part = sv.Partition(levels=[0.0, 1.0], modes=["aggressive", "gentle"], entry=[0.9])
    sup = SampledSupervisor(sv.HysteresisSupervisor(part), h, hold_control=True)
    r = sv.simulate(fam, sup, [5.0, 0.0], (0.0, 2.0), t_eval=np.arange(201) * h, engine=engine, **TOL)
    x, q, xs, sw = np.array([5.0, 0.0]), "gentle", [], []
    for k in range(201):
        xs.append(x)
        if q == "gentle" and abs(x[0]) < 0.9:
            q = "aggressive"
            sw.append(k * h)
        x = Ad @ x + Bd @ (-K[q] @ x)
    np.testing.assert_allclose(r.x, np.array(xs), atol=1e-11)
    np.testing.assert_allclose(r.switches.t, sw, atol=1e-15)
    # (dynamic controllers, observers and symbolic modes hold their control too: tests/test_held_plants.py)


def test_engines_agree_and_a_numba_batch_equals_its_single_runs():
    from supervisory.cases import pendulum as Pd

    system = Pd.pendulum_system()
    inner = Pd.pendulum_supervisors()["hybrid"]
    sup = SampledSupervisor(inner, 0.01, delay=0.005, noise=1e-3, seed=2)
    x0 = np.array(Pd.X0, float)
    kw = dict(rtol=1e-10, atol=1e-12)
    rs = {e: sv.simulate(system, sup, x0, (0.0, 5.0), engine=e, **kw) for e in ("scipy", "numba")}
    assert rs["numba"].n_switches == rs["scipy"].n_switches >= 1
    np.testing.assert_array_equal(rs["numba"].switches.t, rs["scipy"].switches.t)  # sample-grid instants
    for k in ("J_e", "J_a", "J_u", "peak_y"):
        assert rs["numba"].metrics[k] == pytest.approx(rs["scipy"].metrics[k], rel=1e-9, abs=1e-12)
    assert sv.check_switch_log(rs["numba"], sup).ok
    X = np.array([x0, x0 * 0.5, x0 * 1.5])
    for engine in ("numba", "scipy"):
        b = sv.simulate_batch(system, sup, X, (0.0, 5.0), engine=engine, workers=2, **kw)
        for i in range(3):
            r = sv.simulate(system, sup, X[i], (0.0, 5.0), engine=engine, **kw)
            for k in ("J_e", "J_a", "J_u", "peak_y", "peak_u", "n_samples", "noise_flips"):
                assert b.metrics[k][i] == r.metrics[k], (engine, k)
            assert b.n_switches[i] == r.n_switches
        assert b.metrics["n_samples"][0] == 501  # t_k = 0.01 k, k = 0..500


def test_a_full_log_resumes_with_the_sampled_state():
    # ~10^4 noise-driven switches (more than the numba driver's first log of 4096): the numba run stops,
    # grows its log and resumes with the supervisor's state; the same switch sequence as the scipy engine
    modes = {"lo": sv.Mode(lambda t, x, d: (0.0,)), "hi": sv.Mode(lambda t, x, d: (0.0,))}
    system = sv.SwitchedSystem(modes=modes, output=lambda x: (x[0],), n_state=1)
    sup = SampledSupervisor(_hyst(0.5, 0.45), 0.001, noise=0.2, seed=11, delay=0.0005)
    rs = [sv.simulate(system, sup, [0.475], (0.0, 30.0), engine=e, max_switches=10**6, **TOL) for e in ("scipy", "numba")]
    assert rs[0].n_switches > 5000
    np.testing.assert_array_equal(rs[0].switches.t, rs[1].switches.t)
    np.testing.assert_array_equal(rs[0].switches.to_interval, rs[1].switches.to_interval)
    np.testing.assert_array_equal(rs[0].switches.s_measured, rs[1].switches.s_measured)
    assert rs[1].metrics["noise_flips"] == rs[0].metrics["noise_flips"] > 0
    assert sv.check_switch_log(rs[1], sup).ok
