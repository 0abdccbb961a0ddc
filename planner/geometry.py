"""Poses and obstacles, each obstacle with its safety circle and vectorised distances.

Angles are radians, counter-clockwise from +x.  Points are arrays of shape ``(N, 2)``.
Signed distances are negative inside a shape, zero on its boundary, positive outside.

Besides the obstacle values this module holds the closed-form pieces the safety checks and
the intermediate-waypoint algorithm are built from: the smallest enclosing circle of a point
set, where a line segment or a circular arc enters and leaves a circle
(:func:`segment_circle_crossings`, :func:`arc_circle_crossings`), and the distance from points
to a segment or an arc (:func:`min_distance_to_segment`, :func:`min_distance_to_arc`).

An arc is described by its circle (``arc_center``, ``arc_radius``), the polar angle of its
start point about that centre (``start_angle``) and its signed ``sweep`` (positive =
counter-clockwise).  Its parameter is arc length from the start, so the point at parameter
``u`` is ``arc_center + arc_radius * (cos phi, sin phi)`` with
``phi = start_angle + sign(sweep) * u / arc_radius``.  For a path ``Arc`` with start pose
heading ``h`` and turn direction ``d = +-1`` the start angle is ``h - d * pi / 2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "Building",
    "Circle",
    "CircleCrossing",
    "Ellipse",
    "OBSTACLE_TYPES",
    "Obstacle",
    "PieceDistance",
    "Polygon",
    "Pose",
    "Pose3",
    "arc_circle_crossings",
    "as_points",
    "min_distance_to_arc",
    "min_distance_to_segment",
    "radians_to_json_degrees",
    "segment_circle_crossings",
    "smallest_enclosing_circle",
    "wrap_angle",
]

_TWO_PI = 2.0 * math.pi
_EPS = float(np.finfo(float).eps)

#: The incremental enclosing-circle algorithm treats a point as inside when it is no farther
#: than this fraction of the point set's extent outside the current circle: circle centres
#: computed from two or three points carry rounding errors of a few ulps of the extent, and
#: without slack a boundary point judged "outside" by rounding would be forced onto the
#: boundary of a needlessly recomputed circle.  The returned radius is the exact maximum
#: distance to the centre, so containment never depends on this slack; minimality does, by at
#: most this fraction of the extent.
_SEC_RTOL = 1e-13

#: The enclosing circle is unique, so the processing order affects only running time.  A
#: fixed-seed shuffle gives Welzl's expected linear time without any hidden randomness.
_SEC_SHUFFLE_SEED = 20110516

#: Safety cap for the bracketed Newton/bisection of the ellipse distance.  Bisection alone
#: (geometric while the bracket spans more than a factor 4, arithmetic afterwards) reaches
#: adjacent doubles within about 70 steps, so the cap is never the reason to stop.
_ELLIPSE_MAX_ITERATIONS = 128
#: Point coordinates below this fraction of the semi-axis are taken as on the axis.
_ELLIPSE_AXIS_SNAP = 1e-100

#: Point-to-edge distances are evaluated in blocks of at most this many (point, edge) pairs
#: to bound temporary memory for large point sets.
_POLYGON_BLOCK = 1 << 18


_TWO_PI_FLOAT = 2.0 * math.pi


def wrap_angle(a: ArrayLike) -> np.ndarray | float:
    """Angle(s) wrapped to ``(-pi, pi]``; a Python float in, a float out."""
    if isinstance(a, float):
        # Python's float % is numpy's floored mod (fmod, then the divisor added on a sign
        # mismatch), so this is the array branch's arithmetic without the array.
        return math.pi - (math.pi - a) % _TWO_PI_FLOAT
    arr = np.asarray(a, dtype=float)
    w = np.pi - np.mod(np.pi - arr, 2.0 * np.pi)
    return float(w) if arr.ndim == 0 else w


def radians_to_json_degrees(angle: float) -> float:
    """Degrees for a JSON file: the shortest decimal whose ``math.radians`` is ``angle``.

    ``math.degrees(math.radians(30))`` is ``29.999999999999996``; this returns ``30.0`` for
    ``math.radians(30)``, so scenario files round-trip without noise digits.  Whenever some
    double maps back exactly (most angles) the round trip is lossless; for the rest (the
    product with pi/180 skips about one double in ten) the result is ``math.degrees(angle)``,
    which reads back one ulp off.
    """
    deg = math.degrees(angle)
    for digits in range(1, 18):
        candidate = float(f"{deg:.{digits}g}")
        if math.radians(candidate) == angle:
            return candidate
    return deg


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float | np.floating | np.integer) and not isinstance(
        v, bool | np.bool_
    )


def positive_number(name: str, value: Any) -> float:
    """``value`` as a float, checked to be a finite real number > 0 (bools are not numbers).

    Raises
    ------
    ValueError
        Naming ``name`` and the value found.
    """
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return v


def _check_finite(owner: str, **values: float) -> None:
    for name, v in values.items():
        if not (_is_number(v) and math.isfinite(v)):
            raise ValueError(f"{owner}.{name} must be a finite number, got {v!r}")


def _check_positive(owner: str, **values: float) -> None:
    for name, v in values.items():
        if not (_is_number(v) and math.isfinite(v) and v > 0):
            raise ValueError(f"{owner}.{name} must be a positive finite number, got {v!r}")


def _real_array(value: Any) -> np.ndarray | None:
    """``value`` as a float array if it holds only real numbers (no bools, strings, objects)."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        return None
    if not (np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)):
        return None
    return arr.astype(float)


def _pair(owner: str, name: str, value: Any) -> tuple[float, float]:
    """A point ``[x, y]`` of two finite numbers, or a ValueError naming ``owner.name``."""
    arr = _real_array(value)
    if arr is None or arr.size != 2 or not np.all(np.isfinite(arr)):
        raise ValueError(f"{owner}.{name} must be [x, y] of two finite numbers, got {value!r}")
    flat = arr.reshape(-1)
    return (float(flat[0]), float(flat[1]))


def _point(where: str, name: str, value: Any) -> np.ndarray:
    """A ``(2,)`` point argument of a function, validated."""
    return np.array(_pair(where, name, value))


def _finite_points(points: ArrayLike, name: str = "points") -> np.ndarray:
    p = as_points(points)
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name} must be finite, got non-finite values in {np.shape(points)}")
    return p


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Pose:
    """Planar pose: position ``(x, y)`` and heading (radians, counter-clockwise from +x)."""

    x: float
    y: float
    heading: float

    def __post_init__(self) -> None:
        x, y, h = self.x, self.y, self.heading
        # Fast path for the common case (poses built by the curves' closed forms, thousands
        # per plan): floats need no conversion, and they are finite exactly when
        # (x - x) + (y - y) + (h - h) is 0 (an inf or NaN makes it NaN).
        if (
            type(x) is float
            and type(y) is float
            and type(h) is float
            and (x - x) + (y - y) + (h - h) == 0.0
        ):
            return
        _check_finite("Pose", x=x, y=y, heading=h)
        object.__setattr__(self, "x", float(self.x))
        object.__setattr__(self, "y", float(self.y))
        object.__setattr__(self, "heading", float(self.heading))

    @property
    def position(self) -> np.ndarray:
        """``(2,)`` array ``[x, y]``."""
        return np.array([self.x, self.y])

    @property
    def direction(self) -> np.ndarray:
        """Unit tangent ``(2,)`` along the heading."""
        return np.array([math.cos(self.heading), math.sin(self.heading)])

    def to_array(self) -> np.ndarray:
        """``(3,)`` array ``[x, y, heading]``."""
        return np.array([self.x, self.y, self.heading])

    def to_list(self) -> list[float]:
        return [self.x, self.y, self.heading]

    @classmethod
    def from_list(cls, v: ArrayLike) -> Pose:
        a = np.asarray(v, dtype=float)
        if a.shape != (3,):
            raise ValueError(f"a Pose needs [x, y, heading], got shape {a.shape}")
        return cls(float(a[0]), float(a[1]), float(a[2]))

    def reversed(self) -> Pose:
        """The same point with the opposite heading."""
        return Pose(self.x, self.y, float(wrap_angle(self.heading + math.pi)))


@dataclass(frozen=True)
class Pose3:
    """Spatial pose: position, heading (radians) and flight-path angle ``gamma`` (radians)."""

    x: float
    y: float
    z: float
    heading: float
    gamma: float = 0.0

    def __post_init__(self) -> None:
        _check_finite("Pose3", x=self.x, y=self.y, z=self.z, heading=self.heading, gamma=self.gamma)
        for name in ("x", "y", "z", "heading", "gamma"):
            object.__setattr__(self, name, float(getattr(self, name)))
        if not -math.pi / 2 <= self.gamma <= math.pi / 2:
            raise ValueError(f"Pose3.gamma must be within [-pi/2, pi/2], got {self.gamma!r}")

    @property
    def position(self) -> np.ndarray:
        return np.array([self.x, self.y, self.z])

    @property
    def direction(self) -> np.ndarray:
        """Unit tangent ``(3,)``."""
        cg = math.cos(self.gamma)
        return np.array(
            [cg * math.cos(self.heading), cg * math.sin(self.heading), math.sin(self.gamma)]
        )

    def to_list(self) -> list[float]:
        return [self.x, self.y, self.z, self.heading, self.gamma]

    @property
    def planar(self) -> Pose:
        return Pose(self.x, self.y, self.heading)


def as_points(points: ArrayLike) -> np.ndarray:
    """Points as a float array of shape ``(N, 2)`` (a single ``(2,)`` point becomes ``(1, 2)``)."""
    p = np.asarray(points, dtype=float)
    if p.ndim == 1:
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"points must have shape (N, 2), got {np.shape(points)}")
    return p


# --------------------------------------------------------------------------- obstacles


@dataclass(frozen=True)
class Circle:
    """Disc of ``radius`` about ``center``; also the type of every safety circle."""

    center: tuple[float, float]
    radius: float

    def __post_init__(self) -> None:
        c = _pair("Circle", "center", self.center)
        _check_finite("Circle", radius=self.radius)
        if self.radius <= 0:
            raise ValueError(f"Circle.radius must be > 0, got {self.radius!r}")
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "radius", float(self.radius))

    @property
    def safety_circle(self) -> Circle:
        return self

    def distance(self, points: ArrayLike) -> np.ndarray:
        """Signed distance ``(N,)`` from ``points`` ``(N, 2)`` to the circle's boundary."""
        p = _finite_points(points)
        return np.hypot(p[:, 0] - self.center[0], p[:, 1] - self.center[1]) - self.radius

    def safety_distance(self, points: ArrayLike) -> np.ndarray:
        """Signed distance ``(N,)`` to the safety circle (for a circle, the circle itself)."""
        return self.distance(points)

    def to_dict(self) -> dict[str, Any]:
        return {"type": "circle", "center": list(self.center), "radius": self.radius}


@dataclass(frozen=True)
class Ellipse:
    """Filled ellipse with semi-axes ``(a, b)``; the ``a`` axis points along ``angle`` (radians).

    Either semi-axis may be the larger one.  The safety circle is centred on the ellipse with
    the major semi-axis as radius (the smallest circle that encloses it).
    """

    center: tuple[float, float]
    semi_axes: tuple[float, float]
    angle: float = 0.0

    def __post_init__(self) -> None:
        c = _pair("Ellipse", "center", self.center)
        arr = _real_array(self.semi_axes)
        if arr is None or arr.shape != (2,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
            raise ValueError(
                f"Ellipse.semi_axes must be two positive finite numbers, got {self.semi_axes!r}"
            )
        _check_finite("Ellipse", angle=self.angle)
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "semi_axes", (float(arr[0]), float(arr[1])))
        object.__setattr__(self, "angle", float(self.angle))

    @cached_property
    def safety_circle(self) -> Circle:
        return Circle(self.center, max(self.semi_axes))

    def local(self, points: ArrayLike) -> np.ndarray:
        """``(N, 2)`` coordinates of ``points`` in the ellipse frame (``a`` axis along x)."""
        p = _finite_points(points)
        c, s = math.cos(self.angle), math.sin(self.angle)
        dx = p[:, 0] - self.center[0]
        dy = p[:, 1] - self.center[1]
        return np.column_stack([c * dx + s * dy, -s * dx + c * dy])

    def distance(self, points: ArrayLike) -> np.ndarray:
        """Exact signed distance ``(N,)`` from ``points`` ``(N, 2)`` to the ellipse boundary.

        The nearest boundary point is found as in Eberly's *Distance from a point to an
        ellipse*: by symmetry the point is reflected into the first quadrant, and the
        Lagrange multiplier of the nearest point solves a convex, decreasing scalar equation
        on a known bracket, solved by Newton steps from the left end (which never overshoot
        on a convex decreasing function) interleaved with bisection steps (which guarantee
        convergence).  The absolute error is a few ulps of
        ``max(|p - center|, a, b)``.
        """
        q = self.local(points)
        a, b = self.semi_axes
        if a >= b:
            e0, e1, y0, y1 = a, b, np.abs(q[:, 0]), np.abs(q[:, 1])
        else:
            e0, e1, y0, y1 = b, a, np.abs(q[:, 1]), np.abs(q[:, 0])
        return _ellipse_signed_distance(e0, e1, y0, y1)

    def safety_distance(self, points: ArrayLike) -> np.ndarray:
        return self.safety_circle.distance(points)

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": "ellipse",
            "center": list(self.center),
            "semi_axes": list(self.semi_axes),
            "angle_deg": radians_to_json_degrees(self.angle),
        }


def _ellipse_signed_distance(e0: float, e1: float, y0: np.ndarray, y1: np.ndarray) -> np.ndarray:
    """Signed distance for first-quadrant points ``(y0, y1)`` of an ellipse with ``e0 >= e1``.

    With ``z = y / e``, ``r0 = (e0/e1)^2``, ``k = r0 - 1`` and the unknown ``u = 1 + t/e1^2``
    (``t`` the Lagrange multiplier), the nearest point is ``x0 = r0 y0 / (u + k)``,
    ``x1 = y1 / u`` and ``u`` is the root of
    ``F(u) = (r0 z0 / (u + k))^2 + (z1 / u)^2 - 1``, convex and decreasing for ``u > 0``.
    Then ``x - y = (1 - u) (y0 / (u + k), y1 / u)``, which keeps the distance accurate near
    the boundary where ``u`` is close to 1.
    """
    out = np.empty_like(y0)
    # A coordinate this small (subnormal, say) carries too few digits for the root finding
    # below; the distance is 1-Lipschitz, so snapping it to the axis errs by less than it.
    y1 = np.where(y1 <= _ELLIPSE_AXIS_SNAP * e1, 0.0, y1)
    y0 = np.where(y0 <= _ELLIPSE_AXIS_SNAP * e0, 0.0, y0)
    z0 = y0 / e0
    z1 = y1 / e1
    g = z0 * z0 + z1 * z1 - 1.0

    # On the major axis (y1 == 0): the nearest point is either the major vertex or, for points
    # inside the evolute's cusp, a point with x1 > 0 found in closed form.
    major = y1 == 0.0
    if np.any(major):
        y0m = y0[major]
        numer = e0 * y0m
        denom = (e0 - e1) * (e0 + e1)
        interior = numer < denom
        xde0 = np.where(interior, numer / (denom if denom > 0 else 1.0), 1.0)
        x0 = e0 * xde0
        x1 = e1 * np.sqrt(np.maximum(1.0 - xde0 * xde0, 0.0))
        d = np.where(interior, np.hypot(x0 - y0m, x1), np.abs(y0m - e0))
        out[major] = np.where(y0m < e0, -d, d)

    # On the minor axis (y0 == 0, y1 > 0) the minor vertex is nearest (the squared distance
    # is concave in sin(theta) there).
    minor = (y0 == 0.0) & ~major
    if np.any(minor):
        y1m = y1[minor]
        out[minor] = y1m - e1

    general = ~major & ~minor
    if np.any(general):
        zg0, zg1, gg = z0[general], z1[general], g[general]
        r0 = (e0 / e1) ** 2
        k = (e0 - e1) * (e0 + e1) / (e1 * e1)
        u = _ellipse_root(r0 * zg0, zg1, k, gg)
        d = np.abs(1.0 - u) * np.hypot(y0[general] / (u + k), y1[general] / u)
        d = np.where(gg == 0.0, 0.0, d)
        out[general] = np.where(gg < 0.0, -d, d)
    return out


def _ellipse_root(n0: np.ndarray, z1: np.ndarray, k: float, g: np.ndarray) -> np.ndarray:
    """Root ``u > 0`` of ``(n0/(u+k))^2 + (z1/u)^2 = 1`` for ``n0, z1 > 0``, to adjacent ulps.

    At the root both ratios are at most 1, so ``u >= max(z1, n0 - k)``; ``F(hypot(n0, z1))
    <= 0`` and, for inside points (``g < 0``), ``F(1) = g < 0``.
    """

    def f(u: np.ndarray) -> np.ndarray:
        return (n0 / (u + k)) ** 2 + (z1 / u) ** 2 - 1.0

    hi = np.where(g > 0.0, np.hypot(n0, z1), 1.0)
    lo = np.minimum(np.maximum(z1, n0 - k), hi)
    # Subnormal inputs can overflow the slope to -inf; the Newton point then stays at lo,
    # which is harmless, so the warning would be noise.
    with np.errstate(over="ignore"):
        for _ in range(_ELLIPSE_MAX_ITERATIONS):
            # Newton from the left end: F is convex and decreasing, so the step lands between
            # lo and the root in exact arithmetic; rounding may put it just past the root,
            # which the sign test below turns into a new upper end instead.
            r0t = n0 / (lo + k)
            r1t = z1 / lo
            f_lo = r0t * r0t + r1t * r1t - 1.0
            slope = -2.0 * (r0t * r0t / (lo + k) + r1t * r1t / lo)
            newton = lo - f_lo / slope
            newton = np.where((newton > lo) & (newton < hi), newton, lo)
            f_n = f(newton)
            lo = np.where(f_n >= 0.0, newton, lo)
            hi = np.where(f_n <= 0.0, newton, hi)
            # Bisection keeps the bracket shrinking; geometric while it spans orders of
            # magnitude (u is tiny for points close to the major axis), as a product of
            # square roots, which cannot underflow the way lo * hi can.
            mid = np.where(hi > 4.0 * lo, np.sqrt(lo) * np.sqrt(hi), 0.5 * (lo + hi))
            f_m = f(mid)
            lo = np.where(f_m >= 0.0, mid, lo)
            hi = np.where(f_m <= 0.0, mid, hi)
            if np.all(hi - lo <= 4.0 * _EPS * lo):
                break
    return 0.5 * (lo + hi)


def _polygon_arrays(vertices: Any) -> np.ndarray:
    arr = _real_array(vertices)
    if arr is None or arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"Polygon.vertices must be a sequence of [x, y] pairs, got {vertices!r}")
    if arr.shape[0] < 3:
        raise ValueError(f"Polygon.vertices must have at least 3 vertices, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"Polygon.vertices must be finite numbers, got {vertices!r}")
    return arr


def _validate_simple_polygon(v: np.ndarray) -> None:
    m = v.shape[0]
    nxt = np.roll(v, -1, axis=0)
    same = np.all(v == nxt, axis=1)
    if np.any(same):
        i = int(np.argmax(same))
        raise ValueError(
            f"Polygon.vertices has repeated consecutive vertices at indices {i} and "
            f"{(i + 1) % m}: {tuple(v[i])}"
        )
    rel = v - v[0]
    rel_next = np.roll(rel, -1, axis=0)
    terms = rel[:, 0] * rel_next[:, 1] - rel_next[:, 0] * rel[:, 1]
    twice_area = float(np.sum(terms))
    # The shoelace sum carries a rounding error of at most about m * eps * sum|products|; an
    # area below that is indistinguishable from zero (collinear vertices).
    noise = (
        m
        * _EPS
        * float(np.sum(np.abs(rel[:, 0] * rel_next[:, 1]) + np.abs(rel_next[:, 0] * rel[:, 1])))
    )
    if not abs(twice_area) > noise:
        raise ValueError(f"Polygon.vertices must enclose a non-zero area, got {v.tolist()!r}")

    edges = nxt - v
    # Adjacent edges share a vertex; they overlap only when the second folds straight back.
    e_next = np.roll(edges, -1, axis=0)
    cross_adj = edges[:, 0] * e_next[:, 1] - edges[:, 1] * e_next[:, 0]
    dot_adj = np.sum(edges * e_next, axis=1)
    fold = (cross_adj == 0.0) & (dot_adj < 0.0)
    if np.any(fold):
        i = int(np.argmax(fold))
        raise ValueError(
            f"Polygon.vertices must form a simple polygon, but the edges meeting at vertex "
            f"{(i + 1) % m} fold back onto each other"
        )
    if m < 4:
        return
    i_idx, j_idx = np.triu_indices(m, k=2)
    keep = ~((i_idx == 0) & (j_idx == m - 1))
    i_idx, j_idx = i_idx[keep], j_idx[keep]
    a, b = v[i_idx], nxt[i_idx]
    c, d = v[j_idx], nxt[j_idx]

    def orient(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
        return np.sign(
            (q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0])
        )

    o1, o2, o3, o4 = orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b)
    collinear = (o1 == 0) & (o2 == 0) & (o3 == 0) & (o4 == 0)
    overlap = np.all(
        np.maximum(np.minimum(a, b), np.minimum(c, d))
        <= np.minimum(np.maximum(a, b), np.maximum(c, d)),
        axis=1,
    )
    meet = (o1 * o2 <= 0) & (o3 * o4 <= 0) & (~collinear | overlap)
    if np.any(meet):
        n = int(np.argmax(meet))
        i, j = int(i_idx[n]), int(j_idx[n])
        raise ValueError(
            f"Polygon.vertices must form a simple polygon, but edge {i}-{(i + 1) % m} and "
            f"edge {j}-{(j + 1) % m} intersect"
        )


@dataclass(frozen=True)
class Polygon:
    """Simple polygon (either orientation) given by its vertices, stored as a tuple of pairs.

    Rejected: fewer than 3 vertices, non-finite values, repeated consecutive vertices
    (including last == first), zero area and self-intersection (edges that cross or touch
    other than at their shared vertex).
    """

    vertices: tuple[tuple[float, float], ...]

    def __post_init__(self) -> None:
        v = _polygon_arrays(self.vertices)
        _validate_simple_polygon(v)
        object.__setattr__(self, "vertices", tuple((float(x), float(y)) for x, y in v))

    @cached_property
    def vertex_array(self) -> np.ndarray:
        """Read-only ``(M, 2)`` array of the vertices."""
        return _readonly(np.array(self.vertices, dtype=float))

    @property
    def signed_area(self) -> float:
        """Shoelace area: positive for counter-clockwise vertices, negative for clockwise."""
        v = self.vertex_array - self.vertex_array[0]
        w = np.roll(v, -1, axis=0)
        return 0.5 * float(np.sum(v[:, 0] * w[:, 1] - w[:, 0] * v[:, 1]))

    @cached_property
    def safety_circle(self) -> Circle:
        """Smallest circle enclosing the polygon (that of its vertices)."""
        return smallest_enclosing_circle(self.vertex_array)

    def contains(self, points: ArrayLike) -> np.ndarray:
        """``(N,)`` bool: even-odd rule; points on the boundary may fall either way."""
        return self._distance_and_inside(_finite_points(points))[1]

    def distance(self, points: ArrayLike) -> np.ndarray:
        """Exact signed distance ``(N,)`` from ``points`` ``(N, 2)`` to the polygon boundary."""
        d, inside = self._distance_and_inside(_finite_points(points))
        return np.where(inside, -d, d)

    def _distance_and_inside(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        v = self.vertex_array
        nxt = np.roll(v, -1, axis=0)
        e = nxt - v
        length = np.hypot(e[:, 0], e[:, 1])
        len2 = length * length
        m = v.shape[0]
        n = p.shape[0]
        dist = np.empty(n)
        inside = np.empty(n, dtype=bool)
        block = max(1, _POLYGON_BLOCK // m)
        for start in range(0, n, block):
            q = p[start : start + block]
            wx = q[:, 0:1] - v[None, :, 0]
            wy = q[:, 1:2] - v[None, :, 1]
            t = (wx * e[:, 0] + wy * e[:, 1]) / len2
            # Perpendicular distance by the cross product: no cancellation for points close
            # to an edge far from its ends.
            perp = np.abs(wx * e[:, 1] - wy * e[:, 0]) / length
            to_start = np.hypot(wx, wy)
            to_end = np.hypot(q[:, 0:1] - nxt[None, :, 0], q[:, 1:2] - nxt[None, :, 1])
            d = np.where(t <= 0.0, to_start, np.where(t >= 1.0, to_end, perp))
            dist[start : start + block] = d.min(axis=1)
            # Even-odd rule: count edges crossed by the ray towards +x.
            ya, yb = v[None, :, 1], nxt[None, :, 1]
            straddle = (ya > q[:, 1:2]) != (yb > q[:, 1:2])
            with np.errstate(divide="ignore", invalid="ignore"):
                x_cross = v[None, :, 0] + (q[:, 1:2] - ya) * e[None, :, 0] / (yb - ya)
            crossings = np.count_nonzero(straddle & (q[:, 0:1] < x_cross), axis=1)
            inside[start : start + block] = (crossings % 2) == 1
        return dist, inside

    def safety_distance(self, points: ArrayLike) -> np.ndarray:
        return self.safety_circle.distance(points)

    def to_dict(self) -> dict[str, Any]:
        return {"type": "polygon", "vertices": [list(p) for p in self.vertices]}


@dataclass(frozen=True)
class Building:
    """Square building: footprint of ``side`` centred on ``center``, rotated by ``angle``.

    Its safety circle (the section of its enclosing cylinder) is centred on it with half the
    footprint's diagonal as radius.
    """

    center: tuple[float, float]
    side: float
    height: float
    angle: float = 0.0

    def __post_init__(self) -> None:
        c = _pair("Building", "center", self.center)
        _check_positive("Building", side=self.side, height=self.height)
        _check_finite("Building", angle=self.angle)
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "side", float(self.side))
        object.__setattr__(self, "height", float(self.height))
        object.__setattr__(self, "angle", float(self.angle))

    @cached_property
    def footprint(self) -> Polygon:
        """The square footprint, vertices counter-clockwise."""
        h = 0.5 * self.side
        local = np.array([[-h, -h], [h, -h], [h, h], [-h, h]])
        c, s = math.cos(self.angle), math.sin(self.angle)
        rot = np.array([[c, -s], [s, c]])
        return Polygon(tuple(map(tuple, local @ rot.T + np.array(self.center))))

    @property
    def vertices(self) -> np.ndarray:
        """Read-only ``(4, 2)`` footprint corners, counter-clockwise."""
        return self.footprint.vertex_array

    @cached_property
    def safety_circle(self) -> Circle:
        return Circle(self.center, self.side * math.sqrt(0.5))

    def distance(self, points: ArrayLike) -> np.ndarray:
        """Signed distance ``(N,)`` to the footprint."""
        return self.footprint.distance(points)

    def safety_distance(self, points: ArrayLike) -> np.ndarray:
        return self.safety_circle.distance(points)

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": "building",
            "center": list(self.center),
            "side": self.side,
            "height": self.height,
            "angle_deg": radians_to_json_degrees(self.angle),
        }


Obstacle = Circle | Ellipse | Polygon | Building

#: The obstacle classes, for ``isinstance`` checks.
OBSTACLE_TYPES: tuple[type, ...] = (Circle, Ellipse, Polygon, Building)


# --------------------------------------------------------------- smallest enclosing circle


def _convex_hull(p: np.ndarray) -> np.ndarray:
    """Vertices of the convex hull (Andrew's monotone chain), without duplicates or collinear
    points; fewer than 3 rows when all points are collinear."""
    pts = np.unique(p, axis=0)
    if pts.shape[0] <= 2:
        return pts

    def chain(seq: np.ndarray) -> list[np.ndarray]:
        out: list[np.ndarray] = []
        for q in seq:
            while len(out) >= 2:
                o, a = out[-2], out[-1]
                if (a[0] - o[0]) * (q[1] - o[1]) - (a[1] - o[1]) * (q[0] - o[0]) > 0:
                    break
                out.pop()
            out.append(q)
        return out

    lower = chain(pts)
    upper = chain(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def _circle_two_on_boundary(
    r: np.ndarray, p: np.ndarray, q: np.ndarray, tol: float
) -> tuple[np.ndarray, float]:
    """Smallest circle through ``p`` and ``q`` enclosing the points ``r``, in closed form.

    Centres of circles through ``p`` and ``q`` are ``m + t n`` (``m`` the midpoint, ``n`` the
    unit normal of ``pq``) with radius ``hypot(|pq|/2, t)``.  A point ``x`` is enclosed iff
    ``|x - m|^2 - |pq|^2/4 <= 2 t n.(x - m)``: a lower or upper bound on ``t``.  The answer is
    the ``t`` of least magnitude within the bounds.
    """
    m = 0.5 * (p + q)
    half = 0.5 * (q - p)
    h = math.hypot(half[0], half[1])
    if r.shape[0] == 0:
        return m, h
    normal = np.array([-half[1], half[0]]) / h
    x = r - m
    a = x @ normal
    dx = np.hypot(x[:, 0], x[:, 1])
    b = (dx - h) * (dx + h)
    # Points that coincide with p or q within rounding lie on every circle through p and q;
    # their bound would be the quotient of two rounding errors.
    near_ends = (np.hypot(*(r - p).T) <= tol) | (np.hypot(*(r - q).T) <= tol)
    # Near-collinear points give huge or infinite bounds, which are correct (and inactive).
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        bound = b / (2.0 * a)
    lower = (a > 0) & ~near_ends
    upper = (a < 0) & ~near_ends
    t_lo = float(np.max(bound[lower])) if np.any(lower) else -math.inf
    t_hi = float(np.min(bound[upper])) if np.any(upper) else math.inf
    t = max(t_lo, min(0.0, t_hi))
    return m + t * normal, math.hypot(h, t)


def _circle_one_on_boundary(r: np.ndarray, p: np.ndarray, tol: float) -> tuple[np.ndarray, float]:
    """Smallest circle with ``p`` on its boundary enclosing the points ``r`` (Welzl's loop)."""
    c, rad = p, 0.0
    j = 0
    while j < r.shape[0]:
        rest = r[j:]
        outside = np.flatnonzero(np.hypot(*(rest - c).T) > rad + tol)
        if outside.size == 0:
            break
        j += int(outside[0])
        c, rad = _circle_two_on_boundary(r[:j], p, r[j], tol)
        j += 1
    return c, rad


def smallest_enclosing_circle(points: ArrayLike) -> Circle:
    """The smallest circle containing every point of ``points`` ``(N, 2)``.

    Welzl's incremental algorithm (its iterative move-through form) on the convex hull, in a
    fixed-seed shuffled order, with the innermost step (two points fixed on the boundary) in
    closed form; computed in units of the set's extent, so it is scale-free.  The radius
    returned is the largest distance from the centre to any input point, so every input
    point is inside in floating point too; it exceeds the minimal radius by at most about
    1e-13 of the extent.

    Raises
    ------
    ValueError
        Fewer than two distinct points (a circle needs a positive radius), or non-finite
        values.
    """
    p = _finite_points(points)
    n_distinct = np.unique(p, axis=0).shape[0] if p.shape[0] else 0
    if n_distinct < 2:
        raise ValueError(
            "points must contain at least two distinct points for an enclosing circle of "
            f"positive radius, got {p.shape[0]} point(s) with {n_distinct} distinct"
        )
    # In units of the extent about the first point: orientation tests and squared distances
    # neither underflow nor overflow whatever the scale of the input.
    origin = p[0]
    extent = float(np.max(np.ptp(p, axis=0)))
    hull = _convex_hull((p - origin) / extent)
    if hull.shape[0] == 2:
        cu = 0.5 * (hull[0] + hull[1])
    else:
        order = np.random.default_rng(_SEC_SHUFFLE_SEED).permutation(hull.shape[0])
        h = hull[order]
        cu, rad = h[0], 0.0
        i = 1
        while i < h.shape[0]:
            outside = np.flatnonzero(np.hypot(*(h[i:] - cu).T) > rad + _SEC_RTOL)
            if outside.size == 0:
                break
            i += int(outside[0])
            cu, rad = _circle_one_on_boundary(h[:i], h[i], _SEC_RTOL)
            i += 1
    c = origin + extent * cu
    radius = float(np.max(np.hypot(p[:, 0] - c[0], p[:, 1] - c[1])))
    return Circle((float(c[0]), float(c[1])), radius)


# ------------------------------------------------------------------ crossings of a circle


@dataclass(frozen=True, eq=False)
class CircleCrossing:
    """Where a piece (line segment or circular arc) meets an (obstacle's safety) circle.

    Parameters are arc lengths along the piece from its start, in ``[0, length]``.
    "Inside" means strictly inside the circle.

    Attributes
    ----------
    hits : bool
        The piece passes strictly inside the circle somewhere.
    starts_inside, ends_inside : bool
        The piece's start / end point is strictly inside.
    entry_parameter : float
        First parameter at which the piece crosses the circle inwards (a start point on the
        circle with the piece heading inwards counts, at parameter 0); ``nan`` when it never
        enters, in particular when it starts inside and never leaves and re-enters.
    exit_parameter : float
        Last parameter at which the piece crosses the circle outwards (an end point on the
        circle reached from inside counts, at ``length``); ``nan`` when it never leaves.
    entry_point, exit_point : numpy.ndarray
        ``(2,)`` points at those parameters, on the circle; ``nan``-filled when absent.
    inside_intervals : tuple of (float, float)
        Closures of the maximal parameter intervals on which the piece is strictly inside,
        in order along the piece.  A line meets a circle in one interval; an arc can meet it
        in several (a sweep near or beyond a full turn), or in two that touch where the arc
        is internally tangent to the circle.
    length : float
        Length of the piece.

    For a piece that enters once and leaves once, ``entry_point`` and ``exit_point`` are the
    X1 and X2 of the intermediate-waypoint algorithm.  A tangency is not a crossing.
    """

    hits: bool
    starts_inside: bool
    ends_inside: bool
    entry_parameter: float
    exit_parameter: float
    entry_point: np.ndarray
    exit_point: np.ndarray
    inside_intervals: tuple[tuple[float, float], ...]
    length: float


_NAN2 = (math.nan, math.nan)


def _crossing(
    *,
    length: float,
    intervals: list[tuple[float, float]],
    starts_inside: bool,
    ends_inside: bool,
    entry: float,
    exit_: float,
    point_at: Any,
) -> CircleCrossing:
    entry_point = point_at(entry) if math.isfinite(entry) else np.array(_NAN2)
    exit_point = point_at(exit_) if math.isfinite(exit_) else np.array(_NAN2)
    return CircleCrossing(
        hits=bool(intervals),
        starts_inside=starts_inside,
        ends_inside=ends_inside,
        entry_parameter=float(entry),
        exit_parameter=float(exit_),
        entry_point=_readonly(entry_point),
        exit_point=_readonly(exit_point),
        inside_intervals=tuple((float(a), float(b)) for a, b in intervals),
        length=float(length),
    )


def _point_piece(point: np.ndarray, circle: Circle) -> CircleCrossing:
    inside = bool(math.hypot(*(point - np.array(circle.center))) < circle.radius)
    return _crossing(
        length=0.0,
        intervals=[(0.0, 0.0)] if inside else [],
        starts_inside=inside,
        ends_inside=inside,
        entry=math.nan,
        exit_=math.nan,
        point_at=lambda u: point.copy(),
    )


def _check_circle(where: str, circle: Any) -> Circle:
    if not isinstance(circle, Circle):
        raise ValueError(f"{where}.circle must be a Circle, got {type(circle).__name__}")
    return circle


def _line_circle_roots(w: np.ndarray, d: np.ndarray, cq: float, sq: float) -> tuple[float, float]:
    """Sorted roots of ``u^2 + 2 (d.w) u + cq = 0`` given ``sqrt(discriminant)``, without
    cancellation: ``q = -(b + sign(b) sq)`` and ``cq / q``."""
    b = float(d @ w)
    q = -(b + math.copysign(sq, b))
    u1, u2 = sorted((q, cq / q))
    return u1, u2


def segment_circle_crossings(p0: ArrayLike, p1: ArrayLike, circle: Circle) -> CircleCrossing:
    """Entry and exit of the segment ``p0 -> p1`` on ``circle``, in closed form.

    With ``x(u) = p0 + u d`` (``d`` the unit direction, ``u`` in ``[0, L]``) the circle is
    met where ``u^2 + 2 b u + c = 0``, ``b = d.(p0 - center)``,
    ``c = (|p0 - center| - r)(|p0 - center| + r)``.  The discriminant is computed as
    ``(r - h)(r + h)`` from the line's distance ``h`` to the centre and the roots by the
    cancellation-free pair ``q = -(b + sign(b) sqrt(disc))``, ``c / q``.  Each crossing is
    taken from the quadratic written about the nearer end point, so that its error is
    relative to its distance from that end; ``starts_inside`` and ``ends_inside`` are the
    signs of ``c`` at either end, so an end point exactly on the circle is never "inside"
    and is a crossing at parameter 0 or ``L``.  A zero-length segment is a point: inside or
    not, never crossing.
    """
    a = _point("segment_circle_crossings", "p0", p0)
    b_pt = _point("segment_circle_crossings", "p1", p1)
    circle = _check_circle("segment_circle_crossings", circle)
    length, d, intervals, starts_inside, ends_inside, entry, exit_ = _segment_crossing(
        a, b_pt, np.array(circle.center), circle.radius
    )
    if length == 0.0:

        def point_at(u: float) -> np.ndarray:
            return a.copy()

    else:

        def point_at(u: float) -> np.ndarray:
            return a + u * d if u <= 0.5 * length else b_pt - (length - u) * d

    return _crossing(
        length=length,
        intervals=intervals,
        starts_inside=starts_inside,
        ends_inside=ends_inside,
        entry=entry,
        exit_=exit_,
        point_at=point_at,
    )


def _segment_crossing(
    a: np.ndarray, b_pt: np.ndarray, c: np.ndarray, r: float
) -> tuple[float, np.ndarray, list[tuple[float, float]], bool, bool, float, float]:
    """Unchecked kernel of :func:`segment_circle_crossings` (``a``, ``b_pt``, ``c`` finite
    ``(2,)`` float arrays, ``r`` a positive finite float), for callers that already hold
    valid values: ``(length, unit direction, inside intervals, starts_inside, ends_inside,
    entry, exit)``.  A zero-length segment is a point (direction zero, no crossing)."""
    chord = b_pt - a
    length = math.hypot(chord[0], chord[1])
    if length == 0.0:
        inside = bool(math.hypot(*(a - c)) < r)
        return 0.0, chord, [(0.0, 0.0)] if inside else [], inside, inside, math.nan, math.nan
    d = chord / length
    w0, w1 = a - c, b_pt - c
    n0, n1 = math.hypot(w0[0], w0[1]), math.hypot(w1[0], w1[1])
    cq0, cq1 = (n0 - r) * (n0 + r), (n1 - r) * (n1 + r)
    h = abs(d[0] * w0[1] - d[1] * w0[0])
    # disc = b^2 - c >= -c exactly; the max keeps rounding from losing the crossing of a
    # segment with an end point inside.
    disc = max((r - h) * (r + h), -cq0, -cq1)
    if not disc > 0.0:
        return length, d, [], False, False, math.nan, math.nan
    sq = math.sqrt(disc)
    f1, f2 = _line_circle_roots(w0, d, cq0, sq)  # about p0, forward
    b1, b2 = _line_circle_roots(w1, -d, cq1, sq)  # about p1, backward
    u1 = f1 if f1 <= 0.5 * length else length - b2
    u2 = f2 if f2 <= 0.5 * length else length - b1
    starts_inside, ends_inside = bool(cq0 < 0.0), bool(cq1 < 0.0)
    lo = 0.0 if starts_inside else max(u1, 0.0)
    hi = length if ends_inside else min(u2, length)
    # A crossing needs a stretch inside after (or before) it; near tangency rounding can
    # leave the two roots equal or swapped, which is a touch, not a crossing.
    hits = lo < hi
    return (
        length,
        d,
        [(lo, hi)] if hits else [],
        starts_inside,
        ends_inside,
        u1 if hits and not starts_inside and 0.0 <= u1 < length else math.nan,
        u2 if hits and not ends_inside and 0.0 < u2 <= length else math.nan,
    )


def _check_arc(
    where: str, arc_center: Any, arc_radius: Any, start_angle: Any, sweep: Any
) -> tuple[np.ndarray, float, float, float]:
    centre = _point(where, "arc_center", arc_center)
    _check_positive(where, arc_radius=arc_radius)
    _check_finite(where, start_angle=start_angle, sweep=sweep)
    return centre, float(arc_radius), float(start_angle), float(sweep)


def arc_circle_crossings(
    arc_center: ArrayLike,
    arc_radius: float,
    start_angle: float,
    sweep: float,
    circle: Circle,
) -> CircleCrossing:
    """Entry and exit of a circular arc on ``circle``, in closed form.

    The arc's circle meets ``circle`` where the triangle (arc centre, circle centre,
    intersection) has sides ``D`` (centre distance), ``arc_radius`` and ``r``; the angle at
    the arc centre between the centre line and an intersection is
    ``alpha = atan2(4 area, D^2 + arc_radius^2 - r^2)`` with the area from Kahan's stable
    Heron formula.  The arc is strictly inside on the window of polar angles within
    ``alpha`` of the direction to the circle's centre; the windows (one per turn) are
    intersected with the arc's sweep, so any sweep, across ``+-pi`` or beyond a full turn,
    of either sign, is handled.  Concentric, coincident and tangent circles have no
    crossings; an arc circle strictly inside ``circle`` is inside throughout (when
    internally tangent, inside except at the touching point).
    """
    where = "arc_circle_crossings"
    centre, rho, phi0, sigma = _check_arc(where, arc_center, arc_radius, start_angle, sweep)
    circle = _check_circle(where, circle)
    sgn = 1.0 if sigma >= 0.0 else -1.0

    def point_at(u: float) -> np.ndarray:
        phi = phi0 + sgn * (u / rho)
        return centre + rho * np.array([math.cos(phi), math.sin(phi)])

    length, intervals, starts_inside, ends_inside, entry, exit_ = _arc_crossing(
        centre, rho, phi0, sigma, np.array(circle.center), circle.radius
    )
    return _crossing(
        length=length,
        intervals=intervals,
        starts_inside=starts_inside,
        ends_inside=ends_inside,
        entry=entry,
        exit_=exit_,
        point_at=point_at,
    )


def _arc_crossing(
    centre: np.ndarray, rho: float, phi0: float, sigma: float, c: np.ndarray, r: float
) -> tuple[float, list[tuple[float, float]], bool, bool, float, float]:
    """Unchecked kernel of :func:`arc_circle_crossings` (``centre``, ``c`` finite ``(2,)``
    float arrays, ``rho`` and ``r`` positive finite floats, ``phi0`` and ``sigma`` finite
    floats), for callers that already hold valid values: ``(length, inside intervals,
    starts_inside, ends_inside, entry, exit)``."""
    sgn = 1.0 if sigma >= 0.0 else -1.0
    turn = abs(sigma)  # the sweep in the direction of travel
    length = rho * turn
    nan = math.nan

    if turn == 0.0:
        # A point: inside or not, never crossing.
        phi = phi0 + sgn * (0.0 / rho)
        point = centre + rho * np.array([math.cos(phi), math.sin(phi)])
        inside = bool(math.hypot(*(point - c)) < r)
        return length, [(0.0, 0.0)] if inside else [], inside, inside, nan, nan

    delta = c - centre
    dist = math.hypot(delta[0], delta[1])

    gap = r - rho
    if dist < gap:
        return length, [(0.0, length)], True, True, nan, nan
    if dist == gap and dist > 0.0:
        # Internally tangent: inside everywhere but the touching point, which faces away from
        # the circle's centre; each touching instant splits the inside set.
        beta = math.atan2(delta[1], delta[0])
        first = (sgn * (beta + math.pi - phi0)) % _TWO_PI
        touches = first + _TWO_PI * np.arange(0, int(turn // _TWO_PI) + 2)
        touches = touches[touches <= turn]
        cuts = [0.0, *[float(t) for t in touches if 0.0 < t < turn], turn]
        intervals = [(rho * lo, rho * hi) for lo, hi in zip(cuts[:-1], cuts[1:], strict=True)]
        return (
            length,
            intervals,
            not np.any(touches == 0.0),
            not np.any(touches == turn),
            nan,
            nan,
        )
    if dist >= rho + r or dist <= -gap:
        return length, [], False, False, nan, nan

    x, y, z = sorted((dist, rho, r), reverse=True)
    prod = (x + (y + z)) * (z - (x - y)) * (z + (x - y)) * (x + (y - z))
    area4 = math.sqrt(max(prod, 0.0))
    alpha = math.atan2(area4, (dist - r) * (dist + r) + rho * rho)
    if alpha == 0.0:
        return length, [], False, False, nan, nan
    beta = math.atan2(delta[1], delta[0])
    # Travel-direction angle (from the start) of the first inward crossing at or after 0.
    first_entry = (sgn * (beta - phi0) - alpha) % _TWO_PI
    width = 2.0 * alpha
    starts = first_entry + _TWO_PI * np.arange(-1, int(turn // _TWO_PI) + 2)
    intervals = []
    entries: list[float] = []
    exits: list[float] = []
    starts_inside = ends_inside = False
    for s in starts:
        e_in, e_out = float(s), float(s) + width
        lo, hi = max(e_in, 0.0), min(e_out, turn)
        if not lo < hi:
            continue  # the window misses the arc, or is lost to rounding: no crossing
        intervals.append((rho * lo, rho * hi))
        if 0.0 <= e_in < turn:
            entries.append(rho * e_in)
        if 0.0 < e_out <= turn:
            exits.append(rho * e_out)
        starts_inside |= e_in < 0.0 < e_out
        ends_inside |= e_in < turn < e_out
    return (
        length,
        intervals,
        starts_inside,
        ends_inside,
        entries[0] if entries else nan,
        exits[-1] if exits else nan,
    )


# ------------------------------------------------------------------ distances to pieces


@dataclass(frozen=True, eq=False)
class PieceDistance:
    """Distance from points to a piece (segment or arc) and where on the piece it is attained.

    Attributes
    ----------
    distance : numpy.ndarray
        ``(N,)`` unsigned distance to the nearest point of the piece.
    parameter : numpy.ndarray
        ``(N,)`` arc-length parameter of that nearest point (the smallest one on ties).
    nearest : numpy.ndarray
        ``(N, 2)`` the nearest points.
    """

    distance: np.ndarray
    parameter: np.ndarray
    nearest: np.ndarray


def _piece_distance(
    distance: np.ndarray, parameter: np.ndarray, nearest: np.ndarray
) -> PieceDistance:
    return PieceDistance(_readonly(distance), _readonly(parameter), _readonly(nearest))


def min_distance_to_segment(points: ArrayLike, p0: ArrayLike, p1: ArrayLike) -> PieceDistance:
    """Distance from ``points`` ``(N, 2)`` to the segment ``p0 -> p1``, in closed form.

    Interior nearest points use the cross product (accurate for points close to the
    segment); otherwise the nearer end point.  A zero-length segment is the point ``p0``.
    """
    p = _finite_points(points)
    a = _point("min_distance_to_segment", "p0", p0)
    b = _point("min_distance_to_segment", "p1", p1)
    return _piece_distance(*_segment_distance(p, a, b))


def _segment_distance(
    p: np.ndarray, a: np.ndarray, b: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unchecked kernel of :func:`min_distance_to_segment` (``p`` finite ``(N, 2)``, ``a``
    and ``b`` finite ``(2,)`` float arrays), for callers that already hold valid values:
    ``(distance, parameter, nearest)``."""
    chord = b - a
    length = math.hypot(chord[0], chord[1])
    w = p - a
    to_start = np.hypot(w[:, 0], w[:, 1])
    if length == 0.0:
        return to_start, np.zeros(p.shape[0]), np.tile(a, (p.shape[0], 1))
    d = chord / length
    t = w @ d
    perp = np.abs(w[:, 0] * d[1] - w[:, 1] * d[0])
    to_end = np.hypot(p[:, 0] - b[0], p[:, 1] - b[1])
    before, after = t <= 0.0, t >= length
    dist = np.where(before, to_start, np.where(after, to_end, perp))
    u = np.clip(t, 0.0, length)
    nearest = a + u[:, None] * d
    nearest[after] = b
    return dist, u, nearest


def min_distance_to_arc(
    points: ArrayLike,
    arc_center: ArrayLike,
    arc_radius: float,
    start_angle: float,
    sweep: float,
) -> PieceDistance:
    """Distance from ``points`` ``(N, 2)`` to a circular arc, in closed form.

    A point whose polar angle about the centre lies within the sweep is nearest to its
    radial projection (distance ``|r - arc_radius|``); otherwise the distance grows with the
    angular gap, so the nearer end point is nearest.  On ties (the centre itself, equal
    distances to both ends, sweeps beyond a full turn) the smallest parameter is reported.
    """
    p = _finite_points(points)
    centre, rho, phi0, sigma = _check_arc(
        "min_distance_to_arc", arc_center, arc_radius, start_angle, sweep
    )
    return _piece_distance(*_arc_distance(p, centre, rho, phi0, sigma))


def _arc_distance(
    p: np.ndarray, centre: np.ndarray, rho: float, phi0: float, sigma: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unchecked kernel of :func:`min_distance_to_arc` (``p`` finite ``(N, 2)``, ``centre``
    a finite ``(2,)`` float array, ``rho`` a positive finite float, ``phi0`` and ``sigma``
    finite floats), for callers that already hold valid values: ``(distance, parameter,
    nearest)``."""
    sgn = 1.0 if sigma >= 0.0 else -1.0
    turn = abs(sigma)
    length = rho * turn
    rel = p - centre
    rp = np.hypot(rel[:, 0], rel[:, 1])
    theta = np.arctan2(rel[:, 1], rel[:, 0])
    psi = np.mod(sgn * (theta - phi0), _TWO_PI)
    at_centre = rp == 0.0
    psi = np.where(at_centre, 0.0, psi)
    within = psi <= turn
    start = centre + rho * np.array([math.cos(phi0), math.sin(phi0)])
    phi1 = phi0 + sgn * turn
    end = centre + rho * np.array([math.cos(phi1), math.sin(phi1)])
    d_start = np.hypot(p[:, 0] - start[0], p[:, 1] - start[1])
    d_end = np.hypot(p[:, 0] - end[0], p[:, 1] - end[1])
    end_nearer = d_end < d_start
    dist = np.where(within, np.abs(rp - rho), np.minimum(d_start, d_end))
    param = np.where(within, rho * psi, np.where(end_nearer, length, 0.0))
    # The radial projection from the polar angle rather than rel / |rel|: exact to rounding
    # at any distance from the centre (subnormal offsets lose bits in the quotient).
    radial = centre + rho * np.column_stack([np.cos(theta), np.sin(theta)])
    radial[at_centre] = start
    nearest = np.where(within[:, None], radial, np.where(end_nearer[:, None], end, start))
    return dist, param, nearest
