"""A sampled supervisor's run-time plan and its decisions, shared by the engines (docs/sampled.md).

:func:`plan` turns a :class:`~supervisory.core.sampled.SampledSupervisor` into a
:class:`SamplingPlan` for one run: the sample instants, the noise table (drawn before the run,
so every engine sees the same sequence), the quantization steps, the delay.  :func:`measured`
is the measurement ``ŝ_k``; :class:`Decider` applies the inner supervisor's rule at a sample
(the rules themselves are in :mod:`supervisory.engine.logic`, compiled for the numba engine).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.sampled import SampledSupervisor
from ..core.supervisors import SupervisorSpec
from ..errors import ConfigError
from . import logic

__all__ = ["SamplingPlan", "plan", "measured", "sample_times", "MAX_SAMPLES"]

MAX_SAMPLES = 20_000_000
"""At most this many samples in one run (a period far too small for the horizon is a ConfigError)."""


@dataclass(frozen=True, eq=False)
class SamplingPlan:
    """What a sampled run needs, fixed before it starts.

    ``times[k] = t0 + offset + k·period`` (every ``t_k <= t1``); ``noise``: ``(len(times), p)``
    additive noise or ``None``; ``quantization``: ``(p,)`` steps or ``None``; ``hold_control``.
    """

    times: np.ndarray
    period: float
    delay: float
    noise: np.ndarray | None
    quantization: np.ndarray | None
    hold_control: bool


def sample_times(t0: float, t1: float, period: float, offset: float) -> np.ndarray:
    """``t0 + offset + k·period`` for ``k = 0, 1, …`` while ``<= t1`` (each computed by that formula)."""
    span = t1 - t0 - offset
    if span < 0.0:
        return np.zeros(0)
    ratio = span / period
    if not ratio < MAX_SAMPLES:  # (also a ratio that overflows to inf: a subnormal period)
        raise ConfigError("supervisor.period", f"gives {ratio:.3g} samples over the span ({t0:g}, {t1:g}); at most "
                                               f"{MAX_SAMPLES} per run")
    est = math.floor(ratio) + 1
    k = np.arange(est + 1, dtype=float)
    t = t0 + offset + k * period
    return np.ascontiguousarray(t[t <= t1])


def plan(sup: SampledSupervisor, spec: SupervisorSpec, t0: float, t1: float, p: int, modes) -> SamplingPlan:
    """The :class:`SamplingPlan` of ``sup`` for the span ``(t0, t1)`` and an output of ``p`` components.

    ``modes``: the system's :class:`~supervisory.core.system.Mode` of each mode index (for ``hold_control``).
    Raises :class:`ConfigError` naming the argument when the noise or the quantization does not fit the
    output, or when a held control has no plant to drive (a mode with a control but no ``plant``; a mode
    without a control has nothing to hold and runs its own right-hand side).
    """
    times = sample_times(t0, t1, sup.period, sup.offset)
    times.setflags(write=False)
    n = times.shape[0]
    noise = None
    if sup._noise is not None:
        what, val = sup._noise
        if what == "table":
            if val.shape != (n, p):
                raise ConfigError("supervisor.noise", f"an array of noise must have shape (n_samples, p) = ({n}, {p}) "
                                                      f"for this span and output, got {val.shape}")
            noise = val.copy()
        else:
            if val.shape[0] not in (1, p):
                raise ConfigError("supervisor.noise", f"needs one standard deviation or {p} (one per output "
                                                      f"component), got {val.shape[0]}")
            std = np.broadcast_to(val, (p,))
            if np.any(std > 0.0):
                noise = np.random.default_rng(sup.seed).standard_normal((n, p)) * std
    quant = None
    if sup._quant is not None:
        if sup._quant.shape[0] not in (1, p):
            raise ConfigError("supervisor.quantization", f"needs one step or {p} (one per output component), "
                              f"got {sup._quant.shape[0]}")
        quant = np.ascontiguousarray(np.broadcast_to(sup._quant, (p,)), dtype=float)
    if noise is not None:
        noise.setflags(write=False)
    if sup.hold_control:
        # a mode without a control holds nothing (it runs its own rhs); one with a control needs its plant
        for i in sorted(set(int(j) for j in spec.mode_index)):
            name = spec.mode_names[i]
            m = modes[i]
            if m.control is not None and m.plant is None:
                raise ConfigError("supervisor.hold_control", f"mode {name!r} has no separate plant and controller "
                                  "to hold (build it with closed_loop(plant, controller); docs/sampled.md)")
    return SamplingPlan(times=times, period=sup.period, delay=sup.delay, noise=noise, quantization=quant,
                        hold_control=sup.hold_control)


def measured(pl: SamplingPlan, k: int, y: np.ndarray) -> float:
    """``ŝ_k = |Q(y + n_k)|`` with the norm of the engines (``logic.norm2``)."""
    v = np.array(y, dtype=float)
    if pl.noise is not None:
        v = v + pl.noise[k]
    if pl.quantization is not None:
        v = pl.quantization * np.rint(v / pl.quantization)
    return logic.norm2(v)


class Decider:
    """The inner supervisor's state between samples and its rule at a sample (docs/sampled.md).

    ``q`` is the interval the supervisor has decided (in effect ``delay`` later);
    ``dwell_until`` the end of its dwell (dwell-time supervisor); ``dwell_of(q, s)`` the dwell time.
    """

    def __init__(self, spec: SupervisorSpec, dwell_of):
        self.spec = spec
        self.dwell_of = dwell_of
        self.q = -1
        self.dwell_until = -math.inf

    def first(self, t: float, s: float) -> int:
        """The first sample decides the initial interval (closed on the left); it counts as a switch time."""
        if self.spec.kind == logic.KIND_FIXED:
            self.q = 0
        else:
            self.q = logic.interval_of(self.spec.levels, s)
            if self.spec.kind == logic.KIND_DWELL:
                self.dwell_until = t + self.dwell_of(self.q, s)
        return self.q

    def rule(self, t: float, s: float) -> int:
        """The interval the rule gives at ``(t, s)`` from the current state (the state is not changed)."""
        sp = self.spec
        if sp.kind == logic.KIND_HYSTERESIS:
            return logic.sampled_hysteresis(sp.levels, sp.entry, self.q, s)
        if sp.kind == logic.KIND_DWELL:
            return logic.sampled_dwell(sp.levels, sp.entry, self.q, s, t >= self.dwell_until)
        return self.q

    def decide(self, t: float, s: float) -> int:
        """Apply the rule at ``(t, s)``: the new decided interval (a switch restarts the dwell)."""
        k = self.rule(t, s)
        if k != self.q:
            self.q = k
            if self.spec.kind == logic.KIND_DWELL:
                self.dwell_until = t + self.dwell_of(k, s)
        return self.q


@dataclass(frozen=True)
class SampleRecord:
    """Every sample of a run: its time, the measured ``ŝ_k``, the true ``s(t_k)`` and the decided interval."""

    t: np.ndarray
    s_measured: np.ndarray
    s_true: np.ndarray
    decided: np.ndarray


class SampledRun:
    """A sampled supervisor during one run of the scipy engine (the numba engine compiles the same steps).

    ``instant(t, x, ...)`` at every instant the engine stops at (:meth:`next_instant`): it returns the
    effects to apply at ``t`` in order -- first the pending decision (taken ``delay`` earlier), then
    the sample at ``t`` itself when ``delay == 0`` -- each as ``(interval, held control or None, why)``
    with ``why = (t_k, ŝ_k, s(t_k))`` for the switch log.
    """

    def __init__(self, pl: SamplingPlan, spec: SupervisorSpec, dwell_of, output, s_of):
        self.pl = pl
        self.spec = spec
        self.output = output
        self.s_of = s_of
        self.decider = Decider(spec, dwell_of)
        self.n = int(pl.times.shape[0])
        self.k = 0
        self.flips = 0
        self.pending = None
        self._t, self._sm, self._st, self._q = [], [], [], []

    def next_instant(self, t: float) -> float:
        """The next instant after ``t`` at which the run must stop: a sample or an effect."""
        nxt = math.inf
        if self.pending is not None and self.pending[0] > t:
            nxt = self.pending[0]
        if self.k < self.n and self.pl.times[self.k] > t:
            nxt = min(nxt, float(self.pl.times[self.k]))
        return nxt

    def _effect_time(self, k: int) -> float:
        pl = self.pl
        if pl.delay < pl.period:
            return float(pl.times[k]) + pl.delay
        # delay == period: the effect coincides with the next sample (the same double)
        return float(pl.times[k + 1]) if k + 1 < self.n else float(pl.times[k]) + pl.period

    def sample(self, t: float, x, ctrl_of, hold: bool):
        """Measure and decide at the sample ``k`` (at time ``t``); returns ``(interval, held control or None)``.

        The held control is ``None`` also when ``hold`` and the decided mode has no control (nothing to hold).
        """
        k = self.k
        y = self.output(x)
        st = self.s_of(x)
        sm = measured(self.pl, k, y)
        d = self.decider
        if k == 0:
            ref = 0 if self.spec.kind == logic.KIND_FIXED else logic.interval_of(self.spec.levels, st)
            q = d.first(t, sm)
        else:
            ref = d.rule(t, st)
            q = d.decide(t, sm)
        self.flips += int(ref != q)
        self._t.append(t)
        self._sm.append(sm)
        self._st.append(st)
        self._q.append(q)
        self.k = k + 1
        self._why = (t, sm, st)
        u = None
        ctrl = ctrl_of[int(self.spec.mode_index[q])] if hold else None
        if ctrl is not None:
            u = np.asarray(ctrl(t, np.array(x)), dtype=float)
        return q, u

    def instant(self, t: float, x, ctrl_of, hold: bool) -> list:
        out = []
        if self.pending is not None and self.pending[0] <= t:
            out.append(self.pending[1:])
            self.pending = None
        if self.k < self.n and self.pl.times[self.k] <= t:
            k = self.k
            q, u = self.sample(t, x, ctrl_of, hold)
            if self.pl.delay == 0.0:
                out.append((q, u, self._why))
            else:
                self.pending = (self._effect_time(k), q, u, self._why)
        return out

    def record(self) -> SampleRecord:
        return SampleRecord(np.asarray(self._t, dtype=float), np.asarray(self._sm, dtype=float),
                            np.asarray(self._st, dtype=float), np.asarray(self._q, dtype=np.int64))
