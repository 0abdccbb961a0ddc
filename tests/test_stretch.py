"""Tests for planner.heuristics.stretch: exact stretching of one UAV's path (loop step v).

Every stretched path is checked against references independent of the code under test:
its length against the target and against a dense polyline; its ends against the poses;
tangent (and, for clothoids, curvature) continuity and the curvature bound on dense samples;
obstacle clearance by the verifier's building block.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from planner.curves import clothoid, dubins
from planner.curves.path import Arc, Chain, Line, flatten
from planner.geometry import Circle, Pose, wrap_angle
from planner.heuristics.stretch import STRETCH_TOLERANCE, Stretch, stretch_to_length
from planner.plan import AddedWaypoint
from planner.safety import obstacle_conflicts

KAPPA_MAX = 0.2
R_MIN = 1.0 / KAPPA_MAX
SIGMA = KAPPA_MAX**2
#: The promise under test: lengths equal the target to 1e-9 relative.
LENGTH_RTOL = 1e-9
#: End poses: every curve family promises its end pose to 1e-9.
POSE_TOL = 1e-9
#: Dense sampling step (scenario units) for continuity and curvature checks.
STEP = 0.02
#: A dense polyline's length is below the curve's by at most ~L (kappa h)^2 / 24 (here
#: ~1e-6 relative): a check of the length bookkeeping independent of the segments' lengths.
POLYLINE_RTOL = 1e-5
#: Rounding slack on the curvature bound, and on the continuity of samples STEP apart.
BOUND_RTOL = 1e-12
CONTINUITY_TOL = 1e-9


# --------------------------------------------------------------------------------------
# Helpers (independent checks)
# --------------------------------------------------------------------------------------


def random_poses(rng: np.random.Generator, n: int, spread: float, min_gap: float) -> list[Pose]:
    """``n`` poses in a square of half-side ``spread``, consecutive ones at least ``min_gap``
    minimum radii apart.

    Legs need room: between close poses a tight S-turn may admit no longer flyable path
    short of a full loop (see test_tight_s_turn_reports_failure), so random cases keep
    consecutive poses apart (clothoid turns, with their transitions, need more)."""
    poses = [Pose(*rng.uniform(-spread, spread, 2), rng.uniform(-math.pi, math.pi))]
    while len(poses) < n:
        p = Pose(*rng.uniform(-spread, spread, 2), rng.uniform(-math.pi, math.pi))
        if math.hypot(p.x - poses[-1].x, p.y - poses[-1].y) > min_gap * R_MIN:
            poses.append(p)
    return poses


def legs_of(family: str, poses: list[Pose]) -> list:
    if family == "dubins":
        return [dubins.shortest(a, b, R_MIN) for a, b in zip(poses[:-1], poses[1:], strict=True)]
    return [
        clothoid.cc_path(a, b, KAPPA_MAX, SIGMA) for a, b in zip(poses[:-1], poses[1:], strict=True)
    ]


def assert_pose(actual: Pose, expected: Pose) -> None:
    assert math.hypot(actual.x - expected.x, actual.y - expected.y) <= POSE_TOL * max(
        1.0, math.hypot(expected.x, expected.y)
    )
    assert abs(float(wrap_angle(actual.heading - expected.heading))) <= POSE_TOL


def assert_flyable(st: Stretch, family: str) -> None:
    """Ends at the poses, continuous, within the bounds, the right length."""
    path = st.path
    target = st.target_length
    assert st.exact
    assert abs(path.length - target) <= LENGTH_RTOL * target
    assert len(st.legs) == len(st.poses) - 1
    for leg, a, b in zip(st.legs, st.poses[:-1], st.poses[1:], strict=True):
        assert_pose(leg.start, a)
        assert_pose(leg.end, b)
    n = math.ceil(path.length / STEP) + 1
    s = np.linspace(0.0, path.length, n)
    h = s[1] - s[0]
    p = path.poses(s)
    k = path.curvature(s)
    # Length of the dense polyline: independent of the segments' own lengths.
    poly = float(np.sum(np.hypot(np.diff(p[:, 0]), np.diff(p[:, 1]))))
    assert poly <= path.length * (1 + 1e-12)
    assert poly >= path.length * (1 - POLYLINE_RTOL)
    # No position or heading jumps: tangent-continuous.
    steps = np.hypot(np.diff(p[:, 0]), np.diff(p[:, 1]))
    assert np.all(steps <= h + CONTINUITY_TOL)
    turn = np.abs(wrap_angle(np.diff(p[:, 2])))
    assert np.all(turn <= KAPPA_MAX * h * (1 + BOUND_RTOL) + CONTINUITY_TOL)
    assert np.all(np.abs(k) <= KAPPA_MAX * (1 + BOUND_RTOL))
    pieces = flatten(path)
    for piece in pieces:
        if isinstance(piece, Arc):
            assert piece.radius >= R_MIN * (1 - BOUND_RTOL)
    if family == "clothoid":
        # Curvature-continuous: consecutive samples differ by at most sharpness * step.
        assert np.all(np.abs(np.diff(k)) <= SIGMA * h * (1 + BOUND_RTOL) + CONTINUITY_TOL)
        for piece in pieces:
            if isinstance(piece, clothoid.Clothoid):
                assert abs(piece.sharpness) <= SIGMA * (1 + BOUND_RTOL)


def total_turning(path) -> float:
    """Integral of |kappa| ds by the trapezoid rule on dense samples."""
    s = np.linspace(0.0, path.length, math.ceil(path.length / STEP) + 1)
    return float(np.trapezoid(np.abs(path.curvature(s)), s))


# --------------------------------------------------------------------------------------
# Exactness on random cases
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(6))
def test_dubins_random_cases_exact_and_flyable(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(5):
        poses = random_poses(rng, int(rng.integers(2, 5)), 60.0, 6.0)
        legs = legs_of("dubins", poses)
        length = sum(leg.length for leg in legs)
        for factor in (1.0 + rng.uniform(0.001, 0.05), rng.uniform(1.1, 1.6), 3.0):
            st = stretch_to_length("U1", poses, legs, "dubins", factor * length, KAPPA_MAX)
            assert st.how in ("radii", "loop", "detour")
            assert_flyable(st, "dubins")
            if st.how != "detour":
                assert st.poses == tuple(poses)
                assert st.added == ()


@pytest.mark.parametrize("seed", range(5))
def test_clothoid_random_cases_exact_and_flyable(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    for _ in range(4):
        poses = random_poses(rng, int(rng.integers(2, 4)), 80.0, 8.0)
        legs = legs_of("clothoid", poses)
        length = sum(leg.length for leg in legs)
        for factor in (1.0 + rng.uniform(0.001, 0.05), rng.uniform(1.1, 1.6), 3.0):
            st = stretch_to_length("U1", poses, legs, "clothoid", factor * length, KAPPA_MAX)
            assert st.how in ("curvature", "loop", "detour")
            assert_flyable(st, "clothoid")


def test_legs_with_larger_radii_are_stretched_from_their_own_radii() -> None:
    # The curvature method's legs turn at half the bound: radii 2 / kappa_max.
    rng = np.random.default_rng(7)
    for _ in range(8):
        poses = random_poses(rng, 3, 60.0, 8.0)
        legs = [
            dubins.shortest(a, b, 2 * R_MIN) for a, b in zip(poses[:-1], poses[1:], strict=True)
        ]
        length = sum(leg.length for leg in legs)
        st = stretch_to_length("U1", poses, legs, "dubins", 1.2 * length, KAPPA_MAX)
        assert_flyable(st, "dubins")


def assert_ph_flyable(st: Stretch, kappa_max: float) -> None:
    """Exact length, ends at the poses, every leg a PH quintic within kappa_max (dense
    parametric check) and tangent-continuous at the joints."""
    from planner.curves import ph

    assert st.exact
    assert abs(st.path.length - st.target_length) <= LENGTH_RTOL * st.target_length
    assert len(st.legs) == len(st.poses) - 1
    dense = np.linspace(0.0, 1.0, 2001)
    for leg, a, b in zip(st.legs, st.poses[:-1], st.poses[1:], strict=True):
        assert isinstance(leg, ph.PHQuintic)
        assert_pose(leg.start, a)
        assert_pose(leg.end, b)
        assert np.abs(leg.curvature_at(dense)).max() <= kappa_max * (1 + BOUND_RTOL)


def ph_cases(seed: int) -> list[tuple[Pose, Pose, float]]:
    from planner.curves import ph

    rng = np.random.default_rng(seed)
    out = []
    for _ in range(10):
        a = Pose(0.0, 0.0, 0.0)
        d, angle = rng.uniform(20, 40), rng.uniform(-0.5, 0.5)
        b = Pose(d * math.cos(angle), d * math.sin(angle), rng.uniform(-0.5, 0.5))
        out.append((a, b, rng.uniform(1.01, 1.1) * ph.quintic_hermite(a, b).length))
    return out


def test_ph_stretch_by_speeds_first_then_by_a_dubins_guide() -> None:
    from planner.curves import ph
    from planner.heuristics import ph_chain

    kappa_max = 0.5
    speeds = 0
    for a, b, target in ph_cases(11):
        leg = ph.quintic_hermite(a, b)
        st = stretch_to_length("U1", [a, b], [leg], "ph", target, kappa_max)
        direct = ph_chain.stretch_by_speeds(
            ph_chain.initial_chain([a, b], kappa_max), target, kappa_max
        )
        if direct.ok and abs(direct.length - target) <= LENGTH_RTOL * target:
            assert st.how == "speeds"
            assert st.path.length == pytest.approx(direct.length, rel=1e-12)
            speeds += 1
        else:
            assert st.how == "guide", st.reason
        assert_ph_flyable(st, kappa_max)
    assert speeds >= 1


def test_ph_random_cases_exact() -> None:
    from planner.curves import ph

    kappa_max = 0.5
    for a, b, target in ph_cases(12):
        st = stretch_to_length("U1", [a, b], [ph.quintic_hermite(a, b)], "ph", target, kappa_max)
        assert_ph_flyable(st, kappa_max)


@pytest.mark.parametrize("factor", [1.05, 2.0, 3.5])
def test_ph_guide_stretch_of_a_straight_leg(factor) -> None:
    # A straight leg: the guide is the chord, stretched by a detour or a loop, then followed
    # by PH quintics whose length is corrected to the target exactly.
    from planner.curves import ph
    from planner.heuristics.stretch import _stretch_ph_by_guide

    a, b = Pose(0.0, 0.0, 0.0), Pose(30.0, 0.0, 0.0)
    leg = ph.quintic_hermite(a, b)
    st = _stretch_ph_by_guide("U1", (a, b), (leg,), factor * 30.0, 0.5, (), 0.0, 1)
    assert st.how == "guide", st.reason
    assert_ph_flyable(st, 0.5)


# --------------------------------------------------------------------------------------
# Cases with a known answer
# --------------------------------------------------------------------------------------


def test_radii_stretch_keeps_word_or_shortest_and_reports_radii() -> None:
    # One left turn of a quarter circle and more: enlarging its radius lengthens the leg.
    a, b = Pose(0.0, 0.0, 0.0), Pose(30.0, 30.0, math.pi / 2)
    leg = dubins.shortest(a, b, R_MIN)
    st = stretch_to_length("U1", [a, b], [leg], "dubins", 1.05 * leg.length, KAPPA_MAX)
    assert st.how == "radii"
    assert_flyable(st, "dubins")
    (new,) = st.legs
    assert isinstance(new, dubins.DubinsPath)
    assert max(new.radii) > R_MIN


@pytest.mark.parametrize("family", ["dubins", "clothoid"])
def test_straight_leg_three_times_the_chord_needs_a_loop(family: str) -> None:
    # Radii cannot lengthen a straight leg at all: only a loop (or detour) can.
    a, b = Pose(0.0, 0.0, 0.3), Pose(60.0 * math.cos(0.3), 60.0 * math.sin(0.3), 0.3)
    (leg,) = legs_of(family, [a, b])
    assert leg.length == pytest.approx(60.0, rel=1e-12)
    st = stretch_to_length("U1", [a, b], [leg], family, 180.0, KAPPA_MAX)
    assert st.how == "loop"
    assert st.poses == (a, b)
    assert_flyable(st, family)
    # A loop is a full turn: the path turns through 2 pi in all (integral of |kappa|).
    assert total_turning(st.path) == pytest.approx(2 * math.pi, rel=1e-3)


def test_loop_with_shrink_when_deficit_below_smallest_loop() -> None:
    # Leg 0 straight (no capacity); leg 1 an LSL of a huge radius (beyond the largest radius
    # a stretch may use, so it cannot grow, but it can shrink: its 0.85 rad turn at radius
    # 1000 is ~1000 * 0.85^3 / 12 = 51 longer than the same turn at the minimum radius).
    # A deficit below 2 pi r_min needs the smallest loop, and leg 1 shorter by the excess.
    a, b = Pose(0.0, 0.0, 0.0), Pose(30.0, 0.0, 0.0)
    big = 1000.0
    turn1 = Arc(b, 1 / big, 0.85 * big)
    line = Line(turn1.end, 20.0)
    turn2 = Arc(line.end, 1 / big, 0.05 * big)
    c = turn2.end
    leg1 = dubins.path(b, c, "LSL", (big, big))
    assert leg1.length == pytest.approx(0.9 * big + 20.0, rel=1e-9)
    legs = [dubins.shortest(a, b, R_MIN), leg1]
    total = legs[0].length + leg1.length
    deficit = 10.0
    assert deficit < 2 * math.pi * R_MIN and total + deficit < big
    st = stretch_to_length("U1", [a, b, c], legs, "dubins", total + deficit, KAPPA_MAX)
    assert st.how == "loop"
    assert_flyable(st, "dubins")
    excess = 2 * math.pi * R_MIN - deficit
    assert st.legs[1].length == pytest.approx(leg1.length - excess, rel=1e-9)
    loops = [p for p in flatten(st.path) if isinstance(p, Arc) and abs(p.sweep) > 6.28]
    assert len(loops) == 1
    assert loops[0].radius == pytest.approx(R_MIN, rel=1e-12)


def test_tight_s_turn_reports_failure() -> None:
    # Two quarter turns at the minimum radius on touching circles: the leg cannot be
    # lengthened continuously (wider turns make its circles overlap) and the smallest loop
    # adds 2 pi r_min, more than asked.  The stretch says so instead of inventing a path.
    a, b = Pose(0.0, 0.0, 0.0), Pose(2 * R_MIN, 2 * R_MIN, 0.0)
    leg = dubins.shortest(a, b, R_MIN)
    assert leg.word == "LSR" and leg.length == pytest.approx(math.pi * R_MIN, rel=1e-12)
    st = stretch_to_length("U1", [a, b], [leg], "dubins", leg.length + 4.0, KAPPA_MAX)
    assert not st.exact and st.how == "none"
    assert st.legs == (leg,) and st.poses == (a, b)
    assert "smallest loop" in st.reason
    # A deficit of a loop and more is met.
    st = stretch_to_length(
        "U1", [a, b], [leg], "dubins", leg.length + 2 * math.pi * R_MIN + 4.0, KAPPA_MAX
    )
    assert_flyable(st, "dubins")


def test_small_deficit_on_a_straight_gets_a_detour_waypoint() -> None:
    # 5 more on a 30 straight: radii cannot help and a loop (>= 2 pi r_min = 31.4) is too
    # long: a detour waypoint to the side of the midpoint.
    a, b = Pose(0.0, 0.0, 0.0), Pose(30.0, 0.0, 0.0)
    leg = dubins.shortest(a, b, R_MIN)
    st = stretch_to_length("U7", [a, b], [leg], "dubins", 35.0, KAPPA_MAX, round_number=3)
    assert st.how == "detour"
    assert_flyable(st, "dubins")
    (added,) = st.added
    assert isinstance(added, AddedWaypoint)
    assert (added.uav, added.kind, added.index, added.round) == ("U7", "length", 1, 3)
    assert len(st.poses) == 3 and st.poses[0] == a and st.poses[2] == b
    assert st.poses[1] == added.pose
    # Offset sideways from the midpoint (15, 0), heading kept.
    assert added.pose.x == pytest.approx(15.0, abs=1e-9)
    assert abs(added.pose.y) > 0.0
    assert added.pose.heading == pytest.approx(0.0, abs=1e-12)
    assert_pose(st.legs[0].end, added.pose)


def test_short_s_legs_share_the_deficit_by_several_detours() -> None:
    # Four 18-long S-bends: no leg alone has room for an S-bend adding 8 (and a loop adds
    # 2 pi r_min = 31.4), so three legs get a detour waypoint each.
    poses = [Pose(18.0 * i, 1.0 * (i % 2), 0.0) for i in range(5)]
    legs = legs_of("dubins", poses)
    total = sum(leg.length for leg in legs)
    st = stretch_to_length("U1", poses, legs, "dubins", total + 8.0, KAPPA_MAX)
    assert st.how == "detour"
    assert_flyable(st, "dubins")
    assert len(st.added) >= 2
    assert len(st.poses) == len(poses) + len(st.added)
    for w in st.added:
        assert st.poses[w.index] == w.pose and w.kind == "length"
    # The scenario poses keep their order, the added ones between them.
    kept = [p for p in st.poses if p not in {w.pose for w in st.added}]
    assert kept == poses


def test_clothoid_small_deficit_on_a_straight_gets_a_detour() -> None:
    a, b = Pose(0.0, 0.0, 0.0), Pose(40.0, 0.0, 0.0)
    (leg,) = legs_of("clothoid", [a, b])
    st = stretch_to_length("U1", [a, b], [leg], "clothoid", 45.0, KAPPA_MAX)
    assert st.how == "detour"
    assert_flyable(st, "clothoid")
    assert len(st.added) == 1 and st.added[0].kind == "length"


def test_already_at_target_is_none() -> None:
    a, b = Pose(0.0, 0.0, 0.0), Pose(30.0, 10.0, 1.0)
    leg = dubins.shortest(a, b, R_MIN)
    st = stretch_to_length("U1", [a, b], [leg], "dubins", leg.length * (1 + 1e-12), KAPPA_MAX)
    assert st.how == "none" and st.exact and st.legs == (leg,)


def test_shorter_target_is_an_error() -> None:
    a, b = Pose(0.0, 0.0, 0.0), Pose(30.0, 10.0, 1.0)
    leg = dubins.shortest(a, b, R_MIN)
    with pytest.raises(ValueError, match="shorter"):
        stretch_to_length("U1", [a, b], [leg], "dubins", 0.9 * leg.length, KAPPA_MAX)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"target_length": -1.0}, "target_length"),
        ({"kappa_max": 0.0}, "kappa_max"),
        ({"family": "bezier"}, "family"),
        ({"sharpness_max": 0.1}, "sharpness_max"),
        ({"obstacles": [Circle((5.0, 5.0), 1.0)]}, "safety_radius"),
        ({"round_number": 0}, "round_number"),
        ({"uav_id": ""}, "uav_id"),
    ],
)
def test_bad_input_is_a_clear_error(kwargs: dict, match: str) -> None:
    a, b = Pose(0.0, 0.0, 0.0), Pose(30.0, 10.0, 1.0)
    leg = dubins.shortest(a, b, R_MIN)
    args = {
        "uav_id": "U1",
        "poses": [a, b],
        "legs": [leg],
        "family": "dubins",
        "target_length": 2 * leg.length,
        "kappa_max": KAPPA_MAX,
    }
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        stretch_to_length(**args)


def test_legs_must_match_poses() -> None:
    a, b, c = Pose(0.0, 0.0, 0.0), Pose(30.0, 10.0, 1.0), Pose(60.0, 0.0, 0.0)
    leg = dubins.shortest(a, b, R_MIN)
    with pytest.raises(ValueError, match="legs"):
        stretch_to_length("U1", [a, c], [leg], "dubins", 100.0, KAPPA_MAX)
    with pytest.raises(ValueError, match="legs"):
        stretch_to_length("U1", [a, b, c], [leg], "dubins", 100.0, KAPPA_MAX)
    tight = dubins.shortest(a, b, 0.5 * R_MIN)
    with pytest.raises(ValueError, match="radius"):
        stretch_to_length("U1", [a, b], [tight], "dubins", 100.0, KAPPA_MAX)


# --------------------------------------------------------------------------------------
# Obstacles
# --------------------------------------------------------------------------------------


def _two_turn_legs() -> tuple[list[Pose], list]:
    poses = [Pose(0.0, 0.0, 0.0), Pose(60.0, 40.0, math.pi / 2), Pose(0.0, 80.0, math.pi)]
    return poses, legs_of("dubins", poses)


def test_obstacle_next_to_the_preferred_stretch_is_avoided() -> None:
    poses, legs = _two_turn_legs()
    target = 1.05 * sum(leg.length for leg in legs)
    free = stretch_to_length("U1", poses, legs, "dubins", target, KAPPA_MAX)
    assert free.how == "radii"
    assert_flyable(free, "dubins")
    changed = [i for i in range(2) if free.legs[i] is not legs[i]]
    assert changed
    # An obstacle on the preferred stretch, at its point farthest from the original path.
    original = Chain(legs)
    orig_pts = original.poses(np.linspace(0.0, original.length, 4001))[:, :2]
    moved = Chain([free.legs[i] for i in changed])
    cand = moved.poses(np.linspace(0.0, moved.length, 401))[:, :2]
    gap = np.min(
        np.hypot(cand[:, None, 0] - orig_pts[None, :, 0], cand[:, None, 1] - orig_pts[None, :, 1]),
        axis=1,
    )
    radius, safety = 0.5, 0.25
    assert gap.max() > radius + safety + 0.5
    centre = cand[int(np.argmax(gap))]
    obstacle = Circle((float(centre[0]), float(centre[1])), radius)
    assert obstacle_conflicts(original, [obstacle], safety) == ()
    assert obstacle_conflicts(free.path, [obstacle], safety) != ()
    st = stretch_to_length(
        "U1", poses, legs, "dubins", target, KAPPA_MAX, obstacles=[obstacle], safety_radius=safety
    )
    assert_flyable(st, "dubins")
    assert obstacle_conflicts(st.path, [obstacle], safety) == ()
    assert "obstacle" not in st.reason
    assert st.reason != free.reason


def test_every_candidate_hitting_returns_the_best_with_a_reason() -> None:
    # An obstacle around the start pose: every stretch of leg 0 passes through it, and the
    # obstacle-free stretches of leg 1 are suppressed by a second obstacle over all of leg 1.
    a, b = Pose(0.0, 0.0, 0.0), Pose(30.0, 30.0, math.pi / 2)
    leg = dubins.shortest(a, b, R_MIN)
    obstacle = Circle((0.0, 0.0), 2.0)
    st = stretch_to_length(
        "U1",
        [a, b],
        [leg],
        "dubins",
        1.2 * leg.length,
        KAPPA_MAX,
        obstacles=[obstacle],
        safety_radius=0.5,
    )
    assert_flyable(st, "dubins")
    assert "meets an obstacle" in st.reason


def test_module_tolerance_is_the_promise() -> None:
    assert STRETCH_TOLERANCE == LENGTH_RTOL


@pytest.mark.parametrize(
    ("b", "factor"),
    [
        (Pose(4.020203036294188, -1.082058119419509, 0.9033414989706925), 1.224808499591671),
        (Pose(3.1902229066743413, -3.7297828946626823, -0.23097726157163034), 1.9161064905657557),
    ],
)
def test_close_poses_are_stretched_by_a_turned_detour(b, factor) -> None:
    # Poses a few turn radii apart: a detour waypoint parallel to the leg jumps from an
    # S-bend straight to a loop, so the target lies in a gap only a turned waypoint reaches.
    a = Pose(0.0, 0.0, 0.0)
    leg = dubins.shortest(a, b, 1.0)
    st = stretch_to_length("U1", [a, b], [leg], "dubins", factor * leg.length, 1.0)
    assert st.how == "detour" and "heading turned" in st.reason, st.reason
    (added,) = st.added
    mid = leg.poses([0.5 * leg.length])[0]
    assert abs(math.remainder(added.pose.heading - mid[2], math.tau)) > 0.1
    for leg_ in st.legs:
        assert isinstance(leg_, dubins.DubinsPath) and min(leg_.radii) >= 1.0 - 1e-12
    assert abs(st.path.length - factor * leg.length) <= LENGTH_RTOL * factor * leg.length


def test_fixed_legs_are_left_as_they_are() -> None:
    poses = [Pose(0.0, 0.0, 0.0), Pose(40.0, 10.0, 0.5), Pose(80.0, 0.0, -0.3)]
    legs = [dubins.shortest(a, b, R_MIN) for a, b in zip(poses[:-1], poses[1:], strict=True)]
    target = 1.1 * sum(leg.length for leg in legs)
    for keep in (0, 1):
        st = stretch_to_length("U1", poses, legs, "dubins", target, KAPPA_MAX, fixed_legs=[keep])
        assert_flyable(st, "dubins")
        # A detour elsewhere may add a pose: the kept leg is the one between its two poses.
        k = st.poses.index(poses[keep])
        assert st.poses[k + 1] == poses[keep + 1]
        assert st.legs[k] is legs[keep]
    with pytest.raises(ValueError, match="fixed_legs"):
        stretch_to_length("U1", poses, legs, "dubins", target, KAPPA_MAX, fixed_legs=[2])


def test_multi_leg_detours_leave_fixed_legs_out() -> None:
    # Three equal straight legs, each of whose continuous detour branch gains less than the
    # deficit (about 0.28 at radius 5): two legs must share it, never the fixed middle one.
    from planner.heuristics.stretch import SOLVE_TOLERANCE, _Detours, _multi_detour_candidates

    poses = [Pose(10.0 * k, 0.0, 0.0) for k in range(4)]
    legs = [dubins.shortest(a, b, R_MIN) for a, b in zip(poses[:-1], poses[1:], strict=True)]
    current = [float(leg.length) for leg in legs]
    deficit = 0.4
    detours = _Detours(
        tuple(legs), tuple(poses), "dubins", KAPPA_MAX, math.nan, current, deficit, frozenset({1})
    )
    found = list(_multi_detour_candidates(detours, SOLVE_TOLERANCE * sum(current)))
    assert found
    for cand in found:
        assert 1 not in cand.legs
        assert {leg for leg, _ in cand.detour} <= {0, 2}
    st = stretch_to_length(
        "U1", poses, legs, "dubins", sum(current) + deficit, KAPPA_MAX, fixed_legs=[1]
    )
    assert st.exact
    k = st.poses.index(poses[1])
    assert st.poses[k + 1] == poses[2] and st.legs[k] is legs[1]


def test_cc_leg_peak_rebuilds_legs_whose_turns_are_below_kappa_max() -> None:
    # Short legs: cc_path picks a peak below kappa_max for many of them.
    from planner.heuristics.stretch import PEAK_MATCH_TOLERANCE, cc_leg_peak

    rng = np.random.default_rng(7)
    kappa, sigma = 0.25, 0.25**2
    reduced = 0
    for _ in range(60):
        a = Pose(0.0, 0.0, float(rng.uniform(-math.pi, math.pi)))
        b = Pose(*rng.uniform(-8.0, 8.0, 2), float(rng.uniform(-math.pi, math.pi)))
        leg = clothoid.cc_path(a, b, kappa, sigma)
        peak = cc_leg_peak(leg)
        assert 0.0 < peak <= kappa
        # An independent witness: the largest curvature along the leg, densely sampled.
        s = np.linspace(0.0, leg.length, 4001)
        assert np.max(np.abs(leg.curvature(s))) <= peak * (1.0 + 1e-12)
        rebuilt = clothoid.cc_word_path(a, b, leg.word, peak, sigma)
        assert abs(rebuilt.length - leg.length) <= PEAK_MATCH_TOLERANCE * max(1.0, leg.length)
        reduced += peak < kappa
    assert reduced >= 10


def test_clothoid_detour_at_zero_offset_is_the_leg() -> None:
    # A short S-bend that cc_path makes at a reduced peak: the detour through the leg's own
    # midpoint pose must rebuild it, not a loop at kappa_max.
    from planner.heuristics.stretch import _Detours, cc_leg_peak

    kappa, sigma = 0.25, 0.25**2
    a, b = Pose(20.0, 3.0, math.pi / 2), Pose(15.0, 17.07, 1.7648)
    leg = clothoid.cc_path(a, b, kappa, sigma)
    assert cc_leg_peak(leg) < kappa
    detours = _Detours((leg,), (a, b), "clothoid", kappa, sigma, [leg.length], 1.0)
    for side in (1, -1):
        scan = detours.scan(0, side)
        assert scan.d[0] == 0.0
        assert abs(scan.y[0] - leg.length) <= 1e-9 * leg.length


def test_smallest_loop_gain_is_the_net_of_the_tightest_full_turn() -> None:
    from planner.heuristics.stretch import smallest_loop_gain

    assert smallest_loop_gain("dubins", 0.25) == pytest.approx(2.0 * math.pi / 0.25, rel=1e-15)
    # A CC full turn at the bounds, built independently: its length less the straight ahead
    # it replaces (it ends on its start's line, with the start heading).
    kappa, sigma = 0.25, 0.25**2
    top = min(kappa, math.sqrt(2.0 * math.pi * sigma))
    loop = clothoid.cc_turn(Pose(0.0, 0.0, 0.0), 2.0 * math.pi, 1, top, sigma)
    assert abs(loop.end.y) < 1e-9 and abs(wrap_angle(loop.end.heading)) < 1e-9
    net = loop.length - loop.end.x
    assert smallest_loop_gain("clothoid", kappa) == pytest.approx(net, rel=1e-9)
    assert smallest_loop_gain("clothoid", kappa, 2.0 * sigma) < net  # sharper: tighter
    from planner.heuristics.legs import PH_FOLLOW_RATIOS

    ratio = PH_FOLLOW_RATIOS[0]
    assert smallest_loop_gain("ph", 0.25) == pytest.approx(2.0 * math.pi / (ratio * 0.25))
    with pytest.raises(ValueError, match="kappa_max"):
        smallest_loop_gain("dubins", 0.0)


#: The vectorised Dubins kernel (unit-radius frame) and the scalar closed forms round
#: differently: lengths and turnings agree to a few ulps of the path's scale.
KERNEL_RTOL = 1e-12


def test_batched_dubins_detour_scans_match_scalar_shortest_paths_in_any_order() -> None:
    # Every sample of every batched scan (all legs, sides and waypoint headings) against
    # two scalar dubins.shortest legs through that sample's waypoint; and the batch a scan
    # comes from (parallel headings first, or a turned one first) does not change it.
    from planner.heuristics.stretch import DETOUR_TURNS, _Detours

    rng = np.random.default_rng(7)
    poses = random_poses(rng, 4, 40.0, 3.0 * R_MIN)
    legs = legs_of("dubins", poses)
    current = [float(leg.length) for leg in legs]

    def make() -> _Detours:
        return _Detours(tuple(legs), tuple(poses), "dubins", KAPPA_MAX, math.nan, current, 2.0)

    parallel_first, turned_first = make(), make()
    keys = [(i, side, t) for t in DETOUR_TURNS for i in range(len(legs)) for side in (1, -1)]
    scans_a = {k: parallel_first.scan(*k) for k in keys}
    scans_b = {k: turned_first.scan(*k) for k in reversed(keys)}
    for key in keys:
        a, b = scans_a[key], scans_b[key]
        assert np.array_equal(a.d, b.d)
        assert np.array_equal(a.y, b.y) and np.array_equal(a.turn, b.turn)
        i = key[0]
        for d, y, turn in zip(a.d, a.y, a.turn, strict=True):
            w = a.waypoint(float(d))
            first = dubins.shortest(poses[i], w, R_MIN)
            second = dubins.shortest(w, poses[i + 1], R_MIN)
            expected_turn = sum(
                length / r
                for p in (first, second)
                for length, r in zip(p.lengths, p.arc_radii, strict=True)
                if r != math.inf
            )
            scale = max(1.0, first.length + second.length)
            assert abs(y - (first.length + second.length)) <= KERNEL_RTOL * scale
            assert abs(turn - expected_turn) <= KERNEL_RTOL * max(1.0, expected_turn)


def _awkward_pose_pairs(rng: np.random.Generator) -> list[tuple[Pose, Pose]]:
    """Random pairs, and the degenerate ones the kernels special-case: coincident poses,
    a pose and its reverse, ends on the start's turning circle."""
    pairs = []
    for _ in range(200):
        a = Pose(*rng.uniform(-30.0, 30.0, 2), rng.uniform(-math.pi, math.pi))
        b = Pose(*rng.uniform(-30.0, 30.0, 2), rng.uniform(-math.pi, math.pi))
        pairs.append((a, b))
    a = Pose(1.0, 2.0, 0.3)
    pairs.append((a, a))
    pairs.append((a, Pose(1.0, 2.0, 0.3 + math.pi)))
    c = (a.x - R_MIN * math.sin(a.heading), a.y + R_MIN * math.cos(a.heading))
    for t in (0.5, 2.0, 4.0):
        pairs.append((a, Pose(c[0] + R_MIN * math.sin(t), c[1] - R_MIN * math.cos(t), t)))
    return pairs


#: Turning summed from a path's pieces against the kernel's sum: a few roundings of
#: lengths of order r apart.
TURNING_RTOL = 1e-14


def test_shortest_length_and_turning_is_the_shortest_paths() -> None:
    # The stretch measures single Dubins legs with dubins.shortest_length_and_turning: the
    # length of dubins.shortest() exactly, its turning (arc lengths over r) to rounding, and
    # the stretch's light poses (_XYH) give the same as Poses.
    from planner.heuristics.stretch import _XYH

    measure = dubins.shortest_length_and_turning
    rng = np.random.default_rng(11)
    pairs = _awkward_pose_pairs(rng)
    radii = rng.uniform(R_MIN, 6.0 * R_MIN, len(pairs))
    for (a, b), r in zip(pairs, radii.tolist(), strict=True):
        length, turning = measure(a, b, r)
        assert measure(_XYH(a.x, a.y, a.heading), _XYH(b.x, b.y, b.heading), r) == (
            length,
            turning,
        )
        path = dubins.shortest(a, b, r)
        assert length == path.length
        arcs = sum(
            piece for letter, piece in zip(path.word, path.lengths, strict=True) if letter != "S"
        )
        assert turning == pytest.approx(arcs / r, rel=TURNING_RTOL, abs=TURNING_RTOL)


def _shortest_knob(leg, cap: float):
    from planner.heuristics.stretch import _dubins_knobs

    return next(k for k in _dubins_knobs(0, leg, R_MIN, cap) if k.name == "shortest")


def test_lazy_scan_of_a_small_grid_is_the_whole_grid_batch_cut() -> None:
    # A scan whose grid is below the kernel's row-by-row size measures its samples one by
    # one; the reference is the batch over the whole grid (the batch kernel called
    # directly), cut where the scan stops.
    from planner.heuristics.stretch import _scan, _scan_grid, _scan_many

    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(40):
        a, b = random_poses(rng, 2, 40.0, 2.0)
        leg = dubins.shortest(a, b, 1.3 * R_MIN)
        cap = float(rng.uniform(2.0, 12.0)) * leg.length
        knob = _shortest_knob(leg, cap)
        grid = _scan_grid(knob.lo, knob.hi)
        if len(grid[0]) + len(grid[1]) >= dubins.SMALL_BATCH:
            continue
        r_ref = min(leg.radii)
        # The knob runs between the leg's own ends (leg.end rounds differently from b).
        a, b = leg.start, leg.end

        def direct(xs: np.ndarray, a: Pose = a, b: Pose = b, r_ref: float = r_ref):
            n = len(xs)
            s = dubins.lengths_and_turning(
                np.tile(a.to_array(), (n, 1)),
                np.tile(b.to_array(), (n, 1)),
                np.maximum(R_MIN, xs * r_ref),
            )
            return s.length, s.turning

        for above in (leg.length + 1.0, leg.length + 0.3 * cap, math.inf):
            for below in (-math.inf, 0.8 * leg.length):
                lazy = _scan(knob, above, below)
                whole = _scan_many(knob, direct, above, below, grid)
                assert np.array_equal(lazy.x, whole.x)
                assert np.array_equal(lazy.y, whole.y)
                assert np.array_equal(lazy.turn, whole.turn)
                assert lazy.origin == whole.origin
                checked += 1
    assert checked >= 30


def test_joint_knob_rows_are_its_batch_rows() -> None:
    # The joint knob of several legs' shortest words scans row by row with the batch's
    # sums; its batch (the legs' batches summed) is the reference.
    from planner.heuristics.stretch import _joint_candidates, _scan

    rng = np.random.default_rng(9)
    poses = random_poses(rng, 4, 40.0, 3.0)
    legs = legs_of("dubins", poses)
    knobs = [replace(_shortest_knob(leg, 300.0), leg=i) for i, leg in enumerate(legs)]
    seen = []

    def spy(knob, above, below):
        seen.append(knob)
        return _scan(knob, above, below)

    import planner.heuristics.stretch as stretch_module

    original = stretch_module._scan
    stretch_module._scan = spy
    try:
        current = [leg.length for leg in legs]
        list(_joint_candidates(knobs, current, 20.0, 1e-9))
    finally:
        stretch_module._scan = original
    (joint,) = seen
    xs = np.array([1.0, 1.25, 1.7, 2.9])
    many = joint.measure_many(xs)
    reference = [kn.measure_many(xs) for kn in knobs]
    assert np.array_equal(many[0], sum(r[0] for r in reference))
    for k, x in enumerate(xs.tolist()):
        assert joint.row(x) == (many[0][k], many[1][k])


def test_depth_bound_stops_only_at_or_above_the_bound() -> None:
    # A candidate whose partial depth reaches the best so far cannot win: the bounded
    # depth is either the full depth or a partial sum at least the bound.
    from planner.heuristics.stretch import _Obstacles

    poses, legs = _two_turn_legs()
    obstacles = [
        Circle((poses[1].x, poses[1].y), 3.0),
        Circle((0.5 * (poses[0].x + poses[1].x), 0.5 * (poses[0].y + poses[1].y)), 2.0),
    ]

    class Obstacle:
        def __init__(self, c: Circle) -> None:
            self.safety_circle = c

    obs = _Obstacles.of([Obstacle(c) for c in obstacles], 0.5)
    full = obs.depth(legs)
    assert full > 0.0
    first = obs.depth(legs[:1])
    for bound in (0.0, 0.5 * first, first, 0.5 * (first + full), full, 2.0 * full):
        got = obs.depth(legs, bound)
        assert got == full or got >= bound
        if bound > full:
            assert got == full


def test_tied_knobs_are_tried_in_scan_order() -> None:
    # Two knobs first reaching the need at the same grid sample: the earlier scan's knob
    # first, whichever objects they are (the order once depended on memory addresses).
    from planner.heuristics.stretch import _knob_candidates, _Scan

    leg = dubins.shortest(Pose(0.0, 0.0, 0.0), Pose(30.0, 10.0, 0.5), R_MIN)
    knob = _shortest_knob(leg, 200.0)
    x = np.array([1.0, 1.25, 1.5625])
    y = np.array([leg.length, leg.length + 1.0, leg.length + 3.0])
    scans = []
    for name in ("first", "second"):
        kn = _replace_knob(knob, name)
        scans.append(_Scan(kn, x, y, np.zeros(3), 0))

    def first_described(order: list) -> str:
        cand = next(_knob_candidates(order, [leg.length], 2.0, 1e-12))
        return cand.description

    assert first_described(scans).startswith("first")
    assert first_described(scans[::-1]).startswith("second")


def _replace_knob(knob, name: str):
    def measure(x: float):
        length = knob.measure(1.0)[0]
        # Linear in x between the scan's samples: the root of +2 is at x = 1 + 2 / 4.
        return length + 4.0 * (x - 1.0), 0.0

    def describe(x: float, p) -> str:
        return f"{name} {x!r}"

    return replace(knob, measure=measure, describe=describe, measure_many=None)


def test_dropping_too_deep_multi_detours_keeps_the_least_deep_stretch(monkeypatch):
    """Every stretch of five_uav_ellipses (Dubins, waypoint repair) is the one chosen when no
    multi-detour is dropped before it is measured: the reference measures every candidate."""
    from planner.heuristics import cooperative
    from planner.heuristics import stretch as st
    from planner.scenario import load_builtin

    calls = []
    original = st.stretch_to_length

    def record(*args, **kwargs):
        calls.append((args, kwargs))
        return original(*args, **kwargs)

    monkeypatch.setattr(st, "stretch_to_length", record)
    cooperative.waypoint_method(load_builtin("five_uav_ellipses"), "dubins")
    monkeypatch.setattr(st, "stretch_to_length", original)
    assert calls
    multi = st._multi_detour_candidates
    drops = []

    def counting(detours, tol, too_deep=None):
        def judged(parts):
            deep = too_deep(parts)
            drops.append(deep)
            return deep

        return multi(detours, tol, None if too_deep is None else judged)

    monkeypatch.setattr(st, "_multi_detour_candidates", counting)
    pruned = [original(*a, **k) for a, k in calls]
    assert any(drops)  # the drop has something to skip

    def measure_all(detours, tol, too_deep=None):
        return multi(detours, tol)

    monkeypatch.setattr(st, "_multi_detour_candidates", measure_all)
    reference = [original(*a, **k) for a, k in calls]
    for got, want in zip(pruned, reference, strict=True):
        assert (got.how, got.exact, got.poses, got.added) == (
            want.how,
            want.exact,
            want.poses,
            want.added,
        )
        assert got.path.length == want.path.length
        assert [repr(leg) for leg in got.legs] == [repr(leg) for leg in want.legs]
        depth = lambda s: s.reason.rsplit("total depth", 1)[-1]  # noqa: E731
        assert depth(got) == depth(want)


# --------------------------------------------------------------------------------------
# A memo shared by the stretches of one plan
# --------------------------------------------------------------------------------------


def _signature(st: Stretch) -> tuple:
    """Everything a stretch returns, exactly (legs by their full repr: every parameter)."""
    return (
        st.how,
        st.exact,
        st.reason,
        st.path.length,
        tuple((p.x, p.y, p.heading) for p in st.poses),
        tuple(repr(leg) for leg in st.legs),
        tuple(repr(w) for w in st.added),
    )


def _plan_like_calls() -> list[tuple[tuple, dict]]:
    """Stretches as a plan makes them: the same UAV again with a leg kept fixed, and
    others; obstacles next to the legs' middles, so that detours on several legs are tried
    and the least deep of several hitting candidates is chosen."""
    from planner.heuristics.stretch import SOLVE_TOLERANCE, _Detours, _multi_detour_candidates

    poses = [Pose(10.0 * k, 0.0, 0.0) for k in range(4)]
    legs = [dubins.shortest(a, b, R_MIN) for a, b in zip(poses[:-1], poses[1:], strict=True)]
    current = [float(leg.length) for leg in legs]
    deficit = 0.4
    detours = _Detours(tuple(legs), tuple(poses), "dubins", KAPPA_MAX, math.nan, current, deficit)
    multi = list(_multi_detour_candidates(detours, SOLVE_TOLERANCE * sum(current)))
    assert len(multi) >= 2  # the stage the memo is for is reached
    obstacles = [Circle((10.0 * k + 5.0, s * 1.2), 0.3) for k in range(3) for s in (1, -1)]
    calls = []
    target = sum(current) + deficit
    for fixed in ((), (0,), (2,), ()):
        kw = {"obstacles": obstacles, "safety_radius": 0.2, "fixed_legs": fixed}
        calls.append((("U1", poses, legs, "dubins", target, KAPPA_MAX), kw))
    rng = np.random.default_rng(7)
    for _ in range(4):
        ps = random_poses(rng, 4, 60.0, 3.0)
        ls = legs_of("dubins", ps)
        total = sum(leg.length for leg in ls)
        for factor, fixed in ((1.02, ()), (1.02, (1,)), (1.3, ())):
            calls.append(
                (("U2", ps, ls, "dubins", factor * total, KAPPA_MAX), {"fixed_legs": fixed})
            )
    return calls


def test_a_shared_memo_changes_no_stretch() -> None:
    # The reference: each stretch without a memo.
    from planner.heuristics.stretch import StretchMemo

    calls = _plan_like_calls()
    alone = [_signature(stretch_to_length(*a, **kw)) for a, kw in calls]
    assert any("meets an obstacle" in s[2] for s in alone)
    assert any(s[0] == "detour" for s in alone)
    memo = StretchMemo()
    for order in (calls, calls[::-1]):
        shared = [_signature(stretch_to_length(*a, **kw, memo=memo)) for a, kw in order]
        assert shared == (alone if order is calls else alone[::-1])


def test_a_repeated_stretch_measures_no_detour_scan_again(monkeypatch) -> None:
    from planner.heuristics.stretch import StretchMemo

    (a, kw), (a_fixed, kw_fixed) = _plan_like_calls()[:2]
    memo = StretchMemo()
    first = stretch_to_length(*a, **kw, memo=memo)
    assert first.how == "detour"
    calls = {"batch": 0, "build": 0}
    batch, build = dubins.lengths_and_turning, dubins.shortest

    def count_batch(*args, **kwargs):
        calls["batch"] += 1
        return batch(*args, **kwargs)

    def count_build(*args):
        calls["build"] += 1
        return build(*args)

    monkeypatch.setattr(dubins, "lengths_and_turning", count_batch)
    again = stretch_to_length(*a, **kw, memo=memo)
    assert _signature(again) == _signature(first)
    assert calls["batch"] == 0
    # The same UAV with a leg kept fixed: its other legs' detour scans are not measured, nor
    # their detour legs built, again.
    monkeypatch.setattr(dubins, "shortest", count_build)
    fixed = stretch_to_length(*a_fixed, **kw_fixed, memo=memo)
    assert calls["batch"] == 0
    assert _signature(fixed) == _signature(stretch_to_length(*a_fixed, **kw_fixed))


def test_memo_keys_tell_signed_zeros_apart() -> None:
    # 0.0 == -0.0 as floats and as dict keys, yet a kernel may tell them apart: a stretch
    # from a pose at -0.0 must get its own scans, not those of the pose at 0.0.
    from planner.heuristics.stretch import StretchMemo

    memo = StretchMemo()
    sizes = []
    for y in (0.0, -0.0):
        poses = [Pose(0.0, y, 0.0), Pose(10.0, 0.0, 0.0), Pose(20.0, 0.0, 0.0)]
        legs = legs_of("dubins", poses)
        target = sum(leg.length for leg in legs) + 0.4
        got = stretch_to_length("U1", poses, legs, "dubins", target, KAPPA_MAX, memo=memo)
        want = stretch_to_length("U1", poses, legs, "dubins", target, KAPPA_MAX)
        assert _signature(got) == _signature(want)
        assert got.how == "detour"
        sizes.append(len(memo._scans))
    # Leg 0's scans again (its start differs in the sign of a zero), not leg 1's (the same
    # numbers): the two legs are alike, so each had half of the first stretch's scans.
    assert sizes[0] > 0
    assert sizes[1] - sizes[0] == sizes[0] // 2


def test_memo_must_be_a_stretch_memo() -> None:
    poses, legs = _two_turn_legs()
    target = 1.05 * sum(leg.length for leg in legs)
    with pytest.raises(ValueError, match="memo"):
        stretch_to_length("U1", poses, legs, "dubins", target, KAPPA_MAX, memo={})


#: ulps the loop's curvature may be lowered by to keep its sweep within its full turns.
LOOP_CURVATURE_ULPS = 4


def test_dubins_loops_sweep_at_most_their_full_turns() -> None:
    # A PH guide follows each 45 degrees of arc with one quintic: a sweep an ulp above
    # 2 pi k would add a ninth sliver piece, making the guided length jump between targets.
    from planner.heuristics.legs import PH_FOLLOW_TURN, ph_following
    from planner.heuristics.stretch import _LoopMaker

    rng = np.random.default_rng(11)
    maker = _LoopMaker("dubins", KAPPA_MAX, math.nan)
    raised = 0
    for _ in range(400):
        turns = int(rng.integers(1, 4))
        net = maker.net_min(turns) * float(rng.uniform(1.0, 3.0))
        direction = int(rng.choice([1, -1]))
        pose = Pose(*rng.uniform(-50.0, 50.0, 2), rng.uniform(-math.pi, math.pi))
        (loop,) = maker.make(pose, net, turns, direction, 0.0)
        arc = loop.path
        assert arc.length == net
        assert abs(arc.sweep) <= 2.0 * math.pi * turns
        assert math.ceil(abs(arc.sweep) / PH_FOLLOW_TURN) == 8 * turns
        assert arc.radius >= R_MIN * (1 - BOUND_RTOL)
        assert arc.direction == direction
        # Only rounding separates it from the radius net / (2 pi k).
        plain = direction * (2.0 * math.pi * turns) / net
        assert abs(arc.curvature_value - plain) <= LOOP_CURVATURE_ULPS * math.ulp(plain)
        raised += abs(plain * net) > 2.0 * math.pi * turns
        assert_pose(arc.end, pose)
        if turns == 1:
            pieces = ph_following(arc, 2.0 * KAPPA_MAX)
            assert len(pieces.paths) == 8
    # The rounding the guard is for does occur: some plain curvatures over-sweep.
    assert raised > 0


def test_cached_knob_rows_are_the_batch_rows_in_any_order() -> None:
    # The clothoid knobs remember their rows (tier scan, joint knob and shrink share grids):
    # every request must return what a fresh batch of exactly those parameters returns.
    from planner.heuristics.stretch import _clothoid_knobs, _scan_grid, cc_leg_peak

    rng = np.random.default_rng(5)
    poses = random_poses(rng, 4, 60.0, 6.0)
    legs = legs_of("clothoid", poses)
    checked = 0
    for i, leg in enumerate(legs):
        knobs = _clothoid_knobs(i, leg, KAPPA_MAX, 200.0)
        for k, kn in enumerate(knobs):
            up, down = _scan_grid(kn.lo, kn.hi)
            grid = np.array(up + down)
            for _ in range(6):
                size = int(rng.integers(1, len(grid) + 1))
                xs = rng.choice(grid, size=size)
                if rng.random() < 0.5:
                    xs = np.concatenate([xs, rng.uniform(kn.lo, kn.hi, 3)])
                got = kn.measure_many(xs)
                # The kernel itself, on exactly these parameters (duplicates included).
                n = len(xs)
                rows = clothoid.cc_lengths_and_turning_at(
                    np.tile(leg.start.to_array(), (n, 1)),
                    np.tile(leg.end.to_array(), (n, 1)),
                    cc_leg_peak(leg) / xs,
                    leg.sharpness_max,
                    word=leg.word if k == 0 else None,
                )
                ref = (rows.length, rows.turning)
                for g, r in zip(got, ref, strict=True):
                    assert g.shape == r.shape == xs.shape
                    assert np.array_equal(g, r, equal_nan=True)
                checked += 1
    assert checked >= 8 * len(legs)


def test_knob_rows_filled_together_are_each_knobs_own_rows() -> None:
    # The tier and joint scans fill several clothoid knobs' rows in one kernel call (words
    # and peaks per row): each knob's rows must be what its own fresh call computes, and
    # the scans then ask the kernel for nothing more.
    from planner.heuristics.stretch import _clothoid_knobs, _fill_rows, _grid_rows, _scan

    rng = np.random.default_rng(17)
    poses = random_poses(rng, 5, 60.0, 6.0)
    legs = legs_of("clothoid", poses)
    knobs = [kn for i, leg in enumerate(legs) for kn in _clothoid_knobs(i, leg, KAPPA_MAX, 200.0)]
    fresh = [kn for i, leg in enumerate(legs) for kn in _clothoid_knobs(i, leg, KAPPA_MAX, 200.0)]
    assert len({kn.measure_many.word for kn in knobs}) >= 2
    requests = _grid_rows(knobs)
    _fill_rows(requests)
    calls = []
    original = clothoid.cc_lengths_and_turning_at

    def spy(*args, **kwargs):
        calls.append(len(args[0]))
        return original(*args, **kwargs)

    clothoid.cc_lengths_and_turning_at = spy
    try:
        for kn in knobs:
            _scan(kn, math.inf, -math.inf)
    finally:
        clothoid.cc_lengths_and_turning_at = original
    assert calls == []
    for (rows, xs), kn in zip(requests, fresh, strict=True):
        assert xs
        want = kn.measure_many(np.array(xs))
        got = rows(np.array(xs))
        for g, w in zip(got, want, strict=True):
            assert np.array_equal(g, w, equal_nan=True)
    # A joint range clamps the grid: only the clamped points are new.
    hi = min(kn.hi for kn in knobs) * 0.9
    new = [len(xs) for _, xs in _grid_rows(knobs, 1.0, hi)]
    assert max(new) == 1


def test_remembered_detour_roots_are_the_roots_solved_again() -> None:
    # The single detour and the multi-detour may solve one scan for one length: the second
    # answer comes from the call's memory and must be what solving again gives.
    from planner.heuristics.stretch import SOLVE_TOLERANCE, _Detours

    rng = np.random.default_rng(3)
    for family in ("clothoid", "dubins"):
        poses = random_poses(rng, 3, 40.0, 4.0)
        legs = legs_of(family, poses)
        current = [float(leg.length) for leg in legs]
        deficit = 0.3 * max(current)
        detours = _Detours(tuple(legs), tuple(poses), family, KAPPA_MAX, SIGMA, current, deficit)
        tol = SOLVE_TOLERANCE * (sum(current) + deficit)
        asked = []
        for i in range(len(legs)):
            for side in (1, -1):
                sc = detours.scan(i, side)
                for share in (1.0, 0.5, 1.0, 0.25, 0.5):
                    for stop in (None, sc.prefix, len(sc.d) + 3):
                        value = current[i] + share * deficit
                        got = detours.first_root(sc, value, tol, stop)
                        want = next(iter(sc.roots(value, tol, stop)), None)
                        assert got == want
                        asked.append(got)
        assert any(x is not None for x in asked)


def _jump_cases():
    """Dubins detour scans whose single-detour solve resamples brackets across a jump (the
    whole-deficit lengths of close poses jump from S-bends to loops)."""
    from planner.heuristics.stretch import SOLVE_TOLERANCE, _Detours, _jump_brackets

    rng = np.random.default_rng(11)
    cases = []
    for _ in range(60):
        if sum(c[3] for c in cases) >= 8:
            break
        # Legs a few turn radii long, a deficit of about a radius: lengths jump from S-bends
        # to loops within the scans (rarely elsewhere).
        poses = random_poses(rng, 4, 10.0, 3.0)
        legs = legs_of("dubins", poses)
        current = [float(leg.length) for leg in legs]
        deficit = R_MIN
        detours = _Detours(
            tuple(legs), tuple(poses), "dubins", KAPPA_MAX, math.nan, current, deficit
        )
        tol = SOLVE_TOLERANCE * (sum(current) + deficit)
        wanted = [
            (detours.scan(i, side, turn), current[i] + deficit)
            for turn in (0.0, math.pi / 2)
            for i in range(len(legs))
            for side in (1, -1)
        ]
        jumps = sum(len(_jump_brackets(sc.d, sc.y, sc.turn, v, tol)) for sc, v in wanted)
        if jumps:
            cases.append((detours, wanted, tol, jumps))
    assert sum(c[3] for c in cases) >= 8  # the resampling is exercised
    return cases


def test_brackets_resampled_together_are_each_resampled_alone() -> None:
    # A bracket's interior points measured in one batch with other scans' are the numbers
    # its scan measures alone (so remembered values do not depend on the batch), and the
    # roots solved from them are those solved without the batch.
    from planner.heuristics.stretch import _jump_brackets, _refine_points

    checked = 0
    for detours, wanted, tol, _ in _jump_cases():
        before = [next(iter(sc.roots(v, tol)), None) for sc, v in wanted]
        detours.refine(wanted, tol)
        for (sc, v), root in zip(wanted, before, strict=True):
            for bracket in _jump_brackets(sc.d, sc.y, sc.turn, v, tol):
                ys, ts = sc.measure_many(_refine_points(*bracket))
                assert sc.refined[bracket] == (ys.tolist(), ts.tolist())
                checked += 1
            assert next(iter(sc.roots(v, tol)), None) == root
    assert checked >= 8


def test_resampled_brackets_agree_with_the_scalar_legs() -> None:
    # The vectorised resampling (which only places sub-brackets) is the two shortest legs'
    # length through each waypoint, to rounding.
    from planner.heuristics.stretch import _jump_brackets, _refine_points

    for detours, wanted, tol, _ in _jump_cases():
        detours.refine(wanted, tol)
        for sc, v in wanted:
            for bracket in _jump_brackets(sc.d, sc.y, sc.turn, v, tol):
                ys, _ = sc.refined[bracket]
                scalar = [sc.measure(float(d))[0] for d in _refine_points(*bracket)]
                np.testing.assert_allclose(ys, scalar, rtol=1e-12, atol=0)


def test_batched_cc_detour_scans_are_each_scan_alone() -> None:
    from planner.heuristics.stretch import DETOUR_TURNS, _Detours

    rng = np.random.default_rng(4)
    checked = 0
    for _ in range(3):
        poses = random_poses(rng, 3, 40.0, 4.0)
        legs = legs_of("clothoid", poses)
        current = [float(leg.length) for leg in legs]
        detours = _Detours(
            tuple(legs), tuple(poses), "clothoid", KAPPA_MAX, SIGMA, current, 0.2 * sum(current)
        )
        for turn in DETOUR_TURNS[:3]:
            for i in range(len(legs)):
                for side in (1, -1):
                    batched = detours.scan(i, side, turn)
                    alone = detours._scan(i, side, turn)
                    assert np.array_equal(batched.d, alone.d)
                    assert np.array_equal(batched.y, alone.y)
                    assert np.array_equal(batched.turn, alone.turn)
                    checked += 1
    assert checked == 3 * 3 * 2 * 2


def test_remembered_knob_values_are_the_values_measured_again() -> None:
    # The memo's knob values (by the exact bits of what the knob reads of its leg) are
    # what a fresh knob of the first leg of those numbers measures, bit for bit.
    from planner.heuristics.stretch import StretchMemo, _dubins_knobs

    memo = StretchMemo()
    for a, kw in _plan_like_calls():
        stretch_to_length(*a, **kw, memo=memo)
    checked = 0
    for (_, _, name), (leg, values) in memo._knobs.items():
        fresh = {k.name: k for k in _dubins_knobs(0, leg, R_MIN, 100.0)}[name]
        for x, value in values.items():
            assert fresh.measure(x) == value
            checked += 1
    assert checked >= 50


def test_ph_guide_with_a_shared_memo_is_the_guide_without(monkeypatch) -> None:
    # The guide's secant steps stretch the same guide legs again: the plan's memo (or the
    # guide's own) saves the repeated measurements without changing any stretch.
    from planner.curves import ph
    from planner.heuristics import stretch as stretch_module
    from planner.heuristics.stretch import StretchMemo, _stretch_ph_by_guide

    cases = []
    for factor in (1.05, 1.4, 2.0):
        a, b, c = Pose(0.0, 0.0, 0.0), Pose(30.0, 0.0, 0.0), Pose(45.0, 12.0, math.pi / 2)
        legs = (ph.quintic_hermite(a, b), ph.quintic_hermite(b, c))
        total = sum(float(leg.length) for leg in legs)
        cases.append(((a, b, c), legs, factor * total))
    memo = StretchMemo()
    shared = [
        _signature(_stretch_ph_by_guide("U1", p, ls, t, 0.5, (), 0.0, 1, memo))
        for p, ls, t in cases + cases[::-1]
    ]
    assert memo._knobs and memo._scans  # the memo was used
    original = stretch_module.stretch_to_length

    def without_memo(*args, memo=None, **kwargs):
        return original(*args, **kwargs)

    monkeypatch.setattr(stretch_module, "stretch_to_length", without_memo)
    alone = [
        _signature(_stretch_ph_by_guide("U1", p, ls, t, 0.5, (), 0.0, 1))
        for p, ls, t in cases + cases[::-1]
    ]
    assert shared == alone
    assert all(s[0] == "guide" and s[1] for s in alone)
