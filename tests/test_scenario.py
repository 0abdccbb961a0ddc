"""Scenario JSON: every validation rule names its JSON path; round trips; built-ins."""

from __future__ import annotations

import copy
import itertools
import json
import math
import pickle
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner import generators
from planner.geometry import Building, Circle, Ellipse, Polygon, Pose
from planner.scenario import (
    UAV,
    Arrival,
    Defaults,
    Scenario,
    ScenarioError,
    UnknownUAVError,
    Waypoint,
    builtin_scenario_names,
    load_builtin,
    load_scenario,
)

BUILTINS = ["five_uav_ellipses", "two_uav_ph", "two_uav_polygons", "urban_30_buildings"]

#: Brute-force clearances sample a path this densely (points per unit length); the
#: clearances asserted below are at least 0.3, far above the ~1e-3 sampling error.
SAMPLES_PER_UNIT = 50


def base() -> dict[str, Any]:
    """A valid scenario using every feature of the format (a fresh copy each call)."""
    return {
        "version": 1,
        "name": "base",
        "description": "test scenario",
        "defaults": {"speed": 1.0, "kappa_max": 0.2, "safety_radius": 1.0},
        "arrival": "simultaneous",
        "uavs": [
            {
                "id": "UAV1",
                "waypoints": [
                    {"x": 5, "y": 5, "heading_deg": 90},
                    {"x": 8, "y": 20},
                    {"x": 10, "y": 40, "heading_deg": 90},
                ],
            },
            {
                "id": "UAV2",
                "speed": 2.0,
                "kappa_max": 0.5,
                "safety_radius": 0.5,
                "waypoints": [
                    {"x": 20, "y": 5, "heading_deg": 30},
                    {"x": 25, "y": 40, "heading_deg": -45},
                ],
            },
        ],
        "obstacles": [
            {"type": "circle", "center": [15, 20], "radius": 3},
            {"type": "ellipse", "center": [60, 80], "semi_axes": [12, 5], "angle_deg": 30},
            {"type": "polygon", "vertices": [[0, 0], [4, 0], [4, 3], [0, 3]]},
            {"type": "building", "center": [500, 500], "side": 40, "height": 80, "angle_deg": 10},
        ],
        "unmapped_obstacles": [{"type": "circle", "center": [30, 30], "radius": 2}],
        "sensor_range": 10.0,
    }


def base_3d() -> dict[str, Any]:
    d = base()
    for u in d["uavs"]:
        u["climb_max_deg"] = 10
        for k, w in enumerate(u["waypoints"]):
            w["z"] = 30.0 + 10 * k
    return d


def setter(*path_and_value: Any) -> Callable[[dict], None]:
    """Mutation setting ``d[p0][p1]...[pn] = value``."""
    *path, value = path_and_value

    def mutate(d: dict) -> None:
        target = d
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value

    return mutate


def deleter(*path: Any) -> Callable[[dict], None]:
    def mutate(d: dict) -> None:
        target = d
        for key in path[:-1]:
            target = target[key]
        del target[path[-1]]

    return mutate


def both(*mutations: Callable[[dict], None]) -> Callable[[dict], None]:
    def mutate(d: dict) -> None:
        for m in mutations:
            m(d)

    return mutate


def drop_defaults_speed(d: dict) -> None:
    del d["defaults"]["speed"]


def z_on_first_waypoint(d: dict) -> None:
    d["uavs"][0]["waypoints"][0]["z"] = 10.0


def two_d_second_uav(d: dict) -> None:
    for w in d["uavs"][1]["waypoints"]:
        del w["z"]
    del d["uavs"][1]["climb_max_deg"]


V = ("obstacles", 2, "vertices")

#: (id, mutation of base(), expected JSON path, a word the message must contain)
# fmt: off
CASES: list[tuple[str, Callable[[dict], None], str, str]] = [
    ("version missing", deleter("version"), "version", "missing"),
    ("version 2", setter("version", 2), "version", "version 1"),
    ("version string", setter("version", "1"), "version", "version 1"),
    ("version bool", setter("version", True), "version", "version 1"),
    ("unknown root key", setter("colour", "red"), "colour", "allowed keys"),
    ("name missing", deleter("name"), "name", "missing"),
    ("name number", setter("name", 3), "name", "string"),
    ("name empty", setter("name", " "), "name", "non-empty"),
    ("description number", setter("description", 3), "description", "string"),
    ("uavs missing", deleter("uavs"), "uavs", "missing"),
    ("uavs object", setter("uavs", {}), "uavs", "array"),
    ("uavs empty", setter("uavs", []), "uavs", "at least one"),
    ("uav not object", setter("uavs", 0, 7), "uavs[0]", "object"),
    ("uav unknown key", setter("uavs", 0, "color", "red"), "uavs[0].color", "allowed keys"),
    ("uav id missing", deleter("uavs", 1, "id"), "uavs[1].id", "missing"),
    ("uav id number", setter("uavs", 1, "id", 2), "uavs[1].id", "string"),
    ("duplicate uav id", setter("uavs", 1, "id", "UAV1"), "uavs[1].id", "unique"),
    ("one waypoint", setter("uavs", 1, "waypoints", [{"x": 0, "y": 0}]), "uavs[1].waypoints",
     "at least 2"),
    ("waypoints not array", setter("uavs", 1, "waypoints", 3), "uavs[1].waypoints", "array"),
    ("waypoint x missing", deleter("uavs", 0, "waypoints", 1, "x"), "uavs[0].waypoints[1].x",
     "missing"),
    ("waypoint x bool", setter("uavs", 0, "waypoints", 1, "x", True),
     "uavs[0].waypoints[1].x", "number"),
    ("waypoint x string", setter("uavs", 0, "waypoints", 1, "x", "3"),
     "uavs[0].waypoints[1].x", "number"),
    ("waypoint x nan", setter("uavs", 0, "waypoints", 1, "x", math.nan),
     "uavs[0].waypoints[1].x", "finite"),
    ("waypoint y inf", setter("uavs", 0, "waypoints", 1, "y", math.inf),
     "uavs[0].waypoints[1].y", "finite"),
    ("heading string", setter("uavs", 1, "waypoints", 0, "heading_deg", "north"),
     "uavs[1].waypoints[0].heading_deg", "number"),
    ("heading -inf", setter("uavs", 1, "waypoints", 0, "heading_deg", -math.inf),
     "uavs[1].waypoints[0].heading_deg", "finite"),
    ("heading without unit", setter("uavs", 1, "waypoints", 0, "heading", 1.0),
     "uavs[1].waypoints[0].heading", "heading_deg"),
    ("repeated waypoint", setter("uavs", 1, "waypoints", 1, {"x": 20, "y": 5}),
     "uavs[1].waypoints[1]", "different"),
    ("z on some waypoints", z_on_first_waypoint, "uavs[0].waypoints[1].z", "all waypoints"),
    ("speed zero", setter("uavs", 1, "speed", 0), "uavs[1].speed", "> 0"),
    ("speed negative", setter("uavs", 1, "speed", -2.0), "uavs[1].speed", "> 0"),
    ("speed bool", setter("uavs", 1, "speed", True), "uavs[1].speed", "number"),
    ("kappa_max zero", setter("uavs", 1, "kappa_max", 0.0), "uavs[1].kappa_max", "> 0"),
    ("safety radius negative", setter("uavs", 1, "safety_radius", -1),
     "uavs[1].safety_radius", "> 0"),
    ("no speed and no default", drop_defaults_speed, "uavs[0].speed", "defaults.speed"),
    ("climb without z", setter("uavs", 0, "climb_max_deg", 10), "uavs[0].climb_max_deg", "z"),
    ("defaults not object", setter("defaults", [1]), "defaults", "object"),
    ("defaults unknown key", setter("defaults", "sped", 1), "defaults.sped", "allowed keys"),
    ("defaults kappa zero", setter("defaults", "kappa_max", 0), "defaults.kappa_max", "> 0"),
    ("arrival unknown", setter("arrival", "together"), "arrival", "simultaneous, time, free"),
    ("arrival number", setter("arrival", 1), "arrival", "simultaneous"),
    ("obstacles not array", setter("obstacles", {}), "obstacles", "array"),
    ("obstacle not object", setter("obstacles", 0, 3), "obstacles[0]", "object"),
    ("obstacle type missing", deleter("obstacles", 0, "type"), "obstacles[0].type", "missing"),
    ("obstacle type unknown", setter("obstacles", 0, "type", "square"), "obstacles[0].type",
     "circle, ellipse, polygon, building"),
    ("circle radius zero", setter("obstacles", 0, "radius", 0), "obstacles[0].radius", "> 0"),
    ("circle radius negative", setter("obstacles", 0, "radius", -3), "obstacles[0].radius",
     "> 0"),
    ("circle radius bool", setter("obstacles", 0, "radius", True), "obstacles[0].radius",
     "number"),
    ("circle radius missing", deleter("obstacles", 0, "radius"), "obstacles[0].radius",
     "missing"),
    ("circle extra key", setter("obstacles", 0, "angle_deg", 0), "obstacles[0].angle_deg",
     "allowed keys"),
    ("center of one", setter("obstacles", 0, "center", [1]), "obstacles[0].center", "[x, y]"),
    ("center string entry", setter("obstacles", 0, "center", [1, "a"]),
     "obstacles[0].center[1]", "number"),
    ("semi-axis zero", setter("obstacles", 1, "semi_axes", [12, 0]),
     "obstacles[1].semi_axes[1]", "> 0"),
    ("semi-axes of one", setter("obstacles", 1, "semi_axes", [12]), "obstacles[1].semi_axes",
     "[a, b]"),
    ("ellipse angle nan", setter("obstacles", 1, "angle_deg", math.nan),
     "obstacles[1].angle_deg", "finite"),
    ("polygon two vertices", setter(*V, [[0, 0], [1, 1]]), "obstacles[2].vertices",
     "at least 3"),
    ("polygon repeated vertex", setter(*V, [[0, 0], [4, 0], [4, 0], [0, 3]]),
     "obstacles[2].vertices[2]", "different from vertex 1"),
    ("polygon closed explicitly", setter(*V, [[0, 0], [4, 0], [4, 3], [0, 0]]),
     "obstacles[2].vertices[3]", "first vertex"),
    ("polygon collinear", setter(*V, [[0, 0], [1, 1], [3, 3], [2, 2]]),
     "obstacles[2].vertices", "non-zero area"),
    ("polygon bowtie", setter(*V, [[0, 0], [4, 4], [4, 0], [0, 4]]), "obstacles[2].vertices",
     "simple polygon"),
    ("polygon spike", setter(*V, [[0, 0], [4, 0], [4, 3], [4, 1]]), "obstacles[2].vertices[2]",
     "doubling back"),
    ("polygon vertex string", setter(*V, [[0, 0], [4, 0], [4, "3"]]),
     "obstacles[2].vertices[2][1]", "number"),
    ("building side zero", setter("obstacles", 3, "side", 0), "obstacles[3].side", "> 0"),
    ("building height negative", setter("obstacles", 3, "height", -1), "obstacles[3].height",
     "> 0"),
    ("unmapped radius zero", setter("unmapped_obstacles", 0, "radius", 0),
     "unmapped_obstacles[0].radius", "> 0"),
    ("unmapped without sensor", deleter("sensor_range"), "sensor_range", "sensor range"),
    ("sensor range zero", setter("sensor_range", 0), "sensor_range", "> 0"),
]
# fmt: on


@pytest.mark.parametrize(
    ("mutation", "json_path", "word"),
    [c[1:] for c in CASES],
    ids=[c[0] for c in CASES],
)
def test_invalid_field_names_its_json_path(mutation, json_path, word):
    d = base()
    mutation(d)
    with pytest.raises(ScenarioError) as info:
        load_scenario(d)
    err = info.value
    assert err.json_path == json_path
    assert err.source is None
    assert word in err.message
    assert str(err) == f"{json_path}: {err.message}"
    assert "\n" not in str(err)


# fmt: off
CASES_3D: list[tuple[str, Callable[[dict], None], str, str]] = [
    ("climb missing", deleter("uavs", 0, "climb_max_deg"), "uavs[0].climb_max_deg", "climb"),
    ("climb too steep", setter("uavs", 0, "climb_max_deg", 90), "uavs[0].climb_max_deg",
     "(0, 90)"),
    ("climb zero", setter("uavs", 0, "climb_max_deg", 0), "uavs[0].climb_max_deg", "(0, 90)"),
    ("z missing on one", deleter("uavs", 0, "waypoints", 2, "z"), "uavs[0].waypoints[2].z",
     "all waypoints"),
    ("z string", setter("uavs", 0, "waypoints", 2, "z", "high"), "uavs[0].waypoints[2].z",
     "number"),
    ("mixed 2D and 3D UAVs", two_d_second_uav, "uavs[1].waypoints[0].z", "all UAVs"),
    ("repeated 3D waypoint", setter("uavs", 1, "waypoints", 1, {"x": 20, "y": 5, "z": 30.0,
                                                                "heading_deg": 0}),
     "uavs[1].waypoints[1]", "different"),
]
# fmt: on


@pytest.mark.parametrize(
    ("mutation", "json_path", "word"),
    [c[1:] for c in CASES_3D],
    ids=[c[0] for c in CASES_3D],
)
def test_invalid_3d_field_names_its_json_path(mutation, json_path, word):
    d = base_3d()
    load_scenario(copy.deepcopy(d))  # the unmutated 3D scenario is valid
    mutation(d)
    with pytest.raises(ScenarioError) as info:
        load_scenario(d)
    assert info.value.json_path == json_path
    assert word in info.value.message


def test_same_position_at_another_altitude_is_not_a_repeat():
    d = base_3d()
    w = d["uavs"][1]["waypoints"]
    w[1] = {"x": w[0]["x"], "y": w[0]["y"], "z": w[0]["z"] + 50.0, "heading_deg": 0}
    assert load_scenario(d).uavs[1].waypoints[1].z == w[0]["z"] + 50.0


def test_unknown_key_message_lists_allowed_keys():
    d = base()
    d["uavs"][0]["waypoints"][0]["heading"] = 90
    with pytest.raises(ScenarioError) as info:
        load_scenario(d)
    for key in ("x", "y", "heading_deg", "z"):
        assert key in info.value.message


def test_geometry_errors_become_scenario_errors(monkeypatch):
    import planner.scenario as scenario_module

    class Picky(Circle):
        def __post_init__(self) -> None:
            raise ValueError("Circle.radius must be prime")

    monkeypatch.setitem(scenario_module.OBSTACLE_TYPES, "circle", Picky)
    with pytest.raises(ScenarioError) as info:
        load_scenario(base())
    assert info.value.json_path == "obstacles[0]"
    assert "invalid circle: Circle.radius must be prime" in info.value.message


def test_a_scenario_loads_as_itself():
    s = load_scenario(base())
    assert load_scenario(s) is s


def test_root_must_be_an_object():
    with pytest.raises(ScenarioError) as info:
        load_scenario([1, 2])  # type: ignore[arg-type]
    assert info.value.json_path == "$"


# --------------------------------------------------------------------------------------
# Files
# --------------------------------------------------------------------------------------


def test_file_errors_name_the_file(tmp_path):
    missing = tmp_path / "nope.json"
    with pytest.raises(ScenarioError) as info:
        load_scenario(str(missing))
    assert info.value.source == str(missing) and info.value.json_path == "$"
    assert str(info.value).startswith(f"{missing}: $: ")
    assert "no such file" in str(info.value)

    with pytest.raises(ScenarioError) as info:
        load_scenario(tmp_path)
    assert "directory" in info.value.message

    bad = tmp_path / "bad.json"
    bad.write_text('{\n  "version": 1,\n  "name": "x"\n  "uavs": []\n}\n')
    with pytest.raises(ScenarioError) as info:
        load_scenario(bad)
    assert info.value.source == str(bad)
    assert "line 4, column 3" in info.value.message


def test_file_field_error_carries_source(tmp_path):
    d = base()
    d["uavs"][1]["speed"] = -1
    p = tmp_path / "s.json"
    p.write_text(json.dumps(d))
    for source in (p, str(p)):
        with pytest.raises(ScenarioError) as info:
            load_scenario(source)
        assert str(info.value).startswith(f"{p}: uavs[1].speed: ")


def test_nan_literal_in_file_is_a_field_error(tmp_path):
    p = tmp_path / "nan.json"
    p.write_text(json.dumps(base()).replace('"radius": 3', '"radius": NaN'))
    with pytest.raises(ScenarioError) as info:
        load_scenario(p)
    assert info.value.json_path == "obstacles[0].radius"


def test_duplicate_key_in_file_is_an_error(tmp_path):
    p = tmp_path / "dup.json"
    text = json.dumps(base()).replace('"speed": 2.0,', '"speed": 2.0, "speed": 3.0,')
    p.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(p)
    assert info.value.json_path == "uavs[1].speed"
    assert "more than once" in info.value.message


def test_source_of_wrong_type():
    with pytest.raises(ScenarioError) as info:
        load_scenario(42)  # type: ignore[arg-type]
    assert "dict or a JSON file path" in info.value.message


def test_scenario_error_pickles():
    err = ScenarioError("uavs[0].speed", "expected a number > 0, found -1", "f.json")
    back = pickle.loads(pickle.dumps(err))
    assert (back.json_path, back.message, back.source) == (err.json_path, err.message, "f.json")
    assert str(back) == "f.json: uavs[0].speed: expected a number > 0, found -1"
    assert isinstance(back, ValueError)


# --------------------------------------------------------------------------------------
# Values and round trips
# --------------------------------------------------------------------------------------


def test_values_units_and_defaults():
    s = load_scenario(base())
    u1, u2 = s.uavs
    assert s.uav_ids == ("UAV1", "UAV2")
    assert (u1.speed, u1.kappa_max, u1.safety_radius) == (1.0, 0.2, 1.0)  # from defaults
    assert (u2.speed, u2.kappa_max, u2.safety_radius) == (2.0, 0.5, 0.5)  # overrides
    assert u1.min_radius == pytest.approx(5.0)
    assert u1.waypoints[0].heading == math.pi / 2
    assert u2.waypoints[1].heading == pytest.approx(-math.pi / 4, abs=1e-15)
    assert u1.waypoints[1].heading is None and not u1.waypoints[1].has_heading
    with pytest.raises(ValueError, match="free heading"):
        _ = u1.waypoints[1].pose
    assert u1.waypoints[0].pose == Pose(5.0, 5.0, math.pi / 2)
    assert isinstance(u1.waypoints[0].x, float)
    assert s.arrival is Arrival.SIMULTANEOUS and s.arrival == "simultaneous"
    assert s.min_safety_radius == 0.5
    assert s.sensor_range == 10.0 and not s.is_3d
    c, e, p, b = s.obstacles
    assert c == Circle((15.0, 20.0), 3.0)
    assert e == Ellipse((60.0, 80.0), (12.0, 5.0), math.radians(30))
    assert p == Polygon(((0.0, 0.0), (4.0, 0.0), (4.0, 3.0), (0.0, 3.0)))
    assert b == Building((500.0, 500.0), 40.0, 80.0, math.radians(10))
    assert s.unmapped_obstacles == (Circle((30.0, 30.0), 2.0),)


def test_3d_values():
    s = load_scenario(base_3d())
    assert s.is_3d
    u = s.uav("UAV1")
    assert u.climb_max == math.radians(10)
    assert [w.z for w in u.waypoints] == [30.0, 40.0, 50.0]
    p = s.uav("UAV2").waypoints[0].pose3
    assert (p.z, p.heading, p.gamma) == (30.0, math.radians(30), 0.0)


def test_optional_fields_absent_or_null():
    d = {
        "version": 1,
        "name": "minimal",
        "uavs": [
            {
                "id": "A",
                "speed": 1,
                "kappa_max": 1,
                "safety_radius": 1,
                "waypoints": [{"x": 0, "y": 0, "heading_deg": None}, {"x": 1, "y": 0}],
            }
        ],
        "sensor_range": None,
    }
    s = load_scenario(d)
    assert s.obstacles == () and s.unmapped_obstacles == () and s.sensor_range is None
    assert s.defaults == Defaults() and s.arrival is Arrival.SIMULTANEOUS
    assert s.uavs[0].waypoints[0].heading is None
    assert load_scenario(s.to_dict()) == s


def test_unknown_uav_lists_ids():
    s = load_scenario(base())
    with pytest.raises(KeyError) as info:
        s.uav("UAV9")
    assert isinstance(info.value, UnknownUAVError)
    assert "UAV9" in str(info.value) and "UAV1, UAV2" in str(info.value)


@pytest.mark.parametrize("make", [base, base_3d])
def test_round_trip(make):
    s = load_scenario(make())
    d = s.to_dict()
    assert load_scenario(d) == s
    text = s.to_json()
    assert load_scenario(json.loads(text)) == s
    assert load_scenario(json.loads(text)).to_json() == text
    assert json.loads(s.to_json(indent=None)) == json.loads(text)
    # Limits equal to the defaults are left to the defaults block.
    assert "speed" not in d["uavs"][0] and d["uavs"][1]["speed"] == 2.0


def test_round_trip_through_file(tmp_path):
    s = load_scenario(base())
    p = tmp_path / "s.json"
    p.write_text(s.to_json())
    assert load_scenario(p) == s


@settings(max_examples=60, deadline=None)
@given(
    st.floats(min_value=-720, max_value=720, allow_nan=False),
    st.floats(min_value=-180, max_value=180, allow_nan=False),
)
def test_angles_in_degrees_read_back_exactly(heading_deg, angle_deg):
    d = base()
    d["uavs"][1]["waypoints"][0]["heading_deg"] = heading_deg
    d["obstacles"][1]["angle_deg"] = angle_deg
    s = load_scenario(d)
    assert s.uavs[1].waypoints[0].heading == math.radians(heading_deg)
    assert s.obstacles[1].angle == math.radians(angle_deg)
    assert load_scenario(s.to_dict()) == s


def test_python_built_values_are_validated():
    wps = (Waypoint(0, 0, 0.0), Waypoint(1, 0, 0.0))
    with pytest.raises(ScenarioError) as info:
        UAV("A", wps, speed=-1, kappa_max=1, safety_radius=1)
    assert info.value.json_path == "speed"
    with pytest.raises(ScenarioError) as info:
        UAV("A", wps[:1], speed=1, kappa_max=1, safety_radius=1)
    assert info.value.json_path == "waypoints"
    u = UAV("A", list(wps), speed=1, kappa_max=1, safety_radius=1)
    assert isinstance(u.waypoints, tuple)
    with pytest.raises(ScenarioError) as info:
        Scenario("s", (u, u))
    assert info.value.json_path == "uavs[1].id"
    with pytest.raises(ScenarioError) as info:
        Scenario("s", (u,), arrival="later")
    assert info.value.json_path == "arrival"
    with pytest.raises(ScenarioError) as info:
        Scenario("s", (u,), obstacles=("wall",))
    assert info.value.json_path == "obstacles[0]"
    with pytest.raises(ScenarioError):
        Waypoint(True, 0)


def test_derived_scenarios():
    s = load_scenario(base())
    assert s.with_name("other").name == "other"
    u = s.uav("UAV2")
    faster = UAV(u.id, u.waypoints, 3.0, u.kappa_max, u.safety_radius)
    s2 = s.with_uav(faster)
    assert s2.uav("UAV2").speed == 3.0 and s2.uav("UAV1") == s.uav("UAV1")
    with pytest.raises(KeyError):
        s.with_uav(UAV("X", u.waypoints, 1, 1, 1))


# --------------------------------------------------------------------------------------
# Built-in scenarios
# --------------------------------------------------------------------------------------


def test_builtin_names_and_unknown_name():
    assert builtin_scenario_names() == BUILTINS
    with pytest.raises(ScenarioError) as info:
        load_builtin("three_uavs")
    for name in BUILTINS:
        assert name in info.value.message


@pytest.mark.parametrize("name", BUILTINS)
def test_builtin_loads_and_round_trips(name):
    s = load_builtin(name)
    assert s.name == name
    assert s.description
    assert load_scenario(s.to_dict()) == s


def test_regeneration_reproduces_shipped_files():
    assert generators.stale_builtin_files() == []
    shipped = {n: load_builtin(n) for n in BUILTINS}
    regenerated = {n: load_scenario(d) for n, d in generators.builtin_scenario_dicts().items()}
    assert regenerated == shipped


def test_regeneration_depends_on_the_seed():
    assert generators.five_uav_ellipses(seed=1) != generators.five_uav_ellipses()
    assert generators.five_uav_ellipses(seed=1) == generators.five_uav_ellipses(seed=1)
    assert generators.urban_30_buildings(seed=1) != generators.urban_30_buildings()


def sample(path: Any) -> np.ndarray:
    n = max(2, int(path.length * SAMPLES_PER_UNIT))
    return path.poses(np.linspace(0.0, path.length, n))[:, :2]


def clearance(obstacle: Any, points: np.ndarray, safety_radius: float) -> float:
    """Brute-force distance between the UAV's and the obstacle's safety circles."""
    c = obstacle.safety_circle
    d = np.hypot(points[:, 0] - c.center[0], points[:, 1] - c.center[1])
    return float(d.min() - c.radius - safety_radius)


def test_two_uav_polygons_story():
    from planner.curves import dubins

    s = load_builtin("two_uav_polygons")
    assert len(s.uavs) == 2 and all(isinstance(o, Polygon) for o in s.obstacles)
    corners = np.array([v for o in s.obstacles for v in o.vertices])
    assert corners.min() >= 0 and corners[:, 0].max() <= 25 and corners[:, 1].max() <= 35
    u1, u2 = s.uavs
    # UAV1's straight line crosses a no-fly region's safety circle.
    a, b = u1.waypoints[0].position, u1.waypoints[1].position
    chord = a + np.linspace(0, 1, 2000)[:, None] * (b - a)
    assert min(clearance(o, chord, u1.safety_radius) for o in s.obstacles) < 0
    # UAV1: gentle turns (radius 1.25 r_min and more) cut a region, the tightest clears all.
    tight = sample(dubins.shortest(*u1.poses, u1.min_radius))
    assert min(clearance(o, tight, u1.safety_radius) for o in s.obstacles) > 0.3
    for f in (1.25, 1.5, 2.0):
        gentle = sample(dubins.shortest(*u1.poses, f * u1.min_radius))
        assert min(clearance(o, gentle, u1.safety_radius) for o in s.obstacles) < 0
    # UAV2: its shortest path at every radius crosses the same region.
    for f in (1.0, 1.5, 3.0):
        p = sample(dubins.shortest(*u2.poses, f * u2.min_radius))
        assert clearance(s.obstacles[1], p, u2.safety_radius) < -2.0


def test_five_uav_ellipses_story():
    s = load_builtin("five_uav_ellipses")
    assert len(s.uavs) == 5
    assert all(len(u.waypoints) == 4 and all(w.has_heading for w in u.waypoints) for u in s.uavs)
    assert all(isinstance(o, Ellipse) for o in s.obstacles)
    for o in s.obstacles:
        r = o.safety_circle.radius
        assert r <= o.center[0] <= 200 - r and r <= o.center[1] <= 200 - r
    # Every waypoint keeps room to turn: clear of every safety circle by r_min + safety radius.
    for u in s.uavs:
        for w in u.waypoints:
            d = [o.safety_circle.distance(w.position)[0] for o in s.obstacles]
            assert min(d) > u.safety_radius + u.min_radius
    # The cluster: three ellipses that overlap pairwise (their shapes, not only their
    # safety circles), across UAV3's middle leg.
    cluster = s.obstacles[:3]
    for e1, e2 in itertools.combinations(cluster, 2):
        grid = np.stack(np.meshgrid(np.linspace(80, 125, 200), np.linspace(75, 120, 200)), -1)
        pts = grid.reshape(-1, 2)
        assert np.any((e1.distance(pts) < 0) & (e2.distance(pts) < 0))
    a, b = (s.uav("UAV3").waypoints[k].position for k in (1, 2))
    leg = a + np.linspace(0, 1, 2000)[:, None] * (b - a)
    assert all(clearance(e, leg, 2.0) < 0 for e in cluster)


def test_two_uav_ph_story():
    from planner.curves import ph

    s = load_builtin("two_uav_ph")
    curves = [ph.quintic_hermite(*u.poses) for u in s.uavs]
    # The chapter's initial lengths, 35.96 and 35.92.
    assert curves[0].length == pytest.approx(35.96, abs=0.01)
    assert curves[1].length == pytest.approx(35.92, abs=0.01)
    for k, (u, c) in enumerate(zip(s.uavs, curves, strict=True)):
        kappa = c.curvature(np.linspace(0, c.length, 4000))
        assert np.max(np.abs(kappa)) > 1.15 * u.kappa_max
        pts = sample(c)
        assert pts[:, 0].min() > 0 and pts[:, 0].max() < 40
        assert pts[:, 1].min() > 0 and pts[:, 1].max() < 45
        # Each UAV's shortest flyable PH path cuts its own obstacle's safety circle.
        flyable = ph.shortest_flyable(*u.poses, u.kappa_max).curve
        assert clearance(s.obstacles[k], sample(flyable), u.safety_radius) < -0.5
        assert clearance(s.obstacles[1 - k], sample(flyable), u.safety_radius) > 0.0
    # At equal times (equal speeds: equal arc lengths) the UAVs stay well apart.
    u1, u2 = s.uavs
    t = np.linspace(0, min(c.length for c in curves), 4000)
    gap = np.hypot(*(curves[0].poses(t)[:, :2] - curves[1].poses(t)[:, :2]).T)
    assert gap.min() > 2.0 * (u1.safety_radius + u2.safety_radius)


def test_urban_30_buildings_story():
    s = load_builtin("urban_30_buildings")
    assert len(s.obstacles) == 30 and all(isinstance(o, Building) for o in s.obstacles)
    assert s.is_3d and 2 <= len(s.uavs) <= 3
    assert all(u.climb_max is not None for u in s.uavs)
    sides = [o.side for o in s.obstacles]
    heights = [o.height for o in s.obstacles]
    assert min(sides) < 60 < 100 < max(sides) and min(heights) < 60 < 160 < max(heights)
    for o in s.obstacles:
        r = o.safety_circle.radius
        assert r <= o.center[0] <= 1000 - r and r <= o.center[1] <= 1000 - r
    overlapping = [
        (a, b)
        for a, b in itertools.combinations(s.obstacles, 2)
        if math.dist(a.center, b.center) < a.safety_circle.radius + b.safety_circle.radius
    ]
    assert overlapping  # the city has touching blocks, as the chapter's does


# --------------------------------------------------------------------------------------
# Generators
# --------------------------------------------------------------------------------------


def test_random_ellipse_field_respects_keep_clear():
    keep = np.array([[50.0, 50.0], [100.0, 100.0], [150.0, 60.0]])
    rng = np.random.default_rng(7)
    field = generators.random_ellipse_field(rng, 25, keep_clear=keep, clearance=15.0)
    assert len(field) == 25
    for e in field:
        assert np.all(e.safety_circle.distance(keep) > 15.0)
        assert min(e.semi_axes) / max(e.semi_axes) >= 0.35 - 1e-2
    again = generators.random_ellipse_field(
        np.random.default_rng(7), 25, keep_clear=keep, clearance=15.0
    )
    assert again == field


def test_random_city_respects_keep_clear_and_ranges():
    keep = np.array([[0.0, 0.0], [500.0, 500.0]])
    city = generators.random_city(np.random.default_rng(3), 40, keep_clear=keep, clearance=50.0)
    for b in city:
        assert 40 <= b.side <= 120 and 20 <= b.height <= 200
        assert np.all(b.safety_circle.distance(keep) > 50.0)


def test_generators_reject_impossible_requests():
    everywhere = np.stack(np.meshgrid(np.linspace(0, 200, 21), np.linspace(0, 200, 21)), -1)
    with pytest.raises(ValueError, match="could not place"):
        generators.random_ellipse_field(
            np.random.default_rng(0), 1, keep_clear=everywhere.reshape(-1, 2), clearance=20.0
        )
    with pytest.raises(ValueError, match="semi_major"):
        generators.random_ellipse_field(np.random.default_rng(0), 3, semi_major=(5.0, 1.0))
