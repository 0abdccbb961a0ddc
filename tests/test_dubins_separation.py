"""The Dubins repair's separation certificate (planner.heuristics.curvature._dubins_separated).

The certificate ends a stepwise Dubins repair before any step is built when a circle the
initial leg meets cuts across the ellipse that bounds the leg of every curvature state the
steps can visit.  It must be sound: whenever it fires, the unpruned stepwise repair fails
too, and the leg of every state of the curvature lattice (built here with
``dubins.shortest_with_radii``, which is not the module's meter) is no longer than the
length bound and really enters the circle at least as deep as the certificate says
(distances by closed forms on lines and arcs).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from test_curvature_repair import _distance_to_path
from test_curvature_separation import _case as _separation_case

from planner.curves import dubins
from planner.geometry import Circle, Pose
from planner.heuristics import curvature

KAPPA = 0.25
R_UAV = 0.5
#: Random cases per family of settings: enough for the certificate to fire on many of them
#: (the test asserts it does) and to decline on many.
CASES = 80
#: A built leg may exceed the length bound by rounding only (the same closed forms, a few
#: ulps of these legs' ~100 lengths, far inside the absolute part).
LENGTH_BOUND_TOLERANCE = 1e-12


def _case(rng: np.random.Generator, turn: float) -> tuple[Pose, Pose, list[Circle]]:
    """test_curvature_separation's cases, the point anywhere from 5% to 95% along the chord
    and radii up to 8."""
    return _separation_case(rng, turn, along=(0.05, 0.95), radius=(1.0, 8.0))


def _lattice(k0: float, steps: int, cap: int) -> list[float]:
    """Every curvature an arc can have in the loop: k0 and its capped steps, by the loop's
    own additions (independent of ``_step_kappas``)."""
    delta = (KAPPA - k0) / steps
    out, kappa = [k0], k0
    while kappa < KAPPA and len(out) <= cap:
        kappa = min(KAPPA, kappa + delta)
        out.append(kappa)
    return out


def _check(a: Pose, b: Pose, obstacles: list[Circle], k0: float, steps: int, cap: int) -> bool:
    """Runs the certified and the unpruned repair of one leg; True when the certificate
    fired (and then checks it against the unpruned repair and every lattice state)."""
    circles = curvature._inflated(obstacles, R_UAV)
    near = curvature._near_segment(circles, a, b, 4.0 / k0)
    if not near.index:
        return False
    first = curvature._screen_dubins(
        curvature._DubinsMeter(a, b, near), dubins.shortest(a, b, 1.0 / k0)
    )
    if first.cleared:
        return False
    args = (a, b, k0, KAPPA, steps, cap, near, "U leg 0", str, first)
    pruned = curvature._stepwise_dubins(*args)
    unpruned = curvature._stepwise_dubins(*args, certify=False)
    cut = curvature._dubins_separated(a, b, k0, KAPPA, steps, cap, near, first.hits)
    if cut is None:
        # Declined: the repair is the unpruned one.
        assert pruned == unpruned
        return False
    # Sound: the unpruned repair fails too.
    assert not unpruned.cleared and not pruned.cleared
    assert "must cross that circle" in pruned.reason
    assert pruned.path is first.path and pruned.refinements == 0
    assert pruned.remaining == tuple(near.index[h] for h in first.hits)
    k, depth, covered = cut
    grid = _lattice(k0, steps, cap)
    assert covered == len(grid) - 1 == pruned.steps
    bound = curvature._csc_length_bound(a, b, grid)
    centre = np.array([[near.cx[k], near.cy[k]]])
    rho = near.rho[k]
    for k1, k2, k3 in itertools.product(grid, repeat=3):
        leg = dubins.shortest_with_radii(a, b, (1.0 / k1, 1.0 / k2, 1.0 / k3))
        assert leg.length <= bound * (1.0 + LENGTH_BOUND_TOLERANCE) + LENGTH_BOUND_TOLERANCE
        # Every state's leg enters the circle at least as deep as certified.
        assert float(_distance_to_path(centre, leg)[0]) <= rho - depth + 1e-9
    return True


def test_certificate_is_sound_against_the_unpruned_repair():
    rng = np.random.default_rng(20240612)
    fired = declined = 0
    for n in range(CASES):
        a, b, obstacles = _case(rng, turn=0.4 if n % 2 else 0.05)
        got = _check(a, b, obstacles, 0.5 * KAPPA, curvature.DEFAULT_CURVATURE_STEPS, 64)
        fired += got
        declined += not got
    # Not vacuous either way.
    assert fired >= CASES // 5 and declined >= CASES // 5


def test_certificate_is_sound_for_other_step_settings():
    # Other ratios, finer steps, and a cap on the steps that stops below kappa_max.
    rng = np.random.default_rng(8)
    fired = 0
    settings = [(0.3 * KAPPA, 8, 64), (0.5 * KAPPA, 5, 64), (0.5 * KAPPA, 8, 3)]
    for n in range(CASES):
        a, b, obstacles = _case(rng, turn=0.3 if n % 2 else 0.02)
        k0, steps, cap = settings[n % 3]
        fired += _check(a, b, obstacles, k0, steps, cap)
    assert fired >= CASES // 5


def test_length_bound_is_above_every_shortest_word_and_attained():
    # Any poses (headings anywhere, loops and CCC words included): the bound is above the
    # shortest word of every pair of end curvatures and every middle curvature, and it is
    # the largest least CSC word (so it is not loose): checked against dubins' own words.
    rng = np.random.default_rng(3)
    grid = [0.1, 0.13, 0.2, 0.25]
    for _ in range(60):
        a = Pose(*rng.uniform(-30, 30, 2), rng.uniform(-math.pi, math.pi))
        b = Pose(*rng.uniform(-30, 30, 2), rng.uniform(-math.pi, math.pi))
        bound = curvature._csc_length_bound(a, b, grid)
        worst = 0.0
        for k1, k3 in itertools.product(grid, repeat=2):
            csc = min(
                dubins.path(a, b, w, (1.0 / k1, 1.0 / k3)).length
                for w in ("LSL", "LSR", "RSL", "RSR")
                if _feasible(a, b, w, (1.0 / k1, 1.0 / k3))
            )
            worst = max(worst, csc)
            for k2 in grid:
                leg = dubins.shortest_with_radii(a, b, (1.0 / k1, 1.0 / k2, 1.0 / k3))
                assert leg.length <= bound * (1.0 + LENGTH_BOUND_TOLERANCE) + 1e-12
        assert bound == np.float64(worst) or abs(bound - worst) <= 1e-9 * (1.0 + worst)


def _feasible(a: Pose, b: Pose, word: str, radii: tuple[float, float]) -> bool:
    try:
        dubins.path(a, b, word, radii)
    except ValueError:
        return False
    return True


def test_certified_failure_through_the_public_repair():
    # Collinear poses and a circle across the chord: every curvature gives the straight leg
    # through it; the repair fails at once, says why, and keeps the initial leg.
    a, b = Pose(0.0, 0.0, 0.0), Pose(40.0, 0.0, 0.0)
    obstacles = [Circle((20.0, 1.0), 2.0)]
    for cap in (64, 3):
        res = curvature.repair_with_curvature(
            "U", [a, b], "dubins", KAPPA, R_UAV, obstacles, max_iterations=cap
        )
        rep = res.leg_repairs[0]
        assert not res.cleared and rep.remaining == rep.hits == (0,)
        assert rep.path is rep.initial and rep.parameters == (0.5 * KAPPA, 0.5 * KAPPA)
        assert rep.steps == min(cap, curvature.DEFAULT_CURVATURE_STEPS) == res.iterations
        assert "must cross that circle" in rep.reason and "obstacle 0 (circle)" in rep.reason
        assert "no curvature within kappa_max clears it" in rep.reason
        assert ("max_iterations=3" in rep.reason) == (cap == 3)
        # The honest part: the leg kept really meets the obstacle.
        assert float(_distance_to_path(np.array([[20.0, 1.0]]), rep.path)[0]) < 2.0 + R_UAV
