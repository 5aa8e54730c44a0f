"""Offline views of recordings: MCAP -> Rerun ``.rrd`` (one mapping function per message type), and PNG
snapshots through a headless Rerun viewer."""

from common.view.convert import ConvertStats, convert, mapper, rrd_entities
from common.view.snapshot import snapshot

__all__ = ["ConvertStats", "convert", "mapper", "rrd_entities", "snapshot"]
