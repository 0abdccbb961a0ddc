"""The safety-circle algorithm (planner.heuristics.curvature), on cases known by construction.

Every clearance is checked independently of the module under test: hits by the verifier's
arithmetic (:func:`planner.heuristics.conflicts.obstacle_hits`), clearances by
:func:`planner.safety.min_clearance`, curvature by :func:`planner.safety.curvature_profile_max`,
and the obstacles are placed with distances from :mod:`planner.geometry`'s closed forms.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.curves import clothoid, dubins
from planner.curves.path import Arc, Chain, Line, flatten, sample_uniform
from planner.geometry import Circle, Pose, min_distance_to_arc, min_distance_to_segment
from planner.heuristics import curvature
from planner.heuristics.conflicts import obstacle_hits
from planner.safety import CLEARANCE_TOLERANCE, curvature_profile_max, min_clearance

KAPPA = 0.25  # minimum radius 4; the initial turns (ratio 0.5) have radius 8
SHARPNESS = KAPPA * KAPPA  # the default sharpness bound of the clothoid family
R_UAV = 0.5
#: The verifier's own allowance for a touching safety circle: a repaired leg may touch the
#: obstacle's circle, not enter it.
TOUCH = CLEARANCE_TOLERANCE
#: The textbook repair is the smallest curvature increase that clears, so the repaired leg
#: touches the obstacle; the root-finder stops within 1e-9 kappa_max of the boundary, which
#: moves the leg by far less than this.
MINIMAL_CLEARANCE = 1e-6
#: Dense sampling of clothoid pieces when placing an obstacle: chord error
#: kappa h^2 / 8 < 1e-7, negligible against the margins of the constructions (> 0.1).
PLACEMENT_SPACING = 1e-3
#: A repaired leg ends at its pose to the joint accuracy every family promises.
POSE_TOLERANCE = 1e-9


def _distance_to_path(points: np.ndarray, path, spacing: float = PLACEMENT_SPACING) -> np.ndarray:
    """Distance from points (N, 2) to a path, from geometry's closed forms on lines and
    arcs and samples ``spacing`` apart on clothoids (an overestimate by at most
    ``spacing / 2`` there)."""
    best = np.full(len(points), np.inf)
    for e in flatten(path):
        if e.length == 0.0:
            continue
        if isinstance(e, Line):
            d = min_distance_to_segment(points, e.start.position, e.end.position).distance
        elif isinstance(e, Arc):
            phi0 = e.start.heading - e.direction * math.pi / 2
            d = min_distance_to_arc(points, e.center, e.radius, phi0, e.sweep).distance
        else:
            q = e.poses(sample_uniform(e, spacing))[:, :2]
            d = np.min(
                np.hypot(points[:, None, 0] - q[None, :, 0], points[:, None, 1] - q[None, :, 1]),
                axis=1,
            )
        best = np.minimum(best, d)
    return best


def _between(wide, tight) -> tuple[Circle, float]:
    """An obstacle that the wide leg passes through and the tight leg clears.

    Its centre is the point of the wide leg farthest from the tight leg (at distance g); its
    safety circle inflated by the UAV radius has radius g / 2, so the wide leg enters it by
    g / 2 and the tight leg clears it by g / 2.
    """
    pts = wide.poses(sample_uniform(wide, 0.05))[:, :2]
    g = _distance_to_path(pts, tight)
    i = int(np.argmax(g))
    assert g[i] / 2 > R_UAV + 0.1, "construction needs room for a real obstacle"
    return Circle(tuple(pts[i]), g[i] / 2 - R_UAV), g[i]


def _hit_indices(path, obstacles) -> set[int]:
    return {h.obstacle_index for h in obstacle_hits(path, obstacles, R_UAV)}


def _check_flyable_dubins(legs) -> None:
    for leg in legs:
        assert isinstance(leg, dubins.DubinsPath)
        for r in leg.radii:
            assert r >= 1.0 / KAPPA


def _same_pose(p: Pose, q: Pose) -> bool:
    scale = max(1.0, abs(q.x), abs(q.y))
    return (
        math.hypot(p.x - q.x, p.y - q.y) <= POSE_TOLERANCE * scale
        and abs(math.remainder(p.heading - q.heading, 2 * math.pi)) <= POSE_TOLERANCE
    )


def _check_ends(legs, poses) -> None:
    Chain(legs)  # joints meet (Chain checks them)
    for leg, a, b in zip(legs, poses[:-1], poses[1:], strict=True):
        assert _same_pose(leg.start, a)
        assert _same_pose(leg.end, b)


# An S-curve and a U-turn whose radius-8 turns swing wider than their radius-4 turns.
TURNS = [
    (Pose(0.0, 0.0, 0.0), Pose(40.0, -20.0, -math.pi / 2)),
    (Pose(0.0, 0.0, 0.0), Pose(20.0, 30.0, math.pi)),
]


# ------------------------------------------------------------------------- Dubins


@pytest.mark.parametrize("a, b", TURNS)
def test_dubins_wide_turn_repaired_by_shrinking_radii(a, b):
    wide = dubins.shortest(a, b, 8.0)
    tight = dubins.shortest(a, b, 4.0)
    obstacle, _ = _between(wide, tight)
    obstacles = [obstacle]
    assert _hit_indices(wide, obstacles) == {0}
    assert _hit_indices(tight, obstacles) == set()

    res = curvature.repair_with_curvature("U", [a, b], "dubins", KAPPA, R_UAV, obstacles)

    assert res.cleared
    assert res.iterations > 0
    assert res.leg_repairs[0].hits == (0,)
    assert res.leg_repairs[0].remaining == ()
    assert res.legs[0] is res.path.segments[0]
    _check_flyable_dubins(res.legs)
    _check_ends(res.legs, [a, b])
    assert _hit_indices(res.path, obstacles) == set()
    clearance = min_clearance(res.path, obstacle, R_UAV).distance
    assert -TOUCH <= clearance <= MINIMAL_CLEARANCE
    # More curvature than the initial turns, and no more than kappa_max.
    assert min(res.legs[0].radii) < 8.0
    assert res.leg_repairs[0].initial.radii == (8.0, 8.0)


def test_dubins_arcs_change_independently():
    # A U-turn whose obstacle sits by the wide path's last arc: the last arc must tighten
    # more than the first, so a repair that moved both radii together would give equal ones.
    a, b = TURNS[1]
    wide, tight = dubins.shortest(a, b, 8.0), dubins.shortest(a, b, 4.0)
    assert wide.word == "LSL"
    last = wide.lengths[0] + wide.lengths[1] + np.linspace(0.0, wide.lengths[2], 200)
    pts = wide.poses(last)[:, :2]
    g = _distance_to_path(pts, tight)
    i = int(np.argmax(g))
    obstacle = Circle(tuple(pts[i]), g[i] / 2 - R_UAV)
    assert _hit_indices(wide, [obstacle]) == {0}
    res = curvature.repair_with_curvature("U", [a, b], "dubins", KAPPA, R_UAV, [obstacle])
    assert res.cleared
    r1, r3 = res.legs[0].radii
    assert r1 >= 1.0 / KAPPA and r3 >= 1.0 / KAPPA
    assert r3 < r1 < 8.0
    assert -TOUCH <= min_clearance(res.path, obstacle, R_UAV).distance <= MINIMAL_CLEARANCE


def test_dubins_circle_on_the_straight_cannot_be_cleared():
    a, b = Pose(0.0, 0.0, 0.0), Pose(40.0, 0.0, 0.0)
    obstacles = [Circle((20.0, 1.0), 2.0)]  # the straight passes 1 from its centre
    res = curvature.repair_with_curvature("U", [a, b], "dubins", KAPPA, R_UAV, obstacles)
    assert not res.cleared
    assert "obstacle 0" in res.reason and "U leg 0" in res.reason
    assert "no curvature within kappa_max" in res.reason
    # Honest: the returned leg (the best attempt) really still hits, and is flyable.
    assert _hit_indices(res.path, obstacles) == {0}
    assert res.leg_repairs[0].remaining == (0,)
    _check_flyable_dubins(res.legs)
    _check_ends(res.legs, [a, b])
    # The separation certificate decides it (every curvature gives the straight leg through
    # the circle): the initial leg is the attempt, and the certificate covers every step.
    assert "must cross that circle" in res.reason
    assert res.iterations == curvature.DEFAULT_CURVATURE_STEPS
    assert res.leg_repairs[0].parameters == (0.5 * KAPPA, 0.5 * KAPPA)
    # Without it, the stepping goes all the way to kappa_max (both end arcs, one step each
    # at a time at least) and fails the same way; every curvature the same depth, its best
    # attempt is the least-curvature one, the same leg.
    circles = curvature._inflated(obstacles, R_UAV)
    k0 = 0.5 * KAPPA
    args = (a, b, k0, KAPPA, curvature.DEFAULT_CURVATURE_STEPS, 64, circles, "U leg 0", str)
    unpruned = curvature._stepwise_dubins(*args, certify=False)
    assert not unpruned.cleared and unpruned.remaining == (0,)
    assert unpruned.steps >= curvature.DEFAULT_CURVATURE_STEPS
    assert "every arc of the leg at kappa_max" in unpruned.reason
    assert unpruned.parameters == (k0, k0)
    assert unpruned.path.length == res.legs[0].length and unpruned.path.word == res.legs[0].word


def test_dubins_pose_inside_an_obstacle_is_reported():
    a, b = Pose(0.0, 0.0, 0.0), Pose(30.0, 30.0, math.pi / 2)
    obstacles = [Circle((30.0, 30.0), 1.0)]
    res = curvature.repair_with_curvature("U", [a, b], "dubins", KAPPA, R_UAV, obstacles)
    assert not res.cleared
    assert "obstacle 0 (circle)" in res.reason


def test_dubins_shortest_strategy_is_no_longer_than_the_min_radius_path():
    a, b = TURNS[0]
    tight = dubins.shortest(a, b, 4.0)
    obstacle, _ = _between(dubins.shortest(a, b, 8.0), tight)
    res = curvature.repair_with_curvature(
        "U", [a, b], "dubins", KAPPA, R_UAV, [obstacle], strategy="shortest"
    )
    assert res.cleared
    _check_flyable_dubins(res.legs)
    assert _hit_indices(res.path, [obstacle]) == set()
    # The min-radius shortest path clears and is on the grid (the box corner).
    assert res.path.length <= tight.length + 1e-12
    assert min_clearance(res.path, obstacle, R_UAV).distance >= -TOUCH


def test_multi_leg_only_the_hitting_leg_changes():
    a, b = TURNS[0]
    # Leg 0 is a straight flight to the start of the constructed turn.
    p0 = Pose(-30.0, 0.0, 0.0)
    poses = [p0, a, b]
    obstacle, _ = _between(dubins.shortest(a, b, 8.0), dubins.shortest(a, b, 4.0))
    res = curvature.repair_with_curvature("U", poses, "dubins", KAPPA, R_UAV, [obstacle])
    assert res.cleared
    first, second = res.leg_repairs
    assert first.path is first.initial and first.steps == 0 and first.hits == ()
    assert second.steps > 0 and second.hits == (0,)
    assert res.iterations == second.steps
    _check_ends(res.legs, poses)
    assert _hit_indices(res.path, [obstacle]) == set()


def test_no_obstacles_keeps_the_initial_legs():
    poses = [Pose(0.0, 0.0, 0.0), Pose(30.0, 10.0, 0.5), Pose(50.0, 40.0, 1.5)]
    init = curvature.initial_legs(poses, "dubins", KAPPA, curvature_ratio=0.5)
    res = curvature.repair_with_curvature("U", poses, "dubins", KAPPA, R_UAV, [])
    assert res.cleared and res.iterations == 0 and res.reason == ""
    assert [leg.to_dict() for leg in res.legs] == [leg.to_dict() for leg in init]
    for leg in init:
        assert leg.radii == (8.0,) * len(leg.radii)
        assert leg.length == dubins.shortest(leg.start, leg.end, 8.0).length


@settings(max_examples=25, deadline=None)
@given(
    x=st.floats(15.0, 45.0),
    y=st.floats(-30.0, 30.0),
    heading=st.floats(-math.pi, math.pi),
    t=st.floats(0.1, 0.9),
    offset=st.floats(-3.0, 3.0),
    radius=st.floats(0.5, 4.0),
)
def test_dubins_detection_and_result_agree_with_the_verifier(x, y, heading, t, offset, radius):
    a, b = Pose(0.0, 0.0, 0.0), Pose(x, y, heading)
    # The initial leg: radius 8 (half KAPPA), or tighter where that loops (LOOP_FREE_START_RULE).
    (start,) = curvature.start_curvatures([a, b], "dubins", KAPPA)
    wide = dubins.shortest(a, b, 1.0 / start)
    p = wide.poses([t * wide.length])[0]
    centre = (p[0] - offset * math.sin(p[2]), p[1] + offset * math.cos(p[2]))
    obstacles = [Circle(centre, radius)]
    res = curvature.repair_with_curvature("U", [a, b], "dubins", KAPPA, R_UAV, obstacles)
    rep = res.leg_repairs[0]
    assert set(rep.hits) == _hit_indices(wide, obstacles)
    assert set(rep.remaining) == _hit_indices(res.path, obstacles)
    assert res.cleared == (not rep.remaining)
    _check_flyable_dubins(res.legs)
    _check_ends(res.legs, [a, b])
    if res.cleared:
        assert min_clearance(res.path, obstacles[0], R_UAV).distance >= -TOUCH
    else:
        assert "obstacle 0" in res.reason


# ------------------------------------------------------------------------- clothoid


def _check_flyable_clothoid(path) -> None:
    assert curvature_profile_max(path, KAPPA).ratio <= 1.0 + 1e-9
    for e in flatten(path):
        if isinstance(e, clothoid.Clothoid):
            assert abs(e.sharpness) <= SHARPNESS * (1.0 + 1e-12)


@pytest.mark.parametrize("a, b", TURNS)
def test_clothoid_wide_turn_repaired_by_raising_kappa(a, b):
    wide = clothoid.cc_path(a, b, 0.5 * KAPPA, SHARPNESS)
    tight = clothoid.cc_path(a, b, KAPPA, SHARPNESS)
    obstacle, _ = _between(wide, tight)
    assert _hit_indices(wide, [obstacle]) == {0}
    assert _hit_indices(tight, [obstacle]) == set()

    res = curvature.repair_with_curvature("U", [a, b], "clothoid", KAPPA, R_UAV, [obstacle])
    assert res.cleared and res.iterations > 0
    (kappa,) = res.leg_repairs[0].parameters
    assert 0.5 * KAPPA < kappa <= KAPPA
    assert res.legs[0].kappa_max == kappa
    _check_flyable_clothoid(res.path)
    _check_ends(res.legs, [a, b])
    assert _hit_indices(res.path, [obstacle]) == set()
    clearance = min_clearance(res.path, obstacle, R_UAV).distance
    assert -TOUCH <= clearance <= MINIMAL_CLEARANCE
    # The smallest kappa that clears: a hair less and the leg hits again.
    less = clothoid.cc_path(a, b, kappa * (1.0 - 1e-6), SHARPNESS)
    assert min_clearance(less, obstacle, R_UAV).distance < 0.0


def test_clothoid_circle_on_the_straight_cannot_be_cleared():
    a, b = Pose(0.0, 0.0, 0.0), Pose(40.0, 0.0, 0.0)
    obstacles = [Circle((20.0, -1.0), 2.0)]
    res = curvature.repair_with_curvature("U", [a, b], "clothoid", KAPPA, R_UAV, obstacles)
    assert not res.cleared
    assert "obstacle 0" in res.reason and "U leg 0" in res.reason
    assert _hit_indices(res.path, obstacles) == {0}
    assert res.iterations == curvature.DEFAULT_CURVATURE_STEPS
    _check_flyable_clothoid(res.path)


@settings(max_examples=8, deadline=None)
@given(
    x=st.floats(20.0, 45.0),
    y=st.floats(-30.0, 30.0),
    heading=st.floats(-math.pi, math.pi),
    t=st.floats(0.1, 0.9),
    offset=st.floats(-3.0, 3.0),
    radius=st.floats(0.5, 4.0),
)
def test_clothoid_detection_agrees_with_the_verifier(x, y, heading, t, offset, radius):
    a, b = Pose(0.0, 0.0, 0.0), Pose(x, y, heading)
    wide = clothoid.cc_path(a, b, 0.5 * KAPPA, SHARPNESS)
    p = wide.poses([t * wide.length])[0]
    centre = (p[0] - offset * math.sin(p[2]), p[1] + offset * math.cos(p[2]))
    obstacles = [Circle(centre, radius)]
    res = curvature.repair_with_curvature("U", [a, b], "clothoid", KAPPA, R_UAV, obstacles)
    rep = res.leg_repairs[0]
    assert set(rep.hits) == _hit_indices(wide, obstacles)
    assert set(rep.remaining) == _hit_indices(res.path, obstacles)
    _check_flyable_clothoid(res.path)
    if res.cleared:
        assert min_clearance(res.path, obstacles[0], R_UAV).distance >= -TOUCH


# ------------------------------------------------------------------------- PH


def test_ph_repaired_by_end_derivative_magnitudes():
    from planner.heuristics import ph_chain
    from planner.scenario import load_builtin

    sc = load_builtin("two_uav_ph")
    uav = sc.uav("UAV1")
    poses = [w.pose for w in uav.waypoints]
    flyable = ph_chain.continuous_chain(poses, uav.kappa_max)
    assert _hit_set(flyable.path, sc.obstacles, uav.safety_radius)  # by design it hits

    res = curvature.repair_with_curvature(
        uav.id, poses, "ph", uav.kappa_max, uav.safety_radius, sc.obstacles
    )
    assert res.cleared and res.iterations == 1
    assert res.leg_repairs[0].parameters != tuple(flyable.speeds[0])
    assert _hit_set(res.path, sc.obstacles, uav.safety_radius) == set()
    for ob in sc.obstacles:
        assert min_clearance(res.path, ob, uav.safety_radius).distance >= -TOUCH
    assert curvature_profile_max(res.path, uav.kappa_max).ratio <= 1.0 + 1e-9
    _check_ends(res.legs, poses)


def _hit_set(path, obstacles, r) -> set[int]:
    return {h.obstacle_index for h in obstacle_hits(path, obstacles, r)}


# ------------------------------------------------------------------------- scenario


def test_two_uav_polygons_uav1_by_design_and_repaired():
    from planner.heuristics.legs import waypoint_poses
    from planner.scenario import load_builtin

    sc = load_builtin("two_uav_polygons")
    uav = sc.uav("UAV1")
    r = uav.safety_radius
    poses, _ = waypoint_poses(uav)
    a, b = poses
    # By design: the straight line crosses P3 (index 2), the gentle turns cut P1 (index 0),
    # the minimum-radius path is clear.
    straight = Line(
        Pose(a.x, a.y, math.atan2(b.y - a.y, b.x - a.x)), math.hypot(b.x - a.x, b.y - a.y)
    )
    assert 2 in _hit_set(straight, sc.obstacles, r)
    gentle = curvature.initial_legs(poses, "dubins", uav.kappa_max, curvature_ratio=0.5)
    assert gentle[0].radii == (8.0, 8.0)
    assert _hit_set(gentle[0], sc.obstacles, r) == {0}
    assert _hit_set(dubins.shortest(a, b, uav.min_radius), sc.obstacles, r) == set()

    res = curvature.repair_with_curvature(uav.id, poses, "dubins", uav.kappa_max, r, sc.obstacles)
    assert res.cleared and res.iterations > 0
    for leg in res.legs:
        assert all(radius >= uav.min_radius for radius in leg.radii)
    assert _hit_set(res.path, sc.obstacles, r) == set()
    assert min(min_clearance(res.path, ob, r).distance for ob in sc.obstacles) >= -TOUCH
    _check_ends(res.legs, poses)


# ------------------------------------------------------------------------- input


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"curvature_ratio": 1.5}, "curvature_ratio"),
        ({"curvature_ratio": 0.0}, "curvature_ratio"),
        ({"sharpness_max": 0.1}, "sharpness_max"),
        ({"strategy": "fastest"}, "strategy"),
        ({"steps": 0}, "steps"),
        ({"max_iterations": 0}, "max_iterations"),
    ],
)
def test_bad_options_are_rejected(kwargs, match):
    poses = [Pose(0.0, 0.0, 0.0), Pose(10.0, 0.0, 0.0)]
    with pytest.raises(ValueError, match=match):
        curvature.repair_with_curvature("U", poses, "dubins", KAPPA, R_UAV, [], **kwargs)


def test_bad_inputs_are_rejected():
    poses = [Pose(0.0, 0.0, 0.0), Pose(10.0, 0.0, 0.0)]
    with pytest.raises(ValueError, match="poses"):
        curvature.repair_with_curvature("U", poses[:1], "dubins", KAPPA, R_UAV, [])
    with pytest.raises(ValueError, match="kappa_max"):
        curvature.repair_with_curvature("U", poses, "dubins", -1.0, R_UAV, [])
    with pytest.raises(ValueError, match="safety_radius"):
        curvature.repair_with_curvature("U", poses, "dubins", KAPPA, 0.0, [])
    with pytest.raises(ValueError, match="family"):
        curvature.repair_with_curvature("U", poses, "bezier", KAPPA, R_UAV, [])
    with pytest.raises(ValueError, match="safety_circle"):
        curvature.repair_with_curvature("U", poses, "dubins", KAPPA, R_UAV, [object()])
    with pytest.raises(ValueError, match="strategy"):
        curvature.repair_with_curvature(
            "U", poses, "clothoid", KAPPA, R_UAV, [], strategy="shortest"
        )


def test_initial_legs_use_the_ratio():
    poses = [Pose(0.0, 0.0, 0.0), Pose(30.0, 10.0, 0.5), Pose(50.0, 40.0, 1.5)]
    for ratio in (0.25, 0.5, 1.0):
        legs = curvature.initial_legs(poses, "clothoid", KAPPA, curvature_ratio=ratio)
        assert [leg.kappa_max for leg in legs] == [ratio * KAPPA] * 2
        assert all(leg.sharpness_max == SHARPNESS for leg in legs)
        _check_ends(legs, poses)
    assert curvature.DEFAULT_CURVATURE_RATIO == 0.5


# ------------------------------------------------------------------------- Dubins internals


def _random_leg(rng, spread: float):
    a = Pose(*rng.uniform(-spread, spread, 2), rng.uniform(-math.pi, math.pi))
    b = Pose(*rng.uniform(-spread, spread, 2), rng.uniform(-math.pi, math.pi))
    return a, b


def test_meter_legs_are_dubins_own():
    # Short legs (CCC words compete) and long ones (the meter skips CCC words as infeasible).
    rng = np.random.default_rng(7)
    for spread in (5.0, 20.0, 200.0):
        for _ in range(150):
            a, b = _random_leg(rng, spread)
            meter = curvature._DubinsMeter(a, b, curvature._inflated([], R_UAV))
            k = tuple(float(v) for v in rng.uniform(0.5 * KAPPA, KAPPA, 3))
            want = dubins.shortest_with_radii(a, b, tuple(1.0 / v for v in k))
            got = meter.shortest(k).path
            assert (got.word, got.radii, got.lengths) == (want.word, want.radii, want.lengths)
            for index, word in enumerate(dubins.WORDS):
                kw = k if word[1] != "S" else (k[0], k[2])
                try:
                    ref = dubins.path(a, b, word, tuple(1.0 / v for v in kw))
                except ValueError:
                    assert meter.word(index, kw) is None
                    continue
                got = meter.word(index, kw).path
                # Exactly dubins' floats: ties between words and trials are broken by exact
                # comparison, so the repair's legs depend on every bit.
                assert (got.word, got.radii, got.lengths) == (word, ref.radii, ref.lengths)


def test_meter_answers_repeated_curvatures_as_a_fresh_meter():
    # The stepwise trials ask one meter for the same curvatures again, and for triples that
    # share the end arcs (CSC words ignore the middle one): every answer must be the one a
    # meter that never saw another question gives, and dubins' own shortest word.
    rng = np.random.default_rng(5)
    levels = np.linspace(0.5 * KAPPA, KAPPA, 3)
    for _ in range(40):
        a, b = _random_leg(rng, 12.0)
        leg = dubins.shortest(a, b, 1.0 / KAPPA)
        pts = leg.poses(rng.uniform(0.0, leg.length, 4))
        obstacles = [
            Circle((float(p[0] + o[0]), float(p[1] + o[1])), float(rng.uniform(0.3, 2.0)))
            for p, o in zip(pts, rng.normal(0.0, 2.0, (4, 2)), strict=True)
        ]
        circles = curvature._inflated(obstacles, R_UAV)
        meter = curvature._DubinsMeter(a, b, circles)
        for _ in range(30):
            k = tuple(float(v) for v in rng.choice(levels, 3))
            got = meter.shortest(k)
            fresh = curvature._DubinsMeter(a, b, circles).shortest(k)
            want = dubins.shortest_with_radii(a, b, tuple(1.0 / v for v in k))
            assert (got.path.word, got.path.radii, got.path.lengths) == (
                want.word,
                want.radii,
                want.lengths,
            )
            assert (got.clearance, got.pieces, got.hits, got.depth, got.margin) == (
                fresh.clearance,
                fresh.pieces,
                fresh.hits,
                fresh.depth,
                fresh.margin,
            )


def test_screened_measure_agrees_with_the_exact_one_and_the_verifier():
    # Circles on, inside and beside random legs: the screen (used for legs that do not
    # clear) must give the exact measure's hits, pieces inside and every negative clearance,
    # and only positive lower bounds elsewhere; the hits are the verifier's.
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(120):
        a, b = _random_leg(rng, 25.0)
        leg = dubins.shortest_with_radii(a, b, tuple(rng.uniform(4.0, 8.0, 3)))
        s = rng.uniform(0.0, leg.length, 6)
        pts = leg.poses(s)
        off = rng.normal(0.0, 2.0, (6, 2))
        obstacles = [
            Circle((float(p[0] + o[0]), float(p[1] + o[1])), float(rng.uniform(0.3, 3.0)))
            for p, o in zip(pts, off, strict=True)
        ]
        circles = curvature._inflated(obstacles, R_UAV)
        exact = curvature._measure_dubins(leg, circles)
        screen = curvature._screen_dubins(curvature._DubinsMeter(a, b, circles), leg)
        assert screen.hits == exact.hits
        assert screen.pieces == exact.pieces
        assert screen.depth == exact.depth
        for c_screen, c_exact in zip(screen.clearance, exact.clearance, strict=True):
            if c_exact < 0.0:
                assert c_screen == c_exact
            else:
                assert 0.0 <= c_screen <= c_exact + TOUCH
        assert {circles.index[k] for k in exact.hits} == _hit_indices(leg, obstacles)
        checked += len(exact.hits)
    assert checked > 50  # the construction does produce hits


# ------------------------------------------------------------------ word change in the cut-back

#: Just beyond the cut-back's bracket (ROOT_TOLERANCE * kappa_max wide): a curvature this
#: much below the repaired one (times kappa_max) lies below the bracket's lower end.
BELOW_BRACKET = 2.0 * curvature.ROOT_TOLERANCE


def test_clothoid_cut_back_across_a_change_of_word():
    # Two UAV PH scenario, UAV1: raising kappa clears the obstacle where the shortest word
    # changes from RSL (through the obstacle) to LRL (around it); the clearance jumps there.
    a, b = Pose(6.0, 5.0, math.pi / 2), Pose(18.59, 35.0, 0.0)
    kappa, sharpness, r = 0.08, 0.0064, 1.0
    obstacles = [Circle((7.35, 19.8), 2.5), Circle((35.18, 24.53), 2.0)]
    res = curvature.repair_with_curvature(
        "U", [a, b], "clothoid", kappa, r, obstacles, sharpness_max=sharpness
    )
    assert res.cleared
    rep = res.leg_repairs[0]
    (k,) = rep.parameters
    assert 0.5 * kappa < k <= kappa
    # Clear by the verifier's arithmetic.
    assert {h.obstacle_index for h in obstacle_hits(res.path, obstacles, r)} == set()
    # The smallest curvature that clears: just below the bracket the shortest word is
    # another one, and it hits (the verifier again).
    less = clothoid.cc_path(a, b, k - BELOW_BRACKET * kappa, sharpness)
    assert less.word != res.legs[0].word
    assert {h.obstacle_index for h in obstacle_hits(less, obstacles, r)} == {0}
    # The change of word is bracketed from the words' lengths: two legs measured.
    assert rep.refinements <= 2


def test_switch_bracket_finds_a_sign_change_to_the_tolerance():
    root = 0.3 + 1e-11
    lo, hi = curvature._switch_bracket(lambda t: math.expm1(t - root), 0.0, 1.0, 1e-9)
    assert lo < root <= hi and hi - lo <= 1e-9
    # Values that are not finite (a word missing) bisect toward the lower end's word.
    lo, hi = curvature._switch_bracket(
        lambda t: -1.0 if t < root else (math.inf if t > 0.5 else 1.0), 0.0, 1.0, 1e-9
    )
    assert lo < root <= hi and hi - lo <= 1e-9
    # Ends that do not bracket a change: no answer.
    assert curvature._switch_bracket(lambda t: t + 1.0, 0.0, 1.0, 1e-9) is None


# ------------------------------------------------------------ certain hits (cheap screen)

#: Rounding allowance of the screen's bounds: the slack they take off, curvature.CULL_SLACK
#: (1e-9) times the problem's extent (coordinates and lengths summed, below 500 in these
#: cases, the far circle included), so below 5e-7.
BOUND_ROUNDING = 1e-6
#: The dense reference (_distance_to_path) samples clothoids every PLACEMENT_SPACING: its
#: distance is above the true one by at most the spacing's half (1-Lipschitz in arc length).
DENSE_SLACK = 0.5 * PLACEMENT_SPACING


@settings(max_examples=40, deadline=None)
@given(
    x=st.floats(15.0, 40.0),
    y=st.floats(-30.0, 30.0),
    heading=st.floats(-math.pi, math.pi),
    along=st.floats(0.02, 0.98),
    offset=st.floats(-3.0, 3.0),
    radius=st.floats(0.5, 4.0),
)
def test_certain_penetration_is_a_lower_bound(x, y, heading, along, offset, radius):
    a, b = Pose(0.0, 0.0, 0.3), Pose(x, y, heading)
    path = clothoid.cc_path(a, b, 0.5 * KAPPA, SHARPNESS)
    # A circle about a point of the leg, shifted sideways: cut deeply, grazed or missed.
    p = path.poses(np.array([along * path.length]))[0]
    centre = (p[0] - offset * math.sin(p[2]), p[1] + offset * math.cos(p[2]))
    circles = curvature._inflated([Circle(centre, radius)], R_UAV)
    pen = curvature._leg_screen(path, circles)[0]
    ev = curvature._evaluate_elements(path, circles)
    rho = radius + R_UAV
    true_gap = float(_distance_to_path(np.array([centre]), path)[0]) - rho
    # Below the screen's penetration (what the repair's decisions use) and the reference's.
    assert pen[0] <= max(0.0, -ev.clearance[0])
    assert pen[0] <= max(0.0, -true_gap + DENSE_SLACK)
    if curvature._certainly_hits(pen, circles):
        assert ev.hits == (0,)
    # A circle centred on the leg is cut by its radius, less how far the centre can be from
    # the screen's points: half a spacing of a clothoid's CERTAIN_CLOTHOID_POINTS (lines and
    # arcs are exact).  The cheap screen tells the hit whenever that is beyond tolerance.
    if abs(offset) < 0.01:
        from planner.curves.clothoid import Clothoid
        from planner.curves.path import flatten

        spans = [float(e.length) for e in flatten(path) if isinstance(e, Clothoid)]
        reach = max(spans, default=0.0) / (2 * curvature.CERTAIN_CLOTHOID_POINTS)
        assert pen[0] >= rho - abs(offset) - reach - BOUND_ROUNDING
        if rho - abs(offset) - reach > 2.0 * circles.tol[0]:
            assert curvature._certainly_hits(pen, circles)


def test_clothoid_failure_keeps_the_least_deep_step_of_all():
    # Collinear poses: every curvature gives the same straight leg through the circle, so
    # every step is as deep and the first (the initial leg) is the attempt kept.
    a, b = Pose(0.0, 0.0, 0.0), Pose(40.0, 0.0, 0.0)
    obstacles = [Circle((20.0, 0.5), 2.0)]
    res = curvature.repair_with_curvature(
        "U", [a, b], "clothoid", KAPPA, R_UAV, obstacles, sharpness_max=SHARPNESS
    )
    assert not res.cleared
    assert res.leg_repairs[0].parameters == (0.5 * KAPPA,)
    # A bent leg whose depth falls step by step: the attempt kept by the stepping is the
    # least deep of all steps, each measured here by the screen.  The first circle sits on
    # the poses' chord, so the separation certificate proves the failure before any step
    # (tests/test_curvature_separation.py checks it against this unpruned stepping): the
    # public repair keeps the initial leg, the stepping without the certificate the least
    # deep step.
    b = Pose(30.0, 12.0, 0.0)
    obstacles = [Circle((15.0, 6.0), 2.0), Circle((26.0, 11.5), 1.5)]
    public = curvature.repair_with_curvature(
        "U", [a, b], "clothoid", KAPPA, R_UAV, obstacles, sharpness_max=SHARPNESS
    ).leg_repairs[0]
    assert not public.cleared and public.path is public.initial
    assert "must cross that circle" in public.reason
    circles = curvature._inflated(obstacles, R_UAV)
    k0 = 0.5 * KAPPA
    steps = curvature.DEFAULT_CURVATURE_STEPS
    first = curvature._LazyEval(public.initial, circles)
    out = curvature._stepwise_clothoid(
        a, b, k0, KAPPA, SHARPNESS, steps, 64, circles, "U leg 0", str, first, certify=False
    )
    res = curvature.CurvatureRepair(out.path, (out.path,), out.cleared, out.steps, out.reason)
    rep = curvature.LegRepair(
        0,
        public.initial,
        out.path,
        out.parameters,
        public.hits,
        out.remaining,
        out.steps,
        out.refinements,
        out.cleared,
        out.reason,
    )
    kappas = [k0 + n * (KAPPA - k0) / steps for n in range(steps + 1)]
    evals = [
        curvature._evaluate_elements(clothoid.cc_path(a, b, k, SHARPNESS), circles) for k in kappas
    ]
    assert not res.cleared and not any(e.cleared for e in evals)
    depths = [e.depth for e in evals]
    least = depths.index(min(depths))
    assert 0 < least < steps  # neither the first step nor the last: a real search
    assert rep.parameters == (kappas[least],)
    assert res.legs[0].length == evals[least].path.length


# ------------------------------------------------ cheap bounds and lazy measurement (clothoid)


def _screen_case(x, y, heading, along, offset, radius):
    a, b = Pose(0.0, 0.0, 0.3), Pose(x, y, heading)
    path = clothoid.cc_path(a, b, 0.5 * KAPPA, SHARPNESS)
    p = path.poses(np.array([along * path.length]))[0]
    centre = (p[0] - offset * math.sin(p[2]), p[1] + offset * math.cos(p[2]))
    # A second circle far off the leg: the ellipse bound culls it.
    far = Circle((x + 200.0, y - 150.0), 2.0)
    return path, [Circle(centre, radius), far]


@settings(max_examples=40, deadline=None)
@given(
    x=st.floats(15.0, 40.0),
    y=st.floats(-30.0, 30.0),
    heading=st.floats(-math.pi, math.pi),
    along=st.floats(0.02, 0.98),
    offset=st.floats(-3.0, 3.0),
    radius=st.floats(0.5, 4.0),
)
def test_leg_screen_lower_bound_is_below_the_screen_and_the_dense_distance(
    x, y, heading, along, offset, radius
):
    from planner.curves.clothoid import Clothoid
    from planner.heuristics.clearance import SCREEN_PRECISION

    path, obstacles = _screen_case(x, y, heading, along, offset, radius)
    circles = curvature._inflated(obstacles, R_UAV)
    pen, low = curvature._leg_screen(path, circles)
    ev = curvature._evaluate_elements(path, circles)
    dense = _distance_to_path(np.array([o.center for o in obstacles]), path)
    # The far circle: culled, with the screen's own (ellipse) value.
    assert low[1] == ev.clearance[1] and pen[1] == 0.0
    rho = radius + R_UAV
    # Below the screen's value (what the decisions replace) and the dense reference's
    # (which is above the true distance).
    assert low[0] <= ev.clearance[0]
    assert low[0] <= float(dense[0]) - rho
    # And not loose: within twice the largest tangent-segment slack of a clothoid interval
    # (kappa_b w^2 / 2, w = L / (2 CERTAIN_CLOTHOID_POINTS)) plus the screen's precision.
    slack = 0.0
    for e in flatten(path):
        if isinstance(e, Clothoid):
            kb = max(abs(e.kappa0), abs(e.kappa0 + e.sharpness * e.length))
            w = e.length / (2 * curvature.CERTAIN_CLOTHOID_POINTS)
            slack = max(slack, 0.5 * kb * w * w)
    assert low[0] >= ev.clearance[0] - 2.0 * slack - SCREEN_PRECISION * rho - BOUND_ROUNDING
    # The lazy evaluation decides as the full one does.
    lazy = curvature._LazyEval(path, circles)
    assert lazy.hits == ev.hits
    lazy = curvature._LazyEval(path, circles)
    assert lazy.cleared == ev.cleared
    lazy = curvature._LazyEval(path, circles)
    assert lazy.clears() == (ev.cleared and ev.margin >= 0.0)
    floor = curvature._LazyEval(path, circles).margin_floor()
    assert floor <= ev.margin


class _Eager(curvature._LazyEval):
    """The lazy evaluation that never trusts its bounds: every decision measured."""

    __slots__ = ()

    def _decided(self) -> bool:
        return False


def _repair_key(res):
    return [res.cleared, res.iterations, res.reason] + [
        (r.parameters, r.hits, r.remaining, r.steps, r.refinements, r.cleared, r.reason)
        + (repr(r.path.to_dict()),)
        for r in res.leg_repairs
    ]


@settings(max_examples=25, deadline=None)
@given(
    x=st.floats(-30.0, 30.0),
    y=st.floats(-30.0, 30.0),
    heading=st.floats(-math.pi, math.pi),
    centres=st.lists(
        st.tuples(st.floats(0.0, 1.0), st.floats(-6.0, 6.0), st.floats(0.5, 3.0)),
        min_size=1,
        max_size=3,
    ),
)
def test_lazy_repair_is_the_fully_measured_one(x, y, heading, centres):
    # Circles about the chord, some cut by the legs, some grazed, some missed: the repair
    # with bounds deciding what they can is the repair that measures every leg.
    a, b = Pose(0.0, 0.0, 0.0), Pose(x + 20.0 * math.copysign(1.0, x), y, heading)
    obstacles = [Circle((t * b.x - d * b.y / 40.0, t * b.y + d), r) for t, d, r in centres]
    args = ("U", [a, b], "clothoid", KAPPA, R_UAV, obstacles)
    lazy = _repair_key(curvature.repair_with_curvature(*args, sharpness_max=SHARPNESS))
    with pytest.MonkeyPatch.context() as m:
        m.setattr(curvature, "_LazyEval", _Eager)
        eager = _repair_key(curvature.repair_with_curvature(*args, sharpness_max=SHARPNESS))
    assert lazy == eager


@settings(max_examples=30, deadline=None)
@given(
    family=st.sampled_from(["dubins", "clothoid"]),
    x=st.floats(12.0, 30.0),
    y=st.floats(-10.0, 10.0),
    heading=st.floats(-math.pi, math.pi),
    centres=st.lists(
        st.tuples(st.floats(0.1, 1.9), st.floats(-6.0, 6.0), st.floats(0.5, 3.0)),
        min_size=1,
        max_size=4,
    ),
)
def test_memo_repairs_are_the_memo_free_ones(family, x, y, heading, centres):
    # One memo shared by repairs that share pose pairs (a waypoint added in the first leg,
    # another UAV, so other leg indices and names in the reasons), and by repairs whose
    # obstacles or radius differ (nothing of those may be reused): each repair equals the
    # same repair without a memo.
    a, m, b = Pose(0.0, 0.0, 0.0), Pose(x, y, heading), Pose(2.0 * x, -y, 0.0)
    obstacles = [Circle((t * x, t * y + d), r) for t, d, r in centres]
    t0, d0, _ = centres[0]
    extra = [*obstacles, Circle((t0 * x + 0.5, d0), 1.0)]
    mid = Pose(0.5 * x, 0.5 * y + 8.0, 0.5 * heading)
    sharp = SHARPNESS if family == "clothoid" else None
    calls = [
        ("U", [a, m, b], obstacles, R_UAV),
        ("V", [a, mid, m, b], obstacles, R_UAV),
        ("U", [a, m, b], extra, R_UAV),
        ("W", [a, m, b], obstacles, 2.0 * R_UAV),
        ("U", [m, b], obstacles, R_UAV),
    ]
    memo = curvature.RepairMemo()
    for uav, poses, obs, r in calls:
        args = (uav, poses, family, KAPPA, r, obs)
        try:
            plain = curvature.repair_with_curvature(*args, sharpness_max=sharp)
        except ValueError as exc:
            with pytest.raises(ValueError, match=re.escape(str(exc))):
                curvature.repair_with_curvature(*args, sharpness_max=sharp, memo=memo)
            continue
        shared = curvature.repair_with_curvature(*args, sharpness_max=sharp, memo=memo)
        assert _repair_key(shared) == _repair_key(plain)
        assert [rep.index for rep in shared.leg_repairs] == list(range(len(poses) - 1))


def test_memo_reuses_a_repaired_leg_under_its_new_index_and_name():
    # The second repair's last leg is the first repair's last leg (same poses, circles and
    # settings): the memo hands back that very repair, renamed for the new UAV and index.
    a, m, b = Pose(0.0, 0.0, 0.0), Pose(20.0, 0.0, 0.0), Pose(20.0, 16.0, math.pi)
    wide = curvature.initial_legs([m, b], "clothoid", KAPPA, sharpness_max=SHARPNESS)[0]
    tight = clothoid.cc_path(m, b, KAPPA, SHARPNESS)
    obstacle, _ = _between(wide, tight)
    memo = curvature.RepairMemo()
    first = curvature.repair_with_curvature(
        "U", [a, m, b], "clothoid", KAPPA, R_UAV, [obstacle], sharpness_max=SHARPNESS, memo=memo
    )
    assert first.leg_repairs[1].steps > 0 and first.leg_repairs[1].cleared
    second = curvature.repair_with_curvature(
        "V", [m, b], "clothoid", KAPPA, R_UAV, [obstacle], sharpness_max=SHARPNESS, memo=memo
    )
    rep = second.leg_repairs[0]
    assert rep.path is first.leg_repairs[1].path
    assert rep.index == 0 and rep.reason.startswith("V leg 0 (pose 0 -> 1): curvature raised")
    assert (
        rep.reason[len("V leg 0 (pose 0 -> 1)") :]
        == first.leg_repairs[1].reason[len("U leg 1 (pose 1 -> 2)") :]
    )


def test_memo_must_be_a_repair_memo():
    poses = [Pose(0.0, 0.0, 0.0), Pose(20.0, 0.0, 0.0)]
    with pytest.raises(ValueError, match="memo must be a RepairMemo"):
        curvature.repair_with_curvature("U", poses, "dubins", KAPPA, R_UAV, [], memo={})
    with pytest.raises(ValueError, match="memo must be a RepairMemo"):
        curvature.initial_legs(poses, "dubins", KAPPA, memo={})
