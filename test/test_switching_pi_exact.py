"""The switching PI law's edges (found by mutation testing, docs/mutation.md): each refusal
word for word and the bounds of what is accepted, the derivative filter's exact values, the
feedforward preset on a second setpoint change, the driver's applied value, conditional
integration with a zero or small error and a raised lower limit, region changes when the
number of regions shrinks at run time.

The controller's names are imported here only, to be easy to follow when they move."""

import math

import pytest

from pt326_control.controllers import ConfigError, controller_class
from pt326_control.controllers.positional_pi import PositionalSwitchingPI as SwitchingPI
from pt326_control.controllers.positional_pi import bumpless_integral
from pt326_control.controllers.switching_pi import SwitchingPIConfig
from pt326_sim.facts import STAIRCASE_INPUTS, STAIRCASE_TEMPERATURES

#: The positional (integrator-as-state) and the literal velocity forms.
POSITIONAL, VELOCITY = "positional", "velocity"
PAPER_FEEDFORWARD = (STAIRCASE_TEMPERATURES, STAIRCASE_INPUTS)
TS = 0.1


def single(**kw):
    cfg = dict(kp=(1.0,), ki=(1.0,), region_bounds=())
    cfg.update(kw)
    return SwitchingPI(SwitchingPIConfig(**cfg))


# ---- configuration -----------------------------------------------------------------------
@pytest.mark.parametrize("changes,reason", [
    (dict(kp=(1.0, math.nan, 1.0)), "kp must be finite, got nan"),
    (dict(output_max=math.inf), "output_max (output_limits[1]) must be finite, got inf"),
    (dict(kp=(1.0, "a", 1.0)), "kp must be a list of numbers, got 'a'"),
    (dict(kp=(), ki=(), region_bounds=()), "kp must hold at least one gain"),
    (dict(region_bounds=(1.0,)), "region_bounds must have one entry fewer than the gains "
                                 "(3 regions need 2 bounds, got 1)"),
    (dict(ki=(0.1, -0.1, 0.1)), "ki values must not be negative, got -0.1"),
    (dict(output_min=2.0, output_max=2.0),
     "output limits inverted: output_min 2.0 must be below output_max 2.0"),
    (dict(sample_time=0.0), "sample_time must be positive"),
    (dict(hysteresis=-0.01), "hysteresis must not be negative, got -0.01"),
    (dict(hysteresis=math.nan), "hysteresis must be finite, got nan"),
    (dict(derivative_filter=-0.1), "derivative_filter must not be negative, got -0.1"),
    (dict(derivative_time=-0.1), "derivative_time must not be negative, got -0.1"),
    (dict(hysteresis=0.5), "hysteresis must be less than half the distance between region "
                           "bounds"),
    (dict(feedforward_temperatures=(30.0,), feedforward_inputs=(0.0,)),
     "a feedforward map needs at least two points (or none)"),
    (dict(feedforward_temperatures=(30.0, 30.0), feedforward_inputs=(0.0, 1.0)),
     "feedforward_temperatures must be strictly increasing"),
    (dict(feedforward_temperatures=(30.0, 40.0), feedforward_inputs=(1.0, 0.5)),
     "feedforward_inputs must not decrease as the temperature rises"),
    (dict(feedforward_temperatures=(30.0, 40.0), feedforward_inputs=(0.0, 5.0)),
     "feedforward_inputs must lie within the output limits"),
])
def test_each_refusal_says_why_word_for_word(changes, reason):
    with pytest.raises(ConfigError) as err:
        SwitchingPIConfig(**changes)
    assert str(err.value) == reason


@pytest.mark.parametrize("changes", [
    dict(derivative_time=0.2, derivative_filter=0.0),  # no filter: the raw difference
    dict(hysteresis=0.49),  # just under half the 1 V between the bounds
    dict(feedforward_temperatures=(30.0, 40.0, 50.0), feedforward_inputs=(0.0, 1.0, 1.0)),
])
def test_the_edges_of_what_is_accepted(changes):
    SwitchingPIConfig(**changes)


# ---- the derivative on the measurement, exactly ------------------------------------------
def test_the_derivative_filter_gives_its_exact_values():
    """d[k] = a d[k-1] + (1 - a)(y[k] - y[k-1])/Ts, a = exp(-Ts/Tf); P part Kp (e - Td d)."""
    ctrl = single(ki=(0.0,), derivative_time=0.2, derivative_filter=0.3)
    ctrl.reset(1.0)
    a = math.exp(-TS / 0.3)
    ys = [30.0, 30.5, 31.0, 31.0]
    d = 0.0
    for k, y in enumerate(ys):
        step = ctrl.update(40.0, y)
        if k:
            d = a * d + (1 - a) * (y - ys[k - 1]) / TS
        assert step.proportional == pytest.approx(1.0 * ((40.0 - y) - 0.2 * d), abs=1e-12)


def test_without_a_filter_the_derivative_is_the_raw_difference():
    ctrl = single(ki=(0.0,), derivative_time=0.2, derivative_filter=0.0)
    ctrl.update(40.0, 30.0)
    step = ctrl.update(40.0, 30.5)
    assert step.proportional == pytest.approx(9.5 - 0.2 * 5.0, abs=1e-12)


def test_after_a_gap_the_derivative_starts_from_rest():
    ctrl = single(ki=(0.0,), derivative_time=0.2, derivative_filter=0.3)
    for y in (30.0, 32.0, 34.0):
        ctrl.update(40.0, y)
    ctrl.forget_history()
    for _ in range(2):  # the measurement holds still after the gap: no derivative at all
        step = ctrl.update(40.0, 35.0)
        assert step.proportional == pytest.approx(5.0, abs=1e-12)


# ---- feedforward, applied value, conditional integration ---------------------------------
def test_a_second_setpoint_change_presets_by_the_map_between_the_two_setpoints():
    ctrl = SwitchingPI(SwitchingPIConfig(kp=(0.0,), ki=(0.0,), region_bounds=(),
                                         feedforward_temperatures=PAPER_FEEDFORWARD[0],
                                         feedforward_inputs=PAPER_FEEDFORWARD[1]))
    ctrl.update(39.5, 29.6)  # first setpoint: from the measurement, 0 -> 1 V
    assert ctrl.output == pytest.approx(1.0)
    step = ctrl.update(48.7, 35.0)  # then from the old setpoint: + (2 - 1) V, not from 35 degC
    assert step.integral == pytest.approx(2.0, abs=1e-12)


def test_the_applied_value_equal_to_the_laws_output_lets_it_integrate():
    ctrl = single(kp=(0.0,), ki=(1.0,))
    ctrl.reset(1.0)
    for k in range(1, 4):  # the bench holds exactly what the law asked: no limitation
        step = ctrl.update(41.0, 40.0, applied=ctrl.output)
        assert step.integral == pytest.approx(1.0 + 0.05 + 0.1 * (k - 1), abs=1e-12)


def test_a_bench_held_half_a_volt_below_the_law_stops_the_integrator():
    ctrl = single(kp=(0.0,), ki=(1.0,))
    ctrl.reset(0.5)
    step = ctrl.update(41.0, 40.0, applied=0.0)  # the watchdog held 0 V, not 0.5 V
    assert step.integral == 0.5  # the integrator does not move (no + 0.05 V)


def test_clamped_with_a_zero_error_it_integrates_the_last_half_step():
    ctrl = single(kp=(0.0,), ki=(2.0,))
    ctrl.reset(4.0)
    ctrl.update(41.0, 40.0)  # e = 1: 4.0 + 0.1 -> clamped, the error pushes out: held 4.0
    step = ctrl.update(40.0, 40.0)  # e = 0: 4.0 + 0.1 (the previous error's half) -> clamped
    assert step.output == 4.095
    assert step.integral == 4.095  # e = 0 does not push further out: integrated (and clamped)


def test_a_small_excess_with_a_small_error_still_holds_the_integrator():
    ctrl = single(kp=(1.0,), ki=(0.1,))
    ctrl.reset(4.0)
    step = ctrl.update(40.2, 40.0)  # e = 0.2: v = 0.2 + 4.0 + 0.001 -> 0.106 V over the top
    assert (step.output, step.integral) == (4.095, 4.0)


def test_clamped_at_a_raised_lower_limit_the_integrator_holds():
    ctrl = single(kp=(1.0,), ki=(0.5,), output_min=0.5)
    ctrl.reset(0.8)
    step = ctrl.update(39.5, 40.0)  # e = -0.5: v = -0.5 + 0.8 - 0.0125 -> below 0.5 V
    assert step.output == 0.5
    assert step.integral == 0.8


def test_the_velocity_form_has_no_proportional_part_to_report():
    ctrl = controller_class(VELOCITY)(SwitchingPIConfig())
    step = ctrl.update(40.0, 38.0)
    assert step.proportional == 0.0 and step.integral == step.output


def test_a_non_finite_input_is_refused_naming_both():
    with pytest.raises(ValueError) as err:
        SwitchingPI().update(math.nan, 30.0)
    assert str(err.value) == ("refusing non-finite input (setpoint=nan, measurement=30.0); "
                              "controller state unchanged")


# ---- regions at reset, and when gains change at run time ---------------------------------
@pytest.mark.parametrize("u,region", [(0.5, 0), (1.0, 1), (1.5, 1), (2.0, 2), (2.5, 2)])
def test_reset_starts_in_the_region_of_its_output_without_hysteresis(u, region):
    ctrl = SwitchingPI()
    ctrl.reset(u)
    assert ctrl.region == region


def test_a_fresh_controller_takes_new_gains_without_an_error_or_a_jump():
    for form in (POSITIONAL, VELOCITY):
        ctrl = controller_class(form)(SwitchingPIConfig())
        ctrl.reset(1.5)
        ctrl.reconfigure(SwitchingPIConfig(kp=(2.0, 2.0, 2.0)))
        assert ctrl.output == 1.5 and ctrl.region == 1


def in_region_three():
    ctrl = SwitchingPI()
    ctrl.reset(2.5)
    ctrl.update(50.0, 49.8)  # e = 0.2: 1.8 * 0.2 + 2.5 + ...: inside the limits
    assert ctrl.region == 2
    return ctrl


def test_new_gains_in_region_three_are_bumpless_and_keep_the_region():
    ctrl = in_region_three()
    before = ctrl.update(50.0, 49.8)
    ctrl.reconfigure(SwitchingPIConfig(kp=(0.5, 0.7, 3.0), ki=(0.11, 0.13, 0.12)))
    assert ctrl.region == 2
    after = ctrl.update(50.0, 49.8)  # the same error: only the new Ki's half step moves it
    assert after.output == pytest.approx(before.output + 0.12 * TS / 2 * (0.2 + 0.2),
                                         abs=1e-9)


def test_fewer_regions_at_run_time_move_to_the_last_one_without_a_jump():
    ctrl = in_region_three()
    before = ctrl.update(50.0, 49.8)
    ctrl.reconfigure(SwitchingPIConfig(kp=(1.3, 2.5), ki=(0.11, 0.2), region_bounds=(1.0,)))
    assert ctrl.region == 1
    after = ctrl.update(50.0, 49.8)
    assert after.region == 1
    assert after.output == pytest.approx(before.output + 0.2 * TS / 2 * (0.2 + 0.2), abs=1e-9)


# ---- bumpless transfer while clamped at the bottom ---------------------------------------
def test_bumpless_at_the_lower_limit_keeps_an_integrator_that_is_already_low_enough():
    """The old law is clamped at 0 V (1.0 * -2 + 1.5 < 0); the new law (Kp 2) is clamped
    too with the integrator as it is (2 * -2 + 1.5 < 0), so it is kept, not raised to the
    highest value that would still clamp (0 + 4)."""
    assert bumpless_integral(1.5, -2.0, 1.0, 2.0, 0.0, 4.095) == 1.5
