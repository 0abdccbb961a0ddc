"""Step (v) of the cooperative loop: stretch one UAV's path to a target length, exactly.

The path is a chain of legs, one per consecutive pose pair.  :func:`stretch_to_length` makes
its length equal ``target_length`` (to :data:`STRETCH_TOLERANCE` relative) without moving the
poses, keeping every leg flyable (radii ``>= 1 / kappa_max``; clothoid sharpness within its
bound), tangent-continuous (Dubins) or curvature-continuous (clothoid), and preferring a
stretch that stays clear of the given obstacles.

Candidates, in this order; the first whose changed legs clear every obstacle wins:

1. **Shape parameters** (``how="radii"`` for Dubins, ``"curvature"`` for clothoid).  A
   *knob* is one continuous parameter ``x`` of one leg (``x = 1``: the leg as given):

   - Dubins: a scale on all the leg's radii keeping its word (``"radii"``), on one arc's
     radius (``"arc 1"``, ...), or the radius of the shortest word (``"shortest"``);
   - clothoid: the turns' curvature ``kappa_leg / x`` keeping the CC word, or of the
     shortest CC word (sharpness unchanged).

   The "shortest" knobs continue where a word ends: when an arc's sweep reaches zero the
   word with that letter flipped carries on the same path (RSR becomes RSL), and the
   shortest word follows it.  Radii run from ``1 / kappa_max`` up to
   :data:`MAX_RADIUS_FACTOR` times the target length.  For a fixed word the leg's length is
   closed-form and continuous in ``x`` while the word exists and no sweep wraps to a full
   turn.  A geometric scan (:data:`SCAN_RATIO`) from ``x = 1`` brackets the needed length and
   :func:`scipy.optimize.brentq` solves it to :data:`SOLVE_TOLERANCE`; every root is
   checked, brackets across a jump of the total turning (a wrap, a word ending) are
   resampled so only continuous pieces are solved, and a solve narrowing onto a jump of the
   length that the turning did not show is given up (:data:`JUMP_RULE`).  A CSC word's knob
   is not scanned when :func:`_csc_reach_bound` proves (closed form: the length is
   non-decreasing in the radii between the word's end and its arcs' wraps) that no sample
   reaches the need; the greedy split scans it after all if it could matter.

   *Distribution rule*: knobs that can take the whole deficit alone come first (those
   keeping the word before the any-word ones), in increasing order of the change
   ``|log x|`` they need -- the leg with the most capacity per unit change, so the
   stretched path stays closest to the safe path it came from.
   Then one knob turned on every leg by a common factor; then several legs (each leg's
   knob with the largest gain first, set to its longest scanned length, until the rest
   fits the next knob, which is solved).

2. **Loops** (``how="loop"``), when radii cannot reach the target (a straight leg, a word
   that saturates or ends).  A full turn is inserted at the start of a leg's straight piece
   (tangent to it; legs with the longest straight first) or at its start or end pose, on
   either side.  Dubins: an :class:`~planner.curves.path.Arc` of sweep ``+-2 pi k`` and
   radius ``deficit / (2 pi k) >= 1 / kappa_max`` (closed form).  Clothoid: a CC turn of
   deflection ``2 pi k`` (clothoid, arc, clothoid), which ends on its start's line
   ``2 x_Omega`` ahead and so replaces that much of a straight; its curvature is root-found for
   the net length.  ``k = 1`` first, then the tightest loiter.  A deficit below the smallest
   loop is met by the smallest loop plus a knob shrinking another leg by the excess (legs
   whose radii are above the bound).

3. **Detour waypoint** (``how="detour"``).  A pose offset sideways by ``d`` from a leg's
   midpoint (a clothoid leg: its zero-curvature point nearest the middle), heading kept,
   splits the leg into two shortest flyable legs; ``d`` is found by scan and ``brentq`` and
   the pose recorded as an :class:`~planner.plan.AddedWaypoint` of kind ``"length"``.  Legs
   are tried longest first, left then right.  A turned clothoid waypoint's scan that
   :data:`CC_DUBINS_BOUND_RULE` proves wholly above the need is not measured.  When no
   single leg can take the deficit (short legs, each with little room for an S-bend),
   detours on several legs: each leg's continuous detour branch with the largest gain
   first, set to its longest sample, until the rest fits the next, which is solved; then
   the deficit spread over the legs in proportion to their gains (all legs, all but one,
   all but two: :data:`LEAVE_TWO_OUT_RULE`).

When nothing reaches the target the legs come back unchanged with ``exact=False`` and a
reason.  That happens for deficits smaller than a loop on legs through tight turns: paths
of bounded curvature between such poses can have no length in a gap above the leg's own
(the S-turn on touching minimum circles cannot be lengthened at all without a loop).

PH paths are stretched by their end-derivative magnitudes, delegated to
:func:`planner.heuristics.ph_chain.stretch_by_speeds` (``how="speeds"``); where those cannot
reach the target (a leg at its curvature bound, a straight leg), by :data:`PH_GUIDE_RULE`
(``how="guide"``): a Dubins guide through the same poses is stretched by everything above
and followed by PH quintics, exact by secant steps on the guide's target.  Where a PH path
must stay curvature-continuous and neither reaches the target, :func:`ph_g2_detour`
(``how="detour"``): every leg re-made as the G2 PH follower of its shortest CC path
(:func:`ph_g2_follower`, one quintic per guide piece matching its end curvatures) and one
leg split by a detour waypoint whose offset is root-found to the exact length.

Obstacles: a candidate is *clear* when none of the legs it changed meets an obstacle's safety
circle inflated by the UAV's ``safety_radius``: decided on dense samples where that is
rigorous, else by :func:`planner.heuristics.conflicts.obstacle_hits` (see
:meth:`_Obstacles.depth`).  When every candidate hits, the one with the least total
penetration depth is returned with a reason saying so.  These checks are the method's
preference only: :func:`planner.verify` judges the plan.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property, lru_cache
from itertools import islice
from typing import Any, NamedTuple

import numpy as np
from scipy.optimize import brentq
from scipy.special import fresnel

from planner.curves import clothoid, dubins
from planner.curves.path import Arc, Chain, Line, flatten
from planner.families import check_family
from planner.geometry import Pose, positive_number
from planner.plan import AddedWaypoint

#: The project's equal-length promise: ``|length - target| <= STRETCH_TOLERANCE * target``.
STRETCH_TOLERANCE = 1e-9
#: What each root-find aims for (relative to the target): three orders below the promise, so
#: that summing the legs' lengths and rebuilding the path from its parameters (rounding at
#: ~1e-15) can never push an accepted root past :data:`STRETCH_TOLERANCE`.
SOLVE_TOLERANCE = 1e-12
#: Geometric step of the parameter scans.  Fine enough that a bracket rarely straddles two
#: crossings of the target (which ``brentq`` would miss), coarse enough that a scan over
#: radii up to the target length costs ~20 closed-form evaluations.
SCAN_RATIO = 1.25
#: Radii are enlarged up to this times the target length: beyond, a leg's turns would be
#: wider than the whole path is long, and a loop or a detour is the better stretch.
MAX_RADIUS_FACTOR = 1.0
#: The legs must join the poses to this distance (relative to ``max(1, |p|)``) and heading
#: (radians): the accuracy every curve family promises for its end poses.
POSE_TOLERANCE = 1e-9
#: A leg's radius (curvature) may miss the bound ``1 / kappa_max`` by this fraction: rounding
#: in the caller's construction, not an unflyable leg.
BOUND_TOLERANCE = 1e-12
#: Obstacle checks sample each changed leg every this fraction of the UAV's safety radius,
#: with at least CULL_SAMPLES and at most MAX_SAMPLES samples: the band of half a spacing
#: around each inflated circle, where samples cannot decide and the exact detector is called,
#: stays narrow compared with the UAV's own size.
SAMPLE_SPACING_FRACTION = 0.25
CULL_SAMPLES = 129
MAX_SAMPLES = 2049
#: A CC path's curvature at a joint between turns is zero up to this (rounding of
#: ``kappa0 + sharpness * length`` at the end of a clothoid).
ZERO_CURVATURE = 1e-9
#: Between two scan samples the arcs' total turning changes continuously by much less than
#: this; a larger change is an arc wrapping through zero to a full turn (+-2 pi), where the
#: length jumps by the full circle.
WRAP_TURNING = math.pi
#: At most this many candidates of each kind (single knobs, joint, greedy, loops, detours,
#: multi-detours) are checked against the obstacles: when they all hit, more of the same
#: kind (another anchor or side) rarely clears, and each check costs a clearance analysis.
STAGE_LIMIT = 12
#: A multi-detour whose first detours' depths already sum to the best stretch's depth times
#: ``1 +`` this is dropped unmeasured (it could not be strictly less deep, so never chosen):
#: the margin is far above the relative rounding of summing a few dozen non-negative depths
#: in two orders (~1e-14); it only makes the drop a little less eager.
PRUNE_MARGIN = 1e-9
#: Which further multi-detour candidates are tried when every earlier one meets an obstacle.
LEAVE_TWO_OUT_RULE = (
    "after the deficit spread over every leg's detour and over all legs but one (each left "
    "out in turn), it is spread over all legs but two (each pair left out in turn, the "
    f"legs of the largest gains first), at most {STAGE_LIMIT} less 2 less the number of "
    "free legs such groups tried (whether or not their candidate is measured), so that the "
    "stage stays within its limit: a leg whose detour meets an obstacle at every share is "
    "then left out together with another, and one round can find the clear stretch that a "
    "second round, the leg kept fixed, would"
)
#: How many legs :func:`_multi_detour_candidates` leaves out together: 2 is
#: :data:`LEAVE_TWO_OUT_RULE` (1, the stage before it, is kept for tests of plans that needed
#: a second round without it).
LEAVE_OUT_MAX = 2
#: Interior samples when a scan bracket has a turning jump (see :func:`_roots`).
REFINE_SAMPLES = 8
#: :data:`JUMP_RULE`'s parameters: the width of the sign-changing sub-bracket, as a fraction
#: of the bracket's, and the share of the bracket's first length difference still across it.
#: Where the word is fixed and exists, the length is a closed form in the knob, smooth except
#: where the word ends at a tangency, where it goes like a square root; either way a sub-bracket
#: of a fraction ``f`` of the width has at most about ``sqrt(f) = 1e-3`` of the difference
#: (500 times below the share).  Measured on every root solved in the 18 built-in plans and the
#: two chapter-setting rows: a sub-bracket at a real root keeps at most ``1.0e-6`` of the first
#: difference, and every give-up happens where the old solve converged onto a jump (no root).
#: (1e-10 gives up on the same brackets with ~1.6x the evaluations; 1e-3 with ~0.7x, but
#: with only 16x margin on a square root.)
JUMP_WIDTH_FRACTION = 1e-6
JUMP_SHARE = 0.5
#: How a root-find handles a bracket across which the length jumps.
JUMP_RULE = (
    "a root-find on a sign-changing bracket of a scan is given up (no root) once the bracket "
    f"it has narrowed to is below {JUMP_WIDTH_FRACTION:g} of the bracket's width while the "
    f"length still differs across it by more than {JUMP_SHARE:g} of its first difference: a "
    "length continuous there (even like a square root, at a tangency) would differ by about "
    f"{math.sqrt(JUMP_WIDTH_FRACTION):g} of it, so the length jumps inside (a word ends, an "
    "arc wraps) and the sign change is no root"
)
#: Turn geometries kept by :func:`_cc_geometry`: a detour scan measures every offset at its
#: leg's one peak, and the geometry carries its turn family (built on first use).
GEOMETRY_CACHE_SIZE = 256
#: Detour offsets are scanned from this fraction of the leg's length.
DETOUR_FIRST_OFFSET = 1e-3
#: Headings of a detour waypoint relative to its anchor's, toward the detour's side, in the
#: order tried: parallel first (the chapter's waypoint), then turned.  Between poses close
#: compared with the turn radius, a parallel waypoint's legs jump from S-bends to loops as
#: the offset grows, leaving lengths in between unreachable; turned waypoints fill the gap.
DETOUR_TURNS = (0.0, -math.pi / 2, math.pi / 2, -math.pi / 4, math.pi / 4)
#: Clothoid legs try the first this many of :data:`DETOUR_TURNS` (parallel and the quarter
#: turns): a CC leg costs several times a Dubins leg to measure.
CC_DETOUR_TURNS = 3
#: How a clothoid detour scan is known to have no root without measuring its CC legs.
CC_DUBINS_BOUND_RULE = (
    "a CC leg whose turns peak at curvature kappa has |curvature| <= kappa everywhere, so by "
    "Dubins' theorem it is no shorter than the shortest Dubins path of radius 1 / kappa "
    "between its poses; a turned detour waypoint whose two Dubins legs are longer than the "
    "need at every scanned offset has CC legs longer than the need there too: the scan has "
    "no sample near the need and no sign change, and is not measured"
)
#: :data:`CC_DUBINS_BOUND_RULE`'s margin on the Dubins lengths: the vectorised Dubins kernel
#: and the CC kernel each round to ~1e-14 relative, and a CC leg that is a straight line has
#: the Dubins length exactly; far below any difference between a detour and its need.
CC_DUBINS_BOUND_RTOL = 1e-9
#: Steps on the guide's target in :data:`PH_GUIDE_RULE`: the PH pieces' length follows the
#: guide's with a slope near 1, so each step gains about two digits (measured: 1e-2 to
#: 1e-3 per step on the built-in scenarios) and ten reach :data:`GUIDE_TOLERANCE`; failing
#: to converge means a jump (a word change).
GUIDE_ITERATIONS = 12
#: The guided PH length counts as exact to this (relative): half the promise
#: :data:`STRETCH_TOLERANCE`, so summing the pieces again cannot exceed it.
GUIDE_TOLERANCE = 0.5 * STRETCH_TOLERANCE
#: Guides tried, at the first of these many ratios of
#: :data:`~planner.heuristics.legs.PH_FOLLOW_RATIOS`: a tighter guide when a PH piece along
#: a looser one exceeds ``kappa_max``.
GUIDE_RATIOS = 3
#: How a PH path is stretched when its end-derivative magnitudes cannot reach the target.
PH_GUIDE_RULE = (
    "when the speeds cannot reach the target, the UAV's poses are joined by Dubins paths of "
    "radius 1 / (0.95 kappa_max) (0.9, 0.8 if a PH piece along it is not flyable), "
    "stretched as a Dubins path (radii, loops, detours), and "
    "followed by PH quintics (one per straight and per 45 degrees of arc, tangent-continuous "
    "joints); the guide's target is corrected by secant steps until the PH length is exact"
)

_TWO_PI = 2.0 * math.pi
#: brentq's smallest allowed relative tolerance: roots to the last few ulps.
_RTOL = 4.0 * float(np.finfo(float).eps)
#: brentq's iteration cap: at _RTOL a bracket of any double width needs fewer than ~110
#: bisection-rate steps, so this is reached only by a non-finite function.
_BRENT_ITERATIONS = 200
#: Knobs that may change the leg's word.
_ANY_WORD = ("shortest", "kappa, any word")
_HOWS = ("radii", "curvature", "speeds", "guide", "loop", "detour", "none")


@dataclass(frozen=True)
class Stretch:
    """One UAV's path stretched to a target length.

    Attributes
    ----------
    path : Chain
        The new legs chained.
    legs : tuple of Path
        One per consecutive pair of :attr:`poses` (a leg with a loop is a ``Chain``).
    poses : tuple of Pose
        The poses, unchanged unless a detour waypoint was added (``how="guide"``: also the
        joints of the PH quintics that follow the guide).
    target_length : float
    exact : bool
        ``|path.length - target_length| <= STRETCH_TOLERANCE * target_length``.
    how : {"radii", "curvature", "speeds", "guide", "loop", "detour", "none"}
    added : tuple of AddedWaypoint
        The detour waypoint, if any (kind ``"length"``).
    reason : str
        What was done (which legs, parameters, loop or detour), and why the result is not
        clear of the obstacles or not exact when it is not.
    """

    path: Any
    legs: tuple[Any, ...]
    poses: tuple[Pose, ...]
    target_length: float
    exact: bool
    how: str
    added: tuple[AddedWaypoint, ...]
    reason: str

    def __post_init__(self) -> None:
        if self.how not in _HOWS:
            raise ValueError(f"Stretch.how must be one of {_HOWS}, got {self.how!r}")


# --------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------


def _pose_close(a: Pose, b: Pose) -> bool:
    scale = max(1.0, math.hypot(a.x, a.y))
    dh = abs(math.remainder(a.heading - b.heading, _TWO_PI))
    return math.hypot(a.x - b.x, a.y - b.y) <= POSE_TOLERANCE * scale and dh <= POSE_TOLERANCE


def _check_inputs(
    uav_id: Any, poses: Any, legs: Any, family: str
) -> tuple[tuple[Pose, ...], tuple[Any, ...]]:
    check_family(family)
    if not isinstance(uav_id, str) or not uav_id:
        raise ValueError(f"uav_id must be a non-empty string, got {uav_id!r}")
    poses_t = tuple(poses)
    legs_t = tuple(legs)
    for i, p in enumerate(poses_t):
        if not isinstance(p, Pose):
            raise ValueError(f"poses[{i}] must be a Pose, got {type(p).__name__}")
    if len(legs_t) < 1 or len(poses_t) != len(legs_t) + 1:
        raise ValueError(
            f"legs must hold one leg per consecutive pose pair: {len(poses_t)} poses need "
            f"{max(len(poses_t) - 1, 1)} legs, got {len(legs_t)}"
        )
    for i, leg in enumerate(legs_t):
        if not (hasattr(leg, "length") and hasattr(leg, "poses") and hasattr(leg, "start")):
            raise ValueError(f"legs[{i}] must be a Path, got {type(leg).__name__}")
        if not _pose_close(leg.start, poses_t[i]) or not _pose_close(leg.end, poses_t[i + 1]):
            raise ValueError(
                f"legs[{i}] must run from poses[{i}] {poses_t[i]} to poses[{i + 1}] "
                f"{poses_t[i + 1]}, but runs from {leg.start} to {leg.end}"
            )
    return poses_t, legs_t


# --------------------------------------------------------------------------------------
# Knobs: one continuous shape parameter of one leg
# --------------------------------------------------------------------------------------


class _Infeasible(Exception):
    """The word does not exist at a parameter inside a bracket (breaks brentq out)."""


class _Jump(Exception):
    """:data:`JUMP_RULE`: the length jumps inside a bracket (breaks brentq out)."""


class _Converged(Exception):
    """A parameter meeting the residual tolerance (breaks brentq out)."""

    def __init__(self, x: float) -> None:
        super().__init__(x)
        self.x = float(x)


@dataclass(frozen=True)
class _Knob:
    """``measure(x) -> (length, turning)`` (length ``inf`` where the word does not exist;
    turning = total absolute turn of the arcs, radians) and ``build(x)`` of leg ``leg`` for
    ``x`` in ``[lo, hi]``; ``x = 1`` is the leg as given."""

    leg: int
    name: str
    how: str
    lo: float
    hi: float
    measure: Callable[[float], tuple[float, float]]
    build: Callable[[float], Any]
    describe: Callable[[float, Any], str]  # (x, the built leg) -> what was done
    #: ``measure`` of many parameters at once, ``(n,) -> ((n,), (n,))``, where one
    #: vectorised call is cheaper than a loop (the Dubins shortest word).
    measure_many: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None
    #: For fewer than ``row_batch`` parameters, ``measure_many(xs)`` is ``row`` of each
    #: (default ``measure``) bit for bit, row by row: a scan of such a grid measures only the
    #: samples it keeps, one by one (the Dubins kernels' small batches).
    row_batch: int = 0
    row: Callable[[float], tuple[float, float]] | None = None
    #: ``(bound, top, beyond)`` of :func:`_csc_reach_bound` (``bound`` ``inf``: none
    #: proven); a knob whose bound is below its need is not scanned.
    reach: Callable[[], tuple[float, float, float]] | None = None
    #: The length is non-decreasing in ``x`` (the shortest word: by Dubins' theorem the
    #: shortest length at radius ``r`` is that of the best path of curvature ``<= 1 / r``,
    #: and a larger ``r`` only removes paths); :func:`_roots` then bisects a resampled
    #: bracket instead of measuring all of it (:func:`_monotone_crossing`).
    monotone: bool = False

    def point(self) -> Callable[[float], tuple[float, float]] | None:
        """For a monotone knob whose resampled brackets ``measure_many`` measures row by
        row: the function giving each row's numbers alone (else None)."""
        if not self.monotone:
            return None
        if self.measure_many is None:
            return self.measure
        if REFINE_SAMPLES < self.row_batch:
            return self.row or self.measure
        return None


@dataclass(frozen=True)
class _Scan:
    """Contiguous feasible samples of a knob around ``x = 1``, ascending in ``x``."""

    knob: _Knob
    x: np.ndarray
    y: np.ndarray
    turn: np.ndarray
    origin: int  # index of x = 1
    #: First roots found, by (value, tol): the single-knob and the greedy candidates solve
    #: the same scan for the same length (a failing solve, across a jump, is the costliest).
    found: dict[tuple[float, float], float | None] = field(
        default_factory=dict, compare=False, repr=False
    )

    def first_root(self, value: float, tol: float) -> float | None:
        """The first of :meth:`roots` (None: there is none), remembered."""
        key = (value, tol)
        if key not in self.found:
            self.found[key] = next(iter(self.roots(value, tol)), None)
        return self.found[key]

    @property
    def current(self) -> float:
        return float(self.y[self.origin])

    @property
    def gain(self) -> float:
        """Largest length increase the scan reached."""
        return float(self.y.max()) - self.current

    @property
    def best_x(self) -> float:
        return float(self.x[int(np.argmax(self.y))])

    def roots(self, value: float, tol: float) -> Iterator[float]:
        return _roots(
            self.knob.measure,
            self.x,
            self.y,
            self.turn,
            value,
            self.origin,
            tol,
            self.knob.measure_many,
            point=self.knob.point(),
        )


def _scan(knob: _Knob, above: float, below: float) -> _Scan:
    """Scan up from ``x = 1`` until the length reaches ``above`` (or the range or the word
    ends), and down until it reaches ``below``."""
    measure = knob.measure
    if knob.measure_many is not None:
        grid = _scan_grid(knob.lo, knob.hi)
        if len(grid[0]) + len(grid[1]) >= knob.row_batch:
            return _scan_many(knob, knob.measure_many, above, below, grid)
        # The batch would be row by row: the same samples, without those beyond the stops.
        measure = knob.row or knob.measure
    first = measure(1.0)
    if not math.isfinite(first[0]):
        # The word does not exist at x = 1 by this evaluation (a leg on a feasibility
        # boundary, judged the other way by rounding): nothing to scan from.
        return _Scan(knob, np.array([1.0]), np.array([-math.inf]), np.array([0.0]), 0)
    up = [(1.0, *first)]
    x = 1.0
    while up[-1][1] < above and x < knob.hi:
        x = min(x * SCAN_RATIO, knob.hi)
        y, t = measure(x)
        if not math.isfinite(y):
            break
        up.append((x, y, t))
    down: list[tuple[float, float, float]] = []
    x, y = 1.0, first[0]
    while y > below and x > knob.lo:
        x = max(x / SCAN_RATIO, knob.lo)
        y, t = measure(x)
        if not math.isfinite(y):
            break
        down.append((x, y, t))
    rows = np.array(down[::-1] + up)
    return _Scan(knob, rows[:, 0], rows[:, 1], rows[:, 2], len(down))


def _scan_grid(lo: float, hi: float) -> tuple[list[float], list[float]]:
    """The parameters :func:`_scan` visits: up from 1 by :data:`SCAN_RATIO` to ``hi``, and
    down to ``lo`` (nearest first)."""
    up = [1.0]
    while up[-1] < hi:
        up.append(min(up[-1] * SCAN_RATIO, hi))
    down: list[float] = []
    x = 1.0
    while x > lo:
        x = max(x / SCAN_RATIO, lo)
        down.append(x)
    return up, down


def _scan_many(
    knob: _Knob,
    measure_many: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    above: float,
    below: float,
    grid: tuple[list[float], list[float]],
) -> _Scan:
    """:func:`_scan` by one vectorised call over the whole ``grid`` (:func:`_scan_grid`),
    cut where the sequential scan stops: the samples are the same, only the unused ones
    beyond are computed too."""
    up, down = grid
    xs = np.array(up + down)
    ys, ts = measure_many(xs)
    if not math.isfinite(ys[0]):
        return _Scan(knob, np.array([1.0]), np.array([-math.inf]), np.array([0.0]), 0)
    n_up = 1
    while n_up < len(up) and ys[n_up - 1] < above and math.isfinite(ys[n_up]):
        n_up += 1
    n_down = 0
    while n_down < len(down) and (ys[0] if n_down == 0 else ys[len(up) + n_down - 1]) > below:
        if not math.isfinite(ys[len(up) + n_down]):
            break
        n_down += 1
    order = [len(up) + k for k in range(n_down - 1, -1, -1)] + list(range(n_up))
    return _Scan(knob, xs[order], ys[order], ts[order], n_down)


def _roots(
    measure: Callable[[float], tuple[float, float]],
    x: np.ndarray,
    y: np.ndarray,
    turn: np.ndarray,
    value: float,
    origin: int,
    tol: float,
    measure_many: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None,
    refined: dict[tuple[float, float], tuple[list[float], list[float]]] | None = None,
    point: Callable[[float], tuple[float, float]] | None = None,
    brackets: float | list[int] | None = None,
) -> Iterator[float]:
    """Parameters where the length is ``value`` (to ``tol``), from the samples ``(x, y)`` of
    ``measure``, brackets nearest to sample ``origin`` first.

    Across a bracket whose total turning changes by more than :data:`WRAP_TURNING` the length
    may jump (an arc wrapping to a full turn, a word ceasing to exist), and brentq would spend
    ~50 steps converging to the jump, while the sign change may as well be a root on either
    side of it.  Such a bracket is resampled at :data:`REFINE_SAMPLES` interior points and
    only its continuous sub-brackets are solved.  (Brackets without a sign change are not
    searched: a root pair hidden by a jump between two samples is missed.)  ``refined``:
    the lengths and turnings ``measure_many`` gives at the interior points of such brackets
    ``(lo, hi)`` (:func:`_refine_points`), when measured beforehand with other scans'.
    ``point``: a non-decreasing length's row at one interior point, the numbers
    ``measure_many`` gives it in the bracket's batch (:meth:`_Knob.point`): only the points
    :func:`_monotone_crossing` needs are measured, with the same roots.  ``brackets``:
    :func:`_sign_brackets` of these arguments, when known.
    """
    if brackets is None:
        brackets = _sign_brackets(x, y, value, origin, tol)
    if isinstance(brackets, float):
        yield brackets
        return
    for i in brackets:
        lo, hi = float(x[i]), float(x[i + 1])
        if abs(turn[i + 1] - turn[i]) <= WRAP_TURNING:
            yield from _brent(measure, lo, hi, value, tol)
            continue
        sub = _refine_points(lo, hi)
        rows = [(lo, y[i], turn[i])]
        known = None if refined is None else refined.get((lo, hi))
        crossing = None
        if known is None and point is not None:
            crossing = _monotone_crossing(
                point, sub.tolist(), rows[0], (hi, y[i + 1], turn[i + 1]), value, tol
            )
        if crossing is not None:
            # Every other sub-bracket lies wholly below or above value +- tol: none of them
            # yields anything in the loop below.
            rows = crossing
        elif known is not None:
            rows += list(zip(sub.tolist(), *known, strict=True))
        elif measure_many is None:
            rows += [(t, *measure(float(t))) for t in sub]
        else:
            ys, ts = measure_many(sub)
            rows += list(zip(sub.tolist(), ys.tolist(), ts.tolist(), strict=True))
        if crossing is None:
            rows.append((hi, y[i + 1], turn[i + 1]))
        pairs = list(zip(rows[:-1], rows[1:], strict=True))
        if i < origin:
            pairs.reverse()  # nearest to the origin first
        for (ta, ya, ua), (tb, yb, ub) in pairs:
            if not (math.isfinite(ya) and math.isfinite(yb)) or abs(ub - ua) > WRAP_TURNING:
                continue
            if abs(ya - value) <= tol:
                yield float(ta)
            elif (ya - value) * (yb - value) < 0.0:
                yield from _brent(measure, float(ta), float(tb), value, tol)


#: :func:`_monotone_crossing`'s margin on a length taken as below or above the value: the
#: lengths of a non-decreasing knob are computed to ~1e-15 relative (a dense check of the
#: shortest word finds them non-decreasing bit for bit); this is far above that rounding and
#: far below any length difference a stretch resolves.
MONOTONE_RTOL = 1e-9


def _monotone_crossing(
    point: Callable[[float], tuple[float, float]],
    interior: list[float],
    first: tuple[float, float, float],
    last: tuple[float, float, float],
    value: float,
    tol: float,
) -> list[tuple[float, float, float]] | None:
    """The one sub-bracket ``[(t, y, turn), (t, y, turn)]`` of a resampled bracket of a
    non-decreasing length where it crosses ``value``, found by bisecting the ``interior``
    points (measured by ``point``) between the bracket's ends ``first`` and ``last``; None
    when the ends are not below and above ``value`` by more than ``tol`` and the margin, or
    a measured point is within them (every point is then measured, as before).

    A non-decreasing length is below ``value - tol`` at every point before a point where it
    is, and above ``value + tol`` after one where it is: no other sub-bracket holds a sample
    within ``tol`` or a sign change, so :func:`_roots` would solve nothing else."""
    margin = tol + MONOTONE_RTOL * max(abs(value), 1.0)
    rows: list[tuple[float, float, float] | None] = [first, *([None] * len(interior)), last]

    def side(k: int) -> int:
        row = rows[k]
        if row is None:
            t = interior[k - 1]
            row = rows[k] = (t, *point(t))
        y = row[1]
        if not math.isfinite(y):
            return 0
        return -1 if y < value - margin else (1 if y > value + margin else 0)

    a, b = 0, len(rows) - 1
    if side(a) != -1 or side(b) != 1:
        return None
    while b - a > 1:
        m = (a + b) // 2
        s = side(m)
        if s == 0:
            return None
        if s < 0:
            a = m
        else:
            b = m
    return [rows[a], rows[b]]  # type: ignore[list-item]


def _sign_brackets(
    x: np.ndarray, y: np.ndarray, value: float, origin: int, tol: float
) -> float | list[int]:
    """:func:`_roots`' search of the samples: the sample nearest ``origin`` within ``tol``
    of ``value`` if any (a float), else the brackets ``i`` (samples ``i, i + 1``) across
    which the length crosses ``value``, nearest to ``origin`` first."""
    g = y - value
    hit = np.flatnonzero(np.abs(g) <= tol).tolist()
    if hit:
        return float(x[min(hit, key=lambda i: (abs(i - origin), i))])
    # The brackets with a sign change (a NaN product counts, as it did not test >= 0).
    signs = np.flatnonzero(~(g[:-1] * g[1:] >= 0.0)).tolist()
    return sorted(signs, key=lambda i: (min(abs(i - origin), abs(i + 1 - origin)), i))


def _jump_brackets(
    x: np.ndarray,
    y: np.ndarray,
    turn: np.ndarray,
    value: float,
    tol: float,
    brackets: float | list[int] | None = None,
) -> list[tuple[float, float]]:
    """The brackets ``(lo, hi)`` that :func:`_roots` (origin 0) resamples for ``value``: a
    sign change across a turning jump, when no sample is within ``tol`` already.
    ``brackets``: :func:`_sign_brackets` of these arguments, when known."""
    if brackets is None:
        brackets = _sign_brackets(x, y, value, 0, tol)
    if isinstance(brackets, float):
        return []
    return [
        (float(x[i]), float(x[i + 1]))
        for i in brackets
        if not abs(turn[i + 1] - turn[i]) <= WRAP_TURNING
    ]


def _refine_points(lo: float, hi: float) -> np.ndarray:
    """The interior points at which :func:`_roots` resamples the bracket ``[lo, hi]``."""
    return np.linspace(lo, hi, REFINE_SAMPLES + 2)[1:-1]


def _brent(
    measure: Callable[[float], tuple[float, float]], lo: float, hi: float, value: float, tol: float
) -> Iterator[float]:
    """The root of ``length = value`` in a sign-changing bracket, if brentq finds one.

    :data:`JUMP_RULE`: every parameter brentq evaluates lies inside the sign-changing
    sub-bracket of its previous ones, so that sub-bracket is followed here; brentq is stopped
    (no root) once it is narrower than :data:`JUMP_WIDTH_FRACTION` of ``hi - lo`` while the
    length still differs across it by more than :data:`JUMP_SHARE` of its difference across
    ``[lo, hi]``.  Without the rule brentq spends ~50 more evaluations converging onto the
    jump, and then finds no root there either (the residual test fails at the jump)."""
    # The sign-changing sub-bracket: ends and their residuals (None until evaluated).
    bracket: list[Any] = [lo, None, hi, None]
    width = (hi - lo) * JUMP_WIDTH_FRACTION
    first_gap = [math.nan]

    def h(t: float) -> float:
        v = measure(t)[0]
        if not math.isfinite(v):
            raise _Infeasible
        g = v - value
        if abs(g) <= tol:
            # brentq has no residual test; stopping here saves its last few ulp-level steps.
            raise _Converged(t)
        a, ga, b, gb = bracket
        if ga is None or gb is None:
            # brentq evaluates the two ends first.
            if t == a:
                bracket[1] = g
            elif t == b:
                bracket[3] = g
            if bracket[1] is not None and bracket[3] is not None:
                first_gap[0] = abs(bracket[3] - bracket[1])
        elif a < t < b:
            if (g < 0.0) == (ga < 0.0):
                bracket[0], bracket[1] = t, g
            else:
                bracket[2], bracket[3] = t, g
            if (
                bracket[2] - bracket[0] <= width
                and abs(bracket[3] - bracket[1]) > JUMP_SHARE * first_gap[0]
            ):
                raise _Jump
        return g

    try:
        root = brentq(h, lo, hi, xtol=1e-300, rtol=_RTOL, maxiter=_BRENT_ITERATIONS)
    except _Converged as done:
        yield done.x
        return
    except (_Infeasible, _Jump, RuntimeError, ValueError):
        return
    try:
        h(root)
    except _Converged:
        yield float(root)
    except (_Infeasible, _Jump):
        pass


class _XYH(NamedTuple):
    """A pose's coordinates for the unchecked Dubins kernels, which read only ``x``, ``y``
    and ``heading`` (a :class:`Pose` validates its fields on every construction)."""

    x: float
    y: float
    heading: float


def _memo(
    f: Callable[[float], tuple[float, float]], seen: dict[float, tuple[float, float]] | None = None
) -> Callable[[float], tuple[float, float]]:
    """``f`` remembering its values: the tier scans, the joint knob and the shrink measure a
    leg's knob at the same grid parameters.  ``seen``: values of ``f`` already known (a
    :class:`StretchMemo`'s, kept for later stretches of the same leg)."""
    if seen is None:
        seen = {}

    def g(x: float) -> tuple[float, float]:
        v = seen.get(x)
        if v is None:
            v = seen[x] = f(x)
        return v

    return g


#: :func:`_csc_reach_bound`: a wrap of an arc (its sweep through zero) at a parameter within
#: this fraction of the scanned range's ends counts as inside it, and an arc whose wrap
#: condition holds to this fraction of the leg's scale wraps everywhere: the closed forms and
#: the kernel round differently, and a sweep that the kernel sees a rounding below zero would
#: read as a full turn.
REACH_WRAP_MARGIN = 1e-6
#: :func:`_csc_reach_bound`'s slack on the largest sample: the samples of a non-decreasing
#: length are each computed to ~1e-15 relative; this is far above that and far below any
#: deficit a stretch is asked for.
REACH_RTOL = 1e-9


def _csc_reach_bound(
    measure: Callable[[float], tuple[float, float]],
    lo: float,
    hi: float,
    which: tuple[int, ...],
    radii: tuple[float, ...],
    d1: int,
    d3: int,
    dx: float,
    dy: float,
    sn0: float,
    cs0: float,
    sn1: float,
    cs1: float,
) -> tuple[float, float, float]:
    """``(bound, top, beyond)``: ``bound`` is an upper bound on every length :func:`_scan`
    samples of a CSC word knob (the arcs ``which`` of radii ``radii`` scaled by ``x``) when
    no sample reaches its ``above``; ``inf`` when none is proven.

    The length of a CSC word is non-decreasing in each radius while the word exists and no
    arc wraps: moving the tangent line's ends along the circles, ``dL / dr_k = phi_k -
    sin(phi_k) >= 0`` (``phi_k`` the arc's sweep; the straight's and the other arc's changes
    cancel).  An arc wraps only where its sweep passes through zero, i.e. where the pose line
    at its end of the leg is tangent to the other circle: ``s_j R_j (1 - cos dh) = (p_j -
    p_k) . n_k`` (``s`` the turn, ``n`` the pose's left normal), linear in ``x``.  The word
    exists while ``|c1 - c0|^2 - (s1 R1 - s0 R0)^2 >= 0``, quadratic in ``x``.  With no wrap
    in the scanned range and no end of the word between ``lo`` and the leg (``x = 1``,
    where it exists), the samples from ``lo`` up to the last grid point before the word
    ends (or ``hi``) are at most the length there: one evaluation there, and one beyond
    showing that the scan stops, replace the scan.  ``bound`` holds for the length at every
    ``x`` in ``[lo, top]`` (``top`` that last grid point), and the word does not exist at the
    grid point ``beyond`` after it (``inf`` when ``top = hi``)."""
    unproven = (math.inf, math.inf, math.inf)
    r0, r1 = radii
    a0, a1 = (r0 if 0 in which else 0.0), (r1 if 1 in which else 0.0)  # d R_k / d x
    b0, b1 = r0 - a0, r1 - a1  # R_k = a_k x + b_k
    scale = abs(dx) + abs(dy) + r0 + r1
    # Existence: V = c1 - c0 (as csc_pieces), k = s1 R1 - s0 R0, both linear in x.
    vx0, vx1 = dx - d3 * b1 * sn1 + d1 * b0 * sn0, -d3 * a1 * sn1 + d1 * a0 * sn0
    vy0, vy1 = dy + d3 * b1 * cs1 - d1 * b0 * cs0, d3 * a1 * cs1 - d1 * a0 * cs0
    k0, k1 = d3 * b1 - d1 * b0, d3 * a1 - d1 * a0
    qa = vx1 * vx1 + vy1 * vy1 - k1 * k1
    qb = 2.0 * (vx0 * vx1 + vy0 * vy1 - k0 * k1)
    qc = vx0 * vx0 + vy0 * vy0 - k0 * k0
    ends = []
    if qa != 0.0:
        disc = qb * qb - 4.0 * qa * qc
        if disc >= 0.0:
            sq = math.sqrt(disc)
            ends = [(-qb - sq) / (2.0 * qa), (-qb + sq) / (2.0 * qa)]
    elif qb != 0.0:
        ends = [-qc / qb]
    if any(lo <= x < 1.0 for x in ends):
        # The word may vanish between lo and the leg (LSL/RSR scaling one radius, unequal
        # radii): the length below that gap is not bounded by the length above it.
        return unproven
    up = _scan_grid(lo, hi)[0]
    stop = min([x for x in ends if 1.0 < x <= hi], default=math.inf)
    last = max(j for j, x in enumerate(up) if x <= stop) if stop < math.inf else len(up) - 1
    top = up[last]
    # Wraps: arc 1 where the start line touches circle 2, arc 2 where the end line touches
    # circle 1.
    # 1 - cos dh as half the squared chord of the unit headings: no cancellation near dh = 0.
    one_minus_cos = 0.5 * ((cs0 - cs1) ** 2 + (sn0 - sn1) ** 2)
    for s, a, b, rhs in (
        (d3, a1, b1, -dx * sn0 + dy * cs0),
        (d1, a0, b0, dx * sn1 - dy * cs1),
    ):
        slope, offset = s * a * one_minus_cos, s * b * one_minus_cos - rhs
        if slope == 0.0:
            if abs(offset) <= REACH_WRAP_MARGIN * scale:
                return unproven
            continue
        x_wrap = -offset / slope
        if lo * (1.0 - REACH_WRAP_MARGIN) <= x_wrap <= top * (1.0 + REACH_WRAP_MARGIN):
            return unproven
    y_top = measure(top)[0]
    if not math.isfinite(y_top):
        return unproven
    beyond = math.inf
    if last + 1 < len(up):
        beyond = up[last + 1]
        if math.isfinite(measure(beyond)[0]):
            return unproven  # the word goes on (a double root): the scan would too
    return y_top + REACH_RTOL * max(abs(y_top), scale), top, beyond


def _dubins_knobs(
    i: int, leg: Any, r_min: float, cap: float, memo: StretchMemo | None = None
) -> list[_Knob]:
    if not isinstance(leg, dubins.DubinsPath):
        return []

    start, end, word, radii = leg.start, leg.end, leg.word, tuple(leg.radii)
    words_key = b"" if memo is None else _knob_key(leg, start, end, "radii")

    def seen(name: str) -> dict[float, tuple[float, float]]:
        # A knob's values are a function of the leg and r_min only (not of the target).
        if memo is None:
            return {}
        what = _knob_key(leg, start, end, name) if name == "shortest" else words_key
        return memo._knob_values(leg, what, r_min, name)

    ccc = word[1] != "S"
    # dubins.word_pieces' arguments, computed once: the same numbers, for every radius.
    h0, h1 = start.heading, end.heading
    dx, dy = end.x - start.x, end.y - start.y
    sn0, cs0, sn1, cs1 = math.sin(h0), math.cos(h0), math.sin(h1), math.cos(h1)
    d1, d2, d3 = dubins.WORD_DIRECTIONS[word]
    knobs = []
    groups = [("radii", tuple(range(len(radii))))]
    groups += [(f"arc {k + 1}", (k,)) for k in range(len(radii))]
    for name, which in groups:
        sel = [radii[k] for k in which]

        def radii_at(x: float, which: tuple[int, ...] = which) -> tuple[float, ...]:
            # max() only absorbs rounding of x * r at x = lo, where x * r = r_min exactly.
            return tuple(max(r_min, x * r) if k in which else r for k, r in enumerate(radii))

        def measure(x: float, radii_at: Callable = radii_at) -> tuple[float, float]:
            # The unchecked kernel (the radii are valid by construction): the same numbers
            # as dubins.path(...).length and its turning, without building the path.
            radii = radii_at(x)
            if d2 == 0:
                a, b, c = dubins.csc_pieces(
                    d1, d3, dx, dy, h0, h1, sn0, cs0, sn1, cs1, radii[0], radii[1]
                )
            else:
                a, b, c = dubins.ccc_pieces(
                    d1, dx, dy, h0, h1, sn0, cs0, sn1, cs1, radii[0], radii[1], radii[2]
                )
            if a == math.inf:
                return math.inf, math.inf
            arcs = radii if ccc else (radii[0], math.inf, radii[1])
            turning = sum(p / r for p, r in zip((a, b, c), arcs, strict=True) if r != math.inf)
            return a + b + c, turning

        def build(x: float, radii_at: Callable = radii_at) -> Any:
            return dubins.path(start, end, word, radii_at(x), min_radius=r_min)

        def describe(x: float, p: Any, name: str = name) -> str:
            new = ", ".join(f"{r:.6g}" for r in p.radii)
            return f"leg {i} ({word}): {name} scaled by {x:.6g}, radii ({new})"

        lo, hi = min(1.0, r_min / min(sel)), cap / max(sel)
        memo_measure = _memo(measure, seen(name))
        reach = None
        if not ccc:

            def reach(
                measure: Callable = memo_measure,
                lo: float = lo,
                hi: float = hi,
                which: tuple[int, ...] = which,
            ) -> tuple[float, float, float]:
                return _csc_reach_bound(
                    measure, lo, hi, which, radii, d1, d3, dx, dy, sn0, cs0, sn1, cs1
                )

        knobs.append(_Knob(i, name, "radii", lo, hi, memo_measure, build, describe, reach=reach))
    # Any word at one radius: where the leg's word ends (an arc's sweep wrapping through zero
    # to a full turn), the word with that arc's letter flipped continues the same path, and
    # the shortest word follows it.
    r_ref = min(radii)

    def shortest_build(x: float) -> Any:
        return dubins.shortest(start, end, max(r_min, x * r_ref))

    def shortest_at(x: float) -> tuple[float, float]:
        return dubins.shortest_length_and_turning(start, end, max(r_min, x * r_ref))

    shortest_measure = _memo(shortest_at, seen("shortest"))

    def shortest_many(xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = len(xs)
        if n < dubins.SMALL_BATCH:
            rows = [shortest_measure(x) for x in xs.tolist()]
            return np.array([y for y, _ in rows]), np.array([t for _, t in rows])
        s = dubins.lengths_and_turning(
            np.tile(start.to_array(), (n, 1)),
            np.tile(end.to_array(), (n, 1)),
            np.maximum(r_min, xs * r_ref),
        )
        return s.length, s.turning

    def shortest_describe(x: float, p: Any) -> str:
        return f"leg {i}: shortest word ({p.word}) at radius {p.radii[0]:.6g}"

    lo, hi = min(1.0, r_min / r_ref), cap / r_ref
    knobs.append(
        _Knob(
            i,
            "shortest",
            "radii",
            lo,
            hi,
            shortest_measure,
            shortest_build,
            shortest_describe,
            shortest_many,
            dubins.SMALL_BATCH,
            monotone=True,
        )
    )
    return knobs


@lru_cache(maxsize=GEOMETRY_CACHE_SIZE)
def _cc_geometry(kappa: float, sigma: float) -> clothoid.CCTurnGeometry:
    """:meth:`CCTurnGeometry.from_limits` by the standard Fresnel integrals in closed form:
    the first clothoid of a turn ends at ``sqrt(pi / sigma) (C(z), S(z))`` with
    ``z = (kappa / sigma) sqrt(sigma / pi)`` (~25x faster than building the clothoid)."""
    lc = kappa / sigma
    scale = math.sqrt(math.pi / sigma)
    fs, fc = fresnel(lc / scale)
    qx, qy = scale * float(fc), scale * float(fs)
    h = 0.5 * kappa * lc
    cx = qx - math.sin(h) / kappa
    cy = qy + math.cos(h) / kappa
    return clothoid.CCTurnGeometry(kappa, sigma, lc, cx, cy, math.hypot(cx, cy), math.atan2(cx, cy))


def _cc_build(start: Pose, end: Pose, word: str | None, kappa: float, sigma: float) -> Any:
    return clothoid.cc_word_path(start, end, word, kappa, sigma)


def _cc_measure(
    start: Pose,
    end: Pose,
    word: str | None,
    kappa: float,
    sigma: float,
    seen: dict[float, tuple[tuple[float, float], ...] | None] | None = None,
) -> tuple[float, float]:
    """Length and total turning of the CC word (the shortest when ``word`` is None); inf
    when it does not exist.  ``seen``: every word's length and turning
    (:func:`~planner.curves.clothoid.cc_word_measures`) of ``start``, ``end`` and ``sigma``
    by ``kappa`` (None: the poses were rejected), computed before: a leg's word knob and its
    any-word knob evaluate the same peaks while the shortest word is the leg's (their scans
    and root-finds then visit the same parameters), and the numbers are a function of these
    alone, so a remembered tuple is the one a new call would return.

    The numbers are those of the shortest of :func:`~planner.curves.clothoid.cc_words` by
    ``(length, word index)`` and its ``turning``, bit for bit, without building the words
    (a detour's root-find measures two legs per step)."""
    rows: tuple[tuple[float, float], ...] | None
    if seen is not None and kappa in seen:
        rows = seen[kappa]
    else:
        try:
            rows = clothoid.cc_word_measures(start, end, _cc_geometry(kappa, sigma))
        except ValueError:
            rows = None
        if seen is not None:
            seen[kappa] = rows
    if rows is None:
        return math.inf, math.inf
    if word is not None:
        return rows[_CC_ORDER[word]]
    best = (math.inf, math.inf)
    for row in rows:
        # Strictly shorter: of equal lengths the earlier word, as min by (length, index).
        if row[0] < best[0]:
            best = row
    return best


_CC_ORDER = {w: k for k, w in enumerate(clothoid.WORDS)}

#: A peak curvature reproduces a CC leg when its word's length there matches the leg's to
#: this relative tolerance (both are the same closed form, so they agree to rounding).
PEAK_MATCH_TOLERANCE = 1e-9


def cc_leg_peak(leg: Any) -> float:
    """The peak curvature of a CC leg's turns: the turn geometry that rebuilds it.

    :func:`~planner.curves.clothoid.cc_path` picks the peak among
    :func:`~planner.curves.clothoid.cc_peak_curvatures`, often below ``leg.kappa_max`` for
    short legs.  Reshaping a leg (its turn curvature, a detour through a pose on it) must
    start from that peak: at ``kappa_max`` the same word may not exist, or be a loop.  The
    arcs' curvature when the leg has arcs; otherwise (elementary turns only) the first
    candidate peak whose word has the leg's length; ``leg.kappa_max`` when none does.
    """
    arcs = [abs(e.curvature_value) for e in leg.elements if isinstance(e, Arc)]
    if arcs:
        return max(arcs)
    length = float(leg.length)
    for peak in clothoid.cc_peak_curvatures(leg.kappa_max, leg.sharpness_max):
        try:
            words = clothoid.cc_words(
                leg.start, leg.end, _cc_geometry(float(peak), leg.sharpness_max)
            )
        except ValueError:
            continue
        if any(
            w.word == leg.word and abs(w.length - length) <= PEAK_MATCH_TOLERANCE * max(1.0, length)
            for w in words
        ):
            return float(peak)
    return float(leg.kappa_max)


def _clothoid_knobs(i: int, leg: Any, kappa_max: float, cap: float) -> list[_Knob]:
    if not isinstance(leg, clothoid.CCPath):
        return []
    start, end = leg.start, leg.end
    k0, sigma = cc_leg_peak(leg), leg.sharpness_max
    knobs = []
    # Shared by the leg's two knobs (see _cc_measure), for this stretch only.
    seen: dict[float, tuple[Any, ...] | None] = {}
    # The leg's word, then any word (see _dubins_knobs).
    for word in (leg.word, None):

        def measure(x: float, word: str | None = word) -> tuple[float, float]:
            return _cc_measure(start, end, word, k0 / x, sigma, seen)

        def build(x: float, word: str | None = word) -> Any:
            return _cc_build(start, end, word, min(kappa_max, k0 / x), sigma)

        def describe(x: float, p: Any, word: str | None = word) -> str:
            what = word if word is not None else f"shortest word {p.word}"
            return f"leg {i} ({what}): turn curvature {k0:.6g} -> {k0 / x:.6g}"

        knobs.append(
            _Knob(
                i,
                "kappa" if word else "kappa, any word",
                "curvature",
                min(1.0, k0 / kappa_max),
                cap * k0,
                measure,
                build,
                describe,
                _CCRows(start, end, k0, sigma, word),
            )
        )
    return knobs


class _CCRows:
    """A clothoid knob's ``measure_many``:
    :func:`~planner.curves.clothoid.cc_lengths_and_turning_at` of the leg's poses at the
    peaks ``k0 / x`` (of ``word``, the shortest word for None), remembering its rows.  The
    tier scan, the joint knob and the shrink scan of a leg's knob
    sample the same grid (:func:`_scan_grid` from ``x = 1``, which differs only where it is
    clamped), so only the parameters not seen before are computed; :func:`_fill_rows`
    computes those of several knobs in one call.  The kernel computes each row on its own
    (elementwise, a peak, a word and a pose pair per row), so a remembered row, or one
    computed beside other knobs' rows, is the row a call of its own would compute.

    The peak is built per row by the kernel as ``from_limits`` builds it, which may differ
    from :func:`_cc_geometry`'s in the last bit: lengths agree to ~1e-16, far inside the
    scan's use."""

    __slots__ = ("end", "k0", "seen", "sigma", "start", "word")

    def __init__(self, start: Pose, end: Pose, k0: float, sigma: float, word: str | None):
        self.start, self.end, self.k0, self.sigma, self.word = start, end, k0, sigma, word
        self.seen: dict[float, tuple[float, float]] = {}

    def missing(self, xs: list[float]) -> list[float]:
        """The distinct parameters of ``xs`` not computed yet, in order."""
        seen = self.seen
        return [x for x in dict.fromkeys(xs) if x not in seen]

    def __call__(self, xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        keys = xs.tolist()
        new = self.missing(keys)
        if new:
            _fill_rows([(self, new)])
        rows = [self.seen[x] for x in keys]
        return np.array([y for y, _ in rows]), np.array([t for _, t in rows])


def _fill_rows(requests: list[tuple[_CCRows, list[float]]]) -> None:
    """Compute and remember the rows ``xs`` (new to it) of each ``_CCRows``: one kernel call
    per sharpness, the pairs of every request side by side (the kernel's cost is mostly per
    call, not per row)."""
    by_sigma: dict[float, list[tuple[_CCRows, list[float]]]] = {}
    for rows, xs in requests:
        if xs:
            by_sigma.setdefault(rows.sigma, []).append((rows, xs))
    for sigma, group in by_sigma.items():
        starts = np.concatenate([np.tile(r.start.to_array(), (len(xs), 1)) for r, xs in group])
        ends = np.concatenate([np.tile(r.end.to_array(), (len(xs), 1)) for r, xs in group])
        peaks = np.concatenate([r.k0 / np.array(xs) for r, xs in group])
        words = [r.word for r, xs in group for _ in xs]
        s = clothoid.cc_lengths_and_turning_at(starts, ends, peaks, sigma, word=words)
        ys, ts = s.length.tolist(), s.turning.tolist()
        at = 0
        for r, xs in group:
            n = len(xs)
            r.seen.update(zip(xs, zip(ys[at : at + n], ts[at : at + n], strict=True), strict=True))
            at += n


def _grid_rows(
    knobs: Sequence[_Knob], lo: float | None = None, hi: float | None = None
) -> list[tuple[_CCRows, list[float]]]:
    """The grid rows (:func:`_scan_grid` of each knob's range, or of ``[lo, hi]`` for a joint
    knob) that the clothoid knobs' scans are about to ask for, one knob at a time, and have
    not computed yet: :func:`_fill_rows` computes them in one go, the same rows as the scans
    would compute, so the same numbers."""
    requests = []
    for kn in knobs:
        rows = kn.measure_many
        if isinstance(rows, _CCRows):
            up, down = _scan_grid(kn.lo if lo is None else lo, kn.hi if hi is None else hi)
            requests.append((rows, rows.missing(up + down)))
    return requests


# --------------------------------------------------------------------------------------
# Loops
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Loop:
    """A loop to insert at a pose: ``path`` returns to the pose's line, ``replaced`` further
    along it (the length of straight it takes the place of)."""

    path: Any
    replaced: float
    note: str

    @property
    def net(self) -> float:
        return float(self.path.length) - self.replaced


@dataclass(frozen=True)
class _LoopMaker:
    """Loops of ``k`` full turns within the bounds, of a given net added length.

    Dubins: a circle of radius ``rho >= 1 / kappa_max`` (net ``2 pi k rho``), anywhere.
    Clothoid: a CC turn of deflection ``2 pi k`` at arc curvature ``kappa``.  It is symmetric
    about the normal of its mid heading through the arc's centre ``Omega``, so it ends on its
    start's line ``2 x_Omega`` ahead with the start heading: it replaces that much of a
    straight, for a net ``kappa / sigma + 2 pi k / kappa - 2 x_Omega``.  On
    ``kappa <= sqrt(2 pi k sigma)`` (where the turn has full clothoids) the net decreases with
    ``kappa`` (``kappa / sigma + 2 pi k / kappa`` does and ``x_Omega`` grows), so it has one
    root, found by ``brentq``.
    """

    family: str
    kappa_max: float
    sigma: float  # clothoid only

    def _top(self, turns: int) -> float:
        return min(self.kappa_max, math.sqrt(_TWO_PI * turns * self.sigma))

    def _cc_net(self, kappa: float, turns: int) -> float:
        geo = _cc_geometry(kappa, self.sigma)
        return kappa / self.sigma + _TWO_PI * turns / kappa - 2.0 * geo.center_x

    def net_min(self, turns: int) -> float:
        """Smallest net added length of a loop of ``turns`` full turns."""
        if self.family == "dubins":
            return _TWO_PI * turns / self.kappa_max
        return self._cc_net(self._top(turns), turns)

    def max_turns(self, net: float) -> int:
        k = 1
        while self.net_min(k + 1) <= net:
            k += 1
        return k

    def make(self, pose: Pose, net: float, turns: int, direction: int, room: float) -> list[_Loop]:
        """The loop of net added length ``net`` (``>= net_min(turns)``) at ``pose``, if the
        straight ahead (``room`` long) can hold it; empty otherwise."""
        side = "left" if direction == 1 else "right"
        if self.family == "dubins":
            rho = net / (_TWO_PI * turns)
            curvature = direction / rho
            # Rounding may make the sweep ``curvature * net`` exceed the k full turns by an
            # ulp; whatever counts the loop's turns (the PH guide's pieces, one per 45 degrees
            # of arc) would then see a sliver more, and the guided PH length would jump
            # between nearby targets.  The curvature is lowered (the radius raised) by ulps.
            while abs(curvature) * net > _TWO_PI * turns:
                curvature = math.nextafter(curvature, 0.0)
            arc = Arc(pose, curvature, net)
            return [_Loop(arc, 0.0, f"{turns} full turn(s) {side} of radius {rho:.6g}")]
        top = self._top(turns)
        lo = top
        while self._cc_net(lo, turns) < net:
            lo *= 0.5
        kappa = top
        if lo < top:
            kappa = brentq(lambda k: self._cc_net(k, turns) - net, lo, top, xtol=1e-300, rtol=_RTOL)
        loop = clothoid.cc_turn(pose, _TWO_PI * turns, direction, kappa, self.sigma)
        end = loop.end
        c, s = math.cos(pose.heading), math.sin(pose.heading)
        replaced = (end.x - pose.x) * c + (end.y - pose.y) * s
        lateral = -(end.x - pose.x) * s + (end.y - pose.y) * c
        if replaced > room or abs(lateral) > POSE_TOLERANCE * max(1.0, math.hypot(end.x, end.y)):
            return []  # no room on the straight (the lateral test is rounding only)
        return [
            _Loop(loop, replaced, f"{turns} full CC turn(s) {side}, arc radius {1 / kappa:.6g}")
        ]


def _anchors(leg: Any, start: Pose, end: Pose) -> list[tuple[str, Pose, float, Callable]]:
    """Where a loop can go in a leg: (label, pose, straight ahead, loop -> new leg).

    At the start of each straight piece (longest first), the loop tangent to it; at the
    leg's start and end poses, with no straight to replace."""
    out: list[tuple[str, Pose, float, Callable]] = []
    elements = tuple(getattr(leg, "elements", ()))
    lines = [k for k, e in enumerate(elements) if isinstance(e, Line) and e.length > 0.0]
    for k in sorted(lines, key=lambda j: -elements[j].length):
        line = elements[k]

        def at_line(loop: _Loop, k: int = k, line: Line = line) -> Any:
            rest = line.length - loop.replaced
            tail = [Line(loop.path.end, rest)] if rest > 0.0 else []
            return Chain([*elements[:k], loop.path, *tail, *elements[k + 1 :]])

        out.append(("the start of its straight", line.start, line.length, at_line))
    out.append(("its start", start, 0.0, lambda loop: Chain([loop.path, leg])))
    out.append(("its end", end, 0.0, lambda loop: Chain([leg, loop.path])))
    return out


# --------------------------------------------------------------------------------------
# Obstacles
# --------------------------------------------------------------------------------------


#: :meth:`_Obstacles._far`'s margin, relative to the sums compared: their rounding (and that
#: of a leg's computed end and length) is ~1e-15 relative; this is far above it.
FAR_SCREEN_RTOL = 1e-9
#: :meth:`_Obstacles._near` tests up to this many circles by scalar :mod:`math` (a numpy
#: pass costs about as much as ~30 scalar tests), more in one vectorised pass.
NEAR_SCALAR_CIRCLES = 32


@dataclass(frozen=True)
class _Obstacles:
    items: tuple[Any, ...]
    centers: np.ndarray  # (M, 2)
    radii: np.ndarray  # (M,) inflated by the UAV's safety radius
    safety_radius: float

    @classmethod
    def of(cls, obstacles: Sequence[Any], safety_radius: float) -> _Obstacles:
        items = tuple(obstacles)
        circles = [o.safety_circle for o in items]
        centers = np.array([c.center for c in circles], dtype=float).reshape(-1, 2)
        radii = np.array([c.radius for c in circles], dtype=float) + safety_radius
        return cls(items, centers, radii, safety_radius)

    def depth(
        self,
        legs: Sequence[Any],
        bound: float = math.inf,
        memo: dict[int, tuple[Any, float]] | None = None,
    ) -> float:
        """Total penetration depth of ``legs`` into the inflated circles (0 when clear).

        The legs are summed in order, and the sum is returned as soon as it reaches
        ``bound``: a caller ranking candidates by depth needs no more of one that cannot be
        below the best so far (the sum of the rest is not smaller).  ``memo``: the depths of
        screened legs already judged against these circles (in this call, or by the plan's
        :class:`StretchMemo` in any of its stretches), by ``id`` (with the leg, so that a
        reused ``id`` is never mistaken for it); the sum is the same, bit for bit.

        A leg of lines, arcs and clothoids (Dubins and CC legs and their loops) is judged by
        the repairs' clearance screen (:func:`planner.heuristics.clearance.clearances`:
        closed form on lines and arcs, branch and bound on clothoids to what decides a hit),
        the depth being the circle's radius minus the distance, on the circles that
        :meth:`_near`'s ends-and-length test does not already prove clear (the others add
        nothing: the sum is the same, bit for bit).  Other legs are decided on
        dense samples where that is rigorous -- every point of a leg is within half a sample
        spacing ``h`` of a sample, so a leg whose samples all keep ``h / 2`` clear is clear,
        and one with a sample inside a circle hits it (its depth then the deepest sample's,
        for ranking only) -- and by the exact detector for the obstacles a leg passes within
        ``h / 2`` of without a sample inside.
        """
        if not self.items:
            return 0.0
        tol = self._tolerance
        total = 0.0
        for leg in legs:
            if total >= bound:
                return total
            known = None if memo is None else memo.get(id(leg))
            if known is not None and known[0] is leg:
                total += known[1]
                continue
            term = self._line_arc_term(leg)
            if term is None and self._screenable(leg):
                # The circles the ends-and-length screen cannot keep clear: every other
                # circle's margin is >= 0, so it adds nothing to the sum, and each kept
                # circle's margin is the one it has among all of them (the clearance screen
                # resolves every circle on its own, at the spacing of the smallest).
                near = self._near(leg)
                term = 0.0
                if near.size:
                    margin = self._clearances(leg, near)
                    term = float(np.sum(-margin[margin < -tol[near]]))
            if term is not None:
                if memo is not None:
                    memo[id(leg)] = (leg, term)
                total += term
                continue
            length = float(leg.length)
            n = int(min(MAX_SAMPLES, max(CULL_SAMPLES, math.ceil(length / self._spacing) + 1)))
            pts = leg.poses(np.linspace(0.0, length, n))[:, :2]
            margin = (
                np.hypot(
                    pts[:, None, 0] - self.centers[None, :, 0],
                    pts[:, None, 1] - self.centers[None, :, 1],
                ).min(axis=0)
                - self.radii
            )
            inside = margin < -tol
            total += float(np.sum(-margin[inside]))
            near = np.flatnonzero(~inside & (margin < 0.5 * length / (n - 1)))
            if near.size:
                hits = _detect(leg, [self.items[j] for j in near], self.safety_radius)
                total += sum(float(h.depth) for h in hits)
        return total

    @property
    def _spacing(self) -> float:
        return SAMPLE_SPACING_FRACTION * self.safety_radius

    def _far(self, leg: Any) -> bool:
        """Whether ``leg`` provably keeps out of every inflated circle, by its ends and
        length alone: a point ``x`` of a path of length ``L`` from ``p`` to ``q`` has
        ``|x - p| + |x - q| <= L``, so a centre ``c`` with ``|c - p| + |c - q| >= L + 2 rho``
        is at least ``rho`` from every point (a point within ``rho`` would give ``|c - p| +
        |c - q| < L + 2 rho``).  :data:`FAR_SCREEN_RTOL` covers the rounding of the ends,
        the length and these sums.  The clearance screen is exact to rounding on a Dubins
        leg's lines and arcs, so its margins there are all above minus its tolerance."""
        a, b = leg.start, leg.end
        ax, ay, bx, by = a.x, a.y, b.x, b.y
        length = float(leg.length)
        hypot = math.hypot
        for cx, cy, rho in self._circles:
            reach = hypot(cx - ax, cy - ay) + hypot(cx - bx, cy - by)
            need = length + 2.0 * rho
            if reach - need < FAR_SCREEN_RTOL * (reach + need):
                return False
        return True

    def _near(self, leg: Any) -> np.ndarray:
        """Indices ``(k,)`` (ascending) of the inflated circles that :meth:`_far`'s
        ends-and-length test does not prove ``leg`` keeps out of, each circle on its own
        (scalar for few circles, vectorised for many: either way a circle left out is at
        least its radius from every point of the leg)."""
        if len(self.radii) <= NEAR_SCALAR_CIRCLES:
            return np.array(self._near_list(leg), dtype=np.intp)
        a, b = leg.start, leg.end
        c = self.centers
        reach = np.hypot(c[:, 0] - a.x, c[:, 1] - a.y) + np.hypot(c[:, 0] - b.x, c[:, 1] - b.y)
        need = float(leg.length) + 2.0 * self.radii
        return np.flatnonzero(reach - need < FAR_SCREEN_RTOL * (reach + need))

    def _line_arc_term(self, leg: Any) -> float | None:
        """:meth:`depth`'s term of a leg of lines and arcs only (Dubins legs and their loops)
        against few circles, by scalar :mod:`math` on the clearance screen's scalar kernel
        (:func:`~planner.heuristics.clearance.line_arc_distances`), without its numpy
        wrapping: the same margins bit for bit (``clearances`` takes the least of ``inf``
        and those distances and subtracts the radii, as here), the same tolerances, and the
        same sum (numpy's for three terms or more).  None for any other leg, or more pairs
        than :data:`~planner.heuristics.clearance.SCALAR_PAIRS` (the general route then)."""
        from planner.heuristics.clearance import SCALAR_PAIRS, line_arc_distances, path_pieces

        if not self._screenable(leg):
            return None
        near = self._near_list(leg)
        if not near:
            return 0.0
        lines: list[tuple] = []
        arcs: list[tuple] = []
        for piece in path_pieces(leg):
            kind = piece[0]
            if kind == "S":
                lines.append(piece[1:])
            elif kind == "C":
                arcs.append(piece[1:])
            else:
                return None
        if len(near) * (len(lines) + len(arcs)) > SCALAR_PAIRS:
            return None
        circles = self._circles
        tolerances = self._tolerances
        xs = [circles[k][0] for k in near]
        ys = [circles[k][1] for k in near]
        (dist,) = line_arc_distances([(lines, arcs, xs, ys)])
        terms = []
        for k, d in zip(near, dist, strict=True):
            rho = circles[k][2]
            margin = d - rho  # clearances' min(inf, d) is d (nan stays nan)
            if margin < -tolerances[k]:
                terms.append(-margin)
        if len(terms) >= 3:
            return float(np.sum(np.array(terms)))
        return sum(terms, 0.0)

    @cached_property
    def _tolerance(self) -> np.ndarray:
        """:data:`planner.safety.CLEARANCE_TOLERANCE` ``* max(1, rho)`` ``(M,)`` per inflated
        circle: the verifier's tangency tolerance."""
        from planner.safety import CLEARANCE_TOLERANCE

        return CLEARANCE_TOLERANCE * np.maximum(1.0, self.radii)

    @cached_property
    def _tolerances(self) -> list[float]:
        """:attr:`_tolerance` as floats (for scalar tests)."""
        return self._tolerance.tolist()

    def _near_list(self, leg: Any) -> list[int]:
        """:meth:`_near` as a list of indices."""
        if len(self.radii) > NEAR_SCALAR_CIRCLES:
            return self._near(leg).tolist()
        a, b = leg.start, leg.end
        ax, ay, bx, by = a.x, a.y, b.x, b.y
        length = float(leg.length)
        hypot = math.hypot
        out = []
        for k, (cx, cy, rho) in enumerate(self._circles):
            reach = hypot(cx - ax, cy - ay) + hypot(cx - bx, cy - by)
            need = length + 2.0 * rho
            if reach - need < FAR_SCREEN_RTOL * (reach + need):
                out.append(k)
        return out

    def _screenable(self, leg: Any) -> bool:
        """Whether ``leg`` is of lines, arcs and clothoids (:meth:`_screened_margins`)."""
        return isinstance(leg, dubins.DubinsPath | clothoid.CCPath) or all(
            isinstance(e, Line | Arc | clothoid.Clothoid) for e in flatten(leg)
        )

    def _clearances(self, leg: Any, near: np.ndarray) -> np.ndarray:
        """:meth:`_screened_margins` of the circles ``near`` only, each the value it has
        among all the circles."""
        from planner.heuristics.clearance import clearances

        return clearances(leg, self.centers[near], self.radii[near], smallest=self._smallest)

    @cached_property
    def _smallest(self) -> float:
        """The smallest inflated radius: what sets the clearance screen's sample spacing
        on clothoids when it is given every circle."""
        return float(np.min(self.radii))

    @cached_property
    def _circles(self) -> list[tuple[float, float, float]]:
        """``(x, y, rho)`` of the inflated circles, as floats (for scalar screens)."""
        return [
            (float(c[0]), float(c[1]), float(r))
            for c, r in zip(self.centers.tolist(), self.radii.tolist(), strict=True)
        ]

    def _screened_margins(self, leg: Any) -> np.ndarray | None:
        """``min |p - c| - rho`` ``(M,)`` for a leg of lines, arcs and clothoids (None for
        other legs)."""
        from planner.heuristics.clearance import clearances

        if not isinstance(leg, dubins.DubinsPath | clothoid.CCPath) and not all(
            isinstance(e, Line | Arc | clothoid.Clothoid) for e in flatten(leg)
        ):
            return None
        return clearances(leg, self.centers, self.radii)


def _detect(path: Any, obstacles: list[Any], safety_radius: float) -> tuple[Any, ...]:
    from planner.heuristics.conflicts import obstacle_hits

    return obstacle_hits(path, obstacles, safety_radius)


# --------------------------------------------------------------------------------------
# Candidates
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Candidate:
    how: str
    legs: dict[int, Any]  # leg index -> new leg (one index -> two legs for a detour)
    detour: tuple[tuple[int, Pose], ...]  # (leg split, its waypoint) per detour
    description: str


def _knob_candidates(
    scans: list[_Scan], current: list[float], deficit: float, tol: float
) -> Iterator[_Candidate]:
    """Single knobs that take the whole deficit, least parameter change first."""
    single = []
    for k, sc in enumerate(scans):
        need = current[sc.knob.leg] + deficit
        if sc.y.max() >= need - tol:
            j = int(np.argmax(sc.y >= need - tol))
            # Ties (knobs first reaching the need at the same grid sample) keep the scans'
            # order: legs in order, each leg's knobs as made.
            single.append((abs(math.log(sc.x[j])), k, sc))
    single.sort(key=lambda t: t[:2])
    for _, _, sc in single:
        x = sc.first_root(current[sc.knob.leg] + deficit, tol)
        if x is not None:
            built = sc.knob.build(x)
            yield _Candidate(sc.knob.how, {sc.knob.leg: built}, (), sc.knob.describe(x, built))


def _joint_candidates(
    knobs: list[_Knob],
    current: list[float],
    deficit: float,
    tol: float,
    reach: Callable[[_Knob], tuple[float, float, float]] | None = None,
) -> Iterator[_Candidate]:
    """The same knob turned on every leg that has it, by one common factor.

    ``reach``: the knobs' :func:`_csc_reach_bound`; a group whose legs' bounds sum below its
    need is not scanned (each leg's length at a joint sample is within its bound: the joint's
    samples are the leg's own grid points up to its ``top``, then at or past its ``beyond``,
    where the word does not exist, unless the joint's clamped end falls between the two)."""
    groups: dict[str, list[_Knob]] = {}
    for kn in knobs:
        groups.setdefault(kn.name, []).append(kn)
    joints = []
    requests = []
    for name, group in groups.items():
        if len(group) < 2 or name.startswith("arc"):
            continue
        lo, hi = max(k.lo for k in group), min(k.hi for k in group)
        if hi <= 1.0:
            continue
        if reach is not None:
            bounds = [reach(k) for k in group]
            need = math.fsum(current[k.leg] for k in group) + deficit
            if sum(b[0] for b in bounds) < need - tol and not any(
                top < hi < beyond for _, top, beyond in bounds
            ):
                continue
        joints.append((name, group, lo, hi))
        # The joint scan's grid (_scan of its range below), new only where it is clamped.
        requests += _grid_rows(group, min(lo, 1.0), hi)
    _fill_rows(requests)
    for name, group, lo, hi in joints:

        def measure(x: float, group: list[_Knob] = group) -> tuple[float, float]:
            parts = [k.measure(x) for k in group]
            return math.fsum(p[0] for p in parts), math.fsum(p[1] for p in parts)

        many = row = None
        row_batch = 0
        if all(k.measure_many is not None for k in group):

            def many(xs: np.ndarray, group: list[_Knob] = group) -> tuple[np.ndarray, np.ndarray]:
                parts = [k.measure_many(xs) for k in group]  # type: ignore[misc]
                return sum(p[0] for p in parts), sum(p[1] for p in parts)

            def row(x: float, group: list[_Knob] = group) -> tuple[float, float]:
                # many's sums (not fsum), row by row, where its parts are row by row.
                parts = [(k.row or k.measure)(x) for k in group]
                return sum(p[0] for p in parts), sum(p[1] for p in parts)

            row_batch = min(k.row_batch for k in group)

        joint = _Knob(
            -1,
            name,
            group[0].how,
            min(lo, 1.0),
            hi,
            measure,
            _no_build,
            _no_build,
            many,
            row_batch,
            row,
            # A sum of non-decreasing lengths (each leg's radii scale with x).
            monotone=all(k.monotone for k in group),
        )
        need = math.fsum(current[k.leg] for k in group) + deficit
        sc = _scan(joint, need, -math.inf)
        for x in sc.roots(need, tol):
            built = {k.leg: k.build(x) for k in group}
            yield _Candidate(
                joint.how, built, (), "; ".join(k.describe(x, built[k.leg]) for k in group)
            )
            break


def _greedy_scans(
    entries: list[_Scan | _Knob],
    current: list[float],
    deficit: float,
    tol: float,
    reach: Callable[[_Knob], tuple[float, float, float]],
) -> list[_Scan]:
    """The scans :func:`_greedy_candidates` needs: those made, when the knobs left unscanned
    (by their reach bound) cannot change what it does, else every knob's scan in order.

    It does only one thing when the greatest gain of the scans made takes the whole deficit,
    exceeds every unscanned knob's bound on its gain, and two legs have a positive gain: it
    solves that scan (the greatest of all), which no unscanned knob can be."""
    scans = [e for e in entries if isinstance(e, _Scan)]
    rest = [e for e in entries if not isinstance(e, _Scan)]
    if not rest:
        return scans
    top = max((sc.gain for sc in scans), default=-math.inf)
    legs = {sc.knob.leg for sc in scans if sc.gain > 0.0}
    # An unscanned knob's gain: its samples' maximum less its sample at x = 1.
    bound = max(reach(kn)[0] - kn.measure(1.0)[0] for kn in rest)  # type: ignore[arg-type]
    if top >= deficit - tol and top > bound and len(legs) >= 2:
        return scans
    return [
        e if isinstance(e, _Scan) else _scan(e, current[e.leg] + deficit, -math.inf)
        for e in entries
    ]


def _greedy_candidates(scans: list[_Scan], deficit: float, tol: float) -> Iterator[_Candidate]:
    """Several legs: each leg's knob with the most capacity, greatest first, set to its
    largest scanned length until the rest of the deficit fits the next, which is solved."""
    best: dict[int, _Scan] = {}
    for sc in scans:
        if sc.gain > 0.0 and (sc.knob.leg not in best or sc.gain > best[sc.knob.leg].gain):
            best[sc.knob.leg] = sc
    order = sorted(best.values(), key=lambda sc: -sc.gain)
    if len(order) < 2 or sum(sc.gain for sc in order) < deficit - tol:
        return
    rest = deficit
    legs: dict[int, Any] = {}
    notes = []
    for sc in order:
        kn = sc.knob
        if sc.gain >= rest - tol:
            x = sc.first_root(sc.current + rest, tol)
            if x is not None:
                legs[kn.leg] = kn.build(x)
                notes.append(kn.describe(x, legs[kn.leg]))
                yield _Candidate(kn.how, legs, (), "; ".join(notes))
            return
        x = sc.best_x
        legs[kn.leg] = kn.build(x)
        notes.append(kn.describe(x, legs[kn.leg]))
        rest -= sc.gain


def _no_build(x: float) -> Any:
    raise NotImplementedError("a joint knob builds through its legs' knobs")


def _shrink(
    knobs: list[_Knob], current: list[float], excess: float, tol: float
) -> Iterator[tuple[int, Any, str]]:
    """Legs shortened by ``excess`` by one of their knobs (first that can, per leg)."""
    done: set[int] = set()
    for kn in knobs:
        if kn.leg in done or kn.lo >= 1.0:
            continue
        need = current[kn.leg] - excess
        sc = _scan(kn, current[kn.leg], need)
        for x in sc.roots(need, tol):
            done.add(kn.leg)
            built = kn.build(x)
            yield kn.leg, built, kn.describe(x, built)
            break


def _loop_candidates(
    legs: tuple[Any, ...],
    poses: tuple[Pose, ...],
    maker: _LoopMaker,
    knobs: list[_Knob],
    current: list[float],
    deficit: float,
    tol: float,
) -> Iterator[_Candidate]:
    """Loops of net ``deficit`` (one turn, then the tightest loiter), legs with the longest
    straight first; then the smallest loop with another leg shrunk by the excess."""

    def straight(i: int) -> float:
        pieces = getattr(legs[i], "elements", ())
        return max([e.length for e in pieces if isinstance(e, Line)], default=0.0)

    order = sorted(range(len(legs)), key=lambda i: -straight(i))
    turn_counts: list[int] = []
    if deficit >= maker.net_min(1):
        turn_counts.append(1)
        k = maker.max_turns(deficit)
        if k > 1:
            turn_counts.append(k)
    for turns in turn_counts:
        for i in order:
            for label, pose, room, insert in _anchors(legs[i], poses[i], poses[i + 1]):
                for direction in (1, -1):
                    for loop in maker.make(pose, deficit, turns, direction, room):
                        yield _Candidate(
                            "loop", {i: insert(loop)}, (), f"leg {i}: {loop.note} at {label}"
                        )
    small = maker.net_min(1)
    excess = small - deficit
    if excess <= 0.0 or len(legs) < 2:
        # A loop with a shrunk leg needs another leg to shrink: with one leg, every leg
        # _shrink could shorten is the loop's own (skipped below), so it is not scanned.
        return
    shrunk = list(_shrink(knobs, current, excess, tol))
    for i in order:
        for j, shorter, note in shrunk:
            if j == i:
                continue
            for label, pose, room, insert in _anchors(legs[i], poses[i], poses[i + 1]):
                for direction in (1, -1):
                    for loop in maker.make(pose, small, 1, direction, room):
                        yield _Candidate(
                            "loop",
                            {i: insert(loop), j: shorter},
                            (),
                            f"leg {i}: {loop.note} at {label}; {note} (shorter by the "
                            f"smallest loop's excess {excess:.6g})",
                        )


#: :class:`StretchMemo` keys: the bit patterns of the numbers a value is a function of
#: (``0.0`` and ``-0.0`` are equal as floats, and as dict keys, but the kernels may tell them
#: apart).
_KEY12 = struct.Struct("<12d")
_KEY7 = struct.Struct("<7d")
_KEY2 = struct.Struct("<2d")
_KEY1 = struct.Struct("<d")


def _knob_key(leg: Any, start: Pose, end: Pose, name: str) -> bytes:
    """What a Dubins knob of ``leg`` (from ``start`` to ``end``, its own ends) reads, as the
    exact bits: the poses, and the word and radii, or for the shortest word its least
    radius."""
    radii = tuple(leg.radii)
    poses = (start.x, start.y, start.heading, end.x, end.y, end.heading)
    if name == "shortest":
        return _KEY7.pack(*poses, min(radii))
    return struct.pack(f"<{6 + len(radii)}d", *poses, *radii) + leg.word.encode()


class StretchMemo:
    """Measurements of one plan's Dubins stretches, kept for its later stretches.

    A cooperative plan stretches the same UAV again in a later round (the same legs, one of
    them kept fixed), and the PH guide (:data:`PH_GUIDE_RULE`) stretches the same guide legs
    again at each secant step: the knobs' scalar lengths at their parameters, the detour
    scans of the other legs, their roots, the legs through those waypoints and their
    obstacle depths are then the same numbers again.  Each is stored under the exact inputs
    it is a function of (bit patterns of numbers; a leg by identity, kept alive here) and is
    always computed by the same kernel, so a value found is the value that would be
    computed: a stretch returns the same with or without a memo, whatever other stretches
    share it.  For the detour scans' batched Dubins lengths
    (:func:`~planner.curves.dubins.lengths_and_turning` with ``rowwise=False``) this rests
    on numpy giving each element the same result whatever the batch it is computed in
    (the same elementwise operations on every row), which
    ``tests/test_dubins.py::test_forced_vectorised_rows_do_not_depend_on_the_batch`` guards.

    Create one per plan and pass it to each of its :func:`stretch_to_length` calls.
    """

    __slots__ = (
        "_anchors",
        "_depths",
        "_hits",
        "_knobs",
        "_legs",
        "_parts",
        "_refines",
        "_roots",
        "_scans",
    )

    def __init__(self) -> None:
        self._scans: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
        self._roots: dict[bytes, float | None] = {}
        self._parts: dict[bytes, tuple[Any, Any]] = {}
        self._depths: dict[bytes, dict[int, tuple[Any, float]]] = {}
        self._knobs: dict[
            tuple[bytes, bytes, str], tuple[Any, dict[float, tuple[float, float]]]
        ] = {}
        self._refines: dict[bytes, tuple[list[float], list[float]]] = {}
        self._legs: dict[bytes, tuple[float, float]] = {}
        self._hits: dict[int, tuple[Any, tuple[Any, ...], float, tuple[Any, ...]]] = {}
        self._anchors: dict[tuple[int, str], tuple[Any, Pose]] = {}

    def anchor(self, leg: Any, family: str) -> Pose:
        """:func:`_detour_anchor` of ``leg`` (by identity, kept alive here): a later
        stretch of the same UAV detours from the same legs' midpoints again."""
        key = (id(leg), family)
        kept = self._anchors.get(key)
        if kept is None or kept[0] is not leg:
            kept = self._anchors[key] = (leg, _detour_anchor(leg, family))
        return kept[1]

    def knob_values(self, leg: Any, r_min: float, name: str) -> dict[float, tuple[float, float]]:
        """The remembered ``x -> (length, turning)`` of the Dubins knob ``name`` of ``leg``
        at the radius bound ``r_min``: a function of those alone, always computed by the
        knob's scalar kernel (the vectorised batches of a shortest-word scan are not kept).
        The leg counts by the exact bits of what the knob reads: its poses, and its word and
        radii (the shortest word: its least radius), so that equal legs built anew (the PH
        guide's at each attempt) share their values."""
        return self._knob_values(leg, _knob_key(leg, leg.start, leg.end, name), r_min, name)

    def _knob_values(
        self, leg: Any, what: bytes, r_min: float, name: str
    ) -> dict[float, tuple[float, float]]:
        """:meth:`knob_values` with the leg's key ``what`` (:func:`_knob_key`) given."""
        key = (what, _KEY1.pack(r_min), name)
        known = self._knobs.get(key)
        if known is None:
            # The first leg of these numbers, kept to say what the values are of.
            known = self._knobs[key] = (leg, {})
        return known[1]

    def shortest_leg(self, a: Any, b: Any, r: float) -> tuple[float, float]:
        """:func:`planner.curves.dubins.shortest_length_and_turning` of ``a``, ``b``, ``r``
        (anything with ``x``, ``y``, ``heading``), remembered by the exact bits of those:
        the detour roots' solves measure the same waypoints' legs again in later stretches."""
        key = _KEY7.pack(a.x, a.y, a.heading, b.x, b.y, b.heading, r)
        value = self._legs.get(key)
        if value is None:
            value = self._legs[key] = dubins.shortest_length_and_turning(a, b, r)
        return value

    def keep_hits(
        self, path: Any, obstacles: tuple[Any, ...], safety_radius: float, hits: tuple[Any, ...]
    ) -> None:
        """Remember :func:`planner.heuristics.conflicts.obstacle_hits` of ``path`` (by
        identity, kept alive here) against ``obstacles`` (the same tuple) inflated by
        ``safety_radius``, for :meth:`hits_of`."""
        self._hits[id(path)] = (path, obstacles, safety_radius, hits)

    def hits_of(
        self, path: Any, obstacles: tuple[Any, ...], safety_radius: float
    ) -> tuple[Any, ...] | None:
        """The obstacle hits :meth:`keep_hits` kept for this ``path`` object, the same
        ``obstacles`` tuple (or an equal one) and ``safety_radius``; None when none were
        kept (a memo's miss, not a failure)."""
        kept = self._hits.get(id(path))
        if kept is None or kept[0] is not path or kept[2] != safety_radius:
            return None
        if kept[1] is not obstacles and kept[1] != obstacles:
            return None
        return kept[3]

    def depths(self, obstacles: _Obstacles) -> dict[int, tuple[Any, float]]:
        """The screened legs' depths into ``obstacles`` (:meth:`_Obstacles.depth`'s memo):
        those depend on the inflated circles only."""
        key = obstacles.centers.tobytes() + obstacles.radii.tobytes()
        return self._depths.setdefault(key, {})


@dataclass(frozen=True)
class _DetourScan:
    """The length of leg ``leg`` through a waypoint ``d`` to one side of its anchor.

    ``measure(d) -> (length, turning)`` of the two shortest flyable legs through
    ``waypoint(d)``; samples ``d`` (from 0) with their ``y`` and ``turn``."""

    leg: int
    side: int
    measure: Callable[[float], tuple[float, float]]
    waypoint: Callable[[float], Pose]
    turn_at: float  # the waypoint's heading minus the anchor's, toward the side (radians)
    d: np.ndarray
    y: np.ndarray
    turn: np.ndarray
    measure_many: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None
    #: What the scan is a function of, for a :class:`StretchMemo` (empty: not remembered).
    key: bytes = b""
    #: ``measure_many`` at the interior points of resampled brackets (see :func:`_roots`),
    #: measured with other scans' by :meth:`_Detours.refine`.
    refined: dict[tuple[float, float], tuple[list[float], list[float]]] = field(
        default_factory=dict, compare=False, repr=False
    )
    #: ``(starts, ends)`` ``(2 n, 3)`` of the two legs through the waypoints of offsets
    #: ``(n,)``, the first legs' rows then the second legs' (Dubins: :meth:`_Detours.refine`).
    pairs: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None
    #: :meth:`sign_brackets` by ``(value, tol, samples)``: a single detour's scan is searched
    #: for the same value when judged for resampling, when resampled and when solved.
    _brackets: dict[tuple[float, float, int], float | list[int]] = field(
        default_factory=dict, compare=False, repr=False
    )

    def sign_brackets(self, value: float, tol: float, n: int | None = None) -> float | list[int]:
        """:func:`_sign_brackets` of the first ``n`` samples (default all), origin 0."""
        n = len(self.d) if n is None else n
        key = (value, tol, n)
        found = self._brackets.get(key)
        if found is None:
            found = self._brackets[key] = _sign_brackets(self.d[:n], self.y[:n], value, 0, tol)
        return found

    def jump_brackets(self, value: float, tol: float) -> list[tuple[float, float]]:
        """:func:`_jump_brackets` of the whole scan."""
        return _jump_brackets(self.d, self.y, self.turn, value, tol, self.sign_brackets(value, tol))

    @cached_property
    def prefix(self) -> int:
        """Samples up to the first turning jump: the continuous branch from ``d = 0``."""
        j = 0
        while j + 1 < len(self.d) and abs(self.turn[j + 1] - self.turn[j]) <= WRAP_TURNING:
            j += 1
        return j + 1

    def roots(self, value: float, tol: float, stop: int | None = None) -> Iterator[float]:
        n = len(self.d) if stop is None else stop
        return _roots(
            self.measure,
            self.d[:n],
            self.y[:n],
            self.turn[:n],
            value,
            0,
            tol,
            self.measure_many,
            self.refined,
            brackets=self.sign_brackets(value, tol, min(n, len(self.d))),
        )

    @property
    def side_name(self) -> str:
        return "left" if self.side == 1 else "right"


class _Detours:
    """Detour scans of every leg and side, made on first use and kept for the call."""

    def __init__(
        self,
        legs: tuple[Any, ...],
        poses: tuple[Pose, ...],
        family: str,
        kappa_max: float,
        sigma: float,
        current: list[float],
        deficit: float,
        fixed: frozenset[int] = frozenset(),
        memo: StretchMemo | None = None,
    ) -> None:
        self.legs, self.poses, self.family = legs, poses, family
        self.fixed = fixed
        self.memo = memo
        self.kappa_max, self.sigma = kappa_max, sigma
        self.current, self.deficit = current, deficit
        self._scans: dict[tuple[int, int, float], _DetourScan] = {}
        self._anchors: dict[int, Pose] = {}
        self._peaks: dict[int, float] = {}
        self._offset_cache: dict[int, np.ndarray] = {}
        self._parts: dict[tuple[int, int, float, float], tuple[Any, Any]] = {}
        # First roots by (leg, side, turn, value, tol, samples): the single detour and the
        # multi-detour whose first leg takes the whole deficit solve the same scan for the
        # same length, and a failing solve (brentq converging onto a jump) is the costliest.
        self._first_roots: dict[tuple[int, int, float, float, float, int], float | None] = {}
        # Dubins: measured scans not made yet, ((lengths, turnings), memo key); the batches
        # (keys, lengths) and each key's batch; rootless flags by (batch, tol).
        self._measured: dict[
            tuple[int, int, float], tuple[tuple[np.ndarray, np.ndarray], bytes]
        ] = {}
        self._batches: list[tuple[list[tuple[int, int, float]], list[np.ndarray]]] = []
        self._batch_of: dict[tuple[int, int, float], int] = {}
        self._rootless: dict[tuple[int, float], dict[tuple[int, int, float], bool]] = {}
        # Clothoid family: :meth:`above_need`'s lower bounds by turned scan.
        self._lower: dict[tuple[int, int, float], float] = {}
        self._above: set[tuple[int, int, float]] = set()  # proven by it, not measured

    def measure_leg(self, i: int, a: Any, b: Any) -> tuple[float, float]:
        """A leg replacing part of leg ``i``: Dubins at the minimum radius; CC at leg
        ``i``'s own peak curvature, so that at zero offset the two legs are leg ``i``.
        (Dubins: ``a``, ``b`` may be :class:`_XYH`; the numbers of the batch's rows.)"""
        if self.family == "dubins":
            if self.memo is not None:
                return self.memo.shortest_leg(a, b, 1.0 / self.kappa_max)
            return dubins.shortest_length_and_turning(a, b, 1.0 / self.kappa_max)
        return _cc_measure(a, b, None, self.peak(i), self.sigma)

    def build_leg(self, i: int, a: Pose, b: Pose) -> Any:
        if self.family == "dubins":
            return dubins.shortest(a, b, 1.0 / self.kappa_max)
        return _cc_build(a, b, None, self.peak(i), self.sigma)

    def peak(self, i: int) -> float:
        """Clothoid family: leg ``i``'s peak curvature (:func:`cc_leg_peak`)."""
        if i not in self._peaks:
            leg = self.legs[i]
            ok = isinstance(leg, clothoid.CCPath) and leg.sharpness_max == self.sigma
            self._peaks[i] = min(self.kappa_max, cc_leg_peak(leg)) if ok else self.kappa_max
        return self._peaks[i]

    def _measure_dubins(self, i: int, side: int, turn_at: float) -> None:
        """Measure the Dubins scan ``(i, side, turn_at)`` (with its batch) if not yet."""
        if (i, side, turn_at) in self._measured or (i, side, turn_at) in self._scans:
            return
        # Parallel waypoints alone first (the multi-detours use only those); the turned
        # ones all at once when one is needed: a stretch that reaches them usually tries
        # them all, and one batch costs about one call's overhead.
        turned = [t for t in DETOUR_TURNS if t != 0.0]
        if turn_at == 0.0:
            self._scan_dubins_batch([0.0], first=i)
        else:
            self._scan_dubins_batch([turn_at] + [t for t in turned if t != turn_at])

    def rootless(self, i: int, side: int, turn_at: float, value: float, tol: float) -> bool:
        """Whether :meth:`first_root` of ``value`` on the whole scan ``(i, side,
        turn_at)`` is None because no sample is within ``tol`` of ``value`` and none of its
        brackets changes sign (:func:`_sign_brackets` finds nothing to solve).  Dubins:
        judged for every scan of its batch at once, from the measured lengths, without
        making the scans (most turned waypoints' scans lie wholly above the need)."""
        key = (i, side, turn_at)
        if self.family != "dubins":
            if key not in self._scans and self.above_need(i, side, turn_at, value, tol):
                return True
            return self.scan(i, side, turn_at).sign_brackets(value, tol) == []
        self._measure_dubins(i, side, turn_at)
        batch = self._batch_of.get(key)
        if batch is None or value != self.current[i] + self.deficit:
            # The batch's flags are for each scan's own need, current + deficit.
            return self.scan(i, side, turn_at).sign_brackets(value, tol) == []
        flags = self._rootless.get((batch, tol))
        if flags is None:
            flags = self._rootless[(batch, tol)] = self._rootless_flags(batch, tol)
        return flags[key]

    def above_need(self, i: int, side: int, turn_at: float, value: float, tol: float) -> bool:
        """Clothoid family, turned waypoints: whether the CC scan ``(i, side, turn_at)``
        provably lies wholly above ``value + tol`` (so :meth:`rootless`), by
        :data:`CC_DUBINS_BOUND_RULE` on its offsets, without measuring the CC legs.  The
        bounds of every free leg's turned scans are computed at once (one vectorised Dubins
        call) and kept."""
        if turn_at == 0.0 or turn_at not in DETOUR_TURNS[:CC_DETOUR_TURNS]:
            return False
        key = (i, side, turn_at)
        if not self._lower:
            self._dubins_lower_bounds()
            # The scans proven above their own need (the value the single detours solve
            # them for, with this call's tol) are left out of the CC batches.
            self._above.update(
                k for k, b in self._lower.items() if b > self.current[k[0]] + self.deficit + tol
            )
        bound = self._lower.get(key)
        return bound is not None and bound > value + tol

    def _detour_rows(
        self, i: int, side: int, turn_at: float, dv: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The pose pairs of both legs through the detour waypoints of leg ``i`` at the
        offsets ``dv`` (starts, ends: ``(2 n, 3)``, the legs into the waypoints first): the
        one construction of those waypoints that the scans, their batches and
        :data:`CC_DUBINS_BOUND_RULE`'s bound share (the bound is sound only on the scanned
        poses themselves)."""
        mid = self._anchor(i)
        nx, ny = -side * math.sin(mid.heading), side * math.cos(mid.heading)
        n = len(dv)
        w = np.column_stack(
            [mid.x + dv * nx, mid.y + dv * ny, np.full(n, mid.heading + side * turn_at)]
        )
        return (
            np.concatenate([np.tile(self.poses[i].to_array(), (n, 1)), w]),
            np.concatenate([w, np.tile(self.poses[i + 1].to_array(), (n, 1))]),
        )

    def _dubins_lower_bounds(self) -> None:
        """:data:`CC_DUBINS_BOUND_RULE`'s bound on every sample of each free leg's turned CC
        scans (both sides, the turns the single detours try): the least over the offsets of
        the two Dubins legs' length at the leg's peak radius, less the rounding margin."""
        keys = [
            (i, side, turn_at)
            for turn_at in DETOUR_TURNS[:CC_DETOUR_TURNS]
            if turn_at != 0.0
            for i in range(len(self.current))
            if i not in self.fixed
            for side in (1, -1)
        ]
        starts, ends, radii, sizes = [], [], [], []
        for i, side, turn_at in keys:
            dv = self._offsets(i)
            n = len(dv)
            first, second = self._detour_rows(i, side, turn_at, dv)
            starts.append(first)
            ends.append(second)
            radii.append(np.full(2 * n, 1.0 / self.peak(i)))
            sizes.append(n)
        if not keys:
            return
        s = dubins.lengths_and_turning(
            np.concatenate(starts), np.concatenate(ends), np.concatenate(radii), rowwise=False
        )
        at = 0
        for key, n in zip(keys, sizes, strict=True):
            both = s.length[at : at + n] + s.length[at + n : at + 2 * n]
            self._lower[key] = float(np.min(both)) * (1.0 - CC_DUBINS_BOUND_RTOL)
            at += 2 * n

    def _rootless_flags(self, batch: int, tol: float) -> dict[tuple[int, int, float], bool]:
        """:meth:`rootless` of every scan of a batch at its need ``current + deficit``:
        :func:`_sign_brackets`' tests, elementwise the same numbers, on all rows at once."""
        keys, ys = self._batches[batch]
        sizes = np.array([len(y) for y in ys])
        values = np.array([self.current[i] + self.deficit for i, _, _ in keys])
        g = np.concatenate(ys) - np.repeat(values, sizes)
        hit = np.abs(g) <= tol
        # A pair (k, k + 1) changes sign unless its product is >= 0 (a NaN counts).
        change = np.zeros(len(g), dtype=bool)
        change[:-1] = ~(g[:-1] * g[1:] >= 0.0)
        ends = np.cumsum(sizes)
        change[ends - 1] = False  # the last sample of a scan pairs with no later one
        bad = hit | change
        starts = ends - sizes
        found = np.logical_or.reduceat(bad, starts) if len(g) else np.zeros(0, dtype=bool)
        return {key: not bool(f) for key, f in zip(keys, found.tolist(), strict=True)}

    def scan(self, i: int, side: int, turn_at: float = 0.0) -> _DetourScan:
        key = (i, side, turn_at)
        if key not in self._scans:
            if self.family == "dubins":
                self._measure_dubins(i, side, turn_at)
                measured, memo_key = self._measured[key]
                self._scans[key] = self._scan(i, side, turn_at, measured, memo_key)
            else:
                # The same for CC legs, at the turns the single detours try (one kernel call
                # per peak curvature instead of one per scan; the rows are computed one by
                # one, so the numbers are those of a scan on its own).
                turned = [t for t in DETOUR_TURNS[:CC_DETOUR_TURNS] if t != 0.0]
                self._scan_cc_batch(
                    [0.0] if turn_at == 0.0 else [turn_at] + [t for t in turned if t != turn_at]
                )
                if key not in self._scans:
                    self._scans[key] = self._scan(i, side, turn_at)
        return self._scans[key]

    def _scan_cc_batch(self, turns: Sequence[float]) -> None:
        """Every free leg's scans on both sides at each heading turn of ``turns``, one
        :func:`~planner.curves.clothoid.cc_lengths_and_turning` call per peak curvature
        (legs at the same peak share it): the kernel's cost is mostly per call, and it
        measures each row on its own, bit for bit as :meth:`_scan` alone would."""
        keys = [
            (i, side, turn_at)
            for turn_at in turns
            for i in range(len(self.current))
            if i not in self.fixed
            for side in (1, -1)
            if (i, side, turn_at) not in self._scans
            # Proven rootless at the value the single detours solve it for: not measured
            # unless asked for (then alone, the same rows: they do not change the others').
            and (i, side, turn_at) not in self._above
        ]
        by_peak: dict[float, list[tuple[int, int, float]]] = {}
        for key in keys:
            by_peak.setdefault(self.peak(key[0]), []).append(key)
        for peak, group in by_peak.items():
            starts, ends, sizes = [], [], []
            for i, side, turn_at in group:
                dv = self._offsets(i)
                # The waypoints as :meth:`_scan`'s both_many makes them.
                first, second = self._detour_rows(i, side, turn_at, dv)
                starts.append(first)
                ends.append(second)
                sizes.append(len(dv))
            s = clothoid.cc_lengths_and_turning(
                np.concatenate(starts), np.concatenate(ends), _cc_geometry(peak, self.sigma)
            )
            at = 0
            for (i, side, turn_at), n in zip(group, sizes, strict=True):
                first, second = slice(at, at + n), slice(at + n, at + 2 * n)
                measured = (
                    s.length[first] + s.length[second],
                    s.turning[first] + s.turning[second],
                )
                self._scans[(i, side, turn_at)] = self._scan(i, side, turn_at, measured)
                at += 2 * n

    def _anchor(self, i: int) -> Pose:
        if i not in self._anchors:
            leg = self.legs[i]
            if self.memo is not None:
                self._anchors[i] = self.memo.anchor(leg, self.family)
            else:
                self._anchors[i] = _detour_anchor(leg, self.family)
        return self._anchors[i]

    def _offsets(self, i: int) -> np.ndarray:
        if i not in self._offset_cache:
            self._offset_cache[i] = self._make_offsets(i)
        return self._offset_cache[i]

    def _make_offsets(self, i: int) -> np.ndarray:
        need = self.current[i] + self.deficit
        # Beyond this offset both legs are longer than the triangle inequality allows.
        limit = 0.5 * (need + self.current[i])
        # The whole range is scanned: the shortest legs' length jumps where a word stops
        # existing, so the first sample above ``need`` need not bracket the nearest root.
        offsets = [0.0]
        d = DETOUR_FIRST_OFFSET * max(self.current[i], 1.0 / self.kappa_max)
        while d <= limit:
            offsets.append(d)
            d *= SCAN_RATIO
        return np.array(offsets)

    def _scan(
        self,
        i: int,
        side: int,
        turn_at: float,
        measured: tuple[np.ndarray, np.ndarray] | None = None,
        key: bytes = b"",
    ) -> _DetourScan:
        """The scan of leg ``i`` on ``side``; ``measured``: its lengths and turnings, when
        computed in a batch; ``key``: what they are a function of (:class:`StretchMemo`)."""
        a, b = self.poses[i], self.poses[i + 1]
        mid = self._anchor(i)
        nx, ny = -side * math.sin(mid.heading), side * math.cos(mid.heading)
        heading = mid.heading + side * turn_at

        def waypoint(d: float) -> Pose:
            return Pose(mid.x + d * nx, mid.y + d * ny, heading)

        dubins_legs = self.family == "dubins"

        def both(d: float) -> tuple[float, float]:
            if dubins_legs:
                w: Any = _XYH(mid.x + d * nx, mid.y + d * ny, heading)
            else:
                w = waypoint(d)
            first, second = self.measure_leg(i, a, w), self.measure_leg(i, w, b)
            return first[0] + second[0], first[1] + second[1]

        ds = self._offsets(i)
        batch = self._batch(i)

        def pairs(dv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return self._detour_rows(i, side, turn_at, dv)

        def both_many(dv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            # Both legs of every offset in one vectorised call instead of two scalar ones per
            # offset (the same numbers as measure_leg, to rounding for Dubins, bit for bit
            # for CC legs).
            n = len(dv)
            if dubins_legs and 2 * n < dubins.SMALL_BATCH:
                # The batch would go row by row: the same rows without its checks.
                rows = [both(d) for d in dv.tolist()]
                return np.array([y for y, _ in rows]), np.array([t for _, t in rows])
            s = batch(*pairs(dv))
            return s.length[:n] + s.length[n:], s.turning[:n] + s.turning[n:]

        refine_many = both_many
        if dubins_legs:
            r = 1.0 / self.kappa_max

            def refine_many(dv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
                # Always vectorised: a bracket resampled alone has the numbers it has when
                # resampled in a batch with other scans' (:meth:`refine`).
                n = len(dv)
                s = dubins.lengths_and_turning(*pairs(dv), r, rowwise=False)
                return s.length[:n] + s.length[n:], s.turning[:n] + s.turning[n:]

        y, turn = both_many(ds) if measured is None else measured
        return _DetourScan(
            i, side, both, waypoint, turn_at, ds, y, turn, refine_many, key, pairs=pairs
        )

    def _batch(self, i: int) -> Callable[[np.ndarray, np.ndarray], Any]:
        """Lengths and turnings of the legs replacing part of leg ``i`` between many pose
        pairs (see :meth:`measure_leg`)."""
        if self.family == "dubins":
            r = 1.0 / self.kappa_max
            return lambda p, q: dubins.lengths_and_turning(p, q, r)
        geo = _cc_geometry(self.peak(i), self.sigma)
        return lambda p, q: clothoid.cc_lengths_and_turning(p, q, geo)

    def _scan_dubins_batch(self, turns: Sequence[float], first: int | None = None) -> None:
        """Every free leg's scans on both sides at each heading turn of ``turns`` in one
        vectorised call: one call's overhead is that of ~800 rows, and a stretch usually
        needs several scans.

        ``first``: a leg whose scans are wanted first; when none of the batch is measured
        yet and it is vectorised, that leg's scans alone (the longest leg's detour often
        takes the deficit, and the other legs' anchors cost as much as their rows), and the
        rest on the next call.  Either way every row is measured vectorised, as in the
        whole batch."""
        every = [
            (i, side, turn_at)
            for turn_at in turns
            for i in range(len(self.current))
            if i not in self.fixed
            for side in (1, -1)
        ]
        keys = [k for k in every if k not in self._scans and k not in self._measured]
        if not keys:
            return
        # Rows are measured vectorised, or row by row, as the whole batch is (its size).
        vectorised = 2 * sum(len(self._offsets(k[0])) for k in every) >= dubins.SMALL_BATCH
        if first is not None and vectorised and len(keys) == len(every):
            keys = [k for k in keys if k[0] == first]
        # Per key: the anchor, the unit normal toward the side, the waypoint's heading and
        # the offsets; then every row at once (elementwise the same numbers as the scalar
        # ``mid.x + d * nx`` of :meth:`_scan`'s waypoint).
        per_key, offsets, sizes = [], [], []
        for i, side, turn_at in keys:
            mid = self._anchor(i)
            a, b = self.poses[i], self.poses[i + 1]
            nx, ny = -side * math.sin(mid.heading), side * math.cos(mid.heading)
            ds = self._offsets(i)
            per_key.append(
                (mid.x, mid.y, nx, ny, mid.heading + side * turn_at, a.x, a.y, a.heading)
                + (b.x, b.y, b.heading)
            )
            offsets.append(ds)
            sizes.append(len(ds))
        r = 1.0 / self.kappa_max
        memo = self.memo
        if memo is not None:
            # A row's numbers depend on its inputs and on whether the batch goes row by row
            # or vectorised (the same to rounding only): the memo serves a batch only when
            # it holds every scan of it, measured the same way.
            how = b"v" if vectorised else b"s"
            memo_keys = [
                _KEY12.pack(*row, r) + how + ds.tobytes()
                for row, ds in zip(per_key, offsets, strict=True)
            ]
            found = [memo._scans.get(k) for k in memo_keys]
            if None not in found:
                for key, k, measured in zip(keys, memo_keys, found, strict=True):
                    self._measured[key] = (measured, k)
                self._keep_batch(keys, [m[0] for m in found])  # type: ignore[index]
                return
        rows = np.repeat(np.array(per_key), sizes, axis=0)
        d = np.concatenate(offsets)
        w = np.column_stack([rows[:, 0] + d * rows[:, 2], rows[:, 1] + d * rows[:, 3], rows[:, 4]])
        m = len(w)
        both = dubins.lengths_and_turning(
            np.concatenate([rows[:, 5:8], w]),
            np.concatenate([w, rows[:, 8:11]]),
            r,
            rowwise=None if not vectorised else False,
        )
        y = both.length[:m] + both.length[m:]
        turn = both.turning[:m] + both.turning[m:]
        at = 0
        ys = []
        for k, (scan_key, n) in enumerate(zip(keys, sizes, strict=True)):
            measured = (y[at : at + n], turn[at : at + n])
            key = b""
            if memo is not None:
                key = memo_keys[k]
                memo._scans[key] = measured
            # The scan itself is made when asked for (:meth:`scan`).
            self._measured[scan_key] = (measured, key)
            ys.append(measured[0])
            at += n
        self._keep_batch(keys, ys)

    def _keep_batch(self, keys: list[tuple[int, int, float]], ys: list[np.ndarray]) -> None:
        """Remember a measured batch's scans' lengths for :meth:`rootless`."""
        self._batches.append((keys, ys))
        for key in keys:
            self._batch_of[key] = len(self._batches) - 1

    def _root_store(
        self, sc: _DetourScan, value: float, tol: float, stop: int | None
    ) -> tuple[dict[Any, float | None], Any, int | None]:
        """Where :meth:`first_root` remembers a root: (the store, the key, the stop)."""
        if self.memo is None or not sc.key:
            n = len(sc.d) if stop is None else min(stop, len(sc.d))
            return self._first_roots, (sc.leg, sc.side, sc.turn_at, value, tol, n), stop
        # Clamped as the local key: a stop past the scan's end is the whole scan.
        n = len(sc.d) if stop is None else min(stop, len(sc.d))
        return self.memo._roots, sc.key + _KEY2.pack(value, tol) + n.to_bytes(4, "little"), n

    def first_root(
        self, sc: _DetourScan, value: float, tol: float, stop: int | None = None
    ) -> float | None:
        """The first of ``sc.roots(value, tol, stop)`` (None: there is none), remembered
        in the memo for a remembered scan."""
        store, key, stop = self._root_store(sc, value, tol, stop)
        if key not in store:
            store[key] = next(iter(sc.roots(value, tol, stop)), None)
        return store[key]

    def needs_refine(self, sc: _DetourScan, value: float, tol: float) -> bool:
        """Whether :meth:`first_root` of ``value`` on the whole scan ``sc`` (not solved yet)
        would resample a bracket not measured yet (Dubins only, see :meth:`refine`)."""
        if sc.pairs is None or self.family != "dubins":
            return False
        store, key, _ = self._root_store(sc, value, tol, None)
        if key in store:
            return False
        return any(b not in sc.refined for b in sc.jump_brackets(value, tol))

    def refine(self, wanted: Sequence[tuple[_DetourScan, float]], tol: float) -> None:
        """Measure, in one vectorised call, the interior points of the brackets that
        :meth:`first_root` of each ``(scan, value)`` (whole scans, not solved yet) will
        resample (Dubins only: CC scans are measured one call each anyway).

        Row by row, a bracket's 2 x :data:`REFINE_SAMPLES` legs cost ~16 scalar words'
        worth; a single-detour stage resamples a bracket across a loop's jump on most of its
        scans, and one batch of them costs about as much as one alone.  The numbers are
        those of the vectorised kernel, which a bracket resampled alone also uses
        (``_DetourScan.measure_many``), so they do not depend on the batch; they only decide
        which sub-brackets are solved, and every root is still solved and checked by the
        scalar ``measure``."""
        if self.family != "dubins":
            return
        todo: list[tuple[_DetourScan, tuple[float, float], np.ndarray, bytes]] = []
        shared = None if self.memo is None else self.memo._refines
        for sc, value in wanted:
            store, key, _ = self._root_store(sc, value, tol, None)
            if key in store or sc.pairs is None:
                continue
            for bracket in sc.jump_brackets(value, tol):
                if bracket in sc.refined or any(t[0] is sc and t[1] == bracket for t in todo):
                    continue
                memo_key = sc.key + _KEY2.pack(*bracket) if shared is not None and sc.key else b""
                if memo_key and memo_key in shared:  # type: ignore[operator]
                    sc.refined[bracket] = shared[memo_key]  # type: ignore[index]
                    continue
                todo.append((sc, bracket, _refine_points(*bracket), memo_key))
        if not todo:
            return
        starts, ends = zip(*(sc.pairs(pts) for sc, _, pts, _ in todo), strict=True)  # type: ignore[misc]
        s = dubins.lengths_and_turning(
            np.concatenate(starts), np.concatenate(ends), 1.0 / self.kappa_max, rowwise=False
        )
        at = 0
        for sc, bracket, pts, memo_key in todo:
            n = len(pts)
            first, second = slice(at, at + n), slice(at + n, at + 2 * n)
            rows = (
                (s.length[first] + s.length[second]).tolist(),
                (s.turning[first] + s.turning[second]).tolist(),
            )
            sc.refined[bracket] = rows
            if memo_key:
                shared[memo_key] = rows  # type: ignore[index]
            at += 2 * n

    def part(self, sc: _DetourScan, d: float) -> tuple[Any, Any]:
        """The two legs of leg ``sc.leg`` through ``sc.waypoint(d)``, built once per call (a
        multi-detour's share may be judged before its candidate is made)."""
        key = (sc.leg, sc.side, sc.turn_at, d)
        if key not in self._parts:
            if self.memo is not None and sc.key:
                # The same legs (objects) for every stretch: their depths are remembered too.
                shared = self.memo._parts
                memo_key = sc.key + _KEY1.pack(d)
                if memo_key not in shared:
                    shared[memo_key] = self._build_part(sc, d)
                self._parts[key] = shared[memo_key]
            else:
                self._parts[key] = self._build_part(sc, d)
        return self._parts[key]

    def _build_part(self, sc: _DetourScan, d: float) -> tuple[Any, Any]:
        w = sc.waypoint(d)
        a, b = self.poses[sc.leg], self.poses[sc.leg + 1]
        return (self.build_leg(sc.leg, a, w), self.build_leg(sc.leg, w, b))

    def candidate(self, parts: list[tuple[_DetourScan, float]]) -> _Candidate:
        """The candidate of detours ``(scan, offset)`` on distinct legs."""
        legs: dict[int, Any] = {}
        added = []
        notes = []
        for sc, d in sorted(parts, key=lambda t: t[0].leg):
            w = sc.waypoint(d)
            legs[sc.leg] = self.part(sc, d)
            added.append((sc.leg, w))
            turned = f", heading turned {math.degrees(sc.turn_at):+.0f} deg" if sc.turn_at else ""
            notes.append(
                f"leg {sc.leg}: detour waypoint {d:.6g} to the {sc.side_name} of its midpoint, "
                f"at ({w.x:.6g}, {w.y:.6g}){turned}"
            )
        return _Candidate("detour", legs, tuple(added), "; ".join(notes))


def _detour_candidates(detours: _Detours, tol: float) -> Iterator[_Candidate]:
    """One detour waypoint taking the whole deficit: legs longest first, left then right."""
    current, deficit = detours.current, detours.deficit
    # Clothoid legs cost more to measure: the quarter turns only.
    turns = DETOUR_TURNS if detours.family == "dubins" else DETOUR_TURNS[:CC_DETOUR_TURNS]
    free = [i for i in range(len(current)) if i not in detours.fixed]
    legs = sorted(free, key=lambda j: -current[j])
    order = [(turn_at, i, side) for turn_at in turns for i in legs for side in (1, -1)]
    for k, (turn_at, i, side) in enumerate(order):
        value = current[i] + deficit
        if detours.rootless(i, side, turn_at, value, tol):
            continue  # first_root would find nothing to solve
        sc = detours.scan(i, side, turn_at)
        if detours.needs_refine(sc, value, tol):
            # The scans still to solve that one batch measured with this one (every free
            # leg's at the parallel heading, or at all turned ones): their resampled
            # brackets in the same call (a rootless scan has none).
            parallel = turn_at == 0.0
            rest = [
                (t, j, s)
                for t, j, s in order[k:]
                if (t == 0.0) == parallel
                and not detours.rootless(j, s, t, current[j] + deficit, tol)
            ]
            detours.refine([(detours.scan(j, s, t), current[j] + deficit) for t, j, s in rest], tol)
        d = detours.first_root(sc, value, tol)
        if d is not None:
            yield detours.candidate([(sc, d)])


def _multi_detour_candidates(
    detours: _Detours,
    tol: float,
    too_deep: Callable[[list[tuple[_DetourScan, float]]], bool] | None = None,
) -> Iterator[_Candidate]:
    """Detours on several legs, for short legs each too short to take the deficit.

    First, each leg's continuous detour branch with the largest gain first, set to its
    longest sample, until the rest fits the next leg's branch, which is solved.  Then the
    deficit spread over the legs in proportion to their branches' gains (all legs, then all
    but one, for each leg left out in turn, then :data:`LEAVE_TWO_OUT_RULE`'s all but two):
    other shapes for the obstacle check to choose from when the first meets an obstacle.

    ``too_deep(parts)``: True when the detours ``parts`` alone already meet the obstacles at
    least as deeply as the best stretch so far, so that no candidate holding them can be
    chosen; such a candidate is dropped before its remaining roots are solved.  Dropping
    never changes which candidates the caller's :data:`STAGE_LIMIT` keeps: this stage yields
    at most ``2 + legs`` candidates and the pairs' groups it tries (counted whether dropped
    or not) up to the limit, and drops only while that is within the limit."""
    current, deficit = detours.current, detours.deficit
    # Parallel waypoints only: at offset 0 they reproduce the leg, so every share of a
    # branch's gain is reached on it (a turned waypoint's branch starts above the leg).
    best: list[tuple[float, _DetourScan, int]] = []  # (gain, scan, its best sample)
    for i in range(len(current)):
        if i in detours.fixed:
            continue
        options = []
        for side in (1, -1):
            sc = detours.scan(i, side)
            n = sc.prefix
            j = int(np.argmax(sc.y[:n]))
            options.append((float(sc.y[j]) - current[i], sc, j))
        best.append(max(options, key=lambda t: t[0]))
    best.sort(key=lambda t: -t[0])
    if len(best) < 2 or sum(max(g, 0.0) for g, _, _ in best) < deficit - tol:
        return
    if too_deep is not None and 2 + len(best) > STAGE_LIMIT:
        too_deep = None
    rest = deficit
    parts: list[tuple[_DetourScan, float]] = []
    for gain, sc, j in best:
        if gain >= rest - tol:
            if too_deep is not None and parts and too_deep(parts):
                break
            d = detours.first_root(sc, current[sc.leg] + rest, tol, sc.prefix)
            if d is not None:
                yield detours.candidate([*parts, (sc, d)])
            break
        parts.append((sc, float(sc.d[j])))
        rest -= gain
    useful = [t for t in best if t[0] > tol]
    groups: list[tuple[int, ...]] = [(), *((k,) for k in range(len(useful)))]
    # LEAVE_TWO_OUT_RULE: the groups of all but two, while the stage stays within the limit
    # (counted in groups tried, which no drop changes).
    pairs_left = STAGE_LIMIT - (2 + len(best))
    if LEAVE_OUT_MAX >= 2:
        groups += [(j, k) for j in range(len(useful)) for k in range(j + 1, len(useful))]
    for left_out in groups:
        group = [t for k, t in enumerate(useful) if k not in left_out]
        total = sum(g for g, _, _ in group)
        if len(group) < 2 or total < deficit + tol:
            continue
        if len(left_out) == 2:
            if pairs_left <= 0:
                return
            pairs_left -= 1
        spread = []
        for gain, sc, _ in group:
            share = deficit * gain / total
            d = detours.first_root(sc, current[sc.leg] + share, tol, sc.prefix)
            if d is None:
                break
            spread.append((sc, d))
            if too_deep is not None and too_deep(spread):
                break
        else:
            yield detours.candidate(spread)


def _detour_anchor(leg: Any, family: str) -> Pose:
    """The pose a detour waypoint is offset from: the leg's midpoint (Dubins); for a clothoid
    leg the zero-curvature point nearest its middle (the middle of a straight or a joint
    between turns), so that the two CC legs through it at zero offset are the leg itself."""
    length = float(leg.length)
    s_mid = 0.5 * length
    if family == "clothoid":
        options = []
        offset = 0.0
        pieces = flatten(leg)
        for k, e in enumerate(pieces):
            if isinstance(e, Line) and e.length > 0.0:
                options.append(offset + 0.5 * e.length)
            end_curvature = float(e.curvature([e.length])[0])
            if 0 < k + 1 < len(pieces) and abs(end_curvature) <= ZERO_CURVATURE:
                options.append(offset + e.length)
            offset += e.length
        if options:
            s_mid = min(options, key=lambda s: abs(s - 0.5 * length))
    p = leg.poses([min(s_mid, length)])[0]
    return Pose(float(p[0]), float(p[1]), float(p[2]))


# --------------------------------------------------------------------------------------
# The stretch
# --------------------------------------------------------------------------------------


def _assemble(
    cand: _Candidate, legs: tuple[Any, ...], poses: tuple[Pose, ...]
) -> tuple[tuple[Any, ...], tuple[Pose, ...], list[Any]]:
    """New legs and poses of a candidate, and the legs it changed."""
    new_legs: list[Any] = []
    changed: list[Any] = []
    for i, leg in enumerate(legs):
        if i not in cand.legs:
            new_legs.append(leg)
        elif cand.how == "detour":
            new_legs.extend(cand.legs[i])
            changed.extend(cand.legs[i])
        else:
            new_legs.append(cand.legs[i])
            changed.append(cand.legs[i])
    new_poses = list(poses)
    for k, (leg, pose) in enumerate(sorted(cand.detour, key=lambda t: t[0])):
        new_poses.insert(leg + 1 + k, pose)
    return tuple(new_legs), tuple(new_poses), changed


def stretch_to_length(
    uav_id: str,
    poses: Sequence[Pose],
    legs: Sequence[Any],
    family: str,
    target_length: float,
    kappa_max: float,
    *,
    sharpness_max: float | None = None,
    obstacles: Sequence[Any] = (),
    safety_radius: float = 0.0,
    round_number: int = 1,
    fixed_legs: Sequence[int] = (),
    memo: StretchMemo | None = None,
) -> Stretch:
    """Make one UAV's path exactly ``target_length`` long (see the module docstring).

    Parameters
    ----------
    uav_id : str
        Recorded in an added detour waypoint.
    poses : sequence of Pose, length ``n + 1``
        The UAV's poses (scenario waypoints and any added ones).
    legs : sequence of Path, length ``n``
        Leg ``i`` from ``poses[i]`` to ``poses[i + 1]``: ``DubinsPath`` (Dubins family),
        ``CCPath`` (clothoid), ``PHQuintic`` (PH).  Legs of other types (e.g. a leg already
        holding a loop) are kept or replaced whole, never reshaped.
    family : {"dubins", "clothoid", "ph"}
    target_length : float
        At least the current length (to :data:`STRETCH_TOLERANCE`).
    kappa_max : float
        The UAV's curvature bound: radii stay ``>= 1 / kappa_max``.
    sharpness_max : float, optional
        Clothoid family only: the bound on ``|dkappa/ds|`` for loops and detour legs
        (default :func:`~planner.heuristics.legs.default_sharpness_max`).  Reshaped legs keep
        their own sharpness, which must be within it.
    obstacles : sequence of obstacles
        Stretches clear of their safety circles (inflated by ``safety_radius``) are preferred.
    safety_radius : float
        The UAV's safety radius, ``> 0`` when ``obstacles`` are given.
    round_number : int
        The cooperative loop's round, recorded in an added waypoint.
    fixed_legs : sequence of int
        Dubins and clothoid: legs no candidate may change (e.g. legs whose stretch met an
        obstacle in an earlier round).  Ignored for PH, whose speeds are changed together.
    memo : StretchMemo, optional
        Dubins family, and the Dubins guides of the PH family: measurements shared with the
        other stretches of one plan.  The result is the same with or without it; only
        repeated work is saved.

    Returns
    -------
    Stretch
        ``how="none"`` when the path already has the target length.  When no candidate
        reaches the target: ``exact=False`` and a reason, the legs unchanged, except PH,
        whose speeds' best attempt is returned (the chain nearest the target, or the
        unstretched legs when the target is certified out of reach of the speeds).

    Raises
    ------
    ValueError
        On bad input, in particular a target shorter than the current length.
    """
    poses_t, legs_t = _check_inputs(uav_id, poses, legs, family)
    target = positive_number("target_length", target_length)
    kappa_max = positive_number("kappa_max", kappa_max)
    if isinstance(round_number, bool) or not isinstance(round_number, int) or round_number < 1:
        raise ValueError(f"round_number must be an integer >= 1, got {round_number!r}")
    if memo is not None and not isinstance(memo, StretchMemo):
        raise ValueError(f"memo must be a StretchMemo or None, got {type(memo).__name__}")
    if family == "clothoid":
        from planner.heuristics.legs import default_sharpness_max

        sigma = (
            default_sharpness_max(kappa_max)
            if sharpness_max is None
            else positive_number("sharpness_max", sharpness_max)
        )
    elif sharpness_max is not None:
        raise ValueError(f"sharpness_max applies to the clothoid family only, not {family!r}")
    else:
        sigma = math.nan
    obstacles_t = tuple(obstacles)
    if obstacles_t:
        safety_radius = positive_number("safety_radius (with obstacles given)", safety_radius)
    elif not (isinstance(safety_radius, int | float) and safety_radius >= 0.0):
        raise ValueError(f"safety_radius must be a number >= 0, got {safety_radius!r}")

    current = [float(leg.length) for leg in legs_t]
    total = math.fsum(current)
    tol = SOLVE_TOLERANCE * target
    if target < total * (1.0 - STRETCH_TOLERANCE):
        raise ValueError(
            f"target_length {target!r} is shorter than the path of UAV {uav_id!r} "
            f"({total!r}); a path can only be stretched"
        )
    if abs(target - total) <= STRETCH_TOLERANCE * target:
        return Stretch(
            Chain(legs_t),
            legs_t,
            poses_t,
            target,
            True,
            "none",
            (),
            "already at the target length",
        )
    if family == "ph":
        return _stretch_ph(
            uav_id,
            poses_t,
            legs_t,
            target,
            kappa_max,
            obstacles_t,
            safety_radius,
            round_number,
            memo,
        )

    _check_bounds(legs_t, family, kappa_max, sigma)
    cap = MAX_RADIUS_FACTOR * target
    knobs: list[_Knob] = []
    fixed = frozenset(fixed_legs)
    if any(
        isinstance(i, bool) or not isinstance(i, int) or not 0 <= i < len(legs_t) for i in fixed
    ):
        raise ValueError(
            f"fixed_legs must be leg indices in [0, {len(legs_t)}), got {sorted(fixed_legs)!r}"
        )
    for i, leg in enumerate(legs_t):
        if i in fixed:
            continue
        if family == "dubins":
            knobs += _dubins_knobs(i, leg, 1.0 / kappa_max, cap, memo)
        else:
            knobs += _clothoid_knobs(i, leg, kappa_max, cap)
    deficit = target - total
    maker = _LoopMaker(family, kappa_max, sigma)
    reaches: dict[int, tuple[float, float, float]] = {}

    def _reach(kn: _Knob) -> tuple[float, float, float]:
        if kn.reach is None:
            return (math.inf, math.inf, math.inf)
        if id(kn) not in reaches:
            reaches[id(kn)] = kn.reach()
        return reaches[id(kn)]

    obs = _Obstacles.of(obstacles_t, safety_radius)

    def free(stage: Iterator[_Candidate]) -> Iterator[_Candidate]:
        return islice((c for c in stage if not (c.legs.keys() & fixed)), STAGE_LIMIT)

    def candidates() -> Iterator[_Candidate]:
        # Knobs keeping the word first: an any-word knob coincides with its leg's word knob
        # until the word ends, so it is only scanned (at ~5x the cost for clothoids) when
        # no word-keeping knob suffices.  Scans up to the deficit serve the greedy split too.
        # A knob whose reach bound is below its need is not scanned: it would yield no
        # single candidate, and the greedy split scans it only if it could matter.
        entries: list[_Scan | _Knob] = []
        for tier in (False, True):
            tier_knobs = [kn for kn in knobs if (kn.name in _ANY_WORD) == tier]
            _fill_rows(_grid_rows(tier_knobs))
            tier_scans = []
            for kn in tier_knobs:
                need = current[kn.leg] + deficit
                if _reach(kn)[0] < need - tol:
                    entries.append(kn)
                    continue
                tier_scans.append(_scan(kn, need, -math.inf))
                entries.append(tier_scans[-1])
            yield from free(_knob_candidates(tier_scans, current, deficit, tol))
        yield from free(_joint_candidates(knobs, current, deficit, tol, _reach))
        yield from free(
            _greedy_candidates(_greedy_scans(entries, current, deficit, tol, _reach), deficit, tol)
        )
        loops = _loop_candidates(legs_t, poses_t, maker, knobs, current, deficit, tol)
        yield from free(loops)
        shared = memo if family == "dubins" else None
        detours = _Detours(
            legs_t, poses_t, family, kappa_max, sigma, current, deficit, fixed, shared
        )
        detours_made.append(detours)
        yield from free(_detour_candidates(detours, tol))
        yield from free(_multi_detour_candidates(detours, tol, too_deep))

    best: tuple[float, Any] | None = None
    leg_depths: dict[int, tuple[Any, float]] = (
        {} if memo is None or family != "dubins" else memo.depths(obs)
    )

    def too_deep(parts: list[tuple[_DetourScan, float]]) -> bool:
        # The candidate's depth sums these parts' legs' depths and others' (none negative),
        # in another order: PRUNE_MARGIN covers the rounding of the two sums.
        if best is None:
            return False
        total = 0.0
        for sc, d in parts:
            for leg in detours_made[0].part(sc, d):
                total += obs.depth((leg,), memo=leg_depths)
        return total >= best[0] * (1.0 + PRUNE_MARGIN)

    detours_made: list[_Detours] = []
    tried = 0
    for cand in candidates():
        new_legs, new_poses, changed = _assemble(cand, legs_t, poses_t)
        path = Chain(new_legs)
        if abs(path.length - target) > STRETCH_TOLERANCE * target:
            continue  # a root that rebuilding did not reproduce; never expected
        tried += 1
        depth = obs.depth(changed, math.inf if best is None else best[0], leg_depths)
        result = (cand, new_legs, new_poses, path)
        if depth == 0.0:
            return _result(result, uav_id, target, round_number, "")
        if best is None or depth < best[0]:
            best = (depth, result)
    if best is not None:
        note = (
            f"every one of the {tried} stretches measured meets an obstacle's safety circle; "
            f"this one least (total depth {best[0]:.6g})"
        )
        return _result(best[1], uav_id, target, round_number, note)
    return Stretch(
        Chain(legs_t),
        legs_t,
        poses_t,
        target,
        False,
        "none",
        (),
        _failure(family, target, total, maker),
    )


def smallest_loop_gain(family: str, kappa_max: float, sharpness_max: float | None = None) -> float:
    """The least length a loop of one full turn adds to a path of ``family`` (its net:
    the loop's length less the straight it replaces, :class:`_LoopMaker`).

    Dubins: the circle at the minimum radius, ``2 pi / kappa_max``.  Clothoid: the CC turn of
    a full turn at the bounds (``sharpness_max`` default ``kappa_max**2``).  PH: the loop of
    the Dubins guide at the first guide ratio of :data:`PH_GUIDE_RULE`, which its PH pieces
    follow.
    """
    from planner.heuristics.legs import PH_FOLLOW_RATIOS, default_sharpness_max

    check_family(family)
    kappa = positive_number("kappa_max", kappa_max)
    if family == "ph":
        return _LoopMaker("dubins", PH_FOLLOW_RATIOS[0] * kappa, math.nan).net_min(1)
    if family == "dubins":
        return _LoopMaker("dubins", kappa, math.nan).net_min(1)
    sigma = default_sharpness_max(kappa) if sharpness_max is None else sharpness_max
    return _LoopMaker("clothoid", kappa, positive_number("sharpness_max", sigma)).net_min(1)


def _failure(family: str, target: float, total: float, maker: Any) -> str:
    what = "radii" if family == "dubins" else "turn curvature"
    return (
        f"no {family} stretch reaches {target:.12g} from {total:.12g} (deficit "
        f"{target - total:.6g}): no leg's {what} reach it before its word ends, the smallest "
        f"loop adds {maker.net_min(1):.6g}, and no detour waypoint gives the length.  Paths of "
        "bounded curvature through tight turns may have no length in between without a loop"
    )


def _check_bounds(legs: tuple[Any, ...], family: str, kappa_max: float, sigma: float) -> None:
    slack = 1.0 + BOUND_TOLERANCE
    for i, leg in enumerate(legs):
        if family == "dubins" and isinstance(leg, dubins.DubinsPath):
            if min(leg.radii) * kappa_max * slack < 1.0:
                raise ValueError(
                    f"legs[{i}] has radius {min(leg.radii)!r}, below 1/kappa_max = "
                    f"{1.0 / kappa_max!r}"
                )
        if family == "clothoid" and isinstance(leg, clothoid.CCPath):
            if leg.kappa_max > kappa_max * slack or leg.sharpness_max > sigma * slack:
                raise ValueError(
                    f"legs[{i}] is built for kappa {leg.kappa_max!r} and sharpness "
                    f"{leg.sharpness_max!r}, beyond kappa_max {kappa_max!r} / sharpness_max "
                    f"{sigma!r}"
                )


def _result(
    result: tuple[Any, ...], uav_id: str, target: float, round_number: int, note: str
) -> Stretch:
    cand, new_legs, new_poses, path = result
    added = tuple(
        AddedWaypoint(
            uav_id,
            pose,
            leg + 1 + k,
            "length",
            round_number,
            f"stretch to {target:.12g}: {cand.description}",
        )
        for k, (leg, pose) in enumerate(sorted(cand.detour, key=lambda t: t[0]))
    )
    exact = abs(path.length - target) <= STRETCH_TOLERANCE * target
    reason = cand.description + (f"; {note}" if note else "")
    return Stretch(path, new_legs, new_poses, target, exact, cand.how, added, reason)


def _stretch_ph(
    uav_id: str,
    poses: tuple[Pose, ...],
    legs: tuple[Any, ...],
    target: float,
    kappa_max: float,
    obstacles: tuple[Any, ...],
    safety_radius: float,
    round_number: int,
    memo: StretchMemo | None = None,
) -> Stretch:
    from planner.curves import ph
    from planner.heuristics import ph_chain

    for i, leg in enumerate(legs):
        if not isinstance(leg, ph.PHQuintic):
            raise ValueError(
                f"legs[{i}] of a PH path must be a PHQuintic, got {type(leg).__name__}"
            )
    # The PHChain of the legs as given (what ph_chain's own constructor computes).
    gaps = [
        abs(float(a.curvature([a.length])[0]) - float(b.curvature([0.0])[0]))
        for a, b in zip(legs[:-1], legs[1:], strict=True)
    ]
    chain = ph_chain.PHChain(
        poses=poses,
        speeds=tuple((float(a), float(b)) for a, b in (c.speeds for c in legs)),
        path=Chain(legs),
        max_curvature_ratio=max(c.max_curvature for c in legs) / kappa_max,
        joint_curvature_gap=max(gaps, default=0.0),
        cleared=True,
        reason="",
    )
    # A stretch the ceilings prove out of reach skips the reach: its attempt is then the
    # unstretched path, whose reason quotes the certified bound (the guide follows, and the
    # cooperative loop's detour waypoint after it).
    out = ph_chain.stretch_by_speeds(
        chain, target, kappa_max, obstacles, safety_radius, best_attempt=False
    )
    new_legs = tuple(out.path.segments)
    # Exact only when also flyable and clear: a stretch of the right length that is not is
    # no stretch.
    exact = abs(out.path.length - target) <= STRETCH_TOLERANCE * target and bool(out.ok)
    by_speeds = Stretch(
        out.path, new_legs, tuple(out.poses), target, exact, "speeds", (), out.reason
    )
    if exact and out.ok:
        return by_speeds
    guided = _stretch_ph_by_guide(
        uav_id, poses, legs, target, kappa_max, obstacles, safety_radius, round_number, memo
    )
    if guided.exact:
        return guided
    return replace(by_speeds, reason=f"{by_speeds.reason}; {guided.reason}")


def _stretch_ph_by_guide(
    uav_id: str,
    poses: tuple[Pose, ...],
    legs: tuple[Any, ...],
    target: float,
    kappa_max: float,
    obstacles: tuple[Any, ...],
    safety_radius: float,
    round_number: int,
    memo: StretchMemo | None = None,
) -> Stretch:
    """:data:`PH_GUIDE_RULE`: the Dubins guide stretched, then followed by PH quintics.
    ``memo``: the plan's, else one for this call (the secant steps stretch the same guide
    legs again, to nearby targets)."""
    from planner.heuristics.legs import PH_FOLLOW_RATIOS

    shared = StretchMemo() if memo is None else memo
    reasons = []
    for ratio in PH_FOLLOW_RATIOS[:GUIDE_RATIOS]:
        st = _guided(
            uav_id,
            poses,
            legs,
            target,
            kappa_max,
            obstacles,
            safety_radius,
            round_number,
            ratio,
            shared,
        )
        if st.exact:
            return st
        reasons.append(f"at {ratio:g} kappa_max: {st.reason}")
    return replace(st, reason="; ".join(reasons))


def _guided(
    uav_id: str,
    poses: tuple[Pose, ...],
    legs: tuple[Any, ...],
    target: float,
    kappa_max: float,
    obstacles: tuple[Any, ...],
    safety_radius: float,
    round_number: int,
    ratio: float,
    memo: StretchMemo | None = None,
) -> Stretch:
    """One attempt of :data:`PH_GUIDE_RULE` with the guide at ``ratio * kappa_max``: legs the
    guide's stretch leaves as they are keep their PH quintic (``legs``)."""
    from planner.heuristics import conflicts
    from planner.heuristics.legs import ph_following

    r_guide = 1.0 / (ratio * kappa_max)
    guide_legs = tuple(
        dubins.shortest(a, b, r_guide) for a, b in zip(poses[:-1], poses[1:], strict=True)
    )
    # A guide leg that loops where the PH leg does not (poses close on a tighter arc, e.g.
    # the joints of PH pieces that follow an earlier guide) would be stretched by its loop:
    # such legs keep their PH quintic and their guide is not changed.
    looped = [
        i
        for i, (g, leg) in enumerate(zip(guide_legs, legs, strict=True))
        if g.length > float(leg.length) + math.pi * r_guide
    ]
    # The guide stands in for the PH legs: its target carries their length difference.
    guide_target = (
        target
        + math.fsum(g.length for g in guide_legs)
        - math.fsum(float(leg.length) for leg in legs)
    )
    why = "no Dubins guide stretch"
    for _ in range(GUIDE_ITERATIONS):
        guide = stretch_to_length(
            uav_id,
            poses,
            guide_legs,
            "dubins",
            max(guide_target, math.fsum(leg.length for leg in guide_legs)),
            ratio * kappa_max,
            obstacles=obstacles,
            safety_radius=safety_radius,
            round_number=round_number,
            fixed_legs=looped,
            memo=memo,
        )
        if not guide.exact:
            return replace(guide, how="guide", exact=False, reason=f"guide: {guide.reason}")
        new_legs: list[Any] = []
        new_poses: list[Pose] = [poses[0]]
        for leg, a, b in zip(guide.legs, guide.poses[:-1], guide.poses[1:], strict=True):
            kept = next((i for i, g in enumerate(guide_legs) if g is leg), None)
            if kept is not None:
                # Untouched by the stretch: the UAV's own PH leg, not the guide's shape.
                new_legs.append(legs[kept])
                new_poses.append(b)
                continue
            follow = ph_following(leg, kappa_max, a, b)
            if not follow.flyable:
                why = "a PH piece along the guide exceeds kappa_max"
                return replace(guide, how="guide", exact=False, reason=f"guide: {why}")
            new_legs.extend(follow.paths)
            new_poses.extend(follow.poses[1:])
        path = Chain(new_legs)
        length = float(path.length)
        if abs(length - target) <= GUIDE_TOLERANCE * target:
            hits = conflicts.obstacle_hits(path, obstacles, safety_radius) if obstacles else ()
            if memo is not None and obstacles:
                # The cooperative loop's re-check (step (vi)) asks for them again.
                memo.keep_hits(path, obstacles, safety_radius, hits)
            added = tuple(replace(w, index=new_poses.index(w.pose)) for w in guide.added)
            note = f"PH quintics along a Dubins guide stretched by {guide.how} ({guide.reason})"
            if hits:
                note += f"; meets obstacles {sorted({h.obstacle_index for h in hits})}"
            return Stretch(
                path, tuple(new_legs), tuple(new_poses), target, True, "guide", added, note
            )
        # The PH pieces follow the guide to within a fraction of a percent, with a ratio of
        # lengths nearly constant in the guide's target: a secant step in the target.
        why = f"the guide's PH length {length:.12g} missed {target:.12g}"
        guide_target += target - length
    return Stretch(Chain(list(legs)), legs, poses, target, False, "guide", (), why)


# --------------------------------------------------------------------------------------
# PH: curvature-continuous detour waypoint (cooperative.PH_G2_DETOUR_RULE)
# --------------------------------------------------------------------------------------

#: The guide of a G2 detour runs at this share of ``kappa_max``: the PH quintic that matches
#: a guide piece's end poses and end curvatures bends a little more than the piece between
#: its ends (a quarter turn of an arc: ~0.1%; a clothoid of a turn: up to ~3%), so the
#: follower stays within ``kappa_max`` with this margin (checked exactly all the same).
G2_GUIDE_RATIO = 0.95
#: A guide piece (line, arc, clothoid) is followed by one PH quintic per at most this much
#: turning (radians): the G2 Hermite data of a quarter turn has a solution near the piece
#: on the least-rotation branch, a half turn's Newton may leave it.
G2_PIECE_TURN = 0.5 * math.pi
#: The G2 Hermite Newton stops when both end curvatures match to this times ``kappa_max``:
#: a thousand times below the loop's :data:`~planner.heuristics.cooperative.PH_JOINT_RTOL`
#: (the joints of the follower then jump by at most twice this).
G2_HERMITE_RTOL = 1e-12
#: At most this many Newton steps (converged pieces take 3-6), each changing a log speed by
#: at most G2_HERMITE_STEP; a log speed more than G2_HERMITE_SPAN from the start (the
#: piece's length) is given up (a near-cusp, not the piece's shape).
G2_HERMITE_ITERATIONS = 40
#: A guide primitive shorter than this times ``1 / kappa_max`` is not followed on its own
#: but spanned by the next part (the last one: by the previous): a sliver's headings differ
#: by rounding over its length, so its "end curvatures" are noise.
G2_TINY_PIECE = 1e-3
#: The G2 Hermite Newton's largest step in a log speed (a factor e**0.5): a full step from
#: the piece's length may jump to another Hermite branch's basin.
G2_HERMITE_STEP = 0.5
#: The G2 Hermite Newton gives up beyond this many e-folds of a speed from the piece's
#: length (speeds e**6 ~ 400 times the piece: a near-cusp, not the piece's shape).
G2_HERMITE_SPAN = 6.0
#: Where along a leg (fraction of its length) the detour's offset starts: the middle, then
#: the chapter's 0.3 and 0.7 (as DETOUR_RULE).
G2_DETOUR_ANCHORS = (0.5, 0.3, 0.7)
#: The detour waypoint's heading relative to the path's there, in eighths of a turn toward
#: the side of the offset (negative: away from it): kept first, then the quarter turns
#: (a waypoint on the flank of a lobe), the eighth turns and the three-eighth turns.
G2_DETOUR_TURNS = tuple(k * 0.25 * math.pi for k in (0, 2, -2, 1, -1, 3, -3))
#: The offsets screened: 0 (the point on the path), then G2_DETOUR_FIRST times the leg's
#: scale (its chord, at least 1 / kappa_max), growing by G2_DETOUR_GROWTH, G2_DETOUR_STEPS
#: of them (to ~10 scales out, beyond any field of the chapter's size).  The shortest CC
#: legs through the waypoint change word often (a loop comes and goes), so a continuous
#: stretch of lengths may begin or end between two offsets (two_uav_polygons' UAV2: 50.25
#: lies at 8.2, 0.2 into a stretch that begins at 7.99 between the offsets 7.5 and 8.3):
#: the word changes are located (G2_BOUNDARY_BISECTIONS) rather than the grid refined.
G2_DETOUR_FIRST = 0.02
G2_DETOUR_GROWTH = 1.1
G2_DETOUR_STEPS = 66
#: The screen is on the CC guides' lengths (closed form, batched); a bracket is then solved
#: on the followers' lengths, which differ from the guides' by a nearly constant ratio (the
#: base path's, applied to the target), widened by at most this many grid steps on either
#: side (same words) when the followers do not bracket the target where the guides do.
G2_BRACKET_WIDEN = 3
#: The curvature bound of the guides' turns and their sharpness (times the squared bound):
#: sharp clothoids, so the CC legs are near Dubins legs (which leave fewer gaps of length
#: between a bend and a loop), yet each followed by one PH quintic per quarter turn.
G2_GUIDE_SHARPNESS = 16.0
#: A bracket is passed over without a solve when the detour's quintics at both its ends
#: have a sample (G2_SCREEN_SAMPLES per quintic) more than this share of the safety radius
#: inside an obstacle's inflated circle: a heuristic (the root between would cut it too
#: unless the detour swings clear within the bracket), sparing the solves of detours into
#: an obstacle (two_uav_polygons' UAV2 at 60: seven of eight roots cut one).  Accepted
#: roots are checked exactly all the same.
G2_SCREEN_DEPTH = 0.1
G2_SCREEN_SAMPLES = 17
_G2_SCREEN_T = np.linspace(0.0, 1.0, G2_SCREEN_SAMPLES)
#: brentq's offset tolerance relative to the leg's scale: the length is Lipschitz in the
#: offset with a constant of order 2, so this is far below STRETCH_TOLERANCE of the length.
G2_ROOT_XTOL = 1e-13


def _g2_quintic(
    a: Pose, b: Pose, k0: float, k1: float, length: float, turn: float, kappa_max: float
) -> Any | None:
    """The PH quintic from ``a`` to ``b`` whose end curvatures are ``k0`` and ``k1`` (G2
    Hermite data), by Newton on the log end speeds from ``(length, length)``; None when
    Newton does not converge (see :data:`G2_HERMITE_RTOL`).

    The branch is the guide piece's: ``w2`` along ``exp(i (a.heading + turn) / 2)`` (the
    preimage turns by half the tangent's ``turn``, the piece's own turning), the Hermite root
    on the side of ``w0 + w2`` (the straight preimage of a piece without turning), followed
    as the speeds change.  ``kappa(0) = 4 Im(conj(u0) w1) / |d0|**1.5`` and ``kappa(1) =
    -4 Im(conj(u2) w1) / |d1|**1.5`` with ``w0 = sqrt|d0| u0``, ``w2 = sqrt|d1| u2`` and
    ``w1`` the Hermite root (:func:`planner.curves.ph.quintic_hermite_solutions`); the
    Jacobian in closed form."""
    from planner.curves import ph

    u0 = complex(math.cos(0.5 * a.heading), math.sin(0.5 * a.heading))
    u2 = complex(math.cos(0.5 * (a.heading + turn)), math.sin(0.5 * (a.heading + turn)))
    ref = u0 + u2
    c0, c2 = u0.conjugate(), u2.conjugate()
    p0 = complex(a.x, a.y)
    dp = complex(b.x, b.y) - p0
    e0, e1 = u0 * u0, u2 * u2
    x_start = math.log(length)
    x0 = x1 = x_start
    for _ in range(G2_HERMITE_ITERATIONS):
        sa, sb = math.exp(0.5 * x0), math.exp(0.5 * x1)
        aa, bb = sa * sa, sb * sb
        w0, w2 = sa * u0, sb * u2
        root = (120.0 * dp - 15.0 * (aa * e0 + bb * e1) + 10.0 * w0 * w2) ** 0.5
        rel = root * ref.conjugate()
        if rel.real < 0.0 or (rel.real == 0.0 and rel.imag < 0.0):
            root = -root
        w1 = -0.75 * (w0 + w2) + 0.25 * root
        na, nb = aa * sa, bb * sb
        k0v = 4.0 * (c0 * w1).imag / na
        k1v = -4.0 * (c2 * w1).imag / nb
        r0, r1 = (k0v - k0) / kappa_max, (k1v - k1) / kappa_max
        if abs(r0) <= G2_HERMITE_RTOL and abs(r1) <= G2_HERMITE_RTOL:
            return ph.PHQuintic(w0, w1, w2, p0)
        if root == 0.0:
            return None
        p = 5.0 * w0 * w2
        g10 = -0.375 * w0 + (-15.0 * aa * e0 + p) / (8.0 * root)
        g11 = -0.375 * w2 + (-15.0 * bb * e1 + p) / (8.0 * root)
        j00 = 4.0 * (c0 * g10).imag / na - 1.5 * k0v
        j01 = 4.0 * (c0 * g11).imag / na
        j10 = -4.0 * (c2 * g10).imag / nb
        j11 = -4.0 * (c2 * g11).imag / nb - 1.5 * k1v
        det = (j00 * j11 - j01 * j10) / kappa_max
        if not math.isfinite(det) or det == 0.0:
            return None
        d0 = -(j11 * r0 - j01 * r1) / det
        d1 = -(j00 * r1 - j10 * r0) / det
        big = max(abs(d0), abs(d1))
        if big > G2_HERMITE_STEP:
            d0, d1 = d0 * G2_HERMITE_STEP / big, d1 * G2_HERMITE_STEP / big
        x0, x1 = x0 + d0, x1 + d1
        if max(abs(x0 - x_start), abs(x1 - x_start)) > G2_HERMITE_SPAN:
            return None
    return None


def _primitive_knots(prim: Any, total: float) -> tuple[list[float], list[Pose], list[float]]:
    """Arc lengths, poses and curvatures of a guide primitive cut into parts of at most
    :data:`G2_PIECE_TURN` turning (lines and arcs in closed form, others by their own
    ``poses`` and ``curvature``)."""
    if isinstance(prim, Line):
        st = prim.start
        c, sn = math.cos(st.heading), math.sin(st.heading)
        return (
            [0.0, total],
            [st, Pose(st.x + total * c, st.y + total * sn, st.heading)],
            [
                0.0,
                0.0,
            ],
        )
    if isinstance(prim, Arc):
        k = float(prim.curvature_value)
        parts = max(1, math.ceil(abs(k) * total / G2_PIECE_TURN))
        st = prim.start
        s = [total * j / parts for j in range(parts + 1)]
        poses = [st]
        for sj in s[1:]:
            h = st.heading + k * sj
            poses.append(
                Pose(
                    st.x + (math.sin(h) - math.sin(st.heading)) / k,
                    st.y - (math.cos(h) - math.cos(st.heading)) / k,
                    h,
                )
            )
        return s, poses, [k] * (parts + 1)
    end_k = np.asarray(prim.curvature([0.0, total]), dtype=float)
    parts = max(1, math.ceil(float(np.max(np.abs(end_k))) * total / G2_PIECE_TURN))
    sa = np.linspace(0.0, total, parts + 1)
    rows = np.asarray(prim.poses(sa), dtype=float)
    kappa = np.asarray(prim.curvature(sa), dtype=float)
    return sa.tolist(), [Pose(*r) for r in rows.tolist()], kappa.tolist()


def ph_g2_follower(
    guide: Any, kappa_max: float, ends: tuple[Pose, Pose] | None = None
) -> tuple[tuple[Any, ...], tuple[Pose, ...]]:
    """PH quintics along a curvature-continuous guide, curvature-continuous themselves.

    Every primitive of ``guide`` (line, arc, clothoid of a continuous-curvature path) is cut
    into parts of at most :data:`G2_PIECE_TURN` turning, and each part is followed by the PH
    quintic with its end poses and end curvatures (:func:`_g2_quintic`).  One curvature is
    used at each joint for both quintics, so the joints jump by at most
    ``2 * G2_HERMITE_RTOL * kappa_max`` (rounding of a joint the guide itself jumps at is
    carried over).

    Parameters
    ----------
    guide : Path
        A curvature-continuous path (e.g. a :class:`~planner.curves.clothoid.CCPath`).
    kappa_max : float
        The UAV's curvature bound (the scale of the Newton tolerance; the quintics' curvature
        is not bounded here: the caller checks it).
    ends : (Pose, Pose), optional
        The guide's end poses as the caller holds them (the guide's own evaluation of its
        ends may differ by rounding): the first and last quintics join these.

    Returns
    -------
    (curves, poses)
        ``curves``: the PH quintics; ``poses``: their ``len(curves) + 1`` end poses.

    Raises
    ------
    ValueError
        When a part has no converged G2 Hermite quintic (the message names it).
    """
    kappa_max = positive_number("kappa_max", kappa_max)
    # (pose, curvature, arc length and turning from the previous knot)
    knots: list[tuple[Pose, float, float, float]] = []
    # The length and turning of tiny primitives passed over since the last knot.
    carry = carry_turn = 0.0
    prims = flatten(guide)
    for n_prim, prim in enumerate(prims):
        total = float(prim.length)
        if total <= G2_TINY_PIECE / kappa_max and knots:
            # A sliver (a line of a CC word just born, a clothoid's last rounding): its
            # quintic's end curvatures would be the rounding of its headings over its
            # length; the next part spans it, turning by its turning too (curvature linear
            # in arc length).
            carry += total
            if not isinstance(prim, Line):
                ends_k = np.asarray(prim.curvature([0.0, total]), dtype=float)
                carry_turn += 0.5 * float(ends_k[0] + ends_k[1]) * total
            if n_prim == len(prims) - 1:
                pose, kappa, ds, turn = knots.pop()
                end = np.asarray(prim.poses([total])[0], dtype=float)
                knots.append((Pose(*end), kappa, ds + carry, turn + carry_turn))
            continue
        s, poses, kappa = _primitive_knots(prim, total)
        if not knots:
            knots.append((poses[0], kappa[0], 0.0, 0.0))
        for j in range(1, len(s)):
            # Curvature linear in arc length (line, arc, clothoid): the part's turning.
            ds = s[j] - s[j - 1]
            turn = 0.5 * (kappa[j - 1] + kappa[j]) * ds
            knots.append((poses[j], kappa[j], ds + carry, turn + carry_turn))
            carry = carry_turn = 0.0
    if len(knots) < 2:
        raise ValueError("guide must have a positive length")
    if ends is not None:
        knots[0] = (ends[0], *knots[0][1:])
        knots[-1] = (ends[1], *knots[-1][1:])
    curves = []
    for k, ((a, ka, _, _), (b, kb, ds, turn)) in enumerate(zip(knots[:-1], knots[1:], strict=True)):
        c = _g2_quintic(a, b, ka, kb, ds, turn, kappa_max)
        if c is None:
            raise ValueError(
                f"guide part {k} (length {ds:.6g}, curvatures {ka:.6g} -> {kb:.6g}) has no "
                "converged curvature-continuous PH quintic"
            )
        curves.append(c)
    return tuple(curves), tuple(k[0] for k in knots)


@dataclass(frozen=True)
class _G2Leg:
    """One leg's G2 follower of its guide: the quintics, their end poses, their length."""

    curves: tuple[Any, ...]
    poses: tuple[Pose, ...]
    length: float
    guide_length: float


class _G2Detour:
    """The G2 detour family of one PH path (:data:`cooperative.PH_G2_DETOUR_RULE`): every leg
    is the :func:`ph_g2_follower` of the shortest CC path between its poses (at
    :data:`G2_GUIDE_RATIO` of ``kappa_max``, sharpness :data:`G2_GUIDE_SHARPNESS` times its
    square), one leg through a waypoint offset sideways."""

    def __init__(
        self,
        poses: tuple[Pose, ...],
        legs: tuple[Any, ...],
        kappa_max: float,
        obstacles: Sequence[Any],
        safety_radius: float,
    ) -> None:
        self.poses = poses
        self.legs = legs
        self.kappa_max = kappa_max
        self.kg = G2_GUIDE_RATIO * kappa_max
        self.sigma = G2_GUIDE_SHARPNESS * self.kg * self.kg
        # The screen's turns (cc_word_path builds the same from the same limits).
        self.geometry = clothoid.CCTurnGeometry.from_limits(self.kg, self.sigma)
        self.obstacles = tuple(obstacles)
        self.radius = safety_radius
        self._base: dict[int, _G2Leg | None] = {}
        self._bad: dict[int, bool] = {}
        self._circles = [
            (float(c.center[0]), float(c.center[1]), float(c.radius))
            for c in (o.safety_circle for o in self.obstacles)
        ]

    def follow(self, a: Pose, b: Pose) -> _G2Leg | None:
        try:
            guide = clothoid.cc_word_path(a, b, None, self.kg, self.sigma)
            curves, poses = ph_g2_follower(guide, self.kappa_max, (a, b))
        except ValueError:
            return None
        length = math.fsum(float(c.length) for c in curves)
        return _G2Leg(curves, poses, length, float(guide.length))

    def base(self, i: int) -> _G2Leg | None:
        if i not in self._base:
            self._base[i] = self.follow(self.poses[i], self.poses[i + 1])
        return self._base[i]

    def bad_base(self, j: int) -> bool:
        """Leg ``j``'s base follower exceeds ``kappa_max`` or meets an obstacle (the checks
        of :func:`_g2_accept`, on that leg alone)."""
        from planner.heuristics import conflicts

        if j not in self._bad:
            curves = self.base(j).curves  # type: ignore[union-attr]
            peak = max(float(c.max_curvature) for c in curves)
            self._bad[j] = peak > self.kappa_max * (1.0 + G2_FLYABLE_RTOL) or bool(
                self.obstacles
                and conflicts.meets_obstacle(Chain(list(curves)), self.obstacles, self.radius)
            )
        return self._bad[j]

    def cuts(self, split: tuple[_G2Leg, _G2Leg]) -> bool:
        """:data:`G2_SCREEN_DEPTH`: a sample of the detour's quintics is deeper than that
        inside an obstacle's inflated circle."""
        if not self._circles:
            return False
        pts = np.concatenate([c.point(_G2_SCREEN_T) for part in split for c in part.curves])
        for cx, cy, rho in self._circles:
            limit = rho + self.radius - G2_SCREEN_DEPTH * self.radius
            if np.min(np.hypot(pts[:, 0] - cx, pts[:, 1] - cy)) < limit:
                return True
        return False

    def inside(self, x: float, y: float) -> bool:
        r = self.radius
        return any(math.hypot(x - cx, y - cy) < rho + r for cx, cy, rho in self._circles)

    def chain(self, i: int, split: tuple[_G2Leg, _G2Leg] | None) -> tuple[list[Any], list[Pose]]:
        """All legs' quintics and poses, leg ``i`` replaced by ``split`` (None: its base)."""
        curves: list[Any] = []
        poses: list[Pose] = [self.poses[0]]
        for j in range(len(self.legs)):
            parts = split if (j == i and split is not None) else (self.base(j),)
            for part in parts:
                if part is None:
                    raise ValueError(f"leg {j} has no G2 follower (checked by the caller)")
                curves.extend(part.curves)
                poses.extend(part.poses[1:])
        return curves, poses


def _g2_joint_gap(curves: Sequence[Any]) -> float:
    """The largest curvature jump between consecutive quintics: the verifier's arithmetic
    (:func:`planner.safety.joint_curvatures`), 0.0 for one quintic."""
    from planner.safety import joint_curvatures

    return max((abs(kb - ka) for ka, kb in joint_curvatures(list(curves))), default=0.0)


def ph_g2_detour(
    uav_id: str,
    poses: Sequence[Pose],
    legs: Sequence[Any],
    target_length: float,
    kappa_max: float,
    *,
    obstacles: Sequence[Any] = (),
    safety_radius: float = 0.0,
    round_number: int = 1,
) -> Stretch:
    """A curvature-continuous PH path through ``poses`` and one detour waypoint, exactly
    ``target_length`` long (:data:`planner.heuristics.cooperative.PH_G2_DETOUR_RULE`).

    Every leg becomes the :func:`ph_g2_follower` of the shortest CC path between its poses
    (peak curvature :data:`G2_GUIDE_RATIO` ``* kappa_max``, sharpness
    :data:`G2_GUIDE_SHARPNESS` times its square); one leg (longest first) is split by a
    waypoint offset ``d`` sideways from a point of the current leg
    (:data:`G2_DETOUR_ANCHORS`; left, then right) with the path's heading there, turned by
    :data:`G2_DETOUR_TURNS`.  The offsets (:data:`G2_DETOUR_FIRST`,
    :data:`G2_DETOUR_GROWTH`, :data:`G2_DETOUR_STEPS`; 0 first) are screened on the guides'
    closed-form lengths: a bracket is a pair of neighbouring offsets of the same CC words
    whose guide lengths straddle the target (scaled by the base path's ratio of follower to
    guide length), or, where the words change between two offsets, the change located by
    :data:`G2_BOUNDARY_BISECTIONS` bisections and the near side of it paired with the
    neighbour of its word when they straddle the target (a continuous stretch of lengths
    that begins between two grid offsets).  In each bracket the followers' total length is
    solved for the target by ``brentq`` on the offset (a grid bracket widened by up to
    :data:`G2_BRACKET_WIDEN` steps when the followers do not straddle the target where the
    guides do).  A root is kept when its length is exact (:data:`STRETCH_TOLERANCE`), the
    path is within ``kappa_max`` (exact peaks), curvature-continuous
    (:data:`G2_JOINT_RTOL`, from the quintics' preimages) and clear of the obstacles'
    inflated circles; otherwise the next bracket is tried.  The other legs stay their base
    followers, so where one of those is beyond ``kappa_max`` or meets an obstacle only the
    leg it is (one) or no leg (two or more) is searched: no other root could be kept.

    Reach: on a leg whose detour keeps one CC word (a straight or gently curved leg, the
    heading kept), every length from the followers' length at offset 0 up to that at
    ``G2_DETOUR_FIRST * G2_DETOUR_GROWTH**(G2_DETOUR_STEPS - 1)`` (~10 scales of the leg,
    several times the leg's length); where the word changes (a tight leg), the lengths on
    the continuous stretches between the changes.

    Parameters
    ----------
    uav_id : str
    poses : sequence of Pose, length ``n + 1``
    legs : sequence of Path, length ``n``
        The current legs (any paths: they give the detours' anchors and the length the
        target must not be below).
    target_length : float
    kappa_max : float
    obstacles : sequence of obstacles
    safety_radius : float
    round_number : int
        Recorded in the added waypoint.

    Returns
    -------
    Stretch
        ``how="detour"``, the waypoint in ``added``, ``poses`` with every follower joint;
        ``exact=False`` with the legs unchanged and the reason when no candidate works (the
        target is reported, never clamped).

    Raises
    ------
    ValueError
        On bad input, in particular a target below the current length.
    """
    poses_t, legs_t = _check_inputs(uav_id, poses, legs, "ph")
    target = positive_number("target_length", target_length)
    kappa_max = positive_number("kappa_max", kappa_max)
    if isinstance(round_number, bool) or not isinstance(round_number, int) or round_number < 1:
        raise ValueError(f"round_number must be an integer >= 1, got {round_number!r}")
    current = math.fsum(float(leg.length) for leg in legs_t)
    if target < current * (1.0 - STRETCH_TOLERANCE):
        raise ValueError(
            f"target_length must be at least the current length {current:.12g}, got {target!r}"
        )
    fam = _G2Detour(poses_t, legs_t, kappa_max, obstacles, safety_radius)
    unchanged = Stretch(Chain(list(legs_t)), legs_t, poses_t, target, False, "detour", (), "")
    bases = [fam.base(i) for i in range(len(legs_t))]
    if any(b is None for b in bases):
        why = "a leg's CC guide has no curvature-continuous PH follower"
        return replace(unchanged, reason=f"no G2 detour: {why}")
    known = [b for b in bases if b is not None]
    # A detour changes one leg only: the others stay their base followers, so where one of
    # those is beyond kappa_max or meets an obstacle no detour of another leg is accepted
    # (a sound pruning).  Only the bad leg is then searched; with two bad, none.
    bad = [j for j in range(len(known)) if fam.bad_base(j)]
    if len(bad) > 1:
        why = f"the followers of legs {bad} exceed kappa_max or meet an obstacle"
        return replace(unchanged, reason=f"no G2 detour: {why} (one detour changes one leg)")
    order = sorted(range(len(legs_t)), key=lambda j: -float(legs_t[j].length))
    tried = 0
    for i in bad or order:
        others = [b for j, b in enumerate(known) if j != i]
        rest = math.fsum(o.length for o in others)
        # The followers' length over the guides', on the base path: the screen's scale.
        ratio = (rest + known[i].length) / (
            math.fsum(o.guide_length for o in others) + known[i].guide_length
        )
        screen = _G2Screen(fam, i, target / ratio, math.fsum(o.guide_length for o in others))
        for fa, fraction in enumerate(G2_DETOUR_ANCHORS):
            anchor = screen.anchors[fa]
            for si, side in enumerate((1.0, -1.0)):
                for tu, turn in enumerate(G2_DETOUR_TURNS):
                    tried += 1
                    for x0, x1, alternates in screen.brackets(fa, si, tu):
                        found = _g2_root(
                            fam, i, anchor, side, turn, x0, x1, alternates, rest, target
                        )
                        if found is None:
                            continue
                        done = _g2_accept(
                            fam,
                            i,
                            found,
                            target,
                            uav_id,
                            round_number,
                            anchor,
                            side,
                            turn,
                            fraction,
                        )
                        if done is not None:
                            return done
    return replace(
        unchanged,
        reason=f"no G2 detour waypoint reaches {target:.12g} from {current:.12g} "
        f"({tried} anchor, side and heading families screened)",
    )


#: A G2 detour is flyable within this share above ``kappa_max``: the verifier's allowance
#: (:data:`planner.safety.CURVATURE_TOLERANCE`).
G2_FLYABLE_RTOL = 1e-9
#: A G2 detour's joints must match to this share of ``kappa_max``: the cooperative loop's
#: :data:`~planner.heuristics.cooperative.PH_JOINT_RTOL`.
G2_JOINT_RTOL = 1e-9
#: A word change between two screened offsets is located to ``2**-G2_BOUNDARY_BISECTIONS``
#: of their gap (~5e-5 of the offset), close enough that the near side's guide length is
#: that of the continuous stretch's end to ~1e-4 relative (the length is Lipschitz in the
#: offset, with a constant of about 2): a target nearer the end than that is missed.
G2_BOUNDARY_BISECTIONS = 10
#: Word changes are located only where the grid neighbour on the far side is within this
#: share of the target above it (or below it, for a stretch that ends there): a continuous
#: stretch of the length starts or ends between the offsets and may reach the target.
G2_BOUNDARY_WINDOW = 0.1


class _G2Screen:
    """The screen of one leg's detour families on the CC guides' lengths: every anchor,
    side, turn and offset in one batch, and the word changes of all of them located by one
    batched bisection."""

    def __init__(self, fam: _G2Detour, i: int, aim: float, rest_guide: float) -> None:
        self.fam = fam
        self.a, self.b = fam.poses[i], fam.poses[i + 1]
        leg = fam.legs[i]
        self.scale = max(math.hypot(self.b.x - self.a.x, self.b.y - self.a.y), 1.0 / fam.kappa_max)
        self.aim = aim
        self.rest_guide = rest_guide
        self.offsets = self.scale * np.concatenate(
            [[0.0], G2_DETOUR_FIRST * G2_DETOUR_GROWTH ** np.arange(G2_DETOUR_STEPS)]
        )
        self.turns = np.array(G2_DETOUR_TURNS)
        #: ``(A, 3)`` the current leg's poses at the anchors' fractions of its length.
        self.anchors = np.asarray(
            leg.poses(np.array(G2_DETOUR_ANCHORS) * float(leg.length)), dtype=float
        ).reshape(len(G2_DETOUR_ANCHORS), 3)
        # Per anchor, measured when its families are first asked for (the first anchor's
        # detour often suffices).
        self._rows: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._edges: dict[int, dict[tuple[int, int], list[tuple[float, float, list[Any]]]]] = {}

    def measure(
        self, fa: np.ndarray, side: np.ndarray, turn: np.ndarray, d: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Guide lengths, word pairs and usability (finite, waypoint outside every inflated
        circle) of the waypoints of anchors ``fa`` at offsets ``d`` (arrays of one shape)."""
        mx, my, mh = (self.anchors[fa, k] for k in range(3))
        px = mx - side * d * np.sin(mh)
        py = my + side * d * np.cos(mh)
        ph_ = mh + side * turn
        pts = np.stack([px.ravel(), py.ravel(), ph_.ravel()], axis=-1)
        n = pts.shape[0]
        a, b = self.a, self.b
        starts = np.broadcast_to(np.array([a.x, a.y, a.heading]), (n, 3))
        ends = np.broadcast_to(np.array([b.x, b.y, b.heading]), (n, 3))
        geo = self.fam.geometry
        one = clothoid.cc_lengths_and_turning(starts, pts, geo)
        two = clothoid.cc_lengths_and_turning(pts, ends, geo)
        length = self.rest_guide + one.length + two.length
        words = one.word_index * len(clothoid.WORDS) + two.word_index
        ok = np.isfinite(length)
        for c in (o.safety_circle for o in self.fam.obstacles):
            ok &= np.hypot(pts[:, 0] - c.center[0], pts[:, 1] - c.center[1]) >= (
                c.radius + self.fam.radius
            )
        shape = px.shape
        return length.reshape(shape), words.reshape(shape), ok.reshape(shape)

    def rows(self, fa: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`measure` of anchor ``fa``'s families, ``(2, T, K)``: side, turn, offset."""
        if fa not in self._rows:
            shape = (2, len(self.turns), len(self.offsets))
            self._rows[fa] = self.measure(
                np.full(shape, fa),
                np.broadcast_to(np.array([1.0, -1.0])[:, None, None], shape),
                np.broadcast_to(self.turns[None, :, None], shape),
                np.broadcast_to(self.offsets[None, None, :], shape),
            )
        return self._rows[fa]

    def brackets(
        self, fa: int, si: int, tu: int
    ) -> list[tuple[float, float, list[tuple[float, float]]]]:
        """The brackets of one family, nearest offset first: ``(x0, x1, alternates)``."""
        g, w, ok = (r[si, tu] for r in self.rows(fa))
        aim, x = self.aim, self.offsets
        out: list[tuple[float, float, list[tuple[float, float]]]] = list(
            self.edges(fa).get((si, tu), [])
        )
        same = ok[:-1] & ok[1:] & (w[:-1] == w[1:]) & ((g[:-1] - aim) * (g[1:] - aim) <= 0.0)
        for k in np.flatnonzero(same).tolist():
            lo, hi = k, k + 1
            alternates = []
            for _ in range(G2_BRACKET_WIDEN):
                if lo > 0 and ok[lo - 1] and w[lo - 1] == w[k]:
                    lo -= 1
                if hi + 1 < len(x) and ok[hi + 1] and w[hi + 1] == w[k]:
                    hi += 1
                alternates.append((float(x[lo]), float(x[hi])))
            out.append((float(x[k]), float(x[k + 1]), alternates))
        out.sort(key=lambda t: t[0])
        return out

    def edges(self, fa: int) -> dict[tuple[int, int], list[tuple[float, float, list[Any]]]]:
        """The word-change brackets of anchor ``fa``'s families (see :func:`ph_g2_detour`),
        located by one batched bisection for all of them."""
        if fa in self._edges:
            return self._edges[fa]
        g, w, ok = self.rows(fa)
        aim, x = self.aim, self.offsets
        usable = ok[..., :-1] & ok[..., 1:] & (w[..., :-1] != w[..., 1:])
        window = G2_BOUNDARY_WINDOW * aim
        up = usable & (g[..., 1:] - aim > 0.0) & (g[..., 1:] - aim <= window)
        down = usable & (aim - g[..., :-1] > 0.0) & (aim - g[..., :-1] <= window)
        rows = [(*ix, 1) for ix in zip(*np.nonzero(up), strict=True)] + [
            (*ix, 0) for ix in zip(*np.nonzero(down), strict=True)
        ]
        out: dict[tuple[int, int], list[tuple[float, float, list[Any]]]] = {}
        self._edges[fa] = out
        if not rows:
            return out
        si, tu, k, which = (np.array(c) for c in zip(*rows, strict=True))
        side = np.where(si == 0, 1.0, -1.0)
        turn = self.turns[tu]
        lo, hi = x[k].copy(), x[k + 1].copy()
        w_lo = w[si, tu, k]
        at = np.full(k.shape, fa)
        for _ in range(G2_BOUNDARY_BISECTIONS):
            mid = 0.5 * (lo + hi)
            _, wm, _ = self.measure(at, side, turn, mid)
            left = wm == w_lo
            lo = np.where(left, mid, lo)
            hi = np.where(left, hi, mid)
        near = np.where(which == 1, hi, lo)
        gn, wn, okn = self.measure(at, side, turn, near)
        far = np.where(which == 1, k + 1, k)
        for j in range(len(rows)):
            key = (int(si[j]), int(tu[j]))
            f = int(far[j])
            gf = g[key[0], key[1], f]
            if not okn[j] or wn[j] != w[key[0], key[1], f] or (gn[j] - aim) * (gf - aim) > 0.0:
                continue
            x0, x1 = sorted((float(near[j]), float(x[f])))
            out.setdefault(key, []).append((x0, x1, []))
        return out


def _g2_root(
    fam: _G2Detour,
    i: int,
    anchor: np.ndarray,
    side: float,
    turn: float,
    x0: float,
    x1: float,
    alternates: Sequence[tuple[float, float]],
    rest: float,
    target: float,
) -> tuple[Pose, tuple[_G2Leg, _G2Leg]] | None:
    """The offset of one detour family at which the followers' total is ``target``: brentq
    on ``(x0, x1)``, else on the first of ``alternates`` whose followers straddle the target
    (None: none does, or a follower fails inside)."""
    a, b = fam.poses[i], fam.poses[i + 1]
    mx, my, mh = (float(v) for v in anchor)
    nx, ny = -side * math.sin(mh), side * math.cos(mh)
    seen: dict[float, tuple[Pose, tuple[_G2Leg, _G2Leg], float] | None] = {}

    def value(x: float) -> tuple[Pose, tuple[_G2Leg, _G2Leg], float] | None:
        if x not in seen:
            p = Pose(mx + x * nx, my + x * ny, mh + side * turn)
            first = fam.follow(a, p)
            second = fam.follow(p, b) if first is not None else None
            seen[x] = (
                None
                if first is None or second is None
                else (p, (first, second), rest + first.length + second.length)
            )
        return seen[x]

    def f(x: float) -> float:
        v = value(x)
        if v is None:
            raise _Infeasible
        return v[2] - target

    scale = max(x1, x0, 1.0 / fam.kappa_max)
    for lo, hi in [(x0, x1), *alternates]:
        try:
            f0, f1 = f(lo), f(hi)
        except _Infeasible:
            continue
        if f0 * f1 > 0.0:
            continue
        if fam.cuts(seen[lo][1]) and fam.cuts(seen[hi][1]):  # type: ignore[index]
            return None  # G2_SCREEN_DEPTH: the detour cuts a circle at both ends
        if f0 == 0.0 or f1 == 0.0:
            v = value(lo if f0 == 0.0 else hi)
            return None if v is None else (v[0], v[1])
        try:
            root = float(
                brentq(f, lo, hi, xtol=G2_ROOT_XTOL * scale, rtol=_RTOL, maxiter=_BRENT_ITERATIONS)
            )
        except (_Infeasible, RuntimeError):
            return None
        v = value(root)
        return None if v is None else (v[0], v[1])
    return None


def _g2_accept(
    fam: _G2Detour,
    i: int,
    found: tuple[Pose, tuple[_G2Leg, _G2Leg]],
    target: float,
    uav_id: str,
    round_number: int,
    anchor: np.ndarray,
    side: float,
    turn: float,
    fraction: float,
) -> Stretch | None:
    """The G2 detour's stretch when ``found`` is exact, flyable, continuous and clear."""
    from planner.heuristics import conflicts

    p, split = found
    curves, new_poses = fam.chain(i, split)
    path = Chain(curves)
    if abs(float(path.length) - target) > STRETCH_TOLERANCE * target:
        return None
    kappa_max = fam.kappa_max
    # As the loop's _ph_continuous measures it (critical points and guard grid, stops inf).
    peak = max(float(c.max_curvature) for c in curves)
    if peak > kappa_max * (1.0 + G2_FLYABLE_RTOL):
        return None
    if _g2_joint_gap(curves) > G2_JOINT_RTOL * kappa_max:
        return None
    if fam.obstacles and conflicts.meets_obstacle(path, fam.obstacles, fam.radius):
        return None
    where = (
        f"{math.hypot(p.x - anchor[0], p.y - anchor[1]):.6g} to the "
        f"{'left' if side > 0 else 'right'} of leg {i} at {fraction:g} of its length, "
        f"heading turned {math.degrees(side * turn):+.0f} deg"
    )
    before = sum(len(fam.base(j).curves) for j in range(i))  # type: ignore[union-attr]
    added = AddedWaypoint(
        uav_id,
        p,
        before + len(split[0].curves),
        "length",
        round_number,
        f"curvature-continuous detour to {target:.12g}: {where}",
    )
    reason = (
        f"curvature-continuous detour waypoint {where}, every leg the PH follower of its CC "
        f"guide at {G2_GUIDE_RATIO:g} kappa_max (max |kappa| / kappa_max = "
        f"{peak / kappa_max:.6g})"
    )
    return Stretch(path, tuple(curves), tuple(new_poses), target, True, "detour", (added,), reason)
