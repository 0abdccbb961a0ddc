"""The scalar line and arc clearance kernel (:func:`planner.heuristics.clearance.
line_arc_distances`) on Dubins paths: bit for bit the numpy line and arc distances it stands
in for (whatever the pieces and points, including tangent points, arc centres and points on
an arc's sweep boundary, where :mod:`math`'s and numpy's ``atan2`` may decide differently),
and against dense samples of the path's own poses (an independent evaluation)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.curves.dubins import WORDS, DubinsPath
from planner.geometry import Pose
from planner.heuristics import clearance as cl

#: The dense-sample reference evaluates the path's own poses (another formula), so it agrees
#: with the closed forms only to rounding: a few hundred ulps of the path's extent.
DENSE_RTOL = 1e-12
#: Dense samples per path for the independent reference: the true minimum is within half a
#: spacing below their minimum (1-Lipschitz in arc length).
DENSE = 20000


def _random_path(rng: np.random.Generator, heading_span: float = math.pi) -> DubinsPath:
    word = WORDS[int(rng.integers(len(WORDS)))]
    n_radii = 3 if word in ("RLR", "LRL") else 2
    lengths = rng.uniform(0.0, 25.0, 3)
    # Zero-length pieces occur (a word degenerating to a single turn or a straight).
    lengths[rng.random(3) < 0.15] = 0.0
    return DubinsPath(
        Pose(*rng.uniform(-40.0, 40.0, 2), rng.uniform(-heading_span, heading_span)),
        word,
        tuple(rng.uniform(0.3, 12.0, n_radii)),
        tuple(lengths),
    )


def _special_centres(path: DubinsPath, rng: np.random.Generator) -> np.ndarray:
    """Centres on the pieces' critical places: arcs' centres (by the screen's own formula,
    so exactly ``rp == 0``), the pieces' ends, points on lines and arcs, and points on (and
    a few ulps either side of) an arc's sweep boundary rays, where the radial and end
    distances meet and the two ``atan2`` may disagree."""
    out = []
    for piece in cl.path_pieces(path):
        if piece[0] == "S":
            _, x, y, h, length = piece
            s = rng.uniform(0.0, length)
            out += [(x, y), (x + s * math.cos(h), y + s * math.sin(h))]
            continue
        _, x, y, h, k, length = piece
        ox, oy = x - math.sin(h) / k, y + math.cos(h) / k
        phi0 = h - math.copysign(0.5 * math.pi, k)
        on = phi0 + k * rng.uniform(0.0, length)
        out += [(ox, oy), (x, y), (ox + math.cos(on) / abs(k), oy + math.sin(on) / abs(k))]
        for phi in (phi0, phi0 + k * length):
            for nudge in (0.0, 1e-16, -1e-16, 4e-16, -4e-16):
                r = rng.uniform(0.0, 3.0 / abs(k))
                out.append((ox + r * math.cos(phi + nudge), oy + r * math.sin(phi + nudge)))
    return np.array(out, dtype=float)


def _math_distances(path: DubinsPath, centres: np.ndarray) -> np.ndarray:
    """The same closed forms with :mod:`math`'s ``hypot`` and ``atan2`` throughout (what
    the kernel must not be: it rounds differently from the numpy route here and there)."""
    out = []
    pieces = cl.path_pieces(path)
    for qx, qy in centres.tolist():
        best = math.inf
        for piece in pieces:
            if piece[0] == "S":
                _, x, y, h, length = piece
                dx, dy = math.cos(h), math.sin(h)
                wx, wy = qx - x, qy - y
                t = wx * dx + wy * dy
                if t <= 0.0:
                    d = math.hypot(wx, wy)
                elif t >= length:
                    d = math.hypot(wx - length * dx, wy - length * dy)
                else:
                    d = abs(wx * dy - wy * dx)
            else:
                x, y, ox, oy, a, turn, sgn, phi0, ex, ey = cl._arc_constants(*piece[1:])
                rx, ry = qx - ox, qy - oy
                rp = math.hypot(rx, ry)
                if rp == 0.0 or (sgn * (math.atan2(ry, rx) - phi0)) % (2 * math.pi) <= turn:
                    d = abs(rp - a)
                else:
                    d = min(math.hypot(qx - x, qy - y), math.hypot(qx - ex, qy - ey))
            best = min(best, d)
        out.append(best)
    return np.array(out)


def _scalar_clearances(path: DubinsPath, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    pieces = cl.path_pieces(path)
    lines = [p[1:] for p in pieces if p[0] == "S"]
    arcs = [p[1:] for p in pieces if p[0] == "C"]
    (got,) = cl.line_arc_distances([(lines, arcs, centres[:, 0].tolist(), centres[:, 1].tolist())])
    return np.array(got) - radii


def _numpy_clearances(path: DubinsPath, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    px, py = centres[:, 0], centres[:, 1]
    pieces = cl.path_pieces(path)
    lines = [p[1:] for p in pieces if p[0] == "S"]
    arcs = [p[1:] for p in pieces if p[0] == "C"]
    best = np.full(len(radii), np.inf)
    if lines:
        best = np.minimum(best, cl._lines_distances(px, py, lines).min(axis=0))
    if arcs:
        best = np.minimum(best, cl._arcs_distances(px, py, arcs).min(axis=0))
    return best - radii


@pytest.mark.parametrize("heading_span", [math.pi, 1e3])
def test_scalar_dubins_screen_is_the_numpy_screen_bit_for_bit(heading_span: float) -> None:
    rng = np.random.default_rng(20240611)
    naive_differs = 0
    for _ in range(400):
        path = _random_path(rng, heading_span)
        centres = np.vstack(
            [_special_centres(path, rng), rng.uniform(-80.0, 80.0, (int(rng.integers(1, 9)), 2))]
        )
        radii = rng.uniform(0.1, 10.0, len(centres))
        got = _scalar_clearances(path, centres, radii)
        want = _numpy_clearances(path, centres, radii)
        assert got.shape == want.shape == (len(centres),)
        assert np.array_equal(got, want), np.flatnonzero(got != want)
        naive_differs += not np.array_equal(_math_distances(path, centres) - radii, want)
    # The comparison is not vacuous: math's hypot / atan2 alone would round differently.
    assert naive_differs > 0


def test_scalar_kernel_batches_jobs_as_one() -> None:
    # Many paths in one call (one hypot for all pairs) give each path's own values.
    rng = np.random.default_rng(11)
    paths = [_random_path(rng) for _ in range(30)]
    jobs, wants = [], []
    for path in paths:
        centres = np.vstack([_special_centres(path, rng), rng.uniform(-80.0, 80.0, (3, 2))])
        centres = centres[: int(rng.integers(0, len(centres) + 1))]
        pieces = cl.path_pieces(path)
        lines = [p[1:] for p in pieces if p[0] == "S"]
        arcs = [p[1:] for p in pieces if p[0] == "C"]
        jobs.append((lines, arcs, centres[:, 0].tolist(), centres[:, 1].tolist()))
        wants.append(_numpy_clearances(path, centres, np.zeros(len(centres))))
    jobs.append(([], [], [1.0, 2.0], [3.0, 4.0]))  # no pieces: nothing is near
    wants.append(np.full(2, np.inf))
    got = cl.line_arc_distances(jobs)
    assert len(got) == len(jobs)
    for g, w in zip(got, wants, strict=True):
        assert np.array_equal(np.array(g, dtype=float).reshape(-1), w)


def test_scalar_dubins_screen_matches_dense_samples() -> None:
    # Independent of the screen's formulas: the path's own poses, densely.  Every value is
    # attained (never above the dense minimum by more than rounding) and within half a
    # spacing below it; tangent circles (radius = the dense distance) come out ~0.
    rng = np.random.default_rng(7)
    for _ in range(60):
        path = _random_path(rng)
        if path.length == 0.0:
            continue
        centres = np.vstack([_special_centres(path, rng), rng.uniform(-60.0, 60.0, (6, 2))])
        s = np.linspace(0.0, path.length, DENSE + 1)
        q = path.poses(s)[:, :2]
        dense = np.hypot(q[:, None, 0] - centres[:, 0], q[:, None, 1] - centres[:, 1]).min(axis=0)
        scale = max(1.0, float(np.max(np.abs(centres))), path.length)
        got = _scalar_clearances(path, centres, dense)  # tangent circles
        assert np.all(got <= DENSE_RTOL * scale)
        assert np.all(got >= -0.5 * path.length / DENSE - DENSE_RTOL * scale)


@pytest.mark.parametrize("count", [1, 3, cl.SCALAR_PAIRS // 3, cl.SCALAR_PAIRS // 3 + 1])
def test_clearances_dispatch_either_side_of_the_threshold(count: int) -> None:
    # Either side of the threshold clearances() gives the numpy route's values bit for bit,
    # and ignores ``exact`` / ``smallest`` (lines and arcs are exact anyway).
    rng = np.random.default_rng(count)
    for _ in range(50):
        path = _random_path(rng)
        centres = np.vstack([_special_centres(path, rng), rng.uniform(-60.0, 60.0, (count, 2))])
        centres = centres[rng.permutation(len(centres))[:count]]
        radii = rng.uniform(0.1, 10.0, count)
        want = _numpy_clearances(path, centres, radii)
        for got in (
            cl.clearances(path, centres, radii),
            cl.clearances(path, centres, radii, exact=[0], smallest=0.05),
        ):
            assert np.array_equal(got, want)
