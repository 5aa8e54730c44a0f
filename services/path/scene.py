"""The request's collision world and the four checking contexts of a pick.

- ``transit``: the open hand on its way to the pre-grasp: the cloud, every fitted object (the target too),
  the bin and drop-off walls, the table.
- ``approach``: the straight approach and the grasp: the target's cloud points (within ``target_margin_m``
  of its fitted model: ``common.collision.hand_check.target_points``) are left out, and its exact fitted
  model is an obstacle to every part but the fingers (the palm must not press on it). The hand's parts see
  the grasp planner's points instead of the cloud (``hand_cloud``: ``common.collision.hand_cloud``, the
  shared policy); the caller checks them exactly along the swept approach (``hand_sweep_free``).
- ``held``: after closing: the hand with the fingers on the object and the object itself (shrunk by
  ``held_shrink_m``; a mesh part as its convex pieces) attached to the flange, against the other objects,
  the walls and the table; the hand and the object see the shared policy's points without the target's
  (``target_margin_m``), the arm the cloud.
- ``free``: after release: the open hand, the target gone.

Octrees are built on first use (``environment.LazyOctree``): a pick whose arm stays clear of a cloud in
the broad phase never builds it. The target's points are always left out of the octree: while the target
is an obstacle it is its exact fitted primitive (grown by ``target_margin_m``, so it covers those points).
Cloud points within ``floor_clearance_m`` of the table are the table, checked as a plane. A fitted mesh part
(the target or another) is one obstacle a convex piece, all named by its object id
(``common.collision.primitives.obstacles_from_model``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from common.collision.environment import EnvItem, LazyOctree, cloud_item, obstacle_items
from common.collision.hand_cloud import hand_at, hand_point_indices, swept_counts
from common.collision.octree import validate_cloud
from common.collision.primitives import WALL_NAMES, Obstacle, bin_walls, obstacles_from_model
from common.messages.path import PathObject
from common.messages.sim import BoxSpec
from common.parts import Catalogue, ObjectModel
from common.robot import GRIPPER, TABLE_Z_M
from common.se3 import inv, transform_points
from services.path.checker import SceneChecker
from services.path.config import PathConfig
from services.path.nearfield import NearGrid
from services.path.robot_parts import held_parts, link_poses, robot_parts

__all__ = ["World", "along_z", "approach_checker", "box_obstacles", "build_world", "closed_opening",
           "free_checker", "hand_sweep_free", "held_checker", "transit_checker"]


class World(NamedTuple):
    """The static environment of one request: ``cloud`` (the octree item, or None), ``target`` (its exact
    primitives, grown: one, or a mesh part's pieces, all named by its id), ``others`` (the other objects and
    the walls), the target's ``model``, pose and ``target_id``,
    ``n_target_points`` left out of the cloud; ``hand_points`` (the shared policy's points for the hand),
    ``hand_cloud`` / ``held_cloud`` their octree items (named "hand_cloud", or None) for the approach and
    (without the target's ``target_margin_m``) the lift; ``rim_z_m`` the bin's wall top."""

    cloud: EnvItem | None
    target: list[EnvItem]
    others: list[EnvItem]
    model: ObjectModel
    T_base_target: np.ndarray
    n_target_points: int
    n_cloud_points: int
    grid: NearGrid
    hand_points: np.ndarray
    hand_cloud: EnvItem | None
    held_cloud: EnvItem | None
    target_id: str
    rim_z_m: float | None = None  # the top of the bin's walls [m] (None: no bin): the lift clears it


def box_obstacles(box: BoxSpec | None, prefix: str) -> list[Obstacle]:
    """The walls of an open box on the table (``BoxSpec``: near = -x, far = +x, left = +y, right = -y),
    named ``<prefix>_<side>`` as in the sim (``bin_near``, ``dropoff_left``, ...)."""
    if box is None:
        return []
    walls = {w.name: w for w in bin_walls((box.center_xy_m[0], box.center_xy_m[1], 0.0), box.inner_size_xy_m[0],
                                          box.inner_size_xy_m[1], box.wall_height_m, box.wall_thickness_m,
                                          TABLE_Z_M)}
    return [walls[WALL_NAMES[side]]._replace(name=f"{prefix}_{side}") for side in box.walls]


def build_world(cloud: np.ndarray, objects: list[PathObject], target_id: str, catalogue: Catalogue,
                cfg: PathConfig, bin_box: BoxSpec | None = None, dropoff_box: BoxSpec | None = None) -> World:
    """Octree of the cloud without the floor and the target's points, and the exact primitives."""
    cloud64 = validate_cloud(cloud)
    target = next(o for o in objects if o.object_id == target_id)
    model = catalogue.get(target.model_id)
    T_target = target.T_base_object.to_matrix()
    # every point's signed distance to the target's model, once: the octree's, the hand's and the held
    # object's cuts (``target_points`` at their margins) all threshold it
    sd = model.signed_distance(transform_points(inv(T_target), cloud64)) if len(cloud64) else np.zeros(0)
    above = cloud64[:, 2] > TABLE_Z_M + cfg.floor_clearance_m
    pts, mine = cloud64[above], sd[above] <= cfg.target_margin_m
    rest = pts[~mine]
    item = cloud_item(LazyOctree(rest, cfg.octree_resolution_m), rest) if len(rest) else None
    obstacles = [ob for o in objects if o.object_id != target_id
                 for ob in obstacles_from_model(catalogue.get(o.model_id), o.T_base_object.to_matrix(), o.object_id,
                                                cfg.object_margin_m)]
    obstacles += box_obstacles(bin_box or cfg.bin, "bin") + box_obstacles(dropoff_box or cfg.dropoff, "dropoff")
    tgt = obstacle_items(obstacles_from_model(model, T_target, target_id, cfg.target_margin_m))
    others = obstacle_items(obstacles)
    prims = [ob for ob in obstacles if not ob.name.startswith("dropoff_")]
    hand_idx = hand_point_indices(cloud64, (model, T_target), [o.kind for o in prims], [o.size for o in prims],
                                  np.array([o.T_base_obstacle for o in prims]).reshape(-1, 4, 4), TABLE_Z_M,
                                  cfg.hand_cloud, target_distance=sd, pieces=[o.piece for o in prims])
    hand_pts = cloud64[hand_idx]
    held_pts = hand_pts[~(sd[hand_idx] <= cfg.target_margin_m)]
    hand_item, held_item = (_named_cloud(p, cfg.hand_octree_m) for p in (hand_pts, held_pts))
    extra = [e for e in (hand_item,) if e is not None]  # the held points are a subset of the hand's
    static = [e for e in others if e.name.startswith("dropoff_")]  # the same walls every request, apart
    grid = NearGrid(([item] if item is not None else []) + extra + tgt
                    + [e for e in others if not e.name.startswith("dropoff_")], floor_z_m=TABLE_Z_M, static=static)
    box = bin_box or cfg.bin
    return World(item, tgt, others, model, T_target, int(mine.sum()), len(rest), grid, hand_pts, hand_item,
                 held_item, target_id, None if box is None else TABLE_Z_M + box.wall_height_m)


def _named_cloud(points: np.ndarray, resolution_m: float) -> EnvItem | None:
    if len(points) == 0:
        return None
    return cloud_item(LazyOctree(points, resolution_m), points)._replace(name="hand_cloud")


_HAND = ("palm", "lrf", "finger_left", "finger_right")


def _split_skips(parts, hand_names: tuple[str, ...], hand_sees: tuple[str, ...]) -> tuple[tuple[str, str], ...]:
    """Skip pairs: the parts named in ``hand_names`` see only the clouds in ``hand_sees`` ("hand_cloud"
    or none), every other part only "cloud"."""
    out = []
    for p in parts:
        if p.name in hand_names:
            out += [(p.name, c) for c in ("cloud", "hand_cloud") if c not in hand_sees]
        else:
            out.append((p.name, "hand_cloud"))
    return tuple(out)


def hand_sweep_free(world: World, T_grasp: np.ndarray, approach_dir: np.ndarray, opening_m: float,
                    distance_m: float, cfg: PathConfig) -> tuple[bool, str]:
    """The hand's straight approach vs the shared policy's points, exactly (the grasp planner's check):
    (free, reason). Only for an approach along the hand's own Z_E (else the sampled check does it)."""
    counts = swept_counts(T_grasp[None], world.hand_points, opening_m, distance_m, cfg.hand_cloud)[0]
    if counts.sum() == 0:
        return True, ""
    names = hand_at(float(opening_m), cfg.hand_cloud.include_lrf, 0.0).names
    hit = ", ".join(f"{n} {int(c)}" for n, c in zip(names, counts, strict=True) if c)
    return False, f"swept hand: cloud points inside ({hit})"


def along_z(T: np.ndarray, direction: np.ndarray) -> bool:
    """Whether ``direction`` (unit) is the hand's own Z_E at ``T`` (within 1e-6)."""
    return float(np.abs(np.asarray(direction, dtype=float) - T[:3, 2]).max()) < 1e-6


def _env(world: World, with_target: bool) -> list[EnvItem]:
    env = [world.cloud] if world.cloud is not None else []
    return env + (list(world.target) if with_target else []) + world.others


def _checker(parts, env, cfg: PathConfig, skip: tuple[tuple[str, str], ...] = (),
             grid: NearGrid | None = None) -> SceneChecker:
    return SceneChecker(parts, env, TABLE_Z_M, cfg.table_margin_m, cfg.self_collision, skip=skip, grid=grid)


def transit_checker(world: World, opening_m: float, cfg: PathConfig) -> SceneChecker:
    return _checker(robot_parts(opening_m), _env(world, True), cfg, grid=world.grid)


def approach_checker(world: World, opening_m: float, cfg: PathConfig, hand_exact: bool = False) -> SceneChecker:
    """The target's own points are left out; its exact fitted model (not grown) stays an obstacle for
    every part but the two fingers, which close on it. The hand's parts see the shared policy's points
    (``hand_exact``: none, the caller checks them exactly with ``hand_sweep_free``), the arm the cloud."""
    exact = obstacle_items(obstacles_from_model(world.model, world.T_base_target, world.target_id))
    fingers = tuple((f, world.target_id) for f in ("finger_left", "finger_right"))
    parts = robot_parts(opening_m)
    skip = fingers + _split_skips(parts, _HAND, () if hand_exact else ("hand_cloud",))
    env = _env(world, False) + ([world.hand_cloud] if world.hand_cloud is not None else []) + exact
    return _checker(parts, env, cfg, skip, world.grid)


def free_checker(world: World, cfg: PathConfig) -> SceneChecker:
    return _checker(robot_parts(GRIPPER.max_opening), _env(world, False), cfg, grid=world.grid)


def closed_opening(model: ObjectModel, opening_m: float) -> float:
    """The finger gap while holding [m]: the object's narrower cross-section, at most the open gap."""
    hx, hy, _ = model.half_extents_m
    return float(min(opening_m, 2 * min(hx, hy)))


def held_checker(world: World, q_grasp: np.ndarray, opening_m: float, cfg: PathConfig,
                 T_base_object: np.ndarray | None = None, width_m: float | None = None,
                 allow: tuple[tuple[str, str], ...] = ()) -> SceneChecker:
    """The hand closed on the target at ``q_grasp`` (6,) [rad] (finger gap ``width_m``, default from the
    model), the target carried with the flange; ``allow``: (part, obstacle) pairs not checked (the contacts a
    lift escapes from, ``services.path.escape``)."""
    T_obj = world.T_base_target if T_base_object is None else T_base_object
    T_flange = link_poses(np.asarray(q_grasp, dtype=float)[None])[0, 7]
    T_flange_obj = np.linalg.solve(T_flange, T_obj)
    name = "held:" + world.target_id
    held = held_parts(world.model, T_flange_obj, cfg.held_shrink_m, name)
    gap = min(width_m, opening_m) if width_m is not None else closed_opening(world.model, opening_m)
    parts = [*robot_parts(gap), *held]
    skip = _split_skips(parts, (*_HAND, name), ("hand_cloud",)) + tuple(allow)
    env = _env(world, False) + ([world.held_cloud] if world.held_cloud is not None else [])
    return _checker(parts, env, cfg, skip, world.grid)


def object_names(world: World) -> set[str]:
    """The ids of the fitted objects among the world's obstacles (not the bin's or the drop-off's walls)."""
    return {e.name for e in world.others if not e.name.startswith(("bin_", "dropoff_"))}
