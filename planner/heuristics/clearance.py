"""Clearance screens: the distance from a path to many circles at once, for the repairs.

The intermediate-waypoint and safety-circle repairs and the stretch judge thousands of
candidate legs against every inflated obstacle circle.  :func:`clearances` gives each
circle's ``min |p - c| - rho`` along a path: exact (closed form) on lines and arcs,
vectorised over circles; on clothoids by a batched branch and bound on a rigorous distance
bound, resolved to :data:`SCREEN_PRECISION` where asked and elsewhere to what decides a hit
(inside by more than :data:`SCREEN_MARGIN` of the verifier's tolerance, or not); on PH
quintics sampled in their own parameter, the circles near the piece or asked for resolved
exactly from the critical points of the squared distance; other pieces sampled in arc length
and refined.  Decisions near the verifier's threshold are left to the verifier
(:func:`planner.safety.obstacle_conflicts`): a screen only says which circles are certainly
clear.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache
from typing import Any

import numpy as np

from planner.curves.bezier import bernstein_basis
from planner.curves.clothoid import Clothoid, generalized_fresnel
from planner.curves.path import Arc, Chain, Line, flatten
from planner.curves.ph import PHQuintic
from planner.heuristics.ph_chain import batch_unit_roots, distance_form, unit_roots
from planner.safety import CLEARANCE_TOLERANCE

#: Sampled pieces (clothoids, PH quintics) are screened at this many samples (clothoids:
#: intervals) per (smallest) inflated radius; near misses are refined, so this only sets how
#: much of the piece is certain at once.
SCREEN_SAMPLES_PER_RADIUS = 8
#: ... and at least this many samples per sampled piece other than a clothoid ...
SCREEN_MIN_SAMPLES = 16
#: ... and at least this many intervals per clothoid (a clothoid's distance bound is tight
#: from the start: its slack is quadratic in the interval).
SCREEN_MIN_CLOTHOID_INTERVALS = 2
#: Near misses on sampled pieces are refined by at most this many rounds of this many points
#: per bracket, each shrinking it by a factor of 8 (on clothoids the bound's slack by 64):
#: after 8 rounds the bracket is ~1e-7 of a sample spacing, and since the distance is
#: stationary at an interior minimum its value is then exact to rounding.
SCREEN_ZOOM_ROUNDS = 8
SCREEN_ZOOM_POINTS = 9
#: Clothoid intervals are cut into this many per round of their branch and bound (the
#: bound's slack shrinks by its square, ~1e-3: three rounds from a first slack of ~1e-2 reach
#: the precision; the points of a round cost one Fresnel evaluation together).
SCREEN_CLOTHOID_PARTS = 32
#: A path whose screened clearance to every inflated circle is at least this fraction of the
#: verifier's tolerance below zero is clear without asking the verifier; anything closer to
#: the threshold is decided by the verifier's own arithmetic.
SCREEN_MARGIN = 0.5
#: Clothoid distances are resolved by branch and bound to this times ``max(1, rho)`` where
#: it matters (a quarter of the verifier's tolerance: the screen then never contradicts it
#: by more than rounding).
SCREEN_PRECISION = 0.25 * CLEARANCE_TOLERANCE

#: The lines and arcs of a path are measured by scalar :mod:`math`
#: (:func:`line_arc_distances`) when there are at most this many (piece, circle) pairs: the
#: repairs screen every candidate leg (a Dubins word: three pieces; a clothoid turn path: one
#: to three lines and arcs besides its clothoids) against one to a few dozen circles, where
#: numpy's fixed cost (~20 us for each of the two array passes) dwarfs the arithmetic; the
#: scalar loop costs ~0.5 us per pair, so it is ahead up to ~90 pairs (measured on the
#: built-in plans' paths).  Both routes give the same values bit for bit.
SCALAR_PAIRS = 72
#: numpy's and :mod:`math`'s ``hypot`` and ``arctan2`` differ in the last bit now and then
#: (numpy's are vectorised); a decision made with :mod:`math`'s is taken as numpy's would be
#: only when it holds by this much, relative (far above ulps, far below any tolerance).
ROUNDING_MARGIN = 1e-12

_TAU = 2.0 * math.pi


def line_distances(
    px: np.ndarray, py: np.ndarray, x: float, y: float, h: float, length: float
) -> np.ndarray:
    """Distances ``(K,)`` from points to the segment of ``length`` from ``(x, y)`` along ``h``."""
    return _lines_distances(px, py, [(x, y, h, length)])[0]


def arc_distances(
    px: np.ndarray, py: np.ndarray, x: float, y: float, h: float, k: float, length: float
) -> np.ndarray:
    """Distances ``(K,)`` from points to the arc of signed curvature ``k`` and ``length``
    from ``(x, y)`` with heading ``h``: radial where a point's polar angle is within the
    sweep, else the nearer end (as :func:`planner.geometry.min_distance_to_arc`)."""
    return _arcs_distances(px, py, [(x, y, h, k, length)])[0]


def _lines_distances(px: np.ndarray, py: np.ndarray, lines: Sequence[tuple]) -> np.ndarray:
    """Distances ``(L, K)`` from points to many segments ``(x, y, h, length)`` at once (the
    headings' cosines and sines by :mod:`math`, once per segment)."""
    x, y, length = (np.array([seg[i] for seg in lines])[:, None] for i in (0, 1, 3))
    dx = np.array([math.cos(seg[2]) for seg in lines])[:, None]
    dy = np.array([math.sin(seg[2]) for seg in lines])[:, None]
    wx, wy = px - x, py - y
    t = wx * dx + wy * dy
    return np.where(
        t <= 0.0,
        np.hypot(wx, wy),
        np.where(
            t >= length, np.hypot(wx - length * dx, wy - length * dy), np.abs(wx * dy - wy * dx)
        ),
    )


def _arc_constants(x: float, y: float, h: float, k: float, length: float) -> tuple:
    """The per-arc constants of the distance ``(x, y, ox, oy, a, turn, sgn, phi0, ex, ey)``:
    start, centre, radius, sweep, turning sign, the start's polar angle about the centre and
    the end, by :mod:`math` (shared by both routes of :func:`clearances`)."""
    ox, oy = x - math.sin(h) / k, y + math.cos(h) / k
    a = 1.0 / abs(k)
    turn = abs(k) * length
    sgn = 1.0 if k > 0 else -1.0
    # The start's polar angle about the centre is the heading turned back by a right angle.
    phi0 = h - sgn * 0.5 * math.pi
    phi1 = phi0 + sgn * turn
    return (x, y, ox, oy, a, turn, sgn, phi0, ox + a * math.cos(phi1), oy + a * math.sin(phi1))


def _arcs_distances(px: np.ndarray, py: np.ndarray, arcs: Sequence[tuple]) -> np.ndarray:
    """Distances ``(A, K)`` from points to many arcs ``(x, y, h, k, length)`` at once, as
    :func:`arc_distances` (the per-arc constants by :mod:`math`, once per arc)."""
    rows = [_arc_constants(*arc) for arc in arcs]
    x, y, ox, oy, a, turn, sgn, phi0, ex, ey = (c[:, None] for c in np.array(rows).T)
    rx, ry = px - ox, py - oy
    rp = np.hypot(rx, ry)
    psi = np.mod(sgn * (np.arctan2(ry, rx) - phi0), _TAU)
    ends = np.minimum(np.hypot(px - x, py - y), np.hypot(px - ex, py - ey))
    # At the centre every point of the arc is at distance a.
    return np.where((psi <= turn) | (rp == 0.0), np.abs(rp - a), ends)


def line_arc_distances(
    jobs: Sequence[tuple[Sequence[tuple], Sequence[tuple], Sequence[float], Sequence[float]]],
) -> list[list[float]]:
    """For each ``(lines, arcs, xs, ys)`` of ``jobs``, the least distance from the segments
    ``(x, y, h, length)`` and arcs ``(x, y, h, k, length)`` to each point ``(xs[i], ys[i])``
    (a list as long as ``xs``; ``inf`` without pieces), equal bit for bit to the least of
    :func:`_lines_distances` and :func:`_arcs_distances` (the numpy route of
    :func:`clearances`) for finite input (a NaN gives ``inf`` here, NaN there; paths and
    circles are finite by construction).

    Every (piece, point) pair takes the numpy route's per-piece constants, comparisons and
    operation order in scalar :mod:`math`, except where :mod:`math`'s last bit may differ
    from numpy's.  An ``arctan2`` whose :mod:`math` value comes within
    :data:`ROUNDING_MARGIN` of deciding otherwise whether the point's polar angle lies
    within an arc's sweep is numpy's (the comparison is then numpy's own).  A distance that
    is a ``hypot`` is numpy's wherever it can be the least: :mod:`math`'s value is known to
    within :data:`ROUNDING_MARGIN` of numpy's, so a candidate whose lower bound exceeds
    another's upper bound (or an exact perpendicular distance) cannot be, and the others'
    are numpy's, for all points of all jobs in one call.  For a few pairs this is far
    cheaper than numpy arrays per piece (:data:`SCALAR_PAIRS`).
    """
    atan2, hypot = math.atan2, math.hypot
    margin = ROUNDING_MARGIN
    # Per point (of all jobs, in turn): the least distance known exactly (perpendicular to a
    # segment: no hypot); per hypot that may be the least: its arguments, what it is
    # subtracted from (|hypot - subtract|) and its point.
    best: list[float] = []
    hx: list[float] = []
    hy: list[float] = []
    subs: list[float] = []
    owner: list[int] = []
    for lines, arcs, xs, ys in jobs:
        segs = [(x, y, math.cos(h), math.sin(h), length) for x, y, h, length in lines]
        rows = []
        for arc in arcs:
            c = _arc_constants(*arc)
            # psi carries the rounding of sgn * (atan2 - phi0), an ulp of |phi0| + pi.
            m = margin * max(_TAU, abs(c[7]) + math.pi)
            rows.append((*c, m, _TAU - m))
        for cx, cy in zip(xs, ys, strict=True):
            known = math.inf
            # (lower bound of numpy's value, hypot's arguments, subtract) per hypot that may
            # be the least so far (the upper bound of the least of numpy's values: upper).
            cands = []
            upper = math.inf
            for x, y, dx, dy, length in segs:
                wx, wy = cx - x, cy - y
                t = wx * dx + wy * dy
                if t <= 0.0:
                    u, v = wx, wy
                elif t >= length:
                    u, v = wx - length * dx, wy - length * dy
                else:
                    d = abs(wx * dy - wy * dx)
                    if d < known:
                        known = d
                    continue
                d = hypot(u, v)
                e = margin * (1.0 + d)
                if d + e < upper:
                    upper = d + e
                if d - e <= upper:
                    cands.append((d - e, u, v, 0.0))
            for x, y, ox, oy, a, turn, sgn, phi0, ex, ey, m, top in rows:
                rx, ry = cx - ox, cy - oy
                psi = (sgn * (atan2(ry, rx) - phi0)) % _TAU
                # Near the sweep's end, or near its start (where psi wraps between 0 and
                # tau), the comparison is numpy's.
                if abs(psi - turn) <= m or psi <= m or psi >= top:
                    psi = float(np.mod(sgn * (np.arctan2(ry, rx) - phi0), _TAU))
                # At the centre (hypot 0 exactly when both are 0) every point is at a.
                if psi <= turn or (rx == 0.0 and ry == 0.0):
                    r = hypot(rx, ry)
                    d = abs(r - a)
                    # |r - a| is rounded too: monotone, so within an ulp of max(r, a) more.
                    e = margin * (1.0 + r + a)
                    if d + e < upper:
                        upper = d + e
                    if d - e <= upper:
                        cands.append((d - e, rx, ry, a))
                    continue
                for u, v in ((cx - x, cy - y), (cx - ex, cy - ey)):
                    d = hypot(u, v)
                    e = margin * (1.0 + d)
                    if d + e < upper:
                        upper = d + e
                    if d - e <= upper:
                        cands.append((d - e, u, v, 0.0))
            if known < upper:
                upper = known
            k = len(best)
            best.append(known)
            for lower, u, v, sub in cands:
                if lower <= upper:
                    hx.append(u)
                    hy.append(v)
                    subs.append(sub)
                    owner.append(k)
    if hx:
        for r, sub, k in zip(np.hypot(hx, hy).tolist(), subs, owner, strict=True):
            d = abs(r - sub)
            if d < best[k]:
                best[k] = d
    out = []
    i = 0
    for job in jobs:
        n = len(job[2])
        out.append(best[i : i + n])
        i += n
    return out


def dubins_pieces(
    x: float,
    y: float,
    h: float,
    word: str,
    arc_radii: Sequence[float],
    lengths: Sequence[float],
) -> list[tuple]:
    """The pieces ``("S", x, y, h, length)`` / ``("C", x, y, h, k, length)`` of the Dubins
    path of ``word`` from ``(x, y, h)`` with the arcs' radii ``arc_radii`` (``inf`` at a
    straight) and the pieces' ``lengths``, walked with :mod:`math` (as :func:`path_pieces`
    walks a Dubins path, without building it)."""
    out: list[tuple] = []
    for letter, radius, length in zip(word, arc_radii, lengths, strict=True):
        if letter == "S":
            out.append(("S", x, y, h, length))
            x, y = x + length * math.cos(h), y + length * math.sin(h)
            continue
        k = (1.0 if letter == "L" else -1.0) / radius
        out.append(("C", x, y, h, k, length))
        h1 = h + k * length
        x, y = x + (math.sin(h1) - math.sin(h)) / k, y - (math.cos(h1) - math.cos(h)) / k
        h = h1
    return out


def path_pieces(path: Any) -> list[tuple]:
    """The path as ``("S", x, y, h, length)``, ``("C", x, y, h, k, length)``,
    ``("K", clothoid)`` and ``("P", piece)`` (sampled) tuples.  Dubins paths are walked with
    :mod:`math`, without building element objects (this screens every candidate word)."""
    if hasattr(path, "word") and hasattr(path, "arc_radii"):
        st = path.start
        return dubins_pieces(st.x, st.y, st.heading, path.word, path.arc_radii, path.lengths)
    if isinstance(path, Chain):
        return [p for seg in path.segments for p in path_pieces(seg)]
    out = []
    for piece in flatten(path):
        # Only lines and arcs need their start pose (a PH quintic's costs a Pose each).
        if isinstance(piece, Line):
            st = piece.start
            out.append(("S", st.x, st.y, st.heading, piece.length))
        elif isinstance(piece, Arc):
            st = piece.start
            out.append(("C", st.x, st.y, st.heading, piece.curvature_value, piece.length))
        elif isinstance(piece, Clothoid):
            if piece.length > 0.0:
                out.append(("K", piece))
        else:
            out.append(("P", piece))
    return out


def _sampled_distances(
    seg: Any,
    px: np.ndarray,
    py: np.ndarray,
    radii: np.ndarray,
    smallest: float | None = None,
    exact: np.ndarray | None = None,
) -> np.ndarray:
    """Distances ``(K,)`` from points to a sampled piece (a PH quintic, ...).

    A :class:`~planner.curves.ph.PHQuintic` goes to :func:`_ph_distances`: sampled in its
    own parameter, and the circles near it or marked in ``exact`` (``(K,)`` bool; none when
    omitted) resolved exactly.  Any other piece is sampled in arc length at spacing
    ``h <= min rho / SCREEN_SAMPLES_PER_RADIUS`` (``smallest`` in place of ``min rho`` when
    given) and ``exact`` is not used.  The distance is 1-Lipschitz in arc length, so between
    samples it cannot fall more than ``h / 2`` below them: every sampled local minimum
    within ``h / 2`` of a circle is refined between its neighbours by
    :data:`SCREEN_ZOOM_ROUNDS` rounds of a finer grid (all such brackets in one evaluation
    per round), which finds a shallow dip between samples (a turn into a waypoint slightly
    sharper than its circle); the others are clear for certain.
    """
    spacing = (float(np.min(radii)) if smallest is None else smallest) / SCREEN_SAMPLES_PER_RADIUS
    # Exact type: a subclass may override the evaluation, and only its ``poses`` is trusted.
    if type(seg) is PHQuintic:
        want = np.zeros(len(radii), dtype=bool) if exact is None else exact
        return _ph_distances(seg, px, py, radii, spacing, want)
    length = float(seg.length)
    n = max(SCREEN_MIN_SAMPLES, math.ceil(length / spacing))
    grid = np.linspace(0.0, length, n + 1)
    pts = seg.poses(grid)
    dist = np.hypot(pts[:, None, 0] - px, pts[:, None, 1] - py)  # (n + 1, K)
    d = dist.min(axis=0)
    padded = np.pad(dist, ((1, 1), (0, 0)), constant_values=np.inf)
    local = (dist <= padded[:-2]) & (dist <= padded[2:]) & (dist - radii < 0.5 * length / n)
    idx, circle = np.nonzero(local)
    if idx.size == 0:
        return d
    lo, hi = grid[np.maximum(idx - 1, 0)], grid[np.minimum(idx + 1, n)]
    u = np.linspace(0.0, 1.0, SCREEN_ZOOM_POINTS)
    rows = np.arange(idx.size)
    for _ in range(SCREEN_ZOOM_ROUNDS):
        t = lo[:, None] + (hi - lo)[:, None] * u
        q = seg.poses(t.ravel())[:, :2].reshape(idx.size, SCREEN_ZOOM_POINTS, 2)
        dz = np.hypot(q[..., 0] - px[circle, None], q[..., 1] - py[circle, None])
        m = np.argmin(dz, axis=1)
        np.minimum.at(d, circle, dz[rows, m])
        lo = t[rows, np.maximum(m - 1, 0)]
        hi = t[rows, np.minimum(m + 1, SCREEN_ZOOM_POINTS - 1)]
    return d


@lru_cache(maxsize=128)
def quintic_basis(n: int) -> np.ndarray:
    """Bernstein basis ``(n + 1, 6)`` of degree 5 at ``t = 0, 1/n, ..., 1`` (read-only):
    piece after piece asks for the same few grid sizes."""
    basis = bernstein_basis(np.linspace(0.0, 1.0, n + 1), 5)
    basis.setflags(write=False)
    return basis


def ph_points(seg: Any, spacing: float) -> tuple[np.ndarray, float]:
    """Points ``(n + 1, 2)`` of a planar PH quintic at ``t = i / n`` and the arc length
    ``h <= spacing`` that bounds the stretch between consecutive ones (``sigma_b / n``, the
    speed's largest Bernstein coefficient over ``n``): every point of the piece is within
    ``h / 2`` of one of them, without inverting the arc length."""
    _, pts, n, speed = ph_grid(seg, spacing, 1)
    return pts + seg.control_points[0], speed / n


def ph_grid(seg: Any, spacing: float, least: int) -> tuple[np.ndarray, np.ndarray, int, float]:
    """``(rel, pts, n, sigma_b)``: a PH quintic's control points relative to its start
    ``(6, 2)``, its points ``(n + 1, 2)`` relative to the start at ``t = i / n`` (``n`` at
    least ``least``, consecutive points at most ``spacing`` apart in arc length) and the
    speed's largest Bernstein coefficient, which bounds it."""
    cp = seg.control_points
    # Coordinates relative to the start: the power form then carries no large constant.
    rel = cp - cp[0]
    speed = float(np.max(seg.speed_coefficients))
    n = max(least, math.ceil(speed / spacing))
    return rel, quintic_basis(n) @ rel, n, speed


def _ph_distances(
    seg: Any,
    px: np.ndarray,
    py: np.ndarray,
    radii: np.ndarray,
    spacing: float,
    exact: np.ndarray,
) -> np.ndarray:
    """Distances ``(K,)`` from points to a planar PH quintic ``r(t)``, ``t`` in ``[0, 1]``.

    The piece is sampled at ``t = i / n``: ``|d r / dt| = sigma(t)`` is at most
    ``sigma_b``, the largest Bernstein coefficient of the parametric speed (convex hull),
    so consecutive samples are at most ``h = sigma_b / n <= spacing`` apart in arc length
    and, the distance being 1-Lipschitz in arc length, it cannot fall more than ``h / 2``
    below the samples between them.  A circle whose sampled distance is at least
    ``rho + h / 2`` (and not in ``exact``) is clear for certain and keeps that sampled
    value, within ``h / 2`` of the minimum.  Every other circle gets the minimum over the
    samples and the critical points of ``|r(t) - c|**2`` in ``[0, 1]``: the real roots of
    ``Re(conj(r(t) - c) r'(t))`` (degree 9), the eigenvalues of companion matrices, all
    near circles in one batch (the polynomial and the roots as the PH safety-circle step
    of :mod:`planner.heuristics.ph_chain` forms them).  The ends being samples, that is
    the exact minimum, up to the distance's change over a root's error, second order in it
    at a minimum.

    Every value is the distance to a point of the piece, so the true minimum is never
    above it (to rounding).
    """
    rel, pts, n, speed = ph_grid(seg, spacing, SCREEN_MIN_SAMPLES)
    cp = seg.control_points
    qx, qy = px - float(cp[0, 0]), py - float(cp[0, 1])
    d = np.hypot(pts[:, 0, None] - qx, pts[:, 1, None] - qy).min(axis=0)
    near = np.flatnonzero((d - radii < 0.5 * speed / n) | exact)
    if near.size == 0:
        return d
    # r'(t) and the centre-free part of Re(conj(r - c) r') in power form (the start is the
    # origin here, so the centre enters as -q through the constant term of r - c).
    df, base = distance_form((rel[:, 0] + 1j * rel[:, 1]).tolist())
    poly = np.array([base] * near.size)
    q = qx[near] + 1j * qy[near]
    poly[:, :5] -= (np.conjugate(q)[:, None] * np.array(df)).real
    roots, valid = batch_unit_roots(poly, True, unit_roots)  # (near, 9)
    at = (bernstein_basis(roots.ravel(), 5) @ rel).reshape(*roots.shape, 2)
    dr = np.hypot(at[..., 0] - qx[near, None], at[..., 1] - qy[near, None])
    d[near] = np.minimum(d[near], np.where(valid, dr, np.inf).min(axis=1))
    return d


def _ph_chain_distances(
    segs: Sequence[Any],
    px: np.ndarray,
    py: np.ndarray,
    radii: np.ndarray,
    spacing: float,
    exact: np.ndarray,
) -> np.ndarray:
    """The least of :func:`_ph_distances` ``(K,)`` over several PH quintics, all in one pass.

    Each piece's values are those of :func:`_ph_distances` to rounding: its samples, its
    near circles and their critical polynomials are formed by the same operations on the
    same operands, only gathered, so that the sample distances of all pieces take one
    array evaluation and the critical points of all near (piece, circle) pairs one stack of
    companion matrices (the eigenvalues of each matrix do not depend on the others in the
    stack; the minimum is exact whatever the order).  Only the Bernstein evaluation at the
    critical points is one matrix product over the whole stack, and BLAS may round a row of
    it differently with the product's shape (OpenBLAS does for a one-row product): there a
    distance may differ by a few ulps of the piece's control-point extent (a 6-term sum with
    non-negative weights summing to 1); elsewhere the values are the same bit for bit.
    """
    if len(segs) == 1:
        return _ph_distances(segs[0], px, py, radii, spacing, exact)
    grids = [ph_grid(seg, spacing, SCREEN_MIN_SAMPLES) for seg in segs]
    starts = [seg.control_points[0] for seg in segs]
    qx = np.array([px - float(cp0[0]) for cp0 in starts])  # (P, K)
    qy = np.array([py - float(cp0[1]) for cp0 in starts])
    sizes = [g[1].shape[0] for g in grids]
    owner = np.repeat(np.arange(len(segs)), sizes)
    pts = np.concatenate([g[1] for g in grids])
    d_all = np.hypot(pts[:, 0, None] - qx[owner], pts[:, 1, None] - qy[owner])
    first = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    d = np.minimum.reduceat(d_all, first, axis=0)  # (P, K)
    half = np.array([0.5 * g[3] / g[2] for g in grids])
    near_mask = (d - radii < half[:, None]) | exact
    polys, blocks = [], []
    for i in np.flatnonzero(near_mask.any(axis=1)):
        rel = grids[i][0]
        near = np.flatnonzero(near_mask[i])
        df, base = distance_form((rel[:, 0] + 1j * rel[:, 1]).tolist())
        poly = np.array([base] * near.size)
        q = qx[i, near] + 1j * qy[i, near]
        poly[:, :5] -= (np.conjugate(q)[:, None] * np.array(df)).real
        polys.append(poly)
        blocks.append((int(i), near))
    if not polys:
        return d.min(axis=0)
    roots, valid = batch_unit_roots(np.concatenate(polys), True, unit_roots)
    basis = bernstein_basis(roots.ravel(), 5)
    row = 0
    for i, near in blocks:
        rel = grids[i][0]
        m = near.size
        r = roots[row : row + m]
        at = (basis[row * r.shape[1] : (row + m) * r.shape[1]] @ rel).reshape(*r.shape, 2)
        dr = np.hypot(at[..., 0] - qx[i, near, None], at[..., 1] - qy[i, near, None])
        d[i, near] = np.minimum(d[i, near], np.where(valid[row : row + m], dr, np.inf).min(axis=1))
        row += m
    return d.min(axis=0)


def clothoid_poses(par: np.ndarray, eid: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, ...]:
    """Positions and headings at local arc lengths ``u`` of the clothoids ``par[eid]`` (rows
    ``x0, y0, theta0, kappa0, sharpness``), all in one generalised Fresnel evaluation."""
    x0, y0, h0, k0, sg = par[eid].T
    z = generalized_fresnel(sg * u * u, k0 * u, h0)
    return x0 + u * z.real, y0 + u * z.imag, h0 + u * (k0 + 0.5 * sg * u)


def _clothoid_distances(
    elems: list[Any],
    px: np.ndarray,
    py: np.ndarray,
    radii: np.ndarray,
    exact: np.ndarray,
    known: np.ndarray,
    smallest: float | None = None,
) -> np.ndarray:
    """Distances ``(K,)`` from the centres to a set of clothoids and the other pieces of
    the path, whose distances ``known`` ``(K,)`` are given, by branch and bound.

    Each clothoid is cut into intervals of length ``<= min rho / SCREEN_SAMPLES_PER_RADIUS``
    (at least :data:`SCREEN_MIN_CLOTHOID_INTERVALS`).  About an interval's midpoint ``m``
    (half-width ``w``) the clothoid stays within ``kappa_b w^2 / 2`` of its tangent segment
    ``p(m) +- w t(m)`` (``kappa_b`` the largest ``|curvature|`` on the clothoid, since
    ``|p(m + t) - p(m) - t t(m)| <= kappa_b t^2 / 2``), so the distance to that segment
    minus the slack bounds the interval from below and the midpoint's distance bounds the
    minimum from above.  An interval is cut into :data:`SCREEN_CLOTHOID_PARTS` (the slack
    shrinks by their square), at most :data:`SCREEN_ZOOM_ROUNDS` times, while it could hold
    a distance below the best midpoint by more than :data:`SCREEN_PRECISION`
    ``* max(1, rho)`` and, unless the circle is in ``exact``, while it also decides
    something: it could lie inside the circle by more than ``SCREEN_MARGIN`` times the
    verifier's tolerance, and no midpoint is yet inside by more than the tolerance (a
    certain hit).  All intervals of all clothoids and circles are evaluated together, one
    Fresnel evaluation per round.

    The result ``d_k`` is attained by a point of the clothoids, so the true minimum is at
    most ``d_k``; it is at least ``d_k -`` the precision, or, for a circle not in
    ``exact``, it is certainly below ``rho_k -`` the tolerance (``d_k`` is then too) or at
    least ``rho_k -`` the margin.
    """
    e_count = len(elems)
    par = np.array([[e.start.x, e.start.y, e.start.heading, e.kappa0, e.sharpness] for e in elems])
    lengths = np.array([float(e.length) for e in elems])
    kb = np.maximum(np.abs(par[:, 3]), np.abs(par[:, 3] + par[:, 4] * lengths))
    spacing = (float(np.min(radii)) if smallest is None else smallest) / SCREEN_SAMPLES_PER_RADIUS
    n = np.maximum(SCREEN_MIN_CLOTHOID_INTERVALS, np.ceil(lengths / spacing)).astype(int)
    eid = np.repeat(np.arange(e_count), n)
    first = np.cumsum(n) - n
    w = 0.5 * lengths / n
    u = (np.arange(eid.size) - first[eid] + 0.5) * (2.0 * w[eid])
    x, y, h = clothoid_poses(par, eid, u)
    ex, ey = x[:, None] - px, y[:, None] - py  # (N, K)
    dist = np.hypot(ex, ey)
    c, s = np.cos(h)[:, None], np.sin(h)[:, None]
    wi = w[eid][:, None]
    t = np.clip(-(ex * c + ey * s), -wi, wi)
    lower = np.hypot(ex + t * c, ey + t * s) - 0.5 * (kb[eid][:, None] * wi * wi)
    best = np.minimum(known, dist.min(axis=0))  # (K,)
    scale = np.maximum(1.0, radii)
    prec = SCREEN_PRECISION * scale
    inside = radii - SCREEN_MARGIN * CLEARANCE_TOLERANCE * scale
    certain = radii - CLEARANCE_TOLERANCE * scale

    def wanted(lb: np.ndarray, k: np.ndarray) -> np.ndarray:
        keep = lb < best[k] - prec[k]
        return keep & (exact[k] | ((lb < inside[k]) & (best[k] >= certain[k])))

    rows, k = np.nonzero(wanted(lower, np.broadcast_to(np.arange(len(radii)), lower.shape)))
    e = eid[rows]
    lo = np.maximum(u[rows] - w[e], 0.0)
    hi = np.minimum(u[rows] + w[e], lengths[e])
    parts = SCREEN_CLOTHOID_PARTS
    frac = (np.arange(parts) + 0.5) / parts
    for _ in range(SCREEN_ZOOM_ROUNDS):
        if e.size == 0:
            break
        half = 0.5 * (hi - lo) / parts
        uu = (lo[:, None] + (hi - lo)[:, None] * frac).ravel()
        ee, kk, ww = np.repeat(e, parts), np.repeat(k, parts), np.repeat(half, parts)
        x, y, h = clothoid_poses(par, ee, uu)
        ex, ey = x - px[kk], y - py[kk]
        dist = np.hypot(ex, ey)
        np.minimum.at(best, kk, dist)
        c, s = np.cos(h), np.sin(h)
        t = np.clip(-(ex * c + ey * s), -ww, ww)
        lb = np.hypot(ex + t * c, ey + t * s) - 0.5 * kb[ee] * ww * ww
        keep = wanted(lb, kk)
        e, k = ee[keep], kk[keep]
        lo, hi = uu[keep] - ww[keep], uu[keep] + ww[keep]
    return best


def clearances(
    path: Any,
    centres: np.ndarray,
    radii: np.ndarray,
    exact: Sequence[int] = (),
    smallest: float | None = None,
) -> np.ndarray:
    """``min |p - c_k| - rho_k`` ``(K,)`` along ``path`` for every circle: exact on lines and
    arcs, by branch and bound on clothoids (:func:`_clothoid_distances`; to
    :data:`SCREEN_PRECISION` for the circles ``exact``, elsewhere to what decides a hit),
    on PH quintics exact to rounding for the circles ``exact`` and every circle the piece
    comes within half a sample spacing of, the others sampled (and clear)
    (:func:`_ph_distances`; all of the path's quintics in one pass,
    :func:`_ph_chain_distances`), sampled and refined (:func:`_sampled_distances`) on other
    pieces.

    Sampled pieces are cut at a spacing set by the smallest radius, ``smallest`` when given
    (that of a larger set of circles of which these are some: every circle's value is then
    the one it has among all of them, each being resolved on its own)."""
    px, py = centres[:, 0], centres[:, 1]
    best = np.full(len(radii), np.inf)
    mask = np.zeros(len(radii), dtype=bool)
    mask[list(exact)] = True
    clothoids = []
    lines: list[tuple] = []
    arcs: list[tuple] = []
    quintics = []
    for piece in path_pieces(path):
        if piece[0] == "S":
            lines.append(piece[1:])
        elif piece[0] == "C":
            arcs.append(piece[1:])
        elif piece[0] == "K":
            clothoids.append(piece[1])
        elif type(piece[1]) is PHQuintic:
            quintics.append(piece[1])
        else:
            best = np.minimum(best, _sampled_distances(piece[1], px, py, radii, smallest, mask))
    if quintics:
        spacing = (
            float(np.min(radii)) if smallest is None else smallest
        ) / SCREEN_SAMPLES_PER_RADIUS
        best = np.minimum(best, _ph_chain_distances(quintics, px, py, radii, spacing, mask))
    if len(radii) * (len(lines) + len(arcs)) <= SCALAR_PAIRS:
        (near,) = line_arc_distances([(lines, arcs, px.tolist(), py.tolist())])
        best = np.minimum(best, near)
    else:
        if lines:
            best = np.minimum(best, _lines_distances(px, py, lines).min(axis=0))
        if arcs:
            best = np.minimum(best, _arcs_distances(px, py, arcs).min(axis=0))
    if clothoids:
        best = _clothoid_distances(clothoids, px, py, radii, mask, best, smallest)
    return best - radii
