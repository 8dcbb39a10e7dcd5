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


def test_help_is_asked_before_ros_args_or_among_them():
    assert help_requested(["driver", "-h"])
    assert help_requested(["driver", "--help", "--ros-args", "-p", "a:=1"])
    assert help_requested(["driver", "--ros-args", "--help"])  # rcl would refuse it
    assert help_requested(["driver", "--ros-args", "-p", "a:=1", "-h", "--"])
    assert not help_requested(["driver", "--ros-args", "-p", "a:=1", "--", "--help"])
    assert not help_requested(["driver", "--ros-args", "-p", "help:=true"])
    assert not help_requested(["driver"])


NOT_YAML = "x: [\n"
EXECUTABLES = ("driver", "calibration", "switching_pi", "setpoint_profile", "input_staircase",
               "record", "console")


@pytest.mark.parametrize("executable", EXECUTABLES)
def test_every_executable_says_one_error_line_and_exits_2_for_bad_ros_arguments(
        executable, tmp_path):
    """A typo after --ros-args, a params file that is missing or not YAML, a -p without :=:
    one `error:` line naming it and exit 2, never rclpy's traceback nor rcl's own lines."""
    exe = Path(sys.executable).with_name(executable)
    bad = tmp_path / "bad.yaml"
    bad.write_text(NOT_YAML)
    cases = {
        ("--param-file", "x.yaml"): "error: unknown ROS argument(s) after --ros-args: "
                                    "--param-file x.yaml (did you mean --params-file?); see "
                                    "--help",
        ("--params-file", str(tmp_path / "none.yaml")):
            f"error: params file {tmp_path / 'none.yaml'}: no such file",
        ("--params-file", str(bad)): f"error: params file {bad} is not a ROS params file: ",
        ("-p", "kp"): "error: bad ROS argument '-p kp': not a valid parameter override rule",
    }
    for args, line in cases.items():
        out = subprocess.run([str(exe), "--ros-args", *args], capture_output=True, text=True,
                             timeout=60, cwd=tmp_path)
        assert (out.returncode, out.stdout) == (2, ""), (args, out.stdout, out.stderr)
        assert len(out.stderr.splitlines()) == 1 and out.stderr.startswith(line), (
            args, out.stderr)


@pytest.mark.parametrize("executable", EXECUTABLES)
def test_ros_args_help_prints_the_usage(executable):
    exe = Path(sys.executable).with_name(executable)
    out = subprocess.run([str(exe), "--ros-args", "--help"], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0 and out.stdout.startswith("usage: "), out.stderr
    assert "Traceback" not in out.stderr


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
