"""The driver's loop without ROS: sequencing, lock-step, watchdog, faults and reopen, shutdown."""

import math

import pytest

from pt326_driver.bench.backends.simulated import SimulatedBackend
from pt326_driver.bench.bench_loop import BenchLoop
from pt326_driver.bench.interlocks import HeaterInterlock, InterlockConfig
from pt326_sim.plant import PT326Plant

from fakes import ScriptedBench


def loop(backend=None, lockstep=True, **interlock):
    b = backend or SimulatedBackend(PT326Plant(seed=0))
    bench = BenchLoop(b, HeaterInterlock(InterlockConfig(**interlock)), 0.1, lockstep, 0.5)
    bench.open()
    return bench


def test_lockstep_publishes_the_first_sample_and_advances_only_on_its_answer():
    bench = loop()
    tick = bench.start(now=0.0)
    assert tick.clock == 0.0 and tick.voltage is not None and tick.applied is None
    tick = bench.command(2.0, now=0.01)
    # the answer: the held command for the sample that passed, then /clock, then the sample
    assert tick.applied == 2.0 and tick.clock == pytest.approx(0.1) and bench.samples == 2
    bench.pause()  # the end of a run: commands still reach the heater, no new sample
    last = bench.command(3.0, now=0.02)
    assert last.voltage is None and bench.samples == 2 and bench.backend.plant.command == 3.0


def test_a_missing_answer_times_out_and_is_counted():
    bench = loop()
    bench.start(now=0.0)
    assert bench.watch(now=0.4).voltage is None
    tick = bench.watch(now=0.6)
    assert tick.voltage is not None and bench.handshake.missed == 1


def test_the_watchdog_cuts_the_heater_and_says_so_once():
    bench = loop(lockstep=False, command_timeout_samples=3)
    bench.start(0.0)
    bench.command(3.0, 0.0)
    applied, warnings = [], []
    for k in range(6):
        tick = bench.step(0.1 * k)
        applied.append(tick.applied)
        warnings += [t for level, t in tick.logs if level == "warn"]
    assert applied == [3.0, 3.0, 0.0, 0.0, 0.0, 0.0]
    assert len(warnings) == 1 and "heater held at 0 V" in warnings[0]
    tick = bench.command(1.0, 1.0)
    assert any("back" in t for _, t in tick.logs) and bench.applied == 1.0


def test_an_io_error_turns_the_heater_off_and_stops_the_samples_until_reopened():
    b = ScriptedBench()
    bench = loop(b, lockstep=False)
    bench.start(0.0)
    bench.command(2.0, 0.0)
    b.fail_all()  # unplugged
    tick = bench.step(0.1)
    assert bench.fault and tick.voltage is None and tick.applied is None
    assert any(level == "error" for level, _ in tick.logs) and bench.applied == 0.0
    assert bench.health().level == 2
    assert bench.reopen_if_faulted().logs == [] and bench.fault  # still unplugged
    b.fail_all(False)  # plugged in again
    tick = bench.reopen_if_faulted()
    assert bench.fault is None and b.heater[-1] == 0.0 and "0 V written" in tick.logs[0][1]
    assert bench.step(0.2).voltage == 1.0


def test_an_over_temperature_sample_trips_and_writes_zero_before_publishing():
    b = ScriptedBench()
    bench = loop(b, lockstep=False, trip_temperature=40.0)
    bench.start(0.0)
    bench.command(4.0, 0.0)
    b.signal = 2.0  # eq. (1): 42.5 degC
    tick = bench.step(0.1)
    assert bench.interlock.tripped and b.heater[-1] == 0.0 and tick.voltage == 2.0
    assert any("over-temperature" in t for level, t in tick.logs if level == "error")


def test_a_non_finite_command_is_refused_and_changes_nothing():
    bench = loop(lockstep=False)
    bench.start(0.0)
    bench.command(1.5, 0.0)
    tick = bench.command(math.nan, 0.0)
    assert tick.logs[0][0] == "warn" and bench.applied == 1.5


def test_shutdown_writes_zero_once_and_nothing_after_it():
    b = ScriptedBench()
    bench = loop(b, lockstep=False)
    bench.start(0.0)
    bench.command(3.0, 0.0)
    assert bench.shutdown() == (True, "driver stopped: heater at 0 V")
    assert bench.shutdown()[0]  # safe to call twice
    n = len(b.heater)
    assert bench.command(4.0, 1.0).applied is None and bench.step(1.0).voltage is None
    assert len(b.heater) == n and bench.applied == 0.0


def test_lockstep_needs_a_simulated_bench():
    b = ScriptedBench()
    b.simulated = False
    with pytest.raises(ValueError, match="simulated backend"):
        BenchLoop(b, HeaterInterlock(), 0.1, lockstep=True)


def test_real_time_counts_the_periods_a_stalled_machine_skipped_and_keeps_the_plant_in_time():
    bench = loop(lockstep=False, command_timeout_samples=3)
    bench.start(now=100.0)
    bench.command(2.0, now=100.01)
    assert bench.step(now=100.1).logs == [] and bench.missed_deadlines == 0
    tick = bench.step(now=100.2 + 0.004)  # jitter well inside a period is no miss
    assert bench.missed_deadlines == 0 and tick.voltage is not None
    plant_time = bench.backend.plant.time
    tick = bench.step(now=100.6)  # four periods since the last tick: three went by unticked
    assert bench.missed_deadlines == 3
    assert [level for level, _ in tick.logs] == ["warn", "warn"]  # the miss; the watchdog
    assert "3 sample period(s)" in tick.logs[0][1]
    # the simulated plant lived through all four periods, as a real bench would
    assert bench.backend.plant.time == pytest.approx(plant_time + 0.4)
    assert bench.sim_time == pytest.approx(0.6)
    # ...and the command watchdog counted them: 6 periods without a command > 3
    assert tick.applied == 0.0 and bench.interlock.watchdog_expired
    assert bench.health().values["missed_deadlines"] == 3


def test_a_tick_dispatched_twice_takes_no_second_sample_and_is_counted():
    bench = loop(lockstep=False)
    bench.start(now=5.0)
    bench.command(1.0, now=5.01)
    assert bench.step(now=5.1).voltage is not None
    samples, plant_time = bench.samples, bench.backend.plant.time
    early = bench.step(now=5.102)  # the same tick again, 2 ms later
    assert early.voltage is None and early.applied is None and early.logs == []
    assert (bench.samples, bench.backend.plant.time, bench.early_ticks) == (
        samples, plant_time, 1)
    assert bench.step(now=5.2).voltage is not None  # the next one is on time, no miss
    assert bench.missed_deadlines == 0 and bench.health().values["early_ticks"] == 1


def test_the_first_tick_after_start_is_no_missed_deadline():
    """The executor dispatches the first tick when it starts spinning, off the timer's grid:
    0.17 s to the second tick at every driver start (measured) is no missed deadline; the
    same gap later is one."""
    bench = BenchLoop(SimulatedBackend(plant=PT326Plant(seed=0)), HeaterInterlock(), 0.1)
    bench.open()
    bench.start(100.0)
    def missed(tick):
        return [text for _, text in tick.logs if "missed deadlines" in text]
    assert missed(bench.step(now=100.05)) == []  # the first tick, at the executor's start
    assert missed(bench.step(now=100.223)) == [] and bench.missed_deadlines == 0
    assert missed(bench.step(now=100.323)) == []
    tick = bench.step(now=100.496)  # 0.173 s again, now a period went by unticked
    assert bench.missed_deadlines == 1 and len(missed(tick)) == 1
