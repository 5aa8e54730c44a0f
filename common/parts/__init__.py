"""Parts: the object models the cell knows (the paper's primitives and user meshes), their symmetry, and the
catalogue that names them. ``from common.parts import CylinderModel, load_catalogue``."""

from common.parts.catalogue import (
    BUILTIN_CATALOGUE,
    CATALOGUE_ENV,
    DEFAULT_CATALOGUE,
    PART_FILE,
    Catalogue,
    default_catalogue_dir,
    load_catalogue,
    open_catalogue,
    read_part_file,
)
from common.parts.mesh import MESH_SUFFIXES, MeshModel
from common.parts.model import (
    ConvexPiece,
    DegenerateSizeError,
    GraspAxis,
    MeshLoadError,
    MujocoGeom,
    ObjectModel,
    PartGrasp,
    positive,
)
from common.parts.primitives import CylinderModel, SquarePillarModel
from common.parts.spec import SHAPES, model_from_spec, resolve_paths
from common.parts.symmetry import NO_SYMMETRY, Symmetry, canonical_pose

__all__ = ["BUILTIN_CATALOGUE", "CATALOGUE_ENV", "DEFAULT_CATALOGUE", "MESH_SUFFIXES", "NO_SYMMETRY", "PART_FILE",
           "SHAPES", "Catalogue", "ConvexPiece", "CylinderModel", "DegenerateSizeError", "GraspAxis",
           "MeshLoadError", "MeshModel", "MujocoGeom", "ObjectModel", "PartGrasp", "SquarePillarModel", "Symmetry",
           "canonical_pose", "default_catalogue_dir", "load_catalogue", "model_from_spec", "open_catalogue",
           "positive", "read_part_file", "resolve_paths"]
