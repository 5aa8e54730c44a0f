"""Views of recordings and of a running cell in Rerun: MCAP -> ``.rrd`` (one mapping function per message
type), the same mappings on a live stream (``RerunMapper``), and PNG snapshots through a headless viewer."""

from common.view.convert import ConvertStats, RerunMapper, convert, mapper, rrd_entities
from common.view.snapshot import snapshot

__all__ = ["ConvertStats", "RerunMapper", "convert", "mapper", "rrd_entities", "snapshot"]
