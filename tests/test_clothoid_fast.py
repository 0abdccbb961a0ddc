"""The clothoid fast paths give the numbers of the routes they shortcut, bit for bit.

* :func:`planner.curves.clothoid.cc_word_measures` against the words of
  :func:`~planner.curves.clothoid.cc_words` (what the stretch's root-finds measured before);
* :func:`planner.heuristics.stretch._cc_measure` against the shortest of those words;
* :func:`~planner.curves.clothoid.cc_lengths_and_turning_at` with one peak for every pair
  against the same peak given once per pair;
* :func:`~planner.curves.clothoid.generalized_fresnel` on ready 1-D float arrays against
  the same values given as lists (its general conversions).

Cases are seeded random pose pairs (far apart, near, coincident, straight ahead, a full turn
away) and limits spanning an order of magnitude each way.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.curves.clothoid import (
    WORDS,
    CCTurnGeometry,
    cc_lengths_and_turning_at,
    cc_word_measures,
    cc_words,
    generalized_fresnel,
)
from planner.geometry import Pose
from planner.heuristics import stretch

#: Random cases per test: thousands, as the fast paths' claims are exact equality.
CASES = 3000


def _pose_pairs(rng: np.random.Generator, n: int) -> list[tuple[Pose, Pose]]:
    """Pose pairs of every kind a repair meets: random, close, coincident positions, the
    end straight ahead of the start, and the same pose turned by whole turns."""
    out = []
    for k in range(n):
        kind = k % 5
        a = Pose(*rng.uniform(-50.0, 50.0, 2), float(rng.uniform(-math.pi, math.pi)))
        if kind == 0:
            b = Pose(*rng.uniform(-50.0, 50.0, 2), float(rng.uniform(-4.0, 4.0)))
        elif kind == 1:
            b = Pose(*(np.array([a.x, a.y]) + rng.normal(0.0, 3.0, 2)), float(rng.normal(0, 2)))
        elif kind == 2:
            b = Pose(a.x, a.y, float(a.heading + rng.uniform(-math.pi, math.pi)))
        elif kind == 3:
            d = float(rng.uniform(0.0, 40.0))
            b = Pose(a.x + d * math.cos(a.heading), a.y + d * math.sin(a.heading), a.heading)
        else:
            b = Pose(a.x, a.y, a.heading + 2.0 * math.pi * float(rng.integers(-1, 2)))
        out.append((a, b))
    return out


def _limits(rng: np.random.Generator) -> tuple[float, float]:
    kappa = float(10.0 ** rng.uniform(-1.5, 0.0))
    return kappa, float(kappa * kappa * 10.0 ** rng.uniform(-1.0, 1.0))


def test_word_measures_are_the_words_numbers() -> None:
    rng = np.random.default_rng(20261213)
    found = absent = 0
    for a, b in _pose_pairs(rng, CASES):
        geo = CCTurnGeometry.from_limits(*_limits(rng))
        words = {w.word: w for w in cc_words(a, b, geo)}
        rows = cc_word_measures(a, b, geo)
        assert len(rows) == len(WORDS)
        for name, (length, turning) in zip(WORDS, rows, strict=True):
            if name in words:
                found += 1
                assert length == words[name].length
                assert turning == words[name].turning
            else:
                absent += 1
                assert length == math.inf and turning == math.inf
    # Both branches are exercised many times.
    assert found > CASES and absent > CASES


def _reference_measure(start, end, word, kappa, sigma):  # noqa: ANN001, ANN202
    """The measure as the stretch took it before: the shortest of ``cc_words`` by
    ``(length, word index)`` (of ``word`` only, when given) and its turning."""
    try:
        words = cc_words(start, end, stretch._cc_geometry(kappa, sigma))
    except ValueError:
        return math.inf, math.inf
    if word is not None:
        words = tuple(w for w in words if w.word == word)
    if not words:
        return math.inf, math.inf
    best = min(words, key=lambda w: (w.length, WORDS.index(w.word)))
    return best.length, best.turning


def test_stretch_measure_is_the_shortest_word() -> None:
    rng = np.random.default_rng(7)
    for a, b in _pose_pairs(rng, CASES // 3):
        kappa, sigma = _limits(rng)
        seen: dict = {}
        for word in (None, *WORDS):
            want = _reference_measure(a, b, word, kappa, sigma)
            assert stretch._cc_measure(a, b, word, kappa, sigma) == want
            # With the shared memo of a leg's knobs: the first call fills it, the others
            # read it, and every answer is the same.
            assert stretch._cc_measure(a, b, word, kappa, sigma, seen) == want
        assert list(seen) == [kappa]


def test_stretch_measure_rejected_poses_are_infinite() -> None:
    good = Pose(1.0, 2.0, 0.5)
    seen: dict = {}
    # What the word table rejects (ValueError: not a Pose) is joined by no word, remembered.
    assert stretch._cc_measure((0.0, 0.0, 0.0), good, None, 0.2, 0.04, seen) == (
        math.inf,
        math.inf,
    )
    assert seen == {0.2: None}
    assert stretch._cc_measure((0.0, 0.0, 0.0), good, "LSL", 0.2, 0.04, seen) == (
        math.inf,
        math.inf,
    )
    with pytest.raises(ValueError, match="start must be a Pose"):
        cc_word_measures((0.0, 0.0, 0.0), good, CCTurnGeometry.from_limits(0.2, 0.04))


def test_one_peak_for_all_pairs_is_the_per_pair_peak() -> None:
    rng = np.random.default_rng(11)
    for trial in range(12):
        pairs = _pose_pairs(rng, CASES // 6)
        starts = np.array([a.to_list() for a, _ in pairs])
        ends = np.array([b.to_list() for _, b in pairs])
        kappa, sigma = _limits(rng)
        words = None if trial % 2 else [WORDS[int(k)] for k in rng.integers(0, 9, len(pairs))]
        one = cc_lengths_and_turning_at(starts, ends, kappa, sigma, word=words)
        each = cc_lengths_and_turning_at(
            starts, ends, np.full(len(pairs), kappa), sigma, word=words
        )
        for field in ("length", "turning", "word_index"):
            assert np.array_equal(getattr(one, field), getattr(each, field), equal_nan=True)
        assert np.isfinite(one.length).any()


def test_one_peak_still_checked() -> None:
    rows = np.zeros((2, 3))
    rows[1, 0] = 5.0
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="kappa"):
            cc_lengths_and_turning_at(rows[:1], rows[1:], bad, 1.0)


def test_fresnel_arrays_as_lists() -> None:
    rng = np.random.default_rng(3)
    for n in (1, 2, 7, 32, 200):
        for scale in (0.1, 3.0, 40.0):  # the Gauss rule, and past it (series, Fresnel form)
            a, b, c = rng.normal(0.0, scale, (3, n))
            want = generalized_fresnel(a.tolist(), b.tolist(), c.tolist())
            assert np.array_equal(generalized_fresnel(a, b, c), want)
            # Strided views (rows of a transposed table, as the screens pass them).
            table = np.stack([a, b, c], axis=1)
            got = generalized_fresnel(table[:, 0], table[:, 1], table[:, 2])
            assert np.array_equal(got, want)
    # Shapes that need broadcasting still take the general route.
    z = generalized_fresnel(np.array([0.5, 1.0]), np.array([0.25]), 0.0)
    assert z.shape == (2,)
    assert np.array_equal(z, generalized_fresnel([0.5, 1.0], [0.25, 0.25], [0.0, 0.0]))


def test_fresnel_fast_route_is_exact_against_quadrature() -> None:
    """An independent check of the values on the fast route: the integral by a fine
    composite Simpson rule (error ~1e-13 at these rates)."""
    rng = np.random.default_rng(5)
    a, b, c = rng.uniform(-4.0, 4.0, (3, 50))
    got = generalized_fresnel(a, b, c)
    tau = np.linspace(0.0, 1.0, 20001)
    weights = np.ones_like(tau)
    weights[1:-1:2], weights[2:-1:2] = 4.0, 2.0
    weights /= 3.0 * (len(tau) - 1)
    phase = 0.5 * a[:, None] * tau * tau + b[:, None] * tau + c[:, None]
    want = np.exp(1j * phase) @ weights
    assert np.max(np.abs(got - want)) < 1e-11
