"""A catalogue directory on disk: one directory a part, written atomically (a part is complete or absent).

    DIR/NAME/part.json       {"format": 1, "name", "spec": {"shape": "mesh", "file": "mesh.stl", "symmetry",
                              "convex": ["convex/00.stl", ...], "grasps": "grasps.json"}, "info": {...}}
    DIR/NAME/mesh.stl        the mesh in metres, model frame (``common.parts.importer``)
    DIR/NAME/convex/NN.stl   its convex pieces (``common.parts.decompose``), same frame
    DIR/NAME/grasps.json     {"grasps": [{"T_object_tcp": 4x4, "width_m", "quality"}, ...]} best first
    DIR/NAME/preview.png     a picture of the part with its grasps

``load_catalogue(DIR)`` reads it (``common.parts.catalogue``). Files are relative to the part's directory.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from pathlib import Path
from typing import NamedTuple

import numpy as np

from common.errors import GeometryError
from common.parts.catalogue import PART_FILE, read_part_file
from common.parts.model import ConvexPiece, PartGrasp
from common.parts.symmetry import Symmetry

__all__ = ["NAME_PATTERN", "PartSummary", "check_name", "list_parts", "remove_part", "write_part"]

NAME_PATTERN = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,47}$")
FORMAT = 1


class PartSummary(NamedTuple):
    """What ``binpick part list`` shows of a part."""

    name: str
    path: Path
    extents_mm: tuple[float, float, float]
    n_pieces: int
    n_grasps: int
    symmetry: str
    source: str


def check_name(name: str) -> str:
    if not NAME_PATTERN.match(name):
        raise GeometryError(f"part name '{name}' must start with a letter and hold only letters, digits and '_' "
                            "(at most 48)")
    return name


def _write_stl(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    import open3d as o3d

    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.asarray(vertices, dtype=float)),
                                     o3d.utility.Vector3iVector(np.asarray(faces, dtype=np.int32)))
    mesh.compute_triangle_normals()
    if not o3d.io.write_triangle_mesh(str(path), mesh):
        raise OSError(f"could not write '{path}'")


def _symmetry_json(s: Symmetry) -> dict:
    return {"continuous_z": bool(s.continuous_z), "z_order": int(s.z_order), "flip": bool(s.flip)}


def write_part(catalogue_dir: str | Path, name: str, vertices: np.ndarray, faces: np.ndarray, symmetry: Symmetry,
               pieces: list[ConvexPiece], grasps: list[PartGrasp], info: dict, preview_png: bytes | None = None,
               force: bool = False) -> Path:
    """Write part ``name`` into ``catalogue_dir`` (created if needed) and return its directory. Everything is
    written into a temporary directory beside it and renamed into place, so a failure leaves nothing
    half-written; an existing part is replaced only with ``force``."""
    root = Path(catalogue_dir).expanduser().resolve()
    check_name(name)
    dest = root / name
    if dest.exists() and not force:
        raise GeometryError(f"a part named '{name}' exists already in {root}; use --force to replace it")
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{name}.", dir=root))
    try:
        _write_stl(tmp / "mesh.stl", vertices, faces)
        (tmp / "convex").mkdir()
        convex = []
        for k, piece in enumerate(pieces):
            _write_stl(tmp / "convex" / f"{k:02d}.stl", piece.vertices, piece.faces)
            convex.append(f"convex/{k:02d}.stl")
        (tmp / "grasps.json").write_text(json.dumps({"grasps": [
            {"T_object_tcp": np.asarray(g.T_object_tcp, dtype=float).round(9).tolist(),
             "width_m": round(float(g.width_m), 6), "quality": round(float(g.quality), 4)} for g in grasps]}))
        if preview_png is not None:
            (tmp / "preview.png").write_bytes(preview_png)
        spec = {"shape": "mesh", "file": "mesh.stl", "symmetry": _symmetry_json(symmetry), "convex": convex,
                "grasps": "grasps.json"}
        (tmp / PART_FILE).write_text(json.dumps({"format": FORMAT, "name": name, "spec": spec, "info": info},
                                                indent=2))
        os.chmod(tmp, 0o755)
        old = None
        if dest.exists():  # replace: move the old one aside first, so that dest is never missing for long
            old = Path(tempfile.mkdtemp(prefix=f".{name}.old.", dir=root))
            os.rename(dest, old / name)
        os.rename(tmp, dest)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return dest


def list_parts(catalogue_dir: str | Path) -> list[PartSummary]:
    """The parts of a catalogue directory, by name (an absent directory holds none)."""
    root = Path(catalogue_dir).expanduser().resolve()
    if not root.is_dir():
        return []
    out = []
    for d in sorted(p for p in root.iterdir() if (p / PART_FILE).is_file()):
        part = read_part_file(d)
        info, spec = part.get("info", {}), part["spec"]
        sym = spec.get("symmetry") or {}
        sym_text = ("continuous about z" if sym.get("continuous_z") else
                    f"{sym.get('z_order')}-fold about z" if sym.get("z_order", 1) > 1 else "") + \
                   (" + end for end" if sym.get("flip") else "")
        grasps_file = d / spec["grasps"] if spec.get("grasps") else None
        n_grasps = len(json.loads(grasps_file.read_text())["grasps"]) if grasps_file and grasps_file.is_file() else 0
        out.append(PartSummary(part["name"], d, tuple(float(x) for x in info.get("extents_mm", (0, 0, 0))),
                               len(spec.get("convex") or ()), n_grasps, sym_text.strip(" +") or "none",
                               str(info.get("source", ""))))
    return out


def remove_part(catalogue_dir: str | Path, name: str) -> Path:
    """Delete part ``name`` (its whole directory); ``GeometryError`` if there is none."""
    root = Path(catalogue_dir).expanduser().resolve()
    check_name(name)
    dest = root / name
    if not (dest / PART_FILE).is_file():
        known = ", ".join(p.name for p in list_parts(root)) or "none"
        raise GeometryError(f"no part named '{name}' in {root}; parts: {known}")
    shutil.rmtree(dest)
    return dest
