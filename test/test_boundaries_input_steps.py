"""``input_steps``' bounds, each read just below, on and just above: the region of a level
(eq. 2: I is u < b1, II b1 <= u < b2, III u >= b2), the step threshold (a change larger than
it is a step), and ``choose_method``'s limits (at most 50 steps, each held at least 50
samples at the median, for ``steps``)."""

import math

import numpy as np
import pytest

from pt326_identification.identification.input_steps import (
    InputStep,
    choose_method,
    find_steps,
    region_name,
    region_of_level,
)

BOUNDS = (1.0, 2.0)  # a PT326's b1, b2 (V)


def below(x):
    return math.nextafter(x, -math.inf)


def above(x):
    return math.nextafter(x, math.inf)


@pytest.mark.parametrize("level,region", [
    (below(1.0), 0), (1.0, 1), (above(1.0), 1),
    (below(2.0), 1), (2.0, 2), (above(2.0), 2),
    (-1e9, 0), (1e9, 2),
])
def test_a_level_on_a_bound_is_in_the_region_above_it(level, region):
    assert region_of_level(level, BOUNDS) == region
    assert region_of_level(level, list(BOUNDS)) == region  # any sequence of bounds


def test_without_bounds_every_level_is_region_one():
    assert region_of_level(5.0, ()) == 0


@pytest.mark.parametrize("index,name", [(0, "I"), (2, "III"), (9, "X"), (10, "11")])
def test_regions_are_named_as_the_paper_numbers_them(index, name):
    assert region_name(index) == name


@pytest.mark.parametrize("change,steps", [(0.0999, 0), (0.1, 0), (0.1001, 1)])
def test_a_change_is_a_step_only_above_the_threshold(change, steps):
    u = np.r_[np.zeros(60), np.full(60, change), np.full(60, change)]
    # the input's span sets the default threshold; an explicit one of 0.1 V here
    assert len(find_steps(u, threshold=0.1)) == steps


@pytest.mark.parametrize("last,steps", [(98.0 + 1e-9, 1), (98.0, 1), (98.0 - 1e-9, 2)])
def test_the_default_threshold_is_two_percent_of_the_span(last, steps):
    # span 100: threshold 2 (exact in floating point); the second change is 100 - last
    u = np.r_[np.zeros(60), np.full(60, 100.0), np.full(60, last)]
    assert len(find_steps(u)) == steps


def staircase(steps, hold):
    """``steps`` steps between 0 and 1 V, each held ``hold`` samples."""
    return np.repeat(np.arange(steps + 1) % 2, hold).astype(float)


@pytest.mark.parametrize("steps,method", [(49, "steps"), (50, "steps"), (51, "general")])
def test_at_most_fifty_steps_is_a_staircase(steps, method):
    assert len(find_steps(staircase(steps, 60))) == steps
    assert choose_method(staircase(steps, 60)) == method


@pytest.mark.parametrize("hold,method", [(49, "general"), (50, "steps"), (51, "steps")])
def test_a_staircase_holds_each_level_at_least_fifty_samples(hold, method):
    assert choose_method(staircase(6, hold)) == method


# ---- where a step starts, ends and settles (written against make mutation's survivors) ------
def test_a_ramp_is_one_step_from_the_sample_before_it_to_where_it_stops():
    u = np.r_[np.zeros(18), 0.05, 0.4, 0.8, 1.02, np.ones(28), np.zeros(30)]
    # the ramp 0.05 -> 0.4 -> 0.8 -> 1.02 (changes > 0.1 at 19, 20, 21), held at 1.0 from 22
    assert find_steps(u, threshold=0.1) == [InputStep(19, 50, 0.05, 1.0),
                                            InputStep(50, 79, 1.0, 0.0)]


def test_a_step_held_two_samples_settles_where_the_change_ends():
    # threshold 0.25: 1.0 -> 1.25 is not a change (not above it), 1.25 -> 0 is the next step
    u = [0.0, 0.0, 0.0, 1.0, 1.25, 0.0, 0.0, 0.0]
    assert find_steps(u, threshold=0.25) == [InputStep(3, 5, 0.0, 1.125),
                                             InputStep(5, 7, 1.25, 0.0)]


def test_a_ramp_into_the_last_sample_ends_there():
    u = np.r_[np.zeros(10), 0.5, 1.0]
    assert find_steps(u, threshold=0.1) == [InputStep(10, 11, 0.0, 1.0)]


def test_the_default_threshold_is_from_the_span_not_the_level():
    u = np.r_[np.full(60, 10.0), np.full(60, 11.0), np.full(60, 10.9)]  # span 1 V: 0.02 V
    assert [(s.before, s.after) for s in find_steps(u)] == [(10.0, 11.0), (11.0, 10.9)]


def test_no_input_has_no_steps():
    assert find_steps([]) == [] and find_steps(np.full(10, 2.0)) == []
    assert choose_method(np.full(10, 2.0)) == "general"


class Recording:
    def __init__(self, u):
        self.u = u


def test_choose_method_takes_a_recording_or_its_input_and_the_threshold_given():
    u = staircase(6, 60)  # 0/1 V levels
    assert choose_method(Recording(u)) == choose_method(u) == "steps"
    assert choose_method(u, threshold=2.0) == "general"  # no change above 2 V: no steps


def test_the_last_step_runs_to_the_end_of_the_record_and_is_not_counted_as_held():
    short_last = np.r_[np.zeros(10), np.ones(60), np.zeros(10)]  # held 60, then 10 to the end
    assert choose_method(short_last) == "steps"
    # a short step before a two-sample last one is counted: median of 60 and 10 is under 50
    short_before_last = np.r_[np.zeros(10), np.ones(60), np.zeros(10), np.ones(2)]
    assert choose_method(short_before_last) == "general"
