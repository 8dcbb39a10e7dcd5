"""The input_staircase node on its own: levels on time, the heater off after the end, and the
timer mode for a driver that needs no answer."""

import pytest
from rclpy.node import Node
from std_msgs.msg import Float64

from pt326_driver.ros.in_process_graph import InProcessGraph
from pt326_identification.identification.staircase_node import StaircaseInputNode


def test_levels_follow_the_samples_time_and_end_at_the_final_level():
    with InProcessGraph() as graph:
        node = graph.add(StaircaseInputNode, use_sim_time=False,
                         parameters={"levels": [0.0, 1.0, 2.0], "durations": [5.0]})
        times = [100.0, 104.9, 105.0, 112.0, 114.99, 115.0, 200.0]  # stamps of samples
        assert [node.command_at(t) for t in times] == [0.0, 0.0, 1.0, 2.0, 2.0, 0.0, 0.0]
        assert node.finished


def test_timer_mode_publishes_without_feedback():
    with InProcessGraph() as graph:
        graph.add(StaircaseInputNode, use_sim_time=False,
                  parameters={"answer": "timer", "publish_period": 0.01, "levels": [1.5],
                              "durations": [60.0]})
        probe = graph.add(Node, "probe", use_sim_time=False)
        got = []
        probe.create_subscription(Float64, "actuator_command", lambda m: got.append(m.data), 10)
        assert graph.spin_until(lambda: len(got) >= 5, timeout=10.0)
    assert set(got) == {1.5}


def test_an_unknown_answer_mode_is_refused():
    with InProcessGraph() as graph, pytest.raises(ValueError, match="answer must be one of"):
        graph.add(StaircaseInputNode, use_sim_time=False, parameters={"answer": "sometimes"})
