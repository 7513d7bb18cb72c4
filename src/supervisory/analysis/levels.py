"""Entry levels and partitions from the modes' KL estimates.

Both supervisors, the dwell-time one (5) and the hysteresis one (28), switch into interval ``q``
only inside its entry band ``[Δ_q, χ_q)`` with ``χ_q = χ_{θ_q}(Δ_{q+1})`` and
``χ = β^{-1}(·, 0)``: from there the mode's estimate stays below ``Δ_{q+1}``.
:func:`entry_levels` computes the ``χ_q``; :func:`partition_from_bounds` builds the
:class:`~supervisory.Partition` and refuses empty entry bands.
"""

from __future__ import annotations

from typing import Mapping, Sequence

from ..core.partition import Partition
from ..errors import ConfigError
from .estimates import KLBound, _check_bounds_for

__all__ = [
    "entry_levels",
    "partition_from_bounds",
]


def entry_levels(levels: Sequence[float], modes: Sequence[str], bounds: Mapping[str, KLBound]) -> tuple[float, ...]:
    """Entry levels ``χ_q = χ_{θ_q}(Δ_{q+1})``, ``q = 0..M-1``, from the modes' bounds.

    ``levels`` is ``[Δ_1..Δ_M]`` (a leading 0 is dropped), ``modes`` is ``[θ_0..θ_M]``.
    No validity check: see :func:`partition_from_bounds`.
    """
    lv = [float(v) for v in levels]
    if lv and lv[0] == 0.0:
        lv = lv[1:]
    _check_bounds_for(modes, bounds)
    if len(modes) != len(lv) + 1:
        raise ConfigError("modes", f"needs {len(lv) + 1} modes for {len(lv)} levels, got {len(modes)}")
    return tuple(bounds[modes[q]].chi(lv[q]) for q in range(len(lv)))


def partition_from_bounds(levels: Sequence[float], modes: Sequence[str],
                          bounds: Mapping[str, KLBound]) -> Partition:
    """A :class:`~supervisory.Partition` whose entry levels are ``χ_{θ_q}(Δ_{q+1})``.

    Raises
    ------
    ConfigError
        When an entry band would be empty, ``χ_{θ_q}(Δ_{q+1}) <= Δ_q``, i.e. the
        mode's overshoot bound ``β_{θ_q}(Δ_q, 0)`` reaches ``Δ_{q+1}``: no start
        in interval ``q`` is then guaranteed to stay below ``Δ_{q+1}``.
    """
    chi = entry_levels(levels, modes, bounds)
    lv = [float(v) for v in levels]
    if lv and lv[0] == 0.0:
        lv = lv[1:]
    full = [0.0, *lv]
    for q, c in enumerate(chi):
        if q > 0 and c <= full[q]:
            b = bounds[modes[q]]
            raise ConfigError(
                f"partition.entry[{q}]",
                f"χ_{{{modes[q]}}}(Δ_{q + 1} = {full[q + 1]:g}) = {c:.6g} <= Δ_{q} = {full[q]:g}: "
                f"the entry band of interval {q} is empty (β_{{{modes[q]}}}(Δ_{q}, 0) = "
                f"{b.at0(full[q]):.6g} >= Δ_{q + 1}); widen the interval (Δ_{q + 1}/Δ_{q} must exceed "
                f"the overshoot factor) or use a mode with a smaller overshoot",
            )
    return Partition(lv, modes, entry=list(chi))
