"""The simulated PT326 against the paper's numbers (section III, eq. 2) and its bench facts."""

import math

import numpy as np
import pytest

from pt326_sim.paper_check import first_order_fit, staircase
from pt326_sim.plant import (
    ADC_FULL_SCALE_V,
    ADC_MAX_COUNT,
    PT326Plant,
    calibration_inverse,
    invert_by_newton,
    plant_with,
)

TS = 0.1
EQ1 = np.poly1d((0.072, -0.3033, 2.2459, 38.1792))
EQ2 = {1: (9.5, 6.5), 2: (8.0, 15.0), 3: (10.0, 16.0)}  # region: (K degC/V, tau s)
PAPER_STEP_ENDS = {1: 39.5, 2: 48.7, 3: 59.0}


@pytest.fixture(scope="module")
def steps():
    return staircase(seed=3)


def test_starts_at_the_papers_initial_temperature(steps):
    assert abs(steps[0].mean() - 29.6) < 0.1


@pytest.mark.parametrize("region", [1, 2, 3])
def test_each_step_ends_within_1degC_of_the_paper(steps, region):
    end = steps[region][-10:].mean()
    assert abs(end - PAPER_STEP_ENDS[region]) < 1.0, end


@pytest.mark.parametrize("region", [1, 2, 3])
def test_first_order_fit_of_each_step_gives_eq2_within_10_percent(steps, region):
    y0 = steps[region - 1][-20:].mean()
    k, tau = first_order_fit(steps[region], y0)
    k_ref, tau_ref = EQ2[region]
    assert abs(k - k_ref) / k_ref < 0.10, k
    assert abs(tau - tau_ref) / tau_ref < 0.10, tau


def test_measured_signal_is_quantised_like_the_adc():
    plant = PT326Plant(seed=1)
    counts = np.array([plant.measure() for _ in range(50)]) * ADC_MAX_COUNT / ADC_FULL_SCALE_V
    assert np.allclose(counts, np.round(counts), atol=1e-9)


def test_measured_signal_inverts_eq1_without_noise():
    plant = plant_with(noise_base=0.0, noise_per_degree=0.0, quantize=False)
    for temp in (25.0, 29.6, 45.0, 70.0):
        assert EQ1(plant.signal_for_temperature(temp)) == pytest.approx(temp, abs=1e-9)
    assert EQ1(plant.measure()) == pytest.approx(29.6, abs=1e-9)


def test_closed_form_inverse_round_trips_and_equals_newton_over_the_range():
    """eq. (1)'s closed-form inverse: T(V(T)) = T and V(T(V)) = V over and beyond the measured
    signal range (-3..8 V), and the same V as Newton's method (the former measure()) to 1e-9 V,
    so the simulated runs are unchanged."""
    inverse = calibration_inverse(EQ1.coeffs)
    volts = np.linspace(-3.5, 9.0, 5001)
    temps = np.linspace(EQ1(-3.5), EQ1(9.0), 5001)
    assert max(abs(inverse(EQ1(v)) - v) for v in volts) <= 1e-9
    assert max(abs(EQ1(inverse(t)) - t) for t in temps) <= 1e-9
    assert max(abs(inverse(t) - invert_by_newton(EQ1.coeffs, t)) for t in temps) <= 1e-9
    plant = plant_with(noise_base=0.0, noise_per_degree=0.0, quantize=False)
    for t in (20.0, 29.6, 45.0, 70.0, 80.0):
        assert plant.signal_for_temperature(t) == pytest.approx(
            invert_by_newton(EQ1.coeffs, t), abs=1e-9)


def test_inverse_of_other_calibrations_falls_back_to_newton():
    line = calibration_inverse((2.0, 30.0))
    assert line(40.0) == pytest.approx(5.0)
    flat_point = (1.0, -3.0, 3.0, 39.0)  # (V - 1)^3 + 40: b^2 = 3ac, outside the closed form
    quartic = (0.001, 0.072, -0.3033, 2.2459, 38.1792)
    for coeffs, t in ((flat_point, 41.0), (quartic, 50.0)):
        v = calibration_inverse(coeffs)(t)
        assert np.polyval(coeffs, v) == pytest.approx(t, abs=1e-9)


def test_noise_grows_with_temperature():
    cold, hot = PT326Plant(seed=2), PT326Plant(seed=2, initial_temperature=60.0)
    hot.set_input(3.2)  # hold it hot
    sd_cold = np.std([EQ1(cold.measure()) for _ in range(2000)])
    sd_hot = np.std([EQ1(hot.measure()) for _ in range(2000)])
    assert sd_hot > 2 * sd_cold > 0


def test_noise_is_reproducible_with_a_seed():
    a = [PT326Plant(seed=7).measure() for _ in range(1)]
    b = [PT326Plant(seed=7).measure() for _ in range(1)]
    pa, pb = PT326Plant(seed=7), PT326Plant(seed=8)
    assert a == b
    assert [pa.measure() for _ in range(20)] != [pb.measure() for _ in range(20)]


def test_actuator_saturates():
    plant = PT326Plant()
    # the trainer input saturates at 13 V = 4.0 DAQ V; the DAQ itself at 4.095 V
    assert plant.effective_input(4.05) == pytest.approx(4.0)
    assert plant.effective_input(9.0) == pytest.approx(4.0)
    assert plant.effective_input(-1.0) == 0.0
    assert plant.effective_input(float("nan")) == 0.0
    assert plant.steady_state_temperature(4.095) == plant.steady_state_temperature(4.0)
    assert plant.steady_state_temperature(4.0) < 75.0


def test_dac_resolution_is_one_millivolt():
    plant = PT326Plant()
    assert plant.effective_input(1.23456) == pytest.approx(1.235)


def step_response(**overrides):
    plant = plant_with(noise_base=0.0, noise_per_degree=0.0, quantize=False, **overrides)
    plant.set_input(2.0)
    out = []
    for _ in range(600):
        plant.step(0.01)
        out.append(plant.temperature)
    return np.array(out)


def test_farther_sensor_positions_add_transport_delay():
    first_move = {}
    for pos in (1, 2, 3):
        y = step_response(sensor_position=pos)
        first_move[pos] = np.argmax(y > 29.6 + 1e-6) * 0.01
    assert first_move[1] == pytest.approx(0.09, abs=0.011)
    assert first_move[1] < first_move[2] < first_move[3]
    assert first_move[3] == pytest.approx(0.22, abs=0.011)


def test_more_air_flow_lowers_the_temperature_rise():
    nominal = PT326Plant().steady_state_temperature(2.0)
    open_throttle = plant_with(throttle_deg=80.0).steady_state_temperature(2.0)
    closed = plant_with(throttle_deg=20.0).steady_state_temperature(2.0)
    assert closed > nominal > open_throttle


def test_ambient_temperature_shifts_everything():
    assert plant_with(ambient_temperature=22.0).steady_state_temperature(1.0) == pytest.approx(
        PT326Plant().steady_state_temperature(1.0) - 7.6)


def test_stuck_heater_fault_ignores_the_command():
    plant = plant_with(stuck_input=4.0, noise_base=0.0, noise_per_degree=0.0)
    plant.set_input(0.0)
    for _ in range(1000):
        plant.step(TS)
    assert plant.temperature > 60.0


@pytest.mark.parametrize("bad", [dict(sensor_position=4), dict(throttle_deg=5.0),
                                 dict(ambient_temperature=math.nan), dict(sensor_lag=0.0),
                                 dict(noise_base=-1.0),
                                 dict(rise_points=((0.0, 0.0), (1.0, -1.0)))])
def test_bad_plant_parameters_are_refused(bad):
    with pytest.raises(ValueError):
        plant_with(**bad)


@pytest.mark.parametrize("dt", [0.0, -0.1, math.nan, math.inf])
def test_bad_time_steps_are_refused(dt):
    with pytest.raises(ValueError):
        PT326Plant().step(dt)


def test_step_length_does_not_change_the_trajectory():
    """Exact integration: ten steps of 10 ms end where one step of 100 ms does."""
    a, b = plant_with(noise_base=0.0), plant_with(noise_base=0.0)
    for p in (a, b):
        p.set_input(3.0)
    for _ in range(300):
        a.step(0.1)
        for _ in range(10):
            b.step(0.01)
    assert a.temperature == pytest.approx(b.temperature, abs=1e-9)


def test_the_plain_python_pchip_equals_scipys_bit_for_bit_inside_and_outside_the_points():
    from scipy.interpolate import PchipInterpolator

    from pt326_sim.plant import PlantParams, ScalarPiecewiseCubic

    for points in (PlantParams().rise_points, PlantParams().time_constant_points):
        u, y = zip(*points)
        reference = PchipInterpolator(u, y, extrapolate=True)
        fast = ScalarPiecewiseCubic(reference)
        grid = np.concatenate([np.linspace(-1.0, 5.0, 6001), np.asarray(u, dtype=float)])
        assert [fast(float(x)) for x in grid] == [float(reference(x)) for x in grid]

