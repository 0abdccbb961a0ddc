"""Clothoids, G1 Hermite fitting and CC paths against quadrature, hand geometry and Dubins."""

import dataclasses
import decimal
import math
import warnings
from decimal import Decimal

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
from scipy.integrate import IntegrationWarning, quad

from planner.curves import dubins
from planner.curves.clothoid import (
    ELEMENTARY_DEFLECTION_LIMIT,
    GAUSS_RATE_LIMIT,
    LIMIT_TOLERANCE,
    SERIES_A_THRESHOLD_SCALAR,
    WORDS,
    CCPath,
    CCTurnGeometry,
    Clothoid,
    _candidates,
    _fresnel_far,
    _fresnel_moments_scalar,
    _peak_family,
    _shortest_cc_plan,
    _TurnFamily,
    _word_table,
    _word_table_one,
    cc_candidates,
    cc_lengths_and_turning,
    cc_lengths_and_turning_at,
    cc_path,
    cc_peak_curvatures,
    cc_turn,
    cc_word_path,
    cc_words,
    fit_g1,
    g1_hermite,
    generalized_fresnel,
)
from planner.curves.path import SEGMENT_TYPES, Arc, Line, Path, flatten
from planner.geometry import Pose, wrap_angle

#: Positions against adaptive quadrature: quad reaches ~1e-14 on these smooth integrands
#: (tightened tolerances below), so 1e-10 leaves room without hiding a wrong formula.
QUADRATURE_TOLERANCE = 1e-10
#: Every family promises its end pose to 1e-9 (scaled by max(1, extent) for positions).
END_POSE_TOLERANCE = 1e-9
#: Unit roundoff of doubles.
U = 2.0**-53
#: A G1 clothoid that nearly closes into a circle (length ``L`` >> chord) cannot end nearer
#: than ~``U L`` to its target, whatever the algorithm: rounding ``kappa0`` to a double turns
#: the deflection (~2 pi) by up to ``2 pi U``, which moves the end by the radius ``L / 2 pi``
#: times that, ``U L``, along its tangent (one ulp of ``kappa0`` or of the length moves it
#: ~``2 U L``).  Twice that single rounding; the fits reach <= 0.99 ``U L`` on 20000 seeded
#: near-full circles.  Fits that do not nearly close have ``L`` of the chord's order, where
#: this is ~1e-16 of the chord, far inside END_POSE_TOLERANCE.
PARAMETER_ROUNDING = 2.0 * U
#: A clothoid's computed end against the exact end of its own (double) parameters: a few
#: roundings of the coordinates (observed <= 20 U max(1, |coordinates|)), also where the
#: end nearly returns to the start and the integral cancels to ~1e-16 of the length.
EVALUATION_TOLERANCE = 64.0 * U
#: ``X_0 + i Y_0`` near its zeros ``(a, b) = (0, 2 k pi)``, relative to its (small) size.
CLOSING_RELATIVE_TOLERANCE = 64.0 * U
#: Curvature bounds may be exceeded by rounding only (``kappa0 + sigma L`` on the bound).
LIMIT_SLACK = 1e-12
#: Curvature at joints of a CC path must agree to rounding.
JOINT_CURVATURE_TOLERANCE = 1e-9
#: Bertolazzi & Frego's guess is within ~0.2 of the root; Newton then needs <= 3 steps to
#: 1e-12 on every configuration we tried.  4 leaves one step of margin.
MAX_NEWTON_STEPS = 4


def quad_position(start: Pose, kappa0: float, sharpness: float, s: float) -> tuple[float, float]:
    """Position at arc length ``s`` by quadrature of (cos theta(u), sin theta(u))."""

    def theta(u: float) -> float:
        return start.heading + kappa0 * u + 0.5 * sharpness * u * u

    turns = abs(kappa0) * s + 0.5 * abs(sharpness) * s * s
    kw = {"epsabs": 1e-14, "epsrel": 1e-14, "limit": 200 + int(20 * turns)}
    with warnings.catch_warnings():
        # quad may warn that it cannot certify 1e-14; the comparison below is the check.
        warnings.simplefilter("ignore", IntegrationWarning)
        x = quad(lambda u: math.cos(theta(u)), 0.0, s, **kw)[0]
        y = quad(lambda u: math.sin(theta(u)), 0.0, s, **kw)[0]
    return start.x + x, start.y + y


def quad_fresnel(a: float, b: float, c: float) -> complex:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IntegrationWarning)
        kw = {"epsabs": 1e-15, "epsrel": 1e-15, "limit": 400}
        re = quad(lambda t: math.cos(0.5 * a * t * t + b * t + c), 0.0, 1.0, **kw)[0]
        im = quad(lambda t: math.sin(0.5 * a * t * t + b * t + c), 0.0, 1.0, **kw)[0]
    return complex(re, im)


#: Digits of the high-precision reference (the sums below cancel at most ~5 digits).
REFERENCE_DIGITS = 60
#: pi to 64 digits (a constant of nature, not an output of the code under test).
DEC_PI = Decimal("3.141592653589793238462643383279502884197169399375105820974944592307816")


def dec_exp_i(x: Decimal) -> tuple[Decimal, Decimal]:
    """``(cos x, sin x)`` by the Taylor series of ``exp(i x)`` after reduction by 2 pi."""
    two_pi = 2 * DEC_PI
    x -= two_pi * (x / two_pi).to_integral_value()
    re, im = Decimal(1), Decimal(0)
    tr, ti = Decimal(1), Decimal(0)
    k = 0
    tiny = Decimal(10) ** -(REFERENCE_DIGITS + 2)
    while abs(tr) + abs(ti) > tiny:
        k += 1
        tr, ti = -ti * x / k, tr * x / k
        re += tr
        im += ti
    return re, im


def dec_fresnel(a: Decimal, b: Decimal) -> tuple[Decimal, Decimal]:
    """``int_0^1 exp(i (a t^2 / 2 + b t)) dt`` as the double series
    ``sum_{n, j} (i a / 2)^n / n! (i b)^j / j! / (2 n + j + 1)`` (each exponential's own
    Taylor series, integrated term by term): converges for every ``a``, ``b``, absolutely."""
    tiny = Decimal(10) ** -(REFERENCE_DIGITS + 2)
    re, im = Decimal(0), Decimal(0)
    cr, ci = Decimal(1), Decimal(0)  # (i a / 2)^n / n!
    n = 0
    while True:
        sr, si = Decimal(0), Decimal(0)
        tr, ti = Decimal(1), Decimal(0)  # (i b)^j / j!
        j = 0
        while True:
            sr += tr / (2 * n + j + 1)
            si += ti / (2 * n + j + 1)
            j += 1
            tr, ti = -ti * b / j, tr * b / j
            if j > abs(b) and abs(tr) + abs(ti) < tiny:
                break
        re += cr * sr - ci * si
        im += cr * si + ci * sr
        n += 1
        cr, ci = -ci * a / (2 * n), cr * a / (2 * n)
        if n > abs(a) and abs(cr) + abs(ci) < tiny:
            return re, im


def exact_end(c: Clothoid) -> tuple[Decimal, Decimal]:
    """The end position of the clothoid of exactly ``c``'s double parameters."""
    with decimal.localcontext() as ctx:
        ctx.prec = REFERENCE_DIGITS
        length = Decimal(c.length)
        fr, fi = dec_fresnel(Decimal(c.sharpness) * length * length, Decimal(c.kappa0) * length)
        co, si = dec_exp_i(Decimal(c.start.heading))
        x = Decimal(c.start.x) + length * (co * fr - si * fi)
        y = Decimal(c.start.y) + length * (si * fr + co * fi)
    return x, y


def exact_distance(x: Decimal, y: Decimal, px: float, py: float) -> float:
    return math.hypot(float(x - Decimal(px)), float(y - Decimal(py)))


def pose_error(a: Pose, b: Pose) -> tuple[float, float]:
    return math.hypot(a.x - b.x, a.y - b.y), abs(float(wrap_angle(a.heading - b.heading)))


# --------------------------------------------------------------------------------------
# Generalised Fresnel integrals and the Clothoid segment
# --------------------------------------------------------------------------------------

FRESNEL_CASES = [
    (0.0, 0.0, 0.0),
    (0.0, 1e-9, 0.3),
    (0.0, -3.0, 1.0),
    (1e-12, 2.0, -0.5),
    (-1e-8, 0.7, 0.0),
    (0.0099, 6.0, 2.0),  # just below the scalar threshold
    (0.011, -6.5, 0.0),
    (0.2499, 25.0, -1.0),  # either side of the vectorised series threshold
    (0.2501, 25.0, -1.0),
    (-0.26, -0.01, 0.5),
    (1.0, 0.0, 0.0),
    (-3.0, 1.5, 0.2),  # inflection inside [0, 1]
    (40.0, -20.0, 0.0),  # inflection at the midpoint, many loops
    (150.0, 60.0, 3.0),
]


@pytest.mark.parametrize(("a", "b", "c"), FRESNEL_CASES)
def test_generalized_fresnel_matches_quadrature(a, b, c):
    z = generalized_fresnel(a, b, c)
    assert z.shape == (1,)
    assert abs(z[0] - quad_fresnel(a, b, c)) < QUADRATURE_TOLERANCE


def quad_moment(a: float, b: float, c: float, k: int) -> complex:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IntegrationWarning)
        kw = {"epsabs": 1e-15, "epsrel": 1e-15, "limit": 400}
        re = quad(lambda t: t**k * math.cos(0.5 * a * t * t + b * t + c), 0.0, 1.0, **kw)[0]
        im = quad(lambda t: t**k * math.sin(0.5 * a * t * t + b * t + c), 0.0, 1.0, **kw)[0]
    return complex(re, im)


@pytest.mark.parametrize(("a", "b", "c"), [case for case in FRESNEL_CASES if abs(case[1]) < 8])
def test_scalar_fresnel_moments_match_quadrature(a, b, c):
    """The G1 fit's scalar X_k + i Y_k, k = 0, 1, 2.  k = 0 to the quadrature tolerance;
    the by-parts k = 1, 2 lose a factor ~|b| / |a| per order (documented), which bounds
    their error by eps (1 + |b| / |a|)^(k + 1) above the series threshold."""
    z = _fresnel_moments_scalar(a, b, c)
    assert abs(z[0] - quad_moment(a, b, c, 0)) < QUADRATURE_TOLERANCE
    growth = 1.0 + abs(b) / max(abs(a), SERIES_A_THRESHOLD_SCALAR)
    for k in (1, 2):
        bound = max(QUADRATURE_TOLERANCE, 100 * np.finfo(float).eps * growth ** (k + 1))
        assert abs(z[k] - quad_moment(a, b, c, k)) < bound


def test_generalized_fresnel_vectorised_matches_scalar_calls():
    a = np.array([c[0] for c in FRESNEL_CASES])
    b = np.array([c[1] for c in FRESNEL_CASES])
    c = np.array([c[2] for c in FRESNEL_CASES])
    z = generalized_fresnel(a, b, c)
    one = np.array([generalized_fresnel(*args)[0] for args in FRESNEL_CASES])
    assert np.max(np.abs(z - one)) < 1e-15


@settings(max_examples=60, deadline=None)
@given(
    rate=st.floats(0.0, GAUSS_RATE_LIMIT),
    split=st.floats(-1.0, 1.0),
    c=st.floats(-math.pi, math.pi),
)
def test_gauss_rule_matches_quadrature_within_its_rate_limit(rate, split, c):
    """The Gauss rule serves every ``(a, b)`` with ``max(|b|, |a + b|) <= GAUSS_RATE_LIMIT``:
    ``b = rate * split``, ``a + b = +-rate``, so the phase rate reaches the limit."""
    b = rate * split
    for a in (rate - b, -rate - b):
        z = generalized_fresnel(a, b, c)[0]
        assert abs(z - quad_fresnel(a, b, c)) < QUADRATURE_TOLERANCE


@pytest.mark.parametrize("rate", [0.5, GAUSS_RATE_LIMIT])
def test_gauss_rule_agrees_with_series_and_fresnel_form(rate):
    """Either side of the rule's limit the two independent evaluations agree to rounding."""
    grid = np.linspace(-1.0, 1.0, 41)
    b = rate * grid
    a = np.concatenate([rate - b, -rate - b])
    b = np.concatenate([b, b])
    # eps * (1 + |b| / |a|) is the far path's own accuracy (module notes); 1e-13 covers it.
    assert np.max(np.abs(generalized_fresnel(a, b) - _fresnel_far(a, b))) < 1e-13


def test_poses_do_not_depend_on_the_other_points_requested():
    """A pose is computed on its own: one point, or the same point among others, gives the
    same bits (so ``end`` is the last sample of any sampling, and Newton steps on one point
    agree with the dense samples they refine)."""
    rng = np.random.default_rng(7)
    for _ in range(40):
        c = Clothoid(
            Pose(*rng.uniform(-5.0, 5.0, 3)),
            rng.uniform(-0.5, 0.5),
            rng.uniform(-0.1, 0.1),
            rng.uniform(0.1, 8.0),
        )
        p = cc_path(
            Pose(*rng.uniform(0.0, 50.0, 2), rng.uniform(-3.0, 3.0)),
            Pose(*rng.uniform(0.0, 50.0, 2), rng.uniform(-3.0, 3.0)),
            0.2,
            0.04,
        )
        # A nearly closed circle: its points near the end take the closing band's series.
        loop = g1_hermite(Pose(0.0, 0.0, 0.0), Pose(-1.0, 0.0, rng.uniform(1e-9, 1e-6)))
        for path in (c, p, loop):
            s = np.sort(rng.uniform(0.0, path.length, 23))
            full = path.poses(s)
            for i in range(s.size):
                assert np.array_equal(path.poses(s[i : i + 1])[0], full[i])
                assert np.array_equal(path.poses(float(s[i]))[0], full[i])


#: CCPath evaluates its lines and arcs by the clothoids' Gauss rule, the elements by their
#: closed forms: the same positions to rounding (a few ulps of the coordinates).
ELEMENT_AGREEMENT = 1e-13


@settings(max_examples=30, deadline=None)
@given(
    x1=st.floats(-50.0, 50.0),
    y1=st.floats(-50.0, 50.0),
    h0=st.floats(-math.pi, math.pi),
    h1=st.floats(-math.pi, math.pi),
    kappa=st.floats(0.05, 2.0),
    ratio=st.floats(0.01, 4.5),
)
def test_cc_path_poses_agree_with_its_elements(x1, y1, h0, h1, kappa, ratio):
    p = cc_path(Pose(0.0, 0.0, h0), Pose(x1, y1, h1), kappa, kappa**2 / ratio)
    s = np.linspace(0.0, p.length, 301)
    got = p.poses(s)
    offsets = np.concatenate([[0.0], np.cumsum([e.length for e in p.elements])])
    scale = max(1.0, abs(x1), abs(y1), 1.0 / kappa)
    for e, lo, hi in zip(p.elements, offsets[:-1], offsets[1:], strict=True):
        inside = (s > lo) & (s < hi)
        want = e.poses(np.clip(s[inside] - lo, 0.0, e.length))
        assert np.all(np.abs(got[inside, :2] - want[:, :2]) < ELEMENT_AGREEMENT * scale)
        assert np.all(np.abs(wrap_angle(got[inside, 2] - want[:, 2])) < ELEMENT_AGREEMENT)
        assert np.array_equal(
            p.curvature(s[inside]), e.curvature(np.clip(s[inside] - lo, 0.0, e.length))
        )
    end = p.end
    assert abs(got[-1, 0] - end.x) < ELEMENT_AGREEMENT * scale
    assert abs(got[-1, 1] - end.y) < ELEMENT_AGREEMENT * scale


CLOTHOID_CASES = [
    # kappa0, sharpness, length
    (0.0, 0.0, 5.0),  # line
    (0.3, 0.0, 10.0),  # arc
    (-2.0, 0.0, 7.0),  # arc, more than two turns
    (0.5, 1e-12, 10.0),  # nearly an arc
    (0.5, -1e-12, 20.0),
    (0.0, 1e-12, 5.0),  # nearly a line
    (0.05, 1e-4, 60.0),  # a = sharpness s^2 crosses the series threshold along s
    (0.0, 1.0, 3.0),  # Euler spiral from its inflection
    (-1.0, 0.5, 6.0),  # inflection inside
    (2.0, -0.3, 12.0),
    (3.0, 2.0, 8.0),  # many loops, fast winding
    (-0.02, 3e-7, 400.0),  # long, gentle
]


@pytest.mark.parametrize(("kappa0", "sharpness", "length"), CLOTHOID_CASES)
def test_clothoid_positions_match_quadrature(kappa0, sharpness, length):
    start = Pose(1.5, -2.0, 0.7)
    c = Clothoid(start, kappa0, sharpness, length)
    s = np.linspace(0.0, length, 9)
    p = c.poses(s)
    for si, row in zip(s, p, strict=True):
        x, y = quad_position(start, kappa0, sharpness, si)
        assert math.hypot(row[0] - x, row[1] - y) < QUADRATURE_TOLERANCE * max(1.0, length)
        h = start.heading + kappa0 * si + 0.5 * sharpness * si * si
        assert abs(wrap_angle(row[2] - h)) < 1e-12
    k = c.curvature(s)
    assert np.allclose(k, kappa0 + sharpness * s, rtol=0, atol=1e-15)
    end = c.end
    assert (end.x, end.y) == (p[-1, 0], p[-1, 1])
    assert c.kappa1 == pytest.approx(kappa0 + sharpness * length, abs=1e-15)


@settings(max_examples=40, deadline=None)
@given(
    kappa0=st.floats(-2.0, 2.0),
    log_sharpness=st.floats(-14.0, 0.5),
    sign=st.sampled_from([-1.0, 0.0, 1.0]),
    length=st.floats(0.0, 15.0),
    heading=st.floats(-math.pi, math.pi),
)
def test_clothoid_end_matches_quadrature_property(kappa0, log_sharpness, sign, length, heading):
    sharpness = sign * 10.0**log_sharpness
    start = Pose(-3.0, 4.0, heading)
    c = Clothoid(start, kappa0, sharpness, length)
    x, y = quad_position(start, kappa0, sharpness, length)
    assert math.hypot(c.end.x - x, c.end.y - y) < QUADRATURE_TOLERANCE * max(1.0, length)


def test_clothoid_satisfies_path_protocol_and_round_trips():
    c = Clothoid(Pose(1.0, 2.0, 0.3), -0.4, 0.25, 6.0)
    assert isinstance(c, Path)
    d = c.to_dict()
    assert d["type"] == "clothoid"
    again = SEGMENT_TYPES["clothoid"](d)
    assert again == c
    assert np.array_equal(again.poses([0.0, 3.0, 6.0]), c.poses([0.0, 3.0, 6.0]))
    assert c.poses([]).shape == (0, 3)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"length": -1.0}, "length"),
        ({"length": math.nan}, "length"),
        ({"kappa0": math.inf}, "kappa0"),
        ({"sharpness": math.nan}, "sharpness"),
        ({"start": (0.0, 0.0, 0.0)}, "start"),
    ],
)
def test_clothoid_rejects_bad_input(kwargs, field):
    args = {"start": Pose(0.0, 0.0, 0.0), "kappa0": 0.1, "sharpness": 0.1, "length": 1.0}
    args.update(kwargs)
    with pytest.raises(ValueError, match=f"Clothoid.{field}"):
        Clothoid(**args)


def test_clothoid_rejects_arc_lengths_out_of_range():
    c = Clothoid(Pose(0.0, 0.0, 0.0), 0.0, 1.0, 2.0)
    with pytest.raises(ValueError, match="arc lengths"):
        c.poses([2.5])


# --------------------------------------------------------------------------------------
# G1 Hermite interpolation
# --------------------------------------------------------------------------------------

#: Subnormal coordinates (below ~2.2e-308) carry fewer than 53 significant bits: relative
#: checks cannot hold at them, and they are no geometry any UAV flies.
coordinate = st.floats(-50.0, 50.0, allow_subnormal=False)
angle = st.floats(-math.pi, math.pi)


def g1_position_bound(chord: float, length: float) -> float:
    """END_POSE_TOLERANCE of the chord plus the rounding floor of a nearly closed circle."""
    return END_POSE_TOLERANCE * max(1.0, chord) + PARAMETER_ROUNDING * length


@settings(max_examples=150, deadline=None)
@given(x0=coordinate, y0=coordinate, h0=angle, x1=coordinate, y1=coordinate, h1=angle)
# Nearly closed circles found by unseeded runs (end errors 3e-8 and 4e-5 through chord 1,
# from the Gauss rule's cancellation in Clothoid.end).
@example(x0=0.0, y0=0.0, h0=0.0, x1=-1.0, y1=0.0, h1=1.192092896e-07)
@example(x0=0.0, y0=0.0, h0=0.0, x1=-1.0, y1=0.0, h1=1e-10)
def test_g1_reaches_end_pose(x0, y0, h0, x1, y1, h1):
    chord = math.hypot(x1 - x0, y1 - y0)
    assume(chord > 1e-3)
    start, end = Pose(x0, y0, h0), Pose(x1, y1, h1)
    fit = fit_g1(start, end)
    dist, dh = pose_error(fit.clothoid.end, end)
    assert dist < g1_position_bound(chord, fit.clothoid.length)
    assert dh < END_POSE_TOLERANCE
    assert fit.iterations <= MAX_NEWTON_STEPS
    assert fit.clothoid.start == start
    # The end heading is reached by the clothoid's own turning, not by wrapping: it is the
    # solution whose normalised headings lie in (-pi, pi], so it turns by less than 3 pi.
    assert abs(fit.clothoid.deflection) < 3.0 * math.pi


def near_full_circle(
    x0: float, y0: float, log_chord: float, direction: float, log_gap: float, split: float
) -> tuple[Pose, Pose, float]:
    """A pose pair whose G1 clothoid nearly closes: normalised headings ``pi - split gap``
    and ``-pi + (1 - split) gap`` (a clockwise turn of ``2 pi - gap``, the radius
    ``~chord / gap``); a negative ``log_gap`` mirrors it (counter-clockwise)."""
    chord = 10.0**log_chord
    x1, y1 = x0 + chord * math.cos(direction), y0 + chord * math.sin(direction)
    phi = math.atan2(y1 - y0, x1 - x0)
    gap = 10.0 ** -abs(log_gap)
    turn = 1.0 if log_gap > 0.0 else -1.0
    h0 = math.remainder(phi + turn * (math.pi - split * gap), 2.0 * math.pi)
    h1 = math.remainder(phi - turn * (math.pi - (1.0 - split) * gap), 2.0 * math.pi)
    return Pose(x0, y0, h0), Pose(x1, y1, h1), math.hypot(x1 - x0, y1 - y0)


def check_near_full_circle(start: Pose, end: Pose, chord: float) -> None:
    """The fit's end pose within the bound, and both halves of it separately against the
    high-precision end of the fitted parameters: the evaluation (Clothoid.end) to a few
    roundings of the coordinates, the fit (the parameters) to the rounding floor."""
    c = fit_g1(start, end).clothoid
    got = c.end
    dist, dh = pose_error(got, end)
    assert dist < g1_position_bound(chord, c.length)
    assert dh < END_POSE_TOLERANCE
    x, y = exact_end(c)
    coords = max(1.0, abs(start.x), abs(start.y), abs(end.x), abs(end.y))
    assert exact_distance(x, y, got.x, got.y) < EVALUATION_TOLERANCE * coords
    assert exact_distance(x, y, end.x, end.y) < g1_position_bound(chord, c.length)


@pytest.mark.parametrize(
    ("start", "end"),
    [
        (Pose(0.0, 0.0, 0.0), Pose(-1.0, 0.0, 1.192092896e-07)),  # found by hypothesis
        (Pose(0.0, 0.0, 0.0), Pose(-1.0, 0.0, 1e-10)),  # radius 1e10
        (Pose(0.0, 0.0, 0.0), Pose(-1.0, 0.0, -3e-12)),  # counter-clockwise, radius 3e11
        (Pose(3.0, -2.0, 0.0), Pose(2.999, -2.0, 1e-6)),  # chord 1e-3, radius 1e3
        (  # chord 100 at an angle, radius 1e14
            Pose(-40.0, 30.0, 1.0),
            Pose(-40.0 - 100.0 * math.cos(1.0), 30.0 - 100.0 * math.sin(1.0), 1.0 + 1e-12),
        ),
        (Pose(0.0, 0.0, 0.0), Pose(-1.0, 0.0, 1e-3)),  # a loop, not ill-conditioned
    ],
)
def test_g1_near_full_circle_regressions(start, end):
    check_near_full_circle(start, end, math.hypot(end.x - start.x, end.y - start.y))


@settings(max_examples=40, deadline=None)
@given(
    x0=coordinate,
    y0=coordinate,
    log_chord=st.floats(-3.0, 2.0),
    direction=angle,
    log_gap=st.one_of(st.floats(6.0, 12.0), st.floats(-12.0, -6.0)),
    split=st.floats(0.0, 1.0),
)
def test_g1_near_full_circles(x0, y0, log_chord, direction, log_gap, split):
    """End headings within 1e-12..1e-6 of a full turn, tiny to huge radii."""
    start, end, chord = near_full_circle(x0, y0, log_chord, direction, log_gap, split)
    check_near_full_circle(start, end, chord)


@pytest.mark.parametrize(("a", "b", "c"), [case for case in FRESNEL_CASES if abs(case[0]) < 50])
def test_high_precision_reference_matches_quadrature(a, b, c):
    """The reference the closing tests trust, against the independent quadrature."""
    with decimal.localcontext() as ctx:
        ctx.prec = REFERENCE_DIGITS
        fr, fi = dec_fresnel(Decimal(a), Decimal(b))
        co, si = dec_exp_i(Decimal(c))
        z = complex(float(co * fr - si * fi), float(si * fr + co * fi))
    assert abs(z - quad_fresnel(a, b, c)) < QUADRATURE_TOLERANCE


@pytest.mark.parametrize("a", [0.0, 1e-14, -3e-9, 1e-4, -0.05, 0.2, -0.24])
@pytest.mark.parametrize(
    "b",
    [
        2.0 * math.pi,
        2.0 * math.pi + 3e-14,
        -2.0 * math.pi + 1e-11,
        2.0 * math.pi - 1e-7,
        -2.0 * math.pi - 1e-3,
        2.0 * math.pi + 0.9,
        -2.0 * math.pi + 0.99,
        4.0 * math.pi - 2e-9,  # two turns: the far path's series
        -6.0 * math.pi + 1e-5,
    ],
)
def test_generalized_fresnel_near_closed_circles_is_relatively_accurate(a, b):
    """Near the zeros ``(0, 2 k pi)`` the integral is small (down to ~1e-17 here): to a few
    ulps of itself, against the high-precision series."""
    z = generalized_fresnel(a, b)[0]
    with decimal.localcontext() as ctx:
        ctx.prec = REFERENCE_DIGITS
        fr, fi = dec_fresnel(Decimal(a), Decimal(b))
        size = float((fr * fr + fi * fi).sqrt())
        err = float(((Decimal(z.real) - fr) ** 2 + (Decimal(z.imag) - fi) ** 2).sqrt())
    assert err <= CLOSING_RELATIVE_TOLERANCE * size


@settings(max_examples=60, deadline=None)
@given(x1=st.floats(0.1, 30.0), y1=st.floats(-30.0, 30.0), h0=angle, h1=angle)
def test_g1_reversal_symmetry(x1, y1, h0, h1):
    """Run backwards, the same curve: reversed start/end give equal length and mirrored
    curvature (``kappa0' = -kappa1``, same sharpness)."""
    start, end = Pose(0.0, 0.0, h0), Pose(x1, y1, h1)
    assume(abs(abs(wrap_angle(h0 - math.atan2(y1, x1))) - math.pi) > 1e-6)
    assume(abs(abs(wrap_angle(h1 - math.atan2(y1, x1))) - math.pi) > 1e-6)
    fwd = g1_hermite(start, end)
    back = g1_hermite(end.reversed(), start.reversed())
    assert back.length == pytest.approx(fwd.length, rel=1e-9)
    assert back.kappa0 == pytest.approx(-fwd.kappa1, abs=1e-9 / min(1.0, fwd.length))
    assert back.sharpness == pytest.approx(fwd.sharpness, abs=1e-9 / min(1.0, fwd.length) ** 2)


@pytest.mark.parametrize("heading", [0.0, 0.4, -2.0, math.pi / 2, 3.0])
def test_g1_straight_line(heading):
    start = Pose(2.0, -1.0, heading)
    end = Pose(2.0 + 7.0 * math.cos(heading), -1.0 + 7.0 * math.sin(heading), heading)
    fit = fit_g1(start, end)
    assert fit.iterations <= 1
    assert abs(fit.clothoid.kappa0) < 1e-14
    assert abs(fit.clothoid.sharpness) < 1e-14
    assert fit.clothoid.length == pytest.approx(7.0, rel=1e-13)


@pytest.mark.parametrize("theta", [1e-6, 0.3, 1.0, 2.0, 3.0])
@pytest.mark.parametrize("chord", [0.5, 10.0])
def test_g1_symmetric_headings_give_the_arc(theta, chord):
    """phi0 = theta, phi1 = -theta: the circular arc, A = 0, radius chord / (2 sin theta)."""
    rot = 0.8
    start = Pose(1.0, 1.0, rot + theta)
    end = Pose(1.0 + chord * math.cos(rot), 1.0 + chord * math.sin(rot), rot - theta)
    fit = fit_g1(start, end)
    assert abs(fit.A) < 1e-12
    assert fit.iterations <= 1
    c = fit.clothoid
    assert c.kappa0 == pytest.approx(-2.0 * math.sin(theta) / chord, rel=1e-11)
    assert abs(c.sharpness) < 1e-11 / chord**2
    assert c.length == pytest.approx(chord * theta / math.sin(theta), rel=1e-11)


@pytest.mark.parametrize("theta", [0.2, 1.0, 2.5])
def test_g1_parallel_headings_give_point_symmetric_s_curve(theta):
    """phi0 = phi1: the curve is point-symmetric about the chord midpoint, so the
    curvature vanishes at half length and ``kappa1 = -kappa0``."""
    start, end = Pose(0.0, 0.0, theta), Pose(4.0, 0.0, theta)
    c = g1_hermite(start, end)
    assert c.kappa1 == pytest.approx(-c.kappa0, abs=1e-10)
    mid = c.poses([0.5 * c.length])[0]
    assert math.hypot(mid[0] - 2.0, mid[1]) < 1e-10


def test_g1_rejects_coincident_points_and_non_poses():
    with pytest.raises(ValueError, match="distinct start and end"):
        g1_hermite(Pose(1.0, 2.0, 0.0), Pose(1.0, 2.0, 1.0))
    with pytest.raises(ValueError, match="end must be a Pose"):
        g1_hermite(Pose(0.0, 0.0, 0.0), (1.0, 0.0, 0.0))


# --------------------------------------------------------------------------------------
# CC turns and CC paths
# --------------------------------------------------------------------------------------


def reference_center(kappa: float, sigma: float) -> tuple[float, float]:
    """The arc centre of a left CC turn from the origin, by quadrature of the clothoid."""
    lc = kappa / sigma
    x, y = quad_position(Pose(0.0, 0.0, 0.0), 0.0, sigma, lc)
    h = 0.5 * kappa * lc
    return x - math.sin(h) / kappa, y + math.cos(h) / kappa


def check_cc_path(p: CCPath, start: Pose, end: Pose, kappa: float, sigma: float) -> None:
    scale = max(1.0, 1.0 / kappa, math.hypot(end.x - start.x, end.y - start.y))
    dist, dh = pose_error(p.end, end)
    assert dist < END_POSE_TOLERANCE * scale
    assert dh < END_POSE_TOLERANCE
    assert p.start == start
    elements = p.elements
    assert all(isinstance(e, Clothoid | Arc | Line) for e in elements)
    assert flatten(p) == list(elements)
    # Per element: curvature within the bound at both ends (it is linear), sharpness within
    # its bound exactly.
    for e in elements:
        k = e.curvature([0.0, e.length])
        assert np.all(np.abs(k) <= kappa + LIMIT_SLACK)
        if isinstance(e, Clothoid):
            assert abs(e.sharpness) <= sigma * (1.0 + LIMIT_SLACK)
        if isinstance(e, Arc):
            assert abs(e.curvature_value) <= kappa + LIMIT_SLACK
    # Continuous curvature, zero at both ends.
    assert abs(elements[0].curvature([0.0])[0]) < JOINT_CURVATURE_TOLERANCE
    assert abs(elements[-1].curvature([elements[-1].length])[0]) < JOINT_CURVATURE_TOLERANCE
    for a, b in zip(elements[:-1], elements[1:], strict=True):
        gap = abs(a.curvature([a.length])[0] - b.curvature([0.0])[0])
        assert gap < JOINT_CURVATURE_TOLERANCE
    # Dense samples of the whole path: bounded curvature, bounded finite differences.
    s = np.linspace(0.0, p.length, 4001)
    k = p.curvature(s)
    assert np.all(np.abs(k) <= kappa + LIMIT_SLACK)
    ds = s[1] - s[0]
    assert np.all(np.abs(np.diff(k)) <= sigma * ds * (1.0 + 1e-9) + LIMIT_SLACK)
    poses = p.poses(s)
    assert np.all(np.isfinite(poses))
    # Consecutive samples are at most ds apart (arc length parametrisation).
    steps = np.hypot(np.diff(poses[:, 0]), np.diff(poses[:, 1]))
    assert np.all(steps <= ds * (1.0 + 1e-9))


def test_cc_turn_geometry_against_quadrature():
    for kappa, sigma in [(1.0, 1.0), (0.2, 0.05), (2.0, 40.0)]:
        g = CCTurnGeometry.from_limits(kappa, sigma)
        cx, cy = reference_center(kappa, sigma)
        assert g.center_x == pytest.approx(cx, abs=QUADRATURE_TOLERANCE)
        assert g.center_y == pytest.approx(cy, abs=QUADRATURE_TOLERANCE)
        assert g.outer_radius == pytest.approx(math.hypot(cx, cy), abs=QUADRATURE_TOLERANCE)
        assert g.mu == pytest.approx(math.atan2(cx, cy), abs=QUADRATURE_TOLERANCE)
        assert g.inner_radius == 1.0 / kappa
        assert g.min_deflection == pytest.approx(kappa**2 / sigma, rel=1e-15)


@settings(max_examples=60, deadline=None)
@given(
    deflection=st.one_of(st.floats(0.0, 2.0 * math.pi), st.floats(0.0, 1e-6)),
    direction=st.sampled_from([1, -1]),
    kappa=st.floats(0.1, 2.0),
    ratio=st.floats(0.01, 4.5),
    heading=angle,
)
def test_cc_turn_ends_on_outer_circle(deflection, direction, kappa, ratio, heading):
    """Every CC turn (full or elementary) starts and ends on the outer circle about the
    arc centre, the headings making the angle mu with its tangent."""
    check_turn_on_outer_circle(deflection, direction, kappa, kappa**2 / ratio, heading)


@settings(max_examples=30, deadline=None)
@given(
    fraction=st.floats(0.0, 1.0),
    direction=st.sampled_from([1, -1]),
    kappa=st.floats(0.1, 2.0),
    ratio=st.floats(ELEMENTARY_DEFLECTION_LIMIT + 0.01, 20.0),
    heading=angle,
)
def test_cc_turn_ends_on_outer_circle_for_large_ratios(fraction, direction, kappa, ratio, heading):
    """The same above the elementary limit, for the deflections that have a turn: below the
    limit (kept 0.05 away: there the pair's half length ``Omega . u / q`` grows without
    bound as ``q -> 0``) and from ``kappa^2 / sigma`` on (full turns)."""
    deflection = fraction * (ELEMENTARY_DEFLECTION_LIMIT - 0.05)
    check_turn_on_outer_circle(deflection, direction, kappa, kappa**2 / ratio, heading)
    check_turn_on_outer_circle(ratio + fraction, direction, kappa, kappa**2 / ratio, heading)


def check_turn_on_outer_circle(
    deflection: float, direction: int, kappa: float, sigma: float, heading: float
) -> None:
    start = Pose(3.0, -1.0, heading)
    turn = cc_turn(start, deflection, direction, kappa, sigma)
    g = CCTurnGeometry.from_limits(kappa, sigma)
    c, s = math.cos(heading), math.sin(heading)
    fx, fy = g.center_x, direction * g.center_y
    omega = (start.x + c * fx - s * fy, start.y + s * fx + c * fy)
    end = turn.end
    radius = math.hypot(end.x - omega[0], end.y - omega[1])
    assert radius == pytest.approx(g.outer_radius, abs=1e-9 * max(1.0, g.outer_radius))
    assert abs(wrap_angle(end.heading - heading - direction * deflection)) < 1e-9
    # Heading = tangent of the outer circle (direction of travel) minus d * mu.
    radial = math.atan2(end.y - omega[1], end.x - omega[0])
    tangent = radial + direction * math.pi / 2
    assert abs(wrap_angle(end.heading - (tangent - direction * g.mu))) < 1e-9
    check_cc_path(turn, start, end, kappa, sigma)
    if deflection >= g.min_deflection:
        assert [type(e) for e in turn.elements][0] is Clothoid
        peak = max(abs(e.curvature([0.0, e.length])).max() for e in turn.elements)
        assert peak == pytest.approx(kappa, rel=1e-12)
    elif deflection > 0.0:
        # Elementary path: two clothoids of equal length, peak curvature below kappa_max.
        assert len(turn.elements) == 2
        first, second = turn.elements
        assert first.length == pytest.approx(second.length, rel=1e-12)
        assert abs(first.kappa1) <= kappa * (1.0 + LIMIT_SLACK)
        assert abs(first.sharpness) <= sigma * (1.0 + LIMIT_SLACK)


def test_cc_turn_zero_deflection_is_a_straight():
    kappa, sigma = 0.5, 0.3
    turn = cc_turn(Pose(0.0, 0.0, 1.0), 0.0, 1, kappa, sigma)
    cx, _ = reference_center(kappa, sigma)
    assert len(turn.elements) == 1 and isinstance(turn.elements[0], Line)
    assert turn.length == pytest.approx(2.0 * cx, abs=QUADRATURE_TOLERANCE)


def test_cc_turn_small_deflection_is_elementary():
    kappa, sigma = 1.0, 1.0  # min deflection 1 rad
    turn = cc_turn(Pose(0.0, 0.0, 0.0), 0.5, -1, kappa, sigma)
    assert [type(e) for e in turn.elements] == [Clothoid, Clothoid]
    peak = abs(turn.elements[0].kappa1)
    assert 0.0 < peak < kappa
    # Its two clothoids turn by half the deflection each: sigma' l^2 / 2 = 0.25.
    first = turn.elements[0]
    assert abs(first.deflection) == pytest.approx(0.25, rel=1e-12)


@settings(max_examples=80, deadline=None)
@given(
    x0=coordinate,
    y0=coordinate,
    h0=angle,
    x1=coordinate,
    y1=coordinate,
    h1=angle,
    kappa=st.floats(0.05, 2.0),
    ratio=st.floats(0.01, 4.5),
)
def test_cc_path_properties(x0, y0, h0, x1, y1, h1, kappa, ratio):
    sigma = kappa**2 / ratio
    start, end = Pose(x0, y0, h0), Pose(x1, y1, h1)
    p = cc_path(start, end, kappa, sigma)
    check_cc_path(p, start, end, kappa, sigma)
    assert p.length >= math.hypot(x1 - x0, y1 - y0) - 1e-9
    lengths = cc_candidates(start, end, kappa, sigma)
    assert p.word in lengths
    assert p.length == pytest.approx(min(lengths.values()), rel=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    x1=st.floats(-20.0, 20.0),
    y1=st.floats(-20.0, 20.0),
    h1=angle,
    kappa=st.floats(0.1, 2.0),
    ratio=st.floats(0.01, 4.5),
)
def test_cc_path_not_shorter_than_dubins(x1, y1, h1, kappa, ratio):
    """A CC path has curvature <= kappa_max, so it is a competitor of the Dubins problem:
    it can never be shorter than the shortest Dubins path of radius 1 / kappa_max."""
    dubins = pytest.importorskip("planner.curves.dubins")
    start, end = Pose(0.0, 0.0, 0.0), Pose(x1, y1, h1)
    p = cc_path(start, end, kappa, kappa**2 / ratio)
    assert p.length >= dubins.shortest(start, end, 1.0 / kappa).length - 1e-9


def test_cc_u_turn_hand_computed():
    """U-turn (0,0,0) -> (0,20,pi): LSL with two quarter turns.  Straight between the
    contact points: |Omega1 Omega2| - 2 x_Omega = 20 - 2 y_Omega - 2 x_Omega."""
    kappa, sigma = 1.0, 1.0
    cx, cy = reference_center(kappa, sigma)
    turn = 2.0 * kappa / sigma + (math.pi / 2 - kappa**2 / sigma) / kappa
    expected = 2.0 * turn + (20.0 - 2.0 * cy - 2.0 * cx)
    start, end = Pose(0.0, 0.0, 0.0), Pose(0.0, 20.0, math.pi)
    p = cc_path(start, end, kappa, sigma)
    assert p.word == "LSL"
    assert p.length == pytest.approx(expected, abs=QUADRATURE_TOLERANCE)
    check_cc_path(p, start, end, kappa, sigma)


@pytest.mark.parametrize("sigma", [1e2, 1e4, 1e6])
def test_cc_path_tends_to_dubins_as_sharpness_grows(sigma):
    """Dubins U-turn value pi r + (20 - 2 r) with r = 1: each turn's clothoids add O(1/sigma)
    length (Lc = kappa / sigma each, minus what the arc and straight lose)."""
    start, end = Pose(0.0, 0.0, 0.0), Pose(0.0, 20.0, math.pi)
    p = cc_path(start, end, 1.0, sigma)
    dubins_length = math.pi + 18.0
    assert p.length >= dubins_length
    assert p.length - dubins_length < 3.0 / sigma


def test_cc_quarter_turn_tends_to_dubins():
    """(0,0,0) -> (10,10,pi/2) with r = 1: Dubins LSL turns on the circles about (0, 1) and
    (9, 10), left by pi/4 twice with the straight |(9, 9)| = 9 sqrt 2 between."""
    start, end = Pose(0.0, 0.0, 0.0), Pose(10.0, 10.0, math.pi / 2)
    p = cc_path(start, end, 1.0, 1e5)
    dubins_length = math.pi / 2 + 9.0 * math.sqrt(2.0)
    assert p.word == "LSL"
    assert p.length >= dubins_length
    assert p.length - dubins_length < 3.0 / 1e5


def test_cc_path_degenerate_words():
    # Goal straight ahead: a single line, whatever its length relative to the turns.
    p = cc_path(Pose(1.0, 1.0, math.pi / 4), Pose(1.0 + 0.3, 1.0 + 0.3, math.pi / 4), 1.0, 1.0)
    assert p.word == "S"
    assert p.length == pytest.approx(0.3 * math.sqrt(2.0), rel=1e-14)
    # Same pose: the empty path.
    q = cc_path(Pose(2.0, 3.0, 1.0), Pose(2.0, 3.0, 1.0), 1.0, 1.0)
    assert q.length == 0.0 and q.word == "S"
    # Goal at the end of one CC turn.
    start = Pose(0.5, -0.5, 0.2)
    turn = cc_turn(start, 2.5, -1, 0.8, 0.6)
    r = cc_path(start, turn.end, 0.8, 0.6)
    assert r.word == "R"
    assert r.length == pytest.approx(turn.length, rel=1e-12)


def test_cc_path_satisfies_protocol_and_round_trips():
    start, end = Pose(0.0, 0.0, 0.0), Pose(3.0, 7.0, -2.0)
    p = cc_path(start, end, 0.7, 0.4)
    assert isinstance(p, Path)
    d = p.to_dict()
    assert d["type"] == "cc_path"
    again = SEGMENT_TYPES["cc_path"](d)
    assert again == p
    s = np.linspace(0.0, p.length, 50)
    assert np.array_equal(again.poses(s), p.poses(s))
    assert again.word == p.word


@pytest.mark.parametrize(
    ("kappa", "sigma", "match"),
    [
        (0.0, 1.0, "kappa_max"),
        (-1.0, 1.0, "kappa_max"),
        (math.nan, 1.0, "kappa_max"),
        (math.inf, 1.0, "kappa_max"),
        (1.0, 0.0, "sharpness_max"),
        (1.0, -2.0, "sharpness_max"),
        (1.0, math.inf, "sharpness_max"),
        ("1", 1.0, "kappa_max"),
    ],
)
def test_cc_path_rejects_bad_limits(kappa, sigma, match):
    with pytest.raises(ValueError, match=match):
        cc_path(Pose(0.0, 0.0, 0.0), Pose(5.0, 5.0, 1.0), kappa, sigma)


def test_cc_path_rejects_non_poses_and_bad_turns():
    with pytest.raises(ValueError, match="start must be a Pose"):
        cc_path([0.0, 0.0, 0.0], Pose(5.0, 5.0, 1.0), 1.0, 1.0)
    with pytest.raises(ValueError, match="deflection"):
        cc_turn(Pose(0.0, 0.0, 0.0), -0.1, 1, 1.0, 1.0)
    with pytest.raises(ValueError, match="direction"):
        cc_turn(Pose(0.0, 0.0, 0.0), 0.1, 0, 1.0, 1.0)


def test_cc_path_constructor_checks_its_invariants():
    start = Pose(0.0, 0.0, 0.0)
    ramp = Clothoid(start, 0.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="zero curvature"):
        CCPath((ramp,), "L", 1.0, 1.0)
    down = Clothoid(ramp.end, 0.5, -0.25, 2.0)  # curvature jumps from 1 to 0.5
    with pytest.raises(ValueError, match="ends with curvature"):
        CCPath((ramp, down), "L", 1.0, 1.0)
    steep = Clothoid(start, 0.0, 2.0, 0.5)
    with pytest.raises(ValueError, match="sharpness_max"):
        CCPath((steep, Clothoid(steep.end, 1.0, -2.0, 0.5)), "L", 1.0, 1.0)
    with pytest.raises(ValueError, match="beyond kappa_max"):
        CCPath((ramp, Clothoid(ramp.end, 1.0, -1.0, 1.0)), "L", 0.5, 1.0)
    with pytest.raises(ValueError, match="segments"):
        CCPath((Line(start, 1.0), Line(Pose(5.0, 0.0, 0.0), 1.0)), "S", 1.0, 1.0)


# --------------------------------------------------------------------------------------
# Elementary paths, peak curvatures and the length bounds of CC paths
# --------------------------------------------------------------------------------------


#: Relative margin on the length bounds below: the bounds are closed forms or quadratures,
#: the lengths are exact to rounding (~1e-15), so 1e-9 only absorbs rounding.
BOUND_SLACK = 1e-9
#: The S-bend below may exceed its Dubins length by this factor: each turn's curvature ramps
#: up and down at the sharpness bound instead of jumping (~2.3% here).
S_BEND_FACTOR = 1.05


def chord_projection(deflection: float) -> float:
    """``q(delta) = int_0^1 cos(delta (tau^2 - 1) / 2) d tau`` by quadrature: the chord of two
    symmetric unit-length clothoids of total deflection ``delta`` on their mid heading."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IntegrationWarning)
        kw = {"epsabs": 1e-15, "epsrel": 1e-15, "limit": 200}
        return quad(lambda t: math.cos(0.5 * deflection * (t * t - 1.0)), 0.0, 1.0, **kw)[0]


def test_elementary_deflection_limit_is_where_the_chord_turns_back():
    """q'(limit) ~ -0.1, so a wrong digit at 1e-9 shows as a sign error of ~1e-10 >> the
    quadrature's 1e-15."""
    limit = ELEMENTARY_DEFLECTION_LIMIT
    assert chord_projection(limit - 1e-9) > 0.0 > chord_projection(limit + 1e-9)
    assert abs(chord_projection(limit)) < 1e-14


@settings(max_examples=80, deadline=None)
@given(ratio=st.floats(0.05, 20.0), fraction=st.floats(0.0, 1.0, exclude_min=True))
def test_elementary_paths_exist_exactly_below_the_limit(ratio, fraction):
    """Below the full-clothoid deflection ``kappa^2 / sigma``, a deflection has a turn iff
    it is below the limit; then the turn is no longer than the full turn it continues
    (``2 kappa / sigma``) and no shorter than the straight ``2 x_Omega`` of deflection 0 --
    the bounds behind :func:`cc_path_excess_bound`."""
    kappa, sigma = 1.0, 1.0 / ratio
    g = CCTurnGeometry.from_limits(kappa, sigma)
    deflection = fraction * min(ratio, 2.0 * math.pi)
    # Within LIMIT_TOLERANCE of the full-clothoid deflection the elementary turn is the full
    # turn itself, at the sharpness bound to rounding and so feasible: not "below" it.
    assume(0.0 < deflection < ratio * (1.0 - LIMIT_TOLERANCE))
    assume(abs(deflection - ELEMENTARY_DEFLECTION_LIMIT) > 1e-6)
    below = deflection < ELEMENTARY_DEFLECTION_LIMIT
    assert g.elementary(deflection).feasible == below
    if below:
        turn = cc_turn(Pose(0.0, 0.0, 0.0), deflection, 1, kappa, sigma)
        if ratio <= ELEMENTARY_DEFLECTION_LIMIT:
            cx, _ = reference_center(kappa, sigma)
            assert 2.0 * cx * (1.0 - BOUND_SLACK) <= turn.length
            assert turn.length <= 2.0 * kappa / sigma * (1.0 + BOUND_SLACK)
    else:
        with pytest.raises(ValueError, match="elementary path"):
            cc_turn(Pose(0.0, 0.0, 0.0), deflection, 1, kappa, sigma)


@pytest.mark.parametrize("ratio", [5.0, 6.5, 8.0, 12.0, 19.0])
@pytest.mark.parametrize("ulps", [0, 1, 2, 4, 16])
def test_a_deflection_within_rounding_of_the_full_clothoids_is_the_full_turn(ratio, ulps):
    """The band the property above leaves out: a deflection within rounding below the
    full-clothoid deflection ``kappa^2 / sigma`` (here above ELEMENTARY_DEFLECTION_LIMIT) is
    the full turn, at the sharpness bound to LIMIT_TOLERANCE, and feasible."""
    kappa, sigma = 1.0, 1.0 / ratio
    deflection = ratio * (1.0 - ulps * np.finfo(float).eps)
    turn = CCTurnGeometry.from_limits(kappa, sigma).elementary(deflection)
    assert turn.feasible
    assert turn.sharpness == pytest.approx(sigma, rel=LIMIT_TOLERANCE)


def test_cc_peak_curvatures():
    for kappa, sigma in [(1.0, 1.0), (0.08, 0.0064), (2.0, 0.2), (0.3, 10.0)]:
        peaks = cc_peak_curvatures(kappa, sigma)
        assert peaks[0] == kappa
        assert np.all(np.diff(peaks) < 0.0)
        # Some peak has a complete turn family (every deflection has a turn).
        assert np.min(peaks**2 / sigma) < ELEMENTARY_DEFLECTION_LIMIT
    with pytest.raises(ValueError, match="sharpness_max"):
        cc_peak_curvatures(1.0, 0.0)


def test_cc_s_bend_with_a_lower_peak():
    """(0,0,0) -> (3,1,0), kappa_max = sharpness_max = 1: the Dubins path is an LSR S-bend
    of ~3.175.  With turns of peak kappa_max the LSR / RSL tangent (~0.93) is shorter than
    the 2 x_Omega (~0.99) its turns take of it, so those words do not exist and the others
    loop (~9.5); turns of a lower peak make the S-bend.  A CC path is a competitor of the
    Dubins problem (curvature <= kappa_max), so it is at least as long as Dubins'."""
    start, end, kappa, sigma = Pose(0.0, 0.0, 0.0), Pose(3.0, 1.0, 0.0), 1.0, 1.0
    p = cc_path(start, end, kappa, sigma)
    check_cc_path(p, start, end, kappa, sigma)
    d = dubins.shortest(start, end, 1.0 / kappa).length
    assert d * (1.0 - BOUND_SLACK) <= p.length <= S_BEND_FACTOR * d
    assert p.word == "LSR"
    assert max(abs(e.curvature([0.0, e.length])).max() for e in p.elements) < kappa
    kappa_max_turns = _candidates(start, end, CCTurnGeometry.from_limits(kappa, sigma))
    assert min(c.length for c in kappa_max_turns) > 2.0 * p.length


#: The brief's case: no CC path is S-shaped, so its shortest path loops; the one found is
#: within this factor of the loop bound 2 pi / kappa + kappa / sigma (the bound counts only
#: the turning; the path also has to cover the 35-unit offset, and ~1.28 is what it takes).
LOOP_FACTOR = 1.3
#: ... while the bug report asked for a path within this factor of the Dubins length, which
#: no CC path reaches there.
BRIEF_DUBINS_FACTOR = 1.2


def no_loop_lower_bound(chord: float, offset_angle: float, sigma: float) -> float:
    """Length below which no CC path without a net loop joins two poses of equal heading
    ``offset_angle`` (>0) off their chord of length ``chord``, sharpness bound ``sigma``.

    In the chord's frame the heading ``b(s)`` starts and ends at ``b0 = offset_angle`` with
    ``b' = 0`` (zero curvature) and ``|b''| <= sigma``; ``int sin b = 0`` and
    ``int cos b = chord``.  (i) ``int b >= L b0 - sigma L^3 / 32``: ``int b - L b0`` is
    ``int u(r) (L - r)^2 / 2`` over ``u = b''`` with ``int u = int u (L - r) = 0``, i.e.
    ``int u g`` with ``g = (r - L/4)(r - 3L/4) / 2``, at least ``-sigma int |g| = -sigma
    L^3 / 32``.  (ii) ``|b - b0| <= sigma min(s, L - s)^2 / 2``, so ``|b| <= M = b0 +
    sigma L^2 / 8``.  (iii) On ``[-M, M]``, ``x <= sin x + lam (1 - cos x)`` with ``lam =
    max_(0, M] (x - sin x) / (1 - cos x)`` (for ``x <= 0`` as ``sin x >= x``), so ``int b
    <= lam (L - chord)``.  A length where (i) exceeds (iii) has no such path.  For
    ``L >= chord >= sqrt(32 b0 / (3 sigma))`` (i) decreases in ``L`` and (iii) increases, so
    every length up to the last one found infeasible is infeasible.
    """
    assert chord**2 >= 32.0 * offset_angle / (3.0 * sigma)
    xs = np.linspace(1e-3, 1.0, 2001)

    def infeasible(length: float) -> bool:
        m = offset_angle + sigma * length**2 / 8.0
        if m >= 2.0 * math.pi:
            return False
        x = xs * m
        ratio = (x - np.sin(x)) / (1.0 - np.cos(x))
        assert np.all(np.diff(ratio) > 0.0)  # increasing: the grid's last point is the max
        lam = ratio[-1]
        return length * offset_angle - sigma * length**3 / 32.0 > lam * (length - chord)

    length = chord
    while infeasible(length + 0.01):
        length += 0.01
    return length


def test_cc_brief_case_has_no_short_s_bend():
    """(6,5,90 deg) -> (23.99,35,90 deg), kappa 0.08, sigma 0.0064.  The Dubins path
    (radius 12.5) is an RSL S-bend of ~35.93, but no CC path comes near it: every CC path
    without a net loop is longer than :func:`no_loop_lower_bound` (~43.6 > 1.2 x 35.93),
    and one with a loop turns by 2 pi at curvature <= kappa after ramping up and down at
    sigma: length >= 2 pi / kappa + kappa / sigma ~ 91.0.  (A numerical optimal control
    search finds no loop-free path up to length 90 either.)  The path found loops."""
    start, end = Pose(6.0, 5.0, math.radians(90)), Pose(23.99, 35.0, math.radians(90))
    kappa, sigma = 0.08, 0.0064
    p = cc_path(start, end, kappa, sigma)
    check_cc_path(p, start, end, kappa, sigma)
    d = dubins.shortest(start, end, 1.0 / kappa).length
    chord = math.hypot(end.x - start.x, end.y - start.y)
    offset = start.heading - math.atan2(end.y - start.y, end.x - start.x)
    no_loop = no_loop_lower_bound(chord, offset, sigma)
    assert no_loop > BRIEF_DUBINS_FACTOR * d
    turning = sum(
        e.deflection if isinstance(e, Clothoid) else e.sweep if isinstance(e, Arc) else 0.0
        for e in p.elements
    )
    assert abs(abs(turning) - 2.0 * math.pi) < END_POSE_TOLERANCE
    loop = 2.0 * math.pi / kappa + kappa / sigma
    assert loop * (1.0 - BOUND_SLACK) <= p.length <= LOOP_FACTOR * loop


def cc_path_excess_bound(kappa: float, sigma: float) -> float:
    """``B`` such that every pose pair has a CC word of length ``<= |chord| + B`` with turns
    of peak ``kappa`` (``kappa^2 / sigma`` below the elementary limit, so every deflection
    in ``[0, 2 pi)`` has a turn, of length at most ``l = kappa / sigma + 2 pi / kappa``,
    the full turn's at 2 pi; see the elementary test for the turns below ``kappa^2 /
    sigma``).  With ``Omega_1`` / ``Omega_2`` the left centres of the start / end (each
    ``R`` from its pose): if ``|Omega_1 Omega_2| >= 2 x_Omega``, LSL exists with length
    ``<= 2 l + |Omega_1 Omega_2| - 2 x_Omega <= |chord| + 2 R - 2 x_Omega + 2 l``; else
    ``|Omega_1 Omega_2| < 4 R`` and LRL exists, of length ``<= 3 l``."""
    cx, cy = reference_center(kappa, sigma)
    turn = kappa / sigma + 2.0 * math.pi / kappa
    return max(2.0 * turn + 2.0 * math.hypot(cx, cy) - 2.0 * cx, 3.0 * turn)


#: End coordinates for the cc_path length bounds: as for ``coordinate``, nothing that the
#: test's scaling (down to a tenth of the radius) makes subnormal.
cc_offset = st.floats(-60.0, 60.0).filter(lambda v: v == 0.0 or abs(v) >= 1e-290)


@settings(max_examples=60, deadline=None)
@given(
    x1=cc_offset,
    y1=cc_offset,
    h0=angle,
    h1=angle,
    log_kappa=st.floats(-1.5, 0.5),
    ratio=st.floats(0.1, 20.0),
)
def test_cc_path_length_bounds_for_all_ratios(x1, y1, h0, h1, log_kappa, ratio):
    """For kappa^2 / sigma from 0.1 to 20, cc_path always succeeds and
    ``Dubins(1 / kappa) <= length <= |chord| + B`` (``<= Dubins(1 / kappa) + B``) with ``B``
    from :func:`cc_path_excess_bound` for the largest peak of :func:`cc_peak_curvatures`
    whose turns cover every deflection (``kappa_max`` itself up to the limit)."""
    kappa = 10.0**log_kappa
    sigma = kappa**2 / ratio
    scale = 1.0 / kappa
    start, end = Pose(0.0, 0.0, h0), Pose(x1 * scale / 10.0, y1 * scale / 10.0, h1)
    p = cc_path(start, end, kappa, sigma)
    check_cc_path(p, start, end, kappa, sigma)
    peaks = cc_peak_curvatures(kappa, sigma)
    complete = peaks[peaks**2 / sigma < ELEMENTARY_DEFLECTION_LIMIT]
    bound = cc_path_excess_bound(float(complete[0]), sigma)
    chord = math.hypot(end.x - start.x, end.y - start.y)
    d = dubins.shortest(start, end, 1.0 / kappa).length
    assert p.length >= d - BOUND_SLACK * max(1.0, scale)
    assert p.length <= (chord + bound) * (1.0 + BOUND_SLACK)


#: cc_words' lengths are the word table's sums; a CCPath's length is its elements' sum of
#: the same closed forms, so they agree to rounding.
WORD_LENGTH_RTOL = 1e-12
#: The plan's deflections come from atan2 of turn centres, the hand turning from element
#: curvatures times lengths: different roundings of the same angle.
TURNING_RTOL = 1e-9
TURNING_ATOL = 1e-12


@settings(max_examples=25, deadline=None)
@given(
    x1=coordinate,
    y1=coordinate,
    h1=angle,
    kappa=st.floats(0.05, 2.0),
    ratio=st.floats(0.01, 4.5),
)
def test_cc_words_and_cc_word_path_agree_with_the_built_paths(x1, y1, h1, kappa, ratio):
    sigma = kappa**2 / ratio
    start, end = Pose(0.0, 0.0, 0.3), Pose(x1, y1, h1)
    words = cc_words(start, end, CCTurnGeometry.from_limits(kappa, sigma))
    assert words  # ratio <= 4.5 < ELEMENTARY_DEFLECTION_LIMIT: the turns cover every deflection
    for w in words:
        p = cc_word_path(start, end, w.word, kappa, sigma)
        check_cc_path(p, start, end, kappa, sigma)
        assert p.word == w.word
        assert p.length == pytest.approx(w.length, rel=WORD_LENGTH_RTOL)
        # Total turning by hand: |curvature| integrated over each element (its curvature
        # is linear and keeps its sign), independent of the plan's deflections.
        turning = sum(
            abs(e.curvature_value) * e.length
            if isinstance(e, Arc)
            else 0.5 * abs(e.kappa0 + e.kappa1) * e.length
            if isinstance(e, Clothoid)
            else 0.0
            for e in p.elements
        )
        assert turning == pytest.approx(w.turning, rel=TURNING_RTOL, abs=TURNING_ATOL)
    order = [w.word for w in words]
    best = min(words, key=lambda w: (w.length, order.index(w.word)))
    assert cc_word_path(start, end, None, kappa, sigma).word == best.word
    with pytest.raises(ValueError, match="word must be one of"):
        cc_word_path(start, end, "SLS", kappa, sigma)


#: "Far apart": chord at least this many times the larger of the turn radius ``1 / kappa``
#: and the clothoid length ``kappa / sigma`` (the two scales of a CC turn).
DISTANT_FACTOR = 6.0
#: Turns a far-apart pair's shortest path has: Dubins' shortest is then a CSC word.
DISTANT_TURNS = 2


def distant_excess_bound(kappa: float, sigma: float) -> float:
    """How much longer than Dubins' shortest (radius ``1 / kappa``) the CC path of a
    far-apart pair may be: ``DISTANT_TURNS * (kappa / sigma + |Omega - C|)``.

    Take Dubins' CSC word and build it from CC turns of peak ``kappa`` (a competitor of
    cc_path's minimum).  A full CC turn of deflection ``delta`` is ``kappa / sigma +
    delta / kappa`` long against the arc's ``delta / kappa``; its centre ``Omega`` lies
    ``|Omega - C|`` from the Dubins circle's centre ``C = (0, 1 / kappa)`` (pose frame), so
    the straight between the turns' tangent circles is at most ``|Omega - C|`` longer per
    turn; far apart, the turns' deflections differ from Dubins' by ``O(|Omega - C| /
    chord)`` only.  Small deflections are elementary turns, no longer than the full turn
    they continue.  In random trials the excess stays below 1.35 of ``kappa / sigma +
    |Omega - C|`` for ratios ``kappa^2 / sigma`` from 0.1 to 10: the bound has margin.
    """
    cx, cy = reference_center(kappa, sigma)
    return DISTANT_TURNS * (kappa / sigma + math.hypot(cx, cy - 1.0 / kappa))


@settings(max_examples=80, deadline=None)
@given(
    h0=angle,
    h1=angle,
    bearing=angle,
    distance=st.floats(DISTANT_FACTOR, 40.0),
    log_kappa=st.floats(-1.5, 0.5),
    ratio=st.floats(0.05, 10.0),
)
def test_cc_path_of_distant_poses_is_close_to_dubins(h0, h1, bearing, distance, log_kappa, ratio):
    """Random far-apart pairs: a flyable CC path (continuous curvature, ``|kappa| <=
    kappa_max``, ``|dkappa/ds| <= sigma_max`` by sampling the elements, the end pose to
    1e-9), no shorter than Dubins' shortest (a lower bound: its curvature is bounded) and no
    longer than Dubins' plus :func:`distant_excess_bound`."""
    kappa = 10.0**log_kappa
    sigma = kappa**2 / ratio
    chord = distance * max(1.0 / kappa, kappa / sigma)
    start = Pose(1.0, -2.0, h0)
    end = Pose(1.0 + chord * math.cos(bearing), -2.0 + chord * math.sin(bearing), h1)
    p = cc_path(start, end, kappa, sigma)
    check_cc_path(p, start, end, kappa, sigma)
    d = dubins.shortest(start, end, 1.0 / kappa).length
    assert p.length >= d * (1.0 - BOUND_SLACK)
    assert p.length <= (d + distant_excess_bound(kappa, sigma)) * (1.0 + BOUND_SLACK)


def test_cc_path_many_poses_match_one_point_poses_bitwise():
    """Above the small-request size, samples on lines use the lines' constant Gauss sums:
    each must equal the one-point evaluation (the general Gauss branch) bit for bit."""
    rng = np.random.default_rng(11)
    for _ in range(30):
        p = cc_path(
            Pose(*rng.uniform(0.0, 200.0, 2), rng.uniform(-3.0, 3.0)),
            Pose(*rng.uniform(0.0, 200.0, 2), rng.uniform(-3.0, 3.0)),
            0.1,
            0.01,
        )
        s = np.linspace(0.0, p.length, 97)
        many = p.poses(s)
        one = np.array([p.poses(float(v))[0] for v in s])
        assert np.array_equal(many, one)


def test_cc_path_trusted_construction_passes_the_checked_constructor():
    """cc_path builds its elements without re-validating them; the checked constructors
    (CCPath, Chain joints, every element's own checks) must accept the same elements and
    give the same path, and each element's cached end must be its own recomputed end."""
    rng = np.random.default_rng(5)
    for _ in range(40):
        kappa = rng.uniform(0.05, 1.0)
        p = cc_path(
            Pose(*rng.uniform(0.0, 60.0, 2), rng.uniform(-3.0, 3.0)),
            Pose(*rng.uniform(0.0, 60.0, 2), rng.uniform(-3.0, 3.0)),
            kappa,
            kappa**2 / rng.uniform(0.1, 5.0),
        )
        rebuilt = CCPath.from_dict(p.to_dict())
        assert rebuilt == p
        assert rebuilt.length == p.length
        for e, f in zip(p.elements, rebuilt.elements, strict=True):
            assert e.end == f.end
            if isinstance(e, Clothoid):
                assert e._rate == f._rate
                assert e._gauss == f._gauss


#: Limits of the joint test: the scenarios' default (ratio kappa^2 / sigma = 1), ratio 4.5
#: (elementary turns up to their limit), near-Dubins turns (ratio 0.025) and ratio 20
#: (peaks with no full turn below a full circle).
JOINT_LIMITS = [(0.1, 0.01), (0.3, 0.02), (0.5, 10.0), (1.0, 0.05)]


def test_cc_path_joints_are_the_pieces_recomputed_one_by_one():
    """cc_path and cc_word_path compute the clothoid ends a word needs in one evaluation;
    rebuilding the path piece by piece with the checked constructors, each piece starting at
    the previous rebuilt piece's own end, must give every element's start bit for bit."""
    rng = np.random.default_rng(29)
    kinds = set()
    for i in range(240):
        kappa, sigma = JOINT_LIMITS[i % len(JOINT_LIMITS)]
        start = Pose(*rng.uniform(0.0, 8.0 / kappa, 2), rng.uniform(-3.0, 3.0))
        end = Pose(*rng.uniform(0.0, 8.0 / kappa, 2), rng.uniform(-3.0, 3.0))
        paths = [cc_path(start, end, kappa, sigma)]
        for word in ("LSR", "RLR", None):
            try:
                paths.append(cc_word_path(start, end, word, kappa * 0.7, sigma))
            except ValueError:
                pass
        for p in paths:
            q = p.start
            assert q == start
            for e in p.elements:
                assert e.start == q
                if isinstance(e, Clothoid):
                    f = Clothoid(q, e.kappa0, e.sharpness, e.length)
                    kinds.add("clothoid")
                elif isinstance(e, Arc):
                    f = Arc(q, e.curvature_value, e.length)
                    kinds.add("arc")
                else:
                    f = Line(q, e.length)
                    kinds.add("line")
                q = f.end
            assert p.end == q
    assert kinds == {"clothoid", "arc", "line"}


def test_turn_families_are_read_only():
    geo = CCTurnGeometry.from_limits(0.1, 0.01)
    with pytest.raises(ValueError):
        geo._family.center_x[0] = 0.0
    fam = _peak_family(0.1, 0.01)
    assert fam is _peak_family(0.1, 0.01)
    with pytest.raises(ValueError):
        fam.kappa[0] = 0.0


# --------------------------------------------------------------------------------------
# Batched shortest words
# --------------------------------------------------------------------------------------

#: Turn geometries of the batch tests: the scenarios' default (ratio kappa^2 / sigma = 1), a
#: near-Dubins one (ratio 0.025), ratios 3.3 and 4.5 (large elementary turns) and ratio 10,
#: above ELEMENTARY_DEFLECTION_LIMIT, where some pose pairs have no word at all.
BATCH_LIMITS = [(0.1, 0.01), (0.5, 10.0), (1.0, 0.3), (0.3, 0.02), (0.1, 0.001)]


def shortest_word_reference(start, end, geometry, word=None):
    """``(length, turning, WORDS index)`` of the shortest word of cc_words (ties to the
    earlier word), or only of ``word``; ``(inf, inf, -1)`` when there is none."""
    words = cc_words(Pose(*start), Pose(*end), geometry)
    if word is not None:
        words = tuple(w for w in words if w.word == word)
    if not words:
        return math.inf, math.inf, -1
    best = min(words, key=lambda w: (w.length, WORDS.index(w.word)))
    return best.length, best.turning, WORDS.index(best.word)


def batch_pose_pairs(rng, kappa, sigma, n_random):
    """Random pose pairs (headings up to +-8 pi) and the degenerate ones: the same pose,
    the same position with another heading, straight ahead and behind, the ends of left and
    right CC turns (zero, elementary, full and looping deflections, some nudged by 1e-13)."""
    scale = 4.0 / kappa
    starts = list(
        np.column_stack(
            [
                rng.uniform(-scale, scale, (n_random, 2)),
                rng.uniform(-8 * math.pi, 8 * math.pi, n_random),
            ]
        )
    )
    ends = list(
        np.column_stack(
            [
                rng.uniform(-scale, scale, (n_random, 2)),
                rng.uniform(-8 * math.pi, 8 * math.pi, n_random),
            ]
        )
    )
    for _ in range(12):
        p = np.array([*rng.uniform(-scale, scale, 2), rng.uniform(-math.pi, math.pi)])
        d = rng.uniform(0.01, 2.0) * scale
        ahead = p + [d * math.cos(p[2]), d * math.sin(p[2]), 0.0]
        behind = p - [d * math.cos(p[2]), d * math.sin(p[2]), 0.0]
        turned = p + [0.0, 0.0, rng.uniform(-math.pi, math.pi)]
        full_turn = p + [0.0, 0.0, 2.0 * math.pi]
        for q in (p, ahead, behind, turned, full_turn):
            starts.append(p)
            ends.append(q)
    geo = CCTurnGeometry.from_limits(kappa, sigma)
    deflections = [0.0, 0.3 * geo.min_deflection, geo.min_deflection, 2.5, math.pi, 5.0, 6.2]
    for deflection in deflections:
        for direction in (1, -1):
            p = np.array([*rng.uniform(-scale, scale, 2), rng.uniform(-math.pi, math.pi)])
            try:
                end = cc_turn(Pose(*p), deflection, direction, kappa, sigma).end.to_array()
            except ValueError:
                continue  # no CC turn of that deflection (large ratio)
            for nudge in (0.0, 1e-13, -1e-13):
                starts.append(p)
                ends.append(end + nudge)
    return np.array(starts), np.array(ends)


def test_cc_lengths_and_turning_matches_cc_words_bitwise():
    """Every pair's length, turning and word equal those of the scalar cc_words' shortest
    word exactly, and the samples reach every outcome: no word, S, L, R and the rest."""
    rng = np.random.default_rng(20240501)
    seen = set()
    for kappa, sigma in BATCH_LIMITS:
        geo = CCTurnGeometry.from_limits(kappa, sigma)
        starts, ends = batch_pose_pairs(rng, kappa, sigma, 250)
        got = cc_lengths_and_turning(starts, ends, geo)
        assert got.length.shape == got.turning.shape == got.word_index.shape == (len(starts),)
        assert got.word_index.dtype.kind == "i"
        for i, (a, b) in enumerate(zip(starts, ends, strict=True)):
            ref = shortest_word_reference(a, b, geo)
            assert (got.length[i], got.turning[i], got.word_index[i]) == ref, (kappa, sigma, a, b)
            seen.add(ref[2])
        # A geometry built by hand (as the heuristics do) is used as given.
        moved = CCTurnGeometry(*(v * (1.0 + 1e-9) for v in dataclasses.astuple(geo)))
        got = cc_lengths_and_turning(starts[:40], ends[:40], moved)
        refs = [
            shortest_word_reference(a, b, moved)
            for a, b in zip(starts[:40], ends[:40], strict=True)
        ]
        assert list(zip(got.length, got.turning, got.word_index, strict=True)) == refs
    assert seen == set(range(-1, len(WORDS)))


@pytest.mark.parametrize("word", WORDS)
def test_cc_lengths_and_turning_of_one_word(word):
    rng = np.random.default_rng(7)
    kappa, sigma = 0.3, 0.02
    geo = CCTurnGeometry.from_limits(kappa, sigma)
    starts, ends = batch_pose_pairs(rng, kappa, sigma, 60)
    got = cc_lengths_and_turning(starts, ends, geo, word=word)
    for i, (a, b) in enumerate(zip(starts, ends, strict=True)):
        ref = shortest_word_reference(a, b, geo, word)
        assert (got.length[i], got.turning[i], got.word_index[i]) == ref


def test_cc_lengths_and_turning_at_per_pair_peaks_matches_cc_words_bitwise():
    """A peak curvature per pair: each pair as cc_words with that peak's from_limits
    geometry, bit for bit; one number for every pair is the single-geometry batch."""
    rng = np.random.default_rng(99)
    seen = set()
    for kappa, sigma in BATCH_LIMITS:
        starts, ends = batch_pose_pairs(rng, kappa, sigma, 150)
        n = len(starts)
        peaks = kappa / rng.uniform(0.5, 3.0, n)
        got = cc_lengths_and_turning_at(starts, ends, peaks, sigma)
        for i, (a, b) in enumerate(zip(starts, ends, strict=True)):
            ref = shortest_word_reference(a, b, CCTurnGeometry.from_limits(peaks[i], sigma))
            assert (got.length[i], got.turning[i], got.word_index[i]) == ref
            seen.add(ref[2])
        one = cc_lengths_and_turning_at(starts, ends, kappa, sigma, word="LSR")
        same = cc_lengths_and_turning(
            starts, ends, CCTurnGeometry.from_limits(kappa, sigma), word="LSR"
        )
        for field_name in ("length", "turning", "word_index"):
            assert np.array_equal(getattr(one, field_name), getattr(same, field_name))
    assert {-1, 0, 3, 7, 8} <= seen
    assert peaks.flags.writeable  # the caller's array is not frozen by the family


def test_cc_lengths_and_turning_at_per_pair_words_match_cc_words_bitwise():
    """A word per pair (a name or None, mixed): each pair as cc_words' shortest of its own
    word with its peak's from_limits geometry, bit for bit, and as the batch of that one
    word; the random words reach pairs where the asked word does not exist."""
    rng = np.random.default_rng(2024)
    choices = [None, *WORDS]
    missing = 0
    for kappa, sigma in BATCH_LIMITS:
        starts, ends = batch_pose_pairs(rng, kappa, sigma, 80)
        n = len(starts)
        peaks = kappa / rng.uniform(0.5, 3.0, n)
        words = [choices[j] for j in rng.integers(0, len(choices), n)]
        got = cc_lengths_and_turning_at(starts, ends, peaks, sigma, word=tuple(words))
        for i, (a, b) in enumerate(zip(starts, ends, strict=True)):
            geo = CCTurnGeometry.from_limits(peaks[i], sigma)
            ref = shortest_word_reference(a, b, geo, words[i])
            assert (got.length[i], got.turning[i], got.word_index[i]) == ref
            missing += ref[2] == -1 and words[i] is not None
        for w in choices:
            rows = [i for i in range(n) if words[i] == w]
            alone = cc_lengths_and_turning_at(starts[rows], ends[rows], peaks[rows], sigma, word=w)
            for field_name in ("length", "turning", "word_index"):
                assert np.array_equal(getattr(alone, field_name), getattr(got, field_name)[rows])
    assert missing > 0


def test_cc_lengths_and_turning_at_rejects_bad_per_pair_words():
    s, e = np.zeros((2, 3)), np.ones((2, 3))
    with pytest.raises(ValueError, match="a sequence of 2, got 3"):
        cc_lengths_and_turning_at(s, e, 0.1, 0.01, word=["LSL", None, "RSR"])
    with pytest.raises(ValueError, match="word must be one of"):
        cc_lengths_and_turning_at(s, e, 0.1, 0.01, word=["LSL", "lsl"])
    with pytest.raises(ValueError, match="word must be one of"):
        cc_lengths_and_turning_at(s, e, 0.1, 0.01, word=[3, None])


def test_cc_lengths_and_turning_results_are_read_only_and_empty_batches_work():
    geo = CCTurnGeometry.from_limits(0.1, 0.01)
    got = cc_lengths_and_turning([[0.0, 0.0, 0.0]], [[30.0, 5.0, 1.0]], geo)
    for arr in (got.length, got.turning, got.word_index):
        with pytest.raises(ValueError):
            arr[0] = 0
    for out in (
        cc_lengths_and_turning(np.zeros((0, 3)), np.zeros((0, 3)), geo),
        cc_lengths_and_turning_at(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), 0.01),
    ):
        assert out.length.shape == out.turning.shape == out.word_index.shape == (0,)


@pytest.mark.parametrize(
    ("starts", "ends", "match"),
    [
        (np.zeros((2, 2)), np.zeros((2, 2)), "starts must have shape"),
        (np.zeros(3), np.zeros(3), "starts must have shape"),
        (np.zeros((2, 3)), np.zeros((3, 3)), "same shape"),
        (np.zeros((2, 3)), np.zeros((2, 4)), "ends must have shape"),
        ([[0.0, math.nan, 0.0]], [[1.0, 0.0, 0.0]], "starts must be finite"),
        ([[0.0, 0.0, 0.0]], [[math.inf, 0.0, 0.0]], "ends must be finite"),
        ("abc", [[1.0, 0.0, 0.0]], "starts must be numeric"),
        ([[0.0, 0.0, 0.0]], [["x", 0.0, 0.0]], "ends must be numeric"),
    ],
)
def test_cc_lengths_and_turning_rejects_bad_poses(starts, ends, match):
    geo = CCTurnGeometry.from_limits(0.1, 0.01)
    with pytest.raises(ValueError, match=match):
        cc_lengths_and_turning(starts, ends, geo)
    with pytest.raises(ValueError, match=match):
        cc_lengths_and_turning_at(starts, ends, 0.1, 0.01)


def test_cc_lengths_and_turning_rejects_bad_geometry_word_and_peaks():
    s, e = np.zeros((2, 3)), np.ones((2, 3))
    with pytest.raises(ValueError, match="geometry must be a CCTurnGeometry"):
        cc_lengths_and_turning(s, e, (0.1, 0.01))
    geo = CCTurnGeometry.from_limits(0.1, 0.01)
    for word in ("SLS", "lsl", 3):
        with pytest.raises(ValueError, match="word must be one of"):
            cc_lengths_and_turning(s, e, geo, word=word)
        with pytest.raises(ValueError, match="word must be one of"):
            cc_lengths_and_turning_at(s, e, 0.1, 0.01, word=word)
    for kappa, match in [
        (0.0, "kappa must be finite and > 0"),
        (-0.1, "kappa must be finite and > 0"),
        (math.nan, "kappa must be a finite number"),
        (True, "kappa must be a finite number"),
        ([0.1, 0.0], "kappa must be finite and > 0 for every pair"),
        ([0.1, math.inf], "kappa must be finite and > 0 for every pair"),
        ([0.1, 0.1, 0.1], r"kappa must be a number or have shape \(2,\)"),
        ("abc", "kappa must be a number or numbers"),
    ]:
        with pytest.raises(ValueError, match=match):
            cc_lengths_and_turning_at(s, e, kappa, 0.01)
    for sharpness in (0.0, -1.0, math.inf, "x"):
        with pytest.raises(ValueError, match="sharpness must be"):
            cc_lengths_and_turning_at(s, e, 0.1, sharpness)


# --------------------------------------------------------------------------------------
# The scalar one-peak word table and the memoised turn families
# --------------------------------------------------------------------------------------

#: The fields of the one-peak table, compared with the numpy table's column per peak.
ONE_TABLE_FIELDS = ("lengths", "deflections", "sharpness", "half_length", "straights")


def assert_one_table_is_the_column(one, table, k):
    """Every number of the scalar table equals the numpy table's peak ``k`` bit for bit
    (NaN nowhere: every entry is a length, an angle, a parameter or inf)."""
    for name in ONE_TABLE_FIELDS:
        column = getattr(table, name)[:, k]
        got = np.array(getattr(one, name))
        assert got.shape == column.shape
        assert np.array_equal(got.view(np.int64), column.view(np.int64)), name  # signs of 0
    assert one.far_side == tuple(table.far_side[:, k].tolist())


def test_one_peak_table_matches_the_peak_table_bitwise():
    """cc_words' scalar table (math and a few numpy calls) against the numpy table of all
    peaks, column by column: the same numbers to the last bit, for every peak of
    cc_peak_curvatures, the degenerate goals of the batch tests and hand-built geometries."""
    rng = np.random.default_rng(20240611)
    for kappa, sigma in BATCH_LIMITS:
        fam = _peak_family(kappa, sigma)
        starts, ends = batch_pose_pairs(rng, kappa, sigma, 60)
        moved = CCTurnGeometry(*(v * (1.0 + 1e-9) for v in dataclasses.astuple(fam.geometry(0))))
        for a, b in zip(starts, ends, strict=True):
            start, end = Pose(*a), Pose(*b)
            table = _word_table(start, end, fam)
            for k, geo in enumerate(fam._geometries):
                assert_one_table_is_the_column(_word_table_one(start, end, geo._one), table, k)
            assert_one_table_is_the_column(
                _word_table_one(start, end, moved._one), _word_table(start, end, moved._family), 0
            )


def test_turn_families_are_shared_between_equal_geometries():
    """Equal geometries (built apart, as the heuristics do per call) share one family, which
    is the geometry's own; a zero field (0.0 equals -0.0) keeps its own family."""
    geo = CCTurnGeometry.from_limits(0.2, 0.05)
    values = dataclasses.astuple(geo)
    first, second = CCTurnGeometry(*values)._family, CCTurnGeometry(*values)._family
    assert first is second
    fresh = _TurnFamily.of(geo)
    for f in dataclasses.fields(fresh):
        assert np.array_equal(getattr(first, f.name), getattr(fresh, f.name))
    signed = [CCTurnGeometry(*values[:3], z, *values[4:])._family for z in (0.0, -0.0)]
    assert math.copysign(1.0, signed[0].center_x[0]) == 1.0
    assert math.copysign(1.0, signed[1].center_x[0]) == -1.0


#: cc_path's scan and the word table compute the same formulas in different orders (and
#: math's against numpy's arctangents): their lengths and straights agree to a few ulps of
#: the larger of the path's length and the poses' coordinates (the table works from the
#: absolute coordinates, the scan from ``end - start`` only), far inside this times that
#: scale; deflections and the elementary paths' relative numbers to this times that scale
#: over the path's (an absolute error in the centres, seen from turns of the path's size).
SCAN_AGREEMENT = 1e-12
#: Two table entries this close (relative to the same scale) are a tie that rounding may
#: break either way: there the scan may pick the other one (the table's own TIE_TOLERANCE
#: is 1e-12, so a flipped tie is one whose margin sits within rounding of that threshold).
SCAN_TIE = 1e-11
#: Offsets of the far-from-origin scan test: there the table's rounding (relative to the
#: coordinates) is ~1e6 times the path's own, the case the coordinate scale is for.
FAR_OFFSETS = (1e3, 1e6)
#: The limits of the scan test: the scenarios' ratios (1 and ~2.2), near-Dubins turns,
#: elementary turns up to their limit, and ratio 20 (no full turn below a full circle).
SCAN_LIMITS = [(0.1, 0.01), (0.25, 0.0625), (0.02, 0.01), (0.5, 10.0), (1.0, 0.3), (1.0, 0.05)]


def table_entries(table):
    """``(length, WORDS index, peak, side)`` of every existing word of a word table, the CCC
    words on the side the table keeps."""
    out = []
    n_words, n_peaks = table.lengths.shape
    for w in range(n_words):
        for k in range(n_peaks):
            v = float(table.lengths[w, k])
            if math.isfinite(v):
                side = int(table.far_side[w - 7, k]) if w >= 7 else 0
                out.append((v, w, k, side))
    return out


def assert_plan_is_the_tables(got, table, start, end):
    """The scan's plan against the table's best: the same word, peak and numbers unless the
    table has another entry tied with its best to within rounding of the tie threshold.
    Lengths are compared on the scale of the path and the coordinates (see
    :data:`SCAN_AGREEMENT`), angles and relative numbers on that scale over the path's."""
    want = table.best()
    assert (got is None) == (want is None)
    if want is None:
        return None
    reach = max(abs(start.x), abs(start.y), abs(end.x), abs(end.y))
    scale = max(1.0, want.length, reach)
    spread = scale / max(1.0, want.length)
    assert abs(got.length - want.length) <= SCAN_AGREEMENT * scale
    if (got.word, got.peak) != (want.word, want.peak):
        # A tie: the scan's choice is an entry of the table within SCAN_TIE of the best.
        shortest = min(e[0] for e in table_entries(table))
        mine = table.lengths[WORDS.index(got.word), got.peak]
        assert abs(mine - got.length) <= SCAN_AGREEMENT * scale
        assert mine <= shortest + SCAN_TIE * scale
        return "tie"
    assert len(got.deflections) == len(want.deflections)
    for a, b in zip(got.deflections, want.deflections, strict=True):
        assert abs(wrap_angle(a - b)) <= SCAN_AGREEMENT * spread
    assert abs(got.straight - want.straight) <= SCAN_AGREEMENT * scale
    for a, b in zip(got.elementary or (), want.elementary or (), strict=True):
        assert (a is None) == (b is None)
        if a is not None:
            assert a.sharpness == pytest.approx(b.sharpness, rel=SCAN_AGREEMENT * spread)
            assert a.half_length == pytest.approx(b.half_length, rel=SCAN_AGREEMENT * spread)
    return got.word


def test_cc_path_scan_matches_the_word_table():
    """cc_path's scan (lower bounds first, elementary paths only where they can win) against
    the full word table of every peak, on random and degenerate pose pairs of several
    limits: the same shortest word at the same peak with the same numbers to rounding,
    except at ties; and cc_path builds that plan."""
    rng = np.random.default_rng(20240613)
    seen = set()
    for kappa, sigma in SCAN_LIMITS:
        fam = _peak_family(kappa, sigma)
        starts, ends = batch_pose_pairs(rng, kappa, sigma, 400)
        # Close pairs too (CCC words, elementary turns, lower peaks).
        near = rng.uniform(-1.5 / kappa, 1.5 / kappa, (150, 2))
        close = np.column_stack([starts[:150, :2] + near, rng.uniform(-4.0, 4.0, 150)])
        starts = np.concatenate([starts, starts[:150]])
        ends = np.concatenate([ends, close])
        for a, b in zip(starts, ends, strict=True):
            start, end = Pose(*a), Pose(*b)
            table = _word_table(start, end, fam)
            got = _shortest_cc_plan(start, end, fam)
            kind = assert_plan_is_the_tables(got, table, start, end)
            seen.add(kind)
            if got is not None and got.peak > 0:
                seen.add("lower peak")
            if got is not None and any(e is not None for e in got.elementary):
                seen.add("elementary")
    assert {"S", "L", "R", "LSL", "LSR", "RSL", "RSR", "RLR", "LRL"} <= seen
    assert {"lower peak", "elementary"} <= seen


def test_cc_path_scan_far_from_the_origin():
    """Far from the origin the scan still is the plan of the pose pair moved to the origin
    (it reads the poses only through ``end - start`` and the headings: bit for bit), while
    the word table there rounds relative to the coordinates: on generic pairs the two agree
    to :data:`SCAN_AGREEMENT` of the coordinates' scale, not of the path's."""
    rng = np.random.default_rng(20240614)
    n_random = 150
    worst = 0.0  # the largest length difference relative to the path's own scale
    for kappa, sigma in SCAN_LIMITS:
        fam = _peak_family(kappa, sigma)
        starts, ends = batch_pose_pairs(rng, kappa, sigma, n_random)
        for i, (a, b) in enumerate(zip(starts, ends, strict=True)):
            for magnitude in FAR_OFFSETS:
                off = rng.uniform(-1.0, 1.0, 2) * magnitude
                start = Pose(a[0] + off[0], a[1] + off[1], a[2])
                end = Pose(b[0] + off[0], b[1] + off[1], b[2])
                got = _shortest_cc_plan(start, end, fam)
                moved = Pose(0.0, 0.0, start.heading)
                there = Pose(end.x - start.x, end.y - start.y, end.heading)
                assert got == _shortest_cc_plan(moved, there, fam)
                if i >= n_random:
                    # The degenerate pairs sit on the table's tolerance tests, which its
                    # coordinate rounding may flip there (another word altogether).
                    continue
                table = _word_table(start, end, fam)
                assert_plan_is_the_tables(got, table, start, end)
                if got is not None:
                    diff = abs(got.length - table.best().length) / max(1.0, got.length)
                    worst = max(worst, diff)
    # Not vacuous, and why the coordinates' scale: relative to the path alone the table
    # differs by more than SCAN_AGREEMENT (~1e-10 at 1e6).
    assert worst > SCAN_AGREEMENT


def test_cc_path_scan_bounds_never_exceed_the_turns():
    """The scan's lower bounds on a turn that is not full, ``2 sqrt(d / sigma)`` and the
    chord ``2 R sin(mu + d / 2)`` (less the scan's slack), against the turn lengths of
    the family (elementary paths and zero deflections) on a dense grid of deflections below
    the full turn's; and the chord against the distance between the ends of the built turn
    (an independent evaluation of the clothoids)."""
    for kappa, sigma in SCAN_LIMITS:
        fam = _peak_family(kappa, sigma)
        scan = fam._scan
        for k in range(fam.kappa.size):
            dmin = float(fam.min_deflection[k])
            # Deflections are taken in [0, 2 pi).
            top = min(dmin, np.nextafter(2.0 * math.pi, 0.0))
            d = np.concatenate([np.linspace(0.0, top, 400)[:-1], [np.nextafter(top, 0.0)]])
            col = np.zeros((d.size, fam.kappa.size))
            col[:, k] = d
            length = fam.turns(col)[0][:, k]
            peak = scan.peaks[k]
            sqrt_bound = np.sqrt(d) * scan.elementary_floor
            chord_bound = peak[14] * np.sin(peak[15] + 0.5 * d)
            finite = np.isfinite(length)
            assert finite[0]  # the zero deflection's straight
            assert np.all(sqrt_bound[finite] <= length[finite])
            assert np.all(chord_bound[finite] <= length[finite])
            geo = fam.geometry(k)
            for dd in d[finite][:: max(1, finite.sum() // 12)]:
                turn = cc_turn(Pose(0.0, 0.0, 0.0), float(dd), 1, geo.kappa_max, sigma)
                chord = math.hypot(turn.end.x, turn.end.y)
                # |2 Omega . u|: the bound is its signed value.
                want = abs(2.0 * geo.outer_radius * math.sin(geo.mu + 0.5 * dd))
                assert chord == pytest.approx(want, rel=1e-9, abs=1e-12)
                assert chord <= turn.length * (1.0 + 1e-12)


def test_cc_path_builds_the_scans_plan():
    """cc_path returns the scan's word and length (the elements' lengths summed) and ends
    at the goal, on random pairs whose shortest words include lower peaks and CCC words."""
    rng = np.random.default_rng(4)
    for kappa, sigma in SCAN_LIMITS:
        fam = _peak_family(kappa, sigma)
        for _ in range(60):
            start = Pose(*rng.uniform(0.0, 6.0 / kappa, 2), rng.uniform(-3.0, 3.0))
            end = Pose(*rng.uniform(0.0, 6.0 / kappa, 2), rng.uniform(-3.0, 3.0))
            plan = _shortest_cc_plan(start, end, fam)
            p = cc_path(start, end, kappa, sigma)
            assert p.word == plan.word
            assert p.length == pytest.approx(plan.length, rel=SCAN_AGREEMENT)
            scale = max(1.0, 1.0 / kappa, math.hypot(end.x - start.x, end.y - start.y))
            dist, dh = pose_error(p.end, end)
            assert dist < END_POSE_TOLERANCE * scale
            assert dh < END_POSE_TOLERANCE
