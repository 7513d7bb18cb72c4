"""The partition of the output norm: levels Δ_q, modes θ_q and entry levels χ_q."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .._validate import finite_float as _finite_float
from ..errors import ConfigError

__all__ = ["Partition"]


@dataclass(frozen=True, init=False)
class Partition:
    """A partition ``0 = Δ_0 < Δ_1 < … < Δ_M < Δ_{M+1} = ∞`` of the output norm.

    Interval ``q`` is ``[Δ_q, Δ_{q+1})`` (closed on the left), used with mode
    ``θ_q = modes[q]``.  Interval ``q < M`` may be *entered* only in its band
    ``[Δ_q, χ_q)``; ``[χ_q, Δ_{q+1})`` belongs to the hysteresis set ``N``.
    The last interval's band is ``[Δ_M, ∞)``.

    Parameters
    ----------
    levels
        ``[Δ_1, …, Δ_M]``: finite, strictly increasing, positive.  ``Δ_0 = 0`` is
        implied (a leading 0 is accepted and dropped).
    modes
        ``[θ_0, …, θ_M]``: ``M + 1`` mode names.
    entry
        Either a ratio ``r`` in ``(0, 1)`` giving ``χ_q = r·Δ_{q+1}`` (clipped up
        to ``Δ_q``, so that ``Δ_q ≤ χ_q`` always holds), or the ``M`` absolute
        entry levels ``χ_0, …, χ_{M-1}`` with ``Δ_q ≤ χ_q < Δ_{q+1}``.

    Attributes
    ----------
    levels : tuple of float
        ``(Δ_0 = 0, Δ_1, …, Δ_M)``.
    modes : tuple of str
    entry : tuple of float
        ``(χ_0, …, χ_{M-1})``.
    """

    levels: tuple[float, ...]
    modes: tuple[str, ...]
    entry: tuple[float, ...]
    entry_ratio: float | None

    def __init__(self, levels: Sequence[float], modes: Sequence[str], entry=0.99):
        if isinstance(levels, (str, bytes)) or not hasattr(levels, "__len__"):
            raise ConfigError("partition.levels", "must be a sequence of numbers")
        lv = [_finite_float(v, f"partition.levels[{i}]") for i, v in enumerate(levels)]
        offset = 0
        if lv and lv[0] == 0.0:
            lv = lv[1:]
            offset = 1
        if not lv:
            raise ConfigError("partition.levels", "needs at least one positive level Δ_1")
        for i, v in enumerate(lv):
            if v <= 0.0:
                raise ConfigError(f"partition.levels[{i + offset}]", f"must be > 0, got {v}")
            if i > 0 and v <= lv[i - 1]:
                raise ConfigError(
                    f"partition.levels[{i + offset}]",
                    f"levels must be strictly increasing, got {lv[i - 1]} then {v}",
                )
        M = len(lv)
        full = (0.0, *lv)
        if isinstance(modes, (str, bytes)) or not hasattr(modes, "__len__"):
            raise ConfigError("partition.modes", "must be a sequence of mode names")
        modes = tuple(modes)
        if len(modes) != M + 1:
            raise ConfigError(
                "partition.modes",
                f"needs {M + 1} mode names (one per interval) for {M} levels, got {len(modes)}",
            )
        for i, m in enumerate(modes):
            if not isinstance(m, str) or not m:
                raise ConfigError(f"partition.modes[{i}]", f"must be a non-empty string, got {m!r}")
        ratio: float | None
        if np.ndim(entry) == 0 and not isinstance(entry, (str, bytes)):
            ratio = _finite_float(entry, "partition.entry")
            if not 0.0 < ratio < 1.0:
                raise ConfigError("partition.entry", f"entry ratio must lie in (0, 1), got {ratio}")
            chi = tuple(max(full[q], ratio * full[q + 1]) for q in range(M))
        else:
            ratio = None
            if isinstance(entry, (str, bytes)) or not hasattr(entry, "__len__"):
                raise ConfigError("partition.entry", "must be a ratio or a sequence of entry levels")
            if len(entry) != M:
                raise ConfigError(
                    "partition.entry", f"needs {M} entry levels χ_0..χ_{M - 1}, got {len(entry)}"
                )
            chi = tuple(_finite_float(v, f"partition.entry[{q}]") for q, v in enumerate(entry))
            for q, c in enumerate(chi):
                if not full[q] <= c < full[q + 1]:
                    raise ConfigError(
                        f"partition.entry[{q}]",
                        f"χ_{q} = {c} must lie in [Δ_{q}, Δ_{q + 1}) = [{full[q]}, {full[q + 1]})",
                    )
        object.__setattr__(self, "levels", full)
        object.__setattr__(self, "modes", modes)
        object.__setattr__(self, "entry", chi)
        object.__setattr__(self, "entry_ratio", ratio)

    @property
    def M(self) -> int:
        """Number of finite positive levels (intervals are ``0..M``)."""
        return len(self.levels) - 1

    def interval_of(self, s: float) -> int:
        """Index ``q`` of the interval ``[Δ_q, Δ_{q+1})`` containing ``s``."""
        return int(np.searchsorted(np.asarray(self.levels), s, side="right") - 1)

    def band_of(self, s: float) -> int:
        """Index ``k`` of the entry band ``[Δ_k, χ_k)`` containing ``s``, or -1 (hysteresis set)."""
        q = self.interval_of(s)
        if q == self.M or s < self.entry[q]:
            return q
        return -1

    def check_modes(self, names) -> None:
        """Raise :class:`ConfigError` if a mode of the partition is not in ``names``."""
        names = set(names)
        for i, m in enumerate(self.modes):
            if m not in names:
                raise ConfigError(
                    f"partition.modes[{i}]",
                    f"unknown mode {m!r}; the system has {sorted(names)}",
                )

    def as_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """``(levels with Δ_0, entry)`` as float arrays (used by the engines)."""
        return np.asarray(self.levels, dtype=float), np.asarray(self.entry, dtype=float)
