"""The `input_staircase` node: the identification input, with the controller out of the loop.

Publishes ``actuator_command`` (std_msgs/Float64, DAQ volts): the staircase level in force
(parameters ``levels``, ``durations`` (one for all or one per level), ``down_steps``).

``answer`` says when it publishes:

* ``temperature`` (default): once per ``temperature`` sample (sensor_msgs/Temperature), timed
  by the sample's stamp. This answers every sample as a controller would, so a lock-step
  driver advances, and a real-time driver gets a fresh command each sample.
* ``voltage``: once per ``voltage`` sample (std_msgs/Float64), timed by the node's clock.
* ``timer``: every ``publish_period`` seconds of the node's clock (no feedback needed).

Time runs from the first sample (or first tick). After the staircase ends it publishes
``final_level`` (default 0 V, heater off) and logs that it has finished.
"""

from __future__ import annotations

from rclpy.node import Node
from sensor_msgs.msg import Temperature
from std_msgs.msg import Float64

from pt326_driver.node_tools import SAMPLE_QOS, declare, run_node

from .staircase import PAPER_LEVELS, PAPER_STEP_S, Staircase

ANSWERS = ("temperature", "voltage", "timer")


class StaircaseInputNode(Node):
    def __init__(self, staircase: Staircase | None = None, **node_kwargs) -> None:
        super().__init__("input_staircase", **node_kwargs)
        levels = declare(self, "levels", list(PAPER_LEVELS), "Input levels (DAQ V)",
                         read_only=True)
        durations = declare(self, "durations", [PAPER_STEP_S],
                            "Seconds per level: one for all, or one per level", read_only=True)
        down = declare(self, "down_steps", False, "Come back down the staircase at the end",
                       read_only=True)
        self.answer = declare(self, "answer", "temperature",
                              f"Publish on each: {', '.join(ANSWERS)}", read_only=True)
        period = declare(self, "publish_period", 0.1, "Timer mode: seconds between commands",
                         read_only=True, range_=(1e-3, 60.0))
        self.final_level = float(declare(self, "final_level", 0.0,
                                         "Command after the end (V)", read_only=True))
        if self.answer not in ANSWERS:
            raise ValueError(f"answer must be one of {', '.join(ANSWERS)}, got {self.answer!r}")
        self.staircase = staircase or Staircase.from_levels(levels, durations, bool(down))
        self.finished = False
        self.published = 0
        self._start: float | None = None
        self._pub = self.create_publisher(Float64, "actuator_command", SAMPLE_QOS)
        if self.answer == "temperature":
            self.create_subscription(Temperature, "temperature", self._on_temperature,
                                     SAMPLE_QOS)
        elif self.answer == "voltage":
            self.create_subscription(Float64, "voltage", lambda _: self._publish(self._now()),
                                     SAMPLE_QOS)
        else:
            self.create_timer(float(period), lambda: self._publish(self._now()))

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_temperature(self, msg: Temperature) -> None:
        self._publish(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)

    def elapsed(self, now: float) -> float:
        if self._start is None:
            self._start = now
        return now - self._start

    def command_at(self, now: float) -> float:
        t = self.elapsed(now)
        if t >= self.staircase.end - 1e-9:
            if not self.finished:
                self.finished = True
                self.get_logger().info(f"staircase finished; commanding {self.final_level} V")
            return self.final_level
        return self.staircase.level_at(t)

    def _publish(self, now: float) -> None:
        self._pub.publish(Float64(data=self.command_at(now)))
        self.published += 1


def main(args=None) -> int:
    return run_node(StaircaseInputNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
