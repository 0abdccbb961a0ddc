"""The safety-circle algorithm (method ``"curvature"``): raise the turns' curvature until clear.

DESIGN.md, "The problem": when a path's safety circle meets an obstacle's, *iteratively
increase the curvature of the path's arcs (shrink radii toward* ``1 / kappa_max`` *) until
the path clears the obstacle*.  The curvature method starts from flyable legs whose turns
use only ``curvature_ratio * kappa_max`` (:data:`DEFAULT_CURVATURE_RATIO`), so that there is
curvature left to raise (:func:`initial_legs`), and repairs every leg that hits an obstacle
independently (:func:`repair_with_curvature`).  Legs join at the UAV's poses, which never
move, so the chain stays continuous.

Dubins legs (the textbook rule, ``strategy="stepwise"``, the default)
    Every arc of a leg has its own curvature: the first turn, the middle turn (CCC words)
    and the last turn, all starting at ``kappa0 = curvature_ratio * kappa_max`` -- unless
    the poses are too close for such gentle turns and the shortest path there loops where
    the one at ``kappa_max`` does not; that leg then starts at the first curvature step
    without the loop (:data:`LOOP_FREE_START_RULE`, :func:`start_curvatures`), and
    ``kappa0`` below is that leg's start.  The leg
    for given curvatures is the shortest Dubins word with those radii
    (:func:`planner.curves.dubins.path`, one radius per arc), which for equal radii is
    :func:`planner.curves.dubins.shortest`.  One *iteration* raises, by one step
    ``(kappa_max - kappa0) / steps``, the curvature of the arcs nearest the conflict: the
    arcs on which the path is inside an obstacle's inflated circle, both end arcs of a CSC
    word when the straight is (moving either circle moves the straight).  The arcs move
    independently: every non-empty subset of them is tried and the one that clears with
    the least length is kept, else the one with the least total penetration (then the
    least length, then the most arcs raised), so both arcs of a CSC word find their own
    radius.  When a step clears, the step is cut back by a bracketing root-finder (false
    position with the Illinois rule) to the smallest fraction of it that still clears, to
    :data:`ROOT_TOLERANCE` ``* kappa_max`` in curvature or until the leg touches the
    circle: the repair is the smallest curvature increase along the stepped direction that
    clears (least curvature change, not least length).  When every arc near the conflict
    (and then every arc of the word) is at ``kappa_max`` and the leg still meets an
    obstacle, no curvature within the bound clears it: the repair says so and returns the
    visited leg of least total penetration as its best attempt.  Before any step is built,
    a separation certificate may decide that none can clear (as for clothoid legs, below):
    every arc's curvature is ``kappa0`` or one of its capped steps, so every state's leg is
    no longer than the longest least CSC word over those end curvatures (one vectorised
    pass of the CSC closed forms), and when a circle the initial leg meets cuts across
    the ellipse of that length deeper than :data:`SEPARATION_DEPTH` tolerances, the
    repair fails at once and keeps the initial leg as its attempt.
``strategy="shortest"`` (Dubins)
    The least-length alternative: every word on a grid of the curvature box
    ``[kappa0, kappa_max]^2`` (CSC, first and last arc) or ``^3`` (CCC), refined around the
    best clearing point, keeps the clearing leg of least length.  No iteration count (0).
Clothoid legs
    The continuous-curvature leg :func:`planner.curves.clothoid.cc_path` with arc curvature
    ``kappa`` and the sharpness bound ``sharpness_max`` (default
    :func:`planner.heuristics.legs.default_sharpness_max`), ``kappa`` raised from ``kappa0``
    to ``kappa_max`` in ``steps`` steps, the clearing step cut back by the same root-finder
    to the smallest ``kappa`` that clears.  ``cc_path`` has one curvature for all turns of a
    leg, so the turns are raised together.  Before any step is built, a separation
    certificate may decide that none can clear: every step's leg is a curve from pose to
    pose no longer than the steps' longest word (their lengths come from the word tables
    alone), so it lies in the ellipse with the poses as foci; a line that separates the
    poses is crossed inside that ellipse, on its chord, and when a circle the initial leg
    meets holds such a chord deeper than :data:`SEPARATION_DEPTH` tolerances, every step's
    leg meets it.  The repair then fails at once and keeps the initial leg as its attempt
    (the steps, decided, count as taken); otherwise it steps as described, and a failure
    keeps the least deep of all steps.
PH legs
    The end-derivative magnitudes are the PH quintic's shape parameters:
    :func:`planner.heuristics.ph_chain.clear_by_speeds` on the curvature-continuous,
    flyable chain :func:`planner.heuristics.ph_chain.continuous_chain` (the chapter's
    §4.4.3 order: continuous, flyable, then safe).  ``curvature_ratio`` does not apply.
    Per-leg hits come from ``ph_chain``'s exact closed-form distances.

Detection and speed
    Conflicts are found with the verifier's criterion (the UAV's position within
    ``R + r`` of an obstacle's safety-circle centre, deeper than a tolerance), but in closed
    form, and only for the leg being changed against the obstacles near it: lines and arcs
    by their exact distance to a point; clothoids by branch and bound on a rigorous
    Taylor bound (``|p(s) - p(m) - (s - m) t(m)| <= kappa (s - m)^2 / 2``), all pieces and
    circles of a leg at once (:func:`planner.heuristics.clearance.clearances`), to a
    quarter of the verifier's tolerance; obstacles that no leg of the curvature range can
    reach are culled once per leg (every Dubins leg with radii ``<= r0`` lies within
    ``4 r0`` of the segment between its poses), a clothoid leg by the ellipse
    bound ``(|c - p| + |c - q| - length) / 2``.  A clothoid leg is first bounded cheaply
    (its lines and arcs exactly, its clothoids by a few points and tangent segments,
    :func:`_leg_screen`) and measured only when the bounds do not decide what the repair
    asks (:class:`_LazyEval`), so the decisions and values are the measured ones.  The
    closed forms agree with
    :func:`planner.heuristics.conflicts.obstacle_hits` (the tests check it) at a fraction
    of its cost.  The final judgement is always the workbench's ``verify``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from itertools import combinations
from typing import Any

import numpy as np

from planner.curves import dubins
from planner.families import check_family
from planner.geometry import Pose, positive_number
from planner.safety import CLEARANCE_TOLERANCE

#: Default share of ``kappa_max`` the curvature method's initial turns use, so that there is
#: curvature left to increase.
DEFAULT_CURVATURE_RATIO = 0.5
#: Default number of equal curvature steps from ``kappa0`` to ``kappa_max``.
DEFAULT_CURVATURE_STEPS = 8
#: Default cap on the curvature steps of one leg.  Every step raises at least one of at most
#: three curvatures by one step, so ``3 * steps`` steps always suffice; the cap only binds
#: for very fine steps.
DEFAULT_MAX_ITERATIONS = 64
#: A shortest Dubins path "loops" when it turns through more than this many radians more
#: than the shortest path between the same poses at ``kappa_max``: it then goes round the
#: long way (a left turn of 2 pi - x where a right turn of x would do, or a full extra
#: turn), and is longer by at least that turning times the start radius minus the chord's
#: share.  Half a turn tells a loop from a change of word, whose turnings differ by less.
LOOP_TURNING_EXCESS = math.pi
#: Where the Dubins legs of the curvature method start (:func:`start_curvatures`), in words;
#: recorded in the curvature plans' options.
LOOP_FREE_START_RULE = (
    "a Dubins leg starts at curvature_ratio * kappa_max unless its shortest path there turns "
    "through more than half a turn more than its shortest path at kappa_max (a loop that "
    "tighter turns avoid: poses too close for the gentle turns); it then starts at the first "
    "of the repair's curvature steps (curvature_ratio * kappa_max + j (kappa_max - "
    "curvature_ratio * kappa_max) / steps, j = 1 .. steps) whose shortest path does not, and "
    "its steps run from there to kappa_max"
)
#: The repair strategies for Dubins legs (see the module docstring).
STRATEGIES: tuple[str, ...] = ("stepwise", "shortest")

#: A leg meets an obstacle when it enters the inflated circle deeper than this (times
#: ``max(1, R + r)``).  Half the verifier's :data:`~planner.safety.CLEARANCE_TOLERANCE`: a
#: leg called clear here then passes ``verify`` even after rounding in either computation.
HIT_TOLERANCE = 0.5 * CLEARANCE_TOLERANCE
#: The cut-back root-finder stops when the step fraction is known to this times
#: ``kappa_max`` in curvature: finer changes the leg by far less than any tolerance.
ROOT_TOLERANCE = 1e-9
#: Root-finder evaluations per cut-back at most.  False position with the Illinois rule
#: converges superlinearly (about five evaluations on the tests' legs); a clearance that
#: jumps (the shortest word switching) slows it to about bisection, ~30 for a 1e-9 bracket.
MAX_ROOT_EVALUATIONS = 80
#: Grid points per curvature axis of the ``"shortest"`` strategy (CSC, CCC words), and of
#: each of its refinement rounds around the best point.
SEARCH_GRID_CSC = 9
SEARCH_GRID_CCC = 5
SEARCH_REFINE_GRID_CSC = 5
SEARCH_REFINE_GRID_CCC = 3
SEARCH_REFINE_ROUNDS = 4

#: A clothoid-family leg that certainly meets a circle is told from its lines and arcs and
#: from this many points of each clothoid (:func:`_leg_screen`): enough to find a
#: deep cut on a clothoid, few enough to cost a small share of the full screen.
CERTAIN_CLOTHOID_POINTS = 8

#: The separation certificate of a clothoid repair (:func:`_separation_depth`) tries the
#: lines through a circle's centre at this many equally spaced directions: enough to find a
#: near-best crossing line when a circle cuts across the legs' ellipse, few enough to cost
#: less than one leg's screen.
SEPARATION_DIRECTIONS = 16
#: Slack of the separation certificate, relative to the problem's scale (``1 + |a| + |b| +
#: length``): the legs' ends may sit off the poses by the clothoid family's end-pose
#: precision (1e-9 of the scale), their lengths (``cc_path``'s scan) exceed the bound of
#: :func:`_step_lengths` (the word table of the pair moved to the origin) by at most a
#: flipped tie (the table's TIE_TOLERANCE, 1e-12 relative) and rounding, and a chord of a
#: thin ellipse is a quadratic's root (rounding ``~sqrt(eps)`` of the scale at worst); this
#: is far above all of them and far below any penetration worth a certificate.
SEPARATION_SLACK = 1e-6
#: The Dubins certificate's length bound (:func:`_csc_length_bound`) counts a CSC word as
#: feasible only when its tangent length squared exceeds this share of ``dist^2 + k^2``:
#: a thousand times dubins' ``FEASIBILITY_TOLERANCE``, so every word counted is one
#: dubins builds (rounding moves that quantity by ~1e-16 of it); a word left out only
#: raises the bound.
CSC_FEASIBLE_RTOL = 1e-9
#: A step is certified to meet a circle only when the bound on its penetration exceeds this
#: many times the circle's hit tolerance: the repair's clearances are resolved to half that
#: tolerance, so its own evaluation of the step then reports the hit too.
SEPARATION_DEPTH = 2.0

_CERTAIN_FRACTIONS = (np.arange(CERTAIN_CLOTHOID_POINTS) + 0.5) / CERTAIN_CLOTHOID_POINTS
_TAU = 2.0 * math.pi
_HALF_PI = 0.5 * math.pi
_INF = math.inf


# --------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LegRepair:
    """What the safety-circle algorithm did to one leg.

    Attributes
    ----------
    index : int
        Leg index (the leg from pose ``index`` to pose ``index + 1``).
    initial : Path
        The initial leg (turns at ``curvature_ratio * kappa_max``).
    path : Path
        The final leg (the initial one when it was clear).
    parameters : tuple of float
        The final leg's shape parameters: Dubins, the curvature ``1 / r`` of each arc of its
        word (first, [middle,] last); clothoid, ``(kappa,)``; PH, ``(|d0|, |d1|)``.
    hits : tuple of int
        Indices of the obstacles the initial leg met.
    remaining : tuple of int
        Indices of the obstacles the final leg still meets (empty when cleared).
    steps : int
        Curvature steps taken (iterations of the algorithm).  A clothoid failure that the
        separation certificate proves before any step is built counts the steps it covers
        (all proven to fail, none built): what the stepping itself would have counted, so
        the count does not depend on whether the certificate decided.
    refinements : int
        Evaluations of the cut-back root-finder (or of the grid search).
    cleared : bool
    reason : str
        What was done, or why no curvature within the bound clears.
    """

    index: int
    initial: Any
    path: Any
    parameters: tuple[float, ...]
    hits: tuple[int, ...]
    remaining: tuple[int, ...]
    steps: int
    refinements: int
    cleared: bool
    reason: str


@dataclass(frozen=True)
class CurvatureRepair:
    """The safety-circle algorithm's result for one UAV.

    Attributes
    ----------
    path : Chain
        The legs chained.
    legs : tuple of Path
        One leg per consecutive pose pair.
    cleared : bool
        Every leg clear of every obstacle.
    iterations : int
        Curvature steps over all legs (0 when nothing hit, or for the ``"shortest"``
        strategy).
    reason : str
        Empty when nothing hit; else what was done per repaired leg, and for a failure
        which obstacle and leg could not be cleared and why.
    leg_repairs : tuple of LegRepair
        Per leg, in order.
    """

    path: Any
    legs: tuple[Any, ...]
    cleared: bool
    iterations: int
    reason: str
    leg_repairs: tuple[LegRepair, ...] = ()


# --------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------


def _check_poses(poses: Any) -> tuple[Pose, ...]:
    try:
        out = tuple(poses)
    except TypeError:
        raise ValueError(f"poses must be a sequence of Pose, got {poses!r}") from None
    if len(out) < 2:
        raise ValueError(f"poses must hold at least 2 poses (one leg), got {len(out)}")
    for i, p in enumerate(out):
        if not isinstance(p, Pose):
            raise ValueError(f"poses[{i}] must be a Pose, got {type(p).__name__}")
    return out


def _check_ratio(ratio: Any) -> float:
    v = positive_number("curvature_ratio", ratio)
    if v > 1.0:
        raise ValueError(f"curvature_ratio must be in (0, 1], got {ratio!r}")
    return v


def _check_sharpness(family: str, sharpness_max: Any, kappa_max: float) -> float | None:
    if family != "clothoid":
        if sharpness_max is not None:
            raise ValueError(
                f"sharpness_max applies to the clothoid family only, not {family!r}; "
                f"got {sharpness_max!r}"
            )
        return None
    if sharpness_max is None:
        from planner.heuristics.legs import default_sharpness_max

        return default_sharpness_max(kappa_max)
    return positive_number("sharpness_max", sharpness_max)


def _check_int(name: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


# --------------------------------------------------------------------------------------
# Obstacles as inflated circles
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Circles:
    """Inflated circles ``Circle(c, R + r)`` of some obstacles, as plain floats."""

    index: tuple[int, ...]  # index in the obstacles given
    cx: tuple[float, ...]
    cy: tuple[float, ...]
    rho: tuple[float, ...]
    tol: tuple[float, ...]  # HIT_TOLERANCE * max(1, rho)

    def subset(self, keep: Sequence[int]) -> _Circles:
        return _Circles(
            tuple(self.index[k] for k in keep),
            tuple(self.cx[k] for k in keep),
            tuple(self.cy[k] for k in keep),
            tuple(self.rho[k] for k in keep),
            tuple(self.tol[k] for k in keep),
        )


def _inflated(obstacles: Sequence[Any], safety_radius: float) -> _Circles:
    cx, cy, rho = [], [], []
    for j, obstacle in enumerate(obstacles):
        try:
            sc = obstacle.safety_circle
        except AttributeError:
            raise ValueError(
                f"obstacles[{j}] must have a .safety_circle, got {type(obstacle).__name__}"
            ) from None
        cx.append(float(sc.center[0]))
        cy.append(float(sc.center[1]))
        rho.append(float(sc.radius) + safety_radius)
    tol = tuple(HIT_TOLERANCE * max(1.0, r) for r in rho)
    return _Circles(tuple(range(len(cx))), tuple(cx), tuple(cy), tuple(rho), tol)


def _segment_distance(ax: float, ay: float, bx: float, by: float, qx: float, qy: float) -> float:
    dx, dy = bx - ax, by - ay
    ll = dx * dx + dy * dy
    t = 0.0 if ll == 0.0 else min(1.0, max(0.0, ((qx - ax) * dx + (qy - ay) * dy) / ll))
    return math.hypot(ax + t * dx - qx, ay + t * dy - qy)


def _near_segment(circles: _Circles, a: Pose, b: Pose, reach: float) -> _Circles:
    """The circles that a path staying within ``reach`` of the segment ``a b`` can meet."""
    keep = [
        k
        for k in range(len(circles.index))
        if _segment_distance(a.x, a.y, b.x, b.y, circles.cx[k], circles.cy[k])
        < circles.rho[k] + reach
    ]
    return circles.subset(keep)


def _obstacle_name(obstacles: Sequence[Any], j: int) -> str:
    return f"obstacle {j} ({type(obstacles[j]).__name__.lower()})"


# --------------------------------------------------------------------------------------
# Exact distances: lines and arcs in closed form, clothoids by branch and bound
# --------------------------------------------------------------------------------------

# A piece is (0, x, y, cos h, sin h, length) for a line, (d, cx, cy, r, phi0, sweep) for an
# arc turning d (+1 left, -1 right) by sweep >= 0 from polar angle phi0 about (cx, cy).


def _line_piece(x: float, y: float, h: float, length: float) -> tuple:
    return (0, x, y, math.cos(h), math.sin(h), length)


def _arc_piece(x: float, y: float, h: float, d: int, r: float, length: float) -> tuple:
    return (d, x - d * r * math.sin(h), y + d * r * math.cos(h), r, h - d * _HALF_PI, length / r)


def piece_distance(piece: tuple, qx: float, qy: float) -> float:
    """Exact distance from ``(qx, qy)`` to a line or arc piece."""
    if piece[0] == 0:
        _, x, y, c, s, length = piece
        t = min(length, max(0.0, (qx - x) * c + (qy - y) * s))
        return math.hypot(x + t * c - qx, y + t * s - qy)
    d, cx, cy, r, phi0, sweep = piece
    rx, ry = qx - cx, qy - cy
    rp = math.hypot(rx, ry)
    if sweep > 0.0 and (rp == 0.0 or (d * (math.atan2(ry, rx) - phi0)) % _TAU <= sweep):
        return abs(rp - r)
    phi1 = phi0 + d * sweep
    return min(
        math.hypot(cx + r * math.cos(phi0) - qx, cy + r * math.sin(phi0) - qy),
        math.hypot(cx + r * math.cos(phi1) - qx, cy + r * math.sin(phi1) - qy),
    )


# --------------------------------------------------------------------------------------
# Evaluations of a candidate leg
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Eval:
    """A candidate leg and its clearance to each near circle.

    ``clearance[k]`` is ``min |p - c_k| - rho_k`` (a lower bound when it is positive and the
    path or element was culled); ``pieces[k]`` the indices of the pieces inside circle
    ``k``.  A candidate without a path (no word joins the poses with these radii) has
    ``path=None``.  ``hits`` are the positions (in ``circles``) of the circles the leg
    meets, ``depth`` the total penetration (``inf`` without a path), ``margin`` the smallest
    clearance (``inf`` when no circle is near, ``-inf`` without a path).
    """

    path: Any
    clearance: tuple[float, ...]
    pieces: tuple[frozenset[int], ...]
    circles: _Circles
    hits: tuple[int, ...]
    depth: float
    margin: float
    length: float

    @property
    def cleared(self) -> bool:
        return self.path is not None and not self.hits


def _make_eval(path: Any, clearance: list[float], inside: list, circles: _Circles) -> _Eval:
    tol = circles.tol
    hits = tuple(k for k, c in enumerate(clearance) if not c >= -tol[k])
    depth = sum(-c for c in clearance if c < 0.0)
    margin = min(clearance, default=_INF)
    return _Eval(
        path, tuple(clearance), tuple(inside), circles, hits, depth, margin, float(path.length)
    )


def _no_path(circles: _Circles) -> _Eval:
    n = len(circles.index)
    return _Eval(
        None, (-_INF,) * n, (frozenset(),) * n, circles, tuple(range(n)), _INF, -_INF, _INF
    )


_EMPTY: frozenset[int] = frozenset()


def _ellipse_bound(
    ax: float, ay: float, bx: float, by: float, length: float, qx: float, qy: float
) -> float:
    """Lower bound on the distance from ``(qx, qy)`` to a path: every point ``p`` of a path
    of length ``L`` from ``a`` to ``b`` has ``|p - a| + |p - b| <= L``."""
    return 0.5 * (math.hypot(ax - qx, ay - qy) + math.hypot(bx - qx, by - qy) - length)


def _evaluate_elements(path: Any, circles: _Circles) -> _Eval:
    """:class:`_Eval` of a clothoid-family leg (its ``pieces`` are left empty: the leg has
    one curvature, so no piece needs to be singled out).

    Circles that the ellipse bound keeps out of reach get that bound; the others their
    clearance, exact on lines and arcs and by the batched branch and bound of
    :func:`planner.heuristics.clearance.clearances` on the clothoids (all circles and
    clothoid pieces at once, resolved to a quarter of the verifier's tolerance: far below
    :data:`HIT_TOLERANCE`, so the decisions match the exact ones, and fine enough for the
    cut-back's root-finder)."""
    if path is None:
        return _no_path(circles)
    from planner.heuristics.clearance import clearances

    a, b, length = path.start, path.end, float(path.length)
    clearance = [0.0] * len(circles.index)
    near = []
    for k in range(len(circles.index)):
        bound = _ellipse_bound(a.x, a.y, b.x, b.y, length, circles.cx[k], circles.cy[k])
        if bound > circles.rho[k]:
            clearance[k] = bound - circles.rho[k]
        else:
            near.append(k)
    if near:
        centres = np.array([[circles.cx[k], circles.cy[k]] for k in near])
        radii = np.array([circles.rho[k] for k in near])
        gaps = clearances(path, centres, radii, exact=range(len(near)))
        for k, g in zip(near, gaps, strict=True):
            clearance[k] = float(g)
    return _make_eval(path, clearance, [_EMPTY] * len(clearance), circles)


def _clothoid_rows(path: Any) -> tuple[list[tuple], list[tuple]]:
    """The line and arc pieces (see :func:`piece_distance`) of a clothoid-family leg, and
    its clothoids of positive length as rows ``(x0, y0, theta0, kappa0, sharpness, length)``."""
    from planner.curves.clothoid import Clothoid
    from planner.curves.path import Arc, Line, flatten

    pieces, rows = [], []
    for e in flatten(path):
        st = e.start
        if isinstance(e, Line):
            pieces.append(_line_piece(st.x, st.y, st.heading, float(e.length)))
        elif isinstance(e, Arc):
            k = e.curvature_value
            d = 1 if k > 0 else -1
            pieces.append(_arc_piece(st.x, st.y, st.heading, d, 1.0 / abs(k), float(e.length)))
        elif isinstance(e, Clothoid) and e.length > 0.0:
            rows.append((st.x, st.y, st.heading, e.kappa0, e.sharpness, float(e.length)))
    return pieces, rows


def _clothoid_points(rows: list[tuple]) -> tuple[np.ndarray, ...]:
    """The midpoints of :data:`CERTAIN_CLOTHOID_POINTS` equal intervals of each clothoid
    row (one batched generalised Fresnel evaluation): ``x, y, heading, w, slack``, each
    ``(n,)``, with ``w`` the intervals' half-width and ``slack = kappa_b w^2 / 2`` the
    distance an interval can stray from its midpoint's tangent segment (``kappa_b`` the
    clothoid's largest ``|curvature|``, at one of its ends)."""
    from planner.curves.clothoid import generalized_fresnel

    par = np.repeat(np.array(rows), CERTAIN_CLOTHOID_POINTS, axis=0)
    x0, y0, h0, k0, sg, length = par.T
    u = length * np.tile(_CERTAIN_FRACTIONS, len(rows))
    z = generalized_fresnel(sg * u * u, k0 * u, h0)
    w = length * (0.5 / CERTAIN_CLOTHOID_POINTS)
    kb = np.maximum(np.abs(k0), np.abs(k0 + sg * length))
    return x0 + u * z.real, y0 + u * z.imag, h0 + u * (k0 + 0.5 * sg * u), w, 0.5 * kb * w * w


def certain_pieces(path: Any) -> tuple[list[tuple], list[tuple[float, float]]]:
    """The line and arc pieces (see :func:`piece_distance`) of a clothoid-family leg, and
    :data:`CERTAIN_CLOTHOID_POINTS` interior points of each of its clothoids (one batched
    generalised Fresnel evaluation)."""
    pieces, rows = _clothoid_rows(path)
    points: list[tuple[float, float]] = []
    if rows:
        x, y = _clothoid_points(rows)[:2]
        points = list(zip(x.tolist(), y.tolist(), strict=True))
    return pieces, points


def _leg_screen(path: Any, circles: _Circles) -> tuple[list[float], list[float]]:
    """Per circle, bounds on the clearance ``c`` that :func:`_evaluate_elements` gives the
    clothoid-family leg ``path``, in closed form from its lines and arcs and from
    :data:`CERTAIN_CLOTHOID_POINTS` points of each clothoid (:func:`_clothoid_points`):
    ``(pen, low)`` with ``max(0, -c) >= pen`` (a certain penetration) and ``c >= low``.

    ``pen``: the screen's clearance of a circle is at most its exact distance to any line or
    arc of the path (it takes the minimum over the pieces, those two exact), and at most the
    distance to any point of a clothoid plus the branch and bound's precision
    (:data:`planner.heuristics.clearance.SCREEN_PRECISION` ``* max(1, rho)``: the screen is
    that close to the true minimum); a point of the path inside a circle keeps the ellipse
    bound from culling it.

    ``low``: a circle the ellipse bound culls gets that bound's clearance, computed as
    :func:`_evaluate_elements` computes it.  Any other gets a value attained by a point of
    the path, so at least the true distance, which is at least the exact distance to the
    lines and arcs and, on each clothoid interval about a midpoint ``m`` of half-width
    ``w``, the distance to the tangent segment ``p(m) +- w t(m)`` less ``kappa_b w^2 / 2``
    (``|p(m + t) - p(m) - t t(m)| <= kappa_b t^2 / 2``).

    The closed forms here and the screen's differ by rounding only (and the screen's
    Fresnel values by ~1e-15 of the path's extent), far less than the slack
    :data:`CULL_SLACK` allowed either way, so both bounds hold for the screen's numbers.
    """
    from planner.heuristics.clearance import SCREEN_PRECISION

    start, end = path.start, path.end
    length = float(path.length)
    n = len(circles.index)
    pen, low = [0.0] * n, [0.0] * n
    near = []
    for k in range(n):
        bound = _ellipse_bound(start.x, start.y, end.x, end.y, length, circles.cx[k], circles.cy[k])
        if bound > circles.rho[k]:
            # Every point of the path is farther than rho (to rounding, far below the
            # slack): no penetration, and the screen's own value.
            low[k] = bound - circles.rho[k]
        else:
            near.append(k)
    if not near:
        return pen, low
    pieces, rows = _clothoid_rows(path)
    extent = 1.0 + abs(start.x) + abs(start.y) + length
    closest: list[float] = [_INF] * len(near)
    tangent: list[float] = [_INF] * len(near)
    if rows:
        x, y, h, w, slack = _clothoid_points(rows)
        ex = x[:, None] - np.array([circles.cx[k] for k in near])
        ey = y[:, None] - np.array([circles.cy[k] for k in near])
        closest = np.hypot(ex, ey).min(axis=0).tolist()
        c, s, wc = np.cos(h)[:, None], np.sin(h)[:, None], w[:, None]
        t = np.clip(-(ex * c + ey * s), -wc, wc)
        tangent = (np.hypot(ex + t * c, ey + t * s) - slack[:, None]).min(axis=0).tolist()
    for i, k in enumerate(near):
        qx, qy, rho = circles.cx[k], circles.cy[k], circles.rho[k]
        margin = CULL_SLACK * (extent + abs(qx) + abs(qy) + rho)
        exact = min((piece_distance(pc, qx, qy) for pc in pieces), default=_INF)
        up = min(exact - rho + margin, closest[i] - rho + margin + SCREEN_PRECISION * max(1.0, rho))
        pen[k] = max(0.0, -up)
        low[k] = min(exact, tangent[i]) - rho - margin
    return pen, low


def _certainly_hits(penetration: Sequence[float], circles: _Circles) -> bool:
    """Whether lower bounds on the penetrations (the ``pen`` of :func:`_leg_screen`) decide
    that the leg meets a circle (a penetration beyond the circle's hit tolerance)."""
    return any(p > t for p, t in zip(penetration, circles.tol, strict=True))


class _LazyEval:
    """:func:`_evaluate_elements` of a clothoid-family leg, measured only when asked for
    something that the cheap bounds of :func:`_leg_screen` do not decide.

    ``hits``, ``cleared`` and :meth:`clears` come from the bounds when they decide (a
    certain penetration beyond a circle's tolerance is a hit; a lower bound at or above
    ``-tol`` is none), and :meth:`margin_floor` bounds the margin from below; anything else
    (``clearance``, ``depth``, ``margin``, undecided circles) is the full evaluation's,
    computed once.  The values are therefore those of :func:`_evaluate_elements` itself.
    """

    __slots__ = ("path", "circles", "_screen", "_full")

    def __init__(self, path: Any, circles: _Circles) -> None:
        self.path = path
        self.circles = circles
        self._screen: tuple[list[float], list[float]] | None = None
        self._full: _Eval | None = None

    def full(self) -> _Eval:
        if self._full is None:
            self._full = _evaluate_elements(self.path, self.circles)
        return self._full

    def _bounds(self) -> tuple[list[float], list[float]]:
        if self._screen is None:
            self._screen = _leg_screen(self.path, self.circles)
        return self._screen

    def _decided(self) -> bool:
        """Whether only the bounds are to be used (a path, not yet measured)."""
        return self._full is None and self.path is not None

    @property
    def clearance(self) -> tuple[float, ...]:
        return self.full().clearance

    @property
    def pieces(self) -> tuple[frozenset[int], ...]:
        return self.full().pieces

    @property
    def depth(self) -> float:
        return self.full().depth

    @property
    def margin(self) -> float:
        return self.full().margin

    @property
    def length(self) -> float:
        return self.full().length if self.path is None else float(self.path.length)

    def certain_hits(self) -> list[float] | None:
        """The bounds on the penetrations when they prove a hit, else None."""
        if self.path is None:
            return None
        pen = self._bounds()[0]
        return pen if _certainly_hits(pen, self.circles) else None

    @property
    def hits(self) -> tuple[int, ...]:
        if self._decided():
            pen, low = self._bounds()
            out = []
            for k, tol in enumerate(self.circles.tol):
                if pen[k] > tol:
                    out.append(k)
                elif not low[k] >= -tol:
                    return self.full().hits
            return tuple(out)
        return self.full().hits

    @property
    def cleared(self) -> bool:
        if self._decided():
            if self.certain_hits() is not None:
                return False
            low = self._bounds()[1]
            if all(v >= -t for v, t in zip(low, self.circles.tol, strict=True)):
                return True
        return self.full().cleared

    def clears(self) -> bool:
        """``cleared and margin >= 0`` (the cut-back's test of a clearing leg)."""
        if self._decided():
            if self.certain_hits() is not None:
                return False
            if all(v >= 0.0 for v in self._bounds()[1]):
                return True
        full = self.full()
        return full.cleared and full.margin >= 0.0

    def margin_floor(self) -> float | None:
        """A lower bound on ``margin`` without measuring (None when there is none)."""
        if not self._decided():
            return None
        return min(self._bounds()[1], default=_INF)


def _clears(ev: Any) -> bool:
    """Whether the cut-back keeps the leg of ``ev`` as a clearing one."""
    if isinstance(ev, _LazyEval):
        return ev.clears()
    return ev.cleared and ev.margin >= 0.0


class _Margin:
    """A margin as :func:`_cut_back` holds it (an evaluation's ``margin``, optionally with a
    non-finite value read as ``-inf``, then halved by the Illinois rule some times), its
    value measured only when needed: the same operations in the same order, so the same
    float."""

    __slots__ = ("_ev", "_finite", "_halvings", "_value")

    def __init__(self, ev: Any, finite: bool = False) -> None:
        self._ev = ev
        self._finite = finite
        self._halvings = 0
        self._value: float | None = None

    def value(self) -> float:
        if self._value is None:
            v = self._ev.margin
            if self._finite and not math.isfinite(v):
                v = -_INF
            for _ in range(self._halvings):
                v *= 0.5
            self._value = v
        return self._value

    def halve(self) -> None:
        # x * 0.5 leaves inf, -inf and NaN as they are, as the rule's finiteness test does.
        if self._value is None:
            self._halvings += 1
        else:
            self._value *= 0.5

    def above(self, level: float) -> bool:
        """``value() > level``, from a lower bound of the margin when that decides."""
        if self._value is None and not self._finite and isinstance(self._ev, _LazyEval):
            floor = self._ev.margin_floor()
            if floor is not None:
                for _ in range(self._halvings):
                    floor *= 0.5  # monotone: still below the halved margin
                if floor > level:
                    return True
        return self.value() > level


def _cut_back(
    evaluate: Callable[[float], Any],
    lo_eval: Any,
    hi_eval: Any,
    xtol: float,
    switch: Callable[[float, float, Any, Any], tuple[float, float] | None] | None = None,
) -> tuple[Any, int]:
    """Smallest step fraction ``t`` in ``(0, 1]`` whose leg still clears.

    ``evaluate(t)`` gives the leg at fraction ``t`` of the step; ``lo_eval`` (t = 0) does not
    clear, ``hi_eval`` (t = 1) does.  The root of the smallest clearance is bracketed and
    found by false position with the Illinois modification (bisection where the secant
    point is undefined), keeping the upper end a clearing leg.  It stops when the bracket is
    narrower than ``xtol``, or when the upper end clears by at most the hit tolerance (it
    touches: no smaller change can be told apart).  When the upper end clears only within
    the tolerance (clearance in ``[-tol, 0)``) it is kept as it is.  Returns the clearing
    leg and the evaluations used.

    The evaluations are :class:`_Eval` or :class:`_LazyEval`: of a lazy one, only what
    the search uses is measured (whether it clears, and its margin where a secant point or
    the touch test needs it), so the search is the one on the full evaluations.

    ``switch(lo, hi, lo_eval, hi_eval)``, when given, is asked once per bracket whose ends
    have different words: the clearance jumps where the shortest word changes, which false
    position can only bisect (~30 evaluations for a 1e-9 bracket), so it returns a bracket
    ``(t1, t2)`` of the change no wider than ``xtol`` found without measuring clearances
    (or None).  Both ends are then evaluated and classified like any other point, so the
    bracket stays one of a leg that does not clear and one that does.
    """
    fhi = _Margin(hi_eval)
    if not fhi.above(0.0):
        return hi_eval, 0
    touch = min(hi_eval.circles.tol, default=0.0)
    lo, hi = 0.0, 1.0
    flo = _Margin(lo_eval)
    best = hi_eval
    low = lo_eval
    side = 0
    count = 0
    asked: set[tuple[float, float]] = set()
    while hi - lo > xtol and fhi.above(touch) and count < MAX_ROOT_EVALUATIONS:
        trial: tuple[float, ...] = ()
        if (
            switch is not None
            and low.path is not None
            and low.path.word != best.path.word
            and (lo, hi) not in asked
        ):
            asked.add((lo, hi))
            found = switch(lo, hi, low, best)
            if found is not None:
                trial = (found[1], found[0])  # the upper end first: it should clear
        if not trial:
            x = 0.5 * (lo + hi)
            f_lo = flo.value()
            if math.isfinite(f_lo):
                f_hi = fhi.value()
                secant = hi - f_hi * (hi - lo) / (f_hi - f_lo)
                if lo < secant < hi:
                    x = secant
            trial = (x,)
        for x in trial:
            if not lo < x < hi:
                continue
            ev = evaluate(x)
            count += 1
            if _clears(ev):
                hi, fhi, best = x, _Margin(ev), ev
                if side == 1:
                    flo.halve()
                side = 1
            else:
                lo, flo, low = x, _Margin(ev, finite=True), ev
                if side == -1:
                    fhi.halve()
                side = -1
    return best, count


def _switch_bracket(
    length_gap: Callable[[float], float], lo: float, hi: float, xtol: float
) -> tuple[float, float] | None:
    """A bracket no wider than ``xtol`` of the root in ``(lo, hi)`` of ``length_gap`` (the
    length of the lower end's word minus that of the upper end's: ``<= 0`` at ``lo``,
    ``>= 0`` at ``hi``, smooth where both words exist), by false position with the Illinois
    rule (bisection where a value is not finite); None when the ends do not bracket a change
    of sign or :data:`MAX_ROOT_EVALUATIONS` do not suffice."""
    glo, ghi = length_gap(lo), length_gap(hi)
    if not (glo < 0.0 < ghi):
        return None
    side = 0
    for _ in range(MAX_ROOT_EVALUATIONS):
        if hi - lo <= xtol:
            return lo, hi
        x = 0.5 * (lo + hi)
        if math.isfinite(glo) and math.isfinite(ghi):
            secant = hi - ghi * (hi - lo) / (ghi - glo)
            if lo < secant < hi:
                x = secant
        g = length_gap(x)
        if g >= 0.0:
            hi, ghi = x, g
            if side == 1:
                glo *= 0.5
            side = 1
        elif g < 0.0:
            lo, glo = x, g
            if side == -1:
                ghi *= 0.5
            side = -1
        else:  # NaN: neither word measured there; bisect toward the lower end's word
            hi, ghi, side = x, _INF, 0
    return None


# --------------------------------------------------------------------------------------
# Dubins candidates between two fixed poses
# --------------------------------------------------------------------------------------

# (word index in dubins.WORDS, first turn, last turn) of the CSC words; (index, first turn)
# of the CCC words.  ``dubins.shortest_with_radii`` compares the words in this order.
_CSC_WORDS = tuple(
    (i, dubins.WORD_DIRECTIONS[w][0], dubins.WORD_DIRECTIONS[w][2])
    for i, w in enumerate(dubins.WORDS)
    if w[1] == "S"
)
_CCC_WORDS = tuple(
    (i, dubins.WORD_DIRECTIONS[w][0]) for i, w in enumerate(dubins.WORDS) if w[1] != "S"
)
#: A trial skips work on a circle only when a bound clears it by this share of the problem's
#: scale (``1 + |c| + rho + |a - c| + |b - c|``): far more than the rounding of any quantity
#: involved (~1e-15 of that scale; the Dubins end point may sit up to 1e-10 of the path's
#: extent off the pose, see :data:`planner.curves.dubins.ANGLE_TOLERANCE`), so the exact
#: evaluation would find that circle (or piece) clear too.
CULL_SLACK = 1e-9


def _dubins_pieces(
    x: float, y: float, h: float, word: str, radii: tuple[float, ...], lengths: Sequence[float]
) -> tuple[list[tuple], float, float]:
    """The line and arc pieces of a Dubins word from ``(x, y, h)``, and its end point."""
    arc_radii = radii if len(radii) == 3 else (radii[0], _INF, radii[1])
    out = []
    for letter, r, length in zip(word, arc_radii, lengths, strict=True):
        if letter == "S":
            piece = _line_piece(x, y, h, length)
            x, y = x + length * piece[3], y + length * piece[4]
        else:
            d = 1 if letter == "L" else -1
            piece = _arc_piece(x, y, h, d, r, length)
            h += d * piece[5]
            phi1 = piece[4] + d * piece[5]
            x, y = piece[1] + r * math.cos(phi1), piece[2] + r * math.sin(phi1)
        out.append(piece)
    return out, x, y


class _DubinsMeter:
    """Dubins legs between two fixed poses, measured against the leg's near circles.

    The word lengths are those of :func:`planner.curves.dubins.shortest_with_radii` and
    :func:`planner.curves.dubins.path` (the same closed forms, called with the pose
    constants computed once), so the legs are the same floats.  Measurements are cached per
    word and radii (the trials of a step often give the same leg: a CSC word ignores the
    middle curvature), the CSC words' lengths per pair of end radii.

    A leg that clears is measured exactly as :func:`_measure_dubins` describes.  For a leg
    that does not, only the circles it enters (clearance < 0) matter: its hits, total
    penetration, the pieces inside and its margin (its deepest hit) use only those.  So
    circles and pieces that a cheap bound keeps clear by :data:`CULL_SLACK` are not
    measured (:func:`_screen_dubins`); every negative clearance is still the exact one.
    """

    __slots__ = ("start", "circles", "_args", "_gap", "_screen", "_csc", "_cache", "_shortest")

    def __init__(self, a: Pose, b: Pose, circles: _Circles) -> None:
        h0, h1 = a.heading, b.heading
        self.start = a
        self.circles = circles
        self._args = (
            b.x - a.x,
            b.y - a.y,
            h0,
            h1,
            math.sin(h0),
            math.cos(h0),
            math.sin(h1),
            math.cos(h1),
        )
        dx, dy = b.x - a.x, b.y - a.y
        scale = 1.0 + abs(a.x) + abs(a.y) + abs(b.x) + abs(b.y)
        self._gap = math.hypot(dx, dy) - CULL_SLACK * scale
        # Per circle: (qx, qy, rho, tol, reach, span, lim).  A leg shorter than reach stays
        # out of the circle (ellipse bound with the end pose, span = |a-c| + |b-c| - 2 rho);
        # a piece farther than lim from the centre by a bound is clear.
        screen = []
        for qx, qy, rho, tol in zip(circles.cx, circles.cy, circles.rho, circles.tol, strict=True):
            s = math.hypot(a.x - qx, a.y - qy) + math.hypot(b.x - qx, b.y - qy)
            slack = CULL_SLACK * (1.0 + abs(qx) + abs(qy) + rho + s)
            span = s - 2.0 * rho
            screen.append((qx, qy, rho, tol, span - 2.0 * slack, span, rho + slack))
        self._screen = screen
        self._csc: dict[tuple[float, float], list[tuple[float, float, float]]] = {}
        self._cache: dict[tuple[int, tuple[float, ...]], _Eval] = {}
        # The stepwise trials ask for the same curvatures again (a subset that raises only
        # arcs already at kappa_max, the next step's state): the words are not compared again.
        self._shortest: dict[tuple[float, float, float], _Eval] = {}

    def shortest(self, k: tuple[float, float, float]) -> _Eval:
        """The shortest word with first/middle/last arc curvatures ``k``."""
        known = self._shortest.get(k)
        if known is not None:
            return known
        ev = self._shortest_word(k)
        self._shortest[k] = ev
        return ev

    def _shortest_word(self, k: tuple[float, float, float]) -> _Eval:
        r1, r2, r3 = 1.0 / k[0], 1.0 / k[1], 1.0 / k[2]
        dx, dy, h0, h1, sn0, cs0, sn1, cs1 = self._args
        csc = self._csc.get((r1, r3))
        if csc is None:
            # dubins.csc_pieces of every CSC word, in the order of _CSC_WORDS, in one pass.
            csc = dubins.csc_words(dx, dy, h0, h1, sn0, cs0, sn1, cs1, r1, r3)
            self._csc[(r1, r3)] = csc
        best_i, best_len = -1, _INF
        best: tuple[float, float, float] = (_INF, _INF, _INF)
        for (i, _, _), p in zip(_CSC_WORDS, csc, strict=True):
            total = p[0] + p[1] + p[2]
            if total < best_len:
                best_i, best_len, best = i, total, p
        # The end circles are at least |b - a| - r1 - r3 apart, and a CCC word needs them
        # within r1 + 2 r2 + r3: a long leg has none (dubins.ccc_pieces would say infeasible).
        if self._gap <= 2.0 * (r1 + r2 + r3) * (1.0 + CULL_SLACK):
            ccc = dubins.ccc_words(dx, dy, h0, h1, sn0, cs0, sn1, cs1, r1, r2, r3)
            for (i, _), p in zip(_CCC_WORDS, ccc, strict=True):
                total = p[0] + p[1] + p[2]
                if total < best_len:
                    best_i, best_len, best = i, total, p
        if best_i < 0:
            return _no_path(self.circles)
        return self.measure(best_i, (r1, r3) if best_i < 4 else (r1, r2, r3), best)

    def word(self, index: int, k: tuple[float, ...]) -> _Eval | None:
        """Word ``dubins.WORDS[index]`` with arc curvatures ``k`` (2 for CSC, 3 for CCC),
        or ``None`` when it cannot join the poses."""
        dx, dy, h0, h1, sn0, cs0, sn1, cs1 = self._args
        radii = tuple(1.0 / v for v in k)
        d = dubins.WORD_DIRECTIONS[dubins.WORDS[index]]
        if d[1] == 0:
            p = dubins.csc_pieces(
                d[0], d[2], dx, dy, h0, h1, sn0, cs0, sn1, cs1, radii[0], radii[1]
            )
        else:
            p = dubins.ccc_pieces(d[0], dx, dy, h0, h1, sn0, cs0, sn1, cs1, *radii)
        if p[0] == _INF:
            return None
        return self.measure(index, radii, p)

    def measure(self, index: int, radii: tuple[float, ...], lengths: Sequence[float]) -> _Eval:
        """The leg of word ``dubins.WORDS[index]``, ``radii`` (one per arc) and piece
        ``lengths`` (those the closed forms give for them)."""
        key = (index, radii)
        ev = self._cache.get(key)
        if ev is None:
            # Valid by construction: lengths from dubins' own closed forms.
            path = dubins.path_from_pieces(self.start, dubins.WORDS[index], radii, tuple(lengths))
            ev = _screen_dubins(self, path)
            if ev.cleared:
                ev = _measure_dubins(path, self.circles)
            self._cache[key] = ev
        return ev


def _measure_dubins(path: Any, circles: _Circles) -> _Eval:
    """:class:`_Eval` of a Dubins leg: per circle, the ellipse bound (with the computed end
    point) where it keeps the circle out of reach, else the exact distance over the
    pieces."""
    start = path.start
    ax, ay = start.x, start.y
    pieces, bx, by = _dubins_pieces(ax, ay, start.heading, path.word, path.radii, path.lengths)
    length = float(path.length)
    clearance, inside = [], []
    for k in range(len(circles.index)):
        qx, qy, rho, tol = circles.cx[k], circles.cy[k], circles.rho[k], circles.tol[k]
        bound = _ellipse_bound(ax, ay, bx, by, length, qx, qy)
        if bound > rho:
            clearance.append(bound - rho)
            inside.append(_EMPTY)
            continue
        gaps = [piece_distance(pc, qx, qy) - rho for pc in pieces]
        clearance.append(min(gaps))
        inside.append(frozenset(i for i, g in enumerate(gaps) if g < -tol))
    return _make_eval(path, clearance, inside, circles)


def _screen_dubins(meter: _DubinsMeter, path: Any) -> _Eval:
    """:func:`_measure_dubins` where it matters for a leg that does not clear.

    Every clearance below 0 is the one :func:`_measure_dubins` gives, with its pieces
    inside; the others are positive lower bounds.  A circle is skipped when the leg is too
    short to reach it (ellipse bound with the end pose), a piece when its distance bound
    (to the line through a straight, to the full circle of an arc) exceeds ``rho`` by the
    slack.  A piece whose gap is negative is never skipped, so a negative minimum over the
    pieces measured is the minimum over all of them; it is kept unless the ellipse bound
    with the computed end point puts the circle out of reach, as in the exact rule.

    The hits, depth and margin are those :func:`_make_eval` gives for these clearances
    (the same comparisons, the penetrations summed in the same order), gathered on the way.
    """
    start = path.start
    ax, ay = start.x, start.y
    lengths = path.lengths
    pieces, bx, by = _dubins_pieces(ax, ay, start.heading, path.word, path.radii, lengths)
    length = lengths[0] + lengths[1] + lengths[2]
    clearance: list[float] = []
    inside: list[frozenset[int]] = []
    hits: list[int] = []
    depth: list[float] = []
    for k, (qx, qy, rho, tol, reach, span, lim) in enumerate(meter._screen):
        if length < reach:
            # span - length > 2 slack > 0: no hit, no penetration.
            clearance.append(0.5 * (span - length))
            inside.append(_EMPTY)
            continue
        low = _INF
        into: list[int] = []
        for i, pc in enumerate(pieces):
            if pc[0] == 0:
                if abs((qx - pc[1]) * pc[4] - (qy - pc[2]) * pc[3]) > lim:
                    continue
            else:
                rx, ry, r = qx - pc[1], qy - pc[2], pc[3]
                rp2 = rx * rx + ry * ry
                if rp2 > (r + lim) * (r + lim) or (r > lim and rp2 < (r - lim) * (r - lim)):
                    continue
            g = piece_distance(pc, qx, qy) - rho
            if g < -tol:
                into.append(i)
            if g < low:
                low = g
        if low < 0.0:
            bound = _ellipse_bound(ax, ay, bx, by, length, qx, qy)
            if bound > rho:
                clearance.append(bound - rho)
                inside.append(_EMPTY)
            else:
                clearance.append(low)
                inside.append(frozenset(into))
                depth.append(-low)
                if not low >= -tol:
                    hits.append(k)
        else:
            clearance.append(min(low, lim - rho))  # every piece skipped is clear by more
            inside.append(_EMPTY)
    return _Eval(
        path,
        tuple(clearance),
        tuple(inside),
        meter.circles,
        tuple(hits),
        sum(depth),
        min(clearance, default=_INF),
        float(length),
    )


# --------------------------------------------------------------------------------------
# Dubins
# --------------------------------------------------------------------------------------


def _roles(path: Any, pieces: frozenset[int]) -> set[int]:
    """Arc roles (0 first, 1 middle, 2 last) nearest the pieces ``pieces`` of ``path``."""
    ccc = path.word[1] != "S"
    out: set[int] = set()
    for i in pieces:
        if i == 1 and not ccc:
            out |= {0, 2}  # on the straight: both circles move it
        else:
            out.add(i)
    return out


def _word_roles(path: Any) -> set[int]:
    return {0, 1, 2} if path.word[1] != "S" else {0, 2}


def _arc_curvatures(path: Any) -> tuple[float, ...]:
    return tuple(1.0 / r for r in path.radii)


def _describe_dubins(path: Any) -> str:
    radii = ", ".join(f"{r:.6g}" for r in path.radii)
    return f"{path.word} radii ({radii})"


@dataclass(frozen=True)
class _LegOutcome:
    path: Any
    parameters: tuple[float, ...]
    remaining: tuple[int, ...]
    steps: int
    refinements: int
    cleared: bool
    reason: str


def _csc_length_bound(a: Pose, b: Pose, kappas: Sequence[float]) -> float:
    """An upper bound on the length of the shortest Dubins word from ``a`` to ``b`` whose
    first and last arcs have curvatures in ``kappas`` (every pair; the middle arc of a CCC
    word any curvature): the largest, over the pairs, of the least CSC word's length.

    The shortest word is at most as long as every feasible CSC word with those end radii,
    whatever its middle arc.  The four CSC words' closed forms are those of
    :func:`planner.curves.dubins.csc_words` (the same operations, for every pair at once),
    made conservative where rounding could decide: a turn just short of a full turn is
    not snapped to zero (dubins snaps it within ``ANGLE_TOLERANCE``, so its turn is never
    longer), and a word whose tangent length squared is within :data:`CSC_FEASIBLE_RTOL`
    of zero counts as infeasible (dubins' own feasibility tolerance is far smaller, so
    every word counted here is one it builds, to rounding).  ``inf`` when some pair has
    no word counted."""
    k = np.asarray(kappas, dtype=float)
    r1 = np.repeat(1.0 / k, k.size)
    r2 = np.tile(1.0 / k, k.size)
    dx, dy, h0, h1 = b.x - a.x, b.y - a.y, a.heading, b.heading
    sn0, cs0, sn1, cs1 = math.sin(h0), math.cos(h0), math.sin(h1), math.cos(h1)
    rs0, rc0, rs1, rc1 = r1 * sn0, r1 * cs0, r2 * sn1, r2 * cs1
    xl, xr, yl, yr = dx - rs1, dx + rs1, dy + rc1, dy - rc1
    least = np.full(r1.size, _INF)
    for d1, d2, bdx, bdy, kk in (
        (1, 1, xl + rs0, yl - rc0, r2 - r1),
        (1, -1, xr + rs0, yr - rc0, -(r2 + r1)),
        (-1, 1, xl - rs0, yl + rc0, r2 + r1),
        (-1, -1, xr - rs0, yr + rc0, r1 - r2),
    ):
        dist2 = bdx * bdx + bdy * bdy
        k2 = kk * kk
        l2 = dist2 - k2
        ok = l2 > CSC_FEASIBLE_RTOL * (dist2 + k2)
        line = np.sqrt(np.where(ok, l2, 0.0))
        psi = np.arctan2(line * bdy - kk * bdx, line * bdx + kk * bdy)
        first = np.mod(d1 * (psi - h0), _TAU)
        last = np.mod(d2 * (h1 - psi), _TAU)
        total = r1 * first + line + r2 * last
        least = np.minimum(least, np.where(ok, total, _INF))
    return float(least.max())


def _dubins_separated(
    a: Pose,
    b: Pose,
    k0: float,
    kappa_max: float,
    steps: int,
    max_iterations: int,
    circles: _Circles,
    near: Any,
) -> tuple[int, float, int] | None:
    """(position in ``circles``, depth, curvature steps covered) of a circle that the leg
    of every curvature state the stepwise Dubins repair can visit is proven to meet deeper
    than :data:`SEPARATION_DEPTH` times its tolerance, the most deeply bounded one; None
    when that is not proven.  ``near``: the positions of the circles to try.

    Every arc's curvature moves only by the loop's step, capped at ``kappa_max``, from
    ``k0``: so every state visited (cut-backs happen only after a step that clears) has
    each curvature among ``k0`` and :func:`_step_kappas`, and its leg is no longer than
    :func:`_csc_length_bound` of those.  Every leg then lies in the ellipse of that
    length with the poses as foci, and :func:`_separation_depth` bounds how deep it
    enters each circle."""
    if not near:
        return None
    grid = [k0, *_step_kappas(k0, kappa_max, steps, max_iterations)]
    longest = _csc_length_bound(a, b, grid)
    if not math.isfinite(longest):
        return None
    best, best_depth = None, 0.0
    for k in near:
        depth = _separation_depth(a, b, longest, circles, k)
        if depth > SEPARATION_DEPTH * circles.tol[k] and depth > best_depth:
            best, best_depth = k, depth
    return None if best is None else (best, best_depth, len(grid) - 1)


def _stepwise_dubins(
    a: Pose,
    b: Pose,
    k0: float,
    kappa_max: float,
    steps: int,
    max_iterations: int,
    circles: _Circles,
    where: str,
    names: Any,
    first: _Eval | None = None,
    certify: bool = True,
) -> _LegOutcome:
    """The Dubins stepwise repair (module docstring).  With ``certify`` and ``first`` (the
    initial leg's evaluation on ``circles``, which must not clear), the separation
    certificate (:func:`_dubins_separated`) is asked first: when it proves that no state
    the steps can visit clears, the repair fails at once with the initial leg as its
    attempt, before any step is built."""
    delta = (kappa_max - k0) / steps
    if certify and first is not None and delta != 0.0:
        cut = _dubins_separated(a, b, k0, kappa_max, steps, max_iterations, circles, first.hits)
        if cut is not None:
            k, depth, covered = cut
            capped = covered < steps
            at = f"kappa {k0 + covered * delta:.6g}" if capped else "kappa_max"
            cap = f" (max_iterations={max_iterations})" if capped else ""
            return _LegOutcome(
                first.path,
                _arc_curvatures(first.path),
                tuple(circles.index[h] for h in first.hits),
                covered,
                0,
                False,
                f"{where} still meets {names(circles.index[k])}: the leg of every curvature "
                f"state of its arcs, each raised in up to {covered} steps to {at}{cap}, must "
                f"cross that circle, by {depth:.6g} at least (their lengths keep them in an "
                "ellipse the circle cuts across): no curvature within kappa_max clears it "
                "(the initial leg is kept as the attempt)",
            )
    meter = _DubinsMeter(a, b, circles)
    state = (k0, k0, k0)
    ev = meter.shortest(state)
    best = ev
    iterations = 0
    refinements = 0
    xtol_scale = ROOT_TOLERANCE * kappa_max
    while not ev.cleared:
        if iterations >= max_iterations:
            return _dubins_failure(
                best,
                iterations,
                refinements,
                where,
                names,
                f"after {iterations} steps (max_iterations={max_iterations})",
            )
        near: set[int] = set()
        for k in ev.hits:
            near |= _roles(ev.path, ev.pieces[k])
        movable = sorted(r for r in near if state[r] < kappa_max)
        if not movable:
            movable = sorted(r for r in _word_roles(ev.path) if state[r] < kappa_max)
        if not movable or delta == 0.0:
            return _dubins_failure(
                best,
                iterations,
                refinements,
                where,
                names,
                "with every arc of the leg at kappa_max"
                if delta > 0.0
                else "(curvature_ratio = 1: the turns start at kappa_max, nothing to raise)",
            )
        trials = []
        for size in range(1, len(movable) + 1):
            for subset in combinations(movable, size):
                new = tuple(
                    min(kappa_max, v + delta) if i in subset else v for i, v in enumerate(state)
                )
                ev_new = meter.shortest(new)
                trials.append((new, ev_new, size))
        iterations += 1
        clearing = [t for t in trials if t[1].cleared]
        if clearing:
            new, hit_eval, _ = min(clearing, key=lambda t: t[1].length)
            lo_state = state
            step = max(n - o for n, o in zip(new, lo_state, strict=True))

            def at(t: float, lo_state=lo_state, new=new) -> _Eval:
                # min(): rounding must not take a curvature an ulp past kappa_max.
                k = tuple(min(n, o + t * (n - o)) for o, n in zip(lo_state, new, strict=True))
                return meter.shortest(k)

            ev, used = _cut_back(at, ev, hit_eval, xtol_scale / step)
            refinements += used
            break
        # Ties (a straight that no end arc moves) go to the larger subset: more arcs raised.
        state, ev, _ = min(trials, key=lambda t: (t[1].depth, t[1].length, -t[2]))
        if ev.depth < best.depth:
            best = ev
    return _LegOutcome(
        ev.path,
        _arc_curvatures(ev.path),
        (),
        iterations,
        refinements,
        True,
        f"{where}: curvature raised in {iterations} step(s) to {_describe_dubins(ev.path)}",
    )


def _dubins_failure(
    best: _Eval, iterations: int, refinements: int, where: str, names: Any, why: str
) -> _LegOutcome:
    remaining = tuple(best.circles.index[k] for k in best.hits)
    worst = max(best.hits, key=lambda k: -best.clearance[k])
    reason = (
        f"{where} still meets {names(best.circles.index[worst])} (depth "
        f"{-best.clearance[worst]:.6g}) {why}: no curvature within kappa_max clears it"
    )
    return _LegOutcome(
        best.path, _arc_curvatures(best.path), remaining, iterations, refinements, False, reason
    )


def _grid(lo: float, hi: float, n: int) -> list[float]:
    return [float(v) for v in np.linspace(lo, hi, n)] if hi > lo else [lo]


def _shortest_dubins(
    a: Pose, b: Pose, k0: float, kappa_max: float, circles: _Circles, where: str, names: Any
) -> _LegOutcome:
    """Least-length clearing leg over every word on a refined curvature grid.

    Each word's curvature box ``[k0, kappa_max]^2`` (CSC: first, last arc) or ``^3`` (CCC)
    is gridded; around the word's best clearing point (least length, clearance >= 0) a box
    of one grid cell either side is gridded again, :data:`SEARCH_REFINE_ROUNDS` times.
    """
    meter = _DubinsMeter(a, b, circles)
    count = 0
    best: tuple[float, Any] | None = None
    least: _Eval | None = None
    for index, word in enumerate(dubins.WORDS):
        ccc = word[1] != "S"
        box = [(k0, kappa_max)] * (3 if ccc else 2)
        n = SEARCH_GRID_CCC if ccc else SEARCH_GRID_CSC
        word_best: tuple[float, tuple[float, ...], Any] | None = None
        for _ in range(SEARCH_REFINE_ROUNDS + 1):
            axes = [_grid(lo, hi, n) for lo, hi in box]
            points: list[tuple[float, ...]] = [()]
            for axis in axes:
                points = [p + (x,) for p in points for x in axis]
            for k in points:
                ev = meter.word(index, k)
                if ev is None:
                    continue  # this word cannot join the poses with these radii
                count += 1
                path = ev.path
                if least is None or (ev.depth, ev.length) < (least.depth, least.length):
                    least = ev
                if (
                    ev.cleared
                    and ev.margin >= 0.0
                    and (word_best is None or path.length < word_best[0])
                ):
                    word_best = (float(path.length), k, path)
            if word_best is None:
                break  # nothing of this word clears on the coarse grid
            cells = [
                (hi - lo) / max(1, len(ax) - 1) for (lo, hi), ax in zip(box, axes, strict=True)
            ]
            box = [
                (max(k0, v - c), min(kappa_max, v + c))
                for v, c in zip(word_best[1], cells, strict=True)
            ]
            n = SEARCH_REFINE_GRID_CCC if ccc else SEARCH_REFINE_GRID_CSC
        if word_best is not None and (best is None or word_best[0] < best[0]):
            best = (word_best[0], word_best[2])
    if best is None:
        # least is set: the word of the initial leg always exists at the grid's corner k0.
        worst = max(least.hits, key=lambda k: -least.clearance[k])
        return _LegOutcome(
            least.path,
            _arc_curvatures(least.path),
            tuple(least.circles.index[k] for k in least.hits),
            0,
            count,
            False,
            f"{where} still meets {names(least.circles.index[worst])} (depth "
            f"{-least.clearance[worst]:.6g}) for every word and radii on the grid: "
            "no curvature within kappa_max clears it",
        )
    path = best[1]
    return _LegOutcome(
        path,
        _arc_curvatures(path),
        (),
        0,
        count,
        True,
        f"{where}: least-length clearing leg {_describe_dubins(path)} ({count} candidates)",
    )


# --------------------------------------------------------------------------------------
# Clothoid
# --------------------------------------------------------------------------------------


def _cc_leg(a: Pose, b: Pose, kappa: float, sharpness: float) -> Any:
    from planner.curves import clothoid

    try:
        return clothoid.cc_path(a, b, kappa, sharpness)
    except ValueError:
        return None  # no CC word with this curvature (sharpness too low for a small turn)


def _step_kappas(k0: float, kappa_max: float, steps: int, max_iterations: int) -> list[float]:
    """The curvatures :func:`_stepwise_clothoid` visits, in order, when no step clears (the
    same additions, so the same floats)."""
    delta = (kappa_max - k0) / steps
    out: list[float] = []
    kappa = k0
    while delta != 0.0 and not (kappa >= kappa_max or len(out) >= max_iterations):
        kappa = min(kappa_max, kappa + delta)
        out.append(kappa)
    return out


def _step_lengths(a: Pose, b: Pose, kappas: Sequence[float], sharpness: float) -> list[float]:
    """Upper bounds on the lengths of ``cc_path(a, b, kappa, sharpness)`` for each
    ``kappa`` (``inf`` where no word joins the poses).

    ``cc_path`` builds the shortest word over the peak curvatures
    :func:`~planner.curves.clothoid.cc_peak_curvatures` (``kappa``, ``sharpness``) by a scan
    that reads the poses only through ``b - a`` and the headings: it is the word table's
    choice for the pair moved to the origin, to rounding and ties within a relative 1e-12,
    which :data:`SEPARATION_SLACK` covers.  So the table is evaluated on that moved pair
    (the table at the poses' own coordinates rounds relative to them, and far from the origin
    may even flip a near-degenerate pair's tolerance tests to a shorter word than
    ``cc_path``'s): every peak's shortest word is measured, each distinct peak once (the
    steps share most of them), in one batch."""
    from planner.curves import clothoid

    peaks = [clothoid.cc_peak_curvatures(k, sharpness) for k in kappas]
    unique = np.unique(np.concatenate(peaks))
    n = unique.size
    row = np.array([[0.0, 0.0, a.heading]]).repeat(n, axis=0)
    end = np.array([[b.x - a.x, b.y - a.y, b.heading]]).repeat(n, axis=0)
    lengths = clothoid.cc_lengths_and_turning_at(row, end, unique, sharpness).length
    return [float(lengths[np.searchsorted(unique, p)].min()) for p in peaks]


def _separation_depth(a: Pose, b: Pose, length: float, circles: _Circles, k: int) -> float:
    """A lower bound on how deep every curve from ``a`` to ``b`` no longer than ``length``
    enters circle ``k`` (0 when none is proven).

    Every point ``p`` of such a curve has ``|p - a| + |p - b| <= length``: the curve lies in
    the ellipse with foci ``a``, ``b``.  A line that separates ``a`` from ``b`` is crossed
    by the curve, inside the ellipse, so on the line's chord of it; when that chord is
    within ``d`` of the circle's centre (its ends are: the distance is convex along it),
    the curve comes within ``d`` of the centre and enters the circle by ``rho - d`` at
    least.  The lines through the centre at :data:`SEPARATION_DIRECTIONS` directions are
    tried, the best kept.  The ends may sit off the poses and the length be off by
    :data:`SEPARATION_SLACK` of the scale; the bound allows for both and for rounding."""
    cx, cy, rho = circles.cx[k], circles.cy[k], circles.rho[k]
    ux, uy = b.x - a.x, b.y - a.y
    chord = math.hypot(ux, uy)
    if not math.isfinite(length) or chord == 0.0:
        return 0.0
    scale = 1.0 + math.hypot(a.x, a.y) + math.hypot(b.x, b.y) + length
    slack = SEPARATION_SLACK * scale
    ux, uy = ux / chord, uy / chord
    # The ellipse in its own frame: centre the poses' midpoint, axis along a -> b, half axes
    # big (allowing for the ends' offsets and the length's) and small.
    big = 0.5 * length + 2.0 * slack
    focus = 0.5 * chord
    small2 = max(0.0, big * big - focus * focus)
    mx, my = cx - 0.5 * (a.x + b.x), cy - 0.5 * (a.y + b.y)
    xc, yc = mx * ux + my * uy, -mx * uy + my * ux
    theta = np.arange(SEPARATION_DIRECTIONS) * (math.pi / SEPARATION_DIRECTIONS)
    du, dv = np.cos(theta), np.sin(theta)
    # Signed distances of the poses from each line (a at (-focus, 0), b at (focus, 0)).
    side_a = du * (-yc) - dv * (-focus - xc)
    side_b = du * (-yc) - dv * (focus - xc)
    apart = ((side_a < -slack) & (side_b > slack)) | ((side_a > slack) & (side_b < -slack))
    if not apart.any():
        return 0.0
    # c + s d inside: small2 X^2 + big^2 Y^2 <= big^2 small2, a quadratic in s.
    big2 = big * big
    qa = small2 * du * du + big2 * dv * dv
    qb = small2 * xc * du + big2 * yc * dv
    qc = small2 * xc * xc + big2 * yc * yc - big2 * small2
    disc = qb * qb - qa * qc
    ok = apart & (disc >= 0.0) & (qa > 0.0)
    if not ok.any():
        return 0.0
    root = np.sqrt(np.where(ok, disc, 0.0))
    safe = np.where(ok, qa, 1.0)
    reach = np.maximum(np.abs((-qb - root) / safe), np.abs((-qb + root) / safe))
    best = float(np.min(np.where(ok, reach, np.inf)))
    return max(0.0, rho - best - slack)


def _separated(
    a: Pose, b: Pose, kappas: Sequence[float], sharpness: float, circles: _Circles, near: Any
) -> tuple[int, float] | None:
    """The position in ``circles`` of a circle that every leg of the steps ``kappas`` is
    proven to meet deeper than :data:`SEPARATION_DEPTH` times its tolerance (by
    :func:`_separation_depth` on an upper bound of each step's length; a step without a
    word fails anyway), the most deeply bounded one; None when some step is not proven to
    fail, with that bound.  ``near`` are the positions of the circles to try."""
    if not kappas or not near:
        return None
    lengths = _step_lengths(a, b, kappas, sharpness)
    # The longest leg bounds them all (a larger ellipse contains the smaller ones).
    longest = max((x for x in lengths if math.isfinite(x)), default=_INF)
    if not math.isfinite(longest):
        return None  # no step has a word: the loop finds that as cheaply
    best, best_depth = None, 0.0
    for k in near:
        depth = _separation_depth(a, b, longest, circles, k)
        if depth > SEPARATION_DEPTH * circles.tol[k] and depth > best_depth:
            best, best_depth = k, depth
    return None if best is None else (best, best_depth)


def _stepwise_clothoid(
    a: Pose,
    b: Pose,
    k0: float,
    kappa_max: float,
    sharpness: float,
    steps: int,
    max_iterations: int,
    circles: _Circles,
    where: str,
    names: Any,
    first: Any,
    certify: bool = True,
) -> _LegOutcome:
    """The clothoid stepwise repair.

    First, with ``certify``, the separation certificate (:func:`_separated`): when a circle
    that the initial leg meets cuts across the ellipse that bounds the legs of every step
    (from the steps' lengths alone, no leg built), no step can clear, and the repair fails
    at once with the initial leg as its best attempt.  Otherwise the steps are taken:

    Every leg is a :class:`_LazyEval`: a step whose leg certainly meets a circle by the
    cheap bounds of :func:`_leg_screen` is not measured then, nor a leg those bounds prove
    clear, unless the cut-back needs its margin: so only the last step before the one that
    clears may need its clearance (the cut-back's lower end, and only for a secant point),
    and a failure measures only the steps that could be the least deep attempt (their
    depth bounds in increasing order, until a bound reaches the least depth measured), so
    the attempt kept is the one a scan of every step keeps.  Legs are built once per
    curvature value."""
    delta = (kappa_max - k0) / steps
    if certify and delta != 0.0:
        kappas = _step_kappas(k0, kappa_max, steps, max_iterations)
        cut = _separated(a, b, kappas, sharpness, circles, first.hits)
        if cut is not None:
            k, depth = cut
            at = "kappa_max" if kappas[-1] >= kappa_max else f"kappa {kappas[-1]:.6g}"
            cap = "" if kappas[-1] >= kappa_max else f" (max_iterations={max_iterations})"
            return _LegOutcome(
                first.path,
                (k0,),
                tuple(circles.index[h] for h in first.hits),
                len(kappas),
                0,
                False,
                f"{where} still meets {names(circles.index[k])}: the leg of every one of its "
                f"{len(kappas)} curvature steps up to {at}{cap} must cross that circle, by "
                f"{depth:.6g} at least (their lengths keep them in an ellipse the circle cuts "
                "across): no curvature step within kappa_max and the sharpness bound clears "
                "it (the initial leg is kept as the attempt)",
            )
    built: dict[float, Any] = {}

    def leg(kappa: float) -> Any:
        if kappa not in built:  # a leg may be None (no word with this curvature)
            built[kappa] = _cc_leg(a, b, kappa, sharpness)
        return built[kappa]

    kappa = k0
    ev: Any = first  # does not clear
    # Every attempt after the first, in order: (kappa, its evaluation, depth bound).
    attempts: list[tuple[float, Any, float]] = []
    iterations = refinements = 0
    while True:
        if kappa >= kappa_max or delta == 0.0 or iterations >= max_iterations:
            # The least deep attempt, the earliest of equally deep ones (what a scan in
            # order keeping strictly less deep ones gives), measuring the attempts in
            # order of their depth bounds until no other can be less deep.
            best, best_kappa, best_at = first, k0, -1
            order = sorted(range(len(attempts)), key=lambda n: (attempts[n][2], n))
            for n in order:
                kap, got, bound = attempts[n]
                if (bound, n) > (best.depth, best_at):
                    break  # neither it nor any later one can be less deep
                if (got.depth, n) < (best.depth, best_at):
                    best, best_kappa, best_at = got, kap, n
            remaining = tuple(best.circles.index[k] for k in best.hits)
            worst = max(best.hits, key=lambda k: -best.clearance[k])
            if delta == 0.0:
                why = "(curvature_ratio = 1: the turns start at kappa_max, nothing to raise)"
            elif kappa >= kappa_max:
                why = "with its turns at kappa_max"
            else:
                why = f"after {iterations} steps (max_iterations={max_iterations})"
            return _LegOutcome(
                best.path,
                (best_kappa,),
                remaining,
                iterations,
                refinements,
                False,
                f"{where} still meets {names(best.circles.index[worst])} (depth "
                f"{-best.clearance[worst]:.6g}) {why}: no curvature within kappa_max and "
                "the sharpness bound clears it",
            )
        lo_kappa, lo_eval = kappa, ev
        kappa = min(kappa_max, kappa + delta)
        ev = _LazyEval(leg(kappa), circles)
        iterations += 1
        pen = ev.certain_hits()
        if pen is not None:
            attempts.append((kappa, ev, sum(pen)))
            continue
        if ev.cleared:
            hi_kappa = kappa

            def kappa_at(t: float, lo=lo_kappa, hi=hi_kappa) -> float:
                return min(hi, lo + t * (hi - lo))  # never an ulp past kappa_max

            def at(t: float) -> _LazyEval:
                return _LazyEval(leg(kappa_at(t)), circles)

            xtol = ROOT_TOLERANCE * kappa_max / (hi_kappa - lo_kappa)

            def switch(lo: float, hi: float, lo_ev: Any, hi_ev: Any, tol=xtol) -> Any:
                # Where the shortest word changes from lo_ev's to hi_ev's: from the words'
                # lengths alone (no leg built, no clearance measured).
                from planner.curves import clothoid

                w_lo, w_hi = lo_ev.path.word, hi_ev.path.word

                def gap(t: float) -> float:
                    lengths = clothoid.cc_candidates(a, b, kappa_at(t), sharpness)
                    return lengths.get(w_lo, _INF) - lengths.get(w_hi, _INF)

                return _switch_bracket(gap, lo, hi, tol)

            ev, used = _cut_back(at, lo_eval, ev, xtol, switch)
            refinements += used
            break
        attempts.append((kappa, ev, ev.depth))
    return _LegOutcome(
        ev.path,
        (float(ev.path.kappa_max),),
        (),
        iterations,
        refinements,
        True,
        f"{where}: curvature raised in {iterations} step(s) to kappa {ev.path.kappa_max:.6g} "
        f"({ev.path.word})",
    )


# --------------------------------------------------------------------------------------
# A plan's memo of leg repairs
# --------------------------------------------------------------------------------------


class RepairMemo:
    """Initial legs and leg repairs (Dubins, clothoid) of one plan, kept for its later
    repairs.

    A cooperative plan repairs a UAV's poses again and again with most pose pairs unchanged
    (the curvature-fallback's second attempt through the added waypoints, every separation
    candidate's re-made-safe path, a stretched path's hit): a leg's repair is a function of
    its two poses, the curvatures, the sharpness, the step settings and the inflated
    circles alone (legs are repaired independently), so each is stored under the bit
    patterns of exactly those inputs, with the obstacles' names that its reason quotes.  A
    value found is the value that would be computed; only the leg's index and the leg
    named at the head of its reason are the caller's.  A repair therefore returns the same
    with or without a memo, whatever other repairs share it (the tests check it).

    Create one per plan and pass it to its :func:`initial_legs` and
    :func:`repair_with_curvature` calls.
    """

    __slots__ = ("_initial", "_legs")

    def __init__(self) -> None:
        # key -> the leg, or the ValueError message of a pair no word joins
        self._initial: dict[bytes, tuple[Any, str]] = {}
        # key -> (the leg's repair, the ``where`` its reason starts with)
        self._legs: dict[tuple[bytes, str, str, int, int], tuple[LegRepair, str]] = {}


def _pair_key(family: str, a: Pose, b: Pose, k0: float, sharpness: float | None) -> bytes:
    """The bit patterns of what an initial leg is a function of (the family by name)."""
    values = (
        a.x,
        a.y,
        a.heading,
        b.x,
        b.y,
        b.heading,
        k0,
        math.nan if sharpness is None else sharpness,
    )
    return family.encode() + np.array(values, dtype=float).tobytes()


def _circles_key(circles: _Circles, obstacles: Sequence[Any]) -> tuple[bytes, str]:
    """The inflated circles' bit patterns and the obstacles' names (reasons quote them)."""
    nums = np.array((*circles.cx, *circles.cy, *circles.rho), dtype=float).tobytes()
    return nums, "|".join(type(o).__name__ for o in obstacles)


def _initial_leg(family: str, a: Pose, b: Pose, k0: float, sharpness: float | None) -> Any:
    """One initial leg (Dubins, clothoid); ValueError when no clothoid word joins them."""
    if family == "dubins":
        return dubins.shortest(a, b, 1.0 / k0)
    from planner.curves import clothoid

    return clothoid.cc_path(a, b, k0, sharpness)


def _memo_initial(
    memo: RepairMemo | None, family: str, a: Pose, b: Pose, k0: float, sharpness: float | None
) -> Any:
    if memo is None:
        return _initial_leg(family, a, b, k0, sharpness)
    key = _pair_key(family, a, b, k0, sharpness)
    found = memo._initial.get(key)
    if found is None:
        try:
            found = (_initial_leg(family, a, b, k0, sharpness), "")
        except ValueError as exc:
            found = (None, str(exc))
        memo._initial[key] = found
    if found[1]:
        raise ValueError(found[1])
    return found[0]


# --------------------------------------------------------------------------------------
# Public functions
# --------------------------------------------------------------------------------------


def start_curvatures(
    poses: Sequence[Pose],
    family: str,
    kappa_max: float,
    *,
    curvature_ratio: float = DEFAULT_CURVATURE_RATIO,
    steps: int = DEFAULT_CURVATURE_STEPS,
) -> tuple[float, ...]:
    """The curvature each leg's turns start at in the curvature method.

    ``curvature_ratio * kappa_max`` for every leg, except that a Dubins leg whose shortest
    path there loops (turns through more than :data:`LOOP_TURNING_EXCESS` more than its
    shortest path at ``kappa_max``) starts at the first of the repair's curvature steps whose
    shortest path does not (:data:`LOOP_FREE_START_RULE`); ``kappa_max`` itself never loops
    by this test.  Clothoid legs keep ``curvature_ratio * kappa_max``: their loops come from
    the sharpness bound as much as from the peak curvature (the CC paths of the chapter's
    ``two_uav_ph`` poses loop at ``kappa_max`` too), and PH legs have no turn curvature.

    Parameters
    ----------
    poses : sequence of Pose
        At least two.
    family : {"dubins", "clothoid", "ph"}
    kappa_max : float
        > 0.
    curvature_ratio : float
        In ``(0, 1]``.
    steps : int
        The repair's number of curvature steps from ``curvature_ratio * kappa_max`` to
        ``kappa_max`` (>= 1).

    Returns
    -------
    tuple of float
        One per leg (``len(poses) - 1``), each in ``[curvature_ratio * kappa_max,
        kappa_max]``.
    """
    poses = _check_poses(poses)
    check_family(family)
    kappa_max = positive_number("kappa_max", kappa_max)
    ratio = _check_ratio(curvature_ratio)
    steps = _check_int("steps", steps, 1)
    return _start_curvatures(poses, family, ratio * kappa_max, kappa_max, steps)


def _start_curvatures(
    poses: Sequence[Pose], family: str, k0: float, kappa_max: float, steps: int
) -> tuple[float, ...]:
    """:func:`start_curvatures` on checked input."""
    pairs = list(zip(poses[:-1], poses[1:], strict=True))
    if family != "dubins" or k0 == kappa_max:
        return tuple(k0 for _ in pairs)
    delta = (kappa_max - k0) / steps
    out = []
    for a, b in pairs:
        turning = dubins.shortest_length_and_turning(a, b, 1.0 / k0)[1]
        k = k0
        # No path turning through at most LOOP_TURNING_EXCESS can exceed another by more.
        if turning > LOOP_TURNING_EXCESS:
            least = dubins.shortest_length_and_turning(a, b, 1.0 / kappa_max)[1]
            if turning > least + LOOP_TURNING_EXCESS:
                k = kappa_max
                # The steps' curvatures exactly as the stepwise repair forms them.
                for j in range(1, steps):
                    kj = k0 + j * delta
                    t = dubins.shortest_length_and_turning(a, b, 1.0 / kj)[1]
                    if t <= least + LOOP_TURNING_EXCESS:
                        k = kj
                        break
        out.append(k)
    return tuple(out)


def initial_legs(
    poses: Sequence[Pose],
    family: str,
    kappa_max: float,
    *,
    curvature_ratio: float = DEFAULT_CURVATURE_RATIO,
    sharpness_max: float | None = None,
    memo: RepairMemo | None = None,
    steps: int = DEFAULT_CURVATURE_STEPS,
) -> tuple[Any, ...]:
    """The curvature method's initial flyable legs, one per consecutive pose pair.

    Parameters
    ----------
    poses : sequence of Pose
        At least two.
    family : {"dubins", "clothoid", "ph"}
    kappa_max : float
        The UAV's maximum curvature (> 0).
    curvature_ratio : float
        In ``(0, 1]``: the turns use ``curvature_ratio * kappa_max``.  Dubins: the shortest
        path with radius ``1 / (curvature_ratio * kappa_max)``, or with the start curvature
        of :func:`start_curvatures` where that loops; clothoid:
        :func:`~planner.curves.clothoid.cc_path` with that arc curvature.  PH: not used —
        the legs of :func:`planner.heuristics.ph_chain.continuous_chain` (curvature-
        continuous and flyable), whose curvature is changed through the end-derivative
        magnitudes.
    sharpness_max : float, optional
        Clothoid only (a ``ValueError`` for the others): bound on ``|dkappa/ds|``, default
        :func:`~planner.heuristics.legs.default_sharpness_max`.
    memo : RepairMemo, optional
        Dubins, clothoid: legs built before (by this or :func:`repair_with_curvature`) are
        taken from it, new ones stored; the legs are the same with or without it.
    steps : int
        The repair's curvature steps (>= 1), which :func:`start_curvatures` picks from.

    Returns
    -------
    tuple of Path

    Raises
    ------
    ValueError
        On bad input, or when no clothoid word joins two poses at that curvature.
    """
    poses = _check_poses(poses)
    check_family(family)
    kappa_max = positive_number("kappa_max", kappa_max)
    ratio = _check_ratio(curvature_ratio)
    sharpness = _check_sharpness(family, sharpness_max, kappa_max)
    if memo is not None and not isinstance(memo, RepairMemo):
        raise ValueError(f"memo must be a RepairMemo, got {type(memo).__name__}")
    steps = _check_int("steps", steps, 1)
    if family == "ph":
        from planner.heuristics import ph_chain

        return tuple(ph_chain.continuous_chain(poses, kappa_max).path.segments)
    starts = _start_curvatures(poses, family, ratio * kappa_max, kappa_max, steps)
    return _initial_legs_at(poses, family, starts, sharpness, memo)


def _initial_legs_at(
    poses: Sequence[Pose],
    family: str,
    starts: Sequence[float],
    sharpness: float | None,
    memo: RepairMemo | None,
) -> tuple[Any, ...]:
    """:func:`initial_legs` (Dubins, clothoid) on checked input, each leg at its start
    curvature (:func:`_start_curvatures`)."""
    pairs = list(zip(poses[:-1], poses[1:], strict=True))
    out = []
    for i, ((a, b), k) in enumerate(zip(pairs, starts, strict=True)):
        try:
            out.append(_memo_initial(memo, family, a, b, k, sharpness))
        except ValueError as exc:
            raise ValueError(f"leg {i} (pose {i} -> {i + 1}): {exc}") from None
    return tuple(out)


def repair_with_curvature(
    uav_id: str,
    poses: Sequence[Pose],
    family: str,
    kappa_max: float,
    safety_radius: float,
    obstacles: Sequence[Any],
    *,
    curvature_ratio: float = DEFAULT_CURVATURE_RATIO,
    sharpness_max: float | None = None,
    max_iterations: int = DEFAULT_MAX_ITERATIONS,
    steps: int = DEFAULT_CURVATURE_STEPS,
    strategy: str = "stepwise",
    memo: RepairMemo | None = None,
) -> CurvatureRepair:
    """The safety-circle algorithm for one UAV: every leg that hits an obstacle gets more
    curvature until it clears (see the module docstring for each family).

    Parameters
    ----------
    uav_id : str
        Named in the reasons.
    poses : sequence of Pose
        The UAV's poses (free headings already filled); they never move.
    family : {"dubins", "clothoid", "ph"}
    kappa_max, safety_radius : float
        The UAV's maximum curvature and safety radius (> 0).
    obstacles : sequence
        Anything with ``.safety_circle``.
    curvature_ratio : float
        In ``(0, 1]``; the initial turns' share of ``kappa_max`` (Dubins, clothoid).
    sharpness_max : float, optional
        Clothoid only: the bound on ``|dkappa/ds|``.
    max_iterations : int
        Curvature steps per leg at most (>= 1).
    steps : int
        Number of equal curvature steps from ``curvature_ratio * kappa_max`` to
        ``kappa_max`` (>= 1).
    strategy : {"stepwise", "shortest"}
        Dubins only: the textbook step-by-step increase (default), or the least-length
        clearing leg over a refined grid of the radius box.
    memo : RepairMemo, optional
        Dubins, clothoid: legs repaired before with the same inputs (any UAV, any leg
        index) are taken from it, new ones stored (one memo per plan); the result is the
        same with or without it.  PH ignores it.

    Returns
    -------
    CurvatureRepair
        ``cleared=False`` with a reason naming the leg and the obstacle when no curvature
        within the bound clears it; the legs are then the best attempts: the least deep
        step's leg (least total penetration among the steps).  Exception: a Dubins
        (stepwise) or clothoid leg whose failure the separation certificate proves before
        any step is built (every step's leg must cross one circle) keeps its initial leg:
        its ``LegRepair`` has ``path is initial``, ``parameters`` the initial curvatures
        (``(curvature_ratio * kappa_max,)`` for a clothoid, one per arc for Dubins),
        ``remaining`` the obstacles the initial leg meets, ``refinements == 0``, and
        ``steps`` the number of curvature steps the certificate covers (``steps``, or
        fewer when ``max_iterations`` caps them), none of which was built.
    """
    if not isinstance(uav_id, str):
        raise ValueError(f"uav_id must be a string, got {uav_id!r}")
    poses = _check_poses(poses)
    check_family(family)
    kappa_max = positive_number("kappa_max", kappa_max)
    r = positive_number("safety_radius", safety_radius)
    ratio = _check_ratio(curvature_ratio)
    sharpness = _check_sharpness(family, sharpness_max, kappa_max)
    max_iterations = _check_int("max_iterations", max_iterations, 1)
    steps = _check_int("steps", steps, 1)
    if strategy not in STRATEGIES:
        raise ValueError(f"strategy must be one of {', '.join(STRATEGIES)}, got {strategy!r}")
    if strategy != "stepwise" and family != "dubins":
        raise ValueError(f"strategy {strategy!r} applies to the dubins family only, not {family!r}")
    try:
        obstacles = tuple(obstacles)
    except TypeError:
        raise ValueError(f"obstacles must be a sequence, got {obstacles!r}") from None
    if memo is not None and not isinstance(memo, RepairMemo):
        raise ValueError(f"memo must be a RepairMemo, got {type(memo).__name__}")
    circles = _inflated(obstacles, r)

    if family == "ph":
        return _repair_ph(uav_id, poses, kappa_max, r, obstacles)

    def names(j: int) -> str:
        return _obstacle_name(obstacles, j)

    starts = _start_curvatures(poses, family, ratio * kappa_max, kappa_max, steps)
    initial = _initial_legs_at(poses, family, starts, sharpness, memo)
    settings = _circles_key(circles, obstacles) if memo is not None else None
    repairs: list[LegRepair] = []
    for i, (a, b) in enumerate(zip(poses[:-1], poses[1:], strict=True)):
        k0 = starts[i]
        where = f"{uav_id} leg {i} (pose {i} -> {i + 1})"
        key = None
        if memo is not None and settings is not None:
            pair = _pair_key(family, a, b, k0, sharpness)
            key = (
                pair + np.array([kappa_max]).tobytes() + settings[0],
                settings[1],
                strategy,
                steps,
                max_iterations,
            )
            found = memo._legs.get(key)
            if found is not None:
                rep, was = found
                # Only the index and the leg the reason names are this call's.
                text = where + rep.reason[len(was) :] if rep.reason else ""
                repairs.append(replace(rep, index=i, reason=text))
                continue
        if family == "dubins":
            near = _near_segment(circles, a, b, 4.0 / k0)
            first = _screen_dubins(_DubinsMeter(a, b, near), initial[i])
        else:
            near = circles
            first = _LazyEval(initial[i], near)
        hits = tuple(near.index[k] for k in first.hits)
        if not hits:
            params = _arc_curvatures(initial[i]) if family == "dubins" else (k0,)
            repairs.append(LegRepair(i, initial[i], initial[i], params, (), (), 0, 0, True, ""))
            if key is not None and memo is not None:
                memo._legs[key] = (repairs[-1], where)
            continue
        if family == "dubins" and strategy == "shortest":
            out = _shortest_dubins(a, b, k0, kappa_max, near, where, names)
        elif family == "dubins":
            out = _stepwise_dubins(
                a, b, k0, kappa_max, steps, max_iterations, near, where, names, first
            )
        else:
            out = _stepwise_clothoid(
                a, b, k0, kappa_max, sharpness, steps, max_iterations, near, where, names, first
            )
        repairs.append(
            LegRepair(
                i,
                initial[i],
                out.path,
                out.parameters,
                hits,
                out.remaining,
                out.steps,
                out.refinements,
                out.cleared,
                out.reason,
            )
        )
        if key is not None and memo is not None:
            memo._legs[key] = (repairs[-1], where)
    return _assemble(repairs)


def _assemble(repairs: list[LegRepair]) -> CurvatureRepair:
    from planner.curves.path import Chain

    legs = tuple(rep.path for rep in repairs)
    cleared = all(rep.cleared for rep in repairs)
    failed = [rep.reason for rep in repairs if not rep.cleared]
    done = [rep.reason for rep in repairs if rep.cleared and rep.reason]
    reason = "; ".join(failed if failed else done)
    return CurvatureRepair(
        path=Chain(legs),
        legs=legs,
        cleared=cleared,
        iterations=sum(rep.steps for rep in repairs),
        reason=reason,
        leg_repairs=tuple(repairs),
    )


# --------------------------------------------------------------------------------------
# PH: the end-derivative magnitudes (planner.heuristics.ph_chain)
# --------------------------------------------------------------------------------------


def _ph_hits(curves: Sequence[Any], obstacles: tuple, r: float) -> list[tuple[int, ...]]:
    """Per PH leg, the obstacles it meets (exact: :mod:`planner.heuristics.ph_chain`'s
    closed-form minimum distance from the critical points of ``|r(t) - c|^2``), deeper
    than :data:`HIT_TOLERANCE`."""
    from planner.heuristics import ph_chain

    out: list[set[int]] = [set() for _ in curves]
    for hit in ph_chain.leg_hits(curves, obstacles, r):
        # The inflated radius R + r, as leg_hits measures the clearance against it.
        rho = float(obstacles[hit.obstacle_index].safety_circle.radius) + r
        if hit.clearance < -HIT_TOLERANCE * max(1.0, rho):
            out[hit.leg].add(hit.obstacle_index)
    return [tuple(sorted(h)) for h in out]


def _repair_ph(
    uav_id: str, poses: tuple[Pose, ...], kappa_max: float, r: float, obstacles: tuple
) -> CurvatureRepair:
    """PH legs: :func:`~planner.heuristics.ph_chain.clear_by_speeds` on the continuous,
    flyable chain.  A leg's ``steps`` is 1 when its speeds changed (one NLP solve changes
    them all at once), so ``iterations`` counts the legs whose shape was changed."""
    from planner.heuristics import ph_chain

    chain = ph_chain.continuous_chain(poses, kappa_max)
    legs0 = tuple(chain.path.segments)
    hits0 = _ph_hits(legs0, obstacles, r)
    if not any(hits0):
        repairs = [
            LegRepair(i, leg, leg, tuple(chain.speeds[i]), (), (), 0, 0, True, "")
            for i, leg in enumerate(legs0)
        ]
        return _assemble(repairs)
    fixed = ph_chain.clear_by_speeds(chain, kappa_max, obstacles, r)
    legs1 = tuple(fixed.path.segments)
    hits1 = _ph_hits(legs1, obstacles, r)
    repairs = []
    for i, (leg0, leg1) in enumerate(zip(legs0, legs1, strict=True)):
        changed = tuple(fixed.speeds[i]) != tuple(chain.speeds[i])
        where = f"{uav_id} leg {i} (pose {i} -> {i + 1})"
        if hits1[i]:
            names = ", ".join(_obstacle_name(obstacles, j) for j in hits1[i])
            reason = f"{where} still meets {names}: {fixed.reason}"
        elif changed or hits0[i]:
            before = ", ".join(f"{v:.6g}" for v in chain.speeds[i])
            after = ", ".join(f"{v:.6g}" for v in fixed.speeds[i])
            reason = f"{where}: end-derivative magnitudes ({before}) -> ({after})"
        else:
            reason = ""
        repairs.append(
            LegRepair(
                i,
                leg0,
                leg1,
                tuple(fixed.speeds[i]),
                hits0[i],
                hits1[i],
                int(changed),
                0,
                not hits1[i],
                reason,
            )
        )
    out = _assemble(repairs)
    if not fixed.cleared and out.cleared:
        # ph_chain judges the chain as a whole (curvature bound, continuity at the joints):
        # a chain clear of obstacles that broke one of those is not a success.
        return CurvatureRepair(
            out.path, out.legs, False, out.iterations, f"{uav_id}: {fixed.reason}", out.leg_repairs
        )
    return out
