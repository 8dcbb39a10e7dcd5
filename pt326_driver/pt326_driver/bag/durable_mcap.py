"""An MCAP file that is complete on disk after every flush, as plain Python (no ROS).

rosbags' own MCAP writer keeps the open chunk (up to 1 MiB) in memory and writes the summary
and footer only on close, and rosbags' reader needs the footer: after a SIGKILL its file
cannot be opened at all. :class:`DurableMcapWriter` writes the same records (MCAP v0,
``ros2`` profile, unchunked schema/channel records kept in the first chunk as rosbags does),
but every :meth:`flush` appends the open chunk and its message indexes and then a fresh
summary (schemas, channels, chunk indexes, statistics, summary offsets), footer and magic, in
one ``pwrite`` at the end of the data. The next flush writes its chunk over that summary. So
the file on disk is a whole, indexed MCAP after every flush, and a process killed at any
moment leaves one — except when the kill lands inside that one write, which ``repair``
(``repair.py``) recovers: the chunks before it are intact.

The summary is rewritten each time, so a flush costs about 150 bytes per chunk written so
far (an hour at two flushes a second: about 1 MB a flush), on top of the new data.
"""

from __future__ import annotations

import os
import struct
from binascii import crc32
from pathlib import Path

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE = 0x01, 0x02, 0x03, 0x04, 0x05
OP_CHUNK, OP_MESSAGE_INDEX, OP_CHUNK_INDEX = 0x06, 0x07, 0x08
OP_STATISTICS, OP_SUMMARY_OFFSET = 0x0B, 0x0E
#: a chunk is written when it reaches this size, if no flush came first (rosbags: 1 MiB)
CHUNK_SIZE = 2**20


def record(op: int, body: bytes) -> bytes:
    return struct.pack("<BQ", op, len(body)) + body


def mcap_string(text: str) -> bytes:
    data = text.encode()
    return struct.pack("<I", len(data)) + data


def sized(data: bytes) -> bytes:
    return struct.pack("<I", len(data)) + data


class DurableMcapWriter:
    """Write ``path`` (created; never overwritten): add schemas and channels, write
    messages, :meth:`flush` at least once a second, :meth:`close` at the end."""

    def __init__(self, path: str | Path, library: str = "pt326", fsync: bool = False) -> None:
        self.path = Path(path)
        self._fsync = fsync
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        header = MAGIC + record(OP_HEADER, mcap_string("ros2") + mcap_string(library))
        os.pwrite(self._fd, header, 0)
        self._data_end = len(header)  # where the next chunk goes (the summary is after it)
        self._schemas: list[bytes] = []
        self._channels: list[bytes] = []
        self._chunk_indexes: list[bytes] = []
        self._counts: dict[int, int] = {}
        self._start, self._end = 2**64 - 1, 0
        self._new_chunk()
        self._summary_stale = True
        self.closed = False
        self.flush()

    def _new_chunk(self) -> None:
        self._chunk = bytearray()
        self._index: dict[int, list[tuple[int, int]]] = {}
        self._chunk_start, self._chunk_end = 2**64 - 1, 0

    # ---- content ------------------------------------------------------------------------
    def add_schema(self, name: str, encoding: str, data: str) -> int:
        sid = len(self._schemas) + 1
        rec = record(OP_SCHEMA, struct.pack("<H", sid) + mcap_string(name)
                     + mcap_string(encoding) + sized(data.encode()))
        self._schemas.append(rec)
        self._chunk += rec
        self._summary_stale = True
        return sid

    def add_channel(self, schema_id: int, topic: str, message_encoding: str,
                    metadata: dict[str, str]) -> int:
        cid = len(self._channels) + 1
        meta = b"".join(mcap_string(k) + mcap_string(v) for k, v in metadata.items())
        rec = record(OP_CHANNEL, struct.pack("<HH", cid, schema_id) + mcap_string(topic)
                     + mcap_string(message_encoding) + sized(meta))
        self._channels.append(rec)
        self._counts[cid] = 0
        self._chunk += rec
        self._summary_stale = True
        return cid

    def write(self, channel_id: int, log_time: int, data: bytes) -> None:
        if channel_id not in self._counts:
            raise KeyError(f"unknown MCAP channel {channel_id}")
        self._index.setdefault(channel_id, []).append((log_time, len(self._chunk)))
        self._chunk += record(OP_MESSAGE, struct.pack("<HIQQ", channel_id, 0, log_time,
                                                      log_time) + data)
        self._counts[channel_id] += 1
        self._chunk_start = min(self._chunk_start, log_time)
        self._chunk_end = max(self._chunk_end, log_time)
        self._start, self._end = min(self._start, log_time), max(self._end, log_time)
        if len(self._chunk) > CHUNK_SIZE:
            self.flush()

    def counts(self) -> dict[int, int]:
        """Messages written per channel id."""
        return dict(self._counts)

    def time_range(self) -> tuple[int, int]:
        """(first, last) log time written, ns ((0, 0) with no message)."""
        return (self._start, self._end) if any(self._counts.values()) else (0, 0)

    @property
    def pending(self) -> bool:
        """Messages written since the last flush (not yet on disk)."""
        return bool(self._index)

    # ---- to disk ------------------------------------------------------------------------
    def flush(self) -> None:
        """Everything written so far onto disk as a whole MCAP file (one write)."""
        if self.closed or not (self.pending or self._summary_stale):
            return
        chunk = self._close_chunk() if self.pending else b""
        tail = self._summary(self._data_end + len(chunk))
        os.pwrite(self._fd, chunk + tail, self._data_end)
        self._data_end += len(chunk)
        self._summary_stale = False
        if self._fsync:
            os.fsync(self._fd)

    def close(self) -> None:
        if not self.closed:
            self.flush()
            self.closed = True
            os.close(self._fd)

    def _close_chunk(self) -> bytes:
        """The open chunk record and its message indexes, as bytes at ``_data_end``."""
        records = bytes(self._chunk)
        body = (struct.pack("<QQQI", self._chunk_start, self._chunk_end, len(records),
                            crc32(records)) + mcap_string("") + struct.pack("<Q", len(records))
                + records)
        chunk = record(OP_CHUNK, body)
        start = self._data_end
        indexes, offsets = b"", b""
        for cid in sorted(self._index):
            entries = b"".join(struct.pack("<QQ", t, o) for t, o in self._index[cid])
            offsets += struct.pack("<HQ", cid, start + len(chunk) + len(indexes))
            indexes += record(OP_MESSAGE_INDEX, struct.pack("<H", cid) + sized(entries))
        self._chunk_indexes.append(record(OP_CHUNK_INDEX, struct.pack(
            "<QQQQ", self._chunk_start, self._chunk_end, start, len(chunk)) + sized(offsets)
            + struct.pack("<Q", len(indexes)) + mcap_string("")
            + struct.pack("<QQ", len(records), len(records))))
        self._new_chunk()
        return chunk + indexes

    def _summary(self, at: int) -> bytes:
        """Summary section, summary offsets, footer and magic, starting at offset ``at``."""
        groups = [(OP_SCHEMA, b"".join(self._schemas)), (OP_CHANNEL, b"".join(self._channels)),
                  (OP_CHUNK_INDEX, b"".join(self._chunk_indexes)),
                  (OP_STATISTICS, record(OP_STATISTICS, self._statistics()))]
        summary, offsets, pos = b"", b"", at
        for op, data in groups:
            if data:
                offsets += record(OP_SUMMARY_OFFSET, struct.pack("<BQQ", op, pos, len(data)))
                summary += data
                pos += len(data)
        footer = record(OP_FOOTER, struct.pack("<QQI", at, pos, 0))
        return summary + offsets + footer + MAGIC

    def _statistics(self) -> bytes:
        count = sum(self._counts.values())
        start, end = (self._start, self._end) if count else (0, 0)
        per_channel = b"".join(struct.pack("<HQ", c, n) for c, n in sorted(self._counts.items()))
        return (struct.pack("<QHIIIIQQ", count, len(self._schemas), len(self._channels), 0, 0,
                            len(self._chunk_indexes), start, end) + sized(per_channel))
