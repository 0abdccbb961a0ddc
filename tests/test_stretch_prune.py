"""The stretch's proven shortcuts against the computations they replace.

Each shortcut claims to give what the full computation gives, bit for bit: the bisection of a
non-decreasing knob's resampled bracket (its roots), the ends-and-length screen of a leg's
obstacle depth, the batch test of detour scans with nothing to solve, the first leg's detour
scans measured ahead of their batch, and the plan memo's leg lengths.
"""

from __future__ import annotations

import math

import numpy as np

from planner.curves import dubins
from planner.geometry import Circle, Pose
from planner.heuristics.stretch import (
    SOLVE_TOLERANCE,
    StretchMemo,
    _Detours,
    _dubins_knobs,
    _Obstacles,
    _roots,
    _scan,
)
from planner.safety import CLEARANCE_TOLERANCE

KAPPA_MAX = 0.2
R_MIN = 1.0 / KAPPA_MAX


def _random_pair(rng: np.random.Generator, spread: float) -> tuple[Pose, Pose]:
    a = Pose(*rng.uniform(-spread, spread, 2), rng.uniform(-math.pi, math.pi))
    b = Pose(*rng.uniform(-spread, spread, 2), rng.uniform(-math.pi, math.pi))
    return a, b


def test_shortest_length_is_non_decreasing_in_the_radius() -> None:
    # Dubins' theorem, as the kernel computes it: dense radii on random pose pairs (the
    # property the bisection of a shortest-word knob rests on).
    rng = np.random.default_rng(11)
    for _ in range(300):
        a, b = _random_pair(rng, 40.0)
        radii = np.sort(np.concatenate([np.geomspace(0.2, 80.0, 300), rng.uniform(0.2, 80, 100)]))
        y = [dubins.shortest_length_and_turning(a, b, float(r))[0] for r in radii]
        assert all(q >= p for p, q in zip(y[:-1], y[1:], strict=True))


def test_bisected_brackets_of_monotone_knobs_give_the_full_resampling_roots() -> None:
    # The shortest word's knob (and any value its scan brackets, across jumps to a loop or
    # continuous): roots with the bisection are the roots with all resampled points.
    rng = np.random.default_rng(12)
    checked = crossings = 0
    for _ in range(150):
        a, b = _random_pair(rng, 30.0)
        leg = dubins.shortest(a, b, float(rng.uniform(1.0, 2.0)) * R_MIN)
        cap = float(rng.uniform(3.0, 15.0)) * leg.length
        knob = next(k for k in _dubins_knobs(0, leg, R_MIN, cap) if k.name == "shortest")
        assert knob.monotone and knob.point() is not None
        need = leg.length + float(rng.uniform(0.01, 2.0)) * leg.length
        sc = _scan(knob, need, -math.inf)
        values = [need, *rng.uniform(sc.y.min(), sc.y.max(), 3).tolist()]
        if len(sc.y) > 1:
            values.append(float(sc.y[-2]))  # a sample exactly on the value
        for value in values:
            tol = SOLVE_TOLERANCE * value
            args = (knob.measure, sc.x, sc.y, sc.turn, value, sc.origin, tol, knob.measure_many)
            full = list(_roots(*args))
            fast = list(_roots(*args, point=knob.point()))
            assert fast == full
            checked += 1
            crossings += bool(full)
    assert checked >= 600 and crossings >= 50


def _random_legs_and_circles(rng: np.random.Generator):
    a, b = _random_pair(rng, 30.0)
    leg = dubins.shortest(a, b, float(rng.uniform(1.0, 2.0)) * R_MIN)
    # Circles around the leg: some far, some just touching (a sampled point's distance
    # plus or minus a rounding-sized amount), some crossing.
    pts = leg.poses(np.linspace(0.0, leg.length, 50))[:, :2]
    circles = []
    for _ in range(int(rng.integers(1, 4))):
        p = pts[int(rng.integers(len(pts)))]
        direction = rng.uniform(-math.pi, math.pi)
        gap = float(rng.choice([rng.uniform(-3.0, 60.0), rng.uniform(-1e-9, 1e-9)]))
        radius = float(rng.uniform(0.5, 6.0))
        centre = p + (radius + gap + 0.5) * np.array([math.cos(direction), math.sin(direction)])
        circles.append(Circle((float(centre[0]), float(centre[1])), radius))
    return leg, circles


class _Obstacle:
    def __init__(self, circle: Circle) -> None:
        self.safety_circle = circle


def test_far_screen_never_changes_a_depth() -> None:
    # The ends-and-length screen decides depth 0 only where the clearance screen's sum is
    # 0.0: every random leg's depth with it is the depth without it, bit for bit.
    rng = np.random.default_rng(13)
    screened = 0
    for _ in range(600):
        leg, circles = _random_legs_and_circles(rng)
        obs = _Obstacles.of([_Obstacle(c) for c in circles], 0.5)
        with_screen = obs.depth((leg,))
        far = obs._far(leg)
        margins = obs._screened_margins(leg)
        tol = CLEARANCE_TOLERANCE * np.maximum(1.0, obs.radii)
        without = float(np.sum(-margins[margins < -tol]))
        assert with_screen == without
        if far:
            assert bool(np.all(margins >= 0.0))
            screened += 1
    assert 50 <= screened < 600


def _random_detours(rng: np.random.Generator, memo: StretchMemo | None = None) -> _Detours:
    n = int(rng.integers(2, 5))
    poses = [Pose(*rng.uniform(-40.0, 40.0, 2), rng.uniform(-math.pi, math.pi))]
    while len(poses) < n + 1:
        p = Pose(*rng.uniform(-40.0, 40.0, 2), rng.uniform(-math.pi, math.pi))
        if math.hypot(p.x - poses[-1].x, p.y - poses[-1].y) > 2.5 * R_MIN:
            poses.append(p)
    legs = [dubins.shortest(a, b, R_MIN) for a, b in zip(poses[:-1], poses[1:], strict=True)]
    current = [float(leg.length) for leg in legs]
    deficit = float(rng.uniform(0.01, 0.6)) * min(current)
    return _Detours(
        tuple(legs), tuple(poses), "dubins", KAPPA_MAX, math.nan, current, deficit, memo=memo
    )


def test_rootless_batch_test_is_each_scans_own_search() -> None:
    # A scan the batch test calls rootless has no sample within tol and no sign change
    # (its own _sign_brackets finds nothing), and every other scan has something to solve.
    rng = np.random.default_rng(14)
    rootless = solvable = 0
    for _ in range(40):
        detours = _random_detours(rng)
        tol = SOLVE_TOLERANCE * (sum(detours.current) + detours.deficit)
        for turn in (0.0, -math.pi / 2, math.pi / 4):
            for i in range(len(detours.current)):
                for side in (1, -1):
                    value = detours.current[i] + detours.deficit
                    flag = detours.rootless(i, side, turn, value, tol)
                    own = detours.scan(i, side, turn).sign_brackets(value, tol)
                    assert flag == (own == [])
                    if flag:
                        assert detours.first_root(detours.scan(i, side, turn), value, tol) is None
                    rootless += flag
                    solvable += not flag
    assert rootless >= 50 and solvable >= 50


def test_first_legs_scans_are_those_of_the_whole_batch() -> None:
    # The first leg's parallel scans measured ahead of the rest are the rows the whole
    # batch gives them, and so are the rest's.
    rng = np.random.default_rng(15)
    for _ in range(30):
        seed = int(rng.integers(1 << 30))
        ahead = _random_detours(np.random.default_rng(seed))
        whole = _random_detours(np.random.default_rng(seed))
        whole._scan_dubins_batch([0.0])
        legs = list(range(len(ahead.current)))
        first = int(rng.integers(len(legs)))
        for i in [first, *legs]:
            for side in (1, -1):
                a, w = ahead.scan(i, side), whole.scan(i, side)
                assert np.array_equal(a.y, w.y) and np.array_equal(a.turn, w.turn)
                assert a.key == w.key


def test_memo_leg_lengths_are_the_kernels() -> None:
    rng = np.random.default_rng(16)
    memo = StretchMemo()
    for _ in range(200):
        a, b = _random_pair(rng, 30.0)
        r = float(rng.uniform(1.0, 8.0))
        first = memo.shortest_leg(a, b, r)
        assert first == dubins.shortest_length_and_turning(a, b, r)
        assert memo.shortest_leg(a, b, r) is first
