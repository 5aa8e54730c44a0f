"""The hand on a mesh part, in the part's model frame: what the finger pads touch as the fingers close along
Y_E (ray casting on the mesh, open3d), whether the palm and the LRF housing stay out of the part along the
approach (the part's convex pieces), and how far the palm keeps from it. Shared by the grasp set's sampler
(``antipodal``) and the grasp search's widths on a mesh target (``candidates``).

The pads: the inner face of each finger, grown by the margin, is a grid of rays (``pad_step_m`` apart) cast
toward the closing line from just beyond the fully open finger's outer face. A finger closing from any
opening stops at the first of its rays' hits: the side's contact, at ``reach`` from the TCP along its own
side (+Y_E for the left finger, -Y_E for the right). A ray whose first hit leaves the part started inside
it: the part fills the finger's place from there outward (the side's ``limit``: a finger whose outer face,
grown, passes it enters the part). The rays that hit within ``contact_tol_m`` of the contact are the contact
patch: its mean normal's angle to the closing line is the friction test; its area (rays x grid cell) and
flatness (the length of the mean of its unit normals: 1 for a flat patch) rate the contact.

The palm and the LRF housing, grown by the margin and stretched back along -Z_E beyond the part (every
approach, however long, passes there; the fingers' own sweep lies in the palm's and in their grasp-time
place), are tested against each convex piece: separated on the box's three axes or the piece's face
normals (numpy, batched), surely hit when a vertex of the piece lies in the box or the box's centre in the
piece, else python-fcl decides (the pairs only edge-edge axes separate): exact, the pieces' shape.
Lengths [m], angles [rad].
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np

from common.collision.hand_cloud import hand_at, swept_hand
from common.parts import ConvexPiece
from common.robot import GRIPPER, TCP_OFFSET_M

__all__ = ["Pads", "PartShape", "fingers_clear", "hand_in_part", "pads", "palm_room", "part_shape"]

_UNIT_AREA = 1e-12  # triangles smaller than this [m^2] carry no normal
_CHUNK = 2048  # (pose, box) pairs per separating-axis block
_DEEP_M = 0.003  # a ray up the finger meeting the part this near the contact's reach: the part is there [m]
_SURFACE_POINTS = 40_000  # points on the surface for ``fingers_clear`` (~0.6 mm apart on the example parts)


class PartShape(NamedTuple):
    """A part's geometry for the hand checks, model frame: ``scene`` (open3d RaycastingScene of the mesh),
    ``normals`` (F, 3) outward unit normals of its triangles, ``pieces`` ((V, 3) unique vertices, (F, 4)
    face planes n, d) per convex piece, the same as python-fcl objects ``fcl_pieces``, with their bounding
    spheres ``piece_centre`` (M, 3), ``piece_radius``
    (M,), the volume centroid ``centre_m`` (3,), ``radius_m`` the bounding radius about the origin and the
    surface ``area_m2``, ``vertices`` (V, 3) and ``triangles`` (F, 3), and ``surface`` (3, S): points on
    it (columns), area-weighted, about ``_SURFACE_POINTS`` of them but at least 0.5 mm apart (``fingers_clear``)."""

    scene: object
    normals: np.ndarray
    pieces: tuple[tuple[np.ndarray, np.ndarray], ...]
    fcl_pieces: tuple
    piece_centre: np.ndarray
    piece_radius: np.ndarray
    centre_m: np.ndarray
    radius_m: float
    area_m2: float
    vertices: np.ndarray
    triangles: np.ndarray
    surface: np.ndarray


def part_shape(model) -> PartShape:
    """The ``PartShape`` of a model with a triangle mesh (``vertices`` (V, 3) [m], ``triangles`` or
    ``faces`` (F, 3)) and ``convex_pieces`` (``ConvexPiece`` values; none: its convex hull), cached per model
    object (a model that cannot be hashed is measured anew each time)."""
    try:
        return _cached_shape(model)
    except TypeError as exc:  # e.g. a NamedTuple holding arrays
        if "unhashable" not in str(exc):
            raise
        return _shape(model)


@lru_cache(maxsize=32)
def _cached_shape(model) -> PartShape:
    return _shape(model)


def _shape(model) -> PartShape:
    import fcl
    import open3d as o3d

    v = np.asarray(model.vertices, dtype=float)
    f = np.asarray(model.triangles if hasattr(model, "triangles") else model.faces, dtype=np.int64)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    cr = np.cross(b - a, c - a)
    length = np.linalg.norm(cr, axis=1)
    normals = cr / np.maximum(length, _UNIT_AREA)[:, None]
    vol6 = np.einsum("ij,ij->i", a, np.cross(b, c))  # 6 x the signed tetrahedra from the origin
    centre = (vol6[:, None] * (a + b + c)).sum(axis=0) / (4.0 * vol6.sum())
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(v.astype(np.float32)), o3d.core.Tensor(f.astype(np.uint32)))
    pieces, objects, pc, pr = [], [], [], []
    hull = None
    given = tuple(getattr(model, "convex_pieces", ()) or ())
    if not given:  # none given: the mesh's convex hull, on the safe side
        mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(f))
        hv, _ = mesh.compute_convex_hull()
        hull = (ConvexPiece.from_hull(np.asarray(hv.vertices), np.asarray(hv.triangles)),)
    for piece in hull or given:
        pv = np.unique(np.asarray(piece.vertices, dtype=float).round(9), axis=0)
        lo, hi = pv.min(axis=0), pv.max(axis=0)
        pieces.append((pv, np.asarray(piece.planes, dtype=float)))
        pf = np.asarray(piece.faces, dtype=np.int64)
        objects.append(fcl.CollisionObject(fcl.Convex(np.asarray(piece.vertices, dtype=float), len(pf), np.column_stack(
            [np.full(len(pf), 3), pf]).ravel()), fcl.Transform()))
        pc.append((lo + hi) / 2)
        pr.append(float(np.linalg.norm(pv - (lo + hi) / 2, axis=1).max()))
    area = length / 2
    rng = np.random.default_rng(0)
    n_s = int(min(_SURFACE_POINTS, area.sum() / 0.0005 ** 2))
    idx = rng.choice(len(f), size=n_s, p=area / area.sum())
    u, w = rng.random(n_s), rng.random(n_s)
    out = u + w > 1
    u[out], w[out] = 1 - u[out], 1 - w[out]
    surface = a[idx] + u[:, None] * (b[idx] - a[idx]) + w[:, None] * (c[idx] - a[idx])
    return PartShape(scene, normals, tuple(pieces), tuple(objects), np.array(pc).reshape(-1, 3), np.array(pr),
                     centre, float(np.linalg.norm(v, axis=1).max()), float(area.sum()), v, f,
                     np.ascontiguousarray(surface.T))


def _grid(lo: float, hi: float, step: float) -> np.ndarray:
    """Values over [lo, hi] (lo <= 0 <= hi): multiples of ``step`` and both ends (so the TCP's own line is
    one of the rays)."""
    return np.unique(np.concatenate([-np.arange(0.0, -lo, step), np.arange(0.0, hi, step), [lo, hi]]))


def _cast(shape: PartShape, rays: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """First hits of rays (R, 6) float32 (origin, unit direction): distance (R,) [m] (inf: none), the hit
    triangle's outward normal dotted with the ray (R,) (< 0: the ray enters the part, > 0: it leaves it) and
    the triangle's index (-1: none)."""
    import open3d as o3d

    ans = shape.scene.cast_rays(o3d.core.Tensor(rays))
    t = ans["t_hit"].numpy().astype(float)
    hit = np.isfinite(t)
    pid = np.where(hit, ans["primitive_ids"].numpy().astype(np.int64), -1)
    facing = np.zeros(len(t))
    facing[hit] = np.einsum("ij,ij->i", shape.normals[pid[hit]], rays[hit, 3:])
    return t, facing, pid


def _rays(T: np.ndarray, local_o: np.ndarray, local_d: np.ndarray) -> np.ndarray:
    """Rays (N * C, 6) float32 of the poses ``T`` (N, 4, 4): origins ``local_o`` (C, 3) and directions
    ``local_d`` (C, 3) given in the TCP frame."""
    Rt = T[:, :3, :3].astype(np.float32).transpose(0, 2, 1)
    out = np.empty((len(T), len(local_o), 6), dtype=np.float32)
    out[..., :3] = local_o.astype(np.float32) @ Rt + T[:, None, :3, 3].astype(np.float32)  # matmul: 6x einsum's
    out[..., 3:] = local_d.astype(np.float32) @ Rt
    return out.reshape(-1, 6)


class Pads(NamedTuple):
    """Per pose (N,) and side (2: left +Y_E, right -Y_E): ``reach`` [m] of the contact from the TCP along
    the side (-inf: no contact), ``limit`` [m] from which the part fills the finger's place (inf: nowhere),
    ``angle`` [rad] of the contact patch's mean normal to the side's direction, its ``area`` [m^2] and
    ``flatness`` in [0, 1], and ``deep`` whether the part reaches up the finger's own face past the
    fingertip's ``inset_m`` near the contact (within ``_DEEP_M`` of its reach)."""

    reach: np.ndarray
    limit: np.ndarray
    angle: np.ndarray
    area: np.ndarray
    flatness: np.ndarray
    deep: np.ndarray

    def width(self) -> np.ndarray:
        """(N,) [m]: the gap the fingers need, centred on the TCP (twice the larger reach)."""
        return 2 * self.reach.max(axis=1)


def pads(shape: PartShape, T: np.ndarray, margin_m: float, step_m: float, tol_m: float, inset_m: float = 0.0,
         block: int = 1024) -> Pads:
    """The finger pads at TCP poses ``T`` (N, 4, 4), model frame (see the module doc), ``block`` poses'
    rays at a time; ``inset_m`` [m]: how far up the finger's own face from its tip the part must reach
    (``Pads.deep``)."""
    T = np.asarray(T, dtype=float).reshape(-1, 4, 4)
    parts = [_pads(shape, T[a:a + block], margin_m, step_m, tol_m, inset_m) for a in range(0, len(T), block)]
    if not parts:
        return Pads(*(np.zeros((0, 2)) for _ in Pads._fields))
    return Pads(*(np.concatenate(f) for f in zip(*parts, strict=True)))


def _pads(shape: PartShape, T: np.ndarray, margin_m: float, step_m: float, tol_m: float, inset_m: float) -> Pads:
    g = GRIPPER
    n = len(T)
    hx = g.finger_width / 2 + margin_m
    tip = g.palm_depth + g.finger_length - TCP_OFFSET_M  # the fingertip on Z_E
    xs = _grid(-hx, hx, step_m)
    zs = np.union1d(_grid(g.palm_depth - TCP_OFFSET_M - margin_m, tip + margin_m, step_m), [tip - inset_m])
    X, Z = (a.ravel() for a in np.meshgrid(xs, zs, indexing="ij"))
    # the finger's own face from ``inset_m`` short of its tip up: the part must reach there (a sliver under
    # the fingertip, or under the margin round it, is lost to a pose error that size)
    up_face = np.tile((np.abs(X) <= g.finger_width / 2 + 1e-9) & (Z <= tip - inset_m + 1e-9), 2)
    C = len(X)
    y0 = g.max_opening / 2 + g.finger_thickness + margin_m
    # per side (left +Y_E, right -Y_E): origins beyond the fully open finger's outer face, over its inner
    # face, rays toward the closing line
    local_o = np.concatenate([np.column_stack([X, np.full(C, s * y0), Z]) for s in (1.0, -1.0)])
    local_d = np.concatenate([np.tile([0.0, -s, 0.0], (C, 1)) for s in (1.0, -1.0)])
    rays = _rays(T, local_o, local_d)
    dist, facing, pid = _cast(shape, rays)
    limit_d = np.where(facing > 0, dist, np.inf)  # the first hit leaves the part: it started inside
    blocked = np.flatnonzero(np.isfinite(limit_d))
    if len(blocked):  # past the material the finger cannot be in: the next surface it meets
        again = rays[blocked].copy()
        again[:, :3] += ((dist[blocked] + 1e-5)[:, None] * again[:, 3:]).astype(np.float32)
        d2, f2, p2 = _cast(shape, again)
        dist[blocked], facing[blocked], pid[blocked] = dist[blocked] + 1e-5 + d2, f2, p2
    entry = facing < 0
    r = np.where(entry, y0 - dist, -np.inf).reshape(n, 2, C)  # reach of each ray's hit along its side
    reach = r.max(axis=2)
    limit = np.where(np.isfinite(limit_d), y0 - limit_d, np.inf).reshape(n, 2, C).min(axis=2)
    patch = np.flatnonzero(entry & (r >= reach[:, :, None] - tol_m).ravel())
    group = patch // C  # (pose, side) of each patch ray
    count = np.bincount(group, minlength=2 * n).reshape(n, 2)
    nrm = shape.normals[pid[patch]]
    mean = np.stack([np.bincount(group, nrm[:, j], minlength=2 * n) for j in range(3)], axis=1).reshape(n, 2, 3)
    mean = mean / np.maximum(count, 1)[..., None]  # (an empty bincount is integer)
    length = np.linalg.norm(mean, axis=2)
    toward = np.einsum("nsj,nj->ns", mean, T[:, :3, 1]) * np.array([1.0, -1.0]) / np.maximum(length, 1e-12)
    angle = np.where(count > 0, np.arccos(np.clip(toward, -1.0, 1.0)), np.pi)
    cell = step_m * step_m  # the grid's cell (the end rows' a little smaller)
    deep = (entry & (r >= reach[:, :, None] - _DEEP_M).ravel() & np.tile(up_face, n)).reshape(n, 2, C).any(axis=2)
    return Pads(reach, limit, angle, count * cell, np.where(count > 0, length, 0.0), deep)


@lru_cache(maxsize=8)
def _columns(margin_m: float, length_m: float) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    """The palm and the LRF housing grown by ``margin_m`` and stretched ``length_m`` back along -Z_E:
    names, centres (K, 3), halves (K, 3) in the TCP frame."""
    hand = swept_hand(hand_at(GRIPPER.max_opening, True, margin_m), length_m)
    k = [i for i, name in enumerate(hand.names) if not name.startswith("finger")]
    return tuple(hand.names[i] for i in k), hand.centres[k], hand.halves[k]


def hand_in_part(shape: PartShape, T: np.ndarray, margin_m: float) -> tuple[np.ndarray, tuple[str, ...]]:
    """Which of the palm and the LRF housing, swept along the approach, enter the part's convex pieces at
    TCP poses ``T`` (N, 4, 4), model frame: (N, K) bool and the K names (see the module doc)."""
    import fcl

    T = np.asarray(T, dtype=float).reshape(-1, 4, 4)
    names, cen, half = _columns(float(margin_m), round(2 * shape.radius_m + 0.01, 3))
    R, t = T[:, :3, :3], T[:, :3, 3]
    c = t[:, None, :] + np.einsum("nij,kj->nki", R, cen)  # (N, K, 3) box centres
    hit = np.zeros((len(T), len(names)), dtype=bool)
    boxes = [fcl.CollisionObject(fcl.Box(*(2 * h)), fcl.Transform()) for h in half]
    req = fcl.CollisionRequest()
    for (V, planes), obj, pc, pr in zip(shape.pieces, shape.fcl_pieces, shape.piece_centre, shape.piece_radius,
                                        strict=True):
        local = np.einsum("nkj,nji->nki", pc - c, R)  # the piece's sphere centre in each box's frame
        near = np.linalg.norm(np.maximum(np.abs(local) - half, 0.0), axis=2) <= pr
        pairs = np.nonzero(near & ~hit)
        for a in range(0, len(pairs[0]), _CHUNK):  # (pose, box) pairs a block at a time: (P, V, 3) arrays
            ii, kk = pairs[0][a:a + _CHUNK], pairs[1][a:a + _CHUNK]
            h, cc = half[kk], c[ii, kk]  # (P, 3)
            Vl = np.einsum("pvj,pji->pvi", V[None] - cc[:, None, :], R[ii])  # the piece in the box frame
            sep = ((Vl.min(axis=1) > h) | (Vl.max(axis=1) < -h)).any(axis=1)
            nl = np.einsum("fj,pji->pfi", planes[:, :3], R[ii])  # its face normals in the box frame
            low = np.einsum("fj,pj->pf", planes[:, :3], cc) - np.einsum("pfi,pi->pf", np.abs(nl), h)
            sep |= (low > planes[None, :, 3] + 1e-12).any(axis=1)
            # sure: a vertex of the piece in the box, or the box's centre in the piece; else fcl decides
            sure = ~sep & ((np.abs(Vl) <= h[:, None, :]).all(axis=2).any(axis=1)
                           | (cc @ planes[:, :3].T <= planes[:, 3]).all(axis=1))
            hit[ii[sure], kk[sure]] = True
            for i, k in zip(ii[~sep & ~sure].tolist(), kk[~sep & ~sure].tolist(), strict=True):
                boxes[k].setTransform(fcl.Transform(R[i], c[i, k]))
                hit[i, k] = fcl.collide(boxes[k], obj, req, fcl.CollisionResult()) > 0
    return hit, names


def palm_room(shape: PartShape, T: np.ndarray, step_m: float = 0.015) -> np.ndarray:
    """(N,) [m]: how far the part lies in front of the palm's face along Z_E at TCP poses ``T`` (rays over
    the face ``step_m`` apart; inf when none meets the part)."""
    T = np.asarray(T, dtype=float).reshape(-1, 4, 4)
    if len(T) == 0:
        return np.zeros(0)
    hand = hand_at(GRIPPER.max_opening, True, 0.0)
    k = hand.names.index("palm")
    hx, hy = hand.halves[k, 0], hand.halves[k, 1]
    X, Y = (a.ravel() for a in np.meshgrid(_grid(-hx, hx, step_m), _grid(-hy, hy, step_m), indexing="ij"))
    local_o = np.column_stack([X, Y, np.full(len(X), hand.centres[k, 2] + hand.halves[k, 2])])
    dist, _, _ = _cast(shape, _rays(T, local_o, np.tile([0.0, 0.0, 1.0], (len(X), 1))))
    return dist.reshape(len(T), -1).min(axis=1)


def fingers_clear(shape: PartShape, T: np.ndarray, width_m: float, margin_m: float, clearance_m: float) -> bool:
    """Whether no surface point of the part lies where a finger is, grown by ``margin_m``, at any opening
    from ``width_m`` plus ``clearance_m`` each side to full, at the TCP pose ``T`` (4, 4), model frame (the
    pads' rays, ``pad_step_m`` apart, can miss a sliver of the part between them; these points lie ~0.6 mm
    apart). The part's own contact faces, within half the clearance of the contacts, are left out."""
    g = GRIPPER
    R, t = np.asarray(T[:3, :3], dtype=float), np.asarray(T[:3, 3], dtype=float)
    L = R.T @ shape.surface - (R.T @ t)[:, None]  # (3, S): the points in the TCP frame, row-wise tests
    hx = g.finger_width / 2 + margin_m
    z_lo, z_hi = g.palm_depth - TCP_OFFSET_M - margin_m, g.palm_depth + g.finger_length - TCP_OFFSET_M + margin_m
    y_in = width_m / 2 + clearance_m / 2
    y_out = g.max_opening / 2 + g.finger_thickness + margin_m
    ay = np.abs(L[1])
    return not np.any((np.abs(L[0]) <= hx) & (L[2] >= z_lo) & (L[2] <= z_hi) & (ay >= y_in) & (ay <= y_out))
