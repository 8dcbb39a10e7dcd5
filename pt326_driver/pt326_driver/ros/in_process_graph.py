"""Run PT326 nodes together in one process, on one executor, in their own ROS context.

Used by the closed-loop experiment, the identification step test and the integration tests:
the same node classes that ``ros2 run`` starts, wired by topic names, spun by one executor
(``executors.py``: rclpy's EventsExecutor where it has one, else the SingleThreadedExecutor;
``executor="single"`` chooses the latter). Each graph has its own rclpy context, which is one DDS
participant; by default (``isolated``) its automatic discovery is OFF, so its nodes match
each other inside the participant and nothing else on the machine can hear them or be heard:
two runs at the same time never mix. ``isolated=False`` keeps discovery on this machine
(LOCALHOST, unless the environment says otherwise) for a graph that must meet other processes;
``discovery`` names the range outright (``OFF``, ``LOCALHOST``, ``SUBNET``).

Simulated time reaches the graph's nodes through **one** /clock subscription per graph: every
node added with ``use_sim_time`` has its clock attached to the graph's own
:class:`~rclpy.time_source.TimeSource` (on a hidden node, ``_pt326_clock``) instead of
subscribing /clock itself, so a lock-step sample costs one /clock delivery, not one per node.
The nodes still say ``use_sim_time: true`` and follow any /clock publisher, as under ``ros2 run``.

Ctrl-C / SIGTERM (with :meth:`InProcessGraph.stop_on_signals`) do not tear the graph down
mid-callback: they ask the spin loop to stop, and :meth:`close` then shuts down in order —
the driver writes 0 V and says so, recorders receive what is in flight, bags are closed.
"""

from __future__ import annotations

import os
import random
import signal
import time
from collections.abc import Callable
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.time_source import TimeSource

from pt326_driver.ros.executors import executor_kind, make_executor

#: The hidden node that carries a graph's one /clock subscription.
CLOCK_NODE = "_pt326_clock"
#: Longest :meth:`InProcessGraph.close` waits for its recorders to receive the final words of
#: the nodes stopped before them (s).
FINAL_WORDS_S = 3.0


def domain_id_of(given: int | None = None, what: str = "ROS_DOMAIN_ID") -> int:
    """``given``, else the environment's ROS_DOMAIN_ID (else 0), as every ROS node takes it:
    within 0..232, or a ValueError that says so (``what``: the option it came from)."""
    text = str(given) if given is not None else os.environ.get("ROS_DOMAIN_ID") or "0"
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= 232:
        raise ValueError(f"{what if given is not None else 'ROS_DOMAIN_ID'} must be a number "
                         f"within 0..232, got {text!r}")
    return value


class InProcessGraph:
    def __init__(self, namespace: str = "", domain_id: int | None = None,
                 isolated: bool = True, discovery: str | None = None,
                 executor: str | None = None) -> None:
        self.namespace = namespace
        self.executor_kind = executor_kind(executor)  # before init: a bad name raises here
        self.context = Context()
        key = "ROS_AUTOMATIC_DISCOVERY_RANGE"
        saved = os.environ.get(key)
        os.environ[key] = discovery or ("OFF" if isolated else (saved or "LOCALHOST"))
        try:  # rcl reads the discovery range when the context is initialised
            rclpy.init(context=self.context,
                       domain_id=random.randint(1, 101) if domain_id is None else domain_id,
                       signal_handler_options=SignalHandlerOptions.NO)
        finally:
            if saved is None:
                os.environ.pop(key)
            else:
                os.environ[key] = saved
        self.executor = make_executor(self.context, self.executor_kind)
        self.nodes: list = []
        self._clock_node: Node | None = None
        self._time_source: TimeSource | None = None
        self._closed = False
        self.stop_requested: str | None = None

    def stop_on_signals(self) -> None:
        """SIGINT/SIGTERM end the run in order instead of killing it (call from the main
        thread)."""
        def request_stop(signum, _frame):
            self.stop_requested = signal.Signals(signum).name

        signal.signal(signal.SIGINT, request_stop)
        signal.signal(signal.SIGTERM, request_stop)

    def add(self, node_class, *args, parameters: dict | None = None,
            params_file: str | Path | None = None, use_sim_time: bool = True,
            remap: dict[str, str] | None = None, **kwargs):
        """Build ``node_class(*args, **kwargs)`` in this graph's context and executor, with
        parameters (a dict, and/or a YAML file) and topic remappings as on a command line."""
        overrides = [Parameter("use_sim_time", value=use_sim_time)]
        overrides += [Parameter(k, value=v) for k, v in (parameters or {}).items()]
        cli = ["--ros-args"]
        if params_file:
            cli += ["--params-file", str(params_file)]
        for old, new in (remap or {}).items():
            cli += ["-r", f"{old}:={new}"]
        node = node_class(*args, context=self.context, namespace=self.namespace,
                          cli_args=cli if len(cli) > 1 else None,
                          parameter_overrides=overrides, **kwargs)
        self.nodes.append(node)
        if use_sim_time:
            self._share_sim_time(node)
        self.executor.add_node(node)
        return node

    def _share_sim_time(self, node) -> None:
        """Move the node's clock from its own /clock subscription to the graph's one."""
        own = getattr(node, "_time_source", None)  # rclpy's Node keeps it there (Jazzy)
        if not isinstance(own, TimeSource) or not own.ros_time_is_active:
            return  # an rclpy without it, or a node that chose wall time: leave it as it is
        if self._time_source is None:
            self._clock_node = Node(CLOCK_NODE, context=self.context, namespace=self.namespace,
                                    start_parameter_services=False, enable_rosout=False,
                                    parameter_overrides=[Parameter("use_sim_time",
                                                                   value=True)])
            self._time_source = self._clock_node._time_source
            self.executor.add_node(self._clock_node)
        own.detach_node()  # destroys the node's own /clock subscription; its clock stays
        self._time_source.attach_clock(node.get_clock())  # ...and follows the graph's

    def remove(self, node) -> None:
        """Destroy one node mid-run (as if its process died).

        Out of the executor first, then a short spin, then destroyed: rclpy's EventsExecutor
        still runs the events it had queued for a node it no longer spins, and one that ran
        after the node's destruction would use destroyed handles (InvalidHandle)."""
        self.executor.remove_node(node)
        self.nodes.remove(node)
        self.spin_for(0.05)
        node.destroy_node()

    def spin_until(self, done: Callable[[], bool], timeout: float = 30.0,
                   on_spin: Callable[[], None] | None = None) -> bool:
        """Spin until ``done()`` or ``timeout`` wall seconds; True if done."""
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() > deadline or self.stop_requested:
                return False
            self.executor.spin_once(timeout_sec=0.05)
            if on_spin is not None:
                on_spin()
        return True

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        """Shut every node down (the driver writes 0 V, a recorder closes its bag), then ROS.

        Each node's shutdown runs even if another's fails: drivers first (the heater), then
        the rest, then, once the recorders have received the drivers' final 0 V and a status
        after it (``has_final_words``; at most FINAL_WORDS_S), recorders.
        """
        if self._closed:
            return
        self._closed = True
        last = [n for n in self.nodes if getattr(n, "shutdown_last", False)]  # recorders
        first = [n for n in self.nodes if getattr(n, "shutdown_first", False)]  # drivers
        middle = [n for n in reversed(self.nodes) if n not in last and n not in first]
        errors = []

        def shut(nodes):
            for node in nodes:
                try:
                    shutdown = getattr(node, "shutdown", None)
                    if shutdown is not None:
                        shutdown()
                except Exception as exc:
                    errors.append(exc)

        marks = [(r, r.mark()) for r in last if hasattr(r, "mark")]
        shut(first)
        shut(middle)
        if last:
            try:  # recorders take what is in flight: the drivers' final 0 V and last status
                deadline = time.monotonic() + FINAL_WORDS_S  # (a stop request or not)
                while (not all(r.has_final_words(m) for r, m in marks)
                       and time.monotonic() < deadline):
                    self.executor.spin_once(timeout_sec=0.01)
                self.spin_for(0.05)  # and what came with them
            except Exception as exc:
                errors.append(exc)
        shut(last)
        for node in reversed(self.nodes):
            self.executor.remove_node(node)
            node.destroy_node()
        if self._clock_node is not None:
            self.executor.remove_node(self._clock_node)
            self._clock_node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)
        if errors:
            raise errors[0]

    def __enter__(self) -> InProcessGraph:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def wait_for_subscribers(graph: InProcessGraph, node, counts: dict[str, int],
                         timeout: float = 10.0) -> None:
    """Spin until each topic (resolved from ``node``) has at least that many subscribers."""
    ok = graph.spin_until(lambda: all(node.count_subscribers(t) >= n for t, n in counts.items()),
                          timeout)
    if not ok:
        have = {t: node.count_subscribers(t) for t in counts}
        raise TimeoutError(f"the graph did not connect within {timeout} s: subscribers {have}, "
                           f"wanted {counts}")
