"""Synthetic planning queries for the tests and the benchmark (no simulator): objects, a cloud of their
upward-facing surface points (what the four views see), the table, optional blockers, and top-down grasps.

The paper's scene: three cylinders r 30 mm, L 150 mm at x = 0.54 m, two lying along x 50 mm apart, one
across them (as ``sim.scene.paper_scene``). Random piles: ``n`` objects lying on the table at seeded poses
in a 0.3 m square around the pile centre, not overlapping. A "beam" blocker is a bar of cloud points across
the workspace above the pile (z, and its y extent), which blocks the direct descent from the waiting pose.
``route_blockers`` puts small cubes of points on the routes themselves (the direct one, or every one).
"""

from __future__ import annotations

import math

import numpy as np

from common.kinematics import dh_flange_poses
from common.messages.base import Pose
from common.messages.path import PathGrasp, PathObject, PathRequest
from common.parts import Catalogue
from common.robot import Q_WAIT
from common.se3 import make_T, rot_y, rot_z, transform_points
from services.path.config import PathConfig
from services.path.inputs import default_catalogue, ik_branches, resolve
from services.path.pick import Refusal, line_segment
from services.path.scene import approach_checker, build_world, transit_checker
from services.path.sequence import grasp_frames

__all__ = [
    "CYLINDER",
    "beam_points",
    "paper_objects",
    "random_objects",
    "scenario_request",
    "scene_cloud",
    "top_grasp",
]

CYLINDER = "cylinder_r30_l150"
_R = 0.03


def _lying(x: float, y: float, z: float, yaw: float) -> Pose:
    return Pose.from_matrix(make_T(rot_z(yaw) @ rot_y(math.pi / 2), np.array([x, y, z])))


def paper_objects(x_m: float = 0.54, top_yaw_deg: float = 20.0) -> list[PathObject]:
    dy = _R + 0.025
    return [PathObject(object_id="cyl_left", model_id=CYLINDER, T_base_object=_lying(x_m, dy, _R, 0.0)),
            PathObject(object_id="cyl_right", model_id=CYLINDER, T_base_object=_lying(x_m, -dy, _R, 0.0)),
            PathObject(object_id="cyl_top", model_id=CYLINDER,
                       T_base_object=_lying(x_m, 0.0, 3 * _R, math.radians(90 + top_yaw_deg)))]


def random_objects(n: int, seed: int, centre_xy: tuple[float, float] = (0.54, 0.0)) -> list[PathObject]:
    """``n`` cylinders lying on the table, seeded, bounding circles apart (rejection sampling)."""
    rng = np.random.default_rng(seed)
    placed: list[tuple[float, float]] = []
    out = []
    for _ in range(200 * n):
        if len(out) == n:
            break
        x, y = centre_xy[0] + rng.uniform(-0.15, 0.15), centre_xy[1] + rng.uniform(-0.15, 0.15)
        if any(math.hypot(x - a, y - b) < 0.16 for a, b in placed):
            continue
        placed.append((x, y))
        out.append(PathObject(object_id=f"obj{len(out)}", model_id=CYLINDER,
                              T_base_object=_lying(x, y, _R, rng.uniform(0, math.pi))))
    return out


def scene_cloud(objects: list[PathObject], catalogue: Catalogue, spacing_m: float = 0.005,
                table: bool = True) -> np.ndarray:
    """Upward-facing surface points of the objects (normal z > -0.3) and a table patch, (N, 3) [m]."""
    pts = []
    for o in objects:
        p, nrm = catalogue.get(o.model_id).sample_surface(spacing_m)
        T = o.T_base_object.to_matrix()
        up = (nrm @ T[:3, :3].T)[:, 2] > -0.3
        pts.append(transform_points(T, p[up]))
    if table:
        g = np.arange(-0.2, 0.2, 0.02)
        X, Y = np.meshgrid(g + 0.54, g)
        pts.append(np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)]))
    return np.vstack(pts).astype(np.float32)


def beam_points(z_m: float = 0.36, y_range_m: tuple[float, float] = (-0.10, 0.45), x_m: float = 0.50,
                size_m: float = 0.04, spacing_m: float = 0.01) -> np.ndarray:
    """A square bar of points along y at (x_m, z_m): an overhead obstacle [m]."""
    ys = np.arange(y_range_m[0], y_range_m[1], spacing_m)
    s = np.arange(-size_m / 2, size_m / 2 + 1e-9, spacing_m)
    X, Y, Z = np.meshgrid(s + x_m, ys, s + z_m)
    return np.column_stack([X.ravel(), Y.ravel(), Z.ravel()]).astype(np.float32)


def top_grasp(obj: PathObject, pregrasp_m: float = 0.10, tilt_rad: float = 0.0) -> PathGrasp:
    """A grasp from above on the object's axis: X_E along the axis, Z_E down (tilted by ``tilt_rad`` about
    X_E), TCP at the object's centre."""
    T = obj.T_base_object.to_matrix()
    x = T[:3, 2].copy()
    x[2] = 0.0
    x /= np.linalg.norm(x)
    if x[0] < 0:  # keep X_E pointing away from the robot side, like the waiting posture's -y
        x = -x
    z = np.array([0.0, 0.0, -1.0])
    y = np.cross(z, x)
    R = np.column_stack([x, y, z])
    c, s = math.cos(tilt_rad), math.sin(tilt_rad)
    R = R @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    return PathGrasp(T_base_tcp=Pose.from_matrix(make_T(R, T[:3, 3])), pregrasp_distance_m=pregrasp_m,
                     opening_m=0.09, pattern="horizontal")


def scenario_request(objects: list[PathObject], target_id: str, catalogue: Catalogue,
                     extra_points: np.ndarray | None = None, **kw) -> PathRequest:
    """A request at the waiting posture: the scene cloud (+ ``extra_points``), a top grasp on the target."""
    cloud = scene_cloud(objects, catalogue)
    if extra_points is not None:
        cloud = np.vstack([cloud, extra_points]).astype(np.float32)
    target = next(o for o in objects if o.object_id == target_id)
    kw.setdefault("grasps", [top_grasp(target)])
    return PathRequest(q_current_rad=tuple(float(x) for x in Q_WAIT), cloud=cloud, objects=objects,
                       target_id=target_id, **kw)


def route_blockers(req, cfg: PathConfig, rng: np.random.Generator, every_route: bool) -> np.ndarray | None:
    """4 cm cubes of cloud points around the palm 20-70 % along the direct waiting -> pre-grasp leg of each
    of the first four IK branches (and, with ``every_route``, along each sub-target -> pre-grasp leg of the
    least-phi_s branch, so no route of the paper's method is left), each placed where the waiting posture,
    the least-phi_s pre-grasp and its approach stay free (None if none can be placed in 20 tries a leg)."""
    cat = default_catalogue(None)
    g = req.grasps[0]
    _, T_pre, a = grasp_frames(g)
    branches = ik_branches(T_pre, Q_WAIT)
    b, q_pre, _ = branches[0]
    s = np.arange(-0.02, 0.0201, 0.01)
    cube = np.stack(np.meshgrid(s, s, s), axis=-1).reshape(-1, 3)
    legs = [(Q_WAIT, q) for _, q, _ in branches[:4]]
    if every_route:
        vias = resolve(req, cfg.sub_targets, cfg.T_base_place.to_matrix(), Q_WAIT, cat).vias
        legs += [(v.q, q_pre) for v in vias]
    cloud, placed = np.asarray(req.cloud), []
    for q0, q1 in legs:
        for _ in range(20):
            T = dh_flange_poses(q0 + float(rng.uniform(0.2, 0.7)) * (q1 - q0))
            c = T[:3, 3] + 0.03 * T[:3, 2]  # the palm's centre (a cube at the TCP fits between the fingers)
            blob = (cube + c).astype(np.float32)
            world = build_world(np.vstack([cloud, *placed, blob]), req.objects, req.target_id, cat, cfg)
            transit = transit_checker(world, g.opening_m, cfg)
            if transit.check(q_pre).collides or transit.check(Q_WAIT).collides:
                continue
            seg = line_segment("approach", q_pre, T_pre, a, g.pregrasp_distance_m,
                               approach_checker(world, g.opening_m, cfg), cfg, b)
            if not isinstance(seg, Refusal):
                placed.append(blob)
                break
    return np.vstack(placed) if placed else None
