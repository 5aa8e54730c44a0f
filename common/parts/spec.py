"""A part model from its spec dict (a catalogue entry, or the shared bench format)."""

from __future__ import annotations

from pathlib import Path

from common.errors import GeometryError
from common.parts.mesh import MeshModel
from common.parts.model import GraspAxis, ObjectModel
from common.parts.primitives import CylinderModel, SquarePillarModel
from common.parts.symmetry import Symmetry

__all__ = ["SHAPES", "model_from_spec", "resolve_paths"]

SHAPES = ("cylinder", "square_pillar", "mesh")


def _path(value: object, base_dir: str | Path | None, what: str) -> Path:
    path = Path(str(value))
    if not path.is_absolute():
        if base_dir is None:
            raise GeometryError(f"{what} '{path}' is a relative path and there is no catalogue to resolve it "
                                "against; give an absolute path")
        path = Path(base_dir) / path
    return path.resolve()


def resolve_paths(spec: dict, base_dir: str | Path | None) -> dict:
    """A copy of ``spec`` with its file fields (a mesh's ``file``, ``convex`` pieces and ``grasps``) made
    absolute against ``base_dir`` (the catalogue's directory), so that it means the same in any process and
    working directory."""
    out = dict(spec)
    if out.get("shape") == "mesh":
        out["file"] = str(_path(out.get("file", ""), base_dir, "mesh file"))
        if out.get("convex"):
            out["convex"] = [str(_path(f, base_dir, "convex piece")) for f in out["convex"]]
        if out.get("grasps"):
            out["grasps"] = str(_path(out["grasps"], base_dir, "grasp set"))
    return out


def model_from_spec(
    spec: dict, model_id: str | None = None, base_dir: str | Path | None = None
) -> ObjectModel:
    """Build a model from a spec dict: ``{"shape": "cylinder", "radius_m", "length_m"}``,
    ``{"shape": "square_pillar", "side_m", "length_m"}`` (the shared bench format) or ``{"shape": "mesh",
    "file", "symmetry"?: {"continuous_z", "z_order", "flip"}, "convex"?: [files], "grasps"?: file,
    "grasp_axis"?: {"origin_m", "direction", "span_m"}}``; relative files are read from ``base_dir`` (without
    one they must be absolute)."""
    if not isinstance(spec, dict):
        raise GeometryError(f"model spec must be a dict, got {spec!r}")
    shape = spec.get("shape")
    extra = {"model_id": model_id} if model_id else {}
    try:
        if shape == "cylinder":
            return CylinderModel(spec["radius_m"], spec["length_m"], **extra)
        if shape == "square_pillar":
            return SquarePillarModel(spec["side_m"], spec["length_m"], **extra)
        if shape == "mesh":
            spec = resolve_paths(spec, base_dir)
            sym = spec.get("symmetry")
            if sym is not None:
                extra["symmetry"] = Symmetry(bool(sym.get("continuous_z", False)),
                                             int(sym.get("z_order", 1)), bool(sym.get("flip", False)))
            axis = spec.get("grasp_axis")
            if axis is not None:
                extra["axis"] = GraspAxis(tuple(float(x) for x in axis["origin_m"]),
                                          tuple(float(x) for x in axis["direction"]),
                                          tuple(float(x) for x in axis["span_m"]))
            return MeshModel(spec["file"], convex_files=tuple(spec.get("convex") or ()),
                             grasps_file=spec.get("grasps"), **extra)
    except KeyError as exc:
        raise GeometryError(f"model spec {spec!r} lacks the field {exc.args[0]!r}") from None
    raise GeometryError(f"unknown shape {shape!r} in {spec!r}; valid shapes: {', '.join(SHAPES)}")
