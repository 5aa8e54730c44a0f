"""The turns a fit of a part of any shape is refitted from (half and quarter turns about its model axes,
modulo its symmetry), and the signed-distance grid that answers "deep inside?" for such a part."""

from __future__ import annotations

import numpy as np
import pytest

from common.parts import load_catalogue
from common.parts.examples import write_example_stl
from common.parts.importer import import_mesh
from common.parts.store import write_part
from common.parts.symmetry import Symmetry
from services.recognition.score import symmetry_rotations
from services.recognition.sdf_grid import SDFGrid
from services.recognition.turns import axis_turns


@pytest.mark.parametrize(("sym", "count"), [(Symmetry(False, 1, False), 23), (Symmetry(False, 1, True), 11),
                                            (Symmetry(False, 6, False), 11), (Symmetry(False, 2, True), 5),
                                            (Symmetry(True, 1, True), 2)])
def test_turns_are_the_signed_permutations_modulo_the_symmetry(sym, count):
    G = axis_turns(sym)
    assert len(G) == count
    assert np.allclose(np.einsum("kji,kjl->kil", G, G), np.eye(3)) and np.allclose(np.linalg.det(G), 1)
    S = symmetry_rotations(sym)
    classes = [np.eye(3), *G]
    for a in range(len(classes)):  # no two turns (nor a turn and the pose itself) are the same pose
        for b in range(a + 1, len(classes)):
            rel = classes[a].T @ classes[b]
            assert np.abs(rel[None] - S).max(axis=(1, 2)).min() > 1e-6


def test_sdf_grid_agrees_with_the_exact_signed_distance(tmp_path):
    src = import_mesh(write_example_stl("hex_bolt", tmp_path / "hex_bolt.stl"), "mm")
    write_part(tmp_path / "cat", "hex_bolt", src.vertices, src.faces, src.symmetry, [], [], {})
    m = load_catalogue(tmp_path / "cat").get("hex_bolt")
    grid = SDFGrid.build(m)
    p, n = m.sample_surface(0.002, 3)
    q = np.vstack([p - 0.003 * n, p + 0.003 * n, np.random.default_rng(0).uniform(-0.08, 0.08, (2000, 3))])
    exact = m.signed_distance(q)
    near = np.isfinite(grid.distance(q))
    assert near[: 2 * len(p)].all()  # the surface's neighbourhood is on the grid
    assert np.abs(grid.distance(q)[near] - exact[near]).max() < 1.2e-3  # within 0.6 voxel, edges included
    # deep inside by 2 mm: the grid and the exact distance agree except within 1 mm of that depth
    clear = np.abs(exact + 0.002) > 0.001
    assert np.array_equal(grid.inside(q, 0.002)[clear], (exact < -0.002)[clear])
    assert not grid.inside(np.array([[1.0, 0.0, 0.0]]), 0.0).any()  # off the grid: outside
