"""rosbag2 bags of a PT326 run, written and read with `rosbags`. Plain Python; no ROS.

A bag written here is a normal rosbag2 directory (MCAP storage by default, metadata version 9
as Jazzy writes it): ``ros2 bag info`` and Foxglove open it, and it stays readable through a
crash (:class:`BagWriter`). The readers take any rosbag2 bag, MCAP or sqlite3, including one
recorded with ``ros2 bag record``; ``repair`` (``repair.py``) fixes one left by a crash of
another tool.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from pt326_driver.bag.durable_mcap import DurableMcapWriter
from pt326_driver.bag.metadata import METADATA, TopicRecord, metadata_document, write_metadata
from pt326_driver.ros.topics import RECORDED, types_of

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
STORAGE = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
#: seconds between two flushes of an MCAP bag (a SIGKILL loses what came after the last one)
FLUSH_PERIOD = 0.5

#: The graph's recorded topics and their types (names relative to the bench's namespace).
GRAPH_TOPICS = types_of(RECORDED)


class BagWriter:
    """Append serialized (CDR) messages to a new bag; close() finishes it.

    MCAP (the default) survives a crash. The promise, in terms this writer controls: once a
    :meth:`flush` has returned, every message written before it is in a file that opens as
    it is (whole and indexed: ``durable_mcap.py``, records by the ``mcap`` library), and
    ``metadata.yaml`` (written when the bag opens, then replaced atomically after every
    flush) counts them. A flush runs every ``flush_period`` seconds on a thread of its own,
    and ``flushes`` counts the flushes done, so a process killed with SIGKILL leaves a bag
    that opens as it is and holds at least every message written before its last flush.
    How much wall-clock time that is on a given machine is a figure, not a promise:
    ``bench/bag_durability.py`` measures it. ``fsync`` also survives a power cut, at the
    price of a disk sync per flush. sqlite3 bags are finished on close only.

    ``write`` takes the serialized bytes (a subscription with ``raw=True``) or a message
    object (serialized here with rclpy).
    """

    def __init__(self, path: str | Path, topics: dict[str, str], storage: str = "mcap",
                 flush_period: float = FLUSH_PERIOD, fsync: bool = False) -> None:
        if storage not in STORAGE:
            raise ValueError(f"storage must be one of {', '.join(STORAGE)}, got {storage!r}")
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f"{self.path} exists; a bag is never overwritten")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._store = (_McapStore(self.path, topics, fsync) if storage == "mcap"
                       else _RosbagsStore(self.path, topics, storage))
        self.counts = dict.fromkeys(topics, 0)
        self.flushes = 0  # flushes that have returned (by flush() or the flush thread)
        self.closed = False
        self.flush_error: OSError | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._flusher = None
        if storage == "mcap" and flush_period > 0:
            self._flusher = threading.Thread(target=self._flush_every, args=(flush_period,),
                                             name=f"bag flush {self.path.name}", daemon=True)
            self._flusher.start()

    def write(self, topic: str, timestamp_ns: int, data) -> None:
        with self._lock:
            if self.closed:
                raise ValueError(f"bag {self.path} is closed")
            self._store.write(topic, int(timestamp_ns), _serialized(data))
            self.counts[topic] += 1

    def flush(self) -> None:
        """Everything written so far to disk, with its metadata (MCAP)."""
        with self._lock:
            if not self.closed:
                self._store.flush()
                self.flushes += 1

    def _flush_every(self, period: float) -> None:
        while not self._stop.wait(period):
            try:
                self.flush()
            except OSError as exc:  # disk full, ...: the next close() says so
                self.flush_error = exc
                return

    def close(self) -> None:
        if self.closed:
            return
        self._stop.set()
        if self._flusher is not None:
            self._flusher.join()
        with self._lock:
            self.closed = True
            self._store.close()
        if self.flush_error is not None:
            raise OSError(f"bag {self.path}: a flush failed: {self.flush_error}")


def _serialized(data) -> bytes:
    if isinstance(data, bytes | bytearray | memoryview):
        return bytes(data)
    from rclpy.serialization import serialize_message  # a message object: ROS is running

    return serialize_message(data)


def _schema(msgtype: str) -> tuple[str, str, str]:
    """(message definition, its encoding, RIHS01 hash) of a type, as rosbags writes them."""
    msgdef, _ = TYPESTORE.generate_msgdef(msgtype, ros_version=2)
    encoding = "ros2idl" if msgdef.startswith("=" * 80 + "\nIDL: ") else "ros2msg"
    return msgdef, encoding, TYPESTORE.hash_rihs01(msgtype)


class _McapStore:
    """A bag directory with one durable MCAP file and its metadata.yaml."""

    def __init__(self, path: Path, topics: dict[str, str], fsync: bool) -> None:
        path.mkdir()
        self.path, self._fsync = path, fsync
        self.file = DurableMcapWriter(path / f"{path.name}.mcap", fsync=fsync)
        schemas: dict[str, int] = {}
        self._channels: dict[str, tuple[int, str, str]] = {}
        for topic, msgtype in topics.items():
            msgdef, encoding, type_hash = _schema(msgtype)
            if msgtype not in schemas:
                schemas[msgtype] = self.file.add_schema(msgtype, encoding, msgdef)
            cid = self.file.add_channel(schemas[msgtype], topic, "cdr",
                                        {"offered_qos_profiles": "[]"})
            self._channels[topic] = (cid, msgtype, type_hash)
        self.flush()

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        self.file.write(self._channels[topic][0], timestamp_ns, data)

    def flush(self) -> None:
        if self.file.pending or not (self.path / METADATA).exists():
            self.file.flush()
            self._write_metadata()

    def close(self) -> None:
        self.file.close()
        self._write_metadata()

    def _write_metadata(self) -> None:
        counts = self.file.counts()
        topics = [TopicRecord(topic, msgtype, counts[cid], type_hash)
                  for topic, (cid, msgtype, type_hash) in self._channels.items()]
        write_metadata(self.path, metadata_document(self.file.path.name, "mcap", topics,
                                                    *self.file.time_range()), self._fsync)


class _RosbagsStore:
    """rosbags' own writer (sqlite3): finished, with its metadata, on close."""

    def __init__(self, path: Path, topics: dict[str, str], storage: str) -> None:
        self._writer = Writer(path, version=9, storage_plugin=STORAGE[storage])
        self._writer.open()
        self._connections = {topic: self._writer.add_connection(topic, msgtype,
                                                                typestore=TYPESTORE)
                             for topic, msgtype in topics.items()}

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        self._writer.write(self._connections[topic], timestamp_ns, data)

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self._writer.close()


def bag_topics(path: str | Path) -> dict[str, str]:
    """The topics of a bag and their types: {topic: 'std_msgs/msg/Float64', ...}."""
    with AnyReader([Path(path)], default_typestore=TYPESTORE) as reader:
        return {c.topic: c.msgtype for c in reader.connections}


def read_messages(path: str | Path, topics=None) -> dict[str, list[tuple[int, object]]]:
    """All messages of a bag (or of the named topics): {topic: [(bag time ns, message), ...]}."""
    out: dict[str, list] = {}
    with AnyReader([Path(path)], default_typestore=TYPESTORE) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        for conn, t, raw in reader.messages(connections=conns):
            out.setdefault(conn.topic, []).append((t, reader.deserialize(raw, conn.msgtype)))
    return out


@dataclass
class Series:
    """One scalar signal of a bag: times (s from the bag's start) and values."""

    t: np.ndarray
    y: np.ndarray


def scalar_series(messages: dict, topic: str, t0_ns: int | None = None) -> Series:
    """Float64 / UInt8 ``data``, or Temperature ``temperature`` (stamped by its header)."""
    rows = messages.get(topic, [])
    if not rows:
        return Series(np.array([]), np.array([]))
    if hasattr(rows[0][1], "temperature"):
        t = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _, m in rows]
        y = [m.temperature for _, m in rows]
    else:
        t = [ts * 1e-9 for ts, _ in rows]
        y = [m.data for _, m in rows]
    base = 0.0 if t0_ns is None else t0_ns * 1e-9
    return Series(np.asarray(t) - base, np.asarray(y, dtype=float))
