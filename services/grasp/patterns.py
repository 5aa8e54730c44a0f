"""The paper's five search patterns (Fig. 8) as a table of candidate parameters, and the hand poses they give.

Every candidate starts from the Fig. 7 frame R0 at a point ``s`` on the grasp axis (the TCP on the axis) and
is turned in the hand frame:

    R = R0 . Rx(turn + roll) . Rz(pi if flipped) . Ry(pitch) . Rz(yaw)

- (a) ``horizontal``: s swept along the axis, no turn: X_E stays parallel to the axis;
- (b) ``pitch``: tilted about Y_E (the closing direction) by +-pitch at positions along the axis;
- (c) ``roll``: turned about the axis (= X_E) by +-roll, the approach moving round the object; X_E stays
  parallel; for a square pillar the roll is its symmetry turns (the other faces);
- (d) ``yaw_end``: at both ends of the axis span, turned about Z_E (the approach) by +-yaw;
- (e) ``pitch_end``: at both ends, tilted about Y_E by +-pitch.
A square pillar's patterns (a), (b), (d), (e) run at every face turn. At angle 0 every pattern is X_E parallel
to the axis; otherwise X_E leaves it by exactly the pattern's angle (pitch, yaw) or not at all (roll).
Lengths [m], angles [rad].
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from common.messages.grasp import PATTERN_NAMES
from common.robot import GRIPPER
from services.grasp.config import PatternConfig
from services.grasp.frames import AxisFrame, rot_stack_x, rot_stack_y, rot_stack_z

__all__ = ["Candidates", "generate", "grasp_set_candidates", "hand_poses", "sweep"]


class Candidates(NamedTuple):
    """Per candidate (N,): ``pattern`` (index into ``PATTERN_NAMES``), ``s`` [m] along the axis, ``angle``
    [rad] of its pattern, ``turn`` (face turn index), ``flip`` (X_E along -axis); ``T`` (N, 4, 4) the TCP;
    ``quality`` in [0, 1] and ``width`` [m] of a grasp of the part's grasp set ('antipodal'; 0 and NaN for
    the patterns)."""

    pattern: np.ndarray
    s: np.ndarray
    angle: np.ndarray
    turn: np.ndarray
    flip: np.ndarray
    T: np.ndarray
    quality: np.ndarray
    width: np.ndarray

    @classmethod
    def concat(cls, parts: list[Candidates]) -> Candidates:
        """The candidates of ``parts`` one after the other."""
        return cls(*(np.concatenate(f) for f in zip(*parts, strict=True)))


def sweep(max_v: float, step: float) -> np.ndarray:
    """+-step, +-2 step, ... up to +-max_v (0 excluded), ordered by size then sign."""
    k = np.arange(1, int(np.floor(max_v / step + 1e-9)) + 1)
    return np.column_stack([k * step, -k * step]).ravel()


def _positions(lo: float, hi: float, step: float) -> np.ndarray:
    if hi < lo:
        return np.array([(lo + hi) / 2])
    n = int(np.floor((hi - lo) / step + 1e-9))
    s = lo + step * np.arange(n + 1)
    return s + ((hi - lo) - step * n) / 2  # centred in the span


def generate(frame: AxisFrame, cfg: PatternConfig, patterns: tuple[str, ...] | None = None) -> Candidates:
    """All candidates of the enabled patterns for one grasp axis."""
    enabled = set(patterns if patterns is not None else cfg.enabled)
    inset = GRIPPER.finger_width / 2 + cfg.end_inset_m
    lo, hi = frame.span[0] + inset, frame.span[1] - inset
    fine = _positions(lo, hi, cfg.axis_step_m)
    coarse = _positions(lo, hi, cfg.angle_axis_step_m)
    ends = np.array([lo, hi]) if hi > lo else np.array([(lo + hi) / 2])
    turns = np.arange(frame.n_turns)
    rows: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]] = []  # (pattern, s, angle, turn) grids

    def add(name: str, s: np.ndarray, angles: np.ndarray, turn_set: np.ndarray) -> None:
        if name not in enabled or len(s) == 0 or len(angles) == 0:
            return
        S, A, K = np.meshgrid(s, angles, turn_set, indexing="ij")
        rows.append((PATTERN_NAMES.index(name), S.ravel(), A.ravel(), K.ravel()))

    add("horizontal", fine, np.zeros(1), turns[:1])
    add("pitch", coarse, sweep(cfg.pitch_max_rad, cfg.pitch_step_rad), turns)
    if frame.n_turns > 1:  # discrete symmetry: roll = the other face turns
        add("roll", fine, np.zeros(1), turns[1:])
    else:
        add("roll", coarse, sweep(cfg.roll_max_rad, cfg.roll_step_rad), turns)
    add("yaw_end", ends, sweep(cfg.yaw_end_max_rad, cfg.yaw_end_step_rad), turns)
    add("pitch_end", ends, sweep(cfg.pitch_end_max_rad, cfg.pitch_end_step_rad), turns)
    if not rows:
        z = np.zeros(0)
        return Candidates(z.astype(int), z, z, z.astype(int), z.astype(bool), np.zeros((0, 4, 4)), z, z)
    pat = np.concatenate([np.full(len(r[1]), r[0]) for r in rows])
    s = np.concatenate([r[1] for r in rows])
    ang = np.concatenate([r[2] for r in rows])
    turn = np.concatenate([r[3] for r in rows]).astype(int)
    flips = (False, True) if cfg.both_hand_directions else (False,)
    n = len(pat)
    pat, s, ang, turn = (np.tile(a, len(flips)) for a in (pat, s, ang, turn))
    flip = np.repeat(np.array(flips), n)
    return Candidates(pat, s, ang, turn, flip, hand_poses(frame, pat, s, ang, turn, flip), np.zeros(len(pat)),
                      np.full(len(pat), np.nan))


def hand_poses(frame: AxisFrame, pattern: np.ndarray, s: np.ndarray, angle: np.ndarray, turn: np.ndarray,
               flip: np.ndarray) -> np.ndarray:
    """The TCP poses T_base_tcp (N, 4, 4) of candidates given by their parameters (see the module doc)."""
    n = len(pattern)
    name = np.asarray(PATTERN_NAMES)[pattern] if n else np.zeros(0, dtype=str)
    zero = np.zeros(n)
    roll = np.where(name == "roll", angle, zero) + turn * frame.turn_rad
    pitch = np.where((name == "pitch") | (name == "pitch_end"), angle, zero)
    yaw = np.where(name == "yaw_end", angle, zero)
    R = (frame.R0 @ rot_stack_x(roll) @ rot_stack_z(np.where(flip, np.pi, 0.0)) @ rot_stack_y(pitch)
         @ rot_stack_z(yaw))
    T = np.zeros((n, 4, 4))
    T[:, :3, :3] = R
    T[:, :3, 3] = frame.origin + s[:, None] * frame.direction
    T[:, 3, 3] = 1.0
    return T


def grasp_set_candidates(frame: AxisFrame, T_base_object: np.ndarray, grasps) -> Candidates:
    """The grasps of a part's own grasp set (``PartGrasp`` in the model frame) at the fitted pose, pattern
    'antipodal': ``s`` the TCP's position along the grasp axis, no angle, turn or flip."""
    n = len(grasps)
    T = np.asarray(T_base_object, dtype=float) @ np.array([g.T_object_tcp for g in grasps]).reshape(n, 4, 4)
    z = np.zeros(n)
    return Candidates(np.full(n, PATTERN_NAMES.index("antipodal")), (T[:, :3, 3] - frame.origin) @ frame.direction,
                      z, z.astype(int), z.astype(bool), T, np.array([g.quality for g in grasps], dtype=float),
                      np.array([g.width_m for g in grasps], dtype=float))
