"""Turn an engine's raw output into a frozen :class:`SimulationResult` (shared by the engines)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ..core.result import STATUS_NAMES, SimulationResult, Status, SwitchLog
from . import logic
from .problem import Problem


def switch_log(spec, t, frm, to, s, sampled=None) -> SwitchLog:
    """The log of one run; ``sampled``: ``(t_k, ŝ_k, s(t_k))`` of each switch of a sampled supervisor."""
    frm = np.asarray(frm, dtype=np.int64)
    to = np.asarray(to, dtype=np.int64)
    names = spec.mode_names
    mi = spec.mode_index
    extra = {}
    if sampled is not None:
        a = np.asarray(sampled, dtype=float).reshape(len(sampled), 3)
        extra = dict(t_sample=a[:, 0].copy(), s_measured=a[:, 1].copy(), s_true=a[:, 2].copy())
    return SwitchLog(**extra,
        t=np.asarray(t, dtype=float),
        from_interval=frm,
        to_interval=to,
        s=np.asarray(s, dtype=float),
        from_mode=tuple(names[mi[k]] for k in frm),
        to_mode=tuple(names[mi[k]] for k in to),
    )


def _windows(P: Problem) -> tuple[float, float]:
    """``(T, tail)``: the lengths that normalise ``J_e``, ``J_u`` (the horizon) and ``J_a`` (its last
    ``tail_fraction``), as in the paper's Section 5.2 (docs/lorenz.md)."""
    return P.t1 - P.t0, P.t1 - P.options.tail_start


def metrics_from(P: Problem, quad, peak_y, peak_u, switch_t, settle_t, t_final, n_switches=None,
                 min_gap=None) -> dict:
    """The metrics dict from the quadrature states ``(∫|y|², ∫|u|², ∫_tail |y|²)``.

    ``min_gap``: the shortest time between two switches if the engine tracked it (the numba kernel: the same
    differences ``t[i+1] - t[i]`` of the logged times, so the same value), else computed from ``switch_t``.
    """
    T, tail = _windows(P)
    if min_gap is not None:
        gap = float(min_gap)
        n_logged = len(switch_t)
    else:
        st = np.asarray(switch_t, dtype=float)
        gap = float(np.min(np.diff(st))) if st.shape[0] >= 2 else math.inf
        n_logged = st.shape[0]
    m = {
        "J_e": float(quad[0]) / T,
        "J_a": float(quad[2]) / tail,
        "J_u": float(quad[1]) / T,
        "peak_y": float(peak_y),
        "peak_u": float(peak_u),
        "n_switches": float(n_logged if n_switches is None else n_switches),
        "min_gap": gap,
        "t_final": float(t_final),
    }
    if P.options.settle_level is not None:
        m["settle_time"] = math.inf if settle_t is None else float(settle_t)
    return m


METRIC_NAMES = ("J_e", "J_a", "J_u", "peak_y", "peak_u", "min_gap", "t_final")
"""The per-run metrics of a batch (and ``settle_time`` when a settle level was given)."""
SAMPLED_METRIC_NAMES = ("n_samples", "noise_flips")
"""The batch columns a sampled supervisor adds (docs/sampled.md; a sweep keeps :data:`METRIC_NAMES` only)."""


@dataclass(frozen=True)
class BatchColumns:
    """What an engine's ``run_batch`` returns: per-run columns (run index first), read-only.

    ``metrics`` holds :data:`METRIC_NAMES` (and ``settle_time``); ``status_code`` indexes
    :data:`supervisory.core.result.STATUS_NAMES`; ``info`` the engine, method and workers.
    """

    metrics: Mapping[str, np.ndarray]
    n_switches: np.ndarray
    status_code: np.ndarray
    n_steps: np.ndarray
    n_rhs: np.ndarray
    initial_interval: np.ndarray
    final_interval: np.ndarray
    info: Mapping[str, Any]


def batch_metrics(P: Problem, int_y2, int_u2, int_tail_y2, peak_y, peak_u, min_gap, t_final, settle) -> dict:
    """The metric columns of a batch from per-run arrays: the divisions of :func:`metrics_from`, elementwise.

    ``settle`` holds NaN where ``|y|`` never settled (``inf`` in the result), and is ignored
    without a settle level.
    """
    T, tail = _windows(P)
    mets = {
        "J_e": int_y2 / T,
        "J_a": int_tail_y2 / tail,
        "J_u": int_u2 / T,
        "peak_y": np.array(peak_y, dtype=float),
        "peak_u": np.array(peak_u, dtype=float),
        "min_gap": np.array(min_gap, dtype=float),
        "t_final": np.array(t_final, dtype=float),
    }
    if P.options.settle_level is not None:
        st = np.array(settle, dtype=float)
        st[np.isnan(st)] = math.inf
        mets["settle_time"] = st
    return mets


def columns_from_results(P: Problem, results, info: dict) -> BatchColumns:
    """:class:`BatchColumns` of runs done one by one (their metrics as they are, status codes by name)."""
    R = len(results)
    names = list(METRIC_NAMES) + (["settle_time"] if P.options.settle_level is not None else []) + (
        list(SAMPLED_METRIC_NAMES) if P.sampling is not None else [])
    mets = {k: np.array([r.metrics[k] for r in results], dtype=float).reshape(R) for k in names}
    return BatchColumns(
        metrics=mets,
        n_switches=np.array([int(r.metrics["n_switches"]) for r in results], np.int64).reshape(R),
        status_code=np.array([STATUS_NAMES.index(r.status.value) for r in results], np.int64).reshape(R),
        n_steps=np.array([r.n_steps for r in results], np.int64).reshape(R),
        n_rhs=np.array([r.n_rhs for r in results], np.int64).reshape(R),
        initial_interval=np.array([r.initial_interval for r in results], np.int64).reshape(R),
        final_interval=np.array([r.final_interval for r in results], np.int64).reshape(R),
        info=info,
    )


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
