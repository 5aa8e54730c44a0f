"""The sim service's configuration (frozen, documented defaults, units in names)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from sim.viewpoints import DEFAULT_VIEWPOINTS, Viewpoint

__all__ = ["SimConfig"]


class SimConfig(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    scene_file: str | None = Field(None, description="scene spec JSON loaded at start (None: the paper scene)")
    catalogue: str | None = Field(None, description="the parts catalogue (a directory or JSON file; None: the "
                                  "built-in primitives), an absolute path")
    viewpoints: tuple[Viewpoint, ...] = DEFAULT_VIEWPOINTS
    scan_mode: Literal["placed", "physics"] = Field(
        "placed", description="placed: the arm is set at each line pose, no physics time passes, and put back "
        "afterwards; physics: the arm moves to each viewpoint and sweeps through physics within the joint limits "
        "(sim.motion), then returns (the request may stay at the end); a request's ``mode`` overrides this")
    scan_line_period_s: float = Field(0.025, gt=0.0, description="physics mode: time per scan line [s]")
    noslip_iterations: int = Field(2, ge=0, le=20, description="MuJoCo noslip passes: piles settle, less creep")
    settle_lin_tol_m_s: float = Field(0.002, gt=0.0, description="pile settled below this speed [m/s]")
    settle_ang_tol_rad_s: float = Field(0.05, gt=0.0, description="... and this angular speed [rad/s]")
    settle_calm_s: float = Field(0.2, ge=0.0, description="... for this long [s]")
    max_tracking_error_rad: float = Field(0.15, gt=0.0, description="protective stop above this [rad]")
    start_tolerance_rad: float = Field(0.05, gt=0.0, description="trajectory start vs current joints [rad]")
    target_match_tol_m: float = Field(0.03, gt=0.0, description="an execute request's target_pose names the "
                                      "object whose centre is nearest it, if within this distance [m]")
    joint_state_period_s: float = Field(0.02, gt=0.0, description="joint_state stream period, physics [s]")
    truth_period_s: float = Field(0.1, gt=0.0, description="truth checked for changes this often [s]")
    truth_change_m: float = Field(5e-4, gt=0.0, description="a pose change above this is published [m]")
    pace: float = Field(0.0, ge=0.0, description="0: as fast as possible; r > 0: at most r x real time")
    gl_backend: Literal["egl", "osmesa"] = "egl"
