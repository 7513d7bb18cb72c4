"""Declarative modes against hand-written code (issue 15, "Numbers to reach"), ratios in one run.

(a) A linear family of 4 LQR modes on a 10-state plant (five masses on springs, forces on the first
    and the last), hysteresis supervisor on |positions|: ``engine="numba"`` single run (warm) against a
    hand-written ``solve_ivp`` loop with terminal events restarted at each switch (numpy ``A_i @ x``),
    same tolerances; the switch times of the two are compared.  Both with DOP853 and with method
    ``"expm"`` (the exact propagators of the modes).
(b) The Lorenz family (supervisory run from (7), T = 30, rtol 1e-9, atol 1e-12, numba engine) rebuilt
    from symbolic expressions against the case study's hand-written tuple form: single run and a batch
    of 1000 runs (slave uniform in [-15, 15]^3, seed 0, all cores).

Usage: ``PYTHONPATH=src python benchmarks/models.py [--repeats 15] [--batch 1000] [--out models.json]``
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time

import numpy as np

RTOL, ATOL = 1e-9, 1e-12


def chain_plant(masses: int = 5, k: float = 1.0, c: float = 0.05):
    n = 2 * masses
    A = np.zeros((n, n))
    for i in range(masses):
        A[i, masses + i] = 1.0
        A[masses + i, i] -= 2.0 * k if 0 < i < masses - 1 else k
        if i > 0:
            A[masses + i, i - 1] += k
        if i < masses - 1:
            A[masses + i, i + 1] += k
        A[masses + i, masses + i] = -c
    B = np.zeros((n, 2))
    B[masses, 0] = 1.0
    B[n - 1, 1] = 1.0
    C = np.hstack([np.eye(masses), np.zeros((masses, masses))])
    return A, B, C


def linear_case():
    import control as ct

    import supervisory as sv
    from supervisory.models import linear_family

    A, B, C = chain_plant()
    gains = {f"q{q:g}": ct.lqr(A, B, q * np.eye(10), np.eye(2))[0] for q in (100.0, 10.0, 1.0, 0.1)}
    fam = linear_family((A, B, C), gains)
    levels = (0.05, 0.3, 1.5)
    theta = ("q100", "q10", "q1", "q0.1")
    sup = sv.HysteresisSupervisor(sv.Partition(levels, theta, entry=0.8))
    x0 = np.array([1.0, -0.8, 0.9, -1.1, 1.2, 0.0, 0.0, 0.0, 0.0, 0.0])
    return fam, sup, x0, (A, B, C, gains, levels, theta, 0.8), 40.0


def handwritten_linear(A, B, C, gains, levels, theta, ratio, x0, t1, metrics=True):
    """A user's loop: solve_ivp (DOP853) with terminal events on |C x|, restarted at each switch.

    ``metrics``: also integrate ``|y|^2`` and ``|u|^2`` as two extra states (``J_e``, ``J_u``: what the
    library's run reports; the way benchmarks/lorenz.py's hand-written loop does it).  Returns the switch times
    (and ``(J_e, J_u)`` with ``metrics``).
    """
    from scipy.integrate import solve_ivp

    n = A.shape[0]
    D = [0.0, *levels]
    chi = [ratio * v for v in levels]

    def interval(s):
        return int(np.searchsorted(levels, s, side="right"))

    t = 0.0
    x = np.concatenate([np.array(x0, float), [0.0, 0.0]]) if metrics else np.array(x0, float)
    q = interval(np.linalg.norm(C @ x[:n]))
    switches = []
    while t < t1:
        K = gains[theta[q]]

        if metrics:
            def rhs(tt, z, K=K):
                xx = z[:n]
                u = -K @ xx
                y = C @ xx
                return np.concatenate([A @ xx + B @ u, [y @ y, u @ u]])
        else:
            M = A - B @ K

            def rhs(tt, z, M=M):
                return M @ z

        events = []
        if q > 0:
            def down(tt, z, lv=chi[q - 1]):
                return np.linalg.norm(C @ z[:n]) - lv
            down.terminal, down.direction = True, -1
            events.append(down)
        if q < len(levels):
            def up(tt, z, lv=D[q + 1]):
                return np.linalg.norm(C @ z[:n]) - lv
            up.terminal, up.direction = True, 1
            events.append(up)
        sol = solve_ivp(rhs, (t, t1), x, method="DOP853", rtol=RTOL, atol=ATOL, events=events)
        t, x = sol.t[-1], sol.y[:, -1]
        if sol.status == 1:
            fired_down = q > 0 and len(sol.t_events[0])
            q = q - 1 if fired_down else q + 1
            switches.append(t)
    if metrics:
        return np.array(switches), (x[n] / t1, x[n + 1] / t1)
    return np.array(switches)


def lorenz_symbolic(disturbed=False):
    from supervisory.cases import lorenz as L
    from supervisory.models import symbolic_family

    p = dict(L.PARAMS)
    p["k"] = p["rho"] + p["sigma"] - 2.0 * math.sqrt((1.0 - p["lam"]) * p["sigma"])
    del p["lam"]
    return symbolic_family(
        ["x1", "y1", "z1", "x2", "y2", "z2"],
        {"cancellation": {"control": ["(k - z2)*(x1 - x2)", "y2*(x1 - x2)"]},
         "linear": {"control": ["alpha*(x1 - x2)", "0"]}, "no_control": {}},
        rhs=["sigma*(y1 - x1) + d1", "x1*(rho - z1) - y1 + d2", "x1*y1 - beta*z1 + d3",
             "sigma*(y2 - x2)", "x2*(rho - z2) - y2 + u1", "x2*y2 - beta*z2 + u2"],
        output=["x1 - x2", "y1 - y2", "z1 - z2"],
        disturbance=["5*sin(0.5*t)", "-5*cos(0.1*t)", "2.5*sin(t)"] if disturbed else None,
        disturbances=["d1", "d2", "d3"], params=p)


def _median(fn, repeats):
    ts = []
    out = None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts), out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--batch", type=int, default=1000)
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)

    import supervisory as sv
    from supervisory.cases import lorenz as L

    res = {}
    # (a) linear family, 10 states, 4 modes
    fam, sup, x0, ref, T = linear_case()
    kw = dict(rtol=RTOL, atol=ATOL, n_samples=2)
    t = time.perf_counter()
    rn = sv.simulate(fam, sup, x0, (0.0, T), engine="numba", **kw)
    res["linear_numba_first_s"] = time.perf_counter() - t
    tn, rn = _median(lambda: sv.simulate(fam, sup, x0, (0.0, T), engine="numba", **kw), a.repeats)
    th, (sw, (je, ju)) = _median(lambda: handwritten_linear(*ref, x0, T), max(3, a.repeats // 3))
    th0, sw0 = _median(lambda: handwritten_linear(*ref, x0, T, metrics=False), max(3, a.repeats // 3))
    rs = sv.simulate(fam, sup, x0, (0.0, T), engine="scipy", **kw)
    res.update(linear_numba_s=tn, linear_handwritten_solve_ivp_s=th, linear_speedup=th / tn,
               linear_handwritten_without_metrics_s=th0, linear_speedup_vs_loop_without_metrics=th0 / tn,
               linear_switches=len(rn.switches),
               linear_max_switch_time_diff_vs_handwritten=float(np.max(np.abs(rn.switches.t - sw)))
               if len(sw) == len(rn.switches) else f"counts differ: {len(sw)} vs {len(rn.switches)}",
               linear_J_e_J_u_numba=(rn.metrics["J_e"], rn.metrics["J_u"]), linear_J_e_J_u_handwritten=(je, ju),
               linear_max_switch_time_diff_numba_vs_scipy=float(np.max(np.abs(rn.switches.t - rs.switches.t)))
               if len(rs.switches) == len(rn.switches) else "counts differ")

    # method "expm": the exact propagators of the linear modes (docs/engines.md, "Linear modes, exactly"),
    # against the same hand-written loop, the numbers of the two interleaved: after each loop run, 21 runs in a
    # row, their median (a run of study); the first of them runs cold (the loop's 30 ms of Python evicted the
    # caches: 2-3x slower), reported on its own
    ke = dict(kw, method="expm")
    re_ = sv.simulate(fam, sup, x0, (0.0, T), engine="numba", **ke)
    te_l, th_l, tc_l = [], [], []
    for _ in range(max(3, a.repeats // 3)):
        th_l.append(_median(lambda: handwritten_linear(*ref, x0, T), 1)[0])
        tc_l.append(_median(lambda: sv.simulate(fam, sup, x0, (0.0, T), engine="numba", **ke), 1)[0])
        te_l.append(_median(lambda: sv.simulate(fam, sup, x0, (0.0, T), engine="numba", **ke), 21)[0])
    res.update(linear_expm_s=statistics.median(te_l), linear_expm_handwritten_s=statistics.median(th_l),
               linear_expm_speedup=statistics.median(th_l) / statistics.median(te_l),
               linear_expm_first_after_loop_s=statistics.median(tc_l),
               linear_expm_steps=re_.n_steps,
               linear_expm_max_switch_time_diff_vs_handwritten=float(np.max(np.abs(re_.switches.t - sw)))
               if len(sw) == len(re_.switches) else f"counts differ: {len(sw)} vs {len(re_.switches)}",
               linear_expm_J_e_J_u=(re_.metrics["J_e"], re_.metrics["J_u"]))

    # the compiled kernel alone (driver.run_core: the arrays and the system function prepared once): the
    # floor of a single run, and what is left of simulate()'s fixed Python work per call
    from supervisory.engine.numba import driver
    from supervisory.engine.problem import prepare

    P = prepare(fam, sup, x0, (0.0, T), kw, engine="numba")
    arr, sysfn = driver.prepare_arrays(P), driver.compile_system(P)
    te = np.array(P.options.t_eval, float)
    ys, ss = np.empty((te.shape[0], P.n_output)), np.empty(te.shape[0])
    tk, _ = _median(lambda: driver.run_core(P, arr, sysfn, np.array(P.x0), te, ys, ss), a.repeats)
    res.update(linear_kernel_only_s=tk, linear_speedup_kernel_only=th / tk, linear_fixed_python_s=tn - tk)

    # the same at a 10x longer horizon (the fixed per-call cost of simulate() amortised)
    T10 = 10 * T
    tn10, rn10 = _median(lambda: sv.simulate(fam, sup, x0, (0.0, T10), engine="numba", **kw), a.repeats)
    th10, _ = _median(lambda: handwritten_linear(*ref, x0, T10), 3)
    res.update(linear_T10_numba_s=tn10, linear_T10_handwritten_s=th10, linear_T10_speedup=th10 / tn10,
               linear_T10_steps=rn10.n_steps)

    # (b) Lorenz: symbolic vs the case study's hand-written tuple form
    sup = L.lorenz_supervisors(0.99)["supervisory"]
    x0 = L.initial_state("ic7")
    hand, symb = L.lorenz_system(False), lorenz_symbolic(False)
    lk = dict(rtol=RTOL, atol=ATOL, engine="numba")
    for nm, s in (("hand", hand), ("symbolic", symb)):
        t = time.perf_counter()
        sv.simulate(s, sup, x0, (0.0, 30.0), **lk)
        res[f"lorenz_{nm}_first_s"] = time.perf_counter() - t
    # alternate the two so that drifts of the shared machine hit both
    th_l, ts_l = [], []
    for _ in range(a.repeats):
        th_l.append(_median(lambda: sv.simulate(hand, sup, x0, (0.0, 30.0), **lk), 1)[0])
        ts_l.append(_median(lambda: sv.simulate(symb, sup, x0, (0.0, 30.0), **lk), 1)[0])
    rh = sv.simulate(hand, sup, x0, (0.0, 30.0), **lk)
    rsy = sv.simulate(symb, sup, x0, (0.0, 30.0), **lk)
    res.update(lorenz_single_hand_s=statistics.median(th_l), lorenz_single_symbolic_s=statistics.median(ts_l),
               lorenz_single_ratio=statistics.median(ts_l) / statistics.median(th_l),
               lorenz_switches=(len(rh.switches), len(rsy.switches)),
               lorenz_J_e=(rh.metrics["J_e"], rsy.metrics["J_e"]))
    rng = np.random.default_rng(0)
    x0s = np.column_stack([np.tile(L.MASTER0, (a.batch, 1)), rng.uniform(-15, 15, (a.batch, 3))])
    bk = dict(rtol=RTOL, atol=ATOL)
    sv.simulate_batch(hand, sup, x0s[:4], (0.0, 30.0), **bk)
    sv.simulate_batch(symb, sup, x0s[:4], (0.0, 30.0), **bk)
    bh, bs = [], []
    for _ in range(3):
        bh.append(_median(lambda: sv.simulate_batch(hand, sup, x0s, (0.0, 30.0), **bk), 1)[0])
        bs.append(_median(lambda: sv.simulate_batch(symb, sup, x0s, (0.0, 30.0), **bk), 1)[0])
    res.update(lorenz_batch_hand_s=min(bh), lorenz_batch_symbolic_s=min(bs), lorenz_batch_ratio=min(bs) / min(bh),
               batch_size=a.batch)
    for k, v in res.items():
        print(f"{k:48s} {v}")
    if a.out:
        with open(a.out, "w") as fh:
            json.dump(res, fh, indent=2, default=str)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
