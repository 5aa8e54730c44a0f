"""The simulated cell: one MuJoCo world with physical state, and the RPC semantics on it (no I/O).

``SimCore`` answers reset / scan / execute / render with reply messages; expected failures are replies with
``ok=False`` and a reason. ``on_joint_state(JointState)`` is called during motion and ``on_truth(Truth)``
whenever object poses change (after a reset, during and after execution). Deterministic given the scene spec:
the pile comes from its seed, range noise from a generator re-seeded by every reset (so the same spec and seed
give identical scans).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

import mujoco
import numpy as np

from common.errors import BinpickError
from common.messages.base import Pose
from common.messages.limits import joint_motion_problem, joint_range_problem
from common.messages.sim import (
    ClearStopReply,
    ClearStopRequest,
    ContactReport,
    ExecuteReply,
    ExecuteRequest,
    JointState,
    ObjectState,
    RenderReply,
    RenderRequest,
    ResetReply,
    ResetRequest,
    ScanReply,
    ScanRequest,
    SceneSpec,
    Truth,
)
from common.parts import Catalogue, load_catalogue
from common.se3 import matrix_to_quat_wxyz
from sim.arm import attach_robot
from sim.config import SimConfig
from sim.execute import Trajectory, held_object, run_trajectory
from sim.lrf import LRFScan
from sim.scanner import Scanner
from sim.scene import check_models, load_scene, paper_scene
from sim.world import World, build_world, place_clear

__all__ = ["SimCore", "settle"]

log = logging.getLogger(__name__)


def _pose(T: np.ndarray) -> Pose:
    """Pose of a transform known to be rigid (from MuJoCo), without re-validating it (hot path of scans)."""
    q = matrix_to_quat_wxyz(T[:3, :3])
    return Pose.model_construct(position_m=tuple(float(x) for x in T[:3, 3]),
                                quat_wxyz=tuple(float(x) for x in q))


def _finite_or(x: float, fallback: float) -> float:
    """``x`` if finite, else ``fallback`` (a reply never carries NaN: after a divergence the state is reset)."""
    return float(x) if np.isfinite(x) else fallback


def settle(world: World, max_s: float, lin_tol: float, ang_tol: float, calm_s: float) -> tuple[bool, float]:
    """Step physics until every object is slower than the tolerances for calm_s; (settled?, time [s]).

    The robot's collisions are off meanwhile: the pile is poured while the arm waits above it, and nothing
    may land on the hand.
    """
    m = world.model
    g = world.robot.geoms if world.robot is not None else np.zeros(0, dtype=int)
    keep = m.geom_contype[g].copy(), m.geom_conaffinity[g].copy()
    m.geom_contype[g], m.geom_conaffinity[g] = 0, 0
    try:
        t_pour = _pour(world)
        ok, t = _settle(world, max_s, lin_tol, ang_tol, calm_s)
        return ok, t + t_pour
    finally:
        m.geom_contype[g], m.geom_conaffinity[g] = keep


def _pour(world: World) -> float:
    """Drop the pending pile objects one by one, each onto those already there; the physics time [s]."""
    pending = world.pending_pile
    if not pending:
        return 0.0
    m, d = world.model, world.data
    pile = world.scene.pile
    t0 = d.time
    for k, T in pending:
        place_clear(world, k, T, pile.clearance_m)
        mujoco.mj_forward(m, d)
        for _ in range(max(1, round(pile.pour_interval_s / m.opt.timestep))):
            mujoco.mj_step(m, d)
    world.pending_pile = []
    return d.time - t0


def _settle(world: World, max_s: float, lin_tol: float, ang_tol: float, calm_s: float) -> tuple[bool, float]:
    m, d = world.model, world.data
    t0, calm_since = d.time, None
    check = max(1, round(0.01 / m.opt.timestep))
    k = 0
    while d.time - t0 < max_s:
        mujoco.mj_step(m, d)
        k += 1
        if k % check:
            continue
        sp = world.object_speeds()
        if len(sp) == 0 or (sp[:, 0].max() < lin_tol and sp[:, 1].max() < ang_tol):
            calm_since = d.time if calm_since is None else calm_since
            if d.time - calm_since >= calm_s:
                return True, d.time - t0
        else:
            calm_since = None
    return False, d.time - t0


def _line_run(q_lines: np.ndarray, lines: tuple[int, int] | None) -> np.ndarray:
    """Lines first..last (inclusive; backwards if last < first) of a view's solved lines (None: all)."""
    if lines is None:
        return q_lines
    a, b = lines
    return q_lines[a:b + 1] if a <= b else q_lines[b:a + 1][::-1]


class SimCore:
    def __init__(self, cfg: SimConfig | None = None, catalogue: Catalogue | None = None,
                 on_joint_state: Callable[[JointState], None] | None = None,
                 on_truth: Callable[[Truth], None] | None = None):
        self.cfg = cfg or SimConfig()
        self.catalogue = catalogue or load_catalogue(self.cfg.catalogue)
        self.on_joint_state, self.on_truth = on_joint_state, on_truth
        self.scanner = Scanner(self.cfg.viewpoints)
        self.lock = threading.RLock()  # one physical world: requests are served one at a time
        self.world: World | None = None
        self._renderer = None
        self._rng = np.random.default_rng(0)
        self._last_truth: np.ndarray | None = None
        self._stop = ""  # the protective stop in effect ("" none): every motion is refused until it is cleared
        scene = load_scene(self.cfg.scene_file) if self.cfg.scene_file else None
        reply = self.reset(ResetRequest(scene=scene))
        if not reply.ok:
            raise BinpickError(f"cannot load the start scene: {reply.reason}")

    # --- state ---------------------------------------------------------------------------------------------
    def objects(self) -> tuple[ObjectState, ...]:
        w = self.world
        return tuple(ObjectState(name=n, model_id=mid, T_base_object=Pose.from_matrix(T))
                     for n, mid, T in zip(w.object_names, w.object_models, w.object_poses(), strict=True))

    def joint_state(self) -> JointState:
        a, d = self.world.robot, self.world.data
        return JointState(t_sim_s=d.time, q_rad=tuple(a.q), qd_rad_s=tuple(a.qd),
                          gripper_opening_m=a.gripper_opening_m)

    def truth(self) -> Truth:

        return Truth(t_sim_s=self.world.data.time, objects=self.objects(), held=held_object(self.world))

    def publish_state(self) -> None:
        """Publish the current joint state and truth (e.g. once the streams are wired)."""
        if self.on_joint_state is not None:
            self.on_joint_state(self.joint_state())
        self._publish_truth(force=True)

    def _publish_truth(self, force: bool = False) -> None:
        P = self.world.object_poses()
        if not force and self._last_truth is not None and self._last_truth.shape == P.shape:
            if np.abs(P[:, :3, :] - self._last_truth[:, :3, :]).max() < self.cfg.truth_change_m:
                return
        self._last_truth = P
        if self.on_truth is not None:
            self.on_truth(self.truth())

    # --- RPC -----------------------------------------------------------------------------------------------
    def reset(self, req: ResetRequest) -> ResetReply:
        scene: SceneSpec = req.scene or paper_scene()
        bad = check_models(scene, self.catalogue)
        if bad:
            return ResetReply(ok=False, reason=bad, scene_name=scene.name)
        with self.lock:
            try:
                world = build_world(scene, self.catalogue, attach_robot)
            except (BinpickError, ValueError) as exc:
                return ResetReply(ok=False, reason=f"scene '{scene.name}' cannot be built: {exc}")
            world.model.opt.noslip_iterations = self.cfg.noslip_iterations
            c = self.cfg
            ok, t = settle(world, scene.settle_max_s, c.settle_lin_tol_m_s, c.settle_ang_tol_rad_s,
                           c.settle_calm_s)
            self.world = world
            self._stop = ""  # a new world: the arm stands at the waiting posture
            self._rng = np.random.default_rng([scene.seed, 2])
            if self._renderer is not None:
                self._renderer.close()
                self._renderer = None
            self.publish_state()
            log.info("reset to scene '%s': %d objects, settled=%s after %.2f s", scene.name,
                     len(world.object_names), ok, t)
            return ResetReply(scene_name=scene.name, objects=self.objects(), settled=ok, settle_time_s=t)

    def scan(self, req: ScanRequest) -> ScanReply:
        unknown = [v for v in req.viewpoints if v not in self.scanner.viewpoints]
        if unknown:
            return ScanReply(ok=False, reason=f"unknown viewpoints {unknown}; configured: "
                             f"{', '.join(self.scanner.viewpoints)}")
        with self.lock:
            w, lrf = self.world, self.world.scene.lrf
            solved = [self.scanner.sweep(w, v, lrf.lines_per_view).q_rad for v in req.viewpoints]
            runs = req.lines or (None,) * len(solved)
            if req.lines is not None and max(max(run) for run in req.lines) >= lrf.lines_per_view:
                return ScanReply(ok=False, reason=f"lines {req.lines}: a view has {lrf.lines_per_view} lines "
                                 f"(0..{lrf.lines_per_view - 1})")
            views: list[tuple[str, np.ndarray]] = [(v, _line_run(q, run))
                                                   for v, q, run in zip(req.viewpoints, solved, runs, strict=True)]
            views += [(js.name, self.scanner.joint_sweep(js, lrf.lines_per_view)) for js in req.sweeps]
            t0 = time.perf_counter()
            mode = req.mode or self.cfg.scan_mode
            robot_s = 0.0
            if mode == "placed":
                scans = [self.scanner.placed(w, q_lines, lrf, self._rng) for _, q_lines in views]
            else:
                scans, robot_s = self.scanner.physics(w, [q for _, q in views], lrf, self._rng,
                                                      self.cfg.scan_line_period_s, req.return_to_start, self._tick)
                self._publish_truth()
            compute = time.perf_counter() - t0
            s = LRFScan.concat(scans)
            return ScanReply(points=s.points, origins=s.origins, view_names=tuple(v for v, _ in views),
                             view_counts=tuple(len(x.points) for x in scans),
                             T_base_sensor=tuple(_pose(T) for T in s.T_base_sensor),
                             line_counts=tuple(len(x.T_base_sensor) for x in scans), compute_s=compute,
                             duration_s=robot_s, q_final_rad=tuple(float(x) for x in w.robot.q),
                             q_first_rad=tuple(float(x) for x in views[0][1][0]) if views else None,
                             solved_q_rad=np.vstack(solved).astype(np.float32) if solved else np.zeros((0, 6),
                                                                                                      np.float32),
                             solved_counts=tuple(len(q) for q in solved))

    def _tick(self, t: float) -> None:
        if self.on_joint_state is not None:
            self.on_joint_state(self.joint_state())
        if t % self.cfg.truth_period_s < self.cfg.joint_state_period_s:
            self._publish_truth()

    def execute(self, req: ExecuteRequest) -> ExecuteReply:
        """Run the trajectory, or refuse it with the arm unmoved: a protective stop in effect, a start away from
        the current joints, an unknown target, or a trajectory the arm cannot follow (checked here as well as by
        the schema: an in-process caller can skip the schema). A motion that stops latches a protective stop."""
        with self.lock:
            w = self.world
            if self._stop:
                return self._refused(f"protective stop in effect ({self._stop}); the arm does not move until the "
                                     "cell clears it (sim/clear_stop)")
            if req.target is not None and req.target not in w.object_names:
                return self._refused(f"unknown target '{req.target}'; objects: {', '.join(w.object_names)}")
            times = np.asarray(req.times_s, dtype=float)
            q = np.asarray(req.q_rad, dtype=float)
            problem = (None if len(times) == len(q) and np.all(np.diff(times) > 0) and np.isfinite(times).all()
                       else "times_s: must be finite, increase strictly and match q_rad's rows")
            problem = problem or joint_range_problem(q, "q_rad") or joint_motion_problem(times, q)
            if problem:
                return self._refused(f"cannot execute: {problem}")
            target = req.target if req.target is not None else self._match_target(req.target_pose)
            off = float(np.abs(q[0] - w.robot.q).max())
            if off > self.cfg.start_tolerance_rad:
                return self._refused(f"trajectory starts {off:.3f} rad from the current joints "
                                     f"{np.round(w.robot.q, 3).tolist()} (tolerance {self.cfg.start_tolerance_rad} "
                                     "rad)")
            traj = Trajectory(times, q, tuple((e.time_s, e.command == "close", e.width_m) for e in req.gripper))
            out = run_trajectory(w, traj, target, req.settle_s, self.cfg.max_tracking_error_rad,
                                 on_tick=self._tick, tick_period_s=self.cfg.joint_state_period_s,
                                 pace=self.cfg.pace)
            if not out.completed:
                self._stop = out.reason
                log.warning("protective stop latched: %s", out.reason)
            self._publish_truth()
            contacts = tuple(ContactReport(robot_part=p, other=o, first_time_s=v[0], max_depth_m=v[1])
                             for (p, o), v in sorted(out.contacts.pairs.items(), key=lambda kv: kv[1][0]))
            return ExecuteReply(ok=out.completed, reason=out.reason, completed=out.completed,
                                stopped=bool(self._stop), duration_s=out.duration_s,
                                tracking_error_max_rad=out.tracking_error_max_rad, target=target,
                                tracking_error_final_rad=_finite_or(out.tracking_error_final_rad, 1e3),
                                contacts=contacts, held=out.held, lifted_m=_finite_or(out.lifted_m, 0.0),
                                q_final_rad=tuple(_finite_or(x, 0.0) for x in w.robot.q),
                                gripper_opening_m=_finite_or(w.robot.gripper_opening_m, 0.0),
                                objects=self.objects(), wall_time_s=out.wall_time_s)

    def _refused(self, reason: str) -> ExecuteReply:
        """Not executed: the arm where it is, ``completed=False`` and the reason."""
        a = self.world.robot
        return ExecuteReply(ok=False, reason=reason, completed=False, stopped=bool(self._stop),
                            q_final_rad=tuple(a.q), gripper_opening_m=a.gripper_opening_m, objects=self.objects())

    def clear_stop(self, req: ClearStopRequest) -> ClearStopReply:
        """Clear the protective stop in effect (the cell's call, after it has decided how to move away)."""
        with self.lock:
            was, self._stop = self._stop, ""
        if was:
            log.info("protective stop cleared (%s): %s", req.reason, was)
        return ClearStopReply(cleared=bool(was), stop_reason=was)

    def _match_target(self, pose: Pose | None) -> str | None:
        """The object whose centre is nearest ``pose``'s position, within the match tolerance; else None."""
        w = self.world
        if pose is None or not w.object_names:
            return None
        d = np.linalg.norm(w.object_poses()[:, :3, 3] - np.asarray(pose.position_m), axis=1)
        k = int(np.argmin(d))
        return w.object_names[k] if d[k] <= self.cfg.target_match_tol_m else None

    def render(self, req: RenderRequest) -> RenderReply:
        import base64

        from sim.render import CellRenderer, RenderError, encode_png

        with self.lock:
            try:
                if self._renderer is None:
                    self._renderer = CellRenderer(self.world.model, self.cfg.gl_backend)
                img = self._renderer.render(self.world.data, req.width, req.height, req.lookat_m,
                                            req.distance_m, req.azimuth_deg, req.elevation_deg)
            except RenderError as exc:
                return RenderReply(ok=False, reason=str(exc))
            return RenderReply(png_b64=base64.b64encode(encode_png(img)).decode("ascii"),
                               width=req.width, height=req.height)
