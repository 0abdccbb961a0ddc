"""Bernstein-form operations and Bézier curves against independent references."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.polynomial import Polynomial
from scipy.integrate import quad
from scipy.special import comb

from planner.curves import bezier
from planner.curves.path import SEGMENT_TYPES, Path
from planner.geometry import Pose

#: Agreement of two exact formulas evaluated in floating point (a few hundred ulps of the
#: coefficient scale for degrees up to ~10).
EXACT = 1e-12
#: Central differences with step 1e-5 have truncation error ~h**2 * |p'''| ~ 1e-9 for our
#: O(1..100) coefficients, and rounding ~eps / h ~ 1e-11.
FD_STEP = 1e-5
FD_TOL = 1e-6
#: scipy's adaptive quadrature asked for 1e-13 relative; the brief promises 1e-12.
LENGTH_RTOL = 1e-12

RNG = np.random.default_rng(20240611)
T = np.linspace(0.0, 1.0, 101)


def bernstein_sum(c: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Explicit sum of Bernstein basis polynomials (the textbook definition)."""
    n = c.shape[0] - 1
    k = np.arange(n + 1)
    basis = comb(n, k)[None, :] * (1.0 - t[:, None]) ** (n - k) * t[:, None] ** k
    return np.tensordot(basis, c, axes=(1, 0))


def casteljau_scalar(c: list[float], t: float) -> float:
    """Recursive de Casteljau, one point at a time."""
    if len(c) == 1:
        return c[0]
    return casteljau_scalar([(1 - t) * a + t * b for a, b in zip(c[:-1], c[1:], strict=True)], t)


def bernstein_polynomial(c: np.ndarray) -> Polynomial:
    """numpy Polynomial (power basis) of a scalar Bernstein form, by expanding the basis."""
    n = len(c) - 1
    p = Polynomial([0.0])
    for k, ck in enumerate(c):
        p = p + ck * math.comb(n, k) * Polynomial([1.0, -1.0]) ** (n - k) * Polynomial([0, 1]) ** k
    return p


def random_coefficients(degree: int, dim: int | None = 2, scale: float = 10.0) -> np.ndarray:
    shape = (degree + 1,) if dim is None else (degree + 1, dim)
    return scale * RNG.uniform(-1.0, 1.0, shape)


# ---------------------------------------------------------------------------------------
# evaluate


@pytest.mark.parametrize("degree", [0, 1, 2, 3, 5, 8, 12])
def test_evaluate_matches_explicit_sum_and_de_casteljau(degree: int) -> None:
    c = random_coefficients(degree)
    got = bezier.evaluate(c, T)
    assert got.shape == (T.size, 2)
    np.testing.assert_allclose(got, bernstein_sum(c, T), atol=EXACT * 10, rtol=0)
    for j in (0, 1):
        ref = [casteljau_scalar(list(c[:, j]), float(t)) for t in T]
        np.testing.assert_allclose(got[:, j], ref, atol=EXACT * 10, rtol=0)


def test_evaluate_shapes() -> None:
    c = random_coefficients(4, None)
    assert bezier.evaluate(c, T).shape == (T.size,)
    assert bezier.evaluate(c, 0.3).shape == ()
    assert bezier.evaluate(random_coefficients(3, 3), 0.3).shape == (3,)
    # End points are the end coefficients exactly.
    c2 = random_coefficients(5)
    np.testing.assert_array_equal(bezier.evaluate(c2, [0.0, 1.0]), c2[[0, -1]])


def test_evaluate_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="control_points"):
        bezier.evaluate(np.zeros((0, 2)), T)
    with pytest.raises(ValueError, match="control_points"):
        bezier.evaluate([[0.0, np.nan], [1.0, 1.0]], T)
    with pytest.raises(ValueError, match="parameters"):
        bezier.evaluate([0.0, 1.0], [np.inf])


# ---------------------------------------------------------------------------------------
# derivative, antiderivative, power basis


@pytest.mark.parametrize("degree", [1, 2, 4, 7])
def test_derivative_matches_finite_differences(degree: int) -> None:
    c = random_coefficients(degree)
    t = np.linspace(0.1, 0.9, 17)
    d = bezier.evaluate(bezier.derivative(c), t)
    fd = (bernstein_sum(c, t + FD_STEP) - bernstein_sum(c, t - FD_STEP)) / (2 * FD_STEP)
    np.testing.assert_allclose(d, fd, atol=FD_TOL * np.abs(c).max() * degree, rtol=0)


@pytest.mark.parametrize("degree", [1, 3, 6])
@pytest.mark.parametrize("order", [1, 2, 3])
def test_derivative_matches_power_basis(degree: int, order: int) -> None:
    c = random_coefficients(degree, None)
    ref = bernstein_polynomial(c).deriv(order)(T)
    got = bezier.evaluate(bezier.derivative(c, order), T)
    np.testing.assert_allclose(got, ref, atol=EXACT * 10 ** (order + 1), rtol=0)


def test_derivative_beyond_degree_is_zero() -> None:
    c = random_coefficients(2)
    d = bezier.derivative(c, 3)
    assert d.shape == (1, 2)
    np.testing.assert_array_equal(d, 0.0)
    np.testing.assert_array_equal(bezier.derivative(c, 0), c)
    with pytest.raises(ValueError, match="order"):
        bezier.derivative(c, -1)
    with pytest.raises(ValueError, match="order"):
        bezier.derivative(c, 1.5)  # type: ignore[arg-type]


@pytest.mark.parametrize("degree", [0, 2, 5])
def test_antiderivative_and_integral(degree: int) -> None:
    c = random_coefficients(degree, None)
    a = bezier.antiderivative(c)
    assert a.shape == (degree + 2,)
    np.testing.assert_allclose(bezier.derivative(a), c, atol=EXACT * 10, rtol=0)
    assert a[0] == 0.0
    ref, _ = quad(lambda t: casteljau_scalar(list(c), t), 0.0, 1.0, epsabs=1e-14)
    assert bezier.integral(c) == pytest.approx(ref, abs=1e-12)
    assert a[-1] == pytest.approx(ref, abs=1e-12)


@pytest.mark.parametrize("degree", [0, 1, 4, 7])
def test_power_basis_conversion(degree: int) -> None:
    c = random_coefficients(degree, None)
    power = bezier.to_power(c)
    np.testing.assert_allclose(power, bernstein_polynomial(c).coef, atol=EXACT * 1e3, rtol=0)
    np.testing.assert_allclose(bezier.from_power(power), c, atol=EXACT * 1e2, rtol=0)
    # Vector-valued: column by column.
    cv = random_coefficients(degree, 2)
    pv = bezier.to_power(cv)
    for j in (0, 1):
        np.testing.assert_allclose(pv[:, j], bezier.to_power(cv[:, j]), atol=EXACT * 1e3, rtol=0)


# ---------------------------------------------------------------------------------------
# elevation, subdivision, products, bounds


def elevate_once(c: np.ndarray) -> np.ndarray:
    """Classic single-step elevation ``q_i = i/(n+1) p_{i-1} + (1 - i/(n+1)) p_i``."""
    n = c.shape[0] - 1
    q = np.empty((n + 2,) + c.shape[1:])
    q[0], q[-1] = c[0], c[-1]
    for i in range(1, n + 1):
        a = i / (n + 1)
        q[i] = a * c[i - 1] + (1 - a) * c[i]
    return q


@pytest.mark.parametrize("degree", [0, 1, 3, 6])
@pytest.mark.parametrize("times", [0, 1, 2, 5])
def test_elevate_preserves_curve(degree: int, times: int) -> None:
    c = random_coefficients(degree)
    e = bezier.elevate(c, times)
    assert e.shape == (degree + times + 1, 2)
    np.testing.assert_allclose(bezier.evaluate(e, T), bernstein_sum(c, T), atol=EXACT * 10)
    ref = c
    for _ in range(times):
        ref = elevate_once(ref)
    np.testing.assert_allclose(e, ref, atol=EXACT * 10, rtol=0)


@pytest.mark.parametrize("degree", [1, 2, 5, 9])
@pytest.mark.parametrize("split", [0.5, 0.13, 0.91])
def test_subdivision_reproduces_curve(degree: int, split: float) -> None:
    c = random_coefficients(degree)
    left, right = bezier.subdivide(c, split)
    np.testing.assert_allclose(
        bezier.evaluate(left, T), bernstein_sum(c, split * T), atol=EXACT * 10, rtol=0
    )
    np.testing.assert_allclose(
        bezier.evaluate(right, T),
        bernstein_sum(c, split + (1 - split) * T),
        atol=EXACT * 10,
        rtol=0,
    )
    np.testing.assert_array_equal(left[0], c[0])
    np.testing.assert_array_equal(right[-1], c[-1])
    np.testing.assert_array_equal(left[-1], right[0])


@pytest.mark.parametrize(("m", "n"), [(0, 0), (1, 2), (3, 3), (4, 1), (5, 6)])
def test_multiply_equals_pointwise_product(m: int, n: int) -> None:
    a = random_coefficients(m, None)
    b = random_coefficients(n, None)
    p = bezier.multiply(a, b)
    assert p.shape == (m + n + 1,)
    np.testing.assert_allclose(
        bezier.evaluate(p, T), bernstein_sum(a, T) * bernstein_sum(b, T), atol=EXACT * 1e3
    )
    # Against the power-basis product too.
    ref = (bernstein_polynomial(a) * bernstein_polynomial(b))(T)
    np.testing.assert_allclose(bezier.evaluate(p, T), ref, atol=EXACT * 1e3)


def test_multiply_broadcasts_scalar_times_curve() -> None:
    s = random_coefficients(2, None)
    c = random_coefficients(3, 2)
    p = bezier.multiply(s, c)
    assert p.shape == (6, 2)
    np.testing.assert_allclose(
        bezier.evaluate(p, T), bernstein_sum(s, T)[:, None] * bernstein_sum(c, T), atol=1e-9
    )


@pytest.mark.parametrize(("m", "n"), [(1, 1), (2, 3), (4, 4)])
def test_dot_and_cross2(m: int, n: int) -> None:
    a = random_coefficients(m, 2)
    b = random_coefficients(n, 2)
    va, vb = bernstein_sum(a, T), bernstein_sum(b, T)
    np.testing.assert_allclose(
        bezier.evaluate(bezier.dot(a, b), T), np.sum(va * vb, axis=1), atol=EXACT * 1e3
    )
    np.testing.assert_allclose(
        bezier.evaluate(bezier.cross2(a, b), T),
        va[:, 0] * vb[:, 1] - va[:, 1] * vb[:, 0],
        atol=EXACT * 1e3,
    )
    a3 = random_coefficients(m, 3)
    b3 = random_coefficients(n, 3)
    np.testing.assert_allclose(
        bezier.evaluate(bezier.dot(a3, b3), T),
        np.sum(bernstein_sum(a3, T) * bernstein_sum(b3, T), axis=1),
        atol=EXACT * 1e3,
    )
    with pytest.raises(ValueError, match="cross2"):
        bezier.cross2(a3, b3)
    with pytest.raises(ValueError, match="dot"):
        bezier.dot(a, b3)


def test_bounds_enclose_polynomial() -> None:
    for degree in (0, 2, 5, 9):
        c = random_coefficients(degree, None)
        lo, hi = bezier.bounds(c)
        v = bernstein_sum(c, np.linspace(0, 1, 2001))
        assert lo <= v.min() + EXACT and v.max() <= hi + EXACT
        assert lo == c.min() and hi == c.max()
        cv = random_coefficients(degree, 2)
        b = bezier.bounds(cv)
        vv = bernstein_sum(cv, np.linspace(0, 1, 2001))
        assert np.all(b.lower <= vv.min(axis=0) + EXACT)
        assert np.all(vv.max(axis=0) <= b.upper + EXACT)


def test_bounds_tighten_under_subdivision() -> None:
    # x(1-x) has hull [0, 1/2] but true range [0, 1/4]; halves approach the true range.
    c = np.array([0.0, 0.5, 0.0])
    assert tuple(bezier.bounds(c)) == (0.0, 0.5)
    left, right = bezier.subdivide(c, 0.5)
    assert max(bezier.bounds(left).upper, bezier.bounds(right).upper) == pytest.approx(0.25)


# ---------------------------------------------------------------------------------------
# hypothesis properties

coeff = st.floats(-100, 100, allow_nan=False, allow_infinity=False)
polys = st.integers(0, 7).flatmap(lambda n: st.lists(coeff, min_size=n + 1, max_size=n + 1))
params = st.floats(0.0, 1.0)


@settings(max_examples=60, deadline=None)
@given(polys, polys, params)
def test_property_product_and_elevation(a: list[float], b: list[float], t: float) -> None:
    ca, cb = np.array(a), np.array(b)
    pa = casteljau_scalar(a, t)
    pb = casteljau_scalar(b, t)
    scale = (1 + np.abs(ca).max()) * (1 + np.abs(cb).max())
    assert float(bezier.evaluate(bezier.multiply(ca, cb), t)) == pytest.approx(
        pa * pb, abs=1e-12 * scale
    )
    assert float(bezier.evaluate(bezier.elevate(ca, 3), t)) == pytest.approx(
        pa, abs=1e-12 * (1 + np.abs(ca).max())
    )


@settings(max_examples=60, deadline=None)
@given(polys, st.floats(0.01, 0.99), params)
def test_property_subdivision(a: list[float], split: float, u: float) -> None:
    c = np.array(a)
    left, right = bezier.subdivide(c, split)
    tol = 1e-12 * (1 + np.abs(c).max())
    assert float(bezier.evaluate(left, u)) == pytest.approx(casteljau_scalar(a, split * u), abs=tol)
    assert float(bezier.evaluate(right, u)) == pytest.approx(
        casteljau_scalar(a, split + (1 - split) * u), abs=tol
    )
    lo, hi = bezier.bounds(c)
    assert lo - tol <= casteljau_scalar(a, u) <= hi + tol


# ---------------------------------------------------------------------------------------
# BezierCurve


def quad_length(cp: np.ndarray, t1: float = 1.0) -> float:
    n = cp.shape[0] - 1
    hod = n * np.diff(cp, axis=0)

    def speed(t: float) -> float:
        d = bernstein_sum(hod, np.array([t]))[0]
        return math.hypot(d[0], d[1])

    value, _ = quad(speed, 0.0, t1, epsabs=0.0, epsrel=1e-13, limit=500)
    return value


CURVES = [
    np.array([[0.0, 0.0], [1.0, 2.0], [3.0, -1.0], [4.0, 1.5], [2.0, 5.0]]),
    np.array([[0.0, 0.0], [10.0, 0.0]]),
    np.array([[0.0, 0.0], [0.0, 0.0], [5.0, 5.0], [10.0, 0.0]]),  # zero start derivative
    np.array([[0.0, 0.0], [40.0, 30.0], [-20.0, 30.0], [20.0, 0.0]]),  # a loop
    np.array([[0.0, 0.0], [1.0, 1.0], [0.0, 1.0], [1.0, 0.0]]),  # a cusp at t = 1/2
]


@pytest.mark.parametrize("cp", CURVES, ids=["quartic", "line", "flat-start", "loop", "cusp"])
def test_bezier_curve_length_and_inverse(cp: np.ndarray) -> None:
    c = bezier.BezierCurve(cp)
    assert isinstance(c, Path)
    assert c.degree == cp.shape[0] - 1
    ref = quad_length(cp)
    assert c.length == pytest.approx(ref, rel=LENGTH_RTOL)
    for t in (0.17, 0.5, 0.83):
        assert float(c.arc_length([t])[0]) == pytest.approx(quad_length(cp, t), rel=LENGTH_RTOL)
    s = np.linspace(0.0, c.length, 23)
    t = c.parameter_at(s)
    np.testing.assert_allclose(c.arc_length(t), s, atol=1e-12 * c.length, rtol=0)
    assert np.all(np.diff(t) > 0)


def test_bezier_curve_poses_and_curvature() -> None:
    cp = CURVES[0]
    c = bezier.BezierCurve(cp)
    s = np.linspace(0.0, c.length, 41)
    p = c.poses(s)
    t = c.parameter_at(s)
    np.testing.assert_allclose(p[:, :2], bernstein_sum(cp, t), atol=1e-12)
    d = bernstein_sum(4 * np.diff(cp, axis=0), t)
    np.testing.assert_allclose(p[:, 2], np.arctan2(d[:, 1], d[:, 0]), atol=1e-12)
    # Curvature = d heading / ds, by central differences in arc length.
    h = 1e-5
    sm = np.linspace(0.05, c.length - 0.05, 15)
    hp = c.poses(sm + h)[:, 2]
    hm = c.poses(sm - h)[:, 2]
    dtheta = (hp - hm + np.pi) % (2 * np.pi) - np.pi
    np.testing.assert_allclose(c.curvature(sm), dtheta / (2 * h), atol=1e-6)
    assert c.start == Pose(0.0, 0.0, math.atan2(2.0, 1.0))
    end = c.end
    assert (end.x, end.y) == (2.0, 5.0)
    assert end.heading == pytest.approx(math.atan2(3.5, -2.0), abs=1e-15)
    np.testing.assert_allclose(c.poses([c.length])[0], end.to_array(), atol=1e-12)


def test_bezier_curve_heading_at_stationary_start() -> None:
    c = bezier.BezierCurve(CURVES[2])
    # r'(0) = 0, r''(0) ∝ p2 - p0 = (5, 5): the curve leaves along 45 degrees.
    assert c.start.heading == pytest.approx(math.pi / 4, abs=1e-15)
    assert c.poses([1e-6])[0, 2] == pytest.approx(math.pi / 4, abs=1e-3)


def test_bezier_curve_serialisation_and_value() -> None:
    c = bezier.BezierCurve(CURVES[0])
    d = c.to_dict()
    assert d["type"] == "bezier"
    again = SEGMENT_TYPES["bezier"](d)
    assert again == c and hash(again) == hash(c)
    assert again.length == c.length
    with pytest.raises(ValueError):
        c.control_points[0, 0] = 1.0  # read-only
    with pytest.raises(AttributeError):
        c.control_points = np.zeros((3, 2))  # type: ignore[misc]


@pytest.mark.parametrize(
    "bad",
    [np.zeros((1, 2)), np.zeros((3, 3)), np.array([[0.0, 0.0], [0.0, np.nan]]), np.ones((4, 2))],
)
def test_bezier_curve_rejects_bad_control_points(bad: np.ndarray) -> None:
    with pytest.raises(ValueError, match="control_points"):
        bezier.BezierCurve(bad)


def test_bezier_curve_rejects_arc_lengths_out_of_range() -> None:
    c = bezier.BezierCurve(CURVES[1])
    with pytest.raises(ValueError, match="arc lengths"):
        c.poses([c.length * 1.01])
    with pytest.raises(ValueError, match="parameters"):
        c.arc_length([1.5])


#: A PH quintic's arc length (length 61.93, speed ~10 at the end) and a target next to the
#: end on which Newton's updates, seeded from a 33-point table as the PH module does, used
#: to dither by ~1e-15 (one ulp of ``s`` over the speed) about the root without ever
#: dropping below PARAMETER_TOL: the loop ran to MAX_NEWTON_STEPS (200 calls).
DITHER_ARC = np.array(
    [
        0.0,
        4.231555096616356,
        18.657458799924505,
        52.976556476053545,
        60.73428371469056,
        61.92987373406142,
    ]
)
DITHER_TARGET = 61.92260847680442
#: Newton from the table's guess converges quadratically: three or four steps reach
#: rounding; anything near MAX_NEWTON_STEPS is the dithering.
INVERT_MAX_CALLS = 8


def test_invert_monotone_stops_at_rounding_instead_of_dithering() -> None:
    calls = []
    speed = bezier.derivative(DITHER_ARC)

    def value(t: np.ndarray) -> np.ndarray:
        calls.append(t.size)
        return bezier.evaluate(DITHER_ARC, t)

    total = float(DITHER_ARC[-1])
    table_t = np.linspace(0.0, 1.0, 33)
    s = np.concatenate([[DITHER_TARGET], np.linspace(0.0, total, 401)])
    guess = np.interp(s, bezier.evaluate(DITHER_ARC, table_t), table_t)
    t = bezier.invert_monotone(s, total, value, lambda t: bezier.evaluate(speed, t), initial=guess)
    assert len(calls) <= INVERT_MAX_CALLS
    # The residual is what evaluating S resolves: a couple of ulps of the length.
    residual = np.abs(bezier.evaluate(DITHER_ARC, t) - s)
    assert np.max(residual) <= 4.0 * np.spacing(total)
    # Independent check of the parameters: the roots of the power-form polynomial.
    power = bezier.to_power(DITHER_ARC)
    for si, ti in zip(s[::40], t[::40], strict=True):
        roots = Polynomial(power - np.eye(6)[0] * si).roots()
        keep = (np.abs(roots.imag) < 1e-9) & (roots.real > -1e-9) & (roots.real < 1.0 + 1e-9)
        assert np.min(np.abs(roots.real[keep] - ti)) <= 1e-13


#: Each basis value is a product of at most six factors in [0, 1] and a binomial: a few
#: roundings of numbers at most 1; their sum adds one rounding per term.
BASIS_ROUNDING = 4 * np.finfo(float).eps
#: Curve points from control points of order 1: the basis' rounding times a few terms.
CURVE_ROUNDING = 1e-14


@pytest.mark.parametrize("degree", [3, 4, 5])
def test_bernstein_basis_is_the_binomial_form(degree: int) -> None:
    # The explicit products equal C(n, k) t^k (1 - t)^(n - k) to rounding on [0, 1], rows
    # sum to one, and evaluate() with them as weights gives the same curve.
    t = np.concatenate([[0.0, 1.0, 0.5], np.random.default_rng(degree).uniform(0, 1, 200)])
    got = bezier.bernstein_basis(t, degree)
    k = np.arange(degree + 1)
    want = (
        np.array([math.comb(degree, j) for j in k])
        * t[:, None] ** k
        * (1 - t[:, None]) ** (degree - k)
    )
    np.testing.assert_allclose(got, want, rtol=0.0, atol=4 * np.finfo(float).eps)
    np.testing.assert_allclose(got.sum(axis=1), 1.0, rtol=0.0, atol=8 * np.finfo(float).eps)
    cp = np.random.default_rng(1).normal(size=(degree + 1, 2))
    np.testing.assert_allclose(got @ cp, bezier.evaluate(cp, t), rtol=0.0, atol=1e-14)


def test_bernstein_basis_names_the_degrees_it_has() -> None:
    with pytest.raises(ValueError, match="degree must be 3, 4 or 5"):
        bezier.bernstein_basis(np.array([0.5]), 6)
