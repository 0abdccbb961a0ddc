"""Tests for :data:`planner.heuristics.stretch.JUMP_RULE`: root-finds narrowing onto a jump
of the length are given up early, and nothing else changes.

The references are independent of the rule: analytic lengths with known roots and jumps, and
the same solves with the rule switched off (``JUMP_WIDTH_FRACTION = 0``: a bracket never gets
narrower than zero, so brentq runs as it did before the rule).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from planner.curves import clothoid, dubins
from planner.geometry import Circle, Pose
from planner.heuristics import stretch as st

KAPPA_MAX = 0.2
R_MIN = 1.0 / KAPPA_MAX
SIGMA = KAPPA_MAX**2
#: brentq's worst case per halving of its bracket, with slack: a bracket shrinking to
#: JUMP_WIDTH_FRACTION of its width takes log2(1 / JUMP_WIDTH_FRACTION) halvings, brentq
#: interpolating (and failing) at most once between two bisections; plus its two ends.
EVALUATIONS_PER_HALVING = 2


def solve(
    length: Callable[[float], float], lo: float, hi: float, value: float, rule: bool = True
) -> tuple[list[float], int]:
    """``_brent``'s roots of ``length = value`` on ``[lo, hi]`` and its evaluation count."""
    count = [0]

    def measure(x: float) -> tuple[float, float]:
        count[0] += 1
        return length(x), 0.0

    saved = st.JUMP_WIDTH_FRACTION
    st.JUMP_WIDTH_FRACTION = saved if rule else 0.0
    try:
        roots = list(st._brent(measure, lo, hi, value, st.SOLVE_TOLERANCE * value))
    finally:
        st.JUMP_WIDTH_FRACTION = saved
    return roots, count[0]


# --------------------------------------------------------------------------------------
# Analytic lengths
# --------------------------------------------------------------------------------------

CONTINUOUS = {
    # Smooth, the common case.
    "smooth": lambda x: 100.0 + 20.0 * x + 3.0 * math.sin(5.0 * x),
    # A word ending at a tangency at x = 0 (and at x = 1): the length like a square root,
    # its slope unbounded there.
    "sqrt at lo": lambda x: 100.0 + 10.0 * math.sqrt(max(x, 0.0)),
    "sqrt at hi": lambda x: 100.0 + 10.0 * math.sqrt(max(1.0 - x, 0.0)),
    # Steep: slope 30 times its mean over the bracket at its end.
    "exponential": lambda x: 100.0 + math.exp(30.0 * x) / math.exp(30.0),
}


@pytest.mark.parametrize("name", sorted(CONTINUOUS))
@pytest.mark.parametrize("where", [1e-9, 1e-6, 1e-3, 0.3, 0.5, 0.9, 1.0 - 1e-6, 1.0 - 1e-9])
def test_a_continuous_length_still_converges(name: str, where: float) -> None:
    length = CONTINUOUS[name]
    value = length(where)
    roots, _ = solve(length, 0.0, 1.0, value)
    assert len(roots) == 1
    # The solve tolerance, checked on the analytic length.
    assert abs(length(roots[0]) - value) <= st.SOLVE_TOLERANCE * value
    # The rule never triggers on a continuous length: the same root as without it.
    assert roots == solve(length, 0.0, 1.0, value, rule=False)[0]


@pytest.mark.parametrize("jump_at", [1e-10, 1e-4, 0.1234567, 0.5, 0.999, 1.0 - 1e-9])
@pytest.mark.parametrize("upward", [True, False])
def test_a_jumping_length_is_given_up_after_few_evaluations(jump_at: float, upward: bool) -> None:
    # Continuous on either side of the jump, the target inside the jump: no root.
    def length(x: float) -> float:
        return 100.0 + x + (50.0 if (x > jump_at) == upward else 0.0)

    value = 120.0
    roots, evaluations = solve(length, 0.0, 1.0, value)
    old_roots, old_evaluations = solve(length, 0.0, 1.0, value, rule=False)
    assert roots == old_roots == []
    halvings = math.ceil(math.log2(1.0 / st.JUMP_WIDTH_FRACTION))
    assert evaluations <= EVALUATIONS_PER_HALVING * halvings + 2
    assert 2 * evaluations <= old_evaluations


def test_a_root_next_to_a_jump_is_found() -> None:
    # A real root, then (beyond it, across the same bracket) a jump that keeps the sign.
    def length(x: float) -> float:
        return 100.0 + 40.0 * x + (30.0 if x > 0.7 else 0.0)

    roots, _ = solve(length, 0.0, 1.0, 110.0)
    assert len(roots) == 1 and abs(roots[0] - 0.25) <= 1e-12
    assert roots == solve(length, 0.0, 1.0, 110.0, rule=False)[0]


# --------------------------------------------------------------------------------------
# Stretches: the rule drops only solves that found no root
# --------------------------------------------------------------------------------------


class _Recorder:
    """Wraps ``stretch._brent``: each solve is repeated with the rule off, and the two
    compared."""

    def __init__(self) -> None:
        self.original = st._brent
        self.solves = 0
        self.given_up = 0
        self.evaluations = [0, 0]  # with the rule, without
        self.mismatches: list[tuple[float, float, float]] = []

    def __call__(self, measure, lo, hi, value, tol):
        counts = [0, 0]

        def counted(k: int) -> Callable[[float], tuple[float, float]]:
            def m(x: float) -> tuple[float, float]:
                counts[k] += 1
                return measure(x)

            return m

        with_rule = list(self.original(counted(0), lo, hi, value, tol))
        saved = st.JUMP_WIDTH_FRACTION
        st.JUMP_WIDTH_FRACTION = 0.0
        try:
            without = list(self.original(counted(1), lo, hi, value, tol))
        finally:
            st.JUMP_WIDTH_FRACTION = saved
        self.solves += 1
        self.evaluations[0] += counts[0]
        self.evaluations[1] += counts[1]
        if counts[0] < counts[1]:
            self.given_up += 1
        if with_rule != without:
            self.mismatches.append((lo, hi, value))
        yield from with_rule


def _signature(s: st.Stretch) -> tuple:
    return (
        s.how,
        s.exact,
        s.reason,
        s.path.length,
        tuple((p.x, p.y, p.heading) for p in s.poses),
        tuple(repr(leg) for leg in s.legs),
    )


def _random_calls(family: str, seed: int, cases: int) -> list[tuple[tuple, dict]]:
    """Stretches of random legs among random obstacles: small deficits (detours, whose
    shortest legs jump between words) and larger ones."""
    rng = np.random.default_rng(seed)
    calls = []
    while len(calls) < cases:
        n = int(rng.integers(2, 5))
        poses = [Pose(*rng.uniform(-60.0, 60.0, 2), rng.uniform(-math.pi, math.pi))]
        while len(poses) < n:
            p = Pose(*rng.uniform(-60.0, 60.0, 2), rng.uniform(-math.pi, math.pi))
            if math.hypot(p.x - poses[-1].x, p.y - poses[-1].y) > 3.0 * R_MIN:
                poses.append(p)
        pairs = zip(poses[:-1], poses[1:], strict=True)
        if family == "dubins":
            legs = [dubins.shortest(a, b, R_MIN) for a, b in pairs]
        else:
            legs = [clothoid.cc_path(a, b, KAPPA_MAX, SIGMA) for a, b in pairs]
        total = sum(float(leg.length) for leg in legs)
        # Next to the legs' middles: every candidate may hit, so every stage is reached.
        middles = [leg.poses([0.5 * float(leg.length)])[0, :2] for leg in legs]
        obstacles = [
            Circle(tuple(m + rng.uniform(-6.0, 6.0, 2)), float(rng.uniform(1.0, 4.0)))
            for m in middles
            if rng.uniform() < 0.7
        ]
        kw = {"obstacles": obstacles, "safety_radius": 1.0}
        factor = float(rng.choice([1.0 + rng.uniform(0.001, 0.03), rng.uniform(1.05, 1.5)]))
        calls.append(((f"U{len(calls)}", poses, legs, family, factor * total, KAPPA_MAX), kw))
    return calls


def _check(calls: list[tuple[tuple, dict]], monkeypatch: pytest.MonkeyPatch) -> _Recorder:
    """Every stretch equals its stretch with the rule off, and every solve its solve."""
    original = st.stretch_to_length
    saved = st.JUMP_WIDTH_FRACTION
    monkeypatch.setattr(st, "JUMP_WIDTH_FRACTION", 0.0)
    reference = [_signature(original(*a, **kw)) for a, kw in calls]
    monkeypatch.setattr(st, "JUMP_WIDTH_FRACTION", saved)
    recorder = _Recorder()
    monkeypatch.setattr(st, "_brent", recorder)
    got = [_signature(original(*a, **kw)) for a, kw in calls]
    assert got == reference
    assert recorder.mismatches == []
    return recorder


@pytest.mark.parametrize("family", ["clothoid", "dubins"])
def test_random_stretches_equal_their_stretches_without_the_rule(
    family: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    recorder = _check(_random_calls(family, 1, 40), monkeypatch)
    assert recorder.given_up > 0  # not vacuous: some solves here converged onto jumps


@pytest.mark.parametrize("sharpness_factor", [None, 2.0])
def test_the_chapter_clothoid_plans_give_up_only_solves_without_a_root(
    sharpness_factor: float | None, monkeypatch: pytest.MonkeyPatch
) -> None:
    """five_uav_ellipses with clothoids (the default sharpness and the chapter's setting,
    ``2 kappa_max^2``): every solve of its stretches, with and without the rule, and (the
    chapter's setting) the rule saves evaluations where the old solves converged onto jumps.
    At the default sharpness the plans' stretches meet no jump since FALLBACK_DETOUR_RULE
    shortened the curvature plan, so there only the equality is checked."""
    from planner.heuristics import cooperative
    from planner.scenario import load_builtin

    scenario = load_builtin("five_uav_ellipses")
    options = {}
    if sharpness_factor is not None:
        options["sharpness_max"] = sharpness_factor * scenario.defaults.kappa_max**2
    calls = []
    original = st.stretch_to_length

    def record(*args, **kwargs):
        calls.append((args, kwargs))
        return original(*args, **kwargs)

    monkeypatch.setattr(st, "stretch_to_length", record)
    cooperative.curvature_method(scenario, "clothoid", **options)
    cooperative.waypoint_method(scenario, "clothoid", **options)
    monkeypatch.setattr(st, "stretch_to_length", original)
    assert calls
    recorder = _check(calls, monkeypatch)
    if sharpness_factor is not None:
        # Not vacuous: the rule gave up on jumps here, with far fewer evaluations.
        assert recorder.given_up > 0
        assert 2 * recorder.evaluations[0] < recorder.evaluations[1]


def test_the_rule_is_stated_with_its_parameters() -> None:
    assert 0.0 < st.JUMP_WIDTH_FRACTION < 1e-3
    assert 0.0 < st.JUMP_SHARE < 1.0
    # A square root over a sub-bracket of that fraction keeps sqrt(fraction) of the
    # difference: far below the share, the margin the rule's argument needs.
    assert math.sqrt(st.JUMP_WIDTH_FRACTION) < 0.01 * st.JUMP_SHARE
    # The rule shown to users quotes the values it runs with.
    for value in (st.JUMP_WIDTH_FRACTION, st.JUMP_SHARE, math.sqrt(st.JUMP_WIDTH_FRACTION)):
        assert f"{value:g}" in st.JUMP_RULE
