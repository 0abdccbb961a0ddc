"""The exact checks behind PH_G2_DETOUR_RULE and PH_G2_GUIDE_RULE reject what they claim to
reject, and the shortcuts of the clothoid speed-ups keep their contracts at their edges.

Each test builds a candidate that fails exactly one check (a follower beyond kappa_max, a
curvature jump at a joint, a guide part longer than a quarter turn, a piece start within the
verifier's tolerance band) and measures it independently: curvature from the hodograph
``r' = w**2``, ``r'' = 2 w w'`` of the preimage's Bernstein form written out here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from one_uav_config import one_ph_uav_config

from planner.curves import clothoid, ph
from planner.curves.path import Arc, Chain, Line
from planner.geometry import Circle, Pose
from planner.heuristics import conflicts, cooperative, stretch
from planner.safety import CLEARANCE_TOLERANCE, obstacle_conflicts

KAPPA = 0.5
#: Dense samples per quintic for measured curvature.
SAMPLES = 2001


def _kappa(c: ph.PHQuintic, t: np.ndarray) -> np.ndarray:
    u = 1.0 - t
    w = c.w0 * u * u + 2.0 * c.w1 * u * t + c.w2 * t * t
    dw = 2.0 * ((c.w1 - c.w0) * u + (c.w2 - c.w1) * t)
    d1, d2 = w * w, 2.0 * w * dw
    return (np.conj(d1) * d2).imag / np.abs(d1) ** 3


def _turning(c: ph.PHQuintic) -> float:
    """Total turning of a quintic: the integral of kappa |r'| dt (dense trapezoid)."""
    t = np.linspace(0.0, 1.0, 20001)
    u = 1.0 - t
    w = c.w0 * u * u + 2.0 * c.w1 * u * t + c.w2 * t * t
    return float(np.trapezoid(_kappa(c, t) * np.abs(w) ** 2, t))


# ----------------------------------------------------------------- G2 detour's acceptance


def _split(k_joint: float) -> tuple[Pose, Pose, Pose, stretch._G2Leg, stretch._G2Leg]:
    """Two G2 quintics a -> p -> b; the first ends at curvature ``k_joint`` at p, the second
    starts at 0 there (a jump of ``k_joint``)."""
    a, p, b = Pose(0.0, 0.0, 0.0), Pose(10.0, 1.0, 0.2), Pose(20.0, 0.0, -0.2)
    q1 = stretch._g2_quintic(a, p, 0.0, k_joint, 10.0, 0.2, KAPPA)
    q2 = stretch._g2_quintic(p, b, 0.0, 0.0, 10.0, -0.4, KAPPA)
    assert q1 is not None and q2 is not None
    legs = [
        stretch._G2Leg((q,), (s, e), float(q.length), float(q.length))
        for q, s, e in ((q1, a, p), (q2, p, b))
    ]
    return a, p, b, legs[0], legs[1]


def _accept(fam: stretch._G2Detour, p: Pose, one, two) -> stretch.Stretch | None:  # noqa: ANN001
    target = float(one.length + two.length)
    anchor = np.array([p.x, p.y, p.heading])
    return stretch._g2_accept(fam, 0, (p, (one, two)), target, "U", 1, anchor, 1.0, 0.0, 0.5)


def test_g2_accept_takes_a_flyable_continuous_detour() -> None:
    a, p, b, one, two = _split(0.0)
    fam = stretch._G2Detour((a, b), (ph.quintic_hermite(a, b),), KAPPA, (), 0.0)
    st = _accept(fam, p, one, two)
    assert st is not None and st.exact and st.added[0].pose == p


def test_g2_accept_rejects_a_curvature_jump() -> None:
    jump = 0.05 * KAPPA
    a, p, b, one, two = _split(jump)
    # Independently: the joint does jump by that much, and both quintics are flyable.
    t = np.linspace(0.0, 1.0, SAMPLES)
    ka, kb = _kappa(one.curves[0], np.array([1.0]))[0], _kappa(two.curves[0], np.array([0.0]))[0]
    assert abs(abs(ka - kb) - jump) <= 1e-9
    assert max(np.max(np.abs(_kappa(c, t))) for c in (one.curves[0], two.curves[0])) < KAPPA
    fam = stretch._G2Detour((a, b), (ph.quintic_hermite(a, b),), KAPPA, (), 0.0)
    assert _accept(fam, p, one, two) is None


def test_g2_accept_rejects_a_peak_beyond_kappa_max() -> None:
    a, p, b, one, two = _split(0.0)
    t = np.linspace(0.0, 1.0, SAMPLES)
    peak = max(np.max(np.abs(_kappa(c, t))) for c in (one.curves[0], two.curves[0]))
    # The same candidate for a UAV whose bound is just below its measured peak.
    low = 0.99 * peak
    fam = stretch._G2Detour((a, b), (ph.quintic_hermite(a, b),), low, (), 0.0)
    assert _accept(fam, p, one, two) is None


def test_g2_joint_gap_is_the_measured_jump() -> None:
    rng = np.random.default_rng(4)
    for _ in range(50):
        k1, k2 = rng.uniform(-0.3, 0.3, 2)
        a, p, b = Pose(0.0, 0.0, 0.0), Pose(10.0, 1.0, 0.2), Pose(20.0, 0.0, -0.2)
        q1 = stretch._g2_quintic(a, p, 0.0, float(k1), 10.0, 0.2, KAPPA)
        q2 = stretch._g2_quintic(p, b, float(k2), 0.0, 10.0, -0.4, KAPPA)
        if q1 is None or q2 is None:
            continue
        want = abs(_kappa(q1, np.array([1.0]))[0] - _kappa(q2, np.array([0.0]))[0])
        assert stretch._g2_joint_gap([q1, q2]) == pytest.approx(want, rel=1e-9, abs=1e-13)


def test_follower_parts_turn_at_most_a_quarter_turn() -> None:
    """A three-quarter arc is followed by at least three quintics, each turning (measured)
    by at most G2_PIECE_TURN, their turnings adding up to the arc's."""
    k = 0.8 * KAPPA
    arc = Arc(Pose(0.0, 0.0, 0.0), k, 1.5 * math.pi / k)
    curves, _ = stretch.ph_g2_follower(arc, KAPPA, (arc.start, arc.end))
    assert len(curves) >= 3
    turns = [_turning(c) for c in curves]
    assert all(abs(x) <= stretch.G2_PIECE_TURN * (1.0 + 1e-6) for x in turns)
    assert math.fsum(turns) == pytest.approx(1.5 * math.pi, rel=1e-6)


# ---------------------------------------------------------- G2 follower track's checks


def _guide_track(legs: tuple, poses: tuple) -> cooperative._Track:  # noqa: ANN001
    return cooperative._Track(poses, legs, Chain(list(legs)))


def _cfg(kappa: float) -> cooperative._Config:
    return one_ph_uav_config(kappa)


def test_follower_track_rejects_a_follower_beyond_kappa_max() -> None:
    a, b = Pose(0.0, 0.0, 0.0), Pose(6.0, 5.0, 2.0)
    guide = clothoid.cc_path(a, b, 0.95 * KAPPA, 4.0 * KAPPA * KAPPA)
    ok, why = cooperative._g2_follower_track("U", _guide_track((guide,), (a, b)), (), _cfg(KAPPA))
    assert ok is not None, why
    # The same guide for a UAV of a smaller bound than its own turns (measured).
    t = np.linspace(0.0, 1.0, SAMPLES)
    peak = max(float(np.max(np.abs(_kappa(c, t)))) for c in ok.legs)
    assert peak > 0.9 * KAPPA
    out, why = cooperative._g2_follower_track(
        "U", _guide_track((guide,), (a, b)), (), _cfg(0.9 * KAPPA)
    )
    assert out is None and "kappa_max" in why


def test_follower_track_rejects_a_guide_that_jumps_in_curvature() -> None:
    """An arc leg then a line leg: the follower jumps by the arc's curvature where they
    meet, however well each part is followed."""
    k = 0.4 * KAPPA
    arc = Arc(Pose(0.0, 0.0, 0.0), k, 1.0 / k)
    line = Line(arc.end, 5.0)
    out, why = cooperative._g2_follower_track(
        "U", _guide_track((arc, line), (arc.start, arc.end, line.end)), (), _cfg(KAPPA)
    )
    assert out is None and "jumps" in why


def test_g2_detour_memo_does_not_trust_a_reused_identity() -> None:
    """An entry under the track's id but for another object (a dead track whose id was
    reused) is computed afresh."""
    a, b = Pose(0.0, 0.0, 0.0), Pose(40.0, 0.0, 0.0)
    legs = (ph.quintic_hermite(a, b),)
    track = cooperative._Track((a, b), legs, Chain(list(legs)))
    cfg = _cfg(KAPPA)
    target = 1.2 * float(legs[0].length)
    sentinel = ("not this track",)
    cfg.g2_detour_memo[("U", id(track), target, 1)] = (object(), sentinel)
    got = cooperative._stretch_g2_detour("U", track, target, cfg, 1)
    assert got is not sentinel and got is not None
    assert abs(float(got[0].path.length) - target) <= 1e-9 * target
    # And a second call is the remembered answer.
    assert cooperative._stretch_g2_detour("U", track, target, cfg, 1) is got


# ------------------------------------------------------------- clothoid shortcuts' edges


@pytest.mark.parametrize("depth_tols", [-1.0, 0.5, 1.5, 3.0])
def test_piece_start_claims_only_what_the_verifier_reports(depth_tols: float) -> None:
    """A line leaving a circle radially from a point ``depth_tols`` tolerances inside its
    inflated boundary (outside when negative): the piece-start test claims a hit only beyond
    HIT_CERTAINTY tolerances, and meets_obstacle says what the verifier says."""
    rho_obst, r = 3.0, 1.0
    rho = rho_obst + r
    tol = CLEARANCE_TOLERANCE * max(1.0, rho)
    start = Pose(rho - depth_tols * tol, 0.0, 0.0)  # heading straight away from the centre
    first = Line(start, 5.0)
    path = Chain([first, Line(first.end, 5.0)])
    circles = [Circle((0.0, 0.0), rho_obst)]
    truth = bool(obstacle_conflicts(path, circles, r))
    assert truth == (depth_tols > 1.0)
    claimed = conflicts._joint_certainly_inside(path, circles, r)
    assert claimed == (depth_tols > conflicts.HIT_CERTAINTY)
    assert conflicts.meets_obstacle(path, circles, r) == truth


def test_fresnel_fast_route_keeps_the_flat_shape() -> None:
    """Equal-shape 2-D arrays take the general route: the documented (N,) result."""
    rng = np.random.default_rng(9)
    a, b, c = rng.normal(0.0, 2.0, (3, 4, 5))
    got = clothoid.generalized_fresnel(a, b, c)
    want = clothoid.generalized_fresnel(a.ravel().tolist(), b.ravel().tolist(), c.ravel().tolist())
    assert got.shape == (20,)
    assert np.array_equal(got, want)


@pytest.mark.parametrize("method", ["curvature", "waypoint"])
def test_two_uav_polygons_ph_shorter_uav_reaches_the_longest_safe_length(method: str) -> None:
    """The G2 detour brings UAV2 to UAV1's safe length itself (the chapter's equal-length
    step: the longest safe path is the reference and is not lengthened); a detour search
    that misses the length stretch between two screened offsets lengthens both UAVs."""
    import planner
    from planner.scenario import load_builtin

    plan = planner.plan(load_builtin("two_uav_polygons"), "ph", method)
    assert plan.report.feasible
    safe = next(s for s in plan.history if s.name == "safe").lengths
    reference = max(safe.values())
    for length in plan.lengths.values():
        assert abs(length - reference) <= 1e-9 * reference
