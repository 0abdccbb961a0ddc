"""PH_G2_GUIDE_RULE's guides from the Dubins repair's waypoints, its follower-first order
before PH_CONTINUITY_RULE's re-fits, and the follower's stretch by PH_G2_DETOUR_RULE first
(cooperative._ph_g2_guide, _make_safe, _stretch_g2_track).

Every property is measured independently of the code under test: curvature from the
hodograph ``r' = w**2``, ``r'' = 2 w w'`` of the preimage's Bernstein form written out here
(dense samples), positions and lengths by Gauss-Legendre integration of the hodograph,
clearance by dense sampling of positions.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from one_uav_config import one_ph_uav_config
from ph_reference import assert_g2_chain
from ph_reference import curvature as _kappa
from ph_reference import length as _length
from ph_reference import points as _points

from planner.curves import ph
from planner.curves.path import Chain
from planner.geometry import Circle, Pose
from planner.heuristics import cooperative as co
from planner.heuristics import ph_chain

KAPPA = 0.5
#: Joints must match to this share of kappa_max (the loop's PH_JOINT_RTOL).
JOINT_RTOL = 1e-9
#: The verifier's curvature allowance.
FLY_RTOL = 1e-9
#: Dense samples per quintic for the curvature bound and the clearance.
SAMPLES = 2001
#: Relative agreement of a length integrated here with the one the code reports.
LENGTH_RTOL = 1e-9
#: The UAV's own poses and the safety radius of the constructed cases.
A, B = Pose(0.0, 0.0, 0.0), Pose(40.0, 0.0, 0.0)
RADIUS = 0.5


def _check_g2_clear(curves, start: Pose, end: Pose, circles) -> float:
    """Flyable, G1 and G2 at every joint, from ``start`` to ``end``, clear of the inflated
    circles (dense samples); the length integrated here."""
    assert all(isinstance(c, ph.PHQuintic) for c in curves)
    t = np.linspace(0.0, 1.0, SAMPLES)
    for c in curves:
        assert np.max(np.abs(_kappa(c, t))) <= KAPPA * (1.0 + FLY_RTOL)
        p = _points(c, t)
        for circle in circles:
            centre = complex(*circle.center)
            assert np.min(np.abs(p - centre)) >= circle.radius + RADIUS - 1e-9
    assert_g2_chain(
        curves, start, end, KAPPA, joint_rtol=JOINT_RTOL, fly_rtol=FLY_RTOL, samples=SAMPLES
    )
    return math.fsum(_length(c) for c in curves)


def _config(circles) -> co._Config:
    return one_ph_uav_config(KAPPA, circles, RADIUS, (A, B))


def _track(poses, added=()) -> co._Track:
    legs = tuple(ph.quintic_hermite(a, b) for a, b in zip(poses[:-1], poses[1:], strict=True))
    marks = tuple(co._Added(p, "obstacle", 1, "by construction") for p in added)
    return co._Track(tuple(poses), legs, Chain(list(legs)), marks)


#: (the PH repair's added waypoint, the obstacle's centre and radius): the waypoint's
#: heading (2.5 rad, turned back) makes guides through it loop around the obstacle.
LOOPING = (Pose(20.0, 6.0, 2.5), (20.0, 0.0), 3.0)


def test_guides_from_the_dubins_repair_are_shorter_than_a_looping_waypoint() -> None:
    w, centre, rho = LOOPING
    circles = (Circle(centre, rho),)
    # The premise: the waypoint is outside the inflated circle and its heading turns back.
    assert math.hypot(w.x - centre[0], w.y - centre[1]) > rho + RADIUS
    assert math.cos(w.heading) < 0.0
    cfg = _config(circles)
    through_w, _ = co._ph_g2_guide("U", _track((A, w, B), (w,)), cfg, 1)
    assert through_w is not None
    cfg = _config(circles)
    out, how = co._ph_g2_guide("U", _track((A, w, B), (w,)), cfg, 1, _track((A, B)))
    assert out is not None, how
    assert "the Dubins repair's waypoints" in how
    length = _check_g2_clear(list(out.legs), A, B, circles)
    assert abs(length - float(out.path.length)) <= LENGTH_RTOL * length
    looped = _check_g2_clear(list(through_w.legs), A, B, circles)
    # The follower through the turned-back waypoint loops: a full turn of radius
    # 1 / kappa_max is 2 pi / KAPPA long, and the Dubins repair's guides need none.
    assert looped - length > 0.5 * 2.0 * math.pi / KAPPA
    # Its waypoints are those the Dubins repair placed: not the PH repair's, recorded.
    assert w not in out.poses and w not in out.g2_waypoints
    assert out.g2_waypoints[0] == A and out.g2_waypoints[-1] == B
    assert len(out.added) >= 1 and all(x.pose in out.poses for x in out.added)


@pytest.mark.parametrize("wy", [4.0, 6.0, 8.0])
@pytest.mark.parametrize("heading", [0.0, 0.5 * math.pi, -0.5 * math.pi, 2.5])
@pytest.mark.parametrize("circle", [((20.0, 0.0), 2.0), ((20.0, 0.0), 3.0), ((20.0, 2.0), 3.0)])
def test_the_shortest_follower_is_kept(wy, heading, circle) -> None:
    """More starts, the shortest follower kept: never longer than the follower without
    the Dubins start, and found wherever that one is; always G2, flyable and clear."""
    w = Pose(20.0, wy, heading)
    circles = (Circle(*circle),)
    without, _ = co._ph_g2_guide("U", _track((A, w, B), (w,)), _config(circles), 1)
    out, how = co._ph_g2_guide("U", _track((A, w, B), (w,)), _config(circles), 1, _track((A, B)))
    if without is not None:
        assert out is not None, how
        assert float(out.path.length) <= float(without.path.length)
    if out is not None:
        length = _check_g2_clear(list(out.legs), A, B, circles)
        assert abs(length - float(out.path.length)) <= LENGTH_RTOL * length


def test_follower_before_the_refits_where_the_default_fit_fails(monkeypatch) -> None:
    """A waypoint no G2 chain through the poses bends to (checked): the shortest guides'
    follower is kept without the re-fit from the legs (an NLP), and it is G2 and clear."""
    w = Pose(20.0, 0.0, 0.5 * math.pi)
    poses = (A, w, B)
    fly = ph_chain.continuous_chain(poses, KAPPA)
    assert not (fly.max_curvature_ratio <= 1.0 + FLY_RTOL and fly.continuous(KAPPA))
    calls: list[bool] = []
    real = ph_chain.continuous_chain

    def counted(*args, **kwargs):
        calls.append("start" in kwargs)
        return real(*args, **kwargs)

    monkeypatch.setattr(ph_chain, "continuous_chain", counted)
    cfg = _config(())
    res = co._make_safe("U", _track(poses, (w,)), cfg, 1)
    assert res.cleared, res.reason
    assert "shortest CC guides" in res.note
    assert not any(calls)  # no warm-started re-fit
    assert res.track.g2_waypoints == poses
    _check_g2_clear(list(res.track.legs), A, B, ())


def test_follower_stretch_takes_the_g2_detour_before_the_speeds(monkeypatch) -> None:
    """The follower's stretch: the closed-form G2 detour, exact to the target (length
    integrated here), G2 and clear; the speeds' NLP is not run where it succeeds, and is
    the fallback where it does not."""
    w = Pose(20.0, 0.0, 0.5 * math.pi)
    circles = (Circle((10.0, 8.0), 1.0),)
    cfg = _config(circles)
    out, how = co._ph_g2_guide("U", _track((A, w, B), (w,)), cfg, 1)
    assert out is not None, how
    target = 1.05 * float(out.path.length)

    def no_speeds(*args, **kwargs):
        raise AssertionError("the speeds were tried before the G2 detour")

    monkeypatch.setattr(ph_chain, "stretch_by_speeds", no_speeds)
    got = co._stretch_g2_track("U", out, target, cfg, 1)
    assert got is not None
    track, note, failure = got
    assert failure == "" and "G2 detour" in note
    length = _check_g2_clear(list(track.legs), A, B, circles)
    assert abs(length - target) <= 1e-6 * target
    # Without a G2 detour, the speeds are asked (and their result, if any, is exact).
    monkeypatch.undo()
    asked: list[float] = []
    real = ph_chain.stretch_by_speeds

    def counted(chain, goal, *args, **kwargs):
        asked.append(goal)
        return real(chain, goal, *args, **kwargs)

    monkeypatch.setattr(ph_chain, "stretch_by_speeds", counted)
    monkeypatch.setattr(co, "_stretch_g2_detour", lambda *a, **k: None)
    again = co._stretch_g2_track("U", out, target, _config(circles), 1)
    assert asked == [target]
    if again is not None:
        length = _check_g2_clear(list(again[0].legs), A, B, circles)
        assert abs(length - target) <= 1e-6 * target


@pytest.mark.parametrize("method", ["waypoint", "curvature"])
def test_five_uav_ph_common_length_within_the_dubins_plans(method: str) -> None:
    """The five-UAV PH plans: feasible (verify), and no UAV's guides loop any more: their
    common length is at most the Dubins plans' on the same scenario (an independent plan;
    the PH guides turn at 0.95 kappa_max with sharp clothoids, through the Dubins
    repair's waypoints where the PH repair's loop)."""
    import planner
    from planner.scenario import load_builtin

    sc = load_builtin("five_uav_ellipses")
    plan = planner.plan(sc, "ph", method)
    dubins = planner.plan(sc, "dubins", method)
    assert plan.report.feasible and dubins.report.feasible
    assert max(plan.lengths.values()) <= max(dubins.lengths.values())
