"""Scene specs: the paper's embedded default, seeded random piles, JSON files, and the catalogue check.

The paper's scene (Hikizu et al. 2016, section 3): three cylinders r 30 mm, L 150 mm at x ~ 540 mm in front
of the robot. Two lie parallel on the table, their axes along the base x axis, 50 mm apart surface to surface
(wider than a finger, so each can be picked once the top one is gone); the third lies across them.

The paper's experiment as published (``paper_experiment_scene``, for ``binpick paper``): the same three
cylinders placed at the poses of its Tables 1-2 (``common.paper_data``), as near as physics allows.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

from common.errors import ConfigError
from common.messages.base import Pose
from common.messages.sim import BoxSpec, LRFSpec, ObjectSpec, PileSpec, SceneSpec
from common.paper_data import SETUP, TARGETS
from common.parts import Catalogue
from common.se3 import make_T, quat_wxyz_to_matrix, rot_x, rot_y, rot_z

__all__ = [
    "CONTAINERS",
    "CYLINDER",
    "PAPER_EXPERIMENT_NAMES",
    "PAPER_NOISE_MM",
    "PILLAR",
    "InitialObject",
    "check_models",
    "initial_objects",
    "load_scene",
    "paper_experiment_scene",
    "paper_scene",
    "random_pile_scene",
    "save_scene",
    "scene_models",
    "write_random_scene",
]

CYLINDER = "cylinder_r30_l150"
PILLAR = "pillar_s40_l150"

_R, _GAP = 0.03, 0.05  # cylinder radius [m]; surface gap between the two lower cylinders [m]


class Container(NamedTuple):
    """A random pile's bin, where the pile is poured (centre, extent) and the drop-off box beside it."""

    bin: BoxSpec
    pour_xy_m: tuple[float, float]
    dropoff: BoxSpec


# bin: the 0.40 m square bin of the earlier benches; euro: a 600 x 400 x 220 mm Euro box (outer; 20 mm walls),
# its long side across the robot's front so that its far wall stays within reach. Each has its drop-off box
# beside its -y wall (0.30 m square, 0.15 m walls): a transfer of ~0.7 rad of the base joint, where the
# paper scene's box at (0.10, -0.45) m is ~1.1 rad away.
CONTAINERS = {
    "bin": Container(BoxSpec(center_xy_m=(0.54, 0.0), inner_size_xy_m=(0.40, 0.40)), (0.20, 0.20),
                     BoxSpec(center_xy_m=(0.54, -0.42), inner_size_xy_m=(0.30, 0.30), wall_height_m=0.15)),
    "euro": Container(BoxSpec(center_xy_m=(0.54, 0.0), inner_size_xy_m=(0.36, 0.56), wall_height_m=0.22,
                              wall_thickness_m=0.02),
                      (0.22, 0.40),
                      BoxSpec(center_xy_m=(0.50, -0.50), inner_size_xy_m=(0.30, 0.30), wall_height_m=0.15)),
}


def _pose(R: np.ndarray, t: tuple[float, float, float]) -> Pose:
    return Pose.from_matrix(make_T(R, np.asarray(t, dtype=float)))


def paper_scene(x_m: float = 0.54, top_yaw_deg: float = 20.0, seed: int = 0) -> SceneSpec:
    """The embedded default: two parallel lower cylinders along x, one across them (yawed by top_yaw_deg)."""
    dy = _R + _GAP / 2
    along_x = rot_y(math.pi / 2)
    across = rot_z(math.radians(top_yaw_deg)) @ rot_z(math.pi / 2) @ rot_y(math.pi / 2)
    z_low, z_top = _R + 1e-4, 3 * _R + 3e-4  # a hair above contact; the pile settles at reset
    objects = (
        ObjectSpec(name="cyl_left", model_id=CYLINDER, T_base_object=_pose(along_x, (x_m, dy, z_low))),
        ObjectSpec(name="cyl_right", model_id=CYLINDER, T_base_object=_pose(along_x, (x_m, -dy, z_low))),
        ObjectSpec(name="cyl_top", model_id=CYLINDER, T_base_object=_pose(across, (x_m, 0.0, z_top))),
    )
    return SceneSpec(name="paper", seed=seed, objects=objects)


def random_pile_scene(n: int, seed: int, with_bin: bool = True, models: tuple[str, ...] | None = None,
                      container: str = "bin") -> SceneSpec:
    """A random pile of n objects in a bin by default (``container``: one of ``CONTAINERS``, its drop-off box
    beside it): a seeded mix of cylinders and square pillars, or of ``models`` (as even a share of each as n
    allows, the remainder to a seeded choice of them)."""
    if not 1 <= n <= 200:
        raise ConfigError(f"a pile needs 1..200 objects, got {n}")
    if container not in CONTAINERS:
        raise ConfigError(f"unknown container '{container}'; choose one of {', '.join(CONTAINERS)}")
    rng = np.random.default_rng(seed)
    if models:
        counts = {m: n // len(models) for m in models}
        for m in rng.choice(list(models), n % len(models), replace=False):
            counts[str(m)] += 1
    else:
        n_cyl = int(rng.binomial(n, 0.5))
        if n >= 2:
            n_cyl = min(max(n_cyl, 1), n - 1)  # mixed: at least one of each
        counts = {CYLINDER: n_cyl, PILLAR: n - n_cyl}
    c = CONTAINERS[container]
    pile = PileSpec(counts={k: v for k, v in counts.items() if v > 0}, center_xy_m=c.bin.center_xy_m,
                    size_xy_m=c.pour_xy_m)
    name = f"pile_n{n}_s{seed}" if not models else f"pile_{'_'.join(models)[:30]}_n{n}_s{seed}"
    if container != "bin":
        name = f"{container}_{name}"
    return SceneSpec(name=name, seed=seed, pile=pile, bin=c.bin if with_bin else None, dropoff=c.dropoff)


def write_random_scene(n: int, seed: int, path: str | Path, models: tuple[str, ...] | None = None) -> SceneSpec:
    """Write a random pile spec (``binpick scene --objects N --seed S [--models A,B] -o FILE``), return it."""
    scene = random_pile_scene(n, seed, models=models)
    save_scene(scene, path)
    return scene


def save_scene(scene: SceneSpec, path: str | Path) -> None:
    Path(path).write_text(scene.model_dump_json(indent=2) + "\n")


def load_scene(path: str | Path) -> SceneSpec:
    """Read a scene spec from JSON; a bad file raises ConfigError naming the path and the fields."""
    p = Path(path)
    try:
        return SceneSpec.model_validate_json(p.read_text())
    except OSError as exc:
        raise ConfigError(f"cannot read the scene file '{p}': {exc}") from None
    except ValueError as exc:
        raise ConfigError(f"scene file '{p}' is not a valid SceneSpec: {exc}") from None


def scene_models(scene: SceneSpec) -> tuple[str, ...]:
    """The model ids a scene holds (its objects' and its pile's), sorted."""
    return tuple(sorted({o.model_id for o in scene.objects} | set(scene.pile.counts if scene.pile else {})))


def check_models(scene: SceneSpec, catalogue: Catalogue) -> str | None:
    """None if every model id is in the catalogue, else a reason naming the field and the known ids."""
    known = ", ".join(catalogue.ids)
    for i, o in enumerate(scene.objects):
        if o.model_id not in catalogue:
            return f"scene.objects.{i}.model_id: unknown model id '{o.model_id}'; known: {known}"
    for mid in (scene.pile.counts if scene.pile else {}):
        if mid not in catalogue:
            return f"scene.pile.counts: unknown model id '{mid}'; known: {known}"
    return None


class InitialObject:
    """An object as it is dropped into the world: name, model id and the start transform T_base_object."""

    __slots__ = ("T_base_object", "in_pile", "model_id", "name")

    def __init__(self, name: str, model_id: str, T_base_object: np.ndarray, in_pile: bool = False):
        self.name, self.model_id, self.T_base_object = name, model_id, T_base_object
        self.in_pile = in_pile


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return quat_wxyz_to_matrix(q / np.linalg.norm(q))


def initial_objects(scene: SceneSpec, catalogue: Catalogue) -> list[InitialObject]:
    """Explicit objects first, then the pile expanded with the scene seed (deterministic).

    Pile objects get a uniform random orientation and a random xy in the region, at the drop height; the
    world builder (sim.world) then raises each until it clears those placed before it.
    """
    out = [InitialObject(o.name, o.model_id, o.T_base_object.to_matrix()) for o in scene.objects]
    if scene.pile is None:
        return out
    p = scene.pile
    rng = np.random.default_rng([scene.seed, 1])
    ids = [mid for mid in sorted(p.counts) for _ in range(p.counts[mid])]
    ids = [ids[i] for i in rng.permutation(len(ids))]
    z0 = scene.table.top_z_m + p.drop_height_m
    taken = {o.name for o in out}
    for i, mid in enumerate(ids):
        xy = np.asarray(p.center_xy_m) + (rng.random(2) - 0.5) * np.asarray(p.size_xy_m)
        R = _random_rotation(rng)
        name = f"{mid.split('_')[0]}_{i}"
        while name in taken:
            name += "_"
        taken.add(name)
        out.append(InitialObject(name, mid, make_T(R, np.array([xy[0], xy[1], z0])), in_pile=True))
    return out


# the paper's targets by where they lie: the first across the two others, the second at +y (left of the robot,
# nearer it), the third at -y
PAPER_EXPERIMENT_NAMES = {"first": "cyl_top", "second": "cyl_left", "third": "cyl_right"}
PAPER_NOISE_MM = SETUP.lrf_precision_mm / 3  # the LRF's +-10 mm read as 3 sigma (99.7 % of ranges within it)


def paper_experiment_scene(noise_mm: float = PAPER_NOISE_MM, seed: int = 0, lines_per_view: int | None = None
                           ) -> SceneSpec:
    """The paper's experiment (section 3, Fig. 12, Tables 1-2): three cylinders r 30 mm, L 150 mm at the
    published x, y and axis yaw, each lying (the published axes are within 6 deg of horizontal, its
    recognition error): two on the table, the first target across them, released a hair above contact so
    that physics settles them (the settled poses are the truth). No bin, as in the paper; range noise
    sigma ``noise_mm`` [mm] (default: the paper's class, +-10 mm read as 3 sigma); ``lines_per_view``: scan
    lines per view sweep (None: the LRF default), the scan's density."""
    if not 0 <= noise_mm <= 100:
        raise ConfigError(f"range noise {noise_mm} mm is out of range; valid: 0 to 100 mm")
    objects = []
    for key, name in PAPER_EXPERIMENT_NAMES.items():
        p = TARGETS[key]
        R = rot_z(math.radians(p.th_z_deg)) @ rot_y(math.radians(p.th_y_deg)) @ rot_x(math.radians(p.th_x_deg))
        yaw = math.atan2(R[1, 2], R[0, 2])  # the published axis, made horizontal
        z = 3 * _R + 3e-4 if p.lying_on == "two cylinders" else _R + 1e-4
        objects.append(ObjectSpec(name=name, model_id=CYLINDER, T_base_object=_pose(
            rot_z(yaw) @ rot_y(math.pi / 2), (p.x_mm / 1000, p.y_mm / 1000, z))))
    lrf = LRFSpec(sigma_m=noise_mm / 1000)
    if lines_per_view is not None:
        if not 1 <= lines_per_view <= 2000:
            raise ConfigError(f"{lines_per_view} scan lines per view is out of range; valid: 1 to 2000")
        lrf = lrf.model_copy(update={"lines_per_view": lines_per_view})
    return SceneSpec(name="paper_experiment", seed=seed, objects=tuple(objects), lrf=lrf)
