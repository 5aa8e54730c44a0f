"""Scan sets in the recognition bench's format (``sim/README.md``, "The scan-set format"), made by the simulator.

``generate(kind, seed, sigma_m)`` lays out a seeded scene, lets the sim's physics settle it (``SimCore.reset``),
casts the sim's LRF (``sim.lrf.scan_lines``: ``mj_multiRay``, the robot masked out) from four viewpoints and
returns the arrays of one ``.npz``; ``write`` stores them, ``write_scansets`` names and writes a seed range.

- ``paper``: three cylinders (r 30 mm, L 150 mm): two lying parallel, 15-45 mm apart surface to surface (wider
  than a 12 mm finger), the third across them within +-18 deg of square; the pile's centre, yaw, the pair's
  gap and stagger and the top's offsets are drawn by seed, with the spreads seen between the shared seeds.
- ``clutter``: the same pile (the same seed gives the same cylinders) plus two square pillars (40 x 40 x 150
  mm) lying on a face on the floor, placed at random without overlap, inside a 0.5 x 0.5 m bin with 0.15 m
  walls (the sim's bin walls; their points kept, or dropped with ``walls="drop"``), and 3 % of the points
  uniform outliers in the bin.

Frame: the shared sets are centred on the pile's nominal centre (the bin's centre, on the floor); the sim lays
the pile at x = 0.54 m in front of the robot, so the arrays are the sim's base frame shifted by
``PILE_CENTRE_M`` (``offset_m`` of ``generate``; zero gives the sim's base frame). The viewpoints are the shared
sets' four sensor origins; they are out of the arm's reach, so the sensor is placed there directly, as by the
shared sets' free ray caster (``SCANSET_VIEWPOINTS``; the sim's own viewpoints are not changed). Table points
are dropped by the geom they hit; the rest is subsampled to the shared point count and shuffled.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from common.errors import BinpickError, ConfigError
from common.messages.base import Pose
from common.messages.sim import BoxSpec, LRFSpec, ObjectSpec, ResetRequest, SceneSpec
from common.parts import Catalogue, load_catalogue
from common.se3 import make_T, rot_y, rot_z
from sim.lrf import nod_poses, scan_lines
from sim.scene import CYLINDER, PILLAR
from sim.viewpoints import Viewpoint, look_at
from sim.world import OBJECT_GROUP

__all__ = [
    "KINDS",
    "PILE_CENTRE_M",
    "SCANSET_VIEWPOINTS",
    "WALLS",
    "ScanSet",
    "file_name",
    "generate",
    "layout",
    "parse_seeds",
    "write",
    "write_scansets",
]

KINDS = ("paper", "clutter")
WALLS = ("keep", "drop")
PILE_CENTRE_M = (0.54, 0.0, 0.0)
"""Where the sim lays the pile (base frame); the scan sets' frame has its origin here."""

SCANSET_VIEWPOINTS = (
    Viewpoint(name="front", eye_m=(-0.45, 0.0, 0.35), target_m=(0.0, 0.0, 0.05), sweep_rad=math.radians(50)),
    Viewpoint(name="up", eye_m=(0.0, 0.0, 0.60), target_m=(0.0, 0.0, 0.05), sweep_rad=math.radians(50)),
    Viewpoint(name="left", eye_m=(0.0, 0.45, 0.35), target_m=(0.0, 0.0, 0.05), sweep_rad=math.radians(50)),
    Viewpoint(name="right", eye_m=(0.0, -0.45, 0.35), target_m=(0.0, 0.0, 0.05), sweep_rad=math.radians(50)),
)
"""The shared sets' sensor origins (scan-set frame), aimed at the pile; each sweep nods over the whole bin."""

BIN = BoxSpec(center_xy_m=PILE_CENTRE_M[:2], inner_size_xy_m=(0.50, 0.50), wall_height_m=0.15,
              wall_thickness_m=0.01)
"""The clutter sets' bin: its inside is the outliers' volume (the shared sets' points span +-0.25 m, 0-0.15 m)."""

N_POINTS = {"paper": 9000, "clutter": 12000}
OUTLIER_SHARE = {"paper": 0.0, "clutter": 0.03}
LINES_PER_VIEW = 320
BENCH_IDS = {"cylinder": CYLINDER, "square_pillar": PILLAR}
"""Model ids of the shared format -> catalogue ids."""

_R, _HALF_L, _PILLAR_HALF_SIDE = 0.03, 0.075, 0.02


@dataclass(frozen=True)
class ScanSet:
    """One scene's arrays in the shared format, and how the sim settled it (not written)."""

    points: np.ndarray  # (N, 3) float32 [m]
    origins: np.ndarray  # (N, 3) float32 [m]
    truth_T: np.ndarray  # noqa: N815 (the shared format's key) (K, 4, 4) float64
    truth_model: np.ndarray  # (K,) str
    models: str  # JSON
    sigma_m: float
    settled: bool
    settle_drift_m: float  # largest centre move from the laid-out pose to the settled one [m]
    view_counts: tuple[int, ...]  # scanned points per viewpoint, after the table is removed
    n_outliers: int

    def arrays(self) -> dict[str, np.ndarray]:
        return {"points": self.points, "origins": self.origins, "truth_T": self.truth_T,
                "truth_model": self.truth_model, "models": np.array(self.models),
                "sigma_m": np.array(self.sigma_m, dtype=np.float64)}


def _lying(x: float, y: float, z: float, yaw: float, roll: float) -> np.ndarray:
    """An object lying with its axis horizontal at yaw from +x, turned by roll about its own axis."""
    return make_T(rot_z(yaw) @ rot_y(math.pi / 2) @ rot_z(roll), np.array([x, y, z]))


def _paper_pile(rng: np.random.Generator) -> list[tuple[str, str, np.ndarray]]:
    """The paper's pile in the scan-set frame, a hair above contact (the sim settles it)."""
    c = rng.uniform(-0.02, 0.02, 2)
    yaw = rng.uniform(0.0, math.pi)
    gap = rng.uniform(0.015, 0.045)
    stagger = rng.uniform(-0.0125, 0.0125)
    a, n = np.array([math.cos(yaw), math.sin(yaw)]), np.array([-math.sin(yaw), math.cos(yaw)])
    half = (2 * _R + gap) / 2
    lo = [c + s * half * n + s * stagger / 2 * a for s in (1, -1)]
    top_yaw = yaw + math.pi / 2 + math.radians(rng.uniform(-18.0, 18.0))
    top = c + rng.uniform(-0.02, 0.02) * a + rng.uniform(-0.01, 0.01) * np.array([math.cos(top_yaw),
                                                                                   math.sin(top_yaw)])
    rolls = rng.uniform(0.0, 2 * math.pi, 3)
    return [("cyl_a", "cylinder", _lying(*lo[0], _R + 1e-4, yaw, rolls[0])),
            ("cyl_b", "cylinder", _lying(*lo[1], _R + 1e-4, yaw, rolls[1])),
            ("cyl_top", "cylinder", _lying(*top, 3 * _R + 3e-4, top_yaw, rolls[2]))]


def _segment(T: np.ndarray, k: int = 31) -> np.ndarray:
    """(k, 2) points along a lying object's axis, end to end (its footprint's spine)."""
    s = np.linspace(-_HALF_L, _HALF_L, k)[:, None]
    return T[:2, 3] + s * T[:2, 2]


def _pillars(rng: np.random.Generator, pile: list[tuple[str, str, np.ndarray]], n: int = 2,
             margin_m: float = 0.01, tries: int = 2000) -> list[tuple[str, str, np.ndarray]]:
    """n square pillars lying on a face on the floor, inside the bin, clear of the pile and of each other."""
    half_in = BIN.inner_size_xy_m[0] / 2 - 0.005
    radius = {"cylinder": _R, "square_pillar": _PILLAR_HALF_SIDE}  # footprints as capsules round the spine
    out: list[tuple[str, str, np.ndarray]] = []
    for _ in range(tries):
        if len(out) == n:
            return out
        xy = rng.uniform(-half_in, half_in, 2)
        yaw = rng.uniform(0.0, math.pi)
        T = _lying(xy[0], xy[1], _PILLAR_HALF_SIDE + 1e-4, yaw, rng.integers(4) * math.pi / 2)
        ends = np.abs(xy) + _HALF_L * np.abs([math.cos(yaw), math.sin(yaw)]) \
            + _PILLAR_HALF_SIDE * np.abs([math.sin(yaw), math.cos(yaw)])
        if (ends > half_in).any():
            continue
        seg = _segment(T)
        if all(np.linalg.norm(seg[:, None] - _segment(T2)[None], axis=2).min()
               > _PILLAR_HALF_SIDE + radius[m] + margin_m for _, m, T2 in pile + out):
            out.append((f"pillar_{len(out)}", "square_pillar", T))
    raise BinpickError(f"no room for {n} pillars after {tries} tries (placed {len(out)})")


def layout(kind: str, seed: int) -> list[tuple[str, str, np.ndarray]]:
    """The scene's objects before settling: (name, shared model id, T in the scan-set frame)."""
    if kind not in KINDS:
        raise ConfigError(f"unknown scan-set kind '{kind}'; valid: {', '.join(KINDS)}")
    pile = _paper_pile(np.random.default_rng([seed, 0]))
    if kind == "clutter":
        pile += _pillars(np.random.default_rng([seed, 1]), pile)
    return pile


def _scene(kind: str, seed: int, objects, offset: np.ndarray, lrf: LRFSpec) -> SceneSpec:
    specs = []
    for name, mid, T in objects:
        Ts = T.copy()
        Ts[:3, 3] += offset
        specs.append(ObjectSpec(name=name, model_id=BENCH_IDS[mid], T_base_object=Pose.from_matrix(Ts)))
    return SceneSpec(name=f"scanset_{kind}_{seed}", seed=seed, objects=tuple(specs),
                     bin=BIN if kind == "clutter" else None, dropoff=None, lrf=lrf)


def _models_json(catalogue: Catalogue) -> str:
    return json.dumps({k: catalogue.spec(v) for k, v in BENCH_IDS.items()})


def generate(kind: str, seed: int, sigma_m: float, core=None, n_points: int | None = None,
             lines_per_view: int = LINES_PER_VIEW, offset_m=PILE_CENTRE_M, walls: str = "keep") -> ScanSet:
    """One scene's scan set. ``core``: a ``sim.core.SimCore`` to reuse (made if None); ``n_points``: the
    total point count (default the shared sets': 9000 paper, 12000 clutter); ``walls``: ``keep`` the bin
    walls' points (as the shared README says) or ``drop`` them (as the shared clutter files have it: under
    0.2 % of their points lie on a wall, no more than the outliers put there). Deterministic given the
    arguments."""
    from sim.core import SimCore

    if sigma_m < 0:
        raise ConfigError(f"sigma_m must be >= 0, got {sigma_m}")
    if walls not in WALLS:
        raise ConfigError(f"unknown walls option '{walls}'; valid: {', '.join(WALLS)}")
    objects = layout(kind, seed)
    core = core or SimCore()
    offset = np.asarray(offset_m, dtype=float)
    lrf = LRFSpec(sigma_m=sigma_m, lines_per_view=lines_per_view)
    reply = core.reset(ResetRequest(scene=_scene(kind, seed, objects, offset, lrf)))
    if not reply.ok:
        raise BinpickError(f"scan set {kind} seed {seed}: the sim refused the scene: {reply.reason}")
    w = core.world
    keep_geom = np.array([w.model.geom_group[g] == OBJECT_GROUP
                          or (walls == "keep" and w.geom_owner[g].startswith("bin_"))
                          for g in range(w.model.ngeom)])
    rng = np.random.default_rng([seed, 2])
    pts, ori, counts = [], [], []
    for vp in SCANSET_VIEWPOINTS:
        eye, target = np.add(vp.eye_m, offset), np.add(vp.target_m, offset)
        d = target - eye
        y_hint = np.cross([0.0, 0.0, 1.0], d)
        y_hint = y_hint if np.linalg.norm(y_hint) > 1e-6 else np.array([0.0, 1.0, 0.0])
        poses = nod_poses(look_at(eye, target, y_hint), vp.sweep_rad, lines_per_view)
        s = scan_lines(w.model, w.data, poses, lrf, rng)
        sel = keep_geom[s.geom]
        pts.append(s.points[sel])
        ori.append(s.origins[sel])
        counts.append(int(sel.sum()))
    P, O = np.vstack(pts) - offset, np.vstack(ori) - offset
    n_total = n_points if n_points is not None else N_POINTS[kind]
    n_out = round(OUTLIER_SHARE[kind] * n_total)
    n_scan = n_total - n_out
    if len(P) < n_scan:
        raise BinpickError(f"scan set {kind} seed {seed}: {len(P)} scanned points, {n_scan} needed; "
                           f"raise lines_per_view ({lines_per_view})")
    pick = rng.choice(len(P), n_scan, replace=False)
    P, O = P[pick], O[pick]
    if n_out:
        (cx, cy), (ix, iy) = (0.0, 0.0), BIN.inner_size_xy_m
        lo, hi = np.array([cx - ix / 2, cy - iy / 2, 0.0]), np.array([cx + ix / 2, cy + iy / 2, BIN.wall_height_m])
        eyes = np.array([vp.eye_m for vp in SCANSET_VIEWPOINTS])
        P = np.vstack([P, rng.uniform(lo, hi, (n_out, 3))])
        O = np.vstack([O, eyes[rng.integers(len(eyes), size=n_out)]])
    order = rng.permutation(len(P))
    T0 = np.array([T for _, _, T in objects])
    T = w.object_poses()
    T[:, :3, 3] -= offset
    return ScanSet(points=P[order].astype(np.float32), origins=O[order].astype(np.float32), truth_T=T,
                   truth_model=np.array([m for _, m, _ in objects]), models=_models_json(core.catalogue),
                   sigma_m=float(sigma_m), settled=reply.settled,
                   settle_drift_m=float(np.linalg.norm(T[:, :3, 3] - T0[:, :3, 3], axis=1).max()),
                   view_counts=tuple(counts), n_outliers=n_out)


def write(path: str | Path, scan_set: ScanSet) -> Path:
    """Store one scan set as an uncompressed ``.npz`` (the shared format's keys only)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    np.savez(p, **scan_set.arrays())
    return p


def file_name(kind: str, seed: int, sigma_m: float) -> str:
    """The shared sets' naming: ``<kind>_s<sigma mm>mm_<seed>.npz`` (the bench groups by the part before
    the last ``_``)."""
    return f"{kind}_s{sigma_m * 1000:g}mm_{seed}.npz"


def parse_seeds(text: str) -> range:
    """``A:B`` -> seeds A .. B-1 (a Python range); ``A`` -> just A."""
    try:
        a, _, b = text.partition(":")
        r = range(int(a), int(b) if b else int(a) + 1)
    except ValueError:
        raise ConfigError(f"seeds must be 'A:B' (A .. B-1) or 'A', got '{text}'") from None
    if len(r) == 0 or r.start < 0:
        raise ConfigError(f"seeds '{text}' name no seeds (A:B means A .. B-1, seeds >= 0)")
    return r


def write_scansets(kind: str, seeds: range, sigma_m: float, out_dir: str | Path, walls: str = "keep",
                   catalogue: Catalogue | None = None) -> list[tuple[Path, ScanSet]]:
    """Generate and write one file per seed into out_dir; (path, scan set) per seed."""
    from sim.core import SimCore

    core = SimCore(catalogue=catalogue or load_catalogue())
    out = []
    for seed in seeds:
        s = generate(kind, seed, sigma_m, core=core, walls=walls)
        out.append((write(Path(out_dir) / file_name(kind, seed, sigma_m), s), s))
    return out
