"""The baseline: Open3D's standard global registration recipe — FPFH features, RANSAC on feature matches,
point-to-plane ICP refinement — run greedily over instances (fit, remove the explained points, repeat).

Same preprocessing inputs as ours (the merged cloud with sensor origins); one model cloud per model id.
"""

from __future__ import annotations

import numpy as np
import open3d as o3d

from common.parts import model_from_spec

__all__ = ["fpfh_ransac"]

_reg = o3d.pipelines.registration


def _prep(pc: o3d.geometry.PointCloud, voxel: float) -> tuple[o3d.geometry.PointCloud, object]:
    pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2.5 * voxel, max_nn=30))
    f = _reg.compute_fpfh_feature(pc, o3d.geometry.KDTreeSearchParamHybrid(radius=5 * voxel, max_nn=100))
    return pc, f


def fpfh_ransac(points: np.ndarray, origins: np.ndarray, models: dict[str, dict], seed: int = 0,
                voxel_m: float = 0.005, max_instances: int = 8, min_fitness: float = 0.35,
                inlier_m: float = 0.006) -> list[tuple[str, np.ndarray, float]]:
    """Detections (model id, T_base_object, e [mm] as RMS of ICP inliers) of every model, greedy."""
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)  # RANSAC's fallback notices
    o3d.utility.random.seed(seed)
    scene = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, float)))
    scene = scene.voxel_down_sample(voxel_m)
    scene, _ = scene.remove_radius_outlier(4, 2 * voxel_m)
    scene.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2.5 * voxel_m, max_nn=30))
    c = np.asarray(scene.points).mean(axis=0)
    scene.orient_normals_towards_camera_location(c + np.array([0, 0, 1.0]))
    srcs = {}
    for mid, spec in models.items():
        p, _n = model_from_spec(spec, mid).sample_surface(voxel_m, 0)
        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p))
        srcs[mid] = _prep(pc, voxel_m)
    out: list[tuple[str, np.ndarray, float]] = []
    remaining = np.ones(len(scene.points), bool)
    for _ in range(max_instances):
        idx = np.flatnonzero(remaining)
        if len(idx) < 100:
            break
        tgt, tf = _prep(scene.select_by_index(idx.tolist()), voxel_m)
        best = None
        for mid, (src, sf) in srcs.items():
            r = _reg.registration_ransac_based_on_feature_matching(
                src, tgt, sf, tf, True, 3 * voxel_m, _reg.TransformationEstimationPointToPoint(False), 3,
                [_reg.CorrespondenceCheckerBasedOnEdgeLength(0.9),
                 _reg.CorrespondenceCheckerBasedOnDistance(3 * voxel_m)],
                _reg.RANSACConvergenceCriteria(100000, 0.999))
            r = _reg.registration_icp(src, tgt, 2 * voxel_m, r.transformation,
                                      _reg.TransformationEstimationPointToPlane())
            n_in = r.fitness * len(src.points)
            if best is None or n_in > best[0]:
                best = (n_in, mid, r)
        n_in, mid, r = best
        src = srcs[mid][0]
        if r.fitness < min_fitness * 0.5:
            break
        T = np.asarray(r.transformation).copy()
        moved = np.asarray(src.points) @ T[:3, :3].T + T[:3, 3]
        kd = o3d.geometry.KDTreeFlann(o3d.geometry.PointCloud(o3d.utility.Vector3dVector(moved)))
        tp = np.asarray(scene.points)
        expl = np.array([kd.search_knn_vector_3d(tp[i], 1)[2][0] < inlier_m ** 2 for i in idx])
        if expl.sum() < 60:
            break
        remaining[idx[expl]] = False
        out.append((mid, T, float(r.inlier_rmse * 1000)))
    out.sort(key=lambda d: -d[1][2, 3])
    return out
