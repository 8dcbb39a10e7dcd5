"""Whole-record output-error identification on data our simulator makes, and worse:

* a staircase whose steps are 1-2 time constants long (none settles) gives K and tau within
  5 % of the simulated PT326's own (its steady-state gains, its scheduled time constants);
* a plant with a fast mode and a slow creep is fitted >= 90 % by two lags in parallel, which
  wins, and FOPDT is flagged;
* a 50,000-sample record is fitted (how fast: bench/identification.py);
* the exact ZOH recursion (lfilter), the step superposition with the state carried, and the
  identified plant stepped sample by sample all give the same response.
"""

import numpy as np
import pytest

from pt326_identification.identification.input_steps import find_steps, region_of_level
from pt326_identification.identification.process_models import (
    FirstOrderModel,
    SecondOrderModel,
    TwoLagModel,
    simulate,
)
from pt326_identification.identification.recorded_data import RecordedData
from pt326_identification.identification.regional_models import identify_steps
from pt326_identification.identification.switched_response import StepEvent, switched_response
from pt326_identification.tuning.model_plant import IdentifiedPlant, RegionalModels
from pt326_sim.plant import PlantParams, PT326Plant

TS = 0.1


def pt326_staircase(levels, durations, seed=0):
    """The simulated PT326 under a held staircase, measured and calibrated as the graph does."""
    params = PlantParams()
    plant, calibration = PT326Plant(params, seed=seed), np.poly1d(params.calibration)
    u = np.concatenate([np.full(int(round(d / TS)), v) for v, d in zip(levels, durations)])
    y = np.empty(len(u))
    for k, uk in enumerate(u):
        y[k] = calibration(plant.measure())
        plant.set_input(uk)
        plant.step(TS)
    return plant, RecordedData(np.arange(len(u)) * TS, u, y, TS, "simulated", plant="pt326")


@pytest.fixture(scope="module")
def short_staircase():
    # 10 s in region I (tau 6.1 s: 1.6 tau), 25 s in II and III (tau 14.5, 15.4 s: 1.6-1.7 tau)
    plant, record = pt326_staircase((0.0, 1.0, 2.0, 3.0), (10.0, 10.0, 25.0, 25.0))
    return plant, identify_steps(record, (1.0, 2.0), ("fopdt", "sopdt"))


@pytest.mark.parametrize("structure", ["fopdt", "sopdt"])
def test_an_unsettled_staircase_gives_k_and_tau_within_5_percent(short_staircase, structure):
    plant, models = short_staircase
    assert [r.name for r in models.regions] == ["I", "II", "III"]
    for region in models.regions:
        (step,) = region.steps
        k_true = (plant.steady_state_temperature(step.after)
                  - plant.steady_state_temperature(step.before)) / step.amplitude
        tau_true = plant.time_constant(step.after)
        model = region.fits[structure].model
        assert any("had not settled" in n for n in region.notes), region.notes
        assert model.K == pytest.approx(k_true, rel=0.05), (region.name, model, k_true)
        assert model.slowest_time_constant == pytest.approx(tau_true, rel=0.05), (
            region.name, model, tau_true)


def test_the_sensor_lag_shows_as_the_second_lag(short_staircase):
    _, models = short_staircase
    for region in models.regions:  # the simulated bench's air-path lag is 0.3 s
        assert 0.2 < region.fits["sopdt"].model.tau2 < 0.4


def two_mode_record(seed=1):
    """An air heater: 85 % of the gain through a 0.7 s lag, 15 % through a 30 s creep (the
    tube walls), 0.2 s dead time, noise; an up-and-down staircase."""
    truth = TwoLagModel(0.85 * 5.0, 0.7, 0.15 * 5.0, 30.0, 0.2)
    u = np.repeat([0.0, 1.0, 3.0, 2.0, 4.0, 1.0, 2.5], 400)  # 40 s per level
    y = simulate(truth, u, TS, 0.0, 25.0) + np.random.default_rng(seed).normal(0, 0.05, len(u))
    return truth, RecordedData(np.arange(len(u)) * TS, u, y, TS, "two modes")


def test_a_two_mode_plant_is_fitted_by_two_parallel_lags_and_fopdt_is_flagged():
    truth, record = two_mode_record()
    models = identify_steps(record, (), ("fo", "fopdt", "sopdt", "parallel"))
    (region,) = models.regions
    assert models.chosen == "parallel", models.why
    assert "parallel wins" in models.why
    best = region.fits["parallel"]
    assert best.fit_percent >= 90.0
    assert region.fits["fopdt"].fit_percent < best.fit_percent - 5
    assert any("FOPDT fits" in w for w in region.warnings), region.warnings
    m = best.model
    assert m.tau_fast == pytest.approx(0.7, rel=0.1) and m.tau_slow == pytest.approx(30, rel=0.1)
    assert m.K == pytest.approx(truth.K, rel=0.03)
    for name in ("K_fast", "tau_fast", "K_slow", "tau_slow", "theta"):
        assert 0 < best.std_errors[name] < 0.1 * max(abs(getattr(m, name)), 0.2), name


def test_a_50000_sample_record_fits():
    truth = FirstOrderModel(5.75, 100.0, 0.5)
    n = 50_000
    u = np.where(np.arange(n) >= 100, 8.0, 7.0)
    ts = 0.01
    y = simulate(truth, u, ts, 7.0, 11.8) + np.random.default_rng(2).normal(0, 0.01, n)
    record = RecordedData(np.arange(n) * ts, u, y, ts, "long")
    models = identify_steps(record, (), ("fopdt",))
    model = models.regions[0].fits["fopdt"].model
    assert model.K == pytest.approx(5.75, rel=0.01) and model.tau == pytest.approx(100, rel=0.02)
    assert model.theta == pytest.approx(0.5, abs=0.05)


@pytest.mark.parametrize("model", [FirstOrderModel(9.5, 6.5, 0.37),
                                   SecondOrderModel(8.0, 15.0, 0.3, 0.12),
                                   SecondOrderModel(2.0, 3.0, 3.0, 0.15),  # double pole
                                   TwoLagModel(4.0, 0.7, 1.0, 30.0, 0.25)])
def test_lfilter_recursion_superposition_and_plant_agree(model):
    u = np.repeat([0.0, 1.0, 2.0, 3.0, 2.0, 0.5], 150)
    by_lfilter = simulate(model, u, TS, 0.0, 20.0)
    steps = find_steps(u)
    events = [StepEvent(s.index * TS, s.amplitude, 0) for s in steps]
    by_steps = switched_response([model], events, np.arange(len(u)) * TS, 20.0)
    plant = IdentifiedPlant(RegionalModels((model,), (), 0.0, 20.0))
    by_plant = []
    for uk in u:
        by_plant.append(plant.measure())
        plant.set_input(uk)
        plant.step(TS)
    assert np.allclose(by_lfilter, by_steps, atol=1e-9)
    assert np.allclose(by_plant, by_steps, atol=1e-9)


def test_the_identified_plant_switches_regions_with_the_state_carried():
    models = (FirstOrderModel(9.5, 6.5, 0.3), FirstOrderModel(8.0, 15.0, 0.3),
              FirstOrderModel(10.0, 16.0, 0.3))
    regional = RegionalModels(models, (1.0, 2.0), 0.0, 29.6)
    assert regional.steady_output(3.0) == pytest.approx(29.6 + 9.5 + 8.0 + 10.0)
    assert regional.steady_input(29.6 + 9.5 + 4.0, 0.0, 4.095) == pytest.approx(1.5)
    u = np.repeat([0.0, 1.0, 2.0, 3.0], 150)  # 15 s each: nothing settles
    plant = IdentifiedPlant(regional)
    y = []
    for uk in u:
        y.append(plant.temperature)
        plant.set_input(uk)
        plant.step(TS)
    steps = find_steps(u)
    events = [StepEvent(s.index * TS, s.amplitude, region_of_level(s.mid_level, (1.0, 2.0)))
              for s in steps]
    assert np.allclose(y, switched_response(models, events, np.arange(len(u)) * TS, 29.6),
                       atol=1e-9)
