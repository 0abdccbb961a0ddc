"""Bernstein-form polynomials and planar Bézier curves.

The array functions work on Bernstein coefficients ``c`` of shape ``(n+1,)`` (a scalar
polynomial of degree ``n``) or ``(n+1, d)`` (a ``d``-dimensional curve; any trailing shape
works), where

    p(t) = sum_k c[k] * C(n, k) * (1 - t)**(n - k) * t**k,   t in [0, 1].

They are the base of the certified (continuous-time) constraints: products, degree
elevation and subdivision are exact up to rounding, and :func:`bounds` is the convex-hull
bound (the polynomial lies between the least and the greatest coefficient on ``[0, 1]``).
Binomial weights are formed with integer :func:`math.comb` and converted to floats once.

:class:`BezierCurve` is a planar Bézier curve as a :class:`~planner.curves.path.Path`
parametrised by arc length, computed by adaptive composite Gauss–Legendre quadrature.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from planner.curves.path import as_arc_lengths, register_segment
from planner.geometry import Pose

#: Gauss–Legendre order per quadrature panel.  16 nodes integrate polynomials of degree 31
#: exactly, so on a panel where the speed |r'(t)| is smooth one panel is already at round-off.
GAUSS_ORDER = 16
#: Target relative accuracy of a Bézier curve's arc length (the brief asks for 1e-12; we aim
#: a decade lower so that sums over many panels still meet it).
ARC_LENGTH_RTOL = 1e-13
#: Panels are split at most this many times; a speed with a zero (cusp) converges
#: geometrically under bisection, and 2**-40 of the parameter range is far below any sample.
MAX_PANEL_DEPTH = 40
#: Up to this degree, evaluation on [0, 1] uses the explicit basis (binomials stay exact
#: in double precision far beyond it; high degrees keep de Casteljau's cancellation-free
#: recursion, whose cost no longer matters next to theirs).
BASIS_DEGREE_LIMIT = 12
#: Inverse arc length stops when the Newton update is below this (parameter units): a few
#: ulps of t in [0, 1].
PARAMETER_TOL = 1e-15
#: Bisection halves the bracket each step; 200 steps exhaust double precision many times.
MAX_NEWTON_STEPS = 200
#: Inverse arc length also stops once the residual ``|value(t) - s|`` is at most this many
#: ulps of the larger of ``s`` and ``total``: ``value`` itself is only that accurate, so
#: further Newton updates (``f / slope``, up to ~1e-15 where ``slope`` is small) only dither
#: about the root and used to run the loop to :data:`MAX_NEWTON_STEPS`.
RESIDUAL_ULPS = 2.0
#: A derivative shorter than this (relative to the control polygon's extent) is a stationary
#: point (e.g. ``p1 == p0``); its heading comes from the first non-vanishing derivative.
STATIONARY_RTOL = 1e-14


# ---------------------------------------------------------------------------------------
# validation and binomials


def _coefficients(c: ArrayLike, name: str = "control_points") -> np.ndarray:
    arr = np.asarray(c, dtype=float)
    if arr.ndim == 0 or arr.shape[0] == 0:
        raise ValueError(f"{name} must have shape (n+1,) or (n+1, d) with n >= 0, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr!r}")
    return arr


def _parameters(t: ArrayLike) -> np.ndarray:
    arr = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"parameters t must be finite, got {arr!r}")
    return arr


@lru_cache(maxsize=64)
def _binomials(n: int) -> np.ndarray:
    """``(n+1,)`` array of ``C(n, k)`` (exact integers converted to float)."""
    return np.array([float(math.comb(n, k)) for k in range(n + 1)])


def _trailing(arr: np.ndarray) -> tuple[slice | None, ...]:
    """Index that broadcasts a ``(n+1,)`` weight vector against ``arr``'s trailing axes."""
    return (slice(None),) + (None,) * (arr.ndim - 1)


# ---------------------------------------------------------------------------------------
# evaluation and the basic operations


def evaluate(control_points: ArrayLike, t: ArrayLike) -> np.ndarray:
    """Evaluate a Bernstein polynomial by de Casteljau's algorithm.

    Parameters
    ----------
    control_points : array_like, shape (n+1,) or (n+1, d)
        Bernstein coefficients.
    t : array_like, shape (N,) or scalar
        Parameters (any real value; ``[0, 1]`` is the curve).

    Returns
    -------
    ndarray, shape ``t.shape + control_points.shape[1:]``
        ``(N,)`` or ``(N, d)`` for a 1-D ``t``; ``()`` or ``(d,)`` for a scalar ``t``.
    """
    c = _coefficients(control_points)
    tt = _parameters(t)
    shape = tt.shape
    tf = tt.reshape(-1)
    n = c.shape[0] - 1
    if n <= BASIS_DEGREE_LIMIT and np.all((tf >= 0.0) & (tf <= 1.0)):
        # On [0, 1] the Bernstein basis values are non-negative and each is a product of
        # correctly rounded powers, so the weighted sum is as stable as de Casteljau's
        # convex combinations, at one matrix product instead of n array passes.
        k = np.arange(n + 1)
        basis = _binomials(n) * tf[:, None] ** k * (1.0 - tf)[:, None] ** (n - k)
        out = basis @ c.reshape(n + 1, -1)
        return out.reshape(shape + c.shape[1:])
    # Work array (N, n+1, ...): each de Casteljau pass is one convex combination.
    tb = tf.reshape((-1,) + (1,) * c.ndim)
    b = np.broadcast_to(c, (tf.size,) + c.shape).copy()
    u = 1.0 - tb
    for r in range(n, 0, -1):
        b[:, :r] = u * b[:, :r] + tb * b[:, 1 : r + 1]
    return b[:, 0].reshape(shape + c.shape[1:])


def bernstein_basis(t: np.ndarray, degree: int) -> np.ndarray:
    """Bernstein basis ``(N, degree + 1)`` of degree 3, 4 or 5 at parameters ``t`` ``(N,)``.

    Explicit products, unchecked: exact to rounding on ``[0, 1]`` and cheaper than the
    powers of :func:`evaluate`, for the verifier's and the screens' batched evaluations of
    PH quintics (degree 5), their hodographs (4) and second derivatives (3).

    Raises
    ------
    ValueError
        For another degree.
    """
    u = 1.0 - t
    t2, u2 = t * t, u * u
    out = np.empty((t.size, degree + 1))
    if degree == 5:
        u4, t4 = u2 * u2, t2 * t2
        out[:, 0] = u4 * u
        out[:, 1] = 5.0 * u4 * t
        out[:, 2] = 10.0 * u2 * u * t2
        out[:, 3] = 10.0 * u2 * t2 * t
        out[:, 4] = 5.0 * u * t4
        out[:, 5] = t4 * t
    elif degree == 4:
        out[:, 0] = u2 * u2
        out[:, 1] = 4.0 * u2 * u * t
        out[:, 2] = 6.0 * u2 * t2
        out[:, 3] = 4.0 * u * t2 * t
        out[:, 4] = t2 * t2
    elif degree == 3:
        out[:, 0] = u2 * u
        out[:, 1] = 3.0 * u2 * t
        out[:, 2] = 3.0 * u * t2
        out[:, 3] = t2 * t
    else:
        raise ValueError(f"degree must be 3, 4 or 5, got {degree!r}")
    return out


def derivative(control_points: ArrayLike, order: int = 1) -> np.ndarray:
    """Bernstein coefficients of the ``order``-th derivative.

    Parameters
    ----------
    control_points : array_like, shape (n+1,) or (n+1, d)
    order : int, >= 0

    Returns
    -------
    ndarray, shape (n+1-order,) or (n+1-order, d)
        ``n (n-1) ... (n-order+1) * Δ^order c``.  When ``order > n`` the derivative is the
        zero polynomial, returned as one zero coefficient (shape ``(1,)`` or ``(1, d)``).
    """
    c = _coefficients(control_points)
    if isinstance(order, bool) or not isinstance(order, int | np.integer) or order < 0:
        raise ValueError(f"order must be an integer >= 0, got {order!r}")
    n = c.shape[0] - 1
    if order > n:
        return np.zeros((1,) + c.shape[1:])
    out = c.copy()
    for k in range(order):
        out = (n - k) * np.diff(out, axis=0)
    return out


def elevate(control_points: ArrayLike, times: int = 1) -> np.ndarray:
    """Degree elevation from ``n`` to ``n + times`` (the same polynomial).

    Uses the closed form ``q_i = sum_j C(n, j) C(r, i-j) / C(n+r, i) * p_j`` in one step
    rather than ``times`` repeated elevations.

    Parameters
    ----------
    control_points : array_like, shape (n+1,) or (n+1, d)
    times : int, >= 0

    Returns
    -------
    ndarray, shape (n+times+1,) or (n+times+1, d)
    """
    c = _coefficients(control_points)
    if isinstance(times, bool) or not isinstance(times, int | np.integer) or times < 0:
        raise ValueError(f"times must be an integer >= 0, got {times!r}")
    n, r = c.shape[0] - 1, int(times)
    if r == 0:
        return c.copy()
    m = np.zeros((n + r + 1, n + 1))
    for i in range(n + r + 1):
        denom = math.comb(n + r, i)
        for j in range(max(0, i - r), min(n, i) + 1):
            m[i, j] = math.comb(n, j) * math.comb(r, i - j) / denom
    return np.tensordot(m, c, axes=(1, 0))


def subdivide(control_points: ArrayLike, t: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Split at parameter ``t`` into the Bernstein forms of ``[0, t]`` and ``[t, 1]``.

    Parameters
    ----------
    control_points : array_like, shape (n+1,) or (n+1, d)
    t : float
        Split parameter (any finite real; values outside ``(0, 1)`` extrapolate).

    Returns
    -------
    left, right : ndarray, each of the shape of ``control_points``
        ``left`` reparametrised over ``[0, t]``, ``right`` over ``[t, 1]``; both map their
        own ``[0, 1]`` onto the respective piece.
    """
    c = _coefficients(control_points)
    t = float(t)
    if not math.isfinite(t):
        raise ValueError(f"subdivision parameter t must be finite, got {t!r}")
    n = c.shape[0] - 1
    b = c.copy()
    left = np.empty_like(c)
    right = np.empty_like(c)
    left[0] = b[0]
    right[n] = b[n]
    for r in range(1, n + 1):
        b[: n + 1 - r] = (1.0 - t) * b[: n + 1 - r] + t * b[1 : n + 2 - r]
        left[r] = b[0]
        right[n - r] = b[n - r]
    return left, right


def multiply(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """Bernstein coefficients of the product ``a(t) * b(t)``.

    ``c_k = sum_{i+j=k} C(m, i) C(n, j) / C(m+n, k) * a_i * b_j`` (exact product formula).

    Parameters
    ----------
    a : array_like, shape (m+1,) or (m+1, ...)
    b : array_like, shape (n+1,) or (n+1, ...)
        Trailing shapes broadcast against each other (a scalar polynomial times a curve,
        or two curves component by component).

    Returns
    -------
    ndarray, shape (m+n+1, ...)
    """
    ca = _coefficients(a, "a")
    cb = _coefficients(b, "b")
    m, n = ca.shape[0] - 1, cb.shape[0] - 1
    trailing = np.broadcast_shapes(ca.shape[1:], cb.shape[1:])
    wa = ca * _binomials(m)[_trailing(ca)]
    wb = cb * _binomials(n)[_trailing(cb)]
    out = np.zeros((m + n + 1,) + trailing)
    for i in range(m + 1):
        out[i : i + n + 1] = out[i : i + n + 1] + wa[i] * wb
    return out / _binomials(m + n)[(slice(None),) + (None,) * len(trailing)]


def dot(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """Scalar Bernstein form of ``a(t) · b(t)`` for curves ``a`` ``(m+1, d)``, ``b`` ``(n+1, d)``.

    Returns
    -------
    ndarray, shape (m+n+1,)
    """
    ca = _coefficients(a, "a")
    cb = _coefficients(b, "b")
    if ca.ndim != 2 or cb.ndim != 2 or ca.shape[1] != cb.shape[1]:
        raise ValueError(
            f"dot needs curves a (m+1, d) and b (n+1, d) of equal d, got {ca.shape}, {cb.shape}"
        )
    return multiply(ca, cb).sum(axis=1)


def cross2(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """Scalar Bernstein form of the planar cross product ``a_x b_y - a_y b_x``.

    Parameters
    ----------
    a : array_like, shape (m+1, 2)
    b : array_like, shape (n+1, 2)

    Returns
    -------
    ndarray, shape (m+n+1,)
    """
    ca = _coefficients(a, "a")
    cb = _coefficients(b, "b")
    if ca.ndim != 2 or cb.ndim != 2 or ca.shape[1] != 2 or cb.shape[1] != 2:
        raise ValueError(
            f"cross2 needs planar curves a (m+1, 2) and b (n+1, 2), got {ca.shape}, {cb.shape}"
        )
    return multiply(ca[:, 0], cb[:, 1]) - multiply(ca[:, 1], cb[:, 0])


def antiderivative(control_points: ArrayLike) -> np.ndarray:
    """Bernstein coefficients of ``P(t) = integral_0^t p``, one degree higher.

    ``P_k = (1 / (n+1)) * sum_{j<k} p_j``, so ``P(0) = 0`` and ``P(1)`` is the integral.

    Returns
    -------
    ndarray, shape (n+2,) or (n+2, d)
    """
    c = _coefficients(control_points)
    n = c.shape[0] - 1
    out = np.zeros((n + 2,) + c.shape[1:])
    out[1:] = np.cumsum(c, axis=0) / (n + 1)
    return out


def integral(control_points: ArrayLike) -> np.ndarray | float:
    """``integral_0^1 p(t) dt``: the mean of the coefficients (float, or ``(d,)``)."""
    c = _coefficients(control_points)
    v = c.mean(axis=0)
    return float(v) if c.ndim == 1 else v


def to_power(control_points: ArrayLike) -> np.ndarray:
    """Power-basis coefficients ``a`` (ascending: ``p(t) = sum_k a_k t**k``).

    ``a_k = C(n, k) * sum_{i<=k} (-1)**(k-i) C(k, i) c_i``.  The power basis is badly
    conditioned on ``[0, 1]`` for high degree; use it for root finding of low degrees.

    Returns
    -------
    ndarray, shape (n+1,) or (n+1, d)
    """
    c = _coefficients(control_points)
    n = c.shape[0] - 1
    m = np.zeros((n + 1, n + 1))
    for k in range(n + 1):
        for i in range(k + 1):
            m[k, i] = math.comb(n, k) * math.comb(k, i) * (-1) ** (k - i)
    return np.tensordot(m, c, axes=(1, 0))


def from_power(coefficients: ArrayLike) -> np.ndarray:
    """Bernstein coefficients from ascending power-basis ``coefficients``.

    ``c_i = sum_{k<=i} C(i, k) / C(n, k) * a_k``.

    Returns
    -------
    ndarray, shape (n+1,) or (n+1, d)
    """
    a = _coefficients(coefficients, "coefficients")
    n = a.shape[0] - 1
    m = np.zeros((n + 1, n + 1))
    for i in range(n + 1):
        for k in range(i + 1):
            m[i, k] = math.comb(i, k) / math.comb(n, k)
    return np.tensordot(m, a, axes=(1, 0))


@dataclass(frozen=True, eq=False)
class Bounds:
    """Convex-hull bounds of a Bernstein polynomial on ``[0, 1]``.

    ``lower <= p(t) <= upper`` for all ``t`` in ``[0, 1]`` (component-wise for curves).
    Unpacks like a pair: ``lo, hi = bounds(c)``.
    """

    lower: np.ndarray | float
    upper: np.ndarray | float

    def __iter__(self):
        return iter((self.lower, self.upper))


def bounds(coefficients: ArrayLike) -> Bounds:
    """The convex-hull bound: least and greatest coefficient (per component).

    Parameters
    ----------
    coefficients : array_like, shape (n+1,) or (n+1, d)

    Returns
    -------
    Bounds
        Floats for a scalar polynomial, ``(d,)`` arrays for a curve.
    """
    c = _coefficients(coefficients, "coefficients")
    lo, hi = c.min(axis=0), c.max(axis=0)
    if c.ndim == 1:
        return Bounds(float(lo), float(hi))
    return Bounds(lo, hi)


# ---------------------------------------------------------------------------------------
# arc length machinery shared with the PH module


@lru_cache(maxsize=4)
def _gauss_legendre(order: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights on ``[0, 1]``."""
    x, w = np.polynomial.legendre.leggauss(order)
    return 0.5 * (x + 1.0), 0.5 * w


def invert_monotone(
    s: np.ndarray,
    total: float,
    value: Any,
    slope: Any,
    initial: np.ndarray | None = None,
) -> np.ndarray:
    """Parameters ``t`` in ``[0, 1]`` with ``value(t) = s``, for increasing ``value``.

    Vectorised Newton iteration safeguarded by bisection: every step keeps a bracket
    ``[lo, hi]`` with ``value(lo) <= s <= value(hi)``; a Newton step that leaves it (or a
    zero ``slope``) is replaced by the bracket midpoint, so convergence is guaranteed.

    Parameters
    ----------
    s : ndarray, shape (N,)
        Targets in ``[0, total]``.
    total : float
        ``value(1)``.
    value, slope : callable ``(M,) -> (M,)``
        The monotone function (e.g. arc length) and its derivative (speed).
    initial : ndarray, shape (N,), optional
        Starting parameters in ``[0, 1]`` (default ``s / total``); a good guess (e.g. from
        a table of ``value``) saves Newton steps, never changes the answer.

    Returns
    -------
    ndarray, shape (N,)
    """
    if initial is not None:
        t = np.clip(np.asarray(initial, dtype=float), 0.0, 1.0)
    else:
        t = np.clip(s / total, 0.0, 1.0) if total > 0.0 else np.zeros_like(s)
    lo = np.zeros_like(s)
    hi = np.ones_like(s)
    active = np.ones(s.shape, dtype=bool)
    for _ in range(MAX_NEWTON_STEPS):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        ti = t[idx]
        f = value(ti) - s[idx]
        # Bracket update: the sign of the residual tells which side the root is on.
        below = f < 0.0
        lo[idx] = np.where(below, ti, lo[idx])
        hi[idx] = np.where(below, hi[idx], ti)
        d = slope(ti)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(d > 0.0, f / d, np.inf)
        newton = ti - step
        outside = ~((newton >= lo[idx]) & (newton <= hi[idx]))
        nt = np.where(outside, 0.5 * (lo[idx] + hi[idx]), newton)
        settled = np.abs(f) <= RESIDUAL_ULPS * np.spacing(np.maximum(np.abs(s[idx]), total))
        done = (np.abs(nt - ti) <= PARAMETER_TOL) | settled | (hi[idx] - lo[idx] <= 0.0)
        # A settled residual is as small as ``value`` resolves: ``t`` stays where it is.
        t[idx] = np.where((f == 0.0) | settled, ti, nt)
        active[idx[done]] = False
    return t


# ---------------------------------------------------------------------------------------
# Bézier curve as a Path


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _tangent_angles(cp: np.ndarray, t: np.ndarray, hodo: np.ndarray) -> np.ndarray:
    """Heading ``(N,)`` at ``t``; where ``r'`` vanishes, use the first non-zero derivative.

    Near a parameter where ``r^(1..k-1)`` vanish, ``r'(t) ~ (t - t0)**(k-1) r^(k)(t0)``, so
    the direction is ``± r^(k)``: ``+`` just after ``t0`` (the curve start) and
    ``(-1)**(k-1)`` just before it (the curve end, ``t0 = 1``).
    """
    d = evaluate(hodo, t)
    scale = float(np.max(np.abs(cp - cp[0]))) or 1.0
    bad = np.hypot(d[:, 0], d[:, 1]) <= STATIONARY_RTOL * scale
    if np.any(bad):
        tb = t[bad]
        db = np.zeros((tb.size, 2))
        found = np.zeros(tb.size, dtype=bool)
        for k in range(2, cp.shape[0]):
            dk = evaluate(derivative(cp, k), tb)
            ok = (~found) & (np.hypot(dk[:, 0], dk[:, 1]) > STATIONARY_RTOL * scale)
            sign = np.where(tb >= 1.0, (-1.0) ** (k - 1), 1.0)
            db[ok] = sign[ok, None] * dk[ok]
            found |= ok
        d = d.copy()
        d[bad] = db
    return np.arctan2(d[:, 1], d[:, 0])


@dataclass(frozen=True, eq=False)
class BezierCurve:
    """Planar Bézier curve of degree ``n >= 1`` as a :class:`Path` in arc length.

    Parameters
    ----------
    control_points : array_like, shape (n+1, 2)
        Stored as a read-only float array.  Not all points may coincide.

    Notes
    -----
    The arc length ``S(t) = integral_0^t |r'(u)| du`` is computed once by adaptive
    composite Gauss–Legendre quadrature (:data:`GAUSS_ORDER` nodes per panel, panels split
    until a panel and its two halves agree to :data:`ARC_LENGTH_RTOL` of the total); arc
    length at any ``t`` adds a Gauss–Legendre integral over the partial panel.  The inverse
    ``t(s)`` is Newton's method with bisection safeguard (:func:`invert_monotone`).
    """

    control_points: np.ndarray
    _breaks: np.ndarray = field(init=False, repr=False)
    _cumulative: np.ndarray = field(init=False, repr=False)
    _hodograph: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        cp = np.asarray(self.control_points, dtype=float)
        if cp.ndim != 2 or cp.shape[1] != 2 or cp.shape[0] < 2:
            raise ValueError(
                f"BezierCurve.control_points must have shape (n+1, 2) with n >= 1, got {cp.shape}"
            )
        if not np.all(np.isfinite(cp)):
            raise ValueError(f"BezierCurve.control_points must be finite, got {cp.tolist()}")
        if np.all(cp == cp[0]):
            raise ValueError(
                "BezierCurve.control_points must not all coincide (a point has no heading)"
            )
        cp = _frozen(cp)
        object.__setattr__(self, "control_points", cp)
        object.__setattr__(self, "_hodograph", _frozen(derivative(cp)))
        breaks, cumulative = self._panels()
        object.__setattr__(self, "_breaks", _frozen(breaks))
        object.__setattr__(self, "_cumulative", _frozen(cumulative))

    # -- quadrature ------------------------------------------------------------------

    def _speed(self, t: np.ndarray) -> np.ndarray:
        d = evaluate(self._hodograph, t)
        return np.hypot(d[..., 0], d[..., 1])

    def _panel_integrals(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        x, w = _gauss_legendre(GAUSS_ORDER)
        h = b - a
        nodes = a[:, None] + h[:, None] * x[None, :]
        return h * (self._speed(nodes.reshape(-1)).reshape(nodes.shape) @ w)

    def _panels(self) -> tuple[np.ndarray, np.ndarray]:
        """Panel breakpoints ``(P+1,)`` and cumulative arc length at each ``(P+1,)``."""
        n = self.control_points.shape[0] - 1
        a = np.linspace(0.0, 1.0, max(2, n) + 1)[:-1]
        b = np.append(a[1:], 1.0)
        whole = self._panel_integrals(a, b)
        # A rough total for the relative tolerance: the control polygon bounds the length.
        polygon = float(np.sum(np.hypot(*np.diff(self.control_points, axis=0).T)))
        done_a: list[np.ndarray] = []
        done_v: list[np.ndarray] = []
        for _ in range(MAX_PANEL_DEPTH + 1):
            m = 0.5 * (a + b)
            left = self._panel_integrals(a, m)
            right = self._panel_integrals(m, b)
            halves = left + right
            ok = np.abs(halves - whole) <= ARC_LENGTH_RTOL * polygon * (b - a)
            # Keep the two halves as panels: a partial-panel integral then agrees with the
            # accepted (more accurate) value at every breakpoint.
            done_a.extend([a[ok], m[ok]])
            done_v.extend([left[ok], right[ok]])
            if np.all(ok):
                break
            bad = ~ok
            a = np.concatenate([a[bad], m[bad]])
            b = np.concatenate([m[bad], b[bad]])
            whole = np.concatenate([left[bad], right[bad]])
        else:
            # Depth exhausted (a cusp): keep the finest estimate rather than fail; the
            # remaining error is bounded by the speed times 2**-MAX_PANEL_DEPTH.
            done_a.append(a)
            done_v.append(whole)
        pa = np.concatenate(done_a)
        pv = np.concatenate(done_v)
        order = np.argsort(pa)
        breaks = np.append(pa[order], 1.0)
        cumulative = np.concatenate([[0.0], np.cumsum(pv[order])])
        return breaks, cumulative

    # -- parametric queries -----------------------------------------------------------

    @property
    def degree(self) -> int:
        return self.control_points.shape[0] - 1

    @property
    def length(self) -> float:
        return float(self._cumulative[-1])

    def point(self, t: ArrayLike) -> np.ndarray:
        """Points ``(N, 2)`` at parameters ``t`` ``(N,)`` (a scalar ``t`` gives ``(2,)``)."""
        return evaluate(self.control_points, t)

    def hodograph(self, t: ArrayLike) -> np.ndarray:
        """Derivative ``r'(t)``: ``(N, 2)`` (a scalar ``t`` gives ``(2,)``)."""
        return evaluate(self._hodograph, t)

    def parametric_speed(self, t: ArrayLike) -> np.ndarray:
        """``|r'(t)|`` of shape ``(N,)``."""
        return self._speed(np.atleast_1d(_parameters(t)))

    def curvature_at(self, t: ArrayLike) -> np.ndarray:
        """Signed curvature ``cross(r', r'') / |r'|**3`` at parameters ``t``: ``(N,)``."""
        tt = np.atleast_1d(_parameters(t))
        d1 = evaluate(self._hodograph, tt)
        d2 = evaluate(derivative(self.control_points, 2), tt)
        cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
        return cross / np.hypot(d1[:, 0], d1[:, 1]) ** 3

    def arc_length(self, t: ArrayLike) -> np.ndarray:
        """``S(t)`` of shape ``(N,)`` for ``t`` in ``[0, 1]``."""
        tt = np.atleast_1d(_parameters(t))
        if tt.size and (tt.min() < 0.0 or tt.max() > 1.0):
            raise ValueError(f"parameters t must lie in [0, 1], got {tt.min()!r}..{tt.max()!r}")
        last = len(self._breaks) - 1
        k = np.searchsorted(self._breaks, tt, side="right") - 1
        at_end = k >= last
        k = np.minimum(k, last - 1)
        partial = self._cumulative[k] + self._panel_integrals(self._breaks[k], tt)
        return np.where(at_end, self._cumulative[-1], partial)

    def parameter_at(self, s: ArrayLike) -> np.ndarray:
        """Inverse arc length: ``t`` ``(N,)`` with ``S(t) = s`` for ``s`` in ``[0, length]``."""
        ss = as_arc_lengths(s, self.length)
        return invert_monotone(ss, self.length, self.arc_length, self.parametric_speed)

    # -- Path protocol ----------------------------------------------------------------

    @property
    def start(self) -> Pose:
        h = _tangent_angles(self.control_points, np.array([0.0]), self._hodograph)[0]
        p = self.control_points[0]
        return Pose(float(p[0]), float(p[1]), float(h))

    @property
    def end(self) -> Pose:
        h = _tangent_angles(self.control_points, np.array([1.0]), self._hodograph)[0]
        p = self.control_points[-1]
        return Pose(float(p[0]), float(p[1]), float(h))

    def poses(self, s: ArrayLike) -> np.ndarray:
        t = self.parameter_at(s)
        out = np.empty((t.size, 3))
        out[:, :2] = self.point(t)
        out[:, 2] = _tangent_angles(self.control_points, t, self._hodograph)
        return out

    def curvature(self, s: ArrayLike) -> np.ndarray:
        return self.curvature_at(self.parameter_at(s))

    # -- values and serialisation -----------------------------------------------------

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, BezierCurve):
            return NotImplemented
        return np.array_equal(self.control_points, other.control_points)

    def __hash__(self) -> int:
        return hash((self.control_points.shape, self.control_points.tobytes()))

    def to_dict(self) -> dict[str, Any]:
        return {"type": "bezier", "control_points": self.control_points.tolist()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> BezierCurve:
        if d.get("type", "bezier") != "bezier":
            raise ValueError(f"BezierCurve.from_dict needs type 'bezier', got {d.get('type')!r}")
        if "control_points" not in d:
            raise ValueError("BezierCurve.from_dict needs key 'control_points'")
        return cls(np.asarray(d["control_points"], dtype=float))


register_segment("bezier", BezierCurve.from_dict)
