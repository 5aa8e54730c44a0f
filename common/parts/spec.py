"""A part model from its spec dict (a catalogue entry, or the shared bench format)."""

from __future__ import annotations

from pathlib import Path

from common.errors import GeometryError
from common.parts.mesh import MeshModel
from common.parts.model import ObjectModel
from common.parts.primitives import CylinderModel, SquarePillarModel
from common.parts.symmetry import Symmetry

__all__ = ["SHAPES", "model_from_spec"]

SHAPES = ("cylinder", "square_pillar", "mesh")


def model_from_spec(
    spec: dict, model_id: str | None = None, base_dir: str | Path | None = None
) -> ObjectModel:
    """Build a model from a spec dict: ``{"shape": "cylinder", "radius_m", "length_m"}``,
    ``{"shape": "square_pillar", "side_m", "length_m"}`` (the shared bench format) or
    ``{"shape": "mesh", "file", "symmetry"?: {"continuous_z", "z_order", "flip"}}``; a relative mesh
    ``file`` is read from ``base_dir``."""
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
            path = Path(spec["file"])
            if not path.is_absolute() and base_dir is not None:
                path = Path(base_dir) / path
            sym = spec.get("symmetry")
            if sym is not None:
                extra["symmetry"] = Symmetry(bool(sym.get("continuous_z", False)),
                                             int(sym.get("z_order", 1)), bool(sym.get("flip", False)))
            return MeshModel(str(path), **extra)
    except KeyError as exc:
        raise GeometryError(f"model spec {spec!r} lacks the field {exc.args[0]!r}") from None
    raise GeometryError(f"unknown shape {shape!r} in {spec!r}; valid shapes: {', '.join(SHAPES)}")
