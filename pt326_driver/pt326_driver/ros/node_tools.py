"""Plumbing shared by the PT326 nodes: QoS, parameter declaration, diagnostics, a clean main().

The four packages' nodes all use these, so the conventions live in one place.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from pt326_driver.bench.backends.base import BackendError
from pt326_driver.ros import topics
from pt326_driver.ros.executors import make_executor
from pt326_driver.ros.orderly_stop import (
    StopSignals,
    report,
    shut_down_ros,
    spin_until_stopped,
    stop_node,
)


@functools.cache
def qos_profile(qos: topics.Qos) -> QoSProfile:
    """The rclpy QoSProfile of a topic's QoS (``topics.py``); one object per QoS."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=qos.depth,
                      reliability=(ReliabilityPolicy.RELIABLE if qos.reliable
                                   else ReliabilityPolicy.BEST_EFFORT),
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if qos.transient_local
                                  else DurabilityPolicy.VOLATILE))


def publisher(node: Node, topic: topics.Topic, name: str | None = None, **kwargs):
    """``node.create_publisher`` for one of ``topics.py``'s topics: its type and QoS from there;
    ``name`` another name for it (e.g. in another bench's namespace: ``topic.in_namespace``)."""
    return node.create_publisher(topic.message_class(), name or topic.name,
                                 qos_profile(topic.qos), **kwargs)


def subscription(node: Node, topic: topics.Topic, callback, name: str | None = None, **kwargs):
    """``node.create_subscription`` for one of ``topics.py``'s topics (see :func:`publisher`)."""
    return node.create_subscription(topic.message_class(), name or topic.name, callback,
                                    qos_profile(topic.qos), **kwargs)


#: Samples, commands and setpoints (``topics.SAMPLES_QOS``): reliable, keep-last 10.
SAMPLE_QOS = qos_profile(topics.SAMPLES_QOS)
#: The simulation clock (``topics.CLOCK_QOS``): the driver publishes it and every node with
#: use_sim_time follows it.
CLOCK_QOS = qos_profile(topics.CLOCK_QOS)
DIAGNOSTICS_QOS = qos_profile(topics.DIAGNOSTICS.qos)
#: Absolute, as the ROS diagnostics tools expect; each status names its node, so benches in
#: different namespaces stay apart on the one topic.
DIAGNOSTICS_TOPIC = topics.DIAGNOSTICS.name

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
    """Spin one node until Ctrl-C / SIGTERM, then stop it in order (:mod:`.orderly_stop`).

    The process keeps SIGINT and SIGTERM to itself (rclpy's handler, which shuts ROS down from
    another thread, is not installed): a signal only asks the spin loop to stop; then the
    node's timers are cancelled, its ``shutdown()`` (if it has one) runs while ROS is still up
    (the driver writes 0 V, confirms it and says so), the node is destroyed and ROS shut down,
    each step once, in this order. More signals during the stop, and after it until the
    process exits, are ignored. Exit status 0,
    or 1 if a step of the stop failed (said in one line each). A node that ends by itself
    (``play`` at its bag's end) sets ``node.exit_status``: the spin ends, the same stop runs,
    and the process exits with that status. Configuration errors raised
    while the node is built are printed as one line, not a traceback, and the process exits
    with status 2.
    """
    stop = StopSignals().install()  # before init: a signal during start-up is a stop request
    node = None
    status = 0
    try:
        rclpy.init(args=args if args is not None else sys.argv,
                   signal_handler_options=SignalHandlerOptions.NO)
        context = rclpy.get_default_context()
        executor = None
        try:
            try:
                executor = make_executor(context)  # $PT326_EXECUTOR, else the EventsExecutor
                node = make_node()
            except (ValueError, BackendError) as exc:  # bad configuration or no bench: say it
                print(f"error: {exc}", file=sys.stderr)
                return 2
            executor.add_node(node)
            spin_until_stopped(executor, context, stop,
                               lambda: getattr(node, "exit_status", None) is not None)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass  # a callback stuck past the third signal, or ROS shut down from elsewhere
        finally:
            stop.stopping = True
            problems = stop_node(node, executor) if node is not None else []
            try:
                shut_down_ros(context, executor)
            except Exception as exc:
                problems.append(f"ROS shutdown: {type(exc).__name__}: {exc}")
            report(problems, stop)
            status = 1 if problems else getattr(node, "exit_status", None) or 0
    finally:
        stop.ignore_from_now()  # what is left is the interpreter's exit
    return status


def health_array(node: Node, name: str, health) -> DiagnosticArray:
    """A core's :class:`~.health.Health` as the node's diagnostics message."""
    return diagnostic_array(node, name, bytes([health.level]), health.message, health.values)
