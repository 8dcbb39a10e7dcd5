"""The calibration's edges (found by mutation testing, docs/mutation.md): what counts as
strictly increasing over the range, the smallest polynomial accepted, values stored as
floats, and each refusal's reason word for word."""

import math

import pytest

from pt326_driver.bench.calibration import (
    Calibration,
    CalibrationError,
    change_report,
    is_increasing,
)


def test_values_are_stored_as_tuples_of_floats():
    cal = Calibration([1, 40], [-3, 8])
    assert cal.coefficients == (1.0, 40.0) and type(cal.coefficients) is tuple
    assert cal.signal_range == (-3.0, 8.0) and type(cal.signal_range) is tuple
    assert all(type(v) is float for v in (*cal.coefficients, *cal.signal_range))


@pytest.mark.parametrize("coefficients", [(1.0, 40.0), (5.0, 25.0), (1e-3 + 10 / 11, 3.0)])
def test_a_line_steep_enough_within_the_band_is_a_calibration(coefficients):
    assert Calibration(coefficients).temperature(2.0) == pytest.approx(
        coefficients[0] * 2.0 + coefficients[1])


@pytest.mark.parametrize("coefficients,lo,hi,increasing", [
    ((-1 / 3, 0.0, 1.0, 0.0), 0.0, 2.0, False),  # slope 1 - v^2: positive at 0, zero at 1
    ((-1.0, 2.0, 0.0), 0.0, 2.0, False),         # a parabola's top inside the range
    ((-1.0, 2.0, 0.0), 0.0, 0.9, True),          # ... and outside it
    ((1 / 3, -1.0, 1.25, 0.0), 0.0, 2.0, True),  # slope (v - 1)^2 + 0.25: complex roots
    ((-1.0, 0.0, 3.0, 0.0), 0.0, 1.0, False),    # slope 3 - 3 v^2: zero at the top end
    ((1.0, 0.0, 0.0, 0.0), 0.0, 1.0, False),     # slope 3 v^2: zero at the bottom end
    ((2.0, 5.0), 0.0, 1.0, True),
    ((-2.0, 5.0), 0.0, 1.0, False),
])
def test_strictly_increasing_means_a_positive_slope_on_the_closed_range(
        coefficients, lo, hi, increasing):
    assert bool(is_increasing(coefficients, lo, hi)) is increasing


@pytest.mark.parametrize("coefficients,signal_range,reason", [
    ((1.0,), (-3.0, 8.0), "a calibration needs at least 2 coefficients (a line)"),
    ((1.0, math.nan), (-3.0, 8.0), "calibration coefficients and range must be finite"),
    ((1.0, 0.0), (2.0, 2.0), "signal range inverted: 2.0 must be below 2.0"),
    ((-1.0, 0.0), (0.0, 1.0), "the calibration polynomial is not strictly increasing over "
                              "-3.0..8.0 V, so a voltage would not map to one temperature"),
    # increasing over its own 0..1 V, not over the sensor's whole -3..8 V
    ((-1.0, 2.0, 40.0), (0.0, 1.0), "the calibration polynomial is not strictly increasing "
                                    "over -3.0..8.0 V, so a voltage would not map to one "
                                    "temperature"),
    ((1.0, 2.0), (-3.0, 8.0), "the calibration maps -3.0..8.0 V to -1.0..10.0 degC, outside "
                              "the plausible 0..100 degC"),
    ((6.0, 60.0), (-3.0, 8.0), "the calibration maps -3.0..8.0 V to 42.0..108.0 degC, "
                               "outside the plausible 0..100 degC"),
    ((0.5, 30.0), (-3.0, 8.0), "the calibration maps -3.0..8.0 V to 28.5..34.0 degC, a span "
                               "under 10 degC: too flat for this sensor"),
])
def test_each_refusal_says_why_word_for_word(coefficients, signal_range, reason):
    with pytest.raises(CalibrationError) as err:
        Calibration(coefficients, signal_range)
    assert str(err.value) == reason


def test_a_non_finite_voltage_is_refused_naming_it():
    with pytest.raises(ValueError) as err:
        Calibration().temperature(math.inf)
    assert str(err.value) == "non-finite measured signal inf"


def test_the_band_edges_are_inside():
    # T = (100/11) (V + 3): exactly 0..100 degC over -3..8 V
    Calibration((100 / 11, 300 / 11))
    with pytest.raises(CalibrationError, match="outside the plausible"):
        Calibration((100 / 11, 300 / 11 - 1e-6))
    Calibration((10 / 11, 3.0))  # a span of exactly 10 degC
    with pytest.raises(CalibrationError, match="too flat"):
        Calibration((10 / 11 - 1e-9, 3.0))


def test_eq1_offset_by_5_degc_is_a_calibration_the_old_rules_let_in_too():
    # plausible on its own: only the driver's cross-check can tell it is not this bench's
    Calibration((0.072, -0.3033, 2.2459, 38.1792 + 5.0))


def test_a_change_is_reported_with_both_curves_at_a_few_voltages():
    old = Calibration()
    new = Calibration((0.072, -0.3033, 2.2459, 43.1792))
    assert change_report(old, new) == (
        "calibration changed from [0.072, -0.3033, 2.2459, 38.1792] to "
        "[0.072, -0.3033, 2.2459, 43.1792]: -3 V 26.8 -> 31.8, 0 V 38.2 -> 43.2, "
        "2 V 42.0 -> 47.0, 4 V 46.9 -> 51.9, 8 V 73.6 -> 78.6 degC")
