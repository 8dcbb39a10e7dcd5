"""``bench_loop``'s counts and thresholds, each read just below, on and just above: a real-time
tick is early under half a period after the last and a period is missed from one and a half
periods on (whole periods by rounding), the lock-step answer is overdue strictly after
``lockstep_timeout``, and the watchdog's warning comes on exactly the timeout sample, once."""

import math

import pytest

from pt326_driver.bench.bench_loop import BenchLoop
from pt326_driver.bench.interlocks import HeaterInterlock, InterlockConfig
from pt326_driver.ros.health import ERROR, OK, WARN

from fakes import ScriptedBench

TS = 0.125  # binary-exact, so half and one and a half periods are exact too
T0 = 10.0


def below(x):
    return math.nextafter(x, -math.inf)


def above(x):
    return math.nextafter(x, math.inf)


def real_time(**interlock):
    loop = BenchLoop(ScriptedBench(), HeaterInterlock(InterlockConfig(**interlock)), TS)
    loop.open()
    loop.start(T0 - TS)
    loop.step(T0 - TS)  # the first tick, the executor's start: its interval to the next is
    # one period whatever its length (no missed deadline), so the grid starts at the second
    loop.command(2.0, T0)
    loop.step(T0)  # the second tick: on the grid from here
    return loop


@pytest.mark.parametrize("at,sample", [(below(T0 + TS / 2), False), (T0 + TS / 2, False),
                                       (above(T0 + TS / 2), True)])
def test_a_tick_under_half_a_period_after_the_last_is_early_not_a_sample(at, sample):
    loop = real_time()
    samples = loop.samples
    tick = loop.step(at)
    assert (loop.samples == samples + 1) == sample
    assert loop.early_ticks == (0 if sample else 1) and loop.missed_deadlines == 0
    assert (tick.voltage is not None) == sample


@pytest.mark.parametrize("at,missed", [(below(T0 + 1.5 * TS), 0), (T0 + 1.5 * TS, 1),
                                       (above(T0 + 1.5 * TS), 1), (T0 + 3 * TS, 2)])
def test_periods_are_missed_from_one_and_a_half_periods_on(at, missed):
    loop = real_time()
    sim_time = loop.sim_time
    tick = loop.step(at)
    assert loop.missed_deadlines == missed and loop.early_ticks == 0
    assert loop.sim_time == pytest.approx(sim_time + (missed + 1) * TS)  # the plant kept time
    warned = [text for level, text in tick.logs if level == "warn" and "missed" in text]
    assert len(warned) == (1 if missed else 0)


@pytest.mark.parametrize("at,advanced", [(below(0.5), False), (0.5, False), (above(0.5), True)])
def test_lockstep_moves_on_only_strictly_after_the_timeout(at, advanced):
    loop = BenchLoop(ScriptedBench(), HeaterInterlock(), 0.1, lockstep=True,
                     lockstep_timeout=0.5)
    loop.open()
    loop.start(0.0)  # the first sample, waiting for its answer from t = 0
    tick = loop.watch(at)
    assert loop.samples == (2 if advanced else 1)
    assert loop.handshake.missed == (1 if advanced else 0)
    assert (tick.clock is not None) == advanced


@pytest.mark.parametrize("samples,warned,level", [(2, False, OK), (3, True, WARN),
                                                  (4, True, WARN)])
def test_the_watchdog_warns_on_exactly_the_timeout_sample_and_once(samples, warned, level):
    loop = real_time(command_timeout_samples=3)
    loop.command(2.0, T0)  # a fresh command: the count starts again
    logs = []
    for k in range(1, samples + 1):
        logs += [text for _, text in loop.step(T0 + k * TS).logs]
    watchdog = [t for t in logs if t.startswith("no actuator_command")]
    assert watchdog == (["no actuator_command for 3 samples: heater held at 0 V"] if warned
                        else [])
    assert loop.applied == (0.0 if warned else 2.0)
    assert loop.health().level == level


# ---- the counts add up; the health of a stopped loop (against make mutation's survivors) -----
def test_missed_periods_and_early_ticks_add_up_over_the_run():
    loop = real_time(command_timeout_samples=10)
    tick = loop.step(T0 + 3 * TS)  # two periods missed
    assert tick.logs == [("warn", "2 sample period(s) went by without a tick (0.375 s since "
                                  "the last): missed deadlines")]
    loop.step(T0 + 5 * TS)  # one more
    assert loop.missed_deadlines == 3
    loop.step(T0 + 5 * TS + TS / 4)
    loop.step(T0 + 5 * TS + TS / 4)
    assert loop.early_ticks == 2


def test_a_stopped_loop_says_whether_the_heater_is_confirmed_off():
    loop = real_time()
    assert loop.shutdown()[0]
    health = loop.health()
    assert (health.level, health.message) == (OK, "stopped: heater at 0 V")
    failing = ScriptedBench()
    loop = BenchLoop(failing, HeaterInterlock(), TS)
    loop.open()
    failing.fail = {"write", "close"}
    assert not loop.shutdown()[0]
    health = loop.health()
    assert (health.level, health.message) == (ERROR, "stopped, but 0 V could not be "
                                                     "confirmed: switch the heater off at the "
                                                     "bench")
