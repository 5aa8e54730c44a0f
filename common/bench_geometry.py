"""``binpick bench geometry``: IK, hand interference, whole-robot collision and octree build speeds.

Figures are medians over ``--repeats`` runs on a 9,000-point cloud of the paper's pile (three cylinders
r 30 mm, L 150 mm, two lying along y and one across them, centred at x = 0.54 m in front of the robot), or on
a cloud read from ``--cloud`` (an ``.npz`` with ``points``; shifted so its centroid sits at x = 0.54, y = 0).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

__all__ = ["GOALS", "add_arguments", "paper_pile_cloud", "render", "run"]

# Acceptance goals on 2 cores (issue 3).
GOALS = {"ik_us_per_pose": 20.0, "hand_cloud_us_per_pose": 50.0, "robot_us_per_config": 50.0,
         "octree_build_ms": 10.0}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--poses", type=int, default=1000, help="poses / configurations per batch")
    p.add_argument("--repeats", type=int, default=7, help="repeats; medians are reported")
    p.add_argument("--resolution", type=float, default=0.005, help="octree voxel for the robot check [m]")
    p.add_argument("--hand-resolution", type=float, default=0.002, help="octree voxel for the hand check [m]")
    p.add_argument("--cloud", default=None, help="an .npz with 'points' (N, 3) [m] instead of the paper pile")
    p.add_argument("--seed", type=int, default=0)


def paper_pile_cloud(n_points: int = 9000, seed: int = 0) -> tuple[np.ndarray, list[np.ndarray]]:
    """(points (n_points, 3), [T_base_object] * 3): the paper's pile sampled on its visible upper side."""
    from common.parts import load_catalogue
    from common.se3 import make_T, rot_x

    cyl = load_catalogue().get("cylinder_r30_l150")
    Ts = [make_T(rot_x(np.pi / 2), np.array([0.505, 0.0, 0.03])),
          make_T(rot_x(np.pi / 2), np.array([0.575, 0.0, 0.03])),
          make_T(np.array([[0, 0, 1.0], [0, 1, 0], [-1, 0, 0]]), np.array([0.54, 0.0, 0.0787]))]
    p, n = cyl.sample_surface(0.002, seed)
    pts = np.vstack([p @ T[:3, :3].T + T[:3, 3] for T in Ts])
    up = np.vstack([n @ T[:3, :3].T for T in Ts])[:, 2] > -0.2  # what the LRF sees from above, roughly
    pts = pts[up & (pts[:, 2] > 0.003)]
    idx = np.random.default_rng(seed).choice(len(pts), size=min(n_points, len(pts)), replace=False)
    return pts[np.sort(idx)], Ts


def _median_time(fn, repeats: int) -> float:
    fn()  # warm-up
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def run(args: argparse.Namespace) -> dict:
    from common.collision import (
        HandCloudChecker,
        Obstacle,
        RobotChecker,
        build_octree,
        count_hand_points,
        swept_hand_vs_obstacles,
    )
    from common.ik import ik_tcp
    from common.kinematics import tcp_poses
    from common.phi_s import select_min_phi_s
    from common.robot import Q_LOWER, Q_UPPER
    from common.se3 import make_T

    rng = np.random.default_rng(args.seed)
    P, reps = int(args.poses), int(args.repeats)
    if args.cloud:
        cloud = np.asarray(np.load(args.cloud)["points"], dtype=float)
        cloud = cloud + np.array([0.54, 0.0, 0.0]) - np.r_[cloud[:, :2].mean(axis=0), 0.0]
        centre = np.array([0.54, 0.0, float(np.percentile(cloud[:, 2], 90))])
    else:
        cloud, Ts = paper_pile_cloud(9000, args.seed)
        centre = Ts[2][:3, 3]
    f: dict = {"n_points": len(cloud), "poses": P, "repeats": reps}

    q = rng.uniform(-np.pi, np.pi, size=(P, 6))
    T = tcp_poses(q)
    f["ik_us_per_pose"] = _median_time(lambda: ik_tcp(T), reps) / P * 1e6
    f["ik_phi_s_us_per_pose"] = _median_time(lambda: select_min_phi_s(ik_tcp(T)), reps) / P * 1e6

    f["octree_build_ms"] = _median_time(lambda: build_octree(cloud, args.resolution), reps) * 1e3
    f["octree_build_hand_ms"] = _median_time(lambda: build_octree(cloud, args.hand_resolution), reps) * 1e3

    Th = np.tile(make_T(np.diag([1.0, -1.0, -1.0]), centre), (P, 1, 1))
    Th[:, :3, 3] += rng.uniform(-0.05, 0.05, (P, 3))
    hc = HandCloudChecker(cloud, resolution_m=args.hand_resolution)
    f["hand_checker_build_ms"] = _median_time(
        lambda: HandCloudChecker(cloud, resolution_m=args.hand_resolution), max(1, reps // 2)) * 1e3
    f["hand_cloud_us_per_pose"] = _median_time(lambda: hc.collides(Th), reps) / P * 1e6
    f["hand_colliding_share"] = float(hc.collides(Th).mean())
    n_exact = min(P, 100)
    f["hand_exact_us_per_pose"] = _median_time(lambda: count_hand_points(Th[:n_exact], cloud),
                                               max(1, reps // 2)) / n_exact * 1e6

    rc = RobotChecker(cloud, resolution_m=args.resolution)
    Q = rng.uniform(Q_LOWER / 2, Q_UPPER / 2, size=(P, 6))
    f["robot_us_per_config"] = _median_time(lambda: [rc.collides(x) for x in Q], reps) / P * 1e6
    f["robot_batch_us_per_config"] = _median_time(lambda: rc.collides_batch(Q), reps) / P * 1e6
    f["robot_colliding_share"] = float(rc.collides_batch(Q).mean())
    f["robot_checker_build_ms"] = _median_time(lambda: RobotChecker(cloud, resolution_m=args.resolution),
                                               max(1, reps // 2)) * 1e3

    block = [Obstacle("block", "box", (0.02, 0.1, 0.02), make_T(t=np.array([0.5, 0.0, 0.03])))]
    T0 = make_T(np.diag([1.0, -1.0, -1.0]), np.array([0.3, 0.0, 0.05]))
    T1 = make_T(np.diag([1.0, -1.0, -1.0]), np.array([0.7, 0.0, 0.05]))
    f["swept_hand_us_per_obstacle"] = _median_time(lambda: swept_hand_vs_obstacles(T0, T1, block), reps) * 1e6
    f["goals"] = dict(GOALS)
    f["pass"] = {k: bool(f[k] <= v) for k, v in GOALS.items()}
    return f


def render(f: dict) -> str:
    def line(label: str, key: str, unit: str, goal: str = "") -> str:
        g = f"(goal <= {f['goals'][goal]:g} {unit}: {'ok' if f['pass'][goal] else 'MISSED'})" if goal else ""
        return f"  {label:<38} {f[key]:9.2f} {unit:<10} {g}"

    return "\n".join([
        f"geometry benchmark ({f['n_points']} points, {f['poses']} poses, medians of {f['repeats']})",
        line("IK, all 8 branches, batched", "ik_us_per_pose", "us/pose", "ik_us_per_pose"),
        line("IK + min-phi_s selection", "ik_phi_s_us_per_pose", "us/pose"),
        line("hand vs cloud (octree, batched)", "hand_cloud_us_per_pose", "us/pose", "hand_cloud_us_per_pose"),
        line("hand vs cloud (exact numpy counts)", "hand_exact_us_per_pose", "us/pose"),
        line("hand checker build", "hand_checker_build_ms", "ms"),
        line("whole robot (one call per config)", "robot_us_per_config", "us/config", "robot_us_per_config"),
        line("whole robot (batched)", "robot_batch_us_per_config", "us/config"),
        line("robot checker build", "robot_checker_build_ms", "ms"),
        line("octree build (robot voxel)", "octree_build_ms", "ms", "octree_build_ms"),
        line("octree build (hand voxel)", "octree_build_hand_ms", "ms"),
        line("swept hand vs one primitive (fcl)", "swept_hand_us_per_obstacle", "us"),
        f"  colliding share: hand {f['hand_colliding_share']:.2f}, robot {f['robot_colliding_share']:.2f}",
    ])
