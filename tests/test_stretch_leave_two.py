"""LEAVE_TWO_OUT_RULE: the multi-detour stage's all-but-two groups, and its depth pruning.

The stage's groups are enumerated independently here (every leg, every leg but one, every
pair left out, legs ranked by their branches' gains) and compared with the candidates it
yields; and whole stretches with the stage's depth pruning are compared with the same
stretches without it (the pruning claims never to change the stretch chosen).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from planner.curves import dubins
from planner.geometry import Circle, Pose
from planner.heuristics import stretch as st
from planner.heuristics.stretch import (
    SOLVE_TOLERANCE,
    STAGE_LIMIT,
    STRETCH_TOLERANCE,
    _Detours,
    _multi_detour_candidates,
    stretch_to_length,
)

KAPPA_MAX = 0.2
R_MIN = 1.0 / KAPPA_MAX


class _Obstacle:
    def __init__(self, circle: Circle) -> None:
        self.safety_circle = circle


def _short_legs(rng: np.random.Generator, n: int) -> tuple[list[Pose], list]:
    """Legs of a few minimum radii, each with little room for a detour's S-bend."""
    poses = [Pose(0.0, 0.0, float(rng.uniform(-0.3, 0.3)))]
    while len(poses) < n + 1:
        p = poses[-1]
        step = float(rng.uniform(2.5, 5.0)) * R_MIN
        h = p.heading + float(rng.uniform(-0.6, 0.6))
        poses.append(Pose(p.x + step * math.cos(h), p.y + step * math.sin(h), h))
    legs = [dubins.shortest(a, b, R_MIN) for a, b in zip(poses[:-1], poses[1:], strict=True)]
    return poses, legs


def _groups(gains: list[float], deficit: float, tol: float) -> list[frozenset[int]]:
    """The spread groups the rule tries, as sets of legs, in order (independent of the
    stage: from the legs' gains alone)."""
    useful = [leg for leg, g in sorted(gains_items(gains), key=lambda t: -t[1]) if g > tol]
    n_best = len(gains)
    out = []
    left_outs: list[tuple[int, ...]] = [(), *((k,) for k in range(len(useful)))]
    left_outs += [(j, k) for j in range(len(useful)) for k in range(j + 1, len(useful))]
    pairs_left = STAGE_LIMIT - (2 + n_best)
    for left in left_outs:
        group = [leg for k, leg in enumerate(useful) if k not in left]
        if len(group) < 2 or sum(gains[leg] for leg in group) < deficit + tol:
            continue
        if len(left) == 2:
            if pairs_left <= 0:
                break
            pairs_left -= 1
        out.append(frozenset(group))
    return out


def gains_items(gains: list[float]) -> list[tuple[int, float]]:
    return list(enumerate(gains))


def _greedy(gains: list[float], deficit: float, tol: float) -> frozenset[int]:
    """The greedy candidate's legs: largest gains first until the rest fits the next."""
    rest, legs = deficit, set()
    for leg, g in sorted(gains_items(gains), key=lambda t: -t[1]):
        legs.add(leg)
        if g >= rest - tol:
            break
        rest -= g
    return frozenset(legs)


def _gains(detours: _Detours) -> list[float]:
    """Each leg's largest gain on its continuous parallel branch (either side)."""
    out = []
    for i, cur in enumerate(detours.current):
        best = -math.inf
        for side in (1, -1):
            sc = detours.scan(i, side)
            best = max(best, float(np.max(sc.y[: sc.prefix])) - cur)
        out.append(best)
    return out


def test_spread_groups_are_all_legs_all_but_one_and_all_but_two() -> None:
    rng = np.random.default_rng(31)
    with_pairs = 0
    for _ in range(40):
        n = int(rng.integers(3, 7))
        poses, legs = _short_legs(rng, n)
        current = [float(leg.length) for leg in legs]
        probe = _Detours(tuple(legs), tuple(poses), "dubins", KAPPA_MAX, math.nan, current, 1.0)
        positive = sorted(g for g in _gains(probe) if g > 0.0)
        if len(positive) < 3:
            continue
        # A deficit the largest gains must share: above the largest, below all but two.
        deficit = float(rng.uniform(positive[-1], sum(positive[1:])))
        tol = SOLVE_TOLERANCE * (sum(current) + deficit)
        detours = _Detours(
            tuple(legs), tuple(poses), "dubins", KAPPA_MAX, math.nan, current, deficit
        )
        # The scans' offsets depend on the need: the gains of this deficit's scans.
        gains = _gains(detours)
        found = list(_multi_detour_candidates(detours, tol))
        expected = [_greedy(gains, deficit, tol), *_groups(gains, deficit, tol)]
        spread = [frozenset(c.legs) for c in found]
        # The candidates are these groups in order, each present unless a share had no root
        # on its branch.
        it = iter(expected)
        for legs_of in spread:
            assert any(legs_of == g for g in it)
        for cand in found:
            new_legs, _, _ = st._assemble(cand, tuple(legs), tuple(poses))
            total = math.fsum(float(leg.length) for leg in new_legs)
            assert abs(total - (sum(current) + deficit)) <= STRETCH_TOLERANCE * total
        assert len(found) <= STAGE_LIMIT
        with_pairs += sum(len(g) == len([x for x in gains if x > tol]) - 2 for g in spread)
    assert with_pairs > 0


def _uncounted(reason: str) -> str:
    return re.sub(r"every one of the \d+ stretches", "every one of the stretches", reason)


def _unpruned(detours: _Detours, tol: float, too_deep=None):  # noqa: ANN001, ANN202
    return _multi_detour_candidates(detours, tol, None)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_depth_pruning_never_changes_the_stretch(
    seed: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Short legs among circles on and near the path: every candidate before the
    # multi-detours usually meets one, and so do many of theirs.
    rng = np.random.default_rng(100 + seed)
    multi = 0
    for _ in range(25):
        n = int(rng.integers(4, 7))
        poses, legs = _short_legs(rng, n)
        total = sum(float(leg.length) for leg in legs)
        pts = np.concatenate([leg.poses(np.linspace(0.0, leg.length, 20))[:, :2] for leg in legs])
        circles = []
        for _ in range(int(rng.integers(2, 6))):
            p = pts[int(rng.integers(len(pts)))] + rng.normal(0.0, 3.0, 2)
            circles.append(Circle((float(p[0]), float(p[1])), float(rng.uniform(0.5, 2.5))))
        obstacles = [_Obstacle(c) for c in circles]
        target = total * (1.0 + float(rng.uniform(0.02, 0.08)))
        kwargs = {"obstacles": obstacles, "safety_radius": 0.5}
        pruned = stretch_to_length("U", poses, legs, "dubins", target, KAPPA_MAX, **kwargs)
        with monkeypatch.context() as m:
            m.setattr(st, "_multi_detour_candidates", _unpruned)
            full = stretch_to_length("U", poses, legs, "dubins", target, KAPPA_MAX, **kwargs)
        # The same stretch; only the count of stretches measured may be smaller.
        assert (pruned.how, pruned.exact) == (full.how, full.exact)
        assert _uncounted(pruned.reason) == _uncounted(full.reason)
        assert pruned.poses == full.poses
        assert [float(leg.length) for leg in pruned.legs] == [float(x.length) for x in full.legs]
        multi += len(pruned.added) >= 2
    assert multi > 0
