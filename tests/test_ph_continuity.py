"""PH_CONTINUITY_RULE: the PH heuristics' plans are curvature-continuous (G2) end to end,
or infeasible with a reason saying which UAV has no curvature-continuous path.

The joints' curvatures are computed here from each PH quintic's preimage (the hodograph
``r'(t) = w(t)**2``, ``w`` quadratic in Bernstein form): ``kappa = 2 Im(conj(w) w') / |w|**4``,
independent of the curves' own curvature code.
"""

from __future__ import annotations

import numpy as np
import pytest

from planner.curves import ph
from planner.curves.path import flatten
from planner.geometry import Pose
from planner.heuristics import cooperative, ph_chain
from planner.plan import Status
from planner.safety import ViolationKind, verify
from planner.scenario import load_builtin

#: A joint is G2 when its curvatures agree to this times kappa_max: the project's accuracy
#: for every equality (ph_chain.CONTINUITY_RTOL), a thousand times below the verifier's
#: CURVATURE_JUMP_TOLERANCE.
JOINT_RTOL = 1e-9


def end_curvatures(c: ph.PHQuintic) -> tuple[float, float]:
    """(kappa(0), kappa(1)) from the preimage ``w0, w1, w2`` (hodograph ``w**2``)."""
    w0, w1, w2 = c.w0, c.w1, c.w2

    def kappa(w: complex, dw: complex) -> float:
        return 2.0 * (w.conjugate() * dw).imag / abs(w) ** 4

    return kappa(w0, 2.0 * (w1 - w0)), kappa(w2, 2.0 * (w2 - w1))


def joint_jumps(path) -> list[float]:
    pieces = list(flatten(path))
    assert all(isinstance(p, ph.PHQuintic) for p in pieces)
    ends = [end_curvatures(p) for p in pieces]
    return [abs(a[1] - b[0]) for a, b in zip(ends[:-1], ends[1:], strict=True)]


def test_the_preimage_curvature_agrees_with_dense_sampling() -> None:
    # The reference itself against finite differences of the sampled heading.
    c = ph.quintic_hermite(Pose(0.0, 0.0, 0.3), Pose(6.0, 2.0, -0.5), (4.0, 9.0))
    k0, k1 = end_curvatures(c)
    h = 1e-6 * c.length
    th = np.asarray(c.poses([0.0, h, c.length - h, c.length]), dtype=float)[:, 2]
    assert k0 == pytest.approx((th[1] - th[0]) / h, rel=1e-4)
    assert k1 == pytest.approx((th[3] - th[2]) / h, rel=1e-4)


def test_the_repaired_and_stretched_ph_tracks_are_g2(monkeypatch) -> None:
    sc = load_builtin("two_uav_ph")
    safe: list = []
    stretched: list = []
    make_safe, stretch_once = cooperative._make_safe, cooperative._stretch_once

    def spy_safe(uav_id, track, cfg, rnd, **kw):
        res = make_safe(uav_id, track, cfg, rnd, **kw)
        safe.append((uav_id, res))
        return res

    def spy_stretch(uav_id, track, target, cfg, rnd, frozen=frozenset()):
        out = stretch_once(uav_id, track, target, cfg, rnd, frozen)
        stretched.append((uav_id, target, out))
        return out

    monkeypatch.setattr(cooperative, "_make_safe", spy_safe)
    monkeypatch.setattr(cooperative, "_stretch_once", spy_stretch)
    plan = cooperative.waypoint_method(sc, "ph")
    assert plan.status is Status.UNVERIFIED, plan.reason
    kappa = {u.id: u.kappa_max for u in sc.uavs}
    # Every safe track the loop accepted, and every stretch it accepted, is G2 and flyable
    # (the stretches exact to the target).
    assert any(res.cleared and res.track.added for _, res in safe)  # a repair happened
    for u, res in safe:
        if res.cleared:
            assert max(joint_jumps(res.track.path), default=0.0) <= JOINT_RTOL * kappa[u], u
    assert stretched
    for u, target, (track, _, failure) in stretched:
        if not failure:
            assert max(joint_jumps(track.path), default=0.0) <= JOINT_RTOL * kappa[u], u
            assert abs(track.path.length - target) <= 1e-9 * target
    for u, path in plan.paths.items():
        jumps = joint_jumps(path)
        assert max(jumps, default=0.0) <= JOINT_RTOL * kappa[u], (u, jumps)
        assert max(float(p.max_curvature) for p in flatten(path)) <= kappa[u] * (1 + 1e-9)
    assert verify(sc, plan).feasible
    assert plan.options["ph_continuity_rule"] == cooperative.PH_CONTINUITY_RULE


@pytest.mark.parametrize("method", ["waypoint", "curvature"])
def test_a_ph_plan_without_a_g2_path_is_infeasible_and_says_why(method) -> None:
    # two_uav_polygons: the waypoint repair's waypoint next to UAV1's start (or the
    # stretch) leaves no curvature-continuous path on the PH legs' branches; before
    # PH_CONTINUITY_RULE the loop passed a path with jumps of 1.9 kappa_max as a success.
    sc = load_builtin("two_uav_polygons")
    plan = cooperative.cooperative_plan(sc, "ph", repair=method)
    judged = verify(sc, plan)
    kinds = {v.kind for v in judged.violations}
    if plan.status is Status.UNVERIFIED:
        assert judged.feasible, judged.violations
    else:
        assert plan.status is Status.INFEASIBLE
        assert "curvature-continuous" in plan.reason or "stretched" in plan.reason
        assert not judged.feasible
        assert kinds  # the verifier finds what the method could not meet
    # Never a success the verifier rejects for a jump.
    assert plan.status is not Status.UNVERIFIED or ViolationKind.CONTINUITY not in kinds


def test_ph_continuous_detects_a_jump_and_accepts_a_g2_chain() -> None:
    poses = (Pose(0.0, 0.0, 0.0), Pose(10.0, 3.0, 0.6), Pose(20.0, 2.0, -0.2))
    kappa = 0.3
    legs = tuple(ph.quintic_hermite(a, b) for a, b in zip(poses[:-1], poses[1:], strict=True))
    jump = joint_jumps(cooperative._chain(legs))[0]
    tangent_only = cooperative._Track(poses, legs, cooperative._chain(legs))
    assert jump > JOINT_RTOL * kappa
    assert not cooperative._ph_continuous(tangent_only, kappa)
    g2 = ph_chain.continuous_chain(poses, kappa)
    assert g2.ok
    track = cooperative._Track(poses, tuple(g2.path.segments), g2.path, chain=g2)
    assert max(joint_jumps(g2.path)) <= JOINT_RTOL * kappa
    assert cooperative._ph_continuous(track, kappa)


def test_continuous_chain_warm_start_keeps_g2_and_checks_its_input() -> None:
    poses = (Pose(0.0, 0.0, 0.0), Pose(10.0, 3.0, 0.6), Pose(20.0, 2.0, -0.2))
    kappa = 0.3
    legs = [ph.quintic_hermite(a, b) for a, b in zip(poses[:-1], poses[1:], strict=True)]
    warm = ph_chain.continuous_chain(poses, kappa, start=legs)
    assert warm.ok and max(joint_jumps(warm.path)) <= JOINT_RTOL * kappa
    with pytest.raises(ValueError, match="start"):
        ph_chain.continuous_chain(poses, kappa, start=legs[:1])
    with pytest.raises(ValueError, match="start"):
        ph_chain.continuous_chain(poses, kappa, start=legs[::-1])
