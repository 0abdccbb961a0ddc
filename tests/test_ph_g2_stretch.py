"""Curvature-continuous (G2) lengthening of PH paths by a detour waypoint
(stretch.ph_g2_detour, cooperative.PH_G2_DETOUR_RULE).

Every property is measured independently of the code under test: lengths by Gauss-Legendre
quadrature of ``|r'(t)|``, curvature from the hodograph ``r' = w**2`` and ``r'' = 2 w w'``
evaluated from the preimage's Bernstein form written out here, joints from those
curvatures, clearance by dense sampling of positions.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from ph_reference import assert_g2_chain
from ph_reference import curvature as _kappa
from ph_reference import length as _length
from ph_reference import points as _point

from planner.curves import clothoid, ph
from planner.geometry import Circle, Pose
from planner.heuristics import stretch

KAPPA = 0.25
#: Joints must match to this share of kappa_max (the brief: 1e-9 kappa_max).
JOINT_RTOL = 1e-9
#: The verifier's curvature allowance.
FLY_RTOL = 1e-9
#: Lengths to the stretch's promise (1e-9 relative).
LENGTH_RTOL = 1e-9
#: Dense samples per quintic for the curvature bound and the clearance.
SAMPLES = 2001


def _check_g2_path(st: stretch.Stretch, start: Pose, end: Pose, target: float) -> None:
    curves = list(st.legs)
    assert all(isinstance(c, ph.PHQuintic) for c in curves)
    assert len(st.poses) == len(curves) + 1
    # Exact length, independently.
    total = math.fsum(_length(c) for c in curves)
    assert abs(total - target) <= LENGTH_RTOL * target
    # Flyable, curvature-continuous, from the UAV's own start to its end pose.
    assert_g2_chain(
        curves, start, end, KAPPA, joint_rtol=JOINT_RTOL, fly_rtol=FLY_RTOL, samples=SAMPLES
    )
    # The detour waypoint is one of the poses, at the index it says.
    (added,) = st.added
    assert added.kind == "length"
    assert st.poses[added.index] == added.pose


def _quintic() -> tuple[ph.PHQuintic, Pose, Pose]:
    a, b = Pose(0.0, 0.0, 0.3), Pose(40.0, 0.0, -0.2)
    return ph.quintic_hermite(a, b), a, b


@pytest.mark.parametrize("factor", [1.05, 1.3, 2.0])
def test_single_quintic_stretched_exactly_and_g2(factor: float) -> None:
    c, a, b = _quintic()
    target = factor * c.length
    st = stretch.ph_g2_detour("U", (a, b), (c,), target, KAPPA)
    assert st.exact and st.how == "detour"
    _check_g2_path(st, a, b, target)


def test_stretch_keeps_clear_of_an_obstacle_on_one_side() -> None:
    """A circle where the first side's detour would run: the result is clear of it (dense
    samples at least the inflated radius away) and still exact and G2."""
    c, a, b = _quintic()
    target = 1.3 * c.length
    free = stretch.ph_g2_detour("U", (a, b), (c,), target, KAPPA)
    # An obstacle on the detour the free search picks (its waypoint), 3 units round.
    p = free.added[0].pose
    obstacle = Circle((p.x, p.y), 3.0)
    r = 0.5
    st = stretch.ph_g2_detour(
        "U", (a, b), (c,), target, KAPPA, obstacles=[obstacle], safety_radius=r
    )
    assert st.exact
    _check_g2_path(st, a, b, target)
    t = np.linspace(0.0, 1.0, SAMPLES)
    for q in st.legs:
        pts = _point(q, t)
        assert np.min(np.abs(pts - complex(p.x, p.y))) >= 3.0 + r - 1e-9
    assert st.added[0].pose != p


def test_unreachable_target_is_reported_not_clamped() -> None:
    """Between the bend of a tight path and a loop there may be no G2 detour length: the
    legs come back unchanged, exact=False, with the target in the reason."""
    a, b = Pose(0.0, 0.0, 0.0), Pose(6.0, 0.0, math.pi)  # a hairpin at the curvature bound
    c = ph.quintic_hermite(a, b, (9.0, 9.0))
    target = 1000.0 * c.length  # far beyond ~10 chords of offset
    st = stretch.ph_g2_detour("U", (a, b), (c,), target, KAPPA)
    assert not st.exact
    assert st.legs == (c,) and st.poses == (a, b) and st.added == ()
    assert f"{target:.12g}" in st.reason


def test_target_below_current_length_is_rejected() -> None:
    c, a, b = _quintic()
    with pytest.raises(ValueError, match="target_length"):
        stretch.ph_g2_detour("U", (a, b), (c,), 0.9 * c.length, KAPPA)


def test_g2_quintic_matches_hand_data_on_a_circular_arc() -> None:
    """G2 Hermite data of a quarter circle of radius 5 (both end curvatures 1/5): the
    quintic joins the poses with exactly those curvatures (measured here)."""
    r = 5.0
    a = Pose(r, 0.0, 0.5 * math.pi)
    b = Pose(0.0, r, math.pi)
    q = stretch._g2_quintic(a, b, 1.0 / r, 1.0 / r, 0.5 * math.pi * r, 0.5 * math.pi, KAPPA)
    assert q is not None
    k = _kappa(q, np.array([0.0, 1.0]))
    assert np.allclose(k, 1.0 / r, rtol=0.0, atol=1e-12 * KAPPA)
    assert abs(_point(q, np.array([1.0]))[0] - complex(0.0, r)) <= 1e-12
    # A quintic this close to the arc is within a fraction of a percent of its length.
    assert abs(_length(q) - 0.5 * math.pi * r) <= 1e-3 * r


def test_follower_of_a_cc_path_is_g2_and_joins_its_poses() -> None:
    kg = 0.95 * KAPPA
    a, b = Pose(0.0, 0.0, 0.0), Pose(10.0, 12.0, 2.5)
    guide = clothoid.cc_path(a, b, kg, 16.0 * kg * kg)
    curves, poses = stretch.ph_g2_follower(guide, KAPPA, (a, b))
    assert poses[0] == a and poses[-1] == b
    for c, p, q in zip(curves, poses[:-1], poses[1:], strict=True):
        assert abs(c.p0 - complex(p.x, p.y)) <= 1e-12 * max(1.0, abs(c.p0))
        e = _point(c, np.array([1.0]))[0]
        assert abs(e - complex(q.x, q.y)) <= 1e-9
    for x, y in zip(curves[:-1], curves[1:], strict=True):
        assert abs(_kappa(x, np.array([1.0]))[0] - _kappa(y, np.array([0.0]))[0]) <= (
            JOINT_RTOL * KAPPA
        )
    # Within a percent of the guide's length (it follows the guide's shape).
    total = math.fsum(_length(c) for c in curves)
    assert abs(total - guide.length) <= 1e-2 * guide.length


def test_two_uav_polygons_ph_curvature_is_feasible_and_continuous() -> None:
    """The chapter's failing case: UAV2 (29.93) is brought to UAV1's 50.25 by a G2 detour;
    verify (which checks curvature jumps at joints) finds the plan feasible."""
    import planner
    from planner.heuristics.cooperative import PH_G2_DETOUR_RULE
    from planner.scenario import load_builtin

    sc = load_builtin("two_uav_polygons")
    plan = planner.plan(sc, "ph", "curvature")
    assert plan.report.feasible
    lengths = list(plan.lengths.values())
    assert abs(lengths[0] - lengths[1]) <= LENGTH_RTOL * max(lengths)
    assert plan.options["ph_g2_detour_rule"] == PH_G2_DETOUR_RULE
    kinds = [w.kind for w in plan.added_waypoints if w.uav == "UAV2"]
    assert "length" in kinds
