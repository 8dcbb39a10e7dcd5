"""Measured signal (V) -> temperature (degC): the paper's eq. (1), or any fitted polynomial.

Plain Python; no ROS.  T = c0 V^n + ... + c(n-1) V + cn, coefficients highest power first
(numpy.polyval order); the paper's: 0.0720, -0.3033, 2.2459, 38.1792.

What a calibration must be, checked wherever one is made (the calibration node, the driver's
``calibration_coefficients``, ``fit_calibration``), so none can be changed into nonsense at run
time: the polynomial strictly increasing over the sensor's whole signal range
(``MEASURED_SIGNAL_RANGE``, -3..8 V, and the calibration's own ``signal_range`` if wider), and
that range mapped into :data:`PLAUSIBLE_TEMPERATURES` spanning at least
:data:`MINIMUM_SPAN_DEGC`. Eq. (1) maps -3..8 V to 26.8..73.6 degC; ``[1.0, 2.0]`` (T = V + 2)
maps it to -1..10 degC and is refused.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pt326_sim.facts import EQ1_COEFFICIENTS, MEASURED_SIGNAL_RANGE

#: Temperatures a calibration may give over the whole signal range (degC): the air of a blower
#: in a heated room is above freezing, and the PT326's heater (trip at most 80 degC) cannot
#: bring it near boiling.
PLAUSIBLE_TEMPERATURES = (0.0, 100.0)
#: Least temperature span over the whole signal range (degC): the heater moves the air by about
#: 30 degC (the paper's staircase, 29.6..59.0 degC); a curve flatter than this could not show it.
MINIMUM_SPAN_DEGC = 10.0
#: Voltages at which a change of calibration is reported (the old and new curves' temperatures).
REPORT_VOLTS = (-3.0, 0.0, 2.0, 4.0, 8.0)


class CalibrationError(ValueError):
    """Coefficients or a range that cannot serve as a calibration; the message says why."""


@dataclass(frozen=True)
class Calibration:
    coefficients: tuple[float, ...] = EQ1_COEFFICIENTS
    signal_range: tuple[float, float] = MEASURED_SIGNAL_RANGE

    def __post_init__(self) -> None:
        object.__setattr__(self, "coefficients", tuple(float(c) for c in self.coefficients))
        object.__setattr__(self, "signal_range", tuple(float(v) for v in self.signal_range))
        reason = self.problem()
        if reason:
            raise CalibrationError(reason)

    def problem(self) -> str | None:
        c, (lo, hi) = self.coefficients, self.signal_range
        if len(c) < 2:
            return "a calibration needs at least 2 coefficients (a line)"
        if not all(math.isfinite(v) for v in (*c, lo, hi)):
            return "calibration coefficients and range must be finite"
        if hi <= lo:
            return f"signal range inverted: {lo} must be below {hi}"
        lo, hi = min(lo, MEASURED_SIGNAL_RANGE[0]), max(hi, MEASURED_SIGNAL_RANGE[1])
        if not is_increasing(c, lo, hi):
            return (f"the calibration polynomial is not strictly increasing over "
                    f"{lo}..{hi} V, so a voltage would not map to one temperature")
        t_lo, t_hi = float(np.polyval(c, lo)), float(np.polyval(c, hi))
        low, high = PLAUSIBLE_TEMPERATURES
        if t_lo < low or t_hi > high:
            return (f"the calibration maps {lo}..{hi} V to {t_lo:.1f}..{t_hi:.1f} degC, "
                    f"outside the plausible {low:g}..{high:g} degC")
        if t_hi - t_lo < MINIMUM_SPAN_DEGC:
            return (f"the calibration maps {lo}..{hi} V to {t_lo:.1f}..{t_hi:.1f} degC, a span "
                    f"under {MINIMUM_SPAN_DEGC:g} degC: too flat for this sensor")
        return None

    def temperature(self, voltage: float) -> float:
        """Temperature for a measured signal; raises ValueError for a non-finite voltage."""
        if not math.isfinite(voltage):
            raise ValueError(f"non-finite measured signal {voltage!r}")
        t = 0.0  # Horner, in numpy.polyval's order of operations (the same value, ~20x faster)
        for c in self.coefficients:
            t = t * voltage + c
        return t

    def in_range(self, voltage: float) -> bool:
        lo, hi = self.signal_range
        return lo <= voltage <= hi


def is_increasing(coefficients, lo: float, hi: float) -> bool:
    """True if the polynomial is strictly increasing on [lo, hi]: its derivative is positive
    at ``lo`` and has no real root inside (exact for any degree)."""
    d = np.poly1d(coefficients).deriv()
    roots = np.atleast_1d(d.roots) if d.order > 0 else np.array([])
    inside = [r for r in roots if abs(r.imag) < 1e-9 and lo <= r.real <= hi]
    return d(lo) > 0 and not inside


def change_report(old: Calibration, new: Calibration, volts=REPORT_VOLTS) -> str:
    """One line: the old and the new curve's temperature at a few voltages."""
    points = ", ".join(f"{v:g} V {old.temperature(v):.1f} -> {new.temperature(v):.1f}"
                       for v in volts)
    return (f"calibration changed from {list(old.coefficients)} to {list(new.coefficients)}: "
            f"{points} degC")
