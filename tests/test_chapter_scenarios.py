"""The chapter's scenarios reproduced by the cooperative heuristics, in every family.

Each plan is made once per module (the ``plans`` fixture) and judged by
:func:`planner.verify`, never by the method itself.  ``pytest -s`` prints the stage lengths.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

import planner
from planner.families import FAMILIES
from planner.heuristics.cooperative import LENGTH_TOLERANCE
from planner.plan import Status
from planner.safety import verify
from planner.scenario import builtin_scenario_names, load_builtin

METHODS = ("curvature", "waypoint")

#: The order of the chapter's stages in every history.
STAGES = ("initial", "flyable", "safe", "equal length")

#: Stage lengths may only grow from stage to stage of the PH case, up to rounding of the
#: closed-form lengths (each ~1e-15 relative); 1e-12 leaves room for the stretch
#: root-finder's own 1e-9-relative target without admitting a real decrease.
MONOTONE_TOLERANCE = 1e-12


def planar_builtins() -> list[str]:
    """Built-in scenarios without altitudes (the 3D city is planned by the urban method)."""
    out = []
    for name in builtin_scenario_names():
        sc = load_builtin(name)
        if not any(w.z is not None for u in sc.uavs for w in u.waypoints):
            out.append(name)
    return out


@pytest.fixture(scope="module")
def plans() -> Callable[[str, str, str], Any]:
    """``get(scenario, family, method)``: the workbench's plan, made once per module."""
    made: dict[tuple[str, str, str], Any] = {}

    def get(name: str, family: str, method: str) -> Any:
        key = (name, family, method)
        if key not in made:
            made[key] = planner.plan(load_builtin(name), family, method)
        return made[key]

    return get


def stage_table(plan: Any) -> str:
    """One line per UAV: its length at each stage of the history, and the status."""
    head = f"{plan.scenario} / {plan.family} / {plan.method}: {plan.status}"
    lines = [f"{head} ({plan.rounds} round(s), {1e3 * plan.wall_time_s:.1f} ms)"]
    for u in plan.uav_ids:
        steps = " -> ".join(f"{st.lengths[u]:.2f}" for st in plan.history if u in st.lengths)
        lines.append(f"  {u}: {steps}")
    lines.append("  stages: " + ", ".join(st.name for st in plan.history))
    if plan.reason:
        lines.append(f"  reason: {plan.reason}")
    return "\n".join(lines)


def stage(plan: Any, name: str) -> Any:
    return next(st for st in plan.history if st.name == name)


def assert_equal_lengths(plan: Any) -> None:
    lengths = list(plan.lengths.values())
    assert max(lengths) - min(lengths) <= LENGTH_TOLERANCE * max(lengths), stage_table(plan)


# ------------------------------------------------------------------ the Dubins case


@pytest.mark.parametrize("method", METHODS)
def test_two_uav_polygons_dubins_is_repaired_both_ways(plans, method):
    plan = plans("two_uav_polygons", "dubins", method)
    print("\n" + stage_table(plan))
    assert plan.status is Status.FEASIBLE, stage_table(plan) + f"\n{plan.report.violations}"
    assert_equal_lengths(plan)
    names = [st.name for st in plan.history]
    assert [n for n in names if n in STAGES] == list(STAGES), names
    # The premise of the scenario: UAV2's flyable path crosses P2 whatever the method; with
    # the curvature method's gentle initial turns UAV1's path cuts a polygon too.
    from planner.heuristics.conflicts import obstacle_hits

    sc = load_builtin("two_uav_polygons")
    hit = {
        u.id
        for u in sc.uavs
        if obstacle_hits(plan.initial_paths[u.id], sc.obstacles, u.safety_radius)
    }
    assert hit == ({"UAV2"} if method == "waypoint" else {"UAV1", "UAV2"}), hit
    obstacle_waypoints = {w.uav for w in plan.added_waypoints if w.kind == "obstacle"}
    if method == "waypoint":
        assert "UAV2" in obstacle_waypoints
    else:
        # The chapter's repair: UAV1 by raising the curvature of its turns (no waypoint,
        # and the tighter turns make its safe path shorter than the gentle flyable one);
        # UAV2's straight crosses P2 at every radius, so it gets an intermediate waypoint.
        assert "UAV1" not in obstacle_waypoints and "UAV2" in obstacle_waypoints
        assert stage(plan, "safe").lengths["UAV1"] < stage(plan, "flyable").lengths["UAV1"]


# ---------------------------------------------------------- the five-UAV ellipse field


#: The five-UAV field with clothoid paths is flown at this multiple of ``kappa_max**2`` (the
#: default sharpness): a transition to full curvature over half a minimum radius.  At the
#: default, UAV5's first waypoint (170, 70) heads away from obstacle 14, whose inflated
#: circle lies just behind it: every continuous-curvature path into that pose at sharpness
#: ``kappa_max**2`` passes through the circle (see the test below), so the field is not
#: flyable by any clothoid plan there.
FIVE_UAV_SHARPNESS_FACTOR = 2.0


@pytest.fixture(scope="module")
def five_uav_clothoid() -> Callable[[str], Any]:
    made: dict[str, Any] = {}

    def get(method: str) -> Any:
        if method not in made:
            sc = load_builtin("five_uav_ellipses")
            sigma = FIVE_UAV_SHARPNESS_FACTOR * sc.defaults.kappa_max**2
            made[method] = planner.plan(sc, "clothoid", method, sharpness_max=sigma)
        return made[method]

    return get


@pytest.mark.parametrize("method", METHODS)
def test_five_uav_ellipses_clothoid_clears_the_cluster(five_uav_clothoid, method):
    plan = five_uav_clothoid(method)
    print("\n" + stage_table(plan))
    assert plan.status is Status.FEASIBLE, stage_table(plan) + f"\n{plan.report.violations}"
    assert plan.report.feasible and not plan.report.violations
    assert_equal_lengths(plan)
    sc = load_builtin("five_uav_ellipses")
    # The cluster (obstacles 0-2, overlapping ellipses) lies across UAV3's middle leg: its
    # flyable path meets it, its final path clears it.
    from planner.heuristics.conflicts import obstacle_hits

    uav3 = sc.uav("UAV3")
    cluster = sc.obstacles[:3]
    assert obstacle_hits(plan.initial_paths["UAV3"], cluster, uav3.safety_radius)
    assert not obstacle_hits(plan.paths["UAV3"], cluster, uav3.safety_radius)


def test_five_uav_ellipses_at_the_default_sharpness_fails_honestly(plans):
    # Independently of the heuristics: the sharpest continuous-curvature turns into UAV5's
    # pose 1 at the default sharpness, flown backward from it, enter obstacle 14's circle.
    from planner.curves import clothoid
    from planner.geometry import Pose
    from planner.heuristics.legs import default_sharpness_max

    sc = load_builtin("five_uav_ellipses")
    uav5 = sc.uav("UAV5")
    pose = uav5.waypoints[1].pose
    circle = sc.obstacles[14].safety_circle
    rho = circle.radius + uav5.safety_radius
    sigma = default_sharpness_max(uav5.kappa_max)
    back = Pose(pose.x, pose.y, pose.heading + math.pi)
    for d in (1, -1):
        turn = clothoid.cc_turn(back, math.pi, d, uav5.kappa_max, sigma)
        s = np.linspace(0.0, turn.length, 4001)
        xy = turn.poses(s)[:, :2]
        assert np.min(np.hypot(*(xy - np.asarray(circle.center)).T)) < rho
    plan = plans("five_uav_ellipses", "clothoid", "waypoint")
    assert plan.status is not Status.FEASIBLE and not plan.report.feasible
    assert "UAV5" in plan.reason and "obstacle 14" in plan.reason


# ----------------------------------------------------------------------- the PH case


@pytest.mark.parametrize("method", METHODS)
def test_two_uav_ph_stage_lengths(plans, method):
    plan = plans("two_uav_ph", "ph", method)
    table = stage_table(plan)
    chapter_lengths = "35.96/35.92 -> 40.69/37.13 -> 42.57/41.12 -> 42.57/42.57"
    print(f"\n{table}\n  (the chapter: {chapter_lengths})")
    names = [st.name for st in plan.history]
    assert [n for n in names if n in STAGES] == list(STAGES), table
    chapter = [stage(plan, n) for n in STAGES]
    for u in plan.uav_ids:
        seq = [st.lengths[u] for st in chapter]
        for a, b in zip(seq[:-1], seq[1:], strict=True):
            assert b >= a * (1.0 - MONOTONE_TOLERANCE), f"{u}: {seq}\n{table}"
    # The initial stage is the default-speed PH quintics: their lengths are the chapter's.
    initial = stage(plan, "initial").lengths
    assert initial["UAV1"] == pytest.approx(35.96, abs=0.01), table
    assert initial["UAV2"] == pytest.approx(35.92, abs=0.01), table
    final = stage(plan, "equal length").lengths
    assert dict(final) == dict(plan.lengths), table
    assert_equal_lengths(plan)
    # The chapter's story: curvature-feasible costs length, each UAV's safety step too, and
    # the equal-length step stretches the shorter one (UAV2) to the reference.
    fly, safe = stage(plan, "flyable").lengths, stage(plan, "safe").lengths
    for u in plan.uav_ids:
        assert fly[u] > initial[u] and safe[u] > fly[u], table
    assert final["UAV2"] > safe["UAV2"], table
    # Feasible, and the verifier (not the method) says so.
    report = verify(load_builtin("two_uav_ph"), plan)
    assert plan.status is Status.FEASIBLE, table + f"\n{plan.reason}"
    assert report.feasible and not report.violations, table


# ----------------------------------------------- every method, family and scenario


def matrix() -> list[Any]:
    """(scenario, family, method) for every planar built-in (the PH team of five takes about
    a second per plan)."""
    return [
        pytest.param(name, family, method)
        for name in planar_builtins()
        for family in FAMILIES
        for method in METHODS
    ]


@pytest.mark.parametrize(("name", "family", "method"), matrix())
def test_status_matches_verify_and_failures_say_why(plans, name, family, method):
    plan = plans(name, family, method)
    print("\n" + stage_table(plan))
    sc = load_builtin(name)
    report = verify(sc, plan)
    assert report.to_dict() == plan.report.to_dict()
    if plan.status is Status.ROUND_LIMIT:
        assert plan.reason, stage_table(plan)
    else:
        assert plan.status is (Status.FEASIBLE if report.feasible else Status.INFEASIBLE)
    if plan.status is not Status.FEASIBLE:
        # Honest failure: a reason from the method, and a verdict that agrees with it
        # (the method never claims success the verifier rejects).
        assert plan.reason, stage_table(plan) + f"\n{report.violations}"
    elif sc.arrival != "free":
        assert_equal_lengths(plan)
    assert plan.rounds >= 1 and plan.history[0].name == "initial"
    assert set(plan.initial_paths) == set(sc.uav_ids)


#: The cases every release must keep feasible at default options (a floor that only
#: grows): each was feasible by verify when it was added here.  The PH cases of
#: two_uav_polygons and five_uav_ellipses were taken out when verify began to check that
#: PH and clothoid paths are curvature-continuous (DESIGN.md's "flyable"): their paths
#: jumped in curvature at joints, so they had never been flyable; they failed honestly
#: (infeasible, with the UAV and the reason) until PH_G2_DETOUR_RULE and PH_G2_GUIDE_RULE.
FEASIBLE_AT_DEFAULTS = (
    ("two_uav_polygons", "dubins", "curvature"),
    ("two_uav_polygons", "dubins", "waypoint"),
    ("two_uav_polygons", "clothoid", "curvature"),
    ("two_uav_ph", "dubins", "curvature"),
    ("two_uav_ph", "dubins", "waypoint"),
    ("two_uav_ph", "clothoid", "curvature"),
    ("two_uav_ph", "clothoid", "waypoint"),
    ("two_uav_ph", "ph", "curvature"),
    ("two_uav_ph", "ph", "waypoint"),
    ("two_uav_polygons", "clothoid", "waypoint"),
    ("five_uav_ellipses", "dubins", "curvature"),
    ("five_uav_ellipses", "dubins", "waypoint"),
    # Back since PH_G2_DETOUR_RULE: UAV2 reaches UAV1's 50.25 curvature-continuously.
    ("two_uav_polygons", "ph", "curvature"),
    # Back since PH_G2_GUIDE_RULE: the UAVs whose waypoint repair leaves no G2 chain fly
    # G2 followers of CC guides through their waypoints.
    ("two_uav_polygons", "ph", "waypoint"),
    ("five_uav_ellipses", "ph", "waypoint"),
    ("five_uav_ellipses", "ph", "curvature"),
)


@pytest.mark.parametrize(("name", "family", "method"), FEASIBLE_AT_DEFAULTS)
def test_cases_feasible_at_defaults_stay_feasible(plans, name, family, method):
    plan = plans(name, family, method)
    assert plan.status is Status.FEASIBLE, stage_table(plan) + f"\n{plan.reason}"
    assert verify(load_builtin(name), plan).feasible
