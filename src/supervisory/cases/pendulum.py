"""Hybrid observer for a lossless pendulum (Section 5.1 of the paper, a Lur'e system).

Plant ``x1' = x2, x2' = -ω² sin(x1) + d``, measured ``y = x1``; observer
``z1' = z2 + k1 (x1 - z1)``, ``z2' = -ω² sin(x1) + k2 (x1 - z1)``.  The state is
``(x1, x2, z1, z2)`` and the supervisor watches the estimation error
``e = (x1 - z1, x2 - z2)``, whose dynamics ``e' = G e + B d`` with
``G = [[-k1, 1], [-k2, 0]]`` is linear (the nonlinearity is known and cancels).

Gains by pole placement: ``k1 = λ1 + λ2``, ``k2 = λ1 λ2`` with double poles at
``-1`` (slow, K = [2, 1]), ``-3`` (median, K = [6, 9]) and ``-5`` (fast,
K = [10, 25]).  The paper's supervisor is the dwell-time supervisor (eq. 3) on
``Δ = (0.1, 2, 5)`` with ``θ = (median, fast, median, slow)`` and a constant
dwell ``T_min = 0.01``; the disturbance is ``d = 0.05 sin(0.3 t)``.

The paper gives neither the initial condition nor the entry levels χ: we use
``x(0) = (0.5, 0)``, ``z(0) = (-5, -1.5)`` (so ``e(0) = (5.5, 1.5)``,
``|e(0)| = 5.70 > 5``: the fast observer peaks at ``|e| = 9.0`` from there) and an
entry ratio of 0.9 (``χ_q = 0.9 Δ_{q+1}``); both are parameters.  See
docs/pendulum.md for how the outcome depends on the direction of ``e(0)``.

Each mode keeps its plant ``(x2, -ω² sin x1 + d, z2 + u1, -ω² sin x1 + u2)`` with the output
injection ``u = K (y - C z)`` as its input: a sampled supervisor with ``hold_control=True``
samples and holds the injection (a digital observer's correction), docs/sampled.md.
"""

from __future__ import annotations

import math

import numpy as np

from ..core.partition import Partition
from ..core.supervisors import DwellTimeSupervisor, FixedMode
from ..core.system import Mode, SwitchedSystem

__all__ = [
    "GAINS",
    "POLES",
    "LEVELS",
    "INTERVAL_MODES",
    "T_MIN",
    "X0",
    "DEFAULT_ENTRY_RATIO",
    "pendulum_system",
    "pendulum_partition",
    "pendulum_supervisors",
    "error_matrix",
    "T_FINAL",
    "SETTLE_LEVEL",
    "RTOL",
    "ATOL",
]

POLES = {"slow": (1.0, 1.0), "median": (3.0, 3.0), "fast": (5.0, 5.0)}
GAINS = {name: (l1 + l2, l1 * l2) for name, (l1, l2) in POLES.items()}
LEVELS = (0.1, 2.0, 5.0)
INTERVAL_MODES = ("median", "fast", "median", "slow")
T_MIN = 0.01
X0 = (0.5, 0.0, -5.0, -1.5)
DEFAULT_ENTRY_RATIO = 0.9
T_FINAL = 20.0
SETTLE_LEVEL = 0.05
#: Default tolerances of the case study.
RTOL = 1e-10
ATOL = 1e-12


def error_matrix(k1: float, k2: float) -> np.ndarray:
    """``G = A - K C`` of the error dynamics ``e' = G e + B d``."""
    return np.array([[-k1, 1.0], [-k2, 0.0]])


def _observer_rhs(k1, k2, omega2):
    # tuples: no allocation per evaluation on the numba engine (docs/engines.md)
    def rhs(t, x, d):
        e1 = x[0] - x[2]
        return (x[1],
                -omega2 * math.sin(x[0]) + d[0],
                x[3] + k1 * e1,
                -omega2 * math.sin(x[0]) + k2 * e1)

    return rhs


def _observer_plant(omega2):
    # pendulum and observer driven by the injection u = (u1, u2): the observer's rhs is
    # plant(t, x, control(t, x), d) term for term.  Under held control (docs/sampled.md) the
    # injection is sampled and held (a digital observer's correction); the pendulum and the
    # observer's prediction run continuously.  (A tuple: no allocation per evaluation on the numba
    # engine; the same arithmetic as the rhs, element for element.)
    def plant(t, x, u, d):
        return (x[1],
                -omega2 * math.sin(x[0]) + d[0],
                x[3] + u[0],
                -omega2 * math.sin(x[0]) + u[1])

    return plant


def _observer_control(k1, k2):
    # the observer's "control effort": the output injection K (y - C z)
    def control(t, x):
        e1 = x[0] - x[2]
        return (k1 * e1, k2 * e1)

    return control


def pendulum_system(disturbed: bool = True, omega: float = 1.0, amplitude: float = 0.05,
                    frequency: float = 0.3) -> SwitchedSystem:
    """Pendulum and observer with the three gains as modes ``slow``, ``median``, ``fast``."""
    omega2 = float(omega) ** 2
    amp = float(amplitude) if disturbed else 0.0
    w = float(frequency)

    def disturbance(t):
        return (amp * math.sin(w * t),)

    def output(x):
        return (x[0] - x[2], x[1] - x[3])

    plant = _observer_plant(omega2)
    modes = {
        name: Mode(_observer_rhs(k1, k2, omega2), _observer_control(k1, k2), f"{name} K=[{k1:g}, {k2:g}]",
                   plant=plant)
        for name, (k1, k2) in GAINS.items()
    }
    return SwitchedSystem(modes, output, 4, disturbance,
                          params=dict(omega=omega, amplitude=amp, frequency=w, disturbed=disturbed))


def pendulum_partition(entry_ratio: float = DEFAULT_ENTRY_RATIO) -> Partition:
    """The paper's partition ``Δ = (0.1, 2, 5)``, ``θ = (median, fast, median, slow)``."""
    return Partition(LEVELS, INTERVAL_MODES, entry=entry_ratio)


def pendulum_supervisors(entry_ratio: float = DEFAULT_ENTRY_RATIO, dwell: float = T_MIN) -> dict:
    """The three fixed observers and the hybrid (dwell-time) observer."""
    return {
        "slow": FixedMode("slow"),
        "median": FixedMode("median"),
        "fast": FixedMode("fast"),
        "hybrid": DwellTimeSupervisor(pendulum_partition(entry_ratio), dwell),
    }
