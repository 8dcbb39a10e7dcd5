"""``play``'s pure core: which topics of a bag it republishes under which name
(bag/replay_topics.py) and when each message goes out (bag/replay_schedule.py). No ROS."""

import math
import subprocess
import sys

import pytest

from pt326_driver.bag.replay_schedule import (
    CLOCK_LEAD_S,
    FIRST_CLOCK_LEAD_S,
    NS,
    Schedule,
    Timing,
    instants,
    sample_period_ns,
)
from pt326_driver.bag.replay_topics import (
    NEVER,
    ReplayError,
    plan_topics,
    renamed_status,
    replayed_values,
)
from pt326_driver.ros import topics
from pt326_sim.facts import SAMPLE_TIME

from conftest import REPO

GRAPH = topics.types_of(topics.RECORDED)


def bench(ns: str) -> dict[str, str]:
    """A bench's recorded topics as `record` names them in namespace ``ns``."""
    return {t.in_namespace(ns or "/"): t.type for t in topics.RECORDED}


# ---- topics ---------------------------------------------------------------------------------
def test_the_recorded_namespace_is_stripped_and_actuator_command_is_never_republished():
    plan = plan_topics(bench("/bench2"))
    assert plan.recorded_namespace == "/bench2"
    assert {k: v.name for k, v in plan.routes.items()} == {
        "/bench2/voltage": "voltage", "/bench2/temperature": "temperature",
        "/bench2/setpoint": "setpoint", "/bench2/applied_command": "applied_command",
        "/bench2/active_region": "active_region", "/diagnostics": "/diagnostics"}
    assert all(not row.name.startswith("/") for t, row in plan.routes.items()
               if t != "/diagnostics")  # relative: they move with play's namespace
    command = topics.ACTUATOR_COMMAND.in_namespace("/bench2")
    assert command not in plan.routes
    assert plan.skipped == {command: NEVER[topics.ACTUATOR_COMMAND.name]}
    assert "heater" in plan.skipped[command]


def test_a_bench_at_the_root_and_what_ros2_bag_record_adds_besides():
    recorded = {**bench(""), "/clock": topics.CLOCK.type, "/rosout": "rcl_interfaces/msg/Log",
                "/parameter_events": topics.PARAMETER_EVENTS.type}
    plan = plan_topics(recorded)
    assert plan.recorded_namespace == ""
    assert "/temperature" in plan.routes and "/actuator_command" not in plan.routes
    assert set(plan.skipped) == {"/actuator_command", "/clock", "/rosout", "/parameter_events"}
    assert "--clock" in plan.skipped["/clock"] and "not a topic" in plan.skipped["/rosout"]


def test_several_benches_need_one_chosen_and_the_others_are_left_out():
    both = {**bench("/bench2"), **bench("/bench3")}
    with pytest.raises(ReplayError, match="several benches .*/bench2, /bench3.*--bench"):
        plan_topics(both)
    plan = plan_topics(both, "bench3/")
    assert plan.recorded_namespace == "/bench3"
    assert "/bench3/temperature" in plan.routes and "/bench2/temperature" not in plan.routes
    assert plan.skipped["/bench2/temperature"] == "another bench's"
    with pytest.raises(ReplayError, match="no bench in namespace /bench4"):
        plan_topics(both, "/bench4")


def test_a_bag_without_a_bench_or_with_the_graphs_names_in_other_types():
    with pytest.raises(ReplayError, match="holds no bench.*/chatter"):
        plan_topics({"/chatter": "std_msgs/msg/String"})
    odd = {**bench("/b"), "/b/setpoint": "std_msgs/msg/Float32"}
    plan = plan_topics(odd)
    assert "/b/setpoint" not in plan.routes
    assert plan.skipped["/b/setpoint"] == ("type std_msgs/msg/Float32, not the graph's "
                                           f"{GRAPH['setpoint']}")
    # a temperature of another type is no bench at all
    with pytest.raises(ReplayError, match="holds no bench"):
        plan_topics({"/x/temperature": "std_msgs/msg/Float64"})


def test_the_recorded_benchs_statuses_are_renamed_into_plays_namespace_and_no_other():
    assert renamed_status("/bench2/driver", "pt326 /bench2/driver", "/bench2", "/replay1") == (
        "/replay1/driver", "pt326 /replay1/driver")
    assert renamed_status("/driver", "pt326 /driver", "", "/replay1/") == (
        "/replay1/driver", "pt326 /replay1/driver")
    assert renamed_status("/bench2/driver", "pt326 /bench2/driver", "/bench2", "/") == (
        "/driver", "pt326 /driver")
    # another bench's node, a node deeper down, a status not named after its node
    assert renamed_status("/bench3/driver", "pt326 /bench3/driver", "/bench2", "/r") is None
    assert renamed_status("/bench2/x/driver", "d", "/bench2", "/r") is None
    assert renamed_status("/bench2/driver", "heater", "", "/r") is None
    assert renamed_status("pt326_box", "heater", "", "/r") is None
    assert renamed_status("/bench2/driver", "heater", "/bench2", "/r") == ("/r/driver", "heater")


def test_a_republished_status_says_replay_and_runs_on_plays_host():
    assert replayed_values([("samples", "161"), ("host", "lab-pc-07")], "classroom") == [
        ("samples", "161"), ("host", "classroom"), ("recorded_host", "lab-pc-07"),
        ("replay", "true")]
    assert replayed_values([("replay", "true")], "h") == [("replay", "true")]  # once


# ---- timing ---------------------------------------------------------------------------------
def messages(times_s, topics_at=("/temperature",)):
    """A bag's messages at these times (s), each topic once per time, in bag order."""
    return [(topic, round(t * NS), f"{topic}@{t}".encode()) for t in times_s
            for topic in topics_at]


def schedule_of(times_s, **timing):
    times = [round(t * NS) for t in times_s]
    return Schedule(Timing(**timing), times[0], times[-1], sample_period_ns(times))


TIMES = [10.0 + 0.1 * k for k in range(11)]  # a bench's samples, 10.0 .. 11.0 s of bag time


@pytest.mark.parametrize("rate", [1.0, 2.0, 0.5, 40.0])
def test_instants_go_out_at_the_recorded_spacing_over_the_rate(rate):
    msgs = messages(TIMES, ("/voltage", "/temperature"))
    schedule = schedule_of(TIMES, rate=rate)
    out = list(instants(schedule, lambda: msgs))
    assert [i.bag_ns for i in out] == [round(t * NS) for t in TIMES]
    assert [i.due_s for i in out] == pytest.approx([(t - 10.0) / rate for t in TIMES])
    # both topics of an instant together, in bag order, data untouched
    assert all([topic for topic, _ in i.messages] == ["/voltage", "/temperature"] for i in out)
    assert [d for i in out for _, d in i.messages] == [d for _, _, d in msgs]
    assert {i.pass_index for i in out} == {0}
    assert schedule.position_s(out[-1].bag_ns) == pytest.approx(1.0)


def test_the_clock_leads_each_instant_by_at_most_half_the_gap():
    out = list(instants(schedule_of(TIMES, rate=20.0), lambda: messages(TIMES)))
    gap = 0.1 / 20.0
    assert out[0].clock_due_s == pytest.approx(-FIRST_CLOCK_LEAD_S)  # before the first data
    for before, now in zip(out, out[1:]):
        lead = now.due_s - now.clock_due_s
        assert 0 < lead <= min(CLOCK_LEAD_S, gap / 2) + 1e-12
        assert now.clock_due_s > before.due_s  # after the instant before: time never lags
    slow = list(instants(schedule_of(TIMES), lambda: messages(TIMES)))
    assert slow[3].due_s - slow[3].clock_due_s == pytest.approx(CLOCK_LEAD_S)


def test_a_window_of_the_bag_in_seconds_from_its_start():
    msgs = messages(TIMES)
    schedule = schedule_of(TIMES, start_s=0.3, end_s=0.65)
    out = list(instants(schedule, lambda: msgs))
    assert [i.bag_ns for i in out] == [round(t * NS) for t in (10.3, 10.4, 10.5, 10.6)]
    assert out[0].due_s == 0.0 and out[-1].due_s == pytest.approx(0.3)
    assert schedule.position_s(out[0].bag_ns) == pytest.approx(0.3)
    with pytest.raises(ReplayError, match="after the bag's end"):
        schedule_of(TIMES, start_s=2.0)


def test_a_loop_starts_again_one_sample_period_after_the_end_with_the_recorded_stamps():
    msgs = messages(TIMES)
    reads = []

    def read_pass():
        reads.append(1)
        return msgs

    schedule = schedule_of(TIMES, rate=2.0, loop=True)
    stream = instants(schedule, read_pass)
    out = [next(stream) for _ in range(3 * len(TIMES) + 1)]
    assert len(reads) == 4  # the bag read once per pass, never held
    assert [i.pass_index for i in out] == [0] * 11 + [1] * 11 + [2] * 11 + [3]
    # every pass replays the recorded stamps: time goes back to the start (a restart)
    assert [i.bag_ns for i in out[11:22]] == [i.bag_ns for i in out[:11]]
    assert schedule.pass_s == pytest.approx((1.0 + 0.1) / 2.0)
    assert out[11].due_s - out[10].due_s == pytest.approx(0.1 / 2.0)  # the sample rhythm kept
    assert [i.due_s for i in out[11:22]] == pytest.approx([i.due_s + 0.55 for i in out[:11]])
    assert out[11].clock_due_s > out[10].due_s


def test_a_window_without_messages_ends_even_with_loop():
    schedule = Schedule(Timing(loop=True, start_s=0.05, end_s=0.08), 0, NS, NS // 10)
    assert list(instants(schedule, lambda: messages([0.0, 0.1, 1.0]))) == []


def test_the_sample_period_is_the_median_spacing():
    assert sample_period_ns([0, 100, 200, 300, 1000, 1100]) == 100
    assert sample_period_ns([5, 5]) == sample_period_ns([]) == round(SAMPLE_TIME * NS)


@pytest.mark.parametrize("timing, message", [
    (dict(rate=0.0), "--rate must be within"),
    (dict(rate=-2.0), "--rate must be within"),
    (dict(rate=math.nan), "--rate must be within"),
    (dict(rate=math.inf), "--rate must be within"),
    (dict(rate=5000.0), "--rate must be within"),
    (dict(start_s=-1.0), "--start must be"),
    (dict(start_s=5.0, end_s=5.0), "--end must be .* after --start"),
    (dict(end_s=math.inf), "--end must be"),
])
def test_bad_timing_is_refused_with_the_option_named(timing, message):
    with pytest.raises(ReplayError, match=message):
        Timing(**timing)


def test_the_core_is_plain_python_without_ros():
    """The plan, the schedule and the bag reading import no rclpy (only play.py does)."""
    code = ("import sys; import pt326_driver.bag.replay_source, pt326_driver.bag.replay_schedule,"
            " pt326_driver.bag.replay_topics; print(sorted(m for m in sys.modules"
            " if m.split('.')[0] in ('rclpy', 'rosidl_runtime_py')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=REPO).stdout
    assert out.strip() == "[]"
