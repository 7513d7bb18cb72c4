"""numba's BLAS probe answered without importing scipy.linalg (engine/numba/blas_probe.py).

Each check runs in a new interpreter: the shortcut only acts before numba's array library is imported.
"""

import json
import subprocess
import sys

import pytest

_CHILD = r"""
import json, sys
import numpy as np
import supervisory.engine.numba  # the engine: its import runs numba's BLAS probe
from supervisory.engine.numba.primitives import BLAS_SHORTCUT
out = {"shortcut": BLAS_SHORTCUT, "after_engine": sorted(m for m in ("scipy.linalg", "scipy.linalg.cython_blas") if m in sys.modules)}
from supervisory.cases import lorenz as L
import supervisory as sv
r = sv.simulate(L.lorenz_system(False), L.lorenz_supervisors(0.99)["supervisory"], L.initial_state("ic7"), (0.0, 1.0),
                engine="numba")
out["after_run"] = sorted(m for m in ("scipy.linalg", "scipy.linalg.cython_blas") if m in sys.modules)
out["run"] = r.status.value
import numba.np.arraymath as arraymath
out["have_blas"] = bool(arraymath._HAVE_BLAS)
import numba

@numba.njit
def matvec(a, b):
    return np.dot(a, b)  # a BLAS call at run time (numba imports scipy.linalg.cython_blas by name)

a = np.arange(9.0).reshape(3, 3)
out["dot"] = matvec(a, np.array([1.0, -2.0, 0.5])).tolist()
import scipy.linalg.cython_blas
import scipy.linalg
out["attribute"] = scipy.linalg.cython_blas is sys.modules["scipy.linalg.cython_blas"]
out["capi"] = "dgemm" in scipy.linalg.cython_blas.__pyx_capi__
out["solve"] = scipy.linalg.solve(a + np.eye(3) * 10, np.ones(3)).tolist()
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def child():
    done = subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_the_engine_import_does_not_import_scipy_linalg(child):
    assert child["after_engine"] == []


def test_a_numba_run_does_not_import_scipy_linalg(child):
    assert child["run"] == "completed"
    assert child["after_run"] == []


def test_numba_still_finds_a_blas(child):
    assert child["have_blas"] is True
    a = [[0.0, 1.0, 2.0], [3.0, 4.0, 5.0], [6.0, 7.0, 8.0]]
    expect = [sum(r[j] * v for j, v in enumerate([1.0, -2.0, 0.5])) for r in a]
    assert child["dot"] == pytest.approx(expect, abs=1e-14)


def test_scipy_linalg_imports_as_usual_afterwards(child):
    assert child["attribute"] is True and child["capi"] is True
    assert len(child["solve"]) == 3


def test_nothing_is_done_once_scipy_linalg_is_imported():
    code = ("import sys, scipy.linalg; import supervisory.engine.numba.primitives as p; "
            "print(p.BLAS_SHORTCUT, 'scipy.linalg.cython_blas' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split() == ["False", "True"]


def test_the_shortcut_is_taken_in_a_fresh_process(child):
    assert child["shortcut"] is True
