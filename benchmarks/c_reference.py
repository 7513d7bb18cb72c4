"""The numba engine against the C reference of the Lorenz benchmark (../shared/bench-ref), timed in one run.

    PYTHONPATH=src python benchmarks/c_reference.py [--ref ../shared/bench-ref] [--reps 21] [--rounds 5]
                                                    [--batch-reps 3] [--out FILE.json]

The C program (a plain C port of the same algorithm: DOP853 with scipy's tableau and step controller, the
guards checked at 3 interior points of each step's dense output and at its end, Brent on the interpolant,
the step proposal kept after a switch) is copied to a temporary directory and built there with its own
Makefile (``gcc -O2 -fopenmp``).  Then, in this one run and on this machine:

* ``lorsup single``: cases A (eq. 7) and B (eq. 8), undisturbed and disturbed, ``rounds x reps`` timed
  runs each after a warm-up, cases interleaved; ours: ``simulate(..., engine="numba", keep_log=False)``
  with the same settings (``restart_step="previous"``, ``event_points=4``, rtol 1e-9, atol 1e-12, T = 30,
  the hysteresis supervisor with chi = 0.99 Delta), the same rounds and repetitions, interleaved too;
* ``lorsup batch``: the 1000 slave initial states of ``ics.bin`` on 2 threads, undisturbed and disturbed
  (median of ``batch-reps``); ours: ``simulate_batch(..., workers=2)`` on the same rows.

Printed: the medians, the ratio ours / C, and both programs' J_e, J_a, J_u and switch counts (a check that
both solve the same problem: the chattering supervisor makes the switch count differ by a few at this
tolerance, the integrals agree to a few digits).  Wall-clock times, so run it on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_REF = ROOT.parent / "shared" / "bench-ref"
CASES = (("A", "ic7"), ("B", "ic8"))
SETTINGS = dict(rtol=1e-9, atol=1e-12, restart_step="previous", event_points=4, keep_log=False)


def build(ref: Path, into: Path) -> Path:
    """Copy the C reference to ``into`` and build it there; the executable's path."""
    for f in ref.iterdir():
        if f.is_file():
            shutil.copy(f, into / f.name)
    subprocess.run(["make", "-s", "-C", str(into)], check=True, capture_output=True, text=True)
    return into / "lorsup"


def run_c(exe: Path, *args: str) -> list[dict]:
    out = subprocess.run([str(exe), *args], check=True, capture_output=True, text=True, cwd=exe.parent)
    return [json.loads(line) for line in out.stdout.splitlines() if line.strip()]


def ours_single(rounds: int, reps: int) -> dict:
    """Median times and metrics of our four single runs, timed as the C program times its own."""
    import supervisory as sv
    from supervisory.cases import lorenz as L

    sup = L.lorenz_supervisors(0.99)["supervisory"]
    systems = {d: L.lorenz_system(bool(d)) for d in (0, 1)}
    jobs = [(name, d, L.initial_state(ic)) for d in (0, 1) for name, ic in CASES]

    def one(d, x0):
        return sv.simulate(systems[d], sup, x0, (0.0, L.T_FINAL), engine="numba", **SETTINGS)

    res = {}
    for name, d, x0 in jobs:  # warm-up, as the C program's (20 runs a case; the first compiles)
        for _ in range(20):
            res[name, d] = one(d, x0)
    times: dict = {(name, d): [] for name, d, _ in jobs}
    for _ in range(rounds):
        for name, d, x0 in jobs:
            for _ in range(reps):
                t = time.perf_counter()
                one(d, x0)
                times[name, d].append(time.perf_counter() - t)
    return {k: dict(t_med=statistics.median(v), metrics=res[k].metrics) for k, v in times.items()}


def ours_batch(ics: np.ndarray, d: int, reps: int) -> dict:
    import supervisory as sv
    from supervisory.cases import lorenz as L

    X = np.hstack([np.tile(L.MASTER0, (ics.shape[0], 1)), ics])
    sup = L.lorenz_supervisors(0.99)["supervisory"]
    system = L.lorenz_system(bool(d))
    kw = dict(SETTINGS)
    kw.pop("keep_log")
    sv.simulate_batch(system, sup, X[:8], (0.0, L.T_FINAL), engine="numba", workers=2, **kw)  # (compiles)
    ts = []
    for _ in range(reps):
        t = time.perf_counter()
        b = sv.simulate_batch(system, sup, X, (0.0, L.T_FINAL), engine="numba", workers=2, **kw)
        ts.append(time.perf_counter() - t)
    return dict(t_med=statistics.median(ts), mean_Je=float(np.mean(b.metrics["J_e"])),
                mean_Ja=float(np.mean(b.metrics["J_a"])), mean_Ju=float(np.mean(b.metrics["J_u"])),
                mean_nsw=float(np.mean(b.n_switches)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ref", type=Path, default=DEFAULT_REF, help="the C reference's folder")
    ap.add_argument("--reps", type=int, default=21)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--batch-reps", type=int, default=3)
    ap.add_argument("--out", type=Path, help="write the numbers as JSON")
    a = ap.parse_args(argv)
    if not (a.ref / "lorsup.c").is_file():
        print(f"c_reference: no C reference at {a.ref}", file=sys.stderr)
        return 2
    out: dict = {"settings": {**SETTINGS, "T": 30.0, "reps": a.reps, "rounds": a.rounds}, "single": [],
                 "batch": []}
    with tempfile.TemporaryDirectory() as tmp:
        exe = build(a.ref, Path(tmp))
        ics = np.fromfile(Path(tmp) / "ics.bin", dtype=np.float64).reshape(-1, 3)
        c_single = {(r["ic"], r["dist"]): r for r in
                    run_c(exe, "single", "-m", "dop853", "-r", "reuse", "-s", "4", "-n", str(a.reps), "-R",
                          str(a.rounds))}
        ours = ours_single(a.rounds, a.reps)
        print(f"{'case':<14}{'C':>10}{'ours':>10}{'ours/C':>8}   J_e C / ours            J_u C / ours"
              "          switches C / ours")
        for (name, d), o in ours.items():
            c = c_single[name, d]
            m = o["metrics"]
            ratio = o["t_med"] / c["t_med"]
            out["single"].append(dict(case=name, disturbed=d, c_s=c["t_med"], ours_s=o["t_med"], ratio=ratio,
                                      c_metrics=dict(J_e=c["Je"], J_a=c["Ja"], J_u=c["Ju"], n_switches=c["nsw"]),
                                      ours_metrics={k: m[k] for k in ("J_e", "J_a", "J_u", "n_switches")}))
            print(f"{name + (' disturbed' if d else ''):<14}{c['t_med'] * 1e3:>8.3f}ms{o['t_med'] * 1e3:>8.3f}ms"
                  f"{ratio:>8.2f}   {c['Je']:.6g} / {m['J_e']:.6g}   {c['Ju']:.6g} / {m['J_u']:.6g}"
                  f"   {c['nsw']} / {int(m['n_switches'])}")
        for d in (0, 1):
            (c,) = run_c(exe, "batch", "-i", "ics.bin", "-d", str(d), "-t", "2", "-n", str(a.batch_reps))
            o = ours_batch(ics, d, a.batch_reps)
            ratio = o["t_med"] / c["t_med"]
            out["batch"].append(dict(disturbed=d, runs=int(c["batch"]), threads=2, c_s=c["t_med"],
                                     ours_s=o["t_med"], ratio=ratio, c_mean_Je=c["mean_Je"], ours_mean_Je=o["mean_Je"],
                                     c_mean_nsw=c["mean_nsw"], ours_mean_nsw=o["mean_nsw"]))
            print(f"batch {c['batch']}{' disturbed' if d else '':<10}{c['t_med']:>8.3f}s {o['t_med']:>8.3f}s"
                  f"{ratio:>8.2f}   mean J_e {c['mean_Je']:.6g} / {o['mean_Je']:.6g}   mean switches"
                  f" {c['mean_nsw']:.1f} / {o['mean_nsw']:.1f}")
    out["machine"] = dict(cpus=os.cpu_count(), python=sys.version.split()[0])
    if a.out:
        a.out.write_text(json.dumps(out, indent=1))
        print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
