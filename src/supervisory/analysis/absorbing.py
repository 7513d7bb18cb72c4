"""Absorbing sets from a Lyapunov comparison inequality, and bounding spheres of sampled sets.

Generic pieces used by case studies whose modes need an a-priori bound on the state (the
Lorenz synchronisation of Section 5.2 bounds the "new disturbances" of its controls (37), (38)
through such a set):

* :class:`ComparisonBound`: if ``V' <= -a V + b`` (``a > 0``, ``b >= 0``) along the solutions,
  then ``V(t) <= b/a + (V(0) - b/a) e^{-a t}`` (comparison lemma); every sublevel set
  ``{V <= c}`` with ``c >= b/a`` is forward invariant and ``{V <= (1 + η) b/a}`` is entered by
  the time :meth:`ComparisonBound.entry_time` gives.
* :func:`bounding_sphere`: a sphere containing a finite set of points (Ritter's algorithm,
  refined), the numerical "sphere strictly containing the attractor" of the paper's footnote
  when the points are a long trajectory after its transient.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError
from ._common import _pos_float

__all__ = [
    "ComparisonBound",
    "BoundingSphere",
    "bounding_sphere",
]


@dataclass(frozen=True)
class ComparisonBound:
    """The comparison bound of ``V' <= -a V + b``.

    Attributes
    ----------
    a, b
        ``a > 0``, ``b >= 0``.
    """

    a: float
    b: float

    def __post_init__(self):
        object.__setattr__(self, "a", _pos_float(self.a, "comparison.a"))
        object.__setattr__(self, "b", _pos_float(self.b, "comparison.b", allow_zero=True))

    @property
    def limit(self) -> float:
        """``b/a``: the level every solution approaches (``limsup V <= b/a``)."""
        return self.b / self.a

    def level(self, V0, t):
        """``b/a + (V0 - b/a) e^{-a t}``: an upper bound of ``V(t)`` given ``V(0) = V0``."""
        V0 = np.asarray(V0, dtype=float)
        t = np.asarray(t, dtype=float)
        out = self.limit + (V0 - self.limit) * np.exp(-self.a * t)
        return float(out) if out.ndim == 0 else out

    def entry_time(self, V0: float, level: float) -> float:
        """The time after which ``V(t) <= level`` is guaranteed (``0`` if ``V0 <= level``).

        Raises :class:`ConfigError` for ``level <= b/a`` when ``V0 > level`` (never guaranteed).
        """
        V0, level = float(V0), float(level)
        if V0 <= level:
            return 0.0
        if not level > self.limit:
            raise ConfigError("level", f"must exceed b/a = {self.limit:.6g} to be entered in finite time")
        return math.log((V0 - self.limit) / (level - self.limit)) / self.a

    def as_dict(self) -> dict[str, Any]:
        return dict(a=self.a, b=self.b, limit=self.limit)


@dataclass(frozen=True)
class BoundingSphere:
    """A sphere containing a set of points.

    Attributes
    ----------
    center, radius
        The sphere.
    n_points
        How many points it contains (all of them).
    extent
        Per coordinate ``(min, max)`` of the points.
    diameter_lower
        ``max`` distance between a point and the point farthest from it found by the
        algorithm: a lower bound of the set's diameter (``<= 2 radius``).
    """

    center: tuple[float, ...]
    radius: float
    n_points: int
    extent: tuple[tuple[float, float], ...]
    diameter_lower: float

    def as_dict(self) -> dict[str, Any]:
        return dict(center=list(self.center), radius=self.radius, n_points=self.n_points,
                    extent=[list(e) for e in self.extent], diameter_lower=self.diameter_lower)


def bounding_sphere(points, *, refine: int = 200) -> BoundingSphere:
    """A small sphere containing all ``points`` (shape ``(N, n)``).

    Ritter's algorithm (two farthest-point sweeps, then growing the sphere over the points
    outside it) followed by ``refine`` steps of the Bădoiu–Clarkson iteration (move the centre
    toward the farthest point by ``1/(k+1)`` of the distance), keeping the best sphere.  The
    result always contains every point (its radius is the largest distance from its centre);
    it is within a few per cent of the smallest enclosing sphere, which is all the footnote's
    "sphere strictly containing the attractor" needs.
    """
    P = np.asarray(points, dtype=float)
    if P.ndim != 2 or P.shape[0] == 0 or not np.all(np.isfinite(P)):
        raise ConfigError("points", "must be a non-empty finite array of shape (N, n)")
    p0 = P[0]
    a = P[int(np.argmax(np.sum((P - p0) ** 2, axis=1)))]
    da = np.sqrt(np.sum((P - a) ** 2, axis=1))
    jb = int(np.argmax(da))
    b = P[jb]
    diam_lo = float(da[jb])
    c = 0.5 * (a + b)
    r = 0.5 * diam_lo
    dist = np.sqrt(np.sum((P - c) ** 2, axis=1))
    for j in np.nonzero(dist > r)[0]:  # Ritter's growing pass
        d = float(np.linalg.norm(P[j] - c))
        if d > r:
            new_r = 0.5 * (r + d)
            c = c + (d - new_r) / d * (P[j] - c)
            r = new_r
    best_c, best_r = c.copy(), float(np.max(np.sqrt(np.sum((P - c) ** 2, axis=1))))
    cc = best_c.copy()
    for k in range(1, int(refine) + 1):
        dd = np.sum((P - cc) ** 2, axis=1)
        j = int(np.argmax(dd))
        rr = math.sqrt(float(dd[j]))
        if rr < best_r:
            best_c, best_r = cc.copy(), rr
        cc = cc + (P[j] - cc) / (k + 1.0)
    best_r = float(np.max(np.sqrt(np.sum((P - best_c) ** 2, axis=1))))  # contains every point exactly
    ext = tuple((float(lo), float(hi)) for lo, hi in zip(P.min(axis=0), P.max(axis=0)))
    return BoundingSphere(tuple(float(v) for v in best_c), best_r, int(P.shape[0]), ext, diam_lo)
