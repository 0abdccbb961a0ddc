"""Near-loops in the Dubins proof of failure's length bound (curvature._csc_length_bound).

The proof (:func:`planner.heuristics.curvature._dubins_separated`) keeps every leg the
stepwise repair can visit in the ellipse of the bound's length, so the bound must not be
shorter than any such leg.  The danger is an arc sweep just below a full turn: taken as a
rounded zero it drops ``2 pi r`` from the word, and where that word is the least one of its
pair of end radii (the pairs' other words infeasible, as happens when the poses are a hair
apart and the straight is shorter than about ``2 r eps``) the bound falls far below the legs.

The cases are built by hand geometry: a CSC word from a start pose with one arc of sweep
``2 pi - eps``, its end pose computed here (not by dubins).  The references are that hand
length and ``dubins.shortest_with_radii`` / ``dubins.path``, not the bound's own numpy code.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from test_dubins_separation import KAPPA, LENGTH_BOUND_TOLERANCE, _lattice

from planner.curves import dubins
from planner.geometry import Pose
from planner.heuristics import curvature

TAU = 2.0 * math.pi
#: The repair's default curvature lattice (every curvature an arc can have in the loop).
LATTICE = _lattice(curvature.DEFAULT_CURVATURE_RATIO * KAPPA, curvature.DEFAULT_CURVATURE_STEPS, 64)
#: How far below a full turn the near-loops sit (log-uniform).  Below ~1e-6 no near-loop
#: with unequal radii is the least word its pair counts (its straight, under ``2 r eps``,
#: is then within CSC_FEASIBLE_RTOL of touching and the bound leaves the word out); above
#: 1e-1 the arc is no longer "near" a full turn.
LOOP_GAP = (1e-6, 1e-1)
#: Random near-loop cases on a pair of unequal lattice curvatures, and on the full lattice.
PAIR_CASES = 400
LATTICE_CASES = 40
#: Two lengths of one word (the hand one, dubins', the bound's) agree to this relative
#: error: the closed forms' rounding on these poses (a few ulps of ~50, ~1e-15 relative)
#: with room for the sqrt-sensitivity of a tangent whose straight is ~1e-6 of the radii.
SAME_LENGTH_RTOL = 1e-9


def _arc(x: float, y: float, h: float, d: int, r: float, sweep: float) -> tuple[float, ...]:
    """End of an arc of radius ``r`` turning ``d`` (+1 left, -1 right) by ``sweep``."""
    cx, cy = x - d * r * math.sin(h), y + d * r * math.cos(h)
    h2 = h + d * sweep
    return cx + d * r * math.sin(h2), cy - d * r * math.cos(h2), h2


def _word_end(
    a: Pose, word: str, r1: float, sweep1: float, line: float, r2: float, sweep2: float
) -> Pose:
    """End pose of the CSC ``word`` from ``a`` with these radii, sweeps and straight."""
    turn = {"L": 1, "R": -1}
    x, y, h = _arc(a.x, a.y, a.heading, turn[word[0]], r1, sweep1)
    x, y = x + line * math.cos(h), y + line * math.sin(h)
    x, y, h = _arc(x, y, h, turn[word[2]], r2, sweep2)
    return Pose(x, y, math.remainder(h, TAU))


def _near_loop(rng: np.random.Generator, kappas: list[float]) -> tuple:
    """A random CSC word with one arc ``eps`` short of a full turn, on two unequal
    curvatures drawn from ``kappas``: (a, b, first kappa, last kappa, eps, hand length).
    The straight is about ``2 r eps`` (where the opposite turn's words stop existing) and
    the other arc half the time about ``eps`` too (the end pose then a hair from the start)."""
    a = Pose(*rng.uniform(-20.0, 20.0, 2), rng.uniform(-math.pi, math.pi))
    word = ("LSL", "LSR", "RSL", "RSR")[rng.integers(4)]
    i, j = rng.choice(len(kappas), 2, replace=False)
    k1, k3 = kappas[i], kappas[j]
    r1, r2 = 1.0 / k1, 1.0 / k3
    eps = 10.0 ** rng.uniform(*np.log10(LOOP_GAP))
    first_loops = bool(rng.integers(2))
    r_loop = r1 if first_loops else r2
    line = rng.uniform(0.5, 2.5) * r_loop * eps
    other = rng.uniform(0.0, TAU) if rng.integers(2) else rng.uniform(0.0, 3.0) * eps
    sweep1, sweep2 = (TAU - eps, other) if first_loops else (other, TAU - eps)
    b = _word_end(a, word, r1, sweep1, line, r2, sweep2)
    return a, b, k1, k3, eps, r1 * sweep1 + line + r2 * sweep2


def _longest_leg(a: Pose, b: Pose, kappas: list[float]) -> dubins.DubinsPath:
    """The longest shortest leg over every (first, middle, last) curvature state."""
    legs = [
        dubins.shortest_with_radii(a, b, (1.0 / k1, 1.0 / k2, 1.0 / k3))
        for k1, k2, k3 in itertools.product(kappas, repeat=3)
    ]
    return max(legs, key=lambda p: p.length)


def _has_near_loop(leg: dubins.DubinsPath, eps: float) -> bool:
    """Whether an arc of ``leg`` (dubins' own piece lengths) sweeps within ~``eps`` of a
    full turn."""
    arcs = [(leg.lengths[0], leg.radii[0]), (leg.lengths[2], leg.radii[-1])]
    return any(TAU - 2.0 * eps <= s / r < TAU for s, r in arcs)


def _check_bounds_legs(a: Pose, b: Pose, kappas: list[float], eps: float) -> bool:
    """The bound is above every state's leg; True when the longest of them turns within
    ``2 eps`` of a full loop and the bound is attained by it: the case that a bound snapping
    such turns to zero would break."""
    bound = curvature._csc_length_bound(a, b, kappas)
    leg = _longest_leg(a, b, kappas)
    assert bound >= leg.length * (1.0 - LENGTH_BOUND_TOLERANCE) - LENGTH_BOUND_TOLERANCE
    return (
        math.isfinite(bound)
        and abs(bound - leg.length) <= SAME_LENGTH_RTOL * leg.length
        and _has_near_loop(leg, eps)
    )


def test_near_loop_on_unequal_radii_by_hand():
    # From (0, 0, 0): a left loop of radius 8 short of a full turn by 1e-4, a straight of
    # 8e-4 (= r eps) and a left arc of radius 16/3 by 1e-4.  The end is a hair ahead and to
    # the right, heading 0 again: the right circles are nested (RSR infeasible) and the
    # words that start turning right need a loop too, so this near-loop is the least word of
    # the pair (1/8 first, 3/16 last), and the bound over {1/8, 3/16} is its length.
    eps, r1, r2 = 1e-4, 8.0, 16.0 / 3.0
    a = Pose(0.0, 0.0, 0.0)
    b = _word_end(a, "LSL", r1, TAU - eps, r1 * eps, r2, eps)
    hand = r1 * (TAU - eps) + r1 * eps + r2 * eps
    kappas = [1.0 / r1, 1.0 / r2]
    words = {}
    for w in ("LSL", "LSR", "RSL", "RSR"):
        try:
            words[w] = dubins.path(a, b, w, (r1, r2))
        except ValueError:
            pass
    least = min(words.values(), key=lambda p: p.length)
    assert least.word == "LSL" and abs(least.length - hand) <= SAME_LENGTH_RTOL * hand
    assert abs(least.lengths[0] - r1 * (TAU - eps)) <= SAME_LENGTH_RTOL * hand
    # That pair's every state has it as its shortest leg (no CCC word is shorter).
    for k2 in (1.0 / r1, 1.0 / r2):
        leg = dubins.shortest_with_radii(a, b, (r1, 1.0 / k2, r2))
        assert leg.word == "LSL" and abs(leg.length - hand) <= SAME_LENGTH_RTOL * hand
    bound = curvature._csc_length_bound(a, b, kappas)
    assert bound >= hand * (1.0 - LENGTH_BOUND_TOLERANCE)
    assert _check_bounds_legs(a, b, kappas, eps)


def test_near_loops_on_unequal_lattice_pairs():
    # Seeded near-loops on two unequal curvatures of the repair's lattice (all four pairs
    # of them): the bound is above every state's leg, and it is attained by the near-loop
    # in many cases, down to gaps of a few 1e-6 (any snap wider than that would fail).
    rng = np.random.default_rng(20240613)
    attained, small = 0, 0
    for _ in range(PAIR_CASES):
        a, b, k1, k3, eps, hand = _near_loop(rng, LATTICE)
        got = _check_bounds_legs(a, b, [k1, k3], eps)
        attained += got
        small += got and eps <= 1e-5
    assert attained >= PAIR_CASES // 4 and small >= 2


def test_near_loops_on_the_full_lattice():
    # The grid the proof really uses: every lattice curvature, every state's leg.
    rng = np.random.default_rng(11)
    attained = 0
    for _ in range(LATTICE_CASES):
        a, b, _, _, eps, _ = _near_loop(rng, LATTICE)
        attained += _check_bounds_legs(a, b, LATTICE, eps)
    assert attained >= LATTICE_CASES // 10


def test_bound_keeps_a_loop_that_dubins_snaps():
    # The bound's docstring promises not to snap a turn just short of a full one, although
    # dubins does (within ANGLE_TOLERANCE).  The bound's tangent directions come from
    # np.arctan2, dubins' from math.atan2, and the two differ by an ulp on some inputs (a
    # few percent on machines whose numpy uses SIMD kernels), so a snap in the bound would
    # not decide the same floats as dubins' snap: at that edge it could drop a loop dubins
    # builds.  Equal radii 8, the end a hair ahead and below the start, both headings 0:
    # the left-left and right-right words turn by 2 pi - 5.3e-11 (dubins snaps it to
    # zero), the two others are within CSC_FEASIBLE_RTOL of touching (not counted, though
    # dubins builds them), so the bound is the whole loop.
    r = 8.0
    # y a multiple of ulp(8): the circle centres' differences (y + 8 - 8) are exact, so the
    # straight's direction is atan2(y, x) to rounding, 5.3e-11 below heading 0.
    a, b = Pose(0.0, 0.0, 0.0), Pose(2e-4, -6.0 * 2.0**-49, 0.0)
    gap = -math.atan2(b.y, b.x)
    assert 0.0 < gap < dubins.ANGLE_TOLERANCE
    assert dubins.path(a, b, "LSL", r).lengths[0] == 0.0  # dubins: a rounded zero
    line = math.hypot(b.x, b.y)
    loop = r * (TAU - gap) + line + r * gap
    bound = curvature._csc_length_bound(a, b, [1.0 / r])
    assert abs(bound - loop) <= LENGTH_BOUND_TOLERANCE * loop
    # Sound, if loose here: dubins' shortest word is far shorter.
    assert dubins.shortest(a, b, r).length < 1e-3
