"""Small systems with closed-form trajectories for the reliability tests.

Every function here is written in the subset of Python that numba compiles
(numpy arrays in and out, float constants captured from the factory), so the
same systems run on every engine.  Reference values in the tests come from
the closed forms stated next to each system, never from the code under test.
"""

from __future__ import annotations

import numpy as np

import supervisory as sv


def linear(a: float):
    """``x' = a x`` (componentwise)."""

    def rhs(t, x, d):
        return a * x

    return rhs


def constant(c: float):
    """``x' = c`` (scalar): ``x(t) = x0 + c (t - t0)``."""

    def rhs(t, x, d):
        return np.array([c])

    return rhs


def identity(x):
    return x.copy()


def first(x):
    return np.array([x[0]])


def scalar_linear_system(rates: dict[str, float], disturbance=None) -> sv.SwitchedSystem:
    """Scalar modes ``x' = a_i x`` with ``y = x``: ``x(t) = x_j e^{a (t - t_j)}``."""
    return sv.SwitchedSystem({k: sv.Mode(linear(a)) for k, a in rates.items()}, output=identity, n_state=1,
                             disturbance=disturbance)


def same_flow_system(rhs, output, names=("a", "b", "c"), n_state=1) -> sv.SwitchedSystem:
    """Every mode has the same right-hand side: the trajectory does not depend on the switches."""
    return sv.SwitchedSystem({k: sv.Mode(rhs) for k in names}, output=output, n_state=n_state)


def strictly_increasing(a) -> bool:
    a = np.asarray(a, float)
    return bool(np.all(np.diff(a) > 0))
