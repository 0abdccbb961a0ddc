"""The clothoid outward search of the waypoint repair (waypoint._built_search) against the
search on the legs chosen at every point (waypoint._chosen_search, the unpruned one), and
its point classifier (waypoint._probe) against the full choice of legs (waypoint._through)
and a brute-force maximum over the candidate legs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.curves import clothoid
from planner.geometry import Circle, Pose
from planner.heuristics import waypoint as wpm
from planner.heuristics.clearance import clearances
from planner.heuristics.legs import LegBuilder
from planner.safety import CLEARANCE_TOLERANCE

#: Random single-UAV repairs whose outward searches are recorded: a path along +x past one
#: or two circles near the line, ending with a heading that makes the legs bend.
CASES = 100
#: Points sampled along each recorded search's line, from its start out to its limit.
SAMPLES = 12


def _recorded_searches(seed: int) -> list[tuple]:
    """The arguments of every outward search that random clothoid repairs run."""
    calls: list[tuple] = []
    orig = wpm._outward_search

    def record(builder, line, s0, margin0, rho, screen, start=None):
        calls.append((builder, line, s0, margin0, rho, screen, start))
        return orig(builder, line, s0, margin0, rho, screen, start)

    rng = np.random.default_rng(seed)
    wpm._outward_search = record
    try:
        for _ in range(CASES):
            kappa = rng.uniform(0.15, 0.35)
            obstacles = [Circle((rng.uniform(6, 14), rng.uniform(-3, 1)), rng.uniform(3, 6))]
            if rng.uniform() < 0.4:
                obstacles.append(
                    Circle((rng.uniform(14, 24), rng.uniform(-4, 4)), rng.uniform(1, 4))
                )
            a = Pose(0.0, rng.uniform(-1, 1), rng.uniform(-0.3, 0.3))
            b = Pose(30.0, rng.uniform(-3, 1), rng.uniform(-0.2, 0.9))
            wpm.repair_with_waypoints(
                "U", [a, b], LegBuilder("clothoid", kappa), obstacles, 0.5, max_rounds=4
            )
    finally:
        wpm._outward_search = orig
    return calls


@pytest.fixture(scope="module")
def searches() -> list[tuple]:
    calls = _recorded_searches(20240)
    # The premise: the searches met include ones that succeed, over many lines.
    assert len(calls) >= 40
    return calls


def _fresh(screen: wpm._Screen) -> wpm._Screen:
    return wpm._Screen(screen.centres, screen.radii)


def _brute_leg_value(builder, screen, a: Pose, b: Pose, own, rho_w: float) -> float:
    """max over every candidate clothoid leg a -> b of min_j (clearance + tol) to own, the
    clearance measured among all circles (not only own), -inf without a candidate."""
    k = builder.kappa_max
    best = -math.inf
    for kappa in [k] + [f / rho_w for f in wpm.CURVATURE_LADDER if f / rho_w < k]:
        try:
            path = clothoid.cc_path(a, b, kappa, builder.sharpness_max)
        except ValueError:
            continue
        g = clearances(path, screen.centres, screen.radii, list(own), screen.smallest)
        tol = CLEARANCE_TOLERANCE * np.maximum(1.0, screen.radii)
        best = max(best, float(min(g[j] + tol[j] for j in own)))
    return best


def test_probe_classifies_points_as_the_chosen_legs_do(searches):
    checked = clear = 0
    for builder, line, s0, _, rho, screen, _ in searches[::4]:
        sc = _fresh(screen)
        for s in np.linspace(s0, s0 + wpm.OUTWARD_LIMIT * rho, SAMPLES)[1:]:
            values = wpm._probe(builder, line, float(s), sc, 0)
            t = wpm._through(builder, line, float(s), _fresh(screen))
            assert (min(values) >= 0.0) == (t is not None and t.clear)
            # The other leg asked first gives the same answer.
            again = wpm._probe(builder, line, float(s), _fresh(screen), 1)
            assert (min(again) >= 0.0) == (min(values) >= 0.0)
            if min(values) < 0.0:
                assert min(again) == min(values)
                # Negative: exactly the best candidates' value, by brute force.
                _, _, w = wpm._waypoint_at(line, float(s), sc)
                rho_w = math.hypot(w.x - line.centre[0], w.y - line.centre[1])
                brute = min(
                    _brute_leg_value(builder, sc, line.a, w, line.own, rho_w),
                    _brute_leg_value(builder, sc, w, line.b, line.own, rho_w),
                )
                assert min(values) == pytest.approx(brute, rel=1e-12, abs=1e-12)
            else:
                clear += 1
            checked += 1
    assert checked >= 200 and 0 < clear < checked  # both answers met


def test_built_search_agrees_with_the_unpruned_search(searches):
    tol = wpm.OUTWARD_BUILT_TOLERANCE
    found = close = evaluations_built = evaluations_chosen = 0
    for builder, line, s0, margin0, rho, screen, start in searches:
        got = wpm._built_search(builder, line, s0, margin0, rho, _fresh(screen), start)
        assert got is not None  # the probe's point is clear by the legs chosen there
        ref, n_ref = wpm._chosen_search(builder, line, s0, margin0, rho, _fresh(screen), start)
        t, n = got
        evaluations_built += n
        evaluations_chosen += n_ref
        assert (t is None) == (ref is None)
        if t is None:
            continue
        found += 1
        # The point returned clears, by the legs chosen there ...
        full = wpm._through(builder, line, t.asked, _fresh(screen))
        assert full is not None and full.clear and full.length == t.length
        # ... and the tolerance closer in, the legs chosen there do not.
        closer = wpm._through(builder, line, t.asked - tol * rho, _fresh(screen))
        assert closer is None or not closer.clear
        if abs(t.asked - ref.asked) <= (tol + wpm.OUTWARD_TOLERANCE) * rho:
            close += 1
        else:
            # Another offset where the legs clear: both are clear, and between them lies a
            # point where they do not (the clearance crosses zero more than once).
            assert ref.clear
            lo, hi = sorted((t.asked, ref.asked))
            xs = np.linspace(lo, hi, 50)[1:-1]
            inner = [wpm._through(builder, line, float(x), _fresh(screen)) for x in xs]
            assert any(x is None or not x.clear for x in inner)
    assert found >= 25 and close >= 0.9 * found
    assert evaluations_built < evaluations_chosen
