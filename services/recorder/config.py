"""Recorder configuration."""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["RecorderConfig"]


class RecorderConfig(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    output_dir: Path = Field(default=Path("recordings"), description="where session files go")
    session: str = Field(default="session", pattern=r"^[A-Za-z0-9_\-]+$", description="file name suffix")
    path: Path | None = Field(default=None, description="write exactly this file instead of "
                              "<output_dir>/<UTC stamp>_<session>.mcap")
    keys: str = Field(default="binpick/**", description="key expression recorded")
    flush_s: float = Field(default=1.0, gt=0, le=10, description="longest time between chunk flushes [s]; "
                                                                   "bounds what a crash loses")
    queue_size: int = Field(default=500_000, gt=0, description="samples buffered before drops [count]")
    drain_s: float = Field(default=5.0, ge=0, le=60, description="at stop, longest wait for the other services' "
                           "liveliness to end before the file closes [s]")
    catalogue: str | None = Field(default=None, description="the parts catalogue the stack runs with (a "
                                  "directory or JSON file): its parts' specs go into the file's metadata "
                                  "('binpick.parts') so viewers draw a user's parts as their meshes")
    foxglove: bool = Field(default=True, description="also write Foxglove channels (scans, the arm's links, the "
                           "cell, fitted parts, grasps, path, logs) and the robot's URDF (common.foxglove)")
