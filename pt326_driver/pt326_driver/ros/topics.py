"""The graph's topics, each once: its name, its message type and its QoS. Plain Python; no ROS.

Names are relative (``-r __ns:=/bench2`` moves a whole bench) except the ROS-wide
``/diagnostics``, ``/clock`` and ``/parameter_events``. Nodes make their publishers and
subscriptions from these (``node_tools.publisher`` / ``node_tools.subscription`` turn a
:class:`Qos` into an rclpy ``QoSProfile``); the recorder, the step test, the console and the
bag readers take their names from here too. The topic table of ``docs/graph.md`` is written
from :data:`TOPICS` (``graph_topic_table``; ``test_topics.py`` keeps the two equal).
"""

from __future__ import annotations

import importlib
from collections.abc import Iterable
from dataclasses import dataclass


@dataclass(frozen=True)
class Qos:
    """A QoS profile as plain data: keep-last ``depth``, reliable or best effort, volatile or
    transient local. ``node_tools.qos_profile`` makes the rclpy ``QoSProfile`` of it."""

    depth: int
    reliable: bool = True
    transient_local: bool = False

    def __str__(self) -> str:
        return (f"{'reliable' if self.reliable else 'best effort'}, keep-last {self.depth}, "
                f"{'transient local' if self.transient_local else 'volatile'}")


#: Samples, commands and setpoints: reliable, so lock-step never loses the sample it waits for,
#: and deep enough that a burst of samples is not dropped while a callback runs.
SAMPLES_QOS = Qos(depth=10)
#: The simulation clock: only the newest time matters.
CLOCK_QOS = Qos(depth=1)
#: rclpy's ``qos_profile_parameter_events``, as every node publishes them.
PARAMETER_EVENTS_QOS = Qos(depth=1000)


def message_class(type_name: str):
    """'std_msgs/msg/Float64' -> the message class (its package imported now, not before)."""
    package, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


@dataclass(frozen=True)
class Topic:
    name: str  #: relative to the bench's namespace, or absolute (``/diagnostics``)
    type: str  #: the message type, as ``ros2 topic info`` says it: ``std_msgs/msg/Float64``
    qos: Qos
    what: str  #: one line for the docs: what a message says, in which unit

    def message_class(self):
        return message_class(self.type)

    def in_namespace(self, namespace: str) -> str:
        """The full name in a bench's namespace: ('/bench2', 'setpoint') -> '/bench2/setpoint'."""
        if self.name.startswith("/"):
            return self.name
        return f"{namespace.rstrip('/')}/{self.name}"


FLOAT64 = "std_msgs/msg/Float64"

VOLTAGE = Topic("voltage", FLOAT64, SAMPLES_QOS,
                "the measured signal (V), one message per sample (driver)")
TEMPERATURE = Topic("temperature", "sensor_msgs/msg/Temperature", SAMPLES_QOS,
                    "the air temperature (degC, stamped), eq. (1) of each voltage (calibration)")
SETPOINT = Topic("setpoint", FLOAT64, SAMPLES_QOS,
                 "the reference temperature (degC): setpoint_profile, the console, "
                 "ros2 topic pub")
ACTUATOR_COMMAND = Topic("actuator_command", FLOAT64, SAMPLES_QOS,
                         "the heater command (V, DAQ output volts), one per temperature "
                         "sample (the controller)")
APPLIED_COMMAND = Topic("applied_command", FLOAT64, SAMPLES_QOS,
                        "the volts the heater held over the sample that passed, after the "
                        "interlock (driver)")
ACTIVE_REGION = Topic("active_region", "std_msgs/msg/UInt8", SAMPLES_QOS,
                      "the law's active region, 1, 2 or 3 (the controller)")
DIAGNOSTICS = Topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", SAMPLES_QOS,
                    "every node's health once a second, hardware_id its full name")
CLOCK = Topic("/clock", "rosgraph_msgs/msg/Clock", CLOCK_QOS,
              "the simulated time, in lock-step only (driver)")
PARAMETER_EVENTS = Topic("/parameter_events", "rcl_interfaces/msg/ParameterEvent",
                         PARAMETER_EVENTS_QOS,
                         "ROS's parameter changes; the console follows the controllers'")

#: Every topic the PT326 nodes publish or subscribe, in the order docs/graph.md lists them.
TOPICS = (VOLTAGE, TEMPERATURE, SETPOINT, ACTUATOR_COMMAND, APPLIED_COMMAND, ACTIVE_REGION,
          DIAGNOSTICS, CLOCK, PARAMETER_EVENTS)
BY_NAME = {t.name: t for t in TOPICS}

#: What a run of the bench records (``record``, the main job's bag).
RECORDED = (VOLTAGE, TEMPERATURE, SETPOINT, ACTUATOR_COMMAND, APPLIED_COMMAND, ACTIVE_REGION,
            DIAGNOSTICS)
#: What the step test records: the controller is out of the loop (no setpoint, no region).
STEP_TEST_RECORDED = (VOLTAGE, TEMPERATURE, ACTUATOR_COMMAND, APPLIED_COMMAND, DIAGNOSTICS)


def types_of(topics: Iterable[Topic]) -> dict[str, str]:
    """{name: type name} of some topics, the form bags and the recorder take."""
    return {t.name: t.type for t in topics}


def names(topics: Iterable[Topic]) -> tuple[str, ...]:
    return tuple(t.name for t in topics)


def graph_topic_table() -> str:
    """docs/graph.md's topic table (Markdown), from :data:`TOPICS`."""
    rows = ["| topic | type | QoS | what |", "|---|---|---|---|"]
    rows += [f"| `{t.name}` | {t.type} | {t.qos} | {t.what} |" for t in TOPICS]
    return "\n".join(rows) + "\n"


if __name__ == "__main__":  # docs/graph.md's topic table: python -m pt326_driver.ros.topics
    print(graph_topic_table(), end="")
