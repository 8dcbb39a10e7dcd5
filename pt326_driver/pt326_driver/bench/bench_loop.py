"""The driver's loop as plain Python (no ROS): one sample after another, safely.

:class:`BenchLoop` owns the bench (a :class:`~.backends.base.Backend`), the heater interlock
(``interlocks.py``), the lock-step handshake (``lockstep.py``) and the fault/reopen state
machine. The driver node only moves messages: it hands commands, timer ticks and service calls
to the loop, and publishes what the loop returns (a :class:`Tick`) and logs its lines.

Timing. Sample k: the measured signal V[k] is published; the command that answers it is
written as soon as it arrives and held over [t_k, t_k + Ts]; then V[k+1].

* lock-step (simulated backends only): the loop advances the plant one sample when the command
  answering the newest sample arrives (:meth:`command`), or after ``lockstep_timeout`` wall
  seconds without it (:meth:`watch`), and reports the simulated time to publish on /clock;
* real time: the node's timer calls :meth:`step` every ``sample_time``. The loop does not trust
  the tick count: each tick reads the steady clock, and when more than one period has gone by
  since the last (a stalled machine, or rcl skipping a tick that ran a period late) the periods
  in between are counted as missed deadlines (on diagnostics, a warning), held at the output
  the bench had (the simulated plant is advanced over them, as a real one would be), and
  counted by the command watchdog; a tick less than half a period after the last (dispatched
  twice) takes no sample and is counted as early. The interval after the first tick is one
  period whatever its length: the executor dispatches the first tick when it starts spinning,
  off the timer's grid (measured: 0.17..0.18 s to the second tick, every start), which is no
  missed deadline.

Faults. A backend error (I/O, unplugged DAQ) -> 0 V attempted, the device closed, no samples
(nothing made up) until :meth:`reopen_if_faulted` (called once a second) opens it again, 0 V
first. The interlock decides what reaches the heater in every state; after :meth:`shutdown`
nothing does.

Commanders. The node polls the ROS graph and hands the publishers of ``actuator_command`` to
:meth:`commanders`; the :class:`~.command_arbiter.CommandArbiter` decides whether their
commands are obeyed. Not obeyed (two or more publishers, or not ``command_source``): 0 V at
once, every command ignored, ERROR in :meth:`health` ("holding 0 V: two commanders ...", the
cause, not the command watchdog, which is not counting meanwhile); obeyed again: 0 V until a
fresh command.

Cross-check. The node hands every temperature it receives on ``temperature`` to
:meth:`temperature`; the interlock compares it with its own conversion of the same samples
(``interlocks.py``, :class:`~.interlocks.TemperatureCrossCheck`) and trips when they disagree
for a second.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from pt326_driver.bench.backends.base import Backend, BackendError
from pt326_driver.bench.command_arbiter import CommandArbiter, other_drivers
from pt326_driver.bench.interlocks import HEATER_OFF, HeaterInterlock
from pt326_driver.bench.lockstep import LockstepHandshake
from pt326_driver.ros.health import ERROR, OK, WARN, Health


@dataclass
class Tick:
    """What the node publishes after a call, in this order, and the lines it logs."""

    applied: float | None = None  # applied_command: the volts held over the sample that passed
    clock: float | None = None  # /clock (lock-step): the simulated time of the new sample
    voltage: float | None = None  # voltage: the new sample
    logs: list[tuple[str, str]] = field(default_factory=list)  # (info|warn|error, text)

    def log(self, level: str, text: str) -> None:
        self.logs.append((level, text))


class BenchLoop:
    def __init__(self, backend: Backend, interlock: HeaterInterlock, sample_time: float,
                 lockstep: bool = False, lockstep_timeout: float = 0.5,
                 arbiter: CommandArbiter | None = None) -> None:
        if lockstep and not backend.simulated:
            raise ValueError("lockstep needs a simulated backend; real time cannot wait")
        self.backend, self.interlock = backend, interlock
        self.sample_time, self.lockstep = sample_time, lockstep
        self.lockstep_timeout = lockstep_timeout
        self.handshake = LockstepHandshake()
        self.arbiter = arbiter or CommandArbiter()
        self.other_drivers: list[str] = []
        self.samples = 0
        self.sim_time = 0.0
        self.started = False
        self.paused = False
        self.stopped = False
        self.fault: str | None = None
        self.heater_off_confirmed = False  # by shutdown()
        self.applied = HEATER_OFF  # the volts the bench holds now, as far as we know
        self._waiting_since: float | None = None
        self._watchdog_reported = False
        self._last_tick: float | None = None  # real time: the steady clock at the last tick
        self._ticks = 0  # real time: ticks that took a sample
        self.missed_deadlines = 0  # real time: sample periods that went by without a tick
        self.early_ticks = 0  # real time: ticks under half a period after the last, ignored

    # ---- life cycle ---------------------------------------------------------------------
    def open(self) -> None:
        """Connect the bench and write 0 V (BackendError: no bench, with what to do)."""
        self.backend.open()

    def start(self, now: float) -> Tick:
        """Begin: the first sample (lock-step) or only mark the loop running (real time)."""
        tick = Tick()
        if not self.started:
            self.started = True
            if self.lockstep:
                self._sample(tick, now)
        return tick

    def pause(self) -> None:
        """Lock-step: take no further sample after the current one (commands still apply),
        so a run can end with every published sample answered and recorded."""
        self.paused = True

    def shutdown(self) -> tuple[bool, str]:
        """Heater to 0 V, confirmed, and the bench released; nothing is written after this.

        Confirmed means the backend's ``write_output(0.0)`` returned (a real backend raises
        BackendError when the DAQ did not take it); ``close()`` then writes 0 V again and
        releases the device. (True, line) when confirmed, (False, why) when not. Safe to call
        twice: once 0 V is confirmed a second call does nothing; after a failure it tries
        again."""
        self.stopped = self.paused = True
        if self.heater_off_confirmed:
            return True, "driver stopped: heater at 0 V"
        problem = None
        try:
            self.backend.write_output(HEATER_OFF)
        except BackendError as exc:
            problem = str(exc)
        try:
            self.backend.close()
        except BackendError as exc:
            problem = problem or str(exc)
        self.applied = HEATER_OFF
        self.heater_off_confirmed = problem is None
        if problem is not None:
            return False, (f"driver stopped, but 0 V could not be confirmed: {problem}; switch "
                           "the heater off at the bench")
        return True, "driver stopped: heater at 0 V"

    # ---- inputs ---------------------------------------------------------------------------
    def command(self, volts: float, now: float) -> Tick:
        """A command from ``actuator_command``."""
        tick = Tick()
        if self.stopped:
            return tick  # shut down: the heater stays at 0 V whatever still arrives
        if self.arbiter.blocked:
            self.arbiter.ignored += 1  # whose it is cannot be told: none is used
            return tick
        answers_current = self.lockstep and self.handshake.command_received()
        if not self.interlock.accept_command(volts):
            tick.log("warn", f"refused non-finite actuator command {volts!r}")
            return tick
        self._write(self.interlock.output(), tick)
        if self._watchdog_reported and not self.interlock.watchdog_expired:
            self._watchdog_reported = False
            tick.log("info", "actuator_command is back: heater follows it again")
        if answers_current and not self.paused:
            self._advance(tick, now)
        return tick

    def reset_trip(self) -> tuple[bool, str]:
        return self.interlock.reset_trip()

    def hold_heater_off(self, hold: bool, by: str = "a hold_heater_off call"
                        ) -> tuple[tuple[bool, str], Tick]:
        """Hold 0 V until released, or release (the interlock's :meth:`~.interlocks.
        HeaterInterlock.hold_heater_off`): 0 V written at once, not at the next sample; the
        answer and a log line."""
        tick = Tick()
        was = self.interlock.held
        answer = self.interlock.hold_heater_off(hold, by)
        if self.interlock.held != was:
            tick.log("warn" if hold else "info", answer[1])
        if hold and not self.stopped:
            self._write(HEATER_OFF, tick)
        return answer, tick

    def temperature(self, degc: float) -> Tick:
        """A temperature from ``temperature`` (the calibration node's): the cross-check; when
        it fails, 0 V at once and an error line naming both values."""
        tick = Tick()
        if self.stopped:
            return tick
        was_tripped = self.interlock.tripped
        self.interlock.observe_published(degc)
        if self.interlock.tripped and not was_tripped:
            tick.log("error", self.interlock.trip_reason)
            self._write(HEATER_OFF, tick)
        return tick

    def commanders(self, command_publishers: list[str], voltage_publishers: list[str] | None
                   = None, me: str = "") -> Tick:
        """What the graph shows now: the nodes publishing ``actuator_command`` (and, when
        given, ``voltage``: another driver there is warned about), fully qualified names."""
        tick = Tick()
        for level, text in self.arbiter.observe(command_publishers):
            tick.log(level, text)
        self._apply_arbiter(tick)
        if voltage_publishers is not None:
            others = other_drivers(voltage_publishers, me)
            if others and others != self.other_drivers:
                tick.log("warn", f"another driver publishes voltage here: {', '.join(others)}"
                                 " (two benches on one namespace and domain?)")
            self.other_drivers = others
        return tick

    def set_command_source(self, source: str) -> Tick:
        tick = Tick()
        for level, text in self.arbiter.set_source(source):
            tick.log(level, text)
        self._apply_arbiter(tick)
        return tick

    def _apply_arbiter(self, tick: Tick) -> None:
        blocked = self.arbiter.blocked
        if blocked != self.interlock.commands_blocked:
            self.interlock.block_commands(blocked)
            self._watchdog_reported = False  # the block, not the watchdog, holds 0 V now
            if blocked and not self.stopped:
                self._write(HEATER_OFF, tick)  # at once, not at the next sample

    # ---- time -----------------------------------------------------------------------------
    def step(self, now: float) -> Tick:
        """Real time: one sample period has passed (the node's timer)."""
        tick = Tick()
        if not self.stopped:
            periods = self._periods_since_last_tick(now)
            if periods == 0:  # a tick dispatched twice (the second early): not a sample
                self.early_ticks += 1
                return tick
            if periods > 1:
                self.missed_deadlines += periods - 1
                tick.log("warn", f"{periods - 1} sample period(s) went by without a tick "
                                 f"({now - self._last_tick:.3f} s "
                                 "since the last): missed deadlines")
            self._last_tick = now
            self._ticks += 1
            self._advance(tick, now, periods)
        return tick

    def _periods_since_last_tick(self, now: float) -> int:
        """Whole sample periods since the last tick, by the steady clock: 0 for a tick less
        than half a period after the last (early: an executor that dispatched it twice)."""
        if self._last_tick is None:
            return 1
        periods = max(0, round((now - self._last_tick) / self.sample_time))
        if self._ticks == 1:  # from the first tick: the executor's start, not a deadline
            return min(periods, 1)
        return periods

    def watch(self, now: float) -> Tick:
        """Lock-step: move on when the answer to the newest sample is overdue."""
        tick = Tick()
        if (self.started and not self.paused and self._waiting_since is not None
                and now - self._waiting_since > self.lockstep_timeout):
            self.handshake.timed_out()
            self._advance(tick, now)
        return tick

    def _advance(self, tick: Tick, now: float, periods: int = 1) -> None:
        """Hold the output over one sample (``periods`` when ticks were missed), let it pass,
        take the next sample."""
        il = self.interlock
        if not self.lockstep:  # real time: those periods passed with the output it held
            self.backend.advance(self.sample_time * periods)
        for _ in range(periods):
            il.sample_passed()
        if (il.watchdog_expired and not self._watchdog_reported and not il.tripped
                and not il.commands_blocked):
            self._watchdog_reported = True
            tick.log("warn", f"no actuator_command for {il.samples_since_command} samples: "
                             "heater held at 0 V")
        u = il.output()
        self._write(u, tick)
        if self.fault is None:
            tick.applied = u
        if self.lockstep:  # the answer is held over the period the plant now lives through
            self.backend.advance(self.sample_time * periods)
        self.sim_time += self.sample_time * periods
        self._sample(tick, now)

    def _sample(self, tick: Tick, now: float) -> None:
        if self.lockstep:
            tick.clock = self.sim_time
        volts = self._read(tick)
        self._waiting_since = now if self.lockstep else None
        if volts is None:
            return  # no made-up sample while the bench is unreachable
        was_tripped = self.interlock.tripped
        self.interlock.observe(volts)
        if not math.isfinite(volts):
            return  # counted by the interlock; nothing non-finite goes on the topic
        if self.interlock.tripped and not was_tripped:
            tick.log("error", self.interlock.trip_reason)
            self._write(HEATER_OFF, tick)
        tick.voltage = volts
        self.samples += 1
        self.handshake.sample_published()

    # ---- bench I/O, with faults turned into a safe state ----------------------------------
    def _write(self, volts: float, tick: Tick) -> None:
        if self.fault is None:
            try:
                self.backend.write_output(volts)
                self.applied = volts
            except BackendError as exc:
                self._set_fault(str(exc), tick)

    def _read(self, tick: Tick) -> float | None:
        if self.fault is not None:
            return None
        try:
            return self.backend.read_input()
        except BackendError as exc:
            self._set_fault(str(exc), tick)
            return None

    def _set_fault(self, reason: str, tick: Tick) -> None:
        self.fault = reason
        tick.log("error", f"bench I/O failed: {reason}; no samples until it is back, "
                          "retrying once a second")
        try:
            self.backend.close()  # best effort: 0 V if the device still listens
        except BackendError:
            pass
        self.applied = HEATER_OFF

    def reopen_if_faulted(self) -> Tick:
        """Once a second: try to reach the bench again after a fault (0 V written first)."""
        tick = Tick()
        if self.fault is None or self.stopped:
            return tick
        try:
            self.backend.open()
        except BackendError as exc:
            self.fault = str(exc)
            return tick
        self.fault = None
        self.applied = HEATER_OFF
        tick.log("info", "bench back: 0 V written, sampling resumes")
        return tick

    # ---- health -----------------------------------------------------------------------------
    def health(self) -> Health:
        """The driver's status; the refused-command count starts again after each report."""
        il = self.interlock
        level, message = OK, "sampling"
        conflict = self.arbiter.problem()
        if self.stopped and self.heater_off_confirmed:
            level, message = OK, "stopped: heater at 0 V"
        elif self.stopped:
            level, message = ERROR, ("stopped, but 0 V could not be confirmed: switch the heater "
                                     "off at the bench")
        elif self.fault is not None:
            level, message = ERROR, f"bench unreachable: {self.fault}"
        elif conflict:
            level, message = ERROR, f"holding 0 V: {conflict}"
        elif il.tripped:
            level, message = ERROR, il.trip_reason
        elif il.held:
            level, message = WARN, f"holding 0 V: held by {il.held_by}"
        elif not self.started:
            level, message = WARN, "waiting for a controller to connect"
        elif il.watchdog_expired:
            level, message = WARN, (f"no actuator_command for {il.samples_since_command} "
                                    "samples: heater held at 0 V")
        elif self.other_drivers:
            level, message = WARN, (f"another driver publishes voltage here: "
                                    f"{', '.join(self.other_drivers)}")
        elif il.refused:
            level, message = WARN, f"refused {il.refused} non-finite commands"
        values = {"samples": self.samples, "command_V": f"{il.command:.4f}",
                  "output_V": f"{self.applied:.4f}", "tripped": il.tripped,
                  "held": il.held, "held_by": il.held_by or "-",
                  "trip_temperature_degC": f"{il.config.trip_temperature:g}",
                  "trip_reset_margin_degC": f"{il.config.reset_margin:g}",
                  "temperature_degC": ("-" if il.last_temperature is None
                                       else f"{il.last_temperature:.2f}"),
                  "published_temperature_degC": (
                      "-" if il.cross_check.last_published is None
                      else f"{il.cross_check.last_published:.2f}"),
                  "refused_commands": il.refused,
                  "command_publishers": ", ".join(self.arbiter.publishers) or "-",
                  "ignored_commands": self.arbiter.ignored,
                  "missed_lockstep_samples": self.handshake.missed,
                  "missed_deadlines": self.missed_deadlines, "early_ticks": self.early_ticks,
                  "sim_time_s": f"{self.sim_time:.1f}", **self.backend.describe()}
        il.refused = self.arbiter.ignored = 0
        return Health(level, message, values)
