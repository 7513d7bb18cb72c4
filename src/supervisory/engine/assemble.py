"""Turn an engine's raw output into a frozen :class:`SimulationResult` (shared by the engines)."""

from __future__ import annotations

import math

import numpy as np

from ..core.result import SimulationResult, Status, SwitchLog
from . import logic
from .problem import Problem


def switch_log(spec, t, frm, to, s) -> SwitchLog:
    frm = np.asarray(frm, dtype=np.int64)
    to = np.asarray(to, dtype=np.int64)
    names = spec.mode_names
    mi = spec.mode_index
    return SwitchLog(
        t=np.asarray(t, dtype=float),
        from_interval=frm,
        to_interval=to,
        s=np.asarray(s, dtype=float),
        from_mode=tuple(names[mi[k]] for k in frm),
        to_mode=tuple(names[mi[k]] for k in to),
    )


def metrics_from(P: Problem, quad, peak_y, peak_u, switch_t, settle_t, t_final, n_switches=None) -> dict:
    """The metrics dict from the quadrature states ``(∫|y|², ∫|u|², ∫_tail |y|²)``."""
    T = P.t1 - P.t0
    tail = P.t1 - P.tail_start
    st = np.asarray(switch_t, dtype=float)
    gap = float(np.min(np.diff(st))) if st.shape[0] >= 2 else math.inf
    m = {
        "J_e": float(quad[0]) / T,
        "J_a": float(quad[2]) / tail,
        "J_u": float(quad[1]) / T,
        "peak_y": float(peak_y),
        "peak_u": float(peak_u),
        "n_switches": float(st.shape[0] if n_switches is None else n_switches),
        "min_gap": gap,
        "t_final": float(t_final),
    }
    if P.settle_level is not None:
        m["settle_time"] = math.inf if settle_t is None else float(settle_t)
    return m


def _output_row(P: Problem, x) -> np.ndarray:
    """The output at a sampled state (NaN where the output raises or changes its length there)."""
    try:
        y = np.asarray(P.system.output(x), dtype=float).reshape(-1)
    except Exception:
        return np.full(P.n_output, np.nan)
    return y if y.shape[0] == P.n_output else np.full(P.n_output, np.nan)


def build_result(P: Problem, *, samples_t, samples_x, samples_q, log, quad, peak_y, peak_u, settle_t,
                 t_final, status: Status, message: str, n_steps: int, n_rhs: int, q0: int, info: dict,
                 n_switches=None, q_final: int = -1) -> SimulationResult:
    spec = P.spec
    ts = np.asarray(samples_t, dtype=float)
    xs = np.asarray(samples_x, dtype=float).reshape(len(ts), P.system.n_state)
    qs = np.asarray(samples_q, dtype=np.int64)
    ys = np.array([_output_row(P, x) for x in xs]).reshape(len(ts), P.n_output)
    ss = np.array([logic.norm2(y) for y in ys]) if len(ts) else np.zeros(0)
    names = tuple(spec.mode_names[spec.mode_index[q]] for q in qs)
    metrics = metrics_from(P, quad, peak_y, peak_u, log.t, settle_t, t_final, n_switches)
    return SimulationResult(
        t=ts, x=xs, y=ys, s=ss, interval=qs, mode=names, switches=log, metrics=metrics, status=status,
        message=message, t_span=(P.t0, P.t1), n_steps=int(n_steps), n_rhs=int(n_rhs), initial_interval=int(q0),
        info=info, final_interval=int(q_final),
    )
