"""Simulated black-box robots, worlds, lidar and closed-loop episodes (SPEC.md §6)."""

from zonoreach.sim.data import collect_data
from zonoreach.sim.lidar import Lidar, LidarScan, lidar_points, obstacles_from_lidar
from zonoreach.sim.robots import KinematicBicycle, Robot, Unicycle
from zonoreach.sim.scenarios import SCENARIOS, Scenario, cubic_world, house_world, jetracer_lab
from zonoreach.sim.world import Obstacle, World, footprint_zonotope

__all__ = [
    "SCENARIOS",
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
]
