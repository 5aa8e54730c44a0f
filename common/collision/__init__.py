"""The collision world: cloud octree, whole-robot checks, the hand interference model, exact and swept
primitive checks, a mesh part's convex pieces (``convex``). Every positive answer names what collided
(``Collision``)."""

from common.collision.hand_check import (
    HandBatch,
    HandCloudChecker,
    HandModel,
    check_hand_cloud,
    count_hand_points,
    hand_model,
    target_points,
)
from common.collision.octree import DEFAULT_RESOLUTION_M, CloudOctree, build_octree
from common.collision.primitives import (
    WALL_NAMES,
    Obstacle,
    bin_walls,
    obstacle_from_model,
    obstacles_from_model,
    points_in_primitive,
)
from common.collision.results import CheckResult, Collision
from common.collision.robot_check import RobotChecker, RobotGeometry, robot_geometry
from common.collision.swept import hand_vs_obstacles, straight_poses, swept_hand_vs_obstacles
from common.collision.swept_robot import robot_shape_poses, robot_vs_obstacles, swept_robot_vs_obstacles

__all__ = [
    "DEFAULT_RESOLUTION_M",
    "WALL_NAMES",
    "CheckResult",
    "CloudOctree",
    "Collision",
    "HandBatch",
    "HandCloudChecker",
    "HandModel",
    "Obstacle",
    "RobotChecker",
    "RobotGeometry",
    "bin_walls",
    "build_octree",
    "check_hand_cloud",
    "count_hand_points",
    "hand_model",
    "hand_vs_obstacles",
    "obstacle_from_model",
    "obstacles_from_model",
    "points_in_primitive",
    "robot_geometry",
    "robot_shape_poses",
    "robot_vs_obstacles",
    "straight_poses",
    "swept_hand_vs_obstacles",
    "swept_robot_vs_obstacles",
    "target_points",
]
