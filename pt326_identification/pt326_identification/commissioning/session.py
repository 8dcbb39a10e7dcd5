"""The bench as ``commission`` drives it, and everything it recorded (t, u, y per sample).
Plain Python; no ROS.

Lock-step (the simulated bench) or real time (one :class:`.pacing.PacedBench` session, every
sample at its deadline; between runs the bench keeps sampling while commission computes).

Two hooks for a watcher (``commission --console``: :mod:`.console_watch`): ``observer(t, u, y,
setpoint)`` after every sample recorded, and :meth:`Bench.request_stop` from any thread: the
bench raises :class:`StopRequested` at its next sample (or at the start of its next run), a
``KeyboardInterrupt``, so the stop takes Ctrl-C's own path through every phase (heater at
0 V, the record kept, exit status 130); :meth:`Bench.health` says how the bench is, as a
driver says it on ``/diagnostics``.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from pt326_control.setpoint_profile import SetpointProfile
from pt326_driver.bench.backends.base import BackendError
from pt326_driver.bench.calibration import Calibration
from pt326_driver.bench.interlocks import HeaterInterlock, InterlockConfig
from pt326_driver.ros.health import ERROR, OK, WARN, Health
from pt326_identification.cli_support import InputError
from pt326_identification.commissioning.computing import Computer
from pt326_identification.commissioning.open_loop import run_schedule
from pt326_identification.commissioning.pacing import Clock, PacedBench
from pt326_identification.commissioning.progress import Progress
from pt326_sim.facts import SAMPLE_TIME as TS


class Interrupted(Exception):
    """Ctrl-C during a phase (the heater is already at 0 V)."""


class StopRequested(KeyboardInterrupt):
    """A stop asked for from outside the bench's loop (:meth:`Bench.request_stop`: the
    console's heater off), raised at a sample: every phase handles it as it handles Ctrl-C."""


class Bench:
    """The bench commission drives, and everything it recorded (t, u, y per sample).

    Lock-step (the simulated bench): each run is a ``BenchLoop`` of its own on the backend, as
    ``closed_loop.simulate`` runs it; no time passes between runs. Real time (``--real-time``
    on the simulated bench, always on the DAQ): one :class:`.pacing.PacedBench` session for the
    whole commissioning, every sample at its deadline on ``clock``; between runs the bench
    keeps sampling, holding its command, while commission computes (:meth:`hold`).
    """

    def __init__(self, backend, interlock: InterlockConfig, calibration: Calibration,
                 progress: Progress, real_time: bool, clock: Clock | None = None,
                 driver_calibration: Calibration | None = None) -> None:
        self.backend, self.interlock, self.calibration = backend, interlock, calibration
        self.progress, self.real_time = progress, real_time
        self.paced = PacedBench(backend, HeaterInterlock(interlock, driver_calibration
                                                         or calibration), TS, clock) \
            if real_time else None
        self.computer = Computer(separate=real_time)
        self.t, self.u, self.y = [], [], []
        self.missed_rows = 0  # real time: samples whose deadline went by without a reading
        self._activity = "opening the bench"
        self.timeline: list[dict] = []  # what the bench did from when (commission.json)
        self._t0 = 0.0
        self._taken = 0  # samples already handed out by run()
        self._closed: tuple[bool, str] | None = None
        #: ``observer(t, u, y, setpoint)`` after each sample recorded (setpoint: the one the
        #: controller holds in a closed-loop run, else None); None: no one watches
        self.observer = None
        self.setpoint: float | None = None
        self.stop_reason: str | None = None  # why a stop was requested (request_stop)

    @property
    def activity(self) -> str:
        """What the bench is doing (the record's timeline; a stop's account)."""
        return self._activity

    @activity.setter
    def activity(self, what: str) -> None:
        if not self.timeline or self.timeline[-1]["activity"] != what:
            self.timeline.append({"t_s": self.now, "activity": what})
        self._activity = what

    def request_stop(self, reason: str) -> None:
        """Stop at the next sample (from any thread): the phase in progress ends as on Ctrl-C,
        :attr:`stop_reason` says why (the first reason given is kept)."""
        if self.stop_reason is None:
            self.stop_reason = reason

    def _check_stop(self) -> None:
        if self.stop_reason is not None:
            raise StopRequested(self.stop_reason)

    @property
    def closed(self) -> bool:
        """The heater was set to 0 V for good (:meth:`close`)."""
        return self._closed is not None

    def open(self) -> None:
        """Real time: open the session (0 V first); lock-step: each run opens its own."""
        if self.paced is not None:
            self.paced.open()

    def close(self) -> tuple[bool, str]:
        """Heater at 0 V and the bench released; (confirmed, the line to say). Once."""
        self.computer.close()
        if self._closed is None:
            if self.paced is not None:
                self._closed = self.paced.shutdown()
            else:
                try:
                    self.backend.write_output(0.0)
                    self._closed = (True, "heater at 0 V")
                except BackendError as exc:
                    self._closed = (False, f"0 V could not be confirmed: {exc}; switch the "
                                           "heater off at the bench")
        return self._closed

    @property
    def now(self) -> float:
        """Bench seconds of the next sample."""
        if self.paced is None:
            return len(self.t) * TS
        return self.t[-1] + TS if self.t else 0.0

    def _on_sample(self, t, u, y) -> None:
        if self.t:  # real time: a deadline that went by without a sample is a row without y
            for _ in range(round((t - self.t[-1]) / TS) - 1):
                self.t.append(self.t[-1] + TS)
                self.u.append(self.u[-1])  # the loop held the output over it
                self.y.append(math.nan)
                self.missed_rows += 1
        self.t.append(t)
        self.u.append(u)
        self.y.append(y)
        self.progress.line(t - self._t0, y)
        if self.observer is not None:
            self.observer(t, u, y, self.setpoint)
        self._check_stop()

    def run(self, levels, durations, what: str = "the experiment"):
        """Hold ``levels`` for ``durations`` (open loop): what the bench held and measured
        since the last run (in real time a hold's samples before this run come first, so
        consecutive runs give one contiguous record)."""
        self.activity = what
        self.setpoint = None
        self._check_stop()
        start = self.now
        r = run_schedule(self.backend, SetpointProfile.from_steps(levels, durations), TS,
                         self.interlock, self.calibration, self._on_sample, t0=start,
                         sampler=self.paced)
        if r.interrupted:
            raise Interrupted()
        if r.tripped:
            raise InputError(f"the bench tripped during {what}: {r.tripped} (heater at 0 V); "
                             "check the trip limit and the sensor")
        taken, self._taken = self._taken, len(self.u)
        return np.array(self.u[taken:]), _filled(np.array(self.y[taken:]))

    def hold(self, fn, *args, what: str = "computing", progress: bool = False):
        """``fn(*args)`` (``fn(*args, progress)`` with ``progress``): lock-step in line, no
        time passes; real time in the computing process (:mod:`.computing`) while the bench
        holds its command, sampled and watched by the interlock (every sample joins the
        record)."""
        shown = self.progress if progress else None
        if self.paced is None:
            return self.computer.call(fn, *args, progress=shown)
        self.activity = f"holding {self.paced.applied:.2f} V while {what}"

        def on_sample(t, u, v) -> None:
            self._on_sample(t, float(u), self.calibration.temperature(v))
            self.computer.relay(self.progress)
        try:
            return self.paced.hold_while(
                lambda: self.computer.call(fn, *args, progress=shown), on_sample)
        finally:
            self.computer.relay(self.progress)

    def closed_loop_options(self, what: str, profile: SetpointProfile | None = None) -> dict:
        """``closed_loop.simulate``'s options for a run on this bench, its samples joining the
        record as they come (so a run stopped midway keeps them); ``profile``: the run's, for
        the observer's setpoint in force (the controller's first one comes at sample 1)."""
        self.activity = what
        self.setpoint = None
        self._check_stop()
        start = self.now

        def on_sample(k, u, y) -> None:
            t = start + k * TS if self.paced is None else self.paced.answered_at
            if profile is not None and k >= 1 and self.observer is not None:
                self.setpoint = profile.value_at(k * TS)
            self._on_sample(t, float(u), float(y))
        return {"interlock": self.interlock, "calibration": self.calibration,
                "sampler": self.paced, "on_sample": on_sample}

    def tripped(self) -> str | None:
        """Real time: the session's interlock trip, if it tripped."""
        il = self.paced.interlock if self.paced is not None else None
        return il.trip_reason if il is not None and il.tripped else None

    def rested_s(self) -> float:
        """Bench seconds since the heater was last on (the whole record if it never was)."""
        on = [i for i, u in enumerate(self.u) if u > 0.0]
        return self.now - (self.t[on[-1]] + TS if on else 0.0)

    def phase(self) -> None:
        """A new phase: its progress times start at zero."""
        self._t0 = self.now

    def health(self) -> Health:
        """How the bench is, in the words a driver's ``/diagnostics`` status uses (the console's
        tile shows the message): the phase and what the bench does, the progress line."""
        p = self.progress
        y = next((v for v in reversed(self.y[-3:]) if not math.isnan(v)), None)
        if self._closed is not None:
            ok, line = self._closed
            level, message = (OK, f"bench runs over, {line}; {p.phase}") if ok else (ERROR,
                                                                                      line)
        elif self.stop_reason is not None:
            level, message = WARN, f"stopping: {self.stop_reason}"
        else:
            level, message = OK, f"commissioning {p.phase}: {self.activity}"
        tripped = self.tripped()
        if tripped and self._closed is None:
            level, message = ERROR, tripped
        return Health(level, message, {
            "phase": p.phase, "activity": self.activity, "progress": p.last_line,
            "bench_time_s": f"{self.now:.1f}", "samples": len(self.t),
            "temperature_degC": "-" if y is None else f"{y:.2f}",
            "output_V": f"{self.u[-1]:.4f}" if self.u and self._closed is None else "0.0000",
            "setpoint_degC": "-" if self.setpoint is None else f"{self.setpoint:g}",
            "tripped": tripped is not None, "held": self.stop_reason is not None,
            "held_by": self.stop_reason or "-", "command_publishers": "commission",
            "trip_temperature_degC": f"{self.interlock.trip_temperature:g}",
            "missed_deadlines": self.paced.missed_deadlines if self.paced else 0})

    def pacing(self) -> dict | None:
        if self.paced is None:
            return None
        p = self.paced
        return {"samples": p.samples, "missed_deadlines": p.missed_deadlines,
                "missed_samples": self.missed_rows, "max_late_s": p.max_late_s,
                "driver_missed_deadlines": p.loop.missed_deadlines}

    def write_csv(self, path: Path) -> None:
        with path.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["t_s", "u_V", "y_degC"])
            for row in zip(self.t, self.u, self.y):  # a missed sample: y empty
                w.writerow(["" if math.isnan(v) else f"{v:.6g}" for v in row])


def _filled(y: np.ndarray) -> np.ndarray:
    """The record's temperatures for a fit: a missed sample (NaN) interpolated between the
    samples around it (the record itself keeps it empty)."""
    missing = np.isnan(y)
    if missing.any() and not missing.all():
        k = np.arange(len(y))
        y = y.copy()
        y[missing] = np.interp(k[missing], k[~missing], y[~missing])
    return y
