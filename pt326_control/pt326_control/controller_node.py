"""The controller node: any registered controller law on ROS topics (``switching_pi``).

Subscribes ``temperature`` (sensor_msgs/Temperature), ``setpoint`` (std_msgs/Float64, degC)
and ``applied_command`` (std_msgs/Float64: what the driver really held); publishes, once per
temperature sample, ``actuator_command`` (std_msgs/Float64, DAQ volts) and ``active_region``
(std_msgs/UInt8: 1, 2, 3 = region I, II, III), and ``/diagnostics`` once a second.

The law is the registry's ``form`` (``controllers/__init__.py``); the loop policy (setpoint
limits, 0 V until a setpoint, staleness) is ``control_loop.py``; the parameters are the loop's
(with ``output_limits`` and ``sample_time``, which every law shares) and every registered law's
(``control_loop.node_parameters``), validated as a whole set; a law's declaration that differs
from the one the node uses is logged as a warning at start. This module only moves messages.
"""

from __future__ import annotations

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import Temperature
from std_msgs.msg import Float64, UInt8

from pt326_control.control_loop import (
    ControlLoop,
    LoopConfig,
    loop_parameters,
    node_parameters,
)
from pt326_control.controllers import controller_class, parameter_conflicts
from pt326_driver.ros import topics
from pt326_driver.ros.node_help import help_requested, print_usage
from pt326_driver.ros.node_parameters import NodeParameters
from pt326_driver.ros.node_tools import (
    health_array,
    publisher,
    run_node,
    status_name,
    subscription,
)

#: wall seconds between two looks for a temperature that stopped coming
WATCH_PERIOD = 0.1
#: diagnostics once a second: every this many looks
DIAGNOSTICS_EVERY = 10


def build(values: dict) -> tuple[LoopConfig, str, object]:
    """The whole parameter set -> (loop config, form, the law's config); raises with the
    reason."""
    form = values["form"]
    return (LoopConfig.from_parameters(values), form,
            controller_class(form).config_from_parameters(values))


class ControllerNode(Node):
    def __init__(self, node_name: str = "switching_pi", **node_kwargs) -> None:
        super().__init__(node_name, **node_kwargs)
        self.params = NodeParameters(self, node_parameters(), build,
                                     self._apply)
        loop_config, form, config = self.params.config
        self.form = form
        self.loop = ControlLoop(controller_class(form)(config), loop_config)
        subscription(self, topics.APPLIED_COMMAND, self._on_applied)
        self._cmd_pub = publisher(self, topics.ACTUATOR_COMMAND)
        self._region_pub = publisher(self, topics.ACTIVE_REGION)
        self._diag_pub = publisher(self, topics.DIAGNOSTICS)
        # setpoint before temperature: an executor that finds both waiting (rclpy's
        # SingleThreadedExecutor takes a node's subscriptions in creation order) applies the
        # new setpoint to the sample that came with it, as the EventsExecutor (in arrival
        # order) does; so a lock-step run is the same on both
        subscription(self, topics.SETPOINT, self._on_setpoint)
        subscription(self, topics.TEMPERATURE, self._on_temperature)
        # one timer: the staleness watch, and the diagnostics on every tenth of its ticks
        self._watch_ticks = 0
        self.create_timer(WATCH_PERIOD, self._watch_temperature,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        for line in parameter_conflicts(loop_parameters().names):
            self.get_logger().warn(line)
        self.get_logger().info(f"controller up: form {form}, waiting for a setpoint")

    @property
    def controller(self):
        return self.loop.controller

    def _apply(self, configs, changed: set[str]) -> None:
        loop_config, form, config = configs
        self.loop.config = loop_config
        if form != self.form:
            self.loop.replace_controller(controller_class(form)(config))
            self.form = form
            self.get_logger().info(f"controller form {form}")
        else:
            self.loop.controller.reconfigure(config)

    def _on_applied(self, msg: Float64) -> None:
        self.loop.offer_applied(msg.data)

    def _on_setpoint(self, msg: Float64) -> None:
        accepted, line = self.loop.offer_setpoint(msg.data)
        if line and accepted:
            self.get_logger().info(line)
        elif line:
            self.get_logger().warn(line, throttle_duration_sec=1.0)

    def _on_temperature(self, msg: Temperature) -> None:
        answer = self.loop.on_temperature(msg.temperature, self._now())
        if answer.warn:
            self.get_logger().warn(answer.warn, throttle_duration_sec=1.0)
        if answer.log:
            self.get_logger().info(answer.log)
        if answer.output is None:
            return
        self._cmd_pub.publish(Float64(data=answer.output))
        self._region_pub.publish(UInt8(data=answer.region + 1))

    def _now(self) -> float:
        """The node's clock: simulated time under use_sim_time, so a lock-step graph that the
        machine stalls (the clock stops with it) is not taken for a loop without samples."""
        return self.get_clock().now().nanoseconds * 1e-9

    def _watch_temperature(self) -> None:
        warning = self.loop.watch(self._now())
        if warning:
            self.get_logger().warn(warning)
        if self._watch_ticks % DIAGNOSTICS_EVERY == 0:
            self._publish_diagnostics()
        self._watch_ticks += 1

    def shutdown(self) -> None:
        """The last status, so a run shorter than a diagnostics period still has one."""
        if self.context.ok():
            self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        self._diag_pub.publish(health_array(self, status_name(self),
                                            self.loop.health(self.form)))


def main(args=None) -> int:
    if help_requested(args):
        return print_usage("pt326_control", "switching_pi", __doc__,
                           node_parameters())
    return run_node(ControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
