"""The driver's loop, exactly: a fresh loop's state and health, every health message and
value, the lines logged word for word, the shutdown that cannot confirm 0 V, the fault and
reopen path, the arbiter's block and the lock-step timeout's boundary (written against the
survivors of ``make mutation``)."""

import math

import pytest

from pt326_driver.bench.backends.base import BackendError
from pt326_driver.bench.bench_loop import BenchLoop
from pt326_driver.bench.command_arbiter import CommandArbiter
from pt326_driver.bench.interlocks import HeaterInterlock, InterlockConfig
from pt326_driver.ros.health import ERROR, OK, WARN

from fakes import ScriptedBench


def make(bench=None, lockstep=False, timeout=0.5, arbiter=None, **interlock):
    b = bench or ScriptedBench()
    loop = BenchLoop(b, HeaterInterlock(InterlockConfig(**interlock)), 0.1, lockstep, timeout,
                     arbiter)
    loop.open()
    return loop


FRESH_VALUES = {"samples": 0, "command_V": "0.0000", "output_V": "0.0000", "tripped": False,
                "held": False, "held_by": "-", "trip_temperature_degC": "75",
                "trip_reset_margin_degC": "5",
                "temperature_degC": "-", "published_temperature_degC": "-",
                "refused_commands": 0, "command_publishers": "-",
                "ignored_commands": 0, "missed_lockstep_samples": 0, "missed_deadlines": 0,
                "early_ticks": 0, "sim_time_s": "0.0",
                "backend": "test"}


def test_a_fresh_loop_is_at_rest_and_waits_for_a_controller():
    loop = make()
    assert (loop.samples, loop.sim_time, loop.started, loop.paused, loop.stopped, loop.fault,
            loop.heater_off_confirmed, loop.applied, loop.other_drivers) == (
        0, 0.0, False, False, False, None, False, 0.0, [])
    assert loop.lockstep_timeout == 0.5 and loop.sample_time == 0.1 and loop.lockstep is False
    assert isinstance(loop.arbiter, CommandArbiter) and loop.handshake.missed == 0
    health = loop.health()
    assert (health.level, health.message) == (WARN, "waiting for a controller to connect")
    assert health.values == FRESH_VALUES


def test_the_lockstep_refusal_message():
    with pytest.raises(ValueError) as caught:
        BenchLoop(ScriptedBench(simulated=False), HeaterInterlock(), 0.1, lockstep=True)
    assert str(caught.value) == "lockstep needs a simulated backend; real time cannot wait"
    BenchLoop(ScriptedBench(simulated=False), HeaterInterlock(), 0.1, lockstep=False)  # real time


def test_sampling_health_and_its_values():
    b = ScriptedBench(signal=2.0)
    loop = make(b)
    loop.start(0.0)
    assert loop.command(1.23456, 0.0).logs == []
    for k in range(2):
        loop.step(0.1 * (k + 1))
    health = loop.health()
    assert (health.level, health.message) == (OK, "sampling")
    assert health.values == {**FRESH_VALUES, "samples": 2, "command_V": "1.2346",
                             "output_V": "1.2346", "temperature_degC":
                             f"{loop.interlock.last_temperature:.2f}", "sim_time_s": "0.2"}
    assert b.calls[-1] == ("read",) and ("advance", 0.1) in b.calls


def test_refused_commands_are_reported_once_then_counted_afresh():
    loop = make()
    loop.start(0.0)
    loop.command(1.0, 0.0)
    tick = loop.command(math.nan, 0.0)
    assert tick.logs == [("warn", "refused non-finite actuator command nan")]
    loop.command(math.inf, 0.0)
    health = loop.health()
    assert (health.level, health.message) == (WARN, "refused 2 non-finite commands")
    assert health.values["refused_commands"] == 2
    again = loop.health()
    assert (again.level, again.values["refused_commands"]) == (OK, 0)


def test_the_watchdog_lines_word_for_word_and_its_health():
    loop = make(command_timeout_samples=2)
    loop.start(0.0)
    loop.command(3.0, 0.0)
    logs = [line for k in range(4) for line in loop.step(0.1 * k).logs]
    assert logs == [("warn", "no actuator_command for 2 samples: heater held at 0 V")]
    health = loop.health()
    assert (health.level, health.message) == (
        WARN, "no actuator_command for 4 samples: heater held at 0 V")
    tick = loop.command(1.0, 1.0)
    assert tick.logs == [("info", "actuator_command is back: heater follows it again")]
    assert loop.command(1.5, 1.0).logs == []  # said once
    assert not loop._watchdog_reported


def test_no_watchdog_line_while_tripped():
    b = ScriptedBench(signal=2.0)
    loop = make(b, trip_temperature=40.0, command_timeout_samples=2)
    loop.start(0.0)
    loop.command(3.0, 0.0)
    first = loop.step(0.1)
    assert [lvl for lvl, _ in first.logs] == ["error"] and loop.interlock.tripped
    assert first.logs[0][1] == loop.interlock.trip_reason
    later = loop.step(0.2)
    assert later.logs == [] and loop.interlock.watchdog_expired
    health = loop.health()
    assert (health.level, health.message) == (ERROR, loop.interlock.trip_reason)
    assert health.values["tripped"] is True


def test_a_trip_is_logged_once_and_the_sample_still_published():
    b = ScriptedBench(signal=2.0)
    loop = make(b, trip_temperature=40.0)
    loop.start(0.0)
    loop.command(3.0, 0.0)
    tick = loop.step(0.1)
    assert tick.voltage == 2.0 and b.writes[-1] == 0.0 and loop.samples == 1
    tick = loop.step(0.2)
    assert tick.logs == [] and tick.voltage == 2.0 and loop.samples == 2


def test_a_non_finite_sample_is_not_published_nor_counted():
    b = ScriptedBench(signal=math.nan)
    loop = make(b)
    loop.start(0.0)
    tick = loop.step(0.1)
    assert tick.voltage is None and loop.samples == 0 and loop.interlock.implausible_samples == 1
    b.signal = 1.0
    assert loop.step(0.2).voltage == 1.0 and loop.samples == 1


def test_an_io_fault_line_and_health_and_reopen_lines():
    b = ScriptedBench()
    loop = make(b)
    loop.start(0.0)
    loop.command(2.0, 0.0)
    b.fail = {"read", "close"}  # close fails too: the fault is still handled
    tick = loop.step(0.1)
    assert tick.logs == [("error", "bench I/O failed: read failed; no samples until it is "
                                   "back, retrying once a second")]
    assert tick.voltage is None and tick.applied == 2.0 and loop.applied == 0.0
    assert loop.fault == "read failed"
    health = loop.health()
    assert (health.level, health.message) == (ERROR, "bench unreachable: read failed")
    assert health.values["output_V"] == "0.0000"
    tick = loop.step(0.2)  # no I/O while faulted: nothing read, nothing written
    assert tick.applied is None and tick.voltage is None and tick.logs == []
    b.fail = {"open"}
    assert loop.reopen_if_faulted().logs == [] and loop.fault == "open failed"
    assert loop.health().message == "bench unreachable: open failed"
    b.fail = set()
    loop.applied = 1.0  # whatever it was: 0 V after a reopen
    tick = loop.reopen_if_faulted()
    assert tick.logs == [("info", "bench back: 0 V written, sampling resumes")]
    assert loop.fault is None and loop.applied == 0.0 and b.calls[-1] == ("open",)
    assert loop.reopen_if_faulted().logs == []  # not faulted: nothing to do
    assert b.calls[-1] == ("open",)


def test_a_write_fault_is_a_fault_and_applied_stays_unknown():
    b = ScriptedBench()
    loop = make(b)
    loop.start(0.0)
    b.fail = {"write"}
    tick = loop.command(2.0, 0.0)
    assert loop.fault == "write failed" and tick.logs[0][0] == "error"
    assert loop.applied == 0.0 and loop.step(0.1).applied is None


def test_no_reopen_after_shutdown():
    b = ScriptedBench()
    loop = make(b)
    loop.start(0.0)
    b.fail = {"read"}
    loop.step(0.1)
    b.fail = set()
    loop.shutdown()
    n = len(b.calls)
    assert loop.reopen_if_faulted().logs == [] and len(b.calls) == n and loop.fault


@pytest.mark.parametrize("fails,problem", [({"write"}, "write failed"),
                                           ({"close"}, "close failed"),
                                           ({"write", "close"}, "write failed")])
def test_a_shutdown_that_cannot_confirm_zero_volts_says_so_and_tries_again(fails, problem):
    b = ScriptedBench()
    loop = make(b)
    loop.start(0.0)
    loop.command(3.0, 0.0)
    b.fail = set(fails)
    assert loop.shutdown() == (False, f"driver stopped, but 0 V could not be confirmed: "
                                      f"{problem}; switch the heater off at the bench")
    assert loop.stopped and loop.paused and not loop.heater_off_confirmed
    assert loop.applied == 0.0
    b.fail = set()
    n = len(b.calls)
    assert loop.shutdown() == (True, "driver stopped: heater at 0 V")
    assert b.calls[n:] == [("write", 0.0), ("close",)] and loop.heater_off_confirmed
    assert loop.shutdown() == (True, "driver stopped: heater at 0 V")
    assert len(b.calls) == n + 2  # confirmed: nothing more written


def test_a_clean_shutdown_writes_zero_then_closes():
    b = ScriptedBench()
    loop = make(b)
    loop.start(0.0)
    loop.command(3.0, 0.0)
    n = len(b.calls)
    assert loop.shutdown() == (True, "driver stopped: heater at 0 V")
    assert b.calls[n:] == [("write", 0.0), ("close",)] and loop.applied == 0.0
    assert loop.stopped and loop.paused and loop.heater_off_confirmed
    assert loop.step(1.0).applied is None and len(b.calls) == n + 2


def test_the_lockstep_timeout_is_strictly_longer_than_the_timeout():
    loop = make(lockstep=True, timeout=0.5)
    assert loop.watch(10.0).voltage is None  # not started: no timeout
    loop.start(1.0)
    assert loop._waiting_since == 1.0
    assert loop.watch(1.5).voltage is None and loop.handshake.missed == 0  # exactly 0.5 s
    tick = loop.watch(1.5001)
    assert tick.voltage is not None and tick.clock == pytest.approx(0.1)
    assert loop.handshake.missed == 1 and loop._waiting_since == 1.5001
    loop.pause()
    assert loop.watch(100.0).voltage is None  # paused: no further sample


def test_real_time_keeps_no_waiting_time_and_no_clock():
    loop = make()
    tick = loop.start(0.0)
    assert tick.voltage is None and tick.clock is None and loop.started
    tick = loop.step(0.1)
    assert tick.clock is None and loop._waiting_since is None and loop.sim_time == 0.1
    assert loop.start(0.2).voltage is None  # only once


def test_lockstep_commands_before_the_first_sample_do_not_advance():
    loop = make(lockstep=True)
    tick = loop.command(2.0, 0.0)  # no sample published yet: held, no advance
    assert tick.voltage is None and tick.clock is None and loop.samples == 0
    assert loop.applied == 2.0
    loop.start(0.0)
    loop.pause()
    tick = loop.command(1.0, 0.01)  # answers the sample, but paused: no new one
    assert tick.voltage is None and loop.samples == 1 and loop.applied == 1.0


def test_two_commanders_block_and_ignored_commands_are_counted():
    b = ScriptedBench()
    loop = make(b)
    loop.start(0.0)
    loop.command(3.0, 0.0)
    tick = loop.commanders(["/a", "/b"])
    problem = "two commanders on actuator_command (/a, /b): obeying none until one is left"
    assert tick.logs == [("error", f"{problem}: heater at 0 V")]
    assert b.writes[-1] == 0.0 and loop.applied == 0.0 and loop.interlock.commands_blocked
    n = len(b.calls)
    assert loop.command(4.0, 0.1).logs == [] and loop.command(4.0, 0.1).logs == []
    assert len(b.calls) == n and loop.arbiter.ignored == 2
    health = loop.health()
    assert (health.level, health.message) == (ERROR, f"holding 0 V: {problem}")
    assert health.values["ignored_commands"] == 2 and health.values[
        "command_publishers"] == "/a, /b"
    assert loop.health().values["ignored_commands"] == 0
    tick = loop.commanders(["/a"])
    assert tick.logs[0][0] == "info" and not loop.interlock.commands_blocked
    assert loop.commanders(["/a"]).logs == []


def test_a_block_after_shutdown_writes_nothing():
    b = ScriptedBench()
    loop = make(b)
    loop.shutdown()
    n = len(b.calls)
    loop.commanders(["/a", "/b"])
    assert len(b.calls) == n and loop.interlock.commands_blocked


def test_the_command_source_decides():
    loop = make()
    loop.start(0.0)
    loop.commanders(["/ns/other"])
    tick = loop.set_command_source("/ns/switching_pi")
    assert tick.logs == [("error", "actuator_command from /ns/other, not the command_source "
                                   "/ns/switching_pi: ignored: heater at 0 V")]
    assert loop.interlock.commands_blocked
    assert loop.set_command_source("").logs[0][0] == "info"


def test_another_driver_on_voltage_is_warned_about_once_and_shown_in_health():
    loop = make()
    loop.start(0.0)
    loop.command(1.0, 0.0)
    loop.step(0.1)
    tick = loop.commanders(["/c"], ["/me", "/other", "/third"], me="/me")
    assert tick.logs == [("warn", "another driver publishes voltage here: /other, /third (two "
                                  "benches on one namespace and domain?)")]
    assert loop.other_drivers == ["/other", "/third"]
    assert loop.commanders(["/c"], ["/me", "/other", "/third"], me="/me").logs == []
    health = loop.health()
    assert (health.level, health.message) == (
        WARN, "another driver publishes voltage here: /other, /third")
    assert loop.commanders(["/c"], ["/me"], me="/me").logs == [] and loop.other_drivers == []
    assert loop.commanders(["/c"]).logs == []  # voltage not given: unchanged


def test_the_defaults_real_time_and_half_a_second():
    loop = BenchLoop(ScriptedBench(simulated=False), HeaterInterlock(), 0.1)  # real time by default
    assert loop.lockstep is False and loop.lockstep_timeout == 0.5
    assert loop._waiting_since is None and loop._watchdog_reported is False
    loop.start(0.0)
    assert loop.watch(10.0).voltage is None  # real time: watch never takes a sample


def test_the_watchdog_flag_is_cleared_to_false():
    loop = make(command_timeout_samples=1)
    loop.start(0.0)
    loop.step(0.1)
    assert loop._watchdog_reported is True
    loop.command(1.0, 0.2)
    assert loop._watchdog_reported is False


def test_a_lockstep_advance_by_command_restarts_the_timeout_from_that_moment():
    loop = make(lockstep=True, timeout=0.5)
    loop.start(0.0)
    loop.command(1.0, 10.0)  # answers sample 1: sample 2 taken at t = 10 s
    assert loop._waiting_since == 10.0
    assert loop.watch(10.4).voltage is None and loop.watch(10.6).voltage is not None


@pytest.mark.parametrize("how", ["commanders", "command_source"])
def test_a_block_whose_zero_volts_fails_logs_the_fault_in_that_answer(how):
    b = ScriptedBench()
    loop = make(b)
    loop.start(0.0)
    loop.commanders(["/ns/other"])
    b.fail = {"write"}
    tick = (loop.commanders(["/ns/other", "/ns/two"]) if how == "commanders"
            else loop.set_command_source("/ns/switching_pi"))
    assert tick.logs[-1] == ("error", "bench I/O failed: write failed; no samples until it is "
                                      "back, retrying once a second")
    assert loop.fault == "write failed" and loop.interlock.commands_blocked


def test_a_trip_whose_zero_volts_fails_logs_the_fault_in_that_answer():
    b = ScriptedBench(signal=2.0)
    loop = make(b, trip_temperature=40.0)
    loop.start(0.0)
    loop.command(3.0, 0.0)
    original = b.write_output

    def write(volts):  # the write of the held command works, the trip's 0 V does not
        if volts == 0.0:
            raise BackendError("write failed")
        original(volts)

    b.write_output = write
    tick = loop.step(0.1)
    assert [lvl for lvl, _ in tick.logs] == ["error", "error"] and loop.fault == "write failed"


def test_while_two_commanders_block_the_status_says_so_and_the_watchdog_keeps_quiet():
    """Issue 22: the driver held 0 V for two commanders and said `no actuator_command for 89
    samples`, though commands arrived the whole time."""
    b = ScriptedBench()
    loop = make(b)
    loop.start(0.0)
    loop.command(3.0, 0.0)
    loop.commanders(["/rogue", "/switching_pi"])
    logs = []
    for k in range(1, 90):
        loop.command(2.0, 0.1 * k)  # ignored
        logs += loop.step(0.1 * k).logs
    assert logs == [] and not loop.interlock.watchdog_expired
    health = loop.health()
    assert (health.level, health.message) == (
        ERROR, "holding 0 V: two commanders on actuator_command (/rogue, /switching_pi): "
               "obeying none until one is left")
    loop.commanders(["/switching_pi"])  # the rogue leaves: 0 V until a fresh command ...
    logs = [line for k in range(90, 93) for line in loop.step(0.1 * k).logs]
    assert logs == [("warn", "no actuator_command for 3 samples: heater held at 0 V")]
    assert set(b.writes[-5:]) == {0.0}  # ... and the watchdog counts from the change
