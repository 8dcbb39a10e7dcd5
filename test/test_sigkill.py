"""Killed with SIGKILL (power cut, OOM, a crash): the bag opens as it is.

The promise is in terms the writer controls, not in seconds: once the writer has flushed,
every message it had before that flush is in a file that opens unrepaired, and its
``metadata.yaml`` (replaced atomically after each flush) counts them. How many seconds of
samples a kill loses on a given machine is a figure: ``bench/bag_durability.py``.

Multi-process: the recorder runs in its own process, this test publishes to it over DDS
(discovery on this machine only, a domain of its own), waits until the recorder's
``metadata.yaml`` says a flush has taken what was sent, kills it with SIGKILL and opens what
is left with rosbags. Waits are bounded waits for the peer and for its flushes, never fixed
sleeps.
"""

import os
import random
import signal
import subprocess
import sys
import time

import pytest
import rclpy
import yaml
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Float64

from pt326_driver.bag.bag_io import read_messages
from pt326_driver.ros.node_tools import SAMPLE_QOS

#: the recorder in a process of its own
RECORDER = """
import sys, rclpy
from rclpy.executors import SingleThreadedExecutor
from pt326_driver.bag.recorder_node import BagRecorderNode
rclpy.init()
executor = SingleThreadedExecutor()
executor.add_node(BagRecorderNode(sys.argv[1], {"voltage": "std_msgs/msg/Float64"}))
executor.spin()
"""
#: samples sent at once, then the test waits for a flush to have taken them (fewer than the
#: QoS depth of 10, so a reliable publisher never drops one while the recorder is busy)
BURST = 5


def wait_for(condition, timeout, what):
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.02)


def on_disk(bag):
    """The voltage values the bag holds now, read as it is."""
    if not (bag / "metadata.yaml").exists():
        return []
    try:
        return [m.data for _, m in read_messages(bag).get("/voltage", [])]
    except Exception:  # read while a flush was being written (a moment): look again
        return []


def flushed(bag):
    """How many messages the writer's last flush put on disk: its metadata.yaml's count
    (-1 before the first)."""
    try:
        text = (bag / "metadata.yaml").read_text()
    except FileNotFoundError:
        return -1
    return yaml.safe_load(text)["rosbag2_bagfile_information"]["message_count"]


@pytest.fixture
def domain():
    domain_id = random.randint(1, 101)  # the range ROS calls safe on Linux
    context = Context()
    rclpy.init(context=context, domain_id=domain_id,
               signal_handler_options=SignalHandlerOptions.NO)
    yield domain_id, context
    rclpy.try_shutdown(context=context)


@pytest.mark.parametrize("bursts", [1, 6])
def test_a_recorder_killed_with_sigkill_keeps_everything_it_had_flushed(tmp_path, domain,
                                                                        bursts):
    domain_id, context = domain
    bag = tmp_path / "bag"
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id),
           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    proc = subprocess.Popen([sys.executable, "-c", RECORDER, str(bag)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    node = Node("sender", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    pub = node.create_publisher(Float64, "voltage", SAMPLE_QOS)
    sent = 0

    def send(n):
        nonlocal sent
        for _ in range(n):
            pub.publish(Float64(data=float(sent)))
            sent += 1

    try:
        wait_for(lambda: pub.get_subscription_count() > 0, 30, "the recorder to connect")
        wait_for(lambda: flushed(bag) == 0, 10, "metadata.yaml at the start")
        for _ in range(bursts):  # each burst taken by a flush before the next is sent
            send(BURST)
            wait_for(lambda: flushed(bag) == sent, 30, f"a flush of {sent} samples")
        promised = flushed(bag)
        assert on_disk(bag) == [float(k) for k in range(promised)]  # running: readable
        send(BURST)  # more, not waited for: the kill may come before their flush or after
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        at_kill = flushed(bag)
    finally:
        if proc.poll() is None:
            proc.kill()
        executor.shutdown()
        node.destroy_node()
    got = [m.data for _, m in read_messages(bag)["/voltage"]]  # opens as it is: no repair
    assert promised == bursts * BURST and at_kill >= promised
    # every sample flushed before the kill, in order, nothing lost in between, nothing made up
    assert got == [float(k) for k in range(len(got))]
    assert at_kill <= len(got) <= sent


def test_an_experiment_killed_with_sigkill_leaves_a_bag_that_opens(tmp_path):
    out = tmp_path / "run"
    exe = os.path.join(os.path.dirname(sys.executable), "closed_loop_experiment")
    proc = subprocess.Popen([exe, "--output-dir", str(out), "--setpoints", "50",
                             "--step-duration", "3600"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        wait_for(lambda: len(on_disk(out / "bag")) > 100, 120, "a hundred samples on disk")
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    messages = read_messages(out / "bag")
    assert len(messages["/voltage"]) > 100 and len(messages["/temperature"]) > 100
    assert "/actuator_command" in messages
