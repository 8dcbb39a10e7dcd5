"""Form ``positional``: the switching PI with its integrator as its own state, in volts.

Plain Python; no ROS. Per sample, with the law of the active region (``switching_pi.py``)::

    I[k] = I[k-1] + Ki Ts/2 (e[k] + e[k-1])        (Tustin integrator)
    v[k] = Kp e[k] + I[k]                          (unsaturated output)
    u[k] = clamp(v[k], u_min, u_max)
    if v[k] != u[k] and e[k] pushes v[k] further out:  I[k] = I[k-1]
    I[k] = clamp(I[k], u_min, u_max)

*Anti-windup* by conditional integration: the integrator stops while the output is clamped
and the error would drive it further into the clamp, and it never leaves the output range, so
it holds the last useful input through a long saturated rise instead of winding up.

*Bumpless switching*: on a change of region (or of gains at run time) the integrator is
re-initialised so that the new law starts from exactly the output the old law would have given
at that sample, I = u_old - Kp_new e[k]; while the old law is clamped, the integrator moves
only as far as needed to keep the new law clamped too. Because I is stored in volts, a new Ki
never jumps the output.

*Feedforward* (optional, ``feedforward_temperatures`` / ``feedforward_inputs``): a static map
r -> u_ff(r), the input that holds temperature r, piecewise linear, extrapolated at the ends.
When the setpoint changes the integrator is preset by the map, I += u_ff(r_new) - u_ff(r_old)
(the first setpoint: from the measured temperature), so after a saturated rise the output
lands on the input the new setpoint needs; the integrator then only carries the model's error.

*Derivative on the measurement* (optional, ``derivative_time`` Td > 0): the proportional path
sees the measurement predicted Td ahead, y + Td dy/dt, with dy/dt the backward difference
through a first-order filter (``derivative_filter`` Tf, exact at Ts):
d[k] = a d[k-1] + (1 - a)(y[k] - y[k-1])/Ts, a = exp(-Ts/Tf), and v[k] = Kp (e[k] - Td d[k])
+ I[k]. It acts on y only, so a setpoint step gives no kick; with Td = 0 the law is exactly
the paper's PI.

*The bench's applied value*: ``update(..., applied)`` takes the driver's ``applied_command``
as u[k-1] (the region is chosen by it), and while it differs from the law's last output (the
watchdog, a trip or tighter limits held the heater) the integrator does not move.
"""

from __future__ import annotations

import math

from pt326_control.controllers.base import check_finite
from pt326_control.controllers.switching_pi import (
    SwitchingLaw,
    SwitchingPIConfig,
    SwitchingPIStep,
    region_of,
)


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


class PositionalSwitchingPI(SwitchingLaw):
    """Switching PI, positional form; call :meth:`update` once per sample."""

    summary = ("the paper's three PI laws with the integrator in volts, "
               "anti-windup, setpoint feedforward and a derivative on the measurement")

    def reset(self, output: float = 0.0, error: float | None = None) -> None:
        super().reset(output, error)
        kp = self.config.kp[self._region]
        # with a previous error, the integrator that gives ``output`` from it (bumpless)
        self._integral = self.config.clamp(self._u - (0.0 if error is None else kp * error))
        self._setpoint: float | None = None
        self._y_prev: float | None = None
        self._slope = 0.0  # filtered dy/dt (degC/s)
        self._ep_prev: float | None = error  # the P path's last error (e - Td dy/dt)

    def forget_history(self) -> None:
        """No derivative across the gap, no stale previous error (the integrator, the
        setpoint and the region stay)."""
        super().forget_history()
        self._y_prev, self._slope, self._ep_prev = None, 0.0, None

    def reconfigure(self, config: SwitchingPIConfig) -> None:
        """New gains/bounds/limits at run time, the integrator moved so the output does not
        jump."""
        old = self.config
        if self._ep_prev is not None:
            region = min(self._region, config.regions - 1)
            self._integral = bumpless_integral(
                self._integral, self._ep_prev, old.kp[min(self._region, old.regions - 1)],
                config.kp[region], config.output_min, config.output_max)
        super().reconfigure(config)

    def _filtered_slope(self, y: float) -> float:
        """d[k]: the measurement's slope through the derivative filter (0 without Td)."""
        c = self.config
        if c.derivative_time <= 0 or self._y_prev is None:
            return 0.0
        a = math.exp(-c.sample_time / c.derivative_filter) if c.derivative_filter > 0 else 0.0
        self._slope = a * self._slope + (1 - a) * (y - self._y_prev) / c.sample_time
        return self._slope

    def _preset(self, setpoint: float, measurement: float) -> float:
        """The integrator before this sample's increment: the feedforward preset on a
        setpoint change."""
        c, held = self.config, self._integral
        if setpoint != self._setpoint and c.feedforward_temperatures:
            before = measurement if self._setpoint is None else self._setpoint
            held += c.feedforward(setpoint) - c.feedforward(before)
        return held

    def update(self, setpoint: float, measurement: float,
               applied: float | None = None) -> SwitchingPIStep:
        check_finite(setpoint, measurement)
        c = self.config
        limited = self._track_applied(applied)
        e = setpoint - measurement
        e_prev = 0.0 if self._e_prev is None else self._e_prev  # from rest, as c2d assumes
        old_region = self._region
        region = region_of(self._u, c.region_bounds, old_region, c.hysteresis)
        kp, ki, ts = c.kp[region], c.ki[region], c.sample_time
        e_p = e - c.derivative_time * self._filtered_slope(measurement)
        held = self._preset(setpoint, measurement)
        if region != old_region:  # bumpless: the new law continues the old one's output
            held = bumpless_integral(held, e_p, c.kp[old_region], kp, c.output_min,
                                     c.output_max)
        integral = held + ki * ts / 2 * (e + e_prev)
        p_term = kp * e_p
        v = p_term + integral
        u = c.clamp(v)
        if limited or (v != u and (v - u) * e > 0):  # held off by the bench, or clamped
            integral = held                          # with the error pushing further out
        integral = c.clamp(integral)
        self._ep_prev = e_p
        self._u, self._integral, self._e_prev, self._region = u, integral, e, region
        self._setpoint, self._y_prev = setpoint, measurement
        return SwitchingPIStep(output=u, region=region, error=e, proportional=p_term,
                               integral=integral, unsaturated=v, switched=region != old_region)
