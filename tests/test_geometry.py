"""Obstacles, enclosing circles, crossings and piece distances against independent references.

References: dense sampling of boundaries refined with scipy's bounded Brent search, exact
rational arithmetic (``fractions``) for polygons, brute force over all pairs and triples for
enclosing circles, and dense sampling of segments and arcs for crossings and distances.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize_scalar

from planner.geometry import (
    OBSTACLE_TYPES,
    Building,
    Circle,
    CircleCrossing,
    Ellipse,
    Obstacle,
    PieceDistance,
    Polygon,
    Pose,
    Pose3,
    arc_circle_crossings,
    as_points,
    min_distance_to_arc,
    min_distance_to_segment,
    radians_to_json_degrees,
    segment_circle_crossings,
    smallest_enclosing_circle,
    wrap_angle,
)

#: Closed forms against references that are themselves accurate to ~1e-14 of the scene's
#: scale (Brent refinement of a dense sampling, correctly rounded rational results): 1e-10
#: is the accuracy the geometry layer promises, far above rounding, far below any real error.
REL_TOL = 1e-10

#: Points computed on a circle (crossings) must lie on it to this fraction of the scene's
#: scale: a few ulps of rounding in the closed forms, nothing more.
ON_CIRCLE_TOL = 1e-12

#: The enclosing-circle algorithm may exceed the minimal radius by its containment slack
#: (1e-13 of the extent) plus rounding; the brute-force reference is exact up to rounding.
SEC_TOL = 1e-12

#: Sampled points within this fraction of the piece length of an interval end are not used
#: to decide inside/outside (the sample could be on either side by rounding).
SAMPLE_MARGIN = 1e-9

finite = st.floats(-50.0, 50.0, allow_nan=False, allow_infinity=False)
positive = st.floats(0.2, 20.0, allow_nan=False, allow_infinity=False)
angles = st.floats(-4.0 * math.pi, 4.0 * math.pi, allow_nan=False, allow_infinity=False)


# --------------------------------------------------------------------------- references


def ellipse_boundary(e: Ellipse, theta: np.ndarray) -> np.ndarray:
    a, b = e.semi_axes
    c, s = math.cos(e.angle), math.sin(e.angle)
    x, y = a * np.cos(theta), b * np.sin(theta)
    return np.column_stack([e.center[0] + c * x - s * y, e.center[1] + s * x + c * y])


def refine_minimum(f, x0: float, half_width: float) -> float:
    """Minimum of ``f`` near ``x0`` by two bounded Brent searches in a shifted variable.

    Brent stops at a relative precision of sqrt(eps) in its variable; searching in the offset
    from ``x0`` (then from the first result, in a bracket far narrower than that result's
    error bound allows it to be wrong by) makes the stopping error absolute and tiny, which
    matters for points very close to a boundary, where the distance is not quadratic.
    """
    res = minimize_scalar(
        lambda t: f(x0 + t),
        bounds=(-half_width, half_width),
        method="bounded",
        options={"xatol": 1e-15},
    )
    x1 = x0 + float(res.x)
    w = 1e-6 * half_width
    res2 = minimize_scalar(
        lambda t: f(x1 + t), bounds=(-w, w), method="bounded", options={"xatol": 1e-18}
    )
    return min(float(res.fun), float(res2.fun))


def reference_ellipse_distance(e: Ellipse, p: np.ndarray) -> float:
    """Signed distance by dense sampling of the boundary, refined around every local minimum."""
    n = 4096
    theta = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    d = np.hypot(*(ellipse_boundary(e, theta) - p).T)
    h = 2.0 * math.pi / n
    local = np.flatnonzero((d <= np.roll(d, 1)) & (d <= np.roll(d, -1)))

    def f(t: float) -> float:
        return float(np.hypot(*(ellipse_boundary(e, np.array([t]))[0] - p)))

    best = float(d.min())
    # At most four normals reach a point from an ellipse, so at most two genuine local
    # minima; ties on flat stretches (a point at the centre of a circle) need no refinement.
    for i in local[np.argsort(d[local])][:4]:
        best = min(best, refine_minimum(f, float(theta[i]), h))
    a, b = e.semi_axes
    c, s = math.cos(e.angle), math.sin(e.angle)
    dx, dy = p[0] - e.center[0], p[1] - e.center[1]
    u, v = c * dx + s * dy, -s * dx + c * dy
    inside = (u / a) ** 2 + (v / b) ** 2 < 1.0
    return -best if inside else best


def exact_segment_distance_sq(p, a, b) -> Fraction:
    px, py = map(Fraction, p)
    ax, ay = map(Fraction, a)
    bx, by = map(Fraction, b)
    ex, ey = bx - ax, by - ay
    t = ((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey)
    t = min(max(t, Fraction(0)), Fraction(1))
    qx, qy = ax + t * ex - px, ay + t * ey - py
    return qx * qx + qy * qy


def exact_winding_number(p, vertices) -> int:
    """Sunday's winding number with exact rational orientation tests."""
    px, py = map(Fraction, p)
    w = 0
    m = len(vertices)
    for i in range(m):
        ax, ay = map(Fraction, vertices[i])
        bx, by = map(Fraction, vertices[(i + 1) % m])
        cross = (bx - ax) * (py - ay) - (px - ax) * (by - ay)
        if ay <= py < by and cross > 0:
            w += 1
        elif by <= py < ay and cross < 0:
            w -= 1
    return w


def reference_polygon_distance(vertices, p) -> float:
    m = len(vertices)
    d2 = min(exact_segment_distance_sq(p, vertices[i], vertices[(i + 1) % m]) for i in range(m))
    d = math.sqrt(float(d2))
    return -d if exact_winding_number(p, vertices) != 0 else d


def brute_force_sec(points: np.ndarray) -> float:
    """Radius of the smallest circle among all diametral circles and circumcircles that
    contain every point."""
    best = math.inf
    scale = float(np.max(np.ptp(points, axis=0)))
    # Only to accept the candidate's own defining points despite rounding (a few ulps);
    # any more would accept slightly too small circles.
    slack = 1e-13 * scale

    def consider(c: np.ndarray, r: float) -> None:
        nonlocal best
        if r < best and np.all(np.hypot(*(points - c).T) <= r + slack):
            best = r

    for i, j in itertools.combinations(range(len(points)), 2):
        c = 0.5 * (points[i] + points[j])
        consider(c, 0.5 * float(np.hypot(*(points[i] - points[j]))))
    for i, j, k in itertools.combinations(range(len(points)), 3):
        a, b, c = points[i], points[j], points[k]
        d = 2.0 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
        if d == 0.0:
            continue
        a2, b2, c2 = a @ a, b @ b, c @ c
        with np.errstate(over="ignore"):  # near-collinear: an infinite circle, rejected
            ux = (a2 * (b[1] - c[1]) + b2 * (c[1] - a[1]) + c2 * (a[1] - b[1])) / d
            uy = (a2 * (c[0] - b[0]) + b2 * (a[0] - c[0]) + c2 * (b[0] - a[0])) / d
        centre = np.array([ux, uy])
        consider(centre, float(np.hypot(*(a - centre))))
    return best


def segment_point(p0, p1, u):
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    length = float(np.hypot(*(p1 - p0)))
    return p0 + np.multiply.outer(np.atleast_1d(u), (p1 - p0) / length)


def arc_point(centre, rho, phi0, sweep, u):
    phi = phi0 + math.copysign(1.0, sweep) * np.atleast_1d(u) / rho
    return np.asarray(centre, float) + rho * np.column_stack([np.cos(phi), np.sin(phi)])


def check_crossing_against_samples(x: CircleCrossing, sample, circle: Circle, scale: float):
    """Compare a crossing with dense sampling of the piece (``sample(u) -> (N, 2)``)."""
    length = x.length
    c, r = np.array(circle.center), circle.radius
    u = np.linspace(0.0, length, 4001)
    # Samples within rounding of the circle (an arc on the circle itself) decide nothing.
    radial = np.hypot(*(sample(u) - c).T)
    inside = radial < r - ON_CIRCLE_TOL * scale
    not_outside = radial < r + ON_CIRCLE_TOL * scale
    margin = SAMPLE_MARGIN * max(length, 1.0)
    in_any = np.zeros(u.size, dtype=bool)
    deep_in_any = np.zeros(u.size, dtype=bool)
    for lo, hi in x.inside_intervals:
        assert 0.0 <= lo <= hi <= length
        in_any |= (u >= lo - margin) & (u <= hi + margin)
        deep_in_any |= (u > lo + margin) & (u < hi - margin)
    assert np.all(in_any[inside]), "a sampled inside point is outside every interval"
    assert np.all(not_outside[deep_in_any]), "a sampled point within an interval is outside"
    for (_, hi), (lo, _) in itertools.pairwise(x.inside_intervals):
        assert hi <= lo
    assert x.hits == bool(x.inside_intervals)
    if inside.any():
        assert x.hits
    for flag, end in ((x.starts_inside, 0.0), (x.ends_inside, length)):
        gap = float(np.hypot(*(sample(end)[0] - c))) - r
        if abs(gap) > ON_CIRCLE_TOL * scale:
            assert flag == (gap < 0.0)
    for param, point in ((x.entry_parameter, x.entry_point), (x.exit_parameter, x.exit_point)):
        if math.isnan(param):
            assert np.all(np.isnan(point))
            continue
        assert 0.0 <= param <= length
        assert abs(np.hypot(*(point - c)) - r) <= ON_CIRCLE_TOL * scale
        assert np.allclose(point, sample(param)[0], rtol=0.0, atol=ON_CIRCLE_TOL * scale)
    if not math.isnan(x.entry_parameter):
        assert any(lo == x.entry_parameter for lo, _ in x.inside_intervals)
    if not math.isnan(x.exit_parameter):
        assert any(hi == x.exit_parameter for _, hi in x.inside_intervals)


def check_just_beyond(x: CircleCrossing, sample, circle: Circle, scale: float):
    """Transversal crossings: outside just before an entry and just after an exit.

    Only for intervals long enough that a step of a millionth of them is far above the
    rounding of the sampled points.
    """
    c, r = np.array(circle.center), circle.radius
    widths = [hi - lo for lo, hi in x.inside_intervals]
    delta = 1e-6 * min([x.length, *widths])
    if delta < 1e-9 * scale:
        return
    if not math.isnan(x.entry_parameter):
        u = x.entry_parameter
        assert np.hypot(*(sample(u + delta)[0] - c)) < r
        if u - delta >= 0.0:
            assert np.hypot(*(sample(u - delta)[0] - c)) > r
    if not math.isnan(x.exit_parameter):
        u = x.exit_parameter
        assert np.hypot(*(sample(u - delta)[0] - c)) < r
        if u + delta <= x.length:
            assert np.hypot(*(sample(u + delta)[0] - c)) > r


def reversed_matches(x: CircleCrossing, y: CircleCrossing, tol: float, flags: bool) -> None:
    """``y`` is the crossing of the reversed piece: parameters mirror, entry and exit swap.

    Intervals shorter than ``tol`` (near-tangent pieces) may exist for one direction and not
    the other by rounding and are left out; ``flags`` says whether both end points are
    clearly off the circle, so that inside/outside at the ends cannot flip by rounding.
    """
    xs = [(a, b) for a, b in x.inside_intervals if b - a > tol]
    ys = [(a, b) for a, b in y.inside_intervals if b - a > tol]
    assert len(xs) == len(ys)
    for (a, b), (c, d) in zip(xs, reversed(ys), strict=True):
        assert a == pytest.approx(x.length - d, abs=tol)
        assert b == pytest.approx(x.length - c, abs=tol)
    if flags:
        assert x.starts_inside == y.ends_inside and x.ends_inside == y.starts_inside
    if flags and len(xs) == len(x.inside_intervals) == len(y.inside_intervals):
        assert x.hits == y.hits
        assert x.entry_parameter == pytest.approx(x.length - y.exit_parameter, abs=tol, nan_ok=True)
        assert x.exit_parameter == pytest.approx(x.length - y.entry_parameter, abs=tol, nan_ok=True)


def clearly_off(sample, circle: Circle, length: float, scale: float) -> bool:
    """Both end points of a piece are farther than rounding from the circle."""
    ends = sample(np.array([0.0, length]))
    gaps = np.abs(np.hypot(*(ends - np.array(circle.center)).T) - circle.radius)
    return bool(np.all(gaps > 1e3 * ON_CIRCLE_TOL * scale))


# ------------------------------------------------------------------------- poses, basics


@settings(max_examples=50, deadline=None)
@given(st.floats(-1e3, 1e3, allow_nan=False))
def test_wrap_angle_range_and_congruence(a):
    w = wrap_angle(a)
    assert isinstance(w, float)
    assert -math.pi < w <= math.pi
    assert math.cos(w) == pytest.approx(math.cos(a), abs=1e-9)
    assert math.sin(w) == pytest.approx(math.sin(a), abs=1e-9)


def test_pose_round_trip_and_validation():
    p = Pose(1.0, 2.0, 0.5)
    assert Pose.from_list(p.to_list()) == p
    assert p.reversed().heading == pytest.approx(0.5 - math.pi)
    with pytest.raises(ValueError, match="Pose.heading"):
        Pose(0.0, 0.0, math.nan)
    with pytest.raises(ValueError, match="Pose.x"):
        Pose(True, 0.0, 0.0)
    with pytest.raises(ValueError, match="Pose3.gamma"):
        Pose3(0.0, 0.0, 0.0, 0.0, 2.0)


def test_as_points_shapes():
    assert as_points([1.0, 2.0]).shape == (1, 2)
    with pytest.raises(ValueError, match="points"):
        as_points(np.zeros((3, 3)))


# ---------------------------------------------------------------------------- circle


def test_circle_distance_and_validation():
    c = Circle((1.0, 2.0), 3.0)
    assert np.allclose(c.distance([[1.0, 2.0], [4.0, 2.0], [1.0, 7.0]]), [-3.0, 0.0, 2.0])
    assert c.safety_circle is c
    assert c.to_dict() == {"type": "circle", "center": [1.0, 2.0], "radius": 3.0}
    for bad in [(0.0,), (0.0, math.inf), ("a", 1.0), None]:
        with pytest.raises(ValueError, match="Circle.center"):
            Circle(bad, 1.0)
    for bad in [0.0, -1.0]:
        with pytest.raises(ValueError, match="Circle.radius must be > 0"):
            Circle((0.0, 0.0), bad)
    with pytest.raises(ValueError, match="Circle.radius"):
        Circle((0.0, 0.0), math.nan)
    with pytest.raises(ValueError, match="points must be finite"):
        c.distance([[math.nan, 0.0]])


# --------------------------------------------------------------------------- ellipse


def test_ellipse_hand_cases():
    e = Ellipse((0.0, 0.0), (5.0, 2.0), 0.0)
    # centre: the minor vertices are nearest; axis points outside: the vertices.
    pts = [[0.0, 0.0], [7.0, 0.0], [0.0, -3.0], [0.0, 1.0], [5.0, 0.0]]
    assert np.allclose(e.distance(pts), [-2.0, 2.0, 1.0, -1.0, 0.0], rtol=0, atol=1e-15)
    # Inside on the major axis, left of the evolute cusp x = (a^2 - b^2)/a = 4.2: the nearest
    # point is off-axis, at x = a^2 x0 / (a^2 - b^2).
    x0 = 2.1
    xn = 25.0 * x0 / 21.0
    yn = 2.0 * math.sqrt(1.0 - (xn / 5.0) ** 2)
    assert e.distance([[x0, 0.0]])[0] == pytest.approx(-math.hypot(xn - x0, yn), rel=1e-15)
    # A circle as an ellipse.
    c = Ellipse((1.0, -1.0), (3.0, 3.0), 0.7)
    p = np.array([[1.0, -1.0], [5.0, 2.0], [2.0, -1.5]])
    assert np.allclose(c.distance(p), np.hypot(*(p - [1.0, -1.0]).T) - 3.0, rtol=0, atol=1e-14)


@settings(max_examples=25, deadline=None)
@given(
    center=st.tuples(finite, finite),
    axes=st.tuples(positive, positive),
    angle=angles,
    offset=st.tuples(st.floats(-2.5, 2.5), st.floats(-2.5, 2.5)),
)
# A point 1e-302 from the centre: its minor-axis coordinate is subnormal.
@example(center=(0.0, 0.0), axes=(3.0, 15.0), angle=0.5, offset=(0.0, 2.3983702626104176e-303))
def test_ellipse_distance_against_sampling(center, axes, angle, offset):
    e = Ellipse(center, axes, angle)
    # Points expressed in units of the semi-axes, so both inside and outside are drawn.
    c, s = math.cos(angle), math.sin(angle)
    u, v = offset[0] * axes[0], offset[1] * axes[1]
    p = np.array([center[0] + c * u - s * v, center[1] + s * u + c * v])
    got = e.distance(p[None, :])[0]
    ref = reference_ellipse_distance(e, p)
    scale = max(*axes, float(np.hypot(u, v)))
    assert got == pytest.approx(ref, abs=REL_TOL * scale)


@pytest.mark.parametrize("axes", [(100.0, 1.0), (1.0, 100.0), (1.0 + 1e-9, 1.0)])
def test_ellipse_distance_eccentric_and_near_circular(axes):
    e = Ellipse((3.0, -2.0), axes, 0.4)
    rng = np.random.default_rng(7)
    a, b = axes
    # Near the major axis inside (the hard region of the root finding), far away, near the
    # boundary, and generic.
    local = np.concatenate(
        [
            np.column_stack([rng.uniform(-a, a, 4), rng.normal(size=4) * 1e-6 * b]),
            np.column_stack([rng.normal(size=4) * 1e-6 * a, rng.uniform(-b, b, 4)]),
            rng.normal(size=(4, 2)) * 1e3 * max(a, b),
            np.column_stack([a * np.cos([0.3, 2.0]), b * np.sin([0.3, 2.0])]) * (1 + 1e-7),
            rng.normal(size=(4, 2)) * np.array(axes),
        ]
    )
    c, s = math.cos(e.angle), math.sin(e.angle)
    pts = np.column_stack(
        [3.0 + c * local[:, 0] - s * local[:, 1], -2.0 + s * local[:, 0] + c * local[:, 1]]
    )
    got = e.distance(pts)
    for p, g, q in zip(pts, got, local, strict=True):
        scale = max(a, b, float(np.hypot(*q)))
        assert g == pytest.approx(reference_ellipse_distance(e, p), abs=REL_TOL * scale)


def test_ellipse_safety_circle_and_dict():
    e = Ellipse((1.0, 2.0), (2.0, 5.0), math.radians(30.0))
    sc = e.safety_circle
    assert sc.center == (1.0, 2.0) and sc.radius == 5.0
    boundary = ellipse_boundary(e, np.linspace(0.0, 2.0 * math.pi, 1000))
    assert np.max(sc.distance(boundary)) <= 1e-12
    vertices = ellipse_boundary(e, np.array([math.pi / 2, 3 * math.pi / 2]))
    assert np.allclose(sc.distance(vertices), 0.0, rtol=0, atol=1e-14)  # touches there
    p = np.array([[9.0, 9.0], [1.0, 2.0]])
    assert np.array_equal(e.safety_distance(p), sc.distance(p))
    d = e.to_dict()
    assert d == {
        "type": "ellipse",
        "center": [1.0, 2.0],
        "semi_axes": [2.0, 5.0],
        "angle_deg": 30.0,
    }


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"center": (0.0, 0.0), "semi_axes": (0.0, 1.0), "angle": 0.0}, "Ellipse.semi_axes"),
        ({"center": (0.0, 0.0), "semi_axes": (-1.0, 1.0), "angle": 0.0}, "Ellipse.semi_axes"),
        ({"center": (0.0, 0.0), "semi_axes": (1.0, math.nan), "angle": 0.0}, "Ellipse.semi_axes"),
        ({"center": (0.0, 0.0), "semi_axes": (1.0,), "angle": 0.0}, "Ellipse.semi_axes"),
        ({"center": (0.0, 0.0), "semi_axes": ("1", "2"), "angle": 0.0}, "Ellipse.semi_axes"),
        ({"center": (0.0, math.nan), "semi_axes": (1.0, 1.0), "angle": 0.0}, "Ellipse.center"),
        ({"center": (0.0, 0.0, 0.0), "semi_axes": (1.0, 1.0), "angle": 0.0}, "Ellipse.center"),
        ({"center": (0.0, 0.0), "semi_axes": (1.0, 1.0), "angle": math.inf}, "Ellipse.angle"),
    ],
)
def test_ellipse_validation_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Ellipse(**kwargs)


def test_ellipse_semi_axes_message():
    with pytest.raises(ValueError, match="two positive finite numbers"):
        Ellipse((0.0, 0.0), (1.0, 0.0), 0.0)


# --------------------------------------------------------------------------- polygon


@st.composite
def star_polygons(draw, min_vertices=3, max_vertices=9):
    """Simple polygons: vertices at increasing angles around a centre (star-shaped)."""
    m = draw(st.integers(min_vertices, max_vertices))
    gaps = draw(st.lists(st.floats(0.2, 1.0), min_size=m, max_size=m))
    radii = draw(st.lists(st.floats(0.5, 10.0), min_size=m, max_size=m))
    cx, cy = draw(finite), draw(finite)
    clockwise = draw(st.booleans())
    theta = np.cumsum(gaps) / np.sum(gaps) * 2.0 * math.pi
    if clockwise:
        theta = -theta
    return [(cx + r * math.cos(t), cy + r * math.sin(t)) for r, t in zip(radii, theta, strict=True)]


@settings(max_examples=30, deadline=None)
@given(vertices=star_polygons(), data=st.data())
def test_polygon_distance_against_exact_rationals(vertices, data):
    poly = Polygon(vertices)
    v = np.array(vertices)
    lo, hi = v.min(axis=0) - 3.0, v.max(axis=0) + 3.0
    xs = data.draw(st.lists(st.floats(0.0, 1.0), min_size=8, max_size=8))
    ys = data.draw(st.lists(st.floats(0.0, 1.0), min_size=8, max_size=8))
    pts = np.column_stack(
        [lo[0] + (hi[0] - lo[0]) * np.array(xs), lo[1] + (hi[1] - lo[1]) * np.array(ys)]
    )
    # Vertices and edge midpoints are on the boundary.
    pts = np.concatenate([pts, v[:2], 0.5 * (v[:2] + v[1:3])])
    got = poly.distance(pts)
    scale = float(np.max(np.abs(v))) + 3.0
    for p, g in zip(pts, got, strict=True):
        assert g == pytest.approx(reference_polygon_distance(vertices, p), abs=REL_TOL * scale)


def test_polygon_hand_cases_and_orientation():
    square = [(0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (0.0, 2.0)]
    ccw, cw = Polygon(square), Polygon(square[::-1])
    pts = [[1.0, 1.0], [3.0, 1.0], [3.0, 3.0], [1.0, 0.5], [-1.0, -1.0]]
    expect = [-1.0, 1.0, math.sqrt(2.0), -0.5, math.sqrt(2.0)]
    assert np.allclose(ccw.distance(pts), expect, rtol=0, atol=1e-15)
    assert np.array_equal(cw.distance(pts), ccw.distance(pts))
    assert ccw.signed_area == 4.0 and cw.signed_area == -4.0
    assert ccw.vertices == tuple(square)
    assert isinstance(ccw.vertices[0], tuple)
    # Non-convex: a point in the notch of an L is outside.
    ell = Polygon([(0, 0), (3, 0), (3, 1), (1, 1), (1, 3), (0, 3)])
    assert ell.distance([[2.0, 2.0]])[0] == pytest.approx(1.0, abs=1e-15)
    assert ell.distance([[1.5, 1.5]])[0] == pytest.approx(0.5, abs=1e-15)
    assert ell.distance([[0.5, 2.0]])[0] == pytest.approx(-0.5, abs=1e-15)
    # A redundant vertex in the middle of a straight side is allowed.
    Polygon([(0, 0), (1, 0), (2, 0), (2, 2)])
    assert ccw.to_dict() == {"type": "polygon", "vertices": [list(p) for p in square]}
    with pytest.raises(ValueError):
        ccw.vertex_array[0, 0] = 5.0


def test_polygon_distance_blocks_and_empty_input():
    """Large inputs are processed in blocks; the answer must not depend on the blocking."""
    poly = Polygon([(0, 0), (5, 1), (4, 4), (2, 2.5), (-1, 3)])
    pts = np.random.default_rng(2).uniform(-3, 8, size=(150_000, 2))
    whole = poly.distance(pts)
    idx = np.array([0, 1, 52_427, 52_428, 104_857, 149_999])
    assert np.array_equal(whole[idx], poly.distance(pts[idx]))
    for i in idx[:3]:
        ref = reference_polygon_distance(poly.vertices, pts[i])
        assert whole[i] == pytest.approx(ref, abs=REL_TOL * 8)
    for shape in (poly, Ellipse((0, 0), (2, 1), 0.3), Circle((0, 0), 1), Building((0, 0), 1, 1)):
        assert shape.distance(np.empty((0, 2))).shape == (0,)


def test_polygon_safety_circle_is_sec_of_vertices():
    tri = Polygon([(0.0, 0.0), (4.0, 0.0), (2.0, 3.0)])  # acute: circumcircle
    sc = tri.safety_circle
    assert sc.radius == pytest.approx(brute_force_sec(tri.vertex_array), rel=SEC_TOL)
    # circumradius = abc / (4 area)
    a, b, c = 4.0, math.hypot(2.0, 3.0), math.hypot(2.0, 3.0)
    assert sc.radius == pytest.approx(a * b * c / (4.0 * 6.0), rel=SEC_TOL)
    obtuse = Polygon([(0.0, 0.0), (10.0, 0.0), (5.0, 1.0)])  # diametral circle of the base
    assert obtuse.safety_circle.center == pytest.approx((5.0, 0.0), abs=1e-14)
    assert obtuse.safety_circle.radius == pytest.approx(5.0, rel=SEC_TOL)
    p = np.array([[9.0, 9.0]])
    assert np.array_equal(tri.safety_distance(p), sc.distance(p))


@pytest.mark.parametrize(
    "vertices, message",
    [
        ([(0, 0), (1, 0)], "at least 3"),
        ([(0, 0), (1, 0), (1, math.nan)], "finite"),
        ([(0, 0), (1, 0), ("a", 1)], "pairs"),
        ([(0, 0, 0), (1, 0, 0), (1, 1, 0)], "pairs"),
        ([(0, 0), (1, 0), (1, 0), (0, 1)], "repeated consecutive"),
        ([(0, 0), (1, 0), (0, 1), (0, 0)], "repeated consecutive"),
        ([(0, 0), (1, 1), (2, 2)], "non-zero area"),
        ([(0, 0), (4, 0), (0, 2), (1, 3)], "simple polygon"),  # bow tie
        ([(0, 0), (4, 0), (4, 4), (2, 0), (0, 4)], "simple polygon"),  # vertex on an edge
        ([(0, 0), (2, 0), (1, 0), (1, 2)], "simple polygon"),  # folds back
    ],
)
def test_polygon_validation_names_the_field(vertices, message):
    with pytest.raises(ValueError, match="Polygon.vertices") as info:
        Polygon(vertices)
    assert message in str(info.value)


# -------------------------------------------------------------------------- building


def test_building_footprint_and_safety_circle():
    b = Building((10.0, 20.0), 4.0, 30.0, 0.0)
    assert np.allclose(b.vertices, [[8, 18], [12, 18], [12, 22], [8, 22]], rtol=0, atol=1e-15)
    assert b.vertices.shape == (4, 2)
    assert isinstance(b.footprint, Polygon)
    assert b.safety_circle.center == (10.0, 20.0)
    assert b.safety_circle.radius == pytest.approx(2.0 * math.sqrt(2.0), rel=1e-15)
    pts = np.array([[10.0, 20.0], [15.0, 20.0], [14.0, 24.0]])
    assert np.allclose(b.distance(pts), [-2.0, 3.0, 2.0 * math.sqrt(2.0)], rtol=0, atol=1e-14)
    assert b.to_dict() == {
        "type": "building",
        "center": [10.0, 20.0],
        "side": 4.0,
        "height": 30.0,
        "angle_deg": 0.0,
    }


@settings(max_examples=25, deadline=None)
@given(center=st.tuples(finite, finite), side=positive, height=positive, angle=angles)
def test_building_properties(center, side, height, angle):
    b = Building(center, side, height, angle)
    v = b.vertices
    c = np.array(center)
    # Safety circle: centre and half diagonal, which is also the SEC of its corners.
    half_diag = side / math.sqrt(2.0)
    assert b.safety_circle.radius == pytest.approx(half_diag, rel=1e-14)
    assert np.allclose(np.hypot(*(v - c).T), half_diag, rtol=1e-12)
    assert b.safety_circle.radius == pytest.approx(smallest_enclosing_circle(v).radius, rel=SEC_TOL)
    # A square of the given side, rotated by angle.
    edges = np.roll(v, -1, axis=0) - v
    assert np.allclose(np.hypot(*edges.T), side, rtol=1e-12)
    assert wrap_angle(math.atan2(edges[0, 1], edges[0, 0]) - angle) == pytest.approx(0.0, abs=1e-9)
    # Distance is the footprint's; rotating points with the building leaves it unchanged.
    pts = c + np.array([[0.0, 0.0], [side, 0.3 * side], [-0.2 * side, 0.1 * side]])
    unrotated = Building(center, side, height, 0.0)
    cr, sr = math.cos(angle), math.sin(angle)
    rotated = c + (pts - c) @ np.array([[cr, sr], [-sr, cr]])
    assert np.allclose(b.distance(rotated), unrotated.distance(pts), rtol=0, atol=1e-10 * side)
    assert np.array_equal(b.distance(pts), b.footprint.distance(pts))
    assert abs(math.radians(b.to_dict()["angle_deg"]) - b.angle) <= math.ulp(b.angle)


@pytest.mark.parametrize(
    "args, field",
    [
        (((0.0, 0.0), 0.0, 1.0, 0.0), "Building.side"),
        (((0.0, 0.0), -1.0, 1.0, 0.0), "Building.side"),
        (((0.0, 0.0), 1.0, 0.0, 0.0), "Building.height"),
        (((0.0, 0.0), 1.0, math.nan, 0.0), "Building.height"),
        (((0.0, math.inf), 1.0, 1.0, 0.0), "Building.center"),
        (((0.0, 0.0), 1.0, 1.0, math.nan), "Building.angle"),
    ],
)
def test_building_validation_names_the_field(args, field):
    with pytest.raises(ValueError, match=field):
        Building(*args)


def test_obstacle_alias_and_frozen():
    obstacles = [
        Circle((0.0, 0.0), 1.0),
        Ellipse((0.0, 0.0), (2.0, 1.0), 0.0),
        Polygon([(0, 0), (1, 0), (0, 1)]),
        Building((0.0, 0.0), 1.0, 1.0, 0.0),
    ]
    for o in obstacles:
        assert isinstance(o, OBSTACLE_TYPES) and isinstance(o, Obstacle)
        assert isinstance(o.safety_circle, Circle)
        # The safety circle encloses the obstacle: points inside the obstacle are inside it.
        pts = np.random.default_rng(3).uniform(-3, 3, size=(400, 2))
        inside = o.distance(pts) < 0
        assert np.all(o.safety_distance(pts)[inside] < 0)
        assert o.to_dict()["type"] == type(o).__name__.lower()
        with pytest.raises(dataclasses.FrozenInstanceError):
            o.center = (1.0, 1.0)  # type: ignore[misc]


def test_json_degrees_round_trip():
    for d in range(-360, 361):
        assert radians_to_json_degrees(math.radians(d)) == d
    # Not every double is math.radians of a double; then the result is one ulp off at most.
    for a in np.random.default_rng(5).uniform(-7.0, 7.0, 200):
        assert abs(math.radians(radians_to_json_degrees(float(a))) - a) <= math.ulp(a)


# ------------------------------------------------------------ smallest enclosing circle


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(finite, finite), min_size=2, max_size=10))
def test_sec_against_brute_force(points):
    p = np.array(points)
    # The brute-force reference squares coordinates; keep it away from underflow (the
    # algorithm itself is scale-free, see the scaling test).
    assume(np.max(np.ptp(p, axis=0)) > 1e-3)
    sec = smallest_enclosing_circle(p)
    scale = float(np.max(np.ptp(p, axis=0)))
    assert np.all(sec.distance(p) <= 0.0)  # containment holds exactly in floating point
    assert sec.radius == pytest.approx(brute_force_sec(p), abs=SEC_TOL * scale)


@settings(max_examples=20, deadline=None)
@given(
    st.lists(st.tuples(finite, finite), min_size=3, max_size=8),
    st.sampled_from([-900, -300, 300, 900]),
)
def test_sec_is_scale_free(points, power):
    """Scaling by a power of two is exact, so the circle must scale exactly, even where
    squared coordinates would underflow or overflow."""
    p = np.array(points)
    assume(np.max(np.ptp(p, axis=0)) > 1e-3)
    base = smallest_enclosing_circle(p)
    scaled = smallest_enclosing_circle(np.ldexp(p, power))
    assert scaled.radius == pytest.approx(math.ldexp(base.radius, power), rel=1e-14)
    assert np.allclose(np.ldexp(scaled.center, -power), base.center, rtol=0, atol=1e-13 * 50)


def test_sec_degenerate_sets():
    # Collinear: half the extreme distance.
    line = np.column_stack([np.linspace(0, 10, 7), np.linspace(0, 5, 7)])
    sec = smallest_enclosing_circle(line)
    assert sec.radius == pytest.approx(0.5 * math.hypot(10, 5), rel=SEC_TOL)
    assert sec.center == pytest.approx((5.0, 2.5), abs=1e-13)
    # Duplicates and co-circular points (regular polygon).
    t = np.linspace(0, 2 * math.pi, 12, endpoint=False)
    ring = np.column_stack([3 + 2 * np.cos(t), -1 + 2 * np.sin(t)])
    sec = smallest_enclosing_circle(np.concatenate([ring, ring, [[3.0, -1.0]]]))
    assert sec.radius == pytest.approx(2.0, rel=SEC_TOL)
    assert sec.center == pytest.approx((3.0, -1.0), abs=1e-13)
    for bad in [[[1.0, 1.0]], [[1.0, 1.0], [1.0, 1.0]], np.empty((0, 2))]:
        with pytest.raises(ValueError, match="points must contain at least two distinct"):
            smallest_enclosing_circle(bad)
    with pytest.raises(ValueError, match="points must be finite"):
        smallest_enclosing_circle([[0.0, 0.0], [math.nan, 1.0]])


def test_sec_large_set_optimality_certificate():
    """For many points brute force is too slow; check the optimality certificate instead:
    every point is inside and the points on the circle are in no open half-circle (the
    centre lies in their convex hull), which characterises the minimal circle."""
    rng = np.random.default_rng(11)
    for pts in [rng.normal(size=(3000, 2)), rng.uniform(-1, 1, size=(3000, 2)) * [5, 1]]:
        sec = smallest_enclosing_circle(pts)
        d = sec.distance(pts)
        assert np.all(d <= 0.0)
        on = pts[d >= -SEC_TOL * sec.radius]
        assert len(on) >= 2
        ang = np.sort(np.arctan2(*(on - sec.center).T[::-1]))
        gaps = np.diff(np.concatenate([ang, [ang[0] + 2 * math.pi]]))
        assert np.max(gaps) <= math.pi + 1e-9


# ------------------------------------------------------------------ segment crossings


def test_segment_crossing_hand_case():
    circle = Circle((0.0, 0.0), 1.0)
    x = segment_circle_crossings([-2.0, 0.5], [2.0, 0.5], circle)
    h = math.sqrt(0.75)
    assert x.hits and not x.starts_inside and not x.ends_inside
    assert x.entry_parameter == pytest.approx(2.0 - h, abs=1e-15)
    assert x.exit_parameter == pytest.approx(2.0 + h, abs=1e-15)
    assert np.allclose(x.entry_point, [-h, 0.5], rtol=0, atol=1e-15)
    assert np.allclose(x.exit_point, [h, 0.5], rtol=0, atol=1e-15)
    assert x.inside_intervals == ((x.entry_parameter, x.exit_parameter),)
    assert x.length == 4.0


def test_segment_tangent_miss_and_partial_cases():
    circle = Circle((0.0, 0.0), 1.0)
    tangent = segment_circle_crossings([-2.0, 1.0], [2.0, 1.0], circle)
    assert not tangent.hits and math.isnan(tangent.entry_parameter)
    assert np.all(np.isnan(tangent.exit_point)) and tangent.inside_intervals == ()
    short = segment_circle_crossings([-3.0, 0.0], [-1.5, 0.0], circle)  # stops before
    assert not short.hits and math.isnan(short.entry_parameter)
    touching = segment_circle_crossings([-3.0, 0.0], [-1.0, 0.0], circle)  # ends on it
    assert not touching.hits and math.isnan(touching.entry_parameter)
    start_in = segment_circle_crossings([0.0, 0.0], [3.0, 0.0], circle)
    assert start_in.hits and start_in.starts_inside and not start_in.ends_inside
    assert math.isnan(start_in.entry_parameter) and start_in.exit_parameter == 1.0
    inside = segment_circle_crossings([-0.5, 0.0], [0.5, 0.0], circle)
    assert inside.hits and inside.starts_inside and inside.ends_inside
    assert math.isnan(inside.entry_parameter) and math.isnan(inside.exit_parameter)
    assert inside.inside_intervals == ((0.0, 1.0),)
    from_boundary = segment_circle_crossings([-1.0, 0.0], [0.0, 0.0], circle)
    assert from_boundary.entry_parameter == 0.0 and not from_boundary.starts_inside
    to_boundary = segment_circle_crossings([0.0, 0.0], [0.0, 1.0], circle)
    assert to_boundary.exit_parameter == 1.0 and not to_boundary.ends_inside
    point_in = segment_circle_crossings([0.1, 0.1], [0.1, 0.1], circle)
    assert point_in.hits and point_in.length == 0.0 and math.isnan(point_in.entry_parameter)
    point_out = segment_circle_crossings([2.0, 0.0], [2.0, 0.0], circle)
    assert not point_out.hits


@pytest.mark.parametrize("gap", [1e-4, 1e-8, 1e-12])
def test_near_tangent_crossings(gap):
    """Chords of length ~sqrt(gap): the crossings stay on the circle and match the chord
    from the right triangle (half chord sqrt((r - h)(r + h)))."""
    circle = Circle((0.0, 0.0), 1.0)
    h = 1.0 - gap
    half = math.sqrt((1.0 - h) * (1.0 + h))
    x = segment_circle_crossings([-2.0, h], [2.0, h], circle)
    assert x.hits
    assert x.entry_parameter == pytest.approx(2.0 - half, abs=1e-15)
    assert x.exit_parameter == pytest.approx(2.0 + half, abs=1e-15)
    for pt in (x.entry_point, x.exit_point):
        assert abs(math.hypot(*pt) - 1.0) <= ON_CIRCLE_TOL
    # Arc circle of radius 1 about the origin against a unit circle about (2 - gap, 0).
    d = 2.0 - gap
    other = Circle((d, 0.0), 1.0)
    alpha = math.atan2(math.sqrt((1.0 - d / 2) * (1.0 + d / 2)), d / 2)
    y = arc_circle_crossings([0.0, 0.0], 1.0, -0.5, 1.0, other)
    assert y.hits
    assert y.entry_parameter == pytest.approx(0.5 - alpha, abs=1e-15)
    assert y.exit_parameter == pytest.approx(0.5 + alpha, abs=1e-15)
    for pt in (y.entry_point, y.exit_point):
        assert abs(math.hypot(pt[0] - d, pt[1]) - 1.0) <= ON_CIRCLE_TOL


@settings(max_examples=60, deadline=None)
@given(
    p0=st.tuples(finite, finite),
    p1=st.tuples(finite, finite),
    center=st.tuples(finite, finite),
    radius=st.floats(0.5, 40.0),
)
def test_segment_crossings_against_sampling(p0, p1, center, radius):
    assume(math.dist(p0, p1) > 1e-3)
    circle = Circle(center, radius)
    x = segment_circle_crossings(p0, p1, circle)
    scale = max(map(abs, [*p0, *p1, *center, radius]))

    def sample(u):
        return segment_point(p0, p1, u)

    check_crossing_against_samples(x, sample, circle, scale)
    # The line's distance to the centre, to keep near-tangent examples out of the
    # just-beyond check (the radial rate vanishes at tangency).
    d = np.subtract(p1, p0) / math.dist(p0, p1)
    w = np.subtract(p0, center)
    h = abs(d[0] * w[1] - d[1] * w[0])
    if abs(h - radius) > 1e-3 * radius:
        check_just_beyond(x, sample, circle, scale)
    # Reversed: the end-point flags come from the same end-point computations, so they
    # agree exactly, on the circle or not.
    y = segment_circle_crossings(p1, p0, circle)
    reversed_matches(x, y, 1e-12 * scale, flags=True)


# ---------------------------------------------------------------------- arc crossings


def test_arc_crossing_hand_cases():
    # Arc circle |x| = 2 meets the circle about (2, 0) of radius 2 at polar angles +-60 deg.
    circle = Circle((2.0, 0.0), 2.0)
    x = arc_circle_crossings([0.0, 0.0], 2.0, -math.pi / 2, math.pi, circle)
    assert x.hits and not x.starts_inside and not x.ends_inside
    assert x.entry_parameter == pytest.approx(2.0 * math.pi / 6, abs=1e-14)
    assert x.exit_parameter == pytest.approx(2.0 * 5 * math.pi / 6, abs=1e-14)
    assert np.allclose(x.entry_point, [1.0, -math.sqrt(3.0)], rtol=0, atol=1e-14)
    assert np.allclose(x.exit_point, [1.0, math.sqrt(3.0)], rtol=0, atol=1e-14)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_arc_crossing_across_pi(sign):
    # Circle about (-2, 0): crossings at +-120 deg; the arc runs through 180 deg.
    circle = Circle((-2.0, 0.0), 2.0)
    x = arc_circle_crossings([0.0, 0.0], 2.0, sign * math.pi / 2, sign * math.pi, circle)
    assert x.entry_parameter == pytest.approx(2.0 * math.pi / 6, abs=1e-14)
    assert x.exit_parameter == pytest.approx(2.0 * 5 * math.pi / 6, abs=1e-14)
    assert np.allclose(x.entry_point, [-1.0, sign * math.sqrt(3.0)], rtol=0, atol=1e-14)
    assert np.allclose(x.exit_point, [-1.0, -sign * math.sqrt(3.0)], rtol=0, atol=1e-14)
    # The same arc with its start angle given 2*pi off.
    y = arc_circle_crossings(
        [0.0, 0.0], 2.0, sign * math.pi / 2 - 4 * math.pi, sign * math.pi, circle
    )
    assert y.entry_parameter == pytest.approx(x.entry_parameter, abs=1e-13)


def test_arc_special_configurations():
    origin = [0.0, 0.0]
    # Coincident circles: on the boundary throughout, never strictly inside.
    coincident = arc_circle_crossings(origin, 2.0, 0.0, 1.0, Circle((0.0, 0.0), 2.0))
    assert not coincident.hits and math.isnan(coincident.entry_parameter)
    # Concentric: inside throughout, or never.
    inner = arc_circle_crossings(origin, 1.0, 0.3, -2.0, Circle((0.0, 0.0), 2.0))
    assert inner.hits and inner.starts_inside and inner.ends_inside
    assert inner.inside_intervals == ((0.0, 2.0),) and math.isnan(inner.exit_parameter)
    outer = arc_circle_crossings(origin, 3.0, 0.3, 2.0, Circle((0.0, 0.0), 2.0))
    assert not outer.hits
    # Obstacle circle inside the arc's circle, and disjoint circles.
    assert not arc_circle_crossings(origin, 5.0, 0.0, 6.0, Circle((1.0, 0.0), 2.0)).hits
    assert not arc_circle_crossings(origin, 1.0, 0.0, 6.0, Circle((5.0, 0.0), 2.0)).hits
    # Externally tangent at (2, 0).
    ext = arc_circle_crossings([3.0, 0.0], 1.0, math.pi / 2, math.pi, Circle((0.0, 0.0), 2.0))
    assert not ext.hits and math.isnan(ext.entry_parameter)
    # Internally tangent at (2, 0): inside except at the touching point, at parameter pi/2.
    it = arc_circle_crossings([1.0, 0.0], 1.0, -math.pi / 2, math.pi, Circle((0.0, 0.0), 2.0))
    assert it.hits and it.starts_inside and it.ends_inside
    assert math.isnan(it.entry_parameter) and math.isnan(it.exit_parameter)
    assert len(it.inside_intervals) == 2
    assert it.inside_intervals[0] == pytest.approx((0.0, math.pi / 2), abs=1e-15)
    assert it.inside_intervals[1] == pytest.approx((math.pi / 2, math.pi), abs=1e-15)
    # Zero sweep: a point.
    assert arc_circle_crossings(origin, 1.0, 0.0, 0.0, Circle((1.0, 0.0), 0.5)).hits
    # Nearly a full turn starting inside: leaves, re-enters, ends inside.
    loop = arc_circle_crossings(origin, 2.0, 0.0, 2 * math.pi - 0.1, Circle((2.0, 0.0), 1.0))
    assert loop.starts_inside and loop.ends_inside and len(loop.inside_intervals) == 2
    assert loop.exit_parameter < loop.entry_parameter


@settings(max_examples=60, deadline=None)
@given(
    arc_center=st.tuples(finite, finite),
    arc_radius=st.floats(0.5, 30.0),
    start_angle=angles,
    sweep=st.floats(-3.0 * math.pi, 3.0 * math.pi).filter(lambda s: abs(s) > 1e-3),
    center=st.tuples(finite, finite),
    radius=st.floats(0.5, 40.0),
)
def test_arc_crossings_against_sampling(arc_center, arc_radius, start_angle, sweep, center, radius):
    circle = Circle(center, radius)
    x = arc_circle_crossings(arc_center, arc_radius, start_angle, sweep, circle)
    assert x.length == pytest.approx(arc_radius * abs(sweep), rel=1e-15)
    scale = max(map(abs, [*arc_center, *center, radius, arc_radius]))

    def sample(u):
        return arc_point(arc_center, arc_radius, start_angle, sweep, u)

    check_crossing_against_samples(x, sample, circle, scale)
    dist = math.dist(arc_center, center)
    if min(abs(dist - arc_radius - radius), abs(dist - abs(arc_radius - radius))) > 1e-3 * scale:
        check_just_beyond(x, sample, circle, scale)
    end_angle = start_angle + sweep
    y = arc_circle_crossings(arc_center, arc_radius, end_angle, -sweep, circle)
    reversed_matches(x, y, 1e-11 * scale, flags=clearly_off(sample, circle, x.length, scale))


# ---------------------------------------------------------------- distances to pieces


def reference_piece_distance(sample, length: float, p: np.ndarray) -> float:
    """Dense sampling of the piece, Brent refinement around the best samples, end points."""
    u = np.linspace(0.0, length, 4001)
    d = np.hypot(*(sample(u) - p).T)

    def f(t: float) -> float:
        return float(np.hypot(*(sample(t)[0] - p)))

    best = min(float(d[0]), float(d[-1]))
    h = u[1] - u[0]
    for i in np.argsort(d)[:3]:
        # Clamp to the piece: the minimum over [0, length] only.
        best = min(best, refine_minimum(lambda t: f(min(max(t, 0.0), length)), float(u[i]), h))
    return best


def check_piece_distance(r: PieceDistance, sample, length: float, pts: np.ndarray, scale):
    assert r.distance.shape == (len(pts),) and r.parameter.shape == (len(pts),)
    assert np.all((r.parameter >= 0.0) & (r.parameter <= length))
    at = sample(r.parameter)
    assert np.allclose(r.nearest, at, rtol=0, atol=1e-12 * scale)
    assert np.allclose(np.hypot(*(pts - at).T), r.distance, rtol=0, atol=1e-12 * scale)
    for p, d in zip(pts, r.distance, strict=True):
        assert d == pytest.approx(reference_piece_distance(sample, length, p), abs=REL_TOL * scale)


@settings(max_examples=25, deadline=None)
@given(
    p0=st.tuples(finite, finite),
    p1=st.tuples(finite, finite),
    pts=st.lists(st.tuples(finite, finite), min_size=1, max_size=5),
)
def test_min_distance_to_segment_against_sampling(p0, p1, pts):
    assume(math.dist(p0, p1) > 1e-3)
    pts = np.array(pts)
    r = min_distance_to_segment(pts, p0, p1)
    scale = max(1.0, float(np.max(np.abs([*p0, *p1, *pts.ravel()]))))
    check_piece_distance(r, lambda u: segment_point(p0, p1, u), math.dist(p0, p1), pts, scale)


def test_min_distance_to_segment_hand_cases():
    r = min_distance_to_segment([[1.0, 2.0], [-3.0, 0.0], [7.0, -4.0]], [0.0, 0.0], [4.0, 0.0])
    assert np.allclose(r.distance, [2.0, 3.0, 5.0], rtol=0, atol=1e-15)
    assert np.allclose(r.parameter, [1.0, 0.0, 4.0], rtol=0, atol=1e-15)
    zero = min_distance_to_segment([[3.0, 4.0]], [0.0, 0.0], [0.0, 0.0])
    assert zero.distance[0] == 5.0 and zero.parameter[0] == 0.0
    with pytest.raises(ValueError):
        r.distance[0] = 1.0


@settings(max_examples=25, deadline=None)
@given(
    arc_center=st.tuples(finite, finite),
    arc_radius=st.floats(0.5, 30.0),
    start_angle=angles,
    sweep=st.floats(-3.0 * math.pi, 3.0 * math.pi).filter(lambda s: abs(s) > 1e-3),
    offsets=st.lists(st.tuples(st.floats(-2.0, 2.0), st.floats(-2.0, 2.0)), min_size=1, max_size=4),
)
def test_min_distance_to_arc_against_sampling(arc_center, arc_radius, start_angle, sweep, offsets):
    pts = np.array(arc_center) + arc_radius * np.array(offsets)
    r = min_distance_to_arc(pts, arc_center, arc_radius, start_angle, sweep)
    scale = max(1.0, float(np.max(np.abs([*arc_center, arc_radius, *pts.ravel()]))))

    def sample(u):
        return arc_point(arc_center, arc_radius, start_angle, sweep, u)

    check_piece_distance(r, sample, arc_radius * abs(sweep), pts, scale)


def test_min_distance_to_arc_hand_cases():
    # Quarter arc from angle 0 to pi/2 on the unit circle, and its clockwise twin.
    pts = [[2.0, 2.0], [0.0, 0.0], [0.0, -1.0], [-1.0, 0.0], [0.5, 0.0]]
    r = min_distance_to_arc(pts, [0.0, 0.0], 1.0, 0.0, math.pi / 2)
    expect = [2 * math.sqrt(2) - 1, 1.0, math.sqrt(2), math.sqrt(2), 0.5]
    assert np.allclose(r.distance, expect, rtol=0, atol=1e-15)
    # centre: ties resolve to the start; (0, -1) nearer the start, (-1, 0) nearer the end.
    assert np.allclose(r.parameter, [math.pi / 4, 0.0, 0.0, math.pi / 2, 0.0], atol=1e-15)
    # Clockwise across +-pi: from angle -3pi/4 through pi to 3pi/4.
    r = min_distance_to_arc(
        [[-3.0, 0.0], [3.0, 0.0]], [0.0, 0.0], 2.0, -3 * math.pi / 4, -math.pi / 2
    )
    assert r.distance[0] == pytest.approx(1.0, abs=1e-15)
    assert r.parameter[0] == pytest.approx(2.0 * math.pi / 4, abs=1e-14)
    assert r.distance[1] == pytest.approx(math.dist([3, 0], [-math.sqrt(2), math.sqrt(2)]))
    # Beyond a full turn every polar angle is on the arc; the first passage is reported.
    r = min_distance_to_arc([[0.0, -5.0]], [0.0, 0.0], 1.0, 0.0, 3 * math.pi)
    assert r.distance[0] == pytest.approx(4.0) and r.parameter[0] == pytest.approx(1.5 * math.pi)


# ---------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "call, field",
    [
        (lambda: segment_circle_crossings([0.0], [1.0, 1.0], Circle((0, 0), 1)), "p0"),
        (lambda: segment_circle_crossings([0.0, 0.0], [1.0, math.nan], Circle((0, 0), 1)), "p1"),
        (lambda: segment_circle_crossings([0.0, 0.0], [1.0, 1.0], (0, 0, 1)), "circle"),
        (lambda: arc_circle_crossings([0.0, 0.0], 0.0, 0.0, 1.0, Circle((0, 0), 1)), "arc_radius"),
        (lambda: arc_circle_crossings([0.0, 0.0], -1.0, 0.0, 1.0, Circle((0, 0), 1)), "arc_radius"),
        (
            lambda: arc_circle_crossings([0.0, 0.0], 1.0, math.nan, 1.0, Circle((0, 0), 1)),
            "start_angle",
        ),
        (lambda: arc_circle_crossings([0.0, 0.0], 1.0, 0.0, math.inf, Circle((0, 0), 1)), "sweep"),
        (lambda: arc_circle_crossings(["x", 0.0], 1.0, 0.0, 1.0, Circle((0, 0), 1)), "arc_center"),
        (lambda: arc_circle_crossings([0.0, 0.0], 1.0, 0.0, 1.0, None), "circle"),
        (lambda: min_distance_to_segment([[math.nan, 0.0]], [0, 0], [1, 0]), "points"),
        (lambda: min_distance_to_segment([[0.0, 0.0]], [0, 0, 0], [1, 0]), "p0"),
        (lambda: min_distance_to_arc([[0.0, 0.0]], [0, 0], math.nan, 0.0, 1.0), "arc_radius"),
        (lambda: min_distance_to_arc([[0.0, 0.0]], [0, 0], 1.0, 0.0, math.nan), "sweep"),
        (lambda: min_distance_to_arc(np.zeros((2, 3)), [0, 0], 1.0, 0.0, 1.0), "points"),
        (lambda: Ellipse((0, 0), (1, 1), 0).distance([[math.inf, 0.0]]), "points"),
    ],
)
def test_piece_validation_names_the_argument(call, field):
    with pytest.raises(ValueError, match=field):
        call()


def test_results_are_frozen():
    x = segment_circle_crossings([-2.0, 0.0], [2.0, 0.0], Circle((0.0, 0.0), 1.0))
    with pytest.raises(dataclasses.FrozenInstanceError):
        x.hits = False  # type: ignore[misc]
    with pytest.raises(ValueError):
        x.entry_point[0] = 0.0
    r = min_distance_to_arc([[0.0, 0.0]], [0.0, 0.0], 1.0, 0.0, 1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.distance = np.zeros(1)  # type: ignore[misc]


def test_wrap_angle_of_a_float_is_the_array_arithmetic() -> None:
    rng = np.random.default_rng(5)
    x = np.concatenate(
        [rng.uniform(-50, 50, 5000), rng.uniform(-1e6, 1e6, 500), [0.0, -0.0, np.pi, -np.pi]]
    )
    wrapped = wrap_angle(x)
    assert all(wrap_angle(float(v)) == w for v, w in zip(x, wrapped, strict=True))
    assert all(-np.pi < w <= np.pi for w in wrapped)


@pytest.mark.parametrize("field", [0, 1, 2])
@pytest.mark.parametrize("bad", [math.inf, -math.inf, math.nan])
def test_pose_rejects_non_finite_floats_in_every_field(field, bad):
    # Plain floats take Pose's fast path: it must reject exactly what the full check does.
    values = [1.5, -2.0, 0.25]
    values[field] = bad
    name = ("x", "y", "heading")[field]
    with pytest.raises(ValueError, match=f"Pose.{name} must be a finite number"):
        Pose(*values)


def test_pose_fields_are_plain_floats_whatever_number_type_comes_in():
    for values in [(1, 2, 3), (np.float64(1.0), 2.0, 3.0), (1.0, np.int64(2), np.float32(0.5))]:
        p = Pose(*values)
        assert all(type(v) is float for v in (p.x, p.y, p.heading))
        assert (p.x, p.y, p.heading) == tuple(float(v) for v in values)
    big = Pose(1e308, -1e308, 1e308)  # finite extremes: x - x is 0, no overflow
    assert (big.x, big.y, big.heading) == (1e308, -1e308, 1e308)
    with pytest.raises(ValueError, match="Pose.y"):
        Pose(0.0, np.float64(math.inf), 0.0)
