"""The published figures of Hikizu, Mikami and Seki (2016), section 3 (the bin-picking experiment), as data.

The paper's text is not shipped with the project: what ``binpick paper`` and ``docs/PAPER.md`` quote is here.

Frames and conventions (how the numbers are read):
- Positions are in the paper's robot frame (Sigma_A, Fig. 1) [mm]: x ahead of the robot, z up. Our base frame
  has the same x and y; its z is the paper's shifted by ``paper_table_z_m`` (see there).
- Angles are the fixed-axis x-y-z angles of ``common.se3.rpy_deg_from_matrix`` (R = Rz(th_z) Ry(th_y) Rx(th_x))
  of the model frame whose z axis is the cylinder's axis. Read this way the three axes come out horizontal
  (z components 0.02, -0.07, 0.10), the second and third targets parallel (yaw 18.6 and 19.6 deg, 2.3 deg
  apart in 3-D) and the first across them (yaw 119 deg): the scene of Fig. 12, one cylinder across two.
"""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["FIG14", "SETUP", "TABLE1", "TABLE2", "TARGETS", "Fig14", "PaperPose", "Setup", "paper_table_z_m"]


class PaperPose(NamedTuple):
    """One row of Table 1 or 2: position [mm] and angles [deg]; ``e_mm`` where a figure gives it."""

    x_mm: float
    y_mm: float
    z_mm: float
    th_x_deg: float
    th_y_deg: float
    th_z_deg: float
    e_mm: float | None = None
    lying_on: str = "table"  # what the cylinder rests on: "table" or "two cylinders" (the frame fit uses it)


class Fig14(NamedTuple):
    """Section 3.1 and Fig. 14: the multi-start ICP's results on the first scan."""

    converged: int = 36
    under_threshold: int = 11  # e below the 10 mm threshold
    on_upper: int = 6  # of those 11, converged on the upper object (Fig. 14(a))
    on_lower: int = 5  # of those 11, on the lower objects (Fig. 14(b))
    local_minima: int = 25  # "all except for those results": 36 - 6 - 5
    local_minima_under_threshold: int = 0  # implied: every result under the threshold was on an object
    on_object_over_threshold: int = 0  # implied: every result over it was a miss
    e_matched_upper_mm: float = 7.2  # Fig. 14(a), an example
    e_matched_lower_mm: float = 9.6  # Fig. 14(b), an example
    e_unmatched_mm: float = 12.3  # Fig. 14(c), an example of a local minimum


class Setup(NamedTuple):
    """Section 3: the scene, the measurement and the outcome."""

    objects: int = 3  # cylinders, stacked as in Fig. 12 (one across two)
    views: tuple[str, ...] = ("front", "up", "left", "right")
    points: int = 9000  # "the measuring result have about 9000 points"
    lrf_precision_mm: float = 10.0  # "the official precision of LRF"
    e_threshold_mm: float = 10.0  # the threshold on e (Eq. 1), set equal to the precision
    order: str = "the upper object first, then the one nearest the robot"
    picked: int = 3  # each object taken in turn, without colliding with the others


SETUP = Setup()
FIG14 = Fig14()
TABLE1 = {"first": PaperPose(540, 7, 83, -93, -108, 32, FIG14.e_matched_upper_mm, "two cylinders")}
TABLE2 = {"second": PaperPose(524, 73, 7, -94, -6, -71, 8.3),  # e: Fig. 16(a)
          "third": PaperPose(556, -47, 20, 97, -149, -74, 7.8)}  # e: Fig. 17(a)
TARGETS = {**TABLE1, **TABLE2}


def paper_table_z_m(radius_m: float) -> float:
    """Where the table top lies in the paper's frame [m]: the least-squares fit of the three targets' z to
    cylinders of radius ``radius_m`` resting as Fig. 12 shows (a lower one's centre r above the table, the one
    across them 3 r). For r = 30 mm: -13.3 mm (the lower ones' z of 7 and 20 mm are under r, so the paper's
    origin sits above the table top, e.g. on the robot's mounting plate). Our base frame has the table top at
    z = 0, so z_paper = z_base + paper_table_z_m."""
    rest = {"table": 1.0, "two cylinders": 3.0}
    offsets = [p.z_mm / 1000 - rest[p.lying_on] * radius_m for p in TARGETS.values()]
    return sum(offsets) / len(offsets)
