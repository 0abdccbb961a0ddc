"""Dubins paths: the six words LSL, LSR, RSL, RSR, RLR, LRL, with a radius per arc.

A Dubins path joins two poses by three pieces of constant curvature: two turns joined by a
straight (CSC words) or three turns (CCC words).  Every arc may have its own radius, which is
how the safety-circle heuristic bends a path (shrink a radius toward ``1 / kappa_max``) and
how the cooperative loop stretches one (enlarge it).

Geometry (Dubins 1957; Shkel & Lumelsky 2001, generalised to unequal radii).  A turn of
direction ``d`` (``+1`` left, ``-1`` right) and radius ``r`` from a pose with heading ``h``
runs on the circle centred ``r`` to the side ``d`` of the pose, at ``p + d r n(h)`` with
``n(h) = (-sin h, cos h)``.

* CSC: the straight runs along a common tangent of the first circle ``c1`` (``d1, r1``) and
  the last ``c2`` (``d2, r2``).  With ``D = c2 - c1`` and ``k = d2 r2 - d1 r1``, the tangent
  direction ``t`` and length ``L`` satisfy ``D = L t + k n(t)``, so ``L = sqrt(|D|^2 - k^2)``
  (outer tangents for LSL/RSR, ``k = +-(r2 - r1)``; inner for LSR/RSL, ``k = +-(r1 + r2)``,
  which do not exist when the circles overlap).
* CCC: the middle circle (radius ``r2``, opposite direction) touches both end circles from
  outside, so its centre closes a triangle with sides ``r1 + r2``, ``r2 + r3`` and
  ``|c3 - c1|`` (law of cosines).  The triangle can be folded to either side of ``c1 c3``:
  both are paths of the word, one with a middle arc longer than a half turn and one shorter.
  The word's path is the shorter of the two.

A word's path is unique once every arc sweep is taken in ``[0, 2 pi)``.  Degenerate poses
are resolved explicitly: when the two circles of an outer tangent coincide the tangent
direction is undefined, and the path is taken to turn on the last circle only (first arc
and straight of length zero); likewise for a CCC word whose end circles coincide.  Circles
that touch to within rounding (a zero tangent length, a flat CCC triangle) are snapped to
touching exactly: there the geometry is sqrt-sensitive to rounding, and an unsnapped
1e-16 error would become a 1e-8 error in a tangent direction, enough to turn a zero arc into
a full loop (see :data:`FEASIBILITY_TOLERANCE`).

The scalar path (:func:`path`, :func:`shortest`, :func:`candidates`) uses :mod:`math` for
speed and builds the path's :class:`~planner.curves.path.Line` / :class:`~planner.curves.path.Arc`
elements only when they are first needed; :func:`lengths` evaluates the same geometry,
vectorised over batches of pose pairs (row by row with the scalar kernels below
:data:`SMALL_BATCH` pairs, where numpy's per-call overhead dominates).  The per-word kernels
(:func:`csc_pieces`, :func:`ccc_pieces`) are the reference; :func:`csc_words` and
:func:`ccc_words` give the same floats for all four CSC / both CCC words in one pass, and the
shortest word skips the CCC words when Dubins' bound on an optimal CCC path
(:func:`_ccc_length_bound`) proves that neither can be the shortest.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from planner.curves.path import (
    Arc,
    Chain,
    Line,
    _line_arc_poses,
    as_arc_lengths,
    register_segment,
)
from planner.geometry import Pose, wrap_angle

#: The six Dubins words, in the order ties are broken by :func:`shortest`.
WORDS: tuple[str, ...] = ("LSL", "LSR", "RSL", "RSR", "RLR", "LRL")

#: A computed arc sweep within this many radians below a full turn is a rounded zero (the
#: exact sweep would be ``0`` or a tiny negative number), not a near-complete loop.  Rounding
#: in the tangent direction is ~1e-16 rad for well-scaled poses and grows with coordinates
#: far from the origin relative to the pose distance; 1e-10 leaves ample margin while the end
#: pose it can shift (at most ``1e-10`` times the path's extent) stays far below 1e-9.
ANGLE_TOLERANCE = 1e-10
#: A tangent or triangle condition met or violated by at most this fraction of the
#: quantities involved is a rounded equality: the circles touch.  Near touching, the tangent
#: length and the CCC triangle's angles are sqrt-sensitive to rounding (1e-16 becomes
#: 1e-8), which could turn a zero arc into a full loop; snapping them to the touching
#: geometry moves the end pose by only this fraction of the circles' distance.
FEASIBILITY_TOLERANCE = 1e-12
#: Two turning-circle centres closer than this fraction of the problem's scale
#: (radii + coordinate differences) coincide: their connecting direction is rounding noise.
COINCIDENCE_TOLERANCE = 1e-12

_TAU = 2.0 * math.pi
_HALF_PI = 0.5 * math.pi
_SNAP = _TAU - ANGLE_TOLERANCE
_INF = math.inf
_INFEASIBLE = (_INF, _INF, _INF)
_TURN = {"L": 1, "R": -1}
_WORD_INDEX = {w: i for i, w in enumerate(WORDS)}
#: Turn directions of the pieces of each word: +1 left, -1 right, 0 the straight of a CSC
#: word (read-only).
WORD_DIRECTIONS: Mapping[str, tuple[int, ...]] = MappingProxyType(
    {w: tuple(_TURN.get(c, 0) for c in w) for w in WORDS}
)


def _is_ccc(word: str) -> bool:
    return word[1] != "S"


def reversed_word(word: str) -> str:
    """The word of the same path flown backwards with headings reversed.

    Flying a left turn backwards with the heading flipped is a right turn, and the pieces come
    in the opposite order: ``LSR -> LSR``, ``LSL -> RSR``, ``RLR -> LRL``.
    """
    _check_word(word)
    return word[::-1].translate(str.maketrans("LR", "RL"))


# --------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------


def _check_word(word: Any) -> str:
    if not isinstance(word, str) or word not in _WORD_INDEX:
        raise ValueError(f"word must be one of {', '.join(WORDS)}, got {word!r}")
    return word


def _check_radius(name: str, r: Any) -> float:
    if type(r) is float:  # the common case, checked first: this is on the hot path
        value = r
    else:
        try:
            if isinstance(r, (str, bytes, bool)):
                raise TypeError
            value = float(r)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a finite number > 0, got {r!r}") from None
    if not (0.0 < value < _INF):
        raise ValueError(f"{name} must be a finite number > 0, got {r!r}")
    return value


def _as_radii(word: str, radii: Any) -> tuple[float, ...]:
    """Radii of the arcs of ``word``: 2 values (first, last arc) for CSC, 3 for CCC."""
    count = 3 if _is_ccc(word) else 2
    if isinstance(radii, (float, int, np.integer, np.floating)) and not isinstance(radii, bool):
        r = _check_radius("radius", radii)
        return (r,) * count
    try:
        if isinstance(radii, str | bytes):
            raise TypeError
        values = tuple(radii)
    except TypeError:
        raise ValueError(
            f"radii for word {word!r} must be a number or {count} numbers, got {radii!r}"
        ) from None
    if len(values) != count:
        what = "first arc, middle arc, last arc" if count == 3 else "first arc, last arc"
        raise ValueError(
            f"radii for word {word!r} must be a number or {count} numbers ({what}), "
            f"got {len(values)}: {radii!r}"
        )
    return tuple(_check_radius(f"radii[{i}]", v) for i, v in enumerate(values))


def _as_pose(name: str, pose: Any) -> Pose:
    if isinstance(pose, Pose):
        return pose
    try:
        return Pose.from_list(pose)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a Pose or [x, y, heading], got {pose!r}") from exc


# --------------------------------------------------------------------------------------
# Scalar closed forms (math module: this is the hot path of shortest())
#
# Public for the repairs' inner loops, which measure thousands of words: no input checks
# and no exceptions (an infeasible word has infinite lengths); the caller passes valid,
# finite values.  ``dx, dy`` is the end position minus the start's, ``h0, h1`` the
# headings and ``sn0, cs0, sn1, cs1`` their sines and cosines, ``d1, d2`` turn directions
# (+1 left, -1 right).
# --------------------------------------------------------------------------------------


def _sweep(angle: float) -> float:
    """Angle in ``[0, 2 pi)``, a rounded full turn mapped to zero (see ANGLE_TOLERANCE)."""
    a = angle % _TAU
    return 0.0 if a > _SNAP else a


def csc_pieces(
    d1: int,
    d2: int,
    dx: float,
    dy: float,
    h0: float,
    h1: float,
    sn0: float,
    cs0: float,
    sn1: float,
    cs1: float,
    r1: float,
    r2: float,
) -> tuple[float, float, float]:
    """Piece lengths ``(arc, straight, arc)`` of the CSC word ``d1 S d2`` with radii ``r1``,
    ``r2``; all ``inf`` when it does not exist."""
    # Circle centres relative to the start position (keeps coordinates small).
    big_dx = dx - d2 * r2 * sn1 + d1 * r1 * sn0
    big_dy = dy + d2 * r2 * cs1 - d1 * r1 * cs0
    dist2 = big_dx * big_dx + big_dy * big_dy
    k = d2 * r2 - d1 * r1
    eps = COINCIDENCE_TOLERANCE * (r1 + r2 + abs(dx) + abs(dy))
    if dist2 <= eps * eps and abs(k) <= eps:
        # Coincident circles of equal radius: any tangent direction on the turn works.
        return 0.0, 0.0, r2 * _sweep(d2 * (h1 - h0))
    k2 = k * k
    l2 = dist2 - k2
    tol = FEASIBILITY_TOLERANCE * (dist2 + k2)
    if l2 <= tol:
        if l2 < -tol:
            return _INFEASIBLE
        l2 = 0.0  # touching circles (see FEASIBILITY_TOLERANCE)
    length = math.sqrt(l2)
    psi = math.atan2(length * big_dy - k * big_dx, length * big_dx + k * big_dy)
    return r1 * _sweep(d1 * (psi - h0)), length, r2 * _sweep(d2 * (h1 - psi))


def _ccc_triangle(
    d: int,
    dx: float,
    dy: float,
    sn0: float,
    cs0: float,
    sn1: float,
    cs1: float,
    r1: float,
    r2: float,
    r3: float,
) -> tuple[float, float, float, float]:
    """``(dist, phi, cos g1, eps)``: distance and direction from the first end circle to the
    last, the cosine of the triangle's angle at the first (law of cosines), and the
    coincidence threshold."""
    big_dx = dx - d * r3 * sn1 + d * r1 * sn0
    big_dy = dy + d * r3 * cs1 - d * r1 * cs0
    dist = math.hypot(big_dx, big_dy)
    eps = COINCIDENCE_TOLERANCE * (r1 + r3 + abs(dx) + abs(dy))
    if dist <= eps:
        return dist, 0.0, 0.0, eps
    a = r1 + r2
    b = r2 + r3
    return (
        dist,
        math.atan2(big_dy, big_dx),
        (dist * dist + (a - b) * (a + b)) / (2.0 * a * dist),
        eps,
    )


def ccc_pieces(
    d: int,
    dx: float,
    dy: float,
    h0: float,
    h1: float,
    sn0: float,
    cs0: float,
    sn1: float,
    cs1: float,
    r1: float,
    r2: float,
    r3: float,
) -> tuple[float, float, float]:
    """Piece lengths of the shorter of the two paths of the CCC word ``d (-d) d`` with radii
    ``r1, r2, r3``; all ``inf`` when it does not exist."""
    dist, phi, c1, eps = _ccc_triangle(d, dx, dy, sn0, cs0, sn1, cs1, r1, r2, r3)
    if dist <= eps:
        if abs(r1 - r3) <= eps:
            # Coincident end circles: the middle circle may touch them anywhere; touching at
            # the start gives the shorter fold with empty first and middle arcs.
            return 0.0, 0.0, r3 * _sweep(d * (h1 - h0))
        return _INFEASIBLE
    # c1 in [-1, 1] is exactly the triangle inequality for sides r1 + r2, r2 + r3, dist.
    if not (-1.0 - FEASIBILITY_TOLERANCE <= c1 <= 1.0 + FEASIBILITY_TOLERANCE):
        return _INFEASIBLE
    if abs(c1) >= 1.0 - FEASIBILITY_TOLERANCE:
        c1, s1 = math.copysign(1.0, c1), 0.0  # flat triangle (see FEASIBILITY_TOLERANCE)
    else:
        s1 = math.sqrt((1.0 - c1) * (1.0 + c1))
    g1 = math.atan2(s1, c1)
    # The angle at the last circle is measured from the middle circle placed by g1, not by a
    # second law of cosines: near a flat triangle both angles are sqrt-sensitive to rounding,
    # and independent errors would leave a gap between the middle and last arcs.
    a = r1 + r2
    g3 = math.atan2(a * s1, dist - a * c1)
    # Fold sigma = +d: middle arc pi + g1 + g3 (more than a half turn).
    a1 = _sweep(d * (phi - h0) + g1 + _HALF_PI)
    a3 = _sweep(d * (h1 - phi) + g3 + _HALF_PI)
    long = (r1 * a1, r2 * (math.pi + g1 + g3), r3 * a3)
    # Fold sigma = -d: middle arc pi - g1 - g3, which rounding may push just below zero.
    b1 = _sweep(d * (phi - h0) - g1 + _HALF_PI)
    b3 = _sweep(d * (h1 - phi) - g3 + _HALF_PI)
    short = (r1 * b1, r2 * max(0.0, math.pi - g1 - g3), r3 * b3)
    # Summed left to right, as ccc_words and every caller's comparison of totals.
    return short if short[0] + short[1] + short[2] < long[0] + long[1] + long[2] else long


def word_pieces(word: str, start: Pose, end: Pose, radii: tuple[float, ...]) -> tuple[float, ...]:
    """Piece lengths of ``word`` (one of :data:`WORDS`) from ``start`` to ``end`` with arc
    radii ``radii`` (two for CSC, three for CCC); all ``inf`` when the word does not exist.
    Unchecked (see the section notes); :func:`path` is the checked constructor."""
    h0, h1 = start.heading, end.heading
    dx, dy = end.x - start.x, end.y - start.y
    sn0, cs0, sn1, cs1 = math.sin(h0), math.cos(h0), math.sin(h1), math.cos(h1)
    d1, d2, d3 = WORD_DIRECTIONS[word]
    if d2 == 0:
        return csc_pieces(d1, d3, dx, dy, h0, h1, sn0, cs0, sn1, cs1, radii[0], radii[1])
    return ccc_pieces(d1, dx, dy, h0, h1, sn0, cs0, sn1, cs1, radii[0], radii[1], radii[2])


def _why_infeasible(word: str, start: Pose, end: Pose, radii: tuple[float, ...]) -> str:
    dx, dy = end.x - start.x, end.y - start.y
    sn0, cs0 = math.sin(start.heading), math.cos(start.heading)
    sn1, cs1 = math.sin(end.heading), math.cos(end.heading)
    d1, d2, d3 = WORD_DIRECTIONS[word]
    if d2 == 0:
        r1, r2 = radii
        dist = math.hypot(dx - d3 * r2 * sn1 + d1 * r1 * sn0, dy + d3 * r2 * cs1 - d1 * r1 * cs0)
        if d1 != d3:
            return (
                f"its turning circles overlap (centres {dist:.12g} apart, less than "
                f"r1 + r2 = {r1 + r2:.12g}), so they have no inner tangent"
            )
        return (
            f"one turning circle lies inside the other (centres {dist:.12g} apart, less "
            f"than |r1 - r2| = {abs(r1 - r2):.12g}), so they have no outer tangent"
        )
    r1, r2, r3 = radii
    dist = _ccc_triangle(d1, dx, dy, sn0, cs0, sn1, cs1, r1, r2, r3)[0]
    if dist > r1 + 2.0 * r2 + r3:
        return (
            f"its end circles are {dist:.12g} apart, more than r1 + 2 r2 + r3 = "
            f"{r1 + 2.0 * r2 + r3:.12g}, so no middle circle touches both"
        )
    return (
        f"its end circles are {dist:.12g} apart, less than |r1 - r3| = {abs(r1 - r3):.12g}, "
        "so no middle circle touches both from outside"
    )


# --------------------------------------------------------------------------------------
# The path value
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DubinsPath:
    """A Dubins path: ``word``, one radius per arc and the three piece lengths.

    Parameters
    ----------
    start : Pose
        Pose at ``s = 0``.
    word : str
        One of :data:`WORDS`.
    radii : tuple of float
        Arc radii: ``(r1, r2)`` (first and last arc) for CSC words, ``(r1, r2, r3)`` for CCC
        words.  All finite and ``> 0``.
    lengths : tuple of 3 floats
        Arc lengths of the three pieces (finite, ``>= 0``), in the order of the word.

    Notes
    -----
    :attr:`elements` always holds three pieces, one per letter of the word, zero-length ones
    included, so ``elements[i]`` is the piece of ``word[i]``.  Poses and curvature are
    evaluated by a :class:`~planner.curves.path.Chain` of the elements, built on first use.
    """

    start: Pose
    word: str
    radii: tuple[float, ...]
    lengths: tuple[float, float, float]

    def __post_init__(self) -> None:
        if not isinstance(self.start, Pose):
            raise ValueError(f"DubinsPath.start must be a Pose, got {self.start!r}")
        word = self.word
        if not isinstance(word, str) or word not in _WORD_INDEX:
            raise ValueError(f"DubinsPath.word must be one of {', '.join(WORDS)}, got {word!r}")
        object.__setattr__(self, "radii", _as_radii(word, self.radii))
        try:
            if isinstance(self.lengths, (str, bytes)):
                raise TypeError
            lengths = tuple(map(float, self.lengths))
        except (TypeError, ValueError):
            raise ValueError(
                f"DubinsPath.lengths must be 3 finite numbers >= 0, got {self.lengths!r}"
            ) from None
        if len(lengths) != 3 or not all(0.0 <= v < _INF for v in lengths):
            raise ValueError(
                f"DubinsPath.lengths must be 3 finite numbers >= 0, got {self.lengths!r}"
            )
        object.__setattr__(self, "lengths", lengths)

    @property
    def length(self) -> float:
        a, b, c = self.lengths
        return a + b + c

    @property
    def arc_radii(self) -> tuple[float, float, float]:
        """Radius of each of the three pieces, ``inf`` for the straight of a CSC word."""
        if _is_ccc(self.word):
            return self.radii  # type: ignore[return-value]
        return (self.radii[0], _INF, self.radii[1])

    @cached_property
    def elements(self) -> tuple[Line | Arc, Line | Arc, Line | Arc]:
        """The three pieces as :class:`Line` / :class:`Arc`, each starting where the last ends."""
        pieces: list[Line | Arc] = []
        pose = self.start
        for d, r, length in zip(
            WORD_DIRECTIONS[self.word], self.arc_radii, self.lengths, strict=True
        ):
            piece: Line | Arc = Line(pose, length) if d == 0 else Arc(pose, d / r, length)
            pieces.append(piece)
            pose = piece.end
        return tuple(pieces)  # type: ignore[return-value]

    @cached_property
    def _chain(self) -> Chain:
        return Chain(self.elements)

    @cached_property
    def _walk(self) -> tuple[tuple[float, float, float], ...]:
        """``(x, y, heading)`` at the start of each piece and at the end: the poses of
        :attr:`elements`, bit for bit (the closed forms of ``Line.end`` and ``Arc.end``,
        curvature ``d / r``, in their operation order), without building them."""
        start = self.start
        x, y, h = start.x, start.y, start.heading
        out = [(x, y, h)]
        for d, r, length in zip(
            WORD_DIRECTIONS[self.word], self.arc_radii, self.lengths, strict=True
        ):
            if d == 0:
                x, y = x + length * math.cos(h), y + length * math.sin(h)
            else:
                k = d / r
                h1 = h + k * length
                x = x + (math.sin(h1) - math.sin(h)) / k
                y = y - (math.cos(h1) - math.cos(h)) / k
                h = wrap_angle(h1)
            out.append((x, y, h))
        return tuple(out)

    @cached_property
    def end(self) -> Pose:
        """Pose at ``s = length``: ``elements[2].end`` bit for bit, without building the
        elements (the stretch and the chains ask for thousands of ends, and three pieces
        with their poses cost several times the walk)."""
        return Pose(*self._walk[3])

    @cached_property
    def _table(self) -> np.ndarray | None:
        """The rows of ``Chain(elements)``'s line-and-arc table (offset, length, x, y,
        heading, curvature, cos, sin of the pieces that have length), the same numbers
        without building the chain; None for a path of zero length."""
        rows = []
        offset = 0.0
        for (x, y, h), d, r, length in zip(
            self._walk[:3], WORD_DIRECTIONS[self.word], self.arc_radii, self.lengths, strict=True
        ):
            if length > 0.0:
                k = d / r if d != 0 else 0.0
                rows.append((offset, length, x, y, h, k, math.cos(h), math.sin(h)))
            offset += length  # the chain's cumulative offsets, summed in the same order
        return np.array(rows, dtype=float) if rows else None

    def poses(self, s: ArrayLike) -> np.ndarray:
        """Poses ``(N, 3)`` (``x, y, heading``) at arc lengths ``s`` ``(N,)``: those of
        ``Chain(elements)``, from the same table."""
        table = self._table
        if table is None:
            return self._chain.poses(s)
        return _line_arc_poses(table, as_arc_lengths(s, self.length))

    def curvature(self, s: ArrayLike) -> np.ndarray:
        """Signed curvature ``(N,)`` at arc lengths ``s`` ``(N,)``: ``+-1/r`` on arcs, 0 on
        the straight (at a joint, the value of the later piece)."""
        return self._chain.curvature(s)

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": "dubins",
            "start": self.start.to_list(),
            "word": self.word,
            "radii": list(self.radii),
            "lengths": list(self.lengths),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> DubinsPath:
        missing = [k for k in ("start", "word", "radii", "lengths") if k not in d]
        if missing:
            raise ValueError(f"a dubins segment needs keys {missing}, got keys {sorted(d)}")
        return cls(Pose.from_list(d["start"]), d["word"], tuple(d["radii"]), tuple(d["lengths"]))


register_segment("dubins", DubinsPath.from_dict)


def path_from_pieces(
    start: Pose, word: str, radii: tuple[float, ...], lengths: tuple[float, float, float]
) -> DubinsPath:
    """A DubinsPath from values valid by construction (e.g. :func:`word_pieces` of the same
    poses, word and radii), skipping ``__post_init__``'s checks: they would be a third of the
    cost of :func:`shortest`.  Unchecked: wrong values make a wrong path."""
    p = object.__new__(DubinsPath)
    object.__setattr__(p, "start", start)
    object.__setattr__(p, "word", word)
    object.__setattr__(p, "radii", radii)
    object.__setattr__(p, "lengths", lengths)
    return p


# --------------------------------------------------------------------------------------
# Public constructors
# --------------------------------------------------------------------------------------


def path(
    start: Pose | Sequence[float],
    end: Pose | Sequence[float],
    word: str,
    radii: float | Sequence[float],
    *,
    min_radius: float | None = None,
) -> DubinsPath:
    """The Dubins path of ``word`` from ``start`` to ``end`` with the given arc radii.

    Parameters
    ----------
    start, end : Pose or sequence of 3 floats
        End poses ``(x, y, heading)``.
    word : str
        One of :data:`WORDS`.
    radii : float or sequence of float
        One radius for every arc, or one per arc: ``(r1, r2)`` for CSC words (first, last
        arc), ``(r1, r2, r3)`` for CCC words.
    min_radius : float, optional
        When given, every radius must be at least this (the UAV's ``1 / kappa_max``).

    Returns
    -------
    DubinsPath
        For CCC words, the shorter of the word's two paths.

    Raises
    ------
    ValueError
        On an unknown word, a bad radius or radius count, or when ``word`` cannot connect
        the poses with these radii (the message names the word and the reason).
    """
    word = _check_word(word)
    start = _as_pose("start", start)
    end = _as_pose("end", end)
    radii_t = _as_radii(word, radii)
    if min_radius is not None:
        rmin = _check_radius("min_radius", min_radius)
        for i, r in enumerate(radii_t):
            if r < rmin:
                raise ValueError(
                    f"radii[{i}] of word {word!r} is {r!r}, below the minimum radius {rmin!r}"
                )
    pieces = word_pieces(word, start, end, radii_t)
    if pieces[0] == _INF:
        raise ValueError(
            f"word {word!r} cannot connect {start} to {end} with radii {radii_t}: "
            f"{_why_infeasible(word, start, end, radii_t)}"
        )
    return path_from_pieces(start, word, radii_t, pieces)  # type: ignore[arg-type]


def all_word_pieces(start: Pose, end: Pose, r: float) -> list[tuple[float, float, float]]:
    """:func:`word_pieces` of every word of :data:`WORDS`, in that order, at one radius
    ``r`` (unchecked)."""
    return _all_pieces_at(end.x - start.x, end.y - start.y, start.heading, end.heading, r)


def _all_pieces_at(
    dx: float, dy: float, h0: float, h1: float, r: float
) -> list[tuple[float, float, float]]:
    """:func:`all_word_pieces` from the end position relative to the start, ``dx, dy``."""
    sn0, cs0, sn1, cs1 = math.sin(h0), math.cos(h0), math.sin(h1), math.cos(h1)
    out = csc_words(dx, dy, h0, h1, sn0, cs0, sn1, cs1, r, r)
    out += ccc_words(dx, dy, h0, h1, sn0, cs0, sn1, cs1, r, r, r)
    return out


def csc_words(
    dx: float,
    dy: float,
    h0: float,
    h1: float,
    sn0: float,
    cs0: float,
    sn1: float,
    cs1: float,
    r1: float,
    r2: float,
) -> list[tuple[float, float, float]]:
    """:func:`csc_pieces` of LSL, LSR, RSL and RSR (in that order) with radii ``r1``, ``r2``,
    the same floats in one pass (the repairs and the stretch measure thousands of legs, and
    four kernel calls cost about twice the geometry).  ``d r`` is ``+-r`` exactly, so the
    circle offsets ``r sin h``, ``r cos h`` are computed once and added or subtracted, and
    ``k = d2 r2 - d1 r1`` is one of ``r2 - r1``, ``-(r2 + r1)``, ``r2 + r1``, ``r1 - r2``."""
    rs0, rc0, rs1, rc1 = r1 * sn0, r1 * cs0, r2 * sn1, r2 * cs1
    eps = COINCIDENCE_TOLERANCE * (r1 + r2 + abs(dx) + abs(dy))
    # The last circle's centre relative to the start, for a left / right last turn.
    xl, xr, yl, yr = dx - rs1, dx + rs1, dy + rc1, dy - rc1
    out: list[tuple[float, float, float]] = []
    for d1, d2, bdx, bdy, k in (
        (1, 1, xl + rs0, yl - rc0, r2 - r1),
        (1, -1, xr + rs0, yr - rc0, -(r2 + r1)),
        (-1, 1, xl - rs0, yl + rc0, r2 + r1),
        (-1, -1, xr - rs0, yr + rc0, r1 - r2),
    ):
        dist2 = bdx * bdx + bdy * bdy
        if dist2 <= eps * eps and abs(k) <= eps:
            c = d2 * (h1 - h0) % _TAU
            out.append((0.0, 0.0, r2 * (0.0 if c > _SNAP else c)))
            continue
        k2 = k * k
        l2 = dist2 - k2
        tol = FEASIBILITY_TOLERANCE * (dist2 + k2)
        if l2 <= tol:
            if l2 < -tol:
                out.append(_INFEASIBLE)
                continue
            l2 = 0.0
        length = math.sqrt(l2)
        psi = math.atan2(length * bdy - k * bdx, length * bdx + k * bdy)
        a = d1 * (psi - h0) % _TAU
        c = d2 * (h1 - psi) % _TAU
        out.append((r1 * (0.0 if a > _SNAP else a), length, r2 * (0.0 if c > _SNAP else c)))
    return out


def ccc_words(
    dx: float,
    dy: float,
    h0: float,
    h1: float,
    sn0: float,
    cs0: float,
    sn1: float,
    cs1: float,
    r1: float,
    r2: float,
    r3: float,
) -> list[tuple[float, float, float]]:
    """:func:`ccc_pieces` of RLR and LRL (in that order) with radii ``r1, r2, r3``, the same
    floats in one pass (the end circles' offsets computed once, as in :func:`csc_words`)."""
    rs0, rc0, rs1, rc1 = r1 * sn0, r1 * cs0, r3 * sn1, r3 * cs1
    eps = COINCIDENCE_TOLERANCE * (r1 + r3 + abs(dx) + abs(dy))
    a = r1 + r2
    b = r2 + r3
    ab = (a - b) * (a + b)
    out: list[tuple[float, float, float]] = []
    for d, bdx, bdy in ((-1, dx + rs1 - rs0, dy - rc1 + rc0), (1, dx - rs1 + rs0, dy + rc1 - rc0)):
        dist = math.hypot(bdx, bdy)
        if dist <= eps:
            if abs(r1 - r3) <= eps:
                c = d * (h1 - h0) % _TAU
                out.append((0.0, 0.0, r3 * (0.0 if c > _SNAP else c)))
            else:
                out.append(_INFEASIBLE)
            continue
        c1 = (dist * dist + ab) / (2.0 * a * dist)
        if not (-1.0 - FEASIBILITY_TOLERANCE <= c1 <= 1.0 + FEASIBILITY_TOLERANCE):
            out.append(_INFEASIBLE)
            continue
        if abs(c1) >= 1.0 - FEASIBILITY_TOLERANCE:
            c1, s1 = math.copysign(1.0, c1), 0.0
        else:
            s1 = math.sqrt((1.0 - c1) * (1.0 + c1))
        phi = math.atan2(bdy, bdx)
        g1 = math.atan2(s1, c1)
        g3 = math.atan2(a * s1, dist - a * c1)
        u, v = d * (phi - h0), d * (h1 - phi)
        p, q = (u + g1 + _HALF_PI) % _TAU, (v + g3 + _HALF_PI) % _TAU
        long = (
            r1 * (0.0 if p > _SNAP else p),
            r2 * (math.pi + g1 + g3),
            r3 * (0.0 if q > _SNAP else q),
        )
        p, q = (u - g1 + _HALF_PI) % _TAU, (v - g3 + _HALF_PI) % _TAU
        short = (
            r1 * (0.0 if p > _SNAP else p),
            r2 * max(0.0, math.pi - g1 - g3),
            r3 * (0.0 if q > _SNAP else q),
        )
        shorter = short[0] + short[1] + short[2] < long[0] + long[1] + long[2]
        out.append(short if shorter else long)
    return out


def candidates(
    start: Pose | Sequence[float], end: Pose | Sequence[float], radius: float
) -> tuple[DubinsPath, ...]:
    """Every feasible word's path with all arcs of ``radius``, shortest first.

    Ties keep the order of :data:`WORDS`.  LSL and RSR always exist, so the tuple holds
    between two and six paths.
    """
    start = _as_pose("start", start)
    end = _as_pose("end", end)
    r = _check_radius("radius", radius)
    found = [(sum(p), i, p) for i, p in enumerate(all_word_pieces(start, end, r)) if p[0] != _INF]
    found.sort()
    return tuple(
        path_from_pieces(start, WORDS[i], (r,) * (3 if i >= 4 else 2), p) for _, i, p in found
    )


def shortest(
    start: Pose | Sequence[float], end: Pose | Sequence[float], radius: float
) -> DubinsPath:
    """The shortest Dubins path from ``start`` to ``end`` with every arc of ``radius``.

    Ties go to the first word in :data:`WORDS`.
    """
    start = _as_pose("start", start)
    end = _as_pose("end", end)
    r = _check_radius("radius", radius)
    best_i, _, best = _shortest_word_at(
        end.x - start.x, end.y - start.y, start.heading, end.heading, r
    )
    return path_from_pieces(start, WORDS[best_i], (r,) * (3 if best_i >= 4 else 2), best)


def shortest_with_radii(
    start: Pose | Sequence[float],
    end: Pose | Sequence[float],
    radii_by_position: Sequence[float],
) -> DubinsPath:
    """The shortest Dubins path over every word, with a radius per arc position.

    Each word takes its radii from ``radii_by_position = (r_first, r_middle, r_last)``:
    CSC words use ``(r_first, r_last)``, CCC words all three.  This is the inner loop of the
    curvature repair, so the word lengths are compared straight from the closed forms
    (about 5x faster than six :func:`path` calls, which validate and raise per word).

    Parameters
    ----------
    start, end : Pose or sequence of 3 floats
        End poses ``(x, y, heading)``.
    radii_by_position : sequence of 3 floats
        Finite radii ``> 0`` of the first, middle and last arc.

    Returns
    -------
    DubinsPath
        The word of least length; ties go to the first word in :data:`WORDS`.  Equal to
        ``path(start, end, word, radii)`` for that word.

    Raises
    ------
    ValueError
        On bad poses or radii, or when no word joins the poses with these radii.  With
        unequal end radii LSL or RSR can fail (one circle inside the other) but not both:
        the two centre distances sum to at least ``|2 r_last n(h1) - 2 r_first n(h0)| >=
        2 |r_first - r_last|``; the error guards rounding at that touching limit.
    """
    start = _as_pose("start", start)
    end = _as_pose("end", end)
    try:
        if isinstance(radii_by_position, str | bytes):
            raise TypeError
        values = tuple(radii_by_position)
    except TypeError:
        raise ValueError(
            f"radii_by_position must be 3 numbers (first, middle, last arc), "
            f"got {radii_by_position!r}"
        ) from None
    if len(values) != 3:
        raise ValueError(
            f"radii_by_position must be 3 numbers (first, middle, last arc), got "
            f"{len(values)}: {radii_by_position!r}"
        )
    r1, r2, r3 = (_check_radius(f"radii_by_position[{i}]", v) for i, v in enumerate(values))
    csc, ccc = (r1, r3), (r1, r2, r3)
    best_word, best_len = "", _INF
    best: tuple[float, ...] = _INFEASIBLE
    for word in WORDS:
        pieces = word_pieces(word, start, end, csc if word[1] == "S" else ccc)
        total = pieces[0] + pieces[1] + pieces[2]
        if total < best_len:
            best_word, best_len, best = word, total, pieces
    if not best_word:
        raise ValueError(
            f"no Dubins word joins {start} to {end} with radii (first, middle, last arc) {ccc}"
        )
    return path_from_pieces(start, best_word, csc if best_word[1] == "S" else ccc, best)  # type: ignore[arg-type]


# --------------------------------------------------------------------------------------
# Vectorised shortest lengths
# --------------------------------------------------------------------------------------


def _sweep_v(angle: np.ndarray) -> np.ndarray:
    """:func:`_sweep` for arrays: shifting the cut by ANGLE_TOLERANCE puts a rounded full turn
    just below zero, where the clamp makes it zero (np.mod is several times slower)."""
    a = angle + ANGLE_TOLERANCE
    a *= 1.0 / _TAU
    np.floor(a, out=a)
    a *= -_TAU
    a += angle
    return np.maximum(a, 0.0, out=a)


def _as_float_array(name: str, a: Any) -> np.ndarray:
    try:
        if isinstance(a, str | bytes):
            raise TypeError
        return np.asarray(a, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numeric, got {a!r}") from None


def _as_pose_array(name: str, a: ArrayLike) -> np.ndarray:
    arr = _as_float_array(name, a)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3) of x, y, heading, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got non-finite values")
    return arr


def lengths(starts: ArrayLike, ends: ArrayLike, radius: float | ArrayLike) -> np.ndarray:
    """Shortest Dubins path length for each pose pair, vectorised.

    Parameters
    ----------
    starts, ends : array_like, shape (N, 3)
        Pose pairs as rows ``x, y, heading``.
    radius : float or array_like, shape (N,)
        Turn radius (all arcs), one for all pairs or one per pair; finite and ``> 0``.

    Returns
    -------
    ndarray, shape (N,)
        ``shortest(starts[i], ends[i], radius[i]).length`` for every ``i``: bit for bit when
        ``N <`` :data:`SMALL_BATCH` (the rows are evaluated with the scalar kernels of
        :func:`shortest`), to rounding (a few ``1e-15`` relative; the vectorised geometry works
        in units of the radius) above.
    """
    p0 = _as_pose_array("starts", starts)
    p1 = _as_pose_array("ends", ends)
    if p0.shape != p1.shape:
        raise ValueError(f"starts and ends must have the same shape, got {p0.shape} and {p1.shape}")
    n = p0.shape[0]
    r = _radius_array(radius, n)
    if n < SMALL_BATCH:
        return np.array(_rowwise(p0, p1, r)[0], dtype=float)
    out = np.empty(n)
    # Chunks keep the temporaries cache-resident; whole-batch temporaries are ~1.5x slower.
    for i in range(0, n, _CHUNK):
        j = min(n, i + _CHUNK)
        out[i:j] = _unit_lengths(p0[i:j], p1[i:j], r[i:j])
    return out


def _radius_array(radius: float | ArrayLike, n: int) -> np.ndarray:
    """``radius`` as ``(n,)``: one number for all pairs or one per pair, finite, ``> 0``."""
    r = _as_float_array("radius", radius)
    if r.ndim == 0:
        return np.full(n, _check_radius("radius", radius if isinstance(radius, bool) else float(r)))
    if r.shape != (n,):
        raise ValueError(f"radius must be a number or have shape ({n},), got {r.shape}")
    if not np.all(np.isfinite(r) & (r > 0.0)):
        raise ValueError("radius must be finite and > 0 for every pair")
    return r


@dataclass(frozen=True)
class ShortestSummary:
    """Lengths and total turning of the shortest Dubins paths of many pose pairs."""

    length: np.ndarray  #: ``(N,)`` as :func:`lengths`
    turning: np.ndarray  #: ``(N,)`` radians turned on the arcs (the arcs' lengths / radius)


def lengths_and_turning(
    starts: ArrayLike, ends: ArrayLike, radius: float | ArrayLike, *, rowwise: bool | None = None
) -> ShortestSummary:
    """:func:`lengths`, and how much each shortest path turns, vectorised.

    Parameters
    ----------
    starts, ends : array_like, shape (N, 3)
        Pose pairs as rows ``x, y, heading``.
    radius : float or array_like, shape (N,)
        Turn radius of every arc, one for all pairs or one per pair; finite and ``> 0``.
    rowwise : bool, optional
        None (default): row by row with the scalar kernels when ``N <``
        :data:`SMALL_BATCH`, vectorised above (the faster for each size).  False: always
        vectorised, so that a row's numbers are those of the vectorised geometry whatever
        the batch's size (a caller remembering rows measured in batches of different sizes
        needs them computed one way).  True: always row by row.

    Returns
    -------
    ShortestSummary
        ``length[i]`` and ``turning[i]`` of ``shortest(starts[i], ends[i], radius[i])``
        (turning: the sum of its arcs' lengths divided by the radius); read-only arrays.
        Bit for bit when evaluated row by row (with the scalar kernels of
        :func:`shortest`), to rounding when vectorised (the vectorised geometry works in
        units of the radius; both values agree with :func:`lengths` of the same rows).
    """
    p0 = _as_pose_array("starts", starts)
    p1 = _as_pose_array("ends", ends)
    if p0.shape != p1.shape:
        raise ValueError(f"starts and ends must have the same shape, got {p0.shape} and {p1.shape}")
    if rowwise is not None and not isinstance(rowwise, bool):
        raise ValueError(f"rowwise must be None, True or False, got {rowwise!r}")
    n = p0.shape[0]
    r = _radius_array(radius, n)
    if rowwise or (rowwise is None and n < SMALL_BATCH):
        rows = _rowwise(p0, p1, r)
        length, turning = np.array(rows[0], dtype=float), np.array(rows[1], dtype=float)
    elif n == 1:
        # numpy may take other loops for a single element (a one-row column counts as
        # contiguous): the row is measured as one of two, as in every larger batch.
        length, turning = _unit_words(np.repeat(p0, 2, axis=0), np.repeat(p1, 2, axis=0), r[[0, 0]])
        length, turning = length[:1].copy(), turning[:1].copy()
    else:
        length, turning = _unit_words(p0, p1, r)
    length.flags.writeable = False
    turning.flags.writeable = False
    return ShortestSummary(length, turning)


#: Pose pairs per chunk in :func:`lengths`.
_CHUNK = 8192
#: Batches of fewer pose pairs than this are evaluated row by row with the scalar kernels of
#: :func:`shortest`: the vectorised path costs ~140 us whatever the batch size (about 150
#: small numpy operations), a row of scalar kernels ~6 us.  Measured crossover on the
#: reference 2-core machine: ~22 rows (both ~140 us, CPU time, best of many calls).
SMALL_BATCH = 22


def _rowwise(p0: np.ndarray, p1: np.ndarray, r: np.ndarray) -> tuple[list[float], list[float]]:
    """Shortest lengths and turning, row by row, with exactly the arithmetic of
    :func:`shortest` (same kernels, same word order and tie-breaking, same sum of pieces):
    ``length[i] == shortest(p0[i], p1[i], r[i]).length`` bit for bit, and ``turning[i]``
    is the sum of that path's arc lengths divided by ``r[i]``."""
    length: list[float] = []
    turning: list[float] = []
    for (x0, y0, h0), (x1, y1, h1), rr in zip(p0.tolist(), p1.tolist(), r.tolist(), strict=True):
        total, turn = _shortest_at(x1 - x0, y1 - y0, h0, h1, rr)
        length.append(total)
        turning.append(turn)
    return length, turning


def shortest_length_and_turning(start: Pose, end: Pose, r: float) -> tuple[float, float]:
    """``(length, turning)`` of ``shortest(start, end, r)`` without building it, unchecked:
    the arithmetic of :func:`lengths_and_turning`'s small batches (bit for bit), for
    callers that measure many single legs and cannot afford a path or the batch's checks.
    ``start`` and ``end`` need only ``x``, ``y`` and ``heading``.

    Returns
    -------
    length : float
        ``shortest(start, end, r).length`` exactly.
    turning : float
        The sum of that path's arc lengths divided by ``r``.
    """
    return _shortest_at(end.x - start.x, end.y - start.y, start.heading, end.heading, r)


def _shortest_at(dx: float, dy: float, h0: float, h1: float, r: float) -> tuple[float, float]:
    best_i, best_len, best = _shortest_word_at(dx, dy, h0, h1, r)
    arcs = best_len if best_i >= 4 else best[0] + best[2]
    return best_len, arcs / r


#: :func:`_shortest_word_at` skips the CCC words when the shortest CSC word is below
#: :func:`_ccc_length_bound` by more than this share of the problem's scale
#: (``r + |dx| + |dy|``).  The bound holds for the exact paths; the computed lengths are
#: within ~1e-12 of the scale, except at a touching limit, where FEASIBILITY_TOLERANCE's
#: snap of the end circles' distance moves a CCC length by up to ~6e-6 r.  The skip stays
#: sound there for a geometric reason: a computed CCC is at least pi r, the bound is then at
#: most pi r + 3e-6 r, and end circles ~4r apart force ``|dx| + |dy| >= 2r``, so the slack
#: is at least 3e-6 r.
CCC_BOUND_SLACK = 1e-6


def _ccc_length_bound(
    dx: float, dy: float, sn0: float, cs0: float, sn1: float, cs1: float, r: float
) -> float:
    """A lower bound on any CCC word that is shorter than every CSC word (all arcs ``r``).

    Dubins (1957): of the paths with curvature at most ``1 / r``, a shortest is CSC or CCC,
    and a CCC one has a middle arc longer than ``pi r``, i.e. it is the long fold, whose
    middle arc is ``r (pi + 2 g)`` with ``cos g = D / (4 r)`` (``D`` its end circles'
    distance; equal radii make the triangle isosceles).  If a CCC word (either fold) is
    shorter than every CSC word, a shortest path is shorter than every CSC word too, so it is
    the long fold of LRL or RLR; the word is at least as long as it, hence at least
    ``r (pi + 2 g)`` for the larger ``D`` of LRL's and RLR's end circles.  ``-inf`` (no
    bound) when either pair nearly coincides, where the CCC kernel resolves the degenerate
    geometry by its own rule."""
    rs0, rc0, rs1, rc1 = r * sn0, r * cs0, r * sn1, r * cs1
    left = math.hypot(dx - rs1 + rs0, dy + rc1 - rc0)
    right = math.hypot(dx + rs1 - rs0, dy - rc1 + rc0)
    far = max(left, right)
    if min(left, right) <= CCC_BOUND_SLACK * (r + abs(dx) + abs(dy)):
        return -_INF
    return r * (math.pi + 2.0 * math.acos(min(1.0, far / (4.0 * r))))


def _shortest_word_at(
    dx: float, dy: float, h0: float, h1: float, r: float
) -> tuple[int, float, tuple[float, float, float]]:
    """``(index in WORDS, length, pieces)`` of the shortest word with every arc ``r``: the
    minimum over :func:`all_word_pieces` (the same floats, ties to the first word), with the
    CCC words measured only when :func:`_ccc_length_bound` leaves them a chance."""
    sn0, cs0, sn1, cs1 = math.sin(h0), math.cos(h0), math.sin(h1), math.cos(h1)
    best_i, best_len, best = 0, _INF, _INFEASIBLE
    for i, p in enumerate(csc_words(dx, dy, h0, h1, sn0, cs0, sn1, cs1, r, r)):
        total = p[0] + p[1] + p[2]
        if total < best_len:
            best_i, best_len, best = i, total, p
    # The bound is on a CCC word strictly shorter than the shortest path.  A CSC path
    # without a straight (two touching arcs) is also a CCC one with an empty arc: the two
    # words measure the same path to an ulp, and rounding decides; those are measured.
    slack = CCC_BOUND_SLACK * (r + abs(dx) + abs(dy))
    # (The bound is at most 2 pi r: above that it is not worth computing.)
    if (
        best[1] > slack
        and best_len + slack < _TAU * r
        and best_len + slack < _ccc_length_bound(dx, dy, sn0, cs0, sn1, cs1, r)
    ):
        return best_i, best_len, best
    for i, p in enumerate(ccc_words(dx, dy, h0, h1, sn0, cs0, sn1, cs1, r, r, r), start=4):
        total = p[0] + p[1] + p[2]
        if total < best_len:
            best_i, best_len, best = i, total, p
    return best_i, best_len, best


def _unit_frame(p0: np.ndarray, p1: np.ndarray, r: np.ndarray) -> tuple:
    """The end pose offset in units of the radius (every word's geometry then has unit
    circles), the headings with their sines and cosines, and the tolerances."""
    x = (p1[:, 0] - p0[:, 0]) / r
    y = (p1[:, 1] - p0[:, 1]) / r
    h0 = p0[:, 2]
    h1 = p1[:, 2]
    sn0, cs0, sn1, cs1 = np.sin(h0), np.cos(h0), np.sin(h1), np.cos(h1)
    eps = COINCIDENCE_TOLERANCE * (2.0 + np.abs(x) + np.abs(y))
    return x, y, h0, h1, sn0, cs0, sn1, cs1, eps, 1.0 + FEASIBILITY_TOLERANCE


def _unit_lengths(p0: np.ndarray, p1: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Shortest lengths for pose rows ``p0``, ``p1`` ``(n, 3)`` and radii ``r`` ``(n,)``."""
    x, y, h0, h1, sn0, cs0, sn1, cs1, eps, lim = _unit_frame(p0, p1, r)
    best = _same_side(1, x, y, h0, h1, sn0, cs0, sn1, cs1, eps, lim, False)[0]
    np.minimum(best, _same_side(-1, x, y, h0, h1, sn0, cs0, sn1, cs1, eps, lim, False)[0], out=best)
    np.minimum(best, _inner(1, x, y, h0, h1, sn0, cs0, sn1, cs1)[0], out=best)
    np.minimum(best, _inner(-1, x, y, h0, h1, sn0, cs0, sn1, cs1)[0], out=best)
    best *= r
    return best


def _unit_words(p0: np.ndarray, p1: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Shortest lengths and their total turning (radians), pose rows ``(n, 3)``, radii
    ``(n,)``.

    Both turn directions go through :func:`_same_side` and :func:`_inner` as one stacked
    batch (``d = +1`` rows, then ``d = -1`` rows): elementwise the same operations on the
    same numbers, at half the numpy calls (their overhead is most of a small batch's cost).
    """
    x, y, h0, h1, sn0, cs0, sn1, cs1, eps, lim = _unit_frame(p0, p1, r)
    n = x.shape[0]
    d = np.repeat(_DIRECTIONS, n)
    rows = [np.concatenate((a, a)) for a in (x, y, h0, h1, sn0, cs0, sn1, cs1)]
    same, same_line = _same_side(d, *rows, np.concatenate((eps, eps)), lim)
    inner, inner_line = _inner(d, *rows)
    best, straight = same[:n], same_line[:n]
    # The words' order: same side left, same side right, inner left, inner right.
    for total, line in (
        (same[n:], same_line[n:]),
        (inner[:n], inner_line[:n]),
        (inner[n:], inner_line[n:]),
    ):
        shorter = total < best
        best = np.where(shorter, total, best)
        straight = np.where(shorter, line, straight)
    # In units of the radius, an arc's length is its turning angle.
    return best * r, best - straight


#: The first turn's direction of the two stacked halves in :func:`_unit_words`.
_DIRECTIONS = np.array([1.0, -1.0])


def _same_side(
    d: float | np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    h0: np.ndarray,
    h1: np.ndarray,
    sn0: np.ndarray,
    cs0: np.ndarray,
    sn1: np.ndarray,
    cs1: np.ndarray,
    eps: np.ndarray,
    lim: float,
    with_straight: bool = True,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Shorter of the CSC word ``d S d`` and the CCC word ``d (-d) d`` (unit radii): both
    join the same two end circles.  Returns the length and its straight part."""
    big_dx = x - d * (sn1 - sn0)
    big_dy = y + d * (cs1 - cs0)
    dist = np.sqrt(big_dx * big_dx + big_dy * big_dy)
    phi = np.arctan2(big_dy, big_dx)
    coincident = dist <= eps
    turn = _sweep_v(d * (h1 - h0))
    # CSC with k = 0: the straight is parallel to c2 - c1.
    u = d * (phi - h0)
    v = d * (h1 - phi)
    csc = _sweep_v(u) + dist + _sweep_v(v)
    # CCC: isosceles triangle, cos g1 = cos g3 = dist / 4; flat when within tolerance of 1.
    c = 0.25 * dist
    g = np.arccos(np.where(c >= 1.0 - FEASIBILITY_TOLERANCE, 1.0, c))
    long = _sweep_v(u + g + _HALF_PI) + (math.pi + 2.0 * g) + _sweep_v(v + g + _HALF_PI)
    short = (
        _sweep_v(u - g + _HALF_PI) + np.maximum(0.0, math.pi - 2.0 * g) + _sweep_v(v - g + _HALF_PI)
    )
    ccc = np.where(c <= lim, np.minimum(long, short), _INF)
    total = np.where(coincident, turn, np.minimum(csc, ccc))
    if not with_straight:
        return total, None
    straight = np.where(~coincident & (csc <= ccc), dist, 0.0)
    return total, straight


def _inner(
    d1: float | np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    h0: np.ndarray,
    h1: np.ndarray,
    sn0: np.ndarray,
    cs0: np.ndarray,
    sn1: np.ndarray,
    cs1: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The CSC word ``d1 S -d1`` (unit radii), ``inf`` where its circles overlap; the
    length and its straight part."""
    big_dx = x + d1 * (sn1 + sn0)
    big_dy = y - d1 * (cs1 + cs0)
    dist2 = big_dx * big_dx + big_dy * big_dy
    k = -2.0 * d1
    l2 = dist2 - 4.0
    tol = FEASIBILITY_TOLERANCE * (dist2 + 4.0)
    feasible = l2 >= -tol
    length = np.sqrt(np.where(l2 <= tol, 0.0, l2))
    psi = np.arctan2(length * big_dy - k * big_dx, length * big_dx + k * big_dy)
    total = _sweep_v(d1 * (psi - h0)) + length + _sweep_v(d1 * (psi - h1))
    return np.where(feasible, total, _INF), length
