"""Parts: the object models the cell knows (the paper's primitives and user meshes), their symmetry, and the
catalogue that names them. ``from common.parts import CylinderModel, load_catalogue``."""

from common.parts.catalogue import DEFAULT_CATALOGUE, Catalogue, load_catalogue
from common.parts.mesh import MESH_SUFFIXES, MeshModel
from common.parts.model import DegenerateSizeError, GraspAxis, MeshLoadError, MujocoGeom, ObjectModel, positive
from common.parts.primitives import CylinderModel, SquarePillarModel
from common.parts.spec import SHAPES, model_from_spec
from common.parts.symmetry import NO_SYMMETRY, Symmetry, canonical_pose

__all__ = ["DEFAULT_CATALOGUE", "MESH_SUFFIXES", "NO_SYMMETRY", "SHAPES", "Catalogue", "CylinderModel",
           "DegenerateSizeError", "GraspAxis", "MeshLoadError", "MeshModel", "MujocoGeom", "ObjectModel",
           "SquarePillarModel", "Symmetry", "canonical_pose", "load_catalogue", "model_from_spec", "positive"]
