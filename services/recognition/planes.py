"""Environment planes (phase 1b): the table or bin floor and the bin walls, whether or not the floor is among
the points. A plane is environment when its largest connected piece of inliers facing one way is larger than
any model, bounds the scene (hardly anything behind it) and fits a box layout with the planes taken before
it. A thin wall seen from both sides (a sensor outside the bin, above the walls) has two faces: the inner one
bounds the scene and is environment; the outer one, just behind it and facing the other way, is removed
with it but is no environment (objects inside the bin are in front of the inner face, behind the outer one).

All lengths in metres, base frame.
"""

from __future__ import annotations

import numpy as np
import open3d as o3d

from services.recognition.config import PreprocessConfig
from services.recognition.nn import Index

__all__ = ["environment_planes", "fits_layout", "ransac_plane"]

_FACING = 0.85  # |cos| of a point's normal to a plane for it to be on that plane's face


def _wall_m(dist_m: float) -> float:
    """The thickest wall whose outer face counts as the back of its inner face [m]."""
    return max(3 * dist_m, 0.02)


def ransac_plane(points: np.ndarray, normals: np.ndarray, dist_m: float, rng: np.random.Generator,
                 n_hyp: int = 200, n_score: int = 1500) -> np.ndarray:
    """The plane (a, b, c, d), unit normal toward the side seen, with the most points within ``dist_m`` [m].
    Hypotheses are the tangent planes of random points (their estimated normals, facing their sensors), so a
    wall holding a sixth of the points is hit dozens of times where random triplets would rarely be all on
    it; scored on a subset, refit by least squares on the inliers facing the hypothesis' way (one face of a
    thin wall seen from both sides, not a plane halfway between its faces)."""
    pick = rng.integers(0, len(points), size=n_hyp)
    n, d = normals[pick], -np.einsum("ij,ij->i", normals[pick], points[pick])
    sub = points[rng.choice(len(points), min(n_score, len(points)), replace=False)]
    best = int((np.abs(sub @ n.T + d) < dist_m).sum(axis=0).argmax())
    plane = np.append(n[best], d[best])
    for _ in range(2):
        sel = (np.abs(points @ plane[:3] + plane[3]) < dist_m) & (normals @ plane[:3] > _FACING)
        inl = points[sel]
        if len(inl) < 3:
            break
        c = inl.mean(axis=0)
        normal = np.linalg.eigh((inl - c).T @ (inl - c))[1][:, 0]
        normal = normal if normal @ plane[:3] >= 0 else -normal
        plane = np.append(normal, -normal @ c)
    return plane


def _piece(points: np.ndarray, inl: np.ndarray, voxel_m: float) -> np.ndarray:
    """The largest connected piece of ``points[inl]`` on a thinned copy (at most ~4000 points, spread
    evenly): coplanar faces of separate objects must not add up to a table."""
    thin_m = voxel_m * max(1.0, float(np.sqrt(len(inl) / 4000)))
    key = np.floor(points[inl] / thin_m).astype(np.int64)
    key -= key.min(axis=0)
    _, first = np.unique((key[:, 0] * (key[:, 1].max() + 1) + key[:, 1]) * (key[:, 2].max() + 1) + key[:, 2],
                         return_index=True)
    inl = inl[np.sort(first)]
    labels = np.asarray(o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points[inl]))
                        .cluster_dbscan(eps=3.0 * thin_m, min_points=3))
    if labels.max() < 0:
        return inl[:0]
    return inl[labels == np.bincount(labels[labels >= 0]).argmax()]


def environment_planes(points: np.ndarray, normals: np.ndarray, cfg: PreprocessConfig,
                       model_extents: tuple[float, float], seed: int, toward: np.ndarray,
                       ) -> tuple[list[tuple[np.ndarray, np.ndarray]], list[np.ndarray]]:
    """Environment planes (a, b, c, d), normal toward the side the sensors saw, with their footprints, and
    the back faces of those that are thin walls seen from both sides (planes to remove, no environment).
    ``toward``: the mean sensor position (which of two parallel planes is the farther)."""
    planes: list[tuple[np.ndarray, np.ndarray]] = []
    backs: list[np.ndarray] = []
    keep = np.ones(len(points), bool)
    alive = np.ones(len(points), bool)  # not in an accepted plane's (wide) band
    rng = np.random.default_rng(seed)
    rejected = 0
    for _ in range(cfg.plane_max_count + 10):
        idx = np.flatnonzero(keep)
        if len(idx) < cfg.plane_min_points or len(planes) >= cfg.plane_max_count or rejected >= 8:
            break
        rejected += 1  # reset when the plane is taken
        plane = ransac_plane(points[idx], normals[idx], cfg.plane_dist_m, rng)
        raw = idx[np.abs(points[idx] @ plane[:3] + plane[3]) < cfg.plane_dist_m]
        if len(raw) < cfg.plane_min_points:
            break  # RANSAC's best plane is small: no table or wall is left
        # its face: not the objects' surfaces crossing the band, nor a wall's other face
        inl = raw[normals[raw] @ plane[:3] > _FACING]
        keep[inl] = False  # not searched again (the crossing surfaces stay: they may belong to a wall)
        if len(inl) < cfg.plane_min_points // 2:
            continue  # mostly surfaces crossing the band: no table or wall
        # the wall's other face, if it is a thin wall seen from both sides: just behind, facing the other way
        s_all = points @ plane[:3] + plane[3]
        behind = np.flatnonzero(alive & (s_all < 0) & (s_all > -_wall_m(cfg.plane_dist_m) - cfg.plane_dist_m)
                                & (normals @ plane[:3] < -_FACING))
        piece = _piece(points, np.concatenate([inl, behind]), cfg.voxel_m)  # both faces: sparse ones connect
        if len(piece) < 3:
            continue
        q = points[piece] - points[piece].mean(axis=0)
        _, _, vt = np.linalg.svd(q, full_matrices=False)
        ext = np.percentile(q @ vt[:2].T, 97, axis=0) - np.percentile(q @ vt[:2].T, 3, axis=0)
        if not (ext[0] > cfg.plane_extent_factor * model_extents[0]
                and ext[1] > cfg.plane_width_factor * model_extents[1]):
            continue
        on_back = np.isin(piece, behind)
        foot, back = points[piece[~on_back]], _fit_back(points[piece[on_back]], plane, cfg.plane_min_points // 10)
        if len(foot) < 3:
            continue
        env, other = plane, None
        if back is not None:  # a thin wall seen from both sides: the face the scene is in front of is environment
            env, other = (plane, back) if _scene_in_front(points[alive], plane, foot, cfg.plane_dist_m) else (
                back, plane)
            if env is back:
                foot = points[piece[on_back]]
        if fits_layout(env, foot, planes, toward) and _bounds_scene(points[alive], env, foot, cfg.plane_dist_m):
            rejected = 0
            planes.append((env, foot))
            if other is not None:
                backs.append(other)
            for pl in [env] + ([other] if other is not None else []):
                dist = np.abs(points @ pl[:3] + pl[3])
                keep[dist < cfg.plane_dist_m] = False
                alive[dist < 3 * cfg.plane_dist_m] = False  # its noisy fringe does not count in later tests
    return planes, backs


def _fit_back(q: np.ndarray, plane: np.ndarray, min_points: int, tol_deg: float = 12.0) -> np.ndarray | None:
    """The plane through a wall's back-face points ``q`` (normal away from ``plane``'s side, within
    ``tol_deg`` of antiparallel), or None when they are fewer than ``min_points``."""
    if len(q) < min_points:
        return None
    c = q.mean(axis=0)
    normal = np.linalg.eigh((q - c).T @ (q - c))[1][:, 0]
    normal = normal if normal @ plane[:3] <= 0 else -normal
    if normal @ plane[:3] > -np.cos(np.radians(tol_deg)):
        return None
    return np.append(normal, -normal @ c)


def _scene_in_front(points: np.ndarray, plane: np.ndarray, foot: np.ndarray, dist_m: float,
                    reach_m: float = 0.03) -> bool:
    """Are more of ``points`` over the footprint (any distance) in front of the plane than behind it and its
    back face? The inner face of a bin wall has the bin in front; its outer face has the bin behind."""
    s = points @ plane[:3] + plane[3]
    sel = (s > dist_m) | (s < -_wall_m(dist_m) - dist_m)
    q, s = points[sel], s[sel]
    _, d = Index(foot).nearest(q - np.outer(s, plane[:3]))
    over = d < reach_m
    return int((over & (s > 0)).sum()) >= int((over & (s < 0)).sum())


def fits_layout(plane: np.ndarray, foot: np.ndarray, accepted: list[tuple[np.ndarray, np.ndarray]],
                toward: np.ndarray, tol_deg: float = 12.0) -> bool:
    """A cell is a table (or bin floor) and walls standing on it, facing each other: with every environment
    plane taken before, a new one (normal toward the sensors, footprint ``foot``) is perpendicular (a wall
    on the floor, or the next wall), or antiparallel with each in front of the other (opposite walls), or
    parallel and farther from the sensors (the table under a bin). A plane across the tops of a pile lies
    nearer than the floor; a wall's outer face lies behind its inner face. Without the floor among the
    points, the first plane may be a wall: the rules hold between walls alike."""
    sin_tol, cos_tol = np.sin(np.radians(tol_deg)), np.cos(np.radians(tol_deg))
    centre = foot.mean(axis=0)
    for base, base_foot in accepted:
        c = float(plane[:3] @ base[:3])
        if abs(c) < sin_tol:
            continue
        if c > cos_tol and toward @ plane[:3] + plane[3] > toward @ base[:3] + base[3]:
            continue
        if c < -cos_tol and centre @ base[:3] + base[3] > 0 and base_foot.mean(axis=0) @ plane[:3] + plane[3] > 0:
            continue
        return False
    return True


def _bounds_scene(points: np.ndarray, plane: np.ndarray, foot: np.ndarray, dist_m: float,
                  depth_m: float = 0.15, reach_m: float = 0.03) -> bool:
    """Is the plane (normal toward the sensors) a boundary of the scene where it lies: hardly any points
    behind it (past a wall's thickness, within ``depth_m``) over its footprint, compared with in front?
    Coplanar faces of objects in a pile have the pile on both sides."""
    s = points @ plane[:3] + plane[3]
    sides = []
    index = None
    for sel in ((s > dist_m) & (s < depth_m), (s < -_wall_m(dist_m)) & (s > -depth_m)):
        q = points[sel]
        if len(q) == 0:
            sides.append(0)
            continue
        if index is None:  # built once for both sides
            index = Index(foot)
        _, d = index.nearest(q - np.outer(q @ plane[:3] + plane[3], plane[:3]))
        sides.append(int((d < reach_m).sum()))
    front, behind = sides
    return behind <= 30 + 0.2 * front
