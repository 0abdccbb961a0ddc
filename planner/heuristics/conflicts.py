"""Conflict detection shared by every heuristic: obstacle hits and inter-UAV hits in time.

A UAV's safety circle (radius ``r``) meets an obstacle's safety circle (centre ``c``, radius
``R``) exactly when the UAV's position is within ``R + r`` of ``c``, so every heuristic works
with that *inflated circle* ``Circle(c, R + r)``: the path's entry point X1 and exit point X2
on it are where the intermediate-waypoint algorithm of DESIGN.md starts.

Detection is the verifier's own arithmetic (:func:`planner.safety.obstacle_conflicts`,
:func:`planner.safety.conflict_intervals`): a heuristic finds exactly the conflicts that
:func:`planner.safety.verify` would report, with the same tolerances (a tangency, a
penetration shallower than :data:`planner.safety.CLEARANCE_TOLERANCE`, is not a hit).  The
functions here only reshape those results into the values the heuristics need: entry and
exit points, arc lengths, the inflated circle, and for pairs of UAVs their positions at the
deepest moment.  Pairs whose paths are apart in space by more than their safety radii (a
rigorous bound from samples, :func:`_apart`), or at equal times (:func:`_apart_in_time`),
cannot meet and are not asked.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from planner.curves.path import Path
from planner.curves.ph import PHQuintic
from planner.geometry import Circle
from planner.safety import CLEARANCE_TOLERANCE, conflict_intervals, obstacle_conflicts

_EMPTY2 = np.zeros((0, 2))

#: Paths are sampled for the pair screens of :func:`separation_hits` at this fraction of
#: the UAV's safety radius: a pair is screened out when its samples keep more than the
#: radii plus the sampling error apart (anywhere, or at equal times: then each UAV is
#: within half a sample interval of that interval's chord midpoint), which the spacing
#: keeps small next to the radii.
SCREEN_SPACING_FRACTION = 0.5
#: :func:`meets_obstacle` takes a screened overlap deeper than this many times the
#: verifier's tolerance as a hit without asking the verifier: the screen's distance is that
#: of a point of the path, and the two computations differ by rounding, far below the
#: tolerance's one part in a billion.
HIT_CERTAINTY = 2.0


def _nan2() -> np.ndarray:
    return np.full(2, np.nan)


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class ObstacleHit:
    """One contiguous stretch of a path whose safety circle overlaps an obstacle's.

    Attributes
    ----------
    obstacle_index : int
        Index of the obstacle in the sequence given.
    obstacle : object
        The obstacle (any shape with ``.safety_circle``).
    circle : Circle
        The obstacle's safety circle inflated by the UAV's safety radius, ``Circle(c, R + r)``.
    entry_s : float
        Arc length of X1, where the path enters the inflated circle (``0.0`` when the path
        starts inside it).
    exit_s : float
        Arc length of X2, where it leaves (``path.length`` when it ends inside).
    entry_point, exit_point : ndarray, shape (2,)
        X1 and X2, the path's positions at ``entry_s`` and ``exit_s`` (on the inflated
        circle unless the path starts or ends inside it).
    deepest_s : float
        Arc length of the deepest penetration.
    depth : float
        ``R + r - |p - c| > 0`` there.
    deepest_point : ndarray, shape (2,)
        The position there.
    """

    obstacle_index: int
    obstacle: Any
    circle: Circle
    entry_s: float
    exit_s: float
    entry_point: np.ndarray
    exit_point: np.ndarray
    deepest_s: float
    depth: float
    deepest_point: np.ndarray = field(default_factory=_nan2)

    @property
    def starts_inside(self) -> bool:
        """The path starts inside the inflated circle (X1 is the path's start)."""
        return self.entry_s == 0.0 and self._inside(self.entry_point)

    @property
    def ends_inside(self) -> bool:
        """The path ends inside the inflated circle (X2 is the path's end)."""
        return self._inside(self.exit_point)

    def _inside(self, point: np.ndarray) -> bool:
        c = self.circle
        gap = float(np.hypot(point[0] - c.center[0], point[1] - c.center[1])) - c.radius
        return gap < -CLEARANCE_TOLERANCE * max(1.0, c.radius)


def obstacle_hits(
    path: Path, obstacles: Sequence[Any], safety_radius: float, *, screened: bool = False
) -> tuple[ObstacleHit, ...]:
    """Every stretch of ``path`` where the UAV's safety circle overlaps an obstacle's.

    Parameters
    ----------
    path : Path
    obstacles : sequence of obstacles
        Anything with ``.safety_circle`` (circles, ellipses, polygons, buildings).
    safety_radius : float
        The UAV's safety radius ``r`` (> 0).
    screened : bool
        The caller's own clearance screen (:func:`~planner.heuristics.clearance.clearances`)
        found none of ``obstacles`` clear of ``path`` by the margin this function's screen
        uses: the verifier is asked about all of them at once, without screening them
        again (the hits are the verifier's either way; a second screen could only set
        aside circles it finds clear, of which the verifier reports no hit).

    Returns
    -------
    tuple of ObstacleHit
        Sorted by ``entry_s`` (then obstacle index): the first one is the first conflict the
        UAV meets along its path.  Empty when the path is clear (tangencies allowed).

    Raises
    ------
    ValueError
        On a bad path, obstacle or safety radius (from :func:`planner.safety.obstacle_conflicts`).
    """
    obstacles = list(obstacles)
    near = None if screened else _not_screened_clear(path, obstacles, safety_radius)
    if near is None:
        conflicts = obstacle_conflicts(path, obstacles, safety_radius)
        index = list(range(len(obstacles)))
    elif not near:
        return ()
    else:
        conflicts = obstacle_conflicts(path, [obstacles[j] for j in near], safety_radius)
        index = near
    if not conflicts:
        return ()
    r = float(safety_radius)
    ends = np.array([[c.start, c.end] for c in conflicts], dtype=float).ravel()
    points = path.poses(ends)[:, :2].reshape(len(conflicts), 2, 2)
    hits = []
    for c, (x1, x2) in zip(conflicts, points, strict=True):
        sc = c.obstacle.safety_circle
        hits.append(
            ObstacleHit(
                obstacle_index=int(index[c.obstacle_index]),
                obstacle=c.obstacle,
                circle=Circle(sc.center, sc.radius + r),
                entry_s=float(c.start),
                exit_s=float(c.end),
                entry_point=_readonly(x1),
                exit_point=_readonly(x2),
                deepest_s=float(c.s),
                depth=float(c.depth),
                deepest_point=_readonly(c.point),
            )
        )
    hits.sort(key=lambda h: (h.entry_s, h.obstacle_index))
    return tuple(hits)


def meets_obstacle(path: Path, obstacles: Sequence[Any], safety_radius: float) -> bool:
    """Whether :func:`obstacle_hits` finds a hit, without the hits themselves.

    The screen's distances are attained by points of the path, so a screened overlap deeper
    than :data:`HIT_CERTAINTY` times the verifier's tolerance is one the verifier reports too
    (it is asked only about the obstacles the screen can decide neither way); so is a
    piece's start point that deep inside a circle, which is tested before the screen
    (:func:`_joint_certainly_inside`).

    Parameters
    ----------
    path : Path
    obstacles : sequence of obstacles
    safety_radius : float
        The UAV's safety radius ``r`` (> 0).
    """
    from planner.heuristics.clearance import SCREEN_MARGIN

    obstacles = list(obstacles)
    if not obstacles:
        return False
    if _joint_certainly_inside(path, obstacles, safety_radius):
        return True
    screened = _screen(path, obstacles, safety_radius)
    if screened is None:
        return bool(obstacle_conflicts(path, obstacles, safety_radius))
    gaps, tol = screened
    if np.any(gaps < -HIT_CERTAINTY * tol):
        return True
    near = np.flatnonzero(~(gaps >= -SCREEN_MARGIN * tol))
    if near.size == 0:
        return False
    return bool(obstacle_conflicts(path, [obstacles[j] for j in near], safety_radius))


def _joint_certainly_inside(path: Path, obstacles: list[Any], safety_radius: float) -> bool:
    """Whether a piece's start point (a line's, an arc's, a clothoid's: points of the path
    its construction holds, no evaluation needed) lies inside an inflated circle by more
    than :data:`HIT_CERTAINTY` times the verifier's tolerance: then the verifier reports a
    hit too (its position there differs by rounding), as for :func:`meets_obstacle`'s
    screen, whose sampling this spares on the many candidate legs that cross an obstacle.
    False when it cannot tell (no such point, other pieces only, or bad input: the screen
    and the verifier then decide, and say what is wrong)."""
    from planner.heuristics.clearance import path_pieces

    try:
        r = float(safety_radius)
        if not (math.isfinite(r) and r > 0.0) or not float(path.length) > 0.0:
            return False
        points = []
        for piece in path_pieces(path):
            if piece[0] in ("S", "C"):
                points.append((float(piece[1]), float(piece[2])))
            elif piece[0] == "K":
                st = piece[1].start
                points.append((float(st.x), float(st.y)))
        if not points:
            return False
        circles = [o.safety_circle for o in obstacles]
        for c in circles:
            cx, cy = float(c.center[0]), float(c.center[1])
            rho = float(c.radius) + r
            deep = rho - HIT_CERTAINTY * CLEARANCE_TOLERANCE * max(1.0, rho)
            for x, y in points:
                if math.hypot(x - cx, y - cy) < deep:
                    return True
    except (AttributeError, TypeError, ValueError, IndexError):
        return False
    return False


def _screen(
    path: Path, obstacles: list[Any], safety_radius: float
) -> tuple[np.ndarray, np.ndarray] | None:
    """The clearance screen's gaps ``(K,)`` to the inflated circles and the verifier's
    tolerance for each ``(K,)``; None when the screen does not apply (bad input: the
    verifier then says what is wrong)."""
    from planner.heuristics.clearance import clearances

    try:
        r = float(safety_radius)
        if not (math.isfinite(r) and r > 0.0) or not float(path.length) > 0.0:
            return None
        circles = [o.safety_circle for o in obstacles]
        centres = np.array([c.center for c in circles], dtype=float).reshape(-1, 2)
        radii = np.array([c.radius for c in circles], dtype=float) + r
        gaps = clearances(path, centres, radii)
    except (AttributeError, TypeError, ValueError):
        return None
    return gaps, CLEARANCE_TOLERANCE * np.maximum(1.0, radii)


def _not_screened_clear(path: Path, obstacles: list[Any], safety_radius: float) -> list[int] | None:
    """Indices of the obstacles the clearance screen does not find clear of ``path`` (by
    :data:`~planner.heuristics.clearance.SCREEN_MARGIN` of the verifier's tolerance); the
    verifier decides those.  None when the screen does not apply (bad input: the verifier
    then says what is wrong)."""
    from planner.heuristics.clearance import SCREEN_MARGIN

    if not obstacles:
        return []
    screened = _screen(path, obstacles, safety_radius)
    if screened is None:
        return None
    gaps, tol = screened
    return [int(j) for j in np.flatnonzero(~(gaps >= -SCREEN_MARGIN * tol))]


@dataclass(frozen=True, eq=False)
class SeparationHit:
    """One contiguous time interval during which two UAVs' safety circles overlap.

    Attributes
    ----------
    uavs : tuple of (str, str)
        The pair, in the order of the ``paths`` mapping.
    t_start, t_end : float
        First and last moment of contact (all UAVs leave at ``t = 0``).
    t : float
        Moment of the deepest overlap.
    depth : float
        ``r_a + r_b - |p_a - p_b| > 0`` then.
    s : tuple of (float, float)
        Arc lengths of the two UAVs at ``t``.
    points : ndarray, shape (2, 2)
        Their positions at ``t`` (row 0 the first UAV of ``uavs``).
    """

    uavs: tuple[str, str]
    t_start: float
    t_end: float
    t: float
    depth: float
    s: tuple[float, float]
    points: np.ndarray


def separation_hits(
    paths: Mapping[str, Path],
    speeds: Mapping[str, float],
    safety_radii: Mapping[str, float],
) -> tuple[SeparationHit, ...]:
    """Every time interval in which two UAVs' safety circles overlap, over all pairs.

    Conventions of :func:`planner.safety.separation`: common departure at ``t = 0``,
    constant speeds, a UAV that has arrived has left the airspace.  Paths that cross at
    different times are not in conflict.

    Parameters
    ----------
    paths : mapping of UAV id to Path
    speeds, safety_radii : mapping of UAV id to float
        Each must have an entry (> 0) for every UAV of ``paths``.

    Returns
    -------
    tuple of SeparationHit
        Sorted by ``t_start`` (then by the pair's order in ``paths``).

    Raises
    ------
    ValueError
        When ``speeds`` or ``safety_radii`` lacks a UAV of ``paths``, or on a bad value.
    """
    ids = list(paths)
    for name, table in (("speeds", speeds), ("safety_radii", safety_radii)):
        missing = [u for u in ids if u not in table]
        if missing:
            raise ValueError(f"{name} has no entry for UAV(s) {missing}; expected one per path")
    hits = []
    pairs = [(a, b) for i, a in enumerate(ids) for b in ids[i + 1 :]]
    samples = {u: _Samples.of(paths[u], SCREEN_SPACING_FRACTION * safety_radii[u]) for u in ids}
    for k, (a, b) in enumerate(pairs):
        reach = safety_radii[a] + safety_radii[b]
        # The equal-time screen first: it needs no tree of the samples, and whenever the
        # paths are apart everywhere they are nearly always apart at equal times too (paths
        # that cross at different times pass it alone), so the spatial one rarely runs.
        # Both are pure tests of the same samples: the order changes nothing but the cost.
        if _apart_in_time(samples[a], speeds[a], samples[b], speeds[b], reach) or _apart(
            samples[a], samples[b], reach
        ):
            continue
        found = conflict_intervals(
            paths[a], speeds[a], safety_radii[a], paths[b], speeds[b], safety_radii[b]
        )
        for c in found:
            hit = SeparationHit(
                uavs=(a, b),
                t_start=float(c.t_start),
                t_end=float(c.t_end),
                t=float(c.t),
                depth=float(c.depth),
                s=(float(c.s_a), float(c.s_b)),
                points=_readonly(np.stack([c.point_a, c.point_b])),
            )
            hits.append((k, hit))
    hits.sort(key=lambda item: (item[1].t_start, item[0]))
    return tuple(h for _, h in hits)


@dataclass(frozen=True)
class _Samples:
    """Points of a path at most ``spacing`` apart in arc length, piece by piece (each
    piece's ends included), with their arc lengths along the path.

    ``points`` ``(n, 2)`` and ``s`` ``(n,)`` (non-decreasing); ``joined`` ``(n - 1,)`` marks
    the consecutive samples on one piece, the intervals of the path between samples (the
    last sample of a piece and the first of the next are the same point of the path, to
    rounding, and bound no interval).  ``spacing`` is the longest interval.
    """

    points: np.ndarray
    s: np.ndarray
    joined: np.ndarray
    spacing: float

    @cached_property
    def tree(self) -> Any:
        """cKDTree of the points (built on first use: the equal-time screen needs none)."""
        return cKDTree(self.points)

    @cached_property
    def intervals(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Arc lengths where the intervals start ``(m,)`` and end ``(m,)``, the midpoints of
        their chords ``(m, 2)`` and their half lengths ``(m,)``, in order along the path."""
        i = np.flatnonzero(self.joined)
        lo, hi = self.s[i], self.s[i + 1]
        mid = 0.5 * (self.points[i] + self.points[i + 1])
        return lo, hi, mid, 0.5 * (hi - lo)

    @classmethod
    def of(cls, path: Path, spacing: float) -> _Samples:
        """Samples at most ``spacing`` apart in arc length: lines, arcs and clothoids
        uniform in arc length (closed forms; every clothoid in one generalised Fresnel
        evaluation), PH quintics in their own parameter (:func:`~planner.heuristics.
        clearance.ph_points`: no arc-length inversion; their arc lengths from the closed
        form ``S(t)``), other pieces uniform in arc length through their ``poses``."""
        from planner.heuristics.clearance import (
            clothoid_poses,
            path_pieces,
            ph_grid,
            quintic_basis,
        )

        if not (math.isfinite(spacing) and spacing > 0.0):
            raise ValueError(f"safety radius must be > 0 for the pair screen, got {spacing!r}")
        pieces = path_pieces(path)
        pts: list[np.ndarray] = []
        loc: list[np.ndarray] = []
        lengths: list[float] = []
        clothoids: list[tuple[int, Any, np.ndarray]] = []
        for k, piece in enumerate(pieces):
            kind = piece[0]
            if kind == "P" and type(piece[1]) is PHQuintic:
                seg = piece[1]
                rel, xy, n, _ = ph_grid(seg, spacing, 1)
                pts.append(xy + seg.control_points[0])
                loc.append(quintic_basis(n) @ seg.arc_length_coefficients)
                lengths.append(float(seg.length))
                continue
            length = float(piece[-1].length) if kind in ("K", "P") else float(piece[-1])
            n = max(1, math.ceil(length / spacing))
            u = np.arange(n + 1) * (length / n)
            u[-1] = length
            lengths.append(length)
            loc.append(u)
            if kind == "S":
                _, x, y, h, _ = piece
                pts.append(np.column_stack([x + u * math.cos(h), y + u * math.sin(h)]))
            elif kind == "C":
                # The chord u sinc(c u / 2) at the mean heading: the arc's closed form
                # without the cancellation of (sin(h + c u) - sin h) / c on flat arcs.
                _, x, y, h, c, _ = piece
                half = 0.5 * c * u
                chord = u * np.sinc(half / math.pi)
                pts.append(
                    np.column_stack([x + chord * np.cos(h + half), y + chord * np.sin(h + half)])
                )
            elif kind == "K":
                clothoids.append((k, piece[1], u))
                pts.append(_EMPTY2)
            else:
                pts.append(np.asarray(piece[1].poses(u), dtype=float)[:, :2])
        if clothoids:
            par = np.array(
                [
                    [e.start.x, e.start.y, e.start.heading, e.kappa0, e.sharpness]
                    for _, e, _ in clothoids
                ]
            )
            eid = np.concatenate([np.full(u.size, j) for j, (_, _, u) in enumerate(clothoids)])
            x, y, _ = clothoid_poses(par, eid, np.concatenate([u for _, _, u in clothoids]))
            xy = np.column_stack([x, y])
            first = 0
            for k, _, u in clothoids:
                pts[k] = xy[first : first + u.size]
                first += u.size
        if not pieces:
            p = np.asarray(path.poses(np.zeros(1)), dtype=float)[:, :2]
            return cls(p, np.zeros(1), np.zeros(0, dtype=bool), 0.0)
        offsets = np.concatenate([[0.0], np.cumsum(lengths)])
        sizes = np.array([a.shape[0] for a in pts])
        s = np.concatenate([offsets[k] + u for k, u in enumerate(loc)])
        joined = np.ones(s.size - 1, dtype=bool)
        joined[np.cumsum(sizes)[:-1] - 1] = False
        widest = float(np.max(np.diff(s)[joined], initial=0.0))
        return cls(np.concatenate(pts), s, joined, widest)


def _apart(a: _Samples, b: _Samples, reach: float) -> bool:
    """The two paths keep more than ``reach`` apart everywhere, whenever each is flown.

    Every point of a path is within half a spacing of a sample (the arc between two samples
    is one spacing long, so no point of it is farther than that from both), hence the
    paths' distance is at least the samples' least distance minus the two half spacings.
    """
    half = 0.5 * (a.spacing + b.spacing)
    # Only samples nearer than the threshold (widened far beyond rounding) can decide "not
    # apart"; the tree's search stops early for the others (reported as inf).
    bound = (reach + half) * (1.0 + 1e-9)
    nearest, _ = a.tree.query(b.points, k=1, distance_upper_bound=bound)
    return float(np.min(nearest)) - half > reach


def _apart_in_time(a: _Samples, speed_a: Any, b: _Samples, speed_b: Any, reach: float) -> bool:
    """The two UAVs keep more than ``reach`` apart at equal times while both fly.

    Both leave at ``t = 0``; a UAV that has arrived has left (``t <= min(T_a, T_b)``, the
    verifier's convention).  The UAV flying an interval of its samples (arc length ``L``
    between chord ends ``p_0``, ``p_1``) is within ``L / 2`` of the chord's midpoint, since
    ``|p - p_0| + |p - p_1| <= L``.  The times at which either UAV passes a sample cut
    ``[0, min(T_a, T_b)]`` into pieces on each of which both stay on one interval, so there
    the distance is at least that of the midpoints minus the two half lengths.
    """
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in (speed_a, speed_b)):
        return False  # the verifier says what is wrong with the value
    va, vb = float(speed_a), float(speed_b)
    if not (math.isfinite(va) and va > 0.0 and math.isfinite(vb) and vb > 0.0):
        return False
    lo_a, _, mid_a, half_a = a.intervals
    lo_b, _, mid_b, half_b = b.intervals
    if lo_a.size == 0 or lo_b.size == 0:
        return False
    ta, tb = lo_a / va, lo_b / vb
    horizon = min(float(a.s[-1]) / va, float(b.s[-1]) / vb)
    cuts = np.concatenate([ta[ta < horizon], tb[tb < horizon], [horizon]])
    cuts.sort()
    # One time inside each piece between consecutive cuts (the cut itself for a piece of
    # no duration): both UAVs' intervals are then the ones that piece lies on.
    t = np.append(0.5 * (cuts[:-1] + cuts[1:]), cuts[-1])
    ia = np.maximum(np.searchsorted(ta, t, side="right") - 1, 0)
    ib = np.maximum(np.searchsorted(tb, t, side="right") - 1, 0)
    gap = np.hypot(mid_a[ia, 0] - mid_b[ib, 0], mid_a[ia, 1] - mid_b[ib, 1])
    return float(np.min(gap - half_a[ia] - half_b[ib])) > reach
