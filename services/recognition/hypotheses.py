"""Pose hypotheses that do not rely on luck: axis seeds from the measured normals.

Every model lies along its z axis (the model-frame convention). Offsetting each measured point inward along
its normal by the model's inradius r_in (cylinder: r; pillar: side/2) maps the points of one object onto a
thin set around its axis: a line for a cylinder, a strip of the face width for a pillar. Local PCA of these
offset points gives the axis direction, a refit over the points near that line gives the axis line, the
extent of its support along the line gives the centre (or, when an end is hidden, the centre a half-length
in from each seen end), and the measured normals around the axis give the roll for models without
continuous symmetry. ``random_starts`` gives the paper's multi-start poses.
"""

from __future__ import annotations

import numpy as np

from services.recognition.nn import Index, row_norms

__all__ = ["AxisModelInfo", "axis_seeds", "farthest_points", "frame_from_axis", "random_starts"]


class AxisModelInfo:
    """What the seeder needs of a model: inradius, lateral spread of offset points, half-length [m]."""

    def __init__(self, model, spacing_m: float = 0.004):
        hx, hy, hz = model.half_extents_m
        self.r_in = float(min(hx, hy))
        self.half_len = float(hz)
        p, n = model.sample_surface(spacing_m, 0)
        side = np.abs(np.asarray(n)[:, 2]) < 0.3
        a = np.asarray(p)[side] - self.r_in * np.asarray(n)[side]
        self.spread = float(np.percentile(np.hypot(a[:, 0], a[:, 1]), 95)) if side.any() else self.r_in
        sym = model.symmetry
        self.roll_order = 0 if sym.continuous_z else max(1, int(sym.z_order))


def farthest_points(points: np.ndarray, n: int, rng: np.random.Generator, spacing_m: float = 0.0,
                    n_max: int = 0) -> np.ndarray:
    """Indices by farthest-point sampling (first point random): ``n`` of them, then more while some point is
    farther than ``spacing_m`` [m] from every pick, up to ``n_max`` — so that large scenes get as dense a
    covering as small ones."""
    if len(points) == 0:
        return np.zeros(0, np.int64)
    n_max = min(max(n, n_max), len(points))
    out = [int(rng.integers(len(points)))]
    d = row_norms(points - points[out[0]])  # distance to the nearest pick so far [m]
    while len(out) < n_max:
        i = int(d.argmax())
        if len(out) >= n and d[i] <= spacing_m:
            break
        out.append(i)
        d = np.minimum(d, row_norms(points - points[i]))
    return np.asarray(out, np.int64)


def frame_from_axis(z: np.ndarray, x_hint: np.ndarray | None = None) -> np.ndarray:
    """Rotation with third column ``z`` and first column as near ``x_hint`` as possible."""
    z = z / np.linalg.norm(z)
    if x_hint is None or abs(float(np.dot(x_hint, z))) > 0.99 * np.linalg.norm(x_hint):
        x_hint = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
    x = x_hint - np.dot(x_hint, z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _rolls(info: AxisModelInfo, R: np.ndarray, normals: np.ndarray) -> list[np.ndarray]:
    """Candidate rotations about the axis: the dominant measured normal direction (mod 2 pi / order)."""
    if info.roll_order == 0:
        return [R]
    z = R[:, 2]
    nn = normals - np.outer(normals @ z, z)
    ok = row_norms(nn) > 0.5
    if info.roll_order == 1 or ok.sum() < 5:
        order = max(info.roll_order, 1)
        n_try = 8 if order == 1 else 2
        step = 2 * np.pi / order / n_try
        return [R @ _rz(k * step) for k in range(n_try)]
    ang = np.arctan2(nn[ok] @ R[:, 1], nn[ok] @ R[:, 0])
    m = info.roll_order
    phi = np.arctan2(np.sin(m * ang).sum(), np.cos(m * ang).sum()) / m
    return [R @ _rz(phi)]


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def axis_seeds(points: np.ndarray, normals: np.ndarray, info: AxisModelInfo, n_seeds: int,
               rng: np.random.Generator, lateral_noise_m: float = 0.006, spacing_m: float = 0.0,
               max_seeds: int = 0, max_flatness: float = 0.6, end_variants: bool = False) -> list[np.ndarray]:
    """Hypotheses ``T_base_object`` for one model from the search cloud (points, outward normals) [m]:
    ``n_seeds`` seed points, more (up to ``max_seeds``) until they are ``spacing_m`` [m] apart. A seed's
    offset neighbourhood must be elongated: second PCA variance at most ``max_flatness`` of the first
    (lenient: clutter nearby rounds it; verification rejects what is not an object). ``end_variants``:
    see ``_poses``."""
    if len(points) < 10:
        return []
    A = points - info.r_in * normals
    tol = info.spread + lateral_noise_m
    radius = max(0.6 * info.half_len, 1.5 * tol)
    # PCA neighbourhoods on a thinned copy, so that a neighbour cap cannot shrink them on dense surfaces
    cells = np.floor(A / (radius / 6)).astype(np.int64)
    cells -= cells.min(axis=0)
    cell_ids = np.ravel_multi_index(cells.T, cells.max(axis=0) + 1)  # (np.unique over rows is 6x slower)
    first = np.sort(np.unique(cell_ids, return_index=True)[1])  # the first point of each cell
    thin, thin_n = A[first], normals[first]
    index = Index(thin)
    seeds = farthest_points(points, n_seeds, rng, spacing_m, max_seeds)
    nb, _ = index.radius(A[seeds], radius, 256)
    out: list[np.ndarray] = []
    lines: list[tuple[np.ndarray, np.ndarray]] = []
    cos8 = np.cos(np.radians(8))
    for s, row in zip(seeds, nb, strict=False):
        row = row[row >= 0]
        if len(row) < 10:
            continue
        for d, from_normals in _directions(thin[row], thin_n[row], max_flatness):
            # refit on the offset points near the line through this seed's own offset point
            rel = thin - A[s]
            t = rel @ d
            near = (row_norms(rel - np.outer(t, d)) < tol) & (np.abs(t) < 2 * info.half_len)
            if near.sum() < 10:
                continue
            a_near, n_near = thin[near], thin_n[near]
            c = a_near.mean(axis=0)
            if from_normals:  # the axis is normal to the surface normals around it
                d = np.linalg.eigh(n_near.T @ n_near)[1][:, 0]
            else:
                d = np.linalg.eigh((a_near - c).T @ (a_near - c))[1][:, 2]
            if d[2] < 0 or (d[2] == 0 and d[0] < 0):
                d = -d
            if any(_same_line(c, d, c2, d2, cos8) for c2, d2 in lines):
                continue
            lines.append((c, d))
            out += _poses(info, c, d, a_near, n_near, end_variants)
    return out


def _same_line(c: np.ndarray, d: np.ndarray, c2: np.ndarray, d2: np.ndarray, cos_max: float) -> bool:
    """Is the line (c2, d2) the line through ``c`` along the unit ``d``: parallel within ``cos_max``, its point
    within 20 mm along and 6 mm across it?"""
    if abs(float(d @ d2)) <= cos_max:
        return False
    offset = c - c2
    along = float(offset @ d)
    return abs(along) < 0.02 and float(offset @ offset) - along * along < 0.006**2


def _directions(a: np.ndarray, n: np.ndarray, max_flatness: float) -> list[tuple[np.ndarray, bool]]:
    """Axis directions from one neighbourhood: the long direction of the offset points (when elongated),
    and the direction normal to the measured normals (when they span two directions, as on a cylinder or
    across two faces of a pillar; robust to a patch cut short by occlusion). Flag: from the normals."""
    out = []
    q = a - a.mean(axis=0)
    w, v = np.linalg.eigh(q.T @ q)
    if w[1] <= max_flatness * w[2]:
        out.append((v[:, 2], False))
    wn, vn = np.linalg.eigh(n.T @ n)
    if wn[1] > 0.15 * wn[2] and wn[0] < 0.3 * wn[1]:
        if not out or abs(float(vn[:, 0] @ out[0][0])) < np.cos(np.radians(10)):
            out.append((vn[:, 0], True))
    return out


def _poses(info: AxisModelInfo, c: np.ndarray, d: np.ndarray, a: np.ndarray, n: np.ndarray,
           end_variants: bool = False) -> list[np.ndarray]:
    """Poses on the axis line (c, d): centred on the support's extent (with ``end_variants``, also a
    half-length in from each seen end when the support is shorter than the model; by default the fine
    stage's axial search finds the place along the axis instead); rolls from the normals ``n``."""
    t = (a - c) @ d
    lo, hi = np.percentile(t, [1, 99])
    centres = [c + 0.5 * (lo + hi) * d]
    if end_variants and hi - lo < 1.8 * info.half_len:
        centres += [c + (lo + info.half_len) * d, c + (hi - info.half_len) * d]
    out = []
    for Rr in _rolls(info, frame_from_axis(d), n):
        for ctr in centres:
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = Rr, ctr
            out.append(T)
    return out


def random_starts(points: np.ndarray, n: int, rng: np.random.Generator) -> list[np.ndarray]:
    """The paper's multi-start: ``n`` poses at random measured points with uniformly random rotations."""
    out = []
    for i in rng.integers(0, len(points), size=n) if len(points) else []:
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        w, x, y, z = q
        R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                      [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                      [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, points[i]
        out.append(T)
    return out
