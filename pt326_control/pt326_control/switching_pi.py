"""The paper's switching PI controller (eq. 3), discretised by the bilinear (Tustin) rule.

Plain Python; no ROS. One :class:`SwitchingPI` holds one PI law per input region and picks the
law by the region of the *previous* actuator value, as in the paper's Fig. 6::

    region I   : u[k-1] <  b1
    region II  : b1 <= u[k-1] < b2
    region III : u[k-1] >= b2

with a hysteresis band ``h``: the region changes only once ``u[k-1]`` is ``h`` past a bound, so
noise on the actuator cannot chatter between two laws.

Each law is C_i(s) = Kp_i + Ki_i / s. Tustin at sample time Ts gives
C_i(z) = Kp_i + Ki_i Ts/2 (z + 1)/(z - 1). Two implementations of that transfer function:

``form="anti_windup"`` (default), positional, integrator kept as its own state in output volts::

    I[k] = I[k-1] + Ki Ts/2 (e[k] + e[k-1])        (Tustin integrator)
    v[k] = Kp e[k] + I[k]                          (unsaturated output)
    u[k] = clamp(v[k], u_min, u_max)
    if v[k] != u[k] and e[k] pushes v[k] further out:  I[k] = I[k-1]
    I[k] = clamp(I[k], u_min, u_max)

  *Feedforward* (optional, ``feedforward_temperatures`` / ``feedforward_inputs``): a static
  map r -> u_ff(r), the input that holds temperature r (from the staircase of the
  identification: the step levels and where each settled), piecewise linear, extrapolated at
  the ends. When the setpoint changes the integrator is preset by the map,
  I += u_ff(r_new) - u_ff(r_old) (the first setpoint: from the measured temperature), so after
  a saturated rise the output lands on the input the new setpoint needs instead of the old
  one; the integrator then only carries the model's error.

  *Derivative on the measurement* (optional, ``derivative_time`` Td > 0): the proportional
  path sees the measurement predicted Td ahead, y + Td dy/dt, with dy/dt the backward
  difference through a first-order filter (``derivative_filter`` Tf, exact at Ts):
  d[k] = a d[k-1] + (1 - a)(y[k] - y[k-1])/Ts, a = exp(-Ts/Tf), and
  v[k] = Kp (e[k] - Td d[k]) + I[k]. It brakes a fast rise or fall before the sensor's air-path
  lag lets the temperature overshoot; it acts on y only, so a setpoint step gives no kick, and
  with Td = 0 (the default) the law is exactly the paper's PI.

  *Anti-windup* by conditional integration: the integrator stops while the output is clamped
  and the error would drive it further into the clamp, and it never leaves the output range,
  so it holds the last useful input through a long saturated rise instead of winding up (or,
  as in the velocity form, down).

  *Bumpless switching*: on a change of region (or of gains at run time) the integrator is
  re-initialised so that the new law starts from exactly the output the old law would have
  given at that sample, I = u_old - Kp_new e[k]; while the old law is clamped, the integrator
  moves only as far as needed to keep the new law clamped too (it is not thrown away for a
  proportional difference the clamp hides). The actuator does not jump, and the new Ki acts
  from there on. Because I is stored in volts, a new Ki never jumps the output.

``form="paper"``, the literal incremental (velocity) difference equation of eq. (3)::

    u[k] = clamp(u[k-1] + (Kp + Ki Ts/2) e[k] + (Ki Ts/2 - Kp) e[k-1])

  kept for comparison: with a clamped output it discards the proportional excess while
  saturated, so after a large step it falls far below the input the plant needs and rises
  slowly.

Both forms equal ``control.c2d(Kp + Ki/s, Ts, 'tustin')`` while unsaturated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

from scipy.interpolate import interp1d

FORMS = ("anti_windup", "paper")
#: The paper's staircase (section III) as a steady-state map: 0, 1, 2, 3 V held -> 29.6, 39.5,
#: 48.7, 59.0 degC (the end of each 60 s step).
PAPER_FEEDFORWARD = ((29.6, 39.5, 48.7, 59.0), (0.0, 1.0, 2.0, 3.0))
#: Recommended derivative on the measurement, a little under the plant's air-path lag plus
#: delay (0.39 s): it removes most of the overshoot fast steps get from that lag
#: (bench/control_quality.py). The core's default is 0, the paper's PI.
RECOMMENDED_DERIVATIVE_TIME = 0.2


class ConfigError(ValueError):
    """A controller configuration that cannot be used; the message says why."""


@dataclass(frozen=True)
class SwitchingPIConfig:
    """Everything that defines the controller. Defaults: the paper's eq. (3)."""

    kp: tuple[float, ...] = (1.3, 1.5, 1.8)
    ki: tuple[float, ...] = (0.11, 0.13, 0.12)
    region_bounds: tuple[float, ...] = (1.0, 2.0)
    output_min: float = 0.0
    output_max: float = 4.095
    sample_time: float = 0.1
    hysteresis: float = 0.05
    form: str = "anti_windup"
    feedforward_temperatures: tuple[float, ...] = ()
    feedforward_inputs: tuple[float, ...] = ()
    derivative_time: float = 0.0
    derivative_filter: float = 0.3

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "region_bounds", "feedforward_temperatures",
                     "feedforward_inputs"):
            object.__setattr__(self, name, tuple(float(v) for v in getattr(self, name)))
        reason = self.problem()
        if reason:
            raise ConfigError(reason)

    def problem(self) -> str | None:
        """Why this configuration is unusable, or None."""
        numbers = [*self.kp, *self.ki, *self.region_bounds, self.output_min, self.output_max,
                   self.sample_time, self.hysteresis, *self.feedforward_temperatures,
                   *self.feedforward_inputs, self.derivative_time, self.derivative_filter]
        if not all(math.isfinite(v) for v in numbers):
            return "all gains, bounds, limits and times must be finite numbers"
        if not self.kp:
            return "kp must hold at least one gain"
        if len(self.ki) != len(self.kp):
            return f"kp and ki must have the same length (got {len(self.kp)} and {len(self.ki)})"
        if len(self.region_bounds) != len(self.kp) - 1:
            return (f"region_bounds must have one entry fewer than the gains "
                    f"({len(self.kp)} regions need {len(self.kp) - 1} bounds, "
                    f"got {len(self.region_bounds)})")
        if any(v < 0 for v in (*self.kp, *self.ki)):
            return "gains must not be negative"
        b = self.region_bounds
        if any(y <= x for x, y in zip(b, b[1:])):
            return f"region_bounds must be strictly increasing, got {list(b)}"
        if self.output_max <= self.output_min:
            return (f"output limits inverted: output_min {self.output_min} must be below "
                    f"output_max {self.output_max}")
        if self.sample_time <= 0:
            return "sample_time must be positive"
        if self.hysteresis < 0:
            return "hysteresis must not be negative"
        if self.derivative_time < 0 or self.derivative_filter < 0:
            return "derivative_time and derivative_filter must not be negative"
        if b and 2 * self.hysteresis >= min([y - x for x, y in zip(b, b[1:])] or [math.inf]):
            return "hysteresis must be less than half the distance between region bounds"
        if self.form not in FORMS:
            return f"form must be one of {', '.join(FORMS)}, got {self.form!r}"
        ft, fu = self.feedforward_temperatures, self.feedforward_inputs
        if len(ft) != len(fu):
            return (f"feedforward_temperatures and feedforward_inputs must have the same "
                    f"length (got {len(ft)} and {len(fu)})")
        if len(ft) == 1:
            return "a feedforward map needs at least two points (or none)"
        if any(b <= a for a, b in zip(ft, ft[1:])):
            return "feedforward_temperatures must be strictly increasing"
        if any(b < a for a, b in zip(fu, fu[1:])):
            return "feedforward_inputs must not decrease as the temperature rises"
        if fu and (min(fu) < self.output_min or max(fu) > self.output_max):
            return "feedforward_inputs must lie within the output limits"
        return None

    def feedforward(self, temperature: float) -> float | None:
        """u_ff(temperature) within the output limits, or None without a map."""
        if not self.feedforward_temperatures:
            return None
        u = float(interp1d(self.feedforward_temperatures, self.feedforward_inputs,
                           fill_value="extrapolate")(temperature))
        return min(max(u, self.output_min), self.output_max)

    @property
    def regions(self) -> int:
        return len(self.kp)

    def with_changes(self, **changes) -> "SwitchingPIConfig":
        """A new validated config; raises :class:`ConfigError` with the reason if it is bad."""
        return replace(self, **changes)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))


@dataclass(frozen=True)
class ControlStep:
    """What one controller update computed."""

    output: float  # u[k], volts, within the limits
    region: int  # index of the law used, 0 = region I
    error: float  # e[k] = setpoint - measurement
    proportional: float  # Kp (e[k] - Td d[k]) (anti_windup form; 0 for the paper form)
    integral: float  # I[k] after anti-windup (anti_windup form; u[k] for the paper form)
    unsaturated: float  # v[k] before the clamp
    switched: bool  # the region changed at this sample


def bumpless_integral(integral: float, error: float, kp_old: float, kp_new: float,
                      lo: float, hi: float) -> float:
    """The integrator for which the new law's clamped output equals the old law's, as close
    to the present integrator as possible."""
    u_old = min(max(kp_old * error + integral, lo), hi)
    if lo < u_old < hi:
        return u_old - kp_new * error
    if u_old >= hi:
        return max(integral, hi - kp_new * error)
    return min(integral, lo - kp_new * error)


def region_of(u: float, bounds: tuple[float, ...], current: int, hysteresis: float) -> int:
    """The region for a previous actuator value ``u``, moving from ``current`` only once ``u``
    is more than ``hysteresis`` past a bound."""
    region = current
    while region < len(bounds) and u >= bounds[region] + hysteresis:
        region += 1
    while region > 0 and u < bounds[region - 1] - hysteresis:
        region -= 1
    return region


class SwitchingPI:
    """Switching PI law; call :meth:`update` once per sample."""

    def __init__(self, config: SwitchingPIConfig | None = None) -> None:
        self.config = config or SwitchingPIConfig()
        self.reset()

    def reset(self, output: float = 0.0) -> None:
        """Start again from ``output`` volts (clamped), no stored error, region of that output."""
        c = self.config
        u = min(max(float(output), c.output_min), c.output_max)
        self._u = u
        self._integral = u
        self._e_prev: float | None = None
        self._setpoint: float | None = None
        self._y_prev: float | None = None
        self._slope = 0.0  # filtered dy/dt (degC/s)
        self._ep_prev: float | None = None  # the P path's last error (e - Td dy/dt)
        self._region = region_of(u, c.region_bounds, 0, 0.0)

    def forget_history(self) -> None:
        """After a gap in the samples: no derivative across the gap, no stale previous error
        (the integrator, the setpoint and the region stay)."""
        self._y_prev, self._slope, self._e_prev, self._ep_prev = None, 0.0, None, None

    @property
    def output(self) -> float:
        return self._u

    @property
    def region(self) -> int:
        return self._region

    def _filtered_slope(self, y: float) -> float:
        """d[k]: the measurement's slope through the derivative filter (0 without Td)."""
        c = self.config
        if c.derivative_time <= 0 or self._y_prev is None:
            return 0.0
        a = math.exp(-c.sample_time / c.derivative_filter) if c.derivative_filter > 0 else 0.0
        self._slope = a * self._slope + (1 - a) * (y - self._y_prev) / c.sample_time
        return self._slope

    def reconfigure(self, config: SwitchingPIConfig) -> None:
        """Take new gains/bounds/limits at run time without a jump of the actuator."""
        old = self.config
        self.config = config
        if self._ep_prev is not None and config.form == "anti_windup":
            region = min(self._region, config.regions - 1)
            self._integral = bumpless_integral(
                self._integral, self._ep_prev, old.kp[min(self._region, old.regions - 1)],
                config.kp[region], config.output_min, config.output_max)
        self._region = min(self._region, config.regions - 1)
        self._u = min(max(self._u, config.output_min), config.output_max)

    def update(self, setpoint: float, measurement: float,
               applied: float | None = None) -> ControlStep:
        """One sample of the law. Non-finite inputs raise ValueError and change nothing.

        ``applied``: the actuator value the bench really held over the last sample, when known
        (the driver's ``applied_command``). It is the "previous actuator value" the region is
        chosen by, and when it differs from this law's last output (the driver's watchdog,
        trip or limits cut it) the integrator does not move, so nothing winds up while the
        heater is held off.
        """
        if not (math.isfinite(setpoint) and math.isfinite(measurement)):
            raise ValueError(f"refusing non-finite input (setpoint={setpoint!r}, "
                             f"measurement={measurement!r}); controller state unchanged")
        c = self.config
        limited = False
        if applied is not None and math.isfinite(applied):
            limited = abs(applied - self._u) > 1e-3
            self._u = min(max(applied, c.output_min), c.output_max)
        e = setpoint - measurement
        e_prev = 0.0 if self._e_prev is None else self._e_prev  # from rest, as c2d assumes
        old_region = self._region
        region = region_of(self._u, c.region_bounds, old_region, c.hysteresis)
        kp, ki, ts = c.kp[region], c.ki[region], c.sample_time
        if c.form == "paper":
            v = self._u + (kp + ki * ts / 2) * e + (ki * ts / 2 - kp) * e_prev
            u = min(max(v, c.output_min), c.output_max)
            p_term, integral = 0.0, u
        else:
            slope = self._filtered_slope(measurement)
            e_p = e - c.derivative_time * slope  # the error against the predicted measurement
            held = self._integral
            if setpoint != self._setpoint and c.feedforward_temperatures:
                before = measurement if self._setpoint is None else self._setpoint
                held += c.feedforward(setpoint) - c.feedforward(before)
            if region != old_region:  # bumpless: the new law continues the old one's output
                held = bumpless_integral(held, e_p, c.kp[old_region], kp, c.output_min,
                                         c.output_max)
            integral = held + ki * ts / 2 * (e + e_prev)
            p_term = kp * e_p
            v = p_term + integral
            u = min(max(v, c.output_min), c.output_max)
            if limited or (v != u and (v - u) * e > 0):  # held off by the bench, or clamped
                integral = held                          # with the error pushing further out
            integral = min(max(integral, c.output_min), c.output_max)
            self._ep_prev = e_p
        self._u, self._integral, self._e_prev, self._region = u, integral, e, region
        self._setpoint, self._y_prev = setpoint, measurement
        return ControlStep(output=u, region=region, error=e, proportional=p_term,
                           integral=integral, unsaturated=v, switched=region != old_region)
