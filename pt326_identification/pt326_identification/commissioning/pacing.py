"""Commission's bench in real time: the driver's :class:`BenchLoop` paced on a clock, sample
by sample. Plain Python; no ROS.

On a real bench time is real: the controller (or the experiment's schedule) must see sample k
at t_k, and its answer must reach the heater within that sample's period. A
:class:`PacedBench` is one session on the bench (opened once, 0 V first; shut down once, 0 V
confirmed) through the driver's real-time path: at each deadline t_k = t_0 + k Ts it calls
:meth:`BenchLoop.step` (the held output passes, the interlock and the command watchdog count
the sample, the new sample is read), and :meth:`answer` writes the command at once
(:meth:`BenchLoop.command`) and waits for the next deadline. The simulated bench
(``--real-time``) is advanced by the loop over each period, the real one lives on its own.

Deadlines. A sample taken more than half a period after its deadline is a missed deadline
(counted as the driver counts them: the whole periods, rounded, that went by), and when a
whole period or more went by the grid moves on by those periods (no burst of samples to
catch up; the record has a gap there, and the loop holds the output over it as the driver
does). :attr:`PacedBench.missed_deadlines`, :attr:`PacedBench.max_late_s` say how it went.

Runs. :meth:`begin` gives a run its first sample: the sample the previous run's last answer
took when it is still current, so consecutive runs and holds form one grid; :meth:`hold_while`
keeps the bench sampling (holding the last command, the interlock watching) while a
computation runs on another thread: the heater is never left alone between two runs.

The clock is injectable (:class:`Clock`: ``monotonic`` and ``sleep``), so a test drives a
whole commissioning through the USB backend on the device emulator with a fake clock.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pt326_driver.bench.backends.base import Backend, BackendError
from pt326_driver.bench.bench_loop import BenchLoop, Tick
from pt326_driver.bench.interlocks import HeaterInterlock


@dataclass(frozen=True)
class Clock:
    """Where time comes from: the steady clock and a sleep on it."""

    monotonic: Callable[[], float] = time.monotonic
    sleep: Callable[[float], None] = time.sleep


class BenchFault(RuntimeError):
    """The bench stopped answering mid-run (the driver's fault path: 0 V attempted)."""


class PacedBench:
    """One real-time session of the driver's loop on ``backend``; see the module."""

    def __init__(self, backend: Backend, interlock: HeaterInterlock, sample_time: float,
                 clock: Clock | None = None) -> None:
        self.loop = BenchLoop(backend, interlock, sample_time, lockstep=False)
        self.clock = clock or Clock()
        self.sample_time = float(sample_time)
        self.missed_deadlines = 0
        self.max_late_s = 0.0
        self.samples = 0
        self.started_at: float | None = None
        self._deadline = 0.0  # the next sample's deadline (clock seconds)
        self._pending: tuple[Tick, float] | None = None  # (the newest sample, its deadline)
        self._command = 0.0  # the last command answered (what a hold keeps)
        self.answered_at = 0.0  # bench seconds of the sample the last answer answered
        self._held = 0.0  # what the last answer wrote (the loop's output after it)

    # ---- life cycle ---------------------------------------------------------------------
    def open(self) -> None:
        """Connect (0 V written, one sample read by a real backend); BackendError: no bench."""
        self.loop.open()
        now = self.clock.monotonic()
        self.loop.start(now)
        self.started_at = now
        self._deadline = now + self.sample_time  # the first sample a period on, as the
        # driver's timer takes it (the loop holds the bench over that period first)

    def shutdown(self) -> tuple[bool, str]:
        """0 V, confirmed, and the bench released (BenchLoop.shutdown: safe twice). After a
        fault (0 V was attempted then) the bench is opened once more, 0 V first, so that a
        DAQ that answers again confirms it; one that does not (unplugged) cannot."""
        if self.loop.fault is not None and not self.loop.stopped:
            self.loop.reopen_if_faulted()
        return self.loop.shutdown()

    @property
    def applied(self) -> float:
        """The volts the newest answer wrote: what the bench held from that sample to the
        next (a late next sample included; the loop's watchdog may write 0 V at it, for the
        moment until the next answer)."""
        return self._held

    @property
    def backend(self) -> Backend:
        return self.loop.backend

    @property
    def interlock(self) -> HeaterInterlock:
        return self.loop.interlock

    def time_of(self, deadline: float) -> float:
        """Bench seconds of a deadline (from the session's opening)."""
        return deadline - (self.started_at or 0.0)

    @property
    def sample_deadline(self) -> float:
        """The deadline of the newest sample (what a run's row k is stamped with)."""
        return self._pending[1] if self._pending else self._deadline

    # ---- sampling -------------------------------------------------------------------------
    def _sample(self) -> Tick:
        """Wait for the next deadline and take the sample (the held output passes)."""
        if self.started_at is None:
            raise RuntimeError("PacedBench.open() first")
        clock = self.clock
        wait = self._deadline - clock.monotonic()
        if wait > 0:
            clock.sleep(wait)
        late = max(0.0, clock.monotonic() - self._deadline)
        self.max_late_s = max(self.max_late_s, late)
        self.missed_deadlines += round(late / self.sample_time)
        self._deadline += math.floor(late / self.sample_time) * self.sample_time
        deadline = self._deadline
        tick = self.loop.step(deadline)  # a grid time: the loop counts the periods it held
        self._deadline += self.sample_time
        if self.loop.fault is not None:
            raise BenchFault(self.loop.fault)
        if tick.voltage is None:
            raise BenchFault("the bench gave no usable reading (a non-finite signal)")
        self.samples += 1
        self._pending = (tick, deadline)
        return tick

    def begin(self) -> Tick:
        """A run's first sample: the newest one if its period has not passed, else the next."""
        if self._pending is not None:
            tick, deadline = self._pending
            if self.clock.monotonic() < deadline + self.sample_time:
                return tick
        return self._sample()

    def answer(self, volts: float) -> Tick:
        """The command for the newest sample, written at once; then the next sample, at its
        deadline."""
        self._command = float(volts)
        self.answered_at = self.time_of(self.sample_deadline)
        for level, text in self.loop.command(self._command, self.clock.monotonic()).logs:
            if level == "error":
                raise BenchFault(text)
        if self.loop.fault is not None:
            raise BenchFault(self.loop.fault)
        self._held = self.loop.applied
        return self._sample()

    def hold_while(self, work: Callable[[], Any],
                   on_sample: Callable[[float, float, float], None] | None = None) -> Any:
        """Run ``work()`` on another thread while the bench keeps sampling, holding the last
        command; ``on_sample(t, applied, voltage)`` for each sample held (t: bench seconds).
        Returns what ``work`` returned, or raises what it raised. Ctrl-C (or a fault) here
        ends the hold at once; ``work`` is then left to finish on its own (a daemon thread)."""
        done = threading.Event()
        outcome: dict[str, Any] = {}

        def run() -> None:
            try:
                outcome["value"] = work()
            except BaseException as exc:  # handed to the caller's thread
                outcome["error"] = exc
            finally:
                done.set()

        worker = threading.Thread(target=run, name="commission: computing", daemon=True)
        worker.start()
        tick = self.begin()
        while not done.is_set():
            volts = tick.voltage
            tick = self.answer(self._command)
            if on_sample is not None:
                on_sample(self.answered_at, self.applied, volts)
        if "error" in outcome:
            raise outcome["error"]
        return outcome.get("value")


__all__ = ["BackendError", "BenchFault", "Clock", "PacedBench"]
