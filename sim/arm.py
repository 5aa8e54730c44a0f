"""The robot inside the world: attached from the generated MJCF (``common.robot_xml``), and its indices.

The robot's base frame is the world frame. Its MJCF comes from ``robot_mjcf(with_floor=False)`` attached with
the prefix ``robot/`` (so its names cannot clash with object names); ``part_name`` strips the prefix for
reports. Actuators: six joint position servos and the force-limited ``gripper`` servo on the left finger's
half gap [m] (the right finger follows by an equality).
"""

from __future__ import annotations

import mujoco
import numpy as np

from common.robot import FINGER_NAMES, GRIPPER, JOINT_NAMES, Q_WAIT
from common.robot_xml import GRIPPER_ACTUATOR, robot_mjcf

__all__ = ["PREFIX", "Arm", "attach_robot", "part_name"]

PREFIX = "robot/"


def part_name(name: str) -> str:
    return name[len(PREFIX):] if name.startswith(PREFIX) else name


class Arm:
    """Index bookkeeping and direct state access for the arm and gripper in a compiled world."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData):
        self.model, self.data = model, data
        jids = [model.joint(PREFIX + n).id for n in JOINT_NAMES]
        self.qpos_adr = np.array([model.jnt_qposadr[j] for j in jids], dtype=int)
        self.dof_adr = np.array([model.jnt_dofadr[j] for j in jids], dtype=int)
        self.act = np.array([model.actuator(PREFIX + n).id for n in JOINT_NAMES], dtype=int)
        # position servo: force = kp ctrl - kp q - kv qdot (gainprm[0] = kp, biasprm[1:3] = -kp, -kv)
        self.servo_lag_s = -model.actuator_biasprm[self.act, 2] / model.actuator_gainprm[self.act, 0]
        self.grip_act = model.actuator(PREFIX + GRIPPER_ACTUATOR).id
        fj = [model.joint(f"{PREFIX}{n}_joint").id for n in FINGER_NAMES]
        self.finger_qpos = np.array([model.jnt_qposadr[j] for j in fj], dtype=int)
        self.finger_dof = np.array([model.jnt_dofadr[j] for j in fj], dtype=int)
        self.lrf_site = model.site(PREFIX + "lrf").id
        self.tcp_site = model.site(PREFIX + "tcp").id
        root = model.body(PREFIX + "base_link").id
        bodies = [b for b in range(model.nbody) if self._descends(b, root)]
        self.bodies = np.array(bodies, dtype=int)
        self.geoms = np.flatnonzero(np.isin(model.geom_bodyid, self.bodies))
        self.finger_geoms = np.array([model.geom(PREFIX + n).id for n in FINGER_NAMES], dtype=int)
        self.max_half_gap_m = GRIPPER.max_opening / 2

    def _descends(self, b: int, root: int) -> bool:
        while b > 0:
            if b == root:
                return True
            b = self.model.body_parentid[b]
        return False

    @property
    def q(self) -> np.ndarray:
        return self.data.qpos[self.qpos_adr].copy()

    @property
    def qd(self) -> np.ndarray:
        return self.data.qvel[self.dof_adr].copy()

    @property
    def gripper_opening_m(self) -> float:
        """Gap between the finger inner faces [m]."""
        return float(self.data.qpos[self.finger_qpos].sum())

    def place(self, q: np.ndarray, opening_m: float | None = None) -> None:
        """Put the arm at q [rad] at rest (no physics), servo targets included; optionally the gripper gap."""
        d = self.data
        d.qpos[self.qpos_adr] = q
        d.qvel[self.dof_adr] = 0.0
        d.ctrl[self.act] = q
        if opening_m is not None:
            half = float(np.clip(opening_m / 2, 0.0, self.max_half_gap_m))
            d.qpos[self.finger_qpos] = half
            d.qvel[self.finger_dof] = 0.0
            d.ctrl[self.grip_act] = half

    def command(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        """Servo to joints ``q`` [rad], moving at ``qd`` [rad/s] (None: at rest). A MuJoCo position actuator
        damps the joint speed itself (kv qdot), which makes it trail a moving target by kv/kp x the speed
        (0.06-0.075 s: 0.14 rad at 1.9 rad/s); a real joint controller damps the speed error. Commanding
        q + (kv/kp) qd gives exactly that law: kp (q - q_j) + kv (qd - qd_j)."""
        self.data.ctrl[self.act] = q if qd is None else q + self.servo_lag_s * qd

    def grip(self, close: bool) -> None:
        """Close: command a zero gap, so the force limit sets the squeeze; open: the widest gap."""
        self.data.ctrl[self.grip_act] = 0.0 if close else self.max_half_gap_m

    def site_pose(self, site: int) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = self.data.site_xmat[site].reshape(3, 3)
        T[:3, 3] = self.data.site_xpos[site]
        return T

    def lrf_pose(self) -> np.ndarray:
        """T_base_lrf from the current kinematics."""
        return self.site_pose(self.lrf_site)

    def tcp_pose(self) -> np.ndarray:
        return self.site_pose(self.tcp_site)


def attach_robot(spec: mujoco.MjSpec):
    """Attach the robot MJCF to a world spec; returns ``finish(model, data) -> Arm`` (arm at Q_WAIT)."""
    robot = mujoco.MjSpec.from_string(robot_mjcf(with_floor=False))
    spec.attach(robot, frame=spec.worldbody.add_frame(), prefix=PREFIX)

    def finish(model: mujoco.MjModel, data: mujoco.MjData) -> Arm:
        arm = Arm(model, data)
        arm.place(Q_WAIT, GRIPPER.max_opening)
        return arm

    return finish
