"""How a PI gain set performs: on a regional model (linear) and on the simulated bench.

Plain Python (python-control, scipy, pt326_sim, pt326_control); no ROS.

**Linear check** (python-control). The PI law C(s) = Kp + Ki/s discretised by Tustin at Ts
(as the switching_pi node runs it) and the model discretised exactly with its dead time
(:meth:`process_models.FirstOrderModel.discrete`), closed with unit feedback::

    C(z) = control.c2d(Kp + Ki/s, Ts, "tustin")
    T(z) = C G / (1 + C G)             (control.feedback)

and ``control.step_info`` of T's unit step response: rise time (10-90 %), 2 % settling time,
overshoot (%).

For the optimiser, :func:`closed_loop_step` computes the same step response from the same
polynomials with ``scipy.signal.lfilter`` (a thousand times faster than building a
``TransferFunction`` per trial), with ``C(z) = ((Kp + Ki Ts/2) z + (Ki Ts/2 - Kp)) / (z - 1)``.

**Bench check** (the realistic one). The nonlinear simulated PT326 (``pt326_sim.PT326Plant``:
input-scheduled dynamics, transport delay, measurement noise, the DAQ's output range)
under the switching controller (``pt326_control.controllers``: all regions' gains,
region switching on the previous actuator value, anti-windup), sampled at Ts, through the
one closed-loop simulation (``pt326_control.closed_loop``: with the driver's interlock). The
loop starts at rest at ``T_from`` (the input that holds it there, the integrator at that input) and
steps the setpoint to ``T_to``; the metrics are
``pt326_control.step_metrics`` of the step (as the closed-loop experiment reports them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np
from scipy.optimize import brentq
from scipy.signal import lfilter

from pt326_control.closed_loop import simulate
from pt326_control.controllers import controller_class
from pt326_control.controllers.switching_pi import SwitchingPIConfig
from pt326_control.setpoint_profile import SetpointProfile
from pt326_control.step_metrics import step_metrics
from pt326_driver.bench.backends.simulated import SimulatedBackend
from pt326_driver.bench.calibration import Calibration
from pt326_driver.bench.interlocks import InterlockConfig
from pt326_identification.identification.process_models import FirstOrderModel
from pt326_sim.plant import PlantParams, PT326Plant

#: The law the switching PI design checks its gains with unless told another: the PI on the
#: measurement (the predictive law has its own tuner, which says so)
DESIGN_FORM = "positional"


@dataclass(frozen=True)
class LoopMetrics:
    rise_time_s: float | None  # 10-90 %; None: never reached
    settling_time_s: float | None  # 2 %
    overshoot_pct: float | None
    saturated_s: float = 0.0  # bench check: time with the actuator at a limit during the rise

    def meets(self, rise_time: float, overshoot: float) -> bool:
        return (self.rise_time_s is not None and self.rise_time_s < rise_time
                and self.overshoot_pct is not None and self.overshoot_pct < overshoot)


def _finite(v) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


# ---- linear ------------------------------------------------------------------------------
def tustin_pi(kp: float, ki: float, sample_time: float) -> control.TransferFunction:
    return control.c2d(control.tf([kp, ki], [1.0, 0.0]), sample_time, method="tustin")


def linear_closed_loop(model: FirstOrderModel, kp: float, ki: float,
                       sample_time: float) -> control.TransferFunction:
    return control.feedback(tustin_pi(kp, ki, sample_time) * model.discrete(sample_time), 1)


def linear_step_check(model: FirstOrderModel, kp: float, ki: float, sample_time: float,
                      horizon: float) -> LoopMetrics:
    """control.step_info of the closed loop's unit step over ``horizon`` seconds."""
    loop = linear_closed_loop(model, kp, ki, sample_time)
    if np.any(np.abs(loop.poles()) >= 1.0):
        return LoopMetrics(None, None, None)
    t = np.arange(0.0, horizon + sample_time / 2, sample_time)
    info = control.step_info(loop, T=t)
    return LoopMetrics(_finite(info["RiseTime"]), _finite(info["SettlingTime"]),
                       _finite(info["Overshoot"]))


class ClosedLoopStep:
    """Fast unit-step response of the Tustin PI with a fixed discretised model."""

    def __init__(self, model: FirstOrderModel, sample_time: float, horizon: float) -> None:
        g = model.discrete(sample_time)
        self.num = np.atleast_1d(np.squeeze(g.num[0][0])).astype(float)
        self.den = np.atleast_1d(np.squeeze(g.den[0][0])).astype(float)
        self.ts = float(sample_time)
        self.n = int(round(horizon / sample_time)) + 1
        self.t = np.arange(self.n) * self.ts
        self._open_den = np.convolve([1.0, -1.0], self.den)  # (z - 1) D(z)
        self._pad = len(self._open_den) - len(self.num) - 1
        self._step = np.ones(self.n)

    def __call__(self, kp: float, ki: float) -> np.ndarray:
        c = np.array([kp + ki * self.ts / 2, ki * self.ts / 2 - kp])
        loop_num = np.r_[np.zeros(self._pad), np.convolve(c, self.num)]  # C_num N(z)
        return lfilter(loop_num, self._open_den + loop_num, self._step)


def closed_loop_step(model: FirstOrderModel, kp: float, ki: float, sample_time: float,
                     horizon: float) -> tuple[np.ndarray, np.ndarray]:
    step = ClosedLoopStep(model, sample_time, horizon)
    return step.t, step(kp, ki)


def interpolated_rise_and_overshoot(t: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Rise time 10-90 % with linear interpolation between samples (continuous in the
    gains, for the optimiser) and overshoot (%) of a unit step response."""
    def crossing(level: float) -> float:
        above = np.flatnonzero(y >= level)
        if not len(above):
            return math.inf
        i = int(above[0])
        if i == 0:
            return float(t[0])
        return float(t[i - 1] + (level - y[i - 1]) / (y[i] - y[i - 1]) * (t[i] - t[i - 1]))

    return crossing(0.9) - crossing(0.1), max(0.0, (float(np.max(y)) - 1.0) * 100.0)


# ---- the simulated bench -----------------------------------------------------------------
def steady_input_for(plant: PT326Plant, temperature: float) -> float:
    """The held input (DAQ V) at which the bench settles at ``temperature``."""
    lo, hi = 0.0, plant.params.input_max
    t_lo, t_hi = plant.steady_state_temperature(lo), plant.steady_state_temperature(hi)
    if not t_lo <= temperature <= t_hi:
        raise ValueError(f"{temperature:.1f} degC is outside what the bench can hold "
                         f"({t_lo:.1f}..{t_hi:.1f} degC)")
    return brentq(lambda u: plant.steady_state_temperature(u) - temperature, lo, hi,
                  xtol=1e-9)


@dataclass(frozen=True)
class BenchStep:
    metrics: LoopMetrics
    t: np.ndarray
    temperature: np.ndarray
    setpoint: np.ndarray
    command: np.ndarray


def bench_step_check(config: SwitchingPIConfig, t_from: float, t_to: float,
                     plant_params: PlantParams | None = None, seed: int = 0,
                     duration_s: float = 40.0, form: str = DESIGN_FORM) -> BenchStep:
    """The controller law ``form`` on the nonlinear simulated bench, setpoint ``t_from`` ->
    ``t_to`` degC, from rest at ``t_from`` (held for the law's ``settle_time`` first), through
    the one closed-loop simulation."""
    params = plant_params or PlantParams()
    probe = PT326Plant(params, seed=seed)
    u0 = steady_input_for(probe, t_from)
    steady_input_for(probe, t_to)  # raises if the bench cannot get there
    plant = PT326Plant(params, seed=seed, initial_temperature=t_from)
    plant.set_input(u0)
    law = controller_class(form)
    controller = law(config)
    controller.reset(output=u0)
    ts = config.sample_time
    # two samples at t_from (and the law's settle time: a law with a model runs at the start
    # before the step), then the step: step_metrics measures the step from exactly t_from
    settle = int(round(law.settle_time / ts))
    n_hold = 2 + settle
    profile = SetpointProfile.from_steps([t_from, t_to], [ts * (1 + settle), duration_s])
    run = simulate(SimulatedBackend(plant), controller, profile,
                   duration=(n_hold + int(round(duration_s / ts)) + 1) * ts, sample_time=ts,
                   interlock=InterlockConfig(output_min=config.output_min,
                                             output_max=config.output_max),
                   calibration=Calibration(params.calibration), initial_setpoint=t_from)
    t, y, r, u = run.t, run.temperature, run.setpoint, run.command
    return BenchStep(step_check_metrics(t, y, r, u, config, n_hold, t_from, t_to), t, y, r, u)


def step_check_metrics(t, y, r, u, config: SwitchingPIConfig, n_hold: int, y_from: float,
                       y_to: float) -> LoopMetrics:
    """The step's metrics and how long the actuator sat at a limit on the way to 90 % of the
    step, for a check that held ``y_from`` for ``n_hold`` samples (the simulated bench's and
    the identified model's)."""
    try:
        m = step_metrics(t, y, r)[-1]
    except (IndexError, ValueError):  # the response never got going
        return LoopMetrics(None, None, None)
    at_limit = (u <= config.output_min + 1e-9) | (u >= config.output_max - 1e-9)
    reached = np.flatnonzero((y[n_hold:] - y_from) / (y_to - y_from) >= 0.9)
    rise_end = n_hold + (int(reached[0]) if len(reached) else len(t) - n_hold)
    saturated = float(np.sum(at_limit[n_hold:rise_end]) * config.sample_time)
    return LoopMetrics(m.rise_time_s, m.settling_time_s, m.overshoot_pct, saturated)
