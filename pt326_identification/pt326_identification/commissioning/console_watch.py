"""``commission --console``: commission's bench shown in the operator console as a bench, and
stopped from there. The ROS side of commission; imported only with ``--console``.

Commission owns the DAQ, so for the run it is the bench's driver: a node named ``driver`` in
the root namespace (as ``ros2 run pt326_driver driver``; on the environment's ROS domain and
discovery range, so a lab's console or ``ros2 topic echo`` see it too) publishes what the
bench really did, sample by sample, from :class:`.session.Bench`'s observer:
``applied_command`` (the volts held over the sample that passed), ``temperature`` (stamped),
``setpoint`` in a verification run (the one the controller holds), ``/diagnostics`` once a
second and at each change of phase (:meth:`.session.Bench.health`: the phase, what the
bench does, the progress line: what the console's tile shows) and, in lock-step, ``/clock``
from bench time (the console follows it, as ``closed_loop_experiment --console`` does: a
lock-step commissioning plays in some ten seconds, and its plot is in bench seconds).

It never publishes ``actuator_command``: a driver in the namespace would obey it. The loop
belongs to commission: a ``setpoint`` from anyone else (the console's setpoint control,
``ros2 topic pub``) changes nothing, and the node says so in one warning line every
:data:`IGNORED_WARNING_S`. Its ``~/hold_heater_off`` (std_srvs/SetBool, what the console's
heater off calls) stops the commissioning at the next sample through
:meth:`.session.Bench.request_stop`: Ctrl-C's path (heater at 0 V, the record kept, exit
status 130). There is no controller node: the console's parameter controls find no service.

Another bench in the namespace (a ``temperature`` publisher, another ``driver``) would be
mixed into the same tile: :meth:`ConsoleWatch.check_alone` refuses, at the start and again
before anything heats, once the node has been up :data:`DISCOVERY_S` (the pre-checks' time at
0 V counts: in real time they take longer than that, so only a lock-step run waits, up to
some 2.5 s).
"""

from __future__ import annotations

import socket
import threading
import time
from collections import Counter
from pathlib import Path

from builtin_interfaces.msg import Time
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Temperature
from std_msgs.msg import Float64
from std_srvs.srv import SetBool, Trigger

from pt326_control.console.graph import add_console, announce
from pt326_driver.ros import topics
from pt326_driver.ros.health import ERROR, OK, Health
from pt326_driver.ros.in_process_graph import InProcessGraph, domain_id_of
from pt326_driver.ros.node_tools import health_array, publisher, status_name, subscription
from pt326_identification.cli_support import InputError

#: Wall seconds a new participant may take to hear of the others on this machine (Fast DDS:
#: up to 2.6 s measured here between two processes on one host).
DISCOVERY_S = 3.0
#: what rclpy names a publisher's node before discovery has told its name
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"
#: Wall seconds between two "setpoint ignored" warnings.
IGNORED_WARNING_S = 10.0
#: Wall seconds between two statuses on /diagnostics (a driver's rate).
STATUS_PERIOD_S = 1.0
#: Why the bench stopped, when the console (any caller of ~/hold_heater_off) held it off.
HELD_OFF = "heater held off from the console (driver/hold_heater_off)"
DRIVER_NODE = "driver"


def _stamp(t: float, msg: Time) -> Time:
    ns = round(t * 1e9)
    msg.sec, msg.nanosec = divmod(ns, 1_000_000_000)
    return msg


class CommissionDriverNode(Node):
    """The ``driver`` of commission's bench: it publishes what ``publish_sample`` is told
    and the status ``health()`` gives; ``hold(on)`` answers ``~/hold_heater_off``."""

    def __init__(self, health, hold, lockstep: bool, **node_kwargs) -> None:
        super().__init__(DRIVER_NODE, **node_kwargs)
        self._health_of, self._hold_asked = health, hold
        self._applied_pub = publisher(self, topics.APPLIED_COMMAND)
        self._temperature_pub = publisher(self, topics.TEMPERATURE)
        self._setpoint_pub = publisher(self, topics.SETPOINT)
        self._diag_pub = publisher(self, topics.DIAGNOSTICS)
        self._clock_pub = publisher(self, topics.CLOCK) if lockstep else None
        subscription(self, topics.SETPOINT, self._on_setpoint)
        self.create_service(SetBool, "~/hold_heater_off", self._on_hold_heater_off)
        self.create_service(Trigger, "~/reset_trip", self._on_reset_trip)
        self.create_timer(STATUS_PERIOD_S, self.publish_status,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._temperature_msg = Temperature()
        self._temperature_msg.header.frame_id = "pt326"
        self._clock_msg = ClockMsg()
        self._own_setpoints: Counter = Counter()  # published, not yet heard back
        self._setpoint: float | None = None
        self.ignored_setpoints = 0
        self._last_applied: float | None = None
        self._host = socket.gethostname()

    # ---- from the bench (commission's thread) --------------------------------------------
    def publish_sample(self, t: float, u: float, y: float, setpoint: float | None) -> None:
        """Sample k: the volts held over the sample that passed (u[k-1]), then y[k] stamped
        with bench time (lock-step, /clock first) or this node's clock (real time)."""
        if self._clock_pub is not None:
            _stamp(t, self._clock_msg.clock)
            self._clock_pub.publish(self._clock_msg)
            _stamp(t, self._temperature_msg.header.stamp)
        else:
            self._temperature_msg.header.stamp = self.get_clock().now().to_msg()
        if self._last_applied is not None:
            self._applied_pub.publish(Float64(data=self._last_applied))
        self._last_applied = u
        if setpoint is not None and setpoint != self._setpoint:
            self._own_setpoints[setpoint] += 1
            self._setpoint_pub.publish(Float64(data=setpoint))
        self._setpoint = setpoint
        if y == y:  # a missed sample (NaN) is not published
            self._temperature_msg.temperature = y
            self._temperature_pub.publish(self._temperature_msg)

    def publish_status(self) -> None:
        health: Health = self._health_of()
        health.values.update({"host": self._host, "ignored_setpoints": self.ignored_setpoints})
        self._diag_pub.publish(health_array(self, status_name(self), health))

    def last_words(self, health: Health) -> None:
        """The heater's 0 V and the last status, waited for (at most a second) until every
        subscriber has them."""
        self._applied_pub.publish(Float64(data=0.0))
        health.values.update({"host": self._host, "ignored_setpoints": self.ignored_setpoints})
        self._diag_pub.publish(health_array(self, status_name(self), health))
        for pub in (self._applied_pub, self._diag_pub):
            pub.wait_for_all_acked(Duration(seconds=1.0))

    # ---- from ROS (the spinning thread) -----------------------------------------------------
    def _on_setpoint(self, msg: Float64) -> None:
        if self._own_setpoints[msg.data] > 0:  # our own, heard back
            self._own_setpoints[msg.data] -= 1
            return
        self.ignored_setpoints += 1
        self.get_logger().warning(
            f"setpoint {msg.data:g} degC ignored: commission owns this bench until it ends",
            throttle_duration_sec=IGNORED_WARNING_S)

    def _on_hold_heater_off(self, request, response):
        response.success, response.message = self._hold_asked(bool(request.data))
        self.get_logger().info(f"hold_heater_off {bool(request.data)}: {response.message}")
        self.publish_status()
        return response

    def _on_reset_trip(self, request, response):
        response.success = False
        response.message = ("nothing to reset: a trip stops commission (heater at 0 V); run "
                            "it again once the bench is cool")
        return response


class ConsoleWatch:
    """Commission's bench on ROS and the console beside it (see the module): :meth:`start`
    it, :meth:`attach` the bench, :meth:`close` it at the end, the heater at 0 V already."""

    def __init__(self, lockstep: bool, record: Path) -> None:
        self.record = record
        self.bench = None
        self.server = None
        self._phase = None
        self._held_early = False  # heater off asked before the bench was attached
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, name="commission-ros", daemon=True)
        try:
            domain = domain_id_of()
        except ValueError as exc:
            raise InputError(str(exc)) from None
        self.graph = InProcessGraph(domain_id=domain, isolated=False)
        try:
            self.node = self.graph.add(CommissionDriverNode, self._health, self._hold,
                                       lockstep, use_sim_time=False)
        except BaseException:
            self.graph.close()
            raise
        self.started = time.monotonic()
        self.lockstep = lockstep

    def start(self, port: int, runs_dir: Path, log=print) -> ConsoleWatch:
        """The console up (its lines said) and the node spinning; InputError saying why not
        (the port taken, another bench already seen in the namespace), nothing left running
        then."""
        try:
            try:
                _, self.server = add_console(self.graph, use_sim_time=self.lockstep,
                                             port=port, namespaces=[self.node.get_namespace()],
                                             runs_dir=str(runs_dir))
            except (OSError, ValueError) as exc:
                raise InputError(f"--console: {exc}") from None
            self._thread.start()
            log(announce(self.server))
            self.check_alone()
            self.node.publish_status()
        except BaseException:
            self.close(None, "")
            raise
        return self

    # ---- the bench's hooks ----------------------------------------------------------------
    def attach(self, bench) -> None:
        """Watch ``bench`` (a :class:`.session.Bench`): its samples, its status, its stop."""
        self.bench = bench
        bench.observer = self._on_sample
        if self._held_early:
            bench.request_stop(HELD_OFF)

    def _on_sample(self, t, u, y, setpoint) -> None:
        self.node.publish_sample(t, u, y, setpoint)
        phase = (self.bench.progress.phase, self.bench.activity)
        if phase != self._phase:  # a new phase or activity: the tile says so now
            self._phase = phase
            self.node.publish_status()

    def _health(self) -> Health:
        if self.bench is None:
            return Health(OK, "commission starting", {"command_publishers": "commission"})
        return self.bench.health()

    def _hold(self, on: bool) -> tuple[bool, str]:
        bench = self.bench
        if bench is not None and bench.closed:
            return True, "the heater is already at 0 V: commission's bench runs are over"
        stopping = self._held_early if bench is None else bench.stop_reason is not None
        if not on:
            if stopping:
                return False, "commission is stopping and cannot resume: run it again"
            return True, "the heater is not held off: commission goes on"
        if bench is None:
            self._held_early = True
            return True, "commission stops before its bench starts"
        bench.request_stop(HELD_OFF)
        return True, ("commission stops: heater to 0 V at the next sample, the record so far "
                      f"kept in {self.record}")

    # ---- another bench in the namespace ------------------------------------------------------
    def others(self) -> list[str]:
        """Who else speaks for this namespace: temperature publishers, a driver not ours."""
        node, ns = self.node, self.node.get_namespace()
        name = topics.TEMPERATURE.in_namespace(ns)
        ours = node.get_fully_qualified_name()
        found = [f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                 for i in node.get_publishers_info_by_topic(name)]
        if ours in found:
            found.remove(ours)
        if found:
            return [f"{', '.join(sorted(set(found)))} publishes {name}"]
        drivers = [n for n, space in node.get_node_names_and_namespaces()
                   if n == DRIVER_NODE and space == ns]
        return [f"another node {ours} runs"] if len(drivers) > 1 else []

    def discovery_left(self) -> float:
        """Wall seconds until the node has been up :data:`DISCOVERY_S` (0: it has)."""
        return max(0.0, self.started + DISCOVERY_S - time.monotonic())

    def check_alone(self) -> None:
        """InputError if another bench is seen in the namespace (named: discovery can tell
        a publisher before its node's name, for up to :data:`DISCOVERY_S` more)."""
        found = self.others()
        deadline = time.monotonic() + DISCOVERY_S
        while found and UNKNOWN_NODE in found[0] and time.monotonic() < deadline:
            time.sleep(0.05)
            found = self.others()
        if found:
            raise InputError(f"another bench is on ROS in {self.node.get_namespace()}: "
                             f"{found[0]}; its samples would be mixed with this one's in the "
                             "console (stop it, or give one of them its own ROS_DOMAIN_ID); "
                             "nothing was heated")

    # ---- life cycle -------------------------------------------------------------------------
    def _spin(self) -> None:
        executor, context = self.graph.executor, self.graph.context
        while not self._stop.is_set() and context.ok():
            executor.spin_once(timeout_sec=0.05)

    def close(self, heater: tuple[bool, str] | None, outcome: str) -> None:
        """The bench's last words (``heater``: Bench.close's answer, the heater already at 0 V
        or why not), then the node and the console down."""
        try:
            if heater is not None:
                ok, line = heater
                values = dict(self._health().values)
                values.update({"output_V": "0.0000", "activity": "stopped"})
                self.node.last_words(Health(OK if ok else ERROR,
                                            f"stopped: {line}; commission {outcome}" if ok
                                            else line, values))
        finally:
            self._stop.set()
            if self._thread.is_alive():
                self._thread.join(10.0)
            self.graph.close()
