"""The clothoid stretch's shortcuts against the computations they replace.

:data:`~planner.heuristics.stretch.CC_DUBINS_BOUND_RULE` (turned CC detour scans proven to lie
above their need by Dubins lengths are not measured) and the CC knobs' shared words (a leg's
word knob and any-word knob reuse each other's ``cc_words``) claim to give what the full
computation gives, bit for bit.  Checked here: the bound itself on random pose pairs (the
CC kernel's lengths are never below it), and whole stretches and detour stages with and
without the shortcuts on random cases.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.curves import clothoid, dubins
from planner.geometry import Circle, Pose
from planner.heuristics import stretch as st
from planner.heuristics.stretch import (
    CC_DETOUR_TURNS,
    CC_DUBINS_BOUND_RTOL,
    DETOUR_TURNS,
    SOLVE_TOLERANCE,
    _cc_geometry,
    _detour_candidates,
    _Detours,
    _multi_detour_candidates,
    stretch_to_length,
)

KAPPA_MAX = 0.2
R_MIN = 1.0 / KAPPA_MAX
SIGMA = KAPPA_MAX**2


class _Obstacle:
    def __init__(self, circle: Circle) -> None:
        self.safety_circle = circle


def _random_poses(rng: np.random.Generator, n: int, spread: float, gap: float) -> list[Pose]:
    poses = [Pose(*rng.uniform(-spread, spread, 2), rng.uniform(-math.pi, math.pi))]
    while len(poses) < n:
        p = Pose(*rng.uniform(-spread, spread, 2), rng.uniform(-math.pi, math.pi))
        if math.hypot(p.x - poses[-1].x, p.y - poses[-1].y) > gap * R_MIN:
            poses.append(p)
    return poses


def test_cc_lengths_are_never_below_the_dubins_bound() -> None:
    # Dubins' theorem as the two kernels compute it: random pairs (some nearly straight
    # ahead, where the CC and Dubins paths are both the segment), peaks and sharpnesses.
    rng = np.random.default_rng(31)
    n = 4000
    tight = 0
    for _ in range(6):
        kappa = float(rng.uniform(0.05, 0.5))
        sigma = float(rng.uniform(0.2, 3.0)) * kappa**2
        a = np.column_stack(
            [rng.uniform(-40, 40, n), rng.uniform(-40, 40, n), rng.uniform(-math.pi, math.pi, n)]
        )
        b = np.column_stack(
            [rng.uniform(-40, 40, n), rng.uniform(-40, 40, n), rng.uniform(-math.pi, math.pi, n)]
        )
        # A quarter straight ahead (heading along the chord, tiny offsets): the tight cases.
        k = n // 4
        chord = np.arctan2(b[:k, 1] - a[:k, 1], b[:k, 0] - a[:k, 0])
        a[:k, 2] = chord + rng.uniform(-1e-6, 1e-6, k)
        b[:k, 2] = chord + rng.uniform(-1e-6, 1e-6, k)
        cc = clothoid.cc_lengths_and_turning(a, b, _cc_geometry(kappa, sigma)).length
        du = dubins.lengths_and_turning(a, b, np.full(n, 1.0 / kappa), rowwise=False).length
        finite = np.isfinite(cc)
        assert bool(np.all(cc[finite] >= du[finite] * (1.0 - CC_DUBINS_BOUND_RTOL)))
        tight += int(np.sum(finite & (cc - du <= 1e-6 * du)))
    assert tight >= 100  # the margin is exercised where the two are equal


def _random_detours(rng: np.random.Generator) -> tuple[_Detours, float]:
    n = int(rng.integers(2, 5))
    poses = _random_poses(rng, n + 1, 40.0, 3.0)
    legs = [
        clothoid.cc_path(a, b, KAPPA_MAX, SIGMA) for a, b in zip(poses[:-1], poses[1:], strict=True)
    ]
    current = [float(leg.length) for leg in legs]
    deficit = float(rng.uniform(0.01, 0.8)) * min(current)
    detours = _Detours(tuple(legs), tuple(poses), "clothoid", KAPPA_MAX, SIGMA, current, deficit)
    return detours, SOLVE_TOLERANCE * (sum(current) + deficit)


def _unscreened(monkeypatch: pytest.MonkeyPatch) -> None:
    """The computation without the shortcuts: no scan is proven above its need, and the
    CC knobs measure every word afresh."""
    monkeypatch.setattr(_Detours, "above_need", lambda self, *args: False)
    measure = st._cc_measure

    def fresh(start, end, word, kappa, sigma, seen=None):  # noqa: ANN001, ANN202
        return measure(start, end, word, kappa, sigma)

    monkeypatch.setattr(st, "_cc_measure", fresh)


def _summary(cands: list) -> list:
    return [
        (
            c.how,
            c.description,
            sorted(c.legs),
            [
                repr(float(part.length))
                for i in sorted(c.legs)
                for part in (c.legs[i] if isinstance(c.legs[i], tuple) else (c.legs[i],))
            ],
            [(k, p.x, p.y, p.heading) for k, p in c.detour],
        )
        for c in cands
    ]


def test_screened_scans_are_rootless_and_the_detour_stages_unchanged(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # Every scan the bound proves above its need has, measured, no sample within tol and
    # no sign change; the detour stages yield the same candidates with and without it.
    rng = np.random.default_rng(32)
    proven = kept = 0
    seeds = [int(s) for s in rng.integers(1 << 30, size=40)]
    screened = []
    for seed in seeds:
        detours, tol = _random_detours(np.random.default_rng(seed))
        for turn in DETOUR_TURNS[1:CC_DETOUR_TURNS]:
            for i in range(len(detours.current)):
                for side in (1, -1):
                    value = detours.current[i] + detours.deficit
                    if detours.above_need(i, side, turn, value, tol):
                        proven += 1
                        measured = detours._scan(i, side, turn)
                        assert measured.sign_brackets(value, tol) == []
                        assert bool(np.all(measured.y > value + tol))
                    else:
                        kept += 1
        detours, tol = _random_detours(np.random.default_rng(seed))
        cands = list(_detour_candidates(detours, tol))
        screened.append(_summary(cands + list(_multi_detour_candidates(detours, tol))))
    assert proven >= 60 and kept >= 20
    _unscreened(monkeypatch)
    for seed, expected in zip(seeds, screened, strict=True):
        detours, tol = _random_detours(np.random.default_rng(seed))
        full = list(_detour_candidates(detours, tol)) + list(_multi_detour_candidates(detours, tol))
        assert _summary(full) == expected


def _random_case(rng: np.random.Generator) -> tuple:
    n = int(rng.integers(2, 5))
    poses = _random_poses(rng, n + 1, 50.0, 3.0)
    legs = [
        clothoid.cc_path(a, b, KAPPA_MAX, SIGMA) for a, b in zip(poses[:-1], poses[1:], strict=True)
    ]
    total = sum(float(leg.length) for leg in legs)
    # Circles near the legs, so that many candidates hit and later stages run.
    obstacles = []
    for leg in legs:
        pts = leg.poses(np.linspace(0.0, float(leg.length), 20))[:, :2]
        for _ in range(int(rng.integers(0, 3))):
            p = pts[int(rng.integers(len(pts)))]
            d = rng.uniform(-math.pi, math.pi)
            r = float(rng.uniform(1.0, 6.0))
            c = p + (r + float(rng.uniform(-2.0, 8.0))) * np.array([math.cos(d), math.sin(d)])
            obstacles.append(_Obstacle(Circle((float(c[0]), float(c[1])), r)))
    target = total * (1.0 + float(rng.choice([rng.uniform(0.005, 0.08), rng.uniform(0.1, 0.8)])))
    return poses, legs, target, obstacles


def _outcome(s) -> tuple:  # noqa: ANN001
    return (
        s.how,
        s.exact,
        s.reason,
        [repr(float(leg.length)) for leg in s.legs],
        [(p.x, p.y, p.heading) for p in s.poses],
    )


def test_clothoid_stretches_are_those_without_the_shortcuts(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    rng = np.random.default_rng(33)
    cases = [_random_case(rng) for _ in range(40)]
    fast = [
        _outcome(
            stretch_to_length(
                "U", poses, legs, "clothoid", target, KAPPA_MAX, obstacles=obs, safety_radius=1.0
            )
        )
        for poses, legs, target, obs in cases
    ]
    hows = {o[0] for o in fast}
    assert {"curvature", "detour"} <= hows  # the stages the shortcuts touch are reached
    _unscreened(monkeypatch)
    for (poses, legs, target, obs), expected in zip(cases, fast, strict=True):
        full = stretch_to_length(
            "U", poses, legs, "clothoid", target, KAPPA_MAX, obstacles=obs, safety_radius=1.0
        )
        assert _outcome(full) == expected
