"""Master–slave synchronization of Lorenz oscillators (Section 5.2 of the paper).

State ``x = (x1, y1, z1, x2, y2, z2)`` (master, then slave), output the
synchronization error ``e = (x1 - x2, y1 - y2, z1 - z2)``, control
``u = (u1, u2)`` acting on the slave's second and third equations, disturbance
``d`` (eq. 9) acting on the master only.

Modes: ``cancellation`` (eq. 4), ``linear`` (eq. 5), ``no_control`` (eq. 6).  The two
controlled modes keep their plant (the free dynamics with ``u`` added to the slave's second
and third equations), so a sampled supervisor can hold their control (docs/sampled.md);
``no_control`` has nothing to hold.
The paper's supervisor is the hysteresis supervisor on ``Δ = (0.1, 1, 5)`` with
``θ = (no_control, linear, cancellation, no_control)``; the paper does not give
the entry levels χ, so they are a parameter here (an entry ratio ``r`` with
``χ_q = r·Δ_{q+1}``).

All functions here are plain numpy code that numba compiles, so the same
system runs on both engines.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError
from ..core.partition import Partition
from ..core.supervisors import FixedMode, HysteresisSupervisor
from ..core.system import Mode, SwitchedSystem

__all__ = [
    "PARAMS",
    "LEVELS",
    "INTERVAL_MODES",
    "IC7",
    "IC8",
    "DEFAULT_ENTRY_RATIO",
    "lorenz_system",
    "lorenz_partition",
    "lorenz_supervisors",
    "initial_state",
    "RTOL",
    "ATOL",
    "T_FINAL",
    "MASTER0",
    "CONTROLLER_LABELS",
]

PARAMS = dict(sigma=10.0, beta=8.0 / 3.0, rho=28.0, lam=0.1, alpha=28.0)
LEVELS = (0.1, 1.0, 5.0)
INTERVAL_MODES = ("no_control", "linear", "cancellation", "no_control")
MASTER0 = (0.1, 0.0, 0.0)
IC7 = (-1.0, 1.0, -1.0)  # slave (x2, y2, z2) of eq. (7)
IC8 = (-10.0, 10.0, -10.0)  # slave of eq. (8)
#: Default entry ratio χ_q = r Δ_{q+1}.  The paper does not give χ.  Ratios of 0.9
#: and below contradict its Table 2 (ic8: J_e = 279 instead of 34.4); 0.95–0.999 all
#: reproduce the tables within 10 %; 0.99 is the closest to the paper (mean |deviation|
#: of the supervisory rows, ensemble medians) and the ratio of the benchmarks
#: (``supervisory bench``); see ``supervisory reproduce lorenz --entry-sweep`` and docs/lorenz.md.
DEFAULT_ENTRY_RATIO = 0.99
T_FINAL = 30.0
#: Default tolerances of the case study: the disturbed runs amplify errors by
#: about e^24 over T = 30 and the supervisor chatters near Δ_1, so they are tight.
RTOL = 1e-12
ATOL = 1e-14
#: The controllers of Tables 1–2 in the paper's order, with the equations that define them.
CONTROLLER_LABELS = {"cancellation": "cancellation (4)", "linear": "linear (5)", "no_control": "no control (6)",
                     "supervisory": "supervisory"}


def initial_state(ic: str = "ic7") -> np.ndarray:
    """Initial state (master, slave) for ``"ic7"`` (eq. 7) or ``"ic8"`` (eq. 8)."""
    slave = {"ic7": IC7, "ic8": IC8}[ic]
    return np.array([*MASTER0, *slave], dtype=float)


def _make_functions(sigma, beta, rho, lam, alpha, disturbed):
    k_cancel = rho + sigma - 2.0 * math.sqrt((1.0 - lam) * sigma)

    # The functions return tuples: the numba engine then needs no heap allocation per
    # evaluation (the scipy engine takes tuples as well); each is written out in full
    # (no helper calls) so that numba compiles it as it is.
    if disturbed:
        def disturbance(t):
            return (5.0 * math.sin(0.5 * t), -5.0 * math.cos(0.1 * t), 2.5 * math.sin(t))
    else:
        def disturbance(t):  # d ≡ 0 without evaluating the sines
            return (0.0, 0.0, 0.0)

    def output(x):
        return (x[0] - x[3], x[1] - x[4], x[2] - x[5])

    def ctrl_cancel(t, x):
        e1 = x[0] - x[3]
        return ((k_cancel - x[5]) * e1, x[4] * e1)

    def ctrl_linear(t, x):
        return (alpha * (x[0] - x[3]), 0.0)

    def rhs_cancel(t, x, d):
        e1 = x[0] - x[3]
        return (sigma * (x[1] - x[0]) + d[0],
                x[0] * (rho - x[2]) - x[1] + d[1],
                x[0] * x[1] - beta * x[2] + d[2],
                sigma * (x[4] - x[3]),
                x[3] * (rho - x[5]) - x[4] + (k_cancel - x[5]) * e1,
                x[3] * x[4] - beta * x[5] + x[4] * e1)

    def rhs_linear(t, x, d):
        return (sigma * (x[1] - x[0]) + d[0],
                x[0] * (rho - x[2]) - x[1] + d[1],
                x[0] * x[1] - beta * x[2] + d[2],
                sigma * (x[4] - x[3]),
                x[3] * (rho - x[5]) - x[4] + alpha * (x[0] - x[3]),
                x[3] * x[4] - beta * x[5])

    # the free master–slave dynamics with the control u = (u1, u2) on the slave's 2nd and 3rd
    # equations: rhs_cancel / rhs_linear are plant(t, x, control(t, x), d), term for term and in
    # the same order, so that held control (docs/sampled.md) drives the very same plant
    def plant(t, x, u, d):
        return (sigma * (x[1] - x[0]) + d[0],
                x[0] * (rho - x[2]) - x[1] + d[1],
                x[0] * x[1] - beta * x[2] + d[2],
                sigma * (x[4] - x[3]),
                x[3] * (rho - x[5]) - x[4] + u[0],
                x[3] * x[4] - beta * x[5] + u[1])

    def rhs_free(t, x, d):
        return (sigma * (x[1] - x[0]) + d[0],
                x[0] * (rho - x[2]) - x[1] + d[1],
                x[0] * x[1] - beta * x[2] + d[2],
                sigma * (x[4] - x[3]),
                x[3] * (rho - x[5]) - x[4],
                x[3] * x[4] - beta * x[5])

    return dict(
        disturbance=disturbance, output=output, ctrl_cancel=ctrl_cancel, ctrl_linear=ctrl_linear,
        rhs_cancel=rhs_cancel, rhs_linear=rhs_linear, rhs_free=rhs_free, plant=plant,
    )


def lorenz_system(disturbed: bool = False, **params) -> SwitchedSystem:
    """The master–slave Lorenz system with its three closed loops.

    Parameters
    ----------
    disturbed
        Apply the disturbance (9) to the master.
    **params
        Override ``sigma, beta, rho, lam, alpha`` (defaults: the paper's).
    """
    for k, v in params.items():
        if k not in PARAMS:
            raise ConfigError(k, f"unknown Lorenz parameter; the parameters are {sorted(PARAMS)}")
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                or not -1e308 < v < 1e308:
            raise ConfigError(k, f"must be a finite number below 1e308 in magnitude, got {repr(v)[:40]}")
    p = {**PARAMS, **params}
    if not p["sigma"] > 0.0:
        raise ConfigError("sigma", f"must be > 0 (the cancellation gain (4) uses sqrt((1 - lam) sigma)), got "
                                   f"{p['sigma']!r}")
    if not p["lam"] <= 1.0:
        raise ConfigError("lam", f"must be <= 1 (the cancellation gain (4) uses sqrt((1 - lam) sigma)), got "
                                 f"{p['lam']!r}")
    f = _make_functions(p["sigma"], p["beta"], p["rho"], p["lam"], p["alpha"], disturbed)
    modes = {
        "cancellation": Mode(f["rhs_cancel"], f["ctrl_cancel"], "cancellation (4)", plant=f["plant"]),
        "linear": Mode(f["rhs_linear"], f["ctrl_linear"], "linear (5)", plant=f["plant"]),
        "no_control": Mode(f["rhs_free"], None, "no control (6)"),
    }
    return SwitchedSystem(modes, f["output"], 6, f["disturbance"], params={**p, "disturbed": disturbed})


def lorenz_partition(entry_ratio: float = DEFAULT_ENTRY_RATIO) -> Partition:
    """The paper's partition ``Δ = (0.1, 1, 5)``, ``θ = (no_control, linear, cancellation, no_control)``."""
    return Partition(LEVELS, INTERVAL_MODES, entry=entry_ratio)


def lorenz_supervisors(entry_ratio: float = DEFAULT_ENTRY_RATIO) -> dict:
    """The four controllers of Tables 1–2: three fixed modes and the hysteresis supervisor."""
    return {
        "cancellation": FixedMode("cancellation"),
        "linear": FixedMode("linear"),
        "no_control": FixedMode("no_control"),
        "supervisory": HysteresisSupervisor(lorenz_partition(entry_ratio)),
    }
