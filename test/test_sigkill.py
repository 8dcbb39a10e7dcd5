"""Killed with SIGKILL (power cut, OOM, a crash): the bag opens as it is.

Multi-process: the recorder runs in its own process, this test publishes to it over DDS
(discovery on this machine only, a domain of its own), kills it with SIGKILL and opens what
is left with rosbags. Waits are bounded waits for peers and for data on disk, never fixed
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
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Float64

from pt326_driver.bag.bag_io import FLUSH_PERIOD, read_messages
from pt326_driver.ros.node_tools import SAMPLE_QOS

#: the recorder in a process of its own, and beside it a witness node that writes the wall
#: time of every sample the process receives to stdout, unbuffered, so that what it received
#: is known after the kill
RECORDER = """
import os, sys, time, rclpy
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import Float64
from pt326_driver.ros.node_tools import SAMPLE_QOS
from pt326_driver.bag.recorder_node import BagRecorderNode
rclpy.init()
executor = SingleThreadedExecutor()
executor.add_node(BagRecorderNode(sys.argv[1], {"voltage": "std_msgs/msg/Float64"}))
witness = rclpy.create_node("witness")
witness.create_subscription(Float64, "voltage",
                            lambda m: os.write(1, f"{time.time_ns()}\\n".encode()), SAMPLE_QOS)
executor.add_node(witness)
executor.spin()
"""
RATE_HZ = 50.0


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


@pytest.fixture
def domain():
    domain_id = random.randint(1, 101)  # the range ROS calls safe on Linux
    context = Context()
    rclpy.init(context=context, domain_id=domain_id,
               signal_handler_options=SignalHandlerOptions.NO)
    yield domain_id, context
    rclpy.try_shutdown(context=context)


def test_a_recorder_killed_with_sigkill_leaves_a_bag_missing_at_most_one_second(
        tmp_path, domain):
    domain_id, context = domain
    bag = tmp_path / "bag"
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id),
           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    proc = subprocess.Popen([sys.executable, "-c", RECORDER, str(bag)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    node = Node("sender", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    pub = node.create_publisher(Float64, "voltage", SAMPLE_QOS)
    try:
        wait_for(lambda: pub.get_subscription_count() > 1, 30, "the recorder to connect")
        wait_for(lambda: (bag / "metadata.yaml").exists(), 10, "metadata.yaml at the start")
        sent, next_at = 0, time.monotonic()

        def send_until(condition, timeout, what):
            nonlocal sent, next_at
            deadline = time.monotonic() + timeout
            while not condition():
                assert time.monotonic() < deadline, f"timed out waiting for {what}"
                pub.publish(Float64(data=float(sent)))
                sent += 1
                next_at += 1 / RATE_HZ
                time.sleep(max(0.0, next_at - time.monotonic()))

        # running: the bag is readable as it goes (a flush has reached the disk) ...
        send_until(lambda: len(on_disk(bag)) >= 25, 30, "samples on disk")
        # ... then two more seconds of samples, and the kill
        more = sent + int(2 * RATE_HZ)
        send_until(lambda: sent >= more, 30, "two more seconds")
        proc.send_signal(signal.SIGKILL)
        received = [int(line) * 1e-9 for line in proc.stdout.read().split()]
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
        executor.shutdown()
        node.destroy_node()
    messages = read_messages(bag)["/voltage"]  # opens as it is: no repair
    got = [m.data for _, m in messages]
    assert got == [float(k) for k in range(len(got))]  # nothing lost in between
    # everything the process had received up to one second before its last sample is in the
    # bag (a measure of the flushing, not of how fast DDS delivered)
    last_stamp = messages[-1][0] * 1e-9  # the recorder's clock: when it took the sample
    missing = received[-1] - last_stamp
    assert missing <= 1.0, f"{missing:.2f} s of samples missing (flush every {FLUSH_PERIOD} s)"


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
