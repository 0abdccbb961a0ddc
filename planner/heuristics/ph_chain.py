"""PH quintic chains through several poses: the chapter's PH stages (Tsourdos et al. §4.4.3).

A UAV's PH path is a chain of planar PH quintic Hermite interpolants, one *leg* per pair of
consecutive poses.  Each leg's shape parameters are its end-derivative magnitudes
``(|d0|, |d1|)`` (its *speeds*); the chapter takes the path through four stages:

1. **initial** (:func:`initial_chain`): every leg with the default speeds (both equal to
   the chord), which may violate the curvature bound;
2. **continuous and flyable** (:func:`continuous_chain`): the speeds chosen so that the
   curvature is continuous at every interior joint (``kappa_end`` of leg ``i`` equals
   ``kappa_start`` of leg ``i + 1``) and ``|kappa| <= kappa_max`` everywhere, of least total
   length;
3. **safe** (:func:`clear_by_speeds`): the PH safety-circle step, speeds changed until the
   path clears every obstacle's safety circle inflated by the UAV's safety radius, keeping
   continuity and flyability, with the least length;
4. **equal length** (:func:`stretch_by_speeds`): speeds changed so the total length is a
   target (the reference path's) to 1e-9 relative, keeping everything else.

The Hermite branch
    A leg's four Hermite solutions (sign of ``w2``, sign of the square root in ``w1``, see
    :mod:`planner.curves.ph`) are four curve families.  Every stage here keeps each leg on
    the branch of its starting curve, followed continuously as the speeds change (the
    square root's sign is chosen on the side of a fixed reference root).  For
    :func:`continuous_chain` that is, by default, the least-rotation interpolant at the
    default speeds (``branch="least_rotation"``), so that the stage lengths compare like
    for like: the flyable path is the initial path's own family bent into shape.
    ``branch="shortest"`` instead starts each leg from :func:`planner.curves.ph.shortest_flyable`
    (all four branches searched) and enforces continuity from there.

Exactness
    Lengths are closed-form.  The curvature bound is imposed at every critical point of
    ``kappa(t)`` (the real roots of a quintic) and at the ends, so it is exact; the clearance
    ``|r(t) - c| >= R + r`` is imposed at every critical point of ``|r(t) - c|**2`` (the real
    roots of a degree-9 polynomial), also exact.  Both are differentiated by the envelope
    theorem; the continuity residuals in closed form.  After the optimiser (SLSQP) the
    equalities are polished by Newton steps to rounding.

Obstacle detection
    The obstacle test used inside the algorithm is the exact closed form above, per leg and
    obstacle (a PH leg's distance to a circle centre has polynomial critical points; public
    as :func:`leg_hits`), not the sampled :func:`planner.safety.obstacle_conflicts` (about
    7 ms per call on a PH leg, the whole budget of a two-UAV heuristic); the workbench's
    ``verify`` remains the judge, and as in ``verify`` a contact within its rounding
    allowance (:data:`CONTACT_TOL`) is no hit: other stages place waypoints on circles.

Results
    Every stage returns a :class:`PHChain`, never ``None``: ``cleared`` is the clearance of
    the obstacles given, ``ok`` whether the stage met all it promises, ``reason`` what was
    done or what fell short (the result is then the best attempt: the least violation).

Limits
    Speeds alone bend a leg only so far: on one branch the flyable lengths of a leg span a
    limited interval (often a few percent above the shortest), collinear poses admit only
    straight legs, and a circle across such a leg cannot be cleared.  The NLPs are local:
    with several continuous legs a clearance that needs a large change of shape may be
    missed (reported as a failure).  :func:`ph_stages` does not separate UAVs in time.
"""

from __future__ import annotations

import cmath
import copy
import functools
import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from planner import slsqp
from planner.curves import ph
from planner.curves.path import Chain
from planner.geometry import Pose
from planner.safety import CLEARANCE_TOLERANCE

# ---------------------------------------------------------------------------------------
# tolerances and limits

#: Joints count as curvature-continuous when ``|kappa_end(i) - kappa_start(i + 1)|`` is at
#: most this times ``kappa_max``.  The Newton polish drives the gap to rounding (~1e-16 of
#: kappa_max); 1e-9 is the project's accuracy for every equality.
CONTINUITY_RTOL = 1e-9
#: A warm start's curve (:func:`continuous_chain`) must join its poses to this, relative to
#: their coordinates: curves built between those poses meet them to rounding (~1e-15).
START_POSE_TOL = 1e-9
#: Lengths are made equal to this relative tolerance (the project's rule).
LENGTH_RTOL = 1e-9
#: The optimiser enforces ``max |kappa| <= (1 - margin) kappa_max`` so that the result meets
#: the true bound despite SLSQP's constraint tolerance (~1e-10) and the Newton polish's
#: moves (~1e-10 in log speed); 1e-7 leaves a factor of 1000 on both.
FLYABLE_MARGIN = 1e-7
#: Likewise the optimiser enforces ``|r - c| >= (1 + margin) rho`` for an inflated circle of
#: radius ``rho``, so the result clears it exactly (``verify`` tolerates 1e-9 overlaps only).
#: Near a pose that lies within the margin of a circle (a waypoint placed on it) the bound
#: is the pose's own distance instead: no speeds move a pose, and the margin there could
#: never be met.
CLEARANCE_MARGIN = 1e-7
#: A leg cuts an inflated circle when it comes closer than ``rho`` by more than this times
#: ``max(1, rho)``: the verifier's own rounding allowance
#: (:data:`planner.safety.CLEARANCE_TOLERANCE`), so that a waypoint placed on a circle by
#: another stage (``|pose - c| = rho`` to ~1e-15) is a contact, not a hit nobody can clear.
CONTACT_TOL = CLEARANCE_TOLERANCE
#: A pose on a circle counts as a tangent contact when the sine of its heading's angle to
#: the circle is at most this: other stages place such poses with the heading along the
#: circle to rounding (~1e-16); a leg leaving at a larger angle inward enters the circle
#: at least ``sin**2 / (2 (kappa_max + 1 / rho))`` deep whatever its speeds.
CONTACT_SINE = 1e-9
#: Speeds are searched in ``[SPEED_MIN, SPEED_MAX] * scale`` with ``scale = max(chord,
#: 1 / kappa_max)`` (as :func:`planner.curves.ph.shortest_flyable`): below, the end tangents
#: no longer shape the curve; above, every branch loops far longer than the chord.
SPEED_MIN = 0.05
SPEED_MAX = 10.0
#: A real root of a critical-point polynomial may come out of the eigenvalue solver with an
#: imaginary part ~eps**(1/k) for a k-fold root; 1e-4 keeps double and triple roots (a
#: spurious candidate is harmless: it is only evaluated).
ROOT_IMAG_TOL = 1e-4
#: Roots this far outside ``[0, 1]`` are rounding of roots at the ends and are clipped in.
ROOT_EDGE_TOL = 1e-9
#: Constraint slots per leg for the curvature: ``|kappa|`` at the ends and the (at most 5)
#: critical points of ``kappa``, sorted decreasing, so that each slot is continuous where
#: peaks trade places.
PEAK_SLOTS = 7
#: Constraint slots per leg and circle for the clearance: the smallest values of
#: ``|r - c|**2`` at the (at most 9) critical points, sorted increasing.  A quintic leg
#: passes a circle at most a few times; 4 slots keep every local minimum that can matter.
DISTANCE_SLOTS = 4
#: Uniform parameters at which the distance is also sampled, a guard for the detection
#: next to the critical points (a double root lost to rounding).
GUARD_SAMPLES = 65
#: Obstacles whose inflated circle is farther than this (times the leg's chord) from the
#: leg's current curve are left out of the leg's constraints; a leg that moves onto one is
#: caught by the exact check after the solve and re-solved with it (at most
#: ``MAX_CLEAR_ROUNDS`` times).
NEAR_FRACTION = 0.1
MAX_CLEAR_ROUNDS = 4
#: When the first attempt cannot clear, the hit legs' speeds are scaled by each pair of
#: these factors; the :data:`RESTARTS` starts of least violation are solved again.  A
#: factor 2 per step spans the shapes speeds can give (a wider bend on either end).
RESTART_FACTORS = (0.5, 1.0, 2.0, 4.0)
RESTARTS = 2
#: SLSQP settings: the objective is ~1 (lengths over the chords), so ``ftol`` 1e-10 gives
#: the optimal lengths to ~1e-10 relative (the constraints are then polished separately);
#: converging runs on the chapter's cases take 7-15 iterations.
NLP_FTOL = 1e-10
NLP_MAXITER = 50
#: When the reach of a stretch misses its target, one plain run of the equality NLP with
#: this many iterations confirms it (converging runs take 7-15, above).
CONFIRM_MAXITER = 20
#: It runs when the reach misses the target by at most ``CONFIRM_RTOL`` (relative; a
#: third of the span of flyable lengths one branch typically offers, module notes), or
#: ``CONFIRM_RTOL_LEGS`` without continuity, where it is one NLP in every leg's speeds (a
#: second or more on many legs among many circles, mostly line searches) and each leg's
#: own reach, two variables, has been searched alone.  Farther off, the reach stands.
CONFIRM_RTOL = 0.05
CONFIRM_RTOL_LEGS = 0.01
#: An elastic run stops when over this many iterations its slack fell by at most
#: ``STALL_SLACK`` and its objective by at most ``STALL_RTOL`` relative: on the chapter's
#: infeasible cases the slack stays put from the first iterations while the objective
#: creeps by ~1e-6 per iteration to the iteration limit; 10 iterations is a fifth of it.
#: While the slack is above :data:`SLACK_TOL` (the run has not found the constraints
#: met) the window is ``ELASTIC_STALL_ITERATIONS``: the failed clearances of a five-UAV
#: PH plan are mostly such runs, waiting out the window.  A run stalled that long may
#: still lower its slack later (on the built-in PH plans a quarter of them did, e.g.
#: 0.40 -> 0.34), but in none of them down to SLACK_TOL: it ends a failure either way,
#: only its best attempt is less refined.  Runs from a warm start (``continuous_chain``'s
#: ``start``: a repair's tangent-continuous legs) keep the long window: five of those on
#: the built-in PH plans stalled that long and then met every constraint.
STALL_ITERATIONS = 10
ELASTIC_STALL_ITERATIONS = 5
STALL_SLACK = 1e-9
STALL_RTOL = 1e-5
#: A plain run stops when over :data:`STALL_ITERATIONS` iterations every iterate violated
#: its constraints (the largest equality residual or inequality violation, in the
#: problem's relative units) by more than ``STALL_INFEASIBILITY`` and these violations
#: spread by at most ``STALL_SPREAD`` relative: on the chapter's cases without a continuous
#: chain the run sits at one violation (~1, the same to 1e-6) from its tenth iteration to
#: the iteration limit, and its result is refused for the elastic run's anyway.  Runs that
#: converge change their violation by far more than 1e-3 between iterations, and dip below
#: 1e-2 again and again, however slowly their objective settles.
STALL_INFEASIBILITY = 1e-2
STALL_SPREAD = 1e-3
#: Penalty on the slack ``z`` of the elastic formulation (minimise ``objective + penalty z``
#: subject to every inequality relaxed by ``z``): exact once above the constraints' Lagrange
#: multipliers, which are O(1) in these units (log speeds, lengths over chords).
ELASTIC_PENALTY = 100.0
#: A slack below this counts as zero (the constraints hold to the optimiser's accuracy; the
#: exact check after the polish decides).
SLACK_TOL = 1e-8
#: Newton steps for the equalities (and a hair of inequality violation) after SLSQP:
#: quadratic convergence from ~1e-8 needs 2-3.
POLISH_STEPS = 6
#: The polish stops once every equality residual (relative: lengths over the target,
#: curvature gaps over kappa_max) is below this, far inside the 1e-9 the project asks for.
POLISH_TOL = 1e-14
#: The reach of a stretch (the chain nearest the target, :func:`_reach`) decides only
#: whether the target is clearly out of reach: a reach within ``REACH_RTOL`` of the target
#: goes to the equality NLP as if within reach, so its NLPs stop at ``REACH_FTOL``.  The
#: objective is ``REACH_WEIGHT`` times the squared relative shortfall (at most 0.04 for a
#: step of ``REACH_PULL``, below the elastic penalty's scale); a step changing it by less
#: than ``REACH_FTOL`` moves the length by under 1e-5 relative at a shortfall of
#: ``REACH_RTOL``, a hundredth of it.  (Where the optimum sits curvature peaks trade
#: places and SLSQP creeps: 20-30 iterations to 1e-10.)
REACH_RTOL = 1e-3
REACH_FTOL = 1e-6
REACH_WEIGHT = 100.0
#: A reach pulls the length by steps of at most this fraction (then again from there, at
#: most ``REACH_PULLS`` times, far more than the few percent flyable speeds span): the
#: objective's gradient stays O(1), so SLSQP's first quasi-Newton steps stay near.
REACH_PULL = 0.02
REACH_PULLS = 40
#: A chain on the curvature bound (a previous stage's optimum) violates the bound less
#: the margin by rounding; its reach starts with a plain run, not an elastic one (whose
#: slack a maximised length can drive far off).  1e-12 is ten thousand times rounding.
REACH_START_TOL = 1e-12
#: Grid (per unit of log speed) of the bracket scan of :func:`stretch_by_speeds` along a
#: scaling direction; brackets are then refined by ``brentq`` to ``BRENT_XTOL``.
STRETCH_GRID_PER_UNIT = 24
BRENT_XTOL = 1e-15
BRENT_RTOL = 4.0 * np.finfo(float).eps

#: The per-leg flyable search first refines from the default speeds, then from the best
#: points of a coarse scan of its branch that are shorter than that result (a branch can
#: hold a shorter optimum at very unequal speeds, out of reach of a local search):
#: ``SCAN_GRID`` log-spaced speeds each (a factor 1.42 per step), ``|kappa|`` sampled at
#: ``SCAN_SAMPLES`` parameters, at most ``SCAN_STARTS`` starts in distinct basins (cells
#: more than ``SCAN_BASIN`` apart).  The scan only ranks starts; every result is exact.
SCAN_GRID = 16
SCAN_SAMPLES = 17
SCAN_STARTS = 2
SCAN_BASIN = 2

#: :func:`_scalar_stretch` skips a scan whose length to reach is below the legs'
#: :meth:`_Leg.flyable_floor` by more than this (relative): a step it could accept is
#: flyable by the computed peaks, which match the true maximum of ``|kappa|`` to rounding
#: (~1e-12 relative), so 1e-6 leaves a wide margin for the bound to hold.
FLOOR_RTOL = 1e-6

#: Problems with at least this many inequality rows are evaluated as one numpy batch
#: (:class:`_Batch`), smaller ones leg by leg: measured crossover of the two on this
#: machine (numpy's fixed cost per call, ~0.6 ms per evaluation, against Python's
#: per-element cost; with the root-free proofs of :func:`unit_roots` the leg-by-leg
#: evaluation of the plans' 42- and 51-row chains takes a third to a half of the batch's,
#: and the two meet near 180 rows).
BATCH_MIN_ROWS = 160

#: The flyable-length ceiling (:func:`_ceilings`, a branch and bound over cells of log
#: speeds): the first cells per log speed, the halvings of a cell at most, the live cells
#: per leg at most (past either limit the search stops without a proof: the stretch runs
#: as without it), the parameters ``t`` at which a cell's curvature is bounded from below
#: (more find unflyable cells sooner, each costs a column), and the relative allowance for
#: rounding in the interval arithmetic (far above its ~1e-15, far below any margin that
#: matters: a stretch meets its target to :data:`LENGTH_RTOL`).
CEILING_GRID = 8
CEILING_LEVELS = 10
CEILING_CELLS = 512
CEILING_SAMPLES = 17
CEILING_ROUND = 1e-9

#: :func:`no_flyable_quintic`'s branch and bound: at most this many halvings of its
#: 8 x 8 cells per branch and this many cells at a level (over the four branches).  A leg
#: with no flyable quintic is proven in 6-9 levels and a few hundred cells (~5 ms, about
#: the cost of one infeasible ``shortest_flyable``, a fraction of the bounds a waypoint
#: leg is built with); beyond that the proof costs more than the fits it would save.
NO_FLYABLE_LEVELS = 12
NO_FLYABLE_CELLS = 2048

#: :func:`_no_clear_flyable`'s branch and bound (the proof that no speeds give a leg that
#: is flyable and clear of its circles): the halvings of its 8 x 8 cells at most, the live
#: cells at a level at most (past either it gives up: the NLPs run as without it), and
#: the parameters at which a cell's positions are bounded (interior ones of a uniform grid;
#: a curve that cuts a circle stays inside it over a stretch of parameters, which a grid
#: of 32 steps hits wherever the cut is more than a few percent of the leg deep).  On the
#: chapter's failing five-UAV legs the proof takes 5-8 levels and a few hundred cells.
CLEAR_PROOF_LEVELS = 12
CLEAR_PROOF_CELLS = 2048
CLEAR_PROOF_SAMPLES = 33

_LOG_MIN = math.log(SPEED_MIN)
_LOG_MAX = math.log(SPEED_MAX)
#: Ratio reported for a candidate where the curve stops (``w = 0``): no curvature bound.
_STOP_RATIO = 1e6

# Bernstein (degree 5) -> power basis: c_j = sum_k _B2P[j][k] P_k.
_B2P = tuple(
    tuple(float((-1) ** (j - k) * math.comb(5, j) * math.comb(j, k)) for k in range(j + 1))
    for j in range(6)
)
_GUARD_T = np.linspace(0.0, 1.0, GUARD_SAMPLES)
_SCAN_T = np.linspace(0.0, 1.0, SCAN_SAMPLES)


def _scan_constants() -> tuple[np.ndarray, ...]:
    """The scan's fixed arrays (:meth:`_Leg.scan_starts`), read-only: the grid of log
    speeds, its two coordinates flattened, and the columns ``(S, 1)`` of the quadratic
    Bernstein basis and its derivative at :data:`_SCAN_T`."""
    g = np.linspace(_LOG_MIN, _LOG_MAX, SCAN_GRID)
    x0, x1 = (v.ravel() for v in np.meshgrid(g, g, indexing="ij"))
    t = _SCAN_T[:, None]
    u = 1.0 - t
    out = (g, x0, x1, u * u, 2.0 * u * t, t * t, -2.0 * u, 2.0 * (u - t), 2.0 * t)
    for a in out:
        a.flags.writeable = False
    return out


(_SCAN_G, _SCAN_X0, _SCAN_X1, _SCAN_B0, _SCAN_B1, _SCAN_B2, _SCAN_E0, _SCAN_E1, _SCAN_E2) = (
    _scan_constants()
)


def _quadratic_basis(t: np.ndarray) -> tuple[np.ndarray, ...]:
    """At parameters ``t``, the coefficients of ``w(t)`` and ``w'(t)`` written in the
    speeds' square roots and the root ``q`` of a leg (:func:`_cell_bounds`): ``w = al s0 u0
    + be s2 u2 + ga q`` and ``w' = ald s0 u0 + bed s2 u2 + gad q`` (``w1 = -3/4 (w0 + w2) +
    q / 4`` in the quadratic Bernstein form), each shaped like ``t``."""
    u = 1.0 - t
    b1 = 2.0 * u * t
    return (
        u * u - 0.75 * b1,
        t * t - 0.75 * b1,
        0.25 * b1,
        -2.0 * u - 1.5 * (u - t),
        2.0 * t - 1.5 * (u - t),
        0.5 * (u - t),
    )


_CEILING_BASIS = _quadratic_basis(np.linspace(0.0, 1.0, CEILING_SAMPLES)[:, None])
for _column in _CEILING_BASIS:
    _column.flags.writeable = False


def _position_basis(t: np.ndarray) -> tuple[np.ndarray, ...]:
    """At parameters ``t``, the real coefficients of a leg's position in its speeds' square
    roots and root (:func:`_cell_bounds`): with ``w = al s0 u0 + be s2 u2 + ga q``
    (:func:`_quadratic_basis`), ``r(t) = p0 + int_0^t w**2``, and ``q**2`` replaced by the
    radicand ``120 dp - 15 (s0**2 u0**2 + s2**2 u2**2) + 10 u0 u2 s0 s2``,
    ``r(t) = p0 + 120 dp Aqq + s0**2 u0**2 (A00 - 15 Aqq) + s2**2 u2**2 (A22 - 15 Aqq)
    + s0 s2 u0 u2 (2 A02 + 10 Aqq) + 2 q (s0 u0 A0q + s2 u2 A2q)`` with ``Axy = int_0^t x
    y`` of the basis polynomials: returns ``(Aqq, A00 - 15 Aqq, A22 - 15 Aqq, 2 A02 + 10
    Aqq, 2 A0q, 2 A2q)``, each shaped like ``t``.  (At ``t = 1``: ``r = p0 + dp``.)"""
    poly = np.polynomial.polynomial
    al = poly.polysub([1.0, -2.0, 1.0], [0.0, 1.5, -1.5])
    be = poly.polysub([0.0, 0.0, 1.0], [0.0, 1.5, -1.5])
    ga = np.array([0.0, 0.5, -0.5])

    def a(f: np.ndarray, g: np.ndarray) -> np.ndarray:
        return poly.polyval(t, poly.polyint(poly.polymul(f, g)))

    aqq = a(ga, ga)
    return (
        aqq,
        a(al, al) - 15.0 * aqq,
        a(be, be) - 15.0 * aqq,
        2.0 * a(al, be) + 10.0 * aqq,
        2.0 * a(al, ga),
        2.0 * a(be, ga),
    )


# The interior parameters of the uniform grid (the ends are the poses, which no speeds
# move), as a column.
_CLEAR_BASIS = _position_basis(np.linspace(0.0, 1.0, CLEAR_PROOF_SAMPLES)[1:-1, None])
for _column in _CLEAR_BASIS:
    _column.flags.writeable = False


# ---------------------------------------------------------------------------------------
# result


@dataclass(frozen=True)
class PHChain:
    """A UAV's PH path: one PH quintic leg per pair of consecutive poses.

    Attributes
    ----------
    poses : tuple of Pose
        The poses the chain passes through, ``len(speeds) + 1`` of them.
    speeds : tuple of (float, float)
        ``(|d0|, |d1|)`` per leg.
    path : Chain
        The PH quintic legs, chained.
    max_curvature_ratio : float
        ``max |kappa| / kappa_max`` over the path (exact, from each leg's critical points);
        ``nan`` when no ``kappa_max`` was given (:func:`initial_chain` without a bound).
    joint_curvature_gap : float
        ``max |kappa_end(i) - kappa_start(i + 1)|`` over the interior joints (0.0 with one
        leg).
    cleared : bool
        Clear of the obstacles it was given (True if none were given).
    reason : str
        What was done, or why a stage fell short.
    ok : bool
        The stage met everything it promises (flyable; continuous where asked; clear;
        the exact length for a stretch).  False with ``reason`` saying what is missing.
    """

    poses: tuple[Pose, ...]
    speeds: tuple[tuple[float, float], ...]
    path: Any
    max_curvature_ratio: float
    joint_curvature_gap: float
    cleared: bool
    reason: str
    ok: bool = True

    @property
    def legs(self) -> tuple[Any, ...]:
        """The PH quintic legs."""
        return self.path.segments

    @property
    def length(self) -> float:
        return float(self.path.length)

    @property
    def flyable(self) -> bool:
        """``max |kappa| <= kappa_max`` (False when no bound was given)."""
        return bool(self.max_curvature_ratio <= 1.0)

    def continuous(self, kappa_max: float) -> bool:
        """Curvature-continuous at every joint, to :data:`CONTINUITY_RTOL` of ``kappa_max``."""
        return bool(self.joint_curvature_gap <= CONTINUITY_RTOL * kappa_max)


@dataclass(frozen=True)
class PHStages:
    """The chapter's PH stages for a whole team (:func:`ph_stages`).

    Attributes
    ----------
    initial, flyable, safe, equal : dict of str to PHChain
        Each UAV's chain after each stage.
    target_length : float
        The reference (longest safe) length.
    reason : str
        Empty when every stage succeeded for every UAV, else what fell short.
    """

    initial: dict[str, PHChain]
    flyable: dict[str, PHChain]
    safe: dict[str, PHChain]
    equal: dict[str, PHChain]
    target_length: float
    reason: str

    def lengths(self) -> dict[str, dict[str, float]]:
        """Stage name -> UAV id -> total length."""
        return {
            name: {u: c.length for u, c in getattr(self, name).items()}
            for name in ("initial", "flyable", "safe", "equal")
        }


# ---------------------------------------------------------------------------------------
# validation


def _check_kappa(kappa_max: Any) -> float:
    if isinstance(kappa_max, bool) or not isinstance(kappa_max, int | float | np.floating):
        raise ValueError(f"kappa_max must be a finite number > 0, got {kappa_max!r}")
    k = float(kappa_max)
    if not (math.isfinite(k) and k > 0.0):
        raise ValueError(f"kappa_max must be a finite number > 0, got {kappa_max!r}")
    return k


def _check_radius(safety_radius: Any) -> float:
    if isinstance(safety_radius, bool) or not isinstance(safety_radius, int | float | np.floating):
        raise ValueError(f"safety_radius must be a finite number >= 0, got {safety_radius!r}")
    r = float(safety_radius)
    if not (math.isfinite(r) and r >= 0.0):
        raise ValueError(f"safety_radius must be a finite number >= 0, got {safety_radius!r}")
    return r


def _check_poses(poses: Any) -> tuple[Pose, ...]:
    ps = tuple(poses)
    if len(ps) < 2:
        raise ValueError(f"poses must hold at least 2 Pose values, got {len(ps)}")
    for i, p in enumerate(ps):
        if not isinstance(p, Pose):
            raise ValueError(f"poses[{i}] must be a Pose, got {type(p).__name__}")
    for i, (a, b) in enumerate(zip(ps[:-1], ps[1:], strict=True)):
        if a.x == b.x and a.y == b.y:
            raise ValueError(f"poses[{i}] and poses[{i + 1}] coincide at ({a.x}, {a.y})")
    return ps


def _check_chain(chain: Any) -> None:
    if not isinstance(chain, PHChain):
        raise ValueError(f"chain must be a PHChain, got {type(chain).__name__}")


def _contact_sides(leg: _Leg, center: complex, rho: float) -> list[tuple[int, float]]:
    """``(end, side)`` for each end of ``leg`` (0: start, 1: end) whose pose lies on the
    circle (within :data:`CONTACT_TOL` inside, :data:`CLEARANCE_MARGIN` outside) with the
    heading along it (within :data:`CONTACT_SINE`); ``side`` is +1 when the centre is to the
    left of the heading (a left turn bends toward it), else -1."""
    out = []
    for end, p, heading in ((0, leg.p0, leg.start.heading), (1, leg.p0 + leg.dp, leg.end.heading)):
        d = abs(p - center)
        if not (_clear_radius(rho) <= d <= (1.0 + CLEARANCE_MARGIN) * rho):
            continue
        cross = (cmath.exp(-1j * heading) * (center - p)).imag / d
        across = (cmath.exp(-1j * heading) * (center - p)).real / d
        if abs(across) <= CONTACT_SINE:
            out.append((end, 1.0 if cross > 0.0 else -1.0))
    return out


def _clear_radius(rho: float) -> float:
    """The least distance from a circle's centre that counts as clear of it
    (:data:`CONTACT_TOL`)."""
    return rho - CONTACT_TOL * max(1.0, rho)


def _circles(obstacles: Sequence[Any], safety_radius: float) -> list[tuple[complex, float]]:
    """``(centre, R + r)`` of every obstacle's inflated safety circle."""
    out = []
    for j, ob in enumerate(obstacles):
        circle = getattr(ob, "safety_circle", None)
        if circle is None:
            raise ValueError(
                f"obstacles[{j}] must have a .safety_circle (Circle, Ellipse, Polygon, "
                f"Building), got {type(ob).__name__}"
            )
        out.append((complex(*circle.center), float(circle.radius) + safety_radius))
    return out


# ---------------------------------------------------------------------------------------
# polynomial helpers


def unit_roots(coefficients: Sequence[float]) -> list[float]:
    """Real roots in ``[0, 1]`` of the polynomial with these ascending coefficients, as
    eigenvalues of its companion matrix.

    The eigenvalues are :func:`planner.curves.ph.companion_real_roots`'; the degree is
    lowered where leading coefficients vanish relative to the rest.
    """
    c = [float(v) for v in coefficients]
    scale = max(map(abs, c)) if c else 0.0
    if scale == 0.0 or ph._no_unit_roots(c):
        return []
    degree = len(c) - 1
    # Leading coefficients that vanish relative to the rest lower the degree.
    while degree > 0 and abs(c[degree]) <= 1e-14 * scale:
        degree -= 1
    if degree == 0:
        return []
    lead = c[degree]
    if degree == 1:
        roots = [-c[0] / lead]
    else:
        roots = ph.companion_real_roots([-c[degree - 1 - k] / lead for k in range(degree)])
    return [min(max(t, 0.0), 1.0) for t in roots if -ROOT_EDGE_TOL <= t <= 1.0 + ROOT_EDGE_TOL]


# ---------------------------------------------------------------------------------------
# one leg on one branch, as a function of log speeds


class _State:
    """A leg's preimage at one point ``x = log(speeds / scale)`` with its derivatives.

    ``dw[k]`` is ``(d w_k / d x0, d w_k / d x1)``.
    """

    __slots__ = ("x", "w", "dw", "length", "length_grad", "k0", "k0_grad", "k1", "k1_grad")

    x: tuple[float, float]
    w: tuple[complex, complex, complex]
    dw: tuple[tuple[complex, complex], ...]
    length: float
    length_grad: np.ndarray
    k0: float
    k0_grad: np.ndarray
    k1: float
    k1_grad: np.ndarray


class _Leg:
    """The Hermite family of one leg on a fixed branch (see the module notes).

    ``w2 = w2_sign sqrt(|d1|) exp(i h1 / 2)``; the square root in ``w1`` is taken on the
    side of ``ref`` (``Re(root conj(ref)) >= 0``) so that it does not jump across the
    principal branch cut as the speeds vary.
    """

    def __init__(self, start: Pose, end: Pose, kappa_max: float, w2_sign: float, ref: complex):
        self.start = start
        self.end = end
        self.p0 = complex(start.x, start.y)
        self.dp = complex(end.x, end.y) - self.p0
        self.chord = abs(self.dp)
        self.scale = max(self.chord, 1.0 / kappa_max)
        self.u0 = cmath.exp(0.5j * start.heading)
        self.u2 = w2_sign * cmath.exp(0.5j * end.heading)
        self.e0 = self.u0 * self.u0
        self.e1 = self.u2 * self.u2
        self.ref = ref if ref != 0 else 1.0 + 0j
        # The hodograph is ``w(t)**2`` with ``w(0)`` along ``u0`` and ``w(1)`` along ``u2``
        # whatever the speeds, so a regular curve of the family turns its tangent by
        # ``2 (arg u2 - arg u0) + 4 pi n`` for some integer ``n``: by at least ``|rotation|``
        # (``2 phase`` lies in (-2 pi, 2 pi], the other turns are 2 pi or more).
        self.rotation = abs(2.0 * cmath.phase(self.u2 / self.u0))

    def flyable_floor(self, kappa_max: float) -> float:
        """A lower bound on the length of every curve of the family with ``|kappa| <=
        kappa_max`` everywhere: its chord, and its turning over ``kappa_max`` (the integral
        of ``|kappa|`` over the length is at least the net turning :attr:`rotation`)."""
        return max(self.chord, self.rotation / kappa_max)

    @classmethod
    def from_curve(cls, curve: ph.PHQuintic, start: Pose, end: Pose, kappa_max: float) -> _Leg:
        """The branch ``curve`` lies on (its own root as the reference)."""
        w0, w1, w2 = curve.preimage
        u0 = cmath.exp(0.5j * start.heading)
        # ``w`` and ``-w`` give the same curve; the family fixes ``w0`` on ``+u0``.
        if (w0 * u0.conjugate()).real < 0.0:
            w0, w1, w2 = -w0, -w1, -w2
        u2 = cmath.exp(0.5j * end.heading)
        sign = 1.0 if (w2 * u2.conjugate()).real >= 0.0 else -1.0
        return cls(start, end, kappa_max, sign, 4.0 * w1 + 3.0 * (w0 + w2))

    def x_of(self, speeds: tuple[float, float]) -> np.ndarray:
        return np.log(np.asarray(speeds, dtype=float) / self.scale)

    def speeds_of(self, x: np.ndarray) -> tuple[float, float]:
        return (float(self.scale * math.exp(x[0])), float(self.scale * math.exp(x[1])))

    def _root(self, a: float, b: float, w0: complex, w2: complex) -> complex:
        root = cmath.sqrt(120.0 * self.dp - 15.0 * (a * self.e0 + b * self.e1) + 10.0 * w0 * w2)
        rel = root * self.ref.conjugate()
        if rel.real < 0.0 or (rel.real == 0.0 and rel.imag < 0.0):
            root = -root
        return root

    def preimage(self, x0: float, x1: float) -> tuple[complex, complex, complex]:
        a = self.scale * math.exp(x0)
        b = self.scale * math.exp(x1)
        w0 = math.sqrt(a) * self.u0
        w2 = math.sqrt(b) * self.u2
        root = self._root(a, b, w0, w2)
        return w0, -0.75 * (w0 + w2) + 0.25 * root, w2

    def length_at(self, x0: float, x1: float) -> float:
        w0, w1, w2 = self.preimage(x0, x1)
        return (
            abs(w0) ** 2
            + (w0 * w1.conjugate()).real
            + (2.0 * abs(w1) ** 2 + (w0 * w2.conjugate()).real) / 3.0
            + (w1 * w2.conjugate()).real
            + abs(w2) ** 2
        ) / 5.0

    def preimages(
        self, x0: np.ndarray, x1: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`preimage` vectorised over arrays of log speeds."""
        a = self.scale * np.exp(x0)
        b = self.scale * np.exp(x1)
        w0 = np.sqrt(a) * self.u0
        w2 = np.sqrt(b) * self.u2
        root = np.sqrt(120.0 * self.dp - 15.0 * (a * self.e0 + b * self.e1) + 10.0 * w0 * w2)
        rel = root * self.ref.conjugate()
        root = np.where((rel.real < 0.0) | ((rel.real == 0.0) & (rel.imag < 0.0)), -root, root)
        return w0, -0.75 * (w0 + w2) + 0.25 * root, w2

    def lengths(self, x0: np.ndarray, x1: np.ndarray) -> np.ndarray:
        """:meth:`length_at` vectorised over arrays of log speeds."""
        return self._lengths_of(*self.preimages(x0, x1))

    @staticmethod
    def _lengths_of(w0: np.ndarray, w1: np.ndarray, w2: np.ndarray) -> np.ndarray:
        """:meth:`lengths` from the preimages."""
        c1 = np.conjugate(w1)
        return (
            np.abs(w0) ** 2
            + (w0 * c1).real
            + (2.0 * np.abs(w1) ** 2 + (w0 * np.conjugate(w2)).real) / 3.0
            + (w1 * np.conjugate(w2)).real
            + np.abs(w2) ** 2
        ) / 5.0

    def scan_starts(self, kappa_max: float, below: float) -> list[np.ndarray]:
        """Starting log speeds from a vectorised scan of the box (:data:`SCAN_GRID` per
        speed, ``|kappa|`` sampled at :data:`SCAN_SAMPLES` parameters, an under-estimate):
        the local minima of the length among the sampled-flyable points that are shorter
        than ``below``, shortest first, at most :data:`SCAN_STARTS`, in distinct basins."""
        g = _SCAN_G
        w0, w1, w2 = self.preimages(_SCAN_X0, _SCAN_X1)
        raw = self._lengths_of(w0, w1, w2)
        # Only points shorter than ``below`` can be starts, and one that is not can neither
        # stop a shorter neighbour from being a local minimum (it is longer) nor be one:
        # counted as unflyable it changes nothing, so the curvature is sampled at the
        # shorter points only (the costly part; often none are left).
        short = np.flatnonzero(raw < below)
        if short.size == 0:
            return []
        w0, w1, w2 = w0[short], w1[short], w2[short]
        w = _SCAN_B0 * w0 + _SCAN_B1 * w1 + _SCAN_B2 * w2
        dw = _SCAN_E0 * w0 + _SCAN_E1 * w1 + _SCAN_E2 * w2
        sigma = w.real**2 + w.imag**2
        with np.errstate(divide="ignore", invalid="ignore"):
            kappa = np.abs(2.0 * (np.conjugate(w) * dw).imag / sigma**2).max(axis=0)
        ok = np.isfinite(kappa) & (kappa <= kappa_max)
        if not ok.any():
            return []
        length = np.full(raw.size, np.inf)
        length[short[ok]] = raw[short[ok]]
        length = length.reshape(SCAN_GRID, SCAN_GRID)
        padded = np.full((SCAN_GRID + 2, SCAN_GRID + 2), np.inf)
        padded[1:-1, 1:-1] = length
        # The least of each 3 x 3 block (no NaN here: a minimum in any order).
        neighbours = length.copy()
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                block = padded[1 + di : 1 + di + SCAN_GRID, 1 + dj : 1 + dj + SCAN_GRID]
                np.minimum(neighbours, block, out=neighbours)
        cells = np.argwhere((length <= neighbours) & (length < below))
        cells = cells[np.argsort(length[cells[:, 0], cells[:, 1]], kind="stable")]
        starts: list[np.ndarray] = []
        taken: list[np.ndarray] = []
        for cell in cells:
            if any(np.max(np.abs(cell - c)) <= SCAN_BASIN for c in taken):
                continue
            taken.append(cell)
            starts.append(g[cell])
            if len(starts) == SCAN_STARTS:
                break
        return starts

    def curve(self, x: np.ndarray) -> ph.PHQuintic:
        w0, w1, w2 = self.preimage(float(x[0]), float(x[1]))
        return ph.PHQuintic(w0, w1, w2, self.p0)

    def terms(self, x0: float, x1: float) -> tuple[Any, ...]:
        """What :meth:`state` holds, as one flat tuple of Python complex numbers and floats
        (the NLP's evaluations read these without building arrays):
        ``(w0, w1, w2, g10, g11, length, dlength/dx0, dlength/dx1, k0, dk0/dx0, dk0/dx1,
        k1, dk1/dx0, dk1/dx1)`` with ``g1i = d w1 / d xi`` (``d w0 / d x0 = w0 / 2``,
        ``d w2 / d x1 = w2 / 2``, the other two zero)."""
        a = self.scale * math.exp(x0)
        b = self.scale * math.exp(x1)
        w0 = math.sqrt(a) * self.u0
        w2 = math.sqrt(b) * self.u2
        root = self._root(a, b, w0, w2)
        w1 = -0.75 * (w0 + w2) + 0.25 * root
        # d root = d radicand / (2 root); the radicand's x-derivatives are
        # -15 a e0 + 5 w0 w2 and -15 b e1 + 5 w0 w2 (d sqrt(a) / d x0 = sqrt(a) / 2).
        p = 5.0 * w0 * w2
        if root != 0.0:
            g10 = -0.375 * w0 + (-15.0 * a * self.e0 + p) / (8.0 * root)
            g11 = -0.375 * w2 + (-15.0 * b * self.e1 + p) / (8.0 * root)
        else:  # a branch point: no derivative (never met in practice)
            g10 = g11 = complex(math.inf, 0.0)
        c0, c1, c2 = w0.conjugate(), w1.conjugate(), w2.conjugate()
        length = (
            abs(w0) ** 2
            + (w0 * c1).real
            + (2.0 * abs(w1) ** 2 + (w0 * c2).real) / 3.0
            + (w1 * c2).real
            + abs(w2) ** 2
        ) / 5.0
        # 5 dL = Re(A0 dw0 + A1 dw1 + A2 dw2).
        a0 = 2.0 * c0 + c1 + c2 / 3.0
        a1 = c0 + 4.0 * c1 / 3.0 + c2
        a2 = c0 / 3.0 + c1 + 2.0 * c2
        # kappa(0) = 4 Im(conj(w0) w1) / a**2 and kappa(1) = -4 Im(conj(w2) w1) / b**2.
        aa, bb = a * a, b * b
        k0 = 4.0 * (c0 * w1).imag / aa
        k1 = -4.0 * (c2 * w1).imag / bb
        return (
            w0,
            w1,
            w2,
            g10,
            g11,
            length,
            (a0 * 0.5 * w0 + a1 * g10).real / 5.0,
            (a1 * g11 + a2 * 0.5 * w2).real / 5.0,
            k0,
            -1.5 * k0 + 4.0 * (c0 * g10).imag / aa,
            4.0 * (c0 * g11).imag / aa,
            k1,
            -4.0 * (c2 * g10).imag / bb,
            -1.5 * k1 - 4.0 * (c2 * g11).imag / bb,
        )

    def state(self, x0: float, x1: float) -> _State:
        w0, w1, w2, g10, g11, length, l0, l1, k0, k00, k01, k1, k10, k11 = self.terms(x0, x1)
        st = _State()
        st.x = (x0, x1)
        st.w = (w0, w1, w2)
        st.dw = ((0.5 * w0, 0j), (g10, g11), (0j, 0.5 * w2))
        st.length = length
        st.length_grad = np.array([l0, l1])
        st.k0 = k0
        st.k0_grad = np.array([k00, k01])
        st.k1 = k1
        st.k1_grad = np.array([k10, k11])
        return st


def _peaks(st: _State, kappa_max: float) -> list[tuple[float, float, float]]:
    """``(|kappa| / kappa_max, d/dx0, d/dx1)`` at the ends and the critical points of
    ``kappa``, decreasing, padded to :data:`PEAK_SLOTS` with the smallest.

    ``d kappa / dt = 0`` at a critical point, so its gradient is the partial derivative at
    fixed ``t`` (envelope theorem); the ends are at fixed ``t`` anyway.
    """
    (g00, _), (g10, g11), (_, g21) = st.dw
    return _peak_rows(*st.w, g00, g10, g11, g21, kappa_max)


def _peak_rows(
    w0: complex,
    w1: complex,
    w2: complex,
    g00: complex,
    g10: complex,
    g11: complex,
    g21: complex,
    kappa_max: float,
) -> list[tuple[float, float, float]]:
    """:func:`_peaks` from a leg's preimage and its nonzero derivatives (``g00 = w0 / 2``,
    ``g21 = w2 / 2``; the zero ones enter as ``0j`` terms, so that even the signs of zeros
    are those of the full formula)."""
    rows = []
    for t in (0.0, 1.0, *ph.curvature_critical_parameters(w0, w1, w2).tolist()):
        u = 1.0 - t
        b0, b1, b2 = u * u, 2.0 * u * t, t * t
        e0, e1, e2 = -2.0 * u, 2.0 * (u - t), 2.0 * t
        w = b0 * w0 + b1 * w1 + b2 * w2
        dw = e0 * w0 + e1 * w1 + e2 * w2
        sigma = w.real * w.real + w.imag * w.imag
        if sigma == 0.0:
            rows.append((_STOP_RATIO, 0.0, 0.0))
            continue
        cw, cdw = w.conjugate(), dw.conjugate()
        s2 = sigma * sigma
        kappa = 2.0 * (cw * dw).imag / s2
        sign = math.copysign(1.0, kappa) / (kappa_max * s2)
        # kappa = 2 q / sigma**2: d kappa = (2 dq - 4 kappa sigma Re(conj(w) dw)) / sigma**2
        # with dq = Im(conj(w) dw') - Im(conj(w') dw).
        ks = 4.0 * kappa * sigma
        wx = b0 * g00 + b1 * g10 + b2 * 0j
        dwx = e0 * g00 + e1 * g10 + e2 * 0j
        d0 = sign * (2.0 * ((cw * dwx).imag - (cdw * wx).imag) - ks * (cw * wx).real)
        wx = b0 * 0j + b1 * g11 + b2 * g21
        dwx = e0 * 0j + e1 * g11 + e2 * g21
        d1 = sign * (2.0 * ((cw * dwx).imag - (cdw * wx).imag) - ks * (cw * wx).real)
        ratio = abs(kappa) / kappa_max
        if math.isfinite(ratio) and math.isfinite(d0) and math.isfinite(d1):
            rows.append((ratio, d0, d1))
        else:
            rows.append((_STOP_RATIO, 0.0, 0.0))
    rows.sort(key=_minus_first)
    rows = rows[:PEAK_SLOTS]
    return rows + [rows[-1]] * (PEAK_SLOTS - len(rows))


def _minus_first(row: tuple[float, ...]) -> float:
    return -row[0]


def _control_points(p0: complex, w0: complex, w1: complex, w2: complex) -> list[complex]:
    """Complex Bézier control points (6)."""
    c1 = p0 + (w0 * w0) / 5.0
    c2 = c1 + (w0 * w1) / 5.0
    c3 = c2 + ((2.0 * w1 * w1 + w0 * w2) / 3.0) / 5.0
    c4 = c3 + (w1 * w2) / 5.0
    return [p0, c1, c2, c3, c4, c4 + (w2 * w2) / 5.0]


def _bernstein5(t: float) -> tuple[float, ...]:
    u = 1.0 - t
    return (u**5, 5.0 * u**4 * t, 10.0 * u**3 * t**2, 10.0 * u**2 * t**3, 5.0 * u * t**4, t**5)


#: :func:`_bernstein5` at the ends (exact: ones and zeros).
_BERNSTEIN_ENDS = (_bernstein5(0.0), _bernstein5(1.0))


def distance_form(cp: Sequence[complex]) -> tuple[list[complex], list[float]]:
    """The centre-free part of ``Re(conj(r(t) - c) r'(t))`` (degree 9, ascending).

    With ``r(t) = sum_j f_j t**j`` (power form), only ``f_0 = p0`` involves the centre:
    returns ``(f', poly)`` where ``poly`` omits the ``f_0`` terms, which
    :func:`_distance_critical` adds per centre.
    """
    # Written out (the NLP's evaluations call this once per leg and point): the power
    # coefficients f_j = sum_k _B2P[j][k] P_k added as ``sum`` adds them (from the integer
    # 0, in order; ``0j`` here, the same bits), then ``poly[j] += Re(conj(f_i) f'_m)`` for
    # i = 1..5 in turn, each from 0.0: the same operations in the same order as the loops
    # they replace, hence the same bits (tested).
    p0, p1, p2, p3, p4, p5 = cp
    (b10, b11), (b20, b21, b22), (b30, b31, b32, b33), b4, b5 = _B2P[1:]
    b40, b41, b42, b43, b44 = b4
    b50, b51, b52, b53, b54, b55 = b5
    f1 = 0j + b10 * p0 + b11 * p1
    f2 = 0j + b20 * p0 + b21 * p1 + b22 * p2
    f3 = 0j + b30 * p0 + b31 * p1 + b32 * p2 + b33 * p3
    f4 = 0j + b40 * p0 + b41 * p1 + b42 * p2 + b43 * p3 + b44 * p4
    f5 = 0j + b50 * p0 + b51 * p1 + b52 * p2 + b53 * p3 + b54 * p4 + b55 * p5
    d0, d1, d2, d3, d4 = f1 * 1, f2 * 2, f3 * 3, f4 * 4, f5 * 5
    c1, c2, c3, c4, c5 = (
        f1.conjugate(),
        f2.conjugate(),
        f3.conjugate(),
        f4.conjugate(),
        f5.conjugate(),
    )
    poly = [
        0.0,
        0.0 + (c1 * d0).real,
        0.0 + (c1 * d1).real + (c2 * d0).real,
        0.0 + (c1 * d2).real + (c2 * d1).real + (c3 * d0).real,
        0.0 + (c1 * d3).real + (c2 * d2).real + (c3 * d1).real + (c4 * d0).real,
        0.0 + (c1 * d4).real + (c2 * d3).real + (c3 * d2).real + (c4 * d1).real + (c5 * d0).real,
        0.0 + (c2 * d4).real + (c3 * d3).real + (c4 * d2).real + (c5 * d1).real,
        0.0 + (c3 * d4).real + (c4 * d3).real + (c5 * d2).real,
        0.0 + (c4 * d4).real + (c5 * d3).real,
        0.0 + (c5 * d4).real,
    ]
    return [d0, d1, d2, d3, d4], poly


def _distance_critical(form: tuple[list[complex], list[float]], offset: complex) -> list[float]:
    """Parameters in ``[0, 1]`` where ``|r(t) - c|**2`` is stationary: real roots of
    ``Re(conj(r - c) r')`` (degree 9), for ``offset = p0 - c``."""
    (d0, d1, d2, d3, d4), base = form
    co = offset.conjugate()
    return unit_roots(
        [
            base[0] + (co * d0).real,
            base[1] + (co * d1).real,
            base[2] + (co * d2).real,
            base[3] + (co * d3).real,
            base[4] + (co * d4).real,
            *base[5:],
        ]
    )


def _hull_gap(cp: Sequence[complex], center: complex) -> float:
    """A lower bound on ``min_t |r(t) - c|``: the curve lies in the convex hull of its
    control points, inside the circle about their mean through the farthest one."""
    m = sum(cp) / 6.0
    return abs(center - m) - max(abs(p - m) for p in cp)


def _min_distance(cp: Sequence[complex], center: complex) -> tuple[float, float]:
    """``(min |r(t) - c|, t)`` over ``[0, 1]``: critical points, ends and a guard grid."""
    cpa = np.asarray(cp)
    ts = np.concatenate([_GUARD_T, _distance_critical(distance_form(cp), cp[0] - center)])
    u = 1.0 - ts
    basis = np.stack(
        [u**5, 5.0 * u**4 * ts, 10.0 * u**3 * ts**2, 10.0 * u**2 * ts**3, 5.0 * u * ts**4, ts**5],
        axis=1,
    )
    d = np.abs(basis @ cpa - center)
    i = int(np.argmin(d))
    return float(d[i]), float(ts[i])


def _distances(
    st: _State, p0: complex, circles: Sequence[tuple[complex, float]]
) -> list[tuple[float, float, float]]:
    """Clearance slots for one leg: ``(|r - c|**2 - ((1 + m) rho)**2) / rho**2`` and its
    gradient in ``x`` at the smallest critical values per circle (:data:`DISTANCE_SLOTS`
    each, increasing; envelope theorem)."""
    (g00, _), (g10, g11), (_, g21) = st.dw
    return _distance_rows(p0, *st.w, g00, g10, g11, g21, circles)


def _distance_rows(
    p0: complex,
    w0: complex,
    w1: complex,
    w2: complex,
    g00: complex,
    g10: complex,
    g11: complex,
    g21: complex,
    circles: Sequence[tuple[complex, float]],
) -> list[tuple[float, float, float]]:
    """:func:`_distances` from a leg's start, preimage and nonzero preimage derivatives
    (as :func:`_peak_rows`: the zero derivatives enter as ``0j`` terms)."""
    if not circles:
        return []
    cp = _control_points(p0, w0, w1, w2)
    c0, c1, c2, c3, c4, c5 = cp
    dcp = []
    for dw0, dw1, dw2 in ((g00, g10, 0j), (0j, g11, g21)):
        d1 = 0j + (2.0 * w0 * dw0) / 5.0
        d2 = d1 + (dw0 * w1 + w0 * dw1) / 5.0
        d3 = d2 + ((4.0 * w1 * dw1 + dw0 * w2 + w0 * dw2) / 3.0) / 5.0
        d4 = d3 + (dw1 * w2 + w1 * dw2) / 5.0
        dcp.append((d1, d2, d3, d4, d4 + (2.0 * w2 * dw2) / 5.0))
    (x1, x2, x3, x4, x5), (y1, y2, y3, y4, y5) = dcp
    out = []
    form = distance_form(cp)
    for center, rho in circles:
        rho2 = rho * rho
        # The ends are the poses, fixed: the margin applies where the speeds can move the
        # curve, and never asks for more than a pose's own distance.
        bound = min((1.0 + CLEARANCE_MARGIN) * rho, abs(c0 - center), abs(c5 - center)) ** 2
        rows = []
        for k, t in enumerate((0.0, 1.0, *_distance_critical(form, c0 - center))):
            b0, b1, b2, b3, b4, b5 = _BERNSTEIN_ENDS[k] if k < 2 else _bernstein5(t)
            # The sums as ``sum`` forms them (from the integer 0), over the dcp's leading 0j.
            diff = (0j + b0 * c0 + b1 * c1 + b2 * c2 + b3 * c3 + b4 * c4 + b5 * c5) - center
            cd = diff.conjugate()
            rows.append(
                (
                    (diff.real * diff.real + diff.imag * diff.imag - bound) / rho2,
                    2.0
                    * (cd * (0j + b0 * 0j + b1 * x1 + b2 * x2 + b3 * x3 + b4 * x4 + b5 * x5)).real
                    / rho2,
                    2.0
                    * (cd * (0j + b0 * 0j + b1 * y1 + b2 * y2 + b3 * y3 + b4 * y4 + b5 * y5)).real
                    / rho2,
                )
            )
        rows.sort(key=_first)
        rows = rows[:DISTANCE_SLOTS]
        out.extend(rows + [rows[-1]] * (DISTANCE_SLOTS - len(rows)))
    return out


def _first(row: tuple[float, ...]) -> float:
    return row[0]


# ---------------------------------------------------------------------------------------
# the same quantities for many legs at once (the NLP's evaluations)

#: Index pairs of the power coefficients ``f_1 .. f_5`` of ``r(t)`` from the Bernstein
#: control points: ``f = _B2P_MATRIX @ cp`` (the rows of :data:`_B2P` from ``j = 1``).
_B2P_MATRIX = np.array([[(_B2P[j][k] if k <= j else 0.0) for k in range(6)] for j in range(1, 6)])


@functools.lru_cache(maxsize=16)
def _bernstein_matrix(degree: int) -> np.ndarray:
    """:func:`planner.curves.ph.bernstein_weights` as a lower-triangular matrix
    (read-only): Bernstein coefficients ``= power coefficients @ M.T``."""
    m = np.zeros((degree + 1, degree + 1))
    for k, row in enumerate(ph.bernstein_weights(degree)):
        m[k, : k + 1] = row
    m.flags.writeable = False
    return m


def batch_unit_roots(
    coefficients: np.ndarray, relative: bool, scalar: Any
) -> tuple[np.ndarray, np.ndarray]:
    """Real roots in ``[0, 1]`` of many polynomials of one degree (ascending coefficients,
    rows), as the eigenvalues of a stack of companion matrices.

    Returns ``(roots, valid)`` of shape ``(P, degree)``.  Rows whose leading coefficient
    vanishes (exactly, or relative to the row's largest when ``relative``, the rules of
    :func:`planner.curves.ph.curvature_critical_parameters` and :func:`unit_roots`) or
    that are not finite go through ``scalar`` (the one-polynomial routine); the others
    share one LAPACK call.  Rows the Bernstein sign test proves root-free get no roots, as
    one at a time, but the test here is a matrix product, which may round differently
    from the scalar sums (BLAS's order of summation; an error of a few ulps of the
    coefficients), so a row whose Bernstein coefficient lies within that of the test's
    threshold may be proven here and not one at a time, or the reverse.  Either way is
    sound: the threshold is far above any such error, so a proven row has no root in
    ``[0, 1]``, and an unproven one has its roots found by the eigenvalues.
    """
    c = coefficients
    count, degree = c.shape[0], c.shape[1] - 1
    roots = np.zeros((count, degree))
    valid = np.zeros((count, degree), dtype=bool)
    lead = c[:, -1]
    scale = np.max(np.abs(c), axis=1)
    full = np.isfinite(scale) & (np.abs(lead) > (1e-14 * scale if relative else 0.0))
    # Rows proven root-free on [0, 1] (planner.curves.ph._no_unit_roots, vectorised: the
    # same test and margin, rounded as a matrix product) have no roots to find, on either
    # path.
    bern = c @ _bernstein_matrix(degree).T
    bar = ph.BERNSTEIN_EXCLUSION_RTOL * np.sum(np.abs(c), axis=1)[:, None]
    with np.errstate(invalid="ignore"):
        free = np.isfinite(bar[:, 0]) & (bar[:, 0] > 0.0)
        free &= np.all(bern > bar, axis=1) | np.all(bern < -bar, axis=1)
    full &= ~free
    rows = np.flatnonzero(full)
    if rows.size:
        companion = np.zeros((rows.size, degree, degree))
        companion[:, 1:, :-1] = np.eye(degree - 1)
        companion[:, 0, :] = -c[rows, -2::-1] / lead[rows, None]
        ev = np.linalg.eigvals(companion)
        tol = ROOT_EDGE_TOL if relative else 1e-9
        ok = np.abs(ev.imag) <= (ROOT_IMAG_TOL if relative else ph.ROOT_IMAG_TOL)
        re = ev.real
        ok &= (re >= -tol) & (re <= 1.0 + tol) if relative else (re > -tol) & (re < 1.0 + tol)
        roots[rows] = np.clip(re, 0.0, 1.0)
        valid[rows] = ok
    for r in np.flatnonzero(~(full | free)):
        found = np.asarray(scalar(c[r]), dtype=float)
        roots[r, : found.size] = found
        valid[r, : found.size] = True
    return roots, valid


class _Batch:
    """Several legs (each on its branch) evaluated together at arrays of log speeds: the
    vectorised counterpart of :meth:`_Leg.state`, :func:`_peaks` and :func:`_distances`
    (same formulas, same slot rules; agreement is tested)."""

    def __init__(self, legs: Sequence[_Leg]) -> None:
        self.p0 = np.array([leg.p0 for leg in legs], dtype=complex)
        self.dp = np.array([leg.dp for leg in legs], dtype=complex)
        self.scale = np.array([leg.scale for leg in legs])
        self.u0 = np.array([leg.u0 for leg in legs], dtype=complex)
        self.u2 = np.array([leg.u2 for leg in legs], dtype=complex)
        self.e0 = np.array([leg.e0 for leg in legs], dtype=complex)
        self.e1 = np.array([leg.e1 for leg in legs], dtype=complex)
        self.ref_conj = np.conjugate(np.array([leg.ref for leg in legs], dtype=complex))

    def state(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Preimages, their x-derivatives, lengths, end curvatures and their gradients for
        log speeds ``x`` ``(m, 2)`` (see :meth:`_Leg.state`)."""
        a = self.scale * np.exp(x[:, 0])
        b = self.scale * np.exp(x[:, 1])
        w0 = np.sqrt(a) * self.u0
        w2 = np.sqrt(b) * self.u2
        root = np.sqrt(120.0 * self.dp - 15.0 * (a * self.e0 + b * self.e1) + 10.0 * w0 * w2)
        rel = root * self.ref_conj
        root = np.where((rel.real < 0.0) | ((rel.real == 0.0) & (rel.imag < 0.0)), -root, root)
        w1 = -0.75 * (w0 + w2) + 0.25 * root
        p = 5.0 * w0 * w2
        with np.errstate(divide="ignore", invalid="ignore"):
            safe = np.where(root != 0.0, root, 1.0)
            g10 = np.where(
                root != 0.0, -0.375 * w0 + (-15.0 * a * self.e0 + p) / (8.0 * safe), math.inf
            )
            g11 = np.where(
                root != 0.0, -0.375 * w2 + (-15.0 * b * self.e1 + p) / (8.0 * safe), math.inf
            )
        c0, c1, c2 = np.conjugate(w0), np.conjugate(w1), np.conjugate(w2)
        length = (
            a
            + (w0 * c1).real
            + (2.0 * (w1.real**2 + w1.imag**2) + (w0 * c2).real) / 3.0
            + (w1 * c2).real
            + b
        ) / 5.0
        a0 = 2.0 * c0 + c1 + c2 / 3.0
        a1 = c0 + 4.0 * c1 / 3.0 + c2
        a2 = c0 / 3.0 + c1 + 2.0 * c2
        length_grad = np.stack(
            [(a0 * 0.5 * w0 + a1 * g10).real / 5.0, (a1 * g11 + a2 * 0.5 * w2).real / 5.0], axis=1
        )
        k0 = 4.0 * (c0 * w1).imag / (a * a)
        k0_grad = np.stack(
            [-1.5 * k0 + 4.0 * (c0 * g10).imag / (a * a), 4.0 * (c0 * g11).imag / (a * a)], axis=1
        )
        k1 = -4.0 * (c2 * w1).imag / (b * b)
        k1_grad = np.stack(
            [-4.0 * (c2 * g10).imag / (b * b), -1.5 * k1 - 4.0 * (c2 * g11).imag / (b * b)], axis=1
        )
        return {
            "w0": w0,
            "w1": w1,
            "w2": w2,
            "g10": g10,
            "g11": g11,
            "length": length,
            "length_grad": length_grad,
            "k0": k0,
            "k0_grad": k0_grad,
            "k1": k1,
            "k1_grad": k1_grad,
        }


def _batch_peaks(st: dict[str, np.ndarray], kappa_max: float) -> np.ndarray:
    """:func:`_peaks` for every leg of a batch state: ``(m, PEAK_SLOTS, 3)``."""
    w0, w1, w2 = st["w0"], st["w1"], st["w2"]
    m = w0.size
    # Ascending coefficients of q' sigma - 2 q sigma' (ph.curvature_critical_parameters).
    pa, pb, pc_ = w0, 2.0 * (w1 - w0), w0 - 2.0 * w1 + w2
    ac, bc = np.conjugate(pa), np.conjugate(pb)
    q0, q1, q2 = (ac * pb).imag, 2.0 * (ac * pc_).imag, (bc * pc_).imag
    s0 = pa.real**2 + pa.imag**2
    s1 = 2.0 * (ac * pb).real
    s2 = pb.real**2 + pb.imag**2 + 2.0 * (ac * pc_).real
    s3 = 2.0 * (bc * pc_).real
    s4 = pc_.real**2 + pc_.imag**2
    coefficients = np.stack(
        ph.curvature_critical_coefficients((q0, q1, q2), (s0, s1, s2, s3, s4)), axis=1
    )
    roots, valid = batch_unit_roots(coefficients, False, ph.unit_interval_roots)
    t = np.concatenate([np.zeros((m, 1)), np.ones((m, 1)), roots], axis=1)
    valid = np.concatenate([np.ones((m, 2), dtype=bool), valid], axis=1)
    u = 1.0 - t
    b0, b1, b2 = u * u, 2.0 * u * t, t * t
    e0, e1, e2 = -2.0 * u, 2.0 * (u - t), 2.0 * t
    W0, W1, W2 = w0[:, None], w1[:, None], w2[:, None]
    w = b0 * W0 + b1 * W1 + b2 * W2
    dw = e0 * W0 + e1 * W1 + e2 * W2
    sigma = w.real * w.real + w.imag * w.imag
    cw, cdw = np.conjugate(w), np.conjugate(dw)
    g10, g11 = st["g10"][:, None], st["g11"][:, None]
    h0, h2 = 0.5 * W0, 0.5 * W2
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        s2_ = sigma * sigma
        kappa = 2.0 * (cw * dw).imag / s2_
        sign = np.copysign(1.0, kappa) / (kappa_max * s2_)
        grads = []
        for wx, dwx in (
            (b0 * h0 + b1 * g10, e0 * h0 + e1 * g10),
            (b1 * g11 + b2 * h2, e1 * g11 + e2 * h2),
        ):
            dk = 2.0 * ((cw * dwx).imag - (cdw * wx).imag) - 4.0 * kappa * sigma * (cw * wx).real
            grads.append(sign * dk)
        ratio = np.abs(kappa) / kappa_max
    rows = np.stack([ratio, grads[0], grads[1]], axis=2)
    bad = (sigma == 0.0) | ~np.all(np.isfinite(rows), axis=2)
    rows[bad] = (_STOP_RATIO, 0.0, 0.0)
    # Decreasing ratio, ties in candidate order (a stable sort, as :func:`_peaks`); missing
    # candidates last, then replaced by the smallest present one.
    key = np.where(valid, -rows[:, :, 0], math.inf)
    order = np.argsort(key, axis=1, kind="stable")
    rows = np.take_along_axis(rows, order[:, :, None], axis=1)
    count = valid.sum(axis=1)
    slot = np.minimum(np.arange(PEAK_SLOTS)[None, :], count[:, None] - 1)
    return np.take_along_axis(rows, slot[:, :, None], axis=1)


def _batch_distances(
    st: dict[str, np.ndarray],
    p0: np.ndarray,
    pair_leg: np.ndarray,
    centers: np.ndarray,
    rhos: np.ndarray,
) -> np.ndarray:
    """:func:`_distances` for the (leg, circle) pairs ``pair_leg``, ``centers``, ``rhos``:
    ``(P, DISTANCE_SLOTS, 3)``."""
    w0, w1, w2 = st["w0"][pair_leg], st["w1"][pair_leg], st["w2"][pair_leg]
    g10, g11 = st["g10"][pair_leg], st["g11"][pair_leg]
    P = pair_leg.size
    h = np.stack([w0 * w0, w0 * w1, (2.0 * w1 * w1 + w0 * w2) / 3.0, w1 * w2, w2 * w2], axis=1)
    cp = np.concatenate(
        [p0[pair_leg, None], p0[pair_leg, None] + np.cumsum(h / 5.0, axis=1)], axis=1
    )
    zero = np.zeros(P, dtype=complex)
    dcp = []
    for dw0, dw1, dw2 in ((0.5 * w0, g10, zero), (zero, g11, 0.5 * w2)):
        dh = np.stack(
            [
                2.0 * w0 * dw0,
                dw0 * w1 + w0 * dw1,
                (4.0 * w1 * dw1 + dw0 * w2 + w0 * dw2) / 3.0,
                dw1 * w2 + w1 * dw2,
                2.0 * w2 * dw2,
            ],
            axis=1,
        )
        dcp.append(np.concatenate([zero[:, None], np.cumsum(dh / 5.0, axis=1)], axis=1))
    # Re(conj(r - c) r') in power form (degree 9), as :func:`distance_form` and
    # :func:`_distance_critical`.
    f = cp @ _B2P_MATRIX.T
    df = f * np.arange(1.0, 6.0)
    poly = np.zeros((P, 10))
    cf = np.conjugate(f)
    for i in range(5):
        poly[:, i + 1 : i + 6] += (cf[:, i, None] * df).real
    poly[:, :5] += (np.conjugate(cp[:, 0] - centers)[:, None] * df).real
    roots, valid = batch_unit_roots(poly, True, unit_roots)
    t = np.concatenate([np.zeros((P, 1)), np.ones((P, 1)), roots], axis=1)
    valid = np.concatenate([np.ones((P, 2), dtype=bool), valid], axis=1)
    u = 1.0 - t
    bern = np.stack(
        [u**5, 5.0 * u**4 * t, 10.0 * u**3 * t**2, 10.0 * u**2 * t**3, 5.0 * u * t**4, t**5],
        axis=2,
    )
    diff = np.einsum("pkj,pj->pk", bern, cp) - centers[:, None]
    cd = np.conjugate(diff)
    rho2 = (rhos * rhos)[:, None]
    bound = (
        np.minimum(
            (1.0 + CLEARANCE_MARGIN) * rhos,
            np.minimum(np.abs(cp[:, 0] - centers), np.abs(cp[:, 5] - centers)),
        )
        ** 2
    )[:, None]
    rows = np.stack(
        [
            (diff.real * diff.real + diff.imag * diff.imag - bound) / rho2,
            2.0 * (cd * np.einsum("pkj,pj->pk", bern, dcp[0])).real / rho2,
            2.0 * (cd * np.einsum("pkj,pj->pk", bern, dcp[1])).real / rho2,
        ],
        axis=2,
    )
    key = np.where(valid, rows[:, :, 0], math.inf)
    order = np.argsort(key, axis=1, kind="stable")
    rows = np.take_along_axis(rows, order[:, :, None], axis=1)
    count = valid.sum(axis=1)
    slot = np.minimum(np.arange(DISTANCE_SLOTS)[None, :], count[:, None] - 1)
    return np.take_along_axis(rows, slot[:, :, None], axis=1)


# ---------------------------------------------------------------------------------------
# the chain problem


class _Problem:
    """Speeds of a chain as one NLP in the log speeds of its free legs.

    Parameters
    ----------
    legs : list of _Leg
    x : ndarray (n, 2)
        Current log speeds of every leg (fixed legs keep theirs).
    free : list of int
        Legs whose speeds vary.
    continuity : bool
        Impose ``kappa_end(i) = kappa_start(i + 1)`` at every joint touching a free leg.
    circles : list of list of (complex, float)
        Per leg, the inflated circles it must clear.
    target : float or None
        If given, the total length must equal it (and the objective is the distance to
        ``x``, the least change); else the objective is the total length.
    elastic : bool
        Relax every inequality by a slack ``z >= 0`` penalised by :data:`ELASTIC_PENALTY`.
    reach : float or None
        Without a target: instead of the total length, minimise the squared shortfall of
        the total from ``reach`` (above or below the length at ``x``, on that side; zero
        once passed), the search for how near a stretch can get (:func:`_reach`).
    """

    def __init__(
        self,
        legs: list[_Leg],
        x: np.ndarray,
        free: list[int],
        kappa_max: float,
        continuity: bool,
        circles: list[list[tuple[complex, float]]],
        target: float | None = None,
        elastic: bool = False,
        reach: float | None = None,
        patient: bool = False,
    ) -> None:
        self.legs = legs
        self.reach = reach
        self.patient = patient
        self.x_ref = np.array(x, dtype=float)
        self.free = list(free)
        self.kappa_max = kappa_max
        self.circles = circles
        self.target = target
        self.elastic = elastic
        n = len(legs)
        self.joints = (
            [j for j in range(n - 1) if j in self.free or j + 1 in self.free] if continuity else []
        )
        fixed = [i for i in range(n) if i not in self.free]
        self.fixed_states = {i: legs[i].state(*self.x_ref[i]) for i in fixed}
        # Fixed legs enter only through their lengths and end curvatures (constants).
        self.fixed_length = 0.0
        self.k0_all = np.zeros(n)
        self.k1_all = np.zeros(n)
        if fixed:
            st = _Batch([legs[i] for i in fixed]).state(self.x_ref[fixed])
            self.fixed_length = float(np.sum(st["length"]))
            self.k0_all[fixed] = st["k0"]
            self.k1_all[fixed] = st["k1"]
        self.batch = _Batch([legs[i] for i in self.free])
        # The inequality rows in their order: per free leg its PEAK_SLOTS curvature slots,
        # then DISTANCE_SLOTS per circle; ``row_source`` indexes the concatenation of the
        # curvature block and the distance block, ``row_col`` is each row's first column.
        pair_leg, centers, rhos, source, cols = [], [], [], [], []
        for k, i in enumerate(self.free):
            source.extend(range(PEAK_SLOTS * k, PEAK_SLOTS * (k + 1)))
            cols.extend([2 * k] * PEAK_SLOTS)
            for center, rho in circles[i]:
                start = PEAK_SLOTS * len(self.free) + DISTANCE_SLOTS * len(pair_leg)
                source.extend(range(start, start + DISTANCE_SLOTS))
                cols.extend([2 * k] * DISTANCE_SLOTS)
                pair_leg.append(k)
                centers.append(center)
                rhos.append(rho)
        self.pair_leg = np.array(pair_leg, dtype=int)
        self.pair_center = np.array(centers, dtype=complex)
        self.pair_rho = np.array(rhos, dtype=float)
        self.row_source = np.array(source, dtype=int)
        self.row_col = np.array(cols, dtype=int)
        self.free_index = np.array(self.free, dtype=int)
        # Continuity rows: joint j couples kappa_end(j) and kappa_start(j + 1).
        position = {leg: k for k, leg in enumerate(self.free)}
        self.joint_index = np.array(self.joints, dtype=int)
        self.joint_left = [(r, position[j]) for r, j in enumerate(self.joints) if j in position]
        self.joint_right = [
            (r, position[j + 1]) for r, j in enumerate(self.joints) if j + 1 in position
        ]
        self.length_scale = sum(leg.chord for leg in legs)
        self._reach_from = _total(legs, self.x_ref) if reach is not None else 0.0
        # Poses on a circle with the heading along it: the distance is stationary there to
        # second order, its rows carry no gradient, and what keeps the leg out is its end
        # curvature toward the centre, at most 1 / rho (osculating circle inside the
        # obstacle's): one more row each, (col, end, sign toward the centre, rho).
        self.contacts = [
            (2 * k, end, side, rho)
            for k, i in enumerate(self.free)
            for center, rho in circles[i]
            for end, side in _contact_sides(legs[i], center, rho)
        ]
        self.nx = 2 * len(self.free)
        # What the leg-by-leg evaluation reads of the fixed legs (constants): their lengths
        # in the order the total adds them, their end curvatures, and per joint the
        # position among the free legs of its left and right leg (None: fixed).
        self._fixed_lengths = [st.length for st in self.fixed_states.values()]
        self._fixed_ends = {i: (st.k0, st.k1) for i, st in self.fixed_states.items()}
        self._joint_terms = [(j, position.get(j), position.get(j + 1)) for j in self.joints]
        self._free_ref = self.x_ref[self.free].reshape(-1)
        self._key: bytes | None = None
        # The slack-free evaluations by packed clipped point (:meth:`_evaluate_legwise`);
        # one problem's, shared with its elastic copy (``copy.copy`` keeps the dict).
        self._cores: dict[bytes, tuple[Any, ...]] = {}

    # -- packing ------------------------------------------------------------------------

    def pack(self, x: np.ndarray, z: float = 0.0) -> np.ndarray:
        y = np.asarray(x, dtype=float)[self.free].reshape(-1)
        return np.append(y, z) if self.elastic else y

    def unpack(self, y: np.ndarray) -> np.ndarray:
        x = self.x_ref.copy()
        x[self.free] = np.clip(y[: self.nx].reshape(-1, 2), _LOG_MIN, _LOG_MAX)
        return x

    def bounds(self) -> list[tuple[float, float | None]]:
        b: list[tuple[float, float | None]] = [(_LOG_MIN, _LOG_MAX)] * self.nx
        return b + [(0.0, None)] if self.elastic else b

    # -- evaluation ---------------------------------------------------------------------

    def _evaluate(self, y: np.ndarray) -> None:
        key = np.asarray(y, dtype=float).tobytes()
        if key == self._key:
            return
        if self.row_source.size < BATCH_MIN_ROWS:
            self._evaluate_legwise(y, key)
        else:
            self._evaluate_batch(y, key)

    def _evaluate_batch(self, y: np.ndarray, key: bytes) -> None:
        """Every free leg at once (:class:`_Batch`, :func:`_batch_peaks`,
        :func:`_batch_distances`)."""
        x = self.unpack(y)
        nf = len(self.free)
        nv = self.nx + (1 if self.elastic else 0)
        st = self.batch.state(x[self.free_index]) if nf else None
        free_length = float(np.sum(st["length"])) if nf else 0.0
        # objective
        g = np.zeros(nv)
        if self.target is None:
            total = self.fixed_length + free_length
            grad = st["length_grad"].reshape(-1) if nf else np.zeros(0)
            self.f, g[: self.nx] = self._length_objective(total, grad)
        else:
            dx = (x - self.x_ref)[self.free_index].reshape(-1)
            self.f = float(dx @ dx)
            g[: self.nx] = 2.0 * dx
        if self.elastic:
            self.f += ELASTIC_PENALTY * float(y[-1])
            g[-1] = ELASTIC_PENALTY
        self.g = g
        # equalities: continuity, then the length
        n_eq = len(self.joints) + (1 if self.target is not None else 0)
        eq = np.zeros(n_eq)
        eq_jac = np.zeros((n_eq, nv))
        if self.joints:
            k0, k1 = self.k0_all.copy(), self.k1_all.copy()
            if nf:
                k0[self.free_index] = st["k0"]
                k1[self.free_index] = st["k1"]
            j = self.joint_index
            eq[: j.size] = (k1[j] - k0[j + 1]) / self.kappa_max
            for r, k in self.joint_left:
                eq_jac[r, 2 * k : 2 * k + 2] = st["k1_grad"][k] / self.kappa_max
            for r, k in self.joint_right:
                eq_jac[r, 2 * k : 2 * k + 2] = -st["k0_grad"][k] / self.kappa_max
        if self.target is not None:
            eq[-1] = (self.fixed_length + free_length) / self.target - 1.0
            if nf:
                eq_jac[-1, : self.nx] = st["length_grad"].reshape(-1) / self.target
        self.eq, self.eq_jac = eq, eq_jac
        # inequalities (>= 0): curvature peaks, clearance slots
        if nf:
            peaks = _batch_peaks(st, self.kappa_max).reshape(-1, 3)
            block = np.column_stack(
                [(1.0 - FLYABLE_MARGIN) - peaks[:, 0], -peaks[:, 1], -peaks[:, 2]]
            )
            if self.pair_leg.size:
                dist = _batch_distances(
                    st, self.batch.p0, self.pair_leg, self.pair_center, self.pair_rho
                ).reshape(-1, 3)
                block = np.concatenate([block, dist])
            rows = block[self.row_source]
        else:
            rows = np.zeros((0, 3))
        vals = rows[:, 0].copy()
        jac = np.zeros((vals.size, nv))
        index = np.arange(vals.size)
        jac[index, self.row_col] = rows[:, 1]
        jac[index, self.row_col + 1] = rows[:, 2]
        if self.contacts:
            ends = {0: (st["k0"], st["k0_grad"]), 1: (st["k1"], st["k1_grad"])}
            vals, jac = self._with_contacts(
                vals,
                jac,
                [(c, e, s, r, *(v[c // 2] for v in ends[e])) for c, e, s, r in self.contacts],
            )
        if self.elastic:
            vals = vals + y[-1]
            jac[:, -1] = 1.0
        self.ineq, self.ineq_jac = vals, jac
        self._key = key

    def _length_objective(self, total: float, grad: np.ndarray) -> tuple[float, np.ndarray]:
        """The objective and its gradient from the total length and its gradient: the
        length over the chords, or the squared relative shortfall from :attr:`reach` (a
        least-squares pull that stops at the reach, where a maximised length drives SLSQP's
        quasi-Newton steps far off into loops)."""
        if self.reach is None:
            return total / self.length_scale, grad / self.length_scale
        value, factor = self._reach_objective(total)
        return value, factor * grad

    def _reach_objective(self, total: float) -> tuple[float, float]:
        """The reach objective (see :meth:`_length_objective`) and the factor that turns
        the total's gradient into its gradient."""
        side = 1.0 if self.reach >= self._reach_from else -1.0
        short = max(0.0, side * (self.reach - total)) / self.reach
        return REACH_WEIGHT * short * short, -2.0 * REACH_WEIGHT * side * short / self.reach

    def _with_contacts(
        self, vals: np.ndarray, jac: np.ndarray, rows: list[tuple[Any, ...]]
    ) -> tuple[np.ndarray, np.ndarray]:
        """``vals``, ``jac`` with the contact rows ``(1 - m) / rho - side kappa_end >= 0``
        (over ``kappa_max``) appended, from ``(col, end, side, rho, kappa, gradient)``."""
        extra = np.zeros((len(rows), jac.shape[1]))
        values = np.empty(len(rows))
        for r, (c, _, side, rho, kappa, grad) in enumerate(rows):
            values[r] = ((1.0 - FLYABLE_MARGIN) / rho - side * kappa) / self.kappa_max
            extra[r, c : c + 2] = -side * np.asarray(grad) / self.kappa_max
        return np.concatenate([vals, values]), np.concatenate([jac, extra])

    def _evaluate_legwise(self, y: np.ndarray, key: bytes) -> None:
        """One leg at a time in Python complex arithmetic: faster than the numpy batch
        below :data:`BATCH_MIN_ROWS` constraint rows (numpy's per-call overhead).

        Plain Python numbers throughout (:meth:`_Leg.terms`, :func:`_peak_rows`,
        :func:`_distance_rows`), every array built once at the end; each value is the
        same expression in the same order as the one-leg functions (:meth:`_Leg.state`,
        :func:`_peaks`, :func:`_distances`, :meth:`_length_objective`), hence the same
        bits.

        Everything but the slack depends on the clipped log speeds alone, and the slack
        enters by one addition (the inequalities, the objective) or a constant column:
        the slack-free part is kept per point (:meth:`_core`) and shared with the elastic
        copy :func:`_solve` makes, which starts where the plain run ended and whose result
        the plain problem scores and polishes again, so those points are computed once.
        """
        flat = np.asarray(y, dtype=float).tolist()
        nx = self.nx
        # The log speeds as :meth:`unpack` clips them.
        xs = [min(max(v, _LOG_MIN), _LOG_MAX) for v in flat[:nx]]
        # Bytes, not the floats: a -0.0 and a 0.0 give zero gradients of different signs.
        point = struct.pack(f"{nx}d", *xs)
        core = self._cores.get(point)
        if core is None:
            core = self._core(xs)
            self._cores[point] = core
        f, g, eq, eq_jac, ineq, ineq_jac = core
        if self.elastic:
            slack = flat[-1]
            f += ELASTIC_PENALTY * slack
            wide = np.empty(nx + 1)
            wide[:nx] = g
            wide[nx] = ELASTIC_PENALTY
            g = wide
            wide = np.zeros((eq_jac.shape[0], nx + 1))
            wide[:, :nx] = eq_jac
            eq_jac = wide
            ineq = ineq + slack
            wide = np.empty((ineq_jac.shape[0], nx + 1))
            wide[:, :nx] = ineq_jac
            wide[:, nx] = 1.0
            ineq_jac = wide
        self.f = f
        self.g = g
        self.eq = eq
        self.eq_jac = eq_jac
        self.ineq = ineq
        self.ineq_jac = ineq_jac
        self._key = key

    def _core(
        self, xs: list[float]
    ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(f, g, eq, eq_jac, ineq, ineq_jac)`` at the clipped log speeds ``xs`` without
        the elastic slack (its column and terms are :meth:`_evaluate_legwise`'s)."""
        nx = self.nx
        kappa_max = self.kappa_max
        terms = [self.legs[i].terms(xs[2 * k], xs[2 * k + 1]) for k, i in enumerate(self.free)]
        # objective
        g = [0.0] * nx
        total = sum(self._fixed_lengths + [t[5] for t in terms])
        if self.target is None:
            for k, t in enumerate(terms):
                g[2 * k], g[2 * k + 1] = t[6], t[7]
            if self.reach is None:
                f = total / self.length_scale
                for c in range(nx):
                    g[c] = g[c] / self.length_scale
            else:
                f, factor = self._reach_objective(total)
                for c in range(nx):
                    g[c] = factor * g[c]
        else:
            dx = np.array(xs) - self._free_ref
            f = float(dx @ dx)
            for c, v in enumerate(dx.tolist()):
                g[c] = 2.0 * v
        # equalities: continuity, then the length
        eq, eq_jac = [], []
        ends = self._fixed_ends
        for j, left, right in self._joint_terms:
            row = [0.0] * nx
            if left is None:
                k1 = ends[j][1]
            else:
                t = terms[left]
                k1 = t[11]
                row[2 * left] = t[12] / kappa_max
                row[2 * left + 1] = t[13] / kappa_max
            if right is None:
                k0 = ends[j + 1][0]
            else:
                t = terms[right]
                k0 = t[8]
                row[2 * right] = -t[9] / kappa_max
                row[2 * right + 1] = -t[10] / kappa_max
            eq.append((k1 - k0) / kappa_max)
            eq_jac.append(row)
        if self.target is not None:
            row = [0.0] * nx
            for k, t in enumerate(terms):
                row[2 * k] = t[6] / self.target
                row[2 * k + 1] = t[7] / self.target
            eq.append(total / self.target - 1.0)
            eq_jac.append(row)
        # inequalities (>= 0): curvature peaks, clearance slots, contacts
        bound = 1.0 - FLYABLE_MARGIN
        vals: list[float] = []
        jac: list[float] = []
        pad = [0.0] * (nx - 2)
        for k, (i, t) in enumerate(zip(self.free, terms, strict=True)):
            w0, w1, w2, g10, g11 = t[:5]
            g00, g21 = 0.5 * w0, 0.5 * w2
            before, after = [0.0] * (2 * k), pad[: len(pad) - 2 * k]
            for r, d0, d1 in _peak_rows(w0, w1, w2, g00, g10, g11, g21, kappa_max):
                vals.append(bound - r)
                jac += before
                jac += (-d0, -d1)
                jac += after
            for v, d0, d1 in _distance_rows(
                self.legs[i].p0, w0, w1, w2, g00, g10, g11, g21, self.circles[i]
            ):
                vals.append(v)
                jac += before
                jac += (d0, d1)
                jac += after
        for c, e, side, rho in self.contacts:
            t = terms[c // 2]
            kappa, d0, d1 = t[8:11] if e == 0 else t[11:14]
            vals.append(((1.0 - FLYABLE_MARGIN) / rho - side * kappa) / kappa_max)
            jac += [0.0] * c
            jac += (-side * d0 / kappa_max, -side * d1 / kappa_max)
            jac += pad[: len(pad) - c]
        return (
            f,
            np.array(g),
            np.array(eq),
            np.array(eq_jac).reshape(len(eq), nx),
            np.array(vals, dtype=float),
            np.array(jac, dtype=float).reshape(len(vals), nx),
        )

    def fun(self, y: np.ndarray) -> float:
        self._evaluate(y)
        return self.f

    def jac(self, y: np.ndarray) -> np.ndarray:
        self._evaluate(y)
        return self.g

    def constraints(self) -> list[dict[str, Any]]:
        out = []
        if self.joints or self.target is not None:
            out.append(
                {
                    "type": "eq",
                    "fun": lambda y: (self._evaluate(y), self.eq)[1],
                    "jac": lambda y: (self._evaluate(y), self.eq_jac)[1],
                }
            )
        if self.free:
            out.append(
                {
                    "type": "ineq",
                    "fun": lambda y: (self._evaluate(y), self.ineq)[1],
                    "jac": lambda y: (self._evaluate(y), self.ineq_jac)[1],
                }
            )
        return out

    def violation(self, y: np.ndarray) -> float:
        """Largest inequality violation (>= 0) at ``y`` without the slack."""
        self._evaluate(y)
        v = self.ineq - (y[-1] if self.elastic else 0.0)
        return float(max(0.0, -v.min())) if v.size else 0.0


@dataclass(frozen=True)
class _Solved:
    x: np.ndarray
    iterations: int
    slack: float
    message: str


#: SciPy's texts for the SLSQP kernel's exit modes (``scipy.optimize.minimize``'s
#: ``message``), so that a direct run reports what ``minimize`` would.
_SLSQP_EXITS = {
    0: "Optimization terminated successfully",
    2: "More equality constraints than independent variables",
    3: "More than 3*n iterations in LSQ subproblem",
    4: "Inequality constraints incompatible",
    5: "Singular matrix E in LSQ subproblem",
    6: "Singular matrix C in LSQ subproblem",
    7: "Rank-deficient equality constraint subproblem HFTI",
    8: "Positive directional derivative for linesearch",
    9: "Iteration limit reached",
}
_SLSQP_STOPPED = "`callback` raised `StopIteration`."


class _Stall:
    """The stop rule of an elastic run (:data:`ELASTIC_STALL_ITERATIONS`), fed once per iteration
    with the slack and the objective: an elastic run that neither lowers its slack nor its
    objective any more is stuck on an infeasible problem (the chapter's cases then crawl on
    to the iteration limit); what remains of the equalities the polish solves."""

    def __init__(self, patient: bool = False) -> None:
        self.history: list[tuple[float, float]] = []
        self.patient = patient

    def stalled(self, slack: float, objective: float) -> bool:
        self.history.append((slack, objective))
        # The short window while the run is still infeasible (unless patient: a warm
        # start), else the plain run's.
        short = slack > SLACK_TOL and not self.patient
        window = ELASTIC_STALL_ITERATIONS if short else STALL_ITERATIONS
        if len(self.history) <= window:
            return False
        z0, f0 = self.history[-1 - window]
        z1, f1 = self.history[-1]
        return z0 - z1 <= STALL_SLACK and f0 - f1 <= STALL_RTOL * abs(f0)


class _PlainStall:
    """The stop rule of a plain run (:data:`STALL_INFEASIBILITY`), fed once per iteration
    with the largest constraint violation: a run that stays far from feasible without
    getting nearer is stuck (its result would only be refused); a converging run is never
    stopped, since it comes near feasible again and again."""

    def __init__(self) -> None:
        self.history: list[float] = []

    def stalled(self, infeasibility: float) -> bool:
        self.history.append(infeasibility)
        if len(self.history) <= STALL_ITERATIONS:
            return False
        window = self.history[-1 - STALL_ITERATIONS :]
        low = min(window)
        return low > STALL_INFEASIBILITY and max(window) - low <= STALL_SPREAD * low


def _plain_infeasibility(problem: _Problem, y: np.ndarray) -> float:
    """The largest violation at ``y`` of any constraint of plain ``problem``."""
    problem._evaluate(y)
    v = float(max(0.0, -problem.ineq.min())) if problem.ineq.size else 0.0
    return max(v, float(np.max(np.abs(problem.eq)))) if problem.eq.size else v


def _slsqp(
    problem: _Problem, y0: np.ndarray, ftol: float = NLP_FTOL, maxiter: int = NLP_MAXITER
) -> tuple[np.ndarray, int, str]:
    """SLSQP from ``y0``; an elastic run stops early once it stalls
    (:data:`ELASTIC_STALL_ITERATIONS`),
    a plain one once it is stuck far from feasible (:data:`STALL_INFEASIBILITY`).

    SciPy's SLSQP kernel driven directly (:func:`planner.slsqp.kernel`), the
    problem's values and Jacobians written straight into its buffers: the set-up and the
    loop of ``scipy.optimize.minimize(method="SLSQP")`` with the problem's callables, whose
    per-call wrappers (ScalarFunction, constraint dicts, copies) cost as much as the
    evaluations of these small problems.  The same kernel, state and inputs at every call,
    hence bit for bit the same iterates, iteration count and exit (tested); with a SciPy
    whose kernel interface differs, ``minimize`` itself (:func:`_slsqp_minimize`).

    Returns
    -------
    (y, iterations, message)
        The final point (``y0`` if it is not finite), the iterations, SciPy's exit text.
    """
    kernel = slsqp.kernel()
    if kernel is None:
        return _slsqp_minimize(problem, y0, ftol, maxiter)
    bounds = problem.bounds()
    lower = np.array([b[0] for b in bounds], dtype=float)
    upper = np.array([math.inf if b[1] is None else b[1] for b in bounds], dtype=float)
    x = np.clip(np.asarray(y0, dtype=float).reshape(-1), lower, upper)
    n = x.size
    problem._evaluate(x)
    meq = problem.eq.size if (problem.joints or problem.target is not None) else 0
    mieq = problem.ineq.size if problem.free else 0
    m = meq + mieq
    ws = slsqp.Workspace.of(m, meq, n, lower, upper, ftol, maxiter)
    state, c, d = ws.state, ws.c, ws.d

    def values() -> float:
        problem._evaluate(x)
        if meq:
            d[:meq] = problem.eq
        if mieq:
            d[meq:m] = problem.ineq
        return float(problem.f)

    def gradients() -> np.ndarray:
        problem._evaluate(x)
        if meq:
            c[:meq] = problem.eq_jac
        if mieq:
            c[meq:m] = problem.ineq_jac
        return np.array(problem.g, dtype=np.float64)

    fx = values()
    g = gradients()
    stall = _Stall(problem.patient) if problem.elastic else None
    plain = None if problem.elastic or not (meq or mieq) else _PlainStall()
    stopped = False
    iteration = 0
    while True:
        kernel(state, fx, g, c, d, x, ws.mult, ws.xl, ws.xu, ws.buffer, ws.indices)
        mode = state["mode"]
        if mode == 1:
            fx = values()
        elif mode == -1:
            g = gradients()
        if state["iter"] > iteration:
            if stall is not None and stall.stalled(float(x[-1]), problem.fun(x)):
                stopped = True
                break
            if plain is not None and plain.stalled(_plain_infeasibility(problem, x)):
                stopped = True
                break
        if abs(mode) != 1:
            break
        iteration = state["iter"]
    message = _SLSQP_STOPPED if stopped else _SLSQP_EXITS.get(mode, f"SLSQP exit mode {mode}")
    y = x if np.all(np.isfinite(x)) else np.asarray(y0, dtype=float)
    return np.array(y, dtype=float), int(state["iter"]), message


def _slsqp_minimize(
    problem: _Problem, y0: np.ndarray, ftol: float = NLP_FTOL, maxiter: int = NLP_MAXITER
) -> tuple[np.ndarray, int, str]:
    """:func:`_slsqp` through ``scipy.optimize.minimize`` (the same iterates, slower)."""
    from scipy.optimize import minimize

    stall = _Stall()
    plain = _PlainStall()
    constrained = bool(problem.joints or problem.target is not None or problem.free)

    def callback(yk: np.ndarray) -> None:
        if problem.elastic:
            if stall.stalled(float(yk[-1]), problem.fun(yk)):
                raise StopIteration
        elif plain.stalled(_plain_infeasibility(problem, yk)):
            raise StopIteration

    res = minimize(
        problem.fun,
        y0,
        jac=problem.jac,
        method="SLSQP",
        bounds=problem.bounds(),
        constraints=problem.constraints(),
        options={"ftol": ftol, "maxiter": maxiter},
        callback=callback if problem.elastic or constrained else None,
    )
    y = res.x if np.all(np.isfinite(res.x)) else y0
    return np.asarray(y, dtype=float), int(res.nit), str(res.message)


def _polish(problem: _Problem, y: np.ndarray) -> np.ndarray:
    """Newton steps (least norm) on the equalities and on any inequality violated by more
    than half its margin (SLSQP's tolerance can leave one a hair outside)."""
    y = np.array(y, dtype=float)
    slack = float(y[-1]) if problem.elastic else 0.0
    for _ in range(POLISH_STEPS):
        problem._evaluate(y)
        ineq = problem.ineq - slack
        over = ineq < -0.5 * min(FLYABLE_MARGIN, CLEARANCE_MARGIN)
        if (problem.eq.size == 0 or np.max(np.abs(problem.eq)) <= POLISH_TOL) and not np.any(over):
            break
        a = np.concatenate(
            [problem.eq_jac[:, : problem.nx], problem.ineq_jac[over][:, : problem.nx]]
        )
        r = np.concatenate([problem.eq, ineq[over]])
        step = np.linalg.lstsq(a, -r, rcond=None)[0]
        y[: problem.nx] = np.clip(y[: problem.nx] + step, _LOG_MIN, _LOG_MAX)
    return y


def _infeasibility(problem: _Problem, y: np.ndarray) -> float:
    """Largest violation at ``y`` of any constraint of (non-elastic) ``problem``."""
    v = problem.violation(y)
    return max(v, float(np.max(np.abs(problem.eq)))) if problem.eq.size else v


def _solve(
    problem: _Problem, x0: np.ndarray, ftol: float = NLP_FTOL, start_tol: float = 0.0
) -> _Solved:
    """SLSQP from ``x0`` (elastic if ``x0`` violates an inequality or the plain run ends
    infeasible), each run followed by the Newton polish.  ``problem`` must not be elastic.
    A start violating an inequality by at most ``start_tol`` runs plain first.

    Of the start and the runs' results the least infeasible (then the best objective) is
    returned, so a run that fails (SLSQP can end on a failed line search far off) never
    makes things worse.
    """
    y_start = problem.pack(x0)
    tried = [y_start]
    iterations = 0
    message = ""
    y_from = y_start
    if problem.violation(y_start) <= start_tol:
        y, iterations, message = _slsqp(problem, y_start, ftol)
        y = _polish(problem, y)
        if _infeasibility(problem, y) <= SLACK_TOL:
            return _Solved(problem.unpack(y), iterations, 0.0, message)
        tried.append(y)
        y_from = y
    elastic = copy.copy(problem)
    elastic.elastic = True
    elastic._key = None
    y, it, message = _slsqp(
        elastic, elastic.pack(problem.unpack(y_from), problem.violation(y_from)), ftol
    )
    iterations += it
    tried.append(_polish(problem, y[:-1]))
    scored = [
        (max(0.0, _infeasibility(problem, y) - SLACK_TOL), problem.fun(y), k)
        for k, y in enumerate(tried)
    ]
    best = tried[min(scored)[2]]
    return _Solved(problem.unpack(best), iterations, min(scored)[0], message)


# ---------------------------------------------------------------------------------------
# building chains


def _gap(curves: Sequence[ph.PHQuintic]) -> float:
    gap = 0.0
    for a, b in zip(curves[:-1], curves[1:], strict=True):
        gap = max(gap, abs(float(a.curvature_at(1.0)[0]) - float(b.curvature_at(0.0)[0])))
    return gap


def _clearance(
    curves: Sequence[ph.PHQuintic], circles: Sequence[tuple[complex, float]]
) -> list[tuple[int, int, float]]:
    """``(leg, circle, min |r - c| - rho)`` for every pair whose clearance is negative."""
    return [(i, j, d) for i, c in enumerate(curves) for j, d in _curve_hits(c, circles)]


def _curve_hits(
    curve: ph.PHQuintic, circles: Sequence[tuple[complex, float]]
) -> list[tuple[int, float]]:
    """:func:`_clearance` of one curve: ``(circle, min |r - c| - rho)`` where negative."""
    out = []
    cp = (curve.control_points[:, 0] + 1j * curve.control_points[:, 1]).tolist()
    for j, (center, rho) in enumerate(circles):
        if _hull_gap(cp, center) >= rho:
            continue
        d, _ = _min_distance(cp, center)
        if d < _clear_radius(rho):
            out.append((j, d - rho))
    return out


class _Measures:
    """The exact checks of one stage's legs at given log speeds, each leg and point
    computed once: a stage ranks the same points several times (its starts, its
    candidates, the result it builds), and each check is a root-finding.

    Every method is the function it names applied to the legs ``idx`` (positions in
    ``legs``) at the rows of ``x``, with the same values: the memo only skips repeats.
    """

    def __init__(self, legs: Sequence[_Leg], circles: Sequence[tuple[complex, float]]) -> None:
        self.legs = legs
        self.circles = circles
        self._curves: dict[tuple[int, bytes], ph.PHQuintic] = {}
        self._peaks: dict[tuple[int, bytes], float] = {}
        self._hits: dict[tuple[int, bytes], list[tuple[int, float]]] = {}

    def curve(self, i: int, xi: np.ndarray) -> ph.PHQuintic:
        key = (i, np.asarray(xi, dtype=float).tobytes())
        c = self._curves.get(key)
        if c is None:
            c = self._curves[key] = self.legs[i].curve(xi)
        return c

    def peak(self, i: int, xi: np.ndarray) -> float:
        """:func:`_max_abs_curvature` of leg ``i`` at ``xi``."""
        key = (i, np.asarray(xi, dtype=float).tobytes())
        v = self._peaks.get(key)
        if v is None:
            v = self._peaks[key] = _max_abs_curvature(self.curve(i, xi))
        return v

    def curves(self, idx: Sequence[int], x: np.ndarray) -> list[ph.PHQuintic]:
        """:func:`_curves`."""
        return [self.curve(i, xi) for i, xi in zip(idx, x, strict=True)]

    def peaks(self, idx: Sequence[int], x: np.ndarray) -> list[float]:
        return [self.peak(i, xi) for i, xi in zip(idx, x, strict=True)]

    def clearance(self, idx: Sequence[int], x: np.ndarray) -> list[tuple[int, int, float]]:
        """:func:`_clearance` of :meth:`curves` (legs numbered by position in ``idx``)."""
        out = []
        for r, (i, xi) in enumerate(zip(idx, x, strict=True)):
            key = (i, np.asarray(xi, dtype=float).tobytes())
            hits = self._hits.get(key)
            if hits is None:
                hits = self._hits[key] = _curve_hits(self.curve(i, xi), self.circles)
            out.extend((r, j, d) for j, d in hits)
        return out

    def violation_parts(
        self, idx: Sequence[int], x: np.ndarray, kappa_max: float, continuity: bool
    ) -> tuple[float, list[float]]:
        """:func:`_violation_parts` with the stage's circles."""
        v = sum(max(0.0, p / kappa_max - 1.0) for p in self.peaks(idx, x))
        if continuity:
            gap = _gap(self.curves(idx, x))
            if gap > CONTINUITY_RTOL * kappa_max:
                v += gap / kappa_max
        return v, [-depth / self.circles[j][1] for _, j, depth in self.clearance(idx, x)]

    def violation(
        self, idx: Sequence[int], x: np.ndarray, kappa_max: float, continuity: bool
    ) -> float:
        """:func:`_violation` with the stage's circles."""
        v, deficits = self.violation_parts(idx, x, kappa_max, continuity)
        for d in deficits:
            v += d
        return v


@dataclass(frozen=True)
class LegHit:
    """A PH leg that cuts an obstacle's inflated safety circle (:func:`leg_hits`).

    Attributes
    ----------
    leg : int
        Index of the leg in the chain.
    obstacle_index : int
        Index of the obstacle in the sequence given.
    clearance : float
        ``min_t |r(t) - c| - (R + r)``, below ``-CONTACT_TOL * max(1, R + r)`` (exact, from
        the critical points).
    """

    leg: int
    obstacle_index: int
    clearance: float


def leg_hits(
    curves: Sequence[ph.PHQuintic], obstacles: Sequence[Any], safety_radius: float
) -> tuple[LegHit, ...]:
    """Every (leg, obstacle) pair whose inflated safety circle the leg cuts, exactly.

    The closed-form test the stages use: ``min_t |r(t) - c|`` over the critical points of
    ``|r(t) - c|**2`` (real roots of a degree-9 polynomial), the ends and a guard grid,
    against ``R + safety_radius``; a fraction of the cost of the sampled
    :func:`planner.safety.obstacle_conflicts`.  A contact within the verifier's rounding
    allowance (:data:`CONTACT_TOL` times ``max(1, R + r)``) is not a hit, as in ``verify``.

    Parameters
    ----------
    curves : sequence of PHQuintic
    obstacles : sequence of obstacles with ``.safety_circle``
    safety_radius : float
        >= 0.

    Returns
    -------
    tuple of LegHit
        Ordered by leg, then obstacle.
    """
    circles = _circles(obstacles, _check_radius(safety_radius))
    return tuple(LegHit(i, j, d) for i, j, d in _clearance(list(curves), circles))


def _max_abs_curvature(curve: ph.PHQuintic) -> float:
    """``max |kappa|`` over ``[0, 1]``: at the ends and the critical points of ``kappa``
    (the same exact characterisation as :attr:`PHQuintic.max_curvature`, without its
    guard grid, which costs ~10 times more); a stop (``w = 0``) is ``inf``."""
    w0, w1, w2 = curve.preimage
    best = 0.0
    for t in (0.0, 1.0, *ph.curvature_critical_parameters(w0, w1, w2)):
        u = 1.0 - t
        w = u * u * w0 + 2.0 * u * t * w1 + t * t * w2
        dw = -2.0 * u * w0 + 2.0 * (u - t) * w1 + 2.0 * t * w2
        sigma = w.real * w.real + w.imag * w.imag
        if sigma == 0.0:
            return math.inf
        best = max(best, abs(2.0 * (w.conjugate() * dw).imag / (sigma * sigma)))
    return best


def _chain(
    poses: tuple[Pose, ...],
    curves: Sequence[ph.PHQuintic],
    kappa_max: float | None,
    peaks: Sequence[float] | None = None,
) -> PHChain:
    """A chain of ``curves`` with its curvature ratio and joint gap measured; ``cleared``,
    ``reason`` and ``ok`` are placeholders for the caller to set.  ``peaks``: each curve's
    :func:`_max_abs_curvature` when the caller has them."""
    if peaks is None and kappa_max is not None:
        peaks = [_max_abs_curvature(c) for c in curves]
    ratio = max(peaks) / kappa_max if kappa_max is not None else math.nan
    return PHChain(
        poses=poses,
        speeds=tuple((float(a), float(b)) for a, b in (c.speeds for c in curves)),
        path=Chain(list(curves)),
        max_curvature_ratio=float(ratio),
        joint_curvature_gap=float(_gap(curves)),
        cleared=True,
        reason="",
    )


def _with(chain: PHChain, **changes: Any) -> PHChain:
    values = {f: getattr(chain, f) for f in chain.__dataclass_fields__}
    values.update(changes)
    return PHChain(**values)


def _shortfalls(
    out: PHChain,
    kappa_max: float,
    continuity: bool,
    hits: Sequence[tuple[int, int, float]] = (),
    target: float | None = None,
) -> list[str]:
    """What ``out`` misses of a stage's promises, in words (empty when nothing)."""
    problems = []
    if target is not None and abs(out.length - target) > LENGTH_RTOL * target:
        problems.append(f"length {out.length:.9g} instead of {target:.9g}")
    if hits:
        i, j, depth = min(hits, key=lambda h: h[2])
        problems.append(f"leg {i} cuts obstacle {j}'s inflated safety circle by {-depth:.3g}")
    if out.max_curvature_ratio > 1.0:
        problems.append(f"max |kappa| / kappa_max = {out.max_curvature_ratio:.6g} > 1")
    if continuity and not out.continuous(kappa_max):
        problems.append(f"joint curvature gap {out.joint_curvature_gap:.3g}")
    return problems


def _legs_of(chain: PHChain, kappa_max: float) -> tuple[list[_Leg], np.ndarray]:
    """Each leg's Hermite family on its own branch, and the log speeds ``(n, 2)``."""
    legs = [
        _Leg.from_curve(c, a, b, kappa_max)
        for c, a, b in zip(chain.legs, chain.poses[:-1], chain.poses[1:], strict=True)
    ]
    x = np.array([leg.x_of(s) for leg, s in zip(legs, chain.speeds, strict=True)])
    return legs, x


def _legs_from(
    curves: Sequence[ph.PHQuintic], poses: Sequence[Pose], kappa_max: float
) -> tuple[list[_Leg], np.ndarray]:
    """:func:`_legs_of` the chain of ``curves`` through ``poses``, without measuring the
    chain (its curvature and joints), which a stage that starts from it does not read."""
    legs = [
        _Leg.from_curve(c, a, b, kappa_max)
        for c, a, b in zip(curves, poses[:-1], poses[1:], strict=True)
    ]
    # The speeds as :class:`PHChain` holds them.
    speeds = [(float(a), float(b)) for a, b in (c.speeds for c in curves)]
    x = np.array([leg.x_of(s) for leg, s in zip(legs, speeds, strict=True)])
    return legs, x


def _curves(legs: Sequence[_Leg], x: np.ndarray) -> list[ph.PHQuintic]:
    return [leg.curve(xi) for leg, xi in zip(legs, x, strict=True)]


def _total(legs: Sequence[_Leg], x: np.ndarray) -> float:
    return sum(leg.length_at(*xi) for leg, xi in zip(legs, x, strict=True))


def _violation(
    legs: Sequence[_Leg],
    x: np.ndarray,
    kappa_max: float,
    continuity: bool,
    circles: Sequence[tuple[complex, float]] = (),
) -> float:
    """How far log speeds ``x`` are from a flyable (continuous, clear) chain, 0 when they
    give one: curvature excess over ``kappa_max``, joint gaps over ``kappa_max`` and
    clearance deficits over ``rho``, summed (exact, from the critical points)."""
    v, deficits = _violation_parts(legs, x, kappa_max, continuity, circles)
    for d in deficits:
        v += d
    return v


def _violation_parts(
    legs: Sequence[_Leg],
    x: np.ndarray,
    kappa_max: float,
    continuity: bool,
    circles: Sequence[tuple[complex, float]] = (),
) -> tuple[float, list[float]]:
    """:func:`_violation` in two parts: the flyability (and continuity) violation, and each
    clearance deficit over ``rho``."""
    curves = _curves(legs, x)
    v = sum(max(0.0, _max_abs_curvature(c) / kappa_max - 1.0) for c in curves)
    if continuity:
        gap = _gap(curves)
        if gap > CONTINUITY_RTOL * kappa_max:
            v += gap / kappa_max
    return v, [-depth / circles[j][1] for _, j, depth in _clearance(curves, circles)]


# ---------------------------------------------------------------------------------------
# the stages


def initial_chain(poses: Sequence[Pose], kappa_max: float | None = None) -> PHChain:
    """The chapter's *initial* PH path: each leg ``quintic_hermite(a, b)`` with the default
    speeds (both the chord), of least absolute rotation.

    Parameters
    ----------
    poses : sequence of Pose
        At least two, consecutive ones distinct.
    kappa_max : float, optional
        Only to report ``max_curvature_ratio`` (``nan`` without it); nothing is enforced,
        so ``ok`` is True whatever the curvature.

    Returns
    -------
    PHChain
        ``cleared`` is True (no obstacles were given).
    """
    ps = _check_poses(poses)
    k = _check_kappa(kappa_max) if kappa_max is not None else None
    curves = [ph.quintic_hermite(a, b) for a, b in zip(ps[:-1], ps[1:], strict=True)]
    return _with(_chain(ps, curves, k), reason="initial: default speeds (chord), least rotation")


def continuous_chain(
    poses: Sequence[Pose],
    kappa_max: float,
    *,
    branch: str = "least_rotation",
    start: Sequence[ph.PHQuintic] | None = None,
) -> PHChain:
    """Curvature-continuous at the joints and flyable, of least total length.

    The speeds ``(|d0|, |d1|)`` of every leg are the variables of one NLP (SLSQP in log
    speeds): minimise the total length subject to ``kappa_end(i) = kappa_start(i + 1)`` at
    every interior joint and ``|kappa| <= kappa_max`` at the ends and every critical point
    of ``kappa`` of every leg (exact); elastic (penalised slack on the curvature bound)
    when a run ends infeasible; the continuity equalities Newton-polished to rounding.
    With one leg there are no joints: it is the shortest flyable interpolant on the branch.
    For several legs the coupled NLP starts from the default speeds; if that fails, each
    leg is solved alone (from the default speeds and from the best points of a coarse scan
    of its branch; with one leg that is the whole search) and, if every leg is flyable
    alone, the coupled NLP starts again from the legs' own optima; the best result is
    kept.  A leg that is not flyable alone ends the search (reported).

    Parameters
    ----------
    poses : sequence of Pose
    kappa_max : float
    branch : {"least_rotation", "shortest"}
        ``"least_rotation"`` (default): each leg stays on the branch of its least-rotation
        interpolant at the default speeds, so the result is the initial path bent into
        shape and the chapter's stage lengths compare like for like.  ``"shortest"``: each
        leg starts from :func:`planner.curves.ph.shortest_flyable` (all four branches,
        slower), then continuity is imposed from there.
    start : sequence of PHQuintic, optional
        A warm start: one PH quintic per pair of consecutive poses (e.g. a repair's legs,
        tangent-continuous only); each leg then stays on the branch of its curve and the
        NLPs start from its speeds.  Overrides ``branch``.

    Returns
    -------
    PHChain
        On success (``ok``) ``joint_curvature_gap <= CONTINUITY_RTOL * kappa_max`` and
        ``max_curvature_ratio <= 1``; otherwise the best found (least violation), with
        ``ok=False`` and ``reason`` saying what could not be met.
    """
    ps = _check_poses(poses)
    k = _check_kappa(kappa_max)
    if start is not None:
        curves = list(start)
        if len(curves) != len(ps) - 1 or not all(isinstance(c, ph.PHQuintic) for c in curves):
            raise ValueError(
                f"start must hold one PHQuintic per pose pair ({len(ps) - 1}), got "
                f"{[type(c).__name__ for c in curves]}"
            )
        for i, (c, a, b) in enumerate(zip(curves, ps[:-1], ps[1:], strict=True)):
            ends = np.asarray(c.poses([0.0, float(c.length)]), dtype=float)
            if not (
                np.allclose(
                    ends[0, :2], [a.x, a.y], atol=START_POSE_TOL * max(1.0, abs(a.x) + abs(a.y))
                )
                and np.allclose(
                    ends[1, :2], [b.x, b.y], atol=START_POSE_TOL * max(1.0, abs(b.x) + abs(b.y))
                )
            ):
                raise ValueError(f"start[{i}] does not join poses {i} and {i + 1}")
    elif branch == "least_rotation":
        # :func:`initial_chain`'s legs.
        curves = [ph.quintic_hermite(a, b) for a, b in zip(ps[:-1], ps[1:], strict=True)]
    elif branch == "shortest":
        curves = [ph.shortest_flyable(a, b, k).curve for a, b in zip(ps[:-1], ps[1:], strict=True)]
    else:
        raise ValueError(f"branch must be 'least_rotation' or 'shortest', got {branch!r}")
    legs, x0 = _legs_from(curves, ps, k)
    # ELASTIC_STALL_ITERATIONS: runs from a warm start keep the long stall window.
    patient = start is not None
    n = len(legs)
    every = list(range(n))
    measures = _Measures(legs, ())
    none: list[list[tuple[complex, float]]] = [[] for _ in legs]
    iterations = 0
    candidates = []

    def coupled(x_start: np.ndarray) -> bool:
        nonlocal iterations
        problem = _Problem(legs, x_start, every, k, True, none, patient=patient)
        solved = _solve(problem, x_start)
        iterations += solved.iterations
        candidates.append(solved.x)
        return measures.violation(every, solved.x, k, True) == 0.0

    def shortest_alone(i: int, xi: np.ndarray) -> np.ndarray:
        """Leg ``i`` alone: refined from ``xi``, then from the scan's shorter starts."""
        nonlocal iterations
        leg = [legs[i]]

        def refine(start: np.ndarray) -> np.ndarray:
            nonlocal iterations
            problem = _Problem(leg, start[None, :], [0], k, False, [[]], patient=patient)
            solved = _solve(problem, start[None, :])
            iterations += solved.iterations
            return solved.x

        def key(x: np.ndarray) -> tuple[float, float]:
            return (measures.violation([i], x, k, False), _total(leg, x))

        tried = [refine(xi)]
        below = _total(leg, tried[0]) if key(tried[0])[0] == 0.0 else math.inf
        tried.extend(refine(start) for start in legs[i].scan_starts(k, below))
        return min(tried, key=key)[0]

    def alone(x_start: np.ndarray) -> np.ndarray:
        return np.array([shortest_alone(i, x_start[i]) for i in range(n)])

    # For several legs the coupled problem from the default speeds first: when it meets
    # every constraint, the legs alone are not solved.  They could only add the candidate
    # of each leg's own optimum, which is continuous only where the legs' own optima meet
    # a joint at one curvature (both at the bound, turning the same way); on the chapter's
    # cases the coupled run then ends at that same optimum to its tolerance (NLP_FTOL; on
    # the two-UAV case 7e-12 relative longer), but as both searches are local it could
    # end at a longer one.  Otherwise that candidate is not continuous and loses to the
    # coupled result.  The legs alone cost a third of this stage.  Otherwise each leg alone
    # (small 2-D problems with a scan of the branch): the answer for one leg; for several,
    # a leg that cannot be flyable even alone settles it (the joints only add constraints;
    # the best attempt is then the legs alone, as if the coupled run had not been made),
    # and otherwise the second start of the coupled problem.
    if n > 1 and coupled(x0):
        best = candidates[0]
    else:
        xa = alone(x0)
        flyable_alone = all(measures.violation([i], xa[i : i + 1], k, False) == 0.0 for i in every)
        if n > 1 and not flyable_alone:
            candidates.clear()
        candidates.insert(0, xa)
        if n > 1 and flyable_alone:
            coupled(xa)
        best = min(
            candidates, key=lambda x: (measures.violation(every, x, k, n > 1), _total(legs, x))
        )
    out = _chain(ps, measures.curves(every, best), k, measures.peaks(every, best))
    what = "flyable" if n == 1 else "continuous and flyable"
    problems = _shortfalls(out, k, n > 1)
    if problems:
        hint = (
            ' (branch="shortest" also searches the other Hermite branches)'
            if branch == "least_rotation"
            else ""
        )
        return _with(
            out,
            ok=False,
            reason=f"no speeds on the {branch} branch make the path {what}: the best found "
            f"has " + "; ".join(problems) + f" ({iterations} SLSQP iterations){hint}",
        )
    return _with(
        out,
        reason=f"{what}: least total length on the {branch} branch ({iterations} SLSQP iterations)",
    )


def _inside_poses(
    poses: Sequence[Pose], circles: Sequence[tuple[complex, float]]
) -> list[tuple[int, int]]:
    """``(pose, circle)`` pairs where a pose lies strictly inside an inflated circle: no
    speeds can clear those (every leg passes through its poses)."""
    return [
        (i, j)
        for i, p in enumerate(poses)
        for j, (center, rho) in enumerate(circles)
        if abs(complex(p.x, p.y) - center) < _clear_radius(rho)
    ]


def _near_circles(
    curves: Sequence[ph.PHQuintic],
    circles: Sequence[tuple[complex, float]],
    hits: Sequence[tuple[int, int, float]] = (),
) -> list[set[int]]:
    """Per leg, the circles within :data:`NEAR_FRACTION` of its chord of the current curve.

    ``hits``: :func:`_clearance` of ``curves`` when known; a circle a leg cuts is nearer
    than any positive reach (its hull gap and distance are both below ``rho``), so it is
    taken without measuring the distance again.
    """
    out = []
    for i, c in enumerate(curves):
        cp = (c.control_points[:, 0] + 1j * c.control_points[:, 1]).tolist()
        reach = NEAR_FRACTION * abs(cp[-1] - cp[0])
        near = {j for h, j, _ in hits if h == i} if reach > 0.0 else set()
        for j, (center, rho) in enumerate(circles):
            if j in near:
                continue
            if _hull_gap(cp, center) - rho < reach and _min_distance(cp, center)[0] - rho < reach:
                near.add(j)
        out.append(near)
    return out


def _restarts(legs: Sequence[_Leg], x: np.ndarray, indices: Sequence[int]) -> list[np.ndarray]:
    """Starting points for a second attempt: the legs ``indices`` with their speeds scaled
    by every pair of :data:`RESTART_FACTORS`."""
    out = []
    for f0 in RESTART_FACTORS:
        for f1 in RESTART_FACTORS:
            if f0 == f1 == 1.0:
                continue
            xs = x.copy()
            for i in indices:
                xs[i] = np.clip(x[i] + np.log([f0, f1]), _LOG_MIN, _LOG_MAX)
            out.append(xs)
    return out


def clear_by_speeds(
    chain: PHChain, kappa_max: float, obstacles: Sequence[Any], safety_radius: float
) -> PHChain:
    """The PH safety-circle step: change the speeds of the legs that cut an obstacle's
    inflated safety circle until the path clears every one.

    A leg hits obstacle ``j`` when ``min_t |r(t) - c_j| < R_j + safety_radius`` by more than
    :data:`CONTACT_TOL` (exact, from the critical points of ``|r(t) - c|**2``).  If a pose
    lies inside an inflated circle nothing can clear it (reported).  Otherwise NLPs in the
    log speeds: minimise the total length (for a chain that was the shortest flyable one,
    the least length change) subject to ``|kappa| <= kappa_max`` and the clearance of every
    nearby circle at every critical point (at a pose on a circle with the heading along
    it: the end curvature toward the centre at most ``1 / rho``), plus curvature
    continuity at the joints when the chain was continuous.  Circles the new curve moves
    onto are added and the NLP re-solved, up to :data:`MAX_CLEAR_ROUNDS` times; if that
    fails, the NLP is restarted from the hit legs' speeds scaled by
    :data:`RESTART_FACTORS` (the best of those starts first).

    Without continuity the legs are independent: each hit leg is its own two-variable
    problem.  A continuous chain is one NLP in every leg (with its neighbours fixed an
    interior leg would have both end curvatures fixed and no freedom left); if it fails,
    each hit leg is cleared alone (joints free, a relaxation): a leg that cannot be even so
    ends the search, else continuity is restored from there, then from the restarts.  Of
    the attempts the best is returned: flyable (and continuous) first, then the least
    clearance deficit, then the shortest.

    NLPs that cannot succeed are skipped: when a branch and bound over the speed box
    (:func:`_no_clear_flyable`, sound) proves that a hit leg has no flyable curve on its
    branch clear of the circles it cuts, no chain of the search can be flyable and clear.
    It is tried for the first hit leg of a continuous chain before the chain's NLP (proven:
    the input speeds are the attempt returned), before each further hit leg is cleared
    alone, and for a leg whose first solve alone fails (its restarts, and the other legs'
    solves, are skipped).  The outcome (``ok``, ``cleared``) is the one the NLPs would reach;
    the attempt returned is then less refined, and ``reason`` says what was certified.

    Parameters
    ----------
    chain : PHChain
    kappa_max : float
    obstacles : sequence of obstacles with ``.safety_circle``
    safety_radius : float
        The UAV's safety radius (>= 0); each safety circle is inflated by it.

    Returns
    -------
    PHChain
        ``cleared`` says whether the path is clear; ``ok`` whether it is also flyable and
        (if the input was) continuous.  A failure is the best attempt (least violation)
        with ``reason``.
    """
    _check_chain(chain)
    k = _check_kappa(kappa_max)
    r = _check_radius(safety_radius)
    circles = _circles(obstacles, r)
    curves = list(chain.legs)
    n = len(curves)
    continuous = n > 1 and chain.continuous(k)
    hits = _clearance(curves, circles)
    if not hits:
        out = _with(_chain(chain.poses, curves, k), cleared=True)
        problems = _shortfalls(out, k, continuous)
        return _with(
            out,
            ok=not problems,
            reason="safe: already clear of every obstacle (speeds unchanged)"
            + ("; but " + "; ".join(problems) if problems else ""),
        )
    inside = _inside_poses(chain.poses, circles)
    if inside:
        where = ", ".join(f"pose {i} in obstacle {j}" for i, j in inside)
        return _with(
            chain,
            cleared=False,
            ok=False,
            reason=f"cannot clear by speeds: a pose lies inside an inflated safety circle "
            f"({where})",
        )
    legs, x = _legs_of(chain, k)
    every = list(range(n))
    measures = _Measures(legs, circles)
    free = set(range(n)) if continuous else {i for i, _, _ in hits}
    near = _near_circles(curves, circles, hits)
    per_leg = [set(near[i]) | {j for h, j, _ in hits if h == i} for i in range(n)]
    iterations = 0
    rounds = 0

    def attempt(x_start: np.ndarray) -> np.ndarray:
        """Solve, adding the circles (and legs) the solution runs into, a few rounds."""
        nonlocal iterations, rounds
        xs = x_start
        for _ in range(MAX_CLEAR_ROUNDS):
            rounds += 1
            problem = _Problem(
                legs,
                xs,
                sorted(free),
                k,
                continuous,
                [[circles[j] for j in sorted(per_leg[i])] for i in range(n)],
            )
            solved = _solve(problem, xs)
            iterations += solved.iterations
            xs = solved.x
            grown = False
            for i, j, _ in measures.clearance(every, xs):
                grown = grown or i not in free or j not in per_leg[i]
                free.add(i)
                per_leg[i].add(j)
            if not grown:
                break
        return xs

    scores: dict[bytes, tuple[float, float, float, float]] = {}

    def parts(idx: list[int], xs: np.ndarray, joined: bool) -> tuple[float, float, float, float]:
        """(violation, flyability violation, clearance deficit, length) of the legs
        ``idx``: the first is :func:`_violation` (restarts are ranked by it), the others
        pick the best attempt, flyable (and continuous) first."""
        key = xs.tobytes() + bytes([len(idx), joined])
        if key not in scores:
            fly, deficits = measures.violation_parts(idx, xs, k, joined)
            v = fly
            for d in deficits:
                v += d
            scores[key] = (v, fly, sum(deficits), _total([legs[i] for i in idx], xs))
        return scores[key]

    def score(xs: np.ndarray) -> tuple[float, float]:
        v, _, _, length = parts(every, xs, continuous)
        return (v, length)

    def rank(xs: np.ndarray) -> tuple[float, float, float]:
        return parts(every, xs, continuous)[1:]

    hit_legs = sorted({i for i, _, _ in hits})
    proofs: dict[int, bool] = {}

    def certified(i: int) -> bool:
        """Proven (:func:`_no_clear_flyable`): no speeds within the bounds give hit leg
        ``i`` a flyable curve clear of the circles it cuts at the input speeds."""
        if i not in proofs:
            cut = [circles[j] for j in sorted({j for h, j, _ in hits if h == i})]
            proofs[i] = _no_clear_flyable(legs[i], cut, k)
        return proofs[i]

    def clear_leg(i: int) -> np.ndarray:
        """Leg ``i`` alone (its ends' curvatures free): the shortest flyable speeds clear of
        every circle found, from its own, then from the restarts (unless :func:`certified`
        proves they cannot succeed); ``(2,)``."""
        nonlocal iterations, rounds
        sub = [legs[i]]

        def alone(start: np.ndarray) -> np.ndarray:
            nonlocal iterations, rounds
            xs = start
            for _ in range(MAX_CLEAR_ROUNDS):
                rounds += 1
                problem = _Problem(
                    sub, xs, [0], k, False, [[circles[j] for j in sorted(per_leg[i])]]
                )
                solved = _solve(problem, xs)
                iterations += solved.iterations
                xs = solved.x
                new = {j for _, j, _ in measures.clearance([i], xs)} - per_leg[i]
                if not new:
                    break
                per_leg[i] |= new
            return xs

        def leg_score(xs: np.ndarray) -> tuple[float, float]:
            v, _, _, length = parts([i], xs, False)
            return (v, length)

        def leg_rank(xs: np.ndarray) -> tuple[float, float, float]:
            return parts([i], xs, False)[1:]

        best = alone(x[i : i + 1])
        if leg_score(best)[0] > 0.0 and not certified(i):
            for xs in sorted(_restarts(sub, x[i : i + 1], [0]), key=leg_score)[:RESTARTS]:
                got = alone(xs)
                if leg_rank(got) < leg_rank(best):
                    best = got
                if leg_score(best)[0] == 0.0:
                    break
        return best[0]

    if not continuous:
        # The legs are independent (no joint constraint): each hit leg is its own
        # two-variable problem, restarted alone if it fails.
        best = x.copy()
        for i in hit_legs:
            best[i] = clear_leg(i)
            if proofs.get(i):
                # The chain fails whatever the other legs do: their NLPs are skipped.
                break
        blocked: list[int] = []
    else:
        # The first hit leg is tried for a proof before the chain's NLP (on the chapter's
        # failing chains it settles most; where it fails, at the first cells, it costs
        # a fraction of a solve).
        blocked = [i for i in hit_legs[:1] if certified(i)]
        best = x.copy() if blocked else attempt(x)
        if score(best)[0] > 0.0 and not blocked:
            # Each hit leg alone (joints free: a relaxation, small and robust): a leg that
            # cannot be cleared even so settles it; otherwise continuity is restored from
            # the legs' clear speeds, then from the restarts.
            alone_x = x.copy()
            for i in hit_legs:
                # A leg proven unable to be flyable and clear even alone settles it without
                # its NLPs (they would end with a deficit or unflyable: a failure either way).
                if certified(i):
                    blocked.append(i)
                    break
                alone_x[i] = clear_leg(i)
                if parts([i], alone_x[i : i + 1], False)[2] > 0.0:
                    blocked.append(i)
                    break
            if blocked:
                best = min((best, x), key=rank)
            else:
                got = attempt(alone_x)
                if rank(got) < rank(best):
                    best = got
        if score(best)[0] > 0.0 and not blocked:
            starts = sorted(_restarts(legs, x, hit_legs), key=score)
            for xs in starts[:RESTARTS]:
                got = attempt(xs)
                if rank(got) < rank(best):
                    best = got
                if score(best)[0] == 0.0:
                    break
    curves = measures.curves(every, best)
    hits = measures.clearance(every, best)
    out = _with(_chain(chain.poses, curves, k, measures.peaks(every, best)), cleared=not hits)
    problems = _shortfalls(out, k, continuous, hits)
    varied = ", ".join(str(i) for i in (sorted(free) if continuous else hit_legs))
    if problems:
        alone = (
            f"leg {blocked[0]} cannot clear its obstacles even alone (joints free); "
            if blocked
            else ""
        )
        proven = sorted(i for i, p in proofs.items() if p)
        if proven:
            alone += (
                f"certified: no speeds within the bounds make leg(s) {proven} flyable and "
                "clear of the circles they cut (no NLPs run for them); "
            )
        return _with(
            out,
            ok=False,
            reason="no speeds clear the obstacles within the bounds: "
            + alone
            + "the best found has "
            + "; ".join(problems)
            + f" (legs {varied} varied, {rounds} solves, {iterations} SLSQP iterations)",
        )
    return _with(
        out,
        reason=f"safe: speeds of leg(s) {varied} changed, least total length "
        f"({rounds} solves, {iterations} SLSQP iterations)",
    )


def _acceptable(
    leg: _Leg, x: np.ndarray, kappa_max: float, circles: Sequence[tuple[complex, float]]
) -> bool:
    """Flyable and clear of every circle (both exact, from the critical points)."""
    st = leg.state(float(x[0]), float(x[1]))
    if _peaks(st, kappa_max)[0][0] > 1.0:
        return False
    cp = _control_points(leg.p0, *st.w)
    return all(
        _hull_gap(cp, center) >= rho or _min_distance(cp, center)[0] >= _clear_radius(rho)
        for center, rho in circles
    )


def _extreme(
    legs: list[_Leg],
    x: np.ndarray,
    free: list[int],
    kappa_max: float,
    continuous: bool,
    circles: Sequence[tuple[complex, float]],
    reach: float,
) -> np.ndarray:
    """The flyable, clear (and, if ``continuous``, curvature-continuous) chain nearest in
    total length to ``reach`` on its side that the NLP finds from ``x`` varying the legs
    ``free`` (:class:`_Problem` with ``reach``).

    The pull goes by steps of at most :data:`REACH_PULL` of the length (a far reach would
    throw SLSQP's first steps deep into unflyable speeds), each from the last step's
    result, until a step falls short of its aim.  In each step the circles near each leg's
    curve are imposed first; any circle a solution cuts is added and the step solved again
    (at most :data:`MAX_CLEAR_ROUNDS` times)."""
    near = _near_circles(_curves(legs, x), circles)
    xs = x
    for _ in range(REACH_PULLS):
        start = xs
        total = _total(legs, start)
        side = 1.0 if reach > total else -1.0
        aim = reach if abs(reach - total) <= REACH_PULL * total else total * (1 + side * REACH_PULL)
        for _ in range(MAX_CLEAR_ROUNDS):
            problem = _Problem(
                legs,
                start,
                free,
                kappa_max,
                continuous,
                [[circles[j] for j in sorted(near[i])] for i in range(len(legs))],
                reach=aim,
            )
            xs = _solve(problem, start, REACH_FTOL, REACH_START_TOL).x
            grown = False
            for i, j, _ in _clearance(_curves(legs, xs), circles):
                if i in free and j not in near[i]:
                    near[i].add(j)
                    grown = True
            if not grown:
                break
        if aim == reach or side * (aim - _total(legs, xs)) > REACH_RTOL * aim:
            break
    return xs


def _meets(
    legs: Sequence[_Leg],
    x: np.ndarray,
    kappa_max: float,
    continuous: bool,
    circles: Sequence[tuple[complex, float]],
    target: float,
) -> bool:
    """The length is ``target`` (to :data:`LENGTH_RTOL`) and the chain flyable, clear and
    (if ``continuous``) continuous, exactly."""
    return abs(_total(legs, x) - target) <= LENGTH_RTOL * target and (
        _violation(legs, x, kappa_max, continuous, circles) == 0.0
    )


def _attempt_rank(
    legs: Sequence[_Leg],
    x: np.ndarray,
    kappa_max: float,
    continuous: bool,
    circles: Sequence[tuple[complex, float]],
    target: float,
) -> tuple[float, float, float]:
    """A failed stretch's attempts ranked: flyability (continuity) violation, clearance
    deficit, then the distance of the length from ``target``."""
    fly, deficits = _violation_parts(legs, x, kappa_max, continuous, circles)
    return (fly, sum(deficits), abs(_total(legs, x) - target))


def _reach(
    legs: list[_Leg],
    x: np.ndarray,
    kappa_max: float,
    continuous: bool,
    circles: Sequence[tuple[complex, float]],
    target: float,
) -> np.ndarray | None:
    """The chain of log speeds nearest ``target`` in length among the flyable, clear (and,
    if ``continuous``, continuous) ones found (the longest for a target above the current
    length, else the shortest), or ``None`` when the target is within reach.

    Without continuity the legs are coupled only through the total, so the extreme chain is
    each leg's extreme alone (two variables each), pulled toward its length plus what the
    chain still lacks; the legs are solved in turn and the search stops (``None``) as soon
    as the chain passes the target.  With continuity it is one NLP.  Like the equality NLP
    it replaces, the search is local (from ``x``; the scalar stretches before it scan
    whole lines of the box).  Within :data:`REACH_RTOL` of the target the reach does not
    decide: ``None``, for the equality NLP to settle."""
    total = _total(legs, x)
    side = 1.0 if target > total else -1.0
    near = target * (1.0 - side * REACH_RTOL)

    def within(xr: np.ndarray) -> bool:
        return side * (_total(legs, xr) - near) >= 0.0

    def better(a: np.ndarray, b: np.ndarray, sub: list[_Leg], joined: bool) -> np.ndarray:
        # The NLP's result, unless its exact check fails where the start's passes.
        va = _violation(sub, a, kappa_max, joined, circles)
        return a if va == 0.0 or va <= _violation(sub, b, kappa_max, joined, circles) else b

    if continuous:
        xr = _extreme(legs, x, list(range(len(legs))), kappa_max, True, circles, target)
        xr = better(xr, x, legs, True)
        return None if within(xr) else xr
    xr = x.copy()
    for i, leg in enumerate(legs):
        # Lengths are at least the chord: a leg asked for less is asked for its shortest.
        cap = max(leg.length_at(*x[i]) + target - _total(legs, xr), leg.chord)
        xi = _extreme([leg], x[i : i + 1], [0], kappa_max, False, circles, cap)
        xr[i] = better(xi, x[i : i + 1], [leg], False)[0]
        if within(xr):
            return None
    return xr


@dataclass(frozen=True)
class _CellDiscs:
    """What :func:`_cell_bounds` knows of each of its cells (arrays ``(C,)``): the leg
    index ``li``, the centres ``m0, m2`` and half-widths ``h0, h2`` (rounding included) of
    the intervals of the speeds' square roots, the root disc ``D(q, rq)`` (``q`` on the
    leg's reference side; ``crossing`` where the disc crosses the side line, so that the
    leg's root may be in ``D(-q, rq)`` instead), ``w0c = m0 u0`` and ``w2c = m2 u2``."""

    li: np.ndarray
    m0: np.ndarray
    m2: np.ndarray
    h0: np.ndarray
    h2: np.ndarray
    q: np.ndarray
    rq: np.ndarray
    crossing: np.ndarray
    w0c: np.ndarray
    w2c: np.ndarray

    def take(self, rows: np.ndarray) -> _CellDiscs:
        """The cells ``rows`` (an index or mask array)."""
        return _CellDiscs(*(getattr(self, f)[rows] for f in self.__dataclass_fields__))


def _kappa_lower(
    cells: _CellDiscs, qs: np.ndarray, rows: np.ndarray | slice, basis: tuple[np.ndarray, ...]
) -> tuple[np.ndarray, np.ndarray]:
    """At each parameter (row of ``basis``, columns the cells ``rows``): the least
    ``|kappa|`` over the cell with its root in ``D(qs, rq)``, and the ``|kappa|`` of its
    centre curve (:func:`_cell_bounds`)."""
    al, be, ga, ald, bed, gad = basis
    r0, r2, r1 = cells.h0[rows], cells.h2[rows], cells.rq[rows]
    w0c, w2c = cells.w0c[rows], cells.w2c[rows]
    wc = al * w0c + be * w2c + ga * qs
    dc = ald * w0c + bed * w2c + gad * qs
    rw = np.abs(al) * r0 + np.abs(be) * r2 + np.abs(ga) * r1
    rd = np.abs(ald) * r0 + np.abs(bed) * r2 + np.abs(gad) * r1
    aw, ad = np.abs(wc), np.abs(dc)
    cross = np.abs((np.conjugate(wc) * dc).imag)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        low = 2.0 * (cross - (aw * rd + ad * rw + rw * rd)) / (aw + rw) ** 4
        centre = 2.0 * cross / aw**4
    return np.where(np.isfinite(low), low, 0.0), np.where(np.isnan(centre), np.inf, centre)


def _cell_bounds(
    legs: Sequence[_Leg],
    li: np.ndarray,
    lo0: np.ndarray,
    lo1: np.ndarray,
    width0: np.ndarray,
    width1: np.ndarray,
    kappa_max: float,
    tight_root: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Interval bounds on cells of log speeds ``[lo0, lo0 + width0] x [lo1, lo1 + width1]``
    of the legs ``legs[li]`` (arrays ``(C,)``): ``(upper, unflyable, length, flyable)``,
    ``upper`` a bound on the length of every curve of the cell, ``unflyable`` True when
    every curve of it has ``|kappa| > kappa_max`` somewhere, and the length and sampled
    flyability (at :data:`CEILING_SAMPLES` parameters, an estimate) of one curve of it.

    In the speeds' square roots ``s0 = sqrt(|d0|)``, ``s2 = sqrt(|d1|)`` (``w0 = s0 u0``,
    ``w2 = s2 u2``) and the root ``q`` of ``w1`` (:meth:`_Leg.preimage`), the length is
    ``s0**2 / 8 + s2**2 / 8 - Re(u0 conj(u2)) s0 s2 / 12 + |q|**2 / 120`` (expanding the
    closed form: the terms in ``q`` and the speeds cancel), ``q**2 = R`` the radicand,
    a quadratic polynomial in ``(s0, s2)``; both are bounded on a cell by their Taylor
    expansions at its centre (exact for quadratics).  ``R`` lies in a disc ``D(Rc, rho)``,
    so the root on the side of ``sqrt(Rc)`` lies in ``D(sqrt(Rc), rho / sqrt|Rc|)`` (``|r -
    sqrt(Rc)| |r + sqrt(Rc)| = |R - Rc|``, the second factor at least ``sqrt|Rc|``); a leg
    takes the root on the side of its reference, which is that disc or, when the disc
    crosses the reference's side line, either it or its negative (both are then tried).
    At each sampled ``t``, ``w`` and ``w'`` are linear in ``(s0, s2, q)``: discs, and so
    ``|kappa| = 2 |Im(conj(w) w')| / |w|**4`` has a lower bound on the cell; it exceeding
    ``kappa_max`` at one ``t`` rules the whole cell out (a sound test whatever the samples).
    Radii carry :data:`CEILING_ROUND` of the terms' magnitudes for rounding.

    ``tight_root``: the root's disc from the full product instead: with ``d = |r -
    sqrt(Rc)|`` and ``e`` the bound on ``|R - Rc|``, the root nearer ``sqrt(Rc)`` has ``d
    |r + sqrt(Rc)| <= e``, ``|r + sqrt(Rc)| >= max(d, 2 sqrt|Rc| - d)``, so ``d <= e /
    (sqrt|Rc| + sqrt(|Rc| - e))`` when ``e < |Rc|`` and ``d <= sqrt(e)`` always (up to half
    the default radius, and finite at a branch point, ``Rc = 0``).  Off by default: the
    stretch's ceilings (:func:`_ceilings`) keep the bounds they were tested with.
    """
    cells, upper, length = _cell_discs(legs, li, lo0, lo1, width0, width1, tight_root)
    _, unflyable, flyable = _cell_curvature(cells, kappa_max)
    return upper, unflyable, length, flyable


def _cell_discs(
    legs: Sequence[_Leg],
    li: np.ndarray,
    lo0: np.ndarray,
    lo1: np.ndarray,
    width0: np.ndarray,
    width1: np.ndarray,
    tight_root: bool,
) -> tuple[_CellDiscs, np.ndarray, np.ndarray]:
    """:func:`_cell_bounds`' discs of the cells, the bound on their lengths and the
    length of their centre curves."""
    rs = np.array([math.sqrt(leg.scale) for leg in legs])[li]
    u0 = np.array([leg.u0 for leg in legs])[li]
    u2 = np.array([leg.u2 for leg in legs])[li]
    e0, e1, uu = u0 * u0, u2 * u2, u0 * u2
    dp = np.array([leg.dp for leg in legs])[li]
    ref = np.array([leg.ref / abs(leg.ref) for leg in legs])[li]
    c = (u0 * np.conjugate(u2)).real
    a0, b0 = rs * np.exp(0.5 * lo0), rs * np.exp(0.5 * (lo0 + width0))
    a2, b2 = rs * np.exp(0.5 * lo1), rs * np.exp(0.5 * (lo1 + width1))
    m0, m2 = 0.5 * (a0 + b0), 0.5 * (a2 + b2)
    h0 = 0.5 * (b0 - a0) + CEILING_ROUND * m0
    h2 = 0.5 * (b2 - a2) + CEILING_ROUND * m2
    p = m0 * m0 / 8.0 + m2 * m2 / 8.0 - c * m0 * m2 / 12.0
    p0, p2 = m0 / 4.0 - c * m2 / 12.0, m2 / 4.0 - c * m0 / 12.0
    rc = 120.0 * dp - 15.0 * (m0 * m0 * e0 + m2 * m2 * e1) + 10.0 * uu * m0 * m2
    g0, g2 = -30.0 * m0 * e0 + 10.0 * m2 * uu, -30.0 * m2 * e1 + 10.0 * m0 * uu
    # The second-order terms of both quadratics, bounded; the first-order ones exactly:
    # ``P + |R| / 120`` with ``R`` affine is convex, so its maximum over the cell is at a
    # corner (the linear terms of P and of |R| may cancel, as on a straight leg).
    quad = 15.0 * (h0 * h0 + h2 * h2) + 10.0 * h0 * h2
    rounding = CEILING_ROUND * (120.0 * np.abs(dp) + 15.0 * (m0 * m0 + m2 * m2) + 10.0 * m0 * m2)
    corner = np.maximum.reduce(
        [
            p0 * d0 + p2 * d2 + np.abs(rc + g0 * d0 + g2 * d2) / 120.0
            for d0 in (-h0, h0)
            for d2 in (-h2, h2)
        ]
    )
    size = np.abs(rc)
    upper = (
        p
        + corner
        + (h0 * h0 + h2 * h2) / 8.0
        + np.abs(c) * h0 * h2 / 12.0
        + (quad + rounding) / 120.0
    ) * (1.0 + CEILING_ROUND)
    length = p + size / 120.0
    rho = np.abs(g0) * h0 + np.abs(g2) * h2 + quad + rounding
    q = np.sqrt(rc)
    side = (q * np.conjugate(ref)).real
    q = np.where(side < 0.0, -q, q)
    if tight_root:
        sq = np.sqrt(size)
        with np.errstate(invalid="ignore"):
            near = rho / (sq + np.sqrt(np.maximum(size - rho, 0.0)))
        rq = np.where(rho < size, np.minimum(near, np.sqrt(rho)), np.sqrt(rho))
        rq = rq * (1.0 + CEILING_ROUND) + CEILING_ROUND * sq
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            rq = rho / np.sqrt(size) + CEILING_ROUND * np.sqrt(size)
    rq = np.where(np.isfinite(rq), rq, np.inf)
    crossing = np.abs(side) <= rq
    return _CellDiscs(li, m0, m2, h0, h2, q, rq, crossing, m0 * u0, m2 * u2), upper, length


def _cell_curvature(
    cells: _CellDiscs, kappa_max: float, both: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_cell_bounds`' curvature test of ``cells``: ``(unflyable with the root q,
    unflyable, flyable)``, the second also trying ``-q`` where the root disc crosses the
    side line (only with ``both``; else it is the first), the third the sampled flyability
    of the centre curve."""
    q, crossing = cells.q, cells.crossing

    def lower(
        qs: np.ndarray, rows: np.ndarray | slice, basis: tuple[np.ndarray, ...]
    ) -> tuple[np.ndarray, np.ndarray]:
        return _kappa_lower(cells, qs, rows, basis)

    bar = kappa_max * (1.0 + CEILING_ROUND)
    low, centre = lower(q, slice(None), _CEILING_BASIS)
    # Fixed samples miss the top of a curvature peak between them, and with it the cells
    # just past the flyable boundary: also the vertex of the parabola through the centre
    # curve's highest sample and its neighbours (any parameter is sound; this one lets
    # the test converge to the boundary as the cells shrink).
    top = np.clip(np.argmax(centre, axis=0), 1, CEILING_SAMPLES - 2)
    cols = np.arange(top.size)
    k_left, k_mid, k_right = (centre[top + d, cols] for d in (-1, 0, 1))
    with np.errstate(divide="ignore", invalid="ignore"):
        shift = 0.5 * (k_left - k_right) / (k_left - 2.0 * k_mid + k_right)
    shift = np.where(np.isfinite(shift), np.clip(shift, -1.0, 1.0), 0.0)
    t = ((top + shift) / (CEILING_SAMPLES - 1))[None, :]
    peak = _quadratic_basis(t)
    low_t, centre_t = lower(q, slice(None), peak)
    first = np.maximum(low.max(axis=0), low_t[0]) > bar
    unflyable = first.copy()
    rows = np.flatnonzero(crossing & unflyable) if both else np.zeros(0, dtype=int)
    if rows.size:
        other = np.maximum(
            lower(-q[rows], rows, _CEILING_BASIS)[0].max(axis=0),
            lower(-q[rows], rows, tuple(b[:, rows] for b in peak))[0][0],
        )
        unflyable[rows] = other > bar
    flyable = np.maximum(centre.max(axis=0), centre_t[0]) <= kappa_max
    return first, unflyable, flyable


def _ceilings(
    legs: Sequence[_Leg], x: np.ndarray, kappa_max: float, target: float
) -> list[float] | None:
    """Upper bounds ``U_i`` on the length of every flyable curve of each leg's family over
    its log speeds (the box, widened to hold ``x[i]``: every stage's search stays there)
    whose sum is below ``target`` by more than :data:`LENGTH_RTOL`, or ``None`` when none
    were found within :data:`CEILING_LEVELS` and :data:`CEILING_CELLS`.  Clearance and
    continuity only remove chains, so no chain of these families reaches ``target`` when
    the sum is below.

    Branch and bound over cells (:func:`_cell_bounds`), all legs a level at a time: cells
    proved unflyable are dropped, and so are those whose bound is below the leg's share of
    the target (its longest sampled-flyable length, or its :meth:`_Leg.flyable_floor`,
    plus half the slack over the legs; the dropped bounds still count in ``U_i``, so the
    share only steers the search).  The search stops, with no bound, as soon as the
    sampled-flyable lengths reach ``target`` (nothing to prove)."""
    n = len(legs)
    lo = np.minimum(_LOG_MIN, x)
    base = (np.maximum(_LOG_MAX, x) - lo) / CEILING_GRID
    cells = np.arange(CEILING_GRID)
    g0, g1 = (v.ravel() for v in np.meshgrid(cells, cells, indexing="ij"))
    li = np.repeat(np.arange(n), g0.size)
    lo0 = lo[li, 0] + np.tile(g0, n) * base[li, 0]
    lo1 = lo[li, 1] + np.tile(g1, n) * base[li, 1]
    dropped = np.full(n, -math.inf)
    best = np.array([leg.flyable_floor(kappa_max) for leg in legs])
    for level in range(CEILING_LEVELS + 1):
        width = base / 2.0**level
        upper, unflyable, length, flyable = _cell_bounds(
            legs, li, lo0, lo1, width[li, 0], width[li, 1], kappa_max
        )
        if flyable.any():
            np.maximum.at(best, li[flyable], length[flyable])
        live = ~unflyable
        li, lo0, lo1, upper = li[live], lo0[live], lo1[live], upper[live]
        top = dropped.copy()
        np.maximum.at(top, li, upper)
        if top.sum() < target * (1.0 - LENGTH_RTOL):
            return [float(v) for v in top]
        slack = target - best.sum()
        if slack <= 0.0 or level == CEILING_LEVELS:
            return None
        share = best + 0.5 * slack / n
        low = upper <= share[li]
        np.maximum.at(dropped, li[low], upper[low])
        keep = ~low
        li, lo0, lo1 = li[keep], lo0[keep], lo1[keep]
        if 4 * np.bincount(li, minlength=n).max(initial=0) > CEILING_CELLS:
            return None
        half = width[li] / 2.0
        li = np.tile(li, 4)
        lo0 = np.concatenate([lo0, lo0 + half[:, 0], lo0, lo0 + half[:, 0]])
        lo1 = np.concatenate([lo1, lo1, lo1 + half[:, 1], lo1 + half[:, 1]])
    return None


def no_flyable_quintic(
    start: Pose, end: Pose, kappa_max: float, speeds: tuple[float, float]
) -> bool:
    """Whether it is proven that no PH quintic Hermite interpolant of ``start`` and ``end``
    (any of its four branches) with both speeds ``|d0|, |d1|`` in ``speeds = (low, high)``
    has ``|kappa| <= kappa_max`` everywhere (True: proven; False: not proven, a flyable
    one may or may not exist).

    Branch and bound over cells of log speeds (:func:`_cell_bounds`, sound, with the
    tighter root disc): the four branches are the two signs of ``w2`` times the two sides
    of a reference for the root (every root lies on one side of ``1`` or of ``-1``, and a
    cell whose disc crosses the side line is tested with both roots).  Proven when every
    cell is ruled out within :data:`NO_FLYABLE_LEVELS` halvings and
    :data:`NO_FLYABLE_CELLS` cells; the search gives up (False) as soon as a cell's centre
    curve is flyable at its samples (a flyable curve is then likely: nothing to prove).

    The searches of :func:`planner.curves.ph.shortest_flyable` stay within its speed box
    (or take the chord as both speeds), so with ``speeds`` covering those a True here means
    it returns an infeasible fit, whatever bound at most ``kappa_max`` it is asked for.

    Parameters
    ----------
    start, end : Pose
        Distinct positions.
    kappa_max : float
        > 0.
    speeds : (float, float)
        ``0 < low <= high``, finite.

    Returns
    -------
    bool
    """
    k = _check_kappa(kappa_max)
    for name, p in (("start", start), ("end", end)):
        if not isinstance(p, Pose):
            raise ValueError(f"{name} must be a Pose, got {type(p).__name__}")
    if start.x == end.x and start.y == end.y:
        raise ValueError(f"start and end coincide at ({start.x}, {start.y})")
    a, b = start, end
    try:
        pair = tuple(speeds)
    except TypeError:
        pair = ()
    if len(pair) != 2 or not all(
        isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool)
        for v in pair
    ):
        raise ValueError(f"speeds must be a pair (low, high) of numbers, got {speeds!r}")
    low, high = float(pair[0]), float(pair[1])
    if not (0.0 < low <= high < math.inf):
        raise ValueError(f"speeds must satisfy 0 < low <= high < inf, got {speeds!r}")
    legs = [_Leg(a, b, k, sign, complex(ref, 0.0)) for sign in (1.0, -1.0) for ref in (1.0, -1.0)]
    n = len(legs)
    lo = np.array([math.log(low / leg.scale) for leg in legs])
    base = (np.array([math.log(high / leg.scale) for leg in legs]) - lo) / CEILING_GRID
    cells = np.arange(CEILING_GRID)
    g0, g1 = (v.ravel() for v in np.meshgrid(cells, cells, indexing="ij"))
    li = np.repeat(np.arange(n), g0.size)
    lo0 = lo[li] + np.tile(g0, n) * base[li]
    lo1 = lo[li] + np.tile(g1, n) * base[li]
    for level in range(NO_FLYABLE_LEVELS + 1):
        width = base / 2.0**level
        _, unflyable, _, flyable = _cell_bounds(
            legs, li, lo0, lo1, width[li], width[li], k, tight_root=True
        )
        if flyable.any():
            return False
        live = ~unflyable
        if not live.any():
            return True
        li, lo0, lo1 = li[live], lo0[live], lo1[live]
        if level == NO_FLYABLE_LEVELS or 4 * li.size > NO_FLYABLE_CELLS:
            return False
        half = width[li] / 2.0
        li = np.tile(li, 4)
        lo0 = np.concatenate([lo0, lo0 + half, lo0, lo0 + half])
        lo1 = np.concatenate([lo1, lo1, lo1 + half, lo1 + half])
    return False


def _cells_far(
    leg: _Leg, cells: _CellDiscs, center: complex
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For the cells of ``leg`` with the root in ``D(q, rq)``: ``(far, k, near)``, ``far``
    an upper bound on ``|r(t_k) - center|`` over every curve of the cell at the parameter
    ``t_k`` of :data:`_CLEAR_BASIS` (row ``k``) where the cell's centre curve comes nearest
    ``center``, and ``near`` that least sampled distance of the centre curve.

    The position (:func:`_position_basis`) is a quadratic in ``(s0, s2)`` plus ``q`` times
    a linear form; about the cell's centre it is the centre position, a part affine in
    ``(ds0, ds2)`` (whose distance from ``center`` is largest at a corner of the cell: a
    convex function of ``ds``), and remainders bounded by their coefficients' moduli:
    ``|P00| h0**2 + |P22| h2**2 + |P02| h0 h2`` and ``rq`` times the linear form's bound.
    Radii carry :data:`CEILING_ROUND` of the terms' magnitudes for rounding.  Any parameter
    is sound; the nearest one makes the bound converge to the centre curve's depth as the
    cells shrink.  Shapes ``(C,)``; ``far`` is NaN where the root disc is unbounded."""
    aqq, a00, a22, a02, a0q, a2q = (b[:, 0] for b in _CLEAR_BASIS)
    u0, u2 = leg.u0, leg.u2
    base = leg.p0 + 120.0 * leg.dp * aqq
    p00, p22, p02 = leg.e0 * a00, leg.e1 * a22, (u0 * u2) * a02
    f0, f2 = u0 * a0q, u2 * a2q
    m0, m2, h0, h2, rq, qs = cells.m0, cells.m2, cells.h0, cells.h2, cells.rq, cells.q
    lin = f0[:, None] * m0 + f2[:, None] * m2
    gap = np.abs(
        base[:, None]
        + p00[:, None] * (m0 * m0)
        + p22[:, None] * (m2 * m2)
        + p02[:, None] * (m0 * m2)
        + qs * lin
        - center
    )
    k = np.argmin(gap, axis=0)
    cols = np.arange(m0.size)
    b, c00, c22, c02, g0, g2 = (v[k] for v in (base, p00, p22, p02, f0, f2))
    lk = lin[k, cols]
    off = b + c00 * (m0 * m0) + c22 * (m2 * m2) + c02 * (m0 * m2) + qs * lk - center
    j0 = 2.0 * c00 * m0 + c02 * m2 + qs * g0
    j2 = 2.0 * c22 * m2 + c02 * m0 + qs * g2
    n00, n22, n02, n0, n2 = (np.abs(v) for v in (c00, c22, c02, g0, g2))
    with np.errstate(invalid="ignore", over="ignore"):
        far = np.maximum.reduce(
            [np.abs(off + s0 * h0 * j0 + s2 * h2 * j2) for s0 in (-1.0, 1.0) for s2 in (-1.0, 1.0)]
        )
        far += (
            n00 * (h0 * h0)
            + n22 * (h2 * h2)
            + n02 * (h0 * h2)
            + rq * (np.abs(lk) + n0 * h0 + n2 * h2)
            + CEILING_ROUND
            * (
                np.abs(b)
                + n00 * (m0 * m0)
                + n22 * (m2 * m2)
                + n02 * (m0 * m2)
                + np.abs(qs) * (np.abs(lk) + n0 * h0 + n2 * h2)
                + abs(center)
            )
        )
    return far, k, gap[k, cols]


def _cells_enter(
    leg: _Leg, cells: _CellDiscs, circles: Sequence[tuple[complex, float]]
) -> tuple[np.ndarray, np.ndarray]:
    """For the cells of ``leg`` with the root in ``D(q, rq)``: whether every curve of the
    cell cuts one of ``circles`` (comes closer to its centre than :func:`_clear_radius`,
    proven by :func:`_cells_far`), and whether the centre curve clears them all at the
    sampled parameters (an estimate).  Shapes ``(C,)``."""
    enters = np.zeros(cells.m0.shape, dtype=bool)
    clear = np.ones(cells.m0.shape, dtype=bool)
    for center, rho in circles:
        far, _, near = _cells_far(leg, cells, center)
        # NaN (an unbounded root disc) proves nothing.
        enters |= far < _clear_radius(rho)
        clear &= near >= rho
    return enters, clear


def _no_clear_flyable(
    leg: _Leg, circles: Sequence[tuple[complex, float]], kappa_max: float
) -> bool:
    """Whether it is proven that no log speeds in the box ``[log SPEED_MIN, log
    SPEED_MAX]**2`` (where every NLP of :func:`clear_by_speeds` keeps a leg) give ``leg``
    (on its branch) a curve with ``|kappa| <= kappa_max`` everywhere that is clear of every
    circle of ``circles`` (no closer to a centre than :func:`_clear_radius`).  False: not
    proven.

    Branch and bound over cells of log speeds: a cell is ruled out when, for the root on
    the leg's side and (where the cell's root disc crosses the side line) for its
    negative, the curvature bound of :func:`_cell_bounds` (tighter root disc) rules it out
    or every curve of it cuts a circle (:func:`_cells_enter`).  Proven when every cell is
    ruled out within :data:`CLEAR_PROOF_LEVELS` halvings and :data:`CLEAR_PROOF_CELLS`
    cells; the search gives up as soon as a cell's centre curve is flyable and clear at
    its samples (a clear flyable curve is then likely)."""
    k = kappa_max
    base = (_LOG_MAX - _LOG_MIN) / CEILING_GRID
    grid = np.arange(CEILING_GRID)
    g0, g1 = (v.ravel() for v in np.meshgrid(grid, grid, indexing="ij"))
    lo0 = _LOG_MIN + g0 * base
    lo1 = _LOG_MIN + g1 * base
    for level in range(CLEAR_PROOF_LEVELS + 1):
        width = np.full(lo0.size, base / 2.0**level)
        li = np.zeros(lo0.size, dtype=int)
        cells = _cell_discs([leg], li, lo0, lo1, width, width, True)[0]
        # The clearance test first (the cheaper): the curvature is bounded only on the
        # cells it leaves, and only their centre curves can be clear at the samples.
        ruled, clear = _cells_enter(leg, cells, circles)
        rest = np.flatnonzero(~ruled)
        if rest.size:
            unflyable, _, flyable = _cell_curvature(cells.take(rest), k, both=False)
            if (flyable & clear[rest]).any():
                return False
            ruled[rest] = unflyable
        rows = np.flatnonzero(cells.crossing & ruled)
        if rows.size:
            # The leg's root may be the other one: the cell must be ruled out with it too.
            neg = cells.take(rows)
            neg = replace(neg, q=-neg.q)
            other = _cells_enter(leg, neg, circles)[0]
            rest = np.flatnonzero(~other)
            if rest.size:
                other[rest] = _cell_curvature(neg.take(rest), k, both=False)[0]
            ruled[rows] = other
        live = ~ruled
        if not live.any():
            return True
        lo0, lo1 = lo0[live], lo1[live]
        if level == CLEAR_PROOF_LEVELS or 4 * lo0.size > CLEAR_PROOF_CELLS:
            return False
        half = width[live] / 2.0
        lo0, lo1 = (
            np.concatenate([lo0, lo0 + half, lo0, lo0 + half]),
            np.concatenate([lo1, lo1, lo1 + half, lo1 + half]),
        )
    return False


#: Scalar speed scalings tried by :func:`stretch_by_speeds`: unit directions in the log
#: speeds ``(log |d0|, log |d1|)`` of a leg, every 22.5 degrees over a half turn (the scan
#: runs both ways), the chapter's common scale of both speeds first.  Along one scaling the
#: reachable lengths are an interval or a few; eight lines find a flyable one wherever the
#: 2-D set of flyable speeds reaches the target in the cases tried.
_DIRECTIONS = tuple(
    (math.cos(a), math.sin(a))
    for a in (math.pi / 4, *(k * math.pi / 8 for k in range(8) if k != 2))
)
_DIRECTION_NAMES = {0: "both speeds", 1: "|d0|", 4: "|d1|"}


@dataclass(frozen=True)
class _Step:
    """A scalar stretch: log-speed step ``mu`` along ``direction`` on ``legs``."""

    cost: float
    x: np.ndarray
    how: str


def _scalar_stretch(
    legs: list[_Leg],
    x: np.ndarray,
    indices: Sequence[int],
    direction: int,
    need: float,
    kappa_max: float,
    circles: Sequence[tuple[complex, float]],
) -> list[_Step]:
    """The step nearest 0 on each side along ``_DIRECTIONS[direction]`` (log speeds of the
    legs ``indices``) that makes their total length ``need`` with every changed leg flyable
    and clear: ``brentq`` on the brackets of a scan, in order away from 0."""
    return _scalar_stretches(legs, x, indices, [direction], need, kappa_max, circles)[0]


def _scalar_stretches(
    legs: list[_Leg],
    x: np.ndarray,
    indices: Sequence[int],
    directions: Sequence[int],
    need: float,
    kappa_max: float,
    circles: Sequence[tuple[complex, float]],
) -> list[list[_Step]]:
    """:func:`_scalar_stretch` for each of ``directions``, the scans of every direction and
    side evaluated as one array per leg (numpy's fixed cost per call, not the points,
    dominates these short scans); each point's value is the same elementwise arithmetic,
    so the steps are those of the direction alone, bit for bit (tested)."""
    from scipy.optimize import brentq

    # Every step it can accept makes the legs flyable: none exists when ``need`` is below
    # their flyable floor (sound, :meth:`_Leg.flyable_floor`; other Hermite branches turn
    # by 2 pi or more and are mostly cut here).
    if need < (1.0 - FLOOR_RTOL) * sum(legs[i].flyable_floor(kappa_max) for i in indices):
        return [[] for _ in directions]
    # The scan lines: per direction, each side (the upper end first) from 0 to the box.
    lines: list[tuple[int, np.ndarray, np.ndarray]] = []
    for direction in directions:
        v = np.asarray(_DIRECTIONS[direction])
        lo, hi = -math.inf, math.inf
        for i in indices:
            for c in range(2):
                if v[c] != 0.0:
                    a, b = sorted(((_LOG_MIN - x[i, c]) / v[c], (_LOG_MAX - x[i, c]) / v[c]))
                    lo, hi = max(lo, a), min(hi, b)
        lo, hi = min(lo, 0.0), max(hi, 0.0)
        for end in (hi, lo):
            if end == 0.0:
                continue
            count = max(2, math.ceil(abs(end) * STRETCH_GRID_PER_UNIT)) + 1
            lines.append((direction, v, np.linspace(0.0, end, count)))
    if not lines:
        return [[] for _ in directions]
    bounds = np.cumsum([0] + [grid.size for _, _, grid in lines])
    m0 = np.concatenate([grid * v[0] for _, v, grid in lines])
    m1 = np.concatenate([grid * v[1] for _, v, grid in lines])
    values = sum(legs[i].lengths(x[i, 0] + m0, x[i, 1] + m1) for i in indices)
    which = f"leg {indices[0]}" if len(indices) == 1 else "every leg"
    found: dict[int, list[_Step]] = {direction: [] for direction in directions}
    for (direction, v, grid), first, last in zip(lines, bounds[:-1], bounds[1:], strict=True):

        def excess(mu: float, v: np.ndarray = v) -> float:
            return sum(legs[i].length_at(*(x[i] + mu * v)) for i in indices) - need

        side = values[first:last] - need
        for m in np.flatnonzero((side[:-1] == 0.0) | (side[:-1] * side[1:] < 0.0)):
            if side[m] == 0.0:
                mu = float(grid[m])
            else:
                mu = float(brentq(excess, grid[m], grid[m + 1], xtol=BRENT_XTOL, rtol=BRENT_RTOL))
            xs = x.copy()
            for i in indices:
                xs[i] = x[i] + mu * v
            if all(_acceptable(legs[i], xs[i], kappa_max, circles) for i in indices):
                cost = abs(mu) * math.sqrt(len(indices))
                name = _DIRECTION_NAMES.get(
                    direction, f"the speeds along log-speed direction ({v[0]:.3g}, {v[1]:.3g})"
                )
                how = f"brentq on a scale of {name} of {which}"
                found[direction].append(_Step(cost, xs, how))
                break
    return [found[direction] for direction in directions]


def _other_branches(
    chain: PHChain,
    legs: list[_Leg],
    x: np.ndarray,
    target: float,
    kappa_max: float,
    circles: Sequence[tuple[complex, float]],
) -> tuple[list[_Leg], _Step] | None:
    """The smallest scalar stretch of one leg moved onto another of its Hermite branches
    (the other three solutions at its current speeds), or ``None`` if there is none."""
    lengths = [leg.length_at(*xi) for leg, xi in zip(legs, x, strict=True)]
    best: tuple[list[_Leg], _Step] | None = None
    for i, (a, b) in enumerate(zip(chain.poses[:-1], chain.poses[1:], strict=True)):
        own = chain.legs[i].control_points
        for sol in ph.quintic_hermite_solutions(a, b, chain.speeds[i]):
            if np.allclose(sol.control_points, own, rtol=0.0, atol=1e-9 * legs[i].scale):
                continue
            alt = list(legs)
            alt[i] = _Leg.from_curve(sol, a, b, kappa_max)
            need = target - (sum(lengths) - lengths[i])
            every = range(len(_DIRECTIONS))
            for steps in _scalar_stretches(alt, x, [i], every, need, kappa_max, circles):
                for step in steps:
                    if best is None or step.cost < best[1].cost:
                        how = f"{step.how}, moved onto another Hermite branch"
                        best = (alt, _Step(step.cost, step.x, how))
    return best


def stretch_by_speeds(
    chain: PHChain,
    target_length: float,
    kappa_max: float,
    obstacles: Sequence[Any] = (),
    safety_radius: float = 0.0,
    *,
    best_attempt: bool = True,
) -> PHChain:
    """Change speeds so the total length equals ``target_length`` to :data:`LENGTH_RTOL`,
    keeping flyability, clearance and (if the chain had it) curvature continuity.

    A chain without joint continuity to keep (one leg, or legs only tangent-continuous):
    a root-finder (``brentq`` on the brackets of a scan) on a scalar log-speed step along
    :data:`_DIRECTIONS` in turn (first the chapter's common scale of both speeds), of all
    legs together and then of each single leg; the first direction whose step (the one
    nearest 0, either way) leaves the changed legs flyable and clear is taken.  If none
    does, and no NLP step (below) either, each leg's other Hermite branches at its speeds
    are tried the same way.  A continuous multi-leg
    chain (whose joints any single scaling would break), or when no scalar step works: one
    NLP, the least change of log speeds subject to the length, continuity, curvature and
    clearance, its equalities then solved to rounding by Newton steps.

    Before that NLP, the *reach*: the flyable, clear (continuous) chain nearest the target
    length (the longest for a stretch, the shortest for a shrink; without continuity leg
    by leg, two variables each).  If it passes the target the NLP runs as above; if it
    falls short by more than :data:`REACH_RTOL`, only a short confirming run of the NLP
    (:data:`CONFIRM_MAXITER`, when the shortfall is within :data:`CONFIRM_RTOL`, or
    :data:`CONFIRM_RTOL_LEGS` without continuity) may still meet it, and otherwise the
    answer is the best attempt: flyable, clear and continuous first (the reach, the
    confirming run or the input), then the nearest in length.

    A stretch bounds each leg's flyable lengths over the speed bounds from above
    (:func:`_ceilings`, sound; computed only once the first direction's scalar scans have
    failed, or where the NLP stage needs them): when the ceilings fall short of the target,
    no scalar step and no NLP on the legs' branches can meet it, so those are skipped (the
    reach still runs, for the best attempt, unless ``best_attempt=False``), and then the
    other Hermite branches are tried.

    Parameters
    ----------
    chain : PHChain
    target_length : float
        > 0.
    kappa_max : float
    obstacles : sequence, optional
        Obstacles (with ``.safety_circle``) the stretched path must stay clear of.
    safety_radius : float, optional
        The UAV's safety radius, inflating each safety circle.
    best_attempt : bool, optional
        True (default): a stretch the ceilings prove out of reach still searches for the
        chain nearest the target (the reach) as its best attempt.  False: that search is
        skipped and the unstretched input is the attempt returned (its reason quotes the
        certified bound); ``ok``, and the result of every stretch that succeeds (on
        another Hermite branch), are the same either way.

    Returns
    -------
    PHChain
        ``ok`` when the length is exact and the path flyable, clear and (if it was)
        continuous; otherwise the best attempt with ``ok=False`` and a ``reason`` (e.g. the
        target is out of reach within flyable speeds).  ``cleared`` is the clearance alone.
    """
    _check_chain(chain)
    k = _check_kappa(kappa_max)
    r = _check_radius(safety_radius)
    if isinstance(target_length, bool) or not isinstance(target_length, int | float | np.floating):
        raise ValueError(f"target_length must be a finite number > 0, got {target_length!r}")
    target = float(target_length)
    if not (math.isfinite(target) and target > 0.0):
        raise ValueError(f"target_length must be a finite number > 0, got {target_length!r}")
    circles = _circles(obstacles, r)
    length = chain.length
    n = len(chain.legs)
    continuous = n > 1 and chain.continuous(k)
    if abs(length - target) <= LENGTH_RTOL * target:
        curves = list(chain.legs)
        hits = _clearance(curves, circles)
        out = _with(_chain(chain.poses, curves, k), cleared=not hits)
        problems = _shortfalls(out, k, continuous, hits)
        return _with(
            out,
            ok=not problems,
            reason=f"equal: already {length:.9g} (target {target:.9g})"
            + ("; but " + "; ".join(problems) if problems else ""),
        )
    legs, x = _legs_of(chain, k)
    # A stretch past what the legs' families can fly within the bounds fails whatever the
    # search: with the ceilings (sound) a family of legs that falls short of what it needs
    # is not scanned, and the confirming NLP does not run.  (A shrink has its floor.)
    # The ceilings are computed when first asked for (a reachable target is mostly met by
    # the first direction's scans, and the search for a bound that does not exist costs
    # more than they do): a scan they would skip finds no step anyway, so skipping it
    # only saves time.
    # The legs and speeds the ceilings bound, captured now: a failure's reason asks for
    # them after ``_other_branches`` may have rebound ``legs`` to other branches, and the
    # certified bound it reports is the one of the chain's own branches.
    ceiling_legs, ceiling_x = legs, x

    @functools.cache
    def ceilings() -> list[float] | None:
        # Computed on the first call only (this call's own cache, not shared).
        return _ceilings(ceiling_legs, ceiling_x, k, target) if target > length else None

    lengths = [leg.length_at(*xi) for leg, xi in zip(legs, x, strict=True)]

    def short(indices: Sequence[int], need: float) -> bool:
        # Within LENGTH_RTOL below ``need`` a chain still meets it.
        bounds = ceilings()
        return bounds is not None and sum(bounds[i] for i in indices) < need * (1.0 - LENGTH_RTOL)

    steps: list[_Step] = []
    if not continuous:
        families = ([list(range(n))] if n > 1 else []) + [[i] for i in range(n)]
        for direction in range(len(_DIRECTIONS)):
            for indices in families:
                need = target - (sum(lengths) - sum(lengths[i] for i in indices))
                # The first direction's scans run before the ceilings are asked for
                # (above): a reachable target is mostly met there, by one leg or all.
                if direction > 0 and short(indices, need):
                    continue
                steps.extend(_scalar_stretch(legs, x, indices, direction, need, k, circles))
                if steps:
                    break
            if steps:
                break
    # With the ceilings short of the target no chain on the legs' branches meets it: the
    # reach would only refine the best attempt of a stretch that fails whatever it finds
    # (a fifth of a five-UAV PH plan); without ``best_attempt`` the input stands for it.
    if steps:
        reach = None
    elif not best_attempt and short(range(n), target):
        reach = x.copy()
    else:
        reach = _reach(legs, x, k, continuous, circles, target)
    if steps:
        step = min(steps, key=lambda s: s.cost)
        new_x, how = step.x, step.how
    else:
        near = _near_circles(list(chain.legs), circles)
        problem = _Problem(
            legs,
            x,
            list(range(n)),
            k,
            continuous,
            [[circles[j] for j in sorted(near[i])] for i in range(n)],
            target=target,
        )
        if reach is None:
            solved = _solve(problem, x)
            new_x, iterations = solved.x, solved.iterations
        elif (
            abs(_total(legs, reach) - target)
            <= (CONFIRM_RTOL if continuous else CONFIRM_RTOL_LEGS) * target
        ) and not short(range(n), target):
            # Even the chain nearest the target the reach found misses it.  The reach is
            # local, and the equality NLP can step to another region where the length is
            # met: one plain run of it, as long as converging runs take, confirms.
            y, iterations, _ = _slsqp(problem, problem.pack(x), NLP_FTOL, CONFIRM_MAXITER)
            new_x = problem.unpack(_polish(problem, y))
        else:
            new_x, iterations = reach, 0
        how = (
            f"the least change of log speeds with the length as an equality "
            f"({iterations} SLSQP iterations, Newton polish)"
        )
        if not _meets(legs, new_x, k, continuous, circles, target):
            if reach is not None:
                # The best attempt: flyable, clear (continuous) first, then nearest.  The
                # candidates are often the same speeds (the reach is the answer, or the
                # input): each distinct array is ranked once (equal bits, equal ranks, so
                # ``min`` keeps its first-of-equals choice).
                ranks: dict[bytes, tuple[float, float, float]] = {}

                def ranked(c: tuple[np.ndarray, str]) -> tuple[float, float, float]:
                    key = c[0].tobytes()
                    if key not in ranks:
                        ranks[key] = _attempt_rank(legs, c[0], k, continuous, circles, target)
                    return ranks[key]

                new_x, how = min(
                    ((reach, "the reach"), (new_x, how), (x, "speeds unchanged")), key=ranked
                )
            if not continuous:
                # Out of reach on the legs' own branches: a leg's other Hermite solutions
                # at its speeds are other curve families (with loops, typically far longer).
                switched = _other_branches(chain, legs, x, target, k, circles)
                if switched is not None:
                    legs, step = switched
                    new_x, how = step.x, step.how
    curves = _curves(legs, new_x)
    hits = _clearance(curves, circles)
    out = _with(_chain(chain.poses, curves, k), cleared=not hits)
    problems = _shortfalls(out, k, continuous, hits, target)
    if problems:
        certified = ""
        bounds = ceilings()
        if bounds is not None and short(range(n), target):
            none = [i for i, c in enumerate(bounds) if c == -math.inf]
            certified = (
                f"; leg(s) {none} have no flyable curve on their own Hermite branch within "
                "the speed bounds (certified)"
                if none
                else f"; no speeds within the bounds give the legs' own Hermite branches more "
                f"than {sum(bounds):.9g} flyable (a certified upper bound)"
            )
        return _with(
            out,
            ok=False,
            reason=f"target length {target:.9g} out of reach by speeds within the bounds "
            f"(from {length:.9g}): the best found has " + "; ".join(problems) + certified,
        )
    return _with(out, reason=f"equal: {length:.9g} -> {out.length:.9g} by {how}")


def ph_stages(scenario: Any, *, branch: str = "least_rotation") -> PHStages:
    """The chapter's PH stages for every UAV of a scenario: initial -> continuous and
    flyable -> safe -> equal length (the longest safe path is the reference).

    Separation between UAVs is not handled here (the cooperative loop does that).

    Parameters
    ----------
    scenario : Scenario
    branch : {"least_rotation", "shortest"}
        See :func:`continuous_chain`.

    Returns
    -------
    PHStages
        ``reason`` is empty when every stage met its promises for every UAV.
    """
    from planner.heuristics.legs import waypoint_poses

    initial, flyable, safe, equal = {}, {}, {}, {}
    reasons = []
    for uav in scenario.uavs:
        poses, _ = waypoint_poses(uav)
        initial[uav.id] = initial_chain(poses, uav.kappa_max)
        flyable[uav.id] = continuous_chain(poses, uav.kappa_max, branch=branch)
        safe[uav.id] = clear_by_speeds(
            flyable[uav.id], uav.kappa_max, scenario.obstacles, uav.safety_radius
        )
        for name, c in (("flyable", flyable[uav.id]), ("safe", safe[uav.id])):
            if not c.ok:
                reasons.append(f"{uav.id} {name}: {c.reason}")
    target = max(c.length for c in safe.values())
    for uav in scenario.uavs:
        equal[uav.id] = stretch_by_speeds(
            safe[uav.id], target, uav.kappa_max, scenario.obstacles, uav.safety_radius
        )
        if not equal[uav.id].ok:
            reasons.append(f"{uav.id} equal: {equal[uav.id].reason}")
    return PHStages(initial, flyable, safe, equal, target, "; ".join(reasons))
