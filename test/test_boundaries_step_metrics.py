"""The sign of every signed step metric, against responses known in closed form.

Conventions (pt326_control.step_metrics): the steady-state error is r - y (the controller's
e = setpoint - measurement): positive when the temperature sits below its setpoint, whatever
the step's direction; the overshoot is measured in the step's direction (a fall that goes
below its target overshoots), in % of the step, and is never negative; rise and settling
times and IAE are never negative; from/to keep the step's direction."""

import numpy as np
import pytest

from pt326_control.step_metrics import format_table, step_metrics

DT, TAU = 0.1, 3.0
T = np.arange(0, 200, DT)
STEP_AT = 100.0


def response(r0, r1, final, overshoot=0.0):
    """r0 until STEP_AT, then towards ``final`` (first order, or second order with the given
    fractional overshoot); the setpoint steps r0 -> r1."""
    s = np.clip(T - STEP_AT, 0, None)
    if overshoot:
        zeta = -np.log(overshoot) / np.sqrt(np.pi ** 2 + np.log(overshoot) ** 2)
        wn = 1.0
        wd = wn * np.sqrt(1 - zeta ** 2)
        shape = 1 - np.exp(-zeta * wn * s) * (np.cos(wd * s) + zeta / np.sqrt(1 - zeta ** 2)
                                               * np.sin(wd * s))
    else:
        shape = 1 - np.exp(-s / TAU)
    y = np.where(T < STEP_AT, r0, r0 + (final - r0) * shape)
    r = np.where(T < STEP_AT, r0, r1)
    return y, r


def the_step(y, r):
    rows = step_metrics(T, y, r, smooth_s=DT)
    assert len(rows) == 2
    return rows[1]


@pytest.mark.parametrize("r0,r1,final,sign", [
    (35.0, 45.0, 44.7, +1),  # rising, settles below the setpoint: r - y > 0
    (35.0, 45.0, 45.3, -1),  # rising, settles above it
    (45.0, 35.0, 35.3, -1),  # falling, stops short above the setpoint: r - y < 0
    (45.0, 35.0, 34.7, +1),  # falling, goes past it and stays below
])
def test_steady_state_error_is_setpoint_minus_measurement(r0, r1, final, sign):
    m = the_step(*response(r0, r1, final))
    assert m.steady_state_error_degC == pytest.approx(sign * 0.3, abs=1e-6)
    assert (m.from_degC, m.to_degC) == (r0, r1)
    assert m.iae_degC_s > 0


def test_the_table_prints_the_error_with_its_sign():
    below = the_step(*response(35.0, 45.0, 44.7))
    above = the_step(*response(35.0, 45.0, 45.3))
    table = format_table([below, above])
    assert table.splitlines()[2].split()[-2] == "0.300"
    assert table.splitlines()[3].split()[-2] == "-0.300"


@pytest.mark.parametrize("r0,r1", [(35.0, 45.0), (45.0, 35.0)])
def test_overshoot_is_positive_past_the_target_in_either_direction(r0, r1):
    m = the_step(*response(r0, r1, r1, overshoot=0.2))
    assert m.overshoot_pct == pytest.approx(20.0, abs=0.5)
    assert m.rise_time_s > 0 and m.settling_time_s > m.rise_time_s


@pytest.mark.parametrize("r0,r1,final", [(35.0, 45.0, 44.7), (45.0, 35.0, 35.3),
                                         (35.0, 45.0, 45.0), (45.0, 35.0, 35.0)])
def test_a_response_that_stops_short_or_just_arrives_has_no_negative_overshoot(r0, r1, final):
    m = the_step(*response(r0, r1, final))
    assert m.overshoot_pct == 0.0


def test_a_response_mirrored_about_its_setpoint_flips_only_the_error_sign():
    """y and 2r - y: the same distance from the setpoint on the other side."""
    y, r = response(35.0, 45.0, 44.7)
    a = the_step(y, r)
    b = the_step(2 * r - y, r)
    assert b.steady_state_error_degC == pytest.approx(-a.steady_state_error_degC, abs=1e-12)
    assert b.iae_degC_s == pytest.approx(a.iae_degC_s, rel=1e-12)
    # (2r - y rises from 35 to 45.3 after the step: no longer the same shape, so rise and
    # overshoot are not compared)


def test_a_step_mirrored_in_direction_keeps_every_metric_but_the_error_sign():
    """35 -> 45 settling 0.3 below, and its mirror image 45 -> 35 settling 0.3 above (the
    temperature axis turned over): rise, overshoot, settling and IAE are equal; the error's
    sign turns over with the axis."""
    y, r = response(35.0, 45.0, 44.9, overshoot=0.1)
    up = the_step(y, r)
    down = the_step(80.0 - y, 80.0 - r)
    assert (down.from_degC, down.to_degC) == (45.0, 35.0)
    for name in ("rise_time_s", "overshoot_pct", "settling_time_s"):
        assert getattr(down, name) == pytest.approx(getattr(up, name), abs=1e-9), name
    assert down.iae_degC_s == pytest.approx(up.iae_degC_s, rel=1e-12)
    assert down.steady_state_error_degC == pytest.approx(-up.steady_state_error_degC,
                                                         abs=1e-12)
    assert up.steady_state_error_degC > 0 and up.settling_time_s is not None


# ---- the bounds: which steps get time metrics, which stretches are steps ------------------
@pytest.mark.parametrize("size,timed", [(0.5 - 1e-9, False), (0.5, True), (0.5 + 1e-9, True)])
def test_time_metrics_start_at_a_step_of_min_step(size, timed):
    y, r = response(40.0, 40.0 + size, 40.0 + size)
    m = the_step(y, r)
    assert (m.rise_time_s is not None, m.settling_time_s is not None) == (timed, timed)
    assert (m.overshoot_pct is not None) == timed
    assert m.steady_state_error_degC == pytest.approx(0.0, abs=1e-6)  # always given


@pytest.mark.parametrize("samples,targets", [(2, [35.0, 35.0]), (3, [35.0, 40.0, 35.0]),
                                              (4, [35.0, 40.0, 35.0])])
def test_a_setpoint_held_fewer_than_three_samples_is_not_a_step(samples, targets):
    r = np.full(len(T), 35.0)
    r[1000:1000 + samples] = 40.0  # a blip of ``samples`` samples, then back to 35
    got = step_metrics(T, r.copy(), r, smooth_s=DT)
    assert [m.to_degC for m in got] == targets


@pytest.mark.parametrize("n,ok", [(2, False), (3, True)])
def test_three_samples_are_the_least_a_run_can_have(n, ok):
    t, y = np.arange(n) * DT, np.full(n, 35.0)
    if ok:
        assert len(step_metrics(t, y, y)) == 1
    else:
        with pytest.raises(ValueError, match="at least 3"):
            step_metrics(t, y, y)
