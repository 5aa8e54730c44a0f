"""A fast single-configuration predicate for the sampling fallback: the same parts, obstacles, table and
pairs as a ``SceneChecker``, as one pinocchio GeometryModel with an AABB-tree broad phase in C++.

OMPL asks about one state at a time; the numpy checker costs ~150 us of fixed overhead a call, this one
~10-30 us. It is built only when the fallback runs. Self pairs follow ``common.collision.robot_check``'s
rule (shapes at least two links apart that do not already overlap at q = 0 or at the waiting posture); a
held object is paired with the links at least 3 away. Answers agree with ``SceneChecker`` (tested); the
fallback's path is re-checked densely with the ``SceneChecker`` anyway.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from common.collision.environment import EnvItem, geometry
from common.kinematics import pin_model
from common.robot import JOINT_NAMES, Q_WAIT
from common.robot_chain import T_WRIST3_FLANGE
from services.path.robot_parts import Part, part_poses

__all__ = ["pin_predicate"]


def _self_pairs(parts: list[Part], held: set[int]) -> list[tuple[int, int]]:
    import coal

    cand = [(a, b) for a in range(len(parts)) for b in range(a + 1, len(parts))
            if abs(parts[a].link - parts[b].link) >= (3 if a in held or b in held else 2)]
    T = part_poses(np.stack([np.zeros(6), Q_WAIT]), parts)
    overlap = set()
    for k in range(2):
        for a, b in cand:
            if a in held or b in held:
                continue
            ta = coal.Transform3s(T[k, a, :3, :3], T[k, a, :3, 3])
            tb = coal.Transform3s(T[k, b, :3, :3], T[k, b, :3, 3])
            if coal.collide(parts[a].geom, ta, parts[b].geom, tb, coal.CollisionRequest(), coal.CollisionResult()):
                overlap.add((a, b))
    return [p for p in cand if p not in overlap]


def pin_predicate(parts: list[Part], env: list[EnvItem], allowed: np.ndarray, table_z_m: float,
                  table_parts: np.ndarray, self_collision: bool, held_names: set[str]) -> Callable[[np.ndarray], bool]:
    """``collides(q (6,) [rad]) -> bool`` for the given world; ``allowed`` (P, E) as in ``SceneChecker``."""
    import coal
    import pinocchio as pin

    model = pin_model()
    gm = pin.GeometryModel()
    for p in parts:
        if p.link == 0:
            joint, placement = 0, p.T_link_part
        elif p.link == 7:
            joint, placement = model.getJointId("wrist_3_joint"), T_WRIST3_FLANGE @ p.T_link_part
        else:
            joint, placement = model.getJointId(JOINT_NAMES[p.link - 1]), p.T_link_part
        gm.addGeometryObject(pin.GeometryObject(p.name, joint, pin.SE3(placement), p.geom))
    env_ids = []
    for e in env:
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = e.tf.getRotation(), e.tf.getTranslation()
        env_ids.append(gm.addGeometryObject(pin.GeometryObject(f"env:{e.name}", 0, pin.SE3(T), geometry(e))))
    tables: dict[float, int] = {}  # the table plane, lowered by a thin held piece's slack (``Part``)
    for i in range(len(parts)):
        for e, gid in enumerate(env_ids):
            if allowed[i, e]:
                gm.addCollisionPair(pin.CollisionPair(i, gid))
        if table_parts[i]:
            z = float(table_z_m) - parts[i].table_slack_m
            if z not in tables:
                tables[z] = gm.addGeometryObject(pin.GeometryObject(
                    "table", 0, pin.SE3.Identity(), coal.Halfspace(np.array([0.0, 0.0, 1.0]), z)))
            gm.addCollisionPair(pin.CollisionPair(i, tables[z]))
    if self_collision:
        held = {i for i, p in enumerate(parts) if p.name in held_names}
        for a, b in _self_pairs(parts, held):
            gm.addCollisionPair(pin.CollisionPair(a, b))
    data, gd = model.createData(), pin.GeometryData(gm)
    broad = pin.BroadPhaseManager_DynamicAABBTreeCollisionManager(model, gm, gd)

    def collides(q: np.ndarray) -> bool:
        return bool(pin.computeCollisions(model, data, broad, np.asarray(q, dtype=float), True))

    collides.keep_alive = (gm, gd, parts, env)  # the manager holds references into these
    return collides
