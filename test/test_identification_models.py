"""Process models, their exact sampled responses, and the simulation-error fit, at two very
different time scales (the paper's bench: 6-16 s; Ljung's dryer: sub-second)."""

import control
import numpy as np
import pytest

from pt326_identification.identification.input_steps import find_steps, region_of_level
from pt326_identification.identification.output_error_fit import FitError, Segment, fit_model
from pt326_identification.identification.process_models import (
    FirstOrderModel,
    SecondOrderModel,
    fit_percent,
    simulate,
)
from pt326_identification.tuning.loop_checks import closed_loop_step, linear_closed_loop


def test_discretisation_without_dead_time_is_control_c2d_zoh():
    m = FirstOrderModel(9.5, 6.5)
    ours = m.discrete(0.1)
    ref = control.c2d(control.tf([9.5], [6.5, 1.0]), 0.1, method="zoh")
    t = np.arange(300) * 0.1
    assert np.allclose(control.step_response(ours, t).outputs,
                       control.step_response(ref, t).outputs, atol=1e-12)


@pytest.mark.parametrize("theta", [0.0, 0.1, 0.25, 0.37, 1.0])
def test_discretised_model_and_simulation_agree_with_the_continuous_step(theta):
    m = FirstOrderModel(8.0, 15.0, theta)
    t = np.arange(200) * 0.1
    exact = 8.0 * (1 - np.exp(-np.maximum(t - theta, 0) / 15.0))
    assert np.allclose(simulate(m, np.ones(200), 0.1, u_initial=0.0), exact, atol=1e-12)
    assert np.allclose(control.step_response(m.discrete(0.1), t).outputs, exact, atol=1e-9)


def test_simulation_is_the_zoh_response_to_any_held_input():
    rng = np.random.default_rng(1)
    u = np.repeat(rng.uniform(0, 3, 40), 7)
    m = FirstOrderModel(10.0, 16.0)
    ref = control.forced_response(m.discrete(0.1), T=np.arange(len(u)) * 0.1, U=u).outputs
    assert np.allclose(simulate(m, u, 0.1, u_initial=0.0), ref, atol=1e-10)


def test_second_order_step_response_and_its_double_pole_limit():
    t = np.linspace(0, 5, 51)
    a = SecondOrderModel(1.0, 0.26, 0.13, 0.24).step_response(t)
    b = SecondOrderModel(1.0, 0.13, 0.26, 0.24).step_response(t)  # same model, named in order
    assert np.allclose(a, b) and a[-1] == pytest.approx(1.0, abs=1e-6)
    assert np.all(a[t <= 0.24] == 0)
    near = SecondOrderModel(2.0, 0.5, 0.5 * (1 + 1e-7)).step_response(t)
    double = SecondOrderModel(2.0, 0.5, 0.5).step_response(t)
    assert np.allclose(near, double, atol=1e-6)


def test_fit_percent():
    y = np.array([1.0, 2.0, 3.0])
    assert fit_percent(y, y) == 100.0
    assert fit_percent(y, np.full(3, 2.0)) == pytest.approx(0.0)


@pytest.mark.parametrize("true,ts,n", [
    (FirstOrderModel(9.5, 6.5, 0.35), 0.1, 600),  # the paper's bench, region I
    (FirstOrderModel(0.96, 0.37, 0.22), 0.08, 500),  # the dryer's time scale
])
def test_fopdt_fit_recovers_a_known_model_at_either_time_scale(true, ts, n):
    rng = np.random.default_rng(0)
    u = np.repeat(rng.choice([0.0, 1.0], n // 10 + 1), 10)[:n]  # held input, not one step
    y = simulate(true, u, ts, 0.0, 20.0) + rng.normal(0, 0.01 * true.K, n)
    fit = fit_model("fopdt", [Segment(u, y, 0.0, 20.0)], ts)
    assert fit.model.K == pytest.approx(true.K, rel=0.03)
    assert fit.model.tau == pytest.approx(true.tau, rel=0.05)
    assert fit.model.theta == pytest.approx(true.theta, abs=0.3 * ts)
    assert fit.fit_percent > 95


def test_segments_are_fitted_together_each_from_its_own_initial_condition():
    true = FirstOrderModel(8.0, 15.0, 0.3)
    up = Segment(np.full(600, 2.0), simulate(true, np.full(600, 2.0), 0.1, 1.0, 40.0), 1.0, 40.0)
    down = Segment(np.full(600, 1.0), simulate(true, np.full(600, 1.0), 0.1, 2.0, 48.0), 2.0,
                   48.0)
    fit = fit_model("fopdt", [up, down], 0.1)
    assert fit.model.K == pytest.approx(8.0, rel=1e-4)
    assert fit.model.tau == pytest.approx(15.0, rel=1e-4)


def test_a_constant_input_cannot_be_fitted():
    with pytest.raises(FitError, match="never changes"):
        fit_model("fo", [Segment(np.ones(50), np.ones(50), 1.0, 1.0)], 0.1)


def test_steps_are_found_and_put_in_the_region_of_their_mid_level():
    u = np.repeat([0.0, 1.0, 2.0, 3.0, 2.0], 100)
    steps = find_steps(u)
    assert [(s.before, s.after) for s in steps] == [(0, 1), (1, 2), (2, 3), (3, 2)]
    assert [s.index for s in steps] == [100, 200, 300, 400]
    assert [region_of_level(s.mid_level, (1.0, 2.0)) for s in steps] == [0, 1, 2, 2]


def test_fast_closed_loop_step_equals_python_control_feedback():
    m = FirstOrderModel(8.0, 15.0, 0.37)
    t, fast = closed_loop_step(m, 1.5, 0.13, 0.1, 30.0)
    ref = control.step_response(linear_closed_loop(m, 1.5, 0.13, 0.1), t).outputs
    assert np.allclose(fast, ref, atol=1e-9)
