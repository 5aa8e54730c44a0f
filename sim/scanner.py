"""Scanning from viewpoints: sweeps solved once (cached), cast with the arm placed or moved through physics.

Placed mode: for each line the arm is set at the line's joint config (kinematics only, no physics time) and
put back where it was afterwards; objects do not move, but a held object is carried with the hand.
Physics mode: the arm drives to the first line's joints at ``scan_move_speed_rad_s``, sweeps at one line per
``scan_line_period_s`` (each line cast from the sensor pose the arm actually has), and drives back; objects
feel it all.
"""

from __future__ import annotations

import mujoco
import numpy as np

from common.messages.sim import JointSweep, LRFSpec
from common.robot import Q_WAIT
from common.se3 import inv
from sim.execute import Trajectory, held_object, run_trajectory
from sim.lrf import LRFScan, scan_lines
from sim.viewpoints import Sweep, Viewpoint, solve_sweep
from sim.world import World

__all__ = ["Scanner"]


class Scanner:
    """Viewpoint sweeps for one robot model (valid across worlds built with the same robot)."""

    def __init__(self, viewpoints: tuple[Viewpoint, ...]):
        self.viewpoints = {vp.name: vp for vp in viewpoints}
        self._cache: dict[tuple[str, int], Sweep] = {}

    def sweep(self, world: World, name: str, n_lines: int) -> Sweep:
        key = (name, n_lines)
        if key not in self._cache:
            self._cache[key] = solve_sweep(world.robot, self.viewpoints[name], n_lines, Q_WAIT)
        return self._cache[key]

    @staticmethod
    def joint_sweep(js: JointSweep, n_lines: int) -> np.ndarray:
        a = np.linspace(0.0, 1.0, n_lines)[:, None]
        q0, q1 = np.asarray(js.q_start_rad), np.asarray(js.q_end_rad)
        return q0 + a * (q1 - q0)

    @staticmethod
    def placed(world: World, q_lines: np.ndarray, lrf: LRFSpec, rng: np.random.Generator) -> LRFScan:
        """Cast every line with the arm set at q_lines[i] (a held object moves with the hand); restore the
        arm and the objects afterwards."""
        arm, m, d = world.robot, world.model, world.data
        q_keep, qd_keep, ctrl_keep = d.qpos.copy(), d.qvel.copy(), d.ctrl.copy()
        held = held_object(world)
        k = world.object_index(held) if held else -1
        T_tcp_obj = inv(arm.tcp_pose()) @ world.object_poses()[k] if held else None

        def set_line(i: int) -> np.ndarray:
            d.qpos[arm.qpos_adr] = q_lines[i]
            mujoco.mj_kinematics(m, d)
            if T_tcp_obj is not None:
                world.set_object_pose(k, arm.tcp_pose() @ T_tcp_obj)
                mujoco.mj_kinematics(m, d)
            return arm.lrf_pose()

        try:
            return scan_lines(m, d, np.zeros((len(q_lines), 4, 4)), lrf, rng, set_line=set_line)
        finally:
            d.qpos[:], d.qvel[:], d.ctrl[:] = q_keep, qd_keep, ctrl_keep
            mujoco.mj_forward(m, d)

    @staticmethod
    def physics(world: World, q_lines: np.ndarray, lrf: LRFSpec, rng: np.random.Generator,
                line_period_s: float, speed_rad_s: float, on_tick=None) -> LRFScan:
        """Drive to the sweep, sweep through physics casting each line at its time, and drive back."""
        arm = world.robot
        q_home = arm.q
        t_move = max(0.5, float(np.abs(q_lines[0] - q_home).max()) / speed_rad_s)
        t_back = max(0.5, float(np.abs(q_lines[-1] - q_home).max()) / speed_rad_s)
        run_trajectory(world, Trajectory(np.array([0.0, t_move]), np.vstack([q_home, q_lines[0]])),
                       settle_s=0.2, on_tick=on_tick)
        poses = np.zeros((len(q_lines), 4, 4))
        t_lines = np.arange(len(q_lines)) * line_period_s
        traj = Trajectory(t_lines + 1e-9 * np.arange(len(q_lines)), q_lines)
        state = {"next": 0}
        scans: list[LRFScan] = []

        def tick(t: float) -> None:
            if on_tick is not None:
                on_tick(t)
            while state["next"] < len(q_lines) and t >= t_lines[state["next"]]:
                i = state["next"]
                poses[i] = arm.lrf_pose()
                scans.append(scan_lines(world.model, world.data, poses[i:i + 1], lrf, rng))
                state["next"] += 1

        step = world.model.opt.timestep
        run_trajectory(world, traj, settle_s=line_period_s, on_tick=tick, tick_period_s=step)
        run_trajectory(world, Trajectory(np.array([0.0, t_back]), np.vstack([q_lines[-1], q_home])),
                       settle_s=0.2, on_tick=on_tick)
        return LRFScan.concat(scans)
