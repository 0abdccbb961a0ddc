"""The verifier's answer as data: :class:`Violation` and :class:`Report`.

Kept apart from :mod:`planner.safety` so that :mod:`planner.plan` can store and reload a
report without importing the verifier that made it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any


class ViolationKind(StrEnum):
    """What a violation breaks."""

    #: ``|kappa| > kappa_max`` somewhere on the path.
    CURVATURE = "curvature"
    #: The UAV's safety circle meets an obstacle's safety circle.
    OBSTACLE = "obstacle"
    #: Two UAVs' safety circles meet at the same time.
    SEPARATION = "separation"
    #: Arrival times differ where the scenario asks for simultaneous arrival.
    ARRIVAL = "arrival"
    #: A waypoint is missed, visited out of order or with the wrong heading.
    WAYPOINT = "waypoint"
    #: The path is not tangent-continuous (a gap in position or heading between segments),
    #: or, in a plan of a curvature-continuous family (clothoid, PH), its curvature jumps.
    CONTINUITY = "continuity"
    #: The plan lacks a path for a UAV of the scenario, or has one for an unknown UAV.
    MISSING = "missing"


@dataclass(frozen=True)
class Violation:
    """One place where a plan breaks a constraint.

    Attributes
    ----------
    kind : ViolationKind
    uavs : tuple of str
        The UAV (or, for separation, the pair of UAVs) concerned.
    s : float
        Arc length along the (first) UAV's path where the violation is worst; ``nan`` when
        it has no place (a missing path, an arrival spread).
    t : float
        Time since the common departure at that place (``s / speed``).
    amount : float
        By how much the constraint is broken, in its own unit: curvature ratio above 1 for
        curvature, penetration depth (scenario units) for obstacles and separation, seconds
        for arrival, distance or radians for waypoints and for a gap in continuity, the jump
        divided by ``kappa_max`` for a curvature jump.
    where : tuple of float
        ``(x, y)`` of the worst point (empty when it has no place).
    detail : str
        Human-readable description (which obstacle, which waypoint).
    """

    kind: ViolationKind
    uavs: tuple[str, ...]
    s: float
    t: float
    amount: float
    where: tuple[float, ...] = ()
    detail: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind.value,
            "uavs": list(self.uavs),
            "s": json_float(self.s),
            "t": json_float(self.t),
            "amount": json_float(self.amount),
            "where": [float(v) for v in self.where],
            "detail": self.detail,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Violation:
        return cls(
            kind=ViolationKind(d["kind"]),
            uavs=tuple(d["uavs"]),
            s=from_json_float(d["s"]),
            t=from_json_float(d["t"]),
            amount=from_json_float(d["amount"]),
            where=tuple(float(v) for v in d.get("where", ())),
            detail=str(d.get("detail", "")),
        )


@dataclass(frozen=True)
class Report:
    """The verifier's judgement of a plan over its scenario.

    Attributes
    ----------
    feasible : bool
        True exactly when ``violations`` is empty.
    max_curvature_ratio : float
        Largest ``|kappa| / kappa_max`` over every UAV's path.
    min_obstacle_clearance : float
        Smallest distance between a UAV's safety circle and an obstacle's safety circle
        (negative when they overlap); ``inf`` without obstacles.
    min_separation : float
        Smallest distance between two UAVs' safety circles at equal times (negative when
        they overlap); ``inf`` with fewer than two UAVs.
    length_spread : float
        Longest minus shortest path length.
    arrival_spread : float
        Latest minus earliest arrival time.
    violations : tuple of Violation
    """

    feasible: bool
    max_curvature_ratio: float
    min_obstacle_clearance: float
    min_separation: float
    length_spread: float
    arrival_spread: float = 0.0
    violations: tuple[Violation, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict[str, Any]:
        return {
            "feasible": self.feasible,
            "max_curvature_ratio": json_float(self.max_curvature_ratio),
            "min_obstacle_clearance": json_float(self.min_obstacle_clearance),
            "min_separation": json_float(self.min_separation),
            "length_spread": json_float(self.length_spread),
            "arrival_spread": json_float(self.arrival_spread),
            "violations": [v.to_dict() for v in self.violations],
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Report:
        return cls(
            feasible=bool(d["feasible"]),
            max_curvature_ratio=from_json_float(d["max_curvature_ratio"]),
            min_obstacle_clearance=from_json_float(d["min_obstacle_clearance"]),
            min_separation=from_json_float(d["min_separation"]),
            length_spread=from_json_float(d["length_spread"]),
            arrival_spread=from_json_float(d.get("arrival_spread", 0.0)),
            violations=tuple(Violation.from_dict(v) for v in d.get("violations", ())),
        )


def json_float(v: float) -> float | str | None:
    """JSON has no inf or nan: write them as the strings ``"inf"``, ``"-inf"`` and ``null``."""
    v = float(v)
    if math.isnan(v):
        return None
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return v


def from_json_float(v: float | str | None) -> float:
    if v is None:
        return math.nan
    return float(v)
