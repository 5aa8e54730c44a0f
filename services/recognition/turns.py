"""Turned poses of a fit: the rotations that map the model frame's axes onto one another (half and quarter
turns about them, the 24 signed permutations), modulo the part's own symmetry.

A part's frame is its principal axes of inertia (``common.parts``), and the local minima a fit of a part of
any shape falls into are mostly such turns of the true pose: a bolt end for end (a half turn), a T-pipe
fitting with its run where its branch is (a quarter turn about the axis normal to both), a bracket upside
down. The search refits every selected pose from each turn and keeps a turn that explains the measured points
better (``search._turned``)."""

from __future__ import annotations

from functools import lru_cache
from itertools import permutations, product

import numpy as np

from services.recognition.score import symmetry_rotations

__all__ = ["axis_turns"]


def _signed_permutations() -> list[np.ndarray]:
    """The 24 proper rotations among the signed permutation matrices, identity first."""
    out = []
    for perm in permutations(range(3)):
        for signs in product((1.0, -1.0), repeat=3):
            G = np.zeros((3, 3))
            G[range(3), perm] = signs
            if np.linalg.det(G) > 0:
                out.append(G)
    out.sort(key=lambda G: -np.trace(G))  # the identity (trace 3) first
    return out


@lru_cache(maxsize=32)
def _turns(symmetry) -> np.ndarray:
    sym = symmetry_rotations(symmetry)
    kept: list[np.ndarray] = [np.eye(3)]
    for G in _signed_permutations()[1:]:
        # pose R G equals pose R K S for a kept K and a symmetry S when K^T G is one of the symmetries
        if not any(np.abs(np.einsum("ji,jk->ik", K, G)[None] - sym).max(axis=(1, 2)).min() < 1e-6
                   for K in kept):
            kept.append(G)
    return np.array(kept[1:]).reshape(-1, 3, 3)


def axis_turns(symmetry) -> np.ndarray:
    """(K, 3, 3) rotations G (model frame; a pose R turns to R G): the signed permutations other than the
    identity, one of each class of poses the part's ``symmetry`` makes equal (a part with no symmetry: 23)."""
    return _turns(symmetry)
