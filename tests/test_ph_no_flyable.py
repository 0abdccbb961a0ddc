"""The proof that no PH quintic joins two poses flyably (``ph_chain.no_flyable_quintic``),
against the uncertified computations: ``ph.shortest_flyable`` and dense sampling."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.curves import ph
from planner.geometry import Pose
from planner.heuristics import ph_chain

#: Log-speed samples per axis of the dense check (every branch, the whole box).
DENSE = 41


def _random_pair(rng: np.random.Generator, kappa: float) -> tuple[Pose, Pose]:
    # Chords from a fifth to three turn radii with any headings: about half have no
    # flyable quintic, the rest do, often barely.
    chord = rng.uniform(0.2, 3.0) / kappa
    phi = rng.uniform(-math.pi, math.pi)
    a = Pose(float(rng.uniform(-5, 5)), float(rng.uniform(-5, 5)), float(rng.uniform(-3, 3)))
    b = Pose(a.x + chord * math.cos(phi), a.y + chord * math.sin(phi), float(rng.uniform(-3, 3)))
    return a, b


def _box(a: Pose, b: Pose, kappa: float, kappa_low: float) -> tuple[float, float]:
    chord = math.hypot(b.x - a.x, b.y - a.y)
    low = min(ph.SPEED_MIN * max(chord, 1.0 / kappa), chord)
    return low, ph.SPEED_MAX * max(chord, 1.0 / kappa_low)


def _dense_flyable(a: Pose, b: Pose, kappa: float, box: tuple[float, float]) -> bool:
    """Whether any sampled speed pair on any branch gives a flyable quintic (exact check)."""
    s = np.exp(np.linspace(math.log(box[0]), math.log(box[1]), DENSE))
    for d0 in s:
        for d1 in s:
            for c in ph.quintic_hermite_solutions(a, b, (float(d0), float(d1))):
                if c.max_curvature <= kappa:
                    return True
    return False


def test_proofs_agree_with_shortest_flyable_and_dense_sampling():
    rng = np.random.default_rng(20240611)
    kappa = 0.25
    proven = flyable = 0
    for _ in range(60):
        a, b = _random_pair(rng, kappa)
        low_kappa = kappa * float(rng.uniform(0.4, 1.0))
        box = _box(a, b, kappa, low_kappa)
        certified = ph_chain.no_flyable_quintic(a, b, kappa, box)
        fits = [ph.shortest_flyable(a, b, k) for k in (kappa, low_kappa)]
        usable = [f.curve.max_curvature <= kappa for f in fits]
        if certified:
            proven += 1
            # Nothing the uncertified searches return flies, nor any sampled quintic.
            assert not any(usable)
            assert not _dense_flyable(a, b, kappa, box)
        elif any(usable):
            flyable += 1
    # The cases exercise both outcomes.
    assert proven >= 10
    assert flyable >= 10


def test_flyable_pairs_are_never_proven():
    # A quintic of the family that flies, by construction: a gentle S-bend.
    a = Pose(0.0, 0.0, 0.0)
    b = Pose(40.0, 3.0, 0.0)
    assert ph.shortest_flyable(a, b, 0.25).feasible
    assert not ph_chain.no_flyable_quintic(a, b, 0.25, (1.0, 400.0))


def test_tight_root_cells_proven_unflyable_are_unflyable():
    rng = np.random.default_rng(7)
    kappa = 0.25
    checked = 0
    for _ in range(20):
        a, b = _random_pair(rng, kappa)
        for sign in (1.0, -1.0):
            for ref in (1.0, -1.0):
                leg = ph_chain._Leg(a, b, kappa, sign, complex(ref, 0.0))
                n = 16
                g = np.linspace(ph_chain._LOG_MIN, ph_chain._LOG_MAX, n + 1)
                w = g[1] - g[0]
                lo0, lo1 = (v.ravel() for v in np.meshgrid(g[:-1], g[:-1], indexing="ij"))
                li = np.zeros(lo0.size, dtype=int)
                ww = np.full(lo0.size, w)
                _, unfly, _, _ = ph_chain._cell_bounds(
                    [leg], li, lo0, lo1, ww, ww, kappa, tight_root=True
                )
                for c in np.flatnonzero(unfly)[::7]:
                    for f0, f1 in ((0.0, 0.0), (1.0, 1.0), (0.3, 0.8), (1.0, 0.0)):
                        x = np.array([lo0[c] + f0 * w, lo1[c] + f1 * w])
                        assert ph_chain._max_abs_curvature(leg.curve(x)) > kappa
                        checked += 1
    assert checked > 100


def test_tight_root_off_is_the_default():
    # The ceilings keep their bounds: the default call is unchanged by the option.
    rng = np.random.default_rng(3)
    a, b = _random_pair(rng, 0.25)
    leg = ph_chain._Leg(a, b, 0.25, 1.0, 1.0 + 0j)
    lo0 = np.linspace(-2.9, 2.0, 9)
    lo1 = lo0[::-1].copy()
    w = np.full(9, 0.3)
    li = np.zeros(9, dtype=int)
    got = ph_chain._cell_bounds([leg], li, lo0, lo1, w, w, 0.25)
    same = ph_chain._cell_bounds([leg], li, lo0, lo1, w, w, 0.25, tight_root=False)
    for x, y in zip(got, same, strict=True):
        assert np.array_equal(x, y)


@pytest.mark.parametrize(
    ("speeds", "what"),
    [((0.0, 1.0), "speeds"), ((2.0, 1.0), "speeds"), ((1.0, math.inf), "speeds"), (3.0, "speeds")],
)
def test_bad_speeds(speeds, what):
    with pytest.raises(ValueError, match=what):
        ph_chain.no_flyable_quintic(Pose(0, 0, 0), Pose(1, 0, 0), 0.25, speeds)


def test_bad_kappa():
    with pytest.raises(ValueError, match="kappa_max"):
        ph_chain.no_flyable_quintic(Pose(0, 0, 0), Pose(1, 0, 0), -1.0, (1.0, 2.0))


def test_waypoint_plan_is_the_one_without_the_proof(monkeypatch):
    # PH_UNFLYABLE_RULE only skips candidates that would be built unflyable: the plan is
    # bit for bit the one that builds them (two_uav_polygons meets such legs).
    from planner.heuristics import cooperative, waypoint
    from planner.scenario import load_builtin

    sc = load_builtin("two_uav_polygons")
    calls = []
    real = waypoint._no_flyable_ph

    def counted(*args):
        got = real(*args)
        calls.append(got)
        return got

    monkeypatch.setattr(waypoint, "_no_flyable_ph", counted)
    with_proof = cooperative.waypoint_method(sc, "ph")
    assert any(calls)  # the proof did skip candidates
    monkeypatch.setattr(waypoint, "_no_flyable_ph", lambda *args: False)
    without = cooperative.waypoint_method(sc, "ph")
    assert with_proof.status == without.status
    for u in with_proof.paths:
        p, q = with_proof.paths[u], without.paths[u]
        assert p.length == q.length
        s = np.linspace(0.0, float(p.length), 200)
        assert np.array_equal(p.poses(s), q.poses(s))
