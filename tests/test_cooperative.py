"""The cooperative loop (methods "curvature" and "waypoint") on cases with known answers."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

import planner
from planner.families import FAMILIES, OptionError
from planner.heuristics.cooperative import LENGTH_TOLERANCE, cooperative_plan
from planner.plan import Status, load_plan
from planner.safety import verify
from planner.scenario import load_scenario
from planner.workbench.registry import DEFAULT_REGISTRY

REPAIRS = ("waypoint", "curvature")

#: A chain's end pose of leg ``i`` and the next leg's start agree to the chain's joint
#: tolerance (1e-9 times the scale), so an added waypoint is met to that.
POSE_TOLERANCE = 1e-9

#: Coordinates of the straight crossing case, chosen so that both UAVs reach the crossing
#: point (15, 15) together: each flies the diagonal of a 30 x 30 square.
SIDE = 30.0


def team(uavs: list[dict[str, Any]], obstacles=(), arrival="simultaneous", name="t") -> Any:
    return load_scenario(
        {
            "version": 1,
            "name": name,
            "defaults": {"speed": 1.0, "kappa_max": 0.25, "safety_radius": 1.0},
            "arrival": arrival,
            "uavs": uavs,
            "obstacles": list(obstacles),
        }
    )


def straight(uid: str, start: tuple[float, float], end: tuple[float, float]) -> dict[str, Any]:
    """A UAV whose two waypoints are aligned with the chord (its shortest path is the chord)."""
    heading = math.degrees(math.atan2(end[1] - start[1], end[0] - start[0]))
    return {
        "id": uid,
        "waypoints": [
            {"x": start[0], "y": start[1], "heading_deg": heading},
            {"x": end[0], "y": end[1], "heading_deg": heading},
        ],
    }


def crossing_together(**kw: Any) -> Any:
    """Two diagonals of a square: equal lengths, both at the centre at the same moment."""
    return team(
        [straight("UAV1", (0.0, 0.0), (SIDE, SIDE)), straight("UAV2", (SIDE, 0.0), (0.0, SIDE))],
        name="crossing_together",
        **kw,
    )


def crossing_apart() -> Any:
    """Equal straight lengths; UAV1 passes the crossing point at s = 10, UAV2 at s = 30."""
    length = SIDE * math.sqrt(2.0)
    p = np.array([10.0, 10.0]) / math.sqrt(2.0)  # UAV1 at s = 10 along the 45 degree line
    u2 = np.array([-1.0, 1.0]) / math.sqrt(2.0)  # UAV2 flies at 135 degrees
    a, b = p - 30.0 * u2, p + (length - 30.0) * u2
    return team(
        [straight("UAV1", (0.0, 0.0), (SIDE, SIDE)), straight("UAV2", tuple(a), tuple(b))],
        name="crossing_apart",
    )


@pytest.fixture(scope="module")
def plans() -> Callable[[str, str, str], Any]:
    """``get(case, family, method)``: ``planner.plan`` on a case of this module, made once."""
    made: dict[tuple[str, str, str], Any] = {}

    def get(case: str, family: str, method: str) -> Any:
        key = (case, family, method)
        if key not in made:
            made[key] = planner.plan(SCENARIOS[case](), family, method)
        return made[key]

    return get


def kinds(plan: Any) -> list[str]:
    return [w.kind for w in plan.added_waypoints]


def violations(report: Any, kind: str) -> list[Any]:
    return [v for v in report.violations if v.kind.value == kind]


# ------------------------------------------------------------------------- separation


@pytest.mark.parametrize("family", FAMILIES)
def test_paths_crossing_at_the_same_moment_are_separated(plans, family):
    # The premise: the straight paths do meet at the same moment.
    before = plans("crossing_together", family, "shortest")
    assert violations(before.report, "separation"), before.report.violations
    for repair in REPAIRS:
        result = plans("crossing_together", family, repair)
        assert not violations(result.report, "separation"), (repair, result.report.violations)
        assert result.status is Status.FEASIBLE, (repair, result.reason, result.report)
        assert "separation" in kinds(result), (repair, result.added_waypoints)
        assert result.report.min_separation >= 0.0


@pytest.mark.parametrize("family", FAMILIES)
def test_paths_crossing_at_different_moments_are_left_alone(plans, family):
    sc = crossing_apart()
    before = plans("crossing_apart", family, "shortest")
    assert before.report.feasible, before.report.violations  # no conflict to resolve
    for repair in REPAIRS:
        result = plans("crossing_apart", family, repair)
        assert result.status is Status.FEASIBLE, (repair, result.reason)
        assert result.added_waypoints == ()
        assert result.rounds == 1
        # Nothing to do: the paths are the straight chords.
        for u in sc.uavs:
            a, b = u.waypoints[0], u.waypoints[-1]
            chord = math.hypot(b.x - a.x, b.y - a.y)
            assert result.lengths[u.id] == pytest.approx(chord, rel=1e-12)


def test_round_limit_is_reported_with_a_reason():
    sc = crossing_together()
    # One round can only find the conflict; adjusting it needs a second.
    raw = cooperative_plan(sc, "dubins", max_rounds=1)
    assert raw.status is Status.ROUND_LIMIT and raw.rounds == 1
    assert "UAV1" in raw.reason and "UAV2" in raw.reason and "1 round" in raw.reason
    assert violations(verify(sc, raw), "separation")  # honest: the conflict is really there
    result = planner.plan(sc, "dubins", "waypoint", max_rounds=1)
    assert result.status is Status.ROUND_LIMIT and not result.report.feasible


# ---------------------------------------------------------------------- equal lengths


def obstacle_team() -> Any:
    """UAV1's straight path runs through a disc; UAV2 is clear and shorter: both repairs
    must detour UAV1, then stretch UAV2 to UAV1's length."""
    return team(
        [
            {
                "id": "UAV1",
                "waypoints": [
                    {"x": 0, "y": 0, "heading_deg": 0},
                    {"x": 40, "y": 2, "heading_deg": 0},
                ],
            },
            straight("UAV2", (0.0, 30.0), (30.0, 30.0)),
        ],
        obstacles=[{"type": "circle", "center": [20.0, 1.0], "radius": 3.0}],
        name="obstacle_team",
    )


@pytest.mark.parametrize("family", FAMILIES)
@pytest.mark.parametrize("repair", REPAIRS)
def test_lengths_are_equal_after_the_loop(plans, family, repair):
    result = plans("obstacle_team", family, repair)
    lengths = np.array(list(result.lengths.values()))
    spread = (lengths.max() - lengths.min()) / lengths.max()
    assert spread <= LENGTH_TOLERANCE, (result.lengths, result.reason)
    assert result.status is Status.FEASIBLE, (result.reason, result.report.violations)
    assert result.history[-1].name == "equal length"
    assert dict(result.history[-1].lengths) == pytest.approx(dict(result.lengths), rel=0, abs=0)


# ------------------------------------------------------------ the method vs the verifier


@pytest.mark.parametrize("family", FAMILIES)
@pytest.mark.parametrize("repair", REPAIRS)
@pytest.mark.parametrize("case", ["crossing_together", "crossing_apart", "obstacle_team"])
def test_verify_on_the_raw_plan_agrees_with_the_workbench_status(plans, family, repair, case):
    sc = SCENARIOS[case]()
    result = plans(case, family, repair)
    # The workbench only attaches a report and a status: the paths are the method's own.
    judged = verify(sc, result)
    assert result.report.to_dict() == judged.to_dict()
    if result.status is Status.ROUND_LIMIT:
        assert result.reason
    else:
        assert result.status is (Status.FEASIBLE if judged.feasible else Status.INFEASIBLE)
    # The loop's own checks are the verifier's arithmetic: a plan the method believed
    # successful (no reason given) is one the verifier accepts, and a failure says why.
    assert judged.feasible or result.reason, judged.violations


def test_the_method_itself_never_verifies():
    sc = obstacle_team()
    raw = cooperative_plan(sc, "dubins", repair="curvature")
    assert raw.report is None and raw.status is Status.UNVERIFIED and raw.reason == ""
    assert verify(sc, raw).feasible


#: The cases of this module by name (what the ``plans`` fixture makes).
SCENARIOS: dict[str, Callable[[], Any]] = {
    "crossing_together": crossing_together,
    "crossing_apart": crossing_apart,
    "obstacle_team": obstacle_team,
}


# ------------------------------------------------------------------- plan provenance


def test_history_stages_initial_paths_and_options():
    sc = obstacle_team()
    plan = cooperative_plan(sc, "dubins", repair="waypoint")
    names = [st.name for st in plan.history]
    assert names[:2] == ["initial", "flyable"] and names[-2:] == ["safe", "equal length"]
    assert set(plan.initial_paths) == {"UAV1", "UAV2"}
    assert dict(plan.history[0].lengths) == {u: p.length for u, p in plan.initial_paths.items()}
    # Dubins paths are flyable by construction: the initial paths are the flyable ones.
    assert dict(plan.history[1].lengths) == dict(plan.history[0].lengths)
    # UAV1 detoured round the disc, so its safe path is longer than its straight start.
    safe = plan.history[-2].lengths
    assert safe["UAV1"] > plan.history[1].lengths["UAV1"]
    assert plan.options["repair"] == "waypoint" and plan.options["max_rounds"] == 8
    assert plan.options["curvature_ratio"] is None
    assert "bisector" in plan.options["free_heading_rule"]
    assert "slack" in plan.options["separation_rule"]
    assert [w.kind for w in plan.added_waypoints if w.uav == "UAV1"][:1] == ["obstacle"]
    curv = cooperative_plan(sc, "clothoid", repair="curvature")
    assert curv.options["curvature_ratio"] == 0.5
    assert set(curv.options["sharpness_max"]) == {"UAV1", "UAV2"}
    assert curv.method == "curvature" and plan.method == "waypoint"


@pytest.mark.parametrize("family", FAMILIES)
def test_added_waypoints_lie_on_the_final_path_at_their_index(family):
    sc = crossing_together()
    plan = cooperative_plan(sc, family, repair="waypoint")
    assert "separation" in kinds(plan)
    for u in sc.uavs:
        path = plan.paths[u.id]
        mine = sorted((w for w in plan.added_waypoints if w.uav == u.id), key=lambda w: w.index)
        # A UAV's plan is a chain of legs, one per consecutive pose pair (scenario waypoints
        # and added ones), so leg ``index`` starts at the added waypoint.
        assert len(path.segments) == len(u.waypoints) + len(mine) - 1
        assert len({w.index for w in mine}) == len(mine)
        for w in mine:
            assert 0 < w.index < len(path.segments)
            start = path.segments[w.index].start
            assert math.hypot(start.x - w.pose.x, start.y - w.pose.y) <= POSE_TOLERANCE * max(
                1.0, math.hypot(w.pose.x, w.pose.y)
            )
            assert abs(math.remainder(start.heading - w.pose.heading, 2 * math.pi)) <= (
                POSE_TOLERANCE
            )
            assert w.round >= 2 and w.reason  # round 1 only finds the conflict
        # The scenario's waypoints are the other poses, in order.
        scenario_legs = [i for i in range(len(path.segments)) if i not in {w.index for w in mine}]
        for wp, i in zip(u.waypoints[:-1], scenario_legs, strict=True):
            start = path.segments[i].start
            assert math.hypot(start.x - wp.x, start.y - wp.y) <= POSE_TOLERANCE * max(
                1.0, math.hypot(wp.x, wp.y)
            )


def test_free_arrival_skips_equalisation_but_still_separates():
    sc = crossing_together(arrival="free")
    plan = cooperative_plan(sc, "dubins")
    names = [st.name for st in plan.history]
    assert "equal length" not in names and names[-1] == "safe"
    assert "no length equalisation" in plan.history[-1].note
    assert "separation" in kinds(plan)
    assert verify(sc, plan).feasible


def test_cooperative_plan_json_round_trip(plans):
    sc = crossing_together()
    plan = plans("crossing_together", "dubins", "waypoint")
    back = load_plan(json.loads(plan.to_json()))
    assert back.added_waypoints == plan.added_waypoints
    assert (back.rounds, back.reason, back.status) == (plan.rounds, plan.reason, plan.status)
    assert [st.name for st in back.history] == [st.name for st in plan.history]
    for u in sc.uav_ids:
        assert back.initial_paths[u].length == pytest.approx(plan.initial_paths[u].length)
        assert back.paths[u].length == pytest.approx(plan.paths[u].length, rel=1e-12)


# ----------------------------------------------------------------------------- options


def test_bad_options_are_option_errors():
    sc = crossing_apart()
    cases = [
        ({"max_rounds": 0}, "max_rounds"),
        ({"max_rounds": 2.5}, "max_rounds"),
        ({"max_rounds": True}, "max_rounds"),
        ({"repair": "magic"}, "repair"),
        ({"repair": "curvature", "curvature_ratio": 0.0}, "curvature_ratio"),
        ({"repair": "curvature", "curvature_ratio": 1.5}, "curvature_ratio"),
        ({"repair": "curvature", "curvature_ratio": math.nan}, "curvature_ratio"),
        ({"repair": "waypoint", "curvature_ratio": 0.5}, "curvature_ratio"),
        ({"sharpness_max": 0.1}, "sharpness_max"),  # Dubins has no sharpness
    ]
    for kw, option in cases:
        with pytest.raises(OptionError) as info:
            cooperative_plan(sc, "dubins", **kw)
        assert info.value.option == option, kw
    with pytest.raises(OptionError):
        planner.plan(sc, "dubins", "waypoint", curvature_ratio=0.5)  # not a waypoint option


def test_registry_serves_both_methods_in_every_family():
    for name in REPAIRS:
        info = DEFAULT_REGISTRY.get(name)
        assert info.families == FAMILIES
        assert {"max_rounds", "sharpness_max"} <= set(info.options)
    assert "curvature_ratio" in DEFAULT_REGISTRY.get("curvature").options
    assert "curvature_ratio" not in DEFAULT_REGISTRY.get("waypoint").options


def test_ph_plans_record_their_leg_and_stretch_rules():
    from planner.heuristics.legs import PH_FOLLOW_RULE
    from planner.heuristics.stretch import JUMP_RULE, PH_GUIDE_RULE
    from planner.heuristics.waypoint import OTHER_SIDE_RULE, PH_HUG_RULE

    plan = cooperative_plan(crossing_apart(), "ph", repair="waypoint")
    assert plan.options["ph_leg_rule"] == PH_FOLLOW_RULE
    assert plan.options["ph_stretch_rule"] == PH_GUIDE_RULE
    assert plan.options["ph_hug_rule"] == PH_HUG_RULE
    dubins_plan = cooperative_plan(crossing_apart(), "dubins", repair="waypoint")
    assert "ph_leg_rule" not in dubins_plan.options
    assert "ph_hug_rule" not in dubins_plan.options
    # Rules of every family: the stretch's root-finding and the other waypoint candidate.
    for p in (plan, dubins_plan):
        assert p.options["stretch_jump_rule"] == JUMP_RULE
        assert p.options["other_side_rule"] == OTHER_SIDE_RULE
    # The rules survive the plan's JSON form.
    assert load_plan(json.loads(plan.to_json())).options["ph_leg_rule"] == PH_FOLLOW_RULE


def test_a_ph_chain_with_a_curvature_jump_is_not_called_continuous() -> None:
    # Three poses for which no least-rotation PH chain within kappa_max = 0.3 is curvature
    # continuous (the best flyable one jumps by ~0.2 at the joint): the flyable stage says
    # its legs are only tangent-continuous instead of passing the jump off as continuity.
    from planner.heuristics import ph_chain
    from planner.heuristics.cooperative import waypoint_poses

    pts = [(0.0709, 5.4056, -1.4234), (12.6919, -2.2580, -0.3067), (21.9662, -1.0896, 0.1984)]
    uav = {
        "id": "UAV1",
        "kappa_max": 0.3,
        "waypoints": [{"x": x, "y": y, "heading_deg": math.degrees(h)} for x, y, h in pts],
    }
    sc = team([uav], arrival="free")
    poses, _ = waypoint_poses(sc.uavs[0])
    best = ph_chain.continuous_chain(tuple(poses), 0.3)
    assert best.max_curvature_ratio <= 1.0 and not best.continuous(0.3)
    plan = cooperative_plan(sc, "ph")
    flyable = next(st for st in plan.history if st.name == "flyable")
    assert "tangent-continuous" in flyable.note and "curvature jump" in flyable.note


def test_the_continuous_chain_is_fitted_once_per_poses_and_plans_are_as_without_memo(
    monkeypatch,
) -> None:
    """Step (i) and the safety-circle repair ask for the chain on the same poses (UAVs the
    repair starts from their flyable track): fitted once per plan, and the plan is the one
    fitting it every time gives."""
    from planner.heuristics import cooperative, ph_chain
    from planner.scenario import load_builtin

    scenario = load_builtin("five_uav_ellipses")
    fit = ph_chain.continuous_chain
    asked: list[tuple[Any, ...]] = []

    def counted(poses, kappa, *args, **kwargs):
        # PH_CONTINUITY_RULE's warm-started re-fits depend on their start: not memoised.
        if kwargs.get("start") is None:
            asked.append((tuple(poses), kappa))
        return fit(poses, kappa, *args, **kwargs)

    monkeypatch.setattr(ph_chain, "continuous_chain", counted)
    memo = cooperative_plan(scenario, "ph", repair="curvature")
    assert len(asked) == len(set(asked))
    monkeypatch.setattr(
        cooperative, "_continuous_chain", lambda poses, kappa, cfg: fit(poses, kappa)
    )
    fresh = cooperative_plan(scenario, "ph", repair="curvature")
    assert dict(memo.lengths) == dict(fresh.lengths)
    assert memo.status == fresh.status and memo.reason == fresh.reason


#: Lengths summed leg by leg and by the chain agree to rounding of a sum of a few terms.
SUM_ORDER_RTOL = 1e-12


@pytest.mark.parametrize("family", ["ph", "dubins"])
def test_the_ph_waypoint_repair_starts_from_the_flyable_track(monkeypatch, family) -> None:
    """PH_REPAIR_START_RULE: a PH path is repaired as the loop has it (its curvature-
    continuous chain), not re-built between its poses; other families as before."""
    from planner.heuristics import waypoint
    from planner.heuristics.cooperative import PH_REPAIR_START_RULE
    from planner.scenario import load_builtin

    repair = waypoint.repair_with_waypoints
    given: list[Any] = []

    def recorded(uav_id, poses, *args, **kwargs):
        given.append((tuple(poses), kwargs.get("initial_legs")))
        return repair(uav_id, poses, *args, **kwargs)

    monkeypatch.setattr(waypoint, "repair_with_waypoints", recorded)
    plan = cooperative_plan(load_builtin("two_uav_ph"), family, repair="waypoint")
    assert given
    flyable = plan.history[1]
    assert flyable.name == "flyable"
    for poses, legs in given:
        if family != "ph":
            assert legs is None
            continue
        assert legs is not None and len(legs) == len(poses) - 1
        assert all(leg.flyable for leg in legs)
    if family == "ph":
        assert plan.options["ph_repair_start_rule"] == PH_REPAIR_START_RULE
        # The first repair of each UAV starts from its flyable track, whose length the
        # history's flyable stage records.
        firsts = {}
        for poses, legs in given:
            firsts.setdefault(poses[0], sum(float(leg.path.length) for leg in legs))
        # Leg by leg against the chain's own total: the same lengths, summed apart.
        assert sorted(firsts.values()) == pytest.approx(
            sorted(flyable.lengths.values()), rel=SUM_ORDER_RTOL
        )


def test_certain_conflict_screen_is_sound_against_the_exact_check():
    # Whenever the separation screen calls two paths certainly in conflict, the exact
    # check (separation_hits) finds a conflict of the pair, deeper than zero; and the
    # screen does decide a good share of these crossing pairs.
    from types import SimpleNamespace

    from planner.curves import dubins
    from planner.geometry import Pose
    from planner.heuristics import conflicts, cooperative

    rng = np.random.default_rng(20240611)
    decided = 0
    for _ in range(300):
        poses = [Pose(*rng.uniform(0.0, 40.0, 2), rng.uniform(-math.pi, math.pi)) for _ in range(4)]
        paths = {
            "A": dubins.shortest(poses[0], poses[1], rng.uniform(1.0, 6.0)),
            "B": dubins.shortest(poses[2], poses[3], rng.uniform(1.0, 6.0)),
        }
        speed = {"A": rng.uniform(0.5, 2.0), "B": rng.uniform(0.5, 2.0)}
        radius = {"A": rng.uniform(0.5, 4.0), "B": rng.uniform(0.5, 4.0)}
        cfg = SimpleNamespace(speed=speed, radius=radius)
        if not cooperative._certainly_in_conflict(paths, ("A", "B"), cfg):
            continue
        decided += 1
        hits = conflicts.separation_hits(paths, speed, radius)
        assert hits and max(h.depth for h in hits) > 0.0
    assert decided >= 20


@pytest.mark.parametrize("both", [2e-5, 1e-3, 0.5, 3.0])
def test_certain_conflict_screen_respects_the_verifiers_tolerance(both):
    # Two UAVs flying side by side, ``gap`` apart all the time: the screen may call them in
    # conflict only where the exact check does, also for radii so small that the verifier's
    # absolute SEPARATION_TOLERANCE exceeds a share of them.
    from types import SimpleNamespace

    from planner.curves.path import Line
    from planner.geometry import Pose
    from planner.heuristics import conflicts, cooperative

    speed = {"A": 1.0, "B": 1.0}
    radius = {"A": 0.5 * both, "B": 0.5 * both}
    cfg = SimpleNamespace(speed=speed, radius=radius)
    fired = 0
    for under in (0.0, 2e-10, 5e-10, 2e-9, 1e-8, 1e-6, 3e-6, 1e-5, 1e-4, 0.3):
        gap = both - under * max(1.0, both)
        if gap <= 0.0:
            continue
        # Legs a few dozen radii long: the exact check samples them at a share of the radii.
        length = 50.0 * both
        paths = {"A": Line(Pose(0.0, 0.0, 0.0), length), "B": Line(Pose(0.0, gap, 0.0), length)}
        if cooperative._certainly_in_conflict(paths, ("A", "B"), cfg):
            fired += 1
            assert conflicts.separation_hits(paths, speed, radius), (both, under)
    assert fired >= 1


def test_separation_choice_is_the_same_without_the_screen_or_the_repair_memo(monkeypatch):
    # The two-UAV polygon case, with the fallback keeping its curvature repair whatever its
    # length (the rule before FALLBACK_DETOUR_RULE, under which the built-in plans screen
    # nothing), resolves a conflict with four candidates, three of them screened out as
    # certainly conflicting, and repairs legs shared through the plan's repair memo: the plan
    # is the one measured in full without either.
    from planner.heuristics import cooperative, curvature

    scenario = planner.scenario.load_builtin("two_uav_polygons")
    monkeypatch.setattr(cooperative, "_keeps_curvature_repair", lambda again, legs: True)
    screened = []
    screen = cooperative._certainly_in_conflict
    monkeypatch.setattr(
        cooperative,
        "_certainly_in_conflict",
        lambda *a: screened.append(screen(*a)) or screened[-1],
    )
    fast = cooperative.curvature_method(scenario, "clothoid")
    assert screened.count(True) >= 1
    monkeypatch.setattr(cooperative, "_certainly_in_conflict", lambda *a: False)
    monkeypatch.setattr(curvature, "RepairMemo", lambda: None)  # no memo for the plan
    assert cooperative._Config.__dataclass_fields__["repair_memo"].default_factory() is None
    slow = cooperative.curvature_method(scenario, "clothoid")
    assert fast.to_dict() == slow.to_dict()
