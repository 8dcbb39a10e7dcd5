"""Subscriptions the console takes from itself, in batches, instead of one executor event each.

A lab of thirty benches sends the console 300 temperatures and 120 diagnostic arrays a second.
On an executor each of them is one event: a Fast DDS listener wakes the executor's thread, which
takes the GIL, takes and converts the one message and runs its callback; that machinery, not
the callbacks, was most of the console's CPU (bench/fleet_cost.py). These subscriptions belong
to a side node that no executor spins (``_<console>_taken``: hidden by its leading underscore,
as ROS tools' own helper nodes are; no services, no rosout, no parameters), so no message
wakes anything; the console's own timer takes every waiting message of every one of them at
its tick (``rclpy``'s ``take_message``, what the executors call) and hands them to their
callbacks, in the order they were received, a batch per tick.

Nothing is lost between ticks as long as a reader's depth holds a tick's messages (each
subscription's depth is its own: no publisher has to match it).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter

from pt326_driver.ros import topics
from pt326_driver.ros.node_tools import qos_profile


class TakenTopics:
    def __init__(self, node: Node) -> None:
        # no services at all, and none of the command line's remaps (``-r __node:=``
        # would give it the console's own name): it only holds readers
        self.node = Node(f"_{node.get_name()}_taken", context=node.context,
                         namespace=node.get_namespace(), use_global_arguments=False,
                         start_parameter_services=False, enable_rosout=False,
                         parameter_overrides=[Parameter("start_type_description_service",
                                                        value=False)])
        self._subscriptions: dict[object, Callable] = {}  # subscription -> callback

    def add(self, topic: topics.Topic, name: str, callback: Callable, depth: int):
        """A subscription to ``topic`` under ``name`` keeping ``depth`` messages until taken;
        ``callback(msg)`` runs at the tick that takes it."""
        qos = dataclasses.replace(topic.qos, depth=max(depth, topic.qos.depth))
        sub = self.node.create_subscription(
            topic.message_class(), name, lambda _msg: None, qos_profile(qos),
            event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
        self._subscriptions[sub] = callback
        return sub

    def remove(self, sub) -> None:
        """Take what ``sub`` still holds, then destroy it."""
        callback = self._subscriptions.pop(sub, None)
        if callback is not None:
            for msg, _ in _take_all(sub):
                callback(msg)
            self.node.destroy_subscription(sub)

    def take(self) -> int:
        """Every message waiting in every subscription, to its callback, oldest received
        first (across topics too: a command answers the sample received before it); how
        many there were."""
        batch = []
        for sub, callback in list(self._subscriptions.items()):
            batch += [(info["received_timestamp"], n, callback, msg)
                      for n, (msg, info) in enumerate(_take_all(sub), start=len(batch))]
        batch.sort(key=lambda item: item[:2])
        for _, _, callback, msg in batch:
            callback(msg)
        return len(batch)

    def destroy(self) -> None:
        if self.node is None:
            return
        for sub in list(self._subscriptions):
            self.node.destroy_subscription(sub)
        self._subscriptions.clear()
        self.node.destroy_node()
        self.node = None


def _take_all(sub) -> list[tuple[object, dict]]:
    out = []
    while True:
        with sub.handle:
            taken = sub.handle.take_message(sub.msg_type, sub.raw)
        if taken is None:
            return out
        out.append(taken)
