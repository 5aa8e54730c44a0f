"""binpick info FILE [--recover] [--json]: channels, counts, time span, schemas and metadata of a recording."""

from __future__ import annotations

import argparse
import json

from cli.files import check_recording
from common.recording import read_summary

__all__ = ["cmd_info", "render_summary"]


def render_summary(s) -> str:
    span = (s.end_ns - s.start_ns) / 1e9 if s.end_ns else 0.0
    lines = [f"{s.path}: {'finished' if s.complete else 'UNFINISHED (recovered what was flushed)'}",
             f"messages: {s.total}   channels: {len(s.counts)}   span: {span:.2f} s"]
    w = max((len(t) for t in s.counts), default=10)
    lines.append(f"  {'channel':<{w}}  {'count':>8}  schema")
    for topic in sorted(s.counts):
        lines.append(f"  {topic:<{w}}  {s.counts[topic]:>8}  {s.schemas.get(topic) or '-'}")
    for name, data in sorted(s.metadata.items()):
        lines.append(f"metadata {name}:")
        for k, v in sorted(data.items()):
            lines.append(f"  {k}: {v if len(v) < 200 else v[:200] + '...'}")
    return "\n".join(lines)


def cmd_info(args: argparse.Namespace) -> int:
    s = read_summary(check_recording(args.file), recover=args.recover)
    if args.json:
        print(json.dumps(s._asdict()))
    else:
        print(render_summary(s))
    return 0
