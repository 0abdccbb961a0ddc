"""The obstacle depth's scalar route for legs of lines and arcs, against the general one.

:meth:`planner.heuristics.stretch._Obstacles.depth` measures a leg of lines and arcs only
(Dubins legs, legs holding a Dubins loop) against few circles by
:meth:`_Obstacles._line_arc_term`: the clearance screen's scalar kernel without its numpy
wrapping.  It claims the same term, bit for bit, as the general route (the circles
:meth:`_Obstacles._near` keeps, their :func:`~planner.heuristics.clearance.clearances`
margins, the numpy sum of those deeper than the verifier's tolerance).  Checked on random
legs among circles crossing them (often three or more at once), touching them to rounding,
and far; and on several legs at once, with the ranking bound and the memo.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.heuristics import clearance
from planner.heuristics.stretch import _Obstacles
from tests.test_stretch_depth_screen import (
    SAFETY_RADIUS,
    _circles_around,
    _Obstacle,
    _random_leg,
)


def _general_term(obs: _Obstacles, leg) -> float:  # noqa: ANN001
    """The general route's term of one leg (as :meth:`_Obstacles.depth` computes it for a
    leg the scalar route does not take)."""
    near = obs._near(leg)
    if not near.size:
        return 0.0
    margin = obs._clearances(leg, near)
    return float(np.sum(-margin[margin < -obs._tolerance[near]]))


@pytest.mark.parametrize("kind", ["dubins", "loop", "lines"])
def test_scalar_term_is_the_general_one_bit_for_bit(kind: str) -> None:
    rng = np.random.default_rng(4242 + {"dubins": 0, "loop": 1, "lines": 2}[kind])
    deep = several = 0
    for _ in range(300):
        leg = _random_leg(rng, kind)
        count = int(rng.integers(1, 12))
        obs = _Obstacles.of(
            [_Obstacle(c) for c in _circles_around(rng, leg, count, crossing_first=True)],
            SAFETY_RADIUS,
        )
        pieces = len(clearance.path_pieces(leg))
        term = obs._line_arc_term(leg)
        if len(obs._near_list(leg)) * pieces > clearance.SCALAR_PAIRS:
            assert term is None  # the general route's numpy kernel then
            continue
        assert term is not None
        reference = _general_term(obs, leg)
        assert term == reference
        assert obs.depth((leg,)) == reference
        deep += reference > 0.0
        margins = obs._screened_margins(leg)
        several += int(np.count_nonzero(margins < -obs._tolerance)) >= 3
    # Depths were found, and often three or more crossing circles (numpy's sum) at once.
    assert deep > 100 and several > 20


def test_other_legs_keep_the_general_route() -> None:
    rng = np.random.default_rng(99)
    for _ in range(40):
        leg = _random_leg(rng, "cc")
        obs = _Obstacles.of(
            [_Obstacle(c) for c in _circles_around(rng, leg, 4, crossing_first=True)], SAFETY_RADIUS
        )
        if any(p[0] == "K" for p in clearance.path_pieces(leg)) and obs._near_list(leg):
            assert obs._line_arc_term(leg) is None
        assert obs.depth((leg,)) == _general_term(obs, leg)


def test_many_legs_with_bound_and_memo_sum_the_general_terms() -> None:
    rng = np.random.default_rng(7)
    for _ in range(100):
        legs = [_random_leg(rng, str(rng.choice(["dubins", "loop"]))) for _ in range(3)]
        circles = [c for leg in legs for c in _circles_around(rng, leg, 2, crossing_first=True)]
        obs = _Obstacles.of([_Obstacle(c) for c in circles], SAFETY_RADIUS)
        terms = [_general_term(obs, leg) for leg in legs]
        total = 0.0
        for t in terms:
            total += t
        memo: dict[int, tuple[object, float]] = {}
        assert obs.depth(legs, math.inf, memo) == total
        assert [memo[id(leg)][1] for leg in legs] == terms
        assert obs.depth(legs, math.inf, memo) == total  # from the memo
        # With a bound: the partial sum once it reaches the bound, else the whole sum.
        bound = float(rng.uniform(0.0, max(total, 1e-3)))
        partial = 0.0
        for t in terms:
            if partial >= bound:
                break
            partial += t
        assert obs.depth(legs, bound) == partial
