"""PH quintics (planar and spatial) against independent references.

References are computed from the Bézier control points with the textbook Bernstein sum
(never from the preimage the code works with), by Gauss–Legendre / adaptive quadrature, by
finite differences and by brute-force search.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy import ndimage
from scipy.integrate import quad
from scipy.optimize import minimize_scalar
from scipy.special import comb

from planner.curves import ph
from planner.curves.path import SEGMENT_TYPES, Path
from planner.geometry import Pose, Pose3

#: Quantities that are equal in exact arithmetic, computed along different routes
#: (a few hundred ulps relative to the curve's scale).
ROUND_OFF = 1e-12
#: The brief's accuracy for closed-form length against quadrature.
LENGTH_RTOL = 1e-10
#: End poses of every interpolant must meet the chain joint tolerance of path.py.
POSE_TOL = 1e-9
#: Finite differences with step FD_STEP: five-point stencils (planar) have truncation
#: ~h**4 |r^(6)|, central ones (spatial) ~h**2 |r^(4)|, and rounding is ~eps |r| / h**2;
#: together within ~1e-7 relative on the curves used here.
FD_STEP = 2e-4
FD_RTOL = 1e-6
#: Dense sampling of |kappa| under-estimates the maximum by O(dt**2 |kappa''|), below this
#: relative amount for 20001 samples on the curves used here.
SAMPLED_MAX_RTOL = 1e-6

GAUSS_X, GAUSS_W = np.polynomial.legendre.leggauss(64)
GAUSS_X = 0.5 * (GAUSS_X + 1.0)
GAUSS_W = 0.5 * GAUSS_W


def bernstein_sum(c: np.ndarray, t: np.ndarray) -> np.ndarray:
    n = c.shape[0] - 1
    k = np.arange(n + 1)
    t = np.atleast_1d(t)
    basis = comb(n, k)[None, :] * (1.0 - t[:, None]) ** (n - k) * t[:, None] ** k
    return np.tensordot(basis, c, axes=(1, 0))


def derivative_cp(cp: np.ndarray) -> np.ndarray:
    return (cp.shape[0] - 1) * np.diff(cp, axis=0)


def speed_from_cp(cp: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.linalg.norm(bernstein_sum(derivative_cp(cp), t), axis=1)


def curvature_from_cp(cp: np.ndarray, t: np.ndarray) -> np.ndarray:
    d1 = bernstein_sum(derivative_cp(cp), t)
    d2 = bernstein_sum(derivative_cp(derivative_cp(cp)), t)
    return (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.hypot(d1[:, 0], d1[:, 1]) ** 3


def gauss_length(cp: np.ndarray) -> float:
    # |r'| of a PH quintic is a quartic polynomial: 64-point Gauss–Legendre is exact.
    return float(speed_from_cp(cp, GAUSS_X) @ GAUSS_W)


def absolute_rotation_quad(cp: np.ndarray) -> float:
    """integral |kappa| sigma dt by adaptive quadrature, from the control points."""

    def integrand(t: float) -> float:
        tt = np.array([t])
        return abs(float(curvature_from_cp(cp, tt)[0] * speed_from_cp(cp, tt)[0]))

    value, _ = quad(integrand, 0.0, 1.0, epsabs=1e-12, epsrel=1e-12, limit=2000)
    return value


def max_abs_curvature_reference(curve: ph.PHQuintic) -> float:
    """Bracket on a grid in t and refine each local maximum with a bounded minimiser."""
    t = np.linspace(0.0, 1.0, 2001)
    k = np.abs(curve.curvature_at(t))
    best = max(k[0], k[-1])
    for i in range(1, t.size - 1):
        if k[i] >= k[i - 1] and k[i] >= k[i + 1]:
            res = minimize_scalar(
                lambda x: -abs(float(curve.curvature_at([x])[0])),
                bounds=(t[i - 1], t[i + 1]),
                method="bounded",
                options={"xatol": 1e-14},
            )
            best = max(best, -res.fun, k[i])
    return float(best)


HERMITE_CASES = [
    (Pose(0.0, 0.0, 0.3), Pose(10.0, 4.0, -1.0), None),
    (Pose(5.0, 5.0, math.pi / 2), Pose(10.0, 40.0, math.pi / 2), None),
    (Pose(0.0, 0.0, 0.0), Pose(3.0, 1.0, math.pi), (8.0, 5.0)),  # U-turn
    (Pose(-2.0, 7.0, 2.5), Pose(4.0, -3.0, -2.9), (1.0, 20.0)),
    (Pose(0.0, 0.0, 0.0), Pose(10.0, 0.5, 0.1), (2.0, 3.0)),
    (Pose(100.0, 200.0, -3.0), Pose(130.0, 180.0, 1.0), None),
]
CASE_IDS = ["generic", "offset", "u-turn", "unequal", "near-straight", "far"]


def check_interpolates(curve: ph.PHQuintic, start: Pose, end: Pose, speeds) -> None:
    cp = curve.control_points
    np.testing.assert_allclose(cp[0], start.position, atol=POSE_TOL, rtol=0)
    np.testing.assert_allclose(cp[5], end.position, atol=POSE_TOL * max(1, abs(end.x)), rtol=0)
    a, b = speeds if speeds is not None else (math.dist(start.position, end.position),) * 2
    np.testing.assert_allclose(5 * (cp[1] - cp[0]), a * start.direction, atol=ROUND_OFF * a)
    np.testing.assert_allclose(5 * (cp[5] - cp[4]), b * end.direction, atol=ROUND_OFF * b)
    for got, want in ((curve.start, start), (curve.end, end)):
        assert math.dist((got.x, got.y), (want.x, want.y)) <= POSE_TOL * max(1, abs(want.x))
        assert abs(math.remainder(got.heading - want.heading, 2 * math.pi)) <= POSE_TOL


# ---------------------------------------------------------------------------------------
# the curve itself


@pytest.mark.parametrize(("start", "end", "speeds"), HERMITE_CASES, ids=CASE_IDS)
def test_hermite_solutions_interpolate_and_are_pythagorean(start, end, speeds) -> None:
    sols = ph.quintic_hermite_solutions(start, end, speeds)
    assert len(sols) == 4
    cps = [s.control_points for s in sols]
    for i in range(4):
        for j in range(i):
            assert np.max(np.abs(cps[i] - cps[j])) > 1e-6  # four distinct curves
    t = np.linspace(0.0, 1.0, 257)
    for curve in sols:
        check_interpolates(curve, start, end, speeds)
        cp = curve.control_points
        h = bernstein_sum(derivative_cp(cp), t)
        sigma = curve.parametric_speed(t)
        scale = np.max(sigma) ** 2
        np.testing.assert_allclose(h[:, 0] ** 2 + h[:, 1] ** 2, sigma**2, atol=ROUND_OFF * scale)
        np.testing.assert_allclose(
            bernstein_sum(curve.speed_coefficients, t), sigma, atol=ROUND_OFF * np.max(sigma)
        )
        np.testing.assert_allclose(curve.hodograph(t), h, atol=ROUND_OFF * np.max(sigma))
        assert curve.length == pytest.approx(gauss_length(cp), rel=LENGTH_RTOL)
        assert curve.length == pytest.approx(float(curve.arc_length([1.0])[0]), rel=ROUND_OFF)


@pytest.mark.parametrize(("start", "end", "speeds"), HERMITE_CASES, ids=CASE_IDS)
def test_chosen_solution_has_least_absolute_rotation(start, end, speeds) -> None:
    sols = ph.quintic_hermite_solutions(start, end, speeds)
    rotations = [absolute_rotation_quad(s.control_points) for s in sols]
    for s, r in zip(sols, rotations, strict=True):
        assert s.absolute_rotation == pytest.approx(r, rel=1e-8, abs=1e-9)
    chosen = ph.quintic_hermite(start, end, speeds)
    assert chosen.absolute_rotation == pytest.approx(min(rotations), rel=1e-8)
    assert any(chosen == s for s in sols)
    # Absolute rotation is at least the net heading change.
    net = abs(math.remainder(end.heading - start.heading, 2 * math.pi))
    assert chosen.absolute_rotation >= net - 1e-12


@pytest.mark.parametrize(("start", "end", "speeds"), HERMITE_CASES[:4], ids=CASE_IDS[:4])
def test_curvature_at_matches_finite_differences(start, end, speeds) -> None:
    for curve in ph.quintic_hermite_solutions(start, end, speeds)[:2]:
        t = np.linspace(0.05, 0.95, 19)
        h = FD_STEP
        p = [curve.point(t + k * h) for k in (-2, -1, 0, 1, 2)]
        # Fourth-order five-point stencils: some solutions turn sharply near a cusp.
        d1 = (-p[4] + 8 * p[3] - 8 * p[1] + p[0]) / (12 * h)
        d2 = (-p[4] + 16 * p[3] - 30 * p[2] + 16 * p[1] - p[0]) / (12 * h**2)
        k_fd = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.hypot(d1[:, 0], d1[:, 1]) ** 3
        k = curve.curvature_at(t)
        np.testing.assert_allclose(k, k_fd, rtol=FD_RTOL, atol=FD_RTOL * np.max(np.abs(k)))
        np.testing.assert_allclose(
            k,
            curvature_from_cp(curve.control_points, t),
            rtol=1e-10,
            atol=ROUND_OFF * np.max(np.abs(k)),
        )


def test_path_protocol_in_arc_length() -> None:
    start, end, speeds = HERMITE_CASES[0]
    curve = ph.quintic_hermite(start, end, speeds)
    assert isinstance(curve, Path)
    s = np.linspace(0.0, curve.length, 51)
    t = curve.parameter_at(s)
    assert np.all(np.diff(t) > 0) and t[0] == 0.0 and t[-1] == pytest.approx(1.0, abs=1e-15)
    # arc_length is the integral of sigma: check against scipy quad at a few t.
    for ti in t[1:-1:10]:
        ref, _ = quad(lambda x: float(curve.parametric_speed([x])[0]), 0.0, ti, epsrel=1e-13)
        assert float(curve.arc_length([ti])[0]) == pytest.approx(ref, rel=1e-12)
    np.testing.assert_allclose(curve.arc_length(t), s, atol=1e-13 * curve.length, rtol=0)
    poses = curve.poses(s)
    np.testing.assert_allclose(poses[0], curve.start.to_array(), atol=ROUND_OFF)
    np.testing.assert_allclose(poses[-1], curve.end.to_array(), atol=POSE_TOL)
    np.testing.assert_allclose(poses[:, :2], bernstein_sum(curve.control_points, t), atol=1e-12)
    # Curvature in arc length = d heading / ds.
    h = 1e-5
    sm = s[1:-1]
    dtheta = curve.poses(sm + h)[:, 2] - curve.poses(sm - h)[:, 2]
    dtheta = (dtheta + np.pi) % (2 * np.pi) - np.pi
    np.testing.assert_allclose(curve.curvature(sm), dtheta / (2 * h), atol=1e-6)


def test_parameter_at_converges_tightly() -> None:
    curve = ph.quintic_hermite_solutions(*HERMITE_CASES[2][:2], HERMITE_CASES[2][2])[1]
    s = np.linspace(0.0, curve.length, 1001)
    t = curve.parameter_at(s)
    # |S(t) - s| / sigma is the parameter error; 1e-13 is the brief's target.
    err = np.abs(curve.arc_length(t) - s) / curve.parametric_speed(t)
    assert np.max(err) <= 1e-13


def test_parameter_at_the_ends_is_exact_without_the_table() -> None:
    # S(0) = 0 and S(1) = length: the ends map to t = 0 and 1 exactly, and a query of the
    # ends alone (the joint-curvature checks) builds no arc-length table.
    for start, end, speeds in HERMITE_CASES:
        for curve in ph.quintic_hermite_solutions(start, end, speeds):
            t = curve.parameter_at([curve.length, 0.0, curve.length])
            assert t.tolist() == [1.0, 0.0, 1.0]
            assert "_arc_length_table" not in curve.__dict__
            # Its arc length there is the length, to the residual Newton stops at.
            assert abs(float(curve.arc_length([1.0])[0]) - curve.length) <= 1e-13 * curve.length
            k = curve.curvature([0.0, curve.length])
            assert k.tolist() == curve.curvature_at([0.0, 1.0]).tolist()
            # An interior point among them is found by Newton as before.
            s = np.array([0.0, 0.5 * curve.length, curve.length])
            tt = curve.parameter_at(s)
            assert tt[0] == 0.0 and 0.0 < tt[1] < 1.0
            err = abs(float(curve.arc_length(tt[1:2])[0]) - s[1])
            assert err <= 1e-13 * curve.length


def test_straight_line_case() -> None:
    start = Pose(1.0, 2.0, 0.7)
    end = Pose(1.0 + 10 * math.cos(0.7), 2.0 + 10 * math.sin(0.7), 0.7)
    for speeds in (None, (3.0, 12.0)):
        curve = ph.quintic_hermite(start, end, speeds)
        cp = curve.control_points - start.position
        cross = cp[:, 0] * math.sin(0.7) - cp[:, 1] * math.cos(0.7)
        np.testing.assert_allclose(cross, 0.0, atol=1e-13)
        assert curve.length == pytest.approx(10.0, rel=1e-14)
        assert curve.absolute_rotation == pytest.approx(0.0, abs=1e-12)
        np.testing.assert_allclose(curve.curvature_at(np.linspace(0, 1, 11)), 0.0, atol=1e-13)


def test_max_curvature_matches_grid_and_minimiser() -> None:
    for start, end, speeds in HERMITE_CASES:
        for curve in ph.quintic_hermite_solutions(start, end, speeds):
            ref = max_abs_curvature_reference(curve)
            assert curve.max_curvature == pytest.approx(ref, rel=1e-9)


def test_serialisation_round_trip_and_ph_validation() -> None:
    curve = ph.quintic_hermite(*HERMITE_CASES[3][:2], HERMITE_CASES[3][2])
    d = curve.to_dict()
    assert d["type"] == "ph_quintic" and np.shape(d["control_points"]) == (6, 2)
    again = SEGMENT_TYPES["ph_quintic"](d)
    scale = np.max(np.abs(curve.control_points))
    np.testing.assert_allclose(again.control_points, curve.control_points, atol=1e-14 * scale)
    for a, b in zip(again.preimage, curve.preimage, strict=True):
        # The preimage is defined up to a common sign.
        assert min(abs(a - b), abs(a + b)) <= 1e-13 * abs(b) + 1e-15
    assert again.length == pytest.approx(curve.length, rel=1e-14)
    bad = np.array(d["control_points"])
    bad[2, 1] += 1e-3
    with pytest.raises(ValueError, match="not those of a PH quintic"):
        ph.PHQuintic.from_dict({"type": "ph_quintic", "control_points": bad.tolist()})
    cubic_like = np.array([[0, 0], [1, 0], [2, 1], [3, 1], [4, 0], [5, 0]], dtype=float)
    with pytest.raises(ValueError, match="not those of a PH quintic"):
        ph.PHQuintic.from_dict({"type": "ph_quintic", "control_points": cubic_like.tolist()})
    stalled = bad.copy()
    stalled[1] = stalled[0]
    with pytest.raises(ValueError, match="zero end derivative"):
        ph.PHQuintic.from_control_points(stalled)
    with pytest.raises(ValueError, match="6 finite"):
        ph.PHQuintic.from_control_points(bad[:5])


def test_values_are_frozen_and_validated() -> None:
    curve = ph.quintic_hermite(*HERMITE_CASES[0][:2])
    with pytest.raises(AttributeError):
        curve.w0 = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        curve.control_points[0, 0] = 3.0
    assert curve == ph.PHQuintic(*curve.preimage, curve.p0)
    with pytest.raises(ValueError, match="w0"):
        ph.PHQuintic(0.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="finite"):
        ph.PHQuintic(1.0, complex(np.nan, 0), 1.0)
    p = Pose(0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="chord"):
        ph.quintic_hermite(p, p)
    with pytest.raises(ValueError, match="speeds"):
        ph.quintic_hermite(p, Pose(1.0, 0.0, 0.0), (1.0, -1.0))
    with pytest.raises(ValueError, match="speeds"):
        ph.quintic_hermite(p, Pose(1.0, 0.0, 0.0), (1.0,))
    with pytest.raises(ValueError, match="Pose"):
        ph.quintic_hermite((0, 0, 0), Pose(1.0, 0.0, 0.0))  # type: ignore[arg-type]
    # Coincident ends are fine with explicit speeds (a loop).
    loop = ph.quintic_hermite(p, p, (5.0, 5.0))
    check_interpolates(loop, p, p, (5.0, 5.0))


pose_st = st.builds(
    Pose,
    st.floats(-50, 50),
    st.floats(-50, 50),
    st.floats(-math.pi, math.pi),
)


@settings(max_examples=40, deadline=None)
@given(pose_st, pose_st, st.floats(0.2, 3.0), st.floats(0.2, 3.0))
# Headings of 2.2e-308 make every turning angle underflow (cmath.phase raised there).
@example(
    Pose(0.0, 0.0, 2.2250738585072014e-308), Pose(1.5, 0.0, 2.2250738585072014e-308), 1.5, 1.375
)
def test_property_hermite(start: Pose, end: Pose, fa: float, fb: float) -> None:
    chord = math.dist(start.position, end.position)
    if chord < 1.0:
        return
    speeds = (fa * chord, fb * chord)
    best = ph.quintic_hermite(start, end, speeds)
    check_interpolates(best, start, end, speeds)
    cp = best.control_points
    assert best.length == pytest.approx(gauss_length(cp), rel=LENGTH_RTOL)
    assert best.length >= chord * (1 - 1e-12)
    rots = [s.absolute_rotation for s in ph.quintic_hermite_solutions(start, end, speeds)]
    assert best.absolute_rotation <= min(rots) * (1 + 1e-9) + 1e-12
    t = np.linspace(0, 1, 33)
    h = bernstein_sum(derivative_cp(cp), t)
    sigma = best.parametric_speed(t)
    np.testing.assert_allclose(np.hypot(h[:, 0], h[:, 1]), sigma, rtol=1e-12, atol=1e-12 * chord)


# ---------------------------------------------------------------------------------------
# shortest flyable


def brute_force_flyable(start: Pose, end: Pose, kappa_max: float, n: int = 21):
    """Least length (ratio below 0.999) and least sampled curvature ratio over a grid of
    speeds in the same box as the function under test, over all four branches."""
    scale = max(math.dist(start.position, end.position), 1.0 / kappa_max)
    g = scale * np.geomspace(ph.SPEED_MIN, ph.SPEED_MAX, n)
    t = np.linspace(0.0, 1.0, 4001)
    best_len, best_ratio = math.inf, math.inf
    for a in g:
        for b in g:
            for c in ph.quintic_hermite_solutions(start, end, (a, b)):
                r = np.max(np.abs(c.curvature_at(t))) / kappa_max
                best_ratio = min(best_ratio, r)
                if r <= 0.999:
                    best_len = min(best_len, c.length)
    return best_len, best_ratio


@pytest.mark.parametrize(
    ("start", "end", "kappa_max"),
    [
        (Pose(0.0, 0.0, 0.3), Pose(10.0, 4.0, -1.0), 0.5),
        (Pose(5.0, 5.0, math.pi / 2), Pose(10.0, 40.0, math.pi / 2), 0.2),
        (Pose(0.0, 0.0, 0.0), Pose(20.0, 5.0, 1.0), 0.3),
    ],
)
def test_shortest_flyable_respects_bound_and_beats_grid(start, end, kappa_max) -> None:
    fit = ph.shortest_flyable(start, end, kappa_max)
    assert fit.feasible
    check_interpolates(fit.curve, start, end, fit.curve.speeds)
    t = np.linspace(0.0, 1.0, 20001)
    sampled = np.max(np.abs(curvature_from_cp(fit.curve.control_points, t)))
    assert sampled <= kappa_max * (1 + 1e-12)
    assert fit.max_curvature_ratio == pytest.approx(sampled / kappa_max, rel=SAMPLED_MAX_RTOL)
    assert fit.max_curvature_ratio <= 1.0
    best_len, _ = brute_force_flyable(start, end, kappa_max)
    assert fit.curve.length <= best_len


def test_shortest_flyable_reports_infeasible_with_least_curvature() -> None:
    start, end, kappa_max = Pose(0.0, 0.0, 0.3), Pose(10.0, 4.0, -1.0), 0.05
    fit = ph.shortest_flyable(start, end, kappa_max)
    assert not fit.feasible
    assert isinstance(fit.curve, ph.PHQuintic)
    check_interpolates(fit.curve, start, end, fit.curve.speeds)
    assert fit.max_curvature_ratio == pytest.approx(fit.curve.max_curvature / kappa_max)
    assert fit.max_curvature_ratio > 1.0
    _, best_ratio = brute_force_flyable(start, end, kappa_max, n=11)
    assert fit.max_curvature_ratio <= best_ratio * (1 + SAMPLED_MAX_RTOL)


def test_curve_that_stops_has_unbounded_curvature() -> None:
    # Collinear data at speeds (10, 10): w(t) = sqrt(10) ((1-t)**2 + t**2) - 8 sqrt(10)
    # t (1-t) on the second branch, real, zero at t = 1/2 -+ sqrt(3/20): the curve halts
    # there (straight, but with its heading undefined at the stops).
    start, end = Pose(0.0, 0.0, 0.0), Pose(10.0, 0.0, 0.0)
    regular, halting = ph.quintic_hermite_solutions(start, end, (10.0, 10.0))[:2]
    stops = 0.5 + np.array([-1.0, 1.0]) * math.sqrt(0.15)
    h = bernstein_sum(derivative_cp(halting.control_points), stops)
    np.testing.assert_allclose(h, 0.0, atol=ROUND_OFF * 10.0)
    assert halting.max_curvature == math.inf
    assert halting.length == pytest.approx(10.0, rel=ROUND_OFF)
    t = np.linspace(0.0, 1.0, 257)
    np.testing.assert_allclose(speed_from_cp(regular.control_points, t), 10.0, rtol=ROUND_OFF)
    assert regular.max_curvature == 0.0


@pytest.mark.parametrize("kappa_max", [0.5, 1e-3])
def test_shortest_flyable_collinear_is_the_straight_line(kappa_max) -> None:
    """Also when the chord is far shorter than the turn radius (the speed box of
    0.05 / kappa_max and up then holds only curves that halt or loop)."""
    start = Pose(1.0, 2.0, 0.7)
    end = Pose(1.0 + 10.0 * math.cos(0.7), 2.0 + 10.0 * math.sin(0.7), 0.7)
    fit = ph.shortest_flyable(start, end, kappa_max)
    check_flyable_fit(fit, start, end, kappa_max)
    assert fit.curve.length == pytest.approx(10.0, rel=ROUND_OFF)
    cp = fit.curve.control_points - start.position
    np.testing.assert_allclose(cp[:, 0] * math.sin(0.7) - cp[:, 1] * math.cos(0.7), 0.0, atol=1e-13)
    t = np.linspace(0.0, 1.0, 20001)
    assert np.min(speed_from_cp(fit.curve.control_points, t)) > 1.0  # it never halts


def test_shortest_flyable_validates() -> None:
    with pytest.raises(ValueError, match="kappa_max"):
        ph.shortest_flyable(Pose(0, 0, 0), Pose(1, 0, 0), 0.0)
    with pytest.raises(ValueError, match="kappa_max"):
        ph.shortest_flyable(Pose(0, 0, 0), Pose(1, 0, 0), math.inf)


#: The regression case: its flyable set is a sliver about 1 % wide in ``|d0|`` (near
#: ``(|d0|, |d1|) = (46, 60)`` on the first branch), which a coarse grid of speeds steps
#: over; the original search returned a fit of length 136.98 here, while a 100 x 100 grid
#: over ``[1, 150]**2`` already finds 39.108.
SLIVER_CASE = (Pose(6.0, 5.0, math.radians(80.0)), Pose(26.0, 36.0, math.radians(100.0)), 0.07)
SLIVER_LENGTH_MAX = 39.2
#: ``curvature_at`` on dense samples may exceed the exact maximum (which the fit keeps
#: below ``(1 - 1e-7) kappa_max``) only by rounding.
DENSE_KAPPA_RTOL = 1e-9
#: Brute-force reference for the random cases: log-spaced speeds in the search box.
#: Near-flyable grid points are confirmed by dense sampling (DENSE_SAMPLES) before they
#: count; a grid point that is flyable only to the sampling error is shorter than the true
#: optimum by far less than FLYABLE_RTOL.
BRUTE_GRID = 100
BRUTE_SAMPLES = 33
DENSE_SAMPLES = 4001
FLYABLE_RTOL = 1e-3
RANDOM_FLYABLE_SEED = 20240611
RANDOM_FLYABLE_CASES = 10
#: The random test's second bound per pose pair: just above the shortest local minimum of
#: the maximum curvature over the speed grid, which leaves a thin flyable set (as in
#: SLIVER_CASE) beside broad flyable loops.  Local minima within 5 % of the global one are
#: skipped (that one is the least-curvature search's), and those above three times it
#: (cusp-like spikes) would make every curve flyable.
SLIVER_SLACK = 0.005
LOCAL_MINIMUM_RANGE = (1.05, 3.0)
#: Such cases from that generator (seeds 2 to 5, rounded), on which the original search
#: returned fits 1.06 to 3.9 times longer than the brute-force grid's.
THIN_CASES = [
    (Pose(23.0, 40.1, 2.665), Pose(37.96, 7.33, -0.183), 0.1008),
    (Pose(4.82, 4.7, 1.13), Pose(-4.95, 13.39, 2.194), 0.2823),
    (Pose(7.19, 33.06, 0.105), Pose(14.59, 27.03, -0.436), 0.2601),
    (Pose(17.73, 21.59, -1.307), Pose(21.18, 31.87, 2.332), 0.2855),
    (Pose(17.2, 33.28, 0.234), Pose(11.45, 36.67, 2.012), 0.8721),
    (Pose(25.03, 10.81, 1.157), Pose(40.88, 41.63, -0.227), 0.09681),
]


def hermite_preimage_grid(start: Pose, end: Pose, a: np.ndarray, b: np.ndarray):
    """Farouki & Neff's four Hermite preimages for speed arrays ``a, b (N,)``: three
    ``(4, N)`` complex arrays, written out from the textbook formulas."""
    dp = complex(end.x - start.x, end.y - start.y)
    d0 = a * np.exp(1j * start.heading)
    d1 = b * np.exp(1j * end.heading)
    w0 = np.sqrt(a) * np.exp(0.5j * start.heading)
    w2 = np.sqrt(b) * np.exp(0.5j * end.heading)
    out = []
    for w2s in (w2, -w2):
        root = np.sqrt(120.0 * dp - 15.0 * (d0 + d1) + 10.0 * w0 * w2s)
        for sign in (1.0, -1.0):
            out.append((w0, -0.75 * (w0 + w2s) + 0.25 * sign * root, w2s))
    return tuple(np.array([o[k] for o in out]) for k in range(3))


def control_points_grid(p0: complex, w0, w1, w2) -> np.ndarray:
    """Complex control points ``(..., 6)`` of the PH quintics with preimages ``w``."""
    steps = [w0 * w0 / 5.0, w0 * w1 / 5.0, (2.0 * w1 * w1 + w0 * w2) / 15.0]
    steps += [w1 * w2 / 5.0, w2 * w2 / 5.0]
    return p0 + np.cumsum(np.stack([np.zeros_like(w0)] + steps, axis=-1), axis=-1)


def bernstein_matrix(n: int, t: np.ndarray) -> np.ndarray:
    k = np.arange(n + 1)
    return comb(n, k)[None, :] * (1.0 - t[:, None]) ** (n - k) * t[:, None] ** k


def curvature_grid(cp: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Signed curvature ``(N, T)`` of complex control points ``(N, 6)`` at ``t (T,)``."""
    d1 = (5.0 * np.diff(cp, axis=-1)) @ bernstein_matrix(4, t).T
    d2 = (20.0 * np.diff(cp, 2, axis=-1)) @ bernstein_matrix(3, t).T
    return (np.conjugate(d1) * d2).imag / np.abs(d1) ** 3


def length_grid(cp: np.ndarray) -> np.ndarray:
    # |r'| of a PH quintic is a quartic: 8-point Gauss-Legendre is exact.
    x, w = np.polynomial.legendre.leggauss(8)
    d1 = (5.0 * np.diff(cp, axis=-1)) @ bernstein_matrix(4, 0.5 * (x + 1.0)).T
    return np.abs(d1) @ (0.5 * w)


class BruteForceGrid:
    """Every curve of a BRUTE_GRID**2 log grid of speeds in the search box, all branches."""

    def __init__(self, start: Pose, end: Pose, kappa_max: float) -> None:
        # The box documented by shortest_flyable for this bound.
        scale = max(math.dist(start.position, end.position), 1.0 / kappa_max)
        self.scale = scale
        g = scale * np.geomspace(ph.SPEED_MIN, ph.SPEED_MAX, BRUTE_GRID)
        a, b = (v.ravel() for v in np.meshgrid(g, g, indexing="ij"))
        p0 = complex(start.x, start.y)
        self.cp = control_points_grid(p0, *hermite_preimage_grid(start, end, a, b)).reshape(-1, 6)
        # The reference itself must interpolate the end point.
        np.testing.assert_allclose(self.cp[:, 5], complex(end.x, end.y), atol=1e-9 * scale)
        with np.errstate(divide="ignore", invalid="ignore"):
            k = np.abs(curvature_grid(self.cp, np.linspace(0.0, 1.0, BRUTE_SAMPLES)))
        # Sampling under-estimates the maximum (a stationary point, 0/0, is unbounded).
        self.coarse = np.where(np.isnan(k), np.inf, k).max(axis=1)
        self.length = length_grid(self.cp)

    def dense_max(self, idx: np.ndarray) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            k = np.abs(curvature_grid(self.cp[idx], np.linspace(0.0, 1.0, DENSE_SAMPLES)))
        return np.where(np.isnan(k), np.inf, k).max(axis=1)

    def sliver_bound(self) -> float:
        """``(1 + SLIVER_SLACK)`` times the densely sampled ``max |kappa|`` at the shortest
        local minimum (3 x 3, per branch) of the coarse one in LOCAL_MINIMUM_RANGE times
        the global minimum; NaN if there is none."""
        c = self.coarse.reshape(4, BRUTE_GRID, BRUTE_GRID)
        low = ndimage.minimum_filter(c, size=(1, 3, 3), mode="nearest")
        lo, hi = (f * float(np.min(c)) for f in LOCAL_MINIMUM_RANGE)
        idx = np.flatnonzero(((c <= low) & (c > lo) & (c < hi)).ravel())
        if idx.size == 0:
            return math.nan
        shortest = idx[np.argmin(self.length[idx])]
        return (1.0 + SLIVER_SLACK) * float(self.dense_max(np.array([shortest]))[0])

    def shortest(self, kappa_max: float) -> float:
        """Least length among the points whose densely sampled ``max |kappa|`` meets the
        bound (the coarse filter keeps every such point)."""
        candidates = np.flatnonzero(self.coarse <= kappa_max)
        candidates = candidates[np.argsort(self.length[candidates])]
        for idx in np.array_split(candidates, max(1, candidates.size // 64)):
            ok = np.flatnonzero(self.dense_max(idx) <= kappa_max)
            if ok.size:
                return float(self.length[idx[ok[0]]])
        return math.inf


def random_flyable_cases() -> list[tuple[Pose, Pose, float]]:
    rng = np.random.default_rng(RANDOM_FLYABLE_SEED)
    cases = []
    for _ in range(RANDOM_FLYABLE_CASES):
        p = rng.uniform(0.0, 45.0, 2)
        chord = rng.uniform(5.0, 45.0)
        direction = rng.uniform(-math.pi, math.pi)
        q = p + chord * np.array([math.cos(direction), math.sin(direction)])
        h0, h1 = rng.uniform(-math.pi, math.pi, 2)
        # kappa_max * chord from 1.5 (mostly too tight to turn round) to 10 (loose).
        kappa_max = math.exp(rng.uniform(math.log(1.5), math.log(10.0))) / chord
        cases.append((Pose(p[0], p[1], h0), Pose(q[0], q[1], h1), kappa_max))
    return cases


def check_flyable_fit(fit: ph.PHFlyableFit, start: Pose, end: Pose, kappa_max: float) -> None:
    assert fit.feasible
    check_interpolates(fit.curve, start, end, fit.curve.speeds)
    t = np.linspace(0.0, 1.0, 20001)
    assert np.max(np.abs(fit.curve.curvature_at(t))) <= kappa_max * (1.0 + DENSE_KAPPA_RTOL)
    cp_kappa = curvature_from_cp(fit.curve.control_points, t)
    assert np.max(np.abs(cp_kappa)) <= kappa_max * (1.0 + DENSE_KAPPA_RTOL)


def test_shortest_flyable_finds_thin_flyable_set() -> None:
    start, end, kappa_max = SLIVER_CASE
    fit = ph.shortest_flyable(start, end, kappa_max)
    check_flyable_fit(fit, start, end, kappa_max)
    assert fit.curve.length <= SLIVER_LENGTH_MAX
    assert fit.curve.length <= BruteForceGrid(start, end, kappa_max).shortest(kappa_max)


@pytest.mark.parametrize(("start", "end", "kappa_max"), THIN_CASES)
def test_shortest_flyable_finds_thin_flyable_sets_beside_loops(start, end, kappa_max) -> None:
    fit = ph.shortest_flyable(start, end, kappa_max)
    check_flyable_fit(fit, start, end, kappa_max)
    best = BruteForceGrid(start, end, kappa_max).shortest(kappa_max)
    assert math.isfinite(best)
    assert fit.curve.length <= best * (1.0 + FLYABLE_RTOL)


def test_brute_force_reference_matches_hermite_solutions() -> None:
    start, end, _ = SLIVER_CASE
    a, b = np.array([3.0, 46.2]), np.array([70.0, 59.7])
    cp = control_points_grid(complex(start.x, start.y), *hermite_preimage_grid(start, end, a, b))
    for n in range(2):
        for k, curve in enumerate(ph.quintic_hermite_solutions(start, end, (a[n], b[n]))):
            ref = np.column_stack([cp[k, n].real, cp[k, n].imag])
            np.testing.assert_allclose(curve.control_points, ref, atol=1e-12 * 50.0)


def test_shortest_flyable_matches_brute_force_on_random_cases() -> None:
    """Each random pose pair with its random bound and with its sliver bound."""
    compared = 0
    for start, end, kappa_max in random_flyable_cases():
        grid = BruteForceGrid(start, end, kappa_max)
        for bound in (kappa_max, grid.sliver_bound()):
            if math.isnan(bound):
                continue
            if grid.scale != max(math.dist(start.position, end.position), 1.0 / bound):
                grid = BruteForceGrid(start, end, bound)
            fit = ph.shortest_flyable(start, end, bound)
            best = grid.shortest(bound)
            if math.isfinite(best):
                compared += 1
                check_flyable_fit(fit, start, end, bound)
                assert fit.curve.length <= best * (1.0 + FLYABLE_RTOL)
            elif fit.feasible:
                check_flyable_fit(fit, start, end, bound)
    # The seeded set must exercise the comparison.
    assert compared >= 15


# ---------------------------------------------------------------------------------------
# spatial PH quintic

RNG = np.random.default_rng(7)
SPATIAL_CASES = [
    (
        np.zeros(3),
        np.array([3.0, 1.0, 0.5]),
        np.array([10.0, 4.0, 3.0]),
        np.array([2.0, -3.0, 1.0]),
    ),
    (np.zeros(3), np.array([-1.0, 0.0, 0.0]), np.array([5.0, 1.0, 1.0]), np.array([1.0, 0.0, 0.0])),
    (
        np.array([1.0, 2.0, 3.0]),
        np.array([-2.0, 1e-9, 0.0]),  # nearly along -x: the bisector formula's weak spot
        np.array([-4.0, 0.0, 8.0]),
        np.array([0.0, 0.0, 6.0]),
    ),
    tuple(RNG.uniform(-10, 10, 3) for _ in range(4)),
]


def check_spatial(curve: ph.SpatialPHQuintic, p0, d0, p1, d1) -> None:
    cp = curve.control_points
    assert cp.shape == (6, 3)
    scale = max(1.0, np.max(np.abs(cp)))
    np.testing.assert_allclose(cp[0], p0, atol=ROUND_OFF * scale, rtol=0)
    np.testing.assert_allclose(cp[5], p1, atol=ROUND_OFF * scale, rtol=0)
    np.testing.assert_allclose(5 * (cp[1] - cp[0]), d0, atol=ROUND_OFF * scale, rtol=0)
    np.testing.assert_allclose(5 * (cp[5] - cp[4]), d1, atol=ROUND_OFF * scale, rtol=0)
    t = np.linspace(0.0, 1.0, 129)
    h = bernstein_sum(derivative_cp(cp), t)
    sigma = bernstein_sum(curve.speed_coefficients, t)
    np.testing.assert_allclose(
        np.sum(h * h, axis=1), sigma**2, atol=ROUND_OFF * np.max(sigma) ** 2, rtol=0
    )
    np.testing.assert_allclose(curve.hodograph(t), h, atol=ROUND_OFF * np.max(sigma))
    np.testing.assert_allclose(curve.parametric_speed(t), sigma, atol=ROUND_OFF * np.max(sigma))
    ref = float(np.linalg.norm(bernstein_sum(derivative_cp(cp), GAUSS_X), axis=1) @ GAUSS_W)
    assert curve.length == pytest.approx(ref, rel=LENGTH_RTOL)


@pytest.mark.parametrize("case", SPATIAL_CASES, ids=["generic", "reverse-x", "near-reverse", "rng"])
@pytest.mark.parametrize("angles", [(0.0, 0.0), (0.7, -1.2), (math.pi, 2.0)])
def test_spatial_hermite_interpolates_and_is_pythagorean(case, angles) -> None:
    p0, d0, p1, d1 = case
    curve = ph.spatial_quintic_hermite(p0, d0, p1, d1, *angles)
    check_spatial(curve, p0, d0, p1, d1)


def test_spatial_free_angles_change_curve_not_interpolation() -> None:
    p0, d0, p1, d1 = SPATIAL_CASES[0]
    curves = [
        ph.spatial_quintic_hermite(p0, d0, p1, d1, a, b)
        for a, b in [(0.0, 0.0), (0.5, 0.0), (0.0, 0.5), (1.0, -2.0)]
    ]
    for c in curves:
        check_spatial(c, p0, d0, p1, d1)
    for i in range(len(curves)):
        for j in range(i):
            assert np.max(np.abs(curves[i].control_points - curves[j].control_points)) > 1e-3
    assert len({round(c.length, 9) for c in curves}) > 1


def test_spatial_straight_and_curvature() -> None:
    p0, p1 = np.array([1.0, -2.0, 0.5]), np.array([7.0, 1.0, 4.5])
    d = p1 - p0
    line = ph.spatial_quintic_hermite(p0, d, p1, d)
    assert line.length == pytest.approx(float(np.linalg.norm(d)), rel=1e-14)
    np.testing.assert_allclose(np.cross(line.control_points - p0, d), 0.0, atol=1e-13)
    curve = ph.spatial_quintic_hermite(*SPATIAL_CASES[0], 0.4, -0.3)
    t = np.linspace(0.05, 0.95, 19)
    h = FD_STEP
    p = [curve.point(t + k * h) for k in (-1, 0, 1)]
    r1 = (p[2] - p[0]) / (2 * h)
    r2 = (p[2] - 2 * p[1] + p[0]) / h**2
    k_fd = np.linalg.norm(np.cross(r1, r2), axis=1) / np.linalg.norm(r1, axis=1) ** 3
    np.testing.assert_allclose(curve.curvature_at(t), k_fd, rtol=FD_RTOL)
    s = np.linspace(0.0, curve.length, 31)
    np.testing.assert_allclose(
        curve.arc_length(curve.parameter_at(s)), s, atol=1e-13 * curve.length, rtol=0
    )


@pytest.mark.parametrize("tail", [6.51220896580961e-157, 1e-200, 3e-170])
def test_quaternion_preimage_nearly_along_minus_i(tail) -> None:
    # 1 + lam underflows to a subnormal here; A i A* must still give v back.
    for v in (np.array([-1.0, 0.0, tail]), np.array([-2.0, tail, -tail])):
        for phi in (0.0, 0.9):
            a = ph.quaternion_preimage(v, phi)
            assert np.all(np.isfinite(a))
            np.testing.assert_allclose(ph._q_i_qstar(a), v, rtol=0, atol=ROUND_OFF * 2.0)


def test_spatial_from_poses() -> None:
    start = Pose3(0.0, 0.0, 0.0, 0.3, 0.1)
    end = Pose3(10.0, 4.0, 3.0, -1.0, -0.2)
    curve = ph.spatial_quintic_hermite(start, end, angles=(0.2, 0.9))
    chord = float(np.linalg.norm(end.position - start.position))
    check_spatial(
        curve, start.position, chord * start.direction, end.position, chord * end.direction
    )
    same = ph.spatial_hermite_poses(start, end, angles=(0.2, 0.9))
    np.testing.assert_array_equal(same.control_points, curve.control_points)
    for got, want in ((curve.start, start), (curve.end, end)):
        np.testing.assert_allclose(got.to_list(), want.to_list(), atol=POSE_TOL)
    poses = curve.poses3(np.array([0.0, curve.length]))
    np.testing.assert_allclose(poses[0], start.to_list(), atol=POSE_TOL)
    np.testing.assert_allclose(poses[1], end.to_list(), atol=POSE_TOL)
    fast = ph.spatial_quintic_hermite(start, end, speeds=(2.0, 30.0))
    np.testing.assert_allclose(
        5 * (fast.control_points[1] - fast.control_points[0]), 2.0 * start.direction, atol=1e-12
    )
    again = ph.SpatialPHQuintic.from_dict(curve.to_dict())
    assert again == curve
    with pytest.raises(ValueError, match="positional"):
        ph.spatial_quintic_hermite(start, end, np.zeros(3))
    with pytest.raises(ValueError, match="Pose3 form"):
        ph.spatial_quintic_hermite(*SPATIAL_CASES[0], angles=(0.0, 0.0))
    with pytest.raises(ValueError, match="d0"):
        ph.spatial_quintic_hermite(np.zeros(3), np.zeros(3), np.ones(3), np.ones(3))
    with pytest.raises(ValueError, match="shape"):
        ph.spatial_quintic_hermite(np.zeros(2), np.ones(3), np.ones(3), np.ones(3))


vec_st = st.lists(st.floats(-20, 20), min_size=3, max_size=3).map(np.array)


@settings(max_examples=40, deadline=None)
@given(vec_st, vec_st, vec_st, vec_st, st.floats(-math.pi, math.pi), st.floats(-math.pi, math.pi))
def test_property_spatial(p0, d0, p1, d1, phi0, phi2) -> None:
    if np.linalg.norm(d0) < 1e-3 or np.linalg.norm(d1) < 1e-3:
        return
    curve = ph.spatial_quintic_hermite(p0, d0, p1, d1, phi0, phi2)
    check_spatial(curve, p0, d0, p1, d1)


def test_poses_and_curvature_agree_with_separate_calls():
    curve = ph.quintic_hermite(Pose(0.0, 0.0, 0.3), Pose(10.0, 4.0, -1.0))
    s = np.linspace(0.0, curve.length, 257)
    poses, kappa = curve.poses_and_curvature(s)
    assert np.array_equal(poses, curve.poses(s))
    assert np.array_equal(kappa, curve.curvature(s))
    # The table-seeded inverse still inverts the closed-form arc length to round-off.
    assert np.max(np.abs(curve.arc_length(curve.parameter_at(s)) - s)) <= 1e-13 * curve.length


def test_spatial_inverse_arc_length_inverts_the_closed_form() -> None:
    curve = ph.spatial_quintic_hermite(
        Pose3(0.0, 0.0, 0.0, 0.3, 0.1), Pose3(10.0, 4.0, 3.0, -1.0, -0.2), angles=(0.2, 0.9)
    )
    s = np.linspace(0.0, curve.length, 129)
    assert np.max(np.abs(curve.arc_length(curve.parameter_at(s)) - s)) <= 1e-13 * curve.length


# ---------------------------------------------------------------------------------------
# fast paths against their plain references

#: Eigenvalues of the same matrix from two LAPACK front ends: rounding of the roots.
EIG_RTOL = 1e-10


def test_companion_eigenvalues_match_numpy() -> None:
    rng = np.random.default_rng(3)
    for degree in (2, 5, 9):
        for _ in range(50):
            c = rng.normal(size=degree + 1) * 10.0 ** rng.uniform(-3, 3, degree + 1)
            m = np.eye(degree, k=-1)
            m[0, :] = -c[degree - 1 :: -1][:degree] / c[degree]
            wr, wi = ph.companion_eigenvalues(m)
            ref = np.linalg.eigvals(m)
            got = np.sort_complex(wr + 1j * wi)
            np.testing.assert_allclose(
                got, np.sort_complex(ref), rtol=EIG_RTOL, atol=EIG_RTOL * np.max(np.abs(ref))
            )
            # And the unit-interval roots are roots of the polynomial itself.
            for t in ph.unit_interval_roots(c.tolist()):
                p = np.polynomial.polynomial.polyval(t, c)
                assert abs(p) <= 1e-6 * np.sum(np.abs(c))


def test_inverse_arc_length_on_random_curves_to_rounding() -> None:
    """Against the closed-form S(t) from the control points (Gauss-Legendre exact), on
    random preimages (including slow spots where sigma nearly vanishes)."""
    rng = np.random.default_rng(11)
    for _ in range(200):
        z = rng.normal(size=6) * rng.uniform(0.1, 3.0, 6)
        curve = ph.PHQuintic(complex(z[0], z[1]), complex(z[2], z[3]), complex(z[4], z[5]))
        s = np.concatenate(
            [np.linspace(0.0, curve.length, 101), rng.uniform(0.0, curve.length, 50)]
        )
        t = curve.parameter_at(s)
        assert np.all((t >= 0.0) & (t <= 1.0))
        cp = curve.control_points
        # S(t) by 64-point Gauss-Legendre on [0, t] (exact for the quartic speed).
        ref = np.array([ti * float(speed_from_cp(cp, ti * GAUSS_X) @ GAUSS_W) for ti in t])
        np.testing.assert_allclose(ref, s, rtol=0.0, atol=ROUND_OFF * curve.length)
        order = np.argsort(s, kind="stable")
        assert np.all(np.diff(t[order]) >= 0.0)


def starts_reference(scan) -> list[tuple[float, int, int, int]]:
    """The documented start rule written plainly: per branch, 3 x 3 local minima (edges
    repeated) of the length among the sampled-flyable and the near-flyable cells and of the
    ratio among the near-flyable cells; shortest first, each dropping later ones within
    BASIN_CELLS (Chebyshev) on its branch."""
    n = ph.SCAN_GRID
    found = set()
    for k in range(4):
        ratio, length = scan.ratio[k], scan.length[k]
        near = ratio <= ph.NEAR_RATIO
        for mask, value in ((ratio <= 1.0, length), (near, length), (near, ratio)):
            v = np.where(mask, value, np.inf) if value is length else value
            padded = np.pad(v, 1, mode="edge")
            for i, j in zip(*np.nonzero(mask), strict=True):
                if v[i, j] <= padded[i : i + 3, j : j + 3].min():
                    found.add((float(length[i, j]), k, i * n + j))
    out = []
    for length, k, f in sorted(found):
        i, j = divmod(f, n)
        if not any(
            b == k and max(abs(bi - i), abs(bj - j)) <= ph.BASIN_CELLS for _, b, bi, bj in out
        ):
            out.append((length, k, i, j))
    return out[: ph.MAX_REFINEMENTS]


@pytest.mark.parametrize(("start", "end", "kappa_max"), [SLIVER_CASE, *THIN_CASES[:3]])
def test_scan_starts_follow_the_documented_rule(start, end, kappa_max) -> None:
    p0 = complex(start.x, start.y)
    dp = complex(end.x, end.y) - p0
    family = ph._HermiteFamily(p0, dp, start.heading, end.heading, max(abs(dp), 1 / kappa_max))
    scan = ph._scan(family, kappa_max, math.log(ph.SPEED_MIN), math.log(ph.SPEED_MAX))
    got = [(s.length, s.branch, s.i, s.j) for s in ph._starts(scan)]
    assert got == starts_reference(scan)
    assert len(got) > 1


def test_shortest_flyable_bounded_by_a_known_length():
    rng = np.random.default_rng(21)
    for _ in range(8):
        a = Pose(0.0, 0.0, rng.uniform(-math.pi, math.pi))
        b = Pose(*rng.uniform(-30, 30, 2), rng.uniform(-math.pi, math.pi))
        free = ph.shortest_flyable(a, b, 0.1)
        same = ph.shortest_flyable(a, b, 0.1, longest=math.inf)
        assert same.curve.control_points.tolist() == free.curve.control_points.tolist()
        # Nothing is worth refining below the chord: only the default-speed solutions are
        # looked at, and a feasible answer is one of them.
        chord = math.hypot(b.x, b.y)
        tight = ph.shortest_flyable(a, b, 0.1, longest=0.5 * chord)
        defaults = ph.quintic_hermite_solutions(a, b, (chord, chord))
        if tight.feasible:
            assert any(np.allclose(tight.curve.control_points, c.control_points) for c in defaults)
        assert tight.curve.max_curvature / 0.1 == pytest.approx(tight.max_curvature_ratio)
    for bad in (0.0, -1.0, True, "1"):
        with pytest.raises(ValueError, match="longest"):
            ph.shortest_flyable(Pose(0, 0, 0), Pose(10, 0, 0), 0.1, longest=bad)


# ---------------------------------------------------------------------------------------
# shortest_flyable against exactly certified grid points

#: Seeded pose pairs with bounds from loose to tighter than the chord allows.
EXACT_GRID_SEED = 5150
EXACT_GRID_CASES = 24
#: Log-spaced speeds per axis in the documented search box (all four branches).
EXACT_GRID = 48
#: The fit keeps ``max |kappa| <= (1 - 1e-7) kappa_max`` (ph.FLYABLE_MARGIN); a grid point
#: with its maximum between that and ``kappa_max`` may be shorter by the curvature
#: constraint's multiplier (O(1) in these units) times 1e-7: below this.
MARGIN_RTOL = 1e-6
#: Roots of the curvature derivative with an imaginary part below this are tried as real
#: (rounding splits a double root into a complex pair); an extra candidate is a point of
#: the curve, so it can never raise the computed maximum above the true one.
CRITICAL_IMAG_TOL = 1e-3
POLISH_STEPS = 4


def exact_max_abs_curvature(cp: np.ndarray) -> float:
    """``max |kappa|`` on ``[0, 1]`` of the planar Bézier curve with control points ``cp``
    ``(6,)`` (complex), from the general formula (no PH structure used): the critical points
    solve ``cross(r', r''') |r'|**2 - 3 cross(r', r'') dot(r', r'') = 0`` (degree <= 14),
    found with numpy's polynomial roots; ``inf`` if the curve stops."""
    poly = np.polynomial.Polynomial
    basis = [comb(5, k) * poly([0.0, 1.0]) ** k * poly([1.0, -1.0]) ** (5 - k) for k in range(6)]
    x = sum((float(c.real) * b for c, b in zip(cp, basis, strict=True)), poly([0.0]))
    y = sum((float(c.imag) * b for c, b in zip(cp, basis, strict=True)), poly([0.0]))
    x1, y1 = x.deriv(), y.deriv()
    x2, y2 = x1.deriv(), y1.deriv()
    x3, y3 = x2.deriv(), y2.deriv()
    speed2 = x1 * x1 + y1 * y1
    cross12 = x1 * y2 - y1 * x2
    numerator = (x1 * y3 - y1 * x3) * speed2 - 3.0 * cross12 * (x1 * x2 + y1 * y2)
    roots = numerator.trim().roots() if np.any(numerator.coef) else np.empty(0)
    real = roots.real[(np.abs(roots.imag) <= CRITICAL_IMAG_TOL) & (roots.real >= 0.0)]
    t = real[real <= 1.0]
    # The power-basis roots of a degree-14 product are only good to ~1e-5: polish them
    # by Newton's method on the numerator (quadratic convergence from there).
    slope = numerator.deriv()
    for _ in range(POLISH_STEPS):
        with np.errstate(divide="ignore", invalid="ignore"):
            step = numerator(t) / slope(t)
        t = np.clip(t - np.where(np.isfinite(step), step, 0.0), 0.0, 1.0)
    t = np.concatenate([[0.0, 1.0], t])
    s2 = speed2(t)
    if np.any(s2 == 0.0):
        return math.inf
    return float(np.max(np.abs(cross12(t)) / s2**1.5))


def exact_grid_cases() -> list[tuple[Pose, Pose, float]]:
    rng = np.random.default_rng(EXACT_GRID_SEED)
    cases = []
    for _ in range(EXACT_GRID_CASES):
        p = rng.uniform(-50.0, 50.0, 2)
        chord = math.exp(rng.uniform(math.log(2.0), math.log(100.0)))
        direction = rng.uniform(-math.pi, math.pi)
        q = p + chord * np.array([math.cos(direction), math.sin(direction)])
        h0, h1 = rng.uniform(-math.pi, math.pi, 2)
        kappa_max = math.exp(rng.uniform(math.log(0.5), math.log(30.0))) / chord
        cases.append((Pose(p[0], p[1], h0), Pose(q[0], q[1], h1), kappa_max))
    return cases


def test_exact_max_curvature_reference_matches_a_dense_search() -> None:
    # The reference's own check: against bracketing + bounded refinement of |kappa|.
    rng = np.random.default_rng(3)
    for _ in range(20):
        z = rng.normal(size=6) * rng.uniform(0.2, 3.0, 6)
        curve = ph.PHQuintic(complex(z[0], z[1]), complex(z[2], z[3]), complex(z[4], z[5]))
        cp = curve.control_points[:, 0] + 1j * curve.control_points[:, 1]
        got = exact_max_abs_curvature(cp)
        assert got == pytest.approx(max_abs_curvature_reference(curve), rel=SAMPLED_MAX_RTOL)


def test_shortest_flyable_no_longer_than_any_exactly_flyable_grid_point() -> None:
    """Every grid point shorter than the fit (beyond MARGIN_RTOL) must be unflyable: its
    sampled maximum (a lower bound) already exceeds the bound, or its exact maximum does."""
    feasible = 0
    for start, end, kappa_max in exact_grid_cases():
        fit = ph.shortest_flyable(start, end, kappa_max)
        scale = max(math.dist(start.position, end.position), 1.0 / kappa_max)
        g = scale * np.geomspace(ph.SPEED_MIN, ph.SPEED_MAX, EXACT_GRID)
        a, b = (v.ravel() for v in np.meshgrid(g, g, indexing="ij"))
        p0 = complex(start.x, start.y)
        cp = control_points_grid(p0, *hermite_preimage_grid(start, end, a, b)).reshape(-1, 6)
        length = length_grid(cp)
        with np.errstate(divide="ignore", invalid="ignore"):
            k = np.abs(curvature_grid(cp, np.linspace(0.0, 1.0, BRUTE_SAMPLES)))
        sampled = np.where(np.isnan(k), np.inf, k).max(axis=1)
        limit = fit.curve.length * (1.0 - MARGIN_RTOL) if fit.feasible else math.inf
        for i in np.flatnonzero((length < limit) & (sampled <= kappa_max)):
            assert exact_max_abs_curvature(cp[i]) > kappa_max, (start, end, kappa_max, i)
        if fit.feasible:
            feasible += 1
            check_flyable_fit(fit, start, end, kappa_max)
    # The seeded set must exercise both outcomes.
    assert 0 < feasible < EXACT_GRID_CASES


def test_direct_slsqp_driver_reproduces_scipy_minimize() -> None:
    """ph._slsqp drives SciPy's SLSQP kernel itself; its iterates must be SciPy's own,
    bit for bit, for plain and elastic (unbounded slack) runs, or the public minimize is
    used instead (an older SciPy)."""
    from scipy.optimize import minimize

    start, end, kappa_max = SLIVER_CASE
    p0 = complex(start.x, start.y)
    dp = complex(end.x, end.y) - p0
    family = ph._HermiteFamily(p0, dp, start.heading, end.heading, max(abs(dp), 1 / kappa_max))
    scan = ph._scan(family, kappa_max, math.log(ph.SPEED_MIN), math.log(ph.SPEED_MAX))
    lo, hi = math.log(ph.SPEED_MIN), math.log(ph.SPEED_MAX)
    options = {"ftol": ph.FLYABLE_FTOL, "maxiter": ph.FLYABLE_MAXITER}
    for s in ph._starts(scan)[:4]:
        for elastic in (False, True):
            runs = []
            for direct in (True, False):
                model = ph._BranchModel(
                    family,
                    ph._BRANCHES[s.branch][0],
                    complex(scan.root[s.branch, s.i, s.j]),
                    kappa_max,
                )
                x0 = scan.grid[[s.i, s.j]]
                if elastic:
                    y0 = np.append(x0, 0.5)
                    args = (
                        lambda y, m=model: m.objective(y[:2]) + ph.ELASTIC_PENALTY * y[2],
                        lambda y, m=model: np.append(
                            m.objective_gradient(y[:2]), ph.ELASTIC_PENALTY
                        ),
                        y0,
                        [(lo, hi), (lo, hi), (0.0, None)],
                        {
                            "type": "ineq",
                            "fun": lambda y, m=model: 1.0 + y[2] - m.peak_ratios(y[:2]),
                            "jac": lambda y, m=model: np.hstack(
                                [-m.peak_gradients(y[:2]), np.ones((ph.PEAK_SLOTS, 1))]
                            ),
                        },
                    )
                else:
                    args = (
                        model.objective,
                        model.objective_gradient,
                        x0,
                        [(lo, hi), (lo, hi)],
                        {
                            "type": "ineq",
                            "fun": lambda x, m=model: 1.0 - m.peak_ratios(x),
                            "jac": lambda x, m=model: -m.peak_gradients(x),
                        },
                    )
                if direct:
                    runs.append(ph._slsqp(*args))
                else:
                    fun, jac, y, bounds, con = args
                    res = minimize(
                        fun,
                        y,
                        jac=jac,
                        method="SLSQP",
                        bounds=bounds,
                        constraints=[con],
                        options=options,
                    )
                    runs.append(res.x)
            assert np.array_equal(runs[0], runs[1]), (s, elastic, runs)


def test_direct_slsqp_on_model_reproduces_the_wrapped_problems() -> None:
    """ph._slsqp_on_model writes the model's values straight into SLSQP's buffers; its
    iterates must be those of ph._slsqp on the same problems as callables (which the test
    above ties to scipy.optimize.minimize), bit for bit: plain, elastic and least-curved."""
    start, end, kappa_max = SLIVER_CASE
    p0 = complex(start.x, start.y)
    dp = complex(end.x, end.y) - p0
    family = ph._HermiteFamily(p0, dp, start.heading, end.heading, max(abs(dp), 1 / kappa_max))
    scan = ph._scan(family, kappa_max, math.log(ph.SPEED_MIN), math.log(ph.SPEED_MAX))
    for s in ph._starts(scan)[:4]:
        x0 = scan.grid[[s.i, s.j]]
        for problem, y0 in (
            (ph._PLAIN, x0),
            (ph._ELASTIC, np.append(x0, 0.5)),
            (ph._LEAST, np.append(x0, 2.0)),
        ):
            runs = []
            for direct in (True, False):
                model = ph._BranchModel(
                    family, ph._BRANCHES[s.branch][0], complex(scan.root[s.branch, s.i, s.j]), 0.07
                )
                if direct:
                    runs.append(ph._slsqp_on_model(model, y0, problem))
                else:
                    runs.append(ph._slsqp(*ph._wrapped_problem(model, y0, problem)))
            assert np.array_equal(runs[0], runs[1]), (s, problem, runs)


# ---------------------------------------------------------------------------------------
# the Newton (SQP) refinement of shortest_flyable

#: Second differences with this step (log speeds) of values exact to ~1e-14 relative:
#: truncation ~h**2 |f''''| ~ 1e-6 and rounding ~1e-14 / h**2 ~ 1e-8, relative to the
#: largest entry of the Hessian compared.
HESSIAN_FD_STEP = 1e-3
HESSIAN_RTOL = 1e-4
#: A local maximum of |kappa| is searched for within this distance in t of the model's
#: critical point (peaks are further apart than that on the curves used).
PEAK_WINDOW = 0.05


def reference_length(curve: ph.PHQuintic) -> float:
    """Arc length by Gauss quadrature of the speed from the control points (exact: the
    speed of a PH quintic is a quartic polynomial)."""
    return float(speed_from_cp(curve.control_points, GAUSS_X) @ GAUSS_W)


def reference_peak(curve: ph.PHQuintic, t_star: float) -> float:
    """``|kappa|`` at its local maximum near ``t_star`` (at an end: at the end), from the
    control points, by bounded scalar maximisation."""
    cp = curve.control_points
    if t_star in (0.0, 1.0):
        return float(abs(curvature_from_cp(cp, np.array([t_star]))[0]))
    res = minimize_scalar(
        lambda t: -abs(float(curvature_from_cp(cp, np.array([t]))[0])),
        bounds=(max(0.0, t_star - PEAK_WINDOW), min(1.0, t_star + PEAK_WINDOW)),
        method="bounded",
        options={"xatol": 1e-13},
    )
    return -float(res.fun)


def newton_models() -> list[tuple[ph._BranchModel, float, float]]:
    """Branch models of random pose pairs, at random log speeds."""
    rng = np.random.default_rng(11)
    out = []
    for start, end, kappa_max in [SLIVER_CASE, *THIN_CASES[:2], *random_flyable_cases()[:4]]:
        p0 = complex(start.x, start.y)
        dp = complex(end.x, end.y) - p0
        family = ph._HermiteFamily(p0, dp, start.heading, end.heading, max(abs(dp), 1 / kappa_max))
        for k in range(4):
            x0, x1 = rng.uniform(-2.0, 1.5, 2)
            ref = 1.0 + 0.5j
            out.append((ph._BranchModel(family, ph._BRANCHES[k][0], ref, kappa_max), x0, x1))
    return out


def test_newton_second_derivatives_match_finite_differences() -> None:
    """The Hessians of the length and of each curvature peak (an envelope: interior peaks
    move with the speeds) against second differences of values computed independently from
    the control points."""
    h = HESSIAN_FD_STEP
    compared = 0
    for model, x0, x1 in newton_models():
        _, _, peaks = model.second_order(x0, x1)
        _, hl, peaks = model.second_order(x0, x1, [p[3] for p in peaks])

        def values(y0: float, y1: float, model=model, peaks=peaks) -> np.ndarray:
            curve = model.curve((y0, y1))
            out = [reference_length(curve) / model.family.scale]
            out += [reference_peak(curve, p[3]) / model.kappa_max for p in peaks]
            return np.array(out)

        f = {
            (i, j): values(x0 + i * h, x1 + j * h)
            for i, j in [
                (0, 0),
                (1, 0),
                (-1, 0),
                (0, 1),
                (0, -1),
                (1, 1),
                (-1, -1),
                (1, -1),
                (-1, 1),
            ]
        }
        d00 = (f[1, 0] - 2.0 * f[0, 0] + f[-1, 0]) / h**2
        d11 = (f[0, 1] - 2.0 * f[0, 0] + f[0, -1]) / h**2
        d01 = (f[1, 1] - f[1, -1] - f[-1, 1] + f[-1, -1]) / (4.0 * h**2)
        got = [hl] + [p[4:] for p in peaks]
        for k, (g00, g01, g11) in enumerate(got):
            want = np.array([d00[k], d01[k], d11[k]])
            if k and peaks[k - 1][0] >= 1e5:
                continue  # a stop: no curvature to differentiate
            tol = HESSIAN_RTOL * max(1.0, float(np.max(np.abs(want))))
            np.testing.assert_allclose([g00, g01, g11], want, rtol=0, atol=tol)
            compared += 1
    assert compared > 40


def test_qp_step_solves_the_two_variable_qp() -> None:
    """Against SciPy's SLSQP on the same strictly convex QPs with linear inequalities."""
    from scipy.optimize import minimize

    rng = np.random.default_rng(5)
    for _ in range(200):
        m = rng.normal(size=(2, 2))
        h = m @ m.T + 0.05 * np.eye(2)
        g = rng.normal(size=2)
        rows = [
            (*rng.normal(size=2), float(rng.uniform(-0.5, 1.0))) for _ in range(rng.integers(0, 5))
        ]
        a = np.array([r[:2] for r in rows]).reshape(-1, 2)
        b = np.array([r[2] for r in rows])

        def model(d: np.ndarray, g=g, h=h) -> float:
            return float(g @ d + 0.5 * d @ h @ d)

        res = minimize(
            model,
            np.zeros(2),
            jac=lambda d, g=g, h=h: g + h @ d,
            method="SLSQP",
            constraints=[{"type": "ineq", "fun": lambda d, a=a, b=b: b - a @ d}] if rows else [],
            options={"ftol": 1e-14, "maxiter": 200},
        )
        feasible_ref = res.success and (not rows or np.all(a @ res.x <= b + 1e-9))
        step = ph._qp_step((g[0], g[1]), (h[0, 0], h[0, 1], h[1, 1]), rows)
        if step is None:
            # Only an empty feasible set (or a degenerate one) leaves no step.
            assert not feasible_ref
            continue
        d = np.array(step[:2])
        assert not rows or np.all(a @ d <= b + 1e-9 * (1.0 + np.abs(b)))
        if feasible_ref:
            assert model(d) <= model(res.x) + 1e-9
        # KKT: stationarity with the reported multipliers on the active rows.
        residual = g + h @ d + sum(lam * a[k] for k, lam in zip(step[2], step[3], strict=True))
        np.testing.assert_allclose(residual, 0.0, atol=1e-9)
        assert all(lam >= 0.0 for lam in step[3])


#: Neighbourhood (log speeds) sampled around a Newton optimum, and samples per axis.
LOCAL_RADIUS = 0.02
LOCAL_SAMPLES = 9
#: Lengths within this (relative) of the optimum's are rounding apart (closed-form lengths
#: agree to ~1e-15; the optimum is converged to ~1e-12 in log speeds).
LOCAL_LENGTH_RTOL = 1e-10


def test_newton_optima_are_flyable_and_locally_shortest() -> None:
    """A converged Newton refinement meets the bound (independent exact maximum curvature)
    and no point of its neighbourhood on the branch that is flyable with the refinement's
    own margin is shorter."""
    checked = 0
    for start, end, kappa_max in [SLIVER_CASE, *random_flyable_cases()[:6]]:
        p0 = complex(start.x, start.y)
        dp = complex(end.x, end.y) - p0
        family = ph._HermiteFamily(p0, dp, start.heading, end.heading, max(abs(dp), 1 / kappa_max))
        scan = ph._scan(family, kappa_max, math.log(ph.SPEED_MIN), math.log(ph.SPEED_MAX))
        for s in ph._starts(scan)[:2]:
            root = complex(scan.root[s.branch, s.i, s.j])
            model = ph._BranchModel(family, ph._BRANCHES[s.branch][0], root, kappa_max)
            x = ph._kkt_newton(model, scan.grid[[s.i, s.j]])
            if not isinstance(x, np.ndarray):
                continue
            curve = model.curve(x)
            cp = curve.control_points[:, 0] + 1j * curve.control_points[:, 1]
            assert exact_max_abs_curvature(cp) <= kappa_max
            offsets = np.linspace(-LOCAL_RADIUS, LOCAL_RADIUS, LOCAL_SAMPLES)
            for d0 in offsets:
                for d1 in offsets:
                    near = model.curve(x + np.array([d0, d1]))
                    if near.length >= curve.length * (1.0 - LOCAL_LENGTH_RTOL):
                        continue
                    ncp = near.control_points[:, 0] + 1j * near.control_points[:, 1]
                    ratio = exact_max_abs_curvature(ncp) / kappa_max
                    assert ratio > 1.0 - ph.NEWTON_MARGIN, (start, end, x, d0, d1)
            checked += 1
    assert checked >= 6


#: A pose pair of the curves benchmark (kappa_max 0.1) whose shortest branch-0 optimum lies
#: at the end of a long, almost flat valley along a curved stretch of the bound: steps
#: along the linearised bound land inside it (ratio ~0.999), where the length is higher.
FLAT_BOUND_CASE = (
    Pose(4.998289061880246, 197.89918651501418, -1.1136901515479924),
    Pose(89.14409125473355, 148.94500550648215, 1.8989834967327521),
    0.1,
)
#: Converged optima agree to this in log speeds (Newton converges to ~1e-12 there).
SAME_OPTIMUM_XTOL = 1e-6


def test_newton_follows_a_curved_flat_bound_to_one_optimum() -> None:
    """Four scan starts of one basin, up to 2.2 log-speed units apart along the bound,
    all converge (no fallback) to the same optimum, which the exact maximum curvature
    confirms flyable; before the second-order correction back onto the bound from inside
    it, two of them ran out of steps creeping along the valley."""
    start, end, kappa_max = FLAT_BOUND_CASE
    p0 = complex(start.x, start.y)
    dp = complex(end.x, end.y) - p0
    family = ph._HermiteFamily(p0, dp, start.heading, end.heading, max(abs(dp), 1 / kappa_max))
    scan = ph._scan(family, kappa_max, math.log(ph.SPEED_MIN), math.log(ph.SPEED_MAX))
    starts = [s for s in ph._starts(scan) if s.branch == 0][:4]
    assert len(starts) == 4
    optima = []
    for s in starts:
        root = complex(scan.root[s.branch, s.i, s.j])
        model = ph._BranchModel(family, ph._BRANCHES[s.branch][0], root, kappa_max)
        x = ph._kkt_newton(model, scan.grid[[s.i, s.j]])
        assert isinstance(x, np.ndarray), s
        curve = model.curve(x)
        cp = curve.control_points[:, 0] + 1j * curve.control_points[:, 1]
        assert exact_max_abs_curvature(cp) <= kappa_max
        optima.append(x)
    spread = max(np.max(np.abs(scan.grid[[s.i, s.j]] - optima[0])) for s in starts)
    assert spread > 1.0  # the starts really are far apart along the valley
    for x in optima[1:]:
        np.testing.assert_allclose(x, optima[0], atol=SAME_OPTIMUM_XTOL)
