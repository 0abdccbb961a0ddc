"""LOOP_FREE_WAYPOINT_RULE: a waypoint whose shortest legs loop is slid along the inflated circle.

The repaired paths are checked independently of the repair (the verifier's exact clearance
and curvature), the slid waypoint against closed-form tangent poses of the circle and
Dubins paths built from scratch (turning = sum of arc sweeps of the built path).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import planner
from planner.curves import dubins
from planner.geometry import Circle, Pose
from planner.heuristics import waypoint
from planner.heuristics.conflicts import obstacle_hits
from planner.heuristics.legs import LegBuilder
from planner.safety import CLEARANCE_TOLERANCE, curvature_profile_max, min_clearance
from planner.scenario import load_builtin

#: Flyable Dubins paths have radii >= 1 / kappa_max exactly: the ratio is 1 to a few ulps.
CURVATURE_TOL = 1e-9
#: The brute-force reference samples the circle every tenth of a degree; the rule's grid is
#: 2.5 degrees, so its legs may be longer than the finest sample's by the length's change
#: over 1.25 degrees near its minimum (quadratic there: far below 0.5%).
GRID_SLACK = 5e-3
#: Turning of built paths against the closed-form turning the rule reads: rounding only.
TURN_TOL = 1e-9


def _turning(a: Pose, b: Pose, r: float) -> float:
    """Sum of the arc sweeps of the built shortest Dubins path (independent of the rule's
    closed-form turning)."""
    p = dubins.shortest(a, b, r)
    arcs = [length for length, radius in zip(p.lengths, _radii(p), strict=True) if radius]
    return sum(arcs) / r


def _radii(p) -> list[float]:
    # A CSC word's middle piece is straight (no radius); arcs have the path's radii.
    if p.word[1] == "S":
        return [p.radii[0], 0.0, p.radii[1]]
    return list(p.radii)


def _case1():
    sc = load_builtin("two_uav_ph")
    uav = sc.uavs[1]
    poses = [Pose(w.x, w.y, w.heading) for w in uav.waypoints]
    return sc, uav, poses


def test_two_uav_ph_dubins_waypoint_is_short_clear_and_flyable():
    sc, uav, poses = _case1()
    k = uav.kappa_max
    builder = LegBuilder("dubins", k)
    res = waypoint.repair_with_waypoints(uav.id, poses, builder, sc.obstacles, uav.safety_radius)
    assert res.cleared and res.flyable
    # Independent checks: exact clearance to every obstacle, curvature, the path's poses.
    for o in sc.obstacles:
        tol = CLEARANCE_TOLERANCE * max(1.0, o.safety_circle.radius + uav.safety_radius)
        assert min_clearance(res.path, o, uav.safety_radius).distance >= -tol
        assert obstacle_hits(res.path, [o], uav.safety_radius) == ()
    assert curvature_profile_max(res.path, k).ratio <= 1.0 + CURVATURE_TOL
    for got, want in ((res.path.start, poses[0]), (res.path.end, poses[-1])):
        assert (got.x, got.y) == pytest.approx((want.x, want.y), abs=1e-9)
    # The chapter's waypoint (heading parallel to X1X2) leaves only loops: its shortest legs
    # at kappa_max are > 90 long.  Brute force: the shortest Dubins legs through any pose
    # tangent to obstacle 1's inflated circle on the same side (right of X1 -> X2, the
    # centre on its left), every tenth of a degree.
    (added,) = res.waypoints
    c = np.array(sc.obstacles[1].safety_circle.center)
    rho = sc.obstacles[1].safety_circle.radius + uav.safety_radius
    r = 1.0 / k
    best = math.inf
    for phi in np.radians(np.arange(0.0, 360.0, 0.1)):
        p = c + rho * np.array([math.cos(phi), math.sin(phi)])
        w = Pose(float(p[0]), float(p[1]), float(phi + math.pi / 2))  # counterclockwise
        best = min(
            best, dubins.shortest(poses[0], w, r).length + dubins.shortest(w, poses[1], r).length
        )
    assert res.path.length <= best * (1.0 + GRID_SLACK)
    chapter = Pose(38.11957367879886, 25.133164540371983, 1.7731751052442404)
    looped = (
        dubins.shortest(poses[0], chapter, r).length + dubins.shortest(chapter, poses[1], r).length
    )
    assert looped > 2.5 * res.path.length
    # The waypoint is tangent to the inflated circle (or beyond it) and slid by a multiple of
    # the step from the chapter's place.
    d = math.hypot(added.pose.x - c[0], added.pose.y - c[1])
    assert d >= rho * (1.0 - 1e-12)
    radial = math.atan2(added.pose.y - c[1], added.pose.x - c[0])
    assert math.cos(added.pose.heading - radial) == pytest.approx(0.0, abs=1e-9)
    steps = (added.pose.heading - chapter.heading) / waypoint.WAYPOINT_SLIDE_STEP
    assert steps == pytest.approx(round(steps), abs=1e-9) and round(steps) != 0
    assert "slid" in added.note and "loop" in added.note


def test_two_uav_ph_dubins_plan_keeps_the_short_reference():
    # UAV1's safe path (38.10) is the reference; UAV2 is stretched to it, not both to a loop.
    sc, _, _ = _case1()
    p = planner.plan(sc, "dubins", "waypoint")
    assert p.report.feasible
    lengths = list(p.lengths.values())
    safe = p.history[[h.name for h in p.history].index("safe")].lengths
    assert max(lengths) == pytest.approx(max(safe.values()), rel=1e-9)


def _tangent(c: np.ndarray, rho: float, u0: float, sign_side: float, delta: float) -> Pose:
    """Closed form (one circle, no push): the waypoint for the chord turned by ``delta``."""
    h = u0 + delta
    p = c + rho * sign_side * np.array([-math.sin(h), math.cos(h)])
    return Pose(float(p[0]), float(p[1]), h)


def _random_case(rng: np.random.Generator):
    """A straight-ish Dubins leg cut by one circle, with end poses close enough that the
    chapter's waypoint heading often leaves only loops."""
    rho = rng.uniform(1.0, 6.0)
    k = 1.0 / rng.uniform(4.0, 15.0)
    a = Pose(0.0, 0.0, rng.uniform(-math.pi, math.pi))
    b = Pose(rng.uniform(-5.0, 30.0), rng.uniform(5.0, 35.0), rng.uniform(-math.pi, math.pi))
    path = dubins.shortest(a, b, 1.0 / k)
    s = rng.uniform(0.3, 0.7) * path.length
    q = path.poses(np.array([s]))[0]
    off = rng.uniform(-0.8, 0.8) * rho
    centre = (q[0] - off * math.sin(q[2]), q[1] + off * math.cos(q[2]))
    return a, b, k, rho, path, Circle(centre, rho - 0.5)


@pytest.mark.parametrize("seed", range(4))
def test_slide_is_the_rules_nearest_loop_free_local_minimum(seed):
    rng = np.random.default_rng(seed)
    checked = slid_seen = 0
    for _ in range(150):
        a, b, k, rho, path, obstacle = _random_case(rng)
        hits = obstacle_hits(path, [obstacle], 0.5)
        if not hits:
            continue
        hit = hits[0]
        builder = LegBuilder("dubins", k)
        centres, radii = waypoint._inflated([obstacle], 0.5)
        screen = waypoint._Screen(centres, radii)
        try:
            wp = waypoint._construct(hit, centres, radii, "cluster", "auto", screen.labels)
        except ValueError:
            continue
        r = 1.0 / k
        base = _turning(a, b, r)
        c = np.array(obstacle.center)
        u0 = wp.pose.heading
        sign_side = 1.0 if wp.side == "left" else -1.0

        def tangent(delta, u0=u0, sign_side=sign_side, c=c, rho=rho):
            return _tangent(c, rho, u0, sign_side, delta)

        def loops(w, a=a, b=b, r=r, base=base):
            return _turning(a, w, r) + _turning(w, b, r) > base + waypoint.WAYPOINT_LOOP_EXCESS

        def length(w, a=a, b=b, r=r):
            return dubins.shortest(a, w, r).length + dubins.shortest(w, b, r).length

        got = waypoint._slid(builder, hit, wp, a, b, screen, "cluster")
        checked += 1
        if not loops(wp.pose):
            assert got is None
            continue
        step = waypoint.WAYPOINT_SLIDE_STEP
        n_max = round(waypoint.WAYPOINT_SLIDE_LIMIT / step)
        free = [
            (n, sg)
            for n in range(1, n_max + 1)
            for sg in (1, -1)
            if not loops(tangent(sg * n * step))
        ]
        if not free:
            assert got is None
            continue
        slid_seen += 1
        assert got is not None and got.side == wp.side
        delta = math.remainder(got.pose.heading - u0, 2 * math.pi)
        m = round(abs(delta) / step)
        assert abs(delta) == pytest.approx(m * step, abs=1e-9)
        sg = 1 if delta > 0 else -1
        want = tangent(sg * m * step)
        assert (got.pose.x, got.pose.y) == pytest.approx((want.x, want.y), abs=1e-9)
        assert not loops(got.pose)
        # The first loop-free step (either way) is where the rule starts ...
        first = min(n for n, _ in free)
        assert m >= first
        # ... and every step between it and the answer is loop-free and longer than the next.
        for n in range(first, m):
            assert not loops(tangent(sg * n * step))
            assert length(tangent(sg * (n + 1) * step)) < length(tangent(sg * n * step))
        # The answer is a local minimum that way (or the limit, or the next step loops).
        if m < n_max and not loops(tangent(sg * (m + 1) * step)):
            assert length(tangent(sg * (m + 1) * step)) >= length(got.pose) - 1e-12
    assert checked >= 50 and slid_seen >= 3
