"""The switching PI law (eq. 3): Tustin discretisation, switching, anti-windup, validation."""

import math

import control
import numpy as np
import pytest

from pt326_control.controllers import controller_class
from pt326_control.controllers.base import ConfigError
from pt326_control.controllers.positional_pi import PositionalSwitchingPI as SwitchingPI
from pt326_control.controllers.switching_pi import SwitchingPIConfig, region_of
from pt326_control.controllers.velocity_pi import VelocitySwitchingPI

TS = 0.1


def single_region(kp, ki, form, limits=(-1e9, 1e9)):
    return controller_class(form)(SwitchingPIConfig(kp=(kp,), ki=(ki,), region_bounds=(),
                                         output_min=limits[0], output_max=limits[1]))


@pytest.mark.parametrize("form", ["positional", "velocity"])
@pytest.mark.parametrize("kp,ki", [(1.3, 0.11), (1.5, 0.13), (1.8, 0.12)])
def test_unsaturated_law_equals_control_c2d_tustin(form, kp, ki):
    pi = control.tf([kp, ki], [1, 0])
    pi_z = control.c2d(pi, TS, method="tustin")
    rng = np.random.default_rng(0)
    e = rng.normal(size=200)
    ref = control.forced_response(pi_z, T=np.arange(200) * TS, U=e).outputs
    ctrl = single_region(kp, ki, form)
    ours = np.array([ctrl.update(err, 0.0).output for err in e])
    assert np.allclose(ours, ref, atol=1e-9)


def test_region_is_chosen_by_the_previous_actuator_value():
    assert region_of(0.5, (1.0, 2.0), 0, 0.0) == 0
    assert region_of(1.0, (1.0, 2.0), 0, 0.0) == 1  # 1 <= u < 2 is region II
    assert region_of(2.0, (1.0, 2.0), 0, 0.0) == 2  # u >= 2 is region III
    assert region_of(0.99, (1.0, 2.0), 2, 0.0) == 0


def test_hysteresis_stops_chatter_at_a_bound():
    assert region_of(1.04, (1.0, 2.0), 0, 0.05) == 0
    assert region_of(1.06, (1.0, 2.0), 0, 0.05) == 1
    assert region_of(0.96, (1.0, 2.0), 1, 0.05) == 1
    assert region_of(0.94, (1.0, 2.0), 1, 0.05) == 0


def test_controller_uses_the_gains_of_the_active_region():
    ctrl = SwitchingPI()
    ctrl.reset(1.5)  # region II
    step = ctrl.update(40.0, 39.0)
    assert step.region == 1
    assert step.proportional == pytest.approx(1.5 * 1.0)
    ctrl.reset(2.5)  # region III
    assert ctrl.update(40.0, 39.0).proportional == pytest.approx(1.8)


def drive_through_a_switch(form):
    """Ramp the output up through the region I/II bound; return (outputs, switch index)."""
    ctrl = controller_class(form)(SwitchingPIConfig(hysteresis=0.0))
    ctrl.reset(0.0)
    outs, switch_at = [], None
    for k in range(400):
        step = ctrl.update(45.5, 45.0)  # constant 0.5 degC error: the integrator ramps u up
        outs.append(step.output)
        if step.switched and switch_at is None:
            switch_at = k
    return np.array(outs), switch_at


def test_no_actuator_jump_at_a_region_switch():
    outs, k = drive_through_a_switch("positional")
    assert k is not None
    ramp = np.median(np.diff(outs[:k]))  # the output's normal change per sample
    jump = outs[k] - outs[k - 1]
    assert k > 10 and ramp > 0
    # without bumpless transfer the jump would be (1.5 - 1.3) * 0.5 = 0.1 V on top
    assert abs(jump - ramp) < 0.01


def test_no_windup_while_saturated():
    ctrl = SwitchingPI()
    for _ in range(3000):  # five minutes of a large positive error: output pinned at the top
        step = ctrl.update(70.0, 30.0)
    assert step.output == pytest.approx(4.095)
    assert step.integral <= 4.095
    # the error reverses: the output must leave the limit at once, not after unwinding
    outs = [ctrl.update(40.0, 45.0).output for _ in range(3)]
    assert outs[0] < 4.095 - 1.0


def test_paper_form_discards_the_proportional_excess():
    """The literal velocity form: after a saturated rise, the output collapses far below
    the positional law's (the reason the default form exists)."""
    paper = VelocitySwitchingPI(SwitchingPIConfig())
    ours = SwitchingPI()
    for ctrl in (paper, ours):
        ctrl.reset(0.5)
    errors = list(np.linspace(10, 1, 50))  # a rise under saturation, error shrinking
    for e in errors:
        p, o = paper.update(e, 0.0), ours.update(e, 0.0)
    assert p.output < o.output - 1.0


def test_output_always_within_limits():
    ctrl = SwitchingPI()
    rng = np.random.default_rng(1)
    for e in rng.normal(scale=30, size=2000):
        u = ctrl.update(e, 0.0).output
        assert 0.0 <= u <= 4.095


@pytest.mark.parametrize("sp,y", [(math.nan, 30.0), (40.0, math.nan), (math.inf, 30.0),
                                  (40.0, -math.inf)])
def test_non_finite_inputs_are_refused_and_change_nothing(sp, y):
    ctrl = SwitchingPI()
    ctrl.update(40.0, 38.0)
    before = (ctrl.output, ctrl._integral, ctrl._e_prev, ctrl.region)
    with pytest.raises(ValueError):
        ctrl.update(sp, y)
    assert (ctrl.output, ctrl._integral, ctrl._e_prev, ctrl.region) == before


@pytest.mark.parametrize("changes,reason", [
    (dict(kp=(1.3, -1.5, 1.8)), "negative"),
    (dict(ki=(0.11, 0.13, -0.1)), "negative"),
    (dict(region_bounds=(2.0, 1.0)), "increasing"),
    (dict(region_bounds=(1.0, 1.0)), "increasing"),
    (dict(kp=(1.3, 1.5)), "same length"),
    (dict(region_bounds=(1.0,)), "one entry fewer"),
    (dict(output_min=4.0, output_max=1.0), "inverted"),
    (dict(kp=(1.3, math.nan, 1.8)), "finite"),
    (dict(ki=(0.11, math.inf, 0.12)), "finite"),
    (dict(sample_time=0.0), "sample_time"),
    (dict(hysteresis=-0.1), "hysteresis"),
    (dict(hysteresis=0.6), "hysteresis"),
])
def test_bad_configurations_are_refused_with_a_reason(changes, reason):
    with pytest.raises(ConfigError, match=reason):
        SwitchingPIConfig().with_changes(**changes)


def test_an_unknown_form_is_refused_naming_the_known_ones():
    with pytest.raises(ConfigError, match="unknown controller form 'anti_windup'.*positional"):
        controller_class("anti_windup")


def test_run_time_gain_change_is_bumpless():
    ctrl = SwitchingPI()
    ctrl.reset(0.5)
    for _ in range(20):
        before = ctrl.update(36.0, 35.0).output
    ctrl.reconfigure(SwitchingPIConfig().with_changes(kp=(3.0, 3.0, 3.0)))
    after = ctrl.update(36.0, 35.0)
    assert abs(after.output - before) < 0.02
    assert after.proportional == pytest.approx(3.0)


FF = SwitchingPIConfig().with_changes(feedforward_temperatures=(29.6, 39.5, 48.7, 59.0),
                                      feedforward_inputs=(0.0, 1.0, 2.0, 3.0))


def test_feedforward_map_is_piecewise_linear_and_extrapolated_within_limits():
    assert FF.feedforward(39.5) == pytest.approx(1.0)
    assert FF.feedforward(44.1) == pytest.approx(1.5)
    assert FF.feedforward(69.3) == pytest.approx(4.0)  # past the last point, same slope
    assert FF.feedforward(100.0) == 4.095 and FF.feedforward(0.0) == 0.0
    assert SwitchingPIConfig().feedforward(40.0) is None


def test_after_a_saturated_rise_the_output_lands_on_the_feedforward():
    """A big step saturates; as the error closes the output comes down to u_ff(r), not to
    the input the old setpoint needed (which is where conditional integration alone lands)."""
    def land(config):
        ctrl = SwitchingPI(config)
        ctrl.reset(0.55)  # settled at 35 degC, holding the input that keeps it there
        for _ in range(600):
            ctrl.update(35.0, 35.0)
        for e in np.linspace(10.0, 0.0, 60):  # the rise to 45 degC, saturated
            out = ctrl.update(45.0, 45.0 - e).output
        return out

    # (the last, unsaturated samples of the rise integrate a little on top)
    assert land(FF) == pytest.approx(FF.feedforward(45.0), abs=0.15)
    assert land(SwitchingPIConfig()) < FF.feedforward(45.0) - 0.5


def test_bumpless_switch_while_clamped_keeps_the_integrator():
    ctrl = SwitchingPI(FF)
    ctrl.update(45.0, 29.6)  # first setpoint: integrator preset to u_ff(45) - u_ff(29.6)
    preset = ctrl._integral
    step = ctrl.update(45.0, 29.7)  # clamped at the top, region I -> III
    assert step.switched and step.output == 4.095
    assert step.integral == pytest.approx(preset)  # not thrown away by (Kp_old - Kp_new) e


@pytest.mark.parametrize("changes,reason", [
    (dict(feedforward_temperatures=(30.0, 40.0), feedforward_inputs=(0.0,)), "same length"),
    (dict(feedforward_temperatures=(30.0,), feedforward_inputs=(0.0,)), "two points"),
    (dict(feedforward_temperatures=(40.0, 30.0), feedforward_inputs=(0.0, 1.0)), "increasing"),
    (dict(feedforward_temperatures=(30.0, 40.0), feedforward_inputs=(1.0, 0.5)), "decrease"),
    (dict(feedforward_temperatures=(30.0, 40.0), feedforward_inputs=(0.0, 9.0)), "limits"),
])
def test_bad_feedforward_maps_are_refused(changes, reason):
    with pytest.raises(ConfigError, match=reason):
        SwitchingPIConfig().with_changes(**changes)


PD = SwitchingPIConfig().with_changes(kp=(1.0,), ki=(0.0,), region_bounds=(), derivative_time=0.2,
                                      derivative_filter=0.3, output_min=-100.0, output_max=100.0)


def test_derivative_acts_on_the_measurement_slope():
    ctrl = SwitchingPI(PD)
    for k in range(100):  # the temperature falls at 2 degC/s towards a setpoint of 40
        step = ctrl.update(40.0, 50.0 - 0.2 * k)
    # P path: Kp (e - Td dy/dt) = 1.0 * (e + 0.2 * 2.0), the filter having converged
    assert step.proportional == pytest.approx(step.error + 0.4, abs=1e-6)


def test_derivative_gives_no_kick_on_a_setpoint_step():
    ctrl = SwitchingPI(PD)
    for _ in range(20):
        ctrl.update(40.0, 40.0)
    step = ctrl.update(45.0, 40.0)
    assert step.proportional == pytest.approx(5.0)  # Kp e only: y did not move


def test_without_derivative_time_the_filter_has_no_effect():
    a = SwitchingPI(PD.with_changes(derivative_time=0.0))
    b = SwitchingPI(PD.with_changes(derivative_time=0.0, derivative_filter=5.0))
    ys = 40 + np.sin(np.arange(50) / 3.0)
    assert [a.update(41.0, y).output for y in ys] == [b.update(41.0, y).output for y in ys]


def test_integrator_holds_while_the_driver_holds_the_heater_off():
    """The driver's watchdog or trip wrote 0 V instead of the law's output: no windup."""
    ctrl = SwitchingPI()
    ctrl.reset(1.5)
    ctrl.update(45.0, 44.0)
    # the first held sample may move it once (the region follows the applied 0 V, bumplessly)
    before = ctrl.update(45.0, 44.0, applied=0.0).integral
    for _ in range(600):  # a minute held at 0 V by the driver while the error stays
        step = ctrl.update(45.0, 44.0, applied=0.0)
    assert step.integral == pytest.approx(before)
    free = SwitchingPI()
    free.reset(1.5)
    for _ in range(600):
        last = free.update(45.0, 44.0)
    assert last.integral > before + 0.5  # the same minute with the heater on integrates


def test_region_is_chosen_by_the_applied_value():
    ctrl = SwitchingPI()
    ctrl.reset(2.5)  # the law thinks region III
    assert ctrl.update(45.0, 44.0, applied=0.5).region == 0  # the bench held 0.5 V: region I


def test_run_time_gain_change_is_bumpless_with_the_derivative_on():
    cfg = SwitchingPIConfig().with_changes(derivative_time=0.2)
    ctrl = SwitchingPI(cfg)
    ctrl.reset(1.5)
    for k in range(50):  # rising at 1 degC/s, region II
        before = ctrl.update(50.0, 40.0 + 0.1 * k).output
    ctrl.reconfigure(cfg.with_changes(kp=(1.5, 3.0, 3.0)))
    after = ctrl.update(50.0, 45.0).output
    ramp = 0.1 * 1.5  # what one more sample changes anyway (Kp * dy)
    assert abs(after - before) < ramp + 0.05


def test_forget_history_drops_the_derivative_across_a_gap():
    cfg = PD
    ctrl = SwitchingPI(cfg)
    for _ in range(10):
        ctrl.update(40.0, 40.0)
    ctrl.forget_history()
    step = ctrl.update(40.0, 40.5)  # a 0.5 degC jump after the gap: no derivative kick
    assert step.proportional == pytest.approx(-0.5)


def test_one_region_is_written_as_two_equal_laws_that_behave_the_same():
    one = SwitchingPIConfig(kp=(0.8,), ki=(0.05,), region_bounds=())
    values = one.to_parameters()
    assert values["region_bounds"] == [4.095] and values["kp"] == [0.8, 0.8]
    values.update(form="positional", setpoint_limits=[25.0, 70.0], temperature_timeout=1.0)
    two = SwitchingPIConfig.from_parameters(values)
    a, b = SwitchingPI(one), SwitchingPI(two)
    for k in range(300):
        y = 30.0 + 0.05 * k
        assert a.update(45.0, y).output == b.update(45.0, y).output
