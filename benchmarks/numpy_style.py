"""Natural numpy code against the tuple form on the numba engine (Lorenz case (7), T = 30, rtol 1e-9).

    python benchmarks/numpy_style.py [--repeats 7] [--batch 1000]

Three ways to write the same modes (tests/numpy_style_lorenz.py): the case study's tuples
(cases/lorenz.py), one ``np.array([...])`` literal per result (compiled as a tuple by
engine/numba/rewrite.py), and a result array filled entry by entry (allocates; the engine warns).
Prints the single-run minimum and the batch wall time of each, and the ratios to the tuple form,
all measured in this one run.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "tests"))

import supervisory as sv  # noqa: E402
from numpy_style_lorenz import lorenz_numpy  # noqa: E402
from supervisory.cases import lorenz as L  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--batch", type=int, default=1000)
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    sup = L.lorenz_supervisors(0.99)["supervisory"]
    x0 = L.initial_state("ic7")
    X = x0 + np.random.default_rng(0).uniform(-1e-3, 1e-3, size=(a.batch, 6))
    opts = dict(engine="numba", rtol=1e-9, atol=1e-12)
    rows = []
    for name, system in [("tuple (cases/lorenz.py)", L.lorenz_system(True)),
                         ("np.array literal", lorenz_numpy("literal", True)),
                         ("filled array", lorenz_numpy("buffer", True))]:
        sv.simulate(system, sup, x0, (0, 30), **opts)  # compile
        sv.simulate_batch(system, sup, X[:2], (0, 30), rtol=1e-9, atol=1e-12)
        single = min(_time(lambda: sv.simulate(system, sup, x0, (0, 30), **opts)) for _ in range(a.repeats))
        batch = min(_time(lambda: sv.simulate_batch(system, sup, X, (0, 30), rtol=1e-9, atol=1e-12))
                    for _ in range(2))
        rows.append((name, single, batch))
    t_single, t_batch = rows[0][1], rows[0][2]
    print(f"{'form':26s} {'single (ms)':>12s} {'ratio':>6s} {'batch ' + str(a.batch) + ' (s)':>15s} {'ratio':>6s}")
    for name, single, batch in rows:
        print(f"{name:26s} {single * 1e3:12.2f} {single / t_single:6.2f} {batch:15.2f} {batch / t_batch:6.2f}")
    return 0


def _time(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


if __name__ == "__main__":
    sys.exit(main())
