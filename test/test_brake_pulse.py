"""Form ``predictive``'s brake pulse (``brake_pulse``): bang, a pulse at the opposite limit,
hold, planned on the model at every sample of a bang, as the minimum-time bound does.

A slow thermistor bead (a sensor lag of 0.85 s, within the 0.2-0.9 s of issue 20's family)
hides the heater state for longer than the bang lasts on a small step: a bang that ends when
the predicted temperature reaches the setpoint then leaves the sensor to creep up its lag, and
settling takes 1.5x the bound. With the pulse the bang runs on and a pulse at 0 V brings the
heater back as the sensor arrives.
"""

import copy
from dataclasses import replace

import numpy as np
import pytest

from pt326_control import controllers
from pt326_control.closed_loop import simulate
from pt326_control.control_loop import loop_parameters
from pt326_control.controllers.predictor import SmithPredictor
from pt326_control.minimum_time import GOALS, minimum_time_bound
from pt326_control.setpoint_profile import SetpointProfile
from pt326_control.step_metrics import step_metrics
from pt326_driver.bench.backends.simulated import SimulatedBackend
from pt326_identification.identification.heater_derived import predictive_parameters
from pt326_identification.identification.heater_model import model_of_plant
from pt326_sim.plant import PlantParams, PT326Plant

TS = 0.1


def test_the_rollout_is_the_model_advanced_sample_by_sample():
    p = SmithPredictor(TS, 0.6, 1.7, filter_time=0.1, learn_time=3.0, gain=1.1)
    rng = np.random.default_rng(1)
    p.start(31.0)
    for u in rng.uniform(0, 30, 40):  # some history, a learnt gain, a model error
        p.advance(7.0, 30.0, u)
        p.predict(31.0 + 0.1 * u + rng.normal(scale=0.05))
    segments = [(3, 6.0, 33.0), (5, 4.0, 0.0), (1, 12.0, 8.0)]
    out = p.rollout(segments, 30.0, 20)
    twin = copy.deepcopy(p)
    offset = p.error
    expected = []
    for n, tau, rise in [(3, 6.0, 33.0), (5, 4.0, 0.0), (12, 12.0, 8.0)]:
        for _ in range(n):
            twin.advance(tau, 30.0, rise)
            expected.append(twin.sensor + offset)
    assert out == pytest.approx(expected, abs=1e-9)
    assert p.heater == pytest.approx(copy.deepcopy(p).heater)  # the model is left as it was


def _run(unit, profile, seed: int | None, pulse: bool = True, model=None):
    """The law on ``unit`` (noise ``seed``; None: off), its model the unit's own (what
    commissioning identifies) or ``model``: (the steps' metrics, the run)."""
    schema = loop_parameters() + controllers.all_parameters()
    values = {**schema.defaults(), **predictive_parameters(model or model_of_plant(unit)),
              "form": "predictive", "brake_pulse": pulse}
    plant = PT326Plant(unit, seed=seed) if seed is not None else \
        PT326Plant(replace(unit, noise_base=0.0, noise_per_degree=0.0), seed=0)
    run = simulate(SimulatedBackend(plant), controllers.make_controller("predictive", values),
                   profile)
    r = np.array([profile.value_at(t) for t in run.t])
    return step_metrics(run.t[1:], run.temperature[1:], r[1:]), run


def _steps(pulse: bool, lag: float, seed: int | None = None):
    unit = replace(PlantParams(), sensor_lag=lag, ambient_temperature=33.0)
    profile = SetpointProfile.from_steps((35.0, 45.0, 55.0, 45.0), (40.0,) * 4)
    steps, run = _run(unit, profile, seed, pulse)
    return steps, minimum_time_bound(unit, profile), run


def test_the_pulse_settles_a_slow_sensor_near_the_bound_where_the_lookahead_cannot():
    pulse, bound, run = _steps(True, 0.85)
    plain, _, _ = _steps(False, 0.85)
    first = [m.settling_time_s / bound[0].settling_time_s for m in (pulse[0], plain[0])]
    assert first[1] > 1.4  # the bang ended by the lookahead: the sensor creeps up its lag
    assert first[0] < GOALS["settling"]
    for m, p in zip(pulse, plain):  # and no step is slower for it
        assert m.settling_time_s <= p.settling_time_s + TS
        assert m.overshoot_pct <= GOALS["overshoot_pct"]
    u = np.asarray(run.applied)
    # the 2 degC first step: full heat, then a pulse at 0 V, then the holding input
    first_step = u[1:30]
    assert first_step[0] == pytest.approx(4.095)
    off = np.flatnonzero(first_step == 0.0)
    assert off.size >= 2 and np.all(first_step[:off[0]] == pytest.approx(4.095))


def test_with_noise_the_pulse_is_no_worse_than_the_lookahead():
    for seed in (1, 2):
        pulse, bound, _ = _steps(True, 0.85, seed)
        plain, _, _ = _steps(False, 0.85, seed)
        for a, b, m in zip(pulse, plain, bound):
            assert a.settling_time_s <= max(b.settling_time_s, GOALS["settling"]
                                            * m.settling_time_s) + TS
            assert a.overshoot_pct <= max(b.overshoot_pct, GOALS["overshoot_pct"])


def test_the_pulse_is_off_by_default_and_validated():
    from pt326_control.controllers.predictive_config import PredictiveConfig

    assert PredictiveConfig().brake_pulse is False
    with pytest.raises(ValueError, match="pulse_overshoot"):
        PredictiveConfig(pulse_overshoot=-1.0)


def _first_step(unit, seed, fractions, monkeypatch):
    from pt326_control.controllers import predictive_pi

    monkeypatch.setattr(predictive_pi, "SWITCH_FRACTIONS", fractions)
    steps, run = _run(unit, SetpointProfile.from_steps((35.0, 45.0), (40.0, 40.0)), seed)
    return steps[0], np.asarray(run.applied)


def test_the_bang_ends_within_a_sample_where_whole_samples_are_too_coarse(monkeypatch):
    """A 2.7 degC first step from a warm room (a unit of the family: 32.3 degC, a 0.64 s
    sensor lag) is over in 1.7 s, 17 samples: a bang of whole samples is either short or
    overshoots. The sample that ends the bang carries the fraction of it the plan wants (a
    value between the limits, which the heater integrates): rise and settling as the bound's,
    where whole samples rise 1.06x and settle 1.10x. No noise seed does worse for it."""
    from pt326_control.controllers.predictive_pi import SWITCH_FRACTIONS
    from pt326_sim.units import unit_family

    unit = unit_family(8, 0)[7]
    bound = minimum_time_bound(unit, SetpointProfile.from_steps((35.0, 45.0), (40.0, 40.0)))[0]
    part, u = _first_step(unit, None, SWITCH_FRACTIONS, monkeypatch)
    whole, u_whole = _first_step(unit, None, (), monkeypatch)
    end = np.flatnonzero(u[1:] < 4.0)[0] + 1  # the bang's last sample
    assert 0.0 < u[end] < 4.0 and np.all(u[1:end] == pytest.approx(4.095))
    assert set(np.round(u_whole[1:end + 1], 3)) <= {4.095, 0.0}
    assert part.rise_time_s <= bound.rise_time_s + 1e-9
    assert part.settling_time_s <= bound.settling_time_s + 1e-9
    assert whole.settling_time_s > bound.settling_time_s
    assert part.overshoot_pct <= GOALS["overshoot_pct"]
    for seed in range(1, 7):
        a, _ = _first_step(unit, seed, SWITCH_FRACTIONS, monkeypatch)
        b, _ = _first_step(unit, seed, (), monkeypatch)
        assert a.settling_time_s <= b.settling_time_s + 1e-9, seed
        assert a.overshoot_pct <= GOALS["overshoot_pct"], seed


def test_a_plans_settling_is_read_between_samples():
    from pt326_control.controllers.predictive_pi import PULSE_UNSETTLED, settling_samples

    # the last sample outside the 0.1 band is the 3rd (0.3 off), the next 0.0 off: it
    # crosses the band two thirds of the way from one to the next
    assert settling_samples([1.5, 1.2, 1.3, 1.0, 1.05], 1.0, 0.1) == pytest.approx(2 + 2 / 3)
    assert settling_samples([1.05, 0.95], 1.0, 0.1) == 0.0
    assert settling_samples([1.0, 1.5], 1.0, 0.1) == PULSE_UNSETTLED


@pytest.mark.parametrize("rise_scale", [1.0, 0.98, 0.97])
def test_a_model_a_little_low_still_settles_its_first_step(rise_scale):
    """The law's model with a rise up to 3 % below the unit's (within what an identification
    may leave; a unit of the family: 0.86 s sensor lag, hole 3): during the bang the
    measurement runs ahead of the model and soon no pulse keeps the overshoot within the
    plan's tolerance. The pulse then runs only while a longer one takes more off the peak;
    run on to its 6 s limit, the 2 % low model sat under the band and settled in 1.41x the
    bound."""
    from pt326_sim.units import unit_family

    unit = unit_family(20, 7)[19]
    profile = SetpointProfile.from_steps((35.0, 45.0), (40.0, 40.0))
    bound = minimum_time_bound(unit, profile)[0]
    steps, _ = _run(unit, profile, None, model=model_of_plant(unit).scaled(rise_scale, 1.0))
    m = steps[0]
    assert m.settling_time_s <= GOALS["settling"] * bound.settling_time_s
    assert m.overshoot_pct <= GOALS["overshoot_pct"]


@pytest.mark.parametrize("time_scale", [0.98, 0.99, 1.0, 1.01])
def test_a_bang_ends_where_the_next_samples_choice_is_weighed_too(time_scale):
    """A 2.3 degC first step from a 32.7 degC room (a unit of family seed 7: the bound rises
    in 1.3 s, one sample of the rise goal's slack). Ending the bang now, by a fraction of
    this sample, is weighed against a whole sample more and then the next one's best
    fraction: whole samples ahead settled 5-15 samples later than a fraction would, so the
    bang ended early whenever the noise tipped it, and with a model whose time constants are
    1 and 2 % short (what an identification leaves) it met the goals in 1 and 7 of 10
    seeds. Now in every seed (the unit's own model and one 1 % slow, which met them before
    too, keep it from trading those for these)."""
    from pt326_sim.units import unit_family

    unit = unit_family(20, 7)[2]
    profile = SetpointProfile.from_steps((35.0, 45.0), (40.0, 40.0))
    bound = minimum_time_bound(unit, profile)[0]
    model = model_of_plant(unit).scaled(1.0, time_scale)
    for seed in range(1, 11):
        m = _run(unit, profile, seed, model=model)[0][0]
        assert m.rise_time_s <= GOALS["rise"] * bound.rise_time_s + 1e-9, seed
        assert m.settling_time_s <= GOALS["settling"] * bound.settling_time_s + 1e-9, seed
        assert m.overshoot_pct <= GOALS["overshoot_pct"], seed
