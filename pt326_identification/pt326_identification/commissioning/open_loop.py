"""The identification experiment on a simulated bench, in one Python loop. Plain Python; no ROS.

What the lock-step graph runs for ``step_test`` with the controller out of the loop: the
driver's :class:`BenchLoop` with its heater interlock on a backend, the calibration, and a
schedule of held commands in place of the controller. Sample k: the measured signal V[k] is
read and converted, then the schedule's command for [t_k, t_k+1) is written (through the
interlock: a trip holds the heater at 0 V, and the record says so).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pt326_control.setpoint_profile import SetpointProfile
from pt326_driver.bench.backends.base import Backend
from pt326_driver.bench.bench_loop import BenchLoop
from pt326_driver.bench.calibration import Calibration
from pt326_driver.bench.interlocks import HeaterInterlock, InterlockConfig
from pt326_sim.facts import SAMPLE_TIME


@dataclass(frozen=True)
class OpenLoopRecord:
    t: np.ndarray  # s
    command: np.ndarray  # the schedule's u[k]
    applied: np.ndarray  # what the bench held over [t_k, t_k+1) (0 V after a trip)
    temperature: np.ndarray  # y[k], degC
    tripped: str | None  # the interlock's reason, if it tripped
    interrupted: bool = False  # Ctrl-C: the record ends where it came (heater at 0 V)


def run_schedule(backend: Backend, schedule: SetpointProfile, sample_time: float = SAMPLE_TIME,
                 interlock: InterlockConfig | None = None,
                 calibration: Calibration | None = None, on_sample=None,
                 t0: float = 0.0, sampler=None) -> OpenLoopRecord:
    """Hold ``schedule``'s values (DAQ volts) on the bench for ``schedule.end`` seconds;
    ``on_sample(t, u, y)`` after every sample (``t``: from ``t0`` in lock-step; the
    sample's deadline in bench seconds in real time). Ctrl-C ends it early: heater at 0 V
    (lock-step; in real time the session's owner shuts it down), the record up to then.
    ``sampler``: real time on a :class:`.pacing.PacedBench` (``backend`` and ``interlock``
    are then its own); None: lock-step on ``backend``."""
    calibration = calibration or Calibration()
    n = int(round(schedule.end / sample_time))
    t = np.arange(n) * sample_time
    command = np.array([schedule.value_at(tk) for tk in t])
    applied, temperature = np.zeros(n), np.zeros(n)
    if sampler is None:
        bench = BenchLoop(backend, HeaterInterlock(interlock or InterlockConfig(), calibration),
                          sample_time, lockstep=True)
        bench.open()
        tick = bench.start(0.0)
    else:
        bench, tick = sampler, sampler.begin()
    done, interrupted = n, False
    try:
        for k in range(n):
            temperature[k] = calibration.temperature(tick.voltage)
            if sampler is None:
                tick = bench.command(float(command[k]), float(k))
            else:
                tick = sampler.answer(float(command[k]))
            applied[k] = bench.applied
            if on_sample is not None:
                on_sample(t0 + t[k] if sampler is None else sampler.answered_at, applied[k],
                          temperature[k])
    except KeyboardInterrupt:
        done, interrupted = k, True
    finally:
        if sampler is None:
            bench.shutdown()
    interlock_state = bench.interlock
    cut = slice(0, done)
    return OpenLoopRecord(t[cut], command[cut], applied[cut], temperature[cut],
                          interlock_state.trip_reason if interlock_state.tripped else None,
                          interrupted)
