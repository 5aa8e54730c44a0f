"""Target choice (pure): the paper takes the upper object first, then the one nearest the robot."""

from __future__ import annotations

import numpy as np

from common.messages.recognition import Detection

__all__ = ["order_targets"]


def order_targets(detections: list[Detection], policy: str = "upper_then_nearest",
                  upper_tolerance_m: float = 0.02) -> list[int]:
    """Indices of ``detections`` in the order to try them.

    ``upper_then_nearest``: objects whose centre is within ``upper_tolerance_m`` [m] of the highest centre come
    first, nearest the robot (base origin, horizontal distance) first among them; then the rest by height,
    then distance. ``nearest``: by horizontal distance only. ``upper``: by height only.
    """
    if not detections:
        return []
    p = np.array([d.T_base_object.position_m for d in detections])
    dist = np.hypot(p[:, 0], p[:, 1])
    z = p[:, 2]
    if policy == "nearest":
        return [int(i) for i in np.lexsort((-z, dist))]
    if policy == "upper":
        return [int(i) for i in np.lexsort((dist, -z))]
    layer = np.floor((z.max() - z) / max(upper_tolerance_m, 1e-9)).astype(int)
    layer = np.minimum(layer, 1)  # "upper" or not; below the top layer, go by height then distance
    return [int(i) for i in np.lexsort((dist, -z * (layer > 0), layer))]
