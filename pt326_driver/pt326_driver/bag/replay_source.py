"""The bag ``play`` reads: opened with rosbags' AnyReader, checked, streamed pass by pass.
Plain Python; no ROS.

Any rosbag2 bag, MCAP or sqlite3 (from ``record``, the main job, or ``ros2 bag record``), read
as ``bag_io.py`` reads bags. Messages stay serialized (CDR) and are published as they are, so
a replayed message is byte for byte the recorded one. The bag is streamed (one pass at a time,
only the window's messages), never held in memory: an hour of a bench is the same cost as a
minute.
"""

from __future__ import annotations

from collections.abc import Iterator
from itertools import islice
from pathlib import Path

from rosbags.highlevel import AnyReader

from pt326_driver.bag.bag_io import TYPESTORE
from pt326_driver.bag.replay_schedule import Schedule, sample_period_ns
from pt326_driver.bag.replay_topics import ReplayError, TopicPlan, plan_topics
from pt326_driver.ros.topics import TEMPERATURE, VOLTAGE

#: samples looked at to find a bag's sample period
PERIOD_SAMPLES = 200


class ReplaySource:
    """An open bag: its topics, its plan (:mod:`.replay_topics`) and its messages.

    ReplayError (one line) for a path that is missing or not a readable bag (an unknown
    storage, a broken file), a bag without messages or without a bench."""

    def __init__(self, path: str | Path, namespace: str | None = None) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise ReplayError(f"no bag at {self.path}")
        try:
            self._reader = AnyReader([self.path], default_typestore=TYPESTORE)
            self._reader.open()
        except Exception as exc:  # rosbags' own errors for a missing, broken or unknown bag
            raise ReplayError(f"{self.path}: not a readable rosbag2 bag ({exc})") from None
        try:
            self.topics = {c.topic: c.msgtype for c in self._reader.connections}
            if not self._reader.message_count:
                raise ReplayError(f"{self.path}: the bag holds no messages")
            self.plan: TopicPlan = plan_topics(self.topics, namespace)
            self.start_ns = self._reader.start_time
            self.end_ns = self._reader.end_time - 1  # rosbags: one past the last message
            self._connections = [c for c in self._reader.connections
                                 if c.topic in self.plan.routes]
            self.sample_period_ns = self._sample_period()
        except BaseException:
            self.close()
            raise

    def _sample_period(self) -> int:
        """From the replayed bench's temperature (else voltage) times."""
        ns = self.plan.recorded_namespace
        for topic in (TEMPERATURE.in_namespace(ns or "/"), VOLTAGE.in_namespace(ns or "/")):
            conns = [c for c in self._connections if c.topic == topic]
            if conns:
                times = (t for _, t, _ in self._reader.messages(connections=conns))
                return sample_period_ns(islice(times, PERIOD_SAMPLES))
        return sample_period_ns(())

    def schedule(self, timing) -> Schedule:
        return Schedule(timing, self.start_ns, self.end_ns, self.sample_period_ns)

    def read_pass(self, schedule: Schedule) -> Iterator[tuple[str, int, bytes]]:
        """The routed topics' messages of the window, (recorded topic, bag ns, CDR bytes)."""
        for conn, t_ns, raw in self._reader.messages(connections=self._connections,
                                                     start=schedule.first_ns,
                                                     stop=schedule.last_ns + 1):
            yield conn.topic, t_ns, bytes(raw)

    def close(self) -> None:
        try:
            self._reader.close()
        except Exception:  # closing a reader whose open failed half-way
            pass
