"""The clearance screen on sampled pieces (PH quintics, other curves) against independent
references: dense arc-length samples of the piece (its own Path protocol, through the
inverse arc length the screen no longer uses), each sampled local minimum polished by
bounded Brent minimisation in arc length.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.curves import ph
from planner.curves.bezier import BezierCurve
from planner.curves.path import Chain
from planner.geometry import Pose
from planner.heuristics import clearance as cl
from planner.heuristics.clearance import SCREEN_SAMPLES_PER_RADIUS, clearances

#: Dense arc-length samples of the reference: their minimum is within ``L / DENSE / 2`` of
#: the true one (1-Lipschitz in arc length), the bracket each polish starts from.
DENSE = 20000
#: Each sampled local minimum of the reference is polished by this many rounds of this
#: many arc-length samples across its bracket (two sample spacings), each shrinking it by
#: ~100: after 5 rounds the bracket is ~1e-14 of the length, where the distance, stationary
#: at an interior minimum (even a degenerate, quartic one), is exact to rounding.
POLISH_ROUNDS = 5
POLISH_POINTS = 201
#: Two exact minima, computed along different routes (power-form critical points against
#: arc-length Brent polishing), agree to rounding of coordinates of this scale: a few
#: hundred ulps of the curve's extent (the same budget as test_ph.ROUND_OFF).
EXACT_RTOL = 1e-12


def _scale(seg) -> float:
    cp = np.asarray(seg.control_points)
    return max(1.0, float(np.max(np.abs(cp))))


def reference(seg, centres: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """``(dense, polished, h)``: per centre ``(K,)`` the minimum over :data:`DENSE`
    arc-length samples, that minimum polished in each sampled local minimum's bracket, and
    the sample spacing ``h`` (the true minimum is within ``h / 2`` below ``dense``, and at
    most ``polished``)."""
    length = float(seg.length)
    s = np.linspace(0.0, length, DENSE + 1)
    p = seg.poses(s)[:, :2]
    dist = np.hypot(p[:, None, 0] - centres[:, 0], p[:, None, 1] - centres[:, 1])
    dense = dist.min(axis=0)
    polished = dense.copy()
    padded = np.pad(dist, ((1, 1), (0, 0)), constant_values=np.inf)
    local = (dist <= padded[:-2]) & (dist <= padded[2:])
    u = np.linspace(0.0, 1.0, POLISH_POINTS)
    for k in range(len(centres)):
        # Only local minima that could hold the global one (within the Lipschitz slack).
        for i in np.flatnonzero(local[:, k] & (dist[:, k] <= dense[k] + length / DENSE)):
            lo, hi = s[max(i - 1, 0)], s[min(i + 1, DENSE)]
            for _ in range(POLISH_ROUNDS):
                x = lo + (hi - lo) * u
                q = seg.poses(x)[:, :2]
                f = np.hypot(q[:, 0] - centres[k, 0], q[:, 1] - centres[k, 1])
                m = int(np.argmin(f))
                polished[k] = min(polished[k], float(f[m]))
                lo, hi = x[max(m - 1, 0)], x[min(m + 1, POLISH_POINTS - 1)]
    return dense, polished, length / DENSE


def _random_preimage(rng: np.random.Generator) -> ph.PHQuintic:
    w = rng.normal(size=3) + 1j * rng.normal(size=3)
    return ph.PHQuintic(*(2.0 * w), complex(*rng.uniform(-30.0, 30.0, 2)))


def _random_hermite(rng: np.random.Generator) -> ph.PHQuintic:
    a = Pose(*rng.uniform(-20.0, 20.0, 2), rng.uniform(-math.pi, math.pi))
    b = Pose(*rng.uniform(-20.0, 20.0, 2), rng.uniform(-math.pi, math.pi))
    speeds = tuple(rng.uniform(0.3, 2.0, 2) * math.dist((a.x, a.y), (b.x, b.y)))
    # Every one of the four interpolants: the loops and cusps as well as the good one.
    return ph.quintic_hermite_solutions(a, b, speeds)[int(rng.integers(4))]


def _circles(seg, rng: np.random.Generator, k: int) -> np.ndarray:
    """``k`` centres about the piece: most near its control polygon, a few at its centres
    of curvature (where the distance's critical points are degenerate)."""
    cp = np.asarray(seg.control_points)
    lo, hi = cp.min(axis=0) - 5.0, cp.max(axis=0) + 5.0
    centres = rng.uniform(lo, hi, (k, 2))
    for j in range(min(3, k)):
        t = np.array([rng.uniform(0.05, 0.95)])
        kappa = float(seg.curvature_at(t)[0])
        if abs(kappa) < 1e-3:
            continue
        r = seg.point(t)[0]
        tangent = seg.hodograph(t)[0] / float(seg.parametric_speed(t)[0])
        normal = np.array([-tangent[1], tangent[0]])
        centres[j] = r + normal / kappa
    return centres


def _near_tangent_radii(polished: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Radii for the first half of the circles within a relative 1e-3 .. 1e-8 of touching
    (either side); the rest random, some far."""
    k = len(polished)
    rel = rng.choice([-1e-3, -1e-6, -1e-8, 1e-8, 1e-6, 1e-3], k)
    return np.where(np.arange(k) < k // 2, polished * (1.0 + rel), rng.uniform(0.5, 8.0, k))


def _near_circles(seg, centres: np.ndarray) -> tuple[np.ndarray, tuple]:
    """The centres not on the piece (a circle there would have a radius ~0, and the
    screen's grid would be absurdly fine) and their :func:`reference`."""
    dense, polished, h = reference(seg, centres)
    keep = polished > 0.05
    return centres[keep], (dense[keep], polished[keep], h)


def _check_piece(seg, centres, radii, ref, exact=(), smallest=None) -> None:
    """The documented guarantees of :func:`clearances` on one sampled piece, against its
    :func:`reference` ``ref``."""
    dense, polished, h = ref
    gaps = clearances(seg, centres, radii, exact, smallest)
    d = gaps + radii
    tol = EXACT_RTOL * _scale(seg)
    # Attained by a point of the piece: never below the true minimum (which is at least
    # dense - h / 2 and at most polished).
    assert np.all(d >= np.minimum(polished, dense - 0.5 * h) - tol)
    spacing = (float(np.min(radii)) if smallest is None else smallest) / SCREEN_SAMPLES_PER_RADIUS
    exact_mask = np.zeros(len(radii), dtype=bool)
    exact_mask[list(exact)] = True
    # Within the screen's spacing / 2 of the true minimum, and exact where the circle is
    # near (not certainly clear at that slack) or asked for.
    assert np.all(d <= polished + 0.5 * spacing + tol)
    # Exact where asked, and wherever the circle is entered or touched; a circle left at
    # its sampled value is clear by at least spacing / 2 there, so certainly clear.
    resolved = exact_mask | (polished - radii <= tol)
    assert np.all(np.abs(d - polished)[resolved] <= tol)
    assert np.all((d <= dense + tol)[resolved])
    sampled = np.abs(d - polished) > tol
    assert np.all(gaps[sampled] > 0.0)
    assert np.all(polished[gaps >= 0.0] - radii[gaps >= 0.0] >= -tol)


@pytest.mark.parametrize("make", [_random_preimage, _random_hermite], ids=["preimage", "hermite"])
def test_ph_clearances_match_dense_reference(make) -> None:
    rng = np.random.default_rng(61 if make is _random_preimage else 62)
    for _ in range(25):
        seg = make(rng)
        centres, ref = _near_circles(seg, _circles(seg, rng, 10))
        radii = _near_tangent_radii(ref[1], rng)
        _check_piece(seg, centres, radii, ref)
        _check_piece(seg, centres, radii, ref, smallest=2.0)


def test_ph_near_tangent_circles_get_the_sign_right() -> None:
    """Circles within 1e-8 (relative) of touching the piece, inside and outside: the screen
    resolves them exactly, so the sign of the clearance is the reference's."""
    rng = np.random.default_rng(63)
    for _ in range(25):
        seg = _random_hermite(rng)
        centres, (_, polished, _) = _near_circles(seg, _circles(seg, rng, 8))
        side = np.where(np.arange(len(polished)) % 2 == 0, -1.0, 1.0)
        radii = polished * (1.0 + 1e-8 * side)
        gaps = clearances(seg, centres, radii)
        assert np.all(np.sign(gaps) == -side)


def test_ph_exact_circles_are_resolved_even_when_far() -> None:
    rng = np.random.default_rng(64)
    for _ in range(20):
        seg = _random_preimage(rng)
        centres = _circles(seg, rng, 8)
        centres[4:] += rng.normal(scale=40.0, size=(4, 2))  # far away
        centres, ref = _near_circles(seg, centres)
        _check_piece(seg, centres, np.full(len(centres), 0.5), ref, exact=range(len(centres)))


@pytest.mark.parametrize(
    "preimage",
    [
        # w linear: r'(t) quadratic, r(t) a cubic (the distance polynomial drops to degree 5).
        (1.0 + 1.0j, 1.5 + 0.0j, 2.0 - 1.0j),
        # ... to within rounding of its coefficients.
        (1.0 + 1.0j, 1.5 + 1e-13j, 2.0 - 1.0j),
        # straight, with w real: a line walked at non-uniform speed.
        (1.0, 2.5, 1.5),
        # straight and stopping on the way (w passes through 0): a cusp.
        (1.0, -1.0, 1.0),
    ],
    ids=["cubic", "nearly-cubic", "straight", "cusp"],
)
def test_ph_degenerate_pieces(preimage) -> None:
    rng = np.random.default_rng(65)
    seg = ph.PHQuintic(*preimage, 3.0 - 2.0j)
    centres, ref = _near_circles(seg, _circles(seg, rng, 12))
    _check_piece(seg, centres, _near_tangent_radii(ref[1], rng), ref)
    _check_piece(seg, centres, np.full(len(centres), 1.0), ref, exact=range(len(centres)))


def test_ph_chain_is_the_minimum_over_its_pieces() -> None:
    rng = np.random.default_rng(66)
    poses = [
        Pose(0.0, 0.0, 0.3),
        Pose(12.0, 4.0, -0.5),
        Pose(20.0, -6.0, 1.2),
        Pose(9.0, -14.0, 3.0),
    ]
    legs = [ph.quintic_hermite(a, b) for a, b in zip(poses[:-1], poses[1:], strict=True)]
    chain = Chain(legs)
    centres = rng.uniform([-5.0, -20.0], [25.0, 10.0], (15, 2))
    refs = np.array([reference(leg, centres)[1] for leg in legs]).min(axis=0)
    keep = refs > 0.05
    centres, refs = centres[keep], refs[keep]
    radii = _near_tangent_radii(refs, rng)
    gaps = clearances(chain, centres, radii, exact=range(len(radii)))
    tol = EXACT_RTOL * max(_scale(leg) for leg in legs)
    assert np.all(np.abs(gaps + radii - refs) <= tol)


def test_other_sampled_pieces_still_screened_in_arc_length() -> None:
    """A piece that is not a PH quintic (a generic Bézier curve) keeps the arc-length
    sampling and its refinement: attained, within spacing / 2, clear means not entered."""
    rng = np.random.default_rng(67)
    for _ in range(4):
        seg = BezierCurve(rng.uniform(-10.0, 10.0, (4, 2)))
        cp = np.asarray(seg.control_points)
        centres = rng.uniform(cp.min(axis=0) - 3.0, cp.max(axis=0) + 3.0, (8, 2))
        centres, (dense, polished, h) = _near_circles(seg, centres)
        radii = _near_tangent_radii(polished, rng)
        gaps = clearances(seg, centres, radii)
        d = gaps + radii
        spacing = float(np.min(radii)) / SCREEN_SAMPLES_PER_RADIUS
        tol = EXACT_RTOL * _scale(seg)
        assert np.all(d >= np.minimum(polished, dense - 0.5 * h) - tol)
        assert np.all(d <= polished + 0.5 * spacing + tol)
        assert np.all(polished[gaps >= 0.0] - radii[gaps >= 0.0] >= -tol)


def test_ph_tiny_circles_on_the_piece_are_entered_at_any_spacing() -> None:
    """Circles of radius 1e-3 centred on the piece, at a coarse spacing (``smallest`` far
    above their radius): the distance falls linearly to 0 at each centre, the case where
    the screen's Lipschitz argument is tight, so a sample spacing above the speed bound's
    (e.g. one from the length, where the parametric speed exceeds it) would call some of
    them clear.  Every one is entered, by its radius."""
    rng = np.random.default_rng(68)
    for _ in range(10):
        a = Pose(0.0, 0.0, rng.uniform(-math.pi, math.pi))
        b = Pose(*rng.uniform(5.0, 15.0, 2), rng.uniform(-math.pi, math.pi))
        # Very unequal end speeds: the parametric speed ranges far about its mean (the length).
        seg = ph.quintic_hermite(a, b, (rng.uniform(0.5, 2.0), rng.uniform(30.0, 60.0)))
        centres = seg.point(np.linspace(0.0, 1.0, 2001))
        radii = np.full(len(centres), 1e-3)
        gaps = clearances(seg, centres, radii, smallest=4.0)
        assert np.all(np.abs(gaps + radii) <= EXACT_RTOL * _scale(seg))


def test_line_and_arc_distances_many_at_once() -> None:
    # clearances() measures all lines and all arcs of a path in one array each.  Every
    # element is the distance to that piece: against the pieces' own dense samples (from
    # Line / Arc poses, an independent evaluation), never below them by more than rounding
    # and within the sampling error above; centres on an arc's centre, at its start and on
    # a line's start included.
    from planner.curves.path import Arc, Line
    from planner.heuristics.clearance import _arcs_distances, _lines_distances

    rng = np.random.default_rng(8)
    lines = [(*rng.uniform(-20, 20, 2), rng.uniform(-4, 4), rng.uniform(0, 15)) for _ in range(25)]
    arcs = [
        (
            *rng.uniform(-20, 20, 2),
            rng.uniform(-4, 4),
            rng.choice([-1, 1]) * rng.uniform(0.05, 2),
            rng.uniform(0, 20),
        )
        for _ in range(25)
    ]
    pts = rng.uniform(-25, 25, (200, 2))
    x, y, h, k, _ = arcs[0]
    centre = (x - np.sin(h) / k, y + np.cos(h) / k)
    pts = np.vstack([pts, centre, [x, y], [lines[0][0], lines[0][1]]])
    px, py = pts[:, 0], pts[:, 1]
    n = 20001
    for got, pieces in (
        (_lines_distances(px, py, lines), [Line(Pose(a, b, c), d) for a, b, c, d in lines]),
        (_arcs_distances(px, py, arcs), [Arc(Pose(a, b, c), kk, d) for a, b, c, kk, d in arcs]),
    ):
        for row, piece in zip(got, pieces, strict=True):
            q = piece.poses(np.linspace(0.0, piece.length, n))[:, :2]
            dense = np.hypot(q[:, None, 0] - px, q[:, None, 1] - py).min(axis=0)
            assert np.all(row <= dense + 1e-12 * (1.0 + dense))
            assert np.all(row >= dense - 0.5 * piece.length / (n - 1) - 1e-12)


def _random_quintic(rng: np.random.Generator) -> ph.PHQuintic:
    a, b = (Pose(*rng.uniform(0.0, 50.0, 2), float(rng.uniform(-3.0, 3.0))) for _ in range(2))
    speeds = None if rng.random() < 0.4 else tuple(rng.uniform(3.0, 120.0, 2))
    return ph.quintic_hermite(a, b, speeds)


#: The chained PH distances evaluate the critical points of all pieces by one matrix product
#: where the per-piece routine takes one per piece; BLAS may round a product's row
#: differently with the batch's shape (OpenBLAS does for a one-row product).  Each row is a
#: 6-term Bernstein sum with non-negative weights summing to 1, so its rounding is within
#: 6 ulps of the control points' extent from the first one, and the distance (1-Lipschitz
#: in the point) adds its own rounding: 8 ulps of (extent + distance) bound the difference.
CHAIN_ROUNDING = 8.0 * np.finfo(float).eps


def test_ph_chain_distances_are_the_per_piece_values() -> None:
    # The same values as the least over the pieces of the per-piece routine: bit for bit
    # but for the critical points' matrix product (CHAIN_ROUNDING), which makes nearly all
    # of them bit for bit anyway (asserted, so a real difference in the gathering shows).
    rng = np.random.default_rng(1)
    same = total = 0
    for _ in range(200):
        segs = [_random_quintic(rng) for _ in range(int(rng.integers(2, 7)))]
        k = int(rng.integers(1, 25))
        centres = rng.uniform(-5.0, 55.0, (k, 2))
        radii = rng.uniform(0.5, 8.0, k)
        exact = rng.random(k) < 0.2
        spacing = float(radii.min()) / cl.SCREEN_SAMPLES_PER_RADIUS
        want = np.full(k, np.inf)
        for seg in segs:
            want = np.minimum(
                want, cl._ph_distances(seg, centres[:, 0], centres[:, 1], radii, spacing, exact)
            )
        got = cl._ph_chain_distances(segs, centres[:, 0], centres[:, 1], radii, spacing, exact)
        extent = max(
            float(np.abs(seg.control_points - seg.control_points[0]).max()) for seg in segs
        )
        assert np.all(np.abs(got - want) <= CHAIN_ROUNDING * (extent + want))
        same += int(np.sum(got == want))
        total += k
    assert same >= 0.99 * total
