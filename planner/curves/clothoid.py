"""Clothoids, G1 Hermite clothoid fitting and continuous-curvature (CC) Dubins-like paths.

A clothoid (Euler spiral) has curvature linear in arc length:
``kappa(s) = kappa0 + sharpness * s``, heading
``theta(s) = theta0 + kappa0 s + sharpness s^2 / 2`` and position
``p(s) = p0 + s * integral_0^1 exp(i theta(s tau)) d tau``.

Generalised Fresnel integrals (Bertolazzi & Frego 2015, "G1 fitting with clothoids").  With
``X_k(a, b, c) + i Y_k(a, b, c) = integral_0^1 tau^k exp(i (a tau^2 / 2 + b tau + c)) d tau``
a clothoid's position at ``s`` is ``p0 + s (X_0 + i Y_0)(sharpness s^2, kappa0 s, theta0)``.

* ``|a|`` not small: completing the square turns ``X_0 + i Y_0`` into a difference of the
  standard Fresnel integrals (:func:`scipy.special.fresnel`); ``k = 1, 2`` follow from
  integrating ``d/dtau exp(i phi)`` by parts.  The absolute error is about
  ``eps * (1 + |b| / |a|)`` (the phase ``-b^2 / (2 a)`` of the completed square is large
  when ``|a|`` is small), so this form is only used for ``|a|`` above a threshold.  The
  by-parts ``k = 1, 2`` divide by ``a`` once more each, so they lose a further factor
  ``|b| / |a|`` per order; they only feed Newton's derivative in the G1 fit.
* ``|a|`` small (lines, arcs and nearly-arcs, including ``a == 0``): the exact series
  ``sum_n (i a / 2)^n / n! * M_{k + 2n}(b)`` in the moments
  ``M_m(b) = integral_0^1 tau^m exp(i b tau) d tau``.  Its terms are bounded by
  ``(|a| / 2)^n / n!``, so it converges fast and without cancellation.  The moments obey
  ``i b M_m = exp(i b) - m M_{m-1}``; run upward this amplifies errors by ``m / |b|`` per
  step, run downward by ``|b| / m``, so the direction is chosen per ``b`` for which the
  product of the factors over the needed range stays ``<= 1`` (upward from the closed form
  ``M_0 = exp(i b / 2) sin(b / 2) / (b / 2)``, downward from the convergent hypergeometric
  series of the top moment).

G1 Hermite interpolation (Bertolazzi & Frego): in the frame of the chord (length ``r``,
direction ``phi``) with ``phi0 = theta0 - phi``, ``phi1 = theta1 - phi`` wrapped to
``(-pi, pi]`` and ``delta = phi1 - phi0``, the normalised heading is
``A tau^2 + (delta - A) tau + phi0``; the end lies on the chord iff
``g(A) = Y_0(2 A, delta - A, phi0) = 0``, with ``g'(A) = X_2 - X_1`` at the same arguments.
Newton from the paper's guess converges in a few steps; then ``L = r / X_0``,
``kappa0 = (delta - A) / L`` and ``sharpness = 2 A / L^2``.

CC paths (Fraichard & Scheuer 2004, "From Reeds and Shepp's to continuous-curvature
paths").  A CC turn of deflection ``delta`` is clothoid (curvature ``0 -> kappa_max`` at the
sharpness bound), arc, clothoid (``kappa_max -> 0``).  In the frame of a left turn's start,
the arc's centre is ``Omega = (x_Omega, y_Omega)``; every CC turn starts and ends on the
*outer circle* of radius ``R = |Omega|`` about ``Omega``, its start heading making the angle
``mu = atan2(x_Omega, y_Omega)`` with the circle's tangent (inward) and its end heading the
same angle outward.  Hence a straight leaving or entering a turn is tangent to the circle of
radius ``y_Omega = R cos mu`` about ``Omega``, its contact point ``x_Omega`` from the turn's
end along the line; two consecutive turns of opposite direction have centres ``2 R`` apart
and meet at the midpoint.  These give CSC and CCC words exactly like Dubins words.  A turn
whose deflection is below ``delta_min = kappa_max^2 / sharpness_max`` (too small for two full
clothoids) is an *elementary path*: two symmetric clothoids of a lower sharpness ``sigma``,
chosen such that the symmetry axis passes through ``Omega``; the reflection in that axis maps
the outer circle and the angle ``mu`` onto themselves, so the end is on the circle with the
same angle.  A zero deflection is the straight ``2 x_Omega``.  Elementary paths exist only
for deflections below :data:`ELEMENTARY_DEFLECTION_LIMIT` (~4.5949 rad), beyond which the
pair's chord points backwards: with ``kappa_max^2 / sharpness_max`` above it, deflections
between the two have no turn of peak ``kappa_max``.

Peak curvatures.  Nothing forces a turn's arc to sit at ``kappa_max``: a turn of any peak
``kappa <= kappa_max`` (clothoids still at ``sharpness_max``) is within the bounds, and its
circles differ (shorter clothoids and smaller ``x_Omega``, larger ``y_Omega``).
:func:`cc_path` evaluates every word for a set of peaks (:func:`cc_peak_curvatures`) at once
and returns the shortest.  This finds paths that turns of peak ``kappa_max`` miss: a CSC word
whose straight would be negative (centres closer than ``2 x_Omega``) often fits with a lower
peak, where ``kappa_max`` turns need a loop (in random trials about a fifth of the pose pairs
get shorter, some by a factor 4).  It also makes :func:`cc_path` total: for a peak of ratio
``kappa^2 / sharpness_max`` below the limit every deflection has a turn, and then LSL exists
whenever its centres are at least ``2 x_Omega`` apart and LRL (same centres) whenever they
are at most ``4 R`` apart, which covers every pose pair.  A word's length is piecewise
smooth in the peak, so the shortest over a finite set of peaks is a little above the best
peak's (about 1% on average against a dense set of 160 peaks).  :func:`cc_path` finds that
shortest word by a scalar scan (:func:`_shortest_cc_plan`) that bounds the turns it has not
evaluated and computes elementary paths only for words that can still win.  It reads the
poses only through ``end - start`` and the headings, so it is the plan of the pair moved to
the origin; there its lengths are those of the peak table of :func:`cc_candidates` to
rounding (~1e-15 relative), and so is its choice, but for words tied to within rounding of
:data:`TIE_TOLERANCE`.  The table works from the absolute coordinates and rounds relative to
them: far from the origin the two agree to ~1e-15 of the coordinates' magnitude (at
coordinates ~1e6 that is ~1e-10 of a short path), and near-degenerate pairs (on the table's
tolerance tests) may get another word there.

Many pose pairs.  :func:`cc_lengths_and_turning` (one turn geometry) and
:func:`cc_lengths_and_turning_at` (a peak curvature per pair) evaluate the word table of
:func:`cc_words` for ``N`` pairs at once, the pairs on the axis the table gives to peaks.
Every step is elementwise and takes the same operations as the one-pair table (the headings'
sines and cosines from :mod:`math`, as there), so each pair's length, turning and word are
those of :func:`cc_words` bit for bit.
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from functools import cached_property, lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.special import fresnel

from planner.curves.path import Arc, Chain, Line, as_arc_lengths, register_segment
from planner.geometry import Pose

_TWO_PI = 2.0 * math.pi

#: Vectorised evaluation: ``|a|`` below this uses the moment series.  Above it the Fresnel
#: form's error ``~ eps * |b| / |a|`` is at most ``4 eps |b|``, i.e. as good as the rounding
#: of the heading itself; below it the series needs at most ~11 terms.
SERIES_A_THRESHOLD = 0.25
#: Scalar evaluation inside the G1 Newton loop (speed matters there): a smaller threshold
#: keeps the series short; the Fresnel form's error stays below ``~2e-15 |b|`` above it.
SERIES_A_THRESHOLD_SCALAR = 0.1
#: Series are summed until the next term is below this (absolute; the sums are <= 1).
_SERIES_CUTOFF = 1e-18
#: ``|X_0 + i Y_0| / |a|`` is at least ``1 / (2 pi k)^2`` near ``(a, b) = (0, 2 k pi)`` (the
#: ``a`` term ``i a M_2 / 2``'s imaginary part, which ``M_0`` cannot cancel); a little less
#: to cover the curvature of the band's edges (the minimum over the band, ``0.02534``, sits
#: at ``1 / (4 pi^2)`` itself).
_CLOSED_FLOOR = 0.025

#: Gauss-Legendre rule for ``X_0 + i Y_0`` where the phase ``phi(tau) = a tau^2 / 2 + b tau``
#: turns slowly: used when ``max(|b|, |a + b|)`` (the largest ``|phi'|`` on ``[0, 1]``) is at
#: most :data:`GAUSS_RATE_LIMIT`.  The integrand is entire, so Gauss' error is at most
#: ``(64 / 15) M rho^(-2 n) / (rho^2 - 1) / 2`` for every Bernstein ellipse ``rho`` of
#: ``[0, 1]``, ``M`` the largest ``|exp(i phi)| = exp(-Im phi)`` on it (Trefethen, "Is Gauss
#: quadrature better than Clenshaw-Curtis?", 2008).  Maximised over every ``(a, b)`` within
#: the rate limit and minimised over ``rho``, the bound is ~5e-19 for 16 nodes at rate 8
#: (and below 1e-17 up to rate 9.5): far below the rounding of the sum (a few ulps; the
#: weights sum to 1).  Every CC turn's clothoid has rate ``<= kappa^2 / sigma`` (about 1 by
#: default), so the rule serves nearly every call with a few vectorised operations; beyond
#: the limit the moment series and the Fresnel form take over.  One rule for every rate
#: keeps a path's poses bit-identical to its elements' own.
GAUSS_NODES = 16
GAUSS_RATE_LIMIT = 8.0
#: ... except near the only zeros of ``X_0 + i Y_0``, ``(a, b) = (0, +-2 pi)`` (a closed
#: circle; a clothoid with ``a != 0`` never closes: without an inflection its osculating
#: circles nest, with one it is the simple Euler spiral).  There the integral is small while
#: the rule's terms are ``O(1)``, so it keeps only ``~eps`` absolutely: ``~eps * s`` in
#: position, ``3e-8`` for the G1 fit from ``(0, 0, 0)`` to ``(-1, 0, 1.19e-7)`` (a circle of
#: radius ``8.4e6`` through a chord of ``1``).  Points with ``|a| < SERIES_A_THRESHOLD`` and
#: ``|b|`` within this of ``2 pi`` take the moment series instead, whose ``M_0`` has the
#: cancelling ``sin(b / 2)`` from ``b / 2`` reduced by ``pi`` in double-length arithmetic
#: (``b = kappa0 s`` as the exact product of the two doubles), which keeps ``X_0 + i Y_0``
#: to a few ulps *relative*.  Outside the band ``|X_0 + i Y_0| >= 0.0066`` (on a dense grid
#: of the rate limit's ``(a, b)``), where the rule's ``~10 eps`` absolute error is ``1e-13``
#: of the chord at most.
CLOSING_MARGIN = 1.0

#: Newton on ``g(A)`` stops when ``|g| <=`` this times ``X_0 = r / L``.  ``L g`` is the end's
#: offset from the chord, so the end position is then right to ``1e-12 * r``, well inside
#: the 1e-9 promised for every family's end pose.  (A nearly closed circle, ``L >> r``, has
#: a further floor ``~eps L / 2`` that no clothoid of doubles escapes: see :func:`fit_g1`.)
NEWTON_TOLERANCE = 1e-12
#: ... or when a Newton step changes ``A`` by less than this (relative, floor 1): ``g`` is
#: then at its rounding level, which may sit above the tolerance for long looping clothoids.
NEWTON_STEP_TOLERANCE = 1e-14
#: The paper's guess converges in <= ~4 steps everywhere; more means something is wrong.
NEWTON_MAX_ITERATIONS = 20
#: Coefficients of the Bertolazzi-Frego guess ``A ~ (phi0 + phi1) (c1 + c2 x y +
#: c3 (x^2 + y^2))`` with ``x = phi0 / pi``, ``y = phi1 / pi`` (their fit of the exact ``A``
#: over the square of normalised angles; within ~0.2 of the root everywhere).
_GUESS_C1 = 3.070645
_GUESS_C2 = 0.947923
_GUESS_C3 = -0.673029
#: Two points closer than this (relative to their distance from the origin, floor 1) give
#: no chord direction for G1 fitting.
COINCIDENT_TOLERANCE = 1e-14

#: A computed turn deflection within this many radians below a full turn is a rounded zero,
#: not a near-complete loop (the shift of the end pose it allows is ~1e-12 times the turn's
#: size, far below 1e-9).
ANGLE_TOLERANCE = 1e-12
#: A tangent condition violated by at most this fraction of the lengths involved is a
#: rounded equality (a zero-length straight), not an infeasible word.
FEASIBILITY_TOLERANCE = 1e-12
#: Degenerate words (straight ``S``, single turn ``L``/``R``) are taken when the goal is on
#: the start's line / turn to this fraction of the scale; the end pose error is as small.
DEGENERATE_TOLERANCE = 1e-12
#: Words whose lengths differ by at most this fraction are tied (a straight goal is also an
#: LSL with empty turns, ~1e-15 shorter or longer by rounding): the earlier word wins.
TIE_TOLERANCE = 1e-12
#: Curvature at the joints of a CC path may differ by rounding only.
CURVATURE_JOINT_TOLERANCE = 1e-9
#: Relative slack on ``kappa_max`` / ``sharpness_max`` for rounding (``kappa0 + sigma L`` of
#: a clothoid that should end exactly on the bound).
LIMIT_TOLERANCE = 1e-12

#: The deflection at which ``q(delta) = integral_0^1 cos(delta (tau^2 - 1) / 2) d tau`` (the
#: chord of two symmetric clothoids of total deflection ``delta``, on their mid heading, per
#: unit length) vanishes: the root of ``C(t) cos(delta / 2) + S(t) sin(delta / 2)`` with
#: ``t = sqrt(delta / pi)`` (the last double where scipy's Fresnel integrals give q > 0).
#: A deflection below ``kappa^2 / sigma`` has an elementary path iff it is below this limit
#: (checked numerically for ratios ``kappa^2 / sigma`` up to 20; the tests repeat it):
#: beyond, the pair's end would lie behind its start on the mid heading, while ``Omega``
#: lies ahead.
ELEMENTARY_DEFLECTION_LIMIT = 4.594879147216278

#: Peak curvatures tried by :func:`cc_path`, as fractions of ``kappa_max`` (for ratios
#: ``kappa_max^2 / sharpness_max`` up to ~2 the best peak is ``kappa_max`` or a little
#: below) ...
PEAK_FRACTIONS: tuple[float, ...] = (1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3)
#: ... and as ratios ``kappa^2 / sharpness_max``, those below ``kappa_max``'s (for large
#: ratios the best peak has a ratio of ~1-4: a higher peak's longer clothoids cost more than
#: its tighter arc saves).  Ratios below :data:`ELEMENTARY_DEFLECTION_LIMIT` give complete
#: turn families.  Chosen on random pose pairs: the shortest over these is within ~1% on
#: average of the shortest over 160 peaks, for ratios 0.1 to 20.
PEAK_RATIOS: tuple[float, ...] = (4.5, 3.2, 2.2, 1.5, 1.0, 0.6, 0.35)

_INV_SQRT_PI = 1.0 / math.sqrt(math.pi)
#: ``pi - math.pi`` (the tail of pi as a double-double), for reductions by multiples of pi.
_PI_LO = 1.2246467991473532e-16
#: Veltkamp's splitting constant ``2^27 + 1``: ``x`` splits exactly into two 26-bit halves.
_SPLITTER = 134217729.0
#: Turn families kept by :func:`_peak_family` (one per pair of limits in use).
_FAMILY_CACHE_SIZE = 64

#: CC words in the order ties are broken (degenerate words first: they are exact).
WORDS: tuple[str, ...] = ("S", "L", "R", "LSL", "LSR", "RSL", "RSR", "RLR", "LRL")


def _check_finite(name: str, value: Any) -> float:
    if type(value) is float and math.isfinite(value):
        return value  # the common case, kept cheap for the G1 hot path
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return v


def _check_pose(name: str, pose: Any) -> Pose:
    if not isinstance(pose, Pose):
        raise ValueError(f"{name} must be a Pose, got {type(pose).__name__}")
    return pose


def _check_positive(name: str, value: Any) -> float:
    v = _check_finite(name, value)
    if v <= 0.0:
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return v


# --------------------------------------------------------------------------------------
# Generalised Fresnel integrals
# --------------------------------------------------------------------------------------


def _product_error(x: np.ndarray, y: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``x y - p`` exactly for ``p = fl(x y)`` (Dekker's two-product; numpy has no fma).

    Zero where a split overflows (``|x|`` or ``|y|`` beyond ~1e300), which only drops a
    correction below the rounding of ``p``."""
    with np.errstate(over="ignore", invalid="ignore"):
        cx = _SPLITTER * x
        xh = cx - (cx - x)
        xl = x - xh
        cy = _SPLITTER * y
        yh = cy - (cy - y)
        yl = y - yh
        err = ((xh * yh - p) + xh * yl + xl * yh) + xl * yl
    return np.where(np.isfinite(err), err, 0.0)


def _closing(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Points near a closed circle, where the Gauss rule cancels (:data:`CLOSING_MARGIN`)."""
    return (np.abs(a) < SERIES_A_THRESHOLD) & (np.abs(np.abs(b) - _TWO_PI) < CLOSING_MARGIN)


def _moments(b: np.ndarray, mmax: int, b_lo: np.ndarray | None = None) -> np.ndarray:
    """``M_m(b) = int_0^1 tau^m exp(i b tau) d tau`` for ``m = 0..mmax``: ``(mmax+1, N)``.

    ``b_lo`` (optional, same shape) is the tail of a double-double ``b + b_lo``.  It only
    enters ``M_0``, through ``b``'s distance to the nearest ``2 k pi`` (``k != 0``): near
    those zeros of ``M_0`` is the one place where ``b``'s rounding shows."""
    out = np.empty((mmax + 1, b.size), dtype=complex)
    half = 0.5 * b
    out[0] = np.exp(1j * half) * np.sinc(half / math.pi)
    turns = np.rint(b / _TWO_PI)
    far = turns != 0.0
    if far.any():
        # M_0 = exp(i b / 2) sin(b / 2) / (b / 2) = exp(i d) sin(d) / (b / 2) with
        # d = b / 2 - k pi, k = round(b / 2 pi): sin(b / 2) is small near b = 2 k pi and
        # only d carries it.  k pi = p + p_err exactly, and b / 2 - p is exact (Sterbenz:
        # b / 2 is within pi / 2 of k pi), so d keeps its relative accuracy.
        k, hb = turns[far], half[far]
        p = k * math.pi
        d = ((hb - p) - _product_error(k, np.full_like(k, math.pi), p)) - k * _PI_LO
        if b_lo is not None:
            d += 0.5 * b_lo[far]
        out[0, far] = np.exp(1j * d) * (np.sin(d) / hb)
    if mmax == 0:
        return out
    absb = np.abs(b)
    with np.errstate(divide="ignore"):
        upward = mmax * np.log(absb) >= math.lgamma(mmax + 1)
    if upward.any():
        bu = b[upward]
        e = np.exp(1j * bu)
        inv = 1.0 / (1j * bu)
        prev = out[0, upward]
        for m in range(1, mmax + 1):
            prev = (e - m * prev) * inv
            out[m, upward] = prev
    down = ~upward
    if down.any():
        bd = b[down]
        e = np.exp(1j * bd)
        # M_mmax = exp(i b) sum_j (-i b)^j / ((mmax+1) ... (mmax+1+j)): ratio < 1/e here.
        term = e / (mmax + 1)
        total = term.copy()
        bound = 1.0 / (mmax + 1)
        bmax = float(np.max(np.abs(bd)))
        j = 1
        while bound > _SERIES_CUTOFF:
            term = term * (-1j * bd) / (mmax + 1 + j)
            total += term
            bound *= bmax / (mmax + 1 + j)
            j += 1
        cur = total
        out[mmax, down] = cur
        for m in range(mmax, 1, -1):
            cur = (e - 1j * bd * cur) / m
            out[m - 1, down] = cur
    return out


def _series_terms(amax: float, cutoff: float = _SERIES_CUTOFF) -> int:
    """Highest ``n`` such that the series in ``a`` is truncated below ``cutoff``."""
    n, bound = 0, 1.0
    while True:
        bound *= 0.5 * amax / (n + 1)
        if bound < cutoff:
            return n
        n += 1


def _gauss_rule(nodes: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nodes ``tau`` and ``tau^2 / 2`` and weights of the ``nodes``-point rule on [0, 1],
    with ``tau = 1`` appended at weight 0 (its phase is the end heading, for free)."""
    x, w = np.polynomial.legendre.leggauss(nodes)
    tau = np.append(0.5 * (x + 1.0), 1.0)
    out = (tau, 0.5 * tau * tau, np.append(0.5 * w, 0.0))
    for arr in out:
        arr.setflags(write=False)
    return out


_TAU, _HALF_TAU_SQ, _WEIGHTS = _gauss_rule(GAUSS_NODES)
#: Points per vectorised Gauss evaluation (its phases take ~0.3 kB per point).
_GAUSS_CHUNK = 4096
#: Shifts ``(0, pi / 2)`` that make one cosine call give cosines and sines.
_QUARTER_TURN = (0.0, 0.5 * math.pi)


def _fresnel0(a: np.ndarray, b: np.ndarray, b_lo: np.ndarray | None = None) -> np.ndarray:
    """``X_0 + i Y_0`` at ``c = 0`` for 1-D float arrays of equal size: ``(N,)`` complex.

    ``b_lo``: optional tail of ``b`` as a double-double (see :func:`_moments`)."""
    out = np.empty(a.size, dtype=complex)
    if a.size == 0:
        return out
    quick = np.maximum(np.abs(b), np.abs(a + b)) <= GAUSS_RATE_LIMIT
    quick &= ~_closing(a, b)
    if quick.all():
        return _gauss(a, b)
    if quick.any():
        out[quick] = _gauss(a[quick], b[quick])
    slow = ~quick
    out[slow] = _fresnel_far(a[slow], b[slow], None if b_lo is None else b_lo[slow])
    return out


def _gauss(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Gauss-Legendre ``X_0 + i Y_0`` (:data:`GAUSS_NODES`), rates within the limit."""
    phase = a[:, None] * _HALF_TAU_SQ + b[:, None] * _TAU
    return np.dot(np.cos(phase), _WEIGHTS) + 1j * np.dot(np.sin(phase), _WEIGHTS)


def generalized_fresnel(a: ArrayLike, b: ArrayLike, c: ArrayLike = 0.0) -> np.ndarray:
    """``X_0 + i Y_0 = int_0^1 exp(i (a tau^2 / 2 + b tau + c)) d tau``, vectorised.

    Parameters
    ----------
    a, b, c : array_like
        Broadcast together to shape ``(N,)`` (scalars allowed).

    Returns
    -------
    ndarray of complex, shape (N,)
        Accurate to ~``eps * (1 + |b|)`` for every ``a`` (including ``a == 0``).
    """
    if (
        type(a) is np.ndarray
        and type(b) is np.ndarray
        and type(c) is np.ndarray
        and a.ndim == 1
        and a.shape == b.shape == c.shape
        and a.dtype == b.dtype == c.dtype == np.float64
    ):
        # The screens' and repairs' own arrays (many small calls): already what the
        # conversions below would make, so the same numbers without their cost.
        return _fresnel0(a, b) * np.exp(1j * c)
    a, b, c = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (a, b, c))
    a, b, c = np.broadcast_arrays(a, b, c)
    return _fresnel0(a.ravel(), b.ravel()) * np.exp(1j * c.ravel())


def _fresnel_far(a: np.ndarray, b: np.ndarray, b_lo: np.ndarray | None = None) -> np.ndarray:
    """``X_0 + i Y_0`` at ``c = 0`` beyond the Gauss rules: the moment series for small
    ``|a|``, the Fresnel form otherwise (see the module notes)."""
    out = np.empty(a.size, dtype=complex)
    small = np.abs(a) < SERIES_A_THRESHOLD
    if small.any():
        asm, bsm = a[small], b[small]
        amax = float(np.max(np.abs(asm)))
        cutoff = _SERIES_CUTOFF
        turns = float(np.max(np.abs(np.rint(bsm / _TWO_PI))))
        if turns > 0.0 and amax > 0.0:
            # Near b = 2 k pi the sum is small, |X_0 + i Y_0| >= |a| / (2 pi k)^2 (to first
            # order in (a, b - 2 k pi); 0.0253 |a| over the closing band for k = 1): the
            # absolute cutoff becomes a relative one.
            cutoff *= min(1.0, _CLOSED_FLOOR * amax / (turns * turns))
        nmax = _series_terms(amax, cutoff)
        mom = _moments(bsm, 2 * nmax, None if b_lo is None else b_lo[small])
        total = mom[0].copy()
        coef = np.ones(asm.size, dtype=complex)
        for n in range(1, nmax + 1):
            coef = coef * (0.5j * asm) / n
            total += coef * mom[2 * n]
        out[small] = total
    big = ~small
    if big.any():
        ab, bb = a[big], b[big]
        sgn = np.sign(ab)
        root = np.sqrt(np.abs(ab) / math.pi)
        w0 = sgn * bb / np.sqrt(math.pi * np.abs(ab))
        s0, c0 = fresnel(w0)
        s1, c1 = fresnel(w0 + root)
        eta = -(bb * bb) / (2.0 * ab)
        out[big] = np.exp(1j * eta) * ((c1 - c0) + 1j * sgn * (s1 - s0)) / root
    return out


def _moments_scalar(b: float, mmax: int) -> list[complex]:
    """Scalar :func:`_moments` in :mod:`math` / :mod:`cmath` (no numpy overhead)."""
    half = 0.5 * b
    m0 = cmath.exp(1j * half) * (math.sin(half) / half if half != 0.0 else 1.0)
    out = [m0] * (mmax + 1)
    absb = abs(b)
    e = cmath.exp(1j * b)
    if absb > 0.0 and mmax * math.log(absb) >= math.lgamma(mmax + 1):
        inv = 1.0 / (1j * b)
        prev = m0
        for m in range(1, mmax + 1):
            prev = (e - m * prev) * inv
            out[m] = prev
        return out
    term = e / (mmax + 1)
    total = term
    bound = 1.0 / (mmax + 1)
    mib = -1j * b
    j = 1
    while bound > _SERIES_CUTOFF:
        term = term * mib / (mmax + 1 + j)
        total += term
        bound *= absb / (mmax + 1 + j)
        j += 1
    out[mmax] = total
    ib = 1j * b
    for m in range(mmax, 1, -1):
        total = (e - ib * total) / m
        out[m - 1] = total
    return out


def _fresnel_moments_scalar(a: float, b: float, c: float) -> tuple[complex, complex, complex]:
    """``X_k + i Y_k`` for ``k = 0, 1, 2`` at scalar ``(a, b, c)`` (the G1 hot path)."""
    if abs(a) < SERIES_A_THRESHOLD_SCALAR:
        # Lines and arcs (a == 0) need no series term at all, so count the terms.
        nmax = _series_terms(abs(a))
        mom = _moments_scalar(b, 2 + 2 * nmax)
        z0, z1, z2 = mom[0], mom[1], mom[2]
        coef = 1.0 + 0j
        for n in range(1, nmax + 1):
            coef *= 0.5j * a / n
            z0 += coef * mom[2 * n]
            z1 += coef * mom[2 * n + 1]
            z2 += coef * mom[2 * n + 2]
    else:
        sgn = 1.0 if a > 0.0 else -1.0
        absa = abs(a)
        root = math.sqrt(absa / math.pi)
        w0 = sgn * b / math.sqrt(math.pi * absa)
        sv, cv = fresnel((w0, w0 + root))
        z0 = (
            cmath.exp(-0.5j * b * b / a)
            * complex(float(cv[1] - cv[0]), sgn * float(sv[1] - sv[0]))
            / root
        )
        # int (a tau + b) tau^k exp(i phi) by parts, phi(1) = a/2 + b; exp(i p) - 1 is
        # written as 2 i sin(p/2) exp(i p/2) to keep its accuracy for small p.
        p1 = 0.5 * a + b
        e1 = cmath.exp(1j * p1)
        z1 = (2.0 * math.sin(0.5 * p1) * cmath.exp(0.5j * p1) - b * z0) / a
        z2 = (-1j * e1 + 1j * z0 - b * z1) / a
    rot = cmath.exp(1j * c)
    return z0 * rot, z1 * rot, z2 * rot


# --------------------------------------------------------------------------------------
# Clothoid
# --------------------------------------------------------------------------------------

#: Arc-length requests up to this size are checked in Python (numpy's reductions cost more
#: than the work on a few points); larger ones by :func:`planner.curves.path.as_arc_lengths`.
_SMALL_REQUEST = 32


def _arc_lengths(s: ArrayLike, length: float) -> np.ndarray:
    """:func:`~planner.curves.path.as_arc_lengths` (same checks, errors and clipping) with a
    cheap path for the few points a Newton step asks for."""
    arr = np.asarray(s, dtype=float)
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1 or arr.size > _SMALL_REQUEST:
        return as_arc_lengths(arr, length)
    if arr.size == 0:
        return arr
    vals = arr.tolist()
    lo, hi = min(vals), max(vals)
    slack = 1e-9 * max(1.0, length)
    # The sum is finite iff every value is (a NaN or inf poisons it).
    if not math.isfinite(sum(vals)) or lo < -slack or hi > length + slack:
        return as_arc_lengths(arr, length)  # raises its error
    if lo < 0.0 or hi > length:
        return np.clip(arr, 0.0, length)
    return arr


def _phase_rate(kappa0: float, sharpness: float, length: float) -> float:
    """Bound on ``max(|b|, |a + b|)`` over every ``s`` in ``[0, length]`` for the clothoid's
    ``a = sharpness s^2``, ``b = kappa0 s``: ``|kappa0 + sharpness t| s`` is largest at an end
    of ``t`` in ``[0, s]``, and grows with ``s``."""
    return length * max(abs(kappa0), abs(kappa0 + sharpness * length))


def _gauss_serves(kappa0: float, sharpness: float, length: float, rate: float) -> bool:
    """Whether the Gauss rule serves every point of the clothoid: its phase rate is within
    :data:`GAUSS_RATE_LIMIT` and no point is in the closing band (:func:`_closing`).  Both
    ``|b| = |kappa0| s`` and ``|a| = |sharpness| s^2`` grow with ``s``, so the band is met
    iff ``|b|`` passes ``2 pi - CLOSING_MARGIN``, at ``s1``, with ``|a(s1)|`` still small."""
    if rate > GAUSS_RATE_LIMIT:
        return False
    edge = _TWO_PI - CLOSING_MARGIN
    return not (
        abs(kappa0) * length > edge
        and abs(sharpness) * (edge * edge) < SERIES_A_THRESHOLD * (kappa0 * kappa0)
    )


@dataclass(frozen=True)
class _GaussTable:
    """Rows of :func:`_gauss_poses` for ``M`` elements (clothoids, arcs, lines)."""

    along: np.ndarray  # (M, n + 1): kappa0 tau
    bend: np.ndarray  # (M, n + 1): sharpness tau^2 / 2
    shift: np.ndarray  # (2, M, 1): theta0 and theta0 - pi / 2
    origin: np.ndarray  # (2, M): x0, y0

    @classmethod
    def of(cls, params: list[tuple[float, float, float, float, float]]) -> _GaussTable:
        """From ``(x0, y0, theta0, kappa0, sharpness)`` per element."""
        arr = np.array(params, dtype=float).reshape(-1, 5)
        along = arr[:, 3:4] * _TAU
        bend = arr[:, 4:5] * _HALF_TAU_SQ
        shift = np.stack([arr[:, 2] - q for q in _QUARTER_TURN])[:, :, None]
        return cls(along, bend, shift, np.ascontiguousarray(arr[:, :2].T))


def _gauss_poses(s: np.ndarray, table: _GaussTable, idx: Any) -> np.ndarray:
    """Poses ``(N, 3)`` at local arc lengths ``s`` on the elements ``idx`` of ``table`` (a
    slice for a single element), all with phase rates within :data:`GAUSS_RATE_LIMIT`.

    ``theta(s tau)`` at the nodes, its cosine and sine (a cosine a quarter turn back) in one
    call: ``x = x0 + s int_0^1 cos theta(s tau) d tau`` and ``y`` likewise; the appended node
    ``tau = 1`` carries the heading at ``s``.  Every row is computed on its own (``np.dot``
    reduces each row alone, and one point is done in the same operations), so a pose does
    not depend on the other points requested.
    """
    if s.size == 1 and type(idx) is slice:
        # One point on one element: the same floating-point operations, in Python where
        # numpy's overhead would dominate.
        si = float(s[0])
        along, bend = table.along[idx], table.bend[idx]
        phase = table.shift[:, idx] + si * (along + si * bend)
        x, y = np.dot(np.cos(phase), _WEIGHTS).ravel().tolist()
        x0, y0 = table.origin[:, 0].tolist()
        h = float(table.shift[0, 0, 0]) + si * (float(along[0, -1]) + si * float(bend[0, -1]))
        return np.array([[x0 + si * x, y0 + si * y, math.pi - (math.pi - h) % _TWO_PI]])
    if s.size > _GAUSS_CHUNK:
        # Bounded memory: the phases are (2, N, n + 1) doubles.
        return np.concatenate(
            [
                _gauss_poses(
                    s[i : i + _GAUSS_CHUNK],
                    table,
                    idx if type(idx) is slice else idx[i : i + _GAUSS_CHUNK],
                )
                for i in range(0, s.size, _GAUSS_CHUNK)
            ]
        )
    col = s[:, None]
    phase = table.shift[:, idx] + col * (table.along[idx] + col * table.bend[idx])
    pos = np.dot(np.cos(phase), _WEIGHTS)
    pos *= s
    pos += table.origin[:, idx]
    out = np.empty((s.size, 3))
    out[:, :2] = pos.T
    heading = out[:, 2]
    np.subtract(math.pi, phase[0, :, -1], out=heading)
    np.mod(heading, _TWO_PI, out=heading)
    np.subtract(math.pi, heading, out=heading)  # geometry.wrap_angle
    return out


def _clothoid_poses(
    s: np.ndarray, x0: float, y0: float, theta0: float, kappa0: float, sharpness: float
) -> np.ndarray:
    """Poses ``(N, 3)`` of any clothoid (the general :func:`_fresnel0` path)."""
    k = np.full_like(s, kappa0)
    b = k * s
    # b's rounding error: near a closed circle it is as large as the position itself.
    z = _fresnel0(sharpness * s * s, b, _product_error(k, s, b)) * (s * cmath.exp(1j * theta0))
    out = np.empty((s.size, 3))
    out[:, 0] = x0 + z.real
    out[:, 1] = y0 + z.imag
    heading = theta0 + s * (kappa0 + 0.5 * sharpness * s)
    out[:, 2] = math.pi - np.mod(math.pi - heading, _TWO_PI)  # geometry.wrap_angle
    return out


_ONE = slice(0, 1)


@dataclass(frozen=True)
class Clothoid:
    """A clothoid segment: curvature ``kappa0 + sharpness * s`` for ``s`` in ``[0, length]``.

    Parameters
    ----------
    start : Pose
        Pose at ``s = 0``.
    kappa0 : float
        Signed curvature at ``s = 0`` (positive turning left).
    sharpness : float
        ``d kappa / d s`` (any sign; ``0`` gives an arc or a line).
    length : float
        Arc length, ``>= 0``.
    """

    start: Pose
    kappa0: float
    sharpness: float
    length: float

    def __post_init__(self) -> None:
        _check_pose("Clothoid.start", self.start)
        object.__setattr__(self, "kappa0", _check_finite("Clothoid.kappa0", self.kappa0))
        object.__setattr__(self, "sharpness", _check_finite("Clothoid.sharpness", self.sharpness))
        length = _check_finite("Clothoid.length", self.length)
        if length < 0.0:
            raise ValueError(f"Clothoid.length must be finite and >= 0, got {self.length!r}")
        object.__setattr__(self, "length", length)
        # Not a field: derived, so equality and serialisation ignore it.
        rate = _phase_rate(self.kappa0, self.sharpness, length)
        object.__setattr__(self, "_rate", rate)
        object.__setattr__(self, "_gauss", _gauss_serves(self.kappa0, self.sharpness, length, rate))

    @property
    def kappa1(self) -> float:
        """Curvature at the end, ``kappa0 + sharpness * length``."""
        return self.kappa0 + self.sharpness * self.length

    @property
    def deflection(self) -> float:
        """Signed heading change over the segment."""
        return self.length * (self.kappa0 + 0.5 * self.sharpness * self.length)

    @cached_property
    def end(self) -> Pose:
        p = self.poses([self.length])[0]
        return Pose(float(p[0]), float(p[1]), float(p[2]))

    def headings(self, s: ArrayLike) -> np.ndarray:
        """Unwrapped headings ``theta0 + kappa0 s + sharpness s^2 / 2``, shape ``(N,)``."""
        s = as_arc_lengths(s, self.length)
        return self.start.heading + s * (self.kappa0 + 0.5 * self.sharpness * s)

    def poses(self, s: ArrayLike) -> np.ndarray:
        s = _arc_lengths(s, self.length)
        if self._gauss:
            return _gauss_poses(s, self._table, _ONE)
        start = self.start
        if self._rate <= GAUSS_RATE_LIMIT:
            # Nearly closing: only the points in the closing band leave the rule (the rest
            # keep its bits, which do not depend on the other points requested).
            band = _closing(self.sharpness * s * s, self.kappa0 * s)
            if not band.all():
                out = np.empty((s.size, 3))
                out[~band] = _gauss_poses(s[~band], self._table, _ONE)
                if band.any():
                    out[band] = _clothoid_poses(
                        s[band], start.x, start.y, start.heading, self.kappa0, self.sharpness
                    )
                return out
        return _clothoid_poses(s, start.x, start.y, start.heading, self.kappa0, self.sharpness)

    @cached_property
    def _table(self) -> _GaussTable:
        # _GaussTable.of for one element, without its stacking (a clothoid's end is one).
        st = self.start
        return _GaussTable(
            (self.kappa0 * _TAU)[None],
            (self.sharpness * _HALF_TAU_SQ)[None],
            np.array([st.heading - _QUARTER_TURN[0], st.heading - _QUARTER_TURN[1]]).reshape(
                2, 1, 1
            ),
            np.array([[st.x], [st.y]]),
        )

    def curvature(self, s: ArrayLike) -> np.ndarray:
        s = _arc_lengths(s, self.length)
        return self.kappa0 + self.sharpness * s

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": "clothoid",
            "start": self.start.to_list(),
            "kappa0": self.kappa0,
            "sharpness": self.sharpness,
            "length": self.length,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Clothoid:
        return cls(
            Pose.from_list(d["start"]),
            float(d["kappa0"]),
            float(d["sharpness"]),
            float(d["length"]),
        )


register_segment("clothoid", Clothoid.from_dict)


# --------------------------------------------------------------------------------------
# G1 Hermite interpolation
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class G1Fit:
    """Result of :func:`fit_g1`: the clothoid and how Newton got there.

    Attributes
    ----------
    clothoid : Clothoid
    A : float
        The root of ``g`` (half the normalised sharpness, ``sharpness * L^2 / 2``).
    iterations : int
        Newton steps taken from the guess (0 when the guess is already a root).
    residual : float
        ``|g(A)|`` at the returned ``A`` (end offset from the chord / chord length).
    """

    clothoid: Clothoid
    A: float
    iterations: int
    residual: float


def _guess(phi0: float, phi1: float) -> float:
    x, y = phi0 / math.pi, phi1 / math.pi
    return (phi0 + phi1) * (_GUESS_C1 + _GUESS_C2 * x * y + _GUESS_C3 * (x * x + y * y))


def _wrap(a: float) -> float:
    """``a`` wrapped to ``(-pi, pi]`` in scalar :mod:`math`."""
    w = math.pi - math.fmod(math.pi - a, _TWO_PI)
    if w > math.pi:
        w -= _TWO_PI
    elif w <= -math.pi:
        w += _TWO_PI
    return w


def fit_g1(start: Pose, end: Pose) -> G1Fit:
    """G1 Hermite clothoid from ``start`` to ``end`` with Newton's iteration count.

    The clothoid is the one whose normalised headings relative to the chord are wrapped to
    ``(-pi, pi]`` (Bertolazzi & Frego's unique solution).  Raises ``ValueError`` when the two
    positions coincide (no chord) or, should Newton fail, naming both poses.

    Accuracy: the clothoid's end is ``end`` to ``1e-12`` of the chord ``r`` plus the rounding
    of its parameters to doubles.  That rounding is below ``1e-15 r`` unless the clothoid
    nearly closes into a circle (normalised headings within ``gap`` of ``pi`` and ``-pi``:
    ``L ~ 2 pi r / gap``): rounding ``kappa0`` turns its deflection by up to ``2 pi eps / 2``,
    which moves the end by the radius ``L / 2 pi`` times that along its tangent, ``eps L / 2``
    (``1.6e-9`` for ``r = 1`` and ``gap = 1.2e-7``, ``0.27`` for ``gap = 1e-15``).  A unit step of
    ``kappa0`` or ``length`` moves it as far, so no clothoid of doubles does much better.
    """
    _check_pose("start", start)
    _check_pose("end", end)
    dx, dy = end.x - start.x, end.y - start.y
    r = math.hypot(dx, dy)
    scale = max(1.0, math.hypot(start.x, start.y), math.hypot(end.x, end.y))
    if r <= COINCIDENT_TOLERANCE * scale:
        raise ValueError(
            f"g1_hermite needs distinct start and end positions, got start {start} and end "
            f"{end} (distance {r!r})"
        )
    phi = math.atan2(dy, dx)
    phi0 = _wrap(start.heading - phi)
    phi1 = _wrap(end.heading - phi)
    delta = phi1 - phi0
    a = _guess(phi0, phi1)
    iterations = 0
    step = math.inf
    while True:
        z0, z1, z2 = _fresnel_moments_scalar(2.0 * a, delta - a, phi0)
        g = z0.imag
        small_residual = abs(g) <= NEWTON_TOLERANCE * abs(z0.real)
        if small_residual or abs(step) <= NEWTON_STEP_TOLERANCE * max(1.0, abs(a)):
            break
        if iterations >= NEWTON_MAX_ITERATIONS:
            raise ValueError(
                f"g1_hermite: Newton did not converge from {start} to {end} in "
                f"{NEWTON_MAX_ITERATIONS} steps (residual {g!r})"
            )
        slope = z2.real - z1.real
        if slope == 0.0:
            raise ValueError(
                f"g1_hermite: Newton met a stationary point from {start} to {end} (A = {a!r})"
            )
        step = g / slope
        a -= step
        iterations += 1
    x0 = z0.real
    if not x0 > 0.0:
        raise ValueError(f"g1_hermite: no forward clothoid from {start} to {end} (X0 = {x0!r})")
    length = r / x0
    clothoid = Clothoid(start, (delta - a) / length, 2.0 * a / (length * length), length)
    return G1Fit(clothoid, a, iterations, abs(g))


def g1_hermite(start: Pose, end: Pose) -> Clothoid:
    """The G1 Hermite clothoid from ``start`` to ``end`` (see :func:`fit_g1`)."""
    return fit_g1(start, end).clothoid


# --------------------------------------------------------------------------------------
# Continuous-curvature turns and paths
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ElementaryTurn:
    """Two symmetric clothoids of ``sharpness`` and ``half_length`` each (a small CC turn).

    ``feasible`` is false when no such pair ends on the outer circle within the sharpness
    bound (then ``sharpness`` and ``half_length`` are ``inf``).
    """

    sharpness: float
    half_length: float
    feasible: bool


def _elementary_arrays(
    deflection: np.ndarray,
    center_x: ArrayLike,
    center_y: ArrayLike,
    sharpness_max: float,
    bound: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Elementary paths of deflections ``> 0``, broadcast against the centre coordinates.

    Two symmetric clothoids of sharpness ``sigma`` and length ``l = sqrt(delta / sigma)``
    each meet at ``l (X_0 + i Y_0)(delta, 0, 0)``; the symmetry axis (normal to the mid
    heading ``delta / 2`` there) contains ``Omega`` iff ``l q = Omega . u`` with
    ``u = e^{i delta / 2}`` and ``q = X_0(delta, 0, -delta / 2)``.  In the standard Fresnel
    integrals at ``t = sqrt(delta / pi)``, ``q = (C(t) cos(delta / 2) + S(t) sin(delta / 2))
    / t`` (``C(t) / t -> 1``: no cancellation for tiny deflections).  Solved for ``l``
    rather than ``sigma`` so that tiny deflections neither underflow nor divide 0 by 0.

    Returns
    -------
    sharpness, half_length : ndarray of float
        Meaningful only where ``feasible`` (a zero deflection, which is no elementary path,
        gives NaN).
    feasible : ndarray of bool
        ``l > 0`` and ``sigma <= bound`` (default ``sharpness_max`` to
        :data:`LIMIT_TOLERANCE`).
    """
    if bound is None:
        bound = sharpness_max * (1.0 + LIMIT_TOLERANCE)
    half = 0.5 * deflection
    t = np.sqrt(deflection) * _INV_SQRT_PI
    fs, fc = fresnel(t)
    c, s = np.cos(half), np.sin(half)
    with np.errstate(divide="ignore", invalid="ignore"):
        half_length = (center_x * c + center_y * s) * t / (fc * c + fs * s)
        sigma = deflection / (half_length * half_length)
    feasible = (half_length > 0.0) & (sigma <= bound)
    return sigma, half_length, feasible


@dataclass(frozen=True)
class CCTurnGeometry:
    """Geometry of the CC turns for a curvature bound and a sharpness bound.

    Lengths are in the frame of a *left* turn starting at the origin with heading 0
    (mirror ``y`` for a right turn).

    Attributes
    ----------
    kappa_max, sharpness_max : float
        The turn's peak curvature (its arc's) and its clothoids' sharpness.
    clothoid_length : float
        ``kappa_max / sharpness_max``, length of each full clothoid.
    center_x, center_y : float
        The arc's centre ``Omega`` (``center_y > 0``): ``x_Omega``, ``y_Omega``.
    outer_radius : float
        ``R = |Omega|``, radius of the circle on which every turn starts and ends.
    mu : float
        Angle between a turn's start (end) heading and the outer circle's tangent.
    """

    kappa_max: float
    sharpness_max: float
    clothoid_length: float
    center_x: float
    center_y: float
    outer_radius: float
    mu: float

    @classmethod
    def from_limits(cls, kappa_max: float, sharpness_max: float) -> CCTurnGeometry:
        kappa = _check_positive("kappa_max", kappa_max)
        sigma = _check_positive("sharpness_max", sharpness_max)
        return _TurnFamily.from_peaks(np.array([kappa]), sigma).geometry(0)

    @property
    def inner_radius(self) -> float:
        """``1 / kappa_max``, radius of the arc."""
        return 1.0 / self.kappa_max

    @property
    def min_deflection(self) -> float:
        """``kappa_max^2 / sharpness_max``: smallest deflection with full clothoids."""
        return self.kappa_max * self.clothoid_length

    def elementary(self, deflection: float) -> ElementaryTurn:
        """The elementary path of a deflection in ``(0, min_deflection)``.

        See :func:`_elementary_arrays`; it exists iff ``deflection`` is below
        :data:`ELEMENTARY_DEFLECTION_LIMIT`.
        """
        sigma, half, ok = _elementary_arrays(
            np.array([float(deflection)]), self.center_x, self.center_y, self.sharpness_max
        )
        if not ok[0]:
            return ElementaryTurn(math.inf, math.inf, False)
        return ElementaryTurn(float(sigma[0]), float(half[0]), True)

    def turn_length(self, deflection: float) -> float:
        """Length of the CC turn of ``deflection >= 0``; ``inf`` if it has no CC turn."""
        return float(self._family.turns(np.array([[float(deflection)]]))[0][0, 0])

    @cached_property
    def _family(self) -> _TurnFamily:
        # Derived from the (frozen) fields, so computed once per geometry, and memoised by
        # value across geometries (the heuristics build equal ones per call).  A zero field
        # is left out of the memo: 0.0 == -0.0 would share a family between the two.
        values = (
            self.kappa_max,
            self.sharpness_max,
            self.clothoid_length,
            self.center_x,
            self.center_y,
            self.outer_radius,
            self.mu,
        )
        if 0.0 in values:
            return _TurnFamily.of(self)
        return _family_of_values(values)

    @cached_property
    def _one(self) -> _OneTurn:
        # The scalar word table's constants, likewise once per geometry.
        return _OneTurn.of(self)

    @cached_property
    def _turn_phases(self) -> np.ndarray:
        """``(4, n + 1)`` Gauss phases less the start heading of a full turn's clothoids
        (:func:`_clothoid_end`'s ``length (kappa0 tau + length sharpness tau^2 / 2)``): the
        first and second clothoid of a left turn, then of a right turn."""
        sigma, lc = self.sharpness_max, self.clothoid_length
        rows = []
        for sign in (1.0, -1.0):
            for k0, sharp in ((0.0, sign * sigma), (0.0 + sign * sigma * lc, -sign * sigma)):
                rows.append(lc * (k0 * _TAU + lc * (sharp * _HALF_TAU_SQ)))
        return _constant(rows)

    def turn_elements(
        self,
        start: Pose,
        deflection: float,
        direction: int,
        elementary: ElementaryTurn | None = None,
    ) -> list[Clothoid | Arc | Line]:
        """Elements of the CC turn of ``deflection >= 0`` (``direction`` +1 left, -1 right).

        ``elementary`` is the turn's elementary path when the caller has it already (a
        word's table): it is used as given, so that the choice of a word and its
        construction cannot disagree in the last bit.
        """
        d = float(direction)
        if deflection == 0.0:
            return [Line(start, 2.0 * self.center_x)]
        dmin = self.min_deflection
        if deflection >= dmin:
            sigma, lc, kappa = self.sharpness_max, self.clothoid_length, self.kappa_max
            first = Clothoid(start, 0.0, d * sigma, lc)
            out: list[Clothoid | Arc | Line] = [first]
            q = first.end
            arc_length = (deflection - dmin) / kappa
            if arc_length > 0.0:
                arc = Arc(q, d * kappa, arc_length)
                out.append(arc)
                q = arc.end
            out.append(Clothoid(q, first.kappa1, -d * sigma, lc))
            return out
        e = self.elementary(deflection) if elementary is None else elementary
        if not e.feasible:
            raise ValueError(
                f"no CC turn of deflection {deflection!r} for peak curvature "
                f"{self.kappa_max!r} and sharpness {self.sharpness_max!r}: a turn below the "
                f"full-clothoid deflection {self.min_deflection!r} is an elementary path, and "
                f"those exist only below {ELEMENTARY_DEFLECTION_LIMIT!r} rad"
            )
        first = Clothoid(start, 0.0, d * e.sharpness, e.half_length)
        return [first, Clothoid(first.end, first.kappa1, -d * e.sharpness, e.half_length)]

    def start_center(self, pose: Pose, direction: int) -> tuple[float, float]:
        """Centre ``Omega`` of a turn of ``direction`` starting at ``pose``."""
        return self._offset(pose, self.center_x, direction * self.center_y)

    def end_center(self, pose: Pose, direction: int) -> tuple[float, float]:
        """Centre ``Omega`` of a turn of ``direction`` ending at ``pose``."""
        return self._offset(pose, -self.center_x, direction * self.center_y)

    @staticmethod
    def _offset(pose: Pose, fx: float, fy: float) -> tuple[float, float]:
        c, s = math.cos(pose.heading), math.sin(pose.heading)
        return pose.x + c * fx - s * fy, pose.y + s * fx + c * fy


@dataclass(frozen=True)
class _TurnFamily:
    """The CC turn geometries of ``K`` peak curvatures under one sharpness (arrays ``(K,)``).

    The fields are those of :class:`CCTurnGeometry`, one entry per peak curvature, so that
    every word is evaluated for all peaks at once.  The derived arrays (not fields) are the
    word table's per-peak constants, computed once per family.
    """

    kappa: np.ndarray
    sharpness: float
    clothoid_length: np.ndarray
    center_x: np.ndarray
    center_y: np.ndarray
    outer_radius: np.ndarray
    mu: np.ndarray

    def __post_init__(self) -> None:
        cx, cy, radius = self.center_x, self.center_y, self.outer_radius
        scale = np.maximum(1.0, radius)
        two_r = 2.0 * radius
        derived = {
            "min_deflection": self.kappa * self.clothoid_length,
            "two_lc": 2.0 * self.clothoid_length,
            "two_cx": 2.0 * cx,
            # Centre offsets of left (row 0) and right (row 1) turns, normal to the heading.
            "side_cy": _LEFT_RIGHT * cy,
            "scale": scale,
            "degenerate_reach": DEGENERATE_TOLERANCE * scale,
            "tangent_floor": -FEASIBILITY_TOLERANCE * scale * scale,
            "straight_floor": -FEASIBILITY_TOLERANCE * scale,
            "two_r_sq": two_r * two_r,
            "ccc_reach": 2.0 * two_r * (1.0 + FEASIBILITY_TOLERANCE),
            "half_angle": (0.5 * math.pi - self.mu) * _CCC_D,
            "sharpness_bound": self.sharpness * (1.0 + LIMIT_TOLERANCE),
        }
        for name, value in derived.items():
            object.__setattr__(self, name, value)
        # Families are shared (memoised, cached on geometries): nothing may change them.
        for value in (*derived.values(), *(getattr(self, name) for name in _FAMILY_FIELDS)):
            if isinstance(value, np.ndarray):
                value.setflags(write=False)

    @classmethod
    def from_peaks(cls, kappa: np.ndarray, sharpness: float) -> _TurnFamily:
        lc = kappa / sharpness
        # The first clothoid from the origin ends at sqrt(pi / sigma) (C(z), S(z)) with
        # z = lc sqrt(sigma / pi); the arc's centre is 1/kappa to the left of that end,
        # whose heading is the clothoid's deflection kappa^2 / (2 sigma).
        scale = math.sqrt(math.pi / sharpness)
        fs, fc = fresnel(lc / scale)
        h = 0.5 * kappa * lc
        cx = scale * fc - np.sin(h) / kappa
        cy = scale * fs + np.cos(h) / kappa
        return cls(kappa, sharpness, lc, cx, cy, np.hypot(cx, cy), np.arctan2(cx, cy))

    @classmethod
    def of(cls, geo: CCTurnGeometry) -> _TurnFamily:
        """The one-member family of ``geo`` (which may have been built by hand)."""
        return cls(
            np.array([float(geo.kappa_max)]),
            float(geo.sharpness_max),
            np.array([float(geo.clothoid_length)]),
            np.array([float(geo.center_x)]),
            np.array([float(geo.center_y)]),
            np.array([float(geo.outer_radius)]),
            np.array([float(geo.mu)]),
        )

    @cached_property
    def _scan(self) -> _PeakScan:
        # cc_path's constants, only for the families it uses (not the per-pair families of
        # the batched tables).
        return _PeakScan.of(self)

    @cached_property
    def _geometries(self) -> tuple[CCTurnGeometry, ...]:
        # Shared, so that each peak's geometry keeps its caches (_turn_phases) across calls.
        return tuple(self.geometry(j) for j in range(self.kappa.size))

    def geometry(self, j: int) -> CCTurnGeometry:
        return CCTurnGeometry(
            float(self.kappa[j]),
            self.sharpness,
            float(self.clothoid_length[j]),
            float(self.center_x[j]),
            float(self.center_y[j]),
            float(self.outer_radius[j]),
            float(self.mu[j]),
        )

    def turns(self, deflection: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """CC turns of ``deflection >= 0``, shape ``(..., K)`` (peak ``k`` on the last axis).

        Returns
        -------
        length : ndarray, same shape
            The turn's length; ``inf`` where it has no CC turn.
        sharpness, half_length : ndarray, same shape
            The elementary path's (``inf`` where the turn is a full turn or a straight).
        """
        dmin = self.min_deflection
        full = deflection >= dmin
        sigma, half, feasible = _elementary_arrays(
            deflection, self.center_x, self.center_y, self.sharpness, self.sharpness_bound
        )
        elementary = feasible & ~full
        sigma = np.where(elementary, sigma, np.inf)
        half = np.where(elementary, half, np.inf)
        length = np.where(full, self.two_lc + (deflection - dmin) / self.kappa, 2.0 * half)
        length = np.where(deflection == 0.0, self.two_cx, length)
        return length, sigma, half


#: The fields of :class:`_TurnFamily` (``dataclasses.fields`` costs more than a family's
#: arithmetic on a few pairs).
_FAMILY_FIELDS = tuple(f.name for f in fields(_TurnFamily))


@dataclass(frozen=True)
class CCPath:
    """A continuous-curvature path: clothoids, arcs and lines, curvature 0 at both ends.

    Parameters
    ----------
    elements : tuple of Clothoid, Arc or Line
        Consecutive pieces (each ends where the next starts, with the same curvature).
    word : str
        The turn/straight word (``"LSR"``, ``"RLR"``, ``"S"``, ``"L"``, ...).
    kappa_max, sharpness_max : float
        The bounds the path was built for, checked on every element.
    """

    elements: tuple[Clothoid | Arc | Line, ...]
    word: str
    kappa_max: float
    sharpness_max: float
    _chain: Chain = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        kappa = _check_positive("CCPath.kappa_max", self.kappa_max)
        sigma = _check_positive("CCPath.sharpness_max", self.sharpness_max)
        object.__setattr__(self, "kappa_max", kappa)
        object.__setattr__(self, "sharpness_max", sigma)
        if not (isinstance(self.word, str) and self.word and set(self.word) <= set("LRS")):
            raise ValueError(
                f"CCPath.word must be a non-empty word over L, R, S, got {self.word!r}"
            )
        elements = tuple(self.elements)
        if not elements:
            raise ValueError("CCPath.elements must hold at least one element, got none")
        ends: list[tuple[float, float]] = []
        for i, e in enumerate(elements):
            if isinstance(e, Clothoid):
                k0, k1 = e.kappa0, e.kappa1
                if abs(e.sharpness) > sigma * (1.0 + LIMIT_TOLERANCE):
                    raise ValueError(
                        f"CCPath.elements[{i}] has sharpness {e.sharpness!r}, beyond "
                        f"sharpness_max {sigma!r}"
                    )
            elif isinstance(e, Arc):
                k0 = k1 = e.curvature_value
            elif isinstance(e, Line):
                k0 = k1 = 0.0
            else:
                raise ValueError(
                    f"CCPath.elements[{i}] must be a Clothoid, Arc or Line, got {type(e).__name__}"
                )
            if max(abs(k0), abs(k1)) > kappa * (1.0 + LIMIT_TOLERANCE):
                raise ValueError(
                    f"CCPath.elements[{i}] reaches curvature {max(abs(k0), abs(k1))!r}, beyond "
                    f"kappa_max {kappa!r}"
                )
            ends.append((k0, k1))
        if abs(ends[0][0]) > CURVATURE_JOINT_TOLERANCE or abs(ends[-1][1]) > (
            CURVATURE_JOINT_TOLERANCE
        ):
            raise ValueError(
                f"CCPath must start and end with zero curvature, got {ends[0][0]!r} and "
                f"{ends[-1][1]!r}"
            )
        for i in range(len(ends) - 1):
            gap = abs(ends[i][1] - ends[i + 1][0])
            if gap > CURVATURE_JOINT_TOLERANCE:
                raise ValueError(
                    f"CCPath.elements[{i}] ends with curvature {ends[i][1]!r} but "
                    f"elements[{i + 1}] starts with {ends[i + 1][0]!r}"
                )
        object.__setattr__(self, "elements", elements)
        object.__setattr__(self, "_chain", Chain(elements))

    @classmethod
    def _trusted(
        cls,
        elements: tuple[Clothoid | Arc | Line, ...],
        word: str,
        kappa_max: float,
        sharpness_max: float,
    ) -> CCPath:
        """A path built by :func:`_build` (its invariants hold by construction), without
        re-checking them."""
        chain = object.__new__(Chain)
        # np.cumsum's sequential sums, in Python (a numpy call costs more than the sums).
        offsets = [0.0]
        for i, e in enumerate(elements):
            offsets.append(float(e.length) if i == 0 else offsets[-1] + float(e.length))
        chain.__dict__.update(segments=elements, offsets=np.array(offsets))
        return _new(
            cls,
            elements=elements,
            word=word,
            kappa_max=kappa_max,
            sharpness_max=sharpness_max,
            _chain=chain,
        )

    @property
    def length(self) -> float:
        return self._chain.length

    @property
    def start(self) -> Pose:
        return self.elements[0].start

    @property
    def end(self) -> Pose:
        return self.elements[-1].end

    def poses(self, s: ArrayLike) -> np.ndarray:
        lay = self._layout
        idx, local = lay.locate(_arc_lengths(s, self.length))
        if local.size > _SMALL_REQUEST and lay.any_line:
            # Samples on lines: every Gauss node has the line's heading, so the rule's sums
            # are the element's constants (the same bits as evaluating them per point).
            line = lay.lines[idx]
            if line.any():
                out = np.empty((local.size, 3))
                li = idx[line]
                pos = lay.line_sums[:, li] * local[line]
                pos += lay.table.origin[:, li]
                out[line, :2] = pos.T
                out[line, 2] = lay.line_headings[li]
                rest = ~line
                if rest.any():
                    out[rest] = self._curved_poses(local[rest], idx[rest])
                return out
        return self._curved_poses(local, idx)

    def _curved_poses(self, local: np.ndarray, idx: np.ndarray) -> np.ndarray:
        lay = self._layout
        if lay.gauss_all:
            return _gauss_poses(local, lay.table, idx)
        out = np.empty((local.size, 3))
        quick = lay.gauss_ok[idx]
        if quick.any():
            out[quick] = _gauss_poses(local[quick], lay.table, idx[quick])
        for i in np.unique(idx[~quick]):
            mask = idx == i
            out[mask] = self.elements[i].poses(local[mask])
        return out

    def curvature(self, s: ArrayLike) -> np.ndarray:
        lay = self._layout
        idx, local = lay.locate(_arc_lengths(s, self.length))
        return lay.kappa0[idx] + lay.sharpness[idx] * local

    @cached_property
    def _layout(self) -> _Layout:
        return _Layout.of(self.elements, self._chain.offsets)

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": "cc_path",
            "word": self.word,
            "kappa_max": self.kappa_max,
            "sharpness_max": self.sharpness_max,
            "elements": [e.to_dict() for e in self.elements],
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CCPath:
        kinds = {"clothoid": Clothoid.from_dict, "arc": Arc.from_dict, "line": Line.from_dict}
        elements = []
        for i, e in enumerate(d["elements"]):
            kind = e.get("type")
            if kind not in kinds:
                raise ValueError(
                    f"cc_path elements[{i}].type must be one of {sorted(kinds)}, got {kind!r}"
                )
            elements.append(kinds[kind](e))
        return cls(tuple(elements), d["word"], float(d["kappa_max"]), float(d["sharpness_max"]))


register_segment("cc_path", CCPath.from_dict)


@dataclass(frozen=True)
class _Layout:
    """A CC path's elements as arrays, so that poses at many arc lengths are one evaluation.

    Lines and arcs are clothoids of zero sharpness (and zero curvature), evaluated by the
    same Gauss rule; elements whose phase rate exceeds it (an arc of more than
    :data:`GAUSS_RATE_LIMIT` radians, a long tight clothoid) are left to their own
    ``poses`` (``gauss_ok`` false).
    """

    offsets: np.ndarray  # (M + 1,) start of each element along the path
    lengths: np.ndarray  # (M,) what a local arc length is clipped to
    owners: np.ndarray  # elements that own arc length (positive length)
    owner_offsets: np.ndarray
    kappa0: np.ndarray  # (M,)
    sharpness: np.ndarray  # (M,)
    gauss_ok: np.ndarray  # (M,) bool
    gauss_all: bool
    table: _GaussTable
    lines: np.ndarray  # (M,) bool: the element is a line (zero curvature and sharpness)
    any_line: bool
    line_sums: np.ndarray  # (2, M): the Gauss rule's cosine and sine sums on each line
    line_headings: np.ndarray  # (M,): each line's wrapped heading

    @classmethod
    def of(cls, elements: tuple[Clothoid | Arc | Line, ...], offsets: np.ndarray) -> _Layout:
        params, rates = [], []
        for e in elements:
            st = e.start
            if isinstance(e, Clothoid):
                params.append((st.x, st.y, st.heading, e.kappa0, e.sharpness))
                # The element's own choice (its closing band too), so that the path's
                # poses are its elements' poses bit for bit.
                rates.append(e._rate if e._gauss else math.inf)
            elif isinstance(e, Arc):
                params.append((st.x, st.y, st.heading, e.curvature_value, 0.0))
                rates.append(abs(e.curvature_value) * e.length)
            else:
                params.append((st.x, st.y, st.heading, 0.0, 0.0))
                rates.append(0.0)
        # Chain.locate clips to the offsets' differences, then each element to its length.
        lengths = np.minimum(np.diff(offsets), [e.length for e in elements])
        # Chain.locate's rule: a point on a joint belongs to the next element with length.
        owners = np.flatnonzero(np.diff(offsets) > 0.0)
        if owners.size == 0:
            owners = np.array([0])
        ok = np.array(rates) <= GAUSS_RATE_LIMIT
        arr = np.array(params)
        table = _GaussTable.of(params)
        lines = (arr[:, 3] == 0.0) & (arr[:, 4] == 0.0)
        # _gauss_poses' phases on a line: theta0 + s (0 + s 0) = theta0 at every node.
        phase = table.shift + np.zeros_like(table.along)
        heading = np.subtract(math.pi, phase[0, :, -1])
        return cls(
            offsets,
            lengths,
            owners,
            offsets[owners],
            arr[:, 3].copy(),
            arr[:, 4].copy(),
            ok,
            bool(ok.all()),
            table,
            lines,
            bool(lines.any()),
            np.dot(np.cos(phase), _WEIGHTS),
            math.pi - np.mod(heading, _TWO_PI),
        )

    def locate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Element index and local arc length of each ``s`` in ``[0, length]``
        (:meth:`planner.curves.path.Chain.locate`)."""
        k = np.searchsorted(self.owner_offsets, s, side="right") - 1
        idx = self.owners[np.maximum(k, 0)]
        local = s - self.offsets[idx]
        np.clip(local, 0.0, self.lengths[idx], out=local)
        return idx, local


def _merge(pieces: list[Clothoid | Arc | Line]) -> tuple[Clothoid | Arc | Line, ...]:
    """Drop zero-length pieces and fuse consecutive lines (a zero-deflection turn)."""
    out: list[Clothoid | Arc | Line] = []
    for p in pieces:
        if p.length == 0.0:
            continue
        if out and isinstance(p, Line) and isinstance(out[-1], Line):
            out[-1] = Line(out[-1].start, out[-1].length + p.length)
        else:
            out.append(p)
    return tuple(out) if out else (Line(pieces[0].start, 0.0),)


@dataclass(frozen=True)
class _Plan:
    """A candidate word: turn deflections and the straight between them (CSC only).

    ``elementary`` holds each turn's elementary path (``None`` for a full turn or a
    straight); ``peak`` indexes the peak curvature of the family it was found in.
    """

    word: str
    deflections: tuple[float, ...]
    straight: float
    length: float
    elementary: tuple[ElementaryTurn | None, ...] = ()
    peak: int = 0


def _turn_sign(letter: str) -> int:
    return 1 if letter == "L" else -1


def _constant(values: Any) -> np.ndarray:
    """A read-only array (module constants must not be mutable state)."""
    arr = np.array(values)
    arr.setflags(write=False)
    return arr


def _deflections(angle: np.ndarray) -> np.ndarray:
    """``angle`` taken in ``[0, 2 pi)``, a rounded full turn read as zero."""
    d = np.mod(angle, _TWO_PI)
    return np.where(d > _TWO_PI - ANGLE_TOLERANCE, 0.0, d)


#: Sides of the CCC words' middle centre; turn signs of RLR and LRL; left / right.
_SIDES = _constant([[[1.0]], [[-1.0]]])
_CCC_D = _constant([[-1.0], [1.0]])
_LEFT_RIGHT = _constant([[1.0], [-1.0]])
#: Turn rows of :func:`_word_table`'s ``(22, K)`` turn arrays: 0, 1 the turns of L and R;
#: 2-5 and 6-9 the first and second turns of LSL, LSR, RSL, RSR; then the three turns of
#: RLR and LRL on either side of their centres' line, ``10 + 4 t + 2 side + (0 RLR, 1 LRL)``.
_TURN_ROWS = 22
_CCC_FIRST_ROW = 10
#: Sign of each turn row: a right turn's deflection is the negated heading change; the CCC
#: middle turn runs against the word's outer turns.
_ROW_SIGNS = _constant(
    [[1.0], [-1.0], [1.0], [1.0], [-1.0], [-1.0], [1.0], [-1.0], [1.0], [-1.0]]
    + [[-1.0], [1.0]] * 2
    + [[1.0], [-1.0]] * 2
    + [[-1.0], [1.0]] * 2
)
#: ``d2 - d1`` of the CSC words LSL, LSR, RSL, RSR (the tangent's offset in units of y_Omega).
_CSC_OFFSET = _constant([[0.0], [-2.0], [2.0], [0.0]])
#: Turns ``(-uy, ux)``: the normal of a unit vector ``(ux, uy)`` from its reversed copy.
_NORMAL_SIGNS = _constant([[[-1.0]], [[1.0]]])


def _turn_rows(w: int, far_side: Any) -> tuple[int, ...]:
    """The rows of the word table holding word ``w``'s turns, in order (none for the
    straight word; CCC words by ``far_side``, whether RLR (0) and LRL (1) take their
    middle centre on the second side)."""
    if w == 0:
        return ()
    if w < 3:
        return (w - 1,)
    if w < 7:
        return (w - 1, w + 3)
    j = w - 7
    first = _CCC_FIRST_ROW + j + 2 * int(far_side[j])
    return (first, first + 4, first + 8)


@dataclass(frozen=True)
class _WordTable:
    """Every word of :data:`WORDS` for every peak of a :class:`_TurnFamily`.

    Attributes
    ----------
    lengths : ndarray, shape (W, K)
        ``inf`` where the word does not exist for the peak.
    deflections, sharpness, half_length : ndarray, shape (22, K)
        Per turn row (see :data:`_TURN_ROWS`); the elementary paths' parameters.
    straights : ndarray, shape (W, K)
    far_side : ndarray of bool, shape (2, K)
        Whether RLR (row 0) and LRL (row 1) take their middle centre on the second side.
    """

    lengths: np.ndarray
    deflections: np.ndarray
    sharpness: np.ndarray
    half_length: np.ndarray
    straights: np.ndarray
    far_side: np.ndarray

    def rows(self, w: int, k: int) -> tuple[int, ...]:
        """The turn rows of word ``w`` at peak ``k``, in order."""
        return _turn_rows(w, self.far_side[:, k] if w >= 7 else None)

    def plan(self, w: int, k: int) -> _Plan:
        rows = self.rows(w, k)
        elementary = tuple(
            None
            if math.isinf(self.half_length[r, k])
            else ElementaryTurn(float(self.sharpness[r, k]), float(self.half_length[r, k]), True)
            for r in rows
        )
        return _Plan(
            WORDS[w],
            tuple(float(self.deflections[r, k]) for r in rows),
            float(self.straights[w, k]),
            float(self.lengths[w, k]),
            elementary,
            k,
        )

    def best(self) -> _Plan | None:
        """The shortest word; ties (to :data:`TIE_TOLERANCE`) go to the earlier word, then
        to the earlier peak."""
        shortest = float(self.lengths.min())
        if not math.isfinite(shortest):
            return None
        ties = self.lengths <= shortest * (1.0 + TIE_TOLERANCE)
        flat = int(np.argmax(ties))  # row-major: word order, then peak order
        return self.plan(*divmod(flat, self.lengths.shape[1]))


def _word_table(start: Pose, end: Pose, fam: _TurnFamily) -> _WordTable:
    """Lengths and deflections of every word from ``start`` to ``end`` for every peak.

    All words and peaks are evaluated together (arrays ``(rows, K)``); the formulas are
    those of the Dubins words on the centres ``Omega`` of the turns.  :func:`_word_rows` is
    the same arithmetic over many pose pairs: a change here must be made there too (the
    batch tests compare the two bit for bit).
    """
    n_peaks = fam.kappa.size
    cx, cy = fam.center_x, fam.center_y
    th0, th1 = start.heading, end.heading
    c0, s0 = math.cos(th0), math.sin(th0)
    c1, s1 = math.cos(th1), math.sin(th1)
    # Centres of left (axis 1: 0) and right (1) turns leaving the start (a) / entering the
    # end (b): a = p0 + R(th0) (cx, +-cy), b = p1 + R(th1) (-cx, +-cy).
    frame = np.array(
        [[start.x, start.y, end.x, end.y], [c0, s0, -c1, -s1], [-s0, c0, -s1, c1]]
    ).reshape(3, 4, 1, 1)
    centres = frame[0] + frame[1] * cx + frame[2] * fam.side_cy
    a, b = centres[:2], centres[2:]  # (x / y, side, K)
    # CSC: a common tangent of the circles of radius y_Omega about the two centres,
    # c2 - c1 = l t + (d2 - d1) y_Omega n(t); the straight is l - 2 x_Omega.  Words on
    # axis 1: LSL, LSR, RSL, RSR (first side major).
    v = (b[:, None] - a[:, :, None]).reshape(2, 4, n_peaks)
    dist = np.hypot(v[0], v[1])
    k = _CSC_OFFSET * cy
    sq = dist * dist - k * k
    tangent = np.sqrt(np.maximum(sq, 0.0))
    straight = tangent - fam.two_cx
    heading = np.arctan2(v[1], v[0]) - np.arctan2(k, tangent)
    # CCC: the middle centre is 2R from both end centres (either side of their line); the
    # joint of turns (d, -d) is the centres' midpoint, its heading turned by d (pi/2 - mu)
    # from the direction c_i -> c_{i+1}.  RLR joins the right centres (LSL's and RSR's
    # vectors are those of LRL and RLR); axis 0 of the middle centre: side (+1, -1).
    vc, dc = v[:, 3::-3], dist[3::-3]
    h = np.sqrt(np.maximum(fam.two_r_sq - 0.25 * dc * dc, 0.0))
    if dc.all():
        unit = vc / dc
    else:
        # Coincident end centres: every middle centre on the circle of radius 2R works;
        # take the one along the start heading's normal.
        apart = dc > 0.0
        safe = np.where(apart, dc, 1.0)
        unit = np.stack([np.where(apart, vc[0] / safe, c0), np.where(apart, vc[1] / safe, s0)])
    a3, b3 = a[:, ::-1, None], b[:, ::-1, None]  # (x / y, word, 1, K)
    mid = (a3[:, :, 0] + 0.5 * vc)[:, None] + (_SIDES * h) * (unit[::-1] * _NORMAL_SIGNS)[:, None]
    rel = mid - a3.transpose(0, 2, 1, 3)
    h1 = np.arctan2(rel[1], rel[0]) + fam.half_angle
    rel = b3.transpose(0, 2, 1, 3) - mid
    h2 = np.arctan2(rel[1], rel[0]) - fam.half_angle
    # Every turn in one evaluation (rows of _TURN_ROWS).
    turn = np.full((2, n_peaks), th1 - th0)
    angles = _ROW_SIGNS * np.concatenate(
        [
            turn,
            heading - th0,
            th1 - heading,
            (h1 - th0).reshape(4, n_peaks),
            (h2 - h1).reshape(4, n_peaks),
            (th1 - h2).reshape(4, n_peaks),
        ]
    )
    deflections = _deflections(angles)
    lengths, sharpness, half_length = fam.turns(deflections)
    ccc = (lengths[10:14] + lengths[14:18]) + lengths[18:22]
    far_side = ccc[2:] < ccc[:2]  # the second side only when strictly shorter
    straights = np.zeros((len(WORDS), n_peaks))
    total = np.empty((len(WORDS), n_peaks))
    exists = np.empty((len(WORDS), n_peaks), dtype=bool)
    # S: the goal straight ahead with the same heading.
    dx, dy = end.x - start.x, end.y - start.y
    ahead, lateral = c0 * dx + s0 * dy, -s0 * dx + c0 * dy
    exists[0] = False
    # geometry.wrap_angle in scalar math (Python's % is numpy's mod).
    wrapped = math.pi - (math.pi - (th1 - th0)) % _TWO_PI
    if ahead >= 0.0 and abs(wrapped) <= DEGENERATE_TOLERANCE:
        exists[0] = abs(lateral) <= DEGENERATE_TOLERANCE * np.maximum(fam.scale, abs(ahead))
        straights[0] = ahead
    total[0] = straights[0]
    # L / R: the goal is the end of a single turn from the start (the centres coincide).
    exists[1:3] = dist[::3] <= fam.degenerate_reach
    total[1:3] = lengths[:2]
    # Coincident centres give no tangent direction (that goal is the word L / R).
    exists[3:7] = (sq >= fam.tangent_floor) & (straight >= fam.straight_floor) & (dist != 0.0)
    straights[3:7] = np.maximum(straight, 0.0)
    total[3:7] = straights[3:7] + (lengths[2:6] + lengths[6:10])
    exists[7:9] = dc <= fam.ccc_reach
    total[7:9] = np.where(far_side, ccc[2:], ccc[:2])
    total[~exists] = np.inf
    return _WordTable(total, deflections, sharpness, half_length, straights, far_side)


# --------------------------------------------------------------------------------------
# cc_path's shortest word: bounded turns first, elementary paths only where they can win
# --------------------------------------------------------------------------------------

#: Relative margin taken off the elementary-turn lower bound of :func:`_shortest_cc_plan`
#: (a bound proven in exact arithmetic; the computed turn lengths carry a few ulps of
#: rounding, so the bound must sit that far below them never to prune a tie).
ELEMENTARY_BOUND_SLACK = 1e-12

_FULL_TURN_TOP = _TWO_PI - ANGLE_TOLERANCE


@dataclass(frozen=True)
class _PeakScan:
    """A :class:`_TurnFamily`'s per-peak constants for :func:`_shortest_cc_plan`, as Python
    floats.  ``peaks[k]`` is ``(x_Omega, y_Omega, 2 x_Omega, kappa^2 / sigma, 2 kappa /
    sigma, kappa, (2 y_Omega)^2, 2 y_Omega, tangent_floor, straight_floor, (2 R)^2,
    ccc_reach, pi / 2 - mu, degenerate_reach, 2 R less ELEMENTARY_BOUND_SLACK, mu)``."""

    peaks: tuple[tuple[float, ...], ...]
    scale: tuple[float, ...]  # per peak, for the straight word S
    elementary_floor: float  # 2 / sqrt(sharpness bound), less ELEMENTARY_BOUND_SLACK

    @classmethod
    def of(cls, fam: _TurnFamily) -> _PeakScan:
        k = _CSC_OFFSET[1, 0] * fam.center_y
        columns = [
            fam.center_x,
            fam.center_y,
            fam.two_cx,
            fam.min_deflection,
            fam.two_lc,
            fam.kappa,
            k * k,
            2.0 * fam.center_y,
            fam.tangent_floor,
            fam.straight_floor,
            fam.two_r_sq,
            fam.ccc_reach,
            fam.half_angle[1],
            fam.degenerate_reach,
            2.0 * fam.outer_radius * (1.0 - ELEMENTARY_BOUND_SLACK),
            fam.mu,
        ]
        peaks = tuple(zip(*(c.tolist() for c in columns), strict=True))
        return cls(
            peaks,
            tuple(fam.scale.tolist()),
            2.0 / math.sqrt(fam.sharpness_bound) * (1.0 - ELEMENTARY_BOUND_SLACK),
        )


def _shortest_cc_plan(start: Pose, end: Pose, fam: _TurnFamily) -> _Plan | None:
    """:meth:`_WordTable.best` of ``_word_table(start, end, fam)`` in scalar arithmetic, the
    elementary paths evaluated only for the words that can still be shortest.

    The words and formulas are the table's, rearranged (so the lengths agree to rounding:
    ~1e-15 relative near the origin, ~1e-15 of the coordinates' magnitude far from it, where
    the table rounds relative to the coordinates and this scan, reading only
    ``end - start``, does not): the centres' differences are ``v = D + x_Omega U + y_Omega W`` with
    pose-pair vectors ``D``, ``U``, ``W`` per word; a CCC word's joints lie in the directions
    ``phi +- beta`` from its first centre, ``phi`` the direction of ``v`` and
    ``beta = atan2(h, |v| / 2)`` (``h`` the middle centre's distance from the centres'
    line), so its turns follow from one more arctangent per peak.  A turn that is not full
    is first bounded below (``2 sqrt(d / sigma)``: an elementary path's two clothoids of
    sharpness ``s <= sigma`` and length ``l`` turn by ``d = s l^2``; a zero deflection's
    ``2 x_Omega`` is above it too), so a word with such a turn is a lower bound; those whose
    bound exceeds the shortest exact word (to :data:`TIE_TOLERANCE`) can neither be
    shortest nor tie with it, and only the others' elementary paths are computed (one
    vectorised evaluation).  Ties then go as in the table: the earlier word, then the
    earlier peak, then (CCC) the first side unless the second is strictly shorter.
    Returns None when no word exists.
    """
    scan = fam._scan
    th0, th1 = start.heading, end.heading
    c0, s0 = math.cos(th0), math.sin(th0)
    c1, s1 = math.cos(th1), math.sin(th1)
    dx, dy = end.x - start.x, end.y - start.y
    ux, uy = -(c0 + c1), -(s0 + s1)
    # Per CSC word (LSL, LSR, RSL, RSR): W, the normals n = (-s, c) of the end less the
    # start, each with the sign of its side; the signs of the first and second turns'
    # deflections (a right turn's is the negated heading change); the tangent's offset
    # sign (0: the centres' line itself).
    words = (
        (0, s0 - s1, c1 - c0, 1.0, 1.0, 0.0),
        (1, s0 + s1, -c1 - c0, 1.0, -1.0, -1.0),
        (2, -s0 - s1, c1 + c0, -1.0, 1.0, 1.0),
        (3, s1 - s0, c0 - c1, -1.0, -1.0, 0.0),
    )
    two_pi, top, inf = _TWO_PI, _FULL_TURN_TOP, math.inf
    sqrt, sin, atan2, hypot = math.sqrt, math.sin, math.atan2, math.hypot
    coef = scan.elementary_floor
    tie = 1.0 + TIE_TOLERANCE
    best = inf
    # Entries within the tie tolerance of the best so far, (length, word, peak, side,
    # deflections, straight); those with a bounded turn (a lower bound as length) apart.
    kept: list[tuple[float, int, int, int, tuple[float, ...], float]] = []
    bounded: list[tuple[float, int, int, int, tuple[float, ...], float]] = []
    single: list[tuple[int, int]] = []
    ccc: list[tuple[int, bool, float, float, tuple[float, ...]]] = []
    for k, peak in enumerate(scan.peaks):
        (cx, cy, two_cx, dmin, two_lc, kappa, k_sq, two_cy, t_floor, s_floor) = peak[:10]
        bx, by = dx + ux * cx, dy + uy * cx
        for j, wxj, wyj, sa, sb, st in words:
            vx, vy = bx + wxj * cy, by + wyj * cy
            dist = hypot(vx, vy)
            # The turns are no shorter than 0: a straight longer than the best (to the tie
            # tolerance) rules the word out before its turns are computed.
            if st == 0.0:
                straight = dist - two_cx
                if dist <= peak[11]:
                    # CCC on these centres (LRL on LSL's, RLR on RSR's), once every CSC
                    # word is known: a lower best prunes more of it.
                    heading = atan2(vy, vx)
                    ccc.append((k, j == 0, dist, heading, peak))
                elif straight > best * tie:
                    continue
                else:
                    heading = atan2(vy, vx)
                if dist <= peak[13]:
                    single.append((j, k))
                if straight < s_floor or dist == 0.0:
                    continue
            else:
                sq = dist * dist - k_sq
                if sq < t_floor:
                    continue
                tangent = sqrt(sq) if sq > 0.0 else 0.0
                straight = tangent - two_cx
                if straight < s_floor or straight > best * tie:
                    continue
                heading = atan2(vy, vx) - atan2(st * two_cy, tangent)
            if straight < 0.0:
                straight = 0.0
            a = (sa * (heading - th0)) % two_pi
            if a > top:
                a = 0.0
            exact = True
            if a >= dmin:
                la = two_lc + (a - dmin) / kappa
            else:
                exact = False
                la = sqrt(a) * coef
                chord = peak[14] * sin(peak[15] + 0.5 * a)
                if chord > la:
                    la = chord
            if straight + la > best * tie:
                continue
            b = (sb * (th1 - heading)) % two_pi
            if b > top:
                b = 0.0
            if b >= dmin:
                lb = two_lc + (b - dmin) / kappa
            else:
                exact = False
                lb = sqrt(b) * coef
                chord = peak[14] * sin(peak[15] + 0.5 * b)
                if chord > lb:
                    lb = chord
            length = straight + (la + lb)
            if length <= best * tie:
                if exact:
                    if length < best:
                        best = length
                    kept.append((length, 3 + j, k, 0, (a, b), straight))
                else:
                    bounded.append((length, 3 + j, k, 0, (a, b), straight))
    if ccc:
        best = _ccc_entries(ccc, th0, th1, coef, best, kept, bounded)
    special = _degenerate_plans(start, end, fam, single, th1 - th0)
    for plan in special:
        best = min(best, plan.length)
    threshold = best * (1.0 + TIE_TOLERANCE)
    bounded = [e for e in bounded if e[0] <= threshold]
    elementary: dict[tuple[int, float], tuple[float, float]] = {}
    if bounded:
        need = list(
            dict.fromkeys(
                (k, d)
                for _, _, k, _, defl, _ in bounded
                for d in defl
                if 0.0 < d < scan.peaks[k][3]
            )
        )
        if need:
            elementary = _elementary_values(need, scan.peaks, fam.sharpness_bound)
        for _, w, k, side, defl, straight in bounded:
            two_cx, dmin, two_lc, kappa = scan.peaks[k][2:6]
            lengths = [
                two_lc + (d - dmin) / kappa
                if d >= dmin
                else two_cx
                if d == 0.0
                else 2.0 * elementary[(k, d)][1]
                for d in defl
            ]
            if w < 7:
                length = straight + (lengths[0] + lengths[1])
            else:
                length = (lengths[0] + lengths[1]) + lengths[2]
            if length <= threshold:
                kept.append((length, w, k, side, defl, straight))
                if length < best:
                    best = length
                    threshold = best * (1.0 + TIE_TOLERANCE)
    if not math.isfinite(best):
        return None
    cands = [(p.length, _WORD_ORDER[p.word], p.peak, 0, p) for p in special]
    cands += [(e[0], e[1], e[2], e[3], e) for e in kept]
    _, w, k, _, chosen = min(
        (c for c in cands if c[0] <= threshold), key=lambda c: (c[1], c[2], c[0], c[3])
    )
    if isinstance(chosen, _Plan):
        return chosen
    length, w, k, _, defl, straight = chosen
    dmin = scan.peaks[k][3]
    elem = tuple(
        ElementaryTurn(*elementary[(k, d)], True) if 0.0 < d < dmin else None for d in defl
    )
    return _Plan(WORDS[w], defl, straight, length, elem, k)


def _ccc_entries(
    jobs: list[tuple[int, bool, float, float, tuple[float, ...]]],
    th0: float,
    th1: float,
    coef: float,
    best: float,
    kept: list[tuple[float, int, int, int, tuple[float, ...], float]],
    bounded: list[tuple[float, int, int, int, tuple[float, ...], float]],
) -> float:
    """The CCC words of :func:`_shortest_cc_plan`: per job ``(peak, lrl, dist, phi,
    constants)`` the word on end centres ``dist`` apart in direction ``phi`` (LRL on LSL's
    centres, else RLR on RSR's), both sides of the middle centre.  Entries within the tie
    tolerance of ``best`` go to ``kept`` (exact) or ``bounded``; returns the new best."""
    two_pi, top = _TWO_PI, _FULL_TURN_TOP
    sqrt, sin, atan2 = math.sqrt, math.sin, math.atan2
    tie = 1.0 + TIE_TOLERANCE
    for k, lrl, dist, phi, peak in jobs:
        dmin, two_lc, kappa = peak[3], peak[4], peak[5]
        q_sq = peak[10] - 0.25 * dist * dist
        beta = atan2(sqrt(q_sq) if q_sq > 0.0 else 0.0, 0.5 * dist)
        if dist == 0.0:
            # Coincident end centres: the table's middle centre along the start heading's normal.
            phi = th0
        half = peak[12] if lrl else -peak[12]
        chord_scale, mu = peak[14], peak[15]
        word = 8 if lrl else 7
        # The middle turn first (it depends on beta alone), then the first: a side whose turns
        # so far exceed the best (to the tie tolerance) is ruled out.  The two turns' length
        # (exact, or the sharpness/chord lower bound) is written out twice rather than called
        # as a helper: this loop runs per word, peak and side of every cc_path call, and a
        # Python call per turn would add to its hot path.
        for side in (0, 1):
            q = (beta if side == 0 else -beta) + half
            exact = True
            d2 = (2.0 * q if lrl else -2.0 * q) % two_pi
            if d2 > top:
                d2 = 0.0
            if d2 >= dmin:
                l2 = two_lc + (d2 - dmin) / kappa
            else:
                exact = False
                l2 = sqrt(d2) * coef
                chord = chord_scale * sin(mu + 0.5 * d2)
                if chord > l2:
                    l2 = chord
            if l2 > best * tie:
                continue
            f = phi + q
            d1 = ((f - th0) if lrl else (th0 - f)) % two_pi
            if d1 > top:
                d1 = 0.0
            if d1 >= dmin:
                l1 = two_lc + (d1 - dmin) / kappa
            else:
                exact = False
                l1 = sqrt(d1) * coef
                chord = chord_scale * sin(mu + 0.5 * d1)
                if chord > l1:
                    l1 = chord
            if l1 + l2 > best * tie:
                continue
            d3 = (((th1 - f) + 2.0 * q) if lrl else -((th1 - f) + 2.0 * q)) % two_pi
            if d3 > top:
                d3 = 0.0
            if d3 >= dmin:
                l3 = two_lc + (d3 - dmin) / kappa
            else:
                exact = False
                l3 = sqrt(d3) * coef
                chord = chord_scale * sin(mu + 0.5 * d3)
                if chord > l3:
                    l3 = chord
            length = (l1 + l2) + l3
            if length <= best * tie:
                entry = (length, word, k, side, (d1, d2, d3), 0.0)
                if exact:
                    if length < best:
                        best = length
                    kept.append(entry)
                else:
                    bounded.append(entry)
    return best


def _elementary_values(
    need: list[tuple[int, float]], peaks: tuple[tuple[float, ...], ...], bound: float
) -> dict[tuple[int, float], tuple[float, float]]:
    """:func:`_elementary_arrays` of each ``(peak, deflection)`` of ``need`` (deflections in
    ``(0, kappa^2 / sigma)``), in scalar arithmetic but for one Fresnel call over all of
    them (each value computed on its own): ``(sharpness, half_length)``, ``inf`` for both
    where the turn has no elementary path."""
    ts = [math.sqrt(d) * _INV_SQRT_PI for _, d in need]
    fs, fc = fresnel(ts)
    out = {}
    inf = math.inf
    for (k, d), t, s_, c_ in zip(need, ts, fs.tolist(), fc.tolist(), strict=True):
        c, s = math.cos(0.5 * d), math.sin(0.5 * d)
        den = c_ * c + s_ * s
        num = (peaks[k][0] * c + peaks[k][1] * s) * t
        hl = num / den if den != 0.0 else _divide(num, den)
        hsq = hl * hl
        sg = d / hsq if hsq != 0.0 else _divide(d, hsq)
        out[(k, d)] = (sg, hl) if hl > 0.0 and sg <= bound else (inf, inf)
    return out


def _degenerate_plans(
    start: Pose, end: Pose, fam: _TurnFamily, single: list[tuple[int, int]], turn: float
) -> list[_Plan]:
    """The words S, L and R of the table: S at the first peak where it exists (its length
    is the same at every peak), L and R at every peak ``k`` of ``single`` (pairs ``(j, k)``,
    ``j`` 0 for L and 3 for R: the goal within reach of a single turn)."""
    plans = []
    c0, s0 = math.cos(start.heading), math.sin(start.heading)
    dx, dy = end.x - start.x, end.y - start.y
    ahead, lateral = c0 * dx + s0 * dy, -s0 * dx + c0 * dy
    wrapped = math.pi - (math.pi - turn) % _TWO_PI
    if ahead >= 0.0 and abs(wrapped) <= DEGENERATE_TOLERANCE:
        for k, scale in enumerate(fam._scan.scale):
            if abs(lateral) <= DEGENERATE_TOLERANCE * max(scale, abs(ahead)):
                plans.append(_Plan("S", (), ahead, ahead, (), k))
                break
    if single:
        n = fam.kappa.size
        defl = _deflections(np.array([[turn], [-turn]]) * np.ones(n))
        lengths, sharpness, half = fam.turns(defl)
        for j, k in single:
            row = 0 if j == 0 else 1
            if not math.isfinite(lengths[row, k]):
                continue
            e = (
                None
                if math.isinf(half[row, k])
                else ElementaryTurn(float(sharpness[row, k]), float(half[row, k]), True)
            )
            plans.append(
                _Plan("LR"[row], (float(defl[row, k]),), 0.0, float(lengths[row, k]), (e,), k)
            )
    return plans


@dataclass(frozen=True)
class _OneTurn:
    """:class:`_TurnFamily`'s per-peak constants of one geometry, as Python floats (the
    same operations on the same values, so the same bits), for :func:`_word_table_one`."""

    kappa: float
    sharpness: float
    cx: float
    cy: float
    min_deflection: float
    two_lc: float
    two_cx: float
    degenerate_reach: float
    scale: float
    tangent_floor: float
    straight_floor: float
    two_r_sq: float
    ccc_reach: float
    half_angle: float  # LRL's; RLR's is its negation (_CCC_D)
    sharpness_bound: float

    @classmethod
    def of(cls, geo: CCTurnGeometry) -> _OneTurn:
        kappa, sigma = float(geo.kappa_max), float(geo.sharpness_max)
        lc, cx, cy = float(geo.clothoid_length), float(geo.center_x), float(geo.center_y)
        radius, mu = float(geo.outer_radius), float(geo.mu)
        # np.maximum(1.0, radius), NaN passing through as there.
        scale = 1.0 if 1.0 >= radius else radius
        two_r = 2.0 * radius
        return cls(
            kappa,
            sigma,
            cx,
            cy,
            kappa * lc,
            2.0 * lc,
            2.0 * cx,
            DEGENERATE_TOLERANCE * scale,
            scale,
            -FEASIBILITY_TOLERANCE * scale * scale,
            -FEASIBILITY_TOLERANCE * scale,
            two_r * two_r,
            2.0 * two_r * (1.0 + FEASIBILITY_TOLERANCE),
            0.5 * math.pi - mu,
            sigma * (1.0 + LIMIT_TOLERANCE),
        )


@dataclass(frozen=True)
class _OneTable:
    """:class:`_WordTable` of a single peak as Python lists (no per-call arrays): the
    rows of its ``(W, 1)`` and ``(22, 1)`` arrays, the same numbers bit for bit."""

    lengths: list[float]  # (W,)
    deflections: list[float]  # (22,)
    sharpness: list[float]  # (22,)
    half_length: list[float]  # (22,)
    straights: list[float]  # (W,)
    far_side: tuple[bool, bool]

    def rows(self, w: int) -> tuple[int, ...]:
        return _turn_rows(w, self.far_side if w >= 7 else None)

    def plan(self, w: int) -> _Plan:
        rows = self.rows(w)
        half, sharp = self.half_length, self.sharpness
        elementary = tuple(
            None if math.isinf(half[r]) else ElementaryTurn(sharp[r], half[r], True) for r in rows
        )
        defl = self.deflections
        return _Plan(
            WORDS[w],
            tuple(defl[r] for r in rows),
            self.straights[w],
            self.lengths[w],
            elementary,
            0,
        )

    def words(self) -> tuple[CCWord, ...]:
        defl = self.deflections
        return tuple(
            _new(CCWord, word=WORDS[w], length=v, deflections=tuple(defl[r] for r in self.rows(w)))
            for w, v in enumerate(self.lengths)
            if math.isfinite(v)
        )


def _word_table_one(start: Pose, end: Pose, one: _OneTurn) -> _OneTable:
    """:func:`_word_table` for one peak, in scalar arithmetic.

    Every ``+ - * /``, ``sqrt`` and ``%`` is IEEE-exact and so the same in :mod:`math` as
    in numpy; the other functions (``hypot``, ``arctan2``, ``cos``, ``sin``, ``fresnel``),
    whose last bit may differ between :mod:`math` and numpy, are numpy's, one call each over
    all the values that need them.  The operations and their order are :func:`_word_table`'s
    entry by entry (its array names in the comments), so the numbers are its bit for bit
    (the tests compare the two)."""
    cx, cy = one.cx, one.cy
    x0, y0, th0 = start.x, start.y, start.heading
    x1, y1, th1 = end.x, end.y, end.heading
    c0, s0 = math.cos(th0), math.sin(th0)
    c1, s1 = math.cos(th1), math.sin(th1)
    ns0, nc1, ns1 = -s0, -c1, -s1
    # centres = frame[0] + frame[1] cx + frame[2] side_cy, side_cy = (cy, -cy).
    scy = (1.0 * cy, -1.0 * cy)
    ax = [x0 + c0 * cx + ns0 * q for q in scy]
    ay = [y0 + s0 * cx + c0 * q for q in scy]
    bx = [x1 + nc1 * cx + ns1 * q for q in scy]
    by = [y1 + ns1 * cx + c1 * q for q in scy]
    # v: words LSL, LSR, RSL, RSR = (start side, end side) (0, 0), (0, 1), (1, 0), (1, 1).
    vx = [bx[j] - ax[i] for i in (0, 1) for j in (0, 1)]
    vy = [by[j] - ay[i] for i in (0, 1) for j in (0, 1)]
    dist = np.hypot(vx, vy).tolist()
    k = [0.0 * cy, -2.0 * cy, 2.0 * cy, 0.0 * cy]  # _CSC_OFFSET * cy
    sq = [d * d - kk * kk for d, kk in zip(dist, k, strict=True)]
    tangent = [math.sqrt(q if not q < 0.0 else 0.0) for q in sq]  # np.maximum keeps NaN
    straight = [t - one.two_cx for t in tangent]
    # CCC, word j = 0 RLR (RSR's centres, v row 3), 1 LRL (LSL's, row 0).
    vcx, vcy, dc = (vx[3], vx[0]), (vy[3], vy[0]), (dist[3], dist[0])
    two_r_sq = one.two_r_sq
    hh = []
    ux, uy = [], []
    for j in (0, 1):
        q = two_r_sq - 0.25 * dc[j] * dc[j]
        hh.append(math.sqrt(q if not q < 0.0 else 0.0))
        if dc[j] > 0.0:
            ux.append(vcx[j] / dc[j])
            uy.append(vcy[j] / dc[j])
        else:  # coincident end centres: along the start heading's normal, as there
            ux.append(c0)
            uy.append(s0)
    # a3, b3: the centres with the sides reversed (RLR's right, LRL's left).
    a3x, a3y, b3x, b3y = ax[::-1], ay[::-1], bx[::-1], by[::-1]
    # mid[xy, side, word] = (a3 + 0.5 vc) + (side h) (-uy, ux); rows side * 2 + word.
    mx, my = [], []
    for side in (1.0, -1.0):
        for j in (0, 1):
            sh = side * hh[j]
            mx.append((a3x[j] + 0.5 * vcx[j]) + sh * (-1.0 * uy[j]))
            my.append((a3y[j] + 0.5 * vcy[j]) + sh * (1.0 * ux[j]))
    # One arctan2 over: the CSC directions v, the tangent angles (k, tangent), the CCC
    # joints' directions mid - a3 and b3 - mid.
    ys = vy + k + [my[r] - a3y[r % 2] for r in range(4)] + [b3y[r % 2] - my[r] for r in range(4)]
    xs = vx + tangent + [mx[r] - a3x[r % 2] for r in range(4)]
    xs += [b3x[r % 2] - mx[r] for r in range(4)]
    at = np.arctan2(ys, xs).tolist()
    heading = [at[i] - at[4 + i] for i in range(4)]
    half_angle = (-1.0 * one.half_angle, 1.0 * one.half_angle)  # _CCC_D
    h1 = [at[8 + r] + half_angle[r % 2] for r in range(4)]
    h2 = [at[12 + r] - half_angle[r % 2] for r in range(4)]
    turn = th1 - th0
    # _ROW_SIGNS times the angles of every turn row.
    angles = [turn, -1.0 * turn]
    angles += [sg * (hd - th0) for sg, hd in zip((1.0, 1.0, -1.0, -1.0), heading, strict=True)]
    angles += [sg * (th1 - hd) for sg, hd in zip((1.0, -1.0, 1.0, -1.0), heading, strict=True)]
    angles += [sg * (h - th0) for sg, h in zip((-1.0, 1.0, -1.0, 1.0), h1, strict=True)]
    angles += [sg * (b - a) for sg, a, b in zip((1.0, -1.0, 1.0, -1.0), h1, h2, strict=True)]
    angles += [sg * (th1 - h) for sg, h in zip((-1.0, 1.0, -1.0, 1.0), h2, strict=True)]
    # _deflections (Python's % is numpy's mod).
    top = _TWO_PI - ANGLE_TOLERANCE
    defl = [d if not d > top else 0.0 for d in (a % _TWO_PI for a in angles)]
    # _TurnFamily.turns: full turns, straights, and the elementary paths of the rest.
    dmin, kappa = one.min_deflection, one.kappa
    inf = math.inf
    lengths, sharp, half = [], [inf] * _TURN_ROWS, [inf] * _TURN_ROWS
    small = []
    for r, d in enumerate(defl):
        if d == 0.0:
            lengths.append(one.two_cx)
        elif d >= dmin:
            lengths.append(one.two_lc + (d - dmin) / kappa)
        else:
            lengths.append(inf)
            small.append(r)
    if small:
        ds = [defl[r] for r in small]
        t = [math.sqrt(d) * _INV_SQRT_PI for d in ds]
        halves = [0.5 * d for d in ds]
        fs, fc = fresnel(t)
        c, s = np.cos(halves).tolist(), np.sin(halves).tolist()
        bound = one.sharpness_bound
        for i, (r, d) in enumerate(zip(small, ds, strict=True)):
            den = float(fc[i]) * c[i] + float(fs[i]) * s[i]
            num = (cx * c[i] + cy * s[i]) * t[i]
            hl = num / den if den != 0.0 else _divide(num, den)
            hsq = hl * hl
            sg = d / hsq if hsq != 0.0 else _divide(d, hsq)
            if hl > 0.0 and sg <= bound:
                sharp[r], half[r] = sg, hl
                lengths[r] = 2.0 * hl
    ccc = [(lengths[10 + r] + lengths[14 + r]) + lengths[18 + r] for r in range(4)]
    far = (ccc[2] < ccc[0], ccc[3] < ccc[1])
    straights = [0.0] * len(WORDS)
    total = [inf] * len(WORDS)
    dx, dy = x1 - x0, y1 - y0
    ahead, lateral = c0 * dx + s0 * dy, ns0 * dx + c0 * dy
    wrapped = math.pi - (math.pi - (th1 - th0)) % _TWO_PI
    if ahead >= 0.0 and abs(wrapped) <= DEGENERATE_TOLERANCE:
        straights[0] = ahead
        aa = abs(ahead)
        reach = one.scale if not one.scale < aa else aa  # np.maximum
        if abs(lateral) <= DEGENERATE_TOLERANCE * reach:
            total[0] = ahead
    for w, d in ((1, dist[0]), (2, dist[3])):
        if d <= one.degenerate_reach:
            total[w] = lengths[w - 1]
    for i in range(4):
        st = straight[i]
        st0 = st if not st < 0.0 else 0.0  # np.maximum(straight, 0)
        straights[3 + i] = st0
        if sq[i] >= one.tangent_floor and st >= one.straight_floor and dist[i] != 0.0:
            total[3 + i] = st0 + (lengths[2 + i] + lengths[6 + i])
    for j in (0, 1):
        if dc[j] <= one.ccc_reach:
            total[7 + j] = ccc[2 + j] if far[j] else ccc[j]
    return _OneTable(total, defl, sharp, half, straights, far)


def _divide(num: float, den: float) -> float:
    """``num / den`` as numpy divides floats (IEEE: a zero divisor gives +-inf or NaN)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return float(np.float64(num) / np.float64(den))


def _candidates(start: Pose, end: Pose, geo: CCTurnGeometry) -> list[_Plan]:
    """Every existing word from ``start`` to ``end`` with the turns of ``geo``."""
    table = _word_table_one(start, end, geo._one)
    return [table.plan(w) for w, v in enumerate(table.lengths) if math.isfinite(v)]


# Trusted construction for the paths cc_path builds itself: every value below comes from a
# word table of finite floats, so the constructors' checks (and a Chain's joint check, the
# next element starting at the previous one's end object) cannot fail.  Each helper falls
# back to the checked constructor on a non-finite value, which then raises as usual.


def _new(cls: type, **values: Any) -> Any:
    obj = object.__new__(cls)
    obj.__dict__.update(values)
    return obj


def _pose(x: float, y: float, heading: float) -> Pose:
    if math.isfinite(x) and math.isfinite(y) and math.isfinite(heading):
        return _new(Pose, x=x, y=y, heading=heading)
    return Pose(x, y, heading)


def _new_clothoid(start: Pose, kappa0: float, sharpness: float, length: float) -> Clothoid:
    if not (math.isfinite(kappa0) and math.isfinite(sharpness) and 0.0 <= length < math.inf):
        return Clothoid(start, kappa0, sharpness, length)
    rate = _phase_rate(kappa0, sharpness, length)
    return _new(
        Clothoid,
        start=start,
        kappa0=kappa0,
        sharpness=sharpness,
        length=length,
        _rate=rate,
        _gauss=_gauss_serves(kappa0, sharpness, length, rate),
    )


def _clothoid_end(c: Clothoid) -> Pose:
    """``c.end``, cached on ``c``: :func:`_gauss_poses`' one-point branch at ``s = length``
    with the phases formed directly (the same operations, so the same bits)."""
    length = c.length
    if not c._gauss:
        return c.end
    st = c.start
    th = st.heading
    shift = np.array([th - _QUARTER_TURN[0], th - _QUARTER_TURN[1]]).reshape(2, 1, 1)
    phase = shift + length * (c.kappa0 * _TAU + length * (c.sharpness * _HALF_TAU_SQ))
    x, y = np.dot(np.cos(phase), _WEIGHTS).ravel().tolist()
    h = th + length * (c.kappa0 + length * (c.sharpness * 0.5))
    end = _pose(st.x + length * x, st.y + length * y, math.pi - (math.pi - h) % _TWO_PI)
    c.__dict__["end"] = end
    return end


def _new_arc(start: Pose, curvature: float, length: float) -> tuple[Arc, Pose]:
    """An arc and its end (:meth:`Arc.poses` at ``length`` in scalar :mod:`math`)."""
    if not (math.isfinite(curvature) and curvature != 0.0 and 0.0 <= length < math.inf):
        arc = Arc(start, curvature, length)
        return arc, arc.end
    arc = _new(Arc, start=start, curvature_value=curvature, length=length)
    h0 = start.heading
    h = h0 + curvature * length
    end = _pose(
        start.x + (math.sin(h) - math.sin(h0)) / curvature,
        start.y - (math.cos(h) - math.cos(h0)) / curvature,
        math.pi - (math.pi - h) % _TWO_PI,
    )
    return arc, end


def _new_line(start: Pose, length: float) -> tuple[Line, Pose]:
    """A line and its end (:attr:`Line.end`)."""
    if not 0.0 <= length < math.inf:
        line = Line(start, length)
        return line, line.end
    h = start.heading
    line = _new(Line, start=start, length=length)
    return line, _pose(start.x + length * math.cos(h), start.y + length * math.sin(h), h)


def _turn_pieces(
    start: Pose,
    deflection: float,
    sign: float,
    elementary: ElementaryTurn | None,
    geo: CCTurnGeometry,
) -> tuple[list[Clothoid | Arc | Line], Pose | None]:
    """:meth:`CCTurnGeometry.turn_elements` by the trusted constructors, with the turn's end
    (``None`` when it is a clothoid's, left to be computed on demand)."""
    if deflection == 0.0:
        line, end = _new_line(start, 2.0 * geo.center_x)
        return [line], end
    dmin = geo.min_deflection
    if deflection >= dmin:
        sigma, lc, kappa = geo.sharpness_max, geo.clothoid_length, geo.kappa_max
        first = _new_clothoid(start, 0.0, sign * sigma, lc)
        q = _clothoid_end(first)
        out: list[Clothoid | Arc | Line] = [first]
        arc_length = (deflection - dmin) / kappa
        if arc_length > 0.0:
            arc, q = _new_arc(q, sign * kappa, arc_length)
            out.append(arc)
        out.append(_new_clothoid(q, first.kappa1, -sign * sigma, lc))
        return out, None
    e = geo.elementary(deflection) if elementary is None else elementary
    if not e.feasible:
        # The checked construction raises the descriptive error.
        return geo.turn_elements(start, deflection, int(sign), e), None
    first = _new_clothoid(start, 0.0, sign * e.sharpness, e.half_length)
    second = _new_clothoid(_clothoid_end(first), first.kappa1, -sign * e.sharpness, e.half_length)
    return [first, second], None


def _build_batched(
    start: Pose, plan: _Plan, geo: CCTurnGeometry
) -> tuple[Clothoid | Arc | Line, ...] | None:
    """:func:`_build` with every clothoid end the word needs from one Gauss evaluation.

    Headings never depend on positions: each piece's end heading is its start heading plus
    its own turning (wrapped as :func:`_clothoid_end` and :func:`_new_arc` wrap it), so all
    of them are known before any position.  The clothoid ends' Gauss sums then depend only on
    their start headings and are evaluated together (``np.dot`` reduces each row alone: the
    bits of the one-clothoid evaluation; a full turn's phases less the heading are the
    geometry's constants), and the positions follow piece by piece in the operations of
    :func:`_new_line`, :func:`_new_arc` and :func:`_clothoid_end`.  Returns None when a piece
    leaves the trusted path (an elementary turn without a pair, a clothoid past the Gauss
    rule, a non-finite value): :func:`_build` then builds the word."""
    # Pieces as (kind, curvature or kappa0, sharpness, length, phase row): kind 0 line,
    # 1 arc, 2 clothoid; the row of geo._turn_phases for a full turn's clothoid, else -1.
    steps: list[tuple[int, float, float, float, int]] = []
    letters = plan.word.replace("S", "")
    elementary = plan.elementary or (None,) * len(letters)
    sigma, lc, kappa = geo.sharpness_max, geo.clothoid_length, geo.kappa_max
    dmin = geo.min_deflection
    for i, (letter, defl, elem) in enumerate(
        zip(letters, plan.deflections, elementary, strict=True)
    ):
        sign = 1.0 if letter == "L" else -1.0
        if defl == 0.0:
            steps.append((0, 0.0, 0.0, 2.0 * geo.center_x, -1))
        elif defl >= dmin:
            row = 0 if letter == "L" else 2
            steps.append((2, 0.0, sign * sigma, lc, row))
            arc_length = (defl - dmin) / kappa
            if arc_length > 0.0:
                steps.append((1, sign * kappa, 0.0, arc_length, -1))
            steps.append((2, 0.0 + sign * sigma * lc, -sign * sigma, lc, row + 1))
        else:
            if elem is None or not elem.feasible:
                return None
            sharp, half = sign * elem.sharpness, elem.half_length
            steps.append((2, 0.0, sharp, half, -1))
            steps.append((2, 0.0 + sharp * half, -sharp, half, -1))
        if i == 0 and len(letters) < len(plan.word):
            steps.append((0, 0.0, 0.0, plan.straight, -1))
    # Start headings of every piece, and the clothoids whose ends the next piece needs.
    headings = [start.heading]
    ends: list[int] = []
    rates: list[float] = []
    last = len(steps) - 1
    for i, (kind, k0, sharp, length, _) in enumerate(steps):
        if not (math.isfinite(k0) and math.isfinite(sharp) and 0.0 <= length < math.inf):
            return None
        h = headings[-1]
        if kind == 0:
            headings.append(h)
            rates.append(0.0)
            continue
        if kind == 1:
            if k0 == 0.0:
                return None
            h = h + k0 * length
            rates.append(0.0)
        else:
            rate = _phase_rate(k0, sharp, length)
            if not _gauss_serves(k0, sharp, length, rate):
                return None
            rates.append(rate)
            if i < last:
                ends.append(i)
            h = h + length * (k0 + length * (sharp * 0.5))
        headings.append(math.pi - (math.pi - h) % _TWO_PI)
    sums: list[list[float]] = [[], []]
    if ends:
        th = [headings[i] for i in ends]
        shift = np.array(
            [[[t - _QUARTER_TURN[0]] for t in th], [[t - _QUARTER_TURN[1]] for t in th]]
        )
        rows = [steps[i][4] for i in ends]
        if min(rows) >= 0:
            inner = geo._turn_phases[rows]
        else:
            k0s, sharps, lengths = np.array([[steps[i][j] for i in ends] for j in (1, 2, 3)])[
                :, :, None
            ]
            inner = lengths * (k0s * _TAU + lengths * (sharps * _HALF_TAU_SQ))
        sums = np.dot(np.cos(shift + inner), _WEIGHTS).tolist()
    pieces: list[Clothoid | Arc | Line] = []
    q = start
    e = 0
    for i, (kind, k0, sharp, length, _) in enumerate(steps):
        h0 = q.heading
        if kind == 0:
            pieces.append(_new(Line, start=q, length=length))
            q = _pose(q.x + length * math.cos(h0), q.y + length * math.sin(h0), h0)
        elif kind == 1:
            pieces.append(_new(Arc, start=q, curvature_value=k0, length=length))
            h = h0 + k0 * length
            q = _pose(
                q.x + (math.sin(h) - math.sin(h0)) / k0,
                q.y - (math.cos(h) - math.cos(h0)) / k0,
                headings[i + 1],
            )
        else:
            c = _new(
                Clothoid,
                start=q,
                kappa0=k0,
                sharpness=sharp,
                length=length,
                _rate=rates[i],
                _gauss=True,
            )
            pieces.append(c)
            if e < len(ends) and ends[e] == i:
                q = _pose(q.x + length * sums[0][e], q.y + length * sums[1][e], headings[i + 1])
                c.__dict__["end"] = q
                e += 1
    return _merge(pieces)


def _build(start: Pose, plan: _Plan, geo: CCTurnGeometry) -> tuple[Clothoid | Arc | Line, ...]:
    if plan.word == "S":
        return (_new_line(start, plan.straight)[0],)
    built = _build_batched(start, plan, geo)
    if built is not None:
        return built
    pieces: list[Clothoid | Arc | Line] = []
    q: Pose | None = start
    turns = [ch for ch in plan.word if ch != "S"]
    elementary = plan.elementary or (None,) * len(turns)
    straight = "S" in plan.word
    for i, (letter, defl, elem) in enumerate(zip(turns, plan.deflections, elementary, strict=True)):
        if q is None:
            q = _clothoid_end(pieces[-1])
        turn, q = _turn_pieces(q, defl, float(_turn_sign(letter)), elem, geo)
        pieces.extend(turn)
        if i == 0 and straight:
            if q is None:
                q = _clothoid_end(pieces[-1])
            line, q = _new_line(q, plan.straight)
            pieces.append(line)
    return _merge(pieces)


@dataclass(frozen=True)
class CCWord:
    """A CC word that exists between two poses for one turn geometry (:func:`cc_words`).

    Attributes
    ----------
    word : str
        One of :data:`WORDS`.
    length : float
        Length of the word's path.
    deflections : tuple of float
        Deflection (radians, ``>= 0``) of each of its turns, in order.
    """

    word: str
    length: float
    deflections: tuple[float, ...]

    @property
    def turning(self) -> float:
        """Total turning: the sum of the deflections."""
        return sum(self.deflections)


def _check_geometry(geometry: Any) -> CCTurnGeometry:
    if not isinstance(geometry, CCTurnGeometry):
        raise ValueError(f"geometry must be a CCTurnGeometry, got {type(geometry).__name__}")
    return geometry


_WORD_ORDER = {w: k for k, w in enumerate(WORDS)}


def _shortest_plan(plans: list[_Plan], word: str | None) -> _Plan | None:
    """The plan of ``word`` (any word when None) of least length; ties go to the earlier
    word of :data:`WORDS` (exactly, with no :data:`TIE_TOLERANCE`)."""
    if word is not None:
        plans = [p for p in plans if p.word == word]
    if not plans:
        return None
    return min(plans, key=lambda p: (p.length, _WORD_ORDER[p.word]))


def cc_words(start: Pose, end: Pose, geometry: CCTurnGeometry) -> tuple[CCWord, ...]:
    """Every CC word that joins ``start`` to ``end`` with the turns of one ``geometry``.

    Unlike :func:`cc_candidates`, the peak curvature is fixed: every turn has its arc at
    ``geometry.kappa_max`` (or is elementary).  ``geometry`` may be built by hand, e.g. from
    a faster closed form than :meth:`CCTurnGeometry.from_limits`.

    Returns
    -------
    tuple of CCWord
        In :data:`WORDS` order; empty when no word exists.
    """
    _check_pose("start", start)
    _check_pose("end", end)
    return _word_table_one(start, end, _check_geometry(geometry)._one).words()


def cc_word_measures(
    start: Pose, end: Pose, geometry: CCTurnGeometry
) -> tuple[tuple[float, float], ...]:
    """Length and total turning of every CC word from ``start`` to ``end`` with the turns of
    ``geometry``, in :data:`WORDS` order, ``(inf, inf)`` for a word that does not exist:
    :func:`cc_words` without building the words (for the root-finds that measure one pair
    at a time).

    Each existing word's numbers are its :class:`CCWord`'s ``length`` and ``turning`` bit
    for bit (the same table, the same left-to-right sum of the deflections).

    Raises
    ------
    ValueError
        As :func:`cc_words`.
    """
    _check_pose("start", start)
    _check_pose("end", end)
    table = _word_table_one(start, end, _check_geometry(geometry)._one)
    defl = table.deflections
    inf = math.inf
    return tuple(
        (v, sum(tuple(defl[r] for r in table.rows(w)))) if math.isfinite(v) else (inf, inf)
        for w, v in enumerate(table.lengths)
    )


# --------------------------------------------------------------------------------------
# Shortest words of many pose pairs
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CCShortestSummary:
    """Length and total turning of the shortest CC word of each of ``N`` pose pairs
    (:func:`cc_lengths_and_turning`); the arrays are read-only."""

    length: np.ndarray  #: ``(N,)`` the word's length; ``inf`` where no word joins the pair
    turning: np.ndarray  #: ``(N,)`` the sum of its deflections (radians); ``inf`` likewise
    word_index: np.ndarray  #: ``(N,)`` int, the word's index in :data:`WORDS`; -1 where none


def _pose_rows(name: str, value: Any) -> np.ndarray:
    """``value`` as a finite float array of shape ``(N, 3)`` (rows ``x, y, heading``)."""
    try:
        if isinstance(value, str | bytes):
            raise TypeError
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numeric poses of shape (N, 3), got {value!r}") from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3) of x, y, heading, got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite, got non-finite values")
    return arr


def _pose_pairs(starts: ArrayLike, ends: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    p0, p1 = _pose_rows("starts", starts), _pose_rows("ends", ends)
    if p0.shape != p1.shape:
        raise ValueError(f"starts and ends must have the same shape, got {p0.shape} and {p1.shape}")
    return p0, p1


def _check_word_name(word: Any) -> int | None:
    if word is None:
        return None
    if not isinstance(word, str) or word not in _WORD_ORDER:
        raise ValueError(f"word must be one of {', '.join(WORDS)} or None, got {word!r}")
    return _WORD_ORDER[word]


def _turn_lengths(fam: _TurnFamily, deflection: np.ndarray) -> np.ndarray:
    """The lengths of :meth:`_TurnFamily.turns`, with the elementary paths evaluated only
    where a turn is one (their Fresnel integrals are most of the cost).  Every operation is
    elementwise, so each entry has the bits of the full evaluation."""
    dmin = fam.min_deflection
    full = deflection >= dmin
    length = np.where(full, 2.0 * fam.clothoid_length + (deflection - dmin) / fam.kappa, np.inf)
    length = np.where(deflection == 0.0, fam.two_cx, length)
    small = np.flatnonzero(~full & (deflection != 0.0))
    if small.size:
        cx, cy = fam.center_x, fam.center_y
        if cx.size > 1:  # one geometry per pair (the last axis)
            pair = small % deflection.shape[-1]
            cx, cy = cx[pair], cy[pair]
        _, half, feasible = _elementary_arrays(
            deflection.reshape(-1)[small], cx, cy, fam.sharpness, fam.sharpness_bound
        )
        length.reshape(-1)[small] = np.where(feasible, 2.0 * half, np.inf)
    return length


def _word_rows(p0: np.ndarray, p1: np.ndarray, fam: _TurnFamily) -> tuple[np.ndarray, np.ndarray]:
    """Every word's length and total turning for pose rows ``p0``, ``p1`` ``(N, 3)``.

    :func:`_word_table` with the pairs on the last axis instead of the peaks: ``fam``'s
    arrays have one entry (one geometry for every pair) or ``N`` (one per pair).  The
    operations are the table's, entry by entry, so each pair's numbers are those of
    :func:`cc_words` for it.

    Returns
    -------
    length, turning : ndarray, shape (W, N)
        Rows in :data:`WORDS` order; ``inf`` length where the word does not exist.
    """
    n = p0.shape[0]
    x0, y0, th0 = p0[:, 0], p0[:, 1], p0[:, 2]
    x1, y1, th1 = p1[:, 0], p1[:, 1], p1[:, 2]
    # The table takes the headings' sines and cosines from math; numpy's need not have the
    # same last bit on every platform.
    h0, h1 = th0.tolist(), th1.tolist()
    c0 = np.fromiter(map(math.cos, h0), float, n)
    s0 = np.fromiter(map(math.sin, h0), float, n)
    c1 = np.fromiter(map(math.cos, h1), float, n)
    s1 = np.fromiter(map(math.sin, h1), float, n)
    frame = np.stack([x0, y0, x1, y1, c0, s0, -c1, -s1, -s0, c0, -s1, c1]).reshape(3, 4, 1, n)
    centres = frame[0] + frame[1] * fam.center_x + frame[2] * fam.side_cy
    a, b = centres[:2], centres[2:]  # (x / y, side, N)
    v = (b[:, None] - a[:, :, None]).reshape(2, 4, n)
    dist = np.hypot(v[0], v[1])
    k = _CSC_OFFSET * fam.center_y
    sq = dist * dist - k * k
    tangent = np.sqrt(np.maximum(sq, 0.0))
    straight = tangent - fam.two_cx
    heading = np.arctan2(v[1], v[0]) - np.arctan2(k, tangent)
    vc, dc = v[:, 3::-3], dist[3::-3]
    h = np.sqrt(np.maximum(fam.two_r_sq - 0.25 * dc * dc, 0.0))
    # The table's fallback for coincident end centres, per pair (elsewhere vc / dc).
    apart = dc > 0.0
    safe = np.where(apart, dc, 1.0)
    unit = np.stack([np.where(apart, vc[0] / safe, c0), np.where(apart, vc[1] / safe, s0)])
    a3, b3 = a[:, ::-1, None], b[:, ::-1, None]
    mid = (a3[:, :, 0] + 0.5 * vc)[:, None] + (_SIDES * h) * (unit[::-1] * _NORMAL_SIGNS)[:, None]
    rel = mid - a3.transpose(0, 2, 1, 3)
    h1c = np.arctan2(rel[1], rel[0]) + fam.half_angle
    rel = b3.transpose(0, 2, 1, 3) - mid
    h2c = np.arctan2(rel[1], rel[0]) - fam.half_angle
    turn = th1 - th0
    angles = _ROW_SIGNS * np.concatenate(
        [
            np.broadcast_to(turn, (2, n)),
            heading - th0,
            th1 - heading,
            (h1c - th0).reshape(4, n),
            (h2c - h1c).reshape(4, n),
            (th1 - h2c).reshape(4, n),
        ]
    )
    deflections = _deflections(angles)
    lengths = _turn_lengths(fam, deflections)
    ccc = (lengths[10:14] + lengths[14:18]) + lengths[18:22]
    far_side = ccc[2:] < ccc[:2]
    total = np.empty((len(WORDS), n))
    dx, dy = x1 - x0, y1 - y0
    ahead, lateral = c0 * dx + s0 * dy, -s0 * dx + c0 * dy
    wrapped = math.pi - np.mod(math.pi - turn, _TWO_PI)
    level = (ahead >= 0.0) & (np.abs(wrapped) <= DEGENERATE_TOLERANCE)
    reach = DEGENERATE_TOLERANCE * np.maximum(fam.scale, np.abs(ahead))
    total[0] = np.where(level & (np.abs(lateral) <= reach), ahead, np.inf)
    total[1:3] = np.where(dist[::3] <= fam.degenerate_reach, lengths[:2], np.inf)
    csc = (sq >= fam.tangent_floor) & (straight >= fam.straight_floor) & (dist != 0.0)
    total[3:7] = np.where(csc, np.maximum(straight, 0.0) + (lengths[2:6] + lengths[6:10]), np.inf)
    total[7:9] = np.where(dc <= fam.ccc_reach, np.where(far_side, ccc[2:], ccc[:2]), np.inf)
    # CCWord.turning sums the deflections left to right (0 + d1 + d2 + d3, exact first add).
    turning = np.empty((len(WORDS), n))
    turning[0] = 0.0
    turning[1:3] = deflections[:2]
    turning[3:7] = deflections[2:6] + deflections[6:10]
    d = deflections[_CCC_FIRST_ROW:]  # rows 4 t + 2 side + (0 RLR, 1 LRL)
    turning[7:9] = (np.where(far_side, d[2:4], d[0:2]) + np.where(far_side, d[6:8], d[4:6])) + (
        np.where(far_side, d[10:12], d[8:10])
    )
    return total, turning


def _check_pair_words(word: Any, n: int) -> int | None | np.ndarray:
    """``word`` as :func:`_check_word_name`, or a sequence of ``n`` words (``str`` or None)
    as an ``(n,)`` index array, ``-1`` for None."""
    if word is None or isinstance(word, str | bytes):
        return _check_word_name(word)
    try:
        words = list(word)
    except TypeError:
        return _check_word_name(word)  # raises its error
    if len(words) != n:
        raise ValueError(f"word must be one word, None or a sequence of {n}, got {len(words)}")
    return np.array(
        [-1 if w is None else _check_word_name(w) for w in words], dtype=np.intp
    ).reshape(n)


def _shortest_rows(
    total: np.ndarray, turning: np.ndarray, word: int | None | np.ndarray
) -> CCShortestSummary:
    """Per column the shortest finite word (ties to the earlier word, exactly, like
    :func:`cc_words` then ``min`` by ``(length, WORDS index)``), or only ``word``'s row
    (``word`` an ``(N,)`` index array: per column, ``-1`` for the shortest)."""
    n = total.shape[1]
    cols = np.arange(n)
    if word is None or isinstance(word, np.ndarray):
        # cc_words leaves out non-finite lengths; inf keeps them out of argmin too.
        finite = np.where(np.isfinite(total), total, np.inf)
        index = np.argmin(finite, axis=0) if n else np.zeros(0, dtype=np.intp)
        if word is None:
            total = finite
        else:
            index = np.where(word < 0, index, word)
    else:
        index = np.full(n, word, dtype=np.intp)
    length = total[index, cols]
    found = np.isfinite(length)
    length = np.where(found, length, np.inf)
    turn = np.where(found, turning[index, cols], np.inf)
    index = np.where(found, index, -1)
    for arr in (length, turn, index):
        arr.setflags(write=False)
    return CCShortestSummary(length, turn, index)


def cc_lengths_and_turning(
    starts: ArrayLike, ends: ArrayLike, geometry: CCTurnGeometry, *, word: str | None = None
) -> CCShortestSummary:
    """The shortest CC word of each of many pose pairs under one turn geometry, vectorised.

    The batch form of :func:`cc_words` (as :func:`planner.curves.dubins.lengths_and_turning`
    is of the Dubins words): pair ``i``'s result is that of
    ``min(cc_words(start_i, end_i, geometry), key=lambda w: (w.length, WORDS.index(w.word)))``,
    bit for bit (the same floating-point operations, pair by pair).

    Parameters
    ----------
    starts, ends : array_like, shape (N, 3)
        Pose pairs as rows ``x, y, heading``; finite.
    geometry : CCTurnGeometry
        The turns of every pair (peak curvature ``geometry.kappa_max``), as for
        :func:`cc_words`.
    word : str or None, keyword-only
        One of :data:`WORDS` to measure only that word; None (default) for the shortest.

    Returns
    -------
    CCShortestSummary
        ``length``, ``turning`` (the word's :attr:`CCWord.turning`) and ``word_index``
        (into :data:`WORDS`), each ``(N,)``; ``inf``, ``inf``, ``-1`` where no word (or not
        ``word``) joins the pair.

    Raises
    ------
    ValueError
        On poses that are not finite ``(N, 3)`` arrays of equal shape, a ``geometry`` that
        is not a :class:`CCTurnGeometry` or an unknown ``word``.
    """
    p0, p1 = _pose_pairs(starts, ends)
    fam = _check_geometry(geometry)._family
    w = _check_word_name(word)
    return _shortest_rows(*_word_rows(p0, p1, fam), w)


def cc_lengths_and_turning_at(
    starts: ArrayLike,
    ends: ArrayLike,
    kappa: float | ArrayLike,
    sharpness: float,
    *,
    word: str | None | Sequence[str | None] = None,
) -> CCShortestSummary:
    """:func:`cc_lengths_and_turning` with a peak curvature per pair and one sharpness.

    Pair ``i``'s result is that of ``cc_lengths_and_turning`` (and so of :func:`cc_words`)
    with ``CCTurnGeometry.from_limits(kappa[i], sharpness)``, bit for bit: the turn
    geometries are computed by the same elementwise operations, all at once.

    Parameters
    ----------
    starts, ends : array_like, shape (N, 3)
        Pose pairs as rows ``x, y, heading``; finite.
    kappa : float or array_like, shape (N,)
        Peak curvature of the pair's turns, one for all pairs or one per pair; finite and
        ``> 0``.
    sharpness : float
        Sharpness of every turn's clothoids; finite and ``> 0``.
    word : str, None or sequence of str or None, keyword-only
        As for :func:`cc_lengths_and_turning`, one for all pairs or one per pair (length
        ``N``), so that the scans of several legs' words are one call.

    Returns
    -------
    CCShortestSummary
    """
    p0, p1 = _pose_pairs(starts, ends)
    sigma = _check_positive("sharpness", sharpness)
    n = p0.shape[0]
    w = _check_pair_words(word, n)
    try:
        if isinstance(kappa, str | bytes):
            raise TypeError
        peaks = np.array(kappa, dtype=float)  # a copy: the family makes its arrays read-only
    except (TypeError, ValueError):
        raise ValueError(
            f"kappa must be a number or numbers of shape ({n},), got {kappa!r}"
        ) from None
    single = peaks.ndim == 0
    if single:
        peak = _check_positive("kappa", kappa if isinstance(kappa, bool) else float(peaks))
    elif peaks.shape != (n,):
        raise ValueError(f"kappa must be a number or have shape ({n},), got {peaks.shape}")
    elif not (np.isfinite(peaks) & (peaks > 0.0)).all():
        raise ValueError("kappa must be finite and > 0 for every pair")
    if n == 0:
        return _shortest_rows(np.empty((len(WORDS), 0)), np.empty((len(WORDS), 0)), w)
    # One peak for every pair: its one-member family, whose entries are those of a family
    # of n equal peaks bit for bit (elementwise operations), at a fraction of the cost on
    # large grids (no per-pair centre arrays to gather).
    fam = _single_family(peak, sigma) if single else _TurnFamily.from_peaks(peaks, sigma)
    return _shortest_rows(*_word_rows(p0, p1, fam), w)


def cc_word_path(
    start: Pose, end: Pose, word: str | None, kappa: float, sharpness: float
) -> CCPath:
    """The CC path of ``word`` from ``start`` to ``end`` at the peak curvature ``kappa``.

    Parameters
    ----------
    start, end : Pose
    word : str or None
        One of :data:`WORDS`; None for the shortest word at this peak curvature (ties, exact,
        to the earlier word of :data:`WORDS`).
    kappa : float
        Peak curvature of every turn (``> 0``): its arc's curvature.
    sharpness : float
        Sharpness of the turns' clothoids (``> 0``).

    Returns
    -------
    CCPath
        With ``kappa_max = kappa`` and ``sharpness_max = sharpness``.

    Raises
    ------
    ValueError
        On bad input, or when ``word`` (every word, for None) does not join the poses.
    """
    _check_pose("start", start)
    _check_pose("end", end)
    if word is not None and word not in _WORD_ORDER:
        raise ValueError(f"word must be one of {', '.join(WORDS)} or None, got {word!r}")
    fam = _single_family(
        _check_positive("kappa_max", kappa), _check_positive("sharpness_max", sharpness)
    )
    geo = fam._geometries[0]
    # _shortest_plan over the table's plans: the least finite length of the word (of any
    # word, ties exactly to the earlier one), read off the one-peak table directly.
    table = _word_table_one(start, end, geo._one)
    lengths = [v if math.isfinite(v) else math.inf for v in table.lengths]
    rows = range(len(WORDS)) if word is None else (_WORD_ORDER[word],)
    best = min(rows, key=lambda w: (lengths[w], w))
    plan = table.plan(best) if math.isfinite(lengths[best]) else None
    if plan is None:
        raise ValueError(
            f"no CC word {word or ''} joins {start} to {end} with peak curvature {kappa!r} "
            f"and sharpness {sharpness!r}"
        )
    return CCPath._trusted(_build(start, plan, geo), plan.word, geo.kappa_max, geo.sharpness_max)


def cc_peak_curvatures(kappa_max: float, sharpness_max: float) -> np.ndarray:
    """Peak curvatures of the CC turns :func:`cc_path` tries, ``kappa_max`` first.

    ``kappa_max`` times :data:`PEAK_FRACTIONS`, and ``sqrt(rho sharpness_max)`` for each
    ratio ``rho`` of :data:`PEAK_RATIOS` below ``kappa_max^2 / sharpness_max``.  Either
    ``kappa_max`` has a ratio below :data:`ELEMENTARY_DEFLECTION_LIMIT` or the ratio 4.5 is
    among them; that peak's turns cover every deflection, so some word always exists.

    Returns
    -------
    ndarray, shape (K,)
        Distinct, decreasing, ``<= kappa_max``.
    """
    kappa = _check_positive("kappa_max", kappa_max)
    sigma = _check_positive("sharpness_max", sharpness_max)
    ratio = kappa * kappa / sigma
    peaks = {kappa * f for f in PEAK_FRACTIONS}
    peaks.update(math.sqrt(rho * sigma) for rho in PEAK_RATIOS if rho < ratio)
    return np.array(sorted(peaks, reverse=True))


def cc_turn(
    start: Pose, deflection: float, direction: int, kappa_max: float, sharpness_max: float
) -> CCPath:
    """One CC turn of ``deflection >= 0`` radians (``direction`` +1 left, -1 right)."""
    _check_pose("start", start)
    defl = _check_finite("deflection", deflection)
    if defl < 0.0:
        raise ValueError(f"deflection must be >= 0, got {deflection!r}")
    if direction not in (1, -1):
        raise ValueError(f"direction must be +1 (left) or -1 (right), got {direction!r}")
    geo = CCTurnGeometry.from_limits(kappa_max, sharpness_max)
    elements = _merge(geo.turn_elements(start, defl, direction))
    return CCPath(elements, "L" if direction == 1 else "R", geo.kappa_max, geo.sharpness_max)


@lru_cache(maxsize=_FAMILY_CACHE_SIZE)
def _peak_family(kappa_max: float, sharpness_max: float) -> _TurnFamily:
    """The turns of every peak of :func:`cc_peak_curvatures`: a pure function of the two
    limits (its arrays are read-only), memoised because the heuristics plan hundreds of
    legs under the same limits and the family costs about as much as a word table."""
    return _TurnFamily.from_peaks(cc_peak_curvatures(kappa_max, sharpness_max), sharpness_max)


@lru_cache(maxsize=_FAMILY_CACHE_SIZE)
def _family_of_values(values: tuple[float, ...]) -> _TurnFamily:
    """``_TurnFamily.of`` of the geometry with these field values (read-only arrays, so
    safe to share)."""
    return _TurnFamily.of(CCTurnGeometry(*values))


@lru_cache(maxsize=_FAMILY_CACHE_SIZE)
def _single_family(kappa: float, sharpness: float) -> _TurnFamily:
    """The one-peak family of ``CCTurnGeometry.from_limits(kappa, sharpness)`` (its very
    construction), memoised like :func:`_peak_family` for :func:`cc_word_path`."""
    return _TurnFamily.from_peaks(np.array([kappa]), sharpness)


def _table(
    start: Pose, end: Pose, kappa_max: float, sharpness_max: float
) -> tuple[_WordTable, _TurnFamily]:
    _check_pose("start", start)
    _check_pose("end", end)
    kappa = _check_positive("kappa_max", kappa_max)
    sigma = _check_positive("sharpness_max", sharpness_max)
    fam = _peak_family(kappa, sigma)
    return _word_table(start, end, fam), fam


def cc_candidates(
    start: Pose, end: Pose, kappa_max: float, sharpness_max: float
) -> dict[str, float]:
    """Length of every feasible CC word from ``start`` to ``end`` (word -> length).

    Each word's length is its shortest over the peak curvatures of
    :func:`cc_peak_curvatures`.
    """
    table, _ = _table(start, end, kappa_max, sharpness_max)
    best = table.lengths.min(axis=1)
    return {w: float(v) for w, v in zip(WORDS, best, strict=True) if math.isfinite(v)}


def cc_path(start: Pose, end: Pose, kappa_max: float, sharpness_max: float) -> CCPath:
    """Shortest continuous-curvature Dubins-like path (Fraichard & Scheuer 2004).

    Parameters
    ----------
    start, end : Pose
        Both with zero curvature.
    kappa_max : float
        Curvature bound (``> 0``).
    sharpness_max : float
        Bound on ``|d kappa / d s|`` (``> 0``); full clothoids have exactly this sharpness.

    Returns
    -------
    CCPath
        The shortest feasible word among ``S``, ``L``, ``R`` (degenerate goals),
        ``LSL``, ``LSR``, ``RSL``, ``RSR``, ``RLR``, ``LRL``, over the turns of every peak
        curvature of :func:`cc_peak_curvatures` (arcs at that curvature, clothoids at
        ``sharpness_max``).  Some word always exists (see the module notes).  Its length
        is the least of :func:`cc_candidates` to rounding (the two order the same formulas
        differently; ~1e-15 relative near the origin, ~1e-15 of the coordinates' magnitude
        far from it, where the table rounds relative to the coordinates and this path, built
        from ``end - start``, does not), and its word that one's but for ties (to
        :data:`TIE_TOLERANCE`, broken as there: the earlier word, then the higher peak)
        whose margin is within rounding, and far from the origin but for near-degenerate
        pairs whose tolerance tests the table's rounding flips.
    """
    _check_pose("start", start)
    _check_pose("end", end)
    fam = _peak_family(
        _check_positive("kappa_max", kappa_max), _check_positive("sharpness_max", sharpness_max)
    )
    best = _shortest_cc_plan(start, end, fam)
    if best is None:
        raise ValueError(
            f"cc_path: no CC word joins {start} to {end} with kappa_max {kappa_max!r} and "
            f"sharpness_max {sharpness_max!r}"
        )
    geo = fam._geometries[best.peak]
    return CCPath._trusted(_build(start, best, geo), best.word, float(kappa_max), fam.sharpness)
