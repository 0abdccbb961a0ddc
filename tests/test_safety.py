"""The verifier against planted violations with hand-computed places, times and amounts,
against the shared closed forms of ``planner.geometry``, and against brute force."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize_scalar
from scipy.special import erf

from planner import safety
from planner.curves import bezier, clothoid, dubins, ph
from planner.curves.path import Arc, Chain, Line, as_arc_lengths, flatten
from planner.geometry import (
    Circle,
    Ellipse,
    Pose,
    min_distance_to_arc,
    min_distance_to_segment,
)
from planner.plan import Plan
from planner.report import ViolationKind
from planner.scenario import UAV, Scenario, Waypoint

#: Closed-form answers (hand geometry) are met to rounding: 1e-12 absolute on quantities of
#: size ~10 leaves a few hundred ulps for the verifier's arithmetic.
EXACT = 1e-12
#: Refined extremes (Newton on sampled segments, minima in time) are promised to 1e-9.
REFINED = 1e-9
#: Entry / exit points of a conflict are located by Newton to 1e-10 relative.
BOUNDARY = 1e-9


# --------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------


def uav(uid: str, path: Any, *, speed=1.0, kappa_max=0.2, radius=1.0, waypoints=None) -> UAV:
    """A UAV whose waypoints are its path's start and end poses unless given."""
    if waypoints is None:
        a, b = path.start, path.end
        waypoints = (Waypoint(a.x, a.y, a.heading), Waypoint(b.x, b.y, b.heading))
    return UAV(uid, tuple(waypoints), speed, kappa_max, radius)


def scenario_plan(
    uavs_paths: list[tuple[UAV, Any]], obstacles=(), arrival="free", **kw
) -> tuple[Scenario, Plan]:
    sc = Scenario("test", tuple(u for u, _ in uavs_paths), tuple(obstacles), arrival=arrival, **kw)
    plan = Plan.for_scenario(sc, "test", "test", {u.id: p for u, p in uavs_paths})
    return sc, plan


def only(report, kind: ViolationKind):
    found = [v for v in report.violations if v.kind == kind]
    assert len(found) == 1, report.violations
    return found[0]


@dataclass(frozen=True)
class SampledArc:
    """A circular arc that is *not* an ``Arc``: the verifier must sample and refine it."""

    start: Pose
    curvature_value: float
    length: float

    def _arc(self) -> Arc:
        return Arc(self.start, self.curvature_value, self.length)

    @property
    def end(self) -> Pose:
        return self._arc().end

    def poses(self, s):
        return self._arc().poses(s)

    def curvature(self, s):
        return self._arc().curvature(s)


@dataclass(frozen=True)
class BumpPath:
    """A straight heading +x whose curvature has a narrow Gaussian bump of height ``height``
    and width ``width`` at ``s0`` (much narrower than the verifier's sample spacing).

    The heading is the exact integral of the curvature; positions are those of the straight
    line (curvature and heading are what the curvature check reads)."""

    height: float
    width: float
    s0: float
    length: float

    @property
    def start(self) -> Pose:
        return Pose(0.0, 0.0, float(self._heading(np.array([0.0]))[0]))

    @property
    def end(self) -> Pose:
        return Pose(self.length, 0.0, float(self._heading(np.array([self.length]))[0]))

    def _heading(self, s: np.ndarray) -> np.ndarray:
        c = self.height * self.width * math.sqrt(math.pi) / 2.0
        return c * (erf((s - self.s0) / self.width) + erf(self.s0 / self.width))

    def poses(self, s):
        s = as_arc_lengths(s, self.length)
        return np.column_stack([s, np.zeros_like(s), self._heading(s)])

    def curvature(self, s):
        s = as_arc_lengths(s, self.length)
        return self.height * np.exp(-(((s - self.s0) / self.width) ** 2))


@dataclass(frozen=True)
class Broken:
    """A composite path whose elements do not meet (as a plan from another tool might)."""

    elements: tuple[Any, ...]

    @property
    def length(self) -> float:
        return sum(e.length for e in self.elements)

    @property
    def start(self) -> Pose:
        return self.elements[0].start

    @property
    def end(self) -> Pose:
        return self.elements[-1].end

    def poses(self, s):
        s = as_arc_lengths(s, self.length)
        out = np.empty((s.size, 3))
        off = 0.0
        for i, e in enumerate(self.elements):
            last = i == len(self.elements) - 1
            mask = (s >= off) & ((s <= off + e.length) if last else (s < off + e.length))
            out[mask] = e.poses(s[mask] - off)
            off += e.length
        return out

    def curvature(self, s):
        return np.zeros(as_arc_lengths(s, self.length).size)


# --------------------------------------------------------------------------------------
# obstacles: lines and arcs in closed form
# --------------------------------------------------------------------------------------


def test_line_through_circle_found_where_and_when():
    line = Line(Pose(0.0, 0.0, 0.0), 20.0)
    circle = Circle((10.0, 1.0), 3.0)
    u = uav("A", line, speed=2.0, radius=0.5)
    sc, plan = scenario_plan([(u, line)], [circle])
    report = safety.verify(sc, plan)
    v = only(report, ViolationKind.OBSTACLE)
    # Distance from the line to the centre is 1; safety circles sum to 3.5.
    assert v.uavs == ("A",)
    assert v.s == pytest.approx(10.0, abs=EXACT)
    assert v.t == pytest.approx(5.0, abs=EXACT)
    assert v.amount == pytest.approx(2.5, abs=EXACT)
    assert v.where == pytest.approx((10.0, 0.0), abs=EXACT)
    assert "obstacles[0]" in v.detail and "circle" in v.detail
    assert report.min_obstacle_clearance == pytest.approx(-2.5, abs=EXACT)
    assert not report.feasible
    (c,) = safety.obstacle_conflicts(line, [circle], 0.5)
    half = math.sqrt(3.5**2 - 1.0)
    assert (c.start, c.end) == pytest.approx((10.0 - half, 10.0 + half), abs=EXACT)
    assert c.obstacle_index == 0 and c.depth == pytest.approx(2.5, abs=EXACT)


def test_line_passing_circle_is_feasible_with_exact_clearance():
    line = Line(Pose(0.0, 0.0, 0.3), 20.0)
    # A point 5 to the left of the line's midpoint.
    mid = np.array([10.0 * math.cos(0.3), 10.0 * math.sin(0.3)])
    centre = mid + 5.0 * np.array([-math.sin(0.3), math.cos(0.3)])
    circle = Circle(tuple(centre), 2.0)
    sc, plan = scenario_plan([(uav("A", line), line)], [circle])
    report = safety.verify(sc, plan)
    assert report.feasible and report.violations == ()
    assert report.min_obstacle_clearance == pytest.approx(2.0, abs=EXACT)
    assert report.max_curvature_ratio == 0.0
    assert report.min_separation == math.inf
    res = safety.min_clearance(line, circle, 1.0)
    assert res.distance == pytest.approx(2.0, abs=EXACT)
    assert res.s == pytest.approx(10.0, abs=1e-9)


def test_arc_grazing_and_penetrating_in_closed_form():
    arc = Arc(Pose(0.0, 0.0, 0.0), 0.1, 10.0 * math.pi)  # half circle about (0, 10)
    r_uav, big_r = 1.0, 2.0
    for gap in (0.0, 0.4, -0.3):
        m = 10.0 + big_r + r_uav + gap  # outside the arc's circle, due east of its centre
        circle = Circle((m, 10.0), big_r)
        res = safety.min_clearance(arc, circle, r_uav)
        assert res.distance == pytest.approx(gap, abs=EXACT)
        assert res.s == pytest.approx(5.0 * math.pi, abs=1e-9)
        conflicts = safety.obstacle_conflicts(arc, [circle], r_uav)
        if gap >= 0.0:
            assert conflicts == ()  # tangent safety circles are allowed
        else:
            (c,) = conflicts
            rho = big_r + r_uav
            alpha = math.acos((100.0 + m * m - rho * rho) / (20.0 * m))
            assert c.depth == pytest.approx(-gap, abs=EXACT)
            assert c.s == pytest.approx(5.0 * math.pi, abs=1e-9)
            assert (c.start, c.end) == pytest.approx(
                (10.0 * (math.pi / 2 - alpha), 10.0 * (math.pi / 2 + alpha)), abs=1e-9
            )
    # On the concave side: 3 from the arc's centre, nearest at the same place.
    inner = safety.min_clearance(arc, Circle((3.0, 10.0), 1.0), 0.5)
    assert inner.distance == pytest.approx(7.0 - 1.5, abs=EXACT)


@settings(max_examples=40, deadline=None)
@given(
    st.floats(-3.0, 3.0),
    st.floats(0.02, 0.5) | st.floats(-0.5, -0.02),
    st.floats(0.5, 60.0),
    st.floats(-30.0, 30.0),
    st.floats(-30.0, 30.0),
    st.floats(0.1, 5.0),
)
def test_closed_form_clearance_matches_geometry_helpers(h, k, length, cx, cy, big_r):
    """Lines and arcs against the shared closed forms of planner.geometry."""
    start = Pose(1.0, -2.0, h)
    circle = Circle((cx, cy), big_r)
    line = Line(start, length)
    ref = min_distance_to_segment([[cx, cy]], [start.x, start.y], [line.end.x, line.end.y])
    got = safety.min_clearance(line, circle, 0.5)
    assert got.distance == pytest.approx(ref.distance[0] - big_r - 0.5, abs=1e-9)
    arc = Arc(start, k, length)
    phi0 = math.atan2(start.y - arc.center[1], start.x - arc.center[0])
    ref = min_distance_to_arc([[cx, cy]], arc.center, arc.radius, phi0, arc.sweep)
    got = safety.min_clearance(arc, circle, 0.5)
    assert got.distance == pytest.approx(ref.distance[0] - big_r - 0.5, abs=1e-9)
    # The reported point is on the path, at the reported arc length.
    assert got.point == pytest.approx(arc.poses([got.s])[0, :2], abs=1e-9)


# --------------------------------------------------------------------------------------
# obstacles: sampled segments
# --------------------------------------------------------------------------------------


def test_sampled_arc_matches_the_closed_form():
    """The same arc as an opaque segment: the refinement reproduces the closed forms."""
    start, k, length = Pose(0.0, 0.0, 0.0), 0.1, 10.0 * math.pi
    opaque = SampledArc(start, k, length)
    for centre, big_r in (((12.7, 10.0), 2.0), ((3.0, 10.0), 1.0), ((-4.0, 3.0), 1.5)):
        circle = Circle(centre, big_r)
        exact = safety.min_clearance(Arc(start, k, length), circle, 1.0)
        got = safety.min_clearance(opaque, circle, 1.0)
        assert got.distance == pytest.approx(exact.distance, abs=REFINED)
        assert got.s == pytest.approx(exact.s, abs=1e-6)
        exact_c = safety.obstacle_conflicts(Arc(start, k, length), [circle], 1.0)
        got_c = safety.obstacle_conflicts(opaque, [circle], 1.0)
        assert len(got_c) == len(exact_c)
        for a, b in zip(got_c, exact_c, strict=True):
            assert (a.start, a.end) == pytest.approx((b.start, b.end), abs=BOUNDARY)
            assert a.depth == pytest.approx(b.depth, abs=REFINED)


def test_narrow_dip_between_samples_is_found():
    """A tiny obstacle passed at 1e-4: the clearance dips far below every sample."""
    curve = bezier.BezierCurve(np.array([[0.0, 0.0], [10.0, 8.0], [20.0, -6.0], [30.0, 2.0]]))
    # Closest approach to a point just off the curve at parameter t = 0.43.
    t0 = 0.43
    p = curve.point(np.array([t0]))[0]
    d = curve.hodograph(np.array([t0]))[0]
    normal = np.array([-d[1], d[0]]) / math.hypot(*d)
    big_r, r_uav, gap = 0.3, 0.2, 1e-4
    centre = p + (big_r + r_uav + gap) * normal
    res = safety.min_clearance(curve, Circle(tuple(centre), big_r), r_uav)

    # Independent reference: dense parameter sampling refined by Brent in t.
    def dist(t):
        q = curve.point(np.array([t]))[0]
        return math.hypot(q[0] - centre[0], q[1] - centre[1]) - big_r - r_uav

    tt = np.linspace(0.0, 1.0, 20001)
    qs = curve.point(tt)
    i = int(np.argmin(np.hypot(qs[:, 0] - centre[0], qs[:, 1] - centre[1])))
    best = minimize_scalar(
        dist, bounds=(tt[max(i - 1, 0)], tt[i + 1]), method="bounded", options={"xatol": 1e-14}
    )
    assert best.fun == pytest.approx(gap, abs=1e-9)  # the construction is what it says
    assert res.distance == pytest.approx(best.fun, abs=REFINED)
    # Samples at the verifier's spacing (a quarter of the safety radius) alone would be off
    # by far more than the promised accuracy: the minimum lies between them.
    s = np.linspace(0.0, curve.length, math.ceil(curve.length / (0.25 * r_uav)) + 1)
    sampled = np.hypot(*(curve.poses(s)[:, :2] - centre).T).min() - big_r - r_uav
    assert sampled - best.fun > 1000 * REFINED
    assert res.s == pytest.approx(float(curve.arc_length(np.array([best.x]))[0]), abs=1e-6)


@settings(max_examples=20, deadline=None)
@given(
    st.floats(-1.5, 1.5),
    st.floats(8.0, 30.0),
    st.floats(-10.0, 10.0),
    st.floats(-1.5, 1.5),
    st.floats(0.0, 1.0),
    st.floats(-4.0, 4.0),
    st.floats(0.5, 4.0),
)
def test_ph_clearance_matches_brute_force(h0, dx, dy, h1, frac, off, big_r):
    curve = ph.quintic_hermite(Pose(0.0, 0.0, h0), Pose(dx, dy, h1))
    p = curve.point(np.array([frac]))[0]
    centre = p + np.array([0.0, off])
    res = safety.min_clearance(curve, Circle(tuple(centre), big_r), 0.5)

    # Reference: dense parameter samples, then Newton on (p(t) - c).p'(t) = 0 (smooth even
    # where the path runs through the centre, unlike the distance itself).
    d1 = bezier.derivative(curve.control_points)
    d2 = bezier.derivative(curve.control_points, 2)

    def dist2(t):
        q = curve.point(np.array([t]))[0] - centre
        return float(q @ q)

    tt = np.linspace(0.0, 1.0, 4001)
    qs = curve.point(tt)
    t = float(tt[int(np.argmin(np.hypot(qs[:, 0] - centre[0], qs[:, 1] - centre[1])))])
    for _ in range(30):
        q = curve.point(np.array([t]))[0] - centre
        v1 = bezier.evaluate(d1, np.array([t]))[0]
        v2 = bezier.evaluate(d2, np.array([t]))[0]
        t = min(max(t - float(q @ v1) / float(v1 @ v1 + q @ v2), 0.0), 1.0)
    ref = math.sqrt(min(dist2(t), dist2(0.0), dist2(1.0))) - big_r - 0.5
    assert res.distance == pytest.approx(ref, abs=REFINED)


def test_ellipse_is_judged_by_its_safety_circle():
    ellipse = Ellipse((10.0, 3.0), (4.0, 1.0), 0.0)
    sc_circle = ellipse.safety_circle
    line = Line(Pose(0.0, 0.0, 0.0), 20.0)
    sc, plan = scenario_plan([(uav("A", line), line)], [ellipse])
    report = safety.verify(sc, plan)
    expected = 3.0 - sc_circle.radius - 1.0
    assert report.min_obstacle_clearance == pytest.approx(expected, abs=EXACT)
    v = only(report, ViolationKind.OBSTACLE)
    assert "ellipse" in v.detail and v.amount == pytest.approx(-expected, abs=EXACT)


def test_one_violation_per_contiguous_interval():
    """A path leaving and re-entering one obstacle gives two violations; a stretch inside
    across a joint of two segments gives one."""
    circle = Circle((10.0, 0.0), 3.0)
    # In along a line, out, back: a U-turn of radius 5 centred on (10, 5)... crossing twice.
    first = Line(Pose(0.0, 0.0, 0.0), 10.0)
    chain = Chain([first, Line(first.end, 10.0)])  # a joint inside the circle
    sc, plan = scenario_plan([(uav("A", chain), chain)], [circle])
    report = safety.verify(sc, plan)
    v = only(report, ViolationKind.OBSTACLE)
    assert v.s == pytest.approx(10.0, abs=EXACT) and v.amount == pytest.approx(4.0, abs=EXACT)
    # An arc sweeping 1.25 turns about (0, 5) passes its top once and its start twice.
    loop = Arc(Pose(0.0, 0.0, 0.0), 0.2, 2.0 * math.pi * 5.0 * 1.25)
    assert len(safety.obstacle_conflicts(loop, [Circle((0.0, 10.0), 1.0)], 0.5)) == 1
    first, second = safety.obstacle_conflicts(loop, [Circle((0.0, 0.0), 1.0)], 0.5)
    assert first.start == 0.0 and first.s == 0.0
    assert second.s == pytest.approx(2.0 * math.pi * 5.0, abs=1e-9)
    assert second.start == pytest.approx(2.0 * math.pi * 5.0 - first.end, abs=1e-9)
    assert second.depth == pytest.approx(1.5, abs=EXACT)


# --------------------------------------------------------------------------------------
# curvature
# --------------------------------------------------------------------------------------


def test_tight_arc_is_a_curvature_violation():
    arc = Arc(Pose(0.0, 0.0, 0.0), 0.25, 4.0)  # radius 4 < 1 / 0.2
    line = Line(Pose(-5.0, 0.0, 0.0), 5.0)
    chain = Chain([line, arc])
    sc, plan = scenario_plan([(uav("A", chain, speed=2.0), chain)])
    report = safety.verify(sc, plan)
    v = only(report, ViolationKind.CURVATURE)
    assert report.max_curvature_ratio == pytest.approx(1.25, abs=EXACT)
    assert v.amount == pytest.approx(0.25, abs=EXACT)
    assert v.s == pytest.approx(5.0, abs=EXACT) and v.t == pytest.approx(2.5, abs=EXACT)
    assert "s in [5, 9]" in v.detail


def test_chain_of_lines_and_tight_arcs():
    a = Line(Pose(0.0, 0.0, 0.0), 10.0)
    b = Arc(a.end, 0.5, 3.0)  # too tight for kappa_max 0.3
    c = Arc(b.end, -0.4, 2.0)  # also too tight, directly after b: one stretch
    d = Line(c.end, 5.0)
    e = Arc(d.end, -0.25, 4.0)  # fine
    f = Arc(e.end, 0.3, 2.0)  # exactly on the bound: fine
    g = Line(f.end, 3.0)
    h = Arc(g.end, 0.35, 1.0)  # too tight again
    chain = Chain([a, b, c, d, e, f, g, h])
    excess = safety.curvature_excess(chain, 0.3)
    assert len(excess) == 2
    assert (excess[0].start, excess[0].end) == pytest.approx((10.0, 15.0), abs=EXACT)
    assert excess[0].ratio == pytest.approx(0.5 / 0.3, abs=EXACT)
    assert excess[0].s == pytest.approx(10.0, abs=EXACT)
    assert (excess[1].start, excess[1].end) == pytest.approx((29.0, 30.0), abs=EXACT)
    assert excess[1].ratio == pytest.approx(0.35 / 0.3, abs=EXACT)
    best = safety.curvature_profile_max(chain, 0.3)
    assert best.curvature == pytest.approx(0.5, abs=EXACT) and best.s == pytest.approx(10.0)
    sc, plan = scenario_plan([(uav("A", chain, kappa_max=0.3), chain)])
    kinds = [v.kind for v in safety.verify(sc, plan).violations]
    assert kinds == [ViolationKind.CURVATURE, ViolationKind.CURVATURE]


def test_dubins_path_on_the_bound_passes():
    path = dubins.shortest(Pose(0.0, 0.0, 0.0), Pose(10.0, 10.0, math.pi), 5.0)
    sc, plan = scenario_plan([(uav("A", path, kappa_max=0.2), path)])
    report = safety.verify(sc, plan)
    assert report.feasible, report.violations
    assert report.max_curvature_ratio == pytest.approx(1.0, abs=EXACT)


def test_curvature_spike_between_samples_is_found():
    path = BumpPath(height=0.8, width=0.01, s0=7.3217, length=20.0)
    best = safety.curvature_profile_max(path, 0.2)
    assert best.curvature == pytest.approx(0.8, rel=REFINED)
    assert best.s == pytest.approx(7.3217, abs=1e-6)
    (excess,) = safety.curvature_excess(path, 0.2)
    # |kappa| > 0.2 where exp(-x^2) > 1/4: |s - s0| < w sqrt(ln 4).
    half = 0.01 * math.sqrt(math.log(4.0))
    assert (excess.start, excess.end) == pytest.approx((7.3217 - half, 7.3217 + half), abs=1e-9)
    assert excess.ratio == pytest.approx(4.0, rel=REFINED)


@settings(max_examples=25, deadline=None)
@given(
    st.floats(-2.0, 2.0),
    st.floats(5.0, 40.0),
    st.floats(-20.0, 20.0),
    st.floats(-3.0, 3.0),
    st.floats(0.3, 2.0),
    st.floats(0.3, 2.0),
)
# A peak 4e-4 of the parameter range before the end, between the last two samples.
@example(0.0, 5.625, 15.5, 0.1875, 1.0, 0.953125)
def test_ph_curvature_maximum_matches_its_critical_points(h0, dx, dy, h1, f0, f1):
    """Against PHQuintic.max_curvature (roots of the derivative's numerator)."""
    chord = math.hypot(dx, dy)
    curve = ph.quintic_hermite(
        Pose(0.0, 0.0, h0), Pose(dx, dy, h1), speeds=(f0 * chord, f1 * chord)
    )
    got = safety.curvature_profile_max(curve, 0.1)
    assert got.curvature == pytest.approx(curve.max_curvature, rel=REFINED)
    assert got.ratio == pytest.approx(curve.max_curvature / 0.1, rel=REFINED)


def _kappa_slope_numerator(wr: list[tuple[Any, Any]], t: Any) -> Any:
    """``Im(conj(w) w'')|w|**2 - 4 Im(conj(w) w') Re(conj(w) w')`` at ``t`` in exact rational
    arithmetic (the numerator of ``kappa'`` up to a positive factor), from ``w(t)`` itself."""
    u = 1 - t
    b = [u * u, 2 * u * t, t * t]
    db = [-2 * u, 2 * u - 2 * t, 2 * t]
    x, y = (
        sum(c * z[0] for c, z in zip(b, wr, strict=True)),
        sum(c * z[1] for c, z in zip(b, wr, strict=True)),
    )
    dx, dy = (
        sum(c * z[0] for c, z in zip(db, wr, strict=True)),
        sum(c * z[1] for c, z in zip(db, wr, strict=True)),
    )
    ddx = 2 * (wr[0][0] - 2 * wr[1][0] + wr[2][0])
    ddy = 2 * (wr[0][1] - 2 * wr[1][1] + wr[2][1])
    q, dq = x * dy - y * dx, x * ddy - y * ddx
    sigma, dsigma = x * x + y * y, 2 * (x * dx + y * dy)
    return dq * sigma - 2 * q * dsigma


def _exact_kappa_slope_root(
    w: tuple[complex, complex, complex], lo: float, hi: float
) -> float | None:
    """A root of d kappa / dt of the PH quintic with preimage ``w`` in ``[lo, hi]`` by
    bisection in exact rational arithmetic on :func:`_kappa_slope_numerator`: independent
    of the verifier's power forms and of floating rounding.  None when the numerator has
    the same sign at both ends (no root, or an even number of them)."""
    from fractions import Fraction

    wr = [(Fraction(z.real), Fraction(z.imag)) for z in w]
    a, b = Fraction(lo), Fraction(hi)
    fa = _kappa_slope_numerator(wr, a)
    if fa * _kappa_slope_numerator(wr, b) > 0:
        return None
    for _ in range(70):
        m = (a + b) / 2
        fm = _kappa_slope_numerator(wr, m)
        if (fm > 0) == (fa > 0):
            a, fa = m, fm
        else:
            b = m
    return float((a + b) / 2)


@settings(max_examples=15, deadline=None)
@given(
    st.floats(-1.0, 1.0),
    st.floats(5.0, 40.0),
    st.floats(-20.0, 20.0),
    st.floats(-1.5, 1.5),
    st.floats(0.5, 1.5),
    st.floats(0.5, 1.5),
)
def test_ph_curvature_peak_is_located_exactly(h0, dx, dy, h1, f0, f1):
    """The largest |kappa| of a PH quintic and where it is: at an end or at a root of
    d kappa / dt found by exact bisection (a sampled-and-refined peak is only located to
    ~1e-8 of its sample bracket)."""
    chord = math.hypot(dx, dy)
    curve = ph.quintic_hermite(
        Pose(0.0, 0.0, h0), Pose(dx, dy, h1), speeds=(f0 * chord, f1 * chord)
    )
    t = np.linspace(0.0, 1.0, 20_001)
    k = np.abs(curve.curvature_at(t))
    i = int(np.argmax(k))
    got = safety.curvature_profile_max(curve, 0.1)
    # The largest |kappa| is at an end or at a root of d kappa / dt next to the largest
    # sample; a sample at an end may hide a peak inside its first interval (the grid is
    # 5e-5 wide), so that interval is searched too.
    lo, hi = float(t[max(i - 1, 0)]), float(t[min(i + 1, t.size - 1)])
    candidates = [float(t[i])] if i in (0, t.size - 1) else []
    root = _exact_kappa_slope_root(curve.preimage, lo, hi)
    if root is not None:
        candidates.append(root)
    assert candidates, "an interior sample maximum brackets a root of d kappa / dt"
    kappas = np.abs(curve.curvature_at(np.array(candidates)))
    t_star = candidates[int(np.argmax(kappas))]
    s_star = float(curve.arc_length(np.array([t_star]))[0])
    k_star = float(np.abs(curve.curvature_at(np.array([t_star])))[0])
    # Where is ill-posed when another local maximum (symmetric data) or the whole curve
    # (a straight one) comes within rounding of the largest.
    peaks = np.flatnonzero(
        np.concatenate([[True], k[1:] > k[:-1]]) & np.concatenate([k[:-1] >= k[1:], [True]])
    )
    top = np.sort(k[peaks])[::-1]
    assume(top[0] > 1e-6 and (top.size == 1 or top[0] - top[1] > 1e-6 * top[0]))
    assert got.curvature == pytest.approx(k_star, rel=EXACT)
    assert got.s == pytest.approx(s_star, rel=EXACT, abs=EXACT * max(1.0, curve.length))


def test_symmetric_ph_quintic_with_a_vanishing_leading_coefficient():
    """w0, w1, w2 on one line make the quintic numerator of kappa' lose its leading term;
    its peaks are still exact (against exact bisection of kappa')."""
    w = (1.0 + 0.0j, 1.0 + 0.5j, 1.0 + 1.5j)
    curve = ph.PHQuintic(*w)
    t = np.linspace(0.0, 1.0, 20_001)
    k = np.abs(curve.curvature_at(t))
    i = int(np.argmax(k))
    assert 0 < i < t.size - 1
    t_star = _exact_kappa_slope_root(w, float(t[i - 1]), float(t[i + 1]))
    got = safety.curvature_profile_max(curve, 0.1)
    k_star = float(np.abs(curve.curvature_at(np.array([t_star])))[0])
    assert got.curvature == pytest.approx(k_star, rel=EXACT)
    assert got.s == pytest.approx(float(curve.arc_length(np.array([t_star]))[0]), rel=EXACT)
    # The stretch above a limit just under the peak ends where |kappa| crosses it.
    limit = 0.999 * k_star
    (excess,) = safety.curvature_excess(curve, limit, tolerance=0.0)
    ends = np.array([excess.start, excess.end])
    assert np.abs(curve.curvature(ends)) == pytest.approx([limit, limit], rel=BOUNDARY)
    inside = np.linspace(excess.start, excess.end, 101)[1:-1]
    assert np.all(np.abs(curve.curvature(inside)) > limit)


def test_clothoid_maximum_at_its_end():
    c = clothoid.Clothoid(Pose(0.0, 0.0, 0.0), 0.05, 0.02, 10.0)
    got = safety.curvature_profile_max(c, 0.2)
    assert got.curvature == pytest.approx(0.25, abs=EXACT) and got.s == pytest.approx(10.0)
    (excess,) = safety.curvature_excess(c, 0.2)
    # kappa(s) = 0.05 + 0.02 s reaches the limit kappa_max (1 + tolerance) at:
    onset = (0.2 * (1.0 + safety.CURVATURE_TOLERANCE) - 0.05) / 0.02
    assert (excess.start, excess.end) == pytest.approx((onset, 10.0), abs=1e-9)


# --------------------------------------------------------------------------------------
# separation in time
# --------------------------------------------------------------------------------------


def test_crossing_at_the_same_time_is_flagged():
    a = Line(Pose(-10.0, 0.0, 0.0), 20.0)
    b = Line(Pose(0.0, -10.0, math.pi / 2), 20.0)
    sc, plan = scenario_plan([(uav("A", a), a), (uav("B", b), b)])
    report = safety.verify(sc, plan)
    v = only(report, ViolationKind.SEPARATION)
    assert v.uavs == ("A", "B")
    assert v.t == pytest.approx(10.0, abs=1e-9) and v.s == pytest.approx(10.0, abs=1e-9)
    assert v.amount == pytest.approx(2.0, abs=EXACT)
    assert v.where == pytest.approx((0.0, 0.0), abs=1e-9)
    assert report.min_separation == pytest.approx(-2.0, abs=EXACT)
    (c,) = safety.conflict_intervals(a, 1.0, 1.0, b, 1.0, 1.0)
    # |q(t)| = sqrt(2) |t - 10| < 2.
    assert (c.t_start, c.t_end) == pytest.approx(
        (10.0 - math.sqrt(2), 10.0 + math.sqrt(2)), abs=BOUNDARY
    )


def test_crossing_at_different_times_is_not_flagged():
    a = Line(Pose(-10.0, 0.0, 0.0), 20.0)
    b = Line(Pose(0.0, -15.0, math.pi / 2), 25.0)  # reaches the crossing 5 later
    sc, plan = scenario_plan([(uav("A", a), a), (uav("B", b), b)])
    report = safety.verify(sc, plan)
    assert report.feasible, report.violations
    # |q(t)|^2 = (t - 10)^2 + (t - 15)^2, smallest at t = 12.5.
    assert report.min_separation == pytest.approx(2.5 * math.sqrt(2.0) - 2.0, abs=REFINED)
    res = safety.separation(a, 1.0, 1.0, b, 1.0, 1.0)
    assert res.t == pytest.approx(12.5, abs=1e-6)
    assert res.point_a == pytest.approx((2.5, 0.0), abs=1e-6)
    assert res.point_b == pytest.approx((0.0, -2.5), abs=1e-6)


def test_head_on():
    a = Line(Pose(0.0, 0.0, 0.0), 20.0)
    b = Line(Pose(20.0, 0.5, math.pi), 20.0)
    (c,) = safety.conflict_intervals(a, 1.0, 1.0, b, 1.0, 1.0)
    half = math.sqrt(4.0 - 0.25) / 2.0
    assert c.t == pytest.approx(10.0, abs=1e-9) and c.depth == pytest.approx(1.5, abs=EXACT)
    assert (c.t_start, c.t_end) == pytest.approx((10.0 - half, 10.0 + half), abs=BOUNDARY)
    assert c.point_a == pytest.approx((10.0, 0.0), abs=1e-9)
    assert c.point_b == pytest.approx((10.0, 0.5), abs=1e-9)


def test_parallel_flight():
    a = Line(Pose(0.0, 0.0, 0.0), 20.0)
    b = Line(Pose(0.0, 3.0, 0.0), 20.0)
    res = safety.separation(a, 1.0, 1.0, b, 1.0, 1.0)
    assert res.distance == pytest.approx(1.0, abs=EXACT)
    assert safety.conflict_intervals(a, 1.0, 1.0, b, 1.0, 1.0) == ()
    close = Line(Pose(0.0, 1.5, 0.0), 20.0)
    (c,) = safety.conflict_intervals(a, 1.0, 1.0, close, 1.0, 1.0)
    assert (c.t_start, c.t_end) == pytest.approx((0.0, 20.0), abs=EXACT)
    assert c.depth == pytest.approx(0.5, abs=EXACT)
    # Same lines, B twice as fast: apart by 3 at the start, drifting apart.
    res = safety.separation(a, 1.0, 1.0, b, 2.0, 1.0)
    assert res.distance == pytest.approx(1.0, abs=EXACT) and res.t == pytest.approx(0.0)


def test_an_arrived_uav_has_left_the_airspace():
    a = Line(Pose(-10.0, 0.0, 0.0), 20.0)
    b = Line(Pose(0.0, -5.0, math.pi / 2), 5.0)  # ends at the origin at t = 5
    res = safety.separation(a, 1.0, 1.0, b, 1.0, 1.0)
    # Compared on [0, 5] only: A at (-5, 0) when B arrives.
    assert res.distance == pytest.approx(5.0 - 2.0, abs=REFINED)
    assert res.t == pytest.approx(5.0, abs=1e-9)
    assert safety.conflict_intervals(a, 1.0, 1.0, b, 1.0, 1.0) == ()


@settings(max_examples=15, deadline=None)
@given(
    st.floats(-math.pi, math.pi),
    st.floats(-math.pi, math.pi),
    st.floats(-15.0, 15.0),
    st.floats(-15.0, 15.0),
    st.floats(0.5, 2.0),
)
def test_separation_of_dubins_paths_matches_brute_force(h0, h1, x1, y1, vb):
    pa = dubins.shortest(Pose(0.0, 0.0, h0), Pose(20.0, 5.0, 0.0), 4.0)
    pb = dubins.shortest(Pose(x1, y1, h1), Pose(10.0, -10.0, 1.0), 3.0)
    res = safety.separation(pa, 1.0, 0.5, pb, vb, 0.7)
    end = min(pa.length, pb.length / vb)

    def dist(t):
        p = pa.poses([min(t, pa.length)])[0]
        q = pb.poses([min(vb * t, pb.length)])[0]
        return math.hypot(p[0] - q[0], p[1] - q[1]) - 1.2

    tt = np.linspace(0.0, end, 20001)
    d = (
        np.hypot(
            *(
                pa.poses(np.minimum(tt, pa.length))[:, :2]
                - pb.poses(np.minimum(vb * tt, pb.length))[:, :2]
            ).T
        )
        - 1.2
    )
    i = int(np.argmin(d))
    best = minimize_scalar(
        dist,
        bounds=(tt[max(i - 1, 0)], tt[min(i + 1, tt.size - 1)]),
        method="bounded",
        options={"xatol": 1e-12},
    )
    ref = min(best.fun, d[0], d[-1])
    assert res.distance == pytest.approx(ref, abs=REFINED)


# --------------------------------------------------------------------------------------
# arrival, waypoints, continuity, missing paths
# --------------------------------------------------------------------------------------


def test_arrival_spread():
    a = Line(Pose(0.0, 0.0, 0.0), 20.0)
    b = Line(Pose(0.0, 10.0, 0.0), 25.0)
    sc, plan = scenario_plan([(uav("A", a), a), (uav("B", b), b)], arrival="simultaneous")
    report = safety.verify(sc, plan)
    v = only(report, ViolationKind.ARRIVAL)
    assert v.amount == pytest.approx(5.0, abs=EXACT) and v.uavs == ("A", "B")
    assert report.arrival_spread == pytest.approx(5.0) and report.length_spread == 5.0
    sc, plan = scenario_plan([(uav("A", a), a), (uav("B", b), b)], arrival="free")
    report = safety.verify(sc, plan)
    assert report.feasible and report.length_spread == 5.0
    # Equal arrival times at different speeds: lengths differ, times do not.
    c = Line(Pose(0.0, 10.0, 0.0), 30.0)
    sc, plan = scenario_plan(
        [(uav("A", a), a), (uav("C", c, speed=1.5), c)], arrival="simultaneous"
    )
    report = safety.verify(sc, plan)
    assert report.feasible and report.arrival_spread == pytest.approx(0.0, abs=EXACT)
    assert report.length_spread == pytest.approx(10.0)


def test_missed_and_visited_waypoints():
    line = Line(Pose(0.0, 0.0, 0.0), 20.0)
    start, end = Waypoint(0.0, 0.0, 0.0), Waypoint(20.0, 0.0, 0.0)
    missed = uav("A", line, waypoints=(start, Waypoint(10.0, 1.0), end))
    sc, plan = scenario_plan([(missed, line)])
    v = only(safety.verify(sc, plan), ViolationKind.WAYPOINT)
    assert v.amount == pytest.approx(1.0, abs=EXACT) and v.s == pytest.approx(10.0, abs=1e-9)
    assert "waypoints[1]" in v.detail
    visited = uav("A", line, waypoints=(start, Waypoint(10.0, 0.0, 0.0), end))
    sc, plan = scenario_plan([(visited, line)])
    assert safety.verify(sc, plan).feasible
    wrong = uav("A", line, waypoints=(start, Waypoint(10.0, 0.0, 0.5), end))
    sc, plan = scenario_plan([(wrong, line)])
    v = only(safety.verify(sc, plan), ViolationKind.WAYPOINT)
    assert v.amount == pytest.approx(0.5, abs=EXACT) and v.s == pytest.approx(10.0, abs=1e-9)


def test_waypoints_out_of_order():
    line = Line(Pose(0.0, 0.0, 0.0), 20.0)
    wps = (
        Waypoint(0.0, 0.0, 0.0),
        Waypoint(15.0, 0.0),
        Waypoint(5.0, 0.0),
        Waypoint(20.0, 0.0, 0.0),
    )
    sc, plan = scenario_plan([(uav("A", line, waypoints=wps), line)])
    v = only(safety.verify(sc, plan), ViolationKind.WAYPOINT)
    assert "waypoints[2]" in v.detail and "out of order" in v.detail


def test_waypoint_at_a_joint_of_sampled_segments():
    p0, p1, p2 = Pose(0.0, 0.0, 0.0), Pose(15.0, 4.0, 0.5), Pose(30.0, 0.0, -0.3)
    chain = Chain([ph.quintic_hermite(p0, p1), ph.quintic_hermite(p1, p2)])
    wps = tuple(Waypoint(p.x, p.y, p.heading) for p in (p0, p1, p2))
    sc, plan = scenario_plan([(uav("A", chain, waypoints=wps, kappa_max=1.0), chain)])
    assert safety.verify(sc, plan).feasible
    off = (Waypoint(p0.x, p0.y, p0.heading), Waypoint(15.0, 4.5, 0.5), wps[2])
    sc, plan = scenario_plan([(uav("A", chain, waypoints=off, kappa_max=1.0), chain)])
    v = only(safety.verify(sc, plan), ViolationKind.WAYPOINT)
    # Independent: the closest approach of the first PH segment's far end region, by
    # dense sampling of both segments refined by Brent.
    best = math.inf
    for seg in chain.segments:
        res = minimize_scalar(
            lambda t, seg=seg: math.hypot(*(seg.point(np.array([t]))[0] - [15.0, 4.5])),
            bounds=(0.0, 1.0),
            method="bounded",
            options={"xatol": 1e-13},
        )
        best = min(best, res.fun, math.hypot(*(seg.point(np.array([1.0]))[0] - [15.0, 4.5])))
    assert v.amount == pytest.approx(best, abs=REFINED)


def test_wrong_heading_or_position_at_the_finish():
    line = Line(Pose(0.0, 0.0, 0.0), 20.0)
    wps = (Waypoint(0.0, 0.0, 0.0), Waypoint(20.0, 0.0, math.pi / 2))
    sc, plan = scenario_plan([(uav("A", line, waypoints=wps, speed=4.0), line)])
    v = only(safety.verify(sc, plan), ViolationKind.WAYPOINT)
    assert v.amount == pytest.approx(math.pi / 2, abs=EXACT)
    assert v.s == 20.0 and v.t == 5.0 and v.where == (20.0, 0.0)
    wps = (Waypoint(0.0, 0.0, None), Waypoint(20.0, 0.1, None))  # free headings
    sc, plan = scenario_plan([(uav("A", line, waypoints=wps), line)])
    v = only(safety.verify(sc, plan), ViolationKind.WAYPOINT)
    assert v.amount == pytest.approx(0.1, abs=EXACT)


def test_broken_continuity_is_reported():
    a = Line(Pose(0.0, 0.0, 0.0), 10.0)
    b = Line(Pose(10.0, 0.5, 0.0), 10.0)  # 0.5 off
    path = Broken((a, b))
    wps = (Waypoint(0.0, 0.0, 0.0), Waypoint(20.0, 0.5, 0.0))
    sc, plan = scenario_plan([(uav("A", path, waypoints=wps), path)])
    v = only(safety.verify(sc, plan), ViolationKind.CONTINUITY)
    assert v.s == pytest.approx(10.0) and v.amount == pytest.approx(0.5, abs=EXACT)


def test_missing_and_unknown_paths():
    a = Line(Pose(0.0, 0.0, 0.0), 20.0)
    b = Line(Pose(0.0, 10.0, 0.0), 20.0)
    ua, ub = uav("A", a), uav("B", b)
    sc = Scenario("test", (ua, ub), ())
    plan = Plan.for_scenario(sc, "test", "test", {"A": a})
    report = safety.verify(sc, plan)
    v = only(report, ViolationKind.MISSING)
    assert v.uavs == ("B",) and not report.feasible
    stray = Plan(
        "test", "test", "test", {"A": a, "B": b, "Z": b}, {"A": 1.0, "B": 1.0, "Z": 1.0}, 0.1
    )
    v = only(safety.verify(sc, stray), ViolationKind.MISSING)
    assert v.uavs == ("Z",)


def test_plan_speed_must_match_the_scenario():
    a = Line(Pose(0.0, 0.0, 0.0), 20.0)
    sc = Scenario("test", (uav("A", a),), ())
    plan = Plan("test", "test", "test", {"A": a}, {"A": 2.0}, 0.1)
    with pytest.raises(ValueError, match="speeds"):
        safety.verify(sc, plan)


def test_bad_arguments_name_the_field():
    line = Line(Pose(0.0, 0.0, 0.0), 5.0)
    with pytest.raises(ValueError, match="kappa_max"):
        safety.curvature_profile_max(line, 0.0)
    with pytest.raises(ValueError, match="safety_radius"):
        safety.min_clearance(line, Circle((0.0, 0.0), 1.0), -1.0)
    with pytest.raises(ValueError, match="speed_b"):
        safety.separation(line, 1.0, 1.0, line, math.nan, 1.0)
    with pytest.raises(ValueError, match="path"):
        safety.min_clearance("not a path", Circle((0.0, 0.0), 1.0), 1.0)


def test_unmapped_obstacles_count_unless_excluded():
    line = Line(Pose(0.0, 0.0, 0.0), 20.0)
    sc, plan = scenario_plan(
        [(uav("A", line), line)], unmapped_obstacles=(Circle((10.0, 0.0), 1.0),), sensor_range=5.0
    )
    v = only(safety.verify(sc, plan), ViolationKind.OBSTACLE)
    assert "unmapped_obstacles[0]" in v.detail
    assert safety.verify(sc, plan, include_unmapped=False).feasible


def test_violations_sorted_by_uav_then_arc_length():
    a = Line(Pose(0.0, 0.0, 0.0), 30.0)
    b = Line(Pose(0.0, 50.0, 0.0), 30.0)
    obstacles = [Circle((25.0, 0.0), 1.0), Circle((5.0, 0.0), 1.0), Circle((15.0, 50.0), 1.0)]
    sc, plan = scenario_plan([(uav("B", b), b), (uav("A", a), a)], obstacles)
    report = safety.verify(sc, plan)
    keys = [(v.uavs[0], round(v.s, 6)) for v in report.violations]
    assert keys == [("B", 15.0), ("A", 5.0), ("A", 25.0)]
    assert report.to_dict()["feasible"] is False


def test_report_round_trips():
    a = Line(Pose(-10.0, 0.0, 0.0), 20.0)
    b = Line(Pose(0.0, -10.0, math.pi / 2), 20.0)
    sc, plan = scenario_plan([(uav("A", a), a), (uav("B", b), b)], [Circle((5.0, 5.0), 1.0)])
    report = safety.verify(sc, plan)
    from planner.report import Report

    assert Report.from_dict(report.to_dict()) == report


def test_path_along_a_safety_circle():
    """Constant clearance (a sampled arc concentric with the obstacle): exact, and no
    spurious conflicts; exactly tangent circles are allowed."""
    arc = SampledArc(Pose(0.0, 0.0, 0.0), 0.1, 15.0 * math.pi)  # 1.5 turns about (0, 10)
    for big_r, expected in ((6.0, 3.0), (9.0, 0.0), (8.5, 0.5)):
        circle = Circle((0.0, 10.0), big_r)
        assert safety.min_clearance(arc, circle, 1.0).distance == pytest.approx(expected, abs=EXACT)
        assert safety.obstacle_conflicts(arc, [circle], 1.0) == ()
    (c,) = safety.obstacle_conflicts(arc, [Circle((0.0, 10.0), 9.5)], 1.0)
    assert (c.start, c.end) == pytest.approx((0.0, 15.0 * math.pi), abs=EXACT)
    assert c.depth == pytest.approx(0.5, abs=EXACT)


@pytest.mark.parametrize("kind", [Arc, SampledArc])
def test_formation_on_concentric_arcs(kind):
    """Same angular rate on concentric circles: a constant 5 apart."""
    a = kind(Pose(0.0, 0.0, 0.0), 0.1, 20.0)
    b = kind(Pose(0.0, -5.0, 0.0), 1.0 / 15.0, 30.0)
    assert safety.separation(a, 1.0, 1.0, b, 1.5, 1.0).distance == pytest.approx(3.0, abs=EXACT)
    assert safety.conflict_intervals(a, 1.0, 1.0, b, 1.5, 1.0) == ()
    (c,) = safety.conflict_intervals(a, 1.0, 2.6, b, 1.5, 2.6)
    assert (c.t_start, c.t_end) == pytest.approx((0.0, 20.0), abs=EXACT)
    assert c.depth == pytest.approx(0.2, abs=EXACT)


@settings(max_examples=10, deadline=None)
@given(
    st.floats(-1.0, 1.0),
    st.floats(-1.0, 1.0),
    st.floats(-8.0, 8.0),
    st.floats(0.6, 1.6),
)
def test_separation_of_ph_paths_matches_brute_force(h0, h1, y1, vb):
    pa = ph.quintic_hermite(Pose(0.0, 0.0, h0), Pose(25.0, 3.0, 0.0))
    pb = ph.quintic_hermite(Pose(12.0, y1 - 12.0, 1.5 + h1), Pose(14.0, 15.0, 1.4))
    res = safety.separation(pa, 1.0, 0.5, pb, vb, 0.7)
    end = min(pa.length, pb.length / vb)

    def positions(t):
        return (
            pa.poses(np.minimum(t, pa.length))[:, :2],
            pb.poses(np.minimum(vb * t, pb.length))[:, :2],
        )

    def dist2(t):
        p, q = positions(np.array([t]))
        return float(np.sum((p - q) ** 2))

    tt = np.linspace(0.0, end, 4001)
    p, q = positions(tt)
    i = int(np.argmin(np.hypot(*(p - q).T)))
    best = minimize_scalar(
        dist2,
        bounds=(tt[max(i - 1, 0)], tt[min(i + 1, tt.size - 1)]),
        method="bounded",
        options={"xatol": 1e-12},
    )
    ref = math.sqrt(min(best.fun, dist2(0.0), dist2(end))) - 1.2
    assert res.distance == pytest.approx(ref, abs=REFINED)
    assert res.distance <= ref + 1e-12  # never above an attained value


def test_clearances_to_several_obstacles_at_once():
    path = Chain([Line(Pose(0.0, 0.0, 0.0), 10.0), Arc(Pose(10.0, 0.0, 0.0), 0.1, 10.0)])
    obstacles = [Circle((5.0, 4.0), 1.0), Circle((10.0, 10.0), 2.0), Circle((-3.0, 0.0), 1.0)]
    got = safety.clearances(path, obstacles, 0.5)
    # Hand geometry: 4 above the line; the arc's centre itself; 3 behind the start.
    assert [g.distance for g in got] == pytest.approx([4.0 - 1.5, 10.0 - 2.5, 3.0 - 1.5], abs=EXACT)
    for g, ob in zip(got, obstacles, strict=True):
        assert g.distance == pytest.approx(safety.min_clearance(path, ob, 0.5).distance, abs=EXACT)


def test_segments_may_share_work_of_poses_and_curvature():
    calls = []

    @dataclass(frozen=True)
    class Shared(SampledArc):
        def poses_and_curvature(self, s):
            calls.append(len(np.atleast_1d(s)))
            return self.poses(s), self.curvature(s)

    start = Pose(0.0, 0.0, 0.0)
    circle = Circle((12.7, 10.0), 2.0)
    plain = safety.min_clearance(SampledArc(start, 0.1, 20.0), circle, 1.0)
    shared = safety.min_clearance(Shared(start, 0.1, 20.0), circle, 1.0)
    assert calls and shared.distance == plain.distance and shared.s == plain.s


def test_3d_waypoints_are_checked_in_the_plane():
    line = Line(Pose(0.0, 0.0, 0.0), 20.0)
    wps = (Waypoint(0.0, 0.0, 0.0, z=10.0), Waypoint(20.0, 0.0, 0.0, z=30.0))
    u = UAV("A", wps, 1.0, 0.2, 1.0, climb_max=0.3)
    sc, plan = scenario_plan([(u, line)])
    assert safety.verify(sc, plan).feasible


def test_nearly_flat_arc_is_judged_like_its_chord():
    """An arc of curvature 1e-20 puts its centre beyond double precision; it is a line."""
    from planner.curves.path import Arc
    from planner.geometry import Circle, Pose
    from planner.safety import min_clearance, obstacle_conflicts

    arc = Arc(Pose(-3.0, 2.0, 0.0), 1e-20, 40.0)
    circle = Circle((17.0, 3.0), 3.0)
    result = min_clearance(arc, circle, 1.0)
    assert result.distance == pytest.approx(-3.0, abs=1e-12)
    assert result.s == pytest.approx(20.0, abs=1e-9)
    (conflict,) = obstacle_conflicts(arc, [circle], 1.0)
    half_chord = math.sqrt(4.0**2 - 1.0**2)
    assert conflict.start == pytest.approx(20.0 - half_chord, abs=1e-9)
    assert conflict.end == pytest.approx(20.0 + half_chord, abs=1e-9)


# --------------------------------------------------------------------------------------
# sampled chains (PH quintics over their own parameter, batched clothoids) against brute
# force: dense samples refined by Brent / brentq, independent of the verifier's arithmetic
# --------------------------------------------------------------------------------------

#: Dense samples per segment of the brute-force references (a spacing far below any
#: feature the random cases have; every local minimum is then refined by Brent).
DENSE = 100_000
#: Offsets of the test circles from the path, beyond the inflated radius (negative: inside).
#: 1e-6 is a thousand times the verifier's tolerance, so "just inside" must be a conflict
#: and "just outside" must not.
GRAZE = 1e-6


def _reference_profile(pieces, centre, rho):
    """Minimum of ``|p - c| - rho`` and the runs below zero along a chain, by brute force.

    ``pieces`` is a list of ``(points(x) -> (N, 2), x_end, to_s(x) -> global s)``.
    Returns ``(value, s, runs)`` with runs ``[(s_start, s_end, depth), ...]``.
    """
    from scipy.optimize import brentq

    best_v, best_s = math.inf, math.nan
    runs = []
    for points, x_end, to_s in pieces:

        def g(v, points=points):
            q = points(np.array([v]))[0] - centre
            return math.hypot(q[0], q[1]) - rho

        def g2(v, points=points):
            # Smooth where the path runs through the centre (the distance has a kink).
            q = points(np.array([v]))[0] - centre
            return float(q @ q)

        x = np.linspace(0.0, x_end, DENSE + 1)
        f = np.hypot(*(points(x) - centre).T) - rho
        i_min = np.flatnonzero(
            np.concatenate([[True], f[1:] <= f[:-1]]) & np.concatenate([f[:-1] <= f[1:], [True]])
        )
        extra_x, extra_f = [], []
        for i in i_min:
            lo, hi = x[max(i - 1, 0)], x[min(i + 1, DENSE)]
            res = minimize_scalar(g2, bounds=(lo, hi), method="bounded", options={"xatol": 1e-14})
            extra_x.append(float(res.x))
            extra_f.append(math.sqrt(res.fun) - rho)
        kx = np.concatenate([x, extra_x])
        order = np.argsort(kx, kind="stable")
        kx, kf = kx[order], np.concatenate([f, extra_f])[order]
        k = int(np.argmin(kf))
        if kf[k] < best_v:
            best_v, best_s = float(kf[k]), float(to_s(np.array([kx[k]]))[0])
        below = kf < 0.0
        edges = np.diff(np.concatenate([[0], below.astype(int), [0]]))
        for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1, strict=True):
            x0 = kx[a] if a == 0 else brentq(g, kx[a - 1], kx[a], xtol=1e-15)
            x1 = kx[b] if b == kx.size - 1 else brentq(g, kx[b], kx[b + 1], xtol=1e-15)
            s0, s1 = (float(v) for v in to_s(np.array([x0, x1])))
            depth = -float(kf[a : b + 1].min())
            if runs and abs(runs[-1][1] - s0) <= 1e-9:
                # The run goes on across a joint.
                runs[-1] = (runs[-1][0], s1, max(runs[-1][2], depth))
            else:
                runs.append((s0, s1, depth))
    return best_v, best_s, runs


def _ph_pieces(chain):
    pieces, off = [], 0.0
    for seg in chain.segments:
        pieces.append((seg.point, 1.0, lambda t, seg=seg, off=off: off + seg.arc_length(t)))
        off += seg.length
    return pieces


def _path_pieces(path):
    return [(lambda s: path.poses(s)[:, :2], path.length, lambda s: s)]


def _random_poses(rng, n):
    """Poses along a loose random walk (legs 15-40 long, heading changes up to 1.5 rad)."""
    poses = [Pose(0.0, 0.0, float(rng.uniform(-math.pi, math.pi)))]
    for _ in range(n - 1):
        p = poses[-1]
        d = float(rng.uniform(15.0, 40.0))
        a = p.heading + float(rng.uniform(-0.8, 0.8))
        poses.append(
            Pose(p.x + d * math.cos(a), p.y + d * math.sin(a), a + float(rng.uniform(-0.7, 0.7)))
        )
    return poses


def _test_circles(rng, pieces, r_uav, count):
    """Circles around points of the path at offsets inside, grazing and just outside."""
    circles = []
    offsets = [-0.4, -GRAZE, GRAZE, 0.15, 3.0]
    for k in range(count):
        points, x_end, _ = pieces[int(rng.integers(len(pieces)))]
        x = float(rng.uniform(0.05, 0.95)) * x_end
        p, p2 = points(np.array([x, x + 1e-6 * x_end]))
        tangent = (p2 - p) / np.hypot(*(p2 - p))
        normal = np.array([-tangent[1], tangent[0]]) * (1.0 if rng.random() < 0.5 else -1.0)
        big_r = float(rng.uniform(0.5, 4.0))
        centre = p + normal * (big_r + r_uav + offsets[k % len(offsets)])
        circles.append(Circle((float(centre[0]), float(centre[1])), big_r))
    return circles


def _check_against_reference(path, pieces, circles, r_uav):
    conflicts = safety.obstacle_conflicts(path, circles, r_uav)
    got = safety.clearances(path, circles, r_uav)
    for j, circle in enumerate(circles):
        rho = circle.radius + r_uav
        value, s_min, runs = _reference_profile(pieces, np.array(circle.center), rho)
        assert got[j].distance == pytest.approx(value, abs=REFINED)
        # Never above an attained value: the minimum is bracketed, not sampled.
        assert got[j].distance <= value + 1e-12
        one = safety.min_clearance(path, circle, r_uav)
        # One circle or many: the same minimum to rounding (batches share sample grids).
        assert one.distance == pytest.approx(got[j].distance, abs=EXACT)
        tol = safety.CLEARANCE_TOLERANCE * max(1.0, rho)
        expected = [r for r in runs if r[2] > tol]
        mine = [c for c in conflicts if c.obstacle_index == j]
        assert len(mine) == len(expected), (j, mine, expected)
        for c, (s0, s1, depth) in zip(mine, expected, strict=True):
            # Entry and exit are promised to 1e-10 of the scale max(1, s).
            assert c.start == pytest.approx(s0, abs=BOUNDARY * max(1.0, s0))
            assert c.end == pytest.approx(s1, abs=BOUNDARY * max(1.0, s1))
            assert c.depth == pytest.approx(depth, abs=REFINED)
            assert c.start <= c.s <= c.end
            assert np.hypot(*(c.point - circle.center)) == pytest.approx(rho - c.depth, abs=1e-9)


@pytest.mark.parametrize("seed", range(6))
def test_ph_chain_clearances_and_conflicts_match_brute_force(seed):
    rng = np.random.default_rng(seed)
    poses = _random_poses(rng, 2 + seed % 4)
    chain = Chain([ph.quintic_hermite(a, b) for a, b in zip(poses[:-1], poses[1:], strict=True)])
    pieces = _ph_pieces(chain)
    circles = _test_circles(rng, pieces, 1.0, 10)
    # Far obstacles (pruned by the bounding discs) and one around the start pose.
    circles += [Circle((500.0, -400.0), 3.0), Circle((poses[0].x, poses[0].y), 1.5)]
    _check_against_reference(chain, pieces, circles, 1.0)


@pytest.mark.parametrize("seed", range(4))
def test_clothoid_path_clearances_and_conflicts_match_brute_force(seed):
    rng = np.random.default_rng(100 + seed)
    a, b = _random_poses(rng, 2)
    path = clothoid.cc_path(a, b, 0.15, 0.02)
    assert any(isinstance(e, clothoid.Clothoid) for e in path.elements)
    pieces = _path_pieces(path)
    circles = _test_circles(rng, pieces, 0.7, 10)
    circles.append(Circle((-300.0, 200.0), 2.0))
    _check_against_reference(path, pieces, circles, 0.7)


def test_grazing_circle_inside_is_a_conflict_outside_is_not():
    curve = ph.quintic_hermite(Pose(0.0, 0.0, 0.3), Pose(30.0, 5.0, -0.4))
    # The nearest point of a circle whose centre lies on the normal of the curve at t0.
    t0 = 0.37
    p = curve.point(np.array([t0]))[0]
    h = curve.hodograph(np.array([t0]))[0]
    normal = np.array([-h[1], h[0]]) / np.hypot(*h)
    # Centre on the convex side: the foot of the normal is the nearest point.
    side = -np.sign(float(curve.curvature_at(np.array([t0]))[0]))
    for delta, conflict in ((-GRAZE, True), (GRAZE, False)):
        centre = p + side * normal * (2.0 + 1.0 + delta)
        got = safety.obstacle_conflicts(curve, [Circle(tuple(centre), 2.0)], 1.0)
        assert bool(got) is conflict
        res = safety.min_clearance(curve, Circle(tuple(centre), 2.0), 1.0)
        assert res.distance == pytest.approx(delta, abs=REFINED)
        assert res.s == pytest.approx(float(curve.arc_length(np.array([t0]))[0]), abs=1e-6)
        if conflict:
            (c,) = got
            assert c.depth == pytest.approx(GRAZE, abs=REFINED)


@pytest.mark.parametrize("seed", range(3))
def test_ph_chain_separation_and_conflicts_match_brute_force(seed):
    from scipy.optimize import brentq

    rng = np.random.default_rng(200 + seed)
    pa = Chain(
        [
            ph.quintic_hermite(a, b)
            for a, b in zip(*(lambda p: (p[:-1], p[1:]))(_random_poses(rng, 3)), strict=True)
        ]
    )
    # The second UAV crosses the first one's path near its middle, about when it is there.
    mid = pa.poses(np.array([0.5 * pa.length]))[0]
    hb = mid[2] + 1.4
    start = Pose(
        mid[0] - 0.5 * pa.length * math.cos(hb), mid[1] - 0.5 * pa.length * math.sin(hb), hb
    )
    end = Pose(mid[0] + 25.0 * math.cos(hb), mid[1] + 25.0 * math.sin(hb), hb + 0.3)
    pb = Chain(
        [
            ph.quintic_hermite(start, Pose(mid[0], mid[1], hb)),
            ph.quintic_hermite(Pose(mid[0], mid[1], hb), end),
        ]
    )
    # Both reach the crossing point at the same time: a conflict by construction.
    vb = pb.segments[0].length / (0.5 * pa.length)
    ra, rb = 1.0, 0.8
    t_end = min(pa.length, pb.length / vb)

    def dist(t):
        p = pa.poses(np.minimum(np.atleast_1d(t), pa.length))[:, :2]
        q = pb.poses(np.minimum(vb * np.atleast_1d(t), pb.length))[:, :2]
        return np.hypot(*(p - q).T) - ra - rb

    tt = np.linspace(0.0, t_end, DENSE + 1)
    f = dist(tt)
    i_min = np.flatnonzero(
        np.concatenate([[True], f[1:] <= f[:-1]]) & np.concatenate([f[:-1] <= f[1:], [True]])
    )

    def dist2(t):
        # The squared distance is smooth where the UAVs meet; the distance has a kink.
        return float((dist(t)[0] + ra + rb) ** 2)

    refined = [
        minimize_scalar(
            dist2,
            bounds=(tt[max(i - 1, 0)], tt[min(i + 1, DENSE)]),
            method="bounded",
            options={"xatol": 1e-14},
        ).fun
        for i in i_min
    ]
    best = math.sqrt(min(refined)) - ra - rb
    best = min(best, float(f.min()))
    res = safety.separation(pa, 1.0, ra, pb, vb, rb)
    assert res.distance == pytest.approx(best, abs=REFINED)
    assert res.distance <= best + 1e-12
    conflicts = safety.conflict_intervals(pa, 1.0, ra, pb, vb, rb)
    below = f < 0.0
    edges = np.diff(np.concatenate([[0], below.astype(int), [0]]))
    expected = []
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1, strict=True):
        g = lambda t: float(dist(t)[0])  # noqa: E731
        t0 = tt[a] if a == 0 else brentq(g, tt[a - 1], tt[a], xtol=1e-15)
        t1 = tt[b] if b == DENSE else brentq(g, tt[b], tt[b + 1], xtol=1e-15)
        expected.append((t0, t1))
    assert best < 0.0 and expected  # the case is built to conflict
    assert len(conflicts) == len(expected)
    for c, (t0, t1) in zip(conflicts, expected, strict=True):
        assert c.t_start == pytest.approx(t0, abs=BOUNDARY * max(1.0, t0))
        assert c.t_end == pytest.approx(t1, abs=BOUNDARY * max(1.0, t1))


# --------------------------------------------------------------------------------------
# pruning before sampling: chunks of a PH leg bounded by their ends and arc length, time
# windows of a pair bounded by the UAVs' speeds; near misses anywhere inside a chunk or a
# window must still be found exactly
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_near_misses_along_a_ph_leg_are_exact_wherever_they_are(side):
    # A long leg (hundreds of samples, dozens of chunks) with one small obstacle at a time
    # on the normal at t0: the nearest point is the foot of the normal on the convex side.
    curve = ph.quintic_hermite(Pose(0.0, 0.0, 0.6), Pose(120.0, 10.0, -0.5))
    t0s = np.linspace(0.013, 0.987, 29)
    p = curve.point(t0s)
    h = curve.hodograph(t0s)
    normal = np.column_stack([-h[:, 1], h[:, 0]]) / np.hypot(h[:, 0], h[:, 1])[:, None]
    convex = -np.sign(curve.curvature_at(t0s))
    # Far obstacles on the other side keep every chunk of the far half out of reach.
    far = Circle((60.0, -side * 400.0), 5.0)
    big_r, r = 0.5, 1.0
    for t0, pt, nv, cv in zip(t0s, p, normal, convex, strict=True):
        if cv * side < 0:
            continue
        for delta in (-GRAZE, GRAZE, 0.05):
            centre = pt + cv * nv * (big_r + r + delta)
            circle = Circle((float(centre[0]), float(centre[1])), big_r)
            got = safety.obstacle_conflicts(curve, [far, circle], r)
            assert [c.obstacle_index for c in got] == ([1] if delta < 0 else []), (t0, delta)
            res = safety.clearances(curve, [far, circle], r)[1]
            assert res.distance == pytest.approx(delta, abs=REFINED)
            s0 = float(curve.arc_length(np.array([t0]))[0])
            if delta < 0:
                assert got[0].depth == pytest.approx(-delta, abs=REFINED)
                assert got[0].start <= s0 <= got[0].end


def _crossing(t_star: float, clearance: float, vb: float, ra: float, rb: float):
    """UAV a along the x axis at speed 1; UAV b at speed ``vb`` up the line
    ``x = t_star + c``, level with a at ``t_star``, where ``c`` makes their smallest
    distance ``ra + rb + clearance`` (relative motion ``(tau - c, -vb tau)``,
    ``tau = t - t_star``, is a line at distance ``c vb / sqrt(1 + vb^2)`` from 0)."""
    rho = ra + rb
    c = (rho + clearance) * math.sqrt(1.0 + vb * vb) / vb
    a = Line(Pose(0.0, 0.0, 0.0), 300.0)
    b = Line(Pose(t_star + c, -vb * t_star, 0.5 * math.pi), vb * 300.0)
    # |q|^2 = rho^2 in tau: (1 + vb^2) tau^2 - 2 c tau + c^2 - rho^2 = 0.
    k = 1.0 + vb * vb
    disc = c * c - k * (c * c - rho * rho)
    window = None
    if disc > 0.0:
        window = tuple(t_star + (c + sgn * math.sqrt(disc)) / k for sgn in (-1.0, 1.0))
    return a, b, window


@pytest.mark.parametrize("vb", [0.7, 1.9])
def test_brief_approaches_in_a_long_flight_are_exact_wherever_they_are(vb):
    ra, rb = 1.0, 0.5
    # Closest approaches swept across many windows of the time grid, so that some sit at a
    # window's end and some in its middle.
    for t_star in np.linspace(37.0, 41.0, 9):
        for clearance in (-GRAZE * 10, GRAZE * 10, 0.3, -0.4):
            a, b, window = _crossing(float(t_star), clearance, vb, ra, rb)
            res = safety.separation(a, 1.0, ra, b, vb, rb)
            assert res.distance == pytest.approx(clearance, abs=REFINED)
            got = safety.conflict_intervals(a, 1.0, ra, b, vb, rb)
            if clearance < 0:
                (conflict,) = got
                assert conflict.t_start == pytest.approx(window[0], abs=BOUNDARY * t_star)
                assert conflict.t_end == pytest.approx(window[1], abs=BOUNDARY * t_star)
                assert conflict.depth == pytest.approx(-clearance, abs=REFINED)
            else:
                assert got == ()


def test_verify_finds_the_closest_pair_among_far_ones():
    # Three pairs: a-b pass 0.3 apart at t = 150, a-c and b-c stay far apart; the smallest
    # separation must be exact although most windows of every pair are never sampled.
    ra = rb = 1.0
    a, b, _ = _crossing(150.0, 0.3, 1.3, ra, rb)
    c = Line(Pose(0.0, 80.0, 0.0), 300.0)
    sc, plan = scenario_plan(
        [
            (uav("A", a, radius=ra), a),
            (uav("B", b, speed=1.3, radius=rb), b),
            (uav("C", c, radius=1.0), c),
        ]
    )
    report = safety.verify(sc, plan)
    assert report.feasible, report.violations
    assert report.min_separation == pytest.approx(0.3, abs=REFINED)
    # The same with a conflict between a and b: one violation, at the closed-form depth.
    a, b, window = _crossing(150.0, -0.2, 1.3, ra, rb)
    sc, plan = scenario_plan(
        [
            (uav("A", a, radius=ra), a),
            (uav("B", b, speed=1.3, radius=rb), b),
            (uav("C", c, radius=1.0), c),
        ]
    )
    report = safety.verify(sc, plan)
    v = only(report, ViolationKind.SEPARATION)
    assert v.uavs == ("A", "B")
    assert v.amount == pytest.approx(0.2, abs=REFINED)
    assert window[0] <= v.t <= window[1]
    assert report.min_separation == pytest.approx(-0.2, abs=REFINED)


# --------------------------------------------------------------------------------------
# Fast paths against the batched arithmetic they stand in for
# --------------------------------------------------------------------------------------

#: The few-point paths repeat the batched operations in the same order; on this numpy they
#: agree bit for bit.  Another build may sum einsum rows in another order, so agreement is
#: asserted to a few ulps of the scale (far below every tolerance of the verifier).
FEW_POINT_ULPS = 8 * np.finfo(float).eps


def _ph_chain(seed: int, legs: int = 3) -> Chain:
    rng = np.random.default_rng(seed)
    poses = _random_poses(rng, legs + 1)
    return Chain([ph.quintic_hermite(a, b) for a, b in zip(poses[:-1], poses[1:], strict=True)])


def _bitwise_or_ulps(a: np.ndarray, b: np.ndarray, scale: float) -> None:
    assert a.shape == b.shape
    np.testing.assert_allclose(a, b, rtol=0.0, atol=FEW_POINT_ULPS * max(1.0, scale))


@pytest.mark.parametrize("seed", range(4))
def test_few_point_evaluation_matches_the_batched_one_and_the_segments(seed):
    chain = _ph_chain(seed)
    model = safety._single_model(chain, 0.25, math.inf, True)
    rng = np.random.default_rng(seed)
    # Interior points, joints, both ends and points beyond the ends (clamped).
    s = np.concatenate(
        [rng.uniform(0.0, chain.length, 40), model.offsets, [-1.0, chain.length + 1.0]]
    )
    scale = chain.length
    for with_k in (False, True):
        batched_p, batched_k = safety._model_eval(model, s, with_k)  # > _SCALAR_POINTS: batched
        assert s.size > safety._SCALAR_POINTS
        for k in range(0, s.size, 3):
            part = s[k : k + 3]
            few_p, few_k = safety._model_eval(model, part, with_k)
            _bitwise_or_ulps(few_p, batched_p[k : k + 3], scale)
            if with_k:
                _bitwise_or_ulps(few_k, batched_k[k : k + 3], 1.0)
    # An independent reference: the segments' own poses and curvature at arc length.
    inside = np.sort(rng.uniform(0.0, chain.length, 6))
    few_p, few_k = safety._model_eval(model, inside, True)
    own = chain.poses(inside)
    np.testing.assert_allclose(few_p[:, :2], own[:, :2], rtol=0.0, atol=1e-9 * scale)
    np.testing.assert_allclose(np.cos(few_p[:, 2] - own[:, 2]), 1.0, atol=1e-12)
    np.testing.assert_allclose(few_k, chain.curvature(inside), rtol=1e-8, atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_few_point_piece_evaluation_matches_the_batched_one(seed):
    chain = _ph_chain(10 + seed)
    model = safety._single_model(chain, 0.25, math.inf, True)
    sp = model.sampler
    rng = np.random.default_rng(seed)
    pid = rng.integers(0, len(chain.segments), 30)
    t = rng.uniform(0.0, 1.0, 30)
    t[:3] = (0.0, 1.0, 0.5)
    for second in (False, True):
        ref = safety._evaluate_pieces(sp, pid, t, second)
        for k in range(0, 30, 5):
            few = safety._evaluate_pieces(sp, pid[k : k + 5], t[k : k + 5], second)
            for name in ("xy", "d1", "d2", "heading", "kappa"):
                got, want = getattr(few, name), getattr(ref, name)
                _bitwise_or_ulps(got, want[k : k + 5] if want.size else want, chain.length)


def _spans_by_arrays(x: np.ndarray, f: np.ndarray) -> safety._Spans:
    below = f < 0.0
    edges = np.diff(np.concatenate([[0], below.astype(np.int8), [0]]))
    first = np.flatnonzero(edges == 1)
    last = np.flatnonzero(edges == -1) - 1
    has_lo, has_hi = first > 0, last < x.size - 1
    lo, hi = first[has_lo], last[has_hi]
    return safety._Spans(
        first,
        last,
        has_lo,
        has_hi,
        np.concatenate([x[lo - 1], x[hi]]),
        np.concatenate([x[lo], x[hi + 1]]),
        np.concatenate([f[lo - 1], f[hi]]),
        np.concatenate([f[lo], f[hi + 1]]),
    )


def test_runs_below_zero_by_loop_match_the_array_version():
    rng = np.random.default_rng(7)
    cases = [np.array([-1.0]), np.array([1.0]), np.full(5, -2.0), np.zeros(4)]
    for n in range(1, safety._SPAN_LOOP + 1):
        f = rng.normal(size=n)
        f[rng.random(n) < 0.2] = 0.0
        f[rng.random(n) < 0.05] = np.nan
        cases.append(f)
    for f in cases:
        x = np.sort(rng.uniform(0.0, 10.0, f.size))
        got, want = safety._spans_loop(x, f), _spans_by_arrays(x, f)
        for name in ("first", "last", "has_lo", "has_hi", "a", "b", "fa", "fb"):
            g, w = getattr(got, name), getattr(want, name)
            assert g.dtype == w.dtype, name
            np.testing.assert_array_equal(g, w)


def test_uniform_chunks_match_the_chunk_ends_of_every_piece():
    rng = np.random.default_rng(3)
    for _ in range(50):
        counts = [int(c) for c in rng.integers(1, 70, int(rng.integers(1, 5)))]
        sampled = np.sort(rng.choice(12, len(counts), replace=False))
        xy = rng.normal(size=(sum(counts), 2)) * 30.0
        s = np.cumsum(rng.uniform(0.1, 1.0, sum(counts)))
        got = safety._make_chunks(sampled, counts, xy, s, [None] * len(counts))
        want = safety._make_chunks(sampled, counts, xy, s, [safety._chunk_ends(n) for n in counts])
        for name in ("piece", "lo", "hi", "take", "first", "center", "radius"):
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name))
        # Every sample of a piece lies in one of its chunks' discs.
        start = 0
        for m, n in enumerate(counts):
            mine = np.flatnonzero(got.piece == sampled[m])
            d = np.hypot(*(xy[start : start + n, None, :] - got.center[mine]).transpose(2, 0, 1))
            assert (d <= got.radius[mine]).any(axis=1).all()
            start += n


def test_uniform_grid_is_linspace():
    for span, extent, spacing in [(1.0, 334.0, 0.25), (12.5, 12.5, 0.1), (3.0, 1.0, 0.7)]:
        got = safety._uniform(extent, span, spacing)
        np.testing.assert_array_equal(got, np.linspace(0.0, span, got.size))


def test_fleet_roots_in_one_batch_match_each_path_alone():
    samplers = [
        safety._path_parts(_ph_chain(seed, legs)).sampler for seed, legs in [(1, 2), (2, 4), (3, 1)]
    ]
    together = safety._ph_roots(samplers)
    for sp, got in zip(samplers, together, strict=True):
        (alone,) = safety._ph_roots([sp])
        for name in ("ids", "speed_peak", "slow", "slow_ok", "crit", "crit_ok"):
            np.testing.assert_array_equal(getattr(got, name), getattr(alone, name))
        # Without the curvature's roots the speed's are the same.
        (speed_only,) = safety._ph_roots([sp], curvature=False)
        for name in ("ids", "speed_peak", "slow", "slow_ok"):
            np.testing.assert_array_equal(getattr(speed_only, name), getattr(alone, name))
        assert not speed_only.crit_ok.any()
        # The speed peak is the largest speed on a dense grid (to the grid's resolution).
        for row, i in enumerate(got.ids):
            t = np.linspace(0.0, 1.0, 20001)
            dense = safety._ph_sigma(sp, np.full(t.size, i), t).max()
            assert dense <= got.speed_peak[row] * (1.0 + 1e-12)
            assert got.speed_peak[row] <= dense * (1.0 + 1e-6)


def _stage_items(model, n_circles):
    """Items as _circle_profiles forms them: runs of consecutive chunks of one piece."""
    ch = model.chunks
    items = []
    for k in range(ch.piece.size):
        js = np.arange(n_circles) if k % 3 else np.arange(0, n_circles, 2)
        hi = k + 1 if k + 1 < ch.piece.size and ch.piece[k + 1] == ch.piece[k] else k
        items.append((int(ch.piece[k]), int(ch.lo[k]), int(ch.hi[hi]), js))
    return items


@pytest.mark.parametrize("exact_runs", [True, False])
def test_batched_clearance_stages_match_one_by_one(exact_runs):
    chain = _ph_chain(5, 3)
    model = safety._single_model(chain, 0.25, math.inf, True)
    rng = np.random.default_rng(5)
    circles = _test_circles(rng, _ph_pieces(chain), 1.0, 12)
    # Large circles tangent to the path from both sides (nearly stationary distance over
    # whole intervals: hidden pairs of critical points, so some items are subdivided).
    for seg in chain.segments:
        for t in (0.3, 0.5, 0.7):
            p, p2 = seg.point(np.array([t, t + 1e-7]))
            normal = np.array([-(p2 - p)[1], (p2 - p)[0]]) / np.hypot(*(p2 - p))
            for side in (1.0, -1.0):
                circles.append(Circle(tuple(p + side * 40.0 * normal), 39.0))
    centers, radii = safety._circles_of(circles)
    rho = radii + 1.0
    thr = np.full(rho.size, 0.5)
    items = _stage_items(model, rho.size)
    got = safety._clearance_stages(model, items, centers, rho, thr, exact_runs)
    subdivided = 0
    for item, stage in zip(items, got, strict=True):
        want = safety._clearance_stage(model, *item, centers, rho, thr, exact_runs)
        subdivided += want.u.size > item[2] - item[1] + 1
        for name in ("piece", "js", "u", "s", "xy", "f", "along", "br_k", "br_j"):
            np.testing.assert_array_equal(getattr(stage, name), getattr(want, name))
    # Both branches ran: items analysed in the batch and items handed on for subdivision.
    assert 0 < subdivided < len(items)


def test_newton_brackets_finishing_at_different_steps():
    # Roots of x**2 - c in [0, 2]: brackets converge after different numbers of steps (and
    # one starts on its root), the companion value is reported at the last iterate.
    c = np.array([0.25, 1.0, 2.0, 3.5, 1e-6, 0.0])
    a, b = np.zeros(c.size), np.full(c.size, 2.0)

    def fun(x, idx):
        return x * x - c[idx], 2.0 * x, x * 10.0

    x, f = safety._newton(fun, a, b, a * a - c, b * b - c)
    np.testing.assert_allclose(x, np.sqrt(c), rtol=0.0, atol=1e-12)
    np.testing.assert_array_equal(f, x * 10.0)


def _exact_peaks_reference(sp, roots_of, samples):
    """:func:`safety._ph_exact_peaks` piece by piece: a binary search of each piece's sorted
    roots per sample interval, and the knots' ``|kappa|`` and arc lengths one piece at a
    time."""
    from planner.curves.ph import STATIONARY_RTOL

    out = {}
    for row, i in enumerate(roots_of.ids.tolist()):
        slow = roots_of.slow[row]
        w = sp.w[i]
        if not (roots_of.crit_ok[row] and roots_of.slow_ok[row]):
            continue
        finite_slow = slow[np.isfinite(slow)]
        sig = safety._ph_sigma(sp, np.full(finite_slow.size, i), finite_slow)
        if sig.min(initial=np.inf) <= STATIONARY_RTOL * np.abs(w).sum() ** 2:
            continue
        r = np.sort(roots_of.crit[row][np.isfinite(roots_of.crit[row])])
        u, kappa = samples[i][0], samples[i][2].kappa
        left = np.searchsorted(r, u[:-1], side="right")
        right = np.searchsorted(r, u[1:], side="left")
        dk = np.diff(kappa)
        kmax = float(np.abs(kappa).max(initial=0.0))
        noise = safety.PH_MONOTONE_RTOL * kmax
        gaps_up = set(left[(left == right) & (dk > noise)].tolist())
        gaps_down = set(left[(left == right) & (dk < -noise)].tolist())
        if gaps_up & gaps_down:
            continue
        tt = np.concatenate([[0.0, 1.0], r, finite_slow])
        tt.sort()
        pk = safety._ph_kabs(sp, np.full(tt.size, i), tt)
        if not np.all(np.isfinite(pk)):
            continue
        s = safety._arc_lengths(sp, np.full(tt.size, i), tt)
        out[i] = (s, pk, max(kmax, float(pk.max())))
    return out


# Seeds whose chains have pieces with interior critical points of the curvature (most PH
# legs between random poses have monotone curvature).
@pytest.mark.parametrize("seed", [0, 7, 8, 9])
def test_exact_ph_peaks_of_all_pieces_at_once_match_piece_by_piece(seed):
    chain = _ph_chain(seed, legs=8)
    parts = safety._path_parts(chain)
    roots_of = safety._ph_roots([parts.sampler])[0]
    # Lose a root of some pieces (as a failing eigenvalue solver would): their sampled
    # curvature is then not monotone between the remaining ones, and they must drop out.
    crit = roots_of.crit.copy()
    interior = np.isfinite(crit) & (crit > 0.05) & (crit < 0.95)
    lost = []
    for row in np.flatnonzero(interior.any(axis=1)):
        crit[row, np.flatnonzero(interior[row])[0]] = np.nan
        lost.append(int(roots_of.ids[row]))
    for roots in (roots_of, safety._PHRoots(**{**roots_of.__dict__, "crit": crit})):
        model = safety._build_model(chain, np.array([0.0, chain.length]), math.inf, 0.25)
        samples = {}
        for i in roots.ids.tolist():
            p = model.pieces[i]
            ev = safety._evaluate_pieces(parts.sampler, np.full(p.u.size, i), p.u, True)
            samples[i] = (p.u, p.s, ev)
        got = safety._ph_exact_peaks(parts.sampler, roots, samples)
        want = _exact_peaks_reference(parts.sampler, roots, samples)
        assert list(got) == list(want)
        for i in want:
            np.testing.assert_array_equal(got[i][0], want[i][0])
            np.testing.assert_array_equal(got[i][1], want[i][1])
            assert got[i][2] == want[i][2]
    # Every piece that lost an interior peak was rejected, the others kept (either check
    # could have been false).
    assert lost and not set(lost) & set(got)
    assert set(got) == set(roots_of.ids.tolist()) - set(lost)


# --- obstacle_conflicts: the line/arc fast path against the general model ------------------


def _bits(c: safety.ObstacleConflict) -> tuple:
    """Every float of a conflict as its exact bit pattern."""
    floats = (c.start, c.end, c.s, c.depth, *np.asarray(c.point, dtype=float).tolist())
    return (c.obstacle_index, id(c.obstacle), *(float(v).hex() for v in floats))


def _random_line_arc_path(rng: np.random.Generator) -> Any:
    """A Dubins path or a chain of two to four of them between random poses."""

    def pose() -> Pose:
        x, y = rng.uniform(-40.0, 40.0, 2)
        return Pose(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))

    radius = float(rng.uniform(2.0, 8.0))
    if rng.random() < 0.5:
        return dubins.shortest(pose(), pose(), radius)
    poses = [pose() for _ in range(int(rng.integers(3, 6)))]
    legs = [dubins.shortest(a, b, radius) for a, b in zip(poses[:-1], poses[1:], strict=True)]
    return Chain(tuple(legs))


def _circles_around(path: Any, r: float, rng: np.random.Generator) -> list[Circle]:
    """Obstacle circles that cut the path deeply, graze it within and just beyond the
    tolerance band, contain its start or end, coincide with its arcs or miss it."""
    length = float(path.length)
    out = []
    for _ in range(3):
        p = path.poses(np.array([rng.uniform(0.0, length)]))[0]
        out.append(Circle((float(p[0]), float(p[1])), float(rng.uniform(1.0, 10.0))))
    for _ in range(4):
        # Offset along the normal by d: the inflated circle reaches d + eps past the path.
        p = path.poses(np.array([rng.uniform(0.0, length)]))[0]
        big = float(rng.uniform(2.0, 6.0))
        d = big + r
        side = 1.0 if rng.random() < 0.5 else -1.0
        c = (p[0] - side * d * math.sin(p[2]), p[1] + side * d * math.cos(p[2]))
        tol = safety.CLEARANCE_TOLERANCE * max(1.0, big + r)
        eps = float(rng.choice([0.0, 0.3 * tol, 0.999 * tol, 1.001 * tol, 3.0 * tol, 1e-6]))
        out.append(Circle((float(c[0]), float(c[1])), big + eps))
    for end in (path.start, path.end):
        out.append(Circle((end.x, end.y), float(rng.uniform(0.5, 5.0))))
    for seg in flatten(path):
        if isinstance(seg, Arc) and seg.radius > r:
            c = seg.center
            out.append(Circle((float(c[0]), float(c[1])), seg.radius - r))
    out.append(Circle((1e3, 1e3), 1.0))
    return out


def test_obstacle_conflicts_line_arc_fast_path_is_the_general_path_bit_for_bit() -> None:
    rng = np.random.default_rng(20240611)
    found = 0
    for _ in range(150):
        path = _random_line_arc_path(rng)
        r = float(rng.uniform(0.2, 2.0))
        circles = _circles_around(path, r, rng)
        table = safety._line_arc_table(path)
        assert table.complete
        centers, radii = safety._circles_of(circles)
        general = safety._general_conflicts(path, circles, centers, radii, r)
        fast = safety.obstacle_conflicts(path, circles, r)
        assert [_bits(c) for c in fast] == [_bits(c) for c in general]
        found += len(fast)
        # One circle at a time too (other orders of the batched tables).
        for k in rng.choice(len(circles), 3, replace=False).tolist():
            one = [circles[k]]
            c1, r1 = safety._circles_of(one)
            assert [_bits(c) for c in safety.obstacle_conflicts(path, one, r)] == [
                _bits(c) for c in safety._general_conflicts(path, one, c1, r1, r)
            ]
    # The comparison is not vacuous: many conflicts were compared.
    assert found > 300


def test_obstacle_conflicts_fast_path_only_for_exact_lines_and_arcs() -> None:
    line = Line(Pose(0.0, 0.0, 0.0), 10.0)
    assert safety._line_arc_table(Chain((line, Arc(line.end, 0.2, 3.0)))).complete
    # A nearly flat arc is straightened into a line, as in the general model.
    flat = safety._line_arc_table(Arc(Pose(0.0, 0.0, 0.0), 1e-20, 5.0))
    assert flat.complete and not flat.is_arc.any()
    clo = clothoid.Clothoid(Pose(0.0, 0.0, 0.0), 0.0, 0.01, 10.0)
    assert not safety._line_arc_table(clo).complete

    class MyLine(Line):
        pass

    assert not safety._line_arc_table(MyLine(Pose(0.0, 0.0, 0.0), 1.0)).complete


# --- separation: the motion-only model of line/arc/clothoid paths against the full model ----


def _random_cc_path(rng: np.random.Generator) -> Any:
    """A continuous-curvature path, a chain of two or three of them, a Dubins path, or a
    chain of a clothoid and Dubins legs, in a 40 x 40 field."""

    def pose() -> Pose:
        x, y = rng.uniform(0.0, 40.0, 2)
        return Pose(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))

    kappa = float(rng.uniform(0.1, 0.5))
    kind = int(rng.integers(4))
    if kind == 0:
        return clothoid.cc_path(pose(), pose(), kappa, kappa * kappa)
    if kind == 1:
        poses = [pose() for _ in range(int(rng.integers(3, 5)))]
        legs = [
            clothoid.cc_path(a, b, kappa, 2.0 * kappa * kappa)
            for a, b in zip(poses[:-1], poses[1:], strict=True)
        ]
        return Chain(tuple(legs))
    if kind == 2:
        return dubins.shortest(pose(), pose(), 1.0 / kappa)
    first = clothoid.Clothoid(pose(), 0.0, float(rng.uniform(-0.05, 0.05)), 6.0)
    return Chain((first, dubins.shortest(first.end, pose(), 1.0 / kappa)))


def _separation_bits(res: Any) -> tuple:
    """Every float of a SeparationResult or SeparationConflict as its bit pattern."""
    out = []
    for name in res.__dataclass_fields__:
        v = getattr(res, name)
        out.extend(float(x).hex() for x in np.asarray(v, dtype=float).ravel().tolist())
    return tuple(out)


def _full_model_pair(path_a, va, ra, path_b, vb, rb):
    """conflict_intervals and separation through the full models of _build_model."""
    times, (a, b) = safety._fleet([(path_a, va, ra, math.inf), (path_b, vb, rb, math.inf)])
    knots, evaluate = safety._pair_analysis(a, b, times, 0.0)
    conflicts = safety._pair_conflicts(knots, evaluate, a, b)
    knots, _ = safety._pair_analysis(a, b, times, None)
    t, value = safety._knots_min(knots)
    return conflicts, safety._separation_at(t, value, a, b)


def test_motion_model_holds_the_full_models_values_bit_for_bit() -> None:
    rng = np.random.default_rng(20240612)
    for _ in range(40):
        path = _random_cc_path(rng)
        total = sum(float(g.length) for g in flatten(path))
        parts = safety._path_parts(path)
        grid = np.array([0.0, total])
        light = safety._motion_model(path, grid, parts)
        full = safety._build_model(path, grid, math.inf, float(rng.uniform(0.05, 1.0)))
        assert light is not None
        for name in (
            "offsets",
            "grid_s",
            "grid_poses",
            "kind_code",
            "piece_lengths",
            "start_x",
            "start_y",
            "start_h",
            "curv",
            "kappa_bounds",
        ):
            got, want = getattr(light, name), getattr(full, name)
            assert got.dtype == want.dtype and got.tobytes() == want.tobytes(), name
        assert light.length == full.length
    # PH quintics invert their arc length through the samples: they keep the full model.
    leg = ph.quintic_hermite(Pose(0.0, 0.0, 0.0), Pose(10.0, 5.0, 1.0))
    assert safety._motion_model(leg, np.array([0.0, leg.length]), safety._path_parts(leg)) is None


def test_separation_through_the_motion_model_is_the_full_models_bit_for_bit() -> None:
    # Random pairs of clothoid, Dubins and mixed paths at random speeds, with safety radii
    # that make the pair cross deeply, graze within and just beyond the tolerance band, or
    # miss: conflict_intervals and separation (motion-only models) report the very floats
    # of the analysis on the full models.
    rng = np.random.default_rng(20240613)
    found = grazing = 0
    for _ in range(60):
        a, b = _random_cc_path(rng), _random_cc_path(rng)
        va, vb = (float(v) for v in rng.uniform(0.5, 2.0, 2))
        ra = float(rng.uniform(0.2, 2.0))
        gap = safety.separation(a, va, ra, b, vb, ra).distance
        tol = safety.SEPARATION_TOLERANCE * max(1.0, 2.0 * ra + gap)
        choices = [ra, ra + 0.5 * max(gap, 0.0) + 0.5]
        if gap > 0.0:
            # Radii for which the closest approach overlaps by 0 to 3 tolerances.
            choices += [ra + gap + m * tol for m in (0.0, 0.999, 1.001, 3.0)]
        for k, rb in enumerate(choices):
            got = safety.conflict_intervals(a, va, ra, b, vb, rb)
            got_sep = safety.separation(a, va, ra, b, vb, rb)
            want, want_sep = _full_model_pair(a, va, ra, b, vb, rb)
            assert [_separation_bits(c) for c in got] == [_separation_bits(c) for c in want]
            assert _separation_bits(got_sep) == _separation_bits(want_sep)
            found += len(got)
            grazing += k >= 2 and bool(got)
    # Not vacuous: deep and grazing conflicts (overlaps of about a tolerance) compared.
    assert found >= 20 and grazing >= 10


def test_path_check_is_the_protocols_isinstance() -> None:
    # safety._is_path replaces isinstance(x, Path) (the runtime-checkable protocol's own
    # test, which walks the protocol's members on every call): the same answer on paths of
    # every family and on objects lacking a member, with a method None, or not paths at all.
    from planner.curves.path import Path

    class _NoEnd:
        length = 1.0
        start = Pose(0.0, 0.0, 0.0)

        def poses(self, s: Any) -> Any:
            return s

        def curvature(self, s: Any) -> Any:
            return s

    class _Full(_NoEnd):
        end = Pose(1.0, 0.0, 0.0)

    class _NoneMethod(_Full):
        poses = None  # type: ignore[assignment]

    class _RaisingEnd(_NoEnd):
        @property
        def end(self) -> Pose:
            raise AttributeError("no end")

    a, b = Pose(0.0, 0.0, 0.0), Pose(5.0, 3.0, 1.0)
    objects: list[Any] = [
        dubins.shortest(a, b, 1.0),
        clothoid.cc_path(a, b, 0.5, 0.25),
        Line(a, 2.0),
        Arc(a, 0.5, 1.0),
        Chain([Line(a, 2.0), Line(Line(a, 2.0).end, 1.0)]),
        _NoEnd(),
        _Full(),
        _NoneMethod(),
        _RaisingEnd(),
        None,
        3.0,
        "path",
        a,
    ]
    answers = [safety._is_path(x) for x in objects]
    assert answers == [isinstance(x, Path) for x in objects]
    assert answers.count(True) == 6 and answers.count(False) == 7
