"""One commander at a time, through the graph: a rogue publisher beside the controller.

Tried as on a shared lab network: a second node publishes 4.0 V on the bench's
``actuator_command`` while the controller runs. The driver must not heat the bench, must name
both nodes on /diagnostics, and must resume control once the rogue has gone.
"""

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import Temperature
from std_msgs.msg import Float64
from test_faults import rig_factory  # noqa: F401  (the fixture)


def add_rogue(rig, name="rogue", volts=4.0):
    """A node answering every temperature sample with ``volts`` on actuator_command."""
    rogue = rig.graph.add(Node, name)
    pub = rogue.create_publisher(Float64, "actuator_command", 10)
    rogue.create_subscription(Temperature, "temperature",
                              lambda _m: pub.publish(Float64(data=volts)), 10)
    return rogue


def last_driver_status(rig):
    rig.diagnostics.clear()
    assert rig.graph.spin_until(lambda: rig.status("pt326 /driver"), timeout=5)
    return rig.status("pt326 /driver")[-1]


def test_a_rogue_beside_the_controller_does_not_heat_the_bench_and_is_named(rig_factory):  # noqa: F811
    rig = rig_factory()
    rig.start({"actuator_command": 1, "setpoint": 1})
    rig.setpoint(45.0)
    rig.run(60.0)
    assert np.mean(rig.temps[-50:]) == pytest.approx(45.0, abs=0.5)
    before = len(rig.backend.writes)
    rogue = add_rogue(rig)
    arbiter = rig.driver.loop.arbiter
    assert rig.graph.spin_until(lambda: arbiter.blocked, timeout=10)
    n, hot = len(rig.backend.writes), rig.temps[-1]
    # the count is checked every sample, but the graph shows a new publisher a few ms after
    # its first message can arrive (discovery), and a lock-step sample takes about 1 ms: the
    # rogue's 4 V reaches the heater for those few samples at most (docs/safety.md)
    assert rig.backend.writes[before:n].count(4.0) <= 5
    rig.run(20.0)
    after = rig.backend.writes[n - 1:]
    assert len(after) > 150 and set(after) == {0.0}  # nothing, not the rogue's 4 V
    assert rig.temps[-1] < hot - 5.0  # the bench cools
    status = last_driver_status(rig)
    assert status.level == DiagnosticStatus.ERROR
    assert "/rogue" in status.message and "/switching_pi" in status.message
    values = {kv.key: kv.value for kv in status.values}
    assert "/rogue" in values["command_publishers"]

    rig.graph.remove(rogue)  # it leaves: the controller is alone again
    assert rig.graph.spin_until(lambda: not arbiter.blocked, timeout=10)
    rig.run(60.0)
    assert max(rig.applied[-300:]) > 1.0  # the loop commands again
    assert np.mean(rig.temps[-50:]) == pytest.approx(45.0, abs=0.5)
    assert last_driver_status(rig).level == DiagnosticStatus.OK


def test_command_source_obeys_only_the_named_node(rig_factory):  # noqa: F811
    rig = rig_factory(controller=False, driver_params={"command_source": "switching_pi"})
    add_rogue(rig, "stranger", volts=3.0)
    rig.start({"actuator_command": 1})
    rig.run(5.0)
    assert set(rig.backend.writes) == {0.0}  # alone on the topic, and still not obeyed
    status = last_driver_status(rig)
    assert status.level == DiagnosticStatus.ERROR and "/stranger" in status.message
    client = AsyncParameterClient(rig.probe, "driver")
    assert rig.graph.spin_until(client.services_are_ready, timeout=10)
    result = rig.call(client.set_parameters([Parameter("command_source", value="stranger")]))
    assert result.results[0].successful
    rig.run(2.0)
    assert rig.backend.writes[-1] == 3.0
    bad = rig.call(client.set_parameters([Parameter("command_source", value="not a node")]))
    assert not bad.results[0].successful and "command_source" in bad.results[0].reason


ROGUE = """
import sys, rclpy
from rclpy.node import Node
from std_msgs.msg import Float64
rclpy.init()
node = Node(sys.argv[1], namespace=sys.argv[2])  # a hidden name, as `ros2 topic pub` has
pub = node.create_publisher(Float64, "actuator_command", 10)
node.create_timer(0.1, lambda: pub.publish(Float64(data=4.0)))
print("rogue up", flush=True)
rclpy.spin(node)
"""


def test_a_rogue_in_another_process_is_named_in_the_error_line(tmp_path):
    """A publisher from another process is known to DDS before the ROS graph names its node
    (`_NODE_NAMESPACE_UNKNOWN_/_NODE_NAME_UNKNOWN_` for a moment). The driver writes 0 V at
    once, and its ERROR line and status say who it is, as `ros2 topic pub`'s hidden node
    (`/_ros2cli_<pid>`) would be named; its status says why it holds 0 V: two commanders."""
    import os
    import sys

    from bench_processes import Proc, bench_env

    env = bench_env(31)
    ns = f"/rogue_{os.getpid()}"
    rogue_name = f"_ros2cli_{os.getpid()}"
    script = tmp_path / "rogue.py"
    script.write_text(ROGUE)
    ros = ["--ros-args", "-r", f"__ns:={ns}"]
    procs = [Proc("driver", *ros, env=env), Proc("switching_pi", *ros, env=env)]
    try:
        procs[0].wait_for(lambda line: "driver up" in line, 60)
        procs.append(Proc(os.path.basename(sys.executable), str(script), rogue_name, ns,
                          env=env))
        line = procs[0].wait_for(lambda line: "commanders on actuator_command" in line, 60)
        assert "[ERROR]" in line and f"{ns}/{rogue_name}" in line and f"{ns}/switching_pi" in line
        assert "UNKNOWN" not in line and line.count("two commanders") == 1
        for proc in procs:
            assert proc.stop() in (0, -2), proc.output
    finally:
        for proc in procs:
            proc.kill()
    driver = procs[0].output
    after_block = driver[driver.index("two commanders"):]
    assert "UNKNOWN" not in driver and "no actuator_command for" not in after_block, driver
