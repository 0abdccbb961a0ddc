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
    LegMemo,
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


# --------------------------------------------------------------------------------------
# LegMemo: a plan's builders remember what they built
# --------------------------------------------------------------------------------------

#: Arc-length samples per path when a remembered leg is compared with a computed one.
MEMO_SAMPLES = 201


def _same_path(p, q) -> bool:
    """The two paths are the same value: equal length and equal sampled poses, bit for bit."""
    if float(p.length) != float(q.length):
        return False
    s = np.linspace(0.0, float(p.length), MEMO_SAMPLES)
    return bool(np.array_equal(np.asarray(p.poses(s)), np.asarray(q.poses(s))))


@pytest.mark.parametrize(("family", "kappa"), [("dubins", 0.1), ("clothoid", 0.1), ("ph", 0.08)])
def test_remembered_legs_are_the_computed_ones_and_asked_once(monkeypatch, family, kappa):
    """With a memo, build and pieces give what a builder without one computes (bit for bit),
    the construction runs once per pose pair, and a repeat returns the same object."""
    pairs = random_pairs(6 if family == "ph" else 20, 11)
    plain = LegBuilder(family, kappa)
    memo = LegMemo()
    kept = LegBuilder(family, kappa, memo=memo)
    assert kept == plain and hash(kept) == hash(plain)  # the memo is not part of the value
    runs = []
    original = LegBuilder._build

    def counted(self, a, b):
        runs.append(self is kept)
        return original(self, a, b)

    monkeypatch.setattr(LegBuilder, "_build", counted)
    for a, b in pairs:
        first = kept.build(a, b)
        want = plain.build(a, b)
        assert first.flyable == want.flyable and _same_path(first.path, want.path)
        assert kept.build(a, b) is first
        pieces, fresh = kept.pieces(a, b), plain.pieces(a, b)
        assert pieces.poses == fresh.poses and pieces.flyable == fresh.flyable
        assert all(_same_path(x, y) for x, y in zip(pieces.paths, fresh.paths, strict=True))
        assert kept.pieces(a, b) is pieces
    # With the memo, one construction per pose pair (pieces of Dubins and clothoid legs are
    # the built leg); without it, one per call.
    assert runs.count(True) == len(pairs)
    assert runs.count(False) == len(pairs) * (1 if family == "ph" else 2)


def _path_bits(p) -> bytes:
    """The path's length and sampled poses as bits: the sign of a zero included."""
    s = np.linspace(0.0, float(p.length), MEMO_SAMPLES)
    return np.float64(p.length).tobytes() + np.asarray(p.poses(s), dtype=float).tobytes()


@pytest.mark.parametrize(("family", "kappa"), [("dubins", 0.1), ("clothoid", 0.1), ("ph", 0.08)])
def test_memo_keys_are_the_exact_bits_and_the_builders_bounds(family, kappa):
    """Builders with other bounds sharing one memo, and poses equal as numbers but not as
    bits (0.0 and -0.0, in either order of asking), get what builders without a memo
    compute, bit for bit (signs of zeros included)."""
    a, b = Pose(0.0, 0.0, 0.0), Pose(30.0, 5.0, 1.0)
    signed_a, signed_b = Pose(-0.0, 0.0, -0.0), Pose(30.0, -0.0, 1.0)
    assert signed_a == a  # equal as numbers
    bounds = [(kappa, None), (2.0 * kappa, None)]
    if family == "clothoid":
        bounds.append((kappa, 0.001))
    pairs = [(a, b), (signed_a, b), (a, signed_b), (signed_a, signed_b)]
    for order in (pairs, pairs[::-1]):
        memo = LegMemo()
        for k, sharp in bounds:
            builder = LegBuilder(family, k, sharp, memo=memo)
            plain = LegBuilder(family, k, sharp)
            for start, end in order:
                got = _path_bits(builder.build(start, end).path)
                assert got == _path_bits(plain.build(start, end).path)


def test_a_bad_memo_is_rejected():
    with pytest.raises(ValueError, match="memo must be a LegMemo"):
        LegBuilder("dubins", 0.1, memo={})
