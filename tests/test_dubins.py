"""Dubins paths against hand geometry, brute-force root finding and numerical integration.

The brute-force reference knows nothing of tangent lines or the law of cosines: it flies
the word forward with the closed-form constant-curvature step (complex numbers, written
here), eliminates the last arc by the end heading, and finds every choice of the remaining
free sweeps that lands on the end position by scanning and polishing with scipy.
"""

import itertools
import json
import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, least_squares

from planner.curves import dubins
from planner.curves.dubins import WORDS, DubinsPath
from planner.curves.path import SEGMENT_TYPES, Arc, Line, flatten
from planner.geometry import Pose

TAU = 2.0 * math.pi
_HALF_PI = 0.5 * math.pi
TURN = {"L": 1, "R": -1, "S": 0}

#: The accuracy the module promises for end poses (position and heading).
POSE_TOL = 1e-9
#: Hand-computed values are exact up to a few roundings of O(10) quantities.
HAND_TOL = 1e-12
#: Brute-force roots are polished to ~1e-13 in the sweeps; lengths then agree to ~1e-12 on
#: these O(10) problems, so 1e-9 catches any wrong branch or formula with a wide margin.
BRUTE_TOL = 1e-9
#: Batch and scalar evaluate the same geometry in different floating-point order.
BATCH_TOL = 1e-9
#: solve_ivp (DOP853, rtol = atol = 1e-13) over paths of length <= ~100.
ODE_TOL = 1e-9


# ------------------------------------------------------------------------------------------
# Independent references
# ------------------------------------------------------------------------------------------


def advance(z, h, kappa, length):
    """Complex position and heading after ``length`` at constant ``kappa`` (arrays ok)."""
    if kappa == 0.0:
        return z + length * np.exp(1j * h), h + 0.0 * length
    return z + (np.exp(1j * (h + kappa * length)) - np.exp(1j * h)) / (1j * kappa), (
        h + kappa * length
    )


def heading_gap(a, b):
    return abs(math.remainder(a - b, TAU))


def brute_csc(start, end, word, radii, n=4000):
    """Total lengths of every path of CSC ``word``: scan the first sweep, find where the
    required straight is parallel to the heading, polish with brentq."""
    d1, d3 = TURN[word[0]], TURN[word[2]]
    r1, r3 = radii
    z0, z1 = complex(start.x, start.y), complex(end.x, end.y)

    def straight(s1):
        z, h = advance(z0, start.heading, d1 / r1, r1 * s1)
        s3 = np.mod(d3 * (end.heading - h), TAU)
        tail, _ = advance(0j, h, d3 / r3, r3 * s3)
        w = (z1 - z - tail) * np.exp(-1j * h)  # the straight in the frame of heading h
        return w, s3

    grid = np.linspace(0.0, TAU, n + 1)
    f = straight(grid)[0].imag
    found = []
    for i in np.nonzero(f[:-1] * f[1:] <= 0.0)[0]:
        s1 = brentq(lambda s: straight(s)[0].imag, grid[i], grid[i + 1], xtol=1e-15)
        w, s3 = straight(s1)
        if w.real < -1e-9:  # the tangent would be flown backwards
            continue
        s1 = s1 % TAU
        if any(abs(math.remainder(s1 - s, TAU)) < 1e-9 for s, _ in found):
            continue
        found.append((s1, r1 * s1 + max(w.real, 0.0) + r3 * float(s3)))
    return [total for _, total in found]


def brute_ccc(start, end, word, radii, n=96):
    """Total lengths of every path of CCC ``word``: local minima of the end-position miss over
    a grid of (first, middle) sweeps, polished by least squares."""
    d = TURN[word[0]]
    r1, r2, r3 = radii
    z0, z1 = complex(start.x, start.y), complex(end.x, end.y)

    def miss(s1, s2):
        z, h = advance(z0, start.heading, d / r1, r1 * s1)
        z, h = advance(z, h, -d / r2, r2 * s2)
        s3 = np.mod(d * (end.heading - h), TAU)
        z, _ = advance(z, h, d / r3, r3 * s3)
        return z1 - z, s3

    g = np.linspace(0.0, TAU, n, endpoint=False)
    s1, s2 = np.meshgrid(g, g, indexing="ij")
    m = np.abs(miss(s1, s2)[0])
    is_min = np.ones_like(m, dtype=bool)
    for a in (-1, 0, 1):
        for b in (-1, 0, 1):
            if a or b:
                is_min &= m <= np.roll(np.roll(m, a, axis=0), b, axis=1)
    found = []
    for i, j in zip(*np.nonzero(is_min), strict=True):

        def res(v):
            e = miss(v[0], v[1])[0]
            return [e.real, e.imag]

        sol = least_squares(res, [g[i], g[j]], method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
        e, s3 = miss(sol.x[0], sol.x[1])
        if abs(e) > 1e-10:
            continue
        a1, a2 = sol.x[0] % TAU, sol.x[1] % TAU
        if any(
            abs(math.remainder(a1 - b1, TAU)) < 1e-7 and abs(math.remainder(a2 - b2, TAU)) < 1e-7
            for b1, b2, _ in found
        ):
            continue
        found.append((a1, a2, r1 * a1 + r2 * a2 + r3 * float(s3)))
    return [total for _, _, total in found]


def brute(start, end, word, radii):
    radii = tuple(radii)
    if word[1] == "S":
        return brute_csc(start, end, word, radii)
    return brute_ccc(start, end, word, radii)


def integrate(p: DubinsPath, s_eval):
    """Poses at ``s_eval`` by integrating x' = cos h, y' = sin h, h' = kappa piece by piece."""
    state = np.array([p.start.x, p.start.y, p.start.heading])
    out = np.empty((len(s_eval), 3))
    offset = 0.0
    radii = iter(p.radii)
    for letter, length in zip(p.word, p.lengths, strict=True):
        kappa = 0.0 if letter == "S" else TURN[letter] / next(radii)
        hi = offset + length
        inside = (s_eval >= offset) & (s_eval <= hi)
        if length > 0.0:
            sol = solve_ivp(
                lambda _s, y, k=kappa: [math.cos(y[2]), math.sin(y[2]), k],
                (offset, hi),
                state,
                method="DOP853",
                rtol=1e-13,
                atol=1e-13,
                dense_output=True,
            )
            if inside.any():
                out[inside] = sol.sol(s_eval[inside]).T
            state = sol.y[:, -1]
        offset = hi
    return out, state


def random_pose(rng, box=10.0):
    return Pose(*rng.uniform(-box, box, 2), rng.uniform(-math.pi, math.pi))


def assert_reaches(p, end, tol=POSE_TOL):
    e = p.end
    scale = max(1.0, abs(end.x), abs(end.y))
    assert math.hypot(e.x - end.x, e.y - end.y) <= tol * scale, (p, e, end)
    assert heading_gap(e.heading, end.heading) <= tol, (p, e, end)


poses = st.builds(
    Pose,
    st.floats(-15.0, 15.0),
    st.floats(-15.0, 15.0),
    st.floats(-math.pi, math.pi),
)
radii_st = st.floats(0.5, 4.0)


# ------------------------------------------------------------------------------------------
# Hand-computed cases
# ------------------------------------------------------------------------------------------


def test_straight_ahead_is_the_chord():
    p = dubins.shortest(Pose(0.0, 0.0, 0.0), Pose(7.0, 0.0, 0.0), 2.0)
    assert p.length == pytest.approx(7.0, abs=HAND_TOL)
    assert p.lengths == pytest.approx((0.0, 7.0, 0.0), abs=HAND_TOL)
    assert p.word in ("LSL", "RSR")
    # The same in rotated, translated frames: rounding must not turn a zero arc into a loop.
    for h in np.linspace(-3.0, 3.0, 61):
        start = Pose(3.0, -4.0, h)
        end = Pose(3.0 + 7.0 * math.cos(h), -4.0 + 7.0 * math.sin(h), h)
        for word in ("LSL", "RSR"):
            q = dubins.path(start, end, word, 2.0)
            assert q.length == pytest.approx(7.0, abs=HAND_TOL), (h, word)
            assert_reaches(q, end)
    h = np.linspace(-3.0, 3.0, 1001)
    starts = np.c_[np.full_like(h, 3.0), np.full_like(h, -4.0), h]
    ends = np.c_[3.0 + 7.0 * np.cos(h), -4.0 + 7.0 * np.sin(h), h]
    np.testing.assert_allclose(dubins.lengths(starts, ends, 2.0), 7.0, rtol=0, atol=HAND_TOL)


@pytest.mark.parametrize("side", [1, -1])
def test_u_turn_is_half_a_circle(side):
    r = 1.5
    h = 0.4
    start = Pose(2.0, 1.0, h)
    # Two radii to the side of the start, heading reversed.
    end = Pose(2.0 - side * 2 * r * math.sin(h), 1.0 + side * 2 * r * math.cos(h), h + math.pi)
    p = dubins.shortest(start, end, r)
    assert p.length == pytest.approx(math.pi * r, abs=HAND_TOL)
    # The turn is the last arc; the first circle coincides with it (same side) or touches it
    # at the start (the inner-tangent word), a tie broken by the order of WORDS.
    assert p.word == ("LSL" if side == 1 else "LSR")
    assert p.lengths == pytest.approx((0.0, 0.0, math.pi * r), abs=HAND_TOL)
    assert p.elements[2].direction == side
    assert_reaches(p, end)


def test_rsr_hand_value():
    # North at the origin, south at (10, 0), r = 1: quarter turn, 8 straight, quarter turn.
    p = dubins.shortest(Pose(0.0, 0.0, math.pi / 2), Pose(10.0, 0.0, -math.pi / 2), 1.0)
    assert p.word == "RSR"
    assert p.lengths == pytest.approx((math.pi / 2, 8.0, math.pi / 2), abs=HAND_TOL)


def test_lsl_hand_value_diagonal_tangent():
    # Circles (0, 1) and (3, 4), r = 1: the tangent runs at 45 degrees with length 3 sqrt 2.
    p = dubins.path(Pose(0.0, 0.0, 0.0), Pose(4.0, 4.0, math.pi / 2), "LSL", 1.0)
    assert p.lengths == pytest.approx((math.pi / 4, 3 * math.sqrt(2.0), math.pi / 4), abs=HAND_TOL)


def test_lsl_and_lsr_hand_values_with_unequal_radii():
    # Left circle (0, 1) r1 = 1 from its leftmost point, tangent y = 0, last circle r2 = 2.
    start = Pose(-1.0, 1.0, -math.pi / 2)
    lsl = dubins.path(start, Pose(7.0, 2.0, math.pi / 2), "LSL", (1.0, 2.0))
    assert lsl.lengths == pytest.approx((math.pi / 2, 5.0, math.pi), abs=HAND_TOL)
    lsr = dubins.path(start, Pose(6.0, -2.0, -math.pi / 2), "LSR", (1.0, 2.0))
    assert lsr.lengths == pytest.approx((math.pi / 2, 4.0, math.pi), abs=HAND_TOL)
    assert lsr.radii == (1.0, 2.0)


def test_lrl_hand_value_and_its_mirror():
    # c1 = (0, 1), middle (0, 3), c3 = (-2, 3): half turn, quarter turn back, quarter turn.
    p = dubins.path(Pose(0.0, 0.0, 0.0), Pose(-2.0, 4.0, math.pi), "LRL", 1.0)
    assert p.lengths == pytest.approx((math.pi, math.pi / 2, math.pi / 2), abs=HAND_TOL)
    q = dubins.path(Pose(0.0, 0.0, 0.0), Pose(-2.0, -4.0, -math.pi), "RLR", 1.0)
    assert q.lengths == pytest.approx(p.lengths, abs=HAND_TOL)


def test_touching_circles_give_a_zero_straight():
    # LSR: c1 = (0, 1), c2 = (2, 1) touch at (1, 1); rotated and shifted to add rounding.
    for h in (0.0, 0.7, -2.3):
        c, s = math.cos(h), math.sin(h)
        start = Pose(5.0, -3.0, h)
        end = Pose(5.0 + 2 * c - 2 * s, -3.0 + 2 * s + 2 * c, h)
        p = dubins.path(start, end, "LSR", 1.0)
        assert p.lengths == pytest.approx((math.pi / 2, 0.0, math.pi / 2), abs=HAND_TOL)
        assert_reaches(p, end)


def test_coincident_poses_with_unequal_radii_give_empty_paths():
    # The turning circles touch at the pose itself (internally for LSL, RSR and the CCC
    # words, externally for LSR, RSL): every word stays put, whatever rounding does.
    for h in np.linspace(-3.0, 3.0, 25):
        pose = Pose(2.0, -1.0, h)
        for word in WORDS:
            radii = (1.0, 0.7, 2.5) if word[1] != "S" else (1.0, 2.5)
            p = dubins.path(pose, pose, word, radii)
            assert p.length == pytest.approx(0.0, abs=HAND_TOL), (h, word, p)
            assert_reaches(p, pose)


def test_ccc_at_its_widest():
    # LRL with end circles exactly r1 + 2 r2 + r3 apart: the middle circle sits between them.
    p = dubins.path(Pose(0.0, 0.0, 0.0), Pose(4.0, 0.0, 0.0), "LRL", 1.0)
    assert p.lengths == pytest.approx((math.pi / 2, math.pi, math.pi / 2), abs=HAND_TOL)
    with pytest.raises(ValueError, match="LRL"):
        dubins.path(Pose(0.0, 0.0, 0.0), Pose(4.001, 0.0, 0.0), "LRL", 1.0)


def test_coincident_poses():
    for end in (Pose(1.0, 2.0, 0.3), Pose(1.0, 2.0, 0.3 + TAU)):
        p = dubins.shortest(Pose(1.0, 2.0, 0.3), end, 1.0)
        assert p.length == 0.0
        assert_reaches(p, end)
    assert dubins.lengths([[1.0, 2.0, 0.3]], [[1.0, 2.0, 0.3 - TAU]], 1.0)[0] == 0.0


# ------------------------------------------------------------------------------------------
# Brute force
# ------------------------------------------------------------------------------------------


def brute_cases(seed, count, box):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield random_pose(rng, box), random_pose(rng, box), tuple(rng.uniform(0.5, 3.0, 3))


@pytest.mark.parametrize("seed, box", [(1, 4.0), (2, 10.0)])
def test_every_word_matches_brute_force_with_unequal_radii(seed, box):
    feasible = {w: 0 for w in WORDS}
    for start, end, r in brute_cases(seed, 8, box):
        for word in WORDS:
            radii = r if word[1] != "S" else (r[0], r[2])
            ref = brute(start, end, word, radii)
            if not ref:
                with pytest.raises(ValueError, match=word):
                    dubins.path(start, end, word, radii)
                continue
            p = dubins.path(start, end, word, radii)
            feasible[word] += 1
            assert p.length == pytest.approx(min(ref), abs=BRUTE_TOL), (start, end, word, radii)
            assert_reaches(p, end)
    # The sample exercises every word, feasible at least once.
    assert all(feasible.values()), feasible


def test_shortest_is_the_minimum_over_all_words_by_brute_force():
    rng = np.random.default_rng(7)
    words_seen = set()
    for _ in range(12):
        start, end = random_pose(rng, 5.0), random_pose(rng, 5.0)
        r = float(rng.uniform(0.7, 2.0))
        per_word = {w: brute(start, end, w, (r,) * (3 if w[1] != "S" else 2)) for w in WORDS}
        ref = min(min(v) for v in per_word.values() if v)
        p = dubins.shortest(start, end, r)
        assert p.length == pytest.approx(ref, abs=BRUTE_TOL)
        assert min(per_word[p.word]) == pytest.approx(ref, abs=BRUTE_TOL)
        words_seen.add(p.word)
        cands = dubins.candidates(start, end, r)
        assert {c.word for c in cands} == {w for w, v in per_word.items() if v}
    assert len(words_seen) >= 3, words_seen


def test_end_pose_by_numerical_integration():
    rng = np.random.default_rng(11)
    for _ in range(4):
        start, end = random_pose(rng, 6.0), random_pose(rng, 6.0)
        r = tuple(rng.uniform(0.6, 2.5, 3))
        for word in WORDS:
            radii = r if word[1] != "S" else r[:2]
            try:
                p = dubins.path(start, end, word, radii)
            except ValueError:
                continue
            s = np.linspace(0.0, p.length, 23)
            ref, final = integrate(p, s)
            got = p.poses(s)
            assert np.max(np.hypot(*(got[:, :2] - ref[:, :2]).T)) <= ODE_TOL
            assert np.max(np.abs(np.remainder(got[:, 2] - ref[:, 2] + math.pi, TAU) - math.pi)) <= (
                ODE_TOL
            )
            assert math.hypot(final[0] - end.x, final[1] - end.y) <= ODE_TOL
            assert heading_gap(final[2], end.heading) <= ODE_TOL


# ------------------------------------------------------------------------------------------
# Batch lengths
# ------------------------------------------------------------------------------------------


def test_batch_lengths_equal_scalar_shortest():
    rng = np.random.default_rng(3)
    n = 1500
    starts = np.c_[rng.uniform(-8, 8, (n, 2)), rng.uniform(-4, 4, n)]
    ends = np.c_[rng.uniform(-8, 8, (n, 2)), rng.uniform(-4, 4, n)]
    radius = rng.uniform(0.3, 4.0, n)
    batch = dubins.lengths(starts, ends, radius)
    scalar = np.array(
        [
            dubins.shortest(Pose(*a), Pose(*b), r).length
            for a, b, r in zip(starts, ends, radius, strict=True)
        ]
    )
    np.testing.assert_allclose(batch, scalar, rtol=0, atol=BATCH_TOL)
    one = dubins.lengths(starts, ends, 1.3)
    scalar1 = np.array(
        [dubins.shortest(Pose(*a), Pose(*b), 1.3).length for a, b in zip(starts, ends, strict=True)]
    )
    np.testing.assert_allclose(one, scalar1, rtol=0, atol=BATCH_TOL)


def test_batch_lengths_on_degenerate_pairs():
    # Straight ahead, U-turns, coincident, touching circles: the cases with special handling.
    rows = []
    for h in (0.0, 0.7, -2.3, math.pi):
        c, s = math.cos(h), math.sin(h)
        rows.append(([1.0, 2.0, h], [1.0 + 5 * c, 2.0 + 5 * s, h]))
        rows.append(([1.0, 2.0, h], [1.0 - 2 * s, 2.0 + 2 * c, h + math.pi]))
        rows.append(([1.0, 2.0, h], [1.0 + 2 * s, 2.0 - 2 * c, h - math.pi]))
        rows.append(([1.0, 2.0, h], [1.0, 2.0, h]))
        rows.append(([1.0, 2.0, h], [1.0 + 2 * c - 2 * s, 2.0 + 2 * s + 2 * c, h]))
        rows.append(([1.0, 2.0, h], [1.0 + 4 * c, 2.0 + 4 * s, h]))
    starts = np.array([a for a, _ in rows])
    ends = np.array([b for _, b in rows])
    batch = dubins.lengths(starts, ends, 1.0)
    scalar = [dubins.shortest(Pose(*a), Pose(*b), 1.0).length for a, b in rows]
    np.testing.assert_allclose(batch, scalar, rtol=0, atol=BATCH_TOL)
    np.testing.assert_allclose(batch[:4], [5.0, math.pi, math.pi, 0.0], atol=HAND_TOL)


def test_batch_lengths_empty_and_shape_errors():
    assert dubins.lengths(np.empty((0, 3)), np.empty((0, 3)), 1.0).shape == (0,)
    with pytest.raises(ValueError, match="starts"):
        dubins.lengths(np.zeros((4, 2)), np.zeros((4, 3)), 1.0)
    with pytest.raises(ValueError, match="ends"):
        dubins.lengths(np.zeros((4, 3)), np.zeros(3), 1.0)
    with pytest.raises(ValueError, match="same shape"):
        dubins.lengths(np.zeros((4, 3)), np.zeros((5, 3)), 1.0)
    with pytest.raises(ValueError, match="radius"):
        dubins.lengths(np.zeros((4, 3)), np.zeros((4, 3)), np.ones(3))
    with pytest.raises(ValueError, match="radius"):
        dubins.lengths(np.zeros((4, 3)), np.zeros((4, 3)), 0.0)
    with pytest.raises(ValueError, match="radius"):
        dubins.lengths(np.zeros((2, 3)), np.zeros((2, 3)), [1.0, -1.0])
    with pytest.raises(ValueError, match="finite"):
        dubins.lengths([[0.0, 0.0, np.nan]], [[1.0, 0.0, 0.0]], 1.0)
    with pytest.raises(ValueError, match="radius"):
        dubins.lengths(np.zeros((2, 3)), np.zeros((2, 3)), "1.0")
    with pytest.raises(ValueError, match="starts"):
        dubins.lengths([["a", 0.0, 0.0]], [[1.0, 0.0, 0.0]], 1.0)


# ------------------------------------------------------------------------------------------
# Properties
# ------------------------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(poses, poses, radii_st, radii_st, radii_st)
def test_every_feasible_word_reaches_the_end_pose_with_unequal_radii(a, b, r1, r2, r3):
    n_feasible = 0
    for word in WORDS:
        radii = (r1, r2, r3) if word[1] != "S" else (r1, r3)
        try:
            p = dubins.path(a, b, word, radii)
        except ValueError as exc:
            assert word in str(exc)
            continue
        n_feasible += 1
        assert p.start == a
        assert_reaches(p, b)
        assert p.length >= math.hypot(b.x - a.x, b.y - a.y) - POSE_TOL
        assert all(v >= 0.0 for v in p.lengths)
    # LSL and RSR have an outer tangent whenever the first and last radii are equal.
    assert n_feasible >= 1 or not math.isclose(r1, r3)


@settings(max_examples=60, deadline=None)
@given(poses, poses, radii_st)
@example(Pose(0.0, 0.0, 1e-15), Pose(0.0, 1e-9, 0.0), 1.0)
def test_shortest_properties(a, b, r):
    p = dubins.shortest(a, b, r)
    cands = dubins.candidates(a, b, r)
    assert {"LSL", "RSR"} <= {c.word for c in cands}
    assert p.length == cands[0].length
    assert all(x.length <= y.length for x, y in zip(cands[:-1], cands[1:], strict=True))
    assert p.length >= math.hypot(b.x - a.x, b.y - a.y) - POSE_TOL
    assert_reaches(p, b)
    # Reversal: the same path flown backwards with headings reversed.
    q = dubins.shortest(b.reversed(), a.reversed(), r)
    assert q.length == pytest.approx(p.length, abs=POSE_TOL)
    back = dubins.path(b.reversed(), a.reversed(), dubins.reversed_word(p.word), p.radii[::-1])
    assert back.length == pytest.approx(p.length, abs=POSE_TOL)
    # When the middle piece of LSL, RSR, RLR or LRL nearly vanishes, the end circles nearly
    # coincide and the path is one loop whose split between its first and last arcs is
    # fixed by a direction between centres a distance L apart: a heading error e moves it
    # by e r / L.  Below L = 1e-6 r round-off in the inputs decides the split (a=(0,0,1e-15),
    # b=(0,1e-9,0): LRL splits pi/2 + 3pi/2 one way, 1.3e-7 differently the other), so the
    # mirrored split is asserted only where it is determined to POSE_TOL.  (LSR and RSL
    # with a vanishing straight are tangent circles, a well-conditioned split.)
    if p.word not in ("LSR", "RSL") and p.lengths[1] < 1e-6 * r:
        return
    assert back.lengths == pytest.approx(p.lengths[::-1], abs=POSE_TOL)


@settings(max_examples=40, deadline=None)
@given(poses, poses, radii_st, st.floats(0.1, 10.0), st.floats(-math.pi, math.pi))
def test_similarity_invariance(a, b, r, scale, angle):
    c, s = math.cos(angle), math.sin(angle)

    def move(p):
        return Pose(
            scale * (c * p.x - s * p.y) + 3.0, scale * (s * p.x + c * p.y) - 1.0, p.heading + angle
        )

    base = dubins.shortest(a, b, r).length
    moved = dubins.shortest(move(a), move(b), scale * r).length
    assert moved == pytest.approx(scale * base, abs=1e-8 * max(1.0, scale * base))


@settings(max_examples=40, deadline=None)
@given(poses, poses, radii_st, radii_st, radii_st)
def test_reversal_symmetry_per_word_with_unequal_radii(a, b, r1, r2, r3):
    for word in WORDS:
        radii = (r1, r2, r3) if word[1] != "S" else (r1, r3)
        try:
            p = dubins.path(a, b, word, radii)
        except ValueError:
            with pytest.raises(ValueError):
                dubins.path(b.reversed(), a.reversed(), dubins.reversed_word(word), radii[::-1])
            continue
        q = dubins.path(b.reversed(), a.reversed(), dubins.reversed_word(word), radii[::-1])
        assert q.length == pytest.approx(p.length, abs=POSE_TOL)


def test_reversed_word_map():
    assert [dubins.reversed_word(w) for w in WORDS] == ["RSR", "LSR", "RSL", "LSL", "LRL", "RLR"]


def random_paths(seed, count):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        a, b = random_pose(rng, 6.0), random_pose(rng, 6.0)
        word = WORDS[rng.integers(len(WORDS))]
        radii = tuple(rng.uniform(0.5, 3.0, 3 if word[1] != "S" else 2))
        try:
            out.append(dubins.path(a, b, word, radii))
        except ValueError:
            continue
    return out


def test_poses_continuous_and_curvature_per_piece():
    delta = 1e-7
    for p in random_paths(5, 40):
        offsets = np.concatenate([[0.0], np.cumsum(p.lengths)])
        rmin = min(p.radii)
        # Across each joint the pose moves by at most the arc length between the samples.
        for knot in offsets[1:-1]:
            lo, hi = max(0.0, knot - delta), min(p.length, knot + delta)
            a, b = p.poses([lo, hi])
            assert math.hypot(*(b[:2] - a[:2])) <= (hi - lo) * (1 + 1e-6) + 1e-12
            assert heading_gap(a[2], b[2]) <= (hi - lo) / rmin * (1 + 1e-6) + 1e-12
        radii = iter(p.radii)
        for i, letter in enumerate(p.word):
            kappa = 0.0 if letter == "S" else TURN[letter] / next(radii)
            if p.lengths[i] < 1e-6:
                continue
            s = np.linspace(offsets[i], offsets[i + 1], 9)[1:-1]
            np.testing.assert_array_equal(p.curvature(s), kappa)
            # Heading changes at rate kappa inside the piece (independent of curvature()).
            h = np.unwrap(p.poses(s)[:, 2])
            np.testing.assert_allclose(np.diff(h) / np.diff(s), kappa, atol=1e-9)


def test_elements_are_lines_and_arcs_with_the_given_radii():
    for p in random_paths(6, 30):
        assert len(p.elements) == 3
        assert flatten(p) == list(p.elements)
        radii = iter(p.radii)
        for letter, el, length in zip(p.word, p.elements, p.lengths, strict=True):
            assert el.length == length
            if letter == "S":
                assert isinstance(el, Line)
            else:
                assert isinstance(el, Arc)
                assert el.direction == TURN[letter]
                assert el.radius == pytest.approx(next(radii), rel=1e-15)
        # Each element starts where the previous ends.
        for x, y in zip(p.elements[:-1], p.elements[1:], strict=True):
            assert x.end == y.start
        assert p.start == p.elements[0].start
        assert p.end == p.elements[-1].end


def test_enlarging_radii_changes_length_continuously():
    checked = 0
    for p in random_paths(8, 30):
        for i in range(len(p.radii)):
            lengths = []
            for eps in (1e-4, 1e-5, 1e-6):
                radii = list(p.radii)
                radii[i] += eps
                try:
                    q = dubins.path(p.start, p.end, p.word, radii, min_radius=min(p.radii))
                except ValueError:
                    break
                assert_reaches(q, p.end)
                lengths.append(q.length - p.length)
            else:
                # Differences shrink linearly: difference quotients agree.
                d1, d2, d3 = (lengths[k] / e for k, e in enumerate((1e-4, 1e-5, 1e-6)))
                assert abs(d3 - d2) <= 1e-2 * max(1.0, abs(d2)) + 1e-3
                assert abs(d2 - d1) <= 1e-1 * max(1.0, abs(d1)) + 1e-2
                checked += 1
    assert checked >= 30


def test_min_radius_is_enforced():
    a, b = Pose(0.0, 0.0, 0.0), Pose(10.0, 3.0, 1.0)
    dubins.path(a, b, "LSR", (2.0, 3.0), min_radius=2.0)
    with pytest.raises(ValueError, match=r"radii\[0\].*minimum radius"):
        dubins.path(a, b, "LSR", (1.9, 3.0), min_radius=2.0)
    with pytest.raises(ValueError, match="min_radius"):
        dubins.path(a, b, "LSR", (1.9, 3.0), min_radius=-1.0)


# ------------------------------------------------------------------------------------------
# Errors and serialisation
# ------------------------------------------------------------------------------------------


def test_bad_input_errors():
    a, b = Pose(0.0, 0.0, 0.0), Pose(5.0, 1.0, 0.5)
    for bad in (0.0, -1.0, math.inf, math.nan, "one", "2.0", True, None):
        with pytest.raises(ValueError, match="radius"):
            dubins.shortest(a, b, bad)
        with pytest.raises(ValueError, match="radi"):
            dubins.path(a, b, "LSL", bad)
        with pytest.raises(ValueError, match="radius"):
            dubins.candidates(a, b, bad)
    with pytest.raises(ValueError, match=r"radii\[1\]"):
        dubins.path(a, b, "LSL", (1.0, 0.0))
    with pytest.raises(ValueError, match="LSL, LSR, RSL, RSR, RLR, LRL"):
        dubins.path(a, b, "LLL", 1.0)
    with pytest.raises(ValueError, match="word"):
        dubins.path(a, b, "lsl", 1.0)
    with pytest.raises(ValueError, match="2 numbers"):
        dubins.path(a, b, "LSR", (1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="3 numbers"):
        dubins.path(a, b, "RLR", (1.0, 1.0))
    with pytest.raises(ValueError, match="start"):
        dubins.path([0.0, 0.0], b, "LSL", 1.0)
    with pytest.raises(ValueError, match="lengths"):
        DubinsPath(a, "LSL", (1.0, 1.0), (1.0, -1.0, 0.0))
    with pytest.raises(ValueError, match="lengths"):
        DubinsPath(a, "LSL", (1.0, 1.0), (1.0, 1.0))


def test_infeasible_words_name_the_word_and_reason():
    a = Pose(0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="'LSR'.*inner tangent"):
        dubins.path(a, Pose(0.0, 0.5, 0.0), "LSR", 1.0)
    with pytest.raises(ValueError, match="'RSL'.*inner tangent"):
        dubins.path(a, Pose(0.0, -0.5, 0.0), "RSL", 1.0)
    with pytest.raises(ValueError, match="'LRL'.*more than"):
        dubins.path(a, Pose(100.0, 0.0, 0.0), "LRL", 1.0)
    # Concentric circles of radii 5 and 1 have no common tangent.
    with pytest.raises(ValueError, match="'LSL'.*outer tangent"):
        dubins.path(a, Pose(1.0, 5.0, math.pi / 2), "LSL", (5.0, 1.0))
    with pytest.raises(ValueError, match="'LRL'.*less than"):
        dubins.path(a, Pose(1.0, 5.0, math.pi / 2), "LRL", (5.0, 1.0, 1.0))


def test_dict_round_trip():
    for p in random_paths(12, 12):
        d = json.loads(json.dumps(p.to_dict()))
        assert d["type"] == "dubins"
        assert set(d) == {"type", "start", "word", "radii", "lengths"}
        q = SEGMENT_TYPES["dubins"](d)
        assert q == p
        np.testing.assert_array_equal(
            q.poses([0.0, p.length / 2, p.length]), p.poses([0.0, p.length / 2, p.length])
        )
    with pytest.raises(ValueError, match="lengths"):
        DubinsPath.from_dict({"type": "dubins", "start": [0, 0, 0], "word": "LSL", "radii": [1, 1]})


def test_shortest_with_radii_is_the_brute_force_minimum_over_words():
    rng = np.random.default_rng(7)
    for _ in range(200):
        start = Pose(*rng.uniform(-5.0, 5.0, 2), rng.uniform(-math.pi, math.pi))
        end = Pose(*rng.uniform(-5.0, 5.0, 2), rng.uniform(-math.pi, math.pi))
        r1, r2, r3 = rng.uniform(0.2, 3.0, 3)
        brute = []
        for w in WORDS:
            try:
                brute.append(dubins.path(start, end, w, (r1, r3) if w[1] == "S" else (r1, r2, r3)))
            except ValueError:
                continue
        best = min(brute, key=lambda p: p.length)
        got = dubins.shortest_with_radii(start, end, (r1, r2, r3))
        assert got.length <= best.length * (1.0 + BRUTE_TOL)
        assert got.length == pytest.approx(best.length, rel=BRUTE_TOL)
        assert got.radii == ((r1, r3) if got.word[1] == "S" else (r1, r2, r3))
        assert dubins.path(start, end, got.word, got.radii).lengths == got.lengths
    with pytest.raises(ValueError, match="radii_by_position must be 3 numbers"):
        dubins.shortest_with_radii(Pose(0, 0, 0), Pose(1, 0, 0), (1.0, 1.0))


def test_batch_turning_is_the_arcs_length_over_the_radius():
    # Reference: the scalar shortest path's own pieces (arcs only, straight excluded).
    rng = np.random.default_rng(11)
    n = 400
    starts = np.column_stack([rng.uniform(-20, 20, (n, 2)), rng.uniform(-4, 4, n)])
    ends = np.column_stack([rng.uniform(-20, 20, (n, 2)), rng.uniform(-4, 4, n)])
    ends[:40, :2] = starts[:40, :2] + rng.normal(0.0, 1e-3, (40, 2))  # near-coincident ends
    r = 3.0
    summary = dubins.lengths_and_turning(starts, ends, r)
    assert np.array_equal(summary.length, dubins.lengths(starts, ends, r))
    for i in range(n):
        p = dubins.shortest(Pose(*starts[i]), Pose(*ends[i]), r)
        arcs = sum(L for L, rr in zip(p.lengths, p.arc_radii, strict=True) if rr != math.inf)
        assert summary.turning[i] == pytest.approx(arcs / r, abs=1e-12)
        assert summary.length[i] == pytest.approx(p.length, abs=1e-12)
    with pytest.raises(ValueError, match="radius"):
        dubins.lengths_and_turning(starts, ends, 0.0)


# ------------------------------------------------------------------------------------------
# Small batches (row by row) and large ones (vectorised) against the scalar shortest
# ------------------------------------------------------------------------------------------

#: The vectorised path works in units of the radius and in another floating-point order
#: than the scalar kernels; on these O(100) problems its turning agrees to ~1e-13 rad.
TURNING_TOL = 1e-10


def _mixed_pairs(seed, n_random=1400):
    """Seeded random pose pairs plus every degenerate family with special handling: the
    same pose, straight ahead, pure turns (end on the first turning circle), U-turns,
    touching circles, and near pairs where a CCC word is shortest.  Returns starts, ends
    ``(N, 3)`` and per-row radii ``(N,)``."""
    rng = np.random.default_rng(seed)
    starts, ends, radii = [], [], []

    def add(a, b, r):
        starts.append(a)
        ends.append(b)
        radii.append(r)

    for _ in range(n_random):
        a = [*rng.uniform(-60, 60, 2), rng.uniform(-7, 7)]
        b = [*rng.uniform(-60, 60, 2), rng.uniform(-7, 7)]
        add(a, b, rng.uniform(0.5, 15.0))
    for _ in range(120):
        x, y, h = *rng.uniform(-30, 30, 2), rng.uniform(-4, 4)
        r = rng.uniform(0.5, 10.0)
        c, s = math.cos(h), math.sin(h)
        add([x, y, h], [x, y, h], r)  # coincident poses
        add([x, y, h], [x, y, h + TAU], r)  # coincident up to a full turn of heading
        add([x, y, h], [x + 7 * r * c, y + 7 * r * s, h], r)  # straight ahead
        for d in (1, -1):
            th = rng.uniform(0.05, TAU - 0.05)  # pure turn of d th on the start circle
            cx, cy = x - d * r * s, y + d * r * c
            ang = h - d * _HALF_PI + d * th
            add([x, y, h], [cx + r * math.cos(ang), cy + r * math.sin(ang), h + d * th], r)
            add([x, y, h], [x - 2 * d * r * s, y + 2 * d * r * c, h + math.pi], r)  # U-turn
            # Outer circles touching: a quarter turn, a zero straight, a quarter turn.
            add([x, y, h], [x + 2 * r * c - 2 * d * r * s, y + 2 * r * s + 2 * d * r * c, h], r)
        for _ in range(3):  # near pairs: the end circles close, where CCC words win
            q = rng.uniform(-1.5, 1.5, 2) * r
            add([x, y, h], [x + q[0], y + q[1], h + rng.uniform(-4, 4)], r)
    return np.array(starts), np.array(ends), np.array(radii)


def _scalar_reference(starts, ends, radius):
    """Length, turning and CCC flag of ``shortest`` for every row (radius per row)."""
    out = []
    for a, b, r in zip(starts, ends, radius, strict=True):
        p = dubins.shortest(a, b, r)
        arcs = sum(L for L, rr in zip(p.lengths, p.arc_radii, strict=True) if rr != math.inf)
        out.append((p.length, arcs / float(r), p.word[1] != "S"))
    length, turning, ccc = zip(*out, strict=True)
    return np.array(length), np.array(turning), np.array(ccc)


@pytest.mark.parametrize("per_row", [False, True])
def test_small_batches_equal_scalar_shortest_bit_for_bit(per_row):
    starts, ends, radii = _mixed_pairs(21)
    assert len(starts) >= 2000
    radius = radii if per_row else 2.5
    ref_len, ref_turn, ccc = _scalar_reference(
        starts, ends, radii if per_row else np.full(len(starts), 2.5)
    )
    assert ccc.sum() >= 50  # the pairs exercise the CCC words too
    got_len = np.empty(len(starts))
    got_turn = np.empty(len(starts))
    got_only = np.empty(len(starts))
    at = 0
    for size in itertools.cycle(range(1, dubins.SMALL_BATCH)):  # every small size
        if at >= len(starts):
            break
        sl = slice(at, at + size)
        r = radius[sl] if per_row else radius
        s = dubins.lengths_and_turning(starts[sl], ends[sl], r)
        got_len[sl], got_turn[sl] = s.length, s.turning
        got_only[sl] = dubins.lengths(starts[sl], ends[sl], r)
        assert not s.length.flags.writeable and not s.turning.flags.writeable
        at += size
    assert np.array_equal(got_len, ref_len)
    assert np.array_equal(got_only, ref_len)
    assert np.array_equal(got_turn, ref_turn)


@pytest.mark.parametrize("per_row", [False, True])
def test_large_batches_agree_with_scalar_shortest(per_row):
    starts, ends, radii = _mixed_pairs(22)
    radius = radii if per_row else 2.5
    ref_len, ref_turn, _ = _scalar_reference(
        starts, ends, radii if per_row else np.full(len(starts), 2.5)
    )
    s = dubins.lengths_and_turning(starts, ends, radius)
    np.testing.assert_allclose(s.length, ref_len, rtol=0, atol=BATCH_TOL)
    np.testing.assert_allclose(s.turning, ref_turn, rtol=0, atol=TURNING_TOL)
    assert np.array_equal(dubins.lengths(starts, ends, radius), s.length)
    # Either side of the crossover, the same rows give the same results to rounding.
    for n in (dubins.SMALL_BATCH - 1, dubins.SMALL_BATCH):
        r = radius[:n] if per_row else radius
        part = dubins.lengths_and_turning(starts[:n], ends[:n], r)
        np.testing.assert_allclose(part.length, ref_len[:n], rtol=0, atol=BATCH_TOL)
        np.testing.assert_allclose(part.turning, ref_turn[:n], rtol=0, atol=TURNING_TOL)


def test_small_batches_validate_like_large_ones():
    for n in (1, dubins.SMALL_BATCH + 5):
        z = np.zeros((n, 3))
        for f in (dubins.lengths, dubins.lengths_and_turning):
            with pytest.raises(ValueError, match="radius must be finite and > 0"):
                f(z, z, np.r_[np.ones(n - 1), -1.0])
            with pytest.raises(ValueError, match="radius must be finite and > 0"):
                f(z, z, np.r_[np.ones(n - 1), np.inf])
            with pytest.raises(ValueError, match="finite"):
                f(z, np.r_[z[:-1], [[0.0, np.nan, 0.0]]], 1.0)
            with pytest.raises(ValueError, match="same shape"):
                f(z, z[:-1] if n > 1 else np.zeros((2, 3)), 1.0)
            with pytest.raises(ValueError, match=r"radius must be a number or have shape"):
                f(z, z, np.ones(n + 1))
    s = dubins.lengths_and_turning(np.empty((0, 3)), np.empty((0, 3)), 1.0)
    assert s.length.shape == s.turning.shape == (0,)


def test_forced_vectorised_rows_do_not_depend_on_the_batch():
    # rowwise=False: every row has the vectorised geometry's numbers whatever the batch's
    # size (a single row too), so rows remembered from batches of different sizes agree.
    starts, ends, radii = _mixed_pairs(23)
    whole = dubins.lengths_and_turning(starts, ends, radii, rowwise=False)
    ref_len, ref_turn, _ = _scalar_reference(starts, ends, radii)
    np.testing.assert_allclose(whole.length, ref_len, rtol=0, atol=BATCH_TOL)
    np.testing.assert_allclose(whole.turning, ref_turn, rtol=0, atol=TURNING_TOL)
    rng = np.random.default_rng(5)
    for n in (1, 2, 3, 7, 16, dubins.SMALL_BATCH - 1, dubins.SMALL_BATCH, 100):
        rows = rng.choice(len(starts), n, replace=False)
        part = dubins.lengths_and_turning(starts[rows], ends[rows], radii[rows], rowwise=False)
        assert np.array_equal(part.length, whole.length[rows])
        assert np.array_equal(part.turning, whole.turning[rows])
        one_radius = dubins.lengths_and_turning(starts[rows], ends[rows], 2.5, rowwise=False)
        alone = [
            dubins.lengths_and_turning(starts[[k]], ends[[k]], 2.5, rowwise=False) for k in rows
        ]
        assert np.array_equal(one_radius.length, [s.length[0] for s in alone])
        assert np.array_equal(one_radius.turning, [s.turning[0] for s in alone])
    empty = dubins.lengths_and_turning(np.empty((0, 3)), np.empty((0, 3)), 1.0, rowwise=False)
    assert empty.length.shape == empty.turning.shape == (0,)


def test_forced_rowwise_rows_are_scalar_shortest_bit_for_bit():
    starts, ends, radii = _mixed_pairs(24)
    s = dubins.lengths_and_turning(starts, ends, radii, rowwise=True)
    assert len(starts) > dubins.SMALL_BATCH
    ref_len, ref_turn, _ = _scalar_reference(starts, ends, radii)
    assert np.array_equal(s.length, ref_len)
    assert np.array_equal(s.turning, ref_turn)


@pytest.mark.parametrize("bad", [0, 1, "yes", 1.0])
def test_rowwise_must_be_none_or_a_bool(bad):
    z = np.zeros((3, 3))
    with pytest.raises(ValueError, match="rowwise must be None, True or False"):
        dubins.lengths_and_turning(z, z, 1.0, rowwise=bad)


# ------------------------------------------------------------------------------------------
# Fused kernels and element-free evaluation against the per-word / per-element references
# ------------------------------------------------------------------------------------------

_CSC_DIRS = ((1, 1), (1, -1), (-1, 1), (-1, -1))  # LSL, LSR, RSL, RSR
_CCC_DIRS = (-1, 1)  # RLR, LRL


def _normal(h):
    return np.array([-math.sin(h), math.cos(h)])


def fused_cases(seed, count):
    """Pose pairs (as dx, dy, h0, h1) and radii (r1, r2, r3), random and built to sit on the
    kernels' branch points: circles touching for an inner or outer tangent, coincident end
    circles, CCC triangles at their flat limits, headings a full or half turn apart, tiny
    and large offsets.  The built ones land there only to rounding, which is the point: the
    snapping branches are taken on one side or the other."""
    rng = np.random.default_rng(seed)
    for t in range(count):
        r1, r2, r3 = (float(v) for v in 10.0 ** rng.uniform(-1.0, 1.5, 3))
        if t % 2:
            r2 = r3 = r1  # the equal-radius case of shortest() and the stretch
        h0 = float(rng.uniform(-7.0, 7.0))
        h1 = float(rng.uniform(-7.0, 7.0))
        kind = t % 8
        if kind == 0:  # random offset of a random scale
            dx, dy = (float(v) for v in rng.normal(0.0, 10.0 ** rng.uniform(-3.0, 3.0), 2))
        else:
            d1, d2 = _CSC_DIRS[int(rng.integers(4))]
            c1 = r1 * d1 * _normal(h0)
            rr = r3
            gap = {
                1: r1 + rr,  # inner tangent at its limit
                2: abs(r1 - rr),  # outer tangent at its limit
                3: 0.0,  # coincident circles
                4: r1 + 2.0 * r2 + rr,  # CCC at its widest
                5: abs(r1 - rr) + 1e-13,  # just past a limit
                6: float(rng.uniform(0.0, 2.0 * (r1 + r2 + rr))),  # CCC range
                7: r1 + rr,
            }[kind]
            if kind == 7:
                h1 = h0 + math.pi * float(rng.integers(-2, 3))
            u = float(rng.uniform(-math.pi, math.pi))
            c2 = c1 + gap * np.array([math.cos(u), math.sin(u)])
            dx, dy = (float(v) for v in c2 - d2 * rr * _normal(h1))
        yield dx, dy, h0, h1, (r1, r2, r3)


def test_fused_word_kernels_equal_the_per_word_kernels_bit_for_bit():
    # csc_words / ccc_words promise the floats of csc_pieces / ccc_pieces, word for word.
    branches = set()
    for dx, dy, h0, h1, (r1, r2, r3) in fused_cases(11, 6000):
        sn0, cs0, sn1, cs1 = math.sin(h0), math.cos(h0), math.sin(h1), math.cos(h1)
        ref = [
            dubins.csc_pieces(d1, d2, dx, dy, h0, h1, sn0, cs0, sn1, cs1, r1, r3)
            for d1, d2 in _CSC_DIRS
        ]
        ref += [
            dubins.ccc_pieces(d, dx, dy, h0, h1, sn0, cs0, sn1, cs1, r1, r2, r3) for d in _CCC_DIRS
        ]
        got = dubins.csc_words(dx, dy, h0, h1, sn0, cs0, sn1, cs1, r1, r3)
        got += dubins.ccc_words(dx, dy, h0, h1, sn0, cs0, sn1, cs1, r1, r2, r3)
        assert got == ref, (dx, dy, h0, h1, r1, r2, r3)
        for p in ref:
            branches.add("infeasible" if p[0] == math.inf else "zero" if p[1] == 0.0 else "ok")
    # The cases reach the infeasible words and the zero-length middles (touching circles).
    assert branches == {"infeasible", "zero", "ok"}


def test_all_word_pieces_equal_word_pieces_bit_for_bit():
    for dx, dy, h0, h1, (r, _, _) in fused_cases(12, 4000):
        a = Pose(3.0, -2.0, h0)
        b = Pose(3.0 + dx, -2.0 + dy, h1)
        ref = [dubins.word_pieces(w, a, b, (r,) * (3 if w[1] != "S" else 2)) for w in WORDS]
        # word_pieces measures from b - a: the same offsets as all_word_pieces.
        assert dubins.all_word_pieces(a, b, r) == ref


def test_shortest_length_and_turning_are_those_of_the_shortest_path():
    for dx, dy, h0, h1, (r, _, _) in fused_cases(13, 3000):
        a = Pose(-1.0, 4.0, h0)
        b = Pose(-1.0 + dx, 4.0 + dy, h1)
        p = dubins.shortest(a, b, r)
        length, turning = dubins.shortest_length_and_turning(a, b, r)
        assert length == p.length
        arcs = p.length if p.word[1] != "S" else p.lengths[0] + p.lengths[2]
        assert turning == arcs / r


def _element_reference(p):
    """``p``'s end and poses through its Line / Arc elements and a Chain of them."""
    from planner.curves.path import Chain

    fresh = dubins.path_from_pieces(p.start, p.word, p.radii, p.lengths)
    return fresh.elements[2].end, Chain(fresh.elements)


def test_end_and_poses_equal_those_of_the_elements_bit_for_bit():
    rng = np.random.default_rng(14)
    cases = 0
    for dx, dy, h0, h1, (r1, r2, r3) in fused_cases(14, 1500):
        a = Pose(7.0, 1.0, h0)
        b = Pose(7.0 + dx, 1.0 + dy, h1)
        for word in WORDS:
            radii = (r1, r2, r3) if word[1] != "S" else (r1, r3)
            pieces = dubins.word_pieces(word, a, b, radii)
            if pieces[0] == math.inf:
                continue
            p = dubins.path_from_pieces(a, word, radii, pieces)
            end, chain = _element_reference(p)
            assert (p.end.x, p.end.y, p.end.heading) == (end.x, end.y, end.heading)
            joints = np.cumsum(p.lengths)
            s = np.concatenate([[0.0, p.length], joints, rng.uniform(0.0, p.length, 4)])
            assert np.array_equal(p.poses(s), chain.poses(s)), (word, p)
            cases += 1
    assert cases > 3000
    # A path of zero length has no pieces with length: its poses are the chain's too.
    z = dubins.shortest(Pose(1.0, 2.0, 0.3), Pose(1.0, 2.0, 0.3), 1.0)
    assert z.length == 0.0
    assert np.array_equal(z.poses([0.0]), _element_reference(z)[1].poses([0.0]))


def test_end_is_cached_and_unchanged_by_building_the_elements():
    p = dubins.shortest(Pose(0.0, 0.0, 0.4), Pose(12.0, -5.0, 2.9), 2.0)
    first = p.end
    assert p.end is first
    _ = p.elements
    assert p.end == p.elements[2].end


def _unpruned_shortest(dx, dy, h0, h1, r):
    """The minimum over all six words' pieces (ties to the first), nothing skipped."""
    best_i, best_len, best = 0, math.inf, None
    for i, p in enumerate(dubins.all_word_pieces(Pose(0.0, 0.0, h0), Pose(dx, dy, h1), r)):
        total = p[0] + p[1] + p[2]
        if total < best_len:
            best_i, best_len, best = i, total, p
    return best_i, best_len, best


def short_leg_cases(seed, count):
    """Pose pairs within a few radii (where CCC words exist and compete) and the
    degenerate ones of :func:`fused_cases`, all arcs of one radius."""
    rng = np.random.default_rng(seed)
    for dx, dy, h0, h1, (r, _, _) in fused_cases(seed, count):
        yield dx, dy, h0, h1, r
        dist = r * float(rng.uniform(0.0, 6.0))
        u = float(rng.uniform(-4.0, 4.0))
        yield (
            dist * math.cos(u),
            dist * math.sin(u),
            float(rng.uniform(-7.0, 7.0)),
            float(rng.uniform(-7.0, 7.0)),
            r,
        )


def test_skipping_ccc_words_by_their_bound_never_changes_the_shortest_path():
    # _shortest_word_at measures the CCC words only when _ccc_length_bound leaves them a
    # chance; shortest() and shortest_length_and_turning must still be the unpruned minimum.
    skipped = 0
    for dx, dy, h0, h1, r in short_leg_cases(41, 30000):
        want = _unpruned_shortest(dx, dy, h0, h1, r)
        assert dubins._shortest_word_at(dx, dy, h0, h1, r) == want, (dx, dy, h0, h1, r)
        p = dubins.shortest(Pose(0.0, 0.0, h0), Pose(dx, dy, h1), r)
        assert (dubins.WORDS.index(p.word), p.lengths) == (want[0], want[2])
        sn0, cs0, sn1, cs1 = math.sin(h0), math.cos(h0), math.sin(h1), math.cos(h1)
        if want[1] < dubins._ccc_length_bound(dx, dy, sn0, cs0, sn1, cs1, r):
            skipped += 1
    assert skipped > 1000  # the skip is exercised, not vacuous


def test_ccc_length_bound_holds_for_every_ccc_word_that_beats_the_csc_words():
    # The lemma behind the skip, checked on the computed lengths: a CCC word shorter than
    # every CSC word is at least the bound (less the rounding slack), unless the shortest
    # CSC word has no straight: two touching arcs are also a CCC path with an empty arc, the
    # same path, which either word may win by an ulp (the skip measures all those).
    wins = ties = 0
    for dx, dy, h0, h1, r in short_leg_cases(42, 30000):
        pieces = dubins.all_word_pieces(Pose(0.0, 0.0, h0), Pose(dx, dy, h1), r)
        totals = [p[0] + p[1] + p[2] for p in pieces]
        k = min(range(4), key=lambda i: totals[i])
        ccc = min(totals[4:])
        if ccc < totals[k]:
            slack = dubins.CCC_BOUND_SLACK * (r + abs(dx) + abs(dy))
            if pieces[k][1] <= slack:
                ties += 1  # not skipped: the CCC words are measured
                continue
            sn0, cs0, sn1, cs1 = math.sin(h0), math.cos(h0), math.sin(h1), math.cos(h1)
            bound = dubins._ccc_length_bound(dx, dy, sn0, cs0, sn1, cs1, r)
            assert ccc >= bound - slack, (dx, dy, h0, h1, r, ccc, bound)
            wins += 1
    assert wins > 1000 and ties > 0
