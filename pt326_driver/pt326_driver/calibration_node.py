"""The `calibration` node: measured signal (V) -> temperature (degC), eq. (1) of the paper.

Subscribes ``voltage`` (std_msgs/Float64); publishes ``temperature`` (sensor_msgs/Temperature,
stamped with the node's clock, so sim time under ``use_sim_time``) and ``diagnostics``.
A non-finite voltage is refused (logged, nothing published). A voltage outside
``signal_range`` is converted but flagged (WARN on diagnostics, a log line): the cubic is only
known over the range it was fitted on.
"""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import Temperature
from std_msgs.msg import Float64

from .calibration import (MEASURED_SIGNAL_RANGE, PAPER_COEFFICIENTS, Calibration,
                          CalibrationError)
from .node_tools import (DIAGNOSTICS_QOS, DIAGNOSTICS_TOPIC, OK, SAMPLE_QOS, WARN, declare,
                         diagnostic_array, run_node)


class CalibrationNode(Node):
    def __init__(self, **node_kwargs) -> None:
        super().__init__("calibration", **node_kwargs)
        coefficients = declare(self, "coefficients", list(PAPER_COEFFICIENTS),
                               "Polynomial T(V), highest power first (eq. 1: 0.072, -0.3033, "
                               "2.2459, 38.1792)")
        signal_range = declare(self, "signal_range", list(MEASURED_SIGNAL_RANGE),
                               "Measured-signal range the calibration holds for (V)")
        self.frame_id = declare(self, "frame_id", "pt326_sensor", "frame_id of the temperature")
        self.variance = float(declare(self, "variance", 0.0,
                                      "Temperature variance to report (degC^2); 0 = unknown"))
        self.calibration = Calibration(tuple(coefficients), tuple(signal_range))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._refused = 0
        self._out_of_range = 0
        self._published = 0
        self._last_problem = ""
        self._pub = self.create_publisher(Temperature, "temperature", SAMPLE_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC,
                                              DIAGNOSTICS_QOS)
        self.create_subscription(Float64, "voltage", self._on_voltage, SAMPLE_QOS)
        self.create_timer(1.0, self._publish_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _on_set_parameters(self, params) -> SetParametersResult:
        changes = {p.name: p.value for p in params}
        try:
            cal = Calibration(
                tuple(changes.get("coefficients", self.calibration.coefficients)),
                tuple(changes.get("signal_range", self.calibration.signal_range)))
            variance = float(changes.get("variance", self.variance))
            if not (math.isfinite(variance) and variance >= 0):
                raise CalibrationError("variance must be a finite number >= 0")
        except (CalibrationError, TypeError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.calibration, self.variance = cal, variance
        self.frame_id = changes.get("frame_id", self.frame_id)
        return SetParametersResult(successful=True)

    def _on_voltage(self, msg: Float64) -> None:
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
        out = Temperature(temperature=self.calibration.temperature(v), variance=self.variance)
        out.header.stamp = self.get_clock().now().to_msg()
        out.header.frame_id = self.frame_id
        self._pub.publish(out)
        self._published += 1

    def _publish_diagnostics(self) -> None:
        bad = self._refused or self._out_of_range
        level = WARN if bad else OK
        message = self._last_problem if bad else "converting"
        values = {"published": self._published, "refused_non_finite": self._refused,
                  "out_of_range": self._out_of_range,
                  "coefficients": list(self.calibration.coefficients)}
        self._diag_pub.publish(diagnostic_array(self, "pt326 calibration", level, message, values))
        self._refused = self._out_of_range = 0  # each report covers the last second


def main(args=None) -> int:
    return run_node(CalibrationNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
