"""Benchmarks of the engines on the Lorenz case study (the timings of BENCHMARKS.md), callable as ``supervisory bench``.

Measures in one run, on the same cases (the supervisory Lorenz runs from (7) and
(8), with and without the disturbance (9), entry ratio 0.99, ``T = 30``,
``rtol = 1e-9``, ``atol = 1e-12``):

(a) a plain hand-written ``solve_ivp`` loop with terminal events, restarted at
    each switch, as a user would write it (the peer we compare against);
(b) ``engine="scipy"``; (c) ``engine="numba"`` single runs;
(d) batches of Lorenz runs with the slave's initial state uniform in
    ``[-15, 15]^3`` (fixed seed, master as in (7)) on 1 and on all cores;

plus the growth of the cost with the horizon (``T = 30, 300, 3000``) and the
time to the first result in a new process (cold and warm JIT cache).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Any, Sequence

import numpy as np

__all__ = ["main", "run_benchmarks", "handwritten_loop"]

RTOL, ATOL, T_FINAL, ENTRY = 1e-9, 1e-12, 30.0, 0.99


def handwritten_loop(disturbed: bool, x0, t1: float = T_FINAL, rtol: float = RTOL, atol: float = ATOL):
    """A user's supervisory Lorenz loop: ``solve_ivp`` with terminal events, restarted at every switch.

    Returns ``(J_e, J_u, n_switches)``.
    """
    from scipy.integrate import solve_ivp

    sigma, beta, rho, lam, alpha = 10.0, 8.0 / 3.0, 28.0, 0.1, 28.0
    k = rho + sigma - 2.0 * math.sqrt((1.0 - lam) * sigma)
    levels = [0.0, 0.1, 1.0, 5.0]
    entry = [ENTRY * v for v in levels[1:]]
    modes = ["none", "linear", "cancel", "none"]
    amp = 1.0 if disturbed else 0.0

    def control(mode, x):
        e1 = x[0] - x[3]
        if mode == "cancel":
            return np.array([(k - x[5]) * e1, x[4] * e1])
        if mode == "linear":
            return np.array([alpha * e1, 0.0])
        return np.zeros(2)

    def make_rhs(mode):
        def rhs(t, z):
            x = z[:6]
            u = control(mode, x)
            e = x[:3] - x[3:]
            return [sigma * (x[1] - x[0]) + 5.0 * amp * math.sin(0.5 * t),
                    x[0] * (rho - x[2]) - x[1] - 5.0 * amp * math.cos(0.1 * t),
                    x[0] * x[1] - beta * x[2] + 2.5 * amp * math.sin(t),
                    sigma * (x[4] - x[3]),
                    x[3] * (rho - x[5]) - x[4] + u[0],
                    x[3] * x[4] - beta * x[5] + u[1],
                    e @ e, u @ u]
        return rhs

    def interval(s):
        q = 0
        for i in range(1, 4):
            if s >= levels[i]:
                q = i
        return q

    z = np.concatenate([np.asarray(x0, float), [0.0, 0.0]])
    t = 0.0
    q = interval(np.linalg.norm(z[:3] - z[3:6]))
    n_sw = 0
    while t < t1:
        events = []
        if q > 0:
            def down(tt, zz, lv=entry[q - 1]):
                return np.linalg.norm(zz[:3] - zz[3:6]) - lv
            down.terminal, down.direction = True, -1
            events.append(down)
        if q < 3:
            def up(tt, zz, lv=levels[q + 1]):
                return np.linalg.norm(zz[:3] - zz[3:6]) - lv
            up.terminal, up.direction = True, 1
            events.append(up)
        sol = solve_ivp(make_rhs(modes[q]), (t, t1), z, method="DOP853", rtol=rtol, atol=atol, events=events)
        t, z = sol.t[-1], sol.y[:, -1]
        if sol.status == 1:
            hit = [i for i, te in enumerate(sol.t_events) if len(te)]
            fired_down = q > 0 and hit[0] == 0
            q = q - 1 if fired_down else q + 1
            n_sw += 1
    return z[6] / t1, z[7] / t1, n_sw


def _all_times(fn, repeats: int) -> tuple[list, Any]:
    import gc

    gc.collect()  # the same start for every series: no collection of an earlier series' garbage inside it
    ts, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t)
    return ts, out


def _median_time(fn, repeats: int) -> tuple[float, Any]:
    ts, out = _all_times(fn, repeats)
    return statistics.median(ts), out


_FIRST_RESULT = r"""
import random, sys, time
t0 = time.perf_counter()
import supervisory as sv
from supervisory.cases import lorenz as L
# "new": a Lorenz system never compiled before (rho moved by a random 1e-9: new closure values, so
# its functions compile afresh; the kernel comes from the cache)
params = {"rho": 28.0 + 1e-9 * random.random()} if sys.argv[1] == "new" else {}
system = L.lorenz_system(False, **params)
t_sim = time.perf_counter()
r = sv.simulate(system, L.lorenz_supervisors(0.99)["supervisory"], L.initial_state("ic7"), (0, 30),
                engine="numba", rtol=1e-9, atol=1e-12)
t1 = time.perf_counter()
stamp = time.time()
from supervisory.engine import numba as ne
print(t1 - t0, t1 - t_sim, r.metrics["n_switches"], ne.COMPILE_STATS.get("system", 0.0),
      ne.COMPILE_STATS.get("kernel_core", 0.0), repr(stamp))
"""

FIRST_RESULT_TARGETS = {"cold_cache": 20.0, "new_system": 1.5, "warm_cache": 1.0}
"""Issue 15's targets for the time to the first result in a new process (seconds): an empty JIT cache,
a system never compiled before (the kernel cached), and a warm cache."""


def _new_process(cache_dir: str | None, what: str = "lorenz") -> dict:
    """Time to the first Lorenz result in a new process.

    ``first_result_s``: from the start of the process (taken here, just before it is spawned) to the
    moment its result exists (taken there, on the same wall clock); what the targets are about.
    ``wall_s``: the whole process, its exit included (numba's and Python's teardown, ~0.2 s);
    ``in_process_s`` (import, build, simulate), ``simulate_s`` (the ``simulate`` call), the compile times
    of the system's functions and of the kernel.  ``what="new"``: a Lorenz system whose functions were
    never compiled."""
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    t = time.perf_counter()
    t_spawn = time.time()
    out = subprocess.run([sys.executable, "-W", "ignore", "-c", _FIRST_RESULT, what], capture_output=True,
                         text=True, env=env, check=True)
    wall = time.perf_counter() - t
    inner, t_simulate, nsw, t_sys, t_kernel, stamp = (float(v) for v in out.stdout.split())
    first = stamp - t_spawn
    if not 0.0 < first <= wall:  # (the wall clock moved under the run: the process's own duration)
        first = wall
    return dict(first_result_s=first, wall_s=wall, in_process_s=inner, simulate_s=t_simulate,
                n_switches=nsw, compile_system_s=t_sys, load_kernel_s=t_kernel)


def first_result_times(progress=print) -> dict:
    """Time to the first result in three new processes on one fresh JIT cache: empty (``cold_cache``), then a
    system never compiled (``new_system``), then the same system again (``warm_cache``); and the targets."""
    with tempfile.TemporaryDirectory() as d:
        progress("new process, cold JIT cache (the kernel compiles) ...")
        cold = _new_process(d)
        progress("new process, a new system (its functions compile, the kernel is cached) ...")
        new_sys = _new_process(d, "new")
        progress("new process, warm JIT cache ...")
        warm = _new_process(d)
    return {"cold_cache": cold, "new_system": new_sys, "warm_cache": warm, "targets_s": dict(FIRST_RESULT_TARGETS)}


def run_benchmarks(repeats: int = 3, batch_size: int = 1000, loop_repeats: int = 3, horizons=(30.0, 300.0, 3000.0),
                   seed: int = 12345, new_process: bool = True, progress=print) -> dict:
    """Run every measurement and return them as a JSON-serialisable dict (medians in seconds)."""
    import supervisory as sv
    from supervisory.cases import lorenz as L

    kw = dict(rtol=RTOL, atol=ATOL)
    sup = L.lorenz_supervisors(ENTRY)["supervisory"]
    from supervisory.engine.options import DEFAULTS

    out: dict[str, Any] = {"settings": dict(rtol=RTOL, atol=ATOL, T=T_FINAL, entry_ratio=ENTRY, repeats=repeats,
                                            batch_size=batch_size, cores=os.cpu_count(), seed=seed,
                                            restart_step=DEFAULTS["restart_step"])}
    if new_process:
        out["new_process"] = first_result_times(progress)
    cases = []
    for ic in ("ic7", "ic8"):
        for dist in (False, True):
            system = L.lorenz_system(dist)
            x0 = L.initial_state(ic)
            name = f"{ic}{'+d' if dist else ''}"
            progress(f"case {name}: warm-up ...")
            sv.simulate(system, sup, x0, (0.0, T_FINAL), engine="numba", **kw)
            # numba takes a few ms a run, the loop and scipy ~1 s: the samples of all three are spread over
            # the case's whole measurement window -- numba in blocks of 5 runs between every loop and scipy
            # run (loop, scipy, loop, scipy, loop) -- so that a burst of load on the shared machine (which
            # slows everything by 1.5-2x for seconds) falls on a minority of each engine's samples and the
            # medians stay what the machine does without it
            # numba twice per block: the metrics only (keep_log=False: what the loop computes, the headline
            # ratio) and the full result (the default: the switch log and 1001 samples of x, y, |y|, mode)
            nb_times: list[float] = []
            nb_full: list[float] = []
            loop_all: list[float] = []
            sp_all: list[float] = []
            nb_block = max(5, repeats)

            def numba_block():
                t, r = _all_times(lambda: sv.simulate(system, sup, x0, (0.0, T_FINAL), engine="numba", keep_log=False,
                                                      **kw), nb_block)
                nb_times.extend(t)
                t, _ = _all_times(lambda: sv.simulate(system, sup, x0, (0.0, T_FINAL), engine="numba", **kw), nb_block)
                nb_full.extend(t)
                return r

            progress(f"case {name}: engine='numba', the hand-written solve_ivp loop and engine='scipy', interleaved ...")
            r_nb = numba_block()
            n_sp = max(1, min(repeats, 2))
            for k in range(max(loop_repeats, n_sp)):
                if k < loop_repeats:
                    t, (je_loop, _, nsw_loop) = _all_times(lambda: handwritten_loop(dist, x0), 1)
                    loop_all.extend(t)
                    r_nb = numba_block()
                if k < n_sp:
                    t, r_sp = _all_times(lambda: sv.simulate(system, sup, x0, (0.0, T_FINAL), engine="scipy",
                                                             keep_log=False, **kw), 1)
                    sp_all.extend(t)
                    r_nb = numba_block()
            t_loop = statistics.median(loop_all)
            t_sp = statistics.median(sp_all)
            t_nb = statistics.median(nb_times)
            t_full = statistics.median(nb_full)
            cases.append(dict(case=name, handwritten_s=t_loop, scipy_s=t_sp, numba_s=t_nb, numba_full_result_s=t_full,
                              handwritten_all_s=loop_all, scipy_all_s=sp_all, numba_all_s=nb_times,
                              numba_full_result_all_s=nb_full,
                              n_switches=dict(handwritten=nsw_loop, scipy=int(r_sp.metrics["n_switches"]),
                                              numba=int(r_nb.metrics["n_switches"])),
                              J_e=dict(handwritten=float(je_loop), scipy=r_sp.metrics["J_e"], numba=r_nb.metrics["J_e"]),
                              speedup_numba_vs_handwritten=t_loop / t_nb, speedup_numba_vs_scipy=t_sp / t_nb,
                              speedup_numba_full_result_vs_handwritten=t_loop / t_full))
    out["single"] = cases
    # batches
    rng = np.random.default_rng(seed)
    X = np.column_stack([np.tile(L.MASTER0, (batch_size, 1)), rng.uniform(-15.0, 15.0, (batch_size, 3))])
    batches = []
    for dist in (False, True):
        system = L.lorenz_system(dist)
        sv.simulate_batch(system, sup, X[:4], (0.0, T_FINAL), **kw)  # warm-up
        row = {"disturbed": dist, "runs": batch_size}
        ncore = os.cpu_count() or 1
        wlist = (1, ncore) if ncore > 1 else (1,)
        b_all: dict[int, list] = {w: [] for w in wlist}
        progress(f"batch of {batch_size} ({'with' if dist else 'without'} disturbance), workers={wlist}, interleaved ...")
        for _ in range(repeats):  # 1 core, all cores, 1 core, ...: a burst of load hits both alike
            for w in wlist:
                t, b = _all_times(lambda: sv.simulate_batch(system, sup, X, (0.0, T_FINAL), workers=w, **kw), 1)
                b_all[w].extend(t)
        for w in wlist:
            row[f"workers_{w}_s"] = statistics.median(b_all[w])
            row[f"workers_{w}_all_s"] = b_all[w]
        row["mean_switches"] = float(np.mean(b.n_switches))
        row["statuses"] = {s: int(np.sum(b.status == s)) for s in set(b.status)}
        row["speedup_all_cores"] = row["workers_1_s"] / row[f"workers_{ncore}_s"]
        batches.append(row)
    out["batch"] = batches
    # horizons
    system = L.lorenz_system(False)
    hz = []
    for T in horizons:
        progress(f"horizon T={T:g} ...")
        t_h, r = _median_time(lambda: sv.simulate(system, sup, L.initial_state("ic7"), (0.0, T), engine="numba",
                                                  keep_log=False, **kw), 3 if T <= 300 else 1)
        nsw = int(r.metrics["n_switches"])
        hz.append(dict(T=T, seconds=t_h, n_switches=nsw, n_steps=r.n_steps,
                       seconds_per_unit_time=t_h / T, switches_per_unit_time=nsw / T,
                       steps_per_unit_time=r.n_steps / T, seconds_per_step=t_h / r.n_steps,
                       seconds_per_switch=t_h / nsw if nsw else math.nan))
    out["horizons"] = hz
    out["switch_rate"] = switch_rate_windows(system, sup, kw, progress=progress)
    return out


def switch_rate_windows(system, sup, kw, T: float = 300.0, window: float = 10.0, progress=print) -> dict:
    """Switches per ``window`` seconds of the runs behind the horizon measurement (is the switch rate stationary?).

    Counted from the switch logs of ``engine="numba"`` on ``[0, T]`` and, as an independent
    check that the rate is the system's and not the engine's, of ``engine="scipy"`` on the
    first 30 s, for the cases (7) and (8).
    """
    import supervisory as sv
    from supervisory.cases import lorenz as L

    res: dict[str, Any] = {"window_s": window, "T": T}
    for ic in ("ic7", "ic8"):
        progress(f"switch rate per {window:g} s, {ic} ...")
        x0 = L.initial_state(ic)
        edges = np.arange(0.0, T + window / 2, window)
        r = sv.simulate(system, sup, x0, (0.0, T), engine="numba", **kw)
        h_nb = np.histogram(r.switches.t, bins=edges)[0]
        rs = sv.simulate(system, sup, x0, (0.0, 30.0), engine="scipy", **kw)
        h_sp = np.histogram(rs.switches.t, bins=edges[edges <= 30.0 + 1e-9])[0]
        res[ic] = dict(numba=h_nb.tolist(), scipy_first_30s=h_sp.tolist(),
                       rate_first_30s=float(h_nb[:3].sum() / 30.0), rate_after_30s=float(h_nb[3:].sum() / (T - 30.0)))
    return res


def _table(res: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    con = Console(width=max(Console().width, 132))  # the tables are wide: do not truncate cells
    t = Table(title=f"Lorenz supervisory runs, T={T_FINAL:g}, rtol={RTOL:g}, atol={ATOL:g} (medians)")
    for c in ("case", "switches (loop/scipy/numba)", "hand-written loop", "engine=scipy", "engine=numba",
              "numba vs loop", "numba vs scipy", "numba, full result", "full result vs loop"):
        t.add_column(c, justify="right")
    for c in res["single"]:
        ns = c["n_switches"]
        t.add_row(c["case"], f"{ns['handwritten']}/{ns['scipy']}/{ns['numba']}", f"{c['handwritten_s'] * 1e3:.0f} ms",
                  f"{c['scipy_s'] * 1e3:.0f} ms", f"{c['numba_s'] * 1e3:.2f} ms",
                  f"{c['speedup_numba_vs_handwritten']:.0f}x", f"{c['speedup_numba_vs_scipy']:.0f}x",
                  f"{c['numba_full_result_s'] * 1e3:.2f} ms", f"{c['speedup_numba_full_result_vs_handwritten']:.0f}x")
    con.print("(engine=scipy and engine=numba: keep_log=False, the metrics only, as the loop; "
              "full result: the default keep_log=True, with the switch log and 1001 samples)")
    con.print(t)
    bt = Table(title="batches (slave uniform in [-15, 15]^3)")
    ncore = res["settings"]["cores"]
    for c in ("disturbance", "runs", "mean switches", "1 core", f"{ncore} cores", "speed-up"):
        bt.add_column(c, justify="right")
    for b in res["batch"]:
        bt.add_row("yes" if b["disturbed"] else "no", str(b["runs"]), f"{b['mean_switches']:.0f}",
                   f"{b['workers_1_s']:.2f} s", f"{b[f'workers_{ncore}_s']:.2f} s", f"{b['speedup_all_cores']:.2f}x")
    con.print(bt)
    ht = Table(title="cost vs horizon (numba, case ic7, keep_log=False)")
    for c in ("T", "seconds", "switches", "steps", "s / unit time", "switches / unit time", "steps / unit time",
              "µs / step", "µs / switch"):
        ht.add_column(c, justify="right")
    for h in res["horizons"]:
        ht.add_row(f"{h['T']:g}", f"{h['seconds']:.3f}", str(h["n_switches"]), str(h["n_steps"]),
                   f"{h['seconds_per_unit_time'] * 1e3:.3f} ms", f"{h['switches_per_unit_time']:.1f}",
                   f"{h['steps_per_unit_time']:.1f}", f"{h['seconds_per_step'] * 1e6:.3f}",
                   f"{h['seconds_per_switch'] * 1e6:.3f}")
    con.print(ht)
    if "switch_rate" in res:
        sr = res["switch_rate"]
        for ic in ("ic7", "ic8"):
            d = sr[ic]
            con.print(f"switches per {sr['window_s']:g} s, {ic}: numba {d['numba'][:6]} ... (rate {d['rate_first_30s']:.0f}/s "
                      f"on [0, 30], {d['rate_after_30s']:.0f}/s on [30, {sr['T']:g}]); scipy on [0, 30]: "
                      f"{d['scipy_first_30s']}")
    if "new_process" in res:
        con.print(first_result_line(res["new_process"]))


def first_result_line(npc: dict) -> str:
    """The cold / new-system / warm time-to-first-result line of ``supervisory bench`` (against the targets)."""
    tg = npc.get("targets_s", FIRST_RESULT_TARGETS)
    parts = []
    for key, label in (("cold_cache", "cold cache"), ("new_system", "new system"), ("warm_cache", "warm cache")):
        if key not in npc:
            continue
        d = npc[key]
        first = d.get("first_result_s", d["wall_s"])  # (a file written before the field existed: the wall)
        ok = "met" if first <= tg[key] else "not met"
        parts.append(f"{label} {first:.2f} s (target <= {tg[key]:g} s: {ok}; simulate() {d.get('simulate_s', math.nan):.2f} s, "
                     f"kernel {d['load_kernel_s']:.2f} s, system's functions {d['compile_system_s']:.2f} s, "
                     f"process with its exit {d['wall_s']:.2f} s)")
    return ("first result in a new process (from its start to the result of import + build Lorenz + simulate): "
            + "; ".join(parts))


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (``python benchmarks/lorenz.py``, ``supervisory bench``)."""
    p = argparse.ArgumentParser(prog="supervisory bench", description=__doc__.splitlines()[0])
    p.add_argument("--out", default="bench_lorenz.json", help="JSON file to write (default bench_lorenz.json)")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--batch-size", type=int, default=1000)
    p.add_argument("--horizons", default="30,300,3000")
    p.add_argument("--no-new-process", action="store_true", help="skip the time-to-first-result measurement")
    p.add_argument("--first-result-only", action="store_true",
                   help="only the time to the first result in new processes: cold cache, new system, warm cache")
    p.add_argument("--quiet", action="store_true")
    a = p.parse_args(argv)
    import warnings

    warnings.filterwarnings("ignore", message=".*First-class function type feature is experimental.*")
    if a.first_result_only:
        res = {"new_process": first_result_times((lambda *_: None) if a.quiet else
                                                 (lambda m: print(m, file=sys.stderr)))}
        with open(a.out, "w") as fh:
            json.dump(res, fh, indent=2)
        print(first_result_line(res["new_process"]))
        print(f"wrote {a.out}")
        return 0
    res = run_benchmarks(repeats=a.repeats, batch_size=a.batch_size,
                         horizons=tuple(float(v) for v in a.horizons.split(",")),
                         new_process=not a.no_new_process,
                         progress=(lambda *_: None) if a.quiet else (lambda m: print(m, file=sys.stderr)))
    with open(a.out, "w") as fh:
        json.dump(res, fh, indent=2)
    _table(res)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
