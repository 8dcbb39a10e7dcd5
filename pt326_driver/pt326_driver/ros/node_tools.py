"""Plumbing shared by the PT326 nodes: QoS, parameter declaration, diagnostics, a clean main().

The four packages' nodes all use these, so the conventions live in one place.
"""

from __future__ import annotations

import difflib
import functools
import os
import re
import sys
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from pt326_driver.bench.backends.base import BackendError
from pt326_driver.ros import topics
from pt326_driver.ros.executors import make_executor
from pt326_driver.ros.orderly_stop import (
    StopSignals,
    linger,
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


class RosArgumentsError(ValueError):
    """ROS arguments or a params file rcl refused; the message is one line saying which."""


#: The arguments rcl takes after --ros-args (rcl/arguments.h), for "did you mean".
ROS_FLAGS = ("--params-file", "--param", "-p", "--remap", "-r", "--enclave", "-e",
             "--log-level", "--log-config-file", "--enable-rosout-logs",
             "--disable-rosout-logs", "--enable-stdout-logs", "--disable-stdout-logs",
             "--enable-external-lib-logs", "--disable-external-lib-logs")
_RCL_PARSE = re.compile(r"Couldn't parse (?P<what>[^:']+): '(?P<arg>.*?)'\. Error: "
                        r"(?P<why>.*?)(?:, at /.*)?$", re.DOTALL)


def ros_arguments_problem(exc: Exception) -> str:
    """rclpy's refusal of the ROS arguments (UnknownROSArgsError, RCLError) as one line."""
    text = str(exc)
    if type(exc).__name__ == "UnknownROSArgsError":
        words = re.findall(r"'((?:[^'\\]|\\.)*)'", text) or [text]
        hints = [f"did you mean {m[0]}?" for w in words if w.startswith("-")
                 for m in [difflib.get_close_matches(w, ROS_FLAGS, n=1)] if m]
        return (f"unknown ROS argument(s) after --ros-args: {' '.join(words)}"
                f"{' (' + ' '.join(hints) + ')' if hints else ''}; see --help")
    found = _RCL_PARSE.search(text)
    if found and found["what"] == "params file":
        path = found["arg"].removeprefix("--params-file").strip()
        if not os.path.isfile(path):
            return f"params file {path}: no such file"
        why = " ".join(found["why"].split())
        if why.startswith("Error opening YAML file"):
            return f"params file {path}: cannot be opened"
        return f"params file {path} is not a ROS params file: {why}"
    if found:
        return (f"bad ROS argument {found['arg']!r}: not a valid {found['what']} "
                "(-p NAME:=VALUE, -r FROM:=TO)")
    return " ".join(re.sub(r", at /\S+", "", text).split())


@contextmanager
def _stderr_held() -> Iterator[list[bytes]]:
    """rcl prints its own lines on stderr when it refuses arguments (``Failed to parse global
    arguments``): hold what is written to fd 2 meanwhile; the caller decides to replay it."""
    sys.stderr.flush()
    saved = os.dup(2)
    held: list[bytes] = []
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield held
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            held.append(tmp.read())


def _replay(held: list[bytes]) -> None:
    if held and held[0]:
        os.write(2, held[0])


def ros_init(args=None, **init_kwargs) -> None:
    """``rclpy.init``, its refusal of the ROS arguments or a params file raised as
    :class:`RosArgumentsError` with one line (rcl's own lines are not shown then)."""
    with _stderr_held() as held:
        try:
            rclpy.init(args=args if args is not None else sys.argv, **init_kwargs)
            problem = None
        except RuntimeError as exc:  # UnknownROSArgsError, RCLError
            problem = ros_arguments_problem(exc)
    if problem is not None:
        raise RosArgumentsError(problem)
    _replay(held)


def without_ros_args(argv: list[str]) -> list[str]:
    """``rclpy.utilities.remove_ros_args``, refusals raised as :class:`RosArgumentsError`."""
    with _stderr_held() as held:
        try:
            rest, problem = remove_ros_args(argv), None
        except RuntimeError as exc:
            rest, problem = [], ros_arguments_problem(exc)
    if problem is not None:
        raise RosArgumentsError(problem)
    _replay(held)
    return rest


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
    with status 2; so are ROS arguments rcl refuses (``--param-file``, ``-p x``) and a params
    file that is missing or not one (:func:`ros_init`).
    """
    stop = StopSignals().install()  # before init: a signal during start-up is a stop request
    node = None
    status = 0
    try:
        try:
            ros_init(args, signal_handler_options=SignalHandlerOptions.NO)
        except RosArgumentsError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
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
            if stop.requested is not None:
                stop.stopping = True  # no KeyboardInterrupt in the linger: it is bounded
                linger(executor, context, node)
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
