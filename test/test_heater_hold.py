"""Heater off, held (issue 21): the instructor's "heater off" for one bench or the lab.

The pure interlock and bench loop hold 0 V until released, whatever the controller sends,
say so in the driver's status, and after the release keep the heater off until a fresh
command (as after a trip reset); the driver's ``~/hold_heater_off`` (std_srvs/SetBool) does
it on a running graph."""

from diagnostic_msgs.msg import DiagnosticStatus
from std_srvs.srv import SetBool
from test_bench_loop_exact import make
from test_faults import rig_factory  # noqa: F401 (a fixture)

from pt326_driver.bench.interlocks import HEATER_OFF, HeaterInterlock, InterlockConfig
from pt326_driver.ros.health import ERROR, OK, WARN


def test_a_hold_gives_zero_volts_whatever_is_commanded_until_released():
    il = HeaterInterlock(InterlockConfig())
    il.accept_command(2.0)
    assert il.output() == 2.0
    assert il.hold_heater_off(True, "the instructor") == (
        True, "holding 0 V: held by the instructor; release to heat again")
    assert il.held and il.held_by == "the instructor"
    assert il.output() == HEATER_OFF
    il.accept_command(3.0)  # the controller goes on sending
    assert il.output() == HEATER_OFF
    assert il.hold_heater_off(True, "someone else") == (
        True, "already holding 0 V: held by the instructor")
    assert il.hold_heater_off(False) == (
        True, "released (was held by the instructor); heater off until the next command")
    assert not il.held and il.output() == HEATER_OFF  # the held command is not used
    il.accept_command(1.5)  # a fresh one
    assert il.output() == 1.5
    assert il.hold_heater_off(False) == (True, "not held")


def test_a_hold_and_a_trip_are_separate_causes():
    il = HeaterInterlock(InterlockConfig(trip_temperature=60.0))
    il.hold_heater_off(True, "x")
    il.tripped, il.trip_cause, il.trip_reason = True, "temperature", "hot"
    il.hold_heater_off(False)
    assert il.output() == HEATER_OFF  # still tripped
    il.hold_heater_off(True, "x")
    il.tripped = False  # (a reset) the hold remains
    il.accept_command(2.0)
    assert il.output() == HEATER_OFF


def test_the_loop_writes_zero_at_once_and_says_who_holds_in_its_status():
    loop = make()
    loop.start(0.0)
    loop.command(2.5, 0.0)
    assert loop.backend.writes[-1] == 2.5
    answer, tick = loop.hold_heater_off(True, "the instructor")
    assert answer == (True, "holding 0 V: held by the instructor; release to heat again")
    assert loop.backend.writes[-1] == 0.0  # not at the next sample
    assert tick.logs == [("warn", answer[1])]
    loop.command(2.5, 0.05)
    h = loop.health()
    assert (h.level, h.message) == (WARN, "holding 0 V: held by the instructor")
    assert h.values["held"] is True and h.values["held_by"] == "the instructor"
    assert loop.backend.writes[-1] == 0.0
    loop.step(0.1)
    assert loop.backend.writes[-1] == 0.0
    answer, tick = loop.hold_heater_off(False)
    assert tick.logs == [("info", "released (was held by the instructor); heater off until "
                                  "the next command")]
    loop.step(0.2)
    assert loop.backend.writes[-1] == 0.0
    h = loop.health()
    assert (h.level, h.message, h.values["held"], h.values["held_by"]) == (
        OK, "sampling", False, "-")
    loop.command(1.0, 0.25)
    assert loop.backend.writes[-1] == 1.0


def test_a_trip_outranks_the_hold_in_the_status():
    loop = make(trip_temperature=60.0)
    loop.start(0.0)
    loop.hold_heater_off(True, "x")
    loop.interlock.tripped, loop.interlock.trip_reason = True, "over-temperature trip: hot"
    h = loop.health()
    assert (h.level, h.message) == (ERROR, "over-temperature trip: hot")


def test_the_driver_service_holds_and_releases_a_running_loop(rig_factory):  # noqa: F811
    rig = rig_factory()
    rig.start({"actuator_command": 1, "setpoint": 1})
    hold = rig.probe.create_client(SetBool, "/driver/hold_heater_off")
    assert rig.graph.spin_until(hold.service_is_ready, timeout=10)
    rig.setpoint(55.0)
    rig.run(10.0)
    assert rig.applied[-1] > 1.0
    answer = rig.call(hold.call_async(SetBool.Request(data=True)))
    assert answer.success and answer.message.startswith(
        "holding 0 V: held by a ~/hold_heater_off call")
    n = len(rig.applied)
    rig.run(10.0)
    assert len(rig.applied) > n + 50 and all(u == 0.0 for u in rig.applied[n:])
    assert rig.graph.spin_until(lambda: any(
        s.message == "holding 0 V: held by a ~/hold_heater_off call"
        and s.level == DiagnosticStatus.WARN for s in rig.status("pt326 /driver")), 5)
    status = rig.status("pt326 /driver")[-1]
    assert {kv.key: kv.value for kv in status.values}["held"] == "True"
    temps_held = rig.temps[-1]
    answer = rig.call(hold.call_async(SetBool.Request(data=False)))
    assert answer.success and answer.message.startswith("released")
    rig.run(20.0)
    assert max(rig.applied[-100:]) > 1.0  # the controller's next command is obeyed
    assert rig.temps[-1] > temps_held
