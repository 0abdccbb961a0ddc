"""The proof that no speeds make a PH leg flyable and clear of a circle
(``ph_chain._no_clear_flyable``) and its use in ``clear_by_speeds``, against independent
references: the curve's own evaluation, dense sampling of the speed box with the exact
checks, a polished best point (the boundary attack) and the unpruned computation."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import minimize
from test_ph_no_flyable import assert_same_plan

from planner.geometry import Circle, Pose
from planner.heuristics import cooperative, ph_chain
from planner.heuristics.legs import waypoint_poses
from planner.scenario import load_builtin

#: Log-speed samples per axis of the dense check over the box ``[SPEED_MIN, SPEED_MAX]``.
DENSE = 41
#: Parameters at which positions are compared with the curve's own evaluation, and the
#: tolerance (relative to the leg's size): both are polynomials of degree 5 evaluated in
#: double precision, equal to ~1e-15.
POSITION_SAMPLES = 11
POSITION_RTOL = 1e-12
#: Random legs of the dense and boundary checks.
DENSE_CASES = 40
BOUNDARY_CASES = 100
#: The boundary attack: ``d*`` the largest least distance from the circle's centre of a
#: flyable curve found (grid, then polished); a circle of radius ``d* (1 - BOUNDARY_MARGIN)``
#: is cleared by that curve, so no proof may fire; ``BOUNDARY_ABOVE d*`` (5% above), where
#: the proof should fire wherever the grid's basin held the best curve.  The margin covers
#: only the clearance allowance (CONTACT_TOL, 1e-9) and rounding.
BOUNDARY_MARGIN = 1e-6
BOUNDARY_ABOVE = 1.05
BOUNDARY_GRID = 25
POLISH_XATOL = 1e-10
POLISH_MAXITER = 400
#: Parameters at which a sampled curve of a cell is checked to enter a circle the cell
#: test says every curve enters (min over these of the distance, an upper bound on the
#: true min).
ENTER_SAMPLES = 401


def _random_leg(rng: np.random.Generator, kappa: float) -> tuple[ph_chain._Leg, Pose, Pose]:
    chord = float(rng.uniform(0.5, 8.0) / kappa)
    phi = rng.uniform(-math.pi, math.pi)
    x, y = rng.uniform(-1, 1, 2) * 10.0 ** rng.uniform(0, 3)
    a = Pose(float(x), float(y), float(rng.uniform(-3, 3)))
    b = Pose(a.x + chord * math.cos(phi), a.y + chord * math.sin(phi), float(rng.uniform(-3, 3)))
    sign = float(rng.choice([-1.0, 1.0]))
    ref = complex(*rng.normal(size=2))
    return ph_chain._Leg(a, b, kappa, sign, ref), a, b


def _random_circle(rng: np.random.Generator, leg: ph_chain._Leg) -> tuple[complex, float]:
    # Near the chord, of a size up to half of it: some can be cleared, some cannot.
    t = rng.uniform(0.2, 0.8)
    center = leg.p0 + t * leg.dp + leg.chord * complex(*rng.normal(scale=0.15, size=2))
    rho = float(leg.chord * rng.uniform(0.05, 0.5))
    return center, rho


def _flyable_and_min_distance(
    leg: ph_chain._Leg, x: np.ndarray, kappa: float, center: complex
) -> tuple[bool, float]:
    """Exact: max |kappa| <= kappa (critical points) and the least distance to ``center``."""
    curve = leg.curve(x)
    cp = (curve.control_points[:, 0] + 1j * curve.control_points[:, 1]).tolist()
    return ph_chain._max_abs_curvature(curve) <= kappa, ph_chain._min_distance(cp, center)[0]


def _dense_clear_flyable(
    leg: ph_chain._Leg, kappa: float, circles: list[tuple[complex, float]]
) -> bool:
    g = np.linspace(ph_chain._LOG_MIN, ph_chain._LOG_MAX, DENSE)
    for x0 in g:
        for x1 in g:
            x = np.array([x0, x1])
            if ph_chain._max_abs_curvature(leg.curve(x)) > kappa:
                continue
            if not ph_chain._curve_hits(leg.curve(x), circles):
                return True
    return False


def test_position_basis_matches_the_curve() -> None:
    rng = np.random.default_rng(11)
    t = np.linspace(0.0, 1.0, POSITION_SAMPLES)
    aqq, a00, a22, a02, a0q, a2q = ph_chain._position_basis(t)
    for _ in range(30):
        leg, _, _ = _random_leg(rng, 0.2)
        x = rng.uniform(ph_chain._LOG_MIN, ph_chain._LOG_MAX, 2)
        w0, w1, w2 = leg.preimage(*x)
        s0, s2 = (math.sqrt(leg.scale * math.exp(v)) for v in x)
        q = 4.0 * w1 + 3.0 * (w0 + w2)
        r = (
            leg.p0
            + 120.0 * leg.dp * aqq
            + s0 * s0 * leg.e0 * a00
            + s2 * s2 * leg.e1 * a22
            + s0 * s2 * leg.u0 * leg.u2 * a02
            + q * (s0 * leg.u0 * a0q + s2 * leg.u2 * a2q)
        )
        p = leg.curve(x).point(t)
        size = abs(leg.p0) + leg.length_at(*x)
        assert np.max(np.abs(r - (p[:, 0] + 1j * p[:, 1]))) <= POSITION_RTOL * size


def _cell_curves(rng, leg, lo, width, cell, k, count):
    """Log speeds of up to ``count`` random curves of cell ``k`` whose root lies in its
    disc (the cell speaks for those: the leg's own root, or its negative where the disc
    crosses the side line)."""
    out = []
    for _ in range(count):
        x = lo[k] + rng.uniform(0.0, width, 2)
        w0, w1, w2 = leg.preimage(*x)
        if abs(4.0 * w1 + 3.0 * (w0 + w2) - cell.q[k]) <= cell.rq[k]:
            out.append(x)
    return out


def _random_cells(rng, leg, count):
    width = float(rng.uniform(0.01, 1.0))
    lo = rng.uniform(ph_chain._LOG_MIN, ph_chain._LOG_MAX - width, (count, 2))
    w = np.full(count, width)
    li = np.zeros(count, dtype=int)
    cells = ph_chain._cell_discs([leg], li, lo[:, 0], lo[:, 1], w, w, True)[0]
    return lo, width, cells


def test_cells_far_bounds_every_sampled_curve_of_the_cell() -> None:
    # The bound itself: at the parameter it names, no sampled curve of the cell is
    # farther from the centre than ``far``; and the centre curve's own distance is below.
    rng = np.random.default_rng(16)
    t = np.linspace(0.0, 1.0, ph_chain.CLEAR_PROOF_SAMPLES)[1:-1]
    checked = 0
    for _ in range(40):
        leg, _, _ = _random_leg(rng, 0.2)
        center, _ = _random_circle(rng, leg)
        lo, width, cells = _random_cells(rng, leg, 16)
        for cell in (cells, replace(cells, q=-cells.q)):
            far, k, near = ph_chain._cells_far(leg, cell, center)
            assert np.all(~(near > far))  # NaN far (unbounded disc) is allowed
            for c in range(16):
                for x in _cell_curves(rng, leg, lo, width, cell, c, 6):
                    p = leg.curve(x).point(t[k[c]])[0]
                    assert abs(complex(p[0], p[1]) - center) <= far[c]
                    checked += 1
    assert checked >= 500  # not vacuous


def test_cells_said_to_enter_hold_only_entering_curves() -> None:
    # Soundness of the cell test: every sampled curve of a cell it rules out cuts a circle.
    rng = np.random.default_rng(12)
    t = np.linspace(0.0, 1.0, ENTER_SAMPLES)
    entered = 0
    for _ in range(40):
        leg, _, _ = _random_leg(rng, 0.2)
        circles = [_random_circle(rng, leg) for _ in range(2)]
        lo, width, cells = _random_cells(rng, leg, 16)
        for cell in (cells, replace(cells, q=-cells.q)):
            enters, _ = ph_chain._cells_enter(leg, cell, circles)
            for k in np.flatnonzero(enters):
                entered += 1
                for x in _cell_curves(rng, leg, lo, width, cell, k, 8):
                    p = leg.curve(x).point(t)
                    z = p[:, 0] + 1j * p[:, 1]
                    assert any(
                        np.min(np.abs(z - c)) < ph_chain._clear_radius(rho) for c, rho in circles
                    )
    assert entered >= 50  # not vacuous


def test_proofs_agree_with_dense_sampling() -> None:
    rng = np.random.default_rng(13)
    proven = clearable = 0
    for _ in range(DENSE_CASES):
        kappa = 0.2
        leg, _, _ = _random_leg(rng, kappa)
        circles = [_random_circle(rng, leg)]
        if ph_chain._no_clear_flyable(leg, circles, kappa):
            proven += 1
            assert not _dense_clear_flyable(leg, kappa, circles)
        elif _dense_clear_flyable(leg, kappa, circles):
            clearable += 1
    assert proven >= 5
    assert clearable >= 5


def _best_clearance(leg: ph_chain._Leg, kappa: float, center: complex) -> float:
    """The largest least distance from ``center`` of a flyable curve found in the box
    (grid, then Nelder-Mead on its best point): attained by a flyable curve, so a circle
    of a smaller radius is cleared by it; 0 when none flies."""
    lo, hi = ph_chain._LOG_MIN, ph_chain._LOG_MAX
    g = np.linspace(lo, hi, BOUNDARY_GRID)
    best, start = 0.0, None
    for x0 in g:
        for x1 in g:
            fly, d = _flyable_and_min_distance(leg, np.array([x0, x1]), kappa, center)
            if fly and d > best:
                best, start = d, np.array([x0, x1])
    if start is None:
        return 0.0

    def minus(z: np.ndarray) -> float:
        # Clipped into the box (where the search keeps the leg); unflyable points lose.
        fly, d = _flyable_and_min_distance(leg, np.clip(z, lo, hi), kappa, center)
        return -d if fly else 0.0

    got = minimize(
        minus,
        start,
        method="Nelder-Mead",
        options={"xatol": POLISH_XATOL, "fatol": 0.0, "maxiter": POLISH_MAXITER},
    )
    return max(best, -float(got.fun))


def test_never_proven_where_a_flyable_curve_clears_the_circle() -> None:
    # The boundary attack: just below the best clearance found a flyable clear curve
    # exists, so no proof may fire; a little above it the proof should (mostly).
    rng = np.random.default_rng(14)
    tried = proven_above = inner = 0
    for _ in range(BOUNDARY_CASES):
        kappa = 0.2
        leg, _, _ = _random_leg(rng, kappa)
        center, _ = _random_circle(rng, leg)
        d = _best_clearance(leg, kappa, center)
        if d <= 0.0:
            continue
        tried += 1
        below = [(center, d * (1.0 - BOUNDARY_MARGIN))]
        assert not ph_chain._no_clear_flyable(leg, below, kappa), (leg.start, leg.end, center)
        # Above: only where both poses stay outside (else nothing clears, trivially).
        if BOUNDARY_ABOVE * d < min(abs(leg.p0 - center), abs(leg.p0 + leg.dp - center)):
            inner += 1
            above = [(center, BOUNDARY_ABOVE * d)]
            proven_above += ph_chain._no_clear_flyable(leg, above, kappa)
    assert tried >= 25
    assert inner >= 5
    # (9 of 19 here: 5% is close to the limits of the proof's samples and levels.)
    assert proven_above >= inner // 3


def _clear_both_ways(monkeypatch, chain, kappa, obstacles, r):
    with_proof = ph_chain.clear_by_speeds(chain, kappa, obstacles, r)
    with monkeypatch.context() as m:
        m.setattr(ph_chain, "_no_clear_flyable", lambda *args: False)
        without = ph_chain.clear_by_speeds(chain, kappa, obstacles, r)
    return with_proof, without


def test_clear_by_speeds_outcome_is_the_unpruned_one_on_random_legs(monkeypatch) -> None:
    rng = np.random.default_rng(15)
    proven = 0
    for _ in range(25):
        kappa = 0.2
        leg, a, b = _random_leg(rng, kappa)
        chain = ph_chain.continuous_chain([a, b], kappa)
        center, rho = _random_circle(rng, leg)
        if min(abs(leg.p0 - center), abs(leg.p0 + leg.dp - center)) <= rho:
            continue
        obstacles = [Circle((center.real, center.imag), rho)]
        got, ref = _clear_both_ways(monkeypatch, chain, kappa, obstacles, 0.0)
        assert (got.ok, got.cleared) == (ref.ok, ref.cleared)
        if "certified" in got.reason:
            proven += 1
            assert not ref.ok
    assert proven >= 3


def test_clear_by_speeds_is_proven_on_the_five_uav_chains(monkeypatch) -> None:
    sc = load_builtin("five_uav_ellipses")
    proven = 0
    for uav in sc.uavs:
        poses, _ = waypoint_poses(uav)
        chain = ph_chain.continuous_chain(poses, uav.kappa_max)
        got, ref = _clear_both_ways(
            monkeypatch, chain, uav.kappa_max, sc.obstacles, uav.safety_radius
        )
        assert (got.ok, got.cleared) == (ref.ok, ref.cleared)
        proven += "certified" in got.reason
    # Every UAV's chain there fails to clear by speeds; the proof settles at least four.
    assert proven >= 4


@pytest.mark.parametrize("name", ["five_uav_ellipses", "two_uav_polygons", "two_uav_ph"])
def test_curvature_plan_is_the_one_without_the_proof(monkeypatch, name) -> None:
    # Skipped NLPs only: the PH safety-circle plans are bit for bit the unpruned ones.
    sc = load_builtin(name)
    with_proof = cooperative.curvature_method(sc, "ph")
    monkeypatch.setattr(ph_chain, "_no_clear_flyable", lambda *args: False)
    without = cooperative.curvature_method(sc, "ph")
    assert_same_plan(with_proof, without)


def test_cells_far_bounds_the_exact_polynomial_over_the_box():
    # _cells_far's bound against the position polynomial itself (root fixed at the disc's
    # centre, rq = 0): over a dense grid of the square-root box, corners included, the
    # distance at the named parameter never exceeds ``far``.
    rng = np.random.default_rng(5)
    basis = [b[:, 0] for b in ph_chain._CLEAR_BASIS]
    n = 64
    for _ in range(200):
        a = Pose(0.0, 0.0, float(rng.uniform(-3, 3)))
        b = Pose(*rng.uniform(-5, 5, 2), float(rng.uniform(-3, 3)))
        leg = ph_chain._Leg(a, b, 0.5, float(rng.choice([-1.0, 1.0])), 1.0 + 0j)
        m0, m2 = rng.uniform(0.2, 2.0, (2, n))
        h0, h2 = m0 * rng.uniform(0.05, 1.0, n), m2 * rng.uniform(0.05, 1.0, n)
        q = rng.normal(size=n) + 1j * rng.normal(size=n)
        z = np.zeros(n)
        cells = ph_chain._CellDiscs(np.zeros(n, dtype=int), m0, m2, h0, h2, q, z, z > 0, z, z)
        center = complex(*rng.uniform(-5, 5, 2))
        far, k, _ = ph_chain._cells_far(leg, cells, center)
        g = np.linspace(-1.0, 1.0, 21)
        for c in range(n):
            aqq, a00, a22, a02, a0q, a2q = (v[k[c]] for v in basis)
            s0 = m0[c] + g[:, None] * h0[c]
            s2 = m2[c] + g[None, :] * h2[c]
            r = (
                leg.p0
                + 120.0 * leg.dp * aqq
                + s0 * s0 * leg.e0 * a00
                + s2 * s2 * leg.e1 * a22
                + s0 * s2 * leg.u0 * leg.u2 * a02
                + q[c] * (s0 * leg.u0 * a0q + s2 * leg.u2 * a2q)
            )
            assert np.max(np.abs(r - center)) <= far[c]
