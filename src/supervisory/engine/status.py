"""How a run ends: the status codes of the compiled loop and every status message, for both engines.

A run ends with one of :class:`supervisory.core.result.Status` and a one-line message saying
where and why (docs/numerics.md, "Run statuses").  Both engines build their messages here, so that
the same failure reads the same on either engine; only a user function's own exception is
engine specific (scipy keeps it, compiled code cannot).
"""

from __future__ import annotations

from ..core.result import Status

CODES: tuple[Status, ...] = tuple(Status)
"""The status of each status code: of the compiled loop (``ST_*`` of ``engine/numba/layout.py``)
and of batches and sweeps (``status_code`` indexes :data:`supervisory.core.result.STATUS_NAMES`)."""

STIFF_HINT = "; the mode may be stiff: try an implicit method such as method='BDF' or 'Radau'"
"""The hint of a step-size failure of an explicit method (the numba engine adds ``(engine='scipy')``)."""

COMPLETED = "reached the horizon"


def interrupted(t: float) -> str:
    return f"interrupted (Ctrl-C) at t={t:.17g}"


def max_switches(limit: int, t: float) -> str:
    return f"switch limit max_switches={limit} reached at t={t:.17g}"


def non_finite_mode(mode: str, t_fail: float, t_last: float | None = None) -> str:
    msg = f"mode {mode!r} returned a non-finite value at t={t_fail:.17g}"
    return msg if t_last is None else f"{msg}; last finite state at t={t_last:.17g}"


def non_finite_output(t: float) -> str:
    return f"the output is non-finite near t={t:.17g}"


def non_finite_integrals(t: float, mode: str) -> str:
    return f"the integrals of |y|^2 and |u|^2 overflow near t={t:.17g} in mode {mode!r} (the state is beyond ~1e154)"


def step_limit(limit: int, t: float, mode: str, method: str, hint: str) -> str:
    return f"step limit max_steps={limit} reached at t={t:.17g} in mode {mode!r} ({method}){hint}"


def step_collapse(t: float, mode: str, method: str, hint: str) -> str:
    return f"step size collapsed at t={t:.17g} in mode {mode!r} ({method}){hint}"


def dense_inconsistent(t: float, mode: str, method: str) -> str:
    return (f"step size collapsed at t={t:.17g} in mode {mode!r} ({method}): the dense output stayed inconsistent "
            f"with its step (a feature of the right-hand side narrower than the step?); declare the times of jumps "
            f"and pulses as SwitchedSystem(breakpoints=...)")


def blow_up(level: float, t: float, mode: str) -> str:
    return f"|x| exceeded blow_up={level:g} near t={t:.17g} in mode {mode!r}"


def dwell_out_of_range(q: int, s: float, value: float, t: float) -> str:
    """A dwell time the compiled loop found out of range (the scipy engine reports the ConfigError's reason)."""
    return (f"supervisor.dwell({q}, {s:.17g}) returned {value!r} at t={t:.17g}: a dwell time must be finite and > 0 "
            f"(only T_0 may be 0, Remark 3)")


def user_function_raised(field: str, t: float, mode: str) -> str:
    """A user function raised inside compiled code (numba does not keep the exception)."""
    return (f"{field} raised an exception at t={t:.17g} (mode {mode!r}); numba does not keep the exception: run "
            f"engine='scipy' (or the function itself at that time) to see it")


def length_changed(field: str, got: int, want: int, t: float, mode: str) -> str:
    return (f"{field} returned {got} values at t={t:.17g} (mode {mode!r}), {want} at (t0, x0): a user function must "
            f"keep the length of its result")
