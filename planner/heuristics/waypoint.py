"""The intermediate-waypoint algorithm (DESIGN.md, "The problem"; Tsourdos et al. 2011, §4.3).

A path that hits an obstacle enters the obstacle's *inflated circle* ``Circle(C, R + r)``
(its safety circle grown by the UAV's safety radius ``r``) at X1 and leaves it at X2.  The
line through the centre ``C`` orthogonal to the chord X1X2 meets the inflated circle at two
points, ``M`` (left of X1 -> X2) and ``N`` (right of it).  The waypoint is the one on the side
*opposite* to the centre: a centre left of X1 -> X2 gives ``N`` (the path passes the obstacle
on the right), a centre right of it gives ``M``.  Its heading is parallel to X1 -> X2, which
is the tangent of the inflated circle there, and the leg through it is re-planned in the same
family.  Clusters of obstacles need repeated rounds, until no intersection remains or a round
limit is reached.

Choices this module makes where the chapter is silent (each is recorded in the waypoint's
``note`` and in the :class:`~planner.plan.AddedWaypoint` reason):

* **Centre on the chord** (within :data:`SIDE_TOLERANCE`): both candidates are equally far.
  The waypoint goes to the side of the path's deepest point, which keeps the side on which
  the path was already passing (its current turning); when that point is on the chord too (a
  straight path through the centre) it goes to the **right**, a fixed convention (the
  right-hand passing rule of air traffic).
* **Waypoint inside another inflated circle** (``push="inside"``, the chapter's rule): it is
  moved outward along the same line (away from ``C``) to where that circle's boundary
  crosses the line, in closed form (the larger root of ``|C + s u - C_j|^2 = rho_j^2``); the
  circles are visited again until the point is clear of all of them.  A ray leaves each
  (convex) circle at most once, so this ends after at most one move per circle.
* **Clusters** (``push="cluster"``, the default): a waypoint just outside a neighbouring
  circle of a cluster, with its heading pointing into it, leaves a leg no room to turn
  away.  So the waypoint is moved outward along the same line until the line through it
  parallel to X1X2 supports the whole cluster (the circles linked to the hit one by
  overlaps, and the cluster of any circle it lands in): the supporting distance of circle
  ``k`` is ``u . (C_k - C) + rho_k``, in closed form, beyond the ray's exit from circle
  ``k``, so the point also ends clear of every circle.
* **A path that starts or ends inside the circle** has X1 (X2) at its own start (end), inside
  the circle; the chord then runs from that end point, and the construction is unchanged.
  :func:`repair_with_waypoints` never needs it: a pose of the UAV inside an inflated circle
  (a scenario waypoint) cannot be cleared by any path through it, so the repair stops at once
  with ``cleared=False`` and says which pose and obstacle.
* **Re-planning next to the waypoint.**  At the waypoint ``W`` the inflated circle (or, if
  ``W`` was moved outward, the circle about ``C`` through ``W``) is tangent to the new
  heading, with ``C`` at distance ``rho_w = |W - C|`` to the side the path wraps around.  A
  leg whose turn into (out of) ``W`` bends toward ``C`` more sharply than ``1 / rho_w`` dips
  into the circle right next to ``W``; one that bends at most that sharply stays outside (a
  curve of curvature ``<= 1 / rho_w`` tangent to a circle from outside, turning the same way
  by less than a half turn, cannot enter it).  So each new leg is chosen among candidates:

  - **Dubins**: every word with all radii ``1 / kappa_max``, and every word whose arc
    adjacent to ``W`` turns toward ``C`` with that arc's radius set to ``rho_w`` (when
    ``rho_w > 1 / kappa_max``): the arc's centre is then exactly ``C``, so the leg hugs the
    circle (clearance exactly zero when ``W`` is on the inflated circle).  When
    ``rho_w <= 1 / kappa_max`` the minimum-radius arc already encloses the circle.
  - **Clothoid**: :func:`~planner.curves.clothoid.cc_path` with ``kappa_max`` and with the
    curvature bounds ``f / rho_w`` of :data:`CURVATURE_LADDER` below ``kappa_max`` (both
    turns of the leg get the bound; the sharpness bound is the builder's).
  - **PH**: :func:`~planner.curves.ph.shortest_flyable` with ``kappa_max`` and, likewise,
    with the bounds of :data:`CURVATURE_LADDER`; at each bound, where that quintic cannot
    fly or the PH quintics along the shortest Dubins path at the bound are more than
    :data:`PH_WAYPOINT_FOLLOW_GAIN` shorter than it (it loops), those instead
    (:data:`PH_WAYPOINT_FOLLOW_RULE`), unless one of their joints is inside an inflated
    circle.  Such a leg is one leg of the repair between its real poses (a later round
    that hits it re-plans it between them); in the result its joints are poses and its
    pieces legs (the joints are not added waypoints).

  Candidates are ranked flyable first, then clear of the obstacle being repaired, then
  entering the fewest other inflated circles, then the shortest.  Dubins candidates'
  lengths are all computed (closed forms) and they are judged in length order, the first
  fully clear one ending the search (only the circles that a path of the candidate's
  length could reach are measured: a point of a path of length ``L`` from ``a`` to ``b``
  lies in the ellipse ``|p - a| + |p - b| <= L``); clothoid and PH candidates are built
  tightest bound first and the first fully clear one ends the search (each one built and
  judged once per repair), except that a PH leg with the hugging bound ``1 / rho_w`` is
  built first and taken when it is fully clear and within :data:`PH_HUG_SLACK` of the
  Dubins length at ``kappa_max`` (:data:`PH_HUG_RULE`: PH legs are costly, and the one at
  ``kappa_max`` often dips into the circle next to the waypoint).  Obstacles a new leg
  still hits are left to later rounds.
* **The other candidate**: when the chapter's side gives no pair of flyable legs clear of
  the obstacle, the waypoint on the other side is tried too and the better pair taken;
  not when the chapter's legs are no longer than the straight lines through any point of
  the other waypoint's ray (no legs there could beat them), nor than the shortest Dubins
  legs at ``kappa_max`` through it where it is first placed (:data:`OTHER_SIDE_RULE`).
* **Legs that loop** (:data:`LOOP_FREE_WAYPOINT_RULE`): where the shortest Dubins legs at
  ``kappa_max`` through the chapter's waypoint turn more than half a turn beyond the leg's
  own shortest path (its heading, parallel to X1X2, leaves no room to turn), the waypoint is
  slid along the inflated circle (tangent, same side) by steps of
  :data:`WAYPOINT_SLIDE_STEP` to the nearest step without the loop, then on to the nearest
  local minimum of those legs' length; the chapter's is placed too when the slid one's legs
  are not clean.
* **Outward search, PH legs that cannot fly** (:data:`PH_UNFLYABLE_RULE`): the outward
  search's probes of a leg skip building its PH candidates when a branch and bound over
  their speeds proves none of the leg's quintics flyable (the probe's answer is the same:
  no flyable candidate); the leg finally chosen is built as usual.  A proof, so the plans
  are those without it, and no note records it.
* **Adjusting a waypoint** (step (vii) of the chapter's loop, "adjust the waypoint and
  repeat"): when the hit lies on a leg that ends at a waypoint added for the same cluster,
  moving that waypoint further outward along its own line (by the hit's depth) is weighed
  against inserting a new one, and the better pair of legs wins.  A leg that still dips
  into the cluster next to its waypoint is so answered without a second waypoint crowding
  the first.
* **Stopping**: after ``max_rounds`` rounds, or after :data:`NO_PROGRESS_ROUNDS` rounds
  without a better attempt (fewer hits, then shallower), the best attempt is returned with
  ``cleared=False`` and the reason.

Hits are found by the verifier's own arithmetic (:func:`~planner.heuristics.conflicts.
obstacle_hits`).  A closed-form screen (exact on lines and arcs; on clothoids and PH quintics
sampled, with every near miss refined to its minimum, and certain elsewhere by the distance's
Lipschitz bound) ranks the candidate legs and lets a path it finds clear skip the verifier.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from planner.curves.path import Arc, Chain
from planner.geometry import Pose, positive_number
from planner.heuristics.clearance import (
    ROUNDING_MARGIN,
    SCREEN_MARGIN,
    clearances,
    dubins_pieces,
    line_arc_distances,
)
from planner.heuristics.conflicts import ObstacleHit, obstacle_hits
from planner.heuristics.curvature import LOOP_TURNING_EXCESS
from planner.heuristics.legs import Leg, LegBuilder, flyable_length_lower_bound
from planner.plan import AddedWaypoint
from planner.safety import CLEARANCE_TOLERANCE

#: The centre lies on the chord X1X2 when its distance to the chord's line is below this,
#: times ``max(1, R + r)``.  X1 and X2 are located by the verifier to ~1e-10 relative, so a
#: centre that close to the chord is on it as far as the data can tell.
SIDE_TOLERANCE = 1e-9
#: A chord X1X2 shorter than this, times ``max(1, R + r)``, has no direction (a path that
#: enters and leaves at one point); the construction is then undefined.
CHORD_TOLERANCE = 1e-12
#: Two positions closer than this, times ``max(1, |p|)``, are one point: a waypoint there
#: would make an empty leg and no progress.  The tolerance of chain joints.
COINCIDENT_TOLERANCE = 1e-9

#: The repair stops when this many rounds in a row found no attempt better than the best
#: so far (fewer hits, then shallower): the rounds are then only adding detours.
NO_PROGRESS_ROUNDS = 4
#: Clothoid and PH legs next to a waypoint at distance ``rho_w`` from the centre are also
#: tried with the curvature bounds ``f / rho_w`` for these ``f`` (those below ``kappa_max``):
#: ``f = 1`` keeps the turn next to the waypoint outside the inflated circle, the gentler
#: ones change which word is shortest.
CURVATURE_LADDER = (1.0, 0.75, 0.5)
#: PH legs are costly to build (a search over the quintic's end speeds), and next to a
#: waypoint the leg at ``kappa_max`` often turns into the circle where the hugging one, with
#: the bound ``CURVATURE_LADDER[0] / rho_w``, stays outside.  So the hugging PH leg is built
#: first, and taken without building the one at ``kappa_max`` when it is flyable, clear of
#: every circle and at most this fraction longer than the Dubins path at ``kappa_max``: no
#: flyable leg is shorter than that path, so the leg at ``kappa_max`` could have been at
#: most this much shorter (0.25%: the PH legs at ``kappa_max`` of the chapter's scenarios
#: come within 0.01-0.3% of that bound, the hugging ones within 0.01-0.2% when clean).
PH_HUG_SLACK = 2.5e-3
#: A PH candidate leg next to a waypoint (:data:`PH_WAYPOINT_FOLLOW_RULE`) is the Dubins
#: follower instead of the single shortest quintic only when it is shorter than that by more
#: than this fraction: its joints become poses of the path, which the cooperative loop's
#: curvature-continuous re-fit and its stretch must then pass through, so a follower a few
#: percent shorter is not worth them (two_uav_ph: followers ~0.2-0.6% shorter leave UAV2
#: no stretch by speeds to the reference); where no single quintic flies but a loop the
#: follower is several times shorter (two_uav_polygons UAV1: 4 pieces instead of a detour).
PH_WAYPOINT_FOLLOW_GAIN = 0.1
#: What a PH candidate leg next to an added waypoint is, in words; recorded with the PH
#: waypoint plans' options.
PH_WAYPOINT_FOLLOW_RULE = (
    "a PH candidate leg next to an added waypoint with curvature bound kappa (kappa_max or "
    "one of the ladder's) is the shortest PH quintic within kappa, or, when that is not "
    "flyable (within kappa_max) or when the follower below is more than "
    f"{PH_WAYPOINT_FOLLOW_GAIN:.0%} shorter than it, the PH quintics (default end-derivative "
    "magnitudes) along the shortest Dubins path of radius 1 / (0.95 kappa) (0.9, 0.8, 0.7, "
    "0.6 if a piece exceeds kappa), one per straight and per at most 45 degrees of arc, "
    "when they are within kappa and none of their joints is inside an inflated circle; "
    "the joints become poses of the path (not added waypoints)"
)
#: What :data:`PH_HUG_SLACK` does, in words; recorded with the PH waypoint plans' options.
PH_HUG_RULE = (
    "a PH leg next to an added waypoint is first built with the curvature bound that hugs "
    "the inflated circle (1 / the waypoint's distance from the centre, when below "
    "kappa_max, and when the shortest Dubins path at that bound is at most "
    f"{PH_HUG_SLACK:.2%} longer than the one at kappa_max) and taken when it is flyable, "
    f"enters no inflated circle and is at most {PH_HUG_SLACK:.2%} longer than the shortest "
    "Dubins path at kappa_max; otherwise the ladder runs as for clothoids: the bounds from "
    "kappa_max down, the first flyable leg entering no inflated circle taken, else the "
    "best by (flyable, clear of the obstacle, fewest other circles, length)"
)
#: When the other candidate is tried (:func:`_insert_options`), in words.
OTHER_SIDE_RULE = (
    "the waypoint on the other side is tried only when the chapter's side gives no "
    "flyable legs clear of every circle, or when its legs are longer than both the straight "
    "lines through any point farther out along the other waypoint's line (a bound) and the "
    "shortest Dubins legs at kappa_max through the other waypoint where it is first placed "
    "(a heuristic: farther out, where its outward search would move it, or slid along the "
    "circle by the loop-free waypoint rule, it is not tried)"
)
#: LOOP_FREE_WAYPOINT_RULE: the legs through a waypoint "loop" when their shortest Dubins
#: paths at ``kappa_max`` turn through more than this many radians more than the shortest
#: Dubins path of the leg being repaired (the curvature method's test of a loop,
#: :data:`~planner.heuristics.curvature.LOOP_TURNING_EXCESS`: half a turn tells going round
#: the long way, or a full extra turn, from passing the obstacle on one side).
WAYPOINT_LOOP_EXCESS = LOOP_TURNING_EXCESS
#: LOOP_FREE_WAYPOINT_RULE slides a looping waypoint along the inflated circle in steps of
#: this angle (2.5 degrees: the legs' lengths change by a few tenths of a percent of the
#: circle's circumference a step, and a loop that appears at the chapter's place vanishes
#: within a step or two of it in the chapter's scenarios) ...
WAYPOINT_SLIDE_STEP = math.pi / 72
#: ... and at most this far either way (a quarter turn: farther, the waypoint's heading
#: would point back across the chord X1X2 it replaces).
WAYPOINT_SLIDE_LIMIT = math.pi / 2
#: Where the waypoint goes when the legs through the chapter's loop, in words; recorded with
#: the waypoint plans' options.
LOOP_FREE_WAYPOINT_RULE = (
    "when the shortest Dubins legs at kappa_max through the chapter's waypoint (after its "
    "cluster push) turn through more than half a turn more than the shortest Dubins path "
    "of the leg it repairs (a loop: the heading parallel to X1X2 leaves no room to turn "
    "there), the waypoint is slid along the inflated circle, on the same side: placed as "
    "for the chord X1X2 turned by the smallest multiple of "
    f"{math.degrees(WAYPOINT_SLIDE_STEP):g} degrees (either way, up to "
    f"{math.degrees(WAYPOINT_SLIDE_LIMIT):g}; of two, the one with the shorter Dubins legs) "
    "at which those legs do not loop, then on by such steps that way while the next one's "
    "legs do not loop and are shorter (the nearest local minimum of their length), tangent "
    "to the circle there with the turned chord's heading; its legs are then chosen, and it "
    "is moved outward, as the chapter's would be, "
    "and the chapter's waypoint is placed too when the slid one's legs are not clean (the "
    "better taken)"
)
#: How the PH outward search skips legs that cannot fly, in words (a proof, so the plans are
#: those without it; :func:`_no_flyable_ph`).
PH_UNFLYABLE_RULE = (
    "the outward search's probes of a PH leg (how clear its best flyable candidate is) do "
    "not build its candidates (kappa_max and the ladder's bounds) when the Dubins follower "
    "of none of the bounds is within it and a branch and bound "
    "over the speeds every one of them searches proves that no PH quintic of the leg's "
    "four Hermite branches is flyable there: the probe then counts no flyable candidate, "
    "as building them would; the leg chosen where the waypoint ends up is still built and "
    "judged as usual"
)
#: The outward search (:func:`_outward_search`): a waypoint whose legs still enter the
#: obstacle is moved outward along its line, first by the depth of the cut (at least
#: OUTWARD_FIRST_STEP * rho), each next step twice as long, at most OUTWARD_LIMIT * rho
#: beyond where it was, then the smallest clearing offset is found to OUTWARD_TOLERANCE * rho
#: (a millionth of the circle: the legs change by far less than any tolerance that matters
#: to their length); OUTWARD_MAX_EVALUATIONS pairs of legs at most per search.
OUTWARD_FIRST_STEP = 0.05
OUTWARD_LIMIT = 4.0
OUTWARD_TOLERANCE = 1e-6
OUTWARD_MAX_EVALUATIONS = 40
#: The bracketing gives up after this many steps in a row that raised the legs' clearance by
#: less than OUTWARD_GAIN * rho: the cut does not come from where the waypoint is (a pose of
#: the leg too close to the obstacle, or a leg that must loop through it).
OUTWARD_STALL_STEPS = 2
OUTWARD_GAIN = 1e-3
#: For Dubins legs, after this many points in a row on the same side of the offset sought
#: the next point bisects the bracket: a clearance that is flat or kinked there (a leg that
#: touches the circle elsewhere, a change of word) would otherwise let the secant creep and
#: spend the evaluations; bisection halves the bracket whatever the clearance does.
OUTWARD_SECANT_STREAK = 2
#: Clothoid and PH legs are built by numerical searches (``cc_path`` ~0.2 ms,
#: ``ph.shortest_flyable`` 2-20 ms a leg, up to four bounds a leg), so their outward search
#: (:func:`_built_search`) stops at this coarser tolerance, times ``rho``: the waypoint is
#: then at most ``OUTWARD_BUILT_TOLERANCE * rho`` farther out than an offset found not to
#: clear, and its legs are always those of a point found clear (by the legs chosen there).
#: Where the legs' words stay the same their length moves with the waypoint about as fast
#: as it does (a straight leg's exactly), so the path is longer than at the smallest
#: clearing offset by ~1e-4 of the circle at most; its secant mostly lands far closer (the
#: chapter's plans are unchanged to 6 digits from the search to 1e-6).
OUTWARD_BUILT_TOLERANCE = 1e-4
#: A pose's heading is tangent to a circle about a centre when the cosine between the heading
#: and the direction to the centre is below this: the waypoints this module places are
#: tangent to rounding (their heading is parallel to X1X2, orthogonal to their line).
TANGENT_TOLERANCE = 1e-9
#: Two answers to a hit whose paths' lengths agree to this, relative, are equally long (two
#: constructions of one path differ by rounding): the one without a new waypoint is taken.
LENGTH_TIE_TOLERANCE = 1e-9
#: How far :func:`intermediate_waypoint` moves a waypoint outward (see its ``push``).
PUSH_RULES = ("cluster", "inside")

_TAU = 2.0 * math.pi
#: numpy's and math's ``hypot`` and ``arctan2`` differ in the last bit now and then; a
#: decision made with one is taken as the other's only when it holds by this much,
#: relative (the clearance screen's margin: far above ulps, far below any tolerance).
_ROUNDING_MARGIN = ROUNDING_MARGIN
#: The reach bound of a Dubins candidate (:class:`_DubinsLeg`) is relaxed by this,
#: relative: the path's pieces and their lengths agree with its end poses to ~1e-12
#: (dubins.FEASIBILITY_TOLERANCE), its distances to rounding.
_BOUND_SLACK = 1e-9
#: Dubins candidates of a leg are judged in rounds of this many (the last: all the rest):
#: the first clear one ends the search, and it is mostly the first or second.
_DUBINS_ROUNDS = (1, 1, 10)


# --------------------------------------------------------------------------------------
# The construction
# --------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class IntermediateWaypoint:
    """The chapter's intermediate waypoint for one obstacle hit.

    Attributes
    ----------
    pose : Pose
        The waypoint; heading parallel to X1 -> X2.
    obstacle_index : int
        The obstacle it avoids (index in the obstacles given).
    candidates : ndarray, shape (2, 2)
        Row 0 is ``M`` (left of X1 -> X2), row 1 ``N`` (right of it): where the line through
        the centre orthogonal to X1X2 meets the inflated circle.
    side : {"left", "right"}
        Side of X1 -> X2 the waypoint is on.
    centre_side : {"left", "right", "on"}
        Side of X1 -> X2 the centre lies on; ``"on"`` when it is on the chord (within
        :data:`SIDE_TOLERANCE`), where ``side`` follows the degenerate rule of the module
        docstring.
    moved_outward : float
        Extra distance the waypoint was pushed outward along the same line, beyond the
        inflated circle, to leave other obstacles' inflated circles or to pass their
        cluster (0 if none).
    note : str
        What was done, for the plan's history.
    pushed_by : tuple of int
        Indices of the obstacles whose inflated circles pushed it, in order (empty if
        none).
    """

    pose: Pose
    obstacle_index: int
    candidates: np.ndarray
    side: str
    centre_side: str
    moved_outward: float
    note: str
    pushed_by: tuple[int, ...] = ()


def _inflated(obstacles: Sequence[Any], r: float) -> tuple[np.ndarray, np.ndarray]:
    """Centres ``(K, 2)`` and radii ``(K,)`` of the obstacles' safety circles grown by ``r``."""
    if len(obstacles) == 0:
        return np.zeros((0, 2)), np.zeros(0)
    circles = []
    for i, o in enumerate(obstacles):
        try:
            circles.append(o.safety_circle)
        except AttributeError:
            raise ValueError(
                f"obstacles[{i}] must have a .safety_circle, got {type(o).__name__}"
            ) from None
    centres = np.array([c.center for c in circles], dtype=float)
    radii = np.array([c.radius for c in circles], dtype=float) + r
    return centres, radii


def _fmt(p: np.ndarray) -> str:
    return f"({p[0]:.6g}, {p[1]:.6g})"


def _push_outward(
    centre: np.ndarray,
    direction: np.ndarray,
    start: float,
    others: list[tuple[int, np.ndarray, float]],
) -> tuple[float, list[int]]:
    """Distance ``s >= start`` along the ray ``centre + s * direction`` clear of every circle.

    Each circle ``(index, c_j, rho_j)`` that contains the ray point strictly (beyond the
    clearance tolerance) moves it to the larger root of ``s^2 + 2 b s + q = 0`` with
    ``b = direction . (centre - c_j)``, ``q = |centre - c_j|^2 - rho_j^2``, taken without
    cancellation.
    """
    s = start
    pushed: list[int] = []
    # A ray leaves each (convex) circle at most once, so len(others) + 1 passes suffice.
    for _ in range(len(others) + 1):
        moved = False
        for j, cj, rho_j in others:
            w = centre - cj
            b = float(direction @ w)
            q = float(w @ w) - rho_j * rho_j
            px, py = centre + s * direction - cj
            if math.hypot(px, py) - rho_j >= -CLEARANCE_TOLERANCE * max(1.0, rho_j):
                continue
            root = math.sqrt(max(b * b - q, 0.0))
            s_out = -b + root if b <= 0.0 else -q / (b + root)
            if s_out > s:
                s = s_out
                pushed.append(j)
                moved = True
        if not moved:
            break
    return s, pushed


def _cluster_labels(centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Connected components ``(K,)`` of the overlap graph of the circles (two circles are
    linked when they overlap by more than the clearance tolerance)."""
    k = len(radii)
    gap = np.hypot(*(centres[:, None, :] - centres[None, :, :]).transpose(2, 0, 1))
    gap -= radii[:, None] + radii[None, :]
    linked = gap < -CLEARANCE_TOLERANCE * np.maximum(1.0, radii[:, None] + radii[None, :])
    labels = np.arange(k)
    for i in range(k):  # union by relabelling: K is a few dozen at most
        for j in np.flatnonzero(linked[i, i + 1 :]) + i + 1:
            a, b = labels[i], labels[j]
            if a != b:
                labels[labels == b] = a
    return labels


def _push_past_cluster(
    centre: np.ndarray,
    direction: np.ndarray,
    start: float,
    j0: int,
    centres: np.ndarray,
    radii: np.ndarray,
    labels: np.ndarray | None = None,
) -> tuple[float, list[int]]:
    """Distance ``s >= start`` along the ray at which the line through the ray point along
    the chord (orthogonal to ``direction``) supports every circle of the clusters involved.

    The clusters involved are the hit circle's and those of any circle the point lands in.
    The supporting distance of circle ``k`` is ``direction . (c_k - centre) + rho_k``, in
    closed form; it lies beyond the ray's exit from circle ``k``, so the point ends clear of
    every circle of those clusters.
    """
    if labels is None:
        labels = _cluster_labels(centres, radii)
    members = labels == labels[j0]
    support = (centres - centre) @ direction + radii
    s = start
    pushed: list[int] = []
    for _ in range(len(radii) + 1):
        k = int(np.argmax(np.where(members, support, -np.inf)))
        if support[k] > s:
            s = float(support[k])
            if k != j0:
                pushed.append(k)
        p = centre + s * direction
        gaps = np.hypot(centres[:, 0] - p[0], centres[:, 1] - p[1]) - radii
        inside = (gaps < -CLEARANCE_TOLERANCE * np.maximum(1.0, radii)) & ~members
        if not inside.any():
            break
        members |= np.isin(labels, labels[inside])
    return s, pushed


def intermediate_waypoint(
    hit: ObstacleHit,
    obstacles: Sequence[Any],
    safety_radius: float,
    *,
    push: str = "cluster",
    side: str = "auto",
) -> IntermediateWaypoint:
    """The intermediate waypoint that takes a path around the obstacle of ``hit``.

    Parameters
    ----------
    hit : ObstacleHit
        From :func:`planner.heuristics.conflicts.obstacle_hits`.
    obstacles : sequence of obstacles
        The obstacles of the scenario, with ``hit.obstacle_index`` indexing them; the others'
        inflated circles push the waypoint outward.
    safety_radius : float
        The UAV's safety radius ``r`` (> 0), which inflates the other obstacles' circles.
    push : {"cluster", "inside"}
        How far the waypoint is moved outward along the line.  ``"inside"``: the chapter's
        rule, out of every inflated circle it lands in.  ``"cluster"`` (default): also until
        the line through it parallel to X1X2 clears every circle of the hit circle's cluster
        (the circles linked to it by overlaps) and of the cluster of any circle it lands
        in, so that its heading does not point into a neighbour of the obstacle.
    side : {"auto", "left", "right"}
        ``"auto"`` (default): the chapter's rule, opposite to the centre.  ``"left"`` or
        ``"right"`` forces that candidate (the repair's fallback; recorded in ``note``).

    Returns
    -------
    IntermediateWaypoint

    Raises
    ------
    ValueError
        On bad arguments, or when X1 and X2 coincide (no chord direction).
    """
    if not isinstance(hit, ObstacleHit):
        raise ValueError(f"hit must be an ObstacleHit, got {type(hit).__name__}")
    if push not in PUSH_RULES:
        raise ValueError(f"push must be one of {list(PUSH_RULES)}, got {push!r}")
    if side not in ("auto", "left", "right"):
        raise ValueError(f"side must be 'auto', 'left' or 'right', got {side!r}")
    r = positive_number("safety_radius", safety_radius)
    if not 0 <= hit.obstacle_index < len(obstacles):
        raise ValueError(
            f"hit.obstacle_index {hit.obstacle_index} is not an index of the "
            f"{len(obstacles)} obstacles given"
        )
    centres, radii = _inflated(obstacles, r)
    return _construct(hit, centres, radii, push, side)


def _construct(
    hit: ObstacleHit,
    centres: np.ndarray,
    radii: np.ndarray,
    push: str,
    forced: str,
    labels: np.ndarray | None = None,
    rotate: float = 0.0,
) -> IntermediateWaypoint:
    """:func:`intermediate_waypoint` on checked arguments, the inflated circles (and,
    optionally, their :func:`_cluster_labels`) given.

    ``rotate`` (radians, :data:`LOOP_FREE_WAYPOINT_RULE`): the side is chosen by the chord
    X1X2 as the chapter says, and the waypoint is then placed as for a chord turned by this
    angle (counterclockwise): on the same side, tangent to the inflated circle at the point
    of the line through the centre orthogonal to the turned chord (moved outward along that
    line as ``push`` says), with the turned chord's heading."""
    j0 = hit.obstacle_index
    centre = np.array(hit.circle.center, dtype=float)
    rho = float(hit.circle.radius)
    scale = max(1.0, rho)
    x1 = np.asarray(hit.entry_point, dtype=float)
    x2 = np.asarray(hit.exit_point, dtype=float)
    chord = x2 - x1
    length = math.hypot(chord[0], chord[1])
    if not (np.all(np.isfinite(chord)) and length > CHORD_TOLERANCE * scale):
        raise ValueError(
            f"hit.entry_point {_fmt(x1)} and hit.exit_point {_fmt(x2)} coincide: the chord "
            f"X1X2 has no direction, so the intermediate waypoint is undefined"
        )
    u = chord / length
    left = np.array([-u[1], u[0]])
    m_pt, n_pt = centre + rho * left, centre - rho * left
    offset = float(left @ (centre - x1))
    notes = []
    if hit.starts_inside:
        notes.append("X1 is the path's start, inside the circle")
    if hit.ends_inside:
        notes.append("X2 is the path's end, inside the circle")
    tol = SIDE_TOLERANCE * scale
    if offset > tol:
        centre_side, side = "left", "right"
        notes.append(f"centre {offset:.6g} left of X1->X2: right-hand candidate N")
    elif offset < -tol:
        centre_side, side = "right", "left"
        notes.append(f"centre {-offset:.6g} right of X1->X2: left-hand candidate M")
    else:
        centre_side = "on"
        deep = np.asarray(hit.deepest_point, dtype=float)
        bulge = float(left @ (deep - x1)) if np.all(np.isfinite(deep)) else 0.0
        if bulge > tol:
            side = "left"
            notes.append("centre on X1->X2: left, the side the path already passes on")
        elif bulge < -tol:
            side = "right"
            notes.append("centre on X1->X2: right, the side the path already passes on")
        else:
            side = "right"
            notes.append("centre on X1->X2 and the path straight through it: right by convention")
    if forced != "auto" and forced != side:
        side = forced
        notes.append(f"the {side}-hand candidate forced instead")
    if rotate:
        c, sn = math.cos(rotate), math.sin(rotate)
        u = np.array([c * u[0] - sn * u[1], sn * u[0] + c * u[1]])
        left = np.array([-u[1], u[0]])
        notes.append(f"slid {math.degrees(rotate):.6g} deg along the inflated circle")
    direction = left if side == "left" else -left
    s, pushed = rho, []
    if len(radii) > 1:
        if push == "cluster":
            s, pushed = _push_past_cluster(centre, direction, rho, j0, centres, radii, labels)
        else:
            others = [(j, centres[j], float(radii[j])) for j in range(len(radii)) if j != j0]
            s, pushed = _push_outward(centre, direction, rho, others)
    point = centre + s * direction
    moved = s - rho
    if pushed:
        what = (
            "past the cluster of obstacle(s)"
            if push == "cluster"
            else "out of the inflated circle(s) of obstacle(s)"
        )
        notes.append(
            f"moved {moved:.6g} outward along the line, {what} {', '.join(map(str, pushed))}"
        )
    pose = Pose(float(point[0]), float(point[1]), math.atan2(u[1], u[0]))
    cands = np.array([m_pt, n_pt])
    cands.setflags(write=False)
    return IntermediateWaypoint(
        pose=pose,
        obstacle_index=j0,
        candidates=cands,
        side=side,
        centre_side=centre_side,
        moved_outward=float(moved),
        note="; ".join(notes),
        pushed_by=tuple(pushed),
    )


class _Screen:
    """The clearances of every leg a repair meets, each computed once (legs are values: a
    leg kept from round to round is the same object)."""

    def __init__(self, centres: np.ndarray, radii: np.ndarray) -> None:
        self.centres, self.radii = centres, radii
        self.tol = CLEARANCE_TOLERANCE * np.maximum(1.0, radii)
        # As Python floats, for the scalar Dubins screen.
        self.px, self.py = centres[:, 0].tolist(), centres[:, 1].tolist()
        self.radii_list, self.tol_list = radii.tolist(), self.tol.tolist()
        self._distances: dict[tuple[float, float], list[float]] = {}
        self.smallest = float(np.min(radii)) if len(radii) else 1.0
        self._outside = (-self.tol + _ROUNDING_MARGIN * np.maximum(1.0, radii)).tolist()
        self._cache: dict[int, tuple[Any, np.ndarray]] = {}
        self._hits: dict[int, tuple[Any, list[ObstacleHit]]] = {}
        # Judged clothoid / PH candidates by (start, end, curvature bound, own obstacles);
        # the builders are deterministic, so a leg asked for again is the same leg.
        self.choices: dict[tuple, Any] = {}
        # ... the legs built for such keys (None: no leg within the bound), judged or not,
        # and the circles each judged one enters (positions into the centres).
        self.built: dict[tuple, Leg | None] = {}
        # PH_WAYPOINT_FOLLOW_RULE: the joints of every multi-piece PH leg built (a Chain of
        # quintics), by the leg's id, with the leg (ids are unique while it lives).
        self.joints: dict[int, tuple[Any, tuple[Pose, ...]]] = {}
        self.entered: dict[tuple, tuple[int, ...]] = {}
        # The closed-form probes of each leg (:class:`_Prober`): a leg kept by the cache above
        # is probed again whenever a later search meets it.
        self._probers: dict[int, tuple[Any, _Prober]] = {}
        # The legs through a waypoint (:func:`_through`) by line and offset: the outward
        # searches of a hit's insertion and of its adjustment, and the rounds that answer the
        # same hit again, ask for the same points; legs and judgements are values, so the
        # answer is the same.
        self.throughs: dict[tuple, _Through | None] = {}
        # What the clothoid / PH outward search (:func:`_built_search`) knows: each judged
        # candidate's clearance to its own obstacles (by the keys of ``built``), and each
        # point's answer (by the keys of ``throughs``).
        self.own_values: dict[tuple, float] = {}
        self.probes: dict[tuple, tuple[float, float]] = {}
        # PH_UNFLYABLE_RULE: per (start, end, speed box), whether no PH quintic is flyable.
        self.unflyable: dict[tuple, bool] = {}
        # ... and per (start, end, bound), the Dubins follower at the bound.
        self.followers: dict[tuple, Any] = {}
        self.labels = _cluster_labels(centres, radii) if len(radii) else np.zeros(0, dtype=int)

    def prober(self, path: Any) -> _Prober:
        """The :class:`_Prober` of a clothoid-family leg, made once per leg."""
        got = self._probers.get(id(path))
        if got is not None and got[0] is path:
            return got[1]
        probe = _Prober(path, self)
        self._probers[id(path)] = (path, probe)
        return probe

    def distances(self, pose: Pose) -> list[float]:
        """``|c_k - p|`` for every centre (:mod:`math`), of a pose's position, kept for the
        repair (the end poses of a waypoint's legs are asked again and again)."""
        key = (pose.x, pose.y)
        got = self._distances.get(key)
        if got is None:
            got = [
                math.hypot(x - pose.x, y - pose.y) for x, y in zip(self.px, self.py, strict=True)
            ]
            self._distances[key] = got
        return got

    def reach(self, a: Pose, b: Pose) -> list[float]:
        """``|c - a| + |c - b| - 2 rho`` for every circle, less a rounding slack
        (:data:`_BOUND_SLACK`): no path from ``a`` to ``b`` shorter than this enters the
        circle (see :class:`_DubinsLeg`)."""
        da, db = self.distances(a), self.distances(b)
        return [
            u + v - 2.0 * r - _BOUND_SLACK * (1.0 + u + v)
            for u, v, r in zip(da, db, self.radii_list, strict=True)
        ]

    def outside_strictly(self, pose: Pose) -> bool:
        """Whether the pose's position is outside every circle, tolerance none (as the
        cooperative loop judges a pose, :func:`~planner.heuristics.cooperative._inside_any`,
        and stricter than the repair's check of its given poses)."""
        return all(d >= r for d, r in zip(self.distances(pose), self.radii_list, strict=True))

    def joints_of(self, leg: Any) -> tuple[Pose, ...]:
        """The poses where the pieces of a multi-piece PH leg built by the repair meet
        (empty for any other leg)."""
        got = self.joints.get(id(leg))
        return got[1] if got is not None and got[0] is leg else ()

    def outside(self, point: np.ndarray) -> bool:
        """Whether ``point`` is outside every circle by more than the clearance tolerance
        (as :func:`_push_outward` judges it) with a margin far beyond the rounding in which
        numpy's and :mod:`math`'s distances may differ, so that a point this finds outside
        is one that :func:`_push_outward` would leave where it is."""
        x, y = float(point[0]), float(point[1])
        return all(
            math.hypot(cx - x, cy - y) - r >= lim
            for cx, cy, r, lim in zip(self.px, self.py, self.radii_list, self._outside, strict=True)
        )

    def hits(self, leg: Any, obstacles: Sequence[Any], r: float) -> list[ObstacleHit]:
        """The leg's obstacle hits by the verifier (:func:`obstacle_hits`), obstacle indices
        into ``obstacles``, asked only for the obstacles that :meth:`gaps` does not find
        clear by a margin; each leg asked once (a leg kept from round to round is the same
        object, and the obstacles and ``r`` are the repair's)."""
        got = self._hits.get(id(leg))
        if got is not None and got[0] is leg:
            return got[1]
        near = np.flatnonzero(self.gaps(leg) < -SCREEN_MARGIN * self.tol)
        out = []
        if near.size:
            out = [
                replace(h, obstacle_index=int(near[h.obstacle_index]))
                for h in obstacle_hits(leg, [obstacles[j] for j in near], r, screened=True)
            ]
        self._hits[id(leg)] = (leg, out)
        return out

    def gaps(self, leg: Any) -> np.ndarray:
        got = self._cache.get(id(leg))
        if got is not None and got[0] is leg:
            return got[1]
        g = clearances(leg, self.centres, self.radii)
        self._cache[id(leg)] = (leg, g)
        return g


def _current_hits(
    legs: Sequence[Any], obstacles: Sequence[Any], r: float, screen: _Screen
) -> tuple[ObstacleHit, ...]:
    """The chain's obstacle hits, by the verifier's arithmetic (:func:`obstacle_hits`), in
    chain arc length.  Only the legs and obstacles that the screen (:func:`clearances`)
    does not find clear, by a margin below the verifier's tolerance, are asked: exact on
    lines and arcs, certain by the bounds of the screen elsewhere.  No hit spans two legs:
    every pose of the chain is outside the inflated circles (given poses are checked first,
    added ones are placed outside)."""
    if len(obstacles) == 0:
        return ()
    hits: list[ObstacleHit] = []
    offset = 0.0
    for leg in legs:
        for h in screen.hits(leg, obstacles, r):
            hits.append(
                replace(
                    h,
                    entry_s=h.entry_s + offset,
                    exit_s=h.exit_s + offset,
                    deepest_s=h.deepest_s + offset,
                )
            )
        offset += float(leg.length)
    hits.sort(key=lambda h: (h.entry_s, h.obstacle_index))
    return tuple(hits)


# --------------------------------------------------------------------------------------
# Candidate legs
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Choice:
    leg: Leg
    how: str
    clear_own: bool  # clear of the obstacle(s) being repaired
    others: int  # how many other inflated circles it enters
    own_gap: float  # its smallest clearance to the obstacle(s) being repaired

    @property
    def key(self) -> tuple:
        return (not self.leg.flyable, not self.clear_own, self.others, self.leg.path.length)


def _dubins_candidates(
    builder: LegBuilder, a: Pose, b: Pose, wrap: str, rho_w: float, at_end: bool
) -> list[tuple]:
    """Every Dubins word at the minimum radius (what :func:`planner.curves.dubins.candidates`
    returns), and every word whose arc next to the waypoint turns toward the centre with that
    arc's radius ``rho_w`` (when larger), shortest first (ties: the minimum-radius words
    first, in the order of ``candidates``, then the hugging ones in the order of ``WORDS``).

    Each candidate is ``(length, word, radii, lengths, hugging)`` (``hugging``: the radius
    ``rho_w`` of a hugging word, 0 for the others); its path is
    :func:`_dubins_path` of it, built only for the candidate chosen.  The piece lengths are
    those of :mod:`planner.curves.dubins`'s closed forms, without its argument checks (the
    poses and radii are valid) and without formatting why a word cannot join the poses
    (most hugging CCC words cannot).
    """
    from planner.curves import dubins

    rmin = 1.0 / builder.kappa_max
    out = []
    for i, p in enumerate(dubins.all_word_pieces(a, b, rmin)):
        if p[0] != math.inf:
            out.append(
                (p[0] + p[1] + p[2], 0, i, dubins.WORDS[i], (rmin,) * (3 if i >= 4 else 2), p, 0.0)
            )
    if rho_w > rmin:
        for i, word in enumerate(dubins.WORDS):
            if (word[-1] if at_end else word[0]) != wrap:
                continue
            radii = [rmin] * (2 if word[1] == "S" else 3)
            radii[-1 if at_end else 0] = rho_w
            radii_t = tuple(radii)
            p = dubins.word_pieces(word, a, b, radii_t)
            if p[0] != math.inf:  # else the word cannot join the poses with these radii
                out.append((p[0] + p[1] + p[2], 1, i, word, radii_t, p, rho_w))
    out.sort(key=lambda c: c[:3])
    return [(c[0], c[3], c[4], c[5], c[6]) for c in out]


def _dubins_path(start: Pose, cand: tuple) -> Any:
    """The Dubins path of a candidate of :func:`_dubins_candidates` from ``start``."""
    from planner.curves import dubins

    return dubins.path_from_pieces(start, cand[1], cand[2], cand[3])


def _dubins_how(cand: tuple) -> str:
    """What a Dubins candidate is, for the plan's history."""
    if cand[4]:
        return f"{cand[1]} hugging the inflated circle (radius {cand[4]:.6g})"
    return f"{cand[1]} at the minimum radius"


def _dubins_distances(
    jobs: Sequence[tuple[Pose, tuple, Sequence[int]]], px: list[float], py: list[float]
) -> list[list[float]]:
    """For each ``(start, candidate, circles)`` of ``jobs``, the distances from the Dubins
    path to the centres ``circles`` (indices into ``px``, ``py``), each equal bit for bit to
    what :func:`clearances` computes (before subtracting the radius).

    The pieces are :func:`path_pieces`' walk (:func:`~planner.heuristics.clearance.
    dubins_pieces`, without building the path), their distances :func:`clearances`' own
    scalar kernel (:func:`~planner.heuristics.clearance.line_arc_distances`: bit for bit its
    numpy route too), all jobs in one call (one numpy ``hypot`` for all their pairs).
    """
    batch = []
    for start, cand, circles in jobs:
        radii = cand[2]
        arc_radii = radii if len(radii) == 3 else (radii[0], math.inf, radii[1])
        pieces = dubins_pieces(start.x, start.y, start.heading, cand[1], arc_radii, cand[3])
        batch.append(
            (
                [p[1:] for p in pieces if p[0] == "S"],
                [p[1:] for p in pieces if p[0] == "C"],
                [px[j] for j in circles],
                [py[j] for j in circles],
            )
        )
    return line_arc_distances(batch)


class _DubinsLeg:
    """The candidates of one Dubins leg ``a -> b`` (:func:`_dubins_candidates`) judged as
    :func:`_choose_leg` judges them: in turn, shortest first; the first clear of every circle
    cannot be beaten; without one, the least key (clear of ``own``, then fewest other circles
    entered, then shortest; the first of equal keys).  A few at a time, measured together
    with other legs' (:func:`_dubins_choose`).

    Only the obstacles ``own`` and the circles that a path as long as the candidate could
    reach are measured: a point ``p`` of a path of length ``L`` from ``a`` to ``b`` has
    ``|p - a| + |p - b| <= L``, so a circle with ``|c - a| + |c - b| - 2 rho >= L`` is not
    entered (``|p - c| >= rho``); ``reach`` holds that bound less a rounding slack
    (:data:`_BOUND_SLACK`).
    """

    __slots__ = ("a", "best", "best_key", "best_own", "cands", "next", "others", "own", "reach")

    def __init__(self, a: Pose, cands: list[tuple], own: list[int], reach: list[float]) -> None:
        self.a, self.cands, self.own, self.reach = a, cands, own, reach
        self.others = [j for j in range(len(reach)) if j not in own]
        self.next = 0
        self.best = -1
        self.best_key: tuple = ()
        self.best_own = (0, 0.0)  # (own circles entered, own gap) of the best

    @property
    def done(self) -> bool:
        return self.next >= len(self.cands) or self.best_key[:3] == (False, False, 0)

    def jobs(self, count: int) -> list[tuple[Pose, tuple, list[int]]]:
        out = []
        for c in self.cands[self.next : self.next + count]:
            bound = c[0] * (1.0 + _BOUND_SLACK)
            out.append((self.a, c, self.own + [j for j in self.others if self.reach[j] < bound]))
        return out

    def take(
        self, jobs: list[tuple], dist: list[list[float]], radii: list[float], tol: list[float]
    ) -> None:
        n_own = len(self.own)
        for (_, c, circles), d in zip(jobs, dist, strict=True):
            gaps = [d[m] - radii[j] for m, j in enumerate(circles)]
            hit = [g < -tol[j] for g, j in zip(gaps, circles, strict=True)]
            mine = sum(hit[:n_own])
            key = (False, mine != 0, sum(hit) - mine, c[0])
            i = self.next
            self.next += 1
            if not self.best_key or key < self.best_key:
                self.best, self.best_key = i, key
                self.best_own = (mine, min(gaps[:n_own]))
            if self.best_key[:3] == (False, False, 0):
                break

    def choice(self) -> _Choice:
        if self.best < 0:  # not met: LSL and RSR join any two poses
            raise ValueError(f"no Dubins word joins {self.a} to its end pose")
        c = self.cands[self.best]
        mine, own_gap = self.best_own
        leg = Leg(_dubins_path(self.a, c), True)
        return _Choice(leg, _dubins_how(c), mine == 0, self.best_key[2], own_gap)


def _dubins_choose(legs: list[_DubinsLeg], screen: _Screen) -> list[_Choice]:
    """Judge the candidates of every leg in rounds (:data:`_DUBINS_ROUNDS`), each round's
    candidates of all legs measured together (:func:`_dubins_distances`)."""
    for count in _DUBINS_ROUNDS:
        pending = [leg for leg in legs if not leg.done]
        if not pending:
            break
        jobs = [leg.jobs(count) for leg in pending]
        dist = _dubins_distances([j for js in jobs for j in js], screen.px, screen.py)
        start = 0
        for leg, js in zip(pending, jobs, strict=True):
            leg.take(js, dist[start : start + len(js)], screen.radii_list, screen.tol_list)
            start += len(js)
    return [leg.choice() for leg in legs]


def _dubins_leg(
    builder: LegBuilder,
    screen: _Screen,
    a: Pose,
    b: Pose,
    own: list[int],
    wrap: str,
    rho_w: float,
    at_end: bool,
) -> _DubinsLeg:
    """The leg ``a -> b`` to be judged, with the reach bound of every circle (see
    :class:`_DubinsLeg`; :mod:`math`'s distances, the bound having a slack)."""
    cands = _dubins_candidates(builder, a, b, wrap, rho_w, at_end)
    return _DubinsLeg(a, cands, own, screen.reach(a, b))


def _dubins_length(a: Pose, b: Pose, kappa_max: float) -> float:
    """The shortest Dubins length from ``a`` to ``b`` at radius ``1 / kappa_max`` (what
    :data:`PH_HUG_RULE` measures legs against)."""
    from planner.curves import dubins

    return float(dubins.lengths(a.to_array()[None], b.to_array()[None], 1.0 / kappa_max)[0])


def _other_side_bound(builder: LegBuilder, a: Pose, w: Pose, b: Pose) -> float:
    """No flyable legs from ``a`` through ``w`` to ``b`` are shorter
    (:func:`~planner.heuristics.legs.flyable_length_lower_bound` of both;
    :data:`OTHER_SIDE_RULE`)."""
    k = builder.kappa_max
    return flyable_length_lower_bound(a, w, k) + flyable_length_lower_bound(w, b, k)


def _bounded_leg(
    builder: LegBuilder, a: Pose, b: Pose, kappa: float, screen: _Screen
) -> tuple[Leg, tuple[Pose, ...]]:
    """The clothoid / PH leg with curvature bound ``kappa <= kappa_max``, and the poses where
    its pieces meet (empty for a single piece).

    PH (:data:`PH_WAYPOINT_FOLLOW_RULE`): the shortest single quintic within ``kappa``, or
    the quintics along the shortest Dubins path at that bound
    (:func:`~planner.heuristics.legs.ph_following_dubins`, a
    :class:`~planner.curves.path.Chain` of them) when they fly and the single one does not
    or they are more than :data:`PH_WAYPOINT_FOLLOW_GAIN` shorter than it; a follower with a
    joint inside an inflated circle of ``screen`` is not taken (a joint becomes a pose of
    the repair's result, and no path through a pose inside a circle clears it).  Flyable when within
    ``kappa_max``, not only within the tighter bound.

    Raises
    ------
    ValueError
        When the clothoid family has no continuous-curvature path with these bounds.
    """
    if builder.family == "clothoid":
        if kappa == builder.kappa_max:
            return builder.build(a, b), ()
        from planner.curves import clothoid

        return Leg(clothoid.cc_path(a, b, kappa, builder.sharpness_max), True), ()
    at = builder if kappa == builder.kappa_max else LegBuilder("ph", kappa, memo=builder.memo)
    single = at.build(a, b)
    if kappa != builder.kappa_max:
        # Flyable for the UAV when within kappa_max, not only within the tighter bound.
        single = Leg(single.path, bool(single.path.max_curvature <= builder.kappa_max))
    if single.flyable and (1.0 - PH_WAYPOINT_FOLLOW_GAIN) * single.path.length <= _dubins_length(
        a, b, kappa
    ):
        # A follower flies within kappa, so it is no shorter than the Dubins path at that
        # bound (Dubins 1957): it cannot beat this quintic by the gain.
        return single, ()
    follow = _follower(screen, a, b, kappa)
    joints = follow.poses[1:-1]
    if (
        joints
        and follow.flyable
        and (
            not single.flyable
            or follow.length < (1.0 - PH_WAYPOINT_FOLLOW_GAIN) * single.path.length
        )
        and all(screen.outside_strictly(q) for q in joints)
    ):
        # The follower: every piece within kappa (<= kappa_max).
        return Leg(Chain(list(follow.paths)), True), joints
    return single, ()


def _follower(screen: _Screen, a: Pose, b: Pose, kappa: float) -> Any:
    """:func:`~planner.heuristics.legs.ph_following_dubins` at ``kappa``, once per repair."""
    from planner.heuristics.legs import ph_following_dubins

    key = (a, b, kappa)
    got = screen.followers.get(key)
    if got is None:
        got = screen.followers[key] = ph_following_dubins(a, b, kappa)
    return got


def _no_flyable_ph(
    builder: LegBuilder, screen: _Screen, a: Pose, b: Pose, kappas: Sequence[float]
) -> bool:
    """:data:`PH_UNFLYABLE_RULE`: whether no candidate leg from ``a`` to ``b`` of the bounds
    ``kappas`` is flyable (at ``kappa_max``), proven; False for other families.

    A candidate with bound ``kappa`` (:func:`_bounded_leg`) is the Dubins follower
    (:func:`~planner.heuristics.legs.ph_following_dubins` at ``kappa``) or a single quintic
    feasible within ``kappa`` when that follower is flyable, so a flyable follower at any of
    the bounds leaves this False.  Otherwise it is a single quintic of
    :func:`~planner.curves.ph.shortest_flyable` with bound ``kappa``, which searches speeds
    in ``[SPEED_MIN, SPEED_MAX] * max(chord, 1 / kappa)`` and tries the chord as both
    speeds, and counts as flyable when within ``kappa_max``: the box below holds all of
    them, and :func:`~planner.heuristics.ph_chain.no_flyable_quintic` proves none of it
    flyable, so when this is True every candidate of the bounds is built unflyable."""
    if builder.family != "ph":
        return False
    from planner.curves import ph
    from planner.heuristics import ph_chain

    chord = math.hypot(b.x - a.x, b.y - a.y)
    if chord == 0.0:
        return False
    if any(_follower(screen, a, b, kappa).flyable for kappa in kappas):
        return False
    low = min(ph.SPEED_MIN * max(chord, 1.0 / max(kappas)), chord)
    high = ph.SPEED_MAX * max(chord, 1.0 / min(kappas))
    key = (a, b, low, high)
    got = screen.unflyable.get(key)
    if got is None:
        got = screen.unflyable[key] = ph_chain.no_flyable_quintic(
            a, b, builder.kappa_max, (low, high)
        )
    return got


def _ladder_bounds(builder: LegBuilder, rho_w: float) -> list[float]:
    """The curvature bounds of the clothoid / PH candidates of a leg next to a waypoint at
    distance ``rho_w`` from the centre: ``kappa_max``, then :data:`CURVATURE_LADDER`'s
    ``f / rho_w`` below it."""
    k = builder.kappa_max
    return [k] + [f / rho_w for f in CURVATURE_LADDER if f / rho_w < k]


def _hug_limit(
    builder: LegBuilder, a: Pose, b: Pose, kappas: list[float], rho_w: float
) -> float | None:
    """:data:`PH_HUG_RULE`: the length within which a clean PH leg ``a -> b`` with the
    hugging bound ``kappas[1]`` is taken without building the one at ``kappa_max``, or None
    when the hugging leg is not tried first (not PH, no hugging bound below ``kappa_max``, or
    the Dubins path at the hugging bound, which a leg within that bound does not undercut,
    already longer than that)."""
    if builder.family != "ph" or len(kappas) < 2 or kappas[1] != CURVATURE_LADDER[0] / rho_w:
        return None
    limit = (1.0 + PH_HUG_SLACK) * _dubins_length(a, b, builder.kappa_max)
    return limit if _dubins_length(a, b, kappas[1]) <= limit else None


def _built_leg(builder: LegBuilder, screen: _Screen, key: tuple) -> Leg | None:
    """The clothoid / PH candidate ``key = (a, b, kappa, own)`` (:func:`_bounded_leg`), built
    once per repair (None: no leg of the family within the bound)."""
    if key in screen.built:
        return screen.built[key]
    try:
        leg, joints = _bounded_leg(builder, key[0], key[1], key[2], screen)
    except ValueError:
        leg, joints = None, ()  # no leg of the family within this bound: not a candidate
    if joints:
        screen.joints[id(leg.path)] = (leg.path, joints)
    screen.built[key] = leg
    return leg


def _own_value(screen: _Screen, key: tuple, leg: Leg) -> float:
    """``min (g_j + tol_j)`` over the obstacles ``j`` of ``key[3]`` of the candidate ``leg``
    (``g``: its clearance by :func:`clearances`, as :func:`_choose_leg` measures it), so that
    it is ``>= 0`` exactly when the leg is clear of them as :func:`_choose_leg` judges it.

    The sum is exact where it decides the sign (near ``g = -tol`` the two are within a
    factor of two, and their difference is then exact), and each circle's clearance is the
    one it has among any set of circles (``smallest`` given), so the value agrees with the
    judgement of the whole set."""
    got = screen.own_values.get(key)
    if got is None:
        own = list(key[3])
        g = clearances(
            leg.path, screen.centres[own], screen.radii[own], range(len(own)), screen.smallest
        )
        got = float(np.min(g + screen.tol[own]))
        screen.own_values[key] = got
    return got


def _leg_value(
    builder: LegBuilder,
    screen: _Screen,
    a: Pose,
    b: Pose,
    own: tuple[int, ...],
    rho_w: float,
    need: float,
) -> float:
    """The best clearance (:func:`_own_value`) to ``own`` of the flyable clothoid / PH
    candidates of the leg ``a -> b`` next to a waypoint at distance ``rho_w``, built in the
    order :func:`_choose_leg` builds them, stopping at the first one whose value is at least
    ``need``: the exact maximum when it is below ``need``, else a value ``>= need``
    (``-inf`` when no candidate is flyable).

    With ``need = 0`` the answer's sign says whether the leg :func:`_choose_leg` would choose
    is flyable and clear of ``own`` (it ranks flyable, then clear of ``own``, first)."""
    kappas = _ladder_bounds(builder, rho_w)
    if _hug_limit(builder, a, b, kappas, rho_w) is not None:
        kappas = [kappas[1], kappas[0], *kappas[2:]]
    best = -math.inf
    if (a, b, kappas[0], own) not in screen.built and _no_flyable_ph(builder, screen, a, b, kappas):
        return best  # PH_UNFLYABLE_RULE: every candidate would be built unflyable
    for kappa in kappas:
        key = (a, b, kappa, own)
        leg = _built_leg(builder, screen, key)
        if leg is None or not leg.flyable:
            continue
        best = max(best, _own_value(screen, key, leg))
        if best >= need:
            break
    return best


def _choose_leg(
    builder: LegBuilder,
    a: Pose,
    b: Pose,
    own: Sequence[int],
    screen: _Screen,
    wrap: str,
    rho_w: float,
    at_end: bool,
    lazy: bool = False,
) -> _Choice:
    """The best candidate leg ``a -> b``: flyable first, then clear of the obstacles
    ``own``, then entering the fewest other inflated circles, then the shortest.

    With ``lazy`` (PH legs through a waypoint, :func:`_through_at`), raises
    :class:`_NoFlyableLeg` instead once no candidate can be flyable: every one judged is
    unflyable and the others are built unflyable by the proof of :func:`_no_flyable_ph`
    (so the answer, asked for again without ``lazy``, would be an unflyable leg)."""
    own = list(own)

    def measured(leg: Leg) -> list[int]:
        # Only the obstacles own and the circles a path this long can reach (see
        # _DubinsLeg) are measured; the others are not entered.
        bound = float(leg.path.length) * (1.0 + _BOUND_SLACK)
        return own + [j for j in others if reach[j] < bound]

    def judge(leg: Leg, how: str) -> tuple[_Choice, tuple[int, ...]]:
        sub = measured(leg)
        g = clearances(
            leg.path,
            screen.centres[sub],
            screen.radii[sub],
            range(len(own)),
            screen.smallest,
        )
        hit = g < -screen.tol[sub]
        mine = int(np.count_nonzero(hit[: len(own)]))
        choice = _Choice(
            leg, how, mine == 0, int(np.count_nonzero(hit)) - mine, float(np.min(g[: len(own)]))
        )
        return choice, tuple(sub[m] for m in np.flatnonzero(hit).tolist())

    def beaten(leg: Leg, best: _Choice, first: Sequence[int]) -> bool:
        """Whether the leg's key is certainly no less than ``best``'s: compared with a lower
        bound on it, from the circles it certainly enters (:class:`_Prober`; ``first``:
        circles to try first)."""
        length = leg.path.length
        if (not leg.flyable) != best.key[0]:
            return not leg.flyable
        probe = screen.prober(leg.path)
        hits_own = any(probe.enters(j) for j in own)
        if hits_own != best.key[1]:
            return hits_own
        sub = measured(leg)
        kept = set(sub)
        # Entering as many other circles and no shorter, or entering more: beaten.
        need = best.others + (0 if length >= best.leg.path.length else 1)
        if need == 0:
            return True
        count = 0
        order = [j for j in first if j in kept and j not in own]
        seen = set(order)
        order += [j for j in sub[len(own) :] if j not in seen]
        for j in order:
            if probe.enters(j):
                count += 1
                if count >= need:
                    return True
        return False

    if builder.family == "dubins":
        leg = _dubins_leg(builder, screen, a, b, own, wrap, rho_w, at_end)
        return _dubins_choose([leg], screen)[0]
    else:
        reach = screen.reach(a, b)
        others = [j for j in range(len(reach)) if j not in own]
        # Built lazily, tightest bound first (shortest, as a rule); the first leg that is
        # flyable and clear of every circle ends the search.
        kappas = _ladder_bounds(builder, rho_w)
        tried: list[_Choice] = []
        best: _Choice | None = None
        entered: list[int] = []  # circles the legs judged so far enter, to probe first

        def candidate(kappa: float) -> _Choice | None:
            """The judged leg with bound ``kappa`` (None: no leg within it, or one left
            unjudged because it cannot beat ``best``)."""
            # The searches of a repair ask for the same legs again and again (the rounds
            # revisit a hit's waypoint lines): each is built and judged once.
            key = (a, b, kappa, tuple(own))
            if key in screen.choices:
                return screen.choices[key]
            leg = _built_leg(builder, screen, key)
            if leg is None:
                screen.choices[key] = None
                return None
            # A leg whose key cannot be less than the best one's changes nothing: not the
            # least, and not clean (the best would be, and would have ended the search), so
            # it is left unjudged.
            if best is not None and beaten(leg, best, entered):
                return None
            how = (
                f"{builder.family} leg at kappa_max"
                if kappa == builder.kappa_max
                else f"{builder.family} leg with curvature bound {kappa:.6g}"
            )
            joints = screen.joints_of(leg.path)
            if joints:
                how += (
                    f" ({len(joints) + 1} PH quintics along the shortest Dubins path at that bound)"
                )
            choice, screen.entered[key] = judge(leg, how)
            screen.choices[key] = choice
            return choice

        limit = _hug_limit(builder, a, b, kappas, rho_w)
        if limit is not None:
            # PH_HUG_RULE: the hugging bound first, a clean leg within PH_HUG_SLACK of the
            # Dubins length at kappa_max (which no flyable leg undercuts) taken.
            hug = candidate(kappas[1])
            if (
                hug is not None
                and hug.key[:3] == (False, False, 0)
                and hug.leg.path.length <= limit
            ):
                return hug
        proved = not (lazy and builder.family == "ph")  # the proof asked at most once
        for n, kappa in enumerate(kappas):
            choice = candidate(kappa)
            key = (a, b, kappa, tuple(own))
            if choice is None:
                continue
            tried.append(choice)
            entered += [j for j in screen.entered[key] if j not in entered]
            if best is None or choice.key < best.key:
                best = choice
            if tried[-1].key[:3] == (False, False, 0):
                break
            if not proved and best.key[0]:
                # Nothing flyable so far: the rest unflyable too (built so, or proven)?
                proved = True
                rest = kappas[n + 1 :]
                todo = [k for k in rest if (a, b, k, tuple(own)) not in screen.built]
                if all(
                    screen.built[(a, b, k, tuple(own))] is None
                    or not screen.built[(a, b, k, tuple(own))].flyable
                    for k in rest
                    if k not in todo
                ) and (not todo or _no_flyable_ph(builder, screen, a, b, todo)):
                    raise _NoFlyableLeg
        if not tried:
            raise ValueError(f"no {builder.family} leg joins {a} to {b}")
        return min(tried, key=lambda c: c.key)


class _NoFlyableLeg(Exception):
    """:func:`_choose_leg` with ``lazy``: no candidate of the leg is flyable."""


class _Prober:
    """Whether a clothoid-family leg certainly enters inflated circles, circle by circle, in
    closed form from its lines and arcs and a few points of its clothoids
    (:func:`planner.heuristics.curvature.certain_pieces`): far cheaper than
    :func:`clearances` on the whole leg, and asked only until a question is answered.

    ``clearances`` gives a circle at most its exact distance to any line or arc of the leg
    (the minimum over the pieces, those two exact), and, its branch and bound stopping only
    when a hit is decided or the bound is within
    :data:`~planner.heuristics.clearance.SCREEN_PRECISION` ``* max(1, rho)``, a value
    below the hit threshold whenever a point of a clothoid lies inside the circle by more
    than the tolerance plus that precision.  The closed forms (:mod:`math`) and the
    screen's (numpy) differ by rounding only, far less than the slack taken off
    (:data:`planner.heuristics.curvature.CULL_SLACK`), so a circle this says is entered is
    one the screen finds entered by more than the tolerance.
    """

    __slots__ = ("_answers", "_extent", "_pieces", "_points", "_screen")

    def __init__(self, path: Any, screen: _Screen) -> None:
        from planner.heuristics.curvature import certain_pieces

        self._pieces, self._points = certain_pieces(path)
        st = path.start
        self._extent = 1.0 + abs(st.x) + abs(st.y) + float(path.length)
        self._screen = screen
        self._answers: dict[int, bool] = {}

    def enters(self, j: int) -> bool:
        got = self._answers.get(j)
        if got is None:
            got = self._answers[j] = self._enters(j)
        return got

    def _enters(self, j: int) -> bool:
        from planner.heuristics.clearance import SCREEN_PRECISION
        from planner.heuristics.curvature import CULL_SLACK, piece_distance

        sc = self._screen
        qx, qy, rho = sc.px[j], sc.py[j], sc.radii_list[j]
        limit = rho - sc.tol_list[j] - CULL_SLACK * (self._extent + abs(qx) + abs(qy) + rho)
        if any(piece_distance(pc, qx, qy) < limit for pc in self._pieces):
            return True
        limit -= SCREEN_PRECISION * max(1.0, rho)
        return any(math.hypot(x - qx, y - qy) < limit for x, y in self._points)


class _Through:
    """A waypoint on the line ``centre + s * direction`` (asked for at ``asked``; ``s`` is
    beyond it when the point had to leave another inflated circle) and the legs through it.

    A leg given as a function (no arguments, returning its :class:`_Choice`) is chosen only
    when asked for: the PH legs through a waypoint into which no leg can fly
    (:func:`_through_at`).  ``flyable`` is then False without choosing it, and so are
    ``clear`` and ``margin``; the legs, their ``length`` and anything ranking this
    waypoint's legs among other unflyable ones choose them (the same legs as choosing them
    at once: the choice is a value of the repair's caches)."""

    __slots__ = ("_into", "_out", "_unflyable", "asked", "pose", "pushed", "s")

    def __init__(
        self,
        asked: float,
        s: float,
        pose: Pose,
        into: _Choice | Any,
        out: _Choice | Any,
        pushed: tuple[int, ...],
        unflyable: bool = False,
    ) -> None:
        self.asked, self.s, self.pose, self.pushed = asked, s, pose, pushed
        self._into, self._out, self._unflyable = into, out, unflyable

    @property
    def into(self) -> _Choice:
        if not isinstance(self._into, _Choice):
            self._into = self._into()
        return self._into

    @property
    def out(self) -> _Choice:
        if not isinstance(self._out, _Choice):
            self._out = self._out()
        return self._out

    @property
    def flyable(self) -> bool:
        if self._unflyable:
            return False
        return self.into.leg.flyable and self.out.leg.flyable

    @property
    def clear(self) -> bool:
        return self.flyable and self.into.clear_own and self.out.clear_own

    @property
    def margin(self) -> float:
        """The legs' smallest clearance to the obstacles being repaired (``-inf`` when a leg
        is not flyable: no clearance makes it an answer)."""
        return min(self.into.own_gap, self.out.own_gap) if self.flyable else -math.inf

    @property
    def length(self) -> float:
        return float(self.into.leg.path.length + self.out.leg.path.length)

    def __repr__(self) -> str:
        # Legs not chosen yet are shown as such: a repr must not choose them.
        legs = ", ".join(
            f"{name}={leg!r}" if isinstance(leg, _Choice) else f"{name}=<not chosen>"
            for name, leg in (("into", self._into), ("out", self._out))
        )
        return f"_Through(asked={self.asked!r}, s={self.s!r}, pose={self.pose!r}, {legs})"


@dataclass(frozen=True)
class _Line:
    """The line of a waypoint: ``centre + s * direction`` with the waypoint's heading, the
    legs' end poses ``a`` and ``b``, the obstacles ``own`` its legs must clear, and the side
    ``wrap`` (``"L"`` or ``"R"``) on which its legs turn around the centre."""

    centre: np.ndarray
    direction: np.ndarray
    heading: float
    a: Pose
    b: Pose
    own: tuple[int, ...]
    wrap: str


def _waypoint_at(line: _Line, s: float, screen: _Screen) -> tuple[float, list[int], Pose]:
    """The waypoint asked for at ``s`` on ``line``, moved on out of any inflated circle it
    lands in (:func:`_push_outward`): its distance along the line, the circles that moved
    it, and its pose."""
    s_w, pushed = s, []
    if not screen.outside(line.centre + s * line.direction):
        others = [(q, screen.centres[q], float(r)) for q, r in enumerate(screen.radii)]
        s_w, pushed = _push_outward(line.centre, line.direction, s, others)
    p = line.centre + s_w * line.direction
    return s_w, pushed, Pose(float(p[0]), float(p[1]), line.heading)


def _follow_margin(
    builder: LegBuilder, line: _Line, s: float, hi: _Through, screen: _Screen
) -> float:
    """The clearance to the obstacles ``line.own`` of the legs through the waypoint at ``s``
    that have the words of the legs of ``hi`` (a hugging arc's radius following the
    waypoint's distance), or NaN where that is not defined (other families; a word that
    cannot join the poses there).

    :func:`_outward_search` interpolates on it below the smallest clearing offset: there the
    legs chosen are often other, shorter words that cut the circle deeply, so the chosen
    legs' clearance jumps at the offset sought while this one crosses zero smoothly.
    """
    if builder.family != "dubins":
        return math.nan
    from planner.curves import dubins

    s_w, _, w = _waypoint_at(line, s, screen)
    own = list(line.own)
    jobs = []
    for choice, a, b, end in ((hi.into, line.a, w, -1), (hi.out, w, line.b, 0)):
        p = choice.leg.path
        radii = list(p.radii)
        if "hugging" in choice.how:
            radii[end] = s_w  # its arc next to the waypoint has the waypoint's distance
        radii_t = tuple(radii)
        pieces = dubins.word_pieces(p.word, a, b, radii_t)
        if pieces[0] == math.inf:
            return math.nan
        jobs.append((a, (0.0, p.word, radii_t, pieces, 0.0), own))
    dist = _dubins_distances(jobs, screen.px, screen.py)
    return min(d[m] - screen.radii_list[j] for d in dist for m, j in enumerate(own))


def _point_key(line: _Line, s: float) -> tuple:
    """What the point at ``s`` on ``line`` and the legs through it are a function of: the key
    of the repair's per-point caches (:attr:`_Screen.throughs`, :attr:`_Screen.probes`)."""
    return (
        line.centre.tobytes(),
        line.direction.tobytes(),
        line.heading,
        line.a,
        line.b,
        line.own,
        line.wrap,
        s,
    )


def _through(builder: LegBuilder, line: _Line, s: float, screen: _Screen) -> _Through | None:
    """The waypoint at ``s`` on ``line`` (moved on out of any inflated circle it lands in) and
    the best legs through it; None when it coincides with an end pose or no leg builds.
    Each asked once per repair (:attr:`_Screen.throughs`)."""
    key = _point_key(line, s)
    if key in screen.throughs:
        return screen.throughs[key]
    t = _through_at(builder, line, s, screen)
    screen.throughs[key] = t
    return t


def _through_at(builder: LegBuilder, line: _Line, s: float, screen: _Screen) -> _Through | None:
    """:func:`_through`, computed."""
    s_w, pushed, w = _waypoint_at(line, s, screen)
    scale = COINCIDENT_TOLERANCE * max(1.0, math.hypot(w.x, w.y))
    if any(math.hypot(q.x - w.x, q.y - w.y) <= scale for q in (line.a, line.b)):
        return None
    try:
        if builder.family == "dubins":
            # Both legs' candidates judged in one evaluation.
            own = list(line.own)
            legs = [
                _dubins_leg(builder, screen, line.a, w, own, line.wrap, s_w, True),
                _dubins_leg(builder, screen, w, line.b, own, line.wrap, s_w, False),
            ]
            into, out = _dubins_choose(legs, screen)
        else:
            lazy = builder.family == "ph"

            def choose(a: Pose, b: Pose, at_end: bool, lazy: bool = False) -> _Choice:
                return _choose_leg(builder, a, b, line.own, screen, line.wrap, s_w, at_end, lazy)

            # PH legs are costly: once one of the two cannot fly (built unflyable, or proven
            # so by PH_UNFLYABLE_RULE's proof before its last candidates are built), the
            # waypoint's legs are not flyable whatever the other is, so that leg's choice
            # (and the rest of this one's) is left until something asks for it (ranking
            # unflyable answers, which the repair meets only when nothing flies).  The
            # deferred choice cannot fail: PH candidates build between any two distinct
            # poses (ph.shortest_flyable raises only on invalid arguments).
            try:
                into = choose(line.a, w, True, lazy)
            except _NoFlyableLeg:
                into = None
            if into is None or not into.leg.flyable:
                return _Through(
                    s,
                    s_w,
                    w,
                    into or (lambda: choose(line.a, w, True)),
                    lambda: choose(w, line.b, False),
                    tuple(pushed),
                    unflyable=True,
                )
            try:
                out = choose(w, line.b, False, lazy)
            except _NoFlyableLeg:
                return _Through(
                    s, s_w, w, into, lambda: choose(w, line.b, False), tuple(pushed), True
                )
    except ValueError:
        return None
    return _Through(s, s_w, w, into, out, tuple(pushed))


def _outward_search(
    builder: LegBuilder,
    line: _Line,
    s0: float,
    margin0: float,
    rho: float,
    screen: _Screen,
    start: _Through | None = None,
) -> tuple[_Through | None, int]:
    """The smallest distance ``s > s0`` along ``line`` at which the legs through the waypoint
    clear the obstacles ``line.own`` (clearance ``>= 0``), and the legs there.

    The legs at ``s0`` enter them by ``-margin0 > 0``.  Bracketing: steps outward from
    ``s0``, the first one ``max(-margin0, OUTWARD_FIRST_STEP * rho)`` (moving by the depth
    of the cut), each next one twice as long, up to ``s0 + OUTWARD_LIMIT * rho``; the search
    gives up when :data:`OUTWARD_STALL_STEPS` steps in a row did not raise the legs'
    clearance (the cut does not come from the waypoint's place: a pose of the leg too close
    to the obstacle).  Then false position with the Illinois rule on the clearance, keeping
    the upper end clear, to :data:`OUTWARD_TOLERANCE` ``* rho`` or
    :data:`OUTWARD_MAX_EVALUATIONS` evaluations (bisection where the secant point is
    undefined or falls outside the bracket).  Returns ``(None, evaluations)`` when nothing
    clears within the limit.

    Every point is classified (clears or not) by the legs chosen there.  For Dubins legs
    the value the secant uses at the lower end is the clearance of the upper end's words
    there (:func:`_follow_margin`): just below the offset sought the legs chosen are often
    other, shorter words that cut deeply, so the chosen legs' clearance jumps there and a
    secant on it creeps toward the jump (tens of evaluations), while the upper end's words
    cross zero smoothly (a few).  When the upper end's words change, that value is taken
    afresh and the Illinois rule restarts; after :data:`OUTWARD_SECANT_STREAK` points in a
    row on one side, the next one bisects.

    Clothoid and PH legs, built by numerical searches, are searched by
    :func:`_built_search` instead: points classified without choosing their legs
    (:func:`_probe`, the same answer), the secant on the leg that cuts, to
    :data:`OUTWARD_BUILT_TOLERANCE` ``* rho``.
    """
    if builder.family != "dubins":
        got = _built_search(builder, line, s0, margin0, rho, screen, start)
        if got is not None:
            return got
    return _chosen_search(builder, line, s0, margin0, rho, screen, start)


def _chosen_search(
    builder: LegBuilder,
    line: _Line,
    s0: float,
    margin0: float,
    rho: float,
    screen: _Screen,
    start: _Through | None = None,
) -> tuple[_Through | None, int]:
    """:func:`_outward_search` on the legs :func:`_through` chooses at every point (what it
    does for Dubins legs, and for the others should :func:`_built_search` not answer), to
    :data:`OUTWARD_TOLERANCE` ``* rho``."""
    lo_s, flo = s0, margin0
    step = max(-margin0 if math.isfinite(margin0) else 0.0, OUTWARD_FIRST_STEP * rho)
    limit = s0 + OUTWARD_LIMIT * rho
    hi: _Through | None = None
    lo_t = start  # the legs at lo_s, when known
    evaluations = stall = 0
    best_margin = margin0
    while lo_s + step <= limit and evaluations < OUTWARD_MAX_EVALUATIONS:
        t = _through(builder, line, lo_s + step, screen)
        evaluations += 1
        if t is not None and t.margin >= 0.0:
            hi = t
            break
        m = -math.inf if t is None else t.margin
        if m > best_margin + OUTWARD_GAIN * rho:
            best_margin, stall = m, 0
        else:
            stall += 1
            if stall >= OUTWARD_STALL_STEPS:
                break
        lo_s, flo, lo_t = lo_s + step, m, t
        step *= 2.0
    if hi is None:
        return None, evaluations

    def lower(x: float, margin: float) -> float:
        # The lower end's value: the clearance that hi's words would have there (smooth
        # across the offset sought), else that of the legs chosen there.
        f = _follow_margin(builder, line, x, hi, screen)
        return margin if math.isnan(f) else f

    follow = builder.family == "dubins"  # where _follow_margin is defined
    # Other families: the value at the upper end is the clearance of the leg (into or out)
    # that cuts the circle at the lower end, which crosses zero smoothly; the legs' smallest
    # clearance is often flat there (the other leg ends on the circle, clearance ~1e-12),
    # and a secant on it creeps by rounding-sized steps.
    cut = _cutting_leg(lo_t)

    def upper(t: _Through) -> float:
        return t.margin if follow or cut is None else _leg_gap(t, cut)

    fhi = upper(hi)
    flo_chosen = flo
    if follow:
        flo = lower(lo_s, flo)
    side = streak = 0
    gap = 0.5 * OUTWARD_TOLERANCE * rho
    while hi.asked - lo_s > OUTWARD_TOLERANCE * rho and evaluations < OUTWARD_MAX_EVALUATIONS:
        x = 0.5 * (lo_s + hi.asked)
        if streak < OUTWARD_SECANT_STREAK and math.isfinite(flo) and fhi != flo:
            secant = hi.asked - fhi * (hi.asked - lo_s) / (fhi - flo)
            if lo_s < secant < hi.asked:
                # Not nearer an end than half the tolerance: there the clearance is within
                # rounding of the end's, which would decide the side.
                x = min(max(secant, lo_s + gap), hi.asked - gap)
        t = _through(builder, line, x, screen)
        evaluations += 1
        if t is not None and t.margin >= 0.0:
            words = follow and _words(t) != _words(hi)
            hi, fhi = t, upper(t)
            if words:
                flo, side, streak = lower(lo_s, flo_chosen), 0, 0
                continue
            if side == 1 and math.isfinite(flo):
                flo *= 0.5
            streak = streak + 1 if side == 1 else 1
            side = 1
        else:
            flo_chosen = -math.inf if t is None else t.margin
            lo_s, flo = x, (lower(x, flo_chosen) if follow else flo_chosen)
            if not follow and _cutting_leg(t) != cut:
                # Another leg cuts now: the upper end's value is that leg's clearance, and
                # the Illinois rule restarts.
                cut = _cutting_leg(t)
                fhi, side, streak = upper(hi), 0, 0
                continue
            if side == -1:
                fhi *= 0.5
            streak = streak + 1 if side == -1 else 1
            side = -1
    return hi, evaluations


def _probe(
    builder: LegBuilder, line: _Line, s: float, screen: _Screen, first: int
) -> tuple[float, float]:
    """Whether the clothoid / PH legs through the waypoint at ``s`` on ``line`` clear the
    obstacles ``line.own``, as :func:`_through` would choose them, without choosing them:
    each leg's value (into the waypoint, out of it; :func:`_leg_value`), both ``>= 0``
    exactly when both legs :func:`_through` chooses are flyable and clear of ``line.own``.

    Leg ``first`` (the one that cut last) is asked first.  When it cannot clear (its value,
    then exact, is negative) the other is asked only until a candidate is as good (the
    smaller of the two, exact, is what counts); when it can, each leg's candidates stop at
    the first clear one.  Most points so cost one or two legs instead of every candidate of
    both judged against every circle.  Each point's answer is cached: its signs and its
    smaller value, when negative, do not depend on ``first``, but the other value may (a leg
    asked second stops once it is as good), so where :func:`_built_search` probes next can
    depend on which search of the same screen asked about a point first (the searches run
    in a fixed order, so plans stay deterministic); every point's clear or not-clear
    answer does not."""
    key = _point_key(line, s)
    got = screen.probes.get(key)
    if got is not None:
        return got
    s_w, _, w = _waypoint_at(line, s, screen)
    scale = COINCIDENT_TOLERANCE * max(1.0, math.hypot(w.x, w.y))
    if any(math.hypot(q.x - w.x, q.y - w.y) <= scale for q in (line.a, line.b)):
        got = (-math.inf, -math.inf)  # no legs (as _through): not clear
    else:
        ends = ((line.a, w), (w, line.b))
        a, b = ends[first]
        v0 = _leg_value(builder, screen, a, b, line.own, s_w, 0.0)
        if first == 0 and v0 == -math.inf:
            # No flyable leg into the waypoint: the point cannot clear (the smaller value is
            # -inf whatever the other is), and with the first value -inf the order of the
            # two (which leg cuts: the first, as -inf <= any value) does not depend on the
            # other either, so that leg (a costly search, for PH) is not built.  When the
            # leg out of it comes first (first == 1), whether the other is -inf too decides
            # which one cuts, so it is asked.
            got = (v0, -math.inf)
        else:
            a, b = ends[1 - first]
            v1 = _leg_value(builder, screen, a, b, line.own, s_w, min(v0, 0.0))
            got = (v0, v1) if first == 0 else (v1, v0)
    screen.probes[key] = got
    return got


def _built_search(
    builder: LegBuilder,
    line: _Line,
    s0: float,
    margin0: float,
    rho: float,
    screen: _Screen,
    start: _Through | None,
) -> tuple[_Through | None, int] | None:
    """:func:`_outward_search` for clothoid and PH legs (None: the point it found clear is
    not so by the legs :func:`_through` chooses there, which :func:`_probe` rules out).

    Every point is classified by :func:`_probe` (it clears exactly when the legs
    :func:`_through` would choose there are flyable and clear of ``line.own``), and only the
    point returned is given its legs by :func:`_through`.  The bracketing is that of
    :func:`_outward_search` on the smaller of the probe's values (the best candidates'
    clearance, which moves with the waypoint more smoothly than that of the legs chosen,
    whose words and bounds change).  Then false position with the Illinois rule, on the
    value of the leg that cuts at the lower end (at the upper end the other leg's is often
    flat, a leg that ends on the circle), each point at least the tolerance from both ends
    (a secant creeping toward an end then closes the bracket at once), a bisection after
    :data:`OUTWARD_SECANT_STREAK` points in a row on one side, to
    :data:`OUTWARD_BUILT_TOLERANCE` ``* rho``."""
    tol = OUTWARD_BUILT_TOLERANCE * rho
    cut = _cutting_leg(start) or 0
    lo_s, flo = s0, margin0
    step = max(-margin0 if math.isfinite(margin0) else 0.0, OUTWARD_FIRST_STEP * rho)
    limit = s0 + OUTWARD_LIMIT * rho
    hi: tuple[float, float] | None = None
    hi_s = math.nan
    evaluations = stall = 0
    best = margin0
    while lo_s + step <= limit and evaluations < OUTWARD_MAX_EVALUATIONS:
        x = lo_s + step
        vals = _probe(builder, line, x, screen, cut)
        evaluations += 1
        v = min(vals)
        if v >= 0.0:
            hi_s, hi = x, vals
            break
        cut = 0 if vals[0] <= vals[1] else 1
        if v > best + OUTWARD_GAIN * rho:
            best, stall = v, 0
        else:
            stall += 1
            if stall >= OUTWARD_STALL_STEPS:
                break
        lo_s, flo = x, v
        step *= 2.0
    if hi is None:
        return None, evaluations
    fhi = hi[cut]
    # The secant of the last two points (which may be on one side: near the offset sought
    # the cutting leg's value is smooth, so it extrapolates there in a step or two) when it
    # falls inside the bracket, else false position; a bisection after two points in a row
    # that did not halve the value.
    prev: tuple[float, float] | None = (lo_s, flo) if math.isfinite(flo) else None
    cur = (hi_s, fhi)
    slow = 0
    while hi_s - lo_s > tol and evaluations < OUTWARD_MAX_EVALUATIONS:
        x = 0.5 * (lo_s + hi_s)
        if slow < OUTWARD_SECANT_STREAK:
            if prev is not None and cur[1] != prev[1]:
                secant = cur[0] - cur[1] * (cur[0] - prev[0]) / (cur[1] - prev[1])
                if lo_s < secant < hi_s:
                    x = secant
                elif math.isfinite(flo):
                    x = hi_s - fhi * (hi_s - lo_s) / (fhi - flo)  # fhi >= 0 > flo
            elif math.isfinite(flo):
                x = hi_s - fhi * (hi_s - lo_s) / (fhi - flo)
        if hi_s - lo_s > 2.0 * tol:
            # At least the tolerance from both ends: a point creeping toward one end is
            # placed where, on the other side, it closes the bracket.
            x = min(max(x, lo_s + tol), hi_s - tol)
        vals = _probe(builder, line, x, screen, cut)
        evaluations += 1
        v = min(vals)
        if v >= 0.0:
            hi_s, hi, fhi = x, vals, vals[cut]
            fx = fhi
        else:
            lo_s, flo, fx = x, v, v
            now = 0 if vals[0] <= vals[1] else 1
            if now != cut:
                # Another leg cuts now: the upper end's value is that leg's, and the points
                # before, of the other leg, are forgotten.
                cut, fhi, prev, cur, slow = now, hi[now], None, (x, v), 0
                continue
        slow = slow + 1 if abs(fx) > 0.5 * abs(cur[1]) else 0
        prev, cur = cur, (x, fx)
    found = _through(builder, line, hi_s, screen)
    if found is None or not found.clear:
        # Not met (see _probe); should the choice ever disagree, the search on the legs
        # chosen answers instead.
        return None
    return found, evaluations


def _cutting_leg(t: _Through | None) -> int | None:
    """Which leg of ``t`` comes nearer the obstacles being repaired (0 into the waypoint, 1
    out of it), or None when there are no flyable legs."""
    if t is None or not t.flyable:
        return None
    return 0 if t.into.own_gap <= t.out.own_gap else 1


def _leg_gap(t: _Through, leg: int) -> float:
    return (t.into if leg == 0 else t.out).own_gap


def _words(t: _Through) -> tuple:
    """What identifies the legs of ``t`` for :func:`_follow_margin`: their words and whether
    each hugs the circle."""
    return tuple((c.leg.path.word, "hugging" in c.how) for c in (t.into, t.out))


# --------------------------------------------------------------------------------------
# The repair
# --------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class WaypointRepair:
    """Result of :func:`repair_with_waypoints` for one UAV.

    Attributes
    ----------
    poses : tuple of Pose
        All poses in order, the given ones and the added ones.
    path : Chain
        One leg per consecutive pose pair.
    added : tuple of AddedWaypoint
        Every waypoint added, with its final index in ``poses``.
    rounds : int
        Rounds run (each adds one waypoint or moves one further outward); 0 when the path
        was clear from the start.
    cleared : bool
        The path clears every obstacle (tangencies allowed): by the verifier's arithmetic,
        or by the screen of the module docstring when that finds it clear by a margin.
    reason : str
        What happened, and when not cleared, why.
    flyable : bool
        Every leg meets the curvature bound (False only for a PH leg that the family could
        not make flyable).
    hits : tuple of ObstacleHit
        The hits that remain (empty when cleared).
    waypoints : tuple of IntermediateWaypoint
        The construction of every added waypoint, aligned with ``added``, as it finally
        stands: ``moved_outward`` is its distance beyond the inflated circle along its line
        (cluster push, the outward search of the module docstring and later adjustments
        together) and ``note`` says what moved it.
    """

    poses: tuple[Pose, ...]
    path: Any
    added: tuple[AddedWaypoint, ...]
    rounds: int
    cleared: bool
    reason: str
    flyable: bool = True
    hits: tuple[ObstacleHit, ...] = ()
    waypoints: tuple[IntermediateWaypoint, ...] = ()

    @property
    def legs(self) -> tuple[Any, ...]:
        """The legs of :attr:`path`, one per consecutive pose pair."""
        return tuple(self.path.segments)


def _obstacle_name(obstacles: Sequence[Any], j: int) -> str:
    return f"obstacle {j} ({type(obstacles[j]).__name__.lower()})"


@dataclass(frozen=True)
class _Added:
    """What the repair knows of a waypoint it added: the round, the reason so far, its
    construction ``wp`` (``moved_outward`` and ``note`` kept current), and the line it lies
    on (``centre + s * direction``, ``centre`` the inflated circle's centre of ``obstacle``)
    along which a later round may move it further outward."""

    round: int
    reason: str
    obstacle: int
    centre: np.ndarray
    direction: np.ndarray
    s: float
    side: str
    wp: IntermediateWaypoint


@dataclass(frozen=True)
class _Option:
    """One way to answer a hit: a new waypoint inserted into leg ``index`` (``kind ==
    "insert"``) or the added waypoint ``poses[index]`` moved further outward (``"adjust"``),
    with the two legs through it."""

    kind: str
    index: int
    through: _Through
    meta: _Added
    base: float  # total path length without the two legs through the waypoint

    @property
    def length(self) -> float:
        """Total path length with this option."""
        return self.base + self.through.length

    @property
    def flyable(self) -> bool:
        return self.through.flyable

    @property
    def key(self) -> tuple:
        a, b = self.through.into, self.through.out
        return (
            not (a.leg.flyable and b.leg.flyable),
            not (a.clear_own and b.clear_own),
            a.others + b.others,
            self.length,
        )

    @property
    def clean(self) -> bool:
        # Unflyable legs (possibly not chosen yet, see _Through) are not clean.
        return self.through.flyable and self.key[:3] == (False, False, 0)

    def legs_note(self) -> str:
        a, b = self.through.into, self.through.out
        return (
            f"legs: {a.how}{'' if a.clear_own else ' (still hits it)'}, then "
            f"{b.how}{'' if b.clear_own else ' (still hits it)'}"
        )


@dataclass(frozen=True)
class _Replan:
    """Another way to answer a hit: leg ``index`` re-planned alone, hugging the circle about
    the hit obstacle's centre through its end pose ``poses[pose]`` (a waypoint placed by an
    earlier repair, given again), with ``choice`` the new leg."""

    index: int
    pose: int
    choice: _Choice
    length: float  # total path length with this option

    @property
    def flyable(self) -> bool:
        return self.choice.leg.flyable

    @property
    def key(self) -> tuple:
        c = self.choice
        return (not c.leg.flyable, not c.clear_own, c.others, self.length)


def _least(options: Sequence[_Option | _Replan]) -> _Option | _Replan:
    """The first option of least key.  When some option is flyable the unflyable ones are
    set aside first (their keys, which start with True, are larger): their legs may not be
    chosen yet (:class:`_Through`), and need not be."""
    if any(o.flyable for o in options):
        options = [o for o in options if o.flyable]
    return min(options, key=lambda o: o.key)


def _replan_options(
    builder: LegBuilder,
    hit: ObstacleHit,
    screen: _Screen,
    i: int,
    poses: list[Pose],
    legs: list[Any],
    total: float,
) -> list[_Replan]:
    """Leg ``i`` re-planned as next to an intermediate waypoint (:func:`_choose_leg`), for each
    of its end poses whose heading is tangent (to :data:`TANGENT_TOLERANCE`) to the circle
    about the hit obstacle's centre through it: a waypoint of an earlier repair, given again
    as a pose (the cooperative loop re-plans through them), whose shortest leg turns into
    the circle next to it where the hugging one stays outside."""
    j = hit.obstacle_index
    cx, cy = screen.centres[j]
    out = []
    for k, at_end in ((i, False), (i + 1, True)):
        p = poses[k]
        dx, dy = cx - p.x, cy - p.y
        d = math.hypot(dx, dy)
        if d < screen.radii[j] - screen.tol[j]:
            continue
        c, s = math.cos(p.heading), math.sin(p.heading)
        if abs(c * dx + s * dy) > TANGENT_TOLERANCE * d:
            continue
        wrap = "L" if c * dy - s * dx > 0.0 else "R"
        try:
            choice = _choose_leg(builder, poses[i], poses[i + 1], (j,), screen, wrap, d, at_end)
        except ValueError:
            continue
        out.append(_Replan(i, k, choice, total - float(legs[i].length) + choice.leg.path.length))
    return out


def _unchanged(choice: _Replan, legs: list[Any], flyable: list[bool]) -> bool:
    """Whether the re-plan ``choice`` gives leg ``choice.index`` the leg it has (the same
    value: the repair's caches hand out one object per leg)."""
    leg = choice.choice.leg
    return leg.path is legs[choice.index] and leg.flyable == flyable[choice.index]


def _ray_chord_bound(
    a: Pose, b: Pose, centre: np.ndarray, direction: np.ndarray, s0: float
) -> float:
    """``min |a - p| + |p - b|`` over the points ``p = centre + s * direction`` with
    ``s >= s0``, in closed form, less a rounding slack (:data:`_BOUND_SLACK`): no pair of
    legs ``a -> p -> b`` through a waypoint anywhere on that ray is shorter.

    Along a line the sum is convex in ``s``; its minimum over the whole line is where the
    segment from ``a`` to ``b`` (``a`` reflected across the line when both lie on one side)
    crosses it, ``hypot(t_b - t_a, |d_a| + |d_b|)`` (``t``: positions along the line, ``d``:
    signed distances from it).  A minimiser before ``s0`` leaves the sum increasing on the
    ray, whose minimum is then at ``s0``.
    """
    ux, uy = float(direction[0]), float(direction[1])
    cx, cy = float(centre[0]), float(centre[1])
    ta = ux * (a.x - cx) + uy * (a.y - cy)
    tb = ux * (b.x - cx) + uy * (b.y - cy)
    da = abs(ux * (a.y - cy) - uy * (a.x - cx))
    db = abs(ux * (b.y - cy) - uy * (b.x - cx))
    if da + db > 0.0:
        t_min = ta + (tb - ta) * da / (da + db)
    else:  # both on the line: the sum is |t_b - t_a| anywhere between them
        t_min = max(ta, tb)
    if t_min >= s0:
        best = math.hypot(tb - ta, da + db)
    else:
        px, py = cx + s0 * ux, cy + s0 * uy
        best = math.hypot(px - a.x, py - a.y) + math.hypot(b.x - px, b.y - py)
    return best - _BOUND_SLACK * (1.0 + best)


def _moved_note(moved: float, margin0: float, evaluations: int) -> str:
    return (
        f"moved {moved:.6g} further outward along the line (the legs through it entered the "
        f"inflated circle by {-margin0:.6g}): the smallest offset that clears, found in "
        f"{evaluations} evaluations"
    )


def _loop_turning(a: Pose, w: Pose, b: Pose, r: float) -> tuple[float, float]:
    """The turning (radians) and the length of the shortest Dubins paths of radius ``r``
    from ``a`` to ``w`` and on to ``b`` together (:data:`LOOP_FREE_WAYPOINT_RULE`)."""
    from planner.curves import dubins

    l1, t1 = dubins.shortest_length_and_turning(a, w, r)
    l2, t2 = dubins.shortest_length_and_turning(w, b, r)
    return t1 + t2, l1 + l2


def _slid(
    builder: LegBuilder,
    hit: ObstacleHit,
    wp: IntermediateWaypoint,
    a: Pose,
    b: Pose,
    screen: _Screen,
    push: str,
) -> IntermediateWaypoint | None:
    """:data:`LOOP_FREE_WAYPOINT_RULE`: the waypoint ``wp`` of the leg ``a -> b`` slid along
    the inflated circle to the nearest step at which the legs through it do not loop, and on
    in that direction while the next step's shortest Dubins legs are loop-free and shorter;
    None when they do not loop at ``wp`` (or loop at every step)."""
    from planner.curves import dubins

    r = 1.0 / builder.kappa_max
    turning = _loop_turning(a, wp.pose, b, r)[0]
    base = dubins.shortest_length_and_turning(a, b, r)[1]
    limit = base + WAYPOINT_LOOP_EXCESS
    if turning <= limit:
        return None
    steps = round(WAYPOINT_SLIDE_LIMIT / WAYPOINT_SLIDE_STEP)

    def at(n: int, sign: float) -> tuple[float, IntermediateWaypoint, float] | None:
        """(Dubins length, waypoint, turning) at step ``n`` that way, None where it loops."""
        try:
            q = _construct(
                hit,
                screen.centres,
                screen.radii,
                push,
                wp.side,
                screen.labels,
                sign * n * WAYPOINT_SLIDE_STEP,
            )
        except ValueError:
            return None
        t, length = _loop_turning(a, q.pose, b, r)
        return (length, q, t) if t <= limit else None

    for n in range(1, steps + 1):
        found = [(got, sign) for sign in (1.0, -1.0) if (got := at(n, sign)) is not None]
        if not found:
            continue
        # Of two at the same step, the shorter (the counterclockwise one on a tie).
        (length, q, t), sign = min(found, key=lambda f: (f[0][0], -f[1]))
        # On to the nearest local minimum of the legs' Dubins length along the circle: the
        # first loop-free step is often where a leg is about to loop again (a straight or
        # an arc of length near zero), which leaves the path no room to be stretched.
        while n < steps:
            nxt = at(n + 1, sign)
            if nxt is None or nxt[0] >= length:
                break
            (length, q, t), n = nxt, n + 1
        return replace(
            q,
            note=q.note + ": the shortest Dubins legs at kappa_max through the chapter's "
            f"waypoint loop (they turn {turning:.6g} rad, {t:.6g} here, the leg's own path "
            f"{base:.6g}; loop-free waypoint rule)",
        )
    return None


def _placed(
    builder: LegBuilder,
    hit: ObstacleHit,
    screen: _Screen,
    wp: IntermediateWaypoint,
    s_w: float,
    direction: np.ndarray,
    a: Pose,
    b: Pose,
    i: int,
    total: float,
    legs: list[Any],
    rounds: int,
    name: str,
) -> _Option | str:
    """The option of inserting ``wp`` (at ``s_w`` along ``direction`` from the hit circle's
    centre) into leg ``i`` from ``a`` to ``b``, moved further outward along its line by
    :func:`_outward_search` when its legs still enter the obstacle; a string saying why
    when no legs join it to the poses."""
    centre = np.array(hit.circle.center)
    rho = float(hit.circle.radius)
    j = hit.obstacle_index
    w = wp.pose
    wrap = "L" if wp.side == "right" else "R"
    line = _Line(centre, direction, w.heading, a, b, (j,), wrap)
    t = _through(builder, line, s_w, screen)
    if t is None:
        return f"no legs join the waypoint {_fmt(w.position)} to the poses of leg {i}"
    note = wp.note
    if not t.clear:
        found, evaluations = _outward_search(builder, line, s_w, t.margin, rho, screen, t)
        if found is not None:
            note += "; " + _moved_note(found.s - s_w, t.margin, evaluations)
            t = found
    if t.s != s_w:
        wp = replace(
            wp,
            pose=t.pose,
            moved_outward=float(t.s - rho),
            note=note,
            pushed_by=wp.pushed_by + t.pushed,
        )
    base = total - float(legs[i].length)
    reason = f"{name}: X1 {_fmt(hit.entry_point)}, X2 {_fmt(hit.exit_point)}; {note}"
    meta = _Added(rounds + 1, reason, j, centre, direction, t.s, wp.side, wp)
    return _Option("insert", i, t, meta, base)


def _insert_options(
    builder: LegBuilder,
    hit: ObstacleHit,
    push: str,
    screen: _Screen,
    i: int,
    poses: list[Pose],
    legs: list[Any],
    total: float,
    rounds: int,
    name: str,
) -> tuple[list[_Option], str]:
    """The chapter's waypoint for ``hit`` in leg ``i``, and the other candidate unless the
    chapter's legs are clean and no longer than the straight lines through any point of the
    other's ray (:func:`_ray_chord_bound`, a bound) or than the Dubins legs at kappa_max
    through the other waypoint where it is first placed (:data:`OTHER_SIDE_RULE`, a
    heuristic); each moved
    further outward along its line by :func:`_outward_search` when its legs still enter the
    obstacle.  The string says why no waypoint could be placed, when none could."""
    a, b = poses[i], poses[i + 1]
    centre = np.array(hit.circle.center)
    out: list[_Option] = []
    why = ""
    chapter_side = ""
    for attempt in ("auto", "other"):
        side = attempt
        if attempt == "other":
            if not chapter_side:
                break
            side = "left" if chapter_side == "right" else "right"
        try:
            wp = _construct(hit, screen.centres, screen.radii, push, side, screen.labels)
        except ValueError as exc:
            return out, str(exc)
        w = wp.pose
        s_w = math.hypot(w.x - centre[0], w.y - centre[1])
        direction = (w.position - centre) / s_w
        if attempt == "other" and out and out[0].clean:
            # Every waypoint the other candidate's search may reach on its line lies on its
            # ray beyond s_w (the outward search and the pushes out of circles only move it
            # outward), and no legs through one are shorter than the straight lines.
            if out[0].through.length <= _ray_chord_bound(a, b, centre, direction, s_w):
                break
            # OTHER_SIDE_RULE: nor where it is placed, by the Dubins legs at kappa_max,
            # which no flyable leg through it undercuts.  A heuristic, not a bound: the
            # outward search could move it to where the Dubins legs are shorter (loops
            # vanish), and those points are not tried; nor is the other waypoint slid by
            # LOOP_FREE_WAYPOINT_RULE then.
            if out[0].through.length <= _other_side_bound(builder, a, w, b):
                break
        # LOOP_FREE_WAYPOINT_RULE: where the legs through the chapter's waypoint loop, the
        # waypoint slid along the inflated circle to where they do not; the chapter's own
        # is placed too when the slid one's legs are not clean.
        slid = _slid(builder, hit, wp, a, b, screen, push)
        rays = [(wp, s_w, direction)]
        if slid is not None:
            s_q = math.hypot(slid.pose.x - centre[0], slid.pose.y - centre[1])
            rays.insert(0, (slid, s_q, (slid.pose.position - centre) / s_q))
        chapter_side = chapter_side or wp.side
        best: _Option | None = None
        for q, s_q, direction in rays:
            if best is not None and best.clean:
                break  # the slid waypoint's legs are clean: the chapter's is not placed
            got = _placed(
                builder, hit, screen, q, s_q, direction, a, b, i, total, legs, rounds, name
            )
            if isinstance(got, str):
                why = why or got
                continue
            if best is None or _least([best, got]) is got:
                best = got
        if best is not None:
            out.append(best)
    if len(out) == 2 and _least(out) is out[1]:  # out[1].key < out[0].key
        first, second = out
        theirs = (
            f"{first.through.length:.6g}{'' if first.clean else ', which still hit'}"
            if first.flyable
            else "which cannot fly"
        )
        extra = (
            f"; the other candidate taken: its legs ({second.through.length:.6g}) beat the "
            f"chapter's side's ({theirs})"
        )
        meta = replace(second.meta, reason=second.meta.reason + extra)
        out = [replace(second, meta=meta), first]
    return out, why


def _adjust_options(
    builder: LegBuilder,
    hit: ObstacleHit,
    screen: _Screen,
    labels: np.ndarray,
    i: int,
    poses: list[Pose],
    legs: list[Any],
    origin: list[_Added | None],
    total: float,
    rounds: int,
    name: str,
) -> list[_Option]:
    """Step (vii) of the chapter's loop, "adjust the waypoint": an added waypoint at an end
    of leg ``i`` that goes around the hit obstacle's cluster is moved further outward along
    its own line, to the smallest offset at which its two legs clear both its own obstacle
    and the hit one (:func:`_outward_search`, from the hit's depth).  This answers a leg that
    still dips into the cluster next to its waypoint without a second waypoint crowding the
    first."""
    out = []
    j = hit.obstacle_index
    for k in (i, i + 1):
        meta = origin[k]
        if meta is None or k == 0 or k == len(poses) - 1:
            continue
        if labels[meta.obstacle] != labels[j]:
            continue
        wrap = "L" if meta.side == "right" else "R"
        own = tuple(sorted({j, meta.obstacle}))
        line = _Line(
            meta.centre, meta.direction, poses[k].heading, poses[k - 1], poses[k + 1], own, wrap
        )
        rho = float(hit.circle.radius)
        found, evaluations = _outward_search(builder, line, meta.s, -hit.depth, rho, screen)
        if found is None:
            continue  # no place further out clears it: not an option
        base = total - float(legs[k - 1].length) - float(legs[k].length)
        extra = f"; round {rounds + 1}, for {name}: " + _moved_note(
            found.s - meta.s, -hit.depth, evaluations
        )
        if found.pushed:
            circles = ", ".join(map(str, found.pushed))
            extra += f", out of the inflated circle(s) of obstacle(s) {circles}"
        base = float(screen.radii[meta.obstacle])
        wp = replace(
            meta.wp,
            pose=found.pose,
            moved_outward=float(found.s - base),
            note=meta.wp.note + extra,
            pushed_by=meta.wp.pushed_by + found.pushed,
        )
        new_meta = replace(meta, reason=meta.reason + extra, s=found.s, wp=wp)
        out.append(_Option("adjust", k, found, new_meta, base))
    return out


def _sharpest_turns(builder: LegBuilder, pose: Pose, forward: bool) -> list[Any]:
    """The family's two sharpest half turns (left, right) out of ``pose`` (``forward``) or,
    flown backward, into it: arcs of radius ``1 / kappa_max`` (Dubins), continuous-curvature
    turns at ``kappa_max`` and the sharpness bound (clothoid).  Empty for PH, whose legs
    may end with any curvature."""
    start = pose if forward else Pose(pose.x, pose.y, pose.heading + math.pi)
    k = builder.kappa_max
    if builder.family == "dubins":
        return [Arc(start, d * k, math.pi / k) for d in (1.0, -1.0)]
    if builder.family == "clothoid":
        from planner.curves import clothoid

        return [clothoid.cc_turn(start, math.pi, d, k, builder.sharpness_max) for d in (1, -1)]
    return []


def _trap_note(
    builder: LegBuilder,
    poses: list[Pose],
    origin: list[Any],
    i: int,
    j: int,
    screen: _Screen,
    obstacles: Sequence[Any],
    legs: Sequence[Any],
) -> str:
    """Why a hit on leg ``i`` of obstacle ``j`` may be beyond any waypoint: a given pose at an
    end of the leg from (into) which even the family's sharpest turns to both sides enter the
    obstacle's inflated circle (poses numbered as in the result, :func:`_flat_index`)."""
    notes = []
    for k, forward in ((i, True), (i + 1, False)):
        if origin[k] is not None:
            continue
        turns = _sharpest_turns(builder, poses[k], forward)
        if not turns:
            continue
        gaps = [float(clearances(t, screen.centres, screen.radii, [j])[j]) for t in turns]
        if all(g < -screen.tol[j] for g in gaps):
            limits = "kappa_max" + (" and sharpness_max" if builder.family == "clothoid" else "")
            notes.append(
                f"even the sharpest turns {'out of' if forward else 'into'} pose "
                f"{_flat_index(legs, screen, k)} "
                f"{_fmt(poses[k].position)}, left and right, enter the inflated circle of "
                f"{_obstacle_name(obstacles, j)} (by {-gaps[0]:.6g} and {-gaps[1]:.6g}): "
                f"the pose is too close to it for {limits}"
            )
    return "".join(f"; {n}" for n in notes)


def _flat_index(legs: Sequence[Any], screen: _Screen, k: int) -> int:
    """The index in the repair's result of its pose ``k``: the joints of the multi-piece
    legs before it (:data:`PH_WAYPOINT_FOLLOW_RULE`) become poses too."""
    return k + sum(len(screen.joints_of(leg)) for leg in legs[:k])


def _flattened(
    poses: Sequence[Pose],
    legs: Sequence[Any],
    flyable: Sequence[bool],
    origin: Sequence[Any],
    screen: _Screen,
) -> tuple[list[Pose], list[Any], list[bool], list[Any]]:
    """The repair's poses, legs, their flyability and the poses' origins (None: not an added
    waypoint) with every multi-piece leg (:data:`PH_WAYPOINT_FOLLOW_RULE`) split into its
    pieces, whose joints become poses (of origin None)."""
    out_poses, out_legs, out_flyable, out_origin = [], [], [], []
    for k, leg in enumerate(legs):
        out_poses.append(poses[k])
        out_origin.append(origin[k])
        joints = screen.joints_of(leg)
        if joints:
            out_legs += leg.segments
            out_flyable += [flyable[k]] * len(leg.segments)
            out_poses += joints
            out_origin += [None] * len(joints)
        else:
            out_legs.append(leg)
            out_flyable.append(flyable[k])
    out_poses.append(poses[-1])
    out_origin.append(origin[-1])
    return out_poses, out_legs, out_flyable, out_origin


#: How far (relative to the larger of 1 and the poses' coordinates) an ``initial_legs``
#: path's ends may lie from its poses: far below any geometry of the field, far above the
#: rounding of a path's end evaluated from its start (1e-12 relative).
INITIAL_POSE_TOLERANCE = 1e-9


def _checked_initial_legs(initial_legs: Any, poses: Sequence[Pose]) -> list[Leg]:
    """``initial_legs`` as a list, after checking it has one :class:`Leg` per pair of
    consecutive ``poses``, each running from its pose to the next."""
    legs = list(initial_legs) if isinstance(initial_legs, list | tuple) else None
    if legs is None or len(legs) != len(poses) - 1 or not all(isinstance(leg, Leg) for leg in legs):
        raise ValueError(
            f"initial_legs must be {len(poses) - 1} Leg values (one per pair of consecutive "
            f"poses), got {initial_legs!r}"
        )
    scale = max(1.0, *(max(abs(p.x), abs(p.y)) for p in poses))
    for i, leg in enumerate(legs):
        for name, got, want in (
            ("start", leg.path.start, poses[i]),
            ("end", leg.path.end, poses[i + 1]),
        ):
            off = math.hypot(got.x - want.x, got.y - want.y)
            turn = abs(math.remainder(got.heading - want.heading, 2.0 * math.pi))
            if off > INITIAL_POSE_TOLERANCE * scale or turn > INITIAL_POSE_TOLERANCE:
                raise ValueError(
                    f"initial_legs[{i}] must {name} at poses[{i if name == 'start' else i + 1}] "
                    f"{want}, got {got} ({off:.3g} away, heading off by {turn:.3g} rad)"
                )
    return legs


def repair_with_waypoints(
    uav_id: str,
    poses: Sequence[Pose],
    builder: LegBuilder,
    obstacles: Sequence[Any],
    safety_radius: float,
    *,
    max_rounds: int = 12,
    push: str = "cluster",
    initial_legs: Sequence[Leg] | None = None,
) -> WaypointRepair:
    """Clear one UAV's path of obstacles by intermediate waypoints, round by round.

    Each round takes the first hit along the current path and either inserts its
    intermediate waypoint (:func:`intermediate_waypoint`) between the poses of the leg that
    holds the hit, or, when that leg ends at a waypoint added for the same cluster, moves
    that waypoint further outward (the chapter's "adjust the waypoint"), whichever gives the
    better pair of legs (flyable, then clear of the hit obstacle, then entering the fewest
    other circles, then the shortest path).  The legs through the waypoint are re-planned
    as the module docstring says; a waypoint whose legs still enter the obstacle is moved
    outward along its line to the smallest offset that clears.  Rounds repeat until no hit
    remains, ``max_rounds`` rounds have run, or :data:`NO_PROGRESS_ROUNDS` rounds in a row
    found nothing better (less total depth of the hits, then fewer hits).

    Parameters
    ----------
    uav_id : str
        Recorded in every :class:`~planner.plan.AddedWaypoint`.
    poses : sequence of Pose
        The UAV's poses (free headings already filled), at least two.
    builder : LegBuilder
        The family, ``kappa_max`` and (clothoid) sharpness bound.
    obstacles : sequence of obstacles
        Anything with ``.safety_circle``.
    safety_radius : float
        The UAV's safety radius (> 0).
    max_rounds : int
        Round limit (>= 0).
    push : {"cluster", "inside"}
        How far waypoints are moved outward (:func:`intermediate_waypoint`).
    initial_legs : sequence of Leg, optional
        The path to repair, one leg per pair of consecutive poses (e.g. the flyable track
        the cooperative loop has, rather than the builder's shortest legs between the
        poses); each must run from its pose to the next (to :data:`INITIAL_POSE_TOLERANCE`).
        Default: ``builder.build`` between consecutive poses.

    Returns
    -------
    WaypointRepair
        ``cleared=False`` with a reason when a given pose lies inside an inflated circle,
        when no waypoint can be constructed, at the round limit or without progress; the
        path is then the best attempt (least total depth, then fewest hits), and the reason
        says when even the sharpest turns at a given pose of the first remaining hit's leg
        enter the obstacle.
    """
    if not isinstance(uav_id, str) or not uav_id:
        raise ValueError(f"uav_id must be a non-empty string, got {uav_id!r}")
    poses = list(poses)
    if len(poses) < 2 or not all(isinstance(p, Pose) for p in poses):
        raise ValueError(f"poses must be at least two Pose values, got {poses!r}")
    if not isinstance(builder, LegBuilder):
        raise ValueError(f"builder must be a LegBuilder, got {type(builder).__name__}")
    r = positive_number("safety_radius", safety_radius)
    if isinstance(max_rounds, bool) or not isinstance(max_rounds, int) or max_rounds < 0:
        raise ValueError(f"max_rounds must be an integer >= 0, got {max_rounds!r}")
    if push not in PUSH_RULES:
        raise ValueError(f"push must be one of {list(PUSH_RULES)}, got {push!r}")
    centres, radii = _inflated(obstacles, r)
    screen = _Screen(centres, radii)
    labels = screen.labels

    if initial_legs is None:
        built = [builder.build(a, b) for a, b in zip(poses[:-1], poses[1:], strict=True)]
    else:
        built = _checked_initial_legs(initial_legs, poses)
    legs = [leg.path for leg in built]
    flyable = [leg.flyable for leg in built]
    origin: list[_Added | None] = [None] * len(poses)  # None for a given pose
    replanned: list[str] = []  # what _Replan options did, for the reason

    def result(rounds: int, cleared: bool, reason: str, hits=()) -> WaypointRepair:
        # PH_WAYPOINT_FOLLOW_RULE: a multi-piece leg's joints become poses of the result
        # (not added waypoints), its pieces legs.
        out_poses, out_legs, out_flyable, out_origin = _flattened(
            poses, legs, flyable, origin, screen
        )
        kept = [(i, p, o) for i, (p, o) in enumerate(zip(out_poses, out_origin, strict=True)) if o]
        added = tuple(
            AddedWaypoint(uav_id, p, i, "obstacle", o.round, o.reason) for i, p, o in kept
        )
        if replanned:
            reason += "; " + "; ".join(replanned)
        if not all(out_flyable):
            bad = [i for i, f in enumerate(out_flyable) if not f]
            reason += f"; leg(s) {bad} exceed kappa_max (no flyable leg of the family found)"
        return WaypointRepair(
            tuple(out_poses),
            Chain(out_legs),
            added,
            rounds,
            cleared,
            reason,
            all(out_flyable),
            tuple(hits),
            tuple(o.wp for _, _, o in kept),
        )

    # A given pose inside an inflated circle cannot be cleared by any path through it.
    if len(obstacles):
        pts = np.array([[p.x, p.y] for p in poses])
        gaps = np.hypot(pts[:, None, 0] - centres[:, 0], pts[:, None, 1] - centres[:, 1]) - radii
        bad = np.argwhere(gaps < -screen.tol[None, :])
        if bad.size:
            k, j = (int(v) for v in bad[0])
            return result(
                0,
                False,
                f"pose {k} {_fmt(pts[k])} lies inside the inflated circle of "
                f"{_obstacle_name(obstacles, j)} (by {-gaps[k, j]:.6g}): no path through it "
                "clears the obstacle",
                _current_hits(legs, obstacles, r, screen),
            )

    def state_key(hits: tuple[ObstacleHit, ...]) -> tuple:
        return (not all(flyable), sum(h.depth for h in hits), len(hits))

    best: tuple | None = None  # (key, rounds, poses, legs, flyable, origin, hits)
    rounds = 0
    stale = 0
    # A re-plan that gave the leg it already had leaves the path as it was: the next round
    # meets the same hit on the same path, and the options (values of the path, the hit and
    # the repair's caches) choose it again, so they are not weighed again.
    again: _Replan | None = None
    while True:
        hits = _current_hits(legs, obstacles, r, screen)
        if not hits:
            what = "clear from the start" if rounds == 0 else f"cleared in {rounds} round(s)"
            return result(rounds, True, what)
        key = state_key(hits)
        if best is None or key < best[0]:
            best = (key, rounds, list(poses), list(legs), list(flyable), list(origin), hits)
            stale = 0
        else:
            stale += 1
        why = ""
        if rounds >= max_rounds:
            why = f"round limit {max_rounds} reached"
        elif stale >= NO_PROGRESS_ROUNDS:
            why = f"no progress in {stale} rounds"
        ends = np.cumsum([float(leg.length) for leg in legs])
        if why:
            _, kept, poses[:], legs[:], flyable[:], origin[:], hits = best
            first = hits[0]
            ends = np.cumsum([float(leg.length) for leg in legs])
            i = min(int(np.searchsorted(ends, first.deepest_s)), len(legs) - 1)
            return result(
                rounds,
                False,
                f"{why} with {len(hits)} hit(s) left (the best attempt, after round {kept}, is "
                f"kept); the first enters {_obstacle_name(obstacles, first.obstacle_index)} "
                f"at s = {first.entry_s:.6g} (depth {first.depth:.6g})"
                + _trap_note(
                    builder, poses, origin, i, first.obstacle_index, screen, obstacles, legs
                ),
                hits,
            )
        hit = hits[0]
        name = _obstacle_name(obstacles, hit.obstacle_index)
        i = min(int(np.searchsorted(ends, hit.deepest_s)), len(legs) - 1)
        total = float(ends[-1])
        if again is not None:
            choice: _Option | _Replan = again
        else:
            options, why = _insert_options(
                builder, hit, push, screen, i, poses, legs, total, rounds, name
            )
            options += _adjust_options(
                builder, hit, screen, labels, i, poses, legs, origin, total, rounds, name
            )
            replans = _replan_options(builder, hit, screen, i, poses, legs, total)
            if not options and not replans:
                return result(rounds, False, f"no intermediate waypoint for {name}: {why}", hits)
            choice = _least([*options, *replans])
            rep = min(replans, key=lambda o: o.key, default=None)
            if (
                rep is not None
                and rep.key[:3] == (False, False, 0)
                and choice.key[:3] == (False, False, 0)
                and rep.length <= choice.length * (1.0 + LENGTH_TIE_TOLERANCE)
            ):
                choice = rep  # the same path without another waypoint
        rounds += 1
        if isinstance(choice, _Replan):
            again = choice if _unchanged(choice, legs, flyable) else None
            legs[i] = choice.choice.leg.path
            flyable[i] = choice.choice.leg.flyable
            # Indices as in the result, joints of multi-piece legs counted as poses.
            first, last = _flat_index(legs, screen, i), _flat_index(legs, screen, i + 1) - 1
            which = f"leg {first}" if first == last else f"legs {first}-{last}"
            at = _flat_index(legs, screen, choice.pose)
            replanned.append(
                f"round {rounds}: {which} re-planned around {name} next to pose {at} "
                f"({choice.choice.how})"
            )
            continue
        again = None
        meta = replace(choice.meta, reason=f"{choice.meta.reason}; {choice.legs_note()}")
        t = choice.through
        new_legs = [t.into.leg.path, t.out.leg.path]
        new_flyable = [t.into.leg.flyable, t.out.leg.flyable]
        k = choice.index
        if choice.kind == "insert":
            legs[k : k + 1] = new_legs
            flyable[k : k + 1] = new_flyable
            poses.insert(k + 1, t.pose)
            origin.insert(k + 1, meta)
        else:
            legs[k - 1 : k + 1] = new_legs
            flyable[k - 1 : k + 1] = new_flyable
            poses[k] = t.pose
            origin[k] = meta
