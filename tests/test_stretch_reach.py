"""The CSC knobs' reach bound (:func:`planner.heuristics.stretch._csc_reach_bound`) against
the scans it replaces, and stretches with and without it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.curves import dubins
from planner.geometry import Pose
from planner.heuristics import stretch as S

R_MIN = 1.0
CSC = ("LSL", "LSR", "RSL", "RSR")


def _random_leg(rng: np.random.Generator) -> dubins.DubinsPath | None:
    a = Pose(0.0, 0.0, float(rng.uniform(-math.pi, math.pi)))
    scale = float(rng.choice([0.5, 2.0, 5.0, 20.0]))
    xy = rng.normal(size=2) * scale
    b = Pose(float(xy[0]), float(xy[1]), float(rng.uniform(-math.pi, math.pi)))
    word = str(rng.choice(CSC))
    radii = tuple(float(r) for r in rng.choice([1.0, float(rng.uniform(1.0, 3.0))], size=2))
    try:
        return dubins.path(a, b, word, radii, min_radius=R_MIN)
    except ValueError:
        return None


def test_reach_bounds_every_sample_of_the_full_scan() -> None:
    rng = np.random.default_rng(20261213)
    proved = 0
    for _ in range(1500):
        leg = _random_leg(rng)
        if leg is None:
            continue
        cap = float(rng.choice([1.5 * leg.length, 5.0 * leg.length, 50.0]))
        for kn in S._dubins_knobs(0, leg, R_MIN, cap):
            if kn.reach is None:
                assert kn.name == "shortest"
                continue
            bound, top, beyond = kn.reach()
            # A scan never stopped by its target: every sample it can see.
            sc = S._scan(kn, math.inf, -math.inf)
            if bound == math.inf:
                continue
            proved += 1
            assert float(sc.y.max()) <= bound
            assert float(sc.x.max()) <= top
            # The bound holds between the grid points too (the joint knob samples there).
            xs = np.linspace(kn.lo, top, 41)
            ys = [y for y in (kn.measure(float(x))[0] for x in xs) if math.isfinite(y)]
            assert max(ys) <= bound  # (inf: the word does not exist there, no sample)
            if beyond < math.inf:
                assert not math.isfinite(kn.measure(beyond)[0])
    assert proved > 1000  # the bound settles most knobs


def test_reach_gives_up_where_an_arc_wraps() -> None:
    # A scan whose turning jumps by about a full turn saw an arc wrap (its length jumps by
    # the circle): the bound, which rests on a length continuous in the radii, proves nothing.
    rng = np.random.default_rng(99)
    wraps = 0
    for _ in range(1500):
        leg = _random_leg(rng)
        if leg is None:
            continue
        for kn in S._dubins_knobs(0, leg, R_MIN, 50.0):
            if kn.reach is None:
                continue
            sc = S._scan(kn, math.inf, -math.inf)
            if (np.abs(np.diff(sc.turn)) > S.WRAP_TURNING).any():
                wraps += 1
                assert kn.reach()[0] == math.inf
    assert wraps > 50


def _stretch_pair(monkeypatch: pytest.MonkeyPatch, *args, **kwargs):
    with_bound = S.stretch_to_length(*args, **kwargs)
    with monkeypatch.context() as m:
        m.setattr(S, "_csc_reach_bound", lambda *a, **k: (math.inf, math.inf, math.inf))
        without = S.stretch_to_length(*args, **kwargs)
    return with_bound, without


#: The curvature bounds' radii and the radius ratios of the legs compared with and without
#: the bound: small radii against long legs, and CSC legs whose radii are up to 30 times
#: the minimum (the LSL/RSR radii knob of unequal radii, whose word may vanish below x = 1).
STRETCH_R_MINS = (0.05, 0.2, 1.0)
STRETCH_RADIUS_RATIO = 30.0


def _stretch_leg(rng: np.random.Generator, a: Pose, b: Pose, r_min: float) -> dubins.DubinsPath:
    """A CSC leg of random radii (each the minimum or up to STRETCH_RADIUS_RATIO times it)
    when that word exists between the poses, else the shortest leg."""
    word = str(rng.choice(CSC))
    radii = tuple(
        r_min * float(rng.choice([1.0, rng.uniform(1.0, STRETCH_RADIUS_RATIO)])) for _ in "01"
    )
    try:
        return dubins.path(a, b, word, radii, min_radius=r_min)
    except ValueError:
        return dubins.shortest(a, b, r_min)


def test_stretches_are_the_same_with_and_without_the_bound(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    rng = np.random.default_rng(7)
    compared = 0
    for _ in range(120):
        r_min = float(rng.choice(STRETCH_R_MINS))
        n = int(rng.integers(2, 5))
        poses = [Pose(0.0, 0.0, 0.0)]
        for _ in range(n):
            p = poses[-1]
            step = rng.uniform(3.0, 15.0) * float(rng.choice([1.0, 5.0 * r_min]))
            ang = p.heading + rng.uniform(-1.2, 1.2)
            poses.append(
                Pose(
                    p.x + step * math.cos(ang),
                    p.y + step * math.sin(ang),
                    float(rng.uniform(-math.pi, math.pi)),
                )
            )
        legs = [_stretch_leg(rng, a, b, r_min) for a, b in zip(poses[:-1], poses[1:], strict=True)]
        total = math.fsum(leg.length for leg in legs)
        target = total + float(rng.choice([0.05, 0.5, 3.0, 10.0, 40.0]))
        a, b = _stretch_pair(monkeypatch, "u", poses, legs, "dubins", target, 1.0 / r_min)
        assert (a.how, a.exact, a.reason, a.poses) == (b.how, b.exact, b.reason, b.poses)
        s = np.linspace(0.0, float(a.path.length), 101)
        assert np.array_equal(a.path.poses(s), b.path.poses(s))
        compared += 1
    assert compared == 120
