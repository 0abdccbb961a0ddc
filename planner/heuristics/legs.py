"""What every heuristic needs to fly one leg: headings for free waypoints and a leg builder.

A *leg* is the path between two consecutive poses.  :class:`LegBuilder` makes the default
leg of a family for one UAV (the shortest flyable one); the heuristics then change its shape
parameters (Dubins radii, the clothoid turns' curvature, the PH end-derivative magnitudes)
through the curve modules directly.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.families import OptionError, check_family
from planner.geometry import Pose, positive_number

#: How free headings are chosen; recorded in every plan's options.
FREE_HEADING_RULE = (
    "interior waypoint: direction of the sum of the unit incoming and outgoing chords "
    "(the bisector of the turn); first/last waypoint: its only chord; a reversal "
    "(chords opposite) takes the outgoing chord"
)

#: Two unit chords whose sum is shorter than this are taken as a reversal, where the
#: bisector's direction is undefined.  Relative to unit vectors, so 1e-12 is a direction
#: error far below anything a path could resolve.
REVERSAL_TOLERANCE = 1e-12

#: Consecutive waypoints closer than this (scenario units) have no chord direction.
COINCIDENT_TOLERANCE = 1e-12

#: PH legs that no single quintic flies (close poses, large turns, loops) follow a Dubins
#: path instead: its radius is ``1 / (ratio * kappa_max)`` for the first ratio here whose
#: pieces are all flyable.  A Hermite quintic (default speeds) between two poses of an arc
#: turning at most :data:`PH_FOLLOW_TURN` overshoots the arc's curvature by under 8%
#: (tests/test_legs.py checks it on random pose pairs; 0.862 at ratio 0.8), so 0.95 mostly flies,
#: 0.9 almost always, and the rest are fallbacks.
PH_FOLLOW_RATIOS = (0.95, 0.9, 0.8, 0.7, 0.6)

#: A follower within this fraction of the Dubins lower bound (the shortest Dubins path at
#: ``1 / kappa_max``, which no flyable path undercuts) is taken without searching for a single
#: quintic: that could be at most this much shorter.
PH_FOLLOW_SLACK = 0.02

#: Pieces along a guide shorter than this (relative to ``max(1, guide length)``) are merged
#: into the next: far below any flyable feature, far above rounding of the cut positions.
PH_FOLLOW_MIN_PIECE = 1e-6

#: Largest turn (radians) of one PH piece along a Dubins arc.
PH_FOLLOW_TURN = math.pi / 4

#: What a PH leg through an added waypoint is (:meth:`LegBuilder.pieces`); recorded in the
#: options of the cooperative heuristic's PH plans.
PH_FOLLOW_RULE = (
    "a PH leg through an added waypoint is the shortest flyable PH quintic (searched only "
    "when the follower below is more than 2% above the Dubins length at kappa_max), or, "
    "where that is not flyable or is longer, "
    "PH quintics (default end-derivative magnitudes) between poses of the shortest Dubins "
    "path of radius 1 / (0.95 kappa_max) (0.9, 0.8, 0.7, 0.6 if a piece is not flyable), one "
    "per straight and per at most 45 degrees of arc: tangent-continuous at their joints"
)


#: :func:`flyable_length_lower_bound` is taken at a turn radius and a length smaller by this
#: (relative): far more than the curvature tolerance of the flyability checks (1e-9) and
#: the rounding of the lengths (1e-15 per leg) need, far less than any margin a pruning by
#: it relies on (percents).
FLYABLE_BOUND_SLACK = 1e-6


def flyable_length_lower_bound(a: Pose, b: Pose, kappa_max: float) -> float:
    """A lower bound on the length of every tangent-continuous path from ``a`` to ``b``
    whose curvature is within ``kappa_max`` (to :data:`FLYABLE_BOUND_SLACK`): the shortest
    Dubins path (Dubins 1957: no such path between two poses is shorter; clothoid and PH
    legs are such paths), at a radius and a length reduced by the slack."""
    from planner.curves import dubins

    if not (isinstance(a, Pose) and isinstance(b, Pose)):
        raise ValueError(f"a and b must be Pose values, got {a!r} and {b!r}")
    kappa_max = positive_number("kappa_max", kappa_max)
    r = (1.0 - FLYABLE_BOUND_SLACK) / kappa_max
    return (1.0 - FLYABLE_BOUND_SLACK) * dubins.shortest_length_and_turning(a, b, r)[0]


def default_sharpness_max(kappa_max: float) -> float:
    """Default bound on ``|dkappa/ds|`` for clothoid turns: ``kappa_max**2``.

    With it, a turn reaches full curvature over a clothoid of length ``1 / kappa_max`` (one
    minimum radius), a mild, scale-free transition.
    """
    return kappa_max * kappa_max


def choose_headings(points: np.ndarray, headings: Sequence[float | None]) -> list[float]:
    """Fill free headings of one UAV's waypoints by :data:`FREE_HEADING_RULE`.

    Parameters
    ----------
    points : ndarray, shape (M, 2)
        Waypoint positions, ``M >= 2``.
    headings : sequence of float or None, length M
        Given headings (radians) or ``None`` where free.

    Returns
    -------
    list of float
        Headings (radians), the given ones unchanged.
    """
    m = len(points)
    chords = np.diff(points, axis=0)
    norms = np.hypot(chords[:, 0], chords[:, 1])
    out: list[float] = []
    for i, h in enumerate(headings):
        if h is not None:
            out.append(float(h))
            continue
        near = [j for j in (i - 1, i) if 0 <= j < m - 1]
        for j in near:
            if norms[j] <= COINCIDENT_TOLERANCE:
                raise ValueError(
                    f"waypoints {j} and {j + 1} coincide, so waypoint {i}'s free heading has "
                    f"no chord direction; give it a heading"
                )
        units = [chords[j] / norms[j] for j in near]
        direction = units[0] + units[1] if len(units) == 2 else units[0]
        if len(units) == 2 and math.hypot(*direction) < REVERSAL_TOLERANCE:
            direction = units[1]
        out.append(math.atan2(direction[1], direction[0]))
    return out


def resolve_sharpness(sharpness_max: Any, uav_ids: list[str], kappas: list[float]) -> dict:
    """Per-UAV sharpness bounds from the option (None, a number, or a mapping by UAV id)."""
    if sharpness_max is None:
        return {u: default_sharpness_max(k) for u, k in zip(uav_ids, kappas, strict=True)}
    if isinstance(sharpness_max, Mapping):
        missing = [u for u in uav_ids if u not in sharpness_max]
        extra = [u for u in sharpness_max if u not in uav_ids]
        if missing or extra:
            raise OptionError(
                "sharpness_max",
                f"a mapping must have exactly the UAV ids {uav_ids}; "
                f"missing {missing}, unknown {extra}",
            )
        values = {u: sharpness_max[u] for u in uav_ids}
    else:
        values = dict.fromkeys(uav_ids, sharpness_max)
    for u, v in values.items():
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
            raise OptionError(
                "sharpness_max", f"expected a finite number > 0 for UAV {u!r}, got {v!r}"
            )
    return {u: float(v) for u, v in values.items()}


def sharpness_option(sharpness_max: Any, scenario: Any, family: str) -> dict[str, float]:
    """The ``sharpness_max`` option of a method resolved per UAV for ``family``.

    Clothoid family: :func:`resolve_sharpness` over the scenario's UAVs; any other family:
    an empty mapping, and :class:`OptionError` if the option was given at all.
    """
    if family == "clothoid":
        uav_ids = [u.id for u in scenario.uavs]
        return resolve_sharpness(sharpness_max, uav_ids, [u.kappa_max for u in scenario.uavs])
    if sharpness_max is not None:
        raise OptionError("sharpness_max", f"applies to the clothoid family only, not {family!r}")
    return {}


@dataclass(frozen=True)
class Leg:
    """A leg and whether the family's construction met the curvature bound.

    Attributes
    ----------
    path : Path
    flyable : bool
        False only for a PH leg when no PH quintic of the family stays within ``kappa_max``
        (the path is still the least-curvature one found; the verifier reports the excess).
    """

    path: Any
    flyable: bool


@dataclass(frozen=True)
class LegPieces:
    """A leg as consecutive pieces, each a path of the family from pose to pose.

    Attributes
    ----------
    paths : tuple of Path
        One path per piece; ``paths[k]`` runs from ``poses[k]`` to ``poses[k + 1]``.
    poses : tuple of Pose
        ``len(paths) + 1`` poses: the leg's start, the joints between pieces, its end.
    flyable : bool
        As :attr:`Leg.flyable`.
    """

    paths: tuple[Any, ...]
    poses: tuple[Pose, ...]
    flyable: bool

    @property
    def length(self) -> float:
        """Total length of the pieces."""
        return math.fsum(float(p.length) for p in self.paths)


def ph_following_dubins(start: Pose, end: Pose, kappa_max: float) -> LegPieces:
    """PH quintics along the shortest Dubins path (:data:`PH_FOLLOW_RULE`).

    Parameters
    ----------
    start, end : Pose
    kappa_max : float
        Curvature bound, > 0.

    Returns
    -------
    LegPieces
        Flyable pieces (exact :attr:`~planner.curves.ph.PHQuintic.max_curvature` checked);
        ``flyable=False`` only if no ratio of :data:`PH_FOLLOW_RATIOS` gives flyable pieces.
    """
    from planner.curves import dubins

    for ratio in PH_FOLLOW_RATIOS:
        guide = dubins.shortest(start, end, 1.0 / (ratio * kappa_max))
        pieces = ph_following(guide, kappa_max, start, end)
        if pieces.flyable:
            return pieces
    return pieces


def ph_following(
    guide: Any, kappa_max: float, start: Pose | None = None, end: Pose | None = None
) -> LegPieces:
    """PH quintics (default end-derivative magnitudes) between poses of a path of lines and
    circular arcs: one per line and per at most :data:`PH_FOLLOW_TURN` of arc.

    Parameters
    ----------
    guide : Path
        Its :func:`~planner.curves.path.flatten` pieces must be ``Line`` and ``Arc``
        (Dubins paths, their loops and chains of them).
    kappa_max : float
        The bound the pieces are checked against (exact maximum curvature).
    start, end : Pose, optional
        The poses to start and end at (default the guide's, which may differ from the poses
        it was built between by rounding and heading wrap).

    Returns
    -------
    LegPieces
        From ``guide.start`` to ``guide.end``; ``flyable`` says whether every piece is
        within ``kappa_max``.
    """
    from planner.curves import ph
    from planner.curves.path import Arc, Line, flatten

    cuts = [0.0]
    offset = 0.0
    for e in flatten(guide):
        if not isinstance(e, Line | Arc):
            raise ValueError(f"guide must be lines and arcs, got a {type(e).__name__}")
        if e.length <= 0.0:
            continue
        n = max(math.ceil(abs(e.sweep) / PH_FOLLOW_TURN), 1) if isinstance(e, Arc) else 1
        cuts += [offset + e.length * (j + 1) / n for j in range(n)]
        offset += e.length
    # Pieces of (nearly) zero length (a guide's degenerate arc or straight) would be
    # quintics between coincident poses: their cuts are merged into the next.
    shortest = PH_FOLLOW_MIN_PIECE * max(1.0, offset)
    kept = [0.0]
    for c in cuts[1:]:
        if c - kept[-1] > shortest:
            kept.append(c)
    kept[-1] = offset
    cuts = kept if len(kept) > 1 else [0.0, offset]
    inner = guide.poses(np.array(cuts[1:-1])) if len(cuts) > 2 else np.empty((0, 3))
    start = guide.start if start is None else start
    end = guide.end if end is None else end
    poses = (start, *(Pose(float(p[0]), float(p[1]), float(p[2])) for p in inner), end)
    paths = tuple(ph.quintic_hermite(a, b) for a, b in zip(poses[:-1], poses[1:], strict=True))
    return LegPieces(paths, poses, all(c.max_curvature <= kappa_max for c in paths))


@dataclass(frozen=True, eq=False)
class LegMemo:
    """What :class:`LegBuilder` values sharing this memo have built (one memo per plan).

    Keyed by the builder's family and the exact bits of its bounds and of both poses: the
    constructions are deterministic, so a remembered leg is the one that would be computed,
    bit for bit (only the object is shared; legs are immutable values).  A pose pair that
    raised is not remembered (it raises again).
    """

    entries: dict[tuple[str, str, bytes], Any] = field(default_factory=dict)


@dataclass(frozen=True)
class LegBuilder:
    """The shortest flyable leg of ``family`` for a UAV with ``kappa_max``.

    Attributes
    ----------
    family : {"dubins", "clothoid", "ph"}
    kappa_max : float
    sharpness_max : float or None
        Clothoid family only: the bound on ``|dkappa/ds|``.
    memo : LegMemo or None
        Where :meth:`build` and :meth:`pieces` remember their results (None: nowhere).  Not
        part of the builder's value (equality, hash).
    """

    family: str
    kappa_max: float
    sharpness_max: float | None = None
    memo: LegMemo | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        check_family(self.family)
        if self.family == "clothoid" and self.sharpness_max is None:
            object.__setattr__(self, "sharpness_max", default_sharpness_max(self.kappa_max))
        if self.memo is not None and not isinstance(self.memo, LegMemo):
            raise ValueError(f"memo must be a LegMemo or None, got {type(self.memo).__name__}")

    def _key(self, what: str, start: Pose, end: Pose) -> tuple[str, str, bytes] | None:
        """The memo key of ``what`` between the poses (None: no memo, or not two poses, which
        the construction itself rejects)."""
        if self.memo is None or not (isinstance(start, Pose) and isinstance(end, Pose)):
            return None
        sharpness = math.nan if self.sharpness_max is None else self.sharpness_max
        try:
            bits = struct.pack(
                "<8d",
                self.kappa_max,
                sharpness,
                start.x,
                start.y,
                start.heading,
                end.x,
                end.y,
                end.heading,
            )
        except (TypeError, struct.error):
            return None  # not numbers: the construction says what is wrong
        return (what, self.family, bits)

    def build(self, start: Pose, end: Pose) -> Leg:
        """The shortest flyable leg from ``start`` to ``end`` (remembered in :attr:`memo`)."""
        key = self._key("build", start, end)
        if key is None:
            return self._build(start, end)
        got = self.memo.entries.get(key)
        if got is None:
            got = self.memo.entries[key] = self._build(start, end)
        return got

    def _build(self, start: Pose, end: Pose) -> Leg:
        """:meth:`build`, computed."""
        if self.family == "dubins":
            from planner.curves import dubins

            return Leg(dubins.shortest(start, end, 1.0 / self.kappa_max), True)
        if self.family == "clothoid":
            from planner.curves import clothoid

            return Leg(clothoid.cc_path(start, end, self.kappa_max, self.sharpness_max), True)
        from planner.curves import ph

        fit = ph.shortest_flyable(start, end, self.kappa_max)
        return Leg(fit.curve, bool(fit.feasible))

    def pieces(self, start: Pose, end: Pose) -> LegPieces:
        """The shortest flyable leg as pieces of the family: one piece, except for PH where
        :func:`ph_following_dubins` is used when it is flyable and no single quintic within
        ``kappa_max`` is shorter, or when it is within :data:`PH_FOLLOW_SLACK` of the Dubins
        lower bound (:data:`PH_FOLLOW_RULE`).  Remembered in :attr:`memo`."""
        key = self._key("pieces", start, end)
        if key is None:
            return self._pieces(start, end)
        got = self.memo.entries.get(key)
        if got is None:
            got = self.memo.entries[key] = self._pieces(start, end)
        return got

    def _pieces(self, start: Pose, end: Pose) -> LegPieces:
        """:meth:`pieces`, computed."""
        if self.family != "ph":
            leg = self.build(start, end)
            return LegPieces((leg.path,), (start, end), leg.flyable)
        from planner.curves import dubins, ph

        follow = ph_following_dubins(start, end, self.kappa_max)
        if follow.flyable:
            # No flyable path is shorter than the Dubins path at the bound: a follower this
            # close to it leaves a single quintic nothing worth searching for.
            bound = dubins.lengths(
                start.to_array()[None], end.to_array()[None], 1.0 / self.kappa_max
            )
            if follow.length <= (1.0 + PH_FOLLOW_SLACK) * float(bound[0]):
                return follow
        # The follower bounds the search: single quintics longer than it are not refined.
        longest = follow.length if follow.flyable else math.inf
        fit = ph.shortest_flyable(start, end, self.kappa_max, longest=longest)
        if follow.flyable and (not fit.feasible or follow.length < fit.curve.length):
            return follow
        return LegPieces((fit.curve,), (start, end), bool(fit.feasible))


def waypoint_poses(uav: Any) -> tuple[list[Pose], dict[str, float]]:
    """A UAV's waypoints as poses, free headings filled by :func:`choose_headings`.

    Returns
    -------
    poses : list of Pose
    chosen : dict of str to float
        Waypoint index (as a string, JSON-ready) -> heading chosen, for the free ones only.

    Raises
    ------
    ValueError
        When a free heading has no chord direction (3D waypoints stacked above each other).
    """
    wps = uav.waypoints
    points = np.array([[w.x, w.y] for w in wps], dtype=float)
    headings = choose_headings(points, [w.heading for w in wps])
    poses = [Pose(float(p[0]), float(p[1]), h) for p, h in zip(points, headings, strict=True)]
    chosen = {
        str(i): h for i, (w, h) in enumerate(zip(wps, headings, strict=True)) if w.heading is None
    }
    return poses, chosen
