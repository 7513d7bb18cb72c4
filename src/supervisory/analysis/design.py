"""Partition design: the optimal two-mode level of eq. (27) and a numerical search.

* :func:`optimal_switching_level` solves eq. (27) of the paper's example:
  for two modes with estimates ``β_1`` (used above the level) and ``β_0`` (below),
  ``Δ_ε(s) = argmin_{Δ ≤ s} {𝒯_1(s, Δ) + 𝒯_0(Δ, ε)}`` where ``𝒯_k(s, Δ)`` is the
  time for ``β_k(s, ·)`` to fall to ``Δ`` (0 when ``β_k(s, 0) <= Δ``).
* :func:`certified_levels` gives the smallest geometric levels for which
  Assumption 2 and non-empty entry bands hold for given bounds.
* :func:`design_partition` searches the levels (and optionally the entry ratio)
  of a supervisor to minimise a cost over sampled initial states, with the
  simulator in the loop (``scipy.optimize.minimize``, Nelder–Mead on a
  parametrisation that keeps the levels increasing and the ratio in (0, 1)).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .estimates import KLBound
from ..errors import ConfigError
from ..core.partition import Partition

__all__ = [
    "SwitchingLevel",
    "optimal_switching_level",
    "certified_levels",
    "DesignResult",
    "design_partition",
    "evaluate_cost",
    "COSTS",
]


# ---------------------------------------------------------------------------------------------
# eq. (27)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SwitchingLevel:
    """Solution of eq. (27) for one start ``s``.

    Attributes
    ----------
    s, eps
        Start and tolerance.
    level
        ``Δ_ε(s)``.
    time
        ``𝒯_1(s, Δ_ε) + 𝒯_0(Δ_ε, ε)``.
    time_upper, time_lower
        The two terms.
    time_upper_only, time_lower_only
        ``𝒯_1(s, ε)`` and ``𝒯_0(s, ε)`` (one mode all the way), for comparison.
    method
        ``"closed"`` (exponential bounds) or ``"numeric"``.
    """

    s: float
    eps: float
    level: float
    time: float
    time_upper: float
    time_lower: float
    time_upper_only: float
    time_lower_only: float
    method: str


def optimal_switching_level(upper: KLBound, lower: KLBound, s: float, eps: float, *,
                            method: str = "auto", n_grid: int = 200) -> SwitchingLevel:
    """Eq. (27): the level at which to switch from ``upper`` (mode 1) to ``lower`` (mode 0).

    Parameters
    ----------
    upper, lower
        The KL estimates of the mode used above the level and of the one used below.
    s
        The start ``|y(0)| > eps``.
    eps
        The convergence tolerance ``0 < eps``.
    method
        ``"auto"`` (closed form for two :class:`~supervisory.analysis.estimates.ExponentialKL`),
        ``"closed"`` or ``"numeric"`` (log-grid search refined by bounded scalar
        minimisation).

    Notes
    -----
    For exponential bounds ``k_i s e^{-r_i t}`` the objective is, on
    ``[ε/k_0, s]``, ``ln(k_1 s/Δ)/r_1 + ln(k_0 Δ/ε)/r_0``, affine in ``ln Δ``; below
    ``ε/k_0`` it is ``ln(k_1 s/Δ)/r_1``, decreasing.  The minimum is therefore at
    ``Δ = ε/k_0`` (the faster ``r_1`` wins) or at ``Δ = s`` (start with mode 0 at
    once): the exponential case never gives an interior level.  As printed, the
    objective charges ``𝒯_1(s, s) = ln(k_1)/r_1 > 0`` even for ``Δ = s`` (the
    estimate ``β_1(s, 0) = k_1 s`` exceeds ``s``), so "mode 0 all the way"
    (``time_lower_only``) is not among its candidates and may be shorter.
    """
    s = float(s)
    eps = float(eps)
    if not (eps > 0 and math.isfinite(eps)):
        raise ConfigError("eps", f"must be > 0, got {eps}")
    if not (s > 0 and math.isfinite(s)):
        raise ConfigError("s", f"must be > 0, got {s}")
    for nm, b in (("upper", upper), ("lower", lower)):
        if not isinstance(b, KLBound):
            raise ConfigError(nm, f"must be a KLBound, got {type(b).__name__}")

    def cost(D):
        a = upper.time_to(s, D)
        b = lower.time_to(D, eps)
        return a + b, a, b

    closed = upper.is_exponential and lower.is_exponential
    if method == "closed" and not closed:
        raise ConfigError("method", "the closed form needs two ExponentialKL bounds")
    if method not in ("auto", "closed", "numeric"):
        raise ConfigError("method", f"must be 'auto', 'closed' or 'numeric', got {method!r}")
    use_closed = method == "closed" or (method == "auto" and closed)
    kink = min(lower.chi(eps), s)
    if use_closed:
        cands = [kink, s]
        vals = [cost(D)[0] for D in cands]
        D = cands[int(np.argmin(vals))]
        m = "closed"
    else:
        from scipy.optimize import minimize_scalar

        lo = math.log(max(kink * 1e-3, 1e-300))
        grid = np.linspace(lo, math.log(s), n_grid)
        vals = np.array([cost(math.exp(g))[0] for g in grid])
        j = int(np.argmin(vals))
        a, b = grid[max(j - 1, 0)], grid[min(j + 1, n_grid - 1)]
        best_D, best_v = math.exp(grid[j]), float(vals[j])
        if b > a:
            res = minimize_scalar(lambda g: cost(math.exp(g))[0], bounds=(a, b), method="bounded",
                                  options=dict(xatol=1e-12))
            if res.fun < best_v:
                best_D, best_v = math.exp(res.x), float(res.fun)
        for D0 in (kink, s):  # the kinks of the objective
            if cost(D0)[0] <= best_v:
                best_D, best_v = D0, cost(D0)[0]
        D = best_D
        m = "numeric"
    tot, a, b = cost(D)
    return SwitchingLevel(s, eps, float(D), float(tot), float(a), float(b), float(upper.time_to(s, eps)),
                          float(lower.time_to(s, eps)), m)


def certified_levels(first_level: float, modes: Sequence[str], bounds: Mapping[str, KLBound], *,
                     slack: float = 1.05) -> tuple[float, ...]:
    """The smallest levels ``Δ_1 = first_level < Δ_2 < …`` satisfying Assumption 2 with entry bands.

    ``Δ_{q+1} = slack · max(β_{θ_q}(Δ_q, 0), β_{θ_{q-1}}(Δ_q, 0))`` for ``q >= 1``: the
    first term makes the entry band of interval ``q`` non-empty
    (``χ_{θ_q}(Δ_{q+1}) > Δ_q``), the second is Assumption 2 for ``q - 1``.

    Parameters
    ----------
    first_level
        ``Δ_1``.
    modes
        ``θ_0..θ_M`` (``M`` levels are returned).
    bounds
        Mode name → :class:`KLBound`.
    slack
        ``> 1``: how far above the strict limits.
    """
    if not slack > 1.0:
        raise ConfigError("slack", f"must be > 1, got {slack}")
    d1 = float(first_level)
    if not d1 > 0:
        raise ConfigError("first_level", f"must be > 0, got {first_level}")
    M = len(modes) - 1
    if M < 1:
        raise ConfigError("modes", "needs at least two modes (one level)")
    for m in modes:
        if m not in bounds:
            raise ConfigError(f"bounds[{m!r}]", "missing")
    lv = [d1]
    for q in range(1, M):
        lv.append(slack * max(bounds[modes[q]].at0(lv[-1]), bounds[modes[q - 1]].at0(lv[-1])))
    return tuple(lv)


# ---------------------------------------------------------------------------------------------
# numerical design
# ---------------------------------------------------------------------------------------------

COSTS = ("settle", "reach", "J_e+wJ_u", "settle+wJ_u")


def _first_reach(res, level: float) -> float:
    from .certificates import first_time_below

    return first_time_below(res, level)


def evaluate_cost(result, cost: str | Callable[[Any], float], *, eps: float = 0.05, weight: float = 0.05) -> float:
    """The cost of one run.

    ``"settle"``: time after which ``|y| <= eps`` for good (``metrics["settle_time"]``);
    ``"reach"``: first time ``|y| <= eps``; ``"J_e+wJ_u"``: ``J_e + weight·J_u``;
    ``"settle+wJ_u"``: ``settle + weight·J_u``; or a callable ``cost(result) -> float``.
    A time that is never reached counts as twice the horizon; a run that did not
    complete costs ``inf``.
    """
    if result.status.value != "completed":
        return math.inf
    T = float(result.t_span[1] - result.t_span[0])
    if callable(cost):
        return float(cost(result))
    m = result.metrics
    if cost in ("settle", "settle+wJ_u"):
        st = float(m.get("settle_time", math.nan))
        if math.isnan(st):
            raise ConfigError("cost", "the settle cost needs simulate(..., settle_level=eps)")
        base = st if math.isfinite(st) else 2.0 * T
        return base + (weight * float(m["J_u"]) if cost == "settle+wJ_u" else 0.0)
    if cost == "reach":
        t = _first_reach(result, eps)
        return t if math.isfinite(t) else 2.0 * T
    if cost == "J_e+wJ_u":
        return float(m["J_e"]) + weight * float(m["J_u"])
    raise ConfigError("cost", f"must be one of {list(COSTS)} or a callable, got {cost!r}")


@dataclass(frozen=True)
class DesignResult:
    """Result of :func:`design_partition`.

    Attributes
    ----------
    levels, entry, entry_ratio, modes
        The designed partition (``levels`` without ``Δ_0``).
    cost, initial_cost
        Mean cost over the sampled initial states: designed and initial (e.g. the paper's).
    per_run, initial_per_run
        The costs per initial state.
    cost_name, eps, weight
        The cost used.
    n_evaluations, elapsed
        Cost evaluations (each one simulation per initial state) and wall time [s].
    initial_levels, initial_entry_ratio
        The starting point.
    message
        The optimiser's message.
    """

    levels: tuple[float, ...]
    entry_ratio: float
    entry: tuple[float, ...]
    modes: tuple[str, ...]
    cost: float
    initial_cost: float
    per_run: tuple[float, ...]
    initial_per_run: tuple[float, ...]
    cost_name: str
    eps: float
    weight: float
    n_evaluations: int
    elapsed: float
    initial_levels: tuple[float, ...]
    initial_entry_ratio: float
    supervisor_kind: str
    dwell: Any = field(repr=False)
    message: str = ""

    @property
    def improvement(self) -> float:
        """Relative improvement ``1 - cost/initial_cost``."""
        return 1.0 - self.cost / self.initial_cost if self.initial_cost else math.nan

    def partition(self) -> Partition:
        return Partition(self.levels, self.modes, entry=self.entry_ratio)

    def supervisor(self):
        """The designed supervisor (same kind and dwell as the search)."""
        return _make_supervisor(self.supervisor_kind, self.partition(), self.dwell)

    def summary(self) -> dict[str, Any]:
        return dict(levels=list(self.levels), entry_ratio=self.entry_ratio, entry=list(self.entry),
                    modes=list(self.modes), cost=self.cost, initial_cost=self.initial_cost,
                    improvement=self.improvement, per_run=list(self.per_run),
                    initial_per_run=list(self.initial_per_run), cost_name=self.cost_name, eps=self.eps,
                    weight=self.weight, n_evaluations=self.n_evaluations, elapsed=self.elapsed,
                    initial_levels=list(self.initial_levels), initial_entry_ratio=self.initial_entry_ratio,
                    supervisor=self.supervisor_kind, message=self.message)


def _make_supervisor(kind: str, partition: Partition, dwell):
    from ..core.supervisors import DwellTimeSupervisor, HysteresisSupervisor

    if kind == "dwell":
        return DwellTimeSupervisor(partition, dwell)
    if kind == "hysteresis":
        return HysteresisSupervisor(partition)
    raise ConfigError("supervisor", f"must be 'dwell' or 'hysteresis', got {kind!r}")


def _encode(levels, ratio, with_ratio):
    lv = np.asarray(levels, float)
    z = [math.log(lv[0])] + [math.log(lv[i] / lv[i - 1] - 1.0) for i in range(1, lv.size)]
    if with_ratio:
        z.append(math.log(ratio / (1.0 - ratio)))
    return np.array(z)


def _decode(z, M, with_ratio, fixed_ratio):
    lv = [math.exp(z[0])]
    for i in range(1, M):
        lv.append(lv[-1] * (1.0 + math.exp(z[i])))
    ratio = 1.0 / (1.0 + math.exp(-z[M])) if with_ratio else fixed_ratio
    return tuple(lv), float(ratio)


def design_partition(system, modes: Sequence[str], x0s, t_span, *, initial_levels: Sequence[float],
                     entry_ratio: float = 0.9, optimize_entry: bool = True, supervisor: str = "dwell",
                     dwell=0.01, cost: str | Callable = "settle+wJ_u", eps: float = 0.05, weight: float = 0.05,
                     ratio_range: tuple[float, float] = (0.05, 0.99), max_evaluations: int = 150,
                     sim_options: Mapping[str, Any] | None = None) -> DesignResult:
    """Search the levels (and the entry ratio) minimising the mean cost over ``x0s``.

    Parameters
    ----------
    system
        The :class:`~supervisory.SwitchedSystem`.
    modes
        ``θ_0..θ_M`` (kept fixed).
    x0s
        Sampled initial states; the cost is their mean.
    t_span
        Horizon of each run.
    initial_levels, entry_ratio
        The starting point (e.g. the paper's partition); its cost is reported as
        ``initial_cost``.
    optimize_entry
        Also search the entry ratio (within ``ratio_range``).
    supervisor, dwell
        ``"dwell"`` (with ``dwell`` as for :class:`~supervisory.DwellTimeSupervisor`)
        or ``"hysteresis"``.
    cost, eps, weight
        See :func:`evaluate_cost`.
    max_evaluations
        Budget of cost evaluations (each is ``len(x0s)`` simulations).
    sim_options
        Passed to :func:`~supervisory.simulate` (``settle_level`` is set to ``eps``).

    Returns
    -------
    DesignResult
    """
    from scipy.optimize import minimize

    from ..simulation import simulate

    x0s = [np.asarray(x, float) for x in x0s]
    if not x0s:
        raise ConfigError("x0s", "is empty")
    modes = tuple(modes)
    M = len(modes) - 1
    init = tuple(float(v) for v in initial_levels)
    if len(init) != M:
        raise ConfigError("initial_levels", f"needs {M} levels for {M + 1} modes, got {len(init)}")
    Partition(init, modes, entry=entry_ratio)  # validates
    if isinstance(cost, str) and cost not in COSTS:
        raise ConfigError("cost", f"must be one of {list(COSTS)} or a callable, got {cost!r}")
    rlo, rhi = ratio_range
    if not 0.0 < rlo < rhi < 1.0:
        raise ConfigError("ratio_range", f"must satisfy 0 < lo < hi < 1, got {ratio_range}")
    opts = dict(rtol=1e-8, atol=1e-10, n_samples=401)
    opts.update(sim_options or {})
    opts["settle_level"] = eps
    n_eval = 0

    def run_costs(levels, ratio):
        part = Partition(levels, modes, entry=ratio)
        sup = _make_supervisor(supervisor, part, dwell)
        return [evaluate_cost(simulate(system, sup, x0, t_span, **opts), cost, eps=eps, weight=weight)
                for x0 in x0s]

    def objective(z):
        nonlocal n_eval
        levels, ratio = _decode(z, M, optimize_entry, entry_ratio)
        if optimize_entry and not rlo <= ratio <= rhi:
            return 1e9 + abs(ratio - min(max(ratio, rlo), rhi))
        if not all(math.isfinite(v) and v > 0 for v in levels):
            return 1e9
        n_eval += 1
        c = run_costs(levels, ratio)
        m = float(np.mean(c))
        return m if math.isfinite(m) else 1e9

    t0 = time.perf_counter()
    initial = run_costs(init, entry_ratio)
    z0 = _encode(init, entry_ratio, optimize_entry)
    # a simplex of moderate size: ±0.3 in log-level / logit
    simplex = [z0] + [z0 + 0.3 * np.eye(z0.size)[i] for i in range(z0.size)]
    res = minimize(objective, z0, method="Nelder-Mead",
                   options=dict(maxfev=max_evaluations, initial_simplex=np.array(simplex), xatol=1e-4, fatol=1e-6))
    levels, ratio = _decode(res.x, M, optimize_entry, entry_ratio)
    final = run_costs(levels, ratio)
    best = float(np.mean(final))
    init_mean = float(np.mean(initial))
    if not best < init_mean:  # the search did not improve: keep the start
        levels, ratio, final, best = init, float(entry_ratio), initial, init_mean
    part = Partition(levels, modes, entry=ratio)
    return DesignResult(tuple(levels), float(ratio), part.entry, modes, best, init_mean, tuple(final), tuple(initial),
                        cost if isinstance(cost, str) else getattr(cost, "__name__", "custom"), float(eps),
                        float(weight), n_eval, time.perf_counter() - t0, init, float(entry_ratio), supervisor,
                        dwell, str(res.message))
