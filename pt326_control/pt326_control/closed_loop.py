"""The closed loop in one Python loop: bench, interlock, calibration, controller, profile.

Plain Python; no ROS. :func:`simulate` runs exactly what the lock-step graph runs, with the
same cores in the same order (``BenchLoop`` with its interlock on a simulated backend ->
``Calibration`` -> ``ControlLoop`` with any registered controller -> back to the bench), so
the benchmarks, ``tune``'s checks and anything else that simulates use one loop, and a test
holds it equal to the graph sample for sample (same seed).

The order of one sample, as the graph delivers it in lock-step: the driver publishes
``applied_command`` for the sample that passed, then the new sample; the calibration node
converts it; the controller answers it with the setpoint it holds, which is the profile's
value at the sample's own time (the profile node looks at its schedule whenever the simulated
clock moves, which is before the sample reaches the controller; the clock first moves at Ts,
so sample 0 has no setpoint yet and is answered with 0 V); the answer advances the bench.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pt326_control.control_loop import ControlLoop, LoopConfig
from pt326_control.controllers.base import Controller
from pt326_control.setpoint_profile import SetpointProfile
from pt326_driver.bench.backends.base import Backend
from pt326_driver.bench.bench_loop import BenchLoop
from pt326_driver.bench.calibration import Calibration
from pt326_driver.bench.interlocks import HeaterInterlock, InterlockConfig
from pt326_sim.facts import SAMPLE_TIME


@dataclass(frozen=True)
class ClosedLoopRun:
    """One value per sample k (t = k Ts)."""

    t: np.ndarray  # s
    voltage: np.ndarray  # measured signal V[k]
    temperature: np.ndarray  # T[k], degC
    setpoint: np.ndarray  # the setpoint the controller held at sample k (NaN: none yet)
    command: np.ndarray  # u[k], the controller's answer
    applied: np.ndarray  # the volts the bench held over [t_k, t_k + Ts]
    region: np.ndarray  # the active region, 1-based
    switched: np.ndarray  # the region changed at sample k

    def as_dict(self) -> dict[str, np.ndarray]:
        return {"t": self.t, "y": self.temperature, "u": self.command, "r": self.setpoint,
                "switched": self.switched}


def simulate(backend: Backend, controller: Controller, profile: SetpointProfile,
             duration: float | None = None, sample_time: float = SAMPLE_TIME,
             interlock: InterlockConfig | None = None,
             calibration: Calibration | None = None,
             loop_config: LoopConfig | None = None,
             initial_setpoint: float | None = None, sampler=None,
             on_sample=None) -> ClosedLoopRun:
    """Run the loop for ``duration`` simulated seconds (default: the profile's end).

    ``initial_setpoint``: the setpoint the controller already holds at the start (a loop
    that is running, e.g. at rest at that temperature); None: the graph's start, 0 V until the
    profile's first setpoint arrives.

    ``sampler``: real time instead of lock-step: a bench session already open on a clock
    (``begin()`` -> the run's first ``Tick``; ``answer(volts)`` writes the command at once and
    returns the next sample's ``Tick`` at its deadline; ``applied``), e.g. commissioning's
    ``PacedBench``; ``backend`` and ``interlock`` are then its own. ``on_sample(k, applied,
    temperature)`` after each sample (a run stopped by Ctrl-C or a fault keeps them).
    """
    calibration = calibration or Calibration()
    if sampler is None:
        bench = BenchLoop(backend, HeaterInterlock(interlock or InterlockConfig(), calibration),
                          sample_time, lockstep=True)
    control = ControlLoop(controller, loop_config or LoopConfig())
    if initial_setpoint is not None:
        control.offer_setpoint(initial_setpoint)
    n = int(round((profile.end if duration is None else duration) / sample_time))
    cols = {name: np.full(n, np.nan) for name in
            ("voltage", "temperature", "setpoint", "command", "applied", "region")}
    switched = np.zeros(n, bool)
    if sampler is None:
        bench.open()
        tick = bench.start(0.0)
    else:
        bench, tick = sampler, sampler.begin()
    for k in range(n):
        if tick.applied is not None:
            control.offer_applied(tick.applied)
        if k >= 1:  # the clock first moves at Ts: the profile node's first look
            control.offer_setpoint(profile.value_at(k * sample_time))
        v = tick.voltage
        temperature = calibration.temperature(v)
        answer = control.on_temperature(temperature, float(k))
        step = control.last_step
        _store(cols, k, v, temperature, control.setpoint, answer.output, answer.region)
        switched[k] = bool(getattr(step, "switched", False)) and control.setpoint is not None
        if sampler is None:
            tick = bench.command(answer.output, float(k))
        else:
            tick = sampler.answer(answer.output)
        cols["applied"][k] = bench.applied
        if on_sample is not None:
            on_sample(k, cols["applied"][k], temperature)
    return ClosedLoopRun(t=np.arange(n) * sample_time, switched=switched, **cols)


def _store(cols, k, v, temperature, setpoint, output, region) -> None:
    cols["voltage"][k], cols["temperature"][k] = v, temperature
    cols["setpoint"][k] = np.nan if setpoint is None else setpoint
    cols["command"][k], cols["region"][k] = output, region + 1
