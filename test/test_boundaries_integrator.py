"""The positional law's integrator at its bounds: it never leaves the output range (README:
"it never leaves the output range"), under random errors, setpoint changes (feedforward
presets), region switches, saturation at both limits, a derivative path and a driver that
holds the heater elsewhere; and the anti-windup condition is what keeps it where it was while
the output is clamped (a test that fails with the condition removed or inverted).

The controller's names are imported here only, to be easy to follow when they move."""

import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pt326_control.controllers.positional_pi import PositionalSwitchingPI as SwitchingPI
from pt326_control.controllers.switching_pi import SwitchingPIConfig
from pt326_sim.facts import STAIRCASE_INPUTS, STAIRCASE_TEMPERATURES

PAPER_FEEDFORWARD = (STAIRCASE_TEMPERATURES, STAIRCASE_INPUTS)


#: Examples per property; fewer under mutation testing (bench/mutation.py), where the suite
#: runs once per mutant.
EXAMPLES = int(os.environ.get("PT326_HYPOTHESIS_EXAMPLES", "200"))
DETERMINISTIC = settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
                         suppress_health_check=[HealthCheck.too_slow])

temperatures = st.floats(min_value=-50.0, max_value=150.0, allow_nan=False)
applied = st.one_of(st.none(), st.floats(min_value=-1.0, max_value=5.0, allow_nan=False))
samples = st.lists(st.tuples(temperatures, temperatures, applied), min_size=1, max_size=100)


@st.composite
def configs(draw):
    """The paper's bench, or random gains, limits, bounds, feedforward and derivative."""
    lo = draw(st.sampled_from([0.0, 0.5]))
    hi = draw(st.sampled_from([4.095, 3.0]))
    kp = tuple(draw(st.floats(0.0, 5.0)) for _ in range(3))
    ki = tuple(draw(st.floats(0.0, 2.0)) for _ in range(3))
    ff = draw(st.booleans())
    ff_inputs = tuple(min(max(u, lo), hi) for u in PAPER_FEEDFORWARD[1])
    return SwitchingPIConfig(
        kp=kp, ki=ki, output_min=lo, output_max=hi,
        hysteresis=draw(st.sampled_from([0.0, 0.05])),
        feedforward_temperatures=PAPER_FEEDFORWARD[0] if ff else (),
        feedforward_inputs=ff_inputs if ff else (),
        derivative_time=draw(st.sampled_from([0.0, 0.2])))


@DETERMINISTIC
@given(config=configs(), samples=samples, start=st.floats(-1.0, 5.0))
def test_the_integrator_never_leaves_the_output_range(config, samples, start):
    ctrl = SwitchingPI(config)
    ctrl.reset(start)
    lo, hi = config.output_min, config.output_max
    for setpoint, measurement, held in samples:
        step = ctrl.update(setpoint, measurement, held)
        assert lo <= step.integral <= hi, (setpoint, measurement, held, step)
        assert lo <= step.output <= hi
        assert step.output == min(max(step.unsaturated, lo), hi)


@DETERMINISTIC
@given(samples=samples)
def test_the_integrator_never_leaves_the_range_on_the_papers_bench(samples):
    ctrl = SwitchingPI(SwitchingPIConfig(feedforward_temperatures=PAPER_FEEDFORWARD[0],
                                         feedforward_inputs=PAPER_FEEDFORWARD[1],
                                         derivative_time=0.2))
    for setpoint, measurement, held in samples:
        step = ctrl.update(setpoint, measurement, held)
        assert 0.0 <= step.integral <= 4.095


def test_an_error_that_reverses_after_a_saturated_push_cannot_carry_the_integrator_out():
    """The hand-made case behind the property: a large error, then a smaller one of the
    other sign. The Tustin increment Ki Ts/2 (e[k] + e[k-1]) is still positive (+3.5 V), the
    output is back inside the range, and without the final clamp the integrator would end at
    7.5 V, far above the 4.095 V the heater can take."""
    cfg = SwitchingPIConfig(kp=(1.0,), ki=(2.0,), region_bounds=())
    ctrl = SwitchingPI(cfg)
    ctrl.reset(4.0)
    first = ctrl.update(0.0, -40.0)  # e = 40: clamped at the top, integrator held at 4.0
    assert (first.output, first.integral) == (4.095, 4.0)
    step = ctrl.update(0.0, 5.0)  # e = -5: 4.0 + 2 * 0.05 * 35 = 7.5 V before the clamp
    assert step.output == pytest.approx(-5.0 + 7.5, abs=1e-12)  # inside: not clamped
    assert step.integral == 4.095


# ---- the anti-windup condition: conditional integration ----------------------------------
def single(kp=1.3, ki=0.11):
    return SwitchingPI(SwitchingPIConfig(kp=(kp,), ki=(ki,), region_bounds=()))


def test_saturated_high_the_integrator_does_not_move_and_the_output_leaves_the_limit_at_once():
    ctrl = single()
    steps = [ctrl.update(40.0, 30.0) for _ in range(600)]  # e = 10: 13 V asked, 4.095 given
    assert all(s.output == 4.095 for s in steps)
    # the first sample integrates 0.11 * 0.05 * (10 + 0) = 0.055 V, but the output is clamped
    # and the error pushes it further up: the integrator stays at 0 throughout
    assert [s.integral for s in steps] == [0.0] * 600
    # the error drops to 1 degC: the output is the proportional part plus the unchanged
    # integrator (plus one Tustin increment), not a wound-up 4.095 V
    step = ctrl.update(31.0, 30.0)
    assert step.output == pytest.approx(1.3 * 1.0 + 0.11 * 0.1 / 2 * (1.0 + 10.0), abs=1e-12)


def test_saturated_low_the_integrator_does_not_move_either():
    ctrl = single()
    ctrl.reset(2.0)  # integrator at 2 V
    steps = [ctrl.update(30.0, 40.0) for _ in range(600)]  # e = -10: -11 V asked, 0 V given
    assert all(s.output == 0.0 for s in steps)
    assert [s.integral for s in steps] == [2.0] * 600
    step = ctrl.update(39.5, 40.0)  # e = -0.5
    assert step.output == pytest.approx(2.0 - 1.3 * 0.5 + 0.11 * 0.05 * (-0.5 - 10.0),
                                        abs=1e-12)


def test_clamped_but_the_error_pulling_back_inside_integrates():
    """The condition's other half: clamped at the top while the error pulls the output back
    inside, the integrator does integrate (up to the limit here), it is not held."""
    ctrl = single(kp=0.1, ki=1.0)
    ctrl.reset(4.0)
    s1 = ctrl.update(40.0, 30.0)  # e = 10: v = 1 + 4.0 + 0.5 -> clamped, held at 4.0
    assert (s1.output, s1.integral) == (4.095, 4.0)
    s2 = ctrl.update(29.0, 30.0)  # e = -1: I = 4.0 + 0.05 * 9 = 4.45, v = 4.35 -> clamped,
    assert s2.output == 4.095       # but e pulls inside: it integrates (4.45, clamped)
    assert s2.integral == 4.095     # (held, it would have stayed at 4.0)
    s3 = ctrl.update(29.0, 30.0)  # e = -1 again: -0.1 V, inside the range now
    assert s3.integral == pytest.approx(4.095 - 0.1, abs=1e-12)
    assert s3.output == pytest.approx(4.095 - 0.1 - 0.1, abs=1e-12)


def test_unsaturated_the_integrator_integrates_every_sample():
    ctrl = single(kp=0.1, ki=0.5)
    ctrl.reset(1.0)
    integrals = [ctrl.update(31.0, 30.0).integral for _ in range(10)]  # e = 1
    expected = 1.0 + 0.5 * 0.05 * (1.0 + 0.0) + 0.5 * 0.1 * np.arange(10)
    assert np.allclose(integrals, expected, atol=1e-12)
    assert math.isclose(integrals[-1], 1.0 + 0.025 + 0.45)
