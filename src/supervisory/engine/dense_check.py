"""Is a step's dense output consistent with the step?  The rule shared by every engine.

DOP853 forms its 7th-order dense output from the 13 stages of the step (the ones the
error estimate saw: ``K[0..12]``, ``K[12]`` the derivative at the step's end) and 3
*extra* stages (``K[13..15]``, at ``c = 0.1, 0.2, 7/9``) that no error estimate ever
checks.  A feature of the right-hand side narrower than the step (a pulse of the
disturbance) that falls between the main stages but on an extra stage leaves the step
accepted and its interpolant wild: x swinging by hundreds inside a step whose ends
are both right, guards "crossed" before the feature, integrals of ``|y|²`` running
backwards.  So the engines use a dense output only when its extra stages pass this
test; otherwise the step is rejected and retried with half the step size (see
docs/numerics.md, "Dense output consistency").

The test, per component ``i`` of the augmented state::

    lo_i = min_j K[j, i],   hi_i = max_j K[j, i]      over the main stages j = 0..12
    w_i  = ENVELOPE * ((hi_i - lo_i) + sc_i / |h|),   sc_i = atol_i + rtol * max(|y_old_i|, |y_new_i|)
    consistent  <=>  lo_i - w_i <= K[s, i] <= hi_i + w_i   for the extra stages s = 13..15

The extra stages sit inside the step, among the main stages' times; on a smooth flow their
derivatives lie inside the main stages' envelope or just outside it (measured: at most
0.65 of its width on non-stiff flows at rtol 1e-2..1e-12, at most 10 on stiff ones at the
explicit method's stability limit).  ``ENVELOPE = 32`` leaves a margin of 3 over the
worst of these; ``sc_i / |h|`` is the derivative that moves a component by its
tolerance over the step (a floor for flat stretches where the envelope is empty).
A rejection is always safe: it only costs a smaller step, which the error control then
governs as any other.  NaN fails the test.

Written in the subset of Python that numba compiles (the numba engine compiles this very
function); :func:`dense_consistent_np` is the same test on numpy arrays for the scipy
engine (tests/test_dense_check.py checks that the two agree).
"""

from __future__ import annotations

import numpy as np

ENVELOPE = 32.0
"""Width of the admitted band around the main stages' derivatives, in units of their spread."""

N_MAIN_DOP853 = 13
"""DOP853's stages seen by its error estimate (``K[0..12]``); ``K[13..15]`` are the extra ones."""


def dense_consistent(K, n_main, n_all, h, y_old, y_new, atol, rtol, ncomp):
    """Whether the extra stages ``K[n_main:n_all]`` lie in the envelope of ``K[:n_main]`` (components ``< ncomp``).

    ``atol`` has one entry per component, ``rtol`` is a number.  Branch-free inner loops on scalars
    (measured: ~22 ns for DOP853 on 9 components, against ~85 ns with early exits or scratch arrays).
    """
    ah = abs(h)
    n_out = 0
    for i in range(ncomp):
        lo = K[0, i]
        hi = lo
        for j in range(1, n_main):
            v = K[j, i]
            lo = v if v < lo else lo
            hi = v if v > hi else hi
        a = abs(y_old[i])
        b = abs(y_new[i])
        sc = atol[i] + rtol * (a if a > b else b)
        w = ENVELOPE * ((hi - lo) + sc / ah)
        lo = lo - w
        hi = hi + w
        for s in range(n_main, n_all):
            v = K[s, i]
            n_out += 0 if (v >= lo and v <= hi) else 1
    return n_out == 0


def dense_consistent_np(K, n_main, h, y_old, y_new, atol, rtol) -> bool:
    """:func:`dense_consistent` on numpy arrays (all rows of ``K`` after ``n_main`` are extra stages)."""
    main = K[:n_main]
    lo = main.min(axis=0)
    hi = main.max(axis=0)
    sc = atol + rtol * np.maximum(np.abs(y_old), np.abs(y_new))
    w = ENVELOPE * ((hi - lo) + sc / abs(h))
    extra = K[n_main:]
    return bool(np.all((extra >= lo - w) & (extra <= hi + w)))
