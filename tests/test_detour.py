"""The length detour of the cooperative loop (DETOUR_RULE): its Dubins lower bound against the
family's real re-planned legs, and the search's use of it."""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from planner.geometry import Pose
from planner.heuristics import cooperative
from planner.heuristics.cooperative import LENGTH_TOLERANCE, _detour_bound
from planner.heuristics.legs import FLYABLE_BOUND_SLACK, LegBuilder
from planner.scenario import load_builtin

#: Random cases per family for the bound against the family's legs (PH legs cost ~10 ms).
CASES = {"dubins": 300, "clothoid": 300, "ph": 80}

#: At least this share of the random cases must have flyable legs, so that the bound is
#: checked on many of them and not passed vacuously.
MIN_CHECKED_SHARE = 0.5


def _random_case(rng: np.random.Generator) -> tuple[Pose, Pose, Pose, float]:
    """Two poses a few turn radii to tens of them apart and a waypoint between them, near
    the chord (as the detour places it) or anywhere around, with any heading."""
    kappa = float(rng.uniform(0.1, 1.0))
    a = Pose(*rng.uniform(-5.0, 5.0, 2), float(rng.uniform(-math.pi, math.pi)))
    length = float(rng.uniform(0.5, 12.0)) / kappa
    phi = float(rng.uniform(-math.pi, math.pi))
    b = Pose(
        a.x + length * math.cos(phi),
        a.y + length * math.sin(phi),
        float(rng.uniform(-math.pi, math.pi)),
    )
    t = float(rng.uniform(0.1, 0.9))
    side = float(rng.normal(0.0, 0.3 * length))
    heading = phi if rng.random() < 0.5 else float(rng.uniform(-math.pi, math.pi))
    p = Pose(
        a.x + t * (b.x - a.x) - side * math.sin(phi),
        a.y + t * (b.y - a.y) + side * math.cos(phi),
        heading,
    )
    return a, p, b, kappa


@pytest.mark.parametrize("family", ["dubins", "clothoid", "ph"])
def test_detour_bound_is_below_every_flyable_leg_pair_of_the_family(family: str) -> None:
    """No pair of flyable legs a -> p -> b that LegBuilder builds (the legs a detour waypoint
    is re-planned with) is shorter than the bound: Dubins paths at kappa_max are the shortest
    of all paths within it."""
    rng = np.random.default_rng(20240917)
    checked = 0
    for _ in range(CASES[family]):
        a, p, b, kappa = _random_case(rng)
        builder = LegBuilder(family, kappa)
        try:
            first, second = builder.pieces(a, p), builder.pieces(p, b)
        except ValueError:
            continue  # no leg of the family: nothing the detour could re-plan there
        if not (first.flyable and second.flyable):
            continue
        checked += 1
        real = first.length + second.length
        bound = _detour_bound(a, p, b, kappa)
        assert bound <= real, (family, a, p, b, kappa, bound, real)
    assert checked >= MIN_CHECKED_SHARE * CASES[family]


def test_detour_bound_is_the_dubins_length_to_its_slack() -> None:
    """For Dubins legs the bound is the real length (the legs are those Dubins paths) up to
    the slack: it is a bound that prunes, not a trivially small number."""
    rng = np.random.default_rng(7)
    slack = FLYABLE_BOUND_SLACK
    close = 0
    for _ in range(CASES["dubins"]):
        a, p, b, kappa = _random_case(rng)
        builder = LegBuilder("dubins", kappa)
        real = builder.pieces(a, p).length + builder.pieces(p, b).length
        bound = _detour_bound(a, p, b, kappa)
        assert bound <= real
        # The radius is smaller by the slack too: a few slacks of the arcs' length, or a
        # word switch (rare) where the length is discontinuous in the radius.
        close += bound >= real * (1.0 - 20.0 * slack)
    assert close >= 0.95 * CASES["dubins"]


def _captured_detours(name: str, family: str, method: str) -> list[tuple[Any, ...]]:
    """The arguments of every length detour a built-in plan searches."""
    seen: list[tuple[Any, ...]] = []
    original = cooperative._detour_to_length

    def capture(*args: Any) -> Any:
        seen.append(args)
        return original(*args)

    plan = cooperative.waypoint_method if method == "waypoint" else cooperative.curvature_method
    mp = pytest.MonkeyPatch()
    mp.setattr(cooperative, "_detour_to_length", capture)
    try:
        plan(load_builtin(name), family)
    finally:
        mp.undo()
    return seen


@pytest.mark.parametrize(
    "case", [("two_uav_polygons", "clothoid", "waypoint"), ("two_uav_ph", "ph", "waypoint")]
)
def test_detour_bound_is_below_the_real_re_planned_track(case: tuple[str, str, str]) -> None:
    """On the built-in plans that search a detour, at the scan's offsets and between them
    (every leg, anchor and side), every flyable and clear re-planned track is at least as
    long as :meth:`_Detour.bound`; and the bound does exceed some targets (it prunes)."""
    detours = _captured_detours(*case)
    assert detours
    checked = pruned = 0
    for uav_id, track, target, cfg, rnd in detours:
        for detour, chord in _every_side(uav_id, track, target, rnd):
            for d in cooperative.DETOUR_FIRST_FRACTION * chord * np.geomspace(1.0, 150.0, 9):
                bound = detour.bound(float(d), cfg)
                pruned += bound > target
                t = detour.through(float(d), cfg)
                if t is not None:
                    checked += 1
                    assert bound <= float(t.path.length), (case, detour, d)
    assert checked >= 20 and pruned >= 1


def _every_side(uav_id: str, track: Any, target: float, rnd: int) -> Iterator[tuple[Any, float]]:
    """Every leg, anchor and side a length detour of ``track`` may try, with the leg's
    chord."""
    legs = track.legs
    ends = np.concatenate([[0.0], np.cumsum([float(x.length) for x in legs])])
    for i in range(len(legs)):
        a, b = track.poses[i], track.poses[i + 1]
        chord = math.hypot(b.x - a.x, b.y - a.y)
        for fraction in cooperative.DETOUR_ANCHORS:
            s = ends[i] + fraction * (ends[i + 1] - ends[i])
            point = np.asarray(track.path.poses([s])[0], dtype=float)
            for sign in (1.0, -1.0):
                yield (
                    cooperative._Detour(uav_id, track, i, point, sign, target, rnd, fraction),
                    chord,
                )


def _mock(length_at: Any, bound_at: Any, calls: list[float], target: float = 50.0) -> Any:
    class Detour(cooperative._Detour):
        def through(self, d: float, cfg: Any) -> Any:
            calls.append(d)
            return SimpleNamespace(path=SimpleNamespace(length=length_at(d)))

        def bound(self, d: float, cfg: Any) -> float:
            return bound_at(d)

    start = SimpleNamespace(path=SimpleNamespace(length=length_at(0.0)))
    return Detour("UAV1", start, 0, np.zeros(3), 1.0, target, 1)


def test_search_never_re_plans_an_offset_whose_bound_exceeds_the_target() -> None:
    """A continuous length through the target, with a bound 1 below it: the bisection still
    reaches the target length, and no offset whose bound is above the target is re-planned
    (in the scan, such an offset ends it like a length above the target)."""
    calls: list[float] = []
    length = lambda d: 30.0 + 4.0 * d  # noqa: E731
    bound = lambda d: length(d) - 1.0  # noqa: E731
    found = list(_mock(length, bound, calls).search(10.0, None))
    assert found and abs(found[-1].path.length - 50.0) <= LENGTH_TOLERANCE * 50.0
    assert calls and all(bound(d) <= 50.0 for d in calls)
    # The scan offset that the bound pruned would have been re-planned without it.
    scan = cooperative.DETOUR_FIRST_FRACTION * 10.0 * cooperative.DETOUR_GROWTH ** np.arange(12)
    first_over = scan[np.argmax(length(scan) > 50.0)]
    assert bound(first_over) > 50.0 and first_over not in calls


def test_search_with_an_unflyable_offset_past_the_bound_stops_scanning() -> None:
    """Offsets beyond 3 are not flyable (None) and those beyond 5 have a bound above the
    target: the scan passes over the unflyable ones below 5 and stops at the first bound
    above the target instead of re-planning every offset out to the last scan step.  (The
    bound is within DETOUR_SCREEN_SHORTFALL of the target below 5, so those offsets are
    re-planned at all.)"""
    calls: list[float] = []

    class Detour(cooperative._Detour):
        def through(self, d: float, cfg: Any) -> Any:
            calls.append(d)
            if d > 3.0:
                return None
            return SimpleNamespace(path=SimpleNamespace(length=47.6 + 0.1 * d))

        def bound(self, d: float, cfg: Any) -> float:
            return 60.0 if d > 5.0 else 47.55 + 0.1 * d

    start = SimpleNamespace(path=SimpleNamespace(length=47.6))
    detour = Detour("UAV1", start, 0, np.zeros(3), 1.0, 50.0, 1)
    assert 47.55 >= 50.0 * (1.0 - cooperative.DETOUR_SCREEN_SHORTFALL)
    assert list(detour.search(10.0, None)) == []
    scan = cooperative.DETOUR_FIRST_FRACTION * 10.0 * cooperative.DETOUR_GROWTH ** np.arange(12)
    assert any(d > 3.0 for d in calls) and max(calls) <= 5.0
    assert len(calls) < int(np.sum(scan <= 5.0)) + 2


def _screen_off(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every offset whose bound is at most the target re-planned (the search without
    DETOUR_SCREEN_SHORTFALL's screen)."""
    monkeypatch.setattr(cooperative, "DETOUR_SCREEN_SHORTFALL", 1.0)


def test_screen_re_plans_only_offsets_whose_bound_is_near_the_target(monkeypatch) -> None:
    """A continuous length through the target, with a bound 1 below it: only offsets whose
    bound is within DETOUR_SCREEN_SHORTFALL below the target are re-planned, and the
    bisection still reaches the target length, with fewer re-plans than without the
    screen."""
    length = lambda d: 30.0 + 4.0 * d  # noqa: E731
    bound = lambda d: length(d) - 1.0  # noqa: E731
    screen = 50.0 * (1.0 - cooperative.DETOUR_SCREEN_SHORTFALL)
    calls: list[float] = []
    found = list(_mock(length, bound, calls).search(10.0, None))
    assert found and abs(found[-1].path.length - 50.0) <= LENGTH_TOLERANCE * 50.0
    assert calls and all(screen <= bound(d) <= 50.0 for d in calls)
    _screen_off(monkeypatch)
    unscreened: list[float] = []
    again = list(_mock(length, bound, unscreened).search(10.0, None))
    assert abs(again[-1].path.length - 50.0) <= LENGTH_TOLERANCE * 50.0
    assert any(bound(d) < screen for d in unscreened) and len(calls) < len(unscreened)


def test_screen_a_dubins_length_jumping_over_the_target_costs_no_re_plan(monkeypatch) -> None:
    """A loop appearing at offset 2.6 makes both the family's and the Dubins length jump
    from ~31 to ~58 over the target 50 (two_uav_polygons' failing detours): the screened
    search re-plans nothing; without the screen it re-plans the scan and the bisection and
    finds nothing either."""
    length = lambda d: 30.0 + 0.4 * d + (27.0 if d > 2.6 else 0.0)  # noqa: E731
    bound = lambda d: length(d) - 0.1  # noqa: E731
    calls: list[float] = []
    assert list(_mock(length, bound, calls).search(10.0, None)) == []
    assert calls == []
    _screen_off(monkeypatch)
    assert list(_mock(length, bound, calls).search(10.0, None)) == []
    assert len(calls) > cooperative.DETOUR_JUMP_HALVINGS


def test_bracket_from_offset_zero_ends_at_the_re_planned_on_path_waypoint() -> None:
    """The first scan offset is already above the target and the waypoint on the path
    itself (offset 0) re-plans to a loop above the target too (a clothoid or PH leg
    through a point of its own path is not that path): the bracket from 0 holds no
    crossing and is given up after that one re-plan, instead of DETOUR_JUMP_HALVINGS
    halvings towards the unsplit track (length 30, below the target)."""
    calls: list[float] = []

    class Detour(cooperative._Detour):
        def through(self, d: float, cfg: Any) -> Any:
            calls.append(d)
            return SimpleNamespace(path=SimpleNamespace(length=55.0 + d))

        def bound(self, d: float, cfg: Any) -> float:
            return 48.0

    start = SimpleNamespace(path=SimpleNamespace(length=30.0))
    detour = Detour("UAV1", start, 0, np.zeros(3), 1.0, 50.0, 1)
    assert list(detour.search(10.0, None)) == []
    assert calls == [cooperative.DETOUR_FIRST_FRACTION * 10.0, 0.0]


def test_bracket_from_offset_zero_is_bisected_from_the_re_planned_length() -> None:
    """A length 49 + 20 d re-planned through the waypoint, the target 50 at d = 0.05 below
    the first scan offset 0.2: the bisection runs from the re-planned length at offset 0
    (not the unsplit track's, here 10) and reaches the target; ``at_zero`` stands in for
    the re-plan at 0 (shared by the two sides of an anchor)."""
    calls: list[float] = []
    zero: list[int] = []
    length = lambda d: 49.0 + 20.0 * d  # noqa: E731

    class Detour(cooperative._Detour):
        def through(self, d: float, cfg: Any) -> Any:
            calls.append(d)
            return SimpleNamespace(path=SimpleNamespace(length=length(d)))

        def bound(self, d: float, cfg: Any) -> float:
            return length(d) - 0.5

    def at_zero() -> Any:
        zero.append(1)
        return SimpleNamespace(path=SimpleNamespace(length=length(0.0)))

    start = SimpleNamespace(path=SimpleNamespace(length=10.0))
    detour = Detour("UAV1", start, 0, np.zeros(3), 1.0, 50.0, 1)
    found = list(detour.search(10.0, None, at_zero))
    assert found and abs(found[-1].path.length - 50.0) <= LENGTH_TOLERANCE * 50.0
    assert zero == [1] and 0.0 not in calls
    assert all(0.0 < d < cooperative.DETOUR_FIRST_FRACTION * 10.0 for d in calls[1:])


def test_screen_keeps_the_built_in_detours_and_the_ph_lengths_track_the_bound(
    monkeypatch,
) -> None:
    """On the built-in PH detour searches (PH is the family whose screen has a closeness
    claim to check): with and without the screen, the same outcome (none, or the same
    track); and at the scan's offsets and between them on every side, each flyable, clear
    re-planned track at most the target long is within the screen's margin of its Dubins
    bound, so it would not have been passed over had its length been within
    DETOUR_SHORTFALL of the target."""
    margin = (1.0 - cooperative.DETOUR_SHORTFALL) / (1.0 - cooperative.DETOUR_SCREEN_SHORTFALL)
    # The scan's offsets (in chords) and the midpoints between them.
    steps = math.sqrt(cooperative.DETOUR_GROWTH) ** np.arange(2 * cooperative.DETOUR_SCAN_STEPS)
    checked = 0
    for case in (
        ("two_uav_ph", "ph", "waypoint"),
        ("two_uav_polygons", "ph", "waypoint"),
        ("two_uav_polygons", "ph", "curvature"),
    ):
        for uav_id, track, target, cfg, rnd in _captured_detours(*case):
            screened = cooperative._detour_to_length(uav_id, track, target, cfg, rnd)
            with monkeypatch.context() as mp:
                _screen_off(mp)
                plain = cooperative._detour_to_length(uav_id, track, target, cfg, rnd)
            assert (screened is None) == (plain is None), case
            if screened is not None:
                assert screened[0].poses == plain[0].poses
                assert float(screened[0].path.length) == float(plain[0].path.length)
            for detour, chord in _every_side(uav_id, track, target, rnd):
                for d in cooperative.DETOUR_FIRST_FRACTION * chord * steps:
                    bound = detour.bound(float(d), cfg)
                    if bound > target:
                        break
                    t = detour.through(float(d), cfg)
                    if t is not None and float(t.path.length) <= target:
                        checked += 1
                        assert float(t.path.length) <= bound * margin, (case, detour, d)
    assert checked >= 50


def test_detour_search_gives_up_where_the_length_jumps_over_the_target() -> None:
    """A loop of the family's legs appearing at offset 2.6 makes the length jump from ~49 to
    ~54 over the target 50 (the Dubins bound, within DETOUR_SCREEN_SHORTFALL of the target,
    does not jump): no offset has the target length, and the bisection stops after
    DETOUR_JUMP_HALVINGS halvings instead of all DETOUR_BISECTIONS."""
    calls: list[float] = []
    detour = _mock(
        lambda d: 48.0 + 0.4 * d + (5.0 if d > 2.6 else 0.0), lambda d: 47.5 + 0.4 * d, calls
    )
    assert list(detour.search(10.0, None)) == []
    scan = len(calls) - cooperative.DETOUR_JUMP_HALVINGS
    assert 0 < scan <= cooperative.DETOUR_SCAN_STEPS
    assert cooperative.DETOUR_JUMP_HALVINGS < cooperative.DETOUR_BISECTIONS


def test_detour_search_bisects_a_continuous_length_to_the_tolerance() -> None:
    """A continuous length through the target is bisected to LENGTH_TOLERANCE: the last
    track yielded has the target length (the jump test never stops a continuous one, even
    one as steep as a square root at the crossing)."""
    calls: list[float] = []
    length = lambda d: 30.0 + 20.0 * math.sqrt(max(d - 1.0, 0.0))  # noqa: E731
    detour = _mock(length, lambda d: length(d) - 0.1, calls)
    found = list(detour.search(10.0, None))
    assert found
    assert abs(found[-1].path.length - 50.0) <= LENGTH_TOLERANCE * 50.0


# --------------------------------------------------------------------------------------
# DETOUR_AIM_RULE: the aimed offset before the scan
# --------------------------------------------------------------------------------------

#: The aimed offsets are compared with the hand-solved ones to this (the aim solves on the
#: bound to DETOUR_AIM_XTOL of the chord, 10 here, by brentq).
AIM_OFFSET_TOLERANCE = 1e-6

#: Random length functions for the search with and without the aim.
AIM_CASES = 200


def _no_aim(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(cooperative, "DETOUR_AIM_STEPS", 0)


def test_aim_re_plans_once_where_the_bound_and_the_first_excess_give_the_aim() -> None:
    """Bound 47.6 + 0.5 d (within DETOUR_SCREEN_SHORTFALL of the target 50 from the start),
    length the bound plus an excess 0.05 + 0.0002 d**2 (growing, as PH legs' does): the
    second re-plan is at the offset solved by hand from the bound and the excess at the
    first scan offset (0.2), its length lands within DETOUR_TRY_SHORTFALL below the target,
    and it is the first track the search yields."""
    target, first = 50.0, cooperative.DETOUR_FIRST_FRACTION * 10.0
    excess = lambda d: 0.05 + 0.0002 * d * d  # noqa: E731
    bound = lambda d: 47.6 + 0.5 * d  # noqa: E731
    length = lambda d: bound(d) + excess(d)  # noqa: E731
    calls: list[float] = []
    found = next(iter(_mock(length, bound, calls, target).search(10.0, None)))
    aim = target * (1.0 - cooperative.DETOUR_AIM_SHORTFALL)
    by_hand = (aim - excess(first) - 47.6) / 0.5
    assert bound(first) >= target * (1.0 - cooperative.DETOUR_SCREEN_SHORTFALL)
    assert calls[0] == first and len(calls) == 2
    assert abs(calls[1] - by_hand) <= AIM_OFFSET_TOLERANCE
    assert found.path.length == length(calls[1])
    assert 0.0 <= target - found.path.length <= cooperative.DETOUR_TRY_SHORTFALL * target


def test_aim_without_it_the_first_track_in_the_try_window_costs_more_re_plans(
    monkeypatch,
) -> None:
    """The same length: the plain scan and bisection re-plan more offsets before their
    first track within DETOUR_TRY_SHORTFALL below the target than the aim's two."""
    target = 50.0
    bound = lambda d: 47.6 + 0.5 * d  # noqa: E731
    length = lambda d: bound(d) + 0.05 + 0.0002 * d * d  # noqa: E731
    window = cooperative.DETOUR_TRY_SHORTFALL * target
    counts = []
    for aim in (True, False):
        with monkeypatch.context() as mp:
            if not aim:
                _no_aim(mp)
            calls: list[float] = []
            for t in _mock(length, bound, calls, target).search(10.0, None):
                if 0.0 <= target - t.path.length <= window:
                    break
            counts.append(len(calls))
    assert counts[0] == 2 < counts[1]


def test_aim_corrects_once_by_the_excess_measured_at_the_first_aim() -> None:
    """An excess that shrinks (0.29 at the first offset, ~0.10 at the aimed one) lands the
    first aim 0.63% short, within DETOUR_SHORTFALL but outside the try window: it is
    yielded, and the second aim, from the excess measured there, lands within the window."""
    target, first = 50.0, cooperative.DETOUR_FIRST_FRACTION * 10.0
    excess = lambda d: 0.3 - 0.05 * d  # noqa: E731
    bound = lambda d: 47.6 + 0.5 * d  # noqa: E731
    length = lambda d: bound(d) + excess(d)  # noqa: E731
    calls: list[float] = []
    search = _mock(length, bound, calls, target).search(10.0, None)
    one, two = next(search), next(search)
    aim = target * (1.0 - cooperative.DETOUR_AIM_SHORTFALL)
    d1 = (aim - excess(first) - 47.6) / 0.5
    d2 = (aim - excess(d1) - 47.6) / 0.5
    assert len(calls) == 3 and calls[0] == first
    assert abs(calls[1] - d1) <= AIM_OFFSET_TOLERANCE and abs(calls[2] - d2) <= AIM_OFFSET_TOLERANCE
    short = [(target - t.path.length) / target for t in (one, two)]
    assert cooperative.DETOUR_TRY_SHORTFALL < short[0] <= cooperative.DETOUR_SHORTFALL
    assert 0.0 <= short[1] <= cooperative.DETOUR_TRY_SHORTFALL


def test_aim_does_not_re_plan_where_the_bound_jumps_across_what_it_needs(monkeypatch) -> None:
    """A bound that jumps from ~49.1 to 80 at offset 3 (a loop of the Dubins legs) never
    equals what the aim needs (~49.8): the aim re-plans nothing beyond the first offset, so
    the search re-plans exactly the offsets it re-plans without the aim."""
    bound = lambda d: 47.6 + 0.5 * d if d < 3.0 else 80.0  # noqa: E731
    length = lambda d: bound(d) + 0.05  # noqa: E731
    with_aim: list[float] = []
    found = [t.path.length for t in _mock(length, bound, with_aim).search(10.0, None)]
    with monkeypatch.context() as mp:
        _no_aim(mp)
        plain: list[float] = []
        again = [t.path.length for t in _mock(length, bound, plain).search(10.0, None)]
    assert with_aim == plain and found == again
    assert with_aim[0] == cooperative.DETOUR_FIRST_FRACTION * 10.0


@dataclass(frozen=True)
class _RandomSearch:
    """A random length over the offset: the bound ``start + slope d`` plus an excess linear
    and quadratic in ``d``, a loop adding the target beyond ``jump``, not flyable beyond
    ``dead``."""

    target: float
    start: float
    slope: float
    excess: tuple[float, float, float]
    jump: float
    dead: float

    @classmethod
    def draw(cls, rng: np.random.Generator) -> _RandomSearch:
        target = float(rng.uniform(20.0, 80.0))
        return cls(
            target,
            float(rng.uniform(0.93, 0.995)) * target,
            float(rng.uniform(0.01, 0.3)) * target / 20.0,
            (float(rng.uniform(0.0, 0.01)) * target, *(rng.normal(0.0, 0.001, 2) * target)),
            float(rng.uniform(1.0, 40.0)) if rng.random() < 0.3 else math.inf,
            float(rng.uniform(1.0, 40.0)) if rng.random() < 0.2 else math.inf,
        )

    def bound(self, d: float) -> float:
        return self.start + self.slope * d

    def length(self, d: float) -> float | None:
        if d > self.dead:
            return None
        e0, e1, e2 = self.excess
        loop = self.target if d > self.jump else 0.0
        return self.bound(d) + max(e0 + e1 * d + e2 * d * d / 10.0, 0.0) + loop

    def run(self) -> tuple[list[float], list[float]]:
        """(lengths the search yields, offsets it re-plans)."""
        calls: list[float] = []
        case = self

        class Detour(cooperative._Detour):
            def through(self, d: float, cfg: Any) -> Any:
                calls.append(d)
                v = case.length(d)
                return None if v is None else SimpleNamespace(path=SimpleNamespace(length=v))

            def bound(self, d: float, cfg: Any) -> float:
                return case.bound(d)

        detour = Detour("UAV1", SimpleNamespace(), 0, np.zeros(3), 1.0, self.target, 1)
        return [t.path.length for t in detour.search(10.0, None)], calls


def test_aim_only_adds_tracks_before_the_scans_own(monkeypatch) -> None:
    """Random lengths (:class:`_RandomSearch`): the search yields the aim's tracks, each
    within DETOUR_SHORTFALL below the target, and then exactly the tracks of the search
    without the aim, which re-plans the same offsets after the aim's (the first offset's
    re-plan is shared)."""
    rng = np.random.default_rng(7)
    aimed_somewhere = yielded = 0
    for _ in range(AIM_CASES):
        case = _RandomSearch.draw(rng)
        found, calls = case.run()
        with monkeypatch.context() as mp:
            _no_aim(mp)
            plain_found, plain_calls = case.run()
        extra = len(found) - len(plain_found)
        assert extra >= 0 and found[extra:] == plain_found
        floor = case.target * (1.0 - cooperative.DETOUR_SHORTFALL)
        assert all(floor <= v <= case.target for v in found[:extra])
        aimed = [d for d in calls if d not in plain_calls]
        assert len(aimed) <= cooperative.DETOUR_AIM_STEPS
        assert [d for d in calls if d in plain_calls] == plain_calls
        aimed_somewhere += bool(aimed)
        yielded += extra > 0
    # Not vacuous: the aim re-plans in many cases and lands in the window in some.
    assert aimed_somewhere >= AIM_CASES // 4 and yielded >= AIM_CASES // 10
