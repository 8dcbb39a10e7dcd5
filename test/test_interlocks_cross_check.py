"""The driver's temperature cross-check, exactly (no ROS): the temperature the loop sees against
the driver's own conversion of the same samples. A curve the calibration rules let in (eq. (1)
offset by 5 degC) trips it in one second of samples; the one-sample lag of lock-step, a late
answer, the start and a lone late temperature never do."""

import math

import pytest

from pt326_driver.bench.bench_loop import BenchLoop
from pt326_driver.bench.calibration import Calibration
from pt326_driver.bench.interlocks import (
    CROSS_CHECK_LAG_SAMPLES,
    HeaterInterlock,
    InterlockConfig,
    TemperatureCrossCheck,
)
from pt326_driver.ros.health import ERROR

from fakes import ScriptedBench as Bench

EQ1 = Calibration()
OFFSET_5 = Calibration((0.072, -0.3033, 2.2459, 38.1792 + 5.0))


def ramp(n, v0=0.0, dv=0.01):
    """A heating bench's measured signal: 0.01 V a sample (faster than the PT326's air)."""
    return [v0 + dv * k for k in range(n)]


def run(signals, published_for, lag=1, config=None):
    """Sample after sample; the temperature of sample k reaches the driver after sample
    k + lag was taken. Returns the interlock and the sample at which it tripped (None)."""
    il = HeaterInterlock(config or InterlockConfig())
    il.accept_command(2.0)
    for k, v in enumerate(signals):
        il.observe(v)
        if k >= lag:
            for t in published_for(k - lag, signals[k - lag]):
                il.observe_published(t)
        if il.tripped:
            return il, k
    return il, None


@pytest.mark.parametrize("lag", range(0, CROSS_CHECK_LAG_SAMPLES + 1))
def test_the_right_calibration_never_trips_whatever_the_lag_up_to_the_window(lag):
    il, tripped_at = run(ramp(600), lambda k, v: [EQ1.temperature(v)], lag)
    assert tripped_at is None and il.output() == 2.0
    assert il.cross_check.disagreeing_samples == 0


def test_nothing_is_compared_before_the_first_sample_of_the_driver():
    check = TemperatureCrossCheck(margin=2.0, samples=1)
    assert check.published(-40.0) is False and check.last_published is None
    check.sample(40.0)
    assert check.published(-40.0) is True


def test_a_curve_offset_by_5_degc_trips_after_exactly_one_second_of_samples():
    config = InterlockConfig(cross_check_samples=10)
    il, tripped_at = run(ramp(40), lambda k, v: [OFFSET_5.temperature(v)], 1, config)
    assert tripped_at == 10  # the first answer compared in sample 1: its 10th disagreement
    assert il.output() == 0.0 and il.trip_cause == "cross-check"
    cc = il.cross_check
    assert cc.last_published == pytest.approx(cc.last_own + 5.0, abs=0.05)
    assert il.trip_reason == (
        f"temperature cross-check: temperature says {cc.last_published:.2f} degC, the "
        f"driver's conversion of the measured signal {cc.last_own:.2f} degC, more than 2 degC "
        "apart for 10 samples (calibration's coefficients must equal the driver's "
        "calibration_coefficients); heater off until reset")


def test_one_sample_short_of_a_second_does_not_trip_and_an_agreeing_sample_starts_again():
    config = InterlockConfig(cross_check_samples=10)
    bad = set(range(0, 9)) | set(range(10, 19))  # 9 wrong, 1 right, 9 wrong

    def published(k, v):
        return [(OFFSET_5 if k in bad else EQ1).temperature(v)]
    il, tripped_at = run(ramp(30), published, 1, config)
    assert tripped_at is None and il.output() == 2.0


def test_samples_without_a_temperature_neither_count_nor_end_the_run():
    config = InterlockConfig(cross_check_samples=4)
    # temperatures arrive only at every third sample (a stalled calibration node)
    il, tripped_at = run(ramp(30), lambda k, v: [OFFSET_5.temperature(v)] if k % 3 == 0
                         else [], 1, config)
    assert tripped_at == 1 + 3 * 3  # the 4th disagreeing sample


def test_a_second_calibration_node_beside_the_right_one_trips_too():
    il, tripped_at = run(ramp(40), lambda k, v: [EQ1.temperature(v), OFFSET_5.temperature(v)],
                         1, InterlockConfig(cross_check_samples=10))
    assert tripped_at == 10 and il.output() == 0.0


def test_a_non_finite_temperature_disagrees():
    il, tripped_at = run(ramp(20), lambda k, v: [math.nan], 1,
                         InterlockConfig(cross_check_samples=5))
    assert tripped_at == 5


def test_within_the_margin_is_agreement():
    config = InterlockConfig(cross_check_margin=2.0, cross_check_samples=3)
    il, tripped_at = run([1.0] * 20, lambda k, v: [EQ1.temperature(v) + 2.0], 1, config)
    assert tripped_at is None
    il, tripped_at = run([1.0] * 20, lambda k, v: [EQ1.temperature(v) + 2.01], 1, config)
    assert tripped_at == 3


def test_the_trip_is_latched_and_resets_only_once_the_two_agree():
    config = InterlockConfig(cross_check_samples=3)
    il, tripped_at = run([1.0] * 10, lambda k, v: [OFFSET_5.temperature(v)], 1, config)
    assert il.tripped
    il.observe(1.0)
    il.observe_published(OFFSET_5.temperature(1.0))
    ok, why = il.reset_trip()
    assert not ok and il.tripped and why.startswith(
        "the published temperature (45.19 degC) still differs from the driver's conversion "
        "(40.19 degC) by more than 2 degC")
    il.observe(1.0)
    il.observe_published(EQ1.temperature(1.0))  # the calibration put right
    ok, why = il.reset_trip()
    assert ok and not il.tripped and il.output() == 0.0  # off until a fresh command
    il.accept_command(1.5)
    assert il.output() == 1.5
    for _ in range(5):  # agreeing from now on: no trip
        il.observe(1.0)
        il.observe_published(EQ1.temperature(1.0))
    assert not il.tripped


def test_the_loop_writes_0_v_at_once_and_its_status_names_both_values():
    bench = Bench(signal=1.0)
    loop = BenchLoop(bench, HeaterInterlock(InterlockConfig(cross_check_samples=2)), 0.1)
    loop.open()
    loop.start(0.0)
    loop.command(3.0, 0.0)
    assert loop.temperature(0.0).logs == []  # before any sample: nothing to compare
    loop.step(0.1)
    assert loop.temperature(OFFSET_5.temperature(1.0)).logs == []
    loop.step(0.2)
    tick = loop.temperature(OFFSET_5.temperature(1.0))
    assert [level for level, _ in tick.logs] == ["error"]
    assert "45.19 degC" in tick.logs[0][1] and "40.19 degC" in tick.logs[0][1]
    assert bench.writes[-1] == 0.0 and loop.applied == 0.0
    health = loop.health()
    assert health.level == ERROR and health.message == tick.logs[0][1]
    assert health.values["published_temperature_degC"] == "45.19"
    assert health.values["temperature_degC"] == "40.19"
    assert loop.command(3.0, 0.25).logs == [] and bench.writes[-1] == 0.0


def test_nothing_is_checked_after_shutdown():
    loop = BenchLoop(Bench(), HeaterInterlock(InterlockConfig(cross_check_samples=1)), 0.1)
    loop.open()
    loop.start(0.0)
    loop.step(0.1)
    loop.shutdown()
    assert loop.temperature(-100.0).logs == [] and not loop.interlock.tripped
