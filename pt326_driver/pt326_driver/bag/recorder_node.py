"""A node that records topics to a rosbag2 bag (MCAP) with `rosbags`.

Messages are taken serialized (``raw=True``) and written as they are, stamped with the node's
clock (sim time under ``use_sim_time``). ``ros2 bag record`` does the same job on a real ROS 2
install; this node exists so that a run records itself where ``ros2 bag`` is not installed.
"""

from __future__ import annotations

import importlib
from pathlib import Path

from rclpy.node import Node

from pt326_driver.bag.bag_io import GRAPH_TOPICS, BagWriter
from pt326_driver.ros.node_tools import SAMPLE_QOS, qos_profile
from pt326_driver.ros.topics import BY_NAME


def message_class(msgtype: str):
    """'std_msgs/msg/Float64' -> the rclpy message class."""
    package, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


class BagRecorderNode(Node):
    shutdown_last = True  # an in-process graph stops it after the others, to keep their last words
    def __init__(self, path: str | Path, topics: dict[str, str] | None = None,
                 storage: str = "mcap", node_name: str = "bag_recorder",
                 **node_kwargs) -> None:
        super().__init__(node_name, **node_kwargs)
        topics = dict(GRAPH_TOPICS if topics is None else topics)
        subs = {}
        for name, msgtype in topics.items():
            sub = self.create_subscription(message_class(msgtype), name,
                                           lambda data, n=name: self._on_message(n, data),
                                           qos_profile(BY_NAME[name].qos) if name in BY_NAME
                                           else SAMPLE_QOS, raw=True)
            subs[name] = sub
        self._resolved = {name: sub.topic_name for name, sub in subs.items()}
        self.bag = BagWriter(path, {self._resolved[n]: t for n, t in topics.items()}, storage)
        self.subscriptions_by_topic = subs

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
