"""``shortest_flyable`` and its scan against dense brute force over the speeds.

The references are independent of the code under test: control points from the textbook
Hermite formulas, curvature from the control points (``cross(r', r'') / |r'|**3``), lengths
by Gauss quadrature (see ``tests/test_ph.py``).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from planner.curves import ph
from planner.geometry import Pose
from tests.test_ph import (
    BRUTE_SAMPLES,
    FLYABLE_RTOL,
    SAMPLED_MAX_RTOL,
    BruteForceGrid,
    check_flyable_fit,
    control_points_grid,
    curvature_grid,
    hermite_preimage_grid,
)

#: Seeded pose pairs; ``kappa_max * chord`` from 0.8 (mostly no flyable quintic) to 8.
GRID_SEED = 90210
GRID_CASES = 40
KAPPA_CHORD_RANGE = (0.8, 8.0)
#: The scan's sampled ratio against the same samples computed from the control points: the
#: two formulas round differently, by ~1e-15 of the terms of ``q``, whose cancellation can
#: make that ~1e-10 of a small ratio (observed <= 6e-10 relative on ratios below 1e-2).
SCAN_RTOL = 1e-8
SCAN_ATOL = 1e-10


def grid_cases() -> list[tuple[Pose, Pose, float]]:
    rng = np.random.default_rng(GRID_SEED)
    cases = []
    for _ in range(GRID_CASES):
        p = rng.uniform(-40.0, 40.0, 2)
        chord = rng.uniform(3.0, 60.0)
        direction = rng.uniform(-math.pi, math.pi)
        q = p + chord * np.array([math.cos(direction), math.sin(direction)])
        h0, h1 = rng.uniform(-math.pi, math.pi, 2)
        lo, hi = (math.log(v) for v in KAPPA_CHORD_RANGE)
        kappa_max = math.exp(rng.uniform(lo, hi)) / chord
        cases.append((Pose(p[0], p[1], h0), Pose(q[0], q[1], h1), kappa_max))
    return cases


def test_shortest_flyable_matches_a_dense_speed_grid_on_random_pairs() -> None:
    """Where a point of the dense grid is flyable (dense sampling), the fit is flyable and
    no longer than it (to FLYABLE_RTOL: the grid point is itself only flyable to its
    sampling); where none is, a feasible fit must still check out, and an infeasible one is
    no more curved than the least-curved grid point."""
    feasible = infeasible = 0
    for start, end, kappa_max in grid_cases():
        grid = BruteForceGrid(start, end, kappa_max)
        fit = ph.shortest_flyable(start, end, kappa_max)
        best = grid.shortest(kappa_max)
        if math.isfinite(best):
            feasible += 1
            check_flyable_fit(fit, start, end, kappa_max)
            assert fit.curve.length <= best * (1.0 + FLYABLE_RTOL), (start, end, kappa_max)
            continue
        if fit.feasible:
            check_flyable_fit(fit, start, end, kappa_max)
            continue
        infeasible += 1
        least = int(np.argmin(grid.coarse))
        dense = float(grid.dense_max(np.array([least]))[0]) / kappa_max
        assert fit.max_curvature_ratio > 1.0
        assert fit.max_curvature_ratio == fit.curve.max_curvature / kappa_max
        assert fit.max_curvature_ratio <= dense * (1.0 + SAMPLED_MAX_RTOL), (start, end)
    # The seeded set must exercise both outcomes.
    assert feasible >= 10 and infeasible >= 5, (feasible, infeasible)


def test_scan_ratio_is_exact_where_near_flyable_and_a_lower_bound_elsewhere() -> None:
    """The two-pass scan: on its ``exact`` cells the sampled ratio at all SCAN_SAMPLES
    parameters, elsewhere a lower bound above NEAR_RATIO; completed, the sampled ratio
    everywhere (all against the control points' curvature at the same parameters)."""
    assert BRUTE_SAMPLES == ph.SCAN_SAMPLES  # the same parameters as the reference
    t = np.linspace(0.0, 1.0, ph.SCAN_SAMPLES)
    for start, end, kappa_max in grid_cases()[:12]:
        p0 = complex(start.x, start.y)
        dp = complex(end.x, end.y) - p0
        scale = max(abs(dp), 1.0 / kappa_max)
        family = ph._HermiteFamily(p0, dp, start.heading, end.heading, scale)
        lo, hi = math.log(ph.SPEED_MIN), math.log(ph.SPEED_MAX)
        scan = ph._scan(family, kappa_max, lo, hi)
        speeds = scale * np.exp(scan.grid)
        a, b = (v.ravel() for v in np.meshgrid(speeds, speeds, indexing="ij"))
        w0, w1, w2 = hermite_preimage_grid(start, end, a, b)
        # The reference's square root is numpy's principal one; the scan's branches take it
        # on a reference side: compare each scan branch with whichever reference matches.
        cp = control_points_grid(p0, w0, w1, w2)
        with np.errstate(divide="ignore", invalid="ignore"):
            k = np.abs(curvature_grid(cp.reshape(-1, 6), t)).reshape(4, -1, t.size)
        ref = np.where(np.isnan(k), np.inf, k).max(axis=2) / kappa_max
        full = ph._complete_ratio(scan).reshape(4, -1)
        got = scan.ratio.reshape(4, -1)
        exact = scan.exact.reshape(4, -1)
        root = scan.root.reshape(4, -1)
        for branch, (w2_sign, _) in enumerate(ph._BRANCHES):
            # Reference solutions of this sign of w2 (indices 0, 1: +w2; 2, 3: -w2), the one
            # with the scan's w1 per cell.
            pair = (0, 1) if w2_sign > 0 else (2, 3)
            scan_w1 = -0.75 * (w0[pair[0]] + w2[pair[0]]) + 0.25 * root[branch]
            pick = np.where(
                np.abs(w1[pair[0]] - scan_w1) <= np.abs(w1[pair[1]] - scan_w1), pair[0], pair[1]
            )
            want = ref[pick, np.arange(pick.size)]
            finite = np.isfinite(want)
            np.testing.assert_array_equal(np.isfinite(full[branch]), finite)
            np.testing.assert_allclose(
                full[branch][finite], want[finite], rtol=SCAN_RTOL, atol=SCAN_ATOL
            )
            # Exact where it can be near-flyable; elsewhere a lower bound above NEAR_RATIO.
            assert np.all(got[branch] <= full[branch])
            np.testing.assert_array_equal(got[branch][exact[branch]], full[branch][exact[branch]])
            assert np.all(got[branch][~exact[branch]] > ph.NEAR_RATIO)
            assert np.all(full[branch][~exact[branch]] > ph.NEAR_RATIO)


def _infeasible_pairs(count: int) -> list[tuple[Pose, Pose, float]]:
    """Pose pairs with sharp turns over a short chord: mostly no flyable quintic, so the
    least-curvature search (which reads the completed scan) runs."""
    rng = np.random.default_rng(GRID_SEED + 1)
    out = []
    for _ in range(count):
        chord = float(rng.uniform(0.5, 3.0))
        angle = float(rng.uniform(-math.pi, math.pi))
        a = Pose(0.0, 0.0, float(rng.uniform(-math.pi, math.pi)))
        b = Pose(chord * math.cos(angle), chord * math.sin(angle), float(rng.uniform(-3, 3)))
        out.append((a, b, float(rng.uniform(0.2, 1.0))))
    return out


def test_two_pass_scan_gives_the_fits_of_the_fully_sampled_scan(monkeypatch) -> None:
    """The scan's first pass changes no fit: with every cell sampled in full (the completed
    ratio, every cell exact), shortest_flyable returns the same curves bit for bit, on the
    grid cases and on mostly infeasible pairs (whose least-curvature search reads every
    cell's ratio, including those the first pass only bounds)."""
    cases = grid_cases() + _infeasible_pairs(30)
    fast = [ph.shortest_flyable(a, b, k) for a, b, k in cases]
    original = ph._scan

    def fully_sampled(*args, **kwargs):
        scan = original(*args, **kwargs)
        return replace(scan, ratio=ph._complete_ratio(scan), exact=np.ones_like(scan.exact))

    monkeypatch.setattr(ph, "_scan", fully_sampled)
    full = [ph.shortest_flyable(a, b, k) for a, b, k in cases]
    assert sum(not f.feasible for f in fast) >= 10  # the least-curvature search ran
    for f, g in zip(fast, full, strict=True):
        assert np.array_equal(f.curve.control_points, g.curve.control_points)
        assert f.max_curvature_ratio == g.max_curvature_ratio
        assert f.feasible == g.feasible


def test_coincident_positions_with_a_length_bound_give_the_least_curved_scan_cell() -> None:
    """Coincident positions have no default-speed candidates; with a ``longest`` that every
    start exceeds, the fit is still a curve (the scan's least-curved cell), not an error."""
    a, b, kappa = Pose(0.0, 0.0, 0.0), Pose(0.0, 0.0, 1.0), 0.1
    bounded = ph.shortest_flyable(a, b, kappa, longest=1.0)
    assert not bounded.feasible
    assert bounded.curve.length > 1.0
    p = bounded.curve.control_points
    assert np.allclose(p[0], [0.0, 0.0]) and np.allclose(p[-1], [0.0, 0.0])
    # No curve is less curved than the least-curvature search's, which the bound skipped.
    free = ph.shortest_flyable(a, b, kappa)
    assert bounded.max_curvature_ratio >= free.max_curvature_ratio * (1.0 - SCAN_RTOL)
