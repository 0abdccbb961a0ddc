"""FALLBACK_DETOUR_RULE: the safety-circle method keeps the shorter of its fallback's repairs.

The reference for each UAV is computed here from the public repairs alone: the safety-circle
algorithm on the UAV's own poses, and where it fails, the intermediate-waypoint algorithm
(the fallback) and the safety-circle algorithm again through the fallback's poses.  The
plan's safe path of that UAV must be the shorter of the last two (the chapter's rule before
this one kept the second whatever its length: two_uav_polygons clothoid UAV1 78.02 against
41.38, a plan of 190.55).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import planner
from planner.curves import dubins
from planner.curves.path import Chain
from planner.geometry import Circle, Pose
from planner.heuristics import curvature, waypoint
from planner.heuristics.cooperative import (
    FALLBACK_DETOUR_RULE,
    FALLBACK_SHORTER_RTOL,
    _shortest_dubins_legs,
    _Track,
    cooperative_plan,
)
from planner.heuristics.legs import LegBuilder, default_sharpness_max, waypoint_poses
from planner.scenario import load_builtin

#: Lengths of the same path computed twice agree to rounding of a chain's arc-length sum.
LENGTH_RTOL = 1e-12

#: Built-in cases whose curvature repair falls back to intermediate waypoints for some UAV.
CASES = [
    ("two_uav_polygons", "dubins"),
    ("two_uav_polygons", "clothoid"),
    ("five_uav_ellipses", "dubins"),
]


def _reference_safe_lengths(scenario, family: str) -> dict[str, tuple[float, float]]:
    """Per UAV whose curvature repair fails and whose fallback clears: (length of the
    curvature repair through the fallback's poses, or inf when it fails; length of the
    fallback's waypoint legs)."""
    out = {}
    for uav in scenario.uavs:
        poses, _ = waypoint_poses(uav)
        kappa, r = float(uav.kappa_max), float(uav.safety_radius)
        sharp = default_sharpness_max(kappa) if family == "clothoid" else None
        first = curvature.repair_with_curvature(
            uav.id, poses, family, kappa, r, tuple(scenario.obstacles), sharpness_max=sharp
        )
        if first.cleared:
            continue
        builder = LegBuilder(family, kappa, sharp)
        wr = waypoint.repair_with_waypoints(uav.id, poses, builder, tuple(scenario.obstacles), r)
        if not wr.cleared:
            continue
        again = curvature.repair_with_curvature(
            uav.id,
            tuple(wr.poses),
            family,
            kappa,
            r,
            tuple(scenario.obstacles),
            sharpness_max=sharp,
        )
        through = float(again.path.length) if again.cleared else float("inf")
        out[uav.id] = (through, float(wr.path.length))
    return out


@pytest.mark.parametrize(("name", "family"), CASES)
def test_fallback_keeps_the_shorter_repair(name: str, family: str) -> None:
    scenario = load_builtin(name)
    reference = _reference_safe_lengths(scenario, family)
    assert reference, "the case is meant to exercise the fallback"
    plan = cooperative_plan(scenario, family, repair="curvature")
    assert plan.options["fallback_detour_rule"] == FALLBACK_DETOUR_RULE
    safe = next(s for s in plan.history if s.name == "safe")
    # Only UAVs that the loop never adjusted keep their step-(ii) safe path to the end.
    adjusted = {w.uav for w in plan.added_waypoints if w.round > 1}
    checked = 0
    for uav_id, (through, legs) in reference.items():
        if uav_id in adjusted:
            continue
        want = through if through < legs * (1.0 - FALLBACK_SHORTER_RTOL) else legs
        assert safe.lengths[uav_id] == pytest.approx(want, rel=LENGTH_RTOL), uav_id
        assert safe.lengths[uav_id] <= legs * (1.0 + LENGTH_RTOL)
        checked += 1
    assert checked


def test_two_uav_polygons_clothoid_curvature_no_longer_than_its_waypoint_route() -> None:
    """With the fallback's shorter repair the curvature method flies UAV1 along the waypoint
    route (41.38 instead of a loop of 78.02): its common length is no longer than the
    waypoint method's, and the plan verifies."""
    scenario = load_builtin("two_uav_polygons")
    by_curvature = planner.plan(scenario, "clothoid", "curvature")
    by_waypoint = planner.plan(scenario, "clothoid", "waypoint")
    assert by_curvature.report.feasible
    common = max(by_curvature.lengths.values())
    assert common <= max(by_waypoint.lengths.values()) * (1.0 + LENGTH_RTOL)
    reference = _reference_safe_lengths(scenario, "clothoid")
    through, legs = reference["UAV1"]
    # The case the rule is for: the repair through the waypoints takes another route.
    assert through > 1.5 * legs


def _random_poses(rng: np.random.Generator, n: int) -> tuple[Pose, ...]:
    points = np.cumsum(rng.uniform(-40.0, 40.0, size=(n, 2)), axis=0)
    return tuple(Pose(float(x), float(y), float(rng.uniform(-math.pi, math.pi))) for x, y in points)


def _dubins_track(poses: tuple[Pose, ...], legs: tuple) -> _Track:
    return _Track(poses, legs, Chain(list(legs)))


def test_the_dubins_shortcut_holds_only_for_shortest_legs_and_no_repair_beats_them() -> None:
    """FALLBACK_DETOUR_RULE's Dubins shortcut: legs that are each the shortest Dubins path
    at kappa_max are recognised (and a leg with a wider arc is not), and the safety-circle
    algorithm through the same poses, among random circles, is never shorter than them
    (Dubins' theorem, which the shortcut relies on instead of running it)."""
    rng = np.random.default_rng(20261213)
    kappa = 0.1
    recognised = 0
    for _ in range(40):
        poses = _random_poses(rng, int(rng.integers(2, 5)))
        legs = tuple(
            dubins.shortest(a, b, 1.0 / kappa) for a, b in zip(poses[:-1], poses[1:], strict=True)
        )
        assert _shortest_dubins_legs(_dubins_track(poses, legs), kappa)
        recognised += 1
        wide = dubins.shortest(poses[0], poses[1], 1.3 / kappa)
        if wide.length > legs[0].length * (1.0 + 1e-9):
            assert not _shortest_dubins_legs(_dubins_track(poses, (wide, *legs[1:])), kappa)
        centre = rng.uniform(-60.0, 60.0, size=2) + np.array([poses[0].x, poses[0].y])
        circles = (Circle(tuple(centre), float(rng.uniform(2.0, 15.0))),)
        repair = curvature.repair_with_curvature("U", poses, "dubins", kappa, 1.0, circles)
        bound = sum(float(leg.length) for leg in legs)
        assert float(repair.path.length) >= bound * (1.0 - FALLBACK_SHORTER_RTOL)
    assert recognised == 40
