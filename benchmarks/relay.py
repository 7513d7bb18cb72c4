"""Relay oscillator benchmark (docs/numerics.md, "Long runs"): is the run time linear in the number of switches?

Two scalar linear modes x' = ±10 x between χ0 = 1/2 and Δ1 = 1: switch j at t_j = j ln2/10.
Runs N and 10 N switches (metrics only, keep_log=False) on each engine and prints the time per
switch and the ratio  (time(10 N) / time(N)) / 10  -- 1.0 means exactly linear.

    python benchmarks/relay.py [--engines scipy numba] [--n 1000]
"""

from __future__ import annotations

import argparse
import math
import time


import supervisory as sv


def rhs_up(t, x, d):
    return 10.0 * x


def rhs_down(t, x, d):
    return -10.0 * x


def out(x):
    return x.copy()


SYS = sv.SwitchedSystem({"up": sv.Mode(rhs_up), "down": sv.Mode(rhs_down)}, output=out, n_state=1)
SUP = sv.HysteresisSupervisor(sv.Partition([1.0], ["up", "down"], entry=[0.5]))
H = math.log(2.0) / 10.0


def run(n, engine):
    t0 = time.perf_counter()
    r = sv.simulate(SYS, SUP, [0.5], (0.0, (n + 0.5) * H), engine=engine, keep_log=False, max_switches=n + 10,
                    rtol=1e-10, atol=1e-12)
    dt = time.perf_counter() - t0
    assert r.metrics["n_switches"] == n, r.metrics
    return dt


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--engines", nargs="+", default=["scipy", "numba"])
    ap.add_argument("--n", type=int, default=None, help="base number of switches (default 1000 scipy, 10000 numba)")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    print(f"{'engine':8s} {'N':>8s} {'t(N) s':>10s} {'t(10N) s':>10s} {'us/switch':>10s} {'linearity':>10s}")
    for eng in a.engines:
        n = a.n or (1000 if eng == "scipy" else 10000)
        run(10, eng)  # warm-up / compile
        t1 = min(run(n, eng) for _ in range(a.repeat))
        t2 = min(run(10 * n, eng) for _ in range(max(1, a.repeat - 2)))
        print(f"{eng:8s} {n:8d} {t1:10.3f} {t2:10.3f} {1e6 * t2 / (10 * n):10.2f} {t2 / t1 / 10:10.3f}")


if __name__ == "__main__":
    main()
