"""Where the goals are read: on the temperature the simulated unit's sensor really had.

The loop sees the noisy, quantised measurement; the goals (overshoot <= 1 %, settling and rise
against the noise-free minimum-time bound) are about what the air did. On the measurement the
noise itself reads as overshoot at a hot setpoint: these tests hold both halves of that.
"""

from dataclasses import replace

import numpy as np
import pytest
from scipy.ndimage import uniform_filter1d

from pt326_control.minimum_time import holding_input, minimum_time_bound
from pt326_control.setpoint_profile import SetpointProfile
from pt326_driver.bench.calibration import Calibration
from pt326_identification.tuning import twin_tuner as tt
from pt326_sim.facts import ADC_FULL_SCALE_V, ADC_MAX_COUNT
from pt326_sim.plant import PT326Plant
from pt326_sim.units import named_unit

PROFILE = SetpointProfile.from_steps((35.0, 45.0, 55.0), (40.0, 40.0, 60.0))


def test_the_sensed_temperature_is_the_measurement_without_its_noise():
    unit = named_unit("third").params
    values = tt.controller_values({}, {})
    run, sensed = tt.run_on(unit, values, PROFILE, None)  # noise off: the ADC's quantum only
    assert len(sensed) == len(run.t)
    quantum = ADC_FULL_SCALE_V / ADC_MAX_COUNT * 4.0  # a count (V) x dT/dV (< 4 degC/V here)
    assert np.max(np.abs(run.temperature - sensed)) <= quantum
    noisy, sensed_noisy = tt.run_on(unit, values, PROFILE, 3)
    assert np.std(noisy.temperature[-200:] - sensed_noisy[-200:]) > 0.05  # the noise, at 55


def test_at_a_hot_setpoint_the_noise_alone_reads_as_most_of_the_overshoot_allowed():
    """Held exactly at 55 degC, the third plant's measurement, smoothed as step_metrics
    smooths it (1 s), rises above its mean by most of 1 % of a 10 degC step."""
    unit = named_unit("third").params
    peaks = []
    for seed in (1, 2, 3):
        plant = PT326Plant(unit, seed=seed)
        quiet = PT326Plant(replace(unit, noise_base=0.0, noise_per_degree=0.0))
        plant.set_input(holding_input(quiet, 55.0))
        plant.step(1000.0)
        y = []
        for _ in range(1000):
            y.append(Calibration().temperature(plant.measure()))
            plant.step(0.1)
        y = np.asarray(y)
        peaks.append(float(uniform_filter1d(y, 10).max() - y.mean()) / 10.0 * 100.0)
    assert min(peaks) > 0.6


def test_the_goals_are_read_on_the_sensed_temperature():
    unit = named_unit("third").params
    values = tt.controller_values({}, {})
    bound = minimum_time_bound(unit, PROFILE)
    p = tt.predict(unit, values, PROFILE, bound, 3)
    run, sensed = tt.run_on(unit, values, PROFILE, 3)
    assert p.steps == tt.step_rows(run, PROFILE, bound, sensed)
    on_y = tt.step_rows(run, PROFILE, bound)
    assert on_y != p.steps
    # the same run, the same response: the measurement's overshoot is the larger, by noise
    assert on_y[2]["overshoot_pct"] > p.steps[2]["overshoot_pct"]
    assert on_y[2]["iae_degC_s"] == pytest.approx(p.steps[2]["iae_degC_s"], rel=0.05)
