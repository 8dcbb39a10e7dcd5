"""The `driver` node: the bench's analog output and input, once per sample, on ROS topics.

Subscribes ``actuator_command`` (std_msgs/Float64, DAQ output volts) and ``temperature``
(sensor_msgs/Temperature: cross-checked against the driver's own conversion); publishes ``voltage``
(std_msgs/Float64, measured signal V), ``applied_command`` (std_msgs/Float64, the volts really
held over the sample that passed), ``/diagnostics`` and, in lock-step, ``/clock``; serves
its own ``~/reset_trip`` (std_srvs/Trigger; ``/bench2/driver/reset_trip`` in ``/bench2``) and
``~/hold_heater_off`` (std_srvs/SetBool: true holds 0 V until released, false releases; the
status says "holding 0 V: held by ..." meanwhile).
Parameters: ``driver_parameters.py`` and the backend's.

The sequencing, the interlock and the fault/reopen state machine are the pure
:class:`~.bench_loop.BenchLoop`; this node hands it commands and timer ticks and publishes
what it returns.
"""

from __future__ import annotations

import socket
import sys
import time

from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Temperature
from std_msgs.msg import Float64
from std_srvs.srv import SetBool, Trigger

from pt326_driver.bench.backends.base import Backend
from pt326_driver.bench.bench_loop import BenchLoop, Tick
from pt326_driver.bench.calibration import change_report
from pt326_driver.bench.command_arbiter import (
    UNNAMED_PUBLISHER,
    CommandArbiter,
    node_fqn,
    qualified,
)
from pt326_driver.bench.driver_parameters import (
    BACKENDS,
    PARAMETERS,
    backend_module,
    backend_parameters,
    backend_values,
    driver_settings,
)
from pt326_driver.bench.interlocks import HEATER_OFF, HeaterInterlock
from pt326_driver.ros import topics
from pt326_driver.ros.node_help import help_requested, print_usage
from pt326_driver.ros.node_parameters import NodeParameters, declare_schema
from pt326_driver.ros.node_tools import (
    health_array,
    publisher,
    run_node,
    status_name,
    subscription,
)
from pt326_sim.parameter_schema import Schema, params_in

#: wall seconds between two looks at the graph for the publishers of actuator_command and
#: voltage when nothing changed (a backstop: a new publisher on actuator_command is seen when
#: DDS matches it with the driver's subscription, the matched event, before its first message)
COMMANDERS_POLL_PERIOD = 1.0


class DriverNode(Node):
    shutdown_first = True  # an in-process graph stops the heater before anything else

    def __init__(self, backend: Backend | None = None, **node_kwargs) -> None:
        super().__init__("driver", **node_kwargs)
        name = declare_schema(self, params_in(PARAMETERS, ["backend"]))["backend"]
        own = params_in(PARAMETERS, [n for n in PARAMETERS.names if n != "backend"])
        extra = backend_parameters(name) if backend is None else Schema(())
        self.params = NodeParameters(self, own + extra, driver_settings, self._apply)
        values = self.params.values
        if backend is None:
            backend = backend_module(name).backend_from_parameters(
                backend_values(name, values), log=self.get_logger().info)
        self.loop = BenchLoop(backend, HeaterInterlock(*self.params.config),
                              values["sample_time"], values["lockstep"],
                              values["lockstep_timeout"],
                              CommandArbiter(self._source(values["command_source"])))
        self._autostart = values["autostart"]
        self._voltage_pub = publisher(self, topics.VOLTAGE)
        self._applied_pub = publisher(self, topics.APPLIED_COMMAND)
        self._diag_pub = publisher(self, topics.DIAGNOSTICS)
        self._clock_pub = (publisher(self, topics.CLOCK)
                           if self.loop.lockstep else None)
        sub = subscription(
            self, topics.ACTUATOR_COMMAND, self._on_command,
            event_callbacks=SubscriptionEventCallbacks(matched=self._on_commanders_matched))
        self._command_topic, self._voltage_topic = (sub.topic_name,
                                                    self._voltage_pub.topic_name)
        subscription(self, topics.TEMPERATURE, self._on_temperature)
        self._commanders_seen = -1  # publishers of actuator_command at the last poll
        self._commanders_matched = 0  # ... matched with our subscription, as DDS says
        self.create_service(Trigger, "~/reset_trip", self._on_reset_trip)
        self.create_service(SetBool, "~/hold_heater_off", self._on_hold_heater_off)
        self.loop.open()  # writes 0 V; no device: BackendError with what to do
        self._start_timers()
        mode = "lock-step" if self.loop.lockstep else "real time"
        self.get_logger().info(f"driver up: backend {name}, Ts {self.loop.sample_time} s, "
                               f"{mode}")

    def _start_timers(self) -> None:
        """Two timers, on one steady clock of the node's own: the loop's (the sampling tick in
        real time, the lock-step watch) and a 1 Hz housekeeping one (diagnostics, reopen, the
        backstop poll of the publishers)."""
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if self.loop.lockstep:
            self.create_timer(min(0.05, self.loop.lockstep_timeout), self._lockstep_watch,
                              clock=steady)
        else:
            self.create_timer(self.loop.sample_time, self._on_timer, clock=steady)
            self.loop.start(time.monotonic())
        self.create_timer(1.0, self._housekeeping, clock=steady)

    # ---- what the loop uses, for in-process graphs and tests ------------------------------
    @property
    def samples(self) -> int:
        return self.loop.samples

    @property
    def sim_time(self) -> float:
        return self.loop.sim_time

    @property
    def interlock(self) -> HeaterInterlock:
        return self.loop.interlock

    @property
    def backend(self) -> Backend:
        return self.loop.backend

    @property
    def handshake(self):
        return self.loop.handshake

    def start(self) -> None:
        """Publish the first sample (lock-step) and begin."""
        self._publish(self.loop.start(time.monotonic()))

    def pause(self) -> None:
        self.loop.pause()

    # ---- messages in and out ------------------------------------------------------------
    def _apply(self, settings, changed: set[str]) -> None:
        config, calibration = settings
        old = self.loop.interlock.calibration
        if calibration.coefficients != old.coefficients:
            self.get_logger().warn(f"trip and cross-check {change_report(old, calibration)}")
        self.loop.interlock.configure(config, calibration)
        if "lockstep_timeout" in changed:
            self.loop.lockstep_timeout = self.params["lockstep_timeout"]
        if "command_source" in changed:
            self._publish(self.loop.set_command_source(
                self._source(self.params["command_source"])))

    # ---- one commander: the graph polled, the decision the loop's ------------------------
    def _source(self, name: str) -> str:
        return qualified(name, self.get_namespace())

    def _publisher_names(self, topic: str) -> list[str]:
        return [node_fqn(i.node_namespace, i.node_name)
                for i in self.get_publishers_info_by_topic(topic)]

    def _on_commanders_matched(self, info) -> None:
        """DDS matched a publisher of actuator_command with us, or one went away."""
        self._commanders_matched = info.current_count
        self._poll_commanders()

    def _poll_commanders(self) -> None:
        """Who publishes actuator_command (and voltage), from the ROS graph: on every matched
        event, every COMMANDERS_POLL_PERIOD, and at each sample while the graph still shows
        another number of publishers than DDS has matched (it can lag the matching)."""
        commanders = self._publisher_names(self._command_topic)
        self._commanders_seen = len(commanders)
        # matched by DDS but not in the graph yet: a publisher all the same, name unknown
        commanders += [UNNAMED_PUBLISHER] * max(0, self._commanders_matched - len(commanders))
        self._publish(self.loop.commanders(commanders, self._publisher_names(self._voltage_topic),
                                           self.get_fully_qualified_name()))

    def _check_commanders(self) -> None:
        """Once per sample, without a graph query unless DDS and the graph disagree, or the
        graph does not name a publisher's node yet."""
        if (self._commanders_matched != self._commanders_seen
                or self.loop.arbiter.naming_pending):
            self._poll_commanders()

    def _publish(self, tick: Tick) -> None:
        if tick.applied is not None:
            self._applied_pub.publish(Float64(data=tick.applied))
        if tick.clock is not None and self._clock_pub is not None:
            clock = ClockMsg()
            clock.clock.sec, clock.clock.nanosec = divmod(round(tick.clock * 1e9),
                                                          1_000_000_000)
            self._clock_pub.publish(clock)
        if tick.voltage is not None:
            self._voltage_pub.publish(Float64(data=tick.voltage))
            self._check_commanders()
        logger = self.get_logger()
        for level, text in tick.logs:
            if level == "error":
                logger.error(text)
            elif level == "warn":
                logger.warn(text, throttle_duration_sec=1.0)
            else:
                logger.info(text)

    def _on_command(self, msg: Float64) -> None:
        self._publish(self.loop.command(msg.data, time.monotonic()))

    def _on_temperature(self, msg: Temperature) -> None:
        self._publish(self.loop.temperature(msg.temperature))

    def _on_timer(self) -> None:
        self._publish(self.loop.step(time.monotonic()))

    def _lockstep_watch(self) -> None:
        now = time.monotonic()
        if not self.loop.started:
            if (self._autostart and self.count_subscribers(topics.VOLTAGE.name) > 0
                    and self.count_publishers(topics.ACTUATOR_COMMAND.name) > 0):
                self.start()
            return
        self._publish(self.loop.watch(now))

    def _housekeeping(self) -> None:
        self._publish(self.loop.reopen_if_faulted())
        self._poll_commanders()
        self._publish_diagnostics()

    def _on_reset_trip(self, request, response):
        response.success, response.message = self.loop.reset_trip()
        self.get_logger().info(f"reset_trip: {response.message}")
        return response

    def _on_hold_heater_off(self, request, response):
        (response.success, response.message), tick = self.loop.hold_heater_off(
            bool(request.data), "a ~/hold_heater_off call")
        self._publish(tick)
        self._publish_diagnostics()  # the fleet sees the hold now, not at the next second
        return response

    def _publish_diagnostics(self) -> None:
        health = self.loop.health()
        health.values["host"] = socket.gethostname()  # where it runs: the console's fleet view
        self._diag_pub.publish(health_array(self, status_name(self), health))

    def shutdown(self) -> None:
        """Heater to 0 V, confirmed, and the bench released (Ctrl-C / SIGTERM / exit): the
        loop's :meth:`~.bench_loop.BenchLoop.shutdown`, said in one line. Under ``run_node`` this
        runs while ROS is still up, so the line goes to the node's logger, 0 V to
        ``applied_command`` and a last status (stopped) to ``/diagnostics``; when ROS is
        already down it is printed to stderr. Safe to call twice (the loop does nothing once
        0 V is confirmed; the line is said once)."""
        already = self.loop.heater_off_confirmed
        ok, line = self.loop.shutdown()
        if already:
            return
        if self.context.ok():
            if ok:
                self._applied_pub.publish(Float64(data=HEATER_OFF))
                self.get_logger().info(line)
            else:  # (rclpy keys a log call by its line: one severity per line)
                self.get_logger().error(line)
            self._publish_diagnostics()  # the last status: stopped, 0 V confirmed or not
        else:  # ROS is already down: its logger cannot publish any more
            print(f"[driver] {line}", file=sys.stderr, flush=True)


def help_schema() -> Schema:
    """The driver's parameters and every backend's (those that can be imported)."""
    schema = PARAMETERS
    for name in BACKENDS:
        try:
            schema = schema + backend_parameters(name)
        except (ValueError, AttributeError):  # a backend that is not available here
            pass
    return schema


def main(args=None) -> int:
    if help_requested(args):
        return print_usage("pt326_driver", "driver", __doc__, help_schema())
    return run_node(DriverNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
