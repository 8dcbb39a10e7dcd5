"""Plumbing shared by the PT326 nodes: QoS, parameter declaration, diagnostics, a clean main().

The four packages' nodes all use these, so the conventions live in one place.
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .backends.base import BackendError

#: Samples, commands and setpoints: reliable, so lock-step never loses the sample it waits for,
#: and deep enough that a burst of samples is not dropped while a callback runs.
SAMPLE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
#: The simulation clock: the driver publishes it and every node with use_sim_time follows it.
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
DIAGNOSTICS_QOS = SAMPLE_QOS
#: Absolute, as the ROS diagnostics tools expect; each status names its node, so benches in
#: different namespaces stay apart on the one topic.
DIAGNOSTICS_TOPIC = "/diagnostics"

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR"}




def diagnostic_array(node: Node, name: str, level: int, message: str,
                     values: dict[str, object]) -> DiagnosticArray:
    """One status, its hardware_id the node's full name (namespace included)."""
    status = DiagnosticStatus(level=level, name=name, message=message,
                              hardware_id=node.get_fully_qualified_name(),
                              values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
    msg = DiagnosticArray(status=[status])
    msg.header.stamp = node.get_clock().now().to_msg()
    return msg


def status_name(node: Node) -> str:
    """A node's diagnostic status name, distinct per bench: ``pt326 /bench2/driver``."""
    return f"pt326 {node.get_fully_qualified_name()}"


def run_node(make_node: Callable[[], Node], args=None) -> int:
    """Spin one node until Ctrl-C / SIGTERM, then shut it down cleanly.

    A node's ``shutdown()`` (if it has one) runs before it is destroyed: the driver writes 0 V
    there. Configuration errors raised while the node is built are printed as one line, not a
    traceback, and the process exits with status 2.
    """
    # rclpy's handler (installed over this by init) stops the spin on Ctrl-C; under it SIGINT
    # is ignored, so no KeyboardInterrupt lands wherever a later Ctrl-C comes, e.g. in the
    # middle of the driver's 0 V or a recorder closing its bag (ros2 launch signals its
    # process group, then each node: every node gets two), nor kills the exiting process
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    rclpy.init(args=args if args is not None else sys.argv)
    node = None
    try:
        executor = SingleThreadedExecutor()
        try:
            node = make_node()
        except (ValueError, BackendError) as exc:  # bad configuration or no bench: say it
            print(f"error: {exc}", file=sys.stderr)
            return 2
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise  # a real error
        # else: Ctrl-C/SIGTERM arrived while starting; shut down as below
    finally:
        if node is not None:
            shutdown = getattr(node, "shutdown", None)
            if shutdown is not None:
                shutdown()
            node.destroy_node()
        rclpy.try_shutdown()
        if args is not None:  # called from Python (tests): give the caller its handler back;
            signal.signal(signal.SIGINT, previous)  # a process keeps ignoring until it exits
    return 0


def health_array(node: Node, name: str, health) -> DiagnosticArray:
    """A core's :class:`~.health.Health` as the node's diagnostics message."""
    return diagnostic_array(node, name, bytes([health.level]), health.message, health.values)
