"""Timings of the curve constructions and the verifier against the project's floors.

Run ``python benchmarks/curves.py`` (or ``make bench``).  Each case is timed with
:mod:`timeit` over several repeats; the table shows the best and the median time per call
(per pair for the batched Dubins lengths) and passes when the best is within the floor —
the best repeat is the one least disturbed by the rest of the machine.

Inputs are drawn from a seeded generator, so every run times the same work.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import timeit
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

SEED = 20110101
#: Side of the square field the random poses and obstacles are drawn in (the chapter's
#: five-UAV scenario uses 200 x 200).
FIELD = 200.0


@dataclass(frozen=True)
class Case:
    """One timed case: ``run()`` does ``per_run`` units of work; the floor is per unit."""

    name: str
    unit: str
    run: Callable[[], object]
    per_run: int
    floor_s: float
    number: int
    repeat: int


@dataclass(frozen=True)
class Timing:
    case: Case
    best_s: float
    median_s: float

    @property
    def passed(self) -> bool:
        return self.best_s <= self.case.floor_s


def random_poses(rng: np.random.Generator, n: int) -> np.ndarray:
    """``(n, 3)`` poses uniform in the field with uniform headings."""
    xy = rng.uniform(0.0, FIELD, size=(n, 2))
    heading = rng.uniform(-math.pi, math.pi, size=(n, 1))
    return np.hstack([xy, heading])


def verify_case(rng: np.random.Generator) -> tuple[object, object, object]:
    """Five UAVs x four legs among twenty circles: the scenario, its Dubins plan and its PH
    plan (shortest flyable legs of each family)."""
    from planner.heuristics.shortest import shortest_paths
    from planner.scenario import load_scenario

    uavs = []
    for k in range(5):
        poses = random_poses(rng, 5)
        uavs.append(
            {
                "id": f"UAV{k + 1}",
                "waypoints": [
                    {"x": float(p[0]), "y": float(p[1]), "heading_deg": math.degrees(p[2])}
                    for p in poses
                ],
            }
        )
    centers = rng.uniform(0.0, FIELD, size=(20, 2))
    radii = rng.uniform(2.0, 8.0, size=20)
    scenario = load_scenario(
        {
            "version": 1,
            "name": "bench_verify",
            "defaults": {"speed": 1.0, "kappa_max": 0.1, "safety_radius": 1.0},
            "uavs": uavs,
            "obstacles": [
                {"type": "circle", "center": [float(c[0]), float(c[1])], "radius": float(r)}
                for c, r in zip(centers, radii, strict=True)
            ],
            "arrival": "free",
        }
    )
    return scenario, shortest_paths(scenario, "dubins"), shortest_paths(scenario, "ph")


def build_cases(rng: np.random.Generator, quick: bool) -> list[Case]:
    from planner.curves import clothoid, dubins, ph
    from planner.geometry import Pose
    from planner.safety import verify

    scale = 10 if quick else 1
    n_pairs = 100_000
    starts, ends = random_poses(rng, n_pairs), random_poses(rng, n_pairs)
    radius = 10.0
    pairs = [
        (Pose(*a), Pose(*b))
        for a, b in zip(random_poses(rng, 256), random_poses(rng, 256), strict=True)
    ]

    def cycle(fn: Callable[[Pose, Pose], object]) -> Callable[[], object]:
        """Call ``fn`` once per pose pair, so a timing averages over varied geometry."""

        def run() -> None:
            for a, b in pairs:
                fn(a, b)

        return run

    scenario, plan, ph_plan = verify_case(rng)
    return [
        Case(
            "dubins.lengths (100k pairs)",
            "pair",
            lambda: dubins.lengths(starts, ends, radius),
            n_pairs,
            0.3e-6,
            1,
            15 // scale + 2,
        ),
        Case(
            "dubins.shortest",
            "call",
            cycle(lambda a, b: dubins.shortest(a, b, radius)),
            len(pairs),
            15e-6,
            4 // scale + 1,
            7,
        ),
        Case(
            "clothoid.g1_hermite",
            "fit",
            cycle(clothoid.g1_hermite),
            len(pairs),
            30e-6,
            4 // scale + 1,
            7,
        ),
        Case(
            "ph.quintic_hermite",
            "call",
            cycle(ph.quintic_hermite),
            len(pairs),
            20e-6,
            4 // scale + 1,
            7,
        ),
        Case(
            "verify 5 UAVs x 4 legs x 20 obstacles",
            "verify",
            lambda: verify(scenario, plan),
            1,
            20e-3,
            3 // scale + 1,
            7,
        ),
        Case(
            "verify, the same with PH legs",
            "verify",
            lambda: verify(scenario, ph_plan),
            1,
            20e-3,
            3 // scale + 1,
            7,
        ),
        *conflict_cases(scenario, ph_plan, scale),
        # The cooperative heuristics' PH legs: the brief's floor is 1 ms per fit.  Sixteen
        # pose pairs keep the run short (a fit searches all four branches).
        Case(
            "ph.shortest_flyable (kappa_max 1/10)",
            "fit",
            lambda: [ph.shortest_flyable(a, b, 1.0 / radius) for a, b in pairs[:16]],
            16,
            1e-3,
            1,
            3,
        ),
        *cc_cases(pairs, scale),
    ]


def cc_cases(pairs: list, scale: int) -> list[Case]:
    """CC paths at the scenarios' scale (kappa_max 0.1, the default sharpness kappa_max^2):
    construction, the word table of one turn geometry, and poses at few points (the size of
    a Newton step's request) and many (sampling)."""
    from planner.curves import clothoid

    kappa, sigma = 0.1, 0.01
    geometry = clothoid.CCTurnGeometry.from_limits(kappa, sigma)
    legs = [clothoid.cc_path(a, b, kappa, sigma) for a, b in pairs]
    pieces = [e for p in legs for e in p.elements if isinstance(e, clothoid.Clothoid)]

    def each_pair(fn: Callable) -> Callable[[], object]:
        def run() -> None:
            for a, b in pairs:
                fn(a, b)

        return run

    def sample_each(paths: list, n: int) -> Callable[[], object]:
        grids = [np.linspace(0.0, p.length, n) if n > 1 else [0.5 * p.length] for p in paths]

        def run() -> None:
            for p, s in zip(paths, grids, strict=True):
                p.poses(s)

        return run

    def case(name: str, run: Callable, units: int, floor: float, number: int) -> Case:
        return Case(name, "call", run, units, floor, number, 7)

    # One detour or knob scan of the stretch heuristic (~30 offsets) as a single batch.
    batch = [np.array([p.to_array() for p in side]) for side in zip(*pairs[:30], strict=True)]

    return [
        case(
            "clothoid.cc_path",
            each_pair(lambda a, b: clothoid.cc_path(a, b, kappa, sigma)),
            len(pairs),
            50e-6,
            2 // scale + 1,
        ),
        case(
            "clothoid.cc_words (one geometry)",
            each_pair(lambda a, b: clothoid.cc_words(a, b, geometry)),
            len(pairs),
            50e-6,
            2 // scale + 1,
        ),
        case(
            "clothoid.cc_lengths_and_turning (30 pairs)",
            lambda: clothoid.cc_lengths_and_turning(*batch, geometry),
            1,
            0.3e-3,
            20 // scale + 1,
        ),
        case(
            "Clothoid.poses (1 point)", sample_each(pieces, 1), len(pieces), 15e-6, 2 // scale + 1
        ),
        case(
            "Clothoid.poses (10 points)",
            sample_each(pieces, 10),
            len(pieces),
            15e-6,
            2 // scale + 1,
        ),
        case("CCPath.poses (10 points)", sample_each(legs, 10), len(legs), 15e-6, 2 // scale + 1),
        case("CCPath.poses (1000 points)", sample_each(legs, 1000), len(legs), 200e-6, 1),
    ]


def conflict_cases(scenario: object, ph_plan: object, scale: int) -> list[Case]:
    """The heuristics' inner loop: obstacle conflicts of each UAV's four-leg PH or clothoid
    chain among the twenty circles, and the conflict intervals of a pair of PH chains."""
    from planner.heuristics.shortest import shortest_paths
    from planner.safety import conflict_intervals, obstacle_conflicts

    cc_plan = shortest_paths(scenario, "clothoid")
    uavs = scenario.uavs
    obstacles = list(scenario.obstacles)

    def conflicts(plan: object) -> Callable[[], object]:
        def run() -> None:
            for u in uavs:
                obstacle_conflicts(plan.paths[u.id], obstacles, u.safety_radius)

        return run

    a, b = uavs[0], uavs[1]

    def pair() -> object:
        pa, pb = ph_plan.paths[a.id], ph_plan.paths[b.id]
        return conflict_intervals(pa, a.speed, a.safety_radius, pb, b.speed, b.safety_radius)

    return [
        Case(
            "obstacle_conflicts, PH chain",
            "call",
            conflicts(ph_plan),
            len(uavs),
            0.5e-3,
            3 // scale + 1,
            7,
        ),
        Case(
            "obstacle_conflicts, clothoid chain",
            "call",
            conflicts(cc_plan),
            len(uavs),
            0.5e-3,
            3 // scale + 1,
            7,
        ),
        Case("conflict_intervals, two PH chains", "pair", pair, 1, 2e-3, 3 // scale + 1, 7),
    ]


def time_case(case: Case) -> Timing:
    case.run()  # warm caches and lazy imports outside the measurement
    totals = timeit.repeat(case.run, number=case.number, repeat=case.repeat)
    per_unit = [t / (case.number * case.per_run) for t in totals]
    return Timing(case, min(per_unit), statistics.median(per_unit))


def _us(seconds: float) -> str:
    if seconds >= 1e-3:
        return f"{seconds * 1e3:9.3f} ms"
    return f"{seconds * 1e6:9.3f} us"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats (a smoke run)")
    parser.add_argument(
        "--only", metavar="SUBSTRING", help="time only the cases whose name contains this"
    )
    args = parser.parse_args(argv)

    rng = np.random.default_rng(SEED)
    cases = build_cases(rng, args.quick)
    if args.only is not None:
        cases = [c for c in cases if args.only in c.name]
    timings = [time_case(c) for c in cases]
    header = f"{'case':40s} {'unit':7s} {'best':>12s} {'median':>12s} {'floor':>12s}  result"
    print(header)
    print("-" * len(header))
    for t in timings:
        c = t.case
        print(
            f"{c.name:40s} {c.unit:7s} {_us(t.best_s):>12s} {_us(t.median_s):>12s} "
            f"{_us(c.floor_s):>12s}  {'pass' if t.passed else 'FAIL'}"
        )
    failed = [t.case.name for t in timings if not t.passed]
    print(f"{len(timings) - len(failed)}/{len(timings)} within their floors")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
