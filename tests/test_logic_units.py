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
