"""The `switching_pi` node: the paper's switching PI controller (eq. 3) on ROS topics.

Subscribes ``temperature`` (sensor_msgs/Temperature) and ``setpoint`` (std_msgs/Float64, degC).
Subscribes ``applied_command`` (std_msgs/Float64) too: the value the driver really held, which
is the "previous actuator value" regions are chosen by and which stops the integrator while
the driver holds the heater off. Publishes, once per temperature sample, ``actuator_command`` (std_msgs/Float64, DAQ volts)
and ``active_region`` (std_msgs/UInt8: 1, 2, 3 = region I, II, III); ``diagnostics`` once a
second (setpoint, error, P and I parts, region, refused inputs).

Until a setpoint arrives it answers every sample with 0 V. A non-finite temperature or
setpoint, or a setpoint outside ``setpoint_limits``, is refused with a log line and never
integrated; the previous setpoint stays. The law runs once per temperature sample, so with no
samples it does not integrate; after ``temperature_timeout`` it reports the loop stale. A new
node starts from 0 V with an empty integrator (nothing is stored across restarts). Every parameter of the law is a ROS parameter,
validated as a whole set: a set that would make the controller invalid is refused with the
reason and nothing changes. Accepted changes take effect at the next sample without a jump.
"""

from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import Temperature
from std_msgs.msg import Float64, UInt8

from pt326_driver.node_tools import (DIAGNOSTICS_QOS, DIAGNOSTICS_TOPIC, OK, SAMPLE_QOS, WARN,
                                     declare, diagnostic_array, run_node)

from .switching_pi import (FORMS, PAPER_FEEDFORWARD, RECOMMENDED_DERIVATIVE_TIME, ConfigError,
                           SwitchingPI, SwitchingPIConfig)

DEFAULT_SETPOINT_LIMITS = (25.0, 70.0)


def config_from_parameters(values: dict) -> SwitchingPIConfig:
    """ROS parameter values -> a validated controller config (raises ConfigError)."""
    limits = [float(v) for v in values["output_limits"]]
    if len(limits) != 2:
        raise ConfigError(f"output_limits must be [min, max], got {limits}")
    return SwitchingPIConfig(
        kp=tuple(values["kp"]), ki=tuple(values["ki"]),
        region_bounds=tuple(values["region_bounds"]),
        output_min=limits[0], output_max=limits[1],
        sample_time=float(values["sample_time"]), hysteresis=float(values["hysteresis"]),
        form=str(values["form"]),
        feedforward_temperatures=(tuple(values["feedforward_temperatures"])
                                  if values["use_feedforward"] else ()),
        feedforward_inputs=(tuple(values["feedforward_inputs"])
                            if values["use_feedforward"] else ()),
        derivative_time=float(values["derivative_time"]),
        derivative_filter=float(values["derivative_filter"]))


def check_setpoint_limits(limits) -> tuple[float, float]:
    vals = [float(v) for v in limits]
    if len(vals) != 2 or not all(math.isfinite(v) for v in vals) or vals[1] <= vals[0]:
        raise ConfigError(f"setpoint_limits must be two finite degC, low < high; got {vals}")
    return vals[0], vals[1]


CONTROLLER_PARAMETERS = ("kp", "ki", "region_bounds", "output_limits", "sample_time",
                         "hysteresis", "form", "use_feedforward", "feedforward_temperatures",
                         "feedforward_inputs", "derivative_time", "derivative_filter")


class SwitchingPINode(Node):
    def __init__(self, **node_kwargs) -> None:
        super().__init__("switching_pi", **node_kwargs)
        d = SwitchingPIConfig()
        declare(self, "kp", list(d.kp), "Proportional gain per region (V/degC), region I first")
        declare(self, "ki", list(d.ki), "Integral gain per region (V/(degC s))")
        declare(self, "region_bounds", list(d.region_bounds),
                "Actuator volts between regions (one fewer than gains), increasing")
        declare(self, "output_limits", [d.output_min, d.output_max],
                "Actuator limits [min, max] (V)")
        declare(self, "sample_time", d.sample_time,
                "Sample time of the Tustin discretisation (s): the driver's", read_only=True)
        declare(self, "hysteresis", d.hysteresis,
                "Band around each region bound the previous actuator value must cross (V)")
        declare(self, "form", d.form,
                f"PI implementation: {' or '.join(FORMS)} (paper = literal eq. 3 velocity form)")
        declare(self, "use_feedforward", True,
                "Preset the integrator from the steady-state map on setpoint changes")
        declare(self, "feedforward_temperatures", list(PAPER_FEEDFORWARD[0]),
                "Steady-state map: temperatures (degC), increasing")
        declare(self, "feedforward_inputs", list(PAPER_FEEDFORWARD[1]),
                "Steady-state map: the input that holds each temperature (V)")
        declare(self, "derivative_time", RECOMMENDED_DERIVATIVE_TIME,
                "Td (s): the P path sees y + Td dy/dt (0 = the paper's PI)")
        declare(self, "derivative_filter", d.derivative_filter,
                "Tf (s): first-order filter of dy/dt")
        setpoint_limits = declare(self, "setpoint_limits", list(DEFAULT_SETPOINT_LIMITS),
                                  "Setpoints outside [min, max] degC are refused")
        self.setpoint_limits = check_setpoint_limits(setpoint_limits)
        self.temperature_timeout = float(declare(
            self, "temperature_timeout", 1.0,
            "Seconds (wall) without a temperature sample before the loop is reported stale",
            range_=(0.01, 3600.0)))
        self.controller = SwitchingPI(config_from_parameters(
            {n: self.get_parameter(n).value for n in CONTROLLER_PARAMETERS}))
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.setpoint: float | None = None
        self.last_step = None
        self._last_temperature_at: float | None = None
        self.stale = False
        self._refused = 0
        self._last_refusal = ""
        self.applied: float | None = None  # what the driver really held (applied_command)
        self.refused_total = 0
        self.create_subscription(Float64, "applied_command", self._on_applied, SAMPLE_QOS)
        self._cmd_pub = self.create_publisher(Float64, "actuator_command", SAMPLE_QOS)
        self._region_pub = self.create_publisher(UInt8, "active_region", SAMPLE_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC,
                                              DIAGNOSTICS_QOS)
        self.create_subscription(Temperature, "temperature", self._on_temperature, SAMPLE_QOS)
        self.create_subscription(Float64, "setpoint", self._on_setpoint, SAMPLE_QOS)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0, self._publish_diagnostics, clock=steady)
        self.create_timer(0.1, self._watch_temperature, clock=steady)

    # ---- parameters -------------------------------------------------------------------
    def _on_set_parameters(self, params) -> SetParametersResult:
        """Validate the whole proposed set; apply it only if every part is good."""
        values = {n: self.get_parameter(n).value for n in CONTROLLER_PARAMETERS}
        changes = {p.name: p.value for p in params}
        values.update({k: v for k, v in changes.items() if k in values})
        try:
            config = config_from_parameters(values)
            limits = (check_setpoint_limits(changes["setpoint_limits"])
                      if "setpoint_limits" in changes else self.setpoint_limits)
            timeout = float(changes.get("temperature_timeout", self.temperature_timeout))
            if not (math.isfinite(timeout) and timeout > 0):
                raise ConfigError("temperature_timeout must be a positive number of seconds")
        except (ConfigError, TypeError, ValueError) as exc:
            self.get_logger().warn(f"parameter set refused: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        self.controller.reconfigure(config)
        self.setpoint_limits, self.temperature_timeout = limits, timeout
        return SetParametersResult(successful=True)

    # ---- inputs -----------------------------------------------------------------------
    def _on_applied(self, msg: Float64) -> None:
        if math.isfinite(msg.data):
            self.applied = msg.data

    def _refuse(self, what: str) -> None:
        self._refused += 1
        self.refused_total += 1
        self._last_refusal = what
        self.get_logger().warn(what, throttle_duration_sec=1.0)

    def _on_setpoint(self, msg: Float64) -> None:
        sp = msg.data
        lo, hi = self.setpoint_limits
        if not math.isfinite(sp):
            self._refuse(f"refused non-finite setpoint {sp!r}; keeping {self.setpoint}")
        elif not lo <= sp <= hi:
            self._refuse(f"refused setpoint {sp} degC outside {lo}..{hi} degC; "
                         f"keeping {self.setpoint}")
        else:
            if sp != self.setpoint:
                self.get_logger().info(f"setpoint {sp} degC")
            self.setpoint = sp

    def _on_temperature(self, msg: Temperature) -> None:
        t = msg.temperature
        if not math.isfinite(t):
            self._refuse(f"refused non-finite temperature {t!r}; not integrated")
            return
        self._last_temperature_at = time.monotonic()
        if self.stale:
            self.stale = False
            self.controller.forget_history()
            self.get_logger().info("temperature samples are back")
        if self.setpoint is None:
            u, region = 0.0, self.controller.region
        else:
            self.last_step = self.controller.update(self.setpoint, t, self.applied)
            u, region = self.last_step.output, self.last_step.region
        self._cmd_pub.publish(Float64(data=u))
        self._region_pub.publish(UInt8(data=region + 1))

    def _watch_temperature(self) -> None:
        """No sample for ``temperature_timeout``: the law is event-driven, so it is not
        integrating; say so (the driver's own watchdog turns the heater off)."""
        last = self._last_temperature_at
        if last is not None and not self.stale and (
                time.monotonic() - last > self.temperature_timeout):
            self.stale = True
            self.get_logger().warn(f"no temperature for {self.temperature_timeout} s: "
                                   "not integrating, not commanding")

    def _publish_diagnostics(self) -> None:
        s = self.last_step
        level = WARN if (self._refused or self.stale) else OK
        if self.stale:
            message = (f"no temperature for more than {self.temperature_timeout} s: "
                       "not integrating")
        elif self.setpoint is None:
            message = "waiting for a setpoint (answering 0 V)"
        elif self._refused:
            message = self._last_refusal
        else:
            message = f"controlling, region {self.controller.region + 1}"
        values = {"setpoint_degC": self.setpoint, "form": self.controller.config.form,
                  "region": self.controller.region + 1, "refused_inputs": self._refused}
        if s is not None:
            values.update(error_degC=f"{s.error:.3f}", output_V=f"{s.output:.4f}",
                          proportional_V=f"{s.proportional:.4f}", integral_V=f"{s.integral:.4f}",
                          saturated=s.unsaturated != s.output)
        self._diag_pub.publish(diagnostic_array(self, "pt326 switching_pi", level, message, values))
        self._refused = 0


def main(args=None) -> int:
    return run_node(SwitchingPINode, args)


if __name__ == "__main__":
    raise SystemExit(main())
