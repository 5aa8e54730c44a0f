"""Recordings and live streams Foxglove draws in 3-D: each binpick message mapped into Foxglove's well-known
schemas (foxglove-sdk's messages, protobuf), one mapping function per message type (``map_*.py``), as
``common.view`` does for Rerun. Topics:

- ``/scan/<view>`` foxglove.PointCloud of each scan view; ``/recognition/merged`` the merged cloud recognition got;
- ``/tf`` foxglove.FrameTransforms of the arm's links (from the joint states), named as the URDF's links;
- ``/scene/cell`` (table, bin, drop-off box), ``/scene/fitted`` (the fitted parts with e), ``/scene/grasps``
  (ranked grasps, rejected candidates by reason, the chosen hand), ``/scene/path`` (the TCP path by segment),
  ``/scene/truth``, ``/scene/scan`` (the sensor's path): foxglove.SceneUpdate;
- ``/log`` foxglove.Log: service logs, liveliness, error replies, the cell's events;
- ``/robot_description`` the URDF with visuals (std_msgs/String as JSON), which Foxglove's 3D panel loads.

Every pose is in ``base_link`` (the robot base). Pure: no I/O; the recorder and ``binpick view --foxglove``
write or serve what it returns.
"""

from common.foxglove.mapping import (
    ROBOT_DESCRIPTION_TOPIC,
    FoxgloveMapper,
    FoxMessage,
    SchemaSpec,
    schema_specs,
)

__all__ = ["ROBOT_DESCRIPTION_TOPIC", "FoxMessage", "FoxgloveMapper", "SchemaSpec", "schema_specs"]
