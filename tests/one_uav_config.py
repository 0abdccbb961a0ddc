"""The cooperative loop's configuration for one PH UAV ``"U"``, for tests that call the
loop's stages directly (waypoint repair, one round, equal lengths on)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from planner.heuristics import cooperative
from planner.heuristics.legs import LegBuilder


def one_ph_uav_config(
    kappa: float,
    obstacles: Sequence[Any] = (),
    radius: float = 0.5,
    own_poses: Sequence[Any] = (),
) -> cooperative._Config:
    """UAV ``"U"`` flying PH legs within ``kappa`` at speed 1, safety radius ``radius``,
    among ``obstacles``; ``own_poses`` (its start, waypoints and finish) when given."""
    cfg = cooperative._Config(
        family="ph",
        repair="waypoint",
        max_rounds=1,
        curvature_ratio=None,
        sharpness={},
        obstacles=tuple(obstacles),
        builders={"U": LegBuilder("ph", kappa)},
        kappa={"U": kappa},
        radius={"U": radius},
        speed={"U": 1.0},
        equalise=True,
    )
    if own_poses:
        cfg.own_poses["U"] = tuple(own_poses)
    return cfg
