"""Leg building: PH legs that follow a Dubins path where no single quintic flies."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.curves import dubins, ph
from planner.geometry import Pose
from planner.heuristics.legs import (
    PH_FOLLOW_RATIOS,
    LegBuilder,
    ph_following_dubins,
)

#: Joints of consecutive pieces meet exactly (both are built from the same pose), so only
#: rounding of the Hermite construction separates them.
JOINT_TOLERANCE = 1e-9

#: Dense parameter samples for an independent curvature check (parametric form).
DENSE = np.linspace(0.0, 1.0, 2001)


def random_pairs(n: int, seed: int) -> list[tuple[Pose, Pose]]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        a = Pose(*rng.uniform(0, 40, 2), rng.uniform(-math.pi, math.pi))
        b = Pose(*rng.uniform(0, 40, 2), rng.uniform(-math.pi, math.pi))
        out.append((a, b))
    return out


@pytest.mark.parametrize(("a", "b"), random_pairs(60, 3))
def test_following_pieces_are_flyable_joined_and_near_the_dubins_length(a, b):
    kappa = 0.08
    legs = ph_following_dubins(a, b, kappa)
    assert legs.flyable
    assert len(legs.poses) == len(legs.paths) + 1
    assert legs.poses[0] == a and legs.poses[-1] == b
    for c, p, q in zip(legs.paths, legs.poses[:-1], legs.poses[1:], strict=True):
        assert isinstance(c, ph.PHQuintic)
        # Dense, parametric curvature: an independent check of max_curvature.
        assert np.abs(c.curvature_at(DENSE)).max() <= kappa
        for end, pose in ((c.start, p), (c.end, q)):
            assert math.hypot(end.x - pose.x, end.y - pose.y) <= JOINT_TOLERANCE * 40
            assert abs(math.remainder(end.heading - pose.heading, math.tau)) <= JOINT_TOLERANCE
    # No flyable path is shorter than the Dubins shortest at 1 / kappa (a lower bound), and
    # the pieces stay close to the Dubins path they follow (the largest radius tried).
    assert legs.length >= dubins.shortest(a, b, 1.0 / kappa).length * (1.0 - 1e-9)
    loosest = dubins.shortest(a, b, 1.0 / (min(PH_FOLLOW_RATIOS) * kappa)).length
    assert legs.length <= 1.01 * max(loosest, dubins.shortest(a, b, 1.0 / kappa).length * 1.5)


@pytest.mark.parametrize(("a", "b"), random_pairs(30, 5) + [(Pose(0, 0, 0), Pose(60, 10, 0.2))])
def test_builder_pieces_take_the_shorter_flyable_option(a, b):
    builder = LegBuilder("ph", 0.08)
    single = ph.shortest_flyable(a, b, 0.08)
    follow = ph_following_dubins(a, b, 0.08)
    pieces = builder.pieces(a, b)
    assert pieces.flyable
    # Never longer than the follower; a single quintic only when it is shorter, and then the
    # same optimum the unbounded search finds (SLSQP from other starts: to its tolerance).
    assert pieces.length <= follow.length * (1.0 + 1e-12)
    if len(pieces.paths) == 1:
        assert pieces.poses == (a, b) and single.feasible
        assert pieces.length == pytest.approx(single.curve.length, rel=1e-7)
    elif single.feasible:
        assert pieces.paths == follow.paths
        # The bounded search skipped starts longer than the follower: the single quintic it
        # missed, if any, is not much shorter (within the scan's pruning slack).
        assert single.curve.length >= follow.length / (1.0 + 0.1)


def test_close_poses_with_a_large_turn_follow_a_dubins_path():
    builder = LegBuilder("ph", 0.08)
    c, d = Pose(0.0, 0.0, 0.0), Pose(5.0, 8.0, math.pi)
    assert not ph.shortest_flyable(c, d, 0.08).feasible
    follow = builder.pieces(c, d)
    assert follow.flyable and len(follow.paths) > 1
    assert all(np.abs(p.curvature_at(DENSE)).max() <= 0.08 for p in follow.paths)


@pytest.mark.parametrize("family", ["dubins", "clothoid"])
def test_builder_pieces_of_other_families_are_the_single_leg(family):
    builder = LegBuilder(family, 0.1)
    a, b = Pose(0.0, 0.0, 0.0), Pose(30.0, 20.0, 1.0)
    pieces = builder.pieces(a, b)
    assert pieces.poses == (a, b) and len(pieces.paths) == 1
    assert pieces.paths[0].length == pytest.approx(builder.build(a, b).path.length, rel=1e-12)


def test_following_merges_degenerate_guide_pieces():
    # A guide with a straight of 1e-12 between two arcs, and a full loop: no piece joins
    # coincident poses, and the pieces still run from the guide's start to its end.
    from planner.curves.path import Arc, Chain, Line
    from planner.heuristics.legs import ph_following

    first = Arc(Pose(0.0, 0.0, 0.0), 0.1, 5.0)
    tiny = Line(first.end, 1e-12)
    loop = Arc(tiny.end, -0.1, 2.0 * math.pi * 10.0)
    guide = Chain([first, tiny, loop])
    legs = ph_following(guide, 0.12)
    assert legs.flyable
    chords = [
        math.hypot(q.x - p.x, q.y - p.y)
        for p, q in zip(legs.poses[:-1], legs.poses[1:], strict=True)
    ]
    assert min(chords) > 1.0
    assert legs.length == pytest.approx(guide.length, rel=2e-3)


@pytest.mark.parametrize("ratio", [0.8, 0.95])
def test_following_overshoots_the_guide_curvature_by_under_eight_percent(ratio):
    # The claim behind PH_FOLLOW_RATIOS: a Hermite quintic between poses of the guide
    # overshoots the guide's curvature ratio * kappa by less than 8%.
    from planner.heuristics.legs import ph_following

    kappa = 0.08
    worst = 0.0
    for a, b in random_pairs(200, 17):
        guide = dubins.shortest(a, b, 1.0 / (ratio * kappa))
        legs = ph_following(guide, math.inf, a, b)
        peak = max(float(np.abs(c.curvature_at(DENSE)).max()) for c in legs.paths)
        worst = max(worst, peak / (ratio * kappa))
    assert worst < 1.08


def test_flyable_length_lower_bound_rejects_bad_input():
    from planner.heuristics.legs import FLYABLE_BOUND_SLACK, flyable_length_lower_bound

    a, b = Pose(0.0, 0.0, 0.0), Pose(10.0, 0.0, 0.0)
    for kappa in (0.0, -1.0, float("nan"), True):
        with pytest.raises(ValueError, match="kappa_max"):
            flyable_length_lower_bound(a, b, kappa)
    with pytest.raises(ValueError, match="Pose"):
        flyable_length_lower_bound((0.0, 0.0, 0.0), b, 0.5)
    # The straight chord between aligned poses, less the slack: a bound, and a tight one.
    slack = 2.0 * FLYABLE_BOUND_SLACK  # on the radius and on the length
    assert 10.0 * (1.0 - slack) <= flyable_length_lower_bound(a, b, 0.5) <= 10.0
