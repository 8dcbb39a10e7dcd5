"""A nonlinear model of the Feedback PT326 hot-air blower, as wired in the paper.

Plain Python (numpy, scipy); no ROS. One instance is one bench: heater, tube, sensor and the
interface circuit between the trainer and a USB-1208FS.

Signal chain (u in DAQ volts, as in the paper's eq. 2)::

    u_cmd --[DAQ: clamp 0..4.095 V, 12-bit DAC, 1 mV/count]--> u_dac
          --[amplifier x3.25, trainer input saturates at 13 V]--> u = min(3.25 u_dac, 13) / 3.25
          --[transport delay theta(position, flow)]--> u(t - theta)
          --[heater and air, input-scheduled first-order lag]--> x
          --[thermistor bead, air-path lag tau_s]--> T (air temperature at the sensor, degC)
          --[sensor and interface: inverse of eq. (1)]--> V (measured signal, volts)
          --[noise growing with T; ADC +-10 V differential, 12 bit]--> V_meas

Equations (continuous time, u held constant over each sample)::

    dx/dt = (T_amb + g * D(u) - x) / (s * tau(u))
    dT/dt = (x - T) / tau_s

* ``D(u)``: steady-state temperature rise over ambient at input ``u``, a monotone cubic (PCHIP)
  through ``rise_points``. Its slopes between 0, 1, 2 and 3 V are the regional gains.
* ``tau(u)``: the heater/air time constant scheduled on the input, a PCHIP through
  ``time_constant_points``. A step that ends at input ``u`` is therefore exactly first order
  with time constant ``tau(u)`` (plus the short air-path lag), which is what the paper's
  regional identification (eq. 2) sees: 6.5 s, 15 s and 16 s at 1, 2 and 3 V.
* ``g = position_gain[p] * q**-flow_exponent`` and ``s = q**-flow_exponent``: the sensor
  position ``p`` (heat lost to the tube wall on the way) and the relative air flow
  ``q = throttle_deg / nominal_throttle_deg`` scale the rise and the time constant.
* ``theta = position_delay[p] / q``: transport delay from the heater to the sensor hole
  (trainer facts: about 0.09, 0.15, 0.22 s at 28, 140, 279 mm).

Both states are integrated exactly (closed-form solution of the two cascaded linear lags for a
constant input), so a step of any length costs microseconds and has no integration error.

Defaults reproduce the paper's bench at sensor position 1: the staircase 0 -> 1 -> 2 -> 3 V,
60 s each, goes 29.6 -> 39.5 -> ~48 -> ~58.7 degC, and a first-order fit of each step gives
eq. (2)'s gains and time constants within 10 %. Where eq. (2) and the paper's step data
disagree (region II: 8 degC/V in eq. 2, 9.2 degC/V in the data), eq. (2) is the target.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.optimize import newton

from pt326_sim.facts import (
    ADC_FULL_SCALE_V,
    ADC_MAX_COUNT,
    AMBIENT_TEMPERATURE,
    DAQ_OUTPUT_RANGE,
    THROTTLE_RANGE_DEG,
)
from pt326_sim.facts import (
    EQ1_COEFFICIENTS as PAPER_CALIBRATION,  # eq. (1), the sensor's true curve
)

DAQ_OUTPUT_MAX_V = DAQ_OUTPUT_RANGE[1]


@dataclass(frozen=True)
class PlantParams:
    """Physical parameters of one simulated bench. Defaults: the paper's bench."""

    ambient_temperature: float = AMBIENT_TEMPERATURE
    """Air temperature at the sensor with the heater input at 0 V (degC)."""
    rise_points: tuple[tuple[float, float], ...] = (
        (0.0, 0.0),
        (1.0, 10.1),
        (2.0, 18.5),
        (3.0, 29.1),
        (4.0, 38.8),
    )
    """(input V, steady-state rise over ambient degC) at sensor position 1, nominal flow."""
    time_constant_points: tuple[tuple[float, float], ...] = (
        (0.0, 4.8),
        (1.0, 6.1),
        (2.0, 14.5),
        (3.0, 15.4),
        (4.0, 16.0),
    )
    """(input V, heater/air time constant s) at nominal flow."""
    sensor_lag: float = 0.3
    """Air-path and thermistor-bead lag (s); trainer facts: 0.2-0.8 s."""
    sensor_position: int = 1
    position_delay: tuple[float, float, float] = (0.09, 0.15, 0.22)
    """Transport delay (s) to sensor holes 1, 2, 3 at nominal flow."""
    position_gain: tuple[float, float, float] = (1.0, 0.93, 0.86)
    """Fraction of the rise left at holes 1, 2, 3 (heat lost to the tube on the way)."""
    throttle_deg: float = 40.0
    nominal_throttle_deg: float = 40.0
    flow_exponent: float = 0.5
    amplifier_gain: float = 3.25
    """Trainer input volts per DAQ output volt (the paper's op-amp interface)."""
    trainer_input_max: float = 13.0
    """The trainer's heater input saturates here (V)."""
    calibration: tuple[float, ...] = PAPER_CALIBRATION
    """The sensor's true characteristic T(V) (highest power first); the plant inverts it."""
    noise_base: float = 0.003
    """Standard deviation of the measured-signal noise at ambient temperature (V)."""
    noise_per_degree: float = 0.0004
    """Growth of that standard deviation per degC above ambient (V/degC), section IV."""
    quantize: bool = True
    """Quantise the measured signal like the USB-1208FS ADC (+-10 V, 12 bit) and the output
    like its DAC (1 mV)."""
    stuck_input: float | None = None
    """Fault injection: a heater stuck at this DAQ-volt input whatever is commanded."""

    def __post_init__(self) -> None:
        if self.sensor_position not in (1, 2, 3):
            raise ValueError(f"sensor_position must be 1, 2 or 3, got {self.sensor_position!r}")
        if not THROTTLE_RANGE_DEG[0] <= self.throttle_deg <= THROTTLE_RANGE_DEG[1]:
            raise ValueError(f"throttle_deg must be within {THROTTLE_RANGE_DEG[0]:g}.."
                             f"{THROTTLE_RANGE_DEG[1]:g} deg, got {self.throttle_deg!r}")
        numbers = [self.ambient_temperature, self.sensor_lag, self.throttle_deg,
                   self.nominal_throttle_deg, self.flow_exponent, self.amplifier_gain,
                   self.trainer_input_max, self.noise_base, self.noise_per_degree,
                   *self.position_delay, *self.position_gain, *self.calibration]
        for pts in (self.rise_points, self.time_constant_points):
            numbers += [v for p in pts for v in p]
        if not all(math.isfinite(v) for v in numbers):
            raise ValueError("plant parameters must be finite")
        if self.sensor_lag <= 0 or min(t for _, t in self.time_constant_points) <= 0:
            raise ValueError("time constants must be positive")
        if self.noise_base < 0 or self.noise_per_degree < 0:
            raise ValueError("noise levels must not be negative")
        rise = [r for _, r in self.rise_points]
        if any(b < a for a, b in zip(rise, rise[1:])):
            raise ValueError("rise_points must not decrease with the input")

    @property
    def flow_ratio(self) -> float:
        """Air flow relative to the nominal throttle setting."""
        return self.throttle_deg / self.nominal_throttle_deg

    @property
    def transport_delay(self) -> float:
        return self.position_delay[self.sensor_position - 1] / self.flow_ratio

    @property
    def input_max(self) -> float:
        """Largest effective input in DAQ volts (the trainer input saturates first)."""
        return min(DAQ_OUTPUT_MAX_V, self.trainer_input_max / self.amplifier_gain)


class ScalarPiecewiseCubic:
    """A scipy piecewise polynomial (here a PCHIP) evaluated at one float in plain Python.

    scipy's ``PPoly.__call__`` costs about 10 us for a scalar (array handling around a
    one-element evaluation); the plant calls its two PCHIPs at every step. This evaluates the
    same polynomial pieces with the same interval rule (extrapolating with the end pieces) and
    the same order of operations as scipy's ``evaluate_poly1``, so the values are identical
    (``test_plant.py`` checks them bit for bit)."""

    def __init__(self, ppoly) -> None:
        self.breaks = [float(b) for b in ppoly.x]
        self.pieces = [tuple(float(ppoly.c[k, i]) for k in reversed(range(ppoly.c.shape[0])))
                       for i in range(ppoly.c.shape[1])]  # lowest power first

    def __call__(self, u: float) -> float:
        b = self.breaks
        i = min(max(bisect_right(b, u) - 1, 0), len(self.pieces) - 1)
        s = u - b[i]
        res, z = 0.0, 1.0
        for c in self.pieces[i]:
            res = res + c * z
            z *= s
        return res


@dataclass
class _State:
    heater: float  # x: heater/air temperature that drives the sensor (degC)
    sensor: float  # T: air temperature at the sensor (degC)
    time: float = 0.0
    inputs: deque = field(default_factory=deque)  # (time applied, effective input)


class PT326Plant:
    """The simulated bench: hold an input, advance time, read the measured signal."""

    def __init__(self, params: PlantParams | None = None, seed: int | None = 0,
                 initial_temperature: float | None = None) -> None:
        self.params = params or PlantParams()
        p = self.params
        u_rise, rise = zip(*p.rise_points)
        u_tau, tau = zip(*p.time_constant_points)
        self._rise = ScalarPiecewiseCubic(PchipInterpolator(u_rise, rise, extrapolate=True))
        self._tau = ScalarPiecewiseCubic(PchipInterpolator(u_tau, tau, extrapolate=True))
        flow = p.flow_ratio ** -p.flow_exponent
        self._gain = p.position_gain[p.sensor_position - 1] * flow
        self._tau_scale = flow
        self._inverse = calibration_inverse(p.calibration)
        self._rng = np.random.default_rng(seed)
        t0 = p.ambient_temperature if initial_temperature is None else float(initial_temperature)
        self._s = _State(heater=t0, sensor=t0)
        self._s.inputs.append((-math.inf, 0.0))
        self._command = 0.0

    # ---- the actuator side --------------------------------------------------------------
    def effective_input(self, command: float) -> float:
        """DAQ command (V) -> the input the heater sees, in DAQ volts (clamp, DAC, amplifier)."""
        p = self.params
        if p.stuck_input is not None:
            command = p.stuck_input
        if not math.isfinite(command):
            command = 0.0  # a real DAC cannot output NaN; the driver refuses it before this
        u = min(max(command, 0.0), DAQ_OUTPUT_MAX_V)
        if p.quantize:
            u = round(u * 1000.0) / 1000.0
        return min(u * p.amplifier_gain, p.trainer_input_max) / p.amplifier_gain

    def set_input(self, command: float) -> None:
        """Hold ``command`` (DAQ output volts) from now on, like a DAC write."""
        self._command = float(command)
        u = self.effective_input(self._command)
        if u != self._s.inputs[-1][1]:
            self._s.inputs.append((self._s.time, u))

    @property
    def command(self) -> float:
        return self._command

    # ---- the physics ---------------------------------------------------------------------
    def steady_state_rise(self, u: float) -> float:
        return self._gain * float(self._rise(u))

    def time_constant(self, u: float) -> float:
        return self._tau_scale * float(self._tau(u))

    def steady_state_temperature(self, command: float) -> float:
        """Temperature the sensor settles at for a held DAQ command (degC)."""
        rise = self.steady_state_rise(self.effective_input(command))
        return self.params.ambient_temperature + rise

    def _advance_const(self, u: float, dt: float) -> None:
        """Exact solution of the two cascaded lags over ``dt`` with the input held at ``u``."""
        if dt <= 0:
            return
        s, ts = self._s, self.params.sensor_lag
        target = self.params.ambient_temperature + self.steady_state_rise(u)
        tau = self.time_constant(u)
        a = s.heater - target
        ex, es = math.exp(-dt / tau), math.exp(-dt / ts)
        if abs(tau - ts) < 1e-9:
            sensor = target + (s.sensor - target + a * dt / tau) * es
        else:
            c = a * tau / (tau - ts)
            sensor = target + c * ex + (s.sensor - target - c) * es
        s.heater = target + a * ex
        s.sensor = sensor

    def step(self, dt: float) -> None:
        """Advance ``dt`` seconds with the input set by :meth:`set_input`, delay included."""
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt must be a positive finite number of seconds, got {dt!r}")
        s, theta = self._s, self.params.transport_delay
        t0, t1 = s.time - theta, s.time + dt - theta  # window of (delayed) input times
        inputs = s.inputs
        while len(inputs) > 1 and inputs[1][0] <= t0:
            inputs.popleft()
        t = t0
        for i, (_, u) in enumerate(inputs):
            end = inputs[i + 1][0] if i + 1 < len(inputs) else math.inf
            seg_end = min(end, t1)
            if seg_end > t:
                self._advance_const(u, seg_end - t)
                t = seg_end
            if t >= t1:
                break
        s.time += dt

    # ---- the measurement chain -----------------------------------------------------------
    @property
    def time(self) -> float:
        return self._s.time

    @property
    def temperature(self) -> float:
        """True air temperature at the sensor (degC), before the measurement chain."""
        return self._s.sensor

    def signal_for_temperature(self, temperature: float) -> float:
        """Noise-free measured signal (V) for a sensor temperature: eq. (1) inverted.

        Closed form for a cubic (:func:`calibration_inverse`); Newton's method otherwise.
        """
        return self._inverse(temperature)

    def noise_std(self) -> float:
        p = self.params
        above = max(0.0, self.temperature - p.ambient_temperature)
        return p.noise_base + p.noise_per_degree * above

    def measure(self) -> float:
        """One reading of the measured signal (V), as the DAQ's analog input returns it."""
        v = self.signal_for_temperature(self.temperature)
        sigma = self.noise_std()
        if sigma > 0:
            v += sigma * float(self._rng.standard_normal())
        if self.params.quantize:
            counts = min(max(round(v * ADC_MAX_COUNT / ADC_FULL_SCALE_V), -ADC_MAX_COUNT - 1),
                         ADC_MAX_COUNT)
            v = counts * ADC_FULL_SCALE_V / ADC_MAX_COUNT
        return v


def plant_with(**overrides) -> PT326Plant:
    """A plant with some parameters changed, e.g. ``plant_with(sensor_position=3, seed=1)``."""
    seed = overrides.pop("seed", 0)
    initial = overrides.pop("initial_temperature", None)
    return PT326Plant(replace(PlantParams(), **overrides), seed=seed, initial_temperature=initial)


def invert_by_newton(coefficients, temperature: float) -> float:
    """V with T(V) = ``temperature`` by Newton's method from a linear guess (the reference the
    closed form is tested against; the inverse for a calibration that is not a cubic).

    A strictly increasing calibration (eq. 1: its derivative has no real root) converges in a
    few steps over and beyond the measured range.
    """
    cal = np.poly1d(coefficients)
    guess = (temperature - cal.coeffs[-1]) / cal.coeffs[-2]
    return float(newton(lambda v: cal(v) - temperature, guess, fprime=cal.deriv(), tol=1e-12,
                        maxiter=100))


def calibration_inverse(coefficients) -> Callable[[float], float]:
    """T -> V for the calibration T(V) (highest power first), as a function of one float.

    For a cubic a V^3 + b V^2 + c V + d with a > 0 and b^2 < 3ac (strictly increasing, as eq. 1
    is: one real root for every T), the real root in closed form: with V = t - b/(3a) the cubic
    becomes t^3 + p t + q = 0 with p = (3ac - b^2)/(3a^2) > 0, whose one real root is
    t = -2 sqrt(p/3) sinh(asinh(3q/(2p) sqrt(3/p)) / 3) (the hyperbolic form of Cardano's
    formula, which avoids Cardano's cancellation of two cube roots near t = 0). One Newton step
    on the result brings it to rounding level. About 2 us a call, against about 90 us for
    scipy's Newton; equal to it within 1e-9 V over the range (test/test_plant.py).
    Anything else (a line, a higher degree, a cubic that is not monotone): Newton's method.
    """
    c = [float(v) for v in coefficients]
    while len(c) > 1 and c[0] == 0.0:
        c = c[1:]
    if len(c) == 2:
        slope, offset = c
        return lambda temperature: (temperature - offset) / slope
    if len(c) != 4 or not (c[0] > 0 and c[1] * c[1] < 3 * c[0] * c[2]):
        return lambda temperature: invert_by_newton(c, temperature)
    a, b, cc, d = c
    shift = b / (3 * a)
    p = (3 * a * cc - b * b) / (3 * a * a)
    k = 2 * math.sqrt(p / 3)
    scale = 1.5 / p * math.sqrt(3 / p)
    q0 = (2 * b ** 3 - 9 * a * b * cc + 27 * a * a * d) / (27 * a ** 3)
    asinh, sinh = math.asinh, math.sinh

    def inverse(temperature: float) -> float:
        q = q0 - temperature / a
        v = -k * sinh(asinh(scale * q) / 3) - shift
        f = ((a * v + b) * v + cc) * v + d - temperature  # one Newton step: rounding level
        return v - f / ((3 * a * v + 2 * b) * v + cc)

    return inverse
