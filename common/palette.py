"""Colours the Rerun and Foxglove views share [0-255 RGB], so a scan view, a rejection reason or a path segment
looks the same in both."""

from __future__ import annotations

__all__ = ["FITTED_COLOR", "HAND_COLOR", "HELD_COLOR", "REASON_COLORS", "ROBOT_COLOR", "SEGMENT_COLORS",
           "TRUTH_COLOR", "VIEW_COLORS", "WALL_COLOR"]

VIEW_COLORS = [(66, 135, 245), (245, 166, 35), (80, 200, 120), (220, 80, 200), (200, 200, 60), (60, 200, 200)]
"""One per scan view, in view order."""

REASON_COLORS = {
    "ok": (40, 200, 60), "too_wide": (150, 150, 150), "table": (120, 80, 40), "hand_cloud": (230, 60, 50),
    "hand_object": (240, 150, 30), "bin_wall": (160, 60, 200), "approach": (240, 90, 160),
    "unreachable": (90, 90, 230), "joint_limit": (60, 160, 230), "arm_grasp": (250, 220, 40),
    "arm_pregrasp": (200, 200, 90),
}
"""Grasp candidates: accepted ("ok"), or the first check they failed."""

SEGMENT_COLORS = {"to_pregrasp": (255, 255, 255), "approach": (255, 80, 80), "lift": (255, 160, 60),
                  "to_place": (120, 220, 120), "retreat": (150, 150, 255), "to_wait": (200, 200, 200)}
"""The planned trajectory's segments."""

FITTED_COLOR = (60, 200, 255)
TRUTH_COLOR = (200, 200, 200)
HELD_COLOR = (255, 215, 0)
HAND_COLOR = (40, 200, 60)
ROBOT_COLOR = (150, 160, 175)
WALL_COLOR = (140, 115, 90)
