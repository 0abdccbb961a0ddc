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
import pytest
from test_curvature_repair import _distance_to_path

from planner.curves import clothoid
from planner.geometry import Circle, Pose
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
#: A built leg may exceed the step-length bound (the word table of the pose pair moved to
#: the origin) by a flipped tie, ``clothoid.TIE_TOLERANCE`` relative, and rounding (a few
#: ulps of these legs' ~100 lengths, far inside the absolute part).
LENGTH_BOUND_TOLERANCE = 1e-12
#: Random cases of the worst-case-path test of ``_separation_depth``, and the points on
#: each ellipse's boundary through which the escaping paths a -> p -> b are tried.
DEPTH_CASES = 1500
BOUNDARY_POINTS = 2001


def _distance(point: tuple[float, float], path) -> float:
    """Distance from a point to a path: exact on lines and arcs, dense samples on clothoids
    (an overestimate by at most ``SPACING / 2``)."""
    return float(_distance_to_path(np.array([point]), path, SPACING)[0])


def _case(
    rng: np.random.Generator,
    turn: float,
    along: tuple[float, float] = (0.15, 0.85),
    radius: tuple[float, float] = (1.0, 9.0),
) -> tuple[Pose, Pose, list[Circle]]:
    """Two poses headed roughly along their chord (headings off by up to ``turn``) and a
    circle about a point near the chord: it cuts across the legs, grazes them or misses.
    ``along``: where on the chord (fractions of its length) the point lies; ``radius``: the
    range of the circle's radius."""
    length = rng.uniform(15.0, 80.0)
    angle = rng.uniform(-math.pi, math.pi)
    a = Pose(rng.uniform(-20, 20), rng.uniform(-20, 20), angle + rng.uniform(-turn, turn))
    b = Pose(
        a.x + length * math.cos(angle),
        a.y + length * math.sin(angle),
        angle + rng.uniform(-turn, turn),
    )
    at = rng.uniform(*along) * length
    side = rng.uniform(-6.0, 6.0)
    centre = (
        a.x + at * math.cos(angle) - side * math.sin(angle),
        a.y + at * math.sin(angle) + side * math.cos(angle),
    )
    return a, b, [Circle(centre, rng.uniform(*radius))]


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
        assert leg.length <= bound * (1.0 + LENGTH_BOUND_TOLERANCE) + LENGTH_BOUND_TOLERANCE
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


def test_certified_failure_counts_the_steps_it_covers():
    # The documented result of a certified failure: the initial leg, k0 as its parameter, the
    # initial leg's hits remaining, no refinement, and as ``steps`` the curvature steps the
    # certificate covers (none built): all DEFAULT_CURVATURE_STEPS of them, or max_iterations
    # when that caps them, what the stepping itself counts (checked against it).
    a, b = Pose(0.0, 0.0, 0.0), Pose(40.0, 0.0, 0.0)
    obstacles = [Circle((20.0, 0.5), 2.0)]
    circles = curvature._inflated(obstacles, R_UAV)
    k0 = 0.5 * KAPPA
    for cap in (64, 3):
        res = curvature.repair_with_curvature(
            "U",
            [a, b],
            "clothoid",
            KAPPA,
            R_UAV,
            obstacles,
            sharpness_max=SHARPNESS,
            max_iterations=cap,
        )
        rep = res.leg_repairs[0]
        assert not res.cleared and "must cross that circle" in rep.reason
        assert rep.path is rep.initial and rep.parameters == (k0,)
        assert rep.remaining == rep.hits == (0,) and rep.refinements == 0
        want = min(cap, curvature.DEFAULT_CURVATURE_STEPS)
        assert rep.steps == want == res.iterations
        assert ("max_iterations=3" in rep.reason) == (cap == 3)
        first = curvature._LazyEval(rep.initial, circles)
        args = (a, b, k0, KAPPA, SHARPNESS, curvature.DEFAULT_CURVATURE_STEPS, cap, circles)
        unpruned = curvature._stepwise_clothoid(*args, "U leg 0", str, first, certify=False)
        assert not unpruned.cleared and unpruned.steps == rep.steps


def _segment_distances(c: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Distances from the point ``c`` to the segments ``p[i] -> q[i]`` (rows)."""
    d = q - p
    dd = np.maximum(np.einsum("ij,ij->i", d, d), np.finfo(float).tiny)
    t = np.clip(np.einsum("ij,ij->i", c - p, d) / dd, 0.0, 1.0)
    return np.hypot(*(p + t[:, None] * d - c).T)


def _escape(a: Pose, b: Pose, length: float, centre: np.ndarray) -> tuple[float, float]:
    """The farthest from ``centre`` that a two-segment path a -> p -> b with p on the
    boundary of the ellipse ``|p - a| + |p - b| = length`` keeps (the paths no longer than
    ``length`` that bow out most), over BOUNDARY_POINTS points p; and the most it may be
    off for a p between them (the distance is 1-Lipschitz in p, and the boundary moves at
    most the big half axis per radian)."""
    pa, pb = np.array([a.x, a.y]), np.array([b.x, b.y])
    chord = float(np.linalg.norm(pb - pa))
    u = (pb - pa) / chord
    v = np.array([-u[1], u[0]])
    big = 0.5 * length
    small = math.sqrt(max(big * big - 0.25 * chord * chord, 0.0))
    th = np.linspace(0.0, 2.0 * math.pi, BOUNDARY_POINTS)
    p = 0.5 * (pa + pb) + np.outer(big * np.cos(th), u) + np.outer(small * np.sin(th), v)
    ra, rb = np.broadcast_to(pa, p.shape), np.broadcast_to(pb, p.shape)
    keep = np.minimum(_segment_distances(centre, ra, p), _segment_distances(centre, p, rb))
    return float(keep.max()), 0.5 * big * (th[1] - th[0])


def test_separation_depth_against_the_worst_escaping_paths():
    # Every curve from a to b no longer than L lies in the ellipse; the paths a -> p -> b
    # through its boundary are the ones that get farthest around a circle.  Whenever the
    # bound says "deeper than depth", every such path must come within rho - depth of the
    # centre (up to the boundary sampling's own error).  Scales from 1e-2 to 1e3, lengths
    # from nearly the chord (thin ellipses) to twice it.
    rng = np.random.default_rng(11)
    fired = 0
    for _ in range(DEPTH_CASES):
        scale = 10.0 ** rng.uniform(-2.0, 3.0)
        a = Pose(*(rng.uniform(-1.0, 1.0, 2) * scale), 0.0)
        b = Pose(*(rng.uniform(-1.0, 1.0, 2) * scale), 0.0)
        pa, pb = np.array([a.x, a.y]), np.array([b.x, b.y])
        chord = float(np.linalg.norm(pb - pa))
        length = chord * (1.0 + 10.0 ** rng.uniform(-6.0, 0.0))
        centre = pa + rng.uniform(0.0, 1.0) * (pb - pa) + rng.normal(size=2) * 0.2 * chord
        rho = rng.uniform(0.05, 1.0) * chord
        circles = curvature._inflated([Circle(tuple(centre), rho)], 0.0)
        depth = curvature._separation_depth(a, b, length, circles, 0)
        if depth <= 0.0:
            continue
        fired += 1
        keep, sampling = _escape(a, b, length, centre)
        assert circles.rho[0] - keep >= depth - sampling
    assert fired >= DEPTH_CASES // 5


def test_certificate_uses_the_longest_step():
    # Steps whose lengths differ a lot: at kappa_max the leg is ~17 long, at k0 ~59 (a
    # loop), the chord 15.  Every curve no longer than the shortest step crosses the chord's
    # perpendicular bisector within its ellipse's small half axis sqrt(8.58^2 - 7.5^2) ~ 4.2
    # of the chord, inside the radius-7 circle about the chord's middle by ~2.8; but the
    # ellipse of the longest step has a path a -> p -> b around the circle (p at the tip of
    # its small half axis), so nothing proves the longest step fails, and the certificate,
    # which must cover every step, does not fire.
    a, b = Pose(0.0, 0.0, 1.0), Pose(15.0, 0.0, 0.0)
    centre, rho = np.array([7.5, 0.0]), 7.0
    circles = curvature._inflated([Circle(tuple(centre), rho - R_UAV)], R_UAV)
    k0 = 0.5 * KAPPA
    kappas = curvature._step_kappas(k0, KAPPA, curvature.DEFAULT_CURVATURE_STEPS, 64)
    legs = [clothoid.cc_path(a, b, k, SHARPNESS) for k in kappas]
    short = min(leg.length for leg in legs)
    long = max(leg.length for leg in legs)
    bounds = curvature._step_lengths(a, b, kappas, SHARPNESS)
    for leg, bound in zip(legs, bounds, strict=True):
        assert leg.length <= bound * (1.0 + LENGTH_BOUND_TOLERANCE) + LENGTH_BOUND_TOLERANCE
    assert short < 18.0 and long > 55.0
    # The ellipse of the longest step escapes the circle (independently: two segments).
    keep, sampling = _escape(a, b, long, centre)
    assert keep - sampling > rho
    # The shortest step's ellipse alone does not: by hand, and the bound proves it.
    small = math.sqrt((0.5 * short) ** 2 - 7.5**2)
    assert rho - small > 2.0
    alone = curvature._separation_depth(a, b, min(bounds), circles, 0)
    assert alone > curvature.SEPARATION_DEPTH * circles.tol[0]
    assert alone == pytest.approx(rho - small, abs=1e-3)
    # The initial leg meets the circle, so the certificate is asked, and declines.
    first = curvature._LazyEval(clothoid.cc_path(a, b, k0, SHARPNESS), circles)
    assert first.hits
    assert curvature._separated(a, b, kappas, SHARPNESS, circles, first.hits) is None
    # One step alone (the shortest) is proven.
    i = int(np.argmin(bounds))
    assert curvature._separated(a, b, [kappas[i]], SHARPNESS, circles, first.hits) is not None
