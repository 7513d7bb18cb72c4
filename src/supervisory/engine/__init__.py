"""Engines: the hybrid loop (flows, guard detection, root location, switches), one per backend.

Every engine module has the same interface: ``run(problem)`` (one run of a validated
:class:`~supervisory.engine.problem.Problem`, a :class:`~supervisory.core.result.SimulationResult`)
and ``run_batch(problem, x0s, workers)`` (many initial states, an
:class:`~supervisory.engine.assemble.BatchColumns`); :func:`engine_module` returns it by name.
The names are :data:`supervisory.engine.options.ENGINES`, checked in ``options.check_engine``.
"""

from __future__ import annotations

import importlib

from .options import check_engine

_MODULES = {"scipy": "supervisory.engine.scipy_engine", "numba": "supervisory.engine.numba"}


_LOADED: dict = {}


def engine_module(engine: str):
    """The module of ``engine`` (imported on first use: numba and scipy are heavy), or ``ConfigError("engine")``."""
    mod = _LOADED.get(engine) if isinstance(engine, str) else None
    if mod is None:
        mod = _LOADED[engine] = importlib.import_module(_MODULES[check_engine(engine)])
    return mod
