"""A node that records topics to a rosbag2 bag (MCAP) with `rosbags`.

Messages are taken serialized (``raw=True``) and written as they are, stamped with the node's
clock (sim time under ``use_sim_time``). ``ros2 bag record`` does the same job on a real ROS 2
install; this node exists so that a run records itself where ``ros2 bag`` is not installed.

It closes last: stopped by a signal (``ros2 launch`` sends every process its SIGINT at once),
it goes on recording until no publisher of ``applied_command`` is left (the driver has written
its final 0 V and its last status and gone) and a moment more for what is in flight, at most
``orderly_stop.LINGER_S`` (a driver that runs on, or was killed and stays in the graph until
its DDS lease ends). So a bag ends with the heater at 0 V.
"""

from __future__ import annotations

import importlib
import time
from dataclasses import replace
from pathlib import Path

from rclpy.node import Node

from pt326_driver.bag.bag_io import GRAPH_TOPICS, BagWriter
from pt326_driver.ros import topics as graph_topics
from pt326_driver.ros.node_tools import qos_profile
from pt326_driver.ros.topics import BY_NAME


def message_class(msgtype: str):
    """'std_msgs/msg/Float64' -> the rclpy message class."""
    package, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


#: The recorder's own queue per topic (a subscription's depth is its own: no publisher has to
#: match it): a recorder whose executor stalls (a flush, a busy machine) keeps up to this
#: many messages of a topic instead of the table's 10, which would drop the oldest.
QUEUE_DEPTH = 1000
#: What the recorder waits for on a stop: no publisher left on these (the driver's).
CLOSES_AFTER = (graph_topics.APPLIED_COMMAND.name,)
#: ... and then this long (s) for the messages in flight: the graph can tell the publisher is
#: gone before the executor has taken its last messages.
IN_FLIGHT_S = 0.2


class BagRecorderNode(Node):
    shutdown_last = True  # an in-process graph stops it after the others, to keep their last words

    def __init__(self, path: str | Path, topics: dict[str, str] | None = None,
                 storage: str = "mcap", node_name: str = "bag_recorder",
                 **node_kwargs) -> None:
        super().__init__(node_name, **node_kwargs)
        topics = dict(GRAPH_TOPICS if topics is None else topics)
        subs = {}
        for name, msgtype in topics.items():
            qos = BY_NAME[name].qos if name in BY_NAME else graph_topics.SAMPLES_QOS
            sub = self.create_subscription(message_class(msgtype), name,
                                           lambda data, n=name: self._on_message(n, data),
                                           qos_profile(replace(qos, depth=max(
                                               qos.depth, QUEUE_DEPTH))), raw=True)
            subs[name] = sub
        self._resolved = {name: sub.topic_name for name, sub in subs.items()}
        self.bag = BagWriter(path, {self._resolved[n]: t for n, t in topics.items()}, storage)
        self.subscriptions_by_topic = subs
        self._waited_for = [sub.topic_name for name, sub in subs.items()
                            if name in CLOSES_AFTER]
        self._alone_since: float | None = None

    def mark(self) -> dict[str, int]:
        """The counts so far, for :meth:`has_final_words`."""
        return dict(self.bag.counts)

    def has_final_words(self, mark: dict[str, int]) -> bool:
        """In one process (``InProcessGraph.close``): True once, since ``mark``, an
        ``applied_command`` (the driver's final 0 V) and a later ``/diagnostics`` message (its
        last status) are in the bag; True at once when this recorder records neither."""
        counts = self.bag.counts
        applied = [t for t in self._waited_for if t in counts]
        diagnostics = [t for t in counts if t.endswith(graph_topics.DIAGNOSTICS.name)]
        return all(counts[t] > mark.get(t, 0) for t in applied + diagnostics)

    def ready_to_stop(self) -> bool:
        """After a stop signal (``orderly_stop.linger``): True once the driver's publishers
        have been gone for IN_FLIGHT_S."""
        now = time.monotonic()
        if any(self.count_publishers(t) > 0 for t in self._waited_for):
            self._alone_since = None
            return False
        if self._alone_since is None:
            self._alone_since = now
        return now - self._alone_since >= IN_FLIGHT_S

    def _on_message(self, name: str, data: bytes) -> None:
        if not self.bag.closed:
            self.bag.write(self._resolved[name], self.get_clock().now().nanoseconds, data)

    def matched(self) -> bool:
        """True once every recorded topic has a publisher."""
        return all(self.count_publishers(name) > 0 for name in self._resolved.values())

    def count(self, name: str) -> int:
        return self.bag.counts[self._resolved[name]]

    def shutdown(self) -> None:
        self.bag.close()
