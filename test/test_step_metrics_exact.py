"""``step_metrics`` exactly: where each step starts from, which samples the steady-state
error averages, the overshoot measured against the setpoint (not the response's own final
value), integer input, the default smoothing and the table word for word (written against
the survivors of ``make mutation``)."""

import numpy as np
import pytest

from pt326_control.step_metrics import StepMetrics, format_table, step_metrics

DT = 0.1


def test_the_first_step_starts_from_the_first_measurement_the_others_from_the_setpoint():
    n = 300
    t = np.arange(n) * DT
    r = np.r_[np.full(100, 35.0), np.full(100, 45.0), np.full(100, 40.0)]
    y = np.r_[29.6, np.full(n - 1, 30.0)]  # y[0] differs from y[1] and from every setpoint
    rows = step_metrics(t, y, r, smooth_s=DT)
    assert [(m.from_degC, m.to_degC) for m in rows] == [(29.6, 35.0), (35.0, 45.0),
                                                        (45.0, 40.0)]


def test_a_step_after_a_one_sample_setpoint_starts_from_that_setpoint():
    r = np.r_[np.full(50, 35.0), 38.0, np.full(50, 45.0)]
    t = np.arange(len(r)) * DT
    rows = step_metrics(t, np.full(len(r), 30.0), r, smooth_s=DT)
    assert [(m.from_degC, m.to_degC) for m in rows] == [(30.0, 35.0), (38.0, 45.0)]


def test_a_step_from_sample_one_starts_from_the_setpoint_before_it():
    r = np.r_[30.0, np.full(60, 35.0)]
    t = np.arange(len(r)) * DT
    (row,) = step_metrics(t, np.full(len(r), 33.0), r, smooth_s=DT)  # sample 0 alone: no step
    assert (row.from_degC, row.to_degC) == (30.0, 35.0)


@pytest.mark.parametrize("offset", [0, 100])  # the first step, and one that starts later
def test_the_steady_state_error_is_the_mean_over_the_last_tenth_of_the_step(offset):
    r = np.r_[np.full(offset, 35.0), np.full(100, 40.0)]
    y = np.full(len(r), 40.0)
    y[-10] = 38.0  # the first of the last 10 samples: error 2; the 11th from the end: 5
    y[-11] = 35.0
    rows = step_metrics(np.arange(len(r)) * DT, y, r, smooth_s=DT)
    assert rows[-1].steady_state_error_degC == pytest.approx(0.2)


def test_a_short_step_averages_its_last_sample_only():
    r = np.r_[np.full(50, 35.0), np.full(15, 40.0)]
    y = np.full(len(r), 40.0)
    y[-2] = 38.0  # 15 samples: the last tenth is one sample
    rows = step_metrics(np.arange(len(r)) * DT, y, r, smooth_s=DT)
    assert rows[-1].steady_state_error_degC == 0.0


def test_overshoot_is_against_the_setpoint_not_the_response_s_final_value():
    t = np.arange(0, 100, DT)
    r = np.r_[np.full(100, 30.0), np.full(len(t) - 100, 40.0)]
    s = np.clip(t - 10.0, 0, None)
    # settles at 39.5 (short of 40) after peaking at 39.8: above its own final value only
    y = np.where(t < 10.0, 30.0, 30.0 + 9.5 * (1 - np.exp(-s / 2.0))
                 + 0.3 * np.exp(-((s - 8.0) ** 2) / 4.0))
    m = step_metrics(t, y, r, smooth_s=DT)[-1]
    assert m.overshoot_pct == 0.0


def test_integer_input_gives_the_metrics_of_the_same_floats():
    r = [35] * 50 + [45] * 100
    y = [30] * 55 + [40] * 10 + [44] * 10 + [45] * 75
    t = [k / 10 for k in range(len(r))]
    as_ints = step_metrics(t, y, r)
    as_floats = step_metrics(t, np.asarray(y, float), np.asarray(r, float))
    assert as_ints == as_floats


def test_the_default_smoothing_is_one_second():
    rng = np.random.default_rng(0)
    t = np.arange(0, 60, DT)
    r = np.r_[np.full(100, 30.0), np.full(len(t) - 100, 40.0)]
    y = np.where(t < 10, 30.0, 40.0 - 10.0 * np.exp(-np.clip(t - 10, 0, None) / 3.0))
    y = y + rng.normal(0, 0.3, len(t))
    assert step_metrics(t, y, r) == step_metrics(t, y, r, smooth_s=1.0)
    assert step_metrics(t, y, r) != step_metrics(t, y, r, smooth_s=2.0)


def test_arrays_of_different_lengths_are_refused_word_for_word():
    with pytest.raises(ValueError) as caught:
        step_metrics([0, 1, 2], [1, 2, 3], [1, 2])
    assert str(caught.value) == "t, y and r must be arrays of the same length (at least 3)"


def test_the_table_word_for_word():
    rows = [StepMetrics(0.0, 29.6, 35.0, 2.25, 0.97, 3.4, 0.0123, 12.34),
            StepMetrics(100.0, 35.0, 35.2, None, None, None, -0.5, 1.5)]
    assert format_table(rows).splitlines() == [
        "  step (degC)     start s  rise s  overshoot %  settling s  ss error degC  IAE degC.s",
        "  " + "-" * 84,
        "   29.6 ->  35.0      0.0     2.2         0.97         3.4          0.012        12.3",
        "   35.0 ->  35.2    100.0       -            -           -         -0.500         1.5",
    ]
