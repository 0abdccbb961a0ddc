"""The cooperative loop's shortcuts for clothoid (and Dubins) legs decide what the work they
spare would decide.

* LENGTH_SWAP_RULE's grid measured one extension at a time
  (:func:`planner.heuristics.cooperative._swap_grid_brackets`) yields the brackets of the
  whole grid (:func:`~planner.heuristics.cooperative._swap_lengths` over every row, then
  :func:`~planner.heuristics.cooperative._swap_brackets`), in their order;
* :func:`planner.heuristics.conflicts.meets_obstacle`'s piece-start test: where it claims a
  hit, the verifier (:func:`planner.safety.obstacle_conflicts`) reports one, and the
  function's answer is the verifier's on every case;
* :func:`~planner.heuristics.conflicts.obstacle_hits` with ``screened=True`` on circles a
  screen did not find clear gives the hits of the screened call.

Cases are seeded random pose pairs, legs and circles placed across, along and near them.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from planner.curves import clothoid, dubins
from planner.curves.path import Chain
from planner.geometry import Circle, Pose
from planner.heuristics import conflicts, cooperative
from planner.heuristics.clearance import SCREEN_MARGIN, clearances
from planner.safety import CLEARANCE_TOLERANCE, obstacle_conflicts

#: Random cases per test (each builds legs or a grid; the claims are exact equalities).
CASES = 150


def _pose(rng: np.random.Generator, scale: float = 30.0) -> Pose:
    return Pose(*rng.uniform(-scale, scale, 2), float(rng.uniform(-math.pi, math.pi)))


def _grid(rng: np.random.Generator, n_ext: int, n_turns: int) -> np.ndarray:
    """A swap-like grid ``(E, H, 3)``: points along a ray, headings turned about one."""
    base = rng.uniform(-10.0, 10.0, 2)
    away = rng.normal(size=2)
    away /= np.hypot(*away)
    step = float(rng.uniform(0.2, 2.0))
    rows = np.empty((n_ext, n_turns, 3))
    rows[:, :, :2] = (base + step * np.arange(n_ext)[:, None] * away)[:, None, :]
    rows[:, :, 2] = float(rng.uniform(-math.pi, math.pi)) + cooperative._swap_turns(n_turns)
    return rows


@pytest.mark.parametrize("family", ["clothoid", "dubins"])
def test_swap_grid_by_extension_is_the_whole_grid(family: str) -> None:
    rng = np.random.default_rng(20261214 if family == "clothoid" else 5)
    nonempty = 0
    for _ in range(CASES // 3):
        kappa = float(10.0 ** rng.uniform(-1.2, -0.3))
        cfg = SimpleNamespace(
            family=family,
            kappa={"U": kappa},
            sharpness={"U": kappa * kappa * float(10.0 ** rng.uniform(-0.5, 0.5))},
        )
        a, b = _pose(rng), _pose(rng)
        n_ext, n_turns = int(rng.integers(1, 9)), 2 * int(rng.integers(2, 19))
        rows = _grid(rng, n_ext, n_turns)
        inside = [bool(v) for v in rng.random(n_ext) < 0.25]
        whole = cooperative._swap_lengths("U", a, b, rows.reshape(-1, 3), cfg)
        whole = whole.reshape(n_ext, n_turns)
        whole[inside] = math.nan
        # Targets that cut the grid's lengths (and one below all of them).
        finite = whole[np.isfinite(whole)]
        targets = [float(np.min(finite)) - 1.0] if finite.size else [1.0]
        if finite.size:
            targets += [float(v) for v in rng.choice(finite, 3)]
            targets += [float(np.median(finite)) + 1e-3]
        for target in targets:
            want = cooperative._swap_brackets(whole, target)
            got = list(cooperative._swap_grid_brackets("U", a, b, rows, inside, target, cfg))
            assert got == want
            nonempty += bool(want)
    assert nonempty > CASES // 6


def _legs(rng: np.random.Generator, family: str, kappa: float) -> object:
    a, b = _pose(rng), _pose(rng)
    if family == "dubins":
        return dubins.shortest(a, b, 1.0 / kappa)
    first = clothoid.cc_path(a, b, kappa, kappa * kappa)
    c = _pose(rng)
    return Chain([first, clothoid.cc_path(b, c, kappa, kappa * kappa)])


def _circles_about(rng: np.random.Generator, path: object, r: float) -> list[Circle]:
    """Circles centred near points of the path (deep, shallow, tangent-ish) and far away."""
    length = float(path.length)
    s = rng.uniform(0.0, length, 4)
    pts = path.poses(s)[:, :2]
    out = []
    for (x, y), kind in zip(pts, rng.integers(0, 4, len(pts)), strict=True):
        radius = float(rng.uniform(0.5, 6.0))
        if kind == 0:  # deep: the path passes near the centre
            off = rng.normal(0.0, 0.2 * radius, 2)
        elif kind == 1:  # about tangent to the inflated circle
            d = rng.normal(size=2)
            off = (radius + r) * (1.0 + float(rng.normal(0.0, 1e-9))) * d / np.hypot(*d)
        elif kind == 2:
            off = rng.normal(0.0, 2.0 * (radius + r), 2)
        else:  # far
            off = np.array([200.0, -150.0])
        out.append(Circle((float(x + off[0]), float(y + off[1])), radius))
    return out


@pytest.mark.parametrize("family", ["clothoid", "dubins"])
def test_meets_obstacle_piece_starts_agree_with_the_verifier(family: str) -> None:
    rng = np.random.default_rng(77 if family == "clothoid" else 78)
    claimed = both = 0
    for _ in range(CASES):
        kappa = float(10.0 ** rng.uniform(-1.2, -0.3))
        path = _legs(rng, family, kappa)
        r = float(rng.uniform(0.1, 2.0))
        circles = _circles_about(rng, path, r)
        truth = bool(obstacle_conflicts(path, circles, r))
        if conflicts._joint_certainly_inside(path, circles, r):
            claimed += 1
            assert truth
        got = conflicts.meets_obstacle(path, circles, r)
        assert got == truth
        assert got == bool(conflicts.obstacle_hits(path, circles, r))
        both += truth
    # The piece-start test decides many cases, and not every hit.
    assert claimed > CASES // 10 and both > claimed


def test_piece_start_test_says_nothing_on_bad_input() -> None:
    path = dubins.shortest(Pose(0.0, 0.0, 0.0), Pose(20.0, 0.0, 0.0), 5.0)
    on = [Circle((0.0, 0.0), 3.0)]
    assert conflicts._joint_certainly_inside(path, on, 1.0)
    for r in (0.0, -1.0, math.nan, math.inf, "x"):
        assert not conflicts._joint_certainly_inside(path, on, r)  # type: ignore[arg-type]
    assert not conflicts._joint_certainly_inside(path, [object()], 1.0)
    with pytest.raises(ValueError):
        conflicts.meets_obstacle(path, on, -1.0)


@pytest.mark.parametrize("family", ["clothoid", "dubins"])
def test_screened_hits_are_the_hits(family: str) -> None:
    rng = np.random.default_rng(91 if family == "clothoid" else 92)
    found = 0
    for _ in range(CASES):
        kappa = float(10.0 ** rng.uniform(-1.2, -0.3))
        path = _legs(rng, family, kappa)
        r = float(rng.uniform(0.1, 2.0))
        circles = _circles_about(rng, path, r)
        centres = np.array([c.center for c in circles], dtype=float)
        radii = np.array([c.radius for c in circles], dtype=float) + r
        tol = CLEARANCE_TOLERANCE * np.maximum(1.0, radii)
        # The waypoint repair's screen: every circle at once, the near ones asked.
        near = np.flatnonzero(clearances(path, centres, radii) < -SCREEN_MARGIN * tol)
        if near.size == 0:
            continue
        subset = [circles[j] for j in near]
        want = conflicts.obstacle_hits(path, subset, r)
        got = conflicts.obstacle_hits(path, subset, r, screened=True)
        assert len(got) == len(want)
        for g, w in zip(got, want, strict=True):
            assert (g.obstacle_index, g.entry_s, g.exit_s, g.deepest_s, g.depth) == (
                w.obstacle_index,
                w.entry_s,
                w.exit_s,
                w.deepest_s,
                w.depth,
            )
            assert np.array_equal(g.entry_point, w.entry_point)
            assert np.array_equal(g.exit_point, w.exit_point)
        found += len(want)
    assert found > CASES // 4
