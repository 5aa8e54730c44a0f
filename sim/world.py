"""The MuJoCo world: table, optional bin, drop-off box, free-body objects and (optionally) the robot.

Conventions
- The MuJoCo world frame IS the robot base frame (z up); the table top is the plane z = ``table.top_z_m``.
- Each object is a free body whose body frame is the model frame (centred, long axis on z), named by its
  scene name; its geom is named ``<name>/geom``. A cylinder or a square pillar is that one geom. A mesh part
  (concave in general) is its true mesh as ``<name>/geom``, which collides with nothing but is what the LRF
  sees and what gives the body its mass and inertia (the watertight mesh's exact inertia at the objects'
  density), plus one convex mesh geom a piece of its convex decomposition, ``<name>/piece<k>``, massless, in
  ``PIECE_GROUP``: those collide, so the part rests and is gripped as its shape, not its hull. Every geom of
  an object's body is owned by the object (``World.geom_owner``): contacts name it. Table geom ``table``
  (0.75 m above ``floor``); walls ``bin_<side>`` and ``dropoff_<side>`` (near = towards the robot, -x;
  far = +x; left = +y; right = -y).
- Geom groups: 0 environment (table, walls), 1 objects, 2 robot (``common.robot_xml.ROBOT_GEOM_GROUP``),
  3 the floor 0.75 m below the table top, 4 the convex pieces of mesh parts; the LRF casts against groups 0
  and 1 only (``RAY_GROUPS``: what is there to see, never a collision stand-in).
- Contact settings for a stable parallel-jaw grasp (FIELD-NOTES): elliptic cone, impratio 10, implicitfast,
  condim 6 (torsional and rolling friction) and solref 0.004 1 on objects; sleeping islands enabled.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from common.messages.sim import BoxSpec, SceneSpec
from common.parts import Catalogue
from common.robot_xml import ROBOT_GEOM_GROUP
from common.se3 import make_T, matrix_to_quat_wxyz, quat_wxyz_to_matrix
from sim.scene import initial_objects

__all__ = ["ENV_GROUP", "FLOOR_GROUP", "OBJECT_GROUP", "PIECE_GROUP", "RAY_GROUPS", "World", "build_spec",
           "build_world"]

ENV_GROUP, OBJECT_GROUP, FLOOR_GROUP, PIECE_GROUP = 0, 1, 3, 4
RAY_GROUPS = np.array([1, 1, 0, 0, 0, 0], dtype=np.uint8)  # what the LRF sees: environment and objects
assert ROBOT_GEOM_GROUP not in (ENV_GROUP, OBJECT_GROUP), "the LRF must not see the robot"
assert not RAY_GROUPS[PIECE_GROUP], "the LRF must not see the convex pieces (they stand in for collisions)"
OBJECT_DENSITY = 1000.0  # [kg/m^3]
GRASP_SOLREF = (0.004, 1.0)
FRICTION = (1.0, 0.01, 0.001)  # sliding, torsional, rolling
TIMESTEP_S = 0.002
_G = mujoco.mjtGeom


@dataclass
class World:
    """A compiled world and the indices the sim needs. ``robot`` is None for an arm-less world."""

    model: mujoco.MjModel
    data: mujoco.MjData
    scene: SceneSpec
    object_names: list[str]
    object_models: list[str]
    object_bodies: np.ndarray
    object_qpos: np.ndarray  # (K,) start index of each object's 7 free-joint qpos
    object_qvel: np.ndarray  # (K,) start index of each object's 6 free-joint dofs
    geom_owner: list[str] = field(default_factory=list)  # per geom: object name, env name or robot part
    robot: object | None = None  # sim.arm.Arm once attached
    pending_pile: list = field(default_factory=list)  # (object index, drop pose) still to pour

    def object_index(self, name: str) -> int:
        try:
            return self.object_names.index(name)
        except ValueError:
            raise KeyError(f"unknown object '{name}'; objects: {', '.join(self.object_names)}") from None

    def object_poses(self) -> np.ndarray:
        """(K, 4, 4) T_base_object of every object from the current qpos."""
        out = np.tile(np.eye(4), (len(self.object_names), 1, 1))
        for k, a in enumerate(self.object_qpos):
            out[k, :3, 3] = self.data.qpos[a:a + 3]
            out[k, :3, :3] = quat_wxyz_to_matrix(self.data.qpos[a + 3:a + 7])
        return out

    def set_object_pose(self, k: int, T_base_object: np.ndarray) -> None:
        a, v = self.object_qpos[k], self.object_qvel[k]
        self.data.qpos[a:a + 3] = T_base_object[:3, 3]
        self.data.qpos[a + 3:a + 7] = matrix_to_quat_wxyz(T_base_object[:3, :3])
        self.data.qvel[v:v + 6] = 0.0

    def object_speeds(self) -> np.ndarray:
        """(K, 2): linear [m/s] and angular [rad/s] speed of each object."""
        out = np.zeros((len(self.object_names), 2))
        for k, v in enumerate(self.object_qvel):
            out[k] = np.linalg.norm(self.data.qvel[v:v + 3]), np.linalg.norm(self.data.qvel[v + 3:v + 6])
        return out


def _add_box_walls(body: mujoco.MjsBody, box: BoxSpec, prefix: str, top_z: float) -> None:
    (cx, cy), (ix, iy), t, h = box.center_xy_m, box.inner_size_xy_m, box.wall_thickness_m, box.wall_height_m
    z = top_z + h / 2
    walls = {
        "near": ((cx - ix / 2 - t / 2, cy, z), (t / 2, iy / 2 + t, h / 2)),
        "far": ((cx + ix / 2 + t / 2, cy, z), (t / 2, iy / 2 + t, h / 2)),
        "left": ((cx, cy + iy / 2 + t / 2, z), (ix / 2, t / 2, h / 2)),
        "right": ((cx, cy - iy / 2 - t / 2, z), (ix / 2, t / 2, h / 2)),
    }
    for side in box.walls:
        pos, size = walls[side]
        body.add_geom(name=f"{prefix}_{side}", type=_G.mjGEOM_BOX, pos=pos, size=size, group=ENV_GROUP,
                      rgba=(0.55, 0.45, 0.35, 1.0), friction=FRICTION)


def build_spec(scene: SceneSpec, catalogue: Catalogue) -> tuple[mujoco.MjSpec, list]:
    """The world MjSpec without the robot, and the scene's initial objects (sim.scene.InitialObject)."""
    spec = mujoco.MjSpec()
    spec.modelname = f"binpick_{scene.name}"
    spec.compiler.degree = False  # radians everywhere (FIELD-NOTES: the radian pitfall)
    opt = spec.option
    opt.timestep = TIMESTEP_S
    opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    opt.impratio = 10.0
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # Sleeping islands: objects at rest leave the pipeline until something awake touches them, so a settled
    # pile neither creeps nor costs time (execution in a 10-object pile ~3x faster).
    opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 1920, 1080
    wb = spec.worldbody
    wb.add_light(name="sun", pos=(0.4, 0.0, 2.5), dir=(0.0, 0.0, -1.0),
                 type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    tb = scene.table
    (tx, ty), (sx, sy) = tb.center_xy_m, tb.size_xy_m
    wb.add_geom(name="table", type=_G.mjGEOM_BOX, pos=(tx, ty, tb.top_z_m - 0.02),
                size=(sx / 2, sy / 2, 0.02), group=ENV_GROUP, rgba=(0.75, 0.75, 0.72, 1.0), friction=FRICTION)
    wb.add_geom(name="floor", type=_G.mjGEOM_PLANE, pos=(0.0, 0.0, tb.top_z_m - 0.75), size=(5.0, 5.0, 0.1),
                group=FLOOR_GROUP, rgba=(0.3, 0.3, 0.3, 1.0))  # catches what falls off; the LRF skips it
    if scene.bin is not None:
        _add_box_walls(wb, scene.bin, "bin", tb.top_z_m)
    if scene.dropoff is not None:
        _add_box_walls(wb, scene.dropoff, "dropoff", tb.top_z_m)
    objects = initial_objects(scene, catalogue)
    for obj in objects:
        g = catalogue.get(obj.model_id).mujoco_geom()
        pos = (50.0 + 2.0 * len(spec.bodies), 50.0, 1.0) if obj.in_pile else obj.T_base_object[:3, 3]
        body = wb.add_body(name=obj.name, pos=pos, quat=matrix_to_quat_wxyz(obj.T_base_object[:3, :3]))
        body.add_freejoint(name=f"{obj.name}/free")
        kw = dict(name=f"{obj.name}/geom", group=OBJECT_GROUP, condim=6, solref=GRASP_SOLREF,
                  friction=FRICTION, rgba=(0.2, 0.45, 0.8, 1.0), density=OBJECT_DENSITY)
        if g.type == "cylinder":
            body.add_geom(type=_G.mjGEOM_CYLINDER, size=(g.size[0], g.size[1], 0.0), **kw)
        elif g.type == "box":
            body.add_geom(type=_G.mjGEOM_BOX, size=tuple(g.size), **kw)
        else:
            _add_mesh_part(spec, body, obj.name, obj.model_id, catalogue.get(obj.model_id), kw)
    return spec, objects


def _user_mesh(spec: mujoco.MjSpec, name: str, vertices: np.ndarray, faces: np.ndarray,
               inertia: mujoco.mjtMeshInertia) -> str:
    """A mesh asset ``name`` from vertices (V, 3) [m] and triangles (F, 3) (once a name: bodies of one model
    share it); its name."""
    if spec.mesh(name) is None:
        spec.add_mesh(name=name, uservert=np.asarray(vertices, dtype=float).ravel().tolist(),
                      userface=np.asarray(faces, dtype=int).ravel().tolist(), inertia=inertia)
    return name


def _add_mesh_part(spec: mujoco.MjSpec, body: mujoco.MjsBody, name: str, model_id: str, model, kw: dict) -> None:
    """A mesh part's geoms (see the module doc): the true mesh (no contacts: contype and conaffinity 0; the
    mass, with the exact inertia of the closed mesh) and its convex pieces (the contacts, no mass: pieces
    overlap, so their inertia would count the overlaps twice)."""
    true_mesh = _user_mesh(spec, f"{model_id}_mesh", model.vertices, model.triangles,
                           mujoco.mjtMeshInertia.mjMESH_INERTIA_EXACT)
    body.add_geom(type=_G.mjGEOM_MESH, meshname=true_mesh, contype=0, conaffinity=0, **kw)
    piece_kw = {**kw, "group": PIECE_GROUP, "density": 0.0, "rgba": (0.9, 0.5, 0.2, 0.5)}
    for k, piece in enumerate(model.convex_pieces):
        mesh = _user_mesh(spec, f"{model_id}_piece{k}", piece.vertices, piece.faces,
                          mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX)
        body.add_geom(type=_G.mjGEOM_MESH, meshname=mesh, **{**piece_kw, "name": f"{name}/piece{k}"})


def _geom_owners(model: mujoco.MjModel, object_names: list[str]) -> list[str]:
    owners = []
    objs = set(object_names)
    for i in range(model.ngeom):
        name = model.geom(i).name
        body = model.body(model.geom_bodyid[i]).name
        owners.append(body if body in objs else (name or body or f"geom{i}"))
    return owners


def place_clear(world: World, k: int, T: np.ndarray, clearance_m: float) -> None:
    """Put object k at ``T``, raised in 5 mm steps until it touches nothing, plus ``clearance_m``."""
    m, d = world.model, world.data
    T = T.copy()
    gid = set(np.flatnonzero(m.geom_bodyid == world.object_bodies[k]).tolist())
    for _ in range(400):  # at most 2 m up
        world.set_object_pose(k, T)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        pairs = d.contact.geom[:d.ncon]
        if not any(int(a) in gid or int(b) in gid for a, b in pairs):
            break
        T[2, 3] += 0.005
    T[2, 3] += clearance_m
    world.set_object_pose(k, T)


def _drop_pile(world: World, objects: list) -> None:
    """Pile objects (parked far away at compile): stacked above their drop poses now, or, when the pile is
    poured, left parked in ``world.pending_pile`` for ``sim.core.settle`` to drop one by one."""
    pile = world.scene.pile
    clearance = pile.clearance_m if pile is not None else 0.0
    drops = [(k, obj.T_base_object) for k, obj in enumerate(objects) if obj.in_pile]
    if pile is not None and pile.pour_interval_s > 0:
        world.pending_pile = drops
        return
    for k, T in drops:
        place_clear(world, k, T, clearance)


def build_world(scene: SceneSpec, catalogue: Catalogue, robot_attach=None) -> World:
    """Compile the world. ``robot_attach(spec) -> finish(model, data) -> Arm`` adds the robot (sim.arm)."""
    spec, objects = build_spec(scene, catalogue)
    finish = robot_attach(spec) if robot_attach is not None else None
    model = spec.compile()
    data = mujoco.MjData(model)
    names = [o.name for o in objects]
    bodies = np.array([model.body(n).id for n in names], dtype=int)
    jnt = [model.body_jntadr[b] for b in bodies]
    world = World(model=model, data=data, scene=scene, object_names=names,
                  object_models=[o.model_id for o in objects], object_bodies=bodies,
                  object_qpos=np.array([model.jnt_qposadr[j] for j in jnt], dtype=int),
                  object_qvel=np.array([model.jnt_dofadr[j] for j in jnt], dtype=int))
    world.geom_owner = _geom_owners(model, names)
    _drop_pile(world, objects)
    if finish is not None:
        world.robot = finish(model, data)
    mujoco.mj_forward(model, data)
    return world


def object_T(world: World, k: int) -> np.ndarray:
    """T_base_object of object k from the body's world pose (after mj_forward / mj_kinematics)."""
    b = world.object_bodies[k]
    return make_T(world.data.xmat[b].reshape(3, 3), world.data.xpos[b])
