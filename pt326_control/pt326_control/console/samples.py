"""The plotted window of one bench: one row per temperature sample. Plain Python; no ROS.

A row is (t, temperature, setpoint in force, actuator command, active region, received,
applied: the volts the driver really held over the interval before the sample), on
the time base of the temperature's header stamp (sim time in lock-step, wall time on a real
bench). The controller answers each sample with a command and a region; they fill the row of
the sample they answer. A row is *ready* (sent to the page) once it has its answer, or after
``grace_s`` without one (a dead controller must not stop the plot). Rows older than
``span_s`` (the longest window offered, 15 minutes) before the newest are dropped.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass


@dataclass
class Row:
    seq: int
    t: float
    temperature: float
    setpoint: float | None
    received: float  # wall seconds (time.time()) when the console got the sample
    applied: float | None = None
    command: float | None = None
    region: int | None = None

    def complete(self) -> bool:
        return self.command is not None and self.region is not None

    def wire(self) -> list:
        """[t, T, r, u, region, received, applied] with nulls, rounded for the page."""
        def r(v, n):
            return None if v is None else round(v, n)

        return [round(self.t, 3), round(self.temperature, 3), r(self.setpoint, 3),
                r(self.command, 4), self.region, round(self.received, 3), r(self.applied, 4)]


class SampleWindow:
    def __init__(self, span_s: float = 900.0, max_rows: int = 20_000,
                 grace_s: float = 0.15) -> None:
        self.span_s, self.grace_s = span_s, grace_s
        self.rows: deque[Row] = deque(maxlen=max_rows)
        self.setpoint: float | None = None
        self.applied: float | None = None
        self._next_seq = 1
        self._ready_seq = 0  # every row with seq <= this is ready

    # ---- from the node ---------------------------------------------------------------
    def add_temperature(self, t: float, value: float, received: float) -> Row | None:
        """A new sample; a non-finite one is not plotted. Time going back (a restarted graph,
        a reset sim clock) starts the window afresh."""
        if not (math.isfinite(t) and math.isfinite(value)):
            return None
        if self.rows and t < self.rows[-1].t:
            self.rows.clear()
            self._ready_seq = self._next_seq - 1
        row = Row(self._next_seq, t, value, self.setpoint, received, self.applied)
        self._next_seq += 1
        self.rows.append(row)
        while self.rows and self.rows[0].t < t - self.span_s:
            self.rows.popleft()
        return row

    def add_setpoint(self, value: float) -> None:
        self.setpoint = value

    def add_applied(self, volts: float) -> None:
        self.applied = volts

    def add_command(self, volts: float) -> None:
        if self.rows and self.rows[-1].command is None and math.isfinite(volts):
            self.rows[-1].command = volts

    def add_region(self, region: int) -> None:
        if self.rows and self.rows[-1].region is None:
            self.rows[-1].region = int(region)

    # ---- for the page ----------------------------------------------------------------
    def _index(self, seq: int) -> int:
        """Position of row ``seq`` in the deque (rows are numbered without gaps)."""
        return seq - self.rows[0].seq if self.rows else 0

    def _advance_ready(self, now: float) -> None:
        for i in range(max(0, self._index(self._ready_seq + 1)), len(self.rows)):
            row = self.rows[i]
            if not (row.complete() or now - row.received >= self.grace_s):
                break
            self._ready_seq = row.seq

    def ready_after(self, seq: int, now: float) -> list[Row]:
        """The ready rows after ``seq`` (0: all of them), oldest first."""
        self._advance_ready(now)
        if not self.rows:
            return []
        start = max(0, self._index(seq + 1))
        stop = max(0, self._index(self._ready_seq + 1))
        return [self.rows[i] for i in range(start, min(stop, len(self.rows)))]

    def after(self, seq: int) -> list[Row]:
        """Every row after ``seq``, answered or not (a tile needs only t and T), oldest first."""
        if not self.rows:
            return []
        return [self.rows[i] for i in range(max(0, self._index(seq + 1)), len(self.rows))]

    @property
    def last(self) -> Row | None:
        return self.rows[-1] if self.rows else None

    def sample_time(self) -> float | None:
        """The median spacing of the last samples (s), or None with fewer than 3."""
        if len(self.rows) < 3:
            return None
        tail = list(self.rows)[-21:]
        gaps = sorted(b.t - a.t for a, b in zip(tail, tail[1:]))
        return gaps[len(gaps) // 2]
