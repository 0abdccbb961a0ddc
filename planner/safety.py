"""The verifier: curvature, obstacle, inter-UAV, arrival, waypoint and continuity checks.

:func:`verify` is the one judge of feasibility.  It reads nothing but the scenario and the
paths of a plan, so a heuristic's plan and an optimiser's plan are judged by the same code.
Its building blocks are public pure functions on paths (:func:`curvature_profile_max`,
:func:`curvature_excess`, :func:`min_clearance`, :func:`clearances`,
:func:`obstacle_conflicts`, :func:`separation`, :func:`conflict_intervals`,
:func:`arrival_times`) so that heuristics detect conflicts with exactly the verifier's
arithmetic.

How the extremes are found
--------------------------
Every path is split into its primitive segments (:func:`planner.curves.path.flatten`).

* **Lines and circular arcs** are treated in closed form: the nearest point of a segment or
  an arc to a point, the chord of a line and the angular windows of an arc inside a circle
  (:func:`~planner.geometry.segment_circle_crossings`,
  :func:`~planner.geometry.arc_circle_crossings`,
  :func:`~planner.geometry.min_distance_to_segment`, :func:`~planner.geometry.min_distance_to_arc`),
  and the constant curvature.  Nearest distances of all pieces to all obstacles are
  evaluated at once by the same closed forms, vectorised over pieces and obstacles.
* **Clothoids** have linear curvature, so ``max |kappa|`` is at an end.
* **Every other segment** (PH quintics, Bézier curves, ...) is sampled.  The samples are
  made consistent with the curvature: wherever the heading change between two samples
  differs from the trapezoidal integral of the sampled curvature by more than
  :data:`HEADING_CONSISTENCY_TOLERANCE`, the interval is subdivided, so a curvature
  excursion between samples is caught unless it turns the path by less than that.  Local
  maxima of ``|kappa|`` are then refined by successive parabolic interpolation.
* **Distances** (a UAV to an obstacle along its path, two UAVs at equal times) have an
  analytic first and second derivative and a bound on the second derivative of the squared
  distance from the curvature.  The bound tells which sample intervals cannot fall below the
  level of interest (skipped), and which could hide a pair of critical points between
  samples of equal slope sign (subdivided, at most :data:`MAX_HIDDEN_ROUNDS` times).  Every
  sign change of the derivative is a critical point, located by safeguarded Newton
  iteration to :data:`ROOT_XTOL`; between consecutive critical points the distance is
  monotone, so its minimum and the contiguous intervals below zero (entry and exit by
  Newton's method too) are exact to rounding.  The bounds rest on each segment's largest
  ``|kappa|`` (exact on lines, arcs and clothoids, sampled and refined elsewhere); where
  the distance stays stationary over whole intervals (formation flight, a path along a
  safety circle) the subdivision stops after :data:`MAX_HIDDEN_ROUNDS` rounds.
* **Own parameters.**  PH quintics are sampled, and their clearance minima and conflict
  boundaries refined, over their own parameter ``t`` (uniform in ``t``, spaced by the
  largest parametric speed): positions and derivatives come from the control points,
  the bounds from the derivatives' Bernstein coefficients and samples, and only reported
  positions are mapped to arc length by the closed-form ``S(t)``.  Clothoids are
  evaluated by one batched call of the generalised Fresnel integrals for all pieces.
  Where arc length is given (the common time grid of the separation check) ``t(s)`` is
  Newton's method on ``S(t) - s`` in the bracket of two samples.  A handful of points (a
  Newton step, a reported point) is evaluated point by point in plain floats with the
  same operations as the batched evaluation.
* **Pruning.**  Sampled pieces are cut into chunks of :data:`CHUNK_INTERVALS` samples, each
  with a disc that contains it; an obstacle is measured against a chunk only when that
  disc could reach the level of interest.

A segment may offer ``poses_and_curvature(s) -> (poses (N, 3), curvature (N,))`` to share
the work of both queries (one inverse arc-length map instead of two); the verifier then
calls it instead of ``poses`` and ``curvature`` wherever it needs both.

Conventions
-----------
* All UAVs leave at ``t = 0`` and fly at their scenario speeds, so ``t = s / speed``.
* A UAV that has arrived has left the airspace: a pair is compared only while both fly,
  i.e. for ``t`` in ``[0, min(T_a, T_b)]``.
* Touching safety circles (zero clearance) are allowed; a violation needs a penetration
  deeper than the tolerance.
* Only the planar path is checked; 3D waypoints are checked in ``x, y`` (their ``z`` is not
  verified yet).
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any

import numpy as np

from planner.curves.bezier import bernstein_basis
from planner.curves.path import (
    JOINT_HEADING_TOLERANCE,
    JOINT_POSITION_TOLERANCE,
    Arc,
    Line,
    Path,
    flatten,
    pose_gap,
)
from planner.geometry import (
    Circle,
    _arc_crossing,
    _arc_distance,
    _segment_crossing,
    _segment_distance,
    positive_number,
    wrap_angle,
)
from planner.report import Report, Violation, ViolationKind

# --------------------------------------------------------------------------------------
# Tolerances.  Every geometric quantity below is computed to about 1e-12 relative (closed
# forms, or Newton refinements to ROOT_XTOL), so the tolerances only absorb rounding and
# solver noise; they never hide a violation of any consequence.
# --------------------------------------------------------------------------------------

#: ``|kappa| / kappa_max`` may exceed 1 by this much.  A Dubins arc of radius exactly
#: ``1 / kappa_max`` has a ratio of 1 to within a few ulps and a refined polynomial maximum
#: is good to ~1e-12; 1e-9 lets plans that sit exactly on the bound pass.
CURVATURE_TOLERANCE = 1e-9
#: Penetration of a UAV's safety circle into an obstacle's below this depth (scenario
#: units, times ``max(1, R + r)``) is rounding, not a conflict: an optimiser's active
#: constraint leaves the circles tangent to ~1e-12.
CLEARANCE_TOLERANCE = 1e-9
#: The same for two UAVs' safety circles (times ``max(1, r_a + r_b)``).
SEPARATION_TOLERANCE = 1e-9
#: Simultaneous arrival: arrival times may differ by this fraction of the latest arrival.
#: Lengths equalised by a solver with a 1e-8 constraint tolerance meet it comfortably.
ARRIVAL_TOLERANCE = 1e-6
#: A path passes through a waypoint when it comes this close (times ``max(1, |waypoint|)``);
#: paths are built through their waypoints to ~1e-9, so 1e-6 only absorbs solver tolerance.
WAYPOINT_POSITION_TOLERANCE = 1e-6
#: Heading at a waypoint must match to this many radians (same reasoning).
WAYPOINT_HEADING_TOLERANCE = 1e-6
#: Joints between consecutive segments: the tolerances that :class:`Chain` enforces.
CONTINUITY_POSITION_TOLERANCE = JOINT_POSITION_TOLERANCE
CONTINUITY_HEADING_TOLERANCE = JOINT_HEADING_TOLERANCE
#: The plan families whose paths must also be curvature-continuous: DESIGN.md, "The
#: problem" -- a path is flyable when it is tangent-continuous (Dubins) or
#: curvature-continuous (clothoid, PH) with ``|kappa| <= kappa_max``.  A plan of another or
#: an unknown family is held to tangent continuity only.
CURVATURE_CONTINUOUS_FAMILIES = ("clothoid", "ph")
#: At a joint of such a plan the curvature may jump by this times ``kappa_max``: far above
#: the rounding of the pieces' end curvatures (~1e-15 relative) and the PH chains' polish of
#: their joint equalities (to 1e-9 of kappa_max), far below any jump a UAV would feel (a
#: step in bank angle of a millionth of its maximum).
CURVATURE_JUMP_TOLERANCE = 1e-6
#: A plan's speed for a UAV must equal the scenario's to this relative accuracy (both are
#: copies of the same number; anything else is a plan made for another scenario).
SPEED_TOLERANCE = 1e-12
#: An arc whose sagitta is below this (relative to ``max(1, length)``) is checked as its
#: chord: a thousand times below the clearance tolerance, so no verdict can change.
FLAT_ARC_SAGITTA = 1e-12

# --------------------------------------------------------------------------------------
# Sampling and refinement.  Spacings only affect speed; the bounds decide correctness.
# --------------------------------------------------------------------------------------

#: Arc-length spacing of samples as a fraction of the UAV's safety radius.
SAMPLE_SPACING_FRACTION = 0.25
#: At least this many sample intervals per sampled segment, however short it is.
MIN_SAMPLES_PER_SEGMENT = 32
#: Time step of the inter-UAV check as a fraction of ``(r_a + r_b) / (v_a + v_b)``, the time
#: two safety circles need to close their combined radius head-on.
SEPARATION_STEP_FRACTION = 0.5
#: At least this many time intervals over the flight.
MIN_TIME_SAMPLES = 32
#: Time intervals per window of the separation check: a window whose ends are so far apart
#: that the pair cannot close in on the level of interest within it is skipped before its
#: inner samples are evaluated (speed only; the bound is the UAVs' speeds).
SEPARATION_WINDOW = 16
#: An interval whose heading change disagrees with the trapezoidal integral of the sampled
#: curvature by more than this (radians) is subdivided; smooth curvature agrees to
#: ``|kappa''| h^3 / 12``, so only fast-changing curvature is refined.
HEADING_CONSISTENCY_TOLERANCE = 1e-6
#: Rounds of that subdivision (each cuts an interval into :data:`SUBDIVISION` pieces).
MAX_CONSISTENCY_ROUNDS = 8
#: Each suspicious interval is cut into this many pieces per round.
SUBDIVISION = 4
#: Rounds of subdivision of intervals that could hide two critical points.  Such intervals
#: only arise where the distance is nearly stationary over a whole interval (formation
#: flight, a path running along a safety circle); three rounds resolve 1/64 of the spacing.
MAX_HIDDEN_ROUNDS = 3
#: Critical points of a distance (minima) are located by Newton's method on the derivative
#: of the *squared* distance, smooth even where the distance reaches zero, to this fraction
#: of the scale ``max(1, |x|)``: the value is then exact to rounding, also at a kink of the
#: distance (a path through an obstacle's centre, two UAVs at one point).
ROOT_XTOL = 1e-13
#: Entry and exit points of a conflict (and curvature limit crossings) are located to this
#: fraction of the scale; they are reported, not compared, so 1e-10 is ample.
BOUNDARY_XTOL = 1e-10
#: Newton / interpolation iterations are capped here (never reached in practice: each
#: falls back to bisection, which halves the bracket every step).
MAX_ITERATIONS = 200
#: A curvature peak is located to this fraction of its sample bracket; its value is then
#: exact to second order (~1e-16 relative).
PEAK_XTOL = 1e-8
#: A sampled local maximum of ``|kappa|`` is refined when it could reach the level of
#: interest within this multiple of its second difference (the sampling error of a smooth
#: peak is about a quarter of its second difference).
PEAK_MARGIN_FACTOR = 4.0
#: A curvature maximum at a segment's end is checked on this many points of the end
#: interval, narrowed toward the end up to END_PEAK_ROUNDS times (17**-6 of the interval).
END_PEAK_POINTS = 17
END_PEAK_ROUNDS = 6
#: The search runs only when ``|kappa|`` rises this fraction of the interval in from the end.
END_PEAK_STEP = 1e-7
#: The inverse arc length ``t(s)`` of a PH piece (Newton on the closed-form polynomial
#: ``S(t) - s``, bracketed by the piece's samples) stops at steps below this in ``t``: a
#: few ulps, so positions at given arc lengths are exact to rounding.
INVERSE_XTOL = 4e-16
#: A first Newton step of that inverse is accepted without a second evaluation when the
#: predicted next error (quadratic convergence) is this many times below INVERSE_XTOL.
INVERSE_CERTIFY_MARGIN = 4.0
#: A disc that must contain a sampled piece (to prune far obstacles) is widened by this
#: fraction of ``max(1, |centre| + radius)``: the computed positions carry rounding, and a
#: wider disc only prunes less.
BOUND_SLACK = 1e-9
#: The critical points of a PH piece's curvature are the roots of a quintic (and those of
#: ``sigma'``, a cubic) found as companion-matrix eigenvalues.  A leading coefficient below
#: this fraction of the largest is the rounding of a cancellation (symmetric curves have
#: an exactly vanishing one): it is dropped, which moves the roots in [0, 1] by rounding.
PH_DEGREE_DROP_RTOL = 1e-12
#: Sampled curvature differences below this fraction of the piece's largest ``|kappa|`` are
#: rounding, not a change of direction, in the check that a PH piece's samples are
#: monotone between its computed critical points (a lost root fails that check).
PH_MONOTONE_RTOL = 1e-12
#: Sample intervals per chunk: obstacles are pruned chunk by chunk by the chunk's bounding
#: disc before any sample is measured (speed only).
CHUNK_INTERVALS = 16

# Parametrisations of sampled pieces: PH quintics over their own parameter ``t`` (closed
# forms, no inverse arc length), clothoids over arc length (batched Fresnel integrals), and
# any other segment over arc length through its own ``poses`` / ``curvature``.
_PH, _CLOTHOID, _GENERIC = 0, 1, 2


# --------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CurvatureMax:
    """Largest ``|kappa|`` along a path.

    Attributes
    ----------
    curvature : float
        ``max |kappa|``.
    ratio : float
        ``curvature / kappa_max``.
    s : float
        Arc length where it is attained (the first such place on a constant stretch).
    point : ndarray, shape (2,)
        ``(x, y)`` there.
    """

    curvature: float
    ratio: float
    s: float
    point: np.ndarray


@dataclass(frozen=True)
class CurvatureExcess:
    """One contiguous stretch where ``|kappa| > kappa_max (1 + tolerance)``.

    Attributes
    ----------
    start, end : float
        Arc lengths where the stretch begins and ends.
    s : float
        Arc length of the largest ``|kappa|`` in the stretch.
    ratio : float
        ``|kappa| / kappa_max`` there.
    point : ndarray, shape (2,)
    """

    start: float
    end: float
    s: float
    ratio: float
    point: np.ndarray


@dataclass(frozen=True)
class ClearanceResult:
    """Smallest clearance between a UAV's safety circle and an obstacle's along a path.

    Attributes
    ----------
    distance : float
        ``min_s |p(s) - c| - R - r`` (negative when the circles overlap).
    s : float
        Arc length of the minimum.
    point : ndarray, shape (2,)
        ``p(s)``.
    """

    distance: float
    s: float
    point: np.ndarray


@dataclass(frozen=True)
class ObstacleConflict:
    """One contiguous stretch of a path whose safety circle overlaps an obstacle's.

    Attributes
    ----------
    obstacle_index : int
        Index of the obstacle in the sequence given.
    obstacle : object
        The obstacle itself (any shape with ``.safety_circle``).
    start, end : float
        Arc lengths of the entry and the exit.
    s : float
        Arc length of the deepest point.
    depth : float
        Penetration there, ``R + r - |p(s) - c| > 0``.
    point : ndarray, shape (2,)
    """

    obstacle_index: int
    obstacle: Any
    start: float
    end: float
    s: float
    depth: float
    point: np.ndarray


@dataclass(frozen=True)
class SeparationResult:
    """Smallest distance between two UAVs' safety circles at equal times.

    Attributes
    ----------
    distance : float
        ``min_t |p_a(v_a t) - p_b(v_b t)| - r_a - r_b`` over ``[0, min(T_a, T_b)]``.
    t : float
        Time of the minimum.
    s_a, s_b : float
        Arc lengths of the two UAVs then.
    point_a, point_b : ndarray, shape (2,)
        Their positions then.
    """

    distance: float
    t: float
    s_a: float
    s_b: float
    point_a: np.ndarray
    point_b: np.ndarray


@dataclass(frozen=True)
class SeparationConflict:
    """One contiguous time interval during which two UAVs' safety circles overlap.

    Attributes
    ----------
    t_start, t_end : float
        Times the overlap begins and ends.
    t : float
        Time of the deepest overlap.
    depth : float
        ``r_a + r_b - |p_a - p_b| > 0`` then.
    s_a, s_b : float
        Arc lengths of the two UAVs then.
    point_a, point_b : ndarray, shape (2,)
    """

    t_start: float
    t_end: float
    t: float
    depth: float
    s_a: float
    s_b: float
    point_a: np.ndarray
    point_b: np.ndarray


# --------------------------------------------------------------------------------------
# Internal values
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Run:
    """A contiguous interval ``[start, end]`` below (or above) a level, with its worst point
    ``x``, the value ``value`` there and, when known, the position(s) there (``point``)."""

    start: float
    end: float
    x: float
    value: float
    point: tuple[float, ...] = ()


@dataclass(frozen=True)
class _Eval:
    """A distance ``f = |q| - rho`` at points ``x``: value, derivative, the halved first and
    second derivative ``dq = Q'/2``, ``d2q = Q''/2`` of the squared distance ``Q = |q|^2``
    (``d2q`` is ``nan`` when not asked for), auxiliary columns the error bounds need and the
    positions ``pts`` ``(N, c)`` reported with a violation."""

    f: np.ndarray
    df: np.ndarray
    dq: np.ndarray
    d2q: np.ndarray
    aux: np.ndarray
    pts: np.ndarray


@dataclass(frozen=True)
class _Knots:
    """Samples and critical points of a scalar function, sorted.

    Between consecutive knots of an ``active`` gap the function is monotone; an inactive gap
    provably stays at or above the threshold it was analysed for.
    """

    x: np.ndarray
    f: np.ndarray
    active: np.ndarray
    pts: np.ndarray


@dataclass(frozen=True)
class _Piece:
    """One primitive segment placed at ``offset`` along its path.

    ``kind`` is ``"line"``, ``"arc"`` or ``"sampled"`` (everything else, clothoids
    included); ``start`` and ``end`` are the segment's end poses.  Sampled pieces carry
    samples over their own parameter ``u`` (``t`` in ``[0, 1]`` for PH quintics, arc length
    otherwise): local arc lengths ``s``, positions ``xy`` ``(N, 2)``, derivatives
    ``d1 = dp/du`` ``(N, 2)``, ``heading``, signed ``kappa``, and refined curvature peaks
    ``peak_s`` / ``peak_k``.  ``kappa_max`` is the largest ``|kappa|`` found,
    ``kappa_bound >= kappa_max`` a bound used by the separation error bounds (``inf`` when
    the curvature was not analysed).  The clearance error bounds rest on the
    parametrisation: ``speed = |dp/du|`` and ``acc >= |d2p/du2|`` at the samples, global
    caps ``speed_max >= |dp/du|``, ``speed_min <= |dp/du|``, ``accel_max >= |d2p/du2|``, and
    ``jerk_max >= |d3p/du3|`` (0 where ``acc`` already bounds every interval from its ends).
    """

    segment: Any
    offset: float
    length: float
    kind: str
    start: Any
    u: np.ndarray
    s: np.ndarray
    xy: np.ndarray
    d1: np.ndarray
    heading: np.ndarray
    kappa: np.ndarray
    peak_s: np.ndarray
    peak_k: np.ndarray
    kappa_max: float
    kappa_bound: float
    speed: np.ndarray
    acc: np.ndarray
    speed_max: float = 1.0
    speed_min: float = 1.0
    accel_max: float = 0.0
    jerk_max: float = 0.0

    @cached_property
    def end(self) -> Any:
        """The segment's end pose, on first use (a clothoid's costs a Fresnel integral)."""
        return self.segment.end


@dataclass(frozen=True)
class _LineTable:
    """All line pieces of a path as arrays ``(K, ...)`` for batched closed forms."""

    index: np.ndarray
    p0: np.ndarray
    p1: np.ndarray
    direction: np.ndarray
    length: np.ndarray


@dataclass(frozen=True)
class _ArcTable:
    """All arc pieces of a path (centre, radius, polar start angle, direction, unsigned turn
    and end points) as arrays for batched closed forms."""

    index: np.ndarray
    center: np.ndarray
    radius: np.ndarray
    phi0: np.ndarray
    direction: np.ndarray
    turn: np.ndarray
    p0: np.ndarray
    p1: np.ndarray

    @classmethod
    def of(cls, index: Any, arcs: Sequence[Any], p0: np.ndarray, p1: np.ndarray) -> _ArcTable:
        """The table of ``arcs`` (pieces ``index`` of the path) starting at ``p0`` and ending
        at ``p1`` ``(A, 2)``."""
        centers = np.array([g.center for g in arcs]).reshape(-1, 2)
        return cls(
            np.asarray(index, dtype=int),
            centers,
            np.array([g.radius for g in arcs], dtype=float),
            np.arctan2(p0[:, 1] - centers[:, 1], p0[:, 0] - centers[:, 0]),
            np.array([g.direction for g in arcs], dtype=float),
            np.array([g.length / g.radius for g in arcs], dtype=float),
            p0,
            p1,
        )


@dataclass(frozen=True)
class _Sampler:
    """Batched evaluation of the sampled pieces of a path over their own parameters.

    ``code[i]`` is :data:`_PH`, :data:`_CLOTHOID`, :data:`_GENERIC` (or -1 for lines and
    arcs).  PH rows hold the Bézier control points ``cp`` ``(P, 6, 2)``, the hodograph's
    ``hodo`` ``(P, 5, 2)`` and second derivative's ``accel`` ``(P, 4, 2)`` control points
    and the Bernstein coefficients ``s_coef`` ``(P, 6)`` of the arc length ``S(t)``;
    clothoid rows hold ``clo`` ``(P, 5)``: start ``x, y, heading``, ``kappa0``, sharpness.
    PH rows also hold the complex preimage ``w`` ``(P, 3)`` (``r' = w**2``).
    """

    segments: tuple[Any, ...]
    code: np.ndarray
    cp: np.ndarray
    hodo: np.ndarray
    accel: np.ndarray
    s_coef: np.ndarray
    clo: np.ndarray
    w: np.ndarray

    @cached_property
    def rows(self) -> dict[int, tuple]:
        """Plain-float rows of PH pieces for the few-point paths, filled by
        :func:`_ph_row` on first use of each piece."""
        return {}


@dataclass(frozen=True)
class _Chunks:
    """Runs of at most :data:`CHUNK_INTERVALS` sample intervals of the sampled pieces.

    Chunk ``k`` covers samples ``lo[k] .. hi[k]`` (local indices) of piece ``piece[k]``;
    ``take[k]`` ``(CHUNK_INTERVALS + 1,)`` indexes them in the model's concatenated samples
    (the last repeated to fill).  ``first[m]`` is the first chunk of the ``m``-th sampled
    piece.  The disc ``center``, ``radius`` contains the curve between the chunk's first and
    last samples: every point between two samples ``h`` apart in arc length is within
    ``h / 2`` of their midpoint.
    """

    piece: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    take: np.ndarray
    first: np.ndarray
    center: np.ndarray
    radius: np.ndarray


def _chunk_ends(n: int) -> np.ndarray:
    """Local indices of the chunk ends of ``n`` samples: every :data:`CHUNK_INTERVALS`-th
    and the last."""
    return np.unique(np.append(np.arange(0, max(n - 1, 1), CHUNK_INTERVALS), max(n - 1, 0)))


def _make_chunks(
    sampled: np.ndarray,
    counts: Sequence[int],
    xy: np.ndarray,
    s: np.ndarray,
    ends: Sequence[np.ndarray | None],
) -> _Chunks:
    """Chunks between consecutive ``ends`` (local sample indices) of each sampled piece,
    :func:`_chunk_ends` where None."""
    if counts and min(counts) >= 1 and all(e is None for e in ends):
        return _uniform_chunks(sampled, counts, xy, s)
    piece, lo, hi, base, first = [], [], [], [], []
    offset = 0
    for i, n, e in zip(sampled, counts, ends, strict=True):
        first.append(len(piece))
        e = _chunk_ends(n) if e is None else e
        starts, stops = (e[:1], e[:1]) if e.size == 1 else (e[:-1], e[1:])
        piece += [int(i)] * starts.size
        lo.append(starts)
        hi.append(stops)
        base.append(np.full(starts.size, offset))
        offset += n
    if not piece:
        z = np.zeros(0, dtype=int)
        return _Chunks(z, z, z, np.zeros((0, CHUNK_INTERVALS + 1), dtype=int), z, _EMPTY2, _EMPTY)
    lo_a, hi_a = np.concatenate(lo), np.concatenate(hi)
    start = np.concatenate(base) + lo_a
    return _chunk_discs(
        np.array(piece, dtype=int), lo_a, hi_a, start, np.array(first, dtype=int), xy, s
    )


def _uniform_chunks(
    sampled: np.ndarray, counts: Sequence[int], xy: np.ndarray, s: np.ndarray
) -> _Chunks:
    """:func:`_make_chunks` with :func:`_chunk_ends` for every piece, all pieces at once:
    chunk ``c`` of a piece with ``n > 1`` samples spans ``16 c .. min(16 (c + 1), n - 1)``
    (for ``CHUNK_INTERVALS = 16``), a piece with one sample has one chunk ``0 .. 0``."""
    n = np.asarray(counts, dtype=int)
    per = np.where(n > 1, -(-(n - 1) // CHUNK_INTERVALS), 1)
    first = np.concatenate([[0], np.cumsum(per)[:-1]]).astype(int)
    owner = np.repeat(np.arange(n.size), per)
    lo = (np.arange(owner.size) - first[owner]) * CHUNK_INTERVALS
    hi = np.minimum(lo + CHUNK_INTERVALS, n[owner] - 1)
    base = np.concatenate([[0], np.cumsum(n)[:-1]]).astype(int)
    return _chunk_discs(
        np.asarray(sampled, dtype=int)[owner], lo, hi, base[owner] + lo, first, xy, s
    )


def _chunk_discs(
    piece: np.ndarray,
    lo_a: np.ndarray,
    hi_a: np.ndarray,
    start: np.ndarray,
    first: np.ndarray,
    xy: np.ndarray,
    s: np.ndarray,
) -> _Chunks:
    """Chunks from their pieces, local sample ranges ``lo_a .. hi_a`` and first samples
    ``start`` in the concatenated samples, with their bounding discs."""
    take = start[:, None] + np.minimum(np.arange(CHUNK_INTERVALS + 1), (hi_a - lo_a)[:, None])
    pts = xy[take]
    center = 0.5 * (pts.min(axis=1) + pts.max(axis=1))
    spread = np.hypot(pts[..., 0] - center[:, None, 0], pts[..., 1] - center[:, None, 1])
    gap = np.diff(s[take], axis=1).max(axis=1, initial=0.0)
    radius = spread.max(axis=1) + 0.5 * gap
    scale = np.maximum(1.0, np.hypot(center[:, 0], center[:, 1]) + radius)
    return _Chunks(piece, lo_a, hi_a, take, first, center, radius + BOUND_SLACK * scale)


@dataclass(frozen=True)
class _Model:
    """A path split into pieces, sampled on ``grid_s`` and with its curvature analysed.

    ``grid_poses[k]`` is the pose at ``grid_s[k]``; for :func:`verify` the grid is the
    UAV's positions at the common sample times.  ``kind_code`` (0 line, 1 arc, 2 sampled),
    start poses and curvatures ``(P,)`` evaluate lines and arcs without a call per piece.
    ``sampler`` evaluates the sampled pieces.  The samples of the sampled pieces
    (``sampled``, in order) are also concatenated in ``sample_xy`` ``(N, 2)`` and
    ``sample_s`` ``(N,)``, piece ``k`` from ``sample_start[k]``, and cut into ``chunks``
    with their bounding discs (on first use, between the local sample indices
    ``chunk_ends[k]`` or :func:`_chunk_ends` where None).
    """

    path: Any
    pieces: tuple[_Piece, ...]
    offsets: np.ndarray
    length: float
    grid_s: np.ndarray
    grid_poses: np.ndarray
    lines: _LineTable
    arcs: _ArcTable
    kind_code: np.ndarray
    piece_lengths: np.ndarray
    start_x: np.ndarray
    start_y: np.ndarray
    start_h: np.ndarray
    curv: np.ndarray
    kappa_bounds: np.ndarray
    sampler: _Sampler
    sampled: np.ndarray
    sample_xy: np.ndarray
    sample_s: np.ndarray
    sample_start: np.ndarray
    chunk_ends: tuple[np.ndarray | None, ...]
    inverse: _InverseTable

    @cached_property
    def chunks(self) -> _Chunks:
        """The sampled pieces' chunks and their discs (only the clearance checks use them)."""
        counts = [self.pieces[i].s.size for i in self.sampled]
        return _make_chunks(self.sampled, counts, self.sample_xy, self.sample_s, self.chunk_ends)

    @cached_property
    def sample_columns(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Own parameters ``u``, derivatives ``d1`` ``(N, 2)``, ``speed`` and ``acc`` of the
        sampled pieces, concatenated like ``sample_xy`` (for batched clearance stages)."""
        if self.sampled.size == 0:
            return _EMPTY, _EMPTY2, _EMPTY, _EMPTY
        ps = [self.pieces[i] for i in self.sampled]
        return (
            np.concatenate([p.u for p in ps]),
            np.concatenate([p.d1 for p in ps]),
            np.concatenate([p.speed for p in ps]),
            np.concatenate([p.acc for p in ps]),
        )

    @cached_property
    def clearance_caps(self) -> np.ndarray:
        """Per piece ``(P, 5)``: ``jerk_max``, ``accel_max``, ``speed_max``, ``speed_min`` and
        the smallest interval :func:`_clearance_stage` subdivides (1e-9 of the parameter
        range), for batched clearance stages."""
        return np.array(
            [
                (
                    p.jerk_max,
                    p.accel_max,
                    p.speed_max,
                    p.speed_min,
                    1e-9 * max(float(p.u[-1] - p.u[0]), 1e-300) if p.u.size else 0.0,
                )
                for p in self.pieces
            ],
            dtype=float,
        ).reshape(-1, 5)

    @cached_property
    def scalar_ph(self) -> _ScalarPH:
        """The PH pieces as plain floats for :func:`_scalar_eval`."""
        return _ScalarPH(self)


_EMPTY = np.zeros(0)
_EMPTY2 = np.zeros((0, 2))
_NO_INT = np.zeros(0, dtype=int)
_TWO_PI = 2.0 * math.pi


# --------------------------------------------------------------------------------------
# Input checks
# --------------------------------------------------------------------------------------


#: The members of the :class:`~planner.curves.path.Path` protocol: data members, then the
#: methods (which must not be None), as ``isinstance(path, Path)`` tests them.
_PATH_DATA = ("length", "start", "end")
_PATH_METHODS = ("poses", "curvature")


def _is_path(path: Any) -> bool:
    """``isinstance(path, Path)`` for the runtime-checkable protocol as Python 3.11 decides
    it, by its own test (every member present by ``hasattr``, no method None) without
    :mod:`typing`'s per-call walk of the protocol's members, which costs more than the rest
    of a small obstacle check.  (Python 3.12 looks members up statically instead, so an
    object serving them through ``__getattr__`` passes here and fails there.)"""
    return all(hasattr(path, a) for a in _PATH_DATA) and all(
        getattr(path, a, None) is not None for a in _PATH_METHODS
    )


def _check_path(name: str, path: Any) -> None:
    if not _is_path(path):
        raise ValueError(
            f"{name} must satisfy the Path protocol (length, start, end, poses, curvature), "
            f"got {type(path).__name__}"
        )
    length = float(path.length)
    if not (math.isfinite(length) and length >= 0.0):
        raise ValueError(f"{name}.length must be finite and >= 0, got {path.length!r}")


def _checked_poses(owner: Any, values: Any, n: int) -> np.ndarray:
    p = np.asarray(values, dtype=float)
    if p.ndim != 2 or p.shape[0] != n or p.shape[1] < 3:
        raise ValueError(
            f"{type(owner).__name__}.poses returned shape {p.shape}, expected ({n}, 3)"
        )
    if not np.all(np.isfinite(p[:, :3])):
        raise ValueError(f"{type(owner).__name__}.poses returned non-finite poses")
    return p[:, :3]


def _checked_curvature(owner: Any, values: Any, n: int) -> np.ndarray:
    k = np.asarray(values, dtype=float).reshape(-1)
    if k.size != n or not np.all(np.isfinite(k)):
        raise ValueError(
            f"{type(owner).__name__}.curvature returned {k.size} values for {n} arc lengths, "
            "or non-finite values"
        )
    return k


def _finite_poses(segment: Any, s: np.ndarray) -> np.ndarray:
    return _checked_poses(segment, segment.poses(s), s.size)


def _finite_curvature(segment: Any, s: np.ndarray) -> np.ndarray:
    return _checked_curvature(segment, segment.curvature(s), s.size)


def _poses_and_curvature(segment: Any, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Poses ``(N, 3)`` and signed curvature ``(N,)`` at ``s``.

    A segment may offer ``poses_and_curvature(s)`` to share the work of both (e.g. one
    inverse arc-length map instead of two); otherwise ``poses`` and ``curvature`` are
    called.  The results are checked either way.
    """
    both = getattr(segment, "poses_and_curvature", None)
    if both is None:
        return _finite_poses(segment, s), _finite_curvature(segment, s)
    poses, kappa = both(s)
    return _checked_poses(segment, poses, s.size), _checked_curvature(segment, kappa, s.size)


# --------------------------------------------------------------------------------------
# Vectorised root finding and maximisation
# --------------------------------------------------------------------------------------


def _newton(
    fun: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]],
    a: np.ndarray,
    b: np.ndarray,
    va: np.ndarray,
    vb: np.ndarray,
    xtol: float = ROOT_XTOL,
    x0: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Roots of ``v`` in brackets ``[a, b]`` (``v(a)``, ``v(b)`` of opposite signs or zero).

    ``fun(x, idx) -> (v, v', f)`` is vectorised over the brackets ``idx`` still iterating;
    ``f`` (shape ``(K,)`` or ``(K, c)``) is a companion value reported at the roots.
    Newton steps that leave the bracket (or meet a zero slope) become bisections, so every
    bracket shrinks and the iteration converges; it stops when a step is below ``xtol``
    times the scale ``max(1, |x|)``.  It starts at ``x0`` when given (inside the brackets),
    else at the secant point of each bracket.

    Returns
    -------
    x, f : ndarray, shape (K,)
        The last evaluated iterate and the companion value there.
    """
    a, b, va, vb = (np.array(v, dtype=float) for v in (a, b, va, vb))
    tol = xtol * np.maximum(1.0, np.maximum(np.abs(a), np.abs(b)))
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.where(vb != va, a - va * (b - a) / (vb - va), 0.5 * (a + b))
    if x0 is not None:
        x = np.asarray(x0, dtype=float)
    x = np.where(np.isfinite(x) & (x >= a) & (x <= b), x, 0.5 * (a + b))
    x_out = x.copy()
    f_out: np.ndarray | None = None
    # The brackets still iterating, compacted whenever some finish (no gathers and
    # scatters of the full arrays per step; the arithmetic per bracket is unchanged).
    idx = np.arange(x.size)
    # va is only ever replaced by a value of its own sign, so its sign is fixed.
    sign_a = np.sign(va)
    for _ in range(MAX_ITERATIONS):
        if idx.size == 0:
            break
        v, dv, f = fun(x, idx)
        if f_out is None:
            f_out = np.full((x_out.size, *np.shape(f)[1:]), np.nan)
        x_out[idx], f_out[idx] = x, f
        like_a = np.sign(v) == sign_a
        a = np.where(like_a, x, a)
        va = np.where(like_a, v, va)
        b = np.where(like_a, b, x)
        vb = np.where(like_a, vb, v)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = v / dv
        new = x - step
        # Converged when the Newton step is below tolerance (tested before the bracket
        # check: a step below an ulp rounds onto the bracket end).
        done = (v == 0.0) | (np.abs(step) <= tol) | (b - a <= tol)
        outside = ~(np.isfinite(new) & (new > a) & (new < b))
        x = np.where(outside, 0.5 * (a + b), new)
        if done.any():
            keep = ~done
            idx, x, a, b, va, vb, tol = (w[keep] for w in (idx, x, a, b, va, vb, tol))
            sign_a = np.sign(va)
    return x_out, (np.full(x_out.size, np.nan) if f_out is None else f_out)


def _illinois(
    fun: Callable[[np.ndarray], np.ndarray],
    a: np.ndarray,
    b: np.ndarray,
    fa: np.ndarray,
    fb: np.ndarray,
) -> np.ndarray:
    """Roots of ``fun`` in brackets ``[a, b]`` by the Illinois variant of regula falsi
    (vectorised; for functions without a derivative, e.g. ``|kappa| - limit``)."""
    a, b, fa, fb = (np.array(v, dtype=float) for v in (a, b, fa, fb))
    xtol = ROOT_XTOL * np.maximum(1.0, np.maximum(np.abs(a), np.abs(b)))
    x = 0.5 * (a + b)
    active = (fa != 0.0) & (fb != 0.0)
    x = np.where(fa == 0.0, a, np.where(fb == 0.0, b, x))
    for _ in range(MAX_ITERATIONS):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        ai, bi, fai, fbi = a[idx], b[idx], fa[idx], fb[idx]
        with np.errstate(divide="ignore", invalid="ignore"):
            xi = (ai * fbi - bi * fai) / (fbi - fai)
        xi = np.where(
            np.isfinite(xi) & (xi > np.minimum(ai, bi)) & (xi < np.maximum(ai, bi)),
            xi,
            0.5 * (ai + bi),
        )
        fx = fun(xi)
        flip = np.sign(fx) != np.sign(fbi)
        # Illinois: halve the retained end's value when the same end is kept twice.
        new_a = np.where(flip, bi, ai)
        new_fa = np.where(flip, fbi, 0.5 * fai)
        a[idx], fa[idx], b[idx], fb[idx] = new_a, new_fa, xi, fx
        x[idx] = xi
        done = (fx == 0.0) | (np.abs(b[idx] - a[idx]) <= xtol[idx])
        active[idx[done]] = False
    return x


def _parabolic_maxima(
    fun: Callable[[np.ndarray, np.ndarray], np.ndarray],
    a: np.ndarray,
    m: np.ndarray,
    b: np.ndarray,
    fa: np.ndarray,
    fm: np.ndarray,
    fb: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Local maxima of ``fun`` in brackets ``a <= m <= b`` with ``fm >= fa, fb``.

    ``fun(x, idx)`` is vectorised over the brackets ``idx`` still iterating.  Successive
    parabolic interpolation with a golden-section step whenever the vertex is unusable,
    vectorised over brackets; stops when a step is below :data:`PEAK_XTOL` of the
    initial bracket.

    Returns
    -------
    x, f : ndarray, shape (K,)
    """
    a, m, b, fa, fm, fb = (np.array(v, dtype=float) for v in (a, m, b, fa, fm, fb))
    xtol = PEAK_XTOL * np.maximum(b - a, 1e-300)
    active = b - a > xtol
    golden = 0.5 * (3.0 - math.sqrt(5.0))
    for _ in range(MAX_ITERATIONS):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        ai, mi, bi, fai, fmi, fbi = a[idx], m[idx], b[idx], fa[idx], fm[idx], fb[idx]
        p = (mi - ai) ** 2 * (fmi - fbi) - (mi - bi) ** 2 * (fmi - fai)
        q = (mi - ai) * (fmi - fbi) - (mi - bi) * (fmi - fai)
        with np.errstate(divide="ignore", invalid="ignore"):
            xv = mi - 0.5 * p / q
        lo_gap, hi_gap = mi - ai, bi - mi
        gold = np.where(hi_gap > lo_gap, mi + golden * hi_gap, mi - golden * lo_gap)
        bad = ~(np.isfinite(xv) & (xv > ai) & (xv < bi)) | (np.abs(xv - mi) < 0.5 * xtol[idx])
        step_small = np.abs(xv - mi) <= xtol[idx]
        xv = np.where(bad, gold, xv)
        fv = fun(xv, idx)
        right = xv > mi
        better = fv >= fmi
        # Keep a bracket around the best point.
        na = np.where(right, np.where(better, mi, ai), np.where(better, ai, xv))
        nfa = np.where(right, np.where(better, fmi, fai), np.where(better, fai, fv))
        nb = np.where(right, np.where(better, bi, xv), np.where(better, mi, bi))
        nfb = np.where(right, np.where(better, fbi, fv), np.where(better, fmi, fbi))
        nm = np.where(better, xv, mi)
        nfm = np.where(better, fv, fmi)
        a[idx], fa[idx], b[idx], fb[idx], m[idx], fm[idx] = na, nfa, nb, nfb, nm, nfm
        done = (step_small & ~bad) | (nb - na <= xtol[idx])
        active[idx[done]] = False
    return m, fm


# --------------------------------------------------------------------------------------
# Path model: pieces, samples, curvature
# --------------------------------------------------------------------------------------


def _insert(x: np.ndarray, cut: np.ndarray) -> np.ndarray:
    """Interior points cutting each interval ``[x[j], x[j+1]]`` with ``cut[j]`` into
    :data:`SUBDIVISION` equal parts."""
    j = np.flatnonzero(cut)
    frac = np.arange(1, SUBDIVISION) / SUBDIVISION
    return (x[j, None] + (x[j + 1] - x[j])[:, None] * frac[None, :]).reshape(-1)


def _is_clothoid(segment: Any) -> bool:
    from planner.curves.clothoid import Clothoid

    return isinstance(segment, Clothoid)


def _sample_segment(segment: Any, s: np.ndarray):
    """Poses and curvature of a sampled segment at ``s``, subdivided until the heading agrees
    with the integrated curvature (:data:`HEADING_CONSISTENCY_TOLERANCE`)."""
    poses, kappa = _poses_and_curvature(segment, s)
    if _is_clothoid(segment):
        # Linear curvature: the trapezoid rule is exact, nothing can hide.
        return s, poses, kappa
    min_width = 1e-9 * max(float(s[-1] - s[0]), 1e-300)
    for _ in range(MAX_CONSISTENCY_ROUNDS):
        if s.size < 2:
            break
        h = np.diff(s)
        turn = wrap_angle(np.diff(poses[:, 2]))
        trapezoid = 0.5 * (kappa[:-1] + kappa[1:]) * h
        bad = (np.abs(turn - trapezoid) > HEADING_CONSISTENCY_TOLERANCE) & (h > min_width)
        if not bad.any():
            break
        new_s = _insert(s, bad)
        order = np.argsort(np.concatenate([s, new_s]), kind="stable")
        s = np.concatenate([s, new_s])[order]
        new_poses, new_kappa = _poses_and_curvature(segment, new_s)
        poses = np.concatenate([poses, new_poses])[order]
        kappa = np.concatenate([kappa, new_kappa])[order]
    return s, poses, kappa


def _peak_candidates(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sampled local maxima of ``a`` (the first point of a plateau) and, for each, an upper
    estimate of the true maximum in its bracket (sample + margin from second differences)."""
    n = a.size
    if n < 3:
        i = np.array([int(np.argmax(a))])
        return i, a[i] + (np.ptp(a) if n > 1 else 0.0)
    left = np.concatenate([[True], a[1:] > a[:-1]])
    right = np.concatenate([a[:-1] >= a[1:], [True]])
    idx = np.flatnonzero(left & right)
    d2 = np.abs(np.diff(a, 2))
    d2 = np.concatenate([d2[:1], d2, d2[-1:]])
    lo, hi = np.minimum(np.maximum(idx - 1, 0), n - 1), np.minimum(np.maximum(idx + 1, 0), n - 1)
    margin = PEAK_MARGIN_FACTOR * np.maximum(np.maximum(d2[lo], d2[idx]), d2[hi])
    return idx, a[idx] + margin


def _end_peak(fun: Callable[[np.ndarray], np.ndarray], end: float, inner: float):
    """Largest ``fun`` on the interval from ``end`` to ``inner``, where ``end`` is a path end.

    When ``fun`` falls from the end inward (over :data:`END_PEAK_STEP` of the interval) the
    end is the maximum.  Otherwise it samples the interval on :data:`END_PEAK_POINTS`
    points; an interior best point is refined by parabolic interpolation, a best point at
    the end narrows the interval toward the end (up to :data:`END_PEAK_ROUNDS` times, each
    shrinking it by the grid factor), since a peak closer to the end than one grid step would
    otherwise hide between two samples.
    """
    a, b = end, inner
    step = END_PEAK_STEP * (inner - end)
    f_end, f_next = (float(v) for v in fun(np.array([end, end + step])))
    best_x, best_f = end, f_end
    if f_next <= f_end:
        # Falling away from the end: the end is the local maximum (the usual case).
        return best_x, best_f
    for _ in range(END_PEAK_ROUNDS):
        x = np.linspace(a, b, END_PEAK_POINTS)
        f = fun(x)
        i = int(np.argmax(f))
        if f[i] > best_f:
            best_x, best_f = float(x[i]), float(f[i])
        if 0 < i < END_PEAK_POINTS - 1:
            xs, fs = _parabolic_maxima(
                lambda v, _idx: fun(v),
                x[i - 1 : i],
                x[i : i + 1],
                x[i + 1 : i + 2],
                f[i - 1 : i],
                f[i : i + 1],
                f[i + 1 : i + 2],
            )
            if fs[0] > best_f:
                best_x, best_f = float(xs[0]), float(fs[0])
            break
        if i != 0:
            break
        b = float(x[1])
    return best_x, best_f


def _curvature_in_own_parameter(segment: Any):
    """``(fun, to_u, from_u)``: ``|kappa|`` over a parameter ``u`` of ``segment`` and the maps
    between arc length and ``u``.

    A polynomial segment that offers ``curvature_at(t)``, ``parameter_at(s)`` and
    ``arc_length(t)`` is refined over ``t``: the maximum of ``|kappa|`` does not depend on the
    parametrisation, and every evaluation then skips an inverse arc-length solve.  Any other
    segment is refined over arc length itself.
    """
    if all(hasattr(segment, a) for a in ("curvature_at", "parameter_at", "arc_length")):

        def fun(t: np.ndarray) -> np.ndarray:
            return np.abs(_checked_curvature(segment, segment.curvature_at(t), t.size))

        def from_u(t: np.ndarray) -> np.ndarray:
            return np.asarray(segment.arc_length(t), dtype=float)

        return fun, segment.parameter_at, from_u

    def fun_s(x: np.ndarray) -> np.ndarray:
        return np.abs(_finite_curvature(segment, x))

    def identity(x: np.ndarray) -> np.ndarray:
        return x

    return fun_s, identity, identity


def _refine_peaks(segment: Any, s: np.ndarray, kabs: np.ndarray, level: float):
    """Refine the sampled maxima of ``|kappa|`` that could reach ``level``.

    Returns the refined peaks (local arc lengths, values) and an upper bound of
    ``max |kappa|`` on the segment.
    """
    idx, bound = _peak_candidates(kabs)
    refine = idx[bound >= level]
    n = s.size
    peak_s, peak_k = s[refine], kabs[refine]
    if refine.size and n >= 2:
        lo, hi = (
            np.minimum(np.maximum(refine - 1, 0), n - 1),
            np.minimum(np.maximum(refine + 1, 0), n - 1),
        )
        # An end sample brackets with itself on one side; the maximum lies in [lo, hi].
        mid = np.where(refine == 0, 0.5 * (s[0] + s[np.minimum(1, n - 1)]), s[refine])
        mid = np.where(refine == n - 1, 0.5 * (s[n - 1] + s[max(n - 2, 0)]), mid)

        fun, to_u, from_u = _curvature_in_own_parameter(segment)
        u = to_u(np.concatenate([s, mid]))
        su, mid_u = u[:n], u[n:]
        fmid = fun(mid_u)
        lo_u, hi_u, flo, fhi = su[lo], su[hi], kabs[lo], kabs[hi]
        # A bracket needs its middle value on top; otherwise the end sample is the maximum.
        ok = (fmid >= flo) & (fmid >= fhi) & (hi_u > lo_u)
        peak_s = peak_s.copy()
        peak_k = peak_k.copy()
        if ok.any():
            xs, fs = _parabolic_maxima(
                lambda v, _idx: fun(v), lo_u[ok], mid_u[ok], hi_u[ok], flo[ok], fmid[ok], fhi[ok]
            )
            better = fs > peak_k[ok]
            peak_s[np.flatnonzero(ok)[better]] = from_u(xs[better])
            peak_k[np.flatnonzero(ok)[better]] = fs[better]
        for j in np.flatnonzero(~ok & ((refine == 0) | (refine == n - 1))):
            # The end sample tops its interval's midpoint, yet a peak may sit between them,
            # right next to the end: look there before taking the end as the maximum.
            inner = su[1] if refine[j] == 0 else su[n - 2]
            x, f = _end_peak(fun, float(su[refine[j]]), float(inner))
            if f > peak_k[j]:
                peak_s[j], peak_k[j] = float(from_u(np.array([x]))[0]), f
    unrefined = bound[bound < level]
    kappa_bound = max(
        float(kabs.max()), float(peak_k.max(initial=0.0)), float(unrefined.max(initial=0.0))
    )
    return peak_s, peak_k, kappa_bound


def _tables(pieces: Sequence[_Piece]) -> tuple[_LineTable, _ArcTable]:
    li = [i for i, p in enumerate(pieces) if p.kind == "line"]
    ai = [i for i, p in enumerate(pieces) if p.kind == "arc"]

    def points(idx: list[int], which: str) -> np.ndarray:
        return np.array(
            [[getattr(pieces[i], which).x, getattr(pieces[i], which).y] for i in idx]
        ).reshape(-1, 2)

    lt = _LineTable(
        np.array(li, dtype=int),
        points(li, "start"),
        points(li, "end"),
        np.array([pieces[i].start.direction for i in li]).reshape(-1, 2),
        np.array([pieces[i].length for i in li], dtype=float),
    )
    at = _ArcTable.of(ai, [pieces[i].segment for i in ai], points(ai, "start"), points(ai, "end"))
    return lt, at


def _straighten(segment: Any) -> Any:
    """An arc so flat that it is a line to round-off, as that :class:`Line`.

    The closed forms place an arc's centre at ``1/kappa``; for ``|kappa|`` near 1e-20 that
    centre is beyond double precision and the nearest-point formulas lose every digit,
    while the arc deviates from its chord by the sagitta ``kappa L**2 / 8`` only.
    """
    if isinstance(segment, Arc):
        sagitta = abs(segment.curvature_value) * segment.length**2 / 8.0
        if sagitta <= FLAT_ARC_SAGITTA * max(1.0, segment.length):
            return Line(segment.start, segment.length)
    return segment


def _sampled_code(segment: Any) -> int:
    """How a segment that is neither a line nor an arc is sampled.  Exact types only: a
    subclass may override ``poses``, and then only its own ``poses`` can be trusted."""
    from planner.curves.clothoid import Clothoid
    from planner.curves.ph import PHQuintic

    if type(segment) is PHQuintic:
        return _PH
    if type(segment) is Clothoid:
        return _CLOTHOID
    return _GENERIC


def _make_sampler(segments: Sequence[Any], code: np.ndarray) -> _Sampler:
    n = len(segments)
    cp = np.zeros((n, 6, 2))
    s_coef = np.zeros((n, 6))
    clo = np.zeros((n, 5))
    w = np.zeros((n, 3), dtype=complex)
    for i in np.flatnonzero(code == _PH):
        seg = segments[i]
        cp[i] = seg.control_points
        s_coef[i] = seg.arc_length_coefficients
        w[i] = seg.preimage
    for i in np.flatnonzero(code == _CLOTHOID):
        seg = segments[i]
        clo[i] = (seg.start.x, seg.start.y, seg.start.heading, seg.kappa0, seg.sharpness)
    hodo = 5.0 * np.diff(cp, axis=1)
    accel = 4.0 * np.diff(hodo, axis=1)
    return _Sampler(tuple(segments), code, cp, hodo, accel, s_coef, clo, w)


@dataclass(frozen=True)
class _PieceEval:
    """Positions ``xy`` ``(N, 2)``, derivatives ``d1``, ``d2`` ``(N, 2)`` over the pieces' own
    parameters, headings and signed curvatures ``(N,)`` (``d2`` and ``kappa`` only when the
    second derivative was asked for)."""

    xy: np.ndarray
    d1: np.ndarray
    d2: np.ndarray
    heading: np.ndarray
    kappa: np.ndarray


def _evaluate_pieces(sp: _Sampler, pid: np.ndarray, u: np.ndarray, second: bool) -> _PieceEval:
    """Sampled pieces ``pid`` ``(N,)`` at their own parameters ``u`` ``(N,)``, all at once:
    PH quintics from their control points (the arithmetic of a Bézier curve, vectorised over
    pieces), clothoids by one batched call of the generalised Fresnel integrals (the
    arithmetic of :meth:`Clothoid.poses`), anything else by its own ``poses`` and
    ``curvature``."""
    n = u.size
    xy, d1, heading = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
    d2 = np.empty((n, 2)) if second else _EMPTY2
    kappa = np.empty(n) if second else _EMPTY
    code = sp.code[pid]
    m = code == _PH
    every = bool(m.all())
    if every and n <= _SCALAR_POINTS:
        few = _few_pieces(sp, pid, u, second)
        if few:
            return few
    if every or m.any():
        # All PH (the common case) needs no masks.
        i, t = (pid, u) if every else (pid[m], u[m])
        p = np.einsum("nk,nkd->nd", bernstein_basis(t, 5), np.take(sp.cp, i, axis=0))
        d = np.einsum("nk,nkd->nd", bernstein_basis(t, 4), np.take(sp.hodo, i, axis=0))
        h = np.arctan2(d[:, 1], d[:, 0])
        if second:
            a = np.einsum("nk,nkd->nd", bernstein_basis(t, 3), np.take(sp.accel, i, axis=0))
            sig2 = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]
            k = (d[:, 0] * a[:, 1] - d[:, 1] * a[:, 0]) / (sig2 * np.sqrt(sig2))
        if every:
            return _PieceEval(p, d, a if second else _EMPTY2, h, k if second else _EMPTY)
        xy[m], d1[m], heading[m] = p, d, h
        if second:
            d2[m], kappa[m] = a, k
    m = code == _CLOTHOID
    if m.any():
        from planner.curves.clothoid import generalized_fresnel

        c, s = sp.clo[pid[m]], u[m]
        z = generalized_fresnel(c[:, 4] * s * s, c[:, 3] * s, c[:, 2])
        xy[m, 0] = c[:, 0] + s * z.real
        xy[m, 1] = c[:, 1] + s * z.imag
        theta = c[:, 2] + s * (c[:, 3] + 0.5 * c[:, 4] * s)
        ct, st = np.cos(theta), np.sin(theta)
        d1[m, 0], d1[m, 1] = ct, st
        heading[m] = wrap_angle(theta)
        if second:
            k = c[:, 3] + c[:, 4] * s
            kappa[m] = k
            d2[m, 0], d2[m, 1] = -k * st, k * ct
    m = code == _GENERIC
    if m.any():
        for i in np.unique(pid[m]):
            where = np.flatnonzero(pid == i)
            seg = sp.segments[i]
            if second:
                poses, k = _poses_and_curvature(seg, u[where])
            else:
                poses = _finite_poses(seg, u[where])
            ct, st = np.cos(poses[:, 2]), np.sin(poses[:, 2])
            xy[where] = poses[:, :2]
            heading[where] = poses[:, 2]
            d1[where, 0], d1[where, 1] = ct, st
            if second:
                kappa[where] = k
                d2[where, 0], d2[where, 1] = -k * st, k * ct
    return _PieceEval(xy, d1, d2, heading, kappa)


def _arc_poly(b: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """``sum_k b[:, k] coef[:, k]`` for rows of six, in a fixed order (two interleaved
    partial sums, as numpy's ``einsum`` adds such rows), shared by :func:`_scalar_eval`."""
    p = b * coef
    return ((p[:, 0] + p[:, 2]) + p[:, 4]) + ((p[:, 1] + p[:, 3]) + p[:, 5])


def _arc_lengths(sp: _Sampler, pid: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Local arc lengths at own parameters: ``S(t)`` in closed form on PH pieces, ``u``
    itself elsewhere."""
    out = np.array(u, dtype=float)
    m = sp.code[pid] == _PH
    if m.any():
        out[m] = _arc_poly(bernstein_basis(u[m], 5), np.take(sp.s_coef, pid[m], axis=0))
    return out


@dataclass(frozen=True)
class _InverseTable:
    """The samples of a model's sampled pieces for the inverse arc length ``t(s)``: own
    parameters ``u``, local arc lengths ``s``, parametric speeds ``speed`` ``(N,)`` and
    search keys ``key = offset[piece] + s``, increasing over all pieces (consecutive pieces
    are one arc-length unit plus their length apart, so rounding never mixes them);
    ``first`` and ``count`` ``(P,)`` locate each piece's samples (count 0 for lines and
    arcs)."""

    u: np.ndarray
    s: np.ndarray
    speed: np.ndarray
    key: np.ndarray
    offset: np.ndarray
    first: np.ndarray
    count: np.ndarray


def _inverse_table(pieces: Sequence[_Piece], sampled: np.ndarray) -> _InverseTable:
    n = len(pieces)
    count = np.zeros(n, dtype=int)
    offset = np.zeros(n)
    first = np.zeros(n, dtype=int)
    if sampled.size == 0:
        return _InverseTable(_EMPTY, _EMPTY, _EMPTY, _EMPTY, offset, first, count)
    count[sampled] = [pieces[i].s.size for i in sampled]
    last = np.array([abs(float(pieces[i].s[-1])) if pieces[i].s.size else 0.0 for i in sampled])
    offset[sampled] = np.concatenate([[0.0], np.cumsum(last + 1.0)[:-1]])
    first[sampled] = np.concatenate([[0], np.cumsum(count[sampled])[:-1]])
    s = np.concatenate([pieces[i].s for i in sampled])
    key = np.repeat(offset[sampled], count[sampled]) + s
    return _InverseTable(
        np.concatenate([pieces[i].u for i in sampled]),
        s,
        np.concatenate([pieces[i].speed for i in sampled]),
        key,
        offset,
        first,
        count,
    )


def _parameters(model: _Model, pid: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Own parameters at local arc lengths ``s``: on PH pieces the root of ``S(t) = s``
    (Newton in the bracket of two samples, to :data:`INVERSE_XTOL`), elsewhere ``s``.

    All queries at once: one search in the model's sample keys finds every bracket; cubic
    Hermite interpolation of ``t(s)`` (slopes ``1 / sigma`` at the samples) starts Newton
    within ``~h**4`` of the root, so one or two steps reach rounding."""
    sp, tab = model.sampler, model.inverse
    is_ph = sp.code[pid] == _PH
    every = bool(is_ph.all())
    if every:
        ids, sm = pid, s
    else:
        m = np.flatnonzero(is_ph)
        if m.size == 0:
            return np.array(s, dtype=float)
        ids, sm = pid[m], s[m]
    lo, n = tab.first[ids], tab.count[ids]
    hi = lo + np.maximum(n - 2, 0)
    ss = np.minimum(np.maximum(sm, tab.s[lo]), tab.s[lo + n - 1])
    k = np.searchsorted(tab.key, tab.offset[ids] + ss, side="right") - 1
    k = np.minimum(np.maximum(k, lo), hi)
    # The keys round the arc lengths: step onto the neighbour where that crossed a sample.
    k = np.where((tab.s[k] > ss) & (k > lo), k - 1, k)
    k = np.where((tab.s[k + 1] < ss) & (k < hi), k + 1, k)
    sa, sb, ua, ub = tab.s[k], tab.s[k + 1], tab.u[k], tab.u[k + 1]
    va, vb = sa - ss, sb - ss
    hs = sb - sa
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.where(hs > 0.0, (ss - sa) / hs, 0.0)
        x1 = 1.0 - x
        h00, h10 = (1.0 + 2.0 * x) * x1**2, x * x1**2
        h01, h11 = x * x * (3.0 - 2.0 * x), x * x * (x - 1.0)
        guess = h00 * ua + h01 * ub + hs * (h10 / tab.speed[k] + h11 / tab.speed[k + 1])
    t = np.where(va == 0.0, ua, ub)
    solve = (va != 0.0) & (vb != 0.0)
    if solve.all():
        t = _inverse_newton(sp, ids, ss, ua, ub, guess)
    elif solve.any():
        j = np.flatnonzero(solve)
        t[j] = _inverse_newton(sp, ids[j], ss[j], ua[j], ub[j], guess[j])
    if every:
        return t
    out = np.array(s, dtype=float)
    out[m] = t
    return out


def _inverse_newton(
    sp: _Sampler, ids: np.ndarray, target: np.ndarray, a: np.ndarray, b: np.ndarray, x0
) -> np.ndarray:
    """Roots of ``S(t) - target`` on PH pieces ``ids`` in brackets ``[a, b]`` (``S`` is
    increasing: negative at ``a``, positive at ``b``) by Newton's method from ``x0`` with
    bisection when a step leaves the bracket; stops at steps below :data:`INVERSE_XTOL`
    (``t`` is in ``[0, 1]``) and returns the last evaluated iterate (as :func:`_newton`).

    A first step ``d`` from a close start is final when quadratic convergence already puts
    its result within :data:`INVERSE_XTOL` / :data:`INVERSE_CERTIFY_MARGIN` of the root:
    the next error is ``|S''| d**2 / (2 S')`` to first order, so the step that the second
    evaluation would compute is below the stopping tolerance and that evaluation is
    skipped."""
    a, b = a.copy(), b.copy()
    x = np.where(np.isfinite(x0) & (x0 >= a) & (x0 <= b), x0, 0.5 * (a + b))
    out = x.copy()
    coef, w = np.take(sp.s_coef, ids, axis=0), np.take(sp.w, ids, axis=0)
    act = np.arange(x.size)
    for rnd in range(MAX_ITERATIONS):
        xi = x[act]
        v = _arc_poly(bernstein_basis(xi, 5), coef[act]) - target[act]
        u = 1.0 - xi
        ww = w if rnd == 0 else w[act]
        z = ww[:, 0] * (u * u) + ww[:, 1] * (2.0 * u * xi) + ww[:, 2] * (xi * xi)
        dv = z.real**2 + z.imag**2
        out[act] = xi
        below = v < 0.0
        ai = np.where(below, xi, a[act])
        bi = np.where(below, b[act], xi)
        a[act], b[act] = ai, bi
        with np.errstate(divide="ignore", invalid="ignore"):
            step = v / dv
        new = xi - step
        done = (v == 0.0) | (np.abs(step) <= INVERSE_XTOL) | (bi - ai <= INVERSE_XTOL)
        inside = np.isfinite(new) & (new > ai) & (new < bi)
        if rnd == 0:
            # sigma' = 2 Re(conj(w) w'): the curvature of S that bounds the next error.
            dz = 2.0 * ((ww[:, 1] - ww[:, 0]) * u + (ww[:, 2] - ww[:, 1]) * xi)
            slope = 2.0 * np.abs((np.conj(z) * dz).real)
            with np.errstate(invalid="ignore"):
                certain = (
                    inside
                    & ~done
                    & (INVERSE_CERTIFY_MARGIN * slope * step * step <= 2.0 * dv * INVERSE_XTOL)
                )
            out[certain] = new[certain]
            done |= certain
        x[act] = np.where(inside, new, 0.5 * (ai + bi))
        act = act[~done]
        if act.size == 0:
            break
    return out


def _uniform(extent: float, span: float, spacing: float) -> np.ndarray:
    """Own parameters ``(n + 1,)`` on ``[0, span]``: ``n >= MIN_SAMPLES_PER_SEGMENT`` equal
    steps, each at most ``spacing`` long in arc length when the whole ``[0, span]`` is at
    most ``extent`` long (the arc length, or a bound of it)."""
    if span <= 0.0:
        return np.zeros(1)
    steps = extent / spacing if spacing > 0.0 else math.inf
    n = (
        MIN_SAMPLES_PER_SEGMENT
        if not math.isfinite(steps)
        else max(MIN_SAMPLES_PER_SEGMENT, math.ceil(steps))
    )
    # linspace's own arithmetic (step times index from 0, the end set exactly) without its
    # call overhead, which is most of the cost at these sizes.
    out = np.arange(n + 1) * (span / n)
    out[-1] = span
    return out


def _consistent(sp: _Sampler, i: int, u, s, ev: _PieceEval):
    """Subdivide a PH piece's samples until the heading change of every interval agrees
    with the trapezoidal integral of the curvature (:data:`HEADING_CONSISTENCY_TOLERANCE`)."""
    xy, d1, d2, heading, kappa = ev.xy, ev.d1, ev.d2, ev.heading, ev.kappa
    min_width = 1e-9 * max(float(u[-1] - u[0]), 1e-300)
    for _ in range(MAX_CONSISTENCY_ROUNDS):
        if u.size < 2:
            break
        turn = wrap_angle(np.diff(heading))
        trapezoid = 0.5 * (kappa[:-1] + kappa[1:]) * np.diff(s)
        bad = (np.abs(turn - trapezoid) > HEADING_CONSISTENCY_TOLERANCE) & (np.diff(u) > min_width)
        if not bad.any():
            break
        new_u = _insert(u, bad)
        pid = np.full(new_u.size, i)
        new = _evaluate_pieces(sp, pid, new_u, True)
        order = np.argsort(np.concatenate([u, new_u]), kind="stable")
        u = np.concatenate([u, new_u])[order]
        s = np.concatenate([s, _arc_lengths(sp, pid, new_u)])[order]
        xy = np.concatenate([xy, new.xy])[order]
        d1 = np.concatenate([d1, new.d1])[order]
        d2 = np.concatenate([d2, new.d2])[order]
        heading = np.concatenate([heading, new.heading])[order]
        kappa = np.concatenate([kappa, new.kappa])[order]
    return u, s, _PieceEval(xy, d1, d2, heading, kappa)


def _ph_peaks(
    sp: _Sampler, items: Sequence[tuple[int, np.ndarray, np.ndarray, np.ndarray]], level: float
) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """:func:`_refine_peaks` for PH pieces ``(i, u, s, |kappa|)``, all refined at once over
    their own parameter ``t`` (the maximum of ``|kappa|`` does not depend on the
    parametrisation)."""

    def kabs(pid: np.ndarray, t: np.ndarray) -> np.ndarray:
        d = np.einsum("nk,nkd->nd", bernstein_basis(t, 4), np.take(sp.hodo, pid, axis=0))
        a = np.einsum("nk,nkd->nd", bernstein_basis(t, 3), np.take(sp.accel, pid, axis=0))
        sig2 = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]
        return np.abs(d[:, 0] * a[:, 1] - d[:, 1] * a[:, 0]) / (sig2 * np.sqrt(sig2))

    rows = []
    for _i, u, _s, ka in items:
        idx, bound = _peak_candidates(ka)
        refine = idx[bound >= level]
        n = u.size
        lo, hi = (
            np.minimum(np.maximum(refine - 1, 0), n - 1),
            np.minimum(np.maximum(refine + 1, 0), n - 1),
        )
        # An end sample brackets with itself on one side; the maximum lies in [lo, hi].
        mid = np.where(refine == 0, 0.5 * (u[0] + u[np.minimum(1, n - 1)]), u[refine])
        mid = np.where(refine == n - 1, 0.5 * (u[n - 1] + u[max(n - 2, 0)]), mid)
        rows.append((refine, lo, hi, mid, bound[bound < level]))
    pid = np.concatenate(
        [np.full(r[0].size, it[0]) for r, it in zip(rows, items, strict=True)]
    ).astype(int)
    mid = np.concatenate([r[3] for r in rows])
    fmid = kabs(pid, mid) if mid.size else _EMPTY
    lo_u = np.concatenate([it[1][r[1]] for r, it in zip(rows, items, strict=True)])
    hi_u = np.concatenate([it[1][r[2]] for r, it in zip(rows, items, strict=True)])
    flo = np.concatenate([it[3][r[1]] for r, it in zip(rows, items, strict=True)])
    fhi = np.concatenate([it[3][r[2]] for r, it in zip(rows, items, strict=True)])
    peak_u = np.concatenate([it[1][r[0]] for r, it in zip(rows, items, strict=True)])
    peak_k = np.concatenate([it[3][r[0]] for r, it in zip(rows, items, strict=True)])
    # A bracket needs its middle value on top; otherwise the end sample is the maximum.
    ok = (fmid >= flo) & (fmid >= fhi) & (hi_u > lo_u)
    if ok.any():
        pok = pid[ok]
        xs, fs = _parabolic_maxima(
            lambda v, idx: kabs(pok[idx], v),
            lo_u[ok],
            mid[ok],
            hi_u[ok],
            flo[ok],
            fmid[ok],
            fhi[ok],
        )
        better = fs > peak_k[ok]
        j = np.flatnonzero(ok)[better]
        peak_u[j], peak_k[j] = xs[better], fs[better]
    refine_all = np.concatenate([r[0] for r in rows]).astype(int)
    own_u = {int(it[0]): it[1] for it in items}
    sizes = np.concatenate(
        [np.full(r[0].size, it[1].size) for r, it in zip(rows, items, strict=True)]
    )
    for j in np.flatnonzero(~ok & ((refine_all == 0) | (refine_all == sizes - 1))):
        # The end sample tops its interval's midpoint, yet a peak may sit between them,
        # right next to the end: look there before taking the end as the maximum.
        u = own_u[int(pid[j])]
        inner = u[1] if refine_all[j] == 0 else u[-2]
        x, f = _end_peak(
            lambda v, p=pid[j]: kabs(np.full(v.size, p), v), float(u[refine_all[j]]), float(inner)
        )
        if f > peak_k[j]:
            peak_u[j], peak_k[j] = x, f
    peak_s = _arc_lengths(sp, pid, peak_u)
    out = []
    start = 0
    for (refine, _lo, _hi, _mid, unrefined), (_i, _u, _s, ka) in zip(rows, items, strict=True):
        stop = start + refine.size
        ps, pk = peak_s[start:stop], peak_k[start:stop]
        bound = max(float(ka.max()), float(pk.max(initial=0.0)), float(unrefined.max(initial=0.0)))
        out.append((ps, pk, bound))
        start = stop
    return out


def _unit_roots_batch(coef: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Real roots in ``[0, 1]`` of polynomials with ascending coefficients ``coef``
    ``(K, d + 1)``, as eigenvalues of their companion matrices (one batched solve per
    degree).

    Leading coefficients below :data:`PH_DEGREE_DROP_RTOL` of a row's largest are rounding
    of a cancellation (the degree has dropped) and are left out.  Returns ``roots``
    ``(K, d)`` (``nan`` for a root that is not real or not in ``[0, 1]``) and ``ok``
    ``(K,)``, False for non-finite coefficients.
    """
    from planner.curves.ph import ROOT_IMAG_TOL

    k, d = coef.shape[0], coef.shape[1] - 1
    scale = np.abs(coef).max(axis=1, initial=0.0)
    ok = np.isfinite(scale)
    big = np.abs(coef) > PH_DEGREE_DROP_RTOL * scale[:, None]
    degree = np.where(big.any(axis=1), d - np.argmax(big[:, ::-1], axis=1), 0)
    real = np.full((k, d), np.nan)
    for deg in np.unique(degree[ok & (degree > 0)]):
        rows = np.flatnonzero(ok & (degree == deg))
        c = coef[rows, : deg + 1]
        comp = np.zeros((rows.size, deg, deg))
        comp[:, np.arange(1, deg), np.arange(deg - 1)] = 1.0
        comp[:, 0, :] = -c[:, deg - 1 :: -1] / c[:, deg : deg + 1]
        ev = np.linalg.eigvals(comp)
        real[rows, :deg] = np.where(np.abs(ev.imag) <= ROOT_IMAG_TOL, ev.real, np.nan)
    with np.errstate(invalid="ignore"):
        inside = (real > -1e-9) & (real < 1.0 + 1e-9)
    return np.where(inside, np.minimum(np.maximum(real, 0.0), 1.0), np.nan), ok


def _ph_power_forms(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ascending power-basis coefficients of ``q = Im(conj(w) w')`` ``(K, 3)`` and of
    ``sigma = |w|**2`` ``(K, 5)`` for preimages ``w`` ``(K, 3)`` (the forms of
    :func:`planner.curves.ph.curvature_critical_parameters`, vectorised; root locations
    only, values are evaluated in Bernstein form)."""
    a = w[:, 0]
    b = 2.0 * (w[:, 1] - w[:, 0])
    c = w[:, 0] - 2.0 * w[:, 1] + w[:, 2]
    ac, bc = np.conj(a), np.conj(b)
    q = np.column_stack([(ac * b).imag, 2.0 * (ac * c).imag, (bc * c).imag])
    s = np.column_stack(
        [
            np.abs(a) ** 2,
            2.0 * (ac * b).real,
            np.abs(b) ** 2 + 2.0 * (ac * c).real,
            2.0 * (bc * c).real,
            np.abs(c) ** 2,
        ]
    )
    return q, s


def _ph_sigma(sp: _Sampler, pid: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Parametric speed ``|w(t)|**2`` of PH pieces ``pid`` at ``t`` (Bernstein form)."""
    return _ph_sigma_w(np.take(sp.w, pid, axis=0), t)


def _ph_sigma_w(w: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Parametric speed ``|w(t)|**2`` for preimages ``w`` ``(N, 3)`` at ``t`` ``(N,)``."""
    u = 1.0 - t
    z = w[:, 0] * (u * u) + w[:, 1] * (2.0 * u * t) + w[:, 2] * (t * t)
    return z.real**2 + z.imag**2


@dataclass(frozen=True)
class _PHRoots:
    """Closed-form critical points of the PH pieces ``ids`` of one sampler: ``max sigma``
    (``speed_peak``, ``inf`` where unavailable), the stationary points of ``sigma``
    (``slow`` ``(K, 3)``, ``nan`` padded, available where ``slow_ok``) and the roots of
    ``kappa'`` in ``[0, 1]`` (``crit`` ``(K, 5)``, available where ``crit_ok``)."""

    ids: np.ndarray
    speed_peak: np.ndarray
    slow: np.ndarray
    slow_ok: np.ndarray
    crit: np.ndarray
    crit_ok: np.ndarray


def _ph_roots(samplers: Sequence[_Sampler], curvature: bool = True) -> list[_PHRoots]:
    """:class:`_PHRoots` of the PH pieces of every sampler, from one batched
    companion-matrix solve (the roots of each polynomial do not depend on the batch).

    ``sigma'`` is a cubic, ``kappa'`` vanishes where ``q' sigma - 2 q sigma'`` (degree 5)
    does, with ``kappa = 2 q / sigma**2`` (see :func:`_ph_exact_peaks`); the cubics are
    solved in the same call, padded with exact zeros (a zero leading coefficient is a
    dropped degree, so they are solved as cubics).  Without ``curvature`` only ``sigma'`` is
    solved (``crit`` is then all ``nan``, unavailable)."""
    ids = [np.flatnonzero(sp.code == _PH) for sp in samplers]
    sizes = [i.size for i in ids]
    if sum(sizes) == 0:
        z = np.zeros(0, dtype=bool)
        return [_PHRoots(i, _EMPTY, np.zeros((0, 3)), z, np.zeros((0, 5)), z) for i in ids]
    w = np.concatenate([sp.w[i] for sp, i in zip(samplers, ids, strict=True)])
    q, s = _ph_power_forms(w)
    k = w.shape[0]
    cubic = np.zeros((k, 6))
    cubic[:, :4] = s[:, 1:] * np.arange(1.0, 5.0)
    if curvature:
        from planner.curves.ph import curvature_critical_coefficients

        crit = np.column_stack(curvature_critical_coefficients(q.T, s.T))
        roots, ok = _unit_roots_batch(np.concatenate([cubic, crit]))
        crit_roots, crit_ok = roots[k:], ok[k:]
    else:
        roots, ok = _unit_roots_batch(cubic)
        crit_roots, crit_ok = np.full((k, 5), np.nan), np.zeros(k, dtype=bool)
    slow, slow_ok = roots[:k, :3], ok[:k]
    # max sigma: at an end or a stationary point.
    t = np.column_stack([np.zeros(k), np.ones(k), slow])
    sig = _ph_sigma_w(np.repeat(w, t.shape[1], axis=0), np.nan_to_num(t.reshape(-1)))
    peak = np.where(np.isnan(t), -np.inf, sig.reshape(t.shape)).max(axis=1)
    speed_peak = np.where(slow_ok, peak, np.inf)
    slow = np.where(slow_ok[:, None], slow, np.nan)
    out = []
    start = 0
    for i, n in zip(ids, sizes, strict=True):
        part = slice(start, start + n)
        start += n
        out.append(
            _PHRoots(
                i, speed_peak[part], slow[part], slow_ok[part], crit_roots[part], crit_ok[part]
            )
        )
    return out


def _ph_kabs(sp: _Sampler, pid: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``|kappa|`` of PH pieces ``pid`` at ``t`` from the control points (the arithmetic of
    the samples)."""
    d = np.einsum("nk,nkd->nd", bernstein_basis(t, 4), np.take(sp.hodo, pid, axis=0))
    a = np.einsum("nk,nkd->nd", bernstein_basis(t, 3), np.take(sp.accel, pid, axis=0))
    sig2 = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]
    return np.abs(d[:, 0] * a[:, 1] - d[:, 1] * a[:, 0]) / (sig2 * np.sqrt(sig2))


def _ph_exact_peaks(
    sp: _Sampler,
    roots_of: _PHRoots,
    samples: Mapping[int, tuple[np.ndarray, np.ndarray, _PieceEval]],
) -> dict[int, tuple[np.ndarray, np.ndarray, float]]:
    """Every critical point of ``kappa`` of the PH pieces ``ids`` in closed form.

    ``kappa = 2 q / sigma**2`` with ``q`` of degree 2 and ``sigma`` of degree 4, so
    ``kappa'`` vanishes where ``q' sigma - 2 q sigma'`` (degree 5) does: its real roots in
    ``[0, 1]``, the ends and the stationary points ``slow`` of ``sigma`` are the knots
    between which ``kappa`` is monotone, so ``max |kappa|`` and every stretch above a limit
    are exact on them (no sampling, no refinement).  Returns ``{piece: (local arc lengths,
    |kappa|, max |kappa|)}`` for the pieces where that holds; a piece is left out (and
    analysed from its samples instead) when its degree drops, when it comes to a stop
    (``w = 0`` to :data:`~planner.curves.ph.STATIONARY_RTOL`, unbounded curvature), or when
    its sampled curvature is not monotone between the computed critical points (a root
    lost by the eigenvalue solver; rounding below :data:`PH_MONOTONE_RTOL` of the largest
    ``|kappa|`` aside).
    """
    from planner.curves.ph import STATIONARY_RTOL

    ids, slow, slow_ok = roots_of.ids, roots_of.slow, roots_of.slow_ok
    roots, ok = roots_of.crit, roots_of.crit_ok.copy()
    w = sp.w[ids]
    # A stop of the curve sits at a minimum of sigma: no curvature bound there.
    k = ids.size
    sig_slow = np.where(
        np.isnan(slow),
        np.inf,
        _ph_sigma(sp, np.repeat(ids, slow.shape[1]), np.nan_to_num(slow.reshape(-1))).reshape(
            slow.shape
        ),
    )
    stop = sig_slow.min(axis=1, initial=np.inf) <= STATIONARY_RTOL * np.abs(w).sum(axis=1) ** 2
    ok &= slow_ok & ~stop
    t = np.column_stack([np.zeros(k), np.ones(k), roots, slow])
    t = np.sort(np.where(np.isnan(t), np.inf, t), axis=1)
    out: dict[int, tuple[np.ndarray, np.ndarray, float]] = {}
    passed: list[tuple[int, np.ndarray, float]] = []
    for row in np.flatnonzero(ok):
        i = int(ids[row])
        tt = t[row][np.isfinite(t[row])]
        kappa = samples[i][2].kappa
        u = samples[i][0]
        # Between consecutive critical points the samples must be monotone in kappa.
        r = roots[row][np.isfinite(roots[row])]
        r.sort()
        left = np.searchsorted(r, u[:-1], side="right")
        right = np.searchsorted(r, u[1:], side="left")
        free = left == right
        dk = np.diff(kappa)
        kmax = float(np.abs(kappa).max(initial=0.0))
        noise = PH_MONOTONE_RTOL * kmax
        up = free & (dk > noise)
        down = free & (dk < -noise)
        if up.any() and down.any():
            seen_up = np.zeros(r.size + 1, dtype=bool)
            seen_down = np.zeros(r.size + 1, dtype=bool)
            seen_up[left[up]] = True
            seen_down[left[down]] = True
            if (seen_up & seen_down).any():
                continue
        passed.append((i, tt, kmax))
    if passed:
        # |kappa| at every knot of every piece that passed, in one evaluation.
        knots = np.concatenate([tt for _i, tt, _k in passed])
        pid = np.concatenate([np.full(tt.size, i) for i, tt, _k in passed])
        pk_all = _ph_kabs(sp, pid, knots)
        start = 0
        for i, tt, sampled_max in passed:
            pk = pk_all[start : start + tt.size]
            start += tt.size
            if np.all(np.isfinite(pk)):
                out[i] = (tt, pk, max(sampled_max, float(pk.max())))
    if out:
        pid = np.concatenate([np.full(v[0].size, i) for i, v in out.items()])
        ps = _arc_lengths(sp, pid, np.concatenate([v[0] for v in out.values()]))
        start = 0
        for i, (tt, pk, bound) in list(out.items()):
            out[i] = (ps[start : start + tt.size], pk, bound)
            start += tt.size
    return out


def _speed_acc(code: int, kappa_bound: float, d1, d2, kappa) -> dict[str, np.ndarray]:
    """``speed = |dp/du|`` and ``acc``, a bound of ``|d2p/du2|`` at samples: measured on PH
    pieces, ``|kappa|`` on clothoids (linear curvature: its ends bound every interval), the
    piece's curvature bound on segments known only through ``poses``."""
    if code == _PH:
        return {"speed": np.hypot(d1[:, 0], d1[:, 1]), "acc": np.hypot(d2[:, 0], d2[:, 1])}
    ones = np.ones(d1.shape[0])
    if code == _CLOTHOID:
        return {"speed": ones, "acc": np.abs(kappa)}
    return {"speed": ones, "acc": np.full(d1.shape[0], kappa_bound)}


@dataclass(frozen=True)
class _PathParts:
    """A path's primitive segments (flat arcs straightened), their lengths, sampling codes
    and sampler."""

    segments: list[Any]
    lengths: list[float]
    code: np.ndarray
    sampler: _Sampler


def _path_parts(path: Any) -> _PathParts:
    segments = [_straighten(seg) for seg in flatten(path)]
    lengths = [float(seg.length) for seg in segments]
    for i, (seg, length) in enumerate(zip(segments, lengths, strict=True)):
        if not (math.isfinite(length) and length >= 0.0):
            raise ValueError(
                f"segment {i} ({type(seg).__name__}) has length {length!r}; expected >= 0"
            )
    code = np.array(
        [-1 if isinstance(seg, Line | Arc) else _sampled_code(seg) for seg in segments], dtype=int
    )
    return _PathParts(segments, lengths, code, _make_sampler(segments, code))


def _build_model(
    path: Any,
    grid_s: np.ndarray,
    kappa_level: float,
    spacing: float = math.inf,
    need_kappa: bool = True,
    reach: tuple[np.ndarray, np.ndarray, bool] | None = None,
    parts: _PathParts | None = None,
    roots: _PHRoots | None = None,
) -> _Model:
    """Split ``path`` into pieces, evaluate it at the sorted global arc lengths ``grid_s``
    (which start at 0 and end at its length) and sample the non-closed-form pieces over
    their own parameters (at least :data:`MIN_SAMPLES_PER_SEGMENT` intervals, at most
    ``spacing`` apart in arc length).

    With ``need_kappa`` the curvature is analysed as well: the samples are made consistent
    with it and the peaks that could reach ``kappa_level`` or the path's largest sampled
    ``|kappa|`` are refined.  Without, only what the clearance bounds need is computed
    (their bounds rest on the parametrisation's derivatives; segments sampled through their
    own ``poses`` still need a curvature bound and are always analysed).

    ``reach = (centers (M, 2), rho (M,), minimum)`` (only without ``need_kappa``) says that
    only the stretches within ``rho`` of a centre matter (with ``minimum`` also those that
    could hold the nearest point to a centre).  PH and clothoid pieces are then evaluated at
    their chunk ends first; a chunk that provably stays farther away keeps only its two
    ends (one interval, pruned again by :func:`_nearest_closed`), the others all their
    samples.  The samples kept are those of the full grid, so nothing else changes.

    ``parts`` (:func:`_path_parts` of ``path``) and ``roots`` (its PH pieces' closed-form
    critical points) may be given when several models are built at once (:func:`_fleet`
    solves the roots of all of them in one batch).
    """
    parts = _path_parts(path) if parts is None else parts
    segments, lengths, code, sp = parts.segments, parts.lengths, parts.code, parts.sampler
    offsets = np.concatenate([[0.0], np.cumsum(lengths)])
    total = float(offsets[-1])
    grid_s = np.minimum(np.asarray(grid_s, dtype=float), total)

    # PH quintics and clothoids: every sample of every such piece in one batched evaluation.
    fast = np.flatnonzero((code == _PH) | (code == _CLOTHOID))
    speed_max = np.ones(len(segments))
    speed_min = np.ones(len(segments))
    accel_max = np.zeros(len(segments))
    jerk_max = np.zeros(len(segments))
    own: dict[int, np.ndarray] = {}
    ph_ids = np.flatnonzero(code == _PH)
    if ph_ids.size:
        roots = _ph_roots([sp], need_kappa)[0] if roots is None else roots
        # The exact largest speed spaces the samples (the hull bound can be 2-4 times it).
        speed_peak = roots.speed_peak
        peak_of = dict(zip(ph_ids.tolist(), speed_peak.tolist(), strict=True))
        # Convex hull property of the Bernstein forms of sigma = |r'| and of r'' (all PH
        # pieces at once).
        sig = np.array([segments[i].speed_coefficients for i in ph_ids], dtype=float)
        hodo, acc2, cp = sp.hodo[ph_ids], sp.accel[ph_ids], sp.cp[ph_ids]
        speed_max[ph_ids] = np.minimum(
            sig.max(axis=1), np.hypot(hodo[..., 0], hodo[..., 1]).max(axis=1)
        )
        speed_min[ph_ids] = np.maximum(0.0, sig.min(axis=1))
        accel_max[ph_ids] = np.hypot(acc2[..., 0], acc2[..., 1]).max(axis=1)
        # The third derivative is quadratic, control points 60 x third differences.
        jerk = 60.0 * np.diff(cp, 3, axis=1)
        jerk_max[ph_ids] = np.hypot(jerk[..., 0], jerk[..., 1]).max(axis=1)
    for i in fast:
        seg = segments[i]
        if code[i] == _PH:
            own[i] = _uniform(min(float(speed_max[i]), peak_of[int(i)]), 1.0, spacing)
        else:
            accel_max[i] = max(abs(seg.kappa0), abs(seg.kappa1))
            own[i] = _uniform(lengths[i], lengths[i], spacing)
    chunk_ends: dict[int, np.ndarray] = {}
    if reach is not None and not need_kappa and fast.size:
        own, chunk_ends = _prune_grids(sp, fast, own, reach)
    samples: dict[int, tuple[np.ndarray, np.ndarray, _PieceEval]] = {}
    if fast.size:
        pid = np.concatenate([np.full(own[i].size, i) for i in fast])
        u_all = np.concatenate([own[i] for i in fast])
        ev = _evaluate_pieces(sp, pid, u_all, True)
        s_all = _arc_lengths(sp, pid, u_all)
        start = 0
        for i in fast:
            stop = start + own[i].size
            part = slice(start, stop)
            samples[i] = (
                u_all[part],
                s_all[part],
                _PieceEval(ev.xy[part], ev.d1[part], ev.d2[part], ev.heading[part], ev.kappa[part]),
            )
            start = stop
    generic: dict[int, tuple] = {}
    best = 0.0
    for i, seg in enumerate(segments):
        if isinstance(seg, Arc):
            best = max(best, abs(seg.curvature_value))
        elif code[i] == _GENERIC:
            s0 = _uniform(lengths[i], lengths[i], spacing)
            s, poses, kappa = _sample_segment(seg, s0)
            generic[i] = (s, poses, kappa)
            best = max(best, float(np.abs(kappa).max()))
        elif code[i] >= 0:
            best = max(best, float(np.abs(samples[i][2].kappa).max()))
    ph_peaks: dict[int, tuple[np.ndarray, np.ndarray, float]] = {}
    if need_kappa and ph_ids.size:
        # Closed-form critical points; pieces where they are not available are sampled
        # consistently and their sampled peaks refined.
        ph_peaks = _ph_exact_peaks(sp, roots, samples)
        for i in ph_ids:
            if int(i) not in ph_peaks:
                samples[i] = _consistent(sp, i, *samples[i])
    level = min(best, kappa_level)
    rest = [int(i) for i in ph_ids if int(i) not in ph_peaks] if need_kappa else []
    if rest:
        items = [(i, samples[i][0], samples[i][1], np.abs(samples[i][2].kappa)) for i in rest]
        for i, res in zip(rest, _ph_peaks(sp, items, level), strict=True):
            ph_peaks[i] = res
    pieces = []
    for i, (seg, length) in enumerate(zip(segments, lengths, strict=True)):
        ends = {
            "segment": seg,
            "offset": float(offsets[i]),
            "length": length,
            "start": seg.start,
        }
        if code[i] < 0:
            k = abs(seg.curvature_value) if isinstance(seg, Arc) else 0.0
            pieces.append(
                _Piece(
                    **ends,
                    kind="arc" if isinstance(seg, Arc) else "line",
                    u=_EMPTY,
                    s=_EMPTY,
                    xy=_EMPTY2,
                    d1=_EMPTY2,
                    heading=_EMPTY,
                    kappa=_EMPTY,
                    peak_s=_EMPTY,
                    peak_k=_EMPTY,
                    kappa_max=k,
                    kappa_bound=k,
                    speed=_EMPTY,
                    acc=_EMPTY,
                    accel_max=k,
                )
            )
            continue
        if code[i] == _GENERIC:
            s, poses, kappa = generic[i]
            u, xy, heading = s, poses[:, :2], poses[:, 2]
            d1 = np.column_stack([np.cos(heading), np.sin(heading)])
            d2 = _EMPTY2
        else:
            u, s, ev = samples[i]
            xy, d1, d2, heading, kappa = ev.xy, ev.d1, ev.d2, ev.heading, ev.kappa
        kabs = np.abs(kappa)
        if code[i] == _CLOTHOID or (code[i] == _GENERIC and _is_clothoid(seg)):
            # Linear curvature: the maximum is at an end, exactly.
            end_k = np.abs(np.array([seg.kappa0, seg.kappa0 + seg.sharpness * seg.length]))
            j = int(np.argmax(end_k))
            peak_s, peak_k, bound = np.array([(0.0, length)[j]]), end_k[j : j + 1], end_k[j]
        elif code[i] == _PH:
            if need_kappa:
                peak_s, peak_k, bound = ph_peaks[i]
            else:
                peak_s, peak_k, bound = _EMPTY, _EMPTY, math.inf
        else:
            peak_s, peak_k, bound = _refine_peaks(seg, s, kabs, level)
        kmax = max(float(kabs.max()), float(peak_k.max(initial=0.0)))
        kbound = max(float(bound), kmax)
        pieces.append(
            _Piece(
                **ends,
                kind="sampled",
                u=u,
                s=s,
                xy=xy,
                d1=d1,
                heading=heading,
                kappa=kappa,
                peak_s=peak_s,
                peak_k=peak_k,
                kappa_max=kmax,
                kappa_bound=kbound,
                **_speed_acc(code[i], kbound, d1, d2, kappa),
                speed_max=float(speed_max[i]),
                speed_min=float(speed_min[i]),
                accel_max=float(accel_max[i]) if code[i] != _GENERIC else kbound,
                jerk_max=float(jerk_max[i]),
            )
        )
    lines, arcs = _tables(pieces)
    codes = {"line": 0, "arc": 1, "sampled": 2}
    sampled = np.flatnonzero(code >= 0)
    counts = [pieces[i].s.size for i in sampled]
    model = _Model(
        path,
        tuple(pieces),
        offsets,
        total,
        grid_s,
        np.empty((0, 3)),
        lines,
        arcs,
        np.array([codes[p.kind] for p in pieces], dtype=int),
        np.array([p.length for p in pieces], dtype=float),
        np.array([p.start.x for p in pieces]),
        np.array([p.start.y for p in pieces]),
        np.array([p.start.heading for p in pieces]),
        np.array([p.segment.curvature_value if p.kind == "arc" else 0.0 for p in pieces]),
        np.array([p.kappa_bound for p in pieces], dtype=float),
        sp,
        sampled,
        np.concatenate([pieces[i].xy for i in sampled]) if counts else _EMPTY2,
        np.concatenate([pieces[i].s for i in sampled]) if counts else _EMPTY,
        np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(int) if counts else np.zeros(0, int),
        tuple(chunk_ends.get(int(i)) for i in sampled),
        _inverse_table(pieces, sampled),
    )
    return replace(model, grid_poses=_model_poses(model, grid_s))


def _prune_grids(
    sp: _Sampler,
    fast: np.ndarray,
    own: dict[int, np.ndarray],
    reach: tuple[np.ndarray, np.ndarray, bool],
) -> tuple[dict[int, np.ndarray], dict[int, np.ndarray]]:
    """The own grids of PH and clothoid pieces ``fast`` reduced to the chunks that could
    come within reach (see :func:`_build_model`), and the chunk ends in the reduced grids.

    A chunk from ``p_0`` to ``p_1``, ``L`` long in arc length, has every point ``p`` with
    ``|p - p_0| + |p - p_1| <= L``, so its distance to ``c`` is at least
    ``(|c - p_0| + |c - p_1| - L) / 2`` (lowered by :data:`BOUND_SLACK` of the scale).  With
    ``minimum`` the cut of a centre is the larger of ``rho`` and its nearest chunk end (an
    attained distance, so no farther chunk holds the nearest point)."""
    centers, rho, minimum = reach
    sizes = np.array([own[i].size for i in fast])
    u_all = np.concatenate([own[i] for i in fast])
    base = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    # The ends of _chunk_ends for every piece at once: 0, CHUNK_INTERVALS, ..., n - 1.
    n_ends = np.where(sizes > 1, -(-(sizes - 1) // CHUNK_INTERVALS) + 1, 1)
    owner = np.repeat(np.arange(fast.size), n_ends)
    first_end = np.concatenate([[0], np.cumsum(n_ends)[:-1]])
    local = np.minimum(
        (np.arange(owner.size) - first_end[owner]) * CHUNK_INTERVALS, sizes[owner] - 1
    )
    at = base[owner] + local
    pid = fast[owner]
    xy = _evaluate_pieces(sp, pid, u_all[at], False).xy
    s = _arc_lengths(sp, pid, u_all[at])
    d = np.hypot(xy[:, None, 0] - centers[None, :, 0], xy[:, None, 1] - centers[None, :, 1])
    cut = np.maximum(rho, d.min(axis=0)) if minimum else rho
    length = np.diff(s)
    scale = np.maximum(1.0, np.maximum(d[:-1], d[1:]) + length[:, None])
    lower = 0.5 * (d[:-1] + d[1:] - length[:, None]) - BOUND_SLACK * scale
    needed = np.flatnonzero((owner[:-1] == owner[1:]) & (lower <= cut[None, :]).any(axis=1))
    # Keep the chunk ends and every sample of a needed chunk (a difference array of ranges).
    mark = np.zeros(u_all.size + 1, dtype=int)
    np.add.at(mark, at[needed], 1)
    np.add.at(mark, at[needed + 1] + 1, -1)
    keep = np.cumsum(mark[:-1]) > 0
    keep[at] = True
    kept = np.flatnonzero(keep)
    kept_base = np.searchsorted(kept, base)
    counts = np.diff(np.append(kept_base, kept.size))
    parts = np.split(u_all[kept], np.cumsum(counts)[:-1])
    ends = np.split(np.searchsorted(kept, at) - kept_base[owner], np.cumsum(n_ends)[:-1])
    new_own = dict(own)
    new_own.update({int(i): v for i, v in zip(fast, parts, strict=True)})
    return new_own, {int(i): e for i, e in zip(fast, ends, strict=True)}


def _locate(model: _Model, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Piece index and local arc length of global arc lengths ``s``.  A local arc length
    within rounding (1e-13 of the scale) of a piece's end is snapped onto it, so that the
    path's end is its last piece's end sample."""
    # minimum / maximum rather than clip: the same values at a fraction of the call cost
    # (these run once per Newton step on a handful of points).
    return _locate_on(model.offsets, model.piece_lengths, model.length, s)


def _locate_on(
    offsets: np.ndarray, piece_lengths: np.ndarray, total: float, s: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_locate` on the piece offsets ``(P + 1,)`` and lengths ``(P,)`` of a path
    ``total`` long."""
    s = np.minimum(np.maximum(s, 0.0), total)
    idx = np.searchsorted(offsets, s, side="right") - 1
    idx = np.minimum(np.maximum(idx, 0), piece_lengths.size - 1)
    lengths = piece_lengths[idx]
    local = np.minimum(np.maximum(s - offsets[idx], 0.0), lengths)
    near_end = np.abs(local - lengths) <= 1e-13 * max(1.0, total)
    return idx, np.where(near_end, lengths, local)


#: Queries of at most this many points on PH pieces (Newton steps, reported points) are
#: evaluated point by point in plain floats: the same operations in the same order as the
#: batched path, without the fixed cost of some sixty array calls.  The results are those
#: of the batched path (bit for bit where numpy's einsum sums a row in order, as here; to
#: a few ulps on a build that reorders those sums).
_SCALAR_POINTS = 8


def _bern5(t: float) -> tuple[float, float, float, float, float, float]:
    """:func:`~planner.curves.bezier.bernstein_basis` of degree 5 at one ``t`` (the same
    products)."""
    u = 1.0 - t
    t2, u2 = t * t, u * u
    u4, t4 = u2 * u2, t2 * t2
    return (u4 * u, 5.0 * u4 * t, 10.0 * u2 * u * t2, 10.0 * u2 * t2 * t, 5.0 * u * t4, t4 * t)


def _dot(b: Sequence[float], c: Sequence[float]) -> float:
    """``sum_k b[k] c[k]`` summed in order (the order of the batched ``einsum``)."""
    acc = b[0] * c[0]
    for k in range(1, len(b)):
        acc = acc + b[k] * c[k]
    return acc


class _ScalarPH:
    """One model's PH pieces as plain floats for :func:`_scalar_eval`, each piece converted
    on first use: control points, hodograph and second-derivative control points per
    coordinate, arc-length coefficients and preimage components."""

    def __init__(self, model: _Model) -> None:
        self.model = model
        self.offsets = model.offsets.tolist()
        self.lengths = model.piece_lengths.tolist()
        self.is_ph = (model.sampler.code == _PH).tolist()
        self.pieces: dict[int, tuple] = {}

    def piece(self, i: int) -> tuple:
        row = self.pieces.get(i)
        if row is None:
            tab = self.model.inverse
            row = (
                *_ph_row(self.model.sampler, i),
                int(tab.first[i]),
                int(tab.count[i]),
                float(tab.offset[i]),
            )
            self.pieces[i] = row
        return row


def _ph_row(sp: _Sampler, i: int) -> tuple:
    """PH piece ``i`` of a sampler as plain floats: control points, hodograph and
    second-derivative control points (each as x and y lists), arc-length coefficients and
    the preimage's real and imaginary parts."""
    row = sp.rows.get(i)
    if row is None:
        row = (
            (sp.cp[i, :, 0].tolist(), sp.cp[i, :, 1].tolist()),
            (sp.hodo[i, :, 0].tolist(), sp.hodo[i, :, 1].tolist()),
            (sp.accel[i, :, 0].tolist(), sp.accel[i, :, 1].tolist()),
            sp.s_coef[i].tolist(),
            (sp.w[i].real.tolist(), sp.w[i].imag.tolist()),
        )
        sp.rows[i] = row
    return row


def _few_pieces(sp: _Sampler, pid: np.ndarray, u: np.ndarray, second: bool):
    """:func:`_evaluate_pieces` at a few points on PH pieces, point by point in plain
    floats (the same operations in the same order); ``()`` where a curvature's
    denominator vanishes (left to the batched path)."""
    vals = []
    for i, t in zip(pid.tolist(), u.tolist(), strict=True):
        (cx, cy), (dx, dy), (ax, ay) = _ph_row(sp, i)[:3]
        v = 1.0 - t
        t2, v2 = t * t, v * v
        v4, t4 = v2 * v2, t2 * t2
        b5 = (v4 * v, 5.0 * v4 * t, 10.0 * v2 * v * t2, 10.0 * v2 * t2 * t, 5.0 * v * t4, t4 * t)
        b4 = (v2 * v2, 4.0 * v2 * v * t, 6.0 * v2 * t2, 4.0 * v * t2 * t, t2 * t2)
        d0, d1 = _dot(b4, dx), _dot(b4, dy)
        if second:
            b3 = (v2 * v, 3.0 * v2 * t, 3.0 * v * t2, t2 * t)
            a0, a1 = _dot(b3, ax), _dot(b3, ay)
            sig2 = d0 * d0 + d1 * d1
            den = sig2 * math.sqrt(sig2)
            if den == 0.0:
                return ()
            vals.append((_dot(b5, cx), _dot(b5, cy), d0, d1, a0, a1, (d0 * a1 - d1 * a0) / den))
        else:
            vals.append((_dot(b5, cx), _dot(b5, cy), d0, d1))
    arr = np.array(vals).reshape(len(vals), 7 if second else 4)
    d1_arr = arr[:, 2:4].copy()
    return _PieceEval(
        arr[:, 0:2].copy(),
        d1_arr,
        arr[:, 4:6].copy() if second else _EMPTY2,
        np.arctan2(d1_arr[:, 1], d1_arr[:, 0]),
        arr[:, 6].copy() if second else _EMPTY,
    )


def _scalar_inverse(row: tuple, target: float, a: float, b: float, x0: float) -> float:
    """:func:`_inverse_newton` for one query on a piece ``row`` of :class:`_ScalarPH` (the
    same arithmetic, step by step)."""
    x = x0 if (math.isfinite(x0) and a <= x0 <= b) else 0.5 * (a + b)
    out = x
    coef = row[3]
    (w0r, w1r, w2r), (w0i, w1i, w2i) = row[4]
    for rnd in range(MAX_ITERATIONS):
        e = _bern5(x)
        v = (
            ((e[0] * coef[0] + e[2] * coef[2]) + e[4] * coef[4])
            + ((e[1] * coef[1] + e[3] * coef[3]) + e[5] * coef[5])
            - target
        )
        u = 1.0 - x
        uu, ux, xx = u * u, 2.0 * u * x, x * x
        zr = w0r * uu + w1r * ux + w2r * xx
        zi = w0i * uu + w1i * ux + w2i * xx
        dv = zr * zr + zi * zi
        out = x
        if v < 0.0:
            a = x
        else:
            b = x
        if dv != 0.0:
            step = v / dv
        else:
            step = math.nan if v == 0.0 else math.copysign(math.inf, v)
        new = x - step
        done = v == 0.0 or abs(step) <= INVERSE_XTOL or b - a <= INVERSE_XTOL
        inside = math.isfinite(new) and a < new < b
        if rnd == 0 and inside and not done:
            dzr = 2.0 * ((w1r - w0r) * u + (w2r - w1r) * x)
            dzi = 2.0 * ((w1i - w0i) * u + (w2i - w1i) * x)
            slope = 2.0 * abs(zr * dzr + zi * dzi)
            if INVERSE_CERTIFY_MARGIN * slope * step * step <= 2.0 * dv * INVERSE_XTOL:
                return new
        x = new if inside else 0.5 * (a + b)
        if done:
            break
    return out


def _scalar_point(sc: _ScalarPH, tab: _InverseTable, i: int, loc: float, curvature: bool):
    """``(x, y, x', y', kappa)`` of PH piece ``i`` at local arc length ``loc`` in plain
    floats: :func:`_parameters` and :func:`_evaluate_pieces` for one point, the same
    operations in the same order (``kappa`` is ``nan`` unless asked for; ``()`` where the
    curvature's denominator vanishes, left to the batched path)."""
    row = sc.piece(i)
    lo, cnt = row[5], row[6]
    hi = lo + max(cnt - 2, 0)
    ss = min(max(loc, float(tab.s[lo])), float(tab.s[lo + cnt - 1]))
    k = min(max(int(np.searchsorted(tab.key, row[7] + ss, "right")) - 1, lo), hi)
    if float(tab.s[k]) > ss and k > lo:
        k -= 1
    if float(tab.s[k + 1]) < ss and k < hi:
        k += 1
    sa, sb, ua, ub = (float(v) for v in (tab.s[k], tab.s[k + 1], tab.u[k], tab.u[k + 1]))
    va, vb = sa - ss, sb - ss
    t = ua if va == 0.0 else ub
    if va != 0.0 and vb != 0.0:
        hs = sb - sa
        x = (ss - sa) / hs if hs > 0.0 else 0.0
        x1 = 1.0 - x
        h00, h10 = (1.0 + 2.0 * x) * (x1 * x1), x * (x1 * x1)
        h01, h11 = x * x * (3.0 - 2.0 * x), x * x * (x - 1.0)
        spa, spb = float(tab.speed[k]), float(tab.speed[k + 1])
        if spa != 0.0 and spb != 0.0:
            guess = h00 * ua + h01 * ub + hs * (h10 / spa + h11 / spb)
        else:
            guess = math.nan
        t = _scalar_inverse(row, ss, ua, ub, guess)
    u = 1.0 - t
    t2, u2 = t * t, u * u
    u4, t4 = u2 * u2, t2 * t2
    b5 = (u4 * u, 5.0 * u4 * t, 10.0 * u2 * u * t2, 10.0 * u2 * t2 * t, 5.0 * u * t4, t4 * t)
    b4 = (u2 * u2, 4.0 * u2 * u * t, 6.0 * u2 * t2, 4.0 * u * t2 * t, t2 * t2)
    (cx, cy), (dx, dy) = row[0], row[1]
    d0, d1 = _dot(b4, dx), _dot(b4, dy)
    kappa = math.nan
    if curvature:
        b3 = (u2 * u, 3.0 * u2 * t, 3.0 * u * t2, t2 * t)
        ax, ay = row[2]
        a0, a1 = _dot(b3, ax), _dot(b3, ay)
        sig2 = d0 * d0 + d1 * d1
        den = sig2 * math.sqrt(sig2)
        if den == 0.0:
            return ()
        kappa = (d0 * a1 - d1 * a0) / den
    return _dot(b5, cx), _dot(b5, cy), d0, d1, kappa


def _scalar_eval(
    model: _Model, s: np.ndarray, with_curvature: bool
) -> tuple[np.ndarray, np.ndarray] | tuple[()]:
    """:func:`_model_eval` at a few points that all lie on PH pieces, in plain floats;
    ``()`` when a point lies elsewhere (the caller then takes the batched path)."""
    sc = model.scalar_ph
    tab = model.inverse
    length, last = model.length, len(sc.offsets) - 2
    snap = 1e-13 * max(1.0, length)
    rows = []
    for q in s.tolist():
        q = min(max(q, 0.0), length)
        i = min(max(bisect_right(sc.offsets, q) - 1, 0), last)
        if not sc.is_ph[i]:
            return ()
        li = sc.lengths[i]
        loc = min(max(q - sc.offsets[i], 0.0), li)
        if abs(loc - li) <= snap:
            loc = li
        r = _scalar_point(sc, tab, i, loc, with_curvature)
        if not r:
            return ()
        rows.append(r)
    vals = np.array(rows).reshape(-1, 5)
    out = np.empty((s.size, 3))
    out[:, :2] = vals[:, :2]
    # The heading through the array arctan2 (its implementation may differ from libm's).
    out[:, 2] = np.arctan2(vals[:, 3], vals[:, 2])
    return out, (vals[:, 4].copy() if with_curvature else _EMPTY)


def _local_eval(model: _Model, pid: np.ndarray, local: np.ndarray, second: bool) -> _PieceEval:
    """Sampled pieces ``pid`` at local arc lengths (mapped to their own parameters)."""
    u = _parameters(model, pid, local)
    return _evaluate_pieces(model.sampler, pid, u, second)


def _closed_poses(
    x0: np.ndarray,
    y0: np.ndarray,
    h0: np.ndarray,
    k: np.ndarray,
    u: np.ndarray,
    line: np.ndarray,
) -> np.ndarray:
    """Poses ``(N, 3)`` at local arc lengths ``u`` ``(N,)`` of lines (``line``) and arcs
    starting at ``x0, y0, h0`` with signed curvatures ``k`` (0 on lines)."""
    out = np.empty((u.size, 3))
    # The arithmetic of Line.poses and Arc.poses, vectorised over pieces.
    with np.errstate(divide="ignore", invalid="ignore"):
        h = h0 + k * u
        ax = x0 + (np.sin(h) - np.sin(h0)) / k
        ay = y0 - (np.cos(h) - np.cos(h0)) / k
    out[:, 0] = np.where(line, x0 + u * np.cos(h0), ax)
    out[:, 1] = np.where(line, y0 + u * np.sin(h0), ay)
    out[:, 2] = np.where(line, h0, wrap_angle(h))
    return out


def _model_eval(
    model: _Model, s: np.ndarray, with_curvature: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Poses ``(N, 3)`` (and signed curvature ``(N,)``, else empty) at global arc lengths
    ``s``, each evaluated on its piece: lines and arcs by their closed forms, sampled pieces
    by one batched evaluation."""
    s = np.asarray(s, dtype=float)
    if s.size <= _SCALAR_POINTS:
        few = _scalar_eval(model, s.reshape(-1), with_curvature)
        if few:
            return few
    idx, local = _locate(model, s)
    out = np.empty((idx.size, 3))
    kappa = np.empty(idx.size if with_curvature else 0)
    code = model.kind_code[idx]
    closed = code < 2
    if closed.any():
        i, u = idx[closed], local[closed]
        x0, y0, h0, k = model.start_x[i], model.start_y[i], model.start_h[i], model.curv[i]
        out[closed] = _closed_poses(x0, y0, h0, k, u, code[closed] == 0)
        if with_curvature:
            kappa[closed] = k
    if not closed.all():
        where = np.flatnonzero(~closed)
        ev = _local_eval(model, idx[where], local[where], with_curvature)
        out[where, :2] = ev.xy
        out[where, 2] = ev.heading
        if with_curvature:
            kappa[where] = ev.kappa
    return out, kappa


def _model_poses(model: _Model, s: np.ndarray) -> np.ndarray:
    return _model_eval(model, s, False)[0]


def _point_at(model: _Model, s: float) -> np.ndarray:
    return _model_poses(model, np.array([s]))[0, :2]


def _interval_kappa(model: _Model, s_lo: np.ndarray, s_hi: np.ndarray) -> np.ndarray:
    """Upper bound of ``|kappa|`` on each arc-length interval ``[s_lo, s_hi]``: the largest
    bound of the pieces it overlaps."""
    kb = model.kappa_bounds
    last = kb.size - 1
    first = np.minimum(np.maximum(np.searchsorted(model.offsets[1:], s_lo, side="left"), 0), last)
    final = np.minimum(
        np.maximum(np.searchsorted(model.offsets[:-1], s_hi, side="right") - 1, 0), last
    )
    out = np.maximum(kb[first], kb[final])
    span = final - first
    for d in range(1, int(span.max(initial=0))):
        out = np.maximum(out, np.where(d < span, kb[np.minimum(first + d, last)], 0.0))
    return out


# --------------------------------------------------------------------------------------
# Runs (contiguous intervals) and their merging across pieces
# --------------------------------------------------------------------------------------


def _merge_runs(runs: Sequence[_Run], scale: float, lower_is_worse: bool = True) -> list[_Run]:
    """Merge runs that touch (from consecutive pieces) into one, keeping the worst point."""
    out: list[_Run] = []
    eps = 1e-12 * max(1.0, scale)
    for run in sorted(runs, key=lambda r: (r.start, r.end)):
        if out and run.start <= out[-1].end + eps:
            prev = out[-1]
            worse = run.value < prev.value if lower_is_worse else run.value > prev.value
            x, value = (run.x, run.value) if worse else (prev.x, prev.value)
            point = run.point if worse else prev.point
            out[-1] = _Run(prev.start, max(prev.end, run.end), x, value, point)
        else:
            out.append(run)
    return out


@dataclass(frozen=True)
class _Spans:
    """Runs of consecutive knots with ``f < 0``: first and last knot of each run, and the
    brackets ``(a, b, fa, fb)`` of their boundaries (lower ends first, then upper ends)."""

    first: np.ndarray
    last: np.ndarray
    has_lo: np.ndarray
    has_hi: np.ndarray
    a: np.ndarray
    b: np.ndarray
    fa: np.ndarray
    fb: np.ndarray


def _no_spans() -> _Spans:
    none_i, none_b, none_f = np.zeros(0, dtype=int), np.zeros(0, dtype=bool), np.zeros(0)
    for a in (none_i, none_b, none_f):
        a.setflags(write=False)
    return _Spans(none_i, none_i, none_b, none_b, none_f, none_f, none_f, none_f)


#: No run below zero (shared, read-only).
_NO_SPANS = _no_spans()


#: Up to this many knots the runs below zero are found by a plain loop over the values
#: (the same indices; a few array calls cost more than the loop).
_SPAN_LOOP = 64


def _spans(x: np.ndarray, f: np.ndarray) -> _Spans:
    if f.size <= _SPAN_LOOP:
        return _spans_loop(x, f)
    below = f < 0.0
    if not below.any():
        return _NO_SPANS
    edges = np.diff(np.concatenate([[0], below.astype(np.int8), [0]]))
    first = np.flatnonzero(edges == 1)
    last = np.flatnonzero(edges == -1) - 1
    has_lo, has_hi = first > 0, last < x.size - 1
    lo_i, hi_i = first[has_lo], last[has_hi]
    return _Spans(
        first,
        last,
        has_lo,
        has_hi,
        np.concatenate([x[lo_i - 1], x[hi_i]]),
        np.concatenate([x[lo_i], x[hi_i + 1]]),
        np.concatenate([f[lo_i - 1], f[hi_i]]),
        np.concatenate([f[lo_i], f[hi_i + 1]]),
    )


def _spans_loop(x: np.ndarray, f: np.ndarray) -> _Spans:
    """:func:`_spans` of a few knots by a loop over the values."""
    fl = f.tolist()
    n = len(fl)
    first, last = [], []
    inside = False
    for k, v in enumerate(fl):
        if v < 0.0:
            if not inside:
                first.append(k)
                inside = True
        elif inside:
            last.append(k - 1)
            inside = False
    if inside:
        last.append(n - 1)
    if not first:
        return _NO_SPANS
    lo_i = [k for k in first if k > 0]
    hi_i = [k for k in last if k < n - 1]
    xl = x.tolist()
    return _Spans(
        np.array(first, dtype=np.intp),
        np.array(last, dtype=np.intp),
        np.array([k > 0 for k in first], dtype=bool),
        np.array([k < n - 1 for k in last], dtype=bool),
        np.array([xl[k - 1] for k in lo_i] + [xl[k] for k in hi_i], dtype=x.dtype),
        np.array([xl[k] for k in lo_i] + [xl[k + 1] for k in hi_i], dtype=x.dtype),
        np.array([fl[k - 1] for k in lo_i] + [fl[k] for k in hi_i], dtype=f.dtype),
        np.array([fl[k] for k in lo_i] + [fl[k + 1] for k in hi_i], dtype=f.dtype),
    )


def _assemble(
    x: np.ndarray,
    f: np.ndarray,
    sp: _Spans,
    roots: np.ndarray | None,
    pts: np.ndarray | None = None,
) -> list[_Run]:
    """Runs from spans; boundaries at ``roots`` (as ordered in ``sp``), or at the inner knots
    when ``roots`` is None; worst points' positions from ``pts`` ``(N, c)`` when given."""
    starts = x[sp.first].astype(float)
    ends = x[sp.last].astype(float)
    if roots is not None and roots.size:
        n_lo = int(sp.has_lo.sum())
        starts[sp.has_lo] = roots[:n_lo]
        ends[sp.has_hi] = roots[n_lo:]
    runs = []
    for i, j, lo, hi in zip(sp.first, sp.last, starts, ends, strict=True):
        k = i + int(np.argmin(f[i : j + 1]))
        point = () if pts is None else tuple(float(v) for v in pts[k])
        runs.append(_Run(float(lo), float(hi), float(x[k]), float(f[k]), point))
    return runs


def _runs_below_zero(
    x: np.ndarray,
    f: np.ndarray,
    solve: Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray] | None,
    pts: np.ndarray | None = None,
) -> list[_Run]:
    """Contiguous runs of knots with ``f < 0`` and their minima; the boundaries between a
    knot inside and its neighbour outside are found by ``solve(a, b, fa, fb)`` (vectorised),
    or left at the inner knot when ``solve`` is None."""
    sp = _spans(x, f)
    if sp.first.size == 0:
        return []
    roots = solve(sp.a, sp.b, sp.fa, sp.fb) if solve is not None and sp.a.size else None
    return _assemble(x, f, sp, roots, pts)


# --------------------------------------------------------------------------------------
# The refinement engine for distance-like functions
# --------------------------------------------------------------------------------------

Evaluate = Callable[[np.ndarray, bool], _Eval]
Bounds = Callable[[np.ndarray, _Eval], tuple[np.ndarray, np.ndarray]]


def _concat(a: _Eval, b: _Eval, order: np.ndarray) -> _Eval:
    return _Eval(
        *(
            np.concatenate([u, v])[order]
            for u, v in zip(
                (a.f, a.df, a.dq, a.d2q, a.aux, a.pts),
                (b.f, b.df, b.dq, b.d2q, b.aux, b.pts),
                strict=True,
            )
        )
    )


@dataclass(frozen=True)
class _Stage:
    """A sampled function after the hidden-pair subdivision: its samples, the active gaps
    and the brackets (gap indices) of the critical points to refine."""

    x: np.ndarray
    e: _Eval
    active: np.ndarray
    brackets: np.ndarray


def _prepare(
    x: np.ndarray,
    e: _Eval,
    evaluate: Evaluate,
    bounds: Bounds,
    threshold: float | None,
    refine_inside: bool = True,
) -> _Stage:
    """Subdivide where critical points could hide and find the brackets of the critical
    points wherever ``f`` could fall below ``threshold``.

    Parameters
    ----------
    x : ndarray, shape (N,)
        Sorted sample locations.
    e : _Eval
        ``f`` and ``f'`` (and the auxiliary columns) at ``x``.
    evaluate : callable
        ``(x (M,), want_second) -> _Eval``.
    bounds : callable
        ``(x, e) -> (lower (N-1,), hidden (N-1,))``: a lower bound of ``f`` on each interval
        and whether it could hide two critical points between equal slope signs.
    threshold : float or None
        Only where ``f`` could fall below this is it analysed; ``None`` means
        ``max(0, min f)``, which makes both the minimum and the runs below zero exact.
    refine_inside : bool
        With False, brackets that already have a knot below zero are not refined (enough to
        know that and where the function dips below zero, e.g. for waypoint visits).
    """
    active = np.zeros(max(x.size - 1, 0), dtype=bool)
    min_width = 1e-9 * max(float(x[-1] - x[0]), 1e-300) if x.size else 0.0
    rounds = 0
    while x.size >= 2:
        lower, hidden = bounds(x, e)
        thr = max(0.0, float(e.f.min())) if threshold is None else threshold
        active = lower < thr
        hidden = hidden & active & (np.diff(x) > min_width)
        if not hidden.any() or rounds == MAX_HIDDEN_ROUNDS:
            break
        new_x = _insert(x, hidden)
        order = np.argsort(np.concatenate([x, new_x]), kind="stable")
        e = _concat(e, evaluate(new_x, False), order)
        x = np.concatenate([x, new_x])[order]
        rounds += 1
    if x.size < 2:
        return _Stage(x, e, active, np.zeros(0, dtype=int))
    change = active & (e.df[:-1] * e.df[1:] < 0.0)
    if not refine_inside:
        change &= (e.f[:-1] >= 0.0) & (e.f[1:] >= 0.0)
    return _Stage(x, e, active, np.flatnonzero(change))


def _finish(stage: _Stage, roots: np.ndarray, companion: np.ndarray) -> _Knots:
    """Knots: the samples and the critical points ``roots`` of the stage's brackets, with
    ``companion`` rows ``[f, pts...]`` at the roots."""
    x, f, active, j, pts = stage.x, stage.e.f, stage.active, stage.brackets, stage.e.pts
    if j.size == 0:
        return _Knots(x, f, active, pts)
    order = np.argsort(np.concatenate([x, roots]), kind="stable")
    gap_key = np.concatenate([x[:-1], roots])
    gap_active = np.concatenate([active, active[j]])[np.argsort(gap_key, kind="stable")]
    return _Knots(
        np.concatenate([x, roots])[order],
        np.concatenate([f, companion[:, 0]])[order],
        gap_active,
        np.concatenate([pts, companion[:, 1:]])[order],
    )


def _companion(r: _Eval) -> np.ndarray:
    return np.column_stack([r.f, r.pts])


def _analyse(
    x: np.ndarray,
    e: _Eval,
    evaluate: Evaluate,
    bounds: Bounds,
    threshold: float | None,
    refine_inside: bool = True,
) -> _Knots:
    """:func:`_prepare`, then Newton's method on ``Q'`` (the squared distance's derivative)
    in every bracket."""
    stage = _prepare(x, e, evaluate, bounds, threshold, refine_inside)
    j = stage.brackets
    if j.size == 0:
        return _finish(stage, _EMPTY, _EMPTY)

    def slope(t: np.ndarray, _idx: np.ndarray):
        r = evaluate(t, True)
        return r.dq, r.d2q, _companion(r)

    dq = stage.e.dq
    roots, root_f = _newton(slope, stage.x[j], stage.x[j + 1], dq[j], dq[j + 1])
    return _finish(stage, roots, root_f)


def _knots_min(knots: _Knots) -> tuple[float, float]:
    i = int(np.argmin(knots.f))
    return float(knots.x[i]), float(knots.f[i])


def _value_solver(evaluate: Evaluate):
    """Boundary solver for :func:`_runs_below_zero`: Newton on ``f`` with ``f'``."""

    def fun(t: np.ndarray, _idx: np.ndarray):
        r = evaluate(t, False)
        return r.f, r.df, r.f

    def solve(a, b, fa, fb):
        return _newton(fun, a, b, fa, fb, BOUNDARY_XTOL)[0]

    return solve


# --------------------------------------------------------------------------------------
# Clearance of a path to points / circles
# --------------------------------------------------------------------------------------


def _line_distances(t: _LineTable, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance ``(K, M)`` from points ``(M, 2)`` to each line piece and its local ``u``
    (the closed form of :func:`planner.geometry.min_distance_to_segment`, batched)."""
    rel = pts[None, :, :] - t.p0[:, None, :]
    proj = np.einsum("kmi,ki->km", rel, t.direction)
    u = np.minimum(np.maximum(proj, 0.0), t.length[:, None])
    perp = np.abs(rel[..., 0] * t.direction[:, None, 1] - rel[..., 1] * t.direction[:, None, 0])
    d0 = np.hypot(rel[..., 0], rel[..., 1])
    d1 = np.hypot(pts[None, :, 0] - t.p1[:, None, 0], pts[None, :, 1] - t.p1[:, None, 1])
    before, after = proj <= 0.0, proj >= t.length[:, None]
    return np.where(before, d0, np.where(after, d1, perp)), u


def _arc_distances(t: _ArcTable, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance ``(K, M)`` from points to each arc piece and its local arc length (the closed
    form of :func:`planner.geometry.min_distance_to_arc`, batched)."""
    rel = pts[None, :, :] - t.center[:, None, :]
    m = np.hypot(rel[..., 0], rel[..., 1])
    psi = np.mod(
        t.direction[:, None] * (np.arctan2(rel[..., 1], rel[..., 0]) - t.phi0[:, None]), _TWO_PI
    )
    psi = np.where(m == 0.0, 0.0, psi)
    within = psi <= t.turn[:, None]
    d0 = np.hypot(pts[None, :, 0] - t.p0[:, None, 0], pts[None, :, 1] - t.p0[:, None, 1])
    d1 = np.hypot(pts[None, :, 0] - t.p1[:, None, 0], pts[None, :, 1] - t.p1[:, None, 1])
    dist = np.where(within, np.abs(m - t.radius[:, None]), np.minimum(d0, d1))
    u = np.where(within, psi, np.where(d1 < d0, t.turn[:, None], 0.0))
    return dist, u * t.radius[:, None]


@dataclass(frozen=True)
class _Nearest:
    """Distance of every piece ``(P, M)`` to ``M`` points: ``value`` (attained, exact for
    lines and arcs, sampled elsewhere; ``inf`` where a sampled piece was not sampled), its
    local arc length, a lower bound, ``upper`` ``(M,)``, an upper bound of each point's
    distance to the path (attained or from the bounding discs), and ``chunk_lower``
    ``(C, M)``, a lower bound per chunk of samples."""

    value: np.ndarray
    s: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    chunk_lower: np.ndarray


def _nearest_closed(model: _Model, pts: np.ndarray) -> _Nearest:
    """Lines and arcs in closed form; sampled pieces only bounded by their discs."""
    n_p, n_m = len(model.pieces), pts.shape[0]
    value = np.full((n_p, n_m), np.inf)
    s = np.zeros((n_p, n_m))
    lower = np.full((n_p, n_m), np.inf)
    upper = np.full(n_m, np.inf)
    if model.lines.index.size:
        d, u = _line_distances(model.lines, pts)
        value[model.lines.index], s[model.lines.index], lower[model.lines.index] = d, u, d
    if model.arcs.index.size:
        d, u = _arc_distances(model.arcs, pts)
        value[model.arcs.index], s[model.arcs.index], lower[model.arcs.index] = d, u, d
    if n_p:
        upper = value.min(axis=0)
    idx = model.sampled
    ch = model.chunks
    chunk_lower = np.zeros((0, n_m))
    if idx.size:
        c, r = ch.center, ch.radius
        dc = np.hypot(pts[None, :, 0] - c[:, None, 0], pts[None, :, 1] - c[:, None, 1])
        chunk_lower = dc - r[:, None]
        lower[idx] = np.minimum.reduceat(chunk_lower, ch.first, axis=0)
        upper = np.minimum(upper, (dc + r[:, None]).min(axis=0))
    return _Nearest(value, s, lower, upper, chunk_lower)


def _nearest_sampled(
    model: _Model, pts: np.ndarray, near: _Nearest, cut: np.ndarray | None
) -> _Nearest:
    """``near`` with the samples of every chunk measured whose disc comes within ``cut``
    ``(M,)`` of a point (every chunk when None), all at once."""
    idx, ch = model.sampled, model.chunks
    if idx.size == 0:
        return near
    if cut is None:
        measure = np.ones(near.chunk_lower.shape, dtype=bool)
    else:
        measure = near.chunk_lower <= cut[None, :]
    rows, cols = np.flatnonzero(measure.any(axis=1)), np.flatnonzero(measure.any(axis=0))
    if cols.size == 0:
        return near
    take = ch.take[rows]
    xy, s = model.sample_xy[take], model.sample_s[take]
    n = np.hypot(xy[..., None, 0] - pts[cols, 0], xy[..., None, 1] - pts[cols, 1])
    k = np.argmin(n, axis=1)
    rr = np.arange(rows.size)[:, None]
    cmin = np.take_along_axis(n, k[:, None, :], axis=1)[:, 0, :]
    # |p - c| is 1-Lipschitz in arc length (padding repeats a sample: h = 0, exact).
    h = np.diff(s, axis=1)[..., None]
    lip = (0.5 * (n[:, :-1] + n[:, 1:] - h)).min(axis=1) if h.shape[1] else cmin
    chunk_lower = near.chunk_lower.copy()
    grid = np.ix_(rows, cols)
    chunk_lower[grid] = np.maximum(chunk_lower[grid], lip)
    n_c = ch.piece.size
    cvalue = np.full((n_c, cols.size), np.inf)
    cs = np.zeros((n_c, cols.size))
    cvalue[rows] = cmin
    cs[rows] = s[rr, k]
    vmin = np.minimum.reduceat(cvalue, ch.first, axis=0)
    owner = np.repeat(np.arange(ch.first.size), np.diff(np.append(ch.first, n_c)))
    hit = cvalue == vmin[owner]
    best = np.minimum.reduceat(np.where(hit, np.arange(n_c)[:, None], n_c), ch.first, axis=0)
    best = np.minimum(best, n_c - 1)
    value, sv, lower = near.value.copy(), near.s.copy(), near.lower.copy()
    pgrid = np.ix_(idx, cols)
    finite = np.isfinite(vmin)
    value[pgrid] = np.where(finite, vmin, value[pgrid])
    sv[pgrid] = np.where(finite, np.take_along_axis(cs, best, axis=0), sv[pgrid])
    lower[idx] = np.minimum.reduceat(chunk_lower, ch.first, axis=0)
    upper = near.upper.copy()
    upper[cols] = np.minimum(upper[cols], vmin.min(axis=0))
    return _Nearest(value, sv, lower, upper, chunk_lower)


def _nearest(model: _Model, pts: np.ndarray, cut: np.ndarray | None = None) -> _Nearest:
    """:func:`_nearest_closed` then :func:`_nearest_sampled`: sampled pieces whose disc
    stays farther than ``cut`` from a point are only bounded, not measured."""
    return _nearest_sampled(model, pts, _nearest_closed(model, pts), cut)


@dataclass(frozen=True)
class _ClearanceStage:
    """One sampled piece against circles ``js``: samples over its own parameter, distances
    ``f`` ``(N, J)`` and halved slopes ``along = q . dp/du`` of the squared distance, and
    the brackets ``(interval, column)`` of the critical points to refine."""

    piece: int
    js: np.ndarray
    u: np.ndarray
    s: np.ndarray
    xy: np.ndarray
    f: np.ndarray
    along: np.ndarray
    br_k: np.ndarray
    br_j: np.ndarray


def _clearance_columns(xy, d1, centers, rho):
    q = xy[:, None, :] - centers[None, :, :]
    n = np.hypot(q[..., 0], q[..., 1])
    along = q[..., 0] * d1[:, None, 0] + q[..., 1] * d1[:, None, 1]
    return n, n - rho[None, :], along


def _clearance_stage(
    model: _Model,
    i: int,
    lo: int,
    hi: int,
    js: np.ndarray,
    centers: np.ndarray,
    rho: np.ndarray,
    thr: np.ndarray,
    exact_runs: bool,
) -> _ClearanceStage:
    """Samples ``lo .. hi`` of piece ``i`` against circles ``js``, subdivided where critical points
    could hide, and the brackets of the critical points wherever ``f`` could fall below
    ``thr``.

    The bounds rest on the parametrisation: ``|dp/du| <= V`` (so ``f`` is ``V``-Lipschitz)
    and ``|d2p/du2| <= A``, so ``Q = |q|^2`` has ``|Q''| = 2 ||p'|^2 + q.p''| <=
    2 (V^2 + A |q|)``, and ``Q'' > 0`` (no critical point between equal slope signs) where
    ``A |q| < min |p'|^2``.  On arc length ``V = 1`` and ``A = max |kappa|``.
    """
    piece = model.pieces[i]
    code = int(model.sampler.code[i])
    c, r, level = centers[js], rho[js], thr[js]
    part = slice(lo, hi + 1)
    u, s, xy = piece.u[part], piece.s[part], piece.xy[part]
    speed, acc = piece.speed[part], piece.acc[part]
    n, f, along = _clearance_columns(xy, piece.d1[part], c, r)
    min_width = 1e-9 * max(float(piece.u[-1] - piece.u[0]), 1e-300)
    rounds = 0
    while True:
        h1 = np.diff(u)
        # Bounds of the parametrisation on each interval, from its ends: |p''| grows by at
        # most jerk h / 2 towards the middle, |p'| by at most |p''| h / 2.
        a_k = np.minimum(np.maximum(acc[:-1], acc[1:]) + 0.5 * piece.jerk_max * h1, piece.accel_max)
        v_k = np.minimum(np.maximum(speed[:-1], speed[1:]) + 0.5 * a_k * h1, piece.speed_max)
        v_lo = np.maximum(np.minimum(speed[:-1], speed[1:]) - 0.5 * a_k * h1, piece.speed_min)
        h, a_k, v_k, v_lo = h1[:, None], a_k[:, None], v_k[:, None], v_lo[:, None]
        q_up = 0.5 * (n[:-1] + n[1:] + v_k * h)
        mq = 2.0 * (v_k * v_k + a_k * q_up)
        q_sq = n * n
        q_low = np.minimum(q_sq[:-1], q_sq[1:]) - mq * h * h / 8.0
        lip = 0.5 * (f[:-1] + f[1:] - v_k * h)
        lower = np.maximum(lip, np.sqrt(np.maximum(q_low, 0.0)) - r[None, :])
        active = lower < level[None, :]
        dq = 2.0 * along
        # At a critical point Q''/2 = |p'|^2 (1 + kappa q.n) with |kappa| <= |p''| / |p'|^2,
        # so where |p''| |q| < |p'|^2 every critical point is a strict minimum, and two of
        # them would need a maximum between: equal end slope signs leave none.
        convex = a_k * q_up < v_lo * v_lo
        hidden = (
            active
            & ~convex
            & (dq[:-1] * dq[1:] > 0.0)
            & (np.abs(dq[:-1]) + np.abs(dq[1:]) <= mq * h)
            & (h > min_width)
        )
        cut = hidden.any(axis=1)
        if not cut.any() or rounds == MAX_HIDDEN_ROUNDS:
            break
        # One grid for all circles of the piece: more samples never hurt another circle.
        new_u = _insert(u, cut)
        pid = np.full(new_u.size, i)
        ev = _evaluate_pieces(model.sampler, pid, new_u, code != _GENERIC)
        extra = _speed_acc(code, piece.kappa_bound, ev.d1, ev.d2, ev.kappa)
        nn, nf, na = _clearance_columns(ev.xy, ev.d1, c, r)
        order = np.argsort(np.concatenate([u, new_u]), kind="stable")
        u = np.concatenate([u, new_u])[order]
        s = np.concatenate([s, _arc_lengths(model.sampler, pid, new_u)])[order]
        xy = np.concatenate([xy, ev.xy])[order]
        speed = np.concatenate([speed, extra["speed"]])[order]
        acc = np.concatenate([acc, extra["acc"]])[order]
        n = np.concatenate([n, nn])[order]
        f = np.concatenate([f, nf])[order]
        along = np.concatenate([along, na])[order]
        rounds += 1
    change = active & (along[:-1] * along[1:] < 0.0)
    if not exact_runs:
        change &= (f[:-1] >= 0.0) & (f[1:] >= 0.0)
    br_k, br_j = np.nonzero(change)
    return _ClearanceStage(i, js, u, s, xy, f, along, br_k, br_j)


def _clearance_stages(
    model: _Model,
    items: Sequence[tuple[int, int, int, np.ndarray]],
    centers: np.ndarray,
    rho: np.ndarray,
    thr: np.ndarray,
    exact_runs: bool,
) -> list[_ClearanceStage]:
    """:func:`_clearance_stage` of every item at once.

    The first round (bounds on the given samples) runs in one batch over all items, each
    item a block of ``samples x circles`` entries; an item whose bounds ask for a
    subdivision is handed to :func:`_clearance_stage` whole, so every stage is the one that
    function computes (the same arithmetic, entry by entry)."""
    if not items:
        return []
    u_all, d1_all, speed_all, acc_all = model.sample_columns
    pos = np.searchsorted(model.sampled, [it[0] for it in items])
    lo = np.array([it[1] for it in items], dtype=int)
    n = np.array([it[2] for it in items], dtype=int) - lo + 1
    n_j = np.array([it[3].size for it in items], dtype=int)
    size = n * n_j
    base = np.concatenate([[0], np.cumsum(size)[:-1]])
    owner = np.repeat(np.arange(len(items)), size)
    local = np.arange(owner.size) - base[owner]
    row = local // n_j[owner]
    js = np.concatenate([it[3] for it in items]).astype(int)
    col_base = np.concatenate([[0], np.cumsum(n_j)[:-1]])
    cid = js[col_base[owner] + local - row * n_j[owner]]
    g = model.sample_start[pos][owner] + lo[owner] + row
    xy = model.sample_xy[g]
    q0, q1 = xy[:, 0] - centers[cid, 0], xy[:, 1] - centers[cid, 1]
    nn = np.hypot(q0, q1)
    along = q0 * d1_all[g, 0] + q1 * d1_all[g, 1]
    f = nn - rho[cid]
    # Intervals: every entry but those of an item's last sample, paired with the next row.
    e0 = np.flatnonzero(row < n[owner] - 1)
    e1 = e0 + n_j[owner[e0]]
    ge0, ge1 = g[e0], g[e1]
    pieces = [model.pieces[it[0]] for it in items]
    stats = model.clearance_caps[np.array([it[0] for it in items])[owner[e0]]]
    jerk, a_max, v_max, v_min, width = stats.T
    h = u_all[ge1] - u_all[ge0]
    acc0, acc1, sp0, sp1 = acc_all[ge0], acc_all[ge1], speed_all[ge0], speed_all[ge1]
    a_k = np.minimum(np.maximum(acc0, acc1) + 0.5 * jerk * h, a_max)
    v_k = np.minimum(np.maximum(sp0, sp1) + 0.5 * a_k * h, v_max)
    v_lo = np.maximum(np.minimum(sp0, sp1) - 0.5 * a_k * h, v_min)
    n0, n1, f0, f1 = nn[e0], nn[e1], f[e0], f[e1]
    q_up = 0.5 * (n0 + n1 + v_k * h)
    mq = 2.0 * (v_k * v_k + a_k * q_up)
    q_low = np.minimum(n0 * n0, n1 * n1) - mq * h * h / 8.0
    lip = 0.5 * (f0 + f1 - v_k * h)
    lower = np.maximum(lip, np.sqrt(np.maximum(q_low, 0.0)) - rho[cid[e0]])
    active = lower < thr[cid[e0]]
    dq0, dq1 = 2.0 * along[e0], 2.0 * along[e1]
    convex = a_k * q_up < v_lo * v_lo
    hidden = (
        active & ~convex & (dq0 * dq1 > 0.0) & (np.abs(dq0) + np.abs(dq1) <= mq * h) & (h > width)
    )
    redo = np.zeros(len(items), dtype=bool)
    redo[owner[e0[hidden]]] = True
    change = active & (along[e0] * along[e1] < 0.0)
    if not exact_runs:
        change &= (f0 >= 0.0) & (f1 >= 0.0)
    ch = e0[change]
    ch_owner = owner[ch]
    ch_local = ch - base[ch_owner]
    ch_row, ch_col = ch_local // n_j[ch_owner], ch_local % n_j[ch_owner]
    ch_split = np.searchsorted(ch_owner, np.arange(len(items) + 1))
    stages = []
    for k, (i, lo_k, hi_k, js_k) in enumerate(items):
        if redo[k]:
            stages.append(
                _clearance_stage(model, i, lo_k, hi_k, js_k, centers, rho, thr, exact_runs)
            )
            continue
        piece, part = pieces[k], slice(lo_k, hi_k + 1)
        block = slice(base[k], base[k] + size[k])
        shape = (n[k], n_j[k])
        a, b = ch_split[k], ch_split[k + 1]
        stages.append(
            _ClearanceStage(
                i,
                js_k,
                piece.u[part],
                piece.s[part],
                piece.xy[part],
                f[block].reshape(shape),
                along[block].reshape(shape),
                ch_row[a:b],
                ch_col[a:b],
            )
        )
    return stages


def _own_scale(model: _Model, pid: np.ndarray) -> np.ndarray:
    """Factor from a tolerance relative to arc length to one over the pieces' own
    parameters: ``t`` in ``[0, 1]`` of a PH piece moves the point by up to ``speed_max`` per
    unit, so a step ``xtol max(1, L) / speed_max`` in ``t`` is at most ``xtol max(1, L)`` in
    arc length (1 on pieces over arc length)."""
    out = np.ones(pid.size)
    m = model.sampler.code[pid] == _PH
    if m.any():
        lengths = model.piece_lengths[pid[m]]
        speed = np.array([model.pieces[i].speed_max for i in pid[m]])
        out[m] = np.maximum(1.0, lengths) / speed
    return out


def _sampled_clearances(
    model: _Model,
    items: Sequence[tuple[int, int, int, np.ndarray]],
    centers: np.ndarray,
    rho: np.ndarray,
    thr: np.ndarray,
    exact_runs: bool,
) -> list[tuple[int, int, float, float, list[_Run]]]:
    """Minimum ``(s, value)`` and runs below zero (local arc lengths) of sampled pieces
    against circles: ``items`` are ``(piece, lo, hi, circles)``, the samples ``lo .. hi`` of
    a piece and the circle indices to analyse there.
    Every Newton refinement of every piece and circle runs in one batch, over the pieces'
    own parameters; only the reported positions along the path are mapped to arc length.

    Returns ``(piece, circle, s, value, runs)`` per analysed pair.
    """
    sp = model.sampler
    stages = _clearance_stages(model, items, centers, rho, thr, exact_runs)
    b_pid = np.concatenate([np.full(st.br_k.size, st.piece) for st in stages]).astype(int)
    b_cid = np.concatenate([st.js[st.br_j] for st in stages]).astype(int)
    roots, comp = _EMPTY, np.zeros((0, 3))
    if b_pid.size:
        a = np.concatenate([st.u[st.br_k] for st in stages])
        b = np.concatenate([st.u[st.br_k + 1] for st in stages])
        va = np.concatenate([st.along[st.br_k, st.br_j] for st in stages])
        vb = np.concatenate([st.along[st.br_k + 1, st.br_j] for st in stages])

        def slope(t: np.ndarray, idx: np.ndarray):
            ev = _evaluate_pieces(sp, b_pid[idx], t, True)
            cid = b_cid[idx]
            q = ev.xy - centers[cid]
            dq = q[:, 0] * ev.d1[:, 0] + q[:, 1] * ev.d1[:, 1]
            d2q = (
                ev.d1[:, 0] ** 2 + ev.d1[:, 1] ** 2 + q[:, 0] * ev.d2[:, 0] + q[:, 1] * ev.d2[:, 1]
            )
            f = np.hypot(q[:, 0], q[:, 1]) - rho[cid]
            return dq, d2q, np.column_stack([f, ev.xy])

        roots, comp = _newton(slope, a, b, va, vb, ROOT_XTOL * _own_scale(model, b_pid))
    # Knots per pair: the samples plus the pair's critical points.
    pairs = []
    start = 0
    for st in stages:
        stop = start + st.br_k.size
        col_of_root = st.br_j
        r_u, r_c = roots[start:stop], comp[start:stop]
        start = stop
        # Per column at once: whether it has critical points or samples below zero, and
        # its smallest sample.
        rooted = np.bincount(col_of_root, minlength=st.js.size) > 0
        dips = (st.f < 0.0).any(axis=0)
        k_min = np.argmin(st.f, axis=0).tolist() if st.f.shape[0] else []
        for col, j in enumerate(st.js.tolist()):
            fc = st.f[:, col]
            if not rooted[col] and not dips[col]:
                k = k_min[col]
                pairs.append((st.piece, j, st.u[k : k + 1], fc[k : k + 1], st.xy[k : k + 1], True))
                continue
            mine = col_of_root == col
            x = np.concatenate([st.u, r_u[mine]])
            order = np.argsort(x, kind="stable")
            pairs.append(
                (
                    st.piece,
                    int(j),
                    x[order],
                    np.concatenate([fc, r_c[mine, 0]])[order],
                    np.concatenate([st.xy, r_c[mine, 1:]])[order],
                    False,
                )
            )
    spans = [None if done else _spans(x, f) for _i, _j, x, f, _p, done in pairs]
    bounds: list[np.ndarray | None] = [None] * len(pairs)
    if exact_runs:
        who = [k for k, sp_k in enumerate(spans) if sp_k is not None and sp_k.a.size]
        if who:
            w_pid = np.concatenate([np.full(spans[k].a.size, pairs[k][0]) for k in who])
            w_cid = np.concatenate([np.full(spans[k].a.size, pairs[k][1]) for k in who])

            def value(t: np.ndarray, idx: np.ndarray):
                ev = _evaluate_pieces(sp, w_pid[idx], t, False)
                cid = w_cid[idx]
                q = ev.xy - centers[cid]
                n = np.hypot(q[:, 0], q[:, 1])
                with np.errstate(divide="ignore", invalid="ignore"):
                    df = np.where(n > 0.0, (q[:, 0] * ev.d1[:, 0] + q[:, 1] * ev.d1[:, 1]) / n, 0.0)
                return n - rho[cid], df, n

            found, _ = _newton(
                value,
                np.concatenate([spans[k].a for k in who]),
                np.concatenate([spans[k].b for k in who]),
                np.concatenate([spans[k].fa for k in who]),
                np.concatenate([spans[k].fb for k in who]),
                BOUNDARY_XTOL * _own_scale(model, w_pid),
            )
            start = 0
            for k in who:
                stop = start + spans[k].a.size
                bounds[k] = found[start:stop]
                start = stop
    # Map every reported own parameter to arc length in one batch.
    runs_u: list[list[_Run]] = []
    to_map_pid, to_map_u = [], []
    for (i, _j, x, f, pts, done), sp_k, rts in zip(pairs, spans, bounds, strict=True):
        k = int(np.argmin(f))
        to_map_pid.append(i)
        to_map_u.append(float(x[k]))
        runs = [] if done or not sp_k.first.size else _assemble(x, f, sp_k, rts, pts)
        runs_u.append(runs)
        for run in runs:
            to_map_pid += [i, i, i]
            to_map_u += [run.start, run.end, run.x]
    mapped = _arc_lengths(sp, np.array(to_map_pid, dtype=int), np.array(to_map_u, dtype=float))
    out = []
    pos = 0
    for (i, j, _x, f, _pts, _done), runs in zip(pairs, runs_u, strict=True):
        s_min = float(mapped[pos])
        pos += 1
        local = []
        for run in runs:
            a, b, x = (float(v) for v in mapped[pos : pos + 3])
            pos += 3
            local.append(_Run(a, b, x, run.value, run.point))
        out.append((i, j, s_min, float(f.min()), local))
    return out


@dataclass(frozen=True)
class _CircleProfile:
    """Clearance of one path to one circle: the minimum (exact wherever it can matter) and
    the runs below zero (global arc lengths)."""

    value: float
    s: float
    runs: tuple[_Run, ...]


def _closed_form_runs(piece: _Piece, center: np.ndarray, rho: float) -> list[_Run]:
    """Stretches of a line or arc strictly inside a circle, each with its nearest point."""
    end = (piece.end.x, piece.end.y) if piece.kind == "line" else ()
    return _line_arc_runs(piece.kind, piece.segment, piece.offset, end, center, rho)


def _line_arc_runs(
    kind: str,
    seg: Any,
    off: float,
    end: tuple[float, ...],
    center: np.ndarray,
    rho: float,
) -> list[_Run]:
    """:func:`_closed_form_runs` of the line or arc ``seg`` (``kind``) placed at ``off``,
    given a line's end point ``end`` (unused for an arc)."""
    # The unchecked geometry kernels: every value here is already valid (finite points, a
    # positive radius), and the public functions' checks cost more than the arithmetic.
    c = np.array((float(center[0]), float(center[1])))
    if kind == "line":
        p0 = np.array([float(seg.start.x), float(seg.start.y)])
        p1 = np.array([float(end[0]), float(end[1])])
        intervals = _segment_crossing(p0, p1, c, rho)[2]
        if not intervals:
            return []
        # The distance to the centre is convex along a line: its nearest point is in the chord.
        dist, param, _nearest_pt = _segment_distance(c[None, :], p0, p1)
        u, value = float(param[0]), float(dist[0]) - rho
        runs = []
        for lo, hi in intervals:
            x = min(max(u, lo), hi)
            point = p0 + x * np.asarray(seg.start.direction, dtype=float)
            where = (float(point[0]), float(point[1]))
            runs.append(_Run(off + lo, off + hi, off + x, value, where))
        return runs
    o, r = seg.center, float(seg.radius)
    centre = np.array((float(o[0]), float(o[1])))
    phi0 = math.atan2(seg.start.y - o[1], seg.start.x - o[0])
    sign = float(seg.direction)
    intervals = _arc_crossing(centre, r, float(phi0), float(sign * seg.length / r), c, rho)[1]
    runs = []
    for lo, hi in intervals:
        dist, param, _nearest_pt = _arc_distance(
            c[None, :], centre, r, float(phi0 + sign * lo / r), float(sign * (hi - lo) / r)
        )
        runs.append(
            _Run(
                off + lo,
                off + hi,
                off + lo + float(param[0]),
                float(dist[0]) - rho,
            )
        )
    return _merge_runs(runs, off + seg.length)


def _circle_profiles(
    model: _Model,
    centers: np.ndarray,
    rho: np.ndarray,
    threshold: float | None,
    near: _Nearest | None = None,
    exact_runs: bool = True,
) -> list[_CircleProfile]:
    """Clearance profiles of a path to ``M`` circles (``centers (M, 2)``, radii ``rho (M,)``).

    Sampled pieces are refined where they could fall below ``threshold`` (``None``: each
    circle's own ``max(0, upper bound)``): minima below it and every run below zero are
    exact.  With ``exact_runs`` False runs end at knots and minima inside them are not
    refined (enough for waypoint visits).
    """
    m = centers.shape[0]
    near = _nearest(model, centers) if near is None else near
    clear = near.value - rho[None, :]
    lower = near.lower - rho[None, :]
    k = np.argmin(clear, axis=0) if len(model.pieces) else np.zeros(m, dtype=int)
    best_v = clear[k, np.arange(m)].astype(float)
    best_s = (model.offsets[k] + near.s[k, np.arange(m)]).astype(float)
    runs: list[list[_Run]] = [[] for _ in range(m)]
    closed = model.kind_code < 2
    for i, j in zip(*np.nonzero(closed[:, None] & (clear < 0.0)), strict=True):
        piece = model.pieces[i]
        if exact_runs:
            runs[j].extend(_closed_form_runs(piece, centers[j], float(rho[j])))
        else:
            # The nearest point of a line or an arc is its one closest approach.
            x = piece.offset + float(near.s[i, j])
            runs[j].append(_Run(x, x, x, float(clear[i, j])))
    thr = np.maximum(0.0, best_v) if threshold is None else np.full(m, max(0.0, threshold))
    items = []
    if model.sampled.size:
        ch = model.chunks
        want = (near.chunk_lower - rho[None, :] < thr[None, :]) & (lower[ch.piece] < thr[None, :])
        busy = np.flatnonzero(want.any(axis=1))
        if busy.size:
            # Consecutive chunks of a piece are analysed together, against all their circles.
            pieces = ch.piece[busy]
            cut = (np.diff(busy) != 1) | (pieces[1:] != pieces[:-1])
            first = np.flatnonzero(np.concatenate([[True], cut]))
            last = np.append(first[1:], busy.size) - 1
            circles = np.logical_or.reduceat(want[busy], first, axis=0)
            for g, (a, b) in enumerate(zip(busy[first].tolist(), busy[last].tolist(), strict=True)):
                items.append(
                    (int(ch.piece[a]), int(ch.lo[a]), int(ch.hi[b]), np.flatnonzero(circles[g]))
                )
    if items:
        for i, j, x, value, piece_runs in _sampled_clearances(
            model, items, centers, rho, thr, exact_runs
        ):
            piece = model.pieces[i]
            if value < best_v[j]:
                best_v[j], best_s[j] = value, piece.offset + x
            runs[j].extend(
                _Run(
                    r.start + piece.offset,
                    r.end + piece.offset,
                    r.x + piece.offset,
                    r.value,
                    r.point,
                )
                for r in piece_runs
            )
    return [
        _CircleProfile(
            float(best_v[j]), float(best_s[j]), tuple(_merge_runs(runs[j], model.length))
        )
        for j in range(m)
    ]


def _circles_of(
    obstacles: Sequence[Any], field: str = "obstacles"
) -> tuple[np.ndarray, np.ndarray]:
    circles = []
    for i, obstacle in enumerate(obstacles):
        circle = getattr(obstacle, "safety_circle", None)
        if not isinstance(circle, Circle):
            raise ValueError(
                f"{field}[{i}] must have a .safety_circle Circle, got {type(obstacle).__name__}"
            )
        circles.append(circle)
    centers = np.array([c.center for c in circles], dtype=float).reshape(-1, 2)
    radii = np.array([c.radius for c in circles], dtype=float)
    return centers, radii


# --------------------------------------------------------------------------------------
# Separation in time
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Flight:
    """A UAV's path flown at ``speed``: its model and its poses at the common times."""

    model: _Model
    speed: float
    radius: float
    arrival: float
    grid: _GridPoses


class _GridPoses:
    """Poses of one flight at the common grid times, each evaluated on first use: the pairs
    of :func:`verify` share the window ends and the windows they sample."""

    def __init__(self, model: _Model, speed: float, times: np.ndarray) -> None:
        self._model = model
        self._s = np.minimum(speed * times, model.length)
        self._poses = np.empty((times.size, 3))
        self._done = np.zeros(times.size, dtype=bool)

    def at(self, idx: np.ndarray) -> np.ndarray:
        """Poses ``(len(idx), 3)`` at the grid times ``times[idx]``."""
        miss = ~self._done[idx]
        if miss.any():
            todo = np.unique(idx[miss])
            self._poses[todo] = _model_poses(self._model, self._s[todo])
            self._done[todo] = True
        return self._poses[idx]


def _time_grid(specs: Sequence[tuple[float, float, float]]) -> np.ndarray:
    """Common sample times for UAVs given as ``(length, speed, radius)``: uniform up to the
    latest arrival, plus every arrival time."""
    arrivals = [length / v for length, v, _ in specs]
    horizon = max(arrivals, default=0.0)
    steps = [SAMPLE_SPACING_FRACTION * r / v for _, v, r in specs]
    steps += [
        SEPARATION_STEP_FRACTION * (ra + rb) / (va + vb)
        for i, (_, va, ra) in enumerate(specs)
        for (_, vb, rb) in specs[i + 1 :]
    ]
    step = min(steps)
    n = max(MIN_TIME_SAMPLES, math.ceil(horizon / step)) if horizon > 0.0 else 0
    return np.unique(np.concatenate([np.linspace(0.0, horizon, n + 1), arrivals]))


def _fleet(
    specs: Sequence[tuple[Any, float, float, float]], motion_only: bool = False
) -> tuple[np.ndarray, list[_Flight]]:
    """Models of paths ``(path, speed, radius, kappa_level)`` on a common time grid.

    With ``motion_only`` (only the separation is analysed) paths of lines, arcs and
    clothoids get the :func:`_motion_model`, the part of the full model that analysis reads.
    """
    times = _time_grid([(sum(float(g.length) for g in flatten(p)), v, r) for p, v, r, _ in specs])
    flights = []
    parts = [_path_parts(path) for path, _v, _r, _level in specs]
    totals = [sum(float(g.length) for g in flatten(path)) for path, _v, _r, _level in specs]
    light = [
        _motion_model(path, np.array([0.0, total]), part) if motion_only else None
        for (path, _v, _r, _level), total, part in zip(specs, totals, parts, strict=True)
    ]
    # The roots of each polynomial do not depend on the batch (see _ph_roots).
    full = [i for i, m in enumerate(light) if m is None]
    roots = dict(zip(full, _ph_roots([parts[i].sampler for i in full]), strict=True))
    for i, (path, v, r, level) in enumerate(specs):
        total = totals[i]
        arrival = total / v
        # The common grid is evaluated per pair, window by window (see _pair_problem).
        model = light[i]
        if model is None:
            model = _build_model(
                path,
                np.array([0.0, total]),
                level,
                SAMPLE_SPACING_FRACTION * r,
                need_kappa=True,
                parts=parts[i],
                roots=roots[i],
            )
        flights.append(_Flight(model, v, r, arrival, _GridPoses(model, v, times)))
    return times, flights


_NO_LINES = _LineTable(_NO_INT, _EMPTY2, _EMPTY2, _EMPTY2, _EMPTY)
_NO_ARCS = _ArcTable(_NO_INT, _EMPTY2, _EMPTY, _EMPTY, _EMPTY, _EMPTY, _EMPTY2, _EMPTY2)


def _motion_model(path: Any, grid_s: np.ndarray, parts: _PathParts) -> _Model | None:
    """The model :func:`_fleet` would build for a path of lines, arcs and (exact)
    clothoids, reduced to what the separation analysis reads: piece offsets, lengths, kinds,
    start poses, curvatures and curvature bounds, and the sampler (every value as
    :func:`_build_model` computes it; ``None`` for any other path, or a non-finite value).

    The separation evaluates pieces from these alone (no clothoid sample enters
    :func:`_model_eval`: only PH pieces use the sample table, to invert their arc length).
    The one value of :func:`_build_model` its samples could change is a clothoid's
    ``kappa_bound``, the larger of the end bound ``max(|kappa_0|, |kappa_1|)`` and the
    largest sampled ``|kappa|``; the samples' ``kappa_0 + c s`` is rounded monotonically in
    ``s`` (a product and a sum, each rounded monotonically) on ``s`` in ``[0, L]`` with
    both ends sampled, so that largest sampled value is an end's and the bound is the end
    bound.  The model holds no pieces and no line or arc tables (the clearance and curvature
    checks need them, and never see this model).
    """
    code = parts.code
    if not bool(np.all((code < 0) | (code == _CLOTHOID))):
        return None
    rows = []
    for seg in parts.segments:
        st = seg.start
        if isinstance(seg, Arc):
            k = seg.curvature_value
            rows.append((1.0, st.x, st.y, st.heading, k, abs(k)))
        elif isinstance(seg, Line):
            rows.append((0.0, st.x, st.y, st.heading, 0.0, 0.0))
        else:
            # _build_model's end bound: the larger |kappa| of the two ends.
            end_k = max(abs(seg.kappa0), abs(seg.kappa0 + seg.sharpness * seg.length))
            rows.append((2.0, st.x, st.y, st.heading, 0.0, float(end_k)))
    a = np.array(rows, dtype=float).reshape(-1, 6)
    lengths = parts.lengths
    if not (rows and np.isfinite(a).all() and np.isfinite(parts.sampler.clo).all()):
        return None
    offsets = np.concatenate([[0.0], np.cumsum(lengths)])
    total = float(offsets[-1])
    grid_s = np.minimum(np.asarray(grid_s, dtype=float), total)
    model = _Model(
        path,
        (),
        offsets,
        total,
        grid_s,
        np.empty((0, 3)),
        _NO_LINES,
        _NO_ARCS,
        a[:, 0].astype(int),
        np.array(lengths, dtype=float),
        a[:, 1].copy(),
        a[:, 2].copy(),
        a[:, 3].copy(),
        a[:, 4].copy(),
        a[:, 5].copy(),
        parts.sampler,
        np.zeros(0, dtype=int),
        _EMPTY2,
        _EMPTY,
        np.zeros(0, dtype=int),
        (),
        _InverseTable(
            _EMPTY,
            _EMPTY,
            _EMPTY,
            _EMPTY,
            np.zeros(a.shape[0]),
            np.zeros(a.shape[0], int),
            np.zeros(a.shape[0], int),
        ),
    )
    return replace(model, grid_poses=_model_poses(model, grid_s))


@dataclass(frozen=True)
class _PairWindows:
    """The common time grid of a pair cut into windows of :data:`SEPARATION_WINDOW` steps.

    ``x`` ``(K,)`` are the grid times up to ``min(T_a, T_b)``; ``ends`` the grid indices of
    the window ends, ``f_ends`` the separation there and ``lower`` ``(W,)`` a lower bound of
    the separation on each window.
    """

    x: np.ndarray
    ends: np.ndarray
    f_ends: np.ndarray
    lower: np.ndarray


def _pair_grid(a: _Flight, b: _Flight, times: np.ndarray) -> np.ndarray:
    """The grid times at which the pair is compared: those up to ``min(T_a, T_b)``."""
    return times[: int(np.searchsorted(times, min(a.arrival, b.arrival), side="right"))]


def _grid_separation(a: _Flight, b: _Flight, idx: np.ndarray) -> np.ndarray:
    """``|p_a - p_b| - r_a - r_b`` at the grid times ``times[idx]``."""
    pa, pb = a.grid.at(idx), b.grid.at(idx)
    return np.hypot(pa[:, 0] - pb[:, 0], pa[:, 1] - pb[:, 1]) - (a.radius + b.radius)


def _window_ends(n: int) -> np.ndarray:
    """Grid indices of the window ends of ``n > 0`` grid times: every
    :data:`SEPARATION_WINDOW`-th and the last."""
    ends = np.arange(0, n, SEPARATION_WINDOW)
    return ends if ends[-1] == n - 1 else np.append(ends, n - 1)


def _pair_windows(a: _Flight, b: _Flight, times: np.ndarray) -> _PairWindows:
    """Window ends of the pair's grid and a lower bound of the separation on each window.

    Both UAVs fly at constant speed along unit tangents, so ``|p_a - p_b|`` changes at most
    at ``v_a + v_b``: between window ends ``h`` apart it stays above
    ``(f_0 + f_1 - (v_a + v_b) h) / 2``.  The bound is lowered by :data:`BOUND_SLACK` of the
    scale to absorb the rounding of the positions.
    """
    x = _pair_grid(a, b, times)
    if x.size == 0:
        return _PairWindows(x, np.zeros(0, dtype=int), _EMPTY, _EMPTY)
    ends = _window_ends(x.size)
    f = _grid_separation(a, b, ends)
    h = np.diff(x[ends])
    reach = (a.speed + b.speed) * h
    radius = a.radius + b.radius
    scale = np.maximum(1.0, np.maximum(f[:-1], f[1:]) + radius + reach)
    lower = 0.5 * (f[:-1] + f[1:] - reach) - BOUND_SLACK * scale
    return _PairWindows(x, ends, f, lower)


def _kept_grid(windows: _PairWindows, thr: float) -> np.ndarray:
    """Grid indices a pair is sampled at: the window ends and every grid time of the windows
    that could fall below ``thr``."""
    keep = np.zeros(windows.x.size, dtype=bool)
    if windows.ends.size:
        keep[windows.ends] = True
    for j in np.flatnonzero(windows.lower < thr):
        keep[windows.ends[j] : windows.ends[j + 1] + 1] = True
    return np.flatnonzero(keep)


def _pair_problem(a: _Flight, b: _Flight, times: np.ndarray, windows: _PairWindows, thr: float):
    """``D(t) = |p_a - p_b| - r_a - r_b`` on ``[0, min(T_a, T_b)]``, its derivatives and
    error bounds, sampled on the grid of the windows that could fall below ``thr``; a
    window that cannot is one interval that the bounds mark as inactive."""
    x_all = windows.x
    idx = _kept_grid(windows, thr)
    x = x_all[idx]
    # Skipped windows: the intervals between kept samples that are not grid neighbours.
    skipped = np.flatnonzero(np.diff(idx) > 1)
    gap_lo, gap_hi = x[skipped], x[skipped + 1]
    va, vb = a.speed, b.speed
    radius = a.radius + b.radius
    ma, mb = a.model, b.model

    def from_poses(pa, pb, ka, kb) -> _Eval:
        q = pa[:, :2] - pb[:, :2]
        n = np.hypot(q[:, 0], q[:, 1])
        ca, sa, cb, sb = np.cos(pa[:, 2]), np.sin(pa[:, 2]), np.cos(pb[:, 2]), np.sin(pb[:, 2])
        wx, wy = va * ca - vb * cb, va * sa - vb * sb
        rate = q[:, 0] * wx + q[:, 1] * wy
        with np.errstate(divide="ignore", invalid="ignore"):
            df = np.where(n > 0.0, rate / n, 0.0)
        if ka is None:
            d2q = np.full(n.size, np.nan)
        else:
            # Q''/2 = |w|^2 + q.w', w' = v_a^2 kappa_a n_a - v_b^2 kappa_b n_b (left normals).
            wpx = -va * va * ka * sa + vb * vb * kb * sb
            wpy = va * va * ka * ca - vb * vb * kb * cb
            d2q = wx * wx + wy * wy + q[:, 0] * wpx + q[:, 1] * wpy
        return _Eval(
            n - radius,
            df,
            rate,
            d2q,
            np.column_stack([n, np.hypot(wx, wy)]),
            np.column_stack([pa[:, :2], pb[:, :2]]),
        )

    def evaluate(t: np.ndarray, second: bool) -> _Eval:
        pa, ka = _model_eval(ma, np.minimum(va * t, ma.length), second)
        pb, kb = _model_eval(mb, np.minimum(vb * t, mb.length), second)
        return from_poses(pa, pb, ka if second else None, kb if second else None)

    def bounds(t: np.ndarray, e: _Eval) -> tuple[np.ndarray, np.ndarray]:
        h = np.diff(t)
        n, wn = e.aux[:, 0], e.aux[:, 1]
        ka = _interval_kappa(ma, va * t[:-1], va * t[1:])
        kb = _interval_kappa(mb, vb * t[:-1], vb * t[1:])
        turn = va * va * ka + vb * vb * kb
        # |w'| <= turn, so |w| <= max(|w_a|, |w_b|) + turn h / 2 on the interval.
        wmax = np.maximum(wn[:-1], wn[1:]) + 0.5 * turn * h
        q_up = 0.5 * (n[:-1] + n[1:] + wmax * h)
        # Q = |q|^2: Q'' = 2 |w|^2 + 2 q.w'.
        mq = 2.0 * wmax * wmax + 2.0 * q_up * turn
        q_sq = n * n
        q_low = np.minimum(q_sq[:-1], q_sq[1:]) - mq * h * h / 8.0
        lip = 0.5 * (e.f[:-1] + e.f[1:] - wmax * h)
        lower = np.maximum(lip, np.sqrt(np.maximum(q_low, 0.0)) - radius)
        dq = 2.0 * n * e.df
        hidden = (dq[:-1] * dq[1:] > 0.0) & (np.abs(dq[:-1]) + np.abs(dq[1:]) <= mq * h)
        if gap_lo.size:
            # A skipped window is never subdivided, so its ends stay consecutive knots.
            k = np.minimum(np.maximum(np.searchsorted(gap_lo, t[:-1]), 0), gap_lo.size - 1)
            gap = (gap_lo[k] == t[:-1]) & (gap_hi[k] == t[1:])
            lower = np.where(gap, np.inf, lower)
            hidden &= ~gap
        return lower, hidden

    e = from_poses(a.grid.at(idx), b.grid.at(idx), None, None)
    return x, e, evaluate, bounds


def _separation_at(t: float, value: float, a: _Flight, b: _Flight) -> SeparationResult:
    sa = min(a.speed * t, a.model.length)
    sb = min(b.speed * t, b.model.length)
    return SeparationResult(
        float(value), float(t), float(sa), float(sb), _point_at(a.model, sa), _point_at(b.model, sb)
    )


def _pair_analysis(a: _Flight, b: _Flight, times: np.ndarray, threshold: float | None):
    """Knots of the pair's separation, exact below ``threshold`` (``None``: the minimum)."""
    windows = _pair_windows(a, b, times)
    # The smallest window end bounds the minimum from above, so windows that stay above it
    # (or above the threshold) hold neither the minimum nor a conflict.
    if threshold is None:
        thr = max(0.0, float(windows.f_ends.min(initial=math.inf)))
    else:
        thr = max(0.0, threshold)
    x, e, evaluate, bounds = _pair_problem(a, b, times, windows, thr)
    knots = _analyse(x, e, evaluate, bounds, threshold)
    return knots, evaluate


def _pair_conflicts(knots: _Knots, evaluate: Evaluate, a: _Flight, b: _Flight):
    tol = SEPARATION_TOLERANCE * max(1.0, a.radius + b.radius)
    out = []
    for run in _runs_below_zero(knots.x, knots.f, _value_solver(evaluate), knots.pts):
        if run.value >= -tol:
            continue
        sa = min(a.speed * run.x, a.model.length)
        sb = min(b.speed * run.x, b.model.length)
        pa, pb = np.array(run.point[:2]), np.array(run.point[2:])
        out.append(SeparationConflict(run.start, run.end, run.x, -run.value, sa, sb, pa, pb))
    return out


# --------------------------------------------------------------------------------------
# Curvature
# --------------------------------------------------------------------------------------


def _curvature_max(model: _Model, kappa_max: float) -> CurvatureMax:
    best_k, best_s = _curvature_peak(model)
    return CurvatureMax(
        float(best_k), float(best_k / kappa_max), float(best_s), _point_at(model, best_s)
    )


def _curvature_peak(model: _Model) -> tuple[float, float]:
    """``max |kappa|`` of a model and the arc length where it is first attained."""
    best_k, best_s = 0.0, 0.0
    for piece in model.pieces:
        if piece.kind == "line":
            continue
        if piece.kind == "arc":
            candidates = [(abs(piece.segment.curvature_value), 0.0)]
        else:
            i = int(np.argmax(np.abs(piece.kappa)))
            candidates = [(float(abs(piece.kappa[i])), float(piece.s[i]))]
            candidates += list(zip(piece.peak_k.tolist(), piece.peak_s.tolist(), strict=True))
        for k, s in candidates:
            if k > best_k:
                best_k, best_s = k, piece.offset + s
    return best_k, best_s


def _curvature_runs(model: _Model, limit: float) -> list[_Run]:
    """Contiguous stretches with ``|kappa| > limit`` (``value``: the largest ``|kappa|``)."""
    runs: list[_Run] = []
    for i, piece in enumerate(model.pieces):
        if piece.kind == "line":
            continue
        if piece.kind == "arc":
            k = abs(piece.segment.curvature_value)
            if k > limit:
                runs.append(_Run(piece.offset, piece.offset + piece.length, piece.offset, k))
            continue
        if piece.kappa_max <= limit:
            # The largest of the knots' |kappa| (samples and peaks): no knot lies above.
            continue
        x = np.concatenate([piece.s, piece.peak_s])
        a = np.concatenate([np.abs(piece.kappa), piece.peak_k])
        order = np.argsort(x, kind="stable")
        x, a = x[order], a[order]

        def solve(lo, hi, flo, fhi, i=i):
            def fun(s: np.ndarray) -> np.ndarray:
                if s.size <= _SCALAR_POINTS and model.scalar_ph.is_ph[i]:
                    rows = [
                        _scalar_point(model.scalar_ph, model.inverse, i, v, True)
                        for v in s.tolist()
                    ]
                    if all(rows):
                        return limit - np.abs(np.array([r[4] for r in rows]))
                pid = np.full(s.size, i)
                return limit - np.abs(_local_eval(model, pid, s, True).kappa)

            return _illinois(fun, lo, hi, flo, fhi)

        for run in _runs_below_zero(x, limit - a, solve):
            runs.append(
                _Run(
                    run.start + piece.offset,
                    run.end + piece.offset,
                    run.x + piece.offset,
                    limit - run.value,
                )
            )
    return _merge_runs(runs, model.length, lower_is_worse=False)


# --------------------------------------------------------------------------------------
# Public building blocks
# --------------------------------------------------------------------------------------


def _single_model(
    path: Any,
    spacing: float,
    kappa_level: float,
    need_kappa: bool,
    reach: tuple[np.ndarray, np.ndarray, bool] | None = None,
) -> _Model:
    """A model sampled ``spacing`` apart (no common time grid: just the path's ends)."""
    total = sum(float(g.length) for g in flatten(path))
    return _build_model(path, np.array([0.0, total]), kappa_level, spacing, need_kappa, reach)


def _clearance_near(model: _Model, centers: np.ndarray) -> _Nearest:
    """Nearest distances for exact per-circle minima: a sampled piece is measured unless its
    disc stays farther from a centre than the path's upper bound for that centre."""
    near = _nearest_closed(model, centers)
    return _nearest_sampled(model, centers, near, near.upper)


def curvature_profile_max(path: Path, kappa_max: float) -> CurvatureMax:
    """Largest ``|kappa|`` along ``path`` and its ratio to ``kappa_max``.

    Exact on lines, arcs and clothoids; on other segments the sampled maxima are refined
    (see the module docstring).

    Parameters
    ----------
    path : Path
    kappa_max : float
        The UAV's maximum curvature (> 0).
    """
    _check_path("path", path)
    kappa_max = positive_number("kappa_max", kappa_max)
    model = _single_model(
        path, max(float(path.length), 1e-300) / MIN_TIME_SAMPLES, math.inf, need_kappa=True
    )
    return _curvature_max(model, kappa_max)


def curvature_excess(
    path: Path, kappa_max: float, tolerance: float = CURVATURE_TOLERANCE
) -> tuple[CurvatureExcess, ...]:
    """Every contiguous stretch of ``path`` with ``|kappa| > kappa_max (1 + tolerance)``.

    Parameters
    ----------
    path : Path
    kappa_max : float
    tolerance : float
        Relative allowance (>= 0), default :data:`CURVATURE_TOLERANCE`.
    """
    _check_path("path", path)
    kappa_max = positive_number("kappa_max", kappa_max)
    if not (math.isfinite(tolerance) and tolerance >= 0.0):
        raise ValueError(f"tolerance must be finite and >= 0, got {tolerance!r}")
    limit = kappa_max * (1.0 + tolerance)
    model = _single_model(
        path, max(float(path.length), 1e-300) / MIN_TIME_SAMPLES, limit, need_kappa=True
    )
    return tuple(
        CurvatureExcess(r.start, r.end, r.x, r.value / kappa_max, _point_at(model, r.x))
        for r in _curvature_runs(model, limit)
    )


def min_clearance(path: Path, obstacle: Any, safety_radius: float) -> ClearanceResult:
    """Smallest clearance between the UAV's safety circle along ``path`` and an obstacle's.

    Parameters
    ----------
    path : Path
    obstacle : Circle or any obstacle with ``.safety_circle``
        Its safety circle (centre ``c``, radius ``R``) is what must be cleared.
    safety_radius : float
        The UAV's safety radius ``r`` (> 0).

    Returns
    -------
    ClearanceResult
        ``min_s |p(s) - c| - R - r``, exact to rounding (closed form on lines and arcs,
        refined to :data:`ROOT_XTOL` elsewhere).
    """
    _check_path("path", path)
    r = positive_number("safety_radius", safety_radius)
    centers, radii = _circles_of([obstacle], "obstacle")
    model = _single_model(
        path, SAMPLE_SPACING_FRACTION * r, math.inf, False, (centers, radii + r, True)
    )
    near = _clearance_near(model, centers)
    prof = _circle_profiles(model, centers, radii + r, None, near=near)[0]
    return ClearanceResult(prof.value, prof.s, _point_at(model, prof.s))


def clearances(
    path: Path, obstacles: Sequence[Any], safety_radius: float
) -> tuple[ClearanceResult, ...]:
    """:func:`min_clearance` to each of several obstacles at once (one sampling of the path).

    Returns
    -------
    tuple of ClearanceResult
        One per obstacle, in order, each exact to rounding.
    """
    _check_path("path", path)
    r = positive_number("safety_radius", safety_radius)
    if len(obstacles) == 0:
        return ()
    centers, radii = _circles_of(obstacles)
    model = _single_model(
        path, SAMPLE_SPACING_FRACTION * r, math.inf, False, (centers, radii + r, True)
    )
    near = _clearance_near(model, centers)
    profiles = _circle_profiles(model, centers, radii + r, None, near=near)
    points = _model_poses(model, np.array([p.s for p in profiles]))[:, :2]
    return tuple(ClearanceResult(p.value, p.s, pt) for p, pt in zip(profiles, points, strict=True))


def obstacle_conflicts(
    path: Path, obstacles: Sequence[Any], safety_radius: float
) -> tuple[ObstacleConflict, ...]:
    """Every contiguous stretch where the UAV's safety circle overlaps an obstacle's.

    Overlaps shallower than :data:`CLEARANCE_TOLERANCE` (times ``max(1, R + r)``) are
    tangencies and not reported.  Obstacles far from a segment are culled by the batched
    closed-form distances (lines, arcs) or by a Lipschitz bound on the samples.

    Returns
    -------
    tuple of ObstacleConflict
        Sorted by obstacle index, then entry arc length.
    """
    _check_path("path", path)
    r = positive_number("safety_radius", safety_radius)
    if len(obstacles) == 0:
        return ()
    centers, radii = _circles_of(obstacles)
    table = _line_arc_table(path)
    if table.complete:
        return _line_arc_conflicts(table, obstacles, centers, radii, r)
    return _general_conflicts(path, obstacles, centers, radii, r)


def _general_conflicts(
    path: Any, obstacles: Sequence[Any], centers: np.ndarray, radii: np.ndarray, r: float
) -> tuple[ObstacleConflict, ...]:
    """:func:`obstacle_conflicts` through a full model of the path (any segments)."""
    # Only stretches that come within an inflated circle can overlap it.
    model = _single_model(
        path, SAMPLE_SPACING_FRACTION * r, math.inf, False, (centers, radii + r, False)
    )
    # Only pieces whose disc reaches into an inflated circle can overlap it.
    near = _nearest(model, centers, radii + r)
    profiles = _circle_profiles(model, centers, radii + r, 0.0, near=near)
    return _conflicts_of(
        [p.runs for p in profiles], obstacles, radii, r, lambda x: _point_at(model, x)
    )


def _conflicts_of(
    runs: Sequence[Sequence[_Run]],
    obstacles: Sequence[Any],
    radii: np.ndarray,
    r: float,
    point_at: Callable[[float], np.ndarray],
) -> tuple[ObstacleConflict, ...]:
    """The merged runs below zero of each obstacle deeper than the tolerance, as conflicts
    (``point_at`` places a run's worst point when the run does not carry it)."""
    out = []
    for j, circle_runs in enumerate(runs):
        tol = CLEARANCE_TOLERANCE * max(1.0, radii[j] + r)
        for run in circle_runs:
            if run.value < -tol:
                out.append(
                    ObstacleConflict(
                        j,
                        obstacles[j],
                        run.start,
                        run.end,
                        run.x,
                        -run.value,
                        np.array(run.point) if run.point else point_at(run.x),
                    )
                )
    return tuple(out)


@dataclass(frozen=True)
class _LineArcTable:
    """A path's primitive segments (flat arcs straightened) when every one is exactly a
    :class:`Line` or an :class:`Arc` with finite end points (``complete``): what
    :func:`_build_model` would hold for them, without the sampling machinery: ``offsets``
    ``(P + 1,)``, ``lengths``, start points ``start`` ``(P, 2)`` and ``heading`` ``(P,)``,
    end points ``end`` ``(P, 2)`` (``Line.end`` / ``Arc.end``, same arithmetic), signed
    curvatures ``curv`` (0 on lines) and the batched line and arc tables."""

    complete: bool
    segments: tuple[Any, ...]
    offsets: np.ndarray
    lengths: np.ndarray
    start: np.ndarray
    heading: np.ndarray
    end: np.ndarray
    is_arc: np.ndarray
    curv: np.ndarray
    lines: _LineTable
    arcs: _ArcTable


_NO_INDEX = np.zeros(0, dtype=int)
_NOT_LINE_ARC = _LineArcTable(
    False,
    (),
    _EMPTY,
    _EMPTY,
    _EMPTY2,
    _EMPTY,
    _EMPTY2,
    np.zeros(0, dtype=bool),
    _EMPTY,
    _LineTable(_NO_INDEX, _EMPTY2, _EMPTY2, _EMPTY2, _EMPTY),
    _ArcTable(_NO_INDEX, _EMPTY2, _EMPTY, _EMPTY, _EMPTY, _EMPTY, _EMPTY2, _EMPTY2),
)


def _line_arc_table(path: Any) -> _LineArcTable:
    """:class:`_LineArcTable` of ``path``, or one not ``complete`` (anything else: sampled
    segments, subclasses that may override ``end``, non-finite values) whose checks and
    errors are left to :func:`_build_model`."""
    segments = [_straighten(seg) for seg in flatten(path)]
    rows = []
    for seg in segments:
        kind = type(seg)
        if kind is not Line and kind is not Arc:
            return _NOT_LINE_ARC
        start = seg.start
        x0, y0, h0 = start.x, start.y, start.heading
        length = float(seg.length)
        if kind is Line:
            # Line.end
            c, s = math.cos(h0), math.sin(h0)
            rows.append((x0, y0, h0, x0 + seg.length * c, y0 + seg.length * s, length, 0.0))
        else:
            # Arc.end
            k = seg.curvature_value
            h = h0 + k * seg.length
            x1 = x0 + (math.sin(h) - math.sin(h0)) / k
            y1 = y0 - (math.cos(h) - math.cos(h0)) / k
            rows.append((x0, y0, h0, x1, y1, length, k))
    if not segments:
        return _NOT_LINE_ARC
    a = np.array(rows, dtype=float)
    if not (np.isfinite(a).all() and (a[:, 5] >= 0.0).all()):
        return _NOT_LINE_ARC
    start, end, lengths, curv = a[:, :2], a[:, 3:5], a[:, 5], a[:, 6]
    is_arc = curv != 0.0
    li, ai = np.flatnonzero(~is_arc), np.flatnonzero(is_arc)
    # Pose.direction's libm cos and sin (numpy's may differ in the last bit).
    direction = np.array([[math.cos(h), math.sin(h)] for h in a[li, 2].tolist()]).reshape(-1, 2)
    lines = _LineTable(li, start[li], end[li], direction, lengths[li])
    at = _ArcTable.of(ai, [segments[i] for i in ai], start[ai], end[ai])
    offsets = np.concatenate([[0.0], np.cumsum(lengths)])
    return _LineArcTable(
        True, tuple(segments), offsets, lengths, start, a[:, 2], end, is_arc, curv, lines, at
    )


def _line_arc_conflicts(
    table: _LineArcTable,
    obstacles: Sequence[Any],
    centers: np.ndarray,
    radii: np.ndarray,
    r: float,
) -> tuple[ObstacleConflict, ...]:
    """:func:`_general_conflicts` of a path of lines and arcs only, the same operations on
    the same values (so the same result, bit for bit) without building a model: every
    clearance profile is closed form there."""
    rho = radii + r
    total = float(table.offsets[-1])
    n_p, m = table.lengths.size, centers.shape[0]
    value = np.full((n_p, m), np.inf)
    if table.lines.index.size:
        value[table.lines.index] = _line_distances(table.lines, centers)[0]
    if table.arcs.index.size:
        value[table.arcs.index] = _arc_distances(table.arcs, centers)[0]
    runs: list[list[_Run]] = [[] for _ in range(m)]
    for i, j in zip(*np.nonzero(value - rho[None, :] < 0.0), strict=True):
        arc = bool(table.is_arc[i])
        end = () if arc else (float(table.end[i, 0]), float(table.end[i, 1]))
        runs[j].extend(
            _line_arc_runs(
                "arc" if arc else "line",
                table.segments[i],
                float(table.offsets[i]),
                end,
                centers[j],
                float(rho[j]),
            )
        )

    def point_at(x: float) -> np.ndarray:
        idx, local = _locate_on(table.offsets, table.lengths, total, np.array([x]))
        st = table.start[idx]
        return _closed_poses(
            st[:, 0],
            st[:, 1],
            table.heading[idx],
            table.curv[idx],
            local,
            ~table.is_arc[idx],
        )[0, :2]

    merged = [_merge_runs(runs[j], total) for j in range(m)]
    return _conflicts_of(merged, obstacles, radii, r, point_at)


def _pair_inputs(path_a, speed_a, radius_a, path_b, speed_b, radius_b):
    _check_path("path_a", path_a)
    _check_path("path_b", path_b)
    va, vb = positive_number("speed_a", speed_a), positive_number("speed_b", speed_b)
    ra, rb = positive_number("radius_a", radius_a), positive_number("radius_b", radius_b)
    times, (a, b) = _fleet(
        [(path_a, va, ra, math.inf), (path_b, vb, rb, math.inf)], motion_only=True
    )
    return times, a, b


def separation(
    path_a: Path,
    speed_a: float,
    radius_a: float,
    path_b: Path,
    speed_b: float,
    radius_b: float,
) -> SeparationResult:
    """Smallest distance between two UAVs' safety circles at equal times.

    Both leave at ``t = 0`` and fly at constant speed; a UAV that has arrived has left the
    airspace, so the pair is compared for ``t`` in ``[0, min(T_a, T_b)]`` with
    ``T = length / speed``.  Paths that cross at different times are not in conflict.

    Returns
    -------
    SeparationResult
        The minimum of ``|p_a(v_a t) - p_b(v_b t)| - r_a - r_b``, exact to rounding.
    """
    times, a, b = _pair_inputs(path_a, speed_a, radius_a, path_b, speed_b, radius_b)
    knots, _ = _pair_analysis(a, b, times, None)
    t, value = _knots_min(knots)
    return _separation_at(t, value, a, b)


def conflict_intervals(
    path_a: Path,
    speed_a: float,
    radius_a: float,
    path_b: Path,
    speed_b: float,
    radius_b: float,
) -> tuple[SeparationConflict, ...]:
    """Every contiguous time interval during which two UAVs' safety circles overlap deeper
    than :data:`SEPARATION_TOLERANCE` (conventions of :func:`separation`)."""
    times, a, b = _pair_inputs(path_a, speed_a, radius_a, path_b, speed_b, radius_b)
    knots, evaluate = _pair_analysis(a, b, times, 0.0)
    return tuple(_pair_conflicts(knots, evaluate, a, b))


def arrival_times(paths: Mapping[str, Path], speeds: Mapping[str, float]) -> dict[str, float]:
    """Arrival time ``length / speed`` of each path (common departure at ``t = 0``)."""
    out = {}
    for uav_id, path in paths.items():
        if uav_id not in speeds:
            raise ValueError(f"speeds has no entry for {uav_id!r}")
        out[uav_id] = float(path.length) / positive_number(f"speeds[{uav_id!r}]", speeds[uav_id])
    return out


# --------------------------------------------------------------------------------------
# verify
# --------------------------------------------------------------------------------------


def _continuity_violations(model: _Model, uav_id: str, speed: float) -> list[Violation]:
    out = []
    for a, b in zip(model.pieces[:-1], model.pieces[1:], strict=True):
        end, start = a.end, b.start
        dist, dh = pose_gap(end, start)
        tol = CONTINUITY_POSITION_TOLERANCE * max(1.0, math.hypot(end.x, end.y))
        if dist > tol or dh > CONTINUITY_HEADING_TOLERANCE:
            out.append(
                Violation(
                    ViolationKind.CONTINUITY,
                    (uav_id,),
                    b.offset,
                    b.offset / speed,
                    dist if dist > tol else dh,
                    (end.x, end.y),
                    f"{type(a.segment).__name__} ends at ({end.x:.9g}, {end.y:.9g}, "
                    f"{end.heading:.9g}) but the next {type(b.segment).__name__} starts at "
                    f"({start.x:.9g}, {start.y:.9g}, {start.heading:.9g}): gap {dist:.3g} in "
                    f"position, {dh:.3g} rad in heading",
                )
            )
    declared = float(model.path.length)
    if abs(declared - model.length) > CONTINUITY_POSITION_TOLERANCE * max(1.0, declared):
        out.append(
            Violation(
                ViolationKind.CONTINUITY,
                (uav_id,),
                model.length,
                model.length / speed,
                abs(declared - model.length),
                (),
                f"the path declares length {declared:.12g} but its segments sum to "
                f"{model.length:.12g}",
            )
        )
    return out


def joint_curvatures(segments: Sequence[Any]) -> list[tuple[float, float]]:
    """The signed curvatures on either side of each joint of consecutive ``segments``:
    ``(kappa at the end of segments[k], kappa at the start of segments[k + 1])``, each from
    the segment's own ``curvature`` (its closed form), ``len(segments) - 1`` pairs.  The
    verifier's curvature-continuity check; the heuristics judge their own paths by it."""
    out = []
    for a, b in zip(segments[:-1], segments[1:], strict=True):
        ka = float(a.curvature(np.array([float(a.length)]))[0])
        kb = float(b.curvature(np.array([0.0]))[0])
        out.append((ka, kb))
    return out


def _curvature_jump_violations(
    model: _Model, uav_id: str, speed: float, kappa_max: float
) -> list[Violation]:
    """Joints where the signed curvature jumps by more than :data:`CURVATURE_JUMP_TOLERANCE`
    times ``kappa_max`` (checked for :data:`CURVATURE_CONTINUOUS_FAMILIES` only)."""
    out = []
    tol = CURVATURE_JUMP_TOLERANCE * kappa_max
    sides = joint_curvatures([piece.segment for piece in model.pieces])
    for a, b, (ka, kb) in zip(model.pieces[:-1], model.pieces[1:], sides, strict=True):
        jump = abs(kb - ka)
        if jump > tol:
            end = a.end
            out.append(
                Violation(
                    ViolationKind.CONTINUITY,
                    (uav_id,),
                    b.offset,
                    b.offset / speed,
                    jump / kappa_max,
                    (end.x, end.y),
                    f"the curvature jumps from {ka:.9g} at the end of a "
                    f"{type(a.segment).__name__} to {kb:.9g} at the start of the next "
                    f"{type(b.segment).__name__} ({jump / kappa_max:.3g} kappa_max): the "
                    "plan's family must be curvature-continuous",
                )
            )
    return out


def _curvature_violations(model: _Model, uav_id: str, speed: float, kappa_max: float):
    out = []
    for run in _curvature_runs(model, kappa_max * (1.0 + CURVATURE_TOLERANCE)):
        p = _point_at(model, run.x)
        out.append(
            Violation(
                ViolationKind.CURVATURE,
                (uav_id,),
                run.x,
                run.x / speed,
                run.value / kappa_max - 1.0,
                (float(p[0]), float(p[1])),
                f"|kappa| = {run.value:.9g} > kappa_max = {kappa_max:.9g} (ratio "
                f"{run.value / kappa_max:.9g}) on s in [{run.start:.9g}, {run.end:.9g}]",
            )
        )
    return out


def _heading_error(a: float, b: float) -> float:
    return abs(float(wrap_angle(a - b)))


def _waypoint_violations(model: _Model, uav: Any) -> list[Violation]:
    """Start and end poses; intermediate waypoints visited in order (see :func:`verify`)."""
    out: list[Violation] = []
    waypoints = tuple(uav.waypoints)
    speed = float(uav.speed)

    def add(s: float, amount: float, where: np.ndarray, detail: str) -> None:
        out.append(
            Violation(
                ViolationKind.WAYPOINT,
                (uav.id,),
                float(s),
                float(s) / speed,
                float(amount),
                (float(where[0]), float(where[1])),
                detail,
            )
        )

    at_ends = model.grid_s.size == 2 and model.grid_s[0] == 0.0 and model.grid_s[1] == model.length
    ends = model.grid_poses if at_ends else _model_poses(model, np.array([0.0, model.length]))

    def check_end(index: int, s: float, which: str) -> None:
        wp = waypoints[index]
        pose = ends[0] if s == 0.0 else ends[1]
        tol = WAYPOINT_POSITION_TOLERANCE * max(1.0, math.hypot(wp.x, wp.y))
        dist = math.hypot(pose[0] - wp.x, pose[1] - wp.y)
        if dist > tol:
            add(
                s,
                dist,
                pose,
                f"the path {which} at ({pose[0]:.9g}, {pose[1]:.9g}), "
                f"{dist:.3g} from waypoints[{index}] ({wp.x:.9g}, {wp.y:.9g})",
            )
        if wp.heading is not None:
            err = _heading_error(pose[2], wp.heading)
            if err > WAYPOINT_HEADING_TOLERANCE:
                add(
                    s,
                    err,
                    pose,
                    f"the path {which} with heading {pose[2]:.9g} rad but "
                    f"waypoints[{index}] asks for {wp.heading:.9g} rad (off by {err:.3g})",
                )

    if not waypoints:
        return out
    check_end(0, 0.0, "starts")
    inner = waypoints[1:-1]
    if inner:
        pts = np.array([[w.x, w.y] for w in inner])
        tols = WAYPOINT_POSITION_TOLERANCE * np.maximum(1.0, np.hypot(pts[:, 0], pts[:, 1]))
        near = _nearest(model, pts, tols)
        profiles = _circle_profiles(model, pts, tols, 0.0, near=near, exact_runs=False)
        all_visits = sorted(
            {
                run.x
                for wp, prof in zip(inner, profiles, strict=True)
                if wp.heading is not None
                for run in prof.runs
            }
        )
        pose_of = {x: n for n, x in enumerate(all_visits)}
        run_poses = None
        s_prev = 0.0
        for k, (wp, prof, tol) in enumerate(zip(inner, profiles, tols, strict=True), start=1):
            visits = [run.x for run in prof.runs if run.x >= s_prev]
            if not visits:
                closest = _circle_profiles(
                    model,
                    pts[k - 1 : k],
                    np.array([tol]),
                    None,
                    near=_clearance_near(model, pts[k - 1 : k]),
                )[0]
                where = _point_at(model, closest.s)
                order = (
                    f"; it comes within tolerance only before the visit of waypoints"
                    f"[{k - 1}] at s = {s_prev:.9g} (out of order)"
                    if prof.runs
                    else ""
                )
                add(
                    closest.s,
                    closest.value + tol,
                    where,
                    f"waypoints[{k}] ({wp.x:.9g}, {wp.y:.9g}) missed: closest approach "
                    f"{closest.value + tol:.3g} at s = {closest.s:.9g}{order}",
                )
                continue
            chosen = 0
            if wp.heading is not None:
                # The poses of every visit of every waypoint with a heading, in one batch.
                if run_poses is None:
                    run_poses = _model_poses(model, np.array(all_visits))
                poses = np.array([run_poses[pose_of[v]] for v in visits])
                errs = np.abs(wrap_angle(poses[:, 2] - wp.heading))
                ok = np.flatnonzero(errs <= WAYPOINT_HEADING_TOLERANCE)
                if ok.size:
                    chosen = int(ok[0])
                else:
                    add(
                        visits[0],
                        errs[0],
                        poses[0],
                        f"waypoints[{k}] ({wp.x:.9g}, {wp.y:.9g}) passed with heading "
                        f"{poses[0, 2]:.9g} rad but it asks for {wp.heading:.9g} rad (off by "
                        f"{errs[0]:.3g})",
                    )
            s_prev = visits[chosen]
    check_end(len(waypoints) - 1, model.length, "ends")
    return out


def _obstacle_label(index: int, obstacle: Any, field: str) -> str:
    c = obstacle.safety_circle
    return (
        f"{field}[{index}] ({type(obstacle).__name__.lower()}, safety circle centre "
        f"({c.center[0]:.9g}, {c.center[1]:.9g}) radius {c.radius:.9g})"
    )


def _sort_key(order: Mapping[str, int]) -> Callable[[Violation], tuple]:
    kinds = list(ViolationKind)

    def key(v: Violation) -> tuple:
        s = math.inf if math.isnan(v.s) else v.s
        return (order.get(v.uavs[0], len(order)), v.uavs, s, kinds.index(v.kind))

    return key


def verify(scenario: Any, plan: Any, *, include_unmapped: bool = True) -> Report:
    """Judge a plan against its scenario.

    Checks, for every UAV of the scenario:

    * **continuity**: consecutive segments meet in position and heading (plans loaded by
      other tools may bypass :class:`~planner.curves.path.Chain`'s check), and for a plan
      of :data:`CURVATURE_CONTINUOUS_FAMILIES` (``plan.family``) in curvature, to
      :data:`CURVATURE_JUMP_TOLERANCE` of ``kappa_max``;
    * **curvature**: ``|kappa| <= kappa_max (1 + CURVATURE_TOLERANCE)`` everywhere;
    * **obstacles**: its safety circle never overlaps an obstacle's safety circle deeper
      than :data:`CLEARANCE_TOLERANCE` (one violation per obstacle and contiguous stretch);
    * **waypoints**: the path starts at the first waypoint and ends at the last (position
      to :data:`WAYPOINT_POSITION_TOLERANCE`, heading to :data:`WAYPOINT_HEADING_TOLERANCE`
      when given) and passes every intermediate waypoint in order: the first local closest
      approach within tolerance after the previous visit (preferring one with the right
      heading when the waypoint has one).  3D waypoints are checked in ``x, y`` only;
    * **separation**: for each pair, the safety circles at equal times (one violation per
      pair and contiguous time interval);
    * **arrival**: with ``scenario.arrival`` ``"simultaneous"`` or ``"time"`` (judged like
      simultaneous for now) the arrival times ``length / speed`` must agree to
      :data:`ARRIVAL_TOLERANCE` of the latest; ``"free"`` has no arrival check;
    * **missing**: every UAV has a path and every path belongs to a UAV.

    Conventions: common departure at ``t = 0`` at the scenario's speeds, ``t = s / speed``;
    a UAV that has arrived leaves the airspace (it is no longer compared with the others).

    Parameters
    ----------
    scenario : Scenario
    plan : Plan
        ``paths`` maps UAV ids to paths; ``speeds`` must agree with the scenario.
    include_unmapped : bool
        Also check the scenario's unmapped obstacles (default: they are physically there,
        whether or not the planner knew of them).

    Returns
    -------
    Report
        Violations sorted by UAV (scenario order), then arc length.

    Raises
    ------
    ValueError
        A path that is not a Path, or a plan speed that contradicts the scenario.
    """
    uavs = tuple(scenario.uavs)
    order = {u.id: i for i, u in enumerate(uavs)}
    paths = dict(plan.paths)
    plan_speeds = dict(getattr(plan, "speeds", None) or {})
    violations: list[Violation] = []

    for uav_id in paths:
        if uav_id not in order:
            violations.append(
                Violation(
                    ViolationKind.MISSING,
                    (uav_id,),
                    math.nan,
                    math.nan,
                    math.nan,
                    (),
                    f"the plan has a path for {uav_id!r}, which is not a UAV of the scenario "
                    f"(its UAVs: {', '.join(order)})",
                )
            )
    flying = []
    for uav in uavs:
        if uav.id not in paths:
            violations.append(
                Violation(
                    ViolationKind.MISSING,
                    (uav.id,),
                    math.nan,
                    math.nan,
                    math.nan,
                    (),
                    f"the plan has no path for {uav.id!r}",
                )
            )
            continue
        _check_path(f"plan.paths[{uav.id!r}]", paths[uav.id])
        speed = positive_number(f"scenario UAV {uav.id!r} speed", uav.speed)
        if uav.id in plan_speeds:
            ps = float(plan_speeds[uav.id])
            if not abs(ps - speed) <= SPEED_TOLERANCE * speed:
                raise ValueError(
                    f"plan.speeds[{uav.id!r}] is {ps!r} but the scenario's UAV {uav.id!r} "
                    f"flies at {speed!r}; a plan must use its scenario's speeds"
                )
        flying.append(uav)

    obstacles = list(scenario.obstacles)
    labels = [_obstacle_label(i, o, "obstacles") for i, o in enumerate(obstacles)]
    if include_unmapped:
        unmapped = list(getattr(scenario, "unmapped_obstacles", ()) or ())
        labels += [_obstacle_label(i, o, "unmapped_obstacles") for i, o in enumerate(unmapped)]
        obstacles += unmapped
    centers, radii = _circles_of(obstacles)

    specs = []
    for uav in flying:
        kappa_max = positive_number(f"scenario UAV {uav.id!r} kappa_max", uav.kappa_max)
        radius = positive_number(f"scenario UAV {uav.id!r} safety_radius", uav.safety_radius)
        specs.append(
            (paths[uav.id], float(uav.speed), radius, kappa_max * (1.0 + CURVATURE_TOLERANCE))
        )
    times, flights = _fleet(specs) if specs else (np.zeros(1), [])
    models = {uav.id: f.model for uav, f in zip(flying, flights, strict=True)}

    max_ratio = 0.0
    curvature_continuous = getattr(plan, "family", None) in CURVATURE_CONTINUOUS_FAMILIES
    for uav in flying:
        model, speed, kappa_max = models[uav.id], float(uav.speed), float(uav.kappa_max)
        violations += _continuity_violations(model, uav.id, speed)
        if curvature_continuous:
            violations += _curvature_jump_violations(model, uav.id, speed, kappa_max)
        max_ratio = max(max_ratio, float(_curvature_peak(model)[0] / kappa_max))
        violations += _curvature_violations(model, uav.id, speed, kappa_max)
        violations += _waypoint_violations(model, uav)

    # Obstacles: the closed forms and samples give every UAV's attained clearances; only
    # what could fall below the smallest of them (or zero) is refined.
    min_clear = math.inf
    if obstacles and flying:
        pre = {u.id: _nearest_closed(models[u.id], centers) for u in flying}
        bound = min(float((pre[u.id].upper - radii - u.safety_radius).min()) for u in flying)
        # Sampled pieces farther than that bound from every circle cannot hold the minimum
        # nor an overlap: they are bounded by their discs, not measured.
        nearest = {
            u.id: _nearest_sampled(
                models[u.id], centers, pre[u.id], radii + u.safety_radius + max(0.0, bound)
            )
            for u in flying
        }
        upper = min(
            float((nearest[u.id].value - radii[None, :] - u.safety_radius).min()) for u in flying
        )
        for uav in flying:
            r = float(uav.safety_radius)
            profiles = _circle_profiles(
                models[uav.id], centers, radii + r, max(0.0, upper), near=nearest[uav.id]
            )
            min_clear = min(min_clear, min(p.value for p in profiles))
            for prof, label, radius in zip(profiles, labels, radii, strict=True):
                tol = CLEARANCE_TOLERANCE * max(1.0, radius + r)
                for run in prof.runs:
                    if run.value >= -tol:
                        continue
                    p = run.point if run.point else tuple(_point_at(models[uav.id], run.x))
                    violations.append(
                        Violation(
                            ViolationKind.OBSTACLE,
                            (uav.id,),
                            run.x,
                            run.x / uav.speed,
                            -run.value,
                            (float(p[0]), float(p[1])),
                            f"{label}: safety circles overlap by {-run.value:.9g} on s in "
                            f"[{run.start:.9g}, {run.end:.9g}]",
                        )
                    )

    # Separation: pairs are refined where they could fall below the smallest sampled
    # separation (or zero).
    min_sep = math.inf
    if len(flying) >= 2:
        pairs = [(i, j) for i in range(len(flying)) for j in range(i + 1, len(flying))]
        # Every flight's poses at all the window ends its pairs ask for, in one evaluation.
        wanted: list[list[np.ndarray]] = [[] for _ in flights]
        for i, j in pairs:
            n = _pair_grid(flights[i], flights[j], times).size
            if n:
                wanted[i].append(_window_ends(n))
                wanted[j].append(wanted[i][-1])
        for flight, idx in zip(flights, wanted, strict=True):
            if idx:
                flight.grid.at(np.unique(np.concatenate(idx)))
        windows = {p: _pair_windows(flights[p[0]], flights[p[1]], times) for p in pairs}
        # The smallest window end over all pairs bounds the smallest separation from above:
        # only windows that could fall below it (or zero) are sampled in full.
        coarse = max(0.0, min(float(w.f_ends.min(initial=math.inf)) for w in windows.values()))
        # The grid times of the windows that will be sampled, again one evaluation a flight.
        wanted = [[] for _ in flights]
        for (i, j), w in windows.items():
            kept = _kept_grid(w, coarse)
            wanted[i].append(kept)
            wanted[j].append(kept)
        for flight, idx in zip(flights, wanted, strict=True):
            if idx:
                flight.grid.at(np.unique(np.concatenate(idx)))
        problems = {
            p: _pair_problem(flights[p[0]], flights[p[1]], times, windows[p], coarse) for p in pairs
        }
        upper = min(float(problems[p][1].f.min(initial=math.inf)) for p in pairs)
        for (i, j), (x, e, evaluate, bounds) in problems.items():
            a, b = flights[i], flights[j]
            knots = _analyse(x, e, evaluate, bounds, max(0.0, upper))
            min_sep = min(min_sep, _knots_min(knots)[1])
            ida, idb = flying[i].id, flying[j].id
            for c in _pair_conflicts(knots, evaluate, a, b):
                violations.append(
                    Violation(
                        ViolationKind.SEPARATION,
                        (ida, idb),
                        c.s_a,
                        c.t,
                        c.depth,
                        (float(c.point_a[0]), float(c.point_a[1])),
                        f"safety circles of {ida} and {idb} overlap by {c.depth:.9g} for t in "
                        f"[{c.t_start:.9g}, {c.t_end:.9g}]; {idb} at s = {c.s_b:.9g}, "
                        f"({c.point_b[0]:.9g}, {c.point_b[1]:.9g})",
                    )
                )

    lengths = {u.id: float(paths[u.id].length) for u in flying}
    arrivals = {u.id: lengths[u.id] / float(u.speed) for u in flying}
    length_spread = max(lengths.values()) - min(lengths.values()) if lengths else 0.0
    arrival_spread = max(arrivals.values()) - min(arrivals.values()) if arrivals else 0.0
    if str(getattr(scenario, "arrival", "simultaneous")) in ("simultaneous", "time") and arrivals:
        latest = max(arrivals, key=arrivals.__getitem__)
        earliest = min(arrivals, key=arrivals.__getitem__)
        if arrival_spread > ARRIVAL_TOLERANCE * arrivals[latest]:
            listed = ", ".join(f"{k}: {v:.9g}" for k, v in arrivals.items())
            violations.append(
                Violation(
                    ViolationKind.ARRIVAL,
                    (earliest, latest),
                    math.nan,
                    arrivals[latest],
                    arrival_spread,
                    (),
                    f"arrival times differ by {arrival_spread:.9g} ({listed})",
                )
            )

    violations.sort(key=_sort_key(order))
    return Report(
        feasible=not violations,
        max_curvature_ratio=max_ratio,
        min_obstacle_clearance=min_clear,
        min_separation=min_sep,
        length_spread=length_spread,
        arrival_spread=arrival_spread,
        violations=tuple(violations),
    )


__all__ = [
    "ARRIVAL_TOLERANCE",
    "CLEARANCE_TOLERANCE",
    "CURVATURE_TOLERANCE",
    "SEPARATION_TOLERANCE",
    "WAYPOINT_HEADING_TOLERANCE",
    "WAYPOINT_POSITION_TOLERANCE",
    "ClearanceResult",
    "CurvatureExcess",
    "CurvatureMax",
    "ObstacleConflict",
    "SeparationConflict",
    "SeparationResult",
    "arrival_times",
    "clearances",
    "conflict_intervals",
    "curvature_excess",
    "curvature_profile_max",
    "min_clearance",
    "obstacle_conflicts",
    "separation",
    "verify",
]
