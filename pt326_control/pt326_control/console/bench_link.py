"""The console's ROS ends for one bench: its topics in, its setpoint out, its services.

Thin: each callback hands the message to the hub; nothing is decided here. All names are
absolute, built from the bench's namespace, so one console node serves many benches. The
bench's topics are taken in batches at the console's tick (:mod:`.taken_topics`), not one
executor event per message.
"""

from __future__ import annotations

import time

from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import Temperature
from std_srvs.srv import SetBool, Trigger

from pt326_control.console.hub import ConsoleHub
from pt326_driver.ros import topics
from pt326_driver.ros.node_tools import publisher

#: The loop's parameters the page shows (it sets form); the active law's own come from the
#: law's schema (``controls.law_schema``).
SHOWN_PARAMETERS = ("form", "setpoint_limits")


#: The console's own queue for each of a bench's topics, taken every tick (50 ms): 20 s of
#: samples at 10 Hz, so a console whose tick falls behind for a moment (a loaded PC, thirty
#: benches) drops none, and 0.2 s of a lock-step run at 1000 samples a second (the console of
#: ``closed_loop_experiment --console``); the topics' keep-last 10 would be 1 s. Depth is not a
#: QoS the publisher must match.
SAMPLES_DEPTH = 200


def no_events(kind=SubscriptionEventCallbacks):
    """No QoS-event handlers: each is one more entity the executor rebuilds its wait set with
    on every wake-up (50 a second here), and the console is meant to be cheap."""
    return kind(use_default_callbacks=False)


def absolute(namespace: str, name: str) -> str:
    return f"{namespace.rstrip('/')}/{name}"


class BenchLink:
    def __init__(self, node: Node, hub: ConsoleHub, namespace: str) -> None:
        self.node, self.hub, self.namespace = node, hub, namespace
        ns = namespace
        self.controller_name = absolute(ns, "switching_pi")
        self.setpoint_pub = publisher(node, topics.SETPOINT, topics.SETPOINT.in_namespace(ns),
                                      event_callbacks=no_events(PublisherEventCallbacks))

        self.subscriptions = [self._sub(topics.TEMPERATURE, self._on_temperature)]
        self.full = False  # the four topics of the bench view, beside the temperature
        self._view_subscriptions: list = []
        self.set_full(True)
        # the service clients are made on first use: a lab of thirty benches nobody opens or
        # resets then costs the console (and every bench's participant, which must match
        # them) no 30 x 8 clients, 16 DDS endpoints a bench
        self._parameters: AsyncParameterClient | None = None
        self._reset_clients: list | None = None
        self._hold_client = None
        self.clients_made_at: dict[str, float] = {}  # a control's kind -> monotonic
        self.profile = None  # a ProfileRun the console follows for this bench
        self.form_choices: list[str] | None = None
        self.parameters_known = False
        self.recorder = None
        self.recording_dir = None
        self.recording_setpoint: float | None = None

    def _sub(self, topic, callback):
        return self.node.taken.add(topic, topic.in_namespace(self.namespace), callback,
                                   SAMPLES_DEPTH)

    def set_full(self, on: bool) -> None:
        """Subscribe (or not) to what only the bench view needs: setpoint, actuator_command,
        applied_command, active_region. A tile needs the temperature alone (the setpoint and
        region in force come with the controller's status), so a console that watches a whole
        lab takes one topic per bench, not five, until someone opens the bench."""
        if on == self.full:
            return
        self.full = on
        if not on:
            for sub in self._view_subscriptions:
                self.node.taken.remove(sub)
            self._view_subscriptions = []
            return
        self._view_subscriptions = [
            self._sub(topics.SETPOINT,
                      lambda m: self._update(lambda s: s.on_setpoint(m.data, time.time()))),
            self._sub(topics.ACTUATOR_COMMAND,
                      lambda m: self._update(lambda s: s.on_command(m.data), wake=True)),
            self._sub(topics.APPLIED_COMMAND,
                      lambda m: self._update(lambda s: s.on_applied(m.data))),
            self._sub(topics.ACTIVE_REGION,
                      lambda m: self._update(lambda s: s.on_region(m.data, time.time()),
                                             wake=True)),
        ]

    def _update(self, change, wake: bool = False) -> None:
        self.hub.update(self.namespace, change, wake)

    def _on_temperature(self, msg: Temperature) -> None:
        # no wake-up: the fleet pages' frames go on a beat of their own, and a bench view's
        # rows when the controller's command answers the sample (or at the server's timeout)
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self._update(lambda s: s.on_temperature(t, msg.temperature, time.time()))

    @property
    def parameters(self) -> AsyncParameterClient:
        """The controller's parameter services (made on first use)."""
        if self._parameters is None:
            self._parameters = AsyncParameterClient(self.node, self.controller_name)
            self.clients_made_at["parameters"] = time.monotonic()
        return self._parameters

    def reset_client(self):
        """The driver's reset_trip service that is up (the private name first), or None;
        the clients are made on first use."""
        if self._reset_clients is None:
            # the driver's service is becoming private (<ns>/driver/reset_trip): prefer it
            ns = self.namespace
            self._reset_clients = [
                self.node.create_client(Trigger, absolute(ns, "driver/reset_trip")),
                self.node.create_client(Trigger, absolute(ns, "reset_trip"))]
            self.clients_made_at["reset_trip"] = time.monotonic()
        for client in self._reset_clients:
            if client.service_is_ready():
                return client
        return None

    @property
    def hold_client(self):
        """The driver's ``hold_heater_off`` service (made on first use)."""
        if self._hold_client is None:
            self._hold_client = self.node.create_client(
                SetBool, absolute(self.namespace, "driver/hold_heater_off"))
            self.clients_made_at["heater_off"] = time.monotonic()
        return self._hold_client

    def ready_for(self, kind: str) -> bool:
        """Whether a control of ``kind`` has its service up (True for those without one)."""
        if kind == "parameters":
            return self.parameters.services_are_ready()
        if kind == "reset_trip":
            return self.reset_client() is not None
        if kind == "heater_off":
            return self.hold_client.service_is_ready()
        return True

    def new_clients(self, kind: str, within_s: float) -> bool:
        """The clients for ``kind`` were made less than ``within_s`` ago (still matching)."""
        made = self.clients_made_at.get(kind)
        return made is not None and time.monotonic() - made < within_s

    def destroy(self) -> None:
        self.set_full(False)
        for s in self.subscriptions:
            self.node.taken.remove(s)
        for c in [*(self._reset_clients or []), *([self._hold_client] if self._hold_client
                                                  else [])]:
            self.node.destroy_client(c)
        self.node.destroy_publisher(self.setpoint_pub)
