"""Mesh parts for the tests, made as a user would add them: an example part's STL (``common.parts.examples``),
imported, decomposed with CoACD and written into a catalogue directory the test owns (``store.write_part``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from common.parts import Catalogue, load_catalogue
from common.parts.decompose import decompose
from common.parts.examples import write_example_stl
from common.parts.importer import import_mesh
from common.parts.store import write_part
from common.se3 import make_T


def make_catalogue(root: str | Path, names: tuple[str, ...] = ("l_angle",)) -> Catalogue:
    """A catalogue directory under ``root`` with the example parts ``names`` (the l_angle decomposes in
    about 0.5 s, the bracket in 3 s), loaded."""
    root = Path(root)
    for name in names:
        stl = write_example_stl(name, root / "src" / f"{name}.stl")
        m = import_mesh(stl, "mm")
        write_part(root / "parts", name, m.vertices, m.faces, m.symmetry, decompose(m.vertices, m.faces), grasps=[],
                   info={"extents_mm": (m.extents_m * 1e3).tolist(), "source": str(stl)})
    return load_catalogue(root / "parts")


L_THICKNESS_M = 0.005  # the example L-angle: 40 x 40 x 5 mm, 90 mm long (common.parts.examples)


def l_angle_legs(model) -> tuple[np.ndarray, np.ndarray]:
    """The outward unit normals (a, b) of the example L-angle's two leg outer faces, model frame: the
    importer puts an equal-leg angle's corner on -x and its legs at +-45 deg about x, long axis z. Checked
    against the mesh (each is a face holding at least 4 vertices)."""
    s = 1.0 / np.sqrt(2.0)
    legs = np.array([-s, s, 0.0]), np.array([-s, -s, 0.0])
    for n in legs:
        h = model.vertices @ n
        assert np.count_nonzero(h > h.max() - 1e-6) >= 4, "not an outer face of the L-angle"
    return legs


def lying_on_leg(model, xyz: tuple[float, float, float], table_z_m: float = 0.0) -> np.ndarray:
    """T_base_object of the example L-angle lying on its first leg's outer face (``l_angle_legs``) on the
    table, long axis along base x, the other leg upright with its outer face towards +y; ``xyz``: x, y of
    the object and its height above resting (z)."""
    a, b = l_angle_legs(model)
    R = np.column_stack([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]) @ np.array([a, b, [0.0, 0.0, 1.0]])
    z = table_z_m - float((model.vertices @ R.T)[:, 2].min()) + xyz[2]
    return make_T(R, np.array([xyz[0], xyz[1], z]))


def l_angle_regions(model, n: int = 20, clear_m: float = 0.009, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Points (n, 3) in the model frame inside the L-angle's bounding box: (in its concavity, at least
    ``clear_m`` from the solid; inside a leg, 1 mm deep or more), by the mesh's signed distance."""
    h = np.asarray(model.half_extents_m)
    q = np.random.default_rng(seed).uniform(-h, h, (20 * n, 3))
    sd = model.signed_distance(q)
    free, solid = q[sd > clear_m][:n], q[sd < -0.001][:n]
    assert len(free) == len(solid) == n
    return free, solid
