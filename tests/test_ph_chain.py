"""PH chains through several poses: the chapter's PH stages (planner.heuristics.ph_chain).

Every property is checked against references independent of the module's own exact
characterisations (critical points of polynomials): dense sampling of ``curvature_at`` and
of the points, refined by a bounded 1-D minimiser; ``PHQuintic.max_curvature``;
``ph.shortest_flyable``; the verifier's sampled obstacle test (``conflicts.obstacle_hits``).
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from planner import slsqp
from planner.curves import ph
from planner.geometry import Circle, Pose
from planner.heuristics import ph_chain as pc
from planner.heuristics.conflicts import obstacle_hits
from planner.heuristics.legs import waypoint_poses
from planner.scenario import load_builtin

#: Dense parameter grid of the independent checks.
DENSE = np.linspace(0.0, 1.0, 20001)
#: |kappa| evaluated by two different formulas differs by rounding: 1e-12 relative.
CURVATURE_RTOL = 1e-12
#: Joint curvatures must agree to this (absolute, curvature units; the brief's 1e-9).
JOINT_TOL = 1e-9
#: Lengths made equal / stretched must match to this relative tolerance (the project's).
LENGTH_RTOL = 1e-9
#: A refined minimum distance is accurate to ~1e-12 of the scale; the algorithm keeps a
#: 1e-7 relative margin, so clearance must hold to rounding.
DISTANCE_RTOL = 1e-12

TWO_UAV_PH_INITIAL = {"UAV1": 35.9594, "UAV2": 35.9199}  # the scenario's stated lengths
# Three waypoints' worth of legs (four poses) that are continuous-and-flyable at 0.2 and
# not at 0.1 on the least-rotation branch (its last leg alone needs max |kappa| >= 1.35
# kappa_max there; ph.shortest_flyable only flies it with a loop).
MULTI_POSES = (
    Pose(0.0, 0.0, 0.0),
    Pose(20.0, 5.0, math.radians(30.0)),
    Pose(40.0, 0.0, math.radians(-20.0)),
    Pose(60.0, 10.0, 0.0),
)


# --------------------------------------------------------------------------------------
# independent references


def dense_max_curvature(curve: ph.PHQuintic) -> float:
    """max |kappa| from dense samples, each local maximum refined by a bounded minimiser."""
    k = np.abs(curve.curvature_at(DENSE))
    best = float(k.max())
    h = DENSE[1] - DENSE[0]
    for i in np.flatnonzero((k[1:-1] >= k[:-2]) & (k[1:-1] >= k[2:])) + 1:
        res = minimize_scalar(
            lambda t: -abs(float(curve.curvature_at(t)[0])),
            bounds=(max(0.0, DENSE[i] - h), min(1.0, DENSE[i] + h)),
            method="bounded",
            options={"xatol": 1e-13},
        )
        best = max(best, -float(res.fun))
    return max(best, float(np.abs(curve.curvature_at([0.0, 1.0])).max()))


def refined_min_distance(curve: ph.PHQuintic, center: tuple[float, float]) -> float:
    """min |r(t) - c| from dense samples, local minima refined by a bounded minimiser."""
    c = np.asarray(center, dtype=float)
    d = np.hypot(*(curve.point(DENSE) - c).T)
    best = float(d.min())
    h = DENSE[1] - DENSE[0]
    for i in np.flatnonzero((d[1:-1] <= d[:-2]) & (d[1:-1] <= d[2:])) + 1:
        res = minimize_scalar(
            lambda t: float(np.hypot(*(curve.point(t)[0] - c))),
            bounds=(max(0.0, DENSE[i] - h), min(1.0, DENSE[i] + h)),
            method="bounded",
            options={"xatol": 1e-13},
        )
        best = min(best, float(res.fun))
    return best


def assert_passes_through(chain: pc.PHChain, poses) -> None:
    assert len(chain.legs) == len(poses) - 1
    for leg, a, b in zip(chain.legs, poses[:-1], poses[1:], strict=True):
        for got, want in ((leg.start, a), (leg.end, b)):
            assert math.hypot(got.x - want.x, got.y - want.y) <= 1e-9 * max(1.0, abs(want.x))
            assert abs(math.remainder(got.heading - want.heading, 2 * math.pi)) <= 1e-9


def assert_flyable(chain: pc.PHChain, kappa_max: float) -> None:
    for leg in chain.legs:
        assert dense_max_curvature(leg) <= kappa_max * (1.0 + CURVATURE_RTOL)
        assert leg.max_curvature <= kappa_max * (1.0 + CURVATURE_RTOL)
    # The reported ratio is the exact maximum (PHQuintic.max_curvature is the reference).
    ref = max(leg.max_curvature for leg in chain.legs) / kappa_max
    assert chain.max_curvature_ratio == pytest.approx(ref, rel=1e-9)


def assert_continuous(chain: pc.PHChain) -> None:
    for a, b in zip(chain.legs[:-1], chain.legs[1:], strict=True):
        assert abs(float(a.curvature_at(1.0)[0]) - float(b.curvature_at(0.0)[0])) <= JOINT_TOL


def assert_clear(chain: pc.PHChain, obstacles, r: float) -> None:
    assert obstacle_hits(chain.path, obstacles, r) == ()
    for leg in chain.legs:
        for ob in obstacles:
            c = ob.safety_circle
            rho = c.radius + r
            assert refined_min_distance(leg, c.center) >= rho * (1.0 - DISTANCE_RTOL)


def scenario_poses(name: str) -> tuple:
    sc = load_builtin(name)
    return sc, {u.id: waypoint_poses(u)[0] for u in sc.uavs}


# --------------------------------------------------------------------------------------
# initial


def test_initial_chain_is_default_speed_hermite() -> None:
    chain = pc.initial_chain(MULTI_POSES, 0.2)
    assert_passes_through(chain, MULTI_POSES)
    for leg, a, b, speeds in zip(
        chain.legs, MULTI_POSES[:-1], MULTI_POSES[1:], chain.speeds, strict=True
    ):
        chord = math.hypot(b.x - a.x, b.y - a.y)
        assert speeds == pytest.approx((chord, chord), rel=1e-12)
        assert leg.length == pytest.approx(ph.quintic_hermite(a, b).length, rel=1e-14)
    assert chain.ok and chain.cleared
    assert math.isnan(pc.initial_chain(MULTI_POSES).max_curvature_ratio)


def test_two_uav_ph_initial_stage_matches_the_chapter_setup() -> None:
    sc, poses = scenario_poses("two_uav_ph")
    for uav in sc.uavs:
        chain = pc.initial_chain(poses[uav.id], uav.kappa_max)
        assert chain.length == pytest.approx(TWO_UAV_PH_INITIAL[uav.id], abs=5e-4)
        # Both exceed kappa_max (reference: PHQuintic.max_curvature and dense samples).
        assert chain.legs[0].max_curvature > uav.kappa_max
        assert dense_max_curvature(chain.legs[0]) > uav.kappa_max
        hits = obstacle_hits(chain.path, sc.obstacles, uav.safety_radius)
        # Each UAV's initial path cuts its own obstacle (O1 for UAV1, O2 for UAV2).
        assert [h.obstacle_index for h in hits] == ([0] if uav.id == "UAV1" else [1])


# --------------------------------------------------------------------------------------
# continuous and flyable


def test_single_leg_flyable_is_the_shortest_flyable() -> None:
    sc, poses = scenario_poses("two_uav_ph")
    for uav in sc.uavs:
        a, b = poses[uav.id]
        chain = pc.continuous_chain([a, b], uav.kappa_max)
        assert chain.ok, chain.reason
        assert_passes_through(chain, [a, b])
        assert_flyable(chain, uav.kappa_max)
        ref = ph.shortest_flyable(a, b, uav.kappa_max)
        # shortest_flyable searches every branch; here its optimum is the least-rotation
        # interpolant at its speeds, i.e. on the branch continuous_chain keeps.
        same = ph.quintic_hermite(a, b, ref.curve.speeds)
        assert np.allclose(same.control_points, ref.curve.control_points, atol=1e-9)
        assert chain.length == pytest.approx(ref.curve.length, rel=1e-7)
        shortest = pc.continuous_chain([a, b], uav.kappa_max, branch="shortest")
        assert shortest.ok
        assert shortest.length <= chain.length * (1.0 + 1e-7)


def test_single_leg_flyable_is_a_local_minimum() -> None:
    # Speeds perturbed around the optimum that stay flyable (dense check) are not shorter.
    sc, poses = scenario_poses("two_uav_ph")
    uav = sc.uavs[0]
    a, b = poses[uav.id]
    chain = pc.continuous_chain([a, b], uav.kappa_max)
    rng = np.random.default_rng(7)
    flyable_seen = 0
    for _ in range(60):
        f = np.exp(rng.normal(0.0, 0.02, size=2))
        curve = ph.quintic_hermite(a, b, tuple(np.array(chain.speeds[0]) * f))
        if np.abs(curve.curvature_at(DENSE)).max() <= uav.kappa_max:
            flyable_seen += 1
            assert curve.length >= chain.length * (1.0 - 1e-9)
    assert flyable_seen > 0


def test_multi_leg_continuous_and_flyable() -> None:
    chain = pc.continuous_chain(MULTI_POSES, 0.2)
    assert chain.ok, chain.reason
    assert_passes_through(chain, MULTI_POSES)
    assert_continuous(chain)
    assert chain.continuous(0.2)
    assert_flyable(chain, 0.2)
    # Continuity costs length: no shorter than the legs' own shortest flyable fits.
    alone = sum(
        pc.continuous_chain([a, b], 0.2).length
        for a, b in zip(MULTI_POSES[:-1], MULTI_POSES[1:], strict=True)
    )
    assert chain.length >= alone * (1.0 - 1e-9)


def test_continuous_chain_reports_an_impossible_bound() -> None:
    chain = pc.continuous_chain(MULTI_POSES, 0.1)
    assert not chain.ok
    assert "kappa" in chain.reason
    assert_passes_through(chain, MULTI_POSES)
    # The reported shortfall is real (independent measure).
    assert max(dense_max_curvature(leg) for leg in chain.legs) > 0.1 or any(
        abs(float(a.curvature_at(1.0)[0]) - float(b.curvature_at(0.0)[0])) > JOINT_TOL
        for a, b in zip(chain.legs[:-1], chain.legs[1:], strict=True)
    )


# --------------------------------------------------------------------------------------
# safe


def test_clear_by_speeds_clears_the_chapter_obstacle() -> None:
    sc, poses = scenario_poses("two_uav_ph")
    uav = sc.uavs[0]
    flyable = pc.continuous_chain(poses[uav.id], uav.kappa_max)
    assert obstacle_hits(flyable.path, sc.obstacles, uav.safety_radius)  # it does cut O1
    safe = pc.clear_by_speeds(flyable, uav.kappa_max, sc.obstacles, uav.safety_radius)
    assert safe.cleared and safe.ok, safe.reason
    assert_passes_through(safe, poses[uav.id])
    assert_clear(safe, sc.obstacles, uav.safety_radius)
    assert_flyable(safe, uav.kappa_max)
    assert safe.length >= flyable.length


def test_clear_by_speeds_keeps_continuity_on_several_legs() -> None:
    kappa_max, r = 0.2, 1.0
    obstacles = [Circle((30.0, 5.0), 1.5)]
    chain = pc.continuous_chain(MULTI_POSES, kappa_max)
    assert obstacle_hits(chain.path, obstacles, r)
    safe = pc.clear_by_speeds(chain, kappa_max, obstacles, r)
    assert safe.cleared and safe.ok, safe.reason
    assert_passes_through(safe, MULTI_POSES)
    assert_clear(safe, obstacles, r)
    assert_continuous(safe)
    assert_flyable(safe, kappa_max)


def test_clear_by_speeds_untouched_when_already_clear() -> None:
    chain = pc.continuous_chain(MULTI_POSES, 0.2)
    out = pc.clear_by_speeds(chain, 0.2, [Circle((30.0, 40.0), 2.0)], 1.0)
    assert out.cleared and out.ok
    assert out.speeds == chain.speeds


def test_clear_by_speeds_fails_honestly_on_a_straight_leg() -> None:
    # Collinear poses: every PH interpolant is straight (real preimage), so no speeds bend
    # it around a circle on the chord.
    a, b = Pose(0.0, 0.0, 0.0), Pose(40.0, 0.0, 0.0)
    obstacles = [Circle((20.0, 1.5), 1.0)]
    chain = pc.continuous_chain([a, b], 0.1)
    out = pc.clear_by_speeds(chain, 0.1, obstacles, 1.0)
    assert not out.cleared and not out.ok
    assert "cuts obstacle 0" in out.reason
    assert obstacle_hits(out.path, obstacles, 1.0)  # consistent with cleared=False


def test_clear_by_speeds_pose_inside_a_circle() -> None:
    chain = pc.continuous_chain(MULTI_POSES, 0.2)
    out = pc.clear_by_speeds(chain, 0.2, [Circle((20.0, 5.5), 1.0)], 1.0)
    assert not out.cleared and not out.ok
    assert "pose 1" in out.reason


# --------------------------------------------------------------------------------------
# equal length


#: An S-curve (kappa_max 0.08, safety radius 1) with an obstacle just clear of its shortest
#: flyable PH quintic: the stretch must stay flyable and clear.
S_CURVE = (Pose(34.0, 5.0, math.pi / 2), Pose(16.08, 35.0, math.pi / 2))
S_CURVE_OBSTACLES = (Circle((13.5, 29.5), 2.0),)


@pytest.mark.parametrize("factor", [1.001, 1.005, 1.02])
def test_stretch_single_leg_exact(factor: float) -> None:
    kappa, r = 0.08, 1.0
    chain = pc.continuous_chain(list(S_CURVE), kappa)
    assert_clear(chain, S_CURVE_OBSTACLES, r)
    target = factor * chain.length
    out = pc.stretch_by_speeds(chain, target, kappa, S_CURVE_OBSTACLES, r)
    assert out.ok, out.reason
    assert abs(out.path.length - target) <= LENGTH_RTOL * target
    assert abs(sum(leg.length for leg in out.legs) - target) <= LENGTH_RTOL * target
    assert_passes_through(out, list(S_CURVE))
    assert_flyable(out, kappa)
    assert_clear(out, S_CURVE_OBSTACLES, r)


def test_stretch_continuous_chain_exact() -> None:
    chain = pc.continuous_chain(MULTI_POSES, 0.2)
    target = 1.01 * chain.length
    out = pc.stretch_by_speeds(chain, target, 0.2)
    assert out.ok, out.reason
    assert abs(out.path.length - target) <= LENGTH_RTOL * target
    assert_continuous(out)
    assert_flyable(out, 0.2)


def test_stretch_out_of_reach_is_reported() -> None:
    # Collinear poses: the interpolants are straight, longer ones double back through a
    # stop (unbounded curvature); 1.5 chords is out of reach.
    a, b = Pose(0.0, 0.0, 0.0), Pose(40.0, 0.0, 0.0)
    chain = pc.continuous_chain([a, b], 0.1)
    out = pc.stretch_by_speeds(chain, 60.0, 0.1)
    assert not out.ok
    assert "out of reach" in out.reason
    assert abs(out.length - 60.0) > LENGTH_RTOL * 60.0 or out.max_curvature_ratio > 1.0


def test_stretch_already_at_target() -> None:
    chain = pc.continuous_chain(MULTI_POSES, 0.2)
    out = pc.stretch_by_speeds(chain, chain.length, 0.2)
    assert out.ok and out.speeds == chain.speeds


# --------------------------------------------------------------------------------------
# the chapter's two-UAV PH case, end to end


def test_two_uav_ph_stages(capsys: pytest.CaptureFixture[str]) -> None:
    sc = load_builtin("two_uav_ph")
    stages = pc.ph_stages(sc)
    assert stages.reason == ""
    lengths = stages.lengths()
    with capsys.disabled():
        print()
        for name, per_uav in lengths.items():
            print(f"  {name:8s} " + " / ".join(f"{v:.3f}" for v in per_uav.values()))
    for uav in sc.uavs:
        seq = [lengths[name][uav.id] for name in ("initial", "flyable", "safe", "equal")]
        assert all(b >= a for a, b in zip(seq[:-1], seq[1:], strict=True)), seq
        final = stages.equal[uav.id]
        assert_flyable(final, uav.kappa_max)
        assert_clear(final, sc.obstacles, uav.safety_radius)
        assert abs(final.length - stages.target_length) <= LENGTH_RTOL * stages.target_length
    longest = max(c.length for c in stages.safe.values())
    assert stages.target_length == longest


# --------------------------------------------------------------------------------------
# input validation


@pytest.mark.parametrize("kappa", [0.0, -1.0, math.inf, math.nan, "0.1", True])
def test_bad_kappa_max(kappa) -> None:
    with pytest.raises(ValueError, match="kappa_max"):
        pc.continuous_chain(MULTI_POSES, kappa)


def test_bad_poses() -> None:
    with pytest.raises(ValueError, match="at least 2"):
        pc.initial_chain([Pose(0.0, 0.0, 0.0)])
    with pytest.raises(ValueError, match=r"poses\[1\]"):
        pc.initial_chain([Pose(0.0, 0.0, 0.0), (1.0, 2.0, 0.0)])
    with pytest.raises(ValueError, match="coincide"):
        pc.initial_chain([Pose(0.0, 0.0, 0.0), Pose(0.0, 0.0, 1.0)])
    with pytest.raises(ValueError, match="branch"):
        pc.continuous_chain(MULTI_POSES, 0.2, branch="best")


def test_bad_stage_arguments() -> None:
    chain = pc.continuous_chain(MULTI_POSES[:2], 0.2)
    with pytest.raises(ValueError, match="chain"):
        pc.clear_by_speeds(chain.path, 0.2, [], 1.0)
    with pytest.raises(ValueError, match="safety_radius"):
        pc.clear_by_speeds(chain, 0.2, [], -1.0)
    with pytest.raises(ValueError, match=r"obstacles\[0\]"):
        pc.clear_by_speeds(chain, 0.2, [(1.0, 2.0)], 1.0)
    for target in (0.0, -3.0, math.nan, "40"):
        with pytest.raises(ValueError, match="target_length"):
            pc.stretch_by_speeds(chain, target, 0.2)


# --------------------------------------------------------------------------------------
# the verifier agrees; random cases


def test_verifier_finds_only_the_scenario_separation_left() -> None:
    # The equal-length stage is flyable, clear and of equal lengths by the independent
    # verifier; the UAVs still meet at the same time (the chapter's setup), which the
    # cooperative loop, not these stages, resolves.
    from planner.plan import Plan, Status
    from planner.safety import verify

    sc = load_builtin("two_uav_ph")
    stages = pc.ph_stages(sc)
    paths = {u: c.path for u, c in stages.equal.items()}
    report = verify(sc, Plan.for_scenario(sc, "ph", "ph_stages", paths, status=Status.UNVERIFIED))
    kinds = {str(getattr(v.kind, "value", v.kind)) for v in report.violations}
    assert kinds <= {"separation"}
    assert report.max_curvature_ratio <= 1.0
    assert report.min_obstacle_clearance >= 0.0
    assert report.length_spread <= LENGTH_RTOL * stages.target_length


def test_leg_hits_agree_with_the_sampled_verifier() -> None:
    sc, poses = scenario_poses("two_uav_ph")
    for uav in sc.uavs:
        chain = pc.initial_chain(poses[uav.id], uav.kappa_max)
        exact = pc.leg_hits(chain.legs, sc.obstacles, uav.safety_radius)
        sampled = obstacle_hits(chain.path, sc.obstacles, uav.safety_radius)
        assert [h.obstacle_index for h in exact] == [h.obstacle_index for h in sampled]
        for h, ref in zip(exact, sampled, strict=True):
            assert -h.clearance == pytest.approx(ref.depth, rel=1e-7)


def test_random_single_legs_are_flyable_or_say_why() -> None:
    rng = np.random.default_rng(20110516)
    for _ in range(8):
        a = Pose(0.0, 0.0, rng.uniform(-1.0, 1.0))
        d, angle = rng.uniform(10.0, 40.0), rng.uniform(-1.0, 1.0)
        b = Pose(d * math.cos(angle), d * math.sin(angle), rng.uniform(-1.2, 1.2))
        kappa_max = rng.uniform(0.05, 0.3)
        chain = pc.continuous_chain([a, b], kappa_max)
        assert_passes_through(chain, [a, b])
        if not chain.ok:
            assert "kappa" in chain.reason
            assert dense_max_curvature(chain.legs[0]) > kappa_max
            continue
        assert_flyable(chain, kappa_max)
        target = 1.01 * chain.length
        out = pc.stretch_by_speeds(chain, target, kappa_max)
        if out.ok:
            assert abs(out.length - target) <= LENGTH_RTOL * target
            assert_flyable(out, kappa_max)
        else:
            assert "out of reach" in out.reason


#: The numpy batch and the leg-by-leg evaluation differ by rounding only (the eigenvalue
#: solver is called on a stack rather than one matrix at a time; roots near double roots
#: move by ~sqrt(eps), the values there by ~eps, the envelope gradients by ~1e-12).
BATCH_RTOL = 1e-9


def test_batch_evaluation_agrees_with_leg_by_leg() -> None:
    """Every quantity the NLP sees (objective, equalities, inequalities and their
    Jacobians) from the vectorised evaluation equals the one-leg-at-a-time formulas."""
    rng = np.random.default_rng(7)
    poses = (*MULTI_POSES, Pose(80.0, 0.0, math.radians(-40.0)), Pose(100.0, 10.0, 0.3))
    chain = pc.continuous_chain(poses, 0.2)
    legs, x = pc._legs_of(chain, 0.2)
    circles = [(complex(20.0 * i + 10.0, 8.0), 3.0) for i in range(5)]
    for trial in range(12):
        free = sorted(rng.choice(len(legs), size=rng.integers(3, len(legs) + 1), replace=False))
        per_leg = [[c for c in circles if rng.random() < 0.7] for _ in legs]
        target = chain.length * 1.05 if trial % 2 else None
        problem = pc._Problem(
            legs, x, list(free), 0.2, True, per_leg, target=target, elastic=trial % 3 == 0
        )
        for _ in range(3):
            y = problem.pack(x + rng.normal(scale=0.3, size=x.shape), 0.01)
            problem._evaluate_batch(y, b"batch")
            batch = {
                k: np.array(getattr(problem, k))
                for k in ("f", "g", "eq", "eq_jac", "ineq", "ineq_jac")
            }
            problem._key = None
            problem._evaluate_legwise(y, b"")
            for k, v in batch.items():
                ref = np.asarray(getattr(problem, k))
                assert v.shape == ref.shape, k
                np.testing.assert_allclose(v, ref, rtol=BATCH_RTOL, atol=BATCH_RTOL, err_msg=k)


# --------------------------------------------------------------------------------------
# tangent contacts at poses, the reach of a stretch, best attempts

#: A pose on an inflated circle (radius 9 + 1 about (20, 10)) with its heading along it;
#: kappa_max 0.15 > 1 / 10, so a flyable leg can still bend into the circle at the pose
#: (the continuous chain does).  Other stages place waypoints on circles like this.
CONTACT_POSES = (Pose(0.0, 8.0, -0.6), Pose(20.0, 0.0, 0.0), Pose(40.0, 8.0, 0.6))
CONTACT_CENTER = (20.0, 10.0)
CONTACT_KAPPA = 0.15
#: A reach solved to REACH_FTOL is within ~1e-5 relative of its local optimum.
REACH_RTOL = 1e-5


@pytest.mark.parametrize("radius", [9.0, float(np.nextafter(9.0, 10.0))])
def test_clear_and_stretch_through_a_tangent_contact_pose(radius: float) -> None:
    # The second radius puts the pose inside the inflated circle by one ulp, as rounding
    # leaves a waypoint placed on a circle: a contact, not a hit no speeds can clear.
    r = 1.0
    rho = radius + r
    obstacles = [Circle(CONTACT_CENTER, radius)]
    chain = pc.continuous_chain(CONTACT_POSES, CONTACT_KAPPA)
    depth = rho - min(refined_min_distance(leg, CONTACT_CENTER) for leg in chain.legs)
    assert depth > 1e-3  # it bends into the circle next to the pose
    hits = pc.leg_hits(chain.legs, obstacles, r)
    assert {h.leg for h in hits} == {0, 1}
    assert min(h.clearance for h in hits) == pytest.approx(-depth, rel=1e-7)
    safe = pc.clear_by_speeds(chain, CONTACT_KAPPA, obstacles, r)
    assert safe.ok and safe.cleared, safe.reason
    assert pc.leg_hits(safe.legs, obstacles, r) == ()
    assert_passes_through(safe, CONTACT_POSES)
    assert_clear(safe, obstacles, r)
    assert_continuous(safe)
    assert_flyable(safe, CONTACT_KAPPA)
    target = 1.01 * safe.length
    out = pc.stretch_by_speeds(safe, target, CONTACT_KAPPA, obstacles, r)
    assert out.ok, out.reason
    assert abs(out.length - target) <= LENGTH_RTOL * target
    assert_clear(out, obstacles, r)
    assert_continuous(out)
    assert_flyable(out, CONTACT_KAPPA)


def test_contact_rows_batch_agrees_with_leg_by_leg() -> None:
    """The contact rows (end curvature toward the centre of a circle through a pose) are
    the same in the vectorised and the leg-by-leg evaluation."""
    rng = np.random.default_rng(11)
    chain = pc.continuous_chain(CONTACT_POSES, CONTACT_KAPPA)
    legs, x = pc._legs_of(chain, CONTACT_KAPPA)
    circle = (complex(*CONTACT_CENTER), 10.0)
    problem = pc._Problem(legs, x, [0, 1], CONTACT_KAPPA, True, [[circle], [circle]])
    assert len(problem.contacts) == 2
    for _ in range(3):
        y = problem.pack(x + rng.normal(scale=0.3, size=x.shape))
        problem._evaluate_batch(y, b"batch")
        batch = (problem.ineq.copy(), problem.ineq_jac.copy())
        problem._key = None
        problem._evaluate_legwise(y, b"")
        np.testing.assert_allclose(batch[0], problem.ineq, rtol=BATCH_RTOL, atol=BATCH_RTOL)
        np.testing.assert_allclose(batch[1], problem.ineq_jac, rtol=BATCH_RTOL, atol=BATCH_RTOL)
        # The contact rows themselves, against the curvature at the pose from the curves.
        xs = problem.unpack(y)
        k1 = float(legs[0].curve(xs[0]).curvature_at(1.0)[0])
        k0 = float(legs[1].curve(xs[1]).curvature_at(0.0)[0])
        want = sorted(((1.0 - pc.FLYABLE_MARGIN) / 10.0 - k) / CONTACT_KAPPA for k in (k1, k0))
        np.testing.assert_allclose(sorted(problem.ineq[-2:]), want, rtol=1e-9, atol=1e-12)


def _legwise_reference(problem: pc._Problem, y: np.ndarray) -> dict[str, np.ndarray]:
    """The leg-by-leg evaluation assembled with numpy arrays from the one-leg functions
    (:meth:`_Leg.state`, :func:`_peaks`, :func:`_distances`) and the problem's own
    objective and contact helpers: the formulas and the order in which they add up."""
    x = problem.unpack(y)
    states = {i: leg.state(float(x[i, 0]), float(x[i, 1])) for i, leg in enumerate(problem.legs)}
    states = {
        **{i: states[i] for i in problem.fixed_states},
        **{i: states[i] for i in problem.free},
    }
    col = {leg: 2 * k for k, leg in enumerate(problem.free)}
    nv = problem.nx + (1 if problem.elastic else 0)
    kmax = problem.kappa_max
    total = sum(st.length for st in states.values())
    g = np.zeros(nv)
    if problem.target is None:
        grad = np.zeros(problem.nx)
        for i in problem.free:
            grad[col[i] : col[i] + 2] = states[i].length_grad
        f, g[: problem.nx] = problem._length_objective(total, grad)
    else:
        dx = (x - problem.x_ref)[problem.free].reshape(-1)
        f = float(dx @ dx)
        g[: problem.nx] = 2.0 * dx
    if problem.elastic:
        f += pc.ELASTIC_PENALTY * float(y[-1])
        g[-1] = pc.ELASTIC_PENALTY
    eq, eq_jac = [], []
    for j in problem.joints:
        row = np.zeros(nv)
        if j in col:
            row[col[j] : col[j] + 2] = states[j].k1_grad / kmax
        if j + 1 in col:
            row[col[j + 1] : col[j + 1] + 2] = -states[j + 1].k0_grad / kmax
        eq.append((states[j].k1 - states[j + 1].k0) / kmax)
        eq_jac.append(row)
    if problem.target is not None:
        row = np.zeros(nv)
        for i in problem.free:
            row[col[i] : col[i] + 2] = states[i].length_grad / problem.target
        eq.append(total / problem.target - 1.0)
        eq_jac.append(row)
    rows = []
    for i in problem.free:
        for r, g0, g1 in pc._peaks(states[i], kmax):
            rows.append((col[i], (1.0 - pc.FLYABLE_MARGIN) - r, -g0, -g1))
        for v, g0, g1 in pc._distances(states[i], problem.legs[i].p0, problem.circles[i]):
            rows.append((col[i], v, g0, g1))
    vals = np.array([r[1] for r in rows])
    jac = np.zeros((len(rows), nv))
    for k, (c, _, g0, g1) in enumerate(rows):
        jac[k, c], jac[k, c + 1] = g0, g1
    if problem.contacts:
        leg_at = {2 * k: i for k, i in enumerate(problem.free)}
        contact_rows = []
        for c, e, side, rho in problem.contacts:
            st = states[leg_at[c]]
            kappa, grad = (st.k0, st.k0_grad) if e == 0 else (st.k1, st.k1_grad)
            contact_rows.append((c, e, side, rho, kappa, grad))
        vals, jac = problem._with_contacts(vals, jac, contact_rows)
    if problem.elastic:
        vals = vals + y[-1]
        jac[:, -1] = 1.0
    return {
        "f": np.array(f),
        "g": g,
        "eq": np.array(eq),
        "eq_jac": np.array(eq_jac).reshape(len(eq), nv),
        "ineq": vals,
        "ineq_jac": jac,
    }


def test_legwise_evaluation_is_the_one_leg_formulas_bit_for_bit() -> None:
    """The leg-by-leg evaluation (plain Python numbers, arrays built once) gives exactly,
    to the bit and the shape, what the one-leg functions assembled with numpy give: on
    problems with fixed legs, joints, circles, tangent contacts, a target, a reach,
    elastic slack, and points clipped at the speed bounds."""
    rng = np.random.default_rng(5)
    kappa = 0.2
    chain = pc.continuous_chain(MULTI_POSES, kappa)
    legs, x = pc._legs_of(chain, kappa)
    n = len(legs)
    circles = [[(complex(20.0 * i + 10.0, 6.0), 3.0)] for i in range(n)]
    contact_chain = pc.continuous_chain(CONTACT_POSES, CONTACT_KAPPA)
    contact_legs, contact_x = pc._legs_of(contact_chain, CONTACT_KAPPA)
    contact = [[(complex(*CONTACT_CENTER), 10.0)]] * 2
    cases = [
        (legs, x, kappa, {"free": [1], "continuity": True, "circles": circles}),
        (legs, x, kappa, {"free": [0, 2], "continuity": True, "circles": circles}),
        (legs, x, kappa, {"free": [0], "continuity": False, "circles": [[]] * n}),
        (legs, x, kappa, {"free": [0, 1], "continuity": True, "circles": circles, "target": 1.02}),
        (legs, x, kappa, {"free": [2], "continuity": True, "circles": circles, "reach": 1.05}),
        (legs, x, kappa, {"free": [1], "continuity": False, "circles": circles, "reach": 0.9}),
        (
            contact_legs,
            contact_x,
            CONTACT_KAPPA,
            {"free": [0, 1], "continuity": True, "circles": contact},
        ),
    ]
    checked = 0
    kinds: set[str] = set()
    for case_legs, case_x, k, kwargs in cases:
        args = dict(kwargs)
        target, reach = args.pop("target", None), args.pop("reach", None)
        length = sum(leg.length_at(*xi) for leg, xi in zip(case_legs, case_x, strict=True))
        for elastic in (False, True):
            problem = pc._Problem(
                case_legs,
                case_x,
                args["free"],
                k,
                args["continuity"],
                args["circles"],
                target=None if target is None else target * length,
                elastic=elastic,
                reach=None if reach is None else reach * length,
            )
            assert problem.row_source.size < pc.BATCH_MIN_ROWS
            kinds.update({"contacts"} if problem.contacts else set())
            kinds.update({"fixed"} if problem.fixed_states else set())
            for scale in (0.2, 0.6, 8.0):  # the last clips at the speed bounds
                y = problem.pack(case_x + rng.normal(scale=scale, size=case_x.shape), 0.01)
                problem._key = None
                problem._evaluate_legwise(y, b"legwise")
                for name, want in _legwise_reference(problem, y).items():
                    got = np.asarray(getattr(problem, name))
                    assert got.shape == want.shape and got.dtype == want.dtype, name
                    assert got.tobytes() == want.tobytes(), name
                checked += 1
    assert checked == 2 * 3 * len(cases)
    assert kinds == {"contacts", "fixed"}


def test_stretch_out_of_reach_returns_the_reach() -> None:
    # Twice its length is far out of reach of the S-curve's leg: the answer is the longest
    # flyable, clear leg the search finds, at least the longest of a grid of speeds
    # around the start (an independent brute force), not the input unchanged.
    kappa, r = 0.08, 1.0
    chain = pc.continuous_chain(list(S_CURVE), kappa)
    target = 2.0 * chain.length
    out = pc.stretch_by_speeds(chain, target, kappa, S_CURVE_OBSTACLES, r)
    assert not out.ok
    assert "out of reach" in out.reason
    assert_flyable(out, kappa)
    assert_clear(out, S_CURVE_OBSTACLES, r)
    legs, x = pc._legs_of(chain, kappa)
    center = S_CURVE_OBSTACLES[0].center
    rho = S_CURVE_OBSTACLES[0].radius + r
    samples = np.linspace(0.0, 1.0, 2001)
    best = chain.length
    for d0 in np.linspace(-1.0, 1.5, 26):
        for d1 in np.linspace(-1.0, 1.5, 26):
            c = legs[0].curve(x[0] + np.array([d0, d1]))
            if c.max_curvature > kappa:
                continue
            if np.min(np.hypot(*(c.point(samples) - np.asarray(center)).T)) < rho:
                continue
            best = max(best, c.length)
    assert best > chain.length  # the grid does find longer flyable, clear legs
    assert out.length >= best * (1.0 - REACH_RTOL)
    assert out.length < target


def test_stretch_out_of_reach_keeps_continuity() -> None:
    chain = pc.continuous_chain(MULTI_POSES, 0.2)
    out = pc.stretch_by_speeds(chain, 1.5 * chain.length, 0.2)
    assert not out.ok
    assert "out of reach" in out.reason
    assert out.length > chain.length
    assert_passes_through(out, MULTI_POSES)
    assert_continuous(out)
    assert_flyable(out, 0.2)


def test_clear_failure_is_flyable_and_continuous() -> None:
    # A circle across the second leg that its speeds cannot bend around even alone (its
    # ends' curvatures free): the chain is returned flyable and continuous, with the hit.
    kappa_max, r = 0.2, 1.0
    obstacles = [Circle((30.0, 2.5), 6.0)]
    chain = pc.continuous_chain(MULTI_POSES, kappa_max)
    out = pc.clear_by_speeds(chain, kappa_max, obstacles, r)
    assert not out.ok and not out.cleared
    assert "leg 1 cannot clear its obstacles even alone" in out.reason
    assert obstacle_hits(out.path, obstacles, r)
    assert_passes_through(out, MULTI_POSES)
    assert_continuous(out)
    assert_flyable(out, kappa_max)


# --------------------------------------------------------------------------------------
# the SLSQP driver


def _driver_problems() -> list[tuple[pc._Problem, np.ndarray]]:
    """NLPs of every kind the stages solve: one leg, a continuous chain, a chain among
    circles, the length as an equality, a reach; each plain and elastic, from a start
    that violates the curvature bound (so elastic runs move and may stall)."""
    kappa = 0.2
    chain = pc.continuous_chain(MULTI_POSES, kappa)
    legs, x = pc._legs_of(chain, kappa)
    n = len(legs)
    circles = [[(complex(20.0 * i + 10.0, 6.0), 3.0)] for i in range(n)]
    none: list[list[tuple[complex, float]]] = [[] for _ in legs]
    start = x + np.array([0.9, -0.7])
    out = []
    for kwargs in (
        {"free": [0], "continuity": False, "circles": none},
        {"free": list(range(n)), "continuity": True, "circles": none},
        {"free": list(range(n)), "continuity": True, "circles": circles},
        {"free": list(range(n)), "continuity": False, "circles": circles, "target": 1.03},
        {"free": list(range(n)), "continuity": True, "circles": none, "reach": 1.05},
    ):
        for elastic in (False, True):
            args = dict(kwargs)
            target = args.pop("target", None)
            reach = args.pop("reach", None)
            problem = pc._Problem(
                legs,
                x,
                args["free"],
                kappa,
                args["continuity"],
                args["circles"],
                target=None if target is None else target * chain.length,
                elastic=elastic,
                reach=None if reach is None else reach * chain.length,
            )
            y0 = problem.pack(start, 0.5) if elastic else problem.pack(start)
            out.append((problem, y0))
    return out


def test_direct_slsqp_matches_scipy_minimize() -> None:
    """The kernel driven directly gives bit for bit the iterates, iteration count and exit
    of ``scipy.optimize.minimize(method="SLSQP")`` on the same callables."""
    from scipy.optimize import minimize

    if slsqp.kernel() is None:
        pytest.skip("this SciPy's SLSQP kernel has another interface")
    for problem, y0 in _driver_problems():
        y, iterations, message = pc._slsqp(problem, y0)
        # The stall rules (a callback) are the driver's own; minimize runs them too.
        ref_y, ref_it, ref_message = pc._slsqp_minimize(problem, y0)
        assert y.tobytes() == np.asarray(ref_y, dtype=float).tobytes()
        assert iterations == ref_it
        assert message == ref_message
        if not problem.elastic and message != pc._SLSQP_STOPPED:
            # A plain run the rule did not stop is minimize's own, callback or not.
            res = minimize(
                problem.fun,
                y0,
                jac=problem.jac,
                method="SLSQP",
                bounds=problem.bounds(),
                constraints=problem.constraints(),
                options={"ftol": pc.NLP_FTOL, "maxiter": pc.NLP_MAXITER},
            )
            assert y.tobytes() == np.asarray(res.x, dtype=float).tobytes()
            assert iterations == res.nit
            assert message == res.message


def test_direct_slsqp_honours_the_iteration_limit() -> None:
    """``maxiter`` bounds the iterations as in ``minimize`` (the confirming run's limit)."""
    problem, y0 = _driver_problems()[2]
    y, iterations, message = pc._slsqp(problem, y0, pc.NLP_FTOL, 3)
    ref_y, ref_it, ref_message = pc._slsqp_minimize(problem, y0, pc.NLP_FTOL, 3)
    assert iterations == ref_it <= 3
    assert message == ref_message
    assert y.tobytes() == ref_y.tobytes()


def test_elastic_copy_shares_evaluations_bit_for_bit() -> None:
    """A problem and its elastic copy (as :func:`_solve` makes it) share the slack-free
    evaluations: whichever of the two evaluates a point first, each then gets exactly the
    reference values of its own kind (the one-leg formulas, slack and its column
    included), and a repeated point is not computed again."""
    rng = np.random.default_rng(11)
    kappa = 0.2
    chain = pc.continuous_chain(MULTI_POSES, kappa)
    legs, x = pc._legs_of(chain, kappa)
    circles = [[(complex(20.0 * i + 10.0, 6.0), 3.0)] for i in range(len(legs))]
    plain = pc._Problem(legs, x, [0, 1], kappa, True, circles)
    elastic = copy.copy(plain)
    elastic.elastic = True
    elastic._key = None
    for trial in range(6):
        xs = x + rng.normal(scale=0.3, size=x.shape)
        order = (plain, elastic) if trial % 2 else (elastic, plain)
        before = len(plain._cores)
        for problem in order:
            y = problem.pack(xs, 0.01 * (trial + 1))
            problem._key = None
            problem._evaluate_legwise(y, b"")
            for name, want in _legwise_reference(problem, y).items():
                got = np.asarray(getattr(problem, name))
                assert got.shape == want.shape and got.dtype == want.dtype, name
                assert got.tobytes() == want.tobytes(), name
        assert len(plain._cores) == before + 1


def _scan_reference(leg: pc._Leg, kappa_max: float, below: float) -> list[np.ndarray]:
    """:meth:`_Leg.scan_starts` by brute force: every grid point's sampled curvature and
    length, each point compared with its (up to 8) neighbours one by one, local minima
    that are flyable and shorter than ``below`` taken shortest first, one per basin."""
    g = np.linspace(pc._LOG_MIN, pc._LOG_MAX, pc.SCAN_GRID)
    length = np.full((pc.SCAN_GRID, pc.SCAN_GRID), np.inf)
    for a in range(pc.SCAN_GRID):
        for b in range(pc.SCAN_GRID):
            w0, w1, w2 = leg.preimage(float(g[a]), float(g[b]))
            peak = 0.0
            for t in np.linspace(0.0, 1.0, pc.SCAN_SAMPLES):
                u = 1.0 - t
                w = u * u * w0 + 2.0 * u * t * w1 + t * t * w2
                dw = -2.0 * u * w0 + 2.0 * (u - t) * w1 + 2.0 * t * w2
                sigma = abs(w) ** 2
                peak = max(peak, abs(2.0 * (w.conjugate() * dw).imag / sigma**2))
            if peak <= kappa_max:
                length[a, b] = leg.length_at(float(g[a]), float(g[b]))
    minima = []
    for a in range(pc.SCAN_GRID):
        for b in range(pc.SCAN_GRID):
            around = [
                length[a + da, b + db]
                for da in (-1, 0, 1)
                for db in (-1, 0, 1)
                if 0 <= a + da < pc.SCAN_GRID and 0 <= b + db < pc.SCAN_GRID
            ]
            if length[a, b] < below and length[a, b] <= min(around):
                minima.append((length[a, b], a, b))
    starts, taken = [], []
    for _, a, b in sorted(minima):
        if any(max(abs(a - c), abs(b - d)) <= pc.SCAN_BASIN for c, d in taken):
            continue
        taken.append((a, b))
        starts.append(np.array([g[a], g[b]]))
    return starts[: pc.SCAN_STARTS]


def test_scan_starts_match_a_brute_force_scan() -> None:
    """The scan (which samples the curvature at the points shorter than ``below`` only)
    finds the starts a full brute-force scan finds, for bounds ``below`` from none to all
    of the grid, on legs whose scans have starts and legs whose scans have none."""
    rng = np.random.default_rng(3)
    found = {True: 0, False: 0}
    for _ in range(12):
        a = Pose(*rng.normal(size=2) * 5.0, rng.uniform(-math.pi, math.pi))
        b = Pose(*rng.normal(size=2) * 5.0, rng.uniform(-math.pi, math.pi))
        kappa = 10.0 ** rng.uniform(-1.5, 0.5)
        leg = pc._Leg.from_curve(ph.quintic_hermite(a, b), a, b, kappa)
        lengths = [leg.length_at(u, v) for u in (-3.0, 0.0, 2.0) for v in (-3.0, 0.0, 2.0)]
        for below in (math.inf, max(lengths), float(np.median(lengths)), 0.0):
            got = leg.scan_starts(kappa, below)
            want = _scan_reference(leg, kappa, below)
            assert len(got) == len(want)
            for p, q in zip(got, want, strict=True):
                # Starts are grid points: the same ones exactly (the brute force samples the
                # curvature in scalar arithmetic, the scan in numpy; the same formulas).
                np.testing.assert_array_equal(p, q)
            found[bool(got)] += 1
    assert found[True] > 0 and found[False] > 0


def _distance_form_loops(cp: list[complex]) -> tuple[list[complex], list[float]]:
    """The distance polynomial as the plain double loops the written-out form replaced:
    power coefficients ``f_j = sum_k B2P[j][k] P_k`` (added from ``0j``, in order),
    ``f'_m = (m + 1) f_{m+1}`` and ``poly[i + m] += Re(conj(f_i) f'_m)`` for ``i = 1..5``
    in turn (from 0.0)."""
    f = []
    for j in range(1, 6):
        acc = 0j
        for k in range(j + 1):
            acc = acc + float((-1) ** (j - k) * math.comb(5, j) * math.comb(j, k)) * cp[k]
        f.append(acc)
    df = [fj * k for fj, k in zip(f, (1, 2, 3, 4, 5), strict=True)]
    poly = [0.0] * 10
    for i, fi in enumerate(f, start=1):
        for m, dm in enumerate(df):
            poly[i + m] += (fi.conjugate() * dm).real
    return df, poly


#: A computed root of the degree-9 polynomial is exact to ~1e-12 in ``t`` (simple roots of
#: well-scaled random curves): the derivative there is that times its slope, far below this.
DISTANCE_ROOT_RTOL = 1e-8
#: The polynomial and the Bézier form evaluate one function by different sums: they
#: agree to rounding relative to the size of its terms (|cp|**2 scale, degree 9).
DISTANCE_FORM_RTOL = 1e-11


def test_distance_form_is_the_derivative_of_the_squared_distance() -> None:
    """``distance_form`` plus the centre's terms (:func:`_distance_critical`'s polynomial)
    is ``Re(conj(r - c) r')`` = half the derivative of ``|r - c|**2``, against the Bézier
    curve and its hodograph evaluated independently; the roots it returns are where
    that derivative vanishes, and the loop form gives the same bits (signed zeros too)."""
    rng = np.random.default_rng(11)
    t = np.linspace(0.0, 1.0, 41)
    u = 1.0 - t
    basis = np.stack([math.comb(5, k) * u ** (5 - k) * t**k for k in range(6)], axis=1)
    dbasis = np.stack([math.comb(4, k) * u ** (4 - k) * t**k for k in range(5)], axis=1)
    roots_seen = 0
    for trial in range(200):
        if trial % 10 == 0:
            cp = [complex(*rng.choice([0.0, -0.0, 1.0, -2.0], size=2)) for _ in range(6)]
        else:
            cp = [complex(*v) for v in rng.normal(size=(6, 2)) * 10.0 ** rng.uniform(-2, 2)]
        center = complex(*rng.normal(size=2) * 5.0)
        df, poly = pc.distance_form(cp)
        want_df, want_poly = _distance_form_loops(cp)
        # Bytes, not ==: a -0.0 must stay a -0.0.
        assert np.array(df).tobytes() == np.array(want_df).tobytes()
        assert np.array(poly).tobytes() == np.array(want_poly).tobytes()
        offset = cp[0] - center
        full = list(poly)
        for j, d in enumerate(df):
            full[j] += (offset.conjugate() * d).real
        cpa = np.array(cp)
        r = basis @ cpa - center
        dr = 5.0 * (dbasis @ np.diff(cpa))
        want = (np.conj(r) * dr).real
        got = np.polynomial.polynomial.polyval(t, full)
        scale = float(np.max(np.abs(cpa - center))) ** 2 * 5.0
        np.testing.assert_allclose(got, want, rtol=0.0, atol=DISTANCE_FORM_RTOL * scale * 2**9)
        for root in pc._distance_critical((df, poly), offset):
            roots_seen += 1
            s = 1.0 - root
            b = np.array([math.comb(5, k) * s ** (5 - k) * root**k for k in range(6)])
            db = np.array([math.comb(4, k) * s ** (4 - k) * root**k for k in range(5)])
            value = ((np.conj(b @ cpa - center)) * 5.0 * (db @ np.diff(cpa))).real
            assert abs(value) <= DISTANCE_ROOT_RTOL * scale
    assert roots_seen > 0


def _random_leg_families(rng: np.random.Generator, count: int) -> list[tuple[pc._Leg, float]]:
    """Legs between random poses on every one of their four Hermite branches."""
    out = []
    for _ in range(count):
        kappa = float(rng.uniform(0.05, 0.5))
        a = Pose(0.0, 0.0, float(rng.uniform(-math.pi, math.pi)))
        r = float(rng.uniform(0.2, 4.0)) / kappa
        phi = float(rng.uniform(-math.pi, math.pi))
        b = Pose(r * math.cos(phi), r * math.sin(phi), float(rng.uniform(-math.pi, math.pi)))
        for sol in ph.quintic_hermite_solutions(a, b, (r, r)):
            out.append((pc._Leg.from_curve(sol, a, b, kappa), kappa))
    return out


def test_flyable_floor_bounds_every_flyable_curve() -> None:
    """:meth:`_Leg.flyable_floor` is a lower bound on the length of every curve of the
    family within the curvature bound (checked on dense samples: the tangent turns by
    ``rotation`` modulo 4 pi, and a flyable curve is at least as long as the floor)."""
    rng = np.random.default_rng(2024)
    t = np.linspace(0.0, 1.0, 2001)
    grid = np.linspace(-2.5, 1.5, 9)
    flyable = 0
    for leg, kappa in _random_leg_families(rng, 40):
        for x in np.stack(np.meshgrid(grid, grid), axis=-1).reshape(-1, 2):
            curve = leg.curve(x)
            w0, w1, w2 = curve.preimage
            u = 1.0 - t
            w = u * u * w0 + 2.0 * u * t * w1 + t * t * w2
            if np.min(np.abs(w)) < 1e-9 * np.max(np.abs(w)):
                continue  # a stop: no tangent, never flyable
            turning = 2.0 * np.sum(np.angle(w[1:] / w[:-1]))
            turns = (turning - leg.rotation) / (4.0 * math.pi)
            turns_other = (turning + leg.rotation) / (4.0 * math.pi)
            assert min(abs(turns - round(turns)), abs(turns_other - round(turns_other))) < 1e-6
            assert abs(turning) >= leg.rotation - 1e-9
            if np.max(np.abs(curve.curvature_at(t))) <= kappa:
                # The turning bound is the one that can cut: count where it binds.
                flyable += leg.rotation / kappa > leg.chord
                assert curve.length >= leg.flyable_floor(kappa) * (1.0 - 1e-12)
    assert flyable >= 5


def test_scalar_stretch_floor_prunes_only_empty_scans() -> None:
    """The flyable floor in :func:`_scalar_stretch` only skips scans that find nothing:
    the same steps, bit for bit, as the scan without it, on random legs of every branch,
    every direction and lengths to reach on both sides of the floor."""
    rng = np.random.default_rng(77)
    pruned = 0
    compared = 0
    for leg, kappa in _random_leg_families(rng, 12):
        x = np.array([[float(rng.uniform(-1.5, 1.5)), float(rng.uniform(-1.5, 1.5))]])
        floor = leg.flyable_floor(kappa)
        for need in (0.5 * floor, 0.999 * floor, 1.01 * floor, 1.5 * floor, 3.0 * floor):
            for direction in range(len(pc._DIRECTIONS)):
                got = pc._scalar_stretch([leg], x, [0], direction, need, kappa, [])
                saved = pc.FLOOR_RTOL
                try:
                    pc.FLOOR_RTOL = math.inf  # a floor of -inf: no pruning
                    ref = pc._scalar_stretch([leg], x, [0], direction, need, kappa, [])
                finally:
                    pc.FLOOR_RTOL = saved
                assert [(s.cost, s.x.tobytes(), s.how) for s in got] == [
                    (s.cost, s.x.tobytes(), s.how) for s in ref
                ]
                compared += 1
                pruned += need < floor
    assert pruned > 100 and compared > 400


def test_plain_stall_stops_only_a_stuck_run() -> None:
    """The plain-run stop rule: a run stuck at one large violation stops after
    ``STALL_ITERATIONS`` iterations; a converging run (violations swinging, dipping near
    zero), a slowly shrinking violation, and a stuck run that is nearly feasible do not."""
    stuck = pc._PlainStall()
    history = [5.0, 3.0, 1.2] + [1.076376 + 1e-7 * k for k in range(30)]
    stops = [stuck.stalled(v) for v in history]
    assert stops.index(True) == 3 + pc.STALL_ITERATIONS
    for values in (
        [10.0 ** -(k % 7) for k in range(60)],  # converging: dips near zero
        [1.0 * 0.99**k for k in range(60)],  # 1% less each iteration: progress
        [5e-3] * 60,  # stuck but within the violation the polish may still repair
    ):
        rule = pc._PlainStall()
        assert not any(rule.stalled(v) for v in values)


def test_scalar_stretches_batched_are_each_direction_alone() -> None:
    """:func:`_scalar_stretches` evaluates every direction's scan lines as one array: the
    steps, bit for bit, of each direction scanned alone, on random chains of one to three
    legs (every leg and all of them), with and without circles across them, and lengths
    to reach on both sides of the current one."""
    rng = np.random.default_rng(314)
    compared = 0
    found = 0
    for _ in range(25):
        kappa = float(rng.uniform(0.05, 0.5))
        poses = [Pose(0.0, 0.0, float(rng.uniform(-math.pi, math.pi)))]
        for _ in range(int(rng.integers(1, 4))):
            r = float(rng.uniform(0.3, 4.0)) / kappa
            phi = float(rng.uniform(-math.pi, math.pi))
            p = poses[-1]
            heading = float(rng.uniform(-math.pi, math.pi))
            poses.append(Pose(p.x + r * math.cos(phi), p.y + r * math.sin(phi), heading))
        curves = [ph.quintic_hermite(a, b) for a, b in zip(poses[:-1], poses[1:], strict=True)]
        legs, x = pc._legs_from(curves, poses, kappa)
        x = np.clip(x + rng.normal(scale=0.5, size=x.shape), pc._LOG_MIN, pc._LOG_MAX)
        circles = []
        for c in curves:
            mid = c.point([0.5])[0]
            center = complex(mid[0] + rng.normal(), mid[1] + rng.normal())
            circles.append((center, 0.3 * float(rng.uniform(0.1, 1.0)) / kappa))
        families = [list(range(len(legs)))] + [[i] for i in range(len(legs))]
        for indices in families:
            now = sum(legs[i].length_at(*x[i]) for i in indices)
            for factor in (0.9, 0.99, 1.01, 1.1, 1.5):
                for circ in ([], circles):
                    every = range(len(pc._DIRECTIONS))
                    batch = pc._scalar_stretches(legs, x, indices, every, factor * now, kappa, circ)
                    for d in every:
                        alone = pc._scalar_stretches(
                            legs, x, indices, [d], factor * now, kappa, circ
                        )
                        assert [(s.cost, s.x.tobytes(), s.how) for s in batch[d]] == [
                            (s.cost, s.x.tobytes(), s.how) for s in alone[0]
                        ]
                        compared += 1
                        found += bool(alone[0])
    assert compared > 2000 and found > 50


#: The coupled NLP stops at ``NLP_FTOL`` on an objective of the order of the number of legs
#: (lengths over chords): its optimum is within a few 1e-10 of the legs' own where both are
#: the same optimum; 1e-9 is the project's accuracy.
OPTIMUM_RTOL = 1e-9


def test_continuous_chain_no_longer_than_continuous_legs_alone() -> None:
    """Where the legs' own shortest flyable curves already join curvature-continuously
    (poses on a circle, tangent headings: every leg is the same curve turned, symmetric
    end for end, so its end curvatures agree), the coupled result, found without solving
    the legs alone, is flyable, continuous and no longer than those legs (each solved
    independently as a one-leg chain)."""
    checked = 0
    for kappa in (0.1, 0.3):
        for radius in (1.5, 3.0):
            for step in (0.5, 1.0, 1.6, 2.2):
                for n in (2, 3):
                    r = radius / kappa
                    poses = [
                        Pose(r * math.sin(k * step), r * (1.0 - math.cos(k * step)), k * step)
                        for k in range(n + 1)
                    ]
                    alone = [pc.continuous_chain(poses[i : i + 2], kappa) for i in range(n)]
                    assert all(a.ok for a in alone)
                    ends = [
                        (
                            float(a.legs[0].curvature_at(0.0)[0]),
                            float(a.legs[0].curvature_at(1.0)[0]),
                        )
                        for a in alone
                    ]
                    gaps = [abs(e[1] - f[0]) for e, f in zip(ends[:-1], ends[1:], strict=True)]
                    assert max(gaps) <= pc.CONTINUITY_RTOL * kappa  # the case the test is for
                    chain = pc.continuous_chain(poses, kappa)
                    assert chain.ok
                    assert_passes_through(chain, poses)
                    assert_continuous(chain)
                    assert_flyable(chain, kappa)
                    total = math.fsum(a.length for a in alone)
                    assert chain.length <= total * (1.0 + OPTIMUM_RTOL)
                    checked += 1
    assert checked == 32


# --------------------------------------------------------------------------------------
# the flyable-length ceiling of a stretch

#: Dense reference grid of log speeds per axis and parameters per curve for the ceiling's
#: tests: an independent brute force (curvature sampled, then confirmed exactly).
CEILING_REF_GRID = 120
CEILING_REF_T = 257


def _random_leg(rng: np.random.Generator) -> tuple[pc._Leg, float]:
    kappa = float(rng.uniform(0.05, 0.5))
    a = Pose(0.0, 0.0, float(rng.uniform(-math.pi, math.pi)))
    d = float(rng.uniform(0.2, 6.0)) / kappa
    phi = float(rng.uniform(-math.pi, math.pi))
    b = Pose(d * math.cos(phi), d * math.sin(phi), float(rng.uniform(-math.pi, math.pi)))
    sol = ph.quintic_hermite_solutions(a, b, (d, d))[int(rng.integers(4))]
    return pc._Leg.from_curve(sol, a, b, kappa), kappa


def _flyable_lengths(leg: pc._Leg, kappa: float, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Lengths of the grid's curves over ``[lo, hi]`` (log speeds) that are flyable: |kappa|
    sampled densely, those within 1% of the bound then checked exactly."""
    g0 = np.linspace(lo[0], hi[0], CEILING_REF_GRID)
    g1 = np.linspace(lo[1], hi[1], CEILING_REF_GRID)
    x0, x1 = (v.ravel() for v in np.meshgrid(g0, g1, indexing="ij"))
    w0, w1, w2 = leg.preimages(x0, x1)
    t = np.linspace(0.0, 1.0, CEILING_REF_T)[:, None]
    u = 1.0 - t
    w = u * u * w0 + 2.0 * u * t * w1 + t * t * w2
    dw = -2.0 * u * w0 + 2.0 * (u - t) * w1 + 2.0 * t * w2
    with np.errstate(divide="ignore", invalid="ignore"):
        sampled = np.abs(2.0 * (np.conj(w) * dw).imag / np.abs(w) ** 4).max(axis=0)
    keep = np.flatnonzero(np.isfinite(sampled) & (sampled <= 1.01 * kappa))
    exact = [i for i in keep if leg.curve(np.array([x0[i], x1[i]])).max_curvature <= kappa]
    return leg.lengths(x0[exact], x1[exact])


def test_cell_bounds_hold_for_every_sampled_curve_of_random_cells() -> None:
    # Every curve sampled in a cell is no longer than the cell's bound, and none of a cell
    # ruled unflyable is flyable (exact curvature).
    rng = np.random.default_rng(11)
    checked = unflyable_seen = 0
    for _ in range(60):
        leg, kappa = _random_leg(rng)
        width = float(rng.choice([2.0, 0.5, 0.05]))
        lo = rng.uniform(pc._LOG_MIN, pc._LOG_MAX - width, size=(8, 2))
        li = np.zeros(8, dtype=int)
        w = np.full(8, width)
        upper, unflyable, _, _ = pc._cell_bounds([leg], li, lo[:, 0], lo[:, 1], w, w, kappa)
        for c in range(8):
            pts = lo[c] + width * rng.uniform(0.0, 1.0, size=(40, 2))
            pts = np.vstack([pts, lo[c], lo[c] + width, lo[c] + [0.0, width]])
            lengths = leg.lengths(pts[:, 0], pts[:, 1])
            assert np.all(lengths <= upper[c]), (lengths.max(), upper[c])
            if unflyable[c]:
                unflyable_seen += 1
                for p in pts:
                    assert leg.curve(p).max_curvature > kappa
            checked += 1
    assert checked == 480
    assert 0 < unflyable_seen < checked  # both kinds of cell are met


def test_ceilings_never_below_a_flyable_curve_on_random_legs() -> None:
    # Against a dense grid: asked for a target just above the grid's longest flyable
    # length, the ceiling, when it is proved, is at least every flyable length found (and
    # it is proved on most legs: it prunes).
    rng = np.random.default_rng(5)
    proved = trials = 0
    while trials < 40:
        leg, kappa = _random_leg(rng)
        x = np.array([[float(rng.uniform(pc._LOG_MIN, pc._LOG_MAX))] * 2])
        lo, hi = np.minimum(pc._LOG_MIN, x[0]), np.maximum(pc._LOG_MAX, x[0])
        lengths = _flyable_lengths(leg, kappa, lo, hi)
        if lengths.size == 0:
            continue
        trials += 1
        best = float(lengths.max())
        for factor in (1.02, 1.2):
            ceiling = pc._ceilings([leg], x, kappa, factor * best)
            if ceiling is not None:
                assert ceiling[0] >= best, (ceiling[0], best)
                assert ceiling[0] < factor * best
                proved += 1
    assert proved >= 40  # of 80 asks


def test_ceilings_prove_several_legs_and_stop_when_reached() -> None:
    # A continuous chain: twice its length is far beyond what its legs can fly, proved;
    # its own length is reached (no proof).
    chain = pc.continuous_chain(MULTI_POSES, 0.2)
    legs, x = pc._legs_of(chain, 0.2)
    ceiling = pc._ceilings(legs, x, 0.2, 2.0 * chain.length)
    assert ceiling is not None and sum(ceiling) < 2.0 * chain.length
    for leg, xi, top in zip(legs, x, ceiling, strict=True):
        assert top >= leg.length_at(*xi)  # each leg's own (flyable) curve
    assert pc._ceilings(legs, x, 0.2, chain.length) is None


@pytest.mark.parametrize("factor", [1.5, 2.0])
def test_a_stretch_past_the_ceilings_ends_as_without_them(
    monkeypatch: pytest.MonkeyPatch, factor: float
) -> None:
    # A pruned stretch fails, as the unpruned one does, with the same best attempt (the
    # reach): only the searches that cannot succeed are skipped.
    kappa, r = 0.08, 1.0
    for chain, obstacles in (
        (pc.continuous_chain(list(S_CURVE), kappa), S_CURVE_OBSTACLES),
        (pc.continuous_chain(MULTI_POSES, 0.2), ()),
    ):
        k = kappa if obstacles else 0.2
        target = factor * chain.length
        legs, x = pc._legs_of(chain, k)
        assert pc._ceilings(legs, x, k, target) is not None  # pruned
        pruned = pc.stretch_by_speeds(chain, target, k, obstacles, r)
        with monkeypatch.context() as m:
            m.setattr(pc, "_ceilings", lambda *args: None)
            full = pc.stretch_by_speeds(chain, target, k, obstacles, r)
        assert not pruned.ok and not full.ok
        assert pruned.speeds == full.speeds


#: Speeds through ``exp(log(v))`` come back to a few ulps.
LOG_ROUND_TRIP_RTOL = 1e-14
#: The reason prints the ceiling to 9 significant digits.
CEILING_PRINT_RTOL = 1e-8


def test_an_out_of_reach_stretch_quotes_its_certified_ceiling() -> None:
    """The reason of a stretch the ceilings prove out of reach quotes their sum: below the
    target, and no shorter than the best attempt or any flyable curve of a speed grid."""
    import re

    kappa, r = 0.08, 1.0
    chain = pc.continuous_chain(list(S_CURVE), kappa)
    target = 2.0 * chain.length
    out = pc.stretch_by_speeds(chain, target, kappa, S_CURVE_OBSTACLES, r)
    assert not out.ok
    found = re.search(r"more than ([0-9.e+-]+) flyable \(a certified upper bound\)", out.reason)
    assert found, out.reason
    ceiling = float(found.group(1))
    assert out.length <= ceiling * (1.0 + CEILING_PRINT_RTOL) and ceiling < target
    legs, x = pc._legs_of(chain, kappa)
    # The ceiling holds over the speed box (widened to the current speeds).
    lo = np.minimum(pc._LOG_MIN, x[0])
    hi = np.maximum(pc._LOG_MAX, x[0])
    for y0 in np.linspace(lo[0], hi[0], 31):
        for y1 in np.linspace(lo[1], hi[1], 31):
            c = legs[0].curve(np.array([y0, y1]))
            if c.max_curvature <= kappa:
                assert c.length <= ceiling * (1.0 + CEILING_PRINT_RTOL)


def test_a_stretch_without_best_attempt_fails_and_succeeds_as_with_it() -> None:
    # ``best_attempt=False`` skips the reach only where the ceilings prove the target out
    # of reach: on random targets (certified or not, continuous chains and leg-by-leg
    # ones) ``ok`` is the same as the full computation's, and so is every result but the
    # best attempt of a certified failure, which is the input itself.
    rng = np.random.default_rng(7)
    kappa, r = 0.08, 1.0
    cases = [
        (pc.continuous_chain(list(S_CURVE), kappa), S_CURVE_OBSTACLES, kappa),
        (pc.continuous_chain(MULTI_POSES, 0.2), (), 0.2),
        (pc.initial_chain(MULTI_POSES, 0.2), (), 0.2),
    ]
    certified = 0
    for chain, obstacles, k in cases:
        legs, x = pc._legs_of(chain, k)
        for factor in (1.02, *rng.uniform(1.05, 2.5, size=3)):
            target = float(factor) * chain.length
            ceilings = pc._ceilings(legs, x, k, target)
            short = ceilings is not None and sum(ceilings) < target * (1.0 - pc.LENGTH_RTOL)
            full = pc.stretch_by_speeds(chain, target, k, obstacles, r)
            pruned = pc.stretch_by_speeds(chain, target, k, obstacles, r, best_attempt=False)
            assert pruned.ok == full.ok
            if short and not full.ok:
                certified += 1
                # The input, to the rounding of its speeds' log round trip.
                np.testing.assert_allclose(
                    pruned.speeds, chain.speeds, rtol=LOG_ROUND_TRIP_RTOL, atol=0.0
                )
            else:
                assert pruned.speeds == full.speeds
    assert certified >= 3  # the rule did prune


#: The module's short elastic window, read before the test sets it to the long one.
SHORT_WINDOW = pc.ELASTIC_STALL_ITERATIONS


def test_short_elastic_window_only_stops_runs_that_fail(monkeypatch: pytest.MonkeyPatch) -> None:
    # ELASTIC_STALL_ITERATIONS's claim, against the long window (the unpruned runs): on the
    # built-in PH plans every elastic run that stalls that long while its slack is above
    # SLACK_TOL still ends above SLACK_TOL when left to run on.
    from planner.heuristics import cooperative as co

    monkeypatch.setattr(pc, "ELASTIC_STALL_ITERATIONS", pc.STALL_ITERATIONS)
    histories: list[list[tuple[float, float]]] = []
    stalled = pc._Stall.stalled

    def record(self: pc._Stall, slack: float, objective: float) -> bool:
        # Patient runs (warm starts) never use the short window: the claim is not theirs.
        if not self.history and not self.patient:
            histories.append(self.history)
        return stalled(self, slack, objective)

    monkeypatch.setattr(pc._Stall, "stalled", record)
    for name in ("two_uav_polygons", "two_uav_ph", "five_uav_ellipses"):
        scenario = load_builtin(name)
        for method in (co.waypoint_method, co.curvature_method):
            method(scenario, "ph")
    window = SHORT_WINDOW
    stopped = 0
    for h in histories:
        for k in range(window, len(h)):
            (z0, f0), (z1, f1) = h[k - window], h[k]
            if (
                z1 > pc.SLACK_TOL
                and z0 - z1 <= pc.STALL_SLACK
                and f0 - f1 <= pc.STALL_RTOL * abs(f0)
            ):
                stopped += 1
                assert h[-1][0] > pc.SLACK_TOL, (k, len(h), z1, h[-1][0])
                break
    assert stopped >= 10  # the short window does stop runs on these plans


@pytest.mark.parametrize("factor", [1.001, 1.005, 1.02])
def test_a_stretch_met_by_its_first_scan_never_bounds_its_ceilings(
    monkeypatch: pytest.MonkeyPatch, factor: float
) -> None:
    # The ceilings are asked for only once the first direction's scans have failed: a
    # stretch they meet costs no branch and bound, and its result is the one without any
    # pruning (the ceilings could only skip scans that find nothing).
    kappa, r = 0.08, 1.0
    chain = pc.continuous_chain(list(S_CURVE), kappa)
    target = factor * chain.length
    calls: list[int] = []
    original = pc._ceilings

    def counted(*args):
        calls.append(1)
        return original(*args)

    with monkeypatch.context() as m:
        m.setattr(pc, "_ceilings", counted)
        out = pc.stretch_by_speeds(chain, target, kappa, S_CURVE_OBSTACLES, r)
    with monkeypatch.context() as m:
        m.setattr(pc, "_ceilings", lambda *args: None)
        unpruned = pc.stretch_by_speeds(chain, target, kappa, S_CURVE_OBSTACLES, r)
    assert out.ok, out.reason
    assert abs(out.length - target) <= LENGTH_RTOL * target
    assert calls == []
    assert out.speeds == unpruned.speeds
