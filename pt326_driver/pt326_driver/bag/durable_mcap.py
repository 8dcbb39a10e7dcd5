"""An MCAP file that is complete on disk after every flush, as plain Python (no ROS).

The records are the `mcap` library's (Foxglove's ``mcap.writer.Writer``: header, schemas,
channels, chunks, message indexes, chunk indexes, statistics, summary offsets, footer); this
module only decides where they go and when. An MCAP writer keeps the open chunk in memory
and writes the summary and footer on ``finish()`` only, and a reader needs the footer: a
process killed before ``finish()`` leaves a file that does not open. So each :meth:`flush`

1. ends the open chunk (``Writer.flush()``: the chunk and its message indexes, into memory);
2. lets a shallow copy of the writer ``finish()`` into memory too, from where the chunk
   ends: the data-end record, the summary (schemas, channels, statistics, chunk indexes),
   the summary offsets, the footer and the magic. The writer itself goes on unfinished.
   The chunk indexes are encoded once each (by ``ChunkIndex.write``) and kept: the copy
   writes the kept bytes, so a flush encodes only its own chunk's index;
3. writes both in one ``pwrite`` at the end of the data on disk, over the previous flush's
   summary (the next flush writes its chunk over this one).

The file on disk is a whole, indexed MCAP after every flush, and a process killed at any
moment leaves one holding every message written before the last flush that returned, except
when the kill lands inside that one write, which ``repair`` recovers (the chunks before it
are intact). The summary is rewritten each time: a flush writes the new chunk plus about 150
bytes per chunk written so far (``bench/bag_durability.py`` measures what that costs).
"""

from __future__ import annotations

import copy
import os
from pathlib import Path

from mcap.data_stream import RecordBuilder
from mcap.writer import CompressionType, Writer

#: a chunk is ended when it reaches this size, if no flush came first (as rosbags: 1 MiB)
CHUNK_SIZE = 2**20
#: the private attributes of ``mcap.writer.Writer`` (1.6) that a copy must not share with the
#: writer when it finishes: what finish() writes to, builds in, appends to and closes, and
#: the chunk indexes it writes (given as the bytes already encoded)
_FINISH_STATE = ("_Writer__stream", "_Writer__record_builder", "_Writer__summary_offsets",
                 "_Writer__should_close", "_Writer__chunk_indices")


class _Buffer:
    """What ``Writer`` writes to: bytes held in memory, positioned from file offset ``at``."""

    def __init__(self, at: int) -> None:
        self.at = at
        self.data = bytearray()

    def write(self, data) -> int:
        self.data += data
        return len(data)

    def tell(self) -> int:
        return self.at + len(self.data)

    def flush(self) -> None:
        pass

    def take(self) -> bytes:
        """The bytes held, which then start at ``tell()``."""
        data, self.at, self.data = bytes(self.data), self.tell(), bytearray()
        return data


class _Encoded:
    """Records encoded once, written again as they are (what ``finish()`` asks of a record:
    ``write(builder)``)."""

    def __init__(self) -> None:
        self.data = bytearray()
        self.count = 0

    def add(self, records: list) -> None:
        builder = RecordBuilder()
        for record in records[self.count:]:
            record.write(builder)
        self.data += builder.end()
        self.count = len(records)

    def write(self, builder: RecordBuilder) -> None:
        builder.write(self.data)


class DurableMcapWriter:
    """Write ``path`` (created; never overwritten): add schemas and channels, write
    messages, :meth:`flush` at least once a second, :meth:`close` at the end."""

    def __init__(self, path: str | Path, library: str = "pt326", fsync: bool = False) -> None:
        self.path = Path(path)
        self._fsync = fsync
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._data = _Buffer(0)  # the data section not yet on disk
        self._writer = Writer(self._data, chunk_size=CHUNK_SIZE,
                              compression=CompressionType.NONE)
        missing = [name for name in _FINISH_STATE if not hasattr(self._writer, name)]
        if missing:  # another mcap version than requirements.txt pins
            os.close(self._fd)
            self.path.unlink()
            raise RuntimeError(f"mcap.writer.Writer has no {', '.join(missing)}: pin the mcap "
                               "version of requirements.txt")
        self._writer.start(profile="ros2", library=library)
        self._chunk_indexes = _Encoded()
        self._counts: dict[int, int] = {}
        self._start, self._end = 0, 0
        self._pending = False  # messages written since the last flush
        self._stale = True  # schemas or channels added since the last flush
        self.flushes = 0
        self.closed = False
        self.flush()

    # ---- content ------------------------------------------------------------------------
    def add_schema(self, name: str, encoding: str, data: str) -> int:
        self._stale = True
        return self._writer.register_schema(name, encoding, data.encode())

    def add_channel(self, schema_id: int, topic: str, message_encoding: str,
                    metadata: dict[str, str]) -> int:
        cid = self._writer.register_channel(topic, message_encoding, schema_id, metadata)
        self._counts[cid] = 0
        self._stale = True
        return cid

    def write(self, channel_id: int, log_time: int, data: bytes) -> None:
        if channel_id not in self._counts:
            raise KeyError(f"unknown MCAP channel {channel_id}")
        self._writer.add_message(channel_id, log_time, data, log_time)
        total = sum(self._counts.values())
        self._start = log_time if total == 0 else min(self._start, log_time)
        self._end = max(self._end, log_time)
        self._counts[channel_id] += 1
        self._pending = True

    def counts(self) -> dict[int, int]:
        """Messages written per channel id."""
        return dict(self._counts)

    def time_range(self) -> tuple[int, int]:
        """(first, last) log time written, ns ((0, 0) with no message)."""
        return (self._start, self._end) if any(self._counts.values()) else (0, 0)

    @property
    def pending(self) -> bool:
        """Messages written since the last flush (not yet on disk)."""
        return self._pending

    # ---- to disk ------------------------------------------------------------------------
    def flush(self) -> None:
        """Everything written so far onto disk as a whole MCAP file (one write)."""
        if self.closed or not (self._pending or self._stale):
            return
        self._writer.flush()  # the open chunk and its message indexes, into self._data
        at = self._data.at
        data = self._data.take()
        os.pwrite(self._fd, data + self._finished_tail(), at)
        self._pending = self._stale = False
        self.flushes += 1
        if self._fsync:
            os.fsync(self._fd)

    def _finished_tail(self) -> bytes:
        """What ``finish()`` writes after the data written so far: data end, summary,
        summary offsets, footer, magic (the writer itself is left unfinished)."""
        tail = _Buffer(self._data.at)
        self._chunk_indexes.add(self._writer._Writer__chunk_indices)
        done = copy.copy(self._writer)
        for name, value in zip(_FINISH_STATE, (tail, RecordBuilder(), [], False,
                                               [self._chunk_indexes]), strict=True):
            setattr(done, name, value)
        done.finish()
        return tail.take()

    def close(self) -> None:
        if not self.closed:
            self.flush()
            self.closed = True
            os.close(self._fd)
