"""The process models' edges (found by mutation testing, docs/mutation.md): parameters on
the bounds of what is accepted, each refusal word for word, the default initial input of a
simulation, a one-sample input, the exact dead-time discretisation at a whole number of
samples and just past it, the double-pole limit and the naming of the lags."""

import math

import control
import numpy as np
import pytest

from pt326_identification.identification.process_models import (
    FirstOrderModel,
    SecondOrderModel,
    fit_percent,
    simulate,
)


@pytest.mark.parametrize("make,reason", [
    (lambda: FirstOrderModel(math.nan, 1.0), "model parameters must be finite"),
    (lambda: FirstOrderModel(1.0, 0.0), "need tau > 0 and theta >= 0, got tau=0.0, theta=0.0"),
    (lambda: FirstOrderModel(1.0, 1.0, -0.1),
     "need tau > 0 and theta >= 0, got tau=1.0, theta=-0.1"),
    (lambda: SecondOrderModel(1.0, math.inf, 1.0), "model parameters must be finite"),
    (lambda: SecondOrderModel(1.0, 0.0, 1.0),
     "need tau1, tau2 > 0 and theta >= 0, got tau1=0.0, tau2=1.0, theta=0.0"),
    (lambda: SecondOrderModel(1.0, 1.0, 0.0),
     "need tau1, tau2 > 0 and theta >= 0, got tau1=1.0, tau2=0.0, theta=0.0"),
    (lambda: SecondOrderModel(1.0, 1.0, 1.0, -0.1),
     "need tau1, tau2 > 0 and theta >= 0, got tau1=1.0, tau2=1.0, theta=-0.1"),
    (lambda: simulate(FirstOrderModel(1.0, 1.0), [], 0.1), "u must be a non-empty 1-D array"),
    (lambda: simulate(FirstOrderModel(1.0, 1.0), [[1.0]], 0.1),
     "u must be a non-empty 1-D array"),
])
def test_each_refusal_says_why_word_for_word(make, reason):
    with pytest.raises(ValueError) as err:
        make()
    assert str(err.value) == reason


def test_no_dead_time_is_accepted():
    assert FirstOrderModel(1.0, 1.0, 0.0).theta == 0.0
    assert SecondOrderModel(1.0, 2.0, 1.0, 0.0).theta == 0.0


def test_a_one_sample_input_is_simulated_and_starts_at_rest_on_its_first_value():
    m = FirstOrderModel(2.0, 1.0)
    assert simulate(m, [3.0], 0.1, y_initial=5.0).tolist() == [5.0]  # at rest: no change
    y = simulate(m, [1.0, 1.0, 2.0], 0.1, y_initial=5.0)  # u_initial defaults to u[0]
    assert y[:2].tolist() == [5.0, 5.0] and y[2] == 5.0  # the step acts from the next sample
    stepped = simulate(m, [1.0, 1.0], 0.1, u_initial=0.0)  # from rest at 0 instead
    assert stepped[1] == pytest.approx(2.0 * (1 - math.exp(-0.1)), abs=1e-12)


@pytest.mark.parametrize("theta", [0.3, 0.3 + 1e-7, 0.35])
def test_dead_time_discretisation_is_the_exact_zoh_response(theta):
    m = FirstOrderModel(8.0, 15.0, theta)
    g = m.discrete(0.1)
    assert g.dt == 0.1
    t = np.arange(200) * 0.1
    assert np.allclose(control.step_response(g, t).outputs, m.step_response(t), atol=1e-6)


def test_a_whole_number_of_samples_gives_a_pure_delay_with_one_numerator_term():
    g = FirstOrderModel(8.0, 15.0, 0.3).discrete(0.1)
    assert len(np.atleast_1d(np.squeeze(g.num[0][0]))) == 1
    assert len(np.atleast_1d(np.squeeze(g.den[0][0]))) == 5  # (z - a) z^3


def test_just_below_a_whole_number_of_samples_the_delay_is_not_rounded_down():
    m = FirstOrderModel(8.0, 15.0, 0.3 - 1e-7)
    t = np.arange(60) * 0.1
    assert np.allclose(control.step_response(m.discrete(0.1), t).outputs, m.step_response(t),
                       atol=1e-6)


def test_the_slower_lag_is_tau1_and_equal_lags_stay_as_given():
    m = SecondOrderModel(1.0, 0.2, 0.5)
    assert (m.tau1, m.tau2) == (0.5, 0.2)
    same = SecondOrderModel(1.0, 0.5, 0.5)
    assert (same.tau1, same.tau2) == (0.5, 0.5)


@pytest.mark.parametrize("tau2", [0.5, 0.5 * (1 - 1e-10), 0.5 * (1 - 1e-6), 0.4])
def test_second_order_step_response_on_and_near_the_double_pole(tau2):
    m = SecondOrderModel(2.0, 0.5, tau2)
    t = np.linspace(0, 5, 51)
    reference = control.step_response(m.transfer_function(), t).outputs  # state space
    assert np.allclose(m.step_response(t), reference, atol=1e-6)
    assert m.step_response([0.0])[0] == 0.0


def test_fit_percent_of_a_constant_record_is_not_a_number_and_of_integers_is_exact():
    assert math.isnan(fit_percent([2.0, 2.0, 2.0], [1.0, 2.0, 3.0]))
    assert fit_percent([1, 2, 3], [1, 2, 3]) == 100.0
    y = [-0.5, 0.5, -0.5, 0.5]  # a spread about the mean of exactly 1: a number, not NaN
    assert fit_percent(y, [0.0, 0.0, 0.0, 0.0]) == 0.0
