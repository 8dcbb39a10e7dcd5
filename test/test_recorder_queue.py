"""The recorder keeps what it is sent while its executor is held up (a flush, a busy machine):
its own queue is deep, not the table's keep-last 10, which drops the oldest."""

import pytest
from rclpy.node import Node
from std_msgs.msg import Float64

from pt326_driver.bag import recorder_node
from pt326_driver.bag.bag_io import read_messages
from pt326_driver.bag.recorder_node import BagRecorderNode
from pt326_driver.ros import topics
from pt326_driver.ros.in_process_graph import InProcessGraph, wait_for_subscribers
from pt326_driver.ros.node_tools import publisher

BURST = 300  # 30 s of a 10 Hz bench, published while the recorder's executor does not run


def _record_a_burst(path) -> list[float]:
    with InProcessGraph(namespace="/held") as graph:
        recorder = graph.add(BagRecorderNode, path)
        talker = graph.add(Node, "talker")
        pub = publisher(talker, topics.SETPOINT)
        wait_for_subscribers(graph, talker, {topics.SETPOINT.name: 1})
        for k in range(BURST):  # nothing spins meanwhile: the recorder is held up
            pub.publish(Float64(data=float(k)))
        graph.spin_until(lambda: recorder.bag.counts.get("/held/setpoint", 0) >= BURST, 3.0)
    return [m.data for _, m in read_messages(path, ["/held/setpoint"])["/held/setpoint"]]


def test_a_held_up_recorder_keeps_every_message_in_order(tmp_path):
    assert _record_a_burst(tmp_path / "bag") == [float(k) for k in range(BURST)]


def test_with_the_tables_keep_last_10_it_would_lose_them(tmp_path, monkeypatch):
    """The test can fail: the same burst into a recorder with the table's depth."""
    monkeypatch.setattr(recorder_node, "QUEUE_DEPTH", topics.SAMPLES_QOS.depth)
    kept = _record_a_burst(tmp_path / "bag")
    assert len(kept) < BURST and kept == [float(k) for k in range(BURST - len(kept), BURST)]
    assert pytest.approx(len(kept), abs=1) == topics.SAMPLES_QOS.depth
