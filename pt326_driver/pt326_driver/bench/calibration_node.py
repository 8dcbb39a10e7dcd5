"""The `calibration` node: measured signal (V) -> temperature (degC), eq. (1) of the paper.

Subscribes ``voltage`` (std_msgs/Float64); publishes ``temperature`` (sensor_msgs/Temperature,
stamped with the node's clock, so sim time under ``use_sim_time``) and ``diagnostics``.
A non-finite voltage is refused (logged, nothing published). A voltage outside
``signal_range`` is converted but flagged (WARN on diagnostics, a log line): the cubic is only
known over the range it was fitted on. While no voltage arrives (none yet, or none for
``voltage_timeout`` seconds) the status is WARN, never OK (``staleness.py``).
Coefficients that are not a calibration (``calibration.py``: increasing over the whole signal
range, into a plausible band) are refused with the test that failed; an accepted change is
logged at WARN with the old and new curves' temperatures at a few voltages (the driver's
cross-check still compares every published temperature with its own conversion).
"""

from __future__ import annotations

import math
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import Temperature
from std_msgs.msg import Float64

from pt326_driver.bench.calibration import Calibration, change_report
from pt326_driver.ros import topics
from pt326_driver.ros.node_help import help_requested, print_usage
from pt326_driver.ros.node_parameters import NodeParameters
from pt326_driver.ros.node_tools import (
    OK,
    WARN,
    diagnostic_array,
    publisher,
    run_node,
    status_name,
    subscription,
)
from pt326_driver.ros.staleness import InputWatch
from pt326_sim.facts import EQ1_COEFFICIENTS, MEASURED_SIGNAL_RANGE
from pt326_sim.parameter_schema import Param, Schema

PARAMETERS = Schema((
    Param("coefficients", list(EQ1_COEFFICIENTS), "Polynomial T(V), highest power first "
          f"(eq. 1: {', '.join(f'{c:g}' for c in EQ1_COEFFICIENTS)}); must increase over "
          "signal_range"),
    Param("signal_range", list(MEASURED_SIGNAL_RANGE), "Measured-signal range the "
          "calibration holds for (V); values outside are converted but flagged", size=2),
    Param("frame_id", "pt326_sensor", "frame_id of the temperature"),
    Param("variance", 0.0, "Temperature variance to report (degC^2); 0 = unknown",
          bounds=(0.0, None)),
    Param("voltage_timeout", 1.0, "Seconds (wall) without a voltage sample before the status "
          "says the input is missing", bounds=(0.01, 3600.0)),
), "calibration")


def build(values: dict) -> Calibration:
    return Calibration(tuple(values["coefficients"]), tuple(values["signal_range"]))


class CalibrationNode(Node):
    def __init__(self, **node_kwargs) -> None:
        super().__init__("calibration", **node_kwargs)
        self.params = NodeParameters(self, PARAMETERS, build, self._apply)
        self._shown = self.params.config  # the calibration the last log line announced
        self._refused = 0
        self._out_of_range = 0
        self._published = 0
        self._last_problem = ""
        self._input = InputWatch(topics.VOLTAGE.name, self.params["voltage_timeout"],
                                 time.monotonic())
        self._pub = publisher(self, topics.TEMPERATURE)
        self._diag_pub = publisher(self, topics.DIAGNOSTICS)
        subscription(self, topics.VOLTAGE, self._on_voltage)
        self.create_timer(1.0, self._publish_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info("calibration up: T(V) = polynomial "
                               f"{list(self.calibration.coefficients)}")

    @property
    def calibration(self) -> Calibration:
        return self.params.config

    def _apply(self, calibration: Calibration, _changed: set[str]) -> None:
        if calibration.coefficients != self._shown.coefficients:
            self.get_logger().warn(change_report(self._shown, calibration))
        self._shown = calibration

    def _on_voltage(self, msg: Float64) -> None:
        self._input.seen(time.monotonic())
        v = msg.data
        if not math.isfinite(v):
            self._refused += 1
            self._last_problem = f"refused non-finite measured signal {v!r}"
            self.get_logger().warn(self._last_problem, throttle_duration_sec=1.0)
            return
        if not self.calibration.in_range(v):
            self._out_of_range += 1
            lo, hi = self.calibration.signal_range
            self._last_problem = f"measured signal {v:.3f} V outside the calibrated {lo}..{hi} V"
            self.get_logger().warn(self._last_problem, throttle_duration_sec=1.0)
        out = Temperature(temperature=self.calibration.temperature(v),
                          variance=self.params["variance"])
        out.header.stamp = self.get_clock().now().to_msg()
        out.header.frame_id = self.params["frame_id"]
        self._pub.publish(out)
        self._published += 1

    def shutdown(self) -> None:
        """The last status, so a run shorter than a diagnostics period still has one."""
        if self.context.ok():
            self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        bad = self._refused or self._out_of_range
        self._input.timeout = self.params["voltage_timeout"]
        missing = self._input.problem(time.monotonic())
        level = WARN if bad or missing else OK
        message = missing or (self._last_problem if bad else "converting")
        values = {"published": self._published, "refused_non_finite": self._refused,
                  "out_of_range": self._out_of_range,
                  "coefficients": list(self.calibration.coefficients)}
        self._diag_pub.publish(diagnostic_array(self, status_name(self), level, message, values))
        self._refused = self._out_of_range = 0  # each report covers the last second


def main(args=None) -> int:
    if help_requested(args):
        return print_usage("pt326_driver", "calibration", __doc__, PARAMETERS)
    return run_node(CalibrationNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
