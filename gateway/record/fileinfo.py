"""What a recording holds, and its messages in time order, damaged files included.

:func:`file_info` reads a file's summary section (``rgw play --info``), or the whole file
when it has none (cut short, or closed after a full disk); :func:`ordered_messages`
gives the messages in log-time order, through the index when there is one, else in
arrival order put right by a small heap, and stops cleanly where the file is damaged.
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final

from mcap.records import Channel, Message

from .mcapfile import Scan, metadata_by_scan, scan, summary

_REORDER_NS: Final = 2_000_000_000  # messages are at most this much out of order in a file


@dataclass
class TopicInfo:
    topic: str
    schema_name: str
    kind: str
    count: int = 0


@dataclass
class FileInfo:
    """A recording's summary: what ``rgw play --info`` prints."""

    path: Path
    size: int
    complete: bool
    problem: str
    messages: int
    start_ns: int
    end_ns: int
    topics: dict[str, TopicInfo] = field(default_factory=dict)
    metadata: dict[str, str] = field(default_factory=dict)
    indexed: bool = True

    @property
    def duration(self) -> float:
        return max(0.0, (self.end_ns - self.start_ns) / 1e9)

    @property
    def clock(self) -> str:
        return self.metadata.get("clock", "wall")

    def render(self) -> str:
        lines = [
            f"file:       {self.path} ({self.size:,} bytes)",
            f"state:      {'complete' if self.complete else 'ends early: ' + self.problem}",
            f"recorded:   {self.metadata.get('started_wall', '?')} from "
            f"{self.metadata.get('backend', '?')} (clock {self.clock}, names "
            f"{self.metadata.get('names', '?')}, namespace "
            f"{self.metadata.get('namespace') or '(none)'})",
            f"duration:   {self.duration:.3f} s ({self.start_ns / 1e9:.3f} .. "
            f"{self.end_ns / 1e9:.3f} {'sim ' if self.clock == 'sim' else ''}s)",
            f"messages:   {self.messages:,} on {len(self.topics)} topics",
        ]
        w = max((len(t) for t in self.topics), default=5)
        for t in sorted(self.topics):
            ti = self.topics[t]
            rate = ti.count / self.duration if self.duration > 0 else 0.0
            note = "  (command: replayed with --commands)" if ti.kind == "sub" else ""
            lines.append(f"  {t:<{w}}  {ti.count:>8,}  {rate:8.1f} Hz  {ti.schema_name}{note}")
        return "\n".join(lines)


def file_info(path: str | Path) -> FileInfo:
    """Summarise a file from its summary section, or by reading it when it has none
    (cut short, or closed after a full disk). Raises NotMcap for other files."""
    p = Path(path)
    size = p.stat().st_size
    s, meta = summary(p)
    if s is not None and s.statistics is not None:
        topics: dict[str, TopicInfo] = {}
        for cid, ch in s.channels.items():
            sc = s.schemas.get(ch.schema_id)
            ti = topics.setdefault(
                ch.topic,
                TopicInfo(ch.topic, sc.name if sc else "", dict(ch.metadata).get("kind", "")),
            )
            ti.count += s.statistics.channel_message_counts.get(cid, 0)
        st = s.statistics
        return FileInfo(
            p,
            size,
            True,
            "",
            st.message_count,
            st.message_start_time,
            st.message_end_time,
            topics,
            meta.get("robot_gateway", {}),
        )
    sc_state = Scan()
    topics = {}
    start, end = 0, 0
    for ch, m in scan(p, sc_state):
        schema = sc_state.schemas.get(ch.schema_id)
        ti = topics.setdefault(
            ch.topic,
            TopicInfo(ch.topic, schema.name if schema else "", dict(ch.metadata).get("kind", "")),
        )
        ti.count += 1
        start = m.log_time if sc_state.messages == 1 else min(start, m.log_time)
        end = max(end, m.log_time)
    problem = sc_state.problem
    complete = sc_state.complete
    if complete:  # readable to its end, but without a summary (closed after a full disk)
        problem = "no summary (closed early, at its last complete chunk)"
    return FileInfo(
        p,
        size,
        complete,
        problem,
        sc_state.messages,
        start,
        end,
        topics,
        metadata_by_scan(p).get("robot_gateway", {}),
        indexed=False,
    )


def ordered_messages(info: FileInfo, state: Scan) -> Iterator[tuple[Channel, Message]]:
    """The file's messages in log-time order; stops cleanly at damage (``state``).

    Read front to back whether or not the file has an index (the recorder writes in
    arrival order, near enough; a heap puts it right): this reader checks each chunk's
    size before inflating it, which the ``mcap`` library's indexed reader does not."""
    heap: list[tuple[int, int, Channel, Message]] = []
    seq = itertools.count()
    for ch, m in scan(info.path, state):
        heapq.heappush(heap, (m.log_time, next(seq), ch, m))
        while heap and heap[0][0] < m.log_time - _REORDER_NS:
            _, _, c, mm = heapq.heappop(heap)
            yield c, mm
    while heap:
        _, _, c, mm = heapq.heappop(heap)
        yield c, mm
