"""``fit_calibration``'s refusal of a curve that is not strictly increasing names where it
stops rising: the voltage where its slope is zero when the slope has a real root in the
range, else the (negative) slope at the range's low end. Both cases, so that a real-root test
turned around (complex roots taken for real ones, real ones dropped) fails."""

import numpy as np
import pytest

from pt326_identification.calibration.fit_calibration import (
    CalibrationFitError,
    fit_calibration,
)


def refusal(v, t, order):
    with pytest.raises(CalibrationFitError) as caught:
        fit_calibration(v, t, order=order)
    return str(caught.value)


def test_a_curve_with_a_turning_point_in_range_is_refused_naming_that_voltage():
    v = np.linspace(0.0, 3.0, 13)
    t = 50.0 + 10.0 * (v - 1.25) ** 2  # falls to V = 1.25, then rises: slope 20 (V - 1.25)
    message = refusal(v, t, 2)
    assert "not strictly increasing over 0..3 V" in message
    assert "(its slope is zero at V = 1.250)" in message


def test_a_falling_curve_whose_slope_has_only_complex_roots_is_refused_with_its_slope():
    v = np.linspace(-1.0, 1.0, 9)
    t = 60.0 - (v ** 3 + 3.0 * v)  # slope -3 (V^2 + 1): roots +-1j, real part 0 in range
    message = refusal(v, t, 3)
    assert "slope is zero" not in message
    assert "(its slope at -1 V is -6)" in message


def test_a_falling_line_is_refused_with_its_slope():
    v = np.linspace(1.0, 5.0, 5)
    message = refusal(v, 80.0 - 2.0 * v, 1)
    assert "(its slope at 1 V is -2)" in message
