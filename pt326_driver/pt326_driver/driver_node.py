"""The `driver` node: the bench's analog output and input, once per sample.

Subscribes ``actuator_command`` (std_msgs/Float64, DAQ output volts); publishes ``voltage``
(std_msgs/Float64, measured signal V), ``applied_command`` (std_msgs/Float64, the volts really
written for the sample), ``diagnostics`` and, in lock-step, ``/clock``.

Timing. Sample k: the measured signal V[k] is published; the command that answers it is
written to the DAQ as soon as it arrives and held over [t_k, t_k + Ts]; then V[k+1].

* ``lockstep: true`` (simulated backend only): the driver owns the clock. It publishes
  ``/clock``, then V[k], and advances the plant only when the answering command has arrived
  (or after ``lockstep_timeout`` seconds of wall time), so a run is as fast as the graph and
  does not depend on the machine's load.
* ``lockstep: false``: a timer on the node's clock (wall, or /clock with use_sim_time) fires
  every ``sample_time``; the latest command is re-written and a sample published.

Safety: a non-finite command is refused (logged, not written); others are clamped to
``output_limits``; if no command arrives for ``command_timeout_samples`` samples the driver
writes 0 V until commands return; on shutdown it writes 0 V.
"""

from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64

from pt326_sim.plant import PlantParams, PT326Plant

from .backends.base import Backend
from .node_tools import (CLOCK_QOS, DIAGNOSTICS_QOS, OK, SAMPLE_QOS, WARN, declare,
                         diagnostic_array, run_node)

BACKENDS = ("simulated", "usb1208fs")


def _simulated_backend(node: Node) -> Backend:
    from .backends.simulated import SimulatedBackend

    d = PlantParams()
    position = declare(node, "sim.sensor_position", d.sensor_position,
                       "Sensor hole 1, 2 or 3 (28, 140, 279 mm from the heater)", read_only=True)
    throttle = declare(node, "sim.throttle_deg", d.throttle_deg,
                       "Inlet throttle angle, 20..90 deg (air flow disturbance)",
                       read_only=True, range_=(20.0, 90.0))
    ambient = declare(node, "sim.ambient_temperature", d.ambient_temperature,
                      "Temperature at the sensor with the heater at 0 V (degC)", read_only=True)
    noise = declare(node, "sim.noise", True, "Measurement noise on (growing with temperature)",
                    read_only=True)
    seed = declare(node, "sim.seed", 0, "Seed of the measurement noise", read_only=True)
    initial = declare(node, "sim.initial_temperature", float("nan"),
                      "Initial temperature (degC); NaN: the ambient temperature", read_only=True)
    params = PlantParams(sensor_position=int(position), throttle_deg=float(throttle),
                         ambient_temperature=float(ambient),
                         noise_base=d.noise_base if noise else 0.0,
                         noise_per_degree=d.noise_per_degree if noise else 0.0)
    plant = PT326Plant(params, seed=int(seed),
                       initial_temperature=None if math.isnan(initial) else initial)
    return SimulatedBackend(plant)


def make_backend(node: Node, name: str) -> Backend:
    if name == "simulated":
        return _simulated_backend(node)
    if name == "usb1208fs":
        try:
            from .backends.usb1208fs import backend_from_node  # noqa: PLC0415
        except ImportError as exc:
            raise ValueError(f"backend 'usb1208fs' is not available: {exc}") from exc
        return backend_from_node(node)
    raise ValueError(f"unknown backend {name!r}; choose one of: {', '.join(BACKENDS)}")


class DriverNode(Node):
    def __init__(self, backend: Backend | None = None, **node_kwargs) -> None:
        super().__init__("driver", **node_kwargs)
        name = declare(self, "backend", "simulated",
                       f"Bench backend: {' or '.join(BACKENDS)}", read_only=True)
        self.sample_time = float(declare(self, "sample_time", 0.1, "Sample time (s)",
                                         read_only=True, range_=(1e-3, 10.0)))
        self.lockstep = bool(declare(self, "lockstep", False,
                                     "Simulated backend only: advance the plant one sample per "
                                     "answered command and publish /clock", read_only=True))
        self.lockstep_timeout = float(declare(
            self, "lockstep_timeout", 0.5,
            "Lock-step: wall seconds to wait for the answering command before moving on",
            range_=(1e-3, 60.0)))
        autostart = bool(declare(self, "autostart", True,
                                 "Lock-step: start once a controller is connected", read_only=True))
        limits = declare(self, "output_limits", [0.0, 4.095],
                         "Lowest and highest DAQ output volts the driver will write")
        self.command_timeout_samples = int(declare(
            self, "command_timeout_samples", 3,
            "Write 0 V when no command arrived for this many samples"))
        self.output_limits = self._check_limits(limits)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.backend = backend or make_backend(self, name)
        if self.lockstep and not self.backend.simulated:
            raise ValueError("lockstep needs a simulated backend; real time cannot wait")
        self._command = 0.0
        self._samples_since_command = 0
        self._refused = 0
        self._missed = 0
        self.samples = 0
        self.sim_time = 0.0
        self._waiting_since: float | None = None
        self._started = False
        self._paused = False

        self._voltage_pub = self.create_publisher(Float64, "voltage", SAMPLE_QOS)
        self._applied_pub = self.create_publisher(Float64, "applied_command", SAMPLE_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, "diagnostics", DIAGNOSTICS_QOS)
        self._clock_pub = (self.create_publisher(ClockMsg, "/clock", CLOCK_QOS)
                           if self.lockstep else None)
        self.create_subscription(Float64, "actuator_command", self._on_command, SAMPLE_QOS)

        self.backend.open()  # writes 0 V
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if self.lockstep:
            self.create_timer(min(0.05, self.lockstep_timeout), self._lockstep_watch, clock=steady)
            self._autostart = autostart
        else:
            self.create_timer(self.sample_time, self._on_timer)
            self._started = True
        self.create_timer(1.0, self._publish_diagnostics, clock=steady)
        mode = "lock-step" if self.lockstep else "real time"
        self.get_logger().info(f"driver up: backend {name}, Ts {self.sample_time} s, {mode}")

    # ---- parameters -------------------------------------------------------------------
    @staticmethod
    def _check_limits(limits) -> tuple[float, float]:
        vals = [float(v) for v in limits]
        if len(vals) != 2 or not all(math.isfinite(v) for v in vals) or vals[1] <= vals[0]:
            raise ValueError(f"output_limits must be two finite volts, low < high; got {vals}")
        if vals[0] < 0.0 or vals[1] > 4.095:
            raise ValueError(f"output_limits must lie within the DAQ's 0..4.095 V; got {vals}")
        return vals[0], vals[1]

    def _on_set_parameters(self, params) -> SetParametersResult:
        try:
            for p in params:
                if p.name == "output_limits":
                    limits = self._check_limits(p.value)
                elif p.name == "command_timeout_samples" and int(p.value) < 1:
                    raise ValueError("command_timeout_samples must be at least 1")
        except (TypeError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        for p in params:
            if p.name == "output_limits":
                self.output_limits = limits
            elif p.name == "command_timeout_samples":
                self.command_timeout_samples = int(p.value)
            elif p.name == "lockstep_timeout":
                self.lockstep_timeout = float(p.value)
        return SetParametersResult(successful=True)

    # ---- commands ---------------------------------------------------------------------
    def _on_command(self, msg: Float64) -> None:
        u = msg.data
        if not math.isfinite(u):
            self._refused += 1
            self.get_logger().warn(f"refused non-finite actuator command {u!r}",
                                   throttle_duration_sec=1.0)
            return
        lo, hi = self.output_limits
        self._command = min(max(u, lo), hi)
        self._samples_since_command = 0
        self.backend.write_output(self._command)
        if self.lockstep and self._waiting_since is not None and not self._paused:
            self._step()

    def _output_for_sample(self) -> float:
        """The volts to hold over the coming sample (0 V while the watchdog has tripped)."""
        if self._samples_since_command >= self.command_timeout_samples:
            return 0.0
        return self._command

    # ---- sampling ---------------------------------------------------------------------
    def start(self) -> None:
        """Publish the first sample (lock-step) and begin."""
        if self._started:
            return
        self._started = True
        self._publish_sample()

    def pause(self) -> None:
        """Lock-step: take no further sample after the current one (commands still apply),
        so a run can end with every published sample answered and recorded."""
        self._paused = True

    def _lockstep_watch(self) -> None:
        if not self._started:
            if (self._autostart and self.count_subscribers("voltage") > 0
                    and self.count_publishers("actuator_command") > 0):
                self.start()
            return
        if self._waiting_since is not None and not self._paused and (
                time.monotonic() - self._waiting_since > self.lockstep_timeout):
            self._missed += 1
            self._samples_since_command += 1
            self._step()

    def _on_timer(self) -> None:
        self._samples_since_command += 1
        self._step()

    def _step(self) -> None:
        """Hold the output over one sample, let it pass, publish the next sample."""
        u = self._output_for_sample()
        self.backend.write_output(u)
        self._applied_pub.publish(Float64(data=u))
        self.backend.advance(self.sample_time)
        self.sim_time += self.sample_time
        self._publish_sample()

    def _publish_sample(self) -> None:
        if self._clock_pub is not None:
            clock = ClockMsg()
            ns = round(self.sim_time * 1e9)
            clock.clock.sec, clock.clock.nanosec = divmod(ns, 1_000_000_000)
            self._clock_pub.publish(clock)
        volts = self.backend.read_input()
        self._voltage_pub.publish(Float64(data=volts))
        self.samples += 1
        self._waiting_since = time.monotonic() if self.lockstep else None

    # ---- health -----------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        level, message = OK, "sampling"
        if not self._started:
            level, message = WARN, "waiting for a controller to connect"
        elif self._samples_since_command >= self.command_timeout_samples:
            level, message = WARN, (f"no actuator_command for {self._samples_since_command} "
                                    "samples: heater held at 0 V")
        values = {"samples": self.samples, "command_V": f"{self._command:.4f}",
                  "output_V": f"{self._output_for_sample():.4f}",
                  "refused_commands": self._refused, "missed_lockstep_samples": self._missed,
                  "sim_time_s": f"{self.sim_time:.1f}", **self.backend.describe()}
        self._diag_pub.publish(diagnostic_array(self, "pt326 driver", level, message, values))

    def shutdown(self) -> None:
        """Heater to 0 V and release the bench (called on Ctrl-C / SIGTERM / exit)."""
        try:
            self.backend.close()
        finally:
            self.get_logger().info("driver stopped: heater at 0 V")


def main(args=None) -> int:
    return run_node(DriverNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
