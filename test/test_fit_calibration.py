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
    assert refusal(v, t, 2) == (
        "the order-2 fit is not strictly increasing over 0..3 V (its slope is zero at "
        "V = 1.250), so a measured voltage would not map to one temperature; use a lower "
        "--order or check the table")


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


# ---- every refusal's bound, read on and beside it, and its message word for word ----------
LINE_V = [1.0, 2.0, 3.0, 4.0]
LINE_T = [40.0, 42.0, 44.0, 46.0]  # plausible over the sensor's whole -3..8 V


def test_the_order_is_a_whole_number_of_at_least_one():
    assert fit_calibration(LINE_V, LINE_T, order=1).order == 1
    for order in (0, 1.0, "1"):
        assert refusal(LINE_V, LINE_T, order) == (
            f"the order must be a whole number >= 1, got {order!r}")


def test_voltages_and_temperatures_come_in_pairs():
    assert refusal(LINE_V, LINE_T[:3], 1) == "4 voltages but 3 temperatures"


def test_a_non_finite_point_is_named_by_its_number_from_one():
    t = [30.0, float("nan"), 50.0, float("inf")]
    assert refusal(LINE_V, t, 1) == ("non-finite value in point(s) [2, 4]: every temperature "
                                     "and voltage must be a finite number")


@pytest.mark.parametrize("points,accepted", [(3, False), (4, True), (5, True)])
def test_an_order_two_fit_needs_four_points(points, accepted):
    v = np.linspace(1.0, 3.0, points)
    t = 40.0 + 3.0 * v + 0.1 * v ** 2  # rising and plausible over the sensor's -3..8 V
    if accepted:
        assert fit_calibration(v, t, order=2).order == 2
    else:
        assert refusal(v, t, 2) == ("too few points: an order-2 least-squares fit needs at "
                                    "least 4 points (one more than its 3 coefficients), got 3")


@pytest.mark.parametrize("v,accepted", [([1.0, 1.0, 2.0, 2.0], False),
                                        ([1.0, 1.0, 2.0, 3.0], True)])
def test_an_order_two_fit_needs_three_distinct_voltages(v, accepted):
    t = [40.0 + 3.0 * x + 0.1 * x ** 2 for x in v]
    if accepted:
        assert fit_calibration(v, t, order=2).order == 2
    else:
        assert refusal(v, t, 2) == "only 2 distinct voltages; an order-2 fit needs 3"


BEYOND = "values beyond any bench's: |V| must be at most 1000 V and |T| at most 10000 degC"


@pytest.mark.parametrize("top,accepted", [(np.nextafter(1e3, 0), True), (1e3, True),
                                          (np.nextafter(1e3, 2e3), False)])
def test_voltages_up_to_a_thousand_volts_are_plausible(top, accepted):
    v = [0.0, 1.0, 2.0, top]
    t = [40.0 + 0.05 * x for x in v]  # flat enough to stay in the plausible band up to top
    if accepted:
        fit_calibration(v, t, order=1)
    else:
        assert refusal(v, t, 1) == BEYOND
    if not accepted:  # |V|: a large negative voltage too
        assert refusal([-x for x in v], [-x for x in t], 1) == BEYOND


@pytest.mark.parametrize("top,accepted", [(np.nextafter(1e4, 0), True), (1e4, True),
                                          (np.nextafter(1e4, 2e4), False)])
def test_temperatures_up_to_ten_thousand_degrees_are_plausible(top, accepted):
    v, t = [0.0, 1.0, 2.0, 3.0], [0.0, 1.0, 2.0, top]
    if accepted:  # past the table's check, refused by the curve's plausible band instead
        message = refusal(v, t, 1)
        assert message != BEYOND and "outside the plausible" in message
    else:
        assert refusal(v, t, 1) == BEYOND


def test_a_given_signal_range_is_the_one_checked_and_kept():
    v = np.linspace(1.0, 3.0, 9)
    t = 40.0 + 2.0 * v - 0.1 * v ** 2  # rises over the sensor's -3..8 V, turns at 10 V
    assert fit_calibration(v, t, order=2).signal_range == (1.0, 3.0)
    assert fit_calibration(v, t, order=2, signal_range=(0.75, 4.0)).signal_range == (0.75, 4.0)
    with pytest.raises(CalibrationFitError, match=r"over -3\.\.12 V \(its slope is zero at "
                                                  r"V = 10\.000\)"):
        fit_calibration(v, t, order=2, signal_range=(-3.0, 12.0))


def test_a_curve_that_rises_over_its_table_but_not_over_the_sensor_range_is_refused():
    # increasing over the table's 0..1 V only: a calibration node would refuse it, so the fit
    # does too (it is checked over eq. (1)'s whole signal range as well)
    v = np.linspace(0.0, 1.0, 6)
    with pytest.raises(CalibrationFitError, match=r"not strictly increasing over -3\.0\.\.8\.0 V"):
        fit_calibration(v, 30.0 + (v + 1.0) ** 2, order=2)


@pytest.mark.parametrize("signal_range", [(2.0, 2.0), (2.0, 1.0), (float("nan"), 3.0),
                                          (1.0, float("inf"))])
def test_a_signal_range_must_be_two_finite_volts_low_below_high(signal_range):
    lo, hi = (float(x) for x in signal_range)
    with pytest.raises(CalibrationFitError) as caught:
        fit_calibration(LINE_V, LINE_T, order=1, signal_range=signal_range)
    assert str(caught.value) == (f"signal range must be two finite volts, low < high; got "
                                 f"{lo}..{hi}")
    fit_calibration(LINE_V, LINE_T, order=1, signal_range=(2.0, np.nextafter(2.0, 3.0)))
