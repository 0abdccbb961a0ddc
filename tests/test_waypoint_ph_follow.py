"""PH_WAYPOINT_FOLLOW_RULE: PH legs next to an added waypoint that follow a Dubins path where
the single quintic must loop (or cannot fly), and the repair's result with their joints as
poses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.curves import dubins, ph
from planner.geometry import Pose
from planner.heuristics import waypoint as wpm
from planner.heuristics.conflicts import obstacle_hits
from planner.heuristics.legs import LegBuilder, LegMemo, ph_following_dubins, waypoint_poses
from planner.scenario import load_builtin

#: Poses of consecutive legs meet to rounding of a quintic's end evaluated from its control
#: points (1e-12 relative); far below any geometry of the fields.
JOINT_TOLERANCE = 1e-9


def _repair(name: str, uav_id: str, follower=True, monkeypatch=None):
    sc = load_builtin(name)
    uav = sc.uav(uav_id)
    poses, _ = waypoint_poses(uav)
    builder = LegBuilder("ph", uav.kappa_max, memo=LegMemo())
    if not follower:
        from planner.heuristics.legs import LegPieces

        monkeypatch.setattr(wpm, "_follower", lambda s, a, b, k: LegPieces((), (a, b), False))
    got = wpm.repair_with_waypoints(uav.id, poses, builder, sc.obstacles, uav.safety_radius)
    return sc, uav, poses, got


def _check_consistent(sc, uav, given, got):
    """Poses, legs and added indices of a repair agree; no pose other than the given ones is
    inside an inflated circle (tolerance none)."""
    legs = got.legs
    assert len(legs) == len(got.poses) - 1
    for k, leg in enumerate(legs):
        for q, p in ((leg.start, got.poses[k]), (leg.end, got.poses[k + 1])):
            scale = max(1.0, abs(p.x), abs(p.y))
            assert math.hypot(q.x - p.x, q.y - p.y) <= JOINT_TOLERANCE * scale
            assert abs(math.remainder(q.heading - p.heading, math.tau)) <= JOINT_TOLERANCE
        assert leg.max_curvature <= uav.kappa_max * (1.0 + 1e-9)
    added = {w.index for w in got.added}
    for w in got.added:
        assert got.poses[w.index] == w.pose
    # The given poses are kept, in order, and are neither added waypoints nor joints.
    it = iter(range(len(got.poses)))
    found = [next(i for i in it if got.poses[i] == p) for p in given]
    assert not added & set(found)
    centres, radii = wpm._inflated(sc.obstacles, uav.safety_radius)
    tol = wpm.CLEARANCE_TOLERANCE * np.maximum(1.0, radii)
    for i, p in enumerate(got.poses):
        if i in found:
            continue
        d = np.hypot(centres[:, 0] - p.x, centres[:, 1] - p.y)
        # Joints: outside strictly (as the cooperative loop judges a pose); added waypoints
        # lie on their inflated circle (to the clearance tolerance).
        assert np.all(d >= radii - (tol if i in added else 0.0))
    return found, added


def test_polygons_uav1_leg_follows_the_dubins_path_and_is_far_shorter(monkeypatch):
    # two_uav_polygons, UAV1: no single quintic into the chapter's waypoint flies but a long
    # one; the follower of the shortest Dubins path does (4 pieces).
    sc, uav, given, got = _repair("two_uav_polygons", "UAV1")
    assert got.cleared and got.flyable
    assert not obstacle_hits(got.path, sc.obstacles, uav.safety_radius)
    found, added = _check_consistent(sc, uav, given, got)
    joints = set(range(len(got.poses))) - set(found) - added
    assert len(added) == 1 and len(joints) >= 2
    # Independent reference: no flyable path is shorter than the Dubins legs at kappa_max
    # through the same poses, and the PH path is within 2% of them.
    bound = math.fsum(
        dubins.shortest(a, b, 1.0 / uav.kappa_max).length
        for a, b in zip(got.poses[:-1], got.poses[1:], strict=True)
    )
    assert bound <= got.path.length <= 1.02 * bound
    with monkeypatch.context() as m:
        _, _, _, old = _repair("two_uav_polygons", "UAV1", False, m)
    assert old.cleared and got.path.length < 0.9 * old.path.length


def test_the_lead_case_follower_flies_but_its_joints_enter_the_circle():
    # five_uav_ellipses UAV3, the leg into the other side's waypoint: the single quintic must
    # loop (~100), the follower of LSR (34.6) flies, is tangent-continuous and far shorter,
    # but two of its joints lie inside obstacle 0's inflated circle: not taken.
    sc = load_builtin("five_uav_ellipses")
    uav = sc.uav("UAV3")
    a = Pose(110.0, 70.0, 1.3962634015954636)
    w = Pose(87.7701355785935, 92.37540792553277, 1.85197660342679)
    k = uav.kappa_max
    follow = ph_following_dubins(a, w, k)
    single = ph.shortest_flyable(a, w, k)
    assert follow.flyable and all(p.max_curvature <= k for p in follow.paths)
    for p, q in zip(follow.paths[:-1], follow.paths[1:], strict=True):
        assert math.hypot(p.end.x - q.start.x, p.end.y - q.start.y) <= JOINT_TOLERANCE * 100
        assert abs(math.remainder(p.end.heading - q.start.heading, math.tau)) <= 1e-9
    assert follow.length < 0.4 * single.curve.length
    assert follow.length <= 1.02 * dubins.shortest(a, w, 1.0 / k).length
    centres, radii = wpm._inflated(sc.obstacles, uav.safety_radius)
    screen = wpm._Screen(centres, radii)
    inside = [not screen.outside_strictly(q) for q in follow.poses[1:-1]]
    assert any(inside)
    leg, joints = wpm._bounded_leg(LegBuilder("ph", k), a, w, k, screen)
    assert joints == () and leg.path.length == pytest.approx(single.curve.length, rel=1e-9)


@pytest.mark.parametrize(
    "name,uav_id",
    [("two_uav_polygons", "UAV1"), ("two_uav_polygons", "UAV2"), ("five_uav_ellipses", "UAV3")]
    + [("five_uav_ellipses", u) for u in ("UAV1", "UAV5")],
)
def test_repair_output_is_consistent(name, uav_id):
    sc, uav, given, got = _repair(name, uav_id)
    assert got.cleared
    _check_consistent(sc, uav, given, got)
    # Waypoint construction records align with the added waypoints.
    assert len(got.waypoints) == len(got.added)
    assert all(w.pose == a.pose for w, a in zip(got.waypoints, got.added, strict=True))


def test_bounded_leg_early_exit_matches_the_rule_without_it():
    # PH_WAYPOINT_FOLLOW_RULE applied literally (follower built for every pair) against
    # _bounded_leg, whose Dubins-bound exit skips the follower.
    rng = np.random.default_rng(3)
    kappa = 0.25
    screen = wpm._Screen(np.zeros((0, 2)), np.zeros(0))
    builder = LegBuilder("ph", kappa)
    taken = 0
    for _ in range(300):
        d = float(rng.uniform(0.5, 12.0))
        phi = float(rng.uniform(-math.pi, math.pi))
        a = Pose(0.0, 0.0, float(rng.uniform(-math.pi, math.pi)))
        b = Pose(d * math.cos(phi), d * math.sin(phi), float(rng.uniform(-math.pi, math.pi)))
        for k in (kappa, 0.75 * kappa):
            single = (builder if k == kappa else LegBuilder("ph", k)).build(a, b)
            fly = bool(single.path.max_curvature <= kappa)
            follow = ph_following_dubins(a, b, k)
            want = bool(
                len(follow.poses) > 2
                and follow.flyable
                and (
                    not fly
                    or follow.length < (1.0 - wpm.PH_WAYPOINT_FOLLOW_GAIN) * single.path.length
                )
            )
            leg, joints = wpm._bounded_leg(builder, a, b, k, screen)
            assert bool(joints) == want
            taken += want
    assert taken >= 5
