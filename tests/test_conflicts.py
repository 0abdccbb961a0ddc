"""Conflict detection for the heuristics: obstacle hits (X1, X2) and inter-UAV hits in time.

References are independent of the code under test: hand-computed chords of lines and
circles, :func:`planner.geometry.segment_circle_crossings` and
:func:`planner.geometry.arc_circle_crossings` (closed forms of the geometry layer), and
hand-computed meeting times of straight flights.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.curves.path import Arc, Chain, Line
from planner.geometry import Circle, Polygon, Pose, arc_circle_crossings, segment_circle_crossings
from planner.heuristics.conflicts import ObstacleHit, obstacle_hits, separation_hits

#: Entry and exit points are located by the verifier's root finder to ~1e-10 relative to
#: the path's scale (BOUNDARY_XTOL); the reference values are closed forms.
BOUNDARY_TOL = 1e-8
#: Deepest points and depths are refined to ~1e-13 (ROOT_XTOL): the value of a minimum is
#: exact to rounding.
DEPTH_TOL = 1e-9


def test_line_through_circle_hand_computed():
    # Line y = 0 from x = 0 to 40; circle (20, 1), R = 2, r = 1 -> inflated radius 3:
    # the chord is x = 20 +- sqrt(9 - 1), the deepest point (20, 0) at depth 3 - 1 = 2.
    path = Line(Pose(0.0, 0.0, 0.0), 40.0)
    (hit,) = obstacle_hits(path, [Circle((20.0, 1.0), 2.0)], 1.0)
    half = math.sqrt(8.0)
    assert hit.obstacle_index == 0
    assert hit.circle.center == (20.0, 1.0) and hit.circle.radius == 3.0
    assert hit.entry_s == pytest.approx(20.0 - half, abs=BOUNDARY_TOL)
    assert hit.exit_s == pytest.approx(20.0 + half, abs=BOUNDARY_TOL)
    np.testing.assert_allclose(hit.entry_point, [20.0 - half, 0.0], atol=BOUNDARY_TOL)
    np.testing.assert_allclose(hit.exit_point, [20.0 + half, 0.0], atol=BOUNDARY_TOL)
    assert hit.deepest_s == pytest.approx(20.0, abs=1e-6)
    assert hit.depth == pytest.approx(2.0, abs=DEPTH_TOL)
    np.testing.assert_allclose(hit.deepest_point, [20.0, 0.0], atol=1e-6)
    assert not hit.starts_inside and not hit.ends_inside


def test_hits_sorted_along_the_path_with_their_indices():
    path = Line(Pose(0.0, 0.0, 0.0), 60.0)
    far, near = Circle((40.0, 0.0), 2.0), Circle((10.0, 0.5), 2.0)
    hits = obstacle_hits(path, [far, near], 0.5)
    assert [h.obstacle_index for h in hits] == [1, 0]
    assert hits[0].entry_s < hits[1].entry_s
    assert hits[0].obstacle is near and hits[1].obstacle is far


def test_tangency_and_clear_paths_are_not_hits():
    # y = 4 is tangent to the inflated circle of radius 3 + 1 about (20, 0).
    assert obstacle_hits(Line(Pose(10.0, 4.0, 0.0), 20.0), [Circle((20.0, 0.0), 3.0)], 1.0) == ()
    assert obstacle_hits(Line(Pose(10.0, 6.0, 0.0), 20.0), [Circle((20.0, 0.0), 3.0)], 1.0) == ()
    assert obstacle_hits(Line(Pose(10.0, 6.0, 0.0), 20.0), [], 1.0) == ()


def test_path_starting_and_ending_inside():
    circle = Circle((20.0, 0.0), 3.0)
    (hit,) = obstacle_hits(Line(Pose(19.0, 0.0, 0.0), 10.0), [circle], 1.0)
    assert hit.entry_s == 0.0 and hit.starts_inside and not hit.ends_inside
    np.testing.assert_allclose(hit.entry_point, [19.0, 0.0])
    np.testing.assert_allclose(hit.exit_point, [24.0, 0.0], atol=BOUNDARY_TOL)
    (hit,) = obstacle_hits(Line(Pose(10.0, 0.0, 0.0), 12.0), [circle], 1.0)
    assert hit.exit_s == pytest.approx(12.0) and hit.ends_inside and not hit.starts_inside
    np.testing.assert_allclose(hit.exit_point, [22.0, 0.0], atol=1e-12)


def test_polygon_uses_its_safety_circle_inflated():
    poly = Polygon(((18.0, -1.0), (22.0, -1.0), (22.0, 1.0), (18.0, 1.0)))
    sc = poly.safety_circle
    (hit,) = obstacle_hits(Line(Pose(0.0, 0.0, 0.0), 40.0), [poly], 0.5)
    assert hit.circle.center == sc.center
    assert hit.circle.radius == pytest.approx(sc.radius + 0.5, rel=1e-15)
    assert hit.obstacle is poly


def test_arc_path_matches_the_geometry_closed_form():
    # A left arc of radius 10 from the origin (centre (0, 10)) through a circle.
    arc = Arc(Pose(0.0, 0.0, 0.0), 0.1, 15.0)
    circle = Circle((7.0, 2.0), 2.5)
    (hit,) = obstacle_hits(arc, [circle], 0.5)
    ref = arc_circle_crossings((0.0, 10.0), 10.0, -math.pi / 2, 1.5, Circle((7.0, 2.0), 3.0))
    assert ref.hits
    assert hit.entry_s == pytest.approx(ref.entry_parameter, abs=BOUNDARY_TOL)
    assert hit.exit_s == pytest.approx(ref.exit_parameter, abs=BOUNDARY_TOL)
    np.testing.assert_allclose(hit.entry_point, ref.entry_point, atol=BOUNDARY_TOL)
    np.testing.assert_allclose(hit.exit_point, ref.exit_point, atol=BOUNDARY_TOL)


def test_hit_spanning_a_joint_of_a_chain():
    chain = Chain([Line(Pose(0.0, 0.0, 0.0), 20.0), Line(Pose(20.0, 0.0, 0.0), 20.0)])
    (hit,) = obstacle_hits(chain, [Circle((20.0, 0.0), 2.0)], 1.0)
    assert hit.entry_s == pytest.approx(17.0, abs=BOUNDARY_TOL)
    assert hit.exit_s == pytest.approx(23.0, abs=BOUNDARY_TOL)


@settings(max_examples=40, deadline=None)
@given(
    heading=st.floats(-math.pi, math.pi),
    offset=st.floats(-3.5, 3.5),
    along=st.floats(8.0, 12.0),
    radius=st.floats(0.5, 2.5),
)
def test_segment_hits_agree_with_segment_circle_crossings(heading, offset, along, radius):
    start = Pose(1.0, -2.0, heading)
    u = np.array([math.cos(heading), math.sin(heading)])
    n = np.array([-u[1], u[0]])
    centre = start.position + along * u + offset * n
    path = Line(start, 20.0)
    r = 0.5
    hits = obstacle_hits(path, [Circle(tuple(centre), radius)], r)
    end = start.position + 20.0 * u
    ref = segment_circle_crossings(start.position, end, Circle(tuple(centre), radius + r))
    depth = radius + r - abs(offset)
    if depth > 1e-6:
        (hit,) = hits
        assert ref.hits
        assert hit.entry_s == pytest.approx(ref.entry_parameter, abs=BOUNDARY_TOL)
        assert hit.exit_s == pytest.approx(ref.exit_parameter, abs=BOUNDARY_TOL)
        for p in (hit.entry_point, hit.exit_point):
            assert math.hypot(*(p - centre)) == pytest.approx(radius + r, abs=BOUNDARY_TOL)
        assert hit.depth == pytest.approx(depth, abs=DEPTH_TOL)
    elif depth < -1e-6:
        assert hits == ()


def test_obstacle_hit_is_frozen():
    (hit,) = obstacle_hits(Line(Pose(0.0, 0.0, 0.0), 40.0), [Circle((20.0, 0.0), 3.0)], 1.0)
    assert isinstance(hit, ObstacleHit)
    with pytest.raises(AttributeError):
        hit.depth = 0.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        hit.entry_point[0] = 1.0


def test_bad_safety_radius_is_rejected():
    with pytest.raises(ValueError, match="safety_radius"):
        obstacle_hits(Line(Pose(0.0, 0.0, 0.0), 40.0), [Circle((20.0, 0.0), 3.0)], 0.0)


# ------------------------------------------------------------------------- separation


def _straight(x, y, heading, length):
    return Line(Pose(x, y, heading), length)


def test_two_uavs_crossing_at_the_same_moment():
    # Both reach the origin at t = 10; their distance is sqrt(2) |t - 10|, so the safety
    # circles (radius 1 each) overlap while sqrt(2) |t - 10| < 2.
    paths = {"A": _straight(-10.0, 0.0, 0.0, 20.0), "B": _straight(0.0, -10.0, math.pi / 2, 20.0)}
    speeds = {"A": 1.0, "B": 1.0}
    radii = {"A": 1.0, "B": 1.0}
    (hit,) = separation_hits(paths, speeds, radii)
    assert hit.uavs == ("A", "B")
    assert hit.t_start == pytest.approx(10.0 - math.sqrt(2.0), abs=BOUNDARY_TOL)
    assert hit.t_end == pytest.approx(10.0 + math.sqrt(2.0), abs=BOUNDARY_TOL)
    assert hit.t == pytest.approx(10.0, abs=1e-6)
    assert hit.depth == pytest.approx(2.0, abs=DEPTH_TOL)
    assert hit.s == pytest.approx((10.0, 10.0), abs=1e-6)
    np.testing.assert_allclose(hit.points, [[0.0, 0.0], [0.0, 0.0]], atol=1e-6)


def test_two_uavs_crossing_at_different_moments_are_no_hit():
    # A passes the origin at t = 10, B at t = 20; the closest approach, at t = 15, is
    # sqrt(5^2 + 5^2) > 2.
    paths = {"A": _straight(-10.0, 0.0, 0.0, 20.0), "B": _straight(0.0, -20.0, math.pi / 2, 30.0)}
    assert separation_hits(paths, {"A": 1.0, "B": 1.0}, {"A": 1.0, "B": 1.0}) == ()


def test_separation_hits_sorted_by_start_over_all_pairs():
    # C crosses A's line at t = 5 (early), B crosses it at t = 10.
    paths = {
        "A": _straight(-10.0, 0.0, 0.0, 20.0),
        "B": _straight(0.0, -10.0, math.pi / 2, 20.0),
        "C": _straight(-5.0, 5.0, -math.pi / 2, 20.0),
    }
    ones = dict.fromkeys(paths, 1.0)
    hits = separation_hits(paths, ones, ones)
    assert [h.uavs for h in hits] == [("A", "C"), ("A", "B")]
    assert hits[0].t == pytest.approx(5.0, abs=1e-6)
    assert hits[0].t_start <= hits[1].t_start


def test_separation_hits_need_every_speed_and_radius():
    paths = {"A": _straight(0.0, 0.0, 0.0, 5.0), "B": _straight(0.0, 5.0, 0.0, 5.0)}
    with pytest.raises(ValueError, match="speeds"):
        separation_hits(paths, {"A": 1.0}, {"A": 1.0, "B": 1.0})
    with pytest.raises(ValueError, match="safety_radii"):
        separation_hits(paths, {"A": 1.0, "B": 1.0}, {"B": 1.0})


def test_pair_screen_never_drops_a_pair_that_comes_within_reach() -> None:
    # Random Dubins paths near each other: whenever the screen says "apart", a dense
    # sampling (spacing ~1/100 of the screen's) must prove them apart by more than the reach.
    from scipy.spatial import cKDTree

    from planner.curves import dubins
    from planner.heuristics.conflicts import SCREEN_SPACING_FRACTION, _apart, _Samples

    rng = np.random.default_rng(11)
    screened = 0
    for _ in range(80):
        a = dubins.shortest(
            Pose(*rng.uniform(0, 20, 2), rng.uniform(-3, 3)),
            Pose(*rng.uniform(0, 20, 2), rng.uniform(-3, 3)),
            2.0,
        )
        b = dubins.shortest(
            Pose(*rng.uniform(0, 20, 2), rng.uniform(-3, 3)),
            Pose(*rng.uniform(0, 20, 2), rng.uniform(-3, 3)),
            2.0,
        )
        ra, rb = rng.uniform(0.2, 2.0, 2)
        reach = ra + rb
        apart = _apart(
            _Samples.of(a, SCREEN_SPACING_FRACTION * ra),
            _Samples.of(b, SCREEN_SPACING_FRACTION * rb),
            reach,
        )
        n = 4000
        pa = a.poses(np.linspace(0.0, a.length, n))[:, :2]
        pb = b.poses(np.linspace(0.0, b.length, n))[:, :2]
        dense = float(np.min(cKDTree(pa).query(pb, k=1)[0]))
        # A lower bound on the true distance, from the dense samples' own spacing.
        lower = dense - 0.5 * (a.length + b.length) / (n - 1)
        if apart:
            screened += 1
            assert lower > reach
    assert screened >= 10  # the screen does drop pairs


def _random_path(rng: np.random.Generator, k: int) -> Any:
    """A Dubins, clothoid or PH leg (by ``k % 3``) between random poses in a 30 x 30 field."""
    from planner.curves import clothoid, dubins, ph

    a = Pose(*rng.uniform(0, 30, 2), float(rng.uniform(-3, 3)))
    b = Pose(*rng.uniform(0, 30, 2), float(rng.uniform(-3, 3)))
    if k % 3 == 0:
        return dubins.shortest(a, b, 3.0)
    if k % 3 == 1:
        return clothoid.cc_path(a, b, 0.3, 0.09)
    return ph.quintic_hermite(a, b)


def test_obstacle_hits_after_the_screen_are_the_verifiers() -> None:
    # The screen only drops obstacles it proves clear: the hits are those the verifier finds
    # with every obstacle, same indices and same entry and exit, on lines/arcs, clothoids and
    # PH quintics near many circles.
    from planner.safety import obstacle_conflicts

    rng = np.random.default_rng(21)
    checked = hits_seen = 0
    for k in range(45):
        path = _random_path(rng, k)
        obstacles = [
            Circle(tuple(rng.uniform(-5, 35, 2)), float(rng.uniform(0.5, 4))) for _ in range(12)
        ]
        r = float(rng.uniform(0.2, 1.5))
        got = obstacle_hits(path, obstacles, r)
        want = obstacle_conflicts(path, obstacles, r)
        assert sorted((h.obstacle_index, h.entry_s, h.exit_s) for h in got) == sorted(
            (c.obstacle_index, c.start, c.end) for c in want
        )
        checked += 1
        hits_seen += len(got)
    assert checked == 45 and hits_seen >= 10


def test_time_screen_never_drops_a_pair_that_comes_within_reach_at_equal_times() -> None:
    # Random Dubins, clothoid and PH paths flown at random speeds: whenever the equal-time
    # screen says "apart", a dense time sampling (step ~1/100 of the screen's) must prove the
    # UAVs apart by more than the reach for every t up to the first arrival; and it drops
    # pairs whose paths cross (at different times), which the spatial screen cannot.
    from planner.heuristics.conflicts import _apart, _apart_in_time, _Samples

    rng = np.random.default_rng(12)
    screened = crossing = 0
    for k in range(240):
        a, b = _random_path(rng, k), _random_path(rng, k // 3)
        va, vb = rng.uniform(0.5, 2.0, 2)
        reach = float(rng.uniform(0.4, 3.0))
        sa, sb = _Samples.of(a, 0.25 * reach), _Samples.of(b, 0.25 * reach)
        if not _apart_in_time(sa, va, sb, vb, reach):
            continue
        screened += 1
        horizon = min(a.length / va, b.length / vb)
        n = 20000
        t = np.linspace(0.0, horizon, n)
        pa, pb = a.poses(np.minimum(va * t, a.length)), b.poses(np.minimum(vb * t, b.length))
        dense = float(np.min(np.hypot(*(pa[:, :2] - pb[:, :2]).T)))
        assert dense - 0.5 * (va + vb) * horizon / (n - 1) > reach
        crossing += not _apart(sa, sb, reach)
    assert screened >= 40
    assert crossing >= 5


#: Sample points and the path's own poses at their arc lengths agree to this (the PH
#: quintic's poses invert its arc length by Newton's method to ~1e-13 of the parameter).
SAMPLE_POSITION_TOL = 1e-9
#: Sample arc lengths, interval ends and spacings are sums of piece lengths and grid steps:
#: they agree with the path's to rounding of such sums.
SAMPLE_LENGTH_RTOL = 1e-12


@pytest.mark.parametrize("chain", [False, True])
def test_samples_are_points_of_the_path_at_their_arc_lengths_and_cover_it(chain: bool) -> None:
    # Every family (lines, arcs, clothoids, PH quintics, chains of them): a sample is the
    # path's pose at its arc length; consecutive samples of one piece are at most the
    # spacing apart in arc length, and every point of the path is within half the spacing
    # of a sample (dense arc-length check); the intervals tile [0, length].
    from scipy.spatial import cKDTree

    from planner.heuristics.conflicts import _Samples

    rng = np.random.default_rng(14)
    for k in range(24):
        path = _random_path(rng, k)
        if chain:
            # A second leg (another family) from the first's end to a random pose.
            path = Chain([path, _leg_from(path.end, _random_path(rng, k + 1), k + 1)])
        spacing = float(rng.uniform(0.1, 1.5))
        smp = _Samples.of(path, spacing)
        assert smp.spacing <= spacing * (1.0 + SAMPLE_LENGTH_RTOL)
        np.testing.assert_allclose(
            smp.points, path.poses(smp.s)[:, :2], rtol=0.0, atol=SAMPLE_POSITION_TOL
        )
        lo, hi, mid, half = smp.intervals
        assert lo[0] == 0.0 and hi[-1] == pytest.approx(path.length, rel=SAMPLE_LENGTH_RTOL)
        np.testing.assert_allclose(lo[1:], hi[:-1], rtol=0.0, atol=SAMPLE_LENGTH_RTOL * path.length)
        assert np.all(hi >= lo) and np.all(2.0 * half <= smp.spacing * (1.0 + SAMPLE_LENGTH_RTOL))
        n = 20000
        dense = path.poses(np.linspace(0.0, path.length, n))[:, :2]
        far = cKDTree(smp.points).query(dense, k=1)[0].max()
        assert far <= 0.5 * smp.spacing + 0.5 * path.length / (n - 1)
        # Every dense point is within its interval's half length of that chord's midpoint.
        s = np.linspace(0.0, path.length, n)
        i = np.minimum(np.searchsorted(lo, s, side="right") - 1, lo.size - 1)
        gap = np.hypot(*(dense - mid[i]).T) - half[i]
        assert gap.max() <= 0.5 * path.length / (n - 1) + SAMPLE_POSITION_TOL


def _leg_from(start: Pose, like: Any, k: int) -> Any:
    """A leg of the family of ``like`` from ``start`` to ``like``'s end."""
    from planner.curves import clothoid, dubins, ph

    if k % 3 == 0:
        return dubins.shortest(start, like.end, 3.0)
    if k % 3 == 1:
        return clothoid.cc_path(start, like.end, 0.3, 0.09)
    return ph.quintic_hermite(start, like.end)


def _all_pairs_bits(paths, speeds, radii) -> list[tuple]:
    """The verifier's conflicts of every pair, in separation_hits' order, as bit patterns."""
    from planner.safety import conflict_intervals

    ids = list(paths)
    out = []
    for i, a in enumerate(ids):
        for b in ids[i + 1 :]:
            for c in conflict_intervals(
                paths[a], speeds[a], radii[a], paths[b], speeds[b], radii[b]
            ):
                vals = (c.t_start, c.t_end, c.t, c.depth, c.s_a, c.s_b)
                pts = (*c.point_a.tolist(), *c.point_b.tolist())
                out.append(((a, b), *(float(v).hex() for v in (*vals, *pts))))
    return sorted(out, key=lambda row: float.fromhex(row[1]))


def _hits_bits(hits) -> list[tuple]:
    return [
        (
            h.uavs,
            *(float(v).hex() for v in (h.t_start, h.t_end, h.t, h.depth, *h.s)),
            *(float(v).hex() for v in h.points.ravel().tolist()),
        )
        for h in hits
    ]


def test_separation_hits_are_the_verifiers_for_every_pair_bit_for_bit() -> None:
    # Fleets of three or four UAVs on Dubins, clothoid and PH paths in a small field, at
    # random speeds, with safety radii that make some pairs overlap deeply and others
    # graze within and just beyond the tolerance band: the screened hits are exactly the
    # verifier's conflicts of every pair (a screen never drops a pair the verifier finds).
    from planner.safety import SEPARATION_TOLERANCE, separation

    rng = np.random.default_rng(15)
    seen = grazing = 0
    for k in range(30):
        ids = [f"U{j}" for j in range(3 + k % 2)]
        paths = {u: _random_path(rng, k + j) for j, u in enumerate(ids)}
        speeds = {u: float(rng.uniform(0.5, 2.0)) for u in ids}
        radii = {u: float(rng.uniform(0.2, 1.5)) for u in ids}
        a, b = ids[0], ids[1]
        gap = separation(paths[a], speeds[a], radii[a], paths[b], speeds[b], radii[b]).distance
        trials = [dict(radii)]
        if gap > 0.0:
            tol = SEPARATION_TOLERANCE * max(1.0, radii[a] + radii[b] + gap)
            for m in (0.0, 0.999, 1.001, 3.0):
                trials.append({**radii, b: radii[b] + gap + m * tol})
        for rr in trials:
            got = _hits_bits(separation_hits(paths, speeds, rr))
            want = _all_pairs_bits(paths, speeds, rr)
            assert sorted(got) == sorted(want)
            starts = [float.fromhex(row[1]) for row in got]
            assert starts == sorted(starts)
            seen += len(got)
            grazing += rr is not trials[0] and rr[b] > radii[b] + gap + tol
    assert seen >= 20 and grazing >= 10


def test_meets_obstacle_agrees_with_the_verifier_near_the_threshold() -> None:
    # meets_obstacle answers "does obstacle_hits find a hit" from the screen where it is
    # certain: on Dubins, clothoid and PH paths, for random circles and for circles built
    # to overlap the path by 0 to 4 times the verifier's tolerance (the band where the
    # screen must defer to the verifier), it agrees with the verifier every time.
    from planner.heuristics.conflicts import meets_obstacle
    from planner.safety import CLEARANCE_TOLERANCE, clearances, obstacle_conflicts

    rng = np.random.default_rng(22)
    agree = hits = 0
    for k in range(30):
        path = _random_path(rng, k)
        r = float(rng.uniform(0.2, 1.5))
        obstacles = [
            Circle(tuple(rng.uniform(-5, 35, 2)), float(rng.uniform(0.5, 4))) for _ in range(6)
        ]
        for ob in list(obstacles):
            gap = clearances(path, [ob], r)[0].distance
            if gap > 0.0:
                for m in (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 4.0):
                    tol = CLEARANCE_TOLERANCE * max(1.0, ob.radius + gap + r)
                    obstacles.append(Circle(ob.center, ob.radius + gap + m * tol))
        for ob in obstacles:
            want = bool(obstacle_conflicts(path, [ob], r))
            assert meets_obstacle(path, [ob], r) == want
            agree += 1
            hits += want
        assert meets_obstacle(path, obstacles, r) == bool(obstacle_conflicts(path, obstacles, r))
    assert agree >= 300 and hits >= 50


def test_pair_screen_on_ph_paths_is_rigorous() -> None:
    # PH quintics are sampled in their own parameter: every point of the path is within
    # half the reported spacing of a sample (dense arc-length check), and whenever the
    # screen says "apart" a dense sampling proves the paths apart by more than the reach.
    from scipy.spatial import cKDTree

    from planner.curves import ph
    from planner.curves.path import Chain
    from planner.heuristics.conflicts import _apart, _Samples

    rng = np.random.default_rng(13)
    screened = 0
    for _ in range(40):
        paths = []
        for _ in range(2):
            poses = [Pose(*rng.uniform(0, 50, 2), float(rng.uniform(-3, 3))) for _ in range(3)]
            legs = [ph.quintic_hermite(a, b) for a, b in zip(poses[:-1], poses[1:], strict=True)]
            paths.append(Chain(legs))
        a, b = paths
        ra, rb = rng.uniform(0.2, 2.0, 2)
        sa, sb = _Samples.of(a, 0.5 * ra), _Samples.of(b, 0.5 * rb)
        n = 6000
        pa = a.poses(np.linspace(0.0, a.length, n))[:, :2]
        pb = b.poses(np.linspace(0.0, b.length, n))[:, :2]
        assert sa.spacing <= 0.5 * ra * (1 + 1e-12)
        gap_a = cKDTree(sa.points).query(pa, k=1)[0].max()
        assert gap_a <= 0.5 * sa.spacing + 0.5 * a.length / (n - 1)
        if _apart(sa, sb, ra + rb):
            screened += 1
            dense = float(np.min(cKDTree(pa).query(pb, k=1)[0]))
            assert dense - 0.5 * (a.length + b.length) / (n - 1) > ra + rb
    assert screened >= 10


@pytest.mark.parametrize("bad", ["fast", True, -1.0, math.nan])
def test_separation_hits_name_a_bad_speed_even_for_crossing_paths(bad: Any) -> None:
    # Two paths that cross (the spatial screen cannot drop them): the equal-time screen
    # leaves a bad speed to the verifier, which names it.
    paths = {"A": _straight(0.0, 0.0, 0.0, 10.0), "B": _straight(5.0, -5.0, math.pi / 2, 10.0)}
    with pytest.raises(ValueError, match="speed_b"):
        separation_hits(paths, {"A": 1.0, "B": bad}, {"A": 0.5, "B": 0.5})
