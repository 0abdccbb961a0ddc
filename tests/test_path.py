"""Line, Arc and Chain against hand geometry and numerical integration."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.curves.path import (
    Arc,
    Chain,
    Line,
    Path,
    flatten,
    sample_uniform,
    segment_from_dict,
)
from planner.geometry import Pose, wrap_angle

#: Closed forms against quadrature of the heading: Gauss-Legendre with
#: :data:`QUADRATURE_NODES` nodes reaches ~1e-13 on these integrands (at most one period of
#: cos/sin), so 1e-10 leaves room without hiding a wrong formula.
QUADRATURE_TOLERANCE = 1e-10

#: Nodes of the fixed Gauss-Legendre rule: exact for polynomials of degree 127, far beyond
#: what one period of cos/sin needs for 1e-13.  (A fixed rule rather than adaptive ``quad``,
#: which warns of round-off when a full turn makes the integral cancel to zero.)
QUADRATURE_NODES = 64


def integrate_constant_curvature(start: Pose, curvature: float, s: float) -> tuple[float, float]:
    """Position after arc length ``s`` by quadrature of (cos theta, sin theta)."""
    nodes, weights = np.polynomial.legendre.leggauss(QUADRATURE_NODES)
    u = 0.5 * s * (nodes + 1.0)
    theta = start.heading + curvature * u
    x = 0.5 * s * float(np.dot(weights, np.cos(theta)))
    y = 0.5 * s * float(np.dot(weights, np.sin(theta)))
    return start.x + x, start.y + y


def test_line_end_and_poses():
    line = Line(Pose(1.0, 2.0, math.pi / 3), 4.0)
    assert line.end.x == pytest.approx(1.0 + 2.0)
    assert line.end.y == pytest.approx(2.0 + 4.0 * math.sin(math.pi / 3))
    p = line.poses([0.0, 2.0])
    assert np.allclose(p[1], [2.0, 2.0 + math.sqrt(3.0), math.pi / 3])
    assert np.all(line.curvature([0.0, 1.0, 4.0]) == 0.0)


def test_quarter_turn_left_hand_geometry():
    arc = Arc(Pose(0.0, 0.0, 0.0), 0.5, math.pi)  # radius 2, quarter turn
    assert np.allclose(arc.center, [0.0, 2.0])
    end = arc.end
    assert (end.x, end.y) == pytest.approx((2.0, 2.0), abs=1e-15)
    assert end.heading == pytest.approx(math.pi / 2)
    assert arc.radius == 2.0 and arc.direction == 1
    assert arc.sweep == pytest.approx(math.pi / 2)


def test_right_turn_centre_on_the_right():
    arc = Arc(Pose(0.0, 0.0, math.pi / 2), -1.0, math.pi / 2)
    assert np.allclose(arc.center, [1.0, 0.0])
    assert arc.end.x == pytest.approx(1.0) and arc.end.y == pytest.approx(1.0)
    assert arc.end.heading == pytest.approx(0.0, abs=1e-15)


@settings(max_examples=60, deadline=None)
@given(
    x=st.floats(-50, 50),
    y=st.floats(-50, 50),
    h=st.floats(-math.pi, math.pi),
    k=st.floats(0.01, 3.0),
    sign=st.sampled_from([-1.0, 1.0]),
    frac=st.floats(0.0, 1.0),
)
def test_arc_matches_quadrature(x, y, h, k, sign, frac):
    start = Pose(x, y, h)
    length = frac * 2.0 * math.pi / k
    arc = Arc(start, sign * k, length)
    px, py = integrate_constant_curvature(start, sign * k, length)
    end = arc.poses([length])[0]
    assert end[0] == pytest.approx(px, abs=QUADRATURE_TOLERANCE)
    assert end[1] == pytest.approx(py, abs=QUADRATURE_TOLERANCE)
    assert abs(wrap_angle(end[2] - (h + sign * k * length))) < 1e-12


def test_chain_is_a_path_and_locates_segments():
    a = Line(Pose(0.0, 0.0, 0.0), 3.0)
    b = Arc(a.end, 1.0, math.pi / 2)
    c = Line(b.end, 2.0)
    chain = Chain([a, b, c])
    assert isinstance(chain, Path)
    assert chain.length == pytest.approx(5.0 + math.pi / 2)
    idx, local = chain.locate([0.0, 3.0 + 0.1, chain.length])
    assert list(idx) == [0, 1, 2]
    assert local == pytest.approx([0.0, 0.1, 2.0])
    assert np.allclose(chain.poses([chain.length])[0], c.end.to_list())
    kappa = chain.curvature([1.0, 3.5, 6.0])
    assert list(kappa) == [0.0, 1.0, 0.0]
    assert flatten(chain) == [a, b, c]


def test_chain_rejects_gap_with_index():
    a = Line(Pose(0.0, 0.0, 0.0), 1.0)
    b = Line(Pose(1.0, 1e-6, 0.0), 1.0)
    with pytest.raises(ValueError, match=r"segments\[0\].*segments\[1\]"):
        Chain([a, b])
    c = Line(Pose(1.0, 0.0, 0.1), 1.0)
    with pytest.raises(ValueError, match="heading"):
        Chain([a, c])
    with pytest.raises(ValueError, match="at least one"):
        Chain([])


def test_out_of_range_arc_length_is_an_error_not_a_clamp():
    line = Line(Pose(0.0, 0.0, 0.0), 1.0)
    with pytest.raises(ValueError, match="within"):
        line.poses([1.5])
    with pytest.raises(ValueError, match="within"):
        line.poses([-0.1])
    with pytest.raises(ValueError, match="finite"):
        line.poses([math.nan])


def test_invalid_primitives():
    with pytest.raises(ValueError, match="Line.length"):
        Line(Pose(0, 0, 0), -1.0)
    with pytest.raises(ValueError, match="Arc.curvature_value"):
        Arc(Pose(0, 0, 0), 0.0, 1.0)
    with pytest.raises(ValueError, match="Pose.x"):
        Pose(math.inf, 0.0, 0.0)


def test_sample_uniform_spacing():
    line = Line(Pose(0, 0, 0), 10.0)
    s = sample_uniform(line, 0.3)
    assert s[0] == 0.0 and s[-1] == 10.0
    assert np.max(np.diff(s)) <= 0.3 + 1e-15
    with pytest.raises(ValueError, match="spacing"):
        sample_uniform(line, 0.0)


def test_round_trip_through_dict():
    a = Line(Pose(0.0, 0.0, 0.3), 2.0)
    b = Arc(a.end, -0.25, 1.5)
    chain = Chain([a, b])
    again = segment_from_dict(chain.to_dict())
    assert isinstance(again, Chain)
    s = np.linspace(0.0, chain.length, 17)
    assert np.array_equal(again.poses(s), chain.poses(s))
    with pytest.raises(ValueError, match="unknown segment type 'spline'"):
        segment_from_dict({"type": "spline"})


@pytest.mark.parametrize(("length", "spacing"), [(3.0, 0.05), (10.0, 0.1), (1.0, 1.0 / 3.0)])
def test_sample_uniform_never_exceeds_spacing_by_rounding(length, spacing):
    s = sample_uniform(Line(Pose(0, 0, 0), length), spacing)
    assert np.max(np.diff(s)) <= spacing


def test_zero_length_segments_own_no_arc_length():
    start = Pose(0.0, 0.0, 0.0)
    empty_arc = Arc(start, 1.0, 0.0)
    line = Line(start, 2.0)
    chain = Chain([empty_arc, line, Arc(line.end, -1.0, 0.0)])
    idx, local = chain.locate([0.0, 1.0, 2.0])
    assert list(idx) == [1, 1, 1]
    assert list(local) == [0.0, 1.0, 2.0]
    assert np.all(chain.curvature([0.0, 2.0]) == 0.0)


def test_arc_end_is_its_last_pose() -> None:
    # end is computed with math, poses with numpy: the same closed form, to rounding.
    rng = np.random.default_rng(3)
    for _ in range(500):
        start = Pose(*rng.uniform(-100, 100, 2), float(rng.uniform(-4, 4)))
        arc = Arc(
            start, float(rng.choice([-1, 1]) * rng.uniform(1e-3, 2.0)), float(rng.uniform(0, 60))
        )
        last = arc.poses([arc.length])[0]
        end = arc.end
        scale = 1.0 + abs(start.x) + abs(start.y) + 1.0 / abs(arc.curvature_value)
        assert abs(end.x - last[0]) <= 1e-14 * scale
        assert abs(end.y - last[1]) <= 1e-14 * scale
        assert end.heading == pytest.approx(float(last[2]), abs=1e-14)


#: The flat table subtracts a piece's offset once where the nesting subtracts two: local arc
#: lengths differ by an ulp of s (~1e-14 on these 100-long chains), and so do the poses.
FLAT_ROUNDING = 1e-12


def test_chain_of_lines_and_arcs_poses_match_the_nested_evaluation() -> None:
    # The vectorised evaluation of a chain of Dubins paths (lines and arcs, some of length
    # zero) gives the poses of each piece's own poses(), evaluated through the nesting, to
    # rounding: at random points, at every joint and at both ends.
    from planner.curves import dubins

    rng = np.random.default_rng(5)
    for _ in range(40):
        poses = [Pose(*rng.uniform(-30, 30, 2), float(rng.uniform(-3, 3))) for _ in range(4)]
        pairs = zip(poses[:-1], poses[1:], strict=True)
        legs = [dubins.shortest(a, b, float(rng.uniform(1, 6))) for a, b in pairs]
        chain = Chain(legs)
        joints = [0.0]
        for leg in legs:
            joints += list(joints[-1] + np.cumsum(leg.lengths))
        s = np.concatenate([rng.uniform(0, chain.length, 200), joints, [chain.length]])
        s = np.clip(s, 0.0, chain.length)
        fast = chain.poses(s)
        nested = chain._gather(s, "poses", 3)
        scale = 1.0 + np.abs(nested[:, :2]).max()
        assert np.max(np.abs(fast[:, :2] - nested[:, :2])) <= FLAT_ROUNDING * scale
        dh = np.abs(np.angle(np.exp(1j * (fast[:, 2] - nested[:, 2]))))
        assert np.max(dh) <= FLAT_ROUNDING
    assert chain._line_arc_table is not None
