"""The console's taken topics (console/taken_topics.py): no executor runs their callbacks; a
take hands every waiting message to its callback in the order received, across topics (a
bench view's command must fill the row of the sample received before it), and a reader holds
its depth of messages between two takes."""

from __future__ import annotations

import time

from rclpy.node import Node
from std_msgs.msg import Float64

from pt326_control.console.taken_topics import TakenTopics
from pt326_driver.ros import topics
from pt326_driver.ros.in_process_graph import InProcessGraph
from pt326_driver.ros.node_tools import qos_profile


def test_a_take_hands_over_every_waiting_message_in_received_order_across_topics():
    with InProcessGraph() as g:
        source = g.add(Node, "source", use_sim_time=False)
        first = source.create_publisher(Float64, "/first", 10)
        second = source.create_publisher(Float64, "/second", 10)
        owner = g.add(Node, "owner", use_sim_time=False)
        taken = TakenTopics(owner)
        got: list[tuple[str, float]] = []
        taken.add(topics.SETPOINT, "/first", lambda m: got.append(("first", m.data)), 100)
        taken.add(topics.SETPOINT, "/second", lambda m: got.append(("second", m.data)), 100)
        assert qos_profile(topics.SETPOINT.qos).depth == 10  # its own depth, no one else's
        assert g.spin_until(lambda: first.get_subscription_count() == 1 and
                            second.get_subscription_count() == 1, timeout=20)
        n = 40  # more than the topics' own keep-last 10: the depth given is what holds
        for i in range(n):
            first.publish(Float64(data=float(i)))
            time.sleep(0.001)  # apart in reception time (not a wait for a peer)
            second.publish(Float64(data=float(i)))
            time.sleep(0.001)
        g.spin_for(0.2)  # the graph spins: the executor runs none of the taken callbacks
        assert got == []
        deadline = time.monotonic() + 10
        while len(got) < 2 * n and time.monotonic() < deadline:
            taken.take()
        expected = [(name, float(i)) for i in range(n) for name in ("first", "second")]
        assert got == expected
        assert taken.take() == 0
        taken.destroy()
