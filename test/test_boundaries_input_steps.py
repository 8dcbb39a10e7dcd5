"""``input_steps``' bounds, each read just below, on and just above: the region of a level
(eq. 2: I is u < b1, II b1 <= u < b2, III u >= b2), the step threshold (a change larger than
it is a step), and ``choose_method``'s limits (at most 50 steps, each held at least 50
samples at the median, for ``steps``)."""

import math

import numpy as np
import pytest

from pt326_identification.identification.input_steps import (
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
