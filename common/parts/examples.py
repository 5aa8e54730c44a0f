"""Example parts a user might bring, generated as CAD exports would be: watertight triangle meshes in
millimetres, in a frame of their own (not the model frame), written as STL. ``binpick part examples -o DIR``
writes them; ``binpick part add`` takes them like any user file.

The shapes are built with manifold3d (robust mesh booleans; open3d has none): a hex bolt (head and shaft), an
L-angle, a T-pipe fitting (two hollow tubes), a bracket with a hole (a plate bent at a right angle, a hole
through its base). Sizes are those of small machine parts a two-finger hand with a 100 mm stroke can take.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

__all__ = ["EXAMPLES", "example_mesh", "write_example_stl"]


def _manifold():
    from manifold3d import Manifold

    return Manifold


def _hex_bolt():
    """M16 x 60 hex bolt: a 24 mm across-flats head 10 mm high on a 16 mm shaft 60 mm long."""
    M = _manifold()
    head = M.cylinder(10.0, 24.0 / math.sqrt(3), 24.0 / math.sqrt(3), 6)  # a 6-sided prism: the hexagon
    shaft = M.cylinder(60.0, 8.0, 8.0, 48).translate((0.0, 0.0, -60.0 + 0.01))
    return head + shaft


def _l_angle():
    """An L-angle (equal-leg angle iron) 40 x 40 x 5 mm, 90 mm long."""
    M = _manifold()
    leg_a = M.cube((40.0, 5.0, 90.0))
    leg_b = M.cube((5.0, 40.0, 90.0))
    return leg_a + leg_b


def _t_pipe():
    """A T-pipe fitting: a 34 mm tube 100 mm long with a branch 50 mm out of its side, 4 mm walls."""
    M = _manifold()
    run = M.cylinder(100.0, 17.0, 17.0, 48, center=True)
    branch = M.cylinder(50.0, 17.0, 17.0, 48).rotate((-90.0, 0.0, 0.0))
    bore_run = M.cylinder(102.0, 13.0, 13.0, 48, center=True)
    bore_branch = M.cylinder(52.0, 13.0, 13.0, 48).rotate((-90.0, 0.0, 0.0))
    return (run + branch) - (bore_run + bore_branch)


def _bracket():
    """A bracket: a 60 x 40 x 6 mm base plate with a 12 mm hole and a 40 x 45 x 6 mm upright at one end."""
    M = _manifold()
    base = M.cube((60.0, 40.0, 6.0))
    upright = M.cube((6.0, 40.0, 45.0))
    hole = M.cylinder(10.0, 6.0, 6.0, 32).translate((35.0, 20.0, -2.0))
    return (base + upright) - hole


EXAMPLES: dict[str, Callable] = {"hex_bolt": _hex_bolt, "l_angle": _l_angle, "t_pipe": _t_pipe,
                                 "bracket": _bracket}


def example_mesh(name: str) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3) [mm], faces (F, 3)) of example ``name`` in its own CAD frame; KeyError lists names."""
    if name not in EXAMPLES:
        raise KeyError(f"unknown example part '{name}'; examples: {', '.join(EXAMPLES)}")
    mesh = EXAMPLES[name]().to_mesh()
    return np.asarray(mesh.vert_properties, dtype=float)[:, :3], np.asarray(mesh.tri_verts, dtype=np.int64)


def write_example_stl(name: str, path: str | Path) -> Path:
    """Write example ``name`` as a binary STL in millimetres; the path written."""
    import open3d as o3d

    v, f = example_mesh(name)
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(f))
    mesh.compute_triangle_normals()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not o3d.io.write_triangle_mesh(str(path), mesh):
        raise OSError(f"could not write '{path}'")
    return path
