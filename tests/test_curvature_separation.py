"""The clothoid repair's separation certificate (planner.heuristics.curvature._separated).

The certificate ends a clothoid repair before any step's leg is built when a circle the
initial leg meets cuts across the ellipse that the steps' lengths confine every leg to.  It
must be sound: whenever it fires, the unpruned stepwise repair fails too, every step's leg
(built here) really enters the circle at least as deep as the certificate says (measured by
closed forms on lines and arcs and dense samples on clothoids, independent of the module),
and the length bound it uses is above every built leg's length.
"""

from __future__ import annotations

import math

import numpy as np

from planner.curves import clothoid
from planner.curves.path import Arc, Line, flatten, sample_uniform
from planner.geometry import Circle, Pose, min_distance_to_arc, min_distance_to_segment
from planner.heuristics import curvature

KAPPA = 0.25
SHARPNESS = KAPPA * KAPPA  # the clothoid family's default sharpness bound
R_UAV = 0.5
#: Clothoid samples this far apart overestimate the distance to a point by at most half of
#: it (lines and arcs are measured exactly).
SPACING = 1e-3
#: Random cases per family of settings: enough for the certificate to fire on many of them
#: (the test asserts it does) and to miss on many.
CASES = 150


def _distance(point: tuple[float, float], path) -> float:
    """Distance from a point to a path: exact on lines and arcs, dense samples on clothoids
    (an overestimate by at most ``SPACING / 2``)."""
    p = np.array([point])
    best = math.inf
    for e in flatten(path):
        if e.length == 0.0:
            continue
        if isinstance(e, Line):
            d = min_distance_to_segment(p, e.start.position, e.end.position).distance
        elif isinstance(e, Arc):
            phi0 = e.start.heading - e.direction * math.pi / 2
            d = min_distance_to_arc(p, e.center, e.radius, phi0, e.sweep).distance
        else:
            q = e.poses(sample_uniform(e, SPACING))[:, :2]
            d = np.hypot(q[:, 0] - point[0], q[:, 1] - point[1])
        best = min(best, float(np.min(d)))
    return best


def _case(rng: np.random.Generator, turn: float) -> tuple[Pose, Pose, list[Circle]]:
    """Two poses headed roughly along their chord (headings off by up to ``turn``) and a
    circle about a point near the chord: it cuts across the legs, grazes them or misses."""
    length = rng.uniform(15.0, 80.0)
    angle = rng.uniform(-math.pi, math.pi)
    a = Pose(rng.uniform(-20, 20), rng.uniform(-20, 20), angle + rng.uniform(-turn, turn))
    b = Pose(
        a.x + length * math.cos(angle),
        a.y + length * math.sin(angle),
        angle + rng.uniform(-turn, turn),
    )
    along = rng.uniform(0.15, 0.85) * length
    side = rng.uniform(-6.0, 6.0)
    centre = (
        a.x + along * math.cos(angle) - side * math.sin(angle),
        a.y + along * math.sin(angle) + side * math.cos(angle),
    )
    return a, b, [Circle(centre, rng.uniform(1.0, 9.0))]


def _check(a, b, obstacles, sharpness, steps, max_iterations) -> bool:
    """One case; whether the certificate fired."""
    k0 = 0.5 * KAPPA
    circles = curvature._inflated(obstacles, R_UAV)
    first = curvature._LazyEval(clothoid.cc_path(a, b, k0, sharpness), circles)
    if not first.hits:
        return False
    kappas = curvature._step_kappas(k0, KAPPA, steps, max_iterations)
    cut = curvature._separated(a, b, kappas, sharpness, circles, first.hits)
    args = (a, b, k0, KAPPA, sharpness, steps, max_iterations, circles, "U leg 0", str, first)
    unpruned = curvature._stepwise_clothoid(*args, certify=False)
    if cut is None:
        return False
    k, depth = cut
    assert depth > curvature.SEPARATION_DEPTH * circles.tol[k]
    # Sound: the unpruned repair takes every step and none clears.
    assert not unpruned.cleared
    assert unpruned.steps == len(kappas)
    bound = max(curvature._step_lengths(a, b, kappas, sharpness))
    centre = (circles.cx[k], circles.cy[k])
    for kappa in kappas:
        leg = clothoid.cc_path(a, b, kappa, sharpness)
        assert leg.length <= bound * (1.0 + 1e-12) + 1e-12
        # Every step's leg enters the circle by the certified depth at least.
        assert _distance(centre, leg) <= circles.rho[k] - depth + 0.5 * SPACING
    # The certified repair: a failure with the initial leg, the same steps counted.
    pruned = curvature._stepwise_clothoid(*args)
    assert not pruned.cleared and pruned.path is first.path
    assert pruned.parameters == (k0,) and pruned.steps == len(kappas)
    assert pruned.remaining == tuple(circles.index[h] for h in first.hits)
    return True


def test_certificate_is_sound_against_the_unpruned_repair():
    rng = np.random.default_rng(20240611)
    fired = 0
    for n in range(CASES):
        a, b, obstacles = _case(rng, turn=0.4 if n % 2 else 0.05)
        fired += _check(a, b, obstacles, SHARPNESS, curvature.DEFAULT_CURVATURE_STEPS, 64)
    # Not vacuous: the certificate decides a good share of the cases.
    assert fired >= CASES // 5


def test_certificate_is_sound_at_the_chapter_sharpness_and_other_step_settings():
    # The chapter's setting (sharpness 2 kappa_max^2), finer steps, and a cap on the steps
    # that stops below kappa_max: the certificate covers exactly the steps the loop visits.
    rng = np.random.default_rng(7)
    fired = 0
    for n in range(CASES):
        a, b, obstacles = _case(rng, turn=0.3 if n % 2 else 0.02)
        settings = [(2.0 * KAPPA * KAPPA, 8, 64), (SHARPNESS, 13, 64), (SHARPNESS, 8, 3)]
        sharpness, steps, cap = settings[n % 3]
        fired += _check(a, b, obstacles, sharpness, steps, cap)
    assert fired >= CASES // 5


def test_step_kappas_are_the_loop_s_curvatures():
    # The loop raises kappa by (kappa_max - k0) / steps, capped at kappa_max, and stops at
    # kappa_max or after max_iterations steps.
    k0, steps = 0.1, 3
    ks = curvature._step_kappas(k0, 0.25, steps, 64)
    delta = (0.25 - k0) / steps
    expected, kappa = [], k0
    while kappa < 0.25:
        kappa = min(0.25, kappa + delta)
        expected.append(kappa)
    assert ks == expected and ks[-1] == 0.25 and len(ks) in (3, 4)
    assert curvature._step_kappas(k0, 0.25, steps, 2) == expected[:2]
    assert curvature._step_kappas(0.25, 0.25, steps, 64) == []


def test_separation_depth_by_hand():
    # A straight leg (collinear poses, length = chord): the ellipse is the segment itself,
    # so a circle of radius 3 whose centre is 1 off the segment's middle is entered by 2.
    # The bound allows the slack on the ends and the length: the ellipse's big half axis
    # grows by 2 slack, its small one to sqrt(big^2 - 20^2), the best line is the one
    # across the middle (a direction tried), and the slack comes off once more.
    a, b = Pose(0.0, 0.0, 0.0), Pose(40.0, 0.0, 0.0)
    circles = curvature._inflated([Circle((20.0, 1.0), 3.0 - R_UAV)], R_UAV)
    depth = curvature._separation_depth(a, b, 40.0, circles, 0)
    slack = curvature.SEPARATION_SLACK * (1.0 + 0.0 + 40.0 + 40.0)
    small = math.sqrt((20.0 + 2.0 * slack) ** 2 - 20.0**2)
    assert abs(depth - (2.0 - small - slack)) < 1e-9
    assert 1.9 < depth < 2.0
    # A longer leg may bow out up to its ellipse's small half axis sqrt(L^2 - 40^2) / 2: at
    # L = 42 that is ~6.4, past the circle on either side, so nothing is proven.
    assert curvature._separation_depth(a, b, 42.0, circles, 0) == 0.0
    # A circle that does not reach across the segment proves nothing.
    off = curvature._inflated([Circle((20.0, 4.0), 3.0 - R_UAV)], R_UAV)
    assert curvature._separation_depth(a, b, 40.0, off, 0) == 0.0
    # Coincident positions: no line separates them.
    assert curvature._separation_depth(a, Pose(0.0, 0.0, 1.0), 10.0, circles, 0) == 0.0


def test_certified_failure_through_the_public_repair():
    # Collinear poses and a circle across the chord: every curvature gives the straight leg
    # through it; the repair fails at once, says why, and keeps the initial leg.
    a, b = Pose(0.0, 0.0, 0.0), Pose(40.0, 0.0, 0.0)
    res = curvature.repair_with_curvature(
        "U", [a, b], "clothoid", KAPPA, R_UAV, [Circle((20.0, 0.5), 2.0)], sharpness_max=SHARPNESS
    )
    rep = res.leg_repairs[0]
    assert not res.cleared and rep.remaining == (0,)
    assert rep.parameters == (0.5 * KAPPA,) and rep.path is rep.initial
    assert rep.steps == curvature.DEFAULT_CURVATURE_STEPS == res.iterations
    assert "must cross that circle" in rep.reason and "obstacle 0 (circle)" in rep.reason
    # The honest part: the leg kept really meets the obstacle.
    assert _distance((20.0, 0.5), rep.path) < 2.0 + R_UAV
