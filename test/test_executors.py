"""The executor every process uses, and one /clock subscription per in-process graph."""

import pytest
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg

from pt326_control.controller_node import ControllerNode
from pt326_driver.bench.calibration_node import CalibrationNode
from pt326_driver.ros.executors import ENV, events_available, executor_kind
from pt326_driver.ros.in_process_graph import CLOCK_NODE, InProcessGraph
from pt326_driver.ros.node_tools import CLOCK_QOS

needs_events = pytest.mark.skipif(not events_available(), reason="rclpy has no EventsExecutor")


@needs_events
def test_the_events_executor_is_the_default_and_the_environment_or_the_caller_can_choose(
        monkeypatch):
    monkeypatch.delenv(ENV, raising=False)
    assert executor_kind() == "events"
    monkeypatch.setenv(ENV, "single")
    assert executor_kind() == "single"
    assert executor_kind("events") == "events"  # the caller's word wins
    monkeypatch.setenv(ENV, "multi")
    with pytest.raises(ValueError, match=r"\$PT326_EXECUTOR must be one of events, single, "
                                         r"got 'multi'"):
        executor_kind()
    with pytest.raises(ValueError, match="executor must be one of"):
        InProcessGraph(executor="fast")  # refused before any ROS context exists


def test_a_graph_s_sim_time_nodes_share_one_clock_subscription_and_follow_clock():
    with InProcessGraph() as graph:
        cal = graph.add(CalibrationNode)
        control = graph.add(ControllerNode)
        wall = graph.add(CalibrationNode, use_sim_time=False, remap={"__node": "wall_cal"})
        source = graph.add(Node, "clock_source", use_sim_time=False)
        pub = source.create_publisher(ClockMsg, "/clock", CLOCK_QOS)
        graph.spin_until(lambda: source.count_subscribers("/clock") >= 1, timeout=10.0)
        subscribers = [i.node_name for i in source.get_subscriptions_info_by_topic("/clock")]
        assert subscribers == [CLOCK_NODE]  # one, whatever the number of sim-time nodes
        for node in (cal, control):  # they still say they run on sim time ...
            assert node.get_parameter("use_sim_time").value is True
        msg = ClockMsg()
        msg.clock.sec = 1234
        pub.publish(msg)
        assert graph.spin_until(lambda: all(n.get_clock().now().nanoseconds == 1234 * 10**9
                                            for n in (cal, control)), timeout=10.0)
        # ... and a node on wall time is left on wall time
        assert wall.get_clock().now().nanoseconds > 10**18
