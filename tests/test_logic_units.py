"""Unit tests of the supervisor rules in ``engine.logic`` (the functions both engines run).

They kill the mutants of ``make mutation`` that the simulation tests cannot reach or cannot tell
(docs/testing.md): the parabola detectors ``peak_candidate``/``peak_candidates`` (the second runs
only in the compiled engine, which the mutation run cannot use), ``peak_window``,
``next_sample_level``, ``norm2`` and the targets of ``dwell_guards``.  References: a parabola
fitted with ``numpy.polyfit``, ``math.sqrt``/``math.hypot``, and the rules as docs/numerics.md
states them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from supervisory.engine import logic

LEVELS = np.array([0.0, 1.0, 2.0])
ENTRY = np.array([0.5, 1.5])


def _reference_candidate(t, s, level, sign):
    """The detector's rule from a fitted parabola: vertex inside [t0, t2], beyond level ∓ margin."""
    if not math.isfinite(level):
        return False
    a, b, c = np.polyfit(np.asarray(t) - t[1], s, 2)
    if (sign > 0 and not a < 0) or (sign < 0 and not a > 0):
        return False
    tv = -b / (2 * a) + t[1]
    if tv < t[0] or tv > t[2]:
        return False
    v = c - b * b / (4 * a)
    margin = abs(s[1] - s[0]) + abs(s[2] - s[1])
    return v >= level - margin if sign > 0 else v <= level + margin


def _random_triples(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        t0 = rng.uniform(-5, 5)
        h0, h1 = rng.uniform(0.01, 1.0, 2)
        t = (t0, t0 + h0, t0 + h0 + h1)
        s = tuple(rng.uniform(0.0, 3.0, 3))
        yield t, s, rng.uniform(-1.0, 4.0)


def _decisive(t, s, level, sign):
    """Away from the rule's boundaries (the fit and the closed formula differ in the last bits)."""
    a, b, c = np.polyfit(np.asarray(t) - t[1], s, 2)
    if abs(a) < 1e-6:
        return False
    tv = -b / (2 * a) + t[1]
    v = c - b * b / (4 * a)
    margin = abs(s[1] - s[0]) + abs(s[2] - s[1])
    edge = level - margin if sign > 0 else level + margin
    return min(abs(tv - t[0]), abs(tv - t[2])) > 1e-6 and abs(v - edge) > 1e-6 * max(1.0, abs(v))


def test_peak_candidate_matches_the_fitted_parabola():
    """Kills the arithmetic and boundary mutants of ``peak_candidate`` (curvature, slope, vertex, margin)."""
    n = 0
    for t, s, level in _random_triples(4000, 1):
        for sign in (1, -1):
            if _decisive(t, s, level, sign):
                assert logic.peak_candidate(*t, *s, level, sign) == _reference_candidate(t, s, level, sign), (t, s)
                n += 1
    assert n > 6000


def test_peak_candidates_is_both_detectors_at_once():
    """Kills the mutants of ``peak_candidates`` (only the compiled engine calls it; same rule as above)."""
    n = 0
    for t, s, level in _random_triples(4000, 2):
        hi, lo = level, level - 1.5
        if _decisive(t, s, hi, 1) and _decisive(t, s, lo, -1):
            assert logic.peak_candidates(*t, *s, lo, hi) == (_reference_candidate(t, s, hi, 1),
                                                             _reference_candidate(t, s, lo, -1)), (t, s)
            n += 1
    assert n > 2500
    # guards off (infinite levels), flat or degenerate triples
    assert logic.peak_candidates(0.0, 1.0, 2.0, 1.0, 2.0, 1.0, -math.inf, math.inf) == (False, False)
    assert logic.peak_candidates(0.0, 1.0, 2.0, 1.0, 2.0, 1.0, -math.inf, 1.9) == (True, False)
    assert logic.peak_candidates(0.0, 1.0, 2.0, 1.0, 2.0, 1.0, 0.5, math.inf) == (False, False)
    assert logic.peak_candidates(0.0, 1.0, 2.0, 2.0, 1.0, 2.0, 1.1, math.inf) == (False, True)
    assert logic.peak_candidates(0.0, 1.0, 2.0, 1.0, 1.0, 1.0, 0.5, 1.5) == (False, False)
    assert logic.peak_candidates(0.0, 0.0, 2.0, 1.0, 2.0, 1.0, 0.5, 1.5) == (False, False)
    assert logic.peak_candidate(0.0, 1.0, 1.0, 1.0, 2.0, 1.0, 1.5, 1) is False


def test_peak_window():
    """Kills the mutants of ``peak_window``: where a continuous maximum above the level may lie."""
    nan2 = lambda w: all(math.isnan(v) for v in w)  # noqa: E731
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    assert nan2(logic.peak_window(t, np.array([1.0]), 1, 0.5))
    # two points: searched whole when the larger end reaches the level
    assert logic.peak_window(t, np.array([1.0, 2.0]), 2, 2.0) == (0.0, 1.0)
    assert logic.peak_window(t, np.array([2.0, 1.0]), 2, 2.0) == (0.0, 1.0)
    assert nan2(logic.peak_window(t, np.array([1.0, 2.0]), 2, 2.5))
    # a hump around the middle point: the window is its two neighbours' interval
    s = np.array([0.0, 1.5, 1.9, 1.5, 0.0])
    assert logic.peak_window(t, s, 5, 1.9) == (1.0, 3.0)
    # the maximum at the first point (kept one point inside): the triple 0, 1, 2, vertex before t0
    s = np.array([2.0, 1.5, 0.5, 0.2, 0.1])
    assert nan2(logic.peak_window(t, s, 5, 2.0))
    # a maximum just after t0 (vertex inside [t0, t2]) and at the end (vertex beyond t4: none)
    s = np.array([1.9, 2.0, 1.0, 0.5, 0.2])
    assert logic.peak_window(t, s, 5, 2.0) == (0.0, 2.0)
    s = np.array([0.1, 0.5, 1.0, 1.5, 2.0])
    assert nan2(logic.peak_window(t, s, 5, 2.0))
    s = np.array([0.1, 0.5, 1.0, 2.0, 1.9])
    assert logic.peak_window(t, s, 5, 2.0) == (2.0, 4.0)
    # only the first cnt points count
    assert nan2(logic.peak_window(t, np.array([0.1, 0.5, 1.0, 5.0, 0.0]), 3, 1.0))
    # a tie at the top: the first of the equal points is the maximum (kills `>` → `>=` in the argmax)
    s = np.array([1.0, 2.0, 2.0, 1.0, 0.0])
    assert logic.peak_window(t, s, 5, 2.0) == (0.0, 2.0)
    # a hump well below the peak so far is no candidate
    assert nan2(logic.peak_window(t, np.array([0.0, 1.5, 1.9, 1.5, 0.0]), 5, 10.0))


def test_next_sample_level():
    """Kills the mutants of ``next_sample_level`` (the last index with ``s >= level``, else -1)."""
    assert logic.next_sample_level(np.array([0.5, 1.2, 0.8, 1.5, 0.2]), 1.0) == 3
    assert logic.next_sample_level(np.array([1.0, 0.5]), 1.0) == 0  # equality counts
    assert logic.next_sample_level(np.array([0.5, 0.2]), 1.0) == -1
    assert logic.next_sample_level(np.array([2.0, 2.0, 2.0]), 1.0) == 2


@pytest.mark.parametrize("seed", range(3))
def test_norm2_is_the_plain_formula_in_the_normal_range(seed):
    """Kills the mutants of ``norm2``'s range test: in the normal range it is exactly ``sqrt(Σ y_i²)``."""
    rng = np.random.default_rng(seed)
    for _ in range(500):
        y = rng.uniform(-3, 3, rng.integers(1, 5)) * 10.0 ** rng.integers(-100, 100)
        acc = 0.0
        for v in y:
            acc += v * v
        assert logic.norm2(y) == math.sqrt(acc)
    y = np.array([1.0714219706003563, 0.8693748611557871])
    assert logic.norm2(y) == math.sqrt(y[0] * y[0] + y[1] * y[1])


def test_norm2_outside_the_normal_range():
    """Scaled by ``max|y_i|`` where the squares underflow or overflow: still ``hypot`` to an ulp or two."""
    for y in ([1e-160, 1e-160], [3e-200, -4e-200], [1e200, 1e200], [-3e160, 4e160], [5e-324, 0.0], [1e308, 1e308]):
        ref = math.hypot(*y)
        assert logic.norm2(np.array(y)) == pytest.approx(ref, rel=4e-16), y
    assert logic.norm2(np.zeros(3)) == 0.0
    assert logic.norm2(np.zeros(0)) == 0.0
    assert logic.norm2(np.array([math.inf, 1.0])) == math.inf
    assert math.isnan(logic.norm2(np.array([math.nan, 1.0])))


def test_dwell_guards_targets():
    """Kills the mutants of ``dwell_guards``' targets: ``NO_TARGET`` (-1) when a guard is off; ``χ_b <= s``."""
    assert logic.dwell_guards(LEVELS, ENTRY, 0, 0.2) == (-math.inf, logic.NO_TARGET, 1.0, 1)
    assert logic.dwell_guards(LEVELS, ENTRY, 2, 3.0) == (1.5, 1, math.inf, logic.NO_TARGET)
    # s exactly on χ_1 in interval 2: the band of 1 lies just below, its guard is χ_1 itself
    assert logic.dwell_guards(LEVELS, ENTRY, 2, 1.5) == (1.5, 1, math.inf, logic.NO_TARGET)
    # a cell of the hysteresis set of another interval: [χ_0, Δ_1) seen from interval 2
    assert logic.dwell_guards(LEVELS, ENTRY, 2, 0.7) == (0.5, 0, 1.0, 1)
    assert logic.hysteresis_guards(LEVELS, ENTRY, 0) == (-math.inf, logic.NO_TARGET, 1.0, 1)
    assert logic.hysteresis_guards(LEVELS, ENTRY, 2) == (1.5, 1, math.inf, logic.NO_TARGET)


def test_interval_and_band():
    """``interval_of`` (closed on the left) and ``band_of`` (-1 in the hysteresis set) on the level grid."""
    assert [logic.interval_of(LEVELS, s) for s in (0.0, 0.99, 1.0, 1.99, 2.0, 9.0)] == [0, 0, 1, 1, 2, 2]
    assert [logic.band_of(LEVELS, ENTRY, s) for s in (0.0, 0.49, 0.5, 1.0, 1.49, 1.5, 2.0, 9.0)] == \
        [0, 0, -1, 1, 1, -1, 2, 2]


# --- run 5 (docs/testing.md): the boundaries of the detectors and of norm2's range ------------------------
# Exact parabolas through (0, 1, 2): s = 1 - t²/4 (vertex at t0, value 1), its mirror image (vertex at
# t2), s = t²/4 and its mirror image (convex, vertex value 0), s = (1/2, 1, 1/2) and (3/2, 1, 3/2)
# (vertex at t1, value 1, margin 1).  Every number below is a short binary fraction, so the detectors'
# arithmetic is exact and the reference values are the closed forms.


def test_peak_detectors_with_the_guard_off():
    """A guard that is off (level ``±inf``) never asks for a refinement, whatever the samples.

    Kills: ``peak_candidate``'s ``if not math.isfinite(level): return False`` → ``return True``.
    """
    assert logic.peak_candidate(0.0, 1.0, 2.0, 0.5, 1.0, 0.5, math.inf, 1) is False
    assert logic.peak_candidate(0.0, 1.0, 2.0, 1.5, 1.0, 1.5, -math.inf, -1) is False
    # convex samples with the lo guard off and the hi guard on: neither detector holds
    assert logic.peak_candidates(0.0, 1.0, 2.0, 2.0, 1.0, 2.0, -math.inf, 1.5) == (False, False)


def test_peak_detectors_on_degenerate_triples():
    """Two equal times (``h0 = 0`` or ``h1 = 0``) or collinear samples (no vertex): no candidate, no error.

    Kills: ``h0 <= 0.0`` → ``h0 < 0.0`` in ``peak_candidate`` and ``h1 <= 0.0`` → ``h1 < 0.0`` in
    ``peak_candidates`` (a division by the zero spacing), and ``not c < 0.0`` → ``not c <= 0.0``, ``not c > 0.0``
    → ``not c >= 0.0`` in ``peak_candidate`` (a division by the zero curvature of collinear samples).
    """
    assert logic.peak_candidate(0.0, 0.0, 2.0, 1.0, 2.0, 1.0, 1.5, 1) is False
    assert logic.peak_candidate(0.0, 0.0, 2.0, 2.0, 1.0, 2.0, 1.5, -1) is False
    assert logic.peak_candidates(0.0, 1.0, 1.0, 1.0, 2.0, 1.0, 0.5, 1.5) == (False, False)
    for sign in (1, -1):
        assert logic.peak_candidate(0.0, 1.0, 2.0, 0.0, 1.0, 2.0, 1.5, sign) is False
        assert logic.peak_candidate(0.0, 1.0, 2.0, 2.0, 1.0, 0.0, 0.5, sign) is False


@pytest.mark.parametrize("s, sign", [((1.0, 0.75, 0.0), 1), ((0.0, 0.75, 1.0), 1),
                                     ((0.0, 0.25, 1.0), -1), ((1.0, 0.25, 0.0), -1)],
                         ids=["max at t0", "max at t2", "min at t0", "min at t2"])
def test_peak_detectors_vertex_on_the_ends_of_the_window(s, sign):
    """The vertex may lie anywhere in the closed ``[t0, t2]`` (docstring), its ends included.

    ``1 - t²/4`` on ``t = 0, 1, 2`` has its maximum 1 at ``t0``; the detector (margin 1) flags it for a
    level up to 2.  The same for the mirror image (vertex at ``t2``) and the convex ``t²/4`` (minimum 0,
    flagged for a lo level down to -1).

    Kills: ``tv < t0`` → ``tv <= t0`` and ``tv > t2`` → ``tv >= t2`` in ``peak_candidate`` and ``peak_candidates``.
    """
    level = 1.5 if sign > 0 else -0.5
    assert logic.peak_candidate(0.0, 1.0, 2.0, *s, level, sign) is True
    lo, hi = (-math.inf, level) if sign > 0 else (level, math.inf)
    assert logic.peak_candidates(0.0, 1.0, 2.0, *s, lo, hi) == ((True, False) if sign > 0 else (False, True))
    # beyond the reach of the margin it is no candidate (the rule is live on these samples)
    far = 2.5 if sign > 0 else -1.5
    assert logic.peak_candidate(0.0, 1.0, 2.0, *s, far, sign) is False


def test_peak_detectors_value_on_the_margin():
    """A vertex value exactly ``level ∓ margin`` is a candidate: the detector is conservative (a false
    candidate costs one refinement, a missed one a missed switch), so its boundary is included.

    ``(1/2, 1, 1/2)``: vertex value 1, margin 1, a candidate for the hi level 2 and not for ``2 + 2⁻⁴⁰``;
    ``(3/2, 1, 3/2)``: vertex value 1, a candidate for the lo level 0 and not for ``-2⁻⁴⁰``.

    Kills: ``v >= level - margin`` → ``>``, ``v <= level + margin`` → ``<`` in ``peak_candidate``, and the same
    two in ``peak_candidates``.
    """
    eps = 2.0 ** -40
    hump, dip = (0.5, 1.0, 0.5), (1.5, 1.0, 1.5)
    assert logic.peak_candidate(0.0, 1.0, 2.0, *hump, 2.0, 1) is True
    assert logic.peak_candidate(0.0, 1.0, 2.0, *hump, 2.0 + eps, 1) is False
    assert logic.peak_candidate(0.0, 1.0, 2.0, *dip, 0.0, -1) is True
    assert logic.peak_candidate(0.0, 1.0, 2.0, *dip, -eps, -1) is False
    assert logic.peak_candidates(0.0, 1.0, 2.0, *hump, -math.inf, 2.0) == (True, False)
    assert logic.peak_candidates(0.0, 1.0, 2.0, *hump, -math.inf, 2.0 + eps) == (False, False)
    assert logic.peak_candidates(0.0, 1.0, 2.0, *dip, 0.0, math.inf) == (False, True)
    assert logic.peak_candidates(0.0, 1.0, 2.0, *dip, -eps, math.inf) == (False, False)


def _scaled_norm(y):
    m = max(abs(v) for v in y)
    return m * math.sqrt(sum((v / m) * (v / m) for v in y))


@pytest.mark.parametrize("y", [(4.028121134904342e-146, 9.152826892416187e-146),
                               (6.014590623519218e+144, 7.9890362141797e+144)], ids=["1e-290", "1e290"])
def test_norm2_on_the_ends_of_the_normal_range(y):
    """``Σ y_i²`` exactly ``1e-290`` (resp. ``1e290``): outside the open range ``(1e-290, 1e290)`` where the
    plain formula is used (docstring), so the result is the scaled formula, which differs from the plain
    ``sqrt(Σ y_i²)`` in the last bit for these two vectors.

    Kills: ``acc > 1e-290`` → ``acc >= 1e-290`` and ``acc < 1e290`` → ``acc <= 1e290`` in ``norm2``.
    """
    acc = y[0] * y[0] + y[1] * y[1]
    assert acc in (1e-290, 1e290)
    assert _scaled_norm(y) != math.sqrt(acc)
    assert logic.norm2(np.array(y)) == _scaled_norm(y)
