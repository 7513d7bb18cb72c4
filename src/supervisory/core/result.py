"""Frozen results: the switch log (the hybrid time domain) and the simulation result."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from enum import Enum
from typing import Any, Mapping

import numpy as np

from .reprs import Summarized, Summary, value

__all__ = ["Status", "STATUS_NAMES", "SwitchLog", "SimulationResult"]


_FIELD_NAMES: dict = {}


def assembled(cls, **values):
    """An instance of the frozen dataclass ``cls`` (of this module) from every one of its fields, ``__init__`` not run.

    The same object as ``cls(**values)`` (these classes have no ``__post_init__``), built in one dictionary update
    instead of one ``object.__setattr__`` per field (~4 µs a result on an engine's repeated runs,
    docs/engines.md); a field missing or unknown is a ``TypeError``, as for ``cls(**values)``.
    """
    names = _FIELD_NAMES.get(cls)
    if names is None:
        names = _FIELD_NAMES[cls] = frozenset(f.name for f in fields(cls))
    if values.keys() != names:
        raise TypeError(f"{cls.__name__}: fields {sorted(names ^ values.keys())} missing or unknown")
    obj = object.__new__(cls)
    obj.__dict__.update(values)
    return obj


class Status(str, Enum):
    """How a run ended (docs/numerics.md, "Run statuses"; the messages are in ``engine/status.py``)."""

    COMPLETED = "completed"
    """The horizon was reached."""
    MAX_SWITCHES = "max_switches"
    """The switch limit was reached (Zeno or chattering guard); the partial result is kept."""
    NON_FINITE = "non_finite"
    """A mode, the output or the disturbance returned NaN/Inf; the last finite state is kept."""
    STEP_SIZE = "step_size"
    """The step size collapsed (a stiff mode with an explicit method?); try an implicit method."""
    BLOW_UP = "blow_up"
    """The state exceeded the blow-up bound (finite escape time?)."""
    USER_ERROR = "user_error"
    """A user function failed after the start: it raised (the exception is ``info["exception"]``),
    returned a result of another length than at ``(t0, x0)``, or a dwell function returned a dwell
    time out of range.  ``info`` names the function, the time and the mode; the partial result up to
    the last accepted step is kept."""
    INTERRUPTED = "interrupted"
    """The run was interrupted (Ctrl-C, SIGINT; both engines): :func:`supervisory.simulate` raises
    :class:`supervisory.Interrupted` (a ``KeyboardInterrupt``) whose ``partial`` result, up to the last
    accepted step, has this status (docs/numerics.md, "Run statuses").  Never a status of a batch run."""


STATUS_NAMES: tuple[str, ...] = tuple(s.value for s in Status)
"""The status names in code order (``status_code`` of batches and sweeps indexes this tuple)."""


@dataclass(frozen=True, repr=False)
class SwitchLog(Summarized):
    """The switches of one run, in time order.

    Attributes
    ----------
    t : ndarray
        Switch times ``t_1 < t_2 < …``.
    from_interval, to_interval : ndarray of int
        Interval indices ``q`` before and after each switch.
    s : ndarray
        ``|h(x(t_j))|`` at each switch.
    from_mode, to_mode : tuple of str
        Mode names before and after each switch.
    t_sample, s_measured, s_true : ndarray or None
        A sampled supervisor only (docs/sampled.md): the sample time ``t_k`` of the decision behind
        each switch (the switch itself is at ``t_k + delay``), the measured ``ŝ_k`` it was taken on
        and the true ``s(t_k)``.
    """

    t: np.ndarray
    from_interval: np.ndarray
    to_interval: np.ndarray
    s: np.ndarray
    from_mode: tuple[str, ...] = ()
    to_mode: tuple[str, ...] = ()
    t_sample: np.ndarray | None = None
    s_measured: np.ndarray | None = None
    s_true: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def _summary(self) -> Summary:
        n = len(self)
        span = f", t in [{value(self.t[0])}, {value(self.t[-1])}]" if n else ""
        k = 10  # the first switches (records() of a long log would be slow)
        rows = [[value(self.t[j]), f"{self.from_interval[j]} -> {self.to_interval[j]}", value(self.s[j]),
                 f"{self.from_mode[j]} -> {self.to_mode[j]}" if self.from_mode else ""] for j in range(min(n, k))]
        return Summary(f"SwitchLog: {n} switch{'es' if n != 1 else ''}{span}",
                       columns=("t", "interval", "s = |y|", "mode") if n else (), rows=rows,
                       notes=[f"… {n - k} more switches"] if n > k else ())

    @staticmethod
    def empty() -> "SwitchLog":
        z = np.zeros(0)
        zi = np.zeros(0, dtype=np.int64)
        return SwitchLog(z, zi, zi, z)

    def records(self) -> list[dict[str, Any]]:
        """The log as a list of dicts (``t``, ``from``, ``to``, ``s`` and mode names)."""
        out = []
        for j in range(len(self)):
            r = {
                "t": float(self.t[j]),
                "from": int(self.from_interval[j]),
                "to": int(self.to_interval[j]),
                "s": float(self.s[j]),
            }
            if self.from_mode:
                r["from_mode"] = self.from_mode[j]
                r["to_mode"] = self.to_mode[j]
            out.append(r)
        return out


@dataclass(frozen=True, repr=False)
class SimulationResult(Summarized):
    """Result of :func:`supervisory.simulate`: samples, switch log, metrics and status.

    Attributes
    ----------
    t, x, y, s : ndarray
        Sample times ``(k,)``, states ``(k, n)``, outputs ``(k, p)`` and output norms ``(k,)``.
    interval : ndarray of int
        Active interval ``q`` at each sample (right-continuous: a sample at a
        switch time carries the new interval).
    mode : tuple of str
        Active mode name at each sample.
    switches : SwitchLog
    metrics : dict
        ``J_e``, ``J_a``, ``J_u``, ``peak_y``, ``peak_u``, ``n_switches``,
        ``min_gap`` (shortest time between switches, ``inf`` for fewer than two),
        ``settle_time`` (when ``settle_level`` was given), ``t_final``.
    status : Status
    message : str
    t_span : tuple of float
    n_steps, n_rhs : int
        Accepted steps and right-hand-side evaluations.
    initial_interval : int
    info : dict
        Engine, method, tolerances and, for failures, the failure time and mode.
    final_interval : int
        Active interval at the end of the run (kept also without samples or log).
    sampled : SampleRecord or None
        A sampled supervisor only: every sample's time, measured ``ŝ_k``, true ``s(t_k)`` and
        decided interval (``engine.sampling.SampleRecord``, docs/sampled.md); the metrics then
        also hold ``n_samples`` and ``noise_flips``.
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    s: np.ndarray
    interval: np.ndarray
    mode: tuple[str, ...]
    switches: SwitchLog
    metrics: Mapping[str, float]
    status: Status
    message: str
    t_span: tuple[float, float]
    n_steps: int
    n_rhs: int
    initial_interval: int
    info: Mapping[str, Any] = field(default_factory=dict)
    final_interval: int = -1
    sampled: Any = None

    @property
    def ok(self) -> bool:
        """``True`` when the run reached its horizon."""
        return self.status is Status.COMPLETED

    @property
    def n_switches(self) -> int:
        """Number of switches (counted also when the log was not kept, ``keep_log=False``)."""
        if "n_switches" in self.metrics:
            return int(self.metrics["n_switches"])
        return len(self.switches)

    def plot(self, ax=None, *, what: str = "s", levels=None):
        """Plot the output norm (``what="s"``) or the states (``what="x"``) with the switches.

        matplotlib is imported here only.  Returns the axes.
        """
        from ..io.plotting import plot_result

        return plot_result(self, ax=ax, what=what, levels=levels)

    def to_control(self, system=None, *, state_labels=None, output_labels=None, input_labels=None):
        """The run as a python-control ``TimeResponseData`` (outputs ``y``, states ``x``; python-control imported here only).

        ``control``'s plotting and analysis then apply (``resp.plot()``, ``control.step_info`` on
        ``resp.outputs``...).  The switching signal is kept in ``resp.params``: ``"interval"`` and
        ``"mode"`` (one entry per sample), ``"switch_times"``, and ``"status"``.

        Parameters
        ----------
        system : SwitchedSystem, optional
            The system of the run: the response then has ``inputs``, the control of the active mode at
            each sample, ``u_k = modes[mode_k].control(t_k, x_k)`` (zeros for a mode without control), and
            plots them.  Under a sampled supervisor that holds the control (docs/sampled.md) the plant
            receives the value held since the last sample instead: these inputs are the law, not the
            held value.  Every controlled mode must have a control of one length.
        state_labels, output_labels, input_labels : list of str, optional
            Signal names (default ``x[i]``, ``y[j]``, ``u[k]``).
        """
        import control

        y = np.asarray(self.y, dtype=float)
        if y.ndim == 1:
            y = y.reshape(-1, 1)
        x = np.asarray(self.x, dtype=float)
        t = np.asarray(self.t, dtype=float)
        u = None if system is None else self._inputs(system, t, x)
        for key, labels, count in (("state_labels", state_labels, x.shape[1] if x.ndim == 2 else 0),
                                   ("output_labels", output_labels, y.shape[1]),
                                   ("input_labels", input_labels, None if u is None else u.shape[1])):
            _check_labels(key, labels, count)
        return control.TimeResponseData(
            t, y.T, states=x.T, inputs=None if u is None else u.T, issiso=False,
            output_labels=output_labels if output_labels is not None else [f"y[{j}]" for j in range(y.shape[1])],
            state_labels=state_labels if state_labels is not None else [f"x[{j}]" for j in range(x.shape[1])],
            input_labels=None if u is None else (input_labels or [f"u[{k}]" for k in range(u.shape[1])]),
            title=f"supervisory run ({self.status.value})", sysname="supervisory", plot_inputs=u is not None,
            params={"interval": np.asarray(self.interval), "mode": tuple(self.mode),
                    "switch_times": np.asarray(self.switches.t), "status": self.status.value},
            success=self.ok, message=self.message)

    def _inputs(self, system, t, x) -> np.ndarray:
        """The control of the active mode at each sample (:meth:`to_control`), shape ``(samples, inputs)``."""
        from ..errors import ConfigError
        from .system import SwitchedSystem

        if not isinstance(system, SwitchedSystem):
            raise ConfigError("system", f"must be the SwitchedSystem of the run, got {type(system).__name__}")
        if x.ndim != 2 or x.shape[1] != system.n_state:
            raise ConfigError("system", f"has {system.n_state} states, the run's samples have "
                                        f"{x.shape[1] if x.ndim == 2 else 0}")
        unknown = sorted(set(self.mode) - set(system.modes))
        if unknown:
            raise ConfigError("system", f"has no mode {unknown[0]!r} of the run (modes {sorted(system.modes)})")
        rows: list = []
        width = None
        for tk, xk, name in zip(t, x, self.mode):
            ctl = system.modes[name].control
            if ctl is None:
                rows.append(None)
                continue
            try:
                uk = np.asarray(ctl(float(tk), xk.copy()), dtype=float).reshape(-1)
            except Exception as exc:
                raise ConfigError(f"system.modes[{name!r}].control",
                                  f"raised {type(exc).__name__} at t = {tk}: {exc}") from exc
            if width is None:
                width = uk.shape[0]
            elif uk.shape[0] != width:
                raise ConfigError(f"system.modes[{name!r}].control",
                                  f"returns {uk.shape[0]} inputs, another mode {width}: the response has one "
                                  f"input signal")
            rows.append(uk)
        width = width or 0
        return np.array([np.zeros(width) if r is None else r for r in rows], dtype=float).reshape(len(rows), width)

    def _summary(self) -> Summary:
        # repr / _repr_html_ (core/reprs.py): status, switches, samples, settings and the metrics
        t0, t1 = self.t_span
        k = int(np.asarray(self.t).shape[0])
        n_state = int(np.asarray(self.x).shape[1]) if np.ndim(self.x) == 2 else 0
        info = self.info or {}
        fields = [("status", self.status.value + ("" if self.ok else f": {self.message}")),
                  ("switches", str(self.n_switches)),
                  ("horizon", f"[{value(t0)}, {value(t1)}], reached t = {value(self.metrics.get('t_final', t1))}"),
                  ("samples", f"{k} of x in R^{n_state}" if k else "none kept"),
                  ("intervals", f"{self.initial_interval} -> {self.final_interval}"
                   + (f" (modes {self.mode[0]} -> {self.mode[-1]})" if self.mode else "")),
                  ("steps", f"{self.n_steps} accepted, {self.n_rhs} rhs evaluations")]
        eng = ", ".join(f"{key}={value(info[key])}" for key in ("engine", "method", "rtol", "atol") if key in info)
        if eng:
            fields.append(("engine", eng))
        rows = [[name, value(v)] for name, v in self.metrics.items() if name != "n_switches"]
        return Summary(f"SimulationResult: {self.status.value}, {self.n_switches} switches", fields,
                       ("metric", "value"), rows)

    def summary(self) -> dict[str, Any]:
        """JSON-friendly summary: status, metrics and counters."""
        return {
            "status": self.status.value,
            "message": self.message,
            "metrics": {k: float(v) for k, v in self.metrics.items()},
            "n_switches": self.n_switches,
            "n_steps": self.n_steps,
            "n_rhs": self.n_rhs,
        }


def _check_labels(key: str, labels, count) -> None:
    """``ConfigError`` naming ``key`` unless ``labels`` is ``None`` or ``count`` strings (:meth:`SimulationResult.to_control`)."""
    if labels is None:
        return
    from ..errors import ConfigError

    if count is None:
        raise ConfigError(key, "labels inputs, but the response has none (pass the run's system)")
    if isinstance(labels, (str, bytes)) or not isinstance(labels, (list, tuple)) \
            or not all(isinstance(v, str) for v in labels):
        raise ConfigError(key, f"must be a list of {count} strings, got {labels!r}")
    if len(labels) != count:
        raise ConfigError(key, f"must have {count} entries (one per signal), got {len(labels)}")
