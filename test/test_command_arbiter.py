"""One commander at a time, without ROS: the arbiter and the bench loop it gates.

The node only polls the graph and hands the publishers' names to the loop; everything the
heater gets follows from these cores.
"""

import pytest

from pt326_driver.bench.bench_loop import BenchLoop
from pt326_driver.bench.command_arbiter import (
    CommandArbiter,
    command_source_problem,
    other_drivers,
    qualified,
)
from pt326_driver.bench.interlocks import HeaterInterlock
from pt326_driver.ros.health import ERROR, OK, WARN

from fakes import SpyBench


def running_loop():
    loop = BenchLoop(SpyBench(), HeaterInterlock(), 0.1)
    loop.open()
    loop.start(0.0)
    return loop


def test_one_publisher_or_none_is_obeyed():
    arbiter = CommandArbiter()
    assert arbiter.observe([]) == [] and not arbiter.blocked
    assert arbiter.observe(["/_ros2cli_4242"]) == [] and not arbiter.blocked  # ros2 topic pub


def test_two_publishers_block_and_every_one_is_named():
    arbiter = CommandArbiter()
    logs = arbiter.observe(["/switching_pi", "/lab/rogue"])
    assert arbiter.blocked
    (level, text), = logs
    assert level == "error" and "/switching_pi" in text and "/lab/rogue" in text
    logs = arbiter.observe(["/switching_pi"])
    assert not arbiter.blocked and logs[0][0] == "info"


def test_two_publishers_from_nodes_of_the_same_name_still_block():
    arbiter = CommandArbiter()
    arbiter.observe(["/switching_pi", "/switching_pi"])  # two processes, one name
    assert arbiter.blocked and "two commanders" in arbiter.problem()


def test_command_source_refuses_any_other_node_even_alone():
    arbiter = CommandArbiter(source="/bench2/switching_pi")
    arbiter.observe(["/bench2/rogue"])
    assert arbiter.blocked and "/bench2/rogue" in arbiter.problem()
    arbiter.observe(["/bench2/switching_pi"])
    assert not arbiter.blocked
    arbiter.set_source("/bench2/other")
    assert arbiter.blocked


def test_command_source_names_resolve_like_ros_names():
    assert qualified("switching_pi", "/bench2") == "/bench2/switching_pi"
    assert qualified("switching_pi", "/") == "/switching_pi"
    assert qualified("/x/switching_pi", "/bench2") == "/x/switching_pi"
    assert qualified("", "/bench2") == ""
    for good in ("", "switching_pi", "/bench2/switching_pi", "a/b"):
        assert command_source_problem(good) is None
    for bad in ("/", "bench 2", "2pi", "a//b", "a/", "*"):
        assert "command_source" in command_source_problem(bad)


def test_other_drivers_are_every_voltage_publisher_but_this_one():
    assert other_drivers(["/driver"], "/driver") == []
    assert other_drivers(["/driver", "/driver"], "/driver") == ["/driver"]
    assert other_drivers(["/b2/driver", "/driver"], "/driver") == ["/b2/driver"]


def test_a_conflict_writes_zero_volts_at_once_and_ignores_every_command():
    loop = running_loop()
    loop.command(3.0, 0.0)
    assert loop.backend.writes[-1] == 3.0
    tick = loop.commanders(["/switching_pi", "/rogue"])
    assert loop.backend.writes[-1] == 0.0  # before the next sample
    n = len(loop.backend.writes)
    assert any(level == "error" for level, _ in tick.logs)
    for k in range(30):
        loop.command(4.0, 0.1 * k)
        loop.step(0.1 * k)
    assert set(loop.backend.writes[n - 1:]) == {0.0} and len(loop.backend.writes) > n + 20
    health = loop.health()
    assert health.level == ERROR and "/rogue" in health.message
    assert health.values["ignored_commands"] == 30


def test_after_a_conflict_the_heater_waits_for_a_fresh_command():
    loop = running_loop()
    loop.command(3.0, 0.0)
    loop.commanders(["/switching_pi", "/rogue"])
    loop.commanders(["/switching_pi"])
    loop.step(0.1)
    assert loop.backend.writes[-1] == 0.0  # the old 3 V is not taken back
    loop.command(2.0, 0.2)
    assert loop.backend.writes[-1] == 2.0
    loop.step(0.3)
    assert loop.backend.writes[-1] == 2.0 and loop.health().level == OK


def test_a_second_driver_is_a_warning_not_a_stop():
    loop = running_loop()
    tick = loop.commanders(["/switching_pi"], ["/driver", "/driver"], "/driver")
    assert [level for level, _ in tick.logs] == ["warn"]
    loop.command(2.0, 0.0)
    assert loop.backend.writes[-1] == 2.0
    health = loop.health()
    assert health.level == WARN and "another driver" in health.message
    assert loop.commanders(["/switching_pi"], ["/driver", "/driver"], "/driver").logs == []
    loop.commanders(["/switching_pi"], ["/driver"], "/driver")
    assert loop.health().level == OK


@pytest.mark.parametrize("lockstep", [False, True])
def test_a_trip_and_a_conflict_together_keep_the_heater_off(lockstep):
    loop = BenchLoop(SpyBench(), HeaterInterlock(), 0.1, lockstep=lockstep)
    loop.open()
    loop.start(0.0)
    loop.interlock.tripped = True
    loop.commanders(["/a", "/b"])
    loop.commanders(["/a"])
    loop.command(3.0, 0.0)
    loop.step(0.1)
    assert loop.backend.writes[-1] == 0.0


UNKNOWN = "_NODE_NAMESPACE_UNKNOWN_/_NODE_NAME_UNKNOWN_"


def test_the_error_line_waits_for_the_graph_to_name_the_rogue_but_the_block_does_not():
    arbiter = CommandArbiter()
    assert arbiter.observe(["/switching_pi", UNKNOWN]) == []  # DDS saw it before the graph
    assert arbiter.blocked and arbiter.naming_pending
    assert arbiter.observe(["/switching_pi", UNKNOWN]) == []
    lines = arbiter.observe(["/_ros2cli_14499", "/switching_pi"])  # named a sample later
    assert lines == [("error", "two commanders on actuator_command (/_ros2cli_14499, "
                               "/switching_pi): obeying none until one is left: heater at 0 V")]
    assert not arbiter.naming_pending
    assert arbiter.observe(["/_ros2cli_14499", "/switching_pi"]) == []  # said once


def test_a_publisher_the_graph_never_names_is_reported_after_the_patience():
    from pt326_driver.bench.command_arbiter import NAMING_PATIENCE
    arbiter = CommandArbiter()
    lines = [arbiter.observe(["/switching_pi", UNKNOWN]) for _ in range(NAMING_PATIENCE)]
    assert lines[:-1] == [[]] * (NAMING_PATIENCE - 1)
    assert lines[-1] == [("error", f"two commanders on actuator_command (/switching_pi, "
                                   f"{UNKNOWN}): obeying none until one is left: heater at 0 V")]
    # named at last: said again, with the name
    assert arbiter.observe(["/rogue", "/switching_pi"])[0][1].startswith(
        "two commanders on actuator_command (/rogue, /switching_pi)")
