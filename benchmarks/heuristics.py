"""The chapter's cooperative heuristic on the built-in planar scenarios, timed and judged.

Run ``python benchmarks/heuristics.py`` (``--quick`` for a smoke run).  For every built-in
planar scenario, every path family and both repairs (``curvature``, ``waypoint``) it prints

* the status the verifier gives the plan, the rounds used and the method's reason;
* the wall time of the method alone (best of N runs: the time the floors are about) and of
  ``planner.plan`` including verification (best of N); a case slower than
  :data:`BUDGET_S` per timing gets fewer runs (the ``runs`` column says how many);
* the floor and pass/fail: two-UAV scenarios within 10 ms per family, the five-UAV ellipse
  field within 50 ms per family;
* each UAV's length stage by stage (initial -> flyable -> safe -> equal length), and for
  ``two_uav_ph`` the chapter's reference sequence next to ours;
* two more rows: the five-UAV field with clothoids at the chapter's setting (sharpness
  bound :data:`CHAPTER_SHARPNESS_FACTOR` kappa_max^2, the ``setting`` column).

The best of N is the run least disturbed by the rest of the machine.  Exit status 1 when a
case misses its floor, 0 otherwise (feasibility is reported, not judged here: the tests
judge it).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

#: The built-in planar scenarios (the urban one is 3D and has its own method).
SCENARIOS = ("two_uav_polygons", "five_uav_ellipses", "two_uav_ph")
FAMILIES = ("dubins", "clothoid", "ph")
METHODS = ("curvature", "waypoint")

#: Floors on the method's own wall time, per scenario and family (issue 3).
FLOORS_S = {"two_uav_polygons": 10e-3, "two_uav_ph": 10e-3, "five_uav_ellipses": 50e-3}

#: The chapter's two-UAV PH sequence (UAV1/UAV2): initial -> curvature-feasible -> safe ->
#: equal lengths (Tsourdos, White & Shanmugavel 2011, ch. 4).
CHAPTER_PH_SEQUENCE = ((35.96, 35.92), (40.69, 37.13), (42.57, 41.12), (42.57, 42.57))
CHAPTER_PH_SCENARIO = "two_uav_ph"

#: The chapter's five-UAV clothoid case runs at a sharpness bound of this many kappa_max^2
#: (at the default kappa_max^2 no CC turn into UAV5's pose 1 clears obstacle 14; see
#: tests/test_chapter_scenarios.py): its rows are timed at that setting too.
CHAPTER_CLOTHOID_SCENARIO = "five_uav_ellipses"
CHAPTER_SHARPNESS_FACTOR = 2.0

#: Runs per timing: the best is reported.
RUNS = 15
QUICK_RUNS = 3
#: Seconds of repeats per timing before stopping early (a slow case is plainly slow).
BUDGET_S = 1.0
#: A first call longer than this is timed as it is: the lazy imports and setup of a first
#: call take about a second, so beyond this the case itself dominates.
SLOW_WARM_UP_S = 10.0


@dataclass(frozen=True)
class Result:
    """One scenario x family x method; ``error`` says what raised (then no plan, no times)."""

    scenario: str
    family: str
    method: str
    plan: Any
    method_best_s: float
    total_best_s: float
    floor_s: float
    runs: int
    error: str = ""
    setting: str = ""  # options other than the defaults, as printed

    @property
    def passed(self) -> bool:
        return not self.error and self.method_best_s <= self.floor_s


@dataclass(frozen=True)
class Timing:
    """The best of the timed runs, their number and what the last run returned.

    ``runs`` 0 means the warm-up alone was timed (see :func:`best_time`).
    """

    best_s: float
    runs: int
    value: Any


def clear_memos() -> int:
    """Empty every ``functools`` cache of the planner's modules (the memos of clothoid turn
    families, CC geometries, Bernstein bases, ...): a timed run then pays for them as the
    first plan with those limits does.  Returns how many caches were emptied."""
    count = 0
    for name, module in list(sys.modules.items()):
        if name == "planner" or name.startswith("planner."):
            for value in list(vars(module).values()):
                clear = getattr(value, "cache_clear", None)
                if callable(clear):
                    clear()
                    count += 1
    return count


def best_time(
    run: Callable[[], Any],
    runs: int,
    *,
    warm_up: bool = True,
    budget_s: float = BUDGET_S,
    before: Callable[[], Any] | None = None,
) -> Timing:
    """The shortest wall time of up to ``runs`` calls of ``run()``.

    With ``warm_up`` one call comes first, so that lazy imports and first-call setup stay
    outside the measurement.  Repeats stop early once ``budget_s`` has been spent (at least
    one timed run is made): a case far above its floor gains nothing from more.  A warm-up
    longer than :data:`SLOW_WARM_UP_S` is the measurement (``runs`` 0): first-call setup is
    negligible next to it.  ``before`` is called, untimed, before every timed run.
    """
    if warm_up:
        t0 = time.perf_counter()
        value = run()
        elapsed = time.perf_counter() - t0
        if elapsed > SLOW_WARM_UP_S:
            return Timing(elapsed, 0, value)
    best, spent, done, value = float("inf"), 0.0, 0, None
    while done < runs and (done == 0 or spent < budget_s):
        if before is not None:
            before()
        t0 = time.perf_counter()
        value = run()
        elapsed = time.perf_counter() - t0
        best, spent, done = min(best, elapsed), spent + elapsed, done + 1
    return Timing(best, done, value)


def run_case(
    scenario: Any,
    family: str,
    method: str,
    runs: int,
    options: dict[str, Any] | None = None,
    setting: str = "",
    cold: bool = False,
) -> Result:
    from planner.workbench.api import plan
    from planner.workbench.registry import DEFAULT_REGISTRY

    function = DEFAULT_REGISTRY.resolve(method, family).load()
    floor = FLOORS_S[scenario.name]
    opts = options or {}
    try:
        before = clear_memos if cold else None
        alone = best_time(lambda: function(scenario, family, **opts), runs, before=before)
        # The method is warm now: planner.plan needs no warm-up of its own.
        total = best_time(
            lambda: plan(scenario, family=family, method=method, **opts),
            runs,
            warm_up=False,
            before=before,
        )
    except Exception as exc:  # a bug in the method: report it and go on with the others
        error = f"{type(exc).__name__}: {' '.join(str(exc).split())}"
        nan = float("nan")
        return Result(scenario.name, family, method, None, nan, nan, floor, 0, error, setting)
    return Result(
        scenario.name,
        family,
        method,
        total.value,
        alone.best_s,
        total.best_s,
        floor,
        alone.runs,
        "",
        setting,
    )


def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:.2f}"


def _timing_table(results: list[Result]) -> str:
    from planner.workbench.cli import format_table

    rows = [
        (
            "scenario",
            "family",
            "method",
            "setting",
            "status",
            "feasible",
            "rounds",
            "added",
            "method [ms]",
            "runs",
            "floor [ms]",
            "result",
            "with verify [ms]",
        )
    ]
    for r in results:
        p = r.plan
        if r.error:
            rows.append(
                (
                    r.scenario,
                    r.family,
                    r.method,
                    r.setting or "default",
                    "error",
                    *("-",) * 5,
                    _ms(r.floor_s),
                    "FAIL",
                    "-",
                )
            )
            continue
        rows.append(
            (
                r.scenario,
                r.family,
                r.method,
                r.setting or "default",
                str(p.status),
                str(p.report.feasible),
                str(p.rounds),
                str(len(p.added_waypoints)),
                _ms(r.method_best_s),
                str(r.runs),
                _ms(r.floor_s),
                "pass" if r.passed else "FAIL",
                _ms(r.total_best_s),
            )
        )
    return format_table(rows)


def _stage_lines(r: Result) -> list[str]:
    from planner.workbench.cli import stage_sequence

    p = r.plan
    if r.error:
        return [f"{r.scenario} / {r.family} / {r.method}: raised {r.error}"]
    stages = " -> ".join(st.name for st in p.history)
    setting = f", {r.setting}" if r.setting else ""
    lines = [
        f"{r.scenario} / {r.family} / {r.method}{setting} ({stages}):",
        f"  ours:    {stage_sequence(p)}",
    ]
    if r.scenario == CHAPTER_PH_SCENARIO:
        chapter = " -> ".join("/".join(f"{x:.2f}" for x in stage) for stage in CHAPTER_PH_SEQUENCE)
        lines.append(f"  chapter: {chapter}")
    if p.reason and not p.report.feasible:
        lines.append(f"  reason:  {' '.join(p.reason.split())}")
    if not p.report.feasible and p.report.violations:
        from planner.workbench.cli import violation_line

        lines.append(f"  first violation: {violation_line(p.report.violations[0])}")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--quick", action="store_true", help=f"best of {QUICK_RUNS} runs instead of {RUNS}"
    )
    parser.add_argument(
        "--cold",
        action="store_true",
        help="empty the planner's memo caches before every timed run (as a first plan)",
    )
    args = parser.parse_args(argv)
    runs = QUICK_RUNS if args.quick else RUNS

    from planner.scenario import load_builtin

    results = []
    for name in SCENARIOS:
        scenario = load_builtin(name)
        for family in FAMILIES:
            for method in METHODS:
                results.append(run_case(scenario, family, method, runs, cold=args.cold))
    chapter = load_builtin(CHAPTER_CLOTHOID_SCENARIO)
    sigma = CHAPTER_SHARPNESS_FACTOR * chapter.defaults.kappa_max**2
    for method in METHODS:
        results.append(
            run_case(
                chapter,
                "clothoid",
                method,
                runs,
                {"sharpness_max": sigma},
                f"sharpness {CHAPTER_SHARPNESS_FACTOR:g} kappa^2",
                cold=args.cold,
            )
        )

    memos = "; memo caches emptied before each run" if args.cold else ""
    print(
        f"cooperative heuristic, best of {runs} runs{memos}: the method alone; planner.plan "
        "with verify"
    )
    print(_timing_table(results))
    print()
    print("lengths per stage (UAVs in scenario order, joined by /):")
    for r in results:
        for line in _stage_lines(r):
            print(line)
    failed = [r for r in results if not r.passed]
    feasible = sum(r.plan.report.feasible for r in results if not r.error)
    print()
    print(f"{len(results) - len(failed)}/{len(results)} within their floors")
    print(f"{feasible}/{len(results)} plans feasible by verify")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
