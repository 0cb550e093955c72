"""Simulated black-box robots, worlds, lidar and closed-loop episodes (SPEC.md §6).

One job per module: `geometry` (convex obstacles, the footprint polygon), `world` (the
ground truth: clearance, collisions, ray casting, shortest paths), `robots`, `data`
(offline transitions), `lidar` (sensing: scans, observations, obstacles from scans),
`scenarios` (the paper's worlds as data, one builder), `arms` (the robot, model and filter
factories of Table II, and `Unfiltered`), `episode` (the closed loop and its record),
`latency` (planners that answer late), `campaign` (seeded episode grids), `plotting`
(every figure) and `gym_env` (a Gymnasium environment).
"""

from zonoreach.sim.arms import make_filter, make_model
from zonoreach.sim.campaign import CampaignResult, run_campaign
from zonoreach.sim.data import collect_data
from zonoreach.sim.episode import EpisodeConfig, EpisodeRecord, run_episode
from zonoreach.sim.geometry import Obstacle
from zonoreach.sim.latency import BackgroundPlanner, DelayedPlanner
from zonoreach.sim.lidar import Lidar
from zonoreach.sim.robots import KinematicBicycle, Robot, Unicycle
from zonoreach.sim.scenarios import SCENARIOS
from zonoreach.sim.world import World

__all__ = [
    "BackgroundPlanner",
    "CampaignResult",
    "DelayedPlanner",
    "EpisodeConfig",
    "EpisodeRecord",
    "KinematicBicycle",
    "Lidar",
    "Obstacle",
    "Robot",
    "SCENARIOS",
    "Unicycle",
    "World",
    "collect_data",
    "make_filter",
    "make_model",
    "run_campaign",
    "run_episode",
]
