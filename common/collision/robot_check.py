"""The whole robot (arm links and hand) as a pinocchio GeometryModel, against the cloud octree, the table
plane, exact obstacles (fitted objects, bin walls) and itself.

Shapes come from ``common.robot`` (``ARM_SHAPES``, ``HAND_SHAPES``), attached to the joints of the model
built from the generated URDF. The table is the half-space z <= ``table_z_m``; the base and shoulder, which
stand on it, are not checked against it. Self-collision pairs are the link pairs at least two apart in the
chain whose shapes do not already overlap at q = 0 or at the waiting posture (structural overlaps).
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np

from common.collision.octree import DEFAULT_RESOLUTION_M, build_octree, validate_cloud
from common.collision.primitives import Obstacle, coal_geometry, points_in_primitive, shape_T
from common.collision.results import CheckResult, Collision
from common.errors import GeometryError
from common.kinematics import pin_model, validate_q
from common.robot import ARM_SHAPES, HAND_SHAPES, LINK_NAMES, Q_WAIT, TABLE_Z_M
from common.robot_chain import T_WRIST3_FLANGE

__all__ = ["RobotChecker", "RobotGeometry", "robot_geometry"]

_CHAIN = ("base_link", *LINK_NAMES, "flange")  # chain index of each shape's link
_ON_TABLE = ("base_link", "shoulder_link")


class RobotGeometry(NamedTuple):
    """The robot's collision shapes: ``names`` (G,), ``links`` (G,) and the pinocchio ``geom_model``."""

    names: tuple[str, ...]
    links: tuple[str, ...]
    geom_model: object


def robot_geometry() -> RobotGeometry:
    """A pinocchio GeometryModel of the arm and the hand (fully open), without the environment."""
    import pinocchio as pin

    model = pin_model()
    gm = pin.GeometryModel()
    shapes = [*ARM_SHAPES, *HAND_SHAPES]
    for s in shapes:
        if s.link == "base_link":
            joint, placement = 0, shape_T(s)
        elif s.link == "flange":
            joint, placement = model.getJointId("wrist_3_joint"), T_WRIST3_FLANGE @ shape_T(s)
        else:
            joint = model.getJointId(model.names[LINK_NAMES.index(s.link) + 1])
            placement = shape_T(s)
        gm.addGeometryObject(pin.GeometryObject(s.name, joint, pin.SE3(placement), coal_geometry(s.kind, s.size)))
    return RobotGeometry(tuple(s.name for s in shapes), tuple(s.link for s in shapes), gm)


@lru_cache(maxsize=1)
def _self_pair_indices() -> tuple[tuple[int, int], ...]:
    import coal
    import pinocchio as pin

    geo = robot_geometry()
    gm, model = geo.geom_model, pin_model()
    gd, data = pin.GeometryData(gm), model.createData()
    cand = [(a, b) for a in range(len(geo.names)) for b in range(a + 1, len(geo.names))
            if abs(_CHAIN.index(geo.links[a]) - _CHAIN.index(geo.links[b])) >= 2]
    overlap = set()
    for q in (np.zeros(6), Q_WAIT):
        pin.updateGeometryPlacements(model, data, gm, gd, q)
        for a, b in cand:
            ta = coal.Transform3s(gd.oMg[a].rotation, gd.oMg[a].translation)
            tb = coal.Transform3s(gd.oMg[b].rotation, gd.oMg[b].translation)
            if coal.collide(gm.geometryObjects[a].geometry, ta, gm.geometryObjects[b].geometry, tb,
                            coal.CollisionRequest(), coal.CollisionResult()):
                overlap.add((a, b))
    return tuple(p for p in cand if p not in overlap)


class RobotChecker:
    """Collision checks of whole-robot configurations against one environment.

    ``cloud`` (N, 3) [m, base] (optional; the points flagged in ``ignore`` (N,) left out, e.g. the target's
    own) becomes an octree at ``resolution_m`` [m] (obstacles grow by up to one voxel); ``obstacles`` are
    exact primitives; ``table_z_m`` [m] or None for no table.
    """

    def __init__(self, cloud: np.ndarray | None = None, obstacles: tuple[Obstacle, ...] | list[Obstacle] = (),
                 table_z_m: float | None = TABLE_Z_M, resolution_m: float = DEFAULT_RESOLUTION_M,
                 self_collision: bool = True, threads: int = 1, ignore: np.ndarray | None = None):
        import coal
        import pinocchio as pin

        self._pin = pin
        self.model = pin_model()
        geo = robot_geometry()
        gm = geo.geom_model
        n_robot = len(geo.names)
        self.cloud = validate_cloud(cloud) if cloud is not None else np.zeros((0, 3))
        if ignore is not None:
            ignore = np.asarray(ignore, dtype=bool)
            if ignore.shape != (len(self.cloud),):
                raise GeometryError(f"ignore must be a ({len(self.cloud)},) mask, got shape {ignore.shape}")
            self.cloud = self.cloud[~ignore]
        self.obstacles = tuple(obstacles)
        others: list[tuple[str, str, int]] = []  # (name, kind, geometry id)
        if len(self.cloud):
            tree = build_octree(self.cloud, resolution_m).tree
            others.append(("cloud", "cloud", gm.addGeometryObject(
                pin.GeometryObject("cloud", 0, pin.SE3.Identity(), tree))))
        if table_z_m is not None:
            plane = coal.Halfspace(np.array([0.0, 0.0, 1.0]), float(table_z_m))
            others.append(("table", "table", gm.addGeometryObject(
                pin.GeometryObject("table", 0, pin.SE3.Identity(), plane))))
        for ob in self.obstacles:
            others.append((ob.name, "obstacle", gm.addGeometryObject(
                pin.GeometryObject(f"obstacle:{ob.name}", 0, pin.SE3(ob.T_base_obstacle),
                                   coal_geometry(ob.kind, ob.size, ob.piece)))))
        self._pairs: list[tuple[int, int, str, str]] = []  # (robot geom, other geom, other name, kind)
        for name, kind, oid in others:
            for g in range(n_robot):
                if geo.links[g] == "base_link" and kind != "cloud":
                    continue
                if kind == "table" and geo.links[g] in _ON_TABLE:
                    continue
                self._pairs.append((g, oid, name, kind))
        if self_collision:
            self._pairs += [(a, b, geo.names[b], "self") for a, b in _self_pair_indices()]
        for g, oid, _, _ in self._pairs:
            gm.addCollisionPair(pin.CollisionPair(g, oid))
        self.geometry = geo
        self._gm = gm
        self._data, self._gd = self.model.createData(), pin.GeometryData(gm)
        self.threads = max(1, int(threads))
        # Broad phase (AABB tree) first: about 2x faster than testing every pair (measured).
        self._broad = pin.BroadPhaseManager_DynamicAABBTreeCollisionManager(self.model, gm, self._gd)
        self._pool = pin.BroadPhaseManagerPool_DynamicAABBTreeCollisionManager(self.model, gm, self.threads)

    def collides(self, q: np.ndarray) -> bool:
        """Whether configuration ``q`` (6,) [rad] touches anything (stops at the first contact)."""
        q = validate_q(q)
        return bool(self._pin.computeCollisions(self.model, self._data, self._broad, q, True))

    def collides_batch(self, Q: np.ndarray) -> np.ndarray:
        """(M,) bool for configurations ``Q`` (M, 6) [rad], evaluated in C++."""
        Q = validate_q(Q).reshape(-1, 6)
        return np.asarray(self._pin.computeCollisionsInParallel(self.threads, self._pool,
                                                                np.asfortranarray(Q.T), True), dtype=bool)

    def check(self, q: np.ndarray) -> CheckResult:
        """Every contact at ``q`` (6,), named: robot part, what it hit, and cloud point counts."""
        q = validate_q(q)
        pin = self._pin
        pin.computeCollisions(self.model, self._data, self._gm, self._gd, q, False)
        hits = []
        for k, (g, _oid, name, kind) in enumerate(self._pairs):
            if not self._gd.collisionResults[k].isCollision():
                continue
            part = self.geometry.names[g]
            n = 0
            if kind == "cloud":
                s = [*ARM_SHAPES, *HAND_SHAPES][g]
                n = int(points_in_primitive(self.cloud, s.kind, s.size, self._gd.oMg[g].homogeneous).sum())
            hits.append(Collision(part, name, kind, n))
        return CheckResult.of(hits)
