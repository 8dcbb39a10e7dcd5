"""The driver node with time stamps: a subclass of ``DriverNode`` for the real-time benchmarks.

Nothing of the driver's behaviour changes; three hooks record ``time.perf_counter()``:

* each call of the sample timer (``_on_timer``): the sample period and its jitter;
* the moment just before ``voltage`` is published (the publisher is wrapped, so the stamp is
  taken right before ``publish()``, after the bench was read);
* the entry of ``_on_command``: the receipt of an ``actuator_command``.

Commands are paired with samples first in, first out: ``switching_pi`` answers every
temperature sample once, on reliable QoS, so the k-th command after the recording starts
answers the k-th sample. Recording starts (``arm()``) at a timer tick when the previous sample
has been answered, so no answer from before the window is paired with a sample inside it;
after ``stop_recording()`` no new sample is taken in, and the answers still in flight are
paired as they arrive.

A **missed deadline** (``late``) is a sample whose answer had not been received when the
driver published the next sample (each such sample counted once, answered later or never);
the command for sample k must be in the DAQ before sample k + 1. An unmatched command is one
with no sample waiting (it should never happen).
"""

from __future__ import annotations

import time
from collections import deque

from pt326_driver.bench.driver_node import DriverNode

pc = time.perf_counter


class _StampingPublisher:
    """Calls ``hook()`` right before each ``publish``; everything else goes to the publisher."""

    def __init__(self, inner, hook) -> None:
        self._inner, self._hook = inner, hook

    def publish(self, msg) -> None:
        self._hook()
        self._inner.publish(msg)

    def __getattr__(self, name):
        return getattr(self._inner, name)


class TimedDriverNode(DriverNode):
    """DriverNode + perf_counter stamps of timer ticks, sample publications and commands."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__(**node_kwargs)
        self.timer_stamps: list[float] = []
        self.latencies: list[float] = []  # sample published -> its answer received (s)
        self.answered: list[tuple[float, float]] = []  # (sample published, answer received)
        self.publish_delays: list[float] = []  # timer tick -> sample published (s)
        self.late = 0
        self.late_intervals: list[tuple[float, float]] = []  # (sample out, next sample out)
        self.published = 0  # samples published while recording
        self.unmatched = 0
        self.commands_received = 0
        self.recording = False
        self._arm = False
        self._answered = True
        self._pending: deque[list] = deque()  # [published at, deadline already missed]
        self._tick = 0.0
        self._voltage_pub = _StampingPublisher(self._voltage_pub, self._before_publish)

    def arm(self) -> None:
        """Start recording at the next tick whose previous sample has been answered."""
        self._arm = True

    def stop_recording(self) -> None:
        self.recording = False

    # ---- hooks ------------------------------------------------------------------------
    def _on_timer(self) -> None:
        t = pc()
        if self._arm and self._answered:
            self._arm, self.recording = False, True
        if self.recording:
            self.timer_stamps.append(t)
        self._tick = t
        super()._on_timer()

    def _before_publish(self) -> None:
        t = pc()
        self._answered = False
        for entry in self._pending:  # still unanswered as the next sample goes out
            if not entry[1]:
                entry[1] = True
                self.late += 1
                self.late_intervals.append((entry[0], t))
        if self.recording:
            self._pending.append([t, False])
            self.publish_delays.append(t - self._tick)
            self.published += 1

    def _on_command(self, msg) -> None:
        t = pc()
        self.commands_received += 1
        self._answered = True
        if self._pending:
            published = self._pending.popleft()[0]
            self.latencies.append(t - published)
            self.answered.append((published, t))
        elif self.recording:
            self.unmatched += 1
        super()._on_command(msg)

    # ---- results ----------------------------------------------------------------------
    def periods(self) -> list[float]:
        s = self.timer_stamps
        return [b - a for a, b in zip(s, s[1:])]

    def skip_intervals(self) -> list[tuple[float, float, int]]:
        """(tick, next tick, samples skipped) for each period that spans two or more sample
        times: rcl drops a tick that falls more than a period behind."""
        s = self.timer_stamps
        ts = getattr(self, "sample_time", None) or self.loop.sample_time  # older: own attribute
        return [(a, b, round((b - a) / ts) - 1) for a, b in zip(s, s[1:])
                if round((b - a) / ts) >= 2]

    def unanswered(self) -> int:
        """Samples published while recording that got no answer (yet)."""
        return len(self._pending)
