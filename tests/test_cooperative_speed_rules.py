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
from planner.scenario import load_builtin

#: Samples per path when two plans are compared pose by pose.
SAMPLES = 801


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
    cfg = SimpleNamespace(radius={"UAV1": 1.0}, obstacles=())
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
    """two_uav_ph's PH detour: the same track as the search that stretches every track as it
    is found (DETOUR_TRY_SHORTFALL = DETOUR_SHORTFALL) and searches left first, with one
    stretch instead of two."""
    (args,) = _captured_detours("two_uav_ph", "ph", "waypoint")
    counted: list[float] = []
    original = cooperative._stretch

    def count(*a: Any, **k: Any) -> Any:
        counted.append(float(a[1].path.length))
        return original(*a, **k)

    def left_first(uav_id, track, leg, point, target, rnd, fraction, chord, cfg):  # noqa: ANN001
        return tuple(
            cooperative._Detour(uav_id, track, leg, point, s, target, rnd, fraction)
            for s in (1.0, -1.0)
        )

    with monkeypatch.context() as mp:
        mp.setattr(cooperative, "_stretch", count)
        new = cooperative._detour_to_length(*args)
    fast = len(counted)
    with monkeypatch.context() as mp:
        mp.setattr(cooperative, "_stretch", count)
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
