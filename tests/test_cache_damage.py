"""A damaged entry of numba's disk cache is compiled again, not a permanent error (engine/numba/cache_guard.py).

numba unpickles its cache index and data files unguarded; a truncated file used to make every later compile
of that function fail (for the engine: "numba cannot combine the system's functions ... use engine='scipy'",
in every process, until the file was deleted).  Here a system's cached functions and its direct ``sysfn``
are damaged on disk (indexes cut to 20 bytes, data files to half), and the same system built again in this
process (new dispatchers, so they read the disk cache) must give the first run's numbers to the last bit.
"""

from __future__ import annotations

import glob
import logging
import os
import time


import supervisory as sv
from supervisory.cases import lorenz as L
from supervisory.engine.numba import sysfn as S
from supervisory.engine.problem import prepare

TOL = {"rtol": 1e-9, "atol": 1e-12}


def _files(disp):
    index = disp._cache._cache_file._index_path
    return [index] if os.path.isfile(index) else [], glob.glob(index[:-len(".nbi")] + ".*.nbc")


def _cut(path, size):
    with open(path, "rb") as fh:
        data = fh.read()
    with open(path, "wb") as fh:
        fh.write(data[:size(len(data))])


def test_damaged_cache_files_are_compiled_again(caplog):
    rho = 20.0 + (time.time_ns() % 10 ** 9) * 1e-9  # (a system no earlier session has cached)
    sup = L.lorenz_supervisors(0.99)["supervisory"]
    x0 = L.initial_state("ic7")
    first = L.lorenz_system(False, rho=rho)
    r1 = sv.simulate(first, sup, x0, (0.0, 3.0), engine="numba", **TOL)
    sv.simulate(first, sup, x0, (0.0, 3.0), engine="numba", **TOL)  # (its direct sysfn, cached too)
    obj = S._system_of(prepare(first, sup, x0, (0.0, 3.0), dict(TOL), engine="numba", method="DOP853"), False)
    assert obj.direct is not None
    indexes, data = [], []
    for disp in [obj.direct, *obj.callees]:
        i, d = _files(disp)
        indexes += i
        data += d
    assert len(indexes) >= 4 and data  # (the user's functions and the direct sysfn are cached on disk)
    for path in indexes[::2]:
        _cut(path, lambda n: 20)
    for path in data[1::2]:
        _cut(path, lambda n: n // 2)
    again = L.lorenz_system(False, rho=rho)  # the same functions, new dispatchers: they read the disk cache
    with caplog.at_level(logging.WARNING, logger="supervisory"):
        r2 = sv.simulate(again, sup, x0, (0.0, 3.0), engine="numba", **TOL)
    assert r2.status == r1.status == sv.Status.COMPLETED
    assert r2.x.tobytes() == r1.x.tobytes() and r2.switches.t.tobytes() == r1.switches.t.tobytes()
    assert r2.metrics == r1.metrics
    assert any("damaged numba cache entry" in rec.getMessage() for rec in caplog.records)
    # and the entries were written afresh: a third build reads them without a word
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="supervisory"):
        r3 = sv.simulate(L.lorenz_system(False, rho=rho), sup, x0, (0.0, 3.0), engine="numba", **TOL)
    assert r3.x.tobytes() == r1.x.tobytes()
    assert not any("damaged" in rec.getMessage() for rec in caplog.records)


def test_the_guard_is_on_numbas_cache_classes():
    from numba.core import caching

    assert getattr(caching.IndexDataCacheFile._load_index, "_supervisory_guard", False)
    assert getattr(caching.Cache._load_overload, "_supervisory_guard", False)
