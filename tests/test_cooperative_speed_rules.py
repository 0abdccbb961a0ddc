"""The cooperative loop's work-saving rules: the order of DETOUR_RULE's sides and stretches
(DETOUR_TRY_SHORTFALL) and the per-plan memos of step (v)'s stretches and of the inter-UAV
conflict check, each against the computation without it."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from planner.geometry import Pose
from planner.heuristics import conflicts, cooperative
from planner.heuristics.cooperative import LENGTH_TOLERANCE, _detour_bound
from planner.heuristics.stretch import StretchMemo, smallest_loop_gain
from planner.scenario import load_builtin

#: Samples per path when two plans are compared pose by pose.
SAMPLES = 801

#: Random teams for the raise of RAISED_ARRIVAL_RULE with and without its setters.
RAISE_CASES = 2000


def _plan(name: str, family: str, method: str) -> Any:
    f = cooperative.waypoint_method if method == "waypoint" else cooperative.curvature_method
    return f(load_builtin(name), family)


def _captured_detours(name: str, family: str, method: str) -> list[tuple[Any, ...]]:
    seen: list[tuple[Any, ...]] = []
    original = cooperative._detour_to_length

    def capture(*args: Any) -> Any:
        seen.append(args)
        return original(*args)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cooperative, "_detour_to_length", capture)
        _plan(name, family, method)
    return seen


def _same_plans(a: Any, b: Any) -> None:
    """The two plans fly the same paths (sampled poses, bit for bit) with the same added
    waypoints, rounds and status."""
    assert a.status == b.status and a.rounds == b.rounds
    assert list(a.paths) == list(b.paths)
    for u in a.paths:
        pa, pb = a.paths[u], b.paths[u]
        assert float(pa.length) == float(pb.length), u
        s = np.linspace(0.0, float(pa.length), SAMPLES)
        assert np.array_equal(np.asarray(pa.poses(s)), np.asarray(pb.poses(s))), u
    assert a.added_waypoints == b.added_waypoints


# --------------------------------------------------------------------------------------
# DETOUR_RULE: which side first
# --------------------------------------------------------------------------------------


def test_detour_sides_put_the_side_with_the_longer_dubins_bound_first() -> None:
    """On every leg and anchor of the built-in PH detour, the first side searched is the one
    whose Dubins lower bound through the waypoint at the first scan offset (computed here
    from the offset pose by hand) is the larger."""
    detours = _captured_detours("two_uav_ph", "ph", "waypoint")
    assert detours
    checked = 0
    for uav_id, track, target, cfg, rnd in detours:
        kappa = cfg.kappa[uav_id]
        ends = np.concatenate([[0.0], np.cumsum([float(x.length) for x in track.legs])])
        for i in range(len(track.legs)):
            a, b = track.poses[i], track.poses[i + 1]
            chord = math.hypot(b.x - a.x, b.y - a.y)
            d = cooperative.DETOUR_FIRST_FRACTION * chord
            rest = math.fsum(float(x.length) for j, x in enumerate(track.legs) if j != i)
            for fraction in cooperative.DETOUR_ANCHORS:
                s = ends[i] + fraction * (ends[i + 1] - ends[i])
                x, y, h = (float(v) for v in track.path.poses([s])[0])
                bounds = {
                    sign: rest
                    + _detour_bound(
                        a, Pose(x - sign * d * math.sin(h), y + sign * d * math.cos(h), h), b, kappa
                    )
                    for sign in (1.0, -1.0)
                }
                point = np.array([x, y, h])
                first, second = cooperative._detour_sides(
                    uav_id, track, i, point, target, rnd, fraction, chord, cfg
                )
                assert {first.sign, second.sign} == {1.0, -1.0}
                assert bounds[first.sign] >= bounds[second.sign]
                checked += 1
    assert checked >= 3


def test_detour_sides_on_a_tie_search_left_first(monkeypatch: pytest.MonkeyPatch) -> None:
    """Equal bounds on both sides: left (+1) first, as the rule says."""
    monkeypatch.setattr(cooperative._Detour, "bound", lambda self, d, cfg: 7.0)
    first, second = cooperative._detour_sides(
        "UAV1", SimpleNamespace(), 0, np.zeros(3), 10.0, 1, 0.5, 4.0, None
    )
    assert (first.sign, second.sign) == (1.0, -1.0)


# --------------------------------------------------------------------------------------
# DETOUR_RULE: which found track is stretched when (DETOUR_TRY_SHORTFALL)
# --------------------------------------------------------------------------------------


def _track(length: float, tag: str) -> Any:
    return SimpleNamespace(path=SimpleNamespace(length=length), added=(), tag=tag)


def _run_detour(
    monkeypatch: pytest.MonkeyPatch, yields: list[Any], works: set[str], target: float
) -> tuple[Any, list[str]]:
    """``_detour_to_length`` of a one-leg track whose first side's search yields ``yields``
    (the other side nothing), with a stretch that is exact on the tracks tagged ``works``;
    (outcome, tags stretched in order)."""
    tried: list[str] = []
    sides: list[float] = []

    def search(self: Any, chord: float, cfg: Any, at_zero: Any = None) -> Any:
        sides.append(self.sign)
        yield from (yields if len(sides) == 1 else [])

    def stretch(uav_id: str, track: Any, tgt: float, cfg: Any, rnd: int, fixed=()) -> Any:
        tried.append(track.tag)
        ok = track.tag in works
        path = SimpleNamespace(length=tgt if ok else float(track.path.length))
        return SimpleNamespace(exact=ok, path=path, poses=(), legs=(), added=(), how="m", reason="")

    monkeypatch.setattr(cooperative._Detour, "search", search)
    monkeypatch.setattr(cooperative._Detour, "bound", lambda self, d, cfg: 0.0)
    monkeypatch.setattr(cooperative, "_stretch", stretch)
    monkeypatch.setattr(conflicts, "meets_obstacle", lambda *a, **k: False)
    monkeypatch.setattr(cooperative, "DETOUR_ANCHORS", (0.5,))
    path = SimpleNamespace(poses=lambda s: np.zeros((len(s), 3)))
    track = SimpleNamespace(
        legs=(SimpleNamespace(length=10.0),), poses=(Pose(0, 0, 0), Pose(10, 0, 0)), path=path
    )
    cfg = SimpleNamespace(radius={"UAV1": 1.0}, obstacles=(), meets_memo={}, family="dubins")
    return cooperative._detour_to_length("UAV1", track, target, cfg, 1), tried


def test_a_found_track_within_the_try_window_is_stretched_at_once(monkeypatch) -> None:
    """Found in order: 0.9% short (waits), 0.3% short (within DETOUR_TRY_SHORTFALL, tried at
    once and taken): the far one is never stretched."""
    target = 100.0
    assert 0.3 <= 100 * cooperative.DETOUR_TRY_SHORTFALL < 0.9 <= 100 * cooperative.DETOUR_SHORTFALL
    out, tried = _run_detour(
        monkeypatch, [_track(99.1, "far"), _track(99.7, "near")], {"far", "near"}, target
    )
    assert tried == ["near"]
    assert out is not None and float(out[0].path.length) == target


def test_waiting_tracks_are_stretched_nearest_first_after_the_search(monkeypatch) -> None:
    """Only tracks beyond the try window: none is stretched during the search; afterwards
    the nearest first, then the next, until one stretch is exact."""
    yields = [_track(99.05, "a"), _track(99.4, "b"), _track(99.2, "c")]
    out, tried = _run_detour(monkeypatch, yields, {"c"}, 100.0)
    assert tried == ["b", "c"]
    assert out is not None and float(out[0].path.length) == 100.0
    out, tried = _run_detour(monkeypatch, yields, set(), 100.0)
    assert tried == ["b", "c", "a"] and out is None


def test_an_exact_found_track_is_taken_without_a_stretch(monkeypatch) -> None:
    out, tried = _run_detour(
        monkeypatch, [_track(99.1, "far"), _track(100.0 * (1 - 1e-12), "exact")], set(), 100.0
    )
    assert tried == [] and out is not None and out[0].tag == "exact"
    assert abs(float(out[0].path.length) - 100.0) <= LENGTH_TOLERANCE * 100.0


def test_the_built_in_detour_is_the_one_trying_every_track_at_once_finds(monkeypatch) -> None:
    """two_uav_ph's PH detour without DETOUR_AIM_RULE (the aim finds its track before the
    scan, whatever the side order and try window, so it would hide them): the same track
    as the search that stretches every track as it is found (DETOUR_TRY_SHORTFALL =
    DETOUR_SHORTFALL) and searches left first, with one stretch instead of two."""
    (args,) = _captured_detours("two_uav_ph", "ph", "waypoint")
    monkeypatch.setattr(cooperative, "DETOUR_AIM_STEPS", 0)
    counted: list[float] = []

    def count(*a: Any, **k: Any) -> Any:
        counted.append(float(a[1].path.length))
        return original(*a, **k)

    def left_first(uav_id, track, leg, point, target, rnd, fraction, chord, cfg):  # noqa: ANN001
        return tuple(
            cooperative._Detour(uav_id, track, leg, point, s, target, rnd, fraction)
            for s in (1.0, -1.0)
        )

    # A PH detour's finishing stretch is _ph_exact (PH_CONTINUITY_RULE: re-fitted, then speeds).
    original = cooperative._ph_exact
    with monkeypatch.context() as mp:
        mp.setattr(cooperative, "_ph_exact", count)
        new = cooperative._detour_to_length(*args)
    fast = len(counted)
    with monkeypatch.context() as mp:
        mp.setattr(cooperative, "_ph_exact", count)
        mp.setattr(cooperative, "DETOUR_TRY_SHORTFALL", cooperative.DETOUR_SHORTFALL)
        mp.setattr(cooperative, "_detour_sides", left_first)
        old = cooperative._detour_to_length(*args)
    assert new is not None and old is not None
    assert new[0].poses == old[0].poses and float(new[0].path.length) == float(old[0].path.length)
    assert fast == 1 and len(counted) - fast == 2


# --------------------------------------------------------------------------------------
# Per-plan memos of step (v) and of the conflict check
# --------------------------------------------------------------------------------------


def _unmemoised(mp: pytest.MonkeyPatch) -> None:
    """The loop without the stretch and conflict memos."""
    mp.setattr(cooperative, "_stretch_one", cooperative._stretch_once)
    mp.setattr(
        cooperative,
        "_separation_hits",
        lambda paths, cfg: conflicts.separation_hits(
            paths, {u: cfg.speed[u] for u in paths}, {u: cfg.radius[u] for u in paths}
        ),
    )


@pytest.mark.parametrize("method", ["waypoint", "curvature"])
def test_memos_leave_the_plan_as_it_is_and_save_work(method: str) -> None:
    """two_uav_polygons with clothoid legs takes a separation candidate: the next round's
    stretch and conflict check are its prediction's, so fewer conflict checks run, and the
    plan is the same as without the memos, pose for pose."""
    calls: list[int] = []
    original = conflicts.separation_hits

    def count(*a: Any, **k: Any) -> Any:
        calls.append(1)
        return original(*a, **k)

    with pytest.MonkeyPatch.context() as mp:
        # LENGTH_SWAP_RULE finishes this plan in one round; without it the plan takes the
        # separation candidate this test is about.
        mp.setattr(cooperative, "_swap_to_length", lambda *a, **k: None)
        mp.setattr(conflicts, "separation_hits", count)
        fast = _plan("two_uav_polygons", "clothoid", method)
        memoised = len(calls)
        _unmemoised(mp)
        plain = _plan("two_uav_polygons", "clothoid", method)
    assert fast.rounds >= 2
    assert memoised < len(calls) - memoised
    _same_plans(fast, plain)


def _hits(hits: Any) -> list[tuple[Any, ...]]:
    return [(h.uavs, h.t_start, h.t_end, h.t, h.depth, h.s, h.points.tolist()) for h in hits]


def test_separation_memo_is_by_identity_and_order() -> None:
    """The memo answers with the exact check's result for the same path objects in the same
    order, and computes again for equal but different objects or another order."""
    plan = _plan("two_uav_polygons", "dubins", "waypoint")
    cfg = SimpleNamespace(
        speed={u.id: float(u.speed) for u in load_builtin("two_uav_polygons").uavs},
        radius={u.id: float(u.safety_radius) for u in load_builtin("two_uav_polygons").uavs},
        separation_memo={},
    )
    paths = dict(plan.paths)
    ids = list(paths)
    # Two paths whose positions at equal times coincide: certainly in conflict.
    both = {ids[0]: paths[ids[0]], ids[1]: paths[ids[0]]}
    for case in (paths, both):
        expect = conflicts.separation_hits(case, cfg.speed, cfg.radius)
        assert _hits(cooperative._separation_hits(case, cfg)) == _hits(expect)
        assert cooperative._separation_hits(case, cfg) is cooperative._separation_hits(case, cfg)
    assert cooperative._separation_hits(both, cfg)
    swapped = {ids[1]: both[ids[1]], ids[0]: both[ids[0]]}
    assert _hits(cooperative._separation_hits(swapped, cfg)) == _hits(
        conflicts.separation_hits(swapped, cfg.speed, cfg.radius)
    )
    assert len(cfg.separation_memo) == 3


def test_stretch_memo_is_by_track_target_kept_legs_and_round() -> None:
    """A remembered stretch is returned only for the same track object, target, kept legs
    and round; each result equals the stretch computed afresh."""
    (args,) = _captured_detours("two_uav_ph", "ph", "waypoint")
    uav_id, track, target, cfg, rnd = args
    cfg2 = cooperative._Config(
        **{
            k: getattr(cfg, k)
            for k in (
                "family repair max_rounds curvature_ratio sharpness obstacles builders kappa "
                "radius speed equalise"
            ).split()
        }
    )
    short = 0.5 * (float(track.path.length) + target)
    first = cooperative._stretch_one(uav_id, track, short, cfg2, rnd)
    assert cooperative._stretch_one(uav_id, track, short, cfg2, rnd) is first
    again = cooperative._stretch_once(uav_id, track, short, cfg2, rnd)
    assert again[1:] == first[1:] and again[0].poses == first[0].poses
    assert float(again[0].path.length) == float(first[0].path.length)
    assert cooperative._stretch_one(uav_id, track, short, cfg2, rnd + 1) is not first
    copy = cooperative._Track(track.poses, track.legs, track.path, track.added, track.chain)
    assert cooperative._stretch_one(uav_id, copy, short, cfg2, rnd) is not first
    assert len(cfg2.stretch_one_memo) == 3


# --------------------------------------------------------------------------------------
# DETOUR_AIM_RULE on the built-in detour
# --------------------------------------------------------------------------------------


def test_the_built_in_detour_aims_its_offset_and_stretches_once(monkeypatch) -> None:
    """two_uav_ph's PH detour: two re-plans (the first scan offset, then the aimed one, at
    which the Dubins bound computed here by hand plus the first offset's excess is the aim
    to the window the rule allows) and one stretch, against more re-plans without the aim;
    both exact, clear and within kappa_max."""
    (args,) = _captured_detours("two_uav_ph", "ph", "waypoint")
    uav_id, track, target, cfg, rnd = args
    runs = []
    for aim in (True, False):
        replans: list[tuple[Any, float, Any]] = []
        stretches: list[float] = []
        # A PH detour's finishing stretch is _ph_exact (PH_CONTINUITY_RULE).
        through, stretch = cooperative._Detour.through, cooperative._ph_exact

        def recorded(self: Any, d: float, c: Any, through: Any = through, out=replans) -> Any:  # noqa: ANN001
            t = through(self, d, c)
            out.append((self, d, t))
            return t

        def counted(*a: Any, stretch: Any = stretch, out=stretches, **k: Any) -> Any:  # noqa: ANN001
            out.append(float(a[1].path.length))
            return stretch(*a, **k)

        with monkeypatch.context() as mp:
            mp.setattr(cooperative._Detour, "through", recorded)
            mp.setattr(cooperative, "_ph_exact", counted)
            if not aim:
                mp.setattr(cooperative, "DETOUR_AIM_STEPS", 0)
            runs.append((cooperative._detour_to_length(*args), replans, stretches))
    (fast, replans, stretches), (plain, plain_replans, _) = runs
    assert len(replans) == 2 and len(stretches) == 1 and len(plain_replans) > 2
    (side, d0, t0), (same, d1, _) = replans
    assert side is same and d0 == cooperative.DETOUR_FIRST_FRACTION * _chord(track, side.leg)
    kappa = cfg.kappa[uav_id]
    a, b = track.poses[side.leg], track.poses[side.leg + 1]
    rest = math.fsum(float(x.length) for j, x in enumerate(track.legs) if j != side.leg)
    x, y, h = (float(v) for v in side.point)

    def by_hand(d: float) -> float:
        s = side.sign * d
        return rest + _detour_bound(a, Pose(x - s * math.sin(h), y + s * math.cos(h), h), b, kappa)

    excess = float(t0.path.length) - by_hand(d0)
    aim = target * (1.0 - cooperative.DETOUR_AIM_SHORTFALL)
    slack = (cooperative.DETOUR_TRY_SHORTFALL - cooperative.DETOUR_AIM_SHORTFALL) * target
    assert excess >= 0.0 and abs(by_hand(d1) + excess - aim) <= slack
    for out in (fast, plain):
        assert out is not None
        new = out[0]
        assert abs(float(new.path.length) - target) <= LENGTH_TOLERANCE * target
        assert not conflicts.meets_obstacle(new.path, cfg.obstacles, cfg.radius[uav_id])
        bound = kappa * (1.0 + cooperative.FLYABLE_TOLERANCE)
        assert all(float(leg.max_curvature) <= bound for leg in new.legs)


def _chord(track: Any, leg: int) -> float:
    a, b = track.poses[leg], track.poses[leg + 1]
    return math.hypot(b.x - a.x, b.y - a.y)


# --------------------------------------------------------------------------------------
# RAISED_ARRIVAL_RULE: the UAVs whose loops set a raised arrival are stretched last
# --------------------------------------------------------------------------------------


def _fake_stretch(fail: set[str], log: list[str]) -> Any:
    def stretch_one(u: str, track: Any, target: float, cfg: Any, rnd: int, kept=frozenset()):  # noqa: ANN001, ANN202
        log.append(u)
        return SimpleNamespace(tag=(u, target)), f"{u} note", (f"{u} fails" if u in fail else "")

    return stretch_one


def _safe(*ids: str) -> dict[str, Any]:
    return {u: SimpleNamespace(path=SimpleNamespace(length=10.0 + k)) for k, u in enumerate(ids)}


def test_stretch_all_stretches_the_last_ones_last_and_skips_them_after_a_failure(
    monkeypatch,
) -> None:
    """With UAV1 and UAV3 last: UAV2 and UAV4 first; when one of those fails, UAV1 and UAV3
    are not stretched; when none does, all are, and tracks and notes come in the order of
    the UAVs whatever the order of the work."""
    safe = _safe("UAV1", "UAV2", "UAV3", "UAV4")
    targets = dict.fromkeys(safe, 20.0)
    last = frozenset({"UAV1", "UAV3"})
    for fail, stretched, tracks in (
        ({"UAV2"}, ["UAV2", "UAV4"], ["UAV2", "UAV4"]),
        ({"UAV3"}, ["UAV2", "UAV4", "UAV1", "UAV3"], ["UAV1", "UAV2", "UAV3", "UAV4"]),
        (set(), ["UAV2", "UAV4", "UAV1", "UAV3"], ["UAV1", "UAV2", "UAV3", "UAV4"]),
    ):
        log: list[str] = []
        monkeypatch.setattr(cooperative, "_stretch_one", _fake_stretch(fail, log))
        out, notes, failures = cooperative._stretch_all(safe, targets, "", None, 1, {}, {}, last)
        assert log == stretched
        assert list(out) == tracks and notes == [f"{u} note" for u in tracks]
        assert failures == {u: f"{u} fails" for u in fail}
    log = []
    monkeypatch.setattr(cooperative, "_stretch_one", _fake_stretch({"UAV2"}, log))
    cooperative._stretch_all(safe, targets, "", None, 1, {}, {})
    assert log == ["UAV1", "UAV2", "UAV3", "UAV4"]


def test_stretch_raised_skips_the_setters_only_before_the_last_raise(monkeypatch) -> None:
    """UAV2 failed at the reference; at the first raise (set by UAV2's loop) UAV1 fails and
    UAV2 is not stretched; at the second (set by UAV1's larger loop: half UAV2's kappa_max)
    UAV1 fails again and both are stretched, so the plan's reason has every UAV's."""
    safe = _safe("UAV1", "UAV2")
    cfg = SimpleNamespace(
        speed=dict.fromkeys(safe, 1.0),
        kappa={"UAV1": 0.5, "UAV2": 1.0},
        family="dubins",
        sharpness={},
    )
    log: list[str] = []
    monkeypatch.setattr(cooperative, "_stretch_one", _fake_stretch({"UAV1"}, log))
    failed = {"UAV2": "UAV2 fails"}
    targets = {"UAV1": 10.0, "UAV2": 10.0}
    assert cooperative._stretch_raised(safe, targets, failed, cfg, 1, {}, {}) is None
    assert log == ["UAV1", "UAV1", "UAV2"]
    assert failed["UAV2"].count("UAV1 fails") == 2 and failed["UAV2"].count("UAV2 fails") == 1


def test_stretch_raised_gives_every_reason_when_no_second_raise_follows(monkeypatch) -> None:
    """UAV2 failed at the reference and its loop (half UAV1's kappa_max) sets the first
    raise; UAV1 fails there, and its smaller loop cannot raise it again: the plan is
    infeasible, and its reason is the one found with every UAV stretched at every raise
    (UAV2's failure at the raised arrival included), not only UAV1's."""
    safe = {u: SimpleNamespace(path=SimpleNamespace(length=10.0)) for u in ("UAV1", "UAV2")}
    cfg = SimpleNamespace(
        speed=dict.fromkeys(safe, 1.0),
        kappa={"UAV1": 1.0, "UAV2": 0.5},
        family="dubins",
        sharpness={},
    )

    def stretch_one(u: str, track: Any, target: float, cfg: Any, rnd: int, kept=frozenset()):  # noqa: ANN001, ANN202
        return SimpleNamespace(tag=(u, target)), "", f"{u} fails at {target!r}"

    reasons = []
    for skip in (True, False):
        with monkeypatch.context() as mp:
            mp.setattr(cooperative, "_stretch_one", stretch_one)
            if not skip:
                every = cooperative._stretch_all
                mp.setattr(cooperative, "_stretch_all", lambda *a, every=every: every(*a[:7]))
            failed = {"UAV2": "UAV2 fails at the reference"}
            targets = {"UAV1": 10.0, "UAV2": 10.0}
            assert cooperative._stretch_raised(safe, targets, failed, cfg, 1, {}, {}) is None
            reasons.append(failed["UAV2"])
    assert reasons[0] == reasons[1]
    raised = 10.0 + smallest_loop_gain("dubins", 0.5, None)
    assert reasons[0].endswith(f"UAV1 fails at {raised!r}; UAV2 fails at {raised!r}")


def test_the_uavs_that_set_a_raise_do_not_change_the_next_one() -> None:
    """RAISED_ARRIVAL_RULE's skip is sound: for random safe lengths, speeds and curvature
    bounds, the next raise from the UAVs that fail at a raise, with or without the UAVs
    whose loops set that raise among them, is the same (or no raise either way, up to a
    rounding ulp of the arrival)."""
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(RAISE_CASES):
        n = int(rng.integers(2, 7))
        ids = [f"UAV{k}" for k in range(n)]
        safe = {
            u: SimpleNamespace(path=SimpleNamespace(length=float(rng.uniform(10, 60)))) for u in ids
        }
        cfg = SimpleNamespace(
            speed={u: float(rng.uniform(0.5, 3.0)) for u in ids},
            kappa={u: float(rng.uniform(0.02, 1.0)) for u in ids},
            family="dubins",
            sharpness={},
        )
        start = {
            u: cfg.speed[u] * max(float(safe[u].path.length) / cfg.speed[u] for u in ids)
            for u in ids
        }
        setters = [u for u in ids if rng.random() < 0.4] or ids[:1]
        first = cooperative._raised_targets(safe, setters, start, cfg)
        if not first:
            continue
        others = [u for u in ids if u not in setters and rng.random() < 0.6]
        if not others:
            continue
        with_setters = cooperative._raised_targets(safe, others + setters, first, cfg)
        without = cooperative._raised_targets(safe, others, first, cfg)
        if without:
            assert with_setters == without
            checked += 1
        elif with_setters:
            arrival = max(first[u] / cfg.speed[u] for u in ids)
            assert all(
                v / cfg.speed[u] <= arrival * (1.0 + 4.0 * np.finfo(float).eps)
                for u, v in with_setters.items()
            )
    assert checked >= RAISE_CASES // 10


@pytest.mark.parametrize("method", ["waypoint", "curvature"])
def test_raised_arrival_order_leaves_the_plan_as_it_is(monkeypatch, method: str) -> None:
    """two_uav_polygons with clothoid and PH legs raises the arrival: the plan is the same,
    pose for pose and note for note, as with every UAV stretched at every raise, with no
    more stretches (clothoid waypoint: one fewer, UAV2's at the first raise)."""
    for family in ("clothoid", "ph"):
        counts = []
        plans = []
        for skip in (True, False):
            calls: list[str] = []
            once = cooperative._stretch_once

            def counted(*a: Any, once: Any = once, calls: list[str] = calls, **k: Any) -> Any:
                calls.append(a[0])
                return once(*a, **k)

            with monkeypatch.context() as mp:
                # Without LENGTH_SWAP_RULE, which spares the clothoid plan the raise.
                mp.setattr(cooperative, "_swap_to_length", lambda *a, **k: None)
                mp.setattr(cooperative, "_stretch_once", counted)
                if not skip:
                    every = cooperative._stretch_all
                    mp.setattr(
                        cooperative,
                        "_stretch_all",
                        lambda *a, every=every: every(*a[:7]),
                    )
                plans.append(_plan("two_uav_polygons", family, method))
            counts.append(len(calls))
        _same_plans(*plans)
        assert [s.note for s in plans[0].history] == [s.note for s in plans[1].history]
        assert counts[0] <= counts[1]
        if (family, method) == ("clothoid", "waypoint"):
            assert counts[0] == counts[1] - 1


# --------------------------------------------------------------------------------------
# Per-plan memos of the builders' legs and of the obstacle checks
# --------------------------------------------------------------------------------------


def _without_leg_and_obstacle_memos(mp: pytest.MonkeyPatch) -> None:
    """The loop without the builders' LegMemo and the obstacle-check memos."""
    from planner.heuristics.legs import LegBuilder

    mp.setattr(LegBuilder, "_key", lambda self, what, a, b: None)
    mp.setattr(
        cooperative,
        "_obstacle_hits",
        lambda u, path, cfg: conflicts.obstacle_hits(path, cfg.obstacles, cfg.radius[u]),
    )
    mp.setattr(
        cooperative,
        "_meets_obstacle",
        lambda u, path, cfg: conflicts.meets_obstacle(path, cfg.obstacles, cfg.radius[u]),
    )


@pytest.mark.parametrize(
    ("name", "family", "method", "what"),
    [
        # The waypoint repair rebuilds the legs step (i) built between the poses.
        ("five_uav_ellipses", "clothoid", "waypoint", "cc_path"),
        # ... and those the safety-circle repair built before its fallback (with the
        # fallback's curvature repair kept whatever its length, the rule before
        # FALLBACK_DETOUR_RULE: its separation round re-plans several candidates).
        ("two_uav_polygons", "clothoid", "curvature-kept", "cc_path"),
        # Step (vi) re-checks a stretch that a round kept (before LEAVE_TWO_OUT_RULE found
        # the clear stretch in round 1, this plan's second round).
        ("five_uav_ellipses", "dubins", "waypoint-one-out", "obstacle_hits"),
        # The fallback's second curvature attempt asks of the chain its repair checked.
        ("five_uav_ellipses", "ph", "curvature", "meets_obstacle"),
    ],
)
def test_leg_and_obstacle_memos_leave_the_plan_as_it_is_and_save_work(
    name: str, family: str, method: str, what: str
) -> None:
    """Each of these plans asks a memo again: it is the same plan, pose for pose, as without
    the memos, with fewer of the remembered computations."""
    from planner.curves import clothoid

    owner = clothoid if what == "cc_path" else conflicts
    original = getattr(owner, what)
    calls: list[int] = []

    def count(*a: Any, **k: Any) -> Any:
        calls.append(1)
        return original(*a, **k)

    with pytest.MonkeyPatch.context() as mp:
        if method == "curvature-kept":
            mp.setattr(cooperative, "_keeps_curvature_repair", lambda again, legs: True)
            method = "curvature"
        if method == "waypoint-one-out":
            from planner.heuristics import stretch

            mp.setattr(stretch, "LEAVE_OUT_MAX", 1)
            method = "waypoint"
        mp.setattr(owner, what, count)
        fast = _plan(name, family, method)
        memoised = len(calls)
        _without_leg_and_obstacle_memos(mp)
        plain = _plan(name, family, method)
    assert memoised < len(calls) - memoised
    _same_plans(fast, plain)
    assert fast.reason == plain.reason
    assert [s.lengths for s in fast.history] == [s.lengths for s in plain.history]


def _obstacle_hit_rows(hits: Any) -> list[tuple[Any, ...]]:
    return [(h.obstacle_index, h.entry_s, h.exit_s, h.deepest_s, h.depth) for h in hits]


def test_obstacle_hits_kept_by_a_ph_guide_are_its_paths_hits() -> None:
    """A PH stretch along a Dubins guide keeps its path's obstacle hits in the plan's
    StretchMemo; the cooperative re-check answers with them, and they are the exact
    detector's, for that path object, obstacles and radius only."""
    from planner.curves import ph
    from planner.curves.path import Chain
    from planner.heuristics.stretch import StretchMemo, _stretch_ph_by_guide

    scenario = load_builtin("five_uav_ellipses")
    obstacles = tuple(scenario.obstacles)
    checked = 0
    for factor in (1.05, 1.3):
        a, b, c = Pose(0.0, 40.0, 0.0), Pose(60.0, 40.0, 0.0), Pose(90.0, 70.0, math.pi / 2)
        legs = (ph.quintic_hermite(a, b), ph.quintic_hermite(b, c))
        target = factor * sum(float(leg.length) for leg in legs)
        memo = StretchMemo()
        st = _stretch_ph_by_guide("U1", (a, b, c), legs, target, 0.2, obstacles, 1.0, 1, memo)
        assert st.how == "guide" and st.exact
        want = conflicts.obstacle_hits(st.path, obstacles, 1.0)
        kept = memo.hits_of(st.path, obstacles, 1.0)
        assert kept is not None
        assert _obstacle_hit_rows(kept) == _obstacle_hit_rows(want)
        # Another radius, other obstacles or an equal copy of the path: not these hits.
        assert memo.hits_of(st.path, obstacles, 2.0) is None
        assert memo.hits_of(st.path, obstacles[:1], 1.0) is None
        assert memo.hits_of(Chain(list(st.path.segments)), obstacles, 1.0) is None
        cfg = SimpleNamespace(
            obstacles=obstacles, radius={"U1": 1.0}, hits_memo={}, meets_memo={}, stretch_memo=memo
        )
        assert cooperative._obstacle_hits("U1", st.path, cfg) is kept
        checked += 1
    assert checked == 2


def test_obstacle_memos_are_by_identity_and_uav() -> None:
    """The memos answer with the exact checks' results for the same path object and UAV, and
    compute again for an equal but different object or another UAV (another radius)."""
    from planner.curves.path import Chain

    scenario = load_builtin("five_uav_ellipses")
    plan = _plan("five_uav_ellipses", "dubins", "waypoint")
    radius = {u.id: float(u.safety_radius) for u in scenario.uavs}
    ids = list(plan.paths)
    cfg = SimpleNamespace(
        obstacles=tuple(scenario.obstacles),
        radius={**radius, "wide": 3.0 * radius[ids[0]]},
        hits_memo={},
        meets_memo={},
        stretch_memo=StretchMemo(),
    )
    path = plan.paths[ids[0]]
    copy = Chain(list(path.segments))
    for u, p in ((ids[0], path), ("wide", path), (ids[0], copy)):
        want = conflicts.obstacle_hits(p, cfg.obstacles, cfg.radius[u])
        got = cooperative._obstacle_hits(u, p, cfg)
        assert _obstacle_hit_rows(got) == _obstacle_hit_rows(want)
        assert cooperative._obstacle_hits(u, p, cfg) is got
        meets = conflicts.meets_obstacle(p, cfg.obstacles, cfg.radius[u])
        assert cooperative._meets_obstacle(u, p, cfg) == meets
    # The wider circle meets an obstacle that the plan's own radius clears.
    assert not cooperative._meets_obstacle(ids[0], path, cfg)
    assert cooperative._meets_obstacle("wide", path, cfg)
    assert len(cfg.hits_memo) == 3 and len(cfg.meets_memo) == 3
