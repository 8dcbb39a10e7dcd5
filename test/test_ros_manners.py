"""ROS manners: `--help` without starting a node, the driver's own `~/reset_trip`, diagnostic
status names distinct per bench, and a calibration that does not say OK while no voltage
arrives."""

import subprocess
import sys
from pathlib import Path

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from pt326_control import controller_node, setpoint_profile_node
from pt326_driver.bench import calibration_node, driver_node
from pt326_driver.bench.calibration_node import CalibrationNode
from pt326_driver.bench.driver_node import DriverNode
from pt326_driver.ros.in_process_graph import InProcessGraph
from pt326_driver.ros.node_help import help_requested
from pt326_driver.ros.staleness import InputWatch
from pt326_identification.identification import staircase_node


@pytest.mark.parametrize("module, executable, parameter", [
    (driver_node, "driver", "trip_temperature"),
    (calibration_node, "calibration", "voltage_timeout"),
    (controller_node, "switching_pi", "kp"),
    (setpoint_profile_node, "setpoint_profile", "setpoints"),
    (staircase_node, "input_staircase", "levels"),
])
def test_help_prints_usage_and_the_parameters_without_starting_the_node(
        module, executable, parameter, capsys):
    assert module.main([executable, "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: ros2 run ") and f" {executable} [--ros-args" in out
    assert f"\n  {parameter} (" in out
    assert not rclpy.ok()  # ROS was never initialised: no node ran


def test_driver_help_as_a_process_exits_0_and_starts_nothing():
    exe = Path(sys.executable).with_name("driver")
    out = subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "sim.seed (" in out.stdout and "driver up" not in out.stdout + out.stderr


def test_help_is_only_what_comes_before_ros_args():
    assert help_requested(["driver", "-h"])
    assert help_requested(["driver", "--help", "--ros-args", "-p", "a:=1"])
    assert not help_requested(["driver", "--ros-args", "--help"])
    assert not help_requested(["driver"])


def test_status_names_carry_the_namespace_and_reset_trip_is_the_drivers_own():
    ns = "/bench2"
    with InProcessGraph(namespace=ns) as graph:
        graph.add(DriverNode, use_sim_time=False)
        graph.add(CalibrationNode)
        probe = graph.add(Node, "probe")
        statuses = {}
        probe.create_subscription(DiagnosticArray, "/diagnostics",
                                  lambda m: statuses.update({s.name: s for s in m.status}), 10)
        reset = probe.create_client(Trigger, "driver/reset_trip")  # /bench2/driver/reset_trip
        assert graph.spin_until(lambda: len(statuses) >= 2 and reset.service_is_ready(), 20)
        assert {"pt326 /bench2/driver", "pt326 /bench2/calibration"} <= set(statuses)
        assert statuses["pt326 /bench2/driver"].hardware_id == "/bench2/driver"
        services = dict(probe.get_service_names_and_types())
        assert "/bench2/driver/reset_trip" in services and "/bench2/reset_trip" not in services
        future = reset.call_async(Trigger.Request())
        assert graph.spin_until(future.done, 10)
        assert future.result().success  # not tripped: nothing to reset, and it says so


# ---- calibration: no OK while no voltage arrives ---------------------------------------------
def test_an_input_watch_says_what_is_missing():
    watch = InputWatch("voltage", 1.0, started=100.0)
    assert watch.problem(100.5) == "waiting for voltage"
    assert "no voltage yet" in watch.problem(102.0)
    watch.seen(102.0)
    assert watch.problem(102.9) is None
    assert watch.problem(104.0) == "no voltage for 2.0 s (timeout 1 s)"
    with pytest.raises(ValueError):
        InputWatch("voltage", 0.0, 0.0)


def test_calibration_reports_warn_until_voltage_arrives_and_after_it_stops():
    with InProcessGraph() as graph:
        graph.add(CalibrationNode, parameters={"voltage_timeout": 0.3})
        probe = graph.add(Node, "probe")
        pub = probe.create_publisher(Float64, "voltage", 10)
        seen = []
        probe.create_subscription(DiagnosticArray, "/diagnostics",
                                  lambda m: seen.extend(m.status), 10)

        def next_status():
            n = len(seen)
            assert graph.spin_until(lambda: len(seen) > n, 10)
            return seen[-1]

        first = next_status()
        assert first.level == DiagnosticStatus.WARN and "voltage" in first.message

        def fed_and_ok():
            pub.publish(Float64(data=0.0))
            graph.spin_for(0.05)
            return bool(seen) and seen[-1].level == DiagnosticStatus.OK

        assert graph.spin_until(fed_and_ok, 10)
        assert seen[-1].message == "converting"
        stale = next_status()  # nothing sent for a diagnostics period (> the 0.3 s timeout)
        assert stale.level == DiagnosticStatus.WARN and "no voltage for" in stale.message
