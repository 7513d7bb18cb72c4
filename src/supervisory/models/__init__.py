"""Declarative modes: linear (matrices, python-control) and symbolic (SymPy), generated in the engines' fast form.

See docs/models.md.  Nothing here imports the engines: the generated functions are plain Python
(tuple returns, literal coefficients) that the numba engine compiles and the scipy engine calls.
"""

from __future__ import annotations

from .linear import (CONVENTIONS, DynamicController, LinearPlant, NonlinearPlant, ObserverGain, OutputFeedback,
                     StateFeedback, as_plant, linear_family)
from .symbolic import FUNCTIONS, check_names, parse_expression, parse_expressions, symbolic_family
from .tables import system_from_table

__all__ = [
    "CONVENTIONS",
    "DynamicController",
    "FUNCTIONS",
    "LinearPlant",
    "NonlinearPlant",
    "ObserverGain",
    "OutputFeedback",
    "StateFeedback",
    "as_plant",
    "check_names",
    "linear_family",
    "parse_expression",
    "parse_expressions",
    "symbolic_family",
    "system_from_table",
]
