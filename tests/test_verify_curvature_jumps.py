"""verify: plans of the curvature-continuous families (clothoid, PH) must not jump in curvature.

DESIGN.md, "The problem": a path is flyable when it is tangent-continuous (Dubins) or
curvature-continuous (clothoid, PH) with |kappa| <= kappa_max.  The references here are the
pieces' own end curvatures, computed independently of the verifier (closed forms of the PH
quintic's hodograph), and a chain made curvature-continuous by ph_chain.continuous_chain.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner import safety
from planner.curves import clothoid, dubins, ph
from planner.curves.path import Chain
from planner.geometry import Pose
from planner.heuristics import ph_chain
from planner.plan import Plan
from planner.report import ViolationKind
from planner.scenario import UAV, Scenario, Waypoint

KAPPA = 0.2
POSES = (Pose(0.0, 0.0, 0.0), Pose(12.0, 4.0, 0.6), Pose(22.0, 12.0, 0.2))


def _plan(path, family: str) -> tuple[Scenario, Plan]:
    wps = tuple(Waypoint(p.x, p.y, p.heading) for p in POSES)
    sc = Scenario("jumps", (UAV("U", wps, 1.0, KAPPA, 0.5),), ())
    return sc, Plan.for_scenario(sc, family, "test", {"U": path})


def _end_curvature(q: ph.PHQuintic, t: float) -> float:
    """Signed curvature from the hodograph r' = w^2 (independent of PHQuintic.curvature)."""
    w0, w1, w2 = q.w0, q.w1, q.w2
    w = w0 * (1 - t) ** 2 + 2 * w1 * (1 - t) * t + w2 * t**2
    dw = 2 * ((w1 - w0) * (1 - t) + (w2 - w1) * t)
    return 2.0 * (w.conjugate() * dw).imag / abs(w) ** 4


def test_a_ph_joint_with_a_curvature_jump_is_a_continuity_violation():
    legs = tuple(ph.quintic_hermite(a, b) for a, b in zip(POSES[:-1], POSES[1:], strict=True))
    jump = abs(_end_curvature(legs[1], 0.0) - _end_curvature(legs[0], 1.0))
    assert jump > 10 * safety.CURVATURE_JUMP_TOLERANCE * KAPPA  # the case is a real jump
    sc, plan = _plan(Chain(legs), "ph")
    report = safety.verify(sc, plan)
    found = [v for v in report.violations if v.kind == ViolationKind.CONTINUITY]
    assert len(found) == 1 and not report.feasible
    v = found[0]
    assert v.s == pytest.approx(float(legs[0].length), rel=1e-12)
    assert v.amount == pytest.approx(jump / KAPPA, rel=1e-9)
    assert v.where == pytest.approx((POSES[1].x, POSES[1].y), abs=1e-9)
    assert "curvature" in v.detail
    # The same path in a plan of the Dubins family is held to tangent continuity only.
    sc, plan = _plan(Chain(legs), "dubins")
    assert not [v for v in safety.verify(sc, plan).violations if v.kind == ViolationKind.CONTINUITY]


def test_a_curvature_continuous_ph_chain_passes():
    chain = ph_chain.continuous_chain(POSES, KAPPA)
    assert chain.continuous(KAPPA) and chain.max_curvature_ratio <= 1.0
    legs = chain.path.segments
    assert abs(_end_curvature(legs[1], 0.0) - _end_curvature(legs[0], 1.0)) < 1e-9 * KAPPA
    sc, plan = _plan(chain.path, "ph")
    report = safety.verify(sc, plan)
    assert not [v for v in report.violations if v.kind == ViolationKind.CONTINUITY]


def test_clothoid_paths_are_curvature_continuous_and_dubins_joints_are_allowed_to_jump():
    k, sigma = KAPPA, KAPPA * KAPPA
    legs = tuple(
        clothoid.cc_path(a, b, k, sigma) for a, b in zip(POSES[:-1], POSES[1:], strict=True)
    )
    sc, plan = _plan(Chain(legs), "clothoid")
    assert safety.verify(sc, plan).feasible
    # A Dubins path jumps from a line's 0 to an arc's 1/r: fine for its family only.
    legs = tuple(dubins.shortest(a, b, 1.0 / k) for a, b in zip(POSES[:-1], POSES[1:], strict=True))
    sc, plan = _plan(Chain(legs), "dubins")
    assert safety.verify(sc, plan).feasible
    sc, plan = _plan(Chain(legs), "clothoid")
    report = safety.verify(sc, plan)
    jumps = [v for v in report.violations if v.kind == ViolationKind.CONTINUITY]
    assert jumps and all(math.isclose(v.amount, 1.0, rel_tol=1e-9) for v in jumps)


def test_the_tolerance_separates_rounding_from_a_jump():
    # Two quintics whose joint curvatures differ by less than the tolerance pass; the
    # chain's own joints are polished to ~1e-16 of kappa_max, far below it.
    chain = ph_chain.continuous_chain(POSES, KAPPA)
    gaps = [
        abs(_end_curvature(b, 0.0) - _end_curvature(a, 1.0))
        for a, b in zip(chain.path.segments[:-1], chain.path.segments[1:], strict=True)
    ]
    assert max(gaps) < 1e-3 * safety.CURVATURE_JUMP_TOLERANCE * KAPPA
    assert np.isfinite(safety.CURVATURE_JUMP_TOLERANCE)
