"""Helpers of the export tests: compile an exported supervisor with a batch driver, load it with ctypes,
and the library's own decision sequence (``engine/sampling``: ``plan``, ``measured``, ``Decider``)."""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import numpy as np

from supervisory.engine import sampling

CC = shutil.which("cc")
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]

DRIVER = r"""
#include "sup.h"
/* run n sequences of len samples: Y[(i*len + k)*p + j], decisions into modes / intervals */
int sup_run_batch(int n, int len, const double *t, const double *Y, int *modes, int *intervals)
{
    int i, k;
    for (i = 0; i < n; i++) {
        sup_state st = {0};
        for (k = 0; k < len; k++) {
            const double *y = Y + ((long)i * len + k) * SUP_N_OUTPUTS;
            int m = (k == 0) ? sup_init(&st, t[k], y) : sup_step(&st, t[k], y);
            modes[(long)i * len + k] = m;
            intervals[(long)i * len + k] = sup_interval(&st);
        }
    }
    return 0;
}
"""


class State(ctypes.Structure):
    _fields_ = [("q", ctypes.c_int32), ("started", ctypes.c_int32), ("dwell_until", ctypes.c_double),
                ("s", ctypes.c_double)]


def compile_lib(directory: Path, extra=()) -> ctypes.CDLL:
    """Compile ``directory/sup.c`` (strict flags) with the batch driver into a shared library and load it."""
    (directory / "driver.c").write_text(DRIVER)
    so = directory / "libsup.so"
    cmd = [CC, *STRICT, "-O2", "-ffp-contract=off", "-fPIC", "-shared", *extra, "-o", str(so),
           str(directory / "sup.c"), str(directory / "driver.c"), "-lm"]
    p = subprocess.run(cmd, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    lib = ctypes.CDLL(str(so))
    dp = ctypes.POINTER(ctypes.c_double)
    sp = ctypes.POINTER(State)
    for f, res, args in (("sup_init", ctypes.c_int, [sp, ctypes.c_double, dp]),
                         ("sup_step", ctypes.c_int, [sp, ctypes.c_double, dp]),
                         ("sup_init_s", ctypes.c_int, [sp, ctypes.c_double, ctypes.c_double]),
                         ("sup_step_s", ctypes.c_int, [sp, ctypes.c_double, ctypes.c_double]),
                         ("sup_measure", ctypes.c_double, [dp]),
                         ("sup_interval", ctypes.c_int, [sp]),
                         ("sup_mode_name", ctypes.c_char_p, [ctypes.c_int]),
                         ("sup_mode_of_interval", ctypes.c_int, [ctypes.c_int]),
                         ("sup_level", ctypes.c_double, [ctypes.c_int]),
                         ("sup_entry", ctypes.c_double, [ctypes.c_int]),
                         ("sup_dwell", ctypes.c_double, [ctypes.c_int, ctypes.c_double]),
                         ("sup_run_batch", ctypes.c_int, [ctypes.c_int, ctypes.c_int, dp, dp,
                                                          ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_int)])):
        fn = getattr(lib, f)
        fn.restype, fn.argtypes = res, args
    return lib


def dptr(a: np.ndarray):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def c_decisions(lib, t: np.ndarray, Y: np.ndarray):
    """``(modes, intervals)`` of shape ``(n, len)`` from the C for ``Y`` of shape ``(n, len, p)``."""
    n, L, _ = Y.shape
    Y = np.ascontiguousarray(Y, dtype=float)
    t = np.ascontiguousarray(t, dtype=float)
    modes = np.zeros((n, L), dtype=np.intc)
    ints = np.zeros((n, L), dtype=np.intc)
    lib.sup_run_batch(n, L, dptr(t), dptr(Y), modes.ctypes.data_as(ctypes.POINTER(ctypes.c_int)),
                      ints.ctypes.data_as(ctypes.POINTER(ctypes.c_int)))
    return modes, ints


def library_dwell_of(sup, spec):
    """The scipy engine's ``dwell_of`` (engine/scipy_engine.py) without its error wrapping."""
    def dwell_of(k, s):
        if spec.dwell_fn is not None:
            return sup.dwell_time(k, s)
        return float(spec.dwell[k])
    return dwell_of


def library_plan(sup, spec, t0: float, L: int, p: int):
    """The library's plan of ``L`` samples from ``t0`` (the noise, if any, is the caller's: none here)."""
    pl = sampling.plan(sup, spec, t0, t0 + sup.offset + (L - 0.5) * sup.period, p, None)
    assert pl.times.shape[0] == L and pl.noise is None
    return pl


def py_decisions(sup, spec, pl, Y: np.ndarray):
    """``(modes, intervals)`` the library decides (``measured`` then ``Decider.first``/``decide``)."""
    n, L, _ = Y.shape
    modes = np.zeros((n, L), dtype=np.intc)
    ints = np.zeros((n, L), dtype=np.intc)
    dwell_of = library_dwell_of(sup, spec)
    times = [float(v) for v in pl.times]
    mi = spec.mode_index
    for i in range(n):
        d = sampling.Decider(spec, dwell_of)
        for k in range(L):
            s = sampling.measured(pl, k, Y[i, k])
            q = d.first(times[k], s) if k == 0 else d.decide(times[k], s)
            ints[i, k] = q
            modes[i, k] = mi[q]
    return modes, ints
