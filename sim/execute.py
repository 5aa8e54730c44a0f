"""Execution: a timed joint trajectory and gripper events, tracked by the position servos in physics.

The servo target is the linear interpolation of the waypoints at the physics time since the start (held at the
first waypoint before it, at the last after it, for ``settle_s`` more), with its speed fed forward
(``Arm.command``: the servos track a moving target instead of trailing it by kv/kp x the speed). A gripper
"close" commands a zero gap (the force limit sets the squeeze), "open" its width (the finger gap [m], capped at
the widest; None: the widest). A tracking error above ``max_tracking_error_rad`` (or not a number) is a
protective stop: the servos hold where the arm is and the trajectory is not completed; so is physics that
diverged (MuJoCo's bad-acceleration warning: it resets the state), which ends the run at once. Contacts of any
robot geom with anything but the target are collected by name; at the end an object touched by both fingers is
"held", and its rise since the start is "lifted".
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from sim.arm import part_name
from sim.world import World

__all__ = ["ContactLog", "ExecOutcome", "Trajectory", "grip", "held_object", "run_trajectory"]


@dataclass(frozen=True)
class Trajectory:
    """times_s (N,) strictly increasing [s]; q_rad (N, 6) [rad]; gripper [(time_s, close?[, width_m])]
    (``width_m`` [m] for an open: the finger gap; None or left out: fully open)."""

    times_s: np.ndarray
    q_rad: np.ndarray
    gripper: tuple[tuple, ...] = ()

    def at(self, t: float) -> np.ndarray:
        """Servo target at time t [s] (linear between waypoints, clamped at the ends)."""
        ts, q = self.times_s, self.q_rad
        if t <= ts[0]:
            return q[0]
        if t >= ts[-1]:
            return q[-1]
        i = int(np.searchsorted(ts, t, side="right")) - 1
        a = (t - ts[i]) / (ts[i + 1] - ts[i])
        return q[i] + a * (q[i + 1] - q[i])

    def velocity(self, t: float) -> np.ndarray:
        """Reference joint speed at time t [rad/s]: the slope of the waypoint piece (zero outside)."""
        ts, q = self.times_s, self.q_rad
        if t <= ts[0] or t >= ts[-1]:
            return np.zeros(q.shape[1])
        i = int(np.searchsorted(ts, t, side="right")) - 1
        return (q[i + 1] - q[i]) / (ts[i + 1] - ts[i])


@dataclass
class ContactLog:
    """(robot part, other) -> [first time [s], max depth [m]]."""

    pairs: dict[tuple[str, str], list[float]] = field(default_factory=dict)

    def add(self, part: str, other: str, t: float, depth: float) -> None:
        rec = self.pairs.get((part, other))
        if rec is None:
            self.pairs[(part, other)] = [t, depth]
        elif depth > rec[1]:
            rec[1] = depth


@dataclass(frozen=True)
class ExecOutcome:
    completed: bool
    reason: str
    duration_s: float
    tracking_error_max_rad: float
    tracking_error_final_rad: float
    contacts: ContactLog
    held: str | None
    lifted_m: float
    wall_time_s: float


def held_object(world: World) -> str | None:
    """The object touching both fingers, if any."""
    d, arm = world.data, world.robot
    touch: dict[str, set[int]] = {}
    fingers = {int(g): i for i, g in enumerate(arm.finger_geoms)}
    for g1, g2 in d.contact.geom[:d.ncon]:
        for f, o in ((int(g1), int(g2)), (int(g2), int(g1))):
            if f in fingers and o not in fingers:
                touch.setdefault(world.geom_owner[o], set()).add(fingers[f])
    both = [name for name, fs in touch.items() if len(fs) == 2 and name in world.object_names]
    return both[0] if both else None


def grip(world: World, close: bool, width_m: float | None = None) -> None:
    """Command the gripper servo: close (zero gap, force-limited) or open to ``width_m`` [m] (None: widest)."""
    arm = world.robot
    if close or width_m is None:
        arm.grip(close)
        return
    world.data.ctrl[arm.grip_act] = float(np.clip(width_m / 2, 0.0, arm.max_half_gap_m))


def run_trajectory(world: World, traj: Trajectory, target: str | None = None, settle_s: float = 0.3,
                   max_tracking_error_rad: float = 0.15, on_tick: Callable[[float], None] | None = None,
                   tick_period_s: float = 0.02, pace: float = 0.0) -> ExecOutcome:
    """Run a trajectory from the world's current state. ``on_tick(t)`` runs every ``tick_period_s`` of
    physics time (joint-state publishing); ``pace`` > 0 keeps physics at most ``pace`` x real time."""
    m, d, arm = world.model, world.data, world.robot
    dt = m.opt.timestep
    n_steps = int(np.ceil((traj.times_s[-1] + settle_s) / dt))
    is_robot = np.zeros(m.ngeom, dtype=bool)
    is_robot[arm.geoms] = True
    owner = world.geom_owner
    z0 = {n: world.data.xpos[b][2] for n, b in zip(world.object_names, world.object_bodies, strict=True)}
    events = sorted(((float(e[0]), bool(e[1]), e[2] if len(e) > 2 else None) for e in traj.gripper),
                    key=lambda e: (e[0], e[1]))
    ev = 0
    log = ContactLog()
    err_max, err = 0.0, 0.0
    completed, reason = True, ""
    tick_every = max(1, round(tick_period_s / dt))
    t_start, wall0 = d.time, time.perf_counter()
    hold_q: np.ndarray | None = None
    bad_qacc = d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number
    for k in range(n_steps):
        t = k * dt
        while ev < len(events) and events[ev][0] <= t:
            grip(world, events[ev][1], events[ev][2])
            ev += 1
        q_cmd = traj.at(t) if hold_q is None else hold_q
        arm.command(q_cmd, traj.velocity(t) if hold_q is None else None)  # the reference speed fed forward
        mujoco.mj_step(m, d)
        if d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > bad_qacc:
            # MuJoCo reset the state after the physics diverged: the motion did not happen as commanded
            completed = False
            reason = f"protective stop at t = {t:.3f} s: the physics diverged (MuJoCo reset the state)"
            break
        err = float(np.abs(arm.q - q_cmd).max())
        if hold_q is None:
            err_max = max(err_max, err) if np.isfinite(err) else err_max
            if not err <= max_tracking_error_rad:  # NaN counts as a stop, not as within tolerance
                completed = False
                reason = f"protective stop at t = {t:.3f} s: tracking error {err:.3f} rad > " \
                         f"{max_tracking_error_rad} rad"
                hold_q = arm.q
        if d.ncon:
            g = d.contact.geom[:d.ncon]
            r1, r2 = is_robot[g[:, 0]], is_robot[g[:, 1]]
            for i in np.flatnonzero(r1 ^ r2):
                rg, og = (g[i, 0], g[i, 1]) if r1[i] else (g[i, 1], g[i, 0])
                other = owner[og]
                if other != target:
                    depth = max(0.0, -float(d.contact.dist[i]))
                    log.add(part_name(owner[rg]), other, d.time - t_start, depth)
        if on_tick is not None and k % tick_every == 0:
            on_tick(d.time - t_start)
        if pace > 0:
            ahead = (d.time - t_start) / pace - (time.perf_counter() - wall0)
            if ahead > 0.005:
                time.sleep(ahead)
    held = held_object(world)
    lifted = float(d.xpos[world.object_bodies[world.object_index(held)]][2] - z0[held]) if held else 0.0
    return ExecOutcome(completed=completed, reason=reason, duration_s=float(d.time - t_start),
                       tracking_error_max_rad=err_max, tracking_error_final_rad=err, contacts=log, held=held,
                       lifted_m=lifted, wall_time_s=time.perf_counter() - wall0)
