"""Digests of everything the library returns, so a refactor can prove it changed no bit.

    python tools/digests.py                       print {item: sha256} as JSON
    python tools/digests.py --out before.json     ... and write it
    python tools/digests.py --compare before.json exit 1 (listing the items) if any digest differs

Items: the Lorenz runs (7)/(8) with and without disturbance on both engines, the pendulum hybrid
run, a dwell run with a callable dwell, the 1000-run numba batch with 1 and 2 workers, a small
sweep's dataset, and the JSON of ``supervisory reproduce lorenz --format json`` and
``supervisory analyze pendulum --format json`` (without their wall-clock times).  Each run is hashed over ``t, x, y, s``, the
intervals and modes, the switch log, the metrics in key order, the status, ``n_steps`` and ``n_rhs``.
Compare digests on one machine only (the last bits of floating point may differ between CPUs).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import subprocess
import sys
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _arr(h, a) -> None:
    a = np.asarray(a)
    if a.dtype.kind in "OUS":  # strings: their text (the bytes of an object array are addresses)
        h.update(str(a.shape).encode() + "\0".join(str(v) for v in a.ravel()).encode())
        return
    a = np.ascontiguousarray(a)
    h.update(str(a.dtype).encode() + str(a.shape).encode())
    h.update(a.tobytes())


def run_digest(r) -> str:
    """SHA-256 of a SimulationResult: samples, log, metrics (key order), status and counters."""
    h = hashlib.sha256()
    for a in (r.t, r.x, r.y, r.s, r.interval):
        _arr(h, a)
    h.update("\0".join(r.mode).encode())
    log = r.switches
    for a in (log.t, log.from_interval, log.to_interval, log.s):
        _arr(h, a)
    h.update("\0".join(log.from_mode + log.to_mode).encode())
    for k in sorted(r.metrics):
        h.update(k.encode() + np.float64(r.metrics[k]).tobytes())
    h.update(r.status.value.encode() + r.message.encode())
    h.update(np.array([r.n_steps, r.n_rhs, r.initial_interval, r.final_interval], np.int64).tobytes())
    return h.hexdigest()


def batch_digest(b) -> str:
    h = hashlib.sha256()
    for k in sorted(b.metrics):
        h.update(k.encode())
        _arr(h, b.metrics[k])
    for name in ("n_switches", "n_steps", "n_rhs", "final_interval", "status"):
        if hasattr(b, name):
            _arr(h, getattr(b, name))
    return h.hexdigest()


def _timeless(v):
    """The JSON without wall-clock times: ``elapsed`` keys dropped, ``13.8 s`` in texts replaced."""
    if isinstance(v, dict):
        return {k: _timeless(x) for k, x in v.items() if k != "elapsed"}
    if isinstance(v, list):
        return [_timeless(x) for x in v]
    if isinstance(v, str):
        return re.sub(r"\b\d+(\.\d+)? s\b", "<time> s", v)
    return v


def _cli_json(args) -> str:
    exe = os.path.join(os.path.dirname(sys.executable), "supervisory")
    p = subprocess.run([exe, *args, "--format", "json"], capture_output=True, text=True, check=True, cwd=ROOT)
    text = json.dumps(_timeless(json.loads(p.stdout)), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def digests(quick: bool = False) -> dict[str, str]:
    import supervisory as sv
    from supervisory.cases import lorenz as L
    from supervisory.cases import pendulum as P

    out: dict[str, str] = {}
    sup = L.lorenz_supervisors(0.99)["supervisory"]
    for dist in (False, True):
        for ic in ("ic7", "ic8"):
            for eng in ("numba", "scipy"):
                r = sv.simulate(L.lorenz_system(dist), sup, L.initial_state(ic), (0.0, 30.0), engine=eng,
                                rtol=L.RTOL, atol=L.ATOL)
                out[f"lorenz {ic} {'disturbed' if dist else 'undisturbed'} {eng}"] = run_digest(r)
    for eng in ("numba", "scipy"):
        r = sv.simulate(P.pendulum_system(True), P.pendulum_supervisors()["hybrid"], P.X0, (0.0, P.T_FINAL),
                        engine=eng, settle_level=P.SETTLE_LEVEL)
        out[f"pendulum hybrid {eng}"] = run_digest(r)
        part = P.pendulum_partition()
        dwell = sv.DwellTimeSupervisor(part, dwell=lambda q, s: 0.05 + 0.01 * q + 0.001 * s)
        r = sv.simulate(P.pendulum_system(True), dwell, P.X0, (0.0, 10.0), engine=eng)
        out[f"pendulum callable dwell {eng}"] = run_digest(r)
    rng = np.random.default_rng(0)
    X = np.tile(L.initial_state("ic7"), (1000, 1))
    X[:, 3:] = rng.uniform(-15.0, 15.0, (1000, 3))
    for w in (1, 2):
        b = sv.simulate_batch(L.lorenz_system(True), sup, X, (0.0, 30.0), engine="numba", workers=w,
                              rtol=L.RTOL, atol=L.ATOL)
        out[f"lorenz batch 1000 workers={w}"] = batch_digest(b)
    with tempfile.TemporaryDirectory() as tmp:
        res = sv.sweep(L.lorenz_system(True), L.lorenz_supervisors(0.99), X[:40], (0.0, 10.0), engine="numba",
                       store=os.path.join(tmp, "s.zarr"), chunk=16, rtol=L.RTOL, atol=L.ATOL)
        ds = res.dataset
        h = hashlib.sha256()
        for name in sorted(ds.data_vars):
            h.update(name.encode())
            _arr(h, ds[name].values)
        out["sweep dataset"] = h.hexdigest()
    if not quick:
        out["cli reproduce lorenz json"] = _cli_json(["reproduce", "lorenz"])
        out["cli analyze pendulum json"] = _cli_json(["analyze", "pendulum"])
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="write the digests to this JSON file")
    ap.add_argument("--compare", help="compare with the digests in this JSON file")
    ap.add_argument("--quick", action="store_true", help="skip the two CLI runs")
    a = ap.parse_args()
    d = digests(a.quick)
    text = json.dumps(d, indent=1, sort_keys=True)
    print(text)
    if a.out:
        with open(a.out, "w") as f:
            f.write(text + "\n")
    if a.compare:
        with open(a.compare) as f:
            ref = json.load(f)
        bad = [k for k in sorted(set(d) | set(ref)) if d.get(k) != ref.get(k)]
        for k in bad:
            print(f"DIFFERS: {k}", file=sys.stderr)
        print(f"{len(d) - len(bad)} of {len(set(d) | set(ref))} digests identical", file=sys.stderr)
        return 1 if bad else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
