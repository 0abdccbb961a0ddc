"""The pruned point classifier of the PH / clothoid outward search (waypoint._probe, which
does not build the legs out of a waypoint into which no leg can fly) against the unpruned
one (every leg's value asked, as before the pruning), and the deferred PH legs of a
waypoint whose legs cannot fly (waypoint._through_at) against legs chosen at once, on many
random repairs: the same answers where they are used, and the same plans.  Each random
repair is also flown backwards (the sharp turn past the circle then comes at its end), so
that legs *out of* waypoints cannot fly too: there the pruning must not apply."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.geometry import Circle, Pose
from planner.heuristics import waypoint as wpm
from planner.heuristics.legs import LegBuilder

#: Random single-UAV PH repairs: a path that must turn sharply past a circle close to its
#: start, so that the legs into many waypoints cannot fly (the case the pruning skips); each
#: is also flown backwards (:func:`_reversed`), where the legs out of them cannot.
CASES = 30


def _unpruned_probe(builder, line, s, screen, first):
    """waypoint._probe without the pruning: both legs' values always asked (the leg asked
    second until a candidate is as good as the first's value), cached alike."""
    key = wpm._point_key(line, s)
    got = screen.probes.get(key)
    if got is not None:
        return got
    s_w, _, w = wpm._waypoint_at(line, s, screen)
    scale = wpm.COINCIDENT_TOLERANCE * max(1.0, math.hypot(w.x, w.y))
    if any(math.hypot(q.x - w.x, q.y - w.y) <= scale for q in (line.a, line.b)):
        got = (-math.inf, -math.inf)
    else:
        ends = ((line.a, w), (w, line.b))
        a, b = ends[first]
        v0 = wpm._leg_value(builder, screen, a, b, line.own, s_w, 0.0)
        a, b = ends[1 - first]
        v1 = wpm._leg_value(builder, screen, a, b, line.own, s_w, min(v0, 0.0))
        got = (v0, v1) if first == 0 else (v1, v0)
    screen.probes[key] = got
    return got


def _cases(seed: int) -> list[tuple]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(CASES):
        kappa = float(rng.uniform(0.2, 0.35))
        obstacles = [Circle((rng.uniform(3, 8), rng.uniform(2, 6)), rng.uniform(1.5, 3))]
        a = Pose(0.0, 0.0, float(rng.uniform(-0.3, 0.3)))
        b = Pose(
            float(rng.uniform(4, 12)), float(rng.uniform(18, 30)), float(rng.uniform(1.2, 1.9))
        )
        out.append((LegBuilder("ph", kappa), [a, b], obstacles))
    return out


def _reversed(cases: list[tuple]) -> list[tuple]:
    """The same repairs flown the other way (from the end pose to the start pose, headings
    turned by pi): the sharp turn past the circle is then the last one, so the legs out of
    many waypoints cannot fly while the legs into them can."""
    return [
        (builder, [Pose(q.x, q.y, q.heading + math.pi) for q in reversed(poses)], obstacles)
        for builder, poses, obstacles in cases
    ]


def _all_cases() -> list[tuple]:
    cases = _cases(97)
    return cases + _reversed(cases)


def _no_follower(screen, a, b, kappa):
    """The Dubins follower as if it could not fly: the candidates are then the single
    quintics alone, as before PH_WAYPOINT_FOLLOW_RULE (a flyable follower of any bound
    leaves PH_UNFLYABLE_RULE's proof unasked, so only the quintics' part is a proof)."""
    from planner.heuristics.legs import LegPieces

    return LegPieces((), (a, b), False)


@pytest.fixture(scope="module", autouse=True)
def single_quintics():
    """These tests are about the proof over single quintics: followers fly where the random
    cases' quintics cannot (the premise), so they are set aside in every test here."""
    with pytest.MonkeyPatch.context() as m:
        m.setattr(wpm, "_follower", _no_follower)
        yield


_REAL_FOLLOWER = wpm._follower


def test_a_flyable_follower_leaves_the_proof_unasked(monkeypatch):
    # With the followers, the proof (no single quintic flies) is not asked where one flies,
    # and the random repairs' legs fly where, by quintics alone, many cannot.
    monkeypatch.setattr(wpm, "_follower", _REAL_FOLLOWER)
    from planner.heuristics import ph_chain

    proofs = []

    orig = ph_chain.no_flyable_quintic
    monkeypatch.setattr(ph_chain, "no_flyable_quintic", lambda *a: proofs.append(a) or orig(*a))
    flew = 0
    for builder, poses, obstacles in _all_cases()[:6]:
        got = wpm.repair_with_waypoints("U", poses, builder, obstacles, 0.5, max_rounds=3)
        flew += got.flyable
    assert flew == 6 and not proofs


@pytest.fixture(scope="module")
def recorded() -> tuple[list[tuple], list]:
    """Every probe the random repairs ask, and the repairs' results (pruned)."""
    calls: list[tuple] = []
    orig = wpm._probe

    def record(builder, line, s, screen, first):
        calls.append((builder, line, s, screen, first))
        return orig(builder, line, s, screen, first)

    results = []
    wpm._probe = record
    real_through = wpm._through_at
    throughs: list[tuple] = []

    def record_through(builder, line, s, screen):
        throughs.append((builder, line, s, screen))
        return real_through(builder, line, s, screen)

    wpm._through_at = record_through
    try:
        for builder, poses, obstacles in _all_cases():
            results.append(
                wpm.repair_with_waypoints("U", poses, builder, obstacles, 0.5, max_rounds=3)
            )
    finally:
        wpm._probe = orig
        wpm._through_at = real_through
    return calls, results, throughs


def test_pruned_probe_answers_as_the_unpruned_one(recorded):
    calls, _, _ = recorded
    pruned = out_unflyable = 0
    for builder, line, s, screen, asked in calls:
        for first in (0, 1):
            fresh = wpm._Screen(screen.centres, screen.radii)
            got = wpm._probe(builder, line, s, fresh, first)
            ref = _unpruned_probe(
                builder, line, s, wpm._Screen(screen.centres, screen.radii), first
            )
            # What the search uses: the smaller value, which leg cuts (the first of the
            # two when no larger), and both values when the point clears.
            assert min(got) == min(ref)
            assert (got[0] <= got[1]) == (ref[0] <= ref[1])
            if min(ref) >= 0.0:
                assert got == ref
            if got != ref:
                pruned += 1
                assert first == 0 and ref[0] == -math.inf and ref[1] > -math.inf
            if first == asked == 1 and ref[1] == -math.inf < ref[0]:
                # The leg out of the waypoint, asked first as the search did, cannot fly but
                # the leg into it can: not pruned (the leg into it is asked, and the leg out
                # cuts), not answered as a point whose legs into it cannot fly.
                out_unflyable += 1
                assert got == ref and got[1] < got[0]
    # The premise: many probes asked, the pruning met (legs into waypoints that could not
    # fly), and legs out of waypoints that could not fly asked first (the reversed repairs).
    assert len(calls) >= 60 and pruned >= 10 and out_unflyable >= 10


def test_repairs_are_those_of_the_unpruned_probe(recorded, monkeypatch):
    _, results, _ = recorded
    monkeypatch.setattr(wpm, "_probe", _unpruned_probe)
    for (builder, poses, obstacles), got in zip(_all_cases(), results, strict=True):
        ref = wpm.repair_with_waypoints("U", poses, builder, obstacles, 0.5, max_rounds=3)
        assert got.poses == ref.poses
        assert (got.rounds, got.cleared, got.flyable, got.reason) == (
            ref.rounds,
            ref.cleared,
            ref.flyable,
            ref.reason,
        )
        assert got.path.length == ref.path.length
        s = np.linspace(0.0, float(ref.path.length), 100)
        assert np.array_equal(got.path.poses(s), ref.path.poses(s))


def _eager_choose_leg(builder, a, b, own, screen, wrap, rho_w, at_end, lazy=False):
    """waypoint._choose_leg always choosing (never raising _NoFlyableLeg)."""
    return _real_choose_leg(builder, a, b, own, screen, wrap, rho_w, at_end)


_real_choose_leg = wpm._choose_leg


def test_deferred_legs_are_those_chosen_at_once(recorded, monkeypatch):
    _, _, throughs = recorded
    deferred = proven = 0
    for builder, line, s, screen in throughs:
        got = wpm._through_at(builder, line, s, wpm._Screen(screen.centres, screen.radii))
        with monkeypatch.context() as m:
            m.setattr(wpm, "_choose_leg", _eager_choose_leg)
            ref = wpm._through_at(builder, line, s, wpm._Screen(screen.centres, screen.radii))
        assert (got is None) == (ref is None)
        if got is None:
            continue
        lazy = not isinstance(got._into, wpm._Choice) or not isinstance(got._out, wpm._Choice)
        deferred += lazy
        proven += not isinstance(got._into, wpm._Choice)
        # Asked before the legs are chosen ...
        assert (got.flyable, got.clear, got.margin) == (ref.flyable, ref.clear, ref.margin)
        if lazy:
            assert not ref.flyable
        # ... and the legs themselves, chosen when asked for.
        for c, d in ((got.into, ref.into), (got.out, ref.out)):
            assert (c.how, c.clear_own, c.others, c.own_gap) == (
                d.how,
                d.clear_own,
                d.others,
                d.own_gap,
            )
            assert c.leg.flyable == d.leg.flyable
            assert c.leg.path.length == d.leg.path.length
            assert c.leg.path.end == d.leg.path.end
        assert got.length == ref.length
    # The premise: waypoints whose legs cannot fly met, some proven so before the last
    # candidates of the leg into them were built.
    assert deferred >= 5 and proven >= 1


def test_repairs_are_those_of_legs_chosen_at_once(recorded, monkeypatch):
    _, results, _ = recorded
    monkeypatch.setattr(wpm, "_choose_leg", _eager_choose_leg)
    for (builder, poses, obstacles), got in zip(_all_cases(), results, strict=True):
        ref = wpm.repair_with_waypoints("U", poses, builder, obstacles, 0.5, max_rounds=3)
        assert got.poses == ref.poses
        assert (got.rounds, got.cleared, got.flyable) == (ref.rounds, ref.cleared, ref.flyable)
        assert got.path.length == ref.path.length
        s = np.linspace(0.0, float(ref.path.length), 100)
        assert np.array_equal(got.path.poses(s), ref.path.poses(s))


def test_a_through_repr_does_not_choose_its_deferred_legs() -> None:
    """A deferred leg is chosen only when asked for: printing the waypoint (a debugger, a
    log) must not build it."""
    from planner.geometry import Pose
    from planner.heuristics import waypoint

    def never():
        raise AssertionError("the deferred leg was chosen")

    through = waypoint._Through(1.0, 2.0, Pose(0.0, 1.0, 0.5), never, never, (), True)
    text = repr(through)
    assert "into=<not chosen>" in text and "out=<not chosen>" in text
    assert not through.flyable and not through.clear


def test_no_flyable_ph_only_where_no_candidate_flies():
    # PH_UNFLYABLE_RULE's claim: when _no_flyable_ph is True, every candidate of the bounds
    # (_bounded_leg, the Dubins follower included) is built unflyable.
    rng = np.random.default_rng(9)
    kappa = 0.25
    builder = LegBuilder("ph", kappa)
    kappas = [f * kappa for f in wpm.CURVATURE_LADDER]
    for _ in range(400):
        screen = wpm._Screen(np.zeros((0, 2)), np.zeros(0))
        d = float(rng.uniform(0.2, 6.0))
        phi = float(rng.uniform(-math.pi, math.pi))
        a = Pose(0.0, 0.0, float(rng.uniform(-math.pi, math.pi)))
        b = Pose(d * math.cos(phi), d * math.sin(phi), float(rng.uniform(-math.pi, math.pi)))
        if wpm._no_flyable_ph(builder, screen, a, b, kappas):
            for k in kappas:
                assert not wpm._bounded_leg(builder, a, b, k, screen)[0].flyable
