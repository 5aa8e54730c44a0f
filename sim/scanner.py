"""Scanning from viewpoints: sweeps solved once (cached), cast with the arm placed or moved through physics.

Placed mode: for each line the arm is set at the line's joint config (kinematics only, no physics time) and
put back where it was afterwards; objects do not move, but a held object is carried with the hand.
Physics mode: the arm drives to the first line's joints, sweeps (``sim.motion``: rest to rest within the joint
limits, one solved line a ``scan_line_period_s`` at the cruise, a line cast every period from the sensor pose
the arm actually has), on to the next view, and back (or stays at the last sweep's end); objects feel it all,
and the physics clock counts it (the scan's robot time).
"""

from __future__ import annotations

import mujoco
import numpy as np

from common.messages.sim import JointSweep, LRFSpec
from common.robot import Q_WAIT
from common.se3 import inv
from sim.execute import Trajectory, held_object, run_trajectory
from sim.lrf import LRFScan, scan_lines
from sim.motion import rest_to_rest, sweep_trajectory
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
    def physics(world: World, views: list[np.ndarray], lrf: LRFSpec, rng: np.random.Generator,
                line_period_s: float, return_to_start: bool = True, on_tick=None) -> tuple[list[LRFScan], float]:
        """Drive to each view's first line, sweep it through physics (a line cast every ``line_period_s``
        at the pose the arm has), on to the next view, and back to where the arm started if
        ``return_to_start`` (else it stays at the last sweep's end). Returns the scans, one a view, and the
        robot time it all took [s] (the physics clock)."""
        arm = world.robot
        q_start = arm.q.copy()
        t0 = world.data.time
        scans: list[LRFScan] = []

        def move(q_to: np.ndarray) -> None:
            t, q = rest_to_rest(arm.q, q_to)
            if len(t) > 1:
                run_trajectory(world, Trajectory(t, q), settle_s=0.0, on_tick=on_tick)

        for q_lines in views:
            move(q_lines[0])
            t, q, t_lines = sweep_trajectory(q_lines, line_period_s)
            state = {"next": 0, "lines": []}

            def tick(tt: float, t_lines=t_lines, state=state) -> None:
                if on_tick is not None:
                    on_tick(tt)
                while state["next"] < len(t_lines) and tt >= t_lines[state["next"]] - 1e-9:
                    state["lines"].append(scan_lines(world.model, world.data, arm.lrf_pose()[None], lrf, rng))
                    state["next"] += 1

            run_trajectory(world, Trajectory(t, q), settle_s=0.0, on_tick=tick, tick_period_s=world.model.opt.timestep)
            scans.append(LRFScan.concat(state["lines"]))
        if return_to_start:
            move(q_start)
        return scans, float(world.data.time - t0)
