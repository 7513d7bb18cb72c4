"""One timing of a 300-run disturbed Lorenz batch on 1 thread (min of 4); run alternately per checkout, see ab_engine.py."""
import time, numpy as np, supervisory as sv
from supervisory.cases import lorenz as L
sup = L.lorenz_supervisors(0.99)["supervisory"]
S = L.lorenz_system(True)
x0 = L.initial_state("ic7")
kw = dict(engine="numba", rtol=L.RTOL, atol=L.ATOL)
rng = np.random.default_rng(0)
X = np.tile(x0, (300, 1)); X[:, 3:] = rng.uniform(-15, 15, (300, 3))
sv.simulate_batch(S, sup, X[:4], (0.0, 30.0), workers=1, **kw)
ts = []
for _ in range(4):
    t = time.perf_counter(); sv.simulate_batch(S, sup, X, (0.0, 30.0), workers=1, **kw); ts.append(time.perf_counter() - t)
print(round(min(ts), 4))
