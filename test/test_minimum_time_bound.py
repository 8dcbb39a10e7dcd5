"""The honest bound's search on units it had not met (``pt326_control.minimum_time``)."""

from dataclasses import replace

from pt326_control.minimum_time import TS, bound_overrides, minimum_time_step
from pt326_sim.units import unit_family


def test_a_slow_unit_has_a_bound():
    """A unit of the family (family seed 3, unit 1: 20.8 degC room) with its time constants
    x1.1, as commissioning's tuner slows its twin by two standard errors: a bang too short
    reaches 45 degC only after the 30 s window the search scores a candidate on. The search
    took "never reached" for "overshoots", found no longest bang and raised "no admissible
    input", and commission stopped with a fault in its tuning phase."""
    unit = unit_family(1, 3)[0]
    slow = replace(unit, time_constant_points=tuple((u, t * 1.1)
                                                    for u, t in unit.time_constant_points))
    step, y = minimum_time_step(bound_overrides(slow), 35.0, 45.0)
    assert step.bang_V == slow.input_max and step.bang_s > 0
    assert step.overshoot_pct <= 1.0 and step.raw_overshoot_pct <= 1.0
    # the noise-free response is in the 2 % band from its settling time on (a sample
    # early, and the 1 s smoothing aside), and the bang takes it most of the way there
    k = round(step.settling_time_s / TS) + round(1.0 / TS)
    assert abs(y[k:] - 45.0).max() <= 0.02 * (45.0 - step.from_degC)
    assert y[round(step.bang_s / TS)] > 35.0 + 0.8 * (45.0 - 35.0)
