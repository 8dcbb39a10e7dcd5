"""The switching laws after the split into ``controllers/``, exactly: the parameter round trip
with every field away from its default, the limits message, the velocity law's step by hand,
and a reset with a previous error (written against the survivors of ``make mutation``)."""

from dataclasses import fields

import pytest

from pt326_control.controllers import ConfigError
from pt326_control.controllers.positional_pi import PositionalSwitchingPI
from pt326_control.controllers.switching_pi import SwitchingPIConfig, region_of
from pt326_control.controllers.velocity_pi import VelocitySwitchingPI

CUSTOM = SwitchingPIConfig(kp=(0.5, 0.4, 0.3), ki=(0.05, 0.04, 0.03), region_bounds=(1.5, 3.0),
                           output_min=0.1, output_max=4.0, sample_time=0.2, hysteresis=0.1,
                           feedforward_temperatures=(30.0, 40.0, 50.0),
                           feedforward_inputs=(1.0, 2.0, 3.0), derivative_time=0.15,
                           derivative_filter=0.25)


def test_every_field_survives_the_parameter_round_trip():
    values = CUSTOM.to_parameters()
    assert values["use_feedforward"] is True
    assert values["feedforward_temperatures"] == [30.0, 40.0, 50.0]
    assert values["feedforward_inputs"] == [1.0, 2.0, 3.0]
    assert SwitchingPIConfig.from_parameters(values) == CUSTOM


def test_feedforward_off_gives_empty_tables_and_no_table_parameters():
    values = {**CUSTOM.to_parameters(), "use_feedforward": False}
    config = SwitchingPIConfig.from_parameters(values)
    assert config.feedforward_temperatures == () and config.feedforward_inputs == ()
    plain = SwitchingPIConfig().to_parameters()
    assert plain["use_feedforward"] is False and "feedforward_temperatures" not in plain
    assert "feedforward_inputs" not in plain


def test_the_output_limits_message():
    values = {**CUSTOM.to_parameters(), "output_limits": [0.0, 1.0, 2.0]}
    with pytest.raises(ConfigError) as caught:
        SwitchingPIConfig.from_parameters(values)
    assert str(caught.value) == "output_limits must be [min, max], got [0.0, 1.0, 2.0]"


def test_the_velocity_law_s_step_by_hand():
    c = SwitchingPIConfig()
    law = VelocitySwitchingPI(c)
    law.reset(output=1.0, error=2.0)
    region = region_of(1.0, c.region_bounds, 0, 0.0)
    kp, ki, ts = c.kp[region], c.ki[region], c.sample_time
    v = 1.0 + (kp + ki * ts / 2) * 3.0 + (ki * ts / 2 - kp) * 2.0
    step = law.update(40.0, 37.0)
    assert (step.output, step.region, step.error, step.proportional, step.integral,
            step.unsaturated) == (pytest.approx(c.clamp(v)), region, 3.0, 0.0,
                                  pytest.approx(c.clamp(v)), pytest.approx(v))
    assert step.switched is False and law.region == region


def test_the_velocity_law_switches_region_and_says_so():
    c = SwitchingPIConfig()
    law = VelocitySwitchingPI(c)
    law.reset(output=c.output_max)  # in the top region
    top = law.region
    assert top == len(c.region_bounds)
    step = law.update(25.0, 40.0, applied=0.0)  # the bench held 0 V: region I from now
    assert step.region == 0 and step.switched is True
    assert law.update(25.0, 40.0, applied=0.0).switched is False


def test_the_velocity_law_starts_from_what_the_bench_applied():
    c = SwitchingPIConfig()
    law = VelocitySwitchingPI(c)
    law.reset(output=3.0)
    step = law.update(40.0, 40.0, applied=0.5)  # no error: the output stays where it was held
    assert step.output == pytest.approx(0.5)


def test_a_positional_reset_with_a_previous_error_presets_the_integrator():
    c = SwitchingPIConfig()
    law = PositionalSwitchingPI(c)
    law.reset(output=2.0, error=1.5)
    kp = c.kp[law.region]
    assert law._integral == pytest.approx(c.clamp(2.0 - kp * 1.5))
    assert law._e_prev == 1.5 and law._ep_prev == 1.5 and law.output == 2.0
    law.reset(output=2.0)
    assert law._integral == 2.0 and law._e_prev is None and law._ep_prev is None


def test_the_step_telemetry_word_for_word():
    law = VelocitySwitchingPI(SwitchingPIConfig())
    law.reset(output=4.0)
    step = law.update(70.0, 30.0)  # far below: saturated at the top
    assert step.telemetry() == {"error_degC": "40.000", "output_V": "4.0950",
                                "proportional_V": "0.0000", "integral_V": "4.0950",
                                "saturated": True}
    calm = PositionalSwitchingPI(SwitchingPIConfig()).update(40.0, 40.0)
    assert calm.telemetry()["saturated"] is False


def test_the_law_reads_its_config_from_parameters_and_every_field_is_a_parameter():
    assert VelocitySwitchingPI.config_from_parameters(CUSTOM.to_parameters()) == CUSTOM
    assert PositionalSwitchingPI.config_from_parameters(CUSTOM.to_parameters()) == CUSTOM
    # the round trip above covers every field: CUSTOM differs from the default in each one
    # (derived from the dataclass, so a new field must be added to CUSTOM to pass)
    default = SwitchingPIConfig()
    same = [f.name for f in fields(SwitchingPIConfig)
            if getattr(CUSTOM, f.name) == getattr(default, f.name)]
    assert same == []
    # and every field is a parameter: the law's own, or one the loop declares
    names = set(SwitchingPIConfig.field_names())
    assert names == set(PositionalSwitchingPI.parameters.names) | {"output_limits",
                                                                   "sample_time"}
    assert set(CUSTOM.to_parameters()) == names
