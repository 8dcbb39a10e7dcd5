"""The ``console`` executable's ROS manners, each console its own process as ``ros2 run``
starts it: its options are ROS parameters (``-p port:=``, with descriptors, served by its
parameter services; an option on the command line wins), each instance has a name of its
own, a bad parameter is one ``error:`` line and exit 2, and one or two Ctrl-C (``ros2
launch`` sends SIGINT, then SIGTERM) end it with status 0 and no traceback."""

from __future__ import annotations

import re
import signal
import socket
import time

import pytest
from rcl_interfaces.msg import ParameterType
from rclpy.node import Node
from rclpy.parameter_client import AsyncParameterClient

from pt326_control.console.cli import become_super_client
from pt326_driver.ros.in_process_graph import InProcessGraph

from bench_processes import Proc, bench_env

ANNOUNCE = re.compile(r"console: http://127\.0\.0\.1:(\d+)/")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def announced_port(proc: Proc) -> int:
    return int(ANNOUNCE.search(proc.wait_for(ANNOUNCE.search, timeout=60)).group(1))


@pytest.fixture
def env(tmp_path):
    return {**bench_env(offset=7), "ROS_LOG_DIR": str(tmp_path / "log")}


@pytest.fixture
def observer(env):
    """A node of the test's own on the consoles' domain, to look at the graph."""
    graph = InProcessGraph(domain_id=int(env["ROS_DOMAIN_ID"]), isolated=False,
                           discovery="LOCALHOST", executor="single")
    try:
        yield graph
    finally:
        graph.close()


def consoles_on(node) -> list[str]:
    return sorted(n for n, ns in node.get_node_names_and_namespaces()
                  if n.startswith("console_"))


def wait(done, timeout=30.0):
    deadline = time.monotonic() + timeout
    while not (value := done()):
        if time.monotonic() > deadline:
            raise AssertionError(f"not within {timeout} s")
        time.sleep(0.1)
    return value


def test_options_are_parameters_with_descriptors_and_the_command_line_wins(env, tmp_path,
                                                                           observer):
    by_parameter, by_option = free_port(), free_port()
    first = Proc("console", "--ros-args", "-p", f"port:={by_parameter}", "-p",
                 f"runs_dir:={tmp_path / 'runs'}", env=env)
    second = Proc("console", "--port", str(by_option), "--ros-args", "-p",
                  f"port:={by_parameter}", env=env)
    try:
        assert announced_port(first) == by_parameter
        assert announced_port(second) == by_option  # the option beats -p
        node = observer.add(Node, "observer", use_sim_time=False)
        names = wait(lambda: (lambda c: c if len(c) == 2 else None)(consoles_on(node)))
        assert len(set(names)) == 2  # two consoles, two names: no duplicate-name warning
        assert not any("same name" in line for line in first.lines + second.lines)
        # their parameter services answer, with the schema's descriptors
        values = {}
        for name in names:
            client = AsyncParameterClient(node, f"/{name}")
            assert client.wait_for_services(timeout_sec=20.0), name
            future = client.describe_parameters(["port", "host", "namespaces"])
            observer.executor.spin_until_future_complete(future, timeout_sec=20.0)
            port, host, namespaces = future.result().descriptors
            assert port.type == ParameterType.PARAMETER_INTEGER and port.read_only
            assert (port.integer_range[0].from_value, port.integer_range[0].to_value) == \
                (0, 65535)
            assert "loopback" in host.description and namespaces.read_only
            future = client.get_parameters(["port"])
            observer.executor.spin_until_future_complete(future, timeout_sec=20.0)
            values[name] = future.result().values[0].integer_value
        assert sorted(values.values()) == sorted([by_parameter, by_option])
    finally:
        for proc in (first, second):
            proc.stop()


@pytest.mark.parametrize("args,words", [
    (["--ros-args", "-p", "port:=70000"], "port"),
    (["--ros-args", "-p", "port:=eighty"], "port must be an integer"),
    (["--ros-args", "-p", "namespaces:=['*', '/bench1']"], '"*"'),
])
def test_a_bad_parameter_is_one_error_line_and_exit_2(env, args, words):
    proc = Proc("console", *args, env=env)
    assert proc.proc.wait(60) == 2, proc.output
    errors = [line for line in proc.lines if line.startswith("error:")]
    assert len(errors) == 1 and words in errors[0], proc.output
    assert "Traceback" not in proc.output


def test_a_port_in_use_is_one_error_line_and_exit_2(env):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        proc = Proc("console", "--port", str(s.getsockname()[1]), env=env)
        assert proc.proc.wait(60) == 2, proc.output
    assert re.search(r"^error: cannot serve the console on 127\.0\.0\.1:\d+: ", proc.output,
                     re.M), proc.output


@pytest.mark.parametrize("signals", [[signal.SIGINT], [signal.SIGINT, signal.SIGINT],
                                     [signal.SIGINT, signal.SIGTERM]])
def test_one_or_two_ctrl_c_are_a_clean_exit(env, signals):
    proc = Proc("console", "--port", "0", env=env)
    try:
        announced_port(proc)
        for sig in signals:
            proc.proc.send_signal(sig)
        assert proc.proc.wait(30) == 0, proc.output
    finally:
        proc.kill()
    assert "Traceback" not in proc.output and "KeyboardInterrupt" not in proc.output


def test_with_a_discovery_server_the_console_is_a_super_client():
    env = {"ROS_DISCOVERY_SERVER": "10.241.0.2:11811"}
    assert become_super_client(env) and env["ROS_SUPER_CLIENT"] == "TRUE"
    env = {"ROS_DISCOVERY_SERVER": "10.241.0.2:11811", "ROS_SUPER_CLIENT": "FALSE"}
    assert not become_super_client(env) and env["ROS_SUPER_CLIENT"] == "FALSE"  # theirs
    env = {}
    assert not become_super_client(env) and "ROS_SUPER_CLIENT" not in env  # multicast


def test_a_bad_students_file_is_one_error_line_and_exit_2(env, tmp_path):
    bad = tmp_path / "students.txt"
    bad.write_text("/bench1 anna-token-1\n/bench2\n")
    for args, words in [(["--students", str(tmp_path / "none.txt")],
                         f"error: cannot read the students file {tmp_path / 'none.txt'}: "
                         "No such file or directory"),
                        (["--students", str(bad)],
                         f"error: {bad} line 2: give NAMESPACE TOKEN, got '/bench2'")]:
        proc = Proc("console", "--port", "0", *args, env=env)
        assert proc.proc.wait(60) == 2, proc.output
        errors = [line for line in proc.lines if line.startswith("error:")]
        assert errors == [words], proc.output
        assert "Traceback" not in proc.output
