"""Example parts built the way ``binpick part add`` builds them (generated CAD mesh in millimetres, imported,
decomposed, written to a catalogue directory), without a grasp set, for the grasp tests. ``parts``: a
session fixture, the catalogue of a temporary directory with the L-angle and the bracket."""

from __future__ import annotations

import pytest

from common.parts import Catalogue, load_catalogue
from common.parts.decompose import decompose
from common.parts.examples import write_example_stl
from common.parts.importer import import_mesh
from common.parts.store import write_part

PARTS = ("l_angle", "bracket")


def build_parts(root, names=PARTS, grasps=None) -> Catalogue:
    """Write example parts ``names`` into the catalogue directory ``root`` (their grasp sets from
    ``grasps``: name -> list of PartGrasp, else none) and load it."""
    for name in names:
        stl = write_example_stl(name, root / "src" / f"{name}.stl")
        m = import_mesh(stl, "mm")
        write_part(root / "catalogue", name, m.vertices, m.faces, m.symmetry, decompose(m.vertices, m.faces),
                   (grasps or {}).get(name, []), {"extents_mm": (m.extents_m * 1e3).tolist(), "source": str(stl)},
                   force=True)
    return load_catalogue(root / "catalogue")


@pytest.fixture(scope="session")
def parts(tmp_path_factory) -> Catalogue:
    return build_parts(tmp_path_factory.mktemp("parts"))
