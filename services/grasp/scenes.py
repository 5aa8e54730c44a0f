"""Grasp requests from scenes, for tests and the bench: objects placed by hand (their cloud sampled from the
models), and recognition scan sets in the bench format (``sim.scanset``, the format in ``sim/README.md``,
truth poses as fitted objects, moved in front of the robot). Lengths [m].
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from common.messages.base import Pose
from common.messages.grasp import GraspObject, GraspOptions, GraspRequest
from common.messages.sim import BoxSpec
from common.parts import Catalogue, MeshModel, ObjectModel, load_catalogue
from common.se3 import make_T, rot_y, rot_z, transform_points

__all__ = ["BENCH_MODELS", "bench_requests", "lying", "mesh_requests", "on_table", "request", "sampled_cloud",
           "standing"]

BENCH_MODELS = {"cylinder": {"shape": "cylinder", "radius_m": 0.03, "length_m": 0.15},
                "square_pillar": {"shape": "square_pillar", "side_m": 0.04, "length_m": 0.15}}
"""The paper's objects, in the shared bench spec format."""

BENCH_OFFSET_M = (0.54, 0.0, 0.0)
"""The shared scans are centred on the base origin; the paper's pile lies at x = 540 mm."""


def lying(x: float, y: float, z: float, yaw_rad: float = 0.0) -> np.ndarray:
    """T_base_object of an object lying with its axis horizontal, along base x turned by ``yaw_rad``."""
    return make_T(rot_z(yaw_rad) @ rot_y(np.pi / 2), np.array([x, y, z]))


def standing(x: float, y: float, z: float, yaw_rad: float = 0.0) -> np.ndarray:
    """T_base_object of an object standing upright, turned by ``yaw_rad`` about its axis."""
    return make_T(rot_z(yaw_rad), np.array([x, y, z]))


def on_table(model: ObjectModel, T_base_object: np.ndarray, table_z_m: float = 0.0) -> np.ndarray:
    """``T_base_object`` lowered or raised until the model's lowest point (a mesh's lowest vertex, else
    the lowest corner of its half-extent box) rests on the table top."""
    T = np.array(T_base_object, dtype=float)
    if isinstance(model, MeshModel):
        pts = model.vertices
    else:
        pts = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * model.half_extents_m
    T[2, 3] = table_z_m - (pts @ T[:3, :3].T)[:, 2].min()
    return T


def sampled_cloud(objects: list[tuple[str, str, np.ndarray]], models: dict[str, dict],
                  spacing_m: float = 0.004, seed: int = 0) -> np.ndarray:
    """The surfaces of ``objects`` (id, model id, T_base_object) sampled at ``spacing_m`` (N, 3)."""
    cat = Catalogue.from_specs(models)
    parts = [transform_points(T, cat.get(mid).sample_surface(spacing_m, seed)[0]) for _, mid, T in objects]
    return np.vstack(parts) if parts else np.zeros((0, 3))


def request(target: str, objects: list[tuple[str, str, np.ndarray]], cloud: np.ndarray | None = None,
            models: dict[str, dict] | None = None, bin: BoxSpec | None = None, **options) -> GraspRequest:
    """A request on ``target`` among ``objects``; the cloud defaults to their sampled surfaces."""
    models = models or BENCH_MODELS
    if cloud is None:
        cloud = sampled_cloud(objects, models)
    objs = [GraspObject(object_id=i, model_id=m, T_base_object=Pose.from_matrix(T)) for i, m, T in objects]
    return GraspRequest(target_id=target, objects=objs, cloud=cloud, models=models, bin=bin,
                        options=GraspOptions(**options))


def bench_requests(path: str | Path, **options) -> list[GraspRequest]:
    """One request per object of a shared scan set, the truth poses as the fitted objects."""
    d = np.load(path, allow_pickle=False)
    off = np.asarray(BENCH_OFFSET_M)
    models = json.loads(str(d["models"]))
    objects = []
    for k, (T, mid) in enumerate(zip(d["truth_T"], d["truth_model"], strict=True)):
        T = np.array(T, dtype=float)
        T[:3, 3] += off
        objects.append((f"{mid}_{k}", str(mid), T))
    cloud = d["points"].astype(float) + off
    box = None
    if Path(path).name.startswith("clutter"):  # the scan sets' bin: walls at the cloud's extent
        lo, hi = cloud[:, :2].min(axis=0), cloud[:, :2].max(axis=0)
        box = BoxSpec(center_xy_m=tuple((lo + hi) / 2), inner_size_xy_m=tuple(hi - lo - 0.01),
                      wall_height_m=float(cloud[:, 2].max()), wall_thickness_m=0.01)
    return [request(oid, objects, cloud, models, box, **options) for oid, _, _ in objects]


def mesh_requests(catalogue_dir: str | Path, n_poses: int = 4, **options) -> dict[str, list[GraspRequest]]:
    """Per mesh part of a catalogue directory (``mesh_<name>``) and for the paper's cylinder alike
    (``mesh_ref_cylinder``): the part alone on the table in front of the robot, lying along base x turned
    by 0.4 k rad about the vertical and k quarter turns about its own long axis (k < ``n_poses``), the cloud
    sampled from its surface."""
    cat = load_catalogue(catalogue_dir)
    names = [m for m in cat.ids if isinstance(cat.get(m), MeshModel)]
    specs = {m: cat.spec(m) for m in names} | {"cylinder": BENCH_MODELS["cylinder"]}
    out: dict[str, list[GraspRequest]] = {}
    for name in ["cylinder", *names]:
        model = Catalogue.from_specs({name: specs[name]}).get(name)
        for k in range(n_poses):
            T = on_table(model, lying(0.54, 0.0, 0.0, 0.4 * k) @ make_T(rot_z(k * np.pi / 2)))
            objs = [("t", name, T)]
            out.setdefault(f"mesh_{'ref_' if name == 'cylinder' else ''}{name}", []).append(
                request("t", objs, models={name: specs[name]}, **options))
    return out
