"""A/B timing of the numba engine: this checkout against another one, in one run (alternating processes).

    python benchmarks/ab_engine.py /path/to/other/checkout/src [rounds]

Each round runs one child process per checkout (order alternating), each timing, after a warm-up:
the disturbed Lorenz case (7) metrics-only (the headline single run), the same with the default
full result, and a 1000-run batch on 2 threads.  Prints the medians and the ratio new / other.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys

CHILD = r"""
import json, time, numpy as np, supervisory as sv
from supervisory.cases import lorenz as L
sup = L.lorenz_supervisors(0.99)["supervisory"]
S = L.lorenz_system(True)
x0 = L.initial_state("ic7")
kw = dict(engine="numba", rtol=L.RTOL, atol=L.ATOL)
rng = np.random.default_rng(0)
X = np.tile(x0, (1000, 1)); X[:, 3:] = rng.uniform(-15, 15, (1000, 3))
sv.simulate(S, sup, x0, (0.0, 30.0), keep_log=False, **kw)
sv.simulate_batch(S, sup, X[:4], (0.0, 30.0), workers=2, **kw)
def best(f, k):
    ts = []
    for _ in range(k):
        t = time.perf_counter(); f(); ts.append(time.perf_counter() - t)
    return min(ts)
out = {
  "single_metrics": best(lambda: sv.simulate(S, sup, x0, (0.0, 30.0), keep_log=False, **kw), 30),
  "single_full": best(lambda: sv.simulate(S, sup, x0, (0.0, 30.0), **kw), 30),
  "batch_1000": best(lambda: sv.simulate_batch(S, sup, X, (0.0, 30.0), workers=2, **kw), 3),
}
print(json.dumps(out))
"""


def child(src_dir: str | None) -> dict:
    env = dict(os.environ)
    if src_dir:
        env["PYTHONPATH"] = src_dir
        env["NUMBA_CACHE_DIR"] = os.path.join(os.path.dirname(src_dir.rstrip("/")), ".ab_numba_cache")
    p = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, check=True)
    return json.loads(p.stdout.strip().splitlines()[-1])


def main() -> None:
    other = sys.argv[1]
    rounds = int(sys.argv[2]) if len(sys.argv) > 2 else 5
    res = {"new": [], "other": []}
    for r in range(rounds):
        order = [("new", None), ("other", other)] if r % 2 == 0 else [("other", other), ("new", None)]
        for name, src in order:
            res[name].append(child(src))
            print(name, res[name][-1], flush=True)
    for key in res["new"][0]:
        a = statistics.median(x[key] for x in res["new"])
        b = statistics.median(x[key] for x in res["other"])
        print(f"{key:16s} new {a * 1e3:9.3f} ms  other {b * 1e3:9.3f} ms  new/other {a / b:.3f}")


if __name__ == "__main__":
    main()
