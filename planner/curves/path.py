"""The ``Path`` protocol, the two closed-form primitives (``Line``, ``Arc``) and chains.

Every path family in copath satisfies :class:`Path`: a curve parametrised by arc length
``s`` in ``[0, length]`` that can report poses and signed curvature at any ``s``.  Lines and
circular arcs are kept as their own segment types because the verifier treats them in
closed form; every other segment is sampled and refined.

Segments serialise to a JSON-ready ``dict`` with a ``"type"`` key (``to_dict``) and are
rebuilt by :func:`segment_from_dict`, which dispatches on that key through
:data:`SEGMENT_TYPES`; each curve module registers its types with :func:`register_segment`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from planner.geometry import Pose, wrap_angle

#: Consecutive segments of a chain must meet to this distance (scenario units), relative to
#: the chain's scale (``max(1, |p|)``).  1e-9 is the accuracy every family promises for its
#: end pose; a looser joint would hide a bug in one of them.
JOINT_POSITION_TOLERANCE = 1e-9
#: ... and to this heading difference (radians).
JOINT_HEADING_TOLERANCE = 1e-9


@runtime_checkable
class Path(Protocol):
    """A planar path parametrised by arc length.

    Attributes
    ----------
    length : float
        Arc length of the path.
    start, end : Pose
        Poses at ``s = 0`` and ``s = length``.
    """

    @property
    def length(self) -> float: ...

    @property
    def start(self) -> Pose: ...

    @property
    def end(self) -> Pose: ...

    def poses(self, s: ArrayLike) -> np.ndarray:
        """Poses at arc lengths ``s`` (shape ``(N,)``): array ``(N, 3)`` of ``x, y, heading``."""
        ...

    def curvature(self, s: ArrayLike) -> np.ndarray:
        """Signed curvature (positive turning left) at arc lengths ``s``: array ``(N,)``."""
        ...


def as_arc_lengths(s: ArrayLike, length: float) -> np.ndarray:
    """Arc lengths as a 1-D float array, checked to lie in ``[0, length]``.

    A tiny overshoot (rounding in a caller's ``linspace``) is allowed; anything else is an
    error, because silently clamping would report the end pose for a point past the end.
    """
    arr = np.atleast_1d(np.asarray(s, dtype=float))
    if arr.ndim != 1:
        raise ValueError(f"arc lengths s must be a scalar or 1-D array, got shape {arr.shape}")
    slack = 1e-9 * max(1.0, length)
    if arr.size and (
        not np.all(np.isfinite(arr)) or arr.min() < -slack or arr.max() > length + slack
    ):
        raise ValueError(
            f"arc lengths s must be finite and within [0, {length!r}], "
            f"got range [{arr.min()!r}, {arr.max()!r}]"
        )
    return np.clip(arr, 0.0, length)


@dataclass(frozen=True)
class Line:
    """A straight segment of ``length`` from ``start`` along its heading."""

    start: Pose
    length: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.length) and self.length >= 0.0):
            raise ValueError(f"Line.length must be finite and >= 0, got {self.length!r}")

    @property
    def end(self) -> Pose:
        c, s = math.cos(self.start.heading), math.sin(self.start.heading)
        return Pose(
            self.start.x + self.length * c, self.start.y + self.length * s, self.start.heading
        )

    def poses(self, s: ArrayLike) -> np.ndarray:
        s = as_arc_lengths(s, self.length)
        h = self.start.heading
        out = np.empty((s.size, 3))
        out[:, 0] = self.start.x + s * math.cos(h)
        out[:, 1] = self.start.y + s * math.sin(h)
        out[:, 2] = h
        return out

    def curvature(self, s: ArrayLike) -> np.ndarray:
        return np.zeros(as_arc_lengths(s, self.length).size)

    def to_dict(self) -> dict[str, Any]:
        return {"type": "line", "start": self.start.to_list(), "length": self.length}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Line:
        return cls(Pose.from_list(d["start"]), float(d["length"]))


@dataclass(frozen=True)
class Arc:
    """A circular arc from ``start`` with signed ``curvature`` (``> 0`` left) and ``length``.

    The centre lies at distance ``1/|curvature|`` to the left (left turn) or right of the
    start pose.  ``curvature`` must be non-zero: a straight piece is a :class:`Line`.
    """

    start: Pose
    curvature_value: float
    length: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.curvature_value) and self.curvature_value != 0.0):
            raise ValueError(
                f"Arc.curvature_value must be finite and non-zero, got {self.curvature_value!r}"
            )
        if not (math.isfinite(self.length) and self.length >= 0.0):
            raise ValueError(f"Arc.length must be finite and >= 0, got {self.length!r}")

    @property
    def radius(self) -> float:
        return 1.0 / abs(self.curvature_value)

    @property
    def direction(self) -> int:
        """+1 for a left (counter-clockwise) turn, -1 for a right turn."""
        return 1 if self.curvature_value > 0 else -1

    @property
    def center(self) -> np.ndarray:
        """Centre of the arc's circle, shape ``(2,)``."""
        k = self.curvature_value
        h = self.start.heading
        return np.array([self.start.x - math.sin(h) / k, self.start.y + math.cos(h) / k])

    @property
    def sweep(self) -> float:
        """Signed turning angle ``curvature * length`` (radians)."""
        return self.curvature_value * self.length

    @property
    def end(self) -> Pose:
        # The closed form of poses() at s = length, with math (no arrays for one pose).
        k = self.curvature_value
        h0 = self.start.heading
        h = h0 + k * self.length
        return Pose(
            self.start.x + (math.sin(h) - math.sin(h0)) / k,
            self.start.y - (math.cos(h) - math.cos(h0)) / k,
            wrap_angle(h),
        )

    def poses(self, s: ArrayLike) -> np.ndarray:
        s = as_arc_lengths(s, self.length)
        k = self.curvature_value
        h0 = self.start.heading
        h = h0 + k * s
        out = np.empty((s.size, 3))
        out[:, 0] = self.start.x + (np.sin(h) - math.sin(h0)) / k
        out[:, 1] = self.start.y - (np.cos(h) - math.cos(h0)) / k
        out[:, 2] = wrap_angle(h)
        return out

    def curvature(self, s: ArrayLike) -> np.ndarray:
        return np.full(as_arc_lengths(s, self.length).size, self.curvature_value)

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": "arc",
            "start": self.start.to_list(),
            "curvature": self.curvature_value,
            "length": self.length,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Arc:
        return cls(Pose.from_list(d["start"]), float(d["curvature"]), float(d["length"]))


#: ``"type"`` key → segment class with ``from_dict``.  Curve modules add their own types.
SEGMENT_TYPES: dict[str, Callable[[dict[str, Any]], Any]] = {
    "line": Line.from_dict,
    "arc": Arc.from_dict,
}


def register_segment(type_name: str, from_dict: Callable[[dict[str, Any]], Any]) -> None:
    """Register a segment type for :func:`segment_from_dict`."""
    SEGMENT_TYPES[type_name] = from_dict


def segment_from_dict(d: dict[str, Any]) -> Path:
    """Rebuild a segment from its ``to_dict`` form, dispatching on ``d["type"]``."""
    # Importing the curve modules registers their segment types.
    from planner.curves import bezier, clothoid, dubins, ph  # noqa: F401

    kind = d.get("type")
    if kind not in SEGMENT_TYPES:
        raise ValueError(f"unknown segment type {kind!r}; expected one of {sorted(SEGMENT_TYPES)}")
    return SEGMENT_TYPES[kind](d)


def pose_gap(a: Pose, b: Pose) -> tuple[float, float]:
    """Distance and absolute heading difference (wrapped to ``[0, pi]``) between two poses."""
    return math.hypot(a.x - b.x, a.y - b.y), abs(float(wrap_angle(a.heading - b.heading)))


@dataclass(frozen=True)
class Chain:
    """Consecutive segments that meet in position and heading, itself a :class:`Path`.

    Parameters
    ----------
    segments : sequence of Path
        At least one segment; segment ``i`` must end where segment ``i + 1`` starts, to
        :data:`JOINT_POSITION_TOLERANCE` and :data:`JOINT_HEADING_TOLERANCE`.
    """

    segments: tuple[Any, ...]
    offsets: np.ndarray = field(init=False, repr=False, compare=False)

    def __init__(self, segments: Sequence[Any]) -> None:
        segs = tuple(segments)
        if not segs:
            raise ValueError("Chain.segments must hold at least one segment, got none")
        for i, (a, b) in enumerate(zip(segs[:-1], segs[1:], strict=True)):
            end, start = a.end, b.start
            dist, dh = pose_gap(end, start)
            scale = max(1.0, math.hypot(end.x, end.y))
            if dist > JOINT_POSITION_TOLERANCE * scale or dh > JOINT_HEADING_TOLERANCE:
                raise ValueError(
                    f"Chain.segments[{i}] ends at {end} but segments[{i + 1}] starts at "
                    f"{start} (gap {dist:.3g} in position, {dh:.3g} rad in heading)"
                )
        object.__setattr__(self, "segments", segs)
        lengths = np.array([float(seg.length) for seg in segs])
        object.__setattr__(self, "offsets", np.concatenate([[0.0], np.cumsum(lengths)]))

    @property
    def length(self) -> float:
        return float(self.offsets[-1])

    @property
    def start(self) -> Pose:
        return self.segments[0].start

    @property
    def end(self) -> Pose:
        return self.segments[-1].end

    def locate(self, s: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Segment index and local arc length for each global arc length ``s``.

        Returns
        -------
        index : ndarray of int, shape (N,)
        local : ndarray of float, shape (N,)
        """
        s = as_arc_lengths(s, self.length)
        lengths = np.diff(self.offsets)
        # Zero-length segments (a Dubins word's empty piece) own no arc length: a point on
        # a joint belongs to the next segment that has length, or at the very end to the
        # last one, so an empty arc never lends its curvature to a straight's end point.
        owners = np.flatnonzero(lengths > 0.0)
        if owners.size == 0:
            owners = np.array([0])
        k = np.clip(np.searchsorted(self.offsets[owners], s, side="right") - 1, 0, None)
        idx = owners[k]
        local = np.clip(s - self.offsets[idx], 0.0, lengths[idx])
        return idx, local

    def _gather(self, s: ArrayLike, method: str, width: int | None) -> np.ndarray:
        idx, local = self.locate(s)
        out = np.empty((idx.size, width) if width else idx.size)
        for i in np.unique(idx):
            mask = idx == i
            out[mask] = getattr(self.segments[i], method)(local[mask])
        return out

    def poses(self, s: ArrayLike) -> np.ndarray:
        table = self._line_arc_table
        if table is None:
            return self._gather(s, "poses", 3)
        return _line_arc_poses(table, as_arc_lengths(s, self.length))

    @cached_property
    def _line_arc_table(self) -> np.ndarray | None:
        """Rows ``offset, length, x, y, heading, curvature, cos, sin`` (of the heading) of
        the primitive pieces that have length, when all pieces are lines and arcs (a chain
        of Dubins paths), else None: their poses are then one vectorised evaluation instead
        of one call per nested segment."""
        rows: list[tuple[float, ...]] = []
        if _line_arc_rows(self, 0.0, rows) and rows:
            return np.array(rows, dtype=float)
        return None

    def curvature(self, s: ArrayLike) -> np.ndarray:
        return self._gather(s, "curvature", None)

    def to_dict(self) -> dict[str, Any]:
        return {"type": "chain", "segments": [seg.to_dict() for seg in self.segments]}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Chain:
        return cls([segment_from_dict(seg) for seg in d["segments"]])


register_segment("chain", Chain.from_dict)


def _line_arc_rows(path: Any, offset: float, rows: list[tuple[float, ...]]) -> bool:
    """Append the table rows of :attr:`Chain._line_arc_table` for ``path`` starting at arc
    length ``offset``; False when some piece is neither a line nor an arc.  A piece's offset
    is its chain offset plus its offset within its segment, added once: local arc lengths
    then equal the nested evaluation's to rounding (an ulp of ``s``), not bit for bit."""
    if isinstance(path, Line | Arc):
        if path.length > 0.0:
            k = path.curvature_value if isinstance(path, Arc) else 0.0
            st = path.start
            h = st.heading
            rows.append((offset, path.length, st.x, st.y, h, k, math.cos(h), math.sin(h)))
        return True
    if isinstance(path, Chain):
        return all(
            _line_arc_rows(seg, offset + float(path.offsets[i]), rows)
            for i, seg in enumerate(path.segments)
        )
    elements = getattr(path, "elements", None)
    if elements is None:
        return False
    inner = 0.0
    for seg in elements:
        if not _line_arc_rows(seg, offset + inner, rows):
            return False
        inner += float(seg.length)
    return True


def _line_arc_poses(table: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Poses ``(N, 3)`` at checked arc lengths ``s`` of a chain of lines and arcs (rows of
    :attr:`Chain._line_arc_table`): the pieces' own closed forms; a point on a joint
    belongs to the next piece, the end to the last (as :meth:`Chain.locate` has it)."""
    out = np.empty((s.size, 3))
    j = np.clip(np.searchsorted(table[:, 0], s, side="right") - 1, 0, None)
    off, length, x0, y0, h0, k, c0, s0 = table[j].T
    u = np.clip(s - off, 0.0, length)
    arc = k != 0.0
    line = ~arc
    out[line, 0] = x0[line] + u[line] * c0[line]
    out[line, 1] = y0[line] + u[line] * s0[line]
    out[line, 2] = h0[line]
    ka = k[arc]
    h = h0[arc] + ka * u[arc]
    out[arc, 0] = x0[arc] + (np.sin(h) - s0[arc]) / ka
    out[arc, 1] = y0[arc] - (np.cos(h) - c0[arc]) / ka
    out[arc, 2] = wrap_angle(h)
    return out


def sample_uniform(path: Path, spacing: float) -> np.ndarray:
    """Arc lengths from 0 to ``path.length`` inclusive, spaced at most ``spacing`` apart.

    Returns
    -------
    s : ndarray, shape (N,)
        ``N = ceil(length / spacing) + 1`` equally spaced values, first 0, last ``length``.
    """
    if not (math.isfinite(spacing) and spacing > 0.0):
        raise ValueError(f"spacing must be finite and > 0, got {spacing!r}")
    n = max(1, math.ceil(path.length / spacing))
    s = np.linspace(0.0, path.length, n + 1)
    # Rounding in linspace can leave a step an ulp above the spacing; one more sample fixes it.
    if np.max(np.diff(s)) > spacing:
        s = np.linspace(0.0, path.length, n + 2)
    return s


def flatten(path: Any) -> list[Any]:
    """The primitive segments of a path: chains and composite paths expanded recursively.

    Composite paths (Dubins, continuous-curvature) expose their pieces as ``.elements``;
    chains as ``.segments``.  Anything else is returned as itself.
    """
    if isinstance(path, Chain):
        return [p for seg in path.segments for p in flatten(seg)]
    elements = getattr(path, "elements", None)
    if elements is not None:
        return [p for seg in elements for p in flatten(seg)]
    return [path]
