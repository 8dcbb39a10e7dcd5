"""Measured signal (V) -> temperature (degC): the paper's eq. (1), or any fitted polynomial.

Plain Python; no ROS.  T = c0 V^n + ... + c(n-1) V + cn, coefficients highest power first
(numpy.polyval order); the paper's: 0.0720, -0.3033, 2.2459, 38.1792.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pt326_sim.facts import EQ1_COEFFICIENTS, MEASURED_SIGNAL_RANGE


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
        if not is_increasing(c, lo, hi):
            return (f"the calibration polynomial is not strictly increasing over "
                    f"{lo}..{hi} V, so a voltage would not map to one temperature")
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
