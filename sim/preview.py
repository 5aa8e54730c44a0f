"""A picture of a part and its grasps (``binpick part add`` writes it as the part's preview.png): the mesh
in grey, its convex pieces as translucent colours beside it, and the best grasps as the two finger pads
(green) with the approach drawn as a line from the pre-grasp. Rendered offscreen by MuJoCo
(``sim.render``), from two sides."""

from __future__ import annotations

import mujoco
import numpy as np

from common.parts import ObjectModel, PartGrasp
from common.robot import GRIPPER
from common.se3 import matrix_to_quat_wxyz
from sim.render import CellRenderer, encode_png

__all__ = ["part_preview_png"]

_PIECE_RGBA = ((0.90, 0.45, 0.20, 0.55), (0.25, 0.55, 0.90, 0.55), (0.35, 0.75, 0.35, 0.55),
               (0.85, 0.75, 0.25, 0.55), (0.70, 0.40, 0.80, 0.55), (0.30, 0.75, 0.75, 0.55))


def _add_mesh(spec: mujoco.MjSpec, body, name: str, vertices: np.ndarray, faces: np.ndarray, rgba, pos) -> None:
    mesh = spec.add_mesh(name=name)
    mesh.uservert = np.asarray(vertices, dtype=np.float32).ravel().tolist()
    mesh.userface = np.asarray(faces, dtype=np.int32).ravel().tolist()
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name, rgba=rgba, pos=pos)


def _build(model: ObjectModel, grasps: list[PartGrasp], n_grasps: int, gap_m: float) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 1280, 720
    wb = spec.worldbody
    wb.add_light(pos=(0.0, -0.3, 0.6), dir=(0.0, 0.4, -1.0), type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    wb.add_light(pos=(0.3, 0.3, 0.5), dir=(-0.4, -0.4, -1.0), type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    body = wb.add_body(name="part")
    _add_mesh(spec, body, "mesh", model.vertices, model.triangles, (0.7, 0.7, 0.72, 1.0), (0.0, 0.0, 0.0))
    for k, piece in enumerate(model.convex_pieces):
        _add_mesh(spec, body, f"piece{k}", piece.vertices, piece.faces, _PIECE_RGBA[k % len(_PIECE_RGBA)],
                  (gap_m, 0.0, 0.0))
    pad = (GRIPPER.finger_width / 2, 0.002, 0.012)  # a finger pad: half sizes [m]
    for g in grasps[:n_grasps]:
        T = np.asarray(g.T_object_tcp, dtype=float)
        y, z = T[:3, 1], T[:3, 2]
        for side in (-1.0, 1.0):
            p = T[:3, 3] + side * (g.width_m / 2 + pad[1]) * y
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=pad, pos=p, quat=matrix_to_quat_wxyz(T[:3, :3]),
                          rgba=(0.1, 0.8, 0.2, 0.9), contype=0, conaffinity=0)
        a, b = T[:3, 3] - 0.06 * z, T[:3, 3] - 0.012 * z
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=(*a, *b), size=(0.0012, 0, 0),
                      rgba=(0.1, 0.6, 0.2, 0.9), contype=0, conaffinity=0)
    return spec


def part_preview_png(model: ObjectModel, grasps: list[PartGrasp] | tuple = (), n_grasps: int = 12,
                     width: int = 960, height: int = 480, backend: str = "egl") -> bytes:
    """A PNG of the part (``model.vertices`` / ``triangles``, its convex pieces) and its best ``n_grasps``
    grasps, two views side by side; ``sim.render.RenderError`` if no GL context can be made here."""
    radius = float(model.bounding_radius_m)
    gap = 2.6 * radius
    spec = _build(model, list(grasps), n_grasps, gap)
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    r = CellRenderer(m, backend, max_w=width, max_h=height)
    try:
        centre = np.array([gap / 2, 0.0, 0.0])
        half = width // 2
        views = [r.render(d, half, height, centre, 4.0 * radius + gap, az, -25.0) for az in (120.0, 300.0)]
    finally:
        r.close()
    return encode_png(np.concatenate(views, axis=1))
