"""The paper's interference model (Fig. 9): the hand alone against the measured cloud, batched over poses.

The hand is its parts (palm, two fingers at a given opening, optionally the LRF housing), boxes aligned with
the hand frame Sigma_E (``tcp``). A point interferes when it lies inside a part (grown by ``margin_m``);
the region between the fingers, where the grasped object belongs, is not part of the hand, and the
target's own points are left out by the caller's ``ignore`` mask (see ``target_points``).

Two tests, measured side by side (``common.bench_geometry``):
- ``HandCloudChecker``: the cloud (minus ignored points) as a coal octree, the hand parts as a free-flying
  pinocchio GeometryModel, batches of poses evaluated in C++ (~10-20 us a pose on 9,000 points, about the
  same at 1-5 mm voxels). It is conservative by up to one voxel (2 mm by default: ~2 % false positives
  against the exact test on the paper's pile, none missed); ``check`` confirms one pose exactly and names
  the parts hit.
- ``count_hand_points``: exact numpy point-in-box counts per part (~0.1-0.3 ms a pose on 9,000 points).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from common.collision.octree import validate_cloud
from common.collision.results import CheckResult, Collision
from common.errors import GeometryError
from common.ik import validate_poses
from common.parts import ObjectModel
from common.robot import GRIPPER, HAND_SHAPES, TCP_OFFSET_M, finger_shapes
from common.se3 import inv, transform_points

__all__ = ["HandBatch", "HandCloudChecker", "HandModel", "check_hand_cloud", "count_hand_points", "hand_model",
           "target_points", "xyzquat"]


class HandModel(NamedTuple):
    """Hand parts as boxes in the ``tcp`` frame: ``names`` (K,), ``centres`` (K, 3) and ``halves`` (K, 3)
    [m]; ``between_centre`` / ``between_half``: the box between the fingers' inner faces (left out)."""

    names: tuple[str, ...]
    centres: np.ndarray
    halves: np.ndarray
    between_centre: np.ndarray
    between_half: np.ndarray
    opening_m: float


def hand_model(opening_m: float = GRIPPER.max_opening, include_lrf: bool = True,
               margin_m: float = 0.0) -> HandModel:
    """The hand at a finger gap of ``opening_m`` [m], parts grown by ``margin_m`` [m]."""
    if not (0.0 <= opening_m <= GRIPPER.max_opening):
        raise GeometryError(f"opening_m must be in [0, {GRIPPER.max_opening}] [m], got {opening_m!r}")
    fingers = finger_shapes(opening_m)
    shapes = [s for s in HAND_SHAPES if s.name == "palm"] + list(fingers)
    if include_lrf:
        shapes += [s for s in HAND_SHAPES if s.name == "lrf"]
    off = np.array([0.0, 0.0, TCP_OFFSET_M])
    centres = np.array([s.pos for s in shapes]) - off
    halves = np.array([s.size for s in shapes]) + margin_m
    g = GRIPPER
    between_c = np.array([0.0, 0.0, g.palm_depth + g.finger_length / 2]) - off
    between_h = np.array([g.finger_width / 2 + margin_m, opening_m / 2, g.finger_length / 2 + margin_m])
    return HandModel(tuple(s.name for s in shapes), centres, halves, between_c, between_h, float(opening_m))


class HandBatch(NamedTuple):
    """Per pose: ``collides`` (P,) and ``counts`` (P, K) [points] inside each of ``parts``."""

    collides: np.ndarray
    counts: np.ndarray
    parts: tuple[str, ...]

    def result(self, i: int) -> CheckResult:
        """The named answer for pose ``i`` ("cloud" hits with their point counts per part)."""
        hits = [Collision(name, "cloud", "cloud", int(c)) for name, c in zip(self.parts, self.counts[i],
                                                                                strict=True) if c > 0]
        return CheckResult.of(hits)


def target_points(cloud: np.ndarray, model: ObjectModel, T_base_object: np.ndarray,
                  margin_m: float = 0.005) -> np.ndarray:
    """Mask (N,) of the cloud points that belong to the target: within ``margin_m`` [m] of its fitted model."""
    p = validate_cloud(cloud)
    local = transform_points(inv(np.asarray(T_base_object, dtype=float)), p)
    return model.signed_distance(local) <= margin_m


def count_hand_points(T_base_tcp: np.ndarray, cloud: np.ndarray, hand: HandModel | None = None,
                      ignore: np.ndarray | None = None) -> HandBatch:
    """Exact interference of the hand at poses ``T_base_tcp`` (4, 4) or (P, 4, 4) with ``cloud`` (N, 3) [m],
    the points flagged in ``ignore`` (N,) left out: the points inside each part, per pose."""
    hand = hand or hand_model()
    T = validate_poses(T_base_tcp)
    p = validate_cloud(cloud)
    if ignore is not None:
        ignore = np.asarray(ignore, dtype=bool)
        if ignore.shape != (len(p),):
            raise GeometryError(f"ignore must be a ({len(p)},) mask, got shape {ignore.shape}")
        p = p[~ignore]
    P, K = len(T), len(hand.names)
    counts = np.zeros((P, K), dtype=np.int64)
    lo = (hand.centres - hand.halves).min(axis=0)
    hi = (hand.centres + hand.halves).max(axis=0)
    r_h = float(np.linalg.norm(hi - lo) / 2)
    R, t = T[:, :3, :3], T[:, :3, 3]
    s = t + R @ ((lo + hi) / 2)  # bounding-sphere centres in base
    if len(p):  # cull to the union of the spheres' bounding box
        p = p[((p >= s.min(axis=0) - r_h) & (p <= s.max(axis=0) + r_h)).all(axis=1)]
    if len(p) == 0:
        return HandBatch(np.zeros(P, dtype=bool), counts, hand.names)
    pT = np.ascontiguousarray(p.T)  # (3, N): row-wise tests are much faster than (N, 3).all(axis=1)

    def in_box(L: np.ndarray, c: np.ndarray, h: np.ndarray) -> np.ndarray:
        return (np.abs(L[0] - c[0]) <= h[0]) & (np.abs(L[1] - c[1]) <= h[1]) & (np.abs(L[2] - c[2]) <= h[2])

    box_c, box_h = (lo + hi) / 2, (hi - lo) / 2
    for i in range(P):
        Rt = R[i].T
        L = Rt @ pT - (Rt @ t[i])[:, None]  # the points in the hand frame
        L = L[:, in_box(L, box_c, box_h)]
        if L.shape[1] == 0:
            continue
        outside_gap = ~in_box(L, hand.between_centre, hand.between_half)
        for k in range(K):
            counts[i, k] = np.count_nonzero(in_box(L, hand.centres[k], hand.halves[k]) & outside_gap)
    return HandBatch(counts.sum(axis=1) > 0, counts, hand.names)


check_hand_cloud = count_hand_points  # the name of the first version, kept for callers


def xyzquat(T: np.ndarray) -> np.ndarray:
    """Poses (P, 4, 4) as pinocchio free-flyer configurations (P, 7): x, y, z, qx, qy, qz, qw."""
    R = T[:, :3, :3]
    tr = R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2]
    cand = np.stack([
        np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1], 1 + tr], 1),
        np.stack([1 + R[:, 0, 0] - R[:, 1, 1] - R[:, 2, 2], R[:, 0, 1] + R[:, 1, 0], R[:, 0, 2] + R[:, 2, 0],
                  R[:, 2, 1] - R[:, 1, 2]], 1),
        np.stack([R[:, 0, 1] + R[:, 1, 0], 1 - R[:, 0, 0] + R[:, 1, 1] - R[:, 2, 2], R[:, 1, 2] + R[:, 2, 1],
                  R[:, 0, 2] - R[:, 2, 0]], 1),
        np.stack([R[:, 0, 2] + R[:, 2, 0], R[:, 1, 2] + R[:, 2, 1], 1 - R[:, 0, 0] - R[:, 1, 1] + R[:, 2, 2],
                  R[:, 1, 0] - R[:, 0, 1]], 1),
    ], 1)  # (P, 4 candidates, xyzw), each proportional to the quaternion
    diag = np.stack([tr, R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]], 1)
    q = cand[np.arange(len(T)), diag.argmax(axis=1)]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return np.concatenate([T[:, :3, 3], q], axis=1)


class HandCloudChecker:
    """The hand against one cloud, many poses: build once per cloud (and target), then query.

    ``cloud`` (N, 3) [m, base]; ``ignore`` (N,) marks the target's own points; ``resolution_m`` [m] is the
    octree voxel (obstacles grow by up to one voxel); ``threads`` for batch queries.
    """

    def __init__(self, cloud: np.ndarray, ignore: np.ndarray | None = None, hand: HandModel | None = None,
                 resolution_m: float = 0.002, threads: int = 1):
        import pinocchio as pin

        from common.collision.octree import build_octree
        from common.collision.primitives import coal_geometry

        p = validate_cloud(cloud)
        if ignore is not None:
            ignore = np.asarray(ignore, dtype=bool)
            if ignore.shape != (len(p),):
                raise GeometryError(f"ignore must be a ({len(p)},) mask, got shape {ignore.shape}")
        self.hand = hand or hand_model()
        self.cloud, self.ignore = p, ignore
        self.octree = build_octree(p if ignore is None else p[~ignore], resolution_m)
        self.threads = max(1, int(threads))
        model = pin.Model()
        jid = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "hand")
        gm = pin.GeometryModel()
        for name, c, h in zip(self.hand.names, self.hand.centres, self.hand.halves, strict=True):
            gm.addGeometryObject(pin.GeometryObject(name, jid, pin.SE3(np.eye(3), c), coal_geometry("box", h)))
        oid = gm.addGeometryObject(pin.GeometryObject("cloud", 0, pin.SE3.Identity(), self.octree.tree))
        for i in range(len(self.hand.names)):
            gm.addCollisionPair(pin.CollisionPair(i, oid))
        self._pin, self._model, self._gm = pin, model, gm
        self._data, self._gd = model.createData(), pin.GeometryData(gm)
        self._pool = pin.GeometryPool(model, gm, self.threads)

    def collides(self, T_base_tcp: np.ndarray) -> np.ndarray:
        """(P,) bool per pose (conservative by up to one voxel)."""
        T = validate_poses(T_base_tcp)
        if self.octree.n_points == 0:
            return np.zeros(len(T), dtype=bool)
        q = np.asfortranarray(xyzquat(T).T)
        return np.asarray(self._pin.computeCollisionsInParallel(self.threads, self._pool, q, True), dtype=bool)

    def exact(self, T_base_tcp: np.ndarray) -> HandBatch:
        """Exact per-part point counts for many poses: the octree clears the free poses, numpy counts the
        rest (same answer as ``count_hand_points``, faster when many poses are free)."""
        T = validate_poses(T_base_tcp)
        flagged = np.flatnonzero(self.collides(T))
        counts = np.zeros((len(T), len(self.hand.names)), dtype=np.int64)
        if len(flagged):
            counts[flagged] = count_hand_points(T[flagged], self.cloud, self.hand, self.ignore).counts
        return HandBatch(counts.sum(axis=1) > 0, counts, self.hand.names)

    def check(self, T_base_tcp: np.ndarray) -> CheckResult:
        """One pose, exact: the parts hit and how many cloud points each holds."""
        T = validate_poses(T_base_tcp)
        if len(T) != 1:
            raise GeometryError(f"check takes one pose, got {len(T)}")
        batch = count_hand_points(T, self.cloud, self.hand, self.ignore)
        return batch.result(0)
