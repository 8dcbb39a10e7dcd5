"""Form ``predictive``: the Smith predictor, the learnt feedforward gain, the predictive brake,
bumpless switching by a decaying transfer term, validation. Behaviour with numbers."""

import math
import re

import control
import numpy as np
import pytest

from pt326_control import controllers
from pt326_control.controllers.base import ConfigError
from pt326_control.controllers.predictive_config import PredictiveConfig
from pt326_control.controllers.predictive_pi import PredictiveSwitchingPI, transfer_term
from pt326_control.controllers.predictor import SmithPredictor

TS = 0.1


def test_the_registry_knows_the_predictive_form():
    assert controllers.controller_class("predictive") is PredictiveSwitchingPI
    assert "sensor_lag" in controllers.all_parameters()


def test_the_predictor_adds_exactly_the_lead_the_sensor_lag_hides():
    """A model equal to the plant: y_p is the heater state itself, the lag and delay gone."""
    p, plant = SmithPredictor(TS, 0.3, 1), SmithPredictor(TS, 0.3, 1)
    for pr in (p, plant):
        pr.start(30.0)
    for _ in range(30):  # full heat: the heater rises towards 70 degC with tau 16 s
        y = plant.sensor
        yp = p.predict(y)
        assert yp == pytest.approx(p.heater)
        for pr in (p, plant):
            pr.advance(16.0, 70.0)
    assert p.lead > 0.5  # at ~2.3 degC/s the heater runs ~0.9 degC ahead of the sensor


def test_in_steady_state_the_prediction_is_the_filtered_measurement():
    """Whatever the model's steady state, once at rest y_p = y: no offset from the model."""
    p = SmithPredictor(TS, 0.3, 2, filter_time=0.2)
    p.start(40.0)
    for _ in range(2000):
        p.advance(6.0, 55.0)  # the model believes the input holds 55 degC
        yp = p.predict(45.0)  # the plant sits at 45
    assert yp == pytest.approx(45.0, abs=1e-6)


def test_the_filter_divides_the_noise_the_p_path_sees():
    rng = np.random.default_rng(0)
    noise = rng.normal(scale=0.05, size=5000)
    spread = {}
    for tf in (0.0, 0.1, 0.3):
        p = SmithPredictor(TS, 0.3, 1, filter_time=tf)
        p.start(45.0)
        out = []
        for n in noise:
            p.advance(15.0, 45.0)
            out.append(p.predict(45.0 + n))
        spread[tf] = float(np.std(out[100:]))
    assert spread[0.0] == pytest.approx(0.05, rel=0.05)
    # first order at Ts: variance ratio (1 - a) / (1 + a), a = exp(-Ts/Tf)
    for tf in (0.1, 0.3):
        a = math.exp(-TS / tf)
        assert spread[tf] == pytest.approx(0.05 * math.sqrt((1 - a) / (1 + a)), rel=0.05)


def unsaturated(kp, ki):
    return PredictiveSwitchingPI(PredictiveConfig(kp=(kp,), ki=(ki,), region_bounds=(),
                                                  output_min=-1e9, output_max=1e9,
                                                  measurement_filter=0.0, sensor_lag=0.0,
                                                  transport_delay=0.0, brake_threshold=0.0,
                                                  learn_gain=False))


def test_without_a_lag_to_predict_the_law_is_the_papers_tustin_pi():
    """Sensor lag and delay 0, no filter: y_p = y; the increments are c2d(Kp + Ki/s, tustin)."""
    kp, ki = 1.5, 0.13
    ref_tf = control.c2d(control.tf([kp, ki], [1, 0]), TS, method="tustin")
    e = np.random.default_rng(0).normal(size=200)
    ref = control.forced_response(ref_tf, T=np.arange(200) * TS, U=e).outputs
    ctrl = unsaturated(kp, ki)
    ctrl.update(0.0, 0.0)  # the first setpoint presets the integrator
    offset = ctrl.output
    ours = np.array([ctrl.update(0.0, -err).output for err in e]) - offset
    assert np.allclose(ours, ref, atol=1e-9)


def test_first_setpoint_measures_the_ambient_and_presets_the_holding_input():
    """Heater at rest at 22 degC (a cooler room than the map's 29.6): 35 degC needs the map's
    input for a 13 degC rise, u_ff(29.6 + 13) = 1.337 V, not u_ff(35) = 0.545 V."""
    ctrl = PredictiveSwitchingPI(PredictiveConfig(brake_threshold=0.0))
    step = ctrl.update(35.0, 22.0)
    assert step.integral == pytest.approx(1.0 + (42.6 - 39.5) / 9.2, abs=1e-3)


def settle(ctrl, setpoint, temperature, hold, samples=300):
    """Run the law at rest: the plant sits at ``temperature`` while the law holds ``hold``."""
    step = None
    for _ in range(samples):
        step = ctrl.update(setpoint, temperature, applied=hold)
    return step


def plant_of_gain(gain, cfg):
    """A noise-free plant with the model's structure and ``gain`` x the map's rise."""
    plant = SmithPredictor(TS, cfg.sensor_lag, cfg.delay_samples)
    plant.start(29.6)

    def advance(u):
        rise = cfg.map_temperature(min(u, cfg.heater_input_max)) - cfg.map_temperature(0.0)
        plant.advance(cfg.time_constant(u), 29.6, gain * rise)
    return plant, advance


def test_the_predictor_learns_the_gain_that_explains_the_measurement():
    """The model is linear in g: fed a plant with 0.7x the map's rise, the least squares
    find 0.7 once the input has moved the rise chain (the unit prior weighs almost nothing)."""
    cfg = PredictiveConfig()
    plant, advance = plant_of_gain(0.7, cfg)
    p = SmithPredictor(TS, cfg.sensor_lag, cfg.delay_samples, learn_time=3.0)
    p.predict(plant.sensor)
    for k in range(200):
        u = 2.0 if k < 100 else 1.0
        advance(u)
        p.advance(cfg.time_constant(u), 29.6,
                  cfg.map_temperature(u) - cfg.map_temperature(0.0))
        yp = p.predict(plant.sensor)
    assert p.gain == pytest.approx(0.7, abs=1e-3)
    assert yp == pytest.approx(plant.heater, abs=1e-2)  # the model is the plant again


def test_the_loop_learns_the_gain_and_the_integrator_follows_it():
    """A plant with 0.7x the map's gain: a few seconds after arriving at 45 degC the learnt
    gain is 0.7 and the integrator holds the plant's true holding input, not the map's."""
    cfg = PredictiveConfig()
    plant, advance = plant_of_gain(0.7, cfg)
    ctrl = PredictiveSwitchingPI(cfg)
    u = None
    for _ in range(300):
        step = ctrl.update(45.0, plant.sensor, applied=u)
        u = step.output
        advance(u)
    truth = cfg.feedforward(29.6 + (45.0 - 29.6) / 0.7)
    assert step.gain == pytest.approx(0.7, abs=0.01)
    assert step.integral == pytest.approx(truth, abs=0.03)
    assert abs(truth - cfg.feedforward(45.0)) > 0.5  # (the map alone would be far off)
    assert plant.sensor == pytest.approx(45.0, abs=0.05)


def test_no_learning_while_at_the_limit():
    """A bang's slope is the gain over the time constant's scale: the law does not read it as
    the hold's gain. The gain stays at its prior until the brake ends."""
    cfg = PredictiveConfig()
    plant, advance = plant_of_gain(0.7, cfg)
    ctrl = PredictiveSwitchingPI(cfg)
    u, gains = None, []
    for _ in range(200):
        step = ctrl.update(45.0, plant.sensor, applied=u)
        u = step.output
        advance(u)
        gains.append((step.braking, step.gain))
    assert any(b for b, _ in gains) and not gains[-1][0]
    assert all(g == 1.0 for b, g in gains if b)
    assert gains[-1][1] < 0.95  # learning after it


def test_learnt_gain_stays_within_its_limits():
    cfg = PredictiveConfig(gain_min=0.8, gain_max=1.25)
    plant, advance = plant_of_gain(0.45, cfg)
    ctrl = PredictiveSwitchingPI(cfg)
    u = None
    for _ in range(300):
        step = ctrl.update(40.0, plant.sensor, applied=u)
        u = step.output
        advance(u)
    assert step.gain == 0.8


def test_a_large_step_runs_at_the_limit_until_the_predicted_arrival():
    """The brake: full heat while y_p + h dx^/dt is short of the setpoint, then the PI from
    the holding input (no linear descent through the P path)."""
    ctrl = PredictiveSwitchingPI(PredictiveConfig())
    steps, y, x = [], 29.6, 29.6
    for _ in range(60):
        step = ctrl.update(35.0, y)
        steps.append(step)
        x += (1 - math.exp(-TS / 16.0)) * (29.6 + 38.8 * step.output / 4.0 - x)  # the heater
        y += (1 - math.exp(-TS / 0.3)) * (x - y)  # the sensor (no delay here)
    braking = [s.braking for s in steps]
    end = braking.index(0)
    assert end > 10 and all(braking[:end]) and not any(braking[end:])
    assert all(s.output == 4.095 for s in steps[:end])
    first = steps[end]
    assert first.predicted == pytest.approx(35.0, abs=0.4)
    assert first.output < 1.5  # straight to about the holding input (0.545 V), no ramp down
    assert all(s.integral == pytest.approx(steps[0].integral) for s in steps[:end])


def test_small_steps_do_not_brake():
    ctrl = PredictiveSwitchingPI(PredictiveConfig())
    ctrl.update(35.0, 35.0)
    settle(ctrl, 35.0, 35.0, 0.545, samples=50)
    assert ctrl.update(35.8, 35.0, applied=0.545).braking == 0


def test_a_region_switch_keeps_the_output_and_the_integrator():
    """The transfer term takes the (Kp_old - Kp_new) e jump, then decays; I is untouched."""
    cfg = PredictiveConfig(hysteresis=0.0, brake_threshold=0.0, learn_gain=False,
                           measurement_filter=0.0, sensor_lag=0.0, transport_delay=0.0)
    ctrl = PredictiveSwitchingPI(cfg)  # no lag to predict: y_p = y
    ctrl.reset(0.9)
    ctrl.update(45.0, 45.0)  # the first setpoint, at rest: nothing to preset
    steps = [ctrl.update(45.0, 44.95) for _ in range(300)]  # 0.05 degC short: I ramps u up
    k = next(i for i, s in enumerate(steps) if s.switched)
    assert k > 2 and steps[k].region == 1 and steps[k - 1].region == 0
    ramp = steps[k - 1].output - steps[k - 2].output
    assert abs(steps[k].output - steps[k - 1].output - ramp) < 1e-3
    # it carried the (Kp_I - Kp_II) e = (1.3 - 1.5) 0.05 = -0.01 V jump, not the integrator ...
    assert steps[k].transfer == pytest.approx(-0.01, abs=1e-6)
    assert steps[k].integral - steps[k - 1].integral == pytest.approx(
        steps[k - 1].integral - steps[k - 2].integral, rel=0.2)
    # ... and lets go of it with bumpless_decay (0.5 s: 3 s = 6 time constants)
    assert steps[k + 30].transfer == pytest.approx(-0.01 * math.exp(-6.0), rel=1e-6)


def test_transfer_term_respects_the_clamp():
    assert transfer_term(0.0, 2.0, 1.5, 0.0, 4.095) == pytest.approx(0.5)
    assert transfer_term(0.3, 4.095, 5.0, 0.0, 4.095) == pytest.approx(0.3)  # still clamped
    assert transfer_term(0.0, 4.095, 3.0, 0.0, 4.095) == pytest.approx(1.095)
    assert transfer_term(0.0, 0.0, 0.4, 0.0, 4.095) == pytest.approx(-0.4)


def test_run_time_gain_change_is_bumpless():
    cfg = PredictiveConfig(brake_threshold=0.0, sensor_lag=0.0, transport_delay=0.0,
                           measurement_filter=0.0)
    ctrl = PredictiveSwitchingPI(cfg)
    ctrl.update(36.0, 35.0)
    for _ in range(20):
        before = ctrl.update(36.0, 35.0).output
    ctrl.reconfigure(cfg.with_changes(kp=(3.0, 3.0, 3.0)))
    after = ctrl.update(36.0, 35.0)
    assert abs(after.output - before) < 0.03


def test_integrator_holds_while_the_driver_holds_the_heater_off():
    ctrl = PredictiveSwitchingPI(PredictiveConfig(brake_threshold=0.0))
    ctrl.update(45.0, 44.0)
    before = ctrl.update(45.0, 44.0, applied=0.0).integral
    for _ in range(600):
        step = ctrl.update(45.0, 44.0, applied=0.0)
    assert step.integral == pytest.approx(before)


def test_output_always_within_limits_and_non_finite_refused():
    ctrl = PredictiveSwitchingPI(PredictiveConfig())
    rng = np.random.default_rng(1)
    for r, y in zip(rng.uniform(25, 70, 2000), rng.uniform(20, 80, 2000)):
        assert 0.0 <= ctrl.update(float(r), float(y)).output <= 4.095
    before = (ctrl.output, ctrl._integral, ctrl.region)
    with pytest.raises(ValueError):
        ctrl.update(math.nan, 40.0)
    assert (ctrl.output, ctrl._integral, ctrl.region) == before


@pytest.mark.parametrize("changes,reason", [
    (dict(feedforward_temperatures=(), feedforward_inputs=()), "needs a feedforward map"),
    (dict(feedforward_inputs=(0.0, 1.0, 1.0, 3.0)), "strictly increasing"),
    (dict(model_time_constants=(6.5, 15.0, 16.0)), "one time constant per"),
    (dict(model_time_constants=(5.0, 0.0, 15.0, 16.0)),
     "model_time_constants values must be at least 0.01, got 0.0"),
    (dict(sensor_lag=-0.1), "sensor_lag must be within 0..10, got -0.1"),
    (dict(sensor_lag=20.0), "sensor_lag must be within 0..10, got 20.0"),
    (dict(measurement_filter=math.nan), "finite"),
    (dict(gain_min=1.2), "gain_limits"),
    (dict(gain_min=0.0), "gain_limits"),
    (dict(brake_lookahead=-1.0), "brake_lookahead must be within 0..10, got -1.0"),
    (dict(learn_gain=1.0), "learn_gain must be true or false, got 1.0"),
    (dict(learn_time=0.0), "learn_time"),
    (dict(heater_input_max=0.0), "heater_input_max"),
    (dict(fall_scale_min=1.1), "fall_scale_limits"),
    (dict(fall_scale_min=0.0), "fall_scale_limits"),
])
def test_bad_predictive_configurations_are_refused(changes, reason):
    with pytest.raises(ConfigError, match=re.escape(reason)):
        PredictiveConfig().with_changes(**changes)


def test_parameters_round_trip_through_the_schema():
    cfg = PredictiveConfig(sensor_lag=0.4, gain_min=0.6, measurement_filter=0.2)
    values = {**controllers.all_parameters().defaults(), **cfg.to_parameters()}
    assert PredictiveSwitchingPI.config_from_parameters(values) == cfg


def test_the_model_delay_is_theta_not_a_held_sample():
    """A fractional delay (0.15 s = 1.5 samples) and the sensor lag's exact response to the
    delayed heater: the model's sensor after a step is the continuous-time response, within
    the curvature of the heater over one sample (a held sample would be Ts/2 late or early)."""
    tau, ts, theta = 5.0, 0.3, 0.15
    p = SmithPredictor(TS, ts, theta / TS)
    p.start(0.0)
    worst = 0.0
    for k in range(1, 100):
        p.advance(tau, 0.0, 1.0)
        t = k * TS - theta
        exact = 0.0 if t <= 0 else 1.0 - (tau * math.exp(-t / tau)
                                          - ts * math.exp(-t / ts)) / (tau - ts)
        worst = max(worst, abs(p.sensor - exact))
    assert worst < 2e-3  # the slope is up to 0.17 /s: half a sample would be 8e-3


def plant_cooling(scale, cfg, gain=1.0):
    """A noise-free plant with the model's structure whose time constant at 0 V is ``scale``
    x the model's (a faster or slower fall back to the ambient)."""
    plant = SmithPredictor(TS, cfg.sensor_lag, cfg.delay_samples)
    plant.start(29.6)

    def advance(u):
        rise = cfg.map_temperature(min(u, cfg.heater_input_max)) - cfg.map_temperature(0.0)
        tau = cfg.time_constant(u) * (scale if u <= cfg.output_min else 1.0)
        plant.advance(tau, 29.6, gain * rise)
    return plant, advance


def run_profile(ctrl, advance, plant, profile, u=None):
    steps = []
    for r, n in profile:
        for _ in range(n):
            step = ctrl.update(r, plant.sensor, applied=u)
            u = step.output
            advance(u)
            steps.append(step)
    return steps, u


@pytest.mark.parametrize("scale", [0.78, 1.0, 1.15])
def test_a_fall_at_zero_volts_learns_its_time_constant(scale):
    """The fall ends at the ambient, which is known: the decay tells tau(0) apart from the
    gain. Two falls at 0 V on a plant cooling with `scale` x the model's tau(0): the bank's
    least squares find the scale, and it is kept after the fall."""
    cfg = PredictiveConfig()
    plant, advance = plant_cooling(scale, cfg, gain=0.8)
    ctrl = PredictiveSwitchingPI(cfg)
    steps, u = run_profile(ctrl, advance, plant, [(45.0, 600)])
    assert ctrl.fall_time_scale == 1.0  # no fall yet
    steps, u = run_profile(ctrl, advance, plant, [(35.0, 400)], u)
    assert steps[0].braking == -1 and not steps[-1].braking
    assert ctrl.fall_time_scale == pytest.approx(scale, abs=0.02)


def test_the_learnt_fall_brakes_on_time():
    """On a plant whose tau(0) is 0.7x the model's, the brake with the learnt tau(0) ends the
    fall close to the setpoint; without it, the fall runs past it."""
    undershoot = {}
    for learn in (True, False):
        cfg = PredictiveConfig(learn_fall_time=learn)
        plant, advance = plant_cooling(0.7, cfg, gain=0.8)
        ctrl = PredictiveSwitchingPI(cfg)
        _, u = run_profile(ctrl, advance, plant, [(55.0, 900)])
        lows = []
        for _ in range(300):
            step = ctrl.update(45.0, plant.sensor, applied=u)
            u = step.output
            advance(u)
            lows.append(plant.sensor)
        undershoot[learn] = 45.0 - min(lows)
    assert undershoot[True] < 0.03 and undershoot[False] > 0.1


def test_no_fall_learning_when_switched_off():
    cfg = PredictiveConfig(learn_fall_time=False)
    plant, advance = plant_cooling(0.78, cfg)
    ctrl = PredictiveSwitchingPI(cfg)
    run_profile(ctrl, advance, plant, [(45.0, 600), (35.0, 300)])
    assert ctrl.fall_time_scale == 1.0


def test_switching_the_fall_learning_off_mid_fall_forgets_it():
    cfg = PredictiveConfig()
    plant, advance = plant_cooling(0.7, cfg)
    ctrl = PredictiveSwitchingPI(cfg)
    steps, u = run_profile(ctrl, advance, plant, [(45.0, 600), (35.0, 10)])
    assert steps[-1].braking == -1 and ctrl.fall_time_scale != 1.0  # learning, mid-fall
    ctrl.reconfigure(cfg.with_changes(learn_fall_time=False))
    assert ctrl.fall_time_scale == 1.0
    steps, u = run_profile(ctrl, advance, plant, [(35.0, 300)], u)
    assert plant.sensor == pytest.approx(35.0, abs=0.05) and ctrl.fall_time_scale == 1.0


def test_the_integrator_stays_within_the_output_range_when_the_output_is_not_clamped():
    """The held-out mutant that left the integrator unclamped (``_integral = integral``):
    with the integrator at the bottom of the range, an error that has just turned positive
    (e[k] + e[k-1] < 0) pulls the integrator down while the output, Kp e[k] + I, is not
    clamped; kept below 0 V, that wound-up part would lower every later output."""
    c = PredictiveConfig(sensor_lag=0.0, transport_delay=0.0, measurement_filter=0.0,
                         learn_gain=False, learn_fall_time=False)  # predicted = measured
    law = PredictiveSwitchingPI(c)
    kp, ki, ts = c.kp[0], c.ki[0], c.sample_time
    first = law.update(30.0, 30.0)  # at rest, setpoint = ambient: holding input 0 V
    assert (first.output, first.integral) == (0.0, 0.0)
    above = law.update(30.0, 32.0)  # clamped at 0 V, error pushing further: held
    assert (above.output, above.integral) == (0.0, 0.0)
    turned = law.update(30.0, 29.9)  # e = 0.1 after -2: I would be ki ts/2 (-1.9) < 0
    assert turned.unsaturated == pytest.approx(kp * 0.1 + ki * ts / 2 * (0.1 - 2.0))
    assert turned.output == pytest.approx(turned.unsaturated)  # not clamped ...
    assert turned.integral == 0.0  # ... yet the integrator stops at the bottom of the range
    after = law.update(30.0, 29.9)
    assert after.output == pytest.approx(kp * 0.1 + ki * ts / 2 * 0.2)
