"""Example parts built the way ``binpick part add`` builds them (generated CAD mesh in millimetres, imported,
decomposed, written to a catalogue directory), without a grasp set, for the grasp tests. ``parts``: a
session fixture, the catalogue of a temporary directory with the L-angle and the bracket; ``pick_request``:
a scripted pick of a planned grasp in the simulator."""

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


def pick_request(q_now, grasp, target: str):
    """A scripted pick of a planned grasp (``common.messages.grasp.Grasp``) for the simulator: from ``q_now``
    (opening to the grasp's finger gap) to the pre-grasp, along the approach to the grasp, close, lift 15 cm,
    hold."""
    import numpy as np

    from common.messages.sim import ExecuteRequest, GripperEvent
    from sim.scripted import tcp_ik

    T = grasp.T_base_hand.to_matrix()
    T_lift = T.copy()
    T_lift[2, 3] += 0.15
    q_pre, q = np.array(grasp.q_pregrasp_rad), np.array(grasp.q_rad)
    q_mid = tcp_ik(0.5 * (T + grasp.T_base_pregrasp.to_matrix()), q_pre)  # a point halfway along the approach
    q_lift = tcp_ik(T_lift, q)
    t = (0.0, 2.5, 3.3, 4.1, 5.0, 6.5, 7.0)
    return ExecuteRequest(times_s=t, q_rad=np.vstack([q_now, q_pre, q_mid, q, q, q_lift, q_lift]),
                          target=target, settle_s=0.0,
                          gripper=(GripperEvent(time_s=0.0, command="open", width_m=grasp.opening_m),
                                   GripperEvent(time_s=4.2, command="close")))
