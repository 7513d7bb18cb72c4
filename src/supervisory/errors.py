"""Error classes of ``supervisory``.

Every error the library raises on purpose derives from :class:`SupervisoryError`.
Anything wrong in what the user gave is a :class:`ConfigError` (also a
``ValueError``), raised before any integration starts, with the offending field
(and index, where there is one) named in the message.
"""

from __future__ import annotations

__all__ = ["SupervisoryError", "ConfigError", "SimulationError", "Interrupted"]


class SupervisoryError(Exception):
    """Base class of all errors raised by ``supervisory``."""


class ConfigError(SupervisoryError, ValueError):
    """Invalid user input (partition, dwell times, state, tolerances, functions...).

    Parameters
    ----------
    field
        Name of the offending field, e.g. ``"partition.levels[2]"``.
    message
        What is wrong with it.
    """

    def __init__(self, field: str, message: str):
        self.field = field
        self.reason = message
        super().__init__(f"{field}: {message}")


class SimulationError(SupervisoryError, RuntimeError):
    """A runtime failure that cannot be reported as a run status."""


class Interrupted(KeyboardInterrupt):
    """A run stopped by Ctrl-C (SIGINT); a ``KeyboardInterrupt``.

    The numba engine looks for pending signals every few thousand right-hand-side evaluations, the scipy
    engine after each accepted step (docs/engines.md, "Interrupting a run"), and the run ends there.

    Attributes
    ----------
    partial
        The :class:`~supervisory.core.result.SimulationResult` up to the last accepted step, with
        status ``interrupted`` (a single run); ``None`` for a batch, whose runs are not kept.  On the scipy
        engine a Ctrl-C that comes during a run's last step, or in the step where a user function fails,
        is seen only once the run has ended by itself: ``partial`` is then the whole result, with its own
        status (``completed``, ``user_error``, ...).
    """

    def __init__(self, message: str, partial=None):
        super().__init__(message)
        self.partial = partial

    def __reduce__(self):  # (pickled with its partial result: a Dask task's exception travels so)
        return (type(self), (str(self), self.partial))
