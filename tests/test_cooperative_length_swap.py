"""LENGTH_SWAP_RULE: an obstacle waypoint replaced on the obstacle's other side so that a
path the stretch cannot lengthen reaches its target exactly."""

from __future__ import annotations

import math

import numpy as np

import planner
from planner.curves.path import Chain
from planner.geometry import Pose
from planner.heuristics import cooperative, waypoint
from planner.heuristics.conflicts import obstacle_hits
from planner.heuristics.legs import LegBuilder
from planner.scenario import load_builtin

#: Samples per unit of length for the independent clearance check.
SAMPLES_PER_UNIT = 50
#: Sampled positions may come this close (scenario units) inside a safety circle and still
#: count as clear: far below a sampling step's chord error, far above rounding.
SAMPLE_SLACK = 1e-9


def _clear_by_sampling(path, obstacles, r: float) -> bool:
    """Every sampled position at least ``r`` outside every obstacle's safety circle (which
    contains the obstacle: a sufficient test, independent of the conflicts module)."""
    s = np.linspace(0.0, float(path.length), int(SAMPLES_PER_UNIT * float(path.length)) + 2)
    xy = np.asarray(path.poses(s), dtype=float)[:, :2]
    for ob in obstacles:
        c = ob.safety_circle
        d = np.hypot(xy[:, 0] - c.center[0], xy[:, 1] - c.center[1])
        if np.any(d < c.radius + r - SAMPLE_SLACK):
            return False
    return True


def _config(scenario, family: str) -> cooperative._Config:
    uavs = tuple(scenario.uavs)
    sharp = {u.id: u.kappa_max**2 for u in uavs} if family == "clothoid" else {}
    return cooperative._Config(
        family=family,
        repair="waypoint",
        max_rounds=8,
        curvature_ratio=None,
        sharpness=sharp,
        obstacles=tuple(scenario.obstacles),
        builders={u.id: LegBuilder(family, u.kappa_max, sharp.get(u.id)) for u in uavs},
        kappa={u.id: float(u.kappa_max) for u in uavs},
        radius={u.id: float(u.safety_radius) for u in uavs},
        speed={u.id: float(u.speed) for u in uavs},
        equalise=True,
    )


def _one_obstacle(cfg: cooperative._Config, obstacle) -> cooperative._Config:
    """``cfg`` with only ``obstacle`` (fresh memos)."""
    names = (
        "family repair max_rounds curvature_ratio sharpness builders kappa radius speed equalise"
    ).split()
    return cooperative._Config(**{k: getattr(cfg, k) for k in names}, obstacles=(obstacle,))


def _obstacle_track(cfg, uav_id: str, a: Pose, b: Pose) -> cooperative._Track:
    """The track a -> the chapter's intermediate waypoint for the leg's first hit -> b."""
    builder = cfg.builders[uav_id]
    r = cfg.radius[uav_id]
    hit = obstacle_hits(builder.build(a, b).path, cfg.obstacles, r)[0]
    iw = waypoint.intermediate_waypoint(hit, cfg.obstacles, r)
    legs = (builder.build(a, iw.pose).path, builder.build(iw.pose, b).path)
    added = (cooperative._Added(iw.pose, "obstacle", 1, "test"),)
    return cooperative._Track((a, iw.pose, b), legs, Chain(list(legs)), added)


def _check_swap(cfg, uav_id: str, track, target: float) -> cooperative._Track:
    """The stretch and DETOUR_RULE fail, the swap is exact and clear (checked against legs
    rebuilt independently and dense sampling)."""
    st = cooperative._stretch(uav_id, track, target, cfg, 1)
    assert not st.exact
    assert cooperative._detour_to_length(uav_id, track, target, cfg, 1) is None
    got = cooperative._swap_to_length(uav_id, track, target, cfg, 1)
    assert got is not None
    new, note, failure = got
    assert failure == "" and "length swap" in note
    assert abs(float(new.path.length) - target) <= 1e-9 * target
    (w,) = [p for p in new.poses if p not in track.poses]
    builder = LegBuilder(cfg.family, cfg.kappa[uav_id], cfg.sharpness.get(uav_id))
    a, b = track.poses[0], track.poses[-1]
    rebuilt = float(builder.build(a, w).path.length) + float(builder.build(w, b).path.length)
    assert abs(rebuilt - target) <= 1e-9 * target
    assert _clear_by_sampling(new.path, cfg.obstacles, cfg.radius[uav_id])
    # The replaced waypoint is gone, the replacement recorded as a length waypoint that
    # says which obstacle waypoint it replaced.
    assert track.poses[1] not in new.poses
    (added,) = [x for x in new.added if x.pose == w]
    assert added.kind == "length" and "replaces the intermediate waypoint" in added.reason
    return new


def test_two_uav_polygons_clothoid_uav2_reaches_uav1_exactly() -> None:
    """The chapter scenario's UAV2 (clothoid) cannot be stretched from 30.06 to UAV1's
    41.38; the swap reaches it exactly, and the whole plan verifies feasible in one round
    at the common length instead of 77.22."""
    sc = load_builtin("two_uav_polygons")
    cfg = _config(sc, "clothoid")
    track = _obstacle_track(
        cfg, "UAV2", Pose(20.0, 3.0, math.pi / 2), Pose(15.0, 32.0, math.pi / 2)
    )
    plan = planner.plan(sc, "clothoid", "waypoint")
    assert plan.report.feasible and plan.rounds == 1
    target = max(plan.lengths.values())
    # UAV1's own safe length is the target: no UAV was stretched past its safe path.
    _check_swap(cfg, "UAV2", track, target)
    lengths = list(plan.lengths.values())
    assert abs(lengths[0] - lengths[1]) <= 1e-9 * target
    assert target < 0.6 * 77.22  # the old plan's common length
    assert float(track.path.length) < 0.75 * target
    assert "length_swap_rule" in plan.options
    kinds = {(w.uav, w.kind) for w in plan.added_waypoints}
    assert ("UAV2", "length") in kinds and ("UAV2", "obstacle") not in kinds


def test_synthetic_single_obstacle_short_leg() -> None:
    """One obstacle on the chord of a short clothoid leg: the path past it on one side can
    be stretched by well under 5%, and no detour reaches a target 8% longer; a waypoint on
    the obstacle's other side with a turned heading does, exactly and clear."""
    sc = load_builtin("two_uav_polygons")
    cfg = _one_obstacle(_config(sc, "clothoid"), sc.obstacles[1])
    track = _obstacle_track(
        cfg, "UAV2", Pose(20.0, 3.0, math.pi / 2), Pose(15.0, 32.0, math.pi / 2)
    )
    target = 1.08 * float(track.path.length)
    _check_swap(cfg, "UAV2", track, target)


def test_dubins_other_side_swap() -> None:
    """The swap itself with Dubins legs (the grid's closed-form lengths): exact and clear
    (the Dubins stretch may reach this target too; the rule runs only where it does not)."""
    sc = load_builtin("two_uav_polygons")
    cfg = _one_obstacle(_config(sc, "dubins"), sc.obstacles[1])
    track = _obstacle_track(
        cfg, "UAV2", Pose(20.0, 3.0, math.pi / 2), Pose(15.0, 32.0, math.pi / 2)
    )
    target = 1.5 * float(track.path.length)
    got = cooperative._swap_to_length("UAV2", track, target, cfg, 1)
    assert got is not None
    assert abs(float(got[0].path.length) - target) <= 1e-9 * target
    assert _clear_by_sampling(got[0].path, cfg.obstacles, cfg.radius["UAV2"])
