"""The paper's case studies, and a registry of them by name.

:data:`CASES` maps a case's name to a :class:`Case`: its system factory, partition and
supervisors, default initial state, entry ratio and dwell time, tolerances and horizon, the
keyword parameters of its factory and the labels of its controllers.  The command line, the
scenarios and the reproductions take a case's names and defaults from here instead of keeping
their own per-case constants; the case modules hold the details (the analysis report reads
the gains and matrices of :mod:`.pendulum` and :mod:`.lorenz` directly):

* ``lorenz``: master–slave synchronization of Lorenz oscillators (Section 5.2), :mod:`.lorenz`;
* ``pendulum``: the hybrid observer of a pendulum, a Lur'e system (Section 5.1), :mod:`.pendulum`.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import Any, Callable, Mapping

from ..errors import ConfigError
from . import lorenz, pendulum

__all__ = ["Case", "CASES", "get_case"]


@dataclass(frozen=True)
class Case:
    """One case study.

    Attributes
    ----------
    name, section
        The registry key and the paper's section.
    module
        The case's module (:mod:`supervisory.cases.lorenz` or ``.pendulum``).
    system
        The factory ``system(disturbed=..., **params) -> SwitchedSystem``.
    params
        The factory's keyword parameters besides ``disturbed``.
    partition, supervisors
        ``partition(entry_ratio)`` and ``supervisors(entry_ratio)`` (name → supervisor), the paper's.
    levels, interval_modes
        The paper's levels Δ and interval modes θ.
    x0
        The default initial state.
    entry_ratio
        The default entry ratio ``r`` (``χ_q = r Δ_{q+1}``; the paper gives no χ).
    dwell
        The default constant dwell time of a dwell-time supervisor (``None``: the case has none).
    t_final, rtol, atol
        The case study's horizon and tolerances.
    labels
        Controller (supervisor) name → label, in the paper's order.
    """

    name: str
    section: str
    module: Any
    system: Callable[..., Any]
    params: tuple[str, ...]
    partition: Callable[..., Any]
    supervisors: Callable[..., dict]
    levels: tuple[float, ...]
    interval_modes: tuple[str, ...]
    x0: tuple[float, ...]
    entry_ratio: float
    dwell: float | None
    t_final: float
    rtol: float
    atol: float
    labels: Mapping[str, str]


def _keywords(factory) -> tuple[str, ...]:
    return tuple(p for p in inspect.signature(factory).parameters if p != "disturbed")


CASES: Mapping[str, Case] = {
    "lorenz": Case(
        name="lorenz", section="Section 5.2", module=lorenz, system=lorenz.lorenz_system,
        params=tuple(lorenz.PARAMS), partition=lorenz.lorenz_partition, supervisors=lorenz.lorenz_supervisors,
        levels=lorenz.LEVELS, interval_modes=lorenz.INTERVAL_MODES,
        x0=tuple(float(v) for v in lorenz.initial_state("ic7")), entry_ratio=lorenz.DEFAULT_ENTRY_RATIO,
        dwell=None, t_final=lorenz.T_FINAL, rtol=lorenz.RTOL, atol=lorenz.ATOL, labels=lorenz.CONTROLLER_LABELS),
    "pendulum": Case(
        name="pendulum", section="Section 5.1", module=pendulum, system=pendulum.pendulum_system,
        params=_keywords(pendulum.pendulum_system), partition=pendulum.pendulum_partition,
        supervisors=pendulum.pendulum_supervisors, levels=pendulum.LEVELS, interval_modes=pendulum.INTERVAL_MODES,
        x0=pendulum.X0, entry_ratio=pendulum.DEFAULT_ENTRY_RATIO, dwell=pendulum.T_MIN,
        t_final=pendulum.T_FINAL, rtol=pendulum.RTOL, atol=pendulum.ATOL,
        labels={name: name for name in ("slow", "median", "fast", "hybrid")}),
}
"""Name → :class:`Case`, in the order the command line lists them."""


def get_case(name: str) -> Case:
    """The case called ``name``; :class:`~supervisory.ConfigError` (field ``case``) for an unknown one."""
    try:
        return CASES[name]
    except (KeyError, TypeError):
        raise ConfigError("case", f"unknown case {name!r}; choose one of {list(CASES)}") from None
