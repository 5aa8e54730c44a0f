"""``register(bus, cfg)``: serve ``binpick/path/plan`` (wiring only; the planning is ``core.plan_path``).

Contract (tests/test_path_service.py, tests/test_path_core.py)
- ``PathRequest`` -> ``PathReply`` with the same ``request_id``; ok: a timed trajectory in ExecuteRequest's
  shape (``times_s``, ``q_rad``, ``gripper``) and its segments (waiting -> [sub-target] -> pre-grasp ->
  approach -> close -> lift -> [sub-target] -> place -> open -> retreat -> waiting), each with its planner,
  IK branch, phi_s and check.
- Expected failures are ``ok=False`` with a ``reason`` and ``rejections`` (stage, grasp, branch, why): an
  unreachable place pose or sub-target, a sub-target or joint vector outside the limits, a cloud with
  non-finite points, an unknown target or model, no free route for any grasp (also after the fallback).
- Contract violations (not JSON, schema errors such as a NaN joint or pose) are error replies from the bus;
  the service keeps serving.
"""

from __future__ import annotations

import logging
from typing import Any

from common.messages.path import PathReply, PathRequest
from services.path.config import PathConfig
from services.path.core import plan_path
from services.path.inputs import default_catalogue

__all__ = ["KEY", "register"]

KEY = "path/plan"
log = logging.getLogger(__name__)


def _warm_up(cfg: PathConfig) -> None:
    """Fill the caches the first request would otherwise pay for (~0.2 s, and ~0.9 s for TOPP-RA's import
    and its constraints at the configured limits): the robot's self-collision model, the IK of the configured
    sub-targets and place pose, one timed leg."""
    import numpy as np

    from common.robot import ACC_LIMITS, VEL_LIMITS
    from services.path.checker import robot_self_checker
    from services.path.inputs import ik_branches
    from services.path.motion import time_path

    q = np.asarray(cfg.q_wait, dtype=float)
    time_path(np.vstack([q, q + 0.05]), VEL_LIMITS * cfg.velocity_scale, ACC_LIMITS * cfg.acceleration_scale,
              cfg.sample_period_s)

    robot_self_checker()
    for st in cfg.sub_targets:
        if st.T_base_tcp is not None:
            ik_branches(st.T_base_tcp.to_matrix(), cfg.q_wait)
    ik_branches(cfg.T_base_place.to_matrix(), cfg.q_wait)


def register(bus: Any, cfg: PathConfig) -> None:
    """Serve path planning on ``KEY``; the catalogue is loaded once here, not per request."""
    catalogue = default_catalogue(cfg.catalogue_file)
    _warm_up(cfg)

    def handle(req: PathRequest) -> PathReply:
        reply = plan_path(req, cfg, catalogue)
        log.info("plan %s: ok=%s planner=%s cost=%.2f rad in %.1f ms%s", req.request_id, reply.ok,
                 reply.planner or "-", reply.total_cost_rad, reply.timings.total_s * 1e3,
                 "" if reply.ok else f" ({reply.reason})")
        return reply

    bus.serve(KEY, PathRequest, handle)
