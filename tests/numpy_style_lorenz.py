"""The Lorenz case study's modes written as a numpy user would: ``@njit`` functions that return arrays.

Three forms of the same functions (cases/lorenz.py holds the tuple form):
``literal``: every result one ``np.array([...])`` literal (the engine compiles it as a tuple);
``buffer``: a result array filled entry by entry (allocates on every evaluation; the engine warns).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from supervisory import Mode, SwitchedSystem
from supervisory.cases.lorenz import PARAMS


def lorenz_numpy(form: str = "literal", disturbed: bool = False) -> SwitchedSystem:
    sigma, beta, rho, lam, alpha = (PARAMS[k] for k in ("sigma", "beta", "rho", "lam", "alpha"))
    k_cancel = rho + sigma - 2.0 * math.sqrt((1.0 - lam) * sigma)

    if form == "literal":
        if disturbed:
            @nb.njit
            def disturbance(t):
                return np.array([5.0 * math.sin(0.5 * t), -5.0 * math.cos(0.1 * t), 2.5 * math.sin(t)])
        else:
            @nb.njit
            def disturbance(t):
                return np.array([0.0, 0.0, 0.0])

        @nb.njit
        def output(x):
            return np.array([x[0] - x[3], x[1] - x[4], x[2] - x[5]])

        @nb.njit
        def ctrl_cancel(t, x):
            e1 = x[0] - x[3]
            return np.array([(k_cancel - x[5]) * e1, x[4] * e1])

        @nb.njit
        def ctrl_linear(t, x):
            return np.array([alpha * (x[0] - x[3]), 0.0], dtype=np.float64)

        @nb.njit
        def rhs_cancel(t, x, d):
            e1 = x[0] - x[3]
            return np.array([sigma * (x[1] - x[0]) + d[0],
                             x[0] * (rho - x[2]) - x[1] + d[1],
                             x[0] * x[1] - beta * x[2] + d[2],
                             sigma * (x[4] - x[3]),
                             x[3] * (rho - x[5]) - x[4] + (k_cancel - x[5]) * e1,
                             x[3] * x[4] - beta * x[5] + x[4] * e1])

        @nb.njit
        def rhs_linear(t, x, d):
            return np.array([sigma * (x[1] - x[0]) + d[0],
                             x[0] * (rho - x[2]) - x[1] + d[1],
                             x[0] * x[1] - beta * x[2] + d[2],
                             sigma * (x[4] - x[3]),
                             x[3] * (rho - x[5]) - x[4] + alpha * (x[0] - x[3]),
                             x[3] * x[4] - beta * x[5]])

        @nb.njit
        def rhs_free(t, x, d):
            if x[0] > 1e300:  # two returns, both literals of one length
                return np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
            return np.array([sigma * (x[1] - x[0]) + d[0],
                             x[0] * (rho - x[2]) - x[1] + d[1],
                             x[0] * x[1] - beta * x[2] + d[2],
                             sigma * (x[4] - x[3]),
                             x[3] * (rho - x[5]) - x[4],
                             x[3] * x[4] - beta * x[5]])
    else:
        @nb.njit
        def disturbance(t):
            d = np.empty(3)
            d[0] = 5.0 * math.sin(0.5 * t) if disturbed else 0.0
            d[1] = -5.0 * math.cos(0.1 * t) if disturbed else 0.0
            d[2] = 2.5 * math.sin(t) if disturbed else 0.0
            return d

        @nb.njit
        def output(x):
            y = np.empty(3)
            for i in range(3):
                y[i] = x[i] - x[i + 3]
            return y

        @nb.njit
        def ctrl_cancel(t, x):
            u = np.empty(2)
            e1 = x[0] - x[3]
            u[0] = (k_cancel - x[5]) * e1
            u[1] = x[4] * e1
            return u

        @nb.njit
        def ctrl_linear(t, x):
            u = np.zeros(2)
            u[0] = alpha * (x[0] - x[3])
            return u

        @nb.njit
        def _common(x, d, dx):
            dx[0] = sigma * (x[1] - x[0]) + d[0]
            dx[1] = x[0] * (rho - x[2]) - x[1] + d[1]
            dx[2] = x[0] * x[1] - beta * x[2] + d[2]
            dx[3] = sigma * (x[4] - x[3])

        @nb.njit
        def rhs_cancel(t, x, d):
            dx = np.empty(6)
            _common(x, d, dx)
            e1 = x[0] - x[3]
            dx[4] = x[3] * (rho - x[5]) - x[4] + (k_cancel - x[5]) * e1
            dx[5] = x[3] * x[4] - beta * x[5] + x[4] * e1
            return dx

        @nb.njit
        def rhs_linear(t, x, d):
            dx = np.empty(6)
            _common(x, d, dx)
            dx[4] = x[3] * (rho - x[5]) - x[4] + alpha * (x[0] - x[3])
            dx[5] = x[3] * x[4] - beta * x[5]
            return dx

        @nb.njit
        def rhs_free(t, x, d):
            dx = np.empty(6)
            _common(x, d, dx)
            dx[4] = x[3] * (rho - x[5]) - x[4]
            dx[5] = x[3] * x[4] - beta * x[5]
            return dx

    modes = {
        "cancellation": Mode(rhs_cancel, ctrl_cancel, "cancellation (4)"),
        "linear": Mode(rhs_linear, ctrl_linear, "linear (5)"),
        "no_control": Mode(rhs_free, None, "no control (6)"),
    }
    return SwitchedSystem(modes, output, 6, disturbance)
