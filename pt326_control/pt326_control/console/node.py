"""The `console` node: moves a bench's messages to the hub and the page's controls to ROS.

Subscribes, per bench (found by namespace: a ``<ns>/temperature`` topic of type
sensor_msgs/Temperature, or named with ``namespaces``): ``temperature``, ``setpoint``,
``actuator_command``, ``applied_command``, ``active_region``; and ``/diagnostics``,
``/parameter_events``. Publishes only ``<ns>/setpoint``. Calls the controller's parameter
services (``<ns>/switching_pi``: its own validation decides) and the driver's
``reset_trip`` (``<ns>/driver/reset_trip``, else ``<ns>/reset_trip``) and
``hold_heater_off`` (``<ns>/driver/hold_heater_off``); follows a profile for a bench by
publishing each step's setpoint when it is due on the node's ROS clock (``use_sim_time``).
Never publishes ``actuator_command``.

The benches' topics and ``/diagnostics`` are not executor events: the node's tick (every
50 ms) takes whatever each of them holds, in a batch (:mod:`.taken_topics`), then runs the
controls. Controls arrive from the web server's thread; they are queued and run at that tick
on this node's executor, so every ROS call happens on one thread.
"""

from __future__ import annotations

import os
import queue
import secrets
import time
from concurrent.futures import Future
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterEvent
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from std_msgs.msg import Float64
from std_srvs.srv import SetBool, Trigger

from pt326_control.console.bench_link import SHOWN_PARAMETERS, BenchLink, no_events
from pt326_control.console.console_parameters import (
    CONSOLE_SCHEMA,
    EVERY_BENCH,
    build_options,
)
from pt326_control.console.controls import settable
from pt326_control.console.fleet_checks import latest_commission
from pt326_control.console.health import Status, namespace_of
from pt326_control.console.hub import ConsoleHub
from pt326_control.console.instructor import ProfileRun
from pt326_control.console.parameter_calls import fetch_parameters, set_parameters
from pt326_control.console.recorder_control import start_recording, stop_recording
from pt326_control.console.runs import describe, latest_run
from pt326_control.console.taken_topics import TakenTopics
from pt326_driver.ros import topics
from pt326_driver.ros.node_parameters import NodeParameters
from pt326_driver.ros.node_tools import subscription

#: Up to this many benches, the console takes every topic of each (the bench view's plots
#: have their history); beyond, only the temperature of those no bench view shows.
FULL_WATCH_BENCHES = 4
#: Wall seconds between two ticks: the benches' messages taken, the queue of controls from the
#: web server run. A sample waits at most this long for the console to see it.
CONTROL_POLL_S = 0.05
#: The console's own queue for ``/diagnostics`` between two ticks: every node of a lab of
#: thirty benches says how it is once a second (120 arrays a second); this holds 4 s of them.
DIAGNOSTICS_DEPTH = 500
#: Wall seconds a control waits for its service when its clients were only just made (they are
#: made on first use: :class:`.BenchLink`), before it is answered "no service".
NEW_CLIENT_WAIT_S = 3.0
#: A namespace with a node of this name is a bench.
DRIVER_NODE = "driver"


def unique_node_name() -> str:
    """``console_<pid>_<4 hex digits>``: two consoles on one graph (two hosts booted from one
    image may share a pid) never share a name. ``-r __node:=NAME`` still renames it."""
    return f"console_{os.getpid()}_{secrets.token_hex(2)}"


def option_overrides(options: dict) -> list[Parameter]:
    """Options given in code or on the command line (``--port``), as parameter overrides:
    they win over ``-p`` and params files. None means not given."""
    out = []
    for name, value in options.items():
        if value is None:
            continue
        if name == "namespaces":
            value = [str(n) for n in value] or [EVERY_BENCH]
        elif name == "runs_dir":
            value = str(value)
        out.append(Parameter(name, value=value))
    return out


class ConsoleNode(Node):
    """``options``: host, port, namespaces, runs_dir (see :mod:`.console_parameters`); each
    one given overrides the node's parameter of that name."""

    def __init__(self, hub: ConsoleHub, options: dict | None = None,
                 node_name: str | None = None, discovery_period: float = 2.0,
                 **node_kwargs) -> None:
        overrides = list(node_kwargs.pop("parameter_overrides", None) or [])
        overrides += option_overrides(options or {})
        super().__init__(node_name or unique_node_name(), parameter_overrides=overrides,
                         **node_kwargs)
        self.params = NodeParameters(self, CONSOLE_SCHEMA, build_options)
        self.options = self.params.config
        self.hub, self.runs_dir = hub, Path(self.options["runs_dir"])
        hub.controls = self
        self.links: dict[str, BenchLink] = {}
        self.fixed = list(self.options["namespaces"] or [])
        self.before_shutdown: list = []  # e.g. stop the thread that spins this node
        self.shutdown_hooks: list = []
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._waiting: list[tuple] = []  # controls whose new clients are still matching
        self.taken = TakenTopics(self)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        # the tick is a timer, not a guard condition, so the console runs on the
        # EventsExecutor too (it has no guard conditions)
        self.create_timer(CONTROL_POLL_S, self._tick, clock=steady)
        self.taken.add(topics.DIAGNOSTICS, topics.DIAGNOSTICS.name, self._on_diagnostics,
                       DIAGNOSTICS_DEPTH)
        subscription(self, topics.PARAMETER_EVENTS, self._on_parameter_event,
                     event_callbacks=no_events())
        self.create_timer(discovery_period, self._discover, clock=steady)
        self._discover()

    @staticmethod
    def _normalise(namespace: str) -> str:
        return "/" + namespace.strip("/") if namespace.strip("/") else "/"

    # ---- benches ------------------------------------------------------------------------
    def _discover(self) -> None:
        found = set(self.fixed)
        if not self.fixed:
            for name, types in self.get_topic_names_and_types():
                if (name.endswith(f"/{topics.TEMPERATURE.name}")
                        and topics.TEMPERATURE.type in types):
                    found.add(self._normalise(name[: -len(f"/{topics.TEMPERATURE.name}")]))
            for name, namespace in self.get_node_names_and_namespaces():
                if name == DRIVER_NODE:  # a bench whose calibration is not up (yet)
                    found.add(self._normalise(namespace))
        for ns in sorted(found - set(self.links)):
            self.links[ns] = BenchLink(self, self.hub, ns)
            self.get_logger().info(f"bench {ns}: watching")
        self._choose_topics()
        last = describe(latest_run(self.runs_dir), self.runs_dir)
        lab = self.options["lab_dir"]
        for ns, link in self.links.items():
            if lab:
                found = latest_commission(Path(lab), ns)
                self.hub.update(ns, lambda s, f=found: setattr(s, "commission", f))
            # the controller's parameters only for the benches a bench view may show (every
            # topic taken): a tile needs none, so a large lab costs no parameter clients
            if link.full and not link.parameters_known and link.parameters.services_are_ready():
                link.parameters_known = True
                fetch_parameters(link)
            self.hub.update(ns, lambda s: _keep_last_run(s, last))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        now = time.time()
        for st in msg.status:
            ns = namespace_of(st.hardware_id)
            if ns not in self.links:
                continue
            status = Status(st.hardware_id, st.name, int.from_bytes(st.level, "little")
                            if isinstance(st.level, bytes) else int(st.level), st.message,
                            {kv.key: kv.value for kv in st.values}, now)
            self.hub.update(ns, lambda s, status=status: s.on_status(status))

    def _on_parameter_event(self, event: ParameterEvent) -> None:
        ns = namespace_of(event.node)
        link = self.links.get(ns)
        if link is None or event.node != link.controller_name:
            return
        watched = {*SHOWN_PARAMETERS, *settable().names}
        changed = {p.name: parameter_value_to_python(p.value)
                   for p in [*event.new_parameters, *event.changed_parameters]
                   if p.name in watched}
        if "form" in changed and link.parameters_known:
            fetch_parameters(link)  # another law: its own parameters
        if changed:
            self.hub.update(ns, lambda s: s.on_controller_parameters(
                {**s.controller, **changed},
                link.form_choices or s.controller.get("form_choices", [])), wake=True)

    # ---- controls (from the server's thread) ---------------------------------------------
    def submit(self, kind: str, bench: str, value) -> Future:
        future: Future = Future()
        self._queue.put((kind, bench, value, future))
        return future

    def _choose_topics(self) -> None:
        """Every topic of every bench in a small lab; in a larger one, every topic only of
        the benches a bench view shows (or that record), the temperature of the others."""
        self._viewed_version = self.hub.viewed_version
        viewed = self.hub.viewed()
        small = len(self.links) <= FULL_WATCH_BENCHES
        for ns, link in self.links.items():
            link.set_full(small or ns in viewed or link.recorder is not None)

    def _tick(self) -> None:
        self.taken.take()
        self._run_queued()

    def _run_queued(self) -> None:
        if self.hub.viewed_version != getattr(self, "_viewed_version", 0):
            self._choose_topics()  # a bench view opened or closed: at once, not at discovery
        self._follow_profiles()
        waiting, self._waiting = self._waiting, []
        for item in waiting:
            self._run_control(*item)
        while True:
            try:
                kind, bench, value, future = self._queue.get_nowait()
            except queue.Empty:
                return
            self._run_control(kind, bench, value, future)

    def _run_control(self, kind: str, bench: str, value, future: Future) -> None:
        link = self.links.get(bench)
        try:
            if link is None:
                future.set_result((False, f"unknown bench {bench}"))
            elif not link.ready_for(kind) and link.new_clients(kind, NEW_CLIENT_WAIT_S):
                self._waiting.append((kind, bench, value, future))  # at the next look
            else:
                getattr(self, f"_do_{kind}")(link, value, future)
        except Exception as exc:
            if not future.done():
                future.set_result((False, f"{kind} failed: {exc}"))

    def _profile_clock(self) -> float:
        """The time a profile the console runs follows: the node's ROS clock (sim time under
        ``use_sim_time``: a lock-step run's profile keeps pace with its samples, however fast
        they come; wall time on a real bench). Its steps are looked at every tick."""
        return self.get_clock().now().nanoseconds * 1e-9

    def _follow_profiles(self) -> None:
        now = self._profile_clock()
        for link in self.links.values():
            run = link.profile
            if run is None:
                continue
            value = run.due(now)
            if value is not None:
                self._publish_setpoint(link, value)
            done = run.done(now)
            if done:
                link.profile = None
            self.hub.update(link.namespace, lambda s, r=run, d=done: setattr(
                s, "profile", None if d else r.describe(now)))

    def _publish_setpoint(self, link: BenchLink, value: float) -> None:
        link.setpoint_pub.publish(Float64(data=value))
        link.hub.update(link.namespace, lambda s: s.setpoint_check.sent(value, time.time()))

    def _do_profile(self, link: BenchLink, profile, future: Future) -> None:
        link.profile = ProfileRun(profile, self._profile_clock())
        self._follow_profiles()  # the first step now
        future.set_result((True, f"following a profile of {len(profile.times)} steps over "
                                 f"{profile.end:g} s on {link.namespace}"))

    def _do_heater_off(self, link: BenchLink, request: dict, future: Future) -> None:
        hold, by = request["hold"], request["by"]
        client = link.hold_client
        if not client.service_is_ready():
            future.set_result((False, "no hold_heater_off service: is the driver running?"))
            return
        if hold:
            link.profile = None  # a held bench follows no profile

        def done(f):
            r = f.result()
            def record(s):
                s.set_result("heater_off", r.success, r.message, time.time())
                if r.success:
                    s.held_by = by if hold else None

            link.hub.update(link.namespace, record, wake=True)
            future.set_result((bool(r.success), r.message))

        client.call_async(SetBool.Request(data=hold)).add_done_callback(done)

    def _do_setpoint(self, link: BenchLink, value: float, future: Future) -> None:
        link.profile = None  # a setpoint of its own ends the bench's profile
        link.setpoint_pub.publish(Float64(data=value))
        link.hub.update(link.namespace, lambda s: s.setpoint_check.sent(value, time.time()))
        future.set_result((True, f"published {value:g} °C on {link.namespace.rstrip('/')}"
                                 "/setpoint; the controller's verdict follows"))

    def _do_parameters(self, link: BenchLink, values: dict, future: Future) -> None:
        set_parameters(link, values, future)

    def _do_reset_trip(self, link: BenchLink, _value, future: Future) -> None:
        client = link.reset_client()
        if client is None:
            future.set_result((False, "no reset_trip service: is the driver running?"))
            return

        def done(f):
            r = f.result()
            link.hub.update(link.namespace, lambda s: s.set_result(
                "reset_trip", r.success, r.message, time.time()), wake=True)
            future.set_result((bool(r.success), r.message))

        client.call_async(Trigger.Request()).add_done_callback(done)

    def _do_record(self, link: BenchLink, on: bool, future: Future) -> None:
        ok, message = (start_recording(self, link, self.runs_dir) if on
                       else stop_recording(self, link, self.runs_dir))
        link.hub.update(link.namespace, lambda s: s.set_result("record", ok, message,
                                                               time.time()))
        future.set_result((ok, message))

    # ---- end ----------------------------------------------------------------------------
    def shutdown(self) -> None:
        """Close any recording (its bag complete), then stop the web server."""
        for hook in self.before_shutdown:
            hook()
        for link in self.links.values():
            if link.recorder is not None:
                stop_recording(self, link, self.runs_dir, analyse=False)
        for hook in self.shutdown_hooks:
            hook()
        self.hub.controls = None

    def destroy_node(self) -> None:
        self.taken.destroy()
        super().destroy_node()


def _keep_last_run(state, last: dict | None) -> None:
    if last is not None and (state.last_run is None or
                             state.last_run.get("files") != last.get("files") or
                             state.last_run.get("name") != last.get("name")):
        state.last_run = last
