"""Per-step metrics against responses whose numbers are known in closed form."""

import numpy as np
import pytest

from pt326_control.step_metrics import step_metrics


def test_first_order_step_metrics():
    tau, dt = 5.0, 0.1
    t = np.arange(0, 200, dt)
    r = np.where(t < 100, 35.0, 45.0)
    y = np.where(t < 100, 35.0, 35.0 + 10 * (1 - np.exp(-(t - 100) / tau)))
    m = step_metrics(t, y, r, smooth_s=dt)[1]
    assert (m.from_degC, m.to_degC) == (35.0, 45.0)
    assert m.rise_time_s == pytest.approx(tau * np.log(9), abs=0.15)  # 10-90 %
    assert m.settling_time_s == pytest.approx(tau * np.log(50), abs=0.15)  # 2 %
    assert m.overshoot_pct == pytest.approx(0.0, abs=1e-9)
    assert m.iae_degC_s == pytest.approx(10 * tau, rel=0.02)
    assert abs(m.steady_state_error_degC) < 1e-3


def test_overshoot_and_downward_steps():
    dt = 0.1
    t = np.arange(0, 100, dt)
    r = np.where(t < 50, 55.0, 45.0)
    s = t - 50
    zeta, wn = 0.5, 1.0
    wd = wn * np.sqrt(1 - zeta ** 2)
    step = 1 - np.exp(-zeta * wn * s) * (np.cos(wd * s) + zeta / np.sqrt(1 - zeta ** 2) *
                                         np.sin(wd * s))
    y = np.where(t < 50, 55.0, 55.0 - 10 * step)
    m = step_metrics(t, y, r, smooth_s=dt)[1]
    assert m.overshoot_pct == pytest.approx(100 * np.exp(-np.pi * zeta / np.sqrt(1 - zeta ** 2)),
                                            abs=0.5)


def test_noise_does_not_spoil_settling():
    rng = np.random.default_rng(0)
    t = np.arange(0, 200, 0.1)
    r = np.where(t < 100, 35.0, 45.0)
    y = np.where(t < 100, 35.0, 35.0 + 10 * (1 - np.exp(-(t - 100) / 5.0)))
    m = step_metrics(t, y + rng.normal(scale=0.1, size=len(t)), r)[1]
    assert m.settling_time_s == pytest.approx(5.0 * np.log(50), abs=2.0)


def test_mismatched_arrays_are_refused():
    with pytest.raises(ValueError):
        step_metrics([0, 1, 2], [1, 2], [1, 2, 3])


def test_a_run_that_starts_at_its_setpoint_has_no_time_metrics_but_no_error():
    rng = np.random.default_rng(1)
    t = np.arange(0, 60, 0.1)
    y = 40.0 + rng.normal(scale=0.05, size=len(t))
    (m,) = step_metrics(t, y, np.full(len(t), 40.0))
    assert m.rise_time_s is None and m.settling_time_s is None
    assert abs(m.steady_state_error_degC) < 0.05
