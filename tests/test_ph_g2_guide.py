"""PH paths re-made as G2 followers of CC guides where no curvature-continuous chain exists
(cooperative.PH_G2_GUIDE_RULE), and the follower's handling of tiny guide primitives.

Every property is measured independently of the code under test: curvature from the
hodograph ``r' = w**2``, ``r'' = 2 w w'`` of the preimage's Bernstein form written out here
(dense samples), positions by Gauss-Legendre integration of the hodograph, joints from
those, clearance by dense sampling of positions.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from one_uav_config import one_ph_uav_config
from ph_reference import assert_g2_chain
from ph_reference import curvature as _kappa
from ph_reference import heading as _heading
from ph_reference import points as _point

from planner.curves import ph
from planner.curves.path import Arc, Chain, Line
from planner.geometry import Circle, Pose
from planner.heuristics import cooperative as co
from planner.heuristics import ph_chain, stretch

KAPPA = 0.5
#: Joints must match to this share of kappa_max (the loop's PH_JOINT_RTOL).
JOINT_RTOL = 1e-9
#: The verifier's curvature allowance.
FLY_RTOL = 1e-9
#: Dense samples per quintic for the curvature bound and the clearance.
SAMPLES = 2001
#: A waypoint whose heading (a quarter turn off its chords) no PH chain through these poses
#: bends to curvature-continuously within KAPPA (checked in the test itself).
POSES = (Pose(0.0, 0.0, 0.0), Pose(12.0, 0.0, 0.5 * math.pi), Pose(24.0, 0.0, 0.0))


def _check_g2(curves: list[ph.PHQuintic], start: Pose, end: Pose, kappa: float) -> None:
    """Flyable (dense hodograph samples), G1 and G2 at every joint, from start to end."""
    assert all(isinstance(c, ph.PHQuintic) for c in curves)
    assert_g2_chain(
        curves, start, end, kappa, joint_rtol=JOINT_RTOL, fly_rtol=FLY_RTOL, samples=SAMPLES
    )


def _config(obstacles: tuple[Circle, ...] = (), radius: float = 0.5) -> co._Config:
    return one_ph_uav_config(KAPPA, obstacles, radius, (POSES[0], POSES[-1]))


def _track(cfg: co._Config) -> co._Track:
    """A tangent-continuous PH track through POSES, the middle pose an added waypoint."""
    legs = tuple(
        p for a, b in zip(POSES[:-1], POSES[1:], strict=True) for p in [ph.quintic_hermite(a, b)]
    )
    added = (co._Added(POSES[1], "obstacle", 1, "by construction"),)
    return co._Track(POSES, legs, Chain(list(legs)), added)


def test_no_continuous_chain_through_the_poses() -> None:
    """The premise of the construction, checked: no G2 chain within KAPPA."""
    fly = ph_chain.continuous_chain(POSES, KAPPA)
    assert not (fly.max_curvature_ratio <= 1.0 + FLY_RTOL and fly.continuous(KAPPA))


def test_follower_of_cc_guides_is_g2_flyable_and_through_the_waypoint() -> None:
    cfg = _config()
    out, how = co._ph_g2_guide("U", _track(cfg), cfg, 1)
    assert out is not None, how
    # Nothing in the way: the shortest guides' follower, no repair.
    assert how == "as the G2 follower of its shortest CC guides"
    assert out.added == _track(cfg).added
    curves = list(out.legs)
    _check_g2(curves, POSES[0], POSES[-1], KAPPA)
    # The waypoint is a joint of the follower, passed with its heading as placed.
    assert POSES[1] in out.poses
    assert out.g2_waypoints == POSES
    assert len(out.poses) == len(curves) + 1
    # The chain the stretch works on is the same path.
    assert out.chain.path is out.path and out.chain.continuous(KAPPA)
    assert co._ph_continuous(out, KAPPA)


def test_guide_repaired_where_its_follower_meets_an_obstacle() -> None:
    """A circle on the shortest guides' follower: the guide is repaired by the clothoid
    waypoint repair, and the follower of the repaired guide is clear (dense samples at
    least the inflated radius away), G2 and flyable."""
    free_cfg = _config()
    free, _ = co._ph_g2_guide("U", _track(free_cfg), free_cfg, 1)
    assert free is not None
    # On the follower's first leg, a quarter of the way along.
    c = free.legs[len(free.legs) // 4]
    p = _point(c, np.array([0.5]))[0]
    rho, r = 1.0, 0.5
    obstacle = Circle((float(p.real), float(p.imag)), rho)
    cfg = _config((obstacle,), r)
    out, how = co._ph_g2_guide("U", _track(cfg), cfg, 1)
    assert out is not None, how
    assert "waypoint repair" in how
    curves = list(out.legs)
    _check_g2(curves, POSES[0], POSES[-1], KAPPA)
    t = np.linspace(0.0, 1.0, SAMPLES)
    for q in curves:
        assert np.min(np.abs(_point(q, t) - p)) >= rho + r - 1e-9
    # The guide's added waypoint(s) are poses of the track, recorded as added.
    assert len(out.added) > 1
    assert all(w.pose in out.poses for w in out.added)


def test_follower_spans_a_tiny_arc_with_its_turning() -> None:
    """A guide with a sliver of arc (shorter than G2_TINY_PIECE / kappa_max) between two
    clothoid-free pieces: the follower still ends on the guide's end heading (the sliver's
    turning is carried into the part that spans it) and stays G2."""
    kappa = KAPPA
    a = Pose(0.0, 0.0, 0.0)
    k = 0.9 * kappa
    start = Line(a, 2.0)
    arcs = [Arc(start.end, k, 2.0)]
    arcs.append(Arc(arcs[-1].end, k, 0.5 * stretch.G2_TINY_PIECE / kappa))
    arcs.append(Arc(arcs[-1].end, k, 1.0))
    guide = Chain([start, *arcs])
    end = guide.end
    curves, poses = stretch.ph_g2_follower(guide, kappa, (a, end))
    assert poses[0] == a and poses[-1] == end
    # The last quintic ends on the guide's own end heading, to rounding.
    assert abs(math.remainder(_heading(curves[-1], 1.0) - end.heading, 2 * math.pi)) <= 1e-9
    for x, y in zip(curves[:-1], curves[1:], strict=True):
        assert abs(_kappa(x, np.array([1.0]))[0] - _kappa(y, np.array([0.0]))[0]) <= (
            JOINT_RTOL * kappa
        )


@pytest.mark.parametrize("method", ["waypoint"])
def test_two_uav_polygons_ph_waypoint_is_feasible_and_continuous(method: str) -> None:
    """The chapter's failing case: UAV1's waypoint repair leaves no G2 chain; its follower
    of CC guides is flyable, curvature-continuous and clear, and verify agrees."""
    import planner
    from planner.curves.path import flatten
    from planner.scenario import load_builtin

    sc = load_builtin("two_uav_polygons")
    plan = planner.plan(sc, "ph", method)
    assert plan.report.feasible
    assert plan.options["ph_g2_guide_rule"] == co.PH_G2_GUIDE_RULE
    safe = next(s for s in plan.history if s.name == "safe")
    assert "UAV1: re-made curvature-continuous" in safe.note
    uav = next(u for u in sc.uavs if u.id == "UAV1")
    pieces = [p for p in flatten(plan.paths["UAV1"])]
    assert all(isinstance(p, ph.PHQuintic) for p in pieces)
    first, last = uav.waypoints[0], uav.waypoints[-1]
    _check_g2(
        pieces,
        Pose(first.x, first.y, pieces[0].start.heading),
        Pose(last.x, last.y, pieces[-1].end.heading),
        float(uav.kappa_max),
    )


def _three_poses_with_circle(on_leg: list[int]) -> tuple[tuple[Pose, ...], tuple[Any, ...], list]:
    """Three poses, tangent-continuous legs, and a circle on the base follower of each leg
    in ``on_leg`` (at its middle)."""
    poses = (Pose(0.0, 0.0, 0.0), Pose(30.0, 4.0, 0.2), Pose(60.0, 0.0, -0.1))
    legs = tuple(ph.quintic_hermite(a, b) for a, b in zip(poses[:-1], poses[1:], strict=True))
    fam = stretch._G2Detour(poses, legs, KAPPA, (), 0.0)
    circles = []
    for j in on_leg:
        base = fam.base(j)
        c = base.curves[len(base.curves) // 2]
        p = _point(c, np.array([0.5]))[0]
        circles.append(Circle((float(p.real), float(p.imag)), 0.5))
    return poses, legs, circles


@pytest.mark.parametrize("on_leg", [[], [0], [1], [0, 1]])
def test_g2_detour_pruning_of_bad_base_legs_changes_nothing(on_leg, monkeypatch) -> None:
    """A detour changes one leg: with another leg's base follower in an obstacle no detour
    is accepted, so skipping those legs (G2 detour's pruning) gives the same result as the
    unpruned search: the same exactness, poses and length."""
    poses, legs, circles = _three_poses_with_circle(on_leg)
    target = 1.2 * math.fsum(float(c.length) for c in legs)
    args = ("U", poses, legs, target, KAPPA)
    kw = {"obstacles": circles, "safety_radius": 0.5}
    pruned = stretch.ph_g2_detour(*args, **kw)
    monkeypatch.setattr(stretch._G2Detour, "bad_base", lambda self, j: False)
    plain = stretch.ph_g2_detour(*args, **kw)
    assert pruned.exact == plain.exact
    assert pruned.poses == plain.poses
    assert float(pruned.path.length) == float(plain.path.length)
    if len(on_leg) > 1:
        assert not pruned.exact and "one detour changes one leg" in pruned.reason
    if pruned.exact:
        t = np.linspace(0.0, 1.0, SAMPLES)
        for q in pruned.legs:
            for c in circles:
                centre = complex(*c.center)
                assert np.min(np.abs(_point(q, t) - centre)) >= c.radius + 0.5 - 1e-9


@pytest.mark.parametrize(("where", "rho"), [(4, 0.5), (4, 2.0)])
def test_curvature_method_keeps_the_shorter_of_both_repairs(where: int, rho: float) -> None:
    """PH_G2_GUIDE_RULE for the curvature method tries its own repair and the waypoint one
    and keeps the shorter follower: never longer than the waypoint method's own (the same
    waypoint repair), and clear (dense samples)."""
    free_cfg = _config()
    free, _ = co._ph_g2_guide("U", _track(free_cfg), free_cfg, 1)
    assert free is not None
    p = _point(free.legs[len(free.legs) // where], np.array([0.5]))[0]
    r = 0.5
    obstacle = Circle((float(p.real), float(p.imag)), rho)
    got = {}
    for method, ratio in (("waypoint", None), ("curvature", 0.5)):
        cfg = replace(_config((obstacle,), r), repair=method, curvature_ratio=ratio)
        out, how = co._ph_g2_guide("U", _track(cfg), cfg, 1)
        assert out is not None, how
        _check_g2(list(out.legs), POSES[0], POSES[-1], KAPPA)
        t = np.linspace(0.0, 1.0, SAMPLES)
        for q in out.legs:
            assert np.min(np.abs(_point(q, t) - p)) >= rho + r - 1e-9
        got[method] = float(out.path.length)
    assert got["curvature"] <= got["waypoint"]
