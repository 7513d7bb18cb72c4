"""A digest of engine results (refactors must keep it to the last bit): 4 x 300-run Lorenz batches
(DOP853/DOPRI5, with and without disturbance), the single runs (7)/(8) on both engines, the pendulum observer.

    python benchmarks/digest.py      (tools/digests.py covers more: docs/testing.md)
"""
import hashlib, numpy as np, supervisory as sv
from supervisory.cases import lorenz as L, pendulum as Pd
h = hashlib.sha256()
sup = L.lorenz_supervisors(0.99)["supervisory"]
rng = np.random.default_rng(7)
X = np.tile(L.initial_state("ic7"), (300, 1)); X[:, 3:] = rng.uniform(-15, 15, (300, 3))
for dist in (False, True):
    for meth in ("DOP853", "DOPRI5"):
        b = sv.simulate_batch(L.lorenz_system(dist), sup, X, (0.0, 20.0), engine="numba", method=meth, workers=2, rtol=1e-9, atol=1e-12)
        for k in sorted(b.metrics): h.update(np.ascontiguousarray(b.metrics[k]).tobytes())
        h.update(b.n_steps.tobytes()); h.update(b.n_switches.tobytes())
    for ic in ("ic7", "ic8"):
        for eng in ("numba", "scipy"):
            r = sv.simulate(L.lorenz_system(dist), sup, L.initial_state(ic), (0.0, 30.0), engine=eng, rtol=1e-9, atol=1e-12)
            h.update(r.x.tobytes()); h.update(r.switches.t.tobytes())
            for k in sorted(r.metrics): h.update(np.float64(r.metrics[k]).tobytes())
r = sv.simulate(Pd.pendulum_system(True), Pd.pendulum_supervisors()["hybrid"], [1.0, 0.0, -2.0, 3.0], (0.0, 20.0), engine="numba", settle_level=Pd.SETTLE_LEVEL)
h.update(r.x.tobytes()); h.update(r.switches.t.tobytes())
print(h.hexdigest())
