"""rosbag2 bags of a PT326 run, written and read with `rosbags`. Plain Python; no ROS.

A bag written here is a normal rosbag2 directory (MCAP storage by default, metadata version 9
as Jazzy writes it): ``ros2 bag info`` and Foxglove open it. The readers take any rosbag2 bag,
MCAP or sqlite3, including one recorded with ``ros2 bag record``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
STORAGE = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}

#: The graph's topics and their types (names relative to the bench's namespace).
GRAPH_TOPICS = {
    "voltage": "std_msgs/msg/Float64",
    "temperature": "sensor_msgs/msg/Temperature",
    "setpoint": "std_msgs/msg/Float64",
    "actuator_command": "std_msgs/msg/Float64",
    "applied_command": "std_msgs/msg/Float64",
    "active_region": "std_msgs/msg/UInt8",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}


class BagWriter:
    """Append serialized (CDR) messages to a new bag; close() finishes it."""

    def __init__(self, path: str | Path, topics: dict[str, str], storage: str = "mcap") -> None:
        if storage not in STORAGE:
            raise ValueError(f"storage must be one of {', '.join(STORAGE)}, got {storage!r}")
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f"{self.path} exists; a bag is never overwritten")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = Writer(self.path, version=9, storage_plugin=STORAGE[storage])
        self._writer.open()
        self._connections = {topic: self._writer.add_connection(topic, msgtype, typestore=TYPESTORE)
                             for topic, msgtype in topics.items()}
        self.counts = dict.fromkeys(topics, 0)
        self.closed = False

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        self._writer.write(self._connections[topic], int(timestamp_ns), bytes(data))
        self.counts[topic] += 1

    def close(self) -> None:
        if not self.closed:
            self.closed = True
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
