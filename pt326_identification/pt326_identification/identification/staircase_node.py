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

from pt326_driver.ros import topics
from pt326_driver.ros.node_help import help_requested, print_usage
from pt326_driver.ros.node_parameters import NodeParameters
from pt326_driver.ros.node_tools import publisher, run_node, subscription
from pt326_identification.identification.staircase import PAPER_LEVELS, PAPER_STEP_S, Staircase
from pt326_sim.facts import DAQ_OUTPUT_RANGE
from pt326_sim.parameter_schema import Param, Schema

ANSWERS = ("temperature", "voltage", "timer")
PARAMETERS = Schema((
    Param("levels", list(PAPER_LEVELS), "Input levels (DAQ V)", read_only=True,
          bounds=DAQ_OUTPUT_RANGE),
    Param("durations", [PAPER_STEP_S], "Seconds per level: one for all, or one per level",
          read_only=True, bounds=(0.0, None)),
    Param("down_steps", False, "Come back down the staircase at the end", read_only=True),
    Param("answer", "temperature", "Publish on each temperature sample, voltage sample or "
          "timer tick", read_only=True, choices=ANSWERS),
    Param("publish_period", 0.1, "Timer mode: seconds between commands", read_only=True,
          bounds=(1e-3, 60.0)),
    Param("final_level", 0.0, "Command after the end (V)", read_only=True,
          bounds=DAQ_OUTPUT_RANGE),
), "input staircase")


def build(values: dict) -> Staircase:
    return Staircase.from_levels(values["levels"], values["durations"], values["down_steps"])


class StaircaseInputNode(Node):
    def __init__(self, staircase: Staircase | None = None, **node_kwargs) -> None:
        super().__init__("input_staircase", **node_kwargs)
        self.params = NodeParameters(self, PARAMETERS, build)
        self.answer = self.params["answer"]
        self.final_level = self.params["final_level"]
        period = self.params["publish_period"]
        self.staircase = staircase or self.params.config
        self.finished = False
        self.published = 0
        self._start: float | None = None
        self._pub = publisher(self, topics.ACTUATOR_COMMAND)
        if self.answer == "temperature":
            subscription(self, topics.TEMPERATURE, self._on_temperature)
        elif self.answer == "voltage":
            subscription(self, topics.VOLTAGE, lambda _: self._publish(self._now()))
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
    if help_requested(args):
        return print_usage("pt326_identification", "input_staircase", __doc__, PARAMETERS)
    return run_node(StaircaseInputNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
