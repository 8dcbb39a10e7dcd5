"""Commissioning's identification: the heater model family, the designed experiment, the fit
with standard errors, what the laws and the twin get from it, and the whiteness note."""

from dataclasses import replace

import numpy as np
import pytest

from pt326_control.controllers.predictive_config import PredictiveConfig
from pt326_control.setpoint_profile import SetpointProfile
from pt326_driver.bench.backends.simulated import SimulatedBackend
from pt326_identification.commissioning.experiment import (
    paper_prior,
    run_identification_experiment,
)
from pt326_identification.commissioning.open_loop import run_schedule
from pt326_identification.identification.experiment_design import design_experiment
from pt326_identification.identification.fit_statistics import whiteness_test
from pt326_identification.identification.heater_derived import (
    predictive_parameters,
    region_models,
    twin_params,
)
from pt326_identification.identification.heater_fit import fit_heater_model
from pt326_identification.identification.heater_model import model_of_plant
from pt326_identification.identification.recorded_data import RecordedData
from pt326_identification.identification.regional_models import identify_steps
from pt326_sim.plant import PlantParams, PT326Plant
from pt326_sim.plant_file import read_plant_file, write_plant_file
from pt326_sim.units import named_unit, unit_family

TS = 0.1
LIMIT = 70.0  # the driver's trip 75 degC less its reset margin 5
#: a hot unit: warm room, strong heater, little air: 4 V would settle near 89 degC
HOT = replace(PlantParams(), ambient_temperature=35.0, throttle_deg=30.0,
              rise_points=tuple((u, r * 1.2) for u, r in PlantParams().rise_points))


def _runner(unit, seed=1):
    backend = SimulatedBackend(PT326Plant(unit, seed=seed))
    trips = []

    def run(levels, durations):
        r = run_schedule(backend, SetpointProfile.from_steps(levels, durations), TS)
        trips.append(r.tripped)
        return r.applied, r.temperature
    return run, trips


@pytest.fixture(scope="module")
def experiments():
    out = {}
    for key, unit in (("default", PlantParams()), ("third", named_unit("third").params),
                      ("hot", HOT), ("family", unit_family(1, seed=4)[0])):
        run, trips = _runner(unit)
        out[key] = (unit, run_identification_experiment(run, unit.ambient_temperature,
                                                        LIMIT, TS), trips)
    return out


# ---- the model family -------------------------------------------------------------
def test_the_model_family_holds_the_simulated_bench_exactly():
    unit = replace(unit_family(1, seed=2)[0], noise_base=0.0, noise_per_degree=0.0,
                   quantize=False)
    plant = PT326Plant(unit, seed=None)
    u = np.repeat([0.0, 1.0, 2.7, 3.6, 1.4, 0.0, 2.0], 150)
    y = []
    for v in u:
        y.append(plant.temperature)
        plant.set_input(v)
        plant.step(TS)
    assert np.max(np.abs(model_of_plant(unit).simulate(u, TS) - np.array(y))) < 1e-9


# ---- the designed experiment -------------------------------------------------------------
def test_the_design_visits_every_region_rising_and_falling_and_is_short():
    d = design_experiment(paper_prior(29.6), LIMIT, TS)
    levels = d.levels
    assert levels[0] == 0.0 and levels[-1] == 0.0
    steps = list(zip(levels, levels[1:]))
    mids = [(a + b) / 2 for a, b in steps]
    assert {0 if m < 1 else 1 if m < 2 else 2 for m, (a, b) in zip(mids, steps) if b > a} == \
        {0, 1, 2}  # rising through I, II, III
    assert any(a >= 3 and b <= 1 for a, b in steps)  # falling from III through II to I
    assert d.predicted_peak <= LIMIT
    # the paper's staircase is 4 x 60 s up (7 x 60 s with --down-steps); this is under half
    assert d.duration < 0.5 * 240, d.describe()
    pulses = {f"tau@{v:g}V" for v in d.cut_short}  # a level the limit cut to a pulse
    assert all(v <= 0.02 for k, v in d.predicted_std_errors.items()
               if k.startswith("tau") and k not in pulses), d.predicted_std_errors


def test_a_hot_bench_is_only_pulsed_where_the_limit_is_near():
    prior = replace(model_of_plant(HOT), ambient=HOT.ambient_temperature)
    d = design_experiment(prior, LIMIT, TS, safety=(1.0, 1.0))
    assert 4.0 in d.cut_short and d.predicted_peak <= LIMIT + 1e-9
    with pytest.raises(ValueError, match="not below the highest temperature"):
        design_experiment(paper_prior(71.0), LIMIT, TS)


def test_the_experiment_never_trips_and_stays_under_the_limit(experiments):
    for key, (_, e, trips) in experiments.items():
        assert trips == [None, None], key
        assert e.y.max() <= LIMIT, (key, e.y.max())
    _, hot, _ = experiments["hot"]
    # the limit stops its rising steps before the heater's limit, which it gets as a pulse
    # from 1 V instead, before the last 0 V: every bang of a law runs there
    levels = hot.design.levels
    assert levels[-3:] == (1.0, 4.0, 0.0) and levels.index(4.0) > levels.index(3.0)
    assert hot.tied_top and 4.0 in hot.design.cut_short


def test_a_bang_at_the_heater_limit_is_predicted_where_the_limit_stopped_the_steps(
        experiments):
    """The hot unit's rising steps end at 3 V (the limit comes first), but every bang of a
    law runs at 4 V: the top pulse from 1 V measures it. An 8 s bang from 1.5 V rises as
    the unit's does, within 2 %."""
    unit, hot, _ = experiments["hot"]
    u = np.r_[np.full(300, 1.5), np.full(80, 4.0)]
    fitted, true = (m.simulate(u, TS) for m in (hot.fit.model, model_of_plant(unit)))
    assert fitted[-1] - fitted[299] == pytest.approx(true[-1] - true[299], rel=0.02)


#: a warm room: the limit lets 4 V in only as a short pulse from 3 V, and its time constant
#: there is 15 % above 3 V's (fam. seed 11's unit 8 is such a unit)
_TAU = PlantParams().time_constant_points
WARM = replace(PlantParams(), ambient_temperature=34.0,
               time_constant_points=(*_TAU[:4], (4.0, 1.15 * _TAU[3][1])))


def test_a_top_reached_only_as_a_pulse_from_3_v_is_pulsed_again_from_1_v():
    """One short pulse from 3 V cannot tell the top's rise from its time constant (tied to
    3 V's, a bang from the room was predicted 9 % too steep on such a unit); a second pulse
    from 1 V can: the time constant is fitted, within 3 %, and a 4 s bang from the room
    rises as the unit's does, within 1 %."""
    run, trips = _runner(WARM)
    e = run_identification_experiment(run, WARM.ambient_temperature, LIMIT, TS)
    levels = e.design.levels
    assert trips == [None, None] and e.y.max() <= LIMIT
    assert levels.count(4.0) == 2 and levels[levels.index(4.0) - 1] == 3.0
    assert levels[-3:] == (1.0, 4.0, 0.0) and not e.tied_top
    truth = model_of_plant(WARM, e.fit.model.knots)
    assert float(e.fit.model.time_constant(4.0)) == pytest.approx(
        float(truth.time_constant(4.0)), rel=0.03)
    u = np.r_[np.zeros(10), np.full(40, 4.0)]
    fitted, true = (m.simulate(u, TS) for m in (e.fit.model, truth))
    assert fitted[-1] - fitted[9] == pytest.approx(true[-1] - true[9], rel=0.01)


# ---- the fit -------------------------------------------------------------
@pytest.mark.parametrize("key", ["default", "third", "hot", "family"])
def test_the_fit_meets_issue_20s_accuracy(experiments, key):
    unit, e, _ = experiments[key]
    m = e.fit.model
    truth = model_of_plant(unit, m.knots)
    grid = np.linspace(0.0, m.knots[-1], 81)
    grid = grid[truth.steady_state(grid) <= LIMIT]  # the inputs the bench can hold
    rise = truth.steady_rise(grid)
    assert np.max(np.abs(m.steady_rise(grid) - rise) / np.maximum(rise, 1.0)) < 0.02
    held = [k for k in m.knots if not (e.tied_top and k == m.knots[-1])]
    for k in held:
        assert float(m.time_constant(k)) == pytest.approx(float(truth.time_constant(k)),
                                                           rel=0.10), k
    assert e.fit.fit_percent > 99.0
    for name, se in e.fit.std_errors.items():
        assert 0 < se < np.inf, name
    assert e.fit.relative_error("tau@2V") < 0.02


def test_one_model_holds_the_rising_and_the_falling_staircase():
    """identify warns that region II's steps disagree (rising 1 -> 2 V tau 14.5 s, falling
    2 -> 1 V 6.5 s); the heater model holds both, with tau following the level."""
    plant = PT326Plant(seed=2)
    r = run_schedule(SimulatedBackend(plant),
                     SetpointProfile.from_steps([0, 1, 2, 3, 2, 1, 0], [60]), TS)
    fit = fit_heater_model(r.applied, r.temperature, TS)
    assert fit.fit_percent > 99.0
    regions = {m["region"]: m for m in region_models(fit)}
    assert regions["II"]["tau"] == pytest.approx(14.5, rel=0.03)
    assert regions["II"]["tau_falling"] == pytest.approx(6.1, rel=0.03)
    assert regions["I"]["K"] == pytest.approx(10.1, rel=0.02)
    # the whiteness: FOPDT per region leaves structure far above the noise (a note that
    # means something: one linear model cannot follow the level); the heater model does not
    record = RecordedData(r.t, r.applied, r.temperature, TS, "sim", plant="pt326")
    result = identify_steps(record)
    notes = [n for reg in result.regions for n in reg.notes]
    assert sum("structure left behind" in n for n in notes) == 3, notes
    assert not fit.whiteness.structure_above_noise, fit.whiteness.describe()


def test_the_whiteness_note_fires_only_above_the_noise():
    rng = np.random.default_rng(0)
    t = np.arange(3000) * TS
    noise = 0.03 * rng.standard_normal(len(t))
    below = whiteness_test(noise + 0.01 * np.sin(t / 5))  # slow, under the noise
    above = whiteness_test(noise + 0.2 * np.sin(t / 5))
    white = whiteness_test(noise)
    assert white.white and not white.structure_above_noise
    assert not below.white and not below.structure_above_noise, below.describe()
    assert "below the noise" in below.describe()
    assert above.structure_above_noise and "structure left behind" in above.describe()
    assert above.noise_std == pytest.approx(0.03, rel=0.1)
    # above the noise but under half a point of fit % of a 40 degC output: no note either
    small = whiteness_test(noise + 0.2 * np.sin(t / 5), signal_std=40.0)
    assert not small.structure_above_noise and "half a point of fit" in small.describe()
    assert above.structure_rms == pytest.approx(0.2 / np.sqrt(2), rel=0.1)


# ---- what the laws and the twin get -------------------------------------------------------------
def test_the_predictive_law_takes_the_identified_model(experiments):
    _, e, _ = experiments["third"]
    values = predictive_parameters(e.fit.model)
    schema = PredictiveConfig.parameter_schema()
    config = PredictiveConfig.from_parameters(
        schema.check({**schema.defaults(), **{k: v for k, v in values.items() if k in schema}}))
    assert config.problem() is None
    truth = PT326Plant(named_unit("third").params, seed=None)
    for u in (0.5, 1.5, 2.5):  # the law's linear map between its points: within 0.5 %
        rise = truth.steady_state_rise(u)
        assert config.map_temperature(u) - truth.params.ambient_temperature == \
            pytest.approx(rise, rel=0.005)
    assert config.transport_delay + config.sensor_lag == pytest.approx(
        truth.params.transport_delay + truth.params.sensor_lag, abs=0.05)


def test_the_twin_is_the_unit(experiments, tmp_path):
    for key in ("third", "family"):
        unit, e, _ = experiments[key]
        twin = twin_params(e.fit, e.u, e.y, unit.sensor_position, unit.throttle_deg)
        back = read_plant_file(write_plant_file(tmp_path / f"{key}.yaml", twin))
        a, b = PT326Plant(unit, seed=None), PT326Plant(back, seed=None)
        for u in (0.0, 1.0, 2.0, 3.0):
            assert b.steady_state_temperature(u) == pytest.approx(
                a.steady_state_temperature(u), abs=0.3)
            assert b.time_constant(u) == pytest.approx(a.time_constant(u), rel=0.05)
        assert back.sensor_position == unit.sensor_position
        assert back.throttle_deg == pytest.approx(unit.throttle_deg)
        assert back.noise_base == pytest.approx(unit.noise_base, rel=0.3)


def test_the_holds_are_as_short_as_the_predicted_errors_allow():
    prior = paper_prior(29.6)
    quiet = design_experiment(prior, LIMIT, TS, noise_std=0.01, safety=(1.1, 0.85))
    noisy = design_experiment(prior, LIMIT, TS, noise_std=0.2, safety=(1.1, 0.85))
    assert quiet.hold_time_constants == 1.0  # the floor: noise is not the only error
    assert noisy.hold_time_constants > quiet.hold_time_constants
    assert noisy.duration > quiet.duration
    # the chosen hold is the shortest that meets the targets: one step shorter misses them
    shorter = design_experiment(prior, LIMIT, TS, noise_std=0.2, safety=(1.1, 0.85),
                                hold=noisy.hold_time_constants - 0.25)
    assert max(v for k, v in shorter.predicted_std_errors.items() if k.startswith("tau")) \
        > 0.02 or max(v for k, v in shorter.predicted_std_errors.items()
                      if k.startswith("rise")) > 0.004
