"""A user's mesh file made into a part: read (STL, OBJ, PLY, with open3d), checked, scaled to metres and moved
into the model frame. Every problem is a ``PartError`` whose message says in one line what is wrong.

Model frame of an imported part: the origin at its volume centroid, the axes its principal axes of inertia,
z the one along which the part is longest and x the one along which it is shortest, each axis' sign such that
the part's volume is skewed toward its positive side (a canonical choice: the same file gives the same frame).
``T_source_model`` maps model coordinates back into the file's frame and unit.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

from common.errors import GeometryError
from common.parts.model import MeshLoadError
from common.parts.symmetry import NO_SYMMETRY, Symmetry

__all__ = ["UNITS", "ImportedMesh", "PartError", "SizeLimits", "detect_symmetry", "import_mesh", "read_mesh"]

UNITS = {"mm": 1e-3, "cm": 1e-2, "m": 1.0, "in": 0.0254}
MERGE_SHARE = 1e-6  # corners closer than this share of the bounding diagonal are one vertex
SUFFIXES = (".stl", ".obj", ".ply")


class PartError(GeometryError):
    """A mesh that cannot become a part; the message names the file and the problem."""


class SizeLimits(NamedTuple):
    """What a part must fit [m]: the gripper's largest finger gap (its narrowest width must leave room for
    the fingers' clearance) and the bin (its longest extent)."""

    max_grip_width_m: float = 0.09
    max_length_m: float = 0.35
    min_length_m: float = 0.01


class ImportedMesh(NamedTuple):
    """A checked mesh in the model frame: vertices (V, 3) [m], faces (F, 3), ``T_source_model`` (4, 4: model
    -> the file's frame, in the file's unit), extents (3,) [m] along the model axes, volume [m^3], the
    detected symmetry, and the file's unit."""

    vertices: np.ndarray
    faces: np.ndarray
    T_source_model: np.ndarray
    extents_m: np.ndarray
    volume_m3: float
    symmetry: Symmetry
    unit: str


def read_mesh(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3), faces (F, 3)) of an STL, OBJ or PLY file, duplicate vertices merged (an STL stores
    every triangle's corners apart); ``PartError`` for a missing, unreadable, unknown or empty file."""
    import open3d as o3d

    p = Path(path)
    if p.suffix.lower() not in SUFFIXES:
        raise PartError(f"'{p}': unknown mesh format '{p.suffix or '(none)'}'; supported: STL, OBJ, PLY")
    if not p.is_file():
        raise PartError(f"'{p}': no such file")
    try:
        with open(p, "rb") as fh:
            fh.read(1)
    except OSError as exc:
        raise PartError(f"'{p}': cannot be read: {exc.strerror or exc}") from None
    mesh = o3d.io.read_triangle_mesh(str(p))
    if len(mesh.triangles) == 0:
        raise PartError(f"'{p}': holds no triangles (an empty or unreadable {p.suffix[1:].upper()} file)")
    # A CAD export writes each triangle's corners apart, and the copies of one corner can differ in the last
    # digits (a trimesh sample STL: 44-576 edges open when merged exactly, none at 1e-8 of its diagonal): merge
    # corners closer than MERGE_SHARE of the diagonal, far below any feature a cell could see.
    v0 = np.asarray(mesh.vertices)
    if np.isfinite(v0).all():
        mesh.merge_close_vertices(MERGE_SHARE * float(np.linalg.norm(v0.max(axis=0) - v0.min(axis=0))))
    mesh.remove_duplicated_vertices()
    mesh.remove_degenerate_triangles()
    mesh.remove_duplicated_triangles()
    mesh.remove_unreferenced_vertices()
    v, f = np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.triangles, dtype=np.int64)
    if len(f) < 4 or not np.isfinite(v).all():
        raise PartError(f"'{p}': holds {len(f)} usable triangles (a closed solid needs at least 4)")
    return v, f


def _check_closed(v: np.ndarray, f: np.ndarray, name: str) -> None:
    """Watertight (every edge shared by exactly two triangles, consistently oriented), manifold at every
    vertex, and not crossing itself."""
    import open3d as o3d

    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(f))
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    if (counts == 1).any():
        raise PartError(f"'{name}': not watertight: {int((counts == 1).sum())} edges border only one triangle "
                        "(a hole in the surface); close it in CAD and export again")
    if (counts > 2).any() or not mesh.is_edge_manifold(allow_boundary_edges=False):
        raise PartError(f"'{name}': not manifold: {int((counts > 2).sum())} edges are shared by more than two "
                        "triangles")
    if not mesh.is_vertex_manifold():
        raise PartError(f"'{name}': not manifold: surfaces touch at a single vertex")
    if not mesh.is_orientable():
        raise PartError(f"'{name}': its triangles cannot be oriented consistently (a one-sided surface)")
    if mesh.is_self_intersecting():
        raise PartError(f"'{name}': the surface crosses itself; export it as one solid (a union)")


def _mass_properties(v: np.ndarray, f: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Volume, centroid (3,) and the second moment about the centroid (3, 3) of the solid a closed, outward
    oriented mesh bounds (signed tetrahedra from the origin)."""
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    vol6 = np.einsum("ij,ij->i", a, np.cross(b, c))  # 6 x each tetrahedron's signed volume
    volume = vol6.sum() / 6.0
    centroid = (vol6[:, None] * (a + b + c)).sum(axis=0) / (24.0 * volume)
    # the covariance of a tetrahedron (0, a, b, c) about the origin: vol/20 (sum of outer products + s s^T)
    s = a + b + c
    second = (np.einsum("i,ij,ik->jk", vol6, a, a) + np.einsum("i,ij,ik->jk", vol6, b, b)
              + np.einsum("i,ij,ik->jk", vol6, c, c) + np.einsum("i,ij,ik->jk", vol6, s, s)) / 120.0
    return float(volume), centroid, second - volume * np.outer(centroid, centroid)


def _principal_frame(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """(R (3, 3) whose columns are the model axes in the file's frame, centroid (3,), volume)."""
    volume, centroid, cov = _mass_properties(v, f)
    _, vecs = np.linalg.eigh(cov)
    q = (v - centroid) @ vecs
    order = np.argsort(q.max(axis=0) - q.min(axis=0), kind="stable")  # shortest extent first: x, ..., z
    R = vecs[:, order]
    q = q[:, order]
    # sign: toward the side the volume is skewed to (third moment of the vertices, area-weighted poorly but
    # deterministically); ties (symmetric parts) keep eigh's sign
    skew = (q ** 3).sum(axis=0)
    R = R * np.where(skew < -1e-15, -1.0, 1.0)
    if np.linalg.det(R) < 0:
        R[:, 0] = -R[:, 0]
    return R, centroid, volume


def _symmetry_test(v: np.ndarray, f: np.ndarray, tol_m: float, n_samples: int):
    """A function telling whether a rotation R (3, 3) maps the mesh onto itself: samples of its surface moved
    by R lie within ``tol_m`` of the surface (95th percentile)."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(v.astype(np.float32)), o3d.core.Tensor(f.astype(np.uint32)))
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(f))
    pts = np.asarray(mesh.sample_points_uniformly(n_samples, use_triangle_normal=False).points)

    def fits(R: np.ndarray) -> bool:
        d = scene.compute_distance(o3d.core.Tensor((pts @ R.T).astype(np.float32))).numpy()
        return float(np.percentile(d, 95)) < tol_m

    return fits


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def detect_symmetry(v: np.ndarray, f: np.ndarray, tol_m: float = 2.5e-4,
                    n_samples: int = 4000) -> tuple[Symmetry, np.ndarray]:
    """The rotations of the model frame that map the part onto itself: about z by 2 pi / n (n up to 8;
    turns of 1/24 all fitting read as a continuous symmetry), and the half turn about x (end for end). A
    half turn about y but not x makes y the new x: (the symmetry, the rotation (3, 3) of that frame change,
    model axes in the given frame's coordinates)."""
    fits = _symmetry_test(v, f, tol_m, n_samples)
    continuous = all(fits(_rz(2 * math.pi * k / 24)) for k in (1, 5, 7, 11))
    order = 1 if continuous else max((n for n in range(2, 9) if fits(_rz(2 * math.pi / n))), default=1)
    R = np.eye(3)
    flip = fits(np.diag([1.0, -1.0, -1.0]))
    if not flip and fits(np.diag([-1.0, 1.0, -1.0])):
        flip, R = True, _rz(math.pi / 2)  # new x = old y
    if not (continuous or order > 1 or flip):
        return NO_SYMMETRY, R
    return Symmetry(continuous, 1 if continuous else order, flip), R


def import_mesh(path: str | Path, unit: str = "mm", limits: SizeLimits | None = None) -> ImportedMesh:
    """Read, check, scale and frame a user's mesh (see the module doc); ``PartError`` says what is wrong."""
    limits = limits or SizeLimits()
    if unit not in UNITS:
        raise PartError(f"unknown unit '{unit}'; valid: {', '.join(UNITS)}")
    name = str(path)
    try:
        v, f = read_mesh(path)
    except MeshLoadError as exc:
        raise PartError(str(exc)) from None
    _check_closed(v, f, name)
    scale = UNITS[unit]
    vm = v * scale
    volume, _, _ = _mass_properties(vm, f)
    if volume < 0:  # inward-facing triangles: the same solid, turned outward
        f = f[:, ::-1].copy()
        volume = -volume
    if volume < 1e-9:
        raise PartError(f"'{name}': encloses no volume ({volume * 1e9:.2g} mm^3 in {unit}): a flat or degenerate "
                        "mesh")
    R, centroid, volume = _principal_frame(vm, f)
    model = (vm - centroid) @ R
    ext = model.max(axis=0) - model.min(axis=0)
    longest, narrowest = float(ext[2]), float(ext[0])
    if longest > limits.max_length_m:
        raise PartError(f"'{name}': {longest:.3g} m long read in {unit}, larger than the bin allows "
                        f"({limits.max_length_m:.2f} m); is the file in another unit (--unit mm, cm, m or in)?")
    if longest < limits.min_length_m:
        raise PartError(f"'{name}': {longest * 1e3:.3g} mm long in {unit}, smaller than the cell can see and take "
                        f"({limits.min_length_m * 1e3:.0f} mm); is it in another unit than --unit {unit}?")
    if narrowest > limits.max_grip_width_m:
        raise PartError(f"'{name}': {narrowest * 1e3:.0f} mm across at its narrowest, wider than the gripper "
                        f"takes ({limits.max_grip_width_m * 1e3:.0f} mm)")
    symmetry, R_sym = detect_symmetry(model, f)
    model, R = model @ R_sym, R @ R_sym
    ext = model.max(axis=0) - model.min(axis=0)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R / scale, centroid / scale  # model [m] -> the file's frame and unit
    return ImportedMesh(model, f, T, ext, volume, symmetry, unit)
