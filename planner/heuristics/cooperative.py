"""Methods ``"curvature"`` and ``"waypoint"``: the chapter's cooperative loop for a whole team.

:func:`cooperative_plan` runs steps (i)-(vii) of DESIGN.md ("The problem") for every UAV of
a scenario at once:

(i) **flyable** paths through each UAV's poses (its waypoints, free headings filled by
    :data:`~planner.heuristics.legs.FREE_HEADING_RULE`):

    - ``repair="waypoint"``, Dubins/clothoid: the shortest flyable leg per pose pair
      (:class:`~planner.heuristics.legs.LegBuilder`);
    - ``repair="curvature"``, Dubins/clothoid: turns at ``curvature_ratio * kappa_max``
      (:func:`planner.heuristics.curvature.initial_legs`; Dubins legs tighter where that
      loops, :data:`~planner.heuristics.curvature.LOOP_FREE_START_RULE`), so that there is
      curvature left to raise;
    - PH (both repairs), as in section 4.4.3 of the chapter: the Hermite quintics with default
      end-derivative magnitudes are the stage ``initial``
      (:func:`planner.heuristics.ph_chain.initial_chain`); made curvature-continuous at the
      joints and then within ``kappa_max`` they are the stage ``flyable``
      (:func:`~planner.heuristics.ph_chain.continuous_chain`); when no such chain is within
      ``kappa_max``, each leg's shortest flyable PH quintic (tangent-continuous only, noted).

    Dubins and clothoid paths are flyable by construction, so for them the stages
    ``initial`` and ``flyable`` hold the same paths (the note says so).
(ii) **safe** from obstacles, each UAV on its own: the intermediate-waypoint algorithm
    (:func:`planner.heuristics.waypoint.repair_with_waypoints`) or the safety-circle algorithm
    (:func:`planner.heuristics.curvature.repair_with_curvature`; PH:
    :func:`planner.heuristics.ph_chain.clear_by_speeds`).  See :data:`CURVATURE_FALLBACK_RULE`
    for an obstacle that no curvature within the bound clears.
(iii) the **lengths**, (iv) the **reference**: the latest arrival ``length / speed`` of the
    safe paths (with equal speeds, the longest safe path);
(v) **stretch** every other path to arrive with it
    (:func:`planner.heuristics.stretch.stretch_to_length`, exact to
    :data:`LENGTH_TOLERANCE` relative; where it cannot, :data:`DETOUR_RULE`, then (Dubins,
    clothoid) :data:`LENGTH_SWAP_RULE`, and where no length between a shape change and a loop
    exists, :data:`RAISED_ARRIVAL_RULE`);
(vi) **re-check**: obstacles (:func:`planner.heuristics.conflicts.obstacle_hits`) and
    inter-UAV conflicts in time (:func:`planner.heuristics.conflicts.separation_hits`);
(vii) **adjust** and repeat from (iii): an obstacle hit created by stretching gets an
    intermediate waypoint at that hit and the UAV's safe path is re-planned through it
    (:data:`STRETCH_HIT_RULE`); an inter-UAV conflict gets a separation waypoint for one UAV
    of the pair (:data:`SEPARATION_RULE`), chosen by predicting the next round.  Added
    waypoints enter the path by :data:`ADJUSTMENT_RULE`.  Inter-UAV conflicts are never
    ignored: a run that ends with one is ``round_limit`` (or ``infeasible`` when no
    separation waypoint can be flown) with the conflict in its ``reason``.

The method never judges itself: it returns ``Status.UNVERIFIED`` when its own checks pass,
and :func:`planner.plan` lets :func:`planner.safety.verify` decide.  ``Status.INFEASIBLE``
(with ``Plan.reason``) means a step failed honestly (no repair cleared an obstacle, a path
could not be stretched exactly, no PH chain within ``kappa_max``); ``Status.ROUND_LIMIT``
means ``max_rounds`` rounds ended with conflicts left.  With ``arrival == "free"`` there is
no equalisation: the stage ``equal length`` is omitted (the ``safe`` stage's note says so),
and inter-UAV conflicts are still resolved.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from planner.families import OptionError, check_family
from planner.geometry import Pose
from planner.heuristics.legs import (
    FREE_HEADING_RULE,
    Leg,
    LegBuilder,
    LegMemo,
    flyable_length_lower_bound,
    sharpness_option,
    waypoint_poses,
)

#: The two obstacle repairs: the method names of the registry.
REPAIRS = ("waypoint", "curvature")

#: Rounds of steps (iii)-(vii) by default.  Each round can fix every conflict it finds
#: (one adjustment per UAV); the chapter's scenarios need one to three.
DEFAULT_MAX_ROUNDS = 8

#: Lengths count as equal (and a path as already long enough) to this, relative to the
#: target: the accuracy the stretch root-finder promises (brief of issue 3).
LENGTH_TOLERANCE = 1e-9

#: Where the intermediate-waypoint repair of a PH path starts (shown with PH plans).
PH_REPAIR_START_RULE = (
    "the intermediate-waypoint repair of a PH path starts from the UAV's current PH legs (in "
    "step (ii) its flyable track: the curvature-continuous chain, or its tangent-continuous "
    "legs when there is none; in a later round the legs the round changed), not from the "
    "shortest PH legs re-built between its poses, unless a leg is not a single PH quintic; "
    "only legs through an added waypoint are re-planned"
)

#: A PH chain is flyable when ``max |kappa| / kappa_max`` is at most ``1 +`` this: the
#: verifier's own allowance (:data:`planner.safety.CURVATURE_TOLERANCE`).
FLYABLE_TOLERANCE = 1e-9

#: A separation waypoint is offset sideways from the adjusted UAV's path by the sum of the
#: two safety radii plus the conflict's depth, times ``1 + SEPARATION_GROWTH * k`` for the
#: ``k``-th earlier separation waypoint of the same pair: a repeated conflict of the same
#: two UAVs gets a wider berth each time instead of the same waypoint again.
SEPARATION_GROWTH = 1.0

#: When the stretch cannot reach the target (a straight PH leg keeps its length whatever its
#: end-derivative magnitudes), DETOUR_RULE: a waypoint offset sideways from the midpoint of
#: the longest leg (same heading) is scanned outward from DETOUR_FIRST_FRACTION of the leg's
#: chord, growing by DETOUR_GROWTH per step (at most DETOUR_SCAN_STEPS steps, then at most
#: DETOUR_BISECTIONS bisections), until the re-planned path is flyable, clear and within
#: DETOUR_SHORTFALL of the target below it; the stretch then finishes exactly.  1% of the
#: target is well within what a curved leg's shape parameters can add.  Where the stretch
#: cannot (a PH leg at its curvature bound), the bisection goes on: 48 halvings of the
#: bracket reach the length tolerance (1e-9 relative) wherever the length is continuous in
#: the offset.
DETOUR_SHORTFALL = 0.01
#: DETOUR_RULE's screen: an offset is re-planned with the family's legs only when its
#: Dubins lower bound (:meth:`_Detour.bound`) is at most the target and within
#: DETOUR_SCREEN_SHORTFALL below it; further below, it counts in the scan and the
#: bisection as a length below the target (at the bound) without a re-plan.  This is a
#: heuristic, not a bound.  On the branch that grows continuously from the unsplit path the
#: family's legs through a waypoint are within a fraction of a percent of the Dubins legs
#: (PH on the built-in detours: median 0.01%, 90% within 0.15%), so a family length within
#: DETOUR_SHORTFALL of the target there has a Dubins length within DETOUR_SCREEN_SHORTFALL
#: (five times as wide) of it.  Passed over are family legs that loop where the Dubins legs
#: do not (clothoid legs through waypoints near two_uav_polygons' paths: 55-77 against
#: Dubins 30), whose length lands within DETOUR_SHORTFALL of a target only by chance.
#: Where the Dubins length jumps over the whole window (its legs loop before they are long
#: enough: ~31 -> ~55 for targets of 41-50 on two_uav_polygons) a side costs no re-plan
#: instead of 5-20; where it reaches the window only far out (~13 for a target of 55
#: there) only offsets near that are re-planned.
DETOUR_SCREEN_SHORTFALL = 0.05
#: DETOUR_RULE's stretch is tried at once on a re-planned path within DETOUR_TRY_SHORTFALL
#: below the target; one further below (but within DETOUR_SHORTFALL) waits until the side's
#: search has ended, and the waiting ones are then tried nearest the target first.  A
#: stretch that fails is the costliest step of a detour (PH: the speeds, then three Dubins
#: guides, 15-100 ms against 1-2 ms for a re-plan of the search), and it fails where the
#: legs are near their curvature bound and the shortfall is large (two_uav_ph: the PH
#: speeds add 0.5% to a path 0.85% short); the bisection roughly halves the shortfall with
#: each re-plan, so half the window costs about one more re-plan and spares such stretches.
DETOUR_TRY_SHORTFALL = 0.5 * DETOUR_SHORTFALL
#: DETOUR_AIM_RULE: the aimed length, DETOUR_AIM_SHORTFALL below the target: the middle of
#: DETOUR_TRY_SHORTFALL's window, so that the family's excess over the Dubins bound may grow
#: or shrink by a quarter of a percent between the first offset and the aimed one and the
#: re-planned path still lands where the stretch is tried at once (two_uav_ph's PH detour:
#: the excess grows from 0.011 to ~0.04 over offsets 0.42-1.6, 0.1% of the target).
DETOUR_AIM_SHORTFALL = 0.5 * DETOUR_TRY_SHORTFALL
#: DETOUR_AIM_RULE's re-plans per side at most: the first aim, and one corrected by the
#: excess measured there (a secant step of the excess) when the first lands more than
#: DETOUR_TRY_SHORTFALL below the target (within DETOUR_SHORTFALL or farther below); a
#: third would cost what the scan's next re-plan does.
DETOUR_AIM_STEPS = 2
#: DETOUR_AIM_RULE solves for the aimed offset on the closed-form Dubins bound to this
#: share of the leg's chord: far finer than the window the aim allows (a quarter of a
#: percent of the length), at a few dozen Dubins lengths' cost.
DETOUR_AIM_XTOL = 1e-9
DETOUR_AIM_RULE = (
    "each side first aims its offset: where the path re-planned through the first scan "
    f"offset is flyable and clear but more than {DETOUR_TRY_SHORTFALL:.1%} short of the "
    "target, the offset (within the scan's range) at which the shortest Dubins legs at "
    "kappa_max plus that path's excess over them are "
    f"{DETOUR_AIM_SHORTFALL:.2%} below the target is re-planned, and once more with the "
    f"excess measured there if that path is still more than {DETOUR_TRY_SHORTFALL:.1%} "
    f"short; an aimed path within {DETOUR_SHORTFALL:.0%} below the target counts as found "
    "by the search, whose scan then goes on as before unless one is stretched exactly"
)
DETOUR_RULE = (
    "when the stretch cannot reach the target length, a waypoint offset sideways from the "
    "midpoint of the longest leg (then 0.3 and 0.7 of it, then the next leg; first the side "
    "through whose first offset the shortest Dubins legs at kappa_max are the longer, left "
    "on a tie) is moved outward, past offsets whose re-planned legs are not flyable or clear, "
    f"until the re-planned path is flyable, clear and within {DETOUR_SHORTFALL:.0%} below "
    "the target; the stretch then makes it exact (at once for a path within "
    f"{DETOUR_TRY_SHORTFALL:.1%} below the target, for the others nearest the target first "
    "once the side's search has ended), or the bisection on the offset does (a "
    "bracket across which the length jumps, a loop appearing, is given up; at offset 0 the "
    "bracket ends at the path re-planned through the point on the path itself); an offset "
    "through which even the shortest Dubins legs at kappa_max are too long is not "
    "re-planned and counts as beyond the target, and one through which they are more than "
    f"{DETOUR_SCREEN_SHORTFALL:.0%} shorter than the target is not re-planned either and "
    "counts as short of it; " + DETOUR_AIM_RULE
)
DETOUR_FIRST_FRACTION = 0.02
DETOUR_GROWTH = 1.6
DETOUR_SCAN_STEPS = 12
DETOUR_BISECTIONS = 48
#: The bisection of DETOUR_RULE gives up on a bracket whose length difference is still more
#: than DETOUR_JUMP_SHARE of its first value after DETOUR_JUMP_HALVINGS halvings: a length
#: continuous in the offset (even like a square root, at a tangency) would have shrunk it
#: 4-fold or more by then (to half the share), so the length jumps inside (the word
#: changes, a loop appears) and no offset in the bracket has the target length.  The margin
#: is 2x for a square root; a length steeper than ``d**(1/4)`` at the bracket's end would
#: be given up too (such brackets hold a tangency of a loop, not a detour worth taking).  (10
#: halvings, 32-fold, gave up on the same brackets of the built-in scenarios, each of the
#: 6 extra halvings costing a family re-plan.)
DETOUR_JUMP_HALVINGS = 4
DETOUR_JUMP_SHARE = 0.5
#: An offset of DETOUR_RULE is not re-planned when a lower bound on its length exceeds the
#: target: the legs' :func:`~planner.heuristics.legs.flyable_length_lower_bound` through the
#: waypoint plus the other legs; pruned offsets exceed the target by percents.
#: Where along a leg (fractions of its length) a detour waypoint is offset from, in order:
#: the midpoint first; off-centre anchors for legs whose halves are not flyable through it.
DETOUR_ANCHORS = (0.5, 0.3, 0.7)

#: LENGTH_SWAP_RULE's grid: the replacement waypoint is moved outward from the other side's
#: intermediate waypoint along its line (away from the obstacle's centre) by these shares of
#: the obstacle's inflated radius: from the waypoint itself (0) to two radii beyond it, in
#: steps of an eighth of a radius.  Clothoid and Dubins legs threading a gap between two
#: inflated circles are clear only over a few tenths of a radius (two_uav_polygons: UAV2's
#: replacement east of obstacle 1 is clear from 0.63 to 0.86 radii out at the heading found),
#: so a coarser step misses such gaps; two radii are about as far as a detour around one
#: obstacle reaches before the legs are longer than any target a loop does not give.
SWAP_EXTENSIONS = tuple(k / 8.0 for k in range(17))
#: ... and its heading is turned from the waypoint's own (parallel to the hit's chord) by
#: multiples of this (radians, both ways, half a turn each way): the clear headings of a
#: waypoint between two obstacles span 10-20 degrees (two_uav_polygons: 57.5-68.5 degrees
#: turned at 0.75 radii out), so a 15-degree step can straddle them.
SWAP_TURN_STEP = math.radians(5.0)
#: LENGTH_SWAP_RULE gives up after root-finding this many brackets (those whose ends are both
#: flyable and clear, inner extensions and smaller turns first): each costs about ten leg
#: pairs built, and the grid's brackets beyond the first few hold loops or near-misses.
SWAP_MAX_BRACKETS = 6
#: A grid bracket across the target whose lengths differ by more than this share of the
#: target holds a jump (a loop appearing, the word changing), not a continuous crossing.
SWAP_JUMP_SHARE = 0.1
#: The heading root-finder (Illinois regula falsi) stops where the length is within this
#: share of LENGTH_TOLERANCE of the target, so that the chain's own sum of the legs (rounded
#: differently, ~1e-15) is still within the tolerance; or after SWAP_ROOT_STEPS steps (the
#: length is smooth in the heading inside a bracket, where the method converges
#: superlinearly: 5-7 steps on the built-in plans), or when the bracket is as narrow as
#: SWAP_XTOL radians (a length that jumps inside it).
SWAP_ROOT_SHARE = 0.25
SWAP_ROOT_STEPS = 60
SWAP_XTOL = 1e-15
LENGTH_SWAP_RULE = (
    "when neither the stretch nor a detour waypoint brings a Dubins or clothoid path to the "
    "target length, an intermediate waypoint added for an obstacle is replaced by one on the "
    "obstacle's other side: the other side's intermediate waypoint for the obstacle's hit of "
    "the unsplit leg between the poses on either side of the replaced one, moved outward "
    "along its line (0 to 2 inflated radii, in eighths) with its heading turned (up to half "
    "a turn either way, in 5-degree steps); on that grid the two legs' lengths (the shortest "
    "Dubins path, or the clothoid word table at kappa_max, an upper bound on the clothoid "
    "leg) bracket the target between neighbouring headings, and where the family's legs at "
    "both ends are clear, the heading is root-found until the path is exact; the first "
    f"exact, clear path is the UAV's stretched path (at most {SWAP_MAX_BRACKETS} brackets "
    "are root-found; none found: the plan goes on by raised_arrival_rule)"
)

#: How a waypoint added by an adjustment (steps (v) and (vii)) enters a UAV's path.
ADJUSTMENT_RULE = (
    "a waypoint added by an adjustment (separation, a stretched path's obstacle hit, a "
    "length detour) replaces only the leg it falls in, by the family's two shortest flyable "
    "legs through it; the other legs keep their shape (PH: the joints at the new waypoint "
    "are tangent- but not curvature-continuous); the path is then made safe again"
)

#: A side test (unit normal against a unit direction, or against a position difference in
#: scenario units) this close to zero is undecided: headings that are parallel to rounding.
SIDE_TOLERANCE = 1e-9

#: How an inter-UAV conflict is resolved (recorded in every plan's options).
SEPARATION_RULE = (
    "for the earliest conflict of a pair (deepest moment t), candidates in this order: the "
    "UAV with more length slack (target length minus its safe length; a tie goes to the "
    "later UAV in scenario order) gets a waypoint at its own position at t, offset "
    "perpendicular to its heading by r_a + r_b + depth (growing by one such amount for each "
    "earlier separation waypoint of the pair), with its heading there, first on the side "
    "the other UAV comes from (the part of its path it has already flown at t), then on the "
    "other side; then the same two for the other UAV; then, to change the timing instead, "
    "the same offset on either side halfway between the start of the leg and the conflict "
    "(first UAV, then the other).  A candidate inside an inflated obstacle circle, or whose "
    "re-planned path is not flyable and safe, is passed over; the first whose predicted next "
    "round (targets recomputed, both UAVs stretched) stretches exactly and leaves the pair "
    "without conflict is taken, else the best prediction (exact, shallowest, shortest); one "
    "adjustment per UAV per round"
)

#: What the safety-circle method does when curvature alone cannot clear an obstacle.
CURVATURE_FALLBACK_RULE = (
    "when no curvature within kappa_max clears an obstacle, the intermediate waypoints of "
    "the waypoint algorithm are added for it and the curvature repair is run again through "
    "the new poses (unless fallback_detour_rule's Dubins shortcut applies), whose path is "
    "kept unless the waypoint legs are shorter (fallback_detour_rule); the attempts made are "
    "recorded in the history"
)

#: What happens when a UAV cannot be stretched to the reference length.
RAISED_ARRIVAL_RULE = (
    "when a UAV cannot be stretched to the reference length (no stretch of its paths reaches "
    "it: bounded-curvature paths through tight turns may have no length between a shape "
    "change and a loop), the common arrival is raised to the latest at which every such UAV "
    "has its safe length plus its smallest loop, and every UAV, the reference included, is "
    "stretched to it; UAVs that then cannot be raise it once more the same way (at the first "
    "raise the UAVs whose loops set it are stretched after the others, and once one of the "
    "others cannot be, only when those cannot raise it further, for the plan's reason: "
    "their own loops fit, so they cannot raise it); if one still cannot be, the plan is "
    "infeasible with every reason"
)

#: What the safety-circle method keeps of its fallback (:data:`CURVATURE_FALLBACK_RULE`).  The
#: curvature repair through the fallback's waypoints starts again from turns at
#: ``curvature_ratio * kappa_max``, and from there it may settle on another route (a loop or
#: a wide turn the reduced curvature forced) instead of other turns on the route of the
#: waypoint legs: two_uav_polygons clothoid UAV1 78.02 against the legs' 41.38 (the plan was
#: 190.55, now 77.22), five_uav_ellipses Dubins UAV5 279.19 against 188.23.  The legs are the
#: fallback's own flyable legs, each within kappa_max (bent turns raised toward it, or
#: hugging a waypoint's circle), so they are a repair of the same kind and the shorter one
#: is kept.
FALLBACK_DETOUR_RULE = (
    "of the curvature repair through the fallback's intermediate waypoints and the waypoint "
    "legs through them (the fallback's own flyable legs, each within kappa_max), the shorter "
    "safe path is kept (the waypoint legs unless the curvature repair is shorter by more "
    "than rounding); Dubins legs that are each the shortest Dubins path at kappa_max are "
    "kept without running the curvature repair, which by Dubins' theorem cannot be shorter"
)

#: :data:`FALLBACK_DETOUR_RULE`'s rounding: the curvature repair through the waypoints must
#: be shorter than their legs by more than this, relative; two lengths of one path computed
#: by different sums differ by ~1e-15, and a real shortcut is far larger.
FALLBACK_SHORTER_RTOL = 1e-12

#: How many times :data:`RAISED_ARRIVAL_RULE` may raise the arrival: once for the UAVs that
#: could not be stretched, once more for those that then cannot reach the raised length.
MAX_ARRIVAL_RAISES = 2

#: What happens when a stretched path hits an obstacle its safe path cleared.
STRETCH_HIT_RULE = (
    "an obstacle hit by a stretched path first keeps the safe leg it lies in as it is in the "
    "next round's stretch (Dubins, clothoid: the stretch goes to other legs); a hit in a leg "
    "already kept or in the only leg not kept, and any PH hit, gets the intermediate waypoint "
    "of the waypoint algorithm for that hit (on the stretched path), inserted into the UAV's "
    "poses, and the UAV's safe path is re-planned through them; the next round re-stretches"
)


#: PH paths are curvature-continuous (DESIGN.md: flyable) at the end of every stage.
PH_CONTINUITY_RULE = (
    "every PH path the loop accepts is curvature-continuous at its joints and within "
    "kappa_max: where the safe stage (the waypoint repair's legs, a Dubins follower's "
    "pieces, the curvature fallback) leaves PH legs that are only tangent-continuous, they "
    "are replaced by the curvature-continuous chain of least length through the UAV's "
    "waypoints (its own and the added ones: a follower's joints dropped), else through all "
    "its poses (from the legs' own speeds, then from the default ones; where the repair's "
    "own fit from the default speeds found none, PH_G2_GUIDE_RULE's follower of the "
    "shortest CC guides is tried before these re-fits), cleared by speeds "
    "(keeping continuity) where it hits; the stretch changes speeds keeping continuity, and "
    "a guide or detour stretch is re-fitted the same way through its poses, then stretched "
    "by speeds to the exact length; a UAV for which none of this gives a curvature-"
    "continuous path is not safe (or not stretched), with the reason"
)
#: DETOUR_RULE's PH candidates are re-fitted curvature-continuous (three NLPs each,
#: ~0.1-0.5 s) until this many have failed; then PH_G2_DETOUR_RULE (closed-form guides,
#: tiny Newton solves) is tried instead of the rest of them (a budget, not a proof: where
#: the first re-fits fail the others mostly do too: two_uav_polygons' UAV2 ten of ten, the
#: five-UAV PH plans 70 of 72, together over a minute; two, since two_uav_ph's detour
#: searched left first and trying every track takes two).  For the same reason a guide
#: stretch that is not curvature-continuous tries PH_G2_DETOUR_RULE before its re-fit.
PH_DETOUR_REFITS = 2
#: Where neither the speeds, the guide nor DETOUR_RULE's waypoint give a PH path of the
#: target length that is curvature-continuous (a tight path: its shortest legs through a
#: waypoint loop, or its re-fit through the detour has no continuous chain within kappa_max).
PH_G2_DETOUR_RULE = (
    "where the speeds give no curvature-continuous PH path of the target length (tried "
    "before a guide stretch that jumps in curvature is re-fitted, and in place of DETOUR_RULE's "
    f"re-fits once {PH_DETOUR_REFITS} have failed, then given up; for a PH_G2_GUIDE_RULE "
    "follower, before "
    "its speeds), every leg is re-made as PH quintics "
    "following the shortest "
    "continuous-curvature (CC) path between its poses (turns at "
    "planner.heuristics.stretch.G2_GUIDE_RATIO of kappa_max, sharp clothoids), each quintic "
    "matching its guide piece's end poses and end curvatures (so the joints are curvature-"
    "continuous by construction), and one leg (longest first) gets a detour waypoint offset "
    "sideways from its middle (then 0.3, 0.7 of it; left, then right), its heading the path's "
    "there turned by 0, +-90, +-45, +-135 degrees; the offsets are screened on the CC guides' "
    "closed-form lengths and the followers' total length is root-found (brentq) on the "
    "offset to the target where the screen brackets it within one CC word (word changes "
    "located by bisection; a bracket whose detour cuts an inflated circle at both ends is "
    "passed over); kept when exact, within kappa_max and clear, else the next bracket, "
    "family and leg"
)
#: Where PH_CONTINUITY_RULE's re-fits find no curvature-continuous chain (a waypoint the
#: repair placed with a heading no speeds of a chain can bend to within kappa_max).
PH_G2_GUIDE_RULE = (
    "where no curvature-continuous PH chain through a UAV's safe poses is flyable and clear "
    "(for the follower of the shortest CC guides: where the repair's own fit from the "
    "default speeds is none, before PH_CONTINUITY_RULE's re-fits), its path is re-made as "
    "PH quintics following continuous-curvature (CC) guides through "
    "its waypoints (its own and the added ones, headings as placed): the shortest CC legs "
    "at planner.heuristics.stretch.G2_GUIDE_RATIO of kappa_max with sharp clothoids "
    "(G2_GUIDE_SHARPNESS times its square), or, where their follower is not clear, CC "
    "legs repaired by the clothoid family's own safe step at the guides' limits: from those "
    "waypoints (the same repair method; for the curvature method also the waypoint one), "
    "and by the waypoint repair from the waypoints that the Dubins family's waypoint repair "
    "at the guides' curvature places, starting from the waypoints the PH repair started "
    "from (Dubins legs are the sharp guides' limit: their repair detours least, where a "
    "heading the PH repair placed may need a loop), the shortest follower kept; one "
    "quintic per guide part of at most a quarter turn matching its end "
    "poses and end curvatures (curvature-continuous by construction), kept when within "
    "kappa_max (exact peaks), curvature-continuous and clear; such a path is stretched by "
    "PH_G2_DETOUR_RULE through its guides' poses (closed forms and tiny Newton solves), "
    "else by speeds (keeping continuity), else as any PH path (a stretch that must keep "
    "some legs as they are, after a separation repair, goes as any PH path's)"
)
#: Joints count as curvature-continuous when the curvature jumps by at most this times
#: kappa_max: :data:`planner.heuristics.ph_chain.CONTINUITY_RTOL`, what the chains' Newton
#: polish guarantees, a thousand times below the verifier's
#: :data:`planner.safety.CURVATURE_JUMP_TOLERANCE`.
PH_JOINT_RTOL = 1e-9


# --------------------------------------------------------------------------------------
# Per-UAV state
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Added:
    """A waypoint this run inserted, before its final index is known."""

    pose: Pose
    kind: str
    round: int
    reason: str


@dataclass(frozen=True)
class _Track:
    """One UAV's current poses, legs and path, and the waypoints added so far."""

    poses: tuple[Pose, ...]
    legs: tuple[Any, ...]
    path: Any
    added: tuple[_Added, ...] = ()
    #: PH only: the :class:`~planner.heuristics.ph_chain.PHChain` of ``path``, if it is one.
    chain: Any = None
    #: PH only: the poses of the CC guides ``legs`` follow (:data:`PH_G2_GUIDE_RULE`), ()
    #: for a track that is no such follower.
    g2_waypoints: tuple[Pose, ...] = ()


@dataclass(frozen=True)
class _Safe:
    """Outcome of step (ii) for one UAV."""

    track: _Track
    cleared: bool
    reason: str
    note: str


def _new_stretch_memo() -> Any:
    from planner.heuristics.stretch import StretchMemo

    return StretchMemo()


def _new_repair_memo() -> Any:
    from planner.heuristics.curvature import RepairMemo

    return RepairMemo()


@dataclass(frozen=True)
class _Config:
    """The resolved options and the per-UAV constants every step needs."""

    family: str
    repair: str
    max_rounds: int
    curvature_ratio: float | None
    sharpness: Mapping[str, float]
    obstacles: tuple[Any, ...]
    builders: Mapping[str, LegBuilder]
    kappa: Mapping[str, float]
    radius: Mapping[str, float]
    speed: Mapping[str, float]
    equalise: bool
    #: One per plan (per config): its stretches share their repeated detour measurements.
    stretch_memo: Any = field(default_factory=_new_stretch_memo, compare=False, repr=False)
    #: One per plan: its safety-circle repairs share the legs (Dubins, clothoid) of pose
    #: pairs repaired before (the fallback's second attempt, every separation candidate).
    repair_memo: Any = field(default_factory=_new_repair_memo, compare=False, repr=False)
    #: One per plan: the curvature-continuous PH chain by (poses, kappa_max), which step (i)
    #: and both repairs ask for on the same poses (the fit is deterministic).
    chain_memo: dict[tuple[tuple[Pose, ...], float], Any] = field(
        default_factory=dict, compare=False, repr=False
    )
    #: One per plan: step (v)'s stretch of a track (by identity, kept alive here) to a
    #: target with kept legs in a round, which a separation candidate's prediction computes
    #: for the next round and that round, when it takes the candidate, asks for again.
    stretch_one_memo: dict[tuple[Any, ...], tuple[Any, ...]] = field(
        default_factory=dict, compare=False, repr=False
    )
    #: One per plan: the inter-UAV conflicts of a set of paths (by identity, kept alive
    #: here): the taken candidate's prediction measured the pair's next paths, which for a
    #: team of two are the whole next round's.
    separation_memo: dict[tuple[Any, ...], tuple[Any, ...]] = field(
        default_factory=dict, compare=False, repr=False
    )
    #: One per plan, shared by every builder of ``builders``: the legs they built, by the
    #: exact bits of their poses.  The waypoint repair starts from the builder's legs between
    #: the poses, which step (i) (Dubins, clothoid) or an earlier repair built already.
    leg_memo: LegMemo = field(default_factory=LegMemo, compare=False, repr=False)
    #: One per plan: the obstacle hits of a path (by identity, kept alive here), which step
    #: (vi) asks again of a UAV's stretch that a round kept.
    hits_memo: dict[tuple[str, int], tuple[Any, tuple[Any, ...]]] = field(
        default_factory=dict, compare=False, repr=False
    )
    #: One per plan: whether a path meets an obstacle (by identity, kept alive here), which
    #: the curvature fallback asks again of the chain its waypoint repair made continuous.
    meets_memo: dict[tuple[str, int], tuple[Any, bool]] = field(
        default_factory=dict, compare=False, repr=False
    )
    #: One per plan: PH_G2_DETOUR_RULE's result for a track (by identity, kept alive here),
    #: a target and a round, which a stretch may ask for twice (PH_DETOUR_REFITS).
    g2_detour_memo: dict[tuple[Any, ...], tuple[Any, ...]] = field(
        default_factory=dict, compare=False, repr=False
    )
    #: Each UAV's own poses (start, waypoints, finish), filled by step (i): the poses a
    #: curvature-continuous PH re-fit keeps with the added waypoints (PH_CONTINUITY_RULE).
    own_poses: dict[str, tuple[Pose, ...]] = field(default_factory=dict, compare=False, repr=False)


def _separation_hits(paths: Mapping[str, Any], cfg: _Config) -> tuple[Any, ...]:
    """:func:`planner.heuristics.conflicts.separation_hits` of ``paths`` with the UAVs'
    speeds and radii, remembered in ``cfg`` (the paths are compared by identity, in their
    order, which orders the result)."""
    from planner.heuristics import conflicts

    key = tuple((u, id(p)) for u, p in paths.items())
    kept = cfg.separation_memo.get(key)
    if kept is None or any(a is not b for a, b in zip(kept[0], paths.values(), strict=True)):
        hits = conflicts.separation_hits(
            paths, {u: cfg.speed[u] for u in paths}, {u: cfg.radius[u] for u in paths}
        )
        kept = (tuple(paths.values()), hits)
        cfg.separation_memo[key] = kept
    return kept[1]


def _obstacle_hits(uav_id: str, path: Any, cfg: _Config) -> tuple[Any, ...]:
    """:func:`planner.heuristics.conflicts.obstacle_hits` of the UAV's ``path``, remembered
    in ``cfg`` (by the path's identity)."""
    from planner.heuristics import conflicts

    key = (uav_id, id(path))
    kept = cfg.hits_memo.get(key)
    if kept is None or kept[0] is not path:
        radius = cfg.radius[uav_id]
        # A PH stretch along a Dubins guide measured its path's hits already.
        hits = cfg.stretch_memo.hits_of(path, cfg.obstacles, radius)
        if hits is None:
            hits = conflicts.obstacle_hits(path, cfg.obstacles, radius)
        kept = (path, hits)
        cfg.hits_memo[key] = kept
    return kept[1]


def _meets_obstacle(uav_id: str, path: Any, cfg: _Config) -> bool:
    """:func:`planner.heuristics.conflicts.meets_obstacle` of the UAV's ``path``,
    remembered in ``cfg`` (by the path's identity)."""
    from planner.heuristics import conflicts

    key = (uav_id, id(path))
    kept = cfg.meets_memo.get(key)
    if kept is None or kept[0] is not path:
        kept = (path, conflicts.meets_obstacle(path, cfg.obstacles, cfg.radius[uav_id]))
        cfg.meets_memo[key] = kept
    return kept[1]


def _continuous_chain(poses: Sequence[Pose], kappa: float, cfg: _Config) -> Any:
    """:func:`planner.heuristics.ph_chain.continuous_chain`, remembered in ``cfg``."""
    from planner.heuristics import ph_chain

    key = (tuple(poses), kappa)
    if key not in cfg.chain_memo:
        cfg.chain_memo[key] = ph_chain.continuous_chain(poses, kappa)
    return cfg.chain_memo[key]


def _joint_gap(legs: Sequence[Any]) -> float:
    """The largest curvature jump at a joint of the pieces of ``legs`` (0.0 with one piece):
    the verifier's arithmetic (:func:`planner.safety.joint_curvatures`)."""
    from planner.curves.path import flatten
    from planner.safety import joint_curvatures

    pieces = [p for leg in legs for p in flatten(leg)]
    return max((abs(kb - ka) for ka, kb in joint_curvatures(pieces)), default=0.0)


def _ph_continuous(track: _Track, kappa: float) -> bool:
    """:data:`PH_CONTINUITY_RULE`'s test: the track's pieces are curvature-continuous at
    every joint (to :data:`PH_JOINT_RTOL` of ``kappa``) and within ``kappa``."""
    from planner.curves.path import flatten

    pieces = [p for leg in track.legs for p in flatten(leg)]
    peak = max(float(p.max_curvature) for p in pieces)
    return peak <= kappa * (1.0 + FLYABLE_TOLERANCE) and _joint_gap(track.legs) <= (
        PH_JOINT_RTOL * kappa
    )


def _waypoints_of(uav_id: str, track: _Track, cfg: _Config) -> tuple[Pose, ...]:
    """The track's waypoints: its first and last pose and those of its poses that are the
    UAV's own waypoints or added ones (follower joints dropped), a position repeated by
    the next kept pose passed over (a loop's own joint: one leg cannot join them)."""
    keep = set(cfg.own_poses.get(uav_id, ())) | {w.pose for w in track.added}
    poses = track.poses
    fewer: list[Pose] = []
    for i, p in enumerate(poses):
        if not (p in keep or i in (0, len(poses) - 1)):
            continue
        if fewer and (fewer[-1].x, fewer[-1].y) == (p.x, p.y):
            if i < len(poses) - 1:
                continue
            fewer.pop()  # the final pose is kept, whatever repeats it
        fewer.append(p)
    return tuple(fewer)


def _ph_refit(uav_id: str, track: _Track, cfg: _Config) -> tuple[_Track | None, str]:
    """:data:`PH_CONTINUITY_RULE`: the curvature-continuous, flyable and clear PH chain
    through the track's waypoints (own and added), else through all its poses (warm-started
    from its legs when they are one PH quintic per pose pair, then from the default speeds);
    (track, "") or (None, why not)."""
    from planner.curves import ph
    from planner.heuristics import ph_chain

    kappa = cfg.kappa[uav_id]
    poses = track.poses
    fewer = _waypoints_of(uav_id, track, cfg)
    attempts: list[tuple[str, Callable[[], Any]]] = []
    if fewer != poses:
        attempts.append(("through its waypoints", lambda: _continuous_chain(fewer, kappa, cfg)))
    if len(track.legs) == len(poses) - 1 and all(isinstance(x, ph.PHQuintic) for x in track.legs):
        legs = track.legs
        attempts.append(
            (
                "through all its poses from its legs",
                lambda: ph_chain.continuous_chain(poses, kappa, start=legs),
            )
        )
    attempts.append(("through all its poses", lambda: _continuous_chain(poses, kappa, cfg)))
    tried = []
    for what, fit in attempts:
        try:
            fly = fit()
        except ValueError as exc:  # poses no chain can join (a repeated position)
            tried.append(f"{what}: {exc}")
            continue
        if not (fly.max_curvature_ratio <= 1.0 + FLYABLE_TOLERANCE and fly.continuous(kappa)):
            tried.append(f"{what}: {fly.reason}")
            continue
        if _meets_obstacle(uav_id, fly.path, cfg):
            fly = ph_chain.clear_by_speeds(fly, kappa, cfg.obstacles, cfg.radius[uav_id])
            if not fly.ok:
                tried.append(f"{what}: it hits and {fly.reason}")
                continue
        out = _Track(tuple(fly.poses), tuple(fly.path.segments), fly.path, track.added, chain=fly)
        return out, what
    return None, "; ".join(tried)


def _ph_exact(uav_id: str, track: _Track, target: float, cfg: _Config) -> _Track | str:
    """:data:`PH_CONTINUITY_RULE` for a stretch: ``track`` re-fitted curvature-continuous
    (:func:`_ph_refit`, unless it is already) and stretched by speeds to ``target``
    (continuous, flyable and clear); the reason (a string) when that fails."""
    from planner.heuristics import ph_chain

    kappa = cfg.kappa[uav_id]
    chain = track.chain
    if chain is None or tuple(chain.poses) != track.poses or chain.path is not track.path:
        fit, why = _ph_refit(uav_id, track, cfg)
        if fit is None:
            return f"no curvature-continuous PH chain through its poses ({why})"
        chain, track = fit.chain, fit
    st = ph_chain.stretch_by_speeds(chain, target, kappa, cfg.obstacles, cfg.radius[uav_id])
    if not (st.ok and st.continuous(kappa)):
        return f"its curvature-continuous chain cannot be stretched by speeds ({st.reason})"
    return _Track(tuple(st.poses), tuple(st.path.segments), st.path, track.added, chain=st)


def _g2_follower_track(
    uav_id: str, guide: _Track, added: tuple[_Added, ...], cfg: _Config
) -> tuple[_Track | None, str]:
    """The PH track following ``guide`` (CC legs, one per pose pair) by
    :func:`planner.heuristics.stretch.ph_g2_follower`, checked exactly: within kappa_max
    (exact peaks), curvature-continuous (:data:`PH_JOINT_RTOL`) and clear; (track, "") or
    (None, why not)."""
    from planner.heuristics import stretch

    kappa = cfg.kappa[uav_id]
    curves: list[Any] = []
    poses: list[Pose] = [guide.poses[0]]
    for i, leg in enumerate(guide.legs):
        try:
            part, joints = stretch.ph_g2_follower(leg, kappa, (guide.poses[i], guide.poses[i + 1]))
        except ValueError as exc:
            return None, f"guide leg {i}: {exc}"
        curves.extend(part)
        poses.extend(joints[1:])
    path = _chain(curves)
    chain, why = _g2_chain(curves, poses, path, kappa, "the G2 follower of a CC guide")
    if chain is None:
        return None, f"its follower {why}"
    if _meets_obstacle(uav_id, path, cfg):
        return None, "its follower meets an obstacle"
    return _Track(tuple(poses), tuple(curves), path, added, chain, guide.poses), ""


def _g2_chain(
    curves: Sequence[Any], poses: Sequence[Pose], path: Any, kappa: float, reason: str
) -> tuple[Any, str]:
    """The :class:`~planner.heuristics.ph_chain.PHChain` of G2 PH quintics ``curves`` (their
    joints ``poses``, chained as ``path``, cleared by the caller) when they pass
    :func:`_ph_continuous`'s test (exact peaks: critical points and guard grid, a stop
    infinite; joints to :data:`PH_JOINT_RTOL`), measured once for the chain's record;
    (chain, "") or (None, what fails)."""
    from planner.heuristics import ph_chain

    peak = max(float(c.max_curvature) for c in curves)
    if peak > kappa * (1.0 + FLYABLE_TOLERANCE):
        return None, f"reaches {peak / kappa:.9g} kappa_max"
    gap = _joint_gap(curves)
    if gap > PH_JOINT_RTOL * kappa:
        return None, f"jumps by {gap / kappa:.3g} kappa_max at a joint"
    chain = ph_chain.PHChain(
        poses=tuple(poses),
        speeds=tuple((float(a), float(b)) for a, b in (c.speeds for c in curves)),
        path=path,
        max_curvature_ratio=peak / kappa,
        joint_curvature_gap=gap,
        cleared=True,
        reason=reason,
    )
    return chain, ""


def _g2_legs(track: _Track) -> tuple[Any, ...]:
    """A :data:`PH_G2_GUIDE_RULE` track's quintics grouped into one chain per guide leg."""
    from planner.curves.path import Chain

    cuts: list[int] = []
    for p in track.g2_waypoints:
        # In order: a position a loop repeats is cut where the guide passes it.
        cuts.append(track.poses.index(p, cuts[-1] + 1 if cuts else 0))
    return tuple(Chain(list(track.legs[a:b])) for a, b in zip(cuts[:-1], cuts[1:], strict=True))


def _stretch_g2_track(
    uav_id: str, track: _Track, target: float, cfg: _Config, rnd: int
) -> tuple[_Track, str, str] | None:
    """:data:`PH_G2_GUIDE_RULE`'s stretch of a follower track: :data:`PH_G2_DETOUR_RULE`
    through its guides' poses, else by speeds (its chain, keeping continuity); None when
    neither reaches ``target``.  The detour first: its guides are closed forms and its
    quintics tiny Newton solves, while the speeds of a follower's many quintics are one
    large NLP (~0.8 s on the five-UAV plans, where it failed wherever it was tried)."""
    from planner.heuristics import ph_chain

    base = replace(track, poses=track.g2_waypoints, legs=_g2_legs(track))
    g2 = _stretch_g2_detour(uav_id, base, target, cfg, rnd)
    if g2 is not None:
        return g2
    kappa = cfg.kappa[uav_id]
    st = ph_chain.stretch_by_speeds(
        track.chain, target, kappa, cfg.obstacles, cfg.radius[uav_id], best_attempt=False
    )
    if st.ok and st.continuous(kappa):
        out = _Track(tuple(st.poses), tuple(st.path.segments), st.path, track.added, st)
        if _ph_continuous(out, kappa):
            return out, f"{uav_id}: speeds ({st.reason})", ""
    return None


def _g2_guide_limits(uav_id: str, cfg: _Config) -> tuple[float, float, LegBuilder]:
    """:data:`PH_G2_GUIDE_RULE`'s guide curvature, sharpness and clothoid builder."""
    from planner.heuristics import stretch

    kg = stretch.G2_GUIDE_RATIO * cfg.kappa[uav_id]
    sigma = stretch.G2_GUIDE_SHARPNESS * kg * kg
    return kg, sigma, LegBuilder("clothoid", kg, sigma, memo=cfg.leg_memo)


def _g2_shortest(uav_id: str, track: _Track, cfg: _Config) -> tuple[_Track | None, str]:
    """:data:`PH_G2_GUIDE_RULE`'s first candidate: the G2 follower of the shortest CC guides
    through the track's waypoints; (track, how) or (None, why not)."""
    _, _, builder = _g2_guide_limits(uav_id, cfg)
    waypoints = _waypoints_of(uav_id, track, cfg)
    legs = tuple(
        builder.build(a, b).path for a, b in zip(waypoints[:-1], waypoints[1:], strict=True)
    )
    shortest = _Track(waypoints, legs, _chain(legs), track.added)
    out, why = _g2_follower_track(uav_id, shortest, track.added, cfg)
    if out is not None:
        return out, "as the G2 follower of its shortest CC guides"
    return None, why


def _guide_added(
    added: tuple[_Added, ...], kept: tuple[_Added, ...], repair: str
) -> tuple[_Added, ...]:
    """``added`` with the waypoints beyond ``kept`` (those a guide repair placed) saying so:
    their reasons name the legs of that repair, not the follower's."""
    note = f" (placed by {repair} repair of PH_G2_GUIDE_RULE's guides)"
    new = tuple(replace(w, reason=w.reason + note) for w in added if w not in kept)
    return kept + new


def _ph_g2_guide(
    uav_id: str,
    track: _Track,
    cfg: _Config,
    rnd: int,
    before: _Track | None = None,
    shortest_failed: str = "",
) -> tuple[_Track | None, str]:
    """:data:`PH_G2_GUIDE_RULE`: the UAV's track re-made as the G2 PH follower of CC guides
    through its waypoints (:func:`_waypoints_of`), the guides repaired by the clothoid
    family's own step (ii) at the guides' limits where the follower of the shortest ones
    is not clear, from those waypoints and from the ones the Dubins family's waypoint
    repair at the guides' curvature places from the waypoints of ``before`` (the track the
    PH repair started from), the shortest clear follower kept; (track, how) or (None, why
    not).  ``shortest_failed``: why the shortest guides' follower failed, when the caller
    tried it (:func:`_g2_shortest`)."""
    kg, sigma, builder = _g2_guide_limits(uav_id, cfg)
    waypoints = _waypoints_of(uav_id, track, cfg)
    why = shortest_failed
    if not why:
        out, why = _g2_shortest(uav_id, track, cfg)
        if out is not None:
            return out, why
    tried = [f"the shortest CC guides: {why}"]
    # The method's own repair; for the curvature method also the waypoint one (as its
    # fallback would), the shorter follower kept.
    methods = (cfg.repair, "waypoint") if cfg.repair == "curvature" else (cfg.repair,)
    starts: list[tuple[str, tuple[Pose, ...], tuple[_Added, ...], tuple[str, ...]]] = [
        ("its waypoints", waypoints, track.added, methods)
    ]
    if before is not None:
        # The Dubins legs are the sharp CC guides' limit (sharpness without bound), so the
        # Dubins repair's waypoints are where such guides clear the obstacles with the
        # least detour; the PH repair's added headings may need a loop of a guide.
        dubins = LegBuilder("dubins", kg, memo=cfg.leg_memo)
        dcfg = replace(
            cfg,
            family="dubins",
            repair="waypoint",
            builders={**cfg.builders, uav_id: dubins},
            kappa={**cfg.kappa, uav_id: kg},
            repair_memo=_new_repair_memo(),
        )
        dstart = replace(
            _flyable(uav_id, _waypoints_of(uav_id, before, cfg), dcfg).track, added=before.added
        )
        dres = _make_safe(uav_id, dstart, dcfg, rnd)
        if not dres.cleared:
            tried.append(f"the Dubins repair: {dres.reason}")
        elif dres.track.poses != waypoints:
            # Waypoints of the waypoint algorithm: its clothoid version finishes them.
            label = "the Dubins repair's waypoints"
            marked = _guide_added(dres.track.added, before.added, "the Dubins waypoint")
            starts.append((label, dres.track.poses, marked, ("waypoint",)))
    best: tuple[_Track, str] | None = None
    for label, poses, added, repairs in starts:
        for method in repairs:
            gcfg = replace(
                cfg,
                family="clothoid",
                repair=method,
                sharpness={**cfg.sharpness, uav_id: sigma},
                builders={**cfg.builders, uav_id: builder},
                kappa={**cfg.kappa, uav_id: kg},
                repair_memo=_new_repair_memo(),
            )
            start = replace(_flyable(uav_id, poses, gcfg).track, added=added)
            res = _make_safe(uav_id, start, gcfg, rnd)
            if not res.cleared:
                tried.append(f"the {method} repair's guides from {label}: {res.reason}")
                continue
            marked = _guide_added(res.track.added, added, f"the clothoid {method}")
            out, why2 = _g2_follower_track(uav_id, res.track, marked, cfg)
            if out is None:
                tried.append(f"the {method} repair's guides from {label}: {why2}")
            elif best is None or float(out.path.length) < float(best[0].path.length):
                how = f"as the G2 follower of its CC guides after the {method} repair from {label}"
                best = (out, how)
    if best is None:
        return None, "; ".join(tried)
    return best


def _chain(legs: Sequence[Any]) -> Any:
    from planner.curves.path import Chain

    return Chain(list(legs))


def _leg_index(legs: Sequence[Any], s: float) -> int:
    """Index of the leg that holds arc length ``s`` of the chain of ``legs``."""
    offsets = np.cumsum([float(leg.length) for leg in legs])
    return int(min(np.searchsorted(offsets, s, side="right"), len(legs) - 1))


def _insert(poses: Sequence[Pose], leg: int, pose: Pose) -> tuple[Pose, ...]:
    """``poses`` with ``pose`` inserted inside leg ``leg`` (between poses leg and leg+1)."""
    return (*poses[: leg + 1], pose, *poses[leg + 1 :])


def _side_word(sign: float) -> str:
    return "left" if sign > 0 else "right"


# --------------------------------------------------------------------------------------
# Step (i): flyable paths
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Flyable:
    """Outcome of step (i) for one UAV."""

    initial: Any
    track: _Track
    reason: str
    note: str


def _flyable(uav_id: str, poses: tuple[Pose, ...], cfg: _Config) -> _Flyable:
    """Step (i) for one UAV: its initial path and flyable track (``reason`` when it is not)."""
    kappa = cfg.kappa[uav_id]
    if cfg.family == "ph":
        from planner.heuristics import ph_chain

        initial = ph_chain.initial_chain(poses)
        fly = _continuous_chain(poses, kappa, cfg)
        if fly.max_curvature_ratio <= 1.0 + FLYABLE_TOLERANCE and fly.continuous(kappa):
            track = _Track(tuple(fly.poses), tuple(fly.path.segments), fly.path, chain=fly)
            return _Flyable(initial.path, track, "", "")
        # No curvature-continuous chain within the bound (a flyable chain with a curvature
        # jump at a joint is not one): each leg's shortest flyable PH quintic,
        # tangent-continuous only (the note says so).
        built = [
            cfg.builders[uav_id].pieces(a, b) for a, b in zip(poses[:-1], poses[1:], strict=True)
        ]
        legs = tuple(p for leg in built for p in leg.paths)
        joints = (poses[0], *(q for leg in built for q in leg.poses[1:]))
        track = _Track(joints, legs, _chain(legs))
        note = (
            f"{uav_id}: no curvature-continuous PH chain within kappa_max (the best found has "
            f"max |kappa|/kappa_max = {fly.max_curvature_ratio:.6g} and a curvature jump of "
            f"{fly.joint_curvature_gap:.6g} at a joint); legs only tangent-continuous"
        )
        bad = [i for i, leg in enumerate(built) if not leg.flyable]
        reason = f"{uav_id}: no PH quintic within kappa_max for leg(s) {bad}" if bad else ""
        return _Flyable(initial.path, track, reason, note)
    note = ""
    legs: tuple[Any, ...] = ()
    if cfg.repair == "curvature":
        from planner.heuristics import curvature

        try:
            legs = tuple(
                curvature.initial_legs(
                    poses,
                    cfg.family,
                    kappa,
                    curvature_ratio=cfg.curvature_ratio,
                    sharpness_max=cfg.sharpness.get(uav_id),
                    memo=cfg.repair_memo,
                )
            )
            starts = curvature.start_curvatures(
                poses, cfg.family, kappa, curvature_ratio=cfg.curvature_ratio
            )
            tighter = [
                f"leg {i} at {k / kappa:.6g} kappa_max"
                for i, k in enumerate(starts)
                if k != cfg.curvature_ratio * kappa
            ]
            if tighter:
                note = (
                    f"{uav_id}: {', '.join(tighter)} (a loop at {cfg.curvature_ratio:g} "
                    "kappa_max; loop-free start rule)"
                )
        except ValueError as exc:
            # No clothoid word at the reduced curvature: the legs at kappa_max instead.
            note = f"{uav_id}: initial turns at kappa_max ({exc})"
    if not legs:
        builder = cfg.builders[uav_id]
        legs = tuple(builder.build(a, b).path for a, b in zip(poses[:-1], poses[1:], strict=True))
    path = _chain(legs)
    return _Flyable(path, _Track(poses, legs, path), "", note)


# --------------------------------------------------------------------------------------
# Step (ii): safe from obstacles
# --------------------------------------------------------------------------------------


def _added_from(repair_added: Sequence[Any], rnd: int) -> tuple[_Added, ...]:
    """A repair's added waypoints, stamped with the loop's round ``rnd``.

    A repair's own rounds (clusters need several) are kept in the reason.
    """
    return tuple(
        _Added(
            w.pose, w.kind, rnd, w.reason + (f" (repair round {w.round})" if w.round > 1 else "")
        )
        for w in repair_added
    )


def _by_waypoints(uav_id: str, track: _Track, cfg: _Config, rnd: int) -> _Safe:
    from planner.heuristics import waypoint

    wr = waypoint.repair_with_waypoints(
        uav_id,
        track.poses,
        cfg.builders[uav_id],
        cfg.obstacles,
        cfg.radius[uav_id],
        initial_legs=_repair_start(uav_id, track, cfg),
    )
    added = _added_from(wr.added, rnd)
    legs = tuple(wr.path.segments)
    new = _Track(tuple(wr.poses), legs, wr.path, track.added + added)
    note = (
        f"{uav_id}: {len(added)} intermediate waypoint(s) in {wr.rounds} round(s)" if added else ""
    )
    if cfg.family == "ph" and added and wr.cleared:
        new, extra = _ph_continuous_if_clear(uav_id, new, cfg)
        note = "; ".join(x for x in (note, extra) if x)
    return _Safe(new, bool(wr.cleared), "" if wr.cleared else f"{uav_id}: {wr.reason}", note)


def _repair_start(uav_id: str, track: _Track, cfg: _Config) -> tuple[Leg, ...] | None:
    """:data:`PH_REPAIR_START_RULE`: the legs the waypoint repair starts from (None: the
    builder's legs between the poses)."""
    from planner.curves import ph

    if cfg.family != "ph" or len(track.legs) != len(track.poses) - 1:
        return None
    if not all(isinstance(leg, ph.PHQuintic) for leg in track.legs):
        return None
    bound = cfg.kappa[uav_id] * (1.0 + FLYABLE_TOLERANCE)
    return tuple(Leg(leg, float(leg.max_curvature) <= bound) for leg in track.legs)


def _ph_continuous_if_clear(uav_id: str, track: _Track, cfg: _Config) -> tuple[_Track, str]:
    """PH legs re-fitted curvature-continuous through the new poses, when that stays safe."""
    from planner.heuristics import ph_chain

    kappa = cfg.kappa[uav_id]
    fly = _continuous_chain(track.poses, kappa, cfg)
    if not (fly.max_curvature_ratio <= 1.0 + FLYABLE_TOLERANCE and fly.continuous(kappa)):
        return track, f"{uav_id}: legs through the added waypoints kept (no continuous chain)"
    if _meets_obstacle(uav_id, fly.path, cfg):
        cleared = ph_chain.clear_by_speeds(
            fly, cfg.kappa[uav_id], cfg.obstacles, cfg.radius[uav_id]
        )
        # ok: clear and still flyable and continuous (clear alone may have given those up).
        if not cleared.ok:
            return track, f"{uav_id}: legs through the added waypoints kept (continuous chain hits)"
        fly = cleared
    return replace(track, legs=tuple(fly.path.segments), path=fly.path, chain=fly), ""


def _by_curvature_once(
    uav_id: str, track: _Track, cfg: _Config, known_hit: bool = False
) -> tuple[_Track, bool, str, int]:
    """The safety-circle algorithm on the current poses: (track, cleared, reason, iterations).
    ``known_hit``: ``track.path`` was just found to meet an obstacle (not asked again)."""
    kappa, r = cfg.kappa[uav_id], cfg.radius[uav_id]
    if cfg.family == "ph":
        from planner.heuristics import ph_chain

        fly = track.chain
        if fly is None or tuple(fly.poses) != track.poses:
            fly = _continuous_chain(track.poses, kappa, cfg)
        good = fly.max_curvature_ratio <= 1.0 + FLYABLE_TOLERANCE and fly.continuous(kappa)
        hit = known_hit and fly.path is track.path
        if good and not hit and not _meets_obstacle(uav_id, fly.path, cfg):
            new = replace(track, legs=tuple(fly.path.segments), path=fly.path, chain=fly)
            return new, True, "", 0
        res = ph_chain.clear_by_speeds(fly, kappa, cfg.obstacles, r)
        new = replace(track, legs=tuple(res.path.segments), path=res.path, chain=res)
        # ok, not cleared: a clear chain beyond kappa_max or with a curvature jump is no repair.
        return new, bool(res.ok), res.reason, 1
    from planner.heuristics import curvature

    res = curvature.repair_with_curvature(
        uav_id,
        track.poses,
        cfg.family,
        kappa,
        r,
        cfg.obstacles,
        curvature_ratio=cfg.curvature_ratio,
        sharpness_max=cfg.sharpness.get(uav_id),
        memo=cfg.repair_memo,
    )
    new = replace(track, legs=tuple(res.legs), path=res.path)
    return new, bool(res.cleared), res.reason, int(res.iterations)


def _keeps_curvature_repair(again: _Track, legs: _Track) -> bool:
    """:data:`FALLBACK_DETOUR_RULE`: the curvature repair through the fallback's waypoints
    (``again``) is kept over their waypoint legs (``legs``): it is shorter by more than
    :data:`FALLBACK_SHORTER_RTOL`."""
    return float(again.path.length) < float(legs.path.length) * (1.0 - FALLBACK_SHORTER_RTOL)


def _shortest_dubins_legs(track: _Track, kappa: float) -> bool:
    """:data:`FALLBACK_DETOUR_RULE`'s shortcut: every leg of ``track`` is a Dubins path as
    short as the shortest Dubins path at ``kappa`` between its poses (to
    :data:`FALLBACK_SHORTER_RTOL`).  No path of curvature at most ``kappa`` between a leg's
    poses is shorter (Dubins' theorem), so no curvature repair through the poses is."""
    from planner.curves import dubins

    if len(track.legs) != len(track.poses) - 1 or not track.legs:
        return False
    if not all(isinstance(leg, dubins.DubinsPath) for leg in track.legs):
        return False
    starts = np.array([p.to_list() for p in track.poses[:-1]], dtype=float)
    ends = np.array([p.to_list() for p in track.poses[1:]], dtype=float)
    bound = dubins.lengths(starts, ends, 1.0 / kappa)
    have = np.array([float(leg.length) for leg in track.legs])
    return bool(np.all(have <= bound * (1.0 + FALLBACK_SHORTER_RTOL)))


def _by_curvature(
    uav_id: str, track: _Track, cfg: _Config, rnd: int, known_hit: bool = False
) -> _Safe:
    new, cleared, reason, iterations = _by_curvature_once(uav_id, track, cfg, known_hit)
    if cleared:
        note = f"{uav_id}: curvature raised in {iterations} iteration(s)" if iterations else ""
        return _Safe(new, True, "", note)
    # CURVATURE_FALLBACK_RULE: intermediate waypoints for what curvature cannot clear.
    fallback = _by_waypoints(uav_id, track, cfg, rnd)
    note = f"{uav_id}: curvature alone did not clear ({reason}); intermediate waypoints added"
    if not fallback.cleared:
        return _Safe(
            fallback.track,
            False,
            f"{uav_id}: curvature repair failed ({reason}) and so did the intermediate-"
            f"waypoint fallback ({fallback.reason})",
            note,
        )
    if cfg.family == "dubins" and _shortest_dubins_legs(fallback.track, cfg.kappa[uav_id]):
        return _Safe(
            fallback.track,
            True,
            "",
            note + "; their legs are the shortest Dubins paths at kappa_max, which no "
            "curvature repair through them can beat (kept)",
        )
    again, cleared2, reason2, _ = _by_curvature_once(uav_id, fallback.track, cfg)
    if cleared2 and _keeps_curvature_repair(again, fallback.track):
        return _Safe(again, True, "", note + ", then curvature raised through them")
    if cleared2:
        # FALLBACK_DETOUR_RULE: the waypoint legs are the shorter repair (or as short).
        return _Safe(
            fallback.track,
            True,
            "",
            note + f"; curvature raised through them gives {float(again.path.length):.6g}, "
            f"not shorter than their legs ({float(fallback.track.path.length):.6g}), "
            "which are kept",
        )
    return _Safe(fallback.track, True, "", note + f" (curvature through them failed: {reason2})")


def _make_safe(
    uav_id: str, track: _Track, cfg: _Config, rnd: int, *, check_first: bool = True
) -> _Safe:
    """Step (ii) for one UAV; a path that is already clear is kept as it is.

    ``check_first=False`` leaves that check to the repair, for paths the repair would
    rebuild identically when clear (Dubins and clothoid legs from the poses).
    """
    if check_first and not _meets_obstacle(uav_id, track.path, cfg):
        res = _Safe(track, True, "", "")
    elif cfg.repair == "waypoint":
        res = _by_waypoints(uav_id, track, cfg, rnd)
    else:
        res = _by_curvature(uav_id, track, cfg, rnd, known_hit=check_first)
    if cfg.family != "ph" or not res.cleared or _ph_continuous(res.track, cfg.kappa[uav_id]):
        return res
    # PH_CONTINUITY_RULE: legs only tangent-continuous are no flyable PH path.
    kappa = cfg.kappa[uav_id]
    try:
        # The fit from the default speeds, which the repair made already (remembered).
        fly = _continuous_chain(res.track.poses, kappa, cfg)
        fitted = fly.max_curvature_ratio <= 1.0 + FLYABLE_TOLERANCE and fly.continuous(kappa)
    except ValueError:  # poses no chain can join (a repeated position)
        fitted = False
    if not fitted:
        # PH_G2_GUIDE_RULE: no chain from the default speeds; the closed-form follower of
        # the shortest CC guides before the re-fits' NLPs.
        g2, shortest_failed = _g2_shortest(uav_id, res.track, cfg)
        if g2 is not None:
            note = f"{uav_id}: re-made curvature-continuous {shortest_failed}"
            return _Safe(g2, True, "", "; ".join(x for x in (res.note, note) if x))
    else:
        shortest_failed = ""
    fit, why = _ph_refit(uav_id, res.track, cfg)
    if fit is None:
        g2, how = _ph_g2_guide(uav_id, res.track, cfg, rnd, track, shortest_failed)
        if g2 is not None:
            note = f"{uav_id}: re-made curvature-continuous {how}"
            return _Safe(g2, True, "", "; ".join(x for x in (res.note, note) if x))
        why += f"; PH_G2_GUIDE_RULE: {how}"
        return _Safe(
            res.track,
            False,
            f"{uav_id}: its safe PH legs are only tangent-continuous and no curvature-"
            f"continuous chain within kappa_max is clear ({why})",
            res.note,
        )
    note = f"{uav_id}: re-fitted curvature-continuous {why}"
    return _Safe(fit, True, "", "; ".join(x for x in (res.note, note) if x))


# --------------------------------------------------------------------------------------
# Steps (iii)-(v): reference and stretching
# --------------------------------------------------------------------------------------


def _targets(safe: Mapping[str, _Track], cfg: _Config) -> tuple[str, dict[str, float]]:
    """The reference UAV (latest arrival) and every UAV's target length."""
    arrival = {u: float(t.path.length) / cfg.speed[u] for u, t in safe.items()}
    ref = max(arrival, key=arrival.__getitem__)
    return ref, {u: cfg.speed[u] * arrival[ref] for u in safe}


def _stretch(
    uav_id: str, track: _Track, target: float, cfg: _Config, rnd: int, fixed: Sequence[int] = ()
) -> Any:
    """:func:`planner.heuristics.stretch.stretch_to_length` of a track with the UAV's limits."""
    from planner.heuristics import stretch

    return stretch.stretch_to_length(
        uav_id,
        track.poses,
        track.legs,
        cfg.family,
        target,
        cfg.kappa[uav_id],
        sharpness_max=cfg.sharpness.get(uav_id),
        obstacles=cfg.obstacles,
        safety_radius=cfg.radius[uav_id],
        round_number=rnd,
        fixed_legs=fixed,
        memo=cfg.stretch_memo,
    )


def _stretch_one(
    uav_id: str,
    track: _Track,
    target: float,
    cfg: _Config,
    rnd: int,
    frozen: frozenset[tuple[Pose, Pose]] = frozenset(),
) -> tuple[_Track, str, str]:
    """Step (v) for one UAV: (stretched track, note, failure reason or "").  Legs between
    a pair of poses in ``frozen`` are not changed (:data:`STRETCH_HIT_RULE`).

    Remembered in ``cfg`` (the stretch is deterministic; ``rnd`` only labels what it adds):
    the same track, target, kept legs and round give the same result."""
    key = (uav_id, id(track), target, frozenset(frozen), rnd)
    kept = cfg.stretch_one_memo.get(key)
    if kept is None or kept[0] is not track:
        kept = (track, _stretch_once(uav_id, track, target, cfg, rnd, frozen))
        cfg.stretch_one_memo[key] = kept
    return kept[1]


def _stretch_once(
    uav_id: str,
    track: _Track,
    target: float,
    cfg: _Config,
    rnd: int,
    frozen: frozenset[tuple[Pose, Pose]] = frozenset(),
) -> tuple[_Track, str, str]:
    """:func:`_stretch_one`, computed."""
    if abs(float(track.path.length) - target) <= LENGTH_TOLERANCE * target:
        return track, "", ""
    fixed = [
        i
        for i, pair in enumerate(zip(track.poses[:-1], track.poses[1:], strict=True))
        if pair in frozen
    ]
    if cfg.family == "ph" and track.g2_waypoints and not fixed:
        g2 = _stretch_g2_track(uav_id, track, target, cfg, rnd)
        if g2 is not None:
            return g2
    st = _stretch(uav_id, track, target, cfg, rnd, fixed)
    if fixed and not st.exact:
        # Keeping those legs leaves no stretch: the hit is handled by a waypoint instead.
        return _stretch_one(uav_id, track, target, cfg, rnd)
    added = _added_from(st.added, rnd)
    out = _Track(tuple(st.poses), tuple(st.legs), st.path, track.added + added)
    note = f"{uav_id}: {st.how}" + (f" ({st.reason})" if st.reason else "")
    kappa = cfg.kappa[uav_id]
    if st.exact and cfg.family == "ph" and not _ph_continuous(out, kappa):
        # PH_DETOUR_REFITS: the closed-form G2 detour before the guide's re-fit.
        g2 = _stretch_g2_detour(uav_id, track, target, cfg, rnd)
        if g2 is not None:
            return g2
        # PH_CONTINUITY_RULE: a guide's followers are re-fitted, then stretched by speeds.
        fixed = _ph_exact(uav_id, out, target, cfg)
        if isinstance(fixed, str):
            note += f"; not curvature-continuous, and {fixed}"
        else:
            return fixed, note + "; re-fitted curvature-continuous, then speeds", ""
    elif st.exact:
        return out, note, ""
    detour = _detour_to_length(uav_id, track, target, cfg, rnd)
    if detour is not None:
        return detour
    swap = _swap_to_length(uav_id, track, target, cfg, rnd)
    if swap is not None:
        return swap
    failure = (
        f"{uav_id}: could not be stretched to {target:.9g} (reached "
        f"{float(st.path.length):.9g} by {st.how}"
        + (f": {st.reason}" if st.reason else "")
        + "; no detour waypoint brought it within reach either)"
    )
    return out, note, failure


@dataclass(frozen=True)
class _Detour:
    """A family of length waypoints: offset ``d`` sideways from a point of one leg."""

    uav_id: str
    track: _Track
    leg: int
    point: np.ndarray  # (3,) the pose on the path the offset starts from
    sign: float
    target: float
    rnd: int
    fraction: float = 0.5  # where along the leg the offset starts, as a fraction of it
    #: :meth:`bound` by offset and curvature bound: the side order, the aim and the scan ask
    #: for the same ones.
    bounds: dict[tuple[float, float], float] = field(
        default_factory=dict, compare=False, repr=False
    )

    def through(self, d: float, cfg: _Config) -> _Track | None:
        """The re-planned track through the waypoint at offset ``d`` (None: not flyable or
        not clear)."""
        from planner.heuristics import conflicts

        r = cfg.radius[self.uav_id]
        pose = self.pose_at(d)
        if _inside_any(np.array([pose.x, pose.y]), r, cfg.obstacles):
            return None
        # Offset 0 is the point on the path itself, shared by both sides.
        where = "on" if d == 0.0 else f"{d:.6g} to the {_side_word(self.sign)} of"
        why = (
            f"{where} leg {self.leg} at {self.fraction:g} of its length, so that "
            f"{self.uav_id} can be stretched to {self.target:.9g}"
        )
        split = _split_leg(
            self.uav_id, self.track, self.leg, _Added(pose, "length", self.rnd, why), cfg
        )
        if isinstance(split, str):
            return None
        new = split.legs[self.leg : self.leg + 1 + len(split.legs) - len(self.track.legs)]
        if conflicts.meets_obstacle(_chain(new), cfg.obstacles, r):
            return None
        return split

    def pose_at(self, d: float) -> Pose:
        """The waypoint at offset ``d`` (the path's heading there)."""
        h = float(self.point[2])
        return Pose(
            float(self.point[0]) - self.sign * d * math.sin(h),
            float(self.point[1]) + self.sign * d * math.cos(h),
            h,
        )

    def bound(self, d: float, cfg: _Config) -> float:
        """A lower bound on the length of the track :meth:`through` would give at offset
        ``d`` if it is flyable (:func:`_detour_bound` of the re-planned leg, plus the other
        legs).  Remembered by offset and the UAV's curvature bound (all it reads of
        ``cfg``)."""
        kappa = cfg.kappa[self.uav_id]
        kept = self.bounds.get((d, kappa))
        if kept is None:
            a, b = self.track.poses[self.leg], self.track.poses[self.leg + 1]
            kept = self.rest + _detour_bound(a, self.pose_at(d), b, kappa)
            self.bounds[d, kappa] = kept
        return kept

    @functools.cached_property
    def rest(self) -> float:
        """The length of the legs the waypoint leaves as they are."""
        return math.fsum(float(x.length) for j, x in enumerate(self.track.legs) if j != self.leg)

    def search(
        self, chord: float, cfg: _Config, at_zero: Callable[[], _Track | None] | None = None
    ) -> Iterator[_Track]:
        """The scan and bisection of :data:`DETOUR_RULE` (:func:`_offset_search`) with the
        family's re-planned legs: tracks within :data:`DETOUR_SHORTFALL` below the target
        (or exact), nearest the target last.

        An offset is re-planned only when its :meth:`bound` is within
        :data:`DETOUR_SCREEN_SHORTFALL` below the target or closer; above the target (no
        flyable legs through it are short enough) it counts as a length above the target,
        further below as one below it, at the bound.  ``at_zero`` gives the track re-planned
        through the point itself (offset 0, the same for both sides, so a caller may share
        it; by default :meth:`through` at 0)."""
        screen = self.target * (1.0 - DETOUR_SCREEN_SHORTFALL)
        # The aim and the scan share the first offset's re-plan.
        seen: dict[float, tuple[float, _Track | None] | None] = {}

        def value(d: float) -> tuple[float, _Track | None] | None:
            if d in seen:
                return seen[d]
            bound = self.bound(d, cfg)
            if not screen <= bound <= self.target:
                seen[d] = bound, None
                return seen[d]
            t = at_zero() if d == 0.0 and at_zero is not None else self.through(d, cfg)
            seen[d] = None if t is None else (float(t.path.length), t)
            return seen[d]

        first = DETOUR_FIRST_FRACTION * chord
        yield from self._aimed(value, first, chord, cfg)
        yield from _offset_search(value, first, self.target)

    def _aimed(
        self,
        value: Callable[[float], tuple[float, _Track | None] | None],
        first: float,
        chord: float,
        cfg: _Config,
    ) -> Iterator[_Track]:
        """:data:`DETOUR_AIM_RULE`: the re-planned tracks at the aimed offsets that are
        within :data:`DETOUR_SHORTFALL` below the target (or exact)."""
        target = self.target
        v = value(first)
        if v is None or v[1] is None:
            return  # not flyable and clear, or screened: no excess measured
        length, d = v[0], first
        if length > target or target - length <= DETOUR_TRY_SHORTFALL * target:
            return  # the scan's own bracket, or its first track is tried at once
        aim = target * (1.0 - DETOUR_AIM_SHORTFALL)
        # Where the bound plus the excess may miss the aim and still land in the window.
        slack = (DETOUR_TRY_SHORTFALL - DETOUR_AIM_SHORTFALL) * target
        for _ in range(DETOUR_AIM_STEPS):
            need = aim - (length - self.bound(d, cfg))
            d = self._offset_of_bound(need, first, chord, cfg)
            if not math.isfinite(d) or abs(self.bound(d, cfg) - need) > slack:
                return  # no such offset in range, or the bound jumps across it
            v = value(d)
            if v is None or v[1] is None:
                return
            length, track = v
            if target * (1.0 - DETOUR_SHORTFALL) <= length <= target:
                yield track
            if length > target or target - length <= DETOUR_TRY_SHORTFALL * target:
                return

    def _offset_of_bound(self, need: float, lo: float, chord: float, cfg: _Config) -> float:
        """An offset of the scan's range beyond ``lo`` (its first offset) at which
        :meth:`bound` is ``need``: brentq between the first scan offset whose bound reaches
        ``need`` and the one before it (nan when none reaches it; where the bound jumps
        across ``need`` there, the offset of the jump, which the caller rejects)."""
        from scipy.optimize import brentq

        a = lo
        if self.bound(lo, cfg) >= need:
            return math.nan
        b = lo
        for _ in range(DETOUR_SCAN_STEPS - 1):
            b *= DETOUR_GROWTH
            fb = self.bound(b, cfg) - need
            if fb >= 0.0:
                if fb == 0.0:
                    return b
                return float(
                    brentq(lambda x: self.bound(x, cfg) - need, a, b, xtol=DETOUR_AIM_XTOL * chord)
                )
            a = b
        return math.nan


def _offset_search(
    value: Callable[[float], tuple[float, Any] | None], first: float, target: float
) -> Iterator[Any]:
    """The scan and bisection of :data:`DETOUR_RULE` over the offset: the items whose
    length is within :data:`DETOUR_SHORTFALL` below ``target`` (or exact), nearest the
    target last.

    ``value(d)`` is ``(length, item)`` at offset ``d``, or None for an offset that is passed
    over (not flyable or not clear): the scan goes on outward past it, so one bad offset
    does not end the search, while in the bisection it ends it.  An item of None is an
    offset that was not re-planned: its length (a bound) only says on which side of the
    target it is.  The scan runs outward from ``first`` to the first length above the
    target; the bisection runs on the last bracket, to the length tolerance if need be,
    and gives up on one across which the length jumps (:data:`DETOUR_JUMP_HALVINGS`).  A
    bracket from offset 0 ends at ``value(0)``, the waypoint on the path itself: for
    clothoid and PH legs the path re-planned there is not the unsplit one (a sub-path of a
    shortest Dubins path is a shortest Dubins path, but a piece of a clothoid or PH leg is
    not the family's leg between its ends), and where it is above the target too the
    bracket holds no crossing."""
    floor = target * (1.0 - DETOUR_SHORTFALL)
    lo, hi = 0.0, math.nan
    lo_length = hi_length = math.nan
    d = first
    for _ in range(DETOUR_SCAN_STEPS):
        v = value(d)
        if v is not None:
            length, item = v
            if item is not None and floor <= length <= target:
                yield item
            if length > target:
                hi, hi_length = d, length
                break
            lo, lo_length = d, length
        d *= DETOUR_GROWTH
    if not math.isfinite(hi):
        return
    first_gap = hi_length - lo_length
    # k = -1: the bracket's lower end at offset 0 (no offset below the target was scanned).
    for k in range(-1 if lo == 0.0 else 0, DETOUR_BISECTIONS):
        if k == 0:
            first_gap = hi_length - lo_length
        elif k >= DETOUR_JUMP_HALVINGS and hi_length - lo_length > DETOUR_JUMP_SHARE * first_gap:
            return
        mid = 0.0 if k < 0 else 0.5 * (lo + hi)
        v = value(mid)
        if v is None:
            return
        length, item = v
        if item is not None:
            if abs(length - target) <= LENGTH_TOLERANCE * target:
                yield item
                return
            if floor <= length <= target:
                yield item
        if length < target:
            lo, lo_length = mid, length
        elif k < 0:
            return  # the bracket from offset 0 is above the target at both ends
        else:
            hi, hi_length = mid, length


def _detour_bound(a: Pose, p: Pose, b: Pose, kappa_max: float) -> float:
    """A lower bound on the length of every tangent-continuous path from ``a`` through ``p``
    (with its heading) to ``b`` whose curvature is within ``kappa_max``: the two legs'
    :func:`~planner.heuristics.legs.flyable_length_lower_bound`."""
    return flyable_length_lower_bound(a, p, kappa_max) + flyable_length_lower_bound(p, b, kappa_max)


def _detour_to_length(
    uav_id: str, track: _Track, target: float, cfg: _Config, rnd: int
) -> tuple[_Track, str, str] | None:
    """:data:`DETOUR_RULE`: a length waypoint, then the stretch; None when none works."""
    legs = track.legs
    offsets = np.concatenate([[0.0], np.cumsum([float(leg.length) for leg in legs])])

    g2_tried: list[bool] = []
    refits_failed: list[bool] = []

    def finished(found: _Track) -> tuple[_Track, str, str] | None:
        """``found`` stretched exactly and clear (None when it is not)."""
        if cfg.family == "ph":
            # PH_CONTINUITY_RULE: re-fitted curvature-continuous, stretched by speeds.
            fixed = _ph_exact(uav_id, found, target, cfg)
            if isinstance(fixed, str):
                refits_failed.append(True)
                if len(refits_failed) == PH_DETOUR_REFITS:
                    # PH_DETOUR_REFITS: the closed-form G2 detour instead of further re-fits.
                    g2 = _stretch_g2_detour(uav_id, track, target, cfg, rnd)
                    g2_tried.append(True)
                    if g2 is None:
                        raise _GiveUp
                    return g2
                return None
            return (
                fixed,
                f"{uav_id}: detour waypoint, re-fitted curvature-continuous, then speeds",
                "",
            )
        st = _stretch(uav_id, found, target, cfg, rnd)
        if st.exact and not _meets_obstacle(uav_id, st.path, cfg):
            added = found.added + _added_from(st.added, rnd)
            out = _Track(tuple(st.poses), tuple(st.legs), st.path, added)
            return out, f"{uav_id}: detour waypoint, then {st.how} ({st.reason})", ""
        return None

    try:
        return _detour_candidates(uav_id, track, target, cfg, rnd, offsets, finished, g2_tried)
    except _GiveUp:
        return None


class _GiveUp(Exception):
    """:data:`PH_DETOUR_REFITS`: DETOUR_RULE's PH re-fits and the G2 detour have failed."""


def _detour_candidates(
    uav_id: str,
    track: _Track,
    target: float,
    cfg: _Config,
    rnd: int,
    offsets: np.ndarray,
    finished: Callable[[_Track], tuple[_Track, str, str] | None],
    g2_tried: list[bool],
) -> tuple[_Track, str, str] | None:
    """:func:`_detour_to_length`'s search of DETOUR_RULE's candidates."""
    legs = track.legs
    for i in sorted(range(len(legs)), key=lambda j: -float(legs[j].length)):
        a, b = track.poses[i], track.poses[i + 1]
        chord = math.hypot(b.x - a.x, b.y - a.y)
        for fraction in DETOUR_ANCHORS:
            s = offsets[i] + fraction * (offsets[i + 1] - offsets[i])
            pm = np.asarray(track.path.poses([s])[0], dtype=float)
            # The waypoint at offset 0 is the same on both sides: re-planned once.
            at_zero = functools.cache(
                functools.partial(
                    _Detour(uav_id, track, i, pm, 1.0, target, rnd, fraction).through, 0.0, cfg
                )
            )
            for detour in _detour_sides(uav_id, track, i, pm, target, rnd, fraction, chord, cfg):
                waiting: list[_Track] = []
                for found in detour.search(chord, cfg, at_zero):
                    length = float(found.path.length)
                    if abs(length - target) <= LENGTH_TOLERANCE * target and (
                        cfg.family != "ph" or _ph_continuous(found, cfg.kappa[uav_id])
                    ):
                        return found, f"{uav_id}: detour waypoint (exact)", ""
                    if target - length > DETOUR_TRY_SHORTFALL * target:
                        waiting.append(found)
                        continue
                    done = finished(found)
                    if done is not None:
                        return done
                # DETOUR_TRY_SHORTFALL: the farther ones, nearest the target first (a stable
                # sort: of equal ones, the one found first).
                for found in sorted(waiting, key=lambda t: target - float(t.path.length)):
                    done = finished(found)
                    if done is not None:
                        return done
    if cfg.family == "ph" and not g2_tried:
        return _stretch_g2_detour(uav_id, track, target, cfg, rnd)
    return None


def _stretch_g2_detour(
    uav_id: str, track: _Track, target: float, cfg: _Config, rnd: int
) -> tuple[_Track, str, str] | None:
    """:data:`PH_G2_DETOUR_RULE`: the curvature-continuous PH path through the track's poses
    and one detour waypoint, exactly ``target`` long and clear; None when there is none.
    Remembered in ``cfg`` (deterministic; the stretch may ask twice, PH_DETOUR_REFITS)."""
    key = (uav_id, id(track), target, rnd)
    kept = cfg.g2_detour_memo.get(key)
    if kept is None or kept[0] is not track:
        kept = (track, _stretch_g2_detour_once(uav_id, track, target, cfg, rnd))
        cfg.g2_detour_memo[key] = kept
    return kept[1]


def _stretch_g2_detour_once(
    uav_id: str, track: _Track, target: float, cfg: _Config, rnd: int
) -> tuple[_Track, str, str] | None:
    """:func:`_stretch_g2_detour`, computed."""
    from planner.heuristics import stretch

    kappa = cfg.kappa[uav_id]
    st = stretch.ph_g2_detour(
        uav_id,
        track.poses,
        track.legs,
        target,
        kappa,
        obstacles=cfg.obstacles,
        safety_radius=cfg.radius[uav_id],
        round_number=rnd,
    )
    if not st.exact:
        return None
    curves = tuple(st.legs)
    chain, _ = _g2_chain(curves, st.poses, st.path, kappa, st.reason)
    if chain is None:
        return None
    out = _Track(tuple(st.poses), curves, st.path, track.added + _added_from(st.added, rnd), chain)
    return out, f"{uav_id}: G2 detour ({st.reason})", ""


def _detour_sides(
    uav_id: str,
    track: _Track,
    leg: int,
    point: np.ndarray,
    target: float,
    rnd: int,
    fraction: float,
    chord: float,
    cfg: _Config,
) -> tuple[_Detour, _Detour]:
    """The two sides of a :data:`DETOUR_RULE` anchor in the order they are searched: first
    the one whose :meth:`_Detour.bound` at the first scan offset is the larger (the side on
    which the waypoint lengthens the path; the other often shortens it first, two_uav_ph's
    PH detour, and its search then only ends the far side of its offsets), left on a tie."""
    left, right = (
        _Detour(uav_id, track, leg, point, sign, target, rnd, fraction) for sign in (1.0, -1.0)
    )
    first = DETOUR_FIRST_FRACTION * chord
    if right.bound(first, cfg) > left.bound(first, cfg):
        return right, left
    return left, right


def _swap_lengths(uav_id: str, a: Pose, b: Pose, rows: np.ndarray, cfg: _Config) -> np.ndarray:
    """:data:`LENGTH_SWAP_RULE`'s grid lengths: ``(N,)`` the two legs' lengths from ``a``
    through each row ``x, y, heading`` of ``rows`` ``(N, 3)`` to ``b``, in one batched call:
    the shortest Dubins paths at kappa_max (the family's legs, to rounding), or the clothoid
    word table at kappa_max (:func:`~planner.curves.clothoid.cc_lengths_and_turning_at`; the
    clothoid leg is the shortest over lower peaks too, so this bounds it from above)."""
    n = rows.shape[0]
    starts = np.concatenate([np.tile(a.to_array(), (n, 1)), rows])
    ends = np.concatenate([rows, np.tile(b.to_array(), (n, 1))])
    kappa = cfg.kappa[uav_id]
    if cfg.family == "dubins":
        from planner.curves import dubins

        both = dubins.lengths(starts, ends, 1.0 / kappa)
    else:
        from planner.curves import clothoid

        both = clothoid.cc_lengths_and_turning_at(starts, ends, kappa, cfg.sharpness[uav_id]).length
    return both[:n] + both[n:]


def _swap_brackets(lengths: np.ndarray, target: float) -> list[tuple[int, int, int]]:
    """The grid brackets of :data:`LENGTH_SWAP_RULE`: ``(extension, turn, next turn)``
    indices of neighbouring headings (the last and the first are neighbours: half a turn
    either way) whose lengths ``(E, H)`` are finite, on either side of ``target`` and within
    :data:`SWAP_JUMP_SHARE` of it apart; inner extensions first, then smaller turns."""
    n_turns = lengths.shape[1]
    nxt = np.roll(lengths, -1, axis=1)
    ok = (
        np.isfinite(lengths)
        & np.isfinite(nxt)
        & ((lengths - target) * (nxt - target) < 0.0)
        & (np.abs(nxt - lengths) <= SWAP_JUMP_SHARE * target)
    )
    turns = np.abs(_swap_turns(n_turns))
    found = [(int(e), int(k), int((k + 1) % n_turns)) for e, k in zip(*np.nonzero(ok), strict=True)]
    return sorted(found, key=lambda t: (t[0], min(turns[t[1]], turns[t[2]])))


def _swap_grid_brackets(
    uav_id: str,
    a: Pose,
    b: Pose,
    rows: np.ndarray,
    inside: Sequence[bool],
    target: float,
    cfg: _Config,
) -> Iterator[tuple[int, int, int]]:
    """:func:`_swap_brackets` of the grid ``rows`` ``(E, H, 3)`` (its lengths by
    :func:`_swap_lengths`, NaN at the extensions ``inside`` an inflated circle), in its
    order, with the grid measured only as far as the brackets are asked for.

    The brackets are ordered by extension first, so those of extension ``e`` are those of
    its row alone; clothoid rows are measured one extension at a time (the word table is
    elementwise in the pose pairs: a row's numbers do not depend on the others measured
    with it; one extension's batch costs ~1/30 of the whole grid's, whose large arrays cost
    more per row, and the first few extensions usually hold the root: two_uav_polygons
    finds it at the seventh), and an extension inside a circle not at all.  Dubins grids
    are cheap and measured whole, as before (a small batch of the Dubins kernel may go row
    by row, whose numbers agree only to rounding)."""
    n_ext, n_turns = rows.shape[0], rows.shape[1]
    if cfg.family == "dubins":
        whole = _swap_lengths(uav_id, a, b, rows.reshape(-1, 3), cfg).reshape(n_ext, n_turns)
        whole[list(inside)] = math.nan
    for e in range(n_ext):
        if cfg.family == "dubins":
            row = whole[e]
        elif inside[e]:
            continue  # every length NaN: no bracket
        else:
            row = _swap_lengths(uav_id, a, b, rows[e], cfg)
        for _, k0, k1 in _swap_brackets(row[None, :], target):
            yield e, k0, k1


def _swap_turns(n_turns: int) -> np.ndarray:
    """The heading turns of :data:`LENGTH_SWAP_RULE` (radians, ``(H,)``): multiples of
    :data:`SWAP_TURN_STEP` from just above minus half a turn to half a turn."""
    half = n_turns // 2
    return SWAP_TURN_STEP * np.arange(1 - half, half + 1, dtype=float)


def _swap_to_length(
    uav_id: str, track: _Track, target: float, cfg: _Config, rnd: int
) -> tuple[_Track, str, str] | None:
    """:data:`LENGTH_SWAP_RULE`: the track with one obstacle waypoint replaced so that it is
    exactly ``target`` long and clear; None when no replacement is found."""
    if cfg.family not in ("dubins", "clothoid") or len(track.legs) != len(track.poses) - 1:
        return None
    for j in range(1, len(track.poses) - 1):
        replaced = next(
            (w for w in track.added if w.kind == "obstacle" and w.pose == track.poses[j]), None
        )
        if replaced is not None:
            found = _swap_at(uav_id, track, j, replaced, target, cfg, rnd)
            if found is not None:
                return found
    return None


class _SwapLegs:
    """The family's two legs from ``a`` through a waypoint at ``points[e]`` with a heading to
    ``b`` (None: not flyable), remembered by grid row and heading, and the track's excess
    over the target with them (``rest``: the other legs' length)."""

    def __init__(self, builder: LegBuilder, a: Pose, b: Pose, points: np.ndarray, rest: float):
        self.builder, self.a, self.b, self.points, self.rest = builder, a, b, points, rest
        self.seen: dict[tuple[int, float], tuple[Any, Any] | None] = {}

    def at(self, e: int, heading: float) -> tuple[Any, Any] | None:
        key = (e, heading)
        if key not in self.seen:
            pose = Pose(float(self.points[e, 0]), float(self.points[e, 1]), heading)
            first, second = self.builder.build(self.a, pose), self.builder.build(pose, self.b)
            ok = first.flyable and second.flyable
            self.seen[key] = (first.path, second.path) if ok else None
        return self.seen[key]

    def excess(self, e: int, heading: float, target: float) -> float:
        legs = self.at(e, heading)
        if legs is None:
            return math.inf
        return self.rest + float(legs[0].length) + float(legs[1].length) - target

    def clear(self, e: int, heading: float, cfg: _Config, r: float) -> bool:
        from planner.heuristics import conflicts

        legs = self.at(e, heading)
        return legs is not None and not conflicts.meets_obstacle(_chain(legs), cfg.obstacles, r)


def _swap_root(
    f: Callable[[float], float], a: float, fa: float, b: float, fb: float, target: float
) -> float | None:
    """A root of ``f`` (the length's excess over ``target``) in ``[a, b]``, where ``fa`` and
    ``fb`` have opposite signs, by the Illinois variant of regula falsi (Dowell & Jarratt
    1971): to :data:`SWAP_ROOT_SHARE` of :data:`LENGTH_TOLERANCE` relative to ``target``,
    or the last estimate once :data:`SWAP_ROOT_STEPS` or :data:`SWAP_XTOL` end it (the
    caller checks the path it gives).  None when an end's excess is not finite (the legs
    there are not flyable): the secant through it is undefined, so the bracket is given up."""
    tol = SWAP_ROOT_SHARE * LENGTH_TOLERANCE * target
    if not (math.isfinite(fa) and math.isfinite(fb)):
        return None
    if abs(fa) <= tol:
        return a
    if abs(fb) <= tol:
        return b
    side = 0
    x = a
    for _ in range(SWAP_ROOT_STEPS):
        x = (a * fb - b * fa) / (fb - fa)
        fx = f(x)
        if not math.isfinite(fx):
            return None  # not flyable inside the bracket: no secant step through it
        if abs(fx) <= tol or abs(b - a) <= SWAP_XTOL:
            return x
        if (fx < 0.0) == (fb < 0.0):
            b, fb = x, fx
            if side == 1:
                fa *= 0.5  # Illinois: the end kept twice in a row has its value halved
            side = 1
        else:
            a, fa = x, fx
            if side == -1:
                fb *= 0.5
            side = -1
    return x


def _swap_at(
    uav_id: str,
    track: _Track,
    j: int,
    replaced: _Added,
    target: float,
    cfg: _Config,
    rnd: int,
) -> tuple[_Track, str, str] | None:
    """:data:`LENGTH_SWAP_RULE` for the obstacle waypoint ``replaced``, pose ``j`` of
    ``track``: the exact, clear track, or None."""
    from planner.heuristics import conflicts, waypoint

    builder = cfg.builders[uav_id]
    r = cfg.radius[uav_id]
    w_old = track.poses[j]
    a, b = track.poses[j - 1], track.poses[j + 1]
    unsplit = builder.build(a, b)
    hits = conflicts.obstacle_hits(unsplit.path, cfg.obstacles, r) if unsplit.flyable else ()
    if not hits:
        return None
    # The obstacle the replaced waypoint passes: the hit circle nearest to it.
    hit = min(
        hits, key=lambda h: math.hypot(w_old.x - h.circle.center[0], w_old.y - h.circle.center[1])
    )
    sides = [
        waypoint.intermediate_waypoint(hit, cfg.obstacles, r, side=s) for s in ("left", "right")
    ]
    iw = max(sides, key=lambda i: math.hypot(i.pose.x - w_old.x, i.pose.y - w_old.y))
    centre = np.asarray(hit.circle.center, dtype=float)
    away = np.array([iw.pose.x, iw.pose.y]) - centre
    norm = math.hypot(away[0], away[1])
    if iw.pose == w_old or not norm > 0.0:
        return None
    ext = hit.circle.radius * np.asarray(SWAP_EXTENSIONS)
    points = np.array([iw.pose.x, iw.pose.y]) + ext[:, None] * (away / norm)  # (E, 2)
    n_turns = int(round(2.0 * math.pi / SWAP_TURN_STEP))
    headings = iw.pose.heading + _swap_turns(n_turns)  # (H,)
    rows = np.empty((len(ext), n_turns, 3))
    rows[:, :, :2] = points[:, None, :]
    rows[:, :, 2] = headings
    # A waypoint inside an inflated circle is a pose no path through it clears.
    inside = [_inside_any(p, r, cfg.obstacles) for p in points]
    rest = math.fsum(float(x.length) for i, x in enumerate(track.legs) if i not in (j - 1, j))
    legs = _SwapLegs(builder, a, b, points, rest)
    tried = 0
    for e, k0, k1 in _swap_grid_brackets(uav_id, a, b, rows, inside, target, cfg):
        h0 = float(headings[k0])
        h1 = float(headings[k1]) + (2.0 * math.pi if k1 < k0 else 0.0)
        # Each test is a pure function of the bracket, so the order in which they are asked
        # changes nothing but the work: the first end's clearance before the second end is
        # built (the grid's brackets fail mostly there: legs through an inner waypoint
        # that cross the obstacle).
        f0 = legs.excess(e, h0, target)
        if not math.isfinite(f0) or not legs.clear(e, h0, cfg, r):
            continue
        f1 = legs.excess(e, h1, target)
        if not (math.isfinite(f1) and f0 * f1 < 0.0):
            continue
        if abs(f1 - f0) > SWAP_JUMP_SHARE * target:
            continue  # the family's legs jump across the target (a lower peak, a loop)
        if not legs.clear(e, h1, cfg, r):
            continue
        tried += 1
        h = _swap_root(lambda x, e=e: legs.excess(e, x, target), h0, f0, h1, f1, target)
        if h is None:
            if tried >= SWAP_MAX_BRACKETS:
                break
            continue
        why = (
            f"replaces the intermediate waypoint for obstacles[{hit.obstacle_index}] at "
            f"({w_old.x:.6g}, {w_old.y:.6g}) by one on that obstacle's {iw.side} that clears "
            f"it: {float(ext[e]):.6g} out from the intermediate waypoint on that side, its "
            f"heading turned {math.degrees(h - iw.pose.heading):.6g} deg, so that {uav_id} is "
            f"{target:.9g} long"
        )
        pose = Pose(float(points[e, 0]), float(points[e, 1]), h)
        poses = (*track.poses[:j], *track.poses[j + 1 :])
        unsplit_legs = (*track.legs[: j - 1], unsplit.path, *track.legs[j + 1 :])
        kept = tuple(w for w in track.added if w is not replaced)
        joined = _Track(poses, unsplit_legs, _chain(unsplit_legs), kept)
        split = _split_leg(uav_id, joined, j - 1, _Added(pose, "length", rnd, why), cfg)
        if not isinstance(split, str):
            exact = abs(float(split.path.length) - target) <= LENGTH_TOLERANCE * target
            new = _chain(split.legs[j - 1 : j + 1])
            if exact and not conflicts.meets_obstacle(new, cfg.obstacles, r):
                note = (
                    f"{uav_id}: its intermediate waypoint for obstacles[{hit.obstacle_index}] "
                    f"replaced by one on the obstacle's {iw.side} (length swap, exact)"
                )
                return split, note, ""
        if tried >= SWAP_MAX_BRACKETS:
            break
    return None


def _stretch_all(
    safe: Mapping[str, _Track],
    targets: Mapping[str, float],
    ref: str,
    cfg: _Config,
    rnd: int,
    frozen: Mapping[str, set[tuple[Pose, Pose]]],
    done: dict[str, tuple[Any, ...]] | None = None,
    last: frozenset[str] = frozenset(),
) -> tuple[dict[str, _Track], list[str], dict[str, str]]:
    """Step (v): every non-reference path stretched to its target; (tracks, notes, failure
    reason per UAV that could not be stretched), tracks and notes in the order of ``safe``.

    ``done`` keeps each UAV's last stretch by what it was made from (safe track, target,
    kept legs): a UAV the last round did not adjust gets the same stretch again without
    recomputing it (the stretch is deterministic).  The UAVs in ``last`` are stretched
    after the others and not at all once one of those has failed
    (:data:`RAISED_ARRIVAL_RULE`): then the tracks lack them."""
    made: dict[str, tuple[_Track, str, str]] = {}
    failures: dict[str, str] = {}
    done = {} if done is None else done
    for u in [u for u in safe if u not in last] + [u for u in safe if u in last]:
        track = safe[u]
        if u == ref:
            made[u] = (track, "", "")
            continue
        if failures and u in last:
            break
        key = (track, targets[u], frozenset(frozen.get(u, ())))
        kept = done.get(u)
        if kept is not None and kept[0] is key[0] and kept[1:3] == key[1:]:
            made[u] = kept[3]
        else:
            made[u] = _stretch_one(u, track, targets[u], cfg, rnd, key[2])
            done[u] = (*key, made[u])
        if made[u][2]:
            failures[u] = made[u][2]
    order = [u for u in safe if u in made]
    out = {u: made[u][0] for u in order}
    notes = [made[u][1] for u in order if made[u][1]]
    return out, notes, {u: failures[u] for u in order if u in failures}


def _stretch_raised(
    safe: Mapping[str, _Track],
    targets: Mapping[str, float],
    failed: dict[str, str],
    cfg: _Config,
    rnd: int,
    frozen: Mapping[str, set[tuple[Pose, Pose]]],
    done: dict[str, tuple[Any, ...]],
) -> tuple[dict[str, _Track], list[str], dict[str, float]] | None:
    """:data:`RAISED_ARRIVAL_RULE`: (tracks, notes, targets) of the first raised arrival at
    which every UAV is stretched; None when none is (the reasons are added to ``failed``'s
    first entry)."""
    first = next(iter(failed))
    why = dict(failed)
    current = dict(targets)
    for k in range(MAX_ARRIVAL_RAISES):
        raised = _raised_targets(safe, list(why), current, cfg)
        if not raised:
            return None
        # The UAVs in ``why`` have their loops' room at ``raised`` (its maximum): in the next
        # raise they count for nothing (:func:`_raised_targets`), so once another UAV has
        # failed their stretches are needed only for the reasons of a plan that cannot be
        # raised again (the last raise, or no later arrival for the new failures).
        setters = frozenset(why) if k < MAX_ARRIVAL_RAISES - 1 else frozenset()
        out, notes, fails = _stretch_all(safe, raised, "", cfg, rnd, frozen, done, setters)
        u0 = next(iter(raised))
        change = (
            f"common arrival raised from {max(v / cfg.speed[u] for u, v in current.items()):.9g}"
            f" to {raised[u0] / cfg.speed[u0]:.9g}"
        )
        if not fails:
            note = f"{change}: " + "; ".join(why.values()) + " (a loop fits beyond that)"
            return out, [note, *notes], raised
        skipped = [u for u in safe if u in setters and u not in out]
        if skipped and not _raised_targets(safe, list(fails), raised, cfg):
            # No further raise: the plan is infeasible, and its reason needs the skipped
            # UAVs' too (their stretches cost time only on a failing plan).
            more = _stretch_all({u: safe[u] for u in skipped}, raised, "", cfg, rnd, frozen, done)
            fails = {u: fails.get(u) or more[2][u] for u in safe if u in fails or u in more[2]}
            failed[first] += f"; with the {change}: " + "; ".join(fails.values())
            return None
        failed[first] += f"; with the {change}: " + "; ".join(fails.values())
        why, current = fails, raised
    return None


def _raised_targets(
    safe: Mapping[str, _Track], failed: Sequence[str], targets: Mapping[str, float], cfg: _Config
) -> dict[str, float]:
    """:data:`RAISED_ARRIVAL_RULE`: every UAV's target for the common arrival at which each
    UAV in ``failed`` has room for its smallest loop ({} when that is no later)."""
    from planner.heuristics.stretch import smallest_loop_gain

    arrival = max(targets[u] / cfg.speed[u] for u in targets)
    raised = max(
        (
            float(safe[u].path.length)
            + smallest_loop_gain(cfg.family, cfg.kappa[u], cfg.sharpness.get(u))
        )
        / cfg.speed[u]
        for u in failed
    )
    if not raised > arrival:
        return {}
    return {u: cfg.speed[u] * raised for u in safe}


# --------------------------------------------------------------------------------------
# Steps (vi)-(vii): re-check and adjust
# --------------------------------------------------------------------------------------


def _inside_any(point: np.ndarray, r: float, obstacles: Sequence[Any]) -> bool:
    """The point is inside some obstacle's safety circle inflated by ``r``."""
    for ob in obstacles:
        c = ob.safety_circle
        if math.hypot(point[0] - c.center[0], point[1] - c.center[1]) < c.radius + r:
            return True
    return False


def _safe_leg(safe: _Track, final: _Track, s: float) -> int:
    """The leg of the safe track that the final (stretched) track's arc length ``s`` is on.

    Stretching keeps the safe poses and may add detour poses between them, so the final
    poses are the safe ones with extras: the final leg holding ``s`` lies inside the safe
    leg that starts at the last safe pose at or before it.
    """
    i = _leg_index(final.legs, s)
    count = 0
    for p in final.poses[: i + 1]:
        if count < len(safe.poses) and p == safe.poses[count]:
            count += 1
    return max(count - 1, 0)


def _split_leg(uav_id: str, track: _Track, leg: int, added: _Added, cfg: _Config) -> _Track | str:
    """:data:`ADJUSTMENT_RULE`: leg ``leg`` replaced by the family's shortest flyable legs
    through ``added`` (PH: each may be several quintics, :data:`~planner.heuristics.legs.
    PH_FOLLOW_RULE`, whose joints become poses of the track); the reason (a string) when one
    of them is not flyable."""
    builder = cfg.builders[uav_id]
    a, b = track.poses[leg], track.poses[leg + 1]
    r = cfg.radius[uav_id]
    try:
        first, second = builder.pieces(a, added.pose), builder.pieces(added.pose, b)
    except ValueError as exc:
        return f"{uav_id}: no flyable leg through the new waypoint ({exc})"
    if not (first.flyable and second.flyable):
        return f"{uav_id}: no flyable leg of the family through the new waypoint"
    joints = (*first.poses[1:-1], *second.poses[1:-1])
    if any(_inside_any(np.array([p.x, p.y]), r, cfg.obstacles) for p in joints):
        # A joint inside an obstacle's circle would be a pose no later repair can clear.
        return f"{uav_id}: a joint of the PH legs through the new waypoint is inside an obstacle"
    legs = (*track.legs[:leg], *first.paths, *second.paths, *track.legs[leg + 1 :])
    poses = (*track.poses[:leg], *first.poses, *second.poses[1:], *track.poses[leg + 2 :])
    return _Track(poses, legs, _chain(legs), track.added + (added,))


def _adjusted(uav_id: str, safe: _Track, leg: int, added: _Added, cfg: _Config, rnd: int) -> _Safe:
    """The safe track with ``added`` inserted in leg ``leg`` (:data:`ADJUSTMENT_RULE`), then
    made safe again (step (ii))."""
    split = _split_leg(uav_id, safe, leg, added, cfg)
    if isinstance(split, str):
        return _Safe(safe, False, split, "")
    return _make_safe(uav_id, split, cfg, rnd)


def _separation_candidates(
    hit: Any,
    slack: Mapping[str, float],
    safe: Mapping[str, _Track],
    final: Mapping[str, _Track],
    cfg: _Config,
    k: int,
    rnd: int,
) -> list[tuple[str, int, _Added]]:
    """Candidate separation waypoints (uav, safe leg index, waypoint), in order of preference
    (:data:`SEPARATION_RULE`)."""
    a, b = hit.uavs
    order = [b, a] if slack[b] >= slack[a] else [a, b]
    offset = (cfg.radius[a] + cfg.radius[b] + hit.depth) * (1.0 + SEPARATION_GROWTH * k)
    out = []
    for x in order:
        y = b if x == a else a
        ix, iy = (0, 1) if x == a else (1, 0)
        sx = hit.s[ix]
        px = np.asarray(final[x].path.poses([sx])[0], dtype=float)
        py = np.asarray(final[y].path.poses([hit.s[iy]])[0], dtype=float)
        heading = float(px[2])
        normal = np.array([-math.sin(heading), math.cos(heading)])
        toward = float(normal @ np.array([math.cos(py[2]), math.sin(py[2])]))
        if abs(toward) > SIDE_TOLERANCE:
            # The side the other UAV comes from: it has already flown there at t.
            first = -math.copysign(1.0, toward)
        else:
            # Head-on or parallel: away from where the other UAV is.
            away = float(normal @ (px[:2] - py[:2]))
            first = math.copysign(1.0, away) if abs(away) > SIDE_TOLERANCE else 1.0
        leg = _safe_leg(safe[x], final[x], sx)
        for sign in (first, -first):
            point = px[:2] + sign * offset * normal
            pose = Pose(float(point[0]), float(point[1]), heading)
            reason = (
                f"separates {x} from {y} (conflict at t = {hit.t:.6g}, depth "
                f"{hit.depth:.6g}): {offset:.6g} to the {_side_word(sign)} of {x}'s path at "
                f"s = {sx:.6g}, the side {y} "
                + ("comes from" if sign == first and abs(toward) > SIDE_TOLERANCE else "is not on")
            )
            out.append((x, leg, _Added(pose, "separation", rnd, reason)))
    # Second choice, a change of timing: the same offset halfway between the start of the
    # leg and the conflict, so that the UAV reaches the crossing later.
    for x in order:
        y = b if x == a else a
        sx = hit.s[0] if x == a else hit.s[1]
        legs = final[x].legs
        i = _leg_index(legs, sx)
        s0 = float(sum(float(leg.length) for leg in legs[:i]))
        sd = 0.5 * (s0 + sx)
        pd = np.asarray(final[x].path.poses([sd])[0], dtype=float)
        normal = np.array([-math.sin(pd[2]), math.cos(pd[2])])
        leg = _safe_leg(safe[x], final[x], sd)
        for sign in (1.0, -1.0):
            point = pd[:2] + sign * offset * normal
            pose = Pose(float(point[0]), float(point[1]), float(pd[2]))
            reason = (
                f"delays {x} at its conflict with {y} (t = {hit.t:.6g}, depth "
                f"{hit.depth:.6g}): {offset:.6g} to the {_side_word(sign)} of {x}'s path at "
                f"s = {sd:.6g}, before the conflict at s = {sx:.6g}"
            )
            out.append((x, leg, _Added(pose, "separation", rnd, reason)))
    return out


#: Instants at which :func:`_certainly_in_conflict` compares two predicted paths: enough to
#: catch the conflicts a rejected separation candidate leaves (a few UAV radii deep, lasting
#: a visible share of the flight), few enough to cost a small share of the exact check.
CONFLICT_SCREEN_SAMPLES = 64
#: A sampled overlap of two UAVs' safety circles counts as a certain conflict only beyond
#: this share of ``r_a + r_b``: far above the verifier's SEPARATION_TOLERANCE and rounding
#: of the sampled positions, so the exact check finds a conflict there too.
CONFLICT_SCREEN_MARGIN = 1e-6
#: ... and by at least this many of the verifier's SEPARATION_TOLERANCE (which is absolute
#: for radii below one unit, where the share above could fall below it).
CONFLICT_SCREEN_TOLERANCES = 1e3


def _certainly_in_conflict(paths: Mapping[str, Any], pair: tuple[str, str], cfg: _Config) -> bool:
    """Whether the pair's safety circles certainly overlap at some time (so the exact
    :func:`planner.heuristics.conflicts.separation_hits` finds a conflict of the pair):
    their positions at :data:`CONFLICT_SCREEN_SAMPLES` instants before either arrives,
    closer than ``(r_a + r_b) (1 - CONFLICT_SCREEN_MARGIN)``.  False decides nothing."""
    a, b = pair
    pa, pb = paths[a], paths[b]
    va, vb = cfg.speed[a], cfg.speed[b]
    end = min(float(pa.length) / va, float(pb.length) / vb)
    if not end > 0.0:
        return False
    t = end * (np.arange(CONFLICT_SCREEN_SAMPLES) + 0.5) / CONFLICT_SCREEN_SAMPLES
    qa = np.asarray(pa.poses(np.minimum(va * t, float(pa.length))), dtype=float)[:, :2]
    qb = np.asarray(pb.poses(np.minimum(vb * t, float(pb.length))), dtype=float)[:, :2]
    from planner.safety import SEPARATION_TOLERANCE

    both = cfg.radius[a] + cfg.radius[b]
    # Deeper than the verifier's own allowance (absolute below a unit of radius), by far.
    reach = both - max(
        CONFLICT_SCREEN_MARGIN * both,
        CONFLICT_SCREEN_TOLERANCES * SEPARATION_TOLERANCE * max(1.0, both),
    )
    d = np.hypot(qa[:, 0] - qb[:, 0], qa[:, 1] - qb[:, 1])
    return bool(np.any(d < reach))


@dataclass(frozen=True)
class _Prediction:
    """The next round of a pair if a separation candidate is taken."""

    stretched: bool  # both UAVs reach their new targets exactly
    depth: float  # deepest remaining conflict of the pair (0 when none)
    length: float  # the longer of their new lengths

    @property
    def score(self) -> tuple[bool, float, float]:
        return (not self.stretched, self.depth, self.length)


def _predicted_paths(
    x: str,
    trial: _Track,
    pair: tuple[str, str],
    safe: Mapping[str, _Track],
    cfg: _Config,
    rnd: int = 1,
) -> tuple[bool, dict[str, Any]]:
    """The pair's paths in the next round ``rnd`` if ``x`` takes ``trial``: the targets
    recomputed and both UAVs stretched to them (no legs kept), as step (v) will; and
    whether both stretch exactly."""
    tracks = dict(safe)
    tracks[x] = trial
    ok = True
    if cfg.equalise:
        _, targets = _targets(tracks, cfg)
        paths = {}
        for u in pair:
            st, _, failure = _stretch_one(u, tracks[u], targets[u], cfg, rnd)
            paths[u] = st.path
            ok = ok and not failure
    else:
        paths = {u: tracks[u].path for u in pair}
    return ok, paths


def _judged(ok: bool, paths: Mapping[str, Any], pair: tuple[str, str], cfg: _Config) -> _Prediction:
    """The prediction of predicted paths: the pair's deepest conflict measured exactly."""
    hits = _separation_hits({u: paths[u] for u in pair}, cfg)
    depth = max((h.depth for h in hits), default=0.0)
    return _Prediction(ok, depth, max(float(p.length) for p in paths.values()))


def _predict(
    x: str, trial: _Track, pair: tuple[str, str], safe: Mapping[str, _Track], cfg: _Config
) -> _Prediction:
    """The pair in the next round if ``x`` takes ``trial``: the targets recomputed and both
    UAVs stretched to them, as step (v) will."""
    ok, paths = _predicted_paths(x, trial, pair, safe, cfg)
    return _judged(ok, paths, pair, cfg)


@dataclass(frozen=True)
class _Resolution:
    """The separation adjustment taken, or why there is none (``uav`` empty)."""

    uav: str
    safe: _Safe | None
    why_not: str


def _resolve_separation(
    hit: Any,
    safe: Mapping[str, _Track],
    final: Mapping[str, _Track],
    slack: Mapping[str, float],
    cfg: _Config,
    rnd: int,
    k: int,
) -> _Resolution:
    """The separation adjustment for ``hit`` (:data:`SEPARATION_RULE`).

    The first candidate whose predicted next round stretches exactly and has no conflict of
    the pair is taken; failing that, the best prediction (exact stretch, then shallowest
    conflict, then shortest).  A candidate whose predicted paths certainly conflict
    (:func:`_certainly_in_conflict`) cannot be the one taken, so its exact conflict depth
    is measured only when the best prediction is wanted: the same choice as measuring all.
    When every candidate lies in an obstacle's circle or cannot
    be made flyable and safe, ``why_not`` counts them and quotes the first reason.
    """
    # (score, candidate number, uav, trial) of every candidate judged; the exact conflict
    # check of one whose predicted paths certainly conflict (it cannot be taken at once) is
    # left until no candidate is taken, when the best of all is wanted.
    judged: list[tuple[tuple[bool, float, float], int, str, _Safe]] = []
    waiting: list[tuple[int, str, _Safe, bool, dict[str, Any]]] = []
    inside, unsafe = 0, []
    candidates = _separation_candidates(hit, slack, safe, final, cfg, k, rnd)
    for n, (x, leg, added) in enumerate(candidates):
        if _inside_any(np.array([added.pose.x, added.pose.y]), cfg.radius[x], cfg.obstacles):
            inside += 1
            continue
        trial = _adjusted(x, safe[x], leg, added, cfg, rnd)
        if not trial.cleared:
            unsafe.append(trial.reason)
            continue
        ok, paths = _predicted_paths(x, trial.track, hit.uavs, safe, cfg, rnd)
        if _certainly_in_conflict(paths, hit.uavs, cfg):
            waiting.append((n, x, trial, ok, paths))
            continue
        pred = _judged(ok, paths, hit.uavs, cfg)
        if pred.stretched and pred.depth == 0.0:
            return _Resolution(x, trial, "")
        judged.append((pred.score, n, x, trial))
    for n, x, trial, ok, paths in waiting:
        judged.append((_judged(ok, paths, hit.uavs, cfg).score, n, x, trial))
    if judged:
        # The best score, the earliest candidate of equal ones (a scan in order keeping
        # strictly better ones).
        _, _, x, trial = min(judged, key=lambda item: (item[0], item[1]))
        return _Resolution(x, trial, "")
    why = (
        f"{inside} candidate(s) inside an inflated obstacle circle, {len(unsafe)} not "
        "flyable and safe"
    )
    if unsafe:
        why += f" (first: {unsafe[0]})"
    return _Resolution("", None, why)


def _resolve_obstacle(
    uav_id: str, hit: Any, safe: _Track, final: _Track, cfg: _Config, rnd: int
) -> _Safe:
    """:data:`STRETCH_HIT_RULE`: the intermediate waypoint for a stretched path's hit."""
    from planner.heuristics import waypoint

    iw = waypoint.intermediate_waypoint(hit, cfg.obstacles, cfg.radius[uav_id])
    leg = _safe_leg(safe, final, 0.5 * (hit.entry_s + hit.exit_s))
    reason = (
        f"the stretched path hit obstacles[{hit.obstacle_index}] (depth {hit.depth:.6g}); "
        f"passes on the {iw.side}" + (f"; {iw.note}" if iw.note else "")
    )
    return _adjusted(uav_id, safe, leg, _Added(iw.pose, "obstacle", rnd, reason), cfg, rnd)


# --------------------------------------------------------------------------------------
# Options
# --------------------------------------------------------------------------------------


def _check_options(
    scenario: Any, family: str, repair: Any, max_rounds: Any, curvature_ratio: Any, sharpness_max
) -> tuple[int, float | None, dict[str, float]]:
    check_family(family)
    if repair not in REPAIRS:
        raise OptionError("repair", f"expected one of {list(REPAIRS)}, got {repair!r}")
    if isinstance(max_rounds, bool) or not isinstance(max_rounds, int | np.integer):
        raise OptionError("max_rounds", f"expected an integer >= 1, got {max_rounds!r}")
    if max_rounds < 1:
        raise OptionError("max_rounds", f"expected an integer >= 1, got {max_rounds!r}")
    ratio: float | None = None
    if repair == "curvature":
        from planner.heuristics.curvature import DEFAULT_CURVATURE_RATIO

        ratio = DEFAULT_CURVATURE_RATIO if curvature_ratio is None else curvature_ratio
        if (
            isinstance(ratio, bool)
            or not isinstance(ratio, int | float)
            or not math.isfinite(ratio)
            or not 0.0 < ratio <= 1.0
        ):
            raise OptionError(
                "curvature_ratio", f"expected a number in (0, 1], got {curvature_ratio!r}"
            )
        ratio = float(ratio)
    elif curvature_ratio is not None:
        raise OptionError("curvature_ratio", "applies to the curvature (safety-circle) repair only")
    sharpness = sharpness_option(sharpness_max, scenario, family)
    return int(max_rounds), ratio, sharpness


# --------------------------------------------------------------------------------------
# The loop
# --------------------------------------------------------------------------------------


def _grouped(track: _Track, waypoints: Sequence[Pose]) -> _Track:
    """The track with one leg per pair of consecutive waypoints (the UAV's own and the
    added ones): the pieces of a leg that follows a Dubins path (PH,
    :data:`~planner.heuristics.legs.PH_FOLLOW_RULE`) joined into one chain, and their joints
    dropped from the poses, so that a plan's segments and poses stay one leg per pose pair."""
    keep = set(waypoints) | {w.pose for w in track.added}
    if all(p in keep for p in track.poses):
        return track
    poses: list[Pose] = [track.poses[0]]
    legs: list[Any] = []
    pieces: list[Any] = []
    last = len(track.legs) - 1
    for k, (leg, end) in enumerate(zip(track.legs, track.poses[1:], strict=True)):
        pieces.append(leg)
        if end in keep or k == last:
            legs.append(pieces[0] if len(pieces) == 1 else _chain(pieces))
            poses.append(end)
            pieces = []
    return _Track(tuple(poses), tuple(legs), _chain(legs), track.added)


def _final_added(track: _Track, uav_id: str) -> list[Any]:
    from planner.plan import AddedWaypoint

    out = []
    for w in track.added:
        index = next((i for i, p in enumerate(track.poses) if p == w.pose), None)
        if index is None:
            continue  # a waypoint of a discarded attempt
        out.append(AddedWaypoint(uav_id, w.pose, index, w.kind, w.round, w.reason))
    return out


def cooperative_plan(
    scenario: Any,
    family: str = "dubins",
    *,
    repair: str = "waypoint",
    max_rounds: int = DEFAULT_MAX_ROUNDS,
    curvature_ratio: float | None = None,
    sharpness_max: Any = None,
) -> Any:
    """The chapter's cooperative loop, steps (i)-(vii), for every UAV of ``scenario``.

    Parameters
    ----------
    scenario : Scenario
    family : {"dubins", "clothoid", "ph"}
    repair : {"waypoint", "curvature"}
        Obstacle repair of step (ii): intermediate waypoints or the safety-circle algorithm.
    max_rounds : int
        Rounds of steps (iii)-(vii), at least 1.  A round that still finds a conflict after
        the last one ends the run with ``Status.ROUND_LIMIT``.
    curvature_ratio : float, optional
        ``repair="curvature"`` only: the initial turns use ``curvature_ratio * kappa_max``
        (Dubins legs tighter where that loops,
        :data:`planner.heuristics.curvature.LOOP_FREE_START_RULE`); default
        :data:`planner.heuristics.curvature.DEFAULT_CURVATURE_RATIO`.
    sharpness_max : float or mapping of UAV id to float, optional
        Clothoid family only: bound on ``|dkappa/ds|`` (default ``kappa_max**2`` per UAV).

    Returns
    -------
    Plan
        ``paths``: the final paths; ``initial_paths``: the stage-``initial`` paths;
        ``history``: stages ``initial``, ``flyable``, one ``adjusted (round k)`` per round
        that had to adjust, ``safe`` and ``equal length`` (omitted for free arrival), each
        with every UAV's length; ``added_waypoints`` with their final indices; ``rounds``;
        ``status`` ``unverified`` (the loop's checks passed), ``infeasible`` or
        ``round_limit``, with ``reason``; ``options``: ``repair``, ``max_rounds``,
        ``curvature_ratio`` (None for the waypoint repair), ``sharpness_max`` (clothoid, per
        UAV), ``free_heading_rule``, ``chosen_headings``, and the rules the loop follows:
        ``separation_rule``, ``stretch_hit_rule``, ``raised_arrival_rule``, ``detour_rule``,
        ``length_swap_rule``, ``adjustment_rule``, (curvature) ``curvature_fallback_rule``,
        ``fallback_detour_rule`` and (PH)
        ``ph_leg_rule``, ``ph_stretch_rule``.

    Raises
    ------
    OptionError
        A bad option value.
    ScenarioError
        A free heading without a chord direction.
    """
    from planner.plan import Plan, Stage, Status
    from planner.scenario import ScenarioError

    max_rounds, ratio, sharpness = _check_options(
        scenario, family, repair, max_rounds, curvature_ratio, sharpness_max
    )
    uavs = tuple(scenario.uavs)
    leg_memo = LegMemo()
    cfg = _Config(
        family=family,
        repair=repair,
        max_rounds=max_rounds,
        curvature_ratio=ratio,
        sharpness=sharpness,
        obstacles=tuple(scenario.obstacles),
        builders={
            u.id: LegBuilder(family, u.kappa_max, sharpness.get(u.id), memo=leg_memo) for u in uavs
        },
        kappa={u.id: float(u.kappa_max) for u in uavs},
        radius={u.id: float(u.safety_radius) for u in uavs},
        speed={u.id: float(u.speed) for u in uavs},
        equalise=str(scenario.arrival) != "free",
        leg_memo=leg_memo,
    )
    equalise = cfg.equalise

    from planner.heuristics.stretch import JUMP_RULE
    from planner.heuristics.waypoint import LOOP_FREE_WAYPOINT_RULE, OTHER_SIDE_RULE

    options: dict[str, Any] = {
        "repair": repair,
        "max_rounds": max_rounds,
        "curvature_ratio": ratio,
        "free_heading_rule": FREE_HEADING_RULE,
        "chosen_headings": {},
        "separation_rule": SEPARATION_RULE,
        "stretch_hit_rule": STRETCH_HIT_RULE,
        "raised_arrival_rule": RAISED_ARRIVAL_RULE,
        "detour_rule": DETOUR_RULE,
        "length_swap_rule": LENGTH_SWAP_RULE,
        "adjustment_rule": ADJUSTMENT_RULE,
        "stretch_jump_rule": JUMP_RULE,
        "other_side_rule": OTHER_SIDE_RULE,
        "loop_free_waypoint_rule": LOOP_FREE_WAYPOINT_RULE,
    }
    if family == "clothoid":
        options["sharpness_max"] = sharpness
    if family == "ph":
        from planner.heuristics.legs import PH_FOLLOW_RULE
        from planner.heuristics.stretch import PH_GUIDE_RULE
        from planner.heuristics.waypoint import PH_HUG_RULE, PH_WAYPOINT_FOLLOW_RULE

        options["ph_leg_rule"] = PH_FOLLOW_RULE
        options["ph_stretch_rule"] = PH_GUIDE_RULE
        options["ph_hug_rule"] = PH_HUG_RULE
        options["ph_waypoint_follow_rule"] = PH_WAYPOINT_FOLLOW_RULE
        options["ph_repair_start_rule"] = PH_REPAIR_START_RULE
        options["ph_continuity_rule"] = PH_CONTINUITY_RULE
        options["ph_g2_detour_rule"] = PH_G2_DETOUR_RULE
        options["ph_g2_guide_rule"] = PH_G2_GUIDE_RULE
    if repair == "curvature":
        options["curvature_fallback_rule"] = CURVATURE_FALLBACK_RULE
        options["fallback_detour_rule"] = FALLBACK_DETOUR_RULE
        if family == "dubins":
            from planner.heuristics.curvature import LOOP_FREE_START_RULE

            options["loop_free_start_rule"] = LOOP_FREE_START_RULE

    # (i) flyable paths.
    initial: dict[str, Any] = {}
    tracks: dict[str, _Track] = {}
    own_poses: dict[str, tuple[Pose, ...]] = {}
    failures: list[str] = []
    fly_notes: list[str] = []
    planar = False
    for k, uav in enumerate(uavs):
        planar = planar or any(w.z is not None for w in uav.waypoints)
        try:
            poses, free = waypoint_poses(uav)
        except ValueError as exc:
            raise ScenarioError(f"uavs[{k}].waypoints", str(exc)) from None
        if free:
            options["chosen_headings"][uav.id] = free
            fly_notes.append(
                f"{uav.id} free headings (deg): "
                + ", ".join(f"#{i} {math.degrees(h):.2f}" for i, h in free.items())
            )
        own_poses[uav.id] = tuple(poses)
        cfg.own_poses[uav.id] = tuple(poses)
        fly = _flyable(uav.id, tuple(poses), cfg)
        initial[uav.id] = fly.initial
        tracks[uav.id] = fly.track
        if fly.note:
            fly_notes.append(fly.note)
        if fly.reason:
            failures.append(fly.reason)
    if planar:
        fly_notes.append("waypoint altitudes ignored: planar paths")
    if family == "ph":
        init_note = "PH quintics with default end-derivative magnitudes (the chord)"
        fly_note = "curvature-continuous at the joints, then |kappa| <= kappa_max"
    elif repair == "curvature" and family == "dubins":
        init_note = (
            f"turns at {ratio:g} kappa_max (tighter where that loops: loop_free_start_rule); "
            "flyable by construction (= flyable)"
        )
        fly_note = "the initial paths (flyable by construction)"
    elif repair == "curvature":
        init_note = f"turns at {ratio:g} kappa_max; flyable by construction (= flyable)"
        fly_note = "the initial paths (flyable by construction)"
    else:
        init_note = "shortest flyable legs; flyable by construction (= flyable)"
        fly_note = "the initial paths (flyable by construction)"
    history = [
        Stage.of("initial", initial, init_note),
        Stage.of(
            "flyable", {u: t.path for u, t in tracks.items()}, "; ".join([fly_note, *fly_notes])
        ),
    ]

    # (ii) safe.
    safe_notes: list[str] = []
    for uav in uavs:
        res = _make_safe(uav.id, tracks[uav.id], cfg, 1, check_first=family == "ph")
        tracks[uav.id] = res.track
        if res.note:
            safe_notes.append(res.note)
        if not res.cleared:
            failures.append(res.reason)

    status = Status.UNVERIFIED
    reason = ""
    rounds = 0
    final = dict(tracks)
    stretch_notes: list[str] = []
    pair_count: dict[tuple[str, str], int] = {}
    frozen: dict[str, set[tuple[Pose, Pose]]] = {u.id: set() for u in uavs}
    stretched: dict[str, tuple[Any, ...]] = {}
    while True:
        rounds += 1
        # (iii)-(v) lengths, reference, stretch.
        if family == "ph" and failures:
            # PH_CONTINUITY_RULE: a UAV without a curvature-continuous safe path makes the
            # plan infeasible whatever the stretch does; its stretches (re-fits) are skipped.
            ref, targets = "", {u: float(t.path.length) for u, t in tracks.items()}
            final, stretch_fail = dict(tracks), {}
        elif equalise:
            ref, targets = _targets(tracks, cfg)
            final, stretch_notes, stretch_fail = _stretch_all(
                tracks, targets, ref, cfg, rounds, frozen, stretched
            )
            if stretch_fail:
                raised = _stretch_raised(
                    tracks, targets, stretch_fail, cfg, rounds, frozen, stretched
                )
                if raised is not None:
                    final, stretch_notes, targets = raised
                    ref, stretch_fail = "", {}
        else:
            ref, targets = "", {u: float(t.path.length) for u, t in tracks.items()}
            final, stretch_fail = dict(tracks), {}
        if family == "ph":
            # PH_CONTINUITY_RULE: the loop's own check (never a jumping path as a success).
            for u, t in final.items():
                if u not in stretch_fail and not _ph_continuous(t, cfg.kappa[u]):
                    stretch_fail[u] = (
                        f"{u}: its PH path is not curvature-continuous within kappa_max (a "
                        f"jump of {_joint_gap(t.legs) / cfg.kappa[u]:.6g} kappa_max at a joint)"
                    )
        if failures or stretch_fail:
            status = Status.INFEASIBLE
            reason = "; ".join([*failures, *stretch_fail.values()])
            break
        # (vi) re-check.
        # A path that was not stretched is its safe path, already checked by step (ii).
        obstacle = {
            u: _obstacle_hits(u, t.path, cfg) for u, t in final.items() if t is not tracks[u]
        }
        obstacle = {u: h for u, h in obstacle.items() if h}
        separations = _separation_hits({u: t.path for u, t in final.items()}, cfg)
        if not obstacle and not separations:
            break
        found = [
            f"{u} hits obstacles[{h[0].obstacle_index}] at s = {h[0].entry_s:.6g}"
            for u, h in obstacle.items()
        ] + [
            f"{h.uavs[0]} and {h.uavs[1]} closer than their safety circles for t in "
            f"[{h.t_start:.6g}, {h.t_end:.6g}] (depth {h.depth:.6g})"
            for h in separations
        ]
        if rounds >= max_rounds:
            status = Status.ROUND_LIMIT
            reason = f"{max_rounds} round(s) used and conflicts remain: " + "; ".join(found)
            break
        # (vii) adjust.
        slack = {u: targets[u] - float(tracks[u].path.length) for u in tracks}
        adjusted: dict[str, _Track] = {}
        actions: list[str] = []
        for u, hits in obstacle.items():
            hit = hits[0]
            j = _safe_leg(tracks[u], final[u], 0.5 * (hit.entry_s + hit.exit_s))
            pair = (tracks[u].poses[j], tracks[u].poses[j + 1])
            pairs = set(zip(tracks[u].poses[:-1], tracks[u].poses[1:], strict=True))
            others = pairs - frozen[u] - {pair}
            if family != "ph" and pair not in frozen[u] and others:
                frozen[u].add(pair)
                adjusted[u] = tracks[u]
                actions.append(f"{u}: leg {j} kept as it is in the next stretch")
                continue
            res = _resolve_obstacle(u, hit, tracks[u], final[u], cfg, rounds + 1)
            if not res.cleared:
                failures.append(res.reason)
            adjusted[u] = res.track
            actions.append(f"{u}: intermediate waypoint for the stretched path's hit")
        for hit in separations:
            if any(x in adjusted for x in hit.uavs):
                continue  # one adjustment per UAV per round; the next round re-checks
            pair = tuple(sorted(hit.uavs))
            k = pair_count.get(pair, 0)
            choice = _resolve_separation(hit, tracks, final, slack, cfg, rounds + 1, k)
            if choice.safe is None:
                failures.append(
                    f"{hit.uavs[0]} and {hit.uavs[1]} conflict at t = {hit.t:.6g} (depth "
                    f"{hit.depth:.6g}) and no separation waypoint works: {choice.why_not}"
                )
                continue
            x, res = choice.uav, choice.safe
            pair_count[pair] = k + 1
            adjusted[x] = res.track
            other = hit.uavs[0] if x == hit.uavs[1] else hit.uavs[1]
            actions.append(f"{x}: separation waypoint against {other}")
        history.append(
            Stage.of(
                f"adjusted (round {rounds})",
                {u: t.path for u, t in final.items()},
                "found: " + "; ".join(found) + ". done: " + "; ".join(actions),
            )
        )
        tracks.update(adjusted)

    # Stages of the last round, with the plan's own one-leg-per-waypoint-pair paths.
    final = {u: _grouped(t, own_poses[u]) for u, t in final.items()}
    free_note = "" if equalise else "arrival free: no length equalisation (stage omitted)"
    history.append(
        Stage.of(
            "safe",
            {u: t.path for u, t in tracks.items()},
            "; ".join(x for x in (*safe_notes, free_note) if x),
        )
    )
    if equalise:
        history.append(
            Stage.of(
                "equal length",
                {u: t.path for u, t in final.items()},
                (f"reference {ref}; " if ref else "") + "; ".join(stretch_notes),
            )
        )
    added = [w for u, t in final.items() for w in _final_added(t, u)]
    return Plan.for_scenario(
        scenario,
        family,
        repair,
        {u: t.path for u, t in final.items()},
        status=status,
        options=options,
        history=tuple(history),
        added_waypoints=tuple(added),
        initial_paths=initial,
        rounds=rounds,
        reason=reason,
    )


def waypoint_method(scenario: Any, family: str, **options: Any) -> Any:
    """Registry method ``"waypoint"``: :func:`cooperative_plan` with intermediate waypoints."""
    return cooperative_plan(scenario, family, repair="waypoint", **options)


def curvature_method(scenario: Any, family: str, **options: Any) -> Any:
    """Registry method ``"curvature"``: :func:`cooperative_plan` with the safety-circle repair."""
    return cooperative_plan(scenario, family, repair="curvature", **options)


__all__ = [
    "CURVATURE_FALLBACK_RULE",
    "DEFAULT_MAX_ROUNDS",
    "FALLBACK_DETOUR_RULE",
    "LENGTH_SWAP_RULE",
    "LENGTH_TOLERANCE",
    "PH_CONTINUITY_RULE",
    "PH_G2_DETOUR_RULE",
    "PH_G2_GUIDE_RULE",
    "REPAIRS",
    "SEPARATION_RULE",
    "RAISED_ARRIVAL_RULE",
    "STRETCH_HIT_RULE",
    "cooperative_plan",
    "curvature_method",
    "waypoint_method",
]
