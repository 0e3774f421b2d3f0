"""MCAP files that survive a full disk, and reading files that did not end well.

:class:`RecordingFile` writes through the ``mcap`` library into ``NAME.part`` and renames
it to ``NAME`` once the file is finished. The library writes whole records in each
``write`` call (a chunk and its message indexes, metadata), so if a write fails for lack
of space the file is cut back to where that write began, the end of the last complete
chunk, and closed with a data-end record and a footer without a summary: a valid MCAP
that every reader reads up to that chunk (readers scan a file with no summary).

:func:`scan` reads any file in file order and stops cleanly where it is cut or
corrupt, saying so, instead of raising in the middle of a replay.
"""

from __future__ import annotations

import contextlib
import errno
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

from mcap.data_stream import RecordBuilder
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, DataEnd, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.summary import Summary
from mcap.writer import CompressionType, Writer

MAGIC: Final = b"\x89MCAP0\r\n"
#: The largest message a recording holds: the recorder drops a larger one (counted), a
#: reader skips it (counted) without decoding it.
MAX_MESSAGE_BYTES: Final = 64 << 20
#: The largest chunk a reader inflates, checked against the chunk's declared size before
#: anything is decompressed and enforced while decompressing: the recorder's chunks are
#: ``chunk_size`` (64 MiB) plus at most one message.
MAX_CHUNK_BYTES: Final = (64 << 20) + MAX_MESSAGE_BYTES
#: errno values that mean "no room left": a full disk, a quota, a file size limit
NO_SPACE: Final = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG})


class DiskFull(OSError):
    """The recording could not be written further; the file is closed at ``good_bytes``."""


class FileExists(FileExistsError):
    pass


class _CutBackFile:
    """An unbuffered file that, when a write fails, cuts itself back to the last
    successful write and raises :class:`DiskFull` (other errors propagate likewise).
    Not an ``io.RawIOBase``: the mcap writer would put a buffer in front of one, and
    a buffer splits records across writes."""

    def __init__(self, path: Path) -> None:
        self.closed = False
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self.pos = 0
        self.full = False

    def flush(self) -> None:
        pass

    def tell(self) -> int:
        return self.pos

    def write(self, data: Any) -> int:
        view = memoryview(data).cast("B")
        if self.full:
            raise DiskFull(errno.ENOSPC, "no space left for the recording")
        start, done = self.pos, 0
        try:
            while done < len(view):
                done += os.write(self._fd, view[done:])
        except OSError as e:
            os.ftruncate(self._fd, start)
            os.lseek(self._fd, start, os.SEEK_SET)
            if e.errno in NO_SPACE:
                self.full = True
                raise DiskFull(e.errno, os.strerror(e.errno or 0)) from e
            raise
        self.pos = start + done
        return done

    def close_with_trailer(self) -> bool:
        """End the data where it stands with a data-end record, a footer and the magic;
        False when even that does not fit (the file then ends after its last chunk)."""
        b = RecordBuilder()
        DataEnd(0).write(b)
        Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(b)
        tail = b.end() + MAGIC
        self.full = False
        try:
            self.write(tail)
            return True
        except OSError:
            return False

    def fsync(self) -> None:
        os.fsync(self._fd)

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            os.close(self._fd)


class RecordingFile:
    """An MCAP file being recorded: ``channel(...)`` then ``add(...)``, ``flush()`` now
    and then (each flush closes a chunk), ``close()`` at the end."""

    def __init__(
        self,
        path: str | Path,
        overwrite: bool = False,
        chunk_size: int = 64 << 20,
        compression: str = "zstd",
    ) -> None:
        self.path = Path(path)
        self.part = self.path.with_name(self.path.name + ".part")
        self.overwrite = overwrite
        if self.path.is_dir():
            raise IsADirectoryError(f"{self.path} is a directory")
        if not overwrite:
            for p in (self.path, self.part):
                if p.exists():
                    raise FileExists(f"{p} exists; use --overwrite to replace it")
        elif self.part.exists():
            self.part.unlink()
        if not self.path.parent.is_dir():
            raise FileNotFoundError(f"folder {self.path.parent} does not exist")
        self._file = _CutBackFile(self.part)
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}.get(
            compression, CompressionType.NONE
        )
        self._w = Writer(self._file, chunk_size=chunk_size, compression=comp)  # type: ignore[arg-type]
        self._schemas: dict[str, int] = {}
        self.bytes_written = 0
        self.full = False
        self.finished = False
        self._w.start(profile="", library="robot-gateway")

    def channel(self, topic: str, schema_name: str, schema: bytes, metadata: dict[str, str]) -> int:
        sid = self._schemas.get(schema_name)
        if sid is None:
            sid = self._schemas[schema_name] = self._w.register_schema(
                schema_name, "jsonschema", schema
            )
        return self._w.register_channel(topic, "json", sid, metadata)

    def metadata(self, name: str, data: dict[str, str]) -> None:
        self._w.add_metadata(name, data)

    def add(self, channel_id: int, log_time: int, publish_time: int, data: bytes, seq: int) -> None:
        self._w.add_message(channel_id, log_time, data, publish_time, seq)
        self.bytes_written = self._file.pos

    def flush(self) -> None:
        self._w.flush()
        self.bytes_written = self._file.pos

    def close(self) -> None:
        """Finish the file (summary and all) and give it its name; after a full disk,
        close it at its last complete chunk."""
        if self.finished:
            return
        self.finished = True
        if not self._file.full:
            try:
                self._w.finish()
            except DiskFull:
                self.full = True
        else:
            self.full = True
        if self.full:
            self._file.close_with_trailer()
        self.bytes_written = self._file.pos
        with contextlib.suppress(OSError):
            self._file.fsync()
        self._file.close()
        if self.overwrite:
            os.replace(self.part, self.path)
        else:  # link fails if the name appeared meanwhile: never clobber a file
            try:
                os.link(self.part, self.path)
            except FileExistsError:
                raise FileExists(
                    f"{self.path} appeared while recording; kept {self.part}"
                ) from None
            os.unlink(self.part)


# --- reading ---------------------------------------------------------------------------


@dataclass
class Scan:
    """What a reading of a file found: ``complete`` False when it ended early, with the
    reason in ``problem``."""

    messages: int = 0
    complete: bool = True
    problem: str = ""
    too_large: int = 0  # messages over MAX_MESSAGE_BYTES, skipped
    channels: dict[int, Channel] = field(default_factory=dict)
    schemas: dict[int, Schema] = field(default_factory=dict)


class NotMcap(ValueError):
    pass


def _describe(e: BaseException) -> str:
    text = str(e).strip()
    if isinstance(e, McapError) and not text:
        return "the file ends in the middle of a record"
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


def check_magic(path: Path) -> None:
    with path.open("rb") as f:
        head = f.read(len(MAGIC))
    if head != MAGIC:
        raise NotMcap(f"{path} is not an MCAP file (it does not start with the MCAP magic)")


class TooLarge(McapError):
    """A chunk or record over the reader's limit (a decompression bomb, say)."""


def _inflate(chunk: Chunk) -> Chunk:
    """``chunk`` uncompressed, refused when it says or turns out to be larger than
    ``MAX_CHUNK_BYTES``: the declared size is checked first, and decompression stops at
    the limit whatever the compressed frame claims."""
    if chunk.uncompressed_size > MAX_CHUNK_BYTES:
        raise TooLarge(
            f"a chunk of {chunk.uncompressed_size:,} bytes uncompressed, over the "
            f"{MAX_CHUNK_BYTES:,} a recording holds"
        )
    if chunk.compression == "":
        data = chunk.data
    elif chunk.compression == "zstd":
        import zstandard

        reader = zstandard.ZstdDecompressor().stream_reader(chunk.data)
        parts, n = [], 0
        while n <= chunk.uncompressed_size:
            part = reader.read(1 << 20)
            if not part:
                break
            parts.append(part)
            n += len(part)
        data = b"".join(parts)
    elif chunk.compression == "lz4":
        import lz4.frame

        data = lz4.frame.LZ4FrameDecompressor().decompress(
            chunk.data, max_length=chunk.uncompressed_size + 1
        )
    else:
        raise McapError(f"a chunk compressed with {chunk.compression!r}, which is not read")
    if len(data) != chunk.uncompressed_size:
        raise McapError(
            f"a chunk holds {len(data):,} bytes uncompressed, not the "
            f"{chunk.uncompressed_size:,} it declares"
        )
    return Chunk(
        compression="",
        data=data,
        message_end_time=chunk.message_end_time,
        message_start_time=chunk.message_start_time,
        uncompressed_crc=chunk.uncompressed_crc,
        uncompressed_size=chunk.uncompressed_size,
    )


def _messages(f: Any) -> Iterator[tuple[Schema | None, Channel, Message]]:
    """A file's messages in file order, each chunk's size checked before it is
    inflated (the ``mcap`` library's readers trust the sizes a file declares)."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    reader = StreamReader(
        f, emit_chunks=True, validate_crcs=True, record_size_limit=MAX_CHUNK_BYTES
    )
    for record in reader.records:
        inner = breakup_chunk(_inflate(record), True) if isinstance(record, Chunk) else [record]
        for r in inner:
            if isinstance(r, Schema):
                schemas[r.id] = r
            elif isinstance(r, Channel):
                channels[r.id] = r
            elif isinstance(r, Message):
                ch = channels.get(r.channel_id)
                if ch is None:
                    raise McapError(f"a message on channel {r.channel_id}, which is not defined")
                yield schemas.get(ch.schema_id), ch, r


def scan(path: Path, scan_state: Scan) -> Iterator[tuple[Channel, Message]]:
    """Every message in file order; stops (``scan_state.complete = False``) where the
    file is cut short, corrupt or over the size limits."""
    check_magic(path)
    with path.open("rb") as f:
        yield from collect(_messages(f), scan_state)


def collect(
    messages: Iterator[tuple[Schema | None, Channel, Message]], state: Scan
) -> Iterator[tuple[Channel, Message]]:
    """A reader's messages as (channel, message), noting in ``state`` the channels and
    schemas seen and the count; damage ends them with ``state.complete = False`` and
    the problem said. A message over ``MAX_MESSAGE_BYTES`` is skipped (counted)."""
    try:
        for schema, channel, message in messages:
            if channel.id not in state.channels:
                state.channels[channel.id] = channel
                if schema is not None:
                    state.schemas[schema.id] = schema
            if len(message.data) > MAX_MESSAGE_BYTES:
                state.too_large += 1
                continue
            state.messages += 1
            yield channel, message
    except Exception as e:  # the readers raise struct.error, zstd errors, McapError
        state.complete = False
        state.problem = _describe(e)


def summary(path: Path) -> tuple[Summary | None, dict[str, dict[str, str]]]:
    """The file's summary (None when it has none: cut short, or closed after a full disk)
    and its metadata records."""
    check_magic(path)
    with path.open("rb") as f:
        try:
            reader = make_reader(f)
            s = reader.get_summary()
        except Exception:
            return None, {}
        if s is None:
            return None, {}
        try:
            meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        except Exception:
            meta = {}
        return s, meta


def metadata_by_scan(path: Path) -> dict[str, dict[str, str]]:
    """Metadata records read front to back (for files without a summary), chunks
    passed over unopened."""
    out: dict[str, dict[str, str]] = {}
    with path.open("rb") as f:
        try:
            for r in StreamReader(f, emit_chunks=True, record_size_limit=MAX_CHUNK_BYTES).records:
                if isinstance(r, Metadata):
                    out[r.name] = dict(r.metadata)
        except Exception:
            pass
    return out
