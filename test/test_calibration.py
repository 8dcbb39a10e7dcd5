"""Eq. (1): measured signal -> temperature, and the checks on a calibration."""

import math

import numpy as np
import pytest

from pt326_driver.bench.calibration import Calibration, CalibrationError, is_increasing


def test_eq1_at_the_points_of_table1(table1):
    volts, temps = table1
    cal = Calibration()
    got = np.array([cal.temperature(v) for v in volts])
    # eq. (1) is the least-squares cubic through Table 1: the paper calls its error small
    assert np.max(np.abs(got - temps)) < 1.6
    assert np.sqrt(np.mean((got - temps) ** 2)) < 1.0
    # and it is the least-squares cubic: the fit reproduces the paper's coefficients
    assert np.allclose(np.polyfit(volts, temps, 3), cal.coefficients, atol=5e-4)


def test_eq1_values():
    cal = Calibration()
    assert cal.temperature(0.0) == pytest.approx(38.1792)
    assert cal.temperature(1.0) == pytest.approx(0.072 - 0.3033 + 2.2459 + 38.1792)


def test_eq1_is_increasing_over_the_measured_range():
    assert is_increasing(Calibration().coefficients, -3.0, 8.0)


@pytest.mark.parametrize("v", [math.nan, math.inf, -math.inf])
def test_non_finite_voltage_is_refused(v):
    with pytest.raises(ValueError):
        Calibration().temperature(v)


def test_range_check():
    cal = Calibration()
    assert cal.in_range(-3.0) and cal.in_range(8.0) and not cal.in_range(8.5)


@pytest.mark.parametrize("coefficients,signal_range,reason", [
    ((1.0,), (-3.0, 8.0), "at least 2"),
    ((0.072, math.nan, 2.2, 38.0), (-3.0, 8.0), "finite"),
    ((0.072, -0.3033, 2.2459, 38.1792), (8.0, -3.0), "inverted"),
    ((-1.0, 0.0, 1.0, 30.0), (-3.0, 8.0), "not strictly increasing"),
    ((0.0, -2.0, 40.0), (-3.0, 8.0), "not strictly increasing"),
])
def test_bad_calibrations_are_refused(coefficients, signal_range, reason):
    with pytest.raises(CalibrationError, match=reason):
        Calibration(coefficients, signal_range)


def test_the_calibration_equals_numpys_polyval_bit_for_bit():
    cal = Calibration()
    grid = np.linspace(-3.5, 9.0, 5001)
    assert [cal.temperature(float(v)) for v in grid] == [
        float(np.polyval(cal.coefficients, v)) for v in grid]
