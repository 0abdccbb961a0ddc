"""The obstacle depth's ends-and-length screen of circles, against the unscreened sum.

:meth:`planner.heuristics.stretch._Obstacles.depth` passes the clearance screen only the
circles that :meth:`_Obstacles._near` cannot prove a leg keeps out of.  It claims the same
depth, bit for bit, as summing the clearance screen's margins over every circle: a circle
left out has a margin >= 0 (it adds nothing), and a circle kept has the margin it has among
all of them.  Checked on random Dubins legs, CC legs and legs holding a loop, among few
circles (the scalar test) and many (the vectorised one), some crossing, some touching to
rounding and some far.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.curves import clothoid, dubins
from planner.curves.path import Arc, Chain, Line
from planner.geometry import Circle, Pose
from planner.heuristics import clearance
from planner.heuristics.stretch import NEAR_SCALAR_CIRCLES, _Obstacles
from planner.safety import CLEARANCE_TOLERANCE

KAPPA_MAX = 0.2
SAFETY_RADIUS = 0.5
#: The clearance screen's kernel switch: set to 0, every path is measured by the vectorised
#: kernel whatever the number of circles (its scalar kernel gives the same bits).
_KERNEL_SWITCHES = ("SCALAR_PAIRS",)


class _Obstacle:
    def __init__(self, circle: Circle) -> None:
        self.safety_circle = circle


def _random_leg(rng: np.random.Generator, kind: str):  # noqa: ANN202
    a = Pose(*rng.uniform(-30.0, 30.0, 2), rng.uniform(-math.pi, math.pi))
    b = Pose(*rng.uniform(-30.0, 30.0, 2), rng.uniform(-math.pi, math.pi))
    if kind == "dubins":
        return dubins.shortest(a, b, float(rng.uniform(1.0, 2.0)) / KAPPA_MAX)
    if kind == "cc":
        kappa = KAPPA_MAX * float(rng.uniform(0.5, 1.0))
        return clothoid.cc_path(a, b, kappa, kappa * kappa)
    if kind == "lines":
        first = Line(a, float(rng.uniform(1.0, 20.0)))
        turn = Arc(first.end, float(rng.choice([-1.0, 1.0])) * KAPPA_MAX, 5.0)
        return Chain([first, turn, Line(turn.end, float(rng.uniform(1.0, 20.0)))])
    leg = dubins.shortest(a, b, 1.0 / KAPPA_MAX)
    loop = Arc(a, float(rng.choice([-1.0, 1.0])) * KAPPA_MAX, 2.0 * math.pi / KAPPA_MAX)
    return Chain([loop, leg])


def _circles_around(
    rng: np.random.Generator,
    leg,  # noqa: ANN001
    count: int,
    crossing_first: bool = False,
) -> list[Circle]:
    pts = leg.poses(np.linspace(0.0, float(leg.length), 60))[:, :2]
    circles = []
    for _ in range(count):
        p = pts[int(rng.integers(len(pts)))]
        direction = rng.uniform(-math.pi, math.pi)
        # Crossing, far, or touching to rounding (the inflated circle's edge on a point);
        # ``crossing_first``: a third of them crossing, a third far.
        if crossing_first:
            gaps = [rng.uniform(-3.0, 0.0), rng.uniform(0.0, 60.0), rng.uniform(-1e-9, 1e-9)]
        else:
            gaps = [rng.uniform(-3.0, 80.0), rng.uniform(-1e-9, 1e-9)]
        gap = float(rng.choice(gaps))
        radius = float(rng.uniform(0.5, 6.0))
        centre = p + (radius + gap + SAFETY_RADIUS) * np.array(
            [math.cos(direction), math.sin(direction)]
        )
        circles.append(Circle((float(centre[0]), float(centre[1])), radius))
    return circles


@pytest.mark.parametrize("kind", ["dubins", "cc", "loop"])
@pytest.mark.parametrize("many", [False, True])
@pytest.mark.parametrize("one_kernel", [True, False])
def test_screened_depth_is_the_sum_over_every_circle(
    kind: str, many: bool, one_kernel: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    if one_kernel:
        for name in _KERNEL_SWITCHES:
            if hasattr(clearance, name):
                monkeypatch.setattr(clearance, name, 0)
    rng = np.random.default_rng(2025 + 7 * many + {"dubins": 0, "cc": 1, "loop": 2}[kind])
    left_out = kept = crossing = 0
    for _ in range(150 if kind != "cc" else 60):
        leg = _random_leg(rng, kind)
        # Few circles: the scalar test; many: the vectorised one.
        count = int(
            rng.integers(NEAR_SCALAR_CIRCLES + 1, 2 * NEAR_SCALAR_CIRCLES)
            if many
            else rng.integers(1, NEAR_SCALAR_CIRCLES)
        )
        obs = _Obstacles.of([_Obstacle(c) for c in _circles_around(rng, leg, count)], SAFETY_RADIUS)
        margins = obs._screened_margins(leg)  # every circle, unscreened
        tol = CLEARANCE_TOLERANCE * np.maximum(1.0, obs.radii)
        full = float(np.sum(-margins[margins < -tol]))
        near = obs._near(leg)
        out = np.setdiff1d(np.arange(len(obs.radii)), near)
        # Sound: every circle left out is clear of the leg (margin >= 0, not just > -tol).
        assert bool(np.all(margins[out] >= 0.0))
        kept_margins = obs._clearances(leg, near)
        # Each circle kept has the margin it has among all of them, and the depth is the
        # unscreened sum, bit for bit (with the kernel switch on too: the clearance screen's
        # scalar and vectorised kernels give the same bits).
        assert np.array_equal(kept_margins, margins[near])
        assert obs.depth((leg,)) == full
        left_out += out.size
        kept += near.size
        crossing += int(np.count_nonzero(margins < -tol))
    # The screen left out circles and kept some, and the depths were not all zero.
    assert left_out > 0 and kept > 0 and crossing > 0


def test_near_scalar_and_vectorised_tests_agree_away_from_the_margin() -> None:
    # The two implementations of the same inequality keep the same circles except where the
    # sums are within rounding of the margin (none of these random cases).
    rng = np.random.default_rng(77)
    for _ in range(200):
        leg = _random_leg(rng, "dubins")
        circles = _circles_around(rng, leg, NEAR_SCALAR_CIRCLES + 5)
        many = _Obstacles.of([_Obstacle(c) for c in circles], SAFETY_RADIUS)
        scalar = []
        for lo in range(0, len(circles), NEAR_SCALAR_CIRCLES):
            few = _Obstacles.of(
                [_Obstacle(c) for c in circles[lo : lo + NEAR_SCALAR_CIRCLES]], SAFETY_RADIUS
            )
            scalar += (few._near(leg) + lo).tolist()
        assert many._near(leg).tolist() == scalar
