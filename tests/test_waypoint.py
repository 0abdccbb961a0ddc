"""The intermediate-waypoint algorithm on cases whose answer is known by construction.

Every repaired path is checked independently of the repair: the clearance by the
verifier's exact :func:`planner.safety.min_clearance` and by dense sampling of positions,
the curvature by :func:`planner.safety.curvature_profile_max` and by dense samples, and the
poses by evaluating the path at its joints.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.curves import clothoid
from planner.curves.path import Arc, Chain, Line
from planner.geometry import Circle, Pose
from planner.heuristics.conflicts import ObstacleHit, obstacle_hits
from planner.heuristics.legs import LegBuilder, waypoint_poses
from planner.heuristics.waypoint import (
    CURVATURE_LADDER,
    IntermediateWaypoint,
    WaypointRepair,
    intermediate_waypoint,
    repair_with_waypoints,
)
from planner.plan import AddedWaypoint
from planner.safety import CLEARANCE_TOLERANCE, curvature_profile_max, min_clearance
from planner.scenario import load_builtin

#: The waypoint is placed in closed form from X1 and X2, which the verifier locates to
#: ~1e-10 relative; the construction adds only rounding.
PLACE_TOL = 1e-8
#: Dense samples for the independent clearance and curvature checks (scenario units).
SAMPLE_SPACING = 1e-2
#: Curvature of flyable paths: radii are >= 1/kappa_max exactly, so the ratio is 1 to a few
#: ulps (the verifier's CURVATURE_TOLERANCE).
CURVATURE_TOL = 1e-9
#: Poses at the joints of a chain agree to the chain's joint tolerance.
JOINT_TOL = 1e-9

R, RS = 3.0, 1.0  # obstacle radius, UAV safety radius
RHO = R + RS


def _clearance_tol(rho: float) -> float:
    return CLEARANCE_TOLERANCE * max(1.0, rho)


def _straight_poses(length: float = 40.0) -> list[Pose]:
    return [Pose(0.0, 0.0, 0.0), Pose(length, 0.0, 0.0)]


def _sampled_min_gap(path, centre, rho) -> float:
    n = max(2, math.ceil(path.length / SAMPLE_SPACING))
    p = path.poses(np.linspace(0.0, path.length, n + 1))
    return float(np.min(np.hypot(p[:, 0] - centre[0], p[:, 1] - centre[1])) - rho)


def _check_clear_and_flyable(rep: WaypointRepair, obstacles, r: float, kappa_max: float):
    assert rep.cleared, rep.reason
    assert rep.flyable
    assert rep.hits == ()
    for o in obstacles:
        sc = o.safety_circle
        rho = sc.radius + r
        assert min_clearance(rep.path, o, r).distance >= -_clearance_tol(rho)
        assert _sampled_min_gap(rep.path, sc.center, rho) >= -_clearance_tol(rho)
    assert curvature_profile_max(rep.path, kappa_max).ratio <= 1.0 + CURVATURE_TOL
    n = max(2, math.ceil(rep.path.length / SAMPLE_SPACING))
    kappa = rep.path.curvature(np.linspace(0.0, rep.path.length, n + 1))
    assert np.max(np.abs(kappa)) <= kappa_max * (1.0 + CURVATURE_TOL)


def _check_poses(rep: WaypointRepair, given: list[Pose], uav: str = "U"):
    """The path passes through every pose, in order, and the given ones are all kept."""
    assert len(rep.legs) == len(rep.poses) - 1
    joints = rep.path.offsets
    at = rep.path.poses(joints)
    for p, q in zip(rep.poses, at, strict=True):
        assert math.hypot(p.x - q[0], p.y - q[1]) <= JOINT_TOL * max(1.0, math.hypot(p.x, p.y))
    kept = [p for p in rep.poses if p in given]
    assert kept == given
    for a in rep.added:
        assert isinstance(a, AddedWaypoint)
        assert a.uav == uav
        assert a.kind == "obstacle" and a.round >= 1 and a.reason
        assert rep.poses[a.index] == a.pose
    assert len(rep.added) == len(rep.poses) - len(given)


def _hit(path, obstacles, r=RS):
    hits = obstacle_hits(path, obstacles, r)
    assert hits
    return hits[0]


# ------------------------------------------------------------------------- construction


def test_centre_on_a_straight_path():
    # The chord X1X2 = (16, 0) -> (24, 0) passes through the centre (20, 0): both candidates
    # (20, +-4) are equally far, the documented convention takes the right-hand one.
    obstacles = [Circle((20.0, 0.0), R)]
    hit = _hit(Line(Pose(0.0, 0.0, 0.0), 40.0), obstacles)
    wp = intermediate_waypoint(hit, obstacles, RS)
    assert isinstance(wp, IntermediateWaypoint)
    assert wp.centre_side == "on" and wp.side == "right"
    np.testing.assert_allclose(wp.candidates, [[20.0, 4.0], [20.0, -4.0]], atol=PLACE_TOL)
    assert wp.pose.x == pytest.approx(20.0, abs=PLACE_TOL)
    assert wp.pose.y == pytest.approx(-RHO, abs=PLACE_TOL)
    assert math.hypot(wp.pose.x - 20.0, wp.pose.y) == pytest.approx(RHO, abs=PLACE_TOL)
    assert wp.pose.heading == pytest.approx(0.0, abs=PLACE_TOL)
    assert wp.moved_outward == 0.0 and wp.pushed_by == ()
    assert "convention" in wp.note


@pytest.mark.parametrize(
    ("offset", "side", "centre_side"), [(1.0, "right", "left"), (-1.0, "left", "right")]
)
def test_side_opposite_to_the_centre(offset, side, centre_side):
    # Path along +x; centre at (20, offset): left of X1 -> X2 for offset > 0.  The waypoint
    # is the candidate on the other side: (20, offset - 4) or (20, offset + 4).
    obstacles = [Circle((20.0, offset), R)]
    hit = _hit(Line(Pose(0.0, 0.0, 0.0), 40.0), obstacles)
    wp = intermediate_waypoint(hit, obstacles, RS)
    assert wp.centre_side == centre_side and wp.side == side
    expected_y = offset - RHO if side == "right" else offset + RHO
    assert wp.pose.x == pytest.approx(20.0, abs=PLACE_TOL)
    assert wp.pose.y == pytest.approx(expected_y, abs=PLACE_TOL)
    np.testing.assert_allclose(
        wp.candidates, [[20.0, offset + RHO], [20.0, offset - RHO]], atol=PLACE_TOL
    )


@settings(max_examples=60, deadline=None)
@given(
    heading=st.floats(-math.pi, math.pi),
    offset=st.floats(-3.9, 3.9).filter(lambda v: abs(v) > 1e-3),
    # Straight, or curved with a radius below 1000 (the verifier's arc closed forms lose
    # their precision for radii beyond ~1e16 times the scene, a separate matter).
    curvature=st.one_of(st.just(0.0), st.floats(1e-3, 0.02), st.floats(-0.02, -1e-3)),
)
def test_construction_properties(heading, offset, curvature):
    """For any chord: the waypoint is on the inflated circle, on the line through the
    centre orthogonal to X1X2, on the side opposite to the centre, heading along X1X2."""
    start = Pose(-3.0, 2.0, heading)
    path = Line(start, 40.0) if curvature == 0.0 else Arc(start, curvature, 40.0)
    mid = path.poses([20.0])[0]
    n = np.array([-math.sin(mid[2]), math.cos(mid[2])])
    centre = mid[:2] + offset * n
    obstacles = [Circle(tuple(centre), R)]
    hit = _hit(path, obstacles)
    wp = intermediate_waypoint(hit, obstacles, RS)
    x1, x2 = hit.entry_point, hit.exit_point
    d = (x2 - x1) / np.linalg.norm(x2 - x1)
    w = wp.pose.position
    assert np.linalg.norm(w - centre) == pytest.approx(RHO, abs=PLACE_TOL)
    assert abs(float((w - centre) @ d)) <= PLACE_TOL
    cross_c = d[0] * (centre - x1)[1] - d[1] * (centre - x1)[0]
    cross_w = d[0] * (w - x1)[1] - d[1] * (w - x1)[0]
    if abs(cross_c) > 1e-6:
        assert np.sign(cross_w) == -np.sign(cross_c)
        assert wp.side == ("right" if cross_c > 0 else "left")
    assert math.cos(wp.pose.heading - math.atan2(d[1], d[0])) == pytest.approx(1.0, abs=1e-12)
    for row in wp.candidates:
        assert np.linalg.norm(row - centre) == pytest.approx(RHO, abs=PLACE_TOL)


@pytest.mark.parametrize(("curvature", "side"), [(0.1, "right"), (-0.1, "left")])
def test_centre_on_the_chord_of_a_curved_path_keeps_its_side(curvature, side):
    # An arc of radius 10 about O; a circle about C, 6 from O, of inflated radius
    # sqrt(10^2 - 6^2) = 8 meets the arc's circle on a chord through C.  The arc bulges away
    # from O, to the right of X1 -> X2 for a left turn: the waypoint stays on that side.
    sign = 1.0 if curvature > 0 else -1.0
    o = np.array([0.0, 10.0 * sign])
    u = np.array([math.cos(math.radians(-30.0)), sign * math.sin(math.radians(-30.0))])
    centre = o + 6.0 * u
    obstacles = [Circle(tuple(centre), 7.0)]
    hit = _hit(Arc(Pose(0.0, 0.0, 0.0), curvature, 25.0), obstacles)
    wp = intermediate_waypoint(hit, obstacles, RS)
    assert wp.centre_side == "on"
    assert wp.side == side
    assert "already passes" in wp.note
    assert np.linalg.norm(wp.pose.position - centre) == pytest.approx(8.0, abs=PLACE_TOL)


def _pushing_scene():
    # A: (20, 1), inflated 4 -> right-hand candidate N = (20, -3).  B: (20, -4), inflated 2,
    # contains N (distance 1).  D: (20.5, -7.5), inflated 2.
    return [Circle((20.0, 1.0), R), Circle((20.0, -4.0), 1.0), Circle((20.5, -7.5), 1.0)]


def test_waypoint_inside_another_circle_is_pushed_out_along_the_line():
    obstacles = _pushing_scene()
    hit = _hit(Line(Pose(0.0, 0.0, 0.0), 40.0), obstacles)
    assert hit.obstacle_index == 0
    wp = intermediate_waypoint(hit, obstacles, RS, push="inside")
    # Down the line x = 20: out of B at y = -6, which is inside D ((0.5^2 + 1.5^2) < 4);
    # out of D where (y + 7.5)^2 = 4 - 0.25.
    y = -7.5 - math.sqrt(3.75)
    assert wp.pose.x == pytest.approx(20.0, abs=PLACE_TOL)
    assert wp.pose.y == pytest.approx(y, abs=PLACE_TOL)
    assert wp.moved_outward == pytest.approx((1.0 - y) - RHO, abs=PLACE_TOL)
    assert wp.pushed_by == (1, 2)
    assert "moved" in wp.note
    for o in obstacles:
        sc = o.safety_circle
        gap = math.hypot(wp.pose.x - sc.center[0], wp.pose.y - sc.center[1]) - sc.radius - RS
        assert gap >= -_clearance_tol(sc.radius + RS)


def test_cluster_push_reaches_the_clusters_supporting_line():
    # A-B-D overlap in a chain, one cluster; along u = (0, -1) from A's centre the
    # supporting distances are 4 (A), 5 + 2 (B) and 8.5 + 2 (D): the waypoint goes to
    # y = 1 - 10.5, where the line y = -9.5 touches D from below.
    obstacles = _pushing_scene()
    wp = intermediate_waypoint(_hit(Line(Pose(0.0, 0.0, 0.0), 40.0), obstacles), obstacles, RS)
    assert wp.pose.y == pytest.approx(-9.5, abs=PLACE_TOL)
    assert wp.moved_outward == pytest.approx(6.5, abs=PLACE_TOL)
    assert wp.pushed_by[-1] == 2


def test_forced_side_and_bad_arguments():
    obstacles = [Circle((20.0, 1.0), R)]
    hit = _hit(Line(Pose(0.0, 0.0, 0.0), 40.0), obstacles)
    wp = intermediate_waypoint(hit, obstacles, RS, side="left")
    assert wp.side == "left" and wp.pose.y == pytest.approx(5.0, abs=PLACE_TOL)
    assert "forced" in wp.note
    with pytest.raises(ValueError, match="push"):
        intermediate_waypoint(hit, obstacles, RS, push="far")
    with pytest.raises(ValueError, match="side"):
        intermediate_waypoint(hit, obstacles, RS, side="up")
    with pytest.raises(ValueError, match="safety_radius"):
        intermediate_waypoint(hit, obstacles, -1.0)
    with pytest.raises(ValueError, match="obstacle_index"):
        intermediate_waypoint(hit, [], RS)
    with pytest.raises(ValueError, match="ObstacleHit"):
        intermediate_waypoint("hit", obstacles, RS)  # type: ignore[arg-type]


def test_coincident_entry_and_exit_have_no_construction():
    p = np.array([20.0, -4.0])
    hit = ObstacleHit(
        0, Circle((20.0, 0.0), R), Circle((20.0, 0.0), RHO), 1.0, 1.0, p, p, 1.0, 1e-3
    )
    with pytest.raises(ValueError, match="coincide"):
        intermediate_waypoint(hit, [Circle((20.0, 0.0), R)], RS)


# ------------------------------------------------------------------------------ repair


def test_dubins_repair_of_a_centred_circle_hugs_it():
    obstacles = [Circle((20.0, 0.0), R)]
    poses = _straight_poses()
    kappa = 0.5  # minimum radius 2 < R + r = 4: the arcs next to the waypoint can hug
    rep = repair_with_waypoints("U", poses, LegBuilder("dubins", kappa), obstacles, RS)
    _check_clear_and_flyable(rep, obstacles, RS, kappa)
    _check_poses(rep, poses)
    assert rep.rounds == 1
    (added,) = rep.added
    assert added.index == 1 and added.round == 1
    assert added.pose.x == pytest.approx(20.0, abs=PLACE_TOL)
    assert added.pose.y == pytest.approx(-RHO, abs=PLACE_TOL)
    assert "obstacle 0" in added.reason and "right" in added.reason
    # The arcs next to the waypoint are centred on the obstacle: clearance exactly zero.
    assert abs(min_clearance(rep.path, obstacles[0], RS).distance) <= _clearance_tol(RHO)
    for leg in rep.legs:
        assert min(leg.radii) >= 1.0 / kappa


@pytest.mark.parametrize("family", ["dubins", "clothoid", "ph"])
def test_every_family_clears_one_circle(family):
    obstacles = [Circle((20.0, 0.5), R)]
    poses = _straight_poses()
    kappa = 0.5
    rep = repair_with_waypoints("U", poses, LegBuilder(family, kappa), obstacles, RS)
    _check_clear_and_flyable(rep, obstacles, RS, kappa)
    _check_poses(rep, poses)
    assert rep.rounds >= 1 and 1 <= len(rep.added) <= rep.rounds


CLUSTER = [Circle((25.0, 1.0), 3.0), Circle((30.0, -1.5), 3.0), Circle((35.0, 1.0), 3.0)]


@pytest.mark.parametrize(
    ("family", "push"), [("dubins", "cluster"), ("dubins", "inside"), ("clothoid", "cluster")]
)
def test_cluster_of_three_overlapping_circles_needs_rounds(family, push):
    poses = _straight_poses(60.0)
    kappa, r = 0.5, 0.5
    # The three inflated circles overlap pairwise along the path.
    for a, b in ((0, 1), (1, 2)):
        ca, cb = CLUSTER[a], CLUSTER[b]
        assert math.dist(ca.center, cb.center) < ca.radius + cb.radius + 2 * r
    rep = repair_with_waypoints("U", poses, LegBuilder(family, kappa), CLUSTER, r, push=push)
    assert rep.rounds > 1
    _check_clear_and_flyable(rep, CLUSTER, r, kappa)
    _check_poses(rep, poses)
    assert {a.round for a in rep.added} <= set(range(1, rep.rounds + 1))


def test_a_pushed_waypoint_is_recorded_and_the_path_clears():
    # The pushing scene below the path, and a circle above it that overlaps A's (centres 5.5
    # apart, inflated radii 4 + 2): whichever side the repair takes (it weighs the other
    # candidate too), its waypoint is pushed past a cluster.
    obstacles = [*_pushing_scene(), Circle((20.0, 6.5), 1.0)]
    poses = _straight_poses()
    rep = repair_with_waypoints("U", poses, LegBuilder("dubins", 0.5), obstacles, RS)
    _check_clear_and_flyable(rep, obstacles, RS, 0.5)
    _check_poses(rep, poses)
    assert any("moved" in a.reason for a in rep.added)


def test_two_uav_polygons_uav2_repaired_with_dubins():
    sc = load_builtin("two_uav_polygons")
    uav = sc.uav("UAV2")
    poses, _ = waypoint_poses(uav)
    builder = LegBuilder("dubins", uav.kappa_max)
    assert obstacle_hits(Chain([builder.build(*poses).path]), sc.obstacles, uav.safety_radius)
    rep = repair_with_waypoints(uav.id, poses, builder, sc.obstacles, uav.safety_radius)
    _check_clear_and_flyable(rep, sc.obstacles, uav.safety_radius, uav.kappa_max)
    _check_poses(rep, poses, "UAV2")
    assert rep.rounds >= 1
    assert "obstacle 1" in rep.added[0].reason  # P2, the polygon the chapter's UAV2 crosses


def test_clear_path_is_left_alone():
    obstacles = [Circle((20.0, 10.0), R)]
    poses = _straight_poses()
    rep = repair_with_waypoints("U", poses, LegBuilder("dubins", 0.5), obstacles, RS)
    assert rep.cleared and rep.rounds == 0 and rep.added == ()
    assert rep.poses == tuple(poses)
    assert rep.path.length == pytest.approx(40.0, abs=1e-12)


def test_pose_inside_a_circle_cannot_be_cleared():
    obstacles = [Circle((0.5, 0.0), R)]
    rep = repair_with_waypoints("U", _straight_poses(), LegBuilder("dubins", 0.5), obstacles, RS)
    assert not rep.cleared and rep.rounds == 0
    assert "pose 0" in rep.reason and "obstacle 0" in rep.reason
    assert rep.hits


def test_round_limit_returns_the_best_attempt_with_a_reason():
    obstacles = [Circle((20.0, 0.0), R)]
    poses = _straight_poses()
    rep = repair_with_waypoints("U", poses, LegBuilder("dubins", 0.5), obstacles, RS, max_rounds=0)
    assert not rep.cleared and rep.rounds == 0
    assert "round limit 0" in rep.reason
    assert rep.hits and rep.hits[0].obstacle_index == 0
    assert rep.poses == tuple(poses)


@settings(max_examples=25, deadline=None)
@given(
    x=st.floats(10.0, 30.0),
    y=st.floats(-4.5, 4.5),
    radius=st.floats(1.0, 4.0),
)
def test_dubins_repair_of_any_single_circle(x, y, radius):
    obstacles = [Circle((x, y), radius)]
    poses = _straight_poses()
    if abs(y) >= radius + RS or math.hypot(x, y) <= radius + RS + 1e-6:
        return  # no hit, or the start inside
    rep = repair_with_waypoints("U", poses, LegBuilder("dubins", 0.25), obstacles, RS)
    _check_clear_and_flyable(rep, obstacles, RS, 0.25)
    _check_poses(rep, poses)


def test_bad_repair_arguments():
    b = LegBuilder("dubins", 0.5)
    obstacles = [Circle((20.0, 0.0), R)]
    with pytest.raises(ValueError, match="uav_id"):
        repair_with_waypoints("", _straight_poses(), b, obstacles, RS)
    with pytest.raises(ValueError, match="poses"):
        repair_with_waypoints("U", _straight_poses()[:1], b, obstacles, RS)
    with pytest.raises(ValueError, match="builder"):
        repair_with_waypoints("U", _straight_poses(), "dubins", obstacles, RS)  # type: ignore
    with pytest.raises(ValueError, match="safety_radius"):
        repair_with_waypoints("U", _straight_poses(), b, obstacles, 0.0)
    with pytest.raises(ValueError, match="max_rounds"):
        repair_with_waypoints("U", _straight_poses(), b, obstacles, RS, max_rounds=-1)
    with pytest.raises(ValueError, match="push"):
        repair_with_waypoints("U", _straight_poses(), b, obstacles, RS, push="x")


# ------------------------------------------------------------- clothoid legs and rounds

#: The clothoid outward search stops within OUTWARD_BUILT_TOLERANCE * rho (1e-4) of the
#: smallest clearing offset; a thousandth of the move short of it (here beyond that
#: tolerance), the legs still cut the circle measurably.
SHORT_OF_MINIMAL = 1e-3
#: The screen resolves clothoid clearances to a quarter of the verifier's tolerance; dense
#: samples of a leg that touches the circle can only be farther, never nearer.
TOUCH_TOL = CLEARANCE_TOLERANCE


def _candidate_gaps(a: Pose, b: Pose, kappa: float, rho_w: float, centre, rho) -> list[float]:
    """Dense-sample clearances of every clothoid leg the repair may choose from a to b: at
    kappa_max and at the documented ladder of bounds f / rho_w below it."""
    bounds = [kappa] + [f / rho_w for f in CURVATURE_LADDER if f / rho_w < kappa]
    return [_sampled_min_gap(clothoid.cc_path(a, b, k, kappa * kappa), centre, rho) for k in bounds]


def test_clothoid_legs_that_cut_the_circle_move_the_waypoint_outward():
    # A path along +x that must bend down to its end pose: the S-curve of every clothoid
    # leg into the chapter's waypoint M (above the circle) cuts the circle before M, so M
    # is moved outward along the line through the centre until the legs clear.
    kappa, r = 0.25, 0.5
    centre, radius = np.array([10.7, -1.9]), 4.8
    rho = radius + r
    obstacles = [Circle(tuple(centre), radius)]
    poses = [Pose(0.0, 0.0, 0.0), Pose(30.0, -2.0, 0.48)]
    builder = LegBuilder("clothoid", kappa)
    hit = _hit(builder.build(*poses).path, obstacles, r)
    m = intermediate_waypoint(hit, obstacles, r)
    assert m.moved_outward == 0.0
    # The premise: through M itself, every candidate into it enters the circle.
    assert max(_candidate_gaps(poses[0], m.pose, kappa, rho, centre, rho)) < -0.1

    rep = repair_with_waypoints("U", poses, builder, obstacles, r)
    _check_clear_and_flyable(rep, obstacles, r, kappa)
    _check_poses(rep, poses)
    assert rep.rounds == 1
    (wp,) = rep.waypoints
    assert wp.moved_outward > 0.0 and "smallest offset that clears" in wp.note
    assert "moved" in rep.added[0].reason
    # On the same line as M, at the recorded distance, with M's heading.
    u = (m.pose.position - centre) / rho
    np.testing.assert_allclose(
        wp.pose.position, centre + (rho + wp.moved_outward) * u, atol=PLACE_TOL
    )
    assert wp.pose.heading == m.pose.heading
    # Clear by >= 0 (to the screen's resolution), by dense sampling of every leg.
    for leg in rep.legs:
        assert _sampled_min_gap(leg, centre, rho) >= -TOUCH_TOL * rho
    # Minimal: a little closer in, every candidate into the waypoint still cuts the circle.
    from planner.heuristics.waypoint import OUTWARD_BUILT_TOLERANCE

    for short in (wp.moved_outward * SHORT_OF_MINIMAL, OUTWARD_BUILT_TOLERANCE * rho):
        s = rho + wp.moved_outward - short
        p = centre + s * u
        closer = Pose(float(p[0]), float(p[1]), wp.pose.heading)
        assert max(_candidate_gaps(poses[0], closer, kappa, s, centre, rho)) < 0.0


def test_screen_agrees_with_dense_sampling_of_clothoid_paths():
    """The repair's clearance screen on continuous-curvature paths against dense samples:
    where it reports a clearance it is attained (never above the sampled minimum by more
    than its precision), and a circle it calls clear is not entered."""
    from planner.heuristics.clearance import SCREEN_PRECISION, clearances

    rng = np.random.default_rng(20110)
    for _ in range(40):
        a = Pose(*rng.uniform(-20.0, 20.0, 2), rng.uniform(-math.pi, math.pi))
        b = Pose(*rng.uniform(-20.0, 20.0, 2), rng.uniform(-math.pi, math.pi))
        kappa = rng.uniform(0.05, 0.5)
        path = clothoid.cc_path(a, b, kappa, kappa * kappa * rng.uniform(0.5, 3.0))
        q = path.poses(np.linspace(0.0, path.length, 20001))[:, :2]
        centres = rng.uniform(-30.0, 30.0, (10, 2))
        dist = np.min(np.hypot(q[:, None, 0] - centres[:, 0], q[:, None, 1] - centres[:, 1]), 0)
        # Half the circles nearly tangent to the path, where the screen must resolve it.
        radii = np.where(np.arange(10) < 5, dist * rng.uniform(0.99, 1.01, 10), 5.0)
        sampled = dist - radii
        gaps = clearances(path, centres, radii, exact=range(5))
        tol = CLEARANCE_TOLERANCE * np.maximum(1.0, radii)
        # Exact circles: the true minimum lies in [gap - precision, gap] and below sampled.
        assert np.all(gaps[:5] <= sampled[:5] + SCREEN_PRECISION * np.maximum(1.0, radii[:5]))
        # Every circle: called clear (beyond half the tolerance) means not entered.
        clear = gaps >= -0.5 * tol
        assert np.all(sampled[clear] >= -0.5 * tol[clear])


def test_a_waypoint_given_again_is_flown_around_not_doubled():
    # The cooperative loop re-plans through the poses of an earlier repair: the shortest
    # legs into that waypoint (radius 2) dip into the circle (radius 4) next to it.  The
    # repair re-plans the legs hugging the circle instead of adding a second waypoint.
    obstacles = [Circle((20.0, 0.0), R)]
    kappa = 0.5
    builder = LegBuilder("dubins", kappa)
    first = repair_with_waypoints("U", _straight_poses(), builder, obstacles, RS)
    assert first.cleared and len(first.added) == 1
    given = list(first.poses)
    pairs = zip(given[:-1], given[1:], strict=True)
    shortest = Chain([builder.build(a, b).path for a, b in pairs])
    assert obstacle_hits(shortest, obstacles, RS)
    again = repair_with_waypoints("U", given, builder, obstacles, RS)
    _check_clear_and_flyable(again, obstacles, RS, kappa)
    assert again.added == () and again.poses == tuple(given)
    assert again.path.length == pytest.approx(first.path.length, rel=1e-12)
    assert "re-planned" in again.reason


def test_two_uav_polygons_uav1_clothoid_takes_the_shorter_side():
    # Obstacle 0 lies inside UAV1's first continuous-curvature turn.  The chapter's side
    # (inside the turn) can only be reached by a loop; the other candidate passes outside.
    sc = load_builtin("two_uav_polygons")
    uav = sc.uav("UAV1")
    poses, _ = waypoint_poses(uav)
    builder = LegBuilder("clothoid", uav.kappa_max)
    hit = _hit(builder.build(*poses).path, sc.obstacles, uav.safety_radius)
    chapter = intermediate_waypoint(hit, sc.obstacles, uav.safety_radius).pose
    through_chapter = (
        builder.build(poses[0], chapter).path.length + builder.build(chapter, poses[1]).path.length
    )
    rep = repair_with_waypoints(uav.id, poses, builder, sc.obstacles, uav.safety_radius)
    _check_clear_and_flyable(rep, sc.obstacles, uav.safety_radius, uav.kappa_max)
    _check_poses(rep, poses, "UAV1")
    assert "other candidate taken" in rep.added[0].reason
    assert rep.waypoints[0].side != intermediate_waypoint(hit, sc.obstacles, 0.5).side
    assert rep.path.length < through_chapter - 10.0


def test_a_pose_too_close_to_an_obstacle_is_reported():
    # Clothoid legs (kappa_max 0.08, sharpness kappa_max^2): the goal (16.08, 35) heads north
    # 2.5 above an obstacle's inflated circle, within its width; every continuous-curvature
    # path into it descends through the circle.  The repair fails and says so.
    from planner.geometry import Circle

    kappa, r = 0.08, 1.0
    obstacles = (Circle((13.5, 29.5), 2.0),)
    poses = [Pose(34.0, 5.0, math.pi / 2), Pose(16.08, 35.0, math.pi / 2)]
    builder = LegBuilder("clothoid", kappa)
    rep = repair_with_waypoints("UAV2", poses, builder, obstacles, r)
    assert not rep.cleared and rep.hits
    assert "sharpest turns into pose 1" in rep.reason
    # Independently: the sharpest turns into the goal, flown backward, enter the circle.
    sc1 = obstacles[0].safety_circle
    rho = sc1.radius + r
    goal = poses[1]
    back = Pose(goal.x, goal.y, goal.heading + math.pi)
    for d in (1, -1):
        turn = clothoid.cc_turn(back, math.pi, d, kappa, builder.sharpness_max)
        assert _sampled_min_gap(turn, sc1.center, rho) < -0.1


@pytest.mark.parametrize("uav_id", ["UAV1", "UAV2", "UAV3", "UAV4"])
def test_five_uav_ellipses_clothoid_repairs(uav_id):
    # UAV3 crosses the cluster of obstacles 0-2; the others single ellipses, UAV1 three.
    sc = load_builtin("five_uav_ellipses")
    uav = sc.uav(uav_id)
    poses, _ = waypoint_poses(uav)
    builder = LegBuilder("clothoid", uav.kappa_max)
    rep = repair_with_waypoints(uav.id, poses, builder, sc.obstacles, uav.safety_radius)
    _check_clear_and_flyable(rep, sc.obstacles, uav.safety_radius, uav.kappa_max)
    _check_poses(rep, poses, uav_id)
    assert rep.rounds >= 1
    if uav_id == "UAV3":
        assert {a.reason.split(" ")[1] for a in rep.added} & {"0", "1", "2"}


# ------------------------------------------------------------ the Dubins candidate screen

#: Dense samples of a Dubins path for the independent distance check (scenario units):
#: between samples the distance (1-Lipschitz in arc length) cannot dip more than half this
#: below them.
DUBINS_SAMPLE_SPACING = 1e-3
#: Sampled positions (the path's own pose evaluation) and the screen's closed forms agree to
#: the rounding of coordinates of size ~1e2, ~1e-13; this is far above it.
DUBINS_ROUNDING_TOL = 1e-9


def _random_dubins_case(rng: np.random.Generator):
    """Two poses, a minimum radius, a hugging radius and a few circles, some near the poses
    and some far (so that the reach bound prunes)."""
    a = Pose(*rng.uniform(-20.0, 20.0, 2), rng.uniform(-math.pi, math.pi))
    b = Pose(*rng.uniform(-20.0, 20.0, 2), rng.uniform(-math.pi, math.pi))
    kappa = rng.uniform(0.1, 1.0)
    rho_w = (1.0 / kappa) * rng.uniform(0.5, 3.0)
    k = int(rng.integers(1, 8))
    centres = np.vstack([rng.uniform(-25.0, 25.0, (k, 2)), rng.uniform(-200.0, 200.0, (k, 2))])
    radii = np.concatenate([rng.uniform(0.5, 8.0, k), rng.uniform(0.5, 20.0, k)])
    return a, b, kappa, rho_w, centres, radii


def _sampled_distances_to(path, centres) -> np.ndarray:
    n = max(2, math.ceil(path.length / DUBINS_SAMPLE_SPACING))
    p = path.poses(np.linspace(0.0, path.length, n + 1))
    return np.min(np.hypot(p[:, None, 0] - centres[:, 0], p[:, None, 1] - centres[:, 1]), axis=0)


def test_dubins_candidate_distances_are_the_screens_and_dense_samples_bound_them():
    from planner.heuristics.clearance import clearances
    from planner.heuristics.waypoint import (
        _dubins_candidates,
        _dubins_distances,
        _dubins_path,
    )

    rng = np.random.default_rng(7)
    for _ in range(40):
        a, b, kappa, rho_w, centres, radii = _random_dubins_case(rng)
        builder = LegBuilder("dubins", kappa)
        wrap = "L" if rng.random() < 0.5 else "R"
        cands = _dubins_candidates(builder, a, b, wrap, rho_w, bool(rng.random() < 0.5))
        circles = list(range(len(radii)))
        got = _dubins_distances([(a, c, circles) for c in cands], *centres.T.tolist())
        for c, d in zip(cands, got, strict=True):
            path = _dubins_path(a, c)
            assert path.length == c[0]
            # Bit for bit the per-path screen (which the verifier's hits are checked against).
            assert np.array_equal(np.array(d) - radii, clearances(path, centres, radii))
            sampled = _sampled_distances_to(path, centres)
            assert np.all(np.array(d) <= sampled + DUBINS_ROUNDING_TOL)
            assert np.all(
                sampled <= np.array(d) + 0.5 * DUBINS_SAMPLE_SPACING + DUBINS_ROUNDING_TOL
            )


def _reference_choice(builder, a, b, own, centres, radii, wrap, rho_w, at_end):
    """The documented rule, judged on every candidate (built with the public Dubins API)
    against every circle: shortest first, the first clear of every circle wins, else the
    least (enters own, other circles entered, length), the first of equal keys."""
    from planner.curves import dubins
    from planner.heuristics.clearance import clearances

    rmin = 1.0 / builder.kappa_max
    cands = list(dubins.candidates(a, b, rmin))
    if rho_w > rmin:
        for word in dubins.WORDS:
            if (word[-1] if at_end else word[0]) != wrap:
                continue
            rr = [rmin] * (2 if word[1] == "S" else 3)
            rr[-1 if at_end else 0] = rho_w
            try:
                cands.append(dubins.path(a, b, word, tuple(rr)))
            except ValueError:
                pass
    cands.sort(key=lambda p: p.length)
    tol = CLEARANCE_TOLERANCE * np.maximum(1.0, radii)
    best = None
    for p in cands:
        g = clearances(p, centres, radii)
        hit = g < -tol
        mine = int(np.count_nonzero(hit[own]))
        key = (mine != 0, int(np.count_nonzero(hit)) - mine, p.length)
        if best is None or key < best[0]:
            best = (key, p, float(np.min(g[own])))
        if best[0][:2] == (False, 0):
            break
    return best


def test_dubins_choice_is_the_rule_judged_on_every_candidate_and_circle():
    from planner.heuristics.waypoint import _choose_leg, _Screen

    rng = np.random.default_rng(11)
    for _ in range(60):
        a, b, kappa, rho_w, centres, radii = _random_dubins_case(rng)
        builder = LegBuilder("dubins", kappa)
        own = [int(rng.integers(0, len(radii)))]
        wrap = "L" if rng.random() < 0.5 else "R"
        at_end = bool(rng.random() < 0.5)
        got = _choose_leg(builder, a, b, own, _Screen(centres, radii), wrap, rho_w, at_end)
        key, path, own_gap = _reference_choice(
            builder, a, b, own, centres, radii, wrap, rho_w, at_end
        )
        assert got.leg.path.word == path.word
        assert got.leg.path.radii == path.radii and got.leg.path.lengths == path.lengths
        assert (not got.clear_own, got.others) == key[:2]
        assert got.own_gap == own_gap


def _best_margin(builder, a, w, b, obstacles, j, r, rho_w) -> float:
    """The clearance to obstacle ``j`` of the legs the documented rule chooses into and out
    of ``w`` (every candidate judged against every circle), by the verifier's arithmetic."""
    circles = [o.safety_circle for o in obstacles]
    centres = np.array([c.center for c in circles])
    radii = np.array([c.radius + r for c in circles])
    cx, cy = centres[j]
    # The legs turn around the centre on its side of the waypoint's heading.
    left = math.cos(w.heading) * (cy - w.y) - math.sin(w.heading) * (cx - w.x)
    wrap = "L" if left > 0.0 else "R"
    gaps = []
    for p, q, at_end in ((a, w, True), (w, b, False)):
        _, path, _ = _reference_choice(builder, p, q, [j], centres, radii, wrap, rho_w, at_end)
        gaps.append(min_clearance(path, obstacles[j], r).distance)
    return min(gaps)


def test_dubins_waypoint_moved_outward_is_the_smallest_offset_that_clears(monkeypatch):
    # two_uav_ph, UAV2: through the chapter's waypoint the shortest leg out of it cuts the
    # circle, so the waypoint moves outward until a leg (RLR) clears; just below that offset
    # the leg chosen is again one that cuts deeply, so the clearance jumps there.  Those legs
    # loop, so the repair itself slides the waypoint along the circle instead
    # (LOOP_FREE_WAYPOINT_RULE, tests/test_waypoint_loops.py); the outward search's
    # guarantee is tested here on the chapter's waypoint, the slide switched off.
    from planner.heuristics import waypoint as wp_module
    from planner.heuristics.waypoint import OUTWARD_TOLERANCE

    monkeypatch.setattr(wp_module, "_slid", lambda *args: None)

    sc = load_builtin("two_uav_ph")
    uav = sc.uavs[1]
    builder = LegBuilder("dubins", uav.kappa_max)
    poses = waypoint_poses(uav)[0]
    rep = repair_with_waypoints(uav.id, poses, builder, sc.obstacles, uav.safety_radius)
    _check_clear_and_flyable(rep, sc.obstacles, uav.safety_radius, uav.kappa_max)
    (wp,) = rep.waypoints
    assert wp.moved_outward > 0.0 and "smallest offset that clears" in wp.note
    obstacle = sc.obstacles[wp.obstacle_index]
    c = obstacle.safety_circle
    centre, rho = np.array(c.center), c.radius + uav.safety_radius
    u = (wp.pose.position - centre) / (rho + wp.moved_outward)
    a, b = rep.poses[0], rep.poses[2]

    def margin(s: float) -> float:
        p = centre + s * u
        w = Pose(float(p[0]), float(p[1]), wp.pose.heading)
        return _best_margin(builder, a, w, b, sc.obstacles, wp.obstacle_index, uav.safety_radius, s)

    s = rho + wp.moved_outward
    assert margin(s) >= -_clearance_tol(rho)  # clears (tangency allowed)
    # The documented guarantee: within OUTWARD_TOLERANCE * rho of the smallest clearing
    # offset, so that far closer in the legs chosen still cut the circle.
    assert margin(s - OUTWARD_TOLERANCE * rho) < -_clearance_tol(rho)


@settings(max_examples=40, deadline=None)
@given(
    along=st.floats(0.02, 0.98),
    offset=st.floats(-3.0, 3.0),
    radius=st.floats(0.5, 4.0),
)
def test_prober_says_entered_only_where_the_screen_finds_a_hit(along, offset, radius):
    from planner.heuristics import waypoint as wp
    from planner.heuristics.clearance import clearances

    a, b = Pose(0.0, 0.0, 0.3), Pose(30.0, 12.0, -1.0)
    path = clothoid.cc_path(a, b, 0.25, 0.0625)
    p = path.poses(np.array([along * path.length]))[0]
    centre = (p[0] - offset * math.sin(p[2]), p[1] + offset * math.cos(p[2]))
    far = (centre[0] + 50.0, centre[1])  # a second circle nowhere near the leg
    r = 0.5
    centres = np.array([centre, far])
    radii = np.array([radius, 1.0]) + r
    screen = wp._Screen(centres, radii)
    probe = wp._Prober(path, screen)
    for exact in ((), (0,)):
        g = clearances(path, centres, radii, exact)
        for j in range(2):
            if probe.enters(j):
                assert g[j] < -screen.tol[j]
    # Independently: a circle about a point of the leg is entered by about its radius.
    if abs(offset) < 0.5 * radius:
        assert probe.enters(0)
    assert not probe.enters(1)


# ------------------------------------------------- work the repair reuses, against redoing it


def _unpruned(monkeypatch) -> None:
    """The repair without its reuse: every waypoint's legs chosen afresh, every leg probed
    afresh, and every round's options weighed even when the last round left the path as it
    was."""
    from planner.heuristics import waypoint as wp

    monkeypatch.setattr(wp, "_through", wp._through_at)
    monkeypatch.setattr(wp._Screen, "prober", lambda self, path: wp._Prober(path, self))
    monkeypatch.setattr(wp, "_unchanged", lambda choice, legs, flyable: False)


def _same_repair(got: WaypointRepair, ref: WaypointRepair) -> None:
    assert got.poses == ref.poses
    assert (got.rounds, got.cleared, got.flyable, got.reason) == (
        ref.rounds,
        ref.cleared,
        ref.flyable,
        ref.reason,
    )
    assert got.added == ref.added
    assert len(got.hits) == len(ref.hits)
    for h, k in zip(got.hits, ref.hits, strict=True):
        assert (h.obstacle_index, h.entry_s, h.exit_s, h.deepest_s, h.depth) == (
            k.obstacle_index,
            k.entry_s,
            k.exit_s,
            k.deepest_s,
            k.depth,
        )
        for u, v in ((h.entry_point, k.entry_point), (h.exit_point, k.exit_point)):
            assert np.array_equal(u, v)
    assert [w.pose for w in got.waypoints] == [w.pose for w in ref.waypoints]
    assert [w.note for w in got.waypoints] == [w.note for w in ref.waypoints]
    assert len(got.legs) == len(ref.legs)
    for p, q in zip(got.legs, ref.legs, strict=True):
        assert p.length == q.length
        s = np.linspace(0.0, float(p.length), 33)
        assert np.array_equal(p.poses(s), q.poses(s))


def _random_cluster_case(rng: np.random.Generator):
    """Two poses across a field with a few overlapping circles between them (clusters need
    several rounds; some rounds re-plan a leg to the leg it has)."""
    a = Pose(0.0, float(rng.uniform(-5, 5)), float(rng.uniform(-0.6, 0.6)))
    b = Pose(60.0, float(rng.uniform(-5, 5)), float(rng.uniform(-0.6, 0.6)))
    n = int(rng.integers(3, 8))
    x0 = rng.uniform(20.0, 40.0)
    centres = [(x0 + rng.uniform(-9, 9), rng.uniform(-7, 7)) for _ in range(n)]
    return [a, b], [Circle(c, float(rng.uniform(2.0, 6.0))) for c in centres]


def _repairs(poses, obstacles, family, kappa):
    builder = LegBuilder(family, kappa)
    return repair_with_waypoints("U", poses, builder, obstacles, RS)


@pytest.mark.parametrize("family", ["dubins", "clothoid"])
def test_reuse_gives_the_repair_that_redoes_everything(family, monkeypatch):
    rng = np.random.default_rng(20240611)
    cases = [_random_cluster_case(rng) for _ in range(12)]
    got = [_repairs(p, o, family, 0.2) for p, o in cases]
    _unpruned(monkeypatch)
    for (p, o), g in zip(cases, got, strict=True):
        _same_repair(g, _repairs(p, o, family, 0.2))


def test_rounds_that_leave_the_path_as_it_was_are_not_weighed_again(monkeypatch):
    # five_uav_ellipses UAV5 (clothoid) ends in rounds that re-plan a leg to the leg it has:
    # the next rounds are not weighed again, and the repair is the one that weighs them.
    from planner.heuristics import waypoint as wp

    sc = load_builtin("five_uav_ellipses")
    uav = sc.uav("UAV5")
    poses, _ = waypoint_poses(uav)
    builder = LegBuilder("clothoid", uav.kappa_max)
    options = wp._replan_options
    calls: list[int] = []

    def counting(*args, **kwargs):
        calls.append(1)
        return options(*args, **kwargs)

    monkeypatch.setattr(wp, "_replan_options", counting)
    got = repair_with_waypoints(uav.id, poses, builder, sc.obstacles, uav.safety_radius)
    weighed = len(calls)
    calls.clear()
    _unpruned(monkeypatch)
    ref = repair_with_waypoints(uav.id, poses, builder, sc.obstacles, uav.safety_radius)
    _same_repair(got, ref)
    assert not ref.cleared and "re-planned" in ref.reason
    # Every round weighed its options there; here some were not weighed again.
    assert len(calls) == ref.rounds
    assert weighed < ref.rounds


def test_a_probe_asked_again_answers_as_a_fresh_one():
    from planner.heuristics import waypoint as wp

    rng = np.random.default_rng(7)
    a, b = Pose(0.0, 0.0, 0.3), Pose(30.0, 12.0, -1.0)
    path = clothoid.cc_path(a, b, 0.25, 0.0625)
    centres = np.column_stack([rng.uniform(-5, 35, 40), rng.uniform(-10, 20, 40)])
    radii = rng.uniform(0.5, 6.0, 40)
    screen = wp._Screen(centres, radii)
    probe = screen.prober(path)
    assert screen.prober(path) is probe
    order = rng.permutation(np.repeat(np.arange(40), 2))
    for j in order:
        assert probe.enters(int(j)) == wp._Prober(path, screen).enters(int(j))


#: Dense samples along a ray for the straight-line bound: the sum of distances is
#: 2-Lipschitz in the ray parameter, so a sampled minimum is within one spacing of the
#: true one.
RAY_SAMPLES = 200_001
#: The bound takes off a relative rounding slack of 1e-9 (waypoint._BOUND_SLACK); a bound
#: within twice that of the sampled minimum is tight.
RAY_BOUND_SLACK = 2e-9


def test_ray_chord_bound_is_the_minimum_over_the_ray():
    from planner.heuristics.waypoint import _ray_chord_bound

    rng = np.random.default_rng(5)
    below_start = 0
    for n in range(300):
        a = Pose(*rng.uniform(-20.0, 20.0, 2), 0.0)
        b = Pose(*rng.uniform(-20.0, 20.0, 2), 0.0)
        if n % 10 == 0:  # a and b on the line
            b = Pose(a.x + 3.0, a.y - 1.0, 0.0)
        centre = rng.uniform(-10.0, 10.0, 2)
        phi = rng.uniform(-math.pi, math.pi)
        u = np.array([math.cos(phi), math.sin(phi)])
        if n % 10 == 0:
            centre = np.array([a.x, a.y]) - 2.0 * np.array([3.0, -1.0]) / math.hypot(3.0, -1.0)
            u = np.array([3.0, -1.0]) / math.hypot(3.0, -1.0)
        s0 = float(rng.uniform(0.0, 15.0))
        far = s0 + 4.0 * (np.hypot(*(centre - a.position)) + np.hypot(*(centre - b.position)))
        s = np.linspace(s0, far + 10.0, RAY_SAMPLES)
        p = centre[None, :] + s[:, None] * u[None, :]
        f = np.hypot(p[:, 0] - a.x, p[:, 1] - a.y) + np.hypot(p[:, 0] - b.x, p[:, 1] - b.y)
        bound = _ray_chord_bound(a, b, centre, u, s0)
        spacing = s[1] - s[0]
        assert bound <= float(np.min(f))
        assert bound >= float(np.min(f)) - 2.0 * spacing - RAY_BOUND_SLACK * (1.0 + bound)
        below_start += bool(float(np.min(f)) < f[0] - 1e-6)
    # The minimum is often farther out than the ray's start, where a bound taken at the
    # start alone would overstate it.
    assert below_start > 30


def _no_other_side_rule(monkeypatch) -> None:
    from planner.heuristics import waypoint as wp

    monkeypatch.setattr(wp, "_other_side_bound", lambda builder, a, w, b: -math.inf)


@pytest.mark.parametrize("family", ["dubins", "clothoid"])
def test_the_other_side_skipped_by_the_ray_bound_would_not_have_won(family, monkeypatch):
    # The straight-line bound over the other waypoint's whole ray is sound: the repairs
    # that search the other side whatever the bound says are the same.
    from planner.heuristics import waypoint as wp

    _no_other_side_rule(monkeypatch)
    through = wp._through_at
    calls: list[int] = []

    def counting(*args, **kwargs):
        calls.append(1)
        return through(*args, **kwargs)

    monkeypatch.setattr(wp, "_through_at", counting)
    rng = np.random.default_rng(20240612)
    cases = [_random_cluster_case(rng) for _ in range(12)]
    got = [_repairs(p, o, family, 0.2) for p, o in cases]
    pruned = len(calls)
    calls.clear()
    monkeypatch.setattr(wp, "_ray_chord_bound", lambda *args: -math.inf)
    for (p, o), g in zip(cases, got, strict=True):
        _same_repair(g, _repairs(p, o, family, 0.2))
    # The bound did skip other sides (fewer legs through waypoints were asked for).
    assert pruned < len(calls)


@pytest.mark.parametrize("family", ["dubins", "clothoid", "ph"])
def test_other_side_bound_is_below_every_flyable_pair_of_legs_through_it(family):
    # OTHER_SIDE_RULE compares with the Dubins legs at kappa_max where the other waypoint is
    # first placed: no flyable legs through it are shorter (built here by the family).
    from planner.heuristics.waypoint import _other_side_bound

    rng = np.random.default_rng(3)
    kappa = 0.2
    builder = LegBuilder(family, kappa)
    n = 6 if family == "ph" else 30
    for _ in range(n):
        a = Pose(0.0, float(rng.uniform(-5, 5)), float(rng.uniform(-1.0, 1.0)))
        b = Pose(40.0, float(rng.uniform(-5, 5)), float(rng.uniform(-1.0, 1.0)))
        w = Pose(float(rng.uniform(10, 30)), float(rng.uniform(-12, 12)), float(rng.uniform(-1, 1)))
        bound = _other_side_bound(builder, a, w, b)
        first, second = builder.build(a, w), builder.build(w, b)
        if first.flyable and second.flyable:
            assert bound <= first.path.length + second.path.length


def test_two_uav_ph_other_side_not_searched_and_nothing_lost(monkeypatch):
    # two_uav_ph, PH legs: the other waypoint of each UAV's hit needs Dubins loops at
    # kappa_max (about 110 and 187 long against legs of 38 and 37 on the chapter's side),
    # so it is not searched; searching it finds nothing better.
    from planner.heuristics import waypoint as wp

    sc = load_builtin("two_uav_ph")
    through = wp._through_at
    calls: list[int] = []

    def counting(*args, **kwargs):
        calls.append(1)
        return through(*args, **kwargs)

    for uav in sc.uavs:
        poses, _ = waypoint_poses(uav)
        builder = LegBuilder("ph", uav.kappa_max)
        calls.clear()
        monkeypatch.setattr(wp, "_through_at", counting)
        got = repair_with_waypoints(uav.id, poses, builder, sc.obstacles, uav.safety_radius)
        pruned = len(calls)
        calls.clear()
        _no_other_side_rule(monkeypatch)
        ref = repair_with_waypoints(uav.id, poses, builder, sc.obstacles, uav.safety_radius)
        monkeypatch.undo()
        assert got.cleared and pruned < len(calls)
        _same_repair(got, ref)


def test_ph_hugging_leg_is_clean_and_within_the_slack_of_the_ladders_leg(monkeypatch):
    # PH_HUG_RULE against the ladder from kappa_max down (the rule with the slack off), on
    # the legs the repairs of five_uav_ellipses ask for: a hugging leg taken is clean and at
    # most PH_HUG_SLACK longer than the Dubins path at kappa_max, hence than the ladder's.
    from planner.curves import dubins
    from planner.heuristics import waypoint as wp

    sc = load_builtin("five_uav_ellipses")
    choose = wp._choose_leg
    asked: list[tuple] = []

    def recording(builder, a, b, own, screen, wrap, rho_w, at_end, lazy=False):
        asked.append((builder, a, b, tuple(own), screen, wrap, rho_w, at_end))
        return choose(builder, a, b, own, screen, wrap, rho_w, at_end, lazy)

    monkeypatch.setattr(wp, "_choose_leg", recording)
    for uav_id in ("UAV1", "UAV4"):
        uav = sc.uav(uav_id)
        poses, _ = waypoint_poses(uav)
        builder = LegBuilder("ph", uav.kappa_max)
        repair_with_waypoints(uav.id, poses, builder, sc.obstacles, uav.safety_radius)
    monkeypatch.undo()
    taken = 0
    for builder, a, b, own, screen, wrap, rho_w, at_end in asked:
        fresh = wp._Screen(screen.centres, screen.radii)
        got = wp._choose_leg(builder, a, b, own, fresh, wrap, rho_w, at_end)
        with monkeypatch.context() as m:
            m.setattr(wp, "PH_HUG_SLACK", -1.0)
            ladder = wp._choose_leg(
                builder, a, b, own, wp._Screen(screen.centres, screen.radii), wrap, rho_w, at_end
            )
        if got.how == ladder.how:
            assert got.leg.path.length == ladder.leg.path.length
            continue
        taken += 1
        shortest = float(
            dubins.shortest(a, b, 1.0 / builder.kappa_max).length
        )  # no flyable leg is shorter
        assert got.key[:3] == (False, False, 0)
        assert got.leg.path.max_curvature <= builder.kappa_max
        assert shortest <= ladder.leg.path.length
        assert got.leg.path.length <= (1.0 + wp.PH_HUG_SLACK) * shortest
        assert got.leg.path.length <= (1.0 + wp.PH_HUG_SLACK) * ladder.leg.path.length
        assert "curvature bound" in got.how
    assert taken > 0


def test_the_repair_starts_from_given_legs():
    """``initial_legs``: the builder's own legs give the default repair; legs that already
    clear are left alone where the builder's would need a waypoint."""
    from planner.curves import dubins
    from planner.heuristics.legs import Leg

    obstacles = [Circle((20.0, 0.5), R)]
    poses = _straight_poses()
    builder = LegBuilder("dubins", 0.5)
    default = repair_with_waypoints("U", poses, builder, obstacles, RS)
    own = [builder.build(a, b) for a, b in zip(poses[:-1], poses[1:], strict=True)]
    same = repair_with_waypoints("U", poses, builder, obstacles, RS, initial_legs=own)
    assert same.poses == default.poses and same.rounds == default.rounds
    assert same.path.length == default.path.length and same.added == default.added
    assert default.rounds >= 1
    # Around the circle already: two Dubins paths through a pose 6 above its centre.
    over = Pose(20.0, 6.5, 0.0)
    around = Chain([dubins.shortest(poses[0], over, 2.0), dubins.shortest(over, poses[1], 2.0)])
    assert min_clearance(around, obstacles[0], RS).distance > 0.0
    given = repair_with_waypoints(
        "U", poses, builder, obstacles, RS, initial_legs=[Leg(around, True)]
    )
    assert given.cleared and given.rounds == 0 and given.added == ()
    # The repair keeps the given legs: their chain, summed in the same order.
    assert given.path.length == around.length


def test_given_legs_must_match_the_poses():
    from planner.curves import dubins
    from planner.heuristics.legs import Leg

    poses = _straight_poses()
    builder = LegBuilder("dubins", 0.5)
    leg = Leg(dubins.shortest(poses[0], poses[1], 2.0), True)
    with pytest.raises(ValueError, match="initial_legs must be 1 Leg"):
        repair_with_waypoints("U", poses, builder, [], RS, initial_legs=[leg, leg])
    with pytest.raises(ValueError, match="initial_legs must be 1 Leg"):
        repair_with_waypoints("U", poses, builder, [], RS, initial_legs=[leg.path])
    with pytest.raises(ValueError, match="initial_legs must be 1 Leg"):
        repair_with_waypoints("U", poses, builder, [], RS, initial_legs=leg)
    off = Leg(dubins.shortest(poses[0], Pose(40.0, 1e-3, 0.0), 2.0), True)
    with pytest.raises(ValueError, match=r"initial_legs\[0\] must end at poses\[1\]"):
        repair_with_waypoints("U", poses, builder, [], RS, initial_legs=[off])
