"""User functions that numba's disk cache could confuse: the same line, bytecode and closure, other constants/defaults.

numba keys a cached function by its module, qualified name, line, bytecode and closure values; two
lambdas on one line that differ only in a constant (or in a default argument, the ``a=a`` of a loop)
would load each other's machine code.  The engine names each cached copy after a hash of all of it
(engine/numba/sysfn.py, ``_uniquely_named``).  Reference: the closed form ``x(1) = x0 ± 1``.
"""

from __future__ import annotations

import pytest

import supervisory as sv


def test_two_lambdas_on_one_line_differing_in_a_constant():
    modes = {"up": sv.Mode(lambda t, x, d: (1.0,)), "down": sv.Mode(lambda t, x, d: (-1.0,))}
    system = sv.SwitchedSystem(modes=modes, output=lambda x: (x[0],), n_state=1)
    for name, want in (("up", 2.0), ("down", 0.0), ("up", 2.0)):
        r = sv.simulate(system, sv.FixedMode(name), [1.0], (0.0, 1.0), engine="numba", t_eval=[1.0])
        assert r.x[0, 0] == pytest.approx(want, abs=1e-12), name
