"""LOOP_FREE_START_RULE: Dubins legs of the curvature method start without a needless loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.curves import dubins
from planner.curves.path import Arc, flatten
from planner.geometry import Circle, Pose
from planner.heuristics import curvature
from planner.heuristics.cooperative import curvature_method
from planner.scenario import load_builtin

KAPPA = 0.08
STEPS = curvature.DEFAULT_CURVATURE_STEPS


def _turning(a: Pose, b: Pose, kappa: float) -> float:
    """Total turning of the shortest Dubins path, summed from its built arcs."""
    path = dubins.shortest(a, b, 1.0 / kappa)
    return math.fsum(abs(e.sweep) for e in flatten(path) if isinstance(e, Arc))


def _expected_start(a: Pose, b: Pose, k0: float, kappa_max: float, steps: int) -> float:
    """The rule, from built paths: the first step curvature whose path does not loop."""
    least = _turning(a, b, kappa_max)
    delta = (kappa_max - k0) / steps
    for j in range(steps):
        k = k0 + j * delta
        if _turning(a, b, k) <= least + curvature.LOOP_TURNING_EXCESS:
            return k
    return kappa_max


# The chapter's two_uav_ph poses: too close for turns at half kappa_max.
CLOSE = [
    (Pose(6.0, 5.0, math.pi / 2), Pose(18.59, 35.0, 0.0)),
    (Pose(34.0, 5.0, math.pi / 4), Pose(27.08, 35.0, 2.8797932657906435)),
]


@pytest.mark.parametrize("a, b", CLOSE)
def test_close_poses_start_at_the_first_step_without_the_loop(a, b):
    (k,) = curvature.start_curvatures([a, b], "dubins", KAPPA)
    k0 = 0.5 * KAPPA
    assert k0 < k < KAPPA
    least = _turning(a, b, KAPPA)
    # The half-kappa path loops (turns through far more than the tight one) ...
    assert _turning(a, b, k0) > least + math.pi
    # ... the start does not, and the step before it still does.
    delta = (KAPPA - k0) / STEPS
    j = round((k - k0) / delta)
    assert k == k0 + j * delta
    assert _turning(a, b, k) <= least + math.pi
    assert _turning(a, b, k0 + (j - 1) * delta) > least + math.pi
    # Much shorter than the loop it avoids.
    assert (
        dubins.shortest(a, b, 1.0 / k).length
        < dubins.shortest(a, b, 1.0 / k0).length - math.pi / k0
    )


def test_far_poses_and_other_families_keep_the_ratio():
    poses = [Pose(0.0, 0.0, 0.0), Pose(80.0, 10.0, 0.5), Pose(150.0, 60.0, 1.5)]
    assert curvature.start_curvatures(poses, "dubins", KAPPA) == (0.04, 0.04)
    close = list(CLOSE[0])
    assert curvature.start_curvatures(close, "clothoid", KAPPA) == (0.04,)
    assert curvature.start_curvatures(close, "ph", KAPPA) == (0.04,)
    assert curvature.start_curvatures(close, "dubins", KAPPA, curvature_ratio=1.0) == (KAPPA,)


def test_the_rule_on_random_pose_pairs_agrees_with_built_paths():
    rng = np.random.default_rng(20261213)
    fired = 0
    for _ in range(300):
        a = Pose(0.0, 0.0, float(rng.uniform(-math.pi, math.pi)))
        d = float(rng.uniform(1.0, 60.0))
        phi = float(rng.uniform(-math.pi, math.pi))
        b = Pose(d * math.cos(phi), d * math.sin(phi), float(rng.uniform(-math.pi, math.pi)))
        ratio = float(rng.choice([0.3, 0.5, 0.8]))
        steps = int(rng.choice([1, 4, 8]))
        (k,) = curvature.start_curvatures(
            [a, b], "dubins", KAPPA, curvature_ratio=ratio, steps=steps
        )
        assert k == _expected_start(a, b, ratio * KAPPA, KAPPA, steps)
        fired += k != ratio * KAPPA
    assert 20 < fired < 280  # both branches of the rule are exercised


def test_initial_legs_and_repair_start_there():
    a, b = CLOSE[1]
    (k,) = curvature.start_curvatures([a, b], "dubins", KAPPA)
    (leg,) = curvature.initial_legs([a, b], "dubins", KAPPA)
    assert leg.to_dict() == dubins.shortest(a, b, 1.0 / k).to_dict()
    res = curvature.repair_with_curvature("U", [a, b], "dubins", KAPPA, 1.0, [])
    assert res.cleared and res.legs[0].to_dict() == leg.to_dict()


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="steps"):
        curvature.start_curvatures(list(CLOSE[0]), "dubins", KAPPA, steps=0)
    with pytest.raises(ValueError, match="curvature_ratio"):
        curvature.start_curvatures(list(CLOSE[0]), "dubins", KAPPA, curvature_ratio=1.5)


def test_two_uav_ph_dubins_curvature_plan_has_no_loop():
    sc = load_builtin("two_uav_ph")
    plan = curvature_method(sc, "dubins")
    initial = plan.history[0].lengths
    for uav, (a, b) in zip(("UAV1", "UAV2"), CLOSE, strict=True):
        (k,) = curvature.start_curvatures([a, b], "dubins", KAPPA)
        assert initial[uav] == pytest.approx(dubins.shortest(a, b, 1.0 / k).length, rel=1e-12)
    # Every UAV's final path is far shorter than the loops at half kappa_max (~180).
    assert max(plan.lengths.values()) < 60.0


def test_repair_steps_up_from_the_loop_free_start():
    a, b = CLOSE[0]
    (k,) = curvature.start_curvatures([a, b], "dubins", KAPPA)
    leg = dubins.shortest(a, b, 1.0 / k)
    p = leg.poses([0.5 * leg.length])[0]
    res = curvature.repair_with_curvature(
        "U", [a, b], "dubins", KAPPA, 0.5, [Circle((float(p[0]), float(p[1])), 1.5)]
    )
    assert res.cleared
    arcs = [e for e in flatten(res.legs[0]) if isinstance(e, Arc)]
    assert arcs and all(k * (1 - 1e-12) <= 1.0 / abs(e.radius) <= KAPPA * (1 + 1e-12) for e in arcs)
    # Not the loop at curvature_ratio * kappa_max.
    assert res.legs[0].length < dubins.shortest(a, b, 2.0 / KAPPA).length - math.pi / KAPPA


def test_repair_initial_leg_uses_the_repairs_steps():
    a, b = CLOSE[0]
    (k4,) = curvature.start_curvatures([a, b], "dubins", KAPPA, steps=4)
    (k8,) = curvature.start_curvatures([a, b], "dubins", KAPPA, steps=8)
    assert k4 != k8
    res = curvature.repair_with_curvature("U", [a, b], "dubins", KAPPA, 1.0, [], steps=4)
    assert res.legs[0].to_dict() == dubins.shortest(a, b, 1.0 / k4).to_dict()


def test_two_uav_ph_records_the_rule_and_the_starts():
    plan = curvature_method(load_builtin("two_uav_ph"), "dubins")
    assert plan.options["loop_free_start_rule"] == curvature.LOOP_FREE_START_RULE
    fly = plan.history[1].note
    assert "UAV1: leg 0 at 0.8125 kappa_max" in fly and "UAV2: leg 0 at 0.75 kappa_max" in fly
