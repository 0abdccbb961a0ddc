"""The proof that no PH quintic joins two poses flyably (``ph_chain.no_flyable_quintic``),
against the uncertified computations: ``ph.shortest_flyable`` and dense sampling."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize

from planner.curves import ph
from planner.geometry import Pose
from planner.heuristics import ph_chain

#: Log-speed samples per axis of the dense check (every branch, the whole box).
DENSE = 41
#: The boundary attack (:func:`test_never_proven_just_above_the_least_max_curvature`):
#: pose pairs tried, log-speed samples per axis of the grid whose best point is polished
#: (the polish finds the local minimum; the grid only picks its basin), and the speed box
#: as multiples of the chord (the range the waypoint repair's boxes span).
BOUNDARY_CASES = 80
BOUNDARY_GRID = 13
BOUNDARY_BOX = (0.05, 10.0)
#: ``kappa_max = m* (1 + BOUNDARY_MARGIN)`` for the least max curvature ``m*`` found: a
#: quintic in the box flies there, so a proof is unsound.  The margin only covers the
#: rounding of ``max_curvature`` (~1e-13 relative) and is far inside the distance to
#: the proof's own boundary (an unsound proof's cells reach past m* by ~1e-3 and more).
BOUNDARY_MARGIN = 1e-6
#: ``kappa_max = BOUNDARY_BELOW m*``: 3% below the least found, where the proof, whose cells
#: resolve the flyable boundary far finer at its levels, should fire wherever the grid's
#: basin holds the global minimum (it does in 77 of the 80 cases).
BOUNDARY_BELOW = 0.97
#: The polish (Nelder-Mead over log speeds): a tolerance far below the margin's effect,
#: and an iteration limit the two-variable searches stay within.
POLISH_XATOL = 1e-10
POLISH_MAXITER = 400


def _random_pair(rng: np.random.Generator, kappa: float) -> tuple[Pose, Pose]:
    # Chords from a fifth to three turn radii with any headings: about half have no
    # flyable quintic, the rest do, often barely.
    chord = rng.uniform(0.2, 3.0) / kappa
    phi = rng.uniform(-math.pi, math.pi)
    a = Pose(float(rng.uniform(-5, 5)), float(rng.uniform(-5, 5)), float(rng.uniform(-3, 3)))
    b = Pose(a.x + chord * math.cos(phi), a.y + chord * math.sin(phi), float(rng.uniform(-3, 3)))
    return a, b


def _box(a: Pose, b: Pose, kappa: float, kappa_low: float) -> tuple[float, float]:
    chord = math.hypot(b.x - a.x, b.y - a.y)
    low = min(ph.SPEED_MIN * max(chord, 1.0 / kappa), chord)
    return low, ph.SPEED_MAX * max(chord, 1.0 / kappa_low)


def _dense_flyable(a: Pose, b: Pose, kappa: float, box: tuple[float, float]) -> bool:
    """Whether any sampled speed pair on any branch gives a flyable quintic (exact check)."""
    s = np.exp(np.linspace(math.log(box[0]), math.log(box[1]), DENSE))
    for d0 in s:
        for d1 in s:
            for c in ph.quintic_hermite_solutions(a, b, (float(d0), float(d1))):
                if c.max_curvature <= kappa:
                    return True
    return False


def test_proofs_agree_with_shortest_flyable_and_dense_sampling():
    rng = np.random.default_rng(20240611)
    kappa = 0.25
    proven = flyable = 0
    for _ in range(60):
        a, b = _random_pair(rng, kappa)
        low_kappa = kappa * float(rng.uniform(0.4, 1.0))
        box = _box(a, b, kappa, low_kappa)
        certified = ph_chain.no_flyable_quintic(a, b, kappa, box)
        fits = [ph.shortest_flyable(a, b, k) for k in (kappa, low_kappa)]
        usable = [f.curve.max_curvature <= kappa for f in fits]
        if certified:
            proven += 1
            # Nothing the uncertified searches return flies, nor any sampled quintic.
            assert not any(usable)
            assert not _dense_flyable(a, b, kappa, box)
        elif any(usable):
            flyable += 1
    # The cases exercise both outcomes.
    assert proven >= 10
    assert flyable >= 10


def _boundary_pair(rng: np.random.Generator) -> tuple[Pose, Pose]:
    # Any headings, any direction, chords over six decades and positions far from the
    # origin: the proof is scale free and must be so in its rounding too.
    chord = float(rng.uniform(0.2, 4.0) * 10.0 ** rng.uniform(-3, 3))
    phi = rng.uniform(-math.pi, math.pi)
    x, y = rng.uniform(-1, 1, 2) * 10.0 ** rng.uniform(0, 4)
    a = Pose(float(x), float(y), float(rng.uniform(-3, 3)))
    b = Pose(a.x + chord * math.cos(phi), a.y + chord * math.sin(phi), float(rng.uniform(-3, 3)))
    return a, b


def _least_max_curvature(a: Pose, b: Pose, box: tuple[float, float]) -> float:
    """The least max |curvature| found over the speed box on all four Hermite branches:
    the best point of a log-speed grid, polished on its branch (an upper bound on the true
    least, attained by a quintic in the box)."""
    lo, hi = math.log(box[0]), math.log(box[1])
    s = np.exp(np.linspace(lo, hi, BOUNDARY_GRID))
    best = (math.inf, 0.0, 0.0, 0)
    for d0 in s:
        for d1 in s:
            for j, c in enumerate(ph.quintic_hermite_solutions(a, b, (float(d0), float(d1)))):
                if c.max_curvature < best[0]:
                    best = (c.max_curvature, math.log(d0), math.log(d1), j)
    m, l0, l1, j = best

    def peak(z: np.ndarray) -> float:
        # Clipped into the box: the minimum found is that of a quintic with speeds in it.
        d0, d1 = np.exp(np.clip(z, lo, hi))
        return ph.quintic_hermite_solutions(a, b, (float(d0), float(d1)))[j].max_curvature

    got = minimize(
        peak,
        [l0, l1],
        method="Nelder-Mead",
        options={"xatol": POLISH_XATOL, "fatol": 0.0, "maxiter": POLISH_MAXITER},
    )
    return min(m, float(got.fun))


def test_never_proven_just_above_the_least_max_curvature():
    # The boundary attack: just above the least max curvature of the quintics in the box a
    # flyable one exists, so no proof may fire; a little below it the proof should.
    rng = np.random.default_rng(20240612)
    proven_below = 0
    for _ in range(BOUNDARY_CASES):
        a, b = _boundary_pair(rng)
        chord = math.hypot(b.x - a.x, b.y - a.y)
        box = (BOUNDARY_BOX[0] * chord, BOUNDARY_BOX[1] * chord)
        m = _least_max_curvature(a, b, box)
        assert not ph_chain.no_flyable_quintic(a, b, m * (1.0 + BOUNDARY_MARGIN), box), (a, b, m)
        proven_below += ph_chain.no_flyable_quintic(a, b, BOUNDARY_BELOW * m, box)
    # The attack is near the proof's boundary: just below the minimum found it fires in
    # most cases (not all: the grid's basin may miss the global minimum).
    assert proven_below >= 3 * BOUNDARY_CASES // 4


def test_flyable_pairs_are_never_proven():
    # A quintic of the family that flies, by construction: a gentle S-bend.
    a = Pose(0.0, 0.0, 0.0)
    b = Pose(40.0, 3.0, 0.0)
    assert ph.shortest_flyable(a, b, 0.25).feasible
    assert not ph_chain.no_flyable_quintic(a, b, 0.25, (1.0, 400.0))


@pytest.mark.parametrize("tight_root", [True, False])
def test_cells_proven_unflyable_are_unflyable(tight_root: bool):
    rng = np.random.default_rng(7)
    kappa = 0.25
    checked = 0
    for _ in range(20):
        a, b = _random_pair(rng, kappa)
        for sign in (1.0, -1.0):
            for ref in (1.0, -1.0):
                leg = ph_chain._Leg(a, b, kappa, sign, complex(ref, 0.0))
                n = 16
                g = np.linspace(ph_chain._LOG_MIN, ph_chain._LOG_MAX, n + 1)
                w = g[1] - g[0]
                lo0, lo1 = (v.ravel() for v in np.meshgrid(g[:-1], g[:-1], indexing="ij"))
                li = np.zeros(lo0.size, dtype=int)
                ww = np.full(lo0.size, w)
                _, unfly, _, _ = ph_chain._cell_bounds(
                    [leg], li, lo0, lo1, ww, ww, kappa, tight_root=tight_root
                )
                for c in np.flatnonzero(unfly)[::7]:
                    for f0, f1 in ((0.0, 0.0), (1.0, 1.0), (0.3, 0.8), (1.0, 0.0)):
                        x = np.array([lo0[c] + f0 * w, lo1[c] + f1 * w])
                        assert ph_chain._max_abs_curvature(leg.curve(x)) > kappa
                        checked += 1
    assert checked > 100


def test_tight_root_changes_only_the_verdicts_and_only_adds_proofs():
    # The option narrows the root's disc: the length bounds and the sampled-flyable flags
    # (which the stretch's ceilings read) do not depend on it, and every cell the default
    # disc rules out the tighter one rules out too, with more besides.
    rng = np.random.default_rng(3)
    kappa = 0.25
    more = 0
    for _ in range(12):
        a, b = _random_pair(rng, kappa)
        legs = [ph_chain._Leg(a, b, kappa, s, complex(r, 0.0)) for s in (1, -1) for r in (1, -1)]
        for n in (4, 16, 64):
            g = np.linspace(ph_chain._LOG_MIN, ph_chain._LOG_MAX, n + 1)
            lo0, lo1 = (v.ravel() for v in np.meshgrid(g[:-1], g[:-1], indexing="ij"))
            li = np.repeat(np.arange(len(legs)), lo0.size)
            lo0, lo1 = np.tile(lo0, len(legs)), np.tile(lo1, len(legs))
            w = np.full(lo0.size, g[1] - g[0])
            plain = ph_chain._cell_bounds(legs, li, lo0, lo1, w, w, kappa)
            tight = ph_chain._cell_bounds(legs, li, lo0, lo1, w, w, kappa, tight_root=True)
            for k in (0, 2, 3):  # upper, length, flyable
                assert np.array_equal(plain[k], tight[k])
            assert not np.any(plain[1] & ~tight[1])
            more += int(np.count_nonzero(tight[1] & ~plain[1]))
    assert more > 0


@pytest.mark.parametrize(
    ("speeds", "what"),
    [
        ((0.0, 1.0), "speeds"),
        ((2.0, 1.0), "speeds"),
        ((1.0, math.inf), "speeds"),
        ((math.nan, 2.0), "speeds"),
        (3.0, "speeds"),
        ((1.0, 2.0, 3.0), "speeds"),
        ((True, 2.0), "speeds"),
        ((0.5, np.True_), "speeds"),
        (("0.5", 2.0), "speeds"),
    ],
)
def test_bad_speeds(speeds, what):
    with pytest.raises(ValueError, match=what):
        ph_chain.no_flyable_quintic(Pose(0, 0, 0), Pose(1, 0, 0), 0.25, speeds)


def test_bad_poses():
    with pytest.raises(ValueError, match=r"start and end coincide at \(1.0, 2.0\)"):
        ph_chain.no_flyable_quintic(Pose(1, 2, 0), Pose(1, 2, 1), 0.25, (1.0, 2.0))
    with pytest.raises(ValueError, match="end must be a Pose"):
        ph_chain.no_flyable_quintic(Pose(0, 0, 0), (1.0, 0.0, 0.0), 0.25, (1.0, 2.0))
    with pytest.raises(ValueError, match="start must be a Pose"):
        ph_chain.no_flyable_quintic(None, Pose(1, 0, 0), 0.25, (1.0, 2.0))


def test_numpy_speeds_are_numbers():
    got = ph_chain.no_flyable_quintic(
        Pose(0, 0, 0), Pose(40, 3, 0), 0.25, (np.float64(1.0), np.int64(400))
    )
    assert got == ph_chain.no_flyable_quintic(Pose(0, 0, 0), Pose(40, 3, 0), 0.25, (1.0, 400.0))


def test_bad_kappa():
    with pytest.raises(ValueError, match="kappa_max"):
        ph_chain.no_flyable_quintic(Pose(0, 0, 0), Pose(1, 0, 0), -1.0, (1.0, 2.0))


def test_waypoint_plan_is_the_one_without_the_proof(monkeypatch):
    # PH_UNFLYABLE_RULE only skips candidates that would be built unflyable: the plan is
    # bit for bit the one that builds them (two_uav_polygons meets such legs).
    from planner.heuristics import cooperative, waypoint
    from planner.heuristics.legs import LegPieces
    from planner.scenario import load_builtin

    sc = load_builtin("two_uav_polygons")
    # Followers fly where the proof's single quintics cannot (PH_WAYPOINT_FOLLOW_RULE), and
    # a flyable follower leaves the proof unasked: without them the single-quintic
    # candidates of the original rule are built and the proof is exercised.
    monkeypatch.setattr(waypoint, "_follower", lambda s, a, b, k: LegPieces((), (a, b), False))
    calls = []
    real = waypoint._no_flyable_ph

    def counted(*args):
        got = real(*args)
        calls.append(got)
        return got

    monkeypatch.setattr(waypoint, "_no_flyable_ph", counted)
    with_proof = cooperative.waypoint_method(sc, "ph")
    assert any(calls)  # the proof did skip candidates
    monkeypatch.setattr(waypoint, "_no_flyable_ph", lambda *args: False)
    without = cooperative.waypoint_method(sc, "ph")
    assert_same_plan(with_proof, without)


def assert_same_plan(a, b) -> None:
    """Two plans are bit for bit the same: status, and every path's length and poses at 200
    arc lengths."""
    assert a.status == b.status
    for u in a.paths:
        p, q = a.paths[u], b.paths[u]
        assert p.length == q.length
        s = np.linspace(0.0, float(p.length), 200)
        assert np.array_equal(p.poses(s), q.poses(s))
