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

Safety (the driver needs no other node to be alive; the logic is in interlocks.py): a
non-finite command is refused, others are clamped to ``output_limits``; no command for
``command_timeout_samples`` samples -> 0 V until commands return; the raw signal converted with
``calibration_coefficients`` above ``trip_temperature`` -> 0 V, latched until the ``reset_trip``
service (std_srvs/Trigger) is called below ``trip_temperature - trip_reset_margin``; an I/O
error -> 0 V, ERROR on diagnostics, no ``voltage`` until the bench is reopened (tried once a
second, 0 V written first); on shutdown 0 V.
"""

from __future__ import annotations

import math
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from pt326_sim.plant import PlantParams, PT326Plant

from .backends.base import Backend, BackendError
from .calibration import PAPER_COEFFICIENTS, Calibration
from .interlocks import HEATER_OFF, HeaterInterlock, InterlockConfig
from .lockstep import LockstepHandshake
from .node_tools import (CLOCK_QOS, DIAGNOSTICS_QOS, DIAGNOSTICS_TOPIC, ERROR, OK, SAMPLE_QOS,
                         WARN, declare, diagnostic_array, run_node)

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
    shutdown_first = True  # an in-process graph stops the heater before anything else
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
        d = InterlockConfig()
        declare(self, "output_limits", [d.output_min, d.output_max],
                "Lowest and highest command (V; DAQ output volts on the paper's bench) the "
                "driver will write")
        declare(self, "command_timeout_samples", d.command_timeout_samples,
                "Write 0 V when no command arrived for this many samples")
        declare(self, "trip_temperature", d.trip_temperature,
                "Over-temperature trip (degC), from the raw signal: heater off, latched",
                range_=(20.0, 80.0))
        declare(self, "trip_reset_margin", d.reset_margin,
                "reset_trip works only below trip_temperature minus this (degC)")
        declare(self, "sensor_signal_limits", list(d.signal_limits),
                "Measured signal outside [min, max] V for sensor_fault_samples: sensor fault, "
                "heater off, latched")
        declare(self, "sensor_fault_samples", d.sensor_fault_samples,
                "Consecutive implausible readings before the sensor-fault trip")
        declare(self, "calibration_coefficients", list(PAPER_COEFFICIENTS),
                "T(V) for the trip, highest power first: the calibration node's coefficients")
        self.interlock = HeaterInterlock(*self._interlock_settings({}))
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.backend = backend or make_backend(self, name)
        if self.lockstep and not self.backend.simulated:
            raise ValueError("lockstep needs a simulated backend; real time cannot wait")
        self.handshake = LockstepHandshake()
        self.samples = 0
        self.sim_time = 0.0
        self._waiting_since: float | None = None
        self._started = False
        self._paused = False
        self._stopped = False
        self.fault: str | None = None
        self._applied = HEATER_OFF

        self._voltage_pub = self.create_publisher(Float64, "voltage", SAMPLE_QOS)
        self._applied_pub = self.create_publisher(Float64, "applied_command", SAMPLE_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC,
                                              DIAGNOSTICS_QOS)
        self._clock_pub = (self.create_publisher(ClockMsg, "/clock", CLOCK_QOS)
                           if self.lockstep else None)
        self.create_subscription(Float64, "actuator_command", self._on_command, SAMPLE_QOS)
        self.create_service(Trigger, "reset_trip", self._on_reset_trip)

        self.backend.open()  # writes 0 V; no device: BackendError with what to do
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if self.lockstep:
            self.create_timer(min(0.05, self.lockstep_timeout), self._lockstep_watch, clock=steady)
            self._autostart = autostart
        else:
            self.create_timer(self.sample_time, self._on_timer)
            self._started = True
        self.create_timer(1.0, self._reopen_if_faulted, clock=steady)
        self.create_timer(1.0, self._publish_diagnostics, clock=steady)
        mode = "lock-step" if self.lockstep else "real time"
        self.get_logger().info(f"driver up: backend {name}, Ts {self.sample_time} s, {mode}")

    # ---- parameters -------------------------------------------------------------------
    def _interlock_settings(self, changes: dict) -> tuple[InterlockConfig, Calibration]:
        """The interlock's config and calibration from the parameters plus ``changes``
        (raises ValueError with the reason if they are unusable)."""
        def value(name):
            return changes[name] if name in changes else self.get_parameter(name).value

        limits = [float(v) for v in value("output_limits")]
        if len(limits) != 2:
            raise ValueError(f"output_limits must be [min, max], got {limits}")
        signal = [float(v) for v in value("sensor_signal_limits")]
        if len(signal) != 2:
            raise ValueError(f"sensor_signal_limits must be [min, max], got {signal}")
        config = InterlockConfig(output_min=limits[0], output_max=limits[1],
                                 command_timeout_samples=int(value("command_timeout_samples")),
                                 trip_temperature=float(value("trip_temperature")),
                                 reset_margin=float(value("trip_reset_margin")),
                                 signal_limits=(signal[0], signal[1]),
                                 sensor_fault_samples=int(value("sensor_fault_samples")))
        return config, Calibration(tuple(value("calibration_coefficients")))

    def _on_set_parameters(self, params) -> SetParametersResult:
        changes = {p.name: p.value for p in params}
        try:
            config, calibration = self._interlock_settings(changes)
        except (TypeError, ValueError) as exc:
            self.get_logger().warn(f"parameter set refused: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        self.interlock.config, self.interlock.calibration = config, calibration
        if "lockstep_timeout" in changes:
            self.lockstep_timeout = float(changes["lockstep_timeout"])
        return SetParametersResult(successful=True)

    # ---- commands ---------------------------------------------------------------------
    def _on_command(self, msg: Float64) -> None:
        if self._stopped:
            return  # shut down: the heater stays at 0 V whatever still arrives
        answers_current = self.lockstep and self.handshake.command_received()
        if not self.interlock.accept_command(msg.data):
            self.get_logger().warn(f"refused non-finite actuator command {msg.data!r}",
                                   throttle_duration_sec=1.0)
            return
        self._write(self.interlock.output())
        if answers_current and not self._paused:
            self._step()

    def _on_reset_trip(self, request, response):
        response.success, response.message = self.interlock.reset_trip()
        self.get_logger().info(f"reset_trip: {response.message}")
        return response

    # ---- bench I/O, with faults turned into a safe state ------------------------------
    def _write(self, volts: float) -> None:
        if self.fault is None:
            try:
                self.backend.write_output(volts)
                self._applied = volts
            except BackendError as exc:
                self._set_fault(str(exc))

    def _read(self) -> float | None:
        if self.fault is not None:
            return None
        try:
            return self.backend.read_input()
        except BackendError as exc:
            self._set_fault(str(exc))
            return None

    def _set_fault(self, reason: str) -> None:
        self.fault = reason
        self.get_logger().error(f"bench I/O failed: {reason}; no samples until it is back, "
                                "retrying once a second")
        try:
            self.backend.close()  # best effort: 0 V if the device still listens
        except BackendError:
            pass
        self._applied = HEATER_OFF

    def _reopen_if_faulted(self) -> None:
        if self.fault is None or self._stopped:
            return
        try:
            self.backend.open()  # writes 0 V first
        except BackendError as exc:
            self.fault = str(exc)
            return
        self.fault = None
        self._applied = HEATER_OFF
        self.get_logger().info("bench back: 0 V written, sampling resumes")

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
            self.handshake.timed_out()
            self._step()

    def _on_timer(self) -> None:
        if not self._stopped:
            self._step()

    def _step(self) -> None:
        """Hold the output over one sample, let it pass, publish the next sample."""
        self.interlock.sample_passed()
        u = self.interlock.output()
        self._write(u)
        if self.fault is None:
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
        volts = self._read()
        self._waiting_since = time.monotonic() if self.lockstep else None
        if volts is None:
            return  # no made-up sample while the bench is unreachable
        was_tripped = self.interlock.tripped
        self.interlock.observe(volts)
        if not math.isfinite(volts):
            return  # counted by the interlock; nothing non-finite goes on the topic
        if self.interlock.tripped and not was_tripped:
            self.get_logger().error(self.interlock.trip_reason)
            self._write(HEATER_OFF)
        self._voltage_pub.publish(Float64(data=volts))
        self.samples += 1
        self.handshake.sample_published()

    # ---- health -----------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        il = self.interlock
        level, message = OK, "sampling"
        if self.fault is not None:
            level, message = ERROR, f"bench unreachable: {self.fault}"
        elif il.tripped:
            level, message = ERROR, il.trip_reason
        elif not self._started:
            level, message = WARN, "waiting for a controller to connect"
        elif il.watchdog_expired:
            level, message = WARN, (f"no actuator_command for {il.samples_since_command} "
                                    "samples: heater held at 0 V")
        elif il.refused:
            level, message = WARN, f"refused {il.refused} non-finite commands"
        values = {"samples": self.samples, "command_V": f"{il.command:.4f}",
                  "output_V": f"{self._applied:.4f}", "tripped": il.tripped,
                  "temperature_degC": ("-" if il.last_temperature is None
                                       else f"{il.last_temperature:.2f}"),
                  "refused_commands": il.refused,
                  "missed_lockstep_samples": self.handshake.missed,
                  "sim_time_s": f"{self.sim_time:.1f}", **self.backend.describe()}
        il.refused = 0
        self._diag_pub.publish(diagnostic_array(self, "pt326 driver", level, message, values))

    def shutdown(self) -> None:
        """Heater to 0 V, confirmed, and the bench released (Ctrl-C / SIGTERM / exit); no
        sample or command is taken after this. Says so in one line. Safe to call twice: once
        0 V is confirmed a second call does nothing; after a failure it tries again.

        Confirmed means the backend's ``write_output(0.0)`` returned (a real backend raises
        BackendError when the DAQ did not take it); ``close()`` then writes 0 V again and
        releases the device. Under ``run_node`` this runs while ROS is still up (nothing else
        shuts it down), so the line goes to the node's logger and 0 V to ``applied_command``;
        when ROS is already down it is printed to stderr.
        """
        self._stopped = self._paused = True
        if getattr(self, "_heater_off_confirmed", False):
            return
        problem = None
        try:
            self.backend.write_output(HEATER_OFF)
        except BackendError as exc:
            problem = str(exc)
        try:
            self.backend.close()
        except BackendError as exc:
            problem = problem or str(exc)
        self._applied = HEATER_OFF
        self._heater_off_confirmed = problem is None
        line = ("driver stopped: heater at 0 V" if problem is None else
                f"driver stopped, but 0 V could not be confirmed: {problem}; switch the heater "
                "off at the bench")
        if self.context.ok():
            if problem is None:
                self._applied_pub.publish(Float64(data=HEATER_OFF))
                self.get_logger().info(line)
            else:  # (rclpy keys a log call by its line: one severity per line)
                self.get_logger().error(line)
        else:  # ROS is already down: its logger cannot publish any more
            print(f"[driver] {line}", file=sys.stderr, flush=True)


def main(args=None) -> int:
    return run_node(DriverNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
