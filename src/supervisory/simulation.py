"""``simulate``: one run of a switched system under a supervisor."""

from __future__ import annotations

from typing import Any

from .core.result import SimulationResult
from .core.supervisors import Supervisor
from .core.system import SwitchedSystem
from .engine.options import ENGINES

__all__ = ["simulate", "ENGINES"]



def simulate(
    system: SwitchedSystem,
    supervisor: Supervisor,
    x0,
    t_span,
    *,
    engine: str = "scipy",
    method: str = "DOP853",
    **options: Any,
) -> SimulationResult:
    """Simulate ``system`` under ``supervisor`` from ``x0`` over ``t_span``.

    Parameters
    ----------
    system : SwitchedSystem
    supervisor : HysteresisSupervisor, DwellTimeSupervisor or FixedMode
    x0 : array_like, shape (n,)
    t_span : (float, float)
        ``(t0, t1)`` with ``t1 > t0``.  ``T = t1 - t0`` normalises the metrics.
    engine : {"scipy", "numba"}
        ``"scipy"`` steps scipy's ``OdeSolver`` classes and accepts any Python
        callables; ``"numba"`` is the compiled engine (numba-compilable modes).
    method : str
        Integration method: any scipy method (``"DOP853"``, ``"RK45"``,
        ``"Radau"``, ``"BDF"``, ``"LSODA"``…) for the scipy engine;
        ``"DOP853"`` or ``"DOPRI5"`` for the numba engine, or ``"expm"`` there for a linear family
        (the exact propagators of its modes, docs/engines.md "Linear modes, exactly").
    rtol, atol : float
        Tolerances (defaults 1e-8, 1e-10).
    max_step, first_step : float, optional
    n_samples : int
        Number of equally spaced output samples (default 1001), or
    t_eval : array_like
        Explicit sample times.
    max_switches : int
        Switch limit; the run ends with status ``max_switches`` when a further
        switch would exceed it (default 10**6).
    settle_level : float, optional
        Report ``metrics["settle_time"]``: the time after which ``|y|`` stays
        below this level (``inf`` if it is above at the end).
    tail_fraction : float
        Length of the ``J_a`` window as a fraction of ``T`` (default 0.1, the paper's).
    event_points : int
        Interior points of each step at which the guards are checked (default 4; see docs/numerics.md).
    blow_up : float
        The run ends with status ``blow_up`` when ``max|x_i|`` exceeds this (default 1e12).
    keep_log : bool
        Keep the switch log and the samples (default ``True``).  With ``False`` only the
        metrics are kept (``n_switches`` and ``min_gap`` included): memory does not grow
        with the number of switches.
    max_steps : int
        Limit on accepted steps; reaching it ends the run with status ``step_size``.
    restart_step : {"previous", "select"}
        First step size of the solver restarted after a switch (or a breakpoint):
        ``"previous"`` (default) takes the step-size proposal of the last accepted step;
        ``"select"`` estimates it afresh (scipy's ``select_initial_step``, one extra
        right-hand-side evaluation).  Both engines implement both; ``first_step`` overrides it.
    lazy_dense : bool
        Numba engine, DOP853: evaluate the three extra dense-output stages only on steps where
        an interpolated value can matter (default ``True``; the results are the same to the
        last bit as with ``False``, see docs/engines.md).  The scipy engine ignores it.

    Returns
    -------
    SimulationResult

    Raises
    ------
    ConfigError
        For any invalid input, before integration starts.
    """
    from .engine import engine_module
    from .engine.problem import prepare

    P = prepare(system, supervisor, x0, t_span, options, engine=engine, method=method)
    return engine_module(engine).run(P)
