"""Simulated black-box robots, worlds, lidar and closed-loop episodes (SPEC.md §6)."""

from zonoreach.sim.campaign import (
    CSV_COLUMNS,
    CampaignResult,
    CellSummary,
    EpisodeSpec,
    episode_seeds,
    run_campaign,
    run_spec,
)
from zonoreach.sim.data import collect_data
from zonoreach.sim.episode import (
    ARMS,
    MODEL_KINDS,
    SIM_X0_HALFWIDTH,
    EpisodeRecord,
    TubeSnapshot,
    Unfiltered,
    UnfilteredResult,
    make_filter,
    make_model,
    make_robot,
    run_episode,
)
from zonoreach.sim.latency import BackgroundPlanner, DelayedPlanner, rebase_plan
from zonoreach.sim.lidar import Lidar, LidarScan, lidar_points, obstacles_from_lidar
from zonoreach.sim.plotting import plot_episode, plot_tube_zoom, save_episode_figure
from zonoreach.sim.robots import KinematicBicycle, Robot, Unicycle
from zonoreach.sim.scenarios import SCENARIOS, Scenario, cubic_world, house_world, jetracer_lab
from zonoreach.sim.world import Obstacle, World, footprint_zonotope

__all__ = [
    "ARMS",
    "CSV_COLUMNS",
    "MODEL_KINDS",
    "SCENARIOS",
    "SIM_X0_HALFWIDTH",
    "BackgroundPlanner",
    "CampaignResult",
    "CellSummary",
    "EpisodeRecord",
    "DelayedPlanner",
    "EpisodeSpec",
    "TubeSnapshot",
    "Unfiltered",
    "UnfilteredResult",
    "episode_seeds",
    "make_filter",
    "make_model",
    "make_robot",
    "plot_episode",
    "plot_tube_zoom",
    "run_campaign",
    "run_episode",
    "run_spec",
    "save_episode_figure",
    "KinematicBicycle",
    "Lidar",
    "LidarScan",
    "Obstacle",
    "Robot",
    "Scenario",
    "Unicycle",
    "World",
    "collect_data",
    "cubic_world",
    "footprint_zonotope",
    "house_world",
    "jetracer_lab",
    "lidar_points",
    "obstacles_from_lidar",
    "rebase_plan",
]
