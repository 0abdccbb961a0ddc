"""Pythagorean-hodograph (PH) quintics: planar (complex form) and spatial (quaternion form).

Planar PH quintic (Farouki & Neff 1995; Farouki, *Pythagorean-Hodograph Curves*, 2008):
the hodograph is the square of a complex quadratic in Bernstein form,

    r'(t) = w(t)**2,   w(t) = w0 (1-t)**2 + 2 w1 (1-t) t + w2 t**2,

so the parametric speed ``sigma(t) = |w(t)|**2`` is a polynomial (degree 4) and the arc
length ``S(t)`` a polynomial (degree 5).  The control points are

    p1 = p0 + w0**2 / 5,              p2 = p1 + w0 w1 / 5,
    p3 = p2 + (2 w1**2 + w0 w2) / 15, p4 = p3 + w1 w2 / 5,   p5 = p4 + w2**2 / 5,

and the signed curvature is ``kappa = 2 Im(conj(w) w') / |w|**4``.

First-order Hermite data (two poses and end-derivative magnitudes ``(|d0|, |d1|)``) give
``w0 = sqrt(d0)``, ``w2 = ±sqrt(d1)`` and, from the displacement,

    w1 = -3/4 (w0 + w2) ± 1/4 sqrt(120 (p5 - p0) - 15 (d0 + d1) + 10 w0 w2),

four distinct curves; :func:`quintic_hermite` returns the one of least absolute rotation
``integral |kappa| ds`` (Farouki & Neff's "good" interpolant), computed in closed form.

Spatial PH quintic (Farouki, al-Kandari & Sakkalis 2002; Farouki, Giannelli, Manni &
Sestini 2008): ``r'(t) = A(t) i A*(t)`` for a quaternion quadratic ``A(t)``; the end
quaternions carry one free angle each (``phi0``, ``phi2``).
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from typing import Any, overload

import numpy as np
from numpy.typing import ArrayLike

from planner import slsqp
from planner.curves import bezier
from planner.curves.path import as_arc_lengths, register_segment
from planner.geometry import Pose, Pose3

#: Relative tolerance for accepting control points as those of a PH quintic in
#: :meth:`PHQuintic.from_dict`.  Doubles round-trip exactly through JSON, so a genuine PH
#: curve rebuilds its control points to ~1e-15 of their scale; 1e-9 leaves room for control
#: points produced by a solver in a different (but equivalent) arithmetic order, while a
#: generic quintic misses by O(1).
PH_RTOL = 1e-9
#: A principal angle this small between consecutive breakpoints of a monotone piece of
#: ``arg w`` is rounding, not a near-full turn: a monotone parabolic arc of ``w`` that sweeps
#: ``2 pi - a`` has an aspect ratio ~ 1/a, absurd for a path.
SWEEP_ROUNDOFF = 1e-9
#: Two Hermite solutions whose absolute rotations agree to this (relative) are tied; the one
#: with the smoother preimage (least ``integral |w'|**2 dt``) is chosen.  Ties happen for
#: exactly collinear data, where all four solutions are straight and equally long but two
#: of them stop (``w = 0``) on the way.
ROTATION_TIE_RTOL = 1e-9
#: A root of d kappa / dt whose imaginary part is below this is treated as real.  A real
#: double or triple root is perturbed to complex by rounding by up to ~eps**(1/3) ~ 6e-6;
#: including a spurious candidate is harmless (it is only evaluated).
ROOT_IMAG_TOL = 1e-4
#: Extra uniform samples in t for the maximum curvature, a guard next to the critical points.
CURVATURE_GUARD_SAMPLES = 33
#: ``min sigma <= STATIONARY_RTOL (|w0| + |w1| + |w2|)**2``, i.e. ``|w|`` below 1e-12 of its
#: coefficients, is a stop of the curve.  There ``q`` and ``sigma**2`` are both rounding
#: noise, so the computed curvature is 0/0 noise: exactly collinear preimages (the straight
#: Hermite solutions of collinear data that halt on the way) evaluate to ~1e-11 at the
#: samples and to O(1 / scale) next to the stop.  A genuine near-stop that is not collinear
#: has a curvature there many orders of magnitude above any bound.
STATIONARY_RTOL = 1e-24
#: ``shortest_flyable`` searches speeds in ``[SPEED_MIN, SPEED_MAX] * scale`` with
#: ``scale = max(chord, 1 / kappa_max)``: below 0.05 the end tangents are too short to
#: shape the curve, above 10 every branch makes loops far longer than the chord.
SPEED_MIN = 0.05
SPEED_MAX = 10.0
#: Resolution (per speed, log-spaced over the box) of the vectorised scan that seeds
#: ``shortest_flyable``: a factor 1.19 per step.  The scan only has to land next to every
#: basin; the flyable set itself can be far thinner than a cell (a sliver ~1 % wide in
#: ``|d0|`` in the regression case of the tests), which the near-flyable starts catch.
SCAN_GRID = 32
#: Uniform samples in t for the scan's ``max |kappa|``: an under-estimate, used to rank
#: starting points only (every accepted fit is checked with the exact maximum).
SCAN_SAMPLES = 33
#: Scan points with sampled ``max |kappa| / kappa_max <= NEAR_RATIO`` are near-flyable.
#: One cell away from a thin flyable sliver the sampled ratio stayed below 1.3 in the
#: cases examined; a start from a near-flyable point is refined elastically.
NEAR_RATIO = 1.5
#: Starts closer than this (cells, Chebyshev, same branch) to a shorter start share its
#: basin and are dropped; it also bounds how much the number of SLSQP runs grows with the
#: noise of the sampled ratio along flat valleys.
BASIN_CELLS = 2
#: Once a flyable fit is known, a start within this many cells (Chebyshev, same branch) of
#: where an earlier refinement converged is skipped: it lies in a basin already descended
#: (in the random cases examined such runs returned the same fit again).  Before that, every
#: start runs, since each curve seen may become the least-curved answer.
CONVERGED_CELLS = 2
#: Starts are refined in increasing order of their scan length; once a flyable fit of
#: length ``L`` is known, starts longer than ``(1 + BASIN_PRUNE) L`` are skipped.  Every
#: start is a local optimum of the scan, so its basin's optimum lies within about a cell
#: of it, where the length differs by a few percent at most.
BASIN_PRUNE = 0.1
#: At most this many starts are refined (random cases needed at most 13); a plateau of
#: equal lengths (collinear data: straight solutions on every branch) would otherwise make
#: every cell a start.
MAX_REFINEMENTS = 32
#: A fit this close (relative) to the chord, a lower bound on every length, is optimal.
CHORD_RTOL = 1e-12
#: Penalty on the constraint slack ``z`` of the elastic refinement (minimise
#: ``L / scale + penalty z`` subject to ``max |kappa| / kappa_max <= 1 - margin + z``), used
#: from starting points that are not flyable.  The penalty is exact once it exceeds the
#: Lagrange multiplier of the curvature constraint, which is O(1) in these units (both
#: gradients are O(1) in log speeds; observed <= 0.2): 100 is a wide margin.
ELASTIC_PENALTY = 100.0
#: SLSQP stops when the scaled length (~1) changes by less than this: lengths to ~1e-10
#: relative.  Converging runs took at most 50 iterations on 60 random cases (median 8);
#: runs that creep along an almost flat valley of the bound are cut there, still flyable.
FLYABLE_FTOL = 1e-10
FLYABLE_MAXITER = 50
#: Starting points (distinct basins, least sampled curvature first) of the least-curvature
#: search when no basin yields a flyable fit.
LEAST_CURVED_STARTS = 3
#: Components of the exact curvature constraint: ``|kappa|`` at its local maxima on
#: ``[0, 1]``, of which there are at most 7 (5 critical points of ``kappa`` and the ends).
PEAK_SLOTS = 7
#: A stationary point (``w = 0``) has unbounded curvature; the refinement sees this ratio.
_STATIONARY_RATIO = 1e6
#: SLSQP can stop on a failed line search a hair outside the curvature bound (observed:
#: ratio 1 + 2e-8).  Such points, up to this ratio, are projected back onto the bound by
#: Gauss-Newton steps on the violated peaks (quadratic convergence from there).
RESTORE_RATIO = 1e-3
RESTORE_STEPS = 4
#: The optimiser enforces ``max |kappa| <= (1 - margin) kappa_max`` so that the returned fit
#: satisfies the true bound despite the optimiser's constraint tolerance.
FLYABLE_MARGIN = 1e-7


# ---------------------------------------------------------------------------------------
# scalar helpers (cmath, fast)

#: Points of the table of ``S(t)`` that seeds the inverse arc-length Newton iteration.
ARC_LENGTH_TABLE_SIZE = 33


def _to_complex(v: Any, name: str) -> complex:
    if type(v) is complex and cmath.isfinite(v):
        return v  # the constructors' own preimages: skip the general conversion
    if isinstance(v, complex | float | int | np.number) and not isinstance(v, bool):
        z = complex(v)
    else:
        a = np.asarray(v, dtype=float).reshape(-1)
        if a.shape != (2,):
            raise ValueError(f"{name} must be a complex number or [x, y], got {v!r}")
        z = complex(float(a[0]), float(a[1]))
    if not cmath.isfinite(z):
        raise ValueError(f"{name} must be finite, got {v!r}")
    return z


def _phase(z: complex) -> float:
    """``arg z``; unlike ``cmath.phase``, an angle that underflows is 0, not an OverflowError."""
    return math.atan2(z.imag, z.real)


def _arc_length_table(arc_length: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(t, S(t))`` on :data:`ARC_LENGTH_TABLE_SIZE` equally spaced parameters.

    Linear interpolation in it starts Newton within ~1e-4 of the root, so two or three steps
    reach machine precision instead of six or seven.
    """
    t = np.linspace(0.0, 1.0, ARC_LENGTH_TABLE_SIZE)
    return t, arc_length(t)


_B5 = np.array([1.0, 5.0, 10.0, 10.0, 5.0, 1.0])
_B4 = np.array([1.0, 4.0, 6.0, 4.0, 1.0])


def _arc_length_and_speed(
    arc: np.ndarray, speed: np.ndarray, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``S(t)`` and ``sigma(t)`` from their Bernstein coefficients (degrees 5 and 4), by the
    explicit basis on ``[0, 1]`` (as :func:`planner.curves.bezier.evaluate`), sharing the
    powers of ``t`` and ``1 - t``."""
    u = 1.0 - t
    tp = np.empty((t.size, 6))
    up = np.empty((t.size, 6))
    tp[:, 0] = up[:, 5] = 1.0
    tp[:, 1] = t
    up[:, 4] = u
    for k in range(2, 6):
        np.multiply(tp[:, k - 1], t, out=tp[:, k])
        np.multiply(up[:, 6 - k], u, out=up[:, 5 - k])
    return (tp * up) @ (_B5 * arc), (tp[:, :5] * up[:, 1:]) @ (_B4 * speed)


def _inverse_arc_length(curve: Any, s: ArrayLike) -> np.ndarray:
    """``t(s)`` of a planar or spatial PH curve.

    Newton's method on the closed-form ``S(t) - s`` (derivative ``sigma``), seeded by linear
    interpolation in the curve's arc-length table, whose cell around ``s`` is the starting
    bracket; a step that leaves the bracket is replaced by its midpoint (bisection).  Stops
    at a residual of :data:`~planner.curves.bezier.RESIDUAL_ULPS` ulps of the length (what
    ``S`` resolves) or a step of :data:`~planner.curves.bezier.PARAMETER_TOL`.
    """
    ss = as_arc_lengths(s, curve.length)
    # The ends are exact (S(0) = 0, S(1) = length) and the joint checks ask only for them:
    # no arc-length table is built for a curve queried there alone.
    length = float(curve.length)
    if ss.size and np.all((ss == 0.0) | (ss == length)):
        return np.where(ss == 0.0, 0.0, 1.0)
    t_table, s_table = curve._arc_length_table
    arc = curve.arc_length_coefficients
    speed = curve.speed_coefficients
    n = t_table.size
    cell = np.clip(np.searchsorted(s_table, ss, side="right") - 1, 0, n - 2)
    lo = t_table[cell]
    hi = t_table[cell + 1]
    s_lo = s_table[cell]
    width = s_table[cell + 1] - s_lo
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(width > 0.0, (ss - s_lo) / width, 0.0)
    t = lo + np.clip(frac, 0.0, 1.0) * (hi - lo)
    tol = bezier.RESIDUAL_ULPS * np.spacing(max(float(curve.length), float(np.max(s_table))))
    active = np.arange(ss.size)
    for _ in range(bezier.MAX_NEWTON_STEPS):
        ti = t[active]
        value, slope = _arc_length_and_speed(arc, speed, ti)
        f = value - ss[active]
        settled = np.abs(f) <= tol
        below = f < 0.0
        lo_i = np.where(below, ti, lo[active])
        hi_i = np.where(below, hi[active], ti)
        with np.errstate(divide="ignore", invalid="ignore"):
            newton = ti - np.where(slope > 0.0, f / slope, np.inf)
        inside = (newton >= lo_i) & (newton <= hi_i)
        nt = np.where(inside, newton, 0.5 * (lo_i + hi_i))
        done = settled | (np.abs(nt - ti) <= bezier.PARAMETER_TOL) | (hi_i <= lo_i)
        t[active] = np.where(settled, ti, nt)
        lo[active] = lo_i
        hi[active] = hi_i
        active = active[~done]
        if active.size == 0:
            break
    return t


def _roots_in_unit_interval(q2: float, q1: float, q0: float) -> list[float]:
    """Sorted roots in ``(0, 1)`` of ``q2 t**2 + q1 t + q0`` (stable quadratic formula)."""
    roots: list[float] = []
    if q2 == 0.0:
        if q1 != 0.0:
            roots.append(-q0 / q1)
    else:
        disc = q1 * q1 - 4.0 * q2 * q0
        if disc >= 0.0:
            qq = -0.5 * (q1 + math.copysign(math.sqrt(disc), q1))
            roots.append(qq / q2)
            if qq != 0.0:
                roots.append(q0 / qq)
    return sorted(r for r in roots if 0.0 < r < 1.0)


def _absolute_rotation(w0: complex, w1: complex, w2: complex) -> float:
    """Total absolute turning ``integral |kappa| ds`` of the PH quintic with preimage ``w``.

    The tangent angle is ``theta = 2 arg w``, and ``d theta / dt = 2 q(t) / |w|**2`` with the
    quadratic ``q = Im(conj(w) w')``.  Between consecutive roots of ``q`` the angle is
    monotone, so each piece contributes exactly ``|Δ arg w|``: the principal angle between
    its end values, moved by ``2 pi`` when it disagrees with the sign of ``q`` (a monotone
    arc of the parabola ``w(t)`` sweeps less than ``2 pi`` about the origin).
    """
    a = w0
    b = 2.0 * (w1 - w0)
    c = w0 - 2.0 * w1 + w2
    ac = a.conjugate()
    q0 = (ac * b).imag
    q1 = 2.0 * (ac * c).imag
    q2 = (b.conjugate() * c).imag
    total = 0.0
    t_prev = 0.0
    w_prev = w0
    for t in (*_roots_in_unit_interval(q2, q1, q0), 1.0):
        u = 1.0 - t
        w = w0 * (u * u) + w1 * (2.0 * u * t) + w2 * (t * t)
        tm = 0.5 * (t_prev + t)
        qm = q0 + tm * (q1 + tm * q2)
        sweep = _phase(w * w_prev.conjugate())
        if qm > 0.0 and sweep < -SWEEP_ROUNDOFF:
            sweep += 2.0 * math.pi
        elif qm < 0.0 and sweep > SWEEP_ROUNDOFF:
            sweep -= 2.0 * math.pi
        total += abs(sweep)
        t_prev, w_prev = t, w
    return 2.0 * total


def _length(w0: complex, w1: complex, w2: complex) -> float:
    """Closed-form arc length: the mean of the Bernstein coefficients of ``sigma``."""
    s0 = abs(w0) ** 2
    s1 = (w0 * w1.conjugate()).real
    s2 = (2.0 * abs(w1) ** 2 + (w0 * w2.conjugate()).real) / 3.0
    s3 = (w1 * w2.conjugate()).real
    s4 = abs(w2) ** 2
    return (s0 + s1 + s2 + s3 + s4) / 5.0


def _roughness(w0: complex, w1: complex, w2: complex) -> float:
    """``integral_0^1 |w'(t)|**2 dt`` in closed form (``w'`` is linear)."""
    a = w1 - w0
    b = w2 - w1
    return 4.0 * (abs(a) ** 2 + (a * b.conjugate()).real + abs(b) ** 2) / 3.0


def _length_array(w0: np.ndarray, w1: np.ndarray, w2: np.ndarray) -> np.ndarray:
    """:func:`_length` vectorised over arrays of preimage coefficients."""
    return (
        np.abs(w0) ** 2
        + (w0 * np.conjugate(w1)).real
        + (2.0 * np.abs(w1) ** 2 + (w0 * np.conjugate(w2)).real) / 3.0
        + (w1 * np.conjugate(w2)).real
        + np.abs(w2) ** 2
    ) / 5.0


_GUARD_T = np.linspace(0.0, 1.0, CURVATURE_GUARD_SAMPLES)


def _curvature(w0: complex, w1: complex, w2: complex, t: np.ndarray) -> np.ndarray:
    """Signed curvature ``2 Im(conj(w) w') / |w|**4`` at parameters ``t`` (any shape)."""
    u = 1.0 - t
    w = w0 * (u * u) + w1 * (2.0 * u * t) + w2 * (t * t)
    dw = 2.0 * ((w1 - w0) * u + (w2 - w1) * t)
    sigma = w.real**2 + w.imag**2
    return 2.0 * (w.conjugate() * dw).imag / sigma**2


def _max_abs_curvature(w0: complex, w1: complex, w2: complex) -> float:
    """``max |kappa|`` on ``[0, 1]`` over the critical points, the ends and a guard grid."""
    return _max_abs_curvature_at(w0, w1, w2)[0]


def _power_forms(
    w0: complex, w1: complex, w2: complex
) -> tuple[tuple[float, float, float], tuple[float, float, float, float, float]]:
    """Ascending power-basis coefficients of ``q = Im(conj(w) w')`` and ``sigma = |w|**2``.

    Used for root locations only; ``kappa`` itself is evaluated from the Bernstein form.
    """
    a = w0
    b = 2.0 * (w1 - w0)
    c = w0 - 2.0 * w1 + w2
    ac = a.conjugate()
    q = ((ac * b).imag, 2.0 * (ac * c).imag, (b.conjugate() * c).imag)
    s = (
        abs(a) ** 2,
        2.0 * (ac * b).real,
        abs(b) ** 2 + 2.0 * (ac * c).real,
        2.0 * (b.conjugate() * c).real,
        abs(c) ** 2,
    )
    return q, s


@lru_cache(maxsize=16)
def _subdiagonal(degree: int) -> np.ndarray:
    """The companion matrix's constant part: ones below the diagonal (read-only)."""
    return _frozen(np.eye(degree, k=-1))


def companion_eigenvalues(companion: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(real, imag)`` parts of the eigenvalues of a small real matrix.

    LAPACK's ``dgeev`` (balancing, Hessenberg QR; no eigenvectors) called directly: the
    routine behind :func:`numpy.linalg.eigvals`, without its per-call wrapping, which costs
    twice the solve itself for a 5 x 5 companion matrix.
    """
    from scipy.linalg import lapack

    if np.all(np.isfinite(companion)):
        wr, wi, _, _, info = lapack.dgeev(companion, compute_vl=0, compute_vr=0)
        if info == 0:
            return wr, wi
    # Non-finite entries (numpy raises, as it always did) or no convergence.
    r = np.linalg.eigvals(companion)
    return r.real, r.imag


@lru_cache(maxsize=1)
def _dgeev() -> Any:
    """LAPACK's ``dgeev`` (imported on first use, as :func:`companion_eigenvalues` does)."""
    from scipy.linalg import lapack

    return lapack.dgeev


#: :func:`_no_unit_roots` proves a polynomial root-free on ``[0, 1]`` when its Bernstein
#: coefficients all have one sign and are at least this times the sum of the absolute
#: power coefficients ``S`` away from zero.  Sound: the computed Bernstein coefficients
#: err by at most ``(degree + 2) eps S`` (weights at most 1), far below; and a polynomial
#: so proven has ``|p| >= 1e-6 S`` on ``[0, 1]``, so that no root within the root finders'
#: edge allowances (1e-9 outside the interval: ``|p(0)| <= 1e-9 degree S`` there) and no
#: near-real complex pair the eigenvalue path would keep is left out, so the callers see
#: the same candidates as from the eigenvalues.
BERNSTEIN_EXCLUSION_RTOL = 1e-6


def bernstein_weights(degree: int) -> tuple[tuple[float, ...], ...]:
    """The power-to-Bernstein map on ``[0, 1]`` of polynomials of ``degree``: the Bernstein
    coefficients of ``p(t) = sum_j c_j t**j`` are ``b_k = sum_{j <= k} W[k][j] c_j`` with
    ``W[k][j] = C(k, j) / C(degree, j)`` (each weight in ``(0, 1]``).

    Parameters
    ----------
    degree : int
        ``>= 0``.

    Returns
    -------
    tuple of tuple of float
        ``degree + 1`` rows, row ``k`` of length ``k + 1`` (lower triangular).
    """
    if isinstance(degree, bool) or not isinstance(degree, int | np.integer) or degree < 0:
        raise ValueError(f"degree must be an integer >= 0, got {degree!r}")
    return _bernstein_weights(int(degree))


@lru_cache(maxsize=16)
def _bernstein_weights(degree: int) -> tuple[tuple[float, ...], ...]:
    # :func:`bernstein_weights` without the check, for the root-free test's hot path.
    return tuple(
        tuple(math.comb(k, j) / math.comb(degree, j) for j in range(k + 1))
        for k in range(degree + 1)
    )


def _no_unit_roots(coefficients: Sequence[float]) -> bool:
    """True when the polynomial with these ascending power coefficients provably has no
    root in ``[0, 1]``: its Bernstein coefficients on ``[0, 1]`` all share one sign, clear
    of zero by :data:`BERNSTEIN_EXCLUSION_RTOL` (then ``p(t)``, a convex combination of
    them, does too).  False means only "not proven" (the caller finds the roots).

    Private and unchecked (the root finders' hot path; they pass one or more finite or
    non-finite floats): non-finite coefficients give False."""
    c = coefficients
    # The end coefficients are p(0) and p(1): opposite signs (a root inside, the common
    # case) settle it at once.
    at1 = 0.0
    scale = 0.0
    for v in c:
        at1 += v
        scale += abs(v)
    if c[0] * at1 <= 0.0 or not (scale > 0.0 and math.isfinite(scale)):
        return False
    bar = BERNSTEIN_EXCLUSION_RTOL * scale
    sign = 0.0
    for row in _bernstein_weights(len(c) - 1):
        b = 0.0
        for w, v in zip(row, c, strict=False):
            b += w * v
        if b > bar:
            if sign < 0.0:
                return False
            sign = 1.0
        elif b < -bar:
            if sign > 0.0:
                return False
            sign = -1.0
        else:
            return False
    return True


def _unit_root_list(coefficients: Sequence[float]) -> list[float]:
    """Real roots in ``[0, 1]`` (any order) of the polynomial with these ascending
    coefficients, as eigenvalues of its companion matrix.

    Scalar bookkeeping around one LAPACK call: the fitting loops call this tens of times
    per fit, and numpy's per-call overhead on five-element arrays cost more than the
    eigenvalue solve itself.  A polynomial :func:`_no_unit_roots` proves root-free on the
    interval (a third of the calls of a PH plan) skips the call.
    """
    if _no_unit_roots(coefficients):
        return []
    degree = len(coefficients) - 1
    while degree > 0 and coefficients[degree] == 0.0:
        degree -= 1
    if degree == 0:
        return []
    lead = coefficients[degree]
    if degree == 1:
        real = [-coefficients[0] / lead]
    else:
        real = companion_real_roots([-coefficients[degree - 1 - k] / lead for k in range(degree)])
    return [min(max(r, 0.0), 1.0) for r in real if -1e-9 < r < 1.0 + 1e-9]


def companion_real_roots(row: Sequence[float]) -> list[float]:
    """The real eigenvalues (``|imag| <= ROOT_IMAG_TOL``, any order) of the companion matrix
    whose first row is ``row`` (the monic polynomial's negated coefficients, highest
    degree first below the leading one) and whose subdiagonal is ones: the roots of that
    polynomial.  LAPACK's ``dgeev`` is called directly when the row is finite (its
    finiteness test and imports cost as much as the solve for these 5 x 5 to 9 x 9
    matrices), else :func:`companion_eigenvalues`."""
    degree = len(row)
    companion = _subdiagonal(degree).copy()
    companion[0, :] = row
    wr = wi = None
    if all(map(math.isfinite, row)):
        wr, wi, _, _, info = _dgeev()(companion, compute_vl=0, compute_vr=0)
        if info != 0:
            wr = wi = None
    if wr is None:
        # Non-finite entries (numpy raises, as it always did) or no convergence.
        wr, wi = companion_eigenvalues(companion)
    return [r for r, i in zip(wr.tolist(), wi.tolist(), strict=True) if abs(i) <= ROOT_IMAG_TOL]


def unit_interval_roots(coefficients: Sequence[float]) -> np.ndarray:
    """Real roots in ``[0, 1]`` ``(R,)`` of the polynomial with these ascending coefficients
    (:func:`_unit_root_list`: companion eigenvalues, any order, possibly repeated; roots
    within 1e-9 outside the interval are clipped onto it)."""
    return np.array(_unit_root_list(coefficients), dtype=float)


def curvature_critical_parameters(w0: complex, w1: complex, w2: complex) -> np.ndarray:
    """Real roots in ``[0, 1]`` of ``d kappa / dt`` (any order, possibly repeated).

    ``kappa = 2 q / sigma**2`` with ``q = Im(conj(w) w')`` (degree 2) and ``sigma = |w|**2``
    (degree 4), so ``d kappa / dt`` vanishes where ``q' sigma - 2 q sigma'`` (degree 5)
    does.
    """
    return np.array(_critical_parameter_list(w0, w1, w2), dtype=float)


def curvature_critical_coefficients(q: Sequence[Any], s: Sequence[Any]) -> tuple[Any, ...]:
    """Ascending power-basis coefficients of ``q' sigma - 2 q sigma'``, whose roots in
    ``[0, 1]`` are where ``kappa = 2 q / sigma**2`` of a planar PH quintic is stationary.

    Parameters
    ----------
    q : sequence of 3 floats or arrays
        Ascending coefficients of ``q = Im(conj(w) w')``.
    s : sequence of 5 floats or arrays
        Ascending coefficients of ``sigma = |w|**2``.

    Returns
    -------
    tuple of 6
        Elementwise in the inputs (floats, or arrays of one shape): one formula for the
        scalar search here and the batched ones of the PH chain and the verifier.
    """
    (q0, q1, q2), (s0, s1, s2, s3, s4) = q, s
    return (
        q1 * s0 - 2.0 * q0 * s1,
        2.0 * q2 * s0 - q1 * s1 - 4.0 * q0 * s2,
        -3.0 * q1 * s2 - 6.0 * q0 * s3,
        -2.0 * q2 * s2 - 5.0 * q1 * s3 - 8.0 * q0 * s4,
        -4.0 * q2 * s3 - 7.0 * q1 * s4,
        -6.0 * q2 * s4,
    )


def _critical_parameter_list(w0: complex, w1: complex, w2: complex) -> list[float]:
    """:func:`curvature_critical_parameters` as a list."""
    return _unit_root_list(list(curvature_critical_coefficients(*_power_forms(w0, w1, w2))))


def _max_abs_curvature_at(w0: complex, w1: complex, w2: complex) -> tuple[float, float]:
    """``(max |kappa|, t)`` with the parameter ``t`` where it is attained.

    Candidates: the critical points of ``kappa``, the guard grid and the stationary points
    of ``sigma``.  A stop (``w = 0``, at a minimum of ``sigma``) has no curvature bound and
    counts as infinite, also when rounding hides it (:data:`STATIONARY_RTOL`).
    """
    _, (_, s1, s2, s3, s4) = _power_forms(w0, w1, w2)
    slow = np.array(_unit_root_list([s1, 2.0 * s2, 3.0 * s3, 4.0 * s4]), dtype=float)
    if slow.size:
        # |w|**2 from the Bernstein form: its rounding is relative to |w|, not to sigma's
        # power coefficients.
        u = 1.0 - slow
        sigma = np.abs(w0 * (u * u) + w1 * (2.0 * u * slow) + w2 * (slow * slow)) ** 2
        i = int(np.argmin(sigma))
        if sigma[i] <= STATIONARY_RTOL * (abs(w0) + abs(w1) + abs(w2)) ** 2:
            return math.inf, float(slow[i])
    t = np.concatenate([_GUARD_T, curvature_critical_parameters(w0, w1, w2), slow])
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.abs(_curvature(w0, w1, w2, t))
    # A sample exactly at a stop gives 0/0.
    k = np.where(np.isnan(k), np.inf, k)
    i = int(np.argmax(k))
    return float(k[i]), float(t[i])


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a)
    a.setflags(write=False)
    return a


def _unit_parameters(t: ArrayLike) -> np.ndarray:
    tt = np.atleast_1d(np.asarray(t, dtype=float))
    if tt.ndim != 1 or not np.all(np.isfinite(tt)):
        raise ValueError(f"parameters t must be a finite scalar or 1-D array, got {t!r}")
    return tt


# ---------------------------------------------------------------------------------------
# planar PH quintic


@dataclass(frozen=True)
class PHQuintic:
    """Planar PH quintic ``r'(t) = w(t)**2``, a :class:`~planner.curves.path.Path` in arc length.

    Parameters
    ----------
    w0, w1, w2 : complex
        Bernstein coefficients of the quadratic preimage ``w(t)``.  ``w0`` and ``w2`` must
        be non-zero (they fix the end tangents).
    p0 : complex or [x, y]
        Start point (stored as a complex number).

    Notes
    -----
    Parametric queries (``point``, ``hodograph``, ``parametric_speed``, ``curvature_at``,
    ``arc_length``) take ``t`` in ``[0, 1]``; the Path protocol (``poses``, ``curvature``)
    takes arc length ``s`` and maps it through :meth:`parameter_at`.
    """

    w0: complex
    w1: complex
    w2: complex
    p0: complex = 0j

    def __post_init__(self) -> None:
        for name in ("w0", "w1", "w2", "p0"):
            object.__setattr__(self, name, _to_complex(getattr(self, name), f"PHQuintic.{name}"))
        if self.w0 == 0 or self.w2 == 0:
            raise ValueError(
                "PHQuintic.w0 and PHQuintic.w2 must be non-zero (a zero end derivative leaves "
                f"the end heading undefined), got w0={self.w0!r}, w2={self.w2!r}"
            )

    # -- coefficient forms -------------------------------------------------------------

    @property
    def preimage(self) -> tuple[complex, complex, complex]:
        """``(w0, w1, w2)``."""
        return (self.w0, self.w1, self.w2)

    @cached_property
    def hodograph_coefficients(self) -> np.ndarray:
        """Complex Bernstein coefficients ``(5,)`` of ``r'(t) = w(t)**2`` (degree 4)."""
        w0, w1, w2 = self.w0, self.w1, self.w2
        return _frozen(
            np.array([w0 * w0, w0 * w1, (2.0 * w1 * w1 + w0 * w2) / 3.0, w1 * w2, w2 * w2])
        )

    @cached_property
    def control_points(self) -> np.ndarray:
        """Bézier control points ``(6, 2)`` (read-only)."""
        z = self.p0 + np.concatenate([[0.0], np.cumsum(self.hodograph_coefficients)]) / 5.0
        return _frozen(np.column_stack([z.real, z.imag]))

    @cached_property
    def speed_coefficients(self) -> np.ndarray:
        """Bernstein coefficients ``(5,)`` of the parametric speed ``sigma = |w|**2``."""
        w0, w1, w2 = self.w0, self.w1, self.w2
        return _frozen(
            np.array(
                [
                    abs(w0) ** 2,
                    (w0 * w1.conjugate()).real,
                    (2.0 * abs(w1) ** 2 + (w0 * w2.conjugate()).real) / 3.0,
                    (w1 * w2.conjugate()).real,
                    abs(w2) ** 2,
                ]
            )
        )

    @cached_property
    def arc_length_coefficients(self) -> np.ndarray:
        """Bernstein coefficients ``(6,)`` of ``S(t) = integral_0^t sigma`` (degree 5)."""
        return _frozen(bezier.antiderivative(self.speed_coefficients))

    @property
    def speeds(self) -> tuple[float, float]:
        """End-derivative magnitudes ``(|r'(0)|, |r'(1)|) = (|w0|**2, |w2|**2)``."""
        return (abs(self.w0) ** 2, abs(self.w2) ** 2)

    @cached_property
    def length(self) -> float:
        """Arc length in closed form."""
        return _length(self.w0, self.w1, self.w2)

    @cached_property
    def absolute_rotation(self) -> float:
        """Total absolute turning ``integral |kappa| ds`` (radians), in closed form."""
        return _absolute_rotation(self.w0, self.w1, self.w2)

    # -- parametric queries ------------------------------------------------------------

    def _w(self, t: np.ndarray) -> np.ndarray:
        u = 1.0 - t
        return self.w0 * (u * u) + self.w1 * (2.0 * u * t) + self.w2 * (t * t)

    def _dw(self, t: np.ndarray) -> np.ndarray:
        return 2.0 * ((self.w1 - self.w0) * (1.0 - t) + (self.w2 - self.w1) * t)

    def point(self, t: ArrayLike) -> np.ndarray:
        """Points ``(N, 2)`` at parameters ``t`` ``(N,)``."""
        return bezier.evaluate(self.control_points, _unit_parameters(t))

    def hodograph(self, t: ArrayLike) -> np.ndarray:
        """``r'(t) = w(t)**2`` as ``(N, 2)``."""
        h = self._w(_unit_parameters(t)) ** 2
        return np.column_stack([h.real, h.imag])

    def parametric_speed(self, t: ArrayLike) -> np.ndarray:
        """``sigma(t) = |w(t)|**2 = |r'(t)|``, shape ``(N,)``."""
        w = self._w(_unit_parameters(t))
        return w.real**2 + w.imag**2

    def curvature_at(self, t: ArrayLike) -> np.ndarray:
        """Signed curvature ``2 Im(conj(w) w') / |w|**4`` at parameters ``t``: ``(N,)``."""
        tt = _unit_parameters(t)
        w = self._w(tt)
        sigma = w.real**2 + w.imag**2
        return 2.0 * (w.conjugate() * self._dw(tt)).imag / sigma**2

    def heading_at(self, t: ArrayLike) -> np.ndarray:
        """Tangent angle ``arg(w**2)`` in ``(-pi, pi]`` at parameters ``t``: ``(N,)``."""
        return np.angle(self._w(_unit_parameters(t)) ** 2)

    def arc_length(self, t: ArrayLike) -> np.ndarray:
        """``S(t)`` (polynomial of degree 5, closed form) at parameters ``t``: ``(N,)``."""
        return bezier.evaluate(self.arc_length_coefficients, _unit_parameters(t))

    def parameter_at(self, s: ArrayLike) -> np.ndarray:
        """Inverse arc length ``t(s)`` ``(N,)``, for ``s`` in ``[0, length]``.

        Newton's method on the polynomial ``S(t) - s`` (derivative ``sigma``) with a
        bisection safeguard; converges to a few ulps of ``t``.
        """
        return _inverse_arc_length(self, s)

    @cached_property
    def _arc_length_table(self) -> tuple[np.ndarray, np.ndarray]:
        return _arc_length_table(self.arc_length)

    def poses_and_curvature(self, s: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Poses ``(N, 3)`` and signed curvature ``(N,)`` at arc lengths ``s``.

        The same values as :meth:`poses` and :meth:`curvature`, sharing one inverse
        arc-length map (the verifier asks for both at once).
        """
        t = self.parameter_at(s)
        w = self._w(t)
        out = np.empty((t.size, 3))
        out[:, :2] = bezier.evaluate(self.control_points, t)
        out[:, 2] = np.angle(w**2)
        sigma = w.real**2 + w.imag**2
        kappa = 2.0 * (w.conjugate() * self._dw(t)).imag / sigma**2
        return out, kappa

    @cached_property
    def max_curvature(self) -> float:
        """``max |kappa(t)|`` over ``t`` in ``[0, 1]``, from the critical points.

        ``kappa = 2 q / sigma**2`` with ``q = Im(conj(w) w')`` (degree 2), so
        ``d kappa / dt`` vanishes where ``q' sigma - 2 q sigma'`` (degree 5) does.  Its real
        roots in ``[0, 1]`` and the end points are the candidates (plus a uniform guard
        grid, and the minima of ``sigma``); ``|kappa|`` is evaluated there in Bernstein
        form.  At a critical point a root error ``δ`` changes ``|kappa|`` by ``O(δ**2)``
        only.  A curve that stops (``w(t) = 0``, to :data:`STATIONARY_RTOL`) has no
        curvature bound: ``inf``.
        """
        return _max_abs_curvature(self.w0, self.w1, self.w2)

    # -- Path protocol -----------------------------------------------------------------

    @property
    def start(self) -> Pose:
        return Pose(self.p0.real, self.p0.imag, _phase(self.w0 * self.w0))

    @property
    def end(self) -> Pose:
        p = self.control_points[5]
        return Pose(float(p[0]), float(p[1]), _phase(self.w2 * self.w2))

    def poses(self, s: ArrayLike) -> np.ndarray:
        t = self.parameter_at(s)
        out = np.empty((t.size, 3))
        out[:, :2] = bezier.evaluate(self.control_points, t)
        out[:, 2] = np.angle(self._w(t) ** 2)
        return out

    def curvature(self, s: ArrayLike) -> np.ndarray:
        return self.curvature_at(self.parameter_at(s))

    # -- serialisation -----------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        return {"type": "ph_quintic", "control_points": self.control_points.tolist()}

    @classmethod
    def from_control_points(cls, control_points: ArrayLike) -> PHQuintic:
        """Recover the preimage from control points ``(6, 2)``; ``ValueError`` if not PH.

        ``w0 = sqrt(h0)`` and ``w1 = h1 / w0`` from the first two hodograph coefficients
        ``h_k = 5 (p_{k+1} - p_k)``; ``w2 = ±sqrt(h4)`` with the sign that fits ``h2, h3``.
        The curve rebuilt from ``(w0, w1, w2)`` must reproduce every control point to
        :data:`PH_RTOL` of the hodograph scale.
        """
        cp = np.asarray(control_points, dtype=float)
        if cp.shape != (6, 2) or not np.all(np.isfinite(cp)):
            raise ValueError(
                f"PHQuintic control_points must be 6 finite [x, y] points, got shape {cp.shape}"
            )
        z = cp[:, 0] + 1j * cp[:, 1]
        h = 5.0 * np.diff(z)
        if h[0] == 0 or h[4] == 0:
            raise ValueError(
                "PHQuintic control_points: p1 == p0 or p5 == p4 (zero end derivative), "
                "so the end heading is undefined"
            )
        w0 = cmath.sqrt(complex(h[0]))
        w1 = complex(h[1]) / w0
        r = cmath.sqrt(complex(h[4]))

        def misfit(w2: complex) -> float:
            return abs(w1 * w2 - h[3]) + abs((2.0 * w1 * w1 + w0 * w2) / 3.0 - h[2])

        w2 = r if misfit(r) <= misfit(-r) else -r
        curve = cls(w0, w1, w2, complex(z[0]))
        scale = float(np.max(np.abs(h)))
        # Differences of large coordinates carry their rounding into h.
        tol = PH_RTOL * scale + 16.0 * np.finfo(float).eps * float(np.max(np.abs(cp)))
        err = float(np.max(np.abs(curve.control_points - cp)))
        if err > tol:
            raise ValueError(
                "PHQuintic control_points are not those of a PH quintic: the closest PH "
                f"curve misses them by {err:.3g} (tolerance {tol:.3g})"
            )
        return curve

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PHQuintic:
        if d.get("type", "ph_quintic") != "ph_quintic":
            raise ValueError(f"PHQuintic.from_dict needs type 'ph_quintic', got {d.get('type')!r}")
        if "control_points" not in d:
            raise ValueError("PHQuintic.from_dict needs key 'control_points' (6 [x, y] points)")
        return cls.from_control_points(d["control_points"])


register_segment("ph_quintic", PHQuintic.from_dict)


# ---------------------------------------------------------------------------------------
# planar Hermite interpolation


def _hermite_data(
    start: Pose, end: Pose, speeds: Sequence[float] | None
) -> tuple[complex, complex, complex, complex]:
    """``(p0, dp, d0, d1)``: start point, displacement and end derivatives (complex)."""
    if not isinstance(start, Pose) or not isinstance(end, Pose):
        raise ValueError(f"start and end must be Pose, got {type(start)!r}, {type(end)!r}")
    p0 = complex(start.x, start.y)
    dp = complex(end.x, end.y) - p0
    if speeds is None:
        chord = abs(dp)
        if chord == 0.0:
            raise ValueError(
                "speeds default to the chord length, which is 0 (start and end coincide); "
                "pass speeds=(|d0|, |d1|)"
            )
        a = b = chord
    else:
        if len(speeds) != 2:
            raise ValueError(f"speeds must be (|d0|, |d1|), got {speeds!r}")
        a, b = float(speeds[0]), float(speeds[1])
        if not (math.isfinite(a) and math.isfinite(b) and a > 0.0 and b > 0.0):
            raise ValueError(f"speeds must be finite and > 0, got {speeds!r}")
    return (
        p0,
        dp,
        a * cmath.exp(1j * start.heading),
        b * cmath.exp(1j * end.heading),
    )


def _hermite_preimages(
    start: Pose, end: Pose, speeds: Sequence[float] | None
) -> tuple[complex, list[tuple[complex, complex, complex]]]:
    p0, dp, d0, d1 = _hermite_data(start, end, speeds)
    w0 = math.sqrt(abs(d0)) * cmath.exp(0.5j * start.heading)
    w2p = math.sqrt(abs(d1)) * cmath.exp(0.5j * end.heading)
    out = []
    for w2 in (w2p, -w2p):
        root = cmath.sqrt(120.0 * dp - 15.0 * (d0 + d1) + 10.0 * w0 * w2)
        for sign in (1.0, -1.0):
            out.append((w0, -0.75 * (w0 + w2) + 0.25 * sign * root, w2))
    return p0, out


def quintic_hermite_solutions(
    start: Pose, end: Pose, speeds: Sequence[float] | None = None
) -> tuple[PHQuintic, PHQuintic, PHQuintic, PHQuintic]:
    """All four PH quintics interpolating the poses and end-derivative magnitudes.

    Parameters
    ----------
    start, end : Pose
    speeds : (float, float), optional
        ``(|r'(0)|, |r'(1)|)``; both default to the chord length.

    Returns
    -------
    tuple of four PHQuintic
        Ordered by the sign of ``w2`` (``+sqrt(d1)`` first) and then of the square root in
        ``w1`` (``+`` first).
    """
    p0, pre = _hermite_preimages(start, end, speeds)
    return tuple(PHQuintic(w0, w1, w2, p0) for w0, w1, w2 in pre)  # type: ignore[return-value]


def quintic_hermite(start: Pose, end: Pose, speeds: Sequence[float] | None = None) -> PHQuintic:
    """The PH quintic Hermite interpolant of least absolute rotation.

    Parameters
    ----------
    start, end : Pose
        End poses; the curve starts at ``start`` with heading ``start.heading`` and ends at
        ``end`` with heading ``end.heading``.
    speeds : (float, float), optional
        End-derivative magnitudes ``(|d0|, |d1|)``; both default to the chord length.

    Returns
    -------
    PHQuintic
        Of the four interpolants, the one minimising ``integral |kappa| ds`` (ties, within
        :data:`ROTATION_TIE_RTOL`, go to the least ``integral |w'|**2 dt``).
    """
    p0, pre = _hermite_preimages(start, end, speeds)
    best = pre[0]
    best_rot, best_roughness = _absolute_rotation(*best), _roughness(*best)
    for w in pre[1:]:
        rot = _absolute_rotation(*w)
        tie = ROTATION_TIE_RTOL * (1.0 + best_rot)
        if rot < best_rot - tie:
            best, best_rot, best_roughness = w, rot, _roughness(*w)
        elif rot <= best_rot + tie:
            roughness = _roughness(*w)
            if roughness < best_roughness:
                best, best_rot, best_roughness = w, min(rot, best_rot), roughness
    return PHQuintic(best[0], best[1], best[2], p0)


# ---------------------------------------------------------------------------------------
# shortest flyable PH quintic


@dataclass(frozen=True)
class PHFlyableFit:
    """Result of :func:`shortest_flyable`.

    Attributes
    ----------
    curve : PHQuintic
        The shortest flyable fit found, or (when ``feasible`` is False) the fit of least
        maximum curvature found.
    max_curvature_ratio : float
        ``curve.max_curvature / kappa_max``.
    feasible : bool
        ``max_curvature_ratio <= 1``.
    """

    curve: PHQuintic
    max_curvature_ratio: float
    feasible: bool


#: The four Hermite branches as ``(sign of w2, side of the square root in w1)``, in the
#: order of :func:`quintic_hermite_solutions`.
_BRANCHES = ((1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0))


@dataclass(frozen=True)
class _HermiteFamily:
    """Hermite data of :func:`shortest_flyable`: two poses, speeds left free.

    Speeds enter as ``x = log(speeds / scale)``; a branch is fixed by the sign of ``w2`` and
    by continuity of the square root in ``w1``, taken on the side of a reference ``ref``
    (``Re(root conj(ref)) >= 0``) so that it does not jump across the principal branch cut
    as the speeds vary.
    """

    p0: complex
    dp: complex
    h0: float
    h1: float
    scale: float


@dataclass(frozen=True)
class _Scan:
    """The vectorised scan of :func:`shortest_flyable` over log speeds and branches.

    ``ratio``, ``length`` and ``root`` have shape ``(4, SCAN_GRID, SCAN_GRID)``: branch,
    index of ``x0 = log(|d0| / scale)`` and of ``x1`` in ``grid``.  ``ratio`` is the sampled
    ``max |kappa| / kappa_max`` (an under-estimate) wherever it can be at most
    :data:`NEAR_RATIO`, ``root`` the square root in ``w1``.  Elsewhere (``~exact``) it holds
    the maximum over the :data:`SCAN_BOUND_STEP`-th samples only, a lower bound above
    :data:`NEAR_RATIO`, which every use of the scan's near-flyable cells (:func:`_starts`)
    treats as the sampled value would; :func:`_complete_ratio` fills in the rest.
    """

    grid: np.ndarray
    ratio: np.ndarray
    length: np.ndarray
    root: np.ndarray
    exact: np.ndarray
    coefficients_q: np.ndarray  # (3, 4 * SCAN_GRID**2), columns in the order of ratio
    coefficients_s: np.ndarray  # (5, 4 * SCAN_GRID**2)
    kappa_max: float


#: The scan first samples ``|kappa|`` at every ``SCAN_BOUND_STEP``-th of its parameters
#: (9 of 33): their maximum is a lower bound on the sampled one, and the cells where it
#: exceeds :data:`NEAR_RATIO` (~95 % of them on the plans' legs) are neither flyable nor
#: near-flyable whatever the other samples give, so only the rest are sampled in full.
SCAN_BOUND_STEP = 4


@lru_cache(maxsize=4)
def _scan_constants(
    lo: float, hi: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The scan's grid of log speeds and its power-basis matrices at the bound's sample
    parameters and at the other sample parameters (read-only)."""
    t = np.linspace(0.0, 1.0, SCAN_SAMPLES)
    bound = np.zeros(SCAN_SAMPLES, dtype=bool)
    bound[::SCAN_BOUND_STEP] = True
    return (
        _frozen(np.linspace(lo, hi, SCAN_GRID)),
        _frozen(np.vander(t[bound], 3, increasing=True)),
        _frozen(np.vander(t[bound], 5, increasing=True)),
        _frozen(np.vander(t[~bound], 3, increasing=True)),
        _frozen(np.vander(t[~bound], 5, increasing=True)),
    )


def _sampled_ratio(
    vq: np.ndarray, vs: np.ndarray, cq: np.ndarray, cs: np.ndarray, kappa_max: float
) -> np.ndarray:
    """``max |kappa| / kappa_max`` over the sample parameters of the power-basis rows
    ``vq (T, 3)`` and ``vs (T, 5)``, for the columns ``cq (3, M)`` (of ``q``) and ``cs (5,
    M)`` (of ``sigma``); ``inf`` where a sample is 0/0 (a stop)."""
    q = vq @ cq
    sigma = vs @ cs
    with np.errstate(divide="ignore", invalid="ignore"):
        # In place: these (samples, cells) arrays dominate the scan.
        np.multiply(sigma, sigma, out=sigma)
        np.divide(q, sigma, out=q)
        kappa = np.abs(q, out=q).max(axis=0) * 2.0
    return np.where(np.isnan(kappa), np.inf, kappa) / kappa_max


def _scan(family: _HermiteFamily, kappa_max: float, lo: float, hi: float) -> _Scan:
    """Curvature and length on a log-spaced grid of speeds, all branches at once.

    ``q = Im(conj(w) w')`` and ``sigma = |w|**2`` are formed per candidate in power form and
    evaluated at the sample parameters by matrix products, first at the bound's samples
    (:data:`SCAN_BOUND_STEP`) for every cell, then at the others for the cells that may be
    near-flyable.  The maximum over all samples is that of the two maxima, hence the same
    however the samples are split.  What does not depend on the branch (the speeds, ``w0``,
    the square root per sign of ``w2`` and the length's terms without ``w1``) is formed
    once, per grid axis where it depends on one speed only; the branches are stacked in the
    arrays' first axis.
    """
    n = SCAN_GRID
    grid, vq_bound, vs_bound, vq_rest, vs_rest = _scan_constants(lo, hi)
    shape = (len(_BRANCHES), n, n)
    # The speeds, w0 and the square root (one per sign of w2) are shared by the branches;
    # each branch takes the root on its side (_HermiteFamily), the imaginary part deciding
    # exactly on the dividing line so that the two sides always give the two distinct roots.
    speeds = family.scale * np.exp(grid)
    sa = speeds[:, None]
    sb = speeds[None, :]
    w0_axis = np.sqrt(speeds) * cmath.exp(0.5j * family.h0)
    w0 = np.broadcast_to(w0_axis[:, None], (n, n)).reshape(-1)
    sqrt_b = np.sqrt(speeds)
    half1 = cmath.exp(0.5j * family.h1)
    chord_term = (
        120.0 * family.dp - 15.0 * (sa * cmath.exp(1j * family.h0) + sb * cmath.exp(1j * family.h1))
    ).reshape(-1)
    w0_norm = np.abs(w0) ** 2
    radicals = {}
    for w2_sign in {b[0] for b in _BRANCHES}:
        w2_axis = w2_sign * sqrt_b * half1
        w2 = np.broadcast_to(w2_axis[None, :], (n, n)).reshape(-1)
        radicals[w2_sign] = (w2, np.sqrt(chord_term + 10.0 * w0 * w2))
    # (branch, cell) arrays.
    w2 = np.stack([radicals[w2_sign][0] for w2_sign, _ in _BRANCHES])
    r = np.stack([radicals[w2_sign][1] * side for w2_sign, side in _BRANCHES])
    flip = (r.real < 0.0) | ((r.real == 0.0) & (r.imag < 0.0))
    sides = np.array([side for _, side in _BRANCHES])[:, None]
    r = np.where(flip, -r, r) * sides
    w1 = -0.75 * (w0 + w2) + 0.25 * r
    a = w0
    b = 2.0 * (w1 - w0)
    c = w0 - 2.0 * w1 + w2
    ab = np.conjugate(a) * b
    ac = np.conjugate(a) * c
    bc = np.conjugate(b) * c
    # (coefficient, branch, cell): the columns of one coefficient are contiguous.
    cells = len(_BRANCHES) * n * n
    coefficients_q = np.empty((3, len(_BRANCHES), n * n))
    coefficients_q[0] = ab.imag
    np.multiply(ac.imag, 2.0, out=coefficients_q[1])
    coefficients_q[2] = bc.imag
    coefficients_s = np.empty((5, len(_BRANCHES), n * n))
    coefficients_s[0] = w0_norm
    np.multiply(ab.real, 2.0, out=coefficients_s[1])
    coefficients_s[2] = np.abs(b) ** 2 + 2.0 * ac.real
    np.multiply(bc.real, 2.0, out=coefficients_s[3])
    coefficients_s[4] = np.abs(c) ** 2
    cq = coefficients_q.reshape(3, cells)
    cs = coefficients_s.reshape(5, cells)
    ratio = _sampled_ratio(vq_bound, vs_bound, cq, cs, kappa_max)
    exact = ratio <= NEAR_RATIO
    if np.any(exact):
        rest = _sampled_ratio(vq_rest, vs_rest, cq[:, exact], cs[:, exact], kappa_max)
        ratio[exact] = np.maximum(ratio[exact], rest)
    # _length_array, its terms added in its order.
    length = (
        (
            w0_norm
            + (w0 * np.conjugate(w1)).real
            + (2.0 * np.abs(w1) ** 2 + (w0 * np.conjugate(w2)).real) / 3.0
            + (w1 * np.conjugate(w2)).real
            + np.abs(w2) ** 2
        )
        / 5.0
    ).reshape(shape)
    return _Scan(
        grid,
        ratio.reshape(shape),
        length,
        r.reshape(shape),
        exact.reshape(shape),
        cq,
        cs,
        kappa_max,
    )


def _complete_ratio(scan: _Scan) -> np.ndarray:
    """The sampled ``max |kappa| / kappa_max`` of every cell of ``scan`` (``(4, SCAN_GRID,
    SCAN_GRID)``, a new array): :attr:`_Scan.ratio` with its lower bounds replaced."""
    ratio = scan.ratio.reshape(-1).copy()
    missing = ~scan.exact.reshape(-1)
    if np.any(missing):
        _, _, _, vq_rest, vs_rest = _scan_constants(float(scan.grid[0]), float(scan.grid[-1]))
        rest = _sampled_ratio(
            vq_rest,
            vs_rest,
            scan.coefficients_q[:, missing],
            scan.coefficients_s[:, missing],
            scan.kappa_max,
        )
        ratio[missing] = np.maximum(ratio[missing], rest)
    return ratio.reshape(scan.ratio.shape)


@dataclass(frozen=True)
class _Start:
    """A starting point of the refinement: scan cell ``(i, j)`` on ``branch``."""

    length: float  # sampled length at the cell, the order of refinement
    branch: int
    i: int
    j: int


def _neighbourhood_minimum(a: np.ndarray) -> np.ndarray:
    """Minimum over each cell's 3 x 3 neighbourhood in the last two axes (cells beyond the
    edge left out: ``scipy.ndimage.minimum_filter`` with ``mode="nearest"``, whose
    replicated edge cells change no minimum), by shifted views."""
    rows = a.copy()
    np.minimum(rows[..., 1:, :], a[..., :-1, :], out=rows[..., 1:, :])
    np.minimum(rows[..., :-1, :], a[..., 1:, :], out=rows[..., :-1, :])
    out = rows.copy()
    np.minimum(out[..., 1:], rows[..., :-1], out=out[..., 1:])
    np.minimum(out[..., :-1], rows[..., 1:], out=out[..., :-1])
    return out


def _starts(scan: _Scan) -> list[_Start]:
    """Starting points of the refinement, shortest first.

    Per branch, the grid's own local optima (over 3 x 3 neighbourhoods): the local minima
    of the length among the sampled-flyable points and among the near-flyable points
    (``ratio <= NEAR_RATIO``), and the local minima of the sampled ratio among the
    near-flyable points (a flyable set thinner than a cell surrounds a local minimum of the
    maximum curvature).  A start within ``BASIN_CELLS`` (Chebyshev) of a shorter one on the
    same branch is dropped: the two share a basin.
    """
    n = SCAN_GRID
    ratio, length = scan.ratio, scan.length
    near = ratio <= NEAR_RATIO
    found = np.zeros(ratio.shape, dtype=bool)
    for mask in (ratio <= 1.0, near):
        masked = np.where(mask, length, np.inf)
        found |= mask & (masked <= _neighbourhood_minimum(masked))
    found |= near & (ratio <= _neighbourhood_minimum(ratio))
    # Shortest first, ties by (branch, flat index); a start blocks its basin's cells.
    cells = np.flatnonzero(found)
    cells = cells[np.lexsort((cells, length.reshape(-1)[cells]))]
    blocked = np.zeros(ratio.shape, dtype=bool)
    starts: list[_Start] = []
    for c in cells.tolist():
        k, f = divmod(c, n * n)
        i, j = divmod(f, n)
        if blocked[k, i, j]:
            continue
        starts.append(_Start(float(length[k, i, j]), k, i, j))
        if len(starts) == MAX_REFINEMENTS:
            break
        blocked[
            k,
            max(0, i - BASIN_CELLS) : i + BASIN_CELLS + 1,
            max(0, j - BASIN_CELLS) : j + BASIN_CELLS + 1,
        ] = True
    return starts


class _BranchModel:
    """Length and curvature peaks on one branch as functions of ``x = log(speeds / scale)``,
    with exact gradients, for SLSQP, and exact Hessians (:meth:`second_order`) for the
    Newton refinement.

    The curvature constraint is the exact one: ``|kappa| / kappa_max`` at every local
    maximum of ``|kappa|`` on ``[0, 1]`` (among the critical points of ``kappa`` and the
    ends), sorted in decreasing order and padded with zeros to ``PEAK_SLOTS``.  Sorting keeps
    each component continuous where peaks trade places.  By the envelope theorem a peak's
    gradient is the partial derivative at fixed ``t``.  Evaluations are cached for the last
    ``x`` (SLSQP asks for objective, constraints and their gradients at the same point);
    they are plain Python floats, arrays are only built on request.
    """

    def __init__(
        self, family: _HermiteFamily, w2_sign: float, ref: complex, kappa_max: float
    ) -> None:
        self.family = family
        self.ref = ref
        self.kappa_max = kappa_max
        self.e0 = cmath.exp(1j * family.h0)
        self.e1 = cmath.exp(1j * family.h1)
        self.u0 = cmath.exp(0.5j * family.h0)
        self.u2 = w2_sign * cmath.exp(0.5j * family.h1)
        self.lo, self.hi = math.log(SPEED_MIN), math.log(SPEED_MAX)
        self._key: tuple[float, float] | None = None
        self._arrays: tuple[np.ndarray, np.ndarray] | None = None

    def _coefficients(
        self, x0: float, x1: float
    ) -> tuple[float, float, complex, complex, complex, complex]:
        """``(|d0|, |d1|, w0, w1, w2, root)`` at log speeds ``(x0, x1)`` (within the box)."""
        f = self.family
        a = f.scale * math.exp(x0)
        b = f.scale * math.exp(x1)
        w0 = math.sqrt(a) * self.u0
        w2 = math.sqrt(b) * self.u2
        root = cmath.sqrt(120.0 * f.dp - 15.0 * (a * self.e0 + b * self.e1) + 10.0 * w0 * w2)
        rel = root * self.ref.conjugate()
        if rel.real < 0.0 or (rel.real == 0.0 and rel.imag < 0.0):
            root = -root
        w1 = -0.75 * (w0 + w2) + 0.25 * root
        return a, b, w0, w1, w2, root

    def preimage_at(self, x0: float, x1: float) -> tuple[complex, complex, complex]:
        """``(w0, w1, w2)`` at log speeds ``(x0, x1)``, as :meth:`_evaluate` forms them (the
        same arithmetic), without evaluating the curvature."""
        x0 = min(max(float(x0), self.lo), self.hi)
        x1 = min(max(float(x1), self.lo), self.hi)
        _, _, w0, w1, w2, _ = self._coefficients(x0, x1)
        return w0, w1, w2

    def _evaluate(self, x: np.ndarray) -> None:
        x0 = min(max(float(x[0]), self.lo), self.hi)
        x1 = min(max(float(x[1]), self.lo), self.hi)
        if (x0, x1) == self._key:
            return
        f = self.family
        a, b, w0, w1, w2, root = self._coefficients(x0, x1)
        # d w_k / d x_i: w0 depends on x0 only, w2 on x1 only, w1 on both through the root
        # (d root = d radicand / (2 root); at a zero root the branch point has no gradient).
        g0 = 0.5 * w0
        g2 = 0.5 * w2
        if root != 0.0:
            g10 = -0.375 * w0 + (-15.0 * a * self.e0 + 5.0 * w0 * w2) / (8.0 * root)
            g11 = -0.375 * w2 + (-15.0 * b * self.e1 + 5.0 * w0 * w2) / (8.0 * root)
        else:
            g10 = g11 = complex(math.inf, 0.0)
        self.preimage = (w0, w1, w2)
        self._radical = (a, b, root, g0, g10, g11, g2)
        c0, c1, c2 = w0.conjugate(), w1.conjugate(), w2.conjugate()
        # Length = Re-linear in the preimage coefficients: d L = Re(sum_k A_k d w_k).
        a0 = (2.0 * c0 + c1 + c2 / 3.0) / 5.0
        a1 = (c0 + 4.0 * c1 / 3.0 + c2) / 5.0
        a2 = (c0 / 3.0 + c1 + 2.0 * c2) / 5.0
        self.length = _length(w0, w1, w2) / f.scale
        self.length_gradient = (
            (a0 * g0 + a1 * g10).real / f.scale,
            (a1 * g11 + a2 * g2).real / f.scale,
        )
        ts = sorted({0.0, 1.0, *_critical_parameter_list(w0, w1, w2)})
        kappa_max = self.kappa_max
        # kappa at each candidate parameter; the gradients only at the peaks.
        kappas: list[float] = []
        for t in ts:
            u = 1.0 - t
            w = (u * u) * w0 + (2.0 * u * t) * w1 + (t * t) * w2
            sigma = w.real * w.real + w.imag * w.imag
            if sigma == 0.0:
                kappas.append(math.inf)
                continue
            dw = (-2.0 * u) * w0 + (2.0 * (u - t)) * w1 + (2.0 * t) * w2
            kappa = 2.0 * (w.conjugate() * dw).imag / (sigma * sigma)
            kappas.append(kappa if math.isfinite(kappa) else math.inf)
        # kappa is monotone between consecutive critical points: a candidate is a local
        # maximum of |kappa| when it is a local extremum of kappa of the matching sign.
        peaks = []
        last = len(kappas) - 1
        for i, kappa in enumerate(kappas):
            if kappa >= 0.0:
                peak = (i == 0 or kappa >= kappas[i - 1]) and (i == last or kappa >= kappas[i + 1])
            else:
                peak = (i == 0 or kappa <= kappas[i - 1]) and (i == last or kappa <= kappas[i + 1])
            if not (peak or not math.isfinite(kappa)):
                continue
            t = ts[i]
            u = 1.0 - t
            b0, b1, b2 = u * u, 2.0 * u * t, t * t
            e0, e1, e2 = -2.0 * u, 2.0 * (u - t), 2.0 * t
            w = b0 * w0 + b1 * w1 + b2 * w2
            sigma = w.real * w.real + w.imag * w.imag
            if sigma == 0.0:
                peaks.append((_STATIONARY_RATIO, 0.0, 0.0, t))
                continue
            dw = e0 * w0 + e1 * w1 + e2 * w2
            w_x0 = b0 * g0 + b1 * g10
            w_x1 = b1 * g11 + b2 * g2
            dw_x0 = e0 * g0 + e1 * g10
            dw_x1 = e1 * g11 + e2 * g2
            cw, cdw = w.conjugate(), dw.conjugate()
            s2 = sigma * sigma
            kappa = 2.0 * (cw * dw).imag / s2
            # kappa = 2 q / sigma**2 with q = Im(conj(w) w'), so
            # d kappa = (2 d q - 2 kappa sigma d sigma) / sigma**2, d sigma = 2 Re(conj(w) d w).
            k0 = (
                2.0 * ((cw * dw_x0).imag - (cdw * w_x0).imag)
                - 4.0 * kappa * sigma * (cw * w_x0).real
            )
            k1 = (
                2.0 * ((cw * dw_x1).imag - (cdw * w_x1).imag)
                - 4.0 * kappa * sigma * (cw * w_x1).real
            )
            if not (math.isfinite(kappa) and math.isfinite(k0) and math.isfinite(k1)):
                peaks.append((_STATIONARY_RATIO, 0.0, 0.0, t))
                continue
            s = math.copysign(1.0, kappa) / (kappa_max * s2)
            peaks.append((abs(kappa) / kappa_max, s * k0, s * k1, t))
        peaks.sort(key=lambda p: -p[0])
        del peaks[PEAK_SLOTS:]
        self.peaks = peaks
        self._arrays = None
        self._key = (x0, x1)

    def _peak_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        if self._arrays is None:
            pad = [(0.0, 0.0, 0.0, 0.0)] * (PEAK_SLOTS - len(self.peaks))
            values = np.array(self.peaks + pad)
            self._arrays = values[:, 0], values[:, 1:3]
        return self._arrays

    def objective(self, x: np.ndarray) -> float:
        """Length / scale."""
        self._evaluate(x)
        return self.length

    def objective_gradient(self, x: np.ndarray) -> np.ndarray:
        self._evaluate(x)
        return np.array(self.length_gradient)

    def peak_ratios(self, x: np.ndarray) -> np.ndarray:
        """``(PEAK_SLOTS,)`` peak values of ``|kappa| / kappa_max``, decreasing."""
        self._evaluate(x)
        return self._peak_arrays()[0]

    def peak_gradients(self, x: np.ndarray) -> np.ndarray:
        """``(PEAK_SLOTS, 2)`` gradients of :meth:`peak_ratios`."""
        self._evaluate(x)
        return self._peak_arrays()[1]

    def top_ratio(self, x: np.ndarray) -> float:
        """The largest peak of ``|kappa| / kappa_max`` (0 without peaks)."""
        self._evaluate(x)
        return self.peaks[0][0] if self.peaks else 0.0

    def second_order(
        self, x0: float, x1: float, wanted: Sequence[float] = ()
    ) -> tuple[
        tuple[float, float],
        tuple[float, float, float],
        list[tuple[float, float, float, float, float, float, float]],
    ]:
        """For :func:`_kkt_newton`: the length's gradient and Hessian ``(h00, h01, h11)``
        (per scale) and the peaks of at least :data:`NEWTON_PEAK_FLOOR` as ``(ratio,
        d0, d1, t, h00, h01, h11)``, largest first.  A peak's Hessian is only formed if it
        is within :data:`NEWTON_MATCH` in ``t`` of a parameter in ``wanted`` (those with a
        multiplier); others get zeros."""
        self._evaluate((x0, x1))
        w0, w1, w2 = self.preimage
        a, b, root, g0, g10, g11, g2 = self._radical
        f = self.family
        # Second derivatives of the coefficients: w0 ~ exp(x0 / 2), w2 ~ exp(x1 / 2), and
        # w1 = -3/4 (w0 + w2) + root / 4 with root**2 = R, so
        # root_ij = R_ij / (2 root) - R_i R_j / (4 root**3).
        w02 = w0 * w2
        r_0 = -15.0 * a * self.e0 + 5.0 * w02
        r_1 = -15.0 * b * self.e1 + 5.0 * w02
        r_00 = -15.0 * a * self.e0 + 2.5 * w02
        r_11 = -15.0 * b * self.e1 + 2.5 * w02
        r_01 = 2.5 * w02
        inv1 = 1.0 / (2.0 * root)
        inv3 = 1.0 / (4.0 * root * root * root)
        w1_00 = -0.1875 * w0 + 0.25 * (r_00 * inv1 - r_0 * r_0 * inv3)
        w1_01 = 0.25 * (r_01 * inv1 - r_0 * r_1 * inv3)
        w1_11 = -0.1875 * w2 + 0.25 * (r_11 * inv1 - r_1 * r_1 * inv3)
        # L = Re(sum_kl M_kl w_k conj(w_l)), so with A_k = 2 sum_l M_kl conj(w_l) (the
        # gradient's weights) L_ij = Re(sum_k w_k,ij A_k) + 2 Re(sum_kl M_kl w_k,i
        # conj(w_l,j)); M = [[1, 1/2, 1/6], [1/2, 2/3, 1/2], [1/6, 1/2, 1]] / 5.
        c0, c1, c2 = w0.conjugate(), w1.conjugate(), w2.conjugate()
        a0 = (2.0 * c0 + c1 + c2 / 3.0) / 5.0
        a1 = (c0 + 4.0 * c1 / 3.0 + c2) / 5.0
        a2 = (c0 / 3.0 + c1 + 2.0 * c2) / 5.0
        cg0, cg10, cg11, cg2 = g0.conjugate(), g10.conjugate(), g11.conjugate(), g2.conjugate()
        m00 = (g0 * (cg0 + 0.5 * cg10) + g10 * (0.5 * cg0 + 2.0 * cg10 / 3.0)).real / 5.0
        m01 = (g0 * (0.5 * cg11 + cg2 / 6.0) + g10 * (2.0 * cg11 / 3.0 + 0.5 * cg2)).real / 5.0
        m11 = (g11 * (2.0 * cg11 / 3.0 + 0.5 * cg2) + g2 * (0.5 * cg11 + cg2)).real / 5.0
        hl = (
            ((0.25 * w0 * a0).real + (w1_00 * a1).real + 2.0 * m00) / f.scale,
            ((w1_01 * a1).real + 2.0 * m01) / f.scale,
            ((w1_11 * a1).real + (0.25 * w2 * a2).real + 2.0 * m11) / f.scale,
        )
        c = (w0, w1, w2)
        c_x = ((g0, g10), (g11, g2))
        c_xx = (w1_00, w1_01, w1_11)
        out = []
        for ratio, d0, d1, t in self.peaks:
            if ratio < NEWTON_PEAK_FLOOR:
                break
            if ratio == _STATIONARY_RATIO or not any(abs(t - tw) <= NEWTON_MATCH for tw in wanted):
                out.append((ratio, d0, d1, t, 0.0, 0.0, 0.0))
                continue
            kappa, h00, h01, h11 = _envelope_hessian(t, c, c_x, c_xx, 0.0 < t < 1.0)
            s = math.copysign(1.0, kappa) / self.kappa_max
            out.append((ratio, d0, d1, t, s * h00, s * h01, s * h11))
        return self.length_gradient, hl, out

    def curve(self, x: np.ndarray) -> PHQuintic:
        self._evaluate(x)
        w0, w1, w2 = self.preimage
        return PHQuintic(w0, w1, w2, self.family.p0)


def _slsqp(
    fun: Any,
    jac: Any,
    y0: np.ndarray,
    bounds: list[tuple[float, float | None]],
    constraint: dict[str, Any],
) -> np.ndarray:
    """SLSQP from ``y0``; returns its final point, or ``y0`` if that is not finite.

    Options :data:`FLYABLE_FTOL` and :data:`FLYABLE_MAXITER`; one inequality constraint
    (vector valued) with its Jacobian.
    """
    kernel = slsqp.kernel()
    if kernel is None:
        from scipy.optimize import minimize

        res = minimize(
            fun,
            y0,
            jac=jac,
            method="SLSQP",
            bounds=bounds,
            constraints=[constraint],
            options={"ftol": FLYABLE_FTOL, "maxiter": FLYABLE_MAXITER},
        )
        return res.x if np.all(np.isfinite(res.x)) else y0
    # The set-up of scipy.optimize._slsqp_py._minimize_slsqp for this case (inequality
    # constraints only, finite lower bounds, an upper bound that may be absent).
    lower = np.array([b[0] for b in bounds], dtype=float)
    upper = np.array([math.inf if b[1] is None else b[1] for b in bounds], dtype=float)
    x = np.clip(np.asarray(y0, dtype=float).reshape(-1), lower, upper)
    cfun, cjac = constraint["fun"], constraint["jac"]
    n = x.size
    m = np.atleast_1d(cfun(x)).size
    ws = slsqp.Workspace.of(m, 0, n, lower, upper, FLYABLE_FTOL, FLYABLE_MAXITER)
    state, c, d = ws.state, ws.c, ws.d
    fx = float(fun(x))
    g = np.array(jac(x), dtype=float).reshape(-1)
    c[:m] = np.atleast_2d(cjac(x))
    d[:m] = np.atleast_1d(cfun(x))
    while True:
        kernel(state, fx, g, c, d, x, ws.mult, ws.xl, ws.xu, ws.buffer, ws.indices)
        mode = state["mode"]
        if mode == 1:
            fx = float(fun(x))
            d[:m] = np.atleast_1d(cfun(x))
        elif mode == -1:
            g = np.array(jac(x), dtype=float).reshape(-1)
            c[:m] = np.atleast_2d(cjac(x))
        else:
            break
    return x if np.all(np.isfinite(x)) else y0


#: The Newton refinement (:func:`_kkt_newton`) stops after a step in log speeds this short,
#: or once the error its quadratic convergence leaves (``~ step**3 / previous step**2``,
#: for steps below ``NEWTON_QUADRATIC``) is below ``NEWTON_RESIDUAL``: lengths then agree
#: with the optimum's to ~1e-13 (gradients are O(0.1) per scale), peaks with the bound to
#: far inside the margin.
NEWTON_XTOL = 1e-7
NEWTON_QUADRATIC = 1e-3
NEWTON_RESIDUAL = 1e-12
#: A run that after any step (at most NEWTON_MAX_RADIUS) is within ``NEWTON_SAME`` (log
#: speeds, and in ``w1`` relative to the preimage) of an optimum found before on its branch
#: is taken to converge there and stopped.  Such runs start up to ~4 log-speed units away and
#: descend along the bound into the known basin; at 0.05 they spent ~9 steps there on the
#: plans' legs, stopping at 0.3 after any step (NEWTON_MAX_RADIUS) returned the same fits
#: on 2369 random and recorded cases (distinct optima on a branch lie further apart).
NEWTON_SAME = 0.3
#: It gives up (the SLSQP path takes over) after this many steps, or after
#: ``NEWTON_PATIENCE`` steps at a point whose largest peak is still above
#: ``NEWTON_HOPELESS`` times the bound: mostly starts with no flyable optimum nearby (on
#: infeasible pairs every run ends so), where the steps left would be wasted.
NEWTON_MAXITER = 20
NEWTON_PATIENCE = 6
NEWTON_HOPELESS = 1.03
#: The bound the refinement enforces is ``(1 - NEWTON_MARGIN) kappa_max``: it converges to
#: rounding (~1e-15), so the margin only has to cover the rounding between its peak values
#: and :attr:`PHQuintic.max_curvature`'s (the same formula, evaluated apart), not an
#: optimiser's tolerance (:data:`FLYABLE_MARGIN`).
NEWTON_MARGIN = 1e-10
#: Steps longer than this (log speeds) are checked against the l1 merit function, whose
#: penalty on the bound starts at ``NEWTON_PENALTY`` (the multipliers are O(0.01) to O(1)
#: in these units) and is kept at twice the largest multiplier seen; shorter steps are in
#: Newton's quadratic regime and taken as they are (a merit test there would only see the
#: second-order rise of the violation along a curved bound).
NEWTON_LOCAL = 0.1
NEWTON_PENALTY = 1.0
#: Nonconvex steps allowed per run.
NEWTON_SHIFTS = 1
#: Added to the shifted Hessian of a nonconvex model (per scale, whose Hessians are O(0.01)
#: to O(1)).
NEWTON_SHIFT = 1e-3
#: The trust region (log speeds, a box) starts at this half-width, ~3 scan cells, and
#: grows to at most ``NEWTON_MAX_RADIUS``.
NEWTON_MAX_STEP = 0.5
NEWTON_MAX_RADIUS = 2.0
#: Peaks below this ratio are left out of the model: a step cannot make them active.
NEWTON_PEAK_FLOOR = 0.5
#: Slack (relative to O(1) terms) in judging a linearised constraint, a multiplier's sign
#: or a curvature: the peaks' gradients carry rounding of ~1e-13.
NEWTON_SLACK = 1e-9
#: A multiplier is carried to the next step's peak within this distance in ``t`` (peaks
#: move by less per step in the quadratic regime, and are further apart).
NEWTON_MATCH = 0.05


def _envelope_hessian(
    t: float,
    c: tuple[complex, complex, complex],
    c_x: tuple[tuple[complex, complex], tuple[complex, complex]],
    c_xx: tuple[complex, complex, complex],
    moving: bool,
) -> tuple[float, float, float, float]:
    """``kappa`` at ``t`` and the Hessian ``(h00, h01, h11)`` in ``x`` of the peak there.

    ``c = (w0, w1, w2)``; ``c_x = ((w0_x0, w1_x0), (w1_x1, w2_x1))`` (``w0`` depends on
    ``x0`` only, ``w2`` on ``x1`` only); ``c_xx = (w1_x0x0, w1_x0x1, w1_x1x1)`` (and
    ``w0_x0x0 = w0 / 4``, ``w2_x1x1 = w2 / 4``).  With ``N = Im(conj(w) w')`` and
    ``sigma = |w|**2``, ``kappa = 2 N / sigma**2``, whose second partial derivatives in
    ``p, q`` (among ``t, x0, x1``) are

        2 N_pq / sigma**2 - 4 (N_p sigma_q + N_q sigma_p + N sigma_pq) / sigma**3
        + 12 N sigma_p sigma_q / sigma**4,

    ``N`` and ``sigma`` being bilinear in ``w`` and its derivatives (``w`` is quadratic in
    ``t``).  A peak at an interior critical point moves with ``x`` (``moving``,
    ``kappa_t = 0``): by the implicit function theorem the Hessian of ``kappa(t*(x), x)``
    is ``kappa_xx - kappa_xt kappa_tx / kappa_tt``; at an end ``t`` is fixed.
    """
    w0, w1, w2 = c
    (g0, g10), (g11, g2) = c_x
    h00_1, h01_1, h11_1 = c_xx
    u = 1.0 - t
    b0, b1, b2 = u * u, 2.0 * u * t, t * t
    e0, e1, e2 = -2.0 * u, 2.0 * (u - t), 2.0 * t
    w = b0 * w0 + b1 * w1 + b2 * w2
    wt = e0 * w0 + e1 * w1 + e2 * w2
    wtt = 2.0 * w0 - 4.0 * w1 + 2.0 * w2
    wa = b0 * g0 + b1 * g10
    wb = b1 * g11 + b2 * g2
    wta = e0 * g0 + e1 * g10
    wtb = e1 * g11 + e2 * g2
    waa = 0.25 * b0 * w0 + b1 * h00_1
    wab = b1 * h01_1
    wbb = b1 * h11_1 + 0.25 * b2 * w2
    wtaa = 0.25 * e0 * w0 + e1 * h00_1
    wtab = e1 * h01_1
    wtbb = e1 * h11_1 + 0.25 * e2 * w2
    cw = w.conjugate()
    cwa = wa.conjugate()
    cwb = wb.conjugate()
    n = (cw * wt).imag
    sigma = w.real * w.real + w.imag * w.imag
    n_a = (cwa * wt + cw * wta).imag
    n_b = (cwb * wt + cw * wtb).imag
    s_a = 2.0 * (cw * wa).real
    s_b = 2.0 * (cw * wb).real
    n_aa = (waa.conjugate() * wt + 2.0 * cwa * wta + cw * wtaa).imag
    n_ab = (wab.conjugate() * wt + cwa * wtb + cwb * wta + cw * wtab).imag
    n_bb = (wbb.conjugate() * wt + 2.0 * cwb * wtb + cw * wtbb).imag
    s_aa = 2.0 * ((cwa * wa).real + (cw * waa).real)
    s_ab = 2.0 * ((cwb * wa).real + (cw * wab).real)
    s_bb = 2.0 * ((cwb * wb).real + (cw * wbb).real)
    i1 = 1.0 / sigma
    i2 = i1 * i1
    i3 = i2 * i1
    n12 = 12.0 * n * i2 * i2
    h00 = 2.0 * n_aa * i2 - 4.0 * (2.0 * n_a * s_a + n * s_aa) * i3 + n12 * s_a * s_a
    h01 = 2.0 * n_ab * i2 - 4.0 * (n_a * s_b + n_b * s_a + n * s_ab) * i3 + n12 * s_a * s_b
    h11 = 2.0 * n_bb * i2 - 4.0 * (2.0 * n_b * s_b + n * s_bb) * i3 + n12 * s_b * s_b
    if moving:
        cwt = wt.conjugate()
        n_t = (cw * wtt).imag
        s_t = 2.0 * (cw * wt).real
        n_tt = (cwt * wtt).imag
        s_tt = 2.0 * ((cwt * wt).real + (cw * wtt).real)
        n_ta = (cwa * wtt + cw * (2.0 * g0 - 4.0 * g10)).imag
        n_tb = (cwb * wtt + cw * (2.0 * g2 - 4.0 * g11)).imag
        s_ta = 2.0 * ((cwt * wa).real + (cw * wta).real)
        s_tb = 2.0 * ((cwt * wb).real + (cw * wtb).real)
        k_tt = 2.0 * n_tt * i2 - 4.0 * (2.0 * n_t * s_t + n * s_tt) * i3 + n12 * s_t * s_t
        if k_tt != 0.0:
            k_ta = 2.0 * n_ta * i2 - 4.0 * (n_t * s_a + n_a * s_t + n * s_ta) * i3 + n12 * s_t * s_a
            k_tb = 2.0 * n_tb * i2 - 4.0 * (n_t * s_b + n_b * s_t + n * s_tb) * i3 + n12 * s_t * s_b
            h00 -= k_ta * k_ta / k_tt
            h01 -= k_ta * k_tb / k_tt
            h11 -= k_tb * k_tb / k_tt
    return 2.0 * n * i2, h00, h01, h11


def _qp_step(
    g: tuple[float, float],
    h: tuple[float, float, float],
    rows: list[tuple[float, float, float]],
) -> tuple[float, float, list[int], list[float]] | None:
    """The step of the SQP model: ``min g.d + d'Hd/2`` subject to ``a_k . d <= b_k`` for
    ``rows = [(a_k0, a_k1, b_k)]``, in two variables.

    Solved by enumerating the active sets of at most two rows (a KKT point of the QP has no
    more in two variables, nondegenerate); a candidate counts if it is feasible, its
    multipliers are >= 0 and the model is convex on the subspace it is free in.  Of those,
    the one of least model value; with ``H`` positive definite the first is the solution
    (a KKT point of a strictly convex QP is its minimiser).  Returns
    ``(d0, d1, active, multipliers)``, or None.
    """
    g0, g1 = g
    h00, h01, h11 = h
    tol = NEWTON_SLACK
    slack = [b + tol * (1.0 + abs(b)) for _, _, b in rows]
    det = h00 * h11 - h01 * h01
    convex = h00 > 0.0 and det > 0.0

    def feasible(d0: float, d1: float, skip0: int, skip1: int) -> bool:
        for k, (a0, a1, _) in enumerate(rows):
            if a0 * d0 + a1 * d1 > slack[k] and k != skip0 and k != skip1:
                return False
        return True

    best: tuple[float, float, float, list[int], list[float]] | None = None

    def offer(d0: float, d1: float, active: list[int], lam: list[float]) -> bool:
        # True once the answer is known (the convex case).
        nonlocal best
        q = g0 * d0 + g1 * d1 + 0.5 * (h00 * d0 * d0 + 2.0 * h01 * d0 * d1 + h11 * d1 * d1)
        if math.isfinite(q) and (best is None or q < best[0]):
            best = (q, d0, d1, active, lam)
        return convex and best is not None

    if convex:
        d0 = -(h11 * g0 - h01 * g1) / det
        d1 = -(h00 * g1 - h01 * g0) / det
        if feasible(d0, d1, -1, -1) and offer(d0, d1, [], []):
            return d0, d1, [], []
    for k, (a0, a1, b) in enumerate(rows):
        na2 = a0 * a0 + a1 * a1
        if not na2 > 0.0:
            continue
        na = math.sqrt(na2)
        u0, u1 = -a1 / na, a0 / na
        curv = u0 * (h00 * u0 + h01 * u1) + u1 * (h01 * u0 + h11 * u1)
        if not curv > tol:
            continue
        p0, p1 = a0 * b / na2, a1 * b / na2
        s = -(u0 * (g0 + h00 * p0 + h01 * p1) + u1 * (g1 + h01 * p0 + h11 * p1)) / curv
        d0, d1 = p0 + s * u0, p1 + s * u1
        lam = -(a0 * (g0 + h00 * d0 + h01 * d1) + a1 * (g1 + h01 * d0 + h11 * d1)) / na2
        if (
            lam >= -tol * (1.0 + abs(lam))
            and feasible(d0, d1, k, -1)
            and offer(d0, d1, [k], [max(lam, 0.0)])
        ):
            return d0, d1, [k], [max(lam, 0.0)]
    for k in range(len(rows)):
        ak0, ak1, bk = rows[k]
        nk = math.hypot(ak0, ak1)
        for m in range(k + 1, len(rows)):
            am0, am1, bm = rows[m]
            det = ak0 * am1 - ak1 * am0
            if not abs(det) > 1e-12 * nk * math.hypot(am0, am1):
                continue
            d0 = (bk * am1 - ak1 * bm) / det
            d1 = (ak0 * bm - bk * am0) / det
            r0 = -(g0 + h00 * d0 + h01 * d1)
            r1 = -(g1 + h01 * d0 + h11 * d1)
            # r = lk a_k + lm a_m
            lk = (r0 * am1 - am0 * r1) / det
            lm = (ak0 * r1 - ak1 * r0) / det
            if (
                lk >= -tol * (1.0 + abs(lk))
                and lm >= -tol * (1.0 + abs(lm))
                and feasible(d0, d1, k, m)
                and offer(d0, d1, [k, m], [max(lk, 0.0), max(lm, 0.0)])
            ):
                return d0, d1, [k, m], [max(lk, 0.0), max(lm, 0.0)]
    if best is None:
        return None
    return best[1], best[2], best[3], best[4]


def _onto_bound(peaks: Sequence[tuple[float, ...]], bound: float) -> tuple[float, float] | None:
    """The least-norm step putting the linearised peaks ``(ratio, d0, d1, ...)`` (one or
    two) at ``bound``; None if their gradients are degenerate."""
    if len(peaks) == 2:
        (ra, a0, a1, *_), (rb, b0, b1, *_) = peaks
        det = a0 * b1 - a1 * b0
        if abs(det) > 1e-12 * math.hypot(a0, a1) * math.hypot(b0, b1):
            va, vb = bound - ra, bound - rb
            return (va * b1 - a1 * vb) / det, (a0 * vb - va * b0) / det
    ratio, a0, a1, *_ = peaks[0]
    n2 = a0 * a0 + a1 * a1
    if not n2 > 0.0:
        return None
    return a0 * (bound - ratio) / n2, a1 * (bound - ratio) / n2


def _known_index(
    preimage: tuple[complex, complex, complex],
    x0: float,
    x1: float,
    known: Sequence[tuple[float, float, complex]],
) -> int | None:
    """The index in ``known`` of an optimum within :data:`NEWTON_SAME` of the point
    ``(x0, x1)`` of preimage ``(w0, w1, w2)`` (log speeds, and ``w1`` relative to the
    preimage), or None."""
    w0, w1, w2 = preimage
    size = abs(w0) + abs(w1) + abs(w2)
    for index, (k0, k1, k_w1) in enumerate(known):
        if max(abs(x0 - k0), abs(x1 - k1)) <= NEWTON_SAME and abs(w1 - k_w1) <= NEWTON_SAME * size:
            return index
    return None


def _kkt_newton(
    model: _BranchModel, x_start: np.ndarray, known: Sequence[tuple[float, float, complex]] = ()
) -> np.ndarray | None | int:
    """A local minimiser of the length subject to the exact curvature bound on one branch,
    by SQP with exact second derivatives (Newton's method on the KKT conditions, the
    active set chosen by the QP of each step) in a trust region, from ``x_start``.

    At a corner (two peaks at the bound) the step is Newton's on "both peaks at the bound"
    and needs first derivatives only; along one active peak it is Newton's on "peak at the
    bound, length stationary along it", with the Hessian of the Lagrangian (the length's
    and the peak envelope's, :func:`_envelope_hessian`).  The multipliers of a step are
    carried to the next by the peaks' parameters.  Steps longer than
    :data:`NEWTON_LOCAL` must lower the l1 merit ``length + penalty * violation`` (the
    penalty above the multipliers seen), if need be after a second-order correction that
    puts the step's active peaks back on the bound (from outside or inside it: along a
    curved bound a step on its linearisation leaves it either way), or the region shrinks.

    Returns the log speeds; or None if the run does not converge within
    :data:`NEWTON_MAXITER` steps, is still far above the bound after
    :data:`NEWTON_PATIENCE`, or a step's QP has no solution; or the index in ``known``
    (``(x0, x1, w1)`` of optima found on this branch) of an optimum the run has come within
    :data:`NEWTON_SAME` of.
    """
    lo, hi = model.lo, model.hi
    bound = 1.0 - NEWTON_MARGIN
    x0 = min(max(float(x_start[0]), lo), hi)
    x1 = min(max(float(x_start[1]), lo), hi)
    carried: list[tuple[float, float]] = []  # (t, multiplier) of the last step's active peaks
    shifted = 0
    previous = math.inf
    radius = NEWTON_MAX_STEP
    penalty = NEWTON_PENALTY
    g, hl, peaks = model.second_order(x0, x1)
    length = model.length
    for iteration in range(NEWTON_MAXITER):
        if iteration >= NEWTON_PATIENCE and (peaks[0][0] if peaks else 0.0) > NEWTON_HOPELESS:
            return None  # still far above the bound: no flyable optimum nearby
        h00, h01, h11 = hl
        rows = []
        for ratio, a0, a1, t, ph00, ph01, ph11 in peaks:
            rows.append((a0, a1, bound - ratio))
            if carried:
                dt, lam = min((abs(t - tc), lam) for tc, lam in carried)
                if dt <= NEWTON_MATCH:
                    h00 += lam * ph00
                    h01 += lam * ph01
                    h11 += lam * ph11
        n_peaks = len(rows)
        # Box edges within reach of a step.
        if x0 - lo < 2.0 * radius:
            rows.append((-1.0, 0.0, x0 - lo))
        if hi - x0 < 2.0 * radius:
            rows.append((1.0, 0.0, hi - x0))
        if x1 - lo < 2.0 * radius:
            rows.append((0.0, -1.0, x1 - lo))
        if hi - x1 < 2.0 * radius:
            rows.append((0.0, 1.0, hi - x1))
        step = _qp_step(g, (h00, h01, h11), rows)
        if step is None or max(abs(step[0]), abs(step[1])) > radius:
            # The region's edges, where the model's step leaves it (or has none: it is not
            # convex).
            region = [(1.0, 0.0, radius), (-1.0, 0.0, radius), (0.0, 1.0, radius)]
            step = _qp_step(g, (h00, h01, h11), [*rows, *region, (0.0, -1.0, radius)]) or step
        if step is None:
            # Degenerate: once, a step of the model shifted to positive definite.
            shifted += 1
            if shifted > NEWTON_SHIFTS:
                return None
            low = 0.5 * (h00 + h11) - math.hypot(0.5 * (h00 - h11), h01)
            shift = max(0.0, -low) + 0.5 * (abs(h00) + abs(h11)) + NEWTON_SHIFT
            step = _qp_step(g, (h00 + shift, h01, h11 + shift), rows)
            if step is None:
                return None
        d0, d1, active, lams = step
        size = max(abs(d0), abs(d1))
        if size > radius:
            d0 *= radius / size
            d1 *= radius / size
            size = radius
        peak_lams = [lam for k, lam in zip(active, lams, strict=True) if k < n_peaks]
        penalty = max(penalty, 2.0 * max(peak_lams, default=0.0))
        t0 = min(max(x0 + d0, lo), hi)
        t1 = min(max(x1 + d1, lo), hi)
        # Quadratic convergence: the error left after this step is ~ size**3 / previous**2;
        # below NEWTON_RESIDUAL the step is the last (the caller evaluates the curve there).
        if size <= NEWTON_XTOL or (
            size <= NEWTON_QUADRATIC and size**3 <= NEWTON_RESIDUAL * previous**2
        ):
            return np.array([t0, t1])
        step_carried = [
            (peaks[k][3], lam) for k, lam in zip(active, lams, strict=True) if k < n_peaks
        ]
        wanted = [t for t, _ in step_carried]
        if known:
            # Before the evaluation there, which only a run that goes on needs.
            same = _known_index(model.preimage_at(t0, t1), t0, t1, known)
            if same is not None:
                return same
        trial = model.second_order(t0, t1, wanted)
        if size > NEWTON_LOCAL:
            merit = length + penalty * (max(0.0, peaks[0][0] - bound) if peaks else 0.0)
            tp = trial[2]
            if not model.length + penalty * (max(0.0, tp[0][0] - bound) if tp else 0.0) < merit:
                # Second-order correction: back onto the bound of the peaks the step made
                # active (least-norm), where a long step along a curved bound leaves it:
                # outside (it overshoots), or inside, where the length is higher than on it.
                n_active = sum(1 for k in active if k < n_peaks)
                correction = None
                if n_active and tp and tp[0][0] != bound:
                    correction = _onto_bound(tp[: min(n_active, 2)], bound)
                if correction is not None and max(map(abs, correction)) <= size:
                    t0 = min(max(t0 + correction[0], lo), hi)
                    t1 = min(max(t1 + correction[1], lo), hi)
                    trial = model.second_order(t0, t1, wanted)
                    tp = trial[2]
                    violation = max(0.0, tp[0][0] - bound) if tp else 0.0
                    if not model.length + penalty * violation < merit:
                        correction = None
                if correction is None:
                    radius = 0.25 * size
                    continue
        if size >= 0.9 * radius:
            radius = min(2.0 * radius, NEWTON_MAX_RADIUS)
        carried = step_carried
        x0, x1 = t0, t1
        g, hl, peaks = trial
        length = model.length
        previous = size
    return None


#: The problems :func:`_slsqp_on_model` runs on a branch: least length (variables ``x``),
#: least length with a penalised slack on the bound (``(x, z)``), least curvature
#: (``(x, z)``, minimise ``z`` subject to every peak ``<= z``).
_PLAIN, _ELASTIC, _LEAST = 0, 1, 2


def _slsqp_on_model(model: _BranchModel, y0: np.ndarray, problem: int) -> np.ndarray:
    """:func:`_slsqp` on one of the branch problems, the model's values written straight
    into the kernel's buffers (no per-call wrappers: they cost as much as an evaluation).

    The same arithmetic as the wrapped problems of :func:`_shortest_on_branch` and
    :func:`_least_curved_on_branch`, hence bit for bit the same iterates.
    """
    lo, hi = math.log(SPEED_MIN), math.log(SPEED_MAX)
    bound = 1.0 - FLYABLE_MARGIN
    kernel = slsqp.kernel()
    if kernel is None:
        return _slsqp(*_wrapped_problem(model, y0, problem))
    n = 2 if problem == _PLAIN else 3
    m = PEAK_SLOTS
    lower = np.array([lo, lo, 0.0][:n])
    upper = np.array([hi, hi, math.inf][:n])
    x = np.clip(np.asarray(y0, dtype=float).reshape(-1), lower, upper)
    ws = slsqp.Workspace.of(m, 0, n, lower, upper, FLYABLE_FTOL, FLYABLE_MAXITER)
    state, c, d = ws.state, ws.c, ws.d
    g = np.zeros(n, dtype=np.float64)
    slots = range(m)

    def values() -> float:
        # The objective and the constraint values at x.
        model._evaluate(x)
        peaks = model.peaks
        if problem == _PLAIN:
            shift = bound
            fx = model.length
        else:
            z = x[2]
            fx = model.length + ELASTIC_PENALTY * z if problem == _ELASTIC else float(z)
            shift = bound + z if problem == _ELASTIC else z
        for k in slots:
            d[k] = shift - (peaks[k][0] if k < len(peaks) else 0.0)
        return float(fx)

    def gradients() -> None:
        model._evaluate(x)
        peaks = model.peaks
        if problem == _LEAST:
            g[0] = g[1] = 0.0
            g[2] = 1.0
        else:
            g[0], g[1] = model.length_gradient
            if problem == _ELASTIC:
                g[2] = ELASTIC_PENALTY
        for k in slots:
            if k < len(peaks):
                c[k, 0] = -peaks[k][1]
                c[k, 1] = -peaks[k][2]
            else:
                c[k, 0] = c[k, 1] = -0.0
            if n == 3:
                c[k, 2] = 1.0

    fx = values()
    gradients()
    while True:
        kernel(state, fx, g, c, d, x, ws.mult, ws.xl, ws.xu, ws.buffer, ws.indices)
        mode = state["mode"]
        if mode == 1:
            fx = values()
        elif mode == -1:
            gradients()
        else:
            break
    return x if np.all(np.isfinite(x)) else np.asarray(y0, dtype=float)


def _wrapped_problem(
    model: _BranchModel, y0: np.ndarray, problem: int
) -> tuple[Any, Any, np.ndarray, list[tuple[float, float | None]], dict[str, Any]]:
    """The branch problems as callables for :func:`_slsqp` (SciPy's ``minimize`` form)."""
    lo, hi = math.log(SPEED_MIN), math.log(SPEED_MAX)
    bound = 1.0 - FLYABLE_MARGIN
    ones = np.ones((PEAK_SLOTS, 1))
    if problem == _PLAIN:
        return (
            model.objective,
            model.objective_gradient,
            y0,
            [(lo, hi), (lo, hi)],
            {
                "type": "ineq",
                "fun": lambda x: bound - model.peak_ratios(x),
                "jac": lambda x: -model.peak_gradients(x),
            },
        )
    if problem == _ELASTIC:
        return (
            lambda y: model.objective(y[:2]) + ELASTIC_PENALTY * y[2],
            lambda y: np.append(model.objective_gradient(y[:2]), ELASTIC_PENALTY),
            y0,
            [(lo, hi), (lo, hi), (0.0, None)],
            {
                "type": "ineq",
                "fun": lambda y: bound + y[2] - model.peak_ratios(y[:2]),
                "jac": lambda y: np.hstack([-model.peak_gradients(y[:2]), ones]),
            },
        )
    return (
        lambda y: y[2],
        lambda y: np.array([0.0, 0.0, 1.0]),
        y0,
        [(lo, hi), (lo, hi), (0.0, None)],
        {
            "type": "ineq",
            "fun": lambda y: y[2] - model.peak_ratios(y[:2]),
            "jac": lambda y: np.hstack([-model.peak_gradients(y[:2]), ones]),
        },
    )


def _shortest_on_branch(model: _BranchModel, x0: np.ndarray, elastic: bool) -> PHQuintic:
    """Least length subject to the exact curvature constraint on one branch, from ``x0``.

    ``elastic`` relaxes the constraint by a penalised slack ``z >= 0`` (variables
    ``(x0, x1, z)``), so that SLSQP starts feasible from any ``x0``; with an exact penalty
    the slack is zero at a flyable optimum.
    """
    bound = 1.0 - FLYABLE_MARGIN
    if not elastic:
        return _restored(model, _slsqp_on_model(model, x0, _PLAIN))
    y0 = np.append(x0, max(0.0, model.top_ratio(x0) - bound))
    return _restored(model, _slsqp_on_model(model, y0, _ELASTIC)[:2])


def _restored(model: _BranchModel, x: np.ndarray) -> PHQuintic:
    """The curve at ``x``, first projected onto the curvature bound if it is a hair outside
    (Gauss-Newton on the violated peaks, least-norm steps in log speeds)."""
    lo, hi = math.log(SPEED_MIN), math.log(SPEED_MAX)
    bound = 1.0 - FLYABLE_MARGIN
    x = np.clip(np.asarray(x, dtype=float), lo, hi)
    for _ in range(RESTORE_STEPS):
        top = model.top_ratio(x)
        if top <= bound or top > 1.0 + RESTORE_RATIO:
            break
        r = model.peak_ratios(x)
        over = r > bound
        step = np.linalg.lstsq(model.peak_gradients(x)[over], bound - r[over], rcond=None)[0]
        x = np.clip(x + step, lo, hi)
    return model.curve(x)


def _least_curved_on_branch(model: _BranchModel, x0: np.ndarray) -> np.ndarray:
    """Log speeds of least ``max |kappa|`` on one branch from ``x0``: minimise ``z`` subject
    to every curvature peak ``<= z``."""
    lo, hi = math.log(SPEED_MIN), math.log(SPEED_MAX)
    y = _slsqp_on_model(model, np.append(x0, model.top_ratio(x0)), _LEAST)
    return np.clip(y[:2], lo, hi)


#: The guard samples of a curve are computed on their own here and among the other
#: candidates in :attr:`PHQuintic.max_curvature`; vectorised loops may round the same
#: formula differently by an ulp or so, far below this.
GUARD_RTOL = 1e-12


class _Candidates:
    """The shortest flyable and the least-curved curves :func:`shortest_flyable` has seen.

    The exact maximum curvature (the costliest check) is only computed for a curve that
    would be the new shortest, and for the least-curved search only when nothing flew.
    """

    def __init__(self, kappa_max: float, chord: float) -> None:
        self.kappa_max = kappa_max
        self.chord = chord
        self.best: PHQuintic | None = None
        self.seen: list[PHQuintic] = []

    def flyable(self, curve: PHQuintic) -> bool:
        """``curve.max_curvature <= kappa_max``, the exact check; skipped when the guard
        samples already exceed the bound by more than :data:`GUARD_RTOL` (the exact maximum
        includes them, computed by the same formula)."""
        if "max_curvature" not in curve.__dict__:
            with np.errstate(divide="ignore", invalid="ignore"):
                guard = np.abs(_curvature(curve.w0, curve.w1, curve.w2, _GUARD_T))
            if np.any(guard > self.kappa_max * (1.0 + GUARD_RTOL)):
                return False
        return curve.max_curvature <= self.kappa_max

    def consider(self, curve: PHQuintic) -> None:
        self.seen.append(curve)
        if curve.length < self.best_length and self.flyable(curve):
            self.best = curve

    def consider_all(self, curves: Sequence[PHQuintic]) -> None:
        """:meth:`consider` each in turn; the shortest are checked first (the same outcome:
        the shortest flyable one, ties to the earliest)."""
        self.seen.extend(curves)
        for k in sorted(range(len(curves)), key=lambda k: curves[k].length):
            if curves[k].length < self.best_length and self.flyable(curves[k]):
                self.best = curves[k]
                break

    @property
    def least(self) -> PHQuintic | None:
        """The first curve seen of least maximum curvature."""
        least = None
        for curve in self.seen:
            if least is None or curve.max_curvature < least.max_curvature:
                least = curve
        return least

    @property
    def best_length(self) -> float:
        return math.inf if self.best is None else self.best.length

    def optimal(self) -> bool:
        """The best flyable curve is as short as the chord, which no curve undercuts."""
        return self.best_length <= (1.0 + CHORD_RTOL) * self.chord

    def fit(self) -> PHFlyableFit:
        curve = self.best if self.best is not None else self.least
        if curve is None:  # unreachable: shortest_flyable always considers a curve
            raise RuntimeError("shortest_flyable: no candidate curve was evaluated")
        r = curve.max_curvature / self.kappa_max
        return PHFlyableFit(curve=curve, max_curvature_ratio=r, feasible=bool(r <= 1.0))


def shortest_flyable(
    start: Pose, end: Pose, kappa_max: float, *, longest: float = math.inf
) -> PHFlyableFit:
    """The shortest PH quintic Hermite interpolant with ``max |kappa| <= kappa_max``.

    The decision variables are the speeds ``(|d0|, |d1|)``, searched in log scale within
    ``[SPEED_MIN, SPEED_MAX] * max(chord, 1 / kappa_max)``, and the branch (one of the four
    Hermite solutions).

    0. The four solutions at ``quintic_hermite``'s default speeds ``(chord, chord)`` are
       candidates too; for collinear data one is the straight line, returned at once (no
       curve is shorter than the chord).
    1. A vectorised scan of all four branches on a ``SCAN_GRID``-squared log grid, with
       ``|kappa|`` sampled at ``SCAN_SAMPLES`` parameters (an under-estimate); cells whose
       maximum over every ``SCAN_BOUND_STEP``-th sample already exceeds ``NEAR_RATIO`` are
       not sampled further (no use of the scan but step 4 tells them apart, which completes
       them).
    2. Starts are the scan's local optima per branch (:func:`_starts`): local minima of the
       length among the sampled-flyable and among the near-flyable points (sampled ratio
       ``<= NEAR_RATIO``), and local minima of the sampled ratio.  The last catch flyable
       sets thinner than a grid cell, which contain no scan point at all.
    3. Starts are refined shortest first on their branch, with the exact curvature
       constraint (every local maximum of ``|kappa|``, from the critical points, with
       analytic derivatives): by trust-region SQP with exact second derivatives
       (:func:`_kkt_newton`: Newton's method on the KKT conditions, quadratically
       convergent on corners and along one active peak); a run that comes close to an
       optimum found before on its branch is stopped there.  If that run does not converge
       (or its fit would be the shortest but fails the exact check), SLSQP from the start:
       plain from a sampled-flyable start, elastic (penalised slack) otherwise or when the
       plain run ends outside the bound.  A fit counts only if its exact
       :attr:`PHQuintic.max_curvature` meets the bound; the shortest is kept.  Starts
       longer than ``(1 + BASIN_PRUNE)`` times the best fit are skipped, all once a fit is
       as short as the chord, and at most ``MAX_REFINEMENTS`` are refined; once a fit is
       flyable, a start within ``CONVERGED_CELLS`` of where an earlier refinement on its
       branch converged is skipped.
    4. If no start yields a flyable fit, the maximum curvature is minimised from the
       least-curved scan points (distinct basins); if that reaches the bound, the length is
       minimised from there, otherwise the least-curvature fit is returned with
       ``feasible=False``.

    Parameters
    ----------
    start, end : Pose
    kappa_max : float
        Curvature bound, > 0.
    longest : float, optional
        The caller has a flyable path this long already: starts whose scanned length
        exceeds ``longest`` are not refined (nor, once a fit is found, those beyond
        ``(1 + BASIN_PRUNE)`` times its length) and step 4 is skipped, so
        the answer may be infeasible (the least-curved curve seen) where a longer flyable
        quintic exists.  Default: no bound.

    Returns
    -------
    PHFlyableFit
        ``feasible`` says whether the bound is met.
    """
    if isinstance(longest, bool) or not isinstance(longest, int | float) or not longest > 0.0:
        raise ValueError(f"longest must be a number > 0 (or inf), got {longest!r}")
    if not isinstance(start, Pose) or not isinstance(end, Pose):
        raise ValueError(f"start and end must be Pose, got {type(start)!r}, {type(end)!r}")
    kappa_max = float(kappa_max)
    if not (math.isfinite(kappa_max) and kappa_max > 0.0):
        raise ValueError(f"kappa_max must be finite and > 0, got {kappa_max!r}")
    p0 = complex(start.x, start.y)
    dp = complex(end.x, end.y) - p0
    chord = abs(dp)
    family = _HermiteFamily(p0, dp, start.heading, end.heading, max(chord, 1.0 / kappa_max))
    found = _Candidates(kappa_max, chord)
    # quintic_hermite's default speeds: the straight line for collinear data, whatever the
    # box (speeds of 0.05 / kappa_max and more leave no straight solution when the chord
    # is much shorter than the turn radius).
    if chord > 0.0:
        found.consider_all(quintic_hermite_solutions(start, end, (chord, chord)))
        if found.optimal():
            return found.fit()
    scan = _scan(family, kappa_max, math.log(SPEED_MIN), math.log(SPEED_MAX))

    def model_at(k: int, i: int, j: int) -> _BranchModel:
        return _BranchModel(family, _BRANCHES[k][0], complex(scan.root[k, i, j]), kappa_max)

    cell = float(scan.grid[1] - scan.grid[0])
    # (branch, log speeds) of every refined fit: a later start this close to one on its
    # branch lies in a basin already descended.
    converged: list[tuple[int, float, float]] = []
    # (branch, log speeds, w1) of the Newton optima (converged, flyable by the model): later
    # Newton runs heading there are stopped.
    optima: list[tuple[int, float, float, complex]] = []
    for s in _starts(scan)[:MAX_REFINEMENTS]:
        if found.optimal() or s.length > min((1.0 + BASIN_PRUNE) * found.best_length, longest):
            break
        x0 = scan.grid[[s.i, s.j]]
        if found.best is not None and any(
            k == s.branch and max(abs(c0 - x0[0]), abs(c1 - x0[1])) <= CONVERGED_CELLS * cell
            for k, c0, c1 in converged
        ):
            continue
        model = model_at(s.branch, s.i, s.j)
        curve = None
        x = _kkt_newton(model, x0, [(c0, c1, w1) for k, c0, c1, w1 in optima if k == s.branch])
        if isinstance(x, int):
            continue  # descending into a basin already refined
        newton = False
        if x is not None:
            # Converged to rounding: on the bound to ~1e-15, far inside the margin.  Only a
            # curve that would be the shortest needs its exact check now (consider); one
            # that fails it is left to the SLSQP path.
            curve = model.curve(x)
            newton = True
            if curve.length < found.best_length and curve.max_curvature > kappa_max:
                curve, newton = None, False
        if not newton:
            if scan.ratio[s.branch, s.i, s.j] <= 1.0:
                curve = _shortest_on_branch(model, x0, elastic=False)
            if curve is None or curve.max_curvature > kappa_max:
                curve = _shortest_on_branch(model, x0, elastic=True)
        found.consider(curve)
        sp = curve.speeds
        c0, c1 = math.log(sp[0] / family.scale), math.log(sp[1] / family.scale)
        converged.append((s.branch, c0, c1))
        if newton:
            optima.append((s.branch, float(x[0]), float(x[1]), curve.w1))

    if found.best is None and longest == math.inf:
        chosen: list[tuple[int, int, int]] = []
        full = _complete_ratio(scan)
        for index in np.argsort(full, axis=None, kind="stable"):
            k, i, j = (int(v) for v in np.unravel_index(index, full.shape))
            if any(k == c[0] and max(abs(i - c[1]), abs(j - c[2])) <= BASIN_CELLS for c in chosen):
                continue
            chosen.append((k, i, j))
            model = model_at(k, i, j)
            x = _least_curved_on_branch(model, scan.grid[[i, j]])
            curve = model.curve(x)
            found.consider(curve)
            if curve.max_curvature <= (1.0 - FLYABLE_MARGIN) * kappa_max:
                found.consider(_shortest_on_branch(model, x, elastic=False))
            if len(chosen) == LEAST_CURVED_STARTS:
                break
    if not found.seen:
        # Coincident positions (no default-speed candidates) and every start longer than
        # ``longest``: the scan's least-curved cell is the least-curved curve seen.
        full = _complete_ratio(scan)
        k, i, j = (int(v) for v in np.unravel_index(int(np.argmin(full)), full.shape))
        found.consider(model_at(k, i, j).curve(scan.grid[[i, j]]))
    return found.fit()


# ---------------------------------------------------------------------------------------
# spatial PH quintic (quaternion form)

#: Quaternions are ``(4,)`` arrays ``[scalar, i, j, k]``.


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternion arrays ``(..., 4)``."""
    a0, a1, a2, a3 = np.moveaxis(a, -1, 0)
    b0, b1, b2, b3 = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
        ],
        axis=-1,
    )


def _q_i_qstar(a: np.ndarray) -> np.ndarray:
    """``A i A*`` for quaternions ``(..., 4)``: vectors ``(..., 3)``."""
    u, x, y, z = np.moveaxis(a, -1, 0)
    return np.stack(
        [u * u + x * x - y * y - z * z, 2.0 * (x * y + u * z), 2.0 * (x * z - u * y)], -1
    )


def _q_i_bilinear(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``A i B* + B i A*`` (the symmetric bilinear form of :func:`_q_i_qstar`, doubled)."""
    u, x, y, z = np.moveaxis(a, -1, 0)
    v, p, q, r = np.moveaxis(b, -1, 0)
    return 2.0 * np.stack(
        [
            u * v + x * p - y * q - z * r,
            x * q + y * p + u * r + z * v,
            x * r + z * p - u * q - y * v,
        ],
        -1,
    )


def _vector3(v: ArrayLike, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be a finite vector of shape (3,), got {v!r}")
    return a


def _quaternion(v: ArrayLike, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != (4,) or not np.all(np.isfinite(a)):
        raise ValueError(
            f"{name} must be a finite quaternion [s, i, j, k] of shape (4,), got {v!r}"
        )
    return a


def quaternion_preimage(v: ArrayLike, phi: float = 0.0) -> np.ndarray:
    """A quaternion ``A`` ``(4,)`` with ``A i A* = v``, one of the circle ``A_base exp(i phi)``.

    With ``v = |v| (lam, mu, nu)``:
    ``A = sqrt(|v| (1+lam) / 2) (-sin phi + cos phi i + (mu cos phi + nu sin phi)/(1+lam) j
    + (nu cos phi - mu sin phi)/(1+lam) k)``, i.e. ``sqrt(|v|) c exp(i phi)`` where ``c`` is
    the unit bisector of ``i`` and ``v / |v|``.  ``1 + lam`` is formed as
    ``rho**2 / (1 - lam)`` (``rho = hypot(mu, nu)``) when ``lam < 0`` to avoid
    cancellation, and the ``j, k`` parts as ``sqrt(|v| (1 - lam) / 2) (mu, nu) / rho``, so
    that a tiny ``rho`` (``v`` nearly along ``-i``) neither underflows nor overflows; for
    ``v`` along ``-i`` exactly (no bisector) ``c = j`` is used.  ``v = 0`` gives ``A = 0``.
    """
    vec = _vector3(v, "v")
    norm = float(np.linalg.norm(vec))
    if norm == 0.0:
        return np.zeros(4)
    lam, mu, nu = vec / norm
    cp, sp = math.cos(phi), math.sin(phi)
    if lam >= 0.0:
        opl = 1.0 + lam
        k = math.sqrt(norm / (2.0 * opl))
        return k * np.array([-opl * sp, opl * cp, mu * cp + nu * sp, nu * cp - mu * sp])
    rho = math.hypot(mu, nu)
    if rho == 0.0:
        return math.sqrt(norm) * np.array([0.0, 0.0, cp, -sp])
    # (1 + lam) = rho**2 / (1 - lam): the i part is sqrt(|v| (1 + lam) / 2).
    s = math.sqrt(0.5 * norm / (1.0 - lam))
    m, n = mu / rho, nu / rho
    t = math.sqrt(0.5 * norm * (1.0 - lam))
    return np.array([-s * rho * sp, s * rho * cp, t * (m * cp + n * sp), t * (n * cp - m * sp)])


@dataclass(frozen=True, eq=False)
class SpatialPHQuintic:
    """Spatial PH quintic ``r'(t) = A(t) i A*(t)``, ``A`` a quaternion quadratic.

    Parameters
    ----------
    A0, A1, A2 : array_like, shape (4,)
        Bernstein coefficients of ``A(t)`` as quaternions ``[s, i, j, k]``; ``A0`` and
        ``A2`` must be non-zero.
    p0 : array_like, shape (3,)
        Start point.
    """

    A0: np.ndarray
    A1: np.ndarray
    A2: np.ndarray
    p0: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        for name in ("A0", "A1", "A2"):
            q = _quaternion(getattr(self, name), f"SpatialPHQuintic.{name}")
            object.__setattr__(self, name, _frozen(q))
        object.__setattr__(self, "p0", _frozen(_vector3(self.p0, "SpatialPHQuintic.p0")))
        if not np.any(self.A0) or not np.any(self.A2):
            raise ValueError(
                "SpatialPHQuintic.A0 and A2 must be non-zero (a zero end derivative leaves the "
                "end direction undefined)"
            )

    @property
    def preimage(self) -> np.ndarray:
        """``(3, 4)`` array of ``A0, A1, A2``."""
        return np.stack([self.A0, self.A1, self.A2])

    @cached_property
    def hodograph_coefficients(self) -> np.ndarray:
        """Bernstein coefficients ``(5, 3)`` of ``r'(t)`` (degree 4)."""
        a0, a1, a2 = self.A0, self.A1, self.A2
        h = np.stack(
            [
                _q_i_qstar(a0),
                0.5 * _q_i_bilinear(a0, a1),
                (_q_i_bilinear(a0, a2) + 4.0 * _q_i_qstar(a1)) / 6.0,
                0.5 * _q_i_bilinear(a1, a2),
                _q_i_qstar(a2),
            ]
        )
        return _frozen(h)

    @cached_property
    def control_points(self) -> np.ndarray:
        """Bézier control points ``(6, 3)`` (read-only)."""
        h = self.hodograph_coefficients
        return _frozen(self.p0 + np.vstack([np.zeros(3), np.cumsum(h, axis=0)]) / 5.0)

    @cached_property
    def speed_coefficients(self) -> np.ndarray:
        """Bernstein coefficients ``(5,)`` of ``sigma = |A(t)|**2 = |r'(t)|``."""
        a0, a1, a2 = self.A0, self.A1, self.A2
        return _frozen(
            np.array([a0 @ a0, a0 @ a1, (2.0 * (a1 @ a1) + a0 @ a2) / 3.0, a1 @ a2, a2 @ a2])
        )

    @cached_property
    def arc_length_coefficients(self) -> np.ndarray:
        """Bernstein coefficients ``(6,)`` of ``S(t)``."""
        return _frozen(bezier.antiderivative(self.speed_coefficients))

    @cached_property
    def length(self) -> float:
        """Arc length in closed form (mean of the speed coefficients)."""
        return float(np.sum(self.speed_coefficients) / 5.0)

    def _a(self, t: np.ndarray) -> np.ndarray:
        return bezier.evaluate(self.preimage, t)

    def point(self, t: ArrayLike) -> np.ndarray:
        """Points ``(N, 3)`` at parameters ``t`` ``(N,)``."""
        return bezier.evaluate(self.control_points, _unit_parameters(t))

    def hodograph(self, t: ArrayLike) -> np.ndarray:
        """``r'(t) = A(t) i A*(t)``: ``(N, 3)``."""
        return _q_i_qstar(self._a(_unit_parameters(t)))

    def parametric_speed(self, t: ArrayLike) -> np.ndarray:
        """``sigma(t) = |A(t)|**2``: ``(N,)``."""
        a = self._a(_unit_parameters(t))
        return np.sum(a * a, axis=-1)

    def curvature_at(self, t: ArrayLike) -> np.ndarray:
        """Curvature ``|r' x r''| / |r'|**3`` (non-negative) at parameters ``t``: ``(N,)``."""
        tt = _unit_parameters(t)
        d1 = _q_i_qstar(self._a(tt))
        d2 = bezier.evaluate(bezier.derivative(self.hodograph_coefficients), tt)
        sigma = self.parametric_speed(tt)
        return np.linalg.norm(np.cross(d1, d2), axis=-1) / sigma**3

    def arc_length(self, t: ArrayLike) -> np.ndarray:
        """``S(t)`` (closed form) at parameters ``t``: ``(N,)``."""
        return bezier.evaluate(self.arc_length_coefficients, _unit_parameters(t))

    def parameter_at(self, s: ArrayLike) -> np.ndarray:
        """Inverse arc length ``t(s)`` ``(N,)`` for ``s`` in ``[0, length]``."""
        return _inverse_arc_length(self, s)

    @cached_property
    def _arc_length_table(self) -> tuple[np.ndarray, np.ndarray]:
        return _arc_length_table(self.arc_length)

    @staticmethod
    def _pose3(p: np.ndarray, d: np.ndarray) -> Pose3:
        return Pose3(
            float(p[0]),
            float(p[1]),
            float(p[2]),
            math.atan2(d[1], d[0]),
            math.atan2(d[2], math.hypot(d[0], d[1])),
        )

    @property
    def start(self) -> Pose3:
        return self._pose3(self.control_points[0], self.hodograph_coefficients[0])

    @property
    def end(self) -> Pose3:
        return self._pose3(self.control_points[5], self.hodograph_coefficients[4])

    def poses3(self, s: ArrayLike) -> np.ndarray:
        """``(N, 5)`` array of ``x, y, z, heading, gamma`` at arc lengths ``s`` ``(N,)``."""
        t = self.parameter_at(s)
        d = self.hodograph(t)
        out = np.empty((t.size, 5))
        out[:, :3] = self.point(t)
        out[:, 3] = np.arctan2(d[:, 1], d[:, 0])
        out[:, 4] = np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1]))
        return out

    def curvature(self, s: ArrayLike) -> np.ndarray:
        """Curvature (non-negative) at arc lengths ``s``: ``(N,)``."""
        return self.curvature_at(self.parameter_at(s))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SpatialPHQuintic):
            return NotImplemented
        return bool(
            np.array_equal(self.preimage, other.preimage) and np.array_equal(self.p0, other.p0)
        )

    def __hash__(self) -> int:
        return hash((self.preimage.tobytes(), self.p0.tobytes()))

    def to_dict(self) -> dict[str, Any]:
        """JSON form; the preimage is stored because control points fix it only up to a
        rotation about ``i``."""
        return {
            "type": "spatial_ph_quintic",
            "start": self.p0.tolist(),
            "preimage": self.preimage.tolist(),
            "control_points": self.control_points.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SpatialPHQuintic:
        if d.get("type") != "spatial_ph_quintic":
            raise ValueError(
                f"SpatialPHQuintic.from_dict needs type 'spatial_ph_quintic', got {d.get('type')!r}"
            )
        for key in ("start", "preimage"):
            if key not in d:
                raise ValueError(f"SpatialPHQuintic.from_dict needs key {key!r}")
        pre = np.asarray(d["preimage"], dtype=float)
        if pre.shape != (3, 4):
            raise ValueError(f"SpatialPHQuintic preimage must have shape (3, 4), got {pre.shape}")
        return cls(pre[0], pre[1], pre[2], np.asarray(d["start"], dtype=float))


def spatial_hermite_vectors(
    p0: ArrayLike,
    d0: ArrayLike,
    p1: ArrayLike,
    d1: ArrayLike,
    phi0: float = 0.0,
    phi2: float = 0.0,
) -> SpatialPHQuintic:
    """Spatial PH quintic with ``r(0) = p0, r'(0) = d0, r(1) = p1, r'(1) = d1``.

    ``A0`` and ``A2`` solve ``A i A* = d0, d1`` with free angles ``phi0, phi2``
    (:func:`quaternion_preimage`); ``A1`` solves the displacement equation

        (4 A1 + 3 (A0 + A2)) i (4 A1 + 3 (A0 + A2))* = alpha,
        alpha = 120 (p1 - p0) - 15 (d0 + d1) + 5 (A0 i A2* + A2 i A0*),

    with its own free angle set to 0: a common rotation ``exp(i theta)`` of all three
    coefficients leaves the curve unchanged, so only ``phi0`` and ``phi2`` shape it.

    Parameters
    ----------
    p0, d0, p1, d1 : array_like, shape (3,)
        End points and end derivatives (``d0``, ``d1`` non-zero).
    phi0, phi2 : float
        Free angles (radians).

    Returns
    -------
    SpatialPHQuintic
    """
    a = _vector3(p0, "p0")
    b = _vector3(p1, "p1")
    da = _vector3(d0, "d0")
    db = _vector3(d1, "d1")
    for name, phi in (("phi0", phi0), ("phi2", phi2)):
        if not math.isfinite(phi):
            raise ValueError(f"{name} must be finite, got {phi!r}")
    if not np.any(da) or not np.any(db):
        raise ValueError(f"d0 and d1 must be non-zero vectors, got {da!r}, {db!r}")
    a0 = quaternion_preimage(da, phi0)
    a2 = quaternion_preimage(db, phi2)
    alpha = 120.0 * (b - a) - 15.0 * (da + db) + 5.0 * _q_i_bilinear(a0, a2)
    a1 = -0.75 * (a0 + a2) + 0.25 * quaternion_preimage(alpha, 0.0)
    return SpatialPHQuintic(a0, a1, a2, a)


def spatial_hermite_poses(
    start: Pose3,
    end: Pose3,
    speeds: Sequence[float] | None = None,
    angles: Sequence[float] = (0.0, 0.0),
) -> SpatialPHQuintic:
    """Spatial PH quintic between two :class:`Pose3` s.

    Parameters
    ----------
    start, end : Pose3
        End positions and directions (heading and flight-path angle).
    speeds : (float, float), optional
        End-derivative magnitudes; both default to the chord length.
    angles : (float, float)
        The free angles ``(phi0, phi2)``.
    """
    if not isinstance(start, Pose3) or not isinstance(end, Pose3):
        raise ValueError(f"start and end must be Pose3, got {type(start)!r}, {type(end)!r}")
    if len(angles) != 2:
        raise ValueError(f"angles must be (phi0, phi2), got {angles!r}")
    if speeds is None:
        chord = float(np.linalg.norm(end.position - start.position))
        if chord == 0.0:
            raise ValueError(
                "speeds default to the chord length, which is 0 (start and end coincide); "
                "pass speeds=(|d0|, |d1|)"
            )
        speeds = (chord, chord)
    if len(speeds) != 2:
        raise ValueError(f"speeds must be (|d0|, |d1|), got {speeds!r}")
    a, b = float(speeds[0]), float(speeds[1])
    if not (math.isfinite(a) and math.isfinite(b) and a > 0.0 and b > 0.0):
        raise ValueError(f"speeds must be finite and > 0, got {speeds!r}")
    return spatial_hermite_vectors(
        start.position,
        a * start.direction,
        end.position,
        b * end.direction,
        float(angles[0]),
        float(angles[1]),
    )


@overload
def spatial_quintic_hermite(
    p0: Pose3,
    d0: Pose3,
    *,
    speeds: Sequence[float] | None = None,
    angles: Sequence[float] = (0.0, 0.0),
) -> SpatialPHQuintic: ...


@overload
def spatial_quintic_hermite(
    p0: ArrayLike,
    d0: ArrayLike,
    p1: ArrayLike,
    d1: ArrayLike,
    phi0: float = 0.0,
    phi2: float = 0.0,
) -> SpatialPHQuintic: ...


def spatial_quintic_hermite(
    p0: Any,
    d0: Any,
    p1: Any = None,
    d1: Any = None,
    phi0: float = 0.0,
    phi2: float = 0.0,
    *,
    speeds: Sequence[float] | None = None,
    angles: Sequence[float] | None = None,
) -> SpatialPHQuintic:
    """Spatial PH quintic Hermite interpolant, from vectors or from two poses.

    ``spatial_quintic_hermite(p0, d0, p1, d1, phi0=0.0, phi2=0.0)`` takes end points and
    end derivatives ``(3,)`` (:func:`spatial_hermite_vectors`);
    ``spatial_quintic_hermite(start, end, speeds=None, angles=(phi0, phi2))`` takes two
    :class:`Pose3` (:func:`spatial_hermite_poses`).
    """
    if isinstance(p0, Pose3):
        if p1 is not None or d1 is not None or phi0 != 0.0 or phi2 != 0.0:
            raise ValueError(
                "spatial_quintic_hermite(start: Pose3, end: Pose3, speeds=..., angles=...) "
                "takes no further positional arguments"
            )
        return spatial_hermite_poses(p0, d0, speeds, (0.0, 0.0) if angles is None else angles)
    if speeds is not None or angles is not None:
        raise ValueError(
            "speeds and angles belong to the Pose3 form; with vectors pass d0, d1 and phi0, phi2"
        )
    if p1 is None or d1 is None:
        raise ValueError("spatial_quintic_hermite(p0, d0, p1, d1) needs all four vectors")
    return spatial_hermite_vectors(p0, d0, p1, d1, phi0, phi2)


__all__ = [
    "PHFlyableFit",
    "PHQuintic",
    "SpatialPHQuintic",
    "quaternion_preimage",
    "quintic_hermite",
    "quintic_hermite_solutions",
    "shortest_flyable",
    "spatial_hermite_poses",
    "spatial_hermite_vectors",
    "spatial_quintic_hermite",
]
