"""The paper's published numbers, and how ours are compared with them.

:func:`load_paper_tables` reads Tables 1–2 of Section 5.2 (packaged as
``supervisory/data/paper_tables.json``); the constants name their layout (tables,
controllers, functionals, initial conditions) and which rows can only be compared in
magnitude (:data:`CHAOTIC`) or are sensitive to perturbations (:data:`SWITCHING`);
:func:`relative_deviation` and :func:`within_paper` are the comparison rule, and a
:class:`Cell` is one compared cell of a table; :func:`check_names` checks a caller's table, controller or
initial-condition names against them.  :mod:`supervisory.paper.reproduce` runs the
simulations and fills the cells.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources
from typing import Any, Mapping

from ..errors import ConfigError

__all__ = [
    "check_names",
    "TABLES",
    "CONTROLLERS",
    "FUNCTIONALS",
    "ICS",
    "CHAOTIC",
    "SWITCHING",
    "load_paper_tables",
    "relative_deviation",
    "within_paper",
    "Cell",
]

#: JSON key → disturbed? (Table 1: no disturbance; Table 2: disturbance (9)).
TABLES: Mapping[str, bool] = {"table1_no_disturbance": False, "table2_disturbance_eq9": True}
CONTROLLERS = ("cancellation", "linear", "no_control", "supervisory")
FUNCTIONALS = ("J_e", "J_a", "J_u")
ICS = ("ic7", "ic8")
#: Rows whose values come from chaotic trajectories: only their magnitude can be compared.
CHAOTIC = frozenset({"no_control"})
#: Rows whose event times sit on thresholds: small perturbations move switches (sensitive cells).
SWITCHING = frozenset({"supervisory"})

def check_names(values, allowed, field: str, what: str) -> None:
    """``ConfigError`` naming ``field[i]`` for the first of ``values`` that is not in ``allowed``."""
    for i, v in enumerate(values):
        if v not in allowed:
            raise ConfigError(f"{field}[{i}]", f"unknown {what} {v!r}; choose from {list(allowed)}")


# ----------------------------------------------------------------------------- the comparison


def load_paper_tables() -> dict[str, Any]:
    """The paper's Tables 1–2, from the packaged ``supervisory/data/paper_tables.json``.

    (tests/test_paper_tables.py checks that the packaged copy is the shared reference.)
    """
    text = resources.files("supervisory").joinpath("data/paper_tables.json").read_text(encoding="utf-8")
    return json.loads(text)


def relative_deviation(ours: float, paper: float) -> float | None:
    """``(ours - paper) / |paper|``, or ``None`` when the paper's value is 0."""
    if paper == 0.0:
        return None
    return (float(ours) - float(paper)) / abs(float(paper))


def within_paper(ours: float, paper: float, rel: float = 0.10, zero_abs: float = 5e-4) -> bool:
    """Whether ``ours`` agrees with the paper's value.

    Within ``rel`` relative; a paper value of 0 (printed with three decimals)
    is matched when ``|ours| <= zero_abs`` (it would print as 0.000).
    """
    if paper == 0.0:
        return abs(float(ours)) <= zero_abs
    return abs(float(ours) - float(paper)) <= rel * abs(float(paper))


@dataclass(frozen=True)
class Cell:
    """One cell of Table 1 or 2.

    Attributes
    ----------
    table, controller, functional, ic
        Where the cell is (``table`` is a JSON key of ``paper_tables.json``).
    ours, paper
        Our value and the paper's.
    deviation
        ``(ours - paper)/|paper|``; ``None`` when the paper prints 0.
    chaotic
        The run is chaotic (no-control rows): only the magnitude is comparable.
    sensitive
        The value depends strongly on small perturbations (switching rows, or a
        measured change above the convergence threshold).
    change
        Relative change at tighter tolerances (``None`` unless measured).
    nominal
        For a cell computed from an ensemble: the value of the run from the
        paper's initial state itself (``ours`` is then the ensemble median).
    band
        For an ensemble cell: the 10 % and 90 % quantiles over the ensemble.
    spread
        For an ensemble cell: ``(max - min)/|median|`` over the ensemble — how
        much ulp-level perturbations of the initial state move the value.
    """

    table: str
    controller: str
    functional: str
    ic: str
    ours: float
    paper: float
    deviation: float | None
    chaotic: bool
    sensitive: bool
    change: float | None = None
    nominal: float | None = None
    band: tuple[float, float] | None = None
    spread: float | None = None

    @property
    def ok(self) -> bool:
        """Within 10 % of the paper (or printing as 0 where the paper has 0); chaotic cells are never 'ok'."""
        return (not self.chaotic) and within_paper(self.ours, self.paper)
