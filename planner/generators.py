"""Seeded obstacle generators and the built-in scenarios of ``planner/data/scenarios``.

Randomness comes only from the ``numpy.random.Generator`` passed in; the built-in
scenarios fix their seeds here (and say so in their descriptions), so
``python -m planner.generators`` rewrites the shipped JSON files byte for byte, and
``python -m planner.generators --check`` says whether they are up to date.

The four built-ins model the scenarios of Tsourdos, White & Shanmugavel (2011), ch. 4:

- ``two_uav_polygons``: two UAVs, base to target, among polygon no-fly regions (Dubins;
  repaired by curvature change and by an intermediate waypoint);
- ``five_uav_ellipses``: five UAVs through four poses each among random ellipses in a
  200 x 200 field, with a cluster of overlapping ellipses across one path (clothoid);
- ``two_uav_ph``: two UAVs in a 40 x 45 field whose initial PH quintics break the curvature
  bound, with an obstacle on each UAV's shortest flyable path (PH);
- ``urban_30_buildings``: 30 random square buildings in a 1000 x 1000 city, three UAVs with
  altitudes and a climb limit (3D).
"""

from __future__ import annotations

import argparse
import math
import pathlib
import sys
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from planner.geometry import Building, Circle, Ellipse, Polygon
from planner.scenario import UAV, Defaults, Scenario, Waypoint, load_scenario

#: Seed of the random ellipses of ``five_uav_ellipses``.
FIVE_UAV_ELLIPSES_SEED = 2011
#: Seed of the random city of ``urban_30_buildings``.
URBAN_30_BUILDINGS_SEED = 30

#: Rejection sampling gives up after this many draws per requested obstacle: with sensible
#: keep-clear zones a draw is accepted within a few tries, so reaching it means the request
#: cannot be met (zones covering the field), which is an error rather than a long loop.
MAX_DRAWS_PER_OBSTACLE = 10_000


def _keep_clear_points(keep_clear: ArrayLike | None) -> np.ndarray:
    if keep_clear is None:
        return np.empty((0, 2))
    pts = np.asarray(keep_clear, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or not np.all(np.isfinite(pts)):
        raise ValueError(f"keep_clear must be finite points of shape (N, 2), got {pts.shape}")
    return pts


def _check_range(name: str, lo_hi: Sequence[float], positive: bool = True) -> tuple[float, float]:
    lo, hi = (float(v) for v in lo_hi)
    bound = "0 < " if positive else ""
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi) or (positive and lo <= 0):
        raise ValueError(f"{name} must be a range (lo, hi) with {bound}lo <= hi, got {lo_hi!r}")
    return lo, hi


def _clear_of(points: np.ndarray, center: np.ndarray, radius: float) -> bool:
    """Whether every point lies outside the circle (strictly farther than ``radius``)."""
    if not len(points):
        return True
    return bool(np.all(np.hypot(points[:, 0] - center[0], points[:, 1] - center[1]) > radius))


def _draw(rng: np.random.Generator, n: int, make: Callable[[], Any | None], what: str) -> list:
    out: list = []
    draws = 0
    while len(out) < n:
        draws += 1
        if draws > MAX_DRAWS_PER_OBSTACLE * max(n, 1):
            raise ValueError(
                f"could not place {n} {what} after {draws - 1} draws (placed {len(out)}); "
                "the keep-clear zones or the size ranges leave too little room"
            )
        item = make()
        if item is not None:
            out.append(item)
    return out


def random_ellipse_field(
    rng: np.random.Generator,
    n: int,
    *,
    field_size: tuple[float, float] = (200.0, 200.0),
    semi_major: tuple[float, float] = (5.0, 14.0),
    aspect: tuple[float, float] = (0.35, 0.8),
    keep_clear: ArrayLike | None = None,
    clearance: float = 0.0,
    decimals: int = 2,
) -> tuple[Ellipse, ...]:
    """``n`` ellipses uniformly placed inside a field, clear of some points.

    Parameters
    ----------
    rng : numpy.random.Generator
        The only source of randomness.
    n : int
        Number of ellipses.
    field_size : (width, height)
        The field ``[0, width] x [0, height]``; every ellipse's safety circle lies inside.
    semi_major : (lo, hi)
        Uniform range of the semi-major axis ``a``.
    aspect : (lo, hi)
        Uniform range of ``b / a``.
    keep_clear : array (M, 2), optional
        Points (waypoints) that no ellipse's safety circle (radius ``a``) may come within
        ``clearance`` of.
    decimals : int
        Centres and axes are rounded to this many decimals and angles to one decimal of a
        degree, so that the scenario file reads well; the checks apply to the rounded
        values.

    Returns
    -------
    tuple of Ellipse
    """
    w, h = (float(v) for v in field_size)
    a_lo, a_hi = _check_range("semi_major", semi_major)
    r_lo, r_hi = _check_range("aspect", aspect)
    if r_hi > 1.0:
        raise ValueError(f"aspect b/a must not exceed 1, got {aspect!r}")
    if 2 * a_hi >= min(w, h):
        raise ValueError(f"semi_major {semi_major!r} does not fit the field {field_size!r}")
    pts = _keep_clear_points(keep_clear)

    def make() -> Ellipse | None:
        a = round(float(rng.uniform(a_lo, a_hi)), decimals)
        b = round(a * float(rng.uniform(r_lo, r_hi)), decimals)
        angle = round(float(rng.uniform(0.0, 180.0)), 1)
        c = np.round(rng.uniform([a, a], [w - a, h - a]), decimals)
        if b <= 0.0 or not _clear_of(pts, c, a + clearance):
            return None
        return Ellipse((float(c[0]), float(c[1])), (a, b), math.radians(angle))

    return tuple(_draw(rng, n, make, "ellipses"))


def ellipse_cluster(
    rng: np.random.Generator,
    center: Sequence[float],
    n: int,
    *,
    spread: float,
    semi_major: tuple[float, float] = (8.0, 12.0),
    aspect: tuple[float, float] = (0.5, 0.8),
    keep_clear: ArrayLike | None = None,
    clearance: float = 0.0,
    decimals: int = 2,
) -> tuple[Ellipse, ...]:
    """``n`` pairwise overlapping ellipses with centres within ``spread`` of ``center``.

    Two ellipses overlap for sure when their centres are closer than the sum of their
    semi-minor axes (each contains the disc of its semi-minor axis); draws that break this
    for any pair already placed are rejected, so the cluster is one connected obstacle whose
    safety circles the intermediate-waypoint heuristic must clear in several rounds.
    Other parameters as in :func:`random_ellipse_field`.
    """
    c0 = np.asarray(center, dtype=float)
    a_lo, a_hi = _check_range("semi_major", semi_major)
    r_lo, r_hi = _check_range("aspect", aspect)
    if not (math.isfinite(spread) and spread > 0):
        raise ValueError(f"spread must be finite and > 0, got {spread!r}")
    pts = _keep_clear_points(keep_clear)
    placed: list[tuple[np.ndarray, float]] = []

    def make() -> Ellipse | None:
        a = round(float(rng.uniform(a_lo, a_hi)), decimals)
        b = round(a * float(rng.uniform(r_lo, r_hi)), decimals)
        angle = round(float(rng.uniform(0.0, 180.0)), 1)
        rho, phi = spread * math.sqrt(float(rng.uniform())), float(rng.uniform(0.0, 2 * math.pi))
        c = np.round(c0 + rho * np.array([math.cos(phi), math.sin(phi)]), decimals)
        if not _clear_of(pts, c, a + clearance):
            return None
        if any(math.hypot(*(c - pc)) >= b + pb for pc, pb in placed):
            return None
        placed.append((c, b))
        return Ellipse((float(c[0]), float(c[1])), (a, b), math.radians(angle))

    return tuple(_draw(rng, n, make, "cluster ellipses"))


def random_city(
    rng: np.random.Generator,
    n: int = 30,
    *,
    size: tuple[float, float] = (1000.0, 1000.0),
    side: tuple[float, float] = (40.0, 120.0),
    height: tuple[float, float] = (20.0, 200.0),
    keep_clear: ArrayLike | None = None,
    clearance: float = 0.0,
    decimals: int = 1,
) -> tuple[Building, ...]:
    """``n`` square buildings of random size, height and rotation; they may overlap.

    Parameters
    ----------
    rng : numpy.random.Generator
    n : int
    size : (width, height)
        The city ``[0, width] x [0, height]``; every building's safety cylinder (radius the
        half diagonal) lies inside.
    side, height : (lo, hi)
        Uniform ranges of the square's side and the building's height.
    keep_clear : array (M, 2), optional
        Points (start and goal) that no building's safety circle may come within
        ``clearance`` of.
    decimals : int
        Rounding of centres, sides and heights (angles: one decimal of a degree).

    Returns
    -------
    tuple of Building
    """
    w, h = (float(v) for v in size)
    s_lo, s_hi = _check_range("side", side)
    h_lo, h_hi = _check_range("height", height)
    if s_hi * math.sqrt(2.0) >= min(w, h):
        raise ValueError(f"side {side!r} does not fit the city {size!r}")
    pts = _keep_clear_points(keep_clear)

    def make() -> Building | None:
        s = round(float(rng.uniform(s_lo, s_hi)), decimals)
        z = round(float(rng.uniform(h_lo, h_hi)), decimals)
        angle = round(float(rng.uniform(0.0, 90.0)), 1)
        r = s / math.sqrt(2.0)
        c = np.round(rng.uniform([r, r], [w - r, h - r]), decimals)
        if not _clear_of(pts, c, r + clearance):
            return None
        return Building((float(c[0]), float(c[1])), s, z, math.radians(angle))

    return tuple(_draw(rng, n, make, "buildings"))


# --------------------------------------------------------------------------------------
# The built-in scenarios
# --------------------------------------------------------------------------------------


def _wp(x: float, y: float, heading_deg: float | None, z: float | None = None) -> Waypoint:
    return Waypoint(x, y, None if heading_deg is None else math.radians(heading_deg), z)


def _uav(uav_id: str, poses: Sequence[Sequence[float]], defaults: Defaults, **kw: Any) -> UAV:
    limits = {
        "speed": defaults.speed,
        "kappa_max": defaults.kappa_max,
        "safety_radius": defaults.safety_radius,
    }
    limits.update(kw)
    return UAV(uav_id, tuple(_wp(*p) for p in poses), **limits)


def two_uav_polygons() -> Scenario:
    """Two UAVs, base to target, among four polygon no-fly regions in a 25 x 35 field.

    With ``kappa_max = 0.25`` (minimum radius 4) and safety radius 0.5:

    - UAV1's straight line crosses P3; its shortest Dubins path at the minimum radius
      clears every region, but a gentler path (radius 5 or more) cuts into P1 on the first
      turn: the safety-circle algorithm (increase the curvature) repairs it.
    - UAV2's straight line and its shortest Dubins path at every radius cross P2 on the
      straight: only an intermediate waypoint beside P2 repairs it.
    """
    defaults = Defaults(speed=1.0, kappa_max=0.25, safety_radius=0.5)
    polygons = (
        ((9.0, 5.0), (13.0, 4.5), (14.5, 8.0), (11.0, 10.5), (8.5, 8.5)),  # P1, pentagon
        ((17.0, 15.0), (21.0, 15.5), (21.5, 19.5), (18.0, 21.0)),  # P2
        ((2.0, 17.0), (6.0, 16.0), (6.5, 20.0), (3.0, 21.5)),  # P3
        ((19.0, 25.0), (23.0, 24.5), (22.0, 28.0)),  # P4, triangle
    )
    return Scenario(
        name="two_uav_polygons",
        description=(
            "Tsourdos et al. (2011) ch. 4, Dubins paths: two UAVs fly from base to target in "
            "a 25 x 35 field among polygon no-fly regions P1-P4. UAV1's straight line crosses "
            "P3 and gentle turns (radius >= 5) cut P1: repaired by increasing the curvature "
            "toward kappa_max. UAV2's path crosses P2 on its straight at every radius: "
            "repaired by an intermediate waypoint."
        ),
        defaults=defaults,
        uavs=(
            _uav("UAV1", ((3.0, 2.0, 0.0), (10.0, 32.0, 90.0)), defaults),
            _uav("UAV2", ((20.0, 3.0, 90.0), (15.0, 32.0, 90.0)), defaults),
        ),
        obstacles=tuple(Polygon(p) for p in polygons),
    )


#: Poses (x, y, heading_deg) of the five UAVs of ``five_uav_ellipses``: one lane each, start
#: at the bottom, two intermediate poses, finish at the top.
FIVE_UAV_POSES: tuple[tuple[tuple[float, float, float], ...], ...] = (
    ((20.0, 10.0, 90.0), (35.0, 70.0, 75.0), (25.0, 130.0, 100.0), (30.0, 190.0, 90.0)),
    ((60.0, 10.0, 90.0), (55.0, 70.0, 100.0), (70.0, 130.0, 80.0), (60.0, 190.0, 90.0)),
    ((100.0, 10.0, 90.0), (110.0, 70.0, 80.0), (95.0, 130.0, 100.0), (100.0, 190.0, 90.0)),
    ((140.0, 10.0, 90.0), (130.0, 70.0, 100.0), (145.0, 130.0, 80.0), (140.0, 190.0, 90.0)),
    ((180.0, 10.0, 90.0), (170.0, 70.0, 95.0), (180.0, 130.0, 85.0), (175.0, 190.0, 90.0)),
)


def five_uav_ellipses(seed: int = FIVE_UAV_ELLIPSES_SEED) -> Scenario:
    """Five UAVs through four poses each among random ellipses in a 200 x 200 field.

    A cluster of three pairwise overlapping ellipses sits across UAV3's middle leg; twelve
    more are spread over the field.  No ellipse's safety circle comes within
    ``safety_radius + 1 / kappa_max`` of a waypoint, so every pose can be reached and left.
    """
    defaults = Defaults(speed=1.0, kappa_max=0.1, safety_radius=2.0)
    rng = np.random.default_rng(seed)
    waypoints = np.array([p[:2] for poses in FIVE_UAV_POSES for p in poses])
    clearance = defaults.safety_radius + 1.0 / defaults.kappa_max
    cluster = ellipse_cluster(
        rng, (103.0, 100.0), 3, spread=10.0, keep_clear=waypoints, clearance=clearance
    )
    field = random_ellipse_field(rng, 12, keep_clear=waypoints, clearance=clearance)
    return Scenario(
        name="five_uav_ellipses",
        description=(
            "Tsourdos et al. (2011) ch. 4, clothoid paths: five UAVs, four poses each (start, "
            "two intermediate, finish), among random ellipses in a 200 x 200 field, with a "
            "cluster of three overlapping ellipses across UAV3's middle leg. Ellipses by "
            f"planner.generators.five_uav_ellipses(seed={seed})."
        ),
        defaults=defaults,
        uavs=tuple(_uav(f"UAV{k + 1}", poses, defaults) for k, poses in enumerate(FIVE_UAV_POSES)),
        obstacles=cluster + field,
    )


def two_uav_ph() -> Scenario:
    """Two UAVs in a 40 x 45 field whose initial PH quintics are neither flyable nor safe.

    With default speeds (``|d0| = |d1| =`` chord) the PH quintics have lengths about 35.96
    and 35.92 (the chapter's initial lengths) and exceed ``kappa_max = 0.08`` (by about 48%
    and 19%).  UAV1 leaves northward and arrives heading east, UAV2 leaves north-east and
    turns back west; obstacle O1 lies on UAV1's shortest flyable path and O2 on UAV2's, so
    both need the safety step, and the equal-length step then stretches UAV2, as in the
    chapter's sequence.  The two paths converge without crossing.
    """
    defaults = Defaults(speed=1.0, kappa_max=0.08, safety_radius=1.0)
    return Scenario(
        name="two_uav_ph",
        description=(
            "Tsourdos et al. (2011) ch. 4, PH paths: two UAVs in a 40 x 45 field. The initial "
            "PH quintics (default speeds) have lengths about 35.96 and 35.92 and exceed "
            "kappa_max; O1 lies on UAV1's shortest flyable path and O2 on UAV2's; the chapter "
            "goes initial -> curvature-feasible -> safe -> equal lengths."
        ),
        defaults=defaults,
        uavs=(
            _uav("UAV1", ((6.0, 5.0, 90.0), (18.59, 35.0, 0.0)), defaults),
            _uav("UAV2", ((34.0, 5.0, 45.0), (27.08, 35.0, 165.0)), defaults),
        ),
        obstacles=(Circle((7.35, 19.8), 2.5), Circle((35.18, 24.53), 2.0)),
    )


#: Start and goal (x, y, z, heading_deg) of the UAVs of ``urban_30_buildings``.
URBAN_POSES: tuple[tuple[tuple[float, float, float, float], ...], ...] = (
    ((50.0, 50.0, 30.0, 45.0), (950.0, 950.0, 120.0, 45.0)),
    ((950.0, 60.0, 40.0, 135.0), (60.0, 940.0, 100.0, 135.0)),
    ((500.0, 20.0, 50.0, 90.0), (480.0, 980.0, 150.0, 90.0)),
)


def urban_30_buildings(seed: int = URBAN_30_BUILDINGS_SEED) -> Scenario:
    """A random city of 30 square buildings in 1000 x 1000 and three 3D UAVs.

    Buildings have sides in [40, 120], heights in [20, 200] and any rotation, and may
    overlap; none comes within ``safety_radius + 1 / kappa_max`` of a start or goal.
    """
    defaults = Defaults(speed=20.0, kappa_max=0.02, safety_radius=10.0)
    rng = np.random.default_rng(seed)
    ends = np.array([p[:2] for poses in URBAN_POSES for p in poses])
    clearance = defaults.safety_radius + 1.0 / defaults.kappa_max
    buildings = random_city(rng, 30, keep_clear=ends, clearance=clearance)
    uavs = tuple(
        UAV(
            f"UAV{k + 1}",
            tuple(_wp(x, y, hd, z) for x, y, z, hd in poses),
            speed=defaults.speed,
            kappa_max=defaults.kappa_max,
            safety_radius=defaults.safety_radius,
            climb_max=math.radians(10.0),
        )
        for k, poses in enumerate(URBAN_POSES)
    )
    return Scenario(
        name="urban_30_buildings",
        description=(
            "Tsourdos et al. (2011) ch. 4, 3D urban flight: 30 square buildings of random "
            "size, height and rotation (possibly overlapping) in a 1000 x 1000 city, each "
            "enclosed by a cylinder of its half diagonal; three UAVs cross the city climbing "
            "at most 10 degrees. Buildings by "
            f"planner.generators.urban_30_buildings(seed={seed})."
        ),
        defaults=defaults,
        uavs=uavs,
        obstacles=buildings,
    )


#: Built-in scenario name -> the function that builds it (with its stored seed).
BUILTIN_BUILDERS: dict[str, Callable[[], Scenario]] = {
    "two_uav_polygons": two_uav_polygons,
    "five_uav_ellipses": five_uav_ellipses,
    "two_uav_ph": two_uav_ph,
    "urban_30_buildings": urban_30_buildings,
}


def builtin_scenario_dicts() -> dict[str, dict[str, Any]]:
    """Every built-in scenario's JSON object, regenerated from its stored seed."""
    return {name: build().to_dict() for name, build in BUILTIN_BUILDERS.items()}


def builtin_scenario_texts() -> dict[str, str]:
    """The exact text of every built-in scenario file (validated through the loader)."""
    return {
        f"{name}.json": load_scenario(d).to_json(indent=2) + "\n"
        for name, d in builtin_scenario_dicts().items()
    }


def default_directory() -> pathlib.Path:
    """``planner/data/scenarios`` of this source tree."""
    return pathlib.Path(__file__).resolve().parent / "data" / "scenarios"


def write_builtin_scenarios(directory: pathlib.Path | None = None) -> list[pathlib.Path]:
    """Write the built-in scenario files; returns their paths."""
    out_dir = default_directory() if directory is None else pathlib.Path(directory)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in builtin_scenario_texts().items():
        p = out_dir / name
        p.write_text(text, encoding="utf-8")
        written.append(p)
    return written


def stale_builtin_files(directory: pathlib.Path | None = None) -> list[str]:
    """Names of built-in files that are missing or differ from their regeneration."""
    out_dir = default_directory() if directory is None else pathlib.Path(directory)
    stale = []
    for name, text in builtin_scenario_texts().items():
        p = out_dir / name
        if not p.is_file() or p.read_text(encoding="utf-8") != text:
            stale.append(name)
    return stale


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m planner.generators",
        description="Regenerate the built-in scenario files from their stored seeds.",
    )
    parser.add_argument("--dir", type=pathlib.Path, default=None, help="output directory")
    parser.add_argument(
        "--check", action="store_true", help="only report files that differ (exit 1 if any)"
    )
    args = parser.parse_args(argv)
    if args.check:
        stale = stale_builtin_files(args.dir)
        for name in stale:
            print(f"stale: {name}", file=sys.stderr)
        return 1 if stale else 0
    for p in write_builtin_scenarios(args.dir):
        print(p)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
